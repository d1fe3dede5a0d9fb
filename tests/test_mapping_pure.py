"""The add-on's pure helpers, without Blender: pixel mapping, sequences, saved state."""

import numpy as np
import pytest

from autostroke_addon.pending import SavedSuggestion, decode_mask, encode_mask
from autostroke_addon.reference_map import ReferenceMap, frame_path, sequence_frame


def rotation(axis, angle):
    c, s = np.cos(angle), np.sin(angle)
    x, y, z = axis
    k = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    m = np.eye(4)
    m[:3, :3] = np.eye(3) + s * k + (1 - c) * k @ k
    return m


def plane_map(world):
    """A 200 x 100 image on a 4 x 2 plane (local XY), placed by ``world``."""
    return ReferenceMap((200, 100), np.linalg.inv(world), world, np.array([-2.0, -1.0]),
                        np.array([2.0, 1.0]))


def test_pixels_go_along_the_line_of_sight_and_back_onto_the_drawing_plane():
    # reference plane facing -Y (as Import Images as Planes makes it), turned 30 deg about Z
    world = rotation((0, 0, 1), np.radians(30)) @ rotation((1, 0, 0), np.pi / 2)
    world[:3, 3] = (0.2, 0.5, 0.1)
    mapping = plane_map(world)
    l2w = rotation((0, 0, 1), np.radians(10))
    l2w[:3, 3] = (0.1, -0.3, 0.0)
    pix = np.array([[10.0, 10.0], [100.0, 50.0], [190.0, 80.0]])
    local = mapping.local_from_pixels(pix, 0.02, l2w)
    np.testing.assert_allclose(local[:, 1], 0.02, atol=1e-12)          # on the plane
    back, plane_y = mapping.pixels_from_local(local, l2w)
    np.testing.assert_allclose(back, pix, atol=1e-9)
    np.testing.assert_allclose(plane_y, 0.02)
    # each drawing point and its pixel's point on the reference lie on one line along
    # the drawing plane's normal
    world_pts = local @ l2w[:3, :3].T + l2w[:3, 3]
    normal = ReferenceMap.plane_normal(l2w)
    on_ref = mapping.world_from_pixels(pix)
    np.testing.assert_allclose(np.cross(on_ref - world_pts, normal), 0, atol=1e-9)


def test_a_view_direction_replaces_the_plane_normal():
    world = rotation((1, 0, 0), np.pi / 2)
    mapping = plane_map(world)
    l2w = np.eye(4)
    sight = np.array([0.3, 1.0, -0.2])
    pix = np.array([[50.0, 20.0]])
    local = mapping.local_from_pixels(pix, -0.5, l2w, sight=sight)
    back, _ = mapping.pixels_from_local(local, l2w, sight=sight)
    np.testing.assert_allclose(back, pix, atol=1e-9)
    d = mapping.world_from_pixels(pix)[0] - local[0]
    np.testing.assert_allclose(np.cross(d, sight), 0, atol=1e-9)
    # seen straight on instead, the same point shows another pixel
    other, _ = mapping.pixels_from_local(local, l2w)
    assert np.linalg.norm(other - pix) > 1.0


def test_a_line_of_sight_parallel_to_the_reference_gives_no_pixel():
    mapping = plane_map(rotation((1, 0, 0), np.pi / 2))       # plane contains X and Z
    pix, _ = mapping.pixels_from_local(np.zeros((1, 3)), np.eye(4), sight=(1.0, 0.0, 0.0))
    assert np.isnan(pix).all()


@pytest.mark.parametrize("scene, start, offset, duration, cyclic, expected", [
    (1, 1, 0, 48, False, 1), (10, 1, 0, 48, False, 10), (60, 1, 0, 48, False, 48),
    (0, 1, 0, 48, False, 1), (60, 1, 0, 48, True, 12), (49, 1, 0, 48, True, 1),
    (10, 5, 0, 48, False, 6), (10, 1, 100, 48, False, 110)])
def test_sequence_frames_follow_blenders_image_user(scene, start, offset, duration, cyclic,
                                                   expected):
    assert sequence_frame(scene, start, offset, duration, cyclic) == expected


def test_sequence_files_keep_their_padding():
    assert frame_path("/shots/s01_v2_0001.png", 37).name == "s01_v2_0037.png"
    assert frame_path("plate.1001.exr", 1002).name == "plate.1002.exr"
    with pytest.raises(ValueError, match="no frame number"):
        frame_path("plate.png", 3)


def test_a_saved_suggestion_round_trips():
    mask = np.zeros((30, 40), bool)
    mask[5:20, 10:35] = True
    saved = SavedSuggestion("Ink", 12, "abc", [-(2 ** 63), 5, 2 ** 63 - 1],
                            (6.5, 0.1, -0.2, True), 0.25, encode_mask(mask),
                            encode_mask(~mask), (30, 40), int(mask.sum()))
    back = SavedSuggestion.from_property(saved.to_property())
    assert back == saved
    np.testing.assert_array_equal(decode_mask(back.region, (30, 40)), mask)
    assert not decode_mask(back.region, (31, 40)).any()        # another image: empty


def test_the_pure_helpers_import_without_blender():
    import subprocess
    import sys
    from pathlib import Path

    code = ("import sys; sys.modules['bpy'] = None; sys.modules['mathutils'] = None\n"
            "import autostroke_addon.reference_map, autostroke_addon.strokes, "
            "autostroke_addon.pending, autostroke_addon.gp_adapter, "
            "autostroke_addon.worker_session\n"
            "assert 'bpy' not in [m for m, v in sys.modules.items() if v is not None]\n")
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr


def test_references_past_the_limit_are_analysed_on_a_smaller_grid():
    from autostroke_addon.reference_map import analysis_size, fitted
    from core.limits import MAX_REFERENCE_PIXELS

    assert analysis_size(2048, 1536) == (2048, 1536)
    w, h = analysis_size(6000, 4000)
    assert w * h <= MAX_REFERENCE_PIXELS and abs(w / h - 1.5) < 1e-3
    small = fitted(np.zeros((4000, 6000, 3), np.uint8))
    assert small.shape == (h, w, 3)
