"""The stereo sample contract: a folder (or multipart upload) → checked arrays, and back.

A stereo sample is what a customer's station produces for one harness on its work surface
([Topo23]_ §II-C and §III: a Nerian Scarlet 3D, 1216×1024, giving an image, a disparity map,
the intrinsics and a background image):

==================== ========================================================================
``image.png``        the left camera's RGB image (read as ``(H, W, 3) uint8`` BGR)
``background.png``   the same station without the harness, **or** ``mask.png`` (cable =
                     white), or both
``disparity.tiff``   float32 disparity in pixels, 0 or NaN = invalid; **or** ``disparity.png``,
                     16-bit, ``d = value · disparity_scale`` (default 1/16, Nerian's format),
                     0 = invalid
``calibration.json`` :class:`schemas.sample.StereoCalibration`
``truth.json``       synthetic samples only: :class:`schemas.sample.SampleTruth`
``segments.png``     synthetic samples only: 16-bit per-pixel label, 0 = not harness,
                     ``k + 1`` = ``truth.segments[k]``, 65535 = an attached component
==================== ========================================================================

In memory a :class:`StereoSample` holds NaN wherever the disparity is invalid (zeros, negative
values and infinities are made NaN on reading, :func:`perception.stereo.depth.clean_disparity`),
so downstream code has one test for validity. Every check names its input in ``field``
(``"disparity"``, ``"calibration.fx"``, ...), so the service can say which part of an upload
is wrong.

References
----------
.. [Topo23] "Topology Matching of Branched Deformable Linear Objects" (our copy names no
   authors or venue: ``shared/seeds/001_c22d32d606564ae4.txt``).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final, Literal, TypeVar

import cv2
import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ValidationError

from perception.image.io import (
    DEFAULT_MAX_PIXELS,
    EmptyMask,
    InvalidImage,
    read_image,
    read_mask,
)
from perception.stereo.disparity_file import (
    PNG_MAGIC,
    check_part_size,
    decode_disparity,
    encode_disparity,
    png_bytes,
)
from perception.stereo.problems import InvalidCalibration, InvalidSample
from schemas.sample import (
    ATTACHMENT_LABEL,
    SampleTruth,
    StereoCalibration,
)
from schemas.station import StationCalibration
from schemas.validation import format_location

__all__ = [
    "FILE_NAMES",
    "PARTS",
    "InvalidCalibration",
    "InvalidSample",
    "StereoSample",
    "decode_disparity",
    "encode_disparity",
    "read_sample",
    "read_sample_files",
    "stereo_calibration",
    "write_sample",
]

#: The parts of a sample, as named in multipart uploads (file names without extension).
PARTS: Final = ("image", "background", "mask", "disparity", "calibration", "truth", "segments")
#: File names of each part in a sample folder (the first one is what :func:`write_sample` uses).
FILE_NAMES: Final[Mapping[str, tuple[str, ...]]] = {
    "image": ("image.png",),
    "background": ("background.png",),
    "mask": ("mask.png",),
    "disparity": ("disparity.tiff", "disparity.png"),
    "calibration": ("calibration.json",),
    "truth": ("truth.json",),
    "segments": ("segments.png",),
}


M = TypeVar("M", bound=BaseModel)


@dataclass(frozen=True, slots=True, eq=False)
class StereoSample:
    """One stereo sample in memory, checked on construction.

    Attributes
    ----------
    image : (H, W, 3) ndarray of uint8
        BGR.
    disparity : (H, W) ndarray of float32
        Pixels; NaN = invalid, every other value finite and > 0.
    calibration : StereoCalibration
        ``width`` = W and ``height`` = H.
    background : (H, W, 3) ndarray of uint8, optional
        The station without the harness (BGR). A sample has a background, a mask or both.
    mask : (H, W) ndarray of bool, optional
        True on the harness; at least one pixel.
    truth : SampleTruth, optional
        Ground truth of a synthetic sample.
    segments : (H, W) ndarray of int32, optional
        Per-pixel label (0, ``k + 1`` for ``truth.segments[k]``, :data:`ATTACHMENT_LABEL`);
        needs ``truth``. The true harness mask is ``segments > 0``.

    Raises
    ------
    InvalidImage, EmptyMask, InvalidSample
        On any shape, dtype or value that breaks the contract, naming the part.
    """

    image: NDArray[np.uint8]
    disparity: NDArray[np.float32]
    calibration: StereoCalibration
    background: NDArray[np.uint8] | None = None
    mask: NDArray[np.bool_] | None = None
    truth: SampleTruth | None = None
    segments: NDArray[np.int32] | None = None

    def __post_init__(self) -> None:
        _check_sample(self)

    @property
    def shape(self) -> tuple[int, int]:
        """The size of every array of the sample.

        Returns
        -------
        (int, int)
            ``(H, W)``, as the calibration gives it.
        """
        return (self.calibration.height, self.calibration.width)


def read_sample(folder: str | Path, *, max_pixels: int = DEFAULT_MAX_PIXELS) -> StereoSample:
    """Read a sample folder (layout in the module notes; other files are ignored).

    Parameters
    ----------
    folder : str or Path
        The sample folder.
    max_pixels : int, optional
        Most pixels any image of the sample may declare, checked before decoding.

    Returns
    -------
    StereoSample
        Checked.

    Raises
    ------
    InvalidSample
        No such folder, a missing part, or both ``disparity.tiff`` and ``disparity.png``.
    InvalidImage, EmptyMask, InvalidCalibration
        As :func:`read_sample_files`.
    """
    root = Path(folder)
    if not root.is_dir():
        raise InvalidSample(f"no such sample folder: {root}", field="sample")
    files: dict[str, bytes] = {}
    for part, names in FILE_NAMES.items():
        present = [name for name in names if (root / name).is_file()]
        if len(present) > 1:
            raise InvalidSample(f"{root} holds both {' and '.join(present)}; keep one", field=part)
        if present:
            try:
                files[part] = (root / present[0]).read_bytes()
            except OSError as exc:
                raise InvalidSample(
                    f"cannot read {root / present[0]}: {exc.strerror or exc}", field=part
                ) from exc
    return read_sample_files(files, max_pixels=max_pixels)


def read_sample_files(
    files: Mapping[str, bytes],
    *,
    calibration: StereoCalibration | None = None,
    background: bytes | None = None,
    max_pixels: int = DEFAULT_MAX_PIXELS,
) -> StereoSample:
    """Decode and check a sample given as bytes per part (multipart field names = :data:`PARTS`).

    Parameters
    ----------
    files : mapping of str to bytes
        ``image`` and ``disparity`` are required; ``calibration`` (JSON) unless given as an
        argument; ``background`` or ``mask`` (or both); ``truth`` (JSON) and ``segments``
        for synthetic samples.
    calibration : StereoCalibration, optional
        E.g. a stored station's; an uploaded ``calibration`` part takes precedence.
    background : bytes, optional
        E.g. a stored station's background image; an uploaded ``background`` takes precedence.
    max_pixels : int, optional
        Most pixels each image, mask and disparity map may declare; checked from the headers
        of them all before any is decoded.

    Returns
    -------
    StereoSample
        Checked.

    Raises
    ------
    InvalidSample
        An unknown or missing part (neither background nor mask: ``field="background"``), an
        undecodable or all-invalid disparity, bad truth.
    InvalidCalibration
        Calibration JSON that breaks the contract, e.g. ``field="calibration.fx"`` for fx ≤ 0.
    InvalidImage
        An undecodable image, or arrays whose size differs from the calibration's.
    ImageTooLarge
        A part whose header declares more than ``max_pixels``.
    EmptyMask
        A mask without a harness pixel.
    """
    unknown = sorted(set(files) - set(PARTS))
    if unknown:
        raise InvalidSample(
            f"unknown sample part {unknown[0]!r}; expected some of {', '.join(PARTS)}",
            field=unknown[0],
        )
    calib = _calibration(files, calibration)
    for part in ("image", "disparity"):
        if part not in files:
            raise InvalidSample(f"the sample has no {part}", field=part)
    bg_bytes = files.get("background", background)
    for part in ("image", "disparity", "background", "mask", "segments"):
        data = bg_bytes if part == "background" else files.get(part)
        if data:  # every part's size, before any part is decoded
            check_part_size(data, part, max_pixels)
    image = read_image(files["image"], field="image", max_pixels=max_pixels)
    disparity = decode_disparity(
        files["disparity"], scale=calib.disparity_scale, max_pixels=max_pixels
    )
    bg = (
        None
        if bg_bytes is None
        else read_image(bg_bytes, field="background", max_pixels=max_pixels)
    )
    mask = (
        None
        if "mask" not in files
        else read_mask(files["mask"], field="mask", max_pixels=max_pixels)
    )
    truth = None if "truth" not in files else _parse(SampleTruth, files["truth"], "truth")
    segments = None if "segments" not in files else _decode_segments(files["segments"], max_pixels)
    return StereoSample(
        image=image,
        disparity=disparity,
        calibration=calib,
        background=bg,
        mask=mask,
        truth=truth,
        segments=segments,
    )


def write_sample(
    folder: str | Path,
    sample: StereoSample,
    *,
    disparity_format: Literal["tiff", "png"] = "tiff",
) -> Path:
    """Write ``sample`` as a sample folder.

    The folder ends up holding exactly the sample's parts: a contract file the sample lacks
    (e.g. ``disparity.png`` when writing ``disparity.tiff``, or an old ``mask.png``) is
    removed, so reading it back gives the same sample; other files are left alone.

    Parameters
    ----------
    folder : str or Path
        Made if missing.
    sample : StereoSample
    disparity_format : {"tiff", "png"}
        ``"tiff"``: float32 pixels; ``"png"``: 16-bit fixed point at
        ``calibration.disparity_scale``.

    Returns
    -------
    Path
        The folder.
    """
    if disparity_format not in ("tiff", "png"):
        raise ValueError(f"disparity_format must be 'tiff' or 'png', got {disparity_format!r}")
    root = Path(folder)
    root.mkdir(parents=True, exist_ok=True)
    scale = sample.calibration.disparity_scale
    parts: dict[str, tuple[str, bytes]] = {
        "image": ("image.png", png_bytes(sample.image)),
        "disparity": (
            f"disparity.{disparity_format}",
            encode_disparity(sample.disparity, format=disparity_format, scale=scale),
        ),
        "calibration": (
            "calibration.json",
            _json(sample.calibration.model_dump(exclude_defaults=True)),
        ),
    }
    if sample.background is not None:
        parts["background"] = ("background.png", png_bytes(sample.background))
    if sample.mask is not None:
        parts["mask"] = ("mask.png", png_bytes(sample.mask.astype(np.uint8) * 255))
    if sample.truth is not None:
        truth = sample.truth.model_dump(mode="json", by_alias=True)
        truth["topology"] = sample.truth.topology.to_json_dict()
        parts["truth"] = ("truth.json", _json(truth))
    if sample.segments is not None:
        parts["segments"] = ("segments.png", png_bytes(sample.segments.astype(np.uint16)))
    written = {name for name, _ in parts.values()}
    for names in FILE_NAMES.values():
        for name in names:
            if name not in written and (root / name).is_file():
                (root / name).unlink()
    for name, data in parts.values():
        (root / name).write_bytes(data)
    return root


def stereo_calibration(station: StationCalibration) -> StereoCalibration:
    """A stored station's calibration as a stereo sample's.

    Parameters
    ----------
    station : StationCalibration
        A stored station's calibration; it needs ``baseline_m``.

    Returns
    -------
    StereoCalibration

    Raises
    ------
    InvalidCalibration
        The station has no baseline (an RGB-only station cannot take stereo samples),
        ``field="calibration.baseline_m"``.
    """
    if station.baseline_m is None:
        raise InvalidCalibration(
            "the station has no stereo baseline; stereo samples need baseline_m",
            field="calibration.baseline_m",
        )
    return StereoCalibration.model_validate(station.model_dump())


# ---------------------------------------------------------------------------------------------
# private helpers


def _check_sample(sample: StereoSample) -> None:
    """Every rule of the in-memory contract, naming the part that breaks it."""
    cal = sample.calibration
    if not isinstance(cal, StereoCalibration):
        raise TypeError(f"calibration must be a StereoCalibration, got {type(cal).__name__}")
    h, w = cal.height, cal.width
    _check_array(sample.image, "image", (h, w, 3), np.uint8)
    _check_array(sample.disparity, "disparity", (h, w), np.float32)
    d = sample.disparity
    finite = np.isfinite(d)
    if np.isinf(d).any() or (d[finite] <= 0).any():
        raise InvalidSample(
            "in memory, invalid disparities must be NaN and valid ones finite and > 0 "
            "(see clean_disparity)",
            field="disparity",
        )
    if not finite.any():
        raise InvalidSample("every disparity is invalid (0 or NaN)", field="disparity")
    if sample.background is None and sample.mask is None:
        raise InvalidSample(
            "a sample needs a background (background.png) or a mask (mask.png)",
            field="background",
        )
    if sample.background is not None:
        _check_array(sample.background, "background", (h, w, 3), np.uint8)
    if sample.mask is not None:
        _check_array(sample.mask, "mask", (h, w), np.bool_)
        if not sample.mask.any():
            raise EmptyMask("the mask has no harness pixel", field="mask")
    if sample.segments is not None:
        _check_array(sample.segments, "segments", (h, w), np.int32)
        if sample.truth is None:
            raise InvalidSample(
                "segments.png needs truth.json to say what it labels", field="truth"
            )
        labels = np.unique(sample.segments)
        k = len(sample.truth.segments)
        bad = labels[(labels < 0) | ((labels > k) & (labels != ATTACHMENT_LABEL))]
        if bad.size:
            raise InvalidSample(
                f"label {int(bad[0])} is neither 0, a segment label 1..{k} nor "
                f"{ATTACHMENT_LABEL} (attachment)",
                field="segments",
            )


def _check_array(values: Any, field: str, shape: tuple[int, ...], dtype: type[np.generic]) -> None:
    error = InvalidImage if field in ("image", "background", "mask") else InvalidSample
    if not isinstance(values, np.ndarray):
        raise error(f"{field} must be a NumPy array, got {type(values).__name__}", field=field)
    if values.shape != shape:
        raise error(
            f"{field} is {_size(values.shape)} but the calibration says {_size(shape)}",
            field=field,
        )
    if values.dtype != dtype:
        raise error(f"{field} must be {np.dtype(dtype)}, got {values.dtype}", field=field)


def _size(shape: tuple[int, ...]) -> str:
    """``(1024, 1216, 3)`` → ``"1216×1024 px × 3"`` (width × height, as cameras say)."""
    if len(shape) < 2:
        return f"shape {shape}"
    text = f"{shape[1]}×{shape[0]} px"
    return text + (f" × {shape[2]}" if len(shape) > 2 else "")


def _calibration(files: Mapping[str, bytes], given: StereoCalibration | None) -> StereoCalibration:
    if "calibration" in files:
        return _parse(StereoCalibration, files["calibration"], "calibration")
    if given is None:
        raise InvalidCalibration(
            "the sample has no calibration (calibration.json or a station's)", field="calibration"
        )
    if not isinstance(given, StereoCalibration):
        raise TypeError(f"calibration must be a StereoCalibration, got {type(given).__name__}")
    return given


def _parse(model: type[M], data: bytes, part: str) -> M:
    """Validate JSON bytes as ``model``; errors name ``part.field`` (``calibration.fx``)."""
    error = InvalidCalibration if part == "calibration" else InvalidSample
    raw = bytes(data)
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    try:
        return model.model_validate_json(raw)
    except ValidationError as exc:
        problems = []
        for e in exc.errors():
            loc = format_location(tuple(e["loc"]))
            msg = f"unknown field {e['loc'][-1]!r}" if e["type"] == "extra_forbidden" else e["msg"]
            problems.append((f"{part}.{loc}" if loc else part, str(msg)))
        first_field, first_message = problems[0]
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise error(first_message + more, field=first_field, problems=problems) from None


def _decode_segments(raw: bytes, max_pixels: int) -> NDArray[np.int32]:
    if not bytes(raw).startswith(PNG_MAGIC):
        raise InvalidSample("segments.png must be a PNG", field="segments")
    check_part_size(raw, "segments", max_pixels)
    decoded = cv2.imdecode(np.frombuffer(bytes(raw), np.uint8), cv2.IMREAD_UNCHANGED)
    if decoded is None or decoded.ndim != 2 or decoded.dtype not in (np.uint8, np.uint16):
        raise InvalidSample(
            "segments.png must be a single-channel 8- or 16-bit PNG", field="segments"
        )
    return decoded.astype(np.int32)


def _json(doc: Any) -> bytes:
    return (json.dumps(doc, indent=2) + "\n").encode("utf-8")
