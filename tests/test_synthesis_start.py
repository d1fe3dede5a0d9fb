"""The synthesis hooks the frame-range carry uses: starting strokes, an anchor, the
exemplar's own frame, and a per-iteration callback."""

import numpy as np
import pytest

from core import Reference, synthesize_detailed
from core.synthesis import ExemplarContext, StartingStrokes
from fixtures.scenes import disk, hatch_row, line_stroke, nearest_spacing

H = W = 256
SPACING = 8.0
DISK = disk((H, W), (128, 128), 90)
WHITE = Reference.from_array(np.full((H, W, 3), 255, np.uint8))


def exemplar():
    return hatch_row((100, 80), np.pi / 4, 12, SPACING, 14)


@pytest.fixture(scope="module")
def fresh():
    ex = exemplar()
    return ex, synthesize_detailed(ex, WHITE, DISK, radius=SPACING, existing=ex, seed=3)


def test_started_strokes_come_first_keep_their_shape_and_stay_near_with_an_anchor(fresh):
    ex, res = fresh
    rng = np.random.default_rng(0)
    start = res.centroids + rng.normal(0, 1.0, res.centroids.shape)   # a little disturbed
    kept = rng.integers(0, len(ex), len(start))                       # any shape
    for anchor, reach in ((10.0, 0.6), (0.0, None)):
        out = synthesize_detailed(ex, WHITE, DISK, radius=SPACING, iterations=5, seed=1,
                                  start=StartingStrokes(start, kept, anchor, seed_new=False))
        assert len(out.strokes) == len(start)
        np.testing.assert_array_equal(out.source, kept)
        moved = np.linalg.norm(out.centroids - start, axis=1)
        if reach is not None:
            assert np.median(moved) < reach * 1.0      # anchored: barely moved
        else:
            assert np.median(moved) > 0.6              # free: relaxed towards the EM's say
    # the spacing is restored by the free run (in the metric the fill is spaced in)
    assert abs(np.median(nearest_spacing(out.stretch.to_metric(out.centroids))) / SPACING
               - 1) < 0.1


def test_new_strokes_are_seeded_only_where_the_started_ones_leave_room(fresh):
    ex, res = fresh
    left = res.centroids[:, 0] < 128
    start = StartingStrokes(res.centroids[left], res.source[left], 1.0)
    out = synthesize_detailed(ex, WHITE, DISK, radius=SPACING, iterations=5, seed=2,
                              start=start, existing=ex)
    n_start = int(left.sum())
    np.testing.assert_array_equal(out.source[:n_start], res.source[left])
    new = out.centroids[n_start:]
    assert len(new) > 0.7 * (~left).sum()
    # the right half, but for a few darts in the relaxed fill's widest gaps
    assert np.mean(new[:, 0] > 128 - SPACING) > 0.9
    assert abs(np.median(nearest_spacing(out.centroids)) / SPACING - 1) < 0.1


def test_the_exemplar_is_read_on_the_frame_it_was_drawn_on():
    """Red left, blue right, a horizontal hatch drawn on red and a vertical one on blue;
    the frame to fill has the colours swapped.  With the exemplar's own frame the red
    half (now on the right) gets the horizontal strokes."""
    img = np.zeros((H, W, 3), np.uint8)
    img[:, :128] = (220, 40, 40)
    img[:, 128:] = (40, 60, 220)
    drawn_on = Reference.from_array(img)
    swapped = Reference.from_array(np.ascontiguousarray(img[:, ::-1]))
    ex = [line_stroke((90 + (k % 3) * 8, 100 + (k // 3) * 8), 0.0, 6) for k in range(6)] + \
        [line_stroke((160 + (k % 3) * 8, 100 + (k // 3) * 8), np.pi / 2, 6) for k in range(6)]
    ctx = ExemplarContext(drawn_on, None, SPACING)
    out = synthesize_detailed(ex, swapped, DISK, radius=SPACING, exemplar_context=ctx)
    now_red = out.centroids[:, 0] >= 128
    assert np.mean(np.where(now_red, out.source < 6, out.source >= 6)) > 0.95
    # without it the exemplar's colours are read on the swapped frame: the choice inverts
    blind = synthesize_detailed(ex, swapped, DISK, radius=SPACING)
    assert np.mean(np.where(blind.centroids[:, 0] >= 128, blind.source < 6,
                            blind.source >= 6)) < 0.05


def test_the_iteration_callback_can_stop_the_synthesis(fresh):
    ex, _ = fresh
    calls = []

    def stop_at_three(i):
        calls.append(i)
        if i == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        synthesize_detailed(ex, WHITE, DISK, radius=SPACING, before_iteration=stop_at_three)
    assert calls == [1, 2, 3]


@pytest.mark.parametrize("start, message", [
    (StartingStrokes(np.zeros((3, 2)), np.zeros(2, int)), "one integer source"),
    (StartingStrokes(np.full((1, 2), np.nan), np.zeros(1, int)), "NaN"),
    (StartingStrokes(np.zeros((1, 2)), np.array([40])), "index the exemplar"),
    (StartingStrokes(np.zeros((1, 2)), np.zeros(1, int), -1.0), "anchor"),
])
def test_bad_starting_strokes_are_refused(start, message):
    with pytest.raises(ValueError, match=message):
        synthesize_detailed(exemplar(), WHITE, DISK, radius=SPACING, start=start)
