"""Region tools: GrabCut from the exemplar, labels, components, scissors, expansion."""

import cv2
import numpy as np
import pytest

from core import Reference
from core.region import (check_mask, colour_region, combine_regions, expand_region,
                         label_region, nearest_component, scissors_path, scissors_region)
from tests.scenes import disk, hatch_row, regions_scene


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
