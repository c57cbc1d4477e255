"""Uploads and large designs' uniqueness run in the sandbox's child (service.jobs.kinds.designs)."""

from __future__ import annotations

import json

import pytest
from fastapi.testclient import TestClient

import service.http.api.topologies as topologies_api
from graphs.examples import paper_harness
from service.jobs.kinds.designs import import_design, uniqueness_json
from service.store.db import EncodedJSON


def _store(client: TestClient, name: str) -> str:
    r = client.post("/v1/topologies", json={**paper_harness().to_json_dict(), "name": name})
    assert r.status_code == 201, r.text
    return r.json()["id"]


@pytest.mark.parametrize("query", ["", "?length_tol=0.01", "?length_tol=0.13&diameter_tol=0.001"])
def test_a_large_designs_uniqueness_from_the_child_equals_the_in_process_one(
    client: TestClient, monkeypatch: pytest.MonkeyPatch, query: str
) -> None:
    small = client.get(f"/v1/topologies/{_store(client, 'small')}/uniqueness{query}")
    monkeypatch.setattr(topologies_api, "CHILD_SEGMENTS", 1)  # every design is "large" now
    large = client.get(f"/v1/topologies/{_store(client, 'large')}/uniqueness{query}")
    assert small.status_code == large.status_code == 200
    assert large.json() == small.json()


def test_an_import_in_the_child_gives_the_stored_text_ready_to_keep() -> None:
    content = json.dumps(paper_harness().to_json_dict()).encode()
    fields = import_design(content, None, None, 10**6)
    assert isinstance(fields["document"], EncodedJSON)
    assert json.loads(fields["document"]) == paper_harness().to_json_dict()
    assert fields["summary"]["segments"] == 9 and fields["source_format"] == "json"
    again = uniqueness_json(("x", 1), fields["document"], [], "json", topologies_api.Tolerances())
    assert json.loads(again)["automorphisms"] == "8"


def test_a_malformed_upload_is_refused_from_the_child_naming_the_field(client: TestClient) -> None:
    r = client.post(
        "/v1/topologies", content=b"<kbl:KBL_container", headers={"content-type": "application/xml"}
    )
    assert r.status_code in (400, 422) and r.headers["content-type"] == "application/problem+json"
    assert r.json()["field"]
    assert "/tmp" not in r.text and "Traceback" not in r.text
