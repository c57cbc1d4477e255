"""The viewer in a real browser: what a person sees on each page of a live, keyed service.

Each test opens a fresh headless Chromium on the service of :mod:`tests.ui.conftest` and saves
a screenshot of what it looked at under its pytest temp folder (``*.png``).
"""

from __future__ import annotations

import http.server
import threading
from collections.abc import Iterator
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

import pytest
import requests
from selenium.webdriver.common.by import By
from selenium.webdriver.support.ui import WebDriverWait

from graphs.examples import paper_harness
from graphs.topology import build_topology
from graphs.uniqueness import Tolerances, uniqueness
from service.http.middleware.tenants import SESSION_COOKIE
from service.http.ui.match_view import exchanges
from tests.ui.conftest import KEY_A, Live

PAPER = build_topology(paper_harness())


def _signed_in(driver, live: Live, path: str) -> None:
    """Open ``path`` the way an MES link does: carrying plant-a's key once."""
    driver.get(f"{live.url}{path}{'&' if '?' in path else '?'}key={KEY_A}")


_PAGE = "return [performance.timeOrigin, document.readyState]"


def _follow(driver, by: str, value: str) -> None:
    """Click what navigates and wait until the next page has loaded: reading right after the
    click could otherwise find the old page's elements, gone stale a moment later. Each page
    has its own ``performance.timeOrigin``; asking for it holds no element of the old page
    (Chromium's staleness check itself failed once, "node does not belong to the document",
    when it asked an element that was being detached)."""
    left = driver.execute_script(_PAGE)[0]
    driver.find_element(by, value).click()
    WebDriverWait(driver, 30).until(
        lambda d: (page := d.execute_script(_PAGE))[0] != left and page[1] == "complete"
    )


def _shot(driver, tmp_path: Path, name: str) -> Path:
    path = tmp_path / f"{name}.png"
    assert driver.save_screenshot(str(path))
    return path


def _expected_ambiguous(tol: float | None) -> set[str]:
    """What the drawing must mark: ambiguous groups at ``tol``, or (no tolerance) the orbits
    topology alone leaves with more than one segment."""
    if tol is None:
        return {s for o in uniqueness(PAPER).orbits if len(o) > 1 for s in o}
    u = uniqueness(PAPER, tolerances=Tolerances(length_abs=tol))
    return {s for g in u.ambiguous or () for s in g}


def test_a_visit_without_a_key_is_asked_for_one(browser, live: Live, tmp_path: Path) -> None:
    browser.get(f"{live.url}/ui/")
    _shot(browser, tmp_path, "key-page")
    assert browser.find_element(By.TAG_NAME, "h1").text == "API key needed"
    assert not browser.find_elements(By.CSS_SELECTOR, "table.designs")
    browser.find_element(By.NAME, "key").send_keys(KEY_A)
    _follow(browser, By.CSS_SELECTOR, "form.key-form button")
    assert browser.find_element(By.TAG_NAME, "h1").text == "Designs"
    assert urlsplit(browser.current_url).path == "/ui/"
    cookie = browser.get_cookie(SESSION_COOKIE)
    assert cookie["httpOnly"] and cookie["sameSite"] == "Strict"
    assert KEY_A not in cookie["value"]
    names = [a.text for a in browser.find_elements(By.CSS_SELECTOR, "table.designs td a")]
    assert names == ["paper-fig2"]  # plant-a's only: plant-b's copy is not listed


def test_a_link_carrying_the_key_leaves_a_cookie_and_a_url_without_it(browser, live: Live) -> None:
    answer = requests.get(
        f"{live.url}/ui/designs/{live.design}?length_tol=0.2&key={KEY_A}",
        allow_redirects=False,
        timeout=30,
    )
    assert answer.status_code == 303
    assert answer.headers["location"] == f"/ui/designs/{live.design}?length_tol=0.2"
    assert KEY_A not in answer.headers["set-cookie"]
    _signed_in(browser, live, f"/ui/designs/{live.design}?length_tol=0.2")
    query = parse_qs(urlsplit(browser.current_url).query)
    assert query == {"length_tol": ["0.2"]}
    assert browser.find_elements(By.CSS_SELECTOR, "svg.tree [data-segment]")
    log = live.log.read_text()
    assert KEY_A not in log and "key=%5Bscrubbed%5D" in log


@pytest.fixture()
def other_site(live: Live) -> Iterator[str]:
    """An MES page on another site (``localhost`` is not ``127.0.0.1``) linking to the viewer
    with the key in the link."""
    link = f"{live.url}/ui/designs/{live.design}?key={KEY_A}".encode()

    class Page(http.server.BaseHTTPRequestHandler):
        def do_GET(self) -> None:
            body = b'<!DOCTYPE html><a id="open" href="' + link + b'">open in Loom</a>'
            self.send_response(200)
            self.send_header("content-type", "text/html")
            self.send_header("content-length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *args: object) -> None:
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Page)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://localhost:{server.server_address[1]}/"
    finally:
        server.shutdown()
        server.server_close()


def test_a_link_from_another_site_opens_the_page(browser, live: Live, other_site: str) -> None:
    browser.get(other_site)
    _follow(browser, By.ID, "open")
    segments = browser.find_elements(By.CSS_SELECTOR, "svg.tree [data-segment]")
    assert len(segments) == len(PAPER.segments)  # not the key page: the Strict cookie came
    assert "key=" not in browser.current_url


@pytest.mark.parametrize("tol", [None, 0.0, 0.001, 0.2])
def test_the_design_tree_marks_the_segments_ambiguous_at_the_tolerance(
    browser, live: Live, tmp_path: Path, tol: float | None
) -> None:
    query = "" if tol is None else f"?length_tol={tol}"
    _signed_in(browser, live, f"/ui/designs/{live.design}{query}")
    _shot(browser, tmp_path, f"design-{tol}")
    drawn = browser.find_elements(By.CSS_SELECTOR, "svg.tree [data-segment]")
    assert sorted(e.get_attribute("data-segment") for e in drawn) == sorted(
        s.id for s in PAPER.segments
    )
    marked = browser.find_elements(By.CSS_SELECTOR, "svg.tree [data-segment].ambiguous")
    expected = _expected_ambiguous(tol)
    assert {e.get_attribute("data-segment") for e in marked} == expected
    listed = browser.find_elements(By.CSS_SELECTOR, "ol.groups li")
    assert len(listed) == len(_groups(tol))
    for li, group in zip(listed, _groups(tol), strict=True):
        assert all(f"{s} (" in li.text for s in group)  # each segment, with its length
    for element in marked:  # coloured: not the grey of the segments told apart
        colour = element.find_element(By.TAG_NAME, "line").get_attribute("stroke")
        assert colour != "#9aa0a6"


def _groups(tol: float | None) -> list[tuple[str, ...]]:
    if tol is None:
        return [o for o in uniqueness(PAPER).orbits if len(o) > 1]
    return list(uniqueness(PAPER, tolerances=Tolerances(length_abs=tol)).ambiguous or ())


def test_the_design_list_shows_zeta_at_the_typed_tolerance(browser, live: Live) -> None:
    _signed_in(browser, live, "/ui/")
    field = browser.find_element(By.NAME, "length_tol")
    field.send_keys("0.2")
    field.submit()
    # submit() returns before the browser has loaded the new page: wait for it, not a race
    WebDriverWait(browser, 30).until(lambda b: "length_tol=" in b.current_url)
    assert parse_qs(urlsplit(browser.current_url).query) == {"length_tol": ["0.2"]}
    cells = [td.text for td in browser.find_elements(By.CSS_SELECTOR, "table.designs td")]
    u = uniqueness(PAPER, tolerances=Tolerances(length_abs=0.2))
    assert cells[0] == "paper-fig2" and cells[3] == "9"
    assert cells[4] == f"{u.zeta:.3f}" and cells[5] == f"{u.zeta_feature:.3f}"


def test_a_match_page_shows_assignment_certainty_and_exchanges(browser, live: Live) -> None:
    content = requests.get(
        f"{live.url}/v1/results/{live.match}", headers={"X-API-Key": KEY_A}, timeout=30
    ).json()["content"]
    _signed_in(browser, live, f"/ui/results/{live.match}")
    rows = browser.find_elements(By.CSS_SELECTOR, "table.assign tbody tr")
    assert len(rows) == len(content["assignment"])
    shown = {r.find_elements(By.TAG_NAME, "td")[0].text: r.text for r in rows}
    for item in content["assignment"]:
        assert item["observed"] in shown[item["segment"]]
    first = exchanges(content["assignment"], content["alternatives"][0]["assignment"])
    doubtful = browser.find_elements(By.CSS_SELECTOR, "table.assign .doubtful")
    assert {e.text for e in doubtful} == {s for s, _, _ in first}
    alternatives = browser.find_elements(By.CSS_SELECTOR, "table.alternatives tbody tr")
    assert len(alternatives) == len(content["alternatives"])
    assert all(f"{s}:" in alternatives[0].text for s, _, _ in first)


def test_the_overlay_image_loads(browser, live: Live, tmp_path: Path) -> None:
    _signed_in(browser, live, f"/ui/results/{live.sample}")
    image = browser.find_element(By.ID, "overlay")
    browser.execute_script("arguments[0].scrollIntoView()", image)
    _shot(browser, tmp_path, "sample-result")
    width = browser.execute_script(
        "return arguments[0].complete && arguments[0].naturalWidth", image
    )
    assert width and width > 0
    assert browser.find_elements(By.CSS_SELECTOR, "table.assign tbody tr")


def test_a_scene_page_draws_the_routes_and_the_deviation(
    browser, live: Live, tmp_path: Path
) -> None:
    assert live.scene is not None, "the scene job of the fixture did not complete"
    _signed_in(browser, live, f"/ui/results/{live.scene}")
    designed = browser.find_elements(By.CSS_SELECTOR, "#scene3d polyline.designed")
    estimated = browser.find_elements(By.CSS_SELECTOR, "#scene3d polyline.estimated")
    assert len(designed) == 2 and len(estimated) == 2  # cables A and B, both identified
    before = designed[0].get_attribute("points")
    browser.find_element(By.CSS_SELECTOR, '[data-turn="15,0"]').click()
    after = browser.find_element(By.CSS_SELECTOR, "#scene3d polyline.designed")
    assert after.get_attribute("points") != before  # it turned
    charts = browser.find_elements(By.CSS_SELECTOR, "svg.deviation polyline.profile")
    assert len(charts) == 2
    browser.execute_script("document.getElementById('scene3d').scrollIntoView()")
    _shot(browser, tmp_path, "scene-result")


def test_another_tenants_design_and_results_are_not_found(browser, live: Live) -> None:
    _signed_in(browser, live, f"/ui/designs/{live.other_design}")
    assert browser.find_element(By.TAG_NAME, "h1").text == "Not found"
    assert not browser.find_elements(By.CSS_SELECTOR, "[data-segment]")
