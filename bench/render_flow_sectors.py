"""Render a fill of long arcs following the image flow round a shaded ball, made whole
(one metric, left) and in sectors of the flow's angle (right).

Eight arcs 2.4 spacings long drawn on four rings 8 px apart, two in line on each, on the
ball of ``fixtures.scenes.sphere_scene``; the orientation is the reference's edge flow,
as Follow Image Flow takes it.  The artist's strokes are blue; the caption gives the
strokes and the share touching another.  Writes a JPEG (default
``docs/flow_sectors.jpg``).

    python bench/render_flow_sectors.py [--out PATH]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from core import Reference, synthesize_detailed  # noqa: E402
from core.inference import orientation_field  # noqa: E402
from fixtures.scenes import sphere_scene  # noqa: E402
from test_anisotropy import ring_arcs, touching_share  # noqa: E402

SIZE = 320
SPACING = 8.0
SCALE = 2


def panel(img, strokes, exemplar, caption) -> np.ndarray:
    out = cv2.resize(img[:, :, ::-1], None, fx=SCALE, fy=SCALE,
                     interpolation=cv2.INTER_LINEAR)
    for s in strokes:
        cv2.polylines(out, [np.round(s.points * SCALE * 4).astype(np.int32)], False,
                      (20, 20, 20), 1, cv2.LINE_AA, shift=2)
    for s in exemplar:
        cv2.polylines(out, [np.round(s.points * SCALE * 4).astype(np.int32)], False,
                      (255, 200, 0), 3, cv2.LINE_AA, shift=2)
    cv2.putText(out, caption, (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 0), 1,
                cv2.LINE_AA)
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "docs" / "flow_sectors.jpg"))
    args = parser.parse_args(argv)
    img, ball = sphere_scene(SIZE, 120)
    ref = Reference.from_array(img)
    ex = ring_arcs(SIZE / 2, 80.0 + SPACING * np.arange(4), 2.4 * SPACING, SPACING)
    flow = orientation_field(ex, ref, True)
    tiles = []
    for sectors in (False, True):
        res = synthesize_detailed(ex, ref, ball, orientation=flow, radius=SPACING,
                                  existing=ex, seed=0, axial=True, _sectors=sectors)
        share = touching_share(res.strokes)
        name = f"{len(res.sectors)} sectors" if res.sectors else "one fill"
        caption = f"{name}: {len(res.strokes)} strokes, {100 * share:.0f}% touching"
        tiles.append(panel(img, res.strokes, ex, caption))
        print(caption)
    cv2.imwrite(args.out, np.hstack(tiles), [cv2.IMWRITE_JPEG_QUALITY, 85])
    print("written", args.out)


if __name__ == "__main__":
    main()
