"""View toggles: canvas / reference / drawing, and the manual / autocompleted view.

Neither changes a stroke: the first hides objects, the second shows copies of the strokes
on tinted display layers and hides the drawing layers while it is on.
"""

from __future__ import annotations

import numpy as np

from . import gp_adapter as gpa
from .live import KIND_VIEW_HIDDEN, ControllerError, is_helper_layer, preview_layer_name

__all__ = ["KIND_VIEW_LAYERS", "VIEWS", "kind_view", "switch_view", "restore_kind_views"]

KIND_VIEW_LAYERS = {gpa.KIND_MANUAL: ("Autostroke View: Manual", (0.0, 0.0, 0.0)),
                    gpa.KIND_AUTOCOMPLETED: ("Autostroke View: Autocompleted",
                                             (0.9, 0.05, 0.05))}
HIDDEN_KEY = KIND_VIEW_HIDDEN
SEEN_KEY = "autostroke_view_layers"
"""The names of every layer when the view was turned on."""
VIEWS = ("CANVAS", "REFERENCE", "DRAWING")


def _preview_hidden(gp, layer_name: str, hide: bool) -> None:
    preview = gp.layers.get(preview_layer_name(layer_name))
    if preview is not None and preview.hide != hide:
        preview.hide = hide


def restore_kind_views(gp) -> None:
    """Remove the display layers and show the layers they hid (turning the view off)."""
    for name, _ in KIND_VIEW_LAYERS.values():
        layer = gp.layers.get(name)
        if layer is not None:
            gp.layers.remove(layer)
    hidden = list(gp.get(HIDDEN_KEY, []))
    for name in hidden:
        layer = gp.layers.get(name)
        if layer is not None:
            layer.hide = False
        _preview_hidden(gp, name, False)    # its preview, even when it was renamed
    if SEEN_KEY in gp:
        # a layer renamed while the view was on has a name the view never saw: hidden,
        # it is one of those the view hid (it stayed hidden, and the watcher then said
        # the layer was hidden)
        seen = set(gp[SEEN_KEY])
        renamed = [layer for layer in gp.layers if layer.hide and layer.name not in seen
                   and not is_helper_layer(layer.name)]
        lost = sum(gp.layers.get(name) is None for name in hidden)
        for layer in renamed[:lost]:
            layer.hide = False
            _preview_hidden(gp, layer.name, False)
        del gp[SEEN_KEY]
    if HIDDEN_KEY in gp:
        del gp[HIDDEN_KEY]


def kind_view(obj, frame: int, enable: bool) -> int:
    """Show manual strokes black and autocompleted ones red, changing no stroke.

    On: copies of the strokes go to two tinted, locked display layers and the drawing
    layers are hidden.  The display layers get a keyframe wherever a drawing layer has
    one, so the view holds on every frame of an animation, not only ``frame``'s.  Off:
    the display layers go and the hidden layers come back.  Returns the number of
    strokes shown at ``frame``.
    """
    gp = obj.data
    restore_kind_views(gp)                      # always start from clean
    if not enable:
        return 0
    active = gp.layers.active
    sources = [layer for layer in gp.layers if not is_helper_layer(layer.name)
               and not layer.hide]
    keyframes = sorted({f.frame_number for layer in sources for f in layer.frames})
    shown_at = max([k for k in keyframes if k <= frame], default=None)
    shown = 0
    views = {}
    for kind, (name, tint) in KIND_VIEW_LAYERS.items():
        view = views[kind] = gp.layers.new(name, set_active=False)
        view.tint_color, view.tint_factor, view.use_lights = tint, 1.0, False
    for number in keyframes:
        targets = {kind: view.frames.new(number).drawing for kind, view in views.items()}
        for layer in sources:
            d = gpa.drawing_at(layer, number)
            if d is None or not gpa.stroke_count(d):
                continue
            # each drawing read once and split by kind (it was read once per kind)
            kinds = gpa.stroke_kinds(d)
            buf = gpa.read_drawing(d)
            for kind, target in targets.items():
                picked = kinds == kind
                if not picked.any():
                    continue
                part = buf if picked.all() else buf.take(np.flatnonzero(picked))
                n = gpa.append_strokes(target, part).size
                shown += n if number == shown_at else 0
    for view in views.values():
        view.lock = True
    for layer in sources:
        layer.hide = True
        # its suggestion too, watched or not (the watcher's upkeep would, at its next look)
        _preview_hidden(gp, layer.name, True)
    gp[HIDDEN_KEY] = [layer.name for layer in sources]
    gp[SEEN_KEY] = [layer.name for layer in gp.layers]
    if active is not None:
        gp.layers.active = active
    return shown


def switch_view(obj, view: str | None = None) -> str:
    """Canvas (both), reference only, drawing only; without ``view``, the next one."""
    settings = obj.autostroke
    ref = settings.reference
    if ref is None:
        raise ControllerError("Set a reference image first.")
    view = view or VIEWS[(VIEWS.index(settings.view) + 1) % len(VIEWS)]
    obj.hide_viewport = view == "REFERENCE"
    ref.hide_viewport = view == "DRAWING"
    settings.view = view
    return view
