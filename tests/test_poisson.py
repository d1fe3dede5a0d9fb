import numpy as np
import pytest
from scipy.spatial import cKDTree

from core.poisson import poisson_disk
from fixtures.scenes import disk


def min_pair_ratio(points, dist_at):
    pairs = cKDTree(points).query_pairs(float(dist_at.max()) * 1.01, output_type="ndarray")
    gap = np.linalg.norm(points[pairs[:, 0]] - points[pairs[:, 1]], axis=1)
    return np.min(gap / (0.5 * (dist_at[pairs[:, 0]] + dist_at[pairs[:, 1]])))


def test_samples_keep_their_distance_stay_inside_and_nearly_fill():
    region = disk((200, 200), (100, 100), 80)
    pts = poisson_disk(region, 6.0, np.random.default_rng(0))
    assert min_pair_ratio(pts, np.full(len(pts), 6.0)) >= 1.0
    assert region[np.floor(pts[:, 1]).astype(int), np.floor(pts[:, 0]).astype(int)].all()
    # maximal dart throwing reaches ~0.68 / d^2; two rounds reach ~0.58 of it
    density = len(pts) * 36.0 / region.sum()
    assert 0.54 < density < 0.68
    more = poisson_disk(region, 6.0, np.random.default_rng(0), rounds=4)
    assert len(more) > len(pts)                    # later rounds fill the gaps


def test_spatially_varying_distance_changes_local_density():
    region = np.ones((120, 240), bool)
    dist = np.where(np.arange(240)[None, :] < 120, 4.0, 8.0) * np.ones((120, 1))
    pts = poisson_disk(region, dist, np.random.default_rng(1))
    left = np.sum(pts[:, 0] < 110)
    right = np.sum(pts[:, 0] >= 130)
    assert 3.0 < left / right < 5.0        # density ~ 1 / d^2: ratio 4
    d_at = dist[np.floor(pts[:, 1]).astype(int), np.floor(pts[:, 0]).astype(int)]
    assert min_pair_ratio(pts, d_at) >= 1.0


def test_fixed_points_are_respected_and_not_returned():
    region = np.ones((60, 60), bool)
    fixed = np.array([[30.0, 30.0], [10.0, 10.0]])
    pts = poisson_disk(region, 5.0, np.random.default_rng(2), fixed=fixed)
    assert np.min(np.linalg.norm(pts[:, None] - fixed[None], axis=2)) >= 5.0
    assert not any(np.allclose(p, f) for p in pts for f in fixed)


def test_same_generator_state_same_samples_and_empty_region_gives_none():
    region = disk((80, 80), (40, 40), 30)
    a = poisson_disk(region, 4.0, np.random.default_rng(5))
    b = poisson_disk(region, 4.0, np.random.default_rng(5))
    c = poisson_disk(region, 4.0, np.random.default_rng(6))
    np.testing.assert_array_equal(a, b)
    assert len(a) != len(c) or not np.allclose(a, c)
    assert poisson_disk(np.zeros((10, 10), bool), 2.0, np.random.default_rng(0)).shape == (0, 2)


def test_non_positive_distance_is_refused():
    with pytest.raises(ValueError, match="positive"):
        poisson_disk(np.ones((10, 10), bool), 0.0, np.random.default_rng(0))


def test_conflicting_pairs_are_found_once_whatever_the_spread_of_distances():
    from core.poisson import _conflicting_pairs
    rng = np.random.default_rng(6)
    points = rng.uniform(0, 60, (400, 2))
    for dist in (np.full(400, 5.0),                    # one distance: one k-d tree query
                 rng.uniform(1.0, 16.0, 400),          # a factor of 16: grouped queries
                 np.repeat([2.0, 9.0], 200)):          # ties within each group
        a, b = _conflicting_pairs(points, dist)
        found = {(min(i, j), max(i, j)) for i, j in zip(a.tolist(), b.tolist())}
        assert len(found) == len(a)                    # no pair twice
        gap = np.hypot(*(points[:, None, :] - points[None, :, :]).transpose(2, 0, 1))
        close = gap < 0.5 * (dist[:, None] + dist[None, :])
        want = {(i, j) for i, j in zip(*np.nonzero(np.triu(close, 1)))}
        assert found == want


@pytest.mark.parametrize("distance", ["uniform", "varying"])
def test_fixed_points_out_of_reach_change_nothing_and_near_ones_are_kept_away(distance):
    """Only candidates within reach of the fixed points' box are checked against them."""
    region = disk((120, 160), (80, 60), 50)
    yy, xx = np.mgrid[:120, :160]
    d = 4.0 if distance == "uniform" else 3.0 + 3.0 * xx / 160.0
    alone = poisson_disk(region, d, np.random.default_rng(2))
    far = poisson_disk(region, d, np.random.default_rng(2),
                       fixed=np.array([[400.0, 300.0], [-90.0, 20.0]]))
    np.testing.assert_array_equal(alone, far)
    # fixed points in one corner of the region: the samples there keep their distance
    fixed = np.array([[45.0, 40.0], [50.0, 44.0], [41.0, 47.0]])
    near = poisson_disk(region, d, np.random.default_rng(2), fixed=fixed)
    d_at = np.broadcast_to(d, region.shape)
    gap, idx = cKDTree(fixed).query(near)
    own = d_at[near[:, 1].astype(int), near[:, 0].astype(int)]
    other = d_at[fixed[idx, 1].astype(int), fixed[idx, 0].astype(int)]
    assert np.all(gap >= 0.5 * (own + other) - 1e-9)
    assert not np.array_equal(near, alone)
