"""Benchmark of the synthesis engine: time per phase, peak memory, placement ratio, spacing.

Run with ``python build.py bench synthesis``.  Prints the figures and writes them, with a
description of the machine, to ``bench/results/synthesis.json``.  Figures are measured,
never asserted: the targets (1,000 strokes <= 100 ms, 5,000 <= 500 ms median, peak memory
under 200 MB) are judged by reading them.  The spacing figures say whether a faster solver
still fills as well: the median nearest-neighbour distance over R, its coefficient of
variation, and the largest hole (the farthest a pixel at least R inside the region lies from
every stroke's polyline, over R), each the median over the runs.
"""

from __future__ import annotations

import gc
import os
import sys
import time
import tracemalloc
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.machine import peak_rss_mb, write_results  # noqa: E402
from core import synthesize_detailed  # noqa: E402
from core.matching import hungarian_cost, match_costs  # noqa: E402
from fixtures.scenes import hatch_disk_scene, nearest_spacing  # noqa: E402

# Runs per case, each with its own seed.  The VM's timings drift by tens of percent over a
# few seconds (other tenants); more runs of the quick case keep its median steady.
REPEATS = {1000: 31, 5000: 15}
SPACING = 8.0


def spacing_quality(result, exemplar, region: np.ndarray) -> dict:
    """NN/R median and CV of the outputs, and the largest hole over R (see the docstring).

    The nearest neighbours are found in the metric the fill is spaced in
    (``result.stretch``, :mod:`core.anisotropy`), where R is the spacing every way; the
    hole is between inks, in pixels."""
    nn = nearest_spacing(result.stretch.to_metric(result.centroids)) / SPACING
    ink = np.zeros(region.shape, np.uint8)
    cv2.polylines(ink, [np.round(s.points - 0.5).astype(np.int32).reshape(-1, 1, 2)
                        for s in list(result.strokes) + list(exemplar)], False, 1)
    gap = cv2.distanceTransform(1 - ink, cv2.DIST_L2, 5)
    inner = cv2.distanceTransform(region.astype(np.uint8), cv2.DIST_L2, 5) > SPACING
    return {"nn_over_r_median": float(np.median(nn)), "nn_cv": float(nn.std() / nn.mean()),
            "largest_hole_over_r": float(gap[inner].max() / SPACING)}


def run_case(n_target: int) -> dict:
    ref, region, exemplar = hatch_disk_scene(n_target, SPACING)
    kwargs = dict(radius=SPACING, existing=exemplar, iterations=15, seed=0)
    synthesize_detailed(exemplar, ref, region, **kwargs)          # warm caches (Lab, integral)
    runs = []
    for seed in range(REPEATS[n_target]):
        gc.collect()
        runs.append(synthesize_detailed(exemplar, ref, region, **dict(kwargs, seed=seed)))
    phases = {k: float(np.median([r.timings[k] for r in runs])) for k in runs[0].timings}
    quality = [spacing_quality(r, exemplar, region) for r in runs]
    totals = np.array([r.timings["total"] for r in runs])
    gc.collect()
    rss_before = peak_rss_mb()
    tracemalloc.start()
    synthesize_detailed(exemplar, ref, region, **kwargs)
    _, traced_peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return {
        "strokes": int(np.median([len(r.strokes) for r in runs])),
        "exemplar_strokes": len(exemplar),
        "iterations": 15,
        "repeats": REPEATS[n_target],
        "total_ms_median": 1e3 * float(np.median(totals)),
        "total_ms_min": 1e3 * float(totals.min()),
        "total_ms_max": 1e3 * float(totals.max()),
        "total_ms_p25": 1e3 * float(np.percentile(totals, 25)),
        "total_ms_p75": 1e3 * float(np.percentile(totals, 75)),
        "phase_ms_median": {k: 1e3 * v for k, v in phases.items()},
        "total_over_placement": float(np.median(totals) / phases["placement"]),
        "peak_traced_mb": traced_peak / 2 ** 20,
        "peak_rss_growth_mb": max(peak_rss_mb() - rss_before, 0.0),
        "region_pixels": int(region.sum()),
        **{k: float(np.median([q[k] for q in quality])) for k in quality[0]},
    }


def naive_matching_estimate(n_target: int = 1000) -> dict:
    """Time of one Hungarian solve per (output, exemplar stroke) pair, as a naive solver does.

    Measured on 100 outputs of a real run and scaled to all outputs and 15 iterations.
    """
    ref, region, exemplar = hatch_disk_scene(n_target, SPACING)
    res = synthesize_detailed(exemplar, ref, region, radius=SPACING, existing=exemplar)
    from core.matching import pack_exemplar
    from core.neighbourhood import neighbour_offsets, quadrant_neighbours
    from core.stroke import stroke_summaries
    ep, ev = stroke_summaries(exemplar)
    k = len(ep)
    er = np.full(k, SPACING)
    ei, eok = quadrant_neighbours(ep, ep, np.zeros(k), 2 * er, 4, exclude_self=np.arange(k))
    ex_u, ex_ok, _ = pack_exemplar(neighbour_offsets(ep, ev, np.zeros(k), er, ep, ev, ei, eok),
                                   eok)
    pos = res.centroids
    pv = np.array([s.direction for s in res.strokes])
    n = len(pos)
    oi, ook = quadrant_neighbours(pos, pos, np.zeros(n), np.full(n, 2 * SPACING), 1,
                                  exclude_self=np.arange(n))
    out_u = neighbour_offsets(pos, pv, np.zeros(n), np.full(n, SPACING), pos, pv, oi, ook)
    sub = slice(0, 100)
    t0 = time.perf_counter()
    exact = hungarian_cost(out_u[sub], ook[sub], ex_u, ex_ok)
    naive_s = (time.perf_counter() - t0) * n / 100 * 15
    t0 = time.perf_counter()
    for _ in range(15):
        fast, _ = match_costs(out_u, ook, ex_u, ex_ok)
    fast_s = time.perf_counter() - t0
    return {
        "strokes": n,
        "naive_hungarian_matching_s_for_15_iterations": naive_s,
        "vectorised_matching_s_for_15_iterations": fast_s,
        "matching_speedup": naive_s / fast_s,
        "energy_ratio_fast_over_hungarian": float(fast[sub].min(1).sum() / exact.min(1).sum()),
    }


def main() -> None:
    import argparse

    argparse.ArgumentParser(description=(__doc__ or "").strip().splitlines()[0]).parse_args()
    # the VM is shared: its load at the start says how far the timings can be trusted
    load = os.getloadavg()
    results = {"load_average_1_5_15_min": load,
               "cases": [run_case(n) for n in (1000, 5000)],
               "naive_baseline": naive_matching_estimate()}
    for case in results["cases"]:
        phases = ", ".join(f"{k} {v:.1f}" for k, v in case["phase_ms_median"].items()
                           if k != "total")
        print(f"{case['strokes']:5d} strokes: total {case['total_ms_median']:.1f} ms median "
              f"(min {case['total_ms_min']:.1f}, quartiles {case['total_ms_p25']:.1f}-"
              f"{case['total_ms_p75']:.1f}, max {case['total_ms_max']:.1f}, "
              f"{case['repeats']} runs); {phases}; "
              f"total/placement {case['total_over_placement']:.1f}; peak traced "
              f"{case['peak_traced_mb']:.1f} MB, RSS growth {case['peak_rss_growth_mb']:.1f} MB; "
              f"NN/R {case['nn_over_r_median']:.4f}, CV {case['nn_cv']:.4f}, largest hole "
              f"{case['largest_hole_over_r']:.3f} R")
    nb = results["naive_baseline"]
    print(f"naive per-pair Hungarian matching for {nb['strokes']} strokes x 15 iterations: "
          f"{nb['naive_hungarian_matching_s_for_15_iterations']:.2f} s; vectorised "
          f"{nb['vectorised_matching_s_for_15_iterations'] * 1e3:.1f} ms "
          f"({nb['matching_speedup']:.0f}x), energy ratio "
          f"{nb['energy_ratio_fast_over_hungarian']:.4f}")
    print(f"load average at the start: {load[0]:.1f} (1 min), {load[1]:.1f} (5 min) on "
          f"{os.cpu_count()} cores")
    write_results("synthesis", results)


if __name__ == "__main__":
    main()
