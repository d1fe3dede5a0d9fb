"""Benchmark of the add-on in headless Blender, driven the way the watcher runs it.

Run with ``python build.py bench blender``.  Every case starts the watcher, draws strokes
one at a time and runs watcher ticks (the modal's TIMER step, every 0.1 s as in Blender)
while the worker computes.  What is timed is the main thread: each tick, and each operator
the artist triggers.  Target: no tick over 16 ms, so drawing never stutters.

Cases:
- *first stroke, 6000 x 4000*: the watcher's first look at a large reference (its analysis
  runs on the worker), through the stroke that triggers a suggestion;
- *suggest ~1,000 / ~5,000*: a layer that already holds 5,000 strokes; the stroke that
  triggers the suggestion, up to the suggestion written in the preview;
- *regenerate ~5,000*: the spacing slider moved, up to the new suggestion written;
- *accept ~5,000*: the Accept operator and the ticks after it.

The image of the large reference is loaded before timing, as it is once it shows in the
viewport.  Writes ``bench/results/blender.json``; ``--only big_layer`` (or another
case's name: big_reference, suggest, import_shot) runs that case alone and replaces its
rows in the file, keeping the others; ``--processes 3`` with it runs the case in three
fresh processes and keeps the median of each figure.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="autostroke-bench-"))

import bpy  # noqa: E402

import autostroke_addon  # noqa: E402
from autostroke_addon import gp_adapter as gpa  # noqa: E402
from autostroke_addon import live  # noqa: E402
from autostroke_addon.reference_map import image_of  # noqa: E402
from bench.machine import peak_rss_mb, write_results  # noqa: E402
from fixtures.blender_scene import Artist, drawing_over  # noqa: E402
from fixtures.scenes import hatch_row, hatch_stretch, line_stroke  # noqa: E402

TICK = 0.1
"""Seconds between watcher ticks (the modal's timer)."""
REPEATS = 5


class TimedArtist(Artist):
    """An artist whose every tick is timed on the main thread."""

    def __init__(self, obj):
        super().__init__(bpy, obj)
        self.ticks: list[float] = []

    def timed_tick(self) -> str:
        t0 = time.perf_counter()
        status = self.tick()
        self.ticks.append(time.perf_counter() - t0)
        return status

    def wait_for_worker(self, timeout: float = 120.0) -> float:
        """Ticks every TICK seconds until the worker is idle; returns the wall time."""
        start = time.perf_counter()
        ctl = live.existing_controller(self.obj)
        while time.perf_counter() - start < timeout:
            self.timed_tick()
            if not ctl.jobs:
                return time.perf_counter() - start
            time.sleep(TICK)
        raise RuntimeError("the worker did not finish")

    def stroke(self, stroke) -> None:
        self.draw([stroke])
        self.timed_tick()


def reference_scene(tmp: Path, width: int, height: int, box, name: str):
    img = np.full((height, width, 3), 220, np.uint8)
    x0, y0, x1, y1 = box
    img[y0:y1, x0:x1] = (70, 110, 170)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    obj, layer = drawing_over(bpy, img, tmp / f"{name}.png", materials=("Ink",))
    image = image_of(obj.autostroke.reference)
    assert image.size[0] == width                  # loaded, as when shown in the viewport
    return obj, layer


def summary(ticks) -> dict:
    t = 1e3 * np.asarray(ticks)
    return {"ticks": len(t), "tick_max_ms": float(t.max()),
            "tick_p95_ms": float(np.percentile(t, 95)),
            "tick_median_ms": float(np.median(t))}


def case_big_reference(tmp: Path) -> dict:
    obj, layer = reference_scene(tmp, 6000, 4000, (2000, 1000, 4000, 3000), "big")
    artist = TimedArtist(obj).start()
    spacing = 40.0
    row = hatch_row((2300, 1300), np.pi / 4, 6, spacing, 1.6 * spacing)
    t0 = time.perf_counter()
    for stroke in row:
        artist.stroke(stroke)
        time.sleep(TICK)
    artist.wait_for_worker()
    wall = time.perf_counter() - t0            # from the first stroke to the worker idle
    record = live.existing_controller(obj).records[("Lines", 1)]
    out = {"case": "first stroke, 6000 x 4000 reference", "wall_s": wall,
           "suggested_strokes": len(record.pending.suggestion) if record.pending else 0}
    out.update(summary(artist.ticks))
    return out


def layer_scene(tmp: Path, target: int):
    size = 720
    # strokes 1.6 spacings long are spaced 2.1 spacings apart along them
    spacing = float(np.sqrt((size - 40) ** 2 / (1.32 * hatch_stretch(1.6) * target)))
    obj, layer = reference_scene(tmp, size, size, (20, 20, size - 20, size - 20), "square")
    # 5,000 strokes already on the layer, tiny ones in a corner outside the square
    rng = np.random.default_rng(0)
    old = [line_stroke(rng.uniform(2, 15, 2), rng.uniform(0, 3), 1.5, 4) for _ in range(5000)]
    artist = TimedArtist(obj).start()
    artist.draw(old)
    artist.wait_for_worker()
    return obj, artist, hatch_row((size * 0.3, size * 0.25), np.pi / 4, 6, spacing,
                                  1.6 * spacing)


def case_suggest(tmp: Path, target: int) -> tuple[dict, object, TimedArtist]:
    obj, artist, hatch = layer_scene(tmp, target)
    for stroke in hatch[:-1]:
        artist.stroke(stroke)
    artist.wait_for_worker()
    walls, counts, cores = [], [], []
    artist.ticks = []
    for r in range(REPEATS):
        t0 = time.perf_counter()
        artist.stroke(hatch[-1])
        artist.wait_for_worker()
        walls.append(time.perf_counter() - t0)
        record = live.existing_controller(obj).records[("Lines", 1)]
        counts.append(len(record.pending.suggestion))
        cores.append(record.pending.suggestion.timings.get("total", 0.0))
        if r + 1 < REPEATS:          # take the stroke away so the next repeat is the same
            drawing = artist.layer().frames[0].drawing
            gpa.remove_strokes(drawing, [gpa.stroke_count(drawing) - 1])
            bpy.context.view_layer.update()
            artist.wait_for_worker()
    out = {"case": f"suggest ~{target:,} on a layer of 5,000", "suggested_strokes":
           int(np.median(counts)), "wall_ms": 1e3 * float(np.median(walls)),
           "core_ms": 1e3 * float(np.median(cores)), "repeats": REPEATS}
    out.update(summary(artist.ticks))
    return out, obj, artist


def case_regenerate(obj, artist: TimedArtist) -> dict:
    artist.ticks = []
    spacing = obj.autostroke.spacing
    walls = []
    for r in range(REPEATS):
        t0 = time.perf_counter()
        obj.autostroke.spacing = spacing * (1.02 if r % 2 else 0.98)   # the slider
        artist.timed_tick()
        artist.wait_for_worker()
        walls.append(time.perf_counter() - t0)
    record = live.existing_controller(obj).records[("Lines", 1)]
    out = {"case": "regenerate ~5,000 (spacing slider)",
           "suggested_strokes": len(record.pending.suggestion),
           "wall_ms": 1e3 * float(np.median(walls)), "repeats": REPEATS}
    out.update(summary(artist.ticks))
    return out


def case_accept(obj, artist: TimedArtist) -> dict:
    n = artist.suggested()
    artist.ticks = []
    t0 = time.perf_counter()
    assert bpy.ops.autostroke.accept() == {"FINISHED"}
    accept_ms = 1e3 * (time.perf_counter() - t0)
    for _ in range(5):
        artist.timed_tick()
        time.sleep(TICK)
    artist.wait_for_worker()
    out = {"case": "accept ~5,000", "accepted_strokes": n, "accept_operator_ms": accept_ms}
    out.update(summary(artist.ticks))
    return out


def minor_faults() -> int:
    """Page faults of this thread so far: first touches of fresh memory, which on a
    shared VM cost several microseconds each."""
    return resource.getrusage(resource.RUSAGE_THREAD).ru_minflt


def case_big_layer(tmp: Path, old: int = 100_000, target: int = 50_000) -> list[dict]:
    """A layer of ``old`` strokes: idle ticks, then ~``target`` suggested and accepted."""
    size = 1600
    obj, layer = reference_scene(tmp, size, size, (20, 20, size - 20, size - 20), "big_layer")
    rng = np.random.default_rng(0)
    strokes = [line_stroke(rng.uniform(2, 15, 2), rng.uniform(0, 3), 1.5, 4)
               for _ in range(old)]
    artist = TimedArtist(obj).start()
    artist.draw(strokes)
    artist.wait_for_worker()
    artist.ticks = []
    for _ in range(50):
        artist.timed_tick()
    idle = {"case": f"idle tick, layer of {old:,}", "strokes_on_layer": old}
    idle.update(summary(artist.ticks))
    # strokes 1.6 spacings long are spaced 2.1 spacings apart along them
    spacing = float(np.sqrt((size - 40) ** 2 / (1.32 * hatch_stretch(1.6) * target)))
    artist.ticks = []
    t0 = time.perf_counter()
    for stroke in hatch_row((size * 0.3, size * 0.25), np.pi / 4, 6, spacing, 1.6 * spacing):
        artist.stroke(stroke)
    artist.wait_for_worker(timeout=600)
    artist.timed_tick()                            # the look after the preview was written
    n = artist.suggested()
    suggest = {"case": f"suggest ~{target:,} on a layer of {old:,}", "suggested_strokes": n,
               "wall_ms": 1e3 * (time.perf_counter() - t0)}
    suggest.update(summary(artist.ticks))
    bpy.context.view_layer.update()                # the redraw after the preview was written
    artist.ticks = []
    t0, c0, f0 = time.perf_counter(), time.thread_time(), minor_faults()
    assert bpy.ops.autostroke.accept() == {"FINISHED"}     # Blender's update included
    accept_ms = 1e3 * (time.perf_counter() - t0)
    accept_cpu_ms = 1e3 * (time.thread_time() - c0)      # this thread's, on a shared VM
    accept_faults = minor_faults() - f0
    artist.timed_tick()
    next_tick_ms = 1e3 * artist.ticks[-1]
    for _ in range(5):
        artist.timed_tick()
        time.sleep(TICK)
    artist.wait_for_worker()
    accepted = {"case": f"accept ~{target:,} on a layer of {old:,}", "accepted_strokes": n,
                "accept_operator_ms": accept_ms,
                "accept_operator_cpu_ms": accept_cpu_ms,
                "accept_operator_page_faults": accept_faults, "next_tick_ms": next_tick_ms,
                "main_thread_ms": accept_ms + next_tick_ms,
                "load_average_1min": os.getloadavg()[0]}      # of the VM, shared
    accepted.update(summary(artist.ticks))
    return [idle, suggest, accepted]


def case_import_shot(tmp: Path, frames: int = 96, strokes: int = 1000) -> dict:
    """Import a farm's shot: ``frames`` frame files of ~``strokes`` strokes each."""
    from core import FillParams
    from core.animation import FrameResult
    from core.shotfiles import write_frame

    obj, layer = reference_scene(tmp, 512, 512, (20, 20, 492, 492), "shot")
    rng = np.random.default_rng(1)
    base = rng.uniform(30, 480, (strokes, 2))
    region = np.ones((512, 512), bool)
    folder = tmp / "shot_files"
    for f in range(1, frames + 1):
        cents = base + [0.8 * f, 0.3 * f]
        result = FrameResult(f, [line_stroke(c, 0.6, 8, 6) for c in cents],
                             np.arange(strokes), np.zeros(strokes, np.int64), region,
                             FillParams(8.0))
        write_frame(folder, result)
    timings = []
    for r in range(3):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        obj, layer = reference_scene(tmp, 512, 512, (20, 20, 492, 492), "shot")
        t0 = time.perf_counter()
        assert bpy.ops.autostroke.import_shot(directory=str(folder)) == {"FINISHED"}
        timings.append(time.perf_counter() - t0)
    assert len(layer.frames) == frames
    return {"case": f"import a shot: {frames} frames of ~{strokes:,} strokes",
            "frames": frames, "import_s": float(np.median(timings)),
            "per_frame_ms": 1e3 * float(np.median(timings)) / frames, "repeats": 3,
            "ticks": 0, "tick_max_ms": 0.0, "tick_p95_ms": 0.0}


CASES = ("big_reference", "suggest", "import_shot", "big_layer")


def run_cases(only: str, tmp: Path) -> list[dict]:
    cases = []
    if only in ("", "big_reference"):
        cases.append(case_big_reference(tmp))
    if only in ("", "suggest"):
        c1000, _, _ = case_suggest(tmp, 1000)
        c5000, obj, artist = case_suggest(tmp, 5000)
        cases += [c1000, c5000, case_regenerate(obj, artist), case_accept(obj, artist)]
    if only in ("", "import_shot"):
        cases.append(case_import_shot(tmp))
    if only in ("", "big_layer"):
        cases += case_big_layer(tmp)
    return cases


def merged(cases: list[dict]) -> list[dict]:
    """The rows of bench/results/blender.json with ``cases``' rows replaced (in place)."""
    from bench.machine import RESULTS

    path = RESULTS / "blender.json"
    old = json.loads(path.read_text())["cases"] if path.is_file() else []
    new = {c["case"]: c for c in cases}
    out = [new.pop(c["case"], c) for c in old]
    return out + list(new.values())


def previous_peak() -> float:
    from bench.machine import RESULTS

    path = RESULTS / "blender.json"
    return json.loads(path.read_text()).get("peak_rss_mb", 0.0) if path.is_file() else 0.0


ROWS = "bench_blender rows: "
"""How a case's process (``--rows``) prints its rows for the process that spawned it."""


def rows_in_processes(only: str, processes: int) -> tuple[list[dict], float]:
    """The cases run in ``processes`` fresh processes: each figure is the median over
    them (so one row's figures may come from different runs), and the peak memory the
    largest."""
    runs = []
    for _ in range(processes):
        done = subprocess.run([sys.executable, __file__, "--only", only, "--rows"],
                              capture_output=True, text=True, check=False)
        lines = [line for line in done.stdout.splitlines() if line.startswith(ROWS)]
        if done.returncode != 0 or not lines:
            raise RuntimeError(f"bench_blender --only {only} failed:\n{done.stderr}")
        runs.append(json.loads(lines[-1][len(ROWS):]))
    cases = []
    for rows in zip(*(run["cases"] for run in runs)):
        row = dict(rows[0])
        for key, value in rows[0].items():
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                median = float(np.median([r[key] for r in rows]))
                row[key] = round(median) if isinstance(value, int) else median
        row["processes"] = processes
        cases.append(row)
    return cases, max(run["peak_rss_mb"] for run in runs)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default="", choices=("",) + CASES,
                        help="run one case and replace its rows in blender.json")
    parser.add_argument("--processes", type=int, default=1,
                        help="with --only: run the case in this many fresh processes and "
                             "keep the median of each figure")
    parser.add_argument("--rows", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.processes > 1:
        if not args.only:
            parser.error("--processes needs --only")
        cases, peak = rows_in_processes(args.only, args.processes)
    else:
        autostroke_addon.register()
        cases = run_cases(args.only, Path(tempfile.mkdtemp()))
        peak = peak_rss_mb()
        live.close_all()
        autostroke_addon.unregister()
        if args.rows:                   # a case's process: its rows go to its parent
            print(ROWS + json.dumps({"cases": cases, "peak_rss_mb": peak}), flush=True)
            if bpy.app.version < (5, 0, 0):
                os._exit(0)             # bpy 4.5 can hang in Python's finalisation
            return
    results = {"bpy": bpy.app.version_string, "tick_interval_s": TICK,
               "cases": merged(cases) if args.only else cases,
               "peak_rss_mb": peak}
    if args.only:                       # the peak of a whole run stays the file's figure
        results["peak_rss_mb"] = max(results["peak_rss_mb"], previous_peak())
    for c in cases:
        if "import_s" in c:
            print(f"{c['case']}: {c['import_s']:.2f} s ({c['per_frame_ms']:.1f} ms a frame)")
            continue
        extra = ", ".join(f"{k} {v:.0f}" if isinstance(v, float) else f"{k} {v}"
                          for k, v in c.items() if k not in ("case",) and not k.startswith("tick"))
        print(f"{c['case']}: tick max {c['tick_max_ms']:.1f} ms, p95 {c['tick_p95_ms']:.1f} ms "
              f"over {c['ticks']} ticks; {extra}")
    print(f"peak memory {results['peak_rss_mb']:.0f} MiB")
    write_results("blender", results)
    if bpy.app.version < (5, 0, 0):
        os._exit(0)                  # bpy 4.5 can hang in Python's finalisation


if __name__ == "__main__":
    main()
