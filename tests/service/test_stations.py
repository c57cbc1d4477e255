"""Camera stations: calibration, background, default mask source; versions; use in results."""

from __future__ import annotations

import json
import random

import cv2
import numpy as np
from fastapi.testclient import TestClient

from graphs.examples import observe, paper_harness
from graphs.topology import build_topology

CALIBRATION = {
    "width": 64,
    "height": 48,
    "fx": 1400.0,
    "fy": 1400.0,
    "cx": 32.0,
    "cy": 24.0,
    "baseline_m": 0.25,
}


def png(width: int = 64, height: int = 48) -> bytes:
    image = np.full((height, width, 3), 200, np.uint8)
    ok, data = cv2.imencode(".png", image)
    assert ok
    return data.tobytes()


def create(client: TestClient, **changes) -> dict:
    fields = {
        "name": "station 1",
        "calibration": json.dumps(CALIBRATION),
        "mask_source": "background",
        **changes,
    }
    r = client.post(
        "/v1/stations", data=fields, files={"background": ("bg.png", png(), "image/png")}
    )
    assert r.status_code == 201, r.text
    return r.json()


def test_create_version_and_fetch(client: TestClient) -> None:
    st = create(client)
    assert st["version"] == 1 and st["calibration"]["fx"] == 1400.0
    assert st["mask_source"] == "background" and st["background_url"]
    image = client.get(f"/v1/stations/{st['id']}/background.png")
    assert image.status_code == 200 and image.headers["content-type"] == "image/png"
    decoded = cv2.imdecode(np.frombuffer(image.content, np.uint8), cv2.IMREAD_COLOR)
    assert decoded.shape == (48, 64, 3)
    r = client.put(
        f"/v1/stations/{st['id']}",
        json={
            "name": "station 1b",
            "calibration": {**CALIBRATION, "fx": 1390.0},
            "mask_source": "color",
        },
    )
    assert r.status_code == 201 and r.json()["version"] == 2
    assert r.json()["background_url"] is None
    v1 = client.get(f"/v1/stations/{st['id']}?version=1").json()
    assert v1["calibration"]["fx"] == 1400.0 and v1["mask_source"] == "background"
    assert client.get("/v1/stations").json()["count"] == 1


def test_bad_stations(client: TestClient) -> None:
    def post(**fields):
        files = fields.pop("files", {"background": ("bg.png", png(), "image/png")})
        data = {"name": "s", "calibration": json.dumps(CALIBRATION), **fields}
        return client.post("/v1/stations", data=data, files=files)

    cases = [
        (post(calibration=json.dumps({**CALIBRATION, "fx": -1})), "/calibration/fx"),
        (post(calibration=json.dumps({**CALIBRATION, "fx": True})), "/calibration/fx"),
        (post(calibration='{"width": 1'), ""),
        (post(mask_source="magic"), "mask_source"),
        (post(files={"background": ("bg.png", b"not an image", "image/png")}), "background"),
        (post(files={"background": ("bg.png", png(32, 32), "image/png")}), "background"),
        (post(files={}), "background"),
        (post(name="\tstation"), "name"),  # the spec forbids control characters, even at an end
        (post(name="s" * 256 + " "), "name"),  # 257 characters as sent, over the limit
    ]
    for response, pointer in cases:
        assert response.status_code in (400, 422), response.text
        body = response.json()
        assert body["errors"][0]["pointer"].endswith(pointer.lstrip("/").split("/")[-1]), body
    assert (
        client.post(
            "/v1/stations", content=b"x", headers={"content-type": "text/plain"}
        ).status_code
        == 415
    )
    assert client.get("/v1/stations/nope").status_code == 404


def test_results_record_the_station_version(client: TestClient) -> None:
    st = create(client)
    tid = client.post("/v1/topologies", json=paper_harness().to_json_dict()).json()["id"]
    g = observe(build_topology(paper_harness()), rng=random.Random(1), noise=0.05).graph
    graph = {
        "nodes": [{"id": n} for n in g.nodes],
        "segments": [{"id": e.id, "from": e.a, "to": e.b, "length": e.length} for e in g.segments],
    }
    result = client.post(f"/v1/topologies/{tid}/matches?station_id={st['id']}", json=graph).json()
    assert result["station_id"] == st["id"] and result["station_version"] == 1
    assert (
        client.post(f"/v1/topologies/{tid}/matches?station_id=nope", json=graph).status_code == 404
    )
    assert client.delete(f"/v1/stations/{st['id']}").status_code == 409
    assert client.delete(f"/v1/stations/{st['id']}?force=true").status_code == 204
    assert client.get(f"/v1/results/{result['id']}").json()["station_version"] == 1
