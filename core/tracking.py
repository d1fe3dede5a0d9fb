"""The carry's tracking chain and its per-frame step.

:class:`Tracker` derives the state of any frame of a shot (a coordinate map to the
source frame and the tracks) from the source over anchor frames; :func:`fill_frame`
turns a frame's state into its strokes (the region refined on that frame's image, then
anchored EM).  See :mod:`core.animation` for the method and the driver over a range.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from .anisotropy import fill_stretch
from .band_region import refine_in_band
from .carry_style import CarrySettings, FrameResult, Style, seed_for
from .flow import (advect, dilate, erode, flow_near, identity_coords, luma,
                   local_rotation, region_flow, resample)
from .inference import orientation_field, radius_map
from .reference import Reference
from .stroke import stroke_summaries
from .synthesis import (INITIAL_COPY_TOLERANCE, ExemplarContext, StartingStrokes,
                        synthesize_detailed)
from .track_upkeep import (DENSITY_TOLERANCE, inverse_area, largest_holes, points_inside,
                           radius_at, thin_out, uncrowded)

__all__ = ["TrackState", "Tracker", "refine_region", "fill_frame", "BAND_SPACINGS",
           "INTERIOR_SPACINGS", "REGION_FLOW_SPACINGS", "ROTATION_SMOOTHING",
           "MAX_STEP_MOTION"]

BAND_SPACINGS = 0.5
"""Half-width of the band around the carried outline where the region model decides, in
spacings: wide enough for the carried outline's error, narrow enough to keep a
neighbouring edge of the image out of its reach."""

INTERIOR_SPACINGS = 2.0
"""Depth (in spacings) below the outline from which the region's own motion is taken."""

REGION_FLOW_SPACINGS = 2.0
"""Gaussian sigma (in spacings) over which the region's interior motion is extended."""

ROTATION_SMOOTHING = 2.0
"""Gaussian sigma (in spacings) of the local rotation map; the flow's Jacobian is noisy."""

MAX_STEP_MOTION = 12.0
"""Pixels the subject may move between two anchors of the chain.  The chain's step is
:attr:`CarrySettings.stride` frames while the subject moves slowly, and shorter when its
speed, measured on the step before, would carry it further in one step: DIS finds
displacements of up to about 20 px reliably, and a cut-out crossing a 256 px picture in
12 frames (8 px a frame, 32 px a four-frame step) lost its region at the second step
(IoU 0.74, then 0.63 by frame 12; one-frame steps 0.99-1.00).  The step after the source
is one frame, which measures the speed to start with."""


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
    region : (H, W) bool array or None
        The carried region (:meth:`Tracker.carried_region`), kept once computed; treat
        it as read-only.
    speed : float or None
        How far the region moved per frame from the anchor this state was derived from,
        pixels (the median over the region); None at the source.
    """

    frame: int
    coords: np.ndarray | None
    centroids: np.ndarray
    sources: np.ndarray
    ids: np.ndarray
    next_id: int
    grey: np.ndarray
    region: np.ndarray | None = field(default=None, repr=False, compare=False)
    speed: float | None = None


def is_redraw(frame: int, source: int, settings: CarrySettings) -> bool:
    """Whether a carry from ``source`` re-draws ``frame`` (its boil)."""
    n = settings.boil
    return n > 0 and frame != source and (frame - source) % n == 0


class Tracker:
    """The deterministic chain of a carry (see :mod:`core.animation`).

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
        self.source_radius = radius_map(style.params, self.source_ref, region=style.region)
        self.context = ExemplarContext(self.source_ref, self.source_orientation,
                                       self.source_radius)
        ex_p, ex_v = stroke_summaries(self.exemplar)
        self.exemplar_features = self.source_ref.patch_mean_lab(
            ex_p, radius_at(self.source_radius, ex_p))
        # what the stretch of a frame's fill is made from (core.anisotropy.fill_stretch,
        # as synthesis reads the exemplar on the source frame)
        self._stretch_inputs = (ex_p, ex_v, radius_at(self.source_orientation, ex_p),
                                radius_at(self.source_radius, ex_p))
        self._flow = cv2.DISOpticalFlow_create(settings.flow_preset)
        self._identity = None
        # tracks per unit of sum(1 / R**2) over the region, on the source frame
        n_source = len(self.exemplar) + len(style.strokes)
        self.density = n_source / inverse_area(style.region, self.source_radius)

    def _grid(self, shape) -> np.ndarray:
        """(H, W, 2) pixel-centre positions, made once per carry (read-only)."""
        if self._identity is None or self._identity.shape[:2] != tuple(shape):
            self._identity = identity_coords(shape)
        return self._identity

    # ---- where the chain goes ---------------------------------------------------------
    def is_redraw(self, frame: int) -> bool:
        return is_redraw(frame, self.style.frame, self.settings)

    def is_anchor(self, anchor: TrackState, frame: int) -> bool:
        """Whether ``frame``, on the way from the chain's latest ``anchor``, is the next
        anchor: a re-drawn frame, or a step away (:meth:`step`)."""
        return (is_redraw(frame, self.style.frame, self.settings)
                or abs(frame - anchor.frame) >= self.step(anchor))

    def step(self, anchor: TrackState) -> int:
        """Frames from ``anchor`` to the next anchor: the stride, shortened so the subject,
        at the speed it moved on the way to ``anchor``, moves at most
        :data:`MAX_STEP_MOTION` in one step; one frame while nothing has moved yet
        (after the source, and after held plates since)."""
        if anchor.speed is None:
            return 1
        if anchor.speed <= 0:
            return int(self.settings.stride)
        return int(np.clip(np.floor(MAX_STEP_MOTION / anchor.speed), 1,
                           self.settings.stride))

    def spacing(self, ref: Reference):
        # clamped about the source frame's region: the subject moves little between
        # frames, and the spacing is what matters, not the clamp's exact bounds
        region = self.style.region if self.style.region.shape == ref.shape else None
        return radius_map(self.style.params, ref, region=region)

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
                          luma(self.source_ref))

    # ---- one derivation ---------------------------------------------------------------
    def derive(self, anchor: TrackState, frame: int, *, persist: bool) -> TrackState:
        """The state at ``frame`` from an anchor's, by one flow between the two frames.

        ``persist``: ``frame`` is the next anchor, so new tracks get ids and dropped ones
        are gone; otherwise new strokes are this frame's only (id -1).
        """
        ref = self.refs(frame)
        grey = luma(ref)
        if grey.shape != anchor.grey.shape:
            raise ValueError(f"Frame {frame} is {grey.shape[1]} x {grey.shape[0]} px but "
                             f"frame {anchor.frame} is {anchor.grey.shape[1]} x "
                             f"{anchor.grey.shape[0]}; a sequence keeps one size.")
        at_anchor = self.carried_region(anchor)
        if grey is anchor.grey or np.array_equal(grey, anchor.grey):
            # the same picture (a still reference, a held plate): nothing moved, so no
            # flow to compute (DIS gives zero there anyway); a carry to frame 1001 of a
            # still took 7.5 s in 250 flows and their region resampling, 1.2 s without
            # the subject's speed is not measured on a held plate: it keeps the anchor's
            # (a shot on twos measured 0 on each held frame, and the next four-frame step
            # moved two poses at once: IoU 0.40)
            state = TrackState(frame, anchor.coords, anchor.centroids, anchor.sources,
                               anchor.ids, anchor.next_id, grey, anchor.region,
                               speed=anchor.speed)
            if anchor.frame != self.style.frame:
                # the anchor's tracks were kept on this very picture already: the same
                # again (a still's 1,000 frames, each an anchor while nothing moves, took
                # 1.6 s kept again, 0.9 s not)
                return state
            return self._maintain(state, ref, persist)
        raw = flow_near(self._flow, grey, anchor.grey, at_anchor)   # this -> anchor
        grid = self._grid(grey.shape)
        reach = grid + raw
        r = self.spacing(ref)
        r_typ = float(np.median(r)) if np.ndim(r) else float(r)
        moved = cv2.remap(at_anchor.astype(np.float32), reach[:, :, 0] - 0.5,
                          reach[:, :, 1] - 0.5, cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=0.0) >= 0.5
        backward = region_flow(raw, erode(moved, INTERIOR_SPACINGS * r_typ),
                                REGION_FLOW_SPACINGS * r_typ)
        base = grid if anchor.coords is None else anchor.coords
        reach = grid + backward
        coords = cv2.remap(base, reach[:, :, 0] - 0.5, reach[:, :, 1] - 0.5,
                           cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        cents = advect(anchor.centroids, backward)
        motion = np.hypot(backward[..., 0], backward[..., 1])[moved] if moved.any() else \
            np.zeros(1)
        speed = float(np.median(motion)) / max(abs(frame - anchor.frame), 1)
        state = TrackState(frame, coords, cents, anchor.sources, anchor.ids, anchor.next_id,
                           grey, speed=speed)
        return self._maintain(state, ref, persist)

    def carried_region(self, state: TrackState) -> np.ndarray:
        """(H, W) bool: the source region resampled through the coordinate map (computed
        once per state; read-only)."""
        if state.region is None:
            state.region = self.style.region.copy() if state.coords is None else \
                resample(self.style.region, state.coords) >= 0.5
        return state.region

    def orientation(self, state: TrackState, ref: Reference):
        """The orientation frame on ``state.frame`` (see :mod:`core.animation`)."""
        if self.style.params.follow_flow:
            return ref.tangent
        base = self.source_orientation
        if state.coords is None:
            return base
        r = self.spacing(ref)
        sigma = ROTATION_SMOOTHING * float(np.median(r) if np.ndim(r) else r)
        turn = local_rotation(state.coords, sigma)
        if np.ndim(base) == 0:
            return (float(base) + turn).astype(np.float64)
        return (resample(base, state.coords, nearest=True) + turn).astype(np.float64)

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
        room = dilate(region, BAND_SPACINGS * r_typ)
        keep = points_inside(room, state.centroids)
        cents, sources, ids = state.centroids[keep], state.sources[keep], state.ids[keep]
        # measured in the metric this frame's fill is spaced in
        ex_p, ex_v, ex_o, ex_r = self._stretch_inputs
        stretch = fill_stretch(self.exemplar, ex_p, ex_v, ex_o, ex_r,
                               self.orientation(state, ref), region) \
            if region.any() else None
        alive = uncrowded(cents, ids, r, stretch)
        cents, sources, ids = cents[alive], sources[alive], ids[alive]
        # the density is kept over the carried region; tracks in the band outside it
        # stay (the refined outline may take them in) but are neither counted nor born
        target = self.density * inverse_area(region, r)
        counted = points_inside(region, cents)
        next_id = state.next_id
        if counted.sum() > target * (1.0 + DENSITY_TOLERANCE):
            alive = ~counted | thin_out(cents, ids, r, int(round(counted.sum() - target)),
                                         among=counted, stretch=stretch)
            cents, sources, ids = cents[alive], sources[alive], ids[alive]
        elif counted.sum() < target * (1.0 - DENSITY_TOLERANCE):
            born = largest_holes(region, cents, r, int(round(target - counted.sum())),
                                 stretch)
            if len(born):
                rng = np.random.default_rng(seed_for(self.style.seed, state.frame))
                cents = np.concatenate([cents, born])
                sources = np.concatenate([sources, self._initial_copy(ref, born, r, rng)])
                if persist:
                    ids = np.concatenate([ids, np.arange(next_id, next_id + len(born))])
                    next_id += len(born)
                else:
                    ids = np.concatenate([ids, np.full(len(born), -1)])
        return TrackState(state.frame, state.coords, cents, sources.astype(np.int64),
                          ids.astype(np.int64), next_id, state.grey, region, state.speed)

    def _initial_copy(self, ref, points, r, rng) -> np.ndarray:
        """The exemplar stroke each new track copies: the nearest image feature, one of
        the near-best at random (as a fresh fill starts)."""
        feat = ref.patch_mean_lab(points, radius_at(r, points))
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
                                  seed=seed_for(self.style.seed, state.frame),
                                  axial=self.style.params.follow_flow,
                                  exemplar_context=self.context,
                                  before_iteration=before_iteration)
        ids = np.arange(state.next_id, state.next_id + len(res.strokes), dtype=np.int64)
        new = TrackState(state.frame, state.coords, res.centroids.copy(),
                         res.source.astype(np.int64), ids, state.next_id + len(ids),
                         state.grey, speed=state.speed)
        result = FrameResult(state.frame, res.strokes, ids.copy(),
                             res.source.astype(np.int64), region, self.style.params,
                             redrawn=True,
                             timings={"synthesis": res.timings.get("total", 0.0)})
        return new, result


def refine_region(tracker: Tracker, state: TrackState, ref: Reference) -> np.ndarray:
    """The carried region snapped to ``ref``'s edges by the region model.

    Inside the carried region deeper than a band (:data:`BAND_SPACINGS` of the spacing)
    it stays; outside it farther than the band it stays out; within the band GrabCut
    decides (:func:`core.band_region.refine_in_band`).  The region depends on the
    carried outline and the image only, never on the tracks.
    """
    carried = tracker.carried_region(state)
    if not tracker.settings.refine or not carried.any():
        return carried.copy()
    r = tracker.spacing(ref)
    band = BAND_SPACINGS * (float(np.median(r)) if np.ndim(r) else float(r))
    return refine_in_band(ref.pixels, carried, band)


def fill_frame(tracker: Tracker, state: TrackState, ref: Reference,
               before_iteration=None) -> FrameResult:
    """The strokes of ``state.frame``: anchored EM from the tracks in the refined region."""
    settings = tracker.settings
    t0 = time.perf_counter()
    region = refine_region(tracker, state, ref)
    t_region = time.perf_counter() - t0
    inside = points_inside(region, state.centroids)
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
                              seed=seed_for(tracker.style.seed, state.frame),
                              axial=tracker.style.params.follow_flow, start=start,
                              exemplar_context=tracker.context,
                              before_iteration=before_iteration)
    return FrameResult(state.frame, res.strokes, state.ids[inside].copy(),
                       res.source.astype(np.int64), region, tracker.style.params,
                       timings={"region": t_region,
                                "synthesis": res.timings.get("total", 0.0)})
