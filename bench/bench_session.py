"""Benchmark of the autocomplete session: analysis, quiet strokes, triggering strokes.

Run with ``python build.py bench session``.  Prints the figures and writes them with the
machine description to ``bench/results/session.json``.  Targets (not asserted): first
analysis of a 2048 x 2048 reference <= 2 s; ``add_stroke`` when nothing repeats <= 10 ms;
the stroke that triggers a suggestion of about 1,000 strokes on a 512 x 512 region
<= 150 ms median, with the analysis cached.  The same stroke on the same square in the
corner of a 4096 x 4096 reference (the largest the add-on analyses at full size) shows what
a big reference adds (``big_trigger_*``; no target in the issues).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.machine import write_results  # noqa: E402
from core import Autocompleter, Reference, Stroke  # noqa: E402
from fixtures.scenes import hatch_row, hatch_stretch  # noqa: E402

REPEATS = 15


def first_analysis() -> dict:
    photo = cv2.imread(str(ROOT / "tests" / "data" / "chelsea.png"))[:, :, ::-1]
    big = cv2.resize(photo, (2048, 2048), interpolation=cv2.INTER_CUBIC)
    big[0, 0] = (1, 2, 3)                                  # content no cache has seen
    t0 = time.perf_counter()
    ref = Reference.from_array(big)
    ref.analyse()
    total = time.perf_counter() - t0
    t0 = time.perf_counter()
    Reference.from_array(big).analyse()
    return {"first_analysis_2048_s": total, "cached_lookup_2048_s": time.perf_counter() - t0}


def square_scene(spacing: float, canvas: int = 600):
    """``canvas`` x ``canvas`` grey with a 512 x 512 uniform square at (44, 44), and a
    6-stroke hatch inside it."""
    img = np.full((canvas, canvas, 3), 210, np.uint8)
    img[44:556, 44:556] = (70, 110, 170)
    ref = Reference.from_array(img).analyse()
    return ref, hatch_row((120, 90), np.pi / 4, 6, spacing, 1.6 * spacing)


def quiet_strokes() -> dict:
    """add_stroke with a varied history where the newest stroke repeats nothing."""
    ref, _ = square_scene(14.0)
    rng = np.random.default_rng(0)
    times = []
    for r in range(REPEATS):
        ac = Autocompleter(ref, seed=r)
        # 40 strokes of alternating kinds: no two neighbours alike
        for k in range(40):
            x, y = rng.uniform(60, 540, 2)
            if k % 2:
                stroke = Stroke(np.column_stack([x + np.linspace(0, 40, 20),
                                                 y + 12 * np.sin(np.linspace(0, 4, 20))]))
            else:
                stroke = Stroke([[x, y]])
            t0 = time.perf_counter()
            out = ac.add_stroke(stroke)
            times.append(time.perf_counter() - t0)
            assert out is None
    return {"quiet_add_stroke_ms_median": 1e3 * float(np.median(times)),
            "quiet_add_stroke_ms_p95": 1e3 * float(np.percentile(times, 95)),
            "quiet_strokes_timed": len(times)}


def triggering_stroke(canvas: int = 600, repeats: int = REPEATS) -> dict:
    # ~1,000 suggestions on the 512 px square, the size the trigger budget is stated at:
    # 14 px apart every way, or the same area per stroke with strokes 1.6 spacings long
    # spaced 2.1 spacings apart along them
    spacing = 14.0 / float(np.sqrt(hatch_stretch(1.6)))
    ref, hatch = square_scene(spacing, canvas)
    totals, cpu, counts, stages = [], [], [], []
    for r in range(repeats + 1):
        ac = Autocompleter(ref, seed=r)
        for s in hatch[:-1]:
            ac.add_stroke(s)
        ac.reject()
        t0, c0 = time.perf_counter(), time.thread_time()
        sug = ac.add_stroke(hatch[-1])
        elapsed, thread = time.perf_counter() - t0, time.thread_time() - c0
        if r == 0:
            continue                                     # warm-up
        totals.append(elapsed)
        cpu.append(thread)
        counts.append(len(sug))
        stages.append(sug.timings)
    keys = ["grouping", "region", "inference", "synthesis"]
    per_stage = {k: 1e3 * float(np.median([s[k] for s in stages])) for k in keys}
    synth = {k.removeprefix("synthesis_"): 1e3 * float(np.median([s[k] for s in stages]))
             for k in stages[0] if k.startswith("synthesis_") and k != "synthesis_total"}
    return {"trigger_strokes": int(np.median(counts)), "trigger_region_px": 512 * 512,
            "trigger_ms_median": 1e3 * float(np.median(totals)),
            "trigger_ms_min": 1e3 * float(np.min(totals)),
            "trigger_main_thread_cpu_ms_median": 1e3 * float(np.median(cpu)),
            "trigger_stage_ms_median": per_stage, "trigger_synthesis_phase_ms": synth}


def main() -> None:
    import argparse

    argparse.ArgumentParser(description=(__doc__ or "").strip().splitlines()[0]).parse_args()
    results = {}
    results.update(first_analysis())
    results.update(quiet_strokes())
    results.update(triggering_stroke())
    big = triggering_stroke(4096, 7)
    results.update({"big_trigger_reference": "4096x4096", **{
        f"big_{k}": v for k, v in big.items() if k != "trigger_synthesis_phase_ms"}})
    print(f"first analysis of 2048 x 2048: {results['first_analysis_2048_s']:.2f} s "
          f"(cached lookup {results['cached_lookup_2048_s'] * 1e3:.0f} ms)")
    print(f"add_stroke, nothing repeats: {results['quiet_add_stroke_ms_median']:.2f} ms median, "
          f"{results['quiet_add_stroke_ms_p95']:.2f} ms p95")
    stages = ", ".join(f"{k} {v:.1f}" for k, v in results["trigger_stage_ms_median"].items())
    print(f"triggering stroke, {results['trigger_strokes']} strokes on 512 x 512: "
          f"{results['trigger_ms_median']:.1f} ms median (min {results['trigger_ms_min']:.1f});"
          f" {stages}")
    stages = ", ".join(f"{k} {v:.1f}" for k, v in results["big_trigger_stage_ms_median"].items())
    print(f"the same on a 4096 x 4096 reference: {results['big_trigger_ms_median']:.1f} ms "
          f"median, {results['big_trigger_strokes']} strokes; {stages}")
    write_results("session", results)


if __name__ == "__main__":
    main()
