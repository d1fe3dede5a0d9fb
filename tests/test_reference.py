from pathlib import Path

import cv2
import numpy as np
import pytest

from core import Reference
from core.reference import sample_nearest

DATA = Path(__file__).parent / "data"


def two_colour(h=40, w=60):
    img = np.zeros((h, w, 3), np.uint8)
    img[:, : w // 2] = (220, 30, 30)     # red left
    img[:, w // 2:] = (30, 30, 220)      # blue right
    return img


def test_grey_rgb_rgba_and_16_bit_give_the_same_features():
    grey = np.tile(np.linspace(0, 255, 32).astype(np.uint8), (16, 1))
    rgb = np.repeat(grey[:, :, None], 3, axis=2)
    rgba = np.dstack([rgb, np.full_like(grey, 255)])
    sixteen = rgb.astype(np.uint16) * 257
    labs = [Reference.from_array(a).lab for a in (grey, rgb, rgba, sixteen)]
    for lab in labs[1:]:
        np.testing.assert_allclose(lab, labs[0], atol=1e-4)


def test_alpha_is_composited_over_white():
    rgba = np.zeros((4, 4, 4), np.uint8)          # black, fully transparent
    ref = Reference.from_array(rgba)
    np.testing.assert_allclose(ref.rgb, 1.0)


def test_from_file_reads_8_and_16_bit_png_in_rgb_order(tmp_path):
    img = two_colour()
    cv2.imwrite(str(tmp_path / "a.png"), img[:, :, ::-1])
    cv2.imwrite(str(tmp_path / "b.png"), (img[:, :, ::-1].astype(np.uint16) * 257))
    a = Reference.from_file(tmp_path / "a.png")
    b = Reference.from_file(tmp_path / "b.png")
    assert a.shape == (40, 60)
    np.testing.assert_allclose(a.rgb[0, 0], np.array([220, 30, 30]) / 255, atol=1e-6)
    np.testing.assert_allclose(a.rgb, b.rgb, atol=1e-5)


def test_real_photograph_loads():
    ref = Reference.from_file(DATA / "coffee.png")
    assert ref.shape == (240, 360)
    assert 0 <= ref.lab[..., 0].min() and ref.lab[..., 0].max() <= 10.0 + 1e-6


def test_missing_or_unreadable_file_says_what_to_do(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        Reference.from_file(tmp_path / "nope.png")
    junk = tmp_path / "junk.png"
    junk.write_bytes(b"not an image")
    with pytest.raises(ValueError, match="could not read"):
        Reference.from_file(junk)


@pytest.mark.parametrize("bad, message", [
    (np.zeros((4, 4, 2)), "grey"),
    (np.zeros((0, 4, 3)), "at least one pixel"),
    (np.full((4, 4, 3), np.nan), "NaN"),
    (np.zeros((4, 4, 3), np.int64), "uint8, uint16 or float"),
])
def test_bad_arrays_are_refused(bad, message):
    with pytest.raises(ValueError, match=message):
        Reference.from_array(bad)


def test_labels_must_match_the_image():
    with pytest.raises(ValueError, match="shape"):
        Reference.from_array(two_colour(), labels=np.zeros((3, 3), int))
    with pytest.raises(ValueError, match="integers"):
        Reference.from_array(two_colour(), labels=np.zeros((40, 60)))


def test_patch_mean_separates_colours_and_clamps_off_image_points():
    ref = Reference.from_array(two_colour())
    f = ref.patch_mean_lab(np.array([[5.0, 20], [55.0, 20], [-100.0, 20], [30.0, 20]]), 6)
    red, blue, off_left, edge = f
    np.testing.assert_allclose(off_left, red, atol=1e-6)          # clamped to the border
    assert np.linalg.norm(red - blue) > 10                        # > delta E 100
    # a patch straddling the edge is the mean of the two colours
    np.testing.assert_allclose(edge, (red + blue) / 2, atol=0.5)


def test_sample_nearest_reads_the_pixel_under_each_point_clamped_to_the_border():
    from core.reference import sample_nearest
    rng = np.random.default_rng(2)
    image = rng.random((7, 9, 3)).astype(np.float32)
    points = np.array([[0.2, 0.9], [8.99, 6.5], [4.5, 3.0], [-3.0, 2.2], [12.0, 40.0]])
    want = image[[0, 6, 3, 2, 6], [0, 8, 4, 0, 8]]
    np.testing.assert_array_equal(sample_nearest(image, points), want)
    # a grey map, and a view that is not contiguous (read without flattening a copy)
    np.testing.assert_array_equal(sample_nearest(image[..., 1], points), want[:, 1])
    view = image[:, ::2]
    assert not view.flags.c_contiguous
    np.testing.assert_array_equal(sample_nearest(view, points[:3]),
                                  view[[0, 6, 3], [0, 4, 4]])


def test_patch_means_integral_made_in_strips_equals_the_one_pass_integral(monkeypatch):
    # the integral image is made a strip of rows at a time, each carried on from the one
    # above; strips of 37 rows here (one strip holds every row of a small image otherwise)
    import core.analysis
    from core.reference import PatchMeans
    photo = cv2.imread(str(DATA / "chelsea.png"))[:, :, ::-1]
    ref = Reference.from_array(cv2.resize(photo, (720, 480)))
    monkeypatch.setattr(core.analysis, "STRIP_PIXELS", 37 * 500)
    window = PatchMeans(ref)._integral(11, 470, 13, 513)
    one_pass = cv2.integral(ref.lab_crop(11, 470, 13, 513).astype(np.float64))
    assert window.shape == one_pass.shape == (460, 501, 3)
    np.testing.assert_allclose(window, one_pass, rtol=1e-13, atol=1e-9)


def test_patch_means_in_a_small_area_read_a_window_of_the_integral_image():
    photo = cv2.imread(str(DATA / "chelsea.png"))[:, :, ::-1]
    ref = Reference.from_array(cv2.resize(photo, (720, 480)))
    whole = Reference.from_array(cv2.resize(photo, (720, 480)), labels=np.zeros((480, 720),
                                                                                 int))
    full = whole.patch_means()
    full._held = ((0, 0, 480, 720), cv2.integral(whole.lab.astype(np.float64)), True)
    rng = np.random.default_rng(5)
    near = rng.uniform((300, 200), (380, 260), (200, 2))
    sizes = rng.uniform(1, 12, 200)
    np.testing.assert_allclose(ref.patch_mean_lab(near, sizes), full(near, sizes), rtol=0,
                               atol=1e-9)
    reader = ref.__dict__["_patch_means"]
    (r0, c0, r1, c1), window, kept_whole = reader._held
    assert not kept_whole
    assert window.shape == (r1 - r0 + 1, c1 - c0 + 1, 3) and window.size < 0.15 * 480 * 720 * 3
    # a little further along, inside the margin: the same window is read
    ref.patch_mean_lab(near + 20, sizes)
    assert reader._held[1] is window
    counted = ref.nbytes                         # the reference's bytes count the window
    reader.release()
    assert counted - ref.nbytes == window.nbytes
    # points over the whole image: the whole image's integral, not kept by the reference
    spread = rng.uniform((0, 0), (720, 480), (300, 2))
    np.testing.assert_allclose(ref.patch_mean_lab(spread, 7.0), full(spread, 7.0), rtol=0,
                               atol=1e-9)
    assert reader._held is None
    # but by a reader its caller keeps, across calls
    own = ref.patch_means()
    np.testing.assert_allclose(own(spread, 7.0), full(spread, 7.0), rtol=0, atol=1e-9)
    held = own._held[1]
    assert own.whole and held.shape == (481, 721, 3)
    own(spread[::-1], 5.0)
    assert own._held[1] is held
    # and each is the plain mean of its box's pixels
    lab = ref.lab.astype(np.float64)
    x, y = near[0]
    half = sizes[0] / 2
    rows = np.arange(480)[(np.arange(480) + 0.5 >= y - half) & (np.arange(480) + 0.5 < y + half)]
    cols = np.arange(720)[(np.arange(720) + 0.5 >= x - half) & (np.arange(720) + 0.5 < x + half)]
    np.testing.assert_allclose(ref.patch_mean_lab(near[:1], sizes[:1])[0],
                               lab[rows][:, cols].reshape(-1, 3).mean(axis=0), atol=1e-6)


def test_the_plain_constructor_points_other_images_to_from_array():
    with pytest.raises(ValueError, match="from_array"):
        Reference(np.zeros((8, 8, 3), np.uint16))
    # 8-bit RGB is what from_array keeps: read as 0..255
    assert float(Reference(np.full((8, 8, 3), 255, np.uint8)).rgb.min()) == 1.0
    with pytest.raises(ValueError, match="from_array"):
        Reference(np.zeros((8, 8), np.float32))
    assert Reference(np.zeros((8, 8, 3), np.float32)).shape == (8, 8)


def test_an_8bit_reference_keeps_its_bytes_and_reads_points_as_its_full_maps():
    photo = cv2.imread(str(Path(__file__).parent / "data" / "chelsea.png"))[:, :, ::-1]
    big = cv2.resize(photo, (1500, 1100), interpolation=cv2.INTER_CUBIC)   # over 1024 a side
    ref = Reference.from_array(big).analyse()
    assert ref.pixels.dtype == np.uint8 and np.array_equal(ref.pixels, big)
    assert ref.pixels is not big                           # a copy the caller cannot change
    # what analyse keeps: no float image, no full Lab, no full tangent field
    assert not {"rgb", "lab", "tangent", "coherence"} & set(ref.__dict__)
    # 3 + 1 + 2 + 2 bytes a pixel (pixels, uint8 labels, float16 L* and gradient) and the
    # structure tensor on its grid of at most 1024 px a side
    assert ref._tensor.shape == (3, 751, 1024)
    assert ref.nbytes == 8 * big.shape[0] * big.shape[1] + ref._tensor.nbytes
    points = np.random.default_rng(3).uniform([-5, -5], [1505, 1105], (400, 2))
    np.testing.assert_allclose(ref.tangent_at(points), sample_nearest(ref.tangent, points),
                               atol=1e-4)
    np.testing.assert_allclose(ref.coherence_at(points),
                               sample_nearest(ref.coherence, points), atol=1e-5)
    np.testing.assert_array_equal(ref.rgb_at(points), sample_nearest(ref.rgb, points))
    np.testing.assert_allclose(ref.lab_every(7), ref.lab[::7, ::7], atol=1e-6)
    np.testing.assert_allclose(ref.mean_rgb, ref.rgb.reshape(-1, 3).mean(axis=0, dtype=np.float64),
                               atol=1e-6)
    np.testing.assert_allclose(ref.lightness, ref.lab[..., 0] * 10, rtol=2 ** -11, atol=1e-3)
    # what was read whole is counted; a float image's rgb is its pixels, counted once
    assert ref.nbytes == (8 + 12 + 12 + 4 + 4) * big.shape[0] * big.shape[1] + ref._tensor.nbytes
    flat = Reference.from_array(big.astype(np.float32) / 255)
    before = flat.nbytes
    assert flat.rgb is flat.pixels and flat.nbytes == before


def test_an_8_bit_image_with_alpha_is_kept_in_8_bits():
    # PNG references often carry alpha: compositing must not turn them into float32 (12
    # bytes a pixel instead of 3)
    rng = np.random.default_rng(3)
    rgba = rng.integers(0, 256, (40, 30, 4), dtype=np.uint8)
    ref = Reference.from_array(rgba)
    assert ref.pixels.dtype == np.uint8 and ref.pixels.shape == (40, 30, 3)
    alpha = rgba[:, :, 3:] / 255.0
    composite = rgba[:, :, :3] / 255.0 * alpha + (1.0 - alpha)
    assert np.abs(ref.rgb - composite).max() <= 0.5 / 255 + 1e-6


@pytest.mark.parametrize("scale", [0.93, 0.5, 0.31, 0.07])
def test_a_window_shrunk_in_strips_is_the_float_images_area_resize(scale):
    coffee = cv2.imread(str(DATA / "coffee.png"))[:, :, ::-1]
    photo = Reference.from_array(cv2.resize(coffee, (760, 660), interpolation=cv2.INTER_CUBIC))
    rows, cols = slice(37, 37 + 600), slice(11, 11 + 701)     # more rows than one strip
    window = photo.rgb_window(rows, cols)
    size = (max(2, round(701 * scale)), max(2, round(600 * scale)))
    whole = cv2.resize(photo.rgb_crop(rows, cols), size, interpolation=cv2.INTER_AREA)
    shrunk = window.shrunk(size)
    assert shrunk.dtype == np.float32 and shrunk.shape == whole.shape
    np.testing.assert_allclose(shrunk, whole, atol=2e-6)
    # not merely near: byte rounding (what a shrunk 8-bit copy gives) is 100x further off
    bytes_shrunk = cv2.resize(photo.pixels[rows, cols], size, interpolation=cv2.INTER_AREA)
    assert np.abs(bytes_shrunk / np.float32(255) - whole).max() > 1e-3


def test_a_window_does_not_grow():
    window = Reference(np.full((40, 30, 3), 0.5, np.float32)).rgb_window(slice(None),
                                                                          slice(None))
    with pytest.raises(ValueError, match="shrinks to at most its own size"):
        window.shrunk((31, 40))
