"""Render fills of long strokes spaced at R every way (the paper) and along their axis.

Six strokes drawn side by side 8 px apart on a flat square, at 90 and 45 degrees and
three lengths; each pair shows ``stretch_along=False`` (left) and the default (right), the
artist's strokes in blue.  Writes a JPEG (default ``docs/long_strokes.jpg``).

    python bench/render_long_strokes.py [--out PATH]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from core import Reference, synthesize_detailed  # noqa: E402
from fixtures.scenes import hatch_row  # noqa: E402

SIZE = 256
SPACING = 8.0
LENGTHS = (8.0, 24.0, 32.0)
ANGLES = (90, 45)


def panel(strokes, exemplar) -> np.ndarray:
    img = np.full((SIZE, SIZE, 3), 255, np.uint8)
    for s in strokes:
        cv2.polylines(img, [np.round(s.points * 4).astype(np.int32)], False, (0, 0, 0), 1,
                      cv2.LINE_AA, shift=2)
    for s in exemplar:
        cv2.polylines(img, [np.round(s.points * 4).astype(np.int32)], False, (220, 60, 0), 2,
                      cv2.LINE_AA, shift=2)
    return img


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "docs" / "long_strokes.jpg"))
    args = parser.parse_args(argv)
    ref = Reference.from_array(np.full((SIZE, SIZE, 3), 200, np.uint8))
    square = np.zeros((SIZE, SIZE), bool)
    square[48:208, 48:208] = True
    rows = []
    for length in LENGTHS:
        tiles = []
        for degrees in ANGLES:
            angle = np.radians(degrees)
            perp = np.array([-np.sin(angle), np.cos(angle)])
            start = np.array([128.0, 128.0]) - 2.5 * SPACING * perp
            ex = hatch_row(start, angle, 6, SPACING, length)
            for stretch_along in (False, True):
                res = synthesize_detailed(ex, ref, square, radius=SPACING, existing=ex,
                                          seed=1, stretch_along=stretch_along)
                tiles.append(panel(res.strokes, ex))
                print(f"{length:4.0f} px at {degrees:2d} deg, stretch_along={stretch_along}: "
                      f"{len(res.strokes)} strokes, stretch {res.stretch.factor:.2f}")
        rows.append(np.hstack(tiles))
    cv2.imwrite(args.out, np.vstack(rows), [cv2.IMWRITE_JPEG_QUALITY, 80])
    print("written", args.out)


if __name__ == "__main__":
    main()
