"""Quadrant neighbourhoods in the local frame, and the matching between neighbourhoods."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .spatial import REACH_GROUP_FACTOR, fast_tree, grouped_pairs

__all__ = [
    "MISSING_NEIGHBOUR_COST",
    "TIE_TOLERANCE",
    "best_matches",
    "candidate_sites",
    "quadrant_neighbours",
    "select_quadrants",
    "neighbour_offsets",
    "match_costs",
    "nearest_in_quadrants",
    "missing_costs",
    "pack_exemplar",
    "hungarian_cost",
]

# Cost of an output neighbour that has no counterpart in the exemplar neighbourhood: the
# squared mismatch of one spacing.  The paper's one-way matching never pays for exemplar
# neighbours left over, only for output neighbours; without a cap an exemplar stroke with
# neighbours on one side only (the end of a hatch row) could never be matched sensibly.
MISSING_NEIGHBOUR_COST = 1.0

# Matching costs closer than this are a tie for :func:`best_matches`: either may be chosen.
# Costs are sums of a few squared offsets in units of the spacing, O(1), held in float32.
TIE_TOLERANCE = 1e-5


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
    # np.take on a padded copy: a row gather several times faster than fancy indexing,
    # and the empty slot S reads the pad instead of needing a mask first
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


def nearest_in_quadrants(sites: np.ndarray, count: int, frame_angle, reach: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray]:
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
    centre, other = _pairs_within_reach(sites, count, reach)
    rel = np.take(sites, other, axis=0) - np.take(sites, centre, axis=0)
    rx, ry = rel[:, 0], rel[:, 1]
    d2 = rx * rx + ry * ry
    ok = (d2 < np.take(reach, centre) ** 2) & (d2 > 0)
    if np.ndim(frame_angle) == 0:
        c, s = float(np.cos(frame_angle)), float(np.sin(frame_angle))
    else:
        angle = np.asarray(frame_angle, dtype=np.float64)
        c, s = np.take(np.cos(angle), centre), np.take(np.sin(angle), centre)
    slot = (centre * 4 + _quadrant(rx, ry, c, s))[ok]
    d2, other = d2[ok], other[ok]
    nearest = np.full(count * 4, np.inf)
    np.minimum.at(nearest, slot, d2)
    win = d2 == nearest[slot]
    chosen = np.full(count * 4, len(sites), np.int64)
    np.minimum.at(chosen, slot[win], other[win])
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


def _pairs_within_reach(sites: np.ndarray, count: int, reach: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
    """(centre, other) index pairs: every site within ``reach[centre]`` of each centre.

    Farther pairs may come too (the caller filters by distance).  Pairs between two
    non-centres are never made.
    """
    r_min, r_max = float(reach[reach > 0].min()), float(reach.max())
    if r_max > REACH_GROUP_FACTOR * r_min:
        # one query at the largest reach would cost (largest / own reach)^2 pairs per dense
        # centre: query groups of similar reach instead
        return grouped_pairs(sites[:count], reach, fast_tree(sites))
    # one query: pairs among the centres (read both ways round), then each centre's pairs
    # with the other sites
    centres = fast_tree(sites[:count])
    pairs = centres.query_pairs(r_max, output_type="ndarray")
    centre, other = [pairs[:, 0], pairs[:, 1]], [pairs[:, 1], pairs[:, 0]]
    if len(sites) > count:
        cross = centres.sparse_distance_matrix(fast_tree(sites[count:]), r_max,
                                               output_type="ndarray")
        centre.append(cross["i"].astype(np.int64))
        other.append(cross["j"].astype(np.int64) + count)
    return np.concatenate(centre), np.concatenate(other)


def _quadrant(rx, ry, c, s):
    """Quadrant of offsets (rx, ry) in a frame turned by an angle with cosine c, sine s.

    Anticlockwise on screen from the frame's +x axis: (+,+) -> 0, (-,+) -> 1, (-,-) -> 2,
    (+,-) -> 3, as integer arrays.
    """
    below = (c * ry - s * rx) < 0          # local y < 0
    left = (c * rx + s * ry) < 0           # local x < 0
    return 2 * below + (left ^ below)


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
    dp = np.take(sites, safe, axis=0) - centres[:, None, :]      # np.take: a fast gather
    dv = np.take(site_directions, safe, axis=0) - directions[:, None, :]
    c, s = _frame_trig(frame_angle)
    c = c / spacing[:, None]
    s = s / spacing[:, None]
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
    l = ex_valid.shape[1]
    part, out_norm, miss = _pair_costs(out_u, out_valid, ex_u, ex_valid)
    cost = _summed(_cheapest(part, out_norm, miss))                          # (N, K)
    match = _cheapest_slots(part.transpose(0, 1, 3, 2), out_norm[:, None],
                            out_valid[:, None], miss[:, None])               # (N, K, J)
    clash = _clashes(match, l)
    if clash.any():
        ni, ki = np.nonzero(clash)
        sub = _pair_block(part, ni, ki).transpose(1, 2, 0) + out_norm[ni, :, None]
        match[ni, ki], cost[ni, ki] = _greedy_assign(sub, out_valid[ni], miss[ni])
    return cost, match


def best_matches(out_u: np.ndarray, out_valid: np.ndarray, ex_u: np.ndarray,
                 ex_valid: np.ndarray, extra: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each output, the exemplar stroke with the lowest matching cost plus ``extra``.

    The same answer as taking the argmin of :func:`match_costs` + ``extra`` over exemplar
    strokes, up to pairs within :data:`TIE_TOLERANCE` of each other, with far less work.
    Every neighbour at its cheapest exemplar neighbour, with collisions ignored, gives a
    lower bound on each pair's cost that is exact where nothing collides.  Each output takes the pair with the lowest bound; if its neighbours do not
    collide there, it costs no more than any other pair's bound, hence no more than any
    other pair's cost, and the choice is final.  Only the few outputs whose choice collides
    settle it greedily, then examine the other pairs whose bound, raised for their own
    collisions (:func:`_collision_bound`), is clearly lower than that.

    Parameters
    ----------
    out_u, out_valid, ex_u, ex_valid : as for :func:`match_costs`
    extra : (N, K) float array, optional
        Added to the matching cost before choosing (the image term).

    Returns
    -------
    best : (N,) int array, index of the chosen exemplar stroke
    cost : (N,) float array, its matching cost (without ``extra``)
    match : (N, J) int array, exemplar slot matched to each output neighbour (L: none)
    """
    n, j = out_valid.shape
    k, l = ex_valid.shape
    part, out_norm, miss = _pair_costs(out_u, out_valid, ex_u, ex_valid)
    bound = _summed(_cheapest(part, out_norm, miss))                        # (N, K)
    total = bound if extra is None else bound + extra
    best = total.argmin(axis=1)
    cost = bound[np.arange(n), best]
    match = _cheapest_slots(_pair_block(part, np.arange(n), best), out_norm, out_valid, miss)
    rows = np.nonzero(_clashes(match[:, None, :], l)[:, 0])[0]
    if len(rows) == 0:
        return best, cost, match
    # settle the colliding choices, then look at the pairs that could still beat them:
    # those whose bound, raised for their own collisions, is clearly lower
    ks = best[rows]
    sub = _pair_block(part, rows, ks).transpose(1, 2, 0) + out_norm[rows, :, None]
    match[rows], cost[rows] = _greedy_assign(sub, out_valid[rows], miss[rows])
    threshold = cost[rows] if extra is None else cost[rows] + extra[rows, ks]
    raised = _collision_bound(np.take(part, rows, axis=1), out_norm[rows], out_valid[rows],
                              miss[rows], bound[rows])                      # (P, K)
    if extra is not None:
        raised += extra[rows]
    # a pair within TIE_TOLERANCE of the settled choice cannot beat it by more; many do
    # tie (exemplar strokes of a regular hatch have the same neighbourhood), and settling
    # them all would cost most of the matching time
    challenge = raised < threshold[:, None] - TIE_TOLERANCE
    challenge[np.arange(len(rows)), ks] = False
    pi, ki = np.nonzero(challenge)
    if len(pi) == 0:
        return best, cost, match
    o_total = np.full(challenge.shape, np.inf)
    o_total[np.arange(len(rows)), ks] = threshold
    # each challenger's own cost: exact where its neighbours do not collide, else settled
    ci = rows[pi]
    c_match = _cheapest_slots(_pair_block(part, ci, ki), out_norm[ci], out_valid[ci], miss[ci])
    c_cost = bound[ci, ki]
    clash = _clashes(c_match[:, None, :], l)[:, 0]
    if clash.any():
        si = ci[clash]
        sub = _pair_block(part, si, ki[clash]).transpose(1, 2, 0) + out_norm[si, :, None]
        c_match[clash], c_cost[clash] = _greedy_assign(sub, out_valid[si], miss[si])
    o_total[pi, ki] = c_cost if extra is None else c_cost + extra[ci, ki]
    # every pair left out has a raised bound, hence a cost, above the threshold
    o_best = o_total.argmin(axis=1)
    moved = np.nonzero(o_best != ks)[0]
    which = np.full((len(rows), k), -1, np.int64)
    which[pi, ki] = np.arange(len(pi))
    chosen = which[moved, o_best[moved]]
    best[rows[moved]] = o_best[moved]
    cost[rows[moved]] = c_cost[chosen]
    match[rows[moved]] = c_match[chosen]
    return best, cost, match


def _collision_bound(part: np.ndarray, out_norm: np.ndarray, out_valid: np.ndarray,
                     miss: np.ndarray, bound: np.ndarray) -> np.ndarray:
    """A lower bound on each pair's matching cost that accounts for its collisions.

    Where several output neighbours have the same cheapest exemplar slot, at most one of
    them keeps it; each other pays at least its second cheapest option (another slot, or
    unmatched).  So the bound rises by the gains (second minus first) of every colliding
    neighbour but the one with the largest gain, slot by slot.  No assignment, greedy or
    optimal, costs less.

    Parameters
    ----------
    part : (L, P, J, K) float32 array; out_norm, miss : (P, J); out_valid : (P, J) bool
        As :func:`_pair_costs` returns them, for a few outputs.
    bound : (P, K) float array, the collision-blind bound of the same pairs

    Returns
    -------
    (P, K) float array
    """
    l = part.shape[0]
    sq = part + out_norm[:, :, None]
    first = sq[0].copy()                                                     # (P, J, K)
    second = np.full_like(first, np.inf)
    slot = np.zeros(first.shape, np.int8)
    for col in range(1, l):
        value = sq[col]
        better = value < first
        np.minimum(second, np.where(better, first, value), out=second)
        np.copyto(first, value, where=better)
        slot[better] = col
    cap = miss[:, :, None]
    matched = ~(first > cap) & out_valid[:, :, None]
    gain = np.where(matched, np.minimum(second, cap) - np.maximum(first, 0.0), 0.0)
    raised = bound + gain.sum(axis=1)
    for col in range(l):
        raised -= np.where(matched & (slot == col), gain, 0.0).max(axis=1)
    return raised


def _summed(nearest: np.ndarray) -> np.ndarray:
    """(N, K) float64 sum over the J axis of an (N, J, K) array, by J adds (no reduction)."""
    total = nearest[:, 0].astype(np.float64)
    for slot in range(1, nearest.shape[1]):
        total += nearest[:, slot]
    return total


def _cheapest(part: np.ndarray, out_norm: np.ndarray, miss: np.ndarray) -> np.ndarray:
    """(N, J, K) cost of each output neighbour at its cheapest exemplar slot, or unmatched.

    ``part``, ``out_norm`` and ``miss`` as :func:`_pair_costs` returns them.
    """
    # pairwise minimum over the few slots, each a contiguous block
    nearest = part[0].copy()
    for slot in range(1, part.shape[0]):
        np.minimum(nearest, part[slot], out=nearest)
    nearest += out_norm[:, :, None]
    np.maximum(nearest, 0.0, out=nearest)       # rounding can dip just below zero
    np.minimum(nearest, miss[:, :, None], out=nearest)
    return nearest


def _cheapest_slots(block: np.ndarray, out_norm: np.ndarray, out_valid: np.ndarray,
                    miss: np.ndarray) -> np.ndarray:
    """Cheapest exemplar slot of each output neighbour, L where it stays unmatched.

    ``block`` is (L, ..., J), a selection of :func:`_pair_costs`' bracket (see
    :func:`_pair_block`); ``out_norm``, ``out_valid`` and ``miss`` broadcast against
    (..., J).  Returns an int64 array (..., J).
    """
    # a running minimum over the few slots, each a contiguous block
    lowest = block[0].copy()
    slot = np.zeros(lowest.shape, np.int64)
    for col in range(1, block.shape[0]):
        better = block[col] < lowest
        np.copyto(lowest, block[col], where=better)
        slot[better] = col
    lowest += out_norm
    slot[(lowest > miss) | ~out_valid] = block.shape[0]
    return slot


# OpenBLAS runs a product on one thread only when M * N * K is at most this; above it, it
# wakes a second thread that competes with the correction term's worker for the second
# core (the whole synthesis ran 10% slower for it on the 2-core development machine).
_SINGLE_THREAD_PRODUCT = 65536 * 4


def _pair_costs(out_u, out_valid, ex_u, ex_valid):
    """Squared difference of every output neighbour with every exemplar neighbour, in parts.

    |a - b|^2 = |a|^2 + (|b|^2 - 2 a.b), and the bracket for all pairs is a matrix product
    of [a, 1] with [-2 b, |b|^2].  |a|^2 is the same for every exemplar slot, so it is added
    only after the cheapest slot is found.

    Returns
    -------
    part : (L, N, J, K) float32 array
        ``part[l, n, j, k]`` = |ex_u[k, l]|^2 - 2 out_u[n, j] . ex_u[k, l]; 1e30 where the
        exemplar slot is invalid.  Slot first, exemplar stroke last: the cheapest slot is an
        elementwise minimum of L contiguous blocks.
    out_norm : (N, J) float32 array, |out_u[n, j]|^2
    miss : (N, J) float32 array, :func:`missing_costs`
    """
    n, j, _ = out_u.shape
    k, l, _ = ex_u.shape
    miss = missing_costs(out_u, out_valid).astype(np.float32)
    # float32 halves the memory traffic of the largest array of an iteration; offsets are
    # O(1), so single precision loses nothing that matters.  1e30, not inf, for an invalid
    # slot: a BLAS kernel need not keep inf intact.
    ex32 = ex_u.astype(np.float32)
    right = np.empty((l, 5, k), np.float32)
    right[:, :4] = -2.0 * ex32.transpose(1, 2, 0)
    right[:, 4] = np.where(ex_valid.T, (ex32 ** 2).sum(axis=2).T, np.float32(1e30))
    left = np.ones((n * j, 5), np.float32)
    left[:, :4] = out_u.reshape(n * j, 4)
    out_norm = np.einsum("ij,ij->i", left[:, :4], left[:, :4]).reshape(n, j)
    part = np.empty((l, n * j, k), np.float32)
    step = max(_SINGLE_THREAD_PRODUCT // (5 * k), 1)
    for slot in range(l):
        for start in range(0, n * j, step):
            np.matmul(left[start:start + step], right[slot], out=part[slot, start:start + step])
    return part.reshape(l, n, j, k), out_norm, miss


def _pair_block(part: np.ndarray, rows: np.ndarray, ks: np.ndarray) -> np.ndarray:
    """(L, P, J) bracket of output ``rows[p]`` against exemplar stroke ``ks[p]``."""
    l, n, j, k = part.shape
    # one flat gather: several times faster than fancy indexing on two separated axes
    flat = (rows[:, None] * j + np.arange(j)) * k + ks[:, None]            # (P, J)
    return np.take(part.reshape(l, n * j * k), flat, axis=1)


def _clashes(match: np.ndarray, unmatched: int) -> np.ndarray:
    """(N, K) bool: True where two output neighbours took the same exemplar slot."""
    j = match.shape[2]
    clash = np.zeros(match.shape[:2], bool)
    for a in range(j):
        ma = match[:, :, a]
        for b in range(a + 1, j):
            clash |= (ma == match[:, :, b]) & (ma < unmatched)
    return clash


def _greedy_assign(sq: np.ndarray, row_valid: np.ndarray,
                   miss: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Greedy assignment for small problems: fix the cheapest free pair, repeat.

    Parameters
    ----------
    sq : (P, J, L) float array, at least ``miss`` where not allowed
    row_valid : (P, J) bool array
    miss : (P, J) float array, cost of leaving a row unmatched

    Returns
    -------
    match : (P, J) int array, L for unmatched; cost : (P,) float array
    """
    p, j, l = sq.shape
    work = np.where(row_valid[:, :, None] & (sq < miss[:, :, None]), sq, np.float32(np.inf))
    match = np.full((p, j), l, np.int64)
    cost = miss.sum(axis=1, dtype=np.float64)
    rows = np.arange(p)
    for _ in range(j):
        flat = work.reshape(p, j * l).argmin(axis=1)
        r, c = np.divmod(flat, l)
        value = work[rows, r, c]
        ok = np.isfinite(value)
        if not ok.any():
            break
        match[rows[ok], r[ok]] = c[ok]
        cost[ok] += value[ok].astype(np.float64) - miss[rows[ok], r[ok]]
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
    from scipy.optimize import linear_sum_assignment  # a test and benchmark reference only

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
