"""Autostroke's Blender add-on: everything that touches bpy lives in this package.

- ``gp_adapter``: every Grease Pencil read and write, in bulk numpy buffers;
- ``reference_map``: the reference image in the scene and pixel <-> stroke mapping;
- ``controller``: the watcher's logic (tests drive it directly);
- ``operators``: thin ``autostroke.*`` operators over plain functions;
- ``properties``, ``ui``, ``keymaps``, ``overlay``: settings, panel, hotkeys, viewport.
The algorithm is ``core`` (no bpy), imported through ``_core``.
"""

from __future__ import annotations

import bpy
from bpy.app.handlers import persistent

from . import keymaps, operators, properties, tools, ui

_CLASS_GROUPS = (operators.CLASSES, tools.CLASSES, ui.CLASSES)


@persistent
def _on_load(_dummy) -> None:
    # sessions live in memory only; a loaded file keeps its preview strokes, which accept
    # and reject handle without a session
    operators.close_controllers()


def register() -> None:
    properties.register()
    for group in _CLASS_GROUPS:
        for cls in group:
            bpy.utils.register_class(cls)
    keymaps.register()
    bpy.app.handlers.load_post.append(_on_load)


def unregister() -> None:
    if _on_load in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.remove(_on_load)
    from . import overlay

    overlay.disable()
    operators.close_controllers()
    operators.remove_previews()
    keymaps.unregister()
    for group in reversed(_CLASS_GROUPS):
        for cls in reversed(group):
            bpy.utils.unregister_class(cls)
    properties.unregister()
