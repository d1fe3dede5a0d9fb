"""Render synthesis results to PNG to look at them: ``python bench/render_synthesis.py``.

Writes ``bench/renders/synthesis_*.png`` (ignored by git) and a contact sheet
``bench/renders/synthesis_sheet.png``.  Exemplar strokes are blue, synthesised strokes
orange, the region outline red, all drawn over the reference.
"""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from core import Reference, synthesize_detailed  # noqa: E402
from fixtures.scenes import disk, hatch_row, line_stroke  # noqa: E402

OUT = ROOT / "bench" / "renders"
SCALE = 3
EXEMPLAR_BGR = (200, 80, 0)
OUTPUT_BGR = (0, 120, 255)
REGION_BGR = (60, 60, 230)


def draw(reference: Reference, region, exemplar, strokes, title: str,
         fade: float = 0.55) -> np.ndarray:
    """The reference (faded so strokes read), the region outline, exemplar and output."""
    h, w = reference.shape
    base = (reference.rgb[:, :, ::-1] * 255).astype(np.uint8)
    base = cv2.resize(base, (w * SCALE, h * SCALE), interpolation=cv2.INTER_NEAREST)
    img = (base * (1 - fade) + 255 * fade).astype(np.uint8)
    contours, _ = cv2.findContours(region.astype(np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_NONE)
    cv2.drawContours(img, [c * SCALE for c in contours], -1, REGION_BGR, 1, cv2.LINE_AA)
    for strokes_, colour in ((strokes, OUTPUT_BGR), (exemplar, EXEMPLAR_BGR)):
        for s in strokes_:
            pts = np.round(s.points * SCALE * 16).astype(np.int32).reshape(-1, 1, 2)
            if len(pts) == 1:
                cv2.circle(img, tuple(pts[0, 0]), 2 * 16, colour, -1, cv2.LINE_AA, shift=4)
            else:
                cv2.polylines(img, [pts], False, colour, 2, cv2.LINE_AA, shift=4)
    cv2.rectangle(img, (0, 0), (img.shape[1], 26), (255, 255, 255), -1)
    cv2.putText(img, title, (6, 19), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
    return img


def scenes():
    size = 256
    white = Reference.from_array(np.full((size, size, 3), 255, np.uint8))
    region = disk((size, size), (128, 128), 100)
    hatch = hatch_row((90, 60), np.pi / 4, 12, 8.0, 14)
    res = synthesize_detailed(hatch, white, region, radius=8.0, existing=hatch)
    yield "hatch", draw(white, region, hatch, res.strokes,
                        f"12-stroke hatch -> {len(res.strokes)} strokes")
    res = synthesize_detailed(hatch, white, region, radius=8.0, existing=hatch,
                              use_correction=False)
    yield "hatch_no_correction", draw(white, region, hatch, res.strokes,
                                      "ablation: no correction term")

    yy, xx = np.mgrid[:size, :size]
    flow = np.arctan2(yy + 0.5 - 128, xx + 0.5 - 128) + np.pi / 2
    arc = [line_stroke((128 + 60 * np.cos(t), 128 + 60 * np.sin(t)), t + np.pi / 2, 10)
           for t in -0.6 + 0.1 * np.arange(12)]
    res = synthesize_detailed(arc, white, region, radius=7.0, orientation=flow, existing=arc)
    yield "flow", draw(white, region, arc, res.strokes, "orientation map: circular flow")

    radius = np.where(xx < 128, 6.0, 12.0)
    small = hatch_row((60, 60), np.pi / 4, 8, 6.0, 8)
    res = synthesize_detailed(small, white, region, radius=radius, existing=small)
    yield "radius_map", draw(white, region, small, res.strokes, "radius map: 6 px | 12 px")

    two = np.zeros((size, size, 3), np.uint8)
    two[:, :128] = (220, 40, 40)
    two[:, 128:] = (40, 60, 220)
    two_ref = Reference.from_array(two)
    ex = ([line_stroke((90 + (k % 3) * 8, 100 + (k // 3) * 8), 0.0, 6) for k in range(6)]
          + [line_stroke((160 + (k % 3) * 8, 100 + (k // 3) * 8), np.pi / 2, 6)
             for k in range(6)])
    for use_image in (True, False):
        res = synthesize_detailed(ex, two_ref, region, radius=8.0, existing=ex,
                                  use_image=use_image)
        name = "two_colours" if use_image else "two_colours_no_image"
        yield name, draw(two_ref, region, ex, res.strokes,
                         "two colours" + ("" if use_image else ": ablation, no image term"),
                         fade=0.3)

    coffee = Reference.from_file(ROOT / "tests" / "data" / "coffee.png")
    lightness = coffee.lab[..., 0] * 10
    box = np.zeros(coffee.shape, bool)
    box[20:220, 40:320] = True
    rng = np.random.default_rng(4)
    dark_px = np.argwhere((lightness < 35) & box)
    light_px = np.argwhere((lightness > 75) & box)
    ex = ([line_stroke(dark_px[i][::-1] + 0.5, 0.0, 4, 3)
           for i in rng.choice(len(dark_px), 6, replace=False)]
          + [line_stroke(light_px[i][::-1] + 0.5, 1.2, 12, 6)
             for i in rng.choice(len(light_px), 6, replace=False)])
    res = synthesize_detailed(ex, coffee, box, radius=9.0, existing=ex)
    yield "coffee", draw(coffee, box, ex, res.strokes,
                         "photo: dashes on dark, long strokes on light", fade=0.35)


def contact_sheet(tiles, path: Path, columns: int = 3, width: int = 540) -> None:
    """Tile images (BGR) into one PNG, ``columns`` across, each ``width`` pixels wide."""
    tiles = [cv2.resize(t, (width, int(width * t.shape[0] / t.shape[1]))) for t in tiles]
    height = max(t.shape[0] for t in tiles)
    tiles = [cv2.copyMakeBorder(t, 0, height - t.shape[0], 0, 0, cv2.BORDER_CONSTANT,
                                value=(255, 255, 255)) for t in tiles]
    while len(tiles) % columns:
        tiles.append(np.full_like(tiles[0], 255))
    rows = [np.hstack(tiles[i:i + columns]) for i in range(0, len(tiles), columns)]
    cv2.imwrite(str(path), np.vstack(rows))


def main() -> None:
    import argparse

    argparse.ArgumentParser(description=(__doc__ or "").strip().splitlines()[0]).parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    tiles = []
    for name, img in scenes():
        path = OUT / f"synthesis_{name}.png"
        cv2.imwrite(str(path), img)
        print(f"written {path.relative_to(ROOT)}")
        tiles.append(img)
    contact_sheet(tiles, OUT / "synthesis_sheet.png")
    print(f"written {(OUT / 'synthesis_sheet.png').relative_to(ROOT)}")


if __name__ == "__main__":
    main()
