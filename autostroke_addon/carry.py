"""Carry one keyframe's fill to a frame range, and import shots computed on a farm.

The style is the source keyframe's pending suggestion (or the one accepted last there):
its exemplar, filling properties, region and fill.  ``animation.iter_carry`` fills
each target frame on the controller's worker; each finished frame comes back as a drawing
buffer and the main thread writes it as a keyframe of the layer:

- a frame where the layer already has a keyframe keeps everything on it except what an
  earlier carry wrote there, which the new result replaces;
- a frame without one gets a new keyframe holding the artist's own strokes shown there
  (those of the keyframe before it), less the exemplar strokes, whose places the carried
  fill takes, so nothing the artist drew disappears from that frame on.

Carried strokes are marked autocompleted, with a hidden ``.autostroke_track`` (the id of
the stroke they follow from frame to frame).  Cancelling stops after the frame being
computed: every frame written so far is complete.
"""

from __future__ import annotations

import queue
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from . import gp_adapter as gpa
from . import pending as saved_state
from ._core import CancelToken, Cancelled, FillParams, animation, shotfiles
from .live import ControllerError, refuse_kind_view, saved_orientation
from .worker_session import Placement
from .reference_map import (ReferenceMap, UnusableReference, fitted, frame_path,
                            frame_settings, image_file, image_of, layer_to_world, read_fitted,
                            sequence_frame)
from .strokes import attribute_types, stroke_buffer, types_of

__all__ = ["TRACK_ATTRIBUTE", "CARRIED_ATTRIBUTE", "BOILS", "mark", "export_style", "CarryRun", "start_carry", "import_shot",
           "write_frame_strokes"]

TRACK_ATTRIBUTE = ".autostroke_track"
"""Hidden CURVE attribute of carried strokes: the id of the track each follows (-1 for a
stroke born between two anchor frames)."""
CARRIED_ATTRIBUTE = ".autostroke_carried"
"""Hidden CURVE attribute: True for strokes a carry (or a shot import) wrote."""
BOILS = {"HOLD": "hold", "TWOS": "every 2", "THREES": "every 3", "EVERY": "every frame"}


def _reader(ref_obj):
    """frame -> (H, W, 3) RGB of the reference at that scene frame (for the worker)."""
    import cv2

    image = image_of(ref_obj)
    if image is None:
        raise ControllerError(f"{ref_obj.name!r} shows no image; set an image reference.")
    from .live import bpy_abspath

    if image.source in ("SEQUENCE", "MOVIE"):
        numbers = frame_settings(ref_obj, image)
        base = Path(bpy_abspath(image))
        movie = image.source == "MOVIE"

        def read(frame):
            number = sequence_frame(frame, *numbers)
            if movie:
                capture = cv2.VideoCapture(str(base))
                capture.set(cv2.CAP_PROP_POS_FRAMES, number - 1)
                ok, bgr = capture.read()
                capture.release()
                if not ok:
                    raise ValueError(f"The movie {base.name!r} has no frame {number}.")
            else:
                bgr = cv2.imread(str(frame_path(base, number)), cv2.IMREAD_COLOR)
                if bgr is None:
                    raise ValueError(f"The reference sequence has no readable file for "
                                     f"frame {frame}; check its frame settings.")
            return fitted(np.ascontiguousarray(bgr[:, :, ::-1]))
        return read
    path = image_file(image)
    if path is None:
        raise ControllerError("Carrying needs a reference read from a file (an image, an "
                              "image sequence or a movie); unpack or save the image "
                              "(Image > Unpack or Save As) first.")
    still = read_fitted(path)[:, :, :3].copy()
    if still.dtype.kind == "f":                  # EXR or HDR: the display range, as live
        np.clip(still, 0.0, 1.0, out=still)
    return lambda frame: still


@dataclass
class CarryRun:
    """A carry in progress: what the worker finished, waiting to be written."""

    obj_name: str
    layer_name: str
    source_frame: int
    frames: list
    token: object
    results: queue.SimpleQueue = field(default_factory=queue.SimpleQueue)
    exemplar_sigs: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    fill_sigs: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    written: list = field(default_factory=list)
    future: object = None
    obj_uid: int | None = None          # the object's session_uid: it may be renamed
    layer_address: int = 0              # the layer's, which a rename keeps
    started: float = field(default_factory=time.perf_counter)
    lost: str = ""                      # why finished frames could not be written

    @property
    def total(self) -> int:
        return len(self.frames)

    def cancel(self) -> None:
        self.token.cancel()

    def done(self) -> bool:
        return self.future is not None and self.future.done() and self.results.empty()

    def write_ready(self, obj) -> int:
        """Write the frames the worker finished (main thread); returns how many."""
        layer = obj.data.layers.get(self.layer_name)
        if self.layer_address and (layer is None or layer.as_pointer() != self.layer_address):
            # renamed meanwhile: the carry goes on under the new name
            layer = next((candidate for candidate in obj.data.layers
                          if candidate.as_pointer() == self.layer_address), None)
            if layer is not None:
                self.layer_name = layer.name
        count = 0
        while True:
            try:
                frame, buf = self.results.get_nowait()
            except queue.Empty:
                return count
            if layer is None:
                self.lost = (f"The layer {self.layer_name!r} was deleted during the carry; "
                             "the frames after that were not written.")
                continue
            write_frame_strokes(layer, frame, buf, self.exemplar_sigs, self.fill_sigs)
            self.written.append(frame)
            count += 1

    def error(self) -> str | None:
        """The sentence to report if the worker stopped on a problem (None: fine)."""
        if self.lost:
            return self.lost
        if self.future is None or not self.future.done():
            return None
        exc = self.future.exception()
        if exc is None or isinstance(exc, (Cancelled, animation.CarryCancelled)):
            return None
        if isinstance(exc, ValueError):
            return str(exc)
        return f"The carry stopped ({type(exc).__name__}: {exc})."


def _writable(obj, layer, to_do: str) -> None:
    """Refuse, in a sentence, a layer the artist locked or hid (the view included)."""
    refuse_kind_view(obj, layer, to_do)
    if layer.lock or layer.hide:
        raise ControllerError(f"The layer {layer.name!r} is locked or hidden; unlock and "
                              f"show it {to_do}.")


def _missing_sequence_file(ref_obj, frames) -> str | None:
    """The name of the first sequence file ``frames`` need that is not there, or None
    (found before a carry starts, so it never stops halfway with frames written)."""
    from .live import bpy_abspath

    image = image_of(ref_obj)
    if image is None or image.source != "SEQUENCE":
        return None
    numbers = frame_settings(ref_obj, image)
    base = Path(bpy_abspath(image))
    for frame in frames:
        path = frame_path(base, sequence_frame(frame, *numbers))
        if not path.is_file():
            return f"{path.name!r} (frame {frame})"
    return None


def start_carry(ctl, obj, layer, kf, ref_obj, frames, boil: str = "hold") -> CarryRun:
    """Start carrying the fill of ``layer`` at keyframe ``kf`` to ``frames`` (worker)."""
    _writable(obj, layer, "to carry to it")
    record, _, _ = ctl.sync(obj, layer, kf, ref_obj)
    frames = sorted({int(f) for f in frames} - {kf.frame_number})
    if not frames:
        raise ControllerError("Give frames other than the source frame to carry to.")
    try:
        # every file the carry reads: the anchors between the source and the frames too
        missing = _missing_sequence_file(ref_obj, animation.frames_read(kf.frame_number,
                                                                        frames))
    except UnusableReference as exc:
        raise ControllerError(str(exc)) from exc
    if missing is not None:
        raise ControllerError(f"The reference sequence has no file {missing}; check its "
                              "frame settings or carry a range it covers.")
    placement = ctl.placement(obj, layer, record, ref_obj)
    placements = _placements_per_frame(ctl, obj, layer, record.plane_y, ref_obj, frames)
    reader = _reader(ref_obj)
    pending = record.pending
    token = CancelToken()
    run = CarryRun(obj.name, layer.name, kf.frame_number, frames, token)
    run.obj_uid = obj.session_uid
    run.layer_address = layer.as_pointer()
    accepted = _accepted_record(obj, record)
    # the exemplar goes along as part of the fill, not again as the artist's own strokes
    if pending is not None:
        run.exemplar_sigs = pending.exemplar_sigs.copy()
    elif accepted is not None:
        run.exemplar_sigs = np.asarray(accepted.exemplar, np.int64)
    if accepted is not None:
        # a keyframe duplicated after the accept holds a copy of that fill, whatever is
        # pending now
        run.fill_sigs = np.asarray(accepted.fill, np.int64)
    types = record.attr_types
    boil = animation.parse_boil(boil)
    make_style = _style_job(ctl, record, kf.frame_number, accepted,
                            _shown(ctl, obj, record) if pending is not None else None)

    def job():
        style = make_style()
        for result in animation.iter_carry(
                style, reader, frames, settings=animation.CarrySettings(boil=boil),
                cancel=lambda: token.cancelled):
            if result.frame == kf.frame_number or not result.strokes:
                continue
            pix = np.concatenate([s.points for s in result.strokes])
            here = placements.get(result.frame, placement)
            buf = stroke_buffer(result.strokes, here.local(pix),
                                gpa.KIND_AUTOCOMPLETED, types, templates=style.exemplar,
                                sources=result.sources)
            mark(buf, result.ids)
            run.results.put((result.frame, buf))
        return len(frames)

    run.future = ctl._submit(None, 0, f"Carrying to {len(frames)} frames", job, token=token)
    return run


def _animated(block) -> bool:
    """Whether ``block`` (an object, or its data) moves over time: keyed, driven, or
    constrained, or its parent is."""
    while block is not None:
        anim = getattr(block, "animation_data", None)
        if anim is not None and (anim.action is not None or len(anim.drivers)
                                 or len(anim.nla_tracks)):
            return True
        if len(getattr(block, "constraints", ())):
            return True
        block = getattr(block, "parent", None)
    return False


def _placements_per_frame(ctl, obj, layer, plane_y: float, ref_obj, frames) -> dict:
    """frame -> where the carried strokes of that frame go (:class:`Placement`), when the
    reference plane, the drawing or its layers are animated; {} when nothing moves (the
    placement at the current frame serves every frame).

    A carry follows the picture: on a plane keyed to slide across the shot, strokes placed
    with the first frame's mapping stayed where the plane had been (two thirds of them
    on the subject by the eighth frame).  Blender evaluates the transforms at each frame
    (``frame_set``, then the current frame again), on the main thread before the worker
    starts.
    """
    if not (_animated(ref_obj) or _animated(obj) or _animated(obj.data)):
        return {}
    import bpy

    scene = bpy.context.scene
    current, subframe = scene.frame_current, scene.frame_subframe
    # going back to the current frame evaluates the animation again, which would drop a
    # transform the artist changed there without keying it
    kept = _transforms(obj, ref_obj)
    out = {}
    try:
        for frame in frames:
            scene.frame_set(int(frame))
            # the map made here, not the controller's: that one, moved, resets the records
            out[int(frame)] = Placement(ReferenceMap.from_object(ref_obj),
                                        layer_to_world(obj, layer), plane_y, ctl.sight)
    except UnusableReference as exc:
        raise ControllerError(str(exc)) from exc
    finally:
        scene.frame_set(current, subframe=subframe)
        for block, name, value in kept:
            if tuple(getattr(block, name)) != value:
                setattr(block, name, value)
    return out


_TRANSFORMS = ("location", "rotation_euler", "rotation_quaternion", "rotation_axis_angle",
               "scale", "delta_location", "delta_rotation_euler",
               "delta_rotation_quaternion", "delta_scale")


def _transforms(obj, ref_obj) -> list:
    """(block, property, value) of the transforms of ``obj``, ``ref_obj``, their parents
    and ``obj``'s layers, as they are now."""
    out, seen = [], set()
    for start in (obj, ref_obj):
        block = start
        while block is not None and block.as_pointer() not in seen:
            seen.add(block.as_pointer())
            out += [(block, name, tuple(getattr(block, name))) for name in _TRANSFORMS]
            block = block.parent
    for layer in obj.data.layers:
        out += [(layer, name, tuple(getattr(layer, name)))
                for name in ("translation", "rotation", "scale")]
    return out


def _accepted_record(obj, record):
    """The file's record of the suggestion accepted last on the record's keyframe, or None."""
    return saved_state.read_saved(obj.data, record.layer, record.frame, saved_state.ACCEPTED)


def _shown(ctl, obj, record) -> np.ndarray | None:
    """Indices into the pending suggestion of the strokes its preview still holds (the
    artist may have erased some), or None when it holds them all."""
    drawing = ctl.preview_drawing(obj, record)
    n = len(record.pending.suggestion)
    if drawing is None or gpa.stroke_count(drawing) == n:
        return None             # all of it (a suggestion read back holds what was shown)
    at = gpa.stroke_indices(drawing).astype(np.int64)
    at = np.unique(at[(at >= 0) & (at < n)])
    if len(at) == n:
        return None
    if not len(at):
        raise ControllerError("Every stroke of the suggestion was erased; there is no fill "
                              "to carry.")
    return at


def _style_job(ctl, record, frame: int, accepted, shown: np.ndarray | None = None):
    """A worker call returning the record's style: its pending fill (the strokes of it
    ``shown``, :func:`_shown`, when the artist erased some), else the one accepted last
    (in this session, else as the file keeps it, ``accepted``: its
    :func:`_accepted_record`)."""
    pending = record.pending
    sid = pending.id if pending is not None else None
    key, ref_key = record.key, record.ref_key

    def style():
        session = ctl._session(key, ref_key)
        if sid is not None:
            made = animation.Style.from_suggestion(session.base(sid), session.ac.history,
                                                   frame, seed=session.ac.seed)
            if shown is None:
                return made
            # as the preview shows it: the strokes erased there stay erased
            return replace(made, strokes=[made.strokes[i] for i in shown],
                           sources=np.asarray(made.sources)[shown])
        if session.last_style is not None:
            return _kept_style(session, session.last_style)
        if accepted is not None:
            return _accepted_style(session, accepted, frame)
        raise ControllerError("There is no fill on this frame to carry or export: get a "
                              "suggestion (pending or accepted) first.")
    return style


def _accepted_style(session, saved, frame: int):
    """The :class:`core.animation.Style` of an accepted suggestion as the file keeps it
    (``saved``, a :class:`pending.SavedSuggestion` with its ``fill``), read against the
    strokes the drawing holds now (``session``'s history and signatures)."""
    ref = session.ac.reference
    other = saved.image and saved.image != saved_state.image_identity(session.ref_key)
    if other or tuple(saved.shape) != tuple(ref.shape):
        raise ControllerError("The accepted fill belongs to another reference image; get a "
                              "suggestion on this one to carry.")
    exemplar_at, fill_at, kept = _still_drawn(session, saved.exemplar, saved.fill)
    history = session.ac.history
    exemplar = [history[i] for i in exemplar_at]
    strokes = [history[i] for i in fill_at]
    sources = np.asarray(saved.sources, np.int64)[kept] if len(saved.sources) == \
        len(saved.fill) else np.zeros(len(fill_at), np.int64)
    params = FillParams(*saved.params)
    orientation = saved_orientation(saved, exemplar, ref)
    return animation.Style(frame, exemplar, params,
                           saved_state.decode_mask(saved.inferred_region, ref.shape),
                           strokes, sources, orientation, session.ac.seed)


def _kept_style(session, kept):
    """The style accepted last in this session (``kept``, a
    :class:`worker_session.KeptStyle`) as the drawing holds it now: the fill's strokes
    erased since leave it, an erased exemplar ends it."""
    _, _, drawn = _still_drawn(session, kept.exemplar_sigs, kept.fill_sigs)
    if drawn.all():
        return kept.style
    style = kept.style
    return replace(style, strokes=[s for s, d in zip(style.strokes, drawn) if d],
                   sources=np.asarray(style.sources)[drawn])


def _still_drawn(session, exemplar_sigs, fill_sigs):
    """Where an accepted fill's strokes are in ``session``'s history now.

    Returns the history indices of the exemplar's strokes, (E,), and of the fill's
    strokes still drawn, (K,), and which of the fill's strokes those are, (F,) bool.
    Raises :class:`ControllerError`, in a sentence, when an exemplar stroke or the whole
    fill was erased or changed (its signature is gone).
    """
    exemplar_at, exemplar_found = session.locate(exemplar_sigs)
    if not exemplar_found.all():
        raise ControllerError("The accepted fill's exemplar strokes were erased or changed; "
                              "get a new suggestion to carry.")
    fill_at, drawn = session.locate(fill_sigs)
    if not drawn.any():
        raise ControllerError("The accepted fill was erased; get a new suggestion to carry.")
    return exemplar_at, fill_at[drawn], drawn


def export_style(ctl, obj, layer, kf, ref_obj, path) -> Path:
    """Save the style of ``layer`` at keyframe ``kf`` for a farm (core.shotfiles)."""
    path = Path(path)
    if not path.name or path.is_dir():
        raise ControllerError(f"{str(path)!r} is a folder; give a file name for the style "
                              "(style.npz).")
    parent = next((p for p in path.parents if p.exists()), None)
    if parent is not None and not parent.is_dir():
        raise ControllerError(f"{str(parent)!r} is a file, not a folder; save the style "
                              "elsewhere.")
    record, _, _ = ctl.sync(obj, layer, kf, ref_obj)
    make = _style_job(ctl, record, kf.frame_number, _accepted_record(obj, record),
                      _shown(ctl, obj, record) if record.pending is not None else None)
    # how the reference numbers its plates from scene frames, so a farm reads the plate
    # Blender shows at each frame (a sequence's frame offset, a movie's start)
    image = image_of(ref_obj)
    plates = tuple(frame_settings(ref_obj, image)) \
        if image is not None and image.source in ("SEQUENCE", "MOVIE") else None
    fut = ctl._submit(None, 0, "Saving the style",
                      lambda: shotfiles.save_style(replace(make(), plates=plates), path))
    ctl.drain(obj)
    exc = fut.exception()
    if exc is not None:
        if isinstance(exc, OSError):
            raise ControllerError(f"The style could not be written to {str(path)!r} "
                                  f"({exc.strerror or exc}); choose another place.")
        if isinstance(exc, ValueError):
            raise ControllerError(str(exc))
        raise exc
    return Path(path)


def write_frame_strokes(layer, frame: int, buf, exemplar_sigs=(), fill_sigs=()) -> None:
    """Write ``buf`` (carried strokes) as ``layer``'s drawing at ``frame``.

    An existing keyframe keeps what is its own: an earlier carry's strokes go, and so do
    copies of the source keyframe's exemplar (``exemplar_sigs``) and accepted fill
    (``fill_sigs``), which a keyframe duplicated from it holds: the carried fill takes
    their place (it was drawn over them, a double hatch).
    """
    drawing = None
    for f in layer.frames:
        if f.frame_number == frame:
            drawing = f.drawing
    if drawing is not None:
        gone = _carried(drawing)
        copies = np.concatenate([np.asarray(exemplar_sigs, np.int64).ravel(),
                                 np.asarray(fill_sigs, np.int64).ravel()])
        if len(copies) and gpa.stroke_count(drawing):
            sigs = gpa.signatures(gpa.read_positions(drawing), gpa.read_offsets(drawing))
            gone |= np.isin(sigs, copies)
        gpa.remove_strokes(drawing, np.flatnonzero(gone))
    else:
        held = gpa.drawing_at(layer, frame)
        drawing = layer.frames.new(frame).drawing
        if held is not None and gpa.stroke_count(held):
            # the artist's own strokes stay visible from here on; the exemplar's places
            # are the carried fill's
            own = gpa.read_drawing(held)
            keep = (gpa.stroke_kinds(held) == gpa.KIND_MANUAL) & ~np.isin(
                gpa.signatures(own.positions(), own.offsets), np.asarray(exemplar_sigs))
            if keep.any():
                gpa.append_strokes(drawing, own.take(np.flatnonzero(keep)))
    gpa.append_strokes(drawing, buf)


def mark(buf, ids) -> None:
    """Mark the strokes of ``buf`` as carried, following the tracks ``ids``."""
    buf.curve[TRACK_ATTRIBUTE] = ("INT", np.asarray(ids).astype(np.int32))
    buf.curve[CARRIED_ATTRIBUTE] = ("BOOLEAN", np.ones(buf.count, bool))


def _carried(drawing) -> np.ndarray:
    return gpa.curve_values(drawing, CARRIED_ATTRIBUTE, False).astype(bool)


def import_shot(ctl, obj, layer, ref_obj, folder, plane_y: float = 0.0) -> list[int]:
    """Write every frame file in ``folder`` (``core.shotfiles``) as ``layer``'s keyframes.

    Returns the frames written.  Everything runs here, synchronously: it is one explicit
    step the artist (or a script) asks for.
    """
    folder = Path(folder)
    _writable(obj, layer, "to import into it")
    if not folder.exists():
        raise ControllerError(f"The folder {str(folder)!r} does not exist; give the folder "
                              "the farm wrote the shot's frame files to.")
    if not folder.is_dir():
        raise ControllerError(f"{str(folder)!r} is a file, not a folder; give the folder the "
                              "farm wrote the shot's frame files to.")
    frames = shotfiles.frames_in(folder)
    if not frames:
        raise ControllerError(f"There are no frame files in {str(folder)!r}; run the shot's "
                              "chunks first (python -m autostroke_farm).")
    from .reference_map import layer_to_world

    ref_map = ctl.reference_map(ref_obj)
    placement = Placement(ref_map, layer_to_world(obj, layer), plane_y, ctl.sight)
    # every file read and checked before any is written: a bad one never leaves the shot
    # half imported
    results = []
    for frame in frames:
        try:
            result = shotfiles.read_frame(shotfiles.frame_path(folder, frame))
        except ValueError as exc:
            raise ControllerError(f"{exc} Nothing was imported.") from exc
        w, h = ref_map.size
        if result.region.shape != (h, w):
            raise ControllerError(
                f"Frame {frame} of the shot was computed on a {result.region.shape[1]} x "
                f"{result.region.shape[0]} reference, this one is {w} x {h}; import it "
                "over the reference the shot was made for. Nothing was imported.")
        results.append((frame, result))
    # the style's own keyframe (the files name it) holds that fill already, accepted or
    # pending: not written twice; its exemplar goes along as the fill's strokes only
    keyed = {f.frame_number for f in layer.frames}
    sources = {result.source_frame for _, result in results} & keyed
    exemplar_sigs, fill_sigs = [], []
    for prop in (saved_state.PROPERTY, saved_state.ACCEPTED):
        for entry in saved_state.layer_records(obj.data, layer.name, prop):
            if entry.frame in sources:
                exemplar_sigs.extend(entry.exemplar)
                if prop == saved_state.ACCEPTED:
                    fill_sigs.extend(entry.fill)
    exemplar_sigs = np.asarray(exemplar_sigs, np.int64)
    fill_sigs = np.asarray(fill_sigs, np.int64)
    # the strokes' own attributes (material, times, ...) as the layer's drawings have them
    types = {}
    for f in layer.frames:
        if gpa.stroke_count(f.drawing):
            types = attribute_types(gpa.read_drawing(f.drawing))
            break
    placements = _placements_per_frame(ctl, obj, layer, plane_y, ref_obj,
                                       [frame for frame, _ in results])
    written = []
    for frame, result in results:
        if not result.strokes or frame in sources:
            continue
        pix = np.concatenate([s.points for s in result.strokes])
        here = placements.get(frame, placement)
        # a layer with no strokes yet gives no types: the strokes' own values say them
        # (the exemplar's material came out as the layer's first, material 0)
        buf = stroke_buffer(result.strokes, here.local(pix), gpa.KIND_AUTOCOMPLETED,
                            {**types_of(result.strokes), **types})
        mark(buf, result.ids)
        write_frame_strokes(layer, frame, buf, exemplar_sigs, fill_sigs)
        written.append(frame)
    return written
