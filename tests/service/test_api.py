"""The REST API on SQLite and PostgreSQL: designs, uniqueness, matches, jobs, results."""

from __future__ import annotations

import json
import random
import time
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from graphs.examples import observe, paper_harness
from graphs.topology import build_topology
from tests.factories import design

PAPER = paper_harness().to_json_dict()


def graph_doc(seed: int = 1, noise: float = 0.05) -> tuple[dict, dict[str, list[str]]]:
    obs = observe(build_topology(paper_harness()), rng=random.Random(seed), noise=noise)
    g = obs.graph
    doc = {
        "units": "m",
        "nodes": [{"id": n} for n in g.nodes],
        "segments": [{"id": e.id, "from": e.a, "to": e.b, "length": e.length} for e in g.segments],
    }
    return doc, obs.truth


def is_problem(r, status: int) -> dict:
    assert r.status_code == status, r.text
    assert r.headers["content-type"].startswith("application/problem+json")
    body = r.json()
    assert body["status"] == status and body["title"] and "detail" in body
    return body


def create(client: TestClient, doc: dict = PAPER) -> dict:
    r = client.post("/v1/topologies", json=doc)
    assert r.status_code == 201, r.text
    return r.json()


# --------------------------------------------------------------------------- #
# Designs


def test_create_and_fetch_a_design(client: TestClient) -> None:
    created = create(client)
    assert created["version"] == 1 and created["warnings"] == []
    assert created["summary"]["segments"] == 9 and created["summary"]["leaves"] == 6
    got = client.get(f"/v1/topologies/{created['id']}").json()
    assert got["topology"]["segments"][0]["length"] == pytest.approx(0.345)
    assert got["latest_version"] == 1
    listing = client.get("/v1/topologies").json()
    assert listing["count"] == 1 and listing["items"][0]["id"] == created["id"]


def test_versions_are_immutable(client: TestClient) -> None:
    created = create(client)
    longer = {
        **PAPER,
        "segments": [{**PAPER["segments"][0], "length": 0.5}, *PAPER["segments"][1:]],
    }
    r = client.put(f"/v1/topologies/{created['id']}", json=longer)
    assert r.status_code == 201 and r.json()["version"] == 2
    v1 = client.get(f"/v1/topologies/{created['id']}?version=1").json()
    v2 = client.get(f"/v1/topologies/{created['id']}").json()
    assert v1["topology"]["segments"][0]["length"] == pytest.approx(0.345)
    assert v2["topology"]["segments"][0]["length"] == pytest.approx(0.5)
    assert v2["latest_version"] == 2
    is_problem(client.get(f"/v1/topologies/{created['id']}?version=3"), 404)


def test_kbl_upload_raw_and_multipart(client: TestClient, harness_dir: Path) -> None:
    kbl = next(harness_dir.glob("kbl/*/*movo*.kbl")).read_bytes()
    raw = client.post("/v1/topologies", content=kbl, headers={"content-type": "application/xml"})
    assert raw.status_code == 201, raw.text
    assert raw.json()["summary"]["segments"] == 30 and raw.json()["summary"]["format"] == "kbl"
    form = client.post("/v1/topologies", files={"file": ("movo.kbl", kbl, "application/xml")})
    # the same content under the same name: the design already stored answers
    assert form.status_code == 200 and form.json()["summary"]["leaves"] == 20
    assert form.json()["id"] == raw.json()["id"]


def test_vec_with_a_cycle_imports_with_a_warning(client: TestClient, harness_dir: Path) -> None:
    vec = (harness_dir / "vec" / "routing-examples.vec").read_bytes()
    r = client.post("/v1/topologies", content=vec, headers={"content-type": "application/xml"})
    assert r.status_code == 201
    assert any("cycle" in w for w in r.json()["warnings"])
    body = is_problem(client.get(f"/v1/topologies/{r.json()['id']}/uniqueness"), 422)
    assert "cycle" in body["detail"]


def test_paging(client: TestClient) -> None:
    ids = [create(client, {**PAPER, "name": f"paper-{i}"})["id"] for i in range(5)]
    page = client.get("/v1/topologies?limit=2&offset=2").json()
    assert page["count"] == 5 and [i["id"] for i in page["items"]] == ids[2:4]
    is_problem(client.get("/v1/topologies?limit=0"), 422)


# --------------------------------------------------------------------------- #
# Uniqueness


def test_uniqueness_keys_match_the_cli(client: TestClient) -> None:
    tid = create(client)["id"]
    u = client.get(f"/v1/topologies/{tid}/uniqueness").json()
    assert u["zeta"] == pytest.approx(1 / 9) and u["automorphisms"] == "8"
    assert "zeta_feature" not in u
    u = client.get(f"/v1/topologies/{tid}/uniqueness?length_tol=0.13").json()
    assert u["ambiguous"] == [["s7", "s8"]] and u["zeta_feature"] == pytest.approx(7 / 9)
    body = is_problem(client.get(f"/v1/topologies/{tid}/uniqueness?length_tol=-1"), 422)
    assert body["errors"][0]["pointer"] == "length_tol"


# --------------------------------------------------------------------------- #
# Matches, jobs, results


def test_synchronous_match(client: TestClient) -> None:
    tid = create(client)["id"]
    doc, truth = graph_doc()
    r = client.post(f"/v1/topologies/{tid}/matches?part_id=P-1&measurement_id=M-1&k=2", json=doc)
    assert r.status_code == 200, r.text
    result = r.json()
    assert result["state"] == "completed" and result["state_code"] == 1
    assert result["part_id"] == "P-1" and result["measurement_id"] == "M-1"
    assert result["topology_id"] == tid and result["topology_version"] == 1
    content = result["content"]
    assert {a["segment"]: a["observed"] for a in content["assignment"]} == {
        k: v[0] for k, v in truth.items()
    }
    assert content["solution_count"] == "8" and len(content["alternatives"]) == 2
    assert client.get(f"/v1/results/{result['id']}").json()["content"] == content
    job = client.get(f"/v1/jobs/{result['job_id']}").json()
    assert job["state"] == "completed" and job["result_id"] == result["id"]
    found = client.get("/v1/results?part_id=P-1").json()
    assert found["count"] == 1 and found["items"][0]["id"] == result["id"]
    assert client.get(f"/v1/results?topology_id={tid}").json()["count"] == 1
    is_problem(client.get(f"/v1/results/{result['id']}/overlay.png"), 404)


def wait_for(client: TestClient, job_id: str, timeout: float = 30) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        job = client.get(f"/v1/jobs/{job_id}").json()
        if job["state"] != "processing":
            return job
        time.sleep(0.05)
    raise AssertionError(f"job {job_id} still processing after {timeout} s")


def test_asynchronous_match(client: TestClient) -> None:
    tid = create(client)["id"]
    doc, _ = graph_doc()
    r = client.post(
        f"/v1/topologies/{tid}/matches?part_id=P-2",
        json=doc,
        headers={"Prefer": "respond-async"},
    )
    assert r.status_code == 202, r.text
    body = r.json()
    assert r.headers["location"] == f"/v1/jobs/{body['job_id']}" and body["state_code"] == 2
    job = wait_for(client, body["job_id"])
    assert job["state"] == "completed" and job["state_code"] == 1 and job["attempts"] == 1
    result = client.get(f"/v1/results/{job['result_id']}").json()
    assert result["part_id"] == "P-2" and result["content"]["cost"] >= 0


def test_large_work_goes_async(settings, tmp_path: Path) -> None:
    from service.http.app import create_app

    small = settings.model_copy(update={"async_threshold": 5})
    with TestClient(create_app(small)) as c:
        tid = create(c)["id"]
        r = c.post(f"/v1/topologies/{tid}/matches", json=graph_doc()[0])
        assert r.status_code == 202
        assert wait_for(c, r.json()["job_id"])["state"] == "completed"


def test_match_errors(client: TestClient) -> None:
    tid = create(client)["id"]
    is_problem(client.post("/v1/topologies/nope/matches", json=graph_doc()[0]), 404)
    body = is_problem(
        client.post(
            f"/v1/topologies/{tid}/matches",
            content=b'{"units": "m", "nodes": [',
            headers={"content-type": "application/json"},
        ),
        400,
    )
    assert "line 1" in body["detail"]
    doc, _ = graph_doc()
    doc["segments"][0]["length"] = True  # strict types: a boolean is not a number
    body = is_problem(client.post(f"/v1/topologies/{tid}/matches", json=doc), 422)
    assert body["errors"][0]["pointer"] == "/segments/0/length"
    doc, _ = graph_doc()
    doc["segments"][0]["colour"] = "red"
    body = is_problem(client.post(f"/v1/topologies/{tid}/matches", json=doc), 422)
    assert body["errors"][0]["pointer"] == "/segments/0/colour"
    star = {
        "units": "m",
        "nodes": [{"id": x} for x in "abcdefghij"],
        "segments": [
            {"id": f"e{i}", "from": "a", "to": x, "length": 0.1} for i, x in enumerate("bcdefghij")
        ],
    }
    body = is_problem(client.post(f"/v1/topologies/{tid}/matches", json=star), 422)
    assert body["title"] == "Observed graph does not match the design"
    is_problem(
        client.post(
            f"/v1/topologies/{tid}/matches", content=b"x", headers={"content-type": "text/plain"}
        ),
        415,
    )
    is_problem(client.post(f"/v1/topologies/{tid}/matches?k=-1", json=graph_doc()[0]), 422)


def test_unknown_ids_are_404(client: TestClient) -> None:
    for path in ("/v1/topologies/x", "/v1/jobs/x", "/v1/results/x", "/v1/topologies/x/uniqueness"):
        is_problem(client.get(path), 404)
    is_problem(client.delete("/v1/topologies/x"), 404)


def test_delete_in_use_is_409_unless_forced(client: TestClient) -> None:
    tid = create(client)["id"]
    result = client.post(f"/v1/topologies/{tid}/matches", json=graph_doc()[0]).json()
    is_problem(client.delete(f"/v1/topologies/{tid}"), 409)
    assert client.delete(f"/v1/topologies/{tid}?force=true").status_code == 204
    assert client.get("/v1/topologies").json()["count"] == 0
    is_problem(client.get(f"/v1/topologies/{tid}"), 404)
    assert client.get(f"/v1/results/{result['id']}").json()["topology_id"] == tid
    unused = create(client)["id"]
    assert client.delete(f"/v1/topologies/{unused}").status_code == 204


# --------------------------------------------------------------------------- #
# Bad input and limits


def test_bad_designs(client: TestClient) -> None:
    body = is_problem(
        client.post(
            "/v1/topologies", content=b'{"name": ', headers={"content-type": "application/json"}
        ),
        400,
    )
    assert body["errors"][0]["pointer"] == ""
    bad = {**PAPER, "segments": [{**PAPER["segments"][0], "length": -1}, *PAPER["segments"][1:]]}
    body = is_problem(client.post("/v1/topologies", json=bad), 422)
    assert body["errors"][0]["pointer"] == "/segments/0/length"
    dangling = {**PAPER, "segments": [{**PAPER["segments"][0], "to": "zz"}, *PAPER["segments"][1:]]}
    body = is_problem(client.post("/v1/topologies", json=dangling), 422)
    assert body["errors"][0]["pointer"] == "/segments/0/to"
    is_problem(
        client.post("/v1/topologies", content=b"<a/>", headers={"content-type": "image/png"}), 415
    )
    is_problem(client.post("/v1/topologies", files={"other": ("x.kbl", b"<a/>")}), 422)
    is_problem(
        client.post(
            "/v1/topologies",
            content=b"<KBL_container><Node",
            headers={"content-type": "application/xml"},
        ),
        400,
    )


def test_xml_bomb_is_refused(client: TestClient) -> None:
    # How fast it is refused is a benchmark row (bench/guards.py), not a test.
    bomb = (
        b'<?xml version="1.0"?><!DOCTYPE lolz [<!ENTITY lol "lol">'
        + b"".join(
            f'<!ENTITY lol{i} "{"&lol" + str(i - 1) + ";" if i > 1 else "&lol;"}'.encode() * 1
            + b'">'
            for i in range(1, 10)
        )
        + b"]><KBL_container>&lol9;</KBL_container>"
    )
    r = client.post("/v1/topologies", content=bomb, headers={"content-type": "application/xml"})
    is_problem(r, 422)


def test_upload_over_the_limit_is_413(client: TestClient) -> None:
    big = json.dumps({**PAPER, "name": "x" * (3 * 1024 * 1024)}).encode()
    r = client.post("/v1/topologies", content=big, headers={"content-type": "application/json"})
    is_problem(r, 413)


def test_readyz(client: TestClient) -> None:
    r = client.get("/readyz")
    assert r.status_code == 200 and r.json()["status"] == "ready"
    assert r.json()["revision"] is not None


def test_other_design_shapes(client: TestClient) -> None:
    y = design([("c", "a"), ("c", "b"), ("c", "d")], [0.3, 0.3, 0.5]).to_json_dict()
    tid = create(client, y)["id"]
    u = client.get(f"/v1/topologies/{tid}/uniqueness?length_tol=0.01").json()
    assert u["automorphisms"] == "6" and u["ambiguous"] == [["s0", "s1"]]


# --------------------------------------------------------------------------- #
# Bounded work: LOOM_MAX_SEGMENTS, uniqueness of large symmetric designs


def _star_doc(n: int) -> dict:
    return design(
        [("c", f"l{i}") for i in range(n)], [0.1 + 0.01 * i for i in range(n)]
    ).to_json_dict()


def test_matching_above_max_segments_is_413_with_the_figure(settings) -> None:
    from service.http.app import create_app

    small = settings.model_copy(update={"max_segments": 9})
    with TestClient(create_app(small)) as c:
        fits = create(c)["id"]  # the paper's harness: 9 segments
        too_big = create(c, _star_doc(10))["id"]
        doc, _ = graph_doc()
        assert c.post(f"/v1/topologies/{fits}/matches", json=doc).status_code == 200
        body = is_problem(c.post(f"/v1/topologies/{too_big}/matches", json=doc), 413)
        assert body["detail"].endswith("the design has 10 segments; LOOM_MAX_SEGMENTS is 9")
        assert "topology" in body["errors"][0]["pointer"]
        extra = {**doc, "nodes": [*doc["nodes"], {"id": "x"}]}
        first = doc["nodes"][0]["id"]
        extra["segments"] = [*doc["segments"], {"id": "ex", "from": first, "to": "x", "length": 1}]
        body = is_problem(c.post(f"/v1/topologies/{fits}/matches", json=extra), 413)
        assert body["detail"].endswith("the observed graph has 10 segments; LOOM_MAX_SEGMENTS is 9")
        assert "graph" in body["errors"][0]["pointer"]
        assert c.get(f"/v1/results?topology_id={too_big}").json()["count"] == 0
        assert c.get(f"/v1/results?topology_id={fits}").json()["count"] == 1


def test_uniqueness_of_a_large_star_shares_its_structure_across_tolerances(
    client: TestClient,
) -> None:
    n = 2_000
    tid = create(client, _star_doc(n))["id"]
    cache = client.app.state.cache
    plain = client.get(f"/v1/topologies/{tid}/uniqueness").json()
    assert plain["zeta"] == 0.0 and len(plain["automorphisms"]) == 5736  # 2000! has 5,736 digits
    basis = cache.peek(("uniqueness-basis", tid, 1))
    assert basis is not None
    tight = client.get(f"/v1/topologies/{tid}/uniqueness?length_tol=0.001").json()
    assert tight["zeta_feature"] == 1.0 and tight["automorphisms"] == plain["automorphisms"]
    loose = client.get(f"/v1/topologies/{tid}/uniqueness?length_tol=0.02").json()
    assert loose["zeta_feature"] == 0.0 and [len(g) for g in loose["ambiguous"]] == [n]
    assert cache.peek(("uniqueness-basis", tid, 1)) is basis  # computed once
