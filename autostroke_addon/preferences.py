"""Add-on preferences: the preview colour and the hotkeys."""

from __future__ import annotations

import bpy

__all__ = ["AutostrokePreferences", "PREVIEW_PALETTE", "preview_colour", "CLASSES"]

PREVIEW_PALETTE = ((1.0, 0.45, 0.05), (0.0, 0.75, 1.0), (1.0, 0.1, 0.8), (0.2, 0.9, 0.1))
"""Tints the automatic preview colour chooses from: orange, cyan, magenta, green."""


def _preferences():
    addon = bpy.context.preferences.addons.get(__package__)
    return addon.preferences if addon is not None else None


def preview_colour(controller=None) -> tuple[float, float, float]:
    """The preview layers' tint: the artist's choice, or the palette colour farthest from
    the reference's mean colour, so suggestions stand out over warm and cold images."""
    prefs = _preferences()
    if prefs is not None and prefs.preview_colour_mode == "CUSTOM":
        return tuple(prefs.preview_colour)
    mean = getattr(controller, "reference_colour", None)
    if mean is None:
        return PREVIEW_PALETTE[0]
    return max(PREVIEW_PALETTE, key=lambda c: sum((a - b) ** 2 for a, b in zip(c, mean)))


class AutostrokePreferences(bpy.types.AddonPreferences):
    bl_idname = __package__

    preview_colour_mode: bpy.props.EnumProperty(
        name="Preview Colour",
        description="How suggested strokes are tinted",
        items=[("AUTO", "Contrasting",
                "A colour far from the reference's mean colour (orange, cyan, magenta or "
                "green)"),
               ("CUSTOM", "Custom", "The colour below")],
        default="AUTO")
    preview_colour: bpy.props.FloatVectorProperty(
        name="Custom Colour", subtype="COLOR", size=3, min=0.0, max=1.0,
        default=(1.0, 0.45, 0.05),
        description="Tint of suggested strokes when the preview colour is Custom")

    def draw(self, context):
        import rna_keymap_ui

        from . import keymaps

        layout = self.layout
        row = layout.row()
        row.prop(self, "preview_colour_mode")
        sub = row.row()
        sub.enabled = self.preview_colour_mode == "CUSTOM"
        sub.prop(self, "preview_colour", text="")
        layout.label(text="Hotkeys (Draw and Edit mode)")
        kc = context.window_manager.keyconfigs.user
        for km_name, idname in keymaps.ITEMS:
            km = kc.keymaps.get(km_name)
            if km is None:
                continue
            for kmi in km.keymap_items:
                if kmi.idname == idname:
                    rna_keymap_ui.draw_kmi([], kc, km, kmi, layout, 0)


CLASSES = (AutostrokePreferences,)
