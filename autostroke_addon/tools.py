"""Interactive viewport tools: thin modal shells over :mod:`.actions`.

Each tool turns mouse events into reference pixels (a ray from the view onto the
reference plane) and hands them to the same function its headless operator calls, so the
behaviour is the tested one.  Modal operators need a window; headless, use
``autostroke.edit_region``, ``autostroke.bend_orientation`` and ``autostroke.batch_fill``.
"""

from __future__ import annotations

import bpy
import numpy as np

from . import actions, live
from ._core import LiveWire
from .live import ARTIST_ERRORS
from .operators import REGION_MODES
from .reference_map import fitted, image_of, image_pixels


def mouse_pixel(context, event, obj):
    """The reference pixel under the mouse, or None off the reference plane."""
    from bpy_extras import view3d_utils

    region, rv3d = context.region, context.region_data
    if region is None or rv3d is None:
        return None
    co = (event.mouse_region_x, event.mouse_region_y)
    origin = view3d_utils.region_2d_to_origin_3d(region, rv3d, co)
    direction = view3d_utils.region_2d_to_vector_3d(region, rv3d, co)
    mapping = live.controller_for(obj).reference_map(actions.reference_of(obj))
    return mapping.pixel_from_ray(tuple(origin), tuple(direction))


class _ModalTool:
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return (obj is not None and obj.type == "GREASEPENCIL"
                and obj.autostroke.reference is not None and context.area is not None
                and context.area.type == "VIEW_3D")

    def invoke(self, context, event):
        from . import overlay

        overlay.enable()
        self.points = []
        self.obj_name = context.active_object.name
        context.window_manager.modal_handler_add(self)
        context.workspace.status_text_set(self.hint)
        return {"RUNNING_MODAL"}

    def finish(self, context, fn=None):
        # the one exit path: status text restored whether the tool applied or cancelled
        from . import overlay

        overlay.LIVE_WIRE = None
        context.workspace.status_text_set(None)
        if fn is None:
            return {"CANCELLED"}
        try:
            fn()
        except ARTIST_ERRORS as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        return {"FINISHED"}

    def add(self, context, event):
        pix = mouse_pixel(context, event, bpy.data.objects[self.obj_name])
        if pix is not None:
            self.points.append((float(pix[0]), float(pix[1])))


class AUTOSTROKE_OT_scissors_tool(_ModalTool, bpy.types.Operator):
    """Click anchors along the region's edge; Enter closes the loop (Esc cancels)"""
    bl_idname = "autostroke.scissors_tool"
    bl_label = "Scissors Tool"
    hint = "Click anchors along an edge · Enter: close the loop · Esc: cancel"

    mode: bpy.props.EnumProperty(items=REGION_MODES, default="NEW", name="Mode",
                                 description="What the loop does to the region")

    def invoke(self, context, event):
        obj = context.active_object
        try:
            ref_obj = actions.reference_of(obj)
            ctl = live.controller_for(obj)
            self.mapping = ctl.reference_map(ref_obj)
            image = image_pixels(image_of(ref_obj))
        except ARTIST_ERRORS as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        # the live wire the region will be cut along, kept for the mouse to follow
        rgb = image[:, :, :3] if image.dtype == np.uint8 else \
            (np.clip(image[:, :, :3], 0, 1) * 255).astype(np.uint8)
        rgb = fitted(np.ascontiguousarray(rgb))
        self.wire = LiveWire(rgb)
        self.shape = rgb.shape[:2]
        self.committed = []
        return super().invoke(context, event)

    def _clamp(self, pix):
        h, w = self.shape
        return (int(min(max(round(pix[0] - 0.5), 0), w - 1)),
                int(min(max(round(pix[1] - 0.5), 0), h - 1)))

    def modal(self, context, event):
        from . import overlay

        obj = bpy.data.objects[self.obj_name]
        if event.type == "LEFTMOUSE" and event.value == "PRESS":
            before = len(self.points)
            self.add(context, event)
            if len(self.points) > before:
                anchor = self._clamp(self.points[-1])
                if before:
                    self.committed.extend(self.wire.path_to(anchor).tolist())
                self.wire.start_at(anchor)
            return {"RUNNING_MODAL"}
        if event.type == "MOUSEMOVE" and self.points:
            pix = mouse_pixel(context, event, obj)
            if pix is not None:
                tail = self.wire.path_to(self._clamp(pix)).tolist()
                path = np.asarray(self.committed + tail, float) + 0.5
                overlay.LIVE_WIRE = (self.obj_name, self.mapping.world_from_pixels(path))
                context.area.tag_redraw()
            return {"RUNNING_MODAL"}
        if event.type in {"RET", "NUMPAD_ENTER", "SPACE"} and event.value == "PRESS":
            return self.finish(context, lambda: actions.edit_region(
                obj, context.scene.frame_current, self.points, self.mode))
        if event.type in {"ESC", "RIGHTMOUSE"}:
            return self.finish(context)
        return {"PASS_THROUGH"}


class AUTOSTROKE_OT_gesture_tool(_ModalTool, bpy.types.Operator):
    """Drag across the canvas to bend the stroke orientation (Esc cancels)"""
    bl_idname = "autostroke.gesture_tool"
    bl_label = "Orientation Brush"
    hint = "Drag to bend the orientation · Esc: cancel"

    radius: bpy.props.FloatProperty(name="Radius", default=20.0, min=1.0, subtype="PIXEL",
                                    description="How far from the drag suggestions turn, "
                                                "in reference pixels")

    def modal(self, context, event):
        if event.type == "LEFTMOUSE" and event.value == "PRESS":
            self.dragging = True
            self.add(context, event)
        elif event.type == "MOUSEMOVE" and getattr(self, "dragging", False):
            self.add(context, event)
        elif event.type == "LEFTMOUSE" and event.value == "RELEASE":
            obj = bpy.data.objects[self.obj_name]
            return self.finish(context, lambda: actions.bend_orientation(
                obj, context.scene.frame_current, self.points, self.radius))
        elif event.type in {"ESC", "RIGHTMOUSE"}:
            return self.finish(context)
        return {"RUNNING_MODAL"}


class AUTOSTROKE_OT_pick_segment_tool(_ModalTool, bpy.types.Operator):
    """Click a segment of the reference to batch-fill it with the selected strokes"""
    bl_idname = "autostroke.pick_segment_tool"
    bl_label = "Batch Fill Segment"
    hint = "Click the segment to fill · Esc: cancel"

    def modal(self, context, event):
        if event.type == "LEFTMOUSE" and event.value == "PRESS":
            self.add(context, event)
            if not self.points:
                return {"RUNNING_MODAL"}
            obj = bpy.data.objects[self.obj_name]
            return self.finish(context, lambda: actions.batch_fill(
                obj, context.scene.frame_current, "LABEL", at=self.points[-1]))
        if event.type in {"ESC", "RIGHTMOUSE"}:
            return self.finish(context)
        return {"PASS_THROUGH"}


CLASSES = (AUTOSTROKE_OT_scissors_tool, AUTOSTROKE_OT_gesture_tool,
           AUTOSTROKE_OT_pick_segment_tool)
