"""The reference image and the features computed from it, lazily and once.

A little over the house's ~450 lines: the features share one object and its caches (per
reference, bounded by bytes), so the code that fills and evicts them stays together.
"""

from __future__ import annotations

import hashlib
import threading
import weakref
from collections import OrderedDict
from functools import cached_property
from pathlib import Path

import cv2
import numpy as np

from . import analysis
from .limits import MAX_REFERENCE_PIXELS, MAX_REFERENCE_SIDE

__all__ = ["Reference", "sample_nearest", "clamp_to_image"]

DIRECT_PATCHES = 64
"""Up to this many points, patch means are read from crops instead of an integral image."""

INTEGRAL_WINDOW_FRACTION = 0.25
"""Patch means whose boxes (with a margin) cover at most this fraction of the image read
an integral image of that window only; past it, the whole image's is built (and kept only
by a :class:`PatchMeans` reader, for as long as its caller keeps it)."""

INTEGRAL_WINDOW_MARGIN = 64
"""Least margin, in pixels, around the boxes when a window's integral image is built."""

# References built from the same pixels (and labels) share one object, so its features are
# computed once per image content, however many times the add-on or a pipeline loads it.
# The cache is bounded by the bytes its references hold (features are computed after a
# reference enters it, so the size is read again at every insertion), and by a count.
_CACHE: "OrderedDict[bytes, Reference]" = OrderedDict()
_CACHE_SIZE = 6
CACHE_BYTES = 1536 * 2 ** 20
"""Most bytes of pixels and features the module's reference cache keeps (1.5 GiB: one
analysed 4096 x 4096 reference, or several smaller ones).  The newest reference is kept
whatever its size."""
_CACHE_LOCK = threading.Lock()
_BOX_LOCK = threading.Lock()

BOX_CACHE_BYTES = 64 * 2 ** 20
"""Most bytes of box-filtered Lab maps (:meth:`Reference.box_mean_lab`; a map of a box of
``size`` px takes 6 / (size // 2)^2 bytes a pixel: 12 MiB for 8 px on 8192 x 4096) one
reference keeps; the least recently used go first, the newest always stays.  64 MiB holds
five maps of 8 px on 8192 x 4096, ten on 4096 x 4096."""


def _digest(*arrays) -> bytes:
    h = hashlib.blake2b(digest_size=20)
    for a in arrays:
        if a is None:
            h.update(b"none")
            continue
        a = np.ascontiguousarray(a)
        h.update(str((a.shape, a.dtype.str)).encode())
        if a.size:
            h.update(memoryview(a).cast("B"))
    return h.digest()


def _cached(key: bytes, build) -> "Reference":
    with _CACHE_LOCK:
        hit = _CACHE.get(key)
        if hit is not None:
            _CACHE.move_to_end(key)
            # the references grew since they came in (features are lazy): trim again
            _trim_cache()
            return hit
    ref = build()
    with _CACHE_LOCK:
        _CACHE[key] = ref
        _trim_cache()
    return ref


def _trim_cache() -> None:
    """Drop the least recently used references past the count or the byte budget."""
    total = sum(ref.nbytes for ref in _CACHE.values())
    while len(_CACHE) > 1 and (len(_CACHE) > _CACHE_SIZE or total > CACHE_BYTES):
        _, gone = _CACHE.popitem(last=False)
        total -= gone.nbytes


def _evict(cache: OrderedDict, budget: int, keep: int = 0) -> None:
    """Drop the least recently used arrays of ``cache`` until it holds at most ``budget``
    bytes, keeping at least the ``keep`` newest."""
    total = sum(m.nbytes for m in cache.values())
    while len(cache) > keep and total > budget:
        _, gone = cache.popitem(last=False)
        total -= gone.nbytes


def cached_bytes() -> int:
    """Bytes held by the references in the module's cache (see :data:`CACHE_BYTES`)."""
    with _CACHE_LOCK:
        return sum(ref.nbytes for ref in _CACHE.values())


def _array_bytes(value) -> int:
    if isinstance(value, (np.ndarray, BoxMap, PatchMeans)):
        return value.nbytes
    if isinstance(value, (tuple, list)):
        return sum(_array_bytes(v) for v in value)
    if isinstance(value, dict):
        return sum(_array_bytes(v) for v in value.values())
    return 0

# Lab distances are divided by this so one feature unit is a clearly visible colour
# difference (CIE76 delta E of 10).  With the paper's image weight of 0.1 the image term then
# weighs about as much as a neighbour offset of one spacing when colours differ a little and
# decides the match when they differ a lot.
LAB_UNIT = 10.0


def _check_size(shape) -> None:
    """Refuse a reference past :data:`core.limits.MAX_REFERENCE_PIXELS` or ``_SIDE``."""
    h, w = int(shape[0]), int(shape[1])
    if h < 1 or w < 1:
        raise ValueError(f"A reference image needs at least one pixel; got shape {tuple(shape)}.")
    if h * w > MAX_REFERENCE_PIXELS or max(h, w) > MAX_REFERENCE_SIDE:
        raise ValueError(f"The reference is {w} x {h} pixels, more than the limit of "
                         f"{MAX_REFERENCE_PIXELS:,} pixels and {MAX_REFERENCE_SIDE} px a side "
                         "(core.limits); scale it down first.")


def _to_pixels(image: np.ndarray, order: str, out_of_range: str = "error") -> np.ndarray:
    """Normalise an image array to the (H, W, 3) sRGB pixels a :class:`Reference` keeps:
    uint8 for an 8-bit grey or colour image (3 bytes a pixel), float32 in [0, 1] otherwise.

    Grey becomes three equal channels; an alpha channel is composited over white, which is
    how a transparent reference reads on paper.  Float pixels outside [0, 1] are refused,
    or clipped when ``out_of_range`` is ``"clip"``.
    """
    arr = np.asarray(image)
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[:, :, 0]
    if arr.ndim not in (2, 3) or (arr.ndim == 3 and arr.shape[2] not in (3, 4)):
        raise ValueError("A reference image must be (H, W) grey, (H, W, 3) colour or "
                         f"(H, W, 4) colour with alpha; got shape {arr.shape}.")
    _check_size(arr.shape)
    if arr.dtype == np.uint8 and (arr.ndim == 2 or arr.shape[2] == 3):
        # kept as it came: every feature is computed from these bytes, a strip at a time
        data = np.repeat(arr[:, :, None], 3, axis=2) if arr.ndim == 2 else arr
        if order == "bgr":
            data = data[:, :, ::-1]
        return np.array(data, order="C")                 # a copy the caller cannot change
    if arr.dtype == np.uint8 and arr.ndim == 3:
        # an 8-bit image with alpha stays 8-bit: composited over white a strip at a time
        data = _over_white_uint8(arr)
        return np.ascontiguousarray(data[:, :, ::-1]) if order == "bgr" else data
    # one pass into one float32 array (no full-size intermediate)
    if arr.dtype == np.uint8:
        data = np.divide(arr, np.float32(255), dtype=np.float32)
    elif arr.dtype == np.uint16:
        data = np.divide(arr, np.float32(65535), dtype=np.float32)
    elif arr.dtype == bool:
        data = arr.astype(np.float32)
    elif np.issubdtype(arr.dtype, np.floating):
        data = arr.astype(np.float32)
        if not np.all(np.isfinite(data)):
            raise ValueError("The reference image contains NaN or infinite values.")
        lo, hi = float(data.min()), float(data.max())
        if (lo < 0.0 or hi > 1.0) and out_of_range == "error":
            raise ValueError(f"Float reference pixels must lie in [0, 1], these span "
                             f"[{lo:g}, {hi:g}]; scale or tone-map the image, or pass "
                             "out_of_range='clip' to clip it.")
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


def _as_float(values: np.ndarray) -> np.ndarray:
    """``values`` of a reference's pixels as float32 in [0, 1]: 8-bit ones divided into a
    new array, float ones as they are (a read-only view, so no caller changes them)."""
    if values.dtype == np.uint8:
        return np.divide(values, np.float32(255), dtype=np.float32)
    view = values.view()
    view.flags.writeable = False
    return view


class PatchMeans:
    """Mean Lab of square patches of a reference (:meth:`Reference.patch_mean_lab`), read
    from an integral image of a window round the patches, which this reader keeps.

    The window (with a margin for the patches' next moves) is kept until patches leave
    it; when the patches and margin cover more than :data:`INTEGRAL_WINDOW_FRACTION` of
    the image, the whole image's integral is built instead (:attr:`whole`).  Up to
    :data:`DIRECT_PATCHES` points without a whole-image integral are read from crops.
    Float64, so box means stay exact on large images.  The window and its integral are
    replaced as one tuple, so threads sharing a reader never read a mismatched pair.
    """

    def __init__(self, reference: "Reference"):
        self.reference = reference
        # ((r0, c0, r1, c1), integral image of those rows and columns, whole image?)
        self._held: tuple[tuple[int, int, int, int], np.ndarray, bool] | None = None

    @property
    def whole(self) -> bool:
        """Whether the integral image held is the whole image's."""
        held = self._held
        return held is not None and held[2]

    @property
    def nbytes(self) -> int:
        held = self._held
        return 0 if held is None else held[1].nbytes

    def release(self) -> None:
        """Drop the integral image."""
        self._held = None

    def __call__(self, points: np.ndarray, size) -> np.ndarray:
        """(M, 3) float Lab (:data:`LAB_UNIT` units): see :meth:`Reference.patch_mean_lab`."""
        ref = self.reference
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if len(points) <= DIRECT_PATCHES and not self.whole:
            return ref._patch_mean_direct(points, size)
        # points off the image move onto the border; pixels whose centres fall in
        # [x - size/2, x + size/2) x [y - size/2, y + size/2) count
        r0, r1, c0, c1 = ref._box_bounds(points, size)
        ii, (top, left) = self._integral_over(int(r0.min()), int(c0.min()), int(r1.max()),
                                              int(c1.max()))
        area = ((r1 - r0) * (c1 - c0))[:, None]
        r0, r1, c0, c1 = r0 - top, r1 - top, c0 - left, c1 - left
        total = ii[r1, c1] - ii[r0, c1] - ii[r1, c0] + ii[r0, c0]
        return total / area

    def _integral_over(self, top: int, left: int, bottom: int, right: int):
        """The integral image covering rows [top, bottom) and columns [left, right), and
        its origin (row, col)."""
        held = self._held
        if held is not None:
            (r0, c0, r1, c1), ii, _ = held
            if r0 <= top and c0 <= left and bottom <= r1 and right <= c1:
                return ii, (r0, c0)
        h, w = self.reference.shape
        margin_r = max(INTEGRAL_WINDOW_MARGIN, (bottom - top) // 4)
        margin_c = max(INTEGRAL_WINDOW_MARGIN, (right - left) // 4)
        r0, r1 = max(0, top - margin_r), min(h, bottom + margin_r)
        c0, c1 = max(0, left - margin_c), min(w, right + margin_c)
        whole = (r1 - r0) * (c1 - c0) > INTEGRAL_WINDOW_FRACTION * h * w
        if whole:
            r0, c0, r1, c1 = 0, 0, h, w
        self._held = None                       # the old one is not held while this is made
        ii = self._integral(r0, r1, c0, c1)
        self._held = ((r0, c0, r1, c1), ii, whole)
        return ii, (r0, c0)

    def _integral(self, r0: int, r1: int, c0: int, c1: int) -> np.ndarray:
        """(r1 - r0 + 1, c1 - c0 + 1, 3) float64 integral image of the Lab of rows
        [r0, r1) and columns [c0, c1), converted a strip of rows at a time (a float Lab copy
        of a whole 5792 x 2896 window is 200 MB), each strip's sums in float64 straight from
        its float32 Lab, carried on from the strip above (equal to the one-pass integral
        to ~1e-16 relative: the strips only regroup the sums)."""
        ref = self.reference
        ii = np.zeros((r1 - r0 + 1, c1 - c0 + 1, 3), np.float64)
        step = max(1, analysis.STRIP_PIXELS // max(c1 - c0, 1))
        for a in range(r0, r1, step):
            b = min(r1, a + step)
            strip = cv2.integral(ref.lab_crop(a, b, c0, c1), sdepth=cv2.CV_64F)
            np.add(strip[1:], ii[a - r0], out=ii[a - r0 + 1:b - r0 + 1])
        return ii


class PixelWindow:
    """A window of a reference's pixels read as float32 sRGB in [0, 1], shrunk.

    The float copy of a whole 4096 x 4096 reference is 200 MB and took 1.3 s to make,
    only to be shrunk to a few hundred pixels a side.  Area averaging is separable, so the
    window is shrunk across in strips of rows, each converted to float on its own, then
    down: the same averages in float as the whole float image's (to float rounding),
    never the byte rounding a shrunk 8-bit copy would add.

    Parameters
    ----------
    pixels : (H, W, 3) uint8 or float32 array, a view of the reference's pixels
    """

    STRIP_ROWS = 256

    def __init__(self, pixels: np.ndarray):
        if pixels.ndim != 3 or pixels.shape[2] != 3:
            raise ValueError(f"A pixel window is (H, W, 3), got shape {pixels.shape}.")
        self.pixels = pixels
        self.shape = pixels.shape

    def full(self) -> np.ndarray:
        """(H, W, 3) float32: the whole window (see :func:`_as_float`)."""
        return _as_float(self.pixels)

    def shrunk(self, size: tuple[int, int]) -> np.ndarray:
        """(h, w, 3) float32: the window averaged over areas down to ``size`` (w, h), as
        OpenCV's ``INTER_AREA`` resize of :meth:`full` gives it.

        Parameters
        ----------
        size : (w, h) int, at most the window's width and height
        """
        w, h = (int(v) for v in size)
        height, width = self.shape[:2]
        if not (1 <= w <= width and 1 <= h <= height):
            raise ValueError(f"A window of {width} x {height} shrinks to at most its own "
                             f"size, not {w} x {h}.")
        if self.pixels.dtype != np.uint8:
            return cv2.resize(np.ascontiguousarray(self.pixels), (w, h),
                              interpolation=cv2.INTER_AREA)
        across = np.empty((height, w, 3), np.float32)
        for top in range(0, height, self.STRIP_ROWS):
            strip = _as_float(self.pixels[top:top + self.STRIP_ROWS])
            across[top:top + len(strip)] = cv2.resize(strip, (w, len(strip)),
                                                      interpolation=cv2.INTER_AREA)
        return cv2.resize(across, (w, h), interpolation=cv2.INTER_AREA)


def _over_white_uint8(rgba: np.ndarray, rows: int = 512) -> np.ndarray:
    """(H, W, 3) uint8: (H, W, 4) uint8 ``rgba`` composited over white, rounded to the
    nearest level (within half a level of the float composite)."""
    h, w = rgba.shape[:2]
    out = np.empty((h, w, 3), np.uint8)
    for top in range(0, h, rows):
        strip = rgba[top:top + rows].astype(np.uint32)
        alpha = strip[:, :, 3:4]
        mixed = strip[:, :, :3] * alpha + 255 * (255 - alpha) + 127
        out[top:top + rows] = mixed // 255
    return out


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
    # clip before the cast: a float past 9.2e18 would wrap around in int64.  Clipped values
    # are non-negative, so truncation is the floor
    cols = np.clip(points[:, 0], 0, w - 1).astype(np.int64)
    rows = np.clip(points[:, 1], 0, h - 1).astype(np.int64)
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
    if not image.flags.c_contiguous:        # flattening would copy the whole image
        return image[rows, cols]
    h, w = image.shape[:2]
    # one np.take on the flattened pixels: a single contiguous gather
    flat = image.reshape((h * w,) + image.shape[2:])
    return np.take(flat, rows * w + cols, axis=0)


class BoxMap:
    """Mean Lab over a ``size`` x ``size`` box, kept every ``stride`` pixels and read
    bilinearly between them (:meth:`Reference.box_mean_lab`).

    A box mean is smooth at the scale of its box, so a grid half a box apart
    (:data:`BOX_GRID_FRACTION`) holds what the full-resolution map held, in float16 (Lab
    units to within 0.005) at 6 / stride^2 bytes a pixel instead of 12.  The grid is made
    in strips of rows as reads reach them: a fill of a small region of a big reference
    blurs only the rows round the region (a quarter of a second per spacing at 4096 x
    4096 for the whole image); each strip is what one blur of the whole image gives there.

    Attributes
    ----------
    grid : (h, w, 3) float16 array
        The box mean at pixels (``offset + i * stride``, ``offset + j * stride``), in
        :data:`LAB_UNIT` units (every strip made first).
    size, stride, offset : int, pixels
    """

    def __init__(self, grid: np.ndarray, size: int, stride: int, offset: int,
                 make_strip=None, per_strip: int = 0):
        self._grid, self.size, self.stride, self.offset = grid, size, stride, offset
        # make_strip(g0, g1) fills grid rows [g0, g1); None when the grid is complete
        self._make_strip = make_strip
        self._per_strip = max(1, per_strip)
        self._made = np.zeros(-(-grid.shape[0] // self._per_strip), bool)
        if make_strip is None:
            self._made[:] = True
        self._lock = threading.Lock()

    @property
    def nbytes(self) -> int:
        return self._grid.nbytes

    @property
    def grid(self) -> np.ndarray:
        self.make_rows(0, self._grid.shape[0])
        return self._grid

    def make_rows(self, first: int, stop: int) -> None:
        """Make the strips holding grid rows [first, stop)."""
        if self._made.all():
            return
        k0 = max(first, 0) // self._per_strip
        k1 = -(-min(stop, self._grid.shape[0]) // self._per_strip)
        with self._lock:
            for k in np.flatnonzero(~self._made[k0:k1]) + k0:
                g0 = int(k) * self._per_strip
                self._make_strip(g0, min(g0 + self._per_strip, self._grid.shape[0]))
                self._made[k] = True

    def make_pixel_rows(self, top: float, bottom: float) -> "BoxMap":
        """Make the strips that reads of points with y in [top, bottom] (pixels) reach;
        returns the map."""
        gh = self._grid.shape[0]
        g0 = int(np.clip(np.floor((top - 0.5 - self.offset) / self.stride), 0, gh - 1))
        g1 = int(np.clip(np.floor((bottom - 0.5 - self.offset) / self.stride), 0, gh - 1))
        self.make_rows(g0, g1 + 2)
        return self

    def at(self, points: np.ndarray) -> np.ndarray:
        """(M, 3) float64 box means at ``points`` (M, 2) pixels (x, y); points off the
        image read the border."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        gh, gw = self._grid.shape[:2]
        # pixel (r, c) holds the box centred at (c + 0.5, r + 0.5)
        gx = np.clip((points[:, 0] - 0.5 - self.offset) / self.stride, 0.0, gw - 1)
        gy = np.clip((points[:, 1] - 0.5 - self.offset) / self.stride, 0.0, gh - 1)
        c0 = np.minimum(gx.astype(np.intp), max(gw - 2, 0))
        r0 = np.minimum(gy.astype(np.intp), max(gh - 2, 0))
        c1, r1 = np.minimum(c0 + 1, gw - 1), np.minimum(r0 + 1, gh - 1)
        if len(points):
            self.make_rows(int(r0.min()), int(r1.max()) + 1)
        fx, fy = (gx - c0)[:, None], (gy - r0)[:, None]
        flat = self._grid.reshape(-1, 3)
        top_l, top_r, bot_l, bot_r = (np.take(flat, r * gw + c, axis=0).astype(np.float64)
                                      for r, c in ((r0, c0), (r0, c1), (r1, c0), (r1, c1)))
        top = top_l + fx * (top_r - top_l)
        bottom = bot_l + fx * (bot_r - bot_l)
        return top + fy * (bottom - top)


BOX_GRID_FRACTION = 2
"""A box map of side ``size`` is kept every ``max(1, size // BOX_GRID_FRACTION)`` pixels.

Read bilinearly, a grid half a box apart is as close to the exact patch means as the
full-resolution map read at the nearest pixel was (on a photograph, boxes of 8 to 20 px:
median error 0.018-0.029 against 0.016-0.025 Lab units, 99th percentile 0.14-0.22
against 0.17-0.25)."""


class Reference:
    """A reference image with lazily computed, cached features.

    Build it with :meth:`from_array` or :meth:`from_file`.  Pixel coordinates are x to the
    right, y down, origin at the top-left corner of the top-left pixel, so pixel (row r,
    col c) covers x in [c, c+1) and y in [r, r+1).

    Attributes
    ----------
    pixels : (H, W, 3) uint8 or float32 array
        The image as kept: 8-bit sRGB as it came for an 8-bit grey or colour image (3
        bytes a pixel), float32 sRGB in [0, 1] otherwise (alpha already composited over
        white).  Every feature is computed from it, a strip of rows at a time.
    label_source : str
        Where :attr:`labels` come from: ``"user"`` (a label array or image),
        ``"onnx:<file>"`` (a model) or ``"graph-segmentation"`` (the built-in default).

    Notes
    -----
    :meth:`from_array` and :meth:`from_file` return the same object for the same pixels and
    labels (a small cache keyed by content), so analysis is done once per image.

    What :meth:`analyse` keeps is 10-11 bytes a pixel for an 8-bit image: the pixels
    (3), the labels (1-2, uint8 or uint16), L* and its gradient (2 each, float16) and the structure
    tensor on a grid of at most :data:`core.analysis.TENSOR_MAX_SIDE` pixels a side.  The
    full-resolution float maps (:attr:`rgb`, :attr:`lab`, :attr:`tangent`,
    :attr:`coherence`; 4 bytes a pixel a channel) are made only when read; core reads
    points and crops instead (:meth:`lab_at`, :meth:`lab_every`, :meth:`tangent_at`, ...).
    """

    ANALYSED = ("labels", "_lightness_gradient", "_tensor")
    """The features :meth:`analyse` computes, in its order."""

    def __init__(self, rgb: np.ndarray, labels: np.ndarray | None = None):
        if not (isinstance(rgb, np.ndarray) and rgb.ndim == 3 and rgb.shape[2] == 3
                and (np.issubdtype(rgb.dtype, np.floating) or rgb.dtype == np.uint8)):
            raise ValueError("Reference(rgb) takes an (H, W, 3) float RGB array in [0, 1] "
                             "or uint8 RGB; for 16-bit, grey or RGBA images use "
                             "Reference.from_array(image).")
        self.pixels = rgb if rgb.dtype == np.uint8 else rgb.astype(np.float32, copy=False)
        self.label_source = "graph-segmentation" if labels is None else "user"
        if labels is not None:
            labels = np.asarray(labels)
            if labels.shape != rgb.shape[:2]:
                raise ValueError(f"labels must have the image's shape {rgb.shape[:2]}, "
                                 f"got {labels.shape}.")
            if not np.issubdtype(labels.dtype, np.integer):
                raise ValueError(f"labels must be integers, got {labels.dtype}.")
            info = np.iinfo(np.int32)
            if labels.size and (labels.min() < info.min or labels.max() > info.max):
                raise ValueError("labels must fit in 32 bits (at most 2,147,483,647 "
                                 "distinct values); renumber them from 0.")
            labels = labels.astype(np.int32)
            self.__dict__["labels"] = labels

    @classmethod
    def from_array(cls, rgb: np.ndarray, labels: np.ndarray | None = None, *,
                   out_of_range: str = "error") -> "Reference":
        """A reference from an image array in RGB order.

        Parameters
        ----------
        rgb : (H, W), (H, W, 1), (H, W, 3) or (H, W, 4) array
            uint8, uint16, or float in [0, 1]; grey, RGB or RGBA.  At most
            :data:`core.limits.MAX_REFERENCE_PIXELS` pixels and ``MAX_REFERENCE_SIDE`` a side.
        labels : (H, W) int array, optional
        out_of_range : ``"error"`` or ``"clip"``
            What to do with float pixels outside [0, 1] (an HDR image): refuse them, or
            clip them into the range.
        """
        if out_of_range not in ("error", "clip"):
            raise ValueError(f"out_of_range must be 'error' or 'clip', got {out_of_range!r}.")
        rgb = np.asarray(rgb)
        return _cached(_digest(rgb, labels) + out_of_range.encode(),
                       lambda: cls(_to_pixels(rgb, "rgb", out_of_range), labels))
    @classmethod
    def from_file(cls, path, labels=None) -> "Reference":
        """A reference read from an image file (PNG, JPEG, TIFF, ...; 8 or 16 bit).

        Parameters
        ----------
        path : str or Path
            The image file, grey, RGB or RGBA (alpha is dropped).
        labels : (H, W) int array or str or Path, optional
            Labels of one's own, or the path of a label image (see
            :func:`core.analysis.load_label_image`); the built-in segmentation otherwise.

        Returns
        -------
        Reference

        Raises
        ------
        ValueError
            If the file is missing or not an image OpenCV reads, or past the size limits.
        """
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"Reference image {str(path)!r} does not exist; check the path.")
        data = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if data is None:
            raise ValueError(f"OpenCV could not read {str(path)!r} as an image; "
                             "save it as PNG or JPEG.")
        if isinstance(labels, (str, Path)):
            labels = analysis.load_label_image(labels, data.shape[:2])
        if data.ndim == 3 and data.shape[2] == 4:
            data = data[:, :, [2, 1, 0, 3]]  # BGRA -> RGBA
        elif data.ndim == 3:
            data = data[:, :, 2::-1] if data.shape[2] >= 3 else data
        return cls.from_array(data, labels)

    def with_labels(self, labels) -> "Reference":
        """The same image with other labels.

        Parameters
        ----------
        labels : (H, W) int array, str, Path or OnnxSegmenter
            The labels, a label image's path, or a segmentation model run on this image.

        Returns
        -------
        Reference
            A new reference (features are computed again, lazily).
        """
        if isinstance(labels, analysis.OnnxSegmenter):
            ref = Reference.from_array(self.pixels, labels(self._float_rgb()))
            ref.label_source = f"onnx:{labels.path.name}"
            return ref
        if isinstance(labels, (str, Path)):
            labels = analysis.load_label_image(labels, self.shape)
        return Reference.from_array(self.pixels, labels)

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) in pixels."""
        return self.pixels.shape[:2]

    @cached_property
    def rgb(self) -> np.ndarray:
        """(H, W, 3) float32 sRGB in [0, 1] (alpha composited over white).

        Made on first read from :attr:`pixels` (12 bytes a pixel for an 8-bit image) and
        kept; :meth:`rgb_at` reads points without it.
        """
        return self._float_rgb()

    def _float_rgb(self) -> np.ndarray:
        if "rgb" in self.__dict__ or self.pixels.dtype != np.uint8:
            return self.__dict__.get("rgb", self.pixels)         # a float image is its own
        return _as_float(self.pixels)

    def rgb_crop(self, rows: slice, cols: slice) -> np.ndarray:
        """(h, w, 3) float32 sRGB in [0, 1] of the window ``pixels[rows, cols]``, made from
        that window alone and not kept (a read-only view of a float image's own pixels)."""
        return _as_float(self.pixels[rows, cols])

    def rgb_window(self, rows: slice, cols: slice) -> "PixelWindow":
        """The window ``pixels[rows, cols]``, to be read as float sRGB shrunk
        (:class:`PixelWindow`): no float copy of the whole window is made."""
        return PixelWindow(self.pixels[rows, cols])

    def rgb_at(self, points: np.ndarray) -> np.ndarray:
        """(M, 3) float32 sRGB in [0, 1] at the pixel under each point (M, 2) (x, y)."""
        return _as_float(sample_nearest(self.pixels,
                                        np.asarray(points, np.float64).reshape(-1, 2)))

    @property
    def mean_rgb(self) -> np.ndarray:
        """(3,) float64 mean sRGB in [0, 1] over the image."""
        mean = self.pixels.reshape(-1, 3).mean(axis=0, dtype=np.float64)
        return mean / 255.0 if self.pixels.dtype == np.uint8 else mean

    @cached_property
    def labels(self) -> np.ndarray:
        """(H, W) integer semantic labels: the caller's (int32), or the built-in
        segmentation's (uint8 or uint16 when they fit; see
        :func:`core.analysis.graph_segmentation`)."""
        return analysis.graph_segmentation(self.pixels)

    @cached_property
    def _lightness_gradient(self) -> tuple[np.ndarray, np.ndarray]:
        return analysis.lightness_and_gradient(self.pixels)

    @property
    def lightness(self) -> np.ndarray:
        """(H, W) float16 CIE L* in [0, 100] (to within 0.03; cast it before arithmetic
        that needs more)."""
        return self._lightness_gradient[0]

    @property
    def gradient(self) -> np.ndarray:
        """(H, W) float16 |grad L*| in L* units per pixel (Gaussian derivative, 1 px)."""
        return self._lightness_gradient[1]

    @cached_property
    def _tensor(self) -> np.ndarray:
        return analysis.smoothed_tensor(self.pixels)

    @cached_property
    def tangent(self) -> np.ndarray:
        """(H, W) float32 edge tangent angle in radians, (-pi/2, pi/2], axial.

        Made from the structure tensor on first read and kept (4 bytes a pixel);
        :meth:`tangent_at` reads points without it."""
        return analysis.tensor_eigen(self._tensor, self.shape, want=("angle",))[0]

    @cached_property
    def coherence(self) -> np.ndarray:
        """(H, W) float32 anisotropy of the structure tensor in [0, 1] (made on first read,
        as :attr:`tangent`)."""
        return analysis.tensor_eigen(self._tensor, self.shape, want=("coherence",))[0]

    def tangent_at(self, points: np.ndarray) -> np.ndarray:
        """(M,) float32 :attr:`tangent` at the pixel under each point (M, 2) (x, y)."""
        return self._eigen_at(points)[0]

    def coherence_at(self, points: np.ndarray) -> np.ndarray:
        """(M,) float32 :attr:`coherence` at the pixel under each point (M, 2) (x, y)."""
        return self._eigen_at(points)[1]

    def _eigen_at(self, points):
        rows, cols = clamp_to_image(np.asarray(points, np.float64).reshape(-1, 2), self.shape)
        return analysis.tensor_eigen_at(self._tensor, self.shape, rows, cols)

    def analyse(self) -> "Reference":
        """Compute every feature now (the first suggestion then costs no analysis)."""
        for name in self.ANALYSED:
            getattr(self, name)
        return self

    @cached_property
    def lab(self) -> np.ndarray:
        """(H, W, 3) float32 CIELAB (L in [0, 100]), divided by :data:`LAB_UNIT`.

        Made on first read and kept (12 bytes a pixel); core reads :meth:`lab_crop`,
        :meth:`lab_every` and :meth:`box_mean_lab` instead."""
        h, w = self.shape
        lab = np.empty((h, w, 3), np.float32)
        step = max(1, analysis.STRIP_PIXELS // max(w, 1))
        for y0 in range(0, h, step):
            lab[y0:y0 + step] = self.lab_crop(y0, min(h, y0 + step), 0, w)
        return lab

    def lab_crop(self, top: int, bottom: int, left: int, right: int) -> np.ndarray:
        """(bottom - top, right - left, 3) float32 :attr:`lab` of rows [top, bottom) and
        columns [left, right), converted from the pixels unless :attr:`lab` exists."""
        if "lab" in self.__dict__:
            return self.__dict__["lab"][top:bottom, left:right]
        lab = analysis.lab_of(self.pixels[top:bottom, left:right])
        return np.divide(lab, np.float32(LAB_UNIT), out=lab)

    def lab_every(self, step: int) -> np.ndarray:
        """``lab[::step, ::step]`` (a new float32 array), converted from those pixels only."""
        step = max(int(step), 1)
        if "lab" in self.__dict__:
            return self.__dict__["lab"][::step, ::step].copy()
        lab = analysis.lab_of(self.pixels[::step, ::step])
        return np.divide(lab, np.float32(LAB_UNIT), out=lab)

    def box_mean_lab(self, size: int, rows: tuple[float, float] | None = None) -> BoxMap:
        """:class:`BoxMap` of the mean Lab over a ``size`` x ``size`` box at each pixel.

        ``size`` is the box's side in pixels (>= 1; the synthesis uses the spacing R).
        The map is kept every ``max(1, size // BOX_GRID_FRACTION)`` pixels, float16.
        Cached per size, least recently used first out past :data:`BOX_CACHE_BYTES`;
        reading it at a pixel of its grid gives what :meth:`patch_mean_lab` gives for a
        point at that pixel's centre, except that boxes are clipped (not shifted) at the
        border; between grid pixels it is interpolated bilinearly.  ``rows`` (top, bottom),
        pixels: only the strips that points in those rows read are made now, the others
        when a read reaches them; default: all.
        """
        size = max(int(size), 1)
        cache = self.__dict__.setdefault("_box_cache", OrderedDict())
        with _BOX_LOCK:
            box = cache.get(size)
            if box is not None:
                cache.move_to_end(size)
        if box is None:
            box = self._new_box_map(size, cache)
        return box.make_pixel_rows(*rows) if rows is not None \
            else box.make_pixel_rows(0.0, float(self.shape[0]))

    def _new_box_map(self, size: int, cache) -> BoxMap:
        h, w = self.shape
        stride = max(1, size // BOX_GRID_FRACTION)
        offset = (stride - 1) // 2
        rows = np.arange(offset, h, stride)
        cols = np.arange(offset, w, stride)
        with _BOX_LOCK:
            # make room first: the maps evicted for this one are not held while it is made
            _evict(cache, BOX_CACHE_BYTES - len(rows) * len(cols) * 6)
        # untouched rows cost no memory until their strip is made
        grid = np.empty((len(rows), len(cols), 3), np.float16)
        # a strip of grid rows at a time, each blurred with the rows its boxes reach: the
        # same means as one blur of the whole image, without its full-size Lab and map
        halo = size // 2 + 1
        # quarter strips: this runs on the second core while a fill holds its own arrays
        per_strip = max(1, analysis.STRIP_PIXELS // (4 * max(w, 1) * stride))
        ref = weakref.ref(self)             # the map sits in this reference's cache

        def make_strip(g0: int, g1: int) -> None:
            me = ref()
            if me is None:
                raise RuntimeError("The reference of this box map is gone; read a map the "
                                   "reference gives now (Reference.box_mean_lab).")
            y0, y1 = int(rows[g0]), int(rows[g1 - 1]) + 1
            a, b = max(0, y0 - halo), min(h, y1 + halo)
            blurred = cv2.blur(me.lab_crop(a, b, 0, w), (size, size),
                               borderType=cv2.BORDER_REFLECT)
            grid[g0:g1] = blurred[rows[g0:g1] - a][:, cols]

        box = BoxMap(grid, size, stride, offset, make_strip, per_strip)
        with _BOX_LOCK:
            box = cache.setdefault(size, box)
            cache.move_to_end(size)
            _evict(cache, BOX_CACHE_BYTES, keep=1)
        return box

    @property
    def box_cache_bytes(self) -> int:
        """Bytes of the box-filtered Lab maps this reference holds now."""
        return _array_bytes(self.__dict__.get("_box_cache", {}))

    @property
    def nbytes(self) -> int:
        """Bytes of the pixels and of every feature computed so far (caches included)."""
        # a float image's rgb is its pixels: counted once
        return sum(_array_bytes(v) for k, v in list(self.__dict__.items())
                   if not (k == "rgb" and v is self.__dict__.get("pixels")))

    def _box_bounds(self, points: np.ndarray, size):
        h, w = self.shape
        half = np.maximum(np.broadcast_to(np.asarray(size, dtype=np.float64),
                                          (len(points),)), 1.0) / 2.0
        x = np.clip(points[:, 0], 0.0, w - 1e-6)
        y = np.clip(points[:, 1], 0.0, h - 1e-6)
        c0 = np.clip(np.ceil(x - half - 0.5).astype(np.int64), 0, w - 1)
        c1 = np.clip(np.floor(x + half - 0.5).astype(np.int64) + 1, c0 + 1, w)
        r0 = np.clip(np.ceil(y - half - 0.5).astype(np.int64), 0, h - 1)
        r1 = np.clip(np.floor(y + half - 0.5).astype(np.int64) + 1, r0 + 1, h)
        return r0, r1, c0, c1

    def _patch_mean_direct(self, points: np.ndarray, size) -> np.ndarray:
        # a few points: crop and average, no integral image needed
        r0, r1, c0, c1 = self._box_bounds(points, size)
        out = np.empty((len(points), 3))
        for i in range(len(points)):
            crop = self.lab_crop(r0[i], r1[i], c0[i], c1[i])
            out[i] = crop.reshape(-1, 3).mean(axis=0, dtype=np.float64)
        return out

    def patch_means(self) -> "PatchMeans":
        """A reader of patch means (:meth:`patch_mean_lab`) that keeps its integral image
        for as long as the caller keeps the reader: a fill reads every iteration."""
        return PatchMeans(self)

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
        # the reference keeps a window's integral image between calls, never the whole
        # image's (24 bytes a pixel: 400 MB at the add-on's largest reference, held for
        # good after one fill of a wide region); a fill keeps its own (patch_means)
        reader = self.__dict__.get("_patch_means")
        if reader is None:
            reader = self.__dict__.setdefault("_patch_means", PatchMeans(self))
        out = reader(points, size)
        if reader.whole:
            reader.release()
        return out
