"""Spatial helpers shared by the synthesis steps: k-d trees, pairs within reach, mask boxes."""

from __future__ import annotations

import threading

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["REACH_GROUP_FACTOR", "SPLIT_PAIRS_POINTS", "fast_tree", "grouped_pairs",
           "mask_box", "pairs_within", "pairs_within_reach", "shared_pairs_within_reach",
           "spatial_order"]

# Reaches that differ by up to this factor share one k-d tree query at the largest of them.
# A query costs about (query reach / own reach)^2 pairs per point, so a radius map that
# spans a factor of 16 would otherwise cost 256 times the pairs where points are densest.
REACH_GROUP_FACTOR = 1.5


def fast_tree(points: np.ndarray) -> cKDTree:
    """A k-d tree over (N, 2) points with sliding-midpoint splits.

    It builds faster than scipy's default (balanced, compact) tree and answers the pair
    and nearest-neighbour queries used here as fast.
    """
    return cKDTree(points, balanced_tree=False, compact_nodes=False)


SPLIT_PAIRS_POINTS = 100_000
"""From this many points on, :func:`pairs_within` queries two halves on two threads (a
k-d tree's pair query releases the GIL; on a 100,000-stroke fill's 535,000 Poisson
candidates it is about 0.2 s of one core)."""


def pairs_within(points: np.ndarray, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """Every pair of points at most ``reach`` apart, once, as ``query_pairs`` finds them.

    From :data:`SPLIT_PAIRS_POINTS` points on, the first and the second half of the points
    are queried on two threads, then the pairs across them from the points within reach of
    the other half's extent in y.  Any order of the points gives the same pairs; points
    ordered along y, as the Poisson candidates' bands are, keep that strip thin.

    Parameters
    ----------
    points : (N, 2) float array, pixels
    reach : float, pixels

    Returns
    -------
    a, b : (P,) int arrays, ``a < b``, in no particular order
    """
    n = len(points)
    if n < SPLIT_PAIRS_POINTS:
        pairs = fast_tree(points).query_pairs(reach, output_type="ndarray")
        return pairs[:, 0], pairs[:, 1]
    half = n // 2
    first, second = points[:half], points[half:]
    done: dict = {}

    def first_pairs():
        try:
            done["pairs"] = fast_tree(first).query_pairs(reach, output_type="ndarray")
        except Exception as error:        # handed to the caller below
            done["error"] = error

    thread = threading.Thread(target=first_pairs, name="autostroke-pairs", daemon=True)
    thread.start()
    try:
        own = fast_tree(second).query_pairs(reach, output_type="ndarray") + half
        near_second = np.flatnonzero(first[:, 1] >= second[:, 1].min() - reach)
        near_first = np.flatnonzero(second[:, 1] <= first[:, 1].max() + reach)
        across = fast_tree(first[near_second]).sparse_distance_matrix(
            fast_tree(second[near_first]), reach, output_type="ndarray")
    finally:
        thread.join()
    if "error" in done:
        raise done["error"]
    pairs = done["pairs"]
    return (np.concatenate([pairs[:, 0], own[:, 0], near_second[across["i"]]]),
            np.concatenate([pairs[:, 1], own[:, 1], half + near_first[across["j"]]]))


def grouped_pairs(points: np.ndarray, reach: np.ndarray, sites: cKDTree
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Every (point, site) pair closer than the point's reach, with reaches grouped.

    Points whose reaches differ by up to :data:`REACH_GROUP_FACTOR` are queried together at
    their largest reach, so the pairs returned beyond a point's own reach are at most about
    ``REACH_GROUP_FACTOR ** 2`` times those within it.

    Parameters
    ----------
    points : (N, 2) float array, pixels
    reach : (N,) float array, pixels; points with no positive reach get no pairs
    sites : cKDTree over the sites, pixels

    Returns
    -------
    point, site : (P,) int arrays
        Index into ``points`` and into the tree's data; a pair farther than the point's reach
        may appear (the caller filters by distance), a point's pair with itself too when
        ``points`` are among the sites.
    """
    has_reach = np.flatnonzero(reach > 0)
    if len(has_reach) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    r_min = float(reach[has_reach].min())
    group = np.floor(np.log(reach[has_reach] / r_min) / np.log(REACH_GROUP_FACTOR))
    point, site = [], []
    for g in np.unique(group):
        members = has_reach[group == g]
        near = fast_tree(points[members]).sparse_distance_matrix(
            sites, float(reach[members].max()), output_type="ndarray")
        point.append(members[near["i"]])
        site.append(near["j"].astype(np.int64))
    return np.concatenate(point), np.concatenate(site)


def mask_box(mask: np.ndarray, margin: int = 0) -> tuple[slice, slice]:
    """Rows and columns of a non-empty mask's bounding box, grown by ``margin`` pixels.

    Two axis reductions, not ``np.nonzero`` over every pixel.  The box is clipped to the
    mask's shape.
    """
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    h, w = mask.shape
    return (slice(max(int(rows[0]) - margin, 0), min(int(rows[-1]) + margin + 1, h)),
            slice(max(int(cols[0]) - margin, 0), min(int(cols[-1]) + margin + 1, w)))


def spatial_order(points: np.ndarray, band: float) -> np.ndarray:
    """(N,) int array: an order of (N, 2) points in bands ``band`` pixels tall, top to
    bottom, left to right in each: neighbours in the plane sit near each other in it."""
    x, y = points[:, 0], points[:, 1]
    rows = np.floor((y - y.min()) / band)
    return np.argsort(rows * (float(x.max() - x.min()) + 1.0) + (x - x.min()), kind="stable")


def pairs_within_reach(sites: np.ndarray, count: int, reach: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray, int]:
    """Index pairs of sites within ``reach`` of a centre (the first ``count`` sites).

    Returns
    -------
    first, second : (P,) int arrays
        The first ``both_ways`` pairs join two centres and are listed once (``first <
        second``): each is a pair of either centre.  The rest are (centre, site) pairs
        read one way.  Farther pairs may come too (the caller filters by distance); pairs
        between two non-centres are never made.
    both_ways : int
    """
    r_min, r_max = float(reach[reach > 0].min()), float(reach.max())
    if r_max > REACH_GROUP_FACTOR * r_min:
        # one query at the largest reach would cost (largest / own reach)^2 pairs per dense
        # centre: query groups of similar reach instead
        first, second = grouped_pairs(sites[:count], reach, fast_tree(sites))
        return first, second, 0
    # one query: pairs among the centres, then each centre's pairs with the other sites
    centres = fast_tree(sites[:count])
    pairs = centres.query_pairs(r_max, output_type="ndarray")
    if len(sites) == count:
        return pairs[:, 0], pairs[:, 1], len(pairs)
    cross = centres.sparse_distance_matrix(fast_tree(sites[count:]), r_max,
                                           output_type="ndarray")
    first = np.concatenate([pairs[:, 0], cross["i"]])
    second = np.concatenate([pairs[:, 1], cross["j"].astype(np.int64) + count])
    return first, second, len(pairs)


def shared_pairs_within_reach(sites: np.ndarray, count: int, reach: np.ndarray, cut: int,
                              submit):
    """:func:`pairs_within_reach` made on two threads: the pairs among centres ``0 .. cut -
    1`` on the calling thread, the rest through ``submit``, which runs a call on another.

    Meant for centres in bands along y (:func:`spatial_order`): the first ``cut`` then
    lie above the others, and the pairs across them come from the thin strip where the
    two parts meet.  Any order gives the same pairs (in another order), only more slowly;
    so does a reach that varies more than :data:`REACH_GROUP_FACTOR` (all of it is then
    made through ``submit``).

    Parameters
    ----------
    sites, count, reach : as :func:`pairs_within_reach`
    cut : int, 0 < cut < count
    submit : callable (fn, *args) -> Future
        For example :meth:`core.worker.DaemonWorker.submit`.

    Returns
    -------
    callable () -> tuple
        Called later, it makes this thread's share and returns what
        :func:`pairs_within_reach` returns: the caller does other work in between, while
        the other thread makes its share.
    """
    r_min, r_max = float(reach[reach > 0].min()), float(reach.max())
    if r_max > REACH_GROUP_FACTOR * r_min or not 0 < cut < count:
        pending = submit(pairs_within_reach, sites, count, reach)
        return pending.result
    pending = submit(_pairs_below_cut, sites, count, cut, r_max)

    def joined() -> tuple:
        tree = fast_tree(sites[:cut])
        own = tree.query_pairs(r_max, output_type="ndarray")
        own_site = _pairs_with_sites(tree, sites[count:], r_max)
        rest, across_first, across_second, rest_site = pending.result()
        first = np.concatenate([own[:, 0], rest[:, 0] + cut, across_first,
                                own_site[0], rest_site[0] + cut])
        second = np.concatenate([own[:, 1], rest[:, 1] + cut, across_second,
                                 own_site[1] + count, rest_site[1] + count])
        return first, second, len(own) + len(rest) + len(across_first)

    return joined


def _pairs_with_sites(centres: cKDTree, sites: np.ndarray, reach: float
                      ) -> tuple[np.ndarray, np.ndarray]:
    """(centre, site) index pairs at most ``reach`` apart, from a tree over the centres."""
    if len(sites) == 0:
        empty = np.zeros(0, np.int64)
        return empty, empty
    near = centres.sparse_distance_matrix(fast_tree(sites), reach, output_type="ndarray")
    return near["i"].astype(np.int64), near["j"].astype(np.int64)


def _pairs_below_cut(sites: np.ndarray, count: int, cut: int, reach: float) -> tuple:
    """The share of :func:`shared_pairs_within_reach` made on the other thread.

    Returns
    -------
    rest : (P, 2) int array, pairs among centres ``cut ..`` (indices from ``cut``)
    across_first, across_second : (Q,) int arrays, pairs of a centre before ``cut`` and
        one from it
    rest_site : two (R,) int arrays, (centre from ``cut``, site from ``count``) pairs
    """
    above, below = sites[:cut], sites[cut:count]
    tree = fast_tree(below)
    rest = tree.query_pairs(reach, output_type="ndarray")
    # a pair across the cut is at most ``reach`` apart in y; the margin covers the
    # rounding of the bounds (more candidates only cost time)
    margin = reach * (1.0 + 1e-9) + 1e-9
    near_below = np.flatnonzero(below[:, 1] <= above[:, 1].max() + margin)
    near_above = np.flatnonzero(above[:, 1] >= below[:, 1].min() - margin)
    if len(near_above) and len(near_below):
        across = fast_tree(above[near_above]).sparse_distance_matrix(
            fast_tree(below[near_below]), reach, output_type="ndarray")
        across_first, across_second = near_above[across["i"]], cut + near_below[across["j"]]
    else:
        across_first = across_second = np.zeros(0, np.int64)
    return rest, across_first, across_second, _pairs_with_sites(tree, sites[count:], reach)
