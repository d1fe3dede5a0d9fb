"""Region and density inference on real photographed textures, with a simulated artist.

Run with ``python build.py bench regions``.  The 30 cases (``fixtures/texture_scenes.py``) are
built from the CC0 photographs in ``tests/data``: collages of two different textures
recoloured to one mean colour touching, one-material shapes on a background of another
colour, mixed-colour photographed objects pasted through an exact mask, and shaded shapes
hatched evenly or with a spacing that follows lightness.

The simulated artist hatches every shape of a case in turn, from the middle out.  After
each stroke it looks at the suggestion and accepts it only when

- it stays inside the shape: at least :data:`INSIDE_SHARE` of the suggested strokes have
  their centre in the shape (grown by half a spacing);
- it leaves no hole bigger than the artist's own gaps allow: the largest empty disk in the
  shape (shrunk by half a spacing), among all strokes, is at most :data:`HOLE_TOLERANCE`
  times the largest one in the artist's own hatch of the whole shape;
- it keeps the artist's spacing: the suggested strokes' median nearest-neighbour distance
  over the spacing the artist means there is within :data:`SPACING_RANGE`.

Accepted, the shape is done; otherwise the artist draws on, up to :data:`MAX_MANUAL` strokes,
and then hatches the rest by hand.  The auto share is the autocompleted strokes over all the
strokes of the case.  Per shape the figures are those of the decisive suggestion: the one
accepted, or the last one offered.  Writes ``bench/results/regions.json``.
"""

from __future__ import annotations

import argparse
import sys
import time
import traceback
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial import cKDTree

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.machine import write_results  # noqa: E402
from core import Autocompleter, Reference  # noqa: E402
from fixtures.texture_scenes import all_cases, artist_spacing_at, hatch_strokes  # noqa: E402

MAX_MANUAL = 40
INSIDE_SHARE = 0.98
HOLE_TOLERANCE = 1.5
SPACING_RANGE = (0.8, 1.25)


def raster_strokes(strokes, shape) -> np.ndarray:
    """(H, W) uint8, 1 on every stroke's polyline."""
    canvas = np.zeros(shape, np.uint8)
    lines = [np.round(s.points - 0.5).astype(np.int32).reshape(-1, 1, 2) for s in strokes]
    if lines:
        cv2.polylines(canvas, lines, False, 1, thickness=1)
    return canvas


def largest_hole(strokes, area: np.ndarray) -> float:
    """Radius, pixels, of the largest disk centred in ``area`` that touches no stroke."""
    drawn = raster_strokes(strokes, area.shape)
    if not drawn.any() or not area.any():
        return float("inf")
    dist = cv2.distanceTransform((1 - drawn).astype(np.uint8), cv2.DIST_L2, 5)
    return float(dist[area].max())


def shrink(mask: np.ndarray, by: float) -> np.ndarray:
    dist = cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, 5)
    inner = dist > by
    return inner if inner.any() else mask


def grow(mask: np.ndarray, by: float) -> np.ndarray:
    dist = cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, 5)
    return dist <= by


class ShapeJudge:
    """What the simulated artist checks about a suggestion for one shape."""

    def __init__(self, shape, reference: Reference, lattice):
        self.shape = shape
        self.reference = reference
        self.spacing = float(np.median(artist_spacing_at(
            shape, reference.lightness, np.array([s.centroid for s in lattice]))))
        self.eval_area = shrink(shape.mask, 0.5 * self.spacing)
        self.inside_area = grow(shape.mask, 0.5 * self.spacing)
        self.own_hole = largest_hole(lattice, self.eval_area)

    def judge(self, sug, history, manual_in_shape: list[int]) -> dict:
        mask = self.shape.mask
        region = sug.inferred_region
        inter = float((region & mask).sum())
        iou = inter / max(float((region | mask).sum()), 1.0)
        precision = inter / max(float(region.sum()), 1.0)
        ex = set(sug.exemplar)
        own = set(manual_in_shape)
        ex_precision = len(ex & own) / max(len(ex), 1)
        ex_recall = len(ex & own) / max(min(len(own), 50), 1)
        cents = np.array([s.centroid for s in sug.strokes]) if sug.strokes else np.zeros((0, 2))
        if len(cents):
            rows = np.clip(cents[:, 1].astype(int), 0, mask.shape[0] - 1)
            cols = np.clip(cents[:, 0].astype(int), 0, mask.shape[1] - 1)
            inside = float(self.inside_area[rows, cols].mean())
            others = np.array([history[i].centroid for i in manual_in_shape])
            allc = np.concatenate([cents, others]) if len(others) else cents
            d, _ = cKDTree(allc).query(cents, k=2)
            want = artist_spacing_at(self.shape, self.reference.lightness, cents)
            spacing_ratio = float(np.median(d[:, 1] / want)) if len(allc) > 1 else 0.0
        else:
            inside, spacing_ratio = 0.0, 0.0
        drawn = [history[i] for i in manual_in_shape] + list(sug.strokes)
        hole = largest_hole(drawn, self.eval_area) / self.own_hole
        ok = (inside >= INSIDE_SHARE and hole <= HOLE_TOLERANCE
              and SPACING_RANGE[0] <= spacing_ratio <= SPACING_RANGE[1])
        return {"region_iou": iou, "region_precision": precision,
                "exemplar_precision": ex_precision, "exemplar_recall": ex_recall,
                "spacing_ratio": spacing_ratio, "hole_ratio": hole, "inside_share": inside,
                "suggested": len(sug.strokes), "density_model": _density_model(sug),
                "accepted": bool(ok)}


def _density_model(sug) -> str:
    choice = getattr(sug, "density", None)
    if choice is not None:
        return f"{choice.model}: {choice.reason}"
    return "model" if not sug.params.uniform else "uniform"


def run_case(case) -> dict:
    ref = Reference.from_array((np.clip(case.image, 0, 1) * 255).astype(np.uint8))
    ac = Autocompleter(ref, seed=0)
    out = {"name": case.name, "group": case.group, "background": case.background,
           "shapes": []}
    total_auto, total_manual = 0, 0
    times = []
    for shape in case.shapes:
        lattice = hatch_strokes(shape, ref.lightness)
        judge = ShapeJudge(shape, ref, lattice)
        manual_idx: list[int] = []
        decisive, auto = None, 0
        for k, stroke in enumerate(lattice[:MAX_MANUAL]):
            t0 = time.perf_counter()
            sug = ac.add_stroke(stroke)
            times.append(time.perf_counter() - t0)
            manual_idx.append(len(ac.history) - 1)
            if sug is None:
                continue
            verdict = judge.judge(sug, ac.history, manual_idx)
            verdict["manual_strokes"] = k + 1
            decisive = verdict
            if verdict["accepted"]:
                auto = len(ac.accept())
                break
        if auto == 0:
            ac.reject()
            for stroke in lattice[len(manual_idx):]:
                manual_idx.append(ac.add_existing(stroke))
        manual = len(manual_idx)
        total_auto += auto
        total_manual += manual
        row = {"shape": shape.name, "kind": shape.kind, "area_px": int(shape.mask.sum()),
               "artist_spacing": judge.spacing, "manual": manual, "autocompleted": auto,
               "auto_share": auto / max(auto + manual, 1)}
        row.update(decisive or {"region_iou": 0.0, "region_precision": 0.0,
                                "exemplar_precision": 0.0, "exemplar_recall": 0.0,
                                "spacing_ratio": 0.0, "hole_ratio": float("inf"),
                                "inside_share": 0.0, "suggested": 0, "accepted": False,
                                "density_model": "none", "manual_strokes": manual})
        out["shapes"].append(row)
    out["auto_share"] = total_auto / max(total_auto + total_manual, 1)
    out["add_stroke_ms_median"] = 1e3 * float(np.median(times)) if times else 0.0
    return out


def _stat(reduce, values) -> float | None:
    """``reduce`` of ``values`` as a float; None when a --only run has none of them."""
    return float(reduce(values)) if len(values) else None


def summarise(cases: list[dict]) -> dict:
    shapes = [(c, s) for c in cases if "shapes" in c for s in c["shapes"]]
    material = [s for c, s in shapes if s["kind"] == "material"]
    objects = [s for c, s in shapes if s["kind"] == "object"]
    collages = [c for c in cases if c.get("group") == "collage"]
    shares = [c.get("auto_share", 0.0) for c in cases]
    finite = [s["hole_ratio"] for _, s in shapes if np.isfinite(s["hole_ratio"])]
    return {
        "cases": len(cases),
        "backgrounds": len({c.get("background") for c in cases}),
        "exceptions": sum(1 for c in cases if "error" in c),
        "material_iou_mean": _stat(np.mean, [s["region_iou"] for s in material]),
        "material_iou_min": _stat(np.min, [s["region_iou"] for s in material]),
        "object_precision_min": _stat(np.min, [s["region_precision"] for s in objects]),
        "object_precision_mean": _stat(np.mean, [s["region_precision"] for s in objects]),
        "hole_ratio_max": float(np.max(finite)) if finite else float("inf"),
        "shapes_without_suggestion": sum(1 for _, s in shapes if s["suggested"] == 0),
        "collage_auto_share_min": _stat(np.min, [c.get("auto_share", 0.0) for c in collages]),
        "auto_share_mean": float(np.mean(shares)),
        "auto_share_all_strokes": float(
            sum(s["autocompleted"] for _, s in shapes)
            / max(sum(s["autocompleted"] + s["manual"] for _, s in shapes), 1)),
        "add_stroke_ms_median": float(np.median([c["add_stroke_ms_median"] for c in cases
                                                 if "shapes" in c])),
    }


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default="", help="run the cases whose name contains this")
    parser.add_argument("--out", default=str(ROOT / "bench" / "results" / "regions.json"))
    args = parser.parse_args(argv)
    results = []
    for case in all_cases():
        if args.only and args.only not in case.name:
            continue
        t0 = time.perf_counter()
        try:
            row = run_case(case)
        except Exception as exc:        # noqa: BLE001 - a benchmark reports every failure
            row = {"name": case.name, "group": case.group, "background": case.background,
                   "error": f"{type(exc).__name__}: {exc}",
                   "traceback": traceback.format_exc()}
            print(f"{case.name}: ERROR {row['error']}")
            results.append(row)
            continue
        row["seconds"] = time.perf_counter() - t0
        results.append(row)
        for s in row["shapes"]:
            print(f"{case.name[:34]:34s} {s['shape'][:16]:16s} IoU {s['region_iou']:.3f} "
                  f"P {s['region_precision']:.3f} exP {s['exemplar_precision']:.2f} "
                  f"exR {s['exemplar_recall']:.2f} sp {s['spacing_ratio']:.2f} "
                  f"hole {s['hole_ratio']:.2f} in {s['inside_share']:.2f} "
                  f"man {s['manual']:4d} auto {s['autocompleted']:4d} "
                  f"{'ok' if s['accepted'] else '--'} [{s['density_model']}]")
        print(f"{'':34s} auto share {row['auto_share']:.2f}  ({row['seconds']:.1f} s)")
    summary = summarise(results)
    for k, v in summary.items():
        print(f"{k}: {v:.3f}" if isinstance(v, float) else f"{k}: {v}")
    write_results("regions", {"summary": summary,
                              "settings": {"max_manual": MAX_MANUAL,
                                           "inside_share": INSIDE_SHARE,
                                           "hole_tolerance": HOLE_TOLERANCE,
                                           "spacing_range": SPACING_RANGE},
                              "cases": results}, Path(args.out))


if __name__ == "__main__":
    main()
