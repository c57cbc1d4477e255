"""``loom synth``, ``loom graph``, ``loom match --sample`` and ``loom eval stereo``."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import pytest

from schemas.graph import ObservedGraphSpec
from service.cli.main import main
from service.settings import get_settings
from tests.factories import paper_harness


@pytest.fixture(scope="module")
def design(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("design") / "paper.json"
    path.write_text(json.dumps(paper_harness().to_json_dict()))
    return path


@pytest.fixture(scope="module")
def samples(design: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("synth")
    assert (
        main(["synth", "--topology", str(design), "--seed", "5", "--out", str(out), "--count", "2"])
        == 0
    )
    return out


def test_synth_writes_the_sample_contract(samples: Path) -> None:
    folders = sorted(p for p in samples.iterdir() if p.is_dir())
    assert len(folders) == 2
    for folder in folders:
        names = {p.name for p in folder.iterdir()}
        assert {"image.png", "background.png", "disparity.tiff", "calibration.json"} <= names
        assert {"truth.json", "segments.png"} <= names
        calibration = json.loads((folder / "calibration.json").read_text())
        assert calibration["width"] == 1216 and calibration["height"] == 1024


def test_graph_writes_an_observed_graph_and_an_overlay(
    samples: Path, tmp_path: Path, capsys
) -> None:
    folder = sorted(p for p in samples.iterdir() if p.is_dir())[0]
    out, overlay = tmp_path / "g.json", tmp_path / "g.png"
    code = main(
        [
            "graph",
            "--sample",
            str(folder),
            "--expected-leaves",
            "6",
            "--overlay",
            str(overlay),
            "-o",
            str(out),
        ]
    )
    assert code == 0
    spec = ObservedGraphSpec.model_validate(json.loads(out.read_text()))
    assert spec.units == "m" and len(spec.segments) == 9
    assert "9 segments, 6 leaves, 4 branch nodes" in capsys.readouterr().out
    picture = cv2.imread(str(overlay))
    assert picture is not None and picture.shape == (1024, 1216, 3)


def test_match_with_a_sample_names_every_design_segment(
    design: Path, samples: Path, tmp_path: Path, capsys
) -> None:
    folder = sorted(p for p in samples.iterdir() if p.is_dir())[0]
    overlay = tmp_path / "m.png"
    code = main(
        [
            "match",
            "--topology",
            str(design),
            "--sample",
            str(folder),
            "--overlay",
            str(overlay),
            "--json",
        ]
    )
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    truth = json.loads((folder / "truth.json").read_text())
    assert {a["segment"] for a in report["assignment"]} == {s["id"] for s in truth["segments"]}
    assert report["observed_graph"]["units"] == "m" and "timings_ms" in report["perception"]
    assert overlay.is_file()


def test_eval_stereo_reports_the_issues_keys(design: Path, capsys) -> None:
    assert (
        main(
            ["eval", "stereo", "--topology", str(design), "--samples", "2", "--seed", "7", "--json"]
        )
        == 0
    )
    report = json.loads(capsys.readouterr().out)
    for key in (
        "accuracy",
        "segment_accuracy",
        "length_error_mean_m",
        "samples",
        "ms_per_sample_median",
        "failures",
    ):
        assert key in report
    assert report["samples"] == 2 and 0 <= report["accuracy"] <= 1
    assert report["length_error_mean_m"] < 0.02


def test_eval_stereo_on_a_saved_set(design: Path, samples: Path, capsys) -> None:
    assert main(["eval", "stereo", "--topology", str(design), "--root", str(samples)]) == 0
    out = capsys.readouterr().out
    assert "2 samples" in out and "accuracy" in out


def test_a_missing_sample_folder_is_a_clear_error(design: Path, tmp_path: Path, capsys) -> None:
    code = main(["match", "--topology", str(design), "--sample", str(tmp_path / "nope")])
    assert code == 1 and "no such folder" in capsys.readouterr().err


def test_graph_refuses_a_sample_above_loom_max_pixels(
    samples: Path, tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch
) -> None:
    sample = sorted(p for p in samples.iterdir() if p.is_dir())[0]
    monkeypatch.setenv("LOOM_MAX_PIXELS", "1000")  # the synthesized images are far larger
    get_settings.cache_clear()
    try:
        code = main(["graph", "--sample", str(sample), "-o", str(tmp_path / "g.json")])
    finally:
        get_settings.cache_clear()
    err = capsys.readouterr().err
    assert code == 1 and "pixels" in err and not (tmp_path / "g.json").exists()
