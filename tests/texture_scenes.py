"""Region-inference scenes built from the CC0 photographs in tests/data.

Collages of two photographed textures recoloured to one mean colour, one-material shapes on
a background of another colour, mixed-colour photographed objects pasted through an exact
mask, and shaded shapes for density.  Every scene knows its true masks exactly.  Shared by
``bench/bench_regions.py``, ``bench/render_regions.py`` and the tests.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
import zlib
from pathlib import Path

import cv2
import numpy as np

from core import Stroke

DATA = Path(__file__).resolve().parent / "data"
TEXTURES = ("brick", "grass", "gravel", "moon")

# Lab colours (L*, a*, b*) the textures are recoloured to
HUES = {
    "red": (48.0, 28.0, 22.0),
    "green": (52.0, -22.0, 26.0),
    "blue": (50.0, 4.0, -30.0),
    "ochre": (62.0, 8.0, 38.0),
}


@lru_cache(maxsize=None)
def texture(name: str, size: int = 320) -> np.ndarray:
    """(size, size) float32 grey texture in [0, 1], mirrored out from the 256 px file."""
    grey = cv2.imread(str(DATA / f"{name}.png"), cv2.IMREAD_GRAYSCALE)
    if grey is None:
        raise ValueError(f"tests/data/{name}.png is missing.")
    grey = grey.astype(np.float32) / 255.0
    reps = int(np.ceil(size / grey.shape[0]))
    tiles = [grey if k % 2 == 0 else grey[::-1] for k in range(reps)]
    col = np.concatenate(tiles, axis=0)
    row = np.concatenate([col if k % 2 == 0 else col[:, ::-1] for k in range(reps)], axis=1)
    return np.ascontiguousarray(row[:size, :size])


def recolour(grey: np.ndarray, lab: tuple[float, float, float],
             shade: np.ndarray | None = None) -> np.ndarray:
    """(H, W, 3) float32 RGB: ``grey``'s own lightness pattern around the Lab colour ``lab``.

    The mean lightness becomes ``lab``'s L*, the texture keeps its own contrast, and the
    chroma follows the lightness (a darker stone is a darker shade of the same hue), so two
    textures recoloured to one ``lab`` share their mean colour.  ``shade`` (H, W), if given,
    adds that many L* units (a lighting ramp).
    """
    g = grey.astype(np.float32)
    light = lab[0] + 100.0 * (g - g.mean())
    if shade is not None:
        light = light + shade
    light = np.clip(light, 2.0, 98.0)
    ratio = light / lab[0]
    out = np.dstack([light, lab[1] * ratio, lab[2] * ratio]).astype(np.float32)
    return np.clip(cv2.cvtColor(out, cv2.COLOR_Lab2RGB), 0.0, 1.0)


def blob(shape, centre, radius, wobble=0.18, lobes=3, phase=0.0) -> np.ndarray:
    """(H, W) bool: a disk whose radius wobbles round it (an irregular rounded shape)."""
    yy, xx = np.mgrid[:shape[0], :shape[1]] + 0.5
    ang = np.arctan2(yy - centre[1], xx - centre[0])
    r = radius * (1 + wobble * np.sin(lobes * ang + phase)
                  + 0.5 * wobble * np.sin((lobes + 2) * ang + 2 * phase))
    return np.hypot(xx - centre[0], yy - centre[1]) < r


def wavy_split(shape, x0, amplitude=14.0, period=110.0) -> np.ndarray:
    """(H, W) bool: the part left of a wavy vertical line at ``x0``."""
    yy, xx = np.mgrid[:shape[0], :shape[1]] + 0.5
    return xx < x0 + amplitude * np.sin(2 * np.pi * yy / period)


def band(shape, centre_y, width, slope=0.25) -> np.ndarray:
    """(H, W) bool: a slanted band ``width`` pixels wide (a sliver)."""
    yy, xx = np.mgrid[:shape[0], :shape[1]] + 0.5
    d = (yy - centre_y - slope * (xx - shape[1] / 2)) / np.hypot(1, slope)
    return np.abs(d) < width / 2


@lru_cache(maxsize=None)
def horse(width: int) -> np.ndarray:
    """(H, W) bool silhouette of a horse, ``width`` pixels wide."""
    m = cv2.imread(str(DATA / "horse.png"), cv2.IMREAD_GRAYSCALE)
    h = round(m.shape[0] * width / m.shape[1])
    return cv2.resize(m, (width, h), interpolation=cv2.INTER_LINEAR) >= 128


def paste(mask_small: np.ndarray, shape, top_left) -> np.ndarray:
    out = np.zeros(shape, bool)
    y, x = top_left
    h, w = mask_small.shape
    out[y:y + h, x:x + w] = mask_small[:shape[0] - y, :shape[1] - x]
    return out


def photo(name: str) -> np.ndarray:
    """(H, W, 3) float32 RGB in [0, 1] of tests/data/``name``.png."""
    bgr = cv2.imread(str(DATA / f"{name}.png"))
    return bgr[:, :, ::-1].astype(np.float32) / 255.0


@dataclass
class Shape:
    """One area the simulated artist hatches: its exact mask and how the artist hatches it.

    ``spacing`` is the artist's spacing in pixels, or a function of L* (lightness-driven)."""

    name: str
    mask: np.ndarray
    angle: float
    spacing: float
    lightness_spacing: tuple[float, float] | None = None    # (s0, per L*): s = s0 + k L
    kind: str = "material"                                   # material | object


@dataclass
class Case:
    name: str
    group: str                   # collage | one-material | object | gradient
    background: str
    image: np.ndarray            # (H, W, 3) float32 RGB
    shapes: list[Shape] = field(default_factory=list)


SIZE = 320


def collage_cases() -> list[Case]:
    """Pairs of different textures of one mean colour touching, both hatched in turn."""
    pairs = [("brick", "gravel", "red"), ("grass", "gravel", "green"),
             ("brick", "grass", "ochre"), ("gravel", "moon", "blue"),
             ("grass", "moon", "green"), ("brick", "moon", "red")]
    cases = []
    shape = (SIZE, SIZE)
    for k, (a, b, hue) in enumerate(pairs):
        ta, tb = recolour(texture(a), HUES[hue]), recolour(texture(b), HUES[hue])
        inner = blob(shape, (SIZE * 0.5, SIZE * 0.5), 85, phase=k)
        img = np.where(inner[..., None], ta, tb)
        cases.append(Case(f"blob {a} in {b}", "collage", b, img, [
            Shape(f"{a} blob", inner, np.pi / 4, 7.0),
            Shape(f"{b} around", ~inner, -np.pi / 6, 7.0)]))
        left = wavy_split(shape, SIZE * 0.5)
        img = np.where(left[..., None], tb, ta)
        cases.append(Case(f"split {b} | {a}", "collage", a, img, [
            Shape(f"{b} left", left, np.pi / 3, 7.0),
            Shape(f"{a} right", ~left, -np.pi / 4, 7.0)]))
    for a, b, hue in (("brick", "gravel", "red"), ("gravel", "grass", "green")):
        ta, tb = recolour(texture(a), HUES[hue]), recolour(texture(b), HUES[hue])
        sliver = band(shape, SIZE * 0.45, 36)
        img = np.where(sliver[..., None], ta, tb)
        # the band cuts the neighbour in two: two shapes to the artist (a region found
        # from strokes is one connected area)
        above, below = _two_sides(~sliver)
        cases.append(Case(f"sliver {a} across {b}", "collage", b, img, [
            Shape(f"{a} sliver", sliver, np.pi / 2.5, 6.0),
            Shape(f"{b} above", above, -np.pi / 5, 7.0),
            Shape(f"{b} below", below, -np.pi / 5, 7.0)]))
    return cases


def _two_sides(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The two connected parts of ``mask``, the upper one first."""
    n, parts = cv2.connectedComponents(mask.astype(np.uint8), connectivity=4)
    if n != 3:
        raise ValueError(f"Expected the band to cut the image in two, got {n - 1} parts.")
    one, two = parts == 1, parts == 2
    return (one, two) if np.argwhere(one)[:, 0].mean() < np.argwhere(two)[:, 0].mean() \
        else (two, one)


def one_material_cases() -> list[Case]:
    """A textured shape on a background of another colour (no same-hue neighbour)."""
    shape = (SIZE, SIZE)
    cases = []
    for k, (a, ha, b, hb) in enumerate([("gravel", "red", "grass", "green"),
                                        ("brick", "ochre", "gravel", "blue"),
                                        ("grass", "green", "moon", "ochre"),
                                        ("moon", "blue", "brick", "red")]):
        inner = blob(shape, (SIZE * 0.48, SIZE * 0.52), 80, phase=2 * k + 1)
        img = np.where(inner[..., None], recolour(texture(a), HUES[ha]),
                       recolour(texture(b), HUES[hb]))
        cases.append(Case(f"{a} ({ha}) on {b} ({hb})", "one-material", b, img,
                          [Shape(f"{a} blob", inner, np.pi / 4, 7.0)]))
    for name, tex, hue in (("coffee", "gravel", "blue"), ("chelsea", "brick", "red")):
        bg = cv2.resize(photo(name), shape[::-1], interpolation=cv2.INTER_AREA)
        mask = paste(horse(300), shape, (40, 10))
        img = np.where(mask[..., None], recolour(texture(tex), HUES[hue]), bg)
        cases.append(Case(f"{tex} horse on {name}", "one-material", name, img,
                          [Shape(f"{tex} horse", mask, np.pi / 5, 6.0)]))
    return cases


def object_cases() -> list[Case]:
    """Mixed-colour photographed content (the cat's face, the cup) inside an exact mask."""
    shape = (SIZE, SIZE)
    chelsea = photo("chelsea")           # 360 x ~240
    coffee = photo("coffee")
    face = cv2.resize(chelsea[20:220, 90:290], (200, 200), interpolation=cv2.INTER_AREA)
    cup = cv2.resize(coffee[10:230, 60:300], (220, 200), interpolation=cv2.INTER_AREA)
    cases = []
    specs = [("cat face", face, "grass", "green", "ellipse"),
             ("cat face", face, "coffee", None, "blob"),
             ("coffee cup", cup, "gravel", "blue", "ellipse"),
             ("coffee cup", cup, "chelsea", None, "blob")]
    for k, (what, content, bgname, hue, outline) in enumerate(specs):
        if hue is None:
            bg = cv2.resize(photo(bgname), shape[::-1], interpolation=cv2.INTER_AREA)
        else:
            bg = recolour(texture(bgname), HUES[hue])
        ch, cw = content.shape[:2]
        y0, x0 = (SIZE - ch) // 2, (SIZE - cw) // 2
        local = np.zeros((ch, cw), np.uint8)
        if outline == "ellipse":
            cv2.ellipse(local, (cw // 2, ch // 2), (cw // 2 - 4, ch // 2 - 4), 0, 0, 360, 1, -1)
            local = local.astype(bool)
        else:
            local = blob((ch, cw), (cw / 2, ch / 2), min(ch, cw) * 0.42, wobble=0.12,
                         phase=k)
        mask = paste(local, shape, (y0, x0))
        img = bg.copy()
        img[y0:y0 + ch, x0:x0 + cw][local] = content[local]
        cases.append(Case(f"{what} ({outline}) on {bgname}", "object", bgname, img,
                          [Shape(what, mask, np.pi / 4, 7.0, kind="object")]))
    return cases


def gradient_cases() -> list[Case]:
    """A shaded textured shape (a lighting ramp across it), hatched evenly or by lightness."""
    shape = (SIZE, SIZE)
    xx = np.tile((np.arange(SIZE) + 0.5) / SIZE, (SIZE, 1)).astype(np.float32)
    ramp = 60.0 * (xx - 0.5)                          # -30 .. +30 L* from left to right
    cases = []
    for tex, hue, bg, bghue in (("gravel", "ochre", "grass", "blue"),
                                ("moon", "ochre", "brick", "green")):
        inner = blob(shape, (SIZE * 0.5, SIZE * 0.5), 100, wobble=0.12, phase=0.7)
        lit = recolour(texture(tex), HUES[hue], shade=ramp)
        img = np.where(inner[..., None], lit, recolour(texture(bg), HUES[bghue]))
        cases.append(Case(f"shaded {tex}, even hatch", "gradient", bg, img,
                          [Shape(f"{tex} even", inner, np.pi / 2, 7.0)]))
        cases.append(Case(f"shaded {tex}, hatch follows lightness", "gradient", bg, img,
                          [Shape(f"{tex} by lightness", inner, np.pi / 2, 7.0,
                                 lightness_spacing=(2.0, 0.1))]))
    return cases


def all_cases() -> list[Case]:
    return collage_cases() + one_material_cases() + object_cases() + gradient_cases()


# ---- the simulated artist's strokes ----------------------------------------------------

def artist_spacing_at(shape: Shape, lightness: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(M,) the spacing the artist means at each point, pixels.

    ``lightness`` is the reference's L* (H, W); the artist judges it over about two
    spacings, not pixel by pixel.
    """
    points = np.asarray(points, float).reshape(-1, 2)
    if shape.lightness_spacing is None:
        return np.full(len(points), shape.spacing)
    s0, k = shape.lightness_spacing
    rows = np.clip(points[:, 1].astype(int), 0, lightness.shape[0] - 1)
    cols = np.clip(points[:, 0].astype(int), 0, lightness.shape[1] - 1)
    return s0 + k * _smoothed(lightness)[rows, cols]


_SMOOTHED: dict = {}


def _smoothed(lightness: np.ndarray) -> np.ndarray:
    key = (id(lightness), lightness.shape)
    if key not in _SMOOTHED:
        _SMOOTHED.clear()
        _SMOOTHED[key] = (lightness, cv2.blur(lightness.astype(np.float32), (15, 15)))
    return _SMOOTHED[key][1]


def hatch_strokes(shape: Shape, lightness: np.ndarray) -> list[Stroke]:
    """The artist's hatch over the whole shape, ordered from the middle out.

    Strokes of 1.6 spacings at the shape's angle, side by side one spacing apart, in rows
    1.8 spacings apart along the stroke direction, jittered a little.  Only strokes lying
    wholly inside the shape are drawn.  With a lightness-driven spacing the gap to the next
    stroke is the spacing at the current one.
    """
    rng = np.random.default_rng(zlib.crc32(shape.name.encode()))
    mask = shape.mask
    h, w = mask.shape
    d = np.array([np.cos(shape.angle), np.sin(shape.angle)])
    perp = np.array([-d[1], d[0]])
    dist = cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, 5)
    my, mx = np.unravel_index(np.argmax(dist), dist.shape)
    middle = np.array([mx + 0.5, my + 0.5])
    reach = np.hypot(h, w)
    strokes, centres = [], []
    # walk across (perp) with the local spacing; along each line, rows at 1.8 spacings
    for side in (1, -1):
        t = 0.0 if side == 1 else -_spacing(shape, lightness, middle)
        while abs(t) < reach:
            base = middle + t * perp
            s_here = _spacing(shape, lightness, base)
            step_along = 1.8 * s_here
            for j in range(-int(reach / step_along), int(reach / step_along) + 1):
                c = base + j * step_along * d
                if not (0 <= c[0] < w and 0 <= c[1] < h):
                    continue
                s_c = _spacing(shape, lightness, c)
                c = c + rng.normal(0, 0.08 * s_c, 2)
                ang = shape.angle + rng.normal(0, np.radians(3))
                dd = np.array([np.cos(ang), np.sin(ang)])
                u = np.linspace(-0.8, 0.8, 8)[:, None] * s_c
                pts = c + u * dd
                cols = np.floor(pts[:, 0]).astype(int)
                rows = np.floor(pts[:, 1]).astype(int)
                if (cols < 0).any() or (rows < 0).any() or (cols >= w).any() or (rows >= h).any():
                    continue
                if not mask[rows, cols].all():
                    continue
                strokes.append(Stroke(pts))
                centres.append(c)
            t += side * s_here
    centres = np.array(centres)
    order = np.argsort(np.hypot(*(centres - middle).T))
    return [strokes[i] for i in order]


def _spacing(shape: Shape, lightness: np.ndarray, point: np.ndarray) -> float:
    return float(artist_spacing_at(shape, lightness, point[None])[0])
