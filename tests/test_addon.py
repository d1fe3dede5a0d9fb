"""The add-on in real Blender (bpy from PyPI, headless): no mocks of bpy."""

from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.blender

bpy = pytest.importorskip("bpy")

from autostroke_addon import actions, live  # noqa: E402
from autostroke_addon import gp_adapter as gpa  # noqa: E402
from autostroke_addon.live import ControllerError, preview_layer_name  # noqa: E402
from autostroke_addon.reference_map import ReferenceMap, layer_to_world  # noqa: E402
from fixtures.blender_scene import (Artist, draw_strokes, hatch_disk, make_scene,  # noqa: E402
                                 reopen)
from fixtures.scenes import hatch_row, line_stroke  # noqa: E402

PREVIEW_LAYER = preview_layer_name("Lines")


def count(drawing):
    return len(drawing.curve_offsets) - 1


def preview(obj):
    layer = obj.data.layers.get(PREVIEW_LAYER)
    return None if layer is None or not len(layer.frames) else layer.frames[0].drawing


def snapshot(drawing):
    buf = gpa.read_drawing(drawing)
    return buf.offsets.copy(), {k: v.copy() for k, (_, v) in buf.point.items()}, \
        {k: v.copy() for k, (_, v) in buf.curve.items()}


def assert_same(a, b):
    np.testing.assert_array_equal(a[0], b[0])
    for i in (1, 2):
        assert set(a[i]) == set(b[i])
        for k in a[i]:
            np.testing.assert_array_equal(a[i][k], b[i][k], err_msg=k)


@pytest.fixture()
def scene(bpy_clean, tmp_path):
    return make_scene(bpy_clean, tmp_path)


# ---- the reference mapping ---------------------------------------------------------------

def test_mapping_of_a_rotated_scaled_offset_image_empty(bpy_clean, tmp_path):
    import cv2

    cv2.imwrite(str(tmp_path / "ref.png"), np.zeros((100, 200, 3), np.uint8))
    img = bpy.data.images.load(str(tmp_path / "ref.png"))
    empty = bpy.data.objects.new("Ref", None)
    empty.empty_display_type = "IMAGE"
    empty.data = img
    empty.empty_display_size = 3.0
    empty.empty_image_offset = (-0.2, -0.7)
    empty.location = (1, 2, 3)
    empty.rotation_euler = (np.pi / 2, 0.3, 0.2)
    empty.scale = (1.5, 1.5, 1.5)
    bpy.context.scene.collection.objects.link(empty)
    bpy.context.view_layer.update()
    mapping = ReferenceMap.from_object(empty)
    # Blender itself turns the empty into a mesh plane with the image's corners
    bpy.context.view_layer.objects.active = empty
    empty.select_set(True)
    names = {o.name for o in bpy.data.objects}
    assert bpy.ops.image.convert_to_mesh_plane() == {"FINISHED"}
    plane = next(o for o in bpy.data.objects if o.type == "MESH" and
                 (o.name not in names or o.name == "Ref"))
    world = np.array(plane.matrix_world)
    corners = np.array([world @ np.array([*v.co, 1.0]) for v in plane.data.vertices])[:, :3]
    pix, plane_y = mapping.pixels_from_local(corners, np.eye(4))
    expected = {(0, 0), (200, 0), (0, 100), (200, 100)}
    assert {tuple(np.round(p).astype(int)) for p in pix} == expected
    np.testing.assert_allclose(plane_y, corners[:, 1])
    # the centre pixel, on a drawing plane through the image's centre, is that centre
    middle = corners.mean(axis=0)
    centre = mapping.local_from_pixels([[100.0, 50.0]], middle[1], np.eye(4))
    np.testing.assert_allclose(centre[0], middle, atol=1e-5)


def test_an_8_bit_image_is_read_as_its_bytes_and_a_float_one_as_floats(bpy_clean):
    from autostroke_addon.reference_map import image_pixels

    rng = np.random.default_rng(5)
    levels = rng.integers(0, 256, (6, 5, 4)).astype(np.float32) / 255
    for is_float in (False, True):
        image = bpy_clean.data.images.new(f"px{is_float}", 5, 6, alpha=True,
                                          float_buffer=is_float)
        image.pixels.foreach_set(levels[::-1].ravel())
        read = image_pixels(image)
        if is_float:
            assert read.dtype == np.float32
            np.testing.assert_allclose(read, levels, atol=1e-6)
        else:
            # rows top-down as in the file, every level back exactly
            assert read.dtype == np.uint8
            np.testing.assert_array_equal(read, np.rint(levels * 255).astype(np.uint8))


def test_mapping_through_object_and_layer_transforms(scene):
    obj, layer, *_ = scene
    obj.location = (0.3, -0.2, 0.1)
    obj.rotation_euler = (0.1, 0.0, 0.2)
    obj.scale = (1.2, 1.2, 1.2)
    layer.translation = (0.05, 0.0, -0.1)
    bpy.context.view_layer.update()
    mapping = ReferenceMap.from_object(obj.autostroke.reference)
    l2w = layer_to_world(obj, layer)
    pix = np.array([[0.0, 0.0], [256.0, 256.0], [128.0, 64.0]])
    local = mapping.local_from_pixels(pix, 0.02, l2w)
    back, plane_y = mapping.pixels_from_local(local, l2w)
    np.testing.assert_allclose(back, pix, atol=1e-6)
    np.testing.assert_allclose(plane_y, 0.02, atol=1e-9)
    np.testing.assert_allclose(local[:, 1], 0.02, atol=1e-9)        # on the drawing plane
    # the pixel (0, 0) is the plane's top-left vertex, seen along the drawing plane's normal
    plane = obj.autostroke.reference
    verts = np.array([np.array(plane.matrix_world) @ np.array([*v.co, 1]) for v in
                      plane.data.vertices])[:, :3]
    top_left = verts[np.argmax(verts[:, 2] - verts[:, 0])]
    world = np.array(l2w) @ np.array([*mapping.local_from_pixels(pix[:1], 0.0, l2w)[0], 1])
    sight = top_left - world[:3]
    normal = ReferenceMap.plane_normal(l2w)
    np.testing.assert_allclose(np.cross(sight, normal), 0, atol=1e-6)


# ---- suggesting, accepting, rejecting ---------------------------------------------------------

def test_drawing_strokes_fills_the_preview_layer(scene):
    obj, layer, disk, *_ = scene
    artist = Artist(bpy, obj).start()
    artist.draw(hatch_disk(1))
    artist.settle()                                          # the first look: history only
    assert artist.suggested() == 0
    artist.draw(hatch_disk(6)[1:])
    assert artist.settle() .endswith("strokes suggested")
    prev = artist.preview()
    assert prev is not None and count(prev) > 50
    assert (gpa.stroke_kinds(prev) == gpa.KIND_SUGGESTION).all()
    pl = obj.data.layers[PREVIEW_LAYER]
    assert pl.opacity < 1 and not pl.use_lights
    assert obj.data.layers.active.name == "Lines"            # never drawn on
    # the preview strokes lie on the disk of the reference
    mapping = ReferenceMap.from_object(obj.autostroke.reference)
    pix, _ = mapping.pixels_from_local(gpa.read_drawing(prev).positions(),
                                       layer_to_world(obj, layer))
    assert disk[np.floor(pix[:, 1]).astype(int), np.floor(pix[:, 0]).astype(int)].mean() > 0.97
    # the session excludes the preview: its history is the artist's six strokes
    ctl = live.existing_controller(obj)
    assert len(ctl.records[("Lines", 1)].sigs) == 6
    assert len(ctl.records[("Lines", 1)].pending.suggestion.exemplar) <= 6


def test_accept_moves_every_attribute_and_marks_the_strokes(scene):
    obj, layer, *_ = scene
    draw_strokes(obj, layer, hatch_disk())
    assert bpy.ops.autostroke.suggest() == {"FINISHED"}
    drawing = layer.frames[0].drawing
    artist_before = snapshot(drawing)
    suggested = gpa.read_drawing(preview(obj))
    n = suggested.count
    assert bpy.ops.autostroke.accept() == {"FINISHED"}
    assert count(preview(obj)) == 0
    after = gpa.read_drawing(drawing)
    assert after.count == 6 + n
    kinds = gpa.stroke_kinds(drawing)
    assert (kinds[6:] == gpa.KIND_AUTOCOMPLETED).all() and (kinds[:6] == 0).all()
    new = after.take(range(6, 6 + n))
    for name in ("radius", "opacity", "vertex_color", "delta_time"):
        np.testing.assert_allclose(new.point[name][1], suggested.point[name][1], err_msg=name)
    np.testing.assert_allclose(new.positions(), suggested.positions(), atol=1e-6)
    assert (new.curve["material_index"][1] == 1).all()          # the exemplar's material
    assert gpa.INDEX_ATTRIBUTE not in new.curve                 # the preview's own marker
    # exemplar values came through synthesis: the taper and colour of the drawn strokes
    assert np.allclose(new.point["vertex_color"][1], [0.1, 0.2, 0.3, 1.0], atol=1e-6)
    assert new.point["radius"][1].max() == pytest.approx(artist_before[1]["radius"].max())
    # the artist's own strokes are exactly as they were
    old = after.take(range(6))
    np.testing.assert_array_equal(old.positions(), artist_before[1]["position"])
    np.testing.assert_array_equal(old.point["radius"][1], artist_before[1]["radius"])


def _buffer(rng, sizes, *, zero=(), lacking=()):
    """Strokes of ``sizes`` points with every attribute an artist's stroke has, random
    values, except the attributes in ``zero`` (all zeros, a poly curve type) and without
    those in ``lacking``."""
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    n, p = len(sizes), int(offsets[-1])
    point = {"position": ("FLOAT_VECTOR", rng.random((p, 3), dtype=np.float32)),
             "radius": ("FLOAT", rng.random(p, dtype=np.float32)),
             "opacity": ("FLOAT", rng.random(p, dtype=np.float32)),
             "vertex_color": ("FLOAT_COLOR", rng.random((p, 4), dtype=np.float32)),
             "delta_time": ("FLOAT", rng.random(p, dtype=np.float32))}
    curve = {"curve_type": ("INT8", np.full(n, 1, np.int8)),
             "material_index": ("INT", rng.integers(1, 3, n).astype(np.int32)),
             "init_time": ("FLOAT", rng.random(n, dtype=np.float32)),
             gpa.KIND_ATTRIBUTE: ("INT", np.full(n, gpa.KIND_AUTOCOMPLETED, np.int32))}
    for values in (point, curve):
        for name in list(values):
            if name in lacking:
                del values[name]
            elif name in zero:
                t, v = values[name]
                values[name] = (t, np.full_like(v, 1 if name == "curve_type" else 0))
    return gpa.StrokeBuffer(offsets, point, curve)


def test_appended_strokes_read_back_exactly_and_the_old_ones_stay(scene):
    # append_strokes leaves alone the attributes add_strokes already fills right (zeros,
    # a poly curve type): that holds only if Blender fills them so, in 4.5 as in 5.0,
    # also once the evaluated depsgraph shares the drawing's arrays
    obj, layer, *_ = scene
    rng = np.random.default_rng(3)
    drawing = layer.frames[0].drawing
    first = _buffer(rng, rng.integers(2, 9, 40))
    gpa.append_strokes(drawing, first)
    bpy.context.view_layer.update()
    zero = ("vertex_color", "delta_time", "material_index", "init_time", "curve_type",
            gpa.KIND_ATTRIBUTE)
    second = _buffer(rng, rng.integers(2, 9, 30), zero=zero, lacking=("radius",))
    new = gpa.append_strokes(drawing, second)
    np.testing.assert_array_equal(new, np.arange(40, 70))
    after = gpa.read_drawing(drawing)
    for got, want in ((after.take(range(40)), first), (after.take(range(40, 70)), second)):
        np.testing.assert_array_equal(got.offsets, want.offsets)
        for domain in ("point", "curve"):
            for name, (_, value) in getattr(want, domain).items():
                np.testing.assert_array_equal(getattr(got, domain)[name][1], value,
                                              err_msg=name)
    # a drawing attribute the strokes lack gets Blender's default, not add_strokes' zero
    np.testing.assert_array_equal(after.take(range(40, 70)).point["radius"][1], 0.01)
    # an attribute new to the drawing: the old strokes get its default
    third = _buffer(rng, [3, 4])
    third.curve["my_mark"] = ("INT", np.array([5, 6], np.int32))
    gpa.append_strokes(drawing, third)
    np.testing.assert_array_equal(gpa.curve_values(drawing, "my_mark", -1),
                                  [0] * 70 + [5, 6])


def test_a_drawing_appended_to_another_is_as_if_read_and_appended(scene):
    # append_drawing reads the source's attributes straight into the destination's
    # arrays; the result must be what reading the source and appending it gives
    obj, layer, *_ = scene
    rng = np.random.default_rng(5)
    source = obj.data.layers.new("Source").frames.new(1).drawing
    targets = [obj.data.layers.new(name).frames.new(1).drawing for name in "ABC"]
    old = _buffer(rng, rng.integers(2, 9, 40), lacking=("delta_time",))
    old.curve["my_flag"] = ("BOOLEAN", rng.random(40) < 0.5)
    for target in targets:
        gpa.append_strokes(target, old)
    # zeros the targets already have (left to add_strokes), a marker to leave out, a
    # target attribute the source lacks (radius), one the targets lack (delta_time)
    new = _buffer(rng, rng.integers(2, 9, 30), zero=("vertex_color", "init_time"),
                  lacking=("radius",))
    new.curve[gpa.INDEX_ATTRIBUTE] = ("INT", np.arange(30, dtype=np.int32))
    gpa.append_strokes(source, new)
    bpy.context.view_layer.update()                # arrays shared with the evaluated copy
    kind = ("INT", gpa.KIND_AUTOCOMPLETED)
    indices, positions = gpa.append_drawing(targets[0], source,
                                            curve_values={gpa.KIND_ATTRIBUTE: kind},
                                            leave_out=(gpa.INDEX_ATTRIBUTE,))
    np.testing.assert_array_equal(indices, np.arange(40, 70))
    read = gpa.read_drawing(source)
    read.curve.pop(gpa.INDEX_ATTRIBUTE)
    read.curve[gpa.KIND_ATTRIBUTE] = ("INT", np.full(30, gpa.KIND_AUTOCOMPLETED, np.int32))
    gpa.append_strokes(targets[1], read)
    # from the buffer the source was written from, the same
    _, from_buffer = gpa.append_drawing(targets[2], new,
                                        curve_values={gpa.KIND_ATTRIBUTE: kind},
                                        leave_out=(gpa.INDEX_ATTRIBUTE,))
    got, want, got_buffered = (gpa.read_drawing(t) for t in targets)
    np.testing.assert_array_equal(positions, want.positions())
    np.testing.assert_array_equal(from_buffer, want.positions())
    for other in (got, got_buffered):
        np.testing.assert_array_equal(other.offsets, want.offsets)
        for domain in ("point", "curve"):
            assert getattr(other, domain).keys() == getattr(want, domain).keys()
            for name, (data_type, value) in getattr(want, domain).items():
                assert getattr(other, domain)[name][0] == data_type
                np.testing.assert_array_equal(getattr(other, domain)[name][1], value,
                                              err_msg=name)
    assert gpa.INDEX_ATTRIBUTE not in got.curve
    np.testing.assert_array_equal(got.take(range(40)).positions(), old.positions())
    np.testing.assert_array_equal(got.take(range(40, 70)).point["radius"][1], 0.01)
    np.testing.assert_array_equal(got.take(range(40)).point["delta_time"][1], 0.0)
    np.testing.assert_array_equal(got.take(range(40, 70)).point["delta_time"][1],
                                  new.point["delta_time"][1])
    assert gpa.stroke_count(source) == 30              # the source is left as it was
    # a source attribute of another type than the target's stops before any change
    source.attributes.new("my_flag", "INT", "CURVE")
    with pytest.raises(TypeError, match="my_flag"):
        gpa.append_drawing(targets[0], source)
    assert gpa.stroke_count(targets[0]) == 70


def test_strokes_drawn_suggested_and_accepted_stay_poly_curves(scene):
    # a curve type written as zero is Catmull-Rom: Blender would smooth every such stroke
    # and evaluate it at many more points, so appends must leave Blender's poly type
    obj, layer, *_ = scene
    artist = Artist(bpy, obj).start()
    for stroke in hatch_disk(6):                     # one at a time, as drawn
        artist.draw([stroke])
        artist.tick()
    assert artist.settle().endswith("strokes suggested")
    drawing = layer.frames[0].drawing
    assert (gpa.curve_values(drawing, "curve_type", 1) == 1).all()
    assert (gpa.curve_values(artist.preview(), "curve_type", 1) == 1).all()
    assert bpy.ops.autostroke.accept() == {"FINISHED"}
    assert count(drawing) > 6
    assert (gpa.curve_values(drawing, "curve_type", 1) == 1).all()


def test_accept_selected_takes_only_the_selection(scene):
    obj, layer, *_ = scene
    draw_strokes(obj, layer, hatch_disk())
    bpy.ops.autostroke.suggest()
    prev = preview(obj)
    n = count(prev)
    mask = np.zeros(n, bool)
    mask[::3] = True
    gpa.select_strokes(prev, mask)
    assert bpy.ops.autostroke.accept_selected() == {"FINISHED"}
    assert count(layer.frames[0].drawing) == 6 + mask.sum()
    assert count(preview(obj)) == 0


def test_reject_empties_the_preview_and_touches_nothing_else(scene):
    obj, layer, *_ = scene
    draw_strokes(obj, layer, hatch_disk())
    bpy.ops.autostroke.suggest()
    before = snapshot(layer.frames[0].drawing)
    assert count(preview(obj)) > 0
    assert bpy.ops.autostroke.reject() == {"FINISHED"}
    assert count(preview(obj)) == 0
    assert_same(snapshot(layer.frames[0].drawing), before)


def test_undo_after_accept_restores_the_exact_drawing(scene):
    obj, layer, *_ = scene
    draw_strokes(obj, layer, hatch_disk())
    bpy.ops.autostroke.suggest()
    bpy.ops.ed.undo_push(message="before accept")
    before = snapshot(bpy.data.objects["Drawing"].data.layers["Lines"].frames[0].drawing)
    bpy.ops.autostroke.accept()
    from autostroke_addon import pending as saved_state
    assert saved_state.read_saved(obj.data, "Lines", 1, saved_state.ACCEPTED) is not None
    bpy.ops.ed.undo_push(message="accepted")
    bpy.ops.ed.undo()
    drawing = bpy.data.objects["Drawing"].data.layers["Lines"].frames[0].drawing  # re-fetch
    assert_same(snapshot(drawing), before)
    # the accepted style the file keeps went back with the accept
    gp = bpy.data.objects["Drawing"].data
    assert saved_state.read_saved(gp, "Lines", 1, saved_state.ACCEPTED) is None


def test_an_erased_stroke_resyncs_the_session(scene):
    obj, layer, *_ = scene
    artist = Artist(bpy, obj).start()
    artist.draw(hatch_disk())
    artist.settle()
    ctl = live.existing_controller(obj)
    assert len(ctl.worker_sessions[("Lines", 1)].ac.history) == 6
    gpa.remove_strokes(layer.frames[0].drawing, [2])
    artist.settle()
    assert len(ctl.worker_sessions[("Lines", 1)].ac.history) == 5
    # strokes drawn later come after them, marked as the artist's
    artist.draw([line_stroke((140, 140), np.pi / 4, 10)])
    artist.settle()
    assert ctl.worker_sessions[("Lines", 1)].ac.autocompleted == [False] * 6


def test_save_and_reload_with_a_pending_suggestion(scene, tmp_path):
    obj, layer, *_ = scene
    draw_strokes(obj, layer, hatch_disk())
    bpy.ops.autostroke.suggest()
    n = count(preview(obj))
    obj = reopen(bpy, tmp_path / "pending.blend")
    assert count(preview(obj)) == n                         # nothing lost
    assert bpy.ops.autostroke.accept() == {"FINISHED"}      # and still acceptable
    assert count(obj.data.layers["Lines"].frames[0].drawing) == 6 + n
    assert count(preview(obj)) == 0                         # no orphaned preview


# ---- bad situations ---------------------------------------------------------------------

def test_no_reference_is_a_report_not_a_traceback(bpy_clean):
    gp = gpa.grease_pencil_data().new("GP")
    obj = bpy.data.objects.new("GP", gp)
    bpy.context.scene.collection.objects.link(obj)
    gp.layers.new("L").frames.new(1)
    bpy.context.view_layer.objects.active = obj
    with pytest.raises(ControllerError, match="Set a reference image"):
        actions.suggest(obj, 1)
    # called from a script, Blender raises the operator's error report as RuntimeError
    with pytest.raises(RuntimeError, match="Set a reference image first"):
        bpy.ops.autostroke.suggest()


def test_a_missing_reference_file_is_a_report(scene):
    obj, layer, _, _, path = scene
    draw_strokes(obj, layer, hatch_disk())
    path.unlink()
    image = obj.autostroke.reference.active_material.node_tree.nodes["Image Texture"].image
    image.reload()
    with pytest.raises(ControllerError, match="missing"):
        actions.suggest(obj, 1)
    with pytest.raises(RuntimeError, match="is missing; relink it"):
        bpy.ops.autostroke.suggest()


def test_a_suggestion_over_a_moved_or_removed_image_can_still_be_rejected(scene, tmp_path):
    obj, layer, _, _, path = scene
    draw_strokes(obj, layer, hatch_disk())
    bpy.ops.autostroke.suggest()
    saved = tmp_path / "moved.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(saved))
    path.rename(tmp_path / "moved.png")
    for remove_image in (False, True):
        live.close_all()
        obj = reopen(bpy, saved) if not remove_image else None
        if remove_image:
            bpy.ops.wm.open_mainfile(filepath=str(saved))
            obj = bpy.data.objects["Drawing"]
            bpy.context.view_layer.objects.active = obj
            from autostroke_addon.reference_map import image_of
            bpy.data.images.remove(image_of(obj.autostroke.reference))
        lines = obj.data.layers["Lines"].frames[0].drawing
        assert count(preview(obj)) > 0 and actions.has_pending(obj, 1)
        with pytest.raises(RuntimeError):
            bpy.ops.autostroke.suggest()                 # nothing new can come
        assert bpy.ops.autostroke.reject() == {"FINISHED"}
        assert count(preview(obj)) == 0 and not actions.has_pending(obj, 1)
        assert count(lines) == 6                         # the artist's strokes untouched
    obj = reopen(bpy, tmp_path / "rejected.blend")
    assert not actions.has_pending(obj, 1)               # and it stays rejected


def test_a_drawing_linked_from_a_library_is_refused_until_made_local(scene, tmp_path):
    obj, layer, *_ = scene
    draw_strokes(obj, layer, hatch_disk())
    bpy.ops.autostroke.suggest()
    library = tmp_path / "library.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(library))
    live.close_all()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    with bpy.data.libraries.load(str(library), link=True) as (_, into):
        into.objects = ["Drawing", "reference"]
    for linked in into.objects:
        bpy.context.scene.collection.objects.link(linked)
    obj = bpy.data.objects["Drawing"]
    bpy.context.view_layer.objects.active = obj
    lines = obj.data.layers["Lines"].frames[0].drawing
    before = count(lines)
    # Blender would save none of an accept into linked data: every edit is refused
    with pytest.raises(RuntimeError, match="linked data from 'library.blend'.*Make Local"):
        bpy.ops.autostroke.accept()
    with pytest.raises(RuntimeError, match="Make Local"):
        bpy.ops.autostroke.autocomplete()
    with pytest.raises(ControllerError, match="Make Local"):
        actions.start_watching(obj)
    with pytest.raises(ControllerError, match="Make Local"):
        actions.reject(obj, 1)
    assert count(lines) == before
    # a view changes nothing saved
    assert bpy.ops.autostroke.switch_view() == {"FINISHED"}
    obj.make_local()
    obj.data.make_local()
    assert actions.not_editable(obj) == ""
    assert bpy.ops.autostroke.suggest() == {"FINISHED"}


def test_the_active_object_must_be_grease_pencil(scene):
    obj, layer, *_ = scene
    bpy.context.view_layer.objects.active = obj.autostroke.reference
    with pytest.raises(ControllerError, match="Grease Pencil"):
        actions.gp_object(bpy.context)
    with pytest.raises(RuntimeError, match="Select a Grease Pencil object"):  # greyed out
        bpy.ops.autostroke.suggest()


def test_a_locked_or_hidden_layer_is_a_report(scene):
    obj, layer, *_ = scene
    draw_strokes(obj, layer, hatch_disk())
    layer.lock = True
    with pytest.raises(ControllerError, match="locked or hidden"):
        actions.watch_step(obj, 1)
    layer.lock = False
    layer.hide = True
    with pytest.raises(RuntimeError, match="unlock and show it"):
        bpy.ops.autostroke.autocomplete()


def test_strokes_off_the_reference_are_a_report(scene):
    obj, layer, *_ = scene
    draw_strokes(obj, layer, [line_stroke((-200 - 8 * k, -100), 0.3, 10) for k in range(5)])
    with pytest.raises(RuntimeError, match="off the reference image; draw over"):
        bpy.ops.autostroke.suggest()
    assert preview(obj) is None or count(preview(obj)) == 0


def test_a_stroke_with_nan_positions_is_never_repeated(scene):
    import warnings

    obj, layer, *_ = scene
    draw_strokes(obj, layer, hatch_disk())
    artist = Artist(bpy, obj).start()
    artist.settle()
    assert bpy.ops.autostroke.suggest() == {"FINISHED"}
    artist.settle()
    drawing = layer.frames[0].drawing
    for broken in ([[np.nan, 0, np.nan], [0.1, 0, 0.1], [0.11, 0, 0.12]],
                   [[np.inf, 0, 0.2], [0.1, 0, 0.1], [0.12, 0, 0.11]]):
        buf = gpa.StrokeBuffer(np.array([0, 3]))
        buf.point["position"] = ("FLOAT_VECTOR", np.asarray(broken, np.float32))
        buf.point["radius"] = ("FLOAT", np.full(3, 0.004, np.float32))
        gpa.append_strokes(drawing, buf)
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)   # no NaN cast to integers
            gpa.stroke_signatures(gpa.read_drawing(drawing))
        bpy.context.view_layer.update()
        artist.settle()
        # the broken stroke is nobody's exemplar: it is neither a suggestion's source
        # nor a reason for a new one
        ctl = live.existing_controller(obj)
        record = ctl.records[("Lines", 1)]
        assert record.pending is not None         # the suggestion before it stays
        assert max(record.pending.suggestion.exemplar) < 6
    assert count(drawing) == 8


def test_accept_with_nothing_pending_is_a_report(scene):
    with pytest.raises(RuntimeError, match="no suggestion here"):
        bpy.ops.autostroke.accept()                          # greyed out, with the reason
    draw_strokes(scene[0], scene[1], hatch_disk(1))
    with pytest.raises(ControllerError, match="no suggestion to accept"):
        actions.accept(scene[0], 1)


# ---- panel properties, views, auto colour -------------------------------------------------

def test_changing_the_spacing_regenerates(scene):
    obj, layer, *_ = scene
    draw_strokes(obj, layer, hatch_disk())
    bpy.ops.autostroke.suggest()
    n = count(preview(obj))
    assert obj.autostroke.spacing == pytest.approx(6.0, rel=0.05)
    obj.autostroke.spacing = 12.0                       # the panel's update callback
    assert count(preview(obj)) < 0.45 * n
    assert obj.autostroke.spacing == pytest.approx(12.0)
    assert bpy.ops.autostroke.regenerate() == {"FINISHED"}


def watched_hatch(obj):
    """The watcher started and the disc hatched stroke by stroke, the worker finished."""
    artist = Artist(bpy, obj).start()
    for stroke in hatch_disk():
        artist.draw([stroke])
        artist.tick()
    artist.settle()
    return artist


@pytest.fixture()
def slider_rests_later():
    """Regenerate as with a window: a change waits for the slider to rest (the timer's
    step, properties.regenerate_waiting, fired by the test)."""
    from autostroke_addon import properties

    properties.defer_regeneration = True
    yield properties.regenerate_waiting
    properties.defer_regeneration = None
    properties._waiting.clear()


def test_a_slider_change_survives_the_watcher_ticks_before_it_rests(scene,
                                                                    slider_rests_later):
    obj, *_ = scene
    artist = watched_hatch(obj)
    n, first = artist.suggested(), obj.autostroke.spacing
    assert first == pytest.approx(6.0, rel=0.05)
    obj.autostroke.spacing = 12.0                       # the drag ends
    artist.tick()                                       # 0.1 s: the watcher looks
    assert obj.autostroke.spacing == pytest.approx(12.0)
    slider_rests_later()                                # 0.15 s: the slider has rested
    artist.tick()                                       # the regeneration is computing
    assert obj.autostroke.spacing == pytest.approx(12.0)
    artist.settle()
    assert artist.suggested() < 0.45 * n and obj.autostroke.spacing == pytest.approx(12.0)


def test_a_slider_change_is_the_keyframes_it_was_made_on(scene, slider_rests_later):
    # the drag ends on frame 1 and the artist steps to frame 5 before the slider rests:
    # frame 1 regenerates, frame 5 keeps its own suggestion
    obj, layer, *_ = scene
    artist = watched_hatch(obj)
    layer.frames.new(5)
    bpy.context.scene.frame_set(5)
    artist.hatch(hatch_row((165, 75), 0.0, 6, 6.0, 10))
    records = live.existing_controller(obj).records
    spacing = lambda frame: records[("Lines", frame)].pending.suggestion.params.spacing  # noqa
    first, fifth = spacing(1), spacing(5)
    bpy.context.scene.frame_set(1)
    artist.settle()
    obj.autostroke.spacing = 12.0
    bpy.context.scene.frame_set(5)
    slider_rests_later()
    artist.settle()
    assert spacing(5) == pytest.approx(fifth)
    assert spacing(1) == pytest.approx(12.0) != pytest.approx(first)
    assert obj.autostroke.spacing == pytest.approx(fifth, rel=1e-4)   # frame 5's own


def test_a_spacing_that_leaves_nothing_keeps_the_slider_live(scene):
    obj, layer, *_ = scene
    artist = watched_hatch(obj)
    n = artist.suggested()
    assert n > 50
    obj.autostroke.spacing = 200.0                      # nothing fits in the disc
    artist.settle()
    assert artist.suggested() == 0
    assert "leaves nothing" in " ".join(artist.status()["notes"] + [artist.status()["status"]])
    assert obj.autostroke.spacing == pytest.approx(200.0)
    obj.autostroke.spacing = 6.0                        # and back
    artist.settle()
    assert artist.suggested() == pytest.approx(n, rel=0.1)
    assert bpy.ops.autostroke.accept() == {"FINISHED"}


def test_a_refused_slider_value_goes_back_to_the_suggestion_shown(scene):
    obj, layer, *_ = scene
    artist = watched_hatch(obj)
    n, made = artist.suggested(), obj.autostroke.spacing
    for refused, said in ((0.5, "at least 1 px"), (10000.0, "at most")):
        obj.autostroke.spacing = refused
        artist.settle()
        assert said in artist.status()["status"]
        # the panel says what the preview was made with, and the preview is unchanged
        assert obj.autostroke.spacing == pytest.approx(made, rel=1e-4)
        assert artist.suggested() == n
    obj.autostroke.spacing = made + 3.0                 # and the slider works on
    artist.settle()
    assert artist.suggested() < n and obj.autostroke.spacing == pytest.approx(made + 3.0)


def test_a_density_model_below_zero_where_the_image_is_black_keeps_its_spacing(scene):
    """A model's spacing is its value at L* 0: spacing growing with lightness makes it
    negative, and the panel must hold it, not the slider's smallest uniform spacing."""
    obj, *_ = scene
    artist = watched_hatch(obj)
    record = live.existing_controller(obj).records[("Lines", 1)]
    obj.autostroke.lightness_coeff = 0.3
    obj.autostroke.spacing = -4.0                       # typed by the artist
    artist.settle()
    assert record.pending.suggestion.params.spacing == pytest.approx(-4.0)
    assert record.pending.suggestion.params.lightness_coeff == pytest.approx(0.3)
    assert obj.autostroke.spacing == pytest.approx(-4.0) and artist.suggested() > 10
    obj.autostroke.lightness_coeff = 0.0                # a uniform spacing below zero
    artist.settle()
    assert "must be positive" in artist.status()["status"] + " ".join(
        artist.status()["notes"])


def test_moving_between_layers_neither_regenerates_nor_undoes_preview_edits(scene):
    obj, layer, *_ = scene
    artist = Artist(bpy, obj).start()
    other = obj.data.layers.new("Shading", set_active=False)
    other.frames.new(1)
    for stroke in hatch_disk():
        artist.draw([stroke])
        artist.tick()
    artist.settle()
    obj.autostroke.spacing = 5.0                        # the artist's own values here
    obj.autostroke.lightness_coeff = 0.05
    artist.settle()
    ctl = live.existing_controller(obj)
    sid = ctl.records[("Lines", 1)].pending.id
    drawing = preview(obj)
    n = count(drawing)
    drawing.remove_strokes(indices=list(range(20)))     # the artist erases some suggestions
    live.mark_dirty([obj.data.name])
    artist.tick()
    obj.data.layers.active = other
    square = hatch_row((165, 75), 0.0, 6, 6.0, 10)
    for stroke in square:
        artist.draw([stroke], layer="Shading")
        artist.tick()
    artist.settle()
    shading = ctl.records[("Shading", 1)].pending.id
    assert obj.autostroke.lightness_coeff == 0.0        # the panel shows this layer's
    obj.data.layers.active = obj.data.layers["Lines"]
    artist.settle()
    assert obj.autostroke.lightness_coeff == pytest.approx(0.05)
    obj.data.layers.active = other
    artist.settle()
    obj.data.layers.active = obj.data.layers["Lines"]
    artist.settle()
    assert ctl.records[("Lines", 1)].pending.id == sid
    assert ctl.records[("Shading", 1)].pending.id == shading
    assert count(preview(obj)) == n - 20


def test_switch_view_cycles_and_auto_colour_colours(scene):
    obj, layer, *_ = scene
    ref = obj.autostroke.reference
    assert bpy.ops.autostroke.switch_view() == {"FINISHED"}
    assert obj.autostroke.view == "REFERENCE" and obj.hide_viewport and not ref.hide_viewport
    bpy.ops.autostroke.switch_view()
    assert obj.autostroke.view == "DRAWING" and ref.hide_viewport and not obj.hide_viewport
    bpy.ops.autostroke.switch_view()
    assert obj.autostroke.view == "CANVAS" and not ref.hide_viewport
    bpy.ops.autostroke.toggle_auto_colour()
    draw_strokes(obj, layer, hatch_disk())
    bpy.ops.autostroke.suggest()
    colours = gpa.read_drawing(preview(obj)).point["vertex_color"][1]
    red = np.array([200, 40, 40]) / 255
    red_linear = np.where(red <= 0.04045, red / 12.92, ((red + 0.055) / 1.055) ** 2.4)
    assert np.mean(np.all(np.abs(colours[:, :3] - red_linear) < 0.05, axis=1)) > 0.8
    # off again: the pending suggestion takes the exemplar's colour back
    bpy.ops.autostroke.toggle_auto_colour()
    colours = gpa.read_drawing(preview(obj)).point["vertex_color"][1]
    assert np.allclose(colours, [0.1, 0.2, 0.3, 1.0], atol=1e-6)


def test_the_autocomplete_operator_steps_headless(scene):
    obj, layer, *_ = scene
    draw_strokes(obj, layer, hatch_disk(1))
    assert bpy.ops.autostroke.autocomplete() == {"FINISHED"}
    draw_strokes(obj, layer, hatch_disk(6)[1:])
    assert bpy.ops.autostroke.autocomplete() == {"FINISHED"}
    assert count(preview(obj)) > 50


def test_a_first_watch_step_over_strokes_already_drawn_says_they_are_the_history(scene):
    obj, layer, *_ = scene
    draw_strokes(obj, layer, hatch_disk(6)[:5])
    status = actions.watch_step(obj, 1, wait=True)        # what autocomplete() reports
    assert "5 strokes already here are the history" in status and preview(obj) is None
    assert "already here" in actions.watch_step(obj, 1, wait=True)    # nothing new
    draw_strokes(obj, layer, hatch_disk(6)[5:])
    assert bpy.ops.autostroke.autocomplete() == {"FINISHED"}
    assert count(preview(obj)) > 50


def test_the_watcher_thinks_off_the_main_thread_and_the_newest_stroke_wins(scene):
    obj, layer, *_ = scene
    artist = Artist(bpy, obj).start()
    artist.draw(hatch_disk(1))
    artist.settle()
    artist.draw(hatch_disk(5)[1:])
    status = artist.tick()                                  # returns at once
    assert status.startswith("Suggesting")
    ctl = live.existing_controller(obj)
    record = ctl.records[("Lines", 1)]
    artist.draw(hatch_disk(6)[5:])                          # a newer stroke before the result
    artist.tick()
    artist.settle()                                         # writes only the newest
    assert count(preview(obj)) > 50
    assert len(record.pending.suggestion.exemplar) == 6


def test_panel_counts_manual_and_autocompleted_strokes_per_layer(scene):
    from autostroke_addon.ui import layer_counts

    obj, layer, *_ = scene
    obj.data.layers.new("Empty layer", set_active=False)
    obj.data.layers.active = layer
    draw_strokes(obj, layer, hatch_disk())
    bpy.ops.autostroke.suggest()
    n = count(preview(obj))
    assert ("Lines", 6, 0) in layer_counts(obj, 1)
    bpy.ops.autostroke.accept()
    counts = dict((name, (m, a)) for name, m, a in layer_counts(obj, 1))
    assert counts["Lines"] == (6, n) and counts["Empty layer"] == (0, 0)
    assert PREVIEW_LAYER not in counts


def test_hotkeys_exist_in_draw_and_edit_mode(bpy_clean):
    from autostroke_addon import keymaps

    kc = bpy.context.window_manager.keyconfigs.addon
    if kc is None:
        pytest.skip("this Blender build has no add-on key configuration headless")
    for mode in keymaps.MODES:
        km = kc.keymaps.get(mode)
        ids = {kmi.idname for kmi in km.keymap_items}
        assert {"autostroke.autocomplete", "autostroke.accept", "autostroke.reject"} <= ids


def test_a_mouse_ray_meets_the_reference_at_the_right_pixel(scene):
    obj, layer, *_ = scene
    mapping = ReferenceMap.from_object(obj.autostroke.reference)
    target = np.array([[40.0, 200.0]])
    world = mapping.world_from_pixels(target)[0]
    # a camera-like ray from in front of the plane, at a slant
    origin = world + np.array([0.3, -4.0, 0.5])
    hit = mapping.pixel_from_ray(origin, world - origin)
    np.testing.assert_allclose(hit, target[0], atol=1e-6)
    assert mapping.pixel_from_ray(origin, origin - world) is None        # pointing away
    assert mapping.pixel_from_ray(origin, (1.0, 0.0, 0.0)) is None       # parallel


def test_interactive_tools_are_registered_and_need_a_viewport(scene):
    for name in ("scissors_tool", "gesture_tool", "pick_segment_tool"):
        assert hasattr(bpy.ops.autostroke, name)
        assert not getattr(bpy.ops.autostroke, name).poll()              # no 3D view here
