"""Orientation and density inference."""

import cv2
import numpy as np
import pytest

from core import Autocompleter, FillParams, Reference
from core.inference import (axial_difference, axial_mean, axial_spread, choose_density,
                            infer_density, infer_orientation, nearest_spacings, radius_map)
from fixtures.scenes import line_stroke, ramp_scene, rings_scene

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
    # spacing grows with lightness: 4 px in black, 4 + 0.12 * 100 = 16 px in white; 26
    # strokes cross the ramp, so the model's spacing over the ramp stays in their range
    gap = lambda x: 4.0 + 0.12 * ref.lightness[128, int(min(x, 255))]
    ex = spaced_row(gap, count=26)
    assert ex[-1].centroid[0] > 200
    choice = choose_density(ex, ref)
    assert choice.uses_model, choice.reason
    assert choice.r2 >= 0.5 and choice.p_value < 1e-6
    assert choice.lightness_coeff == pytest.approx(0.12, rel=0.35)
    assert choice.observed_range[0] / 1.25 <= choice.predicted_range[0]
    field = radius_map(FillParams(choice.spacing, choice.lightness_coeff,
                                  choice.gradient_coeff), ref)
    assert field[:, 200].mean() > 2 * field[:, 30].mean()
    assert infer_density(ex, ref)[:3] == (choice.spacing, choice.lightness_coeff,
                                          choice.gradient_coeff)


def test_a_fit_over_a_narrow_band_is_not_extrapolated_over_the_region():
    ref = Reference.from_array(ramp_scene())
    gap = lambda x: 4.0 + 0.12 * ref.lightness[128, int(min(x, 255))]
    ex = spaced_row(gap)                 # 14 strokes, all in the dark third of the ramp
    assert ex[-1].centroid[0] < 110
    dark = np.zeros(ref.shape, bool)
    dark[:, :110] = True
    assert choose_density(ex, ref, dark).uses_model
    whole = choose_density(ex, ref)      # the whole ramp: up to 16 px, the strokes show 8
    assert whole.model == "uniform" and "extrapolate" in whole.reason
    assert whole.r2 > 0.9 and whole.p_value < 1e-6
    assert whole.predicted_range[1] > 1.25 * whole.observed_range[1]
    assert whole.spacing == pytest.approx(np.median(nearest_spacings(ex)))


def test_a_uniform_hatch_of_twelve_over_a_ramp_keeps_its_spacing():
    ref = Reference.from_array(ramp_scene())
    rng = np.random.default_rng(0)
    # twelve strokes of one spacing (7 px, hand jitter +-0.6 px) across the ramp: any fit
    # to lightness is noise, however well it happens to score
    fits = []
    for trial in range(40):
        xs = 20 + 7.0 * np.arange(12) + rng.normal(0, 0.6, 12)
        ys = 128 + rng.normal(0, 0.6, 12)
        ex = [line_stroke((x, y), np.pi / 2, 6) for x, y in zip(xs, ys)]
        choice = choose_density(ex, ref)
        fits.append(choice)
        assert choice.model == "uniform", choice.reason
        assert choice.spacing == pytest.approx(7.0, rel=0.15)
    # some of those noise fits scored R^2 >= 0.5 and were refused by the F-test (or
    # failed to predict the strokes left out of them)
    refused = [c for c in fits if c.r2 >= 0.5]
    assert len(refused) >= 3
    assert all(any(why in c.reason for why in ("not significant", "extrapolate", "left out"))
               for c in refused)


def test_a_fit_through_one_stroke_left_elsewhere_is_refused():
    """Six strokes of one spacing on a green disc and one the artist left on the grey
    around it, 90 px away: the fit runs through the two places (R^2 1, p ~0) and said
    3 strokes for the disc; it predicts none of the strokes left out of it."""
    img = np.full((256, 256, 3), 200, np.uint8)
    cv2.circle(img, (200, 200), 45, (40, 200, 40), -1)
    ref = Reference.from_array(img)
    ex = [line_stroke((110.0, 120.0), np.pi / 4, 10)] + \
        [line_stroke((190 - 4.24 * k, 195 + 4.24 * k), np.pi / 4, 10) for k in range(6)]
    disc = np.hypot(*(np.mgrid[:256, :256][::-1] - 200.0)) < 45
    choice = choose_density(ex, ref, disc)
    assert choice.model == "uniform" and "left out" in choice.reason, choice.reason
    assert choice.r2 > 0.9 and choice.p_value < 1e-6
    assert choice.spacing == pytest.approx(6.0, rel=0.05)


def test_a_model_that_hardly_varies_over_the_region_is_its_uniform_spacing():
    ref = Reference.from_array(ramp_scene())
    gap = lambda x: 4.0 + 0.12 * ref.lightness[128, int(min(x, 255))]
    ex = spaced_row(gap, count=26)
    assert choose_density(ex, ref).uses_model
    band = np.zeros(ref.shape, bool)
    band[:, 120:126] = True                        # lightness varies by ~2 L* across it
    choice = choose_density(ex, ref, band)
    assert choice.model == "uniform" and "hardly varies" in choice.reason, choice.reason
    expected = 4.0 + 0.12 * float(np.median(ref.lightness[band]))
    assert choice.spacing == pytest.approx(expected, rel=0.2)


def test_the_spacing_field_is_clamped_about_the_region_not_the_image():
    img = np.full((200, 200, 3), 250, np.uint8)
    img[60:120, 60:120] = 40                        # a dark square on white
    ref = Reference.from_array(img)
    square = np.zeros(ref.shape, bool)
    square[65:115, 65:115] = True
    light = float(np.median(ref.lightness[square]))
    params = FillParams(6.0 - 0.8 * light, 0.8, 0.0)          # 6 px on the square
    field = radius_map(params, ref, region=square)
    np.testing.assert_allclose(field[square], 6.0, atol=0.5)
    # clamped about the image's median (the white, ~75 px) the square got 4x less strokes
    assert np.median(radius_map(params, ref)[square]) > 15.0
    with pytest.raises(ValueError, match="must match"):
        radius_map(params, ref, region=square[:10])


def test_the_density_fallback_is_reported_on_the_suggestion():
    ref = Reference.from_array(ramp_scene())
    ac = Autocompleter(ref)
    sug = None
    for x in np.arange(40, 125, 7.0):
        sug = ac.add_stroke(line_stroke((x, 128.0), np.pi / 2, 6))
    assert sug is not None and sug.density is not None
    assert sug.density.model == "uniform" and sug.params.uniform
    assert sug.density.reason
    assert sug.density_r2 == sug.density.r2
    again = ac.regenerate(spacing=9.0)
    assert again.density is sug.density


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


@pytest.mark.parametrize("texture_name", ["gravel", "grass"])
def test_a_lightness_driven_hatch_on_a_photographed_texture_gets_the_model(texture_name):
    import cv2

    from fixtures.texture_scenes import recolour, texture
    size = 256
    ramp = np.tile(np.linspace(-35.0, 35.0, size, dtype=np.float32), (size, 1))
    img = recolour(texture(texture_name, size), (50.0, 0.0, 0.0), shade=ramp)
    ref = Reference.from_array((img * 255).astype(np.uint8))
    # the photograph's grain spreads L* by about 15 under the ramp's 70: the artist's
    # spacing follows the tone over a few pixels (4 px in the dark, about 14 in the light)
    tone = cv2.GaussianBlur(ref.lightness.astype(np.float32), (0, 0), 6.0)[128]
    assert ref.lightness.std(dtype=np.float64) > 20            # stored in float16
    gap = lambda x: 4.0 + 0.12 * tone[int(min(x, size - 1))]
    ex = spaced_row(gap, count=26)
    assert ex[-1].centroid[0] > 200
    choice = choose_density(ex, ref)
    assert choice.uses_model, choice.reason
    assert choice.p_value < 1e-4 and choice.lightness_coeff > 0.05
    field = radius_map(FillParams(choice.spacing, choice.lightness_coeff,
                                  choice.gradient_coeff), ref)
    assert field[:, 200:].mean() > 1.5 * field[:, :40].mean()
