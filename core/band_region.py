"""The region model on a band round a known outline: GrabCut with a trimap.

On a carried frame the region is known up to the flow's error at its outline: deep inside
it is the subject, far outside it is not.  :func:`refine_in_band` lets OpenCV's GrabCut
decide only in a band round the carried outline, with sure foreground inside the band and
sure background outside it, so the outline snaps to the image's edges but the region can
neither grow into a neighbour of the same colour nor lose its inside.

Because nearly every pixel of the crop is fixed, GrabCut's colour models (one Gaussian
mixture each for the subject and its surroundings) are fitted once, to an even sample of
the crop's pixels, and frozen for a single graph cut (``GC_EVAL_FREEZE_MODEL``) on the
small tiles the band crosses; that cut at the frame's own pixels is what resolves the
outline to a pixel.
"""

from __future__ import annotations

import cv2
import numpy as np

from .flow import dilate, erode
from .spatial import mask_box

__all__ = ["refine_in_band", "MODEL_SAMPLES", "MARGIN_BANDS", "TILE", "TILE_OVERLAP"]

MODEL_SAMPLES = 4000
"""Pixels of the crop that the colour models are fitted to, half on either side of the
carried outline, evenly spread."""

MARGIN_BANDS = 4.0
"""Background round the band that the crop holds, in band half-widths (what the
background's colour model sees)."""


TILE = 16
"""Side (pixels) of the tiles the graph cut runs on; only those the band crosses are cut."""

TILE_OVERLAP = 4
"""Least number of pixels of its neighbours each tile's cut sees on every side (at least
the band's half-width)."""


def refine_in_band(rgb: np.ndarray, carried: np.ndarray, band: float) -> np.ndarray:
    """The carried region with its outline decided by GrabCut within ``band`` of it.

    Parameters
    ----------
    rgb : (H, W, 3) uint8 array, or float array in [0, 1]
        The frame's image in RGB order (a reference's ``pixels``).
    carried : (H, W) bool array
        The region carried to this frame.
    band : float, pixels
        Half-width of the band round the carried outline where the image decides.

    Returns
    -------
    (H, W) bool array: ``carried`` deeper than ``band`` inside, nothing farther than
    ``band`` outside, GrabCut's labels in between.  ``carried`` itself when it has no
    inside deeper than the band (nothing to fit a colour model to).
    """
    carried = np.asarray(carried, bool)
    rgb = np.asarray(rgb)
    if carried.ndim != 2 or rgb.shape[:2] != carried.shape or rgb.ndim != 3:
        raise ValueError(f"The image {rgb.shape} and the region {carried.shape} must be "
                         "(H, W, 3) and (H, W) of one size.")
    if not (np.isfinite(band) and band > 0):
        raise ValueError(f"The band's half-width must be a positive number of pixels, "
                         f"got {band}.")
    inner = erode(carried, band)
    if not inner.any():
        return carried.copy()
    outer = dilate(carried, band)
    crop = mask_box(outer, int(np.ceil(MARGIN_BANDS * band)))
    if rgb.dtype == np.uint8:
        bgr = np.ascontiguousarray(rgb[crop][:, :, ::-1])
    else:
        bgr = (np.clip(rgb[crop][:, :, ::-1], 0, 1) * 255 + 0.5).astype(np.uint8)
    trimap = np.full(bgr.shape[:2], cv2.GC_BGD, np.uint8)
    trimap[outer[crop]] = cv2.GC_PR_BGD
    trimap[outer[crop] & carried[crop]] = cv2.GC_PR_FGD
    trimap[inner[crop]] = cv2.GC_FGD
    if not (trimap == cv2.GC_BGD).any():
        return carried.copy()                   # the region fills the frame: no outside
    flat = trimap.reshape(-1)
    side = (flat == cv2.GC_FGD) | (flat == cv2.GC_PR_FGD)
    pick = np.concatenate([_even(np.flatnonzero(side), MODEL_SAMPLES // 2),
                           _even(np.flatnonzero(~side), MODEL_SAMPLES // 2)])
    sample_bgr = np.ascontiguousarray(bgr.reshape(-1, 3)[pick][None])
    sample_map = np.ascontiguousarray(trimap.reshape(-1)[pick][None])
    fgd = np.zeros((1, 65), np.float64)
    bgd = np.zeros((1, 65), np.float64)
    # the models start from k-means on OpenCV's (per-thread) random generator: seeded, the
    # same frame gives the same region in every process
    cv2.setRNGSeed(0)
    try:
        cv2.grabCut(sample_bgr, sample_map, None, bgd, fgd, 0, cv2.GC_INIT_WITH_MASK)
        labels = _cut_in_tiles(bgr, trimap, bgd, fgd, max(TILE_OVERLAP, int(np.ceil(band))))
    except cv2.error:
        # too few distinct colours on one side to fit a mixture: the carried outline stands
        return carried.copy()
    out = inner.copy()
    out[crop] |= (labels == cv2.GC_FGD) | (labels == cv2.GC_PR_FGD)
    return out & outer


def _cut_in_tiles(bgr: np.ndarray, trimap: np.ndarray, bgd: np.ndarray, fgd: np.ndarray,
                  overlap: int) -> np.ndarray:
    """GrabCut's graph cut with the frozen colour models ``bgd``, ``fgd`` on the
    :data:`TILE` tiles of the crop that hold undecided pixels, each seeing ``overlap``
    pixels of its neighbours (so the cut runs across the seams).  The graph's cost grows
    with every pixel in it, fixed or not, and the band crosses a small share of the
    tiles.  Returns the (h, w) uint8 labels."""
    undecided = (trimap == cv2.GC_PR_BGD) | (trimap == cv2.GC_PR_FGD)
    labels = trimap.copy()
    h, w = trimap.shape
    for y in range(0, h, TILE):
        for x in range(0, w, TILE):
            if not undecided[y:y + TILE, x:x + TILE].any():
                continue
            ya, yb = max(y - overlap, 0), min(y + TILE + overlap, h)
            xa, xb = max(x - overlap, 0), min(x + TILE + overlap, w)
            part = np.ascontiguousarray(trimap[ya:yb, xa:xb])
            cv2.grabCut(np.ascontiguousarray(bgr[ya:yb, xa:xb]), part, None, bgd, fgd, 1,
                        cv2.GC_EVAL_FREEZE_MODEL)
            labels[y:y + TILE, x:x + TILE] = part[y - ya:y - ya + TILE, x - xa:x - xa + TILE]
    return labels


def _even(indices: np.ndarray, count: int) -> np.ndarray:
    """At most ``count`` of ``indices``, evenly spread."""
    if len(indices) <= count:
        return indices
    return indices[np.linspace(0, len(indices) - 1, count).astype(np.int64)]
