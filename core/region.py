"""Regions inferred from the exemplar: colour at the strokes' scale (GrabCut), split by
texture where two materials of one hue meet, a label's region, the component under a
stroke.  The artist's edits of a region are in :mod:`core.region_edit`.

A little over the house's ~450 lines: the colour region and its texture split share the
working copy and its helpers, and read as one step of inference.

References
----------
The paper, "Our Approach" > "Inference" (the region from colour and labels).
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import cv2
import numpy as np

from .flow import dilate, erode
from .analysis import lab_of as _lab_of
from .reference import LAB_UNIT, Reference
from .spatial import mask_box
from .stroke import Stroke
from .texture import (TEXTURE_CHANNELS, TextureFeatures, material_region,
                      texture_features, crop_features, work_scale)

__all__ = [
    "colour_distance",
    "colour_region",
    "colour_region_parts",
    "ColourRegion",
    "bound_by_label",
    "complete_object",
    "exemplar_spacing",
    "split_by_texture",
    "label_region",
    "nearest_component",
    "resize_mask",
    "crosses_colours",
    "enclosed_by",
    "snapped_to_colour_edges",
    "covered_area",
    "COVERED_FRACTION",
]

GRABCUT_ITERATIONS = 3


def resize_mask(mask: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(H, W) bool: ``mask`` (h, w) bool resized to ``shape`` (H, W) (linear, at half)."""
    if mask.shape == tuple(shape):
        return mask
    # bytes, not floats: the same pixels (the halfway value rounds up either way) for a
    # sixth of the time at 4096 x 4096
    up = cv2.resize(mask.astype(np.uint8) * np.uint8(255), (shape[1], shape[0]),
                    interpolation=cv2.INTER_LINEAR)
    return up >= 128


NEAR_COLOUR = 8.0
"""Lightness-weighted Lab distance below which a pixel starts as probable foreground."""

FAR_COLOUR = 20.0
"""Distance above which a pixel is sure background."""

DISTANCE_WEIGHTS = np.array([0.12, 0.44, 0.44]) / 0.44
"""Per-channel weights of that distance (the grouping's colour weights, scaled so a* and b*
count fully): shading changes lightness far more than hue, and must not cut a region."""


def colour_distance(lab: np.ndarray, colours: np.ndarray) -> np.ndarray:
    """Smallest lightness-weighted Lab distance from each pixel to any of ``colours``.

    Parameters
    ----------
    lab : (..., 3) float array, L*, a*, b*
    colours : (K, 3) float array, L*, a*, b*

    Returns
    -------
    (...) float array, Lab units
    """
    w = np.sqrt(DISTANCE_WEIGHTS).astype(np.float32)
    flat = lab.reshape(-1, 3).astype(np.float32) * w
    c = colours.astype(np.float32) * w
    # |p - c|^2 = |p|^2 + (|c|^2 - 2 p.c): the pixel's own term added after the minimum,
    # and one (N, K) array written in place (three temporaries took 4x as long)
    d2 = flat @ (np.float32(-2.0) * c.T)
    d2 += (c ** 2).sum(1)[None, :]
    nearest = d2.min(axis=1)
    nearest += (flat ** 2).sum(1)
    return np.sqrt(np.maximum(nearest, 0)).reshape(lab.shape[:-1])


MAX_SEED_COLOURS = 256
"""The exemplar's colours are sampled along its strokes, at most this many (the distance
map costs one pass per colour)."""

SPLIT_SAMPLES = 12000
"""Pixels of the colour region the texture clustering looks at (evenly spread)."""

SPLIT_SEPARATION = 3.3
"""Two texture clusters inside the colour region count as two materials when their means
lie at least this many pooled standard deviations apart (Mahalanobis distance, after
linear discriminant analysis).  The clusters are reassigned to maximise that distance
(:data:`SPLIT_REFINE`), which moves one material's own two halves apart as well: measured
on photographed textures (with the local binary patterns), one material's refined halves
reached 2.6-3.4 deviations, two materials of one colour 4.2-9.3."""

SPREAD_FLOOR = 0.25
"""Smallest within-cluster standard deviation, in feature units, that the separation
assumes."""

SPLIT_MIN_UNITS = 1.0
"""...and when their means differ by at least one feature unit in some channel (a clearly
visible difference, whatever the deviations)."""

SEED_AGREEMENT = 0.8
"""...and when at least this share of the strokes' pixels lie on one side (strokes drawn
over both textures say the artist means them as one material)."""

SPLIT_WINDOW = 0.6
"""The split blurs the texture statistics once more, by this many of their windows."""

SPLIT_MAX_INTERFACE = 8.0
"""...and when the two sides form a few compact parts: their interface is at most this
many times the square root of the smaller side's area (see :func:`_interface_ratio`)."""

SPLIT_MIN_SHARE = 0.08
"""...and when the smaller cluster holds at least this share of the colour region."""

SPLIT_REFINE = 8
"""Rounds of reassigning the two texture clusters by their discriminant after k-means."""

SPLIT_RESTARTS = (-0.3, 0.3)
"""When k-means's refined clusters lie :data:`SPLIT_SEPARATION` apart, the refinement
starts again from the cut moved this far along their discriminant (in gaps between the two
clusters' means), and the split furthest apart is kept.  Hard EM stops at the first stable
cut: round a blob of gravel, k-means put the moon's rocky rims beside it with the gravel, a
cut 6.4 deviations apart; moved towards the gravel, the refinement found the cut between
the materials, 7.5 apart."""

SEEDED_SEPARATION = 4.2
"""Besides the k-means split, a split started from the newest strokes' own statistics
(their discriminant against the rest) is tried, and the one whose clusters lie further
apart is kept; the seeded one counts from this many deviations.  k-means cuts one
material along its widest wandering and can miss a second material whose difference lies
in a narrow direction; started from the strokes the cut turns to that direction.  Being
steered, it needs a higher bar: measured on photographed textures, one material's seeded
halves reached 3.7 deviations."""

SPLIT_MAX_COLOUR = 4.0
"""...and when the two clusters' mean colours at the strokes' scale lie within this
lightness-weighted Lab distance (half :data:`NEAR_COLOUR`).  The split is for materials
that colour cannot tell apart; two parts of clearly different colour that GrabCut, cutting
along colour edges, still kept together are one object of several colours (a face and its
eyes, a crater in the moon, a lit and a shaded side), and their texture differs with
their colour."""


def exemplar_spacing(exemplar: Sequence[Stroke]) -> float:
    """The median distance from each exemplar centroid to its nearest other, pixels.

    A lone stroke (or strokes on one spot) gets its own length, so a scale is always
    defined.
    """
    cents = np.array([s.centroid for s in exemplar], dtype=np.float64).reshape(-1, 2)
    length = max((float(np.hypot(*np.ptp(s.points, axis=0))) for s in exemplar),
                 default=1.0)
    if len(cents) < 2:
        return max(length, 1.0)
    d = np.linalg.norm(cents[:, None] - cents[None], axis=2)
    np.fill_diagonal(d, np.inf)
    spacing = float(np.median(d.min(axis=1)))
    return spacing if spacing >= 1.0 else max(length, 1.0)


def _seed_pixels(exemplar: Sequence[Stroke], scale: float, shape) -> np.ndarray:
    h, w = shape
    seeds = np.zeros((h, w), np.uint8)
    for s in exemplar:
        pts = np.round(s.points * scale - 0.5).astype(np.int32)
        if len(pts) > 1:
            cv2.polylines(seeds, [pts.reshape(-1, 1, 2)], False, 1, thickness=1)
        inside = (pts[:, 0] >= 0) & (pts[:, 0] < w) & (pts[:, 1] >= 0) & (pts[:, 1] < h)
        seeds[pts[inside, 1], pts[inside, 0]] = 1
    return seeds


class ColourRegion(NamedTuple):
    """The result of :func:`colour_region_parts`.

    Attributes
    ----------
    region : (H, W) bool array
        What :func:`colour_region` returns.
    like_exemplar : (H, W) bool array
        The pixels whose colour at the strokes' scale lies within :data:`NEAR_COLOUR` of
        the exemplar's (GrabCut's probable foreground), on the whole reference.
    other_material : (H, W) bool array or None
        What the texture split took off GrabCut's region: a neighbour of the exemplar's
        colours that is another material (None: not known).
    """

    region: np.ndarray
    like_exemplar: np.ndarray
    other_material: np.ndarray | None = None


def colour_region(reference: Reference, exemplar: Sequence[Stroke], *,
                  spacing: float | None = None, split: bool = True) -> np.ndarray:
    """The area of the material the exemplar strokes were drawn on; see
    :func:`colour_region_parts`, whose ``region`` this is."""
    return colour_region_parts(reference, exemplar, spacing=spacing, split=split).region


def colour_region_parts(reference: Reference, exemplar: Sequence[Stroke], *,
                        spacing: float | None = None, split: bool = True) -> ColourRegion:
    """The area of the material the exemplar strokes were drawn on (GrabCut and texture).

    Everything happens on the working copy of :func:`core.texture.texture_features`,
    whose resolution follows the strokes' spacing (about four working pixels per
    spacing), so a reference and its upscale with strokes scaled alike give the same
    region.

    Seeding: the pixels under the strokes are sure foreground; pixels whose colour at the
    strokes' scale (the mean Lab over about a spacing) lies within :data:`NEAR_COLOUR` of
    the exemplar's probable foreground; beyond :data:`FAR_COLOUR` sure background; the
    rest probable background.  GrabCut then fits its colour models to that and cuts along
    image edges.  Comparing colours at the strokes' scale, not pixel by pixel, is what
    keeps a textured material (dark gaps between bright stones) whole; seeded from the
    strokes' pixels alone, a photograph's region would collapse onto the strokes.

    Then texture: when the colour region holds two clusters of texture statistics far
    apart (:data:`SPLIT_SEPARATION`), the region keeps the side of the discriminant that
    holds the strokes.  That is the boundary between two materials of one colour.

    The session then places the edge finer than the working copy can, onto the colour
    edge within a spacing of it (:func:`snapped_to_colour_edges`).

    Parameters
    ----------
    reference : Reference
    exemplar : sequence of Stroke, the seeds (reference pixels)
    spacing : float, pixels, optional
        The strokes' spacing, when the seeds are not strokes at that spacing (a lattice of
        seeds, as the carry along a shot places); default: the seeds' own.

    Returns
    -------
    ColourRegion : the region, the pixels of the exemplar's colours and what the
        texture split took off.
    """
    exemplar = list(exemplar)
    if not exemplar:
        raise ValueError("Region inference needs at least one exemplar stroke.")
    if spacing is None:
        spacing = exemplar_spacing(exemplar)
    elif not (np.isfinite(spacing) and spacing > 0):
        raise ValueError(f"The spacing must be a positive number of pixels, got {spacing}.")
    tex = texture_features(reference, spacing)
    found = _region_on(tex, exemplar, (0, 0), split)
    if found is None:
        nothing = np.zeros(reference.shape, bool)
        return ColourRegion(nothing, nothing.copy(), nothing.copy())
    fg, near, cut = found
    region = resize_mask(fg, reference.shape)
    like = resize_mask(near, reference.shape)
    cut = resize_mask(cut, reference.shape) & ~region
    # a region small on a big reference: find it again on a crop around it, at the
    # strokes' own resolution (the whole picture was reduced to fit the pixel budget)
    box = _crop_box(region, spacing, reference.shape)
    fine = None
    for _ in range(CROP_TRIES):
        if box is None:
            return ColourRegion(region, like, cut)
        y0, y1, x0, x1 = box
        if work_scale((y1 - y0, x1 - x0), tex.spacing) < 1.25 * tex.scale:
            return ColourRegion(region, like, cut)  # the crop would not be resolved finer
        crop = crop_features(reference, box, spacing)
        fine = _region_on(crop, exemplar, (x0, y0), split)
        if fine is None:
            return ColourRegion(region, like, cut)
        if not _runs_off(fine[0], box, reference.shape, spacing * crop.scale):
            break
        # the region found on the crop runs on past its sides: the crop cut it (its edges
        # were the crop's, straight lines on no edge of the picture); the next crop holds
        # all of it, with the margin
        found = np.zeros(reference.shape, bool)
        found[y0:y1, x0:x1] = resize_mask(fine[0], (y1 - y0, x1 - x0))
        box = _crop_box(found, spacing, reference.shape)
    else:
        # no crop held it: what the finer look found is not bounded by the picture, and
        # the whole picture's look stands
        return ColourRegion(region, like, cut)
    out = np.zeros(reference.shape, bool)
    out[y0:y1, x0:x1] = resize_mask(fine[0], (y1 - y0, x1 - x0))
    like[y0:y1, x0:x1] = resize_mask(fine[1], (y1 - y0, x1 - x0))
    cut[y0:y1, x0:x1] = resize_mask(fine[2], (y1 - y0, x1 - x0))
    return ColourRegion(out, like, cut & ~out)


CROP_TRIES = 3
"""Crops a region is looked for again on, each grown to hold what the one before found
when that ran on past the crop's sides (:func:`_runs_off`)."""


def _runs_off(found: np.ndarray, box, shape, spacing_px: float) -> bool:
    """Whether ``found`` (h, w bool, on the crop ``box``'s working copy) reaches a side of
    the crop that is not a side of the picture (``shape``) along more than a spacing
    (``spacing_px`` working pixels)."""
    y0, y1, x0, x1 = box
    h, w = shape
    sides = [(y0 > 0, found[0]), (y1 < h, found[-1]), (x0 > 0, found[:, 0]),
             (x1 < w, found[:, -1])]
    return any(inner and np.count_nonzero(side) > spacing_px for inner, side in sides)


def _crop_box(region: np.ndarray, spacing: float, shape) -> tuple[int, int, int, int] | None:
    """The region's bounding box grown by a margin, when it is much smaller than the
    reference; else None.

    The box's sides lie on a grid of four spacings, so the next strokes on the same region
    find the same box again and its features come from the cache
    (:func:`core.texture.crop_features`); the grid follows the spacing, so a reference and
    its upscale with strokes scaled alike get the same box.
    """
    rows = np.flatnonzero(region.any(axis=1))
    cols = np.flatnonzero(region.any(axis=0))
    if not len(rows):
        return None
    h, w = shape
    margin = int(np.ceil(2 * spacing + 0.15 * max(rows[-1] - rows[0], cols[-1] - cols[0])))
    grid = max(8, int(round(4 * spacing)))
    y0 = max((rows[0] - margin) // grid * grid, 0)
    x0 = max((cols[0] - margin) // grid * grid, 0)
    y1 = min(-(-(rows[-1] + margin + 1) // grid) * grid, h)
    x1 = min(-(-(cols[-1] + margin + 1) // grid) * grid, w)
    if (y1 - y0) * (x1 - x0) > 0.5 * h * w:
        return None
    return y0, y1, x0, x1


def _region_on(tex: TextureFeatures, exemplar: Sequence[Stroke], origin,
               split: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """GrabCut and the texture split on one working copy; ``origin`` (x, y) is where the
    copy's top-left corner lies on the reference.  Returns (region, pixels of the
    exemplar's colours, what the texture split took off), all (h, w) bool; None when no
    stroke falls on it."""
    h, w = tex.shape
    shifted = [s.replace(points=s.points - np.asarray(origin, float)) for s in exemplar]
    seeds = _seed_pixels(shifted, tex.scale, (h, w))
    if not seeds.any():
        return None
    colour_at_scale = tex.colour * 10.0          # L*, a*, b* over a spacing
    rows, cols = np.nonzero(seeds)
    colours = colour_at_scale[rows, cols]
    if len(colours) > MAX_SEED_COLOURS:
        colours = colours[np.linspace(0, len(colours) - 1, MAX_SEED_COLOURS).astype(int)]
    # the colour at the strokes' scale keeps a textured material whole; the pixel's own
    # colour keeps a sharp edge sharp (the scale's blur would put a band of the shape's
    # own colour into the background's model)
    own = colour_distance(tex.lab, colours)
    dist = np.minimum(colour_distance(colour_at_scale, colours), own) if split else own
    mask = np.full((h, w), cv2.GC_PR_BGD, np.uint8)
    mask[dist < NEAR_COLOUR] = cv2.GC_PR_FGD
    mask[dist > FAR_COLOUR] = cv2.GC_BGD
    mask[seeds > 0] = cv2.GC_FGD
    if not np.isin(mask, (cv2.GC_BGD, cv2.GC_PR_BGD)).any():
        fg = np.ones((h, w), bool)              # nothing on the image looks different
    else:
        bgd = np.zeros((1, 65), np.float64)
        fgd = np.zeros((1, 65), np.float64)
        # GrabCut initialises its colour models with k-means on OpenCV's (per-thread)
        # random generator; seeding it makes the same strokes give the same region
        cv2.setRNGSeed(0)
        try:
            cv2.grabCut(tex.bgr, mask, None, bgd, fgd, GRABCUT_ITERATIONS,
                        cv2.GC_INIT_WITH_MASK)
            fg = (mask == cv2.GC_FGD) | (mask == cv2.GC_PR_FGD)
        except cv2.error:
            # GrabCut cannot fit its colour models on tiny or nearly single-colour
            # images; then the region is the pixels of the exemplar's colours
            fg = (dist < NEAR_COLOUR) | (seeds > 0)
    fg = _tidy(fg, seeds, tex.spacing * tex.scale)
    near = dist < NEAR_COLOUR
    # a region with no texture in it (one flat colour, smooth shading) has nothing for the
    # split to part: its statistics are then never made (about 100 ms a spacing on 600 x 600)
    if not split or tex.textureless(fg):
        return fg, near, np.zeros((h, w), bool)
    newest = shifted[-max(2, len(shifted) // 3):]
    island = _colour_island(fg, dist, tex.spacing * tex.scale)
    kept = split_by_texture(tex, fg, seeds, _seed_pixels(newest, tex.scale, (h, w)),
                            stroke_ids=_stroke_ids(shifted, tex.scale, (h, w)),
                            jumped=_jumped(shifted, tex.spacing),
                            at_least=ISLAND_SEPARATION if island else 0.0)
    return kept, near, fg & ~kept


ISLAND_RING = 1.0
"""The ring round a region that :func:`_colour_island` looks at, in spacings..."""

ISLAND_SHARE = 0.9
"""...and the share of its pixels that must be of other colours than the exemplar's
(beyond :data:`NEAR_COLOUR`: GrabCut's probable or sure background) for the region to be
an island of its colour.  Beyond :data:`FAR_COLOUR` was tried first: a red rubble wall on
ochre worn wood, parted from it by GrabCut, had only 20% of its ring that far (97%
beyond :data:`NEAR_COLOUR`), and its stones were cut off (IoU 0.78)."""

ISLAND_SEPARATION = 6.0
"""Pooled deviations a texture split of an island of one colour must reach.  Measured on
photographed textures: inside an island of its colour one material's own variations split
3.7-4.3 deviations apart (a veneer's figure from its straight grain, a rubble wall's smooth
stones from its joints, tiles from their grout); two materials of one colour touching
split 4.2-10 apart (grass and gravel 4.2-5.0, brick and gravel 6-10), so in an island only
the clearest of those still part."""


def _colour_island(region: np.ndarray, dist: np.ndarray, spacing_px: float) -> bool:
    """Whether ``region`` (h, w bool) is ringed by other colours: ``dist`` (h, w)
    is each pixel's colour distance from the exemplar's colours, ``spacing_px`` the
    spacing in working pixels.  The ring is read within the picture only; a region that
    fills it has none and is no island.

    A texture split is for two materials of one colour that touch, most often side by
    side across the picture; inside an island of one colour a split more often parts one
    material's own variations (a veneer's figure from its straight grain, tiles from their
    grout), which the strokes' scale sees as two textures: there a split must be clearer
    (:data:`ISLAND_SEPARATION`)."""
    r = max(1, int(round(ISLAND_RING * spacing_px)))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    ring = (cv2.dilate(region.astype(np.uint8), kernel) > 0) & ~region
    count = np.count_nonzero(ring)
    if count < 4 * r:
        return False
    return np.count_nonzero(ring & (dist > NEAR_COLOUR)) >= ISLAND_SHARE * count


MOVE_REACH = 2.0
"""A stroke starts somewhere new when its centre lies more than this many spacings from
every earlier stroke's."""


def _jumped(exemplar: Sequence[Stroke], spacing: float) -> np.ndarray:
    """(K,) bool: each stroke lies beyond :data:`MOVE_REACH` spacings of all earlier ones."""
    cents = np.array([s.centroid for s in exemplar], np.float64).reshape(-1, 2)
    d = np.linalg.norm(cents[:, None] - cents[None], axis=2)
    d[np.triu_indices(len(cents))] = np.inf
    return d.min(axis=1) > MOVE_REACH * spacing


def _stroke_ids(exemplar: Sequence[Stroke], scale: float, shape) -> np.ndarray:
    """(h, w) int32: 1 + the index of the newest stroke on each pixel, 0 elsewhere."""
    h, w = shape
    ids = np.zeros((h, w), np.int32)
    for k, s in enumerate(exemplar):
        one = _seed_pixels([s], scale, shape)
        ids[one > 0] = k + 1
    return ids


def _tidy(fg: np.ndarray, seeds: np.ndarray, spacing_px: float) -> np.ndarray:
    """Close gaps narrower than half a spacing and fill holes smaller than a spacing
    squared: GrabCut leaves pinholes at a texture's darkest grains."""
    r = max(1, int(round(spacing_px / 4)))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    closed = cv2.morphologyEx(fg.astype(np.uint8), cv2.MORPH_CLOSE, kernel) > 0
    holes = ~closed
    n, lab, stats, _ = cv2.connectedComponentsWithStats(holes.astype(np.uint8), connectivity=4)
    small = np.flatnonzero(stats[:, cv2.CC_STAT_AREA] < spacing_px ** 2)
    small = small[small > 0]
    if len(small):
        closed |= np.isin(lab, small)
    return closed | (seeds > 0)


def split_by_texture(tex: TextureFeatures, region: np.ndarray, seeds: np.ndarray,
                     recent: np.ndarray | None = None, *,
                     stroke_ids: np.ndarray | None = None,
                     jumped: np.ndarray | None = None,
                     at_least: float = 0.0) -> np.ndarray:
    """Keep the material of the seeds when ``region`` holds two textures.

    Parameters
    ----------
    tex : TextureFeatures
    region, seeds : (h, w) bool / uint8 arrays on ``tex``'s working copy
    recent : (h, w) uint8 array, optional
        The pixels of the newest strokes, which decide the side (default: all seeds).
        An exemplar can reach back over a few strokes of the previous material when
        both share their colour; the newest strokes say which one the artist is on.
    stroke_ids : (h, w) int array, optional
        1 + each seed pixel's stroke index in drawing order (0 off the strokes).  When
        the strokes, in order, lie first all on one side and then all on the other, the
        artist moved to the other material: its side is kept, however few strokes are on
        it yet, provided the first stroke on it started somewhere new (``jumped``).
    jumped : (K,) bool array, optional
        Per stroke, whether it lies away from all earlier ones; default: all True.
    at_least : float, optional
        Pooled deviations every split must lie apart, over its own threshold
        (:data:`ISLAND_SEPARATION` for a region ringed by other colours).

    Returns
    -------
    (h, w) bool array, ``region`` or the part of it on the seeds' side.

    Notes
    -----
    The texture channels inside the region are clustered in two (k-means, then up to
    :data:`SPLIT_REFINE` rounds of reassignment by the clusters' linear discriminant,
    started again from a cut between materials moved either way,
    :data:`SPLIT_RESTARTS`); the discriminant projects every pixel onto one axis.  The
    same is tried from the newest strokes' own pixels against the rest
    (:data:`SEEDED_SEPARATION`), and of all these the split furthest apart that makes a
    few compact parts is kept.  When the clusters lie at
    least :data:`SPLIT_SEPARATION` pooled standard deviations apart, the smaller holds
    :data:`SPLIT_MIN_SHARE` of the region, their mean colours lie within
    :data:`SPLIT_MAX_COLOUR`, and :data:`SEED_AGREEMENT` of the newest
    strokes' pixels lie on one side, the region keeps the pixels on the seeds' side
    of the midpoint between the two means.  The statistics are blurred over about a
    spacing, and the midpoint of a blurred step is where the step was, so the cut lands on
    the boundary.  When none of these splits holds, one is grown from the strokes
    (:func:`_grown_from_seeds`): a thin shape of another material is too small a share of
    the region for the clusters to find it.
    """
    region = np.asarray(region, bool)
    feats = tex.features_within(region)[..., TEXTURE_CHANNELS]
    # a second, wider window for the split: within one material the statistics wander
    # over a few spacings, and at 1.25 spacings the clusters of grass and gravel overlap
    sigma = SPLIT_WINDOW * tex.window
    if sigma > 0:
        feats = cv2.GaussianBlur(np.ascontiguousarray(feats), (0, 0), sigma,
                                 borderType=cv2.BORDER_REFLECT).reshape(feats.shape)
    samples = feats[region]
    if len(samples) < 64:
        return region
    pick = np.arange(len(samples))
    if len(samples) > SPLIT_SAMPLES:
        pick = np.linspace(0, len(samples) - 1, SPLIT_SAMPLES).astype(int)
        samples = samples[pick]
    samples = np.ascontiguousarray(samples, np.float32)
    colour = tex.colour[region][pick] * 10.0
    cv2.setRNGSeed(0)
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 1e-3)
    _, labels, _ = cv2.kmeans(samples, 2, None, criteria, 2, cv2.KMEANS_PP_CENTERS)
    centred = _centred(samples)          # every start refines the same samples
    needed = max(SPLIT_SEPARATION, at_least)
    tried = [(_refined_from(centred, labels.ravel()), needed)]
    if tried[0][0] is not None and tried[0][0][3] >= SPLIT_SEPARATION:
        # hard EM stops at the first stable cut, and k-means's cut can put a part of one
        # material that wanders (the moon's rocky rims) with the other: the cut moved
        # either way along the refined discriminant starts it again.  Only a cut that
        # already parts two materials is moved: the restarts place it, they do not look
        # for a split within one material
        lab, axis, mid = tried[0][0][:3]
        proj = centred[0] @ axis + float(centred[2] @ axis)
        gap = float(proj[lab == 1].mean() - proj[lab == 0].mean())
        tried += [(_refined_from(centred, (proj > mid + shift * gap).astype(np.int32)),
                   needed) for shift in SPLIT_RESTARTS]
    # the newest strokes start another split and decide the side: an exemplar can reach
    # back over the previous material
    deciding = seeds if recent is None or not (recent > 0).any() else recent
    seeded = feats[(deciding > 0) & region]
    if len(seeded) >= 16:
        tried.append((_refined_from(centred, _seeded_labels(samples, seeded)),
                      max(SEEDED_SEPARATION, at_least)))
    score = None
    # the split furthest apart that makes a few compact parts
    for refined, needed in sorted((t for t in tried if t[0] is not None),
                                  key=lambda t: -t[0][3]):
        cut = _split_score(feats, region, colour, refined, needed)
        if cut is not None and _interface_ratio(cut > 0, region) <= SPLIT_MAX_INTERFACE:
            score = cut
            break
    if score is None:
        # no split of the whole region: a thin shape of another material (a band a few
        # spacings wide) is too small a share of it for k-means, and the hard EM drifts
        # off it even started from the true masks; grown from the strokes with the
        # strokes' side kept connected to them, the split finds it
        grown = _grown_from_seeds(tex, feats, region, seeds, samples, pick, centred,
                                  stroke_ids, jumped, at_least)
        if grown is None:
            return region
        if stroke_ids is not None and _moved_to(np.where(grown, 1.0, -1.0), stroke_ids,
                                                jumped) is False:
            # the artist hatched the thin shape and moved off it: the rest is theirs now
            return region & ~grown
        return grown | (region & (seeds > 0))
    score = _rescored_on_cores(tex, feats, region, score)
    moved = None if stroke_ids is None else _moved_to(score, stroke_ids, jumped)
    if moved is not None:
        above = 1.0 if moved else 0.0
    else:
        if not (deciding > 0).any():
            return region
        above = float((score[deciding > 0] > 0).mean())
        if SEED_AGREEMENT > above > 1 - SEED_AGREEMENT:
            return region            # the strokes cover both textures: to the artist, one
    keep = region & ((score > 0) if above >= 0.5 else (score <= 0))
    return keep | (region & (seeds > 0))


GROWN_ROUNDS = 8
"""Rounds of the split grown from the strokes (:func:`_grown_from_seeds`)."""

GROWN_START = 1.0
"""The grown split starts only when the strokes' mean statistics lie this many of the
region's deviations from its mean (on a flat colour they do not)."""

GROWN_SEPARATION = 3.8
"""The grown side counts as another material when, leaving out a window's width either
side of its edge, it lies this many pooled deviations from the rest..."""

GROWN_MAX_COLOUR = 2.0
"""...their mean colours at the strokes' scale lie within this distance (half
:data:`SPLIT_MAX_COLOUR`: a thin shape's texture difference is weak, and a part of one
material that wanders in texture, the moon's craters, the fur by a horse's legs, also
differs a little in colour)..."""

GROWN_MAX_SHARE = 0.5
"""...it holds at most this share of the region (and at least :data:`SPLIT_MIN_SHARE`)..."""

GROWN_MAX_HALF_WIDTH = 6.0
"""...and it is thin: no pixel of it lies more than this many spacings from its edge (the
side grown on the gravel sliver, six spacings across, reaches 4.9 with a patch of the grass
beside it; the wander a brick wall grew, 11)."""


def _grown_from_seeds(tex: TextureFeatures, feats: np.ndarray, region: np.ndarray,
                      seeds: np.ndarray, samples: np.ndarray, pick: np.ndarray,
                      centred: tuple[np.ndarray, np.ndarray, np.ndarray],
                      stroke_ids: np.ndarray | None = None,
                      jumped: np.ndarray | None = None,
                      at_least: float = 0.0) -> np.ndarray | None:
    """(h, w) bool: the part of ``region`` of the strokes' material, grown from the strokes
    ``seeds`` on the split's statistics ``feats`` (h, w, C); None when it is not another
    material than the rest (:data:`GROWN_SEPARATION`, :data:`GROWN_MAX_COLOUR`,
    :data:`GROWN_MAX_SHARE`, :data:`GROWN_MAX_HALF_WIDTH`, and :data:`SEED_AGREEMENT` of
    the strokes' pixels on it, unless the strokes in drawing order moved between it and
    the rest: ``stroke_ids`` and ``jumped`` as in :func:`split_by_texture`, read by
    :func:`_moved_to`; and at least ``at_least`` deviations apart).

    ``samples`` (N, C) are the split's samples of the region, ``pick`` (N,) their indices
    among the region's pixels (in ``feats[region]`` order) and ``centred`` their
    :func:`_centred`.  Started from the discriminant between the strokes' statistics and
    all of the region, each round smooths the side of the strokes over a window, keeps
    its parts that hold a stroke, and fits the discriminant again between that side and
    the rest.
    """
    seeded = feats[(seeds > 0) & region]
    if len(seeded) < 16 or len(samples) < 64:
        return None
    x, gram, centre = centred
    # the strokes' mean against the region's spread: on a flat colour nothing stands out,
    # and nothing more is computed
    spread = gram / max(len(x) - 1, 1) + SPREAD_FLOOR ** 2 * np.eye(len(centre))
    offset = seeded.mean(axis=0, dtype=np.float64) - centre
    if float(offset @ np.linalg.solve(spread, offset)) < GROWN_START ** 2:
        return None
    labels = _seeded_labels(samples, seeded)
    flat = feats.reshape(-1, feats.shape[-1])
    side = None
    for _ in range(GROWN_ROUNDS):
        if min(labels.mean(), 1 - labels.mean()) < 0.02:
            return None
        axis, mid, _, _ = _discriminant(x, gram, labels)
        above = ((flat @ axis.astype(np.float32)).reshape(region.shape)
                 > mid + float(centre @ axis)) & region
        above = above.astype(np.float32)
        smooth = (cv2.GaussianBlur(above, (0, 0), tex.window) > 0.5) & region
        n, parts = cv2.connectedComponents(smooth.astype(np.uint8), connectivity=8)
        held = np.zeros(n, bool)
        held[parts[(seeds > 0) & smooth]] = True
        held[0] = False
        grown = held[parts]
        if side is not None and (grown == side).all():
            break
        side = grown
        labels = side[region][pick].astype(np.int32)
    area = np.count_nonzero(region)
    if side is None or not SPLIT_MIN_SHARE * area <= np.count_nonzero(side) <= \
            GROWN_MAX_SHARE * area:
        return None
    # the grown split is for thin shapes, which the clusters miss; a thick part that
    # stands out from one material where the strokes are is that material's own wander
    # (a photographed brick wall grew a side 27% of it, 4.0 deviations apart)
    depth = cv2.distanceTransform(side.astype(np.uint8), cv2.DIST_L2, 3)
    if depth.max() > GROWN_MAX_HALF_WIDTH * tex.spacing * tex.scale:
        return None
    # as for the other splits: strokes that straddle the cut mean one material to the
    # artist (on one photographed brick wall, half of them fell outside a side grown
    # 4.0 deviations from the rest), unless they lie, in drawing order, first on one side
    # and then on the other: the artist moved between the materials (:func:`_moved_to`)
    if np.count_nonzero(side & (seeds > 0)) < SEED_AGREEMENT * np.count_nonzero(
            (seeds > 0) & region) and (stroke_ids is None or _moved_to(
                np.where(side, 1.0, -1.0), stroke_ids, jumped) is None):
        return None
    colour = tex.colour * 10.0
    gap = colour[side].mean(axis=0) - colour[region & ~side].mean(axis=0)
    if np.linalg.norm(gap * np.sqrt(DISTANCE_WEIGHTS)) > GROWN_MAX_COLOUR:
        return None
    # the edge's own pixels mix the two sides' windows: left out of the comparison
    inner = depth > tex.window
    outer = cv2.distanceTransform((~side).astype(np.uint8), cv2.DIST_L2, 3) > tex.window
    cores = _core_discriminant(flat, inner & region, outer & region)
    if cores is None:
        return None
    axis, mid, separation, diff = cores
    if separation < max(GROWN_SEPARATION, at_least) or np.abs(diff).max() < SPLIT_MIN_UNITS:
        return None
    # the side was grown from the discriminant of all its pixels, whose windows by the
    # edge straddle it (as :func:`_rescored_on_cores` says of a cluster split's thin side):
    # cut again at the midpoint between the two sides' inner pixels, connected to the
    # strokes as before
    above = ((flat @ axis.astype(np.float32)).reshape(region.shape) > mid) & region
    smooth = (cv2.GaussianBlur(above.astype(np.float32), (0, 0), tex.window) > 0.5) & region
    n, parts = cv2.connectedComponents(smooth.astype(np.uint8), connectivity=8)
    held = np.zeros(n, bool)
    held[parts[(seeds > 0) & smooth]] = True
    held[0] = False
    recut = held[parts]
    # the recut is the side's own edge placed again: it answers to the same bounds
    kept = np.count_nonzero(recut)
    if not SPLIT_MIN_SHARE * area <= kept <= GROWN_MAX_SHARE * area or \
            cv2.distanceTransform(recut.astype(np.uint8), cv2.DIST_L2, 3).max() > \
            GROWN_MAX_HALF_WIDTH * tex.spacing * tex.scale:
        return side
    # a look-alike patch of the neighbour beside the thin shape lies on the shape's side
    # of the cut without being its blurred edge: kept only what the blur can carry
    trimmed = _within_blur_of_confident(flat, axis, mid, inner & region, recut, tex.window)
    if trimmed is not None and np.count_nonzero(trimmed) >= SPLIT_MIN_SHARE * area:
        return trimmed
    return recut


GROWN_CONFIDENT = 0.75
"""A pixel of the grown side is clearly of the thin shape when its projection on the
sides' discriminant lies this share of the way from the cut to the mean of the side's
inner pixels.  The region hardly depends on it: 0.6 to 0.9 give the benchmark's gravel
sliver an IoU of 0.859-0.862 (0.806 without the trim)."""


def _within_blur_of_confident(flat: np.ndarray, axis: np.ndarray, mid: float,
                              inner: np.ndarray, side: np.ndarray,
                              window: float) -> np.ndarray | None:
    """(h, w) bool: the pixels of ``side`` (its parts holding a stroke) within the blur's
    reach of a pixel clearly of it (:data:`GROWN_CONFIDENT`); None when nothing is clear.

    The statistics are a step blurred by the window and the split's window over it (a
    Gaussian of ``window * sqrt(1 + SPLIT_WINDOW ** 2)``): on the side of a true edge the
    projection climbs from the cut to ``GROWN_CONFIDENT`` of the way within
    ``sigma * Phi^-1((1 + GROWN_CONFIDENT) / 2)``.  A part of the side farther than that
    from every clear pixel is no blurred edge but a patch of the neighbour that happens to
    look a little like the shape (grass with round clover leaves beside a gravel band: a
    finger of it reached 3-5 spacings out at a third of the way).  ``flat`` (h * w, C) are
    the statistics, ``axis`` and ``mid`` the discriminant, ``inner`` the side's inner
    pixels.  What is kept is not split again into parts that hold a stroke: a neck too
    thin to hold clear pixels would cut off the far half of a dumbbell of one texture.
    """
    proj = (flat @ axis.astype(np.float32)).reshape(side.shape) - np.float32(mid)
    if not inner.any():
        return None
    top = float(proj[inner].mean())
    if not top > 0:
        return None
    clear = side & (proj > GROWN_CONFIDENT * top)
    if not clear.any():
        return None
    sigma = window * float(np.hypot(1.0, SPLIT_WINDOW))
    # scipy.special comes with scipy.spatial; statistics would add to the cold start
    from scipy.special import ndtri
    reach = sigma * float(ndtri((1.0 + GROWN_CONFIDENT) / 2.0))
    to_clear = cv2.distanceTransform((~clear).astype(np.uint8), cv2.DIST_L2, 3)
    kept = side & (to_clear <= reach)
    return kept if kept.any() else None


def _core_discriminant(flat: np.ndarray, inner: np.ndarray, outer: np.ndarray
                       ) -> tuple[np.ndarray, float, float, np.ndarray] | None:
    """:func:`_discriminant` of the two sides' inner pixels: ``inner`` and ``outer`` (h, w
    bool, disjoint) are each side's pixels away from the cut, ``flat`` (h * w, C) the
    statistics; at most :data:`SPLIT_SAMPLES` pixels, evenly spread, are used.  Returns
    (axis (C,), midpoint on the statistics as they are, separation, difference of the
    means (C,), ``inner`` minus ``outer``), or None when either side has under 16 pixels."""
    if np.count_nonzero(inner) < 16 or np.count_nonzero(outer) < 16:
        return None
    used = np.flatnonzero((inner | outer).ravel())
    used = used[np.linspace(0, len(used) - 1, min(len(used), SPLIT_SAMPLES)).astype(int)]
    x, gram, centre = _centred(flat[used])
    axis, mid, separation, diff = _discriminant(x, gram, inner.ravel()[used].astype(np.int32))
    return axis, mid + float(centre @ axis), separation, diff


def _rescored_on_cores(tex: TextureFeatures, feats: np.ndarray, region: np.ndarray,
                       score: np.ndarray) -> np.ndarray:
    """``score`` (h, w) of a cluster split of ``region`` whose one side is thin (no pixel
    over :data:`GROWN_MAX_HALF_WIDTH` spacings inside it), fitted again on the pixels a
    window inside either side; other splits' ``score`` as it is.

    The clusters' means count the pixels by the cut, whose windows straddle it; a thin
    band has many such pixels for its area, so its mean slides towards the other side's
    and the midpoint between the two with it: the band came out about a spacing too wide
    on either edge.  Between the means of the two sides' inner pixels the midpoint of the
    blurred step is where the step is.  On thick sides (a blob, half the picture) the
    refit measured no better (brick blobs 0.951 -> 0.938), so they keep their cut.
    ``feats`` (h, w, C) are the statistics the split was found on.
    """
    win = tex.window
    pos = (score > 0) & region
    depth_in = cv2.distanceTransform(pos.astype(np.uint8), cv2.DIST_L2, 3)
    depth_out = cv2.distanceTransform((region & ~pos).astype(np.uint8), cv2.DIST_L2, 3)
    thin = GROWN_MAX_HALF_WIDTH * tex.spacing * tex.scale
    if min(depth_in.max(), depth_out.max()) > thin:
        return score
    flat = feats.reshape(-1, feats.shape[-1])
    cores = _core_discriminant(flat, depth_in > win, depth_out > win)
    if cores is None:
        return score
    axis, mid = cores[:2]
    return (flat @ axis.astype(np.float32)).reshape(region.shape) - mid


def _refined_from(centred: tuple[np.ndarray, np.ndarray, np.ndarray], labels: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, float, float, np.ndarray] | None:
    """:func:`_refined` of two clusters started from ``labels`` (N,), or None when the
    start or the result is one cluster (its smaller side under :data:`SPLIT_MIN_SHARE`:
    a flat colour seen from seeds)."""
    if min(labels.mean(), 1 - labels.mean()) < SPLIT_MIN_SHARE:
        return None
    refined = _refined(centred, labels)
    if min(refined[0].mean(), 1 - refined[0].mean()) < SPLIT_MIN_SHARE:
        return None
    return refined


def _split_score(feats: np.ndarray, region: np.ndarray, colour: np.ndarray,
                 refined: tuple[np.ndarray, np.ndarray, float, float, np.ndarray],
                 separation_needed: float) -> np.ndarray | None:
    """(h, w) signed distance of every pixel to the cut between two materials, or None
    when the clusters ``refined`` (:func:`_refined_from`) are not two materials.

    ``colour`` (N, 3) is the Lab at the strokes' scale of the N samples the clusters were
    refined on; the clusters must lie within :data:`SPLIT_MAX_COLOUR` of each other in
    colour, ``separation_needed`` deviations apart and one feature unit apart (whether the
    cut makes a few compact parts is for the caller to check).
    """
    labels, axis, mid, separation, diff = refined
    colour_gap = (colour[labels == 0].mean(axis=0) - colour[labels == 1].mean(axis=0))
    if np.linalg.norm(colour_gap * np.sqrt(DISTANCE_WEIGHTS)) > SPLIT_MAX_COLOUR:
        return None
    if separation < separation_needed or np.abs(diff).max() < SPLIT_MIN_UNITS:
        return None
    score = feats.reshape(-1, feats.shape[-1]) @ axis.astype(np.float32)
    return score.reshape(region.shape) - mid


def _seeded_labels(samples: np.ndarray, seeded: np.ndarray) -> np.ndarray:
    """(N,) two clusters of ``samples`` (N, C): the side of the discriminant between the
    strokes' own statistics ``seeded`` (M, C) and all samples that the strokes lie on."""
    both = np.concatenate([seeded, samples]).astype(np.float64)
    centre = both.mean(axis=0)
    x = both - centre
    is_seed = np.zeros(len(both), np.int32)
    is_seed[:len(seeded)] = 1
    axis, mid, _, _ = _discriminant(x, x.T @ x, is_seed)
    return (x[len(seeded):] @ axis > mid).astype(np.int32)


def _centred(samples: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x, x.T @ x, centre) of ``samples`` (N, C): the samples less their mean (N, C),
    float64, their Gram matrix (C, C), the same for every assignment, and the mean (C,)."""
    centre = samples.mean(axis=0, dtype=np.float64)
    x = samples.astype(np.float64) - centre
    return x, x.T @ x, centre


def _refined(centred: tuple[np.ndarray, np.ndarray, np.ndarray], labels: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, float, float, np.ndarray]:
    """Two clusters of samples (:func:`_centred`) reassigned by their discriminant until
    stable.

    k-means cuts along the widest spread of the statistics, which within a material is
    often not the direction that tells two materials apart; reassigning every sample to
    its side of the discriminant (hard EM of two Gaussians of one shape) turns the cut
    towards that direction.  Returns (labels (N,), then :func:`_discriminant`'s four
    values).
    """
    x, gram, centre = centred
    axis, mid, separation, diff = _discriminant(x, gram, labels)
    for _ in range(SPLIT_REFINE):
        moved = (x @ axis > mid).astype(labels.dtype)
        if (moved == labels).all() or min(moved.mean(), 1 - moved.mean()) < SPLIT_MIN_SHARE:
            break
        labels = moved
        axis, mid, separation, diff = _discriminant(x, gram, labels)
    return labels, axis, mid + float(centre @ axis), separation, diff


def _discriminant(x: np.ndarray, gram: np.ndarray, labels: np.ndarray
                  ) -> tuple[np.ndarray, float, float, np.ndarray]:
    """Linear discriminant of two labelled clusters of centred samples ``x`` (N, C),
    whose ``gram`` is x.T @ x (C, C).

    Returns (axis (C,), midpoint on it, separation in pooled deviations, difference of
    the means (C,), cluster 1 minus cluster 0); cluster 1 lies above the midpoint.
    """
    n = len(x)
    ones = labels.astype(np.float64)
    n_b = float(ones.sum())
    n_a = n - n_b
    sum_b = ones @ x
    mean_b = sum_b / n_b
    mean_a = -sum_b / n_a                 # x is centred: the two sums cancel
    # within-cluster scatter from the shared Gram matrix: one pass per assignment
    scatter = gram - n_a * np.outer(mean_a, mean_a) - n_b * np.outer(mean_b, mean_b)
    pooled = scatter / (n - 2)
    # a floor of a quarter unit per channel: inside a flat colour the statistics hardly
    # vary, and a sliver of edge pixels would otherwise sit "many deviations" away
    pooled += SPREAD_FLOOR ** 2 * np.eye(pooled.shape[0])
    diff = mean_b - mean_a
    axis = np.linalg.solve(pooled, diff)
    separation = float(np.sqrt(max(diff @ axis, 0.0)))
    mid = float((mean_a + mean_b) @ axis / 2)
    return axis, mid, separation, diff


def _interface_ratio(side: np.ndarray, region: np.ndarray) -> float:
    """Length of the interface between the two sides within ``region`` over the square
    root of the smaller side's area (3.5 for a disk, about 2 for a straight cut across,
    far more for a patchwork of islands)."""
    inside_h = region[:, 1:] & region[:, :-1]
    inside_v = region[1:] & region[:-1]
    length = (np.count_nonzero(inside_h & (side[:, 1:] != side[:, :-1]))
              + np.count_nonzero(inside_v & (side[1:] != side[:-1])))
    smaller = min(np.count_nonzero(side & region), np.count_nonzero(~side & region))
    return float(length) / max(np.sqrt(smaller), 1.0)


def _moved_to(score: np.ndarray, stroke_ids: np.ndarray,
              jumped: np.ndarray | None = None) -> bool | None:
    """The side (True: score > 0) the artist moved to, or None when the strokes in drawing
    order do not go from all on one side to all on the other.

    Each stroke counts on a side when :data:`SEED_AGREEMENT` of its pixels are; a stroke
    that is not clearly on one side leaves the decision to the newest strokes' majority
    when it is the newest, and is passed over before the move as long as
    :data:`SEED_AGREEMENT` of the strokes before it are clearly on the other side.
    """
    ids = stroke_ids.ravel()
    on = ids > 0
    if not on.any():
        return None
    n = int(ids.max())
    count = np.bincount(ids[on], minlength=n + 1)[1:]
    above = np.bincount(ids[on], (score.ravel()[on] > 0).astype(np.float64),
                        minlength=n + 1)[1:]
    drawn = count > 0
    share = above[drawn] / count[drawn]
    starts = np.ones(n, bool) if jumped is None else np.asarray(jumped, bool)[:n]
    starts = starts[drawn]
    side = np.where(share >= SEED_AGREEMENT, 1, np.where(share <= 1 - SEED_AGREEMENT, -1, 0))
    if len(side) < 2 or side[-1] == 0:
        return None
    run = int(np.flatnonzero(np.append(side[::-1] != side[-1], True))[0])
    before = side[:len(side) - run]
    # within one material a stroke by the last ones can fall on a patch of the other
    # side; moving to another material is starting somewhere new.  A stroke before the
    # move that straddles the edge (one of 50 on the gravel sliver had 79% of its pixels
    # on the sliver's side) does not undo it; one on the new side does
    if (len(before) and not (before == side[-1]).any()
            and (before == -side[-1]).mean() >= SEED_AGREEMENT
            and starts[len(side) - run]):
        return bool(side[-1] > 0)
    return None


LABEL_DETAIL = 1.0 / 3.0
"""Where the label and the colour region disagree, parts narrower than twice this many
spacings do not count: the segmentation's boundary is ragged at the pixel level along a
material's rim, and a sliver of a stroke's width is no evidence of another object."""


OBJECT_SPREAD = FAR_COLOUR / 2
"""Strokes whose own colours at their scale spread this far or more (the root of the summed
lightness-weighted Lab variances) cross parts of clearly different colours: the artist is
hatching an object of several colours, not one material.  Strokes split between two
colours :data:`FAR_COLOUR` apart spread half that.  At :data:`NEAR_COLOUR` the light and
the shade of one red saucer (spread 9.5) counted as an object's parts, and the cup's white
rim, its crema and the spoon beside it were added to the saucer; the objects of
``bench/bench_regions.py`` spread 13-16 when completing them matters."""

OBJECT_REACH = 0.5
"""How far round the colour region the object's parts of other colours are looked for, in
square roots of the region's area."""

def crosses_colours(reference: Reference, exemplar: Sequence[Stroke]) -> bool:
    """Whether the strokes' own colours at their scale spread :data:`OBJECT_SPREAD` or
    more: they are drawn across parts of clearly different colours (an object of several
    colours), not over one material."""
    exemplar = list(exemplar)
    if len(exemplar) < 2:
        return False
    tex = texture_features(reference, exemplar_spacing(exemplar))
    seeds = _seed_pixels(exemplar, tex.scale, tex.shape)
    weights = np.sqrt(DISTANCE_WEIGHTS).astype(np.float32)
    own = tex.colour[seeds > 0] * np.float32(10.0) * weights
    return len(own) >= 2 and float(np.sqrt(own.var(axis=0).sum())) >= OBJECT_SPREAD


def complete_object(reference: Reference, exemplar: Sequence[Stroke],
                    colour: ColourRegion, crosses: bool | None = None) -> np.ndarray:
    """(H, W) bool: the colour region with the parts of other colours of the object the
    strokes are drawn across.

    The colour region covers what looks like the strokes' colours: right for a material,
    but on a photographed object (a cup and its saucer, lit and in shade) it leaves the
    object's other parts out, and the hatch then has holes the artist never leaves.  When
    the strokes' own colours spread at least :data:`OBJECT_SPREAD` (they cross parts of
    clearly different colours), GrabCut runs once more on the working copy: the region is
    sure foreground; within :data:`OBJECT_REACH` of it, the pixels of other colours are
    probable foreground and those of the exemplar's colours probable background (GrabCut
    decides both); a same-coloured neighbour of another material
    (``colour.other_material``: what the texture split or the label took off) and
    everything farther are sure background.  GrabCut's two colour models then keep what
    is more like the object than like its surroundings.  The built-in segmentation's
    labels cannot do this: they cut an object at every change of colour and merge a part
    into a surrounding of a near colour.

    Parameters
    ----------
    reference : Reference
    exemplar : sequence of Stroke, reference pixels
    colour : ColourRegion, from :func:`colour_region_parts` (its region possibly bounded)
    crosses : bool, optional
        :func:`crosses_colours` of the exemplar, when the caller has it (default: found).

    Returns
    -------
    (H, W) bool array: ``colour.region`` itself for strokes of one colour.
    """
    region = np.asarray(colour.region, bool)
    exemplar = list(exemplar)
    if not region.any() or len(exemplar) < 2:
        return region
    if not (crosses_colours(reference, exemplar) if crosses is None else crosses):
        return region
    spacing = exemplar_spacing(exemplar)
    tex = texture_features(reference, spacing)
    h, w = tex.shape
    inside = cv2.resize(region.astype(np.uint8), (w, h), interpolation=cv2.INTER_AREA) > 0
    if not inside.any():
        return region
    near = cv2.resize(np.asarray(colour.like_exemplar, np.uint8), (w, h),
                      interpolation=cv2.INTER_AREA) > 0
    reach = OBJECT_REACH * np.sqrt(np.count_nonzero(inside))
    around = cv2.distanceTransform((~inside).astype(np.uint8), cv2.DIST_L2, 3) <= reach
    neighbour = np.zeros((h, w), bool)
    if colour.other_material is not None:
        neighbour = cv2.resize(np.asarray(colour.other_material, np.uint8), (w, h),
                               interpolation=cv2.INTER_AREA) > 0
    candidate = around & ~inside & ~neighbour
    if not candidate.any():
        return region
    # GrabCut on the candidates' box and a margin of surroundings: beyond it all is sure
    # background, which only the background's colour model would see
    rs, cs = mask_box(around)
    margin = int(np.ceil(reach)) + 2
    y0, y1 = max(rs.start - margin, 0), min(rs.stop + margin, h)
    x0, x1 = max(cs.start - margin, 0), min(cs.stop + margin, w)
    mask = np.full((y1 - y0, x1 - x0), cv2.GC_BGD, np.uint8)
    mask[candidate[y0:y1, x0:x1]] = cv2.GC_PR_FGD
    mask[(candidate & near)[y0:y1, x0:x1]] = cv2.GC_PR_BGD
    mask[inside[y0:y1, x0:x1]] = cv2.GC_FGD
    if not (mask == cv2.GC_BGD).any():
        return region
    bgd = np.zeros((1, 65), np.float64)
    fgd = np.zeros((1, 65), np.float64)
    cv2.setRNGSeed(0)
    try:
        cv2.grabCut(np.ascontiguousarray(tex.bgr[y0:y1, x0:x1]), mask, None, bgd, fgd,
                    GRABCUT_ITERATIONS, cv2.GC_INIT_WITH_MASK)
    except cv2.error:
        return region             # colour models that cannot be fitted: keep the colour
    parts = np.zeros((h, w), bool)
    parts[y0:y1, x0:x1] = (mask == cv2.GC_PR_FGD) & candidate[y0:y1, x0:x1]
    parts = _within_picture(parts, inside)
    if not parts.any():
        return region
    return _tidy(region | resize_mask(parts, region.shape), region, spacing)


def _within_picture(parts: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """``parts`` (h, w bool) less its connected parts that reach a side of the picture
    the object's part of the strokes' colours (``inside``, h, w bool) does not reach.

    An object's parts of other colours lie round its part of the strokes' colours; what
    runs off the picture where that part does not is its surroundings.  Hatching the
    shaded rim of a photographed saucer, the rim's light and shade made it an object of
    several colours, and the completion took the table round it, the cup, the crema and
    the spoon: 94% of the picture.  A subject the frame cuts keeps its parts along the
    side it is cut at.
    """
    n, labels = cv2.connectedComponents(parts.astype(np.uint8), connectivity=8)
    if n <= 1:
        return parts
    off = np.zeros(n, bool)
    for side, own in ((labels[0], inside[0]), (labels[-1], inside[-1]),
                      (labels[:, 0], inside[:, 0]), (labels[:, -1], inside[:, -1])):
        if not own.any():
            off[side] = True
    off[0] = False
    return parts & ~off[labels]


EDGE_BAND = 1.0
"""The region's edge is moved onto a colour edge (:func:`snapped_to_colour_edges`) at most
this many spacings either way; the colours of each side are learnt from the next
:data:`EDGE_BAND` spacings beyond."""

EDGE_COLOURS = 6
"""Colours (k-means centres) learnt for each side of the edge."""

EDGE_MARGIN = 0.75 * NEAR_COLOUR
"""A pixel of the band changes side only when its colour lies this much closer (in the
lightness-weighted Lab distance) to one side's colours than to the other's; elsewhere,
where two materials of one colour meet, the edge stays where the texture put it."""

EDGE_SAMPLES = 1500
"""Pixels of each ring (evenly spread) its colours are learnt from."""

EDGE_SMOOTHING = 0.25
"""The sides chosen pixel by pixel are blurred over this many spacings before the cut."""

EDGE_PX_PER_SPACING = 12.0
"""The edge is placed to a twelfth of a spacing: references are read at most at this many
pixels per spacing (full resolution when it is coarser)..."""

EDGE_MAX_PIXELS = 1_500_000
"""...and the region's box at most at this many pixels."""


def snapped_to_colour_edges(reference: Reference, region: np.ndarray, spacing: float,
                            working_scale: float = 0.0) -> np.ndarray:
    """(H, W) bool: ``region`` with its edge moved, within :data:`EDGE_BAND` spacings, onto
    the colour edge between the region and what lies round it.

    Regions are found on a working copy of about four pixels per spacing
    (:func:`core.texture.texture_features`), so their edge is placed to a quarter of a
    spacing, thin parts (a horse's tail and legs) are shaved and narrow notches bridged.
    Only the edge moves: a gap bridged deeper than :data:`EDGE_BAND` spacings into the
    region stays bridged.  Here the band along the
    edge is read again at up to :data:`EDGE_PX_PER_SPACING` pixels per spacing: each side's
    colours are learnt from a ring just beyond the band (:data:`EDGE_COLOURS` k-means
    centres each), every band pixel clearly nearer one side's colours
    (:data:`EDGE_MARGIN`) takes that side, the others keep theirs, and the choice is
    smoothed (:data:`EDGE_SMOOTHING`).

    Parameters
    ----------
    reference : Reference
    region : (H, W) bool array
    spacing : float, pixels
    working_scale : float, optional
        The scale the region was found at; nothing is done when the band could not be
        read at least 1.25 times finer (default: always done).

    Returns
    -------
    (H, W) bool array (``region`` itself when nothing is done).
    """
    region = np.asarray(region, bool)
    if not region.any() or not (np.isfinite(spacing) and spacing > 0):
        return region
    reach = int(np.ceil(2 * EDGE_BAND * spacing)) + 2
    rs, cs = mask_box(region, reach)
    box_pixels = (rs.stop - rs.start) * (cs.stop - cs.start)
    scale = min(1.0, EDGE_PX_PER_SPACING / spacing, np.sqrt(EDGE_MAX_PIXELS / box_pixels))
    if scale < 1.25 * working_scale:
        return region
    size = (max(1, int(round((cs.stop - cs.start) * scale))),
            max(1, int(round((rs.stop - rs.start) * scale))))
    if scale == 1.0:
        lab = reference.lab_crop(rs.start, rs.stop, cs.start, cs.stop) * np.float32(LAB_UNIT)
    else:
        # shrunk first: converting the whole box took 0.6 s at 8192 x 4096
        lab = _lab_of(cv2.resize(reference.pixels[rs, cs], size,
                                 interpolation=cv2.INTER_AREA))
    inside = resize_mask(region[rs, cs], (size[1], size[0]))
    band = EDGE_BAND * spacing * scale
    # the distance to the other side, inside and out (each transform is 0 on the other
    # side, so their sum is both): the band and the rings beyond it
    inside_u8 = inside.view(np.uint8)
    to_edge = cv2.distanceTransform(inside_u8, cv2.DIST_L2, 3)
    to_edge += cv2.distanceTransform(1 - inside_u8, cv2.DIST_L2, 3)
    in_band = to_edge <= band
    ring = ~in_band & (to_edge <= 2 * band)
    inner_ring = ring & inside
    outer_ring = ring & ~inside
    if min(np.count_nonzero(inner_ring), np.count_nonzero(outer_ring)) < 4 * EDGE_COLOURS:
        return region                      # no room round the region to learn its colours
    # both sides' colours in one product: the band's pixels are read once
    own = _ring_colours(lab[inner_ring])
    colours = np.concatenate([own, _ring_colours(lab[outer_ring])])
    # (centres, pixels): the reductions then run along rows (numpy's minimum over a
    # last axis of six took 1 ms per 40,000 pixels)
    weights = np.sqrt(DISTANCE_WEIGHTS).astype(np.float32)
    pixels = np.ascontiguousarray((lab[in_band] * weights).T)
    centres = colours * weights
    d2 = (np.float32(-2.0) * centres) @ pixels
    d2 += (centres ** 2).sum(1)[:, None]
    d2 += pixels[0] ** 2 + pixels[1] ** 2 + pixels[2] ** 2
    k = len(own)
    near_in = np.sqrt(np.maximum(d2[:k].min(axis=0), 0))
    near_out = np.sqrt(np.maximum(d2[k:].min(axis=0), 0))
    side = inside.astype(np.float32)
    chosen = side[in_band]
    chosen[near_in + EDGE_MARGIN < near_out] = 1.0
    chosen[near_out + EDGE_MARGIN < near_in] = 0.0
    side[in_band] = chosen
    sigma = max(0.5, EDGE_SMOOTHING * spacing * scale)
    side = cv2.GaussianBlur(side, (0, 0), sigma, borderType=cv2.BORDER_REPLICATE)
    snapped = np.where(in_band, side > 0.5, inside)
    out = region.copy()
    out[rs, cs] = resize_mask(snapped, (rs.stop - rs.start, cs.stop - cs.start))
    return out


def _ring_colours(lab: np.ndarray) -> np.ndarray:
    """(K, 3) k-means centres of a ring's colours ``lab`` (N, 3) float32 L*a*b*."""
    sample = lab[np.linspace(0, len(lab) - 1, min(len(lab), EDGE_SAMPLES)).astype(int)]
    cv2.setRNGSeed(0)
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 10, 0.5)
    _, _, centres = cv2.kmeans(np.ascontiguousarray(sample, np.float32),
                               min(EDGE_COLOURS, len(sample)), None, criteria, 1,
                               cv2.KMEANS_PP_CENTERS)
    return centres


LABEL_MAX_SPILL = 1.0
"""A label that holds more pixels outside the colour region than the region holds bounds
nothing: it runs across the boundaries colour and texture found (the built-in
segmentation merged the neighbour into the strokes' material), so where it cuts inside the
region is no evidence of another object either."""


def bound_by_label(colour: ColourRegion, label: np.ndarray, spacing: float,
                   point=None) -> np.ndarray:
    """(H, W) bool: the colour region, less what a label says belongs to another object.

    The paper intersects the colour and the label regions.  Here the label removes

    - pixels of the exemplar's own colours (``colour.like_exemplar``) that it puts in
      another segment: between parts of one colour the label is the only evidence of a
      boundary (a same-coloured object beside the shape);
    - pixels of other colours that it puts in another segment and that lie outside the
      convex hull of the part where colour and label agree (the one holding ``point``):
      GrabCut's colour model of a mixed-colour object also holds colours of what lies
      round it (a cat face's white fur and the white inside of the cup it is pasted on),
      and a hull round the object's agreed part is the least it can be said to cover;

    both in parts at least ``2 * LABEL_DETAIL`` spacings across.  Parts of other colours
    that GrabCut kept within that hull (a face's eyes, a crater, a shaded side) are parts
    of the object, which the segmentation cuts at every change of colour.

    Parameters
    ----------
    colour : ColourRegion
    label : (H, W) bool array, the label's region (:func:`label_region`)
    spacing : float, pixels, the strokes' spacing
    point : (2,) float, pixels (x, y), optional
        Where the strokes are (the newest one's centre): the agreed part is the one
        holding it or nearest to it (default: the largest).
    """
    if not (np.isfinite(spacing) and spacing > 0):
        raise ValueError(f"The spacing must be a positive number of pixels, got {spacing}.")
    region = np.asarray(colour.region, bool)
    label = np.asarray(label, bool)
    if label.shape != region.shape:
        raise ValueError(f"The label region is {label.shape} but the colour region is "
                         f"{region.shape}; pass masks of the reference's shape.")
    outside = region & ~label
    if not outside.any():
        return region
    if np.count_nonzero(label & ~region) > LABEL_MAX_SPILL * np.count_nonzero(region):
        return region
    rs, cs = mask_box(outside)
    r = max(1, int(round(LABEL_DETAIL * spacing)))
    # a margin of the disk's reach round the parts, so the opening sees their edges
    y0, y1 = max(rs.start - r, 0), min(rs.stop + r, region.shape[0])
    x0, x1 = max(cs.start - r, 0), min(cs.stop + r, region.shape[1])
    part = outside[y0:y1, x0:x1]
    like = np.asarray(colour.like_exemplar, bool)[y0:y1, x0:x1]
    own = part & like
    beyond = part & ~like
    if beyond.any():
        beyond &= ~_agreed_hull(region & label, point, (y0, y1, x0, x1))
    if not (own.any() or beyond.any()):
        return region
    # an opening by a disk of radius r, as two distance transforms: their cost does not
    # grow with r (an elliptic kernel's did: 0.83 s at 4096 x 4096 with 80 px spacing).
    # The two kinds opened apart: together, fragments of the exemplar's colours too
    # small to count joined the other colours round them and went with them
    wide = np.zeros(part.shape, bool)
    for kind in (own, beyond):
        if kind.any():
            wide |= dilate(erode(kind, r), r)
    out = region.copy()
    out[y0:y1, x0:x1] &= ~wide
    return out


def _agreed_hull(agreed: np.ndarray, point, box) -> np.ndarray:
    """(y1 - y0, x1 - x0) bool: within ``box`` (y0, y1, x0, x1), the filled convex hull
    of the connected part of ``agreed`` (H, W bool) holding ``point`` (x, y pixels) or
    nearest it, or of its largest part when ``point`` is None; all False when ``agreed``
    is empty."""
    y0, y1, x0, x1 = box
    hull = np.zeros((y1 - y0, x1 - x0), np.uint8)
    if not agreed.any():
        return hull.astype(bool)
    # the parts' outer outlines, not their labelled pixels: 34 ms against 0.76 s for a
    # disk of 10 Mpx on 8192 x 4096; found in the parts' box
    rs, cs = mask_box(agreed)
    outlines, _ = cv2.findContours(np.ascontiguousarray(agreed[rs, cs]).view(np.uint8),
                                   cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE,
                                   offset=(cs.start, rs.start))
    if point is None:
        best = max(outlines, key=cv2.contourArea)
    else:
        at = (float(point[0]) - 0.5, float(point[1]) - 0.5)   # pixel centres are at k + 0.5
        best = max(outlines, key=lambda c: cv2.pointPolygonTest(c, at, True))
    cv2.fillPoly(hull, [cv2.convexHull(best)], 1, offset=(-x0, -y0))
    return hull.astype(bool)


def label_region(reference: Reference, label: int) -> np.ndarray:
    """(H, W) bool: the pixels of the material carrying ``label``.

    With the caller's labels, exactly the pixels of that label; with the built-in
    segmentation, the label's segment and the touching segments of the same material
    (:func:`core.texture.material_labels`), and the pixels of its colour in the segments
    it touches (:func:`core.texture.material_region`).
    """
    return material_region(reference, label)


def nearest_component(mask: np.ndarray, point) -> np.ndarray:
    """The connected part of ``mask`` that contains ``point``, or the nearest one to it.

    Parameters
    ----------
    mask : (H, W) bool array
    point : (2,) float, pixels (x, y); off the image it is moved onto the border.
    """
    mask = np.asarray(mask, bool)
    if not mask.any():
        return mask.copy()
    h, w = mask.shape
    col = int(np.clip(np.floor(point[0]), 0, w - 1))
    row = int(np.clip(np.floor(point[1]), 0, h - 1))
    # the components lie within the mask's box: labelled there, not over a big reference
    rs, cs = mask_box(mask)
    sub = mask[rs, cs]
    n, labels = cv2.connectedComponents(sub.astype(np.uint8), connectivity=8)
    row, col = row - rs.start, col - cs.start
    if 0 <= row < sub.shape[0] and 0 <= col < sub.shape[1] and labels[row, col] > 0:
        keep = labels == labels[row, col]
    else:
        rows, cols = np.nonzero(sub)
        nearest = np.argmin((rows - row) ** 2 + (cols - col) ** 2)
        keep = labels == labels[rows[nearest], cols[nearest]]
    out = np.zeros((h, w), bool)
    out[rs, cs] = keep
    return out


def enclosed_by(mask: np.ndarray) -> np.ndarray:
    """(H, W) bool: the pixels outside ``mask`` (H, W) bool that it wholly encloses (its
    holes), found in its box."""
    mask = np.asarray(mask, bool)
    holes = np.zeros(mask.shape, bool)
    if not mask.any():
        return holes
    rs, cs = mask_box(mask)
    # a ring of outside round the box joins every part of the outside that reaches it
    outside = np.ones((rs.stop - rs.start + 2, cs.stop - cs.start + 2), np.uint8)
    outside[1:-1, 1:-1] = ~mask[rs, cs]
    _, labels = cv2.connectedComponents(outside, connectivity=4)
    holes[rs, cs] = (outside[1:-1, 1:-1] > 0) & (labels[1:-1, 1:-1] != labels[0, 0])
    return holes


COVERED_FRACTION = 1.0
"""Pixels closer than this fraction of R to an existing stroke's polyline count as covered.

R is the gap the artist keeps between neighbouring strokes, so a pixel within R of a stroke
already has its stroke; with any less, the gaps between the rows of an existing hatch stay
open and new strokes are seeded in between.
"""


COVERED_BORDER = 256
"""How far past the image's border, in pixels, strokes are drawn when finding the covered
area.  A stroke just off the image covers pixels inside it; one farther off than this
counts only where a spacing over 256 px would reach, and the canvas stays within the image
plus 256 px a side instead of growing with the spacing."""


def covered_area(strokes: Sequence[Stroke], region: np.ndarray, radius) -> np.ndarray:
    """Pixels of ``region`` within COVERED_FRACTION * R of any existing stroke's polyline.

    Parameters
    ----------
    strokes : sequence of Stroke
    region : (H, W) bool array
    radius : float or (H, W) float array, pixels

    Returns
    -------
    (H, W) bool array, a subset of ``region``.
    """
    covered = np.zeros(region.shape, bool)
    if not strokes or not region.any():
        return covered
    rmap = np.broadcast_to(np.asarray(radius, dtype=np.float64), region.shape)
    r_max = float(radius) if np.ndim(radius) == 0 else float(rmap[region].max())
    margin = int(np.ceil(COVERED_FRACTION * r_max)) + 2
    rs, cs = mask_box(region)
    # no pixel farther than the margin from every stroke point is covered: work only on the
    # part of the region's box near the strokes (a few strokes cover a sliver of it).  The
    # ink may reach past the image's border: a stroke just off the image still covers the
    # pixels within R of it
    all_pts = np.concatenate([st.points for st in strokes])
    far = np.clip(all_pts, -1e9, 1e9)                 # far-off strokes stay in int64 too
    low = np.floor(far.min(axis=0)).astype(np.int64) - margin
    high = np.ceil(far.max(axis=0)).astype(np.int64) + margin + 1
    border = min(margin, COVERED_BORDER)
    h, w = region.shape
    y0 = max(rs.start - margin, int(low[1]), -border)
    y1 = min(rs.stop + margin, int(high[1]), h + border)
    x0 = max(cs.start - margin, int(low[0]), -border)
    x1 = min(cs.stop + margin, int(high[0]), w + border)
    # the region's pixels the ink can reach, in the image
    rs = slice(max(rs.start, y0), min(rs.stop, y1))
    cs = slice(max(cs.start, x0), min(cs.stop, x1))
    if rs.stop <= rs.start or cs.stop <= cs.start:
        return covered                     # every stroke is far from the region
    ink = np.zeros((y1 - y0, x1 - x0), np.uint8)
    offset = np.array([x0, y0], dtype=np.float64)
    # every stroke at once: one rounding, views per stroke, one polylines call
    sizes = np.array([len(st.points) for st in strokes])
    pts = all_pts - offset
    pts = np.round(np.clip(pts, -1e6, 1e6)).astype(np.int32)      # far-off strokes stay in int32
    inside = ((pts[:, 0] >= 0) & (pts[:, 0] < ink.shape[1])
              & (pts[:, 1] >= 0) & (pts[:, 1] < ink.shape[0]))
    ink[pts[inside, 1], pts[inside, 0]] = 1
    lines = [piece.reshape(-1, 1, 2) for piece, k in
             zip(np.split(pts, np.cumsum(sizes)[:-1]), sizes) if k > 1]
    if lines:
        cv2.polylines(ink, lines, False, 1, thickness=1)
    if not ink.any():
        return covered
    dist = cv2.distanceTransform((1 - ink).astype(np.uint8), cv2.DIST_L2, 5)
    dist = dist[rs.start - y0:rs.stop - y0, cs.start - x0:cs.stop - x0]
    covered[rs, cs] = (dist < COVERED_FRACTION * rmap[rs, cs]) & region[rs, cs]
    return covered
