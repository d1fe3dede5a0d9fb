"""Autostroke's Blender add-on: everything that touches bpy lives in this package.

- ``gp_adapter``: every Grease Pencil read and write, in bulk numpy buffers;
- ``reference_map``, ``strokes``, ``pending``: pure helpers (pixel mapping, stroke
  conversion, the saved form of a pending suggestion), importable without bpy;
- ``live``: the one owner of the live state (controllers, records, the worker);
- ``actions``: what every operator does, as plain functions;
- ``operators``, ``tools``: thin operator shells, headless and interactive;
- ``views``: view toggles; ``properties``, ``preferences``, ``ui``, ``keymaps``,
  ``overlay``: settings, preferences, panel, hotkeys, viewport drawing.
The algorithm is ``core`` (no bpy), imported through ``_core``.
"""

from __future__ import annotations

# bpy is imported in register() only, so the pure helpers (reference_map, strokes,
# pending) import without Blender


def register() -> None:
    from . import handlers

    handlers.register()


def unregister() -> None:
    from . import handlers

    handlers.unregister()
