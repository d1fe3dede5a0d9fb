"""The autocomplete controller: what the modal watcher does, as a plain object tests drive.

One controller per Grease Pencil object.  ``tick()`` looks at the watched layer's current
drawing, tells the core session about strokes that appeared (finished by the artist) or
disappeared (erased, undone), hands inference to a worker thread, and writes a finished
suggestion into the preview layer.  Grease Pencil data is only ever touched on the calling
(main) thread; the worker sees plain ``core`` objects.  A newer stroke supersedes an older
computation: only the latest result is written.
"""

from __future__ import annotations

import operator
import threading
import time
from concurrent.futures import Future

import numpy as np

from . import gp_adapter as gpa
from ._core import core
from .reference_map import UnusableReference, ReferenceMap, image_of, image_pixels, layer_to_world

__all__ = ["PREVIEW_LAYER", "Controller", "ControllerError", "preview_layer",
           "clear_preview", "target_of"]

PREVIEW_LAYER = "Autostroke Preview"
VIEW_PREFIX = "Autostroke View"
"""Display layers of the manual/autocompleted view start with this."""
TARGET_KEY = "autostroke_target_layer"
"""Custom property on the Grease Pencil data: the layer a pending suggestion belongs to."""

# attributes that become core.Stroke fields rather than extras
_POINT_FIELDS = {"position", "radius", "opacity", "vertex_color", "delta_time"}


class ControllerError(ValueError):
    """Something the artist must fix, said in a sentence (shown as an operator report)."""


def preview_layer(gp, create: bool = True):
    """The preview layer of ``gp``: locked, semi-transparent, tinted, unlit, on top."""
    layer = gp.layers.get(PREVIEW_LAYER)
    if layer is None and create:
        active = gp.layers.active
        layer = gp.layers.new(PREVIEW_LAYER, set_active=False)
        layer.opacity = 0.45
        layer.tint_color = (1.0, 0.45, 0.05)
        layer.tint_factor = 0.6
        layer.use_lights = False
        layer.lock = True
        if active is not None:
            gp.layers.active = active
    return layer


def drawing_at(layer, frame: int, create: bool = False):
    """The drawing of ``layer`` shown at ``frame``; with ``create``, a keyframe there."""
    fr = None
    for f in layer.frames:                # frames are few; no lookup by number exists
        if f.frame_number == frame:
            fr = f
            break
    if fr is None:
        if not create:
            shown = layer.get_frame_at(frame)
            return shown.drawing if shown is not None else None
        fr = layer.frames.new(frame)
    return fr.drawing


def clear_preview(gp, frame: int | None = None) -> int:
    """Remove every suggestion from the preview layer (one frame, or all). Returns count."""
    layer = preview_layer(gp, create=False)
    if layer is None:
        return 0
    removed = 0
    for fr in list(layer.frames):
        if frame is not None and fr.frame_number != frame:
            continue
        removed += gpa.clear_drawing(fr.drawing)
    return removed


def target_of(gp):
    """The layer the pending suggestion of ``gp`` belongs to, or None."""
    name = gp.get(TARGET_KEY)
    return gp.layers.get(name) if name else None


class Controller:
    """Watches one layer of a Grease Pencil object and keeps a core session in step.

    Parameters
    ----------
    obj : bpy Object of type 'GREASEPENCIL'
    reference : bpy Object, an image empty or image plane
    synchronous : bool
        Run inference on the calling thread (tests, headless pipelines).
    """

    def __init__(self, obj, reference, *, synchronous: bool = False):
        if obj is None or obj.type != "GREASEPENCIL":
            raise ControllerError("Select a Grease Pencil object to autocomplete on.")
        if reference is None:
            raise ControllerError("Set a reference image first (Autostroke panel > "
                                  "Reference).")
        self.obj_name = obj.name
        self.reference_name = reference.name
        self.synchronous = synchronous
        self.sessions: dict[tuple[str, int], core.Autocompleter] = {}
        self.known: dict[tuple[str, int], list[int]] = {}
        self.depth: dict[tuple[str, int], float] = {}
        self.attr_types: dict[str, tuple[str, str]] = {}
        self._reference_key = None
        self._core_reference = None
        self._map: ReferenceMap | None = None
        self._pool = None if synchronous else core.worker.DaemonWorker("autostroke-infer")
        self._pending: Future | None = None
        self._generation = 0
        self._lock = threading.Lock()
        self.last_error: str | None = None
        self.last_analysis_s = 0.0
        self.auto_colour = False
        self.params_override: dict = {}

    # ---- context -------------------------------------------------------------------------
    def objects(self):
        import bpy

        obj = bpy.data.objects.get(self.obj_name)
        ref = bpy.data.objects.get(self.reference_name)
        if obj is None or obj.type != "GREASEPENCIL":
            raise ControllerError(f"The Grease Pencil object {self.obj_name!r} is gone.")
        if ref is None:
            raise ControllerError(f"The reference {self.reference_name!r} is gone; set a "
                                  "reference image again.")
        return obj, ref

    def watched_layer(self, obj):
        layer = obj.data.layers.active
        if layer is None or layer.name == PREVIEW_LAYER or layer.name.startswith(VIEW_PREFIX):
            raise ControllerError("Make a drawing layer active (not the preview or a view "
                                  "layer).")
        return layer

    def core_reference(self, ref_obj):
        """The core.Reference for the reference object's image, rebuilt when it changes."""
        image = image_of(ref_obj)
        if image is None:
            raise ControllerError(f"{ref_obj.name!r} shows no image; set an image empty or "
                                  "image plane as the reference.")
        key = (image.name, tuple(image.size), image.filepath, ref_obj.name)
        if key != self._reference_key:
            try:
                rgba = image_pixels(image)
                self._map = ReferenceMap.from_object(ref_obj)
            except UnusableReference as exc:
                raise ControllerError(str(exc)) from exc
            t0 = time.perf_counter()
            self._core_reference = core.Reference.from_array(rgba)
            self.last_analysis_s = time.perf_counter() - t0
            self._reference_key = key
            self.sessions.clear()
            self.known.clear()
        else:
            self._map = ReferenceMap.from_object(ref_obj)   # the reference may have moved
        return self._core_reference

    # ---- conversion ------------------------------------------------------------------------
    def to_core(self, buf: gpa.StrokeBuffer, local_to_world) -> tuple[list, np.ndarray]:
        """Core strokes (reference pixels) from a drawing buffer; also each point's depth."""
        pix, depth = self._map.pixels_from_local(buf.positions(), local_to_world)
        for name, (data_type, _) in buf.point.items():
            self.attr_types[name] = ("POINT", data_type)
        for name, (data_type, _) in buf.curve.items():
            self.attr_types[name] = ("CURVE", data_type)
        strokes = []
        for s in range(buf.count):
            a, b = buf.offsets[s], buf.offsets[s + 1]
            pts = pix[a:b]
            ok = np.all(np.isfinite(pts), axis=1)
            if not ok.all():
                pts = pts[ok] if ok.any() else np.zeros((1, 2))
            sl = slice(a, b)
            get = lambda n: buf.point[n][1][sl][ok] if n in buf.point else None  # noqa: E731
            extra = {n: v[sl][ok] for n, (_, v) in buf.point.items() if n not in _POINT_FIELDS}
            meta = {n: v[s].copy() for n, (_, v) in buf.curve.items()
                    if n != gpa.KIND_ATTRIBUTE}
            colour = get("vertex_color")
            strokes.append(core.Stroke(
                pts, times=get("delta_time"), radius=get("radius"), opacity=get("opacity"),
                color=None if colour is None else colour.astype(np.float64),
                extra=extra, meta=meta))
        return strokes, depth

    def to_buffer(self, strokes, depth: float, local_to_world, kind: int, *,
                  templates=None, sources=None) -> gpa.StrokeBuffer:
        """A drawing buffer from core strokes (pixels), placed ``depth`` above the plane.

        With ``templates`` (the exemplar strokes) and ``sources`` (which template each
        stroke copies), per-point attributes a stroke shares with its template are written
        with one gather per attribute instead of one array per stroke: 5,000 suggestions
        are then a few milliseconds to write, not tens.
        """
        n = len(strokes)
        sizes = np.array([len(s) for s in strokes], np.int64)
        offsets = np.concatenate([[0], np.cumsum(sizes)])
        pix = np.concatenate([s.points for s in strokes]) if strokes else np.zeros((0, 2))
        pos = self._map.local_from_pixels(pix, depth, local_to_world).astype(np.float32)
        buf = gpa.StrokeBuffer(offsets)
        buf.point["position"] = ("FLOAT_VECTOR", pos)
        if sources is not None and templates is not None and n:
            sources = np.asarray(sources, np.int64)
            t_sizes = np.array([len(t) for t in templates], np.int64)
            t_offsets = np.concatenate([[0], np.cumsum(t_sizes)])
            point_index = (np.repeat(t_offsets[sources] - offsets[:-1], sizes)
                           + np.arange(offsets[-1]))
        else:
            point_index = None

        def column(field: str, default, comps):
            values = [getattr(s, field) for s in strokes]
            if all(v is None for v in values):
                return None
            if point_index is not None:
                shared = [getattr(templates[i], field) for i in sources]
                if all(map(operator.is_, values, shared)):
                    flat = [getattr(t, field) if getattr(t, field) is not None else
                            np.full((len(t), comps) if comps > 1 else len(t), default)
                            for t in templates]
                    return np.concatenate(flat).astype(np.float32)[point_index]
            return np.concatenate([
                np.full((len(s), comps) if comps > 1 else len(s), default, np.float32)
                if v is None else np.asarray(v, np.float32) for s, v in zip(strokes, values)])

        for name, field, default, comps, data_type in (
                ("radius", "radius", 0.01, 1, "FLOAT"),
                ("opacity", "opacity", 1.0, 1, "FLOAT"),
                ("vertex_color", "color", 0.0, 4, "FLOAT_COLOR"),
                ("delta_time", "times", 0.0, 1, "FLOAT")):
            col = column(field, default, comps)
            if col is None and name in ("radius", "opacity"):
                col = np.full(len(pos), default, np.float32)
            if col is not None:
                buf.point[name] = (data_type, col)
        names = set(strokes[0].extra) if strokes else set()
        for name in names:
            domain, data_type = self.attr_types.get(name, ("POINT", None))
            if data_type is None or not all(name in s.extra for s in strokes):
                continue
            if point_index is not None:
                flat = np.concatenate([t.extra[name] for t in templates])
                buf.point[name] = (data_type, flat[point_index])
            else:
                buf.point[name] = (data_type,
                                   np.concatenate([s.extra[name] for s in strokes]))
        names = set(strokes[0].meta) if strokes else set()
        for name in names:
            domain, data_type = self.attr_types.get(name, ("CURVE", None))
            if data_type is None or not all(name in s.meta for s in strokes):
                continue
            if point_index is not None:
                per_template = np.stack([np.asarray(t.meta[name]) for t in templates])
                buf.curve[name] = (data_type, per_template[sources])
            else:
                buf.curve[name] = (data_type,
                                   np.stack([np.asarray(s.meta[name]) for s in strokes]))
        buf.curve[gpa.KIND_ATTRIBUTE] = ("INT", np.full(n, kind, np.int32))
        return buf

    # ---- the watch loop ----------------------------------------------------------------
    def tick(self, *, wait: bool = False) -> str | None:
        """One look at the drawing; returns a short status, or raises ControllerError.

        With ``wait`` (or a synchronous controller) inference finishes before returning
        and its suggestion is written at once.
        """
        import bpy

        obj, ref_obj = self.objects()
        layer = self.watched_layer(obj)
        if layer.lock or layer.hide:
            raise ControllerError(f"The layer {layer.name!r} is locked or hidden; unlock "
                                  "and show it to draw on it.")
        reference = self.core_reference(ref_obj)
        frame = bpy.context.scene.frame_current
        key = (layer.name, frame)
        drawing = drawing_at(layer, frame)
        if drawing is None:
            return "no drawing on this frame"
        l2w = layer_to_world(obj, layer)
        buf = gpa.read_drawing(drawing)
        sigs = gpa.stroke_signatures(buf).tolist()
        kinds = gpa.stroke_kinds(drawing)
        session = self.sessions.get(key)
        new_session = session is None
        if new_session:
            session = core.Autocompleter(reference, auto_colour=self.auto_colour)
            self.sessions[key] = session
            self.known[key] = []
        known = self.known[key]
        present = set(sigs)
        gone = [i for i, s in enumerate(known) if s not in present]
        changed = False
        if gone:
            self._run(lambda: session.remove_strokes(gone))
            self.known[key] = known = [s for s in known if s in present]
            changed = True
        seen = set(known)
        fresh = [i for i, s in enumerate(sigs) if s not in seen]
        if not fresh:
            self._poll_result(obj, layer, frame, l2w)
            return "deleted strokes synced" if changed else None
        strokes, depth = self.to_core(buf.take(fresh), l2w)
        for idx, stroke in zip(fresh, strokes):
            auto = bool(kinds[idx] != gpa.KIND_MANUAL)
            self._run(lambda s=stroke, a=auto: session.add_existing(s, autocompleted=a))
            known.append(sigs[idx])
        # suggestions sit as far in front of the reference as the artist's strokes do
        self.depth[key] = float(np.median(depth)) if len(depth) else 0.0
        last_manual = [idx for idx in fresh if kinds[idx] == gpa.KIND_MANUAL]
        if new_session or not last_manual:
            return "watching"
        return self.request(wait=wait)

    def request(self, *, wait: bool = False, **changes) -> str:
        """Ask for a suggestion from the current history (or regenerate with ``changes``)."""
        obj, ref_obj = self.objects()
        layer = self.watched_layer(obj)
        import bpy

        frame = bpy.context.scene.frame_current
        key = (layer.name, frame)
        session = self.sessions.get(key)
        if session is None:
            raise ControllerError("Nothing has been drawn here yet; draw a few strokes.")
        manual = [s for s, auto in zip(session.history, session.autocompleted) if not auto]
        if manual and not session._on_image(manual[-1]):
            raise ControllerError("The last stroke is off the reference image; draw over "
                                  "the image to get suggestions.")
        with self._lock:
            self._generation += 1
            generation = self._generation

        def job():
            if changes and session.suggestion is not None:
                return generation, session.regenerate(**changes)
            sug = session.suggest()
            if sug is not None and self.params_override:
                sug = session.regenerate(**self.params_override)
            return generation, sug

        self._pending = self._submit(job)
        if wait or self.synchronous:
            self._pending.result()
            self._poll_result(obj, layer, frame, layer_to_world(obj, layer))
            return "suggested" if session.suggestion is not None else "nothing repeats"
        return "thinking"

    def edit(self, change) -> "core.Suggestion":
        """Apply ``change(session) -> Suggestion`` (an edit of the pending suggestion) and
        write the result to the preview layer.  Edits run on the calling thread: they are
        explicit operator calls, not the drawing stream."""
        import bpy

        obj, _ = self.objects()
        layer = self.watched_layer(obj)
        session = self.session(obj)
        if session is None or session.suggestion is None:
            raise ControllerError("There is no suggestion to edit; draw a few similar "
                                  "strokes first.")
        try:
            sug = change(session)
        except ValueError as exc:
            raise ControllerError(str(exc)) from exc
        frame = bpy.context.scene.frame_current
        self.write_suggestion(obj, layer, frame, sug, layer_to_world(obj, layer))
        return sug

    def session(self, obj=None):
        import bpy

        obj = obj or self.objects()[0]
        layer = self.watched_layer(obj)
        return self.sessions.get((layer.name, bpy.context.scene.frame_current))

    def _submit(self, job) -> Future:
        if self._pool is None:
            fut: Future = Future()
            try:
                fut.set_result(job())
            except Exception as exc:           # surfaced by _poll_result, never swallowed
                fut.set_exception(exc)
            return fut
        return self._pool.submit(job)

    def _run(self, fn) -> None:
        # history updates queue on the single worker, in order, without waiting: the main
        # thread never blocks on a running inference
        fut = self._submit(fn)
        if self._pool is None:
            fut.result()

    def _poll_result(self, obj, layer, frame, l2w) -> None:
        fut = self._pending
        if fut is None or not fut.done():
            return
        self._pending = None
        try:
            generation, sug = fut.result()
        except ValueError as exc:
            self.last_error = str(exc)
            raise ControllerError(str(exc)) from exc
        if generation != self._generation:
            return                                     # superseded by a newer stroke
        self.write_suggestion(obj, layer, frame, sug, l2w)

    def write_suggestion(self, obj, layer, frame, sug, l2w) -> int:
        """Replace the preview layer's strokes on ``frame`` with ``sug`` (None clears)."""
        gp = obj.data
        clear_preview(gp, frame)
        if sug is None or not sug.strokes:
            if TARGET_KEY in gp:
                del gp[TARGET_KEY]
            return 0
        preview = preview_layer(gp)
        drawing = drawing_at(preview, frame, create=True)
        # the preview layer shares the watched layer's transform so positions carry over
        preview.translation = layer.translation
        preview.rotation = layer.rotation
        preview.scale = layer.scale
        depth = self.depth.get((layer.name, frame), 0.0)
        session = self.sessions.get((layer.name, frame))
        templates = [session.history[i] for i in sug.exemplar] \
            if session is not None and sug.sources is not None else None
        buf = self.to_buffer(sug.strokes, depth, l2w, gpa.KIND_SUGGESTION,
                             templates=templates, sources=sug.sources)
        gpa.append_strokes(drawing, buf)
        gp[TARGET_KEY] = layer.name
        return buf.count

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None
