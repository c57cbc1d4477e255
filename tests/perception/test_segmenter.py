"""The cable segmenter: its training data checks, crops, file format, training and shipped model."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import cv2
import numpy as np
import pytest

from perception.evaluation.metrics import mask_overlap
from perception.image.model import InvalidModel, ModelError, OnnxMaskModel
from perception.image.segmenter import DEFAULT_MODEL, load_segmenter
from perception.image.segmenter.composite import Pair, background_photos, training_crop
from perception.image.segmenter.metadata import (
    InferenceSettings,
    metadata_props,
    settings_from_metadata,
)
from perception.image.segmenter.pairs import (
    MIN_PAIRS,
    TrainingDataError,
    folder_pairs,
    split_holdout,
)

needs_torch = pytest.mark.skipif(
    importlib.util.find_spec("torch") is None or importlib.util.find_spec("onnx") is None,
    reason="torch and onnx (the training extra, pip install -e '.[train]') are missing",
)


def _cable_picture(seed: int, size: tuple[int, int] = (96, 128)) -> tuple[np.ndarray, np.ndarray]:
    """A grey table with one coloured, curved cable 5 px wide, and its mask."""
    rng = np.random.default_rng(seed)
    h, w = size
    image = np.full((h, w, 3), 120, np.uint8) + rng.integers(0, 20, (h, w, 3)).astype(np.uint8)
    mask = np.zeros((h, w), np.uint8)
    xs = np.linspace(5, w - 5, 40)
    ys = h / 2 + (h / 4) * np.sin(xs / w * np.pi * rng.uniform(1, 3) + rng.uniform(0, 6))
    points = np.stack([xs, ys], axis=1).astype(np.int32)
    colour = tuple(int(c) for c in rng.integers(0, 256, 3))
    cv2.polylines(image, [points], False, colour, 5)
    cv2.polylines(mask, [points], False, 255, 5)
    return image, mask > 0


def _write_pairs(folder: Path, count: int) -> tuple[Path, Path]:
    images, masks = folder / "images", folder / "masks"
    images.mkdir(parents=True)
    masks.mkdir()
    for i in range(count):
        image, mask = _cable_picture(i)
        cv2.imwrite(str(images / f"p{i}.jpg"), image)
        cv2.imwrite(str(masks / f"p{i}.png"), mask.astype(np.uint8) * 255)
    return images, masks


# --------------------------------------------------------------------------- #
# Training pairs: every problem names its file


def test_folder_pairs_match_by_stem(tmp_path: Path) -> None:
    images, masks = _write_pairs(tmp_path, 5)
    pairs = folder_pairs(images, masks, max_pixels=10**7)
    assert [p.name for p in pairs] == [f"p{i}" for i in range(5)]
    assert all(p.mask.dtype == bool and p.mask.shape == p.image.shape[:2] for p in pairs)


def test_too_few_pairs_names_the_folder(tmp_path: Path) -> None:
    images, masks = _write_pairs(tmp_path, MIN_PAIRS - 1)
    with pytest.raises(TrainingDataError, match=f"holds {MIN_PAIRS - 1} .* at least {MIN_PAIRS}"):
        folder_pairs(images, masks, max_pixels=10**7)


def test_a_mask_of_another_size_names_the_file(tmp_path: Path) -> None:
    images, masks = _write_pairs(tmp_path, 4)
    cv2.imwrite(str(masks / "p2.png"), np.full((10, 10), 255, np.uint8))
    with pytest.raises(TrainingDataError, match=r"p2\.png is 10×10 but its image p2\.jpg"):
        folder_pairs(images, masks, max_pixels=10**7)


def test_an_empty_mask_names_the_file(tmp_path: Path) -> None:
    images, masks = _write_pairs(tmp_path, 4)
    cv2.imwrite(str(masks / "p1.png"), np.zeros((96, 128), np.uint8))
    with pytest.raises(TrainingDataError, match=r"p1\.png is empty"):
        folder_pairs(images, masks, max_pixels=10**7)


def test_an_image_without_mask_and_an_unreadable_file(tmp_path: Path) -> None:
    images, masks = _write_pairs(tmp_path, 4)
    (masks / "p3.png").unlink()
    with pytest.raises(TrainingDataError, match=r"p3\.jpg has no mask") as caught:
        folder_pairs(images, masks, max_pixels=10**7)
    assert caught.value.field == "masks"
    cv2.imwrite(str(masks / "p3.png"), np.full((96, 128), 255, np.uint8))
    (images / "p0.jpg").write_bytes(b"not a jpeg")
    with pytest.raises(TrainingDataError, match=r"p0\.jpg"):
        folder_pairs(images, masks, max_pixels=10**7)
    with pytest.raises(TrainingDataError, match="not a folder"):
        folder_pairs(tmp_path / "nowhere", masks, max_pixels=10**7)


def test_holdout_is_deterministic_and_spread_over_every_set() -> None:
    blank = np.zeros((4, 4, 3), np.uint8)
    pairs = [Pair(f"{g}{i:02d}", blank, blank[..., 0] > 0, g) for g in "ab" for i in range(10)]
    pairs += [
        Pair("c00", blank, blank[..., 0] > 0, "c"),
        Pair("c01", blank, blank[..., 0] > 0, "c"),
    ]
    train, held = split_holdout(pairs, 0.2)
    again = split_holdout(list(reversed(pairs)), 0.2)
    assert sorted(p.name for p in held) == sorted(p.name for p in again[1])
    assert {p.group for p in held} == {"a", "b", "c"}
    assert sum(p.group == "a" for p in held) == 2
    assert len(train) + len(held) == len(pairs) and not {p.name for p in train} & {
        p.name for p in held
    }
    assert split_holdout(pairs, 0)[1] == []


# --------------------------------------------------------------------------- #
# Crops and composites


def test_crops_are_deterministic_and_keep_the_label_binary() -> None:
    image, mask = _cable_picture(0)
    pair = Pair("p", image, mask, "s")
    other = Pair("q", *_cable_picture(1), "s")
    photos = background_photos()
    assert len(photos) >= 10  # scikit-image's bundled pictures, no download

    def crops(seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
        rng = np.random.default_rng(seed)
        return [training_crop(pair, rng, size=64, others=[other], photos=photos) for _ in range(20)]

    first, second = crops(3), crops(3)
    for (a, ma), (b, mb) in zip(first, second, strict=True):
        assert a.shape == (64, 64, 3) and a.dtype == np.uint8 and ma.dtype == bool
        assert (a == b).all() and (ma == mb).all()
    assert any(m.any() for _, m in first)  # crops are centred on cables most times
    assert not all((a == b).all() for (a, _), (b, _) in zip(first, crops(4), strict=True))


# --------------------------------------------------------------------------- #
# The file format


def test_metadata_round_trip_and_damage() -> None:
    settings = InferenceSettings(threshold=0.4, max_side=800)
    props = metadata_props(settings, {"epochs": 3}, "weights")
    assert settings_from_metadata(props) == settings
    assert settings_from_metadata({"producer": "someone else"}) is None
    with pytest.raises(ValueError, match="unreadable segmenter metadata"):
        settings_from_metadata({**props, "loom.mean": "[1, 2]"})


def test_a_missing_model_file_is_a_model_error(tmp_path: Path) -> None:
    with pytest.raises(InvalidModel, match="does not exist") as caught:
        load_segmenter(tmp_path / "absent.onnx")
    assert caught.value.field == "model" and caught.value.status == 422


def _two_channel_model(path: Path) -> Path:
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    w = numpy_helper.from_array(np.ones((2, 3, 1, 1), np.float32), "w")
    node = helper.make_node("Conv", ["x", "w"], ["y"], kernel_shape=[1, 1])
    x = helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, 3, "H", "W"])
    y = helper.make_tensor_value_info("y", TensorProto.FLOAT, [1, 2, "H", "W"])
    graph = helper.make_graph([node], "two", [x], [y], initializer=[w])
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)]), path)
    return path


@pytest.mark.skipif(importlib.util.find_spec("onnx") is None, reason="onnx (dev extra) missing")
def test_a_model_with_two_output_channels_is_refused_at_load(tmp_path: Path) -> None:
    with pytest.raises(InvalidModel, match="one channel") as caught:
        OnnxMaskModel(_two_channel_model(tmp_path / "two.onnx"))
    assert caught.value.status == 422 and caught.value.field == "model"
    assert issubclass(InvalidModel, ModelError)


# --------------------------------------------------------------------------- #
# Training (the training extra)


def _tiny_training(pairs: list[Pair], seed: int, precision: str = "fp32"):  # -> TrainedModel
    from perception.image.segmenter.training import TrainConfig, train_segmenter

    config = TrainConfig(
        epochs=2,
        crops_per_image=2,
        crop=32,
        batch=2,
        width=4,
        seed=seed,
        threads=1,
        precision=precision,
    )
    return train_segmenter(pairs, config)


@needs_torch
def test_training_is_deterministic_and_the_file_describes_itself(tmp_path: Path) -> None:
    from perception.image.segmenter.training import export_onnx, unpack_weights

    pairs = [Pair(f"p{i}", *_cable_picture(i), "s") for i in range(4)]
    first, second, other = (
        _tiny_training(pairs, 0),
        _tiny_training(pairs, 0),
        _tiny_training(pairs, 1),
    )
    assert first.weights.keys() == second.weights.keys()
    assert all(np.array_equal(first.weights[k], second.weights[k]) for k in first.weights)
    assert not all(np.array_equal(first.weights[k], other.weights[k]) for k in first.weights)
    path = tmp_path / "m.onnx"
    export_onnx(first, path, record={"note": "test"})
    model = OnnxMaskModel(path, threads=1)
    assert model.declared == InferenceSettings()
    assert model.stride == 16 and model.threshold == 0.5
    image, _ = _cable_picture(9, size=(50, 70))  # not a multiple of the stride
    assert model.probabilities(image).shape == (50, 70)
    import onnx

    props = {p.key: p.value for p in onnx.load(str(path)).metadata_props}
    restored = unpack_weights(props["loom.weights"])
    assert all(np.array_equal(restored[k], first.weights[k]) for k in first.weights)
    assert '"note": "test"' in props["loom.record"]


@needs_torch
def test_bfloat16_training_is_deterministic_and_not_the_float32_one() -> None:
    # bf16 training (--precision bf16): the same seed must still give the same weights, and
    # the precision must really change the arithmetic (else the option would do nothing)
    pairs = [Pair(f"p{i}", *_cable_picture(i), "s") for i in range(4)]
    first, second = _tiny_training(pairs, 0, "bf16"), _tiny_training(pairs, 0, "bf16")
    exact = _tiny_training(pairs, 0, "fp32")
    assert all(np.array_equal(first.weights[k], second.weights[k]) for k in first.weights)
    assert not all(np.array_equal(first.weights[k], exact.weights[k]) for k in first.weights)
    floats = {v.dtype for v in first.weights.values() if v.dtype.kind == "f"}
    assert floats == {np.dtype(np.float32)}  # the weights stay float32
    assert first.config.precision == "bf16"


def test_an_unknown_precision_is_refused() -> None:
    from perception.image.segmenter.training import TrainConfig

    with pytest.raises(ValueError, match="precision must be one of"):
        TrainConfig(precision="fp16")


@needs_torch
def test_large_images_are_resized_to_max_side_and_back(tmp_path: Path) -> None:
    from perception.image.segmenter.training import export_onnx

    pairs = [Pair(f"p{i}", *_cable_picture(i), "s") for i in range(4)]
    path = tmp_path / "m.onnx"
    export_onnx(_tiny_training(pairs, 0), path)
    model = OnnxMaskModel(path, max_side=64)
    shapes: list[tuple[int, ...]] = []
    session = model._session

    class Recorder:
        def run(self, names: list[str], feeds: dict[str, np.ndarray]) -> object:
            shapes.append(feeds["image"].shape)
            return session.run(names, feeds)

    model._session = Recorder()  # type: ignore[assignment]
    prob = model.probabilities(np.zeros((100, 200, 3), np.uint8))
    assert prob.shape == (100, 200)
    assert shapes == [(1, 3, 32, 64)]  # 200 → 64 wide, 100 → 32 high (padded to 16)


# --------------------------------------------------------------------------- #
# The shipped model


def test_the_shipped_model_loads_and_finds_a_cable() -> None:
    assert DEFAULT_MODEL.is_file(), "perception/image/models/cable_segmenter.onnx is package data"
    assert DEFAULT_MODEL.stat().st_size < 10 * 2**20
    model = load_segmenter(threads=1)
    assert load_segmenter(threads=1) is model  # sessions are kept
    assert model.declared is not None and model.declared.stride == 16
    scores = []
    for seed in range(4):  # cables the model never saw, on a plain grey table
        image, mask = _cable_picture(seed, size=(180, 320))
        scores.append(mask_overlap(model(image, allow_empty=True), mask).iou)
    assert np.median(scores) > 0.6
