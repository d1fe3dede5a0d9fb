"""Local texture statistics of a reference at the strokes' scale.

Two materials of one hue (a brick wall beside reddish gravel) share their mean colour but
not their texture: how much the lightness varies, how strong its edges are and whether
they run one way.  :func:`texture_features` measures that over a window of about one
stroke spacing, on a working copy whose resolution follows the spacing, and caches the
result per reference and spacing (a few entries, least recently used first out).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .reference import PixelWindow

__all__ = [
    "TextureFeatures",
    "texture_features",
    "texture_features_of",
    "crop_features",
    "work_scale",
    "spacing_bucket",
    "FEATURE_NAMES",
    "TEXTURE_CHANNELS",
    "WORK_PX_PER_SPACING",
    "MAX_WORK_PIXELS",
    "material_labels",
    "material_region",
]

WORK_PX_PER_SPACING = 4.0
"""The working copy has this many pixels per stroke spacing (when the pixel budget allows):
the region is then resolved at the strokes' own scale on any size of reference."""

MAX_WORK_PIXELS = 224 * 224
"""Pixel budget of the working copy: GrabCut's cost grows with it, and this keeps the
region step inside the stroke-to-suggestion budget (README, "Regions")."""

MIN_WORK_SIDE = 128
"""The working copy is never reduced below this long side (unless the reference is smaller)."""

DETAIL_FACTOR = 3.0
"""Texture statistics are gathered on a copy this many times finer than the working copy
(at most the reference itself), then averaged down, so grain finer than a working pixel
still counts in the spread and the edge energy."""

WINDOW_SPACINGS = 1.25
"""Gaussian window of the statistics, in stroke spacings: wide enough to hold a few
grains or a brick and its mortar, narrow enough not to straddle a boundary by much."""

FILTER_REACH = 1.5
"""How far, in spacings, the per-pixel filters reach (three deviations of the widest)."""

FLAT_DETAIL = 1.0
"""L* of detail (finer than half a spacing) under which a pixel has no texture: photographed
materials show several units, a flat colour only rounding noise
(:meth:`TextureFeatures.textureless`)."""

SPLIT_FLAT_SHARE = 0.04
"""A region counts as textureless when no more than this share of its inner pixels has
detail: half the least share a texture split keeps (``core.region.SPLIT_MIN_SHARE``)."""

FLAT_ENERGY = 0.5
"""Squared detail gradient, (L* per pixel)^2, below which an area counts as flat: its
coherence and orientation fade to zero instead of following rounding noise."""

LBP_RADII = (1.0, 2.0)
"""Radii, in pixels of the detail copy, of the local binary patterns counted."""

LBP_TOLERANCE = 0.3
"""A neighbour counts as brighter when it exceeds the centre by this share of the local
spread of detail, so the patterns describe the shapes of the detail whatever its
contrast: with a fixed threshold of 2 L* a low-contrast material's smooth and rough
parts (the moon's plains and craters) came out as two textures."""

LBP_MIN_TOLERANCE = 0.05
"""...and at least by this many L* units: in a flat colour the patterns would otherwise
follow the rounding of the filters."""

LBP_CODES = 10
"""Rotation-invariant uniform patterns of eight neighbours: 0-8 brighter neighbours in
one arc, and every other pattern."""

FEATURE_NAMES = (("L mean", "a mean", "b mean", "contrast", "fine detail", "mid detail",
                  "coarse detail", "local coherence", "orientation cos", "orientation sin")
                 + tuple(f"pattern r{r:g} {k}" for r in LBP_RADII for k in range(LBP_CODES)))
"""The features, in order.  The first three are the colour at the strokes' scale; the rest
describe texture and do not change under a lighting ramp: contrast (the spread of L*
finer than half a spacing) and
the mean magnitude of Laplacian-of-Gaussian responses at a tenth, a fifth and two fifths
of a spacing are divided by the local L* (plus 10), local coherence is the structure
tensor's anisotropy over a fifth of a spacing, and the orientation pair is the smoothed
tensor's (cos 2t, sin 2t) weighted by its coherence (both of the same fine detail).
Then, per radius of :data:`LBP_RADII`, the share of pixels of each local binary pattern
(:data:`LBP_CODES`): stones, blades and bricks differ in the shapes of their detail as
much as in its energy, and the patterns see that where the energies agree (grass and
gravel of one colour)."""

TEXTURE_CHANNELS = slice(3, len(FEATURE_NAMES))
"""The channels of :data:`FEATURE_NAMES` that describe texture, not colour."""

# the unit of each feature: one unit is a clearly visible difference (L* 10; a tenth of the
# local lightness in contrast; ...); measured within one photographed material, most vary
# by 0.3-1 unit over a 320 px reference
# (a pattern's unit is 5% of the window's pixels)
_UNITS = np.array([10.0, 10.0, 10.0, 0.04, 0.012, 0.012, 0.012, 0.08, 0.5, 0.5]
                  + [0.05] * (len(LBP_RADII) * LBP_CODES), np.float32)

_CACHE_ENTRIES = 4
_LOCK = threading.Lock()


@dataclass(frozen=True)
class TextureFeatures:
    """Colour and texture of a reference at one stroke scale, on a working copy.

    The colour at the strokes' scale is made at once; the texture statistics (most of the
    cost: Laplacians, structure tensor, local binary patterns) the first time
    :attr:`features` or :attr:`raw` is read, so a region of one flat colour, which no
    texture split can part (:meth:`textureless`), never pays for them.

    Attributes
    ----------
    scale : float
        Working pixels per reference pixel (<= 1).
    spacing : float, reference pixels
        The stroke spacing the statistics were gathered for.
    bgr : (h, w, 3) uint8 array
        The working copy in OpenCV's channel order (what GrabCut takes).
    lab : (h, w, 3) float32 array
        CIELAB of the working copy, L* in [0, 100].
    colour : (h, w, 3) float32 array
        The first three :data:`FEATURE_NAMES` (mean L*, a*, b* over the window, each over
        its unit): ``features[..., :3]``, the same values.
    detail : (h, w) float32 array
        The squared detail of L* finer than half a spacing, per working pixel, (L*)^2
        (``raw[..., 1]``).
    window : float, working pixels
        The Gaussian window of the statistics.
    features : (h, w, F) float32 array
        :data:`FEATURE_NAMES`, each divided by its unit (so one unit is a clear difference).
    raw : (h, w, F + 1) float32 array
        The per-pixel maps the statistics average (L*, the squared detail of L* finer
        than half a spacing, a*, b*, three Laplacian magnitudes, local coherence, three
        structure-tensor products of that detail, then the local binary patterns'
        indicator maps).  F is ``len(FEATURE_NAMES)``.
    """

    scale: float
    spacing: float
    bgr: np.ndarray
    lab: np.ndarray
    colour: np.ndarray
    detail: np.ndarray
    window: float
    _texture: "_LazyTexture"

    @property
    def features(self) -> np.ndarray:
        return self._texture.get()[0]

    @property
    def raw(self) -> np.ndarray:
        return self._texture.get()[1]

    def textureless(self, mask: np.ndarray) -> bool:
        """Whether ``mask`` (h, w) holds no texture a split could part: away from its
        edge (where the filters straddle it), all but :data:`SPLIT_FLAT_SHARE` of its
        pixels have detail under :data:`FLAT_DETAIL` L*.  Read from :attr:`detail`
        alone, so the texture statistics are not made for it."""
        mask = np.asarray(mask, bool)
        core_px = self._inside(mask) > self._reach
        if not core_px.any() or np.count_nonzero(core_px) < 0.25 * np.count_nonzero(mask):
            return False                   # mostly edge: the filters straddle it
        power = self.detail[core_px]
        return bool(np.quantile(power, 1.0 - SPLIT_FLAT_SHARE) < FLAT_DETAIL ** 2)

    def features_within(self, mask: np.ndarray) -> np.ndarray:
        """(h, w, F) features whose windows count only the pixels of ``mask`` (h, w).

        Normalised convolution: near the edge of a region the window would otherwise
        straddle the edge, and every region's rim would look like a texture of its own.
        The filters themselves reach about one and a half spacings, so the pixels that
        near the edge give no statistics either (unless the region is too thin to spare
        them); they, and the pixels outside, take those of the nearest part of the region.
        """
        mask = np.asarray(mask, bool)
        inner, reach = self._inside(mask), self._reach
        core_px = inner > reach
        if core_px.sum() < 0.25 * mask.sum():
            core_px = inner > 0.5 * reach
            if core_px.sum() < 0.25 * mask.sum():
                core_px = mask
        weight = np.ascontiguousarray(core_px, np.float32)
        num = _blur(self.raw * weight[..., None], self.window)
        den = cv2.GaussianBlur(weight, (0, 0), self.window, borderType=cv2.BORDER_REFLECT)
        return _features(num / np.maximum(den, np.float32(1e-6))[..., None])

    @staticmethod
    def _inside(mask: np.ndarray) -> np.ndarray:
        """(h, w) float32: each pixel's distance inside ``mask`` (h, w bool) from its
        edge, working pixels."""
        return cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, 3)

    @property
    def _reach(self) -> float:
        """How far the per-pixel filters reach, working pixels (:data:`FILTER_REACH`)."""
        return FILTER_REACH * self.spacing * self.scale

    @property
    def shape(self) -> tuple[int, int]:
        return self.bgr.shape[:2]

    def to_work(self, points: np.ndarray) -> np.ndarray:
        """(M, 2) reference pixels (x, y) -> (M, 2) working pixels (x, y)."""
        return np.asarray(points, np.float64) * self.scale

    def sample(self, points: np.ndarray) -> np.ndarray:
        """(M, F) features under reference points (x, y); off the copy they clamp."""
        w_pts = self.to_work(points)
        h, w = self.shape
        cols = np.clip(np.floor(w_pts[:, 0]).astype(np.int64), 0, w - 1)
        rows = np.clip(np.floor(w_pts[:, 1]).astype(np.int64), 0, h - 1)
        return self.features[rows, cols]


def spacing_bucket(spacing: float) -> float:
    """The spacing rounded to a quarter octave, so near spacings share cached features."""
    spacing = float(spacing)
    if not np.isfinite(spacing) or spacing <= 0:
        raise ValueError(f"The stroke spacing must be a positive number of pixels, got "
                         f"{spacing}.")
    return float(2.0 ** (np.round(4.0 * np.log2(spacing)) / 4.0))


def work_scale(shape: tuple[int, int], spacing: float) -> float:
    """Working pixels per reference pixel for strokes ``spacing`` apart on ``shape``.

    :data:`WORK_PX_PER_SPACING` per spacing, within the pixel budget
    :data:`MAX_WORK_PIXELS`, never below :data:`MIN_WORK_SIDE` on the long side, never
    above 1.  A reference and its upscale with strokes scaled alike get the same copy.
    """
    h, w = shape
    f = min(1.0, WORK_PX_PER_SPACING / spacing, np.sqrt(MAX_WORK_PIXELS / (h * w)))
    return float(max(f, min(1.0, MIN_WORK_SIDE / max(h, w))))


def _resized(img, scale: float, shape: tuple[int, int]) -> np.ndarray:
    """``img``, an (H, W, 3) float array or a :class:`core.reference.PixelWindow`, shrunk
    by ``scale`` (at most 1) as a float array."""
    h, w = shape
    window = isinstance(img, PixelWindow)
    if scale >= 1.0:
        return img.full() if window else img
    size = (max(2, round(w * scale)), max(2, round(h * scale)))
    return img.shrunk(size) if window else cv2.resize(img, size, interpolation=cv2.INTER_AREA)


def _fit(img: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    if img.shape[:2] == shape:
        return np.ascontiguousarray(img)
    return cv2.resize(np.ascontiguousarray(img), (shape[1], shape[0]),
                      interpolation=cv2.INTER_AREA)


class _LazyTexture:
    """The texture statistics of a :class:`TextureFeatures`, made once on first use (by
    whichever thread asks first; the others wait) from the maps its colour was made from,
    which it then lets go."""

    def __init__(self, make):
        self._make = make
        self._lock = threading.Lock()
        self._done = None

    def get(self) -> tuple[np.ndarray, np.ndarray]:
        done = self._done
        if done is None:
            with self._lock:
                if self._done is None:
                    self._done = self._make()
                    self._make = None
                done = self._done
        return done


def _compute(rgb: np.ndarray, spacing: float) -> TextureFeatures:
    shape = rgb.shape[:2]
    scale = work_scale(shape, spacing)
    detail_scale = min(1.0, DETAIL_FACTOR * scale)
    # resize the float image first, then convert: only the small copy is converted
    work_rgb = _resized(rgb, scale, shape)
    h, w = work_rgb.shape[:2]
    bgr = (np.clip(work_rgb[:, :, ::-1], 0, 1) * 255 + 0.5).astype(np.uint8)
    lab = cv2.cvtColor(np.ascontiguousarray(work_rgb, np.float32), cv2.COLOR_RGB2Lab)

    detail = _resized(rgb, detail_scale, shape)
    dlab = cv2.cvtColor(np.ascontiguousarray(detail, np.float32), cv2.COLOR_RGB2Lab)
    light = dlab[:, :, 0]
    per_spacing = spacing * detail_scale             # detail pixels per spacing
    # texture is what varies within half a spacing; shading varies slower, and a lit
    # ball must not look like a texture changing from its middle to its rim
    detail_l = light - cv2.GaussianBlur(light, (0, 0), max(0.7, 0.5 * per_spacing))
    sigma = max(0.8, WINDOW_SPACINGS * spacing * scale)
    # the colour group on its own: OpenCV resizes and blurs each channel alike whatever
    # the number of channels, so these are the values the whole stack gives
    first = _fit(np.dstack([light, detail_l * detail_l, dlab[:, :, 1], dlab[:, :, 2]]),
                 (h, w))
    blurred = _blur(first, sigma)
    colour = np.ascontiguousarray(blurred[..., [0, 2, 3]] / _UNITS[:3])

    def texture() -> tuple[np.ndarray, np.ndarray]:
        maps = []
        for frac in (0.1, 0.2, 0.4):
            sig = max(0.5, frac * per_spacing)
            smoothed = cv2.GaussianBlur(light, (0, 0), sig)
            # scale-normalised (sigma^2) Laplacian, so the three bands are comparable
            maps.append(np.abs(cv2.Laplacian(smoothed, cv2.CV_32F)) * np.float32(sig * sig))
        smooth = cv2.GaussianBlur(detail_l, (0, 0), max(0.5, 0.1 * per_spacing))
        gx = cv2.Sobel(smooth, cv2.CV_32F, 1, 0, ksize=3, scale=1 / 8)
        gy = cv2.Sobel(smooth, cv2.CV_32F, 0, 1, ksize=3, scale=1 / 8)
        jxx, jxy, jyy = gx * gx, gx * gy, gy * gy
        local = [cv2.GaussianBlur(j, (0, 0), max(0.7, 0.2 * per_spacing))
                 for j in (jxx, jxy, jyy)]
        local_coh = (np.sqrt((local[0] - local[2]) ** 2 + 4 * local[1] ** 2)
                     / (local[0] + local[2] + np.float32(FLAT_ENERGY)))
        maps += [local_coh, jxx, jxy, jyy]
        spread = np.sqrt(cv2.GaussianBlur(detail_l * detail_l, (0, 0), max(0.7, per_spacing)))
        for radius in LBP_RADII:
            maps += _pattern_shares(light, radius,
                                    np.maximum(LBP_TOLERANCE * spread, LBP_MIN_TOLERANCE))
        # OpenCV resizes at most four channels at a time: each group of maps is stacked
        # on its own, so every map is copied once
        raw = np.dstack([first] + [_fit(np.dstack(maps[k:k + 4]), (h, w))
                                   for k in range(0, len(maps), 4)])
        return _features(_blur(raw, sigma)), raw

    return TextureFeatures(scale=scale, spacing=spacing, bgr=bgr, lab=lab, colour=colour,
                           detail=np.ascontiguousarray(first[..., 1]), window=sigma,
                           _texture=_LazyTexture(texture))


def _pattern_shares(light: np.ndarray, radius: float,
                    tolerance: np.ndarray) -> list[np.ndarray]:
    """:data:`LBP_CODES` (h, w) float32 maps, 1 where the pixel's rotation-invariant
    uniform local binary pattern of radius ``radius`` (pixels) is that code.

    ``light`` (h, w) is L*, smoothed here over a bit more than half the radius;
    ``tolerance`` (h, w), L* units, how much brighter than the centre a neighbour must be.
    """
    smooth = cv2.GaussianBlur(light, (0, 0), 0.6 * radius)
    h, w = smooth.shape
    pad = int(np.ceil(radius)) + 1
    padded = cv2.copyMakeBorder(smooth, pad, pad, pad, pad, cv2.BORDER_REFLECT)
    above = smooth + tolerance
    bits = np.empty((8, h, w), bool)
    for k, angle in enumerate(2 * np.pi * np.arange(8) / 8):
        shift = np.float32([[1, 0, -radius * np.cos(angle)], [0, 1, radius * np.sin(angle)]])
        moved = cv2.warpAffine(padded, shift, padded.shape[::-1], flags=cv2.INTER_LINEAR,
                               borderMode=cv2.BORDER_REFLECT)
        bits[k] = moved[pad:pad + h, pad:pad + w] >= above
    brighter = bits.sum(axis=0, dtype=np.int8)
    changes = (bits != np.roll(bits, 1, axis=0)).sum(axis=0, dtype=np.int8)
    code = np.where(changes <= 2, brighter, np.int8(LBP_CODES - 1))
    return [(code == k).astype(np.float32) for k in range(LBP_CODES)]


def _blur(img: np.ndarray, sigma: float) -> np.ndarray:
    """(h, w, C) float32: every channel of ``img`` blurred at once (OpenCV's filters take
    any number of channels; one call was 1.7x faster than groups of four, and equal)."""
    out = cv2.GaussianBlur(np.ascontiguousarray(img), (0, 0), sigma,
                           borderType=cv2.BORDER_REFLECT)
    return out.reshape(img.shape)


def _features(stack: np.ndarray) -> np.ndarray:
    """(h, w, F) features (:data:`FEATURE_NAMES`) from the window means of the raw maps
    (h, w, F + 1)."""
    (mean_l, detail_power, mean_a, mean_b, fine, mid, coarse, coh, sxx, sxy,
     syy) = np.moveaxis(stack[..., :11], 2, 0)
    norm = mean_l + np.float32(10.0)
    spread = np.sqrt(np.maximum(detail_power, 0.0))
    trace = sxx + syy + np.float32(FLAT_ENERGY)
    feats = np.dstack([mean_l, mean_a, mean_b, spread / norm, fine / norm, mid / norm,
                       coarse / norm, coh, (sxx - syy) / trace, 2 * sxy / trace,
                       stack[..., 11:]]) / _UNITS
    return np.ascontiguousarray(feats, np.float32)


def texture_features_of(rgb: np.ndarray, spacing: float) -> TextureFeatures:
    """:class:`TextureFeatures` of an image array (H, W, 3 float RGB in [0, 1]), not
    cached: for crops of a reference."""
    return _compute(np.asarray(rgb, np.float32), spacing_bucket(spacing))


def texture_features(reference, spacing: float) -> TextureFeatures:
    """The reference's :class:`TextureFeatures` for strokes about ``spacing`` pixels apart.

    Parameters
    ----------
    reference : core.Reference
    spacing : float, pixels
        Rounded to :func:`spacing_bucket`; each reference keeps the last few buckets.

    Returns
    -------
    TextureFeatures
    """
    bucket = spacing_bucket(spacing)
    return _cached(reference, "_texture_cache", bucket,
                   # read as floats shrunk, not the reference's kept float copy: resizing
                   # the bytes instead moved Lab by up to a unit, enough to flip a region
                   # on the edge of a decision
                   lambda: _compute(reference.rgb_window(slice(None), slice(None)), bucket))


def crop_features(reference, box: tuple[int, int, int, int],
                  spacing: float) -> TextureFeatures:
    """:class:`TextureFeatures` of the window ``box`` (y0, y1, x0, x1, reference pixels)
    of the reference, for strokes about ``spacing`` apart.

    Kept in the reference's cache like :func:`texture_features`: the next strokes on a
    region find the same box again (see :func:`core.region.colour_region_parts`), and the
    window's features took a third of a suggestion's time on a big reference.
    """
    y0, y1, x0, x1 = (int(v) for v in box)
    h, w = reference.shape
    if not (0 <= y0 < y1 <= h and 0 <= x0 < x1 <= w):
        raise ValueError(f"The window {box} does not lie within the {w} x {h} reference; "
                         f"give (y0, y1, x0, x1) with 0 <= y0 < y1 <= {h}, 0 <= x0 < x1 <= "
                         f"{w}.")
    bucket = spacing_bucket(spacing)
    return _cached(reference, "_crop_texture_cache", (y0, y1, x0, x1, bucket),
                   lambda: _compute(reference.rgb_window(slice(y0, y1), slice(x0, x1)),
                                    bucket))


def _cached(reference, name: str, key, compute):
    """``compute()`` kept in the reference's least-recently-used cache ``name`` under
    ``key`` (at most :data:`_CACHE_ENTRIES` entries); computed outside the lock."""
    with _LOCK:
        cache = reference.__dict__.setdefault(name, OrderedDict())
        hit = cache.get(key)
        if hit is not None:
            cache.move_to_end(key)
            return hit
    value = compute()
    with _LOCK:
        cache[key] = value
        while len(cache) > _CACHE_ENTRIES:
            cache.popitem(last=False)
    return value


MATERIAL_COLOUR = 14.0
"""Two touching segments of the built-in segmentation belong to one material when their
mean colours lie within this lightness-weighted Lab distance (between the region's
:data:`core.region.NEAR_COLOUR` and :data:`core.region.FAR_COLOUR`: loose enough for the
stones of one gravel, not so loose that an object runs into a photograph of its
colours)..."""

MATERIAL_TEXTURE_RATIO = 2.5
"""...and their spread of L* and mean gradient differ by at most this factor."""

MATERIAL_RIM_COLOUR = 11.0
"""Pixels of a touching segment join a material when their colour lies within this
distance of its mean (a little looser than the region's :data:`core.region.NEAR_COLOUR`:
a material's rim is a blend of it and its neighbour)."""

MATERIAL_SIDE = 512
"""Segment statistics are gathered on a strided copy of at most this many pixels a side."""

MATERIAL_MIN_CONTACT = 4
"""Segments touch when they share at least this many pixel edges."""


def material_labels(reference) -> np.ndarray:
    """(H, W) int32: the reference's labels with touching segments of one material merged.

    The built-in graph segmentation cuts a textured material (gravel, a brick wall) into
    many segments, one per few stones, so "the strokes share a label" meant "the strokes
    lie on the same few stones".  Merging touching segments whose mean colour, spread of
    lightness and mean gradient agree (:data:`MATERIAL_COLOUR`,
    :data:`MATERIAL_TEXTURE_RATIO`) makes a label one material again.  The comparison is
    pairwise between the original segments, so a lighting ramp merges step by step.
    Labels the caller gave are taken as they are.  Computed once per reference.

    Returns
    -------
    (H, W) int32 array; each material carries the smallest id of its segments.
    """
    labels = reference.labels
    if getattr(reference, "label_source", "user") != "graph-segmentation":
        return labels
    with _LOCK:
        hit = reference.__dict__.get("_material_labels")
    if hit is not None:
        return hit
    # the statistics of segments need no full resolution: a strided copy of at most
    # MATERIAL_SIDE pixels a side, so a big reference costs what a small one does
    step = max(1, int(np.ceil(max(labels.shape) / MATERIAL_SIDE)))
    lookup = _merge_materials(labels[::step, ::step],
                              reference.lab_every(step) * np.float32(10.0),
                              reference.gradient[::step, ::step])
    merged = labels if lookup is None else _relabel(labels, *lookup)
    with _LOCK:
        reference.__dict__["_material_labels"] = merged
    return merged


def _relabel(labels: np.ndarray, ids: np.ndarray, material: np.ndarray) -> np.ndarray:
    """``labels`` with each of ``ids`` replaced by its ``material``; others unchanged."""
    lo, hi = int(labels.min()), int(labels.max())
    # a material's id is one of its segments' ids, so it fits the labels' own (small) type
    table = np.arange(lo, hi + 1, dtype=labels.dtype)
    table[ids - lo] = material
    return table[labels] if lo == 0 else table[labels - lo]


def _merge_materials(labels: np.ndarray, lab: np.ndarray,
                     gradient: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(ids, material id of each) for the segments of ``labels`` (h, w), or None when
    there is nothing to merge."""
    ids, inverse = np.unique(labels, return_inverse=True)
    inverse = inverse.reshape(labels.shape)
    n = len(ids)
    if n < 2:
        return None
    flat = inverse.ravel()
    count = np.bincount(flat, minlength=n).astype(np.float64)
    means = np.stack([np.bincount(flat, lab[..., k].ravel(), n) for k in range(3)], 1)
    means /= count[:, None]
    light2 = np.bincount(flat, (lab[..., 0].astype(np.float64) ** 2).ravel(), n) / count
    spread = np.sqrt(np.maximum(light2 - means[:, 0] ** 2, 0.0)) + 1.0
    grad = np.bincount(flat, gradient.ravel().astype(np.float64), n) / count + 0.1
    pairs = np.concatenate([
        np.column_stack([inverse[:, :-1].ravel(), inverse[:, 1:].ravel()]),
        np.column_stack([inverse[:-1].ravel(), inverse[1:].ravel()])])
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    pairs = np.sort(pairs, axis=1)
    key, contact = np.unique(pairs[:, 0] * n + pairs[:, 1], return_counts=True)
    a, b = key // n, key % n
    touching = contact >= MATERIAL_MIN_CONTACT
    a, b = a[touching], b[touching]
    weights = np.sqrt(np.array([0.12, 0.44, 0.44]) / 0.44)
    colour = np.linalg.norm((means[a] - means[b]) * weights, axis=1)
    same = ((colour < MATERIAL_COLOUR)
            & (np.maximum(spread[a], spread[b]) < MATERIAL_TEXTURE_RATIO
               * np.minimum(spread[a], spread[b]))
            & (np.maximum(grad[a], grad[b]) < MATERIAL_TEXTURE_RATIO
               * np.minimum(grad[a], grad[b])))
    graph = coo_matrix((np.ones(int(same.sum())), (a[same], b[same])), shape=(n, n))
    _, component = connected_components(graph, directed=False)
    # each material carries the smallest original id of its segments
    first = np.full(component.max() + 1, np.iinfo(np.int64).max)
    np.minimum.at(first, component, ids)
    return ids.astype(np.int64), first[component]


def material_region(reference, label: int) -> np.ndarray:
    """(H, W) bool: the material ``label`` of :func:`material_labels`, with the pixels of
    its colour in the segments it touches.

    The graph segmentation is not exact at a material's rim: a segment of the neighbour
    can take in a lobe of the material, and the label would then cut the lobe off.  Of
    the touching segments, the pixels whose colour (blurred over a pixel and a half) lies
    within :data:`MATERIAL_RIM_COLOUR` of the material's mean colour are added.  Caller's labels
    are taken as they are.
    """
    label = int(label)
    return _cached(reference, "_material_regions", label,
                   lambda: _material_region(reference, label)).copy()


def _material_region(reference, label: int) -> np.ndarray:
    labels = material_labels(reference)
    inside = labels == label
    if getattr(reference, "label_source", "user") != "graph-segmentation" or not inside.any():
        return inside
    step = max(1, int(np.ceil(max(labels.shape) / MATERIAL_SIDE)))
    with _LOCK:
        colour = reference.__dict__.get("_material_colour")
    if colour is None:
        small = np.ascontiguousarray(reference.lab_every(step) * np.float32(10.0))
        colour = cv2.GaussianBlur(small, (0, 0), 1.5)
        with _LOCK:
            reference.__dict__["_material_colour"] = colour
    small_labels = labels[::step, ::step]
    small_inside = small_labels == int(label)
    if not small_inside.any():
        return inside
    ring = cv2.dilate(small_inside.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    neighbours = np.unique(small_labels[ring & ~small_inside])
    if not len(neighbours):
        return inside
    weights = np.sqrt(np.array([0.12, 0.44, 0.44], np.float32) / np.float32(0.44))
    mean = colour[small_inside].mean(axis=0)
    near = np.linalg.norm((colour - mean) * weights, axis=2) < MATERIAL_RIM_COLOUR
    add = near & _member(small_labels, neighbours)
    if step > 1:
        add = cv2.resize(add.astype(np.uint8), (labels.shape[1], labels.shape[0]),
                         interpolation=cv2.INTER_NEAREST) > 0
    return inside | (add[:labels.shape[0], :labels.shape[1]] & _member(labels, neighbours))


def _member(labels: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """``np.isin(labels, ids)`` for non-negative integer labels, through a lookup table:
    isin sorts every pixel (0.26 s at 4096 x 4096), the table only reads one."""
    table = np.zeros(max(int(labels.max()), int(ids.max())) + 1, bool)
    table[ids] = True
    return table[labels]
