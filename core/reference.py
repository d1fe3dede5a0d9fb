"""The reference image and the features computed from it, lazily and once."""

from __future__ import annotations

from functools import cached_property
from pathlib import Path

import cv2
import numpy as np

__all__ = ["Reference", "sample_nearest", "clamp_to_image"]

# Lab distances are divided by this so one feature unit is a clearly visible colour
# difference (CIE76 delta E of 10).  With the paper's image weight of 0.1 the image term then
# weighs about as much as a neighbour offset of one spacing when colours differ a little and
# decides the match when they differ a lot.
LAB_UNIT = 10.0


def _to_float_rgb(image: np.ndarray, order: str) -> np.ndarray:
    """Normalise an image array to (H, W, 3) float32 sRGB in [0, 1].

    Grey becomes three equal channels; an alpha channel is composited over white, which is
    how a transparent reference reads on paper.
    """
    arr = np.asarray(image)
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[:, :, 0]
    if arr.ndim not in (2, 3) or (arr.ndim == 3 and arr.shape[2] not in (3, 4)):
        raise ValueError("A reference image must be (H, W) grey, (H, W, 3) colour or "
                         f"(H, W, 4) colour with alpha; got shape {arr.shape}.")
    if arr.shape[0] < 1 or arr.shape[1] < 1:
        raise ValueError(f"A reference image needs at least one pixel; got shape {arr.shape}.")
    if arr.dtype == np.uint8:
        data = arr.astype(np.float32) / 255.0
    elif arr.dtype == np.uint16:
        data = arr.astype(np.float32) / 65535.0
    elif arr.dtype == bool:
        data = arr.astype(np.float32)
    elif np.issubdtype(arr.dtype, np.floating):
        data = arr.astype(np.float32)
        if not np.all(np.isfinite(data)):
            raise ValueError("The reference image contains NaN or infinite values.")
        data = np.clip(data, 0.0, 1.0)
    else:
        raise ValueError(f"Reference pixels must be uint8, uint16 or float in [0, 1]; "
                         f"got {arr.dtype}.")
    if data.ndim == 2:
        data = np.repeat(data[:, :, None], 3, axis=2)
    if data.shape[2] == 4:
        alpha = data[:, :, 3:4]
        data = data[:, :, :3] * alpha + (1.0 - alpha)
    if order == "bgr":
        data = data[:, :, ::-1]
    return np.ascontiguousarray(data)


def clamp_to_image(points: np.ndarray, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Integer pixel (row, col) nearest to each point, clamped into the image.

    Parameters
    ----------
    points : (M, 2) float array, pixels (x, y)
    shape : (H, W)

    Returns
    -------
    rows, cols : (M,) int arrays
    """
    h, w = shape
    cols = np.clip(np.floor(points[:, 0]).astype(np.int64), 0, w - 1)
    rows = np.clip(np.floor(points[:, 1]).astype(np.int64), 0, h - 1)
    return rows, cols


def sample_nearest(image: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Value of ``image`` at the pixel under each point; points off the image use the border.

    Parameters
    ----------
    image : (H, W, ...) array
    points : (M, 2) float array, pixels (x, y)

    Returns
    -------
    (M, ...) array
    """
    rows, cols = clamp_to_image(points, image.shape[:2])
    return image[rows, cols]


class Reference:
    """A reference image with lazily computed, cached features.

    Build it with :meth:`from_array` or :meth:`from_file`.  Pixel coordinates are x to the
    right, y down, origin at the top-left corner of the top-left pixel, so pixel (row r,
    col c) covers x in [c, c+1) and y in [r, r+1).

    Attributes
    ----------
    rgb : (H, W, 3) float32 array
        sRGB in [0, 1], alpha already composited over white.
    labels : (H, W) int32 array or None
        Semantic labels supplied by the caller.
    """

    def __init__(self, rgb: np.ndarray, labels: np.ndarray | None = None):
        self.rgb = rgb
        if labels is not None:
            labels = np.asarray(labels)
            if labels.shape != rgb.shape[:2]:
                raise ValueError(f"labels must have the image's shape {rgb.shape[:2]}, "
                                 f"got {labels.shape}.")
            if not np.issubdtype(labels.dtype, np.integer):
                raise ValueError(f"labels must be integers, got {labels.dtype}.")
            labels = labels.astype(np.int32)
        self.labels = labels

    @classmethod
    def from_array(cls, rgb: np.ndarray, labels: np.ndarray | None = None) -> "Reference":
        """A reference from an image array in RGB order.

        Parameters
        ----------
        rgb : (H, W), (H, W, 1), (H, W, 3) or (H, W, 4) array
            uint8, uint16, or float in [0, 1]; grey, RGB or RGBA.
        labels : (H, W) int array, optional
        """
        return cls(_to_float_rgb(rgb, "rgb"), labels)

    @classmethod
    def from_file(cls, path, labels: np.ndarray | None = None) -> "Reference":
        """A reference read from an image file (PNG, JPEG, TIFF, ...; 8 or 16 bit)."""
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"Reference image {str(path)!r} does not exist; check the path.")
        data = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if data is None:
            raise ValueError(f"OpenCV could not read {str(path)!r} as an image; "
                             "save it as PNG or JPEG.")
        if data.ndim == 3 and data.shape[2] == 4:
            data = data[:, :, [2, 1, 0, 3]]  # BGRA -> RGBA
            return cls(_to_float_rgb(data, "rgb"), labels)
        return cls(_to_float_rgb(data, "bgr" if data.ndim == 3 else "rgb"), labels)

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) in pixels."""
        return self.rgb.shape[:2]

    @cached_property
    def lab(self) -> np.ndarray:
        """(H, W, 3) float32 CIELAB (L in [0, 100]), divided by :data:`LAB_UNIT`."""
        return cv2.cvtColor(self.rgb, cv2.COLOR_RGB2Lab) / np.float32(LAB_UNIT)

    def box_mean_lab(self, size: int) -> np.ndarray:
        """(H, W, 3) float32 map of the mean Lab over a ``size`` x ``size`` box at each pixel.

        Cached per size; reading it at a pixel gives what :meth:`patch_mean_lab` gives for a
        point at that pixel's centre, except that boxes are clipped (not shifted) at the border.
        """
        size = max(int(size), 1)
        cache = self.__dict__.setdefault("_box_cache", {})
        if size not in cache:
            cache[size] = cv2.blur(self.lab, (size, size), borderType=cv2.BORDER_REFLECT)
        return cache[size]

    @cached_property
    def _lab_integral(self) -> np.ndarray:
        # float64 integral image so box means stay exact on large images.
        return cv2.integral(self.lab.astype(np.float64))

    def patch_mean_lab(self, points: np.ndarray, size) -> np.ndarray:
        """Mean Lab feature of a ``size`` x ``size`` patch centred at each point.

        Parameters
        ----------
        points : (M, 2) float array, pixels (x, y)
            Points off the image use the nearest border pixels.
        size : float or (M,) float array, pixels
            Patch side; at least one pixel is always used.

        Returns
        -------
        (M, 3) float array, Lab in :data:`LAB_UNIT` units.
        """
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        h, w = self.shape
        half = np.maximum(np.broadcast_to(np.asarray(size, dtype=np.float64),
                                          (len(points),)), 1.0) / 2.0
        # points off the image move onto its border first
        x = np.clip(points[:, 0], 0.0, w - 1e-6)
        y = np.clip(points[:, 1], 0.0, h - 1e-6)
        # pixels whose centres fall in [x - half, x + half) x [y - half, y + half)
        c0 = np.clip(np.ceil(x - half - 0.5).astype(np.int64), 0, w - 1)
        c1 = np.clip(np.floor(x + half - 0.5).astype(np.int64) + 1, c0 + 1, w)
        r0 = np.clip(np.ceil(y - half - 0.5).astype(np.int64), 0, h - 1)
        r1 = np.clip(np.floor(y + half - 0.5).astype(np.int64) + 1, r0 + 1, h)
        ii = self._lab_integral
        total = ii[r1, c1] - ii[r0, c1] - ii[r1, c0] + ii[r0, c0]
        return total / ((r1 - r0) * (c1 - c0))[:, None]
