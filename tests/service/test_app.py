"""The service as it stands: alive, documented, errors as problem+json."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from service.http.app import create_app
from service.settings import Settings


@pytest.fixture()
def client(tmp_path) -> TestClient:
    return TestClient(create_app(Settings(database_url=f"sqlite:///{tmp_path}/loom.db")))


def test_healthz(client: TestClient) -> None:
    r = client.get("/healthz")
    assert r.status_code == 200
    assert r.json()["status"] == "ok"


def test_docs_and_openapi(client: TestClient) -> None:
    assert client.get("/docs").status_code == 200
    spec = client.get("/openapi.json").json()
    assert spec["info"]["title"] == "Loom" and "/healthz" in spec["paths"]


def test_unknown_route_is_problem_json(client: TestClient) -> None:
    r = client.get("/v1/nothing-here")
    assert r.status_code == 404
    assert r.headers["content-type"].startswith("application/problem+json")
    assert r.json()["status"] == 404


def test_settings_normalise_postgres_urls() -> None:
    s = Settings(database_url="postgresql://loom@localhost/loom")
    assert s.database_url == "postgresql+psycopg://loom@localhost/loom"


def test_docs_pages_load_their_assets_from_the_service(client: TestClient) -> None:
    for page, asset in (("/docs", "swagger-ui-bundle.js"), ("/redoc", "redoc.standalone.js")):
        html = client.get(page)
        assert html.status_code == 200 and "text/html" in html.headers["content-type"]
        assert "cdn." not in html.text and "fonts.googleapis" not in html.text  # air-gapped
        src = f"/docs-assets/{asset}"
        assert src in html.text
        script = client.get(src)
        assert script.status_code == 200 and len(script.content) > 100_000
