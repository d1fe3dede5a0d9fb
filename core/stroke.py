"""Strokes as ordered point samples, and their summary by centroid and direction."""

from __future__ import annotations

import gc
from dataclasses import dataclass, field
from functools import cached_property
from typing import Mapping

import numpy as np

from .limits import MAX_COORDINATE

__all__ = ["Stroke", "rebuild_strokes", "stroke_extents", "stroke_summaries",
           "strokes_from_flat", "transform_stroke"]


def _real_array(value, what: str) -> np.ndarray:
    """``value`` as a float64 array; complex or non-numeric input is refused, not cast."""
    if np.iscomplexobj(value):
        raise ValueError(f"{what} must be real numbers, got complex values.")
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{what} must be numbers: {exc}.") from exc


def _per_point(name: str, value, n: int, width: int | None) -> np.ndarray | None:
    if value is None:
        return None
    arr = _real_array(value, f"Stroke {name}")
    shape = (n,) if width is None else (n, width)
    if arr.shape != shape:
        raise ValueError(f"Stroke {name} must have shape {shape} (one per point), got {arr.shape}.")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"Stroke {name} contains NaN or infinite values; clean the input.")
    return arr


@dataclass(frozen=True, eq=False)
class Stroke:
    """One drawn stroke: an ordered list of samples with per-sample attributes.

    Parameters
    ----------
    points : (N, 2) float array, reference pixels
        Sample positions, x to the right and y down, origin at the image's top-left corner.
        N >= 1, real and finite, at most :data:`core.limits.MAX_COORDINATE` in absolute
        value. Points may lie outside the image (see ``core.synthesis``).
    times : (N,) float array, seconds, optional
        Time of each sample since the stroke started.
    radius : (N,) float array, optional
        Thickness per sample, in whatever unit the caller uses (the add-on stores Blender's
        radius); carried through synthesis unchanged.
    opacity : (N,) float array in [0, 1], optional
    color : (N, 4) float array, linear RGBA in [0, 1], optional
    extra : mapping of str to (N, ...) arrays, optional
        Any other per-point attribute (pressure, custom layers). Copied along with the
        points when the stroke is rebuilt elsewhere.
    meta : mapping of str to scalars, optional
        Per-stroke attributes (material index, layer name, ...) copied as they are.

    Notes
    -----
    The centroid is the mean of the points.  The dominant direction is the mean of the
    vectors from the first sample to every later sample, so the drawing order matters: the
    same segment drawn right-to-left points the other way.  A one-point stroke has a zero
    direction.  This is the summary of [1]_.

    References
    ----------
    .. [1] Y. Chen, K. C. Kwan, L.-Y. Wei and H. Fu, "Autocomplete Repetitive Stroking
       with Image Guidance", UIST 2021: section 4.1, "Stroke Synthesis", its paragraph
       on the stroke representation.

    Examples
    --------
    >>> import numpy as np
    >>> from core import Stroke
    >>> dash = Stroke([[0.0, 0.0], [2.0, 0.0], [4.0, 0.0]], opacity=[1.0, 0.8, 0.4])
    >>> dash.centroid, dash.direction
    (array([2., 0.]), array([3., 0.]))
    >>> Stroke(dash.points[::-1]).direction                  # drawn the other way
    array([-3.,  0.])
    """

    points: np.ndarray
    times: np.ndarray | None = None
    radius: np.ndarray | None = None
    opacity: np.ndarray | None = None
    color: np.ndarray | None = None
    extra: Mapping[str, np.ndarray] = field(default_factory=dict)
    meta: Mapping[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        pts = _real_array(self.points, "Stroke points")
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise ValueError(f"Stroke points must have shape (N, 2), got {pts.shape}.")
        if len(pts) == 0:
            raise ValueError("A stroke needs at least one point; this one has none.")
        # one pass in the common case: NaN fails the comparison too
        if not np.all(np.abs(pts) <= MAX_COORDINATE):
            if not np.all(np.isfinite(pts)):
                raise ValueError("Stroke points contain NaN or infinite coordinates; "
                                 "drop those samples before building the stroke.")
            raise ValueError(f"Stroke points reach {np.abs(pts).max():.3g} px, beyond "
                             f"{MAX_COORDINATE:g} px (core.limits.MAX_COORDINATE); check how "
                             "they are mapped to reference pixels.")
        n = len(pts)
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "times", _per_point("times", self.times, n, None))
        object.__setattr__(self, "radius", _per_point("radius", self.radius, n, None))
        object.__setattr__(self, "opacity", _per_point("opacity", self.opacity, n, None))
        object.__setattr__(self, "color", _per_point("color", self.color, n, 4))
        extra = {}
        for key, value in dict(self.extra).items():
            arr = np.asarray(value)
            if arr.shape[:1] != (n,):
                raise ValueError(f"Stroke extra attribute {key!r} must have one value per "
                                 f"point ({n}), got shape {arr.shape}.")
            extra[key] = arr
        object.__setattr__(self, "extra", extra)
        object.__setattr__(self, "meta", dict(self.meta))

    def __len__(self) -> int:
        return len(self.points)

    @cached_property
    def centroid(self) -> np.ndarray:
        """(2,) float array, pixels: the mean of the points (computed once)."""
        return self.points.mean(axis=0)

    @cached_property
    def direction(self) -> np.ndarray:
        """(2,) float array, pixels: mean of the vectors from the first point to the others."""
        if len(self.points) < 2:
            return np.zeros(2)
        return (self.points[1:] - self.points[0]).mean(axis=0)

    @property
    def angle(self) -> float:
        """Angle of :attr:`direction` in radians, measured from +x towards +y (image y down)."""
        d = self.direction
        return float(np.arctan2(d[1], d[0]))

    @classmethod
    def _trusted(cls, points, times, radius, opacity, color, extra, meta) -> "Stroke":
        """Build without checks from arrays already validated by another Stroke."""
        obj = object.__new__(cls)
        # one dict update: a frozen dataclass keeps its fields in the instance __dict__,
        # and rebuilding thousands of strokes spends its time here
        obj.__dict__.update(points=points, times=times, radius=radius, opacity=opacity,
                            color=color, extra=extra, meta=meta)
        return obj

    def replace(self, **changes) -> "Stroke":
        """A copy with some fields replaced (arrays are shared, not copied)."""
        fields = dict(points=self.points, times=self.times, radius=self.radius,
                      opacity=self.opacity, color=self.color, extra=self.extra, meta=self.meta)
        fields.update(changes)
        return Stroke(**fields)


def stroke_summaries(strokes) -> tuple[np.ndarray, np.ndarray]:
    """Centroids and dominant directions of many strokes at once.

    Parameters
    ----------
    strokes : sequence of Stroke

    Returns
    -------
    centroids : (K, 2) float array, pixels
    directions : (K, 2) float array, pixels
        As :attr:`Stroke.centroid` and :attr:`Stroke.direction` of each stroke.

    References
    ----------
    .. [1] Y. Chen, K. C. Kwan, L.-Y. Wei and H. Fu, "Autocomplete Repetitive Stroking
       with Image Guidance", UIST 2021: section 4.1, "Stroke Synthesis", its paragraph
       on the stroke representation.

    Examples
    --------
    >>> from core import Stroke, stroke_summaries
    >>> centroids, directions = stroke_summaries([Stroke([[0.0, 0.0], [0.0, 2.0]]),
    ...                                           Stroke([[5.0, 1.0]])])
    >>> centroids
    array([[0., 1.],
           [5., 1.]])
    >>> directions
    array([[0., 2.],
           [0., 0.]])
    """
    k = len(strokes)
    centroids = np.empty((k, 2))
    directions = np.empty((k, 2))
    for i, s in enumerate(strokes):
        centroids[i] = s.centroid
        directions[i] = s.direction
    return centroids, directions


def stroke_extents(strokes) -> tuple[np.ndarray, np.ndarray]:
    """Lowest and highest point of many strokes at once (their bounding boxes).

    Parameters
    ----------
    strokes : sequence of Stroke

    Returns
    -------
    low, high : (K, 2) float arrays, pixels (x, y)
    """
    if not len(strokes):
        return np.zeros((0, 2)), np.zeros((0, 2))
    points = np.concatenate([s.points for s in strokes])
    starts = np.cumsum([0] + [len(s.points) for s in strokes[:-1]])
    return (np.minimum.reduceat(points, starts, axis=0),
            np.maximum.reduceat(points, starts, axis=0))


def transform_stroke(stroke: Stroke, angle: float, centroid) -> Stroke:
    """Rebuild ``stroke`` rotated by ``angle`` about its centroid and moved to ``centroid``.

    Every per-point attribute (times, radius, opacity, colour, extras) and the per-stroke
    ``meta`` come along unchanged; only the positions move.

    Parameters
    ----------
    stroke : Stroke
    angle : float, radians
        Rotation from +x towards +y (clockwise on screen, since image y points down).
    centroid : (2,) float array, pixels

    Returns
    -------
    Stroke
        The same number of points, their centroid at ``centroid``.

    Raises
    ------
    ValueError
        For an angle or a centroid that is not finite.

    References
    ----------
    .. [1] Y. Chen, K. C. Kwan, L.-Y. Wei and H. Fu, "Autocomplete Repetitive Stroking
       with Image Guidance", UIST 2021: section 4.1, "Stroke Synthesis", its paragraph
       on the stroke representation: how output strokes are rebuilt after synthesis.

    Examples
    --------
    >>> import numpy as np
    >>> from core import Stroke, transform_stroke
    >>> dash = Stroke([[0.0, 0.0], [4.0, 0.0]], opacity=[1.0, 0.5])
    >>> turned = transform_stroke(dash, np.pi / 2, (10.0, 10.0))
    >>> turned.points.round(6)
    array([[10.,  8.],
           [10., 12.]])
    >>> turned.opacity
    array([1. , 0.5])
    """
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -s], [s, c]])
    local = stroke.points - stroke.centroid
    points = local @ rot.T + np.asarray(centroid, dtype=np.float64)
    if not np.all(np.isfinite(points)):
        raise ValueError("transform_stroke needs a finite angle and centroid.")
    return Stroke._trusted(points, stroke.times, stroke.radius, stroke.opacity, stroke.color,
                           dict(stroke.extra), dict(stroke.meta))


def rebuild_strokes(exemplar, source: np.ndarray, angle: np.ndarray,
                    centroid: np.ndarray) -> list[Stroke]:
    """Many :func:`transform_stroke` calls at once, grouped by the exemplar stroke copied.

    Parameters
    ----------
    exemplar : sequence of Stroke
    source : (M,) int array, index into ``exemplar`` of each output
    angle : (M,) float array, radians
    centroid : (M, 2) float array, pixels

    Returns
    -------
    list of M Stroke, in the order of ``source``.
    """
    source = np.asarray(source, dtype=np.int64)
    angle = np.asarray(angle, dtype=np.float64)
    centroid = np.asarray(centroid, dtype=np.float64).reshape(-1, 2)
    if not (np.all(np.isfinite(angle)) and np.all(np.isfinite(centroid))):
        raise ValueError("rebuild_strokes needs finite angles and centroids.")
    out: list[Stroke | None] = [None] * len(source)
    # Every new stroke survives, so the collector's passes over the young generations find
    # nothing to free and grow with the strokes made so far: paused for the loop
    collecting = gc.isenabled()
    gc.disable()
    new_stroke = object.__new__
    try:
        for i in np.unique(source):
            ex = exemplar[i]
            members = np.flatnonzero(source == i)
            local = ex.points - ex.centroid                               # (P, 2)
            c, s = np.cos(angle[members]), np.sin(angle[members])        # (M_i,)
            # rotated then moved, each coordinate written in place into the strokes'
            # (M_i, P, 2) points (no stacked copy, no second array for the move)
            pts = np.empty((len(members), len(local), 2))
            x, y = pts[:, :, 0], pts[:, :, 1]
            np.multiply(c[:, None], local[None, :, 0], out=x)
            x -= s[:, None] * local[None, :, 1]
            x += centroid[members, 0, None]
            np.multiply(s[:, None], local[None, :, 0], out=y)
            y += c[:, None] * local[None, :, 1]
            y += centroid[members, 1, None]
            # Stroke._trusted inlined, each field stored in the instance's dict in the
            # order the dataclass declares them (a store per field costs less than an
            # update from a shared dict): 100,000 strokes' loop 62 -> 53 ms
            times, radius, opacity, color = ex.times, ex.radius, ex.opacity, ex.color
            extra, meta = ex.extra, ex.meta
            for m, p in zip(members.tolist(), pts):
                stroke = new_stroke(Stroke)
                fields = stroke.__dict__
                fields["points"] = p
                fields["times"] = times
                fields["radius"] = radius
                fields["opacity"] = opacity
                fields["color"] = color
                fields["extra"] = {**extra}
                fields["meta"] = {**meta}
                out[m] = stroke
    finally:
        if collecting:
            gc.enable()
    return out


def strokes_from_flat(points: np.ndarray, offsets: np.ndarray, *, times=None, radius=None,
                      opacity=None, color=None, extra=None, meta=None) -> list[Stroke]:
    """Many strokes from flat arrays, checked once for all of them.

    What a drawing read in bulk gives: every point of every stroke in one array, and where
    each stroke starts.  Building thousands of strokes one :class:`Stroke` call at a time
    checks every array again; here each check runs once over the flat arrays.

    Parameters
    ----------
    points : (P, 2) float array, pixels
    offsets : (S + 1,) int array
        Stroke s owns points ``offsets[s]:offsets[s + 1]``; every stroke needs a point.
    times, radius, opacity : (P,) float arrays, optional
    color : (P, 4) float array, optional
    extra : mapping of str to (P, ...) arrays, optional
    meta : mapping of str to (S, ...) arrays, optional
        Per-stroke values; stroke s gets ``meta[name][s]``.

    Returns
    -------
    list of S Stroke, sharing memory with views of the input arrays.
    """
    pts = np.asarray(points, dtype=np.float64)
    offsets = np.asarray(offsets, dtype=np.int64)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"Stroke points must have shape (P, 2), got {pts.shape}.")
    if offsets.ndim != 1 or len(offsets) < 1 or offsets[0] != 0 or offsets[-1] != len(pts):
        raise ValueError("offsets must start at 0 and end at the number of points.")
    if np.any(np.diff(offsets) < 1):
        raise ValueError("Every stroke needs at least one point; an offset repeats.")
    if not np.all(np.isfinite(pts)):
        raise ValueError("Stroke points contain NaN or infinite coordinates; "
                         "drop those samples before building the strokes.")
    n = len(pts)
    per_point = {name: _per_point(name, value, n, width) for name, value, width in
                 (("times", times, None), ("radius", radius, None),
                  ("opacity", opacity, None), ("color", color, 4))}
    extra = {k: np.asarray(v) for k, v in dict(extra or {}).items()}
    for key, arr in extra.items():
        if arr.shape[:1] != (n,):
            raise ValueError(f"Stroke extra attribute {key!r} must have one value per "
                             f"point ({n}), got shape {arr.shape}.")
    meta = {k: np.asarray(v) for k, v in dict(meta or {}).items()}
    count = len(offsets) - 1
    for key, arr in meta.items():
        if arr.shape[:1] != (count,):
            raise ValueError(f"Per-stroke attribute {key!r} must have one value per "
                             f"stroke ({count}), got shape {arr.shape}.")

    def part(arr, a, b):
        return None if arr is None else arr[a:b]

    out = []
    for s, (a, b) in enumerate(zip(offsets[:-1].tolist(), offsets[1:].tolist())):
        out.append(Stroke._trusted(
            pts[a:b], part(per_point["times"], a, b), part(per_point["radius"], a, b),
            part(per_point["opacity"], a, b), part(per_point["color"], a, b),
            {k: v[a:b] for k, v in extra.items()}, {k: v[s].copy() for k, v in meta.items()}))
    return out
