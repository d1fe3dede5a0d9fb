"""Per-object Autostroke settings: the reference and the filling properties.

Only what belongs to the drawing is stored here (and so saved in the .blend).  What the
watcher is doing, counts and status are runtime state, read from :mod:`.live` and
:mod:`.actions` when the panel draws, so a reopened file never shows stale values.
"""

from __future__ import annotations

from contextlib import contextmanager

import bpy

from ._core import MIN_SPACING
from .reference_map import image_of

REGENERATE_DELAY = 0.15
"""Seconds a slider must rest before the suggestion regenerates (with a window)."""

_waiting: dict[int, tuple[int, str, int]] = {}
"""Objects (session_uid: a rename may come before the slider rests) whose filling
properties changed and wait for the slider to rest, each with the frame and the active
layer's name and address when the change began: the change is that keyframe's, wherever
the artist has moved (or renamed the layer to) by the time the slider rests."""

defer_regeneration: bool | None = None
"""Whether a change waits for the slider to rest before it regenerates: None, with a
window only (headless, a script's assignment regenerates at once); tests set True and
fire :func:`regenerate_waiting` as the timer would."""

_writing = 0
"""Above zero while the add-on itself writes the panel's values (not the artist's change)."""


@contextmanager
def writing_values():
    """Write filling properties as the add-on: their update callbacks do nothing.

    Writing one value at a time otherwise regenerated on a half-written panel (the new
    spacing with the old coefficients), once per value.
    """
    global _writing
    _writing += 1
    try:
        yield
    finally:
        _writing -= 1


def change_waiting(obj) -> bool:
    """The artist changed a filling property of the object and its regeneration is still
    to come (the slider has not rested yet)."""
    return obj.session_uid in _waiting


def _is_reference(_self, obj) -> bool:
    return image_of(obj) is not None


def _fill_changed(self, context):
    # dragging a slider fires many updates: with a window, regenerate once it rests
    if _writing:
        return
    obj = self.id_data
    defer = not bpy.app.background if defer_regeneration is None else defer_regeneration
    if not defer:
        _regenerate(obj)
        return
    if obj.session_uid not in _waiting:
        layer = obj.data.layers.active if obj.type == "GREASEPENCIL" else None
        _waiting[obj.session_uid] = (bpy.context.scene.frame_current,
                                     "" if layer is None else layer.name,
                                     0 if layer is None else layer.as_pointer(), 0)
    if not bpy.app.timers.is_registered(regenerate_waiting):
        bpy.app.timers.register(regenerate_waiting, first_interval=REGENERATE_DELAY)


def regenerate_waiting():
    """The timer's step once the slider rests: regenerate every object whose values the
    artist changed."""
    waiting = dict(_waiting)
    _waiting.clear()
    again = False
    for obj in [o for o in bpy.data.objects if o.session_uid in waiting]:
        change = waiting[obj.session_uid]
        if _regenerate(obj, *change[:3]) and change[3] < RETRIES:
            # its suggestion is still being read back: the change waits for it
            _waiting.setdefault(obj.session_uid, change[:3] + (change[3] + 1,))
            again = True
    return REGENERATE_DELAY if again else None


RETRIES = 20
"""Times a change waits another :data:`REGENERATE_DELAY` for its suggestion to be read
back (a layer renamed before the slider rested is read again)."""


def _regenerate(obj, frame: int | None = None, layer_name: str = "",
                address: int = 0) -> bool:
    """Regenerate with the panel's values; True when it must be asked again shortly."""
    from . import actions

    if obj.type != "GREASEPENCIL":
        return False
    layer, renamed = None, False
    if layer_name:
        # by its name, else (renamed since) by its address; an undo gives layers new
        # addresses, which another layer may then hold
        layer = obj.data.layers.get(layer_name)
        if layer is None:
            layer = next((candidate for candidate in obj.data.layers
                          if candidate.as_pointer() == address), None)
            renamed = layer is not None
        if layer is None:
            return False                # deleted before the slider rested: nothing to do
    return actions.fill_values_changed(
        obj, bpy.context.scene.frame_current if frame is None else frame, layer=layer,
        renamed=renamed)


class AutostrokeSettings(bpy.types.PropertyGroup):
    reference: bpy.props.PointerProperty(
        name="Reference", type=bpy.types.Object, poll=_is_reference,
        description="Image empty or image plane the drawing follows")
    # a lightness or gradient model's spacing is its value where both are zero, often
    # negative (spacing growing with lightness): the slider stops at the smallest uniform
    # spacing, a typed or inferred value may go below
    spacing: bpy.props.FloatProperty(
        name="Spacing", default=8.0, min=-1.0e5, soft_min=MIN_SPACING, soft_max=60.0,
        subtype="PIXEL",
        description="Distance between neighbouring strokes, in reference pixels (with "
                    "Lightness or Gradient set: where both are zero, which may be "
                    "negative); changing it regenerates the suggestion",
        update=_fill_changed)
    lightness_coeff: bpy.props.FloatProperty(
        name="Lightness", default=0.0, soft_min=-1.0, soft_max=1.0,
        description="Extra spacing per unit of reference lightness (L* 0..100): positive "
                    "spaces strokes out where the image is light",
        update=_fill_changed)
    gradient_coeff: bpy.props.FloatProperty(
        name="Gradient", default=0.0, soft_min=-2.0, soft_max=2.0,
        description="Extra spacing per unit of lightness gradient (L* per pixel): "
                    "negative packs strokes along edges",
        update=_fill_changed)
    follow_flow: bpy.props.BoolProperty(
        name="Follow Image Flow", default=False,
        description="Orient strokes along the reference's edges instead of one frame",
        update=_fill_changed)
    auto_colour: bpy.props.BoolProperty(
        name="Auto Colour", default=False,
        description="Colour suggested strokes from the reference under them",
        update=_fill_changed)
    view: bpy.props.EnumProperty(
        name="View", default="CANVAS", description="What the viewport shows",
        items=[("CANVAS", "Canvas", "Drawing over the reference"),
               ("REFERENCE", "Reference", "The reference only"),
               ("DRAWING", "Drawing", "The drawing only")])


class AutostrokePoint(bpy.types.PropertyGroup):
    """One point in reference pixels, for operators that take a polyline or anchors."""

    co: bpy.props.FloatVectorProperty(name="Point", size=2,
                                      description="x, y in reference pixels (y down)")


CLASSES = (AutostrokePoint, AutostrokeSettings)


def register() -> None:
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Object.autostroke = bpy.props.PointerProperty(type=AutostrokeSettings)


def unregister() -> None:
    del bpy.types.Object.autostroke
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
