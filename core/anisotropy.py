"""Spacing along the strokes: the metric a fill of long strokes is spaced in.

The spacing R is the distance from a stroke to its nearest neighbour in the exemplar, and
for a row of hatches drawn side by side that neighbour is beside it, across the strokes.
Spaced at R in every direction, strokes longer than about R overlap end to end.  A fill
is therefore spaced in a metric stretched along the strokes: distances along the strokes'
axis count ``1 / factor`` of their length, so R apart in the metric is R across the
strokes and ``factor * R`` along them.  The Poisson start, the correction term's cells
and the neighbourhoods are all measured in it (:mod:`core.synthesis_steps`); a factor of
1 is the paper's isotropic fill, exactly.

One metric serves the whole fill (a linear map), so its axis is the mean axis of the
strokes the fill will hold.  Where they turn with a flow field the mean axis fits only
part of the fill, and the stretch is reduced by the square of the strokes' coherence
(1 for parallel strokes, 0 for strokes at every angle).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .spatial import fast_tree
from .stroke import Stroke

__all__ = ["ALONG_GAP", "IN_LINE", "IN_LINE_GAP", "MAX_STRETCH", "MIN_STRETCH", "RAMP_END",
           "SEPARATION_GAP", "SEPARATION_MIN_GAP", "SEPARATION_ROUNDS", "Stretch",
           "along_spacing", "fill_stretch", "separated_in_line", "stroke_axes",
           "stroke_lengths", "stroke_stretch"]

ALONG_GAP = 0.5
"""Gap between the ends of two strokes in line, in units of R, when the exemplar shows
none (one row of hatches side by side): half a spacing keeps rows apart without opening
bands between them."""

IN_LINE = 0.6
"""Exemplar strokes whose centres are less than this many R apart across the strokes'
axis are in line: the nearest such stroke farther along than half a length, with a gap
between their ends of at most :data:`IN_LINE_GAP` R or a stroke's length, whichever is
more, shows the artist's own spacing along the strokes."""

IN_LINE_GAP = 2.0
"""The widest gap, in units of R, between the ends of two short strokes in line that
still counts as the next stroke along (a long stroke's own length counts when more):
strokes scattered farther apart are not a spacing the artist drew (six dashes dotted
round a photograph found one 4.7 R away).  Two spacings alone missed the next row of
32 px hatches started 1.75 lengths below, silently."""

MIN_STRETCH = 1.05
"""Stretches up to this are taken as 1: strokes up to about half the spacing long (dots,
dashes) are spaced as in the paper, to the bit.  Above it the stretch ramps up to its
own value at :data:`RAMP_END`, so a fill never jumps at the threshold (the density
slider made 3 px dashes fill 637 strokes at 5.4 px where 5.5 px gave 643)."""

RAMP_END = 1.5
"""From this stretch on the fill takes it as it is (see :data:`MIN_STRETCH`)."""

MAX_STRETCH = 12.0
"""The largest stretch: a stroke forty spacings long is still spaced at most twelve R
along its axis, so a fill of very long lines keeps a few rows instead of one."""


@dataclass(frozen=True)
class Stretch:
    """A linear metric: distances along ``axis`` divided by ``factor``.

    The metric's coordinates are those of the axis frame: x along the axis (divided by
    the factor), y across it.  Laid out in the image's orientation instead, a fill of a
    region at 45 degrees took a box up to six times its area, and the correction term's
    grid, capped in cells, was coarsened for nothing.

    Attributes
    ----------
    factor : float, at least 1
    axis : float, radians, the strokes' mean axis (from +x towards +y)
    along : float, pixels, the spacing along the axis the factor came from (0 for none)
    in_line : bool
        ``along`` is the artist's own (strokes drawn in line), not a length and a gap.
    coherence : float, 0 to 1
        The coherence of the strokes' axes over the fill, which reduced the factor.
    frames : float, radians
        What the neighbourhoods' frames turn by in the metric (:attr:`frame_turn`).
    """

    factor: float = 1.0
    axis: float = 0.0
    along: float = 0.0
    in_line: bool = False
    coherence: float = 1.0
    frames: float = 0.0
    @property
    def identity(self) -> bool:
        return self.factor == 1.0

    @property
    def matrix(self) -> np.ndarray:
        """(2, 2) float array taking image offsets to metric offsets."""
        c, s = np.cos(self.axis), np.sin(self.axis)
        return np.array([[c / self.factor, s / self.factor], [-s, c]])

    @property
    def inverse(self) -> np.ndarray:
        """(2, 2) float array taking metric offsets back to image offsets."""
        c, s = np.cos(self.axis), np.sin(self.axis)
        return np.array([[c * self.factor, -s], [s * self.factor, c]])

    def frame_turn(self) -> float:
        """Radians to add to a frame angle in the metric: the axis's turn, the exemplar's
        frames' offset from its strokes modulo a quarter turn, and an eighth of a turn,
        so that the quadrants' edges lie at 45 degrees to the strokes.  A row's
        neighbours, right across, then sit in the middle of a quadrant.  With the edges
        along and across the strokes those neighbours changed quadrant with every
        jitter: the fill came out less even and denser (the median nearest neighbour
        0.92-0.96 R in the metric, CV 0.12-0.13, against 0.98-0.99 R and 0.10) and the
        matching at 100,000 strokes took 20% longer.  The edges along the strokes did
        keep long strokes from touching end to end more often (0.4-2.9% of a fill
        against 1.3-7.1%); :func:`separated_in_line` now does that (0-1.4%)."""
        return -self.axis - self.frames + np.pi / 4

    def at_spacing(self, old: float, new: float) -> "Stretch":
        """The stretch the same strokes take at spacing ``new`` instead of ``old`` (px):
        an in-line spacing is the artist's and stays, a length and gap grows by the gap."""
        if self.identity and not self.along:
            return self
        along = self.along if self.in_line else self.along + ALONG_GAP * (new - old)
        factor = _taken(min(along / new, MAX_STRETCH), self.coherence)
        return Stretch(factor, self.axis, float(along), self.in_line, self.coherence,
                       self.frames)

    def to_metric(self, points: np.ndarray) -> np.ndarray:
        """(N, 2) image points or vectors, pixels, in the metric (unchanged for factor 1)."""
        points = np.asarray(points, dtype=np.float64)
        return points if self.identity else _mapped(points, self.matrix)

    def from_metric(self, points: np.ndarray) -> np.ndarray:
        """(N, 2) metric points or vectors back in the image."""
        points = np.asarray(points, dtype=np.float64)
        return points if self.identity else _mapped(points, self.inverse)

    def area_scale(self) -> float:
        """Metric area per image area (1 / factor)."""
        return 1.0 / self.factor


def _mapped(points: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """``points @ matrix.T`` a column at a time: numpy's product with an inner size of 2
    took 7 ms for 100,000 points, the columns under 1 ms (a fill maps its strokes four
    times an iteration)."""
    out = np.empty(points.shape)
    x, y = points[..., 0], points[..., 1]
    np.multiply(x, matrix[0, 0], out=out[..., 0])
    out[..., 0] += matrix[0, 1] * y
    np.multiply(x, matrix[1, 0], out=out[..., 1])
    out[..., 1] += matrix[1, 1] * y
    return out


def stroke_axes(strokes: list[Stroke], directions: np.ndarray) -> np.ndarray:
    """Each stroke's line: the principal axis of its points, turned to its direction.

    The direction (the mean of the vectors from the first point) leans towards a curved
    stroke's bulge, by 11 degrees for a bend of 0.15 of its length; as the metric's axis
    that tilt made slightly curved hatching overlap end to end (53-63% of a fill touching
    at five spacings long, 20-26% along the chord).

    Parameters
    ----------
    strokes : list of K Stroke
    directions : (K, 2) float array, the strokes' dominant directions

    Returns
    -------
    (K, 2) float array: unit vectors, zero for a stroke with no direction (a dot).
    """
    out = np.zeros((len(strokes), 2))
    for i, (stroke, v) in enumerate(zip(strokes, np.asarray(directions, np.float64))):
        if not np.hypot(v[0], v[1]) > 0:
            continue
        pts = stroke.points - stroke.points.mean(axis=0)
        _, vectors = np.linalg.eigh(pts.T @ pts)
        axis = vectors[:, -1]
        out[i] = axis if axis @ v >= 0 else -axis
    return out


def stroke_lengths(strokes: list[Stroke], directions: np.ndarray) -> np.ndarray:
    """Extent of each stroke along its own direction.

    Parameters
    ----------
    strokes : list of K Stroke
    directions : (K, 2) float array, the strokes' dominant directions

    Returns
    -------
    (K,) float array, pixels; 0 for a stroke with no direction (a dot).
    """
    out = np.zeros(len(strokes))
    for i, (stroke, v) in enumerate(zip(strokes, np.asarray(directions, np.float64))):
        norm = float(np.hypot(v[0], v[1]))
        if norm > 0:
            proj = stroke.points @ (v / norm)
            out[i] = float(proj.max() - proj.min())
    return out


def along_spacing(centroids: np.ndarray, directions: np.ndarray, lengths: np.ndarray,
                  spacing: np.ndarray) -> float | None:
    """The artist's spacing along the strokes, where the exemplar shows one.

    For each exemplar stroke, the nearest other stroke in line with it (centres less than
    :data:`IN_LINE` R apart across its axis), farther along than half its length and at
    most its length and the larger of :data:`IN_LINE_GAP` R and its length along.

    Parameters
    ----------
    centroids, directions : (K, 2) float arrays, pixels
    lengths : (K,) float array, pixels (:func:`stroke_lengths`)
    spacing : (K,) float array, pixels, R at each stroke

    Returns
    -------
    float, pixels: the median over the strokes that have such a neighbour, when at least
    two do; else None.
    """
    k = len(centroids)
    if k < 2:
        return None
    norm = np.hypot(directions[:, 0], directions[:, 1])
    unit = np.where(norm[:, None] > 0, directions / np.maximum(norm, 1e-12)[:, None], 0.0)
    offset = centroids[None, :, :] - centroids[:, None, :]            # (K, K, 2)
    along = np.abs((offset * unit[:, None, :]).sum(axis=2))
    across = np.abs(offset[..., 1] * unit[:, None, 0] - offset[..., 0] * unit[:, None, 1])
    in_line = (across < IN_LINE * spacing[:, None]) & (along > 0.5 * lengths[:, None]) \
        & (along <= lengths[:, None] + np.maximum(IN_LINE_GAP * spacing, lengths)[:, None]) \
        & (norm[:, None] > 0) & (norm[None, :] > 0)          # a dot is in line with nothing
    np.fill_diagonal(in_line, False)
    found = in_line.any(axis=1)
    if np.count_nonzero(found) < 2:
        return None
    nearest = np.where(in_line, along, np.inf).min(axis=1)
    return float(np.median(nearest[found]))


def stroke_stretch(exemplar: list[Stroke], centroids: np.ndarray, directions: np.ndarray,
                   spacing: np.ndarray) -> tuple[float, float, bool]:
    """The stretch the strokes' own shape asks for, before their turning reduces it.

    The spacing along the strokes is the artist's own where the exemplar shows strokes in
    line (:func:`along_spacing`), else the median stroke length (a dot's is 0) plus
    :data:`ALONG_GAP` R.

    Parameters
    ----------
    exemplar : list of K Stroke
    centroids, directions : (K, 2) float arrays, the exemplar's summaries
    spacing : (K,) float array, pixels, R at the exemplar's centroids

    Returns
    -------
    factor : float, the spacing along over the median R, at most :data:`MAX_STRETCH`
    along : float, pixels
    in_line : bool, ``along`` is the artist's own
    """
    r = float(np.median(spacing))
    axes = stroke_axes(exemplar, directions)
    lengths = stroke_lengths(exemplar, axes)
    if float(np.median(lengths)) + ALONG_GAP * r <= MIN_STRETCH * r:
        # dots and short dashes are spaced as in the paper, whatever lies in line by
        # chance (scattered ticks found a neighbour in line in 17-19 of 20 scatters)
        return 1.0, float(np.median(lengths)) + ALONG_GAP * r, False
    along = along_spacing(centroids, axes, lengths, spacing)
    in_line = along is not None
    if along is None:
        # dots count with no length: a few dashes among stipples do not stretch the fill
        along = float(np.median(lengths)) + ALONG_GAP * r
    return min(along / r, MAX_STRETCH), float(along), in_line


def fill_stretch(exemplar: list[Stroke], centroids: np.ndarray, directions: np.ndarray,
                 frames: np.ndarray, spacing: np.ndarray, ofield, region: np.ndarray
                 ) -> Stretch:
    """The metric a fill of ``exemplar`` over ``region`` is spaced in.

    :func:`stroke_stretch`, taken as 1 up to :data:`MIN_STRETCH` (ramping up to
    :data:`RAMP_END`) and reduced by the square of the coherence of the strokes' axes
    over the fill (their directions, turned by the orientation field across the region).

    Parameters
    ----------
    exemplar : list of K Stroke
    centroids, directions : (K, 2) float arrays, the exemplar's summaries
    frames : (K,) float array, radians, the orientation field at the exemplar's centroids
    spacing : (K,) float array, pixels, R at the exemplar's centroids
    ofield : float or (H, W) float array, radians, the orientation field of the fill
    region : (H, W) bool array

    Returns
    -------
    Stretch
    """
    axes = stroke_axes(exemplar, directions)
    moving = np.hypot(axes[:, 0], axes[:, 1]) > 0
    if not moving.any():
        return Stretch()
    factor, along, in_line = stroke_stretch(exemplar, centroids, directions, spacing)
    if factor <= MIN_STRETCH:
        return Stretch()
    # each output's axis is its exemplar stroke's, turned by the field between the two
    ex_angle = np.arctan2(axes[moving, 1], axes[moving, 0])
    turn = np.exp(2j * (ex_angle - np.asarray(frames, np.float64)[moving])).mean()
    if np.ndim(ofield) == 0:
        field = np.exp(2j * float(ofield))
    else:
        field = np.exp(2j * _angles_over(np.asarray(ofield), region)).mean()
    mean = turn * field
    coherence = float(abs(mean))
    factor = _taken(factor, coherence)
    axis = float(np.angle(mean) / 2.0)
    # the exemplar's frames' offset from the axis, modulo a quarter turn
    frames_offset = float(np.angle(np.exp(
        4j * (np.asarray(frames, np.float64)[moving] - axis)).mean()) / 4.0)
    return Stretch(float(factor), axis, float(along), in_line, coherence, frames_offset)


def _taken(factor: float, coherence: float) -> float:
    """The stretch a fill takes for the strokes' own ``factor``: 1 up to
    :data:`MIN_STRETCH`, ramping to the factor itself at :data:`RAMP_END`, then reduced
    by the square of the axes' ``coherence`` (continuous in both)."""
    if factor <= MIN_STRETCH:
        return 1.0
    if factor < RAMP_END:
        factor = 1.0 + (factor - MIN_STRETCH) * (RAMP_END - 1.0) / (RAMP_END - MIN_STRETCH)
    return float(1.0 + (factor - 1.0) * coherence ** 2)


def _angles_over(ofield: np.ndarray, region: np.ndarray) -> np.ndarray:
    """Some thousands of the field's angles over the region, on a regular grid of it (all
    its pixels' indices would be 530 MB at 8192 x 4096)."""
    stride = max(1, int(np.sqrt(region.size / 16384)))
    while True:
        rows, cols = np.nonzero(region[::stride, ::stride])
        if len(rows) >= 64 or stride == 1:
            break
        stride = max(1, stride // 4)            # a thin region: a finer grid
    return ofield[rows * stride, cols * stride].astype(np.float64)


SEPARATION_GAP = 0.25
"""The least gap, in units of R, between the ends of two strokes of a stretched fill in
line with each other (:func:`separated_in_line`): a quarter spacing reads as two strokes,
not one broken one..."""

SEPARATION_MIN_GAP = 2.0
"""...and at least this many pixels: ink has a width whatever the spacing, and at 4 px a
quarter spacing left ends 1 px apart that read as one stroke (6-12% of a fill)."""

SEPARATION_ROUNDS = 10
"""Rounds of :func:`separated_in_line` at most; a stroke between two in line is pushed
both ways, and a push can bring a stroke near its next one, which the next rounds part.
4 px spacing, 24 px strokes: 4.1% of the fill touching after 3 rounds, 1.1% after 6,
0.2% after 10."""


def separated_in_line(pos: np.ndarray, axes: np.ndarray, lengths: np.ndarray,
                      spacing: np.ndarray, free: np.ndarray, stretch: Stretch) -> np.ndarray:
    """The fill's centroids with strokes in line with each other moved apart along their
    axis until the gap between their ends is :data:`SEPARATION_GAP` R.

    A relaxed fill, even in the metric, still holds pairs closer than R: on a fill of
    long strokes, the ones nearly in line (within 20 degrees of the axis, 0.6-0.95 R in
    the metric) then overlap end to end.  Two strokes are in line when their centres lie
    less than 0.3 R (or :data:`SEPARATION_MIN_GAP`) apart across their mean axis; each
    moves half of what their gap
    lacks (:data:`SEPARATION_GAP`, :data:`SEPARATION_MIN_GAP`), never past the spacing
    the fill has along the strokes (``stretch.factor`` R: a style drawn tighter keeps
    its gaps, and a stretch its turning reduced is not undone, where pushing to the
    strokes' lengths ran strokes into their next ones), and a move that would leave the
    free area is not made.  A fill stretched by no more than :data:`MIN_STRETCH` is
    left as it is.

    Parameters
    ----------
    pos : (N, 2) float array, pixels, the outputs' centroids
    axes : (N, 2) float array, unit vectors, each output's axis
    lengths : (N,) float array, pixels, each output's extent along its axis
    spacing : (N,) float array, pixels, R at each output
    free : (H, W) bool array, where centroids may go
    stretch : Stretch, the fill's metric, where the pairs are looked for: strokes in
        line along the metric's axis are near there (about R apart)

    Returns
    -------
    (N, 2) float array, pixels
    """
    pos = np.asarray(pos, np.float64)
    if len(pos) < 2 or stretch.factor <= MIN_STRETCH:
        return pos
    gap = np.maximum(SEPARATION_GAP * spacing, SEPARATION_MIN_GAP)
    room = stretch.factor * spacing               # the fill's spacing along the strokes
    need_max = float(min(np.max(lengths) + np.max(gap), np.max(room)))
    # in line: centres closer across than 0.3 R, or than the least gap (ink's width)
    across_max = max(0.3 * float(np.max(spacing)), SEPARATION_MIN_GAP)
    # an offset along a stroke's axis shrinks in the metric by as much as the axis lies
    # along the metric's (by the factor for the metric's own axis; not at all across it)
    shrink = float(np.max(np.hypot(*stretch.to_metric(axes).T)))
    reach = need_max * shrink + across_max
    a, b = fast_tree(stretch.to_metric(pos)).query_pairs(reach, output_type="ndarray").T
    if not len(a):
        return pos
    # each pair's mean axis, the two axes turned to agree (an axis is a line)
    agree = np.where((axes[a] * axes[b]).sum(axis=1) < 0, -1.0, 1.0)
    mean = axes[a] + agree[:, None] * axes[b]
    mean /= np.maximum(np.hypot(mean[:, 0], mean[:, 1]), 1e-12)[:, None]
    need = np.minimum(0.5 * (lengths[a] + lengths[b]) + 0.5 * (gap[a] + gap[b]),
                      0.5 * (room[a] + room[b]))
    tolerance = np.maximum(0.15 * (spacing[a] + spacing[b]), SEPARATION_MIN_GAP)
    # the pushes run along the axis, so only pairs in line now can be in line later
    d = pos[b] - pos[a]
    lined = np.abs(d[:, 0] * mean[:, 1] - d[:, 1] * mean[:, 0]) < tolerance
    a, b, mean, need, tolerance = a[lined], b[lined], mean[lined], need[lined], tolerance[lined]
    h, w = free.shape
    for _ in range(SEPARATION_ROUNDS):
        d = pos[b] - pos[a]
        along = (d * mean).sum(axis=1)
        across = np.abs(d[:, 0] * mean[:, 1] - d[:, 1] * mean[:, 0])
        short = (across < tolerance) & (np.abs(along) < need)
        if not short.any():
            break
        push = 0.5 * (need[short] - np.abs(along[short])) * np.where(along[short] < 0, -1.0,
                                                                        1.0)
        step = push[:, None] * mean[short]
        move = np.zeros_like(pos)
        np.add.at(move, a[short], -step)
        np.add.at(move, b[short], step)
        new = pos + move
        rows = np.clip(np.floor(new[:, 1]).astype(np.int64), 0, h - 1)
        cols = np.clip(np.floor(new[:, 0]).astype(np.int64), 0, w - 1)
        inside = free[rows, cols] & (new[:, 0] >= 0) & (new[:, 1] >= 0) \
            & (new[:, 0] < w) & (new[:, 1] < h)
        pos = np.where(inside[:, None], new, pos)
    return pos
