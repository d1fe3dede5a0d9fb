"""Quadrant neighbourhoods in the local frame, and the matching between neighbourhoods."""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree

__all__ = [
    "MISSING_NEIGHBOUR_COST",
    "quadrant_neighbours",
    "neighbour_offsets",
    "match_costs",
    "missing_costs",
    "pack_exemplar",
    "hungarian_cost",
]

# Cost of an output neighbour that has no counterpart in the exemplar neighbourhood: the
# squared mismatch of one spacing.  The paper's one-way matching never pays for exemplar
# neighbours left over, only for output neighbours; without a cap an exemplar stroke with
# neighbours on one side only (the end of a hatch row) could never be matched sensibly.
MISSING_NEIGHBOUR_COST = 1.0


def quadrant_neighbours(sites: np.ndarray, centres: np.ndarray, frame_angle: np.ndarray,
                        reach: np.ndarray, per_quadrant: int, *, tree: cKDTree | None = None,
                        exclude_self: np.ndarray | None = None,
                        candidates: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """The ``per_quadrant`` nearest sites in each quadrant of each centre's local frame.

    Parameters
    ----------
    sites : (S, 2) float array, pixels
        Candidate neighbours.
    centres : (N, 2) float array, pixels
    frame_angle : (N,) float array, radians
        Orientation of each centre's local frame; quadrants are taken in that frame.
    reach : (N,) float array, pixels
        Only sites closer than this count (the method uses twice the local spacing).
    per_quadrant : int
        n in the method: 4 for exemplar strokes, 1 for output strokes.
    tree : cKDTree over ``sites``, optional
    exclude_self : (N,) int array, optional
        Site index of each centre itself (-1 for none), never returned as its neighbour.
    candidates : int
        How many nearest sites to examine per centre.

    Returns
    -------
    index : (N, 4 * per_quadrant) int array
        Site indices, quadrant-major (quadrant q holds slots q*n .. q*n+n-1), nearest first.
        Quadrants are counted anticlockwise on screen from the frame's +x axis.
    valid : (N, 4 * per_quadrant) bool array
    """
    n = len(centres)
    width = 4 * per_quadrant
    index = np.zeros((n, width), np.int64)
    valid = np.zeros((n, width), bool)
    if n == 0 or len(sites) == 0:
        return index, valid
    tree = tree or cKDTree(sites)
    k = min(candidates + (exclude_self is not None), len(sites))
    dist, idx = tree.query(centres, k=k, distance_upper_bound=float(np.max(reach)))
    dist, idx = dist.reshape(n, k), idx.reshape(n, k)
    ok = np.isfinite(dist) & (dist < reach[:, None]) & (dist > 0)
    if exclude_self is not None:
        ok &= idx != exclude_self[:, None]
    safe = np.where(ok, idx, 0)
    rel = sites[safe] - centres[:, None, :]
    c, s = np.cos(frame_angle)[:, None], np.sin(frame_angle)[:, None]
    lx = c * rel[..., 0] + s * rel[..., 1]
    ly = -s * rel[..., 0] + c * rel[..., 1]
    quadrant = np.where(lx >= 0, np.where(ly >= 0, 0, 3), np.where(ly >= 0, 1, 2))
    quadrant = np.where(ok, quadrant, 4)
    for q in range(4):
        in_q = quadrant == q
        if per_quadrant == 1:
            has = in_q.any(axis=1)
            col = in_q.argmax(axis=1)          # candidates come nearest first
            index[has, q] = idx[has, col[has]]
            valid[has, q] = True
            continue
        # rank of each candidate within its quadrant, in distance order
        rank = np.cumsum(in_q, axis=1) - 1
        for r in range(per_quadrant):
            hit = in_q & (rank == r)
            has = hit.any(axis=1)
            col = hit.argmax(axis=1)
            slot = q * per_quadrant + r
            index[has, slot] = idx[has, col[has]]
            valid[has, slot] = True
    return index, valid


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
    dp = sites[safe] - centres[:, None, :]
    dv = site_directions[safe] - directions[:, None, :]
    c = (np.cos(frame_angle) / spacing)[:, None]
    s = (np.sin(frame_angle) / spacing)[:, None]
    out = np.empty(index.shape + (4,))
    out[..., 0] = c * dp[..., 0] + s * dp[..., 1]
    out[..., 1] = -s * dp[..., 0] + c * dp[..., 1]
    out[..., 2] = c * dv[..., 0] + s * dv[..., 1]
    out[..., 3] = -s * dv[..., 0] + c * dv[..., 1]
    out[~valid] = 0.0
    return out


def missing_costs(out_u: np.ndarray, out_valid: np.ndarray) -> np.ndarray:
    """Cost of leaving each output neighbour unmatched.

    :data:`MISSING_NEIGHBOUR_COST` for a neighbour at least one spacing away, rising to
    twice that for a neighbour on top of its centre.  R is by definition the exemplar's
    nearest-neighbour spacing, so a stroke closer than R that nothing in the exemplar
    explains is clutter and must not be free.

    Returns
    -------
    (N, J) float array; zero for invalid slots.
    """
    gap = np.sqrt(out_u[..., 0] ** 2 + out_u[..., 1] ** 2)
    cost = MISSING_NEIGHBOUR_COST * (1.0 + np.maximum(0.0, 1.0 - gap) ** 2)
    return np.where(out_valid, cost, 0.0)


def pack_exemplar(ex_u: np.ndarray, ex_valid: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                    np.ndarray]:
    """Move each exemplar stroke's valid neighbour slots to the front and drop empty columns.

    Returns
    -------
    packed_u : (K, L', 4) float array
    packed_valid : (K, L') bool array
    slot : (K, L') int array, the original slot of each packed column
    """
    order = np.argsort(~ex_valid, axis=1, kind="stable")
    width = max(int(ex_valid.sum(axis=1).max()), 1)
    order = order[:, :width]
    packed_valid = np.take_along_axis(ex_valid, order, axis=1)
    packed_u = np.take_along_axis(ex_u, order[..., None], axis=1)
    return packed_u, packed_valid, order


def match_costs(out_u: np.ndarray, out_valid: np.ndarray, ex_u: np.ndarray,
                ex_valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Matching cost of every output neighbourhood against every exemplar neighbourhood.

    Each valid output neighbour is matched to a distinct exemplar neighbour, or left
    unmatched at its :func:`missing_costs`, minimising the summed squared offset
    difference.

    Parameters
    ----------
    out_u : (N, J, 4) float array; out_valid : (N, J) bool array
    ex_u : (K, L, 4) float array; ex_valid : (K, L) bool array
        Exemplar neighbourhoods, best packed with :func:`pack_exemplar`.

    Returns
    -------
    cost : (N, K) float array
        Summed cost of the matching.
    match : (N, K, J) int array
        Exemplar slot matched to each output neighbour; L means unmatched (or invalid).

    Notes
    -----
    Each output neighbour first takes its cheapest exemplar neighbour.  Where no two take the
    same one this is the optimal assignment (every row at its minimum).  Where they collide
    a greedy pass settles it: the cheapest remaining pair is fixed first, J times.  With at
    most one output neighbour per quadrant collisions are few and the greedy answer is
    within a fraction of a percent of the Hungarian optimum (``tests/test_neighbourhood.py``
    measures it against ``scipy.optimize.linear_sum_assignment``).
    """
    n, j, _ = out_u.shape
    k, l, _ = ex_u.shape
    miss = missing_costs(out_u, out_valid)                          # (N, J)
    # |a - b|^2 = |a|^2 + |b|^2 - 2 a.b, one matrix product for all pairs; an invalid
    # exemplar slot gets an infinite norm so it is never chosen.
    # float32 halves the memory traffic of the (N, J, K, L) cost tensor, the largest array
    # of an iteration; offsets are O(1) so single precision loses nothing that matters.
    out32 = out_u.astype(np.float32)
    ex32 = ex_u.astype(np.float32)
    ex_norm = np.where(ex_valid, (ex32 ** 2).sum(axis=2), np.float32(np.inf)).ravel()
    out_norm = (out32 ** 2).sum(axis=2).reshape(n * j, 1)
    sq = out32.reshape(n * j, 4) @ ex32.reshape(k * l, 4).T
    sq *= -2.0
    sq += out_norm
    sq += ex_norm
    sq = sq.reshape(n, j, k, l)
    best = sq.argmin(axis=3)                                        # (N, J, K)
    best_cost = np.take_along_axis(sq, best[..., None], axis=3)[..., 0].astype(np.float64)
    unmatched = (best_cost > miss[:, :, None]) | ~out_valid[:, :, None]
    best[unmatched] = l
    best_cost = np.where(unmatched, miss[:, :, None], best_cost)
    match = np.ascontiguousarray(best.transpose(0, 2, 1))           # (N, K, J)
    cost = best_cost.sum(axis=1)                                    # (N, K)

    clash = np.zeros((n, k), bool)
    for a in range(j):
        ma = match[:, :, a]
        for b in range(a + 1, j):
            clash |= (ma == match[:, :, b]) & (ma < l)
    if clash.any():
        ni, ki = np.nonzero(clash)
        sub = sq[ni, :, ki, :]                                      # (P, J, L)
        sub_match, sub_cost = _greedy_assign(sub, out_valid[ni], miss[ni])
        match[ni, ki] = sub_match
        cost[ni, ki] = sub_cost
    return cost, match


def _greedy_assign(sq: np.ndarray, row_valid: np.ndarray,
                   miss: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Greedy assignment for small problems: fix the cheapest free pair, repeat.

    Parameters
    ----------
    sq : (P, J, L) float array, inf where not allowed
    row_valid : (P, J) bool array
    miss : (P, J) float array, cost of leaving a row unmatched

    Returns
    -------
    match : (P, J) int array, L for unmatched; cost : (P,) float array
    """
    p, j, l = sq.shape
    work = np.where(row_valid[:, :, None] & (sq < miss[:, :, None]), sq, np.inf).astype(
        np.float64)
    match = np.full((p, j), l, np.int64)
    cost = miss.sum(axis=1)
    rows = np.arange(p)
    for _ in range(j):
        flat = work.reshape(p, j * l).argmin(axis=1)
        r, c = np.divmod(flat, l)
        value = work[rows, r, c]
        ok = np.isfinite(value)
        match[rows[ok], r[ok]] = c[ok]
        cost[ok] += value[ok] - miss[rows[ok], r[ok]]
        work[rows[ok], r[ok], :] = np.inf
        work[rows[ok], :, c[ok]] = np.inf
    return match, cost


def hungarian_cost(out_u: np.ndarray, out_valid: np.ndarray, ex_u: np.ndarray,
                   ex_valid: np.ndarray) -> np.ndarray:
    """Exact matching cost with ``scipy.optimize.linear_sum_assignment``, one pair at a time.

    The same problem as :func:`match_costs` (each output neighbour may stay unmatched at its
    :func:`missing_costs`), solved exactly; slow, for tests and benchmarks.

    Returns
    -------
    (N, K) float array
    """
    n, k = len(out_u), len(ex_u)
    cost = np.zeros((n, k))
    miss = missing_costs(out_u, out_valid)
    for o in range(n):
        rows = out_u[o][out_valid[o]]
        if len(rows) == 0:
            continue
        for i in range(k):
            cols = ex_u[i][ex_valid[i]]
            sq = ((rows[:, None, :] - cols[None, :, :]) ** 2).sum(axis=2)
            pad = np.tile(miss[o][out_valid[o]][:, None], (1, len(rows)))
            full = np.concatenate([sq, pad], axis=1)
            r, c = linear_sum_assignment(full)
            cost[o, i] = full[r, c].sum()
    return cost
