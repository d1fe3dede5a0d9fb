"""Region tools: GrabCut from the exemplar, labels, components, scissors, expansion."""

import cv2
import numpy as np
import pytest

from core import Reference, Stroke
from core.region import colour_region, label_region, nearest_component
from core.region_edit import (check_mask, combine_regions, expand_region, scissors_path,
                              scissors_region)
from fixtures.scenes import disk, hatch_row, regions_scene


@pytest.fixture(scope="module")
def scene():
    img, d, sq = regions_scene()
    return Reference.from_array(img), d, sq


def test_grabcut_finds_the_disk_and_is_repeatable(scene):
    ref, d, sq = scene
    ex = hatch_row((80, 85), np.pi / 4, 5, 6.0, 10)
    a = colour_region(ref, ex)
    b = colour_region(ref, ex)
    assert (a & d).sum() / (a | d).sum() > 0.9
    np.testing.assert_array_equal(a, b)
    assert not (a & sq).any()


def test_nearest_component_keeps_the_part_by_the_stroke():
    mask = np.zeros((50, 100), bool)
    mask[10:20, 10:20] = True
    mask[10:20, 70:90] = True
    near = nearest_component(mask, (95.0, 40.0))          # outside both: nearest wins
    assert near[15, 80] and not near[15, 15]
    assert nearest_component(mask, (12.0, 12.0))[15, 15]
    assert not nearest_component(np.zeros((5, 5), bool), (1, 1)).any()


def test_scissors_snap_to_the_edge_and_the_loop_has_no_holes(scene):
    ref, d, _ = scene
    t = np.linspace(0, 2 * np.pi, 7, endpoint=False)
    anchors = np.column_stack([89.6 + 53 * np.cos(t), 102.4 + 53 * np.sin(t)])
    region = scissors_region(ref, anchors)
    assert (region & d).sum() / (region | d).sum() > 0.95
    holes, _ = cv2.connectedComponents((~region).astype(np.uint8))
    assert holes - 1 == 1                               # only the outside
    path = scissors_path(ref, anchors)
    # the wire goes through every anchor, in order
    hits = [np.argmin(np.hypot(*(path - np.round(a - 0.5)).T)) for a in anchors]
    assert hits == sorted(hits)


@pytest.mark.parametrize("anchors, message", [
    ([(1, 1), (5, 5)], "three points"),
    ([(1, 1), (5, 5), (np.nan, 3)], "NaN"),
    (np.zeros((3, 3)), r"\(P, 2\)"),
])
def test_bad_scissors_input(scene, anchors, message):
    with pytest.raises(ValueError, match=message):
        scissors_region(scene[0], anchors)


def test_expand_is_a_round_growth_by_the_width():
    d = disk((200, 200), (100, 100), 40)
    grown = expand_region(d, 10)
    np.testing.assert_allclose(grown.sum() / d.sum(), (50 / 40) ** 2, rtol=0.03)
    np.testing.assert_array_equal(expand_region(d, 0), d)
    with pytest.raises(ValueError, match="zero or more"):
        expand_region(d, -1)


def test_combine_and_check_masks():
    a = np.zeros((4, 4), bool)
    a[:2] = True
    b = np.zeros((4, 4), bool)
    b[:, :2] = True
    assert combine_regions(a, b, "add").sum() == 12
    assert combine_regions(a, b, "subtract").sum() == 4
    assert (combine_regions(a, b, "new") == b).all()
    with pytest.raises(ValueError, match="no region to subtract"):
        combine_regions(None, b, "subtract")
    assert check_mask(np.ones((4, 4), np.uint8), (4, 4)).dtype == bool
    with pytest.raises(ValueError, match="boolean"):
        check_mask(np.array([["a"] * 4] * 4), (4, 4))


def test_label_region_is_the_label():
    img = np.zeros((10, 10, 3), np.uint8)
    labels = np.zeros((10, 10), int)
    labels[:, 5:] = 3
    ref = Reference.from_array(img, labels=labels)
    assert label_region(ref, 3).sum() == 50


# ---- texture: two materials of one colour, and the region's scale -------------------

def brick_in_gravel():
    from fixtures.texture_scenes import collage_cases
    return next(c for c in collage_cases() if c.name == "blob brick in gravel")


def middle_out_hatch(shape, ref, count):
    from fixtures.texture_scenes import hatch_strokes
    return hatch_strokes(shape, ref.lightness)[:count]


def test_two_touching_textures_of_one_colour_separate(monkeypatch):
    case = brick_in_gravel()
    ref = Reference.from_array((case.image * 255).astype(np.uint8))
    brick, gravel = case.shapes
    # both textures were recoloured to one mean colour
    lab = ref.lab * 10
    assert np.abs(lab[brick.mask].mean(0) - lab[gravel.mask].mean(0)).max() < 2.0
    for shape in (brick, gravel):
        region = colour_region(ref, middle_out_hatch(shape, ref, 8))
        inter = (region & shape.mask).sum()
        assert inter / region.sum() > 0.95, shape.name               # precision
        assert inter / (region | shape.mask).sum() > 0.9, shape.name  # IoU
    # colour alone runs into the neighbour: the texture split is what separates them
    import core.region as region_module
    monkeypatch.setattr(region_module, "split_by_texture", lambda tex, fg, *seeds, **keywords: fg)
    colour_only = colour_region(ref, middle_out_hatch(brick, ref, 8))
    assert (colour_only & brick.mask).sum() / colour_only.sum() < 0.5


def test_one_colour_is_not_split_by_its_own_texture():
    from fixtures.texture_scenes import one_material_cases
    case = next(c for c in one_material_cases() if c.name.startswith("gravel (red)"))
    ref = Reference.from_array((case.image * 255).astype(np.uint8))
    shape = case.shapes[0]
    region = colour_region(ref, middle_out_hatch(shape, ref, 8))
    assert (region & shape.mask).sum() / (region | shape.mask).sum() > 0.95


def upscaled(ref_img, factor):
    h, w = ref_img.shape[:2]
    return cv2.resize(ref_img, (w * factor, h * factor), interpolation=cv2.INTER_CUBIC)


def scaled_strokes(strokes, factor):
    return [s.replace(points=s.points * factor) for s in strokes]


def test_the_same_square_region_on_a_reference_and_its_4x_upscale():
    img = np.full((512, 512, 3), 210, np.uint8)
    img[64:448, 64:448] = (70, 110, 170)
    ex = hatch_row((200, 200), np.pi / 4, 6, 10.0, 16.0)
    small = colour_region(Reference.from_array(img), ex)
    big = colour_region(Reference.from_array(upscaled(img, 4)), scaled_strokes(ex, 4))
    truth = np.zeros((512, 512), bool)
    truth[64:448, 64:448] = True
    assert (small & truth).sum() / (small | truth).sum() > 0.98
    back = cv2.resize(big.astype(np.uint8), (512, 512), interpolation=cv2.INTER_AREA) > 0
    assert (small & back).sum() / (small | back).sum() >= 0.95
    assert big.sum() / small.sum() == pytest.approx(16, rel=0.05)


def test_the_same_textured_region_on_a_reference_and_its_4x_upscale():
    case = brick_in_gravel()
    img = (case.image * 255).astype(np.uint8)
    ref = Reference.from_array(img)
    ex = middle_out_hatch(case.shapes[0], ref, 8)
    small = colour_region(ref, ex)
    big = colour_region(Reference.from_array(upscaled(img, 4)), scaled_strokes(ex, 4))
    back = cv2.resize(big.astype(np.uint8), img.shape[1::-1], interpolation=cv2.INTER_AREA) > 0
    assert (small & back).sum() / (small | back).sum() >= 0.95


def test_a_small_region_on_a_big_reference_is_found_at_the_strokes_scale():
    size = 3000
    img = np.full((size, size, 3), 235, np.uint8)
    blob = disk((size, size), (1500, 1500), 90)
    img[blob] = (30, 90, 160)
    region = colour_region(Reference.from_array(img), hatch_row((1470, 1440), np.pi / 4,
                                                                5, 8.0, 12))
    assert (region & blob).sum() / (region | blob).sum() > 0.95


def test_texture_features_are_cached_per_spacing_and_bounded():
    from core.texture import _CACHE_ENTRIES, spacing_bucket, texture_features
    ref = Reference.from_array(np.random.default_rng(5).integers(0, 255, (96, 96, 3),
                                                                 dtype=np.uint8))
    a = texture_features(ref, 7.0)
    assert texture_features(ref, 7.2) is a                  # one quarter-octave bucket
    for s in (3.0, 5.0, 9.0, 14.0, 20.0):
        texture_features(ref, s)
    assert len(ref.__dict__["_texture_cache"]) == _CACHE_ENTRIES
    assert spacing_bucket(7.0) not in ref.__dict__["_texture_cache"]
    with pytest.raises(ValueError, match="positive"):
        texture_features(ref, 0.0)


def test_built_in_labels_hold_a_textured_material_in_one_label():
    from core.texture import material_labels
    from fixtures.texture_scenes import collage_cases, one_material_cases
    for case in (next(c for c in collage_cases() if c.name == "split gravel | brick"),
                 next(c for c in one_material_cases() if c.name.startswith("gravel (red)"))):
        ref = Reference.from_array((case.image * 255).astype(np.uint8))
        gravel = case.shapes[0]
        assert ref.label_source == "graph-segmentation"
        x, y = middle_out_hatch(gravel, ref, 1)[0].centroid.astype(int)
        # the segmentation cuts the gravel into many pieces; its material is the gravel
        segment = ref.labels == ref.labels[y, x]
        assert (segment & gravel.mask).sum() < 0.5 * gravel.mask.sum(), case.name
        material = label_region(ref, int(material_labels(ref)[y, x]))
        assert (material & gravel.mask).sum() > 0.85 * gravel.mask.sum(), case.name
    # a neighbour of another colour stays out (one of the same colour may join: the
    # texture split of the colour region is what tells those apart)
    assert (material & ~gravel.mask).sum() < 0.05 * (~gravel.mask).sum()
    # the caller's labels are taken as they are
    user = Reference.from_array((case.image * 255).astype(np.uint8), labels=ref.labels + 1)
    assert material_labels(user) is user.labels


def test_strokes_that_move_on_to_the_neighbour_material_take_its_region():
    case = brick_in_gravel()
    ref = Reference.from_array((case.image * 255).astype(np.uint8))
    brick, gravel = case.shapes
    # six strokes on the brick blob, then the first one on the gravel around it
    ex = middle_out_hatch(brick, ref, 6) + middle_out_hatch(gravel, ref, 1)
    region = colour_region(ref, ex)
    inter = (region & gravel.mask).sum()
    assert inter / region.sum() > 0.95
    assert inter / (region | gravel.mask).sum() > 0.9
    # strokes drawn over both materials in turn mean one material: nothing is split off
    both = [s for pair in zip(middle_out_hatch(brick, ref, 4),
                              middle_out_hatch(gravel, ref, 4)) for s in pair]
    whole = colour_region(ref, both)
    assert whole.sum() > 0.9 * ref.shape[0] * ref.shape[1]


def test_an_object_of_several_colours_is_not_split_by_texture(monkeypatch):
    from fixtures.texture_scenes import object_cases
    case = next(c for c in object_cases() if c.name == "cat face (ellipse) on grass")
    ref = Reference.from_array((case.image * 255).astype(np.uint8))
    face = case.shapes[0]
    # strokes on the fur; the eyes and the nose differ from it in colour and in texture
    region = colour_region(ref, middle_out_hatch(face, ref, 20))
    assert (region & face.mask).sum() / (region | face.mask).sum() > 0.95
    # without the colour check the texture split cuts the face at its eyes (the face is
    # also an island of its colours on the grass, whose higher bar for a split protects
    # it too: both are lifted)
    import core.region as region_module
    monkeypatch.setattr(region_module, "SPLIT_MAX_COLOUR", np.inf)
    monkeypatch.setattr(region_module, "ISLAND_SEPARATION", 0.0)
    cut = colour_region(ref, middle_out_hatch(face, ref, 20))
    assert (cut & face.mask).sum() / (cut | face.mask).sum() < 0.8


def test_a_label_bounds_the_exemplars_colour_and_keeps_an_objects_other_colours():
    from core.region import ColourRegion, bound_by_label
    yy, xx = np.mgrid[:120, :160]
    region = (xx < 140) & (yy < 100)               # the colour region runs on to x = 140
    eye = np.hypot(xx - 30, yy - 40) < 9            # a part of another colour inside it
    like = region & ~eye
    label = xx < 80                                 # the object's segment ends at x = 80,
    label |= (xx < 82) & (yy % 10 < 2)              # with a ragged rim a pixel or two wide,
    label &= ~eye                                   # the eye is a segment of its own
    label[50:52, 66:80] = False                     # and a notch two pixels wide
    out = bound_by_label(ColourRegion(region, like), label, spacing=9.0)
    # the same-coloured neighbour goes (the opening leaves its convex corners, apart)
    assert not nearest_component(out, (40.0, 60.0))[:, 88:].any()
    assert out[:, 88:].sum() < 10
    assert out[eye].all()                           # the eye stays
    assert out[50:52, 60:80].all() and out[(yy < 100) & (xx < 78)].all()
    # a plain intersection would lose the eye and the notch
    assert not (region & label)[eye].any()
    with pytest.raises(ValueError, match="shape"):
        bound_by_label(ColourRegion(region, like), label[:10], spacing=9.0)
    with pytest.raises(ValueError, match="positive"):
        bound_by_label(ColourRegion(region, like), label, spacing=0.0)


def test_parts_of_other_colours_beyond_the_objects_outline_are_a_neighbour(monkeypatch):
    from core.region import ColourRegion, bound_by_label
    yy, xx = np.mgrid[:120, :160]
    face = np.hypot(xx - 60, yy - 70) < 35
    eye = np.hypot(xx - 88, yy - 70) < 9            # another colour, out to the face's rim
    lobe = (np.abs(xx - 60) < 14) & (yy < 40)       # another colour, beyond the face
    region = face | eye | lobe
    like = face & ~eye
    label = face & ~eye
    for point in ((60.0, 70.0), None):
        out = bound_by_label(ColourRegion(region, like), label, 9.0, point)
        assert out[face].all() and out[eye & face].all()
        assert not out[lobe & (yy < 30)].any()
    # the real case: a cat face pasted on a coffee cup, its white fur like the cup's
    # inside; GrabCut's colour region ran into the cup (precision 0.80) at every stroke
    # from the 4th to the 26th
    from core import Autocompleter
    from fixtures.texture_scenes import object_cases
    import core.region as region_module
    case = next(c for c in object_cases() if c.name == "cat face (blob) on coffee")
    ref = Reference.from_array((case.image * 255).astype(np.uint8))
    cat = case.shapes[0]
    strokes = middle_out_hatch(cat, ref, 16)

    def precisions():
        ac, out = Autocompleter(ref, seed=0), []
        for k, stroke in enumerate(strokes, 1):
            sug = ac.add_stroke(stroke)
            if k in (4, 10, 16):
                region = sug.inferred_region
                out.append((region & cat.mask).sum() / region.sum())
        return out

    assert min(precisions()) > 0.95
    monkeypatch.setattr(region_module, "_agreed_hull",
                        lambda agreed, point, box: np.ones((box[1] - box[0], box[3] - box[2]),
                                                           bool))
    assert max(precisions()) < 0.9


def grass_blob_in_gravel():
    from fixtures.texture_scenes import collage_cases
    case = next(c for c in collage_cases() if c.name == "blob grass in gravel")
    ref = Reference.from_array((case.image * 255).astype(np.uint8))
    return ref, case.shapes[0]


def test_grass_in_gravel_of_one_colour_separates_after_the_clusters_are_refined(
        monkeypatch):
    ref, grass = grass_blob_in_gravel()
    ex = middle_out_hatch(grass, ref, 20)
    region = colour_region(ref, ex)
    assert (region & grass.mask).sum() / (region | grass.mask).sum() > 0.88
    assert (region & grass.mask).sum() / region.sum() > 0.92
    # k-means alone cuts within the materials: too few deviations apart, no split
    import core.region as region_module
    monkeypatch.setattr(region_module, "SPLIT_REFINE", 0)
    monkeypatch.setattr(region_module, "SPLIT_RESTARTS", ())
    monkeypatch.setattr(region_module, "GROWN_SEPARATION", np.inf)
    unrefined = colour_region(ref, ex)
    assert (unrefined & grass.mask).sum() / (unrefined | grass.mask).sum() < 0.5


def test_the_shapes_of_detail_tell_grass_from_gravel_where_its_energy_does_not(
        monkeypatch):
    ref, grass = grass_blob_in_gravel()
    ex = middle_out_hatch(grass, ref, 20)
    assert (colour_region(ref, ex) & grass.mask).sum() / grass.mask.sum() > 0.9
    # without the local binary patterns, contrast, Laplacian energy and coherence alone
    import core.region as region_module
    monkeypatch.setattr(region_module, "TEXTURE_CHANNELS", slice(3, 10))
    plain = colour_region(ref, ex)
    assert (plain & grass.mask).sum() / (plain | grass.mask).sum() < 0.5


def test_a_thin_shape_of_one_material_is_not_split_at_its_thin_parts():
    from fixtures.texture_scenes import one_material_cases
    case = next(c for c in one_material_cases() if c.name == "brick horse on chelsea")
    ref = Reference.from_array((case.image * 255).astype(np.uint8))
    horse = case.shapes[0]
    region = colour_region(ref, middle_out_hatch(horse, ref, 40))
    # the head, the neck and the hind legs are brick as the body is
    assert (region & horse.mask).sum() / (region | horse.mask).sum() > 0.8


def collage(name):
    """The reference of the benchmark's collage ``name`` and its shapes."""
    from fixtures.texture_scenes import collage_cases
    case = next(c for c in collage_cases() if c.name == name)
    return Reference.from_array((case.image * 255).astype(np.uint8)), case.shapes


def test_gravel_in_the_moon_is_cut_where_the_split_the_strokes_start_puts_it(monkeypatch):
    ref, (gravel, _) = collage("blob gravel in moon")
    ex = middle_out_hatch(gravel, ref, 20)
    region = colour_region(ref, ex)
    assert (region & gravel.mask).sum() / (region | gravel.mask).sum() > 0.9
    assert (region & gravel.mask).sum() / region.sum() > 0.94
    # k-means's own split puts the moon's rocky rims with the gravel
    import core.region as region_module
    monkeypatch.setattr(region_module, "SEEDED_SEPARATION", np.inf)
    monkeypatch.setattr(region_module, "SPLIT_RESTARTS", ())
    unseeded = colour_region(ref, ex)
    assert (unseeded & gravel.mask).sum() / unseeded.sum() < 0.88


def test_the_moon_round_a_gravel_blob_keeps_its_rocky_rims(monkeypatch):
    from fixtures.texture_scenes import collage_cases
    case = next(c for c in collage_cases() if c.name == "blob gravel in moon")
    ref = Reference.from_array((case.image * 255).astype(np.uint8))
    gravel, moon = case.shapes
    # hatched on the moon's plains, far from the blob; the craters that touch the blob
    # are rough as the gravel is, but they are the moon's
    for count in (2, 10):
        region = colour_region(ref, middle_out_hatch(moon, ref, count))
        assert (region & moon.mask).sum() / (region | moon.mask).sum() > 0.96, count
        assert (region & moon.mask).sum() / region.sum() > 0.98, count
    # k-means's cut, refined from where it starts, leaves the rims with the gravel
    import core.region as region_module
    monkeypatch.setattr(region_module, "SPLIT_RESTARTS", ())
    first = colour_region(ref, middle_out_hatch(moon, ref, 10))
    assert (first & moon.mask).sum() / (first | moon.mask).sum() < 0.94


@pytest.mark.parametrize("name", ["brick", "grass", "gravel", "moon"])
def test_one_photographed_material_is_not_split_by_the_strokes_own_split(name):
    from fixtures.texture_scenes import HUES, Shape, blob, recolour, texture
    image = recolour(texture(name), HUES["red"])
    ref = Reference.from_array((image * 255).astype(np.uint8))
    for k, centre in enumerate([(160, 160), (90, 80), (230, 210)]):
        patch = Shape("patch", blob((320, 320), centre, 60, phase=k), 0.7, 7.0)
        region = colour_region(ref, middle_out_hatch(patch, ref, 20))
        assert region.mean() > 0.95, (name, centre)


def test_the_next_strokes_on_a_small_region_of_a_big_reference_reuse_its_window(monkeypatch):
    import core.texture as texture_module
    from core.texture import crop_features
    img = np.full((1600, 1600, 3), 210, np.uint8)
    img[200:700, 300:800] = (70, 110, 170)
    ref = Reference.from_array(img)
    strokes = hatch_row((420, 380), np.pi / 4, 10, 14.0, 22.4)
    computed = []
    real = texture_module._compute
    monkeypatch.setattr(texture_module, "_compute",
                        lambda rgb, spacing: computed.append(rgb.shape) or real(rgb, spacing))
    first = colour_region(ref, strokes[:8])
    assert len(computed) == 2            # the whole picture, then the window round the square
    second = colour_region(ref, strokes[:9])
    assert len(computed) == 2            # the ninth stroke finds the same window again
    square = np.zeros(ref.shape, bool)
    square[200:700, 300:800] = True
    for region in (first, second):
        assert (region & square).sum() / (region | square).sum() > 0.97
    with pytest.raises(ValueError, match="within"):
        crop_features(ref, (0, 2000, 0, 10), 14.0)


def test_a_flat_colour_is_one_region_whichever_split_is_tried():
    # seen from the strokes, a flat colour is all one cluster: the seeded split has
    # nothing to start from and must say so, not divide by an empty cluster
    ref = Reference(np.full((96, 96, 3), 0.8, np.float32))
    strokes = [Stroke([[x, 20.0], [x + 4, 30.0]]) for x in (20.0, 26.0, 32.0, 38.0)]
    assert colour_region(ref, strokes).all()


def test_a_label_that_runs_on_past_the_colour_region_bounds_nothing(monkeypatch):
    from core.region import ColourRegion, bound_by_label, colour_region_parts, exemplar_spacing
    from core.texture import material_labels
    from fixtures.texture_scenes import collage_cases
    # a tiny scene: the label cuts a band out of the region and runs on far beyond it
    yy, xx = np.mgrid[:100, :200]
    region = xx < 60
    label = ~region | ((xx < 60) & ((xx < 20) | (xx > 40)))
    like = np.ones_like(region)
    np.testing.assert_array_equal(bound_by_label(ColourRegion(region, like), label, 6.0),
                                  region)
    # a label about the region's own size still cuts the band
    small = label & (xx < 80)
    assert not bound_by_label(ColourRegion(region, like), small, 6.0)[:, 22:38].any()
    # the real case: the built-in segmentation put a brick blob's lighter columns in a
    # label of their own and the rest of the blob in the grass round it
    case = next(c for c in collage_cases() if c.name == "blob brick in grass")
    ref = Reference.from_array((case.image * 255).astype(np.uint8))
    brick = case.shapes[0]
    ex = middle_out_hatch(brick, ref, 2)
    x, y = ex[-1].centroid.astype(int)
    label = label_region(ref, int(material_labels(ref)[y, x]))
    colour = colour_region_parts(ref, ex)
    spacing = exemplar_spacing(ex)
    out = bound_by_label(colour, label, spacing)
    assert (out & brick.mask).sum() / (out | brick.mask).sum() > 0.9
    import core.region as region_module
    monkeypatch.setattr(region_module, "LABEL_MAX_SPILL", np.inf)
    cut = bound_by_label(colour, label, spacing)
    assert (cut & brick.mask).sum() / (cut | brick.mask).sum() < 0.8


def test_an_objects_parts_of_other_colours_join_its_region():
    from core.region import colour_region_parts, complete_object
    from fixtures.texture_scenes import collage_cases, object_cases
    case = next(c for c in object_cases() if c.name == "coffee cup (ellipse) on gravel")
    ref = Reference.from_array((case.image * 255).astype(np.uint8))
    cup = case.shapes[0]
    # forty strokes from the middle out, over the crema and the cup's dark side
    ex = middle_out_hatch(cup, ref, 40)
    colour = colour_region_parts(ref, ex)
    iou = (colour.region & cup.mask).sum() / (colour.region | cup.mask).sum()
    assert iou < 0.8                       # the colour leaves the lit saucer out
    whole = complete_object(ref, ex, colour)
    assert (whole & cup.mask).sum() / (whole | cup.mask).sum() > 0.9
    assert (whole & cup.mask).sum() / whole.sum() > 0.97     # and not the gravel round it
    # the spoon's handle on the rim is of the white rim's colours, which GrabCut left out
    # of the colour region: probable background to the object's GrabCut, not sure
    assert whole[92, 230] and not colour.region[92, 230]
    assert colour.other_material is not None and not colour.other_material[92, 230]
    # strokes of one material's colour keep their colour region as it was
    case = next(c for c in collage_cases() if c.name == "blob brick in moon")
    ref = Reference.from_array((case.image * 255).astype(np.uint8))
    ex = middle_out_hatch(case.shapes[0], ref, 20)
    colour = colour_region_parts(ref, ex)
    np.testing.assert_array_equal(complete_object(ref, ex, colour), colour.region)


@pytest.mark.parametrize("transpose", [False, True])
def test_a_thin_band_of_gravel_across_grass_of_one_colour_separates(monkeypatch, transpose):
    from fixtures.texture_scenes import collage_cases
    case = next(c for c in collage_cases() if c.name == "sliver gravel across grass")
    image, band = case.image, case.shapes[0].mask
    if transpose:                  # the same band running steeply down the picture
        image, band = image.transpose(1, 0, 2).copy(), band.T.copy()
    ref = Reference.from_array((image * 255).astype(np.uint8))
    from fixtures.texture_scenes import Shape
    sliver = Shape("sliver", band, np.pi / 10 if transpose else np.pi / 2.5, 6.0)
    ex = middle_out_hatch(sliver, ref, 12)
    region = colour_region(ref, ex)
    # six spacings across, 12% of the picture: grown from the strokes, the band, its
    # edge cut again between the two sides' inner pixels (0.78 / 0.80 before)
    assert (region & band).sum() / (region | band).sum() > 0.795
    assert (region & band).sum() / region.sum() > 0.82
    # the split of the whole region finds no second material: the band took it all
    import core.region as region_module
    monkeypatch.setattr(region_module, "GROWN_SEPARATION", np.inf)
    whole = colour_region(ref, ex)
    assert (whole & band).sum() / whole.sum() < 0.3


def test_strokes_that_move_off_a_thin_band_onto_the_material_round_it_take_that_material():
    from fixtures.texture_scenes import collage_cases
    case = next(c for c in collage_cases() if c.name == "sliver gravel across grass")
    ref = Reference.from_array((case.image * 255).astype(np.uint8))
    band, above, below = case.shapes
    # 30 strokes on the gravel band, then the first one on the grass above it: the band is
    # found grown from the strokes (too thin for the clusters), and the artist left it
    ex = middle_out_hatch(band, ref, 30) + middle_out_hatch(above, ref, 1)
    region = colour_region(ref, ex)
    assert (region & band.mask).sum() < 0.25 * band.mask.sum()
    assert (region & above.mask).sum() > 0.9 * above.mask.sum()
    # the grass below, parted from the strokes by the band, is left to its own strokes
    # by the session (core.region.nearest_component); the region holds both sides
    assert (region & below.mask).sum() > 0.9 * below.mask.sum()
    # without the last stroke the artist is still on the band
    on_band = colour_region(ref, ex[:-1])
    assert (on_band & band.mask).sum() / on_band.sum() > 0.75


@pytest.mark.parametrize("name, centre, count", [("brick", (250, 160), 15),
                                                 ("moon", (160, 70), 30)])
def test_one_photographed_material_is_not_cut_by_a_split_grown_from_the_strokes(
        name, centre, count):
    from fixtures.texture_scenes import HUES, Shape, blob, recolour, texture
    image = recolour(texture(name), HUES["red"])
    ref = Reference.from_array((image * 255).astype(np.uint8))
    patch = Shape("patch", blob((320, 320), centre, 50, phase=sum(centre)),
                  0.3 + centre[0] / 300, 6.0)
    # grown from these strokes, the brick wall's side is thick (11 spacings from its edge,
    # 4.0 deviations apart) and the moon's a crater of 3.5% (8 deviations): neither is
    # a thin shape of another material
    region = colour_region(ref, middle_out_hatch(patch, ref, count))
    assert region.mean() > 0.95


def test_a_flat_colour_region_never_pays_for_texture_statistics():
    # a square of one colour on another: nothing for a texture split to part, so the
    # statistics (most of the region step's first run at a spacing) are never made; the
    # same strokes over a photographed texture make them
    from pathlib import Path

    from core.texture import texture_features
    flat = np.full((400, 400, 3), 210, np.uint8)
    flat[60:340, 60:340] = (70, 110, 170)
    strokes = hatch_row((150, 150), np.pi / 4, 5, 10.0, 16.0)
    ref = Reference.from_array(flat)
    region = colour_region(ref, strokes)
    square = np.zeros((400, 400), bool)
    square[60:340, 60:340] = True
    assert (region & square).sum() / (region | square).sum() > 0.95
    tex = texture_features(ref, 10.0)
    assert tex._texture._done is None
    gravel = cv2.imread(str(Path(__file__).parent / "data" / "gravel.png"))[:, :, ::-1]
    photo = Reference.from_array(np.ascontiguousarray(cv2.resize(gravel, (400, 400))))
    assert colour_region(photo, strokes).any()
    assert texture_features(photo, 10.0)._texture._done is not None


# ---- the edge placed finer than the working copy ----------------------------------------

def _two_colour_image(mask, inside=(170, 60, 50), outside=(60, 90, 160), noise=12, seed=3):
    rng = np.random.default_rng(seed)
    img = np.where(mask[..., None], np.array(inside, float), np.array(outside, float))
    img += rng.normal(0, noise, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def test_an_edge_found_a_little_off_is_moved_onto_the_colour_edge():
    from core.region import snapped_to_colour_edges
    yy, xx = np.mgrid[:300, :300]
    truth = (yy - 150) ** 2 + (xx - 150) ** 2 < 90 ** 2
    ref = Reference.from_array(_two_colour_image(truth))
    spacing = 8.0
    for radius in (84, 96):                 # three quarters of a spacing in, then out
        off = (yy - 150) ** 2 + (xx - 150) ** 2 < radius ** 2
        snapped = snapped_to_colour_edges(ref, off, spacing)
        assert (snapped & truth).sum() / (snapped | truth).sum() > 0.98
        assert (off & truth).sum() / (off | truth).sum() < 0.93
    # an edge two spacings off is beyond the band: it moves by at most the band
    far = (yy - 150) ** 2 + (xx - 150) ** 2 < 70 ** 2
    moved = snapped_to_colour_edges(ref, far, spacing)
    assert not (moved & ((yy - 150) ** 2 + (xx - 150) ** 2 > (70 + spacing + 2) ** 2)).any()


def test_a_thin_part_the_working_copy_shaved_gets_its_width_back_and_a_notch_opens():
    from core.region import snapped_to_colour_edges
    truth = np.zeros((240, 240), bool)
    truth[40:120, 40:200] = True            # a body
    truth[120:200, 60:66] = True            # a tail three quarters of a spacing wide
    truth[113:120, 116:136] = False         # a notch 2.5 spacings wide, under one deep
    ref = Reference.from_array(_two_colour_image(truth))
    coarse = np.zeros_like(truth)
    coarse[40:120, 40:200] = True           # the notch bridged...
    coarse[120:196, 62:64] = True           # ...and the tail shaved to two pixels
    snapped = snapped_to_colour_edges(ref, coarse, 8.0)
    assert (snapped & truth).sum() / (snapped | truth).sum() > 0.97
    assert (snapped[130:190, 58:68] == truth[130:190, 58:68]).mean() > 0.95
    assert not snapped[114:120, 118:134].any()


def test_where_two_materials_of_one_colour_meet_the_edge_stays():
    from core.region import snapped_to_colour_edges
    from fixtures.texture_scenes import collage_cases
    case = next(c for c in collage_cases() if c.name == "split gravel | brick")
    ref = Reference.from_array((case.image * 255).astype(np.uint8))
    left = case.shapes[0].mask
    # an edge a little off the true one: colour cannot tell the two apart, so nothing
    # moves by more than a few stray pixels
    off = np.roll(left, 5, axis=1)
    snapped = snapped_to_colour_edges(ref, off, 7.0)
    assert (snapped ^ off).sum() < 0.02 * off.sum()


def _blob_on(name, around, inside_hue, around_hue, phase, size=320):
    """A blob of texture ``name`` on texture ``around``, each recoloured; and its shape."""
    from fixtures.texture_scenes import HUES, Shape, blob, recolour, texture
    mask = blob((size, size), (size * 0.5, size * 0.5), 0.27 * size, phase=phase)
    img = np.where(mask[..., None], recolour(texture(name, size), HUES[inside_hue]),
                   recolour(texture(around, size), HUES[around_hue]))
    return Reference.from_array((img * 255).astype(np.uint8)), Shape(name, mask, np.pi / 4,
                                                                      7.0)


def _iou(region, mask):
    return (region & mask).sum() / (region | mask).sum()


@pytest.mark.parametrize("name, around, phase", [("veneer", "moon", 0), ("tiles", "gravel", 1)])
def test_one_material_ringed_by_other_colours_keeps_its_own_variations(monkeypatch, name,
                                                                      around, phase):
    # a veneer's figure beside its straight grain, tiles beside their grout: two textures
    # at the strokes' scale, one material in an island of its colour
    ref, shape = _blob_on(name, around, "green", "red", phase)
    ex = middle_out_hatch(shape, ref, 8)
    assert _iou(colour_region(ref, ex), shape.mask) > 0.95
    import core.region as region_module
    monkeypatch.setattr(region_module, "ISLAND_SEPARATION", 0.0)
    assert _iou(colour_region(ref, ex), shape.mask) < 0.8


def test_two_materials_of_one_colour_still_part_inside_an_island_of_that_colour(
        monkeypatch):
    # brick inside gravel, both red, the two on the blue moon: the island is both
    # materials, and the clear split between them still holds
    from fixtures.texture_scenes import HUES, Shape, blob, recolour, texture
    size = 320
    island = blob((size, size), (size * 0.5, size * 0.5), 0.42 * size, wobble=0.05)
    brick = blob((size, size), (size * 0.5, size * 0.5), 0.2 * size)
    img = np.where(brick[..., None], recolour(texture("brick", size), HUES["red"]),
                   np.where(island[..., None], recolour(texture("gravel", size), HUES["red"]),
                            recolour(texture("moon", size), HUES["blue"])))
    ref = Reference.from_array((img * 255).astype(np.uint8))
    for mask in (brick, island & ~brick):
        ex = middle_out_hatch(Shape("part", mask, np.pi / 4, 7.0), ref, 8)
        assert _iou(colour_region(ref, ex), mask) > 0.9
    import core.region as region_module
    monkeypatch.setattr(region_module, "ISLAND_SEPARATION", np.inf)
    ex = middle_out_hatch(Shape("brick", brick, np.pi / 4, 7.0), ref, 8)
    assert _iou(colour_region(ref, ex), brick) < 0.5


def test_a_thin_bands_cut_lies_on_its_edges(monkeypatch):
    # a brick band across gravel of one colour: the clusters' means count the pixels whose
    # windows straddle the band's edges, and the cut between them ran past both edges
    ref, (band, *_) = collage("sliver brick across gravel")
    ex = middle_out_hatch(band, ref, 5)
    region = colour_region(ref, ex)
    assert (region & band.mask).sum() / region.sum() > 0.95
    assert _iou(region, band.mask) > 0.92
    import core.region as region_module
    monkeypatch.setattr(region_module, "_rescored_on_cores",
                        lambda tex, feats, region, score: score)
    wide = colour_region(ref, ex)
    assert (wide & band.mask).sum() / wide.sum() < 0.93


def test_a_region_found_again_on_a_crop_is_not_cut_by_the_crops_sides():
    # five short hatches on the cat's pink nose: the crop round the nose found the white
    # chin below it too, cut off by the crop's sides (straight edges on nothing in the
    # picture, 4,588 px); a crop that does not hold what it finds is not used
    import cv2

    from fixtures.texture_scenes import DATA
    rgb = np.ascontiguousarray(cv2.imread(str(DATA / "chelsea.png"))[:, :, ::-1])
    ref = Reference.from_array(rgb)
    region = colour_region(ref, hatch_row((205, 185), np.deg2rad(30), 5, 4, 7))
    ys, xs = np.nonzero(region)
    assert 300 < region.sum() < 2000
    assert xs.min() >= 175 and xs.max() <= 245 and ys.min() >= 170 and ys.max() <= 225


def test_an_objects_other_colours_do_not_run_off_the_picture():
    # hatching the shaded rim of the photographed saucer: its light and shade make it an
    # object of several colours, and the completion took the table round it, 94% of the
    # picture; what reaches the picture's border is the object's surroundings
    import cv2

    from core import Autocompleter
    from fixtures.texture_scenes import DATA
    rgb = np.ascontiguousarray(cv2.imread(str(DATA / "coffee.png"))[:, :, ::-1])
    ac = Autocompleter(Reference.from_array(rgb))
    for stroke in hatch_row((95, 185), np.deg2rad(45), 6, 8, 12):
        suggestion = ac.add_stroke(stroke)
    region = suggestion.region
    assert 0.2 < region.mean() < 0.5
    # the table behind the saucer (the picture's top corners) stays out
    assert not region[:40, :40].any() and not region[:40, -40:].any()


def test_an_objects_parts_along_a_side_the_frame_cuts_it_at_stay():
    from core.region import _within_picture
    inside = np.zeros((60, 80), bool)
    inside[20:60, 30:50] = True              # a subject cut by the bottom of the frame
    parts = np.zeros_like(inside)
    parts[40:60, 50:62] = True               # its other-coloured part, cut there too
    parts[0:15, 0:80] = True                 # a band along the top: its surroundings
    kept = _within_picture(parts, inside)
    assert kept[40:60, 50:62].all() and not kept[0:15].any()


def test_a_look_alike_patch_beside_a_thin_side_is_trimmed_not_its_blurred_edge():
    from core.region import _within_blur_of_confident
    h = w = 160
    yy, xx = np.mgrid[:h, :w]
    band = np.abs(yy - 80) < 12
    # the band's statistics: a step blurred as the split's windows blur it
    val = cv2.GaussianBlur(np.where(band, 8.0, -8.0).astype(np.float32), (0, 0), 5.8)
    # a patch of the neighbour that looks a little like the band, reaching 30 px out
    finger = (np.abs(xx - 60) < 6) & (yy > 40) & (yy < 70)
    val[finger] = 2.5
    side = val > 0
    inner = cv2.distanceTransform(band.astype(np.uint8), cv2.DIST_L2, 3) > 5
    kept = _within_blur_of_confident(val.reshape(-1, 1), np.ones(1), 0.0, inner, side,
                                     4.95)
    assert kept is not None
    assert (kept[band & side]).all()                       # the blurred edge stays
    assert not kept[finger & (yy < 60)].any()              # the patch's far part goes


def test_the_trim_keeps_the_far_half_of_a_thin_dumbbell():
    """Two bands of the shape joined by a neck too thin to hold clear pixels: the far band
    is the shape as much as the near one (the trim used to keep only parts holding a
    stroke, and dropped it)."""
    from core.region import _within_blur_of_confident
    h = w = 160
    yy, xx = np.mgrid[:h, :w]
    near, far = np.abs(yy - 40) < 12, np.abs(yy - 120) < 12
    val = cv2.GaussianBlur(np.where(near | far, 8.0, -8.0).astype(np.float32), (0, 0), 5.8)
    neck = (np.abs(xx - 80) < 3) & (yy > 45) & (yy < 115)
    val[neck & (val < 2.5)] = 2.5                       # the blur keeps a thin neck low
    side = val > 0
    inner = cv2.distanceTransform((near | far).astype(np.uint8), cv2.DIST_L2, 3) > 5
    kept = _within_blur_of_confident(val.reshape(-1, 1), np.ones(1), 0.0, inner, side,
                                     4.95)
    assert kept is not None
    assert kept[near & side].all() and kept[far & side].all()
