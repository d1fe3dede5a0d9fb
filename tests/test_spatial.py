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
