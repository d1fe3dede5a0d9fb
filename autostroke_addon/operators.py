"""Operators: thin shells over plain functions, every one usable headless.

Each ``bpy.ops.autostroke.*`` gathers the context, calls one function below and reports
what happened.  The functions raise :class:`ControllerError` with a sentence for the
artist; operators turn that into a report and CANCELLED, never a traceback.
"""

from __future__ import annotations

from pathlib import Path

import bpy
import numpy as np

from . import gp_adapter as gpa
from . import properties
from .controller import (PREVIEW_LAYER, TARGET_KEY, Controller, ControllerError,
                         clear_preview, drawing_at, preview_layer, target_of)
from .reference_map import image_of, layer_to_world

CONTROLLERS: dict[str, Controller] = {}
"""One controller per Grease Pencil object name, for this Blender session only."""


# ---- plain functions ------------------------------------------------------------------------

def gp_object(context):
    obj = context.active_object
    if obj is None or obj.type != "GREASEPENCIL":
        raise ControllerError("Select a Grease Pencil object (the active object is "
                              f"{'nothing' if obj is None else obj.type.lower()}).")
    return obj


def controller_for(obj, *, synchronous: bool = True) -> Controller:
    settings = obj.autostroke
    ref = settings.reference
    if ref is None:
        raise ControllerError("Set a reference image first (Autostroke panel > Reference).")
    ctl = CONTROLLERS.get(obj.name)
    if ctl is None or ctl.reference_name != ref.name or ctl.synchronous != synchronous:
        if ctl is not None:
            ctl.close()
        ctl = Controller(obj, ref, synchronous=synchronous)
        CONTROLLERS[obj.name] = ctl
    ctl.auto_colour = settings.auto_colour
    return ctl


def set_reference(obj, *, filepath: str = "", reference=None):
    """Make ``reference`` (an image empty or plane) or a new image plane from ``filepath``
    the reference of the Grease Pencil object ``obj``."""
    if reference is None:
        path = Path(bpy.path.abspath(filepath)) if filepath else None
        if path is None or not path.is_file():
            raise ControllerError(f"There is no image file at {filepath!r}; choose an "
                                  "existing image.")
        before = {o.name for o in bpy.data.objects}
        result = bpy.ops.image.import_as_mesh_planes(
            files=[{"name": path.name}], directory=str(path.parent), align_axis="-Y",
            height=2.0, shader="EMISSION", offset=False)
        # identify the plane by name and by the image it shows (object identity is not
        # stable across an operator call)
        new = [o for o in bpy.data.objects if o.name not in before and image_of(o) is not None
               and Path(bpy.path.abspath(image_of(o).filepath)).resolve() == path.resolve()]
        if "FINISHED" not in result or not new:
            raise ControllerError(f"Blender could not import {path.name!r} as an image "
                                  "plane; save it as PNG or JPEG.")
        reference = new[0]
        # just behind the drawing, which is drawn on the front (X-Z) plane through its origin
        reference.location = (obj.location.x, obj.location.y + 0.05, obj.location.z)
        bpy.context.view_layer.objects.active = obj
    if image_of(reference) is None:
        raise ControllerError(f"{reference.name!r} is neither an image empty nor an image "
                              "plane; pick one that shows an image.")
    obj.autostroke.reference = reference
    ctl = CONTROLLERS.pop(obj.name, None)
    if ctl is not None:
        ctl.close()
    return reference


def update_status(obj, ctl: Controller) -> None:
    settings = obj.autostroke
    session = ctl.session(obj)
    sug = session.suggestion if session is not None else None
    properties._regenerate.writing = True
    try:
        settings.exemplar_size = len(sug.exemplar) if sug else 0
        settings.region_pixels = int(sug.region.sum()) if sug else 0
        settings.suggestion_count = len(sug) if sug else 0
        settings.analysis_ms = 1e3 * (sug.timings.get("total", 0.0) if sug else 0.0)
        if sug is not None:
            settings.spacing = max(sug.params.spacing, 0.5)
            settings.lightness_coeff = sug.params.lightness_coeff
            settings.gradient_coeff = sug.params.gradient_coeff
            settings.follow_flow = sug.params.follow_flow
    finally:
        properties._regenerate.writing = False


def suggest(context, obj) -> int:
    """Read the drawing and suggest from the current history now. Returns the count."""
    ctl = controller_for(obj)
    ctl.tick(wait=True)
    ctl.request(wait=True)
    update_status(obj, ctl)
    return obj.autostroke.suggestion_count


def watch_step(context, obj, *, synchronous: bool = False) -> str | None:
    """What the modal watcher does on each timer event."""
    ctl = controller_for(obj, synchronous=synchronous)
    status = ctl.tick(wait=synchronous)
    update_status(obj, ctl)
    return status


def pending_preview(obj, frame: int):
    layer = preview_layer(obj.data, create=False)
    if layer is None:
        return None, None
    drawing = drawing_at(layer, frame)
    if drawing is None or len(drawing.curve_offsets) - 1 == 0:
        return layer, None
    return layer, drawing


def accept(obj, frame: int, *, only_selected: bool = False) -> int:
    """Move the pending suggestion (or its selected strokes) into its layer, marked as
    autocompleted; the rest of the preview is discarded.  Returns the count moved."""
    gp = obj.data
    _, preview = pending_preview(obj, frame)
    if preview is None:
        raise ControllerError("There is no suggestion to accept; draw a few similar "
                              "strokes first.")
    target = target_of(gp)
    if target is None:
        raise ControllerError("The suggestion's layer is gone; reject it and draw again.")
    if target.lock:
        raise ControllerError(f"The layer {target.name!r} is locked; unlock it to accept.")
    count = len(preview.curve_offsets) - 1
    chosen = np.flatnonzero(gpa.selected_strokes(preview)) if only_selected \
        else np.arange(count)
    if only_selected and len(chosen) == 0:
        raise ControllerError("No suggested stroke is selected; select some with lasso or "
                              "box select in Edit mode, or accept all.")
    dst = drawing_at(target, frame, create=True)
    moved = gpa.move_strokes(preview, dst, chosen, kind=gpa.KIND_AUTOCOMPLETED)
    clear_preview(gp, frame)
    if TARGET_KEY in gp:
        del gp[TARGET_KEY]
    ctl = CONTROLLERS.get(obj.name)
    session = ctl.session(obj) if ctl is not None else None
    if session is not None:
        session.reject()          # the next tick adds the accepted strokes to the history
    return len(moved)


def reject(obj, frame: int) -> int:
    removed = clear_preview(obj.data, frame)
    if TARGET_KEY in obj.data:
        del obj.data[TARGET_KEY]
    ctl = CONTROLLERS.get(obj.name)
    session = ctl.session(obj) if ctl is not None else None
    if session is not None:
        session.reject()
    return removed


def regenerate(obj, **changes) -> int:
    ctl = controller_for(obj)
    session = ctl.session(obj)
    if session is None or session.suggestion is None:
        raise ControllerError("There is no suggestion to regenerate; draw a few similar "
                              "strokes first.")
    ctl.request(wait=True, **changes)
    update_status(obj, ctl)
    return obj.autostroke.suggestion_count


def regenerate_from_settings(context, obj) -> None:
    """Property update: regenerate the pending suggestion with the panel's values."""
    ctl = CONTROLLERS.get(obj.name)
    session = ctl.session(obj) if ctl is not None else None
    if session is None or session.suggestion is None:
        return
    s = obj.autostroke
    try:
        regenerate(obj, spacing=s.spacing, lightness_coeff=s.lightness_coeff,
                   gradient_coeff=s.gradient_coeff, follow_flow=s.follow_flow)
    except (ControllerError, ValueError) as exc:
        s.status = str(exc)


def _pixels(points) -> np.ndarray:
    """A flat [x0, y0, x1, y1, ...] list of reference pixels as an (N, 2) array."""
    arr = np.asarray(points, dtype=np.float64).ravel()
    if arr.size % 2:
        raise ControllerError("Points must come in x, y pairs (reference pixels).")
    return arr.reshape(-1, 2)


def edit_region(obj, points, mode: str = "new") -> int:
    """New / add / subtract region along a closed intelligent-scissors loop."""
    pts = _pixels(points)
    if len(pts) < 3:
        raise ControllerError(f"A scissors region needs at least three points to close a "
                              f"loop; got {len(pts)}.")
    sug = controller_for(obj).edit(lambda s: s.edit_region(pts, mode.lower()))
    return _after_edit(obj, sug)


def expand_region(obj, width: float) -> int:
    """Grow the suggestion's region by ``width`` reference pixels and fill again."""
    if width < 0:
        raise ControllerError(f"The expansion width must be zero or more pixels, got "
                              f"{width:g}; use a subtract region to shrink.")
    return _after_edit(obj, controller_for(obj).edit(lambda s: s.expand_region(width)))


def bend_orientation(obj, points, radius: float) -> int:
    """Bend the orientation along a drag (reference pixels); touched suggestions turn."""
    pts = _pixels(points)
    if len(pts) < 2:
        raise ControllerError("An orientation gesture needs at least two points: drag "
                              "across the canvas.")
    return _after_edit(obj, controller_for(obj).edit(
        lambda s: s.bend_orientation(pts, radius)))


def _after_edit(obj, sug) -> int:
    ctl = CONTROLLERS[obj.name]
    update_status(obj, ctl)
    return len(sug)


def select_strokes(obj, kind: str, frame: int) -> int:
    """Select the artist's (MANUAL) or the accepted (AUTOCOMPLETED) strokes of the active
    layer, so Blender's own tools can change them; returns how many are selected."""
    layer = obj.data.layers.active
    if layer is None or layer.name == PREVIEW_LAYER:
        raise ControllerError("Make a drawing layer active (not the preview layer).")
    drawing = drawing_at(layer, frame)
    if drawing is None:
        raise ControllerError("The active layer has no drawing on this frame.")
    want = gpa.KIND_MANUAL if kind == "MANUAL" else gpa.KIND_AUTOCOMPLETED
    gpa.select_strokes(drawing, gpa.stroke_kinds(drawing) == want)
    return int(np.sum(gpa.stroke_kinds(drawing) == want))


def batch_fill(obj, frame: int, region_mode: str, points=(), at=None) -> int:
    """Fill with the strokes selected in Edit mode, no inference (the paper's batch mode).

    ``region_mode``: ``"SCISSORS"`` (a loop through ``points``), ``"LABEL"`` (the label
    segment under the pixel ``at``) or ``"WHOLE"`` (the whole reference).  The filling
    properties are the panel's.
    """
    from ._core import core

    ctl = controller_for(obj)
    ctl.tick(wait=True)
    session = ctl.session(obj)
    layer = ctl.watched_layer(obj)
    drawing = drawing_at(layer, frame)
    if session is None or drawing is None:
        raise ControllerError("Draw and select the exemplar strokes first.")
    selected = np.flatnonzero(gpa.selected_strokes(drawing)
                              & (gpa.stroke_kinds(drawing) == gpa.KIND_MANUAL))
    if drawing.attributes.get(".selection") is None or len(selected) == 0:
        raise ControllerError("Select the exemplar strokes in Edit mode first (batch fill "
                              "repeats the selected strokes).")
    # the session's history is the drawing's strokes in order, so indices carry over
    buf = gpa.read_drawing(drawing)
    sigs = gpa.stroke_signatures(buf).tolist()
    known = ctl.known[(layer.name, frame)]
    exemplar = [known.index(sigs[i]) for i in selected]
    ref = session.reference
    if region_mode == "WHOLE":
        region = np.ones(ref.shape, bool)
    elif region_mode == "LABEL":
        if at is None:
            raise ControllerError("Pick the segment: give the pixel to take the label at.")
        x, y = at
        h, w = ref.shape
        if not (0 <= x < w and 0 <= y < h):
            raise ControllerError("The picked point is off the reference; pick inside it.")
        region = ref.labels == ref.labels[int(y), int(x)]
    elif region_mode == "SCISSORS":
        pts = _pixels(points)
        if len(pts) < 3:
            raise ControllerError("A scissors region needs at least three points.")
        region = core.region.scissors_region(ref, pts)
    else:
        raise ControllerError(f"Unknown region mode {region_mode!r}.")
    s = obj.autostroke
    params = core.FillParams(s.spacing, s.lightness_coeff, s.gradient_coeff, s.follow_flow)
    try:
        sug = session.batch_fill(exemplar, region, params)
    except ValueError as exc:
        raise ControllerError(str(exc)) from exc
    ctl.write_suggestion(obj, layer, frame, sug, layer_to_world(obj, layer))
    update_status(obj, ctl)
    return len(sug)


KIND_VIEW_LAYERS = {gpa.KIND_MANUAL: ("Autostroke View: Manual", (0.0, 0.0, 0.0)),
                    gpa.KIND_AUTOCOMPLETED: ("Autostroke View: Autocompleted",
                                             (0.9, 0.05, 0.05))}
HIDDEN_KEY = "autostroke_view_hidden"


def kind_view(obj, frame: int, enable: bool) -> int:
    """Show manual strokes black and autocompleted ones red, changing no stroke.

    On: copies of the strokes go to two tinted, locked display layers and the drawing
    layers are hidden.  Off: the display layers go and the hidden layers come back.
    Returns the number of strokes shown.
    """
    gp = obj.data
    names = {n for n, _ in KIND_VIEW_LAYERS.values()}
    for name in names:                                   # always start from clean
        layer = gp.layers.get(name)
        if layer is not None:
            gp.layers.remove(layer)
    for name in gp.get(HIDDEN_KEY, []):
        layer = gp.layers.get(name)
        if layer is not None:
            layer.hide = False
    if HIDDEN_KEY in gp:
        del gp[HIDDEN_KEY]
    if not enable:
        return 0
    active = gp.layers.active
    sources = [l for l in gp.layers if l.name != PREVIEW_LAYER and l.name not in names
               and not l.hide]
    shown = 0
    for kind, (name, tint) in KIND_VIEW_LAYERS.items():
        view = gp.layers.new(name, set_active=False)
        view.tint_color, view.tint_factor, view.use_lights = tint, 1.0, False
        target = view.frames.new(frame).drawing
        for layer in sources:
            d = drawing_at(layer, frame)
            if d is None:
                continue
            idx = np.flatnonzero(gpa.stroke_kinds(d) == kind)
            if len(idx):
                shown += gpa.append_strokes(target, gpa.read_drawing(d).take(idx)).size
        view.lock = True
    for layer in sources:
        layer.hide = True
    gp[HIDDEN_KEY] = [l.name for l in sources]
    if active is not None:
        gp.layers.active = active
    return shown


VIEWS = ("CANVAS", "REFERENCE", "DRAWING")


def switch_view(obj, view: str | None = None) -> str:
    """Canvas (both), reference only, drawing only; without ``view``, the next one."""
    settings = obj.autostroke
    ref = settings.reference
    if ref is None:
        raise ControllerError("Set a reference image first.")
    view = view or VIEWS[(VIEWS.index(settings.view) + 1) % len(VIEWS)]
    obj.hide_viewport = view == "REFERENCE"
    ref.hide_viewport = view == "DRAWING"
    settings.view = view
    return view


# ---- operators ---------------------------------------------------------------------------

class _GPOperator:
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and obj.type == "GREASEPENCIL"

    def run(self, context, fn):
        try:
            return fn()
        except ControllerError as exc:
            self.report({"ERROR"}, str(exc))
            return None


class AUTOSTROKE_OT_set_reference(_GPOperator, bpy.types.Operator):
    """Use an image file or an image object in the scene as the reference"""
    bl_idname = "autostroke.set_reference"
    bl_label = "Set Reference"

    filepath: bpy.props.StringProperty(subtype="FILE_PATH", default="")
    object_name: bpy.props.StringProperty(name="Reference Object", default="")

    def invoke(self, context, event):
        if self.object_name or self.filepath:
            return self.execute(context)
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        def go():
            obj = gp_object(context)
            ref = None
            if self.object_name:
                ref = bpy.data.objects.get(self.object_name)
                if ref is None:
                    raise ControllerError(f"There is no object named {self.object_name!r}.")
            return set_reference(obj, filepath=self.filepath, reference=ref)
        ref = self.run(context, go)
        if ref is None:
            return {"CANCELLED"}
        self.report({"INFO"}, f"Reference: {ref.name}")
        return {"FINISHED"}


class AUTOSTROKE_OT_suggest(_GPOperator, bpy.types.Operator):
    """Analyse the strokes drawn so far and suggest now"""
    bl_idname = "autostroke.suggest"
    bl_label = "Suggest"

    def execute(self, context):
        count = self.run(context, lambda: suggest(context, gp_object(context)))
        if count is None:
            return {"CANCELLED"}
        self.report({"INFO"}, f"{count} strokes suggested" if count else
                    "No repetition found: draw two or more similar strokes")
        return {"FINISHED"}


class AUTOSTROKE_OT_accept(_GPOperator, bpy.types.Operator):
    """Accept every suggested stroke"""
    bl_idname = "autostroke.accept"
    bl_label = "Accept"

    def execute(self, context):
        n = self.run(context, lambda: accept(gp_object(context), context.scene.frame_current))
        if n is None:
            return {"CANCELLED"}
        self.report({"INFO"}, f"Accepted {n} strokes")
        return {"FINISHED"}


class AUTOSTROKE_OT_accept_selected(_GPOperator, bpy.types.Operator):
    """Accept the suggested strokes selected in Edit mode (lasso or box select)"""
    bl_idname = "autostroke.accept_selected"
    bl_label = "Accept Selected"

    def execute(self, context):
        n = self.run(context, lambda: accept(gp_object(context), context.scene.frame_current,
                                             only_selected=True))
        if n is None:
            return {"CANCELLED"}
        self.report({"INFO"}, f"Accepted {n} selected strokes")
        return {"FINISHED"}


class AUTOSTROKE_OT_reject(_GPOperator, bpy.types.Operator):
    """Discard the suggestion"""
    bl_idname = "autostroke.reject"
    bl_label = "Reject"

    def execute(self, context):
        n = self.run(context, lambda: reject(gp_object(context), context.scene.frame_current))
        if n is None:
            return {"CANCELLED"}
        return {"FINISHED"}


class AUTOSTROKE_OT_regenerate(_GPOperator, bpy.types.Operator):
    """Suggest again with the panel's filling properties"""
    bl_idname = "autostroke.regenerate"
    bl_label = "Regenerate"

    def execute(self, context):
        def go():
            obj = gp_object(context)
            s = obj.autostroke
            return regenerate(obj, spacing=s.spacing, lightness_coeff=s.lightness_coeff,
                              gradient_coeff=s.gradient_coeff, follow_flow=s.follow_flow)
        n = self.run(context, go)
        if n is None:
            return {"CANCELLED"}
        self.report({"INFO"}, f"{n} strokes suggested")
        return {"FINISHED"}


class AUTOSTROKE_OT_switch_view(_GPOperator, bpy.types.Operator):
    """Cycle the view: canvas, reference only, drawing only"""
    bl_idname = "autostroke.switch_view"
    bl_label = "Switch View"

    view: bpy.props.EnumProperty(items=[("NEXT", "Next", "")] + [
        (v, v.title(), "") for v in VIEWS], default="NEXT")

    def execute(self, context):
        v = self.run(context, lambda: switch_view(
            gp_object(context), None if self.view == "NEXT" else self.view))
        return {"CANCELLED"} if v is None else {"FINISHED"}


class AUTOSTROKE_OT_toggle_auto_colour(_GPOperator, bpy.types.Operator):
    """Colour suggested strokes from the reference under them"""
    bl_idname = "autostroke.toggle_auto_colour"
    bl_label = "Auto Colour"

    def execute(self, context):
        obj = context.active_object
        obj.autostroke.auto_colour = not obj.autostroke.auto_colour
        ctl = CONTROLLERS.get(obj.name)
        if ctl is not None:
            ctl.auto_colour = obj.autostroke.auto_colour
            for session in ctl.sessions.values():
                session.auto_colour = ctl.auto_colour
        return {"FINISHED"}


class AUTOSTROKE_OT_edit_region(_GPOperator, bpy.types.Operator):
    """Make, add to or cut from the region along an edge-snapping loop through points"""
    # from a script: points=[{"name": "", "co": (x, y)}, ...] in reference pixels
    bl_idname = "autostroke.edit_region"
    bl_label = "Scissors Region"

    points: bpy.props.CollectionProperty(type=properties.AutostrokePoint,
                                         description="Anchors, reference pixels")
    mode: bpy.props.EnumProperty(items=[("NEW", "New", ""), ("ADD", "Add", ""),
                                        ("SUBTRACT", "Subtract", "")], default="NEW")

    def execute(self, context):
        n = self.run(context, lambda: edit_region(
            gp_object(context), [tuple(p.co) for p in self.points], self.mode))
        if n is None:
            return {"CANCELLED"}
        self.report({"INFO"}, f"{n} strokes suggested")
        return {"FINISHED"}


class AUTOSTROKE_OT_expand_region(_GPOperator, bpy.types.Operator):
    """Grow the suggestion's region by a width"""
    bl_idname = "autostroke.expand_region"
    bl_label = "Expand Region"

    width: bpy.props.FloatProperty(name="Width", default=10.0, subtype="PIXEL",
                                   description="Reference pixels")

    def execute(self, context):
        n = self.run(context, lambda: expand_region(gp_object(context), self.width))
        return {"CANCELLED"} if n is None else {"FINISHED"}


class AUTOSTROKE_OT_bend_orientation(_GPOperator, bpy.types.Operator):
    """Bend the stroke orientation along a drag; suggestions it touches turn"""
    # from a script: points=[{"name": "", "co": (x, y)}, ...] in reference pixels
    bl_idname = "autostroke.bend_orientation"
    bl_label = "Orientation Gesture"

    points: bpy.props.CollectionProperty(type=properties.AutostrokePoint,
                                         description="The drag, reference pixels")
    radius: bpy.props.FloatProperty(name="Radius", default=20.0, min=0.1, subtype="PIXEL")

    def execute(self, context):
        n = self.run(context, lambda: bend_orientation(
            gp_object(context), [tuple(p.co) for p in self.points], self.radius))
        return {"CANCELLED"} if n is None else {"FINISHED"}


class AUTOSTROKE_OT_select_strokes(_GPOperator, bpy.types.Operator):
    """Select the manual or the autocompleted strokes of the active layer"""
    bl_idname = "autostroke.select_strokes"
    bl_label = "Select Strokes"

    kind: bpy.props.EnumProperty(items=[("MANUAL", "Manual", ""),
                                        ("AUTOCOMPLETED", "Autocompleted", "")])

    def execute(self, context):
        n = self.run(context, lambda: select_strokes(gp_object(context), self.kind,
                                                     context.scene.frame_current))
        if n is None:
            return {"CANCELLED"}
        self.report({"INFO"}, f"{n} {self.kind.lower()} strokes selected")
        return {"FINISHED"}


class AUTOSTROKE_OT_batch_fill(_GPOperator, bpy.types.Operator):
    """Fill a region with the strokes selected in Edit mode, using the panel's properties"""
    # from a script: points=[{"name": "", "co": (x, y)}, ...] for SCISSORS, at=(x, y)
    # for LABEL, all in reference pixels
    bl_idname = "autostroke.batch_fill"
    bl_label = "Batch Fill"

    region: bpy.props.EnumProperty(items=[
        ("WHOLE", "Whole Reference", ""), ("LABEL", "Label Segment", ""),
        ("SCISSORS", "Scissors", "")], default="WHOLE")
    points: bpy.props.CollectionProperty(type=properties.AutostrokePoint)
    at: bpy.props.FloatVectorProperty(name="Pick", size=2, default=(-1.0, -1.0))

    def execute(self, context):
        n = self.run(context, lambda: batch_fill(
            gp_object(context), context.scene.frame_current, self.region,
            [tuple(p.co) for p in self.points],
            tuple(self.at) if self.at[0] >= 0 else None))
        if n is None:
            return {"CANCELLED"}
        self.report({"INFO"}, f"{n} strokes suggested")
        return {"FINISHED"}


class AUTOSTROKE_OT_kind_view(_GPOperator, bpy.types.Operator):
    """Show manual strokes black and autocompleted ones red (no stroke is changed)"""
    bl_idname = "autostroke.kind_view"
    bl_label = "Manual / Autocompleted View"

    enable: bpy.props.BoolProperty(default=True)

    def execute(self, context):
        n = self.run(context, lambda: kind_view(gp_object(context),
                                                context.scene.frame_current, self.enable))
        return {"CANCELLED"} if n is None else {"FINISHED"}


class AUTOSTROKE_OT_autocomplete(_GPOperator, bpy.types.Operator):
    """Watch the strokes you draw and suggest how to continue them (Esc to stop)"""
    bl_idname = "autostroke.autocomplete"
    bl_label = "Autocomplete"
    bl_options = {"REGISTER"}

    _timer = None

    def execute(self, context):
        # without a window (headless) one synchronous watch step is all a call can do
        done = self.run(context, lambda: watch_step(context, gp_object(context),
                                                    synchronous=True) or True)
        return {"CANCELLED"} if done is None else {"FINISHED"}

    def invoke(self, context, event):
        obj = context.active_object
        if obj.autostroke.running:
            obj.autostroke.running = False          # the toggle: the running modal stops
            return {"FINISHED"}
        try:
            controller_for(obj, synchronous=False)
        except ControllerError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        obj.autostroke.running = True
        self._obj_name = obj.name
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.modal_handler_add(self)
        from . import overlay
        overlay.enable()
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        obj = bpy.data.objects.get(getattr(self, "_obj_name", ""))
        if obj is None or not obj.autostroke.running or event.type == "ESC":
            return self._finish(context, obj)
        if event.type == "TIMER":
            try:
                watch_step(context, obj)
                obj.autostroke.status = ""
            except ControllerError as exc:
                obj.autostroke.status = str(exc)
        return {"PASS_THROUGH"}

    def _finish(self, context, obj):
        # the one exit path: timer, overlay and the running flag are restored together
        if self._timer is not None:
            context.window_manager.event_timer_remove(self._timer)
            self._timer = None
        from . import overlay
        overlay.disable()
        if obj is not None:
            obj.autostroke.running = False
        return {"FINISHED"}


CLASSES = (
    AUTOSTROKE_OT_set_reference,
    AUTOSTROKE_OT_suggest,
    AUTOSTROKE_OT_accept,
    AUTOSTROKE_OT_accept_selected,
    AUTOSTROKE_OT_reject,
    AUTOSTROKE_OT_regenerate,
    AUTOSTROKE_OT_switch_view,
    AUTOSTROKE_OT_toggle_auto_colour,
    AUTOSTROKE_OT_edit_region,
    AUTOSTROKE_OT_expand_region,
    AUTOSTROKE_OT_bend_orientation,
    AUTOSTROKE_OT_select_strokes,
    AUTOSTROKE_OT_batch_fill,
    AUTOSTROKE_OT_kind_view,
    AUTOSTROKE_OT_autocomplete,
)


def remove_previews() -> None:
    """Leave files clean: every preview layer goes (disabling the add-on, for one)."""
    for gp in gpa.grease_pencil_data():
        layer = gp.layers.get(PREVIEW_LAYER)
        if layer is not None:
            gp.layers.remove(layer)
        if TARGET_KEY in gp:
            del gp[TARGET_KEY]
        for name, _ in KIND_VIEW_LAYERS.values():
            view = gp.layers.get(name)
            if view is not None:
                gp.layers.remove(view)
        for name in gp.get(HIDDEN_KEY, []):
            if gp.layers.get(name) is not None:
                gp.layers[name].hide = False
        if HIDDEN_KEY in gp:
            del gp[HIDDEN_KEY]


def close_controllers() -> None:
    for ctl in CONTROLLERS.values():
        ctl.close()
    CONTROLLERS.clear()
