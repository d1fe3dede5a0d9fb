"""Exemplar grouping: which recent strokes repeat the newest one."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .reference import Reference, sample_nearest
from .stroke import Stroke
from .texture import material_labels

__all__ = [
    "Grouping",
    "group_exemplar",
    "normalised_shape",
    "frechet_distances",
    "colour_features",
    "SHAPE_THRESHOLD",
    "DOT_TOLERANCE",
    "COLOUR_THRESHOLD",
    "COLOUR_OUTLIER",
    "COLOUR_WEIGHTS",
    "LABEL_AGREEMENT",
    "MAX_EXEMPLAR",
]

SHAPE_THRESHOLD = 0.2
"""Largest Frechet distance between two strokes, as a fraction of the longer one's length,
for them to count as the same shape.

Chosen by experiment (``tests/test_grouping.py``): strokes an artist repeats, with lengths
+-25%, some bend and a little wobble, stay below 0.14; a dot against a dash, a dash
against one twice its length, a straight line against a hook all exceed 0.25.  Position
and orientation are normalised away first, since repeated hatches follow the form."""

DOT_TOLERANCE = 1.5
"""...and two dots (every point within this many pixels of the stroke's centre) within
this Frechet distance of each other are the same shape whatever their lengths.  A pen's
tap records 2-5 samples within a pixel or so, whose "dominant direction" is jitter; their
distances (0.4 px and more) beat 0.2 of a length floored at 1 px, and stippling found no
repetition.  Longer strokes keep :data:`SHAPE_THRESHOLD` (a 3 px tick against a 6 px one
stays another shape)."""

COLOUR_WEIGHTS = np.array([0.12, 0.44, 0.44])
"""Weights of L*, a*, b* in the colour feature (the paper's: lightness counts little)."""

COLOUR_THRESHOLD = 15.0 / 255.0
"""Largest weighted spread of the colour feature (8-bit Lab scaled to [0, 1])."""

COLOUR_OUTLIER = 2.0
"""A stroke shares the group's colour only within this many :data:`COLOUR_THRESHOLD` of
the mean of the strokes after it: one stroke left on the grey around a green disc kept
the spread of seven strokes under the threshold and took the grey into the region."""

LABEL_AGREEMENT = 0.9
"""Fraction of strokes whose centre must carry the majority label for the label to be
shared.  The paper compares the standard deviation of label ids with 1, which treats
categorical ids as numbers; a 90% majority is the categorical reading of the same idea and
forgives one stroke in ten drawn over a boundary."""

MAX_EXEMPLAR = 50
"""The walk back stops after this many strokes."""

RESAMPLE = 16
"""Points per stroke for the shape comparison."""

COLOUR_PATCH = 5.0
"""Side, in pixels, of the patch whose mean colour is a stroke's colour feature."""


@dataclass(frozen=True)
class Grouping:
    """The result of :func:`group_exemplar`.

    Attributes
    ----------
    indices : list of int
        Positions in the given stroke sequence, oldest first; the newest stroke is last.
    colour_shared, label_shared : bool
        Which image features all exemplar strokes share (decides how the region is found).
    label : int or None
        The shared label, when ``label_shared``.
    """

    indices: list[int]
    colour_shared: bool
    label_shared: bool
    label: int | None

    @property
    def valid(self) -> bool:
        """An exemplar needs at least two strokes."""
        return len(self.indices) >= 2


def normalised_shape(stroke: Stroke, n: int = RESAMPLE) -> tuple[np.ndarray, float]:
    """A stroke centred on its centroid, turned so its dominant direction is +x, resampled.

    Returns
    -------
    points : (n, 2) float array, pixels
    length : float, pixels (arc length, at least 1)
    """
    pts = stroke.points - stroke.centroid
    d = stroke.direction
    norm = float(np.hypot(*d))
    if norm > 1e-9:
        c, s = d / norm
        pts = pts @ np.array([[c, -s], [s, c]])          # rotate by -angle
    seg = np.hypot(*np.diff(pts, axis=0).T) if len(pts) > 1 else np.zeros(0)
    length = float(seg.sum())
    if length < 1e-9:
        return np.repeat(pts[:1], n, axis=0), 1.0
    t = np.concatenate([[0.0], np.cumsum(seg)]) / length
    u = np.linspace(0.0, 1.0, n)
    return np.column_stack([np.interp(u, t, pts[:, 0]), np.interp(u, t, pts[:, 1])]), \
        max(length, 1.0)


def frechet_distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Discrete Frechet distance from one polyline to many, vectorised over the many.

    Parameters
    ----------
    a : (n, 2) float array
    b : (K, m, 2) float array

    Returns
    -------
    (K,) float array
    """
    d = np.linalg.norm(a[None, :, None, :] - b[:, None, :, :], axis=3)   # (K, n, m)
    k, n, m = d.shape
    c = np.empty_like(d)
    c[:, 0, 0] = d[:, 0, 0]
    c[:, 1:, 0] = np.maximum.accumulate(d[:, 1:, 0], axis=1)
    c[:, 1:, 0] = np.maximum(c[:, 1:, 0], c[:, :1, 0])
    c[:, 0, :] = np.maximum.accumulate(d[:, 0, :], axis=1)
    for i in range(1, n):
        up = c[:, i - 1]
        best_prev = np.minimum(up[:, 1:], up[:, :-1])                    # from above / diag
        for j in range(1, m):
            c[:, i, j] = np.maximum(np.minimum(best_prev[:, j - 1], c[:, i, j - 1]),
                                    d[:, i, j])
    return c[:, -1, -1]


def colour_features(reference: Reference, centroids: np.ndarray) -> np.ndarray:
    """(K, 3) 8-bit-scaled Lab in [0, 1] of a small patch at each centroid."""
    lab = reference.patch_mean_lab(centroids, COLOUR_PATCH) * 10.0       # L*, a*, b*
    return np.column_stack([lab[:, 0] / 100.0, (lab[:, 1] + 128.0) / 255.0,
                            (lab[:, 2] + 128.0) / 255.0])


def group_exemplar(strokes: Sequence[Stroke], reference: Reference,
                   candidates: Sequence[int] | None = None) -> Grouping:
    """Walk back from the newest stroke while the strokes repeat it.

    Parameters
    ----------
    strokes : sequence of Stroke
        The history, oldest first; the last one is the newest.
    reference : Reference
    candidates : sequence of int, optional
        Positions the walk may use (the artist's own strokes), in increasing order; the
        newest stroke must be among them.  Default: all.

    Returns
    -------
    Grouping

    Notes
    -----
    A stroke joins when its shape matches the newest stroke's (normalised Frechet distance
    under :data:`SHAPE_THRESHOLD`) and the group, with it, still shares its colour (weighted
    Lab spread under :data:`COLOUR_THRESHOLD`, the stroke itself within
    :data:`COLOUR_OUTLIER` of it) or its label (see :data:`LABEL_AGREEMENT`).
    A stroke that fails on another material (another label, and a colour beyond
    :data:`COLOUR_OUTLIER` of the group's) is passed over: the artist hatching two shapes
    in turn.  The walk stops at the first other stroke that fails, or after
    :data:`MAX_EXEMPLAR` strokes.
    """
    if not strokes:
        raise ValueError("There is no stroke to group; draw a stroke first.")
    order = list(range(len(strokes))) if candidates is None else list(candidates)
    newest = len(strokes) - 1
    if not order or order[-1] != newest:
        raise ValueError("The newest stroke must be one of the candidates.")
    window = order[-MAX_EXEMPLAR:][::-1]                       # newest first
    group = [strokes[i] for i in window]
    cents = np.array([s.centroid for s in group])
    shapes, lengths = zip(*(normalised_shape(s) for s in group))
    shapes = np.array(shapes)
    lengths = np.array(lengths)
    fd = frechet_distances(shapes[0], shapes[1:]) if len(group) > 1 else np.zeros(0)
    same_shape = fd <= SHAPE_THRESHOLD * np.maximum(lengths[0], lengths[1:])
    extents = np.array([float(np.hypot(*(s.points - s.centroid).T).max()) for s in group])
    if extents[0] <= DOT_TOLERANCE:
        # dots: both within the tolerance of their centres, whatever their jitter
        same_shape |= (extents[1:] <= DOT_TOLERANCE) & (fd <= DOT_TOLERANCE)

    colour = colour_features(reference, cents) * COLOUR_WEIGHTS
    # the material a stroke lies on, not the few stones of its segment
    labels = sample_nearest(material_labels(reference), cents)
    label0 = int(labels[0])
    kept = [0]
    total, squares = colour[0].copy(), colour[0] ** 2
    colour_ok = label_ok = True
    for j in range(1, len(group)):
        mean = total / len(kept)
        deviation = float(np.linalg.norm(colour[j] - mean))
        n = len(kept) + 1
        var = (squares + colour[j] ** 2) / n - ((total + colour[j]) / n) ** 2
        with_colour = (float(np.sqrt(np.maximum(var, 0.0).sum())) <= COLOUR_THRESHOLD
                       and deviation <= COLOUR_OUTLIER * COLOUR_THRESHOLD)
        with_label = (sum(int(labels[k]) == label0 for k in kept) + (int(labels[j]) == label0)
                      >= LABEL_AGREEMENT * n)
        if same_shape[j - 1] and (with_colour or with_label):
            kept.append(j)
            total, squares = total + colour[j], squares + colour[j] ** 2
            colour_ok, label_ok = with_colour, with_label
            continue
        if int(labels[j]) != label0 and deviation > COLOUR_OUTLIER * COLOUR_THRESHOLD:
            continue         # on another material: the artist hatching two shapes in turn
        break
    indices = sorted(window[k] for k in kept)
    return Grouping(indices=indices, colour_shared=bool(colour_ok),
                    label_shared=bool(label_ok),
                    label=label0 if label_ok else None)
