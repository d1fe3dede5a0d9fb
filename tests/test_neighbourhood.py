"""Finding neighbourhoods (core/neighbourhood.py): quadrants in the local frame, reach,
candidates, offsets in units of spacing.  Matching them is tests/test_matching.py."""

import numpy as np

from core.neighbourhood import (candidate_sites, nearest_in_quadrants, neighbour_offsets,
                                quadrant_neighbours, select_quadrants)


def test_quadrants_are_taken_in_the_rotated_local_frame():
    centre = np.array([[0.0, 0.0]])
    sites = np.array([[0.0, 0.0], [3.0, 1.0], [-2.0, 1.0], [-1.0, -3.0], [2.0, -2.0]])
    idx, valid = quadrant_neighbours(sites, centre, np.array([0.0]), np.array([5.0]), 1,
                                     exclude_self=np.array([0]))
    # anticlockwise on screen from +x: (+,+), (-,+), (-,-), (+,-)
    assert valid.all() and idx[0].tolist() == [1, 2, 3, 4]
    turned, _ = quadrant_neighbours(sites, centre, np.array([np.pi / 2]), np.array([5.0]), 1,
                                    exclude_self=np.array([0]))
    # in a frame turned by +90 degrees, site 2 (-2, 1) reads (1, 2): first quadrant
    assert turned[0].tolist() == [2, 3, 4, 1]


def test_reach_and_per_quadrant_limit():
    centre = np.array([[0.0, 0.0]])
    sites = np.array([[1.0, 0.5], [2.0, 0.5], [3.0, 0.5], [4.0, 0.5], [5.0, 0.5], [9.0, 0.5]])
    idx, valid = quadrant_neighbours(sites, centre, np.zeros(1), np.array([6.0]), 4)
    assert valid[0, :4].all() and not valid[0, 4:].any()
    assert idx[0, :4].tolist() == [0, 1, 2, 3]          # nearest four, the fifth left out


def test_each_quadrant_takes_its_nearest_candidate_within_reach():
    rng = np.random.default_rng(4)
    sites = rng.uniform(0, 60, (300, 2))
    centres = sites[:80]
    frame = rng.uniform(-np.pi, np.pi, 80)
    reach = rng.uniform(4, 12, 80)
    for count in (8, 12):
        cand = candidate_sites(sites, centres, count, 12.0, exclude_self=np.arange(80))
        idx, valid = select_quadrants(sites, centres, frame, reach, cand, 1,
                                      nearest_first=True)
        for o in range(80):
            present = cand[o][cand[o] < len(sites)]
            rel = sites[present] - centres[o]
            c, s = np.cos(frame[o]), np.sin(frame[o])
            lx, ly = c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]
            quadrant = np.where(ly < 0, np.where(lx < 0, 2, 3), np.where(lx < 0, 1, 0))
            dist = np.hypot(rel[:, 0], rel[:, 1])
            for q in range(4):
                hits = present[(quadrant == q) & (dist < reach[o])]
                assert valid[o, q] == (len(hits) > 0)
                if len(hits):
                    assert idx[o, q] == hits[0]          # candidates come nearest first


def test_nearest_in_quadrants_matches_a_direct_search_over_every_site():
    rng = np.random.default_rng(11)
    sites = rng.uniform(0, 50, (260, 2))
    sites[5] = sites[4]                      # a coincident pair: not each other's neighbour
    sites[200] = sites[3] + [2.0, 1.0]       # a fixed site at the same distance as ...
    sites[7] = sites[3] + [1.0, 2.0]         # ... a centre in the same quadrant: lower wins
    count = 150                              # the rest are fixed sites, neighbours only
    # one reach (a single k-d tree query), reaches over a factor of 3 (grouped queries),
    # and a few centres with none
    varied = rng.uniform(3, 9, count)
    varied[::37] = 0.0
    cases = [(frame, reach) for reach in (np.full(count, 6.0), varied)
             for frame in (0.0, 0.4, rng.uniform(-np.pi, np.pi, count))]
    for frame, reach in cases:
        idx, valid = nearest_in_quadrants(sites, count, frame, reach)
        angles = np.broadcast_to(frame, (count,))
        for o in range(count):
            rel = sites - sites[o]
            c, s = np.cos(angles[o]), np.sin(angles[o])
            lx, ly = c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]
            quadrant = np.where(ly < 0, np.where(lx < 0, 2, 3), np.where(lx < 0, 1, 0))
            d2 = (rel ** 2).sum(axis=1)
            for q in range(4):
                hits = np.flatnonzero((quadrant == q) & (d2 < reach[o] ** 2) & (d2 > 0))
                assert valid[o, q] == (len(hits) > 0)
                if len(hits):
                    best = hits[d2[hits] == d2[hits].min()].min()
                    assert idx[o, q] == best
    assert valid[3].any() and not (idx[4] == 5).any() and not (idx[5] == 4).any()
    # no centres, or a single site: nothing to find
    assert nearest_in_quadrants(sites, 0, 0.0, np.zeros(0))[1].shape == (0, 4)
    assert not nearest_in_quadrants(sites[:1], 1, 0.0, np.ones(1))[1].any()


def test_offsets_are_in_units_of_spacing_in_the_local_frame():
    u = neighbour_offsets(np.zeros((1, 2)), np.array([[1.0, 0.0]]), np.array([np.pi / 2]),
                          np.array([2.0]), np.array([[0.0, 4.0]]), np.array([[0.0, 1.0]]),
                          np.zeros((1, 1), int), np.ones((1, 1), bool))
    # (0, 4) seen in a frame turned by 90 degrees is (4, 0); /R=2 -> (2, 0)
    np.testing.assert_allclose(u[0, 0], [2.0, 0.0, 0.5, 0.5], atol=1e-12)
