"""A randomised artist: hundreds of steps of drawing, watching, accepting, undoing, saving,
reloading, disabling... checking after every step that the artist's strokes are exactly
what they should be and that each preview shows its record's pending suggestion.

Two seeds of 200 steps run in CI; ``python build.py test -- --fuzz`` runs a long one.
The model of the artist's strokes is kept here, independently of the add-on: per layer
and keyframe, the positions of every stroke the artist drew and did not erase.
"""

from __future__ import annotations

import copy
import os

import numpy as np
import pytest

pytestmark = pytest.mark.blender

bpy = pytest.importorskip("bpy")

from autostroke_addon import actions, live  # noqa: E402
from autostroke_addon import gp_adapter as gpa  # noqa: E402
from autostroke_addon.live import ControllerError, preview_layer_name  # noqa: E402
from fixtures.blender_scene import Artist, make_scene  # noqa: E402
from fixtures.scenes import line_stroke  # noqa: E402

LAYERS = ("Lines", "B")
FRAMES = (1, 5, 9)
SHORT_STEPS, SHORT_SEEDS = 200, (0, 1)
LONG_STEPS = int(os.environ.get("AUTOSTROKE_FUZZ_STEPS", "2000"))


class Model:
    """What the artist's own strokes should be: per (layer, keyframe), stroke positions."""

    def __init__(self):
        self.strokes: dict[tuple[str, int], list[np.ndarray]] = {}

    def copy(self) -> "Model":
        return copy.deepcopy(self)


def manual_strokes(drawing) -> list[np.ndarray]:
    buf = gpa.read_drawing(drawing)
    kinds = gpa.stroke_kinds(drawing)
    pos = buf.positions()
    return [pos[a:b].copy() for a, b, k in zip(buf.offsets[:-1], buf.offsets[1:], kinds)
            if k == gpa.KIND_MANUAL]


class Walk:
    def __init__(self, seed: int, tmp_path):
        self.rng = np.random.default_rng(seed)
        self.tmp = tmp_path
        obj, layer, *_ = make_scene(bpy, tmp_path)
        b = obj.data.layers.new("B")
        b.frames.new(1)
        obj.data.layers.active = layer
        self.artist = Artist(bpy, obj).start()
        self.model = Model()
        self.model.strokes[("Lines", 1)] = []
        self.model.strokes[("B", 1)] = []
        self.undo_states: list[Model] = []
        self.redo_states: list[Model] = []
        self.steps: list[str] = []
        self.push("start")

    # ---- helpers ---------------------------------------------------------------------
    @property
    def obj(self):
        return self.artist.obj

    def key(self):
        layer = self.obj.data.layers.active
        kf = layer.get_frame_at(bpy.context.scene.frame_current)
        return (layer.name, kf.frame_number) if kf is not None else None

    def push(self, name: str) -> None:
        bpy.ops.ed.undo_push(message=name)
        self.undo_states.append(self.model.copy())
        self.redo_states.clear()
        # Blender keeps this many steps (and the initial state); older ones are gone
        del self.undo_states[:-bpy.context.preferences.edit.undo_steps]

    def operator(self, name: str, **kwargs) -> None:
        """An operator the artist presses: it may refuse with a sentence, never more."""
        try:
            getattr(bpy.ops.autostroke, name)(**kwargs)
        except RuntimeError as exc:
            text = str(exc)
            assert "Traceback" not in text and "Python script error" not in text, text
        else:
            pass

    # ---- steps ----------------------------------------------------------------------
    def draw(self) -> None:
        key = self.key()
        layer = self.obj.data.layers.active
        if key is None or layer.lock or layer.hide:
            return
        rng = self.rng
        if rng.random() < 0.7:                          # a hatch: repeats
            start = rng.uniform(60, 200, 2)
            angle = rng.choice([np.pi / 4, 0.0, 1.2])
            count = int(rng.integers(1, 4))
            strokes = [line_stroke(start + k * 6.0 * np.array([-np.sin(angle), np.cos(angle)]),
                                   angle, 10) for k in range(count)]
        else:                                           # a scribble that repeats nothing
            strokes = [line_stroke(rng.uniform(0, 256, 2), rng.uniform(0, np.pi),
                                   rng.uniform(3, 60), int(rng.integers(2, 12)))]
        for stroke in strokes:
            self.artist.draw([stroke])
            drawing = gpa.drawing_at(layer, bpy.context.scene.frame_current)
            self.model.strokes.setdefault(key, []).append(
                gpa.read_drawing(drawing).take([gpa.stroke_count(drawing) - 1]).positions()
                .copy())
            self.artist.tick()
        self.push("draw")

    def erase(self) -> None:
        key = self.key()
        if key is None:
            return
        drawing = gpa.drawing_at(self.obj.data.layers[key[0]], key[1])
        kinds = gpa.stroke_kinds(drawing)
        if not len(kinds):
            return
        doomed = self.rng.choice(len(kinds), size=min(len(kinds), int(self.rng.integers(1, 4))),
                                 replace=False)
        manual_order = np.cumsum(kinds == gpa.KIND_MANUAL) - 1
        gone = sorted(int(manual_order[i]) for i in doomed if kinds[i] == gpa.KIND_MANUAL)
        gpa.remove_strokes(drawing, doomed)
        bpy.context.view_layer.update()
        kept = self.model.strokes[key]
        self.model.strokes[key] = [s for i, s in enumerate(kept) if i not in set(gone)]
        self.push("erase")

    def accept(self) -> None:
        if self.rng.random() < 0.5:
            self.operator("accept")
        else:
            preview = self.artist.preview()
            if preview is not None and gpa.stroke_count(preview):
                gpa.select_strokes(preview, self.rng.random(gpa.stroke_count(preview)) < 0.3)
            self.operator("accept_selected")
        self.push("accept")

    def reject(self) -> None:
        self.operator("reject")
        self.push("reject")

    def slider(self) -> None:
        self.obj.autostroke.spacing = float(self.rng.uniform(3.0, 20.0))
        self.artist.tick()

    def edit(self) -> None:
        if self.rng.random() < 0.5:
            self.operator("expand_region", width=float(self.rng.uniform(0, 12)))
        else:
            corners = self.rng.uniform(20, 236, (4, 2))
            self.operator("edit_region", mode=str(self.rng.choice(["NEW", "ADD", "SUBTRACT"])),
                          points=[{"name": "", "co": tuple(map(float, c))} for c in corners])
        self.push("edit")

    def undo(self) -> None:
        if len(self.undo_states) < 2:
            return
        bpy.ops.ed.undo()
        self.redo_states.append(self.undo_states.pop())
        self.model = self.undo_states[-1].copy()

    def redo(self) -> None:
        if not self.redo_states:
            return
        bpy.ops.ed.redo()
        state = self.redo_states.pop()
        self.undo_states.append(state)
        self.model = state.copy()

    def frame(self) -> None:
        frame = int(self.rng.choice(FRAMES))
        layer = self.obj.data.layers.active
        if self.rng.random() < 0.3 and frame not in {f.frame_number for f in layer.frames}:
            layer.frames.new(frame)
            self.model.strokes[(layer.name, frame)] = []
            self.push("keyframe")
        bpy.context.scene.frame_set(frame)

    def switch_layer(self) -> None:
        name = str(self.rng.choice(LAYERS))
        self.obj.data.layers.active = self.obj.data.layers[name]

    def lock_or_hide(self) -> None:
        layer = self.obj.data.layers.active
        attr = "lock" if self.rng.random() < 0.5 else "hide"
        setattr(layer, attr, True)
        try:
            self.artist.tick()
        except ControllerError as exc:                 # the watcher's own report
            assert "locked or hidden" in str(exc)
        setattr(layer, attr, False)

    def save_and_reload(self) -> None:
        path = str(self.tmp / "walk.blend")
        bpy.ops.wm.save_as_mainfile(filepath=path)
        bpy.ops.wm.open_mainfile(filepath=path)
        bpy.context.view_layer.objects.active = bpy.data.objects["Drawing"]
        self.artist = Artist(bpy, bpy.data.objects["Drawing"]).start()
        self.undo_states = []
        self.push("loaded")            # a loaded file starts a new undo history

    def disable_and_enable(self) -> None:
        import autostroke_addon

        autostroke_addon.unregister()
        autostroke_addon.register()
        self.artist.start()

    STEPS = (("draw", 6), ("erase", 1), ("accept", 2), ("reject", 1), ("slider", 1),
             ("edit", 1), ("undo", 1), ("redo", 1), ("frame", 1), ("switch_layer", 1),
             ("lock_or_hide", 1), ("save_and_reload", 0.3), ("disable_and_enable", 0.3))

    def step(self) -> None:
        names = [n for n, _ in self.STEPS]
        weights = np.array([w for _, w in self.STEPS], float)
        name = str(self.rng.choice(names, p=weights / weights.sum()))
        self.steps.append(name)
        getattr(self, name)()
        self.artist.settle()
        self.check()

    # ---- invariants ------------------------------------------------------------------
    def check(self) -> None:
        context = f"after steps {self.steps[-8:]}"
        gp = self.obj.data
        for (layer_name, frame), expected in self.model.strokes.items():
            layer = gp.layers[layer_name]
            drawings = [f.drawing for f in layer.frames if f.frame_number == frame]
            assert drawings, f"keyframe {frame} of {layer_name} is gone {context}"
            actual = manual_strokes(drawings[0])
            assert len(actual) == len(expected), f"{layer_name}@{frame} {context}"
            for a, e in zip(actual, expected):
                np.testing.assert_array_equal(a, e, err_msg=f"{layer_name}@{frame} {context}")
        ctl = live.existing_controller(self.obj)
        for layer in gp.layers:
            if live.is_helper_layer(layer.name):
                continue
            preview = gp.layers.get(preview_layer_name(layer.name))
            for f in layer.frames:
                record = ctl.records.get((layer.name, f.frame_number)) if ctl else None
                if record is None or record.stale:
                    continue
                shown = [p.drawing for p in (preview.frames if preview else [])
                         if p.frame_number == f.frame_number]
                n = gpa.stroke_count(shown[0]) if shown else 0
                want = len(record.pending.suggestion) if record.pending is not None else 0
                assert n == want, f"preview of {layer.name}@{f.frame_number} {context}"
                if n:
                    kinds = gpa.stroke_kinds(shown[0])
                    assert (kinds == gpa.KIND_SUGGESTION).all()


def run_walk(seed: int, steps: int, tmp_path) -> Walk:
    walk = Walk(seed, tmp_path)
    for _ in range(steps):
        walk.step()
    return walk


@pytest.mark.parametrize("seed", SHORT_SEEDS)
def test_a_random_artist_never_loses_a_stroke(bpy_clean, tmp_path, seed):
    walk = run_walk(seed, SHORT_STEPS, tmp_path)
    assert len(walk.steps) == SHORT_STEPS
    assert sum(len(v) for v in walk.model.strokes.values()) > 0
    accepted = sum(int((gpa.stroke_kinds(f.drawing) == gpa.KIND_AUTOCOMPLETED).sum())
                   for layer in walk.obj.data.layers for f in layer.frames)
    assert accepted > 0                        # the walk went through suggestions too


def test_a_long_random_artist(bpy_clean, tmp_path, request):
    if not request.config.getoption("--fuzz", default=False):
        pytest.skip("the long walk runs with `python build.py test -- --fuzz`")
    import resource

    walk = run_walk(12345, LONG_STEPS, tmp_path)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"\nlong walk: {len(walk.steps)} steps, peak RSS {peak:.0f} MiB, "
          f"{sum(len(v) for v in walk.model.strokes.values())} artist strokes at the end")
