"""Viewport overlay: the exemplar strokes in blue and the region outline in pale red.

Drawn with the gpu module, which does not exist without a window; headless, enabling the
overlay does nothing.
"""

from __future__ import annotations

import bpy
import numpy as np

_HANDLE = None
LIVE_WIRE = None
"""(object name, [[x, y], ...] pixels): the scissors tool's path while it is used."""


def _draw():
    from .controller import ControllerError

    try:
        _draw_overlay()
    except ControllerError:
        return               # nothing sensible to draw (no drawing layer active, ...)


def _draw_overlay():
    from . import operators
    from .reference_map import layer_to_world

    import gpu
    from gpu_extras.batch import batch_for_shader

    obj = bpy.context.active_object
    ctl = operators.CONTROLLERS.get(obj.name) if obj is not None else None
    if ctl is None or ctl._map is None:
        return
    shader = gpu.shader.from_builtin("UNIFORM_COLOR")
    if LIVE_WIRE is not None and LIVE_WIRE[0] == obj.name and len(LIVE_WIRE[1]) > 1:
        world = ctl._map.local_from_pixels(np.asarray(LIVE_WIRE[1], float) + 0.5, 0.0,
                                           np.eye(4))
        gpu.state.line_width_set(2.0)
        shader.uniform_float("color", (1.0, 0.85, 0.1, 1.0))
        batch_for_shader(shader, "LINE_STRIP", {"pos": world.tolist()}).draw(shader)
    session = ctl.session(obj)
    sug = session.suggestion if session is not None else None
    if sug is None:
        return
    layer = ctl.watched_layer(obj)
    l2w = layer_to_world(obj, layer)
    depth = ctl.depth.get((layer.name, bpy.context.scene.frame_current), 0.0)
    lines = []
    for i in sug.exemplar:
        pts = ctl._map.local_from_pixels(session.history[i].points, depth, l2w)
        world = pts @ l2w[:3, :3].T + l2w[:3, 3]
        lines.extend(np.repeat(world, 2, axis=0)[1:-1].tolist())
    if lines:
        gpu.state.line_width_set(3.0)
        shader.uniform_float("color", (0.15, 0.35, 1.0, 1.0))
        batch_for_shader(shader, "LINES", {"pos": lines}).draw(shader)
    import cv2

    contours, _ = cv2.findContours(sug.inferred_region.astype(np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_SIMPLE)
    outline = []
    for c in contours:
        pts = ctl._map.local_from_pixels(c.reshape(-1, 2) + 0.5, depth, l2w)
        world = pts @ l2w[:3, :3].T + l2w[:3, 3]
        closed = np.vstack([world, world[:1]])
        outline.extend(np.repeat(closed, 2, axis=0)[1:-1].tolist())
    if outline:
        gpu.state.line_width_set(2.0)
        shader.uniform_float("color", (1.0, 0.55, 0.55, 0.9))
        batch_for_shader(shader, "LINES", {"pos": outline}).draw(shader)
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
LIVE_WIRE = None
"""(object name, [[x, y], ...] pixels): the scissors tool's path while it is used."""
