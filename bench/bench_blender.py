"""Benchmark of the add-on in headless Blender: from a new stroke to suggestions on screen.

Run with ``python build.py bench blender``.  For about 1,000 and 5,000 suggested strokes,
times the three steps of the watcher separately: *read* (the drawing into core strokes, on
the main thread), *core* (inference and synthesis, on the worker thread) and *write* (the
suggestion into the preview layer, on the main thread).  Target: read + write under 16 ms
for 5,000 strokes, so drawing never stutters.  The layer already holds 5,000 accepted
strokes, as it does late in a session.  Writes ``bench/results/blender.json``.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="autostroke-bench-"))

import bpy  # noqa: E402

import autostroke_addon  # noqa: E402
from autostroke_addon import gp_adapter as gpa  # noqa: E402
from autostroke_addon import operators  # noqa: E402
from autostroke_addon.controller import drawing_at, preview_layer  # noqa: E402
from autostroke_addon.reference_map import layer_to_world  # noqa: E402
from bench.machine import describe_machine  # noqa: E402
from tests.blender_scene import draw_strokes, new_drawing  # noqa: E402
from tests.scenes import hatch_row, line_stroke  # noqa: E402

REPEATS = 9


def scene(size: int, spacing: float, tmp: Path):
    img = np.full((size, size, 3), 220, np.uint8)
    img[20:size - 20, 20:size - 20] = (70, 110, 170)
    path = tmp / f"ref_{size}.png"
    cv2.imwrite(str(path), img[:, :, ::-1])
    bpy.ops.wm.read_factory_settings(use_empty=True)
    obj, layer = new_drawing(bpy, materials=("Ink",))
    bpy.ops.autostroke.set_reference(filepath=str(path))
    # 5,000 strokes already on the layer, tiny ones in a corner outside the square
    rng = np.random.default_rng(0)
    old = [line_stroke(rng.uniform(2, 15, 2), rng.uniform(0, 3), 1.5, 4) for _ in range(5000)]
    draw_strokes(obj, layer, old)
    return obj, layer, hatch_row((size * 0.3, size * 0.25), np.pi / 4, 6, spacing,
                                 1.6 * spacing)


def run_case(target: int, tmp: Path) -> dict:
    size = 720
    spacing = float(np.sqrt((size - 40) ** 2 / (1.32 * target)))
    obj, layer, hatch = scene(size, spacing, tmp)
    ctl = operators.controller_for(obj)
    ctl.tick(wait=True)                                   # the existing strokes: history
    draw_strokes(obj, layer, hatch[:-1])
    ctl.tick(wait=True)
    reads, cores, writes, counts = [], [], [], []
    for r in range(REPEATS + 1):
        draw_strokes(obj, layer, hatch[-1:])
        drawing = layer.frames[0].drawing
        l2w = layer_to_world(obj, layer)
        t0 = time.perf_counter()
        buf = gpa.read_drawing(drawing)
        sigs = gpa.stroke_signatures(buf)
        strokes, _ = ctl.to_core(buf.take([len(sigs) - 1]), l2w)
        t1 = time.perf_counter()
        session = ctl.session(obj)
        session.add_existing(strokes[0])
        sug = session.suggest()
        t2 = time.perf_counter()
        ctl.write_suggestion(obj, layer, 1, sug, l2w)
        t3 = time.perf_counter()
        # take the stroke away again so every repeat triggers the same suggestion
        gpa.remove_strokes(drawing, [len(sigs) - 1])
        session.remove_strokes([len(session.history) - 1])
        if r == 0:
            continue
        reads.append(t1 - t0)
        cores.append(t2 - t1)
        writes.append(t3 - t2)
        counts.append(len(sug))
    preview = drawing_at(preview_layer(obj.data), 1)
    assert len(preview.curve_offsets) - 1 == counts[-1]
    med = lambda v: 1e3 * float(np.median(v))  # noqa: E731
    return {"suggested_strokes": int(np.median(counts)), "layer_strokes": 5006,
            "read_ms": med(reads), "core_ms": med(cores), "write_ms": med(writes),
            "main_thread_ms": med(np.add(reads, writes)), "repeats": REPEATS}


def main() -> None:
    autostroke_addon.register()
    tmp = Path(tempfile.mkdtemp())
    results = {"machine": describe_machine(), "bpy": bpy.app.version_string,
               "cases": [run_case(n, tmp) for n in (1000, 5000)]}
    for c in results["cases"]:
        print(f"{c['suggested_strokes']:5d} suggestions (layer of {c['layer_strokes']}): "
              f"read {c['read_ms']:.1f} ms, core {c['core_ms']:.1f} ms, write "
              f"{c['write_ms']:.1f} ms; main thread {c['main_thread_ms']:.1f} ms")
    out = ROOT / "bench" / "results" / "blender.json"
    out.write_text(json.dumps(results, indent=2) + "\n")
    print(f"written {out.relative_to(ROOT)}")
    autostroke_addon.unregister()


if __name__ == "__main__":
    main()
