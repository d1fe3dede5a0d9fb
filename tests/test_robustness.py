"""Regression tests: what an artist or a script does cannot crash, hang or exhaust memory
in core.  Each test is the smallest input found to do one of those before it was fixed."""

import tracemalloc

import numpy as np
import pytest

import core.session
from core import Autocompleter, FillParams, Reference, Stroke, synthesize
from core.inference import radius_map
from core.limits import MAX_STROKES, MIN_SPACING
from core.poisson import poisson_disk
from core.reference import clamp_to_image
from core.synthesis import estimated_strokes, synthesize_detailed
from tests.robust_checks import centroids_in, covered_depth, is_sentence
from fixtures.scenes import hatch_row

GREY = Reference.from_array(np.full((256, 256, 3), 200, np.uint8))
SMALL_GREY = Reference.from_array(np.full((96, 96, 3), 200, np.uint8))
RAMP = Reference.from_array(np.tile(np.linspace(0, 255, 256).astype(np.uint8), (256, 1)))
EVERYWHERE = np.ones((256, 256), bool)
DASH = Stroke([[60.0, 60.0], [64.0, 68.0]])


def refused(call, *words):
    """The ValueError ``call`` raises, checked to be a sentence containing ``words``."""
    with pytest.raises(ValueError) as info:
        call()
    message = str(info.value)
    assert is_sentence(message), message
    for word in words:
        assert word in message, message
    return message


def two_dash_session(ref=GREY):
    ac = Autocompleter(ref)
    ac.add_stroke(DASH)
    assert ac.add_stroke(Stroke(DASH.points + [6.0, 0.0])) is not None
    return ac


# ---- 1. an automatic step never raises, and add_stroke is atomic ----------------------------
def test_a_density_model_negative_over_the_image_falls_back_to_the_typical_spacing():
    ac = Autocompleter(RAMP)
    sug = None
    for x in [200, 203, 207, 212, 218, 225]:
        sug = ac.add_stroke(Stroke([[x, 123.0], [x, 133.0]]))      # the 6th fits a model
    assert sug is not None and sug.params.uniform
    assert sug.params.spacing == pytest.approx(4.5)               # the median gap
    # the fallback is said: by inference's own choice (the fit does not hold over the
    # image) or by the safety net that catches a model giving no usable spacing
    assert sug.density.model == "uniform" and sug.density.reason
    assert len(ac.history) == 6


def test_add_stroke_is_atomic_when_anything_raises(monkeypatch):
    ac = two_dash_session()
    history, flags, pending = list(ac.history), list(ac.autocompleted), ac.suggestion

    def out_of_memory(*args, **kwargs):
        raise MemoryError("simulated")

    monkeypatch.setattr(core.session, "synthesize_detailed", out_of_memory)
    with pytest.raises(MemoryError):
        ac.add_stroke(Stroke(DASH.points + [12.0, 0.0]))
    assert ac.history == history and ac.autocompleted == flags
    assert ac.suggestion is pending
    # a refused stroke changes nothing either
    refused(lambda: ac.add_stroke(Stroke([[0.0, 0.0], [1e6, 0.0]])), "reference sides")
    assert ac.history == history and ac.suggestion is pending


def test_suggest_keeps_the_pending_suggestion_when_it_raises(monkeypatch):
    ac = two_dash_session()
    pending = ac.suggestion
    monkeypatch.setattr(core.session, "synthesize_detailed",
                        lambda *a, **k: (_ for _ in ()).throw(KeyboardInterrupt()))
    with pytest.raises(KeyboardInterrupt):
        ac.suggest()
    assert ac.suggestion is pending


# ---- 2. the same stroke drawn twice ----------------------------------------------------------
@pytest.mark.parametrize("ref, offset", [(SMALL_GREY, 0.0), (SMALL_GREY, 1e-9),
                                         (GREY, 0.05)])
def test_the_same_stroke_drawn_twice_asks_for_no_micro_spacing(ref, offset):
    ac = Autocompleter(ref)
    ac.add_stroke(DASH)
    tracemalloc.start()
    try:
        sug = ac.add_stroke(Stroke(DASH.points + [offset, 0.0]))
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert sug is not None and sug.params.spacing >= MIN_SPACING
    assert len(sug) <= MAX_STROKES
    assert any("outside" in note and "spacing" in note for note in sug.notes)
    assert peak < 1.5e9                          # the fill is bounded, not the image


# ---- 3. tiny spacings are refused before they are paid ---------------------------------------
def test_tiny_spacings_are_refused_with_the_number_and_what_to_do():
    ac = two_dash_session()
    refused(lambda: ac.regenerate(spacing=0.05), "at least 1 px")
    # dashes at 1 px keep their length along them (about 5,400 strokes): they fit
    assert len(ac.regenerate(spacing=1.0)) > 3000
    # dots are spaced alike in every direction: 1 px apart is about 51,000 on 256 x 256
    dots = Autocompleter(GREY)
    dots.add_stroke(Stroke([[60.0, 60.0], [60.3, 60.2]]))
    assert dots.add_stroke(Stroke([[66.0, 60.0], [66.3, 60.2]])) is not None
    message = refused(lambda: dots.regenerate(spacing=1.0), "strokes", f"{MAX_STROKES:,}",
                      "raise the spacing")
    assert "51," in message
    refused(lambda: synthesize([DASH], GREY, EVERYWHERE, radius=1e-3), "between 1")
    patchy = np.full((256, 256), 8.0)
    patchy[:4, :4] = 0.01
    refused(lambda: synthesize([DASH], GREY, EVERYWHERE, radius=patchy), "between 1")


def test_the_density_floor_holds_when_four_times_the_typical_spacing_is_below_it():
    field = radius_map(FillParams(1e-9, 1e-12), GREY)
    assert field.min() >= MIN_SPACING             # never a near-zero spacing


def test_poisson_sampling_refuses_a_distance_whose_square_underflows():
    refused(lambda: poisson_disk(EVERYWHERE, 1e-300, np.random.default_rng(0)), "samples")


def test_the_stroke_count_estimate_is_what_the_synthesis_makes():
    region = np.zeros((256, 256), bool)
    region[30:200, 40:220] = True
    res = synthesize_detailed([DASH], GREY, region, radius=5.0)
    assert res.stretch.factor > 2                 # a dash twice the spacing long
    assert len(res.strokes) == pytest.approx(estimated_strokes(region, 5.0, res.stretch),
                                             rel=0.1)
    flat = synthesize_detailed([DASH], GREY, region, radius=5.0, stretch_along=False)
    assert len(flat.strokes) == pytest.approx(estimated_strokes(region, 5.0), rel=0.1)


# ---- 4. errors that were not ValueErrors -----------------------------------------------------
@pytest.mark.parametrize("kwargs, words", [
    (dict(radius=1e-300), ["radius"]),                              # ZeroDivisionError
    (dict(iterations=float("inf")), ["iterations", "integer"]),     # OverflowError
    (dict(iterations=10 ** 20), ["iterations", "at most 100"]),     # ran forever
    (dict(iterations="3"), ["'3'"]),                                 # said "got 3."
    (dict(seed=-1), ["seed", "non-negative"]),                       # numpy's message
    (dict(image_weight=float("nan")), ["image_weight"]),            # image term off
    (dict(image_weight=-1.0), ["image_weight", "zero or more"]),
    (dict(radius=True), ["radius", "real number"]),                 # meant 1 px
    (dict(region=np.full((256, 256), np.nan)), ["NaN"]),             # meant everywhere
])
def test_bad_synthesis_arguments_are_value_errors_with_a_sentence(kwargs, words):
    args = dict(radius=8.0, region=EVERYWHERE)
    args.update(kwargs)
    refused(lambda: synthesize([DASH], GREY, args.pop("region"), **args), *words)


def test_a_drag_far_off_the_canvas_is_clipped_before_it_is_densified():
    ac = two_dash_session()
    pending = ac.suggestion
    refused(lambda: ac.bend_orientation([[-1e12, 0], [1e12, 256]], 5), "reference sides")
    assert ac.suggestion is pending
    tracemalloc.start()
    try:
        long_drag = ac.bend_orientation([[-20000.0, 100.0], [20000.0, 140.0]], 5)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 100e6                     # 40,000 px densified at 0.625 px: 1 GB before
    # only the part within the radius of the canvas matters: the same as that part alone
    ac.suggestion = pending
    d = np.array([40000.0, 40.0])
    a = np.array([-20000.0, 100.0])
    t0, t1 = (-5 - a[0]) / d[0], (261 - a[0]) / d[0]
    clipped = ac.bend_orientation([a + t0 * d, a + t1 * d], 5)
    assert np.allclose(long_drag.orientation, clipped.orientation, atol=1e-9)


# ---- 5. suggestions stay out of the artist's covered area -----------------------------------
def red_disk():
    img = np.full((200, 200, 3), 235, np.uint8)
    yy, xx = np.mgrid[:200, :200]
    img[(xx - 100) ** 2 + (yy - 100) ** 2 < 70 ** 2] = (200, 30, 30)
    return Reference.from_array(img)


@pytest.mark.parametrize("seed", [0, 1])
def test_a_dense_hatch_keeps_its_suggestions_off_the_artists_strokes(seed):
    ref = red_disk()
    ac = Autocompleter(ref, seed=seed)
    sug = None
    for k in range(6):                      # 20 px strokes 2 px apart
        sug = ac.add_stroke(Stroke([[90.0 + 2 * k, 80.0], [90.0 + 2 * k, 100.0]]))
    assert sug is not None and len(sug) > 200
    assert covered_depth(ac.history, sug, ref).min() >= 0
    assert centroids_in(sug.region, sug.strokes).all()


def test_a_two_stroke_session_keeps_its_suggestions_off_the_artists_strokes():
    ref = red_disk()
    for seed in range(3):
        ac = Autocompleter(ref, seed=seed)
        ac.add_stroke(Stroke([[90.0, 80.0], [95.0, 90.0]]))
        sug = ac.add_stroke(Stroke([[97.0, 80.0], [102.0, 90.0]]))
        assert covered_depth(ac.history, sug, ref).min() >= 0


def test_the_em_iterations_never_move_a_stroke_into_the_covered_area():
    ref = red_disk()
    ex = hatch_row((100, 100), np.pi / 3, 6, 6.0, 14)
    region = np.zeros(ref.shape, bool)
    region[40:160, 40:160] = True
    for iterations in (0, 1, 5, 15):
        res = synthesize_detailed(ex, ref, region, radius=6.0, existing=ex,
                                  iterations=iterations)
        assert centroids_in(res.free_region, res.strokes).all(), iterations


def test_a_long_stroke_centred_far_away_still_covers_what_it_crosses():
    region = np.zeros((256, 256), bool)
    region[100:140, 100:140] = True
    # centred at x = 520, off the region's neighbourhood, but crossing the region
    long_stroke = Stroke(np.column_stack([np.linspace(100, 940, 200), np.full(200, 120.0)]))
    res = synthesize_detailed([DASH], GREY, region, radius=4.0, existing=[long_stroke])
    rows = np.array([s.centroid[1] for s in res.strokes])
    assert len(rows) and np.all(np.abs(rows - 120.0) >= 4.0 - 2.5)
    assert not res.free_region[118:122, 100:140].any()


# ---- 6. huge finite coordinates ---------------------------------------------------------------
def test_huge_coordinates_are_refused_with_a_sentence():
    refused(lambda: Stroke([[9.3e18, 5.0], [9.3e18, 9.0]]), "MAX_COORDINATE")
    refused(lambda: Stroke([[1.7e308, 5.0], [1.7e308, 9.0]]), "MAX_COORDINATE")
    ac = two_dash_session()
    refused(lambda: ac.add_stroke(Stroke([[-1e7, 5.0], [1e7, 9.0]])), "reference sides")
    far = Stroke([[30000.0, 5.0], [30001.0, 9.0]])           # 117 sides off a 256 px image
    refused(lambda: synthesize([DASH], GREY, EVERYWHERE, radius=8, existing=[far]),
            "existing stroke")
    refused(lambda: synthesize([far], GREY, EVERYWHERE, radius=8), "exemplar stroke")


def test_clamping_to_the_image_does_not_wrap_around_past_int64():
    rows, cols = clamp_to_image(np.array([[9.3e18, -9.3e18], [-1e300, 1e300]]), (10, 20))
    assert cols.tolist() == [19, 0] and rows.tolist() == [0, 9]


# ---- 7. small validation gaps -------------------------------------------------------------------
def test_small_validation_gaps_are_closed():
    refused(lambda: Autocompleter(GREY, seed=-1), "seed")          # at once, not later
    refused(lambda: Autocompleter(GREY, iterations="3"), "'3'")
    refused(lambda: Stroke(np.array([[1 + 1j, 2.0], [3.0, 4.0]])), "complex")
    refused(lambda: Stroke([["a", "b"]]), "numbers")
    refused(lambda: Reference.from_array(np.full((8, 8, 3), 1.5)), "[0, 1]", "clip")
    clipped = Reference.from_array(np.full((8, 8, 3), 1.5), out_of_range="clip")
    assert float(clipped.rgb.max()) == 1.0
    refused(lambda: FillParams("5"), "spacing", "real number")
    refused(lambda: FillParams(5.0, follow_flow="yes"), "follow_flow")
    ac = two_dash_session()
    pending, seed = ac.suggestion, ac.seed
    refused(lambda: ac.set_region(None), "regenerate")             # kept the old region
    refused(lambda: ac.set_region(np.full(GREY.shape, np.nan)), "NaN")
    refused(lambda: ac.regenerate(spacing="5"), "real number")     # numpy's TypeError
    refused(lambda: ac.regenerate(spacing=6.0, seed=-3), "seed")
    refused(lambda: ac.accept([float("inf")]), "index")            # OverflowError
    refused(lambda: ac.accept([None]), "index")                    # TypeError
    refused(lambda: ac.accept(3), "list of integers")
    refused(lambda: ac.accept([True]), "index")
    refused(lambda: ac.expand_region("x"), "width")
    refused(lambda: ac.bend_orientation([[1 + 2j, 0], [3, 4]], 5), "complex")
    refused(lambda: ac.bend_orientation([[10, 10], [50, 50]], float("nan")), "radius")
    refused(lambda: ac.edit_region([[10, 10], [50, 10], [30, float("inf")]]), "NaN")
    refused(lambda: ac.edit_region([[10, 10], [50, 10], [30, 40]], mode="xor"), "mode")
    refused(lambda: ac.batch_fill([0], EVERYWHERE, {"spacing": 5}), "FillParams")
    assert ac.suggestion is pending and ac.seed == seed and len(ac.history) == 2


def test_a_reference_past_the_size_limit_is_refused_before_analysis():
    refused(lambda: Reference.from_array(np.zeros((1, 20000), np.uint8)), "scale it down")
    big = np.broadcast_to(np.uint8(0), (4097, 4096))       # no memory behind it
    refused(lambda: Reference.from_array(big), "16,777,216")


def test_label_values_past_32_bits_are_refused():
    labels = np.zeros((8, 8), np.int64)
    labels[0, 0] = 2 ** 40
    refused(lambda: Reference.from_array(np.zeros((8, 8), np.uint8), labels), "32 bits")


def test_a_stroke_just_off_the_image_covers_the_pixels_near_it():
    """Found by the fuzzer: a hatch line at y = 42.87 on a 43 px tall image was rounded to
    row 43, off the ink canvas, and suggestions were placed on top of it."""
    ref = Reference.from_array(np.full((43, 64, 3), 200, np.uint8))
    region = np.ones(ref.shape, bool)
    edge = Stroke(np.column_stack([np.linspace(26, 38, 30), np.full(30, 42.87)]))
    res = synthesize_detailed([DASH], ref, region, radius=5.5, existing=[edge])
    assert not res.free_region[39:, 27:38].any()
    assert all(abs(s.centroid[1] - 42.87) >= 5.5 - 2.5 or not 24 < s.centroid[0] < 40
               for s in res.strokes)


def test_a_gesture_with_an_enormous_radius_bends_without_overflow_warnings():
    ac = two_dash_session(SMALL_GREY)
    bent = ac.bend_orientation([[0.0, 0.0], [96.0, 1.2e-126]], 1e300)
    assert np.all(np.isfinite(bent.orientation))


def test_a_stroke_on_the_images_corner_covers_the_pixels_near_it():
    """Found by the fuzzer: a dash at (64, 43), the corner of a 64 x 43 image, lay outside
    the image-clipped box the covering strokes were picked from."""
    ref = Reference.from_array(np.full((43, 64, 3), 200, np.uint8))
    ac = Autocompleter(ref)
    ac.add_stroke(Stroke([[63.5, 43.0], [64.5, 43.0]]))
    sug = ac.batch_fill([0], np.ones(ref.shape, bool), FillParams(10.0))
    assert len(sug) and covered_depth(ac.history, sug, ref).min() >= 0
