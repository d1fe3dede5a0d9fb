"""Benchmark of core at scale: big references, big fills, long histories, cold start.

Run with ``python build.py bench scale``.  Prints the figures and writes them with the
machine description to ``bench/results/scale.json``.  Each case runs in its own Python
process (``--case NAME``), so peak memory and cold start are the case's own, and one case's
caches do not help the next.  Goals (read, not asserted): first analysis 8192 x 4096
<= 2 s; peak memory with three regenerates <= 600 MB; a 384 px square found alike on 512 and
4096 px (IoU >= 0.95); 100,000 strokes <= 4 s with spacing within 2% of 1,000 strokes;
stroke to suggestion with 50,000 history strokes <= +5 ms; import to first suggestion
<= 250 ms.

Two rows ask for more than :mod:`core.limits` allows (8192 x 4096 is over
``MAX_REFERENCE_PIXELS``; 100,000 strokes over ``MAX_STROKES``): those cases raise the
limit inside their own process, say so in their figures, and the case at the limit is
measured next to them.
"""

from __future__ import annotations

import gc
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

PHOTO = ROOT / "tests" / "data" / "chelsea.png"


def _photo(width: int, height: int):
    import cv2
    photo = cv2.imread(str(PHOTO))[:, :, ::-1]
    return cv2.resize(photo, (width, height), interpolation=cv2.INTER_CUBIC)


def disk_mask(shape, centre, radius: float):
    """``fixtures.scenes.disk`` made inside the disk's bounding box only: the same mask, without
    that helper's full-size index grids (930 MB at 8192 x 4096, which the peak-memory row
    used to count as the fills')."""
    import numpy as np
    mask = np.zeros(shape, bool)
    r0, r1 = max(0, int(centre[1] - radius) - 1), min(shape[0], int(centre[1] + radius) + 2)
    c0, c1 = max(0, int(centre[0] - radius) - 1), min(shape[1], int(centre[0] + radius) + 2)
    yy, xx = np.mgrid[r0:r1, c0:c1]
    mask[r0:r1, c0:c1] = (xx + 0.5 - centre[0]) ** 2 + (yy + 0.5 - centre[1]) ** 2 < radius ** 2
    return mask


def _lift_reference_limit() -> None:
    import core.reference
    core.reference.MAX_REFERENCE_PIXELS = 8192 * 8192


def analysis_size(width: int, height: int) -> tuple[int, int]:
    """(W, H) the add-on analyses a ``width`` x ``height`` image at: scaled down to fit
    core.limits, as ``autostroke_addon.reference_map.analysis_size`` does (that module is
    not imported here: its package needs bpy)."""
    from core.limits import MAX_REFERENCE_PIXELS, MAX_REFERENCE_SIDE
    scale = min(1.0, (MAX_REFERENCE_PIXELS / (width * height)) ** 0.5,
                MAX_REFERENCE_SIDE / max(width, height))
    if scale >= 1.0:
        return width, height
    return max(1, int(width * scale)), max(1, int(height * scale))


def _features() -> tuple[str, ...]:
    """What ``Reference.analyse`` computes, in its order; timed one by one here."""
    from core import Reference
    return Reference.ANALYSED


def case_analysis(width: int, height: int, fitted: bool = False) -> dict:
    """First analysis in a worker thread (how the add-on runs it), then three fills at
    different uniform spacings (each reads its own box-filtered Lab map): peak RSS.

    ``fitted``: the image is first scaled down to fit core.limits and the decoded pixels
    are dropped, as the add-on does with a large file (``read_fitted``); the fit is timed
    with the analysis.  Otherwise the limit is lifted and the decoded image stays held."""
    import cv2
    import numpy as np
    from bench.machine import peak_rss_mb
    from core import Reference, synthesize
    from fixtures.scenes import hatch_row

    lifted = width * height > 4096 * 4096 and not fitted
    if lifted:
        _lift_reference_limit()
    held = {"image": _photo(width, height)}
    rss_image = peak_rss_mb()
    box = {}

    def work():
        steps = {}
        t0, cpu0 = time.perf_counter(), time.process_time()
        image = held.pop("image") if fitted else held["image"]
        if fitted:
            image = cv2.resize(image, analysis_size(width, height),
                               interpolation=cv2.INTER_AREA)
            steps["fit"] = time.perf_counter() - t0
        t = time.perf_counter()
        ref = Reference.from_array(image)
        del image
        steps["from_array"] = time.perf_counter() - t
        for name in _features():
            t = time.perf_counter()
            getattr(ref, name)
            steps[name.strip("_")] = time.perf_counter() - t
        box["seconds"] = time.perf_counter() - t0
        # every thread of the process (OpenCV's pool too): less swayed by the VM's load
        box["cpu_seconds"] = time.process_time() - cpu0
        box["ref"], box["steps"] = ref.analyse(), steps

    worker = threading.Thread(target=work)
    worker.start()
    worker.join()
    ref = box["ref"]
    rss_analysis = peak_rss_mb()
    h, w = ref.shape
    region = disk_mask(ref.shape, (w / 2, h / 2), 300)
    fills = []
    for spacing in (8.0, 10.0, 12.0):
        ex = hatch_row((w / 2 - 60, h / 2 - 60), np.pi / 4, 6, spacing, 1.6 * spacing)
        t0 = time.perf_counter()
        strokes = synthesize(ex, ref, region, radius=spacing, existing=ex, iterations=15)
        fills.append({"spacing": spacing, "strokes": len(strokes),
                      "seconds": time.perf_counter() - t0})
    box_cache = ref.__dict__.get("_box_cache", {})
    return {"size": f"{width}x{height}", "analysed_size": f"{w}x{h}",
            "limit_lifted_in_this_process": lifted, "decoded_image_held": not fitted,
            "first_analysis_s": box["seconds"], "first_analysis_cpu_s": box["cpu_seconds"],
            **{f"step_{k}_s": v for k, v in box["steps"].items()},
            "peak_rss_after_analysis_mb": rss_analysis,
            "rss_of_decoded_image_mb": rss_image, "peak_rss_after_3_fills_mb": peak_rss_mb(),
            "fills": fills, "box_maps_cached": len(box_cache),
            "box_cache_mb": ref.box_cache_bytes / 2 ** 20,
            "reference_nbytes_mb": ref.nbytes / 2 ** 20}


def case_region(size: int) -> dict:
    """The suggestion for a 6-stroke hatch in a 384 px square (scaled with the image)."""
    import cv2
    import numpy as np
    from core import Autocompleter, Reference
    from fixtures.scenes import hatch_row

    factor = size / 512
    img = np.full((512, 512, 3), 210, np.uint8)
    img[64:448, 64:448] = (70, 110, 170)
    if factor != 1:
        img = cv2.resize(img, (size, size), interpolation=cv2.INTER_CUBIC)
    ref = Reference.from_array(img).analyse()
    ac = Autocompleter(ref)
    t0 = time.perf_counter()
    sug = None
    for s in hatch_row((200, 200), np.pi / 4, 6, 10.0, 16.0):
        sug = ac.add_stroke(s.replace(points=s.points * factor))
    seconds = time.perf_counter() - t0
    region = np.zeros(ref.shape, bool) if sug is None else sug.inferred_region
    small = cv2.resize(region.astype(np.uint8), (512, 512), interpolation=cv2.INTER_AREA) > 0
    np.save(Path("/tmp") / f"autostroke_scale_region_{size}.npy", small)
    return {"size": size, "strokes": 0 if sug is None else len(sug.strokes),
            "region_pixels_at_512": int(small.sum()), "seconds_6_strokes": seconds,
            "spacing": None if sug is None else float(sug.params.spacing)}


def case_synthesis(n_target: int, repeats: int) -> dict:
    """A hatch copied into a disk sized for ``n_target`` strokes, spacing 5.3 px: its
    strokes, 1.75 spacings long, are 2.25 spacings apart along them, so the disk is the
    one 8 px spacing every way took (4,950 px across at 100,000 would pass the reference
    limit)."""
    import numpy as np
    import core.poisson
    import core.synthesis_steps
    from core import synthesize_detailed
    from fixtures.scenes import hatch_disk_scene, hatch_stretch, nearest_spacing
    lifted = n_target > core.synthesis_steps.MAX_STROKES
    if lifted:
        core.synthesis_steps.MAX_STROKES = core.poisson.MAX_STROKES = 2 * n_target
    spacing = 8.0 / float(np.sqrt(hatch_stretch(1.75)))
    ref, region, exemplar = hatch_disk_scene(n_target, spacing)
    kwargs = dict(radius=spacing, existing=exemplar, iterations=15)
    runs = []
    for seed in range(repeats):
        gc.collect()
        # CPU seconds too: on a shared VM they drift far less than the wall clock does
        main_cpu, process_cpu = time.thread_time(), time.process_time()
        res = synthesize_detailed(exemplar, ref, region, seed=seed, **kwargs)
        main_cpu, process_cpu = time.thread_time() - main_cpu, time.process_time() - process_cpu
        # in the metric the fill is spaced in, where R is its spacing every way
        nn = nearest_spacing(res.stretch.to_metric(res.centroids)) / spacing
        runs.append({"seconds": res.timings["total"], "main_thread_cpu_s": main_cpu,
                     "process_cpu_s": process_cpu, "rebuild_s": res.timings["rebuild"],
                     "correction_s": res.timings["correction"], "strokes": len(res.strokes),
                     "nn_over_r_median": float(np.median(nn)),
                     "nn_cv": float(np.std(nn) / np.mean(nn))})
    out = {k: float(np.median([r[k] for r in runs])) for k in runs[0]}
    out.update(target=n_target, repeats=repeats, limit_lifted_in_this_process=lifted)
    return out


def case_history(history: int, repeats: int) -> dict:
    """Stroke to suggestion (``suggest`` after the newest stroke) with ``history`` older,
    accepted strokes elsewhere on the layer, and with none: the two sessions alternate in
    one process, so the VM's drift hits both alike."""
    import numpy as np
    from core import Autocompleter, Reference
    from fixtures.scenes import hatch_row, line_stroke

    img = np.full((1200, 1200, 3), 210, np.uint8)
    img[44:556, 44:556] = (70, 110, 170)
    ref = Reference.from_array(img).analyse()
    sessions = {}
    for size in (0, history):
        ac = Autocompleter(ref)
        rng = np.random.default_rng(1)
        # the old strokes: short dashes over the lower half, away from the square
        xy = np.column_stack([rng.uniform(20, 1180, size), rng.uniform(640, 1180, size)])
        for (x, y), a in zip(xy, rng.uniform(0, np.pi, size)):
            ac.add_existing(line_stroke((x, y), a, 6.0, 6), autocompleted=True)
        for s in hatch_row((120, 90), np.pi / 4, 6, 14.0, 22.4):
            ac.add_existing(s)
        ac.suggest()                                       # warm the caches
        sessions[size] = ac
    times = {size: [] for size in sessions}
    counts = {size: 0 for size in sessions}
    for _ in range(repeats):
        for size, ac in sessions.items():
            t0 = time.perf_counter()
            counts[size] = len(ac.suggest().strokes)
            times[size].append(time.perf_counter() - t0)
    med = {size: 1e3 * float(np.median(t)) for size, t in times.items()}
    return {"history": history, "repeats": repeats, "suggest_ms_median_empty": med[0],
            "suggest_ms_median_history": med[history],
            "extra_ms": med[history] - med[0],
            "extra_ms_paired_median": 1e3 * float(np.median(
                np.array(times[history]) - np.array(times[0]))),
            "strokes_empty": counts[0], "strokes_history": counts[history]}


def case_wide_fills(width: int = 5792, height: int = 2896) -> dict:
    """Three hatches at 8, 10 and 12 px across the photograph at the add-on's largest
    analysed size, each drawn stroke by stroke through a session (the fills of the last
    two reach the stroke limit): peak RSS, strokes and seconds."""
    import numpy as np
    from bench.machine import peak_rss_mb
    from core import Autocompleter, Reference
    from fixtures.scenes import hatch_row

    ref = Reference.from_array(_photo(width, height)).analyse()
    rss_analysis = peak_rss_mb()
    ac = Autocompleter(ref)
    fills = []
    for k, spacing in enumerate((8.0, 10.0, 12.0)):
        t0, sug = time.perf_counter(), None
        for stroke in hatch_row((width * (0.25 + 0.25 * k), height / 2), np.pi / 4, 6,
                                spacing, 1.6 * spacing):
            sug = ac.add_stroke(stroke)
        fills.append({"spacing": spacing, "seconds": time.perf_counter() - t0,
                      "strokes": 0 if sug is None else len(sug.strokes),
                      "fill_spacing": 0.0 if sug is None else sug.params.spacing,
                      "cut_to_limit": sug is not None and sug.limited_from is not None})
        if ac.suggestion is not None:
            ac.reject()
    return {"size": f"{width}x{height}", "peak_rss_after_analysis_mb": rss_analysis,
            "peak_rss_after_3_fills_mb": peak_rss_mb(), "fills": fills,
            "strokes_largest_fill": max(f["strokes"] for f in fills)}


def case_cold_start() -> dict:
    """Fresh process: import core, a 600 x 600 reference, three strokes, a suggestion.

    ``run_case`` runs it with Python's bytecode cache, as an installed add-on has it from
    its second start on (``cold_start``), and without (``cold_start_no_bytecode``: this
    VM sets PYTHONDONTWRITEBYTECODE, so every process compiled core's source).  The row is
    ``import_to_first_suggestion_s``, from ``import numpy`` to the suggestion the third
    stroke returns, whatever core runs on its thread meanwhile (OpenCV's Lab
    tables); ``process_start_to_first_suggestion_s`` adds the interpreter's start and
    this script's own imports (from ``run_case`` spawning the process).  The second stroke
    already returns a suggestion (``import_to_second_stroke_suggestion_s``); the third
    infers and fills again with three strokes.  ``cpu_s`` is the process's CPU time, all
    threads, and ``main_thread_cpu_s`` the main thread's: the least the row can be on a
    machine whose other cores do the threads' work."""
    t0 = time.perf_counter()
    import numpy as np
    from core import Autocompleter, Reference
    t_import = time.perf_counter() - t0
    from fixtures.scenes import hatch_row
    img = np.full((600, 600, 3), 210, np.uint8)
    img[44:556, 44:556] = (70, 110, 170)
    t_strokes = time.perf_counter()
    ac = Autocompleter(Reference.from_array(img))
    sug, returned = None, []
    for s in hatch_row((120, 90), np.pi / 4, 3, 14.0, 22.4):
        sug = ac.add_stroke(s)
        returned.append(time.perf_counter() - t0)
    t_end = time.perf_counter()
    spawned = os.environ.get(SPAWNED)
    return {"import_core_s": t_import, "import_to_first_suggestion_s": t_end - t0,
            "process_start_to_first_suggestion_s":
                None if spawned is None else time.time() - float(spawned),
            "import_to_second_stroke_suggestion_s": returned[1],
            "reference_and_3_strokes_s": t_end - t_strokes,
            "cpu_s": time.process_time(), "main_thread_cpu_s": time.thread_time(),
            "strokes": 0 if sug is None else len(sug.strokes),
            "region_pixels": 0 if sug is None else int(np.count_nonzero(sug.region)),
            "bytecode_cache": not sys.dont_write_bytecode}


CASES = {
    "analysis_4096x4096": lambda: case_analysis(4096, 4096),
    "analysis_8192x4096": lambda: case_analysis(8192, 4096),
    "analysis_8192x4096_fitted": lambda: case_analysis(8192, 4096, fitted=True),
    "region_512": lambda: case_region(512),
    "region_4096": lambda: case_region(4096),
    "synthesis_1000": lambda: case_synthesis(1000, 9),
    "synthesis_100000": lambda: case_synthesis(100_000, 1),
    "history_50000": lambda: case_history(50_000, 31),
    "wide_fills_5792x2896": case_wide_fills,
    "cold_start": case_cold_start,
    "cold_start_no_bytecode": case_cold_start,
}
# runs (fresh processes) per case; the median of each figure is kept
PROCESSES = {"analysis_4096x4096": 5, "analysis_8192x4096": 7,
             "analysis_8192x4096_fitted": 3, "synthesis_100000": 3, "history_50000": 3,
             "cold_start": 5, "cold_start_no_bytecode": 5}
PYCACHE = Path(tempfile.gettempdir()) / "autostroke_bench_pycache"
"""Where the cold-start case keeps bytecode (outside the tree; filled by one unmeasured
run first)."""


SPAWNED = "AUTOSTROKE_BENCH_SPAWNED"
"""The environment variable a case's process finds its spawning time in (``time.time()``)."""


def _environment(name: str) -> dict:
    env = dict(os.environ)
    env[SPAWNED] = repr(time.time())
    if name == "cold_start":
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = str(PYCACHE)
    else:
        env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def run_case(name: str) -> dict:
    done = subprocess.run([sys.executable, __file__, "--case", name], capture_output=True,
                          text=True, check=False, env=_environment(name))
    if done.returncode != 0:
        raise RuntimeError(f"case {name} failed:\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def median_of(runs: list[dict]) -> dict:
    import numpy as np
    out = dict(runs[0])
    for key, value in runs[0].items():
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            out[key] = float(np.median([r[key] for r in runs]))
    out["processes"] = len(runs)
    return out


def main() -> None:
    import argparse

    argparse.ArgumentParser(description=(__doc__ or "").strip().splitlines()[0]).parse_args()
    import numpy as np
    from bench.machine import write_results

    results = {}
    load_before = os.getloadavg()
    run_case("cold_start")                  # fills the bytecode cache; not measured
    for name in CASES:
        results[name] = median_of([run_case(name) for _ in range(PROCESSES.get(name, 1))])
        print(name, json.dumps(results[name]), flush=True)
    small = np.load("/tmp/autostroke_scale_region_512.npy")
    big = np.load("/tmp/autostroke_scale_region_4096.npy")
    iou = float((small & big).sum() / max((small | big).sum(), 1))
    s1, s100 = results["synthesis_1000"], results["synthesis_100000"]
    rows = {
        "first_analysis_8192x4096_s": results["analysis_8192x4096"]["first_analysis_s"],
        "first_analysis_4096x4096_s": results["analysis_4096x4096"]["first_analysis_s"],
        "peak_rss_8192x4096_3_regenerates_mb":
            results["analysis_8192x4096"]["peak_rss_after_3_fills_mb"],
        "peak_rss_4096x4096_3_regenerates_mb":
            results["analysis_4096x4096"]["peak_rss_after_3_fills_mb"],
        "region_384_square_strokes_512": results["region_512"]["strokes"],
        "region_384_square_strokes_4096": results["region_4096"]["strokes"],
        "region_384_square_iou_512_vs_4096": iou,
        "synthesis_100000_s": s100["seconds"],
        "synthesis_100000_nn_over_r_relative_to_1000": s100["nn_over_r_median"]
        / s1["nn_over_r_median"],
        "suggest_history_50000_extra_ms": results["history_50000"]["extra_ms_paired_median"],
        "first_analysis_8192x4096_fitted_s":
            results["analysis_8192x4096_fitted"]["first_analysis_s"],
        "peak_rss_8192x4096_fitted_3_regenerates_mb":
            results["analysis_8192x4096_fitted"]["peak_rss_after_3_fills_mb"],
        "peak_rss_5792x2896_3_wide_fills_mb":
            results["wide_fills_5792x2896"]["peak_rss_after_3_fills_mb"],
        "import_to_first_suggestion_s": results["cold_start"]["import_to_first_suggestion_s"],
        "import_to_first_suggestion_no_bytecode_s":
            results["cold_start_no_bytecode"]["import_to_first_suggestion_s"],
    }
    for key, value in rows.items():
        print(f"{key:>48}: {value:.4g}")
    out = {"rows": rows, "cases": results,
           "load_average_1_5_15_min": {"before": load_before, "after": os.getloadavg()},
           "note": "2-core VM shared with other agents; timings are noisy. 8192x4096 and "
                   "100,000 strokes lift core.limits in their own process; "
                   "analysis_8192x4096_fitted is the add-on's way: the image scaled to fit "
                   "core.limits (5792x2896) and the decoded pixels dropped. cold_start runs "
                   "with a bytecode cache, cold_start_no_bytecode without."}
    write_results("scale", out)


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--case":
        print(json.dumps(CASES[sys.argv[2]]()))
    else:
        main()
