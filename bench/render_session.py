"""Render autocomplete suggestions to PNG: ``python bench/render_session.py``.

Each scene is a scripted drawing session through ``core.Autocompleter``: exemplar strokes
blue, the region outline red, suggestions orange, over the reference.  Writes
``bench/renders/session_*.png`` and ``bench/renders/session_sheet.png`` (ignored by git).
"""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.render_synthesis import OUT, contact_sheet, draw  # noqa: E402
from core import Autocompleter, Reference, Stroke  # noqa: E402
from fixtures.scenes import (hatch_row, line_stroke, ramp_scene, regions_scene,  # noqa: E402
                          sphere_scene)


def show(ac: Autocompleter, title: str, fade: float = 0.45) -> np.ndarray:
    sug = ac.suggestion
    ex = [ac.history[i] for i in sug.exemplar]
    return draw(ac.reference, sug.inferred_region, ex, sug.strokes,
                f"{title}: {len(sug)} suggested", fade=fade)


def scenes():
    img, _, _ = regions_scene()
    ac = Autocompleter(Reference.from_array(img))
    for k in range(6):
        ac.add_stroke(Stroke([[165.0 + 6 * k, 110.0], [165.5 + 6 * k, 110.5]]))
    for s in hatch_row((80, 85), np.pi / 4, 6, 6.0, 10):
        ac.add_stroke(s)
    yield "hatch_after_stipple", show(ac, "hatch after stipple")
    ac.bend_orientation(np.array([[45.0, 100.0], [90.0, 80.0], [135.0, 100.0]]), 14.0)
    yield "gesture", show(ac, "after an orientation gesture")

    coffee = Reference.from_file(ROOT / "tests" / "data" / "coffee.png")
    ac = Autocompleter(coffee)
    for s in hatch_row((300, 60), 0.3, 6, 6.0, 10):
        ac.add_stroke(s)
    yield "coffee_table", show(ac, "photo: hatching the table", fade=0.3)
    ac = Autocompleter(coffee)
    for s in hatch_row((70, 150), 0.3, 6, 6.0, 10):
        ac.add_stroke(s)
    yield "coffee_saucer", show(ac, "photo: hatching the saucer", fade=0.3)

    img, _ = sphere_scene()
    ac = Autocompleter(Reference.from_array(img))
    for t in np.linspace(-0.6, 0.6, 7):
        x, y = 128 + 70 * np.cos(t), 128 + 70 * np.sin(t)
        ac.add_stroke(line_stroke((x, y), np.arctan2(y - 128, x - 128) + np.pi / 2, 8))
    yield "sphere_flow", show(ac, "following the flow")

    ramp = Reference.from_array(ramp_scene())
    ac = Autocompleter(ramp)
    x = 10.0
    while x < 240:
        ac.add_stroke(line_stroke((x, 128), np.pi / 2, 6))
        x += 4.0 + 0.12 * ramp.lightness[128, int(x)]
    yield "ramp_density", show(ac, "density from lightness")


def main() -> None:
    import argparse

    argparse.ArgumentParser(description=(__doc__ or "").strip().splitlines()[0]).parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    tiles = []
    for name, img in scenes():
        cv2.imwrite(str(OUT / f"session_{name}.png"), img)
        print(f"written bench/renders/session_{name}.png")
        tiles.append(img)
    contact_sheet(tiles, OUT / "session_sheet.png")
    print("written bench/renders/session_sheet.png")


if __name__ == "__main__":
    main()
