"""A match answer says how sure it is of each segment, and gives a verdict (issue 16, item 2)."""

from __future__ import annotations

import random

from fastapi.testclient import TestClient

from graphs.examples import observe, paper_harness
from graphs.topology import build_topology


def _graph(noise: float) -> dict:
    g = observe(build_topology(paper_harness()), rng=random.Random(4), noise=noise).graph
    return {
        "units": "m",
        "nodes": [{"id": n} for n in g.nodes],
        "segments": [{"id": e.id, "from": e.a, "to": e.b, "length": e.length} for e in g.segments],
    }


def test_the_api_gives_sure_margin_exchanges_and_a_verdict(client: TestClient) -> None:
    tid = client.post("/v1/topologies", json=paper_harness().to_json_dict()).json()["id"]
    exact = client.post(f"/v1/topologies/{tid}/matches?k=1", json=_graph(0.0))
    assert exact.status_code == 200, exact.text
    content = exact.json()["content"]
    assert content["verdict"] == "ok"
    for item in content["assignment"]:
        assert item["sure"] is True and set(item) >= {"margin", "exchanges_with"}
    leaves = {i["segment"]: i for i in content["assignment"]}
    # s7 and s8 (225 and 100 mm, one node) are exchanged with each other and nothing else.
    assert leaves["s7"]["exchanges_with"] == ["s8"] and leaves["s7"]["margin"] > 0
    rough = client.post(f"/v1/topologies/{tid}/matches?k=1", json=_graph(0.10)).json()
    assert rough["content"]["verdict"] == "mismatch"  # 10 % off: beyond 2 mm + 1 %
