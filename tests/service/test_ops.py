"""Operating Loom: tenants and keys, request ids, JSON logs, Prometheus metrics."""

from __future__ import annotations

import io
import json
import logging
import random
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from graphs.examples import observe, paper_harness
from graphs.topology import build_topology
from service.http.app import create_app
from service.http.middleware.observability import JsonFormatter
from service.http.middleware.tenants import KeyRing, parse_api_keys

KEY_A, KEY_B = "key-aaaa-1111", "key-bbbb-2222"
A, B = {"X-API-Key": KEY_A}, {"X-API-Key": KEY_B}


def graph_doc() -> dict:
    g = observe(build_topology(paper_harness()), rng=random.Random(1), noise=0.05).graph
    return {
        "nodes": [{"id": n} for n in g.nodes],
        "segments": [{"id": e.id, "from": e.a, "to": e.b, "length": e.length} for e in g.segments],
    }


@pytest.fixture()
def keyed(settings):
    keyed_settings = settings.model_copy(update={"api_keys": f"plant-a:{KEY_A},plant-b:{KEY_B}"})
    with TestClient(create_app(keyed_settings)) as client:
        yield client


def test_keys_are_required_except_for_health(keyed: TestClient) -> None:
    for path in ("/v1/topologies", "/docs", "/openapi.json", "/metrics", "/v1/results"):
        r = keyed.get(path)
        assert r.status_code == 401, path
        assert r.headers["content-type"].startswith("application/problem+json")
    assert keyed.get("/v1/topologies", headers={"X-API-Key": "wrong-key-000"}).status_code == 401
    assert keyed.get("/healthz").status_code == 200
    assert keyed.get("/readyz").status_code == 200
    assert keyed.get("/v1/topologies", headers=A).status_code == 200


def test_tenants_cannot_see_match_or_delete_each_others_objects(keyed: TestClient) -> None:
    created = keyed.post("/v1/topologies", json=paper_harness().to_json_dict(), headers=A).json()
    tid = created["id"]
    result = keyed.post(f"/v1/topologies/{tid}/matches?part_id=P", json=graph_doc(), headers=A)
    assert result.status_code == 200
    rid, jid = result.json()["id"], result.json()["job_id"]

    for path in (
        f"/v1/topologies/{tid}",
        f"/v1/topologies/{tid}/uniqueness",
        f"/v1/results/{rid}",
        f"/v1/jobs/{jid}",
    ):
        assert keyed.get(path, headers=B).status_code == 404, path
        assert keyed.get(path, headers=A).status_code == 200, path
    assert keyed.get("/v1/topologies", headers=B).json()["count"] == 0
    assert keyed.get("/v1/results?part_id=P", headers=B).json()["count"] == 0
    assert (
        keyed.post(f"/v1/topologies/{tid}/matches", json=graph_doc(), headers=B).status_code == 404
    )
    assert (
        keyed.put(
            f"/v1/topologies/{tid}", json=paper_harness().to_json_dict(), headers=B
        ).status_code
        == 404
    )
    assert keyed.delete(f"/v1/topologies/{tid}?force=true", headers=B).status_code == 404
    assert keyed.get(f"/v1/topologies/{tid}", headers=A).status_code == 200


def test_request_id_is_returned(client: TestClient) -> None:
    r = client.get("/v1/topologies")
    assert len(r.headers["x-request-id"]) >= 16
    assert client.get("/healthz", headers={"X-Request-ID": "abc-123"}).headers["x-request-id"] == (
        "abc-123"
    )
    odd = client.get("/healthz", headers={"X-Request-ID": "bad id with spaces"})
    assert odd.headers["x-request-id"] != "bad id with spaces"


def test_access_logs_are_json_and_never_carry_keys(keyed: TestClient) -> None:
    stream = io.StringIO()
    handler = logging.StreamHandler(stream)
    handler.setFormatter(JsonFormatter())
    logger = logging.getLogger("loom.access")
    logger.addHandler(handler)
    try:
        keyed.get("/v1/topologies", headers={**A, "X-Request-ID": "req-1"})
        keyed.get("/v1/topologies", headers={"X-API-Key": "wrong-key-000"})
    finally:
        logger.removeHandler(handler)
    lines = [json.loads(line) for line in stream.getvalue().splitlines()]
    first = next(x for x in lines if x.get("request_id") == "req-1")
    assert first["route"] == "/v1/topologies" and first["status"] == 200
    assert first["tenant"] == "plant-a" and first["ms"] >= 0
    assert any(x["status"] == 401 for x in lines)
    assert KEY_A not in stream.getvalue() and "wrong-key-000" not in stream.getvalue()


def test_metrics(client: TestClient) -> None:
    tid = client.post("/v1/topologies", json=paper_harness().to_json_dict()).json()["id"]
    client.post(f"/v1/topologies/{tid}/matches", json=graph_doc())
    client.get("/v1/topologies/missing")
    text = client.get("/metrics").text
    assert 'loom_http_requests_total{method="POST",route="/v1/topologies",status="201"} 1.0' in text
    assert 'route="/v1/topologies/{topology_id}",status="404"' in text
    assert "loom_http_request_duration_seconds_bucket" in text
    assert "loom_match_duration_seconds_count 1.0" in text
    assert 'loom_jobs{state="completed"} 1.0' in text
    assert "loom_job_queue_length 0.0" in text
    assert "loom_perception_duration_seconds" in text


def test_api_key_formats(tmp_path: Path) -> None:
    assert parse_api_keys(None) == {}
    assert parse_api_keys(" a:12345678 , b:abcdefgh ") == {"12345678": "a", "abcdefgh": "b"}
    keyfile = tmp_path / "keys"
    keyfile.write_text("# plant keys\nplant-a:aaaaaaaa\n\nplant-b:bbbbbbbb\n")
    assert parse_api_keys(f"@{keyfile}") == {"aaaaaaaa": "plant-a", "bbbbbbbb": "plant-b"}
    for bad in ("nokey", "a:short", ":12345678", "a:12345678,b:12345678"):
        with pytest.raises(ValueError) as err:
            parse_api_keys(bad)
        assert "12345678" not in str(err.value)
    ring = KeyRing({"12345678": "a"})
    assert ring.tenant_of("12345678") == "a"
    assert ring.tenant_of("1234567") is None and ring.tenant_of(None) is None


def test_metrics_show_a_key_its_own_tenant_and_an_admin_key_the_whole_service(settings) -> None:
    admin = {"X-API-Key": "key-ops-0000"}
    keys = f"plant-a:{KEY_A},plant-b:{KEY_B},ops:key-ops-0000:admin"
    with TestClient(create_app(settings.model_copy(update={"api_keys": keys}))) as client:
        tid = client.post("/v1/topologies", json=paper_harness().to_json_dict(), headers=A)
        client.post(f"/v1/topologies/{tid.json()['id']}/matches", json=graph_doc(), headers=A)
        client.get("/v1/topologies/missing", headers=B)
        seen_by_a = client.get("/metrics", headers=A).text
        seen_by_b = client.get("/metrics", headers=B).text
        seen_by_admin = client.get("/metrics", headers=admin).text
    created = 'loom_http_requests_total{method="POST",route="/v1/topologies",status="201"} 1.0'
    missing = 'route="/v1/topologies/{topology_id}",status="404"'
    assert created in seen_by_a and missing not in seen_by_a
    assert 'loom_jobs{state="completed"} 1.0' in seen_by_a
    assert created not in seen_by_b and missing in seen_by_b
    assert 'loom_jobs{state="completed"} 0.0' in seen_by_b
    assert "loom_match_duration_seconds" not in seen_by_b  # durations are the service's
    assert created in seen_by_admin and missing in seen_by_admin
    assert 'loom_jobs{state="completed"} 1.0' in seen_by_admin
    assert "loom_match_duration_seconds_count 1.0" in seen_by_admin
    assert "tenant=" not in seen_by_admin + seen_by_a  # no tenant names in the text


def test_admin_marking_in_api_keys(tmp_path: Path) -> None:
    from service.http.middleware.tenants import ApiKey, parse_api_key_entries

    entries = parse_api_key_entries("a:12345678, ops:abcdefgh:admin")
    assert entries == {"12345678": ApiKey("a", False), "abcdefgh": ApiKey("ops", True)}
    assert parse_api_keys("ops:abcdefgh:admin") == {"abcdefgh": "ops"}
    assert parse_api_keys("a:abc:defgh") == {"abc:defgh": "a"}  # colons inside a key still work
    keyfile = tmp_path / "keys"
    keyfile.write_text("plant-a:aaaaaaaa\nops:bbbbbbbb:admin\n")
    assert parse_api_key_entries(f"@{keyfile}")["bbbbbbbb"] == ApiKey("ops", True)
    assert KeyRing(parse_api_key_entries("ops:abcdefgh:admin")).entry_of("abcdefgh") == (
        "ops",
        True,
    )
