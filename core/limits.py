"""What core accepts: the limits on every request, and the checks that enforce them.

Every request whose cost grows with its input (the reference's size, the number of strokes
a fill makes, the iterations) is measured against these limits before the work starts, and
refused with a ValueError whose sentence gives the number and what to do.  An automatic
suggestion (``Autocompleter.add_stroke``) never asks for more than they allow: its inferred
spacing is raised instead, and the suggestion's ``notes`` say so.

Why each bound is where it is, with the time and memory it keeps a call to, is in the
README's "Limits" section.
"""

from __future__ import annotations

import numbers

import numpy as np

__all__ = [
    "MAX_COORDINATE",
    "MAX_EXEMPLAR_STROKES",
    "MAX_GESTURE_SAMPLES",
    "MAX_ITERATIONS",
    "MAX_REFERENCE_PIXELS",
    "MAX_REFERENCE_SIDE",
    "MAX_SPACING_PER_SIDE",
    "MAX_STROKES",
    "MAX_VORONOI_GRID_PIXELS",
    "MIN_SPACING",
    "REACH_PER_SIDE",
    "check_integer",
    "check_real",
    "check_reach",
    "max_spacing",
]

MAX_REFERENCE_PIXELS = 4096 * 4096
"""Most pixels a reference may have.  Analysis keeps 8-9 bytes per pixel of an 8-bit image
(its pixels 3, labels 1-2, L* and its gradient 2 each in float16) and a structure tensor of
at most 1024 px a side (9 MB): 0.15 GB for a 4096 x 4096 photograph, a peak of 0.33 GB
for the process, 0.38 GB with three fills (``bench/bench_scale.py``).  A 16-bit or float
image keeps float32 pixels (12 bytes).  Full-resolution float maps (the float image, Lab,
the tangent field: 4 bytes a pixel a channel) are made only if something reads them
whole (``core.Reference``)."""

MAX_REFERENCE_SIDE = 16384
"""Longest side a reference may have, in pixels (a long strip within the pixel limit)."""

MIN_SPACING = 1.0
"""Smallest spacing between neighbouring strokes, in pixels.  Strokes closer than a pixel
cannot be told apart on the reference; the density model's floor is the same pixel."""

MAX_SPACING_PER_SIDE = 2.0
"""Largest spacing, as a multiple of the reference's longer side: beyond it a fill holds at
most one stroke anyway."""

MAX_STROKES = 50_000
"""Most strokes one fill (a suggestion, a regeneration, a batch fill) may make, estimated
from the region's area and the spacing before any is placed.  50,000 strokes copying a
50-stroke exemplar took 9 s and 0.5 GB."""

MAX_EXEMPLAR_STROKES = 50
"""Most exemplar strokes a fill may copy (inference's own cap, ``core.grouping``).  Matching
costs memory in proportion to the outputs times the exemplar strokes: 0.5 GB at both
limits."""

MAX_ITERATIONS = 100
"""Most EM iterations of one synthesis (the paper shows 15; the fill is settled long
before 100).  Time grows linearly with them."""

MAX_VORONOI_GRID_PIXELS = 6_000_000
"""Most cells of the raster the correction term is computed on (about 80 MB).  Its step
follows the spacing; a thin region across a large reference would otherwise ask for a
grid four times the reference's pixels."""

MAX_GESTURE_SAMPLES = 1_000_000
"""Most samples an orientation gesture is densified into (16 MB); past it the samples
spread out along the drag instead."""

REACH_PER_SIDE = 100.0
"""Stroke and gesture points may lie this many times the reference's longer side beyond
its border, no farther.  Farther points are a mistake in the caller's mapping, and there
float64 arithmetic on centroids and pixel indices starts to lose whole pixels."""

MAX_COORDINATE = 1e9
"""Largest absolute coordinate of any stroke point, in pixels, whatever the reference:
float64 still resolves 1e-7 px there, and every centroid and rotation stays finite."""


def max_spacing(shape) -> float:
    """The largest spacing, in pixels, allowed on a reference of ``shape`` (H, W)."""
    return MAX_SPACING_PER_SIDE * float(max(shape))


def check_real(value, name: str, *, low: float | None = None, high: float | None = None,
               low_open: bool = False) -> float:
    """``value`` as a finite float, or a ValueError with a sentence.

    Booleans, strings and complex numbers are refused: ``True`` is not one pixel.

    Parameters
    ----------
    value : real number
    name : str, what the value is, for the message
    low, high : float, optional
        Inclusive bounds (``low`` exclusive when ``low_open``).
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a real number, got {value!r} "
                         f"({type(value).__name__}).")
    v = float(value)
    if not np.isfinite(v):
        raise ValueError(f"{name} must be a finite number, got {v}.")
    if low is not None and (v <= low if low_open else v < low):
        if low == 0:
            what = "positive" if low_open else "zero or more"
        else:
            what = f"{'more than' if low_open else 'at least'} {low:g}"
        raise ValueError(f"{name} must be {what}, got {v:g}.")
    if high is not None and v > high:
        raise ValueError(f"{name} must be at most {high:g}, got {v:g}.")
    return v


def check_integer(value, name: str, *, low: int | None = None,
                  high: int | None = None) -> int:
    """``value`` as an int (an integral float counts), or a ValueError with a sentence."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be an integer, got {value!r} "
                         f"({type(value).__name__}).")
    if isinstance(value, numbers.Integral):
        v = int(value)
    else:
        f = float(value)
        if not np.isfinite(f) or f != int(f):
            raise ValueError(f"{name} must be an integer, got {value!r}.")
        v = int(f)
    if low is not None and v < low:
        what = "a non-negative integer" if low == 0 else f"at least {low}"
        raise ValueError(f"{name} must be {what}, got {v}.")
    if high is not None and v > high:
        raise ValueError(f"{name} must be at most {high:,}, got {v:,}.")
    return v


def check_reach(points: np.ndarray, shape, what: str) -> None:
    """Refuse points farther than :data:`REACH_PER_SIDE` sides beyond the reference.

    Parameters
    ----------
    points : (N, 2) float array, pixels (finite)
    shape : (H, W) of the reference
    what : str, what the points are, for the message
    """
    if len(points) == 0:
        return
    h, w = shape
    margin = REACH_PER_SIDE * max(h, w)
    lo = points.min(axis=0)
    hi = points.max(axis=0)
    if lo[0] < -margin or lo[1] < -margin or hi[0] > w + margin or hi[1] > h + margin:
        far = float(np.max(np.abs(np.concatenate([lo, hi]))))
        raise ValueError(f"{what} reaches {far:.3g} px, more than {REACH_PER_SIDE:g} "
                         f"reference sides ({margin:g} px) beyond the {w} x {h} reference; "
                         "check how its points are mapped to reference pixels.")
