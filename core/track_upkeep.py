"""Births and deaths of the carry's tracks (one material point per stroke).

:class:`core.tracking.Tracker` moves its tracks with the flow; these functions keep
their density: drop the younger of two crowding tracks, thin out an over-full region
and place new tracks in the largest holes.  Points are (N, 2) float arrays of pixel
coordinates (x, y); a radius is a float or an (H, W) map of the spacing R, pixels.  A
``stretch`` (:class:`core.anisotropy.Stretch`) measures every distance in the metric the
fill is spaced in, as the synthesis does: long strokes in line with one another are
apart when their ends are, not their centres a spacing apart.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy.spatial import cKDTree

from .anisotropy import Stretch
from .reference import sample_nearest

__all__ = ["CROWDED_FRACTION", "DENSITY_TOLERANCE", "inverse_area", "radius_at",
           "uncrowded", "thin_out", "largest_holes", "points_inside"]

CROWDED_FRACTION = 0.5
"""Two tracks closer than this fraction of the spacing crowd: the younger is dropped."""

DENSITY_TOLERANCE = 0.01
"""Tracks are born or die once their count is this fraction off the source's density."""


def inverse_area(mask: np.ndarray, radius) -> float:
    """Sum of 1 / R**2 over the mask: the area in units of the squared spacing."""
    if np.ndim(radius) == 0:
        return float(mask.sum()) / float(radius) ** 2
    return float((1.0 / np.asarray(radius)[mask] ** 2).sum())


def radius_at(radius, points: np.ndarray) -> np.ndarray:
    if np.ndim(radius) == 0:
        return np.full(len(points), float(radius))
    return sample_nearest(np.asarray(radius), points).astype(np.float64)


def _measured(points: np.ndarray, stretch: Stretch | None) -> np.ndarray:
    return points if stretch is None else stretch.to_metric(points)


def uncrowded(cents: np.ndarray, ids: np.ndarray, radius,
              stretch: Stretch | None = None) -> np.ndarray:
    """(N,) bool: False for the younger of each pair closer than CROWDED_FRACTION * R."""
    alive = np.ones(len(cents), bool)
    if len(cents) < 2:
        return alive
    r_at = radius_at(radius, cents)
    apart = _measured(cents, stretch)
    pairs = cKDTree(apart).query_pairs(CROWDED_FRACTION * float(r_at.max()),
                                       output_type="ndarray")
    if len(pairs) == 0:
        return alive
    a, b = pairs[:, 0], pairs[:, 1]
    gap = np.linalg.norm(apart[a] - apart[b], axis=1)
    close = gap < CROWDED_FRACTION * 0.5 * (r_at[a] + r_at[b])
    alive[np.where(ids[a[close]] > ids[b[close]], a[close], b[close])] = False
    return alive


def thin_out(cents: np.ndarray, ids: np.ndarray, radius, count: int,
              among: np.ndarray | None = None, stretch: Stretch | None = None) -> np.ndarray:
    """(N,) bool: ``count`` tracks (of those ``among``) removed, each time the younger of
    the closest pair (in units of R)."""
    alive = np.ones(len(cents), bool) if among is None else np.asarray(among, bool).copy()
    r_at = radius_at(radius, cents)
    apart = _measured(cents, stretch)
    for _ in range(max(count, 0)):
        live = np.flatnonzero(alive)
        if len(live) < 2:
            break
        d, j = cKDTree(apart[live]).query(apart[live], k=2)
        gap = d[:, 1] / r_at[live]
        i = int(np.argmin(gap))
        a, b = live[i], live[j[i, 1]]
        alive[a if ids[a] > ids[b] else b] = False
    return alive


def largest_holes(room: np.ndarray, cents: np.ndarray, radius, count: int,
                  stretch: Stretch | None = None) -> np.ndarray:
    """(K, 2) points: ``count`` times the ``room`` pixel farthest (in units of R) from
    every track and from the room's outline, each pick then counting as a track.

    The outline counts at half a spacing beyond it, as a stroke sits half a spacing in
    from a region's edge.  Deterministic: ties go to the first pixel in raster order.
    With a ``stretch`` the room and the tracks are resampled in its metric first, and the
    picks mapped back (those landing off the room dropped).
    """
    if count <= 0 or not room.any():
        return np.zeros((0, 2))
    if stretch is not None and not stretch.identity:
        return _largest_holes_in_metric(room, cents, radius, count, stretch)
    return _largest_holes(room, cents, radius, count)


def _largest_holes_in_metric(room, cents, radius, count, stretch: Stretch) -> np.ndarray:
    h, w = room.shape
    corners = stretch.to_metric(np.array([[0, 0], [w, 0], [0, h], [w, h]], np.float64))
    low = np.floor(corners.min(axis=0))
    size = np.ceil(corners.max(axis=0) - low).astype(int) + 1
    affine = np.hstack([stretch.matrix, -low[:, None]])
    shape = (int(size[0]), int(size[1]))
    warped = cv2.warpAffine(room.astype(np.uint8), affine, shape,
                            flags=cv2.INTER_NEAREST) > 0
    r_warped = radius if np.ndim(radius) == 0 else cv2.warpAffine(
        np.asarray(radius, np.float32), affine, shape, flags=cv2.INTER_NEAREST,
        borderMode=cv2.BORDER_REPLICATE)
    born = _largest_holes(warped, stretch.to_metric(cents) - low, r_warped, count)
    if not len(born):
        return born
    back = stretch.from_metric(born + low)
    return back[points_inside(room, back)]


def _largest_holes(room: np.ndarray, cents: np.ndarray, radius, count: int) -> np.ndarray:
    if not room.any():
        return np.zeros((0, 2))
    h, w = room.shape
    r_map = np.broadcast_to(np.asarray(radius, np.float64), room.shape)
    marks = np.ones(room.shape, np.uint8)
    inside = points_inside(np.ones(room.shape, bool), cents)
    if inside.any():
        rows = np.floor(cents[inside, 1]).astype(np.int64)
        cols = np.floor(cents[inside, 0]).astype(np.int64)
        marks[rows, cols] = 0
    to_track = cv2.distanceTransform(marks, cv2.DIST_L2, 5)
    to_edge = cv2.distanceTransform(room.astype(np.uint8), cv2.DIST_L2, 5) + 0.5 * r_map
    gap = np.where(room, np.minimum(to_track, to_edge) / r_map, -1.0)
    born = []
    for _ in range(count):
        k = int(np.argmax(gap))
        if gap.flat[k] <= 0:
            break
        row, col = divmod(k, w)
        born.append((col + 0.5, row + 0.5))
        reach = int(np.ceil(gap.flat[k] * r_map[row, col])) + 1
        r0, r1 = max(row - reach, 0), min(row + reach + 1, h)
        c0, c1 = max(col - reach, 0), min(col + reach + 1, w)
        near = np.hypot(np.arange(c0, c1)[None, :] - col,
                        np.arange(r0, r1)[:, None] - row) / r_map[r0:r1, c0:c1]
        gap[r0:r1, c0:c1] = np.where(room[r0:r1, c0:c1],
                                     np.minimum(gap[r0:r1, c0:c1], near), -1.0)
    return np.array(born, dtype=np.float64).reshape(-1, 2)


def points_inside(mask: np.ndarray, points: np.ndarray) -> np.ndarray:
    h, w = mask.shape
    on = (points[:, 0] >= 0) & (points[:, 0] < w) & (points[:, 1] >= 0) & (points[:, 1] < h)
    rows = np.clip(np.floor(points[:, 1]).astype(np.int64), 0, h - 1)
    cols = np.clip(np.floor(points[:, 0]).astype(np.int64), 0, w - 1)
    return on & mask[rows, cols]
