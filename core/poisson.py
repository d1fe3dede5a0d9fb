"""Poisson-disk sampling of a region with a spatially varying minimum distance."""

from __future__ import annotations

import numpy as np

from .limits import MAX_STROKES
from .spatial import REACH_GROUP_FACTOR, fast_tree, grouped_pairs, pairs_within

__all__ = ["EDGE_SAMPLES", "PACKING", "boundary_length", "expected_samples", "poisson_disk"]

PACKING = 0.58
"""Samples per pixel that :func:`poisson_disk` leaves, times the distance squared (see its
Notes): the basis of every cost estimate made before sampling."""


EDGE_SAMPLES = 0.12
"""Samples per unit of a region's boundary length over the distance, on top of its area's:
darts at an edge have no neighbours beyond it, so a band no wider than the distance holds
a line of them, where its area counts a fraction of one.  Measured with a 3.5x metric:
a square placed 1.02 times its area's estimate, a disk 1.13, bands and stripes thinner
than the distance along the axis 1.3-2.6; with the term 0.97-0.98, 0.98-1.0 and
0.98-1.36."""


def boundary_length(region: np.ndarray, metric: np.ndarray) -> float:
    """Length of the region's pixel outline (the image's edge included) mapped by
    ``metric`` (2, 2): its vertical edges count the length of the metric's image of (0, 1),
    its horizontal ones that of (1, 0)."""
    rows, cols = np.nonzero(region.any(axis=1))[0], np.nonzero(region.any(axis=0))[0]
    if not len(rows):
        return 0.0
    box = region[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1]
    # the box's own edge counts where the region reaches it; the inner edges a band of
    # rows at a time (a padded copy and two full-size comparisons took 250 ms on first
    # use at 4096 x 4096, the page faults of 50 MB)
    vertical = np.count_nonzero(box[:, 0]) + np.count_nonzero(box[:, -1])
    horizontal = np.count_nonzero(box[0]) + np.count_nonzero(box[-1])
    band = max(1, 262_144 // box.shape[1])
    for top in range(0, box.shape[0], band):
        part = box[top:top + band + 1]                 # one row of overlap for the next
        vertical += np.count_nonzero(part[:-1, 1:] != part[:-1, :-1]) if len(part) > band \
            else np.count_nonzero(part[:, 1:] != part[:, :-1])
        horizontal += np.count_nonzero(part[1:] != part[:-1])
    metric = np.asarray(metric, np.float64)
    return float(vertical * np.hypot(*metric[:, 1]) + horizontal * np.hypot(*metric[:, 0]))


def expected_samples(region: np.ndarray, distance, area_scale: float = 1.0,
                     metric: np.ndarray | None = None) -> float:
    """About how many samples :func:`poisson_disk` places in ``region`` at ``distance``.

    Parameters
    ----------
    region : (H, W) bool array
    distance : float or (H, W) float array, pixels, positive in the region
    area_scale : float
        Metric area per pixel (the determinant of :func:`poisson_disk`'s ``metric``).
    metric : (2, 2) float array, optional
        That metric: its estimate adds :data:`EDGE_SAMPLES` per distance of the region's
        outline in it, which a metric stretched along one axis makes count (a band
        across the axis thinner than the distance along it).

    Returns
    -------
    float, possibly inf when a distance is so small its square underflows.
    """
    region = np.asarray(region, bool)
    with np.errstate(divide="ignore", over="ignore"):
        if np.ndim(distance) == 0:
            inv = 1.0 / np.float64(distance)
            count = float(PACKING * area_scale * np.count_nonzero(region) * inv ** 2)
        else:
            d = np.asarray(distance, dtype=np.float64)[region]
            inv = float((1.0 / d).mean()) if len(d) else 0.0
            count = PACKING * area_scale * float((1.0 / d ** 2).sum())
        if metric is not None:
            count += EDGE_SAMPLES * boundary_length(region, metric) * float(inv)
        return count


def _conflicting_pairs(points: np.ndarray, dist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each pair of candidates closer than the mean of their distances, once.

    Parameters
    ----------
    points : (C, 2) float array, pixels; dist : (C,) float array, pixels

    Returns
    -------
    a, b : (P,) int arrays
    """
    d_min, d_max = float(dist.min()), float(dist.max())
    if d_max == d_min:
        # one distance: the tree's own test (no farther than it) is the conflict, but for
        # darts exactly that far apart
        return pairs_within(points, d_max)
    if d_max <= REACH_GROUP_FACTOR * d_min:
        a, b = pairs_within(points, d_max)
    else:
        # one query at the largest distance would cost (largest / own)^2 pairs per dense
        # candidate: 1.3 GB for distances from 1 to 32 px.  A conflicting pair is closer
        # than the larger of its two distances, so each candidate looks as far as its own
        # and keeps the partners with a smaller distance (or the same distance and a lower
        # index): every pair once
        a, b = grouped_pairs(points, dist, fast_tree(points))
        d_a, d_b = np.take(dist, a), np.take(dist, b)
        keep = (d_b < d_a) | ((d_b == d_a) & (b < a))
        a, b = a[keep], b[keep]
    diff = np.take(points, a, axis=0) - np.take(points, b, axis=0)         # np.take: fast
    gap = np.sqrt(diff[:, 0] ** 2 + diff[:, 1] ** 2)
    close = gap < 0.5 * (np.take(dist, a) + np.take(dist, b))
    return a[close], b[close]


def _greedy_independent_set(points: np.ndarray, dist: np.ndarray,
                            priority: np.ndarray) -> np.ndarray:
    """Candidates kept by dart throwing in ``priority`` order, computed in parallel.

    Two candidates conflict when they are closer than the mean of their distances.  Keeping
    every candidate whose priority beats all its live conflicting neighbours, removing those
    neighbours and repeating gives exactly the set that sequential dart throwing in priority
    order keeps (Luby-style rounds with fixed priorities), in a handful of vectorised rounds.

    Parameters
    ----------
    points : (C, 2) float array, pixels
    dist : (C,) float array, pixels, minimum distance at each candidate
    priority : (C,) float array, distinct values

    Returns
    -------
    (C,) bool array, True for kept candidates.
    """
    c = len(points)
    keep = np.zeros(c, bool)
    if c == 0:
        return keep
    a, b = _conflicting_pairs(points, dist)
    # each pair from its lower to its higher priority end: a candidate is a winner when no
    # live pair starts at it, and a winner's neighbours are the starts of its pairs
    swap = np.take(priority, a) > np.take(priority, b)
    a, b = np.where(swap, b, a), np.where(swap, a, b)
    alive = np.ones(c, bool)
    while alive.any():
        beaten = np.zeros(c, bool)
        beaten[a] = True
        winners = alive & ~beaten
        keep |= winners
        alive &= ~winners
        # neighbours of winners can never be kept
        alive[a[np.take(winners, b)]] = False
        # a pair with a settled end never matters again: drop it for good, so each round
        # works on fewer pairs (every pair is live in the first)
        live = np.take(alive, a) & np.take(alive, b)
        a, b = a[live], b[live]
    return keep


def poisson_disk(region: np.ndarray, distance, rng: np.random.Generator, *,
                 fixed: np.ndarray | None = None, oversample: float = 3.0,
                 rounds: int = 2, scale: float = 1.0,
                 metric: np.ndarray | None = None) -> np.ndarray:
    """Sample points in ``region`` no closer to each other than the local ``distance``.

    Parameters
    ----------
    region : (H, W) bool array
        Pixels that may receive samples.
    distance : float or (H, W) float array, pixels
        Minimum distance between samples; two samples conflict when closer than the mean of
        the distances at their two pixels.  Must be positive.
    rng : numpy.random.Generator
        Source of randomness; the same generator state gives the same samples.
    fixed : (F, 2) float array, pixels, optional
        Points already placed (existing strokes): new samples keep their distance from them.
    oversample : float
        Candidates per round, as a multiple of the region's area in units of distance**2.
    rounds : int
        Candidate rounds; later rounds fill gaps left by earlier ones.
    scale : float
        The minimum distance is ``scale * distance``: a spacing field is read at the
        region's pixels and scaled there, not multiplied whole first.
    metric : (2, 2) float array, optional
        Linear map from image offsets to the offsets distances are measured in
        (:class:`core.anisotropy.Stretch`): samples keep ``distance`` apart in it.  None
        measures in pixels.

    Returns
    -------
    (N, 2) float array, pixels (x, y), in dart-throwing order.

    Notes
    -----
    Candidates are drawn at random region pixels, with probability proportional to
    1 / distance**2 so dense parts get as many darts per sample as sparse ones, and jittered
    inside the pixel.  Each round keeps a maximal conflict-free subset in random order (see
    :func:`_greedy_independent_set`), which is dart throwing run in parallel.  Two rounds of
    three-fold oversampling reach about 0.58 / d**2 samples per pixel, 85% of a maximal
    sampling (0.68); a third round adds 4% more samples for a third more time, which the
    solver's relaxation makes unnecessary.
    """
    region = np.asarray(region, bool)
    # flat pixel indices: one array instead of np.nonzero's two, split only when picked
    pixels = np.flatnonzero(region)
    if len(pixels) == 0:
        return np.zeros((0, 2))
    # the field as given, read (and scaled) at the region's pixels only: a scaled or
    # float64 copy of a whole field is 134 MB at 5792 x 2896
    dmap = np.broadcast_to(np.asarray(distance), region.shape)
    uniform = np.ndim(distance) == 0
    scale = float(scale)
    # one distance everywhere needs no per-pixel copy of it
    d_pix = np.full(1, scale * float(distance)) if uniform else \
        scale * np.ravel(dmap)[pixels].astype(np.float64, copy=False)
    if not np.all(d_pix > 0):
        raise ValueError("Poisson-disk distance must be positive everywhere in the region.")
    # distances in the metric: the darts' copies there are what the tree sees
    metric = None if metric is None else np.asarray(metric, dtype=np.float64).reshape(2, 2)
    area_scale = 1.0 if metric is None else abs(float(np.linalg.det(metric)))
    if not area_scale > 0:
        raise ValueError("The Poisson-disk metric must be invertible.")

    def measured(points):
        return points if metric is None else points @ metric.T

    # the cost is known before it is paid: candidates are a few times the samples
    with np.errstate(divide="ignore", over="ignore"):
        if uniform:
            expected = float(len(pixels) / d_pix[0] ** 2)          # numpy: inf, not raise
        else:
            weight = np.square(d_pix)                # 1 / d^2 without a second temporary
            np.divide(1.0, weight, out=weight)
            expected = float(weight.sum())
            cdf = np.cumsum(weight, out=weight)   # in place: one array of the region's size
            del weight
    expected *= area_scale
    if not PACKING * expected <= MAX_STROKES:
        raise ValueError(f"Poisson-disk sampling at this distance would place about "
                         f"{PACKING * expected:,.0f} samples, more than the limit of "
                         f"{MAX_STROKES:,} (core.limits.MAX_STROKES); use a larger distance "
                         "or a smaller region.")
    if not uniform:
        cdf /= cdf[-1]

    accepted = np.zeros((0, 2))
    accepted_d = np.zeros(0)
    if fixed is not None and len(fixed):
        fixed = np.asarray(fixed, dtype=np.float64).reshape(-1, 2)
        h, w = region.shape
        fr = np.clip(np.floor(fixed[:, 1]).astype(np.int64), 0, h - 1)
        fc = np.clip(np.floor(fixed[:, 0]).astype(np.int64), 0, w - 1)
        accepted, accepted_d = fixed, scale * dmap[fr, fc].astype(np.float64)
    accepted_m = measured(accepted)
    n_fixed = len(accepted)
    for _ in range(rounds):
        n_cand = max(int(np.ceil(oversample * expected)), 8)
        if uniform:
            pick = rng.integers(0, len(pixels), n_cand)
        else:
            pick = np.minimum(np.searchsorted(cdf, rng.random(n_cand)), len(pixels) - 1)
        picked = pixels[pick]
        rows = picked // region.shape[1]               # faster than np.divmod
        cols = picked - rows * region.shape[1]
        cand = np.column_stack([cols, rows]) + rng.random((n_cand, 2))
        cand_m = measured(cand)
        cand_d = np.full(n_cand, d_pix[0]) if uniform else d_pix[pick]
        # the tree work runs on the candidates in bands of 8 rows, left to right: a query
        # then meets the tree nodes of the one before (half the time of the random order
        # the darts are drawn in); the draws, their priorities and the order of the
        # samples returned stay those of the random order
        order = np.argsort((rows >> 3) * region.shape[1] + cols)
        near = np.ones(n_cand, bool)
        if len(accepted):
            # with one distance everywhere the nearest accepted sample decides exactly.
            # Nothing beyond the largest conflict distance can conflict: the bound lets the
            # tree stop early, and a missing neighbour reads infinitely far (its index
            # len(accepted) reads the padding)
            k = 1 if uniform else min(4, len(accepted))
            reach = 0.5 * (float(cand_d.max()) + float(accepted_d.max()))
            # only candidates within reach of the accepted samples' box can conflict with
            # one (the first round's are the few fixed points: a query for every
            # candidate cost tens of ms); the others read infinitely far, as the tree's
            # bound makes them
            margin = reach * (1.0 + 1e-9) + 1e-9
            lo, hi = accepted_m.min(axis=0) - margin, accepted_m.max(axis=0) + margin
            ordered = np.take(cand_m, order, axis=0)      # np.take: a fast row gather
            boxed = np.flatnonzero((ordered[:, 0] >= lo[0]) & (ordered[:, 0] <= hi[0])
                                   & (ordered[:, 1] >= lo[1]) & (ordered[:, 1] <= hi[1]))
            # on both cores: the second one's synthesis work (the correction raster, the
            # box-filtered Lab map) is done or nearly by then
            gap, idx = fast_tree(accepted_m).query(np.take(ordered, boxed, axis=0), k=k,
                                                 distance_upper_bound=reach, workers=2)
            if uniform:
                # every conflict distance is d itself, the mean of d and d
                near[boxed] = gap >= d_pix[0]
            else:
                gap, idx = gap.reshape(len(boxed), k), idx.reshape(len(boxed), k)
                padded_d = np.append(accepted_d, 0.0)
                near[boxed] = np.all(
                    gap >= 0.5 * (cand_d[order][boxed][:, None] + padded_d[idx]), axis=1)
            order = order[near]
        # each candidate left keeps the priority it has in the random order
        left = np.zeros(n_cand, bool)
        left[order] = True
        rank = np.cumsum(left) - 1
        priority = rng.permutation(len(order)).astype(float)[rank[order]]
        keep = _greedy_independent_set(np.take(cand_m, order, axis=0),
                                       np.full(len(order), d_pix[0]) if uniform
                                       else cand_d[order], priority)
        kept = np.zeros(n_cand, bool)
        kept[order[keep]] = True
        accepted = np.concatenate([accepted, cand[kept]])
        accepted_m = np.concatenate([accepted_m, cand_m[kept]])
        accepted_d = np.concatenate([accepted_d, cand_d[kept]])
    return accepted[n_fixed:]
