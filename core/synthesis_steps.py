"""The steps of stroke synthesis, in the order :func:`core.synthesis.synthesize_detailed`
runs them once :mod:`core.synthesis_inputs` has checked the request: model the exemplar,
take in the strokes already there, initialise the outputs, then the EM iterations (search,
assign) with the correction term's raster, and the helpers they share.  The constants are the choices where the paper is
silent, each with its reason.

The module is over the house's ~450 lines because the EM step, the two searches it runs
(on one or two cores) and the initialisation they start from share one exemplar model
and one set of constants; the public entry points and their docstrings are in
:mod:`core.synthesis`.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np

from .anisotropy import Stretch
from .matching import best_matches, pack_exemplar
from .neighbourhood import nearest_in_quadrants, neighbour_offsets, quadrant_neighbours
from .limits import MAX_STROKES, MAX_VORONOI_GRID_PIXELS, MIN_SPACING, max_spacing
from .poisson import PACKING, expected_samples, poisson_disk
from .reference import Reference, sample_nearest
from .region import covered_area
from .spatial import (mask_box, pairs_within_reach, shared_pairs_within_reach,
                      spatial_order)
from .stroke import Stroke, stroke_summaries
from .voronoi import VoronoiRaster, metric_bounds
from .worker import DaemonWorker

if TYPE_CHECKING:
    from .synthesis_inputs import Inputs

__all__ = ["IMAGE_WEIGHT", "POISSON_FACTOR",
           "INITIAL_COPY_TOLERANCE", "NEIGHBOUR_REACH", "VORONOI_STEPS_PER_SPACING",
           "BOX_FEATURES", "VORONOI_REGION_CELLS",
           "estimated_strokes", "exemplar_model",
           "fixed_strokes", "free_area", "nearest_within_limit", "initialise",
           "correction_raster", "Solver", "em_step",
           "second_core", "sample_field", "SOLVE_IN_BANDS_STROKES", "SHARED_PAIRS_SHARE",
           "SHARED_MATCHING_STROKES", "solving_order"]

IMAGE_WEIGHT = 0.1
"""mu, the weight of the image term against the neighbourhood term (the paper's value)."""


POISSON_FACTOR = 0.86
"""Poisson-disk distance as a fraction of the spacing R.

R is the distance from a stroke to its nearest neighbour in the exemplar, so the output
should show the same median nearest-neighbour distance.  Dart throwing at distance d leaves
about 0.58 / d**2 samples per pixel (``core.poisson``), and the solver then relaxes them (the
neighbourhood term lines them up, the correction term evens them out) to a median
nearest-neighbour distance of about 1.16 d.  Sampling at R itself would leave the fill
about 16% sparser than the exemplar; 0.86 R matches it within 3% on hatching and
stippling (``tests/test_synthesis.py`` holds it to 7%).
"""


INITIAL_COPY_TOLERANCE = 0.25
"""Exemplar strokes within this squared feature distance (delta E of 5) of the best one are
equally good initial copies; one is drawn at random so a uniform area does not start as
copies of a single stroke."""


NEIGHBOUR_REACH = 2.0
"""Neighbourhood radius in units of the local spacing R (the paper's 2R)."""


VORONOI_STEPS_PER_SPACING = 6.0
"""Grid pixels per spacing R on the raster that computes the correction term.

The coarsest grid that relaxes a fill as well as a per-pixel tessellation would (the same
spacing and spread within noise); a coarser one leaves the fill visibly sparser and less
even.  docs/design.md gives the figures."""


BOX_FEATURES = 200
"""From this many strokes on, a fill at one spacing reads its image features from a
box-filtered Lab map of the whole reference, made once per spacing, rather than from four
corners of the integral image per stroke."""


SOLVE_IN_BANDS_STROKES = 20_000
"""From this many strokes on, the solver holds the sampled strokes in bands across the
fill (:func:`solving_order`) rather than in the darts' random order, and puts them back
before the rebuild.  Every iteration gathers each stroke's neighbours by index; with
neighbours near each other in memory those gathers stay in the cache: at 100,000 strokes
the iterations' neighbourhoods, matching and update took about 0.6-0.75 of their time.
Below it the arrays fit the cache anyway.  The order changes nothing but the rounding of
sums taken in index order (the neighbours' predictions of a stroke): positions move by
1e-12 px, the matches not at all."""


SHARED_PAIRS_SHARE = 0.3
"""Fraction of the strokes whose neighbourhood pairs the calling thread makes itself when
the strokes are held in bands (:data:`SOLVE_IN_BANDS_STROKES`), while the second core
makes the rest's: the image term and this share take about as long as the rest, so the
search starts when both are done rather than after all the pairs (at 100,000 strokes the
pairs took about 38 ms of the second core, the image term 14 ms here)."""


SHARED_MATCHING_STROKES = 20_000
"""From this many strokes on, the second core joins each iteration's matching
(:func:`core.matching.best_matches`' helper) between labelling the correction term's
cells and summing them: it searches blocks of outputs from the last back while the
calling thread searches from the first, and the sums, needed only after the
predictions, come last.  At 100,000 strokes the cells took about 100 ms of the second
core, half of it the labels, and the matching 65-110 ms of this thread."""


HELPER_LEAVES_BLOCKS = 8
"""Blocks of the matching the second core leaves to the calling thread, so that it sums
the correction term's cells (about 40 ms at 100,000 strokes) while this thread finishes
those (about 1-2 ms each) and predicts the moves (about 25 ms), rather than after."""


VORONOI_REGION_CELLS = 3e6
"""Most grid pixels of the region on that raster; past it the step grows.  At 3 million a
fill within core.limits.MAX_STROKES keeps R / 6; 100,000 strokes get R / 4.8."""


def estimated_strokes(region: np.ndarray, radius, stretch: Stretch | None = None) -> float:
    """About how many strokes a synthesis of ``region`` at spacing ``radius`` makes.

    Poisson-disk sampling at :data:`POISSON_FACTOR` R places them (``core.poisson``); the
    relaxation moves strokes but neither adds nor removes any.  Measured: 50,109 strokes for
    an estimate of 51,400 on a 256 x 256 region at R = 1 px.

    Parameters
    ----------
    region : (H, W) bool array, where strokes go (covered area already removed)
    radius : float or (H, W) float array, pixels
    stretch : Stretch, optional
        The fill's spacing along its strokes (:mod:`core.anisotropy`); None for none.
    """
    if stretch is None or stretch.identity:
        return expected_samples(region, POISSON_FACTOR * (radius if np.ndim(radius)
                                                          else float(radius)))
    return expected_samples(region, POISSON_FACTOR * (radius if np.ndim(radius)
                                                      else float(radius)),
                            stretch.area_scale(), stretch.matrix)


def _refuse_costly(fill: np.ndarray, rfield, stretch: Stretch | None = None) -> None:
    """A ValueError with the number when the fill would make more than MAX_STROKES."""
    count = estimated_strokes(fill, rfield, stretch)
    if count <= MAX_STROKES:
        return
    if stretch is None or (stretch.identity and not stretch.along) or np.ndim(rfield):
        area = float(np.count_nonzero(fill)) * (1.0 if stretch is None
                                                else stretch.area_scale())
        # the uniform spacing that makes MAX_STROKES on this area
        needed = np.sqrt(PACKING * area / MAX_STROKES) / POISSON_FACTOR
    else:
        # the stretch changes with the spacing (a stroke's length and a gap along it)
        needed = _spacing_within_limit(fill, float(rfield), stretch)
    raise ValueError(f"This fill would make about {count:,.0f} strokes, more than the limit "
                     f"of {MAX_STROKES:,} (core.limits.MAX_STROKES); raise the spacing to "
                     f"about {needed:.2f} px or more, or fill a smaller region.")


def _spacing_within_limit(fill: np.ndarray, spacing: float, stretch: Stretch) -> float:
    """The smallest uniform spacing (px, to 1%) whose fill of ``fill``, with the stretch
    the same strokes take at it, stays within MAX_STROKES (bisection: the count falls with
    the spacing)."""
    low, high = spacing, spacing
    while estimated_strokes(fill, high, stretch.at_spacing(spacing, high)) > MAX_STROKES:
        low, high = high, 2.0 * high
    while high - low > 0.01 * high:
        mid = 0.5 * (low + high)
        if estimated_strokes(fill, mid, stretch.at_spacing(spacing, mid)) > MAX_STROKES:
            low = mid
        else:
            high = mid
    return high


def sample_field(value, points: np.ndarray) -> np.ndarray:
    if np.ndim(value) == 0:
        return np.full(len(points), float(value))
    return sample_nearest(value, points).astype(np.float64)


def _rotate(vectors: np.ndarray, angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.column_stack([c * vectors[:, 0] - s * vectors[:, 1],
                            s * vectors[:, 0] + c * vectors[:, 1]])


def _predicted_positions(pos, frame, spacing, sites, nb, nb_valid, out_u, source, slots,
                         ex_u) -> np.ndarray:
    """Where the matched exemplar neighbourhoods put each output stroke (the M-step).

    Each output neighbour matched to an exemplar neighbour should sit at that neighbour's
    offset; one left unmatched but closer than R should be pushed out to R along its own
    direction.  The centre is predicted from each such neighbour, each moving neighbour from
    the centre, and every stroke goes to the mean of its predictions (or stays put).

    Parameters
    ----------
    pos : (N, 2) float array, pixels; frame : float or (N,) radians; spacing : (N,) pixels
    sites : (S, 2) float array, the outputs then the fixed strokes
    nb, nb_valid : (N, J) int and bool arrays, site index of each output neighbour
    out_u : (N, J, 4) float array, neighbour offsets in units of R
    source : (N,) int array, matched exemplar stroke; slots : (N, J) int array (L: none)
    ex_u : (K, L, 4) float array, exemplar neighbour offsets

    Returns
    -------
    (N, 2) float array, pixels
    """
    n = len(pos)
    k, l, _ = ex_u.shape
    paired = nb_valid & (slots < l)
    gap = np.sqrt(out_u[..., 0] ** 2 + out_u[..., 1] ** 2)
    crowded = nb_valid & ~paired & (gap < 1.0)
    weight = (paired | crowded).astype(np.float64)
    # dense (N, J) arrays, one per coordinate: J is 4, and masking is cheaper than
    # compacting; local offsets in units of R, matched ones from the exemplar
    flat = source[:, None] * l + np.minimum(slots, l - 1)
    inv_gap = 1.0 / np.where(crowded, gap, 1.0)
    lx = np.where(paired, np.take(ex_u[:, :, 0], flat), out_u[..., 0] * inv_gap)
    ly = np.where(paired, np.take(ex_u[:, :, 1], flat), out_u[..., 1] * inv_gap)
    c, s = (float(np.cos(frame)), float(np.sin(frame))) if np.ndim(frame) == 0 else \
        (np.cos(frame)[:, None], np.sin(frame)[:, None])
    r = spacing[:, None] * weight                      # zero for the unused slots
    if np.ndim(frame) == 0 and (c, s) == (1.0, 0.0):  # a global frame at angle 0
        dx, dy = r * lx, r * ly
    else:
        dx = r * (c * lx - s * ly)                     # pixels
        dy = r * (s * lx + c * ly)
    # the centre as each neighbour places it; gathered from contiguous columns, as
    # neighbour_offsets does
    gx = (np.take(np.ascontiguousarray(sites[:, 0]), nb) - dx) * weight
    gy = (np.take(np.ascontiguousarray(sites[:, 1]), nb) - dy) * weight
    sum_x, sum_y, count = gx[:, 0].copy(), gy[:, 0].copy(), weight[:, 0].copy()
    for col in range(1, nb.shape[1]):
        sum_x += gx[:, col]
        sum_y += gy[:, col]
        count += weight[:, col]
    # and each moving neighbour as the centre places it; the other slots count into a
    # spare bin n, dropped (sums in the same order as over the moving slots alone)
    target = np.where((weight > 0) & (nb < n), nb, n).ravel()
    count += np.bincount(target, minlength=n + 1)[:n]
    sum_x += np.bincount(target, (pos[:, 0, None] + dx).ravel(), minlength=n + 1)[:n]
    sum_y += np.bincount(target, (pos[:, 1, None] + dy).ravel(), minlength=n + 1)[:n]
    predicted = pos.copy()
    has = count > 0
    predicted[has, 0] = sum_x[has] / count[has]
    predicted[has, 1] = sum_y[has] / count[has]
    return predicted


@dataclass(frozen=True)
class _ExemplarModel:
    """The exemplar as the search reads it.

    Attributes
    ----------
    centroids, directions : (K, 2) float arrays, pixels
    frames : (K,) float array, radians, the orientation at each centroid
    spacing : (K,) float array, pixels, R at each centroid
    features : (K, 3) float array, mean Lab of the R x R patch at each centroid
    offsets : (K, L, 4) float array, packed neighbour offsets in units of R, measured in
        the fill's metric (:class:`core.anisotropy.Stretch`)
    valid : (K, L) bool array, which of the L slots hold a neighbour
    """

    centroids: np.ndarray
    directions: np.ndarray
    frames: np.ndarray
    spacing: np.ndarray
    features: np.ndarray
    offsets: np.ndarray
    valid: np.ndarray

    def in_metric(self, stretch: Stretch) -> "_ExemplarModel":
        """The same exemplar with its neighbourhoods measured in ``stretch``'s metric, in
        units of its own spacing there when the fill's is not it (:data:`OWN_SPACING`)."""
        ex_u, ex_valid = _exemplar_neighbourhoods(self.centroids, self.directions,
                                                  self.frames, self.spacing * _own_scale(
                                                      self.centroids, self.spacing, stretch),
                                                  stretch)
        return _ExemplarModel(self.centroids, self.directions, self.frames, self.spacing,
                              self.features, ex_u, ex_valid)


OWN_SPACING = 0.1
"""A stretched fill at a spacing more than this fraction off the exemplar's own (the
density slider moved) reads the exemplar's neighbourhoods in units of its own spacing:
the same pattern, at the fill's scale.  In units of the fill's spacing, a row drawn 8 px
apart filled at 5 px asked for neighbours 1.6 spacings across, and the strokes packed
along their axis instead (30% touching, against 6% for the row drawn at 5 px; 3% now).
A fill spaced alike every way keeps the paper's units: its strokes have room every way."""


def _own_scale(ex_p: np.ndarray, ex_r: np.ndarray, stretch: Stretch) -> float:
    """The exemplar's own spacing (median nearest neighbour in the metric) over the
    fill's at its strokes, or 1 within :data:`OWN_SPACING` (or with one stroke)."""
    if len(ex_p) < 2:
        return 1.0
    placed = stretch.to_metric(ex_p)
    gaps = np.sqrt(((placed[:, None, :] - placed[None, :, :]) ** 2).sum(axis=2))
    np.fill_diagonal(gaps, np.inf)
    scale = float(np.median(gaps.min(axis=1)) / np.median(ex_r))
    return scale if abs(scale - 1.0) > OWN_SPACING and np.isfinite(scale) and scale > 0 \
        else 1.0


def _exemplar_neighbourhoods(ex_p, ex_v, ex_o, ex_r, stretch: Stretch | None):
    """Packed quadrant neighbourhoods (n = 4) of the exemplar, in the fill's metric.

    The frames turn by :meth:`core.anisotropy.Stretch.frame_turn`, one angle for all
    (their turns relative to one another are kept), so that the quadrants' edges lie along
    and across the strokes: mapped through the metric like a direction, a frame at 45
    degrees to 3.5x stretched strokes turned almost onto the across direction and put its
    quadrants' edge beside the row's neighbours, whose quadrant then flipped with every
    jitter (the fill left a ring of gaps round the artist's strokes)."""
    if stretch is not None and not stretch.identity:
        ex_p, ex_v = stretch.to_metric(ex_p), stretch.to_metric(ex_v)
        ex_o = ex_o + stretch.frame_turn()
    ex_idx, ex_valid = quadrant_neighbours(ex_p, ex_p, ex_o, NEIGHBOUR_REACH * ex_r, 4,
                                           exclude_self=np.arange(len(ex_p)))
    ex_u = neighbour_offsets(ex_p, ex_v, ex_o, ex_r, ex_p, ex_v, ex_idx, ex_valid)
    ex_u, ex_valid, _ = pack_exemplar(ex_u, ex_valid)
    return ex_u, ex_valid


def exemplar_model(exemplar: list[Stroke], reference: Reference, rfield,
                    ofield) -> _ExemplarModel:
    """Summaries, image features and quadrant neighbourhoods (n = 4) of the exemplar, in
    pixels (:meth:`_ExemplarModel.in_metric` measures them in a fill's metric)."""
    ex_p, ex_v = stroke_summaries(exemplar)
    ex_r = sample_field(rfield, ex_p)
    if not np.all((ex_r >= MIN_SPACING) & (ex_r <= max_spacing(reference.shape))):
        raise ValueError("The radius map must lie between "
                         f"{MIN_SPACING:g} and {max_spacing(reference.shape):g} px under the "
                         "exemplar strokes' centres too (core.limits).")
    ex_o = sample_field(ofield, ex_p)
    ex_feat = reference.patch_mean_lab(ex_p, ex_r)
    ex_u, ex_valid = _exemplar_neighbourhoods(ex_p, ex_v, ex_o, ex_r, None)
    return _ExemplarModel(ex_p, ex_v, ex_o, ex_r, ex_feat, ex_u, ex_valid)


@dataclass(frozen=True)
class _FixedStrokes:
    """The existing strokes a fill meets.

    Attributes
    ----------
    covering : list of Stroke
        Those whose ink may reach the region (their area is taken out of it).
    centroids, directions : (F, 2) float arrays, pixels
        Those centred within reach of the region: fixed neighbours and fixed darts.
    """

    covering: list[Stroke]
    centroids: np.ndarray
    directions: np.ndarray


def fixed_strokes(existing: list[Stroke], extents, region: np.ndarray,
                   rfield, stretch: Stretch | None = None) -> _FixedStrokes:
    """The existing strokes near ``region``, by their centres and by their bounding boxes.

    Near is within the neighbour reach, along the strokes' axis as far as the ``stretch``
    takes it: a stroke beyond the pixel reach but in line with the fill is still a dart
    its strokes must keep off (they ran into it end to end)."""
    if not existing:
        return _FixedStrokes([], np.zeros((0, 2)), np.zeros((0, 2)))
    fx_lo, fx_hi = extents
    r_max = float(np.max(rfield)) if np.ndim(rfield) == 0 else float(rfield[region].max())
    factor = 1.0 if stretch is None else stretch.factor
    reach = int(np.ceil(NEIGHBOUR_REACH * r_max * factor)) + 1
    rs, cs = mask_box(region, reach)
    rs_region, cs_region = mask_box(region)
    fx_p, fx_v = stroke_summaries(existing)
    near = ((fx_p[:, 0] >= cs.start) & (fx_p[:, 0] < cs.stop)
            & (fx_p[:, 1] >= rs.start) & (fx_p[:, 1] < rs.stop))
    # a long stroke whose centre lies outside the box still covers what it crosses, and
    # so does one just off the image (the box is not clipped to the image here)
    touching = ((fx_hi[:, 0] >= cs_region.start - reach)
                & (fx_lo[:, 0] < cs_region.stop + reach)
                & (fx_hi[:, 1] >= rs_region.start - reach)
                & (fx_lo[:, 1] < rs_region.stop + reach))
    covering = [s for s, keep in zip(existing, touching) if keep]
    return _FixedStrokes(covering, fx_p[near], fx_v[near])


LIMIT_MARGIN = 0.97
"""A fill cut down to the stroke limit (:func:`nearest_within_limit`) aims at this share of
:data:`core.limits.MAX_STROKES`: the estimate is within a few percent of what Poisson-disk
sampling places."""


def free_area(job: Inputs, fixed: _FixedStrokes, *, over_limit: str = "refuse",
              stretch: Stretch | None = None
              ) -> tuple[np.ndarray, np.ndarray | None, float | None]:
    """The region less the area existing strokes cover, and what was cut off it.

    With ``over_limit="refuse"`` a fill too large to make raises the ValueError of
    :func:`_refuse_costly`; with ``"nearest"`` it keeps the part nearest the exemplar
    (:func:`nearest_within_limit`).  A fill that places no new strokes
    (``seed_new=False``: only carried ones) is never refused, whatever the area.

    Returns
    -------
    free : (H, W) bool array
    cut_off : (H, W) bool array or None
        The free pixels left out to stay within the stroke limit; None when none were.
    estimate : float or None
        The strokes the whole free area would have taken, when it was cut; else None.
    """
    if over_limit not in ("refuse", "nearest"):
        raise ValueError(f"over_limit must be 'refuse' or 'nearest', got {over_limit!r}.")
    free = job.region & ~covered_area(fixed.covering, job.region, job.rfield)
    if not job.seed_new:
        return free, None, None
    if over_limit == "nearest":
        anchors = np.concatenate([s.points for s in job.exemplar])
        cut, estimate = nearest_within_limit(free, job.rfield, anchors, stretch)
        return cut, (None if estimate is None else free & ~cut), estimate
    _refuse_costly(free, job.rfield, stretch)
    return free, None, None


def nearest_within_limit(free: np.ndarray, rfield, anchors: np.ndarray,
                         stretch: Stretch | None = None) -> tuple[np.ndarray, float | None]:
    """The part of ``free`` nearest ``anchors`` that a fill within the stroke limit covers.

    An artist hatching a wide area at their own spacing gets that spacing on the part
    next to their strokes, and the rest once they accept it and draw on; spacing the
    whole area out to fit the limit gave a suggestion in a style they had not drawn.

    Parameters
    ----------
    free : (H, W) bool array
    rfield : float or (H, W) float array, pixels, the spacing R
    anchors : (K, 2) float array, pixels (x, y): the exemplar's points
    stretch : Stretch, optional, the fill's spacing along its strokes

    Returns
    -------
    free : (H, W) bool array, ``free`` itself when its fill is within the limit, else the
        pixels of ``free`` within some distance of the anchors
    estimate : float or None
        :func:`estimated_strokes` of the whole of ``free`` when it was cut, else None.
    """
    count = estimated_strokes(free, rfield, stretch)
    if count <= MAX_STROKES:
        return free, None
    area_scale = 1.0 if stretch is None else stretch.area_scale()
    h, w = free.shape
    anchors = np.asarray(anchors, np.float64).reshape(-1, 2)
    if not len(anchors):
        raise ValueError("A fill cut to the stroke limit needs the exemplar's points.")
    cols = np.clip(np.round(anchors[:, 0]).astype(np.int64), 0, w - 1)
    rows = np.clip(np.round(anchors[:, 1]).astype(np.int64), 0, h - 1)
    # distances within the box of the free area and the anchors: the same as on the
    # whole image, without a full-size float map
    rs, cs = mask_box(free)
    r0, r1 = min(rs.start, int(rows.min())), max(rs.stop, int(rows.max()) + 1)
    c0, c1 = min(cs.start, int(cols.min())), max(cs.stop, int(cols.max()) + 1)
    seeds = np.full((r1 - r0, c1 - c0), 255, np.uint8)
    seeds[rows - r0, cols - c0] = 0
    distance = cv2.distanceTransform(seeds, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    del seeds
    inside = free[r0:r1, c0:c1]
    bins = distance[inside].astype(np.int32)         # whole pixels of distance
    if np.ndim(rfield) == 0:
        per_pixel = area_scale * PACKING / (POISSON_FACTOR * float(rfield)) ** 2
        strokes = np.bincount(bins) * per_pixel
    else:
        spacing = np.asarray(rfield)[r0:r1, c0:c1][inside].astype(np.float64)
        strokes = np.bincount(bins, weights=area_scale * PACKING
                              / (POISSON_FACTOR * spacing) ** 2)
    target = LIMIT_MARGIN * MAX_STROKES
    cumulative = np.cumsum(strokes)

    def cut_at(target):
        within = cumulative <= target
        last = int(np.argmin(within)) if not within.all() else len(within)
        cut = np.zeros_like(free)
        cut[r0:r1, c0:c1][inside] = bins < last
        return cut

    cut = cut_at(target)
    if stretch is not None and not stretch.identity:
        # the rings count area only; a stretched fill's outline holds strokes of its own
        # (core.poisson.EDGE_SAMPLES): aim lower by what the whole cut's estimate says
        held = estimated_strokes(cut, rfield, stretch)
        if held > target:
            cut = cut_at(target * target / held)
    return cut, count


def initialise(job: Inputs, model: _ExemplarModel, fixed: _FixedStrokes,
                free: np.ndarray, reference: Reference, box_map=None,
                stretch: Stretch | None = None):
    """The paper's initialisation in the free area: Poisson-disk positions, each copying an
    exemplar stroke of nearest image feature.

    ``box_map``, a future of ``reference.box_mean_lab`` at the spacing, is read for a
    uniform spacing and more than :data:`BOX_FEATURES` strokes.  ``stretch`` is the
    metric the darts keep their distance in.

    Returns
    -------
    pos : (N, 2) float array, pixels, the starting strokes first
    source : (N,) int array, the exemplar stroke each output copies
    feature_at : callable (points (N, 2), sizes (N,)) -> (N, 3) Lab features
    """
    rfield, rng = job.rfield, job.rng
    n_start = len(job.start_centroids)
    if job.seed_new:
        # the starting strokes count as darts already thrown, like the fixed ones
        darts = np.concatenate([fixed.centroids, job.start_centroids]) if n_start \
            else fixed.centroids
        pos = poisson_disk(free, rfield if np.ndim(rfield) else float(rfield), rng,
                           fixed=darts, scale=POISSON_FACTOR,
                           metric=None if stretch is None or stretch.identity
                           else stretch.matrix)
    else:
        pos = np.zeros((0, 2))
    if n_start:
        pos = np.concatenate([job.start_centroids, pos])
    if len(pos) == 0:
        return pos, np.zeros(0, np.int64), None
    pos_r = sample_field(rfield, pos)
    if np.ndim(rfield) == 0 and len(pos) > BOX_FEATURES:
        # one spacing everywhere: read a box-filtered Lab map instead of four integral-image
        # corners per point (the same feature, a quarter of the gathers)
        box = box_map.result() if box_map is not None else \
            reference.box_mean_lab(int(round(float(rfield))))

        def feature_at(points, _size):
            return box.at(points)
    else:
        # a reader the fill keeps: its integral image lives as long as the fill
        feature_at = reference.patch_means()
    feat_dist = _feature_distance(feature_at(pos, pos_r), model.features)
    if job.mu > 0:
        near_best = feat_dist <= feat_dist.min(axis=1, keepdims=True) + INITIAL_COPY_TOLERANCE
    else:
        near_best = np.ones_like(feat_dist, bool)
    # random choice among the near-best exemplar strokes, vectorised
    score = np.where(near_best, rng.random(feat_dist.shape), -1.0)
    source = score.argmax(axis=1)
    source[:n_start] = job.start_sources
    return pos, source, feature_at


def solving_order(pos: np.ndarray, n_start: int, rfield,
                  stretch: Stretch | None = None) -> np.ndarray | None:
    """The order the solver holds the strokes in, or None for the order they came in.

    From :data:`SOLVE_IN_BANDS_STROKES` strokes on: the starting strokes first, where the
    solver expects them, then the sampled ones in bands a neighbourhood tall
    (:func:`core.spatial.spatial_order`).

    Parameters
    ----------
    pos : (N, 2) float array, pixels, the starting strokes first
    n_start : int
    rfield : float or (H, W) float array, pixels

    Returns
    -------
    (N,) int array, a permutation of the strokes, or None
    """
    if len(pos) - n_start < SOLVE_IN_BANDS_STROKES:
        return None
    band = NEIGHBOUR_REACH * float(np.median(sample_field(rfield, pos[n_start:])))
    # bands of the metric the neighbourhoods are found in (a neighbourhood there is a
    # band tall; in pixels it is up to the stretch times that along the strokes' axis)
    placed = pos[n_start:] if stretch is None else stretch.to_metric(pos[n_start:])
    return np.concatenate([np.arange(n_start), n_start + spatial_order(placed, band)])


def correction_raster(region: np.ndarray, rfield,
                      stretch: Stretch | None = None) -> VoronoiRaster:
    """The raster the correction term's weighted Voronoi cells are computed on.

    Its step is R / VORONOI_STEPS_PER_SPACING, the finest that still pays for itself (see
    the constant), coarsened so that the region holds at most VORONOI_REGION_CELLS grid
    pixels and its bounding box at most MAX_VORONOI_GRID_PIXELS; never under half a pixel.
    With a ``stretch`` the grid is laid out in its metric, where those counts are measured.
    """
    rs, cs = mask_box(region)
    r_min = float(rfield) if np.ndim(rfield) == 0 else float(rfield[region].min())
    density = 1.0 / rfield if np.ndim(rfield) else 1.0
    if stretch is None or stretch.identity:
        box_pixels = (rs.stop - rs.start) * (cs.stop - cs.start)
        area = float(region.sum())
        metric = bounds = None
    else:
        metric = stretch.matrix
        bounds = low, high = metric_bounds(region, metric)
        extent = high - low
        box_pixels = float(extent[0] * extent[1])
        area = float(region.sum()) * stretch.area_scale()
    step = max(r_min / VORONOI_STEPS_PER_SPACING,
               np.sqrt(area / VORONOI_REGION_CELLS), 0.5,
               np.sqrt(box_pixels / MAX_VORONOI_GRID_PIXELS))
    return VoronoiRaster(region, density, step, metric, bounds)


@dataclass(frozen=True)
class Solver:
    """What every EM iteration reads and none changes."""

    exemplar: _ExemplarModel
    fixed: _FixedStrokes
    feature_at: object
    rfield: object
    ofield: object
    free: np.ndarray
    voronoi: VoronoiRaster | None          # None: no correction term
    mu: float
    axial: bool
    start_centroids: np.ndarray
    anchor: float
    stretch: Stretch = Stretch()

    def turn(self, frame, copied: np.ndarray):
        """Rotation taking the copied exemplar strokes' frames to the outputs' frames."""
        delta = frame - self.exemplar.frames[copied]
        return np.mod(delta + np.pi / 2, np.pi) - np.pi / 2 if self.axial else delta


def em_step(solver: Solver, pos: np.ndarray, source: np.ndarray, w: float,
             timings: dict) -> tuple[np.ndarray, np.ndarray, dict]:
    """One EM iteration: search the best exemplar match of every output, then move it.

    Parameters
    ----------
    pos : (N, 2) float array, pixels; source : (N,) int array, the current copies
    w : float, weight of the correction term (0 switches it off)
    timings : dict, seconds per phase, added to

    Returns
    -------
    pos : (N, 2) float array, pixels; source : (N,) int array, the new matches
    energy : dict, this iteration's terms (see :class:`SynthesisResult`)
    """
    ex, fixed, ofield = solver.exemplar, solver.fixed, solver.ofield
    n = len(pos)
    global_frame = np.ndim(ofield) == 0
    t0 = time.perf_counter()
    pos_r = sample_field(solver.rfield, pos)
    # one global frame: the angle is a constant and every rotation the identity
    pos_o = float(ofield) if global_frame else sample_field(ofield, pos)
    pos_v = ex.directions[source] if global_frame else _rotate(ex.directions[source],
                                                               solver.turn(pos_o, source))
    sites = np.concatenate([pos, fixed.centroids])
    # the neighbourhoods, their matching and the moves they predict are measured in the
    # fill's metric (the identity for strokes spaced alike in every direction); the
    # correction term's raster maps the sites itself
    stretch = solver.stretch
    m_sites = stretch.to_metric(sites)
    reach = NEIGHBOUR_REACH * pos_r
    # The neighbourhoods' pairs and the correction term depend only on where the strokes
    # are now, and their k-d tree and OpenCV work, most of their cost, releases the GIL:
    # the second core makes them (the pairs first, as the search needs them first) while
    # this thread computes the image term.
    if len(sites) < 2:
        pairs = None
    elif n >= SOLVE_IN_BANDS_STROKES and not len(solver.start_centroids):
        # strokes in bands (solving_order; starting strokes would come first, anywhere):
        # this thread makes the pairs of the upper part of the fill after the image term,
        # the second core those of the rest first
        pairs = shared_pairs_within_reach(m_sites, n, reach, int(SHARED_PAIRS_SHARE * n),
                                          second_core().submit)
    else:
        pairs = second_core().submit(pairs_within_reach, m_sites, n, reach).result
    if n < SHARED_MATCHING_STROKES:
        pending = second_core().submit(solver.voronoi.centroids, sites) if w > 0 else None
        helper = None
    elif w > 0:
        pending = _LateCells(solver.voronoi, sites)
        helper = (pending.helper, HELPER_LEAVES_BLOCKS)
    else:
        pending, helper = None, (second_core().submit, 0)
    site_v = np.concatenate([pos_v, fixed.directions])
    m_site_v = stretch.to_metric(site_v)
    # frames turned as the exemplar's are (_exemplar_neighbourhoods)
    m_pos_o = pos_o if stretch.identity else pos_o + stretch.frame_turn()
    t1 = time.perf_counter()
    timings["neighbourhoods"] += t1 - t0
    img = _feature_distance(solver.feature_at(pos, pos_r), ex.features) \
        if solver.mu > 0 else None
    extra = None if img is None else solver.mu * img
    timings["matching"] += time.perf_counter() - t1
    # E-step: every output's neighbourhood, and the exemplar stroke matching it best
    nb, nb_valid, out_u, source, chosen_cost, slots = _search(
        ex, m_sites, m_site_v, m_site_v[:n], m_pos_o, pos_r, reach, pairs, extra, helper,
        timings)
    t2 = time.perf_counter()

    # M-step: neighbour predictions with the newly matched exemplar strokes
    predicted = stretch.from_metric(_predicted_positions(
        m_sites[:n], m_pos_o, pos_r, m_sites, nb, nb_valid, out_u, source, slots,
        ex.offsets))
    t3 = time.perf_counter()
    timings["update"] += t3 - t2

    # blended with the cell centroids: (1 - w) * prediction + w * centroid
    if pending is not None:
        centroid, _ = pending.result()
        centroid = centroid[:n]
        new = (1.0 - w) * predicted + w * centroid
        corr = float((((pos - centroid) / pos_r[:, None]) ** 2).sum())
    else:
        new = predicted
        corr = float("nan")
    n_start = len(solver.start_centroids)
    if n_start:
        new[:n_start] = (new[:n_start] + solver.anchor * solver.start_centroids) \
            / (1.0 + solver.anchor)
    t4 = time.perf_counter()
    timings["correction"] += t4 - t3

    # a stroke the update would push out of the region, or into the area existing
    # strokes cover, stays where it was
    free = solver.free
    h, w_px = free.shape
    rows = np.clip(np.floor(new[:, 1]).astype(np.int64), 0, h - 1)
    cols = np.clip(np.floor(new[:, 0]).astype(np.int64), 0, w_px - 1)
    inside = free[rows, cols] & (new[:, 0] >= 0) & (new[:, 1] >= 0) \
        & (new[:, 0] < w_px) & (new[:, 1] < h)
    pos = np.where(inside[:, None], new, pos)
    energy = {"w": w, "neighbourhood": float(chosen_cost.sum()),
              "image": float(img[np.arange(n), source].sum()) if solver.mu > 0 else 0.0,
              "correction": corr}
    timings["update"] += time.perf_counter() - t4
    return pos, source, energy


def _search(ex: _ExemplarModel, sites, site_v, pos_v, pos_o, pos_r, reach, pairs,
            extra, helper, timings: dict) -> tuple:
    """Neighbourhoods of the outputs and their best exemplar matches (E-step).

    Parameters
    ----------
    sites, site_v : (S, 2) float arrays, pixels: the outputs, then the fixed strokes
    pos_v, pos_r, reach : (N, ...) arrays of every output; pos_o : float or (N,) radians
    pairs : callable () -> what :func:`core.spatial.pairs_within_reach` returns for these
        sites (made on the second core, or shared with it), or None for fewer than two
        sites
    extra : (N, K) float array or None, the weighted image term
    helper : None, or :func:`core.matching.best_matches`' helper and the blocks it leaves
    timings : dict, ``neighbourhoods`` and ``matching`` seconds, added to

    Returns
    -------
    nb : (N, 4) int array, site index; nb_valid : (N, 4) bool array
    out_u : (N, 4, 4) float array; source : (N,) int array; cost : (N,) float array
    slots : (N, 4) int array
    """
    t0 = time.perf_counter()
    n = len(pos_r)
    nb, nb_valid = nearest_in_quadrants(
        sites, n, pos_o, reach, None if pairs is None else pairs())
    out_u = neighbour_offsets(sites[:n], pos_v, pos_o, pos_r, sites, site_v, nb, nb_valid)
    t1 = time.perf_counter()
    timings["neighbourhoods"] += t1 - t0
    source, cost, slots = best_matches(
        out_u, nb_valid, ex.offsets, ex.valid, extra,
        helper=None if helper is None else helper[0],
        helper_leaves=0 if helper is None else helper[1])
    timings["matching"] += time.perf_counter() - t1
    return nb, nb_valid, out_u, source, cost, slots


class _LateCells:
    """The correction term's cells of a large fill, made on the second core around its
    share of the matching: labelled first (the distance transform), summed after it (the
    update needs the centroids only after the predictions).

    ``result()`` gives what :meth:`core.voronoi.VoronoiRaster.centroids` returns.
    """

    def __init__(self, voronoi: VoronoiRaster, sites: np.ndarray):
        self._voronoi, self._sites = voronoi, sites
        self._labels = second_core().submit(voronoi.tessellate, sites)
        self._sums = None

    def helper(self, fn, *args):
        """:func:`core.matching.best_matches`' helper: its share, then the sums."""
        share = second_core().submit(fn, *args)
        self._submit_sums()
        return share

    def _submit_sums(self) -> None:
        if self._sums is None:
            self._sums = second_core().submit(self._summed)

    def _summed(self):
        return self._voronoi.centroids(self._sites, self._labels.result())

    def result(self):
        self._submit_sums()
        return self._sums.result()


_SECOND_CORE: DaemonWorker | None = None


_SECOND_CORE_LOCK = threading.Lock()


def second_core() -> DaemonWorker:
    """The worker thread on the second core, created on first use and shared by every
    synthesis: the correction term's raster and cells, the box-filtered Lab map, and at
    scale a share of each iteration's search."""
    global _SECOND_CORE
    with _SECOND_CORE_LOCK:
        if _SECOND_CORE is None:
            _SECOND_CORE = DaemonWorker("autostroke-synthesis")
        return _SECOND_CORE


# Most multiply-adds in one block of _feature_distance's product: OpenBLAS keeps a product
# of at most 65536 * 4 on the calling thread, where more would wake a second BLAS thread to
# compete with the correction term's worker for the second core.
_SINGLE_THREAD_PRODUCT = 65536 * 4


def _feature_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, K) squared distances between (N, 3) and (K, 3) feature rows."""
    # |a|^2 + |b|^2 - 2 a.b, block by block of rows, in place
    out = np.empty((len(a), len(b)))
    step = max(_SINGLE_THREAD_PRODUCT // max(a.shape[1] * len(b), 1), 1)
    b_norm = (b * b).sum(axis=1)[None, :]
    b_twice = 2.0 * b.T
    for start in range(0, len(a), step):
        rows = a[start:start + step]
        block = out[start:start + step]
        np.matmul(rows, b_twice, out=block)
        np.subtract((rows * rows).sum(axis=1)[:, None] + b_norm, block, out=block)
        np.maximum(block, 0.0, out=block)
    return out
