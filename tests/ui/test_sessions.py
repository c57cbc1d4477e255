"""The viewer's keys without a browser: the key page, the ``?key=`` exchange, the key form,
tenancy, and an access log that never holds a key (service.http.middleware)."""

from __future__ import annotations

import logging
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from graphs.examples import paper_harness
from service.http.app import create_app
from service.http.middleware.tenants import HOP_COOKIE, SESSION_COOKIE, session_token
from service.settings import Settings

KEY_A, KEY_B = "sess-key-a-000001", "sess-key-b-000002"
A = {"X-API-Key": KEY_A}


def _settings(tmp_path: Path, keys: str | None) -> Settings:
    return Settings(
        database_url=f"sqlite:///{tmp_path / 'loom.db'}",
        data_dir=tmp_path / "data",
        workers=1,
        api_keys=keys,
    )


@pytest.fixture()
def keyed(tmp_path: Path) -> Iterator[TestClient]:
    app = create_app(_settings(tmp_path, f"plant-a:{KEY_A},plant-b:{KEY_B}"))
    with TestClient(app) as client:
        yield client


@pytest.fixture()
def records() -> Iterator[list[logging.LogRecord]]:
    """The access log's records while the test runs."""
    caught: list[logging.LogRecord] = []

    class Keep(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            caught.append(record)

    handler = Keep()
    logger = logging.getLogger("loom.access")
    logger.addHandler(handler)
    try:
        yield caught
    finally:
        logger.removeHandler(handler)


def _design(client: TestClient, headers: dict[str, str] = A) -> str:
    r = client.post("/v1/topologies", json=paper_harness().to_json_dict(), headers=headers)
    assert r.status_code == 201, r.text
    return r.json()["id"]


def test_a_page_without_a_key_is_an_html_form_and_the_api_stays_json(keyed) -> None:
    page = keyed.get("/ui/")
    assert page.status_code == 401 and page.headers["content-type"].startswith("text/html")
    assert '<form method="post" action="/ui/session"' in page.text and 'name="key"' in page.text
    api = keyed.get("/v1/topologies")
    assert api.status_code == 401
    assert api.headers["content-type"] == "application/problem+json"
    assert keyed.get("/ui/static/ui.css").status_code == 200  # no data in the stylesheet


def test_a_key_in_the_link_becomes_a_cookie_and_a_redirect_without_it(keyed, records) -> None:
    tid = _design(keyed)
    r = keyed.get(f"/ui/designs/{tid}?length_tol=0.2&key={KEY_A}", follow_redirects=False)
    assert r.status_code == 303
    assert r.headers["location"] == f"/ui/designs/{tid}?length_tol=0.2"
    cookies = r.headers.get_list("set-cookie")
    session = next(c for c in cookies if c.startswith(f"{SESSION_COOKIE}="))
    assert session.startswith(f"{SESSION_COOKIE}={session_token(KEY_A)};")
    assert "HttpOnly" in session and "SameSite=Strict" in session and "Path=/ui" in session
    assert all(KEY_A not in c for c in cookies)
    page = keyed.get(r.headers["location"])
    assert page.status_code == 200 and page.text.count("data-segment=") == 9
    # the log: the exchange is there, the key is not, in any field
    exchange = [x for x in records if x.status == 303]
    assert exchange and exchange[0].query == "length_tol=0.2&key=%5Bscrubbed%5D"
    assert exchange[0].route == "/ui/designs/{topology_id}"
    assert all(KEY_A not in str(vars(x)) for x in records)


def test_a_wrong_key_in_the_link_asks_again(keyed, records) -> None:
    r = keyed.get("/ui/?key=not-a-key-at-all", follow_redirects=False)
    assert r.status_code == 401 and "that key is not valid" in r.text
    assert "not-a-key-at-all" not in r.text
    assert SESSION_COOKIE not in r.headers.get("set-cookie", "")
    assert all("not-a-key-at-all" not in str(vars(x)) for x in records)


def test_the_key_form_signs_in_and_only_returns_to_the_viewer(keyed) -> None:
    tid = _design(keyed)
    bad = keyed.post("/ui/session", data={"key": "wrong-key-0000", "next": "/ui/"})
    assert bad.status_code == 401 and "not valid" in bad.text
    ok = keyed.post(
        "/ui/session", data={"key": KEY_A, "next": f"/ui/designs/{tid}"}, follow_redirects=False
    )
    assert ok.status_code == 303 and ok.headers["location"] == f"/ui/designs/{tid}"
    assert keyed.get(f"/ui/designs/{tid}").status_code == 200
    for elsewhere in ("https://example.com/", "//example.com/ui/", "/v1/topologies"):
        r = keyed.post(
            "/ui/session", data={"key": KEY_A, "next": elsewhere}, follow_redirects=False
        )
        assert r.headers["location"] == "/ui/"


def test_a_tenant_sees_only_its_own_designs_and_results(keyed) -> None:
    other = _design(keyed, {"X-API-Key": KEY_B})
    keyed.get(f"/ui/?key={KEY_A}")
    assert keyed.get(f"/ui/designs/{other}").status_code == 404
    assert keyed.get("/ui/results/no-such-result").status_code == 404
    assert keyed.get("/ui/results/no-such-result/overlay.png").status_code == 404
    assert "paper-fig2" not in keyed.get("/ui/").text


def test_a_cross_site_link_reloads_once_to_send_the_strict_cookie(keyed) -> None:
    keyed.cookies.set(HOP_COOKIE, "1", path="/ui")
    r = keyed.get("/ui/")
    assert r.status_code == 200 and 'http-equiv="refresh"' in r.text
    assert f"{HOP_COOKIE}=;" in r.headers["set-cookie"] and "Max-Age=0" in r.headers["set-cookie"]
    keyed.cookies.clear()
    assert keyed.get("/ui/").status_code == 401  # no marker: the key page, no reload loop


def test_routes_outside_the_api_are_logged_by_their_path(keyed, records) -> None:
    keyed.get("/openapi.json", headers=A)
    keyed.get("/docs", headers=A)
    keyed.get("/docs-assets/swagger-ui.css", headers=A)
    keyed.get("/no/such/path", headers=A)
    routes = [x.route for x in records]
    assert routes == ["/openapi.json", "/docs", "/docs-assets/{path}", "unmatched"]


def test_without_keys_the_viewer_is_open(tmp_path: Path) -> None:
    with TestClient(create_app(_settings(tmp_path, None))) as client:
        tid = _design(client, {})
        assert client.get("/ui/").status_code == 200
        page = client.get(f"/ui/designs/{tid}?length_tol=0.001")
        assert page.status_code == 200 and "ambiguous" not in page.text.split("<svg", 1)[1]
        bad = client.get(f"/ui/designs/{tid}?length_tol=-1")
        assert bad.status_code == 422 and "length_tol" in bad.text
