"""Per-object Autostroke settings: the reference, the filling properties, the status."""

from __future__ import annotations

import bpy

from .reference_map import image_of


def _is_reference(_self, obj) -> bool:
    return image_of(obj) is not None


REGENERATE_DELAY = 0.15
"""Seconds a slider must rest before the suggestion regenerates (with a window)."""


def _regenerate(self, context):
    # editing a filling property regenerates the pending suggestion; the controller
    # writes inferred values back with _writing set, which must not regenerate again
    if getattr(_regenerate, "writing", False):
        return
    from . import operators

    obj_name = self.id_data.name
    if bpy.app.background:
        # no event loop runs timers headless: regenerate now
        operators.regenerate_from_settings(context, self.id_data)
        return
    # throttle: dragging a slider fires many updates; regenerate once it rests
    _regenerate.pending = obj_name
    if not bpy.app.timers.is_registered(_regenerate_later):
        bpy.app.timers.register(_regenerate_later, first_interval=REGENERATE_DELAY)


def _regenerate_later():
    from . import operators

    obj = bpy.data.objects.get(getattr(_regenerate, "pending", "") or "")
    _regenerate.pending = None
    if obj is not None:
        operators.regenerate_from_settings(bpy.context, obj)
    return None


class AutostrokeSettings(bpy.types.PropertyGroup):
    reference: bpy.props.PointerProperty(
        name="Reference", type=bpy.types.Object, poll=_is_reference,
        description="Image empty or image plane the drawing follows")
    spacing: bpy.props.FloatProperty(
        name="Spacing", default=8.0, min=0.5, soft_max=60.0, subtype="PIXEL",
        description="Distance between neighbouring strokes, in reference pixels",
        update=_regenerate)
    lightness_coeff: bpy.props.FloatProperty(
        name="Lightness", default=0.0, soft_min=-1.0, soft_max=1.0,
        description="Extra spacing per unit of reference lightness (L* 0..100)",
        update=_regenerate)
    gradient_coeff: bpy.props.FloatProperty(
        name="Gradient", default=0.0, soft_min=-2.0, soft_max=2.0,
        description="Extra spacing per unit of lightness gradient (L* per pixel)",
        update=_regenerate)
    follow_flow: bpy.props.BoolProperty(
        name="Follow Image Flow", default=False,
        description="Orient strokes along the reference's edges instead of one frame",
        update=_regenerate)
    auto_colour: bpy.props.BoolProperty(
        name="Auto Colour", default=False,
        description="Colour suggested strokes from the reference under them")
    view: bpy.props.EnumProperty(
        name="View", default="CANVAS",
        items=[("CANVAS", "Canvas", "Drawing over the reference"),
               ("REFERENCE", "Reference", "The reference only"),
               ("DRAWING", "Drawing", "The drawing only")])
    running: bpy.props.BoolProperty(name="Autocomplete running", default=False)
    exemplar_size: bpy.props.IntProperty(name="Exemplar strokes", default=0)
    region_pixels: bpy.props.IntProperty(name="Region pixels", default=0)
    suggestion_count: bpy.props.IntProperty(name="Suggested strokes", default=0)
    analysis_ms: bpy.props.FloatProperty(name="Last analysis (ms)", default=0.0)
    status: bpy.props.StringProperty(name="Status", default="")


class AutostrokePoint(bpy.types.PropertyGroup):
    """One point in reference pixels, for operators that take a polyline or anchors."""

    co: bpy.props.FloatVectorProperty(name="Point", size=2, description="x, y pixels")


CLASSES = (AutostrokePoint, AutostrokeSettings)


def register() -> None:
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Object.autostroke = bpy.props.PointerProperty(type=AutostrokeSettings)


def unregister() -> None:
    del bpy.types.Object.autostroke
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
