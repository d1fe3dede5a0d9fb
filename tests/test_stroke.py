import numpy as np
import pytest

from core import Stroke, transform_stroke
from core.stroke import rebuild_strokes, stroke_summaries
from fixtures.scenes import line_stroke


def test_centroid_is_mean_and_direction_is_mean_vector_from_first_point():
    s = Stroke([[0, 0], [2, 0], [4, 2]])
    np.testing.assert_allclose(s.centroid, [2, 2 / 3])
    # vectors from the first point: (2, 0) and (4, 2) -> mean (3, 1)
    np.testing.assert_allclose(s.direction, [3, 1])


def test_direction_depends_on_drawing_order():
    forward = line_stroke((10, 10), 0.3, 12)
    backward = forward.replace(points=forward.points[::-1])
    assert np.isclose(abs(forward.angle - backward.angle), np.pi)


def test_single_point_stroke_has_zero_direction():
    assert np.all(Stroke([[3.0, 4.0]]).direction == 0)


@pytest.mark.parametrize("points, message", [
    (np.zeros((0, 2)), "at least one point"),
    ([[0, 0], [np.nan, 1]], "NaN or infinite"),
    ([[0, 0], [np.inf, 1]], "NaN or infinite"),
    ([[0, 0, 0]], r"shape \(N, 2\)"),
])
def test_bad_points_are_refused_with_a_sentence(points, message):
    with pytest.raises(ValueError, match=message):
        Stroke(points)


def test_per_point_attributes_must_match_the_point_count():
    with pytest.raises(ValueError, match="one per point"):
        Stroke([[0, 0], [1, 1]], radius=[0.1])
    with pytest.raises(ValueError, match="one value per point"):
        Stroke([[0, 0], [1, 1]], extra={"pressure": [1.0, 2.0, 3.0]})


def test_transform_rotates_about_the_centroid_and_keeps_every_attribute():
    s = line_stroke((10, 20), 0.0, 10, n_points=5).replace(
        extra={"pressure": np.linspace(0, 1, 5)}, meta={"material_index": 3})
    out = transform_stroke(s, np.pi / 2, (50, 60))
    np.testing.assert_allclose(out.centroid, [50, 60])
    assert np.isclose(out.angle, np.pi / 2)
    for name in ("times", "radius", "opacity", "color"):
        np.testing.assert_array_equal(getattr(out, name), getattr(s, name))
    np.testing.assert_array_equal(out.extra["pressure"], s.extra["pressure"])
    assert out.meta == {"material_index": 3}
    # shape preserved: same distances between consecutive points
    np.testing.assert_allclose(np.diff(out.points, axis=0).__abs__().sum(1).sum(),
                               np.abs(np.diff(s.points, axis=0)).sum())


def test_rebuild_strokes_matches_transform_stroke():
    ex = [line_stroke((5, 5), 0.2, 9), line_stroke((9, 5), 1.0, 6, n_points=4)]
    rng = np.random.default_rng(3)
    source = rng.integers(0, 2, 20)
    angle = rng.uniform(-3, 3, 20)
    centre = rng.uniform(0, 100, (20, 2))
    fast = rebuild_strokes(ex, source, angle, centre)
    for f, i, a, c in zip(fast, source, angle, centre):
        np.testing.assert_allclose(f.points, transform_stroke(ex[i], a, c).points)
        assert f.radius is ex[i].radius


def test_summaries_of_straight_strokes_by_hand():
    # n evenly spaced points over a length L: the mean of the vectors from the first point
    # to the others is n / (2 (n - 1)) L along the line
    ex = [line_stroke((5, 5), 0.2, 9), line_stroke((30, 7), 2.0, 6, n_points=4)]
    c, d = stroke_summaries(ex)
    np.testing.assert_allclose(c, [[5, 5], [30, 7]], atol=1e-12)
    np.testing.assert_allclose(d, [np.multiply(9 * 8 / 14, [np.cos(0.2), np.sin(0.2)]),
                                   np.multiply(6 * 4 / 6, [np.cos(2.0), np.sin(2.0)])])
