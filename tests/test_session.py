"""The autocomplete session: inference end to end, every edit, bad input."""

from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy.spatial import cKDTree

from core import Autocompleter, FillParams, Reference, Stroke
from core.inference import axial_difference
from core.reference import sample_nearest
from core.region import FAR_COLOUR, colour_distance
from core.region_edit import scissors_region
from core.session import srgb_to_linear
from fixtures.scenes import (disk, hatch_row, line_stroke, ramp_scene, regions_scene,
                          sphere_scene)

DATA = Path(__file__).parent / "data"


def iou(a, b):
    return (a & b).sum() / (a | b).sum()


def inside(mask, strokes):
    c = np.array([s.centroid for s in strokes])
    return mask[np.floor(c[:, 1]).astype(int), np.floor(c[:, 0]).astype(int)]


@pytest.fixture()
def scene():
    img, d, sq = regions_scene()
    return Reference.from_array(img), d, sq


def stipple_then_hatch(ac):
    for k in range(6):
        ac.add_stroke(Stroke([[165.0 + 6 * k, 110.0], [165.5 + 6 * k, 110.5]]))
    sug = None
    for s in hatch_row((80, 85), np.pi / 4, 6, 6.0, 10):
        sug = ac.add_stroke(s)
    return sug


def test_hatching_one_region_after_stippling_another(scene):
    ref, d, sq = scene
    ac = Autocompleter(ref)
    sug = stipple_then_hatch(ac)
    assert sug is not None and sug.exemplar == list(range(6, 12))
    assert iou(sug.inferred_region, d) >= 0.85
    assert len(sug.strokes) > 50 and inside(d, sug.strokes).all()
    assert not any(s is h for s in sug.strokes for h in ac.history)
    assert sug.params.spacing == pytest.approx(6.0, rel=0.05)


def test_the_second_stroke_already_suggests_and_a_different_stroke_clears(scene):
    ref, d, _ = scene
    ac = Autocompleter(ref)
    assert ac.add_stroke(line_stroke((80, 90), 0.7, 10)) is None
    assert ac.add_stroke(line_stroke((86, 90), 0.7, 10)) is not None
    # a long curve, nothing like the hatches: no suggestion, and the old one is gone
    curve = Stroke(np.column_stack([np.linspace(60, 120, 30),
                                    100 + 20 * np.sin(np.linspace(0, 3, 30))]))
    assert ac.add_stroke(curve) is None and ac.suggestion is None


def test_a_neighbour_of_similar_colour_with_another_label_is_not_leaked_into():
    img = np.full((200, 300, 3), 90, np.uint8)
    img[40:160, 30:150] = (200, 60, 60)
    img[40:160, 150:270] = (200, 60, 60)          # the same red: another object all the same
    labels = np.zeros((200, 300), np.int32)
    labels[40:160, 30:150] = 1
    labels[40:160, 150:270] = 2
    ref = Reference.from_array(img, labels=labels)
    left = labels == 1
    ac = Autocompleter(ref)
    sug = None
    for s in hatch_row((110, 70), np.pi / 3, 6, 7.0, 12):
        sug = ac.add_stroke(s)
    assert sug.colour_shared and sug.label_shared
    assert iou(sug.inferred_region, left) >= 0.85
    assert (sug.inferred_region & (labels == 2)).sum() < 0.02 * (labels == 2).sum()
    # the same strokes without labels: colour alone takes both halves
    blind = Autocompleter(Reference.from_array(img, labels=np.zeros((200, 300), np.int32)))
    for s in hatch_row((110, 70), np.pi / 3, 6, 7.0, 12):
        out = blind.add_stroke(s)
    assert (out.inferred_region & (labels == 2)).sum() > 0.5 * (labels == 2).sum()


def test_on_a_real_photograph_the_region_is_what_the_strokes_were_drawn_on():
    """Hatching the wooden table of the coffee photo: the region is table, not cup."""
    ref = Reference.from_file(DATA / "coffee.png")
    ac = Autocompleter(ref)
    sug = None
    for s in hatch_row((300, 60), 0.3, 6, 6.0, 10):
        sug = ac.add_stroke(s)
    assert sug is not None
    region = sug.inferred_region
    assert 0.05 < region.mean() < 0.6
    ex = [ac.history[i] for i in sug.exemplar]
    colours = ref.patch_mean_lab(np.array([e.centroid for e in ex]), 6.0) * 10
    near = colour_distance(ref.lab[region] * 10, colours) < FAR_COLOUR
    assert near.mean() > 0.9
    white_cup = ref.lightness > 85
    assert (region & white_cup).sum() < 0.02 * region.sum()
    # parallel strokes on wood grain keep one frame (they do not swirl with the texture)
    assert not sug.params.follow_flow


def test_strokes_along_the_image_flow_follow_it_in_the_suggestion():
    img, ball = sphere_scene()
    ref = Reference.from_array(img)
    ac = Autocompleter(ref)
    sug = None
    for t in np.linspace(-0.6, 0.6, 7):                      # round the ball, along its rim
        x, y = 128 + 70 * np.cos(t), 128 + 70 * np.sin(t)
        sug = ac.add_stroke(line_stroke((x, y), np.arctan2(y - 128, x - 128) + np.pi / 2, 8))
    assert sug is not None and sug.params.follow_flow
    assert iou(sug.inferred_region, ball) > 0.85
    c = np.array([s.centroid for s in sug.strokes])
    angles = np.array([s.angle for s in sug.strokes])
    field = sample_nearest(ref.tangent, c)
    strong = sample_nearest(ref.coherence, c) > 0.3
    assert np.degrees(np.median(np.abs(axial_difference(angles, field)[strong]))) < 10


def test_density_following_lightness_reaches_the_properties():
    ref = Reference.from_array(ramp_scene())
    ac = Autocompleter(ref)
    x, sug = 10.0, None
    while x < 240:
        sug = ac.add_stroke(line_stroke((x, 128), np.pi / 2, 6))
        x += 4.0 + 0.12 * ref.lightness[128, int(x)]
    assert sug is not None and sug.params.lightness_coeff > 0.05
    c = np.array([s.centroid for s in sug.strokes])
    assert np.sum(c[:, 0] < 80) > 2 * np.sum(c[:, 0] > 176)       # denser where darker


# ---- edits -----------------------------------------------------------------------------

@pytest.fixture()
def hatched(scene):
    ref, d, sq = scene
    ac = Autocompleter(ref)
    stipple_then_hatch(ac)
    return ac, d, sq


def test_spacing_changes_the_count_the_right_way(hatched):
    ac, _, _ = hatched
    base = len(ac.suggestion)
    sparse = len(ac.regenerate(spacing=12.0))
    dense = len(ac.regenerate(spacing=4.5))
    assert sparse < 0.45 * base < base < dense
    assert ac.suggestion.params.spacing == 4.5


def test_lightness_coefficient_makes_dark_areas_denser():
    ref = Reference.from_array(ramp_scene())
    ac = Autocompleter(ref)
    for k in range(4):
        ac.add_stroke(line_stroke((100 + 8 * k, 128), np.pi / 2, 6))
    sug = ac.regenerate(spacing=4.0, lightness_coeff=0.1)
    c = np.array([s.centroid for s in sug.strokes])
    assert np.sum(c[:, 0] < 64) > 2.5 * np.sum(c[:, 0] > 192)


def test_follow_flow_toggle_switches_the_frame(hatched):
    ac, _, _ = hatched
    assert np.ndim(ac.suggestion.orientation) == 0
    flowing = ac.regenerate(follow_flow=True)
    assert flowing.params.follow_flow and np.ndim(flowing.orientation) == 2
    assert np.ndim(ac.regenerate(follow_flow=False).orientation) == 0


def test_scissors_new_add_and_subtract(hatched):
    """Anchors are clicked on or near a boundary; the live wire snaps to it between them."""
    ac, d, sq = hatched
    corners = [(152, 62), (232, 62), (232, 202), (152, 202)]        # round the square
    new = ac.edit_region(corners, "new")
    assert iou(new.inferred_region, sq) > 0.85 and inside(sq, new.strokes).mean() > 0.97
    t = np.linspace(0, 2 * np.pi, 7, endpoint=False)
    rim = np.column_stack([89.6 + 53 * np.cos(t), 102.4 + 53 * np.sin(t)])   # near the disk
    both = ac.edit_region(rim, "add")
    assert iou(both.inferred_region, d | sq) > 0.85
    cut = ac.edit_region(corners, "subtract")
    assert iou(cut.inferred_region, d) > 0.85
    assert not inside(scissors_region(ac.reference, corners), cut.strokes).any()
    with pytest.raises(ValueError, match="three points"):
        ac.edit_region([(10, 10), (20, 20)], "new")
    with pytest.raises(ValueError, match="mode"):
        ac.edit_region(corners, "sideways")


def test_expand_grows_the_region_by_the_width(hatched):
    ac, d, _ = hatched
    before = ac.suggestion.inferred_region.sum()
    n_before = len(ac.suggestion)
    grown = ac.expand_region(8)
    radius = np.sqrt(before / np.pi)
    assert grown.inferred_region.sum() / before == pytest.approx(((radius + 8) / radius) ** 2,
                                                                 rel=0.05)
    assert len(grown) > n_before
    with pytest.raises(ValueError, match="zero or more"):
        ac.expand_region(-3)


def test_set_region_keeps_strokes_in_the_mask(hatched):
    ac, d, _ = hatched
    half = d.copy()
    half[:, 90:] = False
    sug = ac.set_region(half)
    assert inside(half, sug.strokes).all()
    with pytest.raises(ValueError, match="empty"):
        ac.set_region(np.zeros_like(d))
    with pytest.raises(ValueError, match="shape"):
        ac.set_region(np.ones((5, 5), bool))


def test_a_gesture_turns_exactly_the_suggestions_it_touches(hatched):
    ac, d, _ = hatched
    before = ac.suggestion
    history_before = [s.points.copy() for s in ac.history]
    drag = np.array([[50.0, 100.0], [130.0, 100.0]])                 # horizontal
    radius = 12.0
    after = ac.bend_orientation(drag, radius)
    c = np.array([s.centroid for s in before.strokes])
    dist = np.where((c[:, 0] >= 50) & (c[:, 0] <= 130), np.abs(c[:, 1] - 100),
                    np.minimum(np.hypot(c[:, 0] - 50, c[:, 1] - 100),
                               np.hypot(c[:, 0] - 130, c[:, 1] - 100)))
    moved = np.array([not np.allclose(a.points, b.points)
                      for a, b in zip(before.strokes, after.strokes)])
    close = dist < radius - 1
    far = dist > radius + 1
    assert moved[close].all() and not moved[far].any()
    # the hatch is at 45 degrees; within half the radius of the drag's line its strokes
    # turn most of the way to the drag, the nearest almost all of it
    near = dist < radius / 2
    assert near.sum() >= 3
    angles = np.array([s.angle for s in after.strokes])
    turned = np.degrees(np.abs(axial_difference(angles, 0.0)))
    assert turned[near].max() < 25 and turned[np.argmin(dist)] < 15
    for pts, s in zip(history_before, ac.history):
        np.testing.assert_array_equal(pts, s.points)                # never the artist's
    # the suggestion is the same one, turned: its inferred density choice comes along
    assert after.density is before.density and after.params == before.params
    # the bent frame stays for the next regeneration
    assert np.ndim(ac.regenerate(spacing=6.5).orientation) == 2
    with pytest.raises(ValueError, match="at least two points"):
        ac.bend_orientation([[50.0, 100.0]], radius)
    with pytest.raises(ValueError, match="positive"):
        ac.bend_orientation(drag, 0)


def test_batch_fill_fills_only_the_chosen_region(scene):
    ref, d, sq = scene
    ac = Autocompleter(ref)
    for s in hatch_row((170, 80), 0.0, 3, 7.0, 10):
        ac.add_stroke(s)
    ac.reject()
    sug = ac.batch_fill([0, 1, 2], sq, FillParams(7.0))
    assert len(sug) > 50 and inside(sq, sug.strokes).all()
    assert sug.exemplar == [0, 1, 2]
    with pytest.raises(ValueError, match="at least one exemplar"):
        ac.batch_fill([], sq, FillParams(7.0))
    with pytest.raises(ValueError, match="empty"):
        ac.batch_fill([0], np.zeros_like(sq), FillParams(7.0))


def test_auto_colour_takes_the_reference_colour(scene):
    ref, d, _ = scene
    ac = Autocompleter(ref, auto_colour=True)
    sug = stipple_then_hatch(ac)
    s = sug.strokes[0]
    want = srgb_to_linear(sample_nearest(ref.rgb, s.points))
    np.testing.assert_allclose(s.color[:, :3], want, atol=1e-6)
    red = srgb_to_linear(np.array([200, 40, 40]) / 255)
    assert np.mean([np.allclose(t.color[:, :3].mean(0), red, atol=0.05)
                    for t in sug.strokes]) > 0.8


def test_accept_all_or_some_and_reject(hatched):
    ac, d, _ = hatched
    n_hist = len(ac.history)
    n_sug = len(ac.suggestion)
    some = ac.accept([0, 2, 4])
    assert some == [n_hist, n_hist + 1, n_hist + 2] and ac.suggestion is None
    assert ac.autocompleted[-3:] == [True] * 3 and not any(ac.autocompleted[:n_hist])
    # the artist goes on with the hatch row: the walk back skips the accepted strokes
    row = hatch_row((80, 85), np.pi / 4, 8, 6.0, 10)
    sug = ac.add_stroke(row[6])
    assert sug is not None and all(not ac.autocompleted[i] for i in sug.exemplar)
    assert len(sug.exemplar) == 7
    everything = ac.accept()
    assert len(everything) == len(sug.strokes) and len(ac.history) == n_hist + 4 + len(sug)
    assert n_sug > 0
    sug = ac.add_stroke(row[7])
    # the accepted strokes cover the disk now: little is left to suggest
    assert sug is None or len(sug.strokes) < 0.2 * n_sug
    ac.reject()
    assert ac.suggestion is None
    with pytest.raises(ValueError, match="no suggestion"):
        ac.accept()
    with pytest.raises(ValueError, match="no suggestion"):
        ac.regenerate(spacing=5)


def test_erased_strokes_leave_the_history(hatched):
    ac, _, _ = hatched
    exemplar = list(ac.suggestion.exemplar)
    ac.remove_strokes([0])                               # a stipple, not in the exemplar
    assert len(ac.history) == 11 and ac.suggestion.exemplar == [e - 1 for e in exemplar]
    ac.remove_strokes([ac.suggestion.exemplar[2]])       # one of the hatches
    assert ac.suggestion is None
    with pytest.raises(ValueError, match="not a valid"):
        ac.remove_strokes([99])


# ---- bad input ---------------------------------------------------------------------------

def test_bad_strokes_and_off_image_strokes(scene):
    ref, _, _ = scene
    ac = Autocompleter(ref)
    with pytest.raises(ValueError, match="core.Stroke"):
        ac.add_stroke(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="NaN"):
        ac.add_stroke(Stroke([[1.0, np.nan]]))
    assert ac.add_stroke(line_stroke((-50, -50), 0.3, 10)) is None
    assert ac.add_stroke(line_stroke((-56, -50), 0.3, 10)) is None
    assert len(ac.history) == 2                      # kept, but nothing is inferred off it
    assert ac.add_stroke(line_stroke((80, 90), 0.3, 10)) is None     # one stroke on image


@pytest.mark.parametrize("kind", ["grey", "rgba", "16-bit"])
def test_grey_rgba_and_16_bit_references_work(kind):
    img, d, _ = regions_scene()
    if kind == "grey":
        arr = img.mean(axis=2).astype(np.uint8)
    elif kind == "rgba":
        arr = np.dstack([img, np.full(img.shape[:2], 255, np.uint8)])
    else:
        arr = img.astype(np.uint16) * 257
    ac = Autocompleter(Reference.from_array(arr))
    sug = None
    for s in hatch_row((80, 85), np.pi / 4, 5, 6.0, 10):
        sug = ac.add_stroke(s)
    assert sug is not None and iou(sug.inferred_region, d) > 0.8


def test_a_tiny_reference_does_not_crash():
    img = np.zeros((8, 8, 3), np.uint8)
    img[:, 4:] = 255
    ac = Autocompleter(Reference.from_array(img))
    out = [ac.add_stroke(line_stroke((1.5, 2 + k), 0.0, 2, 2)) for k in range(3)]
    assert all(o is None or inside(np.ones((8, 8), bool), o.strokes).all() for o in out)


def test_a_huge_reference_works():
    size = 3000
    img = np.full((size, size, 3), 235, np.uint8)
    blob = disk((size, size), (1500, 1500), 90)
    img[blob] = (30, 90, 160)
    ac = Autocompleter(Reference.from_array(img))
    sug = None
    for s in hatch_row((1470, 1440), np.pi / 4, 5, 8.0, 12):
        sug = ac.add_stroke(s)
    assert sug is not None
    assert iou(sug.inferred_region, blob) > 0.8 and inside(blob, sug.strokes).all()


def test_the_artists_own_strokes_are_tracked_through_accepts_erases_and_rollbacks():
    ref = Reference(np.full((160, 160, 3), 0.8, np.float32))
    ac = Autocompleter(ref)

    def scanned():
        return [i for i, auto in enumerate(ac.autocompleted) if not auto]

    for x in (20.0, 26.0, 32.0, 38.0):
        ac.add_stroke(Stroke([[x, 20.0], [x + 4, 30.0]]))
    assert ac.manual_indices == scanned() == [0, 1, 2, 3]
    accepted = ac.accept()
    ac.add_existing(Stroke([[90.0, 90.0], [94.0, 100.0]]))
    assert ac.manual_indices == scanned() == [0, 1, 2, 3, 4 + len(accepted)]
    ac.remove_strokes([1, 5])                     # a new list, renumbered
    assert ac.manual_indices == scanned()
    del ac.history[3:], ac.autocompleted[3:]      # shortened in place, as a rollback does
    assert ac.manual_indices == scanned() == [0, 1, 2]
    ac.add_existing(Stroke([[50.0, 50.0]]), autocompleted=True)
    ac.add_existing(Stroke([[60.0, 50.0]]))
    assert ac.manual_indices == scanned() == [0, 1, 2, 4]
    ac.manual_indices.append(99)                  # a copy: the session's own list is safe
    assert ac.manual_indices == [0, 1, 2, 4]


def test_a_region_over_the_stroke_limit_is_filled_nearest_the_strokes_at_their_spacing(
        monkeypatch):
    # the whole 400 x 400 square at 6 px, the 10 px strokes 13 px apart along their axis,
    # would take ~1,600 strokes; with a limit of 600
    # the suggestion keeps the drawn spacing on the part next to the strokes
    import core.session
    import core.synthesis_steps
    monkeypatch.setattr(core.synthesis_steps, "MAX_STROKES", 600)
    monkeypatch.setattr(core.session, "MAX_STROKES", 600)
    ref = Reference.from_array(np.full((400, 400, 3), 190, np.uint8))
    ac = Autocompleter(ref)
    hatch = hatch_row((190, 170), np.pi / 3, 6, 6.0, 10.0)
    sug = None
    for s in hatch:
        sug = ac.add_stroke(s)
    assert sug is not None
    assert sug.limited_from is not None and sug.limited_from > 1200
    assert any("nearest the strokes" in note and "600" in note for note in sug.notes)
    assert 0.8 * 600 <= len(sug) <= 600
    assert sug.params.spacing == pytest.approx(6.0, rel=0.1)      # not spaced out
    cents = np.array([s.centroid for s in sug.strokes])
    gaps, _ = cKDTree(cents).query(cents, k=2)
    assert np.median(gaps[:, 1]) == pytest.approx(6.0, rel=0.15)
    # the part filled is the one round the strokes: a disk-like area about them
    middle = np.mean([s.centroid for s in hatch], axis=0)
    reach = np.linalg.norm(cents - middle, axis=1)
    assert reach.max() < 0.5 * 400
    # the suggestion's region is the part kept (its fill within the limit), strokes' own
    # covered area included
    assert sug.inferred_region.sum() < 0.45 * 400 * 400
    assert not (sug.region & ~sug.inferred_region).any()
    # the region is now the part kept: a wider spacing fills it, and back at the spacing
    # drawn it fits again (not refused for the whole region)
    wider = ac.regenerate(spacing=16.0)
    assert wider.limited_from is not None and 0 < len(wider) < 0.3 * 600
    again = ac.regenerate(spacing=6.0)
    assert 0.8 * 600 <= len(again) <= 1.1 * 600
    assert again.notes == sug.notes
    # the strokes at the edge of the part kept are no denser than inside it
    kept = again.inferred_region
    inner = cv2.distanceTransform(kept.astype(np.uint8), cv2.DIST_L2, 3)
    c = np.array([s.centroid for s in again.strokes])
    depth = inner[np.clip(c[:, 1].astype(int), 0, 399), np.clip(c[:, 0].astype(int), 0, 399)]
    edge = np.count_nonzero(depth < 3) / max(np.count_nonzero(kept & (inner < 3)), 1)
    middle = np.count_nonzero(depth >= 6) / max(np.count_nonzero(kept & (inner >= 6)), 1)
    assert edge < 1.5 * middle, (edge, middle)
    # carried to other frames, the part kept is filled on each (the whole would be refused)
    from core.animation import Style, carry_to_frames
    style = Style.from_suggestion(again, ac.history, 1)
    frames = carry_to_frames(style, lambda f: np.full((400, 400, 3), 190, np.uint8), [1, 2, 3])
    assert [len(r.strokes) for r in frames][1:] and \
        all(0.8 * 600 <= len(r.strokes) <= 1.1 * 600 for r in frames)
    ac.regenerate(spacing=6.0)
    # accepted, and drawn on: the next suggestion fills on outwards at the same spacing
    ac.accept()
    taken = np.array([s.centroid for s in ac.history[len(hatch):]])
    more = ac.add_stroke(hatch_row((190, 170), np.pi / 3, 7, 6.0, 10.0)[-1])
    assert more is not None and more.params.spacing == pytest.approx(6.0, rel=0.1)
    new = np.array([s.centroid for s in more.strokes])
    nearest, _ = cKDTree(taken).query(new)
    assert np.median(nearest) > 3.0                  # beside the accepted ones, not on them
    assert np.linalg.norm(new - middle, axis=1).mean() > reach.mean()


def test_strokes_over_the_light_and_shade_of_one_saucer_do_not_take_the_cup_beside_it():
    # coffee.png: a red saucer, lit and in shade, round a cup with a white rim.  Object
    # completion (the strokes crossing parts of clearly different colours) once took the
    # shade for another part and added the rim, the crema and the spoon to the saucer
    img = np.ascontiguousarray(cv2.imread(str(DATA / "coffee.png"))[:, :, ::-1])
    ac = Autocompleter(Reference.from_array(img))
    sug = None
    for stroke in hatch_row((262, 120), 1.2, 7, 5.5, 10):
        sug = ac.add_stroke(stroke)
    assert sug is not None and len(sug) > 50
    lab = cv2.cvtColor(img, cv2.COLOR_RGB2Lab).astype(float)
    white = (lab[..., 0] > 200) & (np.abs(lab[..., 1] - 128) < 20)       # the rim
    assert white.sum() > 4000
    assert (sug.inferred_region & white).sum() < 0.1 * white.sum()


def test_strokes_moved_onto_the_next_material_set_its_spacing_without_the_last_ones():
    # a gravel band across grass of the same colour, hatched at 6 px; the artist moves on
    # to the grass above and hatches it at 7 px.  The grouping brings the band's strokes
    # along (they repeat the new ones); once the region has parted the materials, only
    # the strokes on the grass set the fill
    from fixtures.texture_scenes import collage_cases, hatch_strokes
    case = next(c for c in collage_cases() if c.name == "sliver gravel across grass")
    ref = Reference.from_array((case.image * 255).astype(np.uint8))
    band, above, below = case.shapes
    ac = Autocompleter(ref, seed=0)
    for stroke in hatch_strokes(band, ref.lightness):
        ac.add_existing(stroke)
    first = len(ac.history)
    grass = hatch_strokes(above, ref.lightness)[:2]
    ac.add_stroke(grass[0])
    sug = ac.add_stroke(grass[1])
    assert sug is not None
    assert sug.exemplar == [first, first + 1]
    # the spacing the two grass strokes give alone, not the band's
    alone = Autocompleter(ref, seed=0)
    alone.add_stroke(grass[0])
    assert sug.params.spacing == pytest.approx(alone.add_stroke(grass[1]).params.spacing)
    assert iou(sug.inferred_region, above.mask) > 0.9
    assert inside(above.mask | ~(band.mask | below.mask), sug.strokes).mean() > 0.98


def _square_reference():
    img = np.full((300, 300, 3), 200, np.uint8)
    img[30:270, 30:270] = (40, 60, 200)
    return Reference.from_array(img)


def _hatched_band(x0, x1, spacing=8.0):
    """Short strokes at 45 degrees filling x in [x0, x1) across the square."""
    return [line_stroke((x, y), np.pi / 4, 10.0) for y in np.arange(36.0, 266.0, spacing)
            for x in np.arange(x0, x1, spacing)]


def _left_hatch():
    return hatch_row((70, 140), np.pi / 4, 6, 8.0, 12.0)


@pytest.mark.parametrize("band", ["none", "accepted hatching", "the artist's stippling",
                                  "line art", "under the strokes"])
def test_a_region_stops_where_earlier_hatching_covers_it_but_not_at_line_art(band):
    ref = _square_reference()
    ac = Autocompleter(ref, seed=0)
    if band == "accepted hatching":           # a band already filled across the square
        for s in _hatched_band(140, 172):
            ac.add_existing(s, autocompleted=True)
    elif band == "the artist's stippling":    # dots by hand across it
        for x in np.arange(140.0, 172.0, 6.0):
            for y in np.arange(34.0, 268.0, 6.0):
                ac.add_existing(Stroke([[x, y], [x + 1.0, y + 1.0]]))
    elif band == "line art":                  # one long stroke across it
        ac.add_existing(line_stroke((155, 150), np.pi / 2, 236.0, n_points=40))
    elif band == "under the strokes":         # the new strokes drawn over the band
        for s in _hatched_band(40, 120):
            ac.add_existing(s, autocompleted=True)
    sug = None
    for s in _left_hatch():
        sug = ac.add_stroke(s)
    region = sug.inferred_region
    assert region[40:260, 40:130].mean() > 0.95          # the strokes' side, always
    right = region[40:260, 190:260].mean()
    if band in ("accepted hatching", "the artist's stippling"):
        assert right < 0.01                              # beyond the band: not reached
        assert region[40:260, 150:165].mean() < 0.05     # nor the band itself
    else:
        assert right > 0.95


def test_earlier_hatching_wholly_inside_the_region_stays_in_it():
    ref = _square_reference()
    ac = Autocompleter(ref, seed=0)
    # a stippled patch in the middle of the square, then hatching beside it
    for x in np.arange(130.0, 180.0, 6.0):
        for y in np.arange(120.0, 180.0, 6.0):
            ac.add_existing(Stroke([[x, y], [x + 1.0, y + 1.0]]))
    sug = None
    for s in _left_hatch():
        sug = ac.add_stroke(s)
    region = sug.inferred_region
    assert region[125:175, 125:175].all()
    assert region[40:260, 40:260].mean() > 0.97
    # the patch is covered: no suggestion lands on it
    assert not inside(np.pad(np.ones((40, 40), bool), ((130, 130), (135, 125))),
                      sug.strokes).any()


@pytest.mark.parametrize("case", ["all covered", "newest off the region", "tiny region",
                                  "ring covered, newest inside it"])
def test_the_cut_at_earlier_hatching_never_empties_a_region(case):
    from core.session import _cut_at_hatching
    from core.stroke import stroke_extents
    region = np.zeros((200, 200), bool)
    region[40:160, 40:160] = True
    newest = (100.0, 100.0)
    strokes = [line_stroke((x, y), 0.3, 6.0) for x in range(30, 171, 5) for y in range(30, 171, 5)
               if not (90 <= x <= 110 and 90 <= y <= 110)]
    if case == "newest off the region":
        newest = (5.0, 195.0)
    elif case == "tiny region":
        region[:] = False
        region[99:101, 99:101] = True
    elif case == "ring covered, newest inside it":
        yy, xx = np.mgrid[:200, :200]
        r = np.hypot(xx - 100, yy - 100)
        region = (r > 40) & (r < 60)
        strokes = [s for s in strokes if 35 < np.hypot(*(s.centroid - 100)) < 65]
    low, high = stroke_extents(strokes)
    out = _cut_at_hatching(region, low, high, newest, 8.0)
    assert out.any() and not (out & ~region).any()


def _directions(strokes) -> np.ndarray:
    from core.stroke import stroke_summaries
    _, dirs = stroke_summaries(strokes)
    return np.arctan2(dirs[:, 1], dirs[:, 0])


def test_cross_hatching_an_accepted_fill_suggests_the_second_layer_over_it():
    """The artist accepts a 45-degree fill, then hatches across it: the new strokes are
    another layer, filled over the first, not more of it (nor "nothing to fill")."""
    img, disk, _ = regions_scene()
    ac = Autocompleter(Reference.from_array(img))
    for s in hatch_row((80, 85), np.pi / 4, 6, 6.0, 10):
        ac.add_stroke(s)
    first = len(ac.accept())
    cross = hatch_row((80, 85), -np.pi / 4, 6, 6.0, 10)
    for s in cross:
        sug = ac.add_stroke(s)
    n = len(ac.history)
    assert sug is not None and sug.exemplar == list(range(n - 6, n))
    assert len(sug.strokes) > 0.7 * first
    turned = axial_difference(_directions(sug.strokes), -np.pi / 4)
    assert np.median(np.abs(turned)) < np.radians(10)
    cents = np.array([s.centroid for s in sug.strokes]).astype(int)
    assert disk[cents[:, 1], cents[:, 0]].mean() > 0.95
    assert any(n.startswith("Drawn across earlier hatching") for n in sug.notes)


def test_a_second_hatch_beside_an_accepted_one_keeps_off_it():
    """Only strokes drawn over the other layer make a cross-hatch: a hatch at another angle
    next to an accepted fill fills around it, off its strokes, as before."""
    img, disk, _ = regions_scene()
    ac = Autocompleter(Reference.from_array(img))
    for s in hatch_row((80, 85), np.pi / 4, 6, 6.0, 10):
        ac.add_stroke(s)
    ac.accept([i for i in range(len(ac.suggestion.strokes))
               if ac.suggestion.strokes[i].centroid[0] < 80])     # the disc's left half
    for s in hatch_row((112, 85), -np.pi / 4, 6, 6.0, 10):
        sug = ac.add_stroke(s)
    assert sug is not None and not any(n.startswith("Drawn over") for n in sug.notes)
    placed = [s for s, auto in zip(ac.history, ac.autocompleted) if auto]
    dist, _ = cKDTree(np.concatenate([s.points for s in placed])).query(
        np.array([s.centroid for s in sug.strokes]))
    assert dist.min() > 0.5 * sug.params.spacing


def test_crossing_strokes_compares_angles_to_the_fills_frame():
    from core.inference import crossing_strokes
    along = hatch_row((60, 60), 0.3, 4, 6.0, 10)
    across = hatch_row((60, 60), 0.3 + np.pi / 2, 2, 6.0, 10)
    dot = [Stroke([[50.0, 50.0]])]
    np.testing.assert_array_equal(crossing_strokes(along[:2] + across + dot, along, 0.0),
                                  [False, False, True, True, True])
    # in a frame that turns with the image (a flow field), a stroke at the exemplar's
    # angle to it is in the exemplar's layer wherever the frame has turned
    field = np.zeros((120, 120))
    field[:, 80:] = np.pi / 2
    turned = hatch_row((100, 60), 0.3 + np.pi / 2, 1, 6.0, 10)
    assert not crossing_strokes(turned, along, field).any()
    assert crossing_strokes(turned, along, 0.0).all()
    # a cross-hatch drawn by hand is one layer of its own; dots over lines are another
    assert not crossing_strokes(across, along[:2] + across, 0.0).any()
    assert crossing_strokes(along, dot * 3, 0.0).all()


@pytest.mark.parametrize("points", [
    [(10, 10), (50, 50), (90, 90)],                  # in a line
    [(40, 40)] * 4,                                  # on one spot
    [(300, 300), (330, 300), (330, 330)],            # off the picture, clamped to a corner
    [(-60, 20), (-10, 20), (-10, 90)],               # off its left side
])
def test_a_scissors_loop_that_encloses_nothing_is_refused_and_keeps_the_suggestion(
        hatched, points):
    ac, _, _ = hatched
    before = ac.suggestion
    with pytest.raises(ValueError, match="encloses no area"):
        ac.edit_region(points, "new")
    assert ac.suggestion is before
    # a loop that crosses itself still encloses its two lobes
    bow = ac.edit_region([(60, 60), (110, 110), (110, 60), (60, 110)], "new")
    assert bow.inferred_region.sum() > 1000


def test_scissors_anchors_off_every_edge_make_the_loop_drawn_and_on_an_edge_follow_it(
        scene):
    """Four anchors at the corners of a flat background: the rectangle they make, not a way
    round the shapes inside it (the cheapest edge path); anchors on the disc's rim: the
    disc."""
    from core.region_edit import scissors_region
    ref, d, _ = scene
    corners = np.array([(30, 30), (226, 30), (226, 226), (30, 226)], float)
    region = scissors_region(ref, corners)
    box = np.zeros_like(region)
    box[30:226, 30:226] = True
    assert (region & box).sum() / (region | box).sum() > 0.97
    ys, xs = np.nonzero(d)
    radius = np.sqrt(d.sum() / np.pi)
    turn = np.linspace(0, 2 * np.pi, 7)[:-1]
    rim = np.column_stack([xs.mean() + radius * np.cos(turn), ys.mean() + radius * np.sin(turn)])
    region = scissors_region(ref, rim)
    assert (region & d).sum() / (region | d).sum() > 0.95
