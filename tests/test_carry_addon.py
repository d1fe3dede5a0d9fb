"""Carrying a keyframe's fill along a reference sequence, and importing a farm's shot, in
real Blender: keyframes written, the artist's strokes kept, one undo step, cancel."""

import time

import numpy as np
import pytest

pytestmark = pytest.mark.blender

bpy = pytest.importorskip("bpy")

from autostroke_addon import actions, carry, live  # noqa: E402
from autostroke_addon import gp_adapter as gpa  # noqa: E402
from autostroke_addon.reference_map import (ReferenceMap, image_of, image_user_of,  # noqa: E402
                                            layer_to_world)
from autostroke_addon.live import preview_layer_name  # noqa: E402
from fixtures.blender_scene import Artist, new_drawing  # noqa: E402
from fixtures.scenes import hatch_row, line_stroke  # noqa: E402

SIZE = 256
FRAMES = 10


@pytest.fixture()
def shot(bpy_clean, tmp_path):
    """The moving cut-out shot as a PNG sequence reference, and a pending batch fill of
    the cut-out (exemplar: a hatch on it, region: a scissors loop around it)."""
    import cv2

    from fixtures.sequences import moving_sequence

    seq = moving_sequence("object", n_frames=48, size=SIZE)     # the shot's pace
    seq.write_pngs(tmp_path, "plate_{:04d}.png")
    obj, layer = new_drawing(bpy)
    assert bpy.ops.autostroke.set_reference(
        filepath=str(tmp_path / "plate_0001.png")) == {"FINISHED"}
    image_of(obj.autostroke.reference).source = "SEQUENCE"
    image_user_of(obj.autostroke.reference).frame_duration = 48
    artist = Artist(bpy, obj).start()
    mask = seq.mask(1)
    ys, xs = np.nonzero(mask)
    c = (xs.mean(), ys.mean())
    for stroke in hatch_row((c[0] - 12, c[1] - 8), 0.7, 6, 6.0, 10):
        artist.draw([stroke])
        artist.tick()
    artist.settle()
    gpa.select_strokes(layer.frames[0].drawing, np.ones(6, bool))
    contour = max(cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_NONE)[0], key=len).reshape(-1, 2)
    loop = [{"name": "", "co": (float(x), float(y))} for x, y in contour[::12]]
    obj.autostroke.spacing = 6.0
    assert bpy.ops.autostroke.batch_fill(region="SCISSORS", points=loop) == {"FINISHED"}
    artist.settle()                                # the watcher runs: results come later
    record = live.existing_controller(obj).records[("Lines", 1)]
    assert record.pending.suggestion.params.spacing == pytest.approx(6.0)
    assert artist.suggested() > 100
    return artist, tmp_path, seq


def inside_share(obj, layer, frame, seq):
    d = gpa.drawing_at(layer, frame)
    kinds = gpa.stroke_kinds(d)
    buf = gpa.read_drawing(d).take(np.flatnonzero(kinds == gpa.KIND_AUTOCOMPLETED))
    pos = buf.positions()
    pix, _ = ReferenceMap.from_object(obj.autostroke.reference).pixels_from_local(
        pos, layer_to_world(obj, layer))
    cents = np.array([pix[a:b].mean(axis=0) for a, b in zip(buf.offsets[:-1], buf.offsets[1:])])
    import cv2

    mask = cv2.dilate(seq.mask(frame).astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    return mask[cents[:, 1].astype(int).clip(0, SIZE - 1),
                cents[:, 0].astype(int).clip(0, SIZE - 1)].mean()


def test_a_carry_follows_a_reference_plane_keyed_to_move(shot):
    artist, _, seq = shot
    obj, layer = artist.obj, artist.layer()
    plane = obj.autostroke.reference
    scene = bpy.context.scene
    x = plane.location.x
    plane.keyframe_insert("location", index=0, frame=1)
    plane.location.x = x + 0.3                          # a third of the plane's width
    plane.keyframe_insert("location", index=0, frame=8)
    scene.frame_set(1)
    assert bpy.ops.autostroke.carry_to_frames(frame_start=1, frame_end=8) == {"FINISHED"}
    assert scene.frame_current == 1                      # the frame the artist was on
    assert actions.has_pending(obj, 1)                   # and its suggestion is kept
    for frame in (2, 5, 8):
        scene.frame_set(frame)                           # the plane where it is then
        assert inside_share(obj, layer, frame, seq) > 0.95, frame
    # a shot from the farm lands on the plane where it is on each frame too
    from core import shotfiles
    from core.animation import Style, iter_carry
    from core.sequence import ImageSequence
    scene.frame_set(1)
    ctl = live.existing_controller(obj)
    session = ctl.worker_sessions[("Lines", 1)]
    style = Style.from_suggestion(session.base(ctl.records[("Lines", 1)].pending.id),
                                  session.ac.history, 1)
    for result in iter_carry(style, ImageSequence(seq_path(obj)), range(2, 9)):
        shotfiles.write_frame(seq_path(obj).parent / "farm", result)
    farm = obj.data.layers.new("Farm")
    obj.data.layers.active = farm
    assert bpy.ops.autostroke.import_shot(
        directory=str(seq_path(obj).parent / "farm")) == {"FINISHED"}
    for frame in (5, 8):
        scene.frame_set(frame)
        assert inside_share(obj, farm, frame, seq) > 0.95, frame
    # what the artist moved at the current frame without keying it stays moved
    scene.frame_set(1)
    plane.location.y += 0.01
    moved = tuple(plane.location)
    carry._placements_per_frame(ctl, obj, layer, 0.0, plane, [2, 5])
    assert tuple(plane.location) == pytest.approx(moved) and scene.frame_current == 1


def seq_path(obj):
    from pathlib import Path
    return Path(bpy.path.abspath(image_of(obj.autostroke.reference).filepath))


def test_a_keyframe_duplicated_from_the_source_gets_the_carried_fill_once(shot):
    from fixtures.blender_scene import draw_strokes

    artist, _, seq = shot
    obj, layer = artist.obj, artist.layer()
    assert bpy.ops.autostroke.accept() == {"FINISHED"}
    artist.settle()
    source = gpa.stroke_count(layer.frames[0].drawing)
    layer.frames.copy(1, 5)                             # Duplicate, to block the pose
    draw_strokes(obj, layer, [line_stroke((20, 20), 0.3, 12)],
                 drawing=gpa.drawing_at(layer, 5))      # and the artist drew on it
    bpy.context.view_layer.update()
    assert bpy.ops.autostroke.carry_to_frames(frame_start=1, frame_end=6) == {"FINISHED"}
    five, six = gpa.drawing_at(layer, 5), gpa.drawing_at(layer, 6)
    kinds = gpa.stroke_kinds(five)
    # the copy of frame 1's fill and exemplar gave way to the carried fill: one hatch
    assert (kinds == gpa.KIND_MANUAL).sum() == 1                  # the artist's new line
    assert abs(gpa.stroke_count(five) - 1 - gpa.stroke_count(six)) <= 0.05 * source
    assert inside_share(obj, layer, 5, seq) > 0.95


def test_a_shot_imported_into_an_empty_layer_keeps_the_exemplars_material(shot):
    from core import shotfiles
    from core.animation import Style, iter_carry
    from core.sequence import ImageSequence

    artist, tmp, _ = shot
    obj = artist.obj
    ctl = live.existing_controller(obj)
    session = ctl.worker_sessions[("Lines", 1)]
    style = Style.from_suggestion(session.base(ctl.records[("Lines", 1)].pending.id),
                                  session.ac.history, 1)
    for result in iter_carry(style, ImageSequence(tmp / "plate_0001.png"), range(2, 4)):
        shotfiles.write_frame(tmp / "farm", result)
    farm = obj.data.layers.new("Farm")
    obj.data.layers.active = farm
    assert bpy.ops.autostroke.import_shot(directory=str(tmp / "farm")) == {"FINISHED"}
    for frame in (2, 3):
        drawing = gpa.drawing_at(farm, frame)
        # the exemplar's material (the drawing's second), not the layer's first
        assert set(gpa.curve_values(drawing, "material_index", 0).tolist()) == {1}


def test_carry_writes_keyframes_that_follow_the_subject(shot):
    artist, _, seq = shot
    obj, layer = artist.obj, artist.layer()
    own = gpa.read_drawing(layer.frames[0].drawing).positions().copy()
    layer.frames.new(5)                                 # the artist keyed frame 5 already
    artist.draw([line_stroke((240, 20), 0.3, 10)], drawing=gpa.drawing_at(layer, 5))
    bpy.context.scene.frame_set(1)
    assert bpy.ops.autostroke.carry_to_frames(frame_start=1, frame_end=FRAMES) == {"FINISHED"}
    numbers = sorted(f.frame_number for f in layer.frames)
    assert numbers == list(range(1, FRAMES + 1))
    for f in range(2, FRAMES + 1):
        assert inside_share(obj, layer, f, seq) > 0.9, f
    # the source keyframe is untouched; frame 5 keeps the artist's stroke
    np.testing.assert_array_equal(gpa.read_drawing(layer.frames[0].drawing).positions(), own)
    d5 = gpa.drawing_at(layer, 5)
    assert (gpa.stroke_kinds(d5) == gpa.KIND_MANUAL).sum() == 1
    # strokes persist: most of frame 3's tracks are frame 4's too
    ids = {f: set(gpa.curve_values(gpa.drawing_at(layer, f), carry.TRACK_ATTRIBUTE, -1)
                  .tolist()) - {-1} for f in (3, 4)}
    assert len(ids[3] & ids[4]) > 0.8 * len(ids[3])
    # carrying again replaces the carried strokes, never adds a second copy
    n4 = gpa.stroke_count(gpa.drawing_at(layer, 4))
    assert bpy.ops.autostroke.carry_to_frames(frame_start=4, frame_end=4) == {"FINISHED"}
    assert gpa.stroke_count(gpa.drawing_at(layer, 4)) == pytest.approx(n4, rel=0.1)


def test_one_undo_step_takes_the_whole_range_back(shot):
    artist, _, seq = shot
    layer = artist.layer()
    bpy.ops.ed.undo_push(message="before carry")
    assert bpy.ops.autostroke.carry_to_frames(frame_start=2, frame_end=6) == {"FINISHED"}
    bpy.ops.ed.undo_push(message="carried")
    assert len(artist.layer().frames) == 6
    bpy.ops.ed.undo()
    layer = artist.obj.data.layers["Lines"]
    assert [f.frame_number for f in layer.frames] == [1]
    assert gpa.stroke_count(layer.frames[0].drawing) == 6
    assert gpa.stroke_count(layer.frames[0].drawing) == 6


def test_cancel_keeps_the_frames_finished_so_far(shot):
    artist, _, seq = shot
    obj = artist.obj
    run = actions.start_carry(obj, 1, range(2, FRAMES + 1))
    while not run.written and not run.done():      # the first frame arrives
        time.sleep(0.01)
        run.write_ready(obj)
    run.cancel()
    run.future.exception(timeout=120)
    run.write_ready(obj)
    written = set(run.written)
    assert 1 <= len(written) < FRAMES - 1
    layer = obj.data.layers["Lines"]
    keyed = {f.frame_number for f in layer.frames} - {1}
    assert keyed == written                       # nothing half written, nothing extra
    for f in written:
        assert (gpa.stroke_kinds(gpa.drawing_at(layer, f)) == gpa.KIND_AUTOCOMPLETED).sum() > 20


def test_a_farms_frame_files_import_as_keyframes(shot):
    from core import shotfiles
    from core.animation import Style, iter_carry
    from core.sequence import ImageSequence

    artist, tmp, seq = shot
    obj = artist.obj
    ctl = live.existing_controller(obj)
    session = ctl.worker_sessions[("Lines", 1)]
    record = ctl.records[("Lines", 1)]
    style = Style.from_suggestion(session.base(record.pending.id), session.ac.history, 1)
    out = tmp / "shot"
    for result in iter_carry(style, ImageSequence(tmp / "plate_0001.png"), range(1, 7)):
        shotfiles.write_frame(out, result)
    bpy.ops.autostroke.reject()
    assert bpy.ops.autostroke.import_shot(directory=str(out)) == {"FINISHED"}
    layer = obj.data.layers["Lines"]
    assert sorted(f.frame_number for f in layer.frames) == list(range(1, 7))
    for f in range(2, 7):
        assert inside_share(obj, layer, f, seq) > 0.9
    with pytest.raises(RuntimeError, match="no frame files"):
        bpy.ops.autostroke.import_shot(directory=str(tmp))


def test_an_imported_shot_keeps_the_source_keys_fill_once_and_the_strokes_material(shot):
    """Accept, Export Style, a farm computes frames 1-6 (the source frame among them), Import
    Shot: as the in-Blender carry, frame 1 keeps its own fill, the other keys get the fill
    (the exemplar's places in it, not the exemplar again) in the exemplar's material."""
    from core import shotfiles
    from core.sequence import ImageSequence

    artist, tmp, seq = shot
    obj = artist.obj
    assert bpy.ops.autostroke.accept() == {"FINISHED"}
    artist.settle()
    layer = obj.data.layers["Lines"]
    kinds_before = gpa.stroke_kinds(layer.frames[0].drawing).copy()
    path = tmp / "style.npz"
    assert bpy.ops.autostroke.export_style(filepath=str(path)) == {"FINISHED"}
    style = shotfiles.load_style(path)
    out = tmp / "shot"
    shotfiles.write_chunk(style, ImageSequence(tmp / "plate_0001.png"), 1, 6, out)
    # the artist keys frame 4 meanwhile and hatches there (a suggestion of its own)
    layer.frames.new(4)
    bpy.context.scene.frame_set(4)
    artist.hatch(hatch_row((30, 30), 0.3, 6, 6.0, 10))
    own_at_4 = (gpa.stroke_kinds(gpa.drawing_at(layer, 4)) == gpa.KIND_MANUAL).sum()
    bpy.context.scene.frame_set(1)
    assert bpy.ops.autostroke.import_shot(directory=str(out)) == {"FINISHED"}
    assert sorted(f.frame_number for f in layer.frames) == list(range(1, 7))
    np.testing.assert_array_equal(gpa.stroke_kinds(gpa.drawing_at(layer, 1)), kinds_before)
    # frame 4 gets the shot's fill beside the artist's own strokes, which go on to 5 and 6
    kinds_4 = gpa.stroke_kinds(gpa.drawing_at(layer, 4))
    assert (kinds_4 == gpa.KIND_MANUAL).sum() == own_at_4 == 6
    assert (kinds_4 == gpa.KIND_AUTOCOMPLETED).sum() > 100
    assert (gpa.stroke_kinds(gpa.drawing_at(layer, 6)) == gpa.KIND_MANUAL).sum() == 6
    for f in (2, 3):
        drawing = gpa.drawing_at(layer, f)
        kinds = gpa.stroke_kinds(drawing)
        assert (kinds == gpa.KIND_MANUAL).sum() == 0 and len(kinds) > 100
        materials = gpa.curve_values(drawing, "material_index", 0)
        assert (materials == 1).all()              # the exemplar's "Ink 2", drawn with it
        assert inside_share(obj, layer, f, seq) > 0.9


def _centroids(obj, layer, frame):
    drawing = gpa.drawing_at(layer, frame)
    buf = gpa.read_drawing(drawing)
    pix, _ = ReferenceMap.from_object(obj.autostroke.reference).pixels_from_local(
        buf.positions(), layer_to_world(obj, layer))
    return np.array([pix[a:b].mean(axis=0) for a, b in zip(buf.offsets[:-1], buf.offsets[1:])])


def test_a_farm_reads_the_plates_blender_shows_through_a_sequences_frame_offset(
        bpy_clean, tmp_path):
    """Plates numbered from 1001 (the image user's offset 1000): the farm's frames, from the
    exported style, are the in-Blender carry's, not those of plates 1-4."""
    import cv2
    from scipy.spatial import cKDTree

    from autostroke_farm.chunks import run_chunk
    from fixtures.sequences import moving_sequence

    seq = moving_sequence("object", n_frames=12, size=SIZE)
    for f in range(1, 13):
        cv2.imwrite(str(tmp_path / f"plate_{1000 + f:04d}.png"),
                    np.ascontiguousarray(seq.frame(f)[:, :, ::-1]))
    obj, layer = new_drawing(bpy)
    assert bpy.ops.autostroke.set_reference(
        filepath=str(tmp_path / "plate_1001.png")) == {"FINISHED"}
    image_of(obj.autostroke.reference).source = "SEQUENCE"
    user = image_user_of(obj.autostroke.reference)
    user.frame_duration, user.frame_offset = 12, 1000
    artist = Artist(bpy, obj).start()
    ys, xs = np.nonzero(seq.mask(1))
    for stroke in hatch_row((xs.mean() - 12, ys.mean() - 8), 0.7, 6, 6.0, 10):
        artist.draw([stroke])
        artist.tick()
    artist.settle()
    assert artist.suggested() > 50
    assert bpy.ops.autostroke.export_style(filepath=str(tmp_path / "style.npz")) == {"FINISHED"}
    assert bpy.ops.autostroke.carry_to_frames(frame_start=1, frame_end=4) == {"FINISHED"}
    run_chunk(tmp_path / "style.npz", str(tmp_path / "plate_####.png"), 1, 4,
              tmp_path / "farm")
    farm = obj.data.layers.new("Farm")
    farm.frames.new(1)
    obj.data.layers.active = farm
    assert bpy.ops.autostroke.import_shot(directory=str(tmp_path / "farm")) == {"FINISHED"}
    for f in (2, 4):
        here, there = _centroids(obj, layer, f), _centroids(obj, farm, f)
        assert len(there) > 50
        assert np.median(cKDTree(here).query(there)[0]) < 0.5


def test_strokes_erased_from_a_pending_preview_stay_erased_in_the_carry_and_the_style(shot):
    from core.shotfiles import load_style

    artist, tmp, seq = shot
    obj = artist.obj
    preview = obj.data.layers[preview_layer_name("Lines")].frames[0].drawing
    n = gpa.stroke_count(preview)
    preview.remove_strokes(indices=list(range(0, n, 2)))          # every other one
    bpy.context.view_layer.update()
    left = gpa.stroke_count(preview)
    assert bpy.ops.autostroke.export_style(filepath=str(tmp / "style.npz")) == {"FINISHED"}
    assert len(load_style(tmp / "style.npz").strokes) == left
    assert bpy.ops.autostroke.carry_to_frames(frame_start=1, frame_end=3) == {"FINISHED"}
    carried = gpa.stroke_count(gpa.drawing_at(obj.data.layers["Lines"], 3))
    assert left <= carried <= left + 12                 # the fill left, the exemplar's places


def _finish(run, obj, on_first=None):
    """Write a running carry's frames as the modal's timer does, until it is done."""
    first = True
    while not run.done():
        if run.write_ready(obj) and first and on_first is not None:
            on_first()
            first = False
        time.sleep(0.02)
    run.write_ready(obj)


def test_a_carry_goes_on_under_the_layers_new_name_and_says_when_the_layer_is_deleted(shot):
    artist, _, _ = shot
    obj = artist.obj
    run = actions.start_carry(obj, 1, range(2, 9))

    def rename():
        obj.data.layers["Lines"].name = "Hatch"
    _finish(run, obj, rename)
    assert run.error() is None and sorted(run.written) == list(range(2, 9))
    assert sorted(f.frame_number for f in obj.data.layers["Hatch"].frames) == \
        list(range(1, 9))
    run = actions.start_carry(obj, 1, range(9, 16))
    keep = obj.data.layers.new("Other")
    keep.frames.new(1)

    def delete():
        obj.data.layers.remove(obj.data.layers["Hatch"])
        obj.data.layers.active = keep
    _finish(run, obj, delete)
    assert "was deleted during the carry" in run.error()


def test_the_style_a_farm_needs_is_exported_from_blender(shot):
    from core.shotfiles import load_style

    artist, tmp, seq = shot
    path = tmp / "style.npz"
    assert bpy.ops.autostroke.export_style(filepath=str(path)) == {"FINISHED"}
    style = load_style(path)
    record = live.existing_controller(artist.obj).records[("Lines", 1)]
    assert style.frame == 1 and len(style.exemplar) == 6
    assert len(style.strokes) == len(record.pending.suggestion)
    assert style.params.spacing == pytest.approx(6.0)


def test_the_headless_carry_script_textures_a_saved_shot(shot):
    import subprocess
    import sys
    from pathlib import Path

    artist, tmp, seq = shot
    blend = tmp / "shot.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    root = Path(__file__).resolve().parents[1]

    def carry_shot(*arguments):
        return subprocess.run([sys.executable, str(root / "examples" / "carry_shot.py"),
                               str(blend), *arguments], capture_output=True, text=True,
                              timeout=600, cwd=tmp,
                              env={"BLENDER_USER_RESOURCES": str(tmp / "user"),
                                   "PATH": "/usr/bin:/bin"})

    refused = carry_shot("--start", "3", "--end", "1")
    assert refused.returncode == 1 and "Traceback" not in refused.stderr
    assert "start <= end" in refused.stderr
    done = carry_shot("--start", "1", "--end", "6", "--out", str(tmp / "carried.blend"))
    lines = [l for l in done.stdout.splitlines() if l.startswith("autostroke: ")]
    assert done.returncode == 0 and lines, done.stdout[-2000:] + done.stderr[-2000:]
    assert lines[-1].startswith("autostroke: 5 frames written")
    bpy.ops.wm.open_mainfile(filepath=str(tmp / "carried.blend"))
    layer = bpy.data.objects["Drawing"].data.layers["Lines"]
    assert sorted(f.frame_number for f in layer.frames) == list(range(1, 7))


def test_a_fill_accepted_before_saving_is_carried_after_reopening(shot):
    """The farm's case: the artist accepts, saves; a job opens the file and carries."""
    from core.shotfiles import load_style
    from fixtures.blender_scene import reopen

    artist, tmp, seq = shot
    obj = artist.obj
    record = live.existing_controller(obj).records[("Lines", 1)]
    pending = record.pending.suggestion
    in_session = tmp / "in_session.npz"
    assert bpy.ops.autostroke.export_style(filepath=str(in_session)) == {"FINISHED"}
    assert bpy.ops.autostroke.accept() == {"FINISHED"}
    artist.settle()
    obj = reopen(bpy, tmp / "accepted.blend")            # a new process would see the same
    bpy.context.scene.frame_set(1)
    assert not actions.has_pending(obj, 1)
    path = tmp / "reopened.npz"
    assert bpy.ops.autostroke.export_style(filepath=str(path)) == {"FINISHED"}
    style, before = load_style(path), load_style(in_session)
    assert len(style.exemplar) == 6 and len(style.strokes) == len(pending)
    np.testing.assert_array_equal(style.sources, before.sources)
    np.testing.assert_array_equal(style.region, before.region)
    assert style.params == before.params
    np.testing.assert_allclose(np.concatenate([s.points for s in style.strokes]),
                               np.concatenate([s.points for s in before.strokes]), atol=1e-3)
    layer = obj.data.layers["Lines"]
    assert bpy.ops.autostroke.carry_to_frames(frame_start=1, frame_end=3) == {"FINISHED"}
    assert sorted(f.frame_number for f in layer.frames) == [1, 2, 3]
    assert inside_share(obj, layer, 3, seq) > 0.9
    # the exemplar goes along in the fill, not a second time as the artist's own strokes
    # (as a pending suggestion's carry does)
    assert (gpa.stroke_kinds(gpa.drawing_at(layer, 3)) == gpa.KIND_MANUAL).sum() == 0
    # erasing the exemplar takes the style away, with a sentence
    drawing = layer.frames[0].drawing
    manual = np.flatnonzero(gpa.stroke_kinds(drawing) == gpa.KIND_MANUAL)
    drawing.remove_strokes(indices=manual[:1].tolist())
    with pytest.raises(RuntimeError, match="exemplar strokes were erased"):
        bpy.ops.autostroke.export_style(filepath=str(tmp / "gone.npz"))


def test_a_fill_accepted_then_its_layer_renamed_is_carried_under_the_new_name(shot):
    """An animator accepts the key pose's fill, names the layer, then carries it."""
    artist, tmp, seq = shot
    obj = artist.obj
    assert bpy.ops.autostroke.accept() == {"FINISHED"}
    artist.settle()
    obj.data.layers["Lines"].name = "Hatching"
    bpy.context.view_layer.update()
    artist.settle()
    assert bpy.ops.autostroke.carry_to_frames(frame_start=1, frame_end=3) == {"FINISHED"}
    layer = obj.data.layers["Hatching"]
    assert sorted(f.frame_number for f in layer.frames) == [1, 2, 3]
    assert inside_share(obj, layer, 3, seq) > 0.9
    from fixtures.blender_scene import reopen

    reopen(bpy, tmp / "renamed.blend")                  # and the file keeps it there too
    bpy.context.scene.frame_set(1)
    assert bpy.ops.autostroke.export_style(filepath=str(tmp / "renamed.npz")) == {"FINISHED"}


def _preview_drawing(obj):
    return obj.data.layers["Autostroke Preview: Lines"].frames[0].drawing


def _style_now(tmp, name):
    from core.shotfiles import load_style

    path = tmp / f"{name}.npz"
    assert bpy.ops.autostroke.export_style(filepath=str(path)) == {"FINISHED"}
    return load_style(path)


def test_a_lassod_accept_keeps_that_parts_style_in_session_and_in_the_file(shot):
    from fixtures.blender_scene import reopen

    artist, tmp, _ = shot
    preview = _preview_drawing(artist.obj)
    n = gpa.stroke_count(preview)
    chosen = np.zeros(n, bool)
    chosen[: n // 3] = True
    gpa.select_strokes(preview, chosen)
    assert bpy.ops.autostroke.accept_selected() == {"FINISHED"}
    artist.settle()
    in_session = _style_now(tmp, "lasso_session")
    reopen(bpy, tmp / "lasso.blend")
    bpy.context.scene.frame_set(1)
    reopened = _style_now(tmp, "lasso_reopened")
    assert len(in_session.strokes) == len(reopened.strokes) == n // 3
    np.testing.assert_array_equal(in_session.sources, reopened.sources)


def test_a_bent_orientation_is_carried_after_reopening(shot):
    from fixtures.blender_scene import reopen

    artist, tmp, _ = shot
    pts = [{"name": "", "co": (float(x), 128.0)} for x in range(60, 200, 10)]
    assert bpy.ops.autostroke.bend_orientation(points=pts, radius=40.0) == {"FINISHED"}
    artist.settle()
    assert bpy.ops.autostroke.accept() == {"FINISHED"}
    artist.settle()
    bent = np.asarray(_style_now(tmp, "bent_session").orientation)
    assert bent.ndim == 2
    reopen(bpy, tmp / "bent.blend")
    bpy.context.scene.frame_set(1)
    reopened = np.asarray(_style_now(tmp, "bent_reopened").orientation)
    assert reopened.shape == bent.shape
    axial = np.angle(np.exp(2j * (reopened - bent))) / 2
    assert np.percentile(np.abs(axial), 99) < 0.05        # radians, after a 256 px save


def test_an_edited_accept_replaces_the_files_style_and_an_erased_fill_ends_it(shot):
    from fixtures.blender_scene import reopen
    from autostroke_addon import pending as saved_state

    artist, tmp, _ = shot
    obj = artist.obj
    first = live.existing_controller(obj).records[("Lines", 1)].pending.id
    assert bpy.ops.autostroke.regenerate() == {"FINISHED"}      # a new suggestion, pending
    artist.settle()
    second = live.existing_controller(obj).records[("Lines", 1)].pending.id
    assert second != first
    # the artist moves one suggested stroke, then accepts: not the suggestion as made
    preview = _preview_drawing(obj)
    attr = preview.attributes["position"]
    pos = np.zeros(len(attr.data) * 3, np.float32)
    attr.data.foreach_get("vector", pos)
    pos[:3] += 0.01
    attr.data.foreach_set("vector", pos)
    live.mark_dirty([obj.data.name])
    n = gpa.stroke_count(preview)
    assert bpy.ops.autostroke.accept() == {"FINISHED"}
    artist.settle()
    saved = saved_state.read_saved(obj.data, "Lines", 1, saved_state.ACCEPTED)
    assert saved is not None and saved.id == second and len(saved.fill) == n
    in_session = _style_now(tmp, "edited_session")
    obj = reopen(bpy, tmp / "edited.blend")
    bpy.context.scene.frame_set(1)
    reopened = _style_now(tmp, "edited_reopened")
    assert len(in_session.strokes) == len(reopened.strokes) == n
    # every accepted stroke erased: no fill to carry, said so
    drawing = obj.data.layers["Lines"].frames[0].drawing
    drawing.remove_strokes(indices=np.flatnonzero(
        gpa.stroke_kinds(drawing) == gpa.KIND_AUTOCOMPLETED).tolist())
    with pytest.raises(RuntimeError, match="accepted fill was erased"):
        bpy.ops.autostroke.export_style(filepath=str(tmp / "none.npz"))


def test_strokes_erased_after_an_accept_leave_the_style_carried_in_this_session(shot):
    """Without reopening: the style kept in memory follows the drawing as the file's does."""
    artist, tmp, _ = shot
    obj = artist.obj
    n = len(live.existing_controller(obj).records[("Lines", 1)].pending.suggestion)
    assert bpy.ops.autostroke.accept() == {"FINISHED"}
    artist.settle()
    assert len(_style_now(tmp, "whole").strokes) == n
    drawing = obj.data.layers["Lines"].frames[0].drawing
    kinds = gpa.stroke_kinds(drawing)
    auto = np.flatnonzero(kinds == gpa.KIND_AUTOCOMPLETED)
    drawing.remove_strokes(indices=auto[: len(auto) // 2].tolist())
    live.mark_dirty([obj.data.name])
    artist.tick()
    assert len(_style_now(tmp, "half").strokes) == n - len(auto) // 2
    manual = np.flatnonzero(gpa.stroke_kinds(drawing) == gpa.KIND_MANUAL)
    drawing.remove_strokes(indices=manual[:1].tolist())
    live.mark_dirty([obj.data.name])
    artist.tick()
    with pytest.raises(RuntimeError, match="exemplar strokes were erased"):
        _style_now(tmp, "no_exemplar")
    layer = obj.data.layers["Lines"]
    with pytest.raises(RuntimeError, match="exemplar strokes were erased"):
        bpy.ops.autostroke.carry_to_frames(frame_start=1, frame_end=3)
    assert sorted(f.frame_number for f in layer.frames) == [1]


def test_the_manual_auto_view_holds_on_every_carried_frame(shot):
    artist, _, _ = shot
    obj = artist.obj
    layer = obj.data.layers["Lines"]
    assert bpy.ops.autostroke.carry_to_frames(frame_start=1, frame_end=4) == {"FINISHED"}
    assert bpy.ops.autostroke.kind_view(enable=True) == {"FINISHED"}
    view = obj.data.layers["Autostroke View: Autocompleted"]
    for frame in (2, 4):
        auto = gpa.stroke_kinds(gpa.drawing_at(layer, frame)) == gpa.KIND_AUTOCOMPLETED
        assert auto.sum() > 50
        assert gpa.stroke_count(gpa.drawing_at(view, frame)) == auto.sum()
    # the drawing is hidden under the view: accepting into it is refused, with the way out
    bpy.context.scene.frame_set(1)
    with pytest.raises(RuntimeError, match="Manual/Auto view is on"):
        bpy.ops.autostroke.accept()
    assert bpy.ops.autostroke.kind_view(enable=False) == {"FINISHED"}
    assert not layer.hide
    assert bpy.ops.autostroke.accept() == {"FINISHED"}


def test_bad_shots_styles_and_locked_layers_are_sentences_that_write_nothing(shot):
    import dataclasses

    from core import shotfiles
    from core.animation import Style, iter_carry
    from core.sequence import ImageSequence

    artist, tmp, _ = shot
    obj = artist.obj
    layer = obj.data.layers["Lines"]
    ctl = live.existing_controller(obj)
    session = ctl.worker_sessions[("Lines", 1)]
    style = Style.from_suggestion(session.base(ctl.records[("Lines", 1)].pending.id),
                                  session.ac.history, 1)
    results = list(iter_carry(style, ImageSequence(tmp / "plate_0001.png"), range(1, 4)))
    good, bad, small = tmp / "good", tmp / "bad", tmp / "small"
    for result in results:
        shotfiles.write_frame(good, result)
        shotfiles.write_frame(bad, result)
        shotfiles.write_frame(small, dataclasses.replace(result, region=result.region[::2, ::2]))
    shotfiles.frame_path(bad, 3).write_bytes(b"not a frame")       # a chunk cut short
    frames = lambda: sorted(f.frame_number for f in layer.frames)  # noqa: E731
    with pytest.raises(RuntimeError, match="not an Autostroke frame result.*Nothing was"):
        bpy.ops.autostroke.import_shot(directory=str(bad))
    with pytest.raises(RuntimeError, match="computed on a 128 x 128 reference"):
        bpy.ops.autostroke.import_shot(directory=str(small))
    assert frames() == [1]
    with pytest.raises(RuntimeError, match="is a folder"):
        bpy.ops.autostroke.export_style(filepath=str(tmp))
    (tmp / "a_file").write_text("")
    with pytest.raises(RuntimeError, match="is a file, not a folder"):
        bpy.ops.autostroke.export_style(filepath=str(tmp / "a_file" / "style.npz"))
    layer.lock = True
    with pytest.raises(RuntimeError, match="locked or hidden"):
        bpy.ops.autostroke.import_shot(directory=str(good))
    with pytest.raises(RuntimeError, match="locked or hidden"):
        bpy.ops.autostroke.carry_to_frames(frame_start=1, frame_end=3)
    assert frames() == [1]
    layer.lock = False
    # a sequence without a file of the range: said before any frame is written
    (tmp / "plate_0005.png").unlink()
    with pytest.raises(RuntimeError, match="no file 'plate_0005.png'"):
        bpy.ops.autostroke.carry_to_frames(frame_start=2, frame_end=6)
    assert frames() == [1]
    # ...or of a frame between the source and the range, where the chain's anchors lie
    with pytest.raises(RuntimeError, match="no file 'plate_0005.png' \\(frame 5\\)"):
        bpy.ops.autostroke.carry_to_frames(frame_start=7, frame_end=8)
    assert frames() == [1]
    with pytest.raises(RuntimeError, match="does not exist"):
        bpy.ops.autostroke.import_shot(directory=str(tmp / "no_such_folder"))
    with pytest.raises(RuntimeError, match="is a file, not a folder"):
        bpy.ops.autostroke.import_shot(directory=str(tmp / "a_file"))
    assert actions.shot_gaps(good) == ""
    assert bpy.ops.autostroke.import_shot(directory=str(good)) == {"FINISHED"}
    assert frames() == [1, 2, 3]
    # a chunk that failed leaves a gap: said, and what is there is imported
    gappy = tmp / "gappy"
    gappy.mkdir()
    for f in (1, 3):
        shotfiles.frame_path(good, f).rename(shotfiles.frame_path(gappy, f))
    assert "no file for 1 frame(s) between its first and last (2)" in actions.shot_gaps(gappy)
