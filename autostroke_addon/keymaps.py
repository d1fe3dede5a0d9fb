"""Hotkeys for toggling autocomplete, accepting and rejecting, in Draw and Edit mode."""

from __future__ import annotations

import bpy

DEFAULTS = (
    ("autostroke.autocomplete", "A", {"shift": True, "alt": True}),
    ("autostroke.accept", "RET", {"shift": True}),
    ("autostroke.reject", "BACK_SPACE", {"shift": True}),
)
MODES = ("Grease Pencil Paint Mode", "Grease Pencil Edit Mode")
ITEMS = [(mode, idname) for mode in MODES for idname, _, _ in DEFAULTS]

_ADDED: list = []


def register() -> None:
    kc = bpy.context.window_manager.keyconfigs.addon
    if kc is None:                       # background mode has no add-on key configuration
        return
    for mode in MODES:
        km = kc.keymaps.new(name=mode, space_type="EMPTY")
        for idname, key, mods in DEFAULTS:
            _ADDED.append((km, km.keymap_items.new(idname, key, "PRESS", **mods)))


def unregister() -> None:
    for km, kmi in _ADDED:
        km.keymap_items.remove(kmi)
    _ADDED.clear()
