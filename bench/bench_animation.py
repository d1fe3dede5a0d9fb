"""Benchmark of carrying a fill along a shot: time per carried frame and its quality.

Run with ``python build.py bench animation``.  The four generated 48-frame shots of
``fixtures/sequences.py`` at 512 x 512, a hatch of about 1,000 strokes on the moving
cut-out, held (``boil="hold"``).  Prints and writes ``bench/results/animation.json``:
per shot the median time per carried frame over three carries (``--repeats``; flow and
tracking, region, EM; reading the frame from memory), persistence, region IoU, spacing and
holes per frame.  Target
(read, not asserted): <= 150 ms median per carried frame, flow included.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.machine import write_results  # noqa: E402
from core.animation import carry_to_frames  # noqa: E402
from fixtures.sequences import MOTIONS, hatch_style, measure_carry, moving_sequence  # noqa: E402

SIZE = 512
SPACING = 5.75          # about 1,000 strokes on the 512 px cut-out
PHASES = ("track", "region", "synthesis", "total")


def run_shot(motion: str, repeats: int) -> dict:
    """One shot carried ``repeats`` times (the same strokes each time); the timings are
    medians over every carried frame of every run, the measures those of the first."""
    seq = moving_sequence(motion, size=SIZE)
    style = hatch_style(seq, spacing=SPACING)
    carried, walls, per_run = [], [], []
    for run in range(repeats):
        t0 = time.perf_counter()
        out = carry_to_frames(style, seq.frame, seq.numbers, boil="hold")
        walls.append(time.perf_counter() - t0)
        if run == 0:
            results = out
        carried += out[1:]
        per_run.append(1e3 * float(np.median([r.timings["total"] for r in out[1:]])))
    wall = float(np.median(walls))
    measures = measure_carry(seq, results, style)
    timing = {k: 1e3 * float(np.median([r.timings[k] for r in carried])) for k in PHASES}
    return {
        "frames": len(results),
        "runs": repeats,
        "ms_per_frame_median_per_run": per_run,
        "strokes_median": int(np.median([m["strokes"] for m in measures])),
        "ms_per_frame_median": timing["total"],
        "cpu_ms_per_frame_median": 1e3 * float(np.median([r.timings["cpu"] for r in carried])),
        "ms_per_frame_p90": 1e3 * float(np.percentile([r.timings["total"] for r in carried],
                                                      90)),
        "phase_ms_median": {k: timing[k] for k in PHASES[:-1]},
        "wall_s": wall,
        "persistence_min": min(m["persistence"] for m in measures[1:]),
        "persistence_median": float(np.median([m["persistence"] for m in measures[1:]])),
        "iou_first": measures[0]["iou"],
        "iou_last": measures[-1]["iou"],
        "iou_min": min(m["iou"] for m in measures),
        "inside_min": min(m["inside"] for m in measures[1:]),
        "spacing_source": measures[0]["spacing"],
        "spacing_range": [min(m["spacing"] for m in measures[1:]),
                          max(m["spacing"] for m in measures[1:])],
        "hole_source": measures[0]["hole"],
        "hole_max": max(m["hole"] for m in measures[1:]),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3,
                        help="carries of each shot whose frame timings are pooled (default 3)")
    repeats = max(1, parser.parse_args().repeats)
    results = {"size": SIZE, "spacing": SPACING,
               "load_average_at_start": list(os.getloadavg()),
               "note": f"2-core VM shared with other tenants; medians of 47 carried frames "
                       f"x {repeats} runs per shot", "shots": {}}
    all_totals = []
    for motion in MOTIONS:
        shot = run_shot(motion, repeats)
        results["shots"][motion] = shot
        all_totals.append(shot["ms_per_frame_median"])
        phases = ", ".join(f"{k} {v:.0f}" for k, v in shot["phase_ms_median"].items())
        print(f"{motion:7s} {shot['strokes_median']:5d} strokes: "
              f"{shot['ms_per_frame_median']:.0f} ms/frame median "
              f"(p90 {shot['ms_per_frame_p90']:.0f}, cpu {shot['cpu_ms_per_frame_median']:.0f}; "
              f"{phases}); persistence min "
              f"{shot['persistence_min']:.3f}, IoU {shot['iou_first']:.3f} -> "
              f"{shot['iou_last']:.3f}, spacing {shot['spacing_range'][0]:.3f}-"
              f"{shot['spacing_range'][1]:.3f} (source {shot['spacing_source']:.3f}), "
              f"hole {shot['hole_max']:.2f} (source {shot['hole_source']:.2f})")
    results["ms_per_frame_median_of_shots"] = float(np.median(all_totals))
    results["load_average_at_end"] = list(os.getloadavg())
    print(f"median over shots: {results['ms_per_frame_median_of_shots']:.0f} ms per carried "
          "frame (target 150 ms)")
    write_results("animation", results)


if __name__ == "__main__":
    main()
