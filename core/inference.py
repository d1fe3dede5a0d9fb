"""Contextual constraints from the exemplar and the reference: orientation and density."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np
from scipy.spatial import cKDTree

from .limits import MIN_SPACING, check_real, max_spacing
from .reference import Reference, sample_nearest
from .stroke import Stroke, stroke_summaries

__all__ = [
    "FillParams",
    "FLOW_SPREAD_DEGREES",
    "R2_THRESHOLD",
    "axial_difference",
    "axial_mean",
    "axial_spread",
    "infer_orientation",
    "infer_density",
    "radius_map",
    "orientation_field",
]

FLOW_SPREAD_DEGREES = 15.0
"""Exemplar strokes follow the image flow when their angles to it spread less than this."""

MIN_COHERENCE = 0.05
"""Below this median coherence at the exemplar the tangent field is noise (a flat area has
no flow to follow), so the strokes keep one global frame whatever their angles say."""

R2_THRESHOLD = 0.5
"""The density model is used when it explains at least this much of the spacing's variance
(the paper's text says "lower than", which would use the model exactly when it fails)."""

MIN_FIT_STROKES = 6
"""Fewer exemplar strokes than this cannot support a three-coefficient fit."""


@dataclass(frozen=True)
class FillParams:
    """The filling properties the artist sees and edits.

    The spacing between neighbouring strokes, in pixels, is modelled as
    ``spacing + lightness_coeff * L + gradient_coeff * G``, where L is CIE lightness in
    [0, 100] and G the lightness gradient in L* units per pixel (see
    :attr:`core.Reference.gradient`).  With both coefficients zero the spacing is uniform.

    Attributes
    ----------
    spacing : float, pixels
    lightness_coeff : float, pixels per L* unit
    gradient_coeff : float, pixels per (L* unit per pixel)
    follow_flow : bool
        Orient strokes along the image's edge tangent field instead of one global frame.
    """

    spacing: float
    lightness_coeff: float = 0.0
    gradient_coeff: float = 0.0
    follow_flow: bool = False

    def __post_init__(self):
        for name in ("spacing", "lightness_coeff", "gradient_coeff"):
            object.__setattr__(self, name, check_real(getattr(self, name), name))
        if not isinstance(self.follow_flow, (bool, np.bool_)):
            raise ValueError(f"follow_flow must be True or False, got {self.follow_flow!r}.")
        object.__setattr__(self, "follow_flow", bool(self.follow_flow))
        if self.uniform and not self.spacing > 0:
            raise ValueError(f"The spacing must be positive (pixels), got {self.spacing}.")
        if self.uniform and self.spacing < MIN_SPACING:
            raise ValueError(f"The spacing must be at least {MIN_SPACING:g} px "
                             f"(core.limits.MIN_SPACING), got {self.spacing:g}.")

    def with_changes(self, **changes) -> "FillParams":
        unknown = set(changes) - {"spacing", "lightness_coeff", "gradient_coeff",
                                  "follow_flow"}
        if unknown:
            raise ValueError(f"Unknown filling properties: {sorted(unknown)}; use spacing, "
                             "lightness_coeff, gradient_coeff or follow_flow.")
        return replace(self, **changes)

    @property
    def uniform(self) -> bool:
        return self.lightness_coeff == 0 and self.gradient_coeff == 0


def axial_difference(a, b) -> np.ndarray:
    """a - b for line directions (angle = angle + pi), wrapped to [-pi/2, pi/2)."""
    return np.mod(np.asarray(a) - np.asarray(b) + np.pi / 2, np.pi) - np.pi / 2


def axial_mean(angles) -> float:
    """Mean of line directions, radians in (-pi/2, pi/2]."""
    z = np.exp(2j * np.asarray(angles, dtype=np.float64)).mean()
    return float(np.angle(z) / 2)


def axial_spread(angles) -> float:
    """Circular standard deviation of line directions, in radians."""
    r = abs(np.exp(2j * np.asarray(angles, dtype=np.float64)).mean())
    return float(np.sqrt(-2.0 * np.log(min(max(r, 1e-12), 1.0))) / 2.0)


def infer_orientation(exemplar: Sequence[Stroke], reference: Reference) -> bool:
    """True when the exemplar strokes run at a steady angle to the image flow.

    The angle of each stroke to the edge tangent field at its centroid is taken as a line
    direction; when those angles spread less than :data:`FLOW_SPREAD_DEGREES` the strokes
    follow the flow, provided that spread is also smaller than the spread of the strokes'
    own angles: otherwise one global frame explains them at least as well.  Without that
    second test a compact group of parallel strokes over wood grain "followed" the grain
    at 62 degrees and the fill swirled with the texture.  Dots (no direction) never decide
    for the flow, nor does a field too weak to mean anything there (:data:`MIN_COHERENCE`).
    """
    cents, dirs = stroke_summaries(exemplar)
    moving = np.hypot(dirs[:, 0], dirs[:, 1]) > 1e-6
    if moving.sum() < 2:
        return False
    if np.median(sample_nearest(reference.coherence, cents[moving])) < MIN_COHERENCE:
        return False
    angles = np.arctan2(dirs[moving, 1], dirs[moving, 0])
    field = sample_nearest(reference.tangent, cents[moving])
    to_field = axial_spread(axial_difference(angles, field))
    # the flow must also explain the strokes better than one global frame does: parallel
    # strokes next to each other "agree" with any locally smooth field
    return to_field < np.radians(FLOW_SPREAD_DEGREES) and to_field < axial_spread(angles)


def orientation_field(exemplar: Sequence[Stroke], reference: Reference,
                      follow_flow: bool):
    """What :func:`core.synthesize` gets as ``orientation``.

    Following the flow: the edge tangent map.  Otherwise one global frame, turned to the
    exemplar's mean direction, so that an orientation brush that bends this frame turns
    strokes towards the drag (their angle to the frame is then about zero).
    """
    if follow_flow:
        return reference.tangent
    _, dirs = stroke_summaries(exemplar)
    moving = np.hypot(dirs[:, 0], dirs[:, 1]) > 1e-6
    if not moving.any():
        return 0.0
    return axial_mean(np.arctan2(dirs[moving, 1], dirs[moving, 0]))


def nearest_spacings(exemplar: Sequence[Stroke]) -> np.ndarray:
    """(K,) distance from each exemplar centroid to its nearest other, pixels."""
    cents, _ = stroke_summaries(exemplar)
    d, _ = cKDTree(cents).query(cents, k=2)
    return d[:, 1]


def infer_density(exemplar: Sequence[Stroke], reference: Reference) -> tuple[float, float,
                                                                            float, float]:
    """Fit spacing = spacing0 + a L + b G over the exemplar (least squares).

    Returns
    -------
    spacing, lightness_coeff, gradient_coeff : floats
        The model when its R^2 reaches :data:`R2_THRESHOLD`, else the typical spacing and
        zero coefficients.  The typical spacing is the median nearest-neighbour distance,
        not the mean: one stroke drawn a little apart (the first in a new spot) doubled a
        small exemplar's mean and halved the density of everything filled after it.
    r2 : float
        The fit's coefficient of determination (0 when there was nothing to fit).
    """
    if len(exemplar) < 2:
        raise ValueError("Density needs at least two exemplar strokes.")
    r = nearest_spacings(exemplar)
    typical = float(np.median(r))
    mean = float(r.mean())
    if len(exemplar) < MIN_FIT_STROKES:
        return typical, 0.0, 0.0, 0.0
    cents, _ = stroke_summaries(exemplar)
    light = sample_nearest(reference.lightness, cents).astype(np.float64)
    grad = sample_nearest(reference.gradient, cents).astype(np.float64)
    design = np.column_stack([light, grad, np.ones_like(light)])
    coef, *_ = np.linalg.lstsq(design, r, rcond=None)
    ss_tot = float(((r - mean) ** 2).sum())
    if ss_tot <= 1e-12 * max(mean, 1.0) ** 2:
        return typical, 0.0, 0.0, 0.0                 # every spacing the same: uniform
    r2 = 1.0 - float(((r - design @ coef) ** 2).sum()) / ss_tot
    if r2 >= R2_THRESHOLD:
        return float(coef[2]), float(coef[0]), float(coef[1]), r2
    return typical, 0.0, 0.0, max(r2, 0.0)


def radius_map(params: FillParams, reference: Reference, *, floor: float | None = None,
               ceiling: float | None = None):
    """The spacing field R for synthesis: a float when uniform, else an (H, W) map.

    The model is clamped to [floor, ceiling] (default: a quarter and four times the
    spacing at the image's median, but never below :data:`core.limits.MIN_SPACING` nor
    above :func:`core.limits.max_spacing`), so extrapolating a fit over an image never
    yields zero or absurd spacings.  A uniform spacing above the largest is refused.
    """
    largest = max_spacing(reference.shape)
    if params.uniform:
        if not params.spacing > 0:
            raise ValueError(f"The spacing must be positive (pixels), got {params.spacing}.")
        if params.spacing > largest:
            raise ValueError(f"The spacing must be at most {largest:g} px on this "
                             f"{reference.shape[1]} x {reference.shape[0]} reference "
                             f"(core.limits.MAX_SPACING_PER_SIDE), got {params.spacing:g}.")
        return float(params.spacing)
    with np.errstate(over="ignore", invalid="ignore"):
        field = (params.spacing + params.lightness_coeff * reference.lightness
                 + params.gradient_coeff * reference.gradient).astype(np.float64)
    typical = float(np.median(field))
    if not np.isfinite(typical) or not typical > 0:
        raise ValueError("These density settings give no positive spacing; raise the "
                         "spacing or change the coefficients.")
    # np.clip with lo > hi returns hi: the floor must win, so the ceiling is raised to it
    lo = max(MIN_SPACING, 0.25 * typical) if floor is None else floor
    hi = 4.0 * typical if ceiling is None else ceiling
    lo = min(lo, largest)
    hi = min(max(hi, lo), largest)
    return np.clip(np.nan_to_num(field, nan=hi, posinf=hi, neginf=lo), lo, hi)
