"""``loom segmenter train|masks``: what a station's engineer runs to retrain the segmenter."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from perception.image.model import OnnxMaskModel
from service.cli.main import main
from tests.perception.test_segmenter import _write_pairs

needs_torch = pytest.mark.skipif(
    importlib.util.find_spec("torch") is None or importlib.util.find_spec("onnx") is None,
    reason="torch and onnx (the training extra, pip install -e '.[train]') are missing",
)


@needs_torch
def test_train_writes_a_model_and_scores_the_held_out_pictures(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    images, masks = _write_pairs(tmp_path, 5)
    out = tmp_path / "station.onnx"
    argv = ["segmenter", "train", "--images", str(images), "--masks", str(masks)]
    argv += ["--init", "scratch", "--epochs", "1", "--crops-per-image", "2", "--threads", "1"]
    argv += ["--precision", "bf16"]
    assert main([*argv, "--seed", "3", "-o", str(out), "--json"]) == 0
    captured = capsys.readouterr()
    assert "step 1/1" in captured.err  # the progress bar: 4 pictures × 2 crops, batches of 8
    record = json.loads(captured.out)
    assert record["train_images"] == 4 and record["held_out_images"] == 1
    assert 0 <= record["held_out"]["mask_iou"] <= 1
    assert record["held_out"]["per_set"]["images"]["images"] == 1
    model = OnnxMaskModel(out)
    assert model.declared is not None  # the file describes itself
    import onnx

    props = {p.key: p.value for p in onnx.load(str(out)).metadata_props}
    assert json.loads(props["loom.record"])["config"]["precision"] == "bf16"
    image = cv2.imread(str(images / "p0.jpg"))
    assert model.probabilities(image).shape == image.shape[:2]
    # the same seed gives the same model
    again = tmp_path / "again.onnx"
    assert main([*argv, "--seed", "3", "-o", str(again)]) == 0
    assert "held-out mask IoU" in capsys.readouterr().out
    assert np.array_equal(model.probabilities(image), OnnxMaskModel(again).probabilities(image))


@needs_torch
def test_train_refuses_unusable_pictures_naming_the_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    images, masks = _write_pairs(tmp_path, 4)
    cv2.imwrite(str(masks / "p1.png"), np.zeros((96, 128), np.uint8))
    argv = ["segmenter", "train", "--images", str(images), "--masks", str(masks)]
    assert main([*argv, "--init", "scratch", "-o", str(tmp_path / "m.onnx")]) == 1
    assert "p1.png is empty" in capsys.readouterr().err
    assert not (tmp_path / "m.onnx").exists()


@needs_torch
def test_bf16_on_a_cpu_without_it_warns_and_auto_falls_back(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import onnx

    from perception.image.segmenter import training

    monkeypatch.setattr(training, "bf16_supported", lambda: False)
    images, masks = _write_pairs(tmp_path, 4)
    argv = ["segmenter", "train", "--images", str(images), "--masks", str(masks), "--epochs", "1"]
    argv += ["--init", "scratch", "--crops-per-image", "2", "--threads", "1", "--holdout", "0"]
    assert main([*argv, "--precision", "bf16", "-o", str(tmp_path / "b.onnx")]) == 0
    assert "no native bfloat16" in capsys.readouterr().err
    out = tmp_path / "a.onnx"
    assert main([*argv, "--precision", "auto", "-o", str(out)]) == 0
    assert "bfloat16" not in capsys.readouterr().err
    props = {p.key: p.value for p in onnx.load(str(out)).metadata_props}
    assert json.loads(props["loom.record"])["config"]["precision"] == "fp32"


def test_train_usage_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as caught:
        main(["segmenter", "train", "--images", str(tmp_path), "-o", str(tmp_path / "m.onnx")])
    assert caught.value.code == 2
    assert "--images and --masks go together" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["segmenter", "train", "--datasets", str(tmp_path), "--holdout", "1", "-o", "m"])
    assert "within [0, 1)" in capsys.readouterr().err


def test_masks_by_background_subtraction(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    background = np.full((60, 80, 3), 128, np.uint8)
    images = tmp_path / "images"
    images.mkdir()
    for i in range(3):
        picture = background.copy()
        cv2.line(picture, (5, 10 + 15 * i), (75, 20 + 15 * i), (20, 200, 240), 4)
        cv2.imwrite(str(images / f"shot{i}.png"), picture)
    cv2.imwrite(str(tmp_path / "empty.png"), background)
    out = tmp_path / "masks"
    argv = ["segmenter", "masks", "--images", str(images), "--background"]
    assert main([*argv, str(tmp_path / "empty.png"), "-o", str(out)]) == 0
    assert "wrote 3 masks" in capsys.readouterr().out
    for i in range(3):
        mask = cv2.imread(str(out / f"shot{i}.png"), cv2.IMREAD_GRAYSCALE)
        assert set(np.unique(mask)) == {0, 255}
        assert mask[12 + 15 * i + 2 : 18 + 15 * i, 35:45].any()  # the drawn cable
        assert not mask[:, :2].any()  # the table stays background
    cv2.imwrite(str(tmp_path / "small.png"), background[:30])
    assert main([*argv, str(tmp_path / "small.png"), "-o", str(out)]) == 1
    assert "but the background is 80×30" in capsys.readouterr().err


@needs_torch
def test_train_width_is_chosen_from_scratch_only(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import onnx

    from perception.image.segmenter.metadata import WEIGHTS_KEY
    from perception.image.segmenter.training import unpack_weights
    from service.cli.segmenter import init_width

    images, masks = _write_pairs(tmp_path, 4)
    argv = ["segmenter", "train", "--images", str(images), "--masks", str(masks), "--epochs", "1"]
    argv += ["--crops-per-image", "2", "--threads", "1", "--holdout", "0"]
    out = tmp_path / "wide.onnx"
    assert main([*argv, "--init", "scratch", "--width", "8", "-o", str(out)]) == 0
    props = {p.key: p.value for p in onnx.load(str(out)).metadata_props}
    assert init_width(unpack_weights(props[WEIGHTS_KEY])) == 8
    image = cv2.imread(str(images / "p0.jpg"))
    assert OnnxMaskModel(out).probabilities(image).shape == image.shape[:2]
    # the shipped model's weights fix its width: another one is a usage error, not a crash
    with pytest.raises(SystemExit) as caught:
        main([*argv, "--init", "default", "--width", "8", "-o", str(tmp_path / "m.onnx")])
    assert caught.value.code == 2
    assert "a new width needs --init scratch" in capsys.readouterr().err
    assert not (tmp_path / "m.onnx").exists()
