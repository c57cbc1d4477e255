"""``LOOM_MAX_SEGMENTS`` in ``loom match``: refused before any work, naming the figure."""

from __future__ import annotations

import json
import random
from collections.abc import Iterator
from pathlib import Path

import pytest

from graphs.examples import observe, paper_harness
from graphs.topology import build_topology
from service.cli.main import main
from service.settings import get_settings


def _files(tmp_path: Path) -> tuple[Path, Path]:
    spec = paper_harness()
    g = observe(build_topology(spec), rng=random.Random(1), noise=0.05).graph
    graph = {
        "units": "m",
        "nodes": [{"id": n} for n in g.nodes],
        "segments": [{"id": e.id, "from": e.a, "to": e.b, "length": e.length} for e in g.segments],
    }
    topology, observed = tmp_path / "design.json", tmp_path / "graph.json"
    topology.write_text(json.dumps(spec.to_json_dict()))
    observed.write_text(json.dumps(graph))
    return topology, observed


def test_loom_match_over_the_limit_exits_1_with_the_figure(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    topology, observed = _files(tmp_path)
    argv = ["match", "--topology", str(topology), "--graph", str(observed)]
    monkeypatch.setenv("LOOM_MAX_SEGMENTS", "8")
    get_settings.cache_clear()  # the settings are read once per process
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "the design has 9 segments; LOOM_MAX_SEGMENTS is 8" in err
    monkeypatch.setenv("LOOM_MAX_SEGMENTS", "9")
    get_settings.cache_clear()
    assert main(argv) == 0, capsys.readouterr().err


@pytest.fixture(autouse=True)
def _fresh_settings() -> Iterator[None]:
    """No cached settings from another test in, none of ours out."""
    get_settings.cache_clear()
    yield
    get_settings.cache_clear()
