"""``loom match``: keys of the result contract, enumeration, errors."""

from __future__ import annotations

import json
import random
from pathlib import Path

import pytest

from graphs.examples import observe, paper_harness
from graphs.topology import build_topology
from service.cli.main import main

RESULT_KEYS = {
    "assignment",
    "cost",
    "residuals",
    "alternatives",
    "solution_count",
    "margin",
    "partial",
    "unmatched_segments",
    "scale",
    "timings_ms",
}


def graph_doc(observation, units: str = "m") -> dict:
    g = observation.graph
    return {
        "units": units,
        "nodes": [{"id": n} for n in g.nodes],
        "segments": [
            {"id": e.id, "from": e.a, "to": e.b, "length": e.length, "truncated": e.truncated}
            for e in g.segments
        ],
    }


@pytest.fixture()
def files(tmp_path: Path) -> tuple[Path, Path, dict]:
    topo = build_topology(paper_harness())
    obs = observe(topo, rng=random.Random(11), noise=0.05)
    design_path = tmp_path / "paper.json"
    design_path.write_text(json.dumps(paper_harness().to_json_dict()))
    graph_path = tmp_path / "graph.json"
    graph_path.write_text(json.dumps(graph_doc(obs)))
    return design_path, graph_path, obs.truth


def run(capsys, *argv: str) -> dict:
    assert main(["match", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_match_json_contract(files, capsys) -> None:
    design_path, graph_path, truth = files
    out = run(capsys, "--topology", str(design_path), "--graph", str(graph_path), "--k", "2")
    assert out.keys() >= RESULT_KEYS
    assert {a["segment"]: a["observed"] for a in out["assignment"]} == {
        k: v[0] for k, v in truth.items()
    }
    assert out["solution_count"] == "8" and out["partial"] is False
    assert len(out["alternatives"]) == 2 and out["margin"] > 0
    assert out["unmatched_segments"] == [] and out["scale"] is None
    assert set(out["residuals"]) == {"length"}  # no diameters or colours: nothing compared
    assert all(isinstance(a["reversed"], bool) for a in out["assignment"])
    assert "solutions" not in out  # only with --enumerate


def test_match_enumerate_lists_every_solution(files, capsys) -> None:
    design_path, graph_path, _ = files
    out = run(capsys, "--topology", str(design_path), "--graph", str(graph_path), "--enumerate")
    assert len(out["solutions"]) == 8
    assert min(s["cost"] for s in out["solutions"]) == pytest.approx(out["cost"])


def test_match_enumerate_limit(files, capsys) -> None:
    design_path, graph_path, _ = files
    argv = ["match", "--topology", str(design_path), "--graph", str(graph_path)]
    assert main([*argv, "--enumerate", "--limit", "5"]) == 1
    assert "8" in capsys.readouterr().err


def test_match_text_output(files, capsys) -> None:
    design_path, graph_path, _ = files
    assert main(["match", "--topology", str(design_path), "--graph", str(graph_path)]) == 0
    assert "full view" in capsys.readouterr().out


def test_match_bad_graph_names_the_field(files, tmp_path: Path, capsys) -> None:
    design_path, _, _ = files
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"units": "m", "nodes": [{"id": "a"}], "segments": []}))
    assert main(["match", "--topology", str(design_path), "--graph", str(bad)]) == 1
    assert "segments" in capsys.readouterr().err
    cyclic = tmp_path / "cyclic.json"
    cyclic.write_text(
        json.dumps(
            {
                "nodes": [{"id": x} for x in "abc"],
                "segments": [
                    {"id": "e0", "from": "a", "to": "b", "length": 1},
                    {"id": "e1", "from": "b", "to": "c", "length": 1},
                    {"id": "e2", "from": "c", "to": "a", "length": 1},
                ],
            }
        )
    )
    assert main(["match", "--topology", str(design_path), "--graph", str(cyclic)]) == 1
    assert "cycle" in capsys.readouterr().err
    broken = tmp_path / "broken.json"
    broken.write_text('{"units": "m", "nodes": [')
    assert main(["match", "--topology", str(design_path), "--graph", str(broken)]) == 1
    assert "line 1" in capsys.readouterr().err


def test_match_kbl_design_against_its_own_graph(harness_dir: Path, tmp_path: Path, capsys) -> None:
    from graphs.formats import read_topology

    kbl = next(harness_dir.glob("kbl/*/*movo*.kbl"))
    topo = build_topology(read_topology(kbl.read_bytes()).topology)
    obs = observe(topo, rng=random.Random(2), noise=0.0)
    graph_path = tmp_path / "movo-graph.json"
    graph_path.write_text(json.dumps(graph_doc(obs)))
    out = run(capsys, "--topology", str(kbl), "--graph", str(graph_path), "--k", "0")
    assert out["cost"] == pytest.approx(0.0, abs=1e-9)
    assert int(out["solution_count"]) >= 1
