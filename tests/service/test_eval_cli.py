"""``loom eval instances`` and ``loom eval masks``: keys of the JSON reports, on a small copy of
the BWH layout."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from service.cli.main import main
from tests.conftest import require_data
from tests.service.onnx_models import grey_input_model, needs_onnx, save_colour_model


def _bwh_copy(root: Path) -> None:
    """Two images of two crossing cables each, in the BWH layout (imgs, masks, labels)."""
    for folder in ("imgs", "masks", "masks_r101", "labels"):
        (root / folder).mkdir(parents=True)
    for k, (dy, colour) in enumerate([(0, (0, 0, 255)), (20, (0, 255, 0))]):
        image = np.full((120, 200, 3), 30, np.uint8)
        a = np.zeros((120, 200), np.uint8)
        b = np.zeros((120, 200), np.uint8)
        cv2.line(a, (10, 20 + dy), (190, 100 - dy // 2), 255, 7)
        cv2.line(b, (10, 100), (190, 20), 255, 7)
        image[a > 0] = colour
        image[b > 0] = (255, 0, 0)
        stem = f"b2_{k}"
        cv2.imwrite(str(root / "imgs" / f"{stem}.jpg"), image)
        cv2.imwrite(str(root / "masks" / f"{stem}.png"), np.maximum(a, b))
        cv2.imwrite(str(root / "masks_r101" / f"{stem}.png"), np.maximum(a, b))
        for i, route in enumerate((a, b)):
            label = np.zeros((120, 200, 3), np.uint8)
            label[route > 0] = (0, 200, 200)
            cv2.imwrite(str(root / "labels" / f"{stem}_{i}.png"), label)


def test_eval_instances_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _bwh_copy(tmp_path / "BWH")
    overlays = tmp_path / "overlays"
    argv = [
        "eval",
        "instances",
        "--dataset",
        "bwh",
        "--root",
        str(tmp_path / "BWH"),
        "--mask",
        "gt",
        "--json",
        "--overlays",
        str(overlays),
    ]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("pq_dlo", "pq", "dice", "images", "ms_per_image_median", "per_tier", "per_image"):
        assert key in out
    assert out["images"] == 2 and set(out["per_tier"]) == {"b2"}
    assert all(0.0 <= out[k] <= 1.0 for k in ("pq_dlo", "pq", "dice"))
    assert {p["name"] for p in out["per_image"]} == {"b2_0", "b2_1"}
    assert out["pq_dlo"] > 0.5  # two clean crossing cables
    assert sorted(p.name for p in overlays.iterdir()) == ["b2_0.png", "b2_1.png"]


def test_eval_instances_text_and_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _bwh_copy(tmp_path / "BWH")
    root = str(tmp_path / "BWH")
    assert main(["eval", "instances", "--dataset", "bwh", "--root", root, "--mask", "r101"]) == 0
    captured = capsys.readouterr()
    assert "b2" in captured.out and "PQ_dlo" in captured.out
    assert main(["eval", "instances", "--dataset", "bwh", "--root", root, "--mask", "r50"]) == 1
    assert "r50" in capsys.readouterr().err
    assert main(["eval", "instances", "--dataset", "ewd", "--root", root]) == 1
    assert main(["eval", "instances", "--dataset", "bwh", "--root", str(tmp_path / "x")]) == 1


@pytest.mark.parametrize("method", ["faithful", "loom"])
def test_eval_instances_method(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], method: str
) -> None:
    _bwh_copy(tmp_path / "BWH")
    argv = ["eval", "instances", "--dataset", "bwh", "--root", str(tmp_path / "BWH")]
    assert main([*argv, "--method", method, "--json"]) in (0, None)
    report = json.loads(capsys.readouterr().out)
    assert report["method"] == method
    assert report["images"] == 2 and report["pq_dlo"] > 0.8
    with pytest.raises(SystemExit):
        main([*argv, "--method", "nope"])


def test_sbhc_with_the_authors_colour_thresholds(loom_data: Path, capsys) -> None:
    """The CVF-DLO authors' SBHC colour rule is the mask their code and the paper's rows use."""
    root = require_data("SBHC", loom_data / "cvf-dlo" / "SBHC")
    code = main(
        [
            "eval",
            "instances",
            "--dataset",
            "sbhc",
            "--root",
            str(root),
            "--mask",
            "color-authors",
            "--json",
        ]
    )
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    assert report["images"] >= 80
    assert report["dice"] > 0.99 and report["pq_dlo"] > 0.97 and report["pq"] > 0.98


def test_repeat_keeps_the_fastest_run_and_is_checked(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from service.cli.eval.instances import evaluate_instances

    _bwh_copy(tmp_path / "BWH")
    root = tmp_path / "BWH"
    once = evaluate_instances("bwh", root, repeat=1)
    thrice = evaluate_instances("bwh", root, repeat=3)
    assert thrice["repeat"] == 3
    assert [i["pq_dlo"] for i in thrice["per_image"]] == [i["pq_dlo"] for i in once["per_image"]]
    with pytest.raises(ValueError, match="repeat"):
        evaluate_instances("bwh", root, repeat=0)
    argv = ["eval", "instances", "--dataset", "bwh", "--root", str(root), "--json"]
    assert main([*argv, "--repeat", "2"]) in (0, None)
    assert json.loads(capsys.readouterr().out)["repeat"] == 2
    with pytest.raises(SystemExit):
        main([*argv, "--repeat", "0"])


# --------------------------------------------------------------------------- pooled PQ, branched


def test_eval_instances_pools_pq_over_the_set(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _bwh_copy(tmp_path / "BWH")
    argv = ["eval", "instances", "--dataset", "bwh", "--root", str(tmp_path / "BWH"), "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    per_image = out["per_image"]
    assert out["pq"] == pytest.approx(sum(p["pq"] for p in per_image) / len(per_image))
    for key in ("tp", "fp", "fn"):
        assert out[key] == sum(p[key] for p in per_image)
    assert out["tp"] + out["fn"] == 4  # two ground-truth routes in each of two images
    assert 0.0 < out["pq_pooled"] <= 1.0
    assert out["branched"] == "auto" and out["mask_ms_per_image_median"] >= 0.0


@pytest.mark.parametrize("branched", ["auto", "yes", "no"])
def test_eval_instances_branched_is_reported_as_asked(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], branched: str
) -> None:
    _bwh_copy(tmp_path / "BWH")
    argv = ["eval", "instances", "--dataset", "bwh", "--root", str(tmp_path / "BWH")]
    assert main([*argv, "--branched", branched, "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["branched"] == branched and report["pq_dlo"] > 0.8
    assert main([*argv, "--branched", branched]) == 0
    text = capsys.readouterr().out
    assert f"branched {branched}" in text and "PQ over the whole set" in text
    with pytest.raises(SystemExit):
        main([*argv, "--branched", "maybe"])


# --------------------------------------------------------------------------- --mask model

#: The copy's red, green and blue cables on dark grey (30): ``logit = 20 (R + G + B) − 10``.
_ANY_COLOUR = ((20.0, 20.0, 20.0), -10.0)


@needs_onnx
def test_eval_with_a_model_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _bwh_copy(tmp_path / "BWH")
    model = save_colour_model(tmp_path / "cables.onnx", *_ANY_COLOUR)
    common = ["--dataset", "bwh", "--root", str(tmp_path / "BWH"), "--mask", "model"]
    assert main(["eval", "masks", *common, "--model", str(model), "--json"]) == 0
    masks = json.loads(capsys.readouterr().out)
    assert masks["mask"] == "model" and masks["model"] == str(model) and masks["images"] == 2
    assert masks["mask_iou"] > 0.8 and masks["mask_iou_median"] > 0.8
    assert main(["eval", "instances", *common, "--model", str(model), "--json"]) == 0
    instances = json.loads(capsys.readouterr().out)
    assert instances["mask"] == "model" and instances["pq_dlo"] > 0.5


@needs_onnx
def test_a_bad_model_file_exits_1_naming_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _bwh_copy(tmp_path / "BWH")
    garbage = tmp_path / "garbage.onnx"
    garbage.write_bytes(b"not an onnx file")
    grey = tmp_path / "grey.onnx"
    grey.write_bytes(grey_input_model())
    common = ["--dataset", "bwh", "--root", str(tmp_path / "BWH"), "--mask", "model"]
    for action in ("masks", "instances"):
        for bad in (garbage, grey):
            assert main(["eval", action, *common, "--model", str(bad)]) == 1
            assert "model" in capsys.readouterr().err
        assert main(["eval", action, *common, "--model", str(tmp_path / "absent.onnx")]) == 1
        assert "--model" in capsys.readouterr().err


def test_model_goes_with_mask_model_only(tmp_path: Path) -> None:
    _bwh_copy(tmp_path / "BWH")
    for action in ("masks", "instances"):
        argv = ["eval", action, "--dataset", "bwh", "--root", str(tmp_path / "BWH")]
        with pytest.raises(SystemExit) as usage:
            main([*argv, "--mask", "gt", "--model", str(tmp_path / "m.onnx")])
        assert usage.value.code == 2


# --------------------------------------------------------------------------- loom eval masks


def test_eval_masks_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _bwh_copy(tmp_path / "BWH")
    argv = ["eval", "masks", "--dataset", "bwh", "--root", str(tmp_path / "BWH")]
    assert main([*argv, "--mask", "r101", "--json"]) == 0  # the copy's r101 masks are its truth
    out = json.loads(capsys.readouterr().out)
    for key in ("mask_iou", "mask_iou_median", "images", "ms_per_image_median", "per_image"):
        assert key in out
    assert out["images"] == 2 and out["mask_iou"] == pytest.approx(1.0)
    assert [set(p) for p in out["per_image"]] == [{"name", "mask_iou", "ms"}] * 2
    assert main([*argv, "--mask", "color"]) == 0
    assert "mask IoU" in capsys.readouterr().out
    assert main([*argv, "--mask", "r50"]) == 1  # BWH ships no R50 masks
    assert "r50" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(argv)  # --mask is required


def test_eval_masks_pools_intersections_and_unions(tmp_path: Path) -> None:
    from perception.evaluation.datasets import open_dataset
    from perception.image.masks import color_mask
    from service.cli.eval.masks import evaluate_masks

    _bwh_copy(tmp_path / "BWH")
    root = tmp_path / "BWH"
    report = evaluate_masks("bwh", root, mask="color")
    inter = union = 0
    ious = []
    for sample in open_dataset("bwh", root):
        found = color_mask(sample.image, allow_empty=True)
        i, u = int((found & sample.gt_mask).sum()), int((found | sample.gt_mask).sum())
        inter, union = inter + i, union + u
        ious.append(i / u)
    assert report["mask_iou"] == pytest.approx(inter / union)
    assert [p["mask_iou"] for p in report["per_image"]] == pytest.approx(ious)
    assert report["mask_iou_median"] == pytest.approx(sum(ious) / 2)  # the median of two
