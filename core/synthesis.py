"""Stroke synthesis: fill a region with strokes in the style of an exemplar.

The solver follows the paper's "Stroke Synthesis" section, an extension of discrete element
textures (Ma et al. 2011) with a reference image:

1. *Initialise* (:func:`core.synthesis_steps.initialise`).  Remove from the region the area already covered by
   existing strokes, Poisson-disk sample centroids with the spatially varying spacing, and
   copy at each the exemplar stroke whose image feature (mean Lab of an R x R patch) is
   closest.
2. *Iterate* m times (:func:`core.synthesis_steps.em_step`), with w = (i / m)^2 at iteration i:
   - search: for every output stroke find the exemplar stroke whose neighbourhood matches
     best: quadrant neighbourhoods (n = 4 exemplar, n = 1 output) within 2R in the frame
     rotated by the orientation field, neighbour offsets matched one to one, plus mu times
     the squared image-feature difference;
   - assign: each matched neighbour pair predicts where the two strokes should sit relative
     to each other; each output moves to the mean of its predictions blended with the
     1/R-weighted centroid of its Voronoi cell: (1 - w) * prediction + w * centroid.
3. *Rebuild* each output from the exemplar stroke it matched
   (:func:`core.stroke.rebuild_strokes`): rotated from the exemplar's local frame into the
   output's, moved to the output centroid, every per-point attribute kept.

This module holds the entry points, what they return and the driver that runs the steps
in that order; the steps themselves, and the constants where the paper is silent, each
with its reason, are in :mod:`core.synthesis_steps`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Sequence

import cv2
import numpy as np

from .anisotropy import (MIN_STRETCH, RAMP_END, Stretch, fill_stretch, separated_in_line,
                         stroke_axes, stroke_lengths, stroke_stretch)
from . import synthesis_steps as _steps
from .reference import Reference
from .spatial import mask_box
from .stroke import Stroke, rebuild_strokes
from .synthesis_steps import (BOX_FEATURES, IMAGE_WEIGHT,
                              INITIAL_COPY_TOLERANCE, NEIGHBOUR_REACH, POISSON_FACTOR, Solver,
                              correction_raster, em_step,
                              estimated_strokes, exemplar_model, fixed_strokes, free_area,
                              initialise, sample_field, second_core, solving_order, _rotate)
from .synthesis_inputs import ExemplarContext, StartingStrokes, checked_inputs
from .worker import check_cancelled

__all__ = ["synthesize", "synthesize_detailed", "SynthesisResult", "IMAGE_WEIGHT",
           "StartingStrokes", "ExemplarContext", "estimated_strokes", "POISSON_FACTOR",
           "NEIGHBOUR_REACH", "INITIAL_COPY_TOLERANCE"]


@dataclass
class SynthesisResult:
    """What :func:`synthesize_detailed` returns.

    Attributes
    ----------
    strokes : list of M Stroke
        The synthesised strokes: the starting strokes first, if any, then the sampled ones.
    source : (M,) int array
        Index into the exemplar of the stroke each output copies.
    centroids : (M, 2) float array, pixels
        Where each output stroke's centroid ended, in the order of ``strokes``.
    rotation : (M,) float array, radians
        Rotation applied to the copied exemplar stroke.
    energy : list of dict
        Per iteration: ``neighbourhood`` (summed matching cost), ``image`` (summed squared
        feature difference), ``correction`` (summed squared distance to the cell centroid,
        in units of R**2) and ``w``.
    timings : dict of str to float, seconds
        ``placement`` (Poisson sampling plus the initial copy), ``neighbourhoods``,
        ``matching``, ``correction``, ``update``, ``rebuild`` and ``total``.
    free_region : (H, W) bool array or None
        The region without the area existing strokes cover (where strokes were placed).
    limited_from : float or None
        With ``over_limit="nearest"``, the estimated strokes of the whole free area when
        it was cut to the stroke limit; None otherwise.
    cut_off : (H, W) bool array or None
        The free pixels left out by that cut (None when nothing was cut).
    stretch : Stretch
        The metric the fill was spaced in: ``stretch.factor`` times R along the strokes'
        axis (:mod:`core.anisotropy`); a factor of 1 spaces them alike in every direction.
        Of a fill made in sectors, the metric of the exemplar's sector.
    sectors : list of Stretch
        A fill whose strokes turn with the orientation field too far for one metric is
        made in sectors of the field's angle, one after the other (:data:`SECTORS`): the
        metric of each, in the order filled.  Empty for a fill made whole.
    """

    strokes: list[Stroke]
    source: np.ndarray
    centroids: np.ndarray
    rotation: np.ndarray
    energy: list[dict] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    free_region: np.ndarray | None = None
    limited_from: float | None = None
    cut_off: np.ndarray | None = None
    stretch: Stretch = field(default_factory=Stretch)
    sectors: list[Stretch] = field(default_factory=list)


SECTORS = 6
"""A fill whose strokes follow an orientation field that turns across the region (round a
ball) has no one axis to be stretched along: the coherence of the strokes' axes over the
whole region is near 0, so one metric would space them alike every way and long strokes
overlap end to end (993 strokes round a ball, all touching).  Such a fill is made in this
many sectors of the field's angle (30 degrees each; within one, the coherence of angles
spread evenly is 0.95 and the stretch keeps 91% of its own), each spaced in its own
metric with the sectors filled before it as existing strokes."""

SECTOR_JITTER = 0.5
"""How far each sector's edges are moved, at most, in sector widths, by a noise of
:data:`SECTOR_GRAIN` spacings' grain.  Each sector's fill ends at its edge with every
row ending at one place, so unmoved edges showed as lanes where the rows' ends meet (six
spokes round a ball hatched with arcs).  Measured on a disk round a circular flow, arcs
2.5 spacings long, four seeds: unmoved, 10% of the strokes touching another and the
median nearest neighbour 1.10 spacings; moved by 0.5 at a grain of 3, no spoke shows,
12% and 1.16; by 1.0 at a grain of 1, 13% and 1.34 (the ragged sectors hold fewer
rows)."""

SECTOR_GRAIN = 3.0
"""The grain of the noise moving the sectors' edges, in spacings (see
:data:`SECTOR_JITTER`)."""

SECTOR_GAIN = 1.5
"""The sectors are used when their area-weighted stretch, less 1, is at least this many
times the whole region's: a gently turning field (its coherence 0.9 keeps 81% of the
stretch) is filled whole, with no seams between sectors."""


def synthesize(exemplar: Sequence[Stroke], reference: Reference, region: np.ndarray, *,
               orientation=None, radius, existing: Sequence[Stroke] = (),
               iterations: int = 15, seed: int = 0, image_weight: float = IMAGE_WEIGHT,
               use_correction: bool = True, use_image: bool = True,
               axial: bool = False, stretch_along: bool = True) -> list[Stroke]:
    """Fill ``region`` with strokes in the style of ``exemplar`` over ``reference``.

    The solver of [1]_, which extends the discrete element textures of [2]_ with a
    reference image: see this module's docstring for its steps.

    Parameters
    ----------
    exemplar : sequence of Stroke
        The repeated strokes to imitate, in reference pixels.  At least one, at most
        :data:`core.limits.MAX_EXEMPLAR_STROKES`.
    reference : Reference
        The reference image (H x W pixels) whose mean Lab colour under each stroke is the
        image feature.
    region : (H, W) bool array
        Where output centroids may go; the reference's shape.
    orientation : None, float or (H, W) float array, radians
        Orientation field O: None is one global frame (angle 0), a float a global frame at
        that angle, a map a local frame per pixel (e.g. the edge tangent field).  Angles run
        from +x towards +y (image y points down).
    radius : float or (H, W) float array, pixels
        Spacing R: the distance from a stroke to its nearest neighbour.  Positive.
    existing : sequence of Stroke
        Strokes already on the layer (usually including the exemplar).  Their area is taken
        out of the region before sampling and they act as fixed neighbours; they never move
        and are not returned.
    iterations : int
        m, the number of EM iterations (the paper shows 15); 0 returns the initial copies.
    seed : int
        Seed of the random generator (Poisson-disk darts, initial copies); zero or more.
        Same seed and inputs, same output.
    image_weight : float
        mu, weight of the squared Lab feature difference (in units of delta E 10) against
        the neighbourhood term (0.1 in the paper); zero or more.
    use_correction, use_image : bool
        Switch off the correction term or the image term (both initial copy and search), for
        the paper's ablations.
    axial : bool
        The orientation map holds line directions (an angle and the angle + pi are the same
        frame), as an edge tangent field does: frame-to-frame rotations are then wrapped to
        [-pi/2, pi/2) so strokes never flip their drawing direction.
    stretch_along : bool
        Space strokes longer than about half R farther apart along their axis than across
        it (their length and a gap, or the exemplar's own spacing in line), so long
        strokes do not overlap end to end (:mod:`core.anisotropy`).  False spaces every
        fill at R in every direction, as the paper does.

    Returns
    -------
    list of Stroke
        Output strokes; their centroids lie in the region, outside the area existing
        strokes cover, from the initialisation through every iteration (an update that
        would move a stroke there leaves it where it was).  Covered is decided per pixel
        (:func:`core.region.covered_area`), so a centroid keeps at least
        ``core.region.COVERED_FRACTION`` R minus about 2 px (the rasterising of strokes
        and centroids) from every existing polyline.
        Points of a stroke may reach outside the region or the image: strokes are rebuilt
        whole, never clipped.  At most :data:`core.limits.MAX_STROKES` (estimated first).

    Raises
    ------
    ValueError
        With a sentence saying what is wrong, for: no exemplar, a stroke with no points or
        with NaN/infinite coordinates, a region of the wrong shape or with no pixels, a
        radius that is not positive, a bad orientation map; and, before any work, for
        whatever passes :mod:`core.limits`: a spacing under ``MIN_SPACING`` or over
        ``max_spacing``, a fill estimated at more than ``MAX_STROKES`` strokes, more than
        ``MAX_EXEMPLAR_STROKES`` exemplar strokes or ``MAX_ITERATIONS`` iterations, stroke
        points beyond ``REACH_PER_SIDE`` reference sides, a negative seed or image weight.

    See Also
    --------
    synthesize_detailed : the same, with the matches, energies and timings.

    Notes
    -----
    Strokes partly or wholly outside the image are accepted: image features, spacing and
    orientation are read at the nearest pixel on the image border.

    References
    ----------
    .. [1] Y. Chen, K. C. Kwan, L.-Y. Wei and H. Fu, "Autocomplete Repetitive Stroking
       with Image Guidance", UIST 2021: section 4.1, "Stroke Synthesis" (its problem
       statement and its Initialization, Neighborhood term, Correction term and Solver
       paragraphs); the stroke representation in the same section.
    .. [2] C. Ma, L.-Y. Wei and X. Tong, "Discrete Element Textures", ACM Transactions on
       Graphics 30(4), 2011: the EM solver the paper extends.

    Examples
    --------
    Four strokes of a hatch drawn in a disk on a white reference; the fill repeats them at
    their spacing across them, and their length and half a spacing along them (they are
    10.8 px long), every stroke at the exemplar's angle (one global frame):

    >>> import numpy as np
    >>> from core import Reference, Stroke, synthesize
    >>> reference = Reference.from_array(np.full((96, 96, 3), 255, np.uint8))  # white
    >>> yy, xx = np.mgrid[:96, :96]
    >>> region = (xx - 48) ** 2 + (yy - 48) ** 2 < 40 ** 2             # a disk, r = 40 px
    >>> hatch = [Stroke([[28.0 + 8 * k, 30.0], [32.0 + 8 * k, 40.0]]) for k in range(4)]
    >>> strokes = synthesize(hatch, reference, region, radius=8.0, existing=hatch)
    >>> len(strokes) > 25
    True
    >>> all(region[int(y), int(x)] for x, y in (s.centroid for s in strokes))
    True
    >>> {round(float(np.degrees(s.angle)), 1) for s in strokes}
    {68.2}
    """
    return synthesize_detailed(exemplar, reference, region, orientation=orientation,
                               radius=radius, existing=existing, iterations=iterations,
                               seed=seed, image_weight=image_weight,
                               use_correction=use_correction, use_image=use_image,
                               axial=axial, stretch_along=stretch_along).strokes


def synthesize_detailed(exemplar: Sequence[Stroke], reference: Reference, region: np.ndarray,
                        *, orientation=None, radius, existing: Sequence[Stroke] = (),
                        iterations: int = 15, seed: int = 0,
                        image_weight: float = IMAGE_WEIGHT, use_correction: bool = True,
                        use_image: bool = True, axial: bool = False,
                        start: StartingStrokes | None = None,
                        exemplar_context: ExemplarContext | None = None,
                        before_iteration=None, over_limit: str = "refuse",
                        stretch_along: bool = True, _sectors: bool = True,
                        _stretch: Stretch | None = None) -> SynthesisResult:
    """:func:`synthesize`, returning the matches, energies and timings too.

    The function reads as the method of [1]_: check the inputs, summarise the exemplar,
    initialise, run the EM iterations, rebuild the strokes.

    Parameters
    ----------
    exemplar : sequence of Stroke, reference pixels
    reference : Reference, H x W pixels
    region : (H, W) bool array
    orientation : None, float or (H, W) float array, radians
    radius : float or (H, W) float array, pixels
    existing : sequence of Stroke, reference pixels
    iterations : int
    seed : int
    image_weight : float, per (delta E 10) squared
    use_correction : bool
    use_image : bool
    axial : bool
    stretch_along : bool
        These thirteen as in :func:`synthesize`.
    start : StartingStrokes, optional
        Seeds the fill with carried strokes; they are the first outputs, in their order.
    exemplar_context : ExemplarContext, optional
        Reads the exemplar's features, spacing and frames on the frame it was drawn on.
    before_iteration : callable (int) -> None, optional
        Called before EM iteration i (1-based); an exception it raises stops the synthesis
        there (a cooperative cancel).
    over_limit : {"refuse", "nearest"}
        A fill of more than :data:`core.limits.MAX_STROKES` strokes raises ValueError
        (``"refuse"``, the default), or fills only the part of the free area nearest the
        exemplar that stays within it (``"nearest"``: ``free_region`` is that part and
        ``limited_from`` says how many the whole would have taken).

    Returns
    -------
    SynthesisResult

    Raises
    ------
    ValueError
        As :func:`synthesize`, and for starting strokes or an exemplar context that do not
        fit the exemplar.

    References
    ----------
    .. [1] Y. Chen, K. C. Kwan, L.-Y. Wei and H. Fu, "Autocomplete Repetitive Stroking
       with Image Guidance", UIST 2021: section 4.1, "Stroke Synthesis" (its problem
       statement and its Initialization, Neighborhood term, Correction term and Solver
       paragraphs); the stroke representation in the same section.
    .. [2] C. Ma, L.-Y. Wei and X. Tong, "Discrete Element Textures", ACM Transactions on
       Graphics 30(4), 2011: the EM solver the paper extends.

    Examples
    --------
    >>> import numpy as np
    >>> from core import Reference, Stroke, synthesize_detailed
    >>> reference = Reference.from_array(np.full((96, 96, 3), 255, np.uint8))  # white
    >>> yy, xx = np.mgrid[:96, :96]
    >>> region = (xx - 48) ** 2 + (yy - 48) ** 2 < 40 ** 2             # a disk, r = 40 px
    >>> hatch = [Stroke([[28.0 + 8 * k, 30.0], [32.0 + 8 * k, 40.0]]) for k in range(4)]
    >>> result = synthesize_detailed(hatch, reference, region, radius=8.0, existing=hatch)
    >>> result.centroids.shape == (len(result.strokes), 2)
    True
    >>> round(result.stretch.along, 1)                      # px between centres in line
    14.8
    >>> len(result.energy), result.energy[-1]["w"]          # w = (i / m)**2, m = 15
    (15, 1.0)
    >>> result.energy[-1]["correction"] < result.energy[0]["correction"]
    True
    """
    t_start = time.perf_counter()
    timings = dict.fromkeys(("placement", "neighbourhoods", "matching", "correction",
                             "update", "rebuild"), 0.0)
    if over_limit == "nearest" and exemplar_context is not None:
        raise ValueError("over_limit='nearest' cuts the fill round the exemplar's strokes, "
                         "which an exemplar_context places on another frame; use "
                         "over_limit='refuse' there.")
    job = checked_inputs(exemplar, reference, region, orientation, radius, existing,
                          iterations, seed, image_weight, use_image, start, exemplar_context)
    model = exemplar_model(job.exemplar, *job.exemplar_fields)
    if _stretch is not None:
        stretch = _stretch
    else:
        stretch = fill_stretch(job.exemplar, model.centroids, model.directions, model.frames,
                               model.spacing, job.ofield, job.region) if stretch_along \
            else Stretch()
    if _sectors and stretch_along and start is None and np.ndim(job.ofield) > 0:
        sectors = _flow_sectors(job, model, stretch, seed)
        if sectors is not None:
            return _synthesize_in_sectors(
                sectors, exemplar, reference, orientation=orientation, radius=radius,
                existing=existing, iterations=iterations, seed=seed,
                image_weight=image_weight, use_correction=use_correction,
                use_image=use_image, axial=axial, exemplar_context=exemplar_context,
                before_iteration=before_iteration, t_start=t_start)
    if not stretch.identity:
        model = model.in_metric(stretch)
    fixed = fixed_strokes(job.existing, job.existing_extents, job.region, job.rfield,
                          stretch)

    t0 = time.perf_counter()
    free, cut_off, cut_from = free_area(job, fixed, over_limit=over_limit, stretch=stretch)
    # the correction term's raster depends on the region alone: the second core builds it
    # while this thread places the strokes.  Of a region cut to the stroke limit, the part
    # kept: the outermost strokes' cells would otherwise reach over the part left out and
    # pull them to the cut's edge (measured: 2.5 times the density in its outer 3 px)
    filled = job.region if cut_off is None else job.region & ~cut_off
    raster = second_core().submit(correction_raster, filled, job.rfield, stretch) \
        if use_correction else None
    # and so does the box-filtered Lab map a large fill at one spacing reads, in the rows
    # the strokes can reach (they stay in the free area)
    box_map = second_core().submit(reference.box_mean_lab, int(round(float(job.rfield))),
                                   _row_span(free)) \
        if np.ndim(job.rfield) == 0 \
        and estimated_strokes(free, job.rfield, stretch) > BOX_FEATURES \
        else None
    pos, source, feature_at = initialise(job, model, fixed, free, reference, box_map,
                                         stretch)
    timings["placement"] += time.perf_counter() - t0
    if len(pos) == 0:
        timings["total"] = time.perf_counter() - t_start
        return SynthesisResult([], np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros(0),
                               [], timings, free, cut_from, cut_off, stretch)

    solver = Solver(model, fixed, feature_at, job.rfield, job.ofield, free,
                     None if raster is None else raster.result(), job.mu, axial,
                     job.start_centroids, job.anchor, stretch)
    # a large fill is solved in bands across it (neighbours near each other in memory)
    order = solving_order(pos, len(job.start_centroids), job.rfield, stretch)
    if order is not None:
        pos, source = pos[order], source[order]
    energy = []
    for it in range(1, job.iterations + 1):
        check_cancelled()
        if before_iteration is not None:
            before_iteration(it)
        w = (it / job.iterations) ** 2 if use_correction else 0.0
        pos, source, record = em_step(solver, pos, source, w, timings)
        energy.append(record)

    t0 = time.perf_counter()
    if not stretch.identity:
        # strokes the relaxed fill left in line and closer than their lengths
        ex_axes = stroke_axes(job.exemplar, model.directions)
        turned = _rotate(ex_axes[source], solver.turn(sample_field(job.ofield, pos), source))
        pos = separated_in_line(pos, turned, stroke_lengths(job.exemplar, ex_axes)[source],
                                sample_field(job.rfield, pos), free, stretch)
    timings["update"] += time.perf_counter() - t0
    t0 = time.perf_counter()
    if order is not None:                       # back in the darts' order
        pos[order], source[order] = pos.copy(), source.copy()
    source[:len(job.start_sources)] = job.start_sources     # a carried stroke keeps its shape
    rotation = solver.turn(sample_field(job.ofield, pos), source)
    strokes = rebuild_strokes(job.exemplar, source, rotation, pos)
    timings["rebuild"] = time.perf_counter() - t0
    timings["total"] = time.perf_counter() - t_start
    return SynthesisResult(strokes, source, pos, rotation, energy, timings, free, cut_from,
                           cut_off, stretch)


def _flow_sectors(job, model, stretch: Stretch, seed: int) -> list | None:
    """The region's sectors of the orientation field's angle (:data:`SECTORS`), the
    exemplar's first and the others in order of their angle from it, when filling them
    one by one stretches the fill at least :data:`SECTOR_GAIN` times more than filling it
    whole; else None.  Also None when the whole fill would pass the stroke limit (the
    sectors' fills are each checked, but the cut to it is made whole).

    Returns
    -------
    list of (box, part, stretch): ``box`` the region's (rows, cols) slices, ``part`` the
    sector's pixels in it, with its edges jittered (:data:`SECTOR_JITTER`), and its
    metric, found on the sector's own angles.
    """
    own = stroke_stretch(job.exemplar, model.centroids, model.directions, model.spacing)[0]
    if own <= MIN_STRETCH:
        return None
    # the whole fill, less stretched, holds more strokes than the sectors together
    if estimated_strokes(job.region, job.rfield, stretch) > _steps.MAX_STROKES:
        return None
    box = mask_box(job.region)
    region = job.region[box]
    field = np.asarray(job.ofield[box], np.float32)
    width = np.float32(np.pi / SECTORS)
    sector = np.minimum(np.floor(np.mod(field, np.float32(np.pi)) / width),
                        SECTORS - 1).astype(np.int8)
    masks, gains, areas = [], [], []
    for k in range(SECTORS):
        part = region & (sector == k)
        area = float(np.count_nonzero(part))
        if not area:
            continue
        local = fill_stretch(job.exemplar, model.centroids, model.directions, model.frames,
                             model.spacing, job.ofield[box], part)
        masks.append((k, local))
        gains.append(local.factor - 1.0)
        areas.append(area)
    if len(masks) < 2:
        return None
    gain = float(np.average(gains, weights=areas))
    # strokes whose axes keep to no one angle of the field gain nothing from sectors
    if gain < max(SECTOR_GAIN * (stretch.factor - 1.0), RAMP_END - 1.0):
        return None
    # each sector's fill ends at its edge, every row at one place: a lane along every
    # edge where the strokes' ends meet (spokes round a ball).  Edges moved by a noise
    # of about a spacing's grain end the rows at different places; the metrics stay
    # those of the clean sectors (found on the jittered ones, their angles spread more
    # and the stretch fell 3.1 -> 2.8)
    h, w = field.shape
    grain = SECTOR_GRAIN * max(float(np.median(model.spacing)), 1.0)
    coarse = np.random.default_rng(seed).uniform(
        -1.0, 1.0, (int(np.ceil(h / grain)) + 1, int(np.ceil(w / grain)) + 1))
    field += cv2.resize(coarse.astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR) \
        * np.float32(SECTOR_JITTER * np.pi / SECTORS)
    jittered = np.minimum(np.floor(np.mod(field, np.float32(np.pi)) / width),
                          SECTORS - 1).astype(np.int8)
    del field
    # the exemplar's own sector first: the fills after it keep off what it holds
    cols = np.clip(model.centroids[:, 0].astype(np.int64) - box[1].start, 0, w - 1)
    rows = np.clip(model.centroids[:, 1].astype(np.int64) - box[0].start, 0, h - 1)
    home = int(np.bincount(sector[rows, cols], minlength=SECTORS).argmax())
    turn = [min((k - home) % SECTORS, (home - k) % SECTORS) for k, _ in masks]
    ordered = [m for _, m in sorted(zip(turn, masks), key=lambda t: t[0])]
    return [(box, region & (jittered == k), local) for k, local in ordered]


def _synthesize_in_sectors(sectors: list, exemplar, reference, *, existing, seed: int,
                           iterations: int, t_start: float, **kwargs) -> SynthesisResult:
    """:func:`synthesize_detailed` of each sector in turn (:func:`_flow_sectors`), the
    sectors filled before it as existing strokes; the results joined, in the sectors'
    order."""
    parts: list[SynthesisResult] = []
    placed: list[Stroke] = []
    free = np.zeros(reference.shape, bool)
    for k, (box, part, local) in enumerate(sectors):
        if not part.any():
            continue
        region = np.zeros(reference.shape, bool)
        region[box] = part
        res = synthesize_detailed(exemplar, reference, region,
                                  existing=list(existing) + placed, iterations=iterations,
                                  seed=seed + k, stretch_along=True, _sectors=False,
                                  _stretch=local, **kwargs)
        parts.append(res)
        placed.extend(res.strokes)
        if res.free_region is not None:
            free |= res.free_region
    timings = {key: sum(r.timings.get(key, 0.0) for r in parts)
               for key in parts[0].timings}
    longest = max(parts, key=lambda r: len(r.energy)).energy
    energy = [{key: (rec[key] if key == "w" else
                     float(sum(r.energy[i][key] for r in parts if len(r.energy) > i)))
               for key in rec} for i, rec in enumerate(longest)]
    timings["total"] = time.perf_counter() - t_start
    return SynthesisResult(placed, np.concatenate([r.source for r in parts]),
                           np.concatenate([r.centroids for r in parts]).reshape(-1, 2),
                           np.concatenate([r.rotation for r in parts]), energy, timings,
                           free, None, None, parts[0].stretch, [r.stretch for r in parts])


def _row_span(mask: np.ndarray) -> tuple[float, float]:
    """(top, bottom) pixels: the rows a non-empty mask's pixels lie in."""
    rows, _ = mask_box(mask)
    return float(rows.start), float(rows.stop)
