"""The ``loom`` command line: names, JSON keys and exit codes customers' scripts rely on."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from service.cli.main import main
from tests.factories import design, paper_harness

SHOW_KEYS = {
    "nodes",
    "segments",
    "leaves",
    "branches",
    "inliners",
    "total_length_m",
    "cycles",
    "warnings",
}


def write(tmp_path: Path, spec, name: str = "design.json") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(spec.to_json_dict()))
    return path


def run_json(capsys: pytest.CaptureFixture[str], *argv: str) -> dict:
    assert main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_show_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = run_json(capsys, "topology", "show", str(write(tmp_path, paper_harness())))
    assert out.keys() >= SHOW_KEYS
    assert (out["nodes"], out["segments"], out["leaves"], out["branches"], out["inliners"]) == (
        10,
        9,
        6,
        4,
        0,
    )
    assert out["total_length_m"] == pytest.approx(2.01)
    assert out["cycles"] == 0 and out["warnings"] == []
    assert all(isinstance(out[k], int) for k in ("nodes", "segments", "leaves", "cycles"))


def test_show_text(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["topology", "show", str(write(tmp_path, paper_harness()))]) == 0
    text = capsys.readouterr().out
    assert "paper-fig2" in text and "leaves 6" in text


def test_uniqueness_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = str(write(tmp_path, paper_harness()))
    out = run_json(capsys, "topology", "uniqueness", path)
    assert out["zeta"] == pytest.approx(1 / 9)
    assert out["automorphisms"] == "8"
    assert ["s1"] in out["orbits"] and ["s5", "s6", "s7", "s8"] in out["orbits"]
    assert "zeta_feature" not in out and "ambiguous" not in out

    out = run_json(capsys, "topology", "uniqueness", path, "--length-tol", "0.13")
    assert out["ambiguous"] == [["s7", "s8"]]
    assert out["zeta_feature"] == pytest.approx(7 / 9)
    out = run_json(capsys, "topology", "uniqueness", path, "--length-rel-tol", "0.01")
    assert out["zeta_feature"] == 1.0 and out["ambiguous"] == []


def test_uniqueness_diameter_tolerance(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    y = design([("c", "a"), ("c", "b"), ("c", "d")], diameters=[0.004, 0.0045, 0.01])
    out = run_json(
        capsys, "topology", "uniqueness", str(write(tmp_path, y)), "--diameter-tol", "0.001"
    )
    assert out["ambiguous"] == [["s0", "s1"]]


def test_convert_writes_loom_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    spec = design([("a", "b"), ("b", "c"), ("b", "d")], [120.0, 80.0, 80.0])
    spec = spec.model_copy(update={"units": "mm"})
    out_path = tmp_path / "out.json"
    assert main(["topology", "convert", str(write(tmp_path, spec)), "-o", str(out_path)]) == 0
    converted = json.loads(out_path.read_text())
    assert converted["units"] == "m"
    assert [s["length"] for s in converted["segments"]] == pytest.approx([0.12, 0.08, 0.08])


def test_convert_kbl_round_trips(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], harness_dir: Path
) -> None:
    kbl = next(harness_dir.glob("kbl/*/*movo*.kbl"))
    out_path = tmp_path / "movo.json"
    assert main(["topology", "convert", str(kbl), "-o", str(out_path)]) == 0
    capsys.readouterr()
    original = run_json(capsys, "topology", "show", str(kbl))
    again = run_json(capsys, "topology", "show", str(out_path))
    for key in ("nodes", "segments", "leaves", "branches", "inliners", "cycles"):
        assert again[key] == original[key]
    assert again["total_length_m"] == pytest.approx(original["total_length_m"])
    assert (original["nodes"], original["segments"], original["leaves"]) == (31, 30, 20)


def test_errors_exit_1_with_a_message(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["topology", "show", str(tmp_path / "missing.json")]) == 1
    assert "no such file" in capsys.readouterr().err

    cyclic = write(tmp_path, design([("a", "b"), ("b", "c"), ("c", "a"), ("c", "d")]))
    assert main(["topology", "show", str(cyclic)]) == 0
    assert "cycle" in capsys.readouterr().out
    assert main(["topology", "uniqueness", str(cyclic)]) == 1
    assert "cycle" in capsys.readouterr().err

    bad = tmp_path / "bad.json"
    bad.write_text('{"name": "x", "nodes": [], "segments": [], "extra": 1}')
    assert main(["topology", "show", str(bad)]) == 1
    assert "extra" in capsys.readouterr().err


def test_bad_tolerance_is_a_usage_error(tmp_path: Path) -> None:
    path = str(write(tmp_path, paper_harness()))
    with pytest.raises(SystemExit) as exit_:
        main(["topology", "uniqueness", path, "--length-tol", "-1"])
    assert exit_.value.code == 2


def test_console_script_is_installed() -> None:
    loom = shutil.which("loom", path=str(Path(sys.executable).parent))
    assert loom, "the `loom` console script is not installed next to this Python"
    result = subprocess.run([loom, "--help"], capture_output=True, text=True, check=True)
    assert "topology" in result.stdout and "serve" in result.stdout
