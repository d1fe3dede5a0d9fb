"""Draw the region benchmark's hardest cases: the decisive suggestion of each shape.

``python bench/render_regions.py`` writes ``bench/renders/regions_after.png``; with
``--core DIR`` (a directory holding another ``core`` package, e.g. the landed one from
``git archive main core | tar -x -C DIR``) it runs that code instead and writes
``regions_before.png``.  True shape outline yellow, inferred region red tint, the artist's
strokes blue, suggestions orange; the caption gives IoU, precision and the verdict.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

HARDEST = ("blob grass in gravel", "sliver gravel across grass", "blob gravel in moon",
           "split moon | brick", "brick horse on chelsea", "coffee cup (ellipse) on gravel",
           "coffee cup (blob) on chelsea", "cat face (ellipse) on grass")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--core", default="", help="directory holding another core package")
    parser.add_argument("--out", default="")
    parser.add_argument("--only", default="", help="draw the cases whose name contains "
                        "any of these comma-separated strings (default: the hardest)")
    args = parser.parse_args(argv)
    if args.core:
        sys.path.insert(0, str(Path(args.core).resolve()))
    sys.path.insert(1 if args.core else 0, str(ROOT))

    import cv2
    import numpy as np

    import core                      # first, so --core's package is the one imported
    print(f"core from {Path(core.__file__).parent}")
    import bench.bench_regions as br
    from core import Autocompleter, Reference
    from fixtures.texture_scenes import all_cases, hatch_strokes

    tiles = []
    for case in all_cases():
        wanted = [w for w in args.only.split(",") if w]
        if (not any(w in case.name for w in wanted)) if wanted else case.name not in HARDEST:
            continue
        ref = Reference.from_array((np.clip(case.image, 0, 1) * 255).astype(np.uint8))
        ac = Autocompleter(ref, seed=0)
        for shape in case.shapes:
            lattice = hatch_strokes(shape, ref.lightness)
            judge = br.ShapeJudge(shape, ref, lattice)
            manual, last, verdict = [], None, None
            for stroke in lattice[:br.MAX_MANUAL]:
                sug = ac.add_stroke(stroke)
                manual.append(len(ac.history) - 1)
                if sug is None:
                    continue
                last, verdict = sug, judge.judge(sug, ac.history, manual)
                if verdict["accepted"]:
                    break
            img = (case.image[:, :, ::-1] * 255).astype(np.uint8).copy()
            if last is not None:
                tint = img.copy()
                tint[last.inferred_region] = (0.5 * tint[last.inferred_region]
                                              + 0.5 * np.array([40, 40, 230])).astype(np.uint8)
                img = tint
                lines = [np.round(s.points - 0.5).astype(np.int32).reshape(-1, 1, 2)
                         for s in last.strokes]
                cv2.polylines(img, lines, False, (0, 150, 255), 1, cv2.LINE_AA)
            lines = [np.round(ac.history[i].points - 0.5).astype(np.int32).reshape(-1, 1, 2)
                     for i in manual]
            cv2.polylines(img, lines, False, (255, 80, 0), 2, cv2.LINE_AA)
            contours, _ = cv2.findContours(shape.mask.astype(np.uint8), cv2.RETR_EXTERNAL,
                                           cv2.CHAIN_APPROX_NONE)
            cv2.drawContours(img, contours, -1, (0, 255, 255), 1)
            caption = f"{case.name[:30]} / {shape.name}"
            stats = ("no suggestion" if verdict is None else
                     f"IoU {verdict['region_iou']:.2f} P {verdict['region_precision']:.2f} "
                     f"{len(manual)} drawn {'ACCEPTED' if verdict['accepted'] else 'rejected'}")
            bar = np.zeros((34, img.shape[1], 3), np.uint8)
            cv2.putText(bar, caption, (3, 13), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (255, 255, 255), 1)
            cv2.putText(bar, stats, (3, 28), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (255, 255, 255), 1)
            tiles.append(np.vstack([bar, img]))
            if last is not None and verdict["accepted"]:
                ac.accept()
            else:
                ac.reject()
                for stroke in lattice[len(manual):]:
                    ac.add_existing(stroke)
    cols = 4
    while len(tiles) % cols:
        tiles.append(np.zeros_like(tiles[0]))
    sheet = np.vstack([np.hstack(tiles[i:i + cols]) for i in range(0, len(tiles), cols)])
    out = Path(args.out) if args.out else (
        ROOT / "bench" / "renders" / ("regions_before.png" if args.core else "regions_after.png"))
    out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(out), sheet)
    print(f"written {out}")


if __name__ == "__main__":
    main()
