"""The one module that reads and writes Grease Pencil v3 drawings, in bulk numpy buffers.

Nothing else in the add-on reads or writes a drawing's strokes (``drawing.attributes``,
``add_strokes``, ``remove_strokes``); the live state (``live.py``), the carry (``carry.py``)
and the views (``views.py``) create layers and keyframes, and come here for their strokes.
Reads take every attribute with ``foreach_get``; writes append strokes with
``add_strokes`` and fill every attribute with ``foreach_set`` (from a buffer, or straight
from another drawing's attributes).  Traps handled here: new points get radius and opacity
0 unless written, ``remove_strokes(indices=[])`` removes everything, a missing
``.selection`` attribute means every stroke is selected, attribute references die when
the drawing grows, and drawings go stale after undo (so no reference to a drawing is kept
between calls).

It is over the house's ~450 lines on purpose: keeping every Grease Pencil read and write
(and every trap above) in one module is the point of it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "grease_pencil_data",
    "KIND_ATTRIBUTE",
    "KIND_MANUAL",
    "KIND_AUTOCOMPLETED",
    "KIND_SUGGESTION",
    "StrokeBuffer",
    "read_drawing",
    "append_strokes",
    "append_drawing",
    "remove_strokes",
    "move_strokes",
    "clear_drawing",
    "selected_strokes",
    "select_strokes",
    "stroke_kinds",
    "set_stroke_kinds",
    "stroke_signatures",
    "stroke_count",
    "read_offsets",
    "read_tail",
    "read_positions",
    "keyframe_at",
    "drawing_at",
    "ensure_keyframe",
    "stroke_indices",
    "curve_values",
    "keyframe_on",
    "signatures",
]

INDEX_ATTRIBUTE = ".autostroke_index"
"""Hidden CURVE attribute of preview strokes: the index of the suggested stroke shown."""

KIND_ATTRIBUTE = ".autostroke_kind"
"""Hidden CURVE attribute marking the strokes Autostroke wrote (0 or absent: the artist's)."""
KIND_MANUAL = 0
KIND_AUTOCOMPLETED = 1
KIND_SUGGESTION = 2

# data_type -> (foreach property, numpy dtype, components)
_TYPES = {
    "FLOAT": ("value", np.float32, 1),
    "INT": ("value", np.int32, 1),
    "INT8": ("value", np.int8, 1),
    "BOOLEAN": ("value", bool, 1),
    "FLOAT_VECTOR": ("vector", np.float32, 3),
    "FLOAT2": ("vector", np.float32, 2),
    "FLOAT_COLOR": ("color", np.float32, 4),
    "BYTE_COLOR": ("color", np.float32, 4),
    "INT32_2D": ("value", np.int32, 2),
    "QUATERNION": ("value", np.float32, 4),
    "FLOAT4X4": ("value", np.float32, 16),
}

# values for attributes the destination has but the strokes do not bring: Blender's own
# defaults (a zero radius or opacity would make the stroke invisible)
_DEFAULTS = {"radius": 0.01, "opacity": 1.0, "vertex_color": (0.0, 0.0, 0.0, 0.0)}


@dataclass
class StrokeBuffer:
    """Strokes as flat arrays: every attribute of every point and every curve.

    Attributes
    ----------
    offsets : (S + 1,) int array
        Stroke s owns points ``offsets[s]:offsets[s + 1]``.
    point : dict of name -> (data_type, (P, c) array)
    curve : dict of name -> (data_type, (S, c) array)
    """

    offsets: np.ndarray
    point: dict = field(default_factory=dict)
    curve: dict = field(default_factory=dict)

    @property
    def count(self) -> int:
        return len(self.offsets) - 1

    @property
    def sizes(self) -> np.ndarray:
        return np.diff(self.offsets)

    def positions(self) -> np.ndarray:
        """(P, 3) float array, layer-local."""
        return self.point["position"][1].reshape(-1, 3)

    def tail(self, first: int) -> "StrokeBuffer":
        """Strokes ``first:`` as a new buffer of views (no copy, unlike :meth:`take`)."""
        start = int(self.offsets[first])
        return StrokeBuffer(self.offsets[first:] - start,
                            {k: (t, v[start:]) for k, (t, v) in self.point.items()},
                            {k: (t, v[first:]) for k, (t, v) in self.curve.items()})

    def take(self, indices) -> "StrokeBuffer":
        """The given strokes, in the given order, as a new buffer."""
        idx = np.asarray(indices, dtype=np.int64)
        sizes = self.sizes[idx]
        starts = self.offsets[idx]
        ends = np.cumsum(sizes)
        pidx = (np.arange(ends[-1] if len(idx) else 0)
                - np.repeat(ends - sizes - starts, sizes))
        offsets = np.concatenate([[0], ends]).astype(np.int64)
        return StrokeBuffer(offsets,
                            {k: (t, v[pidx]) for k, (t, v) in self.point.items()},
                            {k: (t, v[idx]) for k, (t, v) in self.curve.items()})

    @staticmethod
    def concatenate(buffers) -> "StrokeBuffer":
        buffers = [b for b in buffers if b.count]
        if not buffers:
            return StrokeBuffer(np.zeros(1, np.int64))
        offsets = [np.zeros(1, np.int64)]
        base = 0
        for b in buffers:
            offsets.append(b.offsets[1:] + base)
            base += b.offsets[-1]
        names = {domain: set.intersection(*(set(getattr(b, domain)) for b in buffers))
                 for domain in ("point", "curve")}
        return StrokeBuffer(
            np.concatenate(offsets),
            {k: (buffers[0].point[k][0], np.concatenate([b.point[k][1] for b in buffers]))
             for k in names["point"]},
            {k: (buffers[0].curve[k][0], np.concatenate([b.curve[k][1] for b in buffers]))
             for k in names["curve"]})


def grease_pencil_data():
    """``bpy.data``'s collection of Grease Pencil v3 data-blocks.

    Blender 4.3-4.5 keep them in ``grease_pencils_v3`` (``grease_pencils`` is the legacy
    type there); 5.0 renamed the collection to ``grease_pencils``.
    """
    import bpy

    if hasattr(bpy.data, "grease_pencils_v3"):
        return bpy.data.grease_pencils_v3
    return bpy.data.grease_pencils


def _get(attribute, n: int) -> np.ndarray:
    prop, dtype, comps = _TYPES[attribute.data_type]
    buf = np.empty(n * comps, dtype)
    if n:
        attribute.data.foreach_get(prop, buf)
    return buf.reshape(n, comps) if comps > 1 else buf


def _offsets(drawing) -> np.ndarray:
    """(S + 1,) int64 stroke offsets; an empty drawing is [0] (its offsets array reports
    one entry that ``foreach_get`` will not fill)."""
    if len(drawing.strokes) == 0:
        return np.zeros(1, np.int64)
    offsets = np.empty(len(drawing.curve_offsets), np.int32)
    drawing.curve_offsets.foreach_get("value", offsets)
    return offsets.astype(np.int64)


def read_drawing(drawing, *, hidden: bool = True) -> StrokeBuffer:
    """Every stroke of ``drawing`` with every attribute, in bulk.

    ``hidden`` keeps dot-prefixed attributes (Autostroke's marker) but never
    ``.selection``, which belongs to the edit tools.
    """
    offsets = _offsets(drawing)
    n_points = int(offsets[-1])
    n_curves = len(offsets) - 1
    buf = StrokeBuffer(offsets)
    for attr in drawing.attributes:
        name = attr.name
        if name == ".selection" or (name.startswith(".") and not hidden):
            continue
        if attr.data_type not in _TYPES:
            continue
        if attr.domain == "POINT":
            buf.point[name] = (attr.data_type, _get(attr, n_points))
        elif attr.domain == "CURVE":
            buf.curve[name] = (attr.data_type, _get(attr, n_curves))
    if "position" not in buf.point:
        buf.point["position"] = ("FLOAT_VECTOR", np.zeros((n_points, 3), np.float32))
    return buf


def _attribute(drawing, name: str, data_type: str, domain: str):
    attr = drawing.attributes.get(name)
    if attr is None:
        attr = drawing.attributes.new(name, data_type, domain)
    elif (attr.domain, attr.data_type) != (domain, data_type):
        raise TypeError(f"Attribute {name!r} is {attr.domain}/{attr.data_type} in the "
                        f"drawing but {domain}/{data_type} in the strokes.")
    return attr


# what ``add_strokes`` gives the new strokes' attributes: zeros, but a poly curve type
_ADDED = {"curve_type": 1}


def append_strokes(drawing, buffer: StrokeBuffer) -> np.ndarray:
    """Add ``buffer``'s strokes at the end of ``drawing``, every attribute written.

    Attributes the buffer has are written for the new strokes.  Of those the drawing has
    and the buffer lacks, ``radius`` and ``opacity`` get Blender's drawing defaults (not
    the zeros ``add_strokes`` leaves); every other one keeps what ``add_strokes`` gives
    new strokes (a poly ``curve_type``, not the zero that means Catmull-Rom).  Returns the
    indices of the new strokes.

    Blender writes an attribute only whole, and writing one copies it once more when the
    evaluated depsgraph shares it; so an attribute the drawing has is not written at all
    when ``add_strokes`` already gave the new strokes the buffer's values (zeros, a poly
    curve type), and is grown after ``add_strokes`` (one read, one write).
    """
    if buffer.count == 0:
        return np.zeros(0, np.int64)
    sources = {}
    for domain, values in (("POINT", buffer.point), ("CURVE", buffer.curve)):
        for name, (data_type, value) in values.items():
            sources[name] = (domain, data_type, _array_fill(value))
    return _append(drawing, buffer.sizes, sources)[0]


def append_drawing(drawing, source, *, curve_values=None, leave_out=()) -> tuple:
    """Add every stroke of ``source`` (a drawing, or a StrokeBuffer) at the end of
    ``drawing``.

    The result is that of ``append_strokes(drawing, read_drawing(source))`` with the
    CURVE attributes in ``curve_values`` (name -> (data_type, value for every stroke))
    set and the attributes named in ``leave_out`` not copied; but each attribute of
    ``source`` is read straight into the end of the array written to ``drawing``, with no
    buffer of the source's strokes in between (on a layer of 100,000 strokes, each fresh
    array costs about as much as Blender's own copy), and the positions written are
    returned, so nothing reads them back.

    Returns
    -------
    indices : (S,) int64 array, the new strokes' indices in ``drawing``
    positions : (P, 3) float32 array, every point of ``drawing`` after the append
        (layer-local, as :func:`read_positions` would read them)
    """
    is_buffer = isinstance(source, StrokeBuffer)
    count = source.count if is_buffer else stroke_count(source)
    if count == 0:
        return np.zeros(0, np.int64), read_positions(drawing)
    curve_values = dict(curve_values or {})
    sources = {}
    if is_buffer:
        for domain, values in (("POINT", source.point), ("CURVE", source.curve)):
            for name, (data_type, value) in values.items():
                if name not in leave_out and name not in curve_values:
                    sources[name] = (domain, data_type, _array_fill(value))
        sizes = source.sizes
    else:
        for attr in source.attributes:
            name = attr.name
            if name == ".selection" or name in leave_out or name in curve_values \
                    or attr.data_type not in _TYPES or attr.domain not in ("POINT", "CURVE"):
                continue
            sources[name] = (attr.domain, attr.data_type, _attribute_fill(source, name))
        sizes = np.diff(_offsets(source))
    if "position" not in sources:
        sources["position"] = ("POINT", "FLOAT_VECTOR", _array_fill(0.0))
    for name, (data_type, value) in curve_values.items():
        sources[name] = ("CURVE", data_type, _array_fill(value))
    return _append(drawing, sizes, sources, keep_positions=True)


def _array_fill(value):
    """A fill (see :func:`_append`) writing ``value``, an array or one value for all."""
    def fill(out, comps):
        out.reshape(-1, comps)[:] = np.reshape(value, (-1, comps))
    return fill


def _attribute_fill(drawing, name: str):
    """A fill (see :func:`_append`) reading the attribute ``name`` of ``drawing``."""
    def fill(out, comps):
        attr = drawing.attributes[name]
        attr.data.foreach_get(_TYPES[attr.data_type][0], out)
    return fill


def _append(drawing, sizes: np.ndarray, sources: dict, *, keep_positions: bool = False):
    """Add strokes of ``sizes`` points at the end of ``drawing`` and write their attributes.

    ``sources`` maps name -> (domain, data_type, fill); ``fill(out, comps)`` writes the new
    strokes' values into ``out``, a flat C-contiguous array of the attribute's dtype
    (count x comps items).  Returns the new strokes' indices and, with ``keep_positions``,
    the (P, 3) float32 positions of every point after the append (else None).
    """
    n_old_pts = len(drawing.attributes["position"].data) if "position" in drawing.attributes \
        else 0
    n_old_curves = len(drawing.curve_offsets) - 1
    n_pts, n_curves = n_old_pts + int(np.sum(sizes)), n_old_curves + len(sizes)
    counts = {"POINT": (n_old_pts, n_pts), "CURVE": (n_old_curves, n_curves)}
    present = {}
    for attr in drawing.attributes:
        if attr.name != ".selection" and attr.data_type in _TYPES \
                and attr.domain in counts:
            present[attr.name] = (attr.domain, attr.data_type)
    sources = dict(sources)
    for name, (domain, data_type, _) in sources.items():
        have = present.get(name)
        if have is not None and have != (domain, data_type):
            raise TypeError(f"Attribute {name!r} is {have[0]}/{have[1]} in the "
                            f"drawing but {domain}/{data_type} in the strokes.")
    for name, (domain, data_type) in present.items():
        if name in _DEFAULTS and name not in sources \
                and np.any(np.asarray(_DEFAULTS[name]) != _ADDED.get(name, 0)):
            sources[name] = (domain, data_type, _array_fill(_DEFAULTS[name]))
    drawing.add_strokes(np.asarray(sizes).tolist())
    if keep_positions and "position" in sources:   # last: its array is then kept
        sources["position"] = sources.pop("position")
    # one array serves every attribute in turn (each fresh array costs page faults);
    # with keep_positions it ends up holding the positions, cut down to their size
    shared = np.empty(_largest_write(sources, counts), np.uint8)
    positions = None
    for name, (domain, data_type, fill) in sources.items():
        prop, dtype, comps = _TYPES[data_type]
        old_n, new_n = counts[domain]
        keep = keep_positions and name == "position"
        full = shared[:new_n * comps * np.dtype(dtype).itemsize].view(dtype)
        tail = full[old_n * comps:]
        if name in present:
            attr = drawing.attributes[name]
            if old_n:                              # the whole attribute, new strokes' zeros too
                attr.data.foreach_get(prop, full)
            fill(tail, comps)
            if not keep and np.all(tail == _ADDED.get(name, 0)):
                continue                           # add_strokes wrote these values
        else:                                      # new to the drawing: old strokes get defaults
            attr = _attribute(drawing, name, data_type, domain)
            full.reshape(new_n, comps)[:old_n] = _DEFAULTS.get(name, 0)
            fill(tail, comps)
        attr.data.foreach_set(prop, full)
        if keep:
            del full, tail                         # no view may outlive the resize
            shared.resize(new_n * comps * np.dtype(dtype).itemsize, refcheck=False)
            positions = shared.view(dtype).reshape(-1, 3)
    drawing.tag_positions_changed()
    if keep_positions and positions is None:
        positions = read_positions(drawing)
    return np.arange(n_old_curves, n_curves), positions


def _largest_write(sources: dict, counts: dict) -> int:
    """Bytes of the largest attribute array among ``sources`` (whole drawing)."""
    return max(counts[domain][1] * _TYPES[t][2] * np.dtype(_TYPES[t][1]).itemsize
               for domain, t, _ in sources.values()) if sources else 0


def remove_strokes(drawing, indices) -> int:
    """Remove the given strokes; an empty list removes nothing (Blender would remove all).

    Returns how many were removed.
    """
    idx = sorted({int(i) for i in np.asarray(indices).ravel()})
    if not idx:
        return 0
    count = len(drawing.curve_offsets) - 1
    if idx[0] < 0 or idx[-1] >= count:
        raise IndexError(f"Stroke index out of range: {idx[-1]} (the drawing has {count}).")
    drawing.remove_strokes(indices=idx)
    return len(idx)


def clear_drawing(drawing) -> int:
    """Remove every stroke (one call, no index list).  Returns how many there were."""
    count = len(drawing.curve_offsets) - 1
    if count:
        drawing.remove_strokes()
    return count


def move_strokes(src, dst, indices, *, kind: int | None = None) -> np.ndarray:
    """Copy the given strokes of ``src`` into ``dst`` with every attribute, then remove
    them from ``src``; ``kind`` overrides their marker.  Returns the new indices in dst."""
    idx = sorted({int(i) for i in np.asarray(indices).ravel()})
    if not idx:
        return np.zeros(0, np.int64)
    buf = read_drawing(src).take(idx)
    if kind is not None:
        buf.curve[KIND_ATTRIBUTE] = ("INT", np.full(buf.count, kind, np.int32))
    new = append_strokes(dst, buf)
    remove_strokes(src, idx)
    return new


def selected_strokes(drawing, *, missing: bool = True) -> np.ndarray:
    """(S,) bool: strokes selected in Edit mode.

    Blender treats a missing ``.selection`` attribute as every stroke selected; ``missing``
    is what such a drawing reports (False for the preview, whose selection the artist
    makes).
    """
    count = len(drawing.curve_offsets) - 1
    attr = drawing.attributes.get(".selection")
    if attr is None:
        return np.full(count, bool(missing))
    if attr.domain == "CURVE":
        return _get(attr, count).astype(bool)
    if count == 0:
        return np.zeros(0, bool)
    offsets = _offsets(drawing)
    points = _get(attr, int(offsets[-1])).astype(bool)
    return np.logical_or.reduceat(points, offsets[:-1]) & (np.diff(offsets) > 0)


def select_strokes(drawing, mask) -> None:
    """Set the Edit-mode stroke selection to ``mask`` ((S,) bool)."""
    mask = np.asarray(mask, bool)
    attr = drawing.attributes.get(".selection")
    if attr is not None and attr.domain != "CURVE":
        drawing.attributes.remove(attr)
        attr = None
    if attr is None:
        attr = drawing.attributes.new(".selection", "BOOLEAN", "CURVE")
    attr.data.foreach_set("value", mask)


def stroke_kinds(drawing) -> np.ndarray:
    """(S,) int: KIND_MANUAL, KIND_AUTOCOMPLETED or KIND_SUGGESTION per stroke."""
    count = len(drawing.curve_offsets) - 1
    attr = drawing.attributes.get(KIND_ATTRIBUTE)
    if attr is None:
        return np.zeros(count, np.int32)
    return _get(attr, count).astype(np.int32)


def set_stroke_kinds(drawing, indices, kind: int) -> None:
    kinds = stroke_kinds(drawing)
    kinds[np.asarray(indices, dtype=np.int64)] = kind
    _attribute(drawing, KIND_ATTRIBUTE, "INT", "CURVE").data.foreach_set("value", kinds)


def set_stroke_indices(drawing, indices) -> None:
    """Give each preview stroke its suggested-stroke index, (S,) int."""
    values = np.asarray(indices, np.int32).reshape(-1)
    if len(values) != stroke_count(drawing):
        raise ValueError(f"{len(values)} indices for {stroke_count(drawing)} strokes.")
    _attribute(drawing, INDEX_ATTRIBUTE, "INT", "CURVE").data.foreach_set("value", values)


def stroke_signatures(buffer: StrokeBuffer) -> np.ndarray:
    """(S,) int64 fingerprint of each stroke's geometry (point count and positions).

    Lets the add-on recognise strokes between two looks at a drawing without writing
    anything onto the artist's strokes.
    """
    return signatures(buffer.positions(), buffer.offsets)


def signatures(positions: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(S,) int64 fingerprints of strokes from flat (P, 3) positions and (S + 1,) offsets."""
    offsets = np.asarray(offsets, np.int64)
    sizes = np.diff(offsets)
    if len(sizes) == 0:
        return np.zeros(0, np.int64)
    pos = np.array(positions, np.float64).reshape(-1, 3)     # a copy, scaled in place
    pos *= 1e5
    np.rint(pos, out=pos)
    if not np.isfinite(pos.sum()):
        # a stroke with NaN or infinite positions (a script's, a broken file's) still gets
        # a fingerprint of its own, without the cast's undefined values and warning
        np.nan_to_num(pos, copy=False, nan=3.0e12, posinf=4.0e12, neginf=-4.0e12)
        np.clip(pos, -4.0e12, 4.0e12, out=pos)
    q = pos.astype(np.int64)
    weights = np.array([73856093, 19349663, 83492791], np.int64)
    mixed = q[:, 0] * weights[0]
    mixed += q[:, 1] * weights[1]
    mixed += q[:, 2] * weights[2]
    mixed ^= (mixed >> 17) * 0x9E3779B1
    order = np.arange(len(pos), dtype=np.int64) - np.repeat(offsets[:-1], sizes)
    mixed = mixed * (order * 2 + 1)
    sums = np.add.reduceat(mixed, np.minimum(offsets[:-1], max(len(pos) - 1, 0))) \
        if len(pos) else np.zeros(len(sizes), np.int64)
    sums = np.where(sizes > 0, sums, 0)
    return sums ^ (sizes << 48)


TAIL_POINTS = 4096
"""Up to this many points, :func:`read_tail` reads element by element instead of reading
every point of the drawing: a new stroke on a big layer then costs what the stroke does,
not what the layer does."""


def read_tail(drawing, first: int, offsets: np.ndarray) -> StrokeBuffer:
    """Strokes ``first:`` of ``drawing`` (the ones drawn last), every attribute.

    ``offsets`` are the drawing's stroke offsets (as :func:`read_offsets` gives).
    """
    offsets = np.asarray(offsets, np.int64)
    count = len(offsets) - 1
    start = int(offsets[first])
    n_points = int(offsets[-1]) - start
    if n_points > TAIL_POINTS:
        return read_drawing(drawing).tail(first)
    buf = StrokeBuffer(offsets[first:] - start)
    for attr in drawing.attributes:
        name = attr.name
        if name == ".selection" or attr.data_type not in _TYPES:
            continue
        prop, dtype, comps = _TYPES[attr.data_type]
        if attr.domain == "POINT":
            lo, hi = start, int(offsets[-1])
        elif attr.domain == "CURVE":
            lo, hi = first, count
        else:
            continue
        items = attr.data[lo:hi]
        values = [getattr(item, prop) for item in items]
        arr = np.array([v[:] for v in values] if comps > 1 else values, dtype).reshape(
            (hi - lo, comps) if comps > 1 else (hi - lo,))
        if attr.domain == "POINT":
            buf.point[name] = (attr.data_type, arr)
        else:
            buf.curve[name] = (attr.data_type, arr)
    if "position" not in buf.point:
        buf.point["position"] = ("FLOAT_VECTOR", np.zeros((n_points, 3), np.float32))
    return buf


def stroke_count(drawing) -> int:
    """Number of strokes, without reading any attribute."""
    return len(drawing.curve_offsets) - 1


def read_offsets(drawing) -> np.ndarray:
    """(S + 1,) int64 stroke offsets."""
    return _offsets(drawing)


def read_positions(drawing) -> np.ndarray:
    """(P, 3) float32 layer-local positions of every point."""
    attr = drawing.attributes.get("position")
    if attr is None:
        return np.zeros((0, 3), np.float32)
    return _get(attr, len(attr.data)).reshape(-1, 3)


def keyframe_at(layer, frame: int):
    """The keyframe of ``layer`` shown at ``frame`` (at or before it), or None."""
    return layer.get_frame_at(frame)


def keyframe_on(layer, frame: int):
    """The keyframe of ``layer`` on exactly ``frame`` (not one held from before), or None."""
    shown = layer.get_frame_at(frame)
    return shown if shown is not None and shown.frame_number == frame else None


def drawing_at(layer, frame: int):
    """The drawing of ``layer`` shown at ``frame``, or None."""
    shown = layer.get_frame_at(frame)
    return shown.drawing if shown is not None else None


def ensure_keyframe(layer, frame: int):
    """The drawing of ``layer``'s keyframe exactly at ``frame``, made when missing."""
    for f in layer.frames:                # frames are few; no lookup by number exists
        if f.frame_number == frame:
            return f.drawing
    return layer.frames.new(frame).drawing


def curve_values(drawing, name: str, default) -> np.ndarray:
    """(S,) values of the CURVE attribute ``name`` (``default`` where it is missing)."""
    count = stroke_count(drawing)
    attr = drawing.attributes.get(name)
    if attr is None or attr.domain != "CURVE" or attr.data_type not in _TYPES:
        return np.full(count, default)
    return _get(attr, count)


def stroke_indices(drawing) -> np.ndarray:
    """(S,) int: the suggested-stroke index of each preview stroke (-1 where unknown)."""
    count = stroke_count(drawing)
    attr = drawing.attributes.get(INDEX_ATTRIBUTE)
    if attr is None:
        return np.full(count, -1, np.int32)
    return _get(attr, count).astype(np.int32)
