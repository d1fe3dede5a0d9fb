"""Carry one frame's fill to a frame range, temporally coherent.

A :class:`Style` is what the artist made on one frame of a shot (its exemplar, filling
properties, region and fill).  :func:`carry_to_frames` fills other frames of the
reference sequence with it, one :class:`FrameResult` per frame, as plain data that the
add-on (or :mod:`autostroke_farm`) writes to a layer later.

How a frame is filled
---------------------
The work is split in two so that any frame's result is a cheap, deterministic function of
the source frame and the sequence (this is what lets a farm compute chunks of a shot in
any order and still get the very same strokes, see :func:`carry_chunk`):

*Tracking* (:class:`Tracker`), from the source over *anchor* frames (every fourth, and
every re-drawn one): dense optical flow from the reference (OpenCV's DIS, computed from a
frame back to the anchor before it) moves

- a coordinate map from every pixel of the frame to where it was on the source frame, so
  the region is the source region resampled, with no frame-by-frame rounding of a mask.
  Near the outline the flow is replaced by the region's own motion (:func:`_region_flow`);
- the *tracks*: one material point per stroke.  Tracks start as the source frame's
  strokes (the exemplar and the fill, after the source's own relaxation), move with the
  flow, are dropped when they leave the region or crowd another track, and new tracks
  are born in the largest holes so the count keeps the source's density (new area, or a
  zoom that spreads the old tracks).  What changes on an in-between frame is that
  frame's only; what changes on an anchor is carried on.

*Filling* (:func:`fill_frame`), per frame, never fed back into the tracking: the carried
region is refined on that frame's image by the region model
(:func:`core.region.colour_region`, trusted only in a band half a spacing wide around the
carried outline, so it snaps the outline to the image's edges but cannot grow a
same-colour neighbour or carve the inside), then a few EM iterations start from the
tracks inside it, each pulled towards its track (``anchor``), and restore the spacing.
The exemplar is summarised on the source frame (``ExemplarContext``), so its colours
are the ones it was drawn over.

Orientation: with one global frame, the frame turns with the local rotation of the
motion (the rotation part of the coordinate map's Jacobian), so hatching on a turning
object turns with it; following the image flow, it is each frame's own edge tangents.

Boil
----
``"hold"`` (default): strokes follow the subject (each track persists).  ``"every N"``
(``"every 2"`` is "on twos"): every N-th frame after the source is re-drawn, a fresh full
synthesis with that frame's seed over the carried region; the frames in between hold it.
``"every frame"``: every frame re-drawn.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass, field
from typing import Callable, Iterable, Iterator, Sequence

import cv2
import numpy as np
from scipy.spatial import cKDTree

from .inference import FillParams, orientation_field, radius_map
from .texture import WORK_PX_PER_SPACING
from .reference import Reference, sample_nearest
from .region import colour_region
from .sequence import ReferenceCache, reference_from_pixels
from .stroke import Stroke, rebuild_strokes, stroke_summaries
from .synthesis import (INITIAL_COPY_TOLERANCE, ExemplarContext, StartingStrokes,
                        synthesize_detailed)

__all__ = ["Style", "FrameResult", "CarryCancelled", "CarrySettings", "Tracker",
           "TrackState", "carry_to_frames", "iter_carry", "carry_chunk", "fill_frame",
           "parse_boil"]

FLOW_PRESET = cv2.DISOPTICAL_FLOW_PRESET_MEDIUM
"""DIS preset.  Measured on a 512 x 512 photograph moved by a known affine map (0.6
degrees, 1% zoom, 1.5 px shift): ULTRAFAST 5 ms with 0.30 px median error (1.35 px at the
95th percentile), FAST 9 ms (0.23 / 0.79 px), MEDIUM 33 ms (0.09 / 0.37 px).  Errors add up
along a shot's chain of flows, so the accurate preset is worth its time."""

CARRY_ITERATIONS = 5
"""EM iterations on a carried frame (a fresh fill runs 15): the tracks start relaxed."""

ANCHOR = 1.0
"""Pull of a carried stroke towards its track: each EM update goes halfway back."""

CROWDED_FRACTION = 0.5
"""Two tracks closer than this fraction of the spacing crowd: the younger is dropped."""

REFINE_SEEDS = 32
"""Seed points (deep inside the carried region) of the region model on each frame."""

REFINE_MARGIN_SPACINGS = 4.0
"""Background round the region that the region model sees, in bands."""

ANCHOR_STRIDE = 4
"""Frames between anchors of the tracking chain (see :class:`Tracker`).  Eight drifted
less on slow motion but lost the cut-out moving 4.4 px a frame at 512 px (35 px between
anchors: IoU 0.79 on frame 48, 0.98 with four)."""

BAND_SPACINGS = 0.5
"""Half-width of the band around the carried outline where the region model decides, in
spacings.  One spacing let GrabCut's outline (on its 160 px working copy) cost the exact
regions of the test shots up to 0.07 IoU; half a spacing keeps them at 0.98."""

INTERIOR_SPACINGS = 2.0
"""Depth (in spacings) below the outline from which the region's own motion is taken."""

REGION_FLOW_SPACINGS = 2.0
"""Gaussian sigma (in spacings) over which the region's interior motion is extended."""

SMOOTH_STEP = 4
"""Grid step (pixels) of the smooth maps: the region's motion and the local rotation."""

ROTATION_SMOOTHING = 2.0
"""Gaussian sigma (in spacings) of the local rotation map; the flow's Jacobian is noisy."""

DENSITY_TOLERANCE = 0.01
"""Tracks are born or die once their count is this fraction off the source's density."""


class CarryCancelled(Exception):
    """Raised inside the carry when ``cancel()`` returned True; results already yielded
    stay valid."""


@dataclass
class Style:
    """What one frame's fill carries to other frames.

    Attributes
    ----------
    frame : int
        The source frame's number.
    exemplar : list of Stroke
        The artist's exemplar strokes, reference pixels of the source frame.
    params : FillParams
    region : (H, W) bool array
        The whole region on the source frame (covered area included).
    strokes : list of Stroke
        The source frame's fill (what was accepted or is pending).
    sources : (M,) int array
        Index into ``exemplar`` of the stroke each of ``strokes`` copies.
    orientation : None, float or (H, W) float array, radians
        The source frame's orientation frame; None: the one ``params`` implies.
    seed : int
    """

    frame: int
    exemplar: list
    params: FillParams
    region: np.ndarray
    strokes: list
    sources: np.ndarray
    orientation: object = None
    seed: int = 0

    def __post_init__(self):
        self.frame = int(self.frame)
        self.exemplar = list(self.exemplar)
        self.strokes = list(self.strokes)
        if len(self.exemplar) == 0:
            raise ValueError("A style needs at least one exemplar stroke.")
        for name, group in (("exemplar", self.exemplar), ("strokes", self.strokes)):
            for i, s in enumerate(group):
                if not isinstance(s, Stroke):
                    raise ValueError(f"Style {name}[{i}] is a {type(s).__name__}, not a "
                                     "core.Stroke.")
        if not isinstance(self.params, FillParams):
            raise ValueError("Style params must be a core.FillParams.")
        self.region = np.asarray(self.region)
        if self.region.ndim != 2 or self.region.dtype != bool or not self.region.any():
            raise ValueError("The style's region must be a non-empty (H, W) bool mask.")
        self.sources = np.asarray(self.sources, dtype=np.int64).reshape(-1)
        if len(self.sources) != len(self.strokes):
            raise ValueError(f"The style has {len(self.strokes)} strokes but "
                             f"{len(self.sources)} sources; give one exemplar index per "
                             "stroke.")
        if len(self.sources) and (self.sources.min() < 0
                                  or self.sources.max() >= len(self.exemplar)):
            raise ValueError("Style sources must index the exemplar strokes.")

    @classmethod
    def from_fill(cls, frame: int, exemplar: Sequence[Stroke], reference: Reference,
                  region: np.ndarray, params: FillParams, *, seed: int = 0,
                  iterations: int = 15) -> "Style":
        """A style made by a batch fill of ``region`` on the source frame (no inference).

        ``reference`` is the source frame's image; the exemplar strokes count as already
        drawn there (their area is not refilled).
        """
        exemplar = list(exemplar)
        if not exemplar:
            raise ValueError("A style needs at least one exemplar stroke.")
        region = np.asarray(region, bool)
        orientation = orientation_field(exemplar, reference, params.follow_flow)
        res = synthesize_detailed(exemplar, reference, region, orientation=orientation,
                                  radius=radius_map(params, reference), existing=exemplar,
                                  iterations=iterations, seed=seed,
                                  axial=params.follow_flow)
        return cls(frame, exemplar, params, region, res.strokes, res.source, orientation,
                   seed)

    @classmethod
    def from_suggestion(cls, suggestion, history: Sequence[Stroke], frame: int,
                        seed: int = 0) -> "Style":
        """The style of an :class:`core.Suggestion` (pending or just accepted).

        ``history`` is the session's history (``Autocompleter.history``), whose strokes
        the suggestion's ``exemplar`` indices name.
        """
        exemplar = [history[i] for i in suggestion.exemplar]
        region = suggestion.inferred_region if suggestion.inferred_region is not None \
            else suggestion.region
        sources = suggestion.sources if suggestion.sources is not None \
            else np.zeros(len(suggestion.strokes), np.int64)
        return cls(frame, exemplar, suggestion.params, np.asarray(region, bool),
                   list(suggestion.strokes), sources, suggestion.orientation, seed)


@dataclass
class FrameResult:
    """One frame's fill, as plain data.

    Attributes
    ----------
    frame : int
    strokes : list of Stroke
        Reference pixels of that frame.  The artist's exemplar is not among them on the
        source frame (it is already drawn there); on other frames its places are filled.
    ids : (M,) int64 array
        Per stroke, the id of the track it follows: the same id on two frames is the same
        stroke carried.  -1 for a stroke born on an in-between frame (it becomes a track,
        with an id, on the next anchor frame).
    sources : (M,) int64 array, index into the style's exemplar of the stroke copied
    region : (H, W) bool array, the region filled on this frame
    params : FillParams
    redrawn : bool
        True where this frame started a new drawing (the source frame, a boil frame).
    timings : dict of str to float, seconds
        ``read``, ``track`` (flow and track upkeep), ``region``, ``synthesis``, ``total``
        (wall clock) and ``cpu`` (process time, all threads).
    """

    frame: int
    strokes: list
    ids: np.ndarray
    sources: np.ndarray
    region: np.ndarray
    params: FillParams
    redrawn: bool = False
    timings: dict = field(default_factory=dict)


@dataclass(frozen=True)
class CarrySettings:
    """How a style is carried (everything that decides the strokes besides the inputs).

    Attributes
    ----------
    boil : int
        0 holds; N re-draws every N-th frame (1: every frame).  See :func:`parse_boil`.
    iterations : int
        EM iterations on a carried frame.
    redraw_iterations : int
        EM iterations of a re-drawn frame (a fresh fill).
    anchor : float
        Pull of carried strokes towards their tracks.
    refine : bool
        Refine the carried region with the region model on each frame.
    flow_preset : int
        ``cv2.DISOPTICAL_FLOW_PRESET_*``.
    stride : int
        Frames between anchors of the tracking chain.
    """

    boil: int = 0
    iterations: int = CARRY_ITERATIONS
    redraw_iterations: int = 15
    anchor: float = ANCHOR
    refine: bool = True
    flow_preset: int = FLOW_PRESET
    stride: int = ANCHOR_STRIDE

    def __post_init__(self):
        if int(self.boil) != self.boil or self.boil < 0:
            raise ValueError(f"boil must be 0 (hold) or a positive frame count, got "
                             f"{self.boil}.")
        if int(self.stride) != self.stride or self.stride < 1:
            raise ValueError(f"stride must be a positive frame count, got {self.stride}.")
        for name in ("iterations", "redraw_iterations"):
            v = getattr(self, name)
            if int(v) != v or v < 0:
                raise ValueError(f"{name} must be a non-negative integer, got {v}.")
        if not np.isfinite(self.anchor) or self.anchor < 0:
            raise ValueError(f"anchor must be zero or more, got {self.anchor}.")


def parse_boil(boil) -> int:
    """``"hold"`` -> 0, ``"every frame"`` -> 1, ``"every N"`` / ``"on twos"`` / N -> N."""
    if isinstance(boil, (int, np.integer)) and not isinstance(boil, bool):
        if boil < 0:
            raise ValueError(f"boil must be 'hold', 'every frame' or 'every N'; got {boil}.")
        return int(boil)
    text = str(boil).strip().lower()
    words = {"twos": 2, "threes": 3, "fours": 4}
    if text == "hold":
        return 0
    if text == "every frame":
        return 1
    m = re.fullmatch(r"every\s+(\d+)(\s+frames?)?", text)
    if m and int(m.group(1)) > 0:
        return int(m.group(1))
    m = re.fullmatch(r"on\s+(twos|threes|fours)", text)
    if m:
        return words[m.group(1)]
    raise ValueError(f"boil must be 'hold', 'every frame', 'every N' or 'on twos'; got "
                     f"{boil!r}.")


def _seed_for(style_seed: int, frame: int) -> int:
    """A seed per (style, frame): the same in every process."""
    return int(np.random.SeedSequence([int(style_seed) & 0xFFFFFFFF,
                                       (int(frame) + 2**31) & 0xFFFFFFFF]).generate_state(1)[0])


def _grey(ref: Reference) -> np.ndarray:
    """(H, W) uint8 luma of a reference, what the flow is computed on."""
    rgb8 = np.round(ref.rgb * 255.0).astype(np.uint8)
    return cv2.cvtColor(rgb8, cv2.COLOR_RGB2GRAY)


def _identity_coords(shape) -> np.ndarray:
    """(H, W, 2) float32 pixel-centre positions (x, y)."""
    h, w = shape
    xs = np.arange(w, dtype=np.float32) + 0.5
    ys = np.arange(h, dtype=np.float32) + 0.5
    return np.dstack(np.meshgrid(xs, ys)).astype(np.float32)


def _sample_bilinear(image: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Bilinear samples of an (H, W, C) float32 image at (N, 2) points (pixel coords,
    centres at +0.5), border replicated; returns (N, C) float64."""
    if len(points) == 0:
        return np.zeros((0, image.shape[2] if image.ndim == 3 else 1))
    mx = (points[:, 0] - 0.5).astype(np.float32).reshape(-1, 1)
    my = (points[:, 1] - 0.5).astype(np.float32).reshape(-1, 1)
    out = cv2.remap(image, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out.reshape(len(points), -1).astype(np.float64)


def _advect(points: np.ndarray, backward: np.ndarray, steps: int = 4) -> np.ndarray:
    """Where points of the previous frame are on this one.

    ``backward`` maps this frame to the previous (x -> x + B(x)); the new position q
    solves q + B(q) = p, found by fixed-point steps q = p - B(q) from q = p (one backward
    flow serves both the maps and the points, half the flow time of a second, forward,
    flow).  Four steps move a point less than 0.01 px more on smooth motion.
    """
    q = points.copy()
    for _ in range(steps):
        q = points - _sample_bilinear(backward, q)
    return q


def _smooth(image: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian blur with a sigma of many pixels, computed on a grid ``SMOOTH_STEP`` times
    coarser and brought back bilinearly (what is smoothed here is smooth anyway; at full
    resolution the blurs took 50 ms a frame at 512 x 512)."""
    h, w = image.shape[:2]
    step = SMOOTH_STEP if sigma >= 2 * SMOOTH_STEP else 1
    if step == 1:
        return cv2.GaussianBlur(image, (0, 0), sigma)
    small = cv2.resize(image, (max(1, -(-w // step)), max(1, -(-h // step))),
                       interpolation=cv2.INTER_AREA)
    small = cv2.GaussianBlur(small, (0, 0), sigma / step)
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)


def _region_flow(flow: np.ndarray, interior: np.ndarray, sigma: float) -> np.ndarray:
    """The flow with the region's own motion carried out to its outline and beyond.

    Inside ``interior`` (the region, some way in from its outline) the flow is kept.
    Outside it, the flow is an affine motion fitted to the interior's flow plus the
    interior's residual from that fit, spread by a Gaussian-weighted mean (normalised
    convolution), fading back to the raw flow far from the interior.  Near an outline,
    patch-based flow mixes the subject's motion with the background's, and a region
    moved by it sheds pixels at every step (measured on the moving cut-out: IoU 0.64
    after 47 frames with the raw flow, 0.98 with the interior's).  The affine part
    carries a zoom or a turn out to the outline exactly; a plain mean of the interior's
    flow lagged behind a zoom (IoU 0.91 after a 1.3 x zoom).
    """
    rows, cols = np.nonzero(interior)
    if len(rows) < 3:
        return flow
    h, w = interior.shape
    every = max(1, len(rows) // 20000)              # the fit needs no more pixels
    design = np.column_stack([cols[::every] + 0.5, rows[::every] + 0.5,
                              np.ones(len(rows[::every]))])
    motion, *_ = np.linalg.lstsq(design, flow[rows[::every], cols[::every]].astype(
        np.float64), rcond=None)
    # beyond about four sigmas of the interior its weight is nil: work in that box only
    reach = int(np.ceil(4 * sigma))
    r0, r1 = max(rows.min() - reach, 0), min(rows.max() + reach + 1, h)
    c0, c1 = max(cols.min() - reach, 0), min(cols.max() + reach + 1, w)
    box = flow[r0:r1, c0:c1]
    xs = (np.arange(c0, c1, dtype=np.float32) + 0.5)[None, :, None]
    ys = (np.arange(r0, r1, dtype=np.float32) + 0.5)[:, None, None]
    fitted = xs * motion[0].astype(np.float32) + ys * motion[1].astype(np.float32) \
        + motion[2].astype(np.float32)
    weight = interior[r0:r1, c0:c1].astype(np.float32)
    den = _smooth(weight, sigma)
    num = _smooth((box - fitted) * weight[:, :, None], sigma)
    extended = fitted + num / np.maximum(den, 1e-6)[:, :, None]
    # the interior's motion near it, the raw flow where the interior has no say
    trust = np.clip(den / 0.05, 0.0, 1.0)[:, :, None]
    out = flow.copy()
    out[r0:r1, c0:c1] = np.where(weight[:, :, None] > 0, box, box + trust * (extended - box))
    return out


def _local_rotation(coords: np.ndarray, sigma: float) -> np.ndarray:
    """(H, W) float32 rotation (radians) of the motion from the source frame to this
    frame: minus the rotation part of the coordinate map's Jacobian, smoothed.  It is
    computed on a coarser grid: only the ratio of the Jacobian's terms counts."""
    h, w = coords.shape[:2]
    step = SMOOTH_STEP
    small = cv2.resize(coords, (max(2, -(-w // step)), max(2, -(-h // step))),
                       interpolation=cv2.INTER_AREA)
    dxdx = np.gradient(small[:, :, 0], axis=1)
    dxdy = np.gradient(small[:, :, 0], axis=0)
    dydx = np.gradient(small[:, :, 1], axis=1)
    dydy = np.gradient(small[:, :, 1], axis=0)
    s = (dydx - dxdy).astype(np.float32)
    c = (dxdx + dydy).astype(np.float32)
    if sigma / step > 0.5:
        s = cv2.GaussianBlur(s, (0, 0), sigma / step)
        c = cv2.GaussianBlur(c, (0, 0), sigma / step)
    turn = (-np.arctan2(s, c)).astype(np.float32)
    return cv2.resize(turn, (w, h), interpolation=cv2.INTER_LINEAR)


def _resample(mask_or_map: np.ndarray, coords: np.ndarray, nearest: bool = False,
              border: float = 0.0) -> np.ndarray:
    """A source-frame image read at the coordinate map (frame pixels -> source pixels)."""
    return cv2.remap(mask_or_map.astype(np.float32), coords[:, :, 0] - 0.5,
                     coords[:, :, 1] - 0.5,
                     cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_CONSTANT, borderValue=border)


def _dilate(mask: np.ndarray, width: float) -> np.ndarray:
    if width <= 0:
        return mask.copy()
    dist = cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, 5)
    return dist <= width


def _erode(mask: np.ndarray, width: float) -> np.ndarray:
    if width <= 0:
        return mask.copy()
    dist = cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, 5)
    return dist > width


def _inverse_area(mask: np.ndarray, radius) -> float:
    """Sum of 1 / R**2 over the mask: the area in units of the squared spacing."""
    if np.ndim(radius) == 0:
        return float(mask.sum()) / float(radius) ** 2
    return float((1.0 / np.asarray(radius)[mask] ** 2).sum())


def _radius_at(radius, points: np.ndarray) -> np.ndarray:
    if np.ndim(radius) == 0:
        return np.full(len(points), float(radius))
    return sample_nearest(np.asarray(radius), points).astype(np.float64)


def _uncrowded(cents: np.ndarray, ids: np.ndarray, radius) -> np.ndarray:
    """(N,) bool: False for the younger of each pair closer than CROWDED_FRACTION * R."""
    alive = np.ones(len(cents), bool)
    if len(cents) < 2:
        return alive
    r_at = _radius_at(radius, cents)
    pairs = cKDTree(cents).query_pairs(CROWDED_FRACTION * float(r_at.max()),
                                       output_type="ndarray")
    if len(pairs) == 0:
        return alive
    a, b = pairs[:, 0], pairs[:, 1]
    gap = np.linalg.norm(cents[a] - cents[b], axis=1)
    close = gap < CROWDED_FRACTION * 0.5 * (r_at[a] + r_at[b])
    alive[np.where(ids[a[close]] > ids[b[close]], a[close], b[close])] = False
    return alive


def _thin_out(cents: np.ndarray, ids: np.ndarray, radius, count: int,
              among: np.ndarray | None = None) -> np.ndarray:
    """(N,) bool: ``count`` tracks (of those ``among``) removed, each time the younger of
    the closest pair (in units of R)."""
    alive = np.ones(len(cents), bool) if among is None else np.asarray(among, bool).copy()
    r_at = _radius_at(radius, cents)
    for _ in range(max(count, 0)):
        live = np.flatnonzero(alive)
        if len(live) < 2:
            break
        d, j = cKDTree(cents[live]).query(cents[live], k=2)
        gap = d[:, 1] / r_at[live]
        i = int(np.argmin(gap))
        a, b = live[i], live[j[i, 1]]
        alive[a if ids[a] > ids[b] else b] = False
    return alive


def _largest_holes(room: np.ndarray, cents: np.ndarray, radius, count: int) -> np.ndarray:
    """(K, 2) points: ``count`` times the ``room`` pixel farthest (in units of R) from
    every track and from the room's outline, each pick then counting as a track.

    The outline counts at half a spacing beyond it, as a stroke sits half a spacing in
    from a region's edge.  Deterministic: ties go to the first pixel in raster order.
    """
    if count <= 0 or not room.any():
        return np.zeros((0, 2))
    h, w = room.shape
    r_map = np.broadcast_to(np.asarray(radius, np.float64), room.shape)
    marks = np.ones(room.shape, np.uint8)
    inside = _inside(np.ones(room.shape, bool), cents)
    if inside.any():
        rows = np.floor(cents[inside, 1]).astype(np.int64)
        cols = np.floor(cents[inside, 0]).astype(np.int64)
        marks[rows, cols] = 0
    to_track = cv2.distanceTransform(marks, cv2.DIST_L2, 5)
    to_edge = cv2.distanceTransform(room.astype(np.uint8), cv2.DIST_L2, 5) + 0.5 * r_map
    gap = np.where(room, np.minimum(to_track, to_edge) / r_map, -1.0)
    born = []
    for _ in range(count):
        k = int(np.argmax(gap))
        if gap.flat[k] <= 0:
            break
        row, col = divmod(k, w)
        born.append((col + 0.5, row + 0.5))
        reach = int(np.ceil(gap.flat[k] * r_map[row, col])) + 1
        r0, r1 = max(row - reach, 0), min(row + reach + 1, h)
        c0, c1 = max(col - reach, 0), min(col + reach + 1, w)
        near = np.hypot(np.arange(c0, c1)[None, :] - col,
                        np.arange(r0, r1)[:, None] - row) / r_map[r0:r1, c0:c1]
        gap[r0:r1, c0:c1] = np.where(room[r0:r1, c0:c1],
                                     np.minimum(gap[r0:r1, c0:c1], near), -1.0)
    return np.array(born, dtype=np.float64).reshape(-1, 2)


def _inside(mask: np.ndarray, points: np.ndarray) -> np.ndarray:
    h, w = mask.shape
    on = (points[:, 0] >= 0) & (points[:, 0] < w) & (points[:, 1] >= 0) & (points[:, 1] < h)
    rows = np.clip(np.floor(points[:, 1]).astype(np.int64), 0, h - 1)
    cols = np.clip(np.floor(points[:, 0]).astype(np.int64), 0, w - 1)
    return on & mask[rows, cols]


@dataclass
class TrackState:
    """The tracking state at one frame.

    Attributes
    ----------
    frame : int
    coords : (H, W, 2) float32 array or None
        Per pixel of ``frame``, its position on the source frame (None: the identity).
    centroids : (N, 2) float64 array, pixels
    sources : (N,) int64 array, exemplar stroke each track copies
    ids : (N,) int64 array; -1 for a stroke born on this in-between frame only
    next_id : int
    grey : (H, W) uint8 array, this frame's luma (what flows are computed on)
    """

    frame: int
    coords: np.ndarray | None
    centroids: np.ndarray
    sources: np.ndarray
    ids: np.ndarray
    next_id: int
    grey: np.ndarray


class Tracker:
    """The deterministic chain of a carry (see the module notes).

    The chain visits *anchor* frames only: the source, every ``stride``-th frame from it,
    and the re-drawn frames.  An anchor's state comes from the previous anchor's by one
    optical flow between the two frames; any other frame's state comes from the anchor
    before it the same way, and is not carried further.  So a frame costs one flow, the
    state anywhere is a function of the source alone, reached in ``distance / stride``
    flows, and a chain of flows between anchors drifts less than a chain of one-frame
    flows (DIS's per-flow bias hardly grows with the displacement: on the moving cut-out
    0.01-0.03 px per one-frame flow against 0.03 px per four-frame flow and 0.07 px per
    eight-frame flow).  DIS finds displacements of up to about 20 px reliably.

    Parameters
    ----------
    style : Style
    references : ReferenceCache (or any callable frame -> Reference)
    settings : CarrySettings
    """

    def __init__(self, style: Style, references, settings: CarrySettings):
        self.style = style
        self.refs = references
        self.settings = settings
        self.source_ref = references(style.frame)
        if self.source_ref.shape != style.region.shape:
            raise ValueError(f"The style's region is {style.region.shape} but the source "
                             f"frame's image is {self.source_ref.shape}; they must match.")
        self.exemplar = style.exemplar
        self.source_orientation = (style.orientation if style.orientation is not None
                                   else orientation_field(style.exemplar, self.source_ref,
                                                          style.params.follow_flow))
        self.source_radius = radius_map(style.params, self.source_ref)
        self.context = ExemplarContext(self.source_ref, self.source_orientation,
                                       self.source_radius)
        ex_p, _ = stroke_summaries(self.exemplar)
        self.exemplar_features = self.source_ref.patch_mean_lab(
            ex_p, _radius_at(self.source_radius, ex_p))
        self._flow = cv2.DISOpticalFlow_create(settings.flow_preset)
        # tracks per unit of sum(1 / R**2) over the region, on the source frame
        n_source = len(self.exemplar) + len(style.strokes)
        self.density = n_source / _inverse_area(style.region, self.source_radius)

    # ---- where the chain goes ---------------------------------------------------------
    def is_redraw(self, frame: int) -> bool:
        n = self.settings.boil
        return n > 0 and frame != self.style.frame and (frame - self.style.frame) % n == 0

    def is_anchor(self, frame: int) -> bool:
        return (abs(frame - self.style.frame) % self.settings.stride == 0
                or self.is_redraw(frame))

    def spacing(self, ref: Reference):
        return radius_map(self.style.params, ref)

    def initial(self) -> TrackState:
        """Tracks at the source frame: the exemplar strokes (copying themselves), then the
        fill, ids 0, 1, ... in that order."""
        k = len(self.exemplar)
        ex_p, _ = stroke_summaries(self.exemplar)
        fill_p = stroke_summaries(self.style.strokes)[0] if self.style.strokes else \
            np.zeros((0, 2))
        cents = np.concatenate([ex_p, fill_p])
        sources = np.concatenate([np.arange(k), self.style.sources]).astype(np.int64)
        ids = np.arange(len(cents), dtype=np.int64)
        return TrackState(self.style.frame, None, cents, sources, ids, len(cents),
                          _grey(self.source_ref))

    # ---- one derivation ---------------------------------------------------------------
    def derive(self, anchor: TrackState, frame: int, *, persist: bool) -> TrackState:
        """The state at ``frame`` from an anchor's, by one flow between the two frames.

        ``persist``: ``frame`` is the next anchor, so new tracks get ids and dropped ones
        are gone; otherwise new strokes are this frame's only (id -1).
        """
        ref = self.refs(frame)
        grey = _grey(ref)
        if grey.shape != anchor.grey.shape:
            raise ValueError(f"Frame {frame} is {grey.shape[1]} x {grey.shape[0]} px but "
                             f"frame {anchor.frame} is {anchor.grey.shape[1]} x "
                             f"{anchor.grey.shape[0]}; a sequence keeps one size.")
        raw = self._flow.calc(grey, anchor.grey, None)              # this -> anchor
        grid = _identity_coords(grey.shape)
        reach = grid + raw
        r = self.spacing(ref)
        r_typ = float(np.median(r)) if np.ndim(r) else float(r)
        at_anchor = self.carried_region(anchor)
        moved = cv2.remap(at_anchor.astype(np.float32), reach[:, :, 0] - 0.5,
                          reach[:, :, 1] - 0.5, cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=0.0) >= 0.5
        backward = _region_flow(raw, _erode(moved, INTERIOR_SPACINGS * r_typ),
                                REGION_FLOW_SPACINGS * r_typ)
        base = grid if anchor.coords is None else anchor.coords
        reach = grid + backward
        coords = cv2.remap(base, reach[:, :, 0] - 0.5, reach[:, :, 1] - 0.5,
                           cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        cents = _advect(anchor.centroids, backward)
        state = TrackState(frame, coords, cents, anchor.sources, anchor.ids, anchor.next_id,
                           grey)
        return self._maintain(state, ref, persist)

    def carried_region(self, state: TrackState) -> np.ndarray:
        """(H, W) bool: the source region resampled through the coordinate map."""
        if state.coords is None:
            return self.style.region.copy()
        return _resample(self.style.region, state.coords) >= 0.5

    def orientation(self, state: TrackState, ref: Reference):
        """The orientation frame on ``state.frame`` (see the module notes)."""
        if self.style.params.follow_flow:
            return ref.tangent
        base = self.source_orientation
        if state.coords is None:
            return base
        r = self.spacing(ref)
        sigma = ROTATION_SMOOTHING * float(np.median(r) if np.ndim(r) else r)
        turn = _local_rotation(state.coords, sigma)
        if np.ndim(base) == 0:
            return (float(base) + turn).astype(np.float64)
        return (_resample(base, state.coords, nearest=True) + turn).astype(np.float64)

    def _maintain(self, state: TrackState, ref: Reference, persist: bool) -> TrackState:
        """Drop tracks that left the region or crowd another; keep the density.

        The tracks' domain is the carried region grown by the refinement band (the
        region model may move the outline that far).  The number of tracks there is held
        at the source frame's density (tracks per unit of 1 / R**2): where the domain
        grows, or a zoom spreads the tracks, new ones are born in the largest holes; where
        it shrinks, the most crowded die.
        """
        region = self.carried_region(state)
        r = self.spacing(ref)
        r_typ = float(np.median(r)) if np.ndim(r) else float(r)
        room = _dilate(region, BAND_SPACINGS * r_typ)
        keep = _inside(room, state.centroids)
        cents, sources, ids = state.centroids[keep], state.sources[keep], state.ids[keep]
        alive = _uncrowded(cents, ids, r)
        cents, sources, ids = cents[alive], sources[alive], ids[alive]
        # the density is kept over the carried region; tracks in the band outside it
        # stay (the refined outline may take them in) but are neither counted nor born
        target = self.density * _inverse_area(region, r)
        counted = _inside(region, cents)
        next_id = state.next_id
        if counted.sum() > target * (1.0 + DENSITY_TOLERANCE):
            alive = ~counted | _thin_out(cents, ids, r, int(round(counted.sum() - target)),
                                         among=counted)
            cents, sources, ids = cents[alive], sources[alive], ids[alive]
        elif counted.sum() < target * (1.0 - DENSITY_TOLERANCE):
            born = _largest_holes(region, cents, r, int(round(target - counted.sum())))
            if len(born):
                rng = np.random.default_rng(_seed_for(self.style.seed, state.frame))
                cents = np.concatenate([cents, born])
                sources = np.concatenate([sources, self._initial_copy(ref, born, r, rng)])
                if persist:
                    ids = np.concatenate([ids, np.arange(next_id, next_id + len(born))])
                    next_id += len(born)
                else:
                    ids = np.concatenate([ids, np.full(len(born), -1)])
        return TrackState(state.frame, state.coords, cents, sources.astype(np.int64),
                          ids.astype(np.int64), next_id, state.grey)

    def _initial_copy(self, ref, points, r, rng) -> np.ndarray:
        """The exemplar stroke each new track copies: the nearest image feature, one of
        the near-best at random (as a fresh fill starts)."""
        feat = ref.patch_mean_lab(points, _radius_at(r, points))
        d = ((feat[:, None, :] - self.exemplar_features[None, :, :]) ** 2).sum(axis=2)
        near = d <= d.min(axis=1, keepdims=True) + INITIAL_COPY_TOLERANCE
        return np.where(near, rng.random(d.shape), -1.0).argmax(axis=1).astype(np.int64)

    # ---- re-drawn frames --------------------------------------------------------------
    def redraw(self, state: TrackState, ref: Reference, before_iteration=None
               ) -> tuple[TrackState, "FrameResult"]:
        """A fresh drawing on ``state.frame``: a full synthesis over the refined region,
        whose strokes (new ids) replace the tracks."""
        region = refine_region(self, state, ref)
        res = synthesize_detailed(self.exemplar, ref, region,
                                  orientation=self.orientation(state, ref),
                                  radius=self.spacing(ref),
                                  iterations=self.settings.redraw_iterations,
                                  seed=_seed_for(self.style.seed, state.frame),
                                  axial=self.style.params.follow_flow,
                                  exemplar_context=self.context,
                                  before_iteration=before_iteration)
        ids = np.arange(state.next_id, state.next_id + len(res.strokes), dtype=np.int64)
        new = TrackState(state.frame, state.coords, res.centroids.copy(),
                         res.source.astype(np.int64), ids, state.next_id + len(ids),
                         state.grey)
        result = FrameResult(state.frame, res.strokes, ids.copy(),
                             res.source.astype(np.int64), region, self.style.params,
                             redrawn=True,
                             timings={"synthesis": res.timings.get("total", 0.0)})
        return new, result


def _lattice_seeds(mask: np.ndarray, count: int) -> np.ndarray:
    """About ``count`` points of a square lattice inside ``mask`` (pixel centres),
    evenly spread; (K, 2) float array."""
    area = int(mask.sum())
    if area == 0:
        return np.zeros((0, 2))
    step = max(1, int(np.sqrt(area / max(count, 1))))
    rows, cols = np.nonzero(mask[::step, ::step])
    pts = np.column_stack([cols * step + 0.5, rows * step + 0.5])
    if len(pts) > count:
        pts = pts[np.linspace(0, len(pts) - 1, count).astype(int)]
    return pts


def refine_region(tracker: Tracker, state: TrackState, ref: Reference) -> np.ndarray:
    """The carried region snapped to ``ref``'s edges by the region model.

    Inside the carried region deeper than a band (one spacing) it stays; outside it
    farther than the band it stays out; within the band :func:`core.region.colour_region`
    decides, seeded with the exemplar's first stroke copied onto a lattice deep inside
    the carried region (a lattice, not the tracks, so the region depends on the carried
    outline and the image only).  GrabCut runs on a crop round the region, so its
    working copy resolves the outline finely.
    """
    carried = tracker.carried_region(state)
    if not tracker.settings.refine or not carried.any():
        return carried
    r = tracker.spacing(ref)
    band = BAND_SPACINGS * (float(np.median(r)) if np.ndim(r) else float(r))
    inner = _erode(carried, band)
    outer = _dilate(carried, band)
    points = _lattice_seeds(_erode(carried, 2 * band), REFINE_SEEDS)
    if len(points) < 2:
        return carried
    rows, cols = np.nonzero(outer)
    margin = int(np.ceil(REFINE_MARGIN_SPACINGS * band))
    h, w = carried.shape
    r0, r1 = max(rows.min() - margin, 0), min(rows.max() + margin + 1, h)
    c0, c1 = max(cols.min() - margin, 0), min(cols.max() + margin + 1, w)
    crop = reference_from_pixels(ref.rgb[r0:r1, c0:c1])
    seeds = rebuild_strokes(tracker.exemplar, np.zeros(len(points), np.int64),
                            np.zeros(len(points)), points - [c0, r0])
    model = np.zeros(carried.shape, bool)
    # the region model works at WORK_PX_PER_SPACING pixels per spacing: asked at that
    # spacing, it works on the crop's own pixels, and snaps the outline to a pixel
    model[r0:r1, c0:c1] = colour_region(crop, seeds, spacing=WORK_PX_PER_SPACING,
                                        split=False)
    return inner | (model & outer)


def fill_frame(tracker: Tracker, state: TrackState, ref: Reference,
               before_iteration=None) -> FrameResult:
    """The strokes of ``state.frame``: anchored EM from the tracks in the refined region."""
    settings = tracker.settings
    t0 = time.perf_counter()
    region = refine_region(tracker, state, ref)
    t_region = time.perf_counter() - t0
    inside = _inside(region, state.centroids)
    if not region.any() or not inside.any():
        return FrameResult(state.frame, [], np.zeros(0, np.int64), np.zeros(0, np.int64),
                           region, tracker.style.params)
    # the tracker keeps the density, so the fill adds no strokes of its own: every stroke
    # is a track
    start = StartingStrokes(state.centroids[inside], state.sources[inside], settings.anchor,
                            seed_new=False)
    res = synthesize_detailed(tracker.exemplar, ref, region,
                              orientation=tracker.orientation(state, ref),
                              radius=tracker.spacing(ref), iterations=settings.iterations,
                              seed=_seed_for(tracker.style.seed, state.frame),
                              axial=tracker.style.params.follow_flow, start=start,
                              exemplar_context=tracker.context,
                              before_iteration=before_iteration)
    return FrameResult(state.frame, res.strokes, state.ids[inside].copy(),
                       res.source.astype(np.int64), region, tracker.style.params,
                       timings={"region": t_region,
                                "synthesis": res.timings.get("total", 0.0)})


def _chains(source: int, frames: Iterable[int]) -> list[list[int]]:
    """Requested frames split into the forward and backward runs from the source."""
    wanted = sorted({int(f) for f in frames})
    after = [f for f in wanted if f > source]
    before = [f for f in wanted if f < source][::-1]
    out = []
    if source in wanted:
        out.append([source])
    if after:
        out.append(after)
    if before:
        out.append(before)
    return out


def _source_result(style: Style) -> FrameResult:
    k = len(style.exemplar)
    ids = np.arange(k, k + len(style.strokes), dtype=np.int64)
    return FrameResult(style.frame, list(style.strokes), ids, style.sources.copy(),
                       style.region.copy(), style.params, redrawn=True)


def iter_carry(style: Style, reader, frames: Iterable[int], *, boil="hold",
               settings: CarrySettings | None = None, cancel: Callable[[], bool] | None = None,
               progress: Callable[[int, int, int], None] | None = None,
               cache_bytes: int = 512 * 2**20) -> Iterator[FrameResult]:
    """:func:`carry_to_frames`, yielding each frame's result as soon as it is done."""
    if not isinstance(style, Style):
        raise ValueError("style must be a core.animation.Style (see Style.from_suggestion).")
    if settings is None:
        settings = CarrySettings(boil=parse_boil(boil))
    elif boil != "hold" and parse_boil(boil) != settings.boil:
        raise ValueError("Give the boil either as boil= or inside settings, not both.")
    refs = reader if isinstance(reader, ReferenceCache) else ReferenceCache(reader, cache_bytes)
    chains = _chains(style.frame, frames)
    total = sum(len(c) for c in chains)
    if total == 0:
        return
    tracker = Tracker(style, refs, settings)

    def check(_iteration=None):
        if cancel is not None and cancel():
            raise CarryCancelled("The carry was cancelled.")

    done = 0
    for chain in chains:
        if chain == [style.frame]:
            check()
            done += 1
            if progress is not None:
                progress(style.frame, done, total)
            yield _source_result(style)
            continue
        wanted = set(chain)
        step = 1 if chain[0] > style.frame else -1
        anchor = tracker.initial()
        for frame in range(style.frame + step, chain[-1] + step, step):
            is_anchor = tracker.is_anchor(frame)
            if not is_anchor and frame not in wanted:
                continue                          # nothing depends on this frame
            check()
            t0, cpu0 = time.perf_counter(), time.process_time()
            ref = refs(frame)
            t_read = time.perf_counter() - t0
            state = tracker.derive(anchor, frame, persist=is_anchor)
            t_track = time.perf_counter() - t0 - t_read
            result = None
            if tracker.is_redraw(frame):
                state, result = tracker.redraw(state, ref, check)
            if is_anchor:
                anchor = state
            if frame not in wanted:
                continue
            if result is None:
                result = fill_frame(tracker, state, ref, check)
            result.timings.update(read=t_read, track=t_track)
            result.timings["total"] = time.perf_counter() - t0
            result.timings["cpu"] = time.process_time() - cpu0
            done += 1
            if progress is not None:
                progress(frame, done, total)
            yield result


def carry_to_frames(style: Style, reader, frames: Iterable[int], *, boil="hold",
                    settings: CarrySettings | None = None,
                    cancel: Callable[[], bool] | None = None,
                    progress: Callable[[int, int, int], None] | None = None,
                    cache_bytes: int = 512 * 2**20) -> list[FrameResult]:
    """Fill ``frames`` of a reference sequence in the style of one frame.

    Parameters
    ----------
    style : Style
        The source frame's exemplar, properties, region and fill.
    reader : callable or ReferenceCache
        ``reader(frame) -> (H, W, 3)`` RGB array (uint8, uint16 or float in [0, 1]) for
        every frame between the source and the farthest requested frame, e.g. a
        :class:`core.sequence.ImageSequence`.  Wrapped in a :class:`ReferenceCache` of
        ``cache_bytes`` unless it is one.
    frames : iterable of int
        Frame numbers to fill, on either side of the source (the carry passes through
        every frame in between; only these are returned).  The source frame itself, if
        listed, returns the style's own fill.
    boil : "hold", "every frame", "every N", "on twos" or int
        See the module notes.
    settings : CarrySettings, optional
        Everything else that decides the strokes (EM iterations, anchor, flow preset).
    cancel : callable () -> bool, optional
        Checked between frames and between EM iterations; True stops the carry with
        :class:`CarryCancelled`.  With :func:`iter_carry` the frames yielded before stay
        valid.
    progress : callable (frame, done, total), optional
        Called after each requested frame is finished.

    Returns
    -------
    list of FrameResult, in the order computed: the source (if asked), the frames after
    it ascending, then the frames before it descending.

    Notes
    -----
    No Blender and no shared state: safe to run on a worker thread, one carry per thread.
    """
    return list(iter_carry(style, reader, frames, boil=boil, settings=settings,
                           cancel=cancel, progress=progress, cache_bytes=cache_bytes))


def carry_chunk(style: Style, reader, first: int, last: int, *, boil="hold",
                settings: CarrySettings | None = None, **kwargs) -> list[FrameResult]:
    """Frames ``first`` to ``last`` (inclusive), computed from the source frame alone.

    The tracking chain is replayed from the source over the anchors before the chunk
    (one flow per anchor and the track upkeep, no filling), so a chunk gives exactly the
    strokes a one-process carry of the whole range gives for those frames, in whichever
    process and order it runs.
    """
    if int(last) < int(first):
        raise ValueError(f"A chunk's last frame ({last}) comes before its first ({first}).")
    return carry_to_frames(style, reader, range(int(first), int(last) + 1), boil=boil,
                           settings=settings, **kwargs)
