"""Reference analysis: features, the default segmentation, label images, ONNX models."""

from pathlib import Path

import cv2
import numpy as np
import pytest

from core import OnnxSegmenter, Reference
from core.analysis import graph_segmentation, load_label_image, tangent_field
from core.inference import axial_difference
from fixtures.scenes import regions_scene, rings_scene

DATA = Path(__file__).parent / "data"


def test_lightness_and_gradient_units():
    grey = np.zeros((32, 64), np.uint8)
    grey[:, 32:] = 255
    ref = Reference.from_array(grey)
    assert ref.lightness[0, 0] == pytest.approx(0, abs=0.5)
    assert ref.lightness[0, -1] == pytest.approx(100, abs=0.5)
    # a black/white step at sigma 1: the gradient peaks near 100 / (sqrt(2 pi)) ~ 40
    assert 30 < ref.gradient[16].max() < 45
    assert ref.gradient[16, 5] < 1e-3


def test_tangent_field_runs_along_edges():
    ref = Reference.from_array(rings_scene())
    h, w = ref.shape
    yy, xx = np.mgrid[:h, :w] + 0.5
    around = np.arctan2(yy - h / 2, xx - w / 2) + np.pi / 2      # tangent of the circles
    ring = (np.abs(np.hypot(xx - w / 2, yy - h / 2) - 60) < 20) & (ref.coherence > 0.3)
    err = np.abs(axial_difference(ref.tangent[ring], around[ring]))
    assert np.degrees(np.median(err)) < 5
    assert ref.tangent.min() >= -np.pi / 2 - 1e-6 and ref.tangent.max() <= np.pi / 2 + 1e-6


def test_large_images_get_the_same_flow_from_the_reduced_tensor():
    rgb = cv2.resize(rings_scene(256), (2048, 2048), interpolation=cv2.INTER_LINEAR)
    angle, coh = tangent_field(rgb.astype(np.float32) / 255)
    yy, xx = np.mgrid[:2048, :2048] + 0.5
    around = np.arctan2(yy - 1024, xx - 1024) + np.pi / 2
    ring = (np.abs(np.hypot(xx - 1024, yy - 1024) - 480) < 160) & (coh > 0.3)
    assert np.degrees(np.median(np.abs(axial_difference(angle[ring], around[ring])))) < 5


def test_a_large_field_is_the_same_whatever_the_strips_it_is_upsampled_in(monkeypatch):
    import core.analysis as analysis_module
    photo = cv2.imread(str(DATA / "chelsea.png"))[:, :, ::-1]
    rgb = cv2.resize(photo, (1500, 1100), interpolation=cv2.INTER_CUBIC).astype(np.float32)
    rgb /= 255
    whole = tangent_field(rgb)                       # one strip: every row at once
    monkeypatch.setattr(analysis_module, "STRIP_PIXELS", 1500 * 7)      # 158 strips of 7
    strips = tangent_field(rgb)
    np.testing.assert_array_equal(strips[0], whole[0])
    np.testing.assert_array_equal(strips[1], whole[1])
    # and the upsampled field is the tensor's bilinear upsampling: compare a row against
    # the eigenvectors of cv2.resize's tensor at that row, computed here independently
    small = cv2.resize(rgb, (1024, 751), interpolation=cv2.INTER_AREA)
    small = cv2.GaussianBlur(small, (0, 0), 1024 / 1500)
    gx = cv2.Sobel(small, cv2.CV_32F, 1, 0, ksize=3, scale=1 / 8)
    gy = cv2.Sobel(small, cv2.CV_32F, 0, 1, ksize=3, scale=1 / 8)
    tensor = np.stack([(gx * gx).sum(2), (gx * gy).sum(2), (gy * gy).sum(2)], axis=2)
    tensor = cv2.GaussianBlur(tensor, (0, 0), 15 * 1024 / 1500)
    e, f, g = np.moveaxis(cv2.resize(tensor, (1500, 1100), interpolation=cv2.INTER_LINEAR), 2, 0)
    angle = np.mod(0.5 * np.arctan2(2 * f, e - g) + np.pi, np.pi) - np.pi / 2
    coherence = (np.hypot(e - g, 2 * f) / np.maximum(e + g, 1e-12)) ** 2
    sure = coherence > 0.05
    np.testing.assert_allclose(whole[1], coherence, atol=1e-4)
    assert np.degrees(np.abs(axial_difference(whole[0][sure], angle[sure]))).max() < 0.1


def test_the_gradient_is_the_same_whatever_the_strips_it_is_computed_in(monkeypatch):
    import core.analysis as analysis_module
    from core.analysis import gradient_magnitude
    photo = cv2.imread(str(DATA / "chelsea.png"))[:, :, ::-1]
    lightness = Reference.from_array(photo).lightness.astype(np.float32)
    whole = gradient_magnitude(lightness, 1.5)
    monkeypatch.setattr(analysis_module, "STRIP_PIXELS", photo.shape[1] * 3)   # 3 rows each
    np.testing.assert_allclose(gradient_magnitude(lightness, 1.5), whole, rtol=1e-6, atol=1e-5)
    blurred = cv2.GaussianBlur(lightness, (0, 0), 1.5)
    gx = cv2.Sobel(blurred, cv2.CV_32F, 1, 0, ksize=3, scale=1 / 8)
    gy = cv2.Sobel(blurred, cv2.CV_32F, 0, 1, ksize=3, scale=1 / 8)
    np.testing.assert_allclose(whole, np.hypot(gx, gy), rtol=1e-6, atol=1e-5)


def test_the_stored_lightness_and_gradient_are_the_float32_ones_to_float16(monkeypatch):
    import core.analysis as analysis_module
    from core.analysis import gradient_magnitude, lab_of, lightness_and_gradient
    photo = np.ascontiguousarray(cv2.imread(str(DATA / "chelsea.png"))[:, :, ::-1])
    light32 = lab_of(photo)[:, :, 0]
    grad32 = gradient_magnitude(light32)
    monkeypatch.setattr(analysis_module, "STRIP_PIXELS", photo.shape[1] * 7)   # 7 rows each
    light, grad = lightness_and_gradient(photo)
    assert light.dtype == grad.dtype == np.float16
    # float16 keeps 11 bits: half a unit in the last place relative, nothing more
    np.testing.assert_allclose(light, light32, rtol=2 ** -11, atol=1e-4)
    np.testing.assert_allclose(grad, grad32, rtol=2 ** -11, atol=1e-4)
    assert float(np.abs(light32 - light).max()) > 0        # it is float16, not a copy


def test_quantising_in_strips_truncates_like_numpy(monkeypatch):
    import core.analysis as analysis_module
    rgb = np.random.default_rng(4).uniform(-0.2, 1.2, (37, 29, 3))
    monkeypatch.setattr(analysis_module, "STRIP_PIXELS", 29 * 5)
    np.testing.assert_array_equal(analysis_module._to_uint8(rgb),
                                  (np.clip(rgb, 0, 1) * 255).astype(np.uint8))


def test_default_segmentation_covers_each_region_with_one_segment():
    img, d, sq = regions_scene()
    labels = graph_segmentation(img.astype(np.float32) / 255)
    for truth in (d, sq):
        ids, counts = np.unique(labels[truth], return_counts=True)
        best = ids[counts.argmax()]
        iou = ((labels == best) & truth).sum() / ((labels == best) | truth).sum()
        assert iou > 0.85


def test_reference_is_analysed_once_per_content():
    img, _, _ = regions_scene(64)
    a = Reference.from_array(img)
    b = Reference.from_array(img.copy())
    assert a is b                                   # same pixels, same object, same cache
    other = img.copy()
    other[0, 0] = 0
    assert Reference.from_array(other) is not a


def test_label_images_index_and_colour_coded(tmp_path):
    index = np.zeros((20, 30), np.uint8)
    index[:, 15:] = 7
    cv2.imwrite(str(tmp_path / "index.png"), index)
    np.testing.assert_array_equal(load_label_image(tmp_path / "index.png"), index)
    colour = np.zeros((20, 30, 3), np.uint8)
    colour[:, 10:] = (0, 0, 255)
    colour[:, 20:] = (0, 255, 0)
    cv2.imwrite(str(tmp_path / "colour.png"), colour)
    labels = load_label_image(tmp_path / "colour.png")
    assert labels[0, 0] == 0 and labels[0, 12] == 1 and labels[0, 25] == 2
    # same aspect ratio, other size: resized; another aspect: refused
    half = load_label_image(tmp_path / "index.png", (40, 60))
    assert half.shape == (40, 60) and half[0, 59] == 7
    with pytest.raises(ValueError, match="same size"):
        load_label_image(tmp_path / "index.png", (40, 40))
    ref = Reference.from_file(DATA / "coffee.png", labels=None).with_labels(
        np.zeros((240, 360), int))
    assert ref.label_source == "user" and (ref.labels == 0).all()


def test_missing_or_broken_label_images_say_so(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        load_label_image(tmp_path / "none.png")
    (tmp_path / "bad.png").write_bytes(b"garbage")
    with pytest.raises(ValueError, match="could not read"):
        load_label_image(tmp_path / "bad.png")


def tiny_model(path: Path, size: int = 64, channels: int = 3) -> Path:
    """A 1x1 convolution: class 0 scores the red channel, class 1 the blue one."""
    onnx = pytest.importorskip("onnx")
    from onnx import TensorProto, helper, numpy_helper

    weights = np.zeros((2, channels, 1, 1), np.float32)
    weights[0, 0] = 1.0
    weights[1, 2] = 1.0
    node = helper.make_node("Conv", ["image", "w"], ["scores"], kernel_shape=[1, 1])
    graph = helper.make_graph(
        [node], "tiny_segmenter",
        [helper.make_tensor_value_info("image", TensorProto.FLOAT,
                                       [1, channels, size, size])],
        [helper.make_tensor_value_info("scores", TensorProto.FLOAT, [1, 2, size, size])],
        [numpy_helper.from_array(weights, "w")])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    onnx.save(model, str(path))
    return path


def test_an_onnx_model_gives_the_labels(tmp_path):
    img = np.zeros((100, 150, 3), np.uint8)
    img[:, :60] = (230, 20, 20)
    img[:, 60:] = (20, 20, 230)
    seg = OnnxSegmenter(tiny_model(tmp_path / "tiny.onnx"), input_size=(64, 64))
    ref = Reference.from_array(img).with_labels(seg)
    assert ref.label_source == "onnx:tiny.onnx"
    assert ref.labels.shape == (100, 150)
    assert (ref.labels[:, :55] == 0).all() and (ref.labels[:, 66:] == 1).all()


def test_missing_or_broken_models_are_clear_messages(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        OnnxSegmenter(tmp_path / "nope.onnx")
    broken = tmp_path / "broken.onnx"
    broken.write_bytes(b"\x08\x07 not a model")
    with pytest.raises(ValueError, match="could not load"):
        OnnxSegmenter(broken)
    # a model that loads but cannot take an RGB image (it wants four channels)
    seg = OnnxSegmenter(tiny_model(tmp_path / "rgba.onnx", channels=4), input_size=(64, 64))
    with pytest.raises(ValueError, match="failed to run"):
        seg(np.zeros((10, 10, 3), np.float32))


def test_first_analysis_of_a_tiny_image_does_not_crash():
    ref = Reference.from_array(np.full((8, 8, 3), 128, np.uint8)).analyse()
    assert ref.labels.shape == (8, 8) and np.isfinite(ref.tangent).all()
