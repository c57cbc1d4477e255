"""POST /v1/scenes: posed views (+ surfaces, + designed routes) → a job whose result is the
scene route network and the identification (service.http.api.scenes, service.jobs.kinds.scene)."""

from __future__ import annotations

import json
import time

import cv2
import numpy as np
import pytest
from fastapi.testclient import TestClient

from service.http.api import scenes
from service.jobs.kinds.scene import run_scene
from service.jobs.pool import WORKS
from tests.perception.test_scene import camera, pose_file, render, y_harness

OBJ_WALL = "v -2 -2 1\nv 2 -2 1\nv -2 2 1\nv 2 2 1\nf 1 2 3\nf 2 4 3\n"


def test_the_app_serves_scenes_as_jobs(client: TestClient) -> None:
    assert WORKS[scenes.KIND] is run_scene
    assert "/v1/scenes" in client.get("/openapi.json").json()["paths"]


def _png(array: np.ndarray) -> bytes:
    ok, data = cv2.imencode(".png", array)
    assert ok
    return data.tobytes()


def _views(*, bad_pose: bool = False) -> list[tuple[str, tuple[str, bytes, str]]]:
    routes = y_harness()
    parts = []
    for name, x in (("left", -0.22), ("right", 0.22)):
        cam = camera(x)
        image, mask = render(cam, routes)
        pose = pose_file(cam)
        if bad_pose and name == "right":
            doc = json.loads(pose.decode("utf-8-sig"))
            doc["cameraToWorldMatrix"] = "2 0 0 0 0 2 0 0 0 0 2 0 0 0 0 1"
            pose = json.dumps(doc).encode()
        parts += [
            ("image", (f"{name}.png", _png(image), "image/png")),
            ("pose", (f"{name}.json", pose, "application/json")),
            ("mask", (f"{name}-mask.png", _png(mask.astype(np.uint8) * 255), "image/png")),
        ]
    return parts


def _routes_json() -> str:
    return json.dumps([r.model_dump() for r in y_harness()])


def _wait(client: TestClient, location: str, timeout: float = 60) -> dict:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        job = client.get(location).json()
        if job["state"] != "processing":
            return job
        time.sleep(0.1)
    raise AssertionError(f"job {location} still processing after {timeout} s")


def test_a_scene_job_gives_the_network_and_the_cables(client: TestClient) -> None:
    files = [*_views(), ("mesh", ("wall.obj", OBJ_WALL.encode(), "text/plain"))]
    r = client.post(
        "/v1/scenes?principal_point=file",
        files=files,
        data={"routes": _routes_json(), "part_id": "cabin-7"},
    )
    assert r.status_code == 202, r.text
    body = r.json()
    assert r.headers["location"] == f"/v1/jobs/{body['job_id']}" == body["location"]
    assert body["views"] == 2 and body["state"] == "processing"
    job = _wait(client, r.headers["location"])
    assert job["state"] == "completed", job
    result = client.get(f"/v1/results/{job['result_id']}").json()
    assert result["kind"] == "scene" and result["part_id"] == "cabin-7"
    content = result["content"]
    network = content["network"]
    assert network["surface"] == "wall.obj"
    assert [v["name"] for v in network["views"]] == ["left", "right"]
    assert all(v["problem"] is None for v in network["views"])
    assert len(network["routes"]) >= 2 and network["path3ds"]
    assert content["cables_designed"] == 2 and content["cables_identified"] == 2
    cables = {c["cable"]: c for c in content["identification"]}
    assert cables["A"]["route"] != cables["B"]["route"]
    assert cables["A"]["error_median"] < 0.003
    overlay = client.get(result["overlay_url"])
    assert overlay.status_code == 200 and overlay.content.startswith(b"\x89PNG")


def test_a_topology_carrying_routes_is_the_design(client: TestClient) -> None:
    design = {
        "name": "Y harness",
        "nodes": [{"id": "a"}, {"id": "b"}],
        "segments": [{"id": "s", "from": "a", "to": "b", "length": 1.0}],
        "routes": [r.model_dump() for r in y_harness()],
    }
    created = client.post("/v1/topologies", json=design)
    assert created.status_code == 201, created.text
    tid = created.json()["id"]
    assert len(client.get(f"/v1/topologies/{tid}").json()["topology"]["routes"]) == 2
    r = client.post(f"/v1/scenes?topology_id={tid}", files=_views(), data={"surface": "ribbon"})
    assert r.status_code == 202, r.text
    job = _wait(client, r.headers["location"])
    assert job["state"] == "completed", job
    result = client.get(f"/v1/results/{job['result_id']}").json()
    assert result["topology_id"] == tid
    assert result["content"]["cables_identified"] == 2


def test_one_bad_pose_is_reported_and_the_rest_processed(client: TestClient) -> None:
    r = client.post(
        "/v1/scenes",
        files=_views(bad_pose=True),
        data={"routes": _routes_json(), "surface": "ribbon"},
    )
    assert r.status_code == 202, r.text
    job = _wait(client, r.headers["location"])
    assert job["state"] == "completed", job
    content = client.get(f"/v1/results/{job['result_id']}").json()["content"]
    views = {v["name"]: v for v in content["network"]["views"]}
    assert "rigid" in views["right"]["problem"] and views["left"]["problem"] is None
    assert content["network"]["routes"]  # the left view alone still gives routes


def test_a_scene_with_no_usable_view_fails_the_job(client: TestClient) -> None:
    files = [p for p in _views(bad_pose=True) if not p[1][0].startswith("left")]
    r = client.post("/v1/scenes", files=files, data={"surface": "cylinder"})
    assert r.status_code == 202
    job = _wait(client, r.headers["location"])
    assert job["state"] == "failed" and "right" in job["error"]["detail"]


@pytest.mark.parametrize(
    ("files", "data", "pointer"),
    [
        ("no pose", {"routes": "[]", "surface": "cylinder"}, "pose"),
        ("all", {"surface": "ribbon"}, "surface"),
        ("all", {"surface": "mesh"}, "mesh"),
        ("all", {"surface": "plaster"}, "surface"),
        ("all", {"routes": "[{]"}, "routes"),
        ("all", {"routes": '[{"id": "A", "polyline": [[0, 0]]}]'}, "routes.0.polyline"),
    ],
)
def test_bad_requests_name_the_field(
    client: TestClient, files: str, data: dict[str, str], pointer: str
) -> None:
    parts = _views()
    if files == "no pose":
        parts = [p for p in parts if p[0] != "pose" or p[1][0].startswith("left")]
    r = client.post("/v1/scenes", files=parts, data=data)
    assert r.status_code == 422, r.text
    assert r.json()["errors"][0]["pointer"].startswith(pointer)


def test_scenes_take_multipart_only(client: TestClient) -> None:
    assert client.post("/v1/scenes", json={}).status_code == 415
    unknown = client.post("/v1/scenes", files=[*_views(), ("extra", ("x", b"1", "text/plain"))])
    assert unknown.status_code == 422 and unknown.json()["errors"][0]["pointer"] == "extra"
