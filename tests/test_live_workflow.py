"""The live workflow as the artist works it, through the watcher's own path.

Each test starts the watcher, draws, lets ticks and the worker run (``Artist.settle``),
then edits, selects in Edit mode, changes frame or layer, erases, undoes, saves and
reloads, disables and enables, the way a session goes.  One test per problem found when
the add-on was tried as a new user would (numbered in the order they were found); one
module, so the scenarios read as one session.
"""

import numpy as np
import pytest

pytestmark = pytest.mark.blender

bpy = pytest.importorskip("bpy")

from autostroke_addon import actions, live  # noqa: E402
from autostroke_addon import gp_adapter as gpa  # noqa: E402
from autostroke_addon.live import ControllerError, preview_layer_name  # noqa: E402
from autostroke_addon.reference_map import image_of, image_user_of  # noqa: E402
from fixtures.blender_scene import Artist, hatch_disk, make_scene, reopen  # noqa: E402
from fixtures.scenes import hatch_row, line_stroke  # noqa: E402


@pytest.fixture()
def scene(bpy_clean, tmp_path):
    return make_scene(bpy_clean, tmp_path)


@pytest.fixture()
def artist(scene):
    obj = scene[0]
    return Artist(bpy, obj).start()


def hatch(artist, strokes) -> str:
    """Draw strokes one after another, the watcher looking after each."""
    for stroke in strokes:
        artist.draw([stroke])
        artist.tick()
    return artist.settle()


def suggested_on(artist, strokes=None, at_least: int = 50) -> int:
    hatch(artist, strokes or hatch_disk())
    n = artist.suggested()
    assert n > at_least
    return n


def square_hatch(n=6):
    return hatch_row((165, 75), 0.0, n, 6.0, 10)


def drawing_of(artist, layer="Lines", frame=1):
    return gpa.drawing_at(artist.obj.data.layers[layer], frame)


# ---- 1. edits while the watcher runs --------------------------------------------------------

def test_1_sliders_and_edits_act_on_the_watchers_own_suggestion(artist):
    n = suggested_on(artist)
    ctl = live.existing_controller(artist.obj)
    artist.obj.autostroke.spacing = 16.0           # the slider: regenerates on the worker
    assert artist.tick().startswith("Regenerating")
    artist.settle()
    assert artist.suggested() < 0.3 * n
    for _ in range(5):                             # later ticks leave the slider alone
        artist.tick()
    assert artist.obj.autostroke.spacing == pytest.approx(16.0)
    assert live.existing_controller(artist.obj) is ctl      # nothing replaced it
    before = artist.status()["region_pixels"]
    assert bpy.ops.autostroke.expand_region(width=8.0) == {"FINISHED"}
    artist.settle()
    assert artist.status()["region_pixels"] > before
    assert artist.obj.autostroke.spacing == pytest.approx(16.0)


# ---- 2. accept selected honours an Edit-mode selection ------------------------------------------

def test_2_accept_selected_takes_the_edit_mode_selection(artist):
    n = suggested_on(artist)
    bpy.ops.object.mode_set(mode="EDIT")
    bpy.ops.grease_pencil.select_all(action="DESELECT")
    with pytest.raises(RuntimeError, match="No suggested stroke is selected"):
        bpy.ops.autostroke.accept_selected()
    assert artist.suggested() == n                 # nothing lost by the refusal
    bpy.ops.grease_pencil.select_all(action="SELECT")   # reaches the preview layer too
    assert gpa.selected_strokes(artist.preview()).all()
    keep = np.zeros(n, bool)
    keep[::4] = True
    gpa.select_strokes(artist.preview(), keep)
    assert bpy.ops.autostroke.accept_selected() == {"FINISHED"}
    bpy.ops.object.mode_set(mode="OBJECT")
    kinds = gpa.stroke_kinds(drawing_of(artist))
    assert (kinds == gpa.KIND_AUTOCOMPLETED).sum() == keep.sum()
    assert artist.suggested() == 0


# ---- 3. frames never mix ------------------------------------------------------------------------

def test_3_accept_on_a_later_frame_goes_into_the_drawing_shown_there(artist):
    n = suggested_on(artist)
    bpy.context.scene.frame_set(10)                # no keyframe: frame 1's drawing shows
    assert artist.suggested() == n and actions.has_pending(artist.obj, 10)
    assert bpy.ops.autostroke.accept() == {"FINISHED"}
    layer = artist.obj.data.layers["Lines"]
    assert [f.frame_number for f in layer.frames] == [1]       # no keyframe made at 10
    assert gpa.stroke_count(gpa.drawing_at(layer, 10)) == 6 + n    # nothing hidden


def test_3_an_empty_keyframe_shows_no_other_frames_suggestion(artist):
    n = suggested_on(artist)
    layer = artist.obj.data.layers["Lines"]
    layer.frames.new(5)
    bpy.context.scene.frame_set(5)
    artist.settle()
    assert artist.suggested() == 0 and not actions.has_pending(artist.obj, 5)
    with pytest.raises(ControllerError, match="no suggestion to accept"):
        actions.accept(artist.obj, 5)
    assert gpa.stroke_count(gpa.drawing_at(layer, 5)) == 0
    # drawing there starts that keyframe's own record
    m = suggested_on(artist, square_hatch(), at_least=20)
    bpy.context.scene.frame_set(1)
    artist.settle()
    assert artist.suggested() == n                 # frame 1's suggestion is still its own
    bpy.context.scene.frame_set(5)
    assert bpy.ops.autostroke.accept() == {"FINISHED"}
    assert gpa.stroke_count(gpa.drawing_at(layer, 5)) == 6 + m
    assert gpa.stroke_count(gpa.drawing_at(layer, 1)) == 6


# ---- 4. layers never mix ------------------------------------------------------------------------

def test_4_each_layer_keeps_its_own_suggestion(artist):
    obj = artist.obj
    n_a = suggested_on(artist)
    b = obj.data.layers.new("B")
    b.frames.new(1)
    obj.data.layers.active = b
    hatch(artist, square_hatch())
    n_b = artist.suggested("B")
    assert n_b > 20 and artist.suggested("Lines") == n_a
    obj.data.layers.active = obj.data.layers["Lines"]
    artist.settle()
    assert artist.status()["suggested"] == n_a
    assert bpy.ops.autostroke.accept() == {"FINISHED"}
    assert gpa.stroke_count(drawing_of(artist, "Lines")) == 6 + n_a
    assert gpa.stroke_count(drawing_of(artist, "B")) == 6          # B untouched
    assert artist.suggested("B") == n_b                             # and still pending
    obj.data.layers.active = obj.data.layers["B"]
    assert bpy.ops.autostroke.accept() == {"FINISHED"}
    assert gpa.stroke_count(drawing_of(artist, "B")) == 6 + n_b


# ---- 5. no traceback from an automatic step ------------------------------------------------------

def test_5_a_stroke_off_the_row_never_reaches_the_artist_as_a_traceback(artist):
    suggested_on(artist)
    artist.draw([line_stroke((150, 40), 1.2, 14)])
    status = artist.settle()
    assert isinstance(status, str)
    try:
        result = bpy.ops.autostroke.suggest()
    except RuntimeError as exc:                    # an error report: one sentence of ours
        assert "Traceback" not in str(exc) and "Python script error" not in str(exc)
    else:
        assert result == {"FINISHED"}


def test_5_an_internal_error_is_a_sentence_and_the_watcher_goes_on(artist, capsys):
    suggested_on(artist)
    ctl = live.existing_controller(artist.obj)
    record = ctl.records[("Lines", 1)]
    ctl.edit(artist.obj, artist.layer(), record, artist.obj.autostroke.reference,
             lambda session: 1 / 0, "Breaking")
    status = artist.settle()
    assert "ZeroDivisionError" in status and "system console" in status
    assert "ZeroDivisionError" in capsys.readouterr().err      # the details are printed
    artist.draw(hatch_row((80, 85), np.pi / 4, 8, 6.0, 10)[6:7])
    assert artist.settle().endswith("strokes suggested")


# ---- 6. erasing exemplar strokes ---------------------------------------------------------------

def test_6_erasing_the_exemplar_withdraws_the_suggestion_at_once(artist):
    suggested_on(artist)
    gpa.remove_strokes(drawing_of(artist), [0, 1, 2, 3, 4])
    bpy.context.view_layer.update()
    artist.tick()                                   # no waiting: withdrawn on this tick
    assert artist.suggested() == 0 and artist.status()["suggested"] == 0
    artist.settle()
    assert artist.suggested() == 0                  # one stroke left: nothing repeats
    with pytest.raises(ControllerError, match="no suggestion to accept"):
        actions.accept(artist.obj, 1)
    assert gpa.stroke_count(drawing_of(artist)) == 1


def test_6_erasing_some_exemplar_strokes_suggests_from_the_rest(artist):
    suggested_on(artist)
    gpa.remove_strokes(drawing_of(artist), [0, 1])
    bpy.context.view_layer.update()
    artist.settle()
    assert artist.suggested() > 50
    ctl = live.existing_controller(artist.obj)
    assert len(ctl.records[("Lines", 1)].pending.suggestion.exemplar) == 4


# ---- 7. a file that is not an image ------------------------------------------------------------

def test_7_a_file_that_is_not_an_image_is_refused_and_adds_nothing(bpy_clean, tmp_path):
    from fixtures.blender_scene import new_drawing

    obj, _ = new_drawing(bpy)
    fake = tmp_path / "notes.png"
    fake.write_text("not an image")
    text = tmp_path / "notes.txt"
    text.write_text("not an image")
    before = ({o.name for o in bpy.data.objects}, {i.name for i in bpy.data.images})
    with pytest.raises(RuntimeError, match="could not read 'notes.png' as an image"):
        bpy.ops.autostroke.set_reference(filepath=str(fake))
    with pytest.raises(RuntimeError, match="'notes.txt' is not an image file"):
        bpy.ops.autostroke.set_reference(filepath=str(text))
    after = ({o.name for o in bpy.data.objects}, {i.name for i in bpy.data.images})
    assert after == before and obj.autostroke.reference is None


def test_7_a_new_reference_from_file_hides_the_plane_it_replaces(bpy_clean, tmp_path):
    import cv2

    from fixtures.blender_scene import new_drawing

    obj, _ = new_drawing(bpy)
    paths = []
    for k, colour in enumerate(((200, 40, 40), (40, 60, 200))):
        paths.append(tmp_path / f"plate_{k}.png")
        cv2.imwrite(str(paths[-1]), np.full((64, 96, 3), colour, np.uint8))
    assert bpy.ops.autostroke.set_reference(filepath=str(paths[0])) == {"FINISHED"}
    first = obj.autostroke.reference
    assert bpy.ops.autostroke.set_reference(filepath=str(paths[1])) == {"FINISHED"}
    second = obj.autostroke.reference
    assert second != first and not second.hide_viewport
    assert first.hide_viewport and first.hide_render      # hidden, not deleted
    assert bpy.ops.autostroke.set_reference(object_name=first.name) == {"FINISHED"}
    assert not first.hide_viewport and second.hide_viewport


def test_7_an_exr_reference_brighter_than_white_is_used_clipped(bpy_clean, tmp_path):
    import cv2

    from fixtures.blender_scene import new_drawing
    from fixtures.scenes import regions_scene

    rgb = regions_scene()[0][:, :, ::-1].astype(np.float32) / 255.0 * 1.5   # HDR: to 1.5
    path = tmp_path / "plate.exr"
    assert cv2.imwrite(str(path), rgb)
    obj, _ = new_drawing(bpy)
    assert bpy.ops.autostroke.set_reference(filepath=str(path)) == {"FINISHED"}
    artist = Artist(bpy, obj).start()
    assert "could not" not in hatch(artist, hatch_disk())
    assert artist.suggested() > 50


def test_7_a_sequence_named_without_a_frame_number_is_a_sentence(bpy_clean, tmp_path):
    import cv2

    from fixtures.blender_scene import new_drawing
    from fixtures.scenes import regions_scene

    path = tmp_path / "plate.png"
    cv2.imwrite(str(path), regions_scene()[0])
    obj, _ = new_drawing(bpy)
    assert bpy.ops.autostroke.set_reference(filepath=str(path)) == {"FINISHED"}
    image_of(obj.autostroke.reference).source = "SEQUENCE"
    artist = Artist(bpy, obj).start()
    artist.draw(hatch_disk(1))
    with pytest.raises(ControllerError, match="no frame number in its name"):
        artist.tick()                                # the modal shows it as its status


def test_7_a_suggestion_made_on_a_replaced_reference_is_withdrawn(artist, scene, tmp_path):
    import cv2

    obj = artist.obj
    suggested_on(artist)
    other = tmp_path / "other.png"                 # the same size, another picture
    cv2.imwrite(str(other), np.full((256, 256, 3), 90, np.uint8))
    assert bpy.ops.autostroke.set_reference(filepath=str(other)) == {"FINISHED"}
    artist.settle()
    assert artist.suggested() == 0 and not actions.has_pending(obj, 1)
    assert "another reference image" in artist.status()["status"]
    with pytest.raises(RuntimeError, match="no suggestion"):
        bpy.ops.autostroke.accept()
    assert gpa.stroke_count(drawing_of(artist)) == 6          # nothing stale moved in


# ---- 8. a rotated reference plane ---------------------------------------------------------------

def _independent_pixel(plane, world_points, sight):
    """Reference pixels seen along ``sight``, from Blender's own data (no ReferenceMap)."""
    from mathutils import Vector, geometry

    mw = plane.matrix_world
    normal = (mw.to_3x3().inverted().transposed() @ Vector((0, 0, 1))).normalized()
    co = np.array([v.co[:] for v in plane.data.vertices])
    lo, hi = co[:, :2].min(0), co[:, :2].max(0)
    w, h = plane.active_material.node_tree.nodes["Image Texture"].image.size
    out = []
    for p in world_points:
        p = Vector(p)
        hit = geometry.intersect_line_plane(p, p + Vector(sight), mw.translation, normal)
        local = mw.inverted() @ hit
        u, v = (local.x - lo[0]) / (hi[0] - lo[0]), (local.y - lo[1]) / (hi[1] - lo[1])
        out.append((u * w, (1 - v) * h))
    return np.array(out)


def test_8_suggestions_lie_on_the_drawing_plane_over_the_pixels_seen(scene):
    import mathutils

    obj, layer, disk, *_ = scene
    plane = obj.autostroke.reference
    plane.matrix_world = (mathutils.Matrix.Rotation(np.radians(30), 4, "Z")
                          @ plane.matrix_world)
    obj.rotation_euler = (0.0, 0.0, np.radians(10))     # the GP object turned too
    layer.translation = (0.1, 0.0, -0.05)
    bpy.context.view_layer.update()
    artist = Artist(bpy, obj).start()
    suggested_on(artist)
    l2w = np.array(obj.matrix_world) @ np.array(layer.matrix_local)
    normal = l2w[:3, :3] @ np.array([0.0, 1.0, 0.0])   # the drawing plane's normal
    pos = gpa.read_drawing(artist.preview()).positions()
    np.testing.assert_allclose(pos[:, 1], 0.0, atol=1e-5)   # on the drawing plane
    world = pos @ l2w[:3, :3].T + l2w[:3, 3]
    pix = _independent_pixel(plane, world, normal)
    inside = disk[np.clip(pix[:, 1].astype(int), 0, 255), np.clip(pix[:, 0].astype(int), 0, 255)]
    assert inside.mean() > 0.97
    # the artist's strokes read back at the pixels they were drawn over
    ctl = live.existing_controller(obj)
    history = ctl.worker_sessions[("Lines", 1)].ac.history
    drawn = np.concatenate([s.points for s in hatch_disk()])
    np.testing.assert_allclose(np.concatenate([s.points for s in history]), drawn, atol=1e-3)


def test_8_a_reference_from_file_faces_a_rotated_drawing(bpy_clean, tmp_path):
    import cv2

    from fixtures.blender_scene import new_drawing

    obj, _ = new_drawing(bpy)
    obj.rotation_euler = (0.2, 0.0, 0.6)
    bpy.context.view_layer.update()
    path = tmp_path / "ref.png"
    cv2.imwrite(str(path), np.full((64, 96, 3), 128, np.uint8))
    assert bpy.ops.autostroke.set_reference(filepath=str(path)) == {"FINISHED"}
    plane = obj.autostroke.reference
    gp_normal = np.array(obj.matrix_world.to_3x3()) @ np.array([0.0, 1.0, 0.0])
    plane_normal = np.array(plane.matrix_world.to_3x3()) @ np.array([0.0, 0.0, 1.0])
    np.testing.assert_allclose(np.abs(np.dot(gp_normal, plane_normal)), 1.0, atol=1e-6)
    offset = np.array(plane.matrix_world.translation) - np.array(obj.matrix_world.translation)
    assert np.dot(offset, gp_normal) == pytest.approx(actions.REFERENCE_GAP)


# ---- 9. long work off the main thread, and cancellable --------------------------------------------

def test_9_the_first_analysis_runs_on_the_worker_and_esc_cancels_it(bpy_clean, tmp_path):
    import cv2

    from fixtures.blender_scene import drawing_over

    big = np.full((3000, 4000, 3), 200, np.uint8)
    cv2.circle(big, (2000, 1500), 900, (200, 60, 40), -1)
    obj, layer = drawing_over(bpy, big, tmp_path / "big.png")
    artist = Artist(bpy, obj).start()
    artist.draw([line_stroke((2000, 1500), 0.8, 60)])
    status = artist.tick()
    assert status.startswith("Analysing the reference (4000 x 3000)")
    ctl = live.existing_controller(obj)
    assert ctl.cancel()                           # what Esc does while something computes
    artist.settle()
    assert obj.name in live.WATCHING              # the watcher keeps going
    artist.draw([line_stroke((2040, 1540), 0.8, 60)])
    assert artist.tick().startswith("Analysing the reference")   # and starts over


# ---- 10. saved state tells the truth --------------------------------------------------------------

def test_10_the_watch_flag_does_not_survive_a_reload(artist, tmp_path):
    suggested_on(artist)
    assert artist.status()["running"]
    path = str(tmp_path / "watching.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    obj = bpy.data.objects["Drawing"]
    assert not actions.panel_status(obj, 1)["running"]
    assert "running" not in obj.autostroke.bl_rna.properties.keys()


# ---- 11. a reopened file's suggestion can be edited ------------------------------------------------

def test_11_after_reopening_the_suggestion_is_editable(artist, tmp_path):
    n = suggested_on(artist)
    obj = reopen(bpy, tmp_path / "pending.blend")
    artist = Artist(bpy, obj).start()
    artist.settle()
    status = artist.status()
    assert status["suggested"] == n and status["exemplar"] == 6
    region = status["region_pixels"]
    assert bpy.ops.autostroke.expand_region(width=8.0) == {"FINISHED"}
    artist.settle()
    assert artist.status()["region_pixels"] > region
    obj.autostroke.spacing = 14.0                  # the slider works too
    artist.settle()
    assert 0 < artist.suggested() < 0.5 * n
    assert bpy.ops.autostroke.regenerate() == {"FINISHED"}


# ---- 12. disable and enable --------------------------------------------------------------------

def test_12_disabling_keeps_the_pending_suggestion_and_the_panel_true(artist):
    import autostroke_addon

    n = suggested_on(artist)
    autostroke_addon.unregister()
    try:
        assert preview_layer_name("Lines") in [l.name for l in artist.obj.data.layers]
    finally:
        autostroke_addon.register()
    obj = artist.obj
    status = actions.panel_status(obj, 1)
    assert status["suggested"] == n and status["exemplar"] == 6 and not status["running"]
    assert bpy.ops.autostroke.expand_region(width=4.0) == {"FINISHED"}
    assert bpy.ops.autostroke.accept() == {"FINISHED"}
    assert gpa.stroke_count(drawing_of(Artist(bpy, obj))) > 6 + n


# ---- 13. no stray suggestion after an accept ---------------------------------------------------------

def test_13_a_first_stroke_in_a_new_region_does_not_join_the_old_exemplar(artist):
    suggested_on(artist)
    assert bpy.ops.autostroke.accept() == {"FINISHED"}
    artist.settle()
    artist.draw(square_hatch(1))                   # far away, on the square
    artist.settle()
    assert artist.suggested() == 0
    artist.draw(square_hatch(2)[1:])               # a second one there: a repetition
    artist.settle()
    assert artist.suggested() > 20
    record = live.existing_controller(artist.obj).records[("Lines", 1)]
    assert len(record.pending.suggestion.exemplar) == 2


# ---- 14. the interface says what things do ----------------------------------------------------------

def test_14_every_operator_property_and_enum_item_is_described(bpy_clean):
    missing = []
    for name in dir(bpy.ops.autostroke):
        rna = getattr(bpy.ops.autostroke, name).get_rna_type()
        if not rna.description:
            missing.append(name)
        for prop in rna.properties:
            if prop.identifier == "rna_type" or prop.is_hidden:
                continue
            if not prop.description:
                missing.append(f"{name}.{prop.identifier}")
            if prop.type == "ENUM":
                missing += [f"{name}.{prop.identifier}.{item.identifier}"
                            for item in prop.enum_items if not item.description]
    settings = bpy.types.Object.bl_rna.properties["autostroke"].fixed_type
    missing += [p.identifier for p in settings.properties
                if p.identifier not in ("rna_type", "name") and not p.description]
    assert missing == []


def test_14_actions_grey_out_without_a_suggestion(scene):
    for name in ("accept", "accept_selected", "reject", "regenerate", "expand_region",
                 "edit_region", "bend_orientation"):
        assert not getattr(bpy.ops.autostroke, name).poll(), name
    assert bpy.ops.autostroke.suggest.poll()


def test_14_the_preview_colour_contrasts_with_the_reference(bpy_clean, tmp_path):
    import cv2

    from fixtures.blender_scene import drawing_over

    warm = np.full((128, 128, 3), (240, 120, 30), np.uint8)      # orange
    cv2.circle(warm, (64, 64), 40, (200, 90, 20), -1)
    obj, layer = drawing_over(bpy, warm, tmp_path / "warm.png")
    artist = Artist(bpy, obj).start()
    hatch(artist, hatch_row((50, 50), np.pi / 4, 6, 5.0, 8))
    tint = np.array(obj.data.layers[preview_layer_name("Lines")].tint_color)
    mean = warm.reshape(-1, 3).mean(axis=0) / 255
    assert np.linalg.norm(tint - mean) > 0.8


def test_saving_the_file_elsewhere_while_a_slider_regenerates_keeps_the_regeneration(
        artist, tmp_path):
    """Ctrl+S (a first save is a Save As) makes the reference's path relative to the new
    file; that is the same image: nothing computing is dropped, nothing analysed again."""
    suggested_on(artist)
    artist.obj.autostroke.spacing = 12.0
    assert artist.tick().startswith("Regenerating")
    (tmp_path / "shots").mkdir()
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "shots" / "hatch.blend"))
    assert bpy.data.images[0].filepath.startswith("//..")
    ctl = live.existing_controller(artist.obj)
    artist.tick()
    assert not any(j.what.startswith("Analysing") for j in ctl.jobs)
    artist.settle()
    record = ctl.records[("Lines", 1)]
    assert record.pending.suggestion.params.spacing == pytest.approx(12.0)
    assert artist.obj.autostroke.spacing == pytest.approx(12.0)
    hatch(artist, square_hatch(7))                  # a stroke drawn after the save suggests
    assert artist.suggested() > 20


@pytest.mark.parametrize("where", ["new layer", "new keyframe", "layer keyed by the paste",
                                   "keyframe made by the paste"])
def test_strokes_pasted_on_a_drawing_the_watcher_saw_empty_ask_for_a_suggestion(artist,
                                                                                 where):
    """Only strokes there at the watcher's first look are history: six strokes arriving at
    once (a paste) on a layer or keyframe the watcher had seen empty, or that the paste
    itself keyed (auto-keying), are new."""
    artist.settle()
    obj = artist.obj
    if "layer" in where:
        other = obj.data.layers.new("B")
        obj.data.layers.active = other
        keyed, frame = other, 1
    else:
        keyed, frame = obj.data.layers["Lines"], 5
        bpy.context.scene.frame_set(5)
    if "paste" not in where:
        keyed.frames.new(frame)
    artist.tick()
    if "paste" in where:
        keyed.frames.new(frame)
    artist.draw(hatch_disk())
    assert artist.settle().endswith("strokes suggested")
    assert artist.suggested() > 50


def test_the_status_counts_the_suggested_strokes_left_after_erasing_some(artist):
    n = suggested_on(artist)
    preview = artist.preview()
    preview.remove_strokes(indices=list(range(n // 2)))
    bpy.context.view_layer.update()
    left = n - n // 2
    assert artist.settle() == f"{left} strokes suggested (of {n} before erasing)"
    assert actions.panel_status(artist.obj, 1)["status"].startswith(f"{left} strokes")
    preview.remove_strokes(indices=list(range(left)))
    bpy.context.view_layer.update()
    assert "were erased" in artist.settle()


def test_a_suggestion_is_rejected_after_its_reference_plane_is_deleted(artist):
    obj = artist.obj
    suggested_on(artist)
    bpy.data.objects.remove(obj.autostroke.reference)
    bpy.context.view_layer.update()
    with pytest.raises(ControllerError, match="Set a reference image"):
        artist.tick()                                   # the watcher says why it waits
    assert bpy.ops.autostroke.reject() == {"FINISHED"}
    assert artist.suggested() == 0 and not actions.has_pending(obj, 1)
    assert gpa.stroke_count(drawing_of(artist)) == 6


def test_keyframes_looked_at_long_ago_let_their_sessions_go_and_come_back_from_the_file(
        artist, monkeypatch):
    """An animator's suggestions on many keyframes: past the budget, the oldest keyframes'
    worker state goes; looked at again, each suggestion is there and editable."""
    layer = artist.obj.data.layers["Lines"]
    counts = {1: suggested_on(artist)}
    one = live.existing_controller(artist.obj).worker_sessions[("Lines", 1)].mask_bytes
    assert one > 0
    monkeypatch.setattr(live, "SESSION_BUDGET", int(2.5 * one))
    for frame in (5, 9, 13):
        layer.frames.new(frame)
        bpy.context.scene.frame_set(frame)
        counts[frame] = suggested_on(artist, square_hatch() if frame % 2 else None)
    ctl = live.existing_controller(artist.obj)
    assert ("Lines", 1) not in ctl.records and ("Lines", 13) in ctl.records
    assert sum(s.mask_bytes for s in ctl.worker_sessions.values()) <= 2.5 * one + one
    bpy.context.scene.frame_set(1)
    artist.settle()
    assert artist.suggested() == counts[1] and actions.has_pending(artist.obj, 1)
    assert bpy.ops.autostroke.expand_region(width=6.0) == {"FINISHED"}
    artist.settle()
    assert artist.suggested() > counts[1]


def test_regenerations_on_one_keyframe_count_against_the_sessions_budget(artist,
                                                                        monkeypatch):
    layer = artist.obj.data.layers["Lines"]
    suggested_on(artist)
    ctl = live.existing_controller(artist.obj)
    one = ctl.worker_sessions[("Lines", 1)].mask_bytes
    monkeypatch.setattr(live, "SESSION_BUDGET", int(2.5 * one))
    layer.frames.new(5)
    bpy.context.scene.frame_set(5)
    suggested_on(artist, square_hatch())
    assert ("Lines", 1) in ctl.records
    for spacing in (7.0, 8.0, 9.0):              # each keeps its masks in the session
        artist.obj.autostroke.spacing = spacing
        artist.settle()
    assert ("Lines", 1) not in ctl.records and ("Lines", 5) in ctl.records


# ---- undo and redo, the way the artist presses them ------------------------------------------------

def test_undo_and_redo_of_an_accept_keep_the_record_true(artist):
    n = suggested_on(artist)
    bpy.ops.ed.undo_push(message="suggested")
    assert bpy.ops.autostroke.accept() == {"FINISHED"}
    bpy.ops.ed.undo_push(message="accepted")
    artist.settle()
    bpy.ops.ed.undo()
    artist.settle()
    assert gpa.stroke_count(drawing_of(artist)) == 6 and artist.suggested() == n
    assert artist.status()["exemplar"] == 6
    assert bpy.ops.autostroke.expand_region(width=6.0) == {"FINISHED"}   # editable again
    artist.settle()
    assert artist.suggested() > n
    bpy.ops.ed.undo_push(message="expanded")
    bpy.ops.ed.undo()
    bpy.ops.ed.redo()
    artist.settle()
    assert artist.suggested() > n
    assert gpa.stroke_count(drawing_of(artist)) == 6                  # never hidden


@pytest.mark.parametrize("edit", ["accept", "accept selected", "expand"])
def test_undo_in_edit_mode_keeps_the_suggestion_with_its_preview(artist, edit):
    """Accept Selected is used in Edit mode, where Ctrl+Z is Grease Pencil's own undo: it
    brings the preview's strokes back but not the data's saved suggestion."""
    from autostroke_addon import pending as saved_state

    bpy.ops.ed.undo_push(message="start")
    n = suggested_on(artist)
    bpy.ops.object.mode_set(mode="EDIT")
    bpy.ops.ed.undo_push(message="edit mode")
    if edit == "accept selected":
        keep = np.zeros(n, bool)
        keep[::2] = True
        gpa.select_strokes(artist.preview(), keep)
        assert bpy.ops.autostroke.accept_selected() == {"FINISHED"}
    elif edit == "accept":
        assert bpy.ops.autostroke.accept() == {"FINISHED"}
    else:
        assert bpy.ops.autostroke.expand_region(width=6.0) == {"FINISHED"}
    artist.settle()
    bpy.ops.ed.undo_push(message=edit)
    bpy.ops.ed.undo()
    artist.settle()
    obj = artist.obj
    record = live.existing_controller(obj).records[("Lines", 1)]
    assert artist.suggested() == n and record.pending is not None
    assert len(record.pending.suggestion) == n                  # the one the preview shows
    assert gpa.stroke_count(drawing_of(artist)) == 6
    saved = saved_state.read_saved(obj.data, "Lines", 1)
    assert saved is not None and saved.id == record.pending.id     # and so does the file
    assert actions.panel_status(obj, 1)["exemplar"] == 6
    assert bpy.ops.autostroke.expand_region(width=6.0) == {"FINISHED"}     # editable
    artist.settle()
    assert artist.suggested() > n


def _history_of(artist):
    ctl = live.existing_controller(artist.obj)
    session = ctl.worker_sessions[("Lines", 1)]
    return session.sigs, session.ac.autocompleted


def _assert_record_true(artist):
    """The record's snapshot and history are the drawing's, and so is the worker's."""
    drawing = drawing_of(artist)
    record = live.existing_controller(artist.obj).records[("Lines", 1)]
    buf = gpa.read_drawing(drawing)
    np.testing.assert_array_equal(record.positions, buf.positions())
    np.testing.assert_array_equal(record.offsets, buf.offsets)
    sigs = gpa.stroke_signatures(buf)
    np.testing.assert_array_equal(record.drawing_sigs, sigs)
    assert sorted(record.sigs.tolist()) == sorted(sigs.tolist())
    history, auto = _history_of(artist)
    assert sorted(history) == sorted(sigs.tolist())
    kinds = dict(zip(sigs.tolist(), gpa.stroke_kinds(drawing).tolist()))
    assert [kinds[s] == gpa.KIND_AUTOCOMPLETED for s in history] == auto


def test_the_look_after_an_accept_reads_no_drawing_and_the_history_follows(artist,
                                                                          monkeypatch):
    n = suggested_on(artist)
    assert bpy.ops.autostroke.accept() == {"FINISHED"}
    # the history grows only after the next look, so it never competes with that look
    history, _ = _history_of(artist)
    assert len(history) == 6
    reads = []
    for name in ("read_positions", "read_offsets", "read_drawing", "read_tail"):
        real = getattr(gpa, name)
        monkeypatch.setattr(gpa, name, lambda *a, _real=real, _name=name, **k:
                            reads.append(_name) or _real(*a, **k))
    artist.tick()
    assert reads == []                      # the accept's own write is not a change
    monkeypatch.undo()
    artist.settle()
    assert len(_history_of(artist)[0]) == 6 + n
    _assert_record_true(artist)
    # strokes drawn right after come after the accepted ones, in the worker too
    artist.draw([line_stroke((60, 200), 0.4, 10)])
    artist.settle()
    _assert_record_true(artist)


def test_an_accept_after_the_suggestion_was_redrawn_reads_none_of_the_artists_strokes(
        artist, monkeypatch):
    # the panel shows the suggestion's values; writing them updates the object, and the
    # redraw that follows must not make the accept read the artist's whole layer again
    suggested_on(artist)
    bpy.context.view_layer.update()                 # Blender's redraw after the write
    mine = drawing_of(artist).as_pointer()
    reads = []
    for name in ("read_positions", "read_offsets", "read_drawing", "read_tail"):
        real = getattr(gpa, name)
        monkeypatch.setattr(gpa, name, lambda d, *a, _real=real, _name=name, **k:
                            (d.as_pointer() == mine and reads.append(_name))
                            or _real(d, *a, **k))
    assert bpy.ops.autostroke.accept() == {"FINISHED"}
    assert reads == []
    monkeypatch.undo()
    artist.settle()
    _assert_record_true(artist)


@pytest.mark.parametrize("edit", [False, True])
def test_an_accept_of_an_untouched_preview_reads_none_of_it_and_an_edited_one_is_read(
        artist, monkeypatch, edit):
    # untouched since written, the preview's strokes come from the buffer they were
    # written from (a read would copy each attribute); once the data changed (here the
    # preview's radius, edited before the accept), from the preview itself
    n = suggested_on(artist)
    preview = artist.preview()
    radius = gpa.read_drawing(preview).point["radius"][1].copy()
    if edit:
        radius *= 1.5
        preview.attributes["radius"].data.foreach_set("value", radius)
    bpy.context.view_layer.update()
    seen = preview.as_pointer()
    reads = []
    fill, indices, offsets = gpa._attribute_fill, gpa.stroke_indices, gpa.read_offsets
    monkeypatch.setattr(gpa, "_attribute_fill", lambda d, name: (
        d.as_pointer() == seen and reads.append(name)) or fill(d, name))
    monkeypatch.setattr(gpa, "stroke_indices", lambda d: (
        d.as_pointer() == seen and reads.append("indices")) or indices(d))
    monkeypatch.setattr(gpa, "read_offsets", lambda d: (
        d.as_pointer() == seen and reads.append("offsets")) or offsets(d))
    assert bpy.ops.autostroke.accept() == {"FINISHED"}
    monkeypatch.undo()
    assert ("radius" in reads) if edit else reads == []
    drawing = drawing_of(artist)
    got = gpa.read_drawing(drawing).take(range(6, 6 + n))
    np.testing.assert_array_equal(got.point["radius"][1], radius)
    assert (gpa.stroke_kinds(drawing)[6:] == gpa.KIND_AUTOCOMPLETED).all()
    artist.settle()
    _assert_record_true(artist)


def test_an_edit_waiting_for_evaluation_before_an_accept_is_seen(artist):
    # the artist moves one of their strokes and accepts before Blender evaluated the move:
    # the accept evaluates it first, so the move is not taken for the accept's own write
    suggested_on(artist)
    drawing = drawing_of(artist)
    pos = gpa.read_positions(drawing).copy()
    pos[:4] += (0.01, 0.0, 0.02)                    # the first stroke's points
    drawing.attributes["position"].data.foreach_set("vector", pos.ravel())
    actions.accept(artist.obj, artist.frame)
    artist.settle()
    _assert_record_true(artist)


def test_an_accept_of_an_edited_preview_takes_the_edit(artist):
    # moving preview strokes before accepting: the accepted strokes are where the artist
    # put them, and the history holds them there (not the suggestion as written)
    n = suggested_on(artist)
    preview = artist.preview()
    pos = gpa.read_positions(preview).copy()
    pos[:, 0] += 0.003
    preview.attributes["position"].data.foreach_set("vector", pos.ravel())
    bpy.context.view_layer.update()
    assert bpy.ops.autostroke.accept() == {"FINISHED"}
    artist.settle()
    got = gpa.read_drawing(drawing_of(artist)).take(range(6, 6 + n)).positions()
    np.testing.assert_array_equal(got, pos)
    _assert_record_true(artist)


def test_a_session_of_strokes_accepts_and_erases_never_changes_the_artists_strokes(artist):
    obj = artist.obj
    suggested_on(artist)
    own = gpa.read_drawing(drawing_of(artist)).positions().copy()
    bpy.ops.autostroke.accept()
    artist.settle()
    suggested_on(artist, square_hatch(), at_least=20)
    bpy.ops.autostroke.reject()
    drawing = drawing_of(artist)
    kinds = gpa.stroke_kinds(drawing)
    auto = np.flatnonzero(kinds == gpa.KIND_AUTOCOMPLETED)
    gpa.remove_strokes(drawing, auto[:10])          # the artist erases a few accepted ones
    bpy.context.view_layer.update()
    artist.settle()
    buf = gpa.read_drawing(drawing_of(artist))
    manual = np.flatnonzero(gpa.stroke_kinds(drawing_of(artist)) == gpa.KIND_MANUAL)
    np.testing.assert_array_equal(buf.take(manual[:6]).positions(), own)
    assert len(manual) == 12
    ctl = live.existing_controller(obj)
    record = ctl.records[("Lines", 1)]
    assert len(record.sigs) == buf.count
    assert len(ctl.worker_sessions[("Lines", 1)].ac.history) == buf.count


# ---- a reference that moves: image sequences ---------------------------------------------------

def test_an_image_sequence_reference_follows_the_frame(bpy_clean, tmp_path):
    import cv2

    from autostroke_addon.reference_map import ReferenceMap, layer_to_world
    from fixtures.blender_scene import new_drawing
    from fixtures.scenes import disk

    shape = (192, 256)
    centres = {f: (70 + 12 * (f - 1), 96) for f in range(1, 11)}
    for f, c in centres.items():
        img = np.full(shape + (3,), 215, np.uint8)
        cv2.circle(img, c, 45, (40, 40, 200), -1)
        cv2.imwrite(str(tmp_path / f"plate_{f:04d}.png"), img)
    obj, layer = new_drawing(bpy)
    assert bpy.ops.autostroke.set_reference(
        filepath=str(tmp_path / "plate_0001.png")) == {"FINISHED"}
    image = image_of(obj.autostroke.reference)
    image.source = "SEQUENCE"
    image_user_of(obj.autostroke.reference).frame_duration = 10
    artist = Artist(bpy, obj).start()
    mapping = ReferenceMap.from_object(obj.autostroke.reference)

    def inside(frame, centre):
        pos = gpa.read_drawing(artist.preview()).positions()
        pix, _ = mapping.pixels_from_local(pos, layer_to_world(obj, layer))
        return disk(shape, centre, 45)[pix[:, 1].astype(int).clip(0, 191),
                                       pix[:, 0].astype(int).clip(0, 255)].mean()

    hatch(artist, hatch_row((centres[1][0] - 10, 90), np.pi / 4, 6, 5.0, 8))
    assert artist.suggested() > 30 and inside(1, centres[1]) > 0.97
    layer.frames.new(9)
    bpy.context.scene.frame_set(9)
    hatch(artist, hatch_row((centres[9][0] - 10, 90), np.pi / 4, 6, 5.0, 8))
    assert artist.suggested() > 30
    assert inside(9, centres[9]) > 0.97 and inside(9, centres[1]) < 0.6
    status = artist.status()
    assert status["exemplar"] == 6
    # the file the image names goes; the frames drawn on are still there. Headless, the
    # sequence's size comes from a file: from another of its frames then
    (tmp_path / "plate_0001.png").unlink()
    from autostroke_addon import reference_map
    reference_map._FILE_SIZES.clear()
    live.close_all()
    artist = Artist(bpy, obj).start()
    layer.frames.new(5)
    bpy.context.scene.frame_set(5)
    assert "no pixels" not in hatch(artist, hatch_row((centres[5][0] - 10, 90), np.pi / 4,
                                                      6, 5.0, 8))
    assert artist.suggested() > 30 and inside(5, centres[5]) > 0.97


# ---- 15. a region over the stroke limit ----------------------------------------------

def test_15_a_region_over_the_stroke_limit_is_filled_nearest_and_the_panel_says_so(
        artist, monkeypatch, tmp_path):
    import core.session
    import core.synthesis_steps
    # the whole square takes ~110 strokes (its hatch is 2.2 spacings apart along them)
    limit = 50
    monkeypatch.setattr(core.synthesis_steps, "MAX_STROKES", limit)
    monkeypatch.setattr(core.session, "MAX_STROKES", limit)
    hatch(artist, square_hatch())
    n = artist.suggested()
    # the limit holds on the estimate made before placing, as for every fill: what Poisson
    # sampling places is within a few percent of it
    assert 0.7 * limit <= n <= 1.1 * limit
    info = artist.status()
    assert "nearest your strokes" in info["status"], info
    assert any("draw on to fill the rest" in note for note in info["notes"]), info
    sug = live.existing_controller(artist.obj).records[("Lines", 1)].pending.suggestion
    assert sug.params.spacing == pytest.approx(6.0, rel=0.15)      # the spacing drawn
    # the slider regenerates the cut suggestion on the part kept, rather than refusing
    artist.obj.autostroke.spacing = 7.0
    assert artist.tick().startswith("Regenerating")
    artist.settle()
    assert 0 < artist.suggested() <= 1.1 * limit
    assert "nearest your strokes" in artist.status()["status"]
    # reopened, the suggestion says the same, and the slider back at 6 px fills the part
    # kept again instead of refusing the whole region
    notes = artist.status()["notes"]
    obj = reopen(bpy, tmp_path / "cut.blend")
    artist = Artist(bpy, obj).start()
    artist.settle()
    assert "nearest your strokes" in artist.status()["status"]
    assert artist.status()["notes"] == notes
    obj.autostroke.spacing = 6.0
    artist.settle()
    assert 0.7 * limit <= artist.suggested() <= 1.1 * limit


# ---- 16. a suggestion goes, hides and moves with its layer and keyframe ---------------------------

def test_16_a_deleted_keyframe_takes_its_suggestion_along(artist):
    obj = artist.obj
    layer = obj.data.layers["Lines"]
    n = suggested_on(artist)
    assert bpy.ops.autostroke.accept() == {"FINISHED"}
    layer.frames.new(5)
    bpy.context.scene.frame_set(5)
    m = suggested_on(artist, square_hatch(), at_least=20)
    layer.frames.remove(5)
    bpy.context.view_layer.update()
    artist.settle()
    # frame 1's drawing shows at 5 again, and no suggestion of the deleted keyframe over it
    assert artist.suggested() == 0 and not actions.has_pending(obj, 5)
    assert gpa.stroke_count(gpa.drawing_at(layer, 5)) == 6 + n
    preview = obj.data.layers[preview_layer_name("Lines")]
    assert sorted(f.frame_number for f in preview.frames) == [1]
    from autostroke_addon import pending as saved_state
    assert saved_state.read_saved(obj.data, "Lines", 5) is None
    assert m > 20


def suggested_then_renamed(artist, name: str) -> int:
    """A suggestion on "Lines", then the layer renamed ``name`` and the watcher run."""
    n = suggested_on(artist)
    artist.obj.data.layers["Lines"].name = name
    bpy.context.view_layer.update()
    artist.settle()
    return n


def test_16_a_renamed_layer_keeps_its_suggestion_and_a_deleted_one_takes_it_along(artist):
    from autostroke_addon import pending as saved_state

    obj = artist.obj
    n = suggested_then_renamed(artist, "Ink")
    # the preview and the saved suggestion go along under the new name, still pending
    assert [p.name for p in obj.data.layers if p.name.startswith(live.PREVIEW_PREFIX)] == \
        [preview_layer_name("Ink")]
    assert artist.suggested("Ink") == n and actions.has_pending(obj, 1)
    assert saved_state.read_saved(obj.data, "Lines", 1) is None
    assert saved_state.read_saved(obj.data, "Ink", 1) is not None
    hatch(artist, square_hatch())                    # drawing on goes on under the new name
    assert artist.suggested("Ink") > 20
    keep = obj.data.layers.new("Other")
    keep.frames.new(1)
    obj.data.layers.remove(obj.data.layers["Ink"])
    obj.data.layers.active = keep
    bpy.context.view_layer.update()
    artist.settle()
    assert not [p for p in obj.data.layers if p.name.startswith(live.PREVIEW_PREFIX)]


def test_16_a_rename_the_watcher_did_not_see_is_found_by_the_layers_strokes(artist,
                                                                           tmp_path):
    """Renamed before the watcher looked (in a reopened file before Autocomplete starts, or
    an undo back to the step of the rename): the preview and its saved suggestion find
    their layer by the strokes it holds, rather than being deleted as a deleted layer's."""
    from autostroke_addon import pending as saved_state
    from fixtures.blender_scene import reopen

    n = suggested_on(artist)
    obj = reopen(bpy, tmp_path / "renamed.blend")
    obj.data.layers["Lines"].name = "Ink"
    bpy.context.view_layer.update()
    artist = Artist(bpy, obj).start()
    artist.settle()
    assert artist.suggested("Ink") == n and actions.has_pending(artist.obj, 1)
    assert saved_state.read_saved(artist.obj.data, "Ink", 1) is not None
    bpy.ops.ed.undo_push(message="watching")
    artist.obj.data.layers["Ink"].name = "Shade"
    bpy.ops.ed.undo_push(message="renamed")        # Blender's step, before the watcher looks
    bpy.context.view_layer.update()
    artist.settle()
    bpy.data.objects.new("Other", None)
    bpy.ops.ed.undo_push(message="other")
    bpy.ops.ed.undo()
    artist.settle()
    assert artist.suggested("Shade") == n and actions.has_pending(artist.obj, 1)


def test_16_a_suggestion_renamed_with_its_layer_is_accepted_and_undone_there(artist):
    obj = artist.obj
    n = suggested_then_renamed(artist, "Ink")
    layer = obj.data.layers["Ink"]
    bpy.ops.ed.undo_push(message="renamed")
    assert bpy.ops.autostroke.accept() == {"FINISHED"}
    bpy.ops.ed.undo_push(message="accepted")
    assert gpa.stroke_count(layer.frames[0].drawing) == 6 + n
    assert artist.suggested("Ink") == 0
    artist.settle()
    bpy.ops.ed.undo()
    artist.settle()
    layer = artist.obj.data.layers["Ink"]
    assert gpa.stroke_count(layer.frames[0].drawing) == 6 and artist.suggested("Ink") == n


def test_16_a_preview_layer_deleted_by_hand_leaves_nothing_pending(artist):
    obj = artist.obj
    suggested_on(artist)
    assert artist.status()["suggested"] > 50
    obj.data.layers.remove(obj.data.layers[preview_layer_name("Lines")])
    bpy.context.view_layer.update()
    artist.settle()
    assert artist.status()["suggested"] == 0 and not actions.has_pending(obj, 1)
    from autostroke_addon import pending as saved_state
    assert saved_state.read_saved(obj.data, "Lines", 1) is None
    hatch(artist, square_hatch())                  # and the next strokes suggest again
    assert artist.suggested() > 20


def test_16_a_drawing_scaled_to_zero_is_a_sentence_and_keeps_its_suggestion(artist):
    obj = artist.obj
    n = suggested_on(artist)
    obj.scale = (1.0, 0.0, 1.0)
    bpy.context.view_layer.update()
    for _ in range(3):                               # the modal shows it as its status
        with pytest.raises(ControllerError, match="zero scale on an axis"):
            artist.tick()
    assert not live.existing_controller(obj).jobs      # nothing queued again and again
    obj.scale = (1.0, 1.0, 1.0)
    bpy.context.view_layer.update()
    artist.settle()
    assert artist.suggested() == n and actions.has_pending(obj, 1)


def test_16_hiding_a_layer_hides_its_suggestion_and_moving_it_moves_the_suggestion(scene,
                                                                                  artist):
    obj = artist.obj
    layer = obj.data.layers["Lines"]
    n = suggested_on(artist)
    preview = obj.data.layers[preview_layer_name("Lines")]
    layer.hide = True
    bpy.context.view_layer.update()                  # as Blender does before the next tick
    with pytest.raises(ControllerError, match="locked or hidden"):
        artist.tick()
    assert preview.hide
    layer.hide = False
    bpy.context.view_layer.update()
    artist.settle()
    assert not preview.hide and artist.suggested() == n
    # the drawing moves over the blue square: the preview moves along, and the next
    # suggestion comes from what the strokes are over now
    layer.translation = (100 * 2.0 / 256, 0.0, 0.0)      # 100 reference pixels right
    bpy.context.view_layer.update()
    artist.settle()
    assert tuple(preview.translation) == pytest.approx(tuple(layer.translation))
    # its region was where the strokes were: withdrawn, said so
    assert artist.suggested() == 0 and "layer moved" in artist.status()["status"]
    assert bpy.ops.autostroke.suggest() == {"FINISHED"}
    artist.settle()
    sug = live.existing_controller(obj).records[("Lines", 1)].pending.suggestion
    square = scene[3]
    cents = np.array([s.centroid for s in sug.strokes]).astype(int)
    assert square[cents[:, 1], cents[:, 0]].mean() > 0.9


# ---- 17. objects renamed or deleted ---------------------------------------------------------------

def test_17_a_renamed_object_keeps_its_watcher_and_its_suggestion(artist):
    obj = artist.obj
    n = suggested_on(artist)
    uid = obj.session_uid
    obj.name = "Sketch"
    artist.obj_name = "Sketch"
    # what the modal does on its next timer event: find its object by identity
    assert live.watched_object("Drawing", uid) == obj
    assert "Sketch" in live.WATCHING and "Drawing" not in live.WATCHING
    artist.settle()
    assert artist.status()["suggested"] == n and artist.status()["running"]
    assert bpy.ops.autostroke.accept() == {"FINISHED"}
    assert gpa.stroke_count(drawing_of(artist)) == 6 + n


def test_17_a_new_object_named_as_a_deleted_one_starts_afresh(scene, artist, tmp_path):
    from fixtures.blender_scene import drawing_over
    from fixtures.scenes import regions_scene

    obj = artist.obj
    suggested_on(artist)
    bpy.data.objects.remove(obj)
    new, _ = drawing_over(bpy, regions_scene()[0], tmp_path / "again.png")
    new.name = "Drawing"
    assert new.name == "Drawing"
    info = actions.panel_status(new, 1)
    assert info["suggested"] == 0 and info["exemplar"] == 0 and not info["running"]
    assert live.existing_controller(new) is None


def test_17_a_rename_onto_a_deleted_objects_name_keeps_the_renamed_ones_watcher(scene):
    obj = scene[0]
    gp2 = gpa.grease_pencil_data().new("D2")
    other = bpy.data.objects.new("Other", gp2)
    bpy.context.scene.collection.objects.link(other)
    gp2.layers.new("Lines").frames.new(1)
    other.autostroke.reference = obj.autostroke.reference
    actions.start_watching(other)                    # its controller comes first
    actions.start_watching(obj)
    kept, uid = live.existing_controller(other), other.session_uid
    bpy.data.objects.remove(obj)
    other.name = "Drawing"
    assert live.watched_object("Other", uid) == other
    assert live.existing_controller(other) is kept and "Drawing" in live.WATCHING


# ---- 18. animated objects, redo ---------------------------------------------------------------------

def test_18_an_animated_object_keeps_its_suggestion_and_accepted_style_across_frames(artist,
                                                                                     tmp_path):
    from autostroke_addon import pending as saved_state

    obj = artist.obj
    obj.location = (0, 0, 0)
    obj.keyframe_insert("location", frame=1)
    obj.location = (0.05, 0, 0)
    obj.keyframe_insert("location", frame=10)
    bpy.context.scene.frame_set(1)
    n = suggested_on(artist)
    bpy.context.scene.frame_set(2)                   # the same drawing held, the object moved
    artist.tick()
    assert artist.suggested() == n and actions.has_pending(obj, 2)
    assert bpy.ops.autostroke.accept() == {"FINISHED"}
    artist.settle()
    assert saved_state.read_saved(obj.data, "Lines", 1, saved_state.ACCEPTED) is not None
    assert bpy.ops.autostroke.export_style(filepath=str(tmp_path / "s.npz")) == {"FINISHED"}


def test_18_redo_puts_the_panel_back_in_step_with_the_suggestion(artist):
    from autostroke_addon import properties

    obj = artist.obj
    suggested_on(artist)
    bpy.ops.ed.undo_push(message="suggested")
    properties.defer_regeneration = True
    try:
        obj.autostroke.spacing = 12.0                # the drag: Blender pushes its step now
        bpy.ops.ed.undo_push(message="spacing")
        properties.regenerate_waiting()
        artist.settle()
    finally:
        properties.defer_regeneration = None
        properties._waiting.clear()
    record = lambda: live.existing_controller(artist.obj).records[("Lines", 1)]  # noqa: E731
    bpy.ops.ed.undo()
    artist.settle()
    bpy.ops.ed.redo()
    artist.settle()
    made = record().pending.suggestion.params.spacing
    assert artist.obj.autostroke.spacing == pytest.approx(made, rel=1e-4)


def test_7_a_plate_of_the_same_name_from_another_shot_withdraws_the_suggestion(artist,
                                                                              tmp_path):
    import cv2

    obj = artist.obj
    suggested_on(artist)
    other = tmp_path / "shot_020" / "reference.png"
    other.parent.mkdir()
    cv2.imwrite(str(other), np.full((256, 256, 3), 90, np.uint8))
    image = image_of(obj.autostroke.reference)
    image.filepath = str(other)                      # Image > Replace
    image.reload()
    artist.settle()
    assert artist.suggested() == 0 and not actions.has_pending(obj, 1)


def test_7_two_files_of_one_name_make_two_planes_each_with_its_picture(bpy_clean, tmp_path):
    import cv2

    from fixtures.blender_scene import new_drawing

    obj, _ = new_drawing(bpy)
    for shade, folder in ((50, "a"), (200, "b")):
        (tmp_path / folder).mkdir()
        cv2.imwrite(str(tmp_path / folder / "reference.png"), np.full((32, 32, 3), shade,
                                                                     np.uint8))
    assert bpy.ops.autostroke.set_reference(
        filepath=str(tmp_path / "a" / "reference.png")) == {"FINISHED"}
    first = obj.autostroke.reference
    assert bpy.ops.autostroke.set_reference(
        filepath=str(tmp_path / "b" / "reference.png")) == {"FINISHED"}
    second = obj.autostroke.reference
    from pathlib import Path
    assert Path(image_of(first).filepath).parent.name == "a"
    assert Path(image_of(second).filepath).parent.name == "b"


def test_8_a_failure_reading_the_strokes_is_not_retried_until_the_drawing_changes(
        artist, monkeypatch):
    # a bug in reading strokes on the worker (here injected into the mapping) used to be
    # read again on every tick: ten failures and ten printed tracebacks a second
    import threading

    from autostroke_addon import reference_map

    hatch(artist, hatch_disk()[:3])
    calls = []
    working = reference_map.ReferenceMap.pixels_from_local

    def failing(self, *args, **kwargs):
        if threading.current_thread() is not threading.main_thread():
            calls.append(1)
            raise RuntimeError("injected failure")
        return working(self, *args, **kwargs)

    monkeypatch.setattr(reference_map.ReferenceMap, "pixels_from_local", failing)
    artist.draw(hatch_disk()[3:4])
    for _ in range(10):
        status = artist.settle()
    assert len(calls) == 1
    assert "could not finish" in status and "injected failure" in status
    # nor does a tick read the layer again while nothing changes
    reads = []
    read_positions = gpa.read_positions
    monkeypatch.setattr(gpa, "read_positions", lambda d: reads.append(1) or read_positions(d))
    live.existing_controller(artist.obj).dirty = True     # an update elsewhere
    for _ in range(5):
        artist.tick()
    assert len(reads) <= 1
    monkeypatch.setattr(gpa, "read_positions", read_positions)
    # an action the artist asks for tries again (and fails again, saying so)
    assert bpy.ops.autostroke.suggest() == {"FINISHED"}     # the watcher writes it
    assert "injected failure" in artist.settle()
    assert len(calls) == 2
    monkeypatch.setattr(reference_map.ReferenceMap, "pixels_from_local", working)
    # the next stroke reads the drawing afresh and asks for a suggestion, as any stroke
    before = live.existing_controller(artist.obj).records[("Lines", 1)].pending
    artist.draw(hatch_disk()[4:5])
    assert "suggested" in artist.settle()
    assert artist.suggested() > 50
    pending = live.existing_controller(artist.obj).records[("Lines", 1)].pending
    assert pending is not before and len(pending.exemplar_sigs) == 5


def test_8_undoing_a_stroke_brings_back_the_step_before_it_without_a_new_suggestion(
        artist):
    # after Accept Selected there is no suggestion; a stroke drawn then brings one, and
    # undoing the stroke must bring back the state before it, not a suggestion from the
    # strokes left
    n = suggested_on(artist)
    bpy.ops.ed.undo_push(message="suggested")
    keep = np.zeros(n, bool)
    keep[::3] = True
    gpa.select_strokes(artist.preview(), keep)
    assert bpy.ops.autostroke.accept_selected() == {"FINISHED"}
    artist.settle()
    bpy.ops.ed.undo_push(message="accepted")
    before = gpa.stroke_count(drawing_of(artist))
    assert artist.suggested() == 0
    artist.draw([hatch_row((80, 85), np.pi / 4, 7, 6.0, 10)[-1]])
    artist.settle()
    bpy.ops.ed.undo_push(message="drew")
    assert artist.suggested() > 0
    bpy.ops.ed.undo()
    artist.settle()
    assert gpa.stroke_count(drawing_of(artist)) == before
    assert artist.suggested() == 0 and not actions.has_pending(artist.obj, 1)


@pytest.fixture()
def two_keyframes(artist, monkeypatch):
    """Suggestions on keyframes 1 and 5 of "Lines"; slider changes wait for the slider to
    rest (``properties.regenerate_waiting`` fires the timer), as with a window."""
    from autostroke_addon import properties

    monkeypatch.setattr(properties, "defer_regeneration", True)
    hatch(artist, hatch_disk())
    artist.layer().frames.new(5)
    bpy.context.scene.frame_set(5)
    hatch(artist, square_hatch())
    bpy.context.scene.frame_set(1)
    artist.settle()
    yield artist
    properties._waiting.clear()


def test_8_the_panel_shows_a_suggestions_values_again_after_a_keyframe_without_one(
        two_keyframes):
    from autostroke_addon import properties

    artist = two_keyframes
    obj = artist.obj
    made = obj.autostroke.spacing
    artist.layer().frames.new(10)
    bpy.context.scene.frame_set(10)                      # nothing suggested here
    artist.settle()
    obj.autostroke.spacing = 20.0
    properties.regenerate_waiting()
    artist.settle()
    bpy.context.scene.frame_set(1)
    artist.settle()
    assert obj.autostroke.spacing == pytest.approx(made, rel=1e-4)
    # and the value set on frame 10 does not leak into frame 1's next change
    obj.autostroke.lightness_coeff = 0.01
    properties.regenerate_waiting()
    artist.settle()
    record = live.existing_controller(obj).records[("Lines", 1)]
    assert record.pending.suggestion.params.spacing == pytest.approx(made, rel=1e-4)


def test_8_a_refusal_is_said_on_its_keyframe_until_the_artist_moves_on(two_keyframes):
    from autostroke_addon import properties

    artist = two_keyframes
    artist.obj.autostroke.spacing = 0.5
    properties.regenerate_waiting()
    assert "at least 1 px" in artist.settle()
    bpy.context.scene.frame_set(5)
    assert artist.settle().endswith("strokes suggested")       # not frame 1's refusal
    bpy.context.scene.frame_set(1)
    assert artist.settle().endswith("strokes suggested")


def test_8_undoing_an_erase_brings_back_the_suggestion_of_the_step_undone_to(
        two_keyframes):
    from autostroke_addon import properties

    artist = two_keyframes
    obj = artist.obj
    obj.autostroke.spacing = 9.0                         # tuned by the artist
    properties.regenerate_waiting()
    artist.settle()
    n = artist.suggested()
    bpy.ops.ed.undo_push(message="tuned")
    gpa.remove_strokes(drawing_of(artist), [0, 1, 2, 3])  # four exemplar strokes erased
    bpy.context.view_layer.update()
    artist.settle()
    bpy.ops.ed.undo_push(message="erased")
    bpy.ops.ed.undo()
    artist.settle()
    obj = artist.obj                                     # undo made the data anew
    record = live.existing_controller(obj).records[("Lines", 1)]
    assert artist.suggested() == n
    assert record.pending.suggestion.params.spacing == pytest.approx(9.0)
    assert obj.autostroke.spacing == pytest.approx(9.0)


def test_8_redoing_a_stroke_asks_for_its_suggestion(artist):
    # Blender records a stroke's undo step before the watcher writes its suggestion: the
    # redone step holds the stroke and the suggestion from before it
    strokes = hatch_row((80, 85), np.pi / 4, 7, 6.0, 10)
    hatch(artist, strokes[:6])
    bpy.ops.ed.undo_push(message="six")
    artist.draw([strokes[6]])
    bpy.ops.ed.undo_push(message="seventh")
    artist.settle()
    bpy.ops.ed.undo()
    artist.settle()
    bpy.ops.ed.redo()
    artist.settle()
    record = live.existing_controller(artist.obj).records[("Lines", 1)]
    assert gpa.stroke_count(drawing_of(artist)) == 7
    assert len(record.pending.exemplar_sigs) == 7


@pytest.fixture()
def two_layers(artist, monkeypatch):
    """Suggestions on "Lines" and "L2" at frame 1, "Lines" active; slider changes wait for
    the slider to rest (``properties.regenerate_waiting`` fires the timer)."""
    from autostroke_addon import properties

    monkeypatch.setattr(properties, "defer_regeneration", True)
    hatch(artist, hatch_disk())
    second = artist.obj.data.layers.new("L2")
    second.frames.new(1)
    artist.obj.data.layers.active = second
    hatch(artist, square_hatch())
    artist.obj.data.layers.active = artist.obj.data.layers["Lines"]
    artist.settle()
    yield artist
    properties._waiting.clear()


def _spacing_on(artist, layer):
    return live.existing_controller(artist.obj).records[
        (layer, 1)].pending.suggestion.params.spacing


def test_8_a_slider_change_follows_its_layer_renamed_before_the_slider_rests(two_layers):
    from autostroke_addon import properties

    artist = two_layers
    obj = artist.obj
    other = _spacing_on(artist, "L2")
    obj.autostroke.spacing = 14.0
    obj.data.layers.active = obj.data.layers["L2"]
    artist.tick()
    obj.data.layers["Lines"].name = "Ink"
    again = properties.regenerate_waiting()     # Ink's suggestion is being read back...
    artist.settle()
    if again:
        properties.regenerate_waiting()         # ...and the timer comes round again
        artist.settle()
    assert _spacing_on(artist, "L2") == pytest.approx(other)     # not L2's change
    obj.data.layers.active = obj.data.layers["Ink"]
    artist.settle()
    assert _spacing_on(artist, "Ink") == pytest.approx(14.0)


def test_8_a_refusal_made_before_a_layer_switch_is_said_back_on_its_layer(two_layers):
    from autostroke_addon import properties

    artist = two_layers
    obj = artist.obj
    obj.autostroke.spacing = 0.5
    obj.data.layers.active = obj.data.layers["L2"]
    artist.tick()
    properties.regenerate_waiting()
    assert artist.settle().endswith("strokes suggested")         # L2's own state
    obj.data.layers.active = obj.data.layers["Lines"]
    assert "at least 1 px" in artist.settle()


def test_8_undoing_the_erase_of_a_stroke_outside_the_exemplar_keeps_the_suggestion(artist):
    artist.draw([line_stroke((150, 150), 0.0, 60.0, 12)])      # a long line first
    artist.settle()
    hatch(artist, hatch_disk())
    record = lambda: live.existing_controller(artist.obj).records[("Lines", 1)]  # noqa
    shown, n = record().pending.id, artist.suggested()
    bpy.ops.ed.undo_push(message="suggested")
    gpa.remove_strokes(drawing_of(artist), [0])                 # the line goes
    bpy.context.view_layer.update()
    artist.settle()
    assert record().pending.id == shown                         # not the exemplar's
    bpy.ops.ed.undo_push(message="erased")
    bpy.ops.ed.undo()
    artist.settle()
    assert record().pending.id == shown and artist.suggested() == n
