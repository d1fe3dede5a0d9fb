"""Operators: thin shells over :mod:`.actions`, every one usable headless.

Each ``bpy.ops.autostroke.*`` gathers the context, calls one plain function and reports
what happened.  The functions raise :class:`ControllerError` with a sentence for the
artist; operators turn that into a report and CANCELLED, never a traceback.

The module is long because it holds one short class per action (about twenty), each
mostly Blender's declarations (properties, descriptions, poll); the logic is in
:mod:`.actions`, so splitting the declarations apart would only scatter the menu.
"""

from __future__ import annotations

import traceback

import bpy

from . import actions, live, properties, views
from .live import ARTIST_ERRORS, ControllerError, n_strokes

REGION_MODES = [("NEW", "New", "Replace the region with the loop's inside"),
                ("ADD", "Add", "Add the loop's inside to the region"),
                ("SUBTRACT", "Subtract", "Cut the loop's inside from the region")]
"""The scissors' modes, shared by the operator and the interactive tool."""


def _frame(context) -> int:
    return context.scene.frame_current


class _GPOperator:
    bl_options = {"REGISTER", "UNDO"}
    edits = True
    """Whether the operator writes the object's strokes or settings (refused on linked
    data, which Blender does not save)."""

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        if obj is None or obj.type != "GREASEPENCIL":
            cls.poll_message_set("Select a Grease Pencil object.")
            return False
        if cls.edits:
            problem = actions.not_editable(obj)
            if problem:
                cls.poll_message_set(problem)
                return False
        return True

    def run(self, fn):
        try:
            return fn()
        except ARTIST_ERRORS as exc:
            self.report({"ERROR"}, str(exc))
            return None


class _PendingOperator(_GPOperator):
    """Greyed out unless a suggestion waits on the active layer at this frame."""

    @classmethod
    def poll(cls, context):
        if not super().poll(context):
            return False
        if not actions.has_pending(context.active_object, _frame(context)):
            cls.poll_message_set("There is no suggestion here; draw a few similar strokes "
                                 "first.")
            return False
        return True


class _PointsMixin:
    points: bpy.props.CollectionProperty(
        type=properties.AutostrokePoint,
        description="Points in reference pixels: [{'name': '', 'co': (x, y)}, ...]")

    def pixel_points(self):
        return [tuple(p.co) for p in self.points]


class AUTOSTROKE_OT_set_reference(_GPOperator, bpy.types.Operator):
    """Use an image file or an image object in the scene as the reference"""
    bl_idname = "autostroke.set_reference"
    bl_label = "Set Reference"

    filepath: bpy.props.StringProperty(subtype="FILE_PATH", default="",
                                       description="Image file to show behind the drawing")
    object_name: bpy.props.StringProperty(
        name="Reference Object", default="",
        description="An image empty or image plane already in the scene")
    filter_image: bpy.props.BoolProperty(default=True, options={"HIDDEN", "SKIP_SAVE"})
    filter_folder: bpy.props.BoolProperty(default=True, options={"HIDDEN", "SKIP_SAVE"})

    def invoke(self, context, event):
        if self.object_name or self.filepath:
            return self.execute(context)
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        def set_reference():
            obj = actions.gp_object(context)
            ref = None
            if self.object_name:
                ref = bpy.data.objects.get(self.object_name)
                if ref is None:
                    raise ControllerError(f"There is no object named {self.object_name!r}.")
            return actions.set_reference(obj, filepath=self.filepath, reference=ref)
        ref = self.run(set_reference)
        if ref is None:
            return {"CANCELLED"}
        self.report({"INFO"}, f"Reference: {ref.name}")
        return {"FINISHED"}


class AUTOSTROKE_OT_suggest(_GPOperator, bpy.types.Operator):
    """Analyse the strokes drawn so far and suggest now"""
    bl_idname = "autostroke.suggest"
    bl_label = "Suggest"

    def execute(self, context):
        obj = context.active_object
        count = self.run(lambda: actions.suggest(obj, _frame(context)))
        if count is None:
            return {"CANCELLED"}
        if count > 0:
            self.report({"INFO"}, f"{n_strokes(count)} suggested")
        else:
            status = actions.panel_status(obj, _frame(context))["status"]
            self.report({"INFO"}, status or "Suggesting…")
        return {"FINISHED"}


class AUTOSTROKE_OT_accept(_PendingOperator, bpy.types.Operator):
    """Accept every suggested stroke into the layer you drew in"""
    bl_idname = "autostroke.accept"
    bl_label = "Accept"

    def execute(self, context):
        n = self.run(lambda: actions.accept(context.active_object, _frame(context)))
        if n is None:
            return {"CANCELLED"}
        self.report({"INFO"}, f"Accepted {n} strokes")
        return {"FINISHED"}


class AUTOSTROKE_OT_accept_selected(_PendingOperator, bpy.types.Operator):
    """Accept the suggested strokes selected in Edit mode (lasso or box select); the
    others are discarded"""
    bl_idname = "autostroke.accept_selected"
    bl_label = "Accept Selected"

    def execute(self, context):
        n = self.run(lambda: actions.accept(context.active_object, _frame(context),
                                            only_selected=True))
        if n is None:
            return {"CANCELLED"}
        self.report({"INFO"}, f"Accepted {n} selected strokes")
        return {"FINISHED"}


class AUTOSTROKE_OT_reject(_PendingOperator, bpy.types.Operator):
    """Discard the suggestion (your strokes stay as they are)"""
    bl_idname = "autostroke.reject"
    bl_label = "Reject"

    def execute(self, context):
        n = self.run(lambda: actions.reject(context.active_object, _frame(context)))
        return {"CANCELLED"} if n is None else {"FINISHED"}


class AUTOSTROKE_OT_regenerate(_PendingOperator, bpy.types.Operator):
    """Suggest again with the panel's filling properties"""
    bl_idname = "autostroke.regenerate"
    bl_label = "Regenerate"

    def execute(self, context):
        def regenerate_with_panel_values():
            obj = context.active_object
            s = obj.autostroke
            return actions.regenerate(obj, _frame(context), spacing=s.spacing,
                                      lightness_coeff=s.lightness_coeff,
                                      gradient_coeff=s.gradient_coeff,
                                      follow_flow=s.follow_flow)
        n = self.run(regenerate_with_panel_values)
        if n is None:
            return {"CANCELLED"}
        if n >= 0:
            self.report({"INFO"}, f"{n_strokes(n)} suggested")
        return {"FINISHED"}


class AUTOSTROKE_OT_switch_view(_GPOperator, bpy.types.Operator):
    """Cycle the view: canvas, reference only, drawing only"""
    bl_idname = "autostroke.switch_view"
    bl_label = "Switch View"
    edits = False

    view: bpy.props.EnumProperty(
        name="View", description="The view to show",
        items=[("NEXT", "Next", "The next view in the cycle")] + [
            (v, v.title(), f"Show the {v.lower()} view") for v in views.VIEWS],
        default="NEXT")

    def execute(self, context):
        v = self.run(lambda: views.switch_view(
            context.active_object, None if self.view == "NEXT" else self.view))
        return {"CANCELLED"} if v is None else {"FINISHED"}


class AUTOSTROKE_OT_toggle_auto_colour(_GPOperator, bpy.types.Operator):
    """Colour suggested strokes from the reference under them (on / off)"""
    bl_idname = "autostroke.toggle_auto_colour"
    bl_label = "Auto Colour"

    def execute(self, context):
        settings = context.active_object.autostroke
        settings.auto_colour = not settings.auto_colour     # its update regenerates
        return {"FINISHED"}


class AUTOSTROKE_OT_edit_region(_PendingOperator, _PointsMixin, bpy.types.Operator):
    """Make, add to or cut from the region along an edge-snapping loop through points"""
    bl_idname = "autostroke.edit_region"
    bl_label = "Scissors Region"

    mode: bpy.props.EnumProperty(items=REGION_MODES, default="NEW", name="Mode",
                                 description="What the loop does to the region")

    def execute(self, context):
        n = self.run(lambda: actions.edit_region(context.active_object, _frame(context),
                                                 self.pixel_points(), self.mode))
        if n is None:
            return {"CANCELLED"}
        if n >= 0:
            self.report({"INFO"}, f"{n_strokes(n)} suggested")
        return {"FINISHED"}


class AUTOSTROKE_OT_expand_region(_PendingOperator, bpy.types.Operator):
    """Grow the suggestion's region by a width"""
    bl_idname = "autostroke.expand_region"
    bl_label = "Expand Region"

    width: bpy.props.FloatProperty(name="Width", default=10.0, subtype="PIXEL",
                                   description="How far the region grows, in reference "
                                               "pixels")

    def execute(self, context):
        n = self.run(lambda: actions.expand_region(context.active_object, _frame(context),
                                                   self.width))
        return {"CANCELLED"} if n is None else {"FINISHED"}


class AUTOSTROKE_OT_bend_orientation(_PendingOperator, _PointsMixin, bpy.types.Operator):
    """Bend the stroke orientation along a drag; suggestions it touches turn"""
    bl_idname = "autostroke.bend_orientation"
    bl_label = "Orientation Gesture"

    radius: bpy.props.FloatProperty(name="Radius", default=20.0, min=0.1, subtype="PIXEL",
                                    description="How far from the drag suggestions turn, "
                                                "in reference pixels")

    def execute(self, context):
        n = self.run(lambda: actions.bend_orientation(
            context.active_object, _frame(context), self.pixel_points(), self.radius))
        return {"CANCELLED"} if n is None else {"FINISHED"}


class AUTOSTROKE_OT_select_strokes(_GPOperator, bpy.types.Operator):
    """Select the manual or the autocompleted strokes of the active layer"""
    bl_idname = "autostroke.select_strokes"
    bl_label = "Select Strokes"

    kind: bpy.props.EnumProperty(
        name="Kind", description="Which strokes to select",
        items=[("MANUAL", "Manual", "The strokes you drew"),
               ("AUTOCOMPLETED", "Autocompleted", "The suggestions you accepted")])

    def execute(self, context):
        n = self.run(lambda: actions.select_strokes(context.active_object, self.kind,
                                                    _frame(context)))
        if n is None:
            return {"CANCELLED"}
        self.report({"INFO"}, f"{n} {self.kind.lower()} strokes selected")
        return {"FINISHED"}


class AUTOSTROKE_OT_batch_fill(_GPOperator, _PointsMixin, bpy.types.Operator):
    """Fill a region with the strokes selected in Edit mode, using the panel's properties"""
    # from a script: points for SCISSORS, at=(x, y) for LABEL, all in reference pixels
    bl_idname = "autostroke.batch_fill"
    bl_label = "Batch Fill"

    region: bpy.props.EnumProperty(
        name="Region", description="Where to fill", default="WHOLE",
        items=[("WHOLE", "Whole Reference", "Fill the whole reference image"),
               ("LABEL", "Label Segment", "Fill the segment under the picked pixel"),
               ("SCISSORS", "Scissors", "Fill inside a scissors loop through the points")])
    at: bpy.props.FloatVectorProperty(name="Pick", size=2, default=(-1.0, -1.0),
                                      description="The pixel whose segment LABEL fills")

    def execute(self, context):
        n = self.run(lambda: actions.batch_fill(
            context.active_object, _frame(context), self.region, self.pixel_points(),
            tuple(self.at) if self.at[0] >= 0 else None))
        if n is None:
            return {"CANCELLED"}
        if n >= 0:
            self.report({"INFO"}, f"{n_strokes(n)} suggested")
        return {"FINISHED"}


class AUTOSTROKE_OT_kind_view(_GPOperator, bpy.types.Operator):
    """Show manual strokes black and autocompleted ones red (no stroke is changed)"""
    bl_idname = "autostroke.kind_view"
    bl_label = "Manual / Autocompleted View"

    enable: bpy.props.BoolProperty(default=True, name="Enable",
                                   description="Turn the view on (off: back to normal)")

    @classmethod
    def description(cls, context, props):
        return ("Show manual strokes black and autocompleted ones red" if props.enable
                else "Back to the normal view")

    def execute(self, context):
        n = self.run(lambda: views.kind_view(context.active_object, _frame(context),
                                             self.enable))
        return {"CANCELLED"} if n is None else {"FINISHED"}


class AUTOSTROKE_OT_carry_to_frames(_GPOperator, bpy.types.Operator):
    """Fill a frame range (or the layer's keyframes) in the style of this frame's fill,
    following the reference sequence's motion"""
    bl_idname = "autostroke.carry_to_frames"
    bl_label = "Carry to Frames"

    frame_start: bpy.props.IntProperty(name="Start", default=1,
                                       description="First frame to fill")
    frame_end: bpy.props.IntProperty(name="End", default=48,
                                     description="Last frame to fill")
    use_keyframes: bpy.props.BoolProperty(
        name="Layer's Keyframes", default=False,
        description="Fill the active layer's other keyframes instead of a range")
    boil: bpy.props.EnumProperty(
        name="Boil", description="How strokes change from frame to frame", default="HOLD",
        items=[("HOLD", "Hold", "Strokes follow the subject: the same strokes, moved"),
               ("TWOS", "On Twos", "A new drawing every second frame, held in between"),
               ("THREES", "On Threes", "A new drawing every third frame"),
               ("EVERY", "Every Frame", "A new drawing on every frame")])

    _timer = None
    _run = None

    def _frames(self, context):
        return actions.carry_frames(context.active_object, _frame(context),
                                    frame_start=self.frame_start, frame_end=self.frame_end,
                                    keyframes=self.use_keyframes)

    def execute(self, context):
        if getattr(self, "_asked", False) and context.window is not None:
            return self._start(context)          # the dialog's OK: off the main thread
        obj = context.active_object
        frames = self.run(lambda: actions.carry_to_frames(
            obj, _frame(context), self._frames(context), self.boil))
        if frames is None:
            return {"CANCELLED"}
        self.report({"INFO"}, f"Carried to {len(frames)} frames")
        return {"FINISHED"}

    def invoke(self, context, event):
        # from the panel: ask for the range, the scene's by default, then carry with
        # Blender's progress bar (execute, called by the dialog's OK)
        scene = context.scene
        if not self.properties.is_property_set("frame_start"):
            self.frame_start = scene.frame_start
        if not self.properties.is_property_set("frame_end"):
            self.frame_end = scene.frame_end
        self._asked = True
        return context.window_manager.invoke_props_dialog(self)

    def _start(self, context):
        obj = context.active_object
        run = self.run(lambda: actions.start_carry(obj, _frame(context), self._frames(context),
                                                   self.boil))
        if run is None:
            return {"CANCELLED"}
        self._run = run
        wm = context.window_manager
        wm.progress_begin(0, run.total)
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        run = self._run
        obj = live.watched_object(run.obj_name, run.obj_uid)     # renamed meanwhile too
        if event.type == "ESC" and event.value == "PRESS":
            run.cancel()                  # the frame being computed is dropped, no more
        if event.type == "TIMER" and obj is not None:
            run.write_ready(obj)
            context.window_manager.progress_update(len(run.written))
            if context.workspace is not None:
                context.workspace.status_text_set(
                    f"Autostroke: carried {len(run.written)} of {run.total} frames · Esc "
                    "cancels (the frames done stay)")
        if not run.done():
            return {"RUNNING_MODAL"}
        if obj is not None:
            run.write_ready(obj)
        context.window_manager.event_timer_remove(self._timer)
        context.window_manager.progress_end()
        if context.workspace is not None:
            context.workspace.status_text_set(None)
        message = run.error()
        if message:
            self.report({"ERROR"}, message)
        else:
            self.report({"INFO"}, f"Carried to {len(run.written)} of {run.total} frames")
        # one undo step for the whole range, cancelled or not
        return {"FINISHED"} if run.written else {"CANCELLED"}


class AUTOSTROKE_OT_import_shot(_GPOperator, bpy.types.Operator):
    """Make the active layer's keyframes from a shot's frame files computed on a farm"""
    bl_idname = "autostroke.import_shot"
    bl_label = "Import Shot"

    directory: bpy.props.StringProperty(subtype="DIR_PATH", default="",
                                        description="Folder of frame_NNNNNN.npz files")

    def invoke(self, context, event):
        if self.directory:
            return self.execute(context)
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        frames = self.run(lambda: actions.import_shot(context.active_object, _frame(context),
                                                      bpy.path.abspath(self.directory)))
        if frames is None:
            return {"CANCELLED"}
        gaps = actions.shot_gaps(bpy.path.abspath(self.directory))
        if gaps:
            self.report({"WARNING"}, f"Imported {len(frames)} frames. {gaps}")
        else:
            self.report({"INFO"}, f"Imported {len(frames)} frames")
        return {"FINISHED"}


class AUTOSTROKE_OT_export_style(_GPOperator, bpy.types.Operator):
    """Save this frame's fill as a style file, for texturing the shot on a farm"""
    bl_idname = "autostroke.export_style"
    bl_label = "Export Style"
    edits = False
    bl_options = {"REGISTER"}

    filepath: bpy.props.StringProperty(subtype="FILE_PATH", default="//style.npz",
                                       description="Where to write the style (.npz)")

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        path = self.run(lambda: actions.export_style(
            context.active_object, _frame(context), bpy.path.abspath(self.filepath)))
        if path is None:
            return {"CANCELLED"}
        self.report({"INFO"}, f"Style written to {path}")
        return {"FINISHED"}


class AUTOSTROKE_OT_cancel(_GPOperator, bpy.types.Operator):
    """Cancel what Autostroke is computing (the watcher keeps running)"""
    bl_idname = "autostroke.cancel"
    bl_label = "Cancel"
    edits = False
    bl_options = {"REGISTER"}

    def execute(self, context):
        ctl = live.existing_controller(context.active_object)
        if ctl is None or not ctl.cancel():
            self.report({"INFO"}, "Nothing is being computed.")
        return {"FINISHED"}


class AUTOSTROKE_OT_autocomplete(_GPOperator, bpy.types.Operator):
    """Watch the strokes you draw and suggest how to continue them"""
    bl_idname = "autostroke.autocomplete"
    bl_label = "Autocomplete"
    bl_options = {"REGISTER"}

    _timer = None

    @classmethod
    def description(cls, context, props):
        obj = context.active_object
        if obj is not None and live.is_watching(obj):
            return "Stop watching your strokes"
        return ("Watch the strokes you draw and suggest how to continue them (Esc cancels "
                "a computation, or stops the watcher when nothing is computing)")

    def execute(self, context):
        # without a window (headless) one watch step, results written, is all a call can do
        def one_watch_step():
            obj = actions.gp_object(context)
            status = actions.watch_step(obj, _frame(context), wait=True)
            ctl = live.existing_controller(obj)
            return status, bool(status) and ctl is not None and status == ctl.last_error
        done = self.run(one_watch_step)
        if done is None:
            return {"CANCELLED"}
        status, failed = done
        if status:
            # a script tells a failed step by the report's level (the step itself never
            # raises for the artist's data)
            self.report({"WARNING"} if failed else {"INFO"}, status)
        return {"FINISHED"}

    def invoke(self, context, event):
        obj = context.active_object
        if live.is_watching(obj):
            actions.stop_watching(obj.name)        # the toggle: the running modal stops
            return {"FINISHED"}
        if self.run(lambda: actions.start_watching(obj)) is None:
            return {"CANCELLED"}
        self._obj_name, self._obj_uid = obj.name, obj.session_uid
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.modal_handler_add(self)
        from . import overlay
        overlay.enable()
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        try:
            return self._step(context, event)
        except Exception:                          # never leave the timer or overlay behind
            traceback.print_exc()
            return self._finish(context)

    def _step(self, context, event):
        obj = live.watched_object(getattr(self, "_obj_name", ""),
                                  getattr(self, "_obj_uid", None))
        if obj is None or obj.name not in live.WATCHING:
            return self._finish(context)
        self._obj_name = obj.name                  # renamed: watched on under the new name
        ctl = live.existing_controller(obj)
        if event.type == "ESC" and event.value == "PRESS":
            if ctl is not None and ctl.cancel():
                self._status(context, "Autostroke: cancelled")
                return {"RUNNING_MODAL"}
            return self._finish(context)
        if event.type == "TIMER":
            if ctl is not None:
                ctl.sight = _view_sight(context)
            try:
                status = actions.watch_step(obj, _frame(context))
            except ARTIST_ERRORS as exc:
                status = str(exc)
            busy = ctl.busy_line() if ctl is not None else ""
            self._status(context, f"Autostroke: {busy} · Esc cancels" if busy
                         else f"Autostroke: {status}" if status else "Autostroke: watching")
        return {"PASS_THROUGH"}

    def _status(self, context, text):
        if context.workspace is not None:
            context.workspace.status_text_set(text)

    def _finish(self, context):
        # the one exit path: timer, overlay, status text and the watch flag together
        if self._timer is not None:
            context.window_manager.event_timer_remove(self._timer)
            self._timer = None
        from . import overlay
        overlay.disable()
        if context.workspace is not None:
            context.workspace.status_text_set(None)
        actions.stop_watching(getattr(self, "_obj_name", ""))
        return {"FINISHED"}


def _view_sight(context):
    """The 3D view's line of sight (orthographic direction), or None (use the plane's)."""
    rv3d = getattr(context, "region_data", None)
    if rv3d is None or rv3d.is_perspective:
        return None
    m = rv3d.view_matrix
    return (-m[2][0], -m[2][1], -m[2][2])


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
    AUTOSTROKE_OT_carry_to_frames,
    AUTOSTROKE_OT_import_shot,
    AUTOSTROKE_OT_export_style,
    AUTOSTROKE_OT_cancel,
    AUTOSTROKE_OT_autocomplete,
)
