"""Draw carried shots: a strip of every 8th frame, and hold against re-drawn on twos.

Run with ``.venv/bin/python bench/render_animation.py``; writes
``bench/renders/animation_strip.png`` and ``bench/renders/animation_boil.png``
(``--docs`` also writes a small ``docs/animation_strip.jpg``).  Strokes are coloured by
their track id, so a stroke carried from frame to frame keeps its colour and a re-drawn
one changes it; the exemplar is blue on the source frame, the frame's region red.
"""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from core.animation import carry_to_frames  # noqa: E402
from fixtures.sequences import hatch_style, moving_sequence  # noqa: E402

SIZE = 384
SCALE = 2


def id_colour(i: int) -> tuple[int, int, int]:
    """A dark colour per id, the same on every frame (BGR)."""
    rng = np.random.default_rng(int(i) + 7)
    hue = int(rng.integers(0, 180))
    hsv = np.uint8([[[hue, 200, 150]]])
    return tuple(int(v) for v in cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)[0, 0])


def draw(seq, result, style, label: str, crop=None) -> np.ndarray:
    rgb = seq.frame(result.frame)
    img = cv2.resize(rgb[:, :, ::-1], None, fx=SCALE, fy=SCALE, interpolation=cv2.INTER_CUBIC)
    img = (img.astype(np.float32) * 0.45 + 140).astype(np.uint8)
    contours, _ = cv2.findContours(result.region.astype(np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_NONE)
    cv2.drawContours(img, [c * SCALE for c in contours], -1, (60, 60, 230), 1, cv2.LINE_AA)
    for stroke, i in zip(result.strokes, result.ids):
        pts = np.round(stroke.points * SCALE * 16).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(img, [pts], False, id_colour(i), 2, cv2.LINE_AA, shift=4)
    if result.frame == style.frame:
        for stroke in style.exemplar:
            pts = np.round(stroke.points * SCALE * 16).astype(np.int32).reshape(-1, 1, 2)
            cv2.polylines(img, [pts], False, (200, 90, 20), 3, cv2.LINE_AA, shift=4)
    if crop is not None:
        (x0, y0, x1, y1) = crop
        img = img[y0 * SCALE:y1 * SCALE, x0 * SCALE:x1 * SCALE].copy()
    cv2.putText(img, label, (8, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (20, 20, 20), 2,
                cv2.LINE_AA)
    return img


def strip(motion: str = "rotate") -> np.ndarray:
    seq = moving_sequence(motion, size=SIZE)
    style = hatch_style(seq, spacing=7.0)
    frames = [1, 9, 17, 25, 33, 41]
    results = {r.frame: r for r in carry_to_frames(style, seq.frame, frames)}
    crop = (SIZE // 8, SIZE // 8, SIZE - SIZE // 8, SIZE - SIZE // 8)
    tiles = [draw(seq, results[f], style, f"frame {f}", crop) for f in frames]
    return np.vstack([np.hstack(tiles[:3]), np.hstack(tiles[3:])])


def boil_sheet(motion: str = "object") -> np.ndarray:
    seq = moving_sequence(motion, size=SIZE)
    style = hatch_style(seq, spacing=7.0)
    frames = list(range(1, 6))
    rows = []
    for boil, name in (("hold", "hold"), ("on twos", "on twos")):
        results = carry_to_frames(style, seq.frame, frames, boil=boil)
        tiles = []
        for r in results:
            # a window that follows the cut-out's centre
            cx, cy = seq.transforms[r.frame - 1] @ np.array([0.275 * SIZE, 0.275 * SIZE, 1])
            half = SIZE // 5
            x0, y0 = int(np.clip(cx - half, 0, SIZE - 2 * half)), int(np.clip(cy - half, 0,
                                                                             SIZE - 2 * half))
            tag = f"{name} {r.frame}" + (" new" if r.redrawn and r.frame > 1 else "")
            tiles.append(draw(seq, r, style, tag, (x0, y0, x0 + 2 * half, y0 + 2 * half)))
        rows.append(np.hstack(tiles))
    return np.vstack(rows)


def main() -> None:
    import argparse

    parser = argparse.ArgumentParser(description=(__doc__ or "").strip().splitlines()[0])
    parser.add_argument("--docs", action="store_true",
                        help="also write the half-size JPEGs under docs/")
    docs = parser.parse_args().docs
    out = ROOT / "bench" / "renders"
    out.mkdir(parents=True, exist_ok=True)
    strip_img, boil_img = strip(), boil_sheet()
    cv2.imwrite(str(out / "animation_strip.png"), strip_img)
    cv2.imwrite(str(out / "animation_boil.png"), boil_img)
    if docs:
        for name, img in (("animation_strip", strip_img), ("animation_boil", boil_img)):
            small = cv2.resize(img, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA)
            cv2.imwrite(str(ROOT / "docs" / f"{name}.jpg"), small,
                        [cv2.IMWRITE_JPEG_QUALITY, 82])
    print(f"wrote {out / 'animation_strip.png'} and {out / 'animation_boil.png'}")


if __name__ == "__main__":
    main()
