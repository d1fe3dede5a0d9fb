"""Exemplar grouping: shape by Frechet distance, colour spread, label agreement."""

import numpy as np
import pytest

from core import Reference, Stroke
from core.grouping import (MAX_EXEMPLAR, SHAPE_THRESHOLD, frechet_distances, group_exemplar,
                           normalised_shape)
from fixtures.scenes import hatch_row, line_stroke, regions_scene


def shape_distance(a: Stroke, b: Stroke) -> float:
    pa, la = normalised_shape(a)
    pb, lb = normalised_shape(b)
    return float(frechet_distances(pa, pb[None])[0] / max(la, lb))


def wobbly(centre, angle, length, rng, bend=0.0, n=10):
    t = np.linspace(-0.5, 0.5, n)
    pts = np.column_stack([t * length, bend * length * (t ** 2 - 1 / 12)])
    pts += rng.normal(0, 0.02 * length, pts.shape)
    c, s = np.cos(angle), np.sin(angle)
    return Stroke(pts @ np.array([[c, s], [-s, c]]) + centre)


def test_frechet_matches_a_brute_force_definition():
    a = np.array([[0.0, 0], [1, 0], [2, 0]])
    b = np.array([[[0.0, 1], [1, 1], [2, 1]], [[0.0, 0], [2, 0], [2, 3]]])
    np.testing.assert_allclose(frechet_distances(a, b), [1.0, 3.0])


def test_shape_threshold_separates_repeats_from_other_shapes():
    """The experiment behind SHAPE_THRESHOLD."""
    rng = np.random.default_rng(0)
    base = 20.0
    repeats = [wobbly((50, 50), rng.uniform(-3, 3), base * rng.uniform(0.75, 1.25), rng,
                      bend=rng.uniform(-0.15, 0.15)) for _ in range(40)]
    same = [shape_distance(repeats[0], r) for r in repeats[1:]]
    ref = wobbly((50, 50), 0.0, base, rng)
    different = [
        shape_distance(ref, Stroke([[50.0, 50.0]])),                         # dot
        shape_distance(ref, wobbly((50, 50), 0.0, 2 * base, rng)),           # twice as long
        shape_distance(ref, wobbly((50, 50), 0.0, 0.45 * base, rng)),        # much shorter
        shape_distance(ref, wobbly((50, 50), 0.0, base, rng, bend=1.6)),     # a hook
    ]
    assert max(same) < 0.15 < SHAPE_THRESHOLD < 0.25 < min(different)
    # drawing direction and position do not matter
    flipped = ref.replace(points=ref.points[::-1] + 100)
    assert shape_distance(ref, flipped) < 0.05


def test_hatching_after_stippling_groups_exactly_the_hatches():
    img, disk, square = regions_scene()
    ref = Reference.from_array(img)
    stipples = [Stroke([[165.0 + 6 * k, 110.0], [165.5 + 6 * k, 110.5]]) for k in range(6)]
    hatches = hatch_row((80, 85), np.pi / 4, 6, 6.0, 10)
    g = group_exemplar(stipples + hatches, ref)
    assert g.indices == list(range(6, 12))
    assert g.valid and g.colour_shared


def test_a_pens_dots_are_one_shape_and_a_short_dash_is_not_one():
    # a tap records 2-5 samples within a pixel or so; their "direction" is jitter
    img, disk, square = regions_scene()
    ref = Reference.from_array(img)
    rng = np.random.default_rng(1)
    dots = [Stroke(np.array([165.0 + 6 * (k % 4), 100.0 + 6 * (k // 4)])
                   + np.cumsum(rng.normal(0, 0.4, (2 + k % 4, 2)), axis=0))
            for k in range(12)]
    g = group_exemplar(dots, ref)
    assert g.valid and g.indices == list(range(12))
    # a 6 px dash among them is another mark
    dash = Stroke([[190.0, 120.0], [196.0, 120.0]])
    assert group_exemplar(dots + [dash], ref).indices == [12]
    # and small ticks keep their lengths apart: a 3 px tick is not a 6 px one
    short, long = Stroke([[170.0, 130.0], [173.0, 130.0]]), Stroke([[176.0, 130.0],
                                                                    [182.0, 130.0]])
    assert group_exemplar([short, long], ref).indices == [1]


def test_a_colour_change_with_a_label_change_stops_the_walk():
    img, disk, square = regions_scene()
    ref = Reference.from_array(img)
    on_blue = [line_stroke((175 + 6 * k, 120), 0.5, 10) for k in range(4)]
    on_red = [line_stroke((80 + 6 * k, 100), 0.5, 10) for k in range(3)]
    g = group_exemplar(on_blue + on_red, ref)
    assert g.indices == [4, 5, 6]


def test_same_label_different_colour_keeps_walking_on_the_label():
    img = np.zeros((100, 200, 3), np.uint8)
    img[:, :100] = (200, 30, 30)
    img[:, 100:] = (30, 30, 200)
    ref = Reference.from_array(img, labels=np.zeros((100, 200), int))   # one object
    strokes = [line_stroke((40 + 30 * k, 50), 0.3, 10) for k in range(5)]
    g = group_exemplar(strokes, ref)
    assert g.indices == list(range(5)) and g.label_shared and not g.colour_shared


def test_the_walk_stops_at_fifty_and_skips_what_is_not_a_candidate():
    ref = Reference.from_array(np.full((300, 300, 3), 240, np.uint8))
    strokes = [line_stroke((20 + (k % 20) * 12, 20 + (k // 20) * 12), 0.4, 8)
               for k in range(70)]
    g = group_exemplar(strokes, ref)
    assert len(g.indices) == MAX_EXEMPLAR and g.indices[-1] == 69
    manual = [i for i in range(70) if i % 2 == 0 or i == 69]
    g = group_exemplar(strokes, ref, manual)
    assert set(g.indices) <= set(manual)


def test_one_stroke_is_not_an_exemplar_and_bad_calls_are_refused():
    ref = Reference.from_array(np.full((50, 50, 3), 240, np.uint8))
    assert not group_exemplar([line_stroke((20, 20), 0.0, 8)], ref).valid
    with pytest.raises(ValueError, match="no stroke"):
        group_exemplar([], ref)
    with pytest.raises(ValueError, match="newest stroke"):
        group_exemplar([line_stroke((20, 20), 0.0, 8)] * 2, ref, [0])


def test_a_stroke_left_on_another_colour_does_not_join_the_newest_hatch():
    """The artist hatched the grey, left that suggestion, and hatched a green disc: the
    last grey stroke kept the spread of seven strokes under the threshold, and took the
    grey into the disc's region (1,358 strokes instead of ~130)."""
    import cv2

    from core import Autocompleter

    img = np.full((256, 256, 3), 200, np.uint8)
    cv2.circle(img, (200, 200), 45, (40, 200, 40), -1)
    ref = Reference.from_array(img)
    grey = hatch_row((80, 85), np.pi / 4, 6, 6.0, 10)
    disc = hatch_row((190, 195), np.pi / 4, 6, 6.0, 10)
    grouping = group_exemplar(grey + disc, ref)
    assert grouping.indices == list(range(6, 12)) and grouping.colour_shared
    ac = Autocompleter(ref)
    for stroke in grey + disc:
        sug = ac.add_stroke(stroke)
    inside = np.hypot(*(np.mgrid[:256, :256][::-1] - 200.0)) < 46
    assert sug.region[~inside].sum() < 0.01 * sug.region.sum()
    assert 45 < len(sug.strokes) < 80      # 10 px strokes, 13 px apart along them


def test_hatching_two_shapes_in_turn_groups_each_shapes_own_strokes():
    """Disc, square, disc, square...: the newest stroke's repetition is the strokes on its
    shape, the ones on the other shape passed over (the walk stopped at them)."""
    img, disk, square = regions_scene()
    ref = Reference.from_array(img)
    on_disc = hatch_row((80, 85), np.pi / 4, 5, 6.0, 10)
    on_square = hatch_row((175, 100), np.pi / 4, 5, 6.0, 10)
    strokes = [s for pair in zip(on_disc, on_square) for s in pair]
    g = group_exemplar(strokes, ref)
    assert g.indices == [1, 3, 5, 7, 9] and g.colour_shared
    g = group_exemplar(strokes[:-1], ref)
    assert g.indices == [0, 2, 4, 6, 8]
    # a stroke of another shape on the same material still ends the repetition
    dot = Stroke([[100.0, 80.0]])
    g = group_exemplar(on_disc[:3] + [dot] + on_disc[3:], ref)
    assert g.indices == [4, 5]
