"""Each alternative of a match says which design segments it exchanges with the best."""

from __future__ import annotations

import json
import random
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from graphs.examples import observe, paper_harness
from graphs.optimal import Match, SegmentMatch, exchanged_segments, match
from graphs.topology import build_topology
from service.cli.main import main
from service.reports import describe_exchanges, match_report


def _observed(seed: int = 1, noise: float = 0.02):
    return observe(build_topology(paper_harness()), rng=random.Random(seed), noise=noise)


def _graph_doc(seed: int = 1) -> dict:
    g = _observed(seed).graph
    return {
        "units": "m",
        "nodes": [{"id": n} for n in g.nodes],
        "segments": [{"id": e.id, "from": e.a, "to": e.b, "length": e.length} for e in g.segments],
    }


def _m(*items: tuple[str, str, bool]) -> Match:
    return Match(tuple(SegmentMatch(d, (o,), r) for d, o, r in items), 0.0, {}, {})


def test_exchanges_are_the_segments_assigned_otherwise() -> None:
    best = _m(("s1", "o1", False), ("s2", "o2", False), ("s3", "o3", False))
    assert exchanged_segments(best, best) == ()
    swapped = _m(("s1", "o2", False), ("s2", "o1", False), ("s3", "o3", False))
    assert exchanged_segments(best, swapped) == ("s1", "s2")
    flipped = _m(("s1", "o1", False), ("s2", "o2", False), ("s3", "o3", True))
    assert exchanged_segments(best, flipped) == ("s3",)
    # partial views: a segment seen in only one of the two differs too
    unseen = _m(("s1", "o1", False), ("s3", "o2", False))
    assert exchanged_segments(best, unseen) == ("s2", "s3")
    assert exchanged_segments(unseen, best) == ("s3", "s2")


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_every_alternative_lists_exactly_what_differs(seed: int) -> None:
    topology = build_topology(paper_harness())
    report = match_report(match(topology, _observed(seed, noise=0.05).graph, k=5))
    best = {a.segment: (a.observed, a.reversed) for a in report.assignment}
    assert report.alternatives
    for alt in report.alternatives:
        theirs = {a.segment: (a.observed, a.reversed) for a in alt.assignment}
        assert alt.exchanges and set(alt.exchanges) == {s for s in best if best[s] != theirs[s]}


def test_a_swap_reads_as_one_and_other_changes_as_a_list() -> None:
    report = match_report(match(build_topology(paper_harness()), _observed().graph, k=3))
    first, second, third = report.alternatives
    assert first.exchanges == ["s7", "s8"] and describe_exchanges(report, first) == "s7 ↔ s8"
    assert describe_exchanges(report, second) == "s5 ↔ s6"
    assert describe_exchanges(report, third) == "s7, s8, s5, s6"


def test_the_api_answers_exchanges(client: TestClient) -> None:
    tid = client.post("/v1/topologies", json=paper_harness().to_json_dict()).json()["id"]
    r = client.post(f"/v1/topologies/{tid}/matches?k=2", json=_graph_doc())
    assert r.status_code == 200, r.text
    alternatives = r.json()["content"]["alternatives"]
    assert [a["exchanges"] for a in alternatives] == [["s7", "s8"], ["s5", "s6"]]


def test_the_cli_prints_what_each_alternative_exchanges(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    design, graph = tmp_path / "design.json", tmp_path / "graph.json"
    design.write_text(json.dumps(paper_harness().to_json_dict()))
    graph.write_text(json.dumps(_graph_doc()))
    assert main(["match", "--topology", str(design), "--graph", str(graph), "--k", "3"]) == 0
    lines = [x for x in capsys.readouterr().out.splitlines() if x.startswith("alternative")]
    assert len(lines) == 3
    assert lines[0].startswith("alternative 1: cost ") and lines[0].endswith(", exchanges s7 ↔ s8")
    assert lines[2].endswith(", exchanges s7, s8, s5, s6")
