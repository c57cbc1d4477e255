"""The published OpenAPI document tells the truth: it validates, its references resolve, its
create operations link to what they create, and 405s name the methods a path takes; a 500
names its request id and nothing of the server's insides."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
from fastapi.testclient import TestClient
from openapi_spec_validator import validate

from graphs.examples import paper_harness
from service.http.app import create_app
from service.http.openapi import LINKS


def _refs(node: Any) -> Iterator[str]:
    if isinstance(node, dict):
        for key, value in node.items():
            if key == "$ref":
                yield value
            else:
                yield from _refs(value)
    elif isinstance(node, list):
        for item in node:
            yield from _refs(item)


def _resolve(spec: dict[str, Any], ref: str) -> Any:
    assert ref.startswith("#/"), ref
    node: Any = spec
    for part in ref[2:].split("/"):
        node = node[part.replace("~1", "/").replace("~0", "~")]
    return node


@pytest.fixture()
def spec(client: TestClient) -> dict[str, Any]:
    return client.get("/openapi.json").json()


def test_the_document_validates_and_every_reference_resolves(spec: dict[str, Any]) -> None:
    validate(spec)
    refs = set(_refs(spec))
    assert "#/components/schemas/TopologyNode" in refs
    assert "#/components/schemas/ObservedNode" in refs
    for ref in refs:
        assert isinstance(_resolve(spec, ref), dict), ref
    assert "$defs" not in str(spec)


def test_create_operations_link_to_the_operations_on_what_they_create(
    spec: dict[str, Any],
) -> None:
    ids = {o["operationId"] for p in spec["paths"].values() for o in p.values()}
    created = spec["paths"]["/v1/topologies"]["post"]["responses"]["201"]["links"]
    assert created["GetTopology"]["parameters"] == {"topology_id": "$response.body#/id"}
    assert {"GetUniqueness", "CreateMatch", "PutTopology"} <= set(created)
    matched = spec["paths"]["/v1/topologies/{topology_id}/matches"]["post"]["responses"]
    assert matched["200"]["links"]["GetResult"]["parameters"] == {"result_id": "$response.body#/id"}
    assert matched["202"]["links"]["GetJob"]["parameters"] == {"job_id": "$response.body#/job_id"}
    for (method, path, status), _ in LINKS.items():
        for link in spec["paths"][path][method]["responses"][status]["links"].values():
            assert link["operationId"] in ids


def test_a_followed_link_reaches_the_created_design(client: TestClient, spec) -> None:
    created = client.post("/v1/topologies", json=paper_harness().to_json_dict())
    link = spec["paths"]["/v1/topologies"]["post"]["responses"]["201"]["links"]["GetUniqueness"]
    pointer = link["parameters"]["topology_id"].removeprefix("$response.body#")
    topology_id = _resolve(created.json(), "#" + pointer)
    assert client.get(f"/v1/topologies/{topology_id}/uniqueness").status_code == 200


@pytest.mark.parametrize(
    ("method", "path", "allowed"),
    [
        ("PATCH", "/v1/topologies", "GET, POST"),
        ("POST", "/v1/topologies/some-id", "DELETE, GET, PUT"),
        ("PUT", "/v1/stations", "GET, POST"),
        ("DELETE", "/v1/results/some-id", "GET"),
        ("POST", "/healthz", "GET"),
    ],
)
def test_405_names_every_method_of_the_path(
    client: TestClient, method: str, path: str, allowed: str
) -> None:
    answer = client.request(method, path)
    assert answer.status_code == 405
    assert answer.headers["allow"] == allowed
    assert answer.headers["content-type"].startswith("application/problem+json")


def test_a_500_names_the_request_id_and_nothing_of_the_cause(settings) -> None:
    app = create_app(settings)
    secret = "/tmp/loom-secret-folder/job-1234/mesh.ply"

    @app.get("/boom")
    def boom() -> None:
        raise RuntimeError(f"cannot open {secret}")

    with TestClient(app, raise_server_exceptions=False) as client:
        answer = client.get("/boom", headers={"X-Request-ID": "req-500"})
        fresh = client.get("/boom")
    assert answer.status_code == 500
    body = answer.json()
    assert body["request_id"] == "req-500" and answer.headers["x-request-id"] == "req-500"
    assert secret not in answer.text and "Traceback" not in answer.text
    assert "RuntimeError" not in answer.text
    assert fresh.json()["request_id"] == fresh.headers["x-request-id"] != "req-500"


def test_request_schemas_say_what_the_server_takes(client: TestClient, spec) -> None:
    """Refusals a schema can state are in it; what it states the server accepts."""
    design = spec["paths"]["/v1/topologies"]["post"]["requestBody"]["content"]
    assert design["application/json"]["schema"]["properties"]["segments"]["minItems"] == 1
    form = spec["paths"]["/v1/stations"]["post"]["requestBody"]["content"]["multipart/form-data"]
    calibration = form["schema"]["properties"]["calibration"]
    assert calibration["type"] == "object" and "width" in calibration["required"]
    scene = spec["paths"]["/v1/scenes"]["post"]["requestBody"]["content"]["multipart/form-data"]
    assert scene["schema"]["properties"]["image"]["minItems"] == 1
    images = spec["paths"]["/v1/instances"]["post"]["requestBody"]["content"]
    assert "image/png" in images["multipart/form-data"]["encoding"]["image"]["contentType"]
    # JSON Schema's integers include 480.0; the server takes it, and still refuses "480"
    cal = {"width": 640, "height": 480.0, "fx": 600.0, "fy": 600.0, "cx": 320.0, "cy": 240.0}
    body = {"name": "bench", "calibration": cal, "mask_source": "color"}
    assert client.post("/v1/stations", json=body).status_code == 201
    refused = client.post("/v1/stations", json={**body, "calibration": {**cal, "height": "480"}})
    assert refused.status_code == 422 and refused.json()["field"] == "height"
