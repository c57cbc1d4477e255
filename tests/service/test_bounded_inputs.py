"""Hostile input is refused before the work, as 4xx problem+json naming the field (issue 18).

Each probe here answered 500, or was accepted and broke later, before the bounds existed: a
PNG bomb, a lying ``.npy`` header, an empty station background, lengths of 1e308, features
nested 254 levels, over-long names, NUL in ids, XML declared as UTF-7.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from fastapi.testclient import TestClient

from service.cli.main import main
from tests.factories import paper_harness
from tests.perception.test_image_limits import bomb_png, lying_npy

CALIBRATION = {"width": 64, "height": 48, "fx": 1400.0, "fy": 1400.0, "cx": 32.0, "cy": 24.0}


@pytest.fixture(scope="module")
def bomb() -> bytes:
    return bomb_png()


def _png(width: int = 64, height: int = 48) -> bytes:
    _, data = cv2.imencode(".png", np.full((height, width, 3), 200, np.uint8))
    return data.tobytes()


def _problem(response: Any, status: int | tuple[int, ...], pointer: str) -> dict[str, Any]:
    statuses = (status,) if isinstance(status, int) else status
    assert response.status_code in statuses, response.text
    assert response.headers["content-type"].startswith("application/problem+json")
    body = response.json()
    assert pointer in [e["pointer"] for e in body["errors"]], body
    return body


def _chain(length: float = 1.0, **segment: Any) -> dict[str, Any]:
    return {
        "name": "chain",
        "nodes": [{"id": f"n{i}"} for i in range(4)],
        "segments": [
            {"id": f"s{i}", "from": f"n{i}", "to": f"n{i + 1}", "length": length, **segment}
            for i in range(3)
        ],
    }


def _nested(depth: int) -> dict[str, Any]:
    value: dict[str, Any] = {}
    for _ in range(depth - 1):
        value = {"k": value}
    return value


# --- images ----------------------------------------------------------------------------------


def test_a_png_bomb_on_instances_is_413_naming_the_image(client: TestClient, bomb: bytes) -> None:
    r = client.post("/v1/instances", files={"image": ("bomb.png", bomb, "image/png")})
    body = _problem(r, 413, "image")
    assert "20000×20000" in body["detail"]


def test_a_lying_npy_mask_on_instances_is_refused(client: TestClient) -> None:
    r = client.post(
        "/v1/instances",
        files={
            "image": ("img.png", _png(), "image/png"),
            "mask": ("mask.npy", lying_npy(), "application/octet-stream"),
        },
    )
    _problem(r, (413, 422), "mask")


def test_a_png_bomb_in_a_sample_match_is_413(client: TestClient, bomb: bytes) -> None:
    tid = client.post("/v1/topologies", json=paper_harness().to_json_dict()).json()["id"]
    r = client.post(
        f"/v1/topologies/{tid}/matches",
        data={"mask_source": "color"},
        files={"image": ("bomb.png", bomb, "image/png")},
    )
    _problem(r, 413, "image")


def test_an_empty_station_background_is_422_naming_it(client: TestClient) -> None:
    r = client.post(
        "/v1/stations",
        data={"name": "s", "calibration": json.dumps(CALIBRATION)},
        files={"background": ("bg.png", b"", "image/png")},
    )
    _problem(r, 422, "background")


def test_a_station_background_bomb_is_413(client: TestClient, bomb: bytes) -> None:
    calibration = {**CALIBRATION, "width": 6000, "height": 6000}
    r = client.post(
        "/v1/stations",
        data={"name": "s", "calibration": json.dumps(calibration)},
        files={"background": ("bg.png", bomb, "image/png")},
    )
    _problem(r, 413, "background")


def test_a_station_calibrated_above_the_pixel_limit_is_refused(client: TestClient) -> None:
    calibration = {**CALIBRATION, "width": 20000, "height": 20000}
    r = client.post(
        "/v1/stations", json={"name": "s", "calibration": calibration, "mask_source": "color"}
    )
    _problem(r, 422, "/calibration")


def test_station_names_are_bounded(client: TestClient) -> None:
    for name in ("n" * 257, "a\x00b"):
        r = client.post(
            "/v1/stations", json={"name": name, "calibration": CALIBRATION, "mask_source": "color"}
        )
        _problem(r, 422, "/name")


# --- designs and observed graphs -------------------------------------------------------------


def test_lengths_of_1e308_are_422_pointing_at_the_length(client: TestClient) -> None:
    r = client.post("/v1/topologies", json=_chain(1e308))
    _problem(r, 422, "/segments/1/length")


def test_features_nested_254_levels_are_refused_at_upload(client: TestClient) -> None:
    doc = _chain(features=_nested(254))
    r = client.post(
        "/v1/topologies", content=json.dumps(doc), headers={"content-type": "application/json"}
    )
    _problem(r, 422, "/segments/0/features")
    assert client.get("/v1/topologies").json()["count"] == 0


def test_features_within_the_bounds_are_stored_and_read_back(client: TestClient) -> None:
    r = client.post("/v1/topologies", json=_chain(features=_nested(16)))
    assert r.status_code == 201, r.text
    assert client.get(f"/v1/topologies/{r.json()['id']}").status_code == 200


def test_long_names_and_nul_in_ids_are_refused(client: TestClient) -> None:
    _problem(client.post("/v1/topologies", json={**_chain(), "name": "n" * 257}), 422, "/name")
    doc = _chain()
    doc["nodes"][0]["id"] = "n0\x00"
    doc["segments"][0]["from"] = "n0\x00"
    _problem(client.post("/v1/topologies", json=doc), 422, "/nodes/0/id")
    doc = _chain()
    doc["segments"][2]["id"] = "s" * 129
    _problem(client.post("/v1/topologies", json=doc), 422, "/segments/2/id")


def test_an_observed_graph_with_nul_in_an_id_is_refused(client: TestClient) -> None:
    tid = client.post("/v1/topologies", json=_chain()).json()["id"]
    graph = {k: v for k, v in _chain().items() if k in ("nodes", "segments")}
    graph["segments"][1]["id"] = "e\x00"
    r = client.post(f"/v1/topologies/{tid}/matches", json=graph)
    _problem(r, 422, "/segments/1/id")


def test_xml_declared_as_utf7_is_refused(client: TestClient) -> None:
    content = b'<?xml version="1.0" encoding="UTF-7"?>+ADw-!DOCTYPE x+AD4-<KBL_container/>'
    r = client.post("/v1/topologies", content=content, headers={"content-type": "application/xml"})
    body = _problem(r, 415, "")
    assert "UTF-7" in body["detail"]


# --- the CLI reads the same functions --------------------------------------------------------


@pytest.mark.parametrize(
    ("content", "says"),
    [
        (json.dumps(_chain(1e308)).encode(), "segments[1].length"),
        (json.dumps(_chain(features=_nested(254))).encode(), "segments[0].features"),
        (json.dumps({**_chain(), "name": "n" * 257}).encode(), "name"),
        (b'<?xml version="1.0" encoding="UTF-7"?><KBL_container/>', "UTF-7"),
    ],
    ids=["1e308", "deep-features", "long-name", "utf-7"],
)
def test_the_cli_exits_1_naming_the_field(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: bytes, says: str
) -> None:
    path = tmp_path / "design.json"
    path.write_bytes(content)
    assert main(["topology", "show", str(path)]) == 1
    assert says in capsys.readouterr().err


def test_a_png_bomb_in_a_scene_is_refused_before_a_job_is_made(
    client: TestClient, bomb: bytes
) -> None:
    pose = json.dumps({"cameraToWorldMatrix": "1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1"}).encode()
    r = client.post(
        "/v1/scenes",
        files=[
            ("image", ("left.png", bomb, "image/png")),
            ("pose", ("left.json", pose, "application/json")),
        ],
        data={"surface": "cylinder"},
    )
    body = _problem(r, 413, "left.image")
    assert "20000×20000" in body["detail"]  # answered now: no job was queued for it
