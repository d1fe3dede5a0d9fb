"""A pending suggestion as it is saved in the .blend file, so it survives save, reload,
undo and disabling the add-on.

The preview layer holds the suggested strokes themselves; what else an edit needs (the
exemplar, the region, the filling properties) is kept as one small record per layer and
keyframe in a custom property of the Grease Pencil data.  Masks are stored as base64 PNG
text.  Encoding and decoding are plain numpy and OpenCV (no bpy), so they run on the worker
thread; only reading and writing the property touches Blender.
"""

from __future__ import annotations

import base64
import os
from dataclasses import dataclass, field

import cv2
import numpy as np

__all__ = ["PROPERTY", "ACCEPTED", "SavedSuggestion", "image_identity", "decode_mask",
           "encode_mask",
           "decode_field", "encode_field", "read_saved", "write_saved", "remove_saved",
           "rename_saved", "layer_records"]

PROPERTY = "autostroke_pending"
"""Custom property of the Grease Pencil data: a list of saved suggestions."""

ACCEPTED = "autostroke_accepted"
"""Custom property of the Grease Pencil data: per layer and keyframe, the suggestion
accepted last there, with the signatures of the strokes it became (``fill``), so a carry
or a style export after reopening the file finds the style (a farm job reads the file the
artist saved after accepting)."""


def encode_mask(mask: np.ndarray) -> str:
    """(H, W) bool mask -> base64 PNG text."""
    ok, data = cv2.imencode(".png", np.asarray(mask, np.uint8))
    if not ok:
        raise ValueError("The region could not be encoded for saving.")
    return base64.b64encode(data.tobytes()).decode("ascii")


def decode_mask(text: str, shape: tuple[int, int]) -> np.ndarray:
    """base64 PNG text -> (H, W) bool mask of ``shape`` (an empty mask if it does not fit)."""
    data = np.frombuffer(base64.b64decode(text.encode("ascii")), np.uint8)
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if len(data) else None
    if img is None or img.shape[:2] != tuple(shape):
        return np.zeros(shape, bool)
    return img.astype(bool)


@dataclass
class SavedSuggestion:
    """What an edit of a pending suggestion needs besides the preview strokes.

    Attributes
    ----------
    layer : str, the drawing layer the suggestion belongs to
    frame : int, the keyframe of that layer's drawing
    id : str, identifies the suggestion across undo steps
    exemplar : list of int, the exemplar strokes' signatures
    params : (spacing, lightness_coeff, gradient_coeff, follow_flow)
    orientation : float or None, the global frame in radians (None: a field, rebuilt
        from the flow setting)
    region, inferred_region : str, base64 PNG masks
    shape : (H, W) of the reference the masks belong to
    region_pixels : int, the region's area (for the panel)
    notes : list of str, the suggestion's notes (``core.Suggestion.notes``)
    limited_from : float or None, ``core.Suggestion.limited_from``
    fill : list of int, for an accepted suggestion: the signatures of the strokes it
        became in the drawing (saved as base64 text of int64)
    sources : list of int, the exemplar stroke (an index into ``exemplar``) each suggested
        stroke (for an accepted suggestion: each of ``fill``) was copied from (empty:
        unknown)
    orientation_map : str, an orientation field (a bend, or a flow followed) when
        ``orientation`` is None: :func:`encode_field` text, "" for none
    image : str, which reference image the suggestion was made on (:func:`image_identity`;
        "" in files from before it: not checked)
    """

    layer: str
    frame: int
    id: str
    exemplar: list
    params: tuple
    orientation: float | None
    region: str
    inferred_region: str
    shape: tuple
    region_pixels: int = 0
    notes: list = field(default_factory=list)
    limited_from: float | None = None
    fill: list = field(default_factory=list)
    sources: list = field(default_factory=list)
    orientation_map: str = ""
    image: str = ""

    def to_property(self) -> dict:
        return {"fill": _pack(self.fill, "<i8"), "sources": _pack(self.sources, "<i4"),
                "orientation_map": self.orientation_map, "image": self.image,
                "layer": self.layer, "frame": int(self.frame), "id": self.id,
                "exemplar": [format(int(s) & 0xFFFFFFFFFFFFFFFF, "016x")
                             for s in self.exemplar],
                "params": [float(self.params[0]), float(self.params[1]),
                           float(self.params[2]), float(bool(self.params[3]))],
                "orientation": "" if self.orientation is None else repr(float(self.orientation)),
                "region": self.region, "inferred_region": self.inferred_region,
                "shape": [int(self.shape[0]), int(self.shape[1])],
                "region_pixels": int(self.region_pixels),
                "notes": [str(n) for n in self.notes],
                # "" for none: an ID property holds no None
                "limited_from": "" if self.limited_from is None
                else repr(float(self.limited_from))}

    @classmethod
    def from_property(cls, prop) -> "SavedSuggestion":
        def sig(text):
            v = int(text, 16)
            return v - (1 << 64) if v >= 1 << 63 else v

        p = list(prop["params"])
        orientation = str(prop.get("orientation", ""))
        limited = str(prop.get("limited_from", ""))      # files from before it: none
        return cls(str(prop["layer"]), int(prop["frame"]), str(prop["id"]),
                   [sig(str(t)) for t in prop["exemplar"]],
                   (float(p[0]), float(p[1]), float(p[2]), bool(p[3])),
                   float(orientation) if orientation else None, str(prop["region"]),
                   str(prop["inferred_region"]), tuple(int(v) for v in prop["shape"]),
                   int(prop.get("region_pixels", 0)),
                   [str(n) for n in prop.get("notes", [])],
                   float(limited) if limited else None,
                   _unpack(str(prop.get("fill", "")), "<i8").tolist(),
                   _unpack(str(prop.get("sources", "")), "<i4").tolist(),
                   str(prop.get("orientation_map", "")), str(prop.get("image", "")))


def image_identity(ref_key) -> str:
    """A reference image as a saved suggestion names it: the file's name (not its folder,
    which changes when the project moves to another machine) and, for a movie, the frame.

    ``ref_key`` is the add-on's key of an analysed reference: ``(path,)`` for a file or a
    sequence's frame file, ``(path, frame)`` for a movie's frame, ``(image name,)`` for a
    packed image.
    """
    if not ref_key:
        return ""
    first, *rest = ref_key
    name = str(first).replace("\\", "/").rsplit("/", 1)[-1]
    # the file's length too: plates of one name in every shot's folder differ in it
    try:
        length = [str(os.path.getsize(first))]
    except OSError:                       # a packed image's name, a file gone since
        length = []
    return "|".join([name, *length, *map(str, rest)])


FIELD_SIDE = 256
"""An orientation field is saved at most this many pixels on its long side: a bend or a
flow varies over many strokes, and a full field of a 4096 px reference would be 45 MB of text, this one 0.35 MB at most."""


def encode_field(angles: np.ndarray) -> str:
    """(H, W) orientation angles, radians, axial -> text: ``H W h w`` then base64 of the
    doubled angle's cosine and sine on an (h, w) grid of at most :data:`FIELD_SIDE`, float16.
    """
    h, w = np.shape(angles)
    f = min(1.0, FIELD_SIDE / max(h, w))
    size = (max(1, round(w * f)), max(1, round(h * f)))
    # read every k-th pixel first (the field is smooth): cos and sin of all of a 4096 px
    # field took 2 s; on the stride they take a few milliseconds
    k = max(1, int(max(h, w) // (2 * FIELD_SIDE)))
    strided = np.asarray(angles)[::k, ::k].astype(np.float32)
    both = np.dstack([np.cos(2 * strided), np.sin(2 * strided)])
    small = cv2.resize(both, size, interpolation=cv2.INTER_AREA) \
        if both.shape[:2] != (size[1], size[0]) else both
    return f"{h} {w} {size[1]} {size[0]} " + _pack(small.ravel(), "<f2")


def decode_field(text: str, shape: tuple[int, int]) -> np.ndarray | None:
    """:func:`encode_field` text -> (H, W) float64 angles in (-pi/2, pi/2], or None when
    the text is empty or belongs to another shape."""
    parts = text.split(" ", 4)
    if len(parts) != 5:
        return None
    h, w, sh, sw = (int(v) for v in parts[:4])
    if (h, w) != tuple(shape):
        return None
    small = _unpack(parts[4], "<f2").astype(np.float32).reshape(sh, sw, 2)
    both = cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR) if (sh, sw) != (h, w) \
        else small
    return 0.5 * np.arctan2(both[..., 1], both[..., 0]).astype(np.float64)


def _pack(values, dtype: str) -> str:
    """Integers as base64 text of their bytes: one string property, however many (a list
    property of 50,000 entries cost the accept of a big fill more than the rest of it)."""
    return base64.b64encode(np.asarray(values, dtype).tobytes()).decode("ascii")


def _unpack(text: str, dtype: str) -> np.ndarray:
    return np.frombuffer(base64.b64decode(text.encode("ascii")), dtype)


def _entries(gp, prop: str = PROPERTY) -> list:
    value = gp.get(prop)
    if value is None:
        return []
    return [e.to_dict() if hasattr(e, "to_dict") else dict(e) for e in value]


def read_saved(gp, layer: str, frame: int, prop: str = PROPERTY) -> SavedSuggestion | None:
    """The saved suggestion of ``layer`` at keyframe ``frame`` (in ``prop``: pending, or
    :data:`ACCEPTED`), or None."""
    for entry in _entries(gp, prop):
        if entry.get("layer") == layer and int(entry.get("frame", -10**9)) == frame:
            try:
                return SavedSuggestion.from_property(entry)
            except (KeyError, ValueError, TypeError):
                return None            # an unreadable record is as good as none
    return None


def layer_records(gp, layer: str, prop: str = PROPERTY) -> list[SavedSuggestion]:
    """Every readable saved record of ``layer`` in ``prop`` (pending, or
    :data:`ACCEPTED`), one per keyframe."""
    out = []
    for entry in _entries(gp, prop):
        if entry.get("layer") == layer:
            try:
                out.append(SavedSuggestion.from_property(entry))
            except (KeyError, ValueError, TypeError):
                continue               # an unreadable record is as good as none
    return out


def accepted_keys(gp) -> list[tuple[str, int]]:
    """(layer, keyframe) of every record in :data:`ACCEPTED`."""
    return [(str(e.get("layer")), int(e.get("frame", 0))) for e in _entries(gp, ACCEPTED)]


def write_saved(gp, saved: SavedSuggestion, prop: str = PROPERTY) -> None:
    """Store ``saved`` in ``prop``, replacing the record of its layer and frame."""
    entries = [e for e in _entries(gp, prop)
               if not (e.get("layer") == saved.layer and int(e.get("frame", 0)) == saved.frame)]
    entries.append(saved.to_property())
    gp[prop] = entries


def remove_saved(gp, layer: str, frame: int, prop: str = PROPERTY) -> None:
    """Forget the record of ``layer`` at ``frame`` in ``prop`` (nothing if there is none)."""
    entries = _entries(gp, prop)
    kept = [e for e in entries
            if not (e.get("layer") == layer and int(e.get("frame", 0)) == frame)]
    if len(kept) != len(entries):
        if kept:
            gp[prop] = kept
        else:
            del gp[prop]


def rename_saved(gp, old: str, new: str) -> None:
    """Move every saved record of layer ``old`` (pending and :data:`ACCEPTED`) to layer
    ``new``, which the artist renamed it to; records ``new`` had (left by a layer of that
    name deleted earlier) go: they are not this drawing's."""
    for prop in (PROPERTY, ACCEPTED):
        entries = _entries(gp, prop)
        if not any(e.get("layer") == old for e in entries):
            continue
        moved = []
        for e in entries:
            if e.get("layer") == new:
                continue
            if e.get("layer") == old:
                e["layer"] = new
            moved.append(e)
        gp[prop] = moved
