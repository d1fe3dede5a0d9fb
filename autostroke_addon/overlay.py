"""Viewport overlay: the exemplar strokes in blue and the region outline in pale red.

Drawn with the gpu module, which does not exist without a window; headless, enabling the
overlay does nothing.  Everything it draws was computed on the worker with the suggestion
(world-space line segments), so drawing costs no analysis.
"""

from __future__ import annotations

import traceback

import bpy
import numpy as np

_HANDLE = None
LIVE_WIRE = None
"""(object name, (N, 3) world points): the scissors tool's path while it is used."""


def _draw():
    try:
        _draw_overlay()
    except Exception:           # a draw callback must not raise every redraw: say it once
        traceback.print_exc()
        disable()


def _draw_overlay():
    import gpu
    from gpu_extras.batch import batch_for_shader

    from . import gp_adapter as gpa
    from .live import existing_controller, is_helper_layer

    obj = bpy.context.active_object
    ctl = existing_controller(obj)
    if ctl is None:
        return
    shader = gpu.shader.from_builtin("UNIFORM_COLOR")
    if LIVE_WIRE is not None and LIVE_WIRE[0] == obj.name and len(LIVE_WIRE[1]) > 1:
        gpu.state.line_width_set(2.0)
        shader.uniform_float("color", (1.0, 0.85, 0.1, 1.0))
        batch_for_shader(shader, "LINE_STRIP", {"pos": np.asarray(LIVE_WIRE[1]).tolist()}
                         ).draw(shader)
    layer = obj.data.layers.active
    if layer is None or is_helper_layer(layer.name):
        return
    kf = gpa.keyframe_at(layer, bpy.context.scene.frame_current)
    record = ctl.records.get((layer.name, kf.frame_number)) if kf is not None else None
    pending = record.pending if record is not None else None
    if pending is None:
        return
    for lines, width, colour in ((pending.exemplar_world, 3.0, (0.15, 0.35, 1.0, 1.0)),
                                 (pending.outline_world, 2.0, (1.0, 0.55, 0.55, 0.9))):
        if len(lines):
            gpu.state.line_width_set(width)
            shader.uniform_float("color", colour)
            batch_for_shader(shader, "LINES", {"pos": lines.tolist()}).draw(shader)
    gpu.state.line_width_set(1.0)


def enable() -> None:
    global _HANDLE
    if bpy.app.background or _HANDLE is not None:
        return
    _HANDLE = bpy.types.SpaceView3D.draw_handler_add(_draw, (), "WINDOW", "POST_VIEW")


def disable() -> None:
    global _HANDLE
    if _HANDLE is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_HANDLE, "WINDOW")
        _HANDLE = None
