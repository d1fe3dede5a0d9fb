"""Core at scale: bounded caches, long histories, big references.  Timings live in
bench/bench_scale.py; these tests check the behaviour the figures rely on."""

from __future__ import annotations

import numpy as np
import pytest

import core.reference as reference_module
from core import Autocompleter, Reference
from fixtures.scenes import hatch_row, line_stroke


def square_reference(size: int = 600, shade: int = 0) -> Reference:
    img = np.full((size, size, 3), 210, np.uint8)
    img[44:size - 44, 44:size - 44] = (70, 110, 170)
    img[0, 0] = (shade, 0, 0)                           # a content the caches have not seen
    return Reference.from_array(img)


def test_box_maps_stay_under_their_budget_after_many_regenerates(monkeypatch):
    ref = square_reference(shade=11)
    sizes = list(range(14, 31, 2))
    # maps are kept on a grid tied to the box: a larger box takes fewer bytes
    other = square_reference(shade=10)
    size_bytes = {size: other.box_mean_lab(size).nbytes for size in sizes}
    budget = 2 * size_bytes[14]
    # the newest maps that fit the budget, and no older one with them
    kept = []
    for size in reversed(sizes):
        if sum(size_bytes[k] for k in kept) + size_bytes[size] > budget:
            break
        kept.insert(0, size)
    assert 2 < len(kept) < len(sizes)
    monkeypatch.setattr(reference_module, "BOX_CACHE_BYTES", budget)
    ac = Autocompleter(ref, iterations=2)
    # dashes half the spacing long: spaced alike in every direction, every fill reads a map
    for s in hatch_row((120, 90), np.pi / 4, 4, 14.0, 7.0):
        ac.add_stroke(s)
    assert ac.suggestion is not None
    for spacing in sizes:
        ac.regenerate(spacing=float(spacing))
        assert ref.box_cache_bytes <= budget
    cache = ref.__dict__["_box_cache"]
    # the newest sizes are kept, and a kept map is the same one the fill read
    assert list(cache) == kept
    assert ref.box_mean_lab(30) is cache[30]


def test_an_evicted_box_map_is_computed_again_the_same(monkeypatch):
    ref = square_reference(shade=12)
    monkeypatch.setattr(reference_module, "BOX_CACHE_BYTES", ref.box_mean_lab(5).nbytes)
    ref.__dict__["_box_cache"].clear()
    first = ref.box_mean_lab(9).grid.copy()
    ref.box_mean_lab(5)
    assert list(ref.__dict__["_box_cache"]) == [5]       # one map fits: 9 went out
    np.testing.assert_array_equal(ref.box_mean_lab(9).grid, first)


def test_a_new_box_map_is_made_after_the_old_ones_are_evicted(monkeypatch):
    ref = square_reference(shade=13)
    monkeypatch.setattr(reference_module, "BOX_CACHE_BYTES", 2 * ref.box_mean_lab(1).nbytes)
    ref.__dict__["_box_cache"].clear()
    held = []
    real_blur = reference_module.cv2.blur

    def recording_blur(src, ksize, **kwargs):
        held.append(list(ref.__dict__["_box_cache"]))
        return real_blur(src, ksize, **kwargs)

    monkeypatch.setattr(reference_module.cv2, "blur", recording_blur)
    monkeypatch.setattr(reference_module.analysis, "STRIP_PIXELS", 1 << 24)   # one strip
    for size in (1, 2, 3):                  # kept at every pixel: the same bytes each
        ref.box_mean_lab(size)
    # room for two maps: while the third is made (it is cached before its strips are
    # blurred) only one older map is held
    assert held == [[1], [1, 2], [2, 3]]
    assert list(ref.__dict__["_box_cache"]) == [2, 3]


def test_the_reference_cache_is_bounded_by_bytes(monkeypatch):
    monkeypatch.setattr(reference_module, "_CACHE", reference_module.OrderedDict())
    first = square_reference(300, shade=1).analyse()
    budget = int(2.5 * first.nbytes)
    monkeypatch.setattr(reference_module, "CACHE_BYTES", budget)
    refs = [first] + [square_reference(300, shade=k).analyse() for k in range(2, 6)]
    # features are computed after a reference enters the cache: the next look-up trims
    assert square_reference(300, shade=5) is refs[-1]
    assert reference_module.cached_bytes() <= budget
    # the two newest stay shared, the oldest were dropped and are built afresh
    assert square_reference(300, shade=5) is refs[-1]
    assert square_reference(300, shade=4) is refs[-2]
    assert square_reference(300, shade=1) is not first


def test_the_newest_reference_stays_cached_whatever_its_size(monkeypatch):
    monkeypatch.setattr(reference_module, "_CACHE", reference_module.OrderedDict())
    monkeypatch.setattr(reference_module, "CACHE_BYTES", 1)
    ref = square_reference(200, shade=7)
    assert square_reference(200, shade=7) is ref


def history_session(far: int, near: int, shade: int, length: float = 7.0) -> Autocompleter:
    """A session on a 600 px square with ``far`` accepted dashes below the square and
    ``near`` dashes across its corner (and the border), then a 4-stroke hatch inside of
    strokes ``length`` px long (7 px, half the spacing: spaced alike every way)."""
    ref = square_reference(900, shade=shade)
    ac = Autocompleter(ref, iterations=4)
    rng = np.random.default_rng(3)
    for x, y, a in zip(rng.uniform(10, 890, far), rng.uniform(888, 896, far),
                       rng.uniform(0, np.pi, far)):
        ac.add_existing(line_stroke((x, y), a, 6.0, 4), autocompleted=True)
    # long strokes whose centres lie outside the square but which cross into it
    for k in range(near):
        ac.add_existing(line_stroke((30 + 12 * k, 300), np.pi / 2, 90.0, 6),
                        autocompleted=True)
    ac.accepted_upto = 0
    for s in hatch_row((120, 90), np.pi / 4, 4, 14.0, length):
        ac.add_existing(s)
    return ac


@pytest.mark.parametrize("length", [7.0, 22.4])
def test_a_long_history_gives_the_fill_the_whole_history_gives(monkeypatch, length):
    ac = history_session(far=300, near=6, shade=21, length=length)
    sug = ac.suggest()
    exemplar = [ac.history[i] for i in sug.exemplar]
    seen = ac._existing_near(sug.inferred_region, sug.params.spacing, exemplar)
    if length < 14:
        assert 6 + 4 <= len(seen) < len(ac.history) / 2  # most far dashes were left out
    monkeypatch.setattr(Autocompleter, "_existing_near",
                        lambda self, region, radius, exemplar: self.history)
    whole = ac.suggest()
    assert len(sug.strokes) == len(whole.strokes) > 500
    for a, b in zip(sug.strokes, whole.strokes):
        np.testing.assert_array_equal(a.points, b.points)


def test_history_boxes_follow_appends_removals_and_edits():
    ac = history_session(far=50, near=0, shade=22)

    def assert_boxes_are_the_strokes():
        low, high = ac._extents.of(ac.history)
        np.testing.assert_array_equal(low, [s.points.min(axis=0) for s in ac.history])
        np.testing.assert_array_equal(high, [s.points.max(axis=0) for s in ac.history])

    assert_boxes_are_the_strokes()
    ac.add_existing(line_stroke((400, 400), 0.0, 20.0, 5))          # appended
    assert_boxes_are_the_strokes()
    ac.remove_strokes([0, 1])                                        # a new list
    ac.history[3] = line_stroke((100, 100), 0.0, 30.0, 5)
    assert_boxes_are_the_strokes()
    ac.history[-1] = line_stroke((300, 200), 1.0, 40.0, 5)           # the newest redrawn
    assert_boxes_are_the_strokes()
    del ac.history[-3:], ac.autocompleted[-3:]                       # cut, then grown back
    for k in range(4):
        ac.add_existing(line_stroke((200 + 9 * k, 500), 0.3, 25.0, 5))
    assert_boxes_are_the_strokes()
    ac.history.insert(0, line_stroke((10, 10), 0.0, 8.0, 5))         # edited in front
    ac.autocompleted.insert(0, True)
    assert_boxes_are_the_strokes()


@pytest.mark.parametrize("collecting", [True, False])
def test_rebuild_leaves_the_garbage_collector_as_it_found_it(collecting):
    import gc
    from core.stroke import rebuild_strokes
    ex = hatch_row((100, 100), 0.7, 3, 8.0, 14.0)
    was = gc.isenabled()
    try:
        gc.enable() if collecting else gc.disable()
        out = rebuild_strokes(ex, np.array([0, 2, 1, 2]), np.zeros(4), np.full((4, 2), 50.0))
        assert gc.isenabled() == collecting
    finally:
        gc.enable() if was else gc.disable()
    assert [len(s) for s in out] == [len(ex[0]), len(ex[2]), len(ex[1]), len(ex[2])]
    np.testing.assert_allclose(out[1].centroid, [50.0, 50.0])


def test_a_fill_at_the_stroke_limit_keeps_the_fine_voronoi_grid(monkeypatch):
    import core.synthesis_steps as synthesis_module
    from core import synthesize_detailed
    from fixtures.scenes import hatch_disk_scene
    steps = []
    real = synthesis_module.VoronoiRaster

    def recording(region, density, step, metric=None, bounds=None):
        steps.append(step)
        return real(region, density, step, metric, bounds)

    monkeypatch.setattr(synthesis_module, "VoronoiRaster", recording)
    spacing = 4.0
    ref, region, exemplar = hatch_disk_scene(45_000, spacing)
    res = synthesize_detailed(exemplar, ref, region, radius=spacing, iterations=0)
    assert len(res.strokes) > 40_000
    assert steps == [pytest.approx(spacing / synthesis_module.VORONOI_STEPS_PER_SPACING)]


def test_a_fork_during_the_lab_table_warm_up_waits_for_it():
    import subprocess
    import sys
    from pathlib import Path
    # a slow stand-in for the first Lab conversion, so the fork lands while it runs
    script = """
import os, sys, time, cv2
sys.path.insert(0, sys.argv[1])
real, built = cv2.cvtColor, []
def slow(*args, **kwargs):
    time.sleep(0.5)
    built.append(1)
    return real(*args, **kwargs)
cv2.cvtColor = slow
import core.reference
pid = os.fork()
if pid == 0:
    os._exit(0 if built else 3)
print(os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]))
"""
    root = str(Path(__file__).resolve().parents[1])
    done = subprocess.run([sys.executable, "-c", script, root], capture_output=True,
                          text=True, timeout=120, check=True)
    assert done.stdout.split() == ["0"]


def test_a_box_map_made_in_strips_is_the_whole_images_blur_on_its_grid(monkeypatch):
    import cv2
    img = cv2.imread(str(reference_module.Path(__file__).parent / "data" / "chelsea.png"))
    ref = Reference.from_array(np.ascontiguousarray(img[:, :, ::-1]))
    monkeypatch.setattr(reference_module.analysis, "STRIP_PIXELS", 4 * ref.shape[1] * 9)
    box = ref.box_mean_lab(11)                      # strips of 9 grid rows, 5 px apart
    assert box.stride == 5 and box.grid.dtype == np.float16
    whole = cv2.blur(ref.lab, (11, 11), borderType=cv2.BORDER_REFLECT)
    on_grid = whole[box.offset::box.stride, box.offset::box.stride]
    np.testing.assert_allclose(box.grid, on_grid, rtol=2 ** -10, atol=1e-3)
    # read at grid pixels' centres it gives those values; between them it interpolates
    ys, xs = np.mgrid[box.offset:ref.shape[0]:box.stride, box.offset:ref.shape[1]:box.stride]
    centres = np.column_stack([xs.ravel() + 0.5, ys.ravel() + 0.5])
    np.testing.assert_allclose(box.at(centres), box.grid.reshape(-1, 3), atol=1e-6)
    between = centres[:-1] + [box.stride / 2, 0]
    exact = ref.patch_mean_lab(between, 11.0)
    assert np.median(np.abs(box.at(between) - exact)) < 0.05


def test_a_box_map_makes_only_the_strips_its_reads_reach(monkeypatch):
    import cv2
    img = cv2.imread(str(reference_module.Path(__file__).parent / "data" / "chelsea.png"))
    pixels = np.ascontiguousarray(img[:, :, ::-1])
    pixels[0, 0] = (3, 1, 4)                          # a content the caches have not seen
    ref = Reference.from_array(pixels)
    monkeypatch.setattr(reference_module.analysis, "STRIP_PIXELS", 4 * ref.shape[1] * 5 * 9)
    blurred_rows = []
    real_blur = reference_module.cv2.blur

    def recording_blur(src, ksize, **kwargs):
        blurred_rows.append(len(src))
        return real_blur(src, ksize, **kwargs)

    monkeypatch.setattr(reference_module.cv2, "blur", recording_blur)
    box = ref.box_mean_lab(11, rows=(20.0, 40.0))    # strips of 9 grid rows, 45 px
    made = len(blurred_rows)
    assert 1 <= made <= 2 and sum(blurred_rows) < ref.shape[0] / 2
    # a read further down makes the strip it reaches, and only that one
    low = np.array([[100.0, 200.0], [180.0, 205.0]])
    values = box.at(low)
    assert len(blurred_rows) == made + 1
    monkeypatch.setattr(reference_module.cv2, "blur", real_blur)
    whole = Reference.from_array(pixels, labels=np.zeros(ref.shape, int)).box_mean_lab(11)
    np.testing.assert_array_equal(values, whole.at(low))
    np.testing.assert_array_equal(box.grid, whole.grid)    # every strip made: the same map
