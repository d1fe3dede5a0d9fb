"""Reference-image analysis: lightness, gradient, edge tangent field, semantic labels.

Everything here takes and returns numpy arrays; :class:`core.Reference` calls these lazily
and caches the results per image content.
"""

from __future__ import annotations

import atexit
import os
import threading
from pathlib import Path

import cv2
import numpy as np

__all__ = [
    "GRADIENT_SIGMA",
    "gradient_magnitude",
    "lab_of",
    "lightness_and_gradient",
    "smoothed_tensor",
    "tangent_field",
    "tensor_eigen",
    "tensor_eigen_at",
    "tensor_sigma",
    "graph_segmentation",
    "load_label_image",
    "OnnxSegmenter",
]

GRADIENT_SIGMA = 1.0
"""Gaussian derivative scale, in pixels, for the gradient and the structure tensor."""

TENSOR_MAX_SIDE = 1024
"""The structure tensor is computed on a copy at most this many pixels on its long side."""

STRIP_PIXELS = 1 << 20
"""Pixels processed at once where a full-size float temporary of a large reference would
otherwise be made (the upsampled tensor field, the quantised copy for segmentation)."""


def _build_lab_tables() -> None:
    cv2.cvtColor(np.zeros((1, 1, 3), np.float32), cv2.COLOR_RGB2Lab)


# OpenCV builds its tables for Lab conversion at the first one a process makes, which costs
# as much as converting a large image.  A thread started at import builds them while the
# rest of core (scipy above all) is imported: cv2 lets go of the GIL, and this is the
# first module core imports.  A fork first waits for it, so no child inherits tables half
# built; so does the interpreter's exit, since a thread killed inside OpenCV's C++ aborts
# the process.
_LAB_TABLES = threading.Thread(target=_build_lab_tables, name="autostroke-lab-tables",
                               daemon=True)
_LAB_TABLES.start()
os.register_at_fork(before=_LAB_TABLES.join)
atexit.register(_LAB_TABLES.join)


def gradient_magnitude(lightness: np.ndarray, sigma: float = GRADIENT_SIGMA) -> np.ndarray:
    """|grad L*| after a Gaussian blur, in L* units per pixel.

    Parameters
    ----------
    lightness : (H, W) float array, L* in [0, 100]
    sigma : float, pixels

    Returns
    -------
    (H, W) float32 array.  A sharp black-to-white edge peaks near 100 / (sigma sqrt(2 pi)),
    about 40 at sigma = 1.
    """
    lightness = lightness.astype(np.float32, copy=False)
    h, w = lightness.shape
    out = np.empty((h, w), np.float32)
    # a strip of rows at a time, each read with enough rows around it for the blur and the
    # derivative to see what they see on the whole image: the same values, without four
    # full-size temporaries
    halo = int(np.ceil(4 * sigma)) + 2
    step = max(1, STRIP_PIXELS // max(w, 1))
    for y0 in range(0, h, step):
        y1 = min(h, y0 + step)
        a, b = max(0, y0 - halo), min(h, y1 + halo)
        out[y0:y1] = _gradient_rows(lightness[a:b], sigma)[y0 - a:y1 - a]
    return out


def lab_of(pixels: np.ndarray) -> np.ndarray:
    """CIELAB of an image block, float32 (L in [0, 100]).

    Parameters
    ----------
    pixels : (h, w, 3) uint8 (0..255 read as [0, 1]) or float32 RGB in [0, 1]

    Returns
    -------
    (h, w, 3) float32 array: the value of every pixel does not depend on the block it is
    converted in.
    """
    if pixels.dtype == np.uint8:
        # a fresh float copy: converted in place, so a block costs one float array
        scaled = np.divide(pixels, np.float32(255), dtype=np.float32)
        return cv2.cvtColor(scaled, cv2.COLOR_RGB2Lab, dst=scaled)
    return cv2.cvtColor(np.ascontiguousarray(pixels, np.float32), cv2.COLOR_RGB2Lab)


def lightness_and_gradient(pixels: np.ndarray, sigma: float = GRADIENT_SIGMA,
                           dtype=np.float16) -> tuple[np.ndarray, np.ndarray]:
    """L* and :func:`gradient_magnitude` of it, from RGB pixels, a strip of rows at a time.

    Parameters
    ----------
    pixels : (H, W, 3) uint8 or float32 RGB (as :func:`lab_of`)
    sigma : float, pixels
    dtype : the stored dtype of both maps
        float16 by default: L* to within 0.03 and the gradient to within 0.02 L*/pixel
        (half a unit in float16's last place), at 2 bytes a pixel each; computed in float32.

    Returns
    -------
    lightness : (H, W) array, L* in [0, 100]
    gradient : (H, W) array, L* per pixel
    """
    h, w = pixels.shape[:2]
    lightness = np.empty((h, w), dtype)
    gradient = np.empty((h, w), dtype)
    halo = int(np.ceil(4 * sigma)) + 2
    step = max(1, STRIP_PIXELS // max(w, 1))
    for y0 in range(0, h, step):
        y1 = min(h, y0 + step)
        a, b = max(0, y0 - halo), min(h, y1 + halo)
        light = cv2.extractChannel(lab_of(pixels[a:b]), 0)
        _store(lightness[y0:y1], light[y0 - a:y1 - a])
        _store(gradient[y0:y1], _gradient_rows(light, sigma)[y0 - a:y1 - a])
    return lightness, gradient


def _store(out: np.ndarray, values: np.ndarray) -> None:
    """``out[...] = values`` (float32 values), through OpenCV's conversion when ``out`` is
    float16: the same rounding as numpy's, five times faster."""
    if out.dtype == np.float16:
        out[...] = cv2.convertFp16(np.ascontiguousarray(values)).view(np.float16)
    else:
        out[...] = values


def _gradient_rows(lightness: np.ndarray, sigma: float) -> np.ndarray:
    blurred = cv2.GaussianBlur(lightness, (0, 0), sigma)
    gx = cv2.Sobel(blurred, cv2.CV_32F, 1, 0, ksize=3, scale=1 / 8)
    gy = cv2.Sobel(blurred, cv2.CV_32F, 0, 1, ksize=3, scale=1 / 8)
    return cv2.magnitude(gx, gy)


def tensor_sigma(shape: tuple[int, int]) -> float:
    """Smoothing scale of the structure tensor: 1% of the long side, at least 2 pixels.

    Hatching follows forms, not pixel noise, so the flow is smoothed over about a
    hundredth of the picture (5 px on a 512 px reference, 20 px on 2048 px).
    """
    return max(2.0, 0.01 * max(shape))


def tangent_field(rgb: np.ndarray, sigma_t: float | None = None,
                  sigma_d: float = GRADIENT_SIGMA) -> tuple[np.ndarray, np.ndarray]:
    """Edge tangent field from the smoothed structure tensor (Kyprianidis et al. 2011).

    Parameters
    ----------
    rgb : (H, W, 3) float array in [0, 1], or uint8
    sigma_t : float, pixels, optional
        Tensor smoothing; default :func:`tensor_sigma`.
    sigma_d : float, pixels
        Derivative scale.

    Returns
    -------
    angle : (H, W) float32 array, radians in (-pi/2, pi/2]
        Direction of the minor eigenvector: along edges, across the gradient.  Axial: the
        angle and the angle + pi are the same direction.
    coherence : (H, W) float32 array in [0, 1]
        ((l1 - l2) / (l1 + l2))^2: 1 along a clean edge, 0 in flat or isotropic areas.

    Notes
    -----
    :func:`smoothed_tensor` then :func:`tensor_eigen`: images larger than
    :data:`TENSOR_MAX_SIDE` are analysed on a reduced copy and the smoothed tensor is
    interpolated back before the eigen-analysis.
    """
    tensor = smoothed_tensor(rgb, sigma_t, sigma_d)
    return tensor_eigen(tensor, rgb.shape[:2])


def smoothed_tensor(rgb: np.ndarray, sigma_t: float | None = None,
                    sigma_d: float = GRADIENT_SIGMA) -> np.ndarray:
    """The structure tensor smoothed at ``sigma_t``, on a copy of at most
    :data:`TENSOR_MAX_SIDE` pixels a side.

    Parameters
    ----------
    rgb : (H, W, 3) float array in [0, 1], or uint8 (0..255 read as [0, 1])
    sigma_t, sigma_d : float, pixels (as :func:`tangent_field`)

    Returns
    -------
    (3, h, w) float32 array: the entries E = sum gx^2, F = sum gx gy, G = sum gy^2 over the
    three channels, on the reduced grid (``h, w`` = the image's shape times
    ``min(1, TENSOR_MAX_SIDE / max(H, W))``).  :func:`tensor_eigen` and
    :func:`tensor_eigen_at` read it back at the image's pixels.
    """
    h, w = rgb.shape[:2]
    sigma_t = tensor_sigma((h, w)) if sigma_t is None else float(sigma_t)
    # derivatives and smoothing on a copy of at most TENSOR_MAX_SIDE pixels: the flow is
    # smooth at the scale of sigma_t, far coarser than that copy's pixels
    scale = min(1.0, TENSOR_MAX_SIDE / max(h, w))
    img = rgb
    if scale < 1.0:
        # an 8-bit image is reduced as it is (a float copy of it would be 12 bytes a pixel)
        img = cv2.resize(img, (max(1, round(w * scale)), max(1, round(h * scale))),
                         interpolation=cv2.INTER_AREA)
    if img.dtype == np.uint8:
        img = np.divide(img, np.float32(255), dtype=np.float32)
    else:
        img = img.astype(np.float32, copy=False)      # cv2 below never writes into it
    img = cv2.GaussianBlur(img, (0, 0), max(sigma_d * scale, 0.5))
    gx = cv2.Sobel(img, cv2.CV_32F, 1, 0, ksize=3, scale=1 / 8)
    gy = cv2.Sobel(img, cv2.CV_32F, 0, 1, ksize=3, scale=1 / 8)
    # channel sums written out as two adds: no reduction over a length-3 axis
    tensor = np.empty((3,) + gx.shape[:2], np.float32)
    for out, (a, b) in zip(range(3), ((gx, gx), (gx, gy), (gy, gy))):
        plane = a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]
        tensor[out] = cv2.GaussianBlur(plane, (0, 0), sigma_t * scale)
    return tensor


def _linear_positions(full: int, small: int):
    """cv2.resize's INTER_LINEAR sample positions from ``small`` to ``full`` pixels: the
    lower source index, the upper one, and the weight of the upper one, per output pixel."""
    src = (np.arange(full, dtype=np.float64) + 0.5) * (small / full) - 0.5
    src = np.clip(src, 0.0, small - 1)
    i0 = np.minimum(np.floor(src).astype(np.intp), small - 1)
    i1 = np.minimum(i0 + 1, small - 1)
    return i0, i1, (src - i0).astype(np.float32)


def tensor_eigen(tensor: np.ndarray, shape: tuple[int, int], *, want=("angle", "coherence")):
    """Tangent angle and coherence at every pixel of an image of ``shape`` (H, W), from the
    :func:`smoothed_tensor` ``tensor`` (3, h, w) interpolated bilinearly.

    ``want`` names the fields returned, in that order (each (H, W) float32): asking for
    one field keeps the other's full-size array from being made.
    """
    h, w = shape
    small_h, small_w = tensor.shape[1:]
    fields = {name: np.empty((h, w), np.float32) for name in ("angle", "coherence")
              if name in want}
    angle, coherence = fields.get("angle"), fields.get("coherence")
    if (small_h, small_w) == (h, w):
        _eigen_into(tensor[0], tensor[1], tensor[2], angle, coherence)
        return tuple(fields[name] for name in want)
    # bilinear upsampling is separable: widen the small tensor to the full width once, then
    # interpolate rows and take eigenvectors a strip at a time, so the full-size tensor and
    # its temporaries never exist at once (at 8192 x 4096 they would take gigabytes)
    wide = [cv2.resize(np.ascontiguousarray(plane), (w, small_h),
                       interpolation=cv2.INTER_LINEAR) for plane in tensor]
    row0, row1, frac = _linear_positions(h, small_h)
    frac = frac[:, None]
    step = max(1, STRIP_PIXELS // max(w, 1))
    for y0 in range(0, h, step):
        y1 = min(h, y0 + step)
        t = frac[y0:y1]
        planes = []
        for plane in wide:
            lo = plane[row0[y0:y1]]
            hi = plane[row1[y0:y1]]
            hi -= lo
            hi *= t
            lo += hi
            planes.append(lo)
        _eigen_into(*planes, None if angle is None else angle[y0:y1],
                    None if coherence is None else coherence[y0:y1])
    return tuple(fields[name] for name in want)


def tensor_eigen_at(tensor: np.ndarray, shape: tuple[int, int], rows: np.ndarray,
                    cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """What :func:`tensor_eigen` gives at the pixels (``rows``, ``cols``) (M,) only.

    Returns
    -------
    angle, coherence : (M,) float32 arrays (within float rounding of the full fields)
    """
    h, w = shape
    small_h, small_w = tensor.shape[1:]
    rows = np.asarray(rows, np.intp)
    cols = np.asarray(cols, np.intp)
    if (small_h, small_w) == (h, w):
        planes = [plane[rows, cols] for plane in tensor]
    else:
        r0, r1, fr = _linear_positions(h, small_h)
        c0, c1, fc = _linear_positions(w, small_w)
        r0, r1, fr, c0, c1, fc = r0[rows], r1[rows], fr[rows], c0[cols], c1[cols], fc[cols]
        planes = []
        for plane in tensor:
            top = plane[r0, c0] + fc * (plane[r0, c1] - plane[r0, c0])
            bottom = plane[r1, c0] + fc * (plane[r1, c1] - plane[r1, c0])
            planes.append((top + fr * (bottom - top)).astype(np.float32))
    angle = np.empty(len(rows), np.float32)
    coherence = np.empty(len(rows), np.float32)
    _eigen_into(*planes, angle, coherence)
    return angle, coherence


def _eigen_into(e: np.ndarray, f: np.ndarray, g: np.ndarray, angle: np.ndarray | None,
                coherence: np.ndarray | None) -> None:
    """Tangent angle and coherence of the tensor entries E, F, G, written in place (either
    output may be None: it is then not computed)."""
    # the major eigenvector (across edges) lies at 0.5 atan2(2F, E - G); the tangent, 90
    # degrees off, at 0.5 atan2(-2F, G - E), which is already in (-pi/2, pi/2].  Two
    # scratch arrays and in-place passes: the strips are large and fresh memory is slow.
    across = np.subtract(g, e)
    twice_f = np.multiply(f, np.float32(-2))
    total = np.add(e, g)
    flat = total <= 1e-12
    if angle is not None:
        np.arctan2(twice_f, across, out=angle)
        angle *= np.float32(0.5)
        if flat.any():
            angle[flat] = np.float32(np.pi / 2)
    if coherence is None:
        return
    # coherence ((l1 - l2) / (l1 + l2))^2 = ((E - G)^2 + 4 F^2) / (E + G)^2
    np.multiply(across, across, out=coherence)
    np.multiply(twice_f, twice_f, out=twice_f)
    coherence += twice_f
    np.maximum(total, np.float32(1e-12), out=total)
    np.multiply(total, total, out=total)
    np.divide(coherence, total, out=coherence)
    if flat.any():
        coherence[flat] = 0.0


def graph_segmentation(rgb: np.ndarray, *, max_side: int = 384, k: float = 400.0,
                       sigma: float = 0.8, min_fraction: float = 0.002) -> np.ndarray:
    """Unsupervised segmentation into regions (Felzenszwalb-Huttenlocher graph cut).

    The default label source when no label image or model is given: it needs no model
    weights, runs in about a tenth of a second, and its segments follow colour boundaries
    the way a semantic region usually does (``bench/bench_segmentation.py`` compares it
    with SLIC superpixels and mean-shift clustering).

    Parameters
    ----------
    rgb : (H, W, 3) float array in [0, 1], or uint8
    max_side : int
        The image is segmented at this long side at most, then labels are resized back.
    k : float
        Scale of observation: larger gives larger segments.
    sigma : float
        Pre-smoothing of the graph cut, in working pixels.
    min_fraction : float
        Smallest segment, as a fraction of the working image's area.

    Returns
    -------
    (H, W) array of labels 0..n-1, in the smallest of uint8, uint16 and int32 that holds
    them (uint16 at most at the default ``max_side``).
    """
    h, w = rgb.shape[:2]
    scale = min(1.0, max_side / max(h, w))
    work = rgb if rgb.dtype == np.uint8 else _to_uint8(rgb)
    if scale < 1.0:
        work = cv2.resize(work, (max(1, round(w * scale)), max(1, round(h * scale))),
                          interpolation=cv2.INTER_AREA)
    # BGR for OpenCV, after the resize: a reversed view is copied whole by cv2
    work = np.ascontiguousarray(work[:, :, ::-1])
    min_size = max(4, int(min_fraction * work.shape[0] * work.shape[1]))
    seg = cv2.ximgproc.segmentation.createGraphSegmentation(sigma=sigma, k=k,
                                                            min_size=min_size)
    labels = seg.processImage(work)
    # one or two bytes a pixel where the labels fit (cv2 resizes uint8 and uint16 nearest)
    most = int(labels.max(initial=0))
    labels = labels.astype(np.uint8 if most < 2 ** 8 else np.uint16 if most < 2 ** 16
                           else np.int32)
    if scale < 1.0:
        labels = cv2.resize(labels, (w, h), interpolation=cv2.INTER_NEAREST)
    return labels


def _to_uint8(rgb: np.ndarray) -> np.ndarray:
    """(H, W, C) float in [0, 1] to uint8 by truncation, ``(clip(rgb) * 255).astype(uint8)``,
    a strip of rows at a time so a large image needs no full-size float temporaries."""
    out = np.empty(rgb.shape, np.uint8)
    step = max(1, STRIP_PIXELS // max(rgb.shape[1], 1))
    buffer = np.empty((step,) + rgb.shape[1:], np.result_type(rgb.dtype, np.float32))
    for y0 in range(0, rgb.shape[0], step):
        strip = buffer[:len(rgb[y0:y0 + step])]
        np.clip(rgb[y0:y0 + step], 0, 1, out=strip)
        strip *= 255
        out[y0:y0 + step] = strip
    return out


def load_label_image(path, shape: tuple[int, int] | None = None) -> np.ndarray:
    """Read a user label image: an index PNG (one channel) or a colour-coded PNG.

    Parameters
    ----------
    path : str or Path
    shape : (H, W), optional
        The reference's shape.  A label image of another size but the same aspect ratio
        is resized with nearest-neighbour sampling; another aspect ratio is an error.

    Returns
    -------
    (H, W) int32 array.  Index images keep their values; colour images get one label per
    distinct colour, numbered in order of first appearance in raster order.

    References
    ----------
    The paper, "Our Approach" > "Inference": the label term of the region, from any
    segmentation (here the user's own).

    Examples
    --------
    >>> import tempfile, cv2, numpy as np
    >>> path = tempfile.mkdtemp() + "/labels.png"
    >>> colours = np.zeros((4, 6, 3), np.uint8); colours[:, 3:] = (0, 0, 255)
    >>> _ = cv2.imwrite(path, colours)
    >>> load_label_image(path, shape=(8, 12))[::4, ::3].tolist()   # resized, nearest
    [[0, 0, 1, 1], [0, 0, 1, 1]]
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"Label image {str(path)!r} does not exist; check the path.")
    data = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if data is None:
        raise ValueError(f"OpenCV could not read {str(path)!r}; save the labels as PNG.")
    if data.ndim == 3 and data.shape[2] == 1:
        data = data[:, :, 0]
    if data.ndim == 3:
        colours = data[:, :, :3].reshape(-1, 3)
        _, first, inverse = np.unique(colours, axis=0, return_index=True, return_inverse=True)
        # renumber by first appearance so labels do not depend on colour values
        order = np.argsort(np.argsort(first))
        labels = order[inverse.ravel()].reshape(data.shape[:2]).astype(np.int32)
    else:
        labels = data.astype(np.int32)
    if shape is not None and labels.shape != tuple(shape):
        h, w = labels.shape
        if abs(h * shape[1] - w * shape[0]) > max(h, w, *shape):
            raise ValueError(f"The label image is {w} x {h} but the reference is "
                             f"{shape[1]} x {shape[0]}; make them the same size.")
        labels = cv2.resize(labels, (shape[1], shape[0]), interpolation=cv2.INTER_NEAREST)
    return labels


class OnnxSegmenter:
    """A user-chosen ONNX segmentation model, run with OpenCV's dnn module.

    Parameters
    ----------
    path : str or Path
        The ``.onnx`` file.  It must take one image tensor (1, 3, H, W) and return class
        scores (1, C, h, w); labels are the argmax over C, resized to the reference.
    input_size : (width, height)
        The size the image is resized to before the model.
    mean : (3,) floats, RGB, in 0..255
        Subtracted after scaling.
    scale : float
        Multiplies the 0..255 pixel values (1/255 for models trained on [0, 1] input).

    References
    ----------
    The paper, "Our Approach" > "Inference" (labels from a segmentation model).

    Examples
    --------
    A missing file is refused with what to do (a real model runs through
    ``Reference.with_labels``):

    >>> OnnxSegmenter("no_such_model.onnx")
    Traceback (most recent call last):
    ...
    ValueError: Segmentation model 'no_such_model.onnx' does not exist; choose an .onnx file or leave the model empty to use the built-in segmentation.
    """

    def __init__(self, path, input_size: tuple[int, int] = (512, 512),
                 mean=(0.0, 0.0, 0.0), scale: float = 1 / 255):
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"Segmentation model {str(path)!r} does not exist; choose an "
                             ".onnx file or leave the model empty to use the built-in "
                             "segmentation.")
        try:
            self.net = cv2.dnn.readNetFromONNX(str(path))
        except cv2.error as exc:
            raise ValueError(f"OpenCV could not load {str(path)!r} as an ONNX model "
                             f"({_first_line(exc)}); export the model again with a "
                             "standard opset, or leave the model empty.") from exc
        self.path = path
        self.input_size = (int(input_size[0]), int(input_size[1]))
        self.mean = tuple(float(m) for m in mean)
        self.scale = float(scale)

    def __call__(self, rgb: np.ndarray) -> np.ndarray:
        """Labels (H, W) int32 for an (H, W, 3) float RGB image in [0, 1]."""
        h, w = rgb.shape[:2]
        img = (np.clip(rgb, 0, 1) * 255).astype(np.float32)
        blob = cv2.dnn.blobFromImage(img, self.scale, self.input_size, self.mean,
                                     swapRB=False, crop=False)
        try:
            self.net.setInput(blob)
            out = self.net.forward()
        except cv2.error as exc:
            raise ValueError(f"The segmentation model {self.path.name!r} failed to run "
                             f"({_first_line(exc)}); it must take a (1, 3, H, W) image "
                             "and return (1, C, h, w) class scores.") from exc
        if out.ndim != 4 or out.shape[0] != 1:
            raise ValueError(f"The segmentation model returned shape {out.shape}; "
                             "expected (1, C, h, w) class scores.")
        labels = out[0].argmax(axis=0).astype(np.int32)
        return cv2.resize(labels, (w, h), interpolation=cv2.INTER_NEAREST)


def _first_line(exc: Exception) -> str:
    text = str(exc).strip().splitlines()
    return text[-1].strip() if text else type(exc).__name__
