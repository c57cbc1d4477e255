"""The stereo sample contract: round trips, every refused input, depth and back-projection."""

from __future__ import annotations

import io
import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import tifffile

from graphs.examples import paper_harness
from perception.image.io import EmptyMask, InvalidImage
from perception.stereo import (
    InvalidCalibration,
    InvalidSample,
    StereoSample,
    backproject,
    clean_disparity,
    decode_disparity,
    disparity_to_depth,
    encode_disparity,
    read_sample,
    read_sample_files,
    stereo_calibration,
    write_sample,
)
from perception.synthetic import SynthKnobs, synthesize
from schemas.errors import LoomError
from schemas.sample import ATTACHMENT_LABEL, SampleTruth, StereoCalibration
from schemas.station import StationCalibration

H, W = 24, 32
CAL = {"width": W, "height": H, "fx": 50.0, "fy": 50.0, "cx": 15.5, "cy": 11.5, "baseline_m": 0.25}


def _calibration(**changes: float) -> StereoCalibration:
    return StereoCalibration.model_validate(CAL | changes)


def _sample(**changes: object) -> StereoSample:
    rng = np.random.default_rng(1)
    disparity = rng.uniform(5, 60, (H, W)).astype(np.float32)
    disparity[3:6, 4:9] = np.nan
    mask = np.zeros((H, W), bool)
    mask[8:14, 5:25] = True
    parts: dict[str, object] = {
        "image": rng.integers(0, 256, (H, W, 3), dtype=np.uint8),
        "disparity": disparity,
        "calibration": _calibration(),
        "background": rng.integers(0, 256, (H, W, 3), dtype=np.uint8),
        "mask": mask,
    }
    return StereoSample(**(parts | changes))  # type: ignore[arg-type]


def _png(array: np.ndarray) -> bytes:
    ok, data = cv2.imencode(".png", array)
    assert ok
    return data.tobytes()


def _tiff(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    tifffile.imwrite(buffer, array, photometric="rgb" if array.ndim == 3 else "minisblack")
    return buffer.getvalue()


def _files(sample: StereoSample | None = None) -> dict[str, bytes]:
    sample = sample or _sample()
    return {
        "image": _png(sample.image),
        "background": _png(sample.background),
        "mask": _png(sample.mask.astype(np.uint8) * 255),
        "disparity": encode_disparity(sample.disparity),
        "calibration": json.dumps(CAL).encode(),
    }


def _assert_same(a: StereoSample, b: StereoSample, *, disparity_atol: float = 0.0) -> None:
    assert a.calibration == b.calibration
    np.testing.assert_array_equal(a.image, b.image)
    np.testing.assert_array_equal(np.isnan(a.disparity), np.isnan(b.disparity))
    np.testing.assert_allclose(a.disparity, b.disparity, atol=disparity_atol, rtol=0)
    for name in ("background", "mask", "segments"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            np.testing.assert_array_equal(x, y)
    assert a.truth == b.truth


@pytest.fixture(scope="module")
def synthetic() -> StereoSample:
    knobs = SynthKnobs(width=304, height=256, fx=350.0, attachments=1)
    return synthesize(paper_harness(), seed=3, knobs=knobs)


# --- round trips -------------------------------------------------------------------------------


def test_tiff_round_trip_keeps_every_part(tmp_path: Path, synthetic: StereoSample) -> None:
    write_sample(tmp_path / "s", synthetic)
    names = sorted(p.name for p in (tmp_path / "s").iterdir())
    assert names == [
        "background.png",
        "calibration.json",
        "disparity.tiff",
        "image.png",
        "segments.png",
        "truth.json",
    ]
    back = read_sample(tmp_path / "s")
    _assert_same(synthetic, back)
    assert back.truth is not None and back.truth.topology == paper_harness()


def test_png_round_trip_within_half_a_unit(tmp_path: Path) -> None:
    sample = _sample(calibration=_calibration(disparity_scale=1 / 32))
    write_sample(tmp_path, sample, disparity_format="png")
    assert (tmp_path / "disparity.png").is_file()
    assert json.loads((tmp_path / "calibration.json").read_text())["disparity_scale"] == 1 / 32
    back = read_sample(tmp_path)
    _assert_same(sample, back, disparity_atol=0.5 / 32 + 1e-6)
    raw = cv2.imread(str(tmp_path / "disparity.png"), cv2.IMREAD_UNCHANGED)
    assert raw.dtype == np.uint16 and (raw[np.isnan(sample.disparity)] == 0).all()


def test_rewriting_a_folder_leaves_no_stale_part(tmp_path: Path) -> None:
    write_sample(tmp_path, _sample(), disparity_format="png")
    (tmp_path / "notes.txt").write_text("kept")
    sample = _sample(mask=None)
    write_sample(tmp_path, sample)
    assert not (tmp_path / "disparity.png").exists() and not (tmp_path / "mask.png").exists()
    assert (tmp_path / "notes.txt").read_text() == "kept"
    _assert_same(sample, read_sample(tmp_path))


def test_calibration_json_is_the_documented_seven_keys(tmp_path: Path) -> None:
    write_sample(tmp_path, _sample())
    assert json.loads((tmp_path / "calibration.json").read_text()) == CAL


def test_multipart_parts_read_like_the_folder(tmp_path: Path) -> None:
    sample = _sample()
    write_sample(tmp_path, sample)
    from_files = read_sample_files(_files(sample))
    _assert_same(read_sample(tmp_path), from_files)


def test_station_calibration_and_background_fill_in_missing_parts() -> None:
    files = _files()
    background = files.pop("background")
    files.pop("calibration")
    sample = read_sample_files(files, calibration=_calibration(), background=background)
    assert sample.calibration == _calibration() and sample.background is not None
    # An uploaded part wins over the station's.
    files["calibration"] = json.dumps(CAL | {"fx": 60.0}).encode()
    assert read_sample_files(files, calibration=_calibration()).calibration.fx == 60.0


def test_a_stations_calibration_needs_a_baseline() -> None:
    assert stereo_calibration(StationCalibration.model_validate(CAL)) == _calibration()
    rgb_only = StationCalibration.model_validate(CAL | {"baseline_m": None})
    with pytest.raises(InvalidCalibration) as info:
        stereo_calibration(rgb_only)
    assert info.value.field == "calibration.baseline_m"


def test_contract_models_export_json_schema() -> None:
    for model in (StereoCalibration, SampleTruth):
        schema = model.model_json_schema(by_alias=True)
        assert schema["additionalProperties"] is False


def test_invalid_values_become_nan() -> None:
    values = np.array([[0.0, -1.0, np.inf, 12.5, np.nan]], np.float32)
    cleaned = clean_disparity(values)
    assert np.isnan(cleaned[0, :3]).all() and cleaned[0, 3] == 12.5 and np.isnan(cleaned[0, 4])
    decoded = decode_disparity(_tiff(values))
    np.testing.assert_array_equal(np.isnan(decoded), np.isnan(cleaned))
    png = decode_disparity(_png(np.array([[0, 16, 200]], np.uint16)))
    assert np.isnan(png[0, 0]) and png[0, 1] == 1.0 and png[0, 2] == 12.5


# --- refused input -----------------------------------------------------------------------------


def _refused(files: dict[str, bytes], error: type[LoomError], field: str, **kwargs: object):
    with pytest.raises(error) as info:
        read_sample_files(files, **kwargs)  # type: ignore[arg-type]
    assert info.value.field == field, info.value
    return info.value


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"fx": 0.0}, "calibration.fx"),
        ({"fx": -1400.0}, "calibration.fx"),
        ({"fy": 0}, "calibration.fy"),
        ({"baseline_m": -0.25}, "calibration.baseline_m"),
        ({"width": 0}, "calibration.width"),
        ({"cx": "centre"}, "calibration.cx"),
        ({"skew": 0.0}, "calibration.skew"),
        ({"disparity_scale": 0.0}, "calibration.disparity_scale"),
    ],
)
def test_bad_calibration_names_its_field(change: dict[str, object], field: str) -> None:
    files = _files() | {"calibration": json.dumps(CAL | change).encode()}
    error = _refused(files, InvalidCalibration, field)
    assert error.status == 422


def test_missing_calibration_key_and_broken_json() -> None:
    doc = {k: v for k, v in CAL.items() if k != "baseline_m"}
    _refused(
        _files() | {"calibration": json.dumps(doc).encode()},
        InvalidCalibration,
        "calibration.baseline_m",
    )
    _refused(_files() | {"calibration": b"{not json"}, InvalidCalibration, "calibration")
    _refused(_files() | {"calibration": b"[1, 2]"}, InvalidCalibration, "calibration")
    files = _files()
    files.pop("calibration")
    _refused(files, InvalidCalibration, "calibration")


def test_disparity_of_the_wrong_shape() -> None:
    wrong = np.full((H, W + 1), 10.0, np.float32)
    error = _refused(_files() | {"disparity": _tiff(wrong)}, InvalidSample, "disparity")
    assert "33×24" in error.message and "32×24" in error.message


def test_all_invalid_disparity() -> None:
    _refused(
        _files() | {"disparity": _tiff(np.zeros((H, W), np.float32))}, InvalidSample, "disparity"
    )
    nan = np.full((H, W), np.nan, np.float32)
    _refused(_files() | {"disparity": _tiff(nan)}, InvalidSample, "disparity")
    zero_png = _png(np.zeros((H, W), np.uint16))
    _refused(_files() | {"disparity": zero_png}, InvalidSample, "disparity")


@pytest.mark.parametrize(
    "payload",
    [
        b"",
        b"not an image at all",
        _png(np.full((H, W), 10, np.uint8)),  # 8-bit: a visualisation, not a disparity
        _png(np.full((H, W, 3), 10, np.uint16)),
        _tiff(np.full((H, W), 10, np.uint16)),  # integer TIFF: fixed point belongs in a PNG
        _tiff(np.full((H, W, 3), 10.0, np.float32)),
        b"II*\x00garbage",
    ],
)
def test_undecodable_disparity(payload: bytes) -> None:
    _refused(_files() | {"disparity": payload}, InvalidSample, "disparity")


def test_empty_mask() -> None:
    empty = _png(np.zeros((H, W), np.uint8))
    _refused(_files() | {"mask": empty}, EmptyMask, "mask")


@pytest.mark.parametrize("part", ["image", "background", "mask"])
def test_images_of_another_size(part: str) -> None:
    shape = (H + 2, W, 3) if part != "mask" else (H + 2, W)
    _refused(_files() | {part: _png(np.full(shape, 255, np.uint8))}, InvalidImage, part)


def test_missing_and_unknown_parts() -> None:
    for part in ("image", "disparity"):
        files = _files()
        files.pop(part)
        _refused(files, InvalidSample, part)
    files = _files()
    files.pop("background")
    files.pop("mask")
    _refused(files, InvalidSample, "background")
    _refused(_files() | {"depth": b"x"}, InvalidSample, "depth")
    _refused(_files() | {"image": b"garbage"}, InvalidImage, "image")


def test_folder_errors(tmp_path: Path) -> None:
    with pytest.raises(InvalidSample) as info:
        read_sample(tmp_path / "nowhere")
    assert info.value.field == "sample"
    write_sample(tmp_path, _sample())
    (tmp_path / "disparity.png").write_bytes(encode_disparity(_sample().disparity, format="png"))
    with pytest.raises(InvalidSample) as info:
        read_sample(tmp_path)
    assert info.value.field == "disparity"


def test_segments_need_truth_and_known_labels(synthetic: StereoSample) -> None:
    labels = synthetic.segments.copy()
    with pytest.raises(InvalidSample) as info:
        _sample(segments=np.zeros((H, W), np.int32))
    assert info.value.field == "truth"
    labels[0, 0] = len(synthetic.truth.segments) + 1
    with pytest.raises(InvalidSample) as info:
        StereoSample(**{**_fields(synthetic), "segments": labels})
    assert info.value.field == "segments"
    labels[0, 0] = ATTACHMENT_LABEL
    StereoSample(**{**_fields(synthetic), "segments": labels})


def test_in_memory_contract() -> None:
    with pytest.raises(InvalidSample, match="NaN"):
        _sample(disparity=np.zeros((H, W), np.float32))
    with pytest.raises(InvalidSample):
        _sample(disparity=np.ones((H, W), np.float64))
    with pytest.raises(InvalidImage):
        _sample(image=np.zeros((H, W, 3), np.float32))
    with pytest.raises(EmptyMask):
        _sample(mask=np.zeros((H, W), bool))


def test_png_range_is_checked() -> None:
    with pytest.raises(InvalidSample) as info:
        encode_disparity(np.full((2, 2), 5000.0), format="png", scale=1 / 16)
    assert info.value.field == "disparity"
    assert decode_disparity(encode_disparity(np.full((2, 2), 0.01), format="png"))[0, 0] > 0


def _fields(sample: StereoSample) -> dict[str, object]:
    names = ("image", "disparity", "calibration", "background", "mask", "truth", "segments")
    return {name: getattr(sample, name) for name in names}


# --- geometry ----------------------------------------------------------------------------------


def test_depth_is_focal_times_baseline_over_disparity() -> None:
    cal = _calibration()
    z = disparity_to_depth(np.array([12.5, 0.0, np.nan, -3.0]), cal)
    assert z[0] == pytest.approx(50.0 * 0.25 / 12.5)
    assert np.isnan(z[1:]).all()


def test_backproject_inverts_the_pinhole_projection() -> None:
    cal = _calibration()
    rng = np.random.default_rng(0)
    points = np.column_stack(
        [rng.uniform(-0.3, 0.3, 20), rng.uniform(-0.2, 0.2, 20), rng.uniform(0.8, 1.5, 20)]
    )
    u = cal.fx * points[:, 0] / points[:, 2] + cal.cx
    v = cal.fy * points[:, 1] / points[:, 2] + cal.cy
    d = cal.fx * cal.baseline_m / points[:, 2]
    np.testing.assert_allclose(backproject(v, u, d, cal), points, rtol=1e-6)


def test_backproject_samples_a_map_and_marks_invalid_pixels() -> None:
    sample = _sample()
    rows, cols = np.array([4, 10]), np.array([5, 20])
    xyz = backproject(rows, cols, sample.disparity, sample.calibration)
    assert np.isnan(xyz[0]).all()  # (4, 5) lies in the NaN block
    z = 50.0 * 0.25 / sample.disparity[10, 20]
    np.testing.assert_allclose(xyz[1], [(20 - 15.5) * z / 50, (10 - 11.5) * z / 50, z], rtol=1e-6)
    with pytest.raises(ValueError):
        backproject(np.array([H]), np.array([0]), sample.disparity, sample.calibration)
    with pytest.raises(ValueError):
        backproject(np.array([1.5]), np.array([0.0]), sample.disparity, sample.calibration)


def test_bad_truth_names_its_field(tmp_path: Path, synthetic: StereoSample) -> None:
    write_sample(tmp_path, synthetic)
    good = json.loads((tmp_path / "truth.json").read_text())
    files = {p.stem: p.read_bytes() for p in tmp_path.iterdir()}
    broken = dict(good, segments=[dict(s, label=s["label"] + 1) for s in good["segments"]])
    _refused(files | {"truth": json.dumps(broken).encode()}, InvalidSample, "truth")
    missing = {k: v for k, v in good.items() if k != "seed"}
    _refused(files | {"truth": json.dumps(missing).encode()}, InvalidSample, "truth.seed")
    units = dict(good, topology=dict(good["topology"], units="inch"))
    _refused(files | {"truth": json.dumps(units).encode()}, InvalidSample, "truth.topology.units")
