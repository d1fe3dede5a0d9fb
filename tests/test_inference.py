"""Orientation and density inference."""

import numpy as np
import pytest

from core import FillParams, Reference
from core.inference import (axial_difference, axial_mean, axial_spread, infer_density,
                            infer_orientation, radius_map)
from tests.scenes import line_stroke, ramp_scene, rings_scene

RINGS = Reference.from_array(rings_scene())


def around(x, y, size=256):
    return np.arctan2(y - size / 2, x - size / 2) + np.pi / 2


def test_axial_helpers():
    assert axial_difference(np.pi - 0.1, 0.0) == pytest.approx(-0.1)
    assert axial_mean([0.1, np.pi - 0.1]) == pytest.approx(0.0, abs=1e-12)
    assert axial_spread([0.3, 0.3 + np.pi]) == pytest.approx(0.0, abs=1e-6)


def test_strokes_along_the_flow_follow_it():
    ex = []
    for t in np.linspace(0, 2 * np.pi, 10, endpoint=False):
        x, y = 128 + 70 * np.cos(t), 128 + 70 * np.sin(t)
        ex.append(line_stroke((x, y), around(x, y), 10))
    assert infer_orientation(ex, RINGS)
    # across the flow at a steady angle (perpendicular) also follows it
    across = [s.replace(points=(s.points - s.centroid) @ np.array([[0, 1], [-1, 0]])
                        + s.centroid) for s in ex]
    assert infer_orientation(across, RINGS)


def test_strokes_at_one_angle_across_curved_flow_keep_a_global_frame():
    ex = []
    for t in np.linspace(0, 2 * np.pi, 10, endpoint=False):
        x, y = 128 + 70 * np.cos(t), 128 + 70 * np.sin(t)
        ex.append(line_stroke((x, y), np.pi / 4, 10))
    assert not infer_orientation(ex, RINGS)


def test_a_flat_area_has_no_flow_to_follow():
    flat = Reference.from_array(np.full((128, 128, 3), 200, np.uint8))
    ex = [line_stroke((30 + 8 * k, 60), 0.0, 10) for k in range(6)]
    assert not infer_orientation(ex, flat)


def spaced_row(gap_of, y=128.0, x0=10.0, count=14):
    xs = [x0]
    for _ in range(count - 1):
        xs.append(xs[-1] + gap_of(xs[-1]))
    return [line_stroke((x, y), np.pi / 2, 6) for x in xs]


def test_density_that_follows_lightness_is_modelled():
    ref = Reference.from_array(ramp_scene())
    # spacing grows with lightness: 4 px in black, 4 + 0.12 * 100 = 16 px in white
    gap = lambda x: 4.0 + 0.12 * ref.lightness[128, int(min(x, 255))]
    ex = spaced_row(gap)
    spacing, lc, gc, r2 = infer_density(ex, ref)
    assert r2 >= 0.5
    assert lc == pytest.approx(0.12, rel=0.35)
    field = radius_map(FillParams(spacing, lc, gc), ref)
    assert field[:, 200].mean() > 2 * field[:, 30].mean()


def test_random_density_is_not_modelled():
    ref = Reference.from_array(ramp_scene())
    rng = np.random.default_rng(3)
    ex = spaced_row(lambda x: rng.uniform(6, 14))
    spacing, lc, gc, r2 = infer_density(ex, ref)
    assert r2 < 0.5 and lc == 0 and gc == 0
    assert spacing == pytest.approx(np.mean([6, 14]), rel=0.35)


def test_even_spacing_is_uniform_and_few_strokes_are_not_fitted():
    ref = Reference.from_array(ramp_scene())
    even = spaced_row(lambda x: 9.0)
    spacing, lc, gc, _ = infer_density(even, ref)
    assert spacing == pytest.approx(9.0) and lc == 0 == gc
    spacing, lc, _, _ = infer_density(even[:3], ref)
    assert lc == 0 and spacing == pytest.approx(9.0)


def test_fill_params_checks():
    with pytest.raises(ValueError, match="positive"):
        FillParams(0.0)
    with pytest.raises(ValueError, match="finite"):
        FillParams(np.nan)
    with pytest.raises(ValueError, match="Unknown filling"):
        FillParams(5.0).with_changes(density=3)
    ref = Reference.from_array(ramp_scene())
    with pytest.raises(ValueError, match="no positive spacing"):
        radius_map(FillParams(-50.0, 0.1, 0.0), ref)
