"""The disparity file of a stereo sample: a float32 TIFF or a 16-bit PNG ([Topo23]_ §III).

Kept apart from the sample contract (:mod:`perception.stereo.sample`) because it is a file format
of its own — the Nerian cameras' 16-bit fixed point (``d = value · scale``) beside a float TIFF —
and the size check every image part of a sample shares (:func:`check_part_size`).

References
----------
.. [Topo23] "Topology Matching of Branched Deformable Linear Objects" (our copy names no
   authors or venue: ``shared/seeds/001_c22d32d606564ae4.txt``).
"""

from __future__ import annotations

import io
from typing import Any, Final, Literal

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from perception.image.io import DEFAULT_MAX_PIXELS, check_image_size
from perception.stereo.depth import clean_disparity
from perception.stereo.problems import InvalidSample
from schemas.sample import DEFAULT_DISPARITY_SCALE

__all__ = ["check_part_size", "decode_disparity", "encode_disparity", "png_bytes"]

TIFF_MAGIC: Final = (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+")
PNG_MAGIC: Final = b"\x89PNG\r\n\x1a\n"


def decode_disparity(
    data: bytes, *, scale: float = DEFAULT_DISPARITY_SCALE, max_pixels: int = DEFAULT_MAX_PIXELS
) -> NDArray[np.float32]:
    """Decode a float TIFF or a 16-bit PNG disparity map into float32 pixels, NaN = invalid.

    The format is told from the content: a TIFF must hold floats (its values are pixels); a
    PNG must be 16-bit single channel, ``d = value · scale``. Zero, negative and non-finite
    values become NaN (:func:`perception.stereo.depth.clean_disparity`).

    Parameters
    ----------
    data : bytes
        The file's content.
    scale : float
        Pixels per unit of a PNG (Nerian's 1/16 by default); a TIFF ignores it.
    max_pixels : int, optional
        Most pixels the map may declare (over every TIFF page), checked before decoding.

    Returns
    -------
    (H, W) ndarray of float32
        Pixels, NaN = invalid.

    Raises
    ------
    InvalidSample
        Neither format, undecodable, or not a single-channel map (``field="disparity"``).
    ImageTooLarge
        The header declares more than ``max_pixels``.
    """
    raw = bytes(data)
    if not raw:
        raise InvalidSample("the disparity file is empty", field="disparity")
    if raw[:4] in TIFF_MAGIC or raw.startswith(PNG_MAGIC):
        check_part_size(raw, "disparity", max_pixels)
    if raw[:4] in TIFF_MAGIC:
        values = _decode_tiff(raw)
    elif raw.startswith(PNG_MAGIC):
        decoded = cv2.imdecode(np.frombuffer(raw, np.uint8), cv2.IMREAD_UNCHANGED)
        if decoded is None:
            raise InvalidSample("cannot decode the disparity PNG", field="disparity")
        if decoded.dtype != np.uint16 or decoded.ndim != 2:
            raise InvalidSample(
                "a PNG disparity must be 16-bit single channel (value × disparity_scale = px), "
                f"got {decoded.dtype} with shape {decoded.shape}",
                field="disparity",
            )
        values = decoded.astype(np.float32) * np.float32(scale)
        values[decoded == 0] = np.nan
    else:
        raise InvalidSample(
            "the disparity must be a float32 TIFF or a 16-bit PNG", field="disparity"
        )
    return clean_disparity(values)


def encode_disparity(
    disparity: ArrayLike,
    *,
    format: Literal["tiff", "png"] = "tiff",
    scale: float = DEFAULT_DISPARITY_SCALE,
) -> bytes:
    """The bytes of ``disparity.tiff`` (float32, NaN kept) or ``disparity.png`` (16-bit).

    PNG values are ``round(d / scale)``, invalid pixels 0; a valid disparity below half a
    unit is written as 1 so it stays valid.

    Parameters
    ----------
    disparity : (H, W) array_like of float
        Pixels; any invalid marker (0, negative, non-finite).
    format : {"tiff", "png"}
        The file format.
    scale : float
        Pixels per PNG unit.

    Returns
    -------
    bytes
        The file's content.

    Raises
    ------
    InvalidSample
        A disparity beyond the 16-bit range at ``scale`` (65535 · scale px).
    """
    values = clean_disparity(disparity)
    if format == "tiff":
        import tifffile

        buffer = io.BytesIO()
        tifffile.imwrite(buffer, values, photometric="minisblack")
        return buffer.getvalue()
    if format != "png":
        raise ValueError(f"format must be 'tiff' or 'png', got {format!r}")
    valid = np.isfinite(values)
    units = np.zeros(values.shape, np.float64)
    units[valid] = np.rint(values[valid] / scale)
    if valid.any() and units.max() > 65535:
        raise InvalidSample(
            f"disparity {float(np.nanmax(values)):.1f} px exceeds the 16-bit PNG range "
            f"{65535 * scale:.1f} px at disparity_scale {scale}",
            field="disparity",
        )
    units[valid] = np.maximum(units[valid], 1)
    return png_bytes(units.astype(np.uint16))


def _decode_tiff(raw: bytes) -> NDArray[np.float32]:
    import tifffile

    try:
        values = np.asarray(tifffile.imread(io.BytesIO(raw)))
    except Exception as exc:  # tifffile raises many kinds on broken files
        raise InvalidSample(f"cannot decode the disparity TIFF: {exc}", field="disparity") from None
    if values.ndim == 3 and values.shape[-1] == 1:
        values = values[..., 0]
    if values.ndim != 2:
        raise InvalidSample(
            f"a disparity TIFF must hold one (H, W) page, got shape {values.shape}",
            field="disparity",
        )
    if not np.issubdtype(values.dtype, np.floating):
        raise InvalidSample(
            f"a disparity TIFF must be float32 pixels, got {values.dtype} "
            "(16-bit fixed point belongs in disparity.png)",
            field="disparity",
        )
    return values.astype(np.float32, copy=False)


def check_part_size(data: bytes, part: str, max_pixels: int) -> None:
    """The header check of :func:`perception.image.io.check_image_size`; a header that
    cannot be read is left to the part's decoder to refuse in its own words."""
    check_image_size(bytes(data), max_pixels=max_pixels, field=part, require_header=False)


def png_bytes(array: NDArray[Any]) -> bytes:
    ok, encoded = cv2.imencode(".png", array)
    if not ok:  # pragma: no cover - OpenCV encodes every uint8/uint16 array
        raise RuntimeError("OpenCV could not encode a PNG")
    return encoded.tobytes()
