"""Registration: classes, hotkeys and the application handlers that keep state true.

- a file loaded: in-memory state belonged to the old file (its pending suggestions are
  read from the new file when first needed);
- undo and redo: every record re-reads its drawing and its saved suggestion;
- a depsgraph update of Grease Pencil geometry: the watcher looks again next tick.
"""

from __future__ import annotations

import bpy
from bpy.app.handlers import persistent

from . import keymaps, live, operators, preferences, properties, tools, ui

_CLASS_GROUPS = (preferences.CLASSES, operators.CLASSES, tools.CLASSES, ui.CLASSES)


@persistent
def _on_load(_dummy) -> None:
    live.close_all()


@persistent
def _on_undo(_dummy) -> None:
    live.mark_all_stale()


@persistent
def _on_depsgraph(_scene, depsgraph) -> None:
    names = [u.id.name for u in depsgraph.updates
             if isinstance(u.id, _grease_pencil_type()) and u.is_updated_geometry]
    if names:
        live.mark_dirty(names)


def _grease_pencil_type():
    return getattr(bpy.types, "GreasePencilv3", None) or bpy.types.GreasePencil


_HANDLERS = (("load_post", _on_load), ("undo_post", _on_undo), ("redo_post", _on_undo),
             ("depsgraph_update_post", _on_depsgraph))


def register() -> None:
    properties.register()
    for group in _CLASS_GROUPS:
        for cls in group:
            bpy.utils.register_class(cls)
    keymaps.register()
    for name, fn in _HANDLERS:
        getattr(bpy.app.handlers, name).append(fn)


def unregister() -> None:
    from . import gp_adapter, overlay, views

    for name, fn in _HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        if fn in handlers:
            handlers.remove(fn)
    overlay.disable()
    live.close_all()
    # pending suggestions stay in the file (preview layers and their saved state), so
    # enabling the add-on again brings them back; only the display-only view goes
    for gp in gp_adapter.grease_pencil_data():
        views.restore_kind_views(gp)
    keymaps.unregister()
    for group in reversed(_CLASS_GROUPS):
        for cls in reversed(group):
            bpy.utils.unregister_class(cls)
    properties.unregister()
