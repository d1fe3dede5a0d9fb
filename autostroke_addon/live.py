"""The live state of the add-on: the one place that owns it.

Per Grease Pencil object one :class:`Controller`; per (layer, keyframe) of that object one
:class:`Record`, holding what the watcher knows of that drawing (the strokes' signatures in
history order, a snapshot for cheap change checks, the drawing plane) and the pending
suggestion shown in that layer's preview.  The modal watcher, every operator, the panel, the
overlay and the property updates ask :func:`controller_for`; nothing creates or replaces
another's state.

Threads.  Grease Pencil data is read and written on the main thread only, in bulk buffers.
Everything slow runs on the controller's one worker thread, in submission order: loading
and analysing the reference, turning strokes into ``core`` strokes, the session's history
changes, inference and synthesis, and building the preview's buffers.  The worker owns each
record's ``Autocompleter`` (a :class:`WorkerSession`); the main thread never touches
it.  Every request and result carries its record's key and a generation: a result lands
only in the record it was computed for, and only if nothing newer was asked of that record
since.  Synchronous or not is how a call waits (``wait=True``), not a kind of controller.

Cancelling.  Suggestion, edit and reference jobs carry a :class:`CancelToken`;
the synthesis checks it once per EM iteration and the reference analysis between its
steps.  A newer request for a record cancels the older one; Esc in the watcher cancels
whatever is computing.

The module is long (about 950 lines) because what it owns is one piece of state: the
controller, its records and their previews change together, and splitting them would let
two modules write the same record.  What does not touch that state is already elsewhere
(:mod:`.worker_session`, :mod:`.strokes`, :mod:`.reference_map`, :mod:`.pending`).
"""

from __future__ import annotations

import atexit
import os
import threading
import time
import traceback
from collections import OrderedDict
from concurrent.futures import Future
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from . import gp_adapter as gpa
from . import pending as saved_state
from ._core import (CancelToken, Cancelled, DaemonWorker, FillParams, Reference, Style,
                    Suggestion, check_cancelled, orientation_field)
from .reference_map import (ReferenceMap, UnusableReference, fitted, frame_path, image_file,
                            frame_settings, layer_transform, read_fitted,
                            image_of, image_pixels, image_size,
                            layer_to_world, map_key, sequence_frame)
from .strokes import attribute_types, core_strokes, stroke_buffer
from .worker_session import (KeptStyle, Placement, SuggestionResult, WorkerSession,
                             contours, segments)

__all__ = ["ControllerError", "Controller", "Record", "Pending", "PREVIEW_PREFIX",
           "VIEW_PREFIX", "controller_for", "existing_controller", "close_all",
           "mark_dirty", "mark_all_stale", "all_controllers", "follow_renames",
           "watched_object", "is_watching", "KIND_VIEW_HIDDEN", "refuse_kind_view",
           "ARTIST_ERRORS", "n_strokes", "preview_layer_name", "is_helper_layer",
           "bpy_abspath", "WATCHING", "RECENT_SUGGESTIONS"]

PREVIEW_PREFIX = "Autostroke Preview: "
"""Each drawing layer's suggestions live in a layer named this plus the layer's name."""
VIEW_PREFIX = "Autostroke View"
"""Display layers of the manual/autocompleted view start with this."""
KIND_VIEW_HIDDEN = "autostroke_view_hidden"
"""Custom property of the Grease Pencil data: the layers the manual/autocompleted view
hid (:mod:`.views`)."""
RECENT_SUGGESTIONS = 4
"""Suggestions a record remembers, so undo can bring back an earlier one without work."""

REFERENCE_BUDGET = 1536 * 2 ** 20
"""Bytes of analysed reference frames (of an image sequence or movie) a controller keeps."""
SESSION_BUDGET = 1024 * 2 ** 20
"""Bytes of the region masks the worker keeps with the suggestions of a controller's
records (two full-size masks a suggestion, 33 MB at 4096 x 4096, and up to
:data:`worker_session.WORKER_SUGGESTIONS` a keyframe).  Past it, the records of the
keyframes looked at longest ago go, their worker history with them; looked at again,
they are read again from the drawing and the file, as after reopening it (200 keyframes
at 4096 x 4096 would hold about 10 GB otherwise)."""
REFERENCE_BYTES_PER_PIXEL = 24
"""About what an analysed reference holds per pixel, counted high: an 8-bit image keeps
its 3 bytes, labels and material labels 1-2 each, L* and gradient 2 each (about 10); a
float image 12 bytes of pixels instead of 3.  The tangent field and box maps sit on
coarser grids (see :class:`core.Reference`)."""

WATCHING: set[str] = set()
"""Names of the objects a running watcher follows (runtime only: never saved in a file)."""

_CONTROLLERS: dict[str, "Controller"] = {}


class ControllerError(ValueError):
    """Something the artist must fix, said in a sentence (shown as an operator report)."""


ARTIST_ERRORS = (ControllerError, UnusableReference)
"""What an operator, a tool or the watcher reports to the artist as a sentence (anything
else is a bug, shown with its traceback in the console)."""


def n_strokes(n: int) -> str:
    """"1 stroke", "172 strokes"."""
    return f"{n} stroke" if n == 1 else f"{n} strokes"


def preview_layer_name(layer_name: str) -> str:
    return PREVIEW_PREFIX + layer_name


def is_helper_layer(name: str) -> bool:
    """True for the layers Autostroke makes (previews, views): never drawn on or watched."""
    return name.startswith(PREVIEW_PREFIX) or name.startswith(VIEW_PREFIX)


def controller_for(obj) -> "Controller":
    """The controller of the Grease Pencil object ``obj``, made on first use."""
    if obj is None or obj.type != "GREASEPENCIL":
        raise ControllerError("Select a Grease Pencil object to autocomplete on.")
    ctl = existing_controller(obj)
    if ctl is None:
        ctl = _CONTROLLERS[obj.name] = Controller(obj.name)
        ctl.obj_uid = obj.session_uid
    return ctl


def existing_controller(obj) -> "Controller | None":
    """The controller of ``obj``, or None; never another object's that had its name."""
    if obj is None:
        return None
    ctl = _CONTROLLERS.get(obj.name)
    if ctl is not None and ctl.obj_uid != obj.session_uid:
        follow_renames()
        ctl = _CONTROLLERS.get(obj.name)
    return ctl if ctl is not None and ctl.obj_uid == obj.session_uid else None


def follow_renames() -> None:
    """Key every controller (and watch flag) by its object's name now: a renamed object
    keeps its state and its watcher; a deleted one's is closed, so a new object taking
    its name starts afresh."""
    import bpy

    by_uid = {o.session_uid: o for o in bpy.data.objects}
    moved = []
    # every controller out from under its old name first, so a renamed object never
    # meets a deleted one's entry under the name it took (or a swapped partner's)
    for name, ctl in list(_CONTROLLERS.items()):
        obj = by_uid.get(ctl.obj_uid)
        if obj is not None and obj.name == name:
            continue
        del _CONTROLLERS[name]
        watching = name in WATCHING
        WATCHING.discard(name)
        if obj is None:
            ctl.close()
        else:
            moved.append((obj, ctl, watching))
    for obj, ctl, watching in moved:
        ctl.obj_name = obj.name
        _CONTROLLERS[obj.name] = ctl
        if watching:
            WATCHING.add(obj.name)


def is_watching(obj) -> bool:
    """The watcher runs on ``obj`` (not on a deleted object that had its name)."""
    return existing_controller(obj) is not None and obj.name in WATCHING


def watched_object(name: str, uid: int):
    """The object a watcher started on as ``name`` (``uid``: its session_uid), under its
    name now, or None when it is gone."""
    import bpy

    obj = bpy.data.objects.get(name)
    if obj is not None and obj.session_uid == uid:
        return obj
    follow_renames()
    return next((o for o in bpy.data.objects if o.session_uid == uid), None)


def all_controllers() -> list:
    return list(_CONTROLLERS.values())


def close_all() -> None:
    """Forget every controller (a new file, the add-on disabled, the interpreter's exit):
    what their workers compute is cancelled, and the workers stop after it
    (``core.worker`` waits for them at exit)."""
    for ctl in _CONTROLLERS.values():
        ctl.close()
    _CONTROLLERS.clear()
    WATCHING.clear()


# at exit, before core.worker waits for the threads (atexit runs the last registered
# first): cancelled, an analysis or a fill stops at its next check.  Registered with the
# module, not in register(): Blender's quit disables the add-ons before Python's exit
atexit.register(close_all)


def mark_dirty(data_names) -> None:
    """The Grease Pencil data named changed (a depsgraph update): look again next tick."""
    names = set(data_names)
    for ctl in _CONTROLLERS.values():
        if ctl.data_name in names:
            ctl.dirty = True
            ctl.previews_as_written.clear()


def mark_all_stale() -> None:
    """After undo or redo: every record re-reads its drawing and its saved suggestion."""
    for ctl in _CONTROLLERS.values():
        ctl.dirty = True
        ctl.previews_as_written.clear()
        ctl.panel_shows = None         # the step undone to may hold other panel values
        ctl._layer_names = {}          # undo gives every layer a new address
        ctl._present = None
        for record in ctl.records.values():
            record.stale = True


# ---- main-thread state ---------------------------------------------------------------------

@dataclass
class Pending:
    """A suggestion shown in a record's preview.

    Attributes
    ----------
    id : str
    suggestion : Suggestion (read only: shared with the worker)
    exemplar_sigs : (E,) int64, the exemplar strokes' signatures
    written_sigs : (M,) int64, signatures of the preview strokes as written
    exemplar_world, outline_world : (K, 3) float arrays, line segments for the overlay
    written_offsets, written_positions : (M + 1,) int and (P, 3) float32 arrays, the
        preview's strokes as written (None if unknown): while the preview still holds
        them, its signatures are ``written_sigs`` without hashing them again
    written_buffer : StrokeBuffer or None, every attribute of the preview's strokes as
        written; kept while this is the record's newest suggestion, so an accept of an
        untouched preview need not read it back
    """

    id: str
    suggestion: object
    exemplar_sigs: np.ndarray
    written_sigs: np.ndarray
    exemplar_world: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    outline_world: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    written_offsets: np.ndarray | None = None
    written_positions: np.ndarray | None = None
    written_buffer: object | None = None
    saved: object | None = None        # its SavedSuggestion, as written to the file
    # the history's signatures when it was shown (the record's array, never changed in
    # place): strokes an undo brings back that were there then ask for nothing
    history_sigs: np.ndarray | None = None

    def signatures_of(self, buf) -> np.ndarray:
        """(S,) signatures of ``buf``, the preview's strokes as read now."""
        if (self.written_positions is not None and len(self.written_sigs) == buf.count
                and np.array_equal(buf.offsets, self.written_offsets)
                and np.array_equal(buf.positions(), self.written_positions)):
            return self.written_sigs
        return gpa.stroke_signatures(buf)


class Record:
    """What the controller knows of one layer's drawing at one keyframe (main thread).

    ``sigs``/``auto`` follow the session's history order (the order strokes were first
    seen); ``drawing_sigs``, ``offsets`` and ``positions`` are a snapshot of the drawing in
    its own order, for cheap change checks.
    """

    def __init__(self, layer: str, frame: int):
        self.layer = layer
        self.frame = frame
        self.sigs = np.zeros(0, np.int64)
        self.auto = np.zeros(0, bool)
        self.drawing_sigs = np.zeros(0, np.int64)
        self.offsets = np.zeros(1, np.int64)
        self.positions = np.zeros((0, 3), np.float32)
        self.pointer = 0
        self.plane_y = 0.0
        self.generation = 0
        self.pending: Pending | None = None
        self.recent: OrderedDict[str, Pending] = OrderedDict()
        self.shown: tuple | None = None
        # the suggestion a change of the filling values emptied ("leaves nothing"), whose
        # next change fills again from it
        self.emptied_from: str | None = None
        self.stale = False
        self.message = ""
        self.withdrawn = False
        self.ref_key = None
        self.layer_transform = np.eye(4)  # the layer's own, when its strokes were read
        self.looks = 0                    # the watcher's looks at it (the first: history)
        # reading its strokes failed (a bug, said in the status): the drawing as it was
        # then is not read again, and the next change to it reads every stroke afresh
        self.broken = False
        self.retry = False                # ...unless an action the artist asks for retries
        self.restored = False             # its last look read it back after undo or reload
        self.refused = ""                 # a change of it refused (Controller.refuse)
        self.refused_seen = False
        self.last_look = 0                # the controller's look count at its latest
        self.attr_types: dict = {}

    @property
    def key(self) -> tuple[str, int]:
        return (self.layer, self.frame)

    @property
    def count(self) -> int:
        return len(self.drawing_sigs)

    def remember(self, pending: Pending) -> None:
        for older in self.recent.values():      # only the newest keeps its strokes' buffer
            older.written_buffer = None
        self.recent[pending.id] = pending
        self.recent.move_to_end(pending.id)
        while len(self.recent) > RECENT_SUGGESTIONS:
            self.recent.popitem(last=False)


@dataclass
class RefSlot:
    future: Future
    nbytes: int


@dataclass
class Job:
    key: tuple | None
    generation: int
    what: str
    started: float
    future: Future
    token: object | None
    apply: object | None            # main-thread callback(obj, result)


# ---- the controller -------------------------------------------------------------------------

class Controller:
    """The watcher's logic for one Grease Pencil object (tests drive it directly).

    Every method takes the object (and where it matters the layer and frame) from its
    caller: the controller never reads ``bpy.context``.
    """

    def __init__(self, obj_name: str):
        self.obj_name = obj_name
        self.obj_uid: int | None = None      # the object's session_uid (names change)
        self._layer_count = -1                # at the last preview upkeep
        # the drawing layers' names by layer (its address, which a rename keeps), at the
        # last preview upkeep: how a renamed layer is told from a deleted one
        self._layer_names: dict[int, str] = {}
        self._looks = 0                        # records looked at, all told
        # (layer address, keyframe) of every drawing there when the watcher first looked
        # (again after undo or reload): their strokes are the history, any other's are new
        self._present: set[tuple[int, int]] | None = None
        self.data_name = ""
        self.records: dict[tuple[str, int], Record] = {}
        self.worker_sessions: dict[tuple[str, int], WorkerSession] = {}   # worker only
        self._worker = DaemonWorker("autostroke-worker")
        self.jobs: list[Job] = []
        self._deferred: list[tuple] = []     # (placeholder future, token, fn), in order
        self.dirty = True
        # keys of records whose preview holds its pending suggestion's strokes exactly as
        # written: no geometry update of the data came since but the write's own
        self.previews_as_written: set[tuple[str, int]] = set()
        # (record key, suggestion id) whose filling values the panel was last given
        self.panel_shows: tuple | None = None
        self.sight = None
        self._image_key = None
        self._refs: OrderedDict[tuple, RefSlot] = OrderedDict()
        self._refs_lock = threading.Lock()
        self._map_key = None
        self._map: ReferenceMap | None = None
        self.last_error = ""
        self.status = ""
        self.reference_colour: tuple | None = None

    # ---- reference ----------------------------------------------------------------------
    def reference_map(self, ref_obj) -> ReferenceMap:
        """The pixel mapping of the reference object, rebuilt only when it moved."""
        key = map_key(ref_obj)
        if key != self._map_key:
            try:
                self._map = ReferenceMap.from_object(ref_obj)
            except UnusableReference as exc:
                raise ControllerError(str(exc)) from exc
            if self._map_key is not None and key[0] == self._map_key[0]:
                self.reset_records()            # the reference moved: pixels changed
            self._map_key = key
        return self._map

    def _ensure_reference(self, ref_obj, frame: int, restart: bool = False) -> tuple:
        """The key of the reference image shown at ``frame``, loaded and analysed on the
        worker when it is new (or, with ``restart``, when its analysis was cancelled).

        A still image has one key; an image sequence or a movie one per frame of it.
        Analysed frames are kept while they fit :data:`REFERENCE_BUDGET`.
        """
        image = image_of(ref_obj)
        if image is None:
            raise ControllerError(f"{ref_obj.name!r} shows no image; set an image empty or "
                                  "image plane as the reference.")
        try:
            size = image_size(image)
        except UnusableReference as exc:
            raise ControllerError(str(exc)) from exc
        # the file's absolute path, not the path as written: saving the .blend makes it
        # relative ("//plate.png"), and that is the same image, not a new one to analyse
        image_key = (image.name, bpy_abspath(image) if image.filepath else "", image.source,
                     size)
        if image_key != self._image_key:
            self.reset_records()
            self._refs.clear()
            self._image_key = image_key
        try:
            source, what, key = self._frame_source(ref_obj, image, frame)
        except UnusableReference as exc:              # a sequence's file name, say
            raise ControllerError(str(exc)) from exc
        slot = self._refs.get(key)
        if slot is not None:
            self._refs.move_to_end(key)
            fut = slot.future
            exc = fut.exception() if fut.done() else None
            if not (isinstance(exc, Cancelled) and restart):
                if isinstance(exc, ValueError):
                    raise ControllerError(str(exc))
                return key
        token = CancelToken()

        def load():
            ref = source()
            for feature in ref.ANALYSED:
                check_cancelled()
                getattr(ref, feature)
            self.reference_colour = tuple(float(c) for c in ref.mean_rgb)
            return ref

        w, h = size
        fut = self._submit(None, 0, what, load, token=token, apply=self._reference_loaded)
        with self._refs_lock:
            self._refs[key] = RefSlot(fut, int(w) * int(h) * REFERENCE_BYTES_PER_PIXEL)
            self._evict(keep=key)
        return key

    def _frame_source(self, ref_obj, image, frame: int):
        """(loader, status text, key) for the image the reference shows at ``frame``."""
        w, h = image_size(image)
        if image.source in ("SEQUENCE", "MOVIE"):
            number = sequence_frame(frame, *frame_settings(ref_obj, image))
            base = Path(bpy_abspath(image))
            what = f"Analysing reference frame {number} ({w} x {h})"
            if image.source == "SEQUENCE":
                path = frame_path(base, number)
                if not path.is_file():
                    raise ControllerError(f"The reference sequence has no file {path.name!r} "
                                          f"for frame {frame}; check its frame settings.")
                return (lambda: Reference.from_array(read_fitted(path),
                                                     out_of_range="clip")), what, (str(path),)
            return (lambda: _movie_frame(base, number)), what, (str(base), number)
        path = image_file(image)
        what = f"Analysing the reference ({w} x {h})"
        if path is not None:
            # an EXR or HDR file may hold values above 1: clipped to the display range, as
            # Blender's own float pixels are below
            return (lambda: Reference.from_array(read_fitted(path), out_of_range="clip")), \
                what, (str(path),)
        try:
            pixels = image_pixels(image)
        except UnusableReference as exc:
            raise ControllerError(str(exc)) from exc
        # Blender's float images may hold HDR values above 1: clip them to the display range
        return (lambda: Reference.from_array(fitted(pixels), out_of_range="clip")), what, \
            (image.name,)

    def _evict(self, keep) -> None:
        """Drop the least recently used analysed frames beyond the budget (never ``keep``);
        the sessions holding one let it go and fetch it again when they need it."""
        total = sum(slot.nbytes for slot in self._refs.values())
        for key in list(self._refs):
            if total <= REFERENCE_BUDGET or key == keep:
                continue
            total -= self._refs.pop(key).nbytes
            self._submit(None, 0, "", lambda k=key: [
                session.release(k) for session in list(self.worker_sessions.values())])

    def _reference_loaded(self, obj, ref) -> None:
        self.status = ""

    def _reference(self, key):
        """The Reference of ``key`` (on the worker; loading was queued before)."""
        with self._refs_lock:
            slot = self._refs.get(key)
        if slot is None:
            raise ControllerError("That reference frame was let go to save memory; draw "
                                  "again to analyse it.")
        try:
            return slot.future.result()
        except Cancelled:
            raise ControllerError("The reference analysis was cancelled; draw again to "
                                  "restart it.") from None

    # ---- records ---------------------------------------------------------------------------
    def reset_records(self) -> None:
        """Forget every record (their strokes are read again from the drawings)."""
        for job in self.jobs:
            if job.token is not None and job.key is not None:
                job.token.cancel()
        self.records.clear()
        self.previews_as_written.clear()
        keys = list(self.worker_sessions)
        self._submit(None, 0, "", lambda: [self.worker_sessions.pop(k, None) for k in keys])

    def where(self, obj, frame: int, layer=None):
        """(layer, keyframe) the artist is drawing on at ``frame``: the active layer."""
        layer = layer if layer is not None else obj.data.layers.active
        if layer is None or is_helper_layer(layer.name):
            raise ControllerError("Make a drawing layer active (not a preview or view "
                                  "layer).")
        kf = gpa.keyframe_at(layer, frame)
        return layer, kf

    def placement(self, obj, layer, record: Record, ref_obj) -> Placement:
        return Placement(self.reference_map(ref_obj), layer_to_world(obj, layer),
                         record.plane_y, self.sight)

    def sync(self, obj, layer, kf, ref_obj) -> tuple[Record, list[int], np.ndarray]:
        """Bring the record of ``layer`` at keyframe ``kf`` in step with its drawing.

        Returns the record, the drawing indices of strokes that appeared, and their kinds.
        Reads only a stroke count when nothing changed since the last look.
        """
        self.data_name = obj.data.name
        ref_key = self._ensure_reference(ref_obj, kf.frame_number)
        key = (layer.name, kf.frame_number)
        record = self.records.get(key)
        if record is not None and record.ref_key != ref_key:
            self._drop_record(key)                # the image shown there changed
            record = None
        l2w = layer_to_world(obj, layer)
        det = float(np.linalg.det(l2w[:3, :3]))
        if not (np.isfinite(det) and abs(det) > 1e-12):
            # strokes flattened to a line or a point cannot be placed on the reference
            raise ControllerError(f"The object {obj.name!r} or its layer {layer.name!r} has "
                                  "zero scale on an axis; give it a size to draw over the "
                                  "reference.")
        placed = layer_transform(layer)
        if record is not None and not np.array_equal(record.layer_transform, placed):
            # the artist moved the layer: its strokes lie over other pixels now, so the
            # history is read again and the suggestion (its region is where the strokes
            # were) is withdrawn.  The object's own transform is not compared: animated,
            # it changes on every frame, and re-reading a layer per frame cost 20-25 ms
            # of the main thread at 50,000 strokes and dropped results being computed
            self._clear_preview(obj, record)
            self._drop_record(key)
            record = None
            withdrawn = True
        else:
            withdrawn = False
        drawing = kf.drawing
        seen = 0
        if record is not None and record.broken:
            if not record.retry and self._unchanged(record, drawing):
                self.dirty = False
                return record, [], np.zeros(0, np.int32)
            self._drop_record(key)
            record, seen = None, record.looks   # not a first look: the new stroke asks
            self.last_error = ""
        if record is None:
            record = self.records[key] = Record(layer.name, kf.frame_number)
            record.looks = seen
            record.ref_key = ref_key
            record.layer_transform = placed
            record.stale = True
            if withdrawn:
                record.message = ("The layer moved over the reference; its suggestion was "
                                  "withdrawn. Draw on, or Suggest, for what it lies over now.")
            self._keep_within_budget(key)
        record.looks += 1
        self._looks += 1
        record.last_look = self._looks
        count = gpa.stroke_count(drawing)
        pointer = drawing.as_pointer()
        if not (self.dirty or record.stale) and count == record.count \
                and pointer == record.pointer:
            return record, [], np.zeros(0, np.int32)
        offsets = gpa.read_offsets(drawing)
        positions = gpa.read_positions(drawing)
        old = record.count
        # the snapshot's strokes unchanged at the front, new ones after them: only those are
        # read.  A content test, so it holds after undo or redo too (a redone accept brings
        # its ~50,000 strokes back after the artist's: hashing the whole layer again cost
        # the first tick ~50 ms more at 100,000)
        if (count >= old and np.array_equal(offsets[:old + 1], record.offsets)
                and np.array_equal(positions[:len(record.positions)], record.positions)):
            base = int(offsets[old])
            tail = gpa.signatures(positions[base:], offsets[old:] - base)
            drawing_sigs = np.concatenate([record.drawing_sigs, tail])
            fresh = np.arange(old, count)
            gone = np.zeros(0, np.int64)
        else:
            drawing_sigs = gpa.signatures(positions, offsets)
            gone = np.flatnonzero(~np.isin(record.sigs, drawing_sigs))
            fresh = np.flatnonzero(~np.isin(drawing_sigs, record.sigs))
        record.offsets, record.positions = offsets, positions
        record.drawing_sigs, record.pointer = drawing_sigs, pointer
        placement = self.placement(obj, layer, record, ref_obj)
        if len(gone):
            self._forget(record, gone)
        kinds = np.zeros(0, np.int32)
        if len(fresh):
            first = int(fresh[0])
            if len(fresh) == count:                       # a first look: every stroke
                buf = gpa.read_drawing(drawing)
            elif len(fresh) == count - first:             # drawn at the end, as usual
                buf = gpa.read_tail(drawing, first, offsets)
            else:
                buf = gpa.read_drawing(drawing).take(fresh)
            kinds = buf.curve[gpa.KIND_ATTRIBUTE][1].astype(np.int32) \
                if gpa.KIND_ATTRIBUTE in buf.curve else np.zeros(buf.count, np.int32)
            record.attr_types.update(attribute_types(buf))
            manual = kinds == gpa.KIND_MANUAL
            if manual.any():
                # suggestions sit on the plane the artist draws on (layer-local y)
                pos = buf.positions()
                sizes = buf.sizes
                record.plane_y = float(np.median(pos[np.repeat(manual, sizes), 1]))
                placement.plane_y = record.plane_y
            self._remember_strokes(record, buf, drawing_sigs[fresh],
                                   kinds != gpa.KIND_MANUAL, placement)
        if record.stale:
            record.stale = False
            self._restore_saved(obj, layer, record, placement)
            # after undo, redo or reload the preview holds the step's suggestion (or none):
            # strokes the step took away withdraw nothing, and strokes it brought back ask
            # for nothing (an undone stroke brought a new suggestion from the strokes left
            # where the step had none; an undone erase replaced the suggestion the undo
            # brought back with a fresh one)
            record.withdrawn = False
            record.restored = True
        self.dirty = False
        return record, fresh, kinds

    def retry_broken(self, layer, kf) -> None:
        """An action the artist asks for reads a drawing whose reading failed again (the
        watcher's ticks do not: it failed the same way every time)."""
        record = self.records.get((layer.name, kf.frame_number))
        if record is not None and record.broken:
            record.retry = True

    def _unchanged(self, record: Record, drawing) -> bool:
        """Whether ``drawing`` holds what ``record`` last read of it."""
        if gpa.stroke_count(drawing) != record.count or drawing.as_pointer() != record.pointer:
            return False
        if not self.dirty:
            return True
        return (np.array_equal(gpa.read_offsets(drawing), record.offsets)
                and np.array_equal(gpa.read_positions(drawing), record.positions))

    def _remember_strokes(self, record: Record, buf, sigs, auto, placement) -> None:
        record.sigs = np.concatenate([record.sigs, np.asarray(sigs, np.int64)])
        record.auto = np.concatenate([record.auto, np.asarray(auto, bool)])
        key, ref_key = record.key, record.ref_key

        def add():
            session = self._session(key, ref_key)
            session.add(core_strokes(buf, placement.pixels(buf.positions())), sigs, auto)

        self._submit(key, None, "", add)

    def _forget(self, record: Record, gone: np.ndarray) -> None:
        gone_sigs = record.sigs[gone]
        keep = np.ones(len(record.sigs), bool)
        keep[gone] = False
        record.sigs, record.auto = record.sigs[keep], record.auto[keep]
        key = record.key
        indices = gone.tolist()
        self._submit(key, None, "", lambda: self.worker_sessions[key].remove(indices)
                     if key in self.worker_sessions else None)
        if record.pending is not None and np.isin(record.pending.exemplar_sigs,
                                                  gone_sigs).any():
            record.withdrawn = True

    # ---- the watch loop -------------------------------------------------------------------
    def tick(self, obj, frame: int, ref_obj, *, wait: bool = False, auto_colour=False) -> str:
        """One look at the drawing the artist is on; returns a short status.

        New strokes of the artist's ask for a suggestion (on the worker); finished results
        are written.  With ``wait``, everything queued finishes first.  Never raises for
        the artist's data: problems become the returned sentence (ControllerError is
        raised only for a missing object or reference, which the caller reports).
        """
        with self._worker.held():            # the worker starts once the tick is done
            record = self._tick(obj, frame, ref_obj, auto_colour=auto_colour)
        if wait:
            self.drain(obj)
        return self.describe(record, obj) if isinstance(record, Record) else record

    def _tick(self, obj, frame: int, ref_obj, *, auto_colour):
        self.poll(obj)
        self._note_present(obj)
        self.upkeep_if_changed(obj)
        layer, kf = self.where(obj, frame)
        refuse_kind_view(obj, layer, "to draw and see suggestions")
        if layer.lock or layer.hide:
            raise ControllerError(f"The layer {layer.name!r} is locked or hidden; unlock "
                                  "and show it to draw on it.")
        if kf is None:
            return "No drawing on this frame yet: draw to start one."
        record, fresh, kinds = self.sync(obj, layer, kf, ref_obj)
        self.sync_preview_keyframes(obj, layer)
        withdrawn = record.withdrawn
        if withdrawn:
            record.withdrawn = False
            self._clear_preview(obj, record)
        restored, record.restored = record.restored, False
        manual = kinds == gpa.KIND_MANUAL
        new_manual = bool(np.any(manual))
        if new_manual and restored and record.looks > 1 and record.pending is not None:
            # strokes an undo brought back that were there when the suggestion it brought
            # back was shown ask for nothing (an undone erase); others do (a redone
            # stroke, whose step was recorded before its suggestion was written)
            known = record.pending.history_sigs
            if known is None:
                known = record.pending.exemplar_sigs
            new_manual = not np.isin(record.drawing_sigs[fresh[manual]], known).all()
        # strokes already there when the watcher first looks are the history; a layer or
        # keyframe it saw empty, or that came after (a paste keys it), gets its strokes
        # drawn since, however many at once
        first_look = (record.looks == 1 and len(record.sigs) == len(fresh) and not withdrawn
                      and (layer.as_pointer(), kf.frame_number) in self._present)
        if (new_manual and not first_look) or withdrawn:
            self.request_suggestion(obj, layer, record, ref_obj, auto_colour=auto_colour)
        elif new_manual and record.pending is None and not record.message:
            # strokes already there when watching starts are the history, as in the modal:
            # a script calling the step once after drawing them all would see nothing
            record.message = (f"Watching: the {len(fresh)} strokes already here are the "
                              "history; the next stroke drawn asks for a suggestion "
                              "(Suggest looks at these now).")
        return record

    def describe(self, record: Record | None, obj=None) -> str:
        """The status line; with ``obj``, a suggestion partly or wholly erased by hand is
        counted as its preview holds it now."""
        busy = self.busy_line()
        if busy:
            return busy
        if record is not None and record.refused and self.last_error in ("", record.refused):
            record.refused_seen = True
            return record.refused
        # another record's refusal is said on that record only
        if self.last_error and not any(other.refused == self.last_error and other is not record
                                       for other in self.records.values()):
            return self.last_error
        if record is None:
            return ""
        if record.pending is not None:
            sug = record.pending.suggestion
            drawing = self.preview_drawing(obj, record) if obj is not None else None
            shown = len(sug) if drawing is None else gpa.stroke_count(drawing)
            if shown == 0 and len(sug):
                return "The suggested strokes were erased; draw on, or Suggest, for more."
            if shown != len(sug):
                return f"{n_strokes(shown)} suggested (of {len(sug):,} before erasing)"
            if sug.limited_from is not None:
                return (f"{n_strokes(len(sug))} suggested nearest your strokes "
                        f"(of ~{sug.limited_from:,.0f})")
            return f"{n_strokes(len(sug))} suggested"
        return record.message

    def request_suggestion(self, obj, layer, record: Record, ref_obj, *,
                           auto_colour=False) -> None:
        """Ask the worker for a suggestion from the record's history (newest wins)."""
        self._ensure_reference(ref_obj, record.frame, restart=True)
        placement = self.placement(obj, layer, record, ref_obj)
        key, ref_key = record.key, record.ref_key

        def job():
            session = self._session(key, ref_key)
            session.ac.auto_colour = bool(auto_colour)
            session.ac.suggestion = None
            manual = session.ac.manual_indices
            if manual and not session.ac._on_image(session.ac.history[manual[-1]]):
                raise ControllerError("The last stroke is off the reference image; draw "
                                      "over the image to get suggestions.")
            sug = session.ac.suggest()
            if sug is None or not sug.strokes:
                return self._empty_result("No repetition found yet: draw two or more "
                                          "similar strokes.")
            return self._result(session, sug, placement, record)

        self._submit_for(record, "Suggesting", job)

    def edit(self, obj, layer, record: Record, ref_obj, change, what: str, *,
             wait: bool = False, auto_colour=None, need_pending: bool = True,
             base: str | None = None) -> None:
        """Apply ``change(ac) -> Suggestion`` to the record's pending suggestion (worker),
        or to the suggestion ``base`` (an id) when none is pending."""
        if need_pending and record.pending is None and base is None:
            raise ControllerError("There is no suggestion to edit; draw a few similar "
                                  "strokes first.")
        sid = record.pending.id if record.pending is not None else base
        placement = self.placement(obj, layer, record, ref_obj)
        key, ref_key = record.key, record.ref_key

        def job():
            session = self._session(key, ref_key)
            if auto_colour is not None:
                session.ac.auto_colour = bool(auto_colour)
            session.ac.suggestion = session.base(sid) if sid is not None else None
            try:
                sug = change(session)
            except Cancelled:
                raise
            except ValueError as exc:
                raise ControllerError(str(exc)) from exc
            if sug is None or not sug.strokes:
                return self._empty_result("That leaves nothing to suggest.", emptied=sid)
            return self._result(session, sug, placement, record)

        self._submit_for(record, what, job)
        if wait:
            self.drain(obj)

    def _session(self, key, ref_key) -> WorkerSession:
        session = self.worker_sessions.get(key)
        if session is None:
            session = self.worker_sessions[key] = WorkerSession(self._reference, ref_key)
        return session

    def _keep_within_budget(self, current) -> None:
        """Drop the records looked at longest ago, ``current`` and busy ones aside, while
        their sessions' suggestions hold more than :data:`SESSION_BUDGET`."""
        sessions = self.worker_sessions        # the worker's; its counts read as they are
        sizes = {key: getattr(sessions.get(key), "mask_bytes", 0) for key in self.records}
        total = sum(sizes.values())
        if total <= SESSION_BUDGET:
            return
        busy = {job.key for job in self.jobs if not job.future.done()}
        for key in sorted(self.records, key=lambda k: self.records[k].last_look):
            if total <= SESSION_BUDGET:
                break
            if key == current or key in busy or not sizes[key]:
                continue
            self._drop_record(key)
            total -= sizes[key]

    def _drop_record(self, key) -> None:
        """Forget one record; its drawing is read again on the next look."""
        self.records.pop(key, None)
        self.previews_as_written.discard(key)
        self._submit(None, 0, "", lambda: self.worker_sessions.pop(key, None))

    def _empty_result(self, note: str, emptied: str | None = None) -> SuggestionResult:
        return SuggestionResult(None, None, np.zeros(0, np.int64), None, None,
                                np.zeros((0, 3)), np.zeros((0, 3)), note, emptied=emptied)

    def _result(self, session: WorkerSession, sug, placement: Placement,
                record: Record) -> SuggestionResult:
        """Everything the main thread needs to show ``sug``, computed on the worker."""
        sigs = session.exemplar_sigs(sug)
        sid = session.register(sug, sigs)
        pix = np.concatenate([s.points for s in sug.strokes])
        templates = [session.ac.history[i] for i in sug.exemplar] \
            if sug.sources is not None else None
        buf = stroke_buffer(sug.strokes, placement.local(pix), gpa.KIND_SUGGESTION,
                            record.attr_types, templates=templates, sources=sug.sources)
        buf.curve[gpa.INDEX_ATTRIBUTE] = ("INT", np.arange(buf.count, dtype=np.int32))
        orientation = sug.orientation if np.ndim(sug.orientation) == 0 else None
        saved = saved_state.SavedSuggestion(
            record.layer, record.frame, sid, sigs.tolist(),
            (sug.params.spacing, sug.params.lightness_coeff, sug.params.gradient_coeff,
             sug.params.follow_flow),
            None if orientation is None else float(orientation),
            saved_state.encode_mask(sug.region),
            saved_state.encode_mask(sug.inferred_region if sug.inferred_region is not None
                                    else sug.region), tuple(sug.region.shape),
            int(np.count_nonzero(sug.region)), list(sug.notes), sug.limited_from,
            sources=[] if sug.sources is None else np.asarray(sug.sources, np.int32),
            orientation_map="" if orientation is not None or np.ndim(sug.orientation) != 2
            else saved_state.encode_field(sug.orientation),
            image=saved_state.image_identity(record.ref_key))
        return SuggestionResult(sid, sug, sigs, buf, saved,
                                segments([placement.world(session.ac.history[i].points)
                                           for i in sug.exemplar]),
                                segments([placement.world(c) for c in contours(
                                    sug.inferred_region if sug.inferred_region is not None
                                    else sug.region)], closed=True),
                                # hashed here, not in the tick that writes the preview
                                written_sigs=gpa.signatures(buf.positions(), buf.offsets))

    def _submit_for(self, record: Record, what: str, job) -> None:
        record.generation += 1
        for old in self.jobs:
            if old.key == record.key and old.token is not None:
                old.token.cancel()             # the newest request wins
        self._submit(record.key, record.generation, what, job,
                     token=CancelToken(), apply=self._apply_suggestion)

    def _submit(self, key, generation, what, fn, *, token=None, apply=None,
                defer: bool = False) -> Future:
        """Queue ``fn`` on the worker.  A ``defer``red call waits until the next look
        (:meth:`poll`) or the next call queued, so it never competes with what the main
        thread does before then; calls still run in the order queued."""
        if defer:
            fut: Future = Future()
            self._deferred.append((fut, token, fn))
        else:
            self._release_deferred()
            fut = self._worker.submit_cancellable(token, fn)
        self.jobs.append(Job(key, generation, what, time.perf_counter(), fut, token, apply))
        return fut

    def _release_deferred(self) -> None:
        deferred, self._deferred = self._deferred, []
        for fut, token, fn in deferred:
            queued = self._worker.submit_cancellable(token, fn)
            for job in self.jobs:
                if job.future is fut:
                    job.future = queued

    def refuse(self, message: str, key) -> None:
        """A change of the record ``key`` refused (a slider's value, an edit): the status
        says so on that record, once the artist is on it, until they move on
        (:meth:`moved_to`) or its next result lands."""
        self.last_error = message             # what the action that made it raises
        record = self.records.get(key)
        if record is not None:
            record.refused, record.refused_seen = message, False

    def moved_to(self, key) -> None:
        """The artist is on the record ``key`` (or on none): refusals said on other
        records are done with."""
        for other in self.records.values():
            if other.refused and other.refused_seen and other.key != key:
                if self.last_error == other.refused:
                    self.last_error = ""
                other.refused = ""

    # ---- results ---------------------------------------------------------------------------
    def poll(self, obj) -> None:
        """Write the results that finished (main thread); drop the superseded ones."""
        self._release_deferred()
        done = [j for j in self.jobs if j.future.done()]
        if not done:
            return
        self.jobs = [j for j in self.jobs if not j.future.done()]
        for job in done:
            self._finish(obj, job)

    def _finish(self, obj, job: Job) -> None:
        try:
            result = job.future.result()
        except Cancelled:
            if job.apply is not None and (job.key is None or self._current(job)):
                self.status = "Cancelled."
            return
        except Exception as exc:
            if not isinstance(exc, ValueError):   # a bug: say so, print the details
                traceback.print_exception(exc)
                message = (f"Autostroke could not finish ({type(exc).__name__}: {exc}); "
                           "the details are in the system console.")
            else:                                 # ControllerError and core's sentences
                message = str(exc)
            if job.apply is None and job.key is not None:
                # this drawing's history is no longer known: read it again next tick; after
                # a bug, only once the drawing changes (read again on every tick, a failure
                # that repeats failed ten times a second, each printing its traceback)
                record = self.records.get(job.key)
                if record is None or isinstance(exc, ValueError):
                    self._drop_record(job.key)
                else:
                    record.broken = True
                    record.message = message
                    self._cancel_record(record)
                    key = job.key
                    self._submit(None, 0, "", lambda: self.worker_sessions.pop(key, None))
                self.last_error = message
            elif job.key is None or self._current(job):
                self.last_error = message
                record = self.records.get(job.key) if job.key else None
                if record is not None:
                    record.message = message
                    # a refused change: the panel shows the suggestion still shown again,
                    # and the status says why there only
                    self.panel_shows = None
                    if isinstance(exc, ValueError):
                        self.refuse(message, job.key)
            return
        if job.apply is None:
            return
        if job.key is not None and not self._current(job):
            return                                # superseded by a newer request
        record = self.records.get(job.key) if job.key is not None else None
        if record is not None and record.broken:
            return        # made from a history whose reading failed: the failure stands
        self.last_error = ""
        job.apply(obj, result) if job.key is None else job.apply(obj, job.key, result)

    def _current(self, job: Job) -> bool:
        record = self.records.get(job.key)
        return record is not None and record.generation == job.generation

    def drain(self, obj, timeout: float = 600.0) -> None:
        """Wait for everything queued, then write the results (scripts and tests)."""
        deadline = time.perf_counter() + timeout
        self._release_deferred()
        for job in list(self.jobs):
            left = deadline - time.perf_counter()
            try:
                job.future.exception(timeout=max(left, 0.0))
            except TimeoutError:
                raise ControllerError("Autostroke is still computing; wait or press Esc "
                                      "to cancel.") from None
        self.poll(obj)

    def results_ready(self) -> bool:
        """A finished job waits to be written (the next :meth:`poll` may write a drawing)
        and nothing runs on the worker (calls deferred to the next look start after it)."""
        waiting = {id(fut) for fut, _, _ in self._deferred}
        done = [j.future.done() for j in self.jobs]
        return any(d and j.apply is not None for d, j in zip(done, self.jobs)) and all(
            d or id(j.future) in waiting for d, j in zip(done, self.jobs))

    def busy(self) -> bool:
        return any(j.what and not j.future.done() for j in self.jobs)

    def busy_line(self) -> str:
        """What is being computed and for how long, for the status bar ('' when idle)."""
        for job in self.jobs:
            if job.what and not job.future.done():
                return f"{job.what}… {time.perf_counter() - job.started:.1f} s"
        return ""

    def cancel(self) -> bool:
        """Cancel what is computing (the watcher keeps running). True if anything was."""
        any_busy = False
        for job in self.jobs:
            if job.token is not None and not job.future.done():
                job.token.cancel()
                any_busy = True
        return any_busy

    def _apply_suggestion(self, obj, key, result: SuggestionResult) -> None:
        record = self.records.get(key)
        layer = obj.data.layers.get(key[0])
        if record is None or layer is None:
            return
        record.refused = ""
        if result.suggestion is None:
            self._clear_preview(obj, record)
            record.message = result.note
            record.emptied_from = result.emptied
            return
        if not np.isin(result.exemplar_sigs, record.sigs).all():
            return                                # an exemplar stroke was erased meanwhile
        written = result.written_sigs if result.written_sigs is not None else \
            gpa.signatures(result.buffer.positions(), result.buffer.offsets)
        pending = Pending(result.sid, result.suggestion, result.exemplar_sigs, written,
                          result.exemplar_world, result.outline_world,
                          result.buffer.offsets, result.buffer.positions(), result.buffer,
                          saved=result.saved)
        pending.history_sigs = record.sigs
        self._write_preview(obj, layer, record, result.buffer)
        saved_state.write_saved(obj.data, result.saved)
        record.pending = pending
        record.emptied_from = None
        record.remember(pending)
        record.message = ""
        self._keep_within_budget(key)        # regenerations grow a keyframe's share too

    # ---- the preview -------------------------------------------------------------------------
    def preview_layer(self, obj, layer, create: bool = True):
        """The preview layer of ``layer``: un-drawable (never active), selectable,
        semi-transparent, tinted, unlit, on top."""
        gp = obj.data
        name = preview_layer_name(layer.name)
        preview = gp.layers.get(name)
        if preview is None and create:
            from . import preferences

            active = gp.layers.active
            preview = gp.layers.new(name, set_active=False)
            preview.opacity = 0.5
            preview.tint_color = preferences.preview_colour(self)
            preview.tint_factor = 0.85
            preview.use_lights = False
            if active is not None:
                gp.layers.active = active
        return preview

    def restoring(self, record: Record) -> bool:
        """The record's suggestion is being read back from the file (worker), or was and
        is still to be written (the next :meth:`poll`)."""
        return any(j.key == record.key and j.what == "Reading the saved suggestion"
                   for j in self.jobs)

    def _note_present(self, obj) -> None:
        if self._present is None:
            self._present = {(layer.as_pointer(), f.frame_number) for layer in obj.data.layers
                             if not is_helper_layer(layer.name) for f in layer.frames}

    def upkeep_if_changed(self, obj) -> None:
        """:meth:`upkeep_previews` after a Grease Pencil update or a change in the layer
        count only: a layer hidden, moved, renamed or deleted, a keyframe removed, each is
        a geometry update of the data.  Not otherwise: an idle tick must stay cheap, and
        walking the layers' frames before an accept made Blender's next read of the
        drawing 50 ms slower (foreach_get 6 -> 56 ms at 100,000 strokes)."""
        # a few layers' names and addresses, on every look: a rename is followed even before
        # Blender reports it (a script renaming the layer and carrying on at once)
        self._follow_layer_renames(obj)
        if self.dirty or len(obj.data.layers) != self._layer_count:
            self.upkeep_previews(obj)
            self._layer_count = len(obj.data.layers)

    def upkeep_previews(self, obj) -> None:
        """Keep every preview layer with its drawing layer: hidden and moved with it,
        gone with it (deleted or renamed), and its keyframes with the layer's, so a
        suggestion never outlives the keyframe it was made for nor shows over another
        keyframe's drawing."""
        layers = obj.data.layers
        previews = [p for p in layers if p.name.startswith(PREVIEW_PREFIX)]
        for preview in previews:
            name = preview.name[len(PREVIEW_PREFIX):]
            source = layers.get(name)
            if source is None:
                renamed = self._renamed_source(obj, name)
                if renamed is not None:
                    self._renamed(obj, name, renamed.name)
                    source, name = renamed, renamed.name
            if source is None:
                for key in [k for k in self.records if k[0] == name]:
                    self._cancel_record(self.records[key])
                    self._drop_record(key)
                for f in preview.frames:
                    saved_state.remove_saved(obj.data, name, f.frame_number)
                layers.remove(preview)
                continue
            if preview.hide != source.hide:
                preview.hide = source.hide
            for attr in ("translation", "rotation", "scale"):
                if tuple(getattr(preview, attr)) != tuple(getattr(source, attr)):
                    setattr(preview, attr, getattr(source, attr))
            keyframes = {f.frame_number for f in source.frames}
            for number in [f.frame_number for f in preview.frames
                           if f.frame_number not in keyframes]:
                record = self.records.get((name, number))
                if record is not None:
                    self._cancel_record(record)
                    self._drop_record(record.key)
                saved_state.remove_saved(obj.data, name, number)
                preview.frames.remove(number)
            self.sync_preview_keyframes(obj, source)
        for record in self.records.values():
            # the artist deleted a preview layer: its suggestions are gone, not pending
            if record.pending is not None and \
                    layers.get(preview_layer_name(record.layer)) is None:
                self._cancel_record(record)
                record.pending = None
                record.message = ""
                saved_state.remove_saved(obj.data, record.layer, record.frame)

    def _follow_layer_renames(self, obj) -> None:
        """A drawing layer the artist renamed takes its preview layer and its saved
        suggestions (pending and accepted) along under the new name.  Its records go and
        are made again from the drawing and the file on the next look, the way a reopened
        file's are, so the pending suggestion comes back and a carry finds the accepted
        style; a suggestion still being computed for the old name is dropped.  A layer is
        known by its address, which a rename keeps; the move is made only when the layer
        holds the strokes the old name's suggestions were made from (a layer deleted and
        another added may get the same address)."""
        layers = obj.data.layers
        names = {layer.as_pointer(): layer.name for layer in layers
                 if not layer.name.startswith(PREVIEW_PREFIX)}
        for address, old in self._layer_names.items():
            new = names.get(address)
            if new is None or new == old or layers.get(old) is not None:
                continue
            if self._holds(obj, layers[new], old):
                self._renamed(obj, old, new)
        self._layer_names = names

    def _renamed(self, obj, old: str, new: str) -> None:
        layers = obj.data.layers
        saved_state.rename_saved(obj.data, old, new)
        preview = layers.get(preview_layer_name(old))
        if preview is not None and layers.get(preview_layer_name(new)) is None:
            preview.name = preview_layer_name(new)
        for key in [k for k in self.records if k[0] == old]:
            self._cancel_record(self.records[key])
            self._drop_record(key)

    def _holds(self, obj, layer, old: str) -> bool:
        """Whether ``layer`` holds, at their keyframes, the exemplar strokes of the saved
        suggestions of layer ``old`` (or, none saved, the strokes its records last read)."""
        wanted = [(e.frame, np.asarray(e.exemplar, np.int64))
                  for prop in (saved_state.PROPERTY, saved_state.ACCEPTED)
                  for e in saved_state.layer_records(obj.data, old, prop)]
        if not wanted:
            wanted = [(r.frame, r.drawing_sigs) for k, r in self.records.items() if k[0] == old]
        for frame, sigs in wanted:
            kf = gpa.keyframe_on(layer, frame)
            if kf is None:
                return False
            drawing = kf.drawing
            held = gpa.signatures(gpa.read_positions(drawing), gpa.read_offsets(drawing))
            if not np.isin(sigs, held).all():
                return False
        return True

    def _renamed_source(self, obj, old: str):
        """The drawing layer an orphaned preview of ``old`` belongs to now (renamed before
        the watcher looked: in a file reopened, or across an undo), or None."""
        layers = obj.data.layers
        if not any(saved_state.layer_records(obj.data, old, prop)
                   for prop in (saved_state.PROPERTY, saved_state.ACCEPTED)):
            return None
        found = [layer for layer in layers if not is_helper_layer(layer.name)
                 and layers.get(preview_layer_name(layer.name)) is None
                 and self._holds(obj, layer, old)]
        return found[0] if len(found) == 1 else None

    def sync_preview_keyframes(self, obj, layer) -> None:
        """Give the preview an (empty) keyframe wherever the layer has one, so a
        suggestion never shows over another keyframe's drawing."""
        preview = obj.data.layers.get(preview_layer_name(layer.name))
        if preview is None:
            return
        have = {f.frame_number for f in preview.frames}
        for f in layer.frames:
            if f.frame_number not in have:
                preview.frames.new(f.frame_number)

    def _write_preview(self, obj, layer, record: Record, buf) -> None:
        preview = self.preview_layer(obj, layer)
        # the preview shares the layer's transform so layer-local positions carry over
        preview.translation = layer.translation
        preview.rotation = layer.rotation
        preview.scale = layer.scale
        drawing = gpa.ensure_keyframe(preview, record.frame)
        self.sync_preview_keyframes(obj, layer)
        gpa.clear_drawing(drawing)
        gpa.append_strokes(drawing, buf)
        gpa.select_strokes(drawing, np.zeros(buf.count, bool))
        self.previews_as_written.add(record.key)

    def _clear_preview(self, obj, record: Record) -> int:
        record.pending = None
        record.emptied_from = None
        self.previews_as_written.discard(record.key)
        saved_state.remove_saved(obj.data, record.layer, record.frame)
        preview = obj.data.layers.get(preview_layer_name(record.layer))
        if preview is None:
            return 0
        for f in preview.frames:
            if f.frame_number == record.frame:
                return gpa.clear_drawing(f.drawing)
        return 0

    def preview_drawing(self, obj, record: Record):
        preview = obj.data.layers.get(preview_layer_name(record.layer))
        if preview is None:
            return None
        # Blender's own lookup, not a walk over the frames: the status line asks every tick
        frame = gpa.keyframe_on(preview, record.frame)
        return frame.drawing if frame is not None else None

    def _restore_saved(self, obj, layer, record: Record, placement: Placement) -> None:
        """After reload, undo or enable: take the pending suggestion from the file."""
        saved = saved_state.read_saved(obj.data, record.layer, record.frame)
        drawing = self.preview_drawing(obj, record)
        if drawing is None or gpa.stroke_count(drawing) == 0:
            record.pending = None
            return
        # the suggestion whose strokes the preview holds now: Grease Pencil's Edit-mode undo
        # brings a drawing back but not the data's saved suggestion, so the file may name
        # another one (an undone expand) or none (an undone accept)
        remembered = [record.pending] if record.pending is not None else []
        if saved is not None and saved.id in record.recent:
            remembered.append(record.recent[saved.id])
        remembered += reversed(record.recent.values())
        offsets = positions = shown = None
        for pending in remembered:
            if len(pending.written_sigs) != gpa.stroke_count(drawing):
                continue
            if offsets is None:
                offsets, positions = gpa.read_offsets(drawing), gpa.read_positions(drawing)
            if pending.written_positions is not None and \
                    np.array_equal(offsets, pending.written_offsets) and \
                    np.array_equal(positions, pending.written_positions):
                held = True
            else:
                if shown is None:
                    shown = np.sort(gpa.signatures(positions, offsets))
                held = np.array_equal(np.sort(pending.written_sigs), shown)
            if held:
                record.pending = pending
                if pending.saved is not None and (saved is None or saved.id != pending.id):
                    saved_state.write_saved(obj.data, pending.saved)
                return
        if saved is None:
            record.pending = None
            return
        buf = gpa.read_drawing(drawing)
        key, ref_key = record.key, record.ref_key
        sigs = np.asarray(saved.exemplar, np.int64)
        record.attr_types.update(attribute_types(buf))

        def job():
            session = self._session(key, ref_key)
            ref = session.ac.reference
            other = saved.image and saved.image != saved_state.image_identity(ref_key)
            if other or tuple(saved.shape) != tuple(ref.shape):
                return self._empty_result("The suggestion here was made on another "
                                          "reference image and is withdrawn; draw on or "
                                          "Suggest for this one.")
            at, found = session.locate(sigs)
            if not found.all():
                return self._empty_result("The saved suggestion's exemplar strokes are "
                                          "gone.")
            strokes = core_strokes(buf, placement.pixels(buf.positions()))
            params = FillParams(saved.params[0], saved.params[1], saved.params[2],
                                     saved.params[3])
            exemplar = at.tolist()
            orientation = saved_orientation(saved, [session.ac.history[i] for i in exemplar],
                                            ref)
            sources = np.asarray(saved.sources, np.int64) \
                if len(saved.sources) == len(strokes) else None
            sug = Suggestion(exemplar, saved_state.decode_mask(saved.region, ref.shape),
                                  strokes, params, orientation,
                                  inferred_region=saved_state.decode_mask(
                                      saved.inferred_region, ref.shape),
                                  notes=list(saved.notes), limited_from=saved.limited_from,
                                  sources=sources)
            session.keep(saved.id, sug, sigs)
            return SuggestionResult(saved.id, sug, sigs, None, saved,
                                    segments([placement.world(session.ac.history[i].points)
                                               for i in exemplar]),
                                    segments([placement.world(c) for c in
                                               contours(sug.inferred_region)], closed=True))

        record.generation += 1
        self._submit(key, record.generation, "Reading the saved suggestion", job,
                     token=CancelToken(), apply=self._apply_restored)

    def _apply_restored(self, obj, key, result: SuggestionResult) -> None:
        record = self.records.get(key)
        if record is None:
            return
        if result.suggestion is None:
            # what cannot be restored is not left in the preview for Accept to take
            self._clear_preview(obj, record)
            record.message = result.note
            return
        drawing = self.preview_drawing(obj, record)
        buf = gpa.read_drawing(drawing) if drawing is not None else None
        written = gpa.stroke_signatures(buf) if buf is not None else np.zeros(0, np.int64)
        if drawing is not None and len(result.suggestion) == buf.count:
            # the suggestion read back is the preview's strokes in their order now: later
            # erasures there are counted against it (an earlier edit's numbers would not)
            gpa.set_stroke_indices(drawing, np.arange(buf.count))
        pending = Pending(result.sid, result.suggestion, result.exemplar_sigs, written,
                          result.exemplar_world, result.outline_world,
                          *((buf.offsets, buf.positions()) if buf is not None else ()),
                          saved=result.saved)
        record.pending = pending
        record.emptied_from = None
        record.remember(pending)

    # ---- accept and reject -------------------------------------------------------------------
    def accept(self, obj, layer, kf, ref_obj, *, only_selected: bool = False) -> int:
        """Move the preview's strokes (or its Edit-mode selection) into the artist's
        drawing at this keyframe, marked autocompleted; the rest of the preview goes.
        Returns the number moved."""
        record, _, _ = self.sync(obj, layer, kf, ref_obj)
        preview = self.preview_drawing(obj, record)
        count = gpa.stroke_count(preview) if preview is not None else 0
        if count == 0:
            raise ControllerError("There is no suggestion to accept; draw a few similar "
                                  "strokes first.")
        refuse_kind_view(obj, layer, "to accept (it shows copies of the strokes)")
        if layer.lock:
            raise ControllerError(f"The layer {layer.name!r} is locked; unlock it to accept.")
        # the preview is written with nothing selected; Blender drops the attribute when
        # the artist selects everything, which then means all
        chosen = np.flatnonzero(gpa.selected_strokes(preview)) \
            if only_selected else np.arange(count)
        if only_selected and len(chosen) == 0:
            raise ControllerError("No suggested stroke is selected; select some with lasso or "
                                  "box select in Edit mode, or accept all.")
        pending = record.pending
        drawing = kf.drawing
        base = int(record.offsets[-1])
        if len(chosen) == count:
            # straight from the preview (or, untouched since written, from its strokes as
            # written: a read un-shares each attribute, a copy) into the drawing; a layer
            # of 100,000 strokes would otherwise pay for a buffer of the preview and a
            # copy of the snapshot
            written = pending.written_buffer if pending is not None else None
            if written is None or written.count != count \
                    or record.key not in self.previews_as_written:
                written = None
            source = written if written is not None else preview
            if written is not None and gpa.INDEX_ATTRIBUTE in written.curve:
                indices = written.curve[gpa.INDEX_ATTRIBUTE][1]
            else:
                indices = gpa.stroke_indices(preview)
            offsets = written.offsets if written is not None else gpa.read_offsets(preview)
            kind = ("INT", gpa.KIND_AUTOCOMPLETED)
            _, positions = gpa.append_drawing(drawing, source,
                                              curve_values={gpa.KIND_ATTRIBUTE: kind},
                                              leave_out=(gpa.INDEX_ATTRIBUTE,))
            first_point = len(positions) - int(offsets[-1])
            moved = gpa.StrokeBuffer(offsets, {"position": ("FLOAT_VECTOR",
                                                            positions[first_point:])})
            buf = None                             # read below only if needed
        else:
            moved = gpa.read_drawing(preview)
        preview_sigs = pending.signatures_of(moved) if pending is not None \
            else gpa.stroke_signatures(moved)
        moved_sigs = preview_sigs[chosen]
        if len(chosen) < count:
            buf = moved.take(chosen)
            buf.curve[gpa.KIND_ATTRIBUTE] = ("INT", np.full(buf.count,
                                                            gpa.KIND_AUTOCOMPLETED, np.int32))
            indices = buf.curve.pop(gpa.INDEX_ATTRIBUTE, (None, np.full(buf.count, -1)))[1]
            gpa.append_strokes(drawing, buf)
            positions = np.concatenate([record.positions,
                                        buf.positions().astype(np.float32, copy=False)])
            offsets = buf.offsets
        # the snapshot follows the write, so the next tick reads nothing
        record.offsets = np.concatenate([record.offsets, offsets[1:] + base])
        record.positions = positions
        record.drawing_sigs = np.concatenate([record.drawing_sigs, moved_sigs])
        record.pointer = drawing.as_pointer()
        record.sigs = np.concatenate([record.sigs, moved_sigs])
        record.auto = np.concatenate([record.auto, np.ones(len(moved_sigs), bool)])
        indices = np.asarray(indices, np.int64)
        exact = (pending is not None and len(pending.written_sigs) == count
                 and np.array_equal(pending.written_sigs[chosen], moved_sigs)
                 and np.all(indices >= 0))
        placement = self.placement(obj, layer, record, ref_obj)
        key, ref_key = record.key, record.ref_key
        sid = pending.id if pending is not None else None
        every = exact and np.array_equal(indices, np.arange(len(pending.suggestion)))
        if not exact and buf is None:              # the artist edited the preview
            buf = gpa.read_drawing(preview)
            buf.curve.pop(gpa.INDEX_ATTRIBUTE, None)
        self._save_accepted(obj, record, pending, moved_sigs, indices if exact else None)

        def remember():
            session = self._session(key, ref_key)
            if exact:
                base = session.base(sid)
                style = Style.from_suggestion(base, session.ac.history, key[1],
                                              seed=session.ac.seed)
                if not every:                      # a lasso'd part: that part's style
                    style = replace(style, strokes=[style.strokes[i] for i in indices],
                                    sources=np.asarray(style.sources)[indices])
                session.last_style = KeptStyle(style, session.suggestions[sid][1],
                                               moved_sigs)
                session.ac.suggestion = base
                session.ac.accept(None if every else indices.tolist())
                session.sigs.extend(moved_sigs.tolist())
            else:                                  # strokes the artist edited: read them
                strokes = core_strokes(buf, placement.pixels(buf.positions()))
                if sid is not None and sid in session.suggestions:
                    base = session.base(sid)
                    style = Style.from_suggestion(base, session.ac.history, key[1],
                                                  seed=session.ac.seed)
                    session.last_style = KeptStyle(
                        replace(style, strokes=list(strokes),
                                sources=np.zeros(len(strokes), np.int64)),
                        session.suggestions[sid][1], moved_sigs)
                else:
                    session.last_style = None
                session.add(strokes, moved_sigs, np.ones(len(strokes), bool))

        # the history grows after the next look, not while the artist waits for it
        self._submit(key, None, "", remember, defer=True)
        self._cancel_record(record)
        self._clear_preview(obj, record)
        record.message = ""                        # what was said before no longer holds
        return len(chosen)

    @staticmethod
    def _save_accepted(obj, record: Record, pending: Pending | None, fill_sigs: np.ndarray,
                       indices: np.ndarray | None) -> None:
        """Keep in the file what the accepted suggestion's style is made of: the saved
        record of the pending suggestion and the signatures of the strokes it became
        (``indices``: the suggestion's strokes accepted, in order; None when the artist
        had edited them, whose sources are then unknown).  Without a saved record of it
        the keyframe's older one goes: it is not this fill's style.  Records of layers or
        keyframes gone are dropped on the way."""
        gp = obj.data
        saved = saved_state.read_saved(gp, record.layer, record.frame)
        if pending is None or saved is None or saved.id != pending.id:
            saved_state.remove_saved(gp, record.layer, record.frame, saved_state.ACCEPTED)
            return
        saved.fill = np.asarray(fill_sigs, np.int64)
        sources = np.asarray(saved.sources, np.int32)
        saved.sources = sources[indices] if indices is not None and \
            len(sources) == len(pending.suggestion) else np.zeros(0, np.int32)
        keyed = {(layer.name, f.frame_number) for layer in gp.layers for f in layer.frames}
        for entry in saved_state.accepted_keys(gp):
            if entry not in keyed:
                saved_state.remove_saved(gp, entry[0], entry[1], saved_state.ACCEPTED)
        saved_state.write_saved(gp, saved, saved_state.ACCEPTED)

    def reject(self, obj, layer, kf, ref_obj) -> int:
        """Clear the suggestion of ``layer`` at ``kf``; ``ref_obj`` may be None (the
        reference plane deleted): rejecting needs nothing read against it."""
        if ref_obj is None:
            key = (layer.name, kf.frame_number)
            record = self.records.get(key) or Record(*key)
        else:
            record, _, _ = self.sync(obj, layer, kf, ref_obj)
        self._cancel_record(record)
        record.message = ""
        return self._clear_preview(obj, record)

    def _cancel_record(self, record: Record) -> None:
        record.generation += 1
        for job in self.jobs:
            if job.key == record.key and job.token is not None:
                job.token.cancel()

    def close(self) -> None:
        self.cancel()
        self._deferred = []
        self._worker.shutdown()


def refuse_kind_view(obj, layer, to_do: str) -> None:
    """Raise, in a sentence, when ``layer`` is hidden by the manual/autocompleted view."""
    if layer.hide and layer.name in obj.data.get(KIND_VIEW_HIDDEN, []):
        raise ControllerError(f"The Manual/Auto view is on; turn it off (the X beside "
                              f"Manual/Auto View) {to_do}.")


def saved_orientation(saved, exemplar, ref):
    """The orientation of a saved suggestion (:class:`pending.SavedSuggestion`): its global
    frame, its saved field, or the field its exemplar and flow setting give."""
    if saved.orientation is not None:
        return saved.orientation
    angles = saved_state.decode_field(saved.orientation_map, ref.shape)
    if angles is not None:
        return angles
    return orientation_field(exemplar, ref, bool(saved.params[3]))


def bpy_abspath(image) -> str:
    """The absolute path of an image's file (for a sequence, the file it was loaded from)."""
    import bpy

    # normalised: saving the file elsewhere makes the path relative to it ("//../plate.png")
    return os.path.normpath(bpy.path.abspath(image.filepath, library=image.library))


def _movie_frame(path: Path, number: int):
    """The reference of frame ``number`` (1 = the first) of a movie, read with OpenCV."""
    import cv2

    capture = cv2.VideoCapture(str(path))
    try:
        if not capture.isOpened():
            raise ControllerError(f"OpenCV could not open the movie {path.name!r}; convert it "
                                  "to an image sequence.")
        capture.set(cv2.CAP_PROP_POS_FRAMES, max(int(number) - 1, 0))
        ok, bgr = capture.read()
    finally:
        capture.release()
    if not ok:
        raise ControllerError(f"The movie {path.name!r} has no frame {number}; check the "
                              "reference's frame settings.")
    return Reference.from_array(fitted(np.ascontiguousarray(bgr[:, :, ::-1])))
