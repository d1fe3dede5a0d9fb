"""What every operator and tool does, as plain functions of explicit inputs.

Each function takes the Grease Pencil object and the scene frame (and whatever the action
needs), asks :mod:`.live` for the controller, and raises :class:`ControllerError` with a
sentence for the artist.  Operators are thin shells over these; tests and pipelines call
them directly or through the operators.

Waiting.  With ``wait=None`` an action waits for its result when Blender runs without a
window and no watcher runs (a script), and otherwise returns at once: the watcher's tick,
or a short timer, writes the result when it is ready.

One function per operator, kept in one module so the whole set of things an artist can do
reads in one place; each function is short.
"""

from __future__ import annotations

from pathlib import Path

import bpy
import numpy as np

from . import gp_adapter as gpa
from . import pending as saved_state
from . import properties
from .live import (ARTIST_ERRORS, WATCHING, ControllerError, controller_for,
                   existing_controller, is_watching)
from .reference_map import image_of

__all__ = ["gp_object", "reference_of", "set_reference", "watch_step", "suggest", "accept",
           "reject", "regenerate", "edit_region", "expand_region", "bend_orientation",
           "batch_fill", "select_strokes", "panel_status", "has_pending", "show_values",
           "fill_values_changed", "start_watching", "stop_watching"]

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".exr", ".hdr", ".tga",
                  ".webp", ".jp2"}
REFERENCE_GAP = 0.05
"""Distance (Blender units, along the drawing plane's normal) from the drawing to a
reference plane made from a file: just behind the drawing."""


def gp_object(context):
    obj = context.active_object
    if obj is None or obj.type != "GREASEPENCIL":
        raise ControllerError("Select a Grease Pencil object (the active object is "
                              f"{'nothing' if obj is None else obj.type.lower()}).")
    return obj


def reference_of(obj):
    ref = obj.autostroke.reference
    if ref is None:
        raise ControllerError("Set a reference image first (Autostroke panel > Reference).")
    return ref


def _wait(obj, wait):
    if wait is None:
        wait = bpy.app.background and not is_watching(obj)
    if not wait and not bpy.app.background and not is_watching(obj):
        _start_poller()
    return wait


def _start_poller() -> None:
    """With a window and no watcher, a short timer writes results as they finish."""
    if not bpy.app.timers.is_registered(_poll_controllers):
        bpy.app.timers.register(_poll_controllers, first_interval=0.05)


def _poll_controllers():
    from .live import all_controllers, follow_renames

    busy = False
    follow_renames()                  # an object renamed while its result computes
    for ctl in all_controllers():
        obj = bpy.data.objects.get(ctl.obj_name)
        if obj is None or obj.session_uid != ctl.obj_uid:
            continue
        ctl.poll(obj)
        show_values(obj, bpy.context.scene.frame_current)
        busy = busy or bool(ctl.jobs)
    return 0.05 if busy else None


# ---- reference ----------------------------------------------------------------------------

def _check_image_file(path: Path) -> None:
    """Refuse a file Blender cannot show as an image, before anything is added."""
    if path.suffix.lower() not in IMAGE_SUFFIXES:
        raise ControllerError(f"{path.name!r} is not an image file; choose a PNG, JPEG, "
                              "TIFF or EXR image.")
    probe = bpy.data.images.load(str(path), check_existing=False)
    try:
        size = tuple(probe.size)
    finally:
        bpy.data.images.remove(probe)
    if size[0] == 0 or size[1] == 0:
        raise ControllerError(f"Blender could not read {path.name!r} as an image; save it "
                              "as PNG or JPEG.")


def set_reference(obj, *, filepath: str = "", reference=None):
    """Make ``reference`` (an image empty or plane) or a new image plane from ``filepath``
    the reference of the Grease Pencil object ``obj``.

    A plane made from a file faces the drawing: it lies in the object's drawing plane (its
    local X-Z plane), just behind it, turned with the object.
    """
    if reference is None:
        path = Path(bpy.path.abspath(filepath)) if filepath else None
        if path is None or not path.is_file():
            raise ControllerError(f"There is no image file at {filepath!r}; choose an "
                                  "existing image.")
        _check_image_file(path)
        before = {o.name for o in bpy.data.objects}
        result = bpy.ops.image.import_as_mesh_planes(
            files=[{"name": path.name}], directory=str(path.parent), align_axis="-Y",
            height=2.0, shader="EMISSION", offset=False,
            # a file named as one already imported gets its own material; overwriting
            # it gave the earlier plane a second image node and this one the first
            overwrite_material=False)
        # identify the plane by name and by the image it shows (object identity is not
        # stable across an operator call)
        new = [o for o in bpy.data.objects if o.name not in before and image_of(o) is not None
               and Path(bpy.path.abspath(image_of(o).filepath)).resolve() == path.resolve()]
        if "FINISHED" not in result or not new:
            for o in bpy.data.objects:
                if o.name not in before:
                    bpy.data.objects.remove(o)
            raise ControllerError(f"Blender could not import {path.name!r} as an image "
                                  "plane; save it as PNG or JPEG.")
        reference = new[0]
        reference[MADE_PLANE] = True
        _place_behind(reference, obj)
        bpy.context.view_layer.objects.active = obj
    if image_of(reference) is None:
        raise ControllerError(f"{reference.name!r} is neither an image empty nor an image "
                              "plane; pick one that shows an image.")
    previous = obj.autostroke.reference
    obj.autostroke.reference = reference
    if reference.get(MADE_PLANE):                 # picked again after it was replaced
        reference.hide_viewport = reference.hide_render = False
    _hide_replaced_plane(previous, reference)
    return reference


MADE_PLANE = "autostroke_reference_plane"
"""Custom property of the image planes Reference from File made."""


def _hide_replaced_plane(previous, reference) -> None:
    """A plane this add-on made for a reference now replaced, and no drawing's reference
    any more, is hidden (not deleted: it may be wanted again), so the new picture does
    not show through the old one."""
    if previous is None or previous == reference or not previous.get(MADE_PLANE):
        return
    if any(getattr(o, "autostroke", None) is not None and o.autostroke.reference == previous
           for o in bpy.data.objects if o.type == "GREASEPENCIL"):
        return
    previous.hide_viewport = True
    previous.hide_render = True


def _place_behind(plane, obj) -> None:
    """Turn ``plane`` (made facing -Y) with ``obj`` and put it behind its drawing plane."""
    from mathutils import Matrix, Vector

    loc, rot, _ = obj.matrix_world.decompose()
    normal = rot @ Vector((0.0, 1.0, 0.0))
    plane.matrix_world = (Matrix.Translation(loc + REFERENCE_GAP * normal)
                          @ rot.to_matrix().to_4x4() @ Matrix.Rotation(np.pi / 2, 4, "X"))


# ---- the watcher ---------------------------------------------------------------------------

def not_editable(obj) -> str:
    """A sentence saying why Autostroke cannot write ``obj``'s strokes, or "".

    Linked data (and a library override's, whose strokes stay linked) can be changed in a
    session, but Blender saves none of it: an accepted fill would be lost on reopening.
    """
    data = obj.data
    library = obj.library or data.library or (
        data.override_library.reference.library if data.override_library is not None
        else None)
    if library is not None:
        # short: Blender cuts an operator's poll message at about 250 characters
        return (f"{obj.name!r} uses linked data from {Path(library.filepath).name!r}, which "
                "Blender does not save: make it local (Object > Relations > Make Local) "
                "first.")
    return ""


def _check_editable(obj) -> None:
    problem = not_editable(obj)
    if problem:
        raise ControllerError(problem)


def start_watching(obj) -> None:
    """What starting the watcher does, apart from the modal's timer and overlay."""
    _check_editable(obj)
    reference_of(obj)
    controller_for(obj)
    WATCHING.add(obj.name)


def stop_watching(obj_name: str) -> None:
    WATCHING.discard(obj_name)


def watch_step(obj, frame: int, *, wait: bool = False) -> str:
    """What the modal watcher does on each timer event: one look, results written."""
    ctl = controller_for(obj)
    # around a preview write, whose own depsgraph update is then not a change to look
    # for; only with the worker idle, which would take the interpreter lock meanwhile
    writes = ctl.results_ready()
    if writes:
        _evaluate()
    status = ctl.tick(obj, frame, reference_of(obj), wait=wait,
                      auto_colour=obj.autostroke.auto_colour)
    # the panel's values first: writing them updates the object, which Blender reports
    # as the drawing's geometry too, and the next action would then read the whole layer
    show_values(obj, frame)
    if writes:
        _evaluate(own_write=ctl)
    return status


def _record(obj, frame: int, layer=None):
    _check_editable(obj)
    ctl = controller_for(obj)
    ref = reference_of(obj)
    ctl.upkeep_if_changed(obj)        # without the watcher, the operators keep it too
    layer, kf = ctl.where(obj, frame, layer)
    if kf is None:
        raise ControllerError(f"The layer {layer.name!r} has no drawing on this frame; "
                              "draw first.")
    ctl.last_error = ""
    ctl.retry_broken(layer, kf)
    record, _, _ = ctl.sync(obj, layer, kf, ref)
    return ctl, ref, layer, kf, record


def suggest(obj, frame: int, *, wait=None) -> int:
    """Look for a repetition in what is drawn now. Returns the count, or -1 when the
    result comes later (the watcher writes it)."""
    ctl, ref, layer, kf, record = _record(obj, frame)
    ctl.request_suggestion(obj, layer, record, ref, auto_colour=obj.autostroke.auto_colour)
    if not _wait(obj, wait):
        return -1                 # the suggestion pending now is the one being replaced
    ctl.drain(obj)
    if ctl.last_error:
        raise ControllerError(ctl.last_error)
    show_values(obj, frame)
    return len(record.pending.suggestion) if record.pending is not None else 0


def accept(obj, frame: int, *, only_selected: bool = False) -> int:
    """Move the pending suggestion (or its selected strokes) into its layer, marked as
    autocompleted; the rest of the preview is discarded.  Returns the count moved."""
    _evaluate()
    ctl, ref, layer, kf, record = _record(obj, frame)
    ctl.poll(obj)
    if record.pending is None and ctl.restoring(record):
        ctl.drain(obj)                # the preview's record is being read back from the file
    moved = ctl.accept(obj, layer, kf, ref, only_selected=only_selected)
    _evaluate(own_write=ctl)
    return moved


def reject(obj, frame: int) -> int:
    _evaluate()
    _check_editable(obj)
    try:
        ctl, ref, layer, kf, record = _record(obj, frame)
    except ControllerError:
        # the reference unreadable (its plane deleted, its image file missing, its image
        # removed): the suggestion shown still goes, though nothing new can come
        ctl = controller_for(obj)
        ctl.upkeep_if_changed(obj)
        layer, kf = ctl.where(obj, frame)
        removed = 0 if kf is None else ctl.reject(obj, layer, kf, None)
        if not removed:
            raise
        _evaluate(own_write=ctl)
        return removed
    removed = ctl.reject(obj, layer, kf, ref)
    _evaluate(own_write=ctl)
    return removed


def _evaluate(own_write=None) -> None:
    """Let Blender evaluate the depsgraph now (nothing to do when nothing changed).

    Before an action writes, this brings in every change still waiting for evaluation
    (the depsgraph handler marks it for the controller).  After the write, with the
    controller as ``own_write``: the update that write causes is the action's own, which
    the records already follow, so it is not a change to look for and the next tick
    reads no drawing (on a layer of 100,000 strokes that read is most of a tick).
    Blender evaluates before the next redraw anyway; this only does it first.
    """
    view_layer = bpy.context.view_layer
    if view_layer is None:
        return
    dirty = own_write.dirty if own_write is not None else None
    as_written = set(own_write.previews_as_written) if own_write is not None else None
    view_layer.update()
    if own_write is not None:
        own_write.dirty = dirty
        own_write.previews_as_written = as_written


def _edit(obj, frame: int, change, what: str, wait, *, need_pending=True,
          base: str | None = None, layer=None) -> int:
    ctl, ref, layer, kf, record = _record(obj, frame, layer)
    if need_pending and record.pending is None and base is None:
        ctl.drain(obj) if _wait(obj, wait) else ctl.poll(obj)
    ctl.edit(obj, layer, record, ref, change, what, wait=False,
             auto_colour=obj.autostroke.auto_colour, need_pending=need_pending, base=base)
    if not _wait(obj, wait):
        return -1
    ctl.drain(obj)
    if ctl.last_error:
        raise ControllerError(ctl.last_error)
    show_values(obj, frame)
    return len(record.pending.suggestion) if record.pending is not None else 0


def regenerate(obj, frame: int, *, wait=None, base: str | None = None, layer=None,
               **changes) -> int:
    """Fill again with changed properties (``spacing``, ``lightness_coeff``,
    ``gradient_coeff``, ``follow_flow``); -1 when the result comes later.  ``base``: the
    id of the suggestion to fill again when none is pending (one an earlier change
    emptied); ``layer``: the layer whose keyframe at ``frame`` it is (default: the active
    one)."""
    return _edit(obj, frame, lambda s: s.ac.regenerate(**changes), "Regenerating", wait,
                 base=base, layer=layer)


def _pixels(points) -> np.ndarray:
    """Points as an (N, 2) array of reference pixels."""
    arr = np.asarray(points, dtype=np.float64).ravel()
    if arr.size % 2:
        raise ControllerError("Points must come in x, y pairs (reference pixels).")
    return arr.reshape(-1, 2)


def edit_region(obj, frame: int, points, mode: str = "NEW", *, wait=None) -> int:
    """New / add / subtract region along a closed intelligent-scissors loop."""
    pts = _pixels(points)
    if len(pts) < 3:
        raise ControllerError(f"A scissors region needs at least three points to close a "
                              f"loop; got {len(pts)}.")
    return _edit(obj, frame, lambda s: s.ac.edit_region(pts, mode.lower()), "Cutting the region",
                 wait)


def expand_region(obj, frame: int, width: float, *, wait=None) -> int:
    """Grow the suggestion's region by ``width`` reference pixels and fill again."""
    if not width >= 0:
        raise ControllerError(f"The expansion width must be zero or more pixels, got "
                              f"{width:g}; use a subtract region to shrink.")
    return _edit(obj, frame, lambda s: s.ac.expand_region(width), "Expanding the region", wait)


def bend_orientation(obj, frame: int, points, radius: float, *, wait=None) -> int:
    """Bend the orientation along a drag (reference pixels); touched suggestions turn."""
    pts = _pixels(points)
    if len(pts) < 2:
        raise ControllerError("An orientation gesture needs at least two points: drag "
                              "across the canvas.")
    return _edit(obj, frame, lambda s: s.ac.bend_orientation(pts, radius),
                 "Bending the orientation", wait)


def batch_fill(obj, frame: int, region_mode: str, points=(), at=None, *, wait=None) -> int:
    """Fill with the strokes selected in Edit mode, no inference (the paper's batch mode).

    ``region_mode``: ``"SCISSORS"`` (a loop through ``points``), ``"LABEL"`` (the label
    segment under the pixel ``at``) or ``"WHOLE"`` (the whole reference).  The filling
    properties are the panel's.
    """
    from ._core import FillParams, scissors_region

    ctl, ref, layer, kf, record = _record(obj, frame)
    drawing = kf.drawing
    # no selection attribute is Blender's "everything selected" (Select All removes it)
    chosen = (gpa.selected_strokes(drawing)
              & (gpa.stroke_kinds(drawing) == gpa.KIND_MANUAL))
    selected_sigs = record.drawing_sigs[np.flatnonzero(chosen)]
    if len(selected_sigs) == 0:
        raise ControllerError("Select the exemplar strokes in Edit mode first (batch fill "
                              "repeats the selected strokes).")
    if region_mode not in ("WHOLE", "LABEL", "SCISSORS"):
        raise ControllerError(f"Unknown region mode {region_mode!r}; use WHOLE, LABEL or "
                              "SCISSORS.")
    pts = _pixels(points) if region_mode == "SCISSORS" else None
    if pts is not None and len(pts) < 3:
        raise ControllerError("A scissors region needs at least three points.")
    if region_mode == "LABEL" and at is None:
        raise ControllerError("Pick the segment: give the pixel to take the label at.")
    s = obj.autostroke
    params = FillParams(s.spacing, s.lightness_coeff, s.gradient_coeff, s.follow_flow)

    def change(session):
        where = {sig: i for i, sig in enumerate(session.sigs)}
        exemplar = [where[int(g)] for g in selected_sigs if int(g) in where]
        reference = session.ac.reference
        if region_mode == "WHOLE":
            region = np.ones(reference.shape, bool)
        elif region_mode == "LABEL":
            x, y = at
            h, w = reference.shape
            if not (0 <= x < w and 0 <= y < h):
                raise ValueError("The picked point is off the reference; pick inside it.")
            region = reference.labels == reference.labels[int(y), int(x)]
        else:
            region = scissors_region(reference, pts)
        return session.ac.batch_fill(exemplar, region, params)

    return _edit(obj, frame, change, "Batch filling", wait, need_pending=False)


def select_strokes(obj, kind: str, frame: int) -> int:
    """Select the artist's (MANUAL) or the accepted (AUTOCOMPLETED) strokes of the active
    layer, so Blender's own tools can change them; returns how many are selected."""
    layer, kf = controller_for(obj).where(obj, frame)
    if kf is None:
        raise ControllerError("The active layer has no drawing on this frame.")
    want = gpa.KIND_MANUAL if kind == "MANUAL" else gpa.KIND_AUTOCOMPLETED
    kinds = gpa.stroke_kinds(kf.drawing)
    gpa.select_strokes(kf.drawing, kinds == want)
    return int(np.sum(kinds == want))


# ---- the panel's values ------------------------------------------------------------------------

FILL_NAMES = ("spacing", "lightness_coeff", "gradient_coeff", "follow_flow")


def _active_record(obj, frame: int, layer=None):
    ctl = existing_controller(obj)
    if ctl is None:
        return None, None
    layer = obj.data.layers.active if layer is None else layer
    if layer is None:
        return ctl, None
    kf = gpa.keyframe_at(layer, frame)
    return ctl, (ctl.records.get((layer.name, kf.frame_number)) if kf is not None else None)


def _clamped(settings, name: str, value):
    prop = settings.bl_rna.properties[name]
    if prop.type == "BOOLEAN":
        return bool(value)
    return float(min(max(value, prop.hard_min), prop.hard_max))


def show_values(obj, frame: int) -> None:
    """Write the active record's pending suggestion's filling properties into the panel.

    The one place that writes them, once per suggestion shown (a new one, or another
    layer's or keyframe's when the artist moves there): in between, the panel holds what
    the artist set, which a watcher tick must not put back before it regenerates (the
    slider rests 0.15 s; ticks come every 0.1 s).  Nothing is written while an artist's
    change waits for its regeneration.  It records what it wrote, so the update callback
    tells the artist's change from its own.
    """
    ctl, record = _active_record(obj, frame)
    if ctl is not None:
        ctl.moved_to(None if record is None else record.key)
    if record is None or record.pending is None:
        if ctl is not None:
            # nothing shown here: coming back, the suggestion's values are written again
            # (the panel kept a value set here over the suggestion it came back to)
            ctl.panel_shows = None
        return
    shows = (record.key, record.pending.id)
    if ctl.panel_shows == shows or properties.change_waiting(obj):
        return
    params = record.pending.suggestion.params
    settings = obj.autostroke
    values = tuple(_clamped(settings, n, getattr(params, n)) for n in FILL_NAMES)
    record.shown = values + (bool(settings.auto_colour),)
    ctl.panel_shows = shows
    with properties.writing_values():
        for name, value in zip(FILL_NAMES, values):
            if not _same(getattr(settings, name), value):
                setattr(settings, name, value)


def _same(a, b) -> bool:
    if isinstance(b, bool):
        return bool(a) == b
    return abs(float(a) - float(b)) <= 1e-4 * max(1.0, abs(float(b)))


def fill_values_changed(obj, frame: int, layer=None, renamed: bool = False) -> bool:
    """Property update: regenerate the pending suggestion of ``layer`` (default: the
    active one) at ``frame`` with the panel's values.  Returns True when it must be asked
    again shortly: the suggestion is still being read back (``renamed``: the layer was
    renamed since the change was made, and its record is read again).

    Runs as an automatic step: problems become the panel's status, never a traceback.
    """
    ctl, record = _active_record(obj, frame, layer)
    if ctl is not None and record is None and renamed:
        try:
            _record(obj, frame, layer)        # the renamed layer's record, read again
        except ARTIST_ERRORS:
            return False
        ctl, record = _active_record(obj, frame, layer)
    if record is None:
        return False
    if record.pending is None and ctl.restoring(record):
        if _wait(obj, None):
            ctl.drain(obj)                    # a script: the read-back lands now
        else:
            ctl.poll(obj)                     # what finished lands; the rest, shortly
            if record.pending is None and ctl.restoring(record):
                return True
    # a change that left nothing to suggest keeps the slider live: the next change fills
    # again from the suggestion it was made from
    base = record.emptied_from if record.pending is None else None
    if record.pending is None and base is None:
        return False
    settings = obj.autostroke
    values = tuple(_clamped(settings, n, getattr(settings, n)) for n in FILL_NAMES) \
        + (bool(settings.auto_colour),)
    if record.shown is not None and all(map(_same, values, record.shown)):
        return False                             # what the suggestion shown was made with
    record.shown = values
    changes = dict(zip(FILL_NAMES, values[:4]))
    try:
        regenerate(obj, frame, base=base, layer=layer, **changes)
    except ControllerError as exc:
        record.shown = None                      # refused at once: the same value may retry
        # the panel says what the preview was made with again (it kept the refused number
        # over the old suggestion); the status says why, on the refused record
        ctl.panel_shows = None
        show_values(obj, bpy.context.scene.frame_current)
        ctl.refuse(str(exc), record.key)
    return False


def has_pending(obj, frame: int) -> bool:
    """A suggestion waits in the active layer's preview at this frame (cheap: for poll)."""
    layer = obj.data.layers.active
    if layer is None:
        return False
    from .live import preview_layer_name

    preview = obj.data.layers.get(preview_layer_name(layer.name))
    if preview is None:
        return False
    shown = preview.get_frame_at(frame)
    kf = layer.get_frame_at(frame)
    return shown is not None and kf is not None and shown.frame_number == kf.frame_number \
        and gpa.stroke_count(shown.drawing) > 0


def panel_status(obj, frame: int) -> dict:
    """What the panel shows, always from the state in memory or in the file (never a
    number stored in the file that could be stale)."""
    out = {"exemplar": 0, "region_pixels": 0, "suggested": 0, "ms": 0.0, "status": "",
           "notes": [], "running": False}
    layer = obj.data.layers.active
    ctl, record = _active_record(obj, frame)
    # the controller first: a deleted object's watch flag under this name goes with it
    out["running"] = is_watching(obj)
    if ctl is not None:
        out["status"] = ctl.describe(record, obj)
    if layer is None:
        return out
    kf = gpa.keyframe_at(layer, frame)
    if kf is None:
        return out
    if has_pending(obj, frame):
        from .live import preview_layer_name

        preview = obj.data.layers.get(preview_layer_name(layer.name))
        out["suggested"] = gpa.stroke_count(preview.get_frame_at(frame).drawing)
    if record is not None and record.pending is not None:
        sug = record.pending.suggestion
        out["exemplar"] = len(sug.exemplar)
        out["region_pixels"] = int(np.count_nonzero(sug.region))
        out["ms"] = 1e3 * sug.timings.get("total", sug.timings.get("synthesis", 0.0))
        out["notes"] = list(sug.notes)         # where the suggestion left inference's values
    elif out["suggested"]:
        saved = saved_state.read_saved(obj.data, layer.name, kf.frame_number)
        if saved is not None:
            out["exemplar"] = len(saved.exemplar)
            out["region_pixels"] = saved.region_pixels
    return out


# ---- animation: carry to frames, import a shot ---------------------------------------------

def carry_frames(obj, frame: int, *, frame_start=None, frame_end=None,
                 keyframes: bool = False) -> list[int]:
    """The target frames: a range, or the active layer's other keyframes."""
    layer = obj.data.layers.active
    if keyframes:
        return sorted(f.frame_number for f in layer.frames if f.frame_number != frame)
    if frame_start is None or frame_end is None or frame_end < frame_start:
        raise ControllerError("Give a frame range (start <= end) to carry to.")
    return list(range(int(frame_start), int(frame_end) + 1))


def start_carry(obj, frame: int, frames, boil: str = "HOLD"):
    """Start carrying the active layer's fill at ``frame`` to ``frames`` on the worker."""
    from . import carry

    ctl, ref, layer, kf, record = _record(obj, frame)
    if boil not in carry.BOILS:
        raise ControllerError(f"Unknown boil {boil!r}; use one of {sorted(carry.BOILS)}.")
    ctl.drain(obj)                       # a suggestion being read back from the file lands
    return carry.start_carry(ctl, obj, layer, kf, ref, frames, carry.BOILS[boil])


def carry_to_frames(obj, frame: int, frames, boil: str = "HOLD", *, progress=None) -> list:
    """Carry and wait (scripts, headless): every frame written when this returns."""
    run = start_carry(obj, frame, frames, boil)
    said = None
    try:
        while not run.done():
            if run.results.empty():
                try:
                    run.future.exception(timeout=0.05)
                except TimeoutError:
                    pass
            run.write_ready(obj)
            if progress is not None and said != len(run.written):
                said = len(run.written)         # once per frame written, not per wait
                progress(said, run.total)
    except KeyboardInterrupt:
        run.cancel()
        run.future.exception()
        run.write_ready(obj)
        raise
    run.write_ready(obj)
    message = run.error()
    if message:
        raise ControllerError(message)
    return sorted(run.written)


def import_shot(obj, frame: int, folder) -> list[int]:
    """Write a shot's frame files (computed by ``python -m autostroke_farm``) as the
    active layer's keyframes, marked autocompleted."""
    from . import carry

    ctl = controller_for(obj)
    ref = reference_of(obj)
    layer, kf = ctl.where(obj, frame)
    plane_y = 0.0
    if kf is not None:
        record, _, _ = ctl.sync(obj, layer, kf, ref)
        plane_y = record.plane_y
    return carry.import_shot(ctl, obj, layer, ref, folder, plane_y)


def shot_gaps(folder) -> str:
    """A sentence naming the frames missing between a shot folder's first and last frame
    files ("" when there are none)."""
    from ._core import shotfiles

    missing = shotfiles.missing_frames(folder) if Path(folder).is_dir() else []
    if not missing:
        return ""
    shown = ", ".join(str(f) for f in missing[:8]) + (", ..." if len(missing) > 8 else "")
    return (f"The shot's folder has no file for {len(missing)} frame(s) between its first and "
            f"last ({shown}): a chunk failed or is still running; run it and import again.")


def export_style(obj, frame: int, path) -> Path:
    """Save the active layer's fill at ``frame`` as a style file a farm carries."""
    from . import carry

    ctl, ref, layer, kf, record = _record(obj, frame)
    ctl.drain(obj)
    return carry.export_style(ctl, obj, layer, kf, ref, path)
