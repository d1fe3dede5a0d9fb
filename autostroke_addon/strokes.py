"""Conversion between drawing buffers (layer-local, Blender's attributes) and core strokes.

Plain numpy, no bpy: the controller reads a drawing into a :class:`StrokeBuffer` on the main
thread, and these functions turn it into ``core`` strokes (reference pixels) and back, on
whichever thread needs them.
"""

from __future__ import annotations

import operator

import numpy as np

from ._core import strokes_from_flat
from .gp_adapter import KIND_ATTRIBUTE, StrokeBuffer

__all__ = ["AttributeTypes", "POINT_FIELDS", "attribute_types", "core_strokes",
           "stroke_buffer", "types_of"]

POINT_FIELDS = {"position", "radius", "opacity", "vertex_color", "delta_time"}
"""Point attributes that become core.Stroke fields rather than extras."""

AttributeTypes = dict
"""name -> (domain, data_type) of the attributes strokes came with, to write them back."""


def attribute_types(buf: StrokeBuffer) -> AttributeTypes:
    """The (domain, data_type) of every attribute in ``buf``."""
    types = {name: ("POINT", t) for name, (t, _) in buf.point.items()}
    types.update({name: ("CURVE", t) for name, (t, _) in buf.curve.items()})
    return types


def core_strokes(buf: StrokeBuffer, pixels: np.ndarray) -> list:
    """Core strokes from a drawing buffer whose positions map to ``pixels``.

    Parameters
    ----------
    buf : StrokeBuffer
        The drawing's strokes, every attribute.
    pixels : (P, 2) float array
        Each point's reference pixel; points whose pixel is not finite (a line of sight
        parallel to the reference) are dropped, and a stroke left with none becomes one
        point just off the image's top-left corner, so it never repeats anything.  A
        stroke with a position that is itself not finite (NaN or infinite in the drawing:
        broken data, not a view) becomes that point too: a few of its points kept would
        be a stroke nobody drew.

    Returns
    -------
    list of core.Stroke, one per stroke of ``buf``.
    """
    pixels = np.asarray(pixels, np.float64).reshape(-1, 2)
    offsets = buf.offsets.astype(np.int64)
    ok = np.all(np.isfinite(pixels), axis=1)
    if "position" in buf.point and len(pixels):
        stored = buf.point["position"][1]
        if not np.isfinite(stored.sum()):
            broken = ~np.all(np.isfinite(stored), axis=1)
            sizes = np.diff(offsets)
            per_stroke = np.add.reduceat(broken.astype(np.int64), np.minimum(
                offsets[:-1], len(pixels) - 1)) * (sizes > 0)
            ok &= ~np.repeat(per_stroke > 0, sizes)
    if not ok.all() or np.any(np.diff(offsets) == 0):
        keep_counts = np.add.reduceat(ok.astype(np.int64), offsets[:-1]) \
            if len(pixels) else np.zeros(buf.count, np.int64)
        keep_counts = np.where(np.diff(offsets) > 0, keep_counts, 0)
        empty = keep_counts == 0
        # a stroke with no usable point keeps one placeholder point (at the origin)
        placeholder = np.zeros(len(pixels), bool)
        first = offsets[:-1][empty & (np.diff(offsets) > 0)]
        placeholder[first] = True
        take = ok | placeholder
        pixels = np.where(placeholder[:, None], -1.0, pixels)
        counts = np.add.reduceat(take.astype(np.int64), offsets[:-1]) if len(take) else \
            np.zeros(buf.count, np.int64)
        counts = np.where(np.diff(offsets) > 0, counts, 0)
        buf = _select_points(buf, take)
        pixels = pixels[take]
        offsets = np.concatenate([[0], np.cumsum(counts)])
        if np.any(counts == 0):        # strokes with no points at all: skip conversion
            raise ValueError("A stroke without points cannot be read; delete it.")

    def point(name):
        return buf.point[name][1] if name in buf.point else None

    colour = point("vertex_color")
    extra = {n: v for n, (_, v) in buf.point.items() if n not in POINT_FIELDS}
    meta = {n: v for n, (_, v) in buf.curve.items() if n != KIND_ATTRIBUTE}
    return strokes_from_flat(
        pixels, offsets, times=point("delta_time"), radius=point("radius"),
        opacity=point("opacity"), color=None if colour is None else colour.astype(np.float64),
        extra=extra, meta=meta)


def _select_points(buf: StrokeBuffer, take: np.ndarray) -> StrokeBuffer:
    return StrokeBuffer(buf.offsets, {k: (t, v[take]) for k, (t, v) in buf.point.items()},
                        dict(buf.curve))


INT8_BUILTINS = {"curve_type", "start_cap", "end_cap", "normal_mode", "knots_mode",
                 "nurbs_order", "handle_type_left", "handle_type_right"}
"""Blender's built-in Grease Pencil attributes stored as 8-bit integers."""


def types_of(strokes) -> AttributeTypes:
    """The (domain, data_type) of the strokes' own extra and per-stroke values, read from
    their arrays: what a layer without a drawing to take them from writes them with."""
    types: AttributeTypes = {}
    if not strokes:
        return types
    for domain, values in (("POINT", strokes[0].extra), ("CURVE", strokes[0].meta)):
        for name, value in values.items():
            value = np.asarray(value)
            width = value.shape[-1] if value.ndim > (1 if domain == "POINT" else 0) else 1
            if value.dtype == bool:
                data_type = "BOOLEAN"
            elif np.issubdtype(value.dtype, np.integer):
                # Blender's own 8-bit ones (the values come back as Python ints)
                data_type = "INT8" if name in INT8_BUILTINS or value.dtype == np.int8 \
                    else "INT"
            elif width == 3:
                data_type = "FLOAT_VECTOR"
            elif width == 4:
                data_type = "FLOAT_COLOR"
            elif width == 1:
                data_type = "FLOAT"
            else:
                continue                 # a shape Blender has no attribute type for
            types[name] = (domain, data_type)
    return types


def stroke_buffer(strokes, positions: np.ndarray, kind: int, types: AttributeTypes, *,
                  templates=None, sources=None) -> StrokeBuffer:
    """A drawing buffer from core strokes and their layer-local positions.

    Parameters
    ----------
    strokes : sequence of core.Stroke
    positions : (P, 3) float array, layer-local, every point of ``strokes`` in order
    kind : int, the ``.autostroke_kind`` marker to give them
    types : the attribute types to write extras and per-stroke values with
    templates, sources : the exemplar strokes and, per stroke, the template it copies
        With both, per-point attributes a stroke shares with its template are written with
        one gather per attribute instead of one array per stroke: 5,000 suggestions are
        then a few milliseconds to write, not tens.
    """
    n = len(strokes)
    sizes = np.array([len(s) for s in strokes], np.int64)
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    pos = np.asarray(positions, np.float32).reshape(-1, 3)
    if len(pos) != offsets[-1]:
        raise ValueError(f"{len(pos)} positions for {offsets[-1]} stroke points.")
    buf = StrokeBuffer(offsets)
    buf.point["position"] = ("FLOAT_VECTOR", pos)
    point_index = None
    if sources is not None and templates is not None and n:
        sources = np.asarray(sources, np.int64)
        t_sizes = np.array([len(t) for t in templates], np.int64)
        t_offsets = np.concatenate([[0], np.cumsum(t_sizes)])
        if np.array_equal(t_sizes[sources], sizes):
            point_index = (np.repeat(t_offsets[sources] - offsets[:-1], sizes)
                           + np.arange(offsets[-1]))

    def column(field: str, default, comps):
        values = [getattr(s, field) for s in strokes]
        if all(v is None for v in values):
            return None
        if point_index is not None:
            shared = [getattr(templates[i], field) for i in sources]
            if all(map(operator.is_, values, shared)):
                flat = [getattr(t, field) if getattr(t, field) is not None else
                        np.full((len(t), comps) if comps > 1 else len(t), default)
                        for t in templates]
                return np.concatenate(flat).astype(np.float32)[point_index]
        return np.concatenate([
            np.full((len(s), comps) if comps > 1 else len(s), default, np.float32)
            if v is None else np.asarray(v, np.float32) for s, v in zip(strokes, values)])

    for name, field, default, comps, data_type in (
            ("radius", "radius", 0.01, 1, "FLOAT"),
            ("opacity", "opacity", 1.0, 1, "FLOAT"),
            ("vertex_color", "color", 0.0, 4, "FLOAT_COLOR"),
            ("delta_time", "times", 0.0, 1, "FLOAT")):
        col = column(field, default, comps) if n else None
        if col is None and name in ("radius", "opacity"):
            col = np.full(len(pos), default, np.float32)
        if col is not None:
            buf.point[name] = (data_type, col)
    for name in (set(strokes[0].extra) if n else set()):
        _, data_type = types.get(name, ("POINT", None))
        if data_type is None or not all(name in s.extra for s in strokes):
            continue
        if point_index is not None and all(name in t.extra for t in templates):
            flat = np.concatenate([t.extra[name] for t in templates])
            buf.point[name] = (data_type, flat[point_index])
        else:
            buf.point[name] = (data_type, np.concatenate([s.extra[name] for s in strokes]))
    for name in (set(strokes[0].meta) if n else set()):
        _, data_type = types.get(name, ("CURVE", None))
        if data_type is None or not all(name in s.meta for s in strokes):
            continue
        if point_index is not None and all(name in t.meta for t in templates):
            per_template = np.stack([np.asarray(t.meta[name]) for t in templates])
            buf.curve[name] = (data_type, per_template[sources])
        else:
            buf.curve[name] = (data_type, np.stack([np.asarray(s.meta[name]) for s in strokes]))
    buf.curve[KIND_ATTRIBUTE] = ("INT", np.full(n, kind, np.int32))
    return buf
