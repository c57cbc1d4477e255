"""Designs looked up by name and part number; uploads of stored content are idempotent."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from fastapi.testclient import TestClient

from graphs.examples import paper_harness
from service.store.db import Base, make_engine
from service.store.migrate import upgrade
from tests.graphs.test_formats import _kbl, _segment

PAPER = paper_harness().to_json_dict()


def _post(client: TestClient, doc: dict, status: int = 201) -> dict:
    r = client.post("/v1/topologies", json=doc)
    assert r.status_code == status, r.text
    return r.json()


def _kbl_design(part_number: str, description: str = "Door") -> bytes:
    harness = f"<Part_number>{part_number}</Part_number><Description>{description}</Description>"
    return _kbl(_segment("S1", "Node_1", "Node_2"), harness=harness)


def _listed(client: TestClient, query: str) -> tuple[int, list[str]]:
    r = client.get(f"/v1/topologies?{query}")
    assert r.status_code == 200, r.text
    return r.json()["count"], [item["id"] for item in r.json()["items"]]


def test_the_same_content_under_the_same_name_answers_the_stored_design(
    client: TestClient,
) -> None:
    first = _post(client, PAPER)
    again = _post(client, PAPER, status=200)
    assert again["id"] == first["id"] and again["version"] == first["version"] == 1
    # key order and spelling do not matter: the stored document is compared
    shuffled = json.loads(json.dumps(dict(reversed(list(PAPER.items())))))
    assert _post(client, shuffled, status=200)["id"] == first["id"]
    assert client.get("/v1/topologies").json()["count"] == 1


def test_different_content_or_name_makes_a_new_design(client: TestClient) -> None:
    first = _post(client, PAPER)["id"]
    longer = {
        **PAPER,
        "segments": [{**PAPER["segments"][0], "length": 9.0}, *PAPER["segments"][1:]],
    }
    other_content = _post(client, longer)["id"]
    other_name = _post(client, {**PAPER, "name": "paper-copy"})["id"]
    assert len({first, other_content, other_name}) == 3
    assert client.get("/v1/topologies").json()["count"] == 3


def test_a_deleted_design_is_not_answered_again(client: TestClient) -> None:
    first = _post(client, PAPER)["id"]
    assert client.delete(f"/v1/topologies/{first}").status_code == 204
    assert _post(client, PAPER)["id"] != first


def test_put_of_the_latest_content_answers_the_latest_version(client: TestClient) -> None:
    tid = _post(client, PAPER)["id"]
    same = client.put(f"/v1/topologies/{tid}", json=PAPER)
    assert same.status_code == 200 and same.json()["version"] == 1
    renamed = {**PAPER, "name": "paper-v2"}
    v2 = client.put(f"/v1/topologies/{tid}", json=renamed)
    assert v2.status_code == 201 and v2.json()["version"] == 2
    again = client.put(f"/v1/topologies/{tid}", json=renamed)
    assert again.status_code == 200 and again.json()["version"] == 2
    # an older version's content is a change back: a new version
    back = client.put(f"/v1/topologies/{tid}", json=PAPER)
    assert back.status_code == 201 and back.json()["version"] == 3
    assert client.get(f"/v1/topologies/{tid}").json()["latest_version"] == 3


def test_kbl_uploads_carry_the_harness_part_number(client: TestClient) -> None:
    r = client.post(
        "/v1/topologies",
        content=_kbl_design("8K0-971-111"),
        headers={"content-type": "application/xml"},
    )
    assert r.status_code == 201, r.text
    assert r.json()["summary"]["part_number"] == "8K0-971-111"
    stored = client.get(f"/v1/topologies/{r.json()['id']}").json()
    assert stored["topology"]["part_number"] == "8K0-971-111"
    item = client.get("/v1/topologies").json()["items"][0]
    assert item["part_number"] == "8K0-971-111" and item["name"] == "8K0-971-111 Door"


def test_lookup_by_name_and_part_number(client: TestClient) -> None:
    door = _post(client, {**PAPER, "name": "door", "part_number": "P-1"})["id"]
    door_b = _post(client, {**PAPER, "name": "door", "part_number": "P-2"})["id"]
    roof = _post(client, {**PAPER, "name": "roof", "part_number": "P-1"})["id"]
    plain = _post(client, PAPER)["id"]
    assert _listed(client, "name=door") == (2, [door, door_b])
    assert _listed(client, "part_number=P-1") == (2, [door, roof])
    assert _listed(client, "name=door&part_number=P-1") == (1, [door])
    assert _listed(client, "name=door&limit=1&offset=1") == (2, [door_b])
    assert _listed(client, "name=Door") == (0, [])  # exact match
    assert _listed(client, "part_number=P") == (0, [])
    assert _listed(client, "")[0] == 4 and plain in _listed(client, "")[1]


def test_lookup_follows_the_latest_version(client: TestClient) -> None:
    tid = _post(client, {**PAPER, "name": "door", "part_number": "P-1"})["id"]
    r = client.put(f"/v1/topologies/{tid}", json={**PAPER, "name": "door", "part_number": "P-9"})
    assert r.status_code == 201
    assert _listed(client, "part_number=P-1") == (0, [])
    assert _listed(client, "part_number=P-9") == (1, [tid])


def test_lookup_and_idempotency_are_per_tenant(settings) -> None:
    from service.http.app import create_app

    a, b = {"X-API-Key": "key-of-plant-a-0001"}, {"X-API-Key": "key-of-plant-b-0002"}
    keyed = settings.model_copy(
        update={"api_keys": f"plant-a:{a['X-API-Key']},plant-b:{b['X-API-Key']}"}
    )
    with TestClient(create_app(keyed)) as c:
        mine = c.post("/v1/topologies", json=PAPER, headers=a)
        theirs = c.post("/v1/topologies", json=PAPER, headers=b)
        assert mine.status_code == theirs.status_code == 201  # not the other tenant's design
        assert mine.json()["id"] != theirs.json()["id"]
        found = c.get(f"/v1/topologies?name={PAPER['name']}", headers=b)
        assert [i["id"] for i in found.json()["items"]] == [theirs.json()["id"]]


@pytest.mark.parametrize("query", ["name=", "part_number=" + "x" * 257])
def test_bad_lookups_are_422_naming_the_parameter(client: TestClient, query: str) -> None:
    r = client.get(f"/v1/topologies?{query}")
    assert r.status_code == 422 and r.headers["content-type"] == "application/problem+json"
    assert r.json()["errors"][0]["pointer"] == query.split("=")[0]


def test_the_migrated_schema_matches_the_tables(tmp_path: Path) -> None:
    engine = make_engine(f"sqlite:///{tmp_path / 'loom.db'}")
    upgrade(engine)
    with engine.connect() as connection:
        diff = compare_metadata(MigrationContext.configure(connection), Base.metadata)
    engine.dispose()
    assert diff == []
