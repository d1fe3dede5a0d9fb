"""A synthesis request's optional parts (:class:`StartingStrokes`, :class:`ExemplarContext`)
and its checks: the strokes, the fields (spacing and orientation, scalar or per pixel),
starting strokes and an exemplar's own context, turned into one checked request
(:class:`Inputs`) or a ValueError with a sentence that says what to do."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .limits import (MAX_EXEMPLAR_STROKES, MAX_ITERATIONS, MIN_SPACING, check_integer,
                     check_reach, check_real, max_spacing)
from .reference import Reference
from .stroke import Stroke, stroke_extents

__all__ = ["ExemplarContext", "Inputs", "StartingStrokes", "checked_inputs"]


@dataclass(frozen=True)
class StartingStrokes:
    """Strokes a synthesis starts from instead of sampling them (a fill carried from the
    previous frame of a shot, :mod:`core.animation`).

    They count as darts already thrown: new strokes are sampled only where none is within
    the Poisson distance (or not at all, with ``seed_new=False``).  They take part in every EM iteration like the others, but each
    update is pulled back towards the starting centroid, and they keep the exemplar stroke
    they copy when rebuilt, so a carried stroke keeps its shape.

    Attributes
    ----------
    centroids : (N, 2) float array, pixels
    sources : (N,) int array, index into the exemplar of the stroke each copies
    anchor : float
        Weight of the starting centroid against the EM's own update: each update becomes
        ``(update + anchor * start) / (1 + anchor)``.  0 lets them move freely.
    seed_new : bool
        Sample new strokes where the region has room (False: the outputs are exactly the
        starting strokes, moved).
    """

    centroids: np.ndarray
    sources: np.ndarray
    anchor: float = 1.0
    seed_new: bool = True


@dataclass(frozen=True)
class ExemplarContext:
    """The frame the exemplar was drawn on, when synthesis runs on another frame.

    The exemplar's image features, orientation frames and spacing are read here instead of
    on the reference being filled.

    Attributes
    ----------
    reference : Reference
    orientation : None, float or (H, W) float array, radians (as ``orientation``)
    radius : float or (H, W) float array, pixels (as ``radius``)
    """

    reference: Reference
    orientation: object
    radius: object


def _check_start(start: StartingStrokes, n_exemplar: int) -> tuple[np.ndarray, np.ndarray,
                                                                     float]:
    cents = np.asarray(start.centroids, dtype=np.float64).reshape(-1, 2)
    src = np.asarray(start.sources)
    if src.shape != (len(cents),) or (len(src) and not np.issubdtype(src.dtype, np.integer)):
        raise ValueError(f"Starting strokes need one integer source per centroid; got "
                         f"{len(cents)} centroids and sources of shape {src.shape}.")
    if not np.all(np.isfinite(cents)):
        raise ValueError("Starting stroke centroids contain NaN or infinite values.")
    if len(src) and (src.min() < 0 or src.max() >= n_exemplar):
        raise ValueError(f"Starting stroke sources must index the exemplar (0 to "
                         f"{n_exemplar - 1}); got {src.min()} to {src.max()}.")
    anchor = float(start.anchor)
    if not np.isfinite(anchor) or anchor < 0:
        raise ValueError(f"The anchor weight must be zero or more, got {start.anchor}.")
    return cents, src.astype(np.int64), anchor


def _check_field(value, shape, name: str, *, positive: bool, region: np.ndarray | None):
    """A scalar or an (H, W) float map, validated; returns a float or an array.

    A positive field is a spacing: it must also lie in [MIN_SPACING, max_spacing(shape)].
    """
    if value is None:
        raise ValueError(f"{name} is required.")
    raw = np.asarray(value)
    if raw.dtype == bool or raw.dtype.kind not in "iuf":
        raise ValueError(f"{name} must be a real number or a float map, got "
                         f"{type(value).__name__} of {raw.dtype}.")
    # no copy of a float64 map (134 MB at the add-on's largest reference): synthesis
    # only reads it
    arr = raw.astype(np.float64, copy=False)
    if arr.ndim == 0:
        v = float(arr)
        if not np.isfinite(v):
            raise ValueError(f"{name} must be finite, got {v}.")
        if positive and not v > 0:
            raise ValueError(f"{name} must be positive (pixels), got {v}.")
        if positive and not MIN_SPACING <= v <= max_spacing(shape):
            raise ValueError(f"{name} must lie between {MIN_SPACING:g} and "
                             f"{max_spacing(shape):g} px on this reference "
                             f"(core.limits), got {v:g}.")
        return v
    if arr.shape != tuple(shape):
        raise ValueError(f"{name} map must have the reference image's shape {tuple(shape)}, "
                         f"got {arr.shape}.")
    inside = arr[region] if region is not None else arr.ravel()
    if not np.all(np.isfinite(inside)):
        raise ValueError(f"{name} map contains NaN or infinite values inside the region.")
    if positive and not np.all(inside > 0):
        raise ValueError(f"{name} map must be positive everywhere in the region "
                         f"(smallest value {inside.min():g}).")
    if positive and len(inside) and not (MIN_SPACING <= inside.min()
                                         and inside.max() <= max_spacing(shape)):
        raise ValueError(f"{name} map must lie between {MIN_SPACING:g} and "
                         f"{max_spacing(shape):g} px in the region (core.limits), got "
                         f"{inside.min():g} to {inside.max():g}.")
    return arr


def _validate_strokes(strokes, name: str) -> list[Stroke]:
    out = list(strokes)
    for i, s in enumerate(out):
        if not isinstance(s, Stroke):
            raise ValueError(f"{name}[{i}] is a {type(s).__name__}, not a core.Stroke.")
    return out


@dataclass(frozen=True)
class Inputs:
    """A synthesis request once checked: the strokes as lists, the fields as floats or maps.

    ``start_centroids`` (S, 2) and ``start_sources`` (S,) are empty without starting
    strokes; ``exemplar_fields`` is (reference, radius, orientation) of the exemplar's frame.
    """

    exemplar: list[Stroke]
    existing: list[Stroke]
    existing_extents: tuple[np.ndarray, np.ndarray]
    region: np.ndarray
    rfield: object
    ofield: object
    exemplar_fields: tuple
    iterations: int
    rng: np.random.Generator
    mu: float
    start_centroids: np.ndarray
    start_sources: np.ndarray
    anchor: float
    seed_new: bool


def checked_inputs(exemplar, reference, region, orientation, radius, existing, iterations,
                    seed, image_weight, use_image, start, exemplar_context) -> Inputs:
    """Every input check of :func:`synthesize_detailed`, in the order a caller meets them."""
    if not isinstance(reference, Reference):
        raise ValueError("reference must be a core.Reference (use Reference.from_array or "
                         "Reference.from_file).")
    exemplar = _validate_strokes(exemplar, "exemplar")
    if not exemplar:
        raise ValueError("The exemplar is empty: give at least one stroke to imitate.")
    if len(exemplar) > MAX_EXEMPLAR_STROKES:
        raise ValueError(f"The exemplar has {len(exemplar)} strokes, more than the limit of "
                         f"{MAX_EXEMPLAR_STROKES} (core.limits.MAX_EXEMPLAR_STROKES); pick "
                         "fewer strokes to repeat.")
    existing = _validate_strokes(existing, "existing")
    shape = reference.shape
    ex_lo, ex_hi = stroke_extents(exemplar)
    check_reach(np.concatenate([ex_lo, ex_hi]), shape, "An exemplar stroke")
    fx_lo, fx_hi = stroke_extents(existing)
    check_reach(np.concatenate([fx_lo, fx_hi]), shape, "An existing stroke")
    region = np.asarray(region)
    if region.shape != shape:
        raise ValueError(f"The region must have the reference image's shape {shape}, "
                         f"got {region.shape}.")
    if region.dtype != bool:
        if region.dtype.kind not in "iuf":
            raise ValueError(f"The region must be a boolean mask, got {region.dtype}.")
        if not np.all(np.isfinite(region)):
            raise ValueError("The region mask contains NaN or infinite values; pass a "
                             "boolean mask.")
    region = region.astype(bool)
    if not region.any():
        raise ValueError("The region has no pixels: choose a region to fill.")
    rfield = _check_field(radius, shape, "radius", positive=True, region=region)
    ofield = 0.0 if orientation is None else _check_field(orientation, shape, "orientation",
                                                          positive=False, region=None)
    iterations = check_integer(iterations, "iterations", low=0, high=MAX_ITERATIONS)
    rng = np.random.default_rng(check_integer(seed, "seed", low=0))
    mu = check_real(image_weight, "image_weight", low=0.0) if use_image else 0.0

    if start is None:
        st_p, st_src, anchor, seed_new = np.zeros((0, 2)), np.zeros(0, np.int64), 0.0, True
    else:
        (st_p, st_src, anchor), seed_new = _check_start(start, len(exemplar)), start.seed_new
    if exemplar_context is None:
        exemplar_fields = (reference, rfield, ofield)
    else:
        ex_ref = exemplar_context.reference
        if not isinstance(ex_ref, Reference):
            raise ValueError("exemplar_context.reference must be a core.Reference.")
        ex_rfield = _check_field(exemplar_context.radius, ex_ref.shape, "exemplar radius",
                                 positive=True, region=None)
        ex_ofield = 0.0 if exemplar_context.orientation is None else _check_field(
            exemplar_context.orientation, ex_ref.shape, "exemplar orientation",
            positive=False, region=None)
        exemplar_fields = (ex_ref, ex_rfield, ex_ofield)
    return Inputs(exemplar, existing, (fx_lo, fx_hi), region, rfield, ofield,
                   exemplar_fields, iterations, rng, mu, st_p, st_src, anchor, seed_new)
