"""A new user's mistakes at the ``loom`` command line (issue 19): errors that name the option,
the file and what was expected; help texts; what ``--json`` prints; and the README's
walk-through, its Data section and ``.gitignore`` agreeing with what the commands do."""

from __future__ import annotations

import argparse
import itertools
import json
import re
import shlex
import shutil
import subprocess
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import pytest
from fastapi.testclient import TestClient

from service.cli.main import _parser, main
from tests.conftest import REPO, data_missing, data_root, require_data
from tests.factories import paper_harness

README = (REPO / "README.md").read_text(encoding="utf-8")


def run(capsys: pytest.CaptureFixture[str], *argv: str | Path) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _design_doc() -> dict:
    return paper_harness().to_json_dict()


def _graph_doc(diameter: float | None = None) -> dict:
    """The paper harness as a camera would report it: the same shape, no name and no root."""
    doc = _design_doc()
    segments = [
        {k: v for k, v in s.items() if k in ("id", "from", "to", "length")}
        | ({"diameter": diameter} if diameter is not None else {})
        for s in doc["segments"]
    ]
    return {"units": "m", "nodes": [{"id": n["id"]} for n in doc["nodes"]], "segments": segments}


@pytest.fixture()
def files(tmp_path: Path) -> tuple[Path, Path]:
    design, graph = tmp_path / "paper.json", tmp_path / "seen.json"
    design.write_text(json.dumps(_design_doc()))
    graph.write_text(json.dumps(_graph_doc()))
    return design, graph


# --- errors that point the right way ---------------------------------------------------------


@pytest.mark.parametrize("where", ["file", "--topology", "--graph"])
def test_a_folder_given_as_a_file_says_it_is_a_folder(
    files: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str], where: str
) -> None:
    design, graph = files
    folder = tmp_path / "a-folder"
    folder.mkdir()
    argv = {
        "file": ["topology", "show", folder],
        "--topology": ["match", "--topology", folder, "--graph", graph],
        "--graph": ["match", "--topology", design, "--graph", folder],
    }[where]
    code, _, err = run(capsys, *argv)
    assert code == 1
    assert f"{where}: {folder} is a folder; expected a file" in err
    assert "no such file" not in err


def test_a_misspelt_design_field_is_named_before_the_field_it_leaves_missing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    doc = _design_doc()
    doc["segments"][1]["lenght"] = doc["segments"][1].pop("length")
    path = tmp_path / "typo.json"
    path.write_text(json.dumps(doc))
    code, _, err = run(capsys, "topology", "show", path)
    first, *rest = err.splitlines()
    assert code == 1
    assert f"file: {path}: segments[1].lenght: unknown field 'lenght'" in first
    assert "(did you mean 'length'?)" in first
    assert rest == ["  segments[1].length: field required"]  # the other problem, on its own line


def test_a_misspelt_graph_field_names_the_option_and_the_file(
    files: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    design, _ = files
    doc = _graph_doc()
    doc["segments"][0]["diamter"] = 0.004
    path = tmp_path / "seen.json"
    path.write_text(json.dumps(doc))
    code, _, err = run(capsys, "match", "--topology", design, "--graph", path)
    assert code == 1
    assert f"--graph: {path}: segments[0].diamter: unknown field 'diamter'" in err
    assert "did you mean 'diameter'?" in err


def test_the_api_names_the_unknown_field_first_too(client: TestClient) -> None:
    doc = _design_doc()
    doc["segments"][1]["lenght"] = doc["segments"][1].pop("length")
    r = client.post("/v1/topologies", json=doc)
    body = r.json()
    assert r.status_code == 422 and r.headers["content-type"].startswith("application/problem+json")
    assert body["field"] == "segments[1].lenght"
    assert "unknown field 'lenght' (did you mean 'length'?)" in body["detail"]
    assert [e["message"] for e in body["errors"]] == [
        "unknown field 'lenght' (did you mean 'length'?)",
        "field required",
    ]


def test_an_image_given_as_the_graph_names_the_option_the_file_and_what_was_expected(
    files: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    design, _ = files
    image = tmp_path / "image.png"
    image.write_bytes(cv2.imencode(".png", np.zeros((8, 8, 3), np.uint8))[1].tobytes())
    code, _, err = run(capsys, "match", "--topology", design, "--graph", image)
    assert code == 1
    assert f"--graph: {image} is a PNG image; expected an observed graph (JSON" in err
    assert "UTF-8" not in err
    code, _, err = run(capsys, "topology", "show", image)
    assert code == 1 and f"{image} is a PNG image; expected a harness design" in err


def test_topology_and_graph_swapped_says_so(
    files: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    design, graph = files
    code, _, err = run(capsys, "match", "--topology", graph, "--graph", design)
    assert code == 1
    assert f"--graph: {design}:" in err
    assert "this looks like a design (it has 'name', 'root'), not an observed graph" in err
    assert "did you swap --topology and --graph?" in err


def test_an_observed_graph_given_as_the_design_says_it_looks_like_one(
    files: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _, graph = files
    doc = _graph_doc()
    doc["segments"][0]["truncated"] = True  # only an observed segment can leave the view
    seen = tmp_path / "truncated.json"
    seen.write_text(json.dumps(doc))
    code, _, err = run(capsys, "match", "--topology", seen, "--graph", graph)
    assert code == 1
    assert f"--topology: {seen}:" in err
    assert "this looks like an observed graph (it has 'truncated'), not a design" in err
    assert "did you swap --topology and --graph?" in err


def _sample_folder(folder: Path, *names: str) -> Path:
    """A folder laid out like a sample; the checks here look at names, never at content."""
    folder.mkdir(parents=True)
    for name in names:
        (folder / name).write_bytes(b"")
    return folder


@pytest.mark.parametrize("command", ["graph", "match"])
def test_a_folder_of_samples_says_so_and_names_one(
    files: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str
) -> None:
    design, _ = files
    parent = tmp_path / "samples"
    parts = ("image.png", "disparity.tiff", "background.png", "calibration.json")
    for i in range(2):
        _sample_folder(parent / f"sample_{i:04d}", *parts)
    argv = {
        "graph": ["graph", "--sample", parent, "-o", tmp_path / "g.json"],
        "match": ["match", "--topology", design, "--sample", parent],
    }[command]
    code, _, err = run(capsys, *argv)
    assert code == 1
    assert f"--sample: {parent} is a folder of 2 samples, not one sample" in err
    assert f"--sample {parent / 'sample_0000'}" in err
    assert "calibration" not in err
    assert not (tmp_path / "g.json").exists()


def test_a_sample_without_disparity_names_the_files_it_looks_for(
    files: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    design, _ = files
    sample = _sample_folder(
        tmp_path / "sample_0000", "image.png", "background.png", "calibration.json"
    )
    code, _, err = run(capsys, "match", "--topology", design, "--sample", sample)
    assert code == 1
    assert f"--sample: the sample {sample} has no disparity.tiff or disparity.png" in err


def test_a_file_given_as_the_sample_says_a_folder_was_expected(
    files: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    design, _ = files
    code, _, err = run(capsys, "graph", "--sample", design, "-o", tmp_path / "g.json")
    assert code == 1 and f"--sample: {design} is a file; expected a sample folder" in err


def test_overlay_with_a_graph_is_refused(
    files: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    design, graph = files
    overlay = tmp_path / "match.png"
    with pytest.raises(SystemExit) as stopped:
        main(["match", "--topology", str(design), "--graph", str(graph), "--overlay", str(overlay)])
    err = capsys.readouterr().err
    assert stopped.value.code == 2
    assert "--overlay needs --sample" in err and "--graph" in err
    assert not overlay.exists()


# --- help texts and what --json prints -------------------------------------------------------


def _commands(
    parser: argparse.ArgumentParser, path: tuple[str, ...] = ()
) -> Iterator[tuple[tuple[str, ...], argparse.ArgumentParser]]:
    """Every (sub)command of ``loom`` and its parser, depth first."""
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _commands(sub, (*path, name))


def _options(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    skip = (argparse._HelpAction, argparse._VersionAction, argparse._SubParsersAction)
    return [a for a in parser._actions if not isinstance(a, skip)]


def test_the_top_level_help_says_what_loom_is(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert "``" not in out and "The loom command line" not in out.replace("`", "")
    assert "wire harness" in out and "design" in out


def test_every_option_of_every_command_has_help_text() -> None:
    missing = [
        f"loom {' '.join(path)} {action.option_strings or action.dest}"
        for path, parser in _commands(_parser())
        for action in _options(parser)
        if not (action.help or "").strip()
    ]
    assert missing == []


def test_serve_help_says_how_a_station_on_another_host_reaches_it(
    capsys: pytest.CaptureFixture[str],
) -> None:
    with pytest.raises(SystemExit):
        main(["serve", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "--host" in out and "0.0.0.0" in out and "LOOM_API_KEYS" in out


def test_json_prints_solutions_only_when_enumerated(
    files: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    design, graph = files
    code, out, _ = run(capsys, "match", "--topology", design, "--graph", graph, "--json")
    assert code == 0 and "solutions" not in json.loads(out)
    argv = ["match", "--topology", design, "--graph", graph, "--json", "--enumerate"]
    code, out, _ = run(capsys, *argv)
    assert code == 0 and len(json.loads(out)["solutions"]) == 8


def test_residuals_leave_out_features_nobody_knows(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    design = tmp_path / "design.json"
    doc = _design_doc()
    design.write_text(json.dumps(doc))
    bare, thick = tmp_path / "bare.json", tmp_path / "thick.json"
    bare.write_text(json.dumps(_graph_doc()))
    thick.write_text(json.dumps(_graph_doc(diameter=0.006)))
    _, out, _ = run(capsys, "match", "--topology", design, "--graph", thick, "--json")
    assert json.loads(out)["residuals"].keys() == {"length"}  # the design knows no diameter
    for s in doc["segments"]:
        s["diameter"] = 0.005
    design.write_text(json.dumps(doc))
    _, out, _ = run(capsys, "match", "--topology", design, "--graph", bare, "--json")
    assert json.loads(out)["residuals"].keys() == {"length"}  # the camera saw no diameter
    _, out, _ = run(capsys, "match", "--topology", design, "--graph", thick, "--json")
    residuals = json.loads(out)["residuals"]
    assert residuals.keys() == {"length", "diameter"}
    assert residuals["diameter"] == pytest.approx(9 * 0.001)  # 9 segments 1 mm off, 1 per metre


# --- the README ------------------------------------------------------------------------------


def _table_rows(command: tuple[str, ...]) -> str:
    prefix = f"| `loom {' '.join(command)} "
    return "\n".join(line for line in README.splitlines() if line.startswith(prefix))


def test_the_readme_command_table_lists_every_option() -> None:
    missing = []
    for path, parser in _commands(_parser()):
        options = [a for a in _options(parser) if "--xsd-dir" not in a.option_strings]
        if not path or not options:
            continue
        rows = _table_rows(path)
        for action in options:
            names = action.option_strings or [action.dest.upper()]
            if not any(re.search(rf"(?<![\w-]){re.escape(n)}(?![\w-])", rows) for n in names):
                missing.append(f"loom {' '.join(path)} {names[-1]}")
    assert missing == []


@dataclass
class Step:
    """One command of the walk-through and the lines the README says it prints."""

    line: str
    expected: list[str] = field(default_factory=list)


def _walkthrough() -> tuple[str, dict[str, str], list[Step]]:
    """The walk-through's script, the files its here-documents write, and its commands."""
    section = README.split("## A five-minute walk-through", 1)[1]
    script = section.split("```bash\n", 1)[1].split("\n```", 1)[0]
    heredocs: dict[str, str] = {}
    steps: list[Step] = []
    output = False
    lines = iter(script.replace("\\\n", " ").splitlines())
    for line in lines:
        opened = re.match(r"cat > (\S+) <<'(\w+)'$", line)
        if opened:
            body = []
            for inner in lines:
                if inner == opened.group(2):
                    break
                body.append(inner)
            heredocs[opened.group(1)] = "\n".join(body) + "\n"
            output = False
        elif line.startswith("#   ") and output:  # right below a command: what it prints
            steps[-1].expected.append(line[4:])
        elif line.strip() and not line.startswith("#"):
            steps.append(Step(line))
            output = True
        else:
            output = False  # a comment of the walk-through's own, or a blank line
    return script, heredocs, steps


def _loom_argv(line: str, variables: dict[str, str]) -> list[str] | None:
    """A ``loom …`` line as arguments (variables expanded), or None for another command."""
    words = shlex.split(line.split(" # ")[0].split(" & ")[0].split(" 2> ")[0], comments=True)
    while words and "=" in words[0]:
        words = words[1:]  # LOOM_API_KEYS=… loom serve
    if not words or words[0] != "loom":
        return None
    return [re.sub(r"\$(\w+)|\$\{(\w+)\}", lambda m: variables[m[1] or m[2]], w) for w in words[1:]]


def test_the_walkthrough_runs_in_a_scratch_folder_and_says_how_a_station_connects() -> None:
    script, _, steps = _walkthrough()
    commands = [s.line for s in steps]
    scratch = next(i for i, c in enumerate(commands) if c.startswith('cd "$(mktemp -d)"'))
    assert all(not c.startswith("loom") for c in commands[:scratch])  # nothing written before
    assert any("loom serve --host 0.0.0.0" in c and "LOOM_API_KEYS=" in c for c in commands)
    assert "X-API-Key" in script


def test_every_walkthrough_command_parses() -> None:
    variables = {"data": "/data", "movo": "/data/movo.kbl", "id": "x", "repo": "/repo"}
    parser = _parser()
    argvs = [_loom_argv(s.line, variables) for s in _walkthrough()[2]]
    argvs = [a for a in argvs if a is not None]
    assert len(argvs) >= 12
    for argv in argvs:
        parser.parse_args(argv)  # a usage error exits, failing the test


#: Walk-through commands not run here: the service, and the stereo chain (seconds per
#: sample; ``tests/service/test_cli_stereo.py`` runs the same commands on smaller samples).
_NOT_RUN = ("serve", "synth", "graph", "eval")


def test_the_walkthrough_commands_print_what_the_readme_says(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    _, heredocs, steps = _walkthrough()
    monkeypatch.chdir(tmp_path)
    for name, body in heredocs.items():
        (tmp_path / name).write_text(body)
    data = data_root()
    movo = re.search(r'^movo="\$data/(\S+)"$', "\n".join(s.line for s in steps), re.M)
    assert movo is not None
    variables = {"data": str(data), "movo": str(data / movo.group(1))}
    checked, skipped = 0, []
    for step in steps:
        argv = _loom_argv(step.line, variables)
        if argv is None or not step.expected or argv[0] in _NOT_RUN or "--sample" in argv:
            continue
        if any(str(data) in a and not Path(a).exists() for a in argv):
            skipped.append(step.line)
            continue
        code, out, err = run(capsys, *argv)
        assert code == 0, (step.line, err)
        printed = [" ".join(line.split()) for line in out.splitlines()]
        at = 0  # expected lines appear in order; "..." stands for lines left out
        for want in (" ".join(line.split()) for line in step.expected):
            if want.startswith("..."):
                continue
            assert want in printed[at:], (step.line, want, out)
            at = printed.index(want, at) + 1
        checked += 1
    assert checked + len(skipped) >= 7 and checked >= 4
    if skipped:
        pytest.skip(data_missing("harness", data / "harness") + f"; not run: {skipped}")


def test_gitignore_covers_what_the_walkthrough_writes() -> None:
    if shutil.which("git") is None or not (REPO / ".git").exists():
        pytest.skip("not a git checkout")
    _, heredocs, steps = _walkthrough()
    written = set(heredocs) | {"loom-data/loom.db", "serve.log"}
    for step in steps:
        words = _loom_argv(step.line, {"data": "/d", "movo": "/d/movo.kbl", "id": "x"}) or []
        for option, value in itertools.pairwise(words):
            if option in ("-o", "--out", "--overlay", "--plot", "--overlays"):
                written.add(value if "." in Path(value).name else f"{value}/sample_0000/x.png")
    assert {"paper.json", "samples/sample_0000/x.png", "match.png", "g.json"} <= written
    ignored = subprocess.run(
        ["git", "check-ignore", "--no-index", *sorted(written)],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=False,
    ).stdout.split()
    assert sorted(ignored) == sorted(written)
    hidden = subprocess.run(
        ["git", "ls-files", "--cached", "--ignored", "--exclude-standard"],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    assert hidden == []  # no tracked file is hidden by a pattern


# --- the Data section and the skip messages --------------------------------------------------


def test_the_readme_data_section_describes_every_set_the_tests_read() -> None:
    section = README.split("\n## Data\n", 1)[1].split("\n## ", 1)[0]
    for folder in (
        "cvf-dlo/BWH",
        "cvf-dlo/EWD",
        "cvf-dlo/SBHC",
        "cvf-dlo/LABD_Syn",
        "cvf-dlo/LABD_design_cables",
        "harness/kbl",
        "harness/vec",
        "harness/xsd",
        "harness/trackdlo",
        "gnn-dmlo/masks",
    ):
        assert f"`{folder}" in section, folder
    assert "LOOM_DATA" in section and "../shared/data" in section
    for licence in ("CC BY-SA 4.0", "MIT", "no licence stated"):
        assert licence in section


def test_a_skip_for_missing_data_points_to_the_readme(tmp_path: Path) -> None:
    absent = tmp_path / "cvf-dlo" / "SBHC"
    with pytest.raises(pytest.skip.Exception) as skipped:
        require_data("SBHC", absent)
    message = str(skipped.value)
    assert message.startswith("data set SBHC not found under $LOOM_DATA=")
    assert str(absent) in message and "see README, section Data" in message
    assert require_data("SBHC", tmp_path) == tmp_path  # present: no skip
