"""Carrying one frame's fill along a moving shot, measured on real photographs: strokes
persist, stay inside the subject, keep their spacing, and the region does not drift.

Each motion's 48-frame carry runs once per module (seconds each); the tests read its
measures.
"""

import numpy as np
import pytest

from core import FillParams
from core.animation import (CarryCancelled, CarrySettings, Style, carry_chunk,
                            carry_to_frames, iter_carry, parse_boil)
from core.band_region import refine_in_band
from core.flow import dilate, erode
from core.sequence import ReferenceCache, reference_from_pixels
from fixtures.sequences import MOTIONS, hatch_style, iou, measure_carry, moving_sequence

SHOTS = {}


def carried(motion: str, boil: str = "hold"):
    """(sequence, style, results, measures) of a 48-frame carry, computed once."""
    key = (motion, boil)
    if key not in SHOTS:
        seq = moving_sequence(motion)
        style = hatch_style(seq)
        results = carry_to_frames(style, seq.frame, seq.numbers, boil=boil)
        SHOTS[key] = (seq, style, results, measure_carry(seq, results, style))
    return SHOTS[key]


@pytest.mark.parametrize("motion", MOTIONS)
def test_held_strokes_follow_the_subject(motion):
    seq, style, results, measures = carried(motion)
    assert [r.frame for r in results] == seq.numbers
    persistence = [m["persistence"] for m in measures[1:]]
    assert min(persistence) >= 0.9, persistence
    # the same strokes, by id, on consecutive frames
    assert np.median([m["reused"] for m in measures[1:]]) >= 0.9


@pytest.mark.parametrize("motion", MOTIONS)
def test_every_carried_frame_keeps_the_single_frame_quality(motion):
    """Inside the region >= 0.98, spacing within 10%, no hole 1.3 x the source's.

    The spacing is the median nearest-neighbour distance over the hatch's spacing,
    measured in the metric the fill is spaced in (its strokes are 1.75 spacings long, so
    2.25 spacings apart along their axis: core.anisotropy).  A single-frame fill of this
    region varies with the seed, 0.91-0.99 with the exemplar's own row counted, 0.85-0.92
    without: the source fill is one of those.  A carried frame may sit anywhere from the
    source fill's spacing to the exemplar's, with 10% either way (a zoom's new strokes
    are a fill without the exemplar's row)."""
    seq, style, results, measures = carried(motion)
    source = measures[0]
    low, high = min(source["spacing"], 1.0) - 0.1, max(source["spacing"], 1.0) + 0.1
    for m in measures[1:]:
        assert m["inside"] >= 0.98, m
        assert low <= m["spacing"] <= high, (m, source)
        assert m["hole"] <= 1.3 * source["hole"], (m, source)


@pytest.mark.parametrize("motion", MOTIONS)
def test_the_region_follows_the_subject_without_drifting(motion):
    seq, style, results, measures = carried(motion)
    assert measures[0]["iou"] == 1.0                  # the artist's region: the exact mask
    assert measures[-1]["iou"] >= measures[0]["iou"] - 0.03
    assert min(m["iou"] for m in measures) >= 0.95


@pytest.mark.parametrize("motion", ["object", "pan"])
def test_the_region_model_snaps_a_misplaced_outline_to_the_subject(motion):
    """An outline carried 2 px off (inside a 3.5 px band) is pulled back onto the
    subject's edge, and the band bounds what the image may change."""
    seq = moving_sequence(motion)
    frame = 20
    truth = seq.mask(frame)
    rgb = reference_from_pixels(seq.frame(frame)).rgb
    for dx in (2, -2):
        carried = np.roll(truth, dx, axis=1)
        refined = refine_in_band(rgb, carried, 3.5)
        assert iou(carried, truth) < 0.97
        assert iou(refined, truth) >= 0.99, (dx, iou(refined, truth))
        assert not (refined & ~dilate(carried, 3.5)).any()
        assert refined[erode(carried, 3.5)].all()


def test_the_region_model_leaves_a_region_without_an_inside_as_it_is():
    rgb = np.full((64, 64, 3), 0.5, np.float32)
    thin = np.zeros((64, 64), bool)
    thin[30:33, 10:50] = True                       # 3 px thick: no inside deeper than 3.5
    assert np.array_equal(refine_in_band(rgb, thin, 3.5), thin)
    with pytest.raises(ValueError, match="band"):
        refine_in_band(rgb, thin, 0.0)


def test_the_hatching_turns_with_a_turning_subject():
    seq, style, results, _ = carried("rotate")
    first = np.median([s.angle for s in results[0].strokes])
    last = np.median([s.angle for s in results[-1].strokes])
    turned = np.degrees(np.mod(last - first + np.pi, 2 * np.pi) - np.pi)
    assert abs(turned - 0.5 * 47) < 2.0               # the photo turns half a degree a frame


def test_a_zoom_adds_strokes_and_keeps_the_density():
    seq, style, results, measures = carried("zoom")
    area = [r.region.sum() for r in results]
    counts = [m["strokes"] for m in measures]
    assert area[-1] > 1.6 * area[0]                   # 1.3 x zoom: 1.69 x the area
    assert counts[-1] / counts[0] == pytest.approx(area[-1] / area[0], rel=0.1)


def test_re_drawing_every_frame_reuses_no_stroke():
    seq, style, results, measures = carried("object", "every frame")
    held = carried("object")[3]
    assert all(m["reused"] == 0.0 for m in measures[1:])
    assert all(r.redrawn for r in results)
    # near a stroke of the previous frame only by chance, far less often than when held
    assert np.median([m["persistence"] for m in measures[1:]]) < \
        np.median([m["persistence"] for m in held[1:]]) - 0.2
    # each a fresh single-frame fill: its spacing varies with the seed as the source's does
    # (0.85-0.92 of the exemplar's in the fill's metric, without the exemplar's own row)
    for m in measures[1:]:
        assert m["inside"] >= 0.98 and abs(m["spacing"] - 1) <= 0.2


def test_on_twos_a_drawing_holds_for_two_frames():
    seq, style, _, _ = carried("object")
    results = carry_to_frames(style, seq.frame, range(1, 10), boil="on twos")
    measures = measure_carry(seq, results, style)
    assert [r.redrawn for r in results] == [True, False, True, False, True, False, True,
                                            False, True]
    for r, m in zip(results[1:], measures[1:]):
        assert (m["reused"] == 0.0) if r.redrawn else (m["reused"] >= 0.9)


def cutout_shot(poses: int):
    """The cut-out crossing a 256 px picture in ``poses`` frames, and a hatch's style on
    its first frame."""
    from fixtures.scenes import hatch_row
    seq = moving_sequence("object", n_frames=poses, size=256)
    mask = seq.mask(1)
    ys, xs = np.nonzero(mask)
    hatch = hatch_row((xs.mean() - 12, ys.mean() - 8), 0.7, 6, 6.0, 10)
    return seq, Style.from_fill(1, hatch, reference_from_pixels(seq.frame(1)), mask,
                                FillParams(6.0))


def test_a_fast_subject_shortens_the_chains_steps_and_is_followed():
    # the cut-out crosses the picture in 12 frames: 8 px a frame, 32 px a four-frame step,
    # beyond what one optical flow finds reliably (the region fell to IoU 0.63)
    seq, style = cutout_shot(12)
    results = carry_to_frames(style, seq.frame, range(2, 13))
    ious = [iou(r.region, seq.mask(r.frame)) for r in results]
    assert min(ious) >= 0.95, ious
    # and a chunk far from the source walks the same chain: the same strokes
    chunk = carry_chunk(style, seq.frame, 10, 12)
    for r in chunk:
        np.testing.assert_array_equal(r.ids, results[r.frame - 2].ids)


def test_a_fast_subject_on_twos_is_followed_across_its_held_plates():
    # 12 px a pose, each plate held two frames: a held plate measures no motion, and the
    # step after it took four frames, two poses at once (IoU 0.40)
    seq, style = cutout_shot(6)
    pose = lambda frame: (frame + 1) // 2              # noqa: E731  1 1 2 2 3 3 ...
    results = carry_to_frames(style, lambda frame: seq.frame(pose(frame)), range(2, 12))
    ious = [iou(r.region, seq.mask(pose(r.frame))) for r in results]
    assert min(ious) >= 0.9, ious


def test_a_chunk_gives_the_strokes_of_the_whole_run():
    seq, style, results, _ = carried("object")
    chunk = carry_chunk(style, seq.frame, 21, 27)
    assert [r.frame for r in chunk] == list(range(21, 28))
    for r in chunk:
        whole = results[r.frame - 1]
        np.testing.assert_array_equal(r.ids, whole.ids)
        np.testing.assert_array_equal(r.region, whole.region)
        assert len(r.strokes) == len(whole.strokes)
        for a, b in zip(r.strokes, whole.strokes):
            np.testing.assert_array_equal(a.points, b.points)


def test_frames_before_the_source_are_carried_backwards():
    seq, style, _, _ = carried("object")
    # the artist's region on frame 12 as the source (with no fill yet), back to frame 1
    src = 12
    back_style = Style(src, style.exemplar, style.params, seq.mask(src), [], [])
    results = carry_to_frames(back_style, seq.frame, range(1, src + 1))
    assert [r.frame for r in results] == [src] + list(range(src - 1, 0, -1))
    m = measure_carry(seq, results[1:], back_style)
    assert m[-1]["iou"] >= 0.95 and all(x["inside"] >= 0.98 for x in m)


def test_cancel_between_frames_keeps_the_finished_ones():
    seq = moving_sequence("pan", n_frames=8, size=160)
    style = hatch_style(seq, spacing=6.0)
    seen, finished = [], []
    stop = {"now": False}

    def progress(frame, done, total):
        seen.append((frame, done, total))
        stop["now"] = done == 3

    with pytest.raises(CarryCancelled):
        for result in iter_carry(style, seq.frame, seq.numbers[1:], cancel=lambda: stop["now"],
                                 progress=progress):
            finished.append(result.frame)
    assert finished == [2, 3, 4] and seen == [(2, 1, 7), (3, 2, 7), (4, 3, 7)]


def test_cancel_is_checked_between_em_iterations():
    seq = moving_sequence("pan", n_frames=3, size=160)
    style = hatch_style(seq, spacing=6.0)
    checks = []

    def cancel():
        checks.append(1)
        return len(checks) > 3                        # past the frame check, inside the EM

    with pytest.raises(CarryCancelled):
        carry_to_frames(style, seq.frame, [2], cancel=cancel)
    assert len(checks) == 4


def test_a_reference_cache_can_be_shared_and_bounds_memory():
    seq = moving_sequence("pan", n_frames=10, size=160)
    style = hatch_style(seq, spacing=6.0)
    cache = ReferenceCache(seq.frame, budget_bytes=8 * 2**20)
    out = carry_to_frames(style, cache, [10])
    assert [r.frame for r in out] == [10] and out[0].strokes
    assert cache.nbytes <= 8 * 2**20 + cache.get(10).rgb.nbytes * 8


def test_boil_settings_are_read_and_checked():
    assert parse_boil("hold") == 0 and parse_boil("every frame") == 1
    assert parse_boil("every 3") == 3 and parse_boil("on twos") == 2 and parse_boil(4) == 4
    for bad in ("sometimes", "every 0", -1):
        with pytest.raises(ValueError, match="boil"):
            parse_boil(bad)
    with pytest.raises(ValueError, match="stride"):
        CarrySettings(stride=0)


def test_a_bad_style_is_refused_with_a_reason():
    seq = moving_sequence("pan", n_frames=2, size=96)
    style = hatch_style(seq, spacing=6.0)
    with pytest.raises(ValueError, match="sources"):
        Style(1, style.exemplar, style.params, style.region, style.strokes, [0])
    with pytest.raises(ValueError, match="non-empty"):
        Style(1, style.exemplar, style.params, np.zeros((96, 96), bool), [], [])
    with pytest.raises(ValueError, match="exemplar"):
        Style(1, [], FillParams(6.0), style.region, [], [])
    wrong = Style(1, style.exemplar, style.params, np.ones((50, 50), bool), [], [])
    with pytest.raises(ValueError, match="must match"):
        carry_to_frames(wrong, seq.frame, [2])


def test_a_still_reference_holds_the_fill_still_however_far_the_frame():
    """The same picture on every frame: nothing moved, so frame 101 holds frame 2's
    strokes exactly, and one analysed reference serves every frame (a still's carry
    analysed the picture again for each)."""
    from core import Autocompleter, Reference
    from core.sequence import ReferenceCache
    from fixtures.scenes import hatch_row, regions_scene

    img = regions_scene()[0]
    ac = Autocompleter(Reference.from_array(img))
    for stroke in hatch_row((80, 85), np.pi / 4, 6, 6.0, 10):
        sug = ac.add_stroke(stroke)
    style = Style.from_suggestion(sug, ac.history, 1)
    cache = ReferenceCache(lambda frame: img)
    assert cache(3) is cache(40)
    near, far = carry_to_frames(style, cache, [2, 101])
    assert len(near.strokes) == len(far.strokes) > 50
    np.testing.assert_array_equal(np.concatenate([s.points for s in near.strokes]),
                                  np.concatenate([s.points for s in far.strokes]))
    np.testing.assert_array_equal(near.ids, far.ids)
