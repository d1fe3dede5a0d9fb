"""Property-based fuzzing of the autocomplete session, with hypothesis.  (Long because
one state machine holds every action and the invariants checked after each.)

A state machine plays an artist and a script at once: strokes that repeat and that do
not, near-duplicates, strokes far off the reference, accepting all, part or out of range,
rejecting, regenerating with extreme values, editing the region, bending, erasing and
batch filling, over small crops of the real photographs in ``tests/data`` (64-256 px, so
steps stay fast).  After every step it checks:

- no exception but a ValueError whose message is a sentence, and a refused step changes
  nothing (history, flags, pending suggestion, seed): ``add_stroke`` is atomic;
- the history changes only as documented (a model of it is kept alongside);
- every suggested centroid lies in the suggestion's region and outside the area the
  history covers, to the tolerance of ``tests.robust_checks.COVER_TOLERANCE_PX``;
- no suggestion is one of the history's strokes (by identity or by its points);
- each step is bounded: a watchdog stops one past STEP_SECONDS, the address space is
  capped at MEMORY_HEADROOM beyond what the process held, and each step's peak resident
  memory growth (Linux's VmHWM, reset per step) stays under STEP_MEMORY.

CI runs a fixed, derandomised budget (about a minute); ``--fuzz`` runs a
larger one over ``--fuzz-seeds`` seeds (``python build.py test -- --fuzz``).
"""

from __future__ import annotations

import json
import os
import resource
import signal
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, seed, settings
from hypothesis import strategies as st
from hypothesis.stateful import (RuleBasedStateMachine, initialize, invariant, precondition,
                                 rule, run_state_machine_as_test)

from core import Autocompleter, FillParams, Reference, Stroke
from core.inference import crossing_strokes
from core.limits import MAX_STROKES
from core.session import CROSSING_NOTE
from tests.robust_checks import centroids_in, covered_depth, is_sentence

DATA = Path(__file__).parent / "data"

STEP_SECONDS = 120.0
"""A step running longer than this is a hang (the slowest legitimate step, a 50,000-stroke
fill, takes a few seconds)."""

STEP_MEMORY = 2.0e9
"""Most resident memory one step may add (bytes); a fill at the limits peaks near 0.5 GB."""

MEMORY_HEADROOM = 4.0e9
"""The address space is capped this far beyond what the process held when fuzzing began,
so a runaway allocation fails fast instead of exhausting the machine."""

CI_EXAMPLES, CI_STEPS = 15, 40
FUZZ_EXAMPLES, FUZZ_STEPS = 60, 50


class StepTimeout(BaseException):
    """Raised by the watchdog inside a step that ran past STEP_SECONDS."""


STATS = {"steps": 0, "refused": 0, "suggestions": 0, "suggested_strokes": 0,
         "peak_step_rss_growth_mb": 0.0, "slowest_step_s": 0.0, "worst_cover_margin_px": None,
         "rules": {}}


def _rss_peak_kb() -> int | None:
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def _reset_rss_peak() -> bool:
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


_REFERENCES: list[Reference] = []


def references() -> list[Reference]:
    """Small references: crops of the real photographs, a flat grey and a ramp."""
    if not _REFERENCES:
        coffee = cv2.imread(str(DATA / "coffee.png"))[:, :, ::-1]
        chelsea = cv2.imread(str(DATA / "chelsea.png"))[:, :, ::-1]
        for img, side in [(coffee, 64), (coffee, 128), (chelsea, 96), (chelsea, 160),
                          (coffee, 256)]:
            h, w = img.shape[:2]
            size = (side, max(16, round(side * h / w)))
            _REFERENCES.append(Reference.from_array(cv2.resize(img, size,
                                                               interpolation=cv2.INTER_AREA)))
        _REFERENCES.append(Reference.from_array(np.full((72, 64, 3), 200, np.uint8)))
        ramp = np.tile(np.linspace(0, 255, 128).astype(np.uint8), (112, 1))
        _REFERENCES.append(Reference.from_array(ramp))
        for ref in _REFERENCES:
            ref.analyse()
    return _REFERENCES


# ---- strategies ---------------------------------------------------------------------------
UNIT = st.floats(-0.15, 1.15, allow_nan=False)
EXTREME = st.sampled_from([0.0, -1.0, 1e-300, 1e-9, 0.05, 0.999, 1e9, 1e300, float("nan"),
                           float("inf"), -float("inf"), "5", True, None, 3 + 1j])
SPACING = st.one_of(st.floats(1.0, 40.0), st.floats(0.3, 3.0), EXTREME)
COEFF = st.one_of(st.just(0.0), st.floats(-0.3, 0.3), st.floats(-1e6, 1e6), EXTREME)
RADIUS = st.one_of(st.floats(1.0, 60.0), EXTREME)
SHAPES = st.sampled_from(["dash", "dash", "dot", "curve", "long"])


def make_stroke(shape: str, x: float, y: float, angle: float, length: float) -> Stroke:
    if shape == "dot":
        return Stroke([[x, y]])
    n = {"dash": 4, "curve": 12, "long": 30}[shape]
    t = np.linspace(-0.5, 0.5, n)
    scale = length * (6.0 if shape == "long" else 1.0)
    d = np.array([np.cos(angle), np.sin(angle)])
    pts = np.array([x, y]) + (t * scale)[:, None] * d
    if shape == "curve":
        pts += (np.sin(t * 6.0) * length * 0.3)[:, None] * np.array([-d[1], d[0]])
    return Stroke(pts, radius=np.full(n, 0.02), opacity=np.linspace(1.0, 0.5, n))


class SessionMachine(RuleBasedStateMachine):
    """One Autocompleter, driven as an artist and a script might, checked every step."""

    @initialize(which=st.integers(0, 6), iterations=st.sampled_from([1, 4, 15]),
                session_seed=st.integers(0, 2 ** 31), auto_colour=st.booleans())
    def start(self, which, iterations, session_seed, auto_colour):
        self.ref = references()[which]
        self.h, self.w = self.ref.shape
        self.ac = Autocompleter(self.ref, iterations=iterations, seed=session_seed,
                                auto_colour=auto_colour)
        self.model: list[Stroke] = []
        self.flags: list[bool] = []

    # ---- the step harness -----------------------------------------------------------------
    def step(self, name: str, action, *, expect_refusal: bool = False):
        """Run one action under the watchdog; check a refusal is clean and changes nothing.

        Returns (True, result) on success, (False, None) when refused with a ValueError.
        """
        ac = self.ac
        before = self.snapshot()
        measured = _reset_rss_peak()
        start_kb = _rss_peak_kb()
        t0 = time.perf_counter()
        signal.setitimer(signal.ITIMER_REAL, STEP_SECONDS)
        try:
            result = action()
            ok = True
        except ValueError as exc:
            assert is_sentence(str(exc)), f"{name}: {exc!r} is not a sentence"
            ok, result = False, None
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
        elapsed = time.perf_counter() - t0
        STATS["steps"] += 1
        STATS["slowest_step_s"] = max(STATS["slowest_step_s"], elapsed)
        counts = STATS["rules"].setdefault(name, [0, 0])
        counts[0] += 1
        if measured and start_kb is not None:
            growth = (_rss_peak_kb() - start_kb) * 1024.0
            STATS["peak_step_rss_growth_mb"] = max(STATS["peak_step_rss_growth_mb"],
                                                   growth / 2 ** 20)
            assert growth < STEP_MEMORY, f"{name} grew resident memory by {growth:.3g} B"
        if not ok:
            STATS["refused"] += 1
            counts[1] += 1
            assert self.snapshot() == before, f"refused {name} changed the session"
        else:
            assert not expect_refusal, f"{name} should have been refused"
        return ok, result

    def snapshot(self) -> tuple:
        """Everything a refused step must leave alone, by identity where it matters."""
        ac = self.ac
        sug = ac.suggestion
        return (tuple(id(s) for s in ac.history), tuple(ac.autocompleted), id(sug), ac.seed,
                None if sug is None else (tuple(sug.exemplar), len(sug.strokes),
                                          id(sug.orientation)))

    def manual(self) -> list[int]:
        return [i for i, auto in enumerate(self.flags) if not auto]

    def record_stroke(self, stroke, name):
        ok, sug = self.step(name, lambda: self.ac.add_stroke(stroke))
        if ok:
            self.model.append(stroke)
            self.flags.append(False)
            assert self.ac.suggestion is sug

    # ---- the artist's strokes -------------------------------------------------------------
    @rule(shape=SHAPES, fx=UNIT, fy=UNIT, angle=st.floats(0, 2 * np.pi),
          length=st.floats(1.0, 25.0))
    def draw_new(self, shape, fx, fy, angle, length):
        self.record_stroke(make_stroke(shape, fx * self.w, fy * self.h, angle, length),
                           "draw_new")

    @precondition(lambda self: any(not f for f in self.flags))
    @rule(step=st.floats(1.0, 25.0), along=st.floats(-3.0, 3.0), turn=st.floats(-0.2, 0.2))
    def draw_repeat(self, step, along, turn):
        self.record_stroke(self.repeat(step, along, turn), "draw_repeat")

    @rule(shape=SHAPES, fx=st.floats(0.1, 0.9), fy=st.floats(0.1, 0.9),
          angle=st.floats(0, 2 * np.pi), length=st.floats(2.0, 20.0),
          steps=st.lists(st.floats(1.5, 16.0), min_size=1, max_size=6))
    def draw_hatch(self, shape, fx, fy, angle, length, steps):
        """An artist hatching: a stroke, then a few like it side by side."""
        self.record_stroke(make_stroke(shape, fx * self.w, fy * self.h, angle, length),
                           "draw_hatch")
        for step in steps:
            self.record_stroke(self.repeat(step, 0.0, 0.0), "draw_hatch")

    def repeat(self, step: float, along: float, turn: float) -> Stroke:
        """The newest manual stroke moved ``step`` px sideways and ``along`` px along."""
        last = self.model[self.manual()[-1]]
        d = last.direction
        norm = float(np.hypot(*d))
        d = d / norm if norm > 1e-9 else np.array([1.0, 0.0])
        shift = step * np.array([-d[1], d[0]]) + along * d
        c, s = np.cos(turn), np.sin(turn)
        local = (last.points - last.centroid) @ np.array([[c, s], [-s, c]])
        return last.replace(points=local + last.centroid + shift)

    @precondition(lambda self: any(not f for f in self.flags))
    @rule(offset=st.one_of(st.sampled_from([0.0, 1e-9, 0.05]), st.floats(0.0, 0.6)),
          angle=st.floats(0, 2 * np.pi))
    def draw_duplicate(self, offset, angle):
        last = self.model[self.manual()[-1]]
        shift = offset * np.array([np.cos(angle), np.sin(angle)])
        self.record_stroke(last.replace(points=last.points + shift), "draw_duplicate")

    @rule(coord=st.sampled_from([3e4, -1e6, 1e8, 9.3e18, 1.7e308]), axis=st.integers(0, 1),
          gate=st.integers(0, 2))
    def draw_far(self, coord, axis, gate):
        if gate:
            return                  # a cheap refusal: one draw in three is plenty
        pts = np.array([[10.0, 10.0], [14.0, 18.0]])
        pts[1, axis] = coord
        ok, stroke = self.step("draw_far_stroke", lambda: Stroke(pts))
        if ok:
            # within Stroke's absolute limit, the session's reach refuses it
            self.step("draw_far", lambda: self.ac.add_stroke(stroke), expect_refusal=True)

    # ---- accept / reject ------------------------------------------------------------------
    @precondition(lambda self: self.ac.suggestion is not None)
    @rule()
    def accept_all(self):
        strokes = list(self.ac.suggestion.strokes)
        ok, new = self.step("accept_all", self.ac.accept)
        assert ok
        assert new == list(range(len(self.model), len(self.model) + len(strokes)))
        self.model += strokes
        self.flags += [True] * len(strokes)

    @precondition(lambda self: self.ac.suggestion is not None)
    @rule(data=st.data())
    def accept_part(self, data):
        n = len(self.ac.suggestion.strokes)
        chosen = data.draw(st.lists(st.integers(0, max(n - 1, 0)), max_size=12)) if n else []
        strokes = list(self.ac.suggestion.strokes)
        ok, _ = self.step("accept_part", lambda: self.ac.accept(chosen))
        assert ok
        picked = [strokes[i] for i in sorted(set(chosen))]
        self.model += picked
        self.flags += [True] * len(picked)

    @precondition(lambda self: self.ac.suggestion is not None)
    @rule(bad=st.sampled_from(["past", "negative", "float", "nan", "none", "scalar"]))
    def accept_out_of_range(self, bad):
        n = len(self.ac.suggestion.strokes)
        indices = {"past": [n], "negative": [-1], "float": [0.5], "nan": [float("nan")],
                   "none": [None], "scalar": 3}[bad]
        self.step("accept_out_of_range", lambda: self.ac.accept(indices), expect_refusal=True)

    @precondition(lambda self: self.ac.suggestion is not None)
    @rule()
    def reject(self):
        self.step("reject", self.ac.reject)
        assert self.ac.suggestion is None

    # ---- edits ----------------------------------------------------------------------------
    def edit(self, name, action):
        ok, sug = self.step(name, action)
        if ok:
            assert self.ac.suggestion is sug
        return ok

    @precondition(lambda self: self.ac.suggestion is not None)
    @rule(spacing=st.one_of(st.none(), SPACING), lc=st.one_of(st.none(), COEFF),
          gc=st.one_of(st.none(), COEFF), follow=st.one_of(st.none(), st.booleans()),
          new_seed=st.one_of(st.none(), st.integers(-3, 2 ** 40)))
    def regenerate(self, spacing, lc, gc, follow, new_seed):
        changes = {k: v for k, v in dict(spacing=spacing, lightness_coeff=lc,
                                         gradient_coeff=gc, follow_flow=follow).items()
                   if v is not None}
        self.edit("regenerate", lambda: self.ac.regenerate(seed=new_seed, **changes))

    @precondition(lambda self: self.ac.suggestion is not None)
    @rule(points=st.lists(st.tuples(UNIT, UNIT), min_size=0, max_size=6),
          mode=st.sampled_from(["new", "add", "subtract", "xor"]))
    def edit_region(self, points, mode):
        anchors = [[fx * self.w, fy * self.h] for fx, fy in points]
        self.edit("edit_region", lambda: self.ac.edit_region(anchors, mode))

    @precondition(lambda self: self.ac.suggestion is not None)
    @rule(width=st.one_of(st.floats(-5.0, 40.0), EXTREME))
    def expand_region(self, width):
        self.edit("expand_region", lambda: self.ac.expand_region(width))

    @precondition(lambda self: self.ac.suggestion is not None)
    @rule(kind=st.sampled_from(["box", "box", "empty", "full", "nan", "shape", "none",
                                "floats"]),
          box=st.tuples(UNIT, UNIT, UNIT, UNIT))
    def set_region(self, kind, box):
        self.edit("set_region", lambda: self.ac.set_region(self.mask(kind, box)))

    def mask(self, kind, box):
        h, w = self.h, self.w
        if kind == "none":
            return None
        if kind == "shape":
            return np.ones((h + 1, w), bool)
        if kind == "nan":
            return np.full((h, w), np.nan)
        mask = np.zeros((h, w), float if kind == "floats" else bool)
        if kind == "full":
            mask[:] = 1
        elif kind in ("box", "floats"):
            x0, x1 = sorted((box[0] * w, box[2] * w))
            y0, y1 = sorted((box[1] * h, box[3] * h))
            mask[max(int(y0), 0):max(int(y1) + 1, 0), max(int(x0), 0):max(int(x1) + 1, 0)] = 1
        return mask

    @precondition(lambda self: self.ac.suggestion is not None)
    @rule(points=st.lists(st.tuples(st.floats(-2.0, 3.0), st.floats(-2.0, 3.0)),
                          min_size=1, max_size=5),
          radius=RADIUS)
    def bend_orientation(self, points, radius):
        line = [[fx * self.w, fy * self.h] for fx, fy in points]
        before = self.ac.suggestion
        ok = self.edit("bend_orientation", lambda: self.ac.bend_orientation(line, radius))
        if ok:
            # bending turns strokes about their centres: none moves
            after = self.ac.suggestion
            assert len(after.strokes) == len(before.strokes)
            for a, b in zip(after.strokes, before.strokes):
                assert np.allclose(a.centroid, b.centroid, atol=1e-6)

    @precondition(lambda self: self.ac.suggestion is None)
    @rule(action=st.sampled_from(["regenerate", "edit_region", "expand_region", "set_region",
                                  "bend_orientation", "accept", "accept_part"]),
          gate=st.integers(0, 3))
    def edit_without_suggestion(self, action, gate):
        """Every edit of a suggestion is refused, with a sentence, when there is none."""
        if gate:
            return                  # a cheap refusal: one draw in four is plenty
        call = {"regenerate": lambda: self.ac.regenerate(spacing=5.0),
                "edit_region": lambda: self.ac.edit_region([[1, 1], [9, 1], [5, 9]]),
                "expand_region": lambda: self.ac.expand_region(3.0),
                "set_region": lambda: self.ac.set_region(np.ones(self.ref.shape, bool)),
                "bend_orientation": lambda: self.ac.bend_orientation([[0, 0], [9, 9]], 4.0),
                "accept": self.ac.accept,
                "accept_part": lambda: self.ac.accept([0])}[action]
        self.step("edit_without_suggestion", call, expect_refusal=True)

    @precondition(lambda self: len(self.model) > 0)
    @rule(data=st.data(), out_of_range=st.integers(0, 7))
    def remove_strokes(self, data, out_of_range):
        n = len(self.model)
        chosen = data.draw(st.lists(st.integers(0, n - 1), max_size=4))
        if out_of_range == 0:
            chosen = chosen + [data.draw(st.sampled_from([n, n + 5, -1]))]
        if any(not 0 <= i < n for i in chosen):
            self.step("remove_out_of_range", lambda: self.ac.remove_strokes(chosen),
                      expect_refusal=True)
            return
        pending = self.ac.suggestion
        kept_indices = [] if pending is None else list(pending.exemplar)
        kept_exemplar = [self.model[i] for i in kept_indices]
        ok, _ = self.step("remove_strokes", lambda: self.ac.remove_strokes(chosen))
        assert ok
        gone = set(chosen)
        self.model = [s for i, s in enumerate(self.model) if i not in gone]
        self.flags = [f for i, f in enumerate(self.flags) if i not in gone]
        if pending is not None and not gone & set(kept_indices):
            assert self.ac.suggestion is pending
            assert all(self.model[i] is s for i, s in zip(pending.exemplar, kept_exemplar))
        elif pending is not None:
            assert self.ac.suggestion is None

    @precondition(lambda self: len(self.model) > 0)
    @rule(data=st.data(), spacing=SPACING, lc=st.one_of(st.just(0.0), COEFF),
          follow=st.booleans(), kind=st.sampled_from(["box", "box", "full", "empty", "nan"]),
          box=st.tuples(UNIT, UNIT, UNIT, UNIT))
    def batch_fill(self, data, spacing, lc, follow, kind, box):
        n = len(self.model)
        count = data.draw(st.integers(1, min(n, 60)))
        chosen = data.draw(st.lists(st.integers(0, n - 1), min_size=count, max_size=count))

        def fill():
            return self.ac.batch_fill(chosen, self.mask(kind, box),
                                      FillParams(spacing, lc, 0.0, follow))

        self.edit("batch_fill", fill)

    # ---- invariants -------------------------------------------------------------------------
    @invariant()
    def history_is_as_documented(self):
        if not hasattr(self, "ac"):
            return
        assert len(self.ac.history) == len(self.model)
        assert all(a is b for a, b in zip(self.ac.history, self.model))
        assert self.ac.autocompleted == self.flags

    @invariant()
    def suggestion_is_inside_its_region_and_off_the_artists_strokes(self):
        if not hasattr(self, "ac") or self.ac.suggestion is None:
            return
        sug = self.ac.suggestion
        STATS["suggestions"] += 1
        STATS["suggested_strokes"] += len(sug.strokes)
        assert len(sug.strokes) <= MAX_STROKES * 1.1
        assert all(0 <= i < len(self.model) for i in sug.exemplar)
        assert sug.region.shape == self.ref.shape and not (sug.region & ~sug.inferred_region).any()
        assert centroids_in(sug.region, sug.strokes).all()
        history = {id(s) for s in self.model}
        shapes = {s.points.tobytes() for s in self.model}
        for s in sug.strokes:
            assert id(s) not in history and s.points.tobytes() not in shapes
            assert np.all(np.isfinite(s.points))
        key = (id(sug), len(sug.strokes), tuple(id(s) for s in self.model))
        if getattr(self, "_checked", None) == key:
            return                  # the same suggestion over the same history: done
        self._checked = key
        # a gesture turns strokes about their centres and bends the frame: the centres
        # were checked against the strokes the fill kept off, which the bent frame would
        # sort into crossing and not crossing differently (a fuzz walk found one 2.9 px
        # "too deep" after a bend, its centres unmoved)
        centres = np.array([st.centroid for st in sug.strokes]).reshape(-1, 2)
        last = getattr(self, "_centres_checked", None)
        if last is not None and last[0] == key[1:] and np.allclose(last[1], centres,
                                                                   rtol=0, atol=1e-6):
            return                  # turned about its centres (to rounding)
        self._centres_checked = key[1:], centres
        kept = self.model
        if any(n.startswith(CROSSING_NOTE) for n in sug.notes):
            # laid across earlier hatching, which it does not avoid: off its own
            across = crossing_strokes(self.model, [self.model[i] for i in sug.exemplar],
                                      sug.orientation)
            own = set(sug.exemplar)
            kept = [s for i, (s, c) in enumerate(zip(self.model, across))
                    if not c or i in own]
        depth = covered_depth(kept, sug, self.ref)
        if len(depth):
            worst = float(depth.min())
            prev = STATS["worst_cover_margin_px"]
            STATS["worst_cover_margin_px"] = worst if prev is None else min(prev, worst)
            assert worst >= 0, f"a suggestion sits {-worst:.2f} px too deep in covered area"


def _alarm(signum, frame):
    raise StepTimeout(f"a step ran longer than {STEP_SECONDS:.0f} s")


def run_fuzz(machine_seed: int | None, examples: int, steps: int, derandomize: bool):
    """Run the machine with the watchdog and the address-space cap in place."""
    old_handler = signal.signal(signal.SIGALRM, _alarm)
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    with open("/proc/self/statm") as statm:
        held = int(statm.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    cap = int(held + MEMORY_HEADROOM)
    if hard != resource.RLIM_INFINITY:
        cap = min(cap, hard)
    resource.setrlimit(resource.RLIMIT_AS, (cap, hard))
    machine = SessionMachine if machine_seed is None else seed(machine_seed)(
        type(f"SessionMachineSeed{machine_seed}", (SessionMachine,), {}))
    try:
        run_state_machine_as_test(machine, settings=settings(
            max_examples=examples, stateful_step_count=steps, deadline=None,
            database=None, derandomize=derandomize, print_blob=True,
            phases=[Phase.explicit, Phase.reuse, Phase.generate, Phase.shrink],
            suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                   HealthCheck.filter_too_much]))
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))
        signal.signal(signal.SIGALRM, old_handler)


def test_fuzz_the_session(request):
    """CI: a fixed, derandomised budget.  With --fuzz: more examples, over several seeds."""
    if not request.config.getoption("--fuzz"):
        run_fuzz(None, CI_EXAMPLES, CI_STEPS, derandomize=True)
        print(json.dumps(STATS))
        assert STATS["steps"] > CI_EXAMPLES * 5 and STATS["suggestions"] > 0
        return
    seeds = [int(s) for s in request.config.getoption("--fuzz-seeds").split(",")]
    examples = request.config.getoption("--fuzz-examples") or FUZZ_EXAMPLES
    report = {"seeds": seeds, "examples_per_seed": examples, "max_steps_per_example": FUZZ_STEPS,
              "per_seed": []}
    t0 = time.perf_counter()
    for s in seeds:
        start = STATS["steps"]
        run_fuzz(s, examples, FUZZ_STEPS, derandomize=False)
        report["per_seed"].append({"seed": s, "steps": STATS["steps"] - start})
    report.update({k: v for k, v in STATS.items()})
    report["failures"] = 0                      # reached only when every seed passed
    report["wall_s"] = time.perf_counter() - t0
    report["process_peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    out = request.config.getoption("--fuzz-report")
    if out:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        Path(out).write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps(report, indent=2))
