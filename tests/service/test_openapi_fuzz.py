"""schemathesis against our own OpenAPI document: no server error, no off-spec response.

Bounded: a fixed number of generated requests per operation, on SQLite.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest
import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, settings
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    response_schema_conformance,
    status_code_conformance,
)

from graphs.examples import paper_harness
from service.http.app import create_app
from service.settings import Settings

_FOLDER = Path(tempfile.mkdtemp(prefix="loom-fuzz-"))
APP = create_app(
    Settings(
        database_url=f"sqlite:///{_FOLDER / 'loom.db'}",
        data_dir=_FOLDER,
        workers=1,
        max_upload_mb=1,
    )
)
SCHEMA = schemathesis.openapi.from_asgi("/openapi.json", APP)
CHECKS = [
    schemathesis.checks.not_a_server_error,
    status_code_conformance,
    content_type_conformance,
    response_schema_conformance,
]


@pytest.fixture(scope="module", autouse=True)
def running_app():
    with TestClient(APP) as client:  # runs the lifespan: migrations, workers
        client.post("/v1/topologies", json=paper_harness().to_json_dict())
        yield


@SCHEMA.parametrize()
@settings(max_examples=30, deadline=None, suppress_health_check=list(HealthCheck))
def test_no_server_error_and_no_off_spec_response(case) -> None:
    case.call_and_validate(checks=CHECKS)
