"""What the worker thread holds and hands back, apart from the main thread's records.

A :class:`WorkerSession` is one record's ``core.Autocompleter`` and the signatures of its
history; only the controller's worker touches it.  :class:`Placement` is a snapshot of
where core strokes go in the drawing, usable on any thread; :class:`SuggestionResult` is
what a suggestion or edit job returns for the main thread to write.  No bpy here.
"""

from __future__ import annotations

import uuid
from collections import OrderedDict
from dataclasses import dataclass, replace

import numpy as np

from ._core import Autocompleter, Stroke
from .reference_map import ReferenceMap

__all__ = ["WorkerSession", "KeptStyle", "Placement", "SuggestionResult", "WORKER_SUGGESTIONS",
           "OFF_IMAGE", "segments", "contours"]

WORKER_SUGGESTIONS = 8
"""Suggestions a worker session remembers by id (twice a record's, so the last reference
to an old suggestion, thousands of strokes to free, is dropped on the worker, never on
the main thread)."""


class SuggestionGone(ValueError):
    """The suggestion an edit names is no longer known, said in a sentence."""


class WorkerSession:
    """One record's core session and what it needs, touched on the worker thread only.

    The history is kept from the first stroke on; the ``Autocompleter`` is made when
    first needed, once the reference is analysed, so recording strokes never waits for
    (or fails with) the reference.
    """

    def __init__(self, reference_source, ref_key):
        self._reference_source = reference_source
        self.ref_key = ref_key
        self._ac = None
        self._strokes: list = []
        self._auto: list[bool] = []
        self._accepted_upto = 0
        self.sigs: list[int] = []
        self.suggestions: OrderedDict[str, tuple] = OrderedDict()
        self.last_style: KeptStyle | None = None     # the suggestion accepted last, to carry
        # the kept suggestions' region masks, bytes (read by the main thread for its budget)
        self.mask_bytes = 0

    @property
    def ac(self):
        if self._ac is not None and self._ac.reference is None:
            self._ac.reference = self._reference_source(self.ref_key)
        if self._ac is None:
            ac = Autocompleter(self._reference_source(self.ref_key))
            for stroke, auto in zip(self._strokes, self._auto):
                _add_existing(ac, stroke, auto)
            ac.accepted_upto = self._accepted_upto
            self._ac, self._strokes, self._auto = ac, [], []
        return self._ac

    def add(self, strokes, sigs, auto) -> None:
        auto = [bool(a) for a in auto]
        if self._ac is None:
            self._strokes.extend(strokes)
            self._auto.extend(auto)
        else:
            for stroke, a in zip(strokes, auto):
                _add_existing(self._ac, stroke, a)
        self.sigs.extend(int(s) for s in sigs)
        if any(auto):
            # strokes before the newest accepted ones never chain with later strokes
            self.set_accepted_upto(len(self.sigs) - len(auto) + max(
                i for i, a in enumerate(auto) if a) + 1)

    def release(self, ref_key) -> None:
        """Let go of the analysed reference ``ref_key`` (fetched again when needed)."""
        if self._ac is not None and self.ref_key == ref_key:
            self._ac.reference = None

    def set_accepted_upto(self, index: int) -> None:
        if self._ac is None:
            self._accepted_upto = index
        else:
            self._ac.accepted_upto = index

    def remove(self, indices) -> None:
        gone = set(int(i) for i in indices)
        if self._ac is None:
            keep = [i for i in range(len(self.sigs)) if i not in gone]
            self._accepted_upto = sum(1 for i in keep if i < self._accepted_upto)
            self._strokes = [self._strokes[i] for i in keep]
            self._auto = [self._auto[i] for i in keep]
        else:
            self._ac.suggestion = None     # shared suggestions are never renumbered in place
            self._ac.remove_strokes(sorted(gone))
        self.sigs = [s for i, s in enumerate(self.sigs) if i not in gone]

    def register(self, sug, sigs: np.ndarray) -> str:
        sid = uuid.uuid4().hex
        self.keep(sid, sug, sigs)
        return sid

    def keep(self, sid: str, sug, sigs: np.ndarray) -> None:
        """Keep suggestion ``sug`` under ``sid`` (the :data:`WORKER_SUGGESTIONS` newest)."""
        self.suggestions[sid] = (sug, np.asarray(sigs, np.int64))
        while len(self.suggestions) > WORKER_SUGGESTIONS:
            self.suggestions.popitem(last=False)
        masks = {id(m): m.nbytes for kept, _ in self.suggestions.values()
                 for m in (kept.region, kept.inferred_region) if m is not None}
        self.mask_bytes = sum(masks.values())

    def exemplar_sigs(self, sug) -> np.ndarray:
        return np.array([self.sigs[i] for i in sug.exemplar], np.int64)

    def base(self, sid: str):
        """The suggestion ``sid`` with its exemplar renumbered to today's history."""
        if sid not in self.suggestions:
            raise SuggestionGone("The suggestion to edit is gone; draw again or suggest.")
        sug, sigs = self.suggestions[sid]
        at, found = self.locate(sigs)
        if not found.all():
            raise SuggestionGone("Some exemplar strokes of this suggestion were erased; "
                                 "draw a few similar strokes again.")
        return replace(sug, exemplar=at.tolist())

    def locate(self, sigs) -> tuple[np.ndarray, np.ndarray]:
        """Where the strokes of signatures ``sigs``, (S,), are in the history now: their
        indices, (S,) int64 (the last stroke of a signature drawn twice; 0 where not
        found), and which were found, (S,) bool."""
        sigs = np.asarray(sigs, np.int64).reshape(-1)
        # only the history strokes carrying one of the signatures go into the dict (the
        # last one of each wins): a dict of the whole history costs tens of milliseconds
        # on a layer of 100,000 strokes
        history = np.fromiter(self.sigs, np.int64, len(self.sigs))
        hits = np.flatnonzero(np.isin(history, sigs))
        where = dict(zip(history[hits].tolist(), hits.tolist()))
        at = np.fromiter((where.get(s, -1) for s in sigs.tolist()), np.int64, len(sigs))
        return at.clip(0), at >= 0


@dataclass
class KeptStyle:
    """The style (``core.animation.Style``) of the suggestion accepted last, with the
    signatures of its exemplar strokes, (E,), and of its fill's strokes, (F,), in the
    style's order: a carry checks them against the drawing as it is then."""

    style: object
    exemplar_sigs: np.ndarray
    fill_sigs: np.ndarray


OFF_IMAGE = Stroke(np.array([[-1.0, -1.0]]))
"""Stands in the history for a stroke core refuses (drawn absurdly far off the
reference): the history stays aligned with the drawing, and it never repeats anything."""


def _add_existing(ac, stroke, autocompleted: bool) -> None:
    try:
        ac.add_existing(stroke, autocompleted=autocompleted)
    except ValueError:
        ac.add_existing(OFF_IMAGE, autocompleted=autocompleted)


@dataclass
class Placement:
    """Where core strokes go in the drawing: a snapshot of the mapping, on any thread."""

    ref_map: ReferenceMap
    l2w: np.ndarray
    plane_y: float
    sight: object = None

    def pixels(self, positions: np.ndarray) -> np.ndarray:
        return self.ref_map.pixels_from_local(positions, self.l2w, sight=self.sight)[0]

    def local(self, pixels: np.ndarray) -> np.ndarray:
        return self.ref_map.local_from_pixels(pixels, self.plane_y, self.l2w, sight=self.sight)

    def world(self, pixels: np.ndarray) -> np.ndarray:
        local = self.local(pixels)
        return local @ self.l2w[:3, :3].T + self.l2w[:3, 3]


@dataclass
class SuggestionResult:
    """What a suggestion or edit job hands back to the main thread."""

    sid: str | None
    suggestion: object
    exemplar_sigs: np.ndarray
    buffer: object
    saved: object
    exemplar_world: np.ndarray
    outline_world: np.ndarray
    note: str = ""
    written_sigs: np.ndarray | None = None      # the buffer's stroke signatures
    emptied: str | None = None                  # an edit of this suggestion left nothing


def segments(polylines, closed: bool = False) -> np.ndarray:
    """(K, 3) endpoints of line segments along world-space polylines (for LINES drawing)."""
    parts = []
    for pts in polylines:
        pts = np.asarray(pts, np.float64)
        if closed and len(pts) > 1:
            pts = np.vstack([pts, pts[:1]])
        if len(pts) < 2 or not np.all(np.isfinite(pts)):
            continue
        parts.append(np.repeat(pts, 2, axis=0)[1:-1])
    return np.concatenate(parts) if parts else np.zeros((0, 3))


def contours(mask: np.ndarray) -> list:
    import cv2

    contours, _ = cv2.findContours(np.asarray(mask, np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_SIMPLE)
    return [c.reshape(-1, 2) + 0.5 for c in contours]
