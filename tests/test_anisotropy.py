"""Long strokes are spaced along their axis by their length (core.anisotropy)."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from core import Reference, Stroke, synthesize_detailed
from core.anisotropy import ALONG_GAP, Stretch, along_spacing, fill_stretch
from core.poisson import expected_samples, poisson_disk
from core.stroke import stroke_summaries
from core.voronoi import VoronoiRaster
from fixtures.scenes import hatch_row, line_stroke

H = W = 256
GREY = Reference.from_array(np.full((H, W, 3), 200, np.uint8))
SQUARE = np.zeros((H, W), bool)
SQUARE[48:208, 48:208] = True
SPACING = 8.0


def touching_share(strokes, within=1.5):
    """Share of strokes whose polyline comes within ``within`` px of another's."""
    pts, owner = [], []
    for i, s in enumerate(strokes):
        for a, b in zip(s.points[:-1], s.points[1:]):
            t = np.linspace(0, 1, 24)[:, None]
            pts.append(a + (b - a) * t)
            owner += [i] * 24
    pts, owner = np.concatenate(pts), np.array(owner)
    pairs = cKDTree(pts).query_pairs(within, output_type="ndarray")
    apart = owner[pairs[:, 0]] != owner[pairs[:, 1]]
    return len(np.unique(owner[pairs[apart]])) / len(strokes)


def row(angle, length, count=6):
    perp = np.array([-np.sin(angle), np.cos(angle)])
    start = np.array([128.0, 128.0]) - 0.5 * (count - 1) * SPACING * perp
    return hatch_row(start, angle, count, SPACING, length)


@pytest.mark.parametrize("angle", [np.pi / 2, np.pi / 4, 0.35])
def test_long_strokes_do_not_overlap_end_to_end(angle):
    ex = row(angle, 3 * SPACING)
    flat = synthesize_detailed(ex, GREY, SQUARE, radius=SPACING, existing=ex, seed=1,
                               stretch_along=False)
    assert touching_share(flat.strokes) > 0.5             # the paper's isotropic spacing
    shares = [touching_share(synthesize_detailed(ex, GREY, SQUARE, radius=SPACING,
                                                 existing=ex, seed=seed).strokes)
              for seed in (2, 3)]
    res = synthesize_detailed(ex, GREY, SQUARE, radius=SPACING, existing=ex, seed=1)
    assert np.mean(shares + [touching_share(res.strokes)]) < 0.05
    assert res.stretch.factor == pytest.approx(3 + ALONG_GAP, rel=1e-6)
    # the axis is the strokes' (as a line: modulo pi)
    assert abs(np.angle(np.exp(2j * (res.stretch.axis - angle)))) < 1e-6
    # still the artist's spacing across: the nearest stroke of each is beside it
    c = res.centroids
    nn = cKDTree(c).query(c, k=2)[0][:, 1]
    assert 0.9 < np.median(nn) / SPACING < 1.25
    m = res.stretch.to_metric(c)
    assert 0.85 < np.median(cKDTree(m).query(m, k=2)[0][:, 1]) / SPACING < 1.1
    # and every stroke at the exemplar's angle
    assert np.allclose(np.cos(2 * (np.array([s.angle for s in res.strokes]) - angle)), 1,
                       atol=1e-6)


def test_rows_drawn_in_line_keep_the_artists_spacing_along_them():
    # two rows of 12 px strokes, 26 px apart along them: the gap the artist left
    ex = row(np.pi / 2, 12.0) + [Stroke(s.points + [0.0, 26.0]) for s in row(np.pi / 2, 12.0)]
    res = synthesize_detailed(ex, GREY, SQUARE, radius=SPACING, existing=ex, seed=2)
    assert res.stretch.along == pytest.approx(26.0, rel=0.01)
    # fill strokes in line with one another sit about that far apart
    c = res.centroids
    tree = cKDTree(c)
    gaps = []
    for i, p in enumerate(c):
        for j in tree.query_ball_point(p, 45.0):
            d = c[j] - p
            if j != i and abs(d[0]) < 0.3 * SPACING and d[1] > 6:
                gaps.append(d[1])
                break
    assert 21 < np.median(gaps) < 31


def test_dots_and_short_dashes_are_spaced_as_in_the_paper_to_the_bit():
    for length in (0.0, 0.3 * SPACING):
        ex = row(0.4, length) if length else [Stroke([[100.0 + SPACING * k, 100.0]])
                                               for k in range(6)]
        res = synthesize_detailed(ex, GREY, SQUARE, radius=SPACING, existing=ex, seed=3)
        flat = synthesize_detailed(ex, GREY, SQUARE, radius=SPACING, existing=ex, seed=3,
                                   stretch_along=False)
        assert res.stretch.identity
        np.testing.assert_array_equal(res.centroids, flat.centroids)
        np.testing.assert_array_equal(res.source, flat.source)


def test_strokes_turning_with_a_circular_flow_are_barely_stretched():
    yy, xx = np.mgrid[:H, :W]
    flow = np.arctan2(yy + 0.5 - 128, xx + 0.5 - 128) + np.pi / 2
    ex = [line_stroke((128 + 60 * np.cos(t), 128 + 60 * np.sin(t)), t + np.pi / 2, 24)
          for t in np.linspace(-0.4, 0.4, 6)]
    p, v = stroke_summaries(ex)
    frames = flow[p[:, 1].astype(int), p[:, 0].astype(int)]
    disk = (xx - 128) ** 2 + (yy - 128) ** 2 < 100 ** 2
    turning = fill_stretch(ex, p, v, frames, np.full(6, SPACING), flow, disk)
    straight = fill_stretch(ex, p, v, frames, np.full(6, SPACING), 0.0, disk)
    assert straight.factor > 2.0                   # the same strokes under one frame
    assert turning.factor < 1.2                    # their axes point every way round


def ring_arcs(centre, radii, length, gap=None):
    """Arcs ``length`` px long on rings of ``radii`` round ``centre`` (a circular flow's
    strokes), from 0.3 rad on; with ``gap``, a second on each ring that far past the first."""
    arcs = []
    for radius in radii:
        starts = (0.3,) if gap is None else (0.3, 0.3 + (length + gap) / radius)
        for start in starts:
            t = np.linspace(start, start + length / radius, 8)
            arcs.append(Stroke(np.column_stack([centre + radius * np.cos(t),
                                                centre + radius * np.sin(t)])))
    return arcs


def test_a_fill_round_a_circular_flow_is_made_in_sectors_and_its_strokes_do_not_chain():
    yy, xx = np.mgrid[:H, :W]
    flow = np.arctan2(yy + 0.5 - 128, xx + 0.5 - 128) + np.pi / 2
    # two in line on each of four rings 8 px apart, 20 px long, a spacing between ends
    ex = ring_arcs(128, (60.0, 68.0, 76.0, 84.0), 20.0, 8.0)
    disk = (xx - 128) ** 2 + (yy - 128) ** 2 < 100 ** 2
    kwargs = dict(orientation=flow, radius=SPACING, existing=ex, axial=True)
    whole = synthesize_detailed(ex, GREY, disk, seed=0, _sectors=False, **kwargs)
    assert whole.stretch.factor < 1.2 and not whole.sectors
    assert touching_share(whole.strokes) > 0.6
    shares = []
    for seed in (0, 1):
        res = synthesize_detailed(ex, GREY, disk, seed=seed, **kwargs)
        assert len(res.sectors) == 6 and min(s.factor for s in res.sectors) > 2.5
        assert len(res.strokes) == len(res.centroids) == len(res.source) == len(res.rotation)
        c = res.centroids
        assert disk[c[:, 1].astype(int), c[:, 0].astype(int)].all()
        # the artist's spacing across still: each stroke's nearest is in the next ring
        # (1.20-1.32 R over four seeds; the sectors' ragged edges hold fewer rows)
        nn = cKDTree(c).query(c, k=2)[0][:, 1]
        assert 0.9 < np.median(nn) / SPACING < 1.35
        shares.append(touching_share(res.strokes))
    assert np.mean(shares) < 0.2


def test_long_strokes_at_every_angle_to_a_circular_flow_are_not_split_nor_let_past_the_limit(
        monkeypatch):
    import core.poisson
    import core.synthesis_steps
    yy, xx = np.mgrid[:H, :W]
    flow = np.arctan2(yy + 0.5 - 128, xx + 0.5 - 128) + np.pi / 2
    disk = (xx - 128) ** 2 + (yy - 128) ** 2 < 100 ** 2
    # 24 px strokes at 0, 45, 90 and 135 degrees to the flow: no sector stretches them
    ex = []
    for radius, off in ((50, 0.0), (62, np.pi / 4), (74, np.pi / 2), (86, 3 * np.pi / 4)):
        centre = np.array([128 + radius * np.cos(0.3), 128 + radius * np.sin(0.3)])
        a = 0.3 + np.pi / 2 + off
        half = 12.0 * np.array([np.cos(a), np.sin(a)])
        ex.append(Stroke(np.linspace(centre - half, centre + half, 8)))
    kwargs = dict(orientation=flow, radius=SPACING, existing=ex, axial=True, seed=0)
    assert not synthesize_detailed(ex, GREY, disk, **kwargs).sectors
    # arcs that sectors do stretch still meet the stroke limit of the whole fill
    arcs = ring_arcs(128, (60.0, 68.0, 76.0, 84.0), 20.0)
    kwargs["existing"] = arcs
    assert synthesize_detailed(arcs, GREY, disk, **kwargs).sectors
    monkeypatch.setattr(core.synthesis_steps, "MAX_STROKES", 100)
    monkeypatch.setattr(core.poisson, "MAX_STROKES", 100)
    with pytest.raises(ValueError, match="limit"):
        synthesize_detailed(arcs, GREY, disk, **kwargs)
    cut = synthesize_detailed(arcs, GREY, disk, over_limit="nearest", **kwargs)
    assert len(cut.strokes) <= 100 and cut.limited_from is not None


def test_a_fill_made_in_sectors_keeps_apart_when_carried_along_a_shot():
    import cv2
    from core import FillParams
    from core.animation import carry_to_frames
    from core.carry_style import Style
    from core.sequence import reference_from_pixels
    from fixtures.scenes import sphere_scene
    img, ball = sphere_scene(320, 120)

    def frame(k):                                  # the ball moves 2 px a frame
        shift = np.float32([[1, 0, 2.0 * k], [0, 1, 0]])
        return cv2.warpAffine(img, shift, (320, 320), borderValue=(245, 245, 245))

    arcs = ring_arcs(160, (80.0, 88.0, 96.0, 104.0), 19.2, 8.0)
    style = Style.from_fill(0, arcs, reference_from_pixels(frame(0)), ball,
                            FillParams(SPACING, 0.0, 0.0, True), seed=0)
    assert touching_share(style.strokes) < 0.1
    last = carry_to_frames(style, frame, [12], boil="hold")[-1]
    assert abs(len(last.strokes) - len(style.strokes)) < 0.1 * len(style.strokes)
    assert touching_share(last.strokes) < 0.1


def test_a_suggestion_round_a_ball_says_it_was_made_in_sectors():
    from core import Autocompleter
    from fixtures.scenes import sphere_scene
    img, _ = sphere_scene(320, 120)
    ac = Autocompleter(Reference.from_array(img), seed=0)
    for arc in ring_arcs(160, (80.0, 88.0, 96.0, 104.0), 19.2, 8.0):
        sug = ac.add_stroke(arc)
    assert sug.params.follow_flow and len(sug.sectors) == 6
    assert sug.stretch is sug.sectors[0] and touching_share(sug.strokes) < 0.15
    # a straight hatch is made whole
    flat = Autocompleter(GREY, seed=0)
    for stroke in row(np.pi / 4, 3 * SPACING):
        sug = flat.add_stroke(stroke)
    assert not sug.sectors and sug.stretch.factor > 2.0


def test_a_gently_turning_flow_is_filled_whole():
    yy, xx = np.mgrid[:H, :W]
    flow = np.pi / 2 + 0.3 * (xx - 128) / 128            # 34 degrees from side to side
    ex = row(np.pi / 2, 3 * SPACING)
    res = synthesize_detailed(ex, GREY, SQUARE, orientation=flow, radius=SPACING,
                              existing=ex, seed=0, axial=True)
    assert not res.sectors and res.stretch.factor > 2.0


def test_strokes_in_line_are_parted_to_a_quarter_spacing_and_no_others_move():
    from core.anisotropy import SEPARATION_GAP, separated_in_line
    stretch = Stretch(3.5, 0.0, along=28.0)
    free = np.ones((100, 200), bool)
    # a pair in line 18 px apart (24 px strokes: they overlap), a pair side by side
    pos = np.array([[60.0, 30.0], [78.0, 30.0], [60.0, 70.0], [60.0, 78.0]])
    axes = np.tile([1.0, 0.0], (4, 1))
    out = separated_in_line(pos, axes, np.full(4, 24.0), np.full(4, SPACING), free, stretch)
    assert out[1, 0] - out[0, 0] == pytest.approx(24.0 + SEPARATION_GAP * SPACING)
    np.testing.assert_array_equal(out[:, 1], pos[:, 1])          # moved along only
    np.testing.assert_array_equal(out[2:], pos[2:])
    # never past the fill's spacing along the strokes (factor R), nor out of the free area
    tight = separated_in_line(pos, axes, np.full(4, 24.0), np.full(4, SPACING), free,
                              Stretch(2.0, 0.0, along=20.0))
    assert tight[1, 0] - tight[0, 0] == pytest.approx(18.0)        # past 2 R already
    assert separated_in_line(pos, axes, np.full(4, 24.0), np.full(4, SPACING), free,
                             Stretch(1.04, 0.0)) is not None
    walled = free.copy()
    walled[:, 80:] = False
    kept = separated_in_line(pos, axes, np.full(4, 24.0), np.full(4, SPACING), walled,
                             stretch)
    assert kept[1, 0] < 80.0                        # the wall's side takes the push
    assert pos[0, 0] - kept[0, 0] > kept[1, 0] - pos[1, 0]


def test_a_stretched_fill_is_as_even_in_its_metric_as_an_isotropic_one():
    # quadrants' edges along the strokes put a row's neighbours on an edge: the fill
    # came out uneven (median nearest neighbour 0.92-0.95 R, CV 0.12-0.13)
    rng = np.random.default_rng(7)
    nns, cvs, shares = [], [], []
    for angle in (0.0, np.pi / 4, np.pi / 2):
        perp, along = np.array([-np.sin(angle), np.cos(angle)]), np.array([np.cos(angle),
                                                                            np.sin(angle)])
        ex = [line_stroke(np.array([128.0, 128.0]) + (k - 2.5) * SPACING * perp
                          * (1 + 0.1 * rng.standard_normal())
                          + 3.6 * rng.standard_normal() * along,
                          angle + np.radians(5) * rng.standard_normal(),
                          24.0 * (1 + 0.1 * rng.standard_normal())) for k in range(6)]
        res = synthesize_detailed(ex, GREY, SQUARE, radius=SPACING, existing=ex, seed=1)
        m = res.stretch.to_metric(res.centroids)
        nn = cKDTree(m).query(m, k=2)[0][:, 1] / SPACING
        nns.append(np.median(nn))
        cvs.append(np.std(nn) / np.mean(nn))
        shares.append(touching_share(res.strokes))
    assert np.mean(nns) > 0.96 and np.mean(cvs) < 0.115
    assert np.mean(shares) < 0.05


def test_strokes_scattered_far_apart_show_no_spacing_in_line():
    # in line but 60 px apart: not a gap the artist drew between neighbours
    c = np.array([[50.0, 50.0 + 60 * k] for k in range(4)])
    v = np.tile([0.0, 12.0], (4, 1))
    assert along_spacing(c, v, np.full(4, 12.0), np.full(4, SPACING)) is None
    near = np.array([[50.0, 50.0 + 16 * k] for k in range(4)])
    assert along_spacing(near, v, np.full(4, 12.0), np.full(4, SPACING)) == 16.0


def test_poisson_darts_keep_their_distance_in_the_metric():
    stretch = Stretch(3.0, np.pi / 6)
    pts = poisson_disk(SQUARE, 6.0, np.random.default_rng(0), metric=stretch.matrix)
    m = stretch.to_metric(pts)
    assert cKDTree(m).query(m, k=2)[0][:, 1].min() >= 6.0 - 1e-9
    expected = expected_samples(SQUARE, 6.0, stretch.area_scale())
    assert len(pts) == pytest.approx(expected, rel=0.1)
    # in pixels each dart's nearest is mostly across the axis
    offset = pts[cKDTree(pts).query(pts, k=2)[1][:, 1]] - pts
    axis = np.array([np.cos(np.pi / 6), np.sin(np.pi / 6)])
    along, across = np.abs(offset @ axis), np.abs(offset @ [-axis[1], axis[0]])
    assert np.mean(across > along) > 0.75


def test_voronoi_cells_in_a_metric_even_out_random_sites_in_it():
    stretch = Stretch(2.5, 0.6)
    rng = np.random.default_rng(4)
    sites = rng.uniform(50, 206, (120, 2))
    raster = VoronoiRaster(SQUARE, 1.0, 1.0, stretch.matrix)
    for _ in range(40):
        sites, has_cell = raster.centroids(sites)
    assert has_cell.all() and SQUARE[sites[:, 1].astype(int), sites[:, 0].astype(int)].all()
    m = stretch.to_metric(sites)
    gaps = cKDTree(m).query(m, k=2)[0][:, 1]
    assert gaps.std() / gaps.mean() < 0.12                 # even in the metric (0.62 at first)
    # and so, in pixels, each site's nearest lies across the axis
    offset = sites[cKDTree(sites).query(sites, k=2)[1][:, 1]] - sites
    axis = np.array([np.cos(0.6), np.sin(0.6)])
    assert np.mean(np.abs(offset @ [-axis[1], axis[0]]) > np.abs(offset @ axis)) > 0.75
    # the identity metric is the plain raster
    plain = VoronoiRaster(SQUARE, 1.0, 2.0)
    same = VoronoiRaster(SQUARE, 1.0, 2.0, np.eye(2))
    probe = rng.uniform(50, 200, (50, 2))
    np.testing.assert_allclose(plain.centroids(probe)[0], same.centroids(probe)[0],
                               atol=1e-9)


def test_a_carry_keeps_its_tracks_apart_in_the_fill_metric():
    from core.track_upkeep import largest_holes, thin_out, uncrowded
    stretch = Stretch(5.5, np.pi / 2)                 # vertical strokes, 44 px apart along
    grid = np.array([[40.0 + SPACING * i, 40.0 + 44.0 * j] for i in range(8) for j in range(4)])
    extra = grid[9] + [0.0, 1.5 * SPACING]            # in line with track 9, overlapping it
    cents = np.concatenate([grid, [extra]])
    ids = np.arange(len(cents))
    # in pixels the newcomer is 1.5 spacings off and crowds nothing; in the metric it does
    assert uncrowded(cents, ids, SPACING).all()
    alive = uncrowded(cents, ids, SPACING, stretch)
    assert not alive[-1] and alive[:-1].all()
    thinned = thin_out(cents, ids, SPACING, 1, stretch=stretch)
    assert not thinned[-1] and thinned[:-1].sum() == len(grid)
    # a hole left by a missing track is found where the track was, and only there
    room = np.zeros((220, 120), bool)            # half a spacing round the tracks, in the metric
    room[18:195, 36:101] = True
    gone = np.delete(grid, 13, axis=0)
    born = largest_holes(room, gone, SPACING, 1, stretch)
    assert len(born) == 1 and np.linalg.norm(stretch.to_metric(born - grid[13])) < 0.6 * SPACING


def test_one_stroke_drawn_in_line_sets_the_spacing_along_the_row():
    """The artist's way to correct the spacing along the strokes: start the next row."""
    from core import Autocompleter

    def fill(strokes):
        ac = Autocompleter(GREY)
        sug = None
        for s in strokes:
            sug = ac.add_stroke(s)
        assert sug is not None and len(sug.exemplar) == len(strokes)
        c = np.array([s.centroid for s in sug.strokes])
        tree, gaps = cKDTree(c), []
        for i, p in enumerate(c):
            ahead = [c[j][1] - p[1] for j in tree.query_ball_point(p, 48.0)
                     if j != i and abs(c[j][0] - p[0]) < 0.3 * SPACING and c[j][1] > p[1] + 8]
            if ahead:
                gaps.append(min(ahead))
        return len(sug.strokes), float(np.median(gaps)), sug.stretch.along

    lone = row(np.pi / 2, 16.0)                   # 16 px strokes: 20 px apart along them
    started = lone + [Stroke(lone[2].points + [0.0, 32.0])]      # the next row, 32 px on
    n_lone, gap_lone, along_lone = fill(lone)
    n_started, gap_started, along_started = fill(started)
    assert along_lone == pytest.approx(20.0) and along_started == pytest.approx(32.0)
    # the nearest stroke straight ahead: a little past the spacing along (not all lie in
    # exact lines); and the count falls as 20 / 32 would have it (0.625; measured 0.66)
    assert 18 < gap_lone < 30 and gap_started > 1.25 * gap_lone
    assert n_started < 0.75 * n_lone


def arc(centre, angle, length, bend, points=12):
    """A stroke ``length`` px along ``angle``, bowed sideways by ``bend`` of its length."""
    t = np.linspace(-0.5, 0.5, points)
    d = np.array([np.cos(angle), np.sin(angle)])
    n = np.array([-d[1], d[0]])
    bow = bend * length * (1 - 4 * t ** 2)
    return Stroke(np.asarray(centre) + t[:, None] * length * d + bow[:, None] * n)


@pytest.mark.parametrize("angle, bend", [(np.pi / 2, 0.08), (0.6, 0.08), (0.6, 0.0)])
def test_slightly_curved_and_oblique_strokes_keep_apart(angle, bend):
    # a direction from the first point leans towards the bulge (6 degrees at this bend):
    # as the axis it made the vertical arcs touch 19-31%; quadrants at 34 degrees to the
    # straight oblique strokes (a global frame at 0) let them chain, 11-24%
    perp = np.array([-np.sin(angle), np.cos(angle)])
    ex = [arc(np.array([128.0, 128.0]) + (k - 2.5) * SPACING * perp, angle, 5 * SPACING, bend)
          for k in range(6)]
    shares = []
    for seed in (1, 2, 3):
        res = synthesize_detailed(ex, GREY, SQUARE, radius=SPACING, existing=ex, seed=seed)
        assert abs(np.angle(np.exp(2j * (res.stretch.axis - angle)))) < np.radians(1)
        shares.append(touching_share(res.strokes))
    assert np.mean(shares) < 0.15


def test_the_next_row_of_long_strokes_counts_beyond_two_spacings():
    # 32 px strokes, the next row started 1.75 lengths below: a 24 px gap, three spacings
    ex = row(np.pi / 2, 32.0)
    ex.append(Stroke(ex[2].points + [0.0, 56.0]))
    p, v = stroke_summaries(ex)
    stretch = fill_stretch(ex, p, v, np.zeros(len(ex)), np.full(len(ex), SPACING), 0.0,
                           SQUARE)
    assert stretch.in_line and stretch.along == pytest.approx(56.0)


def test_the_density_slider_scales_a_row_of_long_strokes():
    """Drawn 8 px apart, filled at 5 px: the pattern at the new scale, not neighbours
    1.6 spacings across and strokes packed end to end (30% touching before)."""
    from core import Autocompleter
    ac = Autocompleter(GREY)
    for s in row(np.pi / 2, 32.0):
        ac.add_stroke(s)
    assert ac.suggestion is not None
    shares = [touching_share(ac.regenerate(spacing=5.0, seed=seed).strokes)
              for seed in (1, 2, 3)]
    assert np.mean(shares) < 0.12
    sug = ac.suggestion
    c = sug.stretch.to_metric(np.array([s.centroid for s in sug.strokes]))
    assert 0.8 < np.median(cKDTree(c).query(c, k=2)[0][:, 1]) / 5.0 < 1.15


def test_scattered_ticks_are_spaced_as_in_the_paper_to_the_bit():
    """Short marks scattered about a spacing apart lie in line by chance: that is no
    spacing along them (17-19 of 20 such scatters were stretched 1.5-1.9x)."""
    rng = np.random.default_rng(7)
    for seed in range(4):
        centres = rng.uniform(100, 156, (12, 2))
        ex = [line_stroke(c, 0.4, 0.3 * SPACING) for c in centres]
        ex += [Stroke([c]) for c in rng.uniform(100, 156, (4, 2))]        # and dots
        res = synthesize_detailed(ex, GREY, SQUARE, radius=SPACING, existing=ex, seed=seed)
        flat = synthesize_detailed(ex, GREY, SQUARE, radius=SPACING, existing=ex,
                                   seed=seed, stretch_along=False)
        assert res.stretch.identity
        np.testing.assert_array_equal(res.centroids, flat.centroids)


def test_the_stretch_ramps_up_from_the_threshold():
    from core.anisotropy import MIN_STRETCH, RAMP_END, _taken
    assert _taken(MIN_STRETCH, 1.0) == 1.0
    assert _taken(MIN_STRETCH + 1e-6, 1.0) == pytest.approx(1.0, abs=1e-5)
    assert _taken(RAMP_END, 1.0) == pytest.approx(RAMP_END)
    assert _taken(3.0, 1.0) == 3.0 and _taken(3.0, 0.5) == pytest.approx(1.5)
    # so the density slider never goes backwards: dashes half the drawn spacing long
    from core import Autocompleter
    ac = Autocompleter(GREY)
    for s in hatch_row((120.0, 100.0), 0.4, 6, 6.0, 3.0):
        ac.add_stroke(s)
    counts = [len(ac.regenerate(spacing=s)) for s in (5.6, 5.5, 5.4, 5.3)]
    assert counts == sorted(counts)
