"""Matching neighbourhoods (core/matching.py): the fast assignment against the Hungarian
optimum, the lazy settling against full settling, ties and the collision bound."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from core import Reference, synthesize_detailed
from core.matching import (MISSING_NEIGHBOUR_COST, TIE_TOLERANCE, best_matches,
                           hungarian_cost, match_costs, pack_exemplar)
from core.neighbourhood import neighbour_offsets, quadrant_neighbours
from core.stroke import stroke_summaries
from fixtures.scenes import disk, hatch_row, line_stroke


def test_unique_cheapest_choices_are_optimal_and_clashes_are_settled():
    ex_u = np.zeros((1, 2, 4))
    ex_u[0, 0, :2] = [1, 0]
    ex_u[0, 1, :2] = [0, 1]
    out_u = np.zeros((1, 2, 4))
    out_u[0, 0, :2] = [1.1, 0]       # both prefer slot 0 ...
    out_u[0, 1, :2] = [0.7, 0.5]     # ... the second must take slot 1
    cost, match = match_costs(out_u, np.ones((1, 2), bool), ex_u, np.ones((1, 2), bool))
    assert match[0, 0].tolist() == [0, 1]
    exact = hungarian_cost(out_u, np.ones((1, 2), bool), ex_u, np.ones((1, 2), bool))
    assert np.isclose(cost[0, 0], exact[0, 0])


def test_an_unexplained_close_neighbour_costs_more_than_a_far_one():
    ex_u = np.zeros((1, 1, 4))
    ex_u[0, 0, :2] = [1, 0]
    valid = np.ones((1, 1), bool)
    near = np.zeros((1, 1, 4))
    near[0, 0, :2] = [0, -0.1]
    far = np.zeros((1, 1, 4))
    far[0, 0, :2] = [0, -1.8]
    c_near, _ = match_costs(near, valid, ex_u, valid)
    c_far, _ = match_costs(far, valid, ex_u, valid)
    assert c_far[0, 0] == pytest.approx(MISSING_NEIGHBOUR_COST)
    assert c_near[0, 0] > c_far[0, 0]


def _suite_neighbourhoods():
    """Exemplar and output neighbourhoods from real synthesis results (hatch and stipple)."""
    rng = np.random.default_rng(0)
    ref = Reference.from_array(np.full((160, 160, 3), 255, np.uint8))
    region = disk((160, 160), (80, 80), 70)
    hatch = hatch_row((50, 40), np.pi / 4, 12, 8.0, 14)
    stipple = [line_stroke((60 + 8 * c + 4 * (r % 2) + rng.normal(0, 0.5),
                            60 + 7 * r + rng.normal(0, 0.5)), rng.uniform(0, 3), 2, 2)
               for r in range(4) for c in range(4)]
    for ex in (hatch, stipple):
        # neighbourhoods measured in pixels, as this suite builds them below
        res = synthesize_detailed(ex, ref, region, radius=8.0, existing=ex, iterations=6,
                                  stretch_along=False)
        ep, ev = stroke_summaries(ex)
        ex_r = np.full(len(ep), 8.0)
        ei, eok = quadrant_neighbours(ep, ep, np.zeros(len(ep)), 2 * ex_r, 4,
                                      exclude_self=np.arange(len(ep)))
        ex_u, ex_ok = pack_exemplar(*(neighbour_offsets(ep, ev, np.zeros(len(ep)), ex_r,
                                                        ep, ev, ei, eok), eok))[:2]
        pos = res.centroids
        pv = np.array([s.direction for s in res.strokes])
        n = len(pos)
        sites, sv = np.concatenate([pos, ep]), np.concatenate([pv, ev])
        oi, ook = quadrant_neighbours(sites, pos, np.zeros(n), np.full(n, 16.0), 1,
                                      tree=cKDTree(sites), exclude_self=np.arange(n))
        out_u = neighbour_offsets(pos, pv, np.zeros(n), np.full(n, 8.0), sites, sv, oi, ook)
        # jitter so that the test also sees unsettled, clashing neighbourhoods
        out_u[..., :2] += rng.normal(0, 0.15, out_u[..., :2].shape)
        yield out_u[:150], ook[:150], ex_u, ex_ok


def test_fast_matching_reaches_the_hungarian_energy_within_one_percent():
    for out_u, ok, ex_u, ex_ok in _suite_neighbourhoods():
        fast, _ = match_costs(out_u, ok, ex_u, ex_ok)
        exact = hungarian_cost(out_u, ok, ex_u, ex_ok)
        assert np.all(fast >= exact - 1e-5)          # a real assignment, never below optimum
        # the energy the solver minimises: best exemplar match per output
        e_fast, e_exact = fast.min(axis=1).sum(), exact.min(axis=1).sum()
        assert e_fast <= 1.01 * e_exact
        # and pair by pair, too
        assert fast.sum() <= 1.01 * exact.sum()


def test_lazy_settling_picks_what_full_settling_picks():
    rng = np.random.default_rng(9)
    for out_u, ok, ex_u, ex_ok in _suite_neighbourhoods():
        cost, match = match_costs(out_u, ok, ex_u, ex_ok)
        rows = np.arange(len(out_u))
        for extra in (rng.uniform(0, 0.3, (len(out_u), len(ex_u))), None):
            total = cost + (0.0 if extra is None else extra)
            best, best_cost, best_match = best_matches(out_u, ok, ex_u, ex_ok, extra)
            # the cheapest pair, or one tied with it
            assert np.all(total[rows, best] <= total.min(axis=1) + TIE_TOLERANCE)
            clear = np.sort(total, axis=1)[:, 1] - total.min(axis=1) > TIE_TOLERANCE
            if extra is not None:                # without it, the hatch's strokes all tie
                assert clear.mean() > 0.5
            np.testing.assert_array_equal(best[clear], total.argmin(axis=1)[clear])
            # and the chosen pair's cost and match are those of the full computation
            np.testing.assert_allclose(best_cost, cost[rows, best], rtol=1e-6)
            np.testing.assert_array_equal(best_match, match[rows, best])


def test_outputs_taken_block_by_block_choose_what_they_choose_all_at_once(monkeypatch):
    import core.matching
    rng = np.random.default_rng(3)
    for out_u, ok, ex_u, ex_ok in _suite_neighbourhoods():
        extra = rng.uniform(0, 0.3, (len(out_u), len(ex_u)))
        whole = best_matches(out_u, ok, ex_u, ex_ok, extra)
        # the smallest block (16 outputs): 150 outputs in ten blocks, the last one short
        monkeypatch.setattr(core.matching, "_BLOCK_BYTES", 1)
        blocks = best_matches(out_u, ok, ex_u, ex_ok, extra)
        monkeypatch.undo()
        for a, b in zip(whole, blocks):
            np.testing.assert_array_equal(a, b)


def test_a_tie_between_identical_exemplar_neighbourhoods_goes_either_way_at_no_cost():
    # two exemplar strokes with the same neighbourhood: both colliding outputs may take
    # either, and the cost is the same
    ex_u = np.zeros((2, 2, 4))
    ex_u[:, 0, :2], ex_u[:, 1, :2] = [1.0, 0.0], [0.0, 1.0]
    ex_ok = np.ones((2, 2), bool)
    out_u = np.zeros((1, 2, 4))
    out_u[0, 0, :2], out_u[0, 1, :2] = [1.1, 0.1], [0.9, -0.1]      # both nearest slot 0
    ok = np.ones((1, 2), bool)
    cost, match = match_costs(out_u, ok, ex_u, ex_ok)
    best, best_cost, best_match = best_matches(out_u, ok, ex_u, ex_ok)
    assert cost[0, 0] == pytest.approx(cost[0, 1])
    assert best_cost[0] == pytest.approx(cost[0, 0])
    np.testing.assert_array_equal(best_match[0], match[0, best[0]])


def test_the_collision_bound_lies_between_the_blind_bound_and_every_assignment():
    from core.matching import _cheapest, _collision_bound, _pair_costs, _summed
    for out_u, ok, ex_u, ex_ok in _suite_neighbourhoods():
        part, out_norm, miss = _pair_costs(out_u, ok, ex_u, ex_ok)
        blind = _summed(_cheapest(part, out_norm, miss))
        raised = _collision_bound(part, out_norm, ok, miss, blind)
        greedy, _ = match_costs(out_u, ok, ex_u, ex_ok)
        exact = hungarian_cost(out_u, ok, ex_u, ex_ok)
        assert np.all(raised >= blind - 1e-6)
        assert np.all(raised <= exact + 1e-5)            # a bound on the optimum itself
        assert np.all(raised <= greedy + 1e-5)
        # and it is tighter where neighbours collide
        colliding = greedy > blind + 1e-4
        assert colliding.any()
        assert np.median((raised - blind)[colliding] / (greedy - blind)[colliding]) > 0.5


@pytest.mark.parametrize("helper_start", ["at_once", "late", "never"])
def test_blocks_shared_with_a_helper_thread_choose_what_one_thread_chooses(monkeypatch,
                                                                           helper_start):
    import threading
    import time

    import core.matching
    from core.worker import DaemonWorker
    rng = np.random.default_rng(4)
    # small blocks and settling chunks: both threads take several, and settle several
    monkeypatch.setattr(core.matching, "_BLOCK_BYTES", 1)
    monkeypatch.setattr(core.matching, "_SETTLE_ROWS", 8)
    worker = DaemonWorker("test-matching")
    gates = []
    taken = []
    if helper_start == "at_once":
        # the calling thread searches slowly: the helper surely takes blocks
        caller = threading.current_thread()
        search = core.matching._best_in_block

        def slow(*args):
            if threading.current_thread() is caller:
                time.sleep(0.002)
            return search(*args)
        monkeypatch.setattr(core.matching, "_best_in_block", slow)

    def helper(fn, *args):
        counted = _counting_blocks(args[0], taken)
        if helper_start == "late":
            worker.submit(time.sleep, 0.02)
        if helper_start == "never":              # busy until the caller is done
            gates.append(threading.Event())
            worker.submit(gates[-1].wait)
        return worker.submit(fn, counted)

    try:
        for out_u, ok, ex_u, ex_ok in _suite_neighbourhoods():
            extra = rng.uniform(0, 0.3, (len(out_u), len(ex_u)))
            alone = best_matches(out_u, ok, ex_u, ex_ok, extra)
            shared = best_matches(out_u, ok, ex_u, ex_ok, extra, helper=helper)
            for gate in gates:
                gate.set()
            for a, b in zip(alone, shared):
                np.testing.assert_array_equal(a, b)
        worker.submit(lambda: None).result()      # the helper's calls have all run
    finally:
        for gate in gates:
            gate.set()
        worker.shutdown()
    # a helper that starts after the caller finished takes no block
    if helper_start == "never":
        assert taken == []
    if helper_start == "at_once":
        assert taken


def test_an_error_on_the_helper_thread_reaches_the_caller(monkeypatch):
    import time

    import core.matching
    from core.worker import DaemonWorker
    monkeypatch.setattr(core.matching, "_BLOCK_BYTES", 1)
    search = core.matching._best_in_block

    def slow(*args):                      # the caller is still busy when the helper starts
        time.sleep(0.005)
        return search(*args)
    monkeypatch.setattr(core.matching, "_best_in_block", slow)
    out_u, ok, ex_u, ex_ok = next(_suite_neighbourhoods())
    worker = DaemonWorker("test-matching-error")

    def failing(take):
        take()
        raise RuntimeError("helper failed")

    try:
        with pytest.raises(RuntimeError, match="helper failed"):
            best_matches(out_u, ok, ex_u, ex_ok,
                         helper=lambda fn, search: worker.submit(fn, failing))
    finally:
        worker.shutdown()


def test_a_helper_leaves_the_blocks_it_is_told_to_the_caller(monkeypatch):
    import time

    import core.matching
    from core.worker import DaemonWorker
    monkeypatch.setattr(core.matching, "_BLOCK_BYTES", 1)       # 16 outputs a block
    search = core.matching._best_in_block

    def slow(*args):                      # the caller is still busy when the helper starts
        time.sleep(0.002)
        return search(*args)
    monkeypatch.setattr(core.matching, "_best_in_block", slow)
    out_u, ok, ex_u, ex_ok = next(_suite_neighbourhoods())   # 150 outputs: 10 blocks
    alone = best_matches(out_u, ok, ex_u, ex_ok)
    worker = DaemonWorker("test-matching-leaves")
    taken = []

    def helper(fn, search_blocks):
        return worker.submit(fn, _counting_blocks(search_blocks, taken))

    try:
        shared = best_matches(out_u, ok, ex_u, ex_ok, helper=helper, helper_leaves=6)
        worker.submit(lambda: None).result()
    finally:
        worker.shutdown()
    for a, b in zip(alone, shared):
        np.testing.assert_array_equal(a, b)
    # the helper took blocks from the back, never one of the caller's first six
    assert taken and min(taken) >= 6 * 16 and len(taken) <= 4


def _counting_blocks(search_blocks, taken: list):
    """``search_blocks`` as the helper runs it, noting in ``taken`` each block it takes."""
    def counted(take):
        def counting():
            start = take()
            if start is not None:
                taken.append(start)
            return start
        return search_blocks(counting)
    return counted
