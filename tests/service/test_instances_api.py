"""POST /v1/instances: one image (+ mask) → routes, kept as a result with an overlay."""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
from fastapi.testclient import TestClient

from tests.service.onnx_models import colour_model, grey_input_model, needs_onnx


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
    # an X of two cables: the default (auto) takes its junction for a crossing
    assert content["branched"] is False and content["junctions"]["crossings"] >= 1
    assert content["junctions"]["bifurcations"] == 0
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


# --------------------------------------------------------------------------- mask_source=model

#: Red and blue cables on dark grey: ``logit = 10 R + 10 B − 5`` marks both, not the grey.
_RED_OR_BLUE = ((10.0, 0.0, 10.0), -5.0)


def _post_model(
    client: TestClient, model: bytes, *, data: dict[str, str] | None = None, query: str = ""
) -> Any:
    image, _ = _crossing()
    return client.post(
        f"/v1/instances{query}",
        files={
            "image": ("img.png", image, "image/png"),
            "model": ("m.onnx", model, "application/octet-stream"),
        },
        data=data or {},
    )


@needs_onnx
def test_an_uploaded_model_makes_the_mask(client: TestClient) -> None:
    model = colour_model(*_RED_OR_BLUE)
    for data in ({"mask_source": "model"}, {}):  # a model sent is used without being named
        r = _post_model(client, model, data=data)
        assert r.status_code == 200, r.text
        content = r.json()["content"]
        assert content["mask_source"] == "model" and len(content["routes"]) >= 2
        assert all(len(route["pixels"]) > 50 for route in content["routes"][:2])


@needs_onnx
def test_a_bad_model_is_a_422_naming_model(client: TestClient) -> None:
    for model in (b"not an onnx file", b"", grey_input_model()):
        r = _post_model(client, model, data={"mask_source": "model"})
        assert r.status_code == 422, r.text
        assert r.headers["content-type"].startswith("application/problem+json")
        assert r.json()["errors"][0]["pointer"] == "model", r.json()
    # a model beside another source is refused, not silently ignored
    beside = _post_model(client, colour_model(*_RED_OR_BLUE), data={"mask_source": "color"})
    assert beside.status_code == 422 and beside.json()["errors"][0]["pointer"] == "model"


def test_branched_takes_auto_yes_no_and_the_old_booleans(client: TestClient) -> None:
    image, mask = _crossing()
    files = {"image": ("img.png", image, "image/png"), "mask": ("m.png", mask, "image/png")}
    for value in ("auto", "yes", "no", "true", "false"):
        r = client.post(f"/v1/instances?branched={value}", files=files)
        assert r.status_code == 200, (value, r.text)
        assert len(r.json()["content"]["routes"]) >= 2
    bad = client.post("/v1/instances?branched=maybe", files=files)
    assert bad.status_code == 422 and bad.json()["errors"][0]["pointer"] == "branched"


def test_the_form_documents_the_model_source_and_part(client: TestClient) -> None:
    operation = client.get("/openapi.json").json()["paths"]["/v1/instances"]["post"]
    form = operation["requestBody"]["content"]["multipart/form-data"]["schema"]["properties"]
    assert "model" in form["mask_source"]["enum"] and form["model"]["format"] == "binary"
    (branched,) = [p for p in operation["parameters"] if p["name"] == "branched"]
    assert branched["schema"]["default"] == "auto"


def test_the_shipped_segmenter_is_the_model_source_by_default(client: TestClient) -> None:
    """``mask_source=model`` with no model part runs Loom's own cable segmenter."""
    from tests.perception.test_segmenter import _cable_picture

    image, truth = _cable_picture(5, size=(180, 320))
    r = client.post(
        "/v1/instances",
        files={"image": ("img.png", _png(image), "image/png")},
        data={"mask_source": "model"},
    )
    assert r.status_code == 200, r.text
    content = r.json()["content"]
    assert content["mask_source"] == "model" and len(content["routes"]) >= 1
    # the longest route follows the drawn cable: most of its pixels lie on the true mask
    route = np.array(max(content["routes"], key=lambda rt: len(rt["pixels"]))["pixels"])
    assert len(route) > 150 and truth[route[:, 0], route[:, 1]].mean() > 0.8
