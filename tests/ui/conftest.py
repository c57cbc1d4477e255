"""A live Loom service with keys on and data in it, and a headless Chromium to look at it.

The browser is Debian's (``/usr/bin/chromium`` and ``/usr/bin/chromedriver``, which ``.ci/run``
installs), driven by Selenium with both paths given so Selenium Manager never downloads one.
Without them the browser tests skip saying so, unless ``LOOM_REQUIRE_BROWSER`` is set (CI):
then they fail.
"""

from __future__ import annotations

import json
import os
import random
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
import requests

from graphs.examples import observe, paper_harness
from graphs.topology import build_topology
from perception.stereo.sample import write_sample
from perception.synthetic import SynthKnobs, synthesize

REPO = Path(__file__).resolve().parents[2]
CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")
KEY_A, KEY_B = "ui-key-plant-a-0001", "ui-key-plant-b-0002"
KNOBS = SynthKnobs(width=608, height=512, fx=700.0)  # a quick sample, the default view


@dataclass(frozen=True)
class Live:
    """The running service and what was put in it (ids by name)."""

    url: str
    log: Path
    design: str  # the paper harness, plant-a's
    other_design: str  # the paper harness, plant-b's
    match: str  # a graph match result
    sample: str  # a stereo sample match result, with an overlay
    scene: str | None  # a scene result (None where the scene pipeline failed)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_ready(url: str, process: subprocess.Popen, log: Path) -> None:
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise RuntimeError(f"the service exited: {log.read_text()[-2000:]}")
        try:
            if requests.get(f"{url}/readyz", timeout=5).status_code == 200:
                return
        except requests.ConnectionError:
            time.sleep(0.2)
    raise RuntimeError(f"the service did not start: {log.read_text()[-2000:]}")


def _post(url: str, key: str, **kwargs) -> dict:
    r = requests.post(url, headers={"X-API-Key": key}, timeout=120, **kwargs)
    assert r.status_code in (200, 201, 202), r.text
    return r.json()


def _graph_doc() -> dict:
    g = observe(build_topology(paper_harness()), rng=random.Random(1), noise=0.05).graph
    return {
        "units": "m",
        "nodes": [{"id": n} for n in g.nodes],
        "segments": [{"id": e.id, "from": e.a, "to": e.b, "length": e.length} for e in g.segments],
    }


def _sample_files(folder: Path) -> dict[str, tuple[str, bytes, str]]:
    write_sample(folder, synthesize(build_topology(paper_harness()), seed=3, knobs=KNOBS))
    ext = {"image": "png", "background": "png", "disparity": "tiff", "calibration": "json"}
    return {
        n: (f"{n}.{e}", (folder / f"{n}.{e}").read_bytes(), "application/octet-stream")
        for n, e in ext.items()
    }


def _scene(url: str) -> str | None:
    """A two-view scene of the test Y harness on a wall (tests.service.test_scenes_api)."""
    from tests.service.test_scenes_api import OBJ_WALL, _routes_json, _views

    files = [*_views(), ("mesh", ("wall.obj", OBJ_WALL.encode(), "text/plain"))]
    job = _post(
        f"{url}/v1/scenes?principal_point=file",
        KEY_A,
        files=files,
        data={"routes": _routes_json(), "part_id": "cabin-7"},
    )
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline:
        state = requests.get(
            f"{url}{job['location']}", headers={"X-API-Key": KEY_A}, timeout=30
        ).json()
        if state["state"] == "completed":
            return state["result_id"]
        if state["state"] != "processing":
            return None
        time.sleep(0.3)
    return None


@pytest.fixture(scope="session")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Live]:
    """``loom serve`` on a free port (SQLite in a temp folder, two tenants' keys), with a
    design, a graph match, a sample match with its overlay and a scene in it."""
    folder = tmp_path_factory.mktemp("live")
    port = _free_port()
    url = f"http://127.0.0.1:{port}"
    env = {
        **os.environ,
        "LOOM_DATABASE_URL": f"sqlite:///{folder / 'loom.db'}",
        "LOOM_DATA_DIR": str(folder / "data"),
        "LOOM_API_KEYS": f"plant-a:{KEY_A},plant-b:{KEY_B}",
        "LOOM_MAX_UPLOAD_MB": "16",
        "LOOM_WORKERS": "1",
    }
    log = folder / "service.log"
    process = subprocess.Popen(
        [sys.executable, "-m", "service.cli", "serve", "--port", str(port)],
        cwd=REPO,
        env=env,
        stdout=log.open("wb"),
        stderr=subprocess.STDOUT,
    )
    try:
        _wait_ready(url, process, log)
        design = paper_harness().to_json_dict()
        tid = _post(f"{url}/v1/topologies", KEY_A, json=design)["id"]
        other = _post(f"{url}/v1/topologies", KEY_B, json=design)["id"]
        match = _post(f"{url}/v1/topologies/{tid}/matches?part_id=H-1", KEY_A, json=_graph_doc())
        sample = _post(
            f"{url}/v1/topologies/{tid}/matches",
            KEY_A,
            files=_sample_files(tmp_path_factory.mktemp("sample")),
            data={"part_id": "H-1", "measurement_id": "m-9"},
        )
        assert sample["overlay_url"], json.dumps(sample)[:500]
        yield Live(url, log, tid, other, match["id"], sample["id"], _scene(url))
    finally:
        process.terminate()
        process.wait(30)


@pytest.fixture()
def browser(tmp_path: Path) -> Iterator[object]:
    """A fresh headless Chromium (its own profile: no cookies from another test)."""
    missing = [str(p) for p in (CHROMIUM, CHROMEDRIVER) if not p.exists()]
    if missing:
        message = (
            f"no {' or '.join(missing)}: install Debian's chromium and chromium-driver "
            "(apt-get install chromium chromium-driver) for the viewer's browser tests"
        )
        if os.environ.get("LOOM_REQUIRE_BROWSER"):
            pytest.fail(message)
        pytest.skip(message)
    from selenium import webdriver

    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for flag in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        "--window-size=1400,1000",
        f"--user-data-dir={tmp_path / 'chromium-profile'}",
    ):
        options.add_argument(flag)
    service = webdriver.ChromeService(executable_path=str(CHROMEDRIVER))
    driver = webdriver.Chrome(options=options, service=service)
    driver.set_page_load_timeout(60)
    try:
        yield driver
    finally:
        driver.quit()
