"""Contextual constraints from the exemplar and the reference: orientation and density.

A little over the house's ~450 lines: the orientation brush's field edit
(:func:`bend_field`) sits with the orientation field it edits and the axial-angle helpers
both use.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np
from scipy import special
from scipy.spatial import cKDTree

from . import analysis
from .limits import MAX_GESTURE_SAMPLES, MIN_SPACING, check_real, max_spacing
from .reference import Reference, sample_nearest
from .stroke import Stroke, stroke_summaries

__all__ = [
    "FillParams",
    "FLOW_SPREAD_DEGREES",
    "R2_THRESHOLD",
    "axial_difference",
    "bend_field",
    "axial_mean",
    "axial_spread",
    "CROSSING_DEGREES",
    "crossing_strokes",
    "infer_orientation",
    "infer_density",
    "choose_density",
    "DensityChoice",
    "FIT_SIGNIFICANCE",
    "RANGE_MARGIN",
    "FLAT_MODEL",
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

FIT_SIGNIFICANCE = 0.01
"""The density fit must beat a constant spacing at this level (F-test)."""

RANGE_MARGIN = 0.25
"""The model's spacing over the region may exceed the exemplar's observed spacings by this
fraction on either side."""

FLAT_MODEL = 0.1
"""A model whose spacing over the region (5th to 95th percentile) varies by less than this
fraction of its median there is a uniform spacing: the median is used, no coefficients."""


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

    References
    ----------
    The paper, "User Interface" > "Interactive Editing" (density editing: spacing,
    lightness and gradient coefficients) and "Our Approach" > "Inference" (their fit).

    Examples
    --------
    >>> params = FillParams(6.0)
    >>> params.uniform, params.with_changes(lightness_coeff=0.05).uniform
    (True, False)
    >>> FillParams(0.01)
    Traceback (most recent call last):
    ...
    ValueError: The spacing must be at least 1 px (core.limits.MIN_SPACING), got 0.01.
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
        """A copy with some of ``spacing``, ``lightness_coeff``, ``gradient_coeff``,
        ``follow_flow`` changed (checked as a new one is)."""
        unknown = set(changes) - {"spacing", "lightness_coeff", "gradient_coeff",
                                  "follow_flow"}
        if unknown:
            raise ValueError(f"Unknown filling properties: {sorted(unknown)}; use spacing, "
                             "lightness_coeff, gradient_coeff or follow_flow.")
        return replace(self, **changes)

    @property
    def uniform(self) -> bool:
        """True when both coefficients are zero: one spacing everywhere."""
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


CROSSING_DEGREES = 30.0
"""A stroke belongs to another layer of hatching than the exemplar's (it crosses it, as in
cross-hatching) when its angle to the fill's orientation frame differs from the exemplar
strokes' by more than this.  The exemplar's own strokes spread 5-15 degrees when drawn by
hand; cross-hatching crosses at 45-90."""


def crossing_strokes(strokes: Sequence[Stroke], exemplar: Sequence[Stroke],
                     orientation) -> np.ndarray:
    """(K,) bool: which of ``strokes`` lie in another layer of hatching than ``exemplar``.

    Directions are compared against the frame the fill uses (``orientation``: radians,
    one angle or an (H, W) field such as the image flow), so a hatch that follows a curved
    form is one layer however it turns.  A stroke is in another layer when its angle to
    the frame differs from the exemplar strokes' mean angle to it by more than
    :data:`CROSSING_DEGREES`, or when one is a dot and the other lines (stippling under
    hatching).  An exemplar whose own strokes spread further than that (a cross-hatch
    drawn by hand) has every stroke in its layer.

    Parameters
    ----------
    strokes, exemplar : sequences of Stroke (reference pixels)
    orientation : float or (H, W) float array, radians

    Returns
    -------
    (K,) bool array
    """
    out = np.zeros(len(strokes), bool)
    if not len(strokes) or not len(exemplar):
        return out
    limit = np.radians(CROSSING_DEGREES)

    def angles_to_frame(cents, dirs):
        moving = np.hypot(dirs[:, 0], dirs[:, 1]) > 1e-6
        frame = sample_nearest(orientation, cents) if np.ndim(orientation) == 2 \
            else np.full(len(cents), float(orientation))
        return moving, axial_difference(np.arctan2(dirs[:, 1], dirs[:, 0]), frame)

    ex_moving, ex_angles = angles_to_frame(*stroke_summaries(exemplar))
    moving, angles = angles_to_frame(*stroke_summaries(strokes))
    if not ex_moving.any():
        return moving                                   # lines over a stippling
    if axial_spread(ex_angles[ex_moving]) > limit:
        return out
    mean = axial_mean(ex_angles[ex_moving])
    return ~moving | (np.abs(axial_difference(angles, mean)) > limit)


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
    if np.median(reference.coherence_at(cents[moving])) < MIN_COHERENCE:
        return False
    angles = np.arctan2(dirs[moving, 1], dirs[moving, 0])
    field = reference.tangent_at(cents[moving])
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


@dataclass(frozen=True)
class DensityChoice:
    """Which spacing model inference chose, and why.

    Attributes
    ----------
    spacing, lightness_coeff, gradient_coeff : float
        What goes into :class:`FillParams` (pixels; pixels per L*; pixels per L*/pixel).
    model : str
        ``"lightness-gradient"`` when the fitted model is used, ``"uniform"`` otherwise.
    reason : str
        One sentence: why that model.
    r2 : float
        The fit's coefficient of determination (0 when nothing was fitted).
    p_value : float
        The F-test's probability of a fit at least this good by chance (1 when not fitted).
    predicted_range : (float, float) or None
        The 5th and 95th percentile of the model's spacing over the region, pixels.
    observed_range : (float, float)
        The smallest and largest nearest-neighbour spacing in the exemplar, pixels.
    """

    spacing: float
    lightness_coeff: float
    gradient_coeff: float
    model: str
    reason: str
    r2: float = 0.0
    p_value: float = 1.0
    predicted_range: tuple[float, float] | None = None
    observed_range: tuple[float, float] = (0.0, 0.0)

    @property
    def uses_model(self) -> bool:
        return self.model == "lightness-gradient"


def choose_density(exemplar: Sequence[Stroke], reference: Reference,
                   region: np.ndarray | None = None) -> DensityChoice:
    """Fit spacing = spacing0 + a L + b G over the exemplar, and use it only if it means
    something.

    The model is used when all of these hold, else the typical spacing (the median
    nearest-neighbour distance: one stroke drawn a little apart doubled a small
    exemplar's mean) with zero coefficients:

    - at least :data:`MIN_FIT_STROKES` strokes and spacings that are not all the same;
    - R^2 of at least :data:`R2_THRESHOLD` *and* an F-test of the fit against the
      constant spacing significant at :data:`FIT_SIGNIFICANCE` for that number of
      strokes.  Twelve strokes of one spacing over a lightness ramp reached R^2 0.55 on
      their jitter alone (p about 0.03); this is what stops that;
    - the fit predicts strokes it was not fitted to: its leave-one-out R^2 (from the
      PRESS residuals) reaches :data:`R2_THRESHOLD` too.  Six strokes of one spacing on a
      disc and one stroke left on the background, 80 px away, gave R^2 1.00 and p 1e-29
      through two points, and filled the disc with 3 strokes instead of 130;
    - over ``region`` (default: the whole reference) the model's spacing, from its 5th to
      its 95th percentile, stays within the exemplar's observed spacings widened by
      :data:`RANGE_MARGIN` on either side.  A fit over strokes drawn in a narrow band of
      lightness otherwise extrapolated across the region, to a few strokes where about a
      hundred belonged, or to no positive spacing at all.

    A model that passes but varies the spacing over the region by less than
    :data:`FLAT_MODEL` of its median there is that median, uniform.

    Parameters
    ----------
    exemplar : sequence of Stroke, at least two
    reference : Reference
    region : (H, W) bool array, optional

    Returns
    -------
    DensityChoice
    """
    if len(exemplar) < 2:
        raise ValueError("Density needs at least two exemplar strokes.")
    r = nearest_spacings(exemplar)
    typical = float(np.median(r))
    observed = (float(r.min()), float(r.max()))

    def uniform(reason, r2=0.0, p=1.0, predicted=None):
        return DensityChoice(typical, 0.0, 0.0, "uniform", reason, r2=r2, p_value=p,
                             predicted_range=predicted, observed_range=observed)

    n = len(exemplar)
    if n < MIN_FIT_STROKES:
        return uniform(f"{n} strokes are too few to fit a spacing model (at least "
                       f"{MIN_FIT_STROKES}).")
    mean = float(r.mean())
    ss_tot = float(((r - mean) ** 2).sum())
    if ss_tot <= 1e-12 * max(mean, 1.0) ** 2:
        return uniform("Every stroke has the same spacing.")
    cents, _ = stroke_summaries(exemplar)
    light = sample_nearest(reference.lightness, cents).astype(np.float64)
    grad = sample_nearest(reference.gradient, cents).astype(np.float64)
    design = np.column_stack([light, grad, np.ones_like(light)])
    coef, *_ = np.linalg.lstsq(design, r, rcond=None)
    ss_res = float(((r - design @ coef) ** 2).sum())
    r2 = max(0.0, 1.0 - ss_res / ss_tot)
    predictors = int(np.linalg.matrix_rank(design)) - 1
    dof = n - predictors - 1
    if predictors < 1 or dof < 1:
        return uniform("Lightness and gradient do not vary under the strokes.", r2)
    f_stat = (r2 / predictors) / max((1.0 - r2) / dof, 1e-12)
    p_value = float(special.fdtrc(predictors, dof, f_stat))
    if r2 < R2_THRESHOLD:
        return uniform(f"The lightness/gradient fit explains too little (R^2 {r2:.2f} < "
                       f"{R2_THRESHOLD}).", r2, p_value)
    if p_value > FIT_SIGNIFICANCE:
        return uniform(f"The fit is not significant for {n} strokes (R^2 {r2:.2f}, "
                       f"p {p_value:.3f} > {FIT_SIGNIFICANCE}).", r2, p_value)
    loo_r2 = _leave_one_out_r2(design, r - design @ coef, ss_tot)
    if not loo_r2 >= R2_THRESHOLD:
        return uniform(f"The fit does not predict strokes left out of it (leave-one-out "
                       f"R^2 {loo_r2:.2f} < {R2_THRESHOLD}): a few strokes decide it.",
                       r2, p_value)
    area = np.ones(reference.shape, bool) if region is None else np.asarray(region, bool)
    if not area.any():
        area = np.ones(reference.shape, bool)
    # the maps are float16: the arithmetic is done in float64
    field = (coef[2] + coef[0] * reference.lightness[area].astype(np.float64)
             + coef[1] * reference.gradient[area].astype(np.float64))
    predicted = (float(np.percentile(field, 5)), float(np.percentile(field, 95)))
    lo, hi = observed[0] / (1 + RANGE_MARGIN), observed[1] * (1 + RANGE_MARGIN)
    if predicted[0] < lo or predicted[1] > hi:
        return uniform(f"The model would extrapolate: it predicts {predicted[0]:.1f}-"
                       f"{predicted[1]:.1f} px over the region, the strokes show "
                       f"{observed[0]:.1f}-{observed[1]:.1f} px.", r2, p_value, predicted)
    middle = float(np.median(field))
    if predicted[1] - predicted[0] < FLAT_MODEL * middle:
        return DensityChoice(middle, 0.0, 0.0, "uniform",
                             f"The fitted model hardly varies over the region "
                             f"({predicted[0]:.1f}-{predicted[1]:.1f} px): its "
                             f"{middle:.1f} px is used, uniform.", r2=r2, p_value=p_value,
                             predicted_range=predicted, observed_range=observed)
    return DensityChoice(float(coef[2]), float(coef[0]), float(coef[1]),
                         "lightness-gradient",
                         f"Spacing follows lightness/gradient (R^2 {r2:.2f}, p "
                         f"{p_value:.2g}) within the strokes' range.", r2=r2,
                         p_value=p_value, predicted_range=predicted, observed_range=observed)


def _leave_one_out_r2(design: np.ndarray, residuals: np.ndarray, ss_tot: float) -> float:
    """R^2 of a least-squares fit predicting each point from the others (PRESS).

    ``design`` is (N, P), ``residuals`` (N,) the full fit's; ``ss_tot`` the spacings' sum
    of squares about their mean.  A point the fit passes through alone (leverage 1) makes
    it -inf.
    """
    leverage = np.einsum("ij,ji->i", design, np.linalg.pinv(design))
    free = 1.0 - leverage
    if np.any(free < 1e-9):
        return float("-inf")
    press = float(((residuals / free) ** 2).sum())
    return 1.0 - press / ss_tot


def infer_density(exemplar: Sequence[Stroke], reference: Reference,
                  region: np.ndarray | None = None) -> tuple[float, float, float, float]:
    """:func:`choose_density` as (spacing, lightness_coeff, gradient_coeff, r2)."""
    c = choose_density(exemplar, reference, region)
    return c.spacing, c.lightness_coeff, c.gradient_coeff, c.r2


def radius_map(params: FillParams, reference: Reference, *, floor: float | None = None,
               ceiling: float | None = None, region: np.ndarray | None = None):
    """The spacing field R for synthesis: a float when uniform, else an (H, W) map.

    The model is clamped to [floor, ceiling] (default: a quarter and four times its median
    spacing over ``region``, an (H, W) bool mask, or over the image without one or when it
    is empty; never below :data:`core.limits.MIN_SPACING` nor above
    :func:`core.limits.max_spacing`), so extrapolating a fit over an image never yields
    zero or absurd spacings.  The median is the region's because that is where the model
    was checked (:func:`choose_density`): a model fitted on a small shape lighter than the
    rest of the image was clamped to spacings four times those it gave in the shape.  A
    uniform spacing above the largest is refused.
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
    field = np.empty(reference.shape, np.float64)
    lightness, gradient = reference.lightness, reference.gradient
    # in strips of rows, so only the field is full size (whole-image temporaries made the
    # peak three fields, 400 MB at the add-on's largest reference); the maps are float16:
    # cast before the arithmetic, not after
    rows = max(1, analysis.STRIP_PIXELS // max(1, reference.shape[1]))
    with np.errstate(over="ignore", invalid="ignore"):
        for top in range(0, reference.shape[0], rows):
            part = field[top:top + rows]
            np.multiply(lightness[top:top + rows], params.lightness_coeff, out=part,
                        dtype=np.float64)
            part += params.spacing
            part += gradient[top:top + rows].astype(np.float64) * params.gradient_coeff
    area = None
    if region is not None:
        area = np.asarray(region, bool)
        if area.shape != tuple(reference.shape):
            raise ValueError(f"The region is {area.shape} but the reference is "
                             f"{tuple(reference.shape)}; they must match.")
    typical = float(np.median(field[area] if area is not None and area.any() else field))
    if not np.isfinite(typical) or not typical > 0:
        raise ValueError("These density settings give no positive spacing; raise the "
                         "spacing or change the coefficients.")
    # np.clip with lo > hi returns hi: the floor must win, so the ceiling is raised to it
    lo = max(MIN_SPACING, 0.25 * typical) if floor is None else floor
    hi = 4.0 * typical if ceiling is None else ceiling
    lo = min(lo, largest)
    hi = min(max(hi, lo), largest)
    np.nan_to_num(field, copy=False, nan=hi, posinf=hi, neginf=lo)
    return np.clip(field, lo, hi, out=field)


def bend_field(orientation, polyline: np.ndarray, radius: float, shape: tuple[int, int]
               ) -> tuple[np.ndarray, np.ndarray]:
    """Turn an orientation frame towards the direction of a drag, fading with distance.

    Every pixel within ``radius`` of the drag turns towards the direction of the drag's
    nearest segment by ``1 - distance / radius`` of the (axial) angle between them: fully
    on the line, not at all at the radius.  The paper's gesture brush turns the flow field
    and the strokes it touches but gives no falloff; a linear one is what a soft brush
    does.

    Parameters
    ----------
    orientation : float or (H, W) float array
        The frame before the drag, radians (a scalar is a constant frame).
    polyline : (N, 2) float array
        The drag, pixels (x right, y down), N >= 2.
    radius : float
        The brush radius, pixels, > 0.
    shape : (H, W)
        The reference's size, pixels.

    Returns
    -------
    field : (H, W) float64 array
        The bent frame, radians.
    samples : (M, 2) float64 array
        The drag sampled densely (at most ``MAX_GESTURE_SAMPLES`` points) over the part
        within ``radius`` of the canvas, pixels: what "near the drag" is measured against.

    Raises
    ------
    ValueError
        If the drag does not move or lies wholly off the canvas.

    References
    ----------
    The paper, "User Interface" > "Interactive Editing" (orientation editing).

    Examples
    --------
    >>> field, samples = bend_field(0.0, np.array([[0.0, 5.0], [10.0, 15.0]]), 3.0, (20, 20))
    >>> round(float(np.degrees(field[10, 5])))  # on the line: nearly the drag's 45 degrees
    45
    >>> float(field[0, 19])  # far from it: unchanged
    0.0
    """
    line = np.asarray(polyline, dtype=np.float64)
    seg = np.diff(line, axis=0)
    keep = np.hypot(seg[:, 0], seg[:, 1]) > 1e-9
    if not keep.any():
        raise ValueError("The gesture does not move: drag across the canvas.")
    h, w = shape
    # only the part of the drag within the brush radius of the canvas can turn anything:
    # clip every segment to that box first, so the samples are bounded by the canvas
    # and not by the drag's length
    starts, ends = _clip_segments(line[:-1][keep], line[1:][keep],
                                  (-radius, -radius), (w + radius, h + radius))
    if len(starts) == 0:
        raise ValueError("The gesture is off the reference; drag over the image.")
    field = (np.full((h, w), float(orientation)) if np.ndim(orientation) == 0
             else np.array(orientation, np.float64))
    # sample the drag densely; each sample carries the direction of its segment
    lengths = np.hypot(*(ends - starts).T)
    step = max(radius / 8, 0.5, float(lengths.sum()) / MAX_GESTURE_SAMPLES)
    counts = np.maximum(2, np.ceil(lengths / step).astype(np.int64) + 1)
    owner = np.repeat(np.arange(len(starts)), counts)
    first = np.cumsum(counts) - counts
    t = ((np.arange(len(owner)) - first[owner]) / (counts[owner] - 1))[:, None]
    samples = starts[owner] + t * (ends - starts)[owner]
    dirs = np.arctan2(ends[:, 1] - starts[:, 1], ends[:, 0] - starts[:, 0])[owner]
    # clipped as floats before the cast: a huge radius must not wrap around in int
    x0, y0 = np.clip(np.floor(samples.min(axis=0) - radius), 0, [w, h]).astype(int)
    x1, y1 = np.clip(np.ceil(samples.max(axis=0) + radius) + 1, 0, [w, h]).astype(int)
    if x0 >= x1 or y0 >= y1:
        raise ValueError("The gesture is off the reference; drag over the image.")
    yy, xx = np.mgrid[y0:y1, x0:x1]
    pix = np.column_stack([xx.ravel() + 0.5, yy.ravel() + 0.5])
    dist, idx = cKDTree(samples).query(pix, k=1)
    weight = np.clip(1.0 - dist / radius, 0.0, 1.0).reshape(yy.shape)
    target = dirs[idx].reshape(yy.shape)
    patch = field[y0:y1, x0:x1]
    field[y0:y1, x0:x1] = patch + weight * axial_difference(target, patch)
    return field, samples


def _clip_segments(starts: np.ndarray, ends: np.ndarray, lo, hi
                   ) -> tuple[np.ndarray, np.ndarray]:
    """The parts of segments inside the box [lo, hi] (Liang-Barsky), dropping the rest.

    Parameters
    ----------
    starts, ends : (S, 2) float arrays, pixels
    lo, hi : (2,) box corners, pixels

    Returns
    -------
    starts, ends : (S', 2) float arrays, the clipped segments that meet the box
    """
    d = ends - starts
    t0 = np.zeros(len(d))
    t1 = np.ones(len(d))
    ok = np.ones(len(d), bool)
    for axis in (0, 1):
        p = d[:, axis]
        for bound, sign in ((lo[axis], -1.0), (hi[axis], 1.0)):
            # inside where sign * (start + t p) <= sign * bound
            num = sign * (bound - starts[:, axis])
            den = sign * p
            parallel = den == 0
            ok &= ~(parallel & (num < 0))
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                t = num / den
            entering = den < 0
            leaving = den > 0
            t0 = np.where(entering, np.maximum(t0, t), t0)
            t1 = np.where(leaving, np.minimum(t1, t), t1)
    ok &= t0 <= t1
    return starts[ok] + t0[ok, None] * d[ok], starts[ok] + t1[ok, None] * d[ok]
