"""Hand-made scenes shared by the tests, the benchmarks and the render scripts."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from core import Stroke


def line_stroke(centre, angle: float, length: float, n_points: int = 8, *,
                t0: float = 0.0, speed: float = 200.0, color=(0.0, 0.0, 0.0, 1.0)) -> Stroke:
    """A straight stroke through ``centre`` at ``angle`` (radians, image y down).

    Per-point times follow a constant drawing ``speed`` (pixels per second), radius and
    opacity taper like a pen stroke, so reconstruction has attributes to carry.
    """
    u = np.linspace(-0.5, 0.5, n_points)[:, None] * length
    d = np.array([np.cos(angle), np.sin(angle)])
    pts = np.asarray(centre, dtype=float) + u * d
    taper = 1.0 - 0.6 * np.abs(np.linspace(-1, 1, n_points))
    return Stroke(pts, times=t0 + np.linspace(0, length / speed, n_points),
                  radius=0.02 * taper, opacity=0.5 + 0.5 * taper,
                  color=np.tile(np.asarray(color, float), (n_points, 1)))


def hatch_row(start, angle: float, count: int, spacing: float, length: float,
              **kwargs) -> list[Stroke]:
    """``count`` parallel strokes at ``angle``, side by side ``spacing`` apart."""
    perp = np.array([-np.sin(angle), np.cos(angle)])
    return [line_stroke(np.asarray(start, float) + k * spacing * perp, angle, length, **kwargs)
            for k in range(count)]


def disk(shape, centre, radius) -> np.ndarray:
    yy, xx = np.mgrid[:shape[0], :shape[1]]
    return (xx + 0.5 - centre[0]) ** 2 + (yy + 0.5 - centre[1]) ** 2 < radius ** 2


def nearest_spacing(points: np.ndarray, others: np.ndarray | None = None) -> np.ndarray:
    """Distance from each of ``points`` to its nearest neighbour among points (+ others)."""
    allp = points if others is None or len(others) == 0 else np.concatenate([points, others])
    d, _ = cKDTree(allp).query(points, k=2)
    return d[:, 1]


def coverage(region: np.ndarray, centres: np.ndarray, within: float) -> float:
    """Fraction of region pixels within ``within`` pixels of some centre."""
    rows, cols = np.nonzero(region)
    pix = np.column_stack([cols + 0.5, rows + 0.5])
    d, _ = cKDTree(centres).query(pix, k=1)
    return float(np.mean(d <= within))


def angle_error(a, b, period: float = np.pi) -> np.ndarray:
    """Absolute angular difference in radians, modulo ``period`` (pi: lines, 2 pi: arrows)."""
    d = np.mod(np.asarray(a) - np.asarray(b) + period / 2, period) - period / 2
    return np.abs(d)


def hatch_disk_scene(n_strokes: int, spacing: float = 8.0):
    """A white reference, a disk sized for about ``n_strokes`` outputs, a 12-stroke hatch.

    Returns
    -------
    reference, region, exemplar (list of Stroke)
    """
    from core import Reference

    # about 1.32 R**2 of area per output stroke (measured: see core.synthesis.POISSON_FACTOR)
    radius = np.sqrt(n_strokes * 1.32 * spacing ** 2 / np.pi)
    size = int(2 * radius + 4 * spacing)
    centre = (size / 2, size / 2)
    region = disk((size, size), centre, radius)
    ref = Reference.from_array(np.full((size, size, 3), 255, np.uint8))
    angle = np.pi / 4
    start = (centre[0] - 0.5 * radius, centre[1] - 0.6 * radius)
    return ref, region, hatch_row(start, angle, 12, spacing, 1.75 * spacing)


def regions_scene(size: int = 256):
    """Grey background, a red disk and a blue square; returns (rgb uint8, disk, square)."""
    img = np.full((size, size, 3), 200, np.uint8)
    d = disk((size, size), (0.35 * size, 0.4 * size), 0.2 * size)
    img[d] = (200, 40, 40)
    sq = np.zeros((size, size), bool)
    sq[int(0.25 * size):int(0.78 * size), int(0.6 * size):int(0.9 * size)] = True
    img[sq] = (40, 60, 200)
    return img, d, sq


def rings_scene(size: int = 256, period: float = 24.0):
    """Concentric light and dark rings round the centre: an edge flow that goes round."""
    yy, xx = np.mgrid[:size, :size] + 0.5
    r = np.hypot(xx - size / 2, yy - size / 2)
    grey = (127 + 100 * np.cos(2 * np.pi * r / period)).astype(np.uint8)
    return np.dstack([grey] * 3)


def ramp_scene(size: int = 256):
    """Lightness rising from black on the left to white on the right."""
    grey = np.tile(np.linspace(0, 255, size), (size, 1)).astype(np.uint8)
    return np.dstack([grey] * 3)


def sphere_scene(size: int = 256, radius: float = 100.0):
    """A shaded blue ball on white: one hue, lightness falling towards its rim, so its edge
    flow runs round it.  Returns (rgb uint8, ball mask)."""
    yy, xx = np.mgrid[:size, :size] + 0.5
    r = np.hypot(xx - size / 2, yy - size / 2)
    ball = r < radius
    shade = np.clip(1.0 - 0.7 * (r / radius) ** 2, 0, 1)
    img = np.full((size, size, 3), 245.0)
    img[ball] = np.array([60.0, 120.0, 220.0]) * (0.35 + 0.65 * shade[ball, None])
    return img.astype(np.uint8), ball
