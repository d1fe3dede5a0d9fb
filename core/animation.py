"""Carry one frame's fill to a frame range, temporally coherent.

A :class:`Style` is what the artist made on one frame of a shot (its exemplar, filling
properties, region and fill).  :func:`carry_to_frames` fills other frames of the
reference sequence with it, one :class:`FrameResult` per frame, as plain data that the
add-on (or :mod:`autostroke_farm`) writes to a layer later.

This module is the driver over a frame range and the public surface of the carry; the
work lives in small modules by job, whose public names it re-exports:

- :mod:`core.carry_style`: :class:`Style`, :class:`CarrySettings`, :class:`FrameResult`,
  :func:`parse_boil` (what a carry takes and gives);
- :mod:`core.tracking`: :class:`Tracker` and :class:`TrackState` (the tracking chain),
  :func:`fill_frame` and :func:`refine_region` (the per-frame step);
- :mod:`core.flow`: optical flow and the warping of maps, masks and points;
- :mod:`core.track_upkeep`: births and deaths of tracks at the source's density.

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
  Near the outline the flow is replaced by the region's own motion (:func:`core.flow.region_flow`);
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

import time
from typing import Callable, Iterable, Iterator

import numpy as np

from .carry_style import (ANCHOR, ANCHOR_STRIDE, CARRY_ITERATIONS, CarryCancelled,
                          CarrySettings, FrameResult, Style, parse_boil)
from .flow import FLOW_PRESET
from .sequence import ReferenceCache
from .tracking import TrackState, Tracker, fill_frame, refine_region

__all__ = ["Style", "FrameResult", "CarryCancelled", "CarrySettings", "Tracker",
           "TrackState", "carry_to_frames", "iter_carry", "carry_chunk", "fill_frame",
           "refine_region", "parse_boil", "FLOW_PRESET", "CARRY_ITERATIONS", "ANCHOR",
           "ANCHOR_STRIDE", "frames_read"]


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


def frames_read(source: int, frames: Iterable[int]) -> list[int]:
    """The frames whose references a carry from ``source`` to ``frames`` may read, in
    order: the source, every frame between it and the farthest of ``frames`` each way
    (the chain's anchors, whose spacing follows the subject's speed, :class:`Tracker`),
    and the frames themselves.  What a farm checks before any chunk runs: a missing plate
    between the source and a chunk fails every frame after it."""
    source = int(source)
    wanted = {int(f) for f in frames}
    read = {source} | wanted
    if any(f > source for f in wanted):
        read.update(range(source, max(wanted) + 1))
    if any(f < source for f in wanted):
        read.update(range(min(wanted), source + 1))
    return sorted(read)


def _source_result(style: Style) -> FrameResult:
    k = len(style.exemplar)
    ids = np.arange(k, k + len(style.strokes), dtype=np.int64)
    return FrameResult(style.frame, list(style.strokes), ids, style.sources.copy(),
                       style.region.copy(), style.params, redrawn=True)


def iter_carry(style: Style, reader, frames: Iterable[int], *, boil="hold",
               settings: CarrySettings | None = None, cancel: Callable[[], bool] | None = None,
               progress: Callable[[int, int, int], None] | None = None,
               cache_bytes: int = 512 * 2**20) -> Iterator[FrameResult]:
    """:func:`carry_to_frames`, yielding each frame's result as soon as it is done.

    Parameters
    ----------
    style, reader, frames, boil, settings, cancel, progress, cache_bytes
        As for :func:`carry_to_frames`.

    Yields
    ------
    FrameResult
        One per requested frame, in the order :func:`carry_to_frames` lists them.  A
        cancelled carry stops with :class:`CarryCancelled`; what was yielded stays valid.
    """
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
            is_anchor = tracker.is_anchor(anchor, frame)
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
    cache_bytes : int, default 512 MiB
        Byte budget of the analysed references kept while carrying.

    Returns
    -------
    list of FrameResult, in the order computed: the source (if asked), the frames after
    it ascending, then the frames before it descending.

    Notes
    -----
    No Blender and no shared state: safe to run on a worker thread, one carry per thread.

    References
    ----------
    The paper draws one frame; carrying its fill along a video follows Bénard et al.
    2013, "Stylizing Animation by Example" (temporal coherence from optical flow), with
    each frame's strokes relaxed by the paper's "Stroke Synthesis" EM iterations.

    Examples
    --------
    A flat grey sequence: the fill of frame 1 holds on frames 2 and 3.

    >>> import numpy as np
    >>> from core import FillParams, Reference, Stroke
    >>> grey = np.full((96, 96, 3), 128, np.uint8)
    >>> yy, xx = np.mgrid[:96, :96]
    >>> region = (xx - 48) ** 2 + (yy - 48) ** 2 < 30 ** 2
    >>> hatch = [Stroke([[x, 30.0], [x + 4, 40.0]]) for x in (30.0, 37.0, 44.0)]
    >>> style = Style.from_fill(1, hatch, Reference.from_array(grey), region,
    ...                         FillParams(7.0))
    >>> results = carry_to_frames(style, lambda frame: grey, [2, 3])
    >>> [r.frame for r in results], len(results[1].strokes) == len(results[0].strokes)
    ([2, 3], True)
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

    Parameters
    ----------
    style, reader, boil, settings
        As for :func:`carry_to_frames`; further keywords go to it too.
    first, last : int
        The chunk's frames, inclusive, ``first <= last``.

    Returns
    -------
    list of FrameResult
        As :func:`carry_to_frames` gives them for ``range(first, last + 1)``.
    """
    if int(last) < int(first):
        raise ValueError(f"A chunk's last frame ({last}) comes before its first ({first}).")
    return carry_to_frames(style, reader, range(int(first), int(last) + 1), boil=boil,
                           settings=settings, **kwargs)
