"""Mask sources and image reading: formats, thresholds, clean-up, colour rule, ONNX model."""

from __future__ import annotations

import importlib.util
import struct
import zlib
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray

from perception.dlo.skeleton import skeletonize_mask
from perception.image.io import (
    BINARY_LEVEL,
    SOFT_LEVEL,
    EmptyMask,
    InvalidImage,
    as_bgr,
    binarize,
    read_image,
    read_mask,
)
from perception.image.masks import (
    MAX_HOLE_AREA,
    MIN_AREA,
    SBHC_HSV_RANGES,
    background_mask,
    clean_mask,
    color_mask,
    given_mask,
)
from perception.image.model import ModelError, OnnxMaskModel
from schemas.errors import LoomError
from tests.conftest import require_data

if TYPE_CHECKING:
    from onnx import ModelProto, NodeProto, TensorProto

needs_onnx = pytest.mark.skipif(
    importlib.util.find_spec("onnx") is None, reason="the onnx package (dev extra) is missing"
)


def iou(a: NDArray[np.bool_], b: NDArray[np.bool_]) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


def png(array: NDArray[np.uint8] | NDArray[np.uint16]) -> bytes:
    ok, buf = cv2.imencode(".png", array)
    assert ok
    return buf.tobytes()


# --------------------------------------------------------------------------- #
# Reading images


def test_read_image_round_trips_bgr(tmp_path: Path) -> None:
    img = np.zeros((4, 5, 3), np.uint8)
    img[..., 0] = 200  # blue
    assert (read_image(png(img)) == img).all()
    path = tmp_path / "x.png"
    path.write_bytes(png(img))
    assert (read_image(path) == img).all()
    assert (read_image(str(path)) == img).all()


def test_read_image_converts_grey_alpha_and_16_bit() -> None:
    grey = np.full((3, 4), 77, np.uint8)
    assert read_image(png(grey)).shape == (3, 4, 3)
    bgra = np.zeros((3, 4, 4), np.uint8)
    bgra[..., 2] = 250
    bgra[..., 3] = 10
    out = read_image(png(bgra))
    assert out.shape == (3, 4, 3) and (out[..., 2] == 250).all()
    deep = np.full((3, 4, 3), 65535, np.uint16)
    out = read_image(png(deep))
    assert out.dtype == np.uint8 and (out == 255).all()


def _jpeg_with_orientation(img: NDArray[np.uint8], orientation: int) -> bytes:
    """A JPEG with an EXIF APP1 segment holding only the Orientation tag."""
    ok, buf = cv2.imencode(".jpg", img)
    assert ok
    raw = buf.tobytes()
    ifd = struct.pack(">H", 1) + struct.pack(">HHIHH", 0x0112, 3, 1, orientation, 0)
    tiff = b"MM\x00*" + struct.pack(">I", 8) + ifd + struct.pack(">I", 0)
    body = b"Exif\x00\x00" + tiff
    app1 = b"\xff\xe1" + struct.pack(">H", len(body) + 2) + body
    return raw[:2] + app1 + raw[2:]


def test_read_image_applies_the_exif_orientation() -> None:
    img = np.zeros((20, 40, 3), np.uint8)
    img[:, :5] = 255  # a white stripe on the left
    data = _jpeg_with_orientation(img, 6)  # 6: rotate 90° clockwise to display
    raw = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    assert raw is not None and raw.shape[:2] == (20, 40)  # "unchanged" ignores it ...
    out = read_image(data)
    assert out.shape == (40, 20, 3)  # ... read_image does not
    assert out[:5].mean() > 200  # the left stripe is now on top


@pytest.mark.parametrize("data", [b"not an image at all", b"\x89PNG\r\n\x1a\n" + b"\x00" * 40])
def test_corrupt_bytes_are_an_invalid_image(data: bytes) -> None:
    with pytest.raises(InvalidImage) as err:
        read_image(data, field="photo")
    assert err.value.field == "photo" and err.value.status == 422
    assert isinstance(err.value, LoomError)


def test_empty_bytes_and_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InvalidImage, match="empty"):
        read_image(b"")
    with pytest.raises(InvalidImage, match="no such file") as err:
        read_mask(tmp_path / "nope.png")
    assert err.value.field == "mask"


def test_as_bgr_checks_arrays() -> None:
    assert as_bgr(np.zeros((2, 3), np.uint8)).shape == (2, 3, 3)
    assert as_bgr(np.ones((2, 3, 3), np.float32)).max() == 255
    with pytest.raises(InvalidImage):
        as_bgr(np.zeros((2, 3, 5), np.uint8))
    with pytest.raises(InvalidImage):
        as_bgr(np.full((2, 3, 3), 2.0))


# --------------------------------------------------------------------------- #
# Reading masks: thresholds and formats


def test_default_levels() -> None:
    assert (BINARY_LEVEL, SOFT_LEVEL) == (127, 31)
    values = np.array([[0, 30, 31, 126, 127, 255]], np.uint8)
    assert binarize(values).tolist() == [[False, False, False, False, True, True]]
    assert binarize(values, soft=True).tolist() == [[False, False, True, True, True, True]]
    assert binarize(values, threshold=1).tolist() == [[False, True, True, True, True, True]]


def test_label_maps_of_zeros_and_ones() -> None:
    labels = np.array([[0, 1, 1]], np.uint8)
    assert binarize(labels).tolist() == [[False, True, True]]
    # a soft mask that never reaches 1/255 … stays empty
    assert not binarize(labels, soft=True).any()


def test_sixteen_bit_masks_are_scaled() -> None:
    values = np.array([[0, 127 * 257, 126 * 257, 65535]], np.uint16)
    assert binarize(values).tolist() == [[False, True, False, True]]
    assert read_mask(png(values)).tolist() == [[False, True, False, True]]


def test_float_probabilities() -> None:
    prob = np.array([[0.0, 0.1, 0.2, 1.0]])
    assert binarize(prob, soft=True).tolist() == [[False, False, True, True]]
    with pytest.raises(InvalidImage, match=r"\[0, 1\]"):
        binarize(np.array([[1.5]]))


def test_colour_and_alpha_masks() -> None:
    bgra = np.zeros((2, 3, 4), np.uint8)
    bgra[0, 0] = (0, 0, 200, 255)  # red, opaque
    bgra[0, 1] = (0, 0, 200, 0)  # red, transparent: background
    bgra[1, 2] = (30, 20, 40, 255)  # dark colour: needs threshold=1
    assert read_mask(png(bgra)).tolist() == [[True, False, False], [False, False, False]]
    assert read_mask(png(bgra), threshold=1).tolist() == [
        [True, False, False],
        [False, False, True],
    ]


def _palette_png(indices: NDArray[np.uint8], palette: list[tuple[int, int, int]]) -> bytes:
    def chunk(kind: bytes, body: bytes) -> bytes:
        crc = zlib.crc32(kind + body) & 0xFFFFFFFF
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", crc)

    h, w = indices.shape
    raw = b"".join(b"\x00" + row.tobytes() for row in indices)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 3, 0, 0, 0))
        + chunk(b"PLTE", bytes(v for rgb in palette for v in rgb))
        + chunk(b"IDAT", zlib.compress(raw))
        + chunk(b"IEND", b"")
    )


def test_palette_png_reads_index_above_zero() -> None:
    idx = np.zeros((6, 8), np.uint8)
    idx[1:3, 1:6] = 1
    idx[4, 2:4] = 2
    # index 0 is white and index 1 is black: colours would mislead, the index does not
    data = _palette_png(idx, [(255, 255, 255), (0, 0, 0), (10, 200, 30)])
    assert (read_mask(data) == (idx > 0)).all()


def test_npy_label_maps(tmp_path: Path) -> None:
    labels = np.zeros((4, 4), np.uint8)
    labels[1, 1:3] = 2
    path = tmp_path / "img0.npy"
    np.save(path, labels)
    assert (read_mask(path, threshold=1) == (labels > 0)).all()


@pytest.mark.parametrize("shape", [(5,), (0, 4), (2, 3, 2)])
def test_bad_mask_shapes(shape: tuple[int, ...]) -> None:
    with pytest.raises(InvalidImage, match="shape"):
        binarize(np.zeros(shape, np.uint8), field="masks[0]")


def test_bad_threshold_is_a_value_error() -> None:
    with pytest.raises(ValueError, match="threshold"):
        binarize(np.zeros((2, 2), np.uint8), threshold=300)


# --------------------------------------------------------------------------- #
# Clean-up


def test_pinholes_are_filled_and_skeleton_loops_vanish() -> None:
    m = np.zeros((30, 80), bool)
    m[10:19, 5:75] = True
    for c in (20, 40, 41, 60):  # 1 px and 2 px pinholes in the cable
        m[14, c] = False
    assert len(skeletonize_mask(m).intersections) > 0  # each pinhole is a loop
    cleaned = clean_mask(m)
    assert cleaned[10:19, 5:75].all()
    sk = skeletonize_mask(cleaned)
    assert (len(sk.paths), len(sk.intersections)) == (1, 0)


def test_hole_limit_and_border_holes() -> None:
    m = np.ones((20, 20), bool)
    m[2:6, 2:6] = False  # 16 px: filled
    m[10:15, 10:14] = False  # 20 px: kept
    m[0:2, 15:17] = False  # touches the border: not a hole
    cleaned = clean_mask(m, min_area=0)
    assert cleaned[2:6, 2:6].all()
    assert not cleaned[10:15, 10:14].any()
    assert not cleaned[0:2, 15:17].any()
    assert MAX_HOLE_AREA == 16


def test_a_diagonal_gap_is_not_a_hole() -> None:
    # background pixels touching only diagonally belong to the outside (4-connected)
    m = np.zeros((5, 5), bool)
    m[1, 2] = m[2, 1] = m[2, 3] = m[3, 2] = True  # a diamond around (2, 2)
    assert clean_mask(m, min_area=0)[2, 2]  # (2, 2) is enclosed 4-wise: a hole, filled
    ring = np.zeros((6, 6), bool)
    ring[1, 1] = ring[2, 2] = True  # two pixels touching at a corner
    assert clean_mask(ring, min_area=0).sum() == 2


def test_specks_are_removed() -> None:
    m = np.zeros((40, 40), bool)
    m[5:10, 5:11] = True  # 30 px: removed
    m[20:28, 20:24] = True  # 32 px: kept
    cleaned = clean_mask(m)
    assert not cleaned[5:10, 5:11].any() and cleaned[20:28, 20:24].all()
    assert MIN_AREA == 32
    assert (clean_mask(m, max_hole_area=0, min_area=0) == m).all()


def test_clean_mask_rejects_bad_options() -> None:
    with pytest.raises(ValueError):
        clean_mask(np.zeros((3, 3), bool), min_area=-1)


# --------------------------------------------------------------------------- #
# Given masks


def test_given_mask_checks_the_image_size() -> None:
    mask = np.zeros((20, 30), np.uint8)
    mask[5:15, 5:25] = 255
    assert given_mask(png(mask), shape=(20, 30)).sum() == 200
    with pytest.raises(InvalidImage, match=r"20×30 .* 21×30") as err:
        given_mask(png(mask), shape=(21, 30), field="mask_file")
    assert err.value.field == "mask_file"


def test_given_mask_empty_is_an_error_unless_allowed() -> None:
    empty = np.zeros((10, 10), np.uint8)
    with pytest.raises(EmptyMask) as err:
        given_mask(empty)
    assert err.value.status == 422 and isinstance(err.value, InvalidImage)
    assert not given_mask(empty, allow_empty=True).any()


def test_given_soft_mask_uses_the_authors_level() -> None:
    soft = np.zeros((20, 20), np.uint8)
    soft[5:15, 5:15] = 40  # above 31, below 127
    assert given_mask(soft, soft=True).sum() == 100
    with pytest.raises(EmptyMask):
        given_mask(soft)


# --------------------------------------------------------------------------- #
# Colour rule


def _cables(
    background: tuple[int, int, int], colours: list[tuple[int, int, int]], *, seed: int = 0
) -> tuple[NDArray[np.uint8], NDArray[np.bool_]]:
    rng = np.random.default_rng(seed)
    h, w = 240, 320
    img = np.empty((h, w, 3), np.uint8)
    img[:] = background
    truth = np.zeros((h, w), np.uint8)
    for k, colour in enumerate(colours):
        pts = np.stack(
            [np.linspace(10, w - 10, 30), h / 2 + 70 * np.sin(np.linspace(0, 3, 30) + 2 * k)],
            axis=1,
        ).astype(np.int32)
        cv2.polylines(img, [pts], False, colour, 9, cv2.LINE_AA)
        cv2.polylines(truth, [pts], False, 1, 9, cv2.LINE_AA)
    noise = rng.normal(0, 3, img.shape)
    img = np.clip(img + noise, 0, 255).astype(np.uint8)
    return img, truth > 0


@pytest.mark.parametrize("background", [(15, 15, 15), (235, 235, 230)], ids=["dark", "light"])
def test_color_mask_finds_coloured_cables(background: tuple[int, int, int]) -> None:
    img, truth = _cables(background, [(40, 180, 230), (200, 90, 40), (90, 60, 210)])
    mask = color_mask(img)
    assert iou(mask, truth) > 0.9


def test_color_mask_saturation_gate_drops_grey_shadows() -> None:
    img, truth = _cables((235, 235, 235), [(40, 180, 230)])
    cv2.circle(img, (60, 60), 25, (150, 150, 150), -1)  # a grey shadow, off the cable
    shadow = np.zeros(truth.shape, np.uint8)
    cv2.circle(shadow, (60, 60), 25, 1, -1)
    shadow_only = (shadow > 0) & ~truth
    assert color_mask(img)[shadow_only].mean() > 0.5  # contrast alone takes it
    gated = color_mask(img, min_saturation=40)
    assert gated[shadow_only].mean() < 0.05
    assert iou(gated, truth) > 0.85


def test_color_mask_on_a_plain_image_is_empty() -> None:
    plain = np.full((50, 60, 3), 128, np.uint8)
    with pytest.raises(EmptyMask) as err:
        color_mask(plain)
    assert err.value.field == "image"
    assert not color_mask(plain, allow_empty=True).any()


def test_color_mask_options_are_checked() -> None:
    with pytest.raises(ValueError, match="edge_fraction"):
        color_mask(np.zeros((10, 10, 3), np.uint8), edge_fraction=0)
    for bad in (
        [],
        [((0, 0, 0), (255, 255))],
        [((10, 0, 0), (5, 255, 255))],
        [((0, 0, 0), (300,) * 3)],
    ):
        with pytest.raises(ValueError, match="hsv_ranges"):
            color_mask(np.zeros((10, 10, 3), np.uint8), hsv_ranges=bad)  # type: ignore[arg-type]


def _bgr(h: int, s: int, v: int) -> tuple[int, int, int]:
    pixel = cv2.cvtColor(np.array([[[h, s, v]]], np.uint8), cv2.COLOR_HSV2BGR)[0, 0]
    return int(pixel[0]), int(pixel[1]), int(pixel[2])


def test_color_mask_hsv_ranges_cut_each_colour_at_its_own_level() -> None:
    # on black: a teal and a green bar with a 2 px rim at V = 40, and a violet bar (H = 140)
    img = np.zeros((60, 100, 3), np.uint8)
    for x0, hue in ((5, 75), (40, 35), (75, 140)):
        img[10:50, x0 : x0 + 20] = _bgr(hue, 150, 40)
        img[10:50, x0 + 2 : x0 + 18] = _bgr(hue, 150, 180)
    contrast = color_mask(img)
    assert contrast[10:50, 7:23].all() and contrast[10:50, 42:58].all()
    assert contrast[10:50, 77:93].all()  # hue-blind: the violet bar is a cable too
    authors = color_mask(img, hsv_ranges=SBHC_HSV_RANGES)
    teal, green, violet = authors[:, :35], authors[:, 35:70], authors[:, 70:]
    assert teal[10:50, 5:25].all() and teal.sum() == 40 * 20  # the dim rim is kept
    assert green[10:50, 42:58].all() and green.sum() == 40 * 16  # the dim rim is not
    assert not violet.any()  # a colour outside the ranges is no cable


# --------------------------------------------------------------------------- #
# Background subtraction


def _station(seed: int = 1) -> tuple[NDArray[np.uint8], NDArray[np.uint8], NDArray[np.bool_]]:
    rng = np.random.default_rng(seed)
    h, w = 200, 260
    yy, xx = np.mgrid[0:h, 0:w]
    base = np.stack([90 + 0.3 * xx, 110 + 0.2 * yy, 130 - 0.1 * xx], axis=2)
    texture = cv2.GaussianBlur(rng.normal(0, 25, (h, w, 3)), (0, 0), 4)
    background = np.clip(base + texture, 0, 255).astype(np.uint8)
    scene = background.copy()
    truth = np.zeros((h, w), np.uint8)
    cv2.line(scene, (20, 40), (240, 160), (30, 30, 200), 8)
    cv2.line(truth, (20, 40), (240, 160), 1, 8)
    cv2.circle(scene, (80, 140), 35, (230, 230, 240), 6)
    cv2.circle(truth, (80, 140), 35, 1, 6)

    def shot(img: NDArray[np.uint8]) -> NDArray[np.uint8]:
        return np.clip(img + rng.normal(0, 2.5, img.shape), 0, 255).astype(np.uint8)

    return shot(scene), shot(background), truth > 0


def test_background_subtraction_finds_the_cable() -> None:
    scene, background, truth = _station()
    assert iou(background_mask(scene, background), truth) > 0.9


def test_background_subtraction_ignores_a_small_exposure_change() -> None:
    scene, background, truth = _station()
    darker = np.clip(scene * 0.95, 0, 255).astype(np.uint8)
    mask = background_mask(darker, background)
    assert iou(mask, truth) > 0.85
    assert not mask[~cv2.dilate(truth.astype(np.uint8), np.ones((5, 5))).astype(bool)].any()


def test_background_of_another_size_is_refused() -> None:
    scene, background, _ = _station()
    with pytest.raises(InvalidImage, match="background") as err:
        background_mask(scene, background[:-1])
    assert err.value.field == "background"


def test_nothing_changed_is_an_empty_mask() -> None:
    _, background, _ = _station()
    with pytest.raises(EmptyMask):
        background_mask(background, background)


# --------------------------------------------------------------------------- #
# ONNX model


def _save(model: ModelProto, path: Path) -> Path:
    import onnx

    onnx.checker.check_model(model)
    onnx.save(model, path)
    return path


def _graph_model(
    nodes: list[NodeProto], initializers: list[TensorProto], out_shape: list[int | str]
) -> ModelProto:
    from onnx import TensorProto, helper

    x = helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, 3, "H", "W"])
    y = helper.make_tensor_value_info("y", TensorProto.FLOAT, out_shape)
    graph = helper.make_graph(nodes, "tiny", [x], [y], initializer=initializers)
    return helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], ir_version=8)


def red_logit_model(path: Path) -> Path:
    """1×1 convolution: logit = 10·R − 5 (input RGB, 0–1): cable where red > 0.5."""
    from onnx import numpy_helper
    from onnx.helper import make_node

    weight = numpy_helper.from_array(np.array([10, 0, 0], np.float32).reshape(1, 3, 1, 1), "w")
    bias = numpy_helper.from_array(np.array([-5], np.float32), "b")
    node = make_node("Conv", ["x", "w", "b"], ["y"], kernel_shape=[1, 1])
    return _save(_graph_model([node], [weight, bias], [1, 1, "H", "W"]), path)


def mean_sigmoid_model(path: Path, *, pool: bool = False) -> Path:
    """probability = sigmoid(mean over channels); ``pool``: output at half resolution."""
    from onnx.helper import make_node

    nodes = [make_node("ReduceMean", ["x"], ["m"], axes=[1], keepdims=1)]
    if pool:
        nodes.append(make_node("AveragePool", ["m"], ["p"], kernel_shape=[2, 2], strides=[2, 2]))
    nodes.append(make_node("Sigmoid", ["p" if pool else "m"], ["y"]))
    return _save(_graph_model(nodes, [], [1, 1, "h", "w"]), path)


def _red_square() -> tuple[NDArray[np.uint8], NDArray[np.bool_]]:
    img = np.zeros((45, 70, 3), np.uint8)  # neither side a multiple of 32
    img[10:30, 20:60] = (0, 0, 255)  # BGR red
    truth = np.zeros((45, 70), bool)
    truth[10:30, 20:60] = True
    return img, truth


@needs_onnx
def test_onnx_logit_model(tmp_path: Path) -> None:
    model = OnnxMaskModel(red_logit_model(tmp_path / "m.onnx"), threads=1)
    img, truth = _red_square()
    prob = model.probabilities(img)
    assert prob.shape == (45, 70) and prob.dtype == np.float32
    assert prob[truth].min() > 0.99 and prob[~truth].max() < 0.01  # sigmoid(±5)
    assert (model(img) == truth).all()


@needs_onnx
def test_onnx_input_is_padded_to_the_stride_and_cropped(tmp_path: Path) -> None:
    model = OnnxMaskModel(red_logit_model(tmp_path / "m.onnx"), stride=32)
    shapes: list[tuple[int, ...]] = []
    session = model._session

    class Recorder:
        def run(self, names: list[str], feeds: dict[str, NDArray[np.float32]]) -> object:
            shapes.append(feeds["x"].shape)
            return session.run(names, feeds)

    model._session = Recorder()  # type: ignore[assignment]
    img, truth = _red_square()
    assert (model(img) == truth).all()
    assert shapes == [(1, 3, 64, 96)]


@needs_onnx
def test_onnx_bgr_order_and_normalisation(tmp_path: Path) -> None:
    path = red_logit_model(tmp_path / "m.onnx")
    img, truth = _red_square()
    # fed as BGR, the model sees blue as its first channel: nothing is red enough
    assert not OnnxMaskModel(path, rgb=False)(img, allow_empty=True).any()
    # mean/std shift the input: (R − 0.5)/0.5 makes background −1 and red +1
    shifted = OnnxMaskModel(path, mean=(0.5, 0.5, 0.5), std=(0.5, 0.5, 0.5))
    assert (shifted(img) == truth).all()


@needs_onnx
def test_onnx_probability_output_auto_and_explicit(tmp_path: Path) -> None:
    path = mean_sigmoid_model(tmp_path / "p.onnx")
    img = np.zeros((33, 40, 3), np.uint8)
    img[:, 20:] = 255
    auto = OnnxMaskModel(path).probabilities(img)
    # values within [0, 1]: read as probabilities, not squashed a second time
    assert auto[:, :20] == pytest.approx(0.5) and auto[:, 20:] == pytest.approx(0.731, abs=1e-3)
    forced = OnnxMaskModel(path, output="logit").probabilities(img)
    assert forced[:, :20] == pytest.approx(0.6225, abs=1e-3)  # sigmoid(sigmoid(0))
    mask = OnnxMaskModel(path, threshold=0.6)(img)
    assert mask[:, 20:].all() and not mask[:, :20].any()


@needs_onnx
def test_onnx_low_resolution_output_is_resized(tmp_path: Path) -> None:
    model = OnnxMaskModel(mean_sigmoid_model(tmp_path / "q.onnx", pool=True), stride=2)
    img = np.zeros((31, 50, 3), np.uint8)
    img[:, 26:] = 255
    prob = model.probabilities(img)
    assert prob.shape == (31, 50)
    assert prob[:, :20].max() < 0.55 and prob[:, 32:].min() > 0.7


@needs_onnx
def test_onnx_threads_are_configured(tmp_path: Path) -> None:
    model = OnnxMaskModel(red_logit_model(tmp_path / "m.onnx"), threads=2)
    assert model._session.get_session_options().intra_op_num_threads == 2


@needs_onnx
def test_onnx_bad_files_and_models(tmp_path: Path) -> None:
    from onnx import TensorProto, helper

    garbage = tmp_path / "bad.onnx"
    garbage.write_bytes(b"not a model")
    with pytest.raises(ModelError, match="cannot load"):
        OnnxMaskModel(garbage)
    x = helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, 1, "H", "W"])
    y = helper.make_tensor_value_info("y", TensorProto.FLOAT, [1, 1, "H", "W"])
    graph = helper.make_graph([helper.make_node("Sigmoid", ["x"], ["y"])], "g", [x], [y])
    grey = _save(
        helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], ir_version=8),
        tmp_path / "grey.onnx",
    )
    with pytest.raises(ModelError, match=r"\(N, 3, H, W\)"):
        OnnxMaskModel(grey)
    with pytest.raises(ValueError, match="stride"):
        OnnxMaskModel(garbage, stride=0)


# --------------------------------------------------------------------------- #
# Data sets


def _sbhc(loom_data: Path) -> Path:
    return require_data("SBHC", loom_data / "cvf-dlo" / "SBHC")


@pytest.mark.parametrize(("part", "k"), [("S1", 0), ("S2", 1), ("S3", 2), ("S3", 25)])
def test_color_mask_on_sbhc(loom_data: Path, part: str, k: int) -> None:
    root = _sbhc(loom_data)
    img_path = require_data("SBHC", root / part / "images" / f"img{k}.jpg")
    truth = read_mask(root / part / "gt_labels" / f"img{k}.npy", threshold=1)
    mask = color_mask(read_image(img_path))
    assert iou(mask, truth) > 0.9


@pytest.mark.parametrize(("part", "k"), [("S2", 1), ("S3", 25), ("S3", 37)])
def test_authors_ranges_reproduce_the_sbhc_ground_truth(loom_data: Path, part: str, k: int) -> None:
    root = _sbhc(loom_data)
    img_path = require_data("SBHC", root / part / "images" / f"img{k}.jpg")
    truth = read_mask(root / part / "gt_labels" / f"img{k}.npy", threshold=1)
    img = read_image(img_path)
    authors = iou(color_mask(img, hsv_ranges=SBHC_HSV_RANGES), truth)
    assert authors > 0.99 and authors > iou(color_mask(img), truth)


def test_sbhc_exif_rotated_image_matches_its_labels(loom_data: Path) -> None:
    root = _sbhc(loom_data)
    img_path = require_data("SBHC", root / "S2" / "images" / "img8.jpg")
    img = read_image(img_path)
    truth = read_mask(root / "S2" / "gt_labels" / "img8.npy", threshold=1)
    assert img.shape[:2] == truth.shape == (896, 672)
    assert iou(color_mask(img), truth) > 0.9


def test_ewd_labels_and_soft_masks(loom_data: Path) -> None:
    root = loom_data / "cvf-dlo" / "EWD"
    label, soft = root / "test_labels" / "c1_0.png", root / "test_masks_r101" / "c1_0.png"
    require_data("EWD", label, soft)
    truth = given_mask(label, threshold=1)  # any non-black label pixel
    assert truth.shape == read_image(root / "test_imgs" / "c1_0.png").shape[:2]
    holes = cv2.connectedComponentsWithStats((~truth).astype(np.uint8), connectivity=4)[2]
    assert (holes[1:, cv2.CC_STAT_AREA] > MAX_HOLE_AREA).all()  # no pinhole left
    predicted = given_mask(soft, soft=True, shape=truth.shape)
    assert iou(predicted, truth) > 0.5


def test_bwh_soft_masks_match_the_ground_truth(loom_data: Path) -> None:
    root = loom_data / "cvf-dlo" / "BWH"
    names = ["b2_0", "b3_1", "b4_2"]
    require_data("BWH", *(root / "masks_r101" / f"{n}.png" for n in names))
    scores = [
        iou(
            given_mask(root / "masks_r101" / f"{n}.png", soft=True),
            read_mask(root / "masks" / f"{n}.png"),
        )
        for n in names
    ]
    assert min(scores) > 0.6  # the paper reports IoU 0.807 for ResNet-101 on BWH
