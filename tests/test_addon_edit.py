"""Editing operators in real Blender: scissors, expand, gesture, selection by kind."""

import numpy as np
import pytest

pytestmark = pytest.mark.blender

bpy = pytest.importorskip("bpy")

from autostroke_addon import gp_adapter as gpa  # noqa: E402
from autostroke_addon import actions  # noqa: E402
from autostroke_addon.live import preview_layer_name  # noqa: E402
from autostroke_addon.reference_map import ReferenceMap, layer_to_world  # noqa: E402
from fixtures.blender_scene import draw_strokes, hatch_disk, make_scene  # noqa: E402


PREVIEW_LAYER = preview_layer_name("Lines")


def pts(points):
    return [{"name": "", "co": (float(x), float(y))} for x, y in points]


def preview_pixels(obj, layer):
    d = obj.data.layers[PREVIEW_LAYER].frames[0].drawing
    buf = gpa.read_drawing(d)
    pix, _ = ReferenceMap.from_object(obj.autostroke.reference).pixels_from_local(
        buf.positions(), layer_to_world(obj, layer))
    return buf, [pix[a:b] for a, b in zip(buf.offsets[:-1], buf.offsets[1:])]


def inside(mask, strokes):
    c = np.array([s.mean(axis=0) for s in strokes])
    return mask[np.floor(c[:, 1]).astype(int), np.floor(c[:, 0]).astype(int)]


@pytest.fixture()
def suggested(bpy_clean, tmp_path):
    obj, layer, disk, square, _ = make_scene(bpy_clean, tmp_path)
    draw_strokes(obj, layer, hatch_disk())
    assert bpy.ops.autostroke.suggest() == {"FINISHED"}
    return obj, layer, disk, square


def test_scissors_points_make_the_region_of_the_shape(suggested):
    obj, layer, disk, square = suggested
    corners = [(152, 62), (232, 62), (232, 202), (152, 202)]
    assert bpy.ops.autostroke.edit_region(points=pts(corners), mode="NEW") == {"FINISHED"}
    _, strokes = preview_pixels(obj, layer)
    assert len(strokes) > 50 and inside(square, strokes).mean() > 0.97
    assert actions.panel_status(obj, 1)['region_pixels'] == pytest.approx(square.sum(), rel=0.1)
    with pytest.raises(RuntimeError, match="at least three points"):
        bpy.ops.autostroke.edit_region(points=pts(corners[:2]))


def test_expand_grows_the_region_by_the_width(suggested):
    obj, layer, disk, _ = suggested
    before, n_before = actions.panel_status(obj, 1)['region_pixels'], actions.panel_status(obj, 1)['suggested']
    assert bpy.ops.autostroke.expand_region(width=6.0) == {"FINISHED"}
    assert actions.panel_status(obj, 1)['region_pixels'] > before * 1.15
    assert actions.panel_status(obj, 1)['suggested'] > n_before
    with pytest.raises(RuntimeError, match="zero or more"):
        bpy.ops.autostroke.expand_region(width=-2.0)


def test_a_gesture_turns_the_suggestions_in_its_radius_and_no_user_stroke(suggested):
    obj, layer, *_ = suggested
    artist = gpa.read_drawing(layer.frames[0].drawing).positions().copy()
    _, before = preview_pixels(obj, layer)
    drag = [(50, 100), (130, 100)]
    assert bpy.ops.autostroke.bend_orientation(points=pts(drag), radius=12.0) == {"FINISHED"}
    _, after = preview_pixels(obj, layer)
    assert len(after) == len(before)
    c = np.array([s.mean(axis=0) for s in before])
    dist = np.where((c[:, 0] >= 50) & (c[:, 0] <= 130), np.abs(c[:, 1] - 100),
                    np.minimum(np.hypot(c[:, 0] - 50, c[:, 1] - 100),
                               np.hypot(c[:, 0] - 130, c[:, 1] - 100)))
    moved = np.array([not np.allclose(a, b, atol=1e-3) for a, b in zip(before, after)])
    assert moved[dist < 11].all() and not moved[dist > 13].any()
    np.testing.assert_array_equal(gpa.read_drawing(layer.frames[0].drawing).positions(),
                                  artist)
    with pytest.raises(RuntimeError, match="at least two points"):
        bpy.ops.autostroke.bend_orientation(points=pts(drag[:1]), radius=12.0)


def test_select_manual_or_autocompleted_strokes(suggested):
    obj, layer, *_ = suggested
    n = actions.panel_status(obj, 1)['suggested']
    bpy.ops.autostroke.accept()
    drawing = layer.frames[0].drawing
    assert bpy.ops.autostroke.select_strokes(kind="MANUAL") == {"FINISHED"}
    sel = gpa.selected_strokes(drawing)
    assert sel[:6].all() and not sel[6:].any()
    bpy.ops.autostroke.select_strokes(kind="AUTOCOMPLETED")
    sel = gpa.selected_strokes(drawing)
    assert not sel[:6].any() and sel[6:].all() and sel.sum() == n


@pytest.mark.parametrize("call", [
    lambda: bpy.ops.autostroke.expand_region(width=6.0),
    lambda: bpy.ops.autostroke.edit_region(points=pts([(152, 62), (232, 62), (232, 202)]),
                                           mode="NEW"),
    lambda: bpy.ops.autostroke.bend_orientation(points=pts([(50, 100), (130, 100)]),
                                                radius=12.0),
])
def test_each_edit_is_undoable(suggested, call):
    obj, *_ = suggested
    bpy.ops.ed.undo_push(message="before edit")
    d = bpy.data.objects["Drawing"].data.layers[PREVIEW_LAYER].frames[0].drawing
    before = gpa.read_drawing(d).positions().copy()
    assert call() == {"FINISHED"}
    bpy.ops.ed.undo_push(message="edited")
    bpy.ops.ed.undo()
    d = bpy.data.objects["Drawing"].data.layers[PREVIEW_LAYER].frames[0].drawing
    np.testing.assert_array_equal(gpa.read_drawing(d).positions(), before)


def select(drawing, indices):
    mask = np.zeros(len(drawing.curve_offsets) - 1, bool)
    mask[list(indices)] = True
    gpa.select_strokes(drawing, mask)


def test_batch_fill_fills_only_the_chosen_region(bpy_clean, tmp_path):
    obj, layer, disk, square, _ = make_scene(bpy_clean, tmp_path)
    draw_strokes(obj, layer, hatch_disk())
    drawing = layer.frames[0].drawing
    select(drawing, [])
    with pytest.raises(RuntimeError, match="Select the exemplar strokes"):
        bpy.ops.autostroke.batch_fill(region="WHOLE")
    select(drawing, [1, 2, 3])
    obj.autostroke.spacing = 7.0
    corners = [(152, 62), (232, 62), (232, 202), (152, 202)]
    assert bpy.ops.autostroke.batch_fill(region="SCISSORS", points=pts(corners)) == {"FINISHED"}
    _, strokes = preview_pixels(obj, layer)
    # inside the outline drawn (it runs up to 3 px outside the square's edge)
    drawn = np.zeros_like(square)
    drawn[62:202, 152:232] = True
    assert len(strokes) > 50 and inside(drawn, strokes).all()
    assert inside(square, strokes).mean() > 0.97
    assert bpy.ops.autostroke.batch_fill(region="LABEL", at=(90.0, 100.0)) == {"FINISHED"}
    _, strokes = preview_pixels(obj, layer)
    assert inside(disk, strokes).mean() > 0.97
    assert bpy.ops.autostroke.accept() == {"FINISHED"}
    with pytest.raises(RuntimeError, match="off the reference"):
        bpy.ops.autostroke.batch_fill(region="LABEL", at=(900.0, 5.0))


def test_batch_fill_after_select_all_fills_with_every_stroke(bpy_clean, tmp_path):
    # Select All in Edit mode removes the drawing's selection attribute: to Blender a
    # drawing without one has every stroke selected
    obj, layer, disk, square, _ = make_scene(bpy_clean, tmp_path)
    draw_strokes(obj, layer, hatch_disk())
    bpy.context.view_layer.update()
    bpy.ops.object.mode_set(mode="EDIT")
    bpy.ops.grease_pencil.select_all(action="DESELECT")
    bpy.ops.grease_pencil.select_all(action="SELECT")
    assert layer.frames[0].drawing.attributes.get(".selection") is None
    obj.autostroke.spacing = 7.0
    assert bpy.ops.autostroke.batch_fill(region="LABEL", at=(90.0, 100.0)) == {"FINISHED"}
    bpy.ops.object.mode_set(mode="OBJECT")
    _, strokes = preview_pixels(obj, layer)
    assert len(strokes) > 50 and inside(disk, strokes).mean() > 0.97


def every_attribute(gp):
    out = {}
    for l in gp.layers:
        for f in l.frames:
            buf = gpa.read_drawing(f.drawing)
            out[(l.name, f.frame_number)] = (
                buf.offsets.copy(), {k: v.copy() for k, (_, v) in buf.point.items()},
                {k: v.copy() for k, (_, v) in buf.curve.items()}, l.hide)
    return out


def test_the_kind_view_changes_no_stroke_and_switches_off(suggested):
    obj, layer, *_ = suggested
    n = actions.panel_status(obj, 1)['suggested']
    bpy.ops.autostroke.accept()
    before = every_attribute(obj.data)
    assert bpy.ops.autostroke.kind_view(enable=True) == {"FINISHED"}
    manual = obj.data.layers["Autostroke View: Manual"]
    auto = obj.data.layers["Autostroke View: Autocompleted"]
    assert len(manual.frames[0].drawing.curve_offsets) - 1 == 6
    assert len(auto.frames[0].drawing.curve_offsets) - 1 == n
    assert tuple(auto.tint_color) == pytest.approx((0.9, 0.05, 0.05)) and auto.tint_factor == 1
    assert layer.hide and obj.data.layers.active.name == "Lines"
    # the artist's and accepted strokes: every attribute as it was
    lines = [k for k in before if k[0] == "Lines"][0]
    now = every_attribute(obj.data)[lines]
    np.testing.assert_array_equal(now[0], before[lines][0])
    for i in (1, 2):
        for k in before[lines][i]:
            np.testing.assert_array_equal(now[i][k], before[lines][i][k], err_msg=k)
    assert bpy.ops.autostroke.kind_view(enable=False) == {"FINISHED"}
    after = every_attribute(obj.data)
    assert set(after) == set(before)
    for key in before:
        np.testing.assert_array_equal(after[key][0], before[key][0])
        assert after[key][3] == before[key][3]
        for i in (1, 2):
            for k in before[key][i]:
                np.testing.assert_array_equal(after[key][i][k], before[key][i][k])


def test_the_kind_view_hides_a_pending_suggestion_with_its_layer_without_a_watcher(
        suggested):
    obj, layer, *_ = suggested
    preview = obj.data.layers[preview_layer_name("Lines")]
    assert not preview.hide
    assert bpy.ops.autostroke.kind_view(enable=True) == {"FINISHED"}
    assert layer.hide and preview.hide           # not left over the display layers
    assert bpy.ops.autostroke.kind_view(enable=False) == {"FINISHED"}
    assert not layer.hide and not preview.hide


def test_a_layer_renamed_while_the_kind_view_is_on_comes_back_when_it_goes_off(suggested):
    obj, layer, *_ = suggested
    hidden_by_artist = obj.data.layers.new("Sketch")
    hidden_by_artist.hide = True                      # hidden before: stays hidden
    assert bpy.ops.autostroke.kind_view(enable=True) == {"FINISHED"}
    layer.name = "Ink lines"
    assert bpy.ops.autostroke.kind_view(enable=False) == {"FINISHED"}
    assert not obj.data.layers["Ink lines"].hide
    assert not obj.data.layers[preview_layer_name("Lines")].hide
    assert obj.data.layers["Sketch"].hide


def layer_state(gp):
    return {(l.name, f.frame_number): gpa.read_drawing(f.drawing).positions().copy()
            for l in gp.layers for f in l.frames}, {l.name: l.hide for l in gp.layers}


@pytest.mark.parametrize("action", ["batch_fill", "kind_view", "density"])
def test_batch_fill_view_and_density_are_undoable(bpy_clean, tmp_path, action):
    obj, layer, *_ = make_scene(bpy_clean, tmp_path)
    draw_strokes(obj, layer, hatch_disk())
    bpy.ops.autostroke.suggest()
    if action == "kind_view":
        bpy.ops.autostroke.accept()
    select(layer.frames[0].drawing, [0, 1, 2])
    bpy.ops.ed.undo_push(message="before")
    before = layer_state(bpy.data.objects["Drawing"].data)
    if action == "batch_fill":
        assert bpy.ops.autostroke.batch_fill(region="WHOLE") == {"FINISHED"}
    elif action == "kind_view":
        assert bpy.ops.autostroke.kind_view(enable=True) == {"FINISHED"}
    else:
        obj.autostroke.spacing = 10.0
        assert bpy.ops.autostroke.regenerate() == {"FINISHED"}
    assert layer_state(bpy.data.objects["Drawing"].data)[0].keys() != before[0].keys() or any(
        not np.array_equal(a, before[0][k]) for k, a in
        layer_state(bpy.data.objects["Drawing"].data)[0].items() if k in before[0])
    bpy.ops.ed.undo_push(message="after")
    bpy.ops.ed.undo()
    after = layer_state(bpy.data.objects["Drawing"].data)
    assert after[0].keys() == before[0].keys() and after[1] == before[1]
    for k in before[0]:
        np.testing.assert_array_equal(after[0][k], before[0][k])
