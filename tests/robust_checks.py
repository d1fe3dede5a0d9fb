"""Checks shared by the robustness regression tests and the property-based fuzz tests."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from core.inference import radius_map
from core.reference import sample_nearest
from core.region import COVERED_FRACTION

COVER_TOLERANCE_PX = 2.5
"""A suggested centroid keeps at least COVERED_FRACTION R - (this + COVER_TOLERANCE_REL R)
from every existing stroke's polyline.  The covered area is decided per pixel: the stroke
points are rounded to pixels (up to 1.41 px off), the centroid is anywhere in its pixel
(0.71 px), OpenCV's 5 x 5 distance transform is within 2% of the Euclidean distance, and
the check samples polylines every 0.2 px (0.1 px)."""

COVER_TOLERANCE_REL = 0.02


def is_sentence(message: str) -> bool:
    """A message that says something: several words, ending with a full stop."""
    return len(message.split()) >= 4 and message.rstrip().endswith((".", ")"))


def polyline_samples(strokes, step: float = 0.2) -> np.ndarray:
    """(P, 2) points along every stroke's polyline, ``step`` pixels apart at most."""
    if not strokes:
        return np.zeros((0, 2))
    points = [s.points for s in strokes]
    starts = np.concatenate([p[:-1] for p in points])
    seg = np.concatenate([np.diff(p, axis=0) for p in points])
    # every segment at once: n samples each, t = 0, 1/n, ..., (n-1)/n; the end points come
    # from the vertices themselves
    n = np.ceil(np.hypot(seg[:, 0], seg[:, 1]) / step).astype(np.int64) + 1
    owner = np.repeat(np.arange(len(seg)), n)
    first = np.cumsum(n) - n
    t = (np.arange(int(n.sum())) - first[owner]) / n[owner]
    along = starts[owner] + t[:, None] * seg[owner]
    return np.concatenate([np.concatenate(points), along])


def covered_depth(history, suggestion, reference) -> np.ndarray:
    """(M,) how far each suggested centroid is from the nearest existing polyline, minus
    the tolerated distance COVERED_FRACTION R - tolerance: negative means too deep."""
    if not suggestion.strokes or not history:
        return np.zeros(0)
    cents = np.array([s.centroid for s in suggestion.strokes])
    dist, _ = cKDTree(polyline_samples(history)).query(cents)
    # about the region's median, as the fill clamps it
    r = radius_map(suggestion.params, reference, region=suggestion.inferred_region)
    spacing = np.full(len(cents), float(r)) if np.ndim(r) == 0 else sample_nearest(r, cents)
    allowed = COVERED_FRACTION * spacing - (COVER_TOLERANCE_PX + COVER_TOLERANCE_REL * spacing)
    return dist - allowed


def centroids_in(mask: np.ndarray, strokes) -> np.ndarray:
    """(M,) bool: the pixel under each stroke's centroid is in ``mask``."""
    if not strokes:
        return np.zeros(0, bool)
    c = np.array([s.centroid for s in strokes])
    h, w = mask.shape
    ok = (c[:, 0] >= 0) & (c[:, 1] >= 0) & (c[:, 0] < w) & (c[:, 1] < h)
    rows = np.clip(np.floor(c[:, 1]), 0, h - 1).astype(int)
    cols = np.clip(np.floor(c[:, 0]), 0, w - 1).astype(int)
    return ok & mask[rows, cols]
