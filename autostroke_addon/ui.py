"""The sidebar panel (3D viewport, tab "Autostroke")."""

from __future__ import annotations

import textwrap

import bpy
import numpy as np

from . import actions
from . import gp_adapter as gpa
from .live import is_helper_layer


NOTE_WIDTH = 44
"""Characters per line of a suggestion's note in the panel (about the sidebar's default
width at the default UI scale)."""


def layer_counts(obj, frame: int):
    """(layer name, manual strokes, autocompleted strokes) on ``frame``."""
    out = []
    for layer in obj.data.layers:
        if is_helper_layer(layer.name):
            continue
        shown = layer.get_frame_at(frame)
        if shown is None:
            out.append((layer.name, 0, 0))
            continue
        kinds = gpa.stroke_kinds(shown.drawing)
        out.append((layer.name, int(np.sum(kinds == gpa.KIND_MANUAL)),
                    int(np.sum(kinds == gpa.KIND_AUTOCOMPLETED))))
    return out


class AUTOSTROKE_PT_panel(bpy.types.Panel):
    bl_label = "Autostroke"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Autostroke"

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and obj.type == "GREASEPENCIL"

    def draw(self, context):
        layout = self.layout
        obj = context.active_object
        frame = context.scene.frame_current
        s = obj.autostroke
        info = actions.panel_status(obj, frame)
        row = layout.row(align=True)
        row.operator("autostroke.autocomplete",
                     text="Stop" if info["running"] else "Autocomplete",
                     icon="PAUSE" if info["running"] else "PLAY", depress=info["running"])
        row.operator("autostroke.suggest", text="", icon="FILE_REFRESH")
        col = layout.column(align=True)
        col.prop(s, "reference")
        col.operator("autostroke.set_reference", text="Reference from File…",
                     icon="IMAGE_DATA")
        box = layout.box()
        box.label(text=f"Exemplar {info['exemplar']}  ·  Region {info['region_pixels']} px")
        box.label(text=f"Suggested {info['suggested']}  ·  {info['ms']:.0f} ms")
        if info["status"]:
            row = box.row()
            row.label(text=info["status"], icon="INFO")
            row.operator("autostroke.cancel", text="", icon="CANCEL")
        for note in info["notes"]:
            # a panel label does not wrap: the sentence goes on lines of its own
            col = box.column(align=True)
            for k, line in enumerate(textwrap.wrap(note, NOTE_WIDTH)):
                col.label(text=line, icon="INFO" if k == 0 else "BLANK1")
        col = layout.column(align=True)
        col.label(text="Filling")
        col.prop(s, "spacing")
        col.prop(s, "lightness_coeff")
        col.prop(s, "gradient_coeff")
        col.prop(s, "follow_flow")
        row = layout.row(align=True)
        row.operator("autostroke.accept", icon="CHECKMARK")
        row.operator("autostroke.accept_selected", text="Selected")
        row.operator("autostroke.reject", icon="X")
        row = layout.row(align=True)
        row.prop(s, "auto_colour", toggle=True, icon="COLOR")
        row.operator("autostroke.switch_view", text=f"View: {s.view.title()}")
        row = layout.row(align=True)
        row.operator("autostroke.select_strokes", text="Select Manual").kind = "MANUAL"
        row.operator("autostroke.select_strokes", text="Select Auto").kind = "AUTOCOMPLETED"
        row = layout.row(align=True)
        row.operator("autostroke.kind_view", text="Manual/Auto View").enable = True
        row.operator("autostroke.kind_view", text="", icon="X").enable = False
        col = layout.column(align=True)
        col.label(text="Edit")
        row = col.row(align=True)
        row.operator("autostroke.scissors_tool", text="Region").mode = "NEW"
        row.operator("autostroke.scissors_tool", text="", icon="ADD").mode = "ADD"
        row.operator("autostroke.scissors_tool", text="", icon="REMOVE").mode = "SUBTRACT"
        col.operator("autostroke.expand_region")
        col.operator("autostroke.gesture_tool")
        row = col.row(align=True)
        row.operator("autostroke.batch_fill", text="Batch Fill All").region = "WHOLE"
        row.operator("autostroke.pick_segment_tool", text="Segment")
        col = layout.column(align=True)
        col.label(text="Animation")
        col.operator("autostroke.carry_to_frames", icon="ANIM")
        row = col.row(align=True)
        row.operator("autostroke.export_style", icon="EXPORT")
        row.operator("autostroke.import_shot", icon="IMPORT")
        box = layout.box()
        box.label(text="Strokes (manual / autocompleted)")
        for name, manual, auto in layer_counts(obj, frame):
            box.label(text=f"{name}: {manual} / {auto}")


CLASSES = (AUTOSTROKE_PT_panel,)
