"""POST /v1/instances: one image (+ mask) → routes, kept as a result with an overlay."""

from __future__ import annotations

import cv2
import numpy as np
from fastapi.testclient import TestClient


def _png(array: np.ndarray) -> bytes:
    ok, data = cv2.imencode(".png", array)
    assert ok
    return data.tobytes()


def _crossing() -> tuple[bytes, bytes]:
    image = np.full((120, 200, 3), 30, np.uint8)
    a = np.zeros((120, 200), np.uint8)
    b = np.zeros((120, 200), np.uint8)
    cv2.line(a, (10, 20), (190, 100), 255, 7)
    cv2.line(b, (10, 100), (190, 20), 255, 7)
    image[a > 0] = (0, 0, 255)
    image[b > 0] = (255, 0, 0)
    return _png(image), _png(np.maximum(a, b))


def test_instances_with_a_mask(client: TestClient) -> None:
    image, mask = _crossing()
    r = client.post(
        "/v1/instances?part_id=P-7",
        files={"image": ("img.png", image, "image/png"), "mask": ("m.png", mask, "image/png")},
    )
    assert r.status_code == 200, r.text
    result = r.json()
    assert result["kind"] == "instances" and result["part_id"] == "P-7"
    content = result["content"]
    assert content["mask_source"] == "given" and len(content["routes"]) >= 2
    assert all(len(route["pixels"]) > 50 for route in content["routes"][:2])
    assert content["graph"]["units"] == "px"
    overlay = client.get(result["overlay_url"])
    assert overlay.status_code == 200 and overlay.headers["content-type"] == "image/png"
    assert client.get(f"/v1/results/{result['id']}").json()["content"] == content


def test_instances_colour_rule_and_errors(client: TestClient) -> None:
    image, mask = _crossing()
    r = client.post("/v1/instances", files={"image": ("img.png", image, "image/png")})
    assert r.status_code == 200 and r.json()["content"]["mask_source"] == "color"
    bad = client.post("/v1/instances", files={"image": ("img.png", b"not an image", "image/png")})
    assert bad.status_code == 422 and bad.json()["errors"][0]["pointer"] == "image"
    small = _png(np.zeros((10, 10), np.uint8))
    wrong = client.post(
        "/v1/instances",
        files={"image": ("i.png", image, "image/png"), "mask": ("m.png", small, "image/png")},
    )
    assert wrong.status_code == 422 and "mask" in wrong.json()["detail"]
    missing = client.post("/v1/instances", files={"mask": ("m.png", mask, "image/png")})
    assert missing.status_code == 422 and missing.json()["errors"][0]["pointer"] == "image"
    assert client.post("/v1/instances", json={}).status_code == 415
