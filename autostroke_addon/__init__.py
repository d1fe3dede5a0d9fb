"""Autostroke's Blender add-on: everything that touches bpy lives in this package.

The pure algorithm is in the top-level ``core`` package (no bpy).  The operators, panels,
preferences, the modal watcher and the Grease Pencil adapter are built on it in the
"live autocomplete" issue; until then the add-on registers nothing.
"""

_CLASSES: tuple = ()


def register() -> None:
    import bpy

    for cls in _CLASSES:
        bpy.utils.register_class(cls)


def unregister() -> None:
    import bpy

    for cls in reversed(_CLASSES):
        bpy.utils.unregister_class(cls)
