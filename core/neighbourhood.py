"""Quadrant neighbourhoods in the local frame: which strokes are a stroke's neighbours.

Matching neighbourhoods against the exemplar's is :mod:`core.matching`.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .spatial import pairs_within_reach

__all__ = [
    "candidate_sites",
    "quadrant_neighbours",
    "select_quadrants",
    "neighbour_offsets",
    "nearest_in_quadrants",
]

def candidate_sites(sites: np.ndarray, centres: np.ndarray, count: int, reach: float, *,
                    tree: cKDTree | None = None,
                    exclude_self: np.ndarray | None = None) -> np.ndarray:
    """Indices of up to ``count`` nearest sites within ``reach`` of each centre.

    Parameters
    ----------
    sites : (S, 2) float array, pixels
    centres : (N, 2) float array, pixels
    count : int
    reach : float, pixels
    tree : cKDTree over ``sites``, optional
    exclude_self : (N,) int array, optional
        Site index of each centre itself, left out.

    Returns
    -------
    (N, count) int array, nearest first; S marks an empty slot.
    """
    n, total = len(centres), len(sites)
    if n == 0 or total == 0:
        return np.full((n, count), total, np.int64)
    tree = tree or cKDTree(sites)
    k = min(count + (exclude_self is not None), total)
    _, idx = tree.query(centres, k=k, distance_upper_bound=float(reach))
    idx = np.asarray(idx, np.int64).reshape(n, k)
    if exclude_self is not None:
        if np.array_equal(idx[:, 0], exclude_self):
            idx = idx[:, 1:]               # each centre is its own nearest site: drop it
        else:                              # a coincident site came first somewhere
            idx = np.where(idx == exclude_self[:, None], total, idx)
            # push the excluded slot to the end so the list stays nearest first
            idx = np.take_along_axis(idx, np.argsort(idx == total, axis=1, kind="stable"),
                                     axis=1)
    if idx.shape[1] < count:
        idx = np.concatenate([idx, np.full((n, count - idx.shape[1]), total)], axis=1)
    return idx[:, :count]


def select_quadrants(sites: np.ndarray, centres: np.ndarray, frame_angle: np.ndarray,
                     reach: np.ndarray, candidates: np.ndarray, per_quadrant: int, *,
                     nearest_first: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """The ``per_quadrant`` nearest candidates in each quadrant of each centre's local frame.

    Parameters
    ----------
    sites : (S, 2) float array, pixels
    centres : (N, 2) float array, pixels
    frame_angle : float or (N,) float array, radians
        Orientation of each centre's local frame; quadrants are taken in that frame.
    reach : (N,) float array, pixels
        Only sites closer than this count (the method uses twice the local spacing).
    candidates : (N, C) int array
        Site indices to consider (S for none), e.g. :func:`candidate_sites`.
    per_quadrant : int
        n in the method: 4 for exemplar strokes, 1 for output strokes.
    nearest_first : bool
        True when each row of ``candidates`` is already sorted by distance (as
        :func:`candidate_sites` returns it), which saves a sort.

    Returns
    -------
    index : (N, 4 * per_quadrant) int array
        Site indices, quadrant-major (quadrant q holds slots q*n .. q*n+n-1), nearest first.
        Quadrants are counted anticlockwise on screen from the frame's +x axis.
    valid : (N, 4 * per_quadrant) bool array

    Notes
    -----
    A site exactly on the centre has no direction and is not a neighbour.
    """
    n = len(centres)
    width = 4 * per_quadrant
    index = np.zeros((n, width), np.int64)
    valid = np.zeros((n, width), bool)
    if n == 0 or len(sites) == 0:
        return index, valid
    present = candidates < len(sites)
    # np.take on a padded copy: one row gather, and the empty slot S reads the pad
    # instead of needing a mask first
    padded = np.concatenate([sites, np.zeros((1, 2))])
    rel = np.take(padded, candidates, axis=0) - centres[:, None, :]
    rx, ry = rel[..., 0], rel[..., 1]
    d2 = rx * rx + ry * ry
    ok = present & (d2 < (reach * reach)[:, None]) & (d2 > 0)
    c, s = _frame_trig(frame_angle)
    # 4 marks "not a neighbour"
    quadrant = np.where(ok, _quadrant(rx, ry, c, s), 4).astype(np.int8)
    cand = candidates
    if not nearest_first:
        order = np.argsort(np.where(ok, d2, np.inf), axis=1, kind="stable")
        quadrant = np.take_along_axis(quadrant, order, axis=1)
        cand = np.take_along_axis(candidates, order, axis=1)
    if per_quadrant == 1:
        # the first hit along the nearest-first axis is each quadrant's nearest candidate
        hot = quadrant[:, None, :] == np.arange(4, dtype=np.int8)[:, None]     # (N, 4, C)
        col = hot.argmax(axis=2)
        valid = np.take_along_axis(hot, col[:, :, None], axis=2)[:, :, 0]
        index = np.where(valid, np.take_along_axis(cand, col, axis=1), 0)
        return index, valid
    for q in range(4):
        in_q = quadrant == q
        rank = np.cumsum(in_q, axis=1) - 1          # rank within the quadrant, nearest first
        for r in range(per_quadrant):
            hit = in_q & (rank == r)
            has = hit.any(axis=1)
            col = hit.argmax(axis=1)
            slot = q * per_quadrant + r
            index[has, slot] = cand[has, col[has]]
            valid[has, slot] = True
    return index, valid


def nearest_in_quadrants(sites: np.ndarray, count: int, frame_angle, reach: np.ndarray,
                         pairs: tuple | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The nearest site in each quadrant of each of the first ``count`` sites, within reach.

    The output strokes' neighbourhoods (one neighbour per quadrant): every pair within
    reach comes from k-d tree pair queries (one, or one per group of similar reaches), and
    each centre keeps the nearest of its pairs per quadrant.  No candidate limit: a quadrant's nearest site is
    found however many sites in other quadrants are nearer.

    Parameters
    ----------
    sites : (S, 2) float array, pixels
        The centres first (sites ``0 .. count - 1``), then sites that are neighbours only.
    count : int
    frame_angle : float or (count,) float array, radians
        Orientation of each centre's local frame; quadrants are taken in that frame.
    reach : (count,) float array, pixels
        Only sites closer than this count (the method uses twice the local spacing).
    pairs : tuple, optional
        What :func:`core.spatial.pairs_within_reach` returns for these sites, count and
        reach, if already made (e.g. on another thread: its tree work releases the GIL).

    Returns
    -------
    index : (count, 4) int array
        Site index per quadrant, counted anticlockwise on screen from the frame's +x axis
        (as :func:`select_quadrants`); 0 where ``valid`` is False.
    valid : (count, 4) bool array

    Notes
    -----
    A site exactly on the centre has no direction and is not a neighbour.  Of two sites at
    the same distance in one quadrant the lower index is kept.
    """
    sites = np.asarray(sites, dtype=np.float64).reshape(-1, 2)
    reach = np.maximum(np.asarray(reach, dtype=np.float64).reshape(-1), 0.0)  # <= 0: none
    index = np.zeros((count, 4), np.int64)
    valid = np.zeros((count, 4), bool)
    if count == 0 or len(sites) < 2 or not len(reach) or reach.max() <= 0:
        return index, valid
    first, second, both_ways = pairs if pairs is not None else \
        pairs_within_reach(sites, count, reach)
    # each pair's offset and distance once; a pair of two centres is read from either end
    # gathered from contiguous columns: a row gather of (S, 2) costs more than two of (S,)
    xs, ys = np.ascontiguousarray(sites[:, 0]), np.ascontiguousarray(sites[:, 1])
    rx = np.take(xs, second) - np.take(xs, first)
    ry = np.take(ys, second) - np.take(ys, first)
    d2 = rx * rx + ry * ry
    back = slice(0, both_ways)
    # the offset seen from the other end is exactly the negated one, so what is below
    # and left of one end is above and right of the other (compared, not negated)
    if np.ndim(frame_angle) == 0:
        c, s = float(np.cos(frame_angle)), float(np.sin(frame_angle))
        lx, ly = (rx, ry) if (c, s) == (1.0, 0.0) else (c * rx + s * ry, c * ry - s * rx)
        ahead = _quadrant_from_sides(ly < 0, lx < 0)
        behind = _quadrant_from_sides(ly[back] > 0, lx[back] > 0)
    else:
        angle = np.asarray(frame_angle, dtype=np.float64)
        cos, sin = np.cos(angle), np.sin(angle)
        ahead = _quadrant(rx, ry, np.take(cos, first), np.take(sin, first))
        c, s, bx, by = np.take(cos, second[back]), np.take(sin, second[back]), rx[back], ry[back]
        behind = _quadrant_from_sides(c * by - s * bx > 0, c * bx + s * by > 0)
    r2 = reach * reach
    # one reach everywhere (a uniform spacing) is compared as a number, not gathered
    uniform = r2.min() == r2.max()
    # (slot, distance, other end) of each pair as read from either end
    reads = [(first, second, d2, ahead,
              (d2 < (r2[0] if uniform else np.take(r2, first))) & (d2 > 0))]
    if both_ways:
        d2_back = d2[back]
        reads.append((second[back], first[back], d2_back, behind,
                      (d2_back < (r2[0] if uniform else np.take(r2, second[back])))
                      & (d2_back > 0)))
    reads = [(centre * 4 + quadrant, dist, other) if ok.all() else
             ((centre * 4 + quadrant)[ok], dist[ok], other[ok])
             for centre, other, dist, quadrant, ok in reads]
    nearest = np.full(count * 4, np.inf)
    for slot, dist, _ in reads:
        np.minimum.at(nearest, slot, dist)
    wins = [dist == np.take(nearest, slot) for slot, dist, _ in reads]
    # one slot past the end takes the losers' writes: a scatter, no compaction
    chosen = np.full(count * 4 + 1, len(sites), np.int64)
    if sum(np.count_nonzero(win) for win in wins) == np.count_nonzero(nearest < np.inf):
        for (slot, _, other), win in zip(reads, wins):
            chosen[np.where(win, slot, count * 4)] = other  # one winner a slot: no tie
    else:
        for (slot, _, other), win in zip(reads, wins):
            np.minimum.at(chosen, slot[win], other[win])
    chosen = chosen[:-1]
    valid = (chosen < len(sites)).reshape(count, 4)
    index = np.where(valid, chosen.reshape(count, 4), 0)
    return index, valid


def quadrant_neighbours(sites: np.ndarray, centres: np.ndarray, frame_angle: np.ndarray,
                        reach: np.ndarray, per_quadrant: int, *, tree: cKDTree | None = None,
                        exclude_self: np.ndarray | None = None,
                        candidates: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """:func:`candidate_sites` then :func:`select_quadrants`, in one call.

    ``candidates`` is how many nearest sites to examine per centre; ``exclude_self`` the
    site index of each centre itself.  Returns what :func:`select_quadrants` returns.
    """
    reach = np.asarray(reach, dtype=np.float64)
    cand = candidate_sites(sites, centres, candidates,
                           float(np.max(reach)) if len(reach) else 0.0, tree=tree,
                           exclude_self=exclude_self)
    return select_quadrants(sites, centres, frame_angle, reach, cand, per_quadrant,
                            nearest_first=True)


def _quadrant(rx, ry, c, s):
    """Quadrant of offsets (rx, ry) in a frame turned by an angle with cosine c, sine s.

    Anticlockwise on screen from the frame's +x axis: (+,+) -> 0, (-,+) -> 1, (-,-) -> 2,
    (+,-) -> 3, as integer arrays.
    """
    return _quadrant_of_local(c * rx + s * ry, c * ry - s * rx)


def _quadrant_of_local(lx, ly):
    """:func:`_quadrant` of offsets already in the local frame, as an int8 array."""
    return _quadrant_from_sides(ly < 0, lx < 0)


def _quadrant_from_sides(below, left):
    """Quadrant (int8 array) of offsets below (local y < 0) and left (local x < 0) or not."""
    # bool arithmetic in int8: a quarter of the memory of the int64 it would promote to
    return (below.view(np.int8) << 1) | (left ^ below).view(np.int8)


def _frame_trig(frame_angle):
    """cos and sin of the frame angle, shaped to broadcast over (N, C) arrays."""
    if np.ndim(frame_angle) == 0:
        return float(np.cos(frame_angle)), float(np.sin(frame_angle))
    return np.cos(frame_angle)[:, None], np.sin(frame_angle)[:, None]


def neighbour_offsets(centres: np.ndarray, directions: np.ndarray, frame_angle: np.ndarray,
                      spacing: np.ndarray, sites: np.ndarray, site_directions: np.ndarray,
                      index: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Offsets of neighbours in each centre's local frame, in units of the local spacing.

    u = (Rot(-O) (p' - p) / R, Rot(-O) (v' - v) / R): position and direction differences.
    The paper leaves the direction part unscaled; dividing it by R too keeps both parts in
    the same unit so neither swamps the other whatever the drawing's scale.

    Returns
    -------
    (N, M, 4) float array; rows of invalid slots are zero.
    """
    safe = np.where(valid, index, 0)
    c, s = _frame_trig(frame_angle)
    # a global frame at angle 0 turns nothing: its offsets are only scaled
    unturned = np.ndim(frame_angle) == 0 and (c, s) == (1.0, 0.0)
    c = c / spacing[:, None]
    s = s / spacing[:, None]
    out = np.empty(index.shape + (4,))
    # one coordinate at a time, each a contiguous (N, M) array gathered from its column
    for col, (points, own) in enumerate(((sites, centres), (site_directions, directions))):
        dx = np.take(points[:, 0], safe) - own[:, 0, None]
        dy = np.take(points[:, 1], safe) - own[:, 1, None]
        if unturned:
            out[..., 2 * col] = c * dx
            out[..., 2 * col + 1] = c * dy
        else:
            out[..., 2 * col] = c * dx + s * dy
            out[..., 2 * col + 1] = -s * dx + c * dy
    out[~valid] = 0.0
    return out
