"""POST /v1/topologies/{id}/matches with a stereo sample or an image (multipart)."""

from __future__ import annotations

import json
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from fastapi.testclient import TestClient

from graphs.topology import build_topology
from perception.stereo.sample import write_sample
from perception.synthetic import SynthKnobs, synthesize
from service.settings import Settings
from tests.factories import paper_harness
from tests.service.onnx_models import colour_model, grey_input_model, needs_onnx

# half the default resolution (the same field of view): a quick sample
KNOBS = SynthKnobs(width=608, height=512, fx=700.0)


@pytest.fixture()
def settings(settings: Settings) -> Settings:
    """The service fixtures' settings with room for a sample (image, TIFF, background)."""
    return settings.model_copy(update={"max_upload_mb": 16})


@pytest.fixture(scope="module")
def sample_files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    folder = tmp_path_factory.mktemp("sample")
    sample = synthesize(build_topology(paper_harness()), seed=3, knobs=KNOBS)
    write_sample(folder, sample)
    return {p.stem: p.read_bytes() for p in folder.iterdir()}


def _design(client: TestClient) -> str:
    r = client.post("/v1/topologies", json=paper_harness().to_json_dict())
    assert r.status_code == 201, r.text
    return r.json()["id"]


def _form(files: dict[str, bytes], *names: str) -> dict[str, tuple[str, bytes, str]]:
    ext = {"image": "png", "background": "png", "mask": "png", "disparity": "tiff"}
    return {n: (f"{n}.{ext.get(n, 'json')}", files[n], "application/octet-stream") for n in names}


def _truth_assignment(files: dict[str, bytes]) -> set[str]:
    return {s["id"] for s in json.loads(files["truth"])["segments"]}


def test_a_stereo_sample_is_matched_in_metres(client: TestClient, sample_files) -> None:
    tid = _design(client)
    r = client.post(
        f"/v1/topologies/{tid}/matches",
        files=_form(sample_files, "image", "background", "disparity", "calibration"),
        data={"part_id": "H-1", "measurement_id": "m-9"},
    )
    assert r.status_code == 200, r.text
    result = r.json()
    assert result["kind"] == "sample_match" and result["part_id"] == "H-1"
    content = result["content"]
    assert content["input"] == "stereo" and content["mask_source"] == "background"
    assert content["observed_graph"]["units"] == "m"
    assert {a["segment"] for a in content["assignment"]} == _truth_assignment(sample_files)
    overlay = client.get(result["overlay_url"])
    assert overlay.status_code == 200 and overlay.content.startswith(b"\x89PNG")
    metrics = client.get("/metrics").text
    assert "loom_perception_duration_seconds_count 1.0" in metrics
    assert "loom_match_duration_seconds_count 1.0" in metrics


def test_a_station_sends_only_image_and_disparity(client: TestClient, sample_files) -> None:
    tid = _design(client)
    calibration = json.loads(sample_files["calibration"])
    station = client.post(
        "/v1/stations",
        data={"name": "cell 4", "calibration": json.dumps(calibration)},
        files={"background": ("bg.png", sample_files["background"], "image/png")},
    )
    assert station.status_code == 201, station.text
    sid = station.json()["id"]
    r = client.post(
        f"/v1/topologies/{tid}/matches?station_id={sid}",
        files=_form(sample_files, "image", "disparity"),
    )
    assert r.status_code == 200, r.text
    result = r.json()
    assert result["station_id"] == sid and result["station_version"] == 1
    assert result["content"]["input"] == "stereo"
    # without a station, the same upload lacks its calibration
    bare = client.post(
        f"/v1/topologies/{tid}/matches", files=_form(sample_files, "image", "disparity")
    )
    assert bare.status_code == 422 and bare.json()["errors"][0]["pointer"] == "calibration"


def test_a_station_without_baseline_cannot_take_a_stereo_sample(
    client: TestClient, sample_files
) -> None:
    tid = _design(client)
    calibration = json.loads(sample_files["calibration"])
    calibration.pop("baseline_m")
    calibration.pop("disparity_scale", None)
    sid = client.post(
        "/v1/stations",
        data={"name": "rgb", "calibration": json.dumps(calibration)},
        files={"background": ("bg.png", sample_files["background"], "image/png")},
    ).json()["id"]
    r = client.post(
        f"/v1/topologies/{tid}/matches?station_id={sid}",
        files=_form(sample_files, "image", "disparity"),
    )
    assert r.status_code == 422
    assert r.json()["errors"][0]["pointer"] == "calibration.baseline_m"


def test_async_sample_match_runs_in_a_worker_with_its_files(
    client: TestClient, sample_files
) -> None:
    tid = _design(client)
    r = client.post(
        f"/v1/topologies/{tid}/matches",
        files=_form(sample_files, "image", "background", "disparity", "calibration"),
        headers={"Prefer": "respond-async"},
    )
    assert r.status_code == 202, r.text
    location = r.headers["Location"]
    for _ in range(200):
        job = client.get(location).json()
        if job["state"] != "processing":
            break
        time.sleep(0.1)
    assert job["state"] == "completed", job
    result = client.get(f"/v1/results/{job['result_id']}").json()
    assert result["content"]["input"] == "stereo"
    assert {a["segment"] for a in result["content"]["assignment"]} == _truth_assignment(
        sample_files
    )
    assert client.get(result["overlay_url"]).status_code == 200


def test_an_image_alone_is_matched_in_pixels(client: TestClient, sample_files) -> None:
    tid = _design(client)
    r = client.post(
        f"/v1/topologies/{tid}/matches", files=_form(sample_files, "image", "background")
    )
    assert r.status_code == 200, r.text
    content = r.json()["content"]
    assert content["input"] == "image" and content["observed_graph"]["units"] == "px"
    assert content["scale"] > 0


def test_bad_samples_name_the_part(client: TestClient, sample_files, tmp_path: Path) -> None:
    tid = _design(client)
    url = f"/v1/topologies/{tid}/matches"
    small = cv2.imencode(".tiff", np.ones((10, 10), np.float32))[1].tobytes()
    nan = cv2.imencode(".tiff", np.full((512, 608), np.nan, np.float32))[1].tobytes()
    base = _form(sample_files, "image", "background", "calibration")
    cases = {
        "disparity": {**base, "disparity": ("d.tiff", small, "image/tiff")},
        "disparity ": {**base, "disparity": ("d.tiff", nan, "image/tiff")},
        "image": {
            **base,
            "image": ("i.png", b"garbage", "image/png"),
            **_form(sample_files, "disparity"),
        },
        "calibration.fx": {
            **_form(sample_files, "image", "background", "disparity"),
            "calibration": (
                "c.json",
                json.dumps({**json.loads(sample_files["calibration"]), "fx": 0}).encode(),
                "application/json",
            ),
        },
        "mask": _form(sample_files, "image", "disparity", "calibration"),
    }
    for pointer, files in cases.items():
        data = {"mask_source": "given"} if pointer == "mask" else {}
        r = client.post(url, files=files, data=data)
        assert r.status_code == 422, (pointer, r.text)
        assert r.headers["content-type"].startswith("application/problem+json")
        assert r.json()["errors"][0]["pointer"] == pointer.strip(), (pointer, r.json())
    unknown = client.post(url, files={**base, "depth": ("x", b"1", "text/plain")})
    assert unknown.status_code == 422 and unknown.json()["errors"][0]["pointer"] == "depth"


# --------------------------------------------------------------------------- mask_source=model

#: The synthetic samples' yellow cables on a grey table: ``logit = 10 (R + G − 2 B) − 4``.
_YELLOW = ((10.0, 10.0, -20.0), -4.0)


def _model_part(model: bytes) -> dict[str, tuple[str, bytes, str]]:
    return {"model": ("m.onnx", model, "application/octet-stream")}


@needs_onnx
def test_an_uploaded_model_makes_the_mask_of_an_image_and_a_sample(
    client: TestClient, sample_files
) -> None:
    tid = _design(client)
    url = f"/v1/topologies/{tid}/matches"
    model = _model_part(colour_model(*_YELLOW))
    image = client.post(url, files={**_form(sample_files, "image"), **model})  # no source named
    assert image.status_code == 200, image.text
    content = image.json()["content"]
    assert content["input"] == "image" and content["mask_source"] == "model"
    assert content["scale"] > 0 and len(content["assignment"]) > 0
    # the stereo sample contract still asks for a background or a mask part (read_sample_files)
    parts = _form(sample_files, "image", "disparity", "calibration", "background")
    stereo = client.post(url, files={**parts, **model}, data={"mask_source": "model"})
    assert stereo.status_code == 200, stereo.text
    content = stereo.json()["content"]
    assert content["input"] == "stereo" and content["mask_source"] == "model"
    assert {a["segment"] for a in content["assignment"]} == _truth_assignment(sample_files)


@needs_onnx
def test_a_bad_or_misplaced_model_is_a_422_naming_model(client: TestClient, sample_files) -> None:
    tid = _design(client)
    url = f"/v1/topologies/{tid}/matches"
    for model, data in (
        (b"not an onnx file", {"mask_source": "model"}),
        (grey_input_model(), {}),
        (colour_model(*_YELLOW), {"mask_source": "background"}),  # beside another source
    ):
        r = client.post(
            url,
            files={**_form(sample_files, "image", "background"), **_model_part(model)},
            data=data,
        )
        assert r.status_code == 422, r.text
        assert r.headers["content-type"].startswith("application/problem+json")
        assert r.json()["errors"][0]["pointer"] == "model", r.json()
    unknown = client.post(url, files=_form(sample_files, "image"), data={"mask_source": "net"})
    assert unknown.status_code == 422 and "model" in unknown.json()["detail"]
