"""The synthesis engine against the behaviours the method promises."""

from pathlib import Path

import numpy as np
import pytest

from core import Reference, Stroke, synthesize, synthesize_detailed
from core.reference import sample_nearest
from core.stroke import stroke_summaries
from fixtures.scenes import (angle_error, coverage, disk, hatch_row, line_stroke,
                          nearest_spacing)

DATA = Path(__file__).parent / "data"
H = W = 256
WHITE = Reference.from_array(np.full((H, W, 3), 255, np.uint8))
DISK = disk((H, W), (128, 128), 100)
SPACING = 8.0


def hatch_exemplar():
    """12 strokes at 45 degrees, side by side one spacing apart, inside the disk."""
    return hatch_row((90, 60), np.pi / 4, 12, SPACING, 14)


def centroids_inside(region, pts):
    return region[np.floor(pts[:, 1]).astype(int), np.floor(pts[:, 0]).astype(int)]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_hatch_fills_a_disk_like_the_exemplar(seed):
    """The paper's fill, spaced at R in every direction (stretch_along=False)."""
    ex = hatch_exemplar()
    ex_c, _ = stroke_summaries(ex)
    ex_spacing = np.median(nearest_spacing(ex_c))
    res = synthesize_detailed(ex, WHITE, DISK, radius=ex_spacing, existing=ex, seed=seed,
                              stretch_along=False)
    c = res.centroids
    assert len(c) > 300
    assert centroids_inside(DISK, c).all()
    nn = nearest_spacing(c, ex_c)
    assert abs(np.median(nn) / ex_spacing - 1) < 0.07
    assert coverage(DISK, np.concatenate([c, ex_c]), ex_spacing) >= 0.97
    assert np.mean(nn < 0.5 * ex_spacing) < 0.02
    angles = np.array([s.angle for s in res.strokes])
    assert np.degrees(np.median(angle_error(angles, np.pi / 4))) < 5


def test_strokes_follow_an_orientation_map_in_the_local_frame():
    yy, xx = np.mgrid[:H, :W]
    flow = np.arctan2(yy + 0.5 - 128, xx + 0.5 - 128) + np.pi / 2       # circles
    ex = []
    for k in range(12):                       # an arc of strokes drawn across the flow
        th = -0.6 + 0.1 * k
        ex.append(line_stroke((128 + 60 * np.cos(th), 128 + 60 * np.sin(th)), th + 0.4, 10))
    res = synthesize_detailed(ex, WHITE, DISK, radius=7.0, orientation=flow, existing=ex)
    ex_c, _ = stroke_summaries(ex)
    ex_rel = np.array([s.angle for s in ex]) - sample_nearest(flow, ex_c)
    out_rel = np.array([s.angle for s in res.strokes]) - sample_nearest(flow, res.centroids)
    err = angle_error(out_rel[:, None], ex_rel[None, :], 2 * np.pi).min(axis=1)
    assert np.degrees(np.median(err)) < 8
    # and they really turn: absolute angles spread all the way round the circle
    absolute = np.array([s.angle for s in res.strokes])
    assert np.ptp(np.mod(absolute, 2 * np.pi)) > np.radians(300)


def test_a_global_angle_turns_the_frame_but_keeps_strokes_parallel():
    ex = hatch_exemplar()
    res = synthesize_detailed(ex, WHITE, DISK, radius=SPACING, orientation=0.5, existing=ex)
    angles = np.array([s.angle for s in res.strokes])
    assert np.degrees(np.median(angle_error(angles, np.pi / 4))) < 1


def test_density_follows_a_radius_map():
    yy, xx = np.mgrid[:H, :W]
    radius = np.where(xx < 128, 6.0, 12.0)
    ex = hatch_row((60, 60), np.pi / 4, 8, 6.0, 8)
    res = synthesize_detailed(ex, WHITE, DISK, radius=radius, existing=ex)
    c = res.centroids
    nn = nearest_spacing(c)
    left, right = c[:, 0] < 118, c[:, 0] > 138
    assert abs(np.median(nn[left]) / 6.0 - 1) < 0.15
    assert abs(np.median(nn[right]) / 12.0 - 1) < 0.15
    dens_left = left.sum() / (DISK & (xx < 118)).sum()
    dens_right = right.sum() / (DISK & (xx > 138)).sum()
    assert 2.8 < dens_left / dens_right < 5.0          # ~ (12 / 6)^2 = 4


def two_colour_scene():
    img = np.zeros((H, W, 3), np.uint8)
    img[:, :128] = (220, 40, 40)
    img[:, 128:] = (40, 60, 220)
    horizontal = [line_stroke((90 + (k % 3) * 8, 100 + (k // 3) * 8), 0.0, 6) for k in range(6)]
    vertical = [line_stroke((160 + (k % 3) * 8, 100 + (k // 3) * 8), np.pi / 2, 6)
                for k in range(6)]
    return Reference.from_array(img), horizontal + vertical


def test_each_output_copies_the_exemplar_stroke_drawn_on_its_colour():
    ref, ex = two_colour_scene()
    res = synthesize_detailed(ex, ref, DISK, radius=SPACING, existing=ex)
    on_red = res.centroids[:, 0] < 128
    correct = np.where(on_red, res.source < 6, res.source >= 6)
    assert correct.mean() > 0.97
    # the rebuilt strokes show it: horizontal on red, vertical on blue
    angles = np.array([s.angle for s in res.strokes])
    assert np.median(angle_error(angles[on_red], 0.0)) < 0.05
    assert np.median(angle_error(angles[~on_red], np.pi / 2)) < 0.05


def test_without_the_image_term_the_image_driven_choice_is_lost():
    ref, ex = two_colour_scene()
    res = synthesize_detailed(ex, ref, DISK, radius=SPACING, existing=ex, use_image=False)
    on_red = res.centroids[:, 0] < 128
    correct = np.where(on_red, res.source < 6, res.source >= 6)
    assert 0.3 < correct.mean() < 0.7               # chance, not colour


def test_without_the_correction_term_strokes_clutter_and_leave_voids():
    ex = hatch_exemplar()
    ex_c, _ = stroke_summaries(ex)
    full, ablated = [], []
    for seed in range(3):
        for keep, out in ((True, full), (False, ablated)):
            # the paper's ablation, on its fill spaced alike in every direction
            res = synthesize_detailed(ex, WHITE, DISK, radius=SPACING, existing=ex, seed=seed,
                                      use_correction=keep, stretch_along=False)
            nn = nearest_spacing(res.centroids, ex_c)
            out.append((np.mean(nn < 0.75 * SPACING),
                        coverage(DISK, np.concatenate([res.centroids, ex_c]), 0.75 * SPACING)))
    full, ablated = np.mean(full, axis=0), np.mean(ablated, axis=0)
    assert ablated[0] > full[0] + 0.05            # more strokes crowd closer than 3/4 R
    assert ablated[1] < full[1] - 0.03            # and more of the region is left bare


def test_real_photograph_dark_and_light_areas_get_their_own_strokes():
    """Coffee photo: short dashes drawn on the dark coffee, long strokes on the pale saucer."""
    ref = Reference.from_file(DATA / "coffee.png")
    lightness = ref.lab[..., 0] * 10
    region = np.zeros(ref.shape, bool)
    region[20:220, 40:320] = True
    dark_px = np.argwhere((lightness < 35) & region)
    light_px = np.argwhere((lightness > 75) & region)
    rng = np.random.default_rng(4)
    dark = [line_stroke(dark_px[i][::-1] + 0.5, 0.0, 4, 3)
            for i in rng.choice(len(dark_px), 6, replace=False)]
    light = [line_stroke(light_px[i][::-1] + 0.5, 1.2, 12, 6)
             for i in rng.choice(len(light_px), 6, replace=False)]
    ex = dark + light
    res = synthesize_detailed(ex, ref, region, radius=9.0, existing=ex)
    l_out = sample_nearest(lightness, res.centroids)
    from_dark = res.source < 6
    assert np.mean(from_dark[l_out < 30]) > 0.9
    assert np.mean(~from_dark[l_out > 80]) > 0.9
    blind = synthesize_detailed(ex, ref, region, radius=9.0, existing=ex, use_image=False)
    l_blind = sample_nearest(lightness, blind.centroids)
    # blind, the copies still cluster round the exemplar strokes they start from (0.72-0.83
    # of the dark area's from the dashes over six seeds, 0.98-1.00 guided)
    assert np.mean((blind.source < 6)[l_blind < 30]) < min(0.85, np.mean(from_dark[l_out < 30])
                                                           - 0.1)


def test_existing_strokes_are_fixed_their_area_is_not_refilled():
    ex = hatch_exemplar()
    # the artist already hatched the left part of the disk densely
    existing = ex + [line_stroke((x, y), np.pi / 4, 14)
                     for x in np.arange(35, 110, SPACING) for y in np.arange(40, 220, 16)]
    ex_c, _ = stroke_summaries(existing)
    res = synthesize_detailed(ex, WHITE, DISK, radius=SPACING, existing=existing)
    d = np.linalg.norm(res.centroids[:, None] - ex_c[None], axis=2).min(axis=1)
    assert np.mean(d < 0.5 * SPACING) < 0.01
    assert np.mean(res.centroids[:, 0] < 100) < 0.05
    # nothing of the input comes back in the output
    assert not any(s is e for s in res.strokes for e in existing)


def test_every_per_point_attribute_comes_from_the_copied_stroke():
    ex = [s.replace(extra={"pressure": np.linspace(0.2, 1, len(s))}, meta={"material": k})
          for k, s in enumerate(hatch_exemplar())]
    res = synthesize_detailed(ex, WHITE, DISK, radius=SPACING, existing=ex, iterations=4)
    for s, i in zip(res.strokes, res.source):
        src = ex[i]
        for name in ("times", "radius", "opacity", "color"):
            np.testing.assert_array_equal(getattr(s, name), getattr(src, name))
        np.testing.assert_array_equal(s.extra["pressure"], src.extra["pressure"])
        assert s.meta == {"material": int(i)}
        # same shape: point-to-point distances unchanged
        np.testing.assert_allclose(np.linalg.norm(np.diff(s.points, axis=0), axis=1),
                                   np.linalg.norm(np.diff(src.points, axis=0), axis=1))


def test_same_seed_same_strokes_other_seed_other_strokes():
    ex = hatch_exemplar()
    a = synthesize(ex, WHITE, DISK, radius=SPACING, existing=ex, seed=7)
    b = synthesize(ex, WHITE, DISK, radius=SPACING, existing=ex, seed=7)
    c = synthesize(ex, WHITE, DISK, radius=SPACING, existing=ex, seed=8)
    assert len(a) == len(b)
    for s, t in zip(a, b):
        np.testing.assert_array_equal(s.points, t.points)
    assert len(a) != len(c) or any(not np.allclose(s.points, t.points) for s, t in zip(a, c))


def test_strokes_partly_or_wholly_off_the_image_are_handled():
    ex = hatch_row((-3, 20), np.pi / 4, 6, SPACING, 30)      # long strokes poking out left
    ex.append(line_stroke((-40, -40), np.pi / 4, 14))        # one entirely off the image
    region = np.zeros((H, W), bool)
    region[:80, :80] = True
    res = synthesize_detailed(ex, WHITE, region, radius=SPACING, existing=ex)
    assert len(res.strokes) > 20
    assert centroids_inside(region, res.centroids).all()
    # points may reach off the image; they are rebuilt whole, not clipped
    assert all(len(s) == len(ex[i]) for s, i in zip(res.strokes, res.source))


def test_an_exemplar_of_one_stroke_still_fills():
    one = [line_stroke((128, 128), 0.3, 10)]
    res = synthesize_detailed(one, WHITE, DISK, radius=SPACING, existing=one)
    assert len(res.strokes) > 150 and (res.source == 0).all()
    # one stroke shows no spacing in line: its length and half a spacing along it
    assert res.stretch.along == pytest.approx(10 + 0.5 * SPACING, rel=0.02)


def test_the_covered_area_is_the_region_near_existing_strokes():
    from core.region import COVERED_FRACTION, covered_area
    h, w, spacing = 90, 120, 6.0
    region = disk((h, w), (60, 45), 40)
    strokes = [line_stroke((50, 40), 0.7, 20), line_stroke((70, 50), -0.3, 20),
               line_stroke((118, 10), 1.2, 40),               # partly off the image
               line_stroke((500, 500), 0.0, 10)]              # far away: covers nothing
    covered = covered_area(strokes, region, spacing)
    np.testing.assert_array_equal(covered, covered_area(strokes[:3], region, spacing))
    strokes = strokes[:3]
    # distance of every pixel to the nearest segment of any stroke
    yy, xx = np.mgrid[0:h, 0:w]
    pix = np.stack([xx.ravel(), yy.ravel()], axis=1).astype(float)
    nearest = np.full(len(pix), np.inf)
    for st in strokes:
        for a, b in zip(st.points[:-1], st.points[1:]):
            t = np.clip(((pix - a) @ (b - a)) / ((b - a) @ (b - a)), 0, 1)
            nearest = np.minimum(nearest, np.hypot(*(pix - a - t[:, None] * (b - a)).T))
    nearest = nearest.reshape(h, w)
    reach = COVERED_FRACTION * spacing
    assert not (covered & ~region).any()
    assert covered.any()
    assert not (covered & (nearest > reach + 1.0)).any()       # rasterised: within a pixel
    assert (covered | ~region | (nearest > reach - 1.0)).all()
    assert not covered_area([line_stroke((500, 500), 0.0, 10)], region, spacing).any()


def test_fully_covered_region_gives_no_strokes():
    region = disk((H, W), (128, 128), 6)
    blob = [line_stroke((128, 128 + dy), 0.0, 14) for dy in (-4, 0, 4)]
    assert synthesize(blob, WHITE, region, radius=SPACING, existing=blob) == []


def test_energies_and_timings_are_reported():
    ex = hatch_exemplar()
    res = synthesize_detailed(ex, WHITE, DISK, radius=SPACING, existing=ex, iterations=5)
    assert len(res.energy) == 5                               # one record per iteration
    assert res.energy[-1]["neighbourhood"] < res.energy[0]["neighbourhood"]
    assert set(res.timings) >= {"placement", "neighbourhoods", "matching", "correction",
                                "update", "rebuild", "total"}


@pytest.mark.parametrize("kwargs, message", [
    (dict(exemplar=[]), "exemplar is empty"),
    (dict(exemplar=[np.zeros((3, 2))]), "not a core.Stroke"),
    (dict(region=np.ones((10, 10), bool)), "shape"),
    (dict(region=np.zeros((H, W), bool)), "no pixels"),
    (dict(radius=0.0), "positive"),
    (dict(radius=-3.0), "positive"),
    (dict(radius=np.zeros((H, W))), "positive"),
    (dict(radius=np.full((H, W), np.nan)), "NaN"),
    (dict(radius=np.ones((3, 3))), "shape"),
    (dict(orientation=np.zeros((5, 5))), "shape"),
    (dict(orientation=float("inf")), "finite"),
    (dict(iterations=-1), "non-negative"),
    (dict(reference=np.zeros((H, W, 3))), "core.Reference"),
])
def test_bad_input_raises_a_value_error_that_says_what_is_wrong(kwargs, message):
    args = dict(exemplar=hatch_exemplar(), reference=WHITE, region=DISK, radius=SPACING)
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        synthesize(args.pop("exemplar"), args.pop("reference"), args.pop("region"), **args)


def test_a_stroke_with_no_points_or_nan_is_refused_before_synthesis():
    with pytest.raises(ValueError, match="at least one point"):
        Stroke(np.zeros((0, 2)))
    with pytest.raises(ValueError, match="NaN"):
        Stroke([[1.0, np.nan]])


def test_a_large_fill_solved_in_bands_gives_the_fill_of_the_darts_order(monkeypatch):
    """The banded order (core.synthesis_steps.SOLVE_IN_BANDS_STROKES) changes only the
    rounding of sums taken in index order: the same matches, the same strokes in the same
    order, positions within 1e-9 px, starting strokes still first and anchored."""
    import core.synthesis_steps
    from core.synthesis import StartingStrokes

    ex = hatch_exemplar()
    start = np.array([[128.0, 128.0], [150.0, 110.0]])
    kwargs = dict(radius=SPACING, existing=ex, seed=4,
                  start=StartingStrokes(start, np.array([0, 5]), 10.0))
    darts = synthesize_detailed(ex, WHITE, DISK, **kwargs)
    monkeypatch.setattr(core.synthesis_steps, "SOLVE_IN_BANDS_STROKES", 50)
    order = core.synthesis_steps.solving_order(darts.centroids, 2, SPACING)
    assert order is not None and not np.array_equal(order, np.arange(len(order)))
    assert np.array_equal(order[:2], [0, 1])
    bands = synthesize_detailed(ex, WHITE, DISK, **kwargs)
    np.testing.assert_array_equal(bands.source, darts.source)
    np.testing.assert_allclose(bands.centroids, darts.centroids, rtol=0, atol=1e-9)
    np.testing.assert_allclose(bands.rotation, darts.rotation, rtol=0, atol=1e-12)
    assert [s.points.tolist() for s in bands.strokes[:2]] == \
        [s.points.tolist() for s in darts.strokes[:2]]


@pytest.mark.parametrize("use_correction", [True, False])
def test_work_shared_between_the_two_cores_gives_the_same_fill(monkeypatch, use_correction):
    """From SOLVE_IN_BANDS_STROKES on the calling thread makes a share of the neighbourhood
    pairs (core.synthesis_steps.SHARED_PAIRS_SHARE), and from SHARED_MATCHING_STROKES on
    the second core takes a share of the matching between labelling and summing the
    correction term's cells: the fill is bitwise the one made without either."""
    import core.synthesis_steps

    ex = hatch_exemplar()
    kwargs = dict(radius=SPACING, existing=ex, seed=5, use_correction=use_correction)
    monkeypatch.setattr(core.synthesis_steps, "SOLVE_IN_BANDS_STROKES", 50)
    pairs_only = synthesize_detailed(ex, WHITE, DISK, **kwargs)
    monkeypatch.setattr(core.synthesis_steps, "SHARED_MATCHING_STROKES", 50)
    shared = synthesize_detailed(ex, WHITE, DISK, **kwargs)
    monkeypatch.setattr(core.synthesis_steps, "SHARED_PAIRS_SHARE", 0.0)
    matching_only = synthesize_detailed(ex, WHITE, DISK, **kwargs)
    monkeypatch.setattr(core.synthesis_steps, "SHARED_MATCHING_STROKES", 10 ** 9)
    neither = synthesize_detailed(ex, WHITE, DISK, **kwargs)
    assert len(pairs_only.strokes) > 120
    for other in (pairs_only, shared, matching_only):
        np.testing.assert_array_equal(other.source, neither.source)
        np.testing.assert_array_equal(other.centroids, neither.centroids)
