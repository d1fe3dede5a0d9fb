"""Regions: inferred from the exemplar, and edited by the artist."""

from __future__ import annotations

from typing import Sequence

import cv2
import numpy as np

from .reference import Reference
from .stroke import Stroke

__all__ = [
    "GRABCUT_SIDE",
    "colour_distance",
    "colour_region",
    "label_region",
    "nearest_component",
    "scissors_path",
    "scissors_region",
    "combine_regions",
    "expand_region",
    "check_mask",
]

GRABCUT_SIDE = 160
"""GrabCut runs on a copy of the reference at most this many pixels on its long side.

Measured here: 12 ms at 128 px, 25-55 ms at 192 px, 95-200 ms at 384 px.  At 160 px a
region boundary is placed to within a few reference pixels on a 512 px image, which the
synthesis (whose spacing is several pixels) does not notice, and the whole suggestion stays
within its latency budget.
"""

GRABCUT_ITERATIONS = 3


def _working_copy(reference: Reference, side: int) -> tuple[np.ndarray, float]:
    h, w = reference.shape
    scale = min(1.0, side / max(h, w))
    img = (reference.rgb[:, :, ::-1] * 255).astype(np.uint8)
    if scale < 1.0:
        img = cv2.resize(img, (max(2, round(w * scale)), max(2, round(h * scale))),
                         interpolation=cv2.INTER_AREA)
    return img, scale


def _resize_mask(mask: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    if mask.shape == tuple(shape):
        return mask
    up = cv2.resize(mask.astype(np.float32), (shape[1], shape[0]), interpolation=cv2.INTER_LINEAR)
    return up >= 0.5


NEAR_COLOUR = 8.0
"""Lightness-weighted Lab distance below which a pixel starts as probable foreground."""

FAR_COLOUR = 20.0
"""Distance above which a pixel is sure background."""

DISTANCE_WEIGHTS = np.array([0.12, 0.44, 0.44]) / 0.44
"""Per-channel weights of that distance (the grouping's colour weights, scaled so a* and b*
count fully): shading changes lightness far more than hue, and must not cut a region."""


def colour_distance(lab: np.ndarray, colours: np.ndarray) -> np.ndarray:
    """Smallest lightness-weighted Lab distance from each pixel to any of ``colours``.

    Parameters
    ----------
    lab : (..., 3) float array, L*, a*, b*
    colours : (K, 3) float array, L*, a*, b*

    Returns
    -------
    (...) float array, Lab units
    """
    w = np.sqrt(DISTANCE_WEIGHTS).astype(np.float32)
    flat = lab.reshape(-1, 3).astype(np.float32) * w
    c = colours.astype(np.float32) * w
    d2 = (flat ** 2).sum(1)[:, None] + (c ** 2).sum(1)[None, :] - 2 * flat @ c.T
    return np.sqrt(np.maximum(d2.min(axis=1), 0)).reshape(lab.shape[:-1])


def colour_region(reference: Reference, exemplar: Sequence[Stroke]) -> np.ndarray:
    """The area that looks like what the exemplar strokes were drawn on (GrabCut).

    Seeding: the pixels under the strokes are sure foreground; pixels within
    :data:`NEAR_COLOUR` of an exemplar stroke's colour (the mean Lab of a patch at its
    centre, the size of the stroke spacing) probable foreground; pixels beyond
    :data:`FAR_COLOUR` sure background; the rest probable background.  GrabCut then fits
    its colour models to that and cuts along image edges.  Seeding from the strokes' pixels
    alone was tried first: on photographs the background model, trained on the whole
    picture, also explains the exemplar's colours, and the region collapsed onto the
    strokes.

    Returns
    -------
    (H, W) bool array.
    """
    img, scale = _working_copy(reference, GRABCUT_SIDE)
    h, w = img.shape[:2]
    seeds = np.zeros((h, w), np.uint8)
    for s in exemplar:
        pts = np.round(s.points * scale - 0.5).astype(np.int32)
        if len(pts) > 1:
            cv2.polylines(seeds, [pts.reshape(-1, 1, 2)], False, 1, thickness=1)
        inside = (pts[:, 0] >= 0) & (pts[:, 0] < w) & (pts[:, 1] >= 0) & (pts[:, 1] < h)
        seeds[pts[inside, 1], pts[inside, 0]] = 1
    if not seeds.any():
        return np.zeros(reference.shape, bool)
    cents = np.array([s.centroid for s in exemplar])
    spacing = _typical_spacing(cents)
    colours = reference.patch_mean_lab(cents, spacing) * 10.0
    lab = cv2.cvtColor(img[:, :, ::-1].astype(np.float32) / 255, cv2.COLOR_RGB2Lab)
    dist = colour_distance(lab, colours)
    mask = np.full((h, w), cv2.GC_PR_BGD, np.uint8)
    mask[dist < NEAR_COLOUR] = cv2.GC_PR_FGD
    mask[dist > FAR_COLOUR] = cv2.GC_BGD
    mask[seeds > 0] = cv2.GC_FGD
    if not np.isin(mask, (cv2.GC_BGD, cv2.GC_PR_BGD)).any():
        return np.ones(reference.shape, bool)       # nothing on the image looks different
    bgd = np.zeros((1, 65), np.float64)
    fgd = np.zeros((1, 65), np.float64)
    # GrabCut initialises its colour models with k-means on OpenCV's (per-thread) random
    # generator; seeding it makes the same strokes give the same region every time
    cv2.setRNGSeed(0)
    try:
        cv2.grabCut(img, mask, None, bgd, fgd, GRABCUT_ITERATIONS, cv2.GC_INIT_WITH_MASK)
    except cv2.error:
        # GrabCut cannot fit its colour models on tiny or nearly single-colour images;
        # then the region is the pixels of the exemplar's colours
        return _resize_mask(dist < NEAR_COLOUR, reference.shape) | _resize_mask(
            seeds > 0, reference.shape)
    fg = (mask == cv2.GC_FGD) | (mask == cv2.GC_PR_FGD)
    return _resize_mask(fg, reference.shape)


def _typical_spacing(cents: np.ndarray) -> float:
    if len(cents) < 2:
        return 5.0
    d = np.linalg.norm(cents[:, None] - cents[None], axis=2)
    np.fill_diagonal(d, np.inf)
    return float(np.clip(np.median(d.min(axis=1)), 3.0, 25.0))


def label_region(reference: Reference, label: int) -> np.ndarray:
    """(H, W) bool: the pixels carrying ``label``."""
    return reference.labels == int(label)


def nearest_component(mask: np.ndarray, point) -> np.ndarray:
    """The connected part of ``mask`` that contains ``point``, or the nearest one to it.

    Parameters
    ----------
    mask : (H, W) bool array
    point : (2,) float, pixels (x, y); off the image it is moved onto the border.
    """
    mask = np.asarray(mask, bool)
    if not mask.any():
        return mask.copy()
    n, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    h, w = mask.shape
    col = int(np.clip(np.floor(point[0]), 0, w - 1))
    row = int(np.clip(np.floor(point[1]), 0, h - 1))
    if labels[row, col] > 0:
        return labels == labels[row, col]
    rows, cols = np.nonzero(mask)
    nearest = np.argmin((rows - row) ** 2 + (cols - col) ** 2)
    return labels == labels[rows[nearest], cols[nearest]]


def combine_regions(current: np.ndarray | None, new: np.ndarray, mode: str) -> np.ndarray:
    """``new`` replaces (``"new"``), is added to (``"add"``) or cut from (``"subtract"``)
    the current region."""
    if mode == "new" or current is None:
        if mode == "subtract":
            raise ValueError("There is no region to subtract from; make a new region first.")
        return new.copy()
    if current.shape != new.shape:
        raise ValueError(f"Region shapes differ: {current.shape} and {new.shape}.")
    if mode == "add":
        return current | new
    if mode == "subtract":
        return current & ~new
    raise ValueError(f"Region mode must be 'new', 'add' or 'subtract', got {mode!r}.")


def scissors_path(reference: Reference, anchors) -> np.ndarray:
    """The closed live-wire path through ``anchors`` (OpenCV's IntelligentScissorsMB).

    Between consecutive anchors (and from the last back to the first) the path follows
    the cheapest route along image edges.

    Parameters
    ----------
    reference : Reference
    anchors : (P, 2) float array, pixels (x, y); P >= 3; clamped into the image.

    Returns
    -------
    (M, 2) int array, pixels (x, y), the closed polygon.
    """
    anchors = np.asarray(anchors, dtype=np.float64)
    if anchors.ndim != 2 or anchors.shape[1] != 2:
        raise ValueError(f"Scissors points must have shape (P, 2), got {anchors.shape}.")
    if len(anchors) < 3:
        raise ValueError(f"A scissors region needs at least three points to close a loop; "
                         f"got {len(anchors)}.")
    if not np.all(np.isfinite(anchors)):
        raise ValueError("Scissors points contain NaN or infinite coordinates.")
    h, w = reference.shape
    pts = np.column_stack([np.clip(np.round(anchors[:, 0] - 0.5), 0, w - 1),
                           np.clip(np.round(anchors[:, 1] - 0.5), 0, h - 1)]).astype(int)
    # work on the anchors' bounding box plus a margin: the cost map is built per anchor
    margin = max(8, int(0.05 * max(h, w)))
    x0, y0 = max(pts[:, 0].min() - margin, 0), max(pts[:, 1].min() - margin, 0)
    x1, y1 = min(pts[:, 0].max() + margin + 1, w), min(pts[:, 1].max() + margin + 1, h)
    crop = (reference.rgb[y0:y1, x0:x1, ::-1] * 255).astype(np.uint8)
    tool = cv2.segmentation.IntelligentScissorsMB()
    tool.setEdgeFeatureCannyParameters(32, 100)
    tool.setGradientMagnitudeMaxLimit(200)
    tool.applyImage(crop)
    local = pts - [x0, y0]
    path = []
    for a, b in zip(local, np.roll(local, -1, axis=0)):
        tool.buildMap((int(a[0]), int(a[1])))
        # from the source (a) to the target (b), in drawing order
        path.append(tool.getContour((int(b[0]), int(b[1]))).reshape(-1, 2))
    poly = np.concatenate(path) + [x0, y0]
    return poly.astype(np.int64)


def scissors_region(reference: Reference, anchors) -> np.ndarray:
    """(H, W) bool: the inside of the closed :func:`scissors_path` through ``anchors``."""
    poly = scissors_path(reference, anchors)
    mask = np.zeros(reference.shape, np.uint8)
    cv2.fillPoly(mask, [poly.astype(np.int32).reshape(-1, 1, 2)], 1)
    return mask.astype(bool)


def expand_region(mask: np.ndarray, width: float) -> np.ndarray:
    """``mask`` grown by ``width`` pixels in every direction (a disk dilation).

    Raises ValueError for a negative width (use subtract to shrink a region).
    """
    mask = check_mask(mask, np.shape(mask))
    width = float(width)
    if not np.isfinite(width) or width < 0:
        raise ValueError(f"The expansion width must be zero or more pixels, got {width}.")
    if width == 0 or not mask.any():
        return mask.copy()
    # distance to the region, exact Euclidean, so the growth is round
    dist = cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return dist <= width


def check_mask(mask, shape) -> np.ndarray:
    """A boolean (H, W) mask of the given shape, or a ValueError that says what is wrong."""
    arr = np.asarray(mask)
    if arr.shape != tuple(shape):
        raise ValueError(f"The region mask must have the reference's shape {tuple(shape)}, "
                         f"got {arr.shape}.")
    if arr.dtype != bool:
        if not np.issubdtype(arr.dtype, np.number):
            raise ValueError(f"The region mask must be boolean, got {arr.dtype}.")
        arr = arr != 0
    return arr
