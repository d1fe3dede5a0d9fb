import numpy as np

import pytest

import core.spatial
from core.spatial import grouped_pairs, fast_tree, mask_box, pairs_within


def test_mask_box_is_the_bounding_box_grown_and_clipped():
    mask = np.zeros((20, 30), bool)
    mask[5, 7] = mask[12, 3] = True
    assert mask_box(mask) == (slice(5, 13), slice(3, 8))
    assert mask_box(mask, 4) == (slice(1, 17), slice(0, 12))      # clipped at column 0
    assert mask_box(mask, 50) == (slice(0, 20), slice(0, 30))


def test_grouped_pairs_hold_every_site_within_each_points_reach():
    rng = np.random.default_rng(3)
    points, sites = rng.uniform(0, 50, (60, 2)), rng.uniform(0, 50, (200, 2))
    reach = rng.uniform(0.5, 12.0, 60)
    reach[::10] = 0.0                                    # no reach: no pairs
    point, site = grouped_pairs(points, reach, fast_tree(sites))
    found = set(zip(point.tolist(), site.tolist()))
    gap = np.hypot(*(points[:, None, :] - sites[None, :, :]).transpose(2, 0, 1))
    assert {(i, j) for i, j in zip(*np.nonzero(gap < reach[:, None]))} <= found
    assert not (reach[point] == 0).any()
    # the extra pairs stay within the group's largest reach, at most 1.5 times a point's own
    assert np.all(gap[point, site] <= 1.5 * reach[point] + 1e-9)


@pytest.mark.parametrize("order", ["along_y", "shuffled"])
def test_pairs_within_split_on_two_threads_finds_the_pairs_of_one_query(monkeypatch, order):
    rng = np.random.default_rng(8)
    points = rng.uniform(0, 60, (3000, 2))
    points[100] = points[2900]                  # a pair at distance 0, across the halves
    points[5:8] = points[1:4] + [0.0, 2.5]      # pairs exactly at the reach
    if order == "along_y":
        points = points[np.argsort(points[:, 1])]
    expected = fast_tree(points).query_pairs(2.5, output_type="ndarray")
    monkeypatch.setattr(core.spatial, "SPLIT_PAIRS_POINTS", 1000)
    a, b = pairs_within(points, 2.5)
    assert np.all(a < b)
    assert sorted(zip(a.tolist(), b.tolist())) == sorted(map(tuple, expected.tolist()))
    assert len(expected) > 3000 * 0.5               # many pairs, some across the halves


def _pair_sets(first, second, both_ways):
    both = set(zip(first[:both_ways].tolist(), second[:both_ways].tolist()))
    one_way = set(zip(first[both_ways:].tolist(), second[both_ways:].tolist()))
    return both, one_way


@pytest.mark.parametrize("order", ["bands", "shuffled"])
@pytest.mark.parametrize("fixed", [0, 40])
def test_pairs_shared_between_two_threads_are_the_pairs_of_one_thread(order, fixed):
    from core.spatial import pairs_within_reach, shared_pairs_within_reach, spatial_order
    from core.worker import DaemonWorker
    rng = np.random.default_rng(11)
    count = 4000
    centres = rng.uniform(0, 200, (count, 2))
    centres[7] = centres[3000]                    # coincident, across the cut when banded
    centres[9] = centres[2500] + [0.0, 5.0]       # exactly at the reach
    if order == "bands":
        centres = centres[spatial_order(centres, 10.0)]
    sites = np.concatenate([centres, rng.uniform(-10, 210, (fixed, 2))])
    reach = np.full(count, 5.0)
    expected = _pair_sets(*pairs_within_reach(sites, count, reach))
    worker = DaemonWorker("test-pairs")
    try:
        for cut in (1, 1200, count - 1):
            joined = shared_pairs_within_reach(sites, count, reach, cut, worker.submit)
            first, second, both_ways = joined()
            assert np.all(first[:both_ways] < second[:both_ways])
            assert _pair_sets(first, second, both_ways) == expected
    finally:
        worker.shutdown()
    assert len(expected[0]) > count and (len(expected[1]) > 0) == (fixed > 0)


def test_pairs_shared_with_a_reach_that_varies_much_are_made_on_the_other_thread():
    from core.spatial import pairs_within_reach, shared_pairs_within_reach
    rng = np.random.default_rng(12)
    sites = rng.uniform(0, 100, (900, 2))
    reach = rng.uniform(1.0, 8.0, 900)
    calls = []

    def submit(fn, *args):
        from concurrent.futures import Future
        calls.append(fn)
        done = Future()
        done.set_result(fn(*args))
        return done

    first, second, both_ways = shared_pairs_within_reach(sites, 900, reach, 300, submit)()
    assert calls == [pairs_within_reach]
    expected = pairs_within_reach(sites, 900, reach)
    assert both_ways == expected[2]
    assert np.array_equal(first, expected[0]) and np.array_equal(second, expected[1])
