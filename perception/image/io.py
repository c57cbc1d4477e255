"""Reading images and masks: bytes or files → checked NumPy arrays.

Every pipeline of Loom starts from a colour image and a cable mask. This module turns what a
caller sends (a path, or the bytes of an upload) into

* a colour image: ``(H, W, 3) uint8`` in OpenCV's **BGR** order, as the shared data sets
  (``LOOM_DATA``, see its README) and the CVF-DLO code expect, with the JPEG EXIF
  orientation applied;
* a mask: ``(H, W) bool``, ``True`` on the cable, from binary, soft (probability) or
  colour-coded label images, 8- or 16-bit, grey, colour or palette PNG.

Broken input is refused with :class:`InvalidImage` (HTTP 422) whose ``field`` names the input,
never with ``None`` or an OpenCV assertion.

Size limit
----------
Every reader takes ``max_pixels`` (default :data:`DEFAULT_MAX_PIXELS`, 40 megapixels, the
service's ``LOOM_MAX_PIXELS``) and checks it against the size the file *declares*
(:mod:`perception.image.header`: PNG ``IHDR``, JPEG start of frame, TIFF directories, the
``.npy`` header) before anything is decoded, so a small file that would decode to gigabytes
is refused with :class:`ImageTooLarge` (HTTP 413) at the cost of reading a few bytes. An image
whose size cannot be read from its header (a format other than PNG, JPEG or TIFF) is refused,
and a ``.npy`` header must declare a 2-D (or ``(H, W, 1|3|4)``) numeric array whose data the
file actually holds.

Thresholds
----------
A mask pixel is foreground where its 8-bit value is **at or above** the level:

* ``soft=False`` (ordinary binary masks, 0/255): level :data:`BINARY_LEVEL` = 127;
* ``soft=True`` (DeepLabv3+ probability masks, 0–255 for 0–1): level :data:`SOFT_LEVEL` = 31,
  the level the CVF-DLO authors apply to their ResNet-101 masks (their ``run_test_BWH.py``:
  ``TH = 31``; ``mask_img[mask_img < mask_th] = 0``).

How the 8-bit value is obtained:

* 16-bit images are scaled to 8 bits (``round(v / 257)``, so 65535 → 255);
* a binary (``soft=False``) integer mask whose values are all 0 or 1 (a label map saved
  without scaling, e.g. the SBHC ``S1`` ``.npy`` files) is read as 1 = foreground when no
  explicit ``threshold`` is given (level 127 would make it empty); instance-id maps with ids
  1..N (SBHC ``S2``, ``S3``) need ``threshold=1``;
* colour images: the largest of B, G, R (so any bright colour counts; colour-coded instance
  labels such as the EWD ``test_labels`` need ``threshold=1``: any non-black pixel); pixels with
  alpha 0 are background;
* palette PNGs: the palette **index**, foreground where it is > 0, whatever ``soft`` and
  ``threshold`` say (OpenCV expands palettes to colours; the index is recovered from the
  ``PLTE`` chunk);
* float arrays must hold probabilities in [0, 1]; the level is divided by 255.
"""

from __future__ import annotations

import os
import struct
from pathlib import Path
from typing import Final

import cv2
import numpy as np
from numpy.typing import NDArray

from perception.image.header import ImageHeader, read_header, read_npy_header
from schemas.errors import LoomError

__all__ = [
    "BINARY_LEVEL",
    "DEFAULT_MAX_PIXELS",
    "SOFT_LEVEL",
    "EmptyMask",
    "ImageSource",
    "ImageTooLarge",
    "InvalidImage",
    "as_bgr",
    "binarize",
    "check_image_size",
    "read_image",
    "read_mask",
]

#: Default level of ordinary binary masks (8-bit value ≥ 127 is foreground).
BINARY_LEVEL: Final = 127
#: Default level of soft (probability) masks: the CVF-DLO authors' 31 of 255.
SOFT_LEVEL: Final = 31

#: Largest image (width × height) the readers decode unless told otherwise: 40 megapixels,
#: the default of the service's ``LOOM_MAX_PIXELS``.
DEFAULT_MAX_PIXELS: Final = 40_000_000

#: A file path or the encoded bytes of an image.
ImageSource = str | os.PathLike[str] | bytes | bytearray | memoryview

_PNG_MAGIC: Final = b"\x89PNG\r\n\x1a\n"


class InvalidImage(LoomError):
    """An image or mask that cannot be decoded or does not fit the other inputs."""

    status = 422
    title = "Invalid image"


class EmptyMask(InvalidImage):
    """A mask with no foreground pixel: there is no cable to see."""

    title = "Empty mask"


class ImageTooLarge(InvalidImage):
    """An image whose declared size is above the pixel limit: refused before decoding."""

    status = 413
    title = "Image too large"


def check_image_size(
    raw: bytes,
    *,
    max_pixels: int = DEFAULT_MAX_PIXELS,
    field: str = "image",
    require_header: bool = True,
) -> ImageHeader | None:
    """Refuse an encoded image whose header declares more than ``max_pixels``.

    Parameters
    ----------
    raw : bytes
        A PNG, JPEG or TIFF file; only its header is read.
    max_pixels : int, optional
        Most pixels (width × height, summed over TIFF pages) accepted.
    field : str, optional
        Name of the input, used in error messages.
    require_header : bool, optional
        Refuse input without a readable PNG, JPEG or TIFF header (the default), or return
        ``None`` for it, leaving the refusal to the reader of its format (``.npy``, JSON).

    Returns
    -------
    ImageHeader or None
        The declared size; ``None`` only without ``require_header``.

    Raises
    ------
    ImageTooLarge
        More than ``max_pixels``, or a TIFF with more than 4 samples per pixel.
    InvalidImage
        With ``require_header``, no readable PNG, JPEG or TIFF header: the size cannot be
        known before decoding.

    Examples
    --------
    >>> ok, png = cv2.imencode(".png", np.zeros((30, 40), np.uint8))
    >>> check_image_size(png.tobytes()).pixels
    1200
    >>> try:
    ...     check_image_size(png.tobytes(), max_pixels=1000)
    ... except ImageTooLarge as exc:
    ...     print(exc.status, exc)
    413 image: image is 40×30 px (1,200 pixels), above the limit of 1,000 pixels
    """
    header = read_header(raw)
    if header is None and not require_header:
        return None
    if header is None:
        raise InvalidImage(
            f"cannot read the size of {field} from its header ({len(raw):,} bytes starting "
            f"{raw[:8]!r}): send a PNG, JPEG or TIFF image",
            field=field,
        )
    if header.pixels > max_pixels:
        pages = " over all its pages" if header.pixels != header.width * header.height else ""
        raise ImageTooLarge(
            f"{field} is {header.width}×{header.height} px ({header.pixels:,} pixels{pages}), "
            f"above the limit of {max_pixels:,} pixels",
            field=field,
        )
    if header.samples > 4:
        raise ImageTooLarge(
            f"{field} has {header.samples} samples per pixel; at most 4 are read", field=field
        )
    return header


def read_image(
    source: ImageSource, *, field: str = "image", max_pixels: int = DEFAULT_MAX_PIXELS
) -> NDArray[np.uint8]:
    """Decode a colour image into ``(H, W, 3) uint8`` BGR.

    Parameters
    ----------
    source : str, os.PathLike or bytes
        A file path or the encoded bytes (PNG, JPEG, TIFF, … whatever OpenCV reads).
    field : str, optional
        Name of the input, used in error messages (``field`` of the :class:`InvalidImage`).
    max_pixels : int, optional
        Most pixels accepted, checked from the header before decoding.

    Returns
    -------
    image : (H, W, 3) ndarray of uint8
        BGR. Grey images are repeated into three channels, alpha is dropped, 16-bit images
        are scaled to 8 bits, palettes are expanded, and the EXIF orientation of JPEGs is
        applied (OpenCV's default colour flag; ``IMREAD_UNCHANGED`` would ignore it, which is
        what rotates SBHC ``S2/img8.jpg`` by 90° against its ground truth).

    Raises
    ------
    InvalidImage
        The file is missing or unreadable, or the bytes are not a PNG, JPEG or TIFF image
        OpenCV can decode.
    ImageTooLarge
        The header declares more than ``max_pixels``.

    Examples
    --------
    >>> ok, png = cv2.imencode(".png", np.zeros((2, 3), np.uint8))
    >>> read_image(png.tobytes()).shape
    (2, 3, 3)
    """
    data = _load_bytes(source, field=field)
    check_image_size(data.tobytes(), max_pixels=max_pixels, field=field)
    image = cv2.imdecode(data, cv2.IMREAD_COLOR)
    if image is None:
        raise InvalidImage(f"cannot decode {_describe(source)} as an image", field=field)
    return np.ascontiguousarray(image, dtype=np.uint8)


def read_mask(
    source: ImageSource,
    *,
    soft: bool = False,
    threshold: int | None = None,
    field: str = "mask",
    max_pixels: int = DEFAULT_MAX_PIXELS,
) -> NDArray[np.bool_]:
    """Decode a mask image and threshold it (see the module notes for the rule).

    Parameters
    ----------
    source : str, os.PathLike or bytes
        A file path, the encoded bytes of an image, or a ``.npy`` file (label maps).
    soft : bool, optional
        ``True`` for probability masks (default level 31), ``False`` for binary masks
        (default level 127).
    threshold : int, optional
        8-bit level at or above which a pixel is foreground, overriding the default.
    field : str, optional
        Name of the input, used in error messages.
    max_pixels : int, optional
        Most pixels accepted, checked from the header (or the ``.npy`` header) before
        decoding.

    Returns
    -------
    mask : (H, W) ndarray of bool
        ``True`` on the cable. May be all ``False``; :func:`perception.image.masks.given_mask`
        decides what an empty mask means.

    Raises
    ------
    InvalidImage
        Unreadable or undecodable input, or an array that is not a 2-D or colour image.
    ImageTooLarge
        The header declares more than ``max_pixels``.
    """
    data = _load_bytes(source, field=field)
    raw = data.tobytes()
    if raw.startswith(b"\x93NUMPY"):
        values = _load_npy(raw, max_pixels=max_pixels, field=field)
        return binarize(values, soft=soft, threshold=threshold, field=field)
    check_image_size(raw, max_pixels=max_pixels, field=field)
    if _png_colour_type(raw) == 3:
        return _palette_foreground(data, raw, field=field)
    # PNG keeps 16 bits and alpha with IMREAD_UNCHANGED (PNG carries no EXIF rotation in
    # practice); everything else goes through ANYDEPTH|ANYCOLOR, which keeps 16 bits and
    # applies the EXIF orientation of JPEGs.
    flag = (
        cv2.IMREAD_UNCHANGED
        if raw.startswith(_PNG_MAGIC)
        else cv2.IMREAD_ANYDEPTH | cv2.IMREAD_ANYCOLOR
    )
    decoded = cv2.imdecode(data, flag)
    if decoded is None:
        raise InvalidImage(f"cannot decode {_describe(source)} as an image", field=field)
    values = np.asarray(decoded)
    return binarize(values, soft=soft, threshold=threshold, field=field)


def binarize(
    values: NDArray[np.generic],
    *,
    soft: bool = False,
    threshold: int | None = None,
    field: str = "mask",
) -> NDArray[np.bool_]:
    """Threshold a decoded mask array (rule in the module notes).

    Parameters
    ----------
    values : (H, W), (H, W, 3) or (H, W, 4) ndarray
        bool, unsigned 8- or 16-bit integers, other integers within 0–255, or floats in [0, 1].
        Colour channels are BGR(A).
    soft : bool, optional
        Probability mask (default level 31) rather than binary (127).
    threshold : int, optional
        8-bit level, 0–255, at or above which a pixel is foreground.
    field : str, optional
        Name of the input, used in error messages.

    Returns
    -------
    mask : (H, W) ndarray of bool

    Examples
    --------
    >>> binarize(np.array([[0, 30, 31, 255]], np.uint8), soft=True)
    array([[False, False,  True,  True]])
    """
    level = (SOFT_LEVEL if soft else BINARY_LEVEL) if threshold is None else int(threshold)
    if not 0 <= level <= 255:
        raise ValueError(f"threshold must be within 0..255, got {threshold!r}")
    arr = np.asarray(values)
    if arr.ndim == 3 and arr.shape[2] in (3, 4):
        alpha = arr[..., 3] if arr.shape[2] == 4 else None
        grey = arr[..., :3].max(axis=2)
        if alpha is not None:
            grey = np.where(alpha > 0, grey, 0).astype(grey.dtype)
        arr = grey
    elif arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[..., 0]
    if arr.ndim != 2 or 0 in arr.shape:
        raise InvalidImage(
            f"a mask must be a non-empty (H, W) or (H, W, 3|4) array, got shape {arr.shape}",
            field=field,
        )
    if arr.dtype == np.bool_:
        return arr.copy()
    if np.issubdtype(arr.dtype, np.floating):
        if not np.isfinite(arr).all() or arr.min() < 0 or arr.max() > 1:
            raise InvalidImage("a float mask must hold probabilities within [0, 1]", field=field)
        return np.asarray(arr >= level / 255.0)
    if not np.issubdtype(arr.dtype, np.integer):
        raise InvalidImage(f"unsupported mask dtype {arr.dtype}", field=field)
    lo, hi = int(arr.min()), int(arr.max())
    if lo < 0:
        raise InvalidImage("a mask cannot hold negative values", field=field)
    if hi <= 1 and not soft and threshold is None:
        return np.asarray(arr == 1)
    if arr.dtype == np.uint16:
        arr = ((arr.astype(np.uint32) + 128) // 257).astype(np.uint8)
    elif hi > 255:
        raise InvalidImage(
            f"an integer mask of dtype {arr.dtype} must hold 8-bit values, got maximum {hi}",
            field=field,
        )
    return np.asarray(arr >= level)


def as_bgr(image: NDArray[np.generic], *, field: str = "image") -> NDArray[np.uint8]:
    """Check an in-memory image and bring it to ``(H, W, 3) uint8`` BGR.

    Grey ``(H, W)`` images are repeated, a fourth (alpha) channel is dropped, 16-bit images
    are scaled to 8 bits (as OpenCV's default decoder does), float images must lie in [0, 1].

    Parameters
    ----------
    image : (H, W), (H, W, 3) or (H, W, 4) ndarray
        Grey, BGR or BGRA; uint8, uint16 or float in [0, 1].
    field : str, optional
        Name of the input in error messages.

    Returns
    -------
    (H, W, 3) ndarray of uint8

    Raises
    ------
    InvalidImage
        Any other shape or dtype.
    """
    arr = np.asarray(image)
    if arr.ndim == 2:
        arr = np.repeat(arr[..., None], 3, axis=2)
    elif arr.ndim == 3 and arr.shape[2] == 4:
        arr = arr[..., :3]
    elif arr.ndim == 3 and arr.shape[2] == 1:
        arr = np.repeat(arr, 3, axis=2)
    if arr.ndim != 3 or arr.shape[2] != 3 or 0 in arr.shape:
        raise InvalidImage(
            f"an image must be (H, W), (H, W, 3) or (H, W, 4), got shape {np.shape(image)}",
            field=field,
        )
    if arr.dtype == np.uint8:
        return np.ascontiguousarray(arr)
    if arr.dtype == np.uint16:
        return np.ascontiguousarray(((arr.astype(np.uint32) + 128) // 257).astype(np.uint8))
    if np.issubdtype(arr.dtype, np.floating):
        if not np.isfinite(arr).all() or arr.min() < 0 or arr.max() > 1:
            raise InvalidImage("a float image must hold values within [0, 1]", field=field)
        return np.ascontiguousarray(np.rint(arr * 255).astype(np.uint8))
    raise InvalidImage(f"unsupported image dtype {arr.dtype}", field=field)


# ---------------------------------------------------------------------------------------------
# private helpers


def _load_bytes(source: ImageSource, *, field: str) -> NDArray[np.uint8]:
    """The encoded bytes of ``source`` as a 1-D uint8 array (what ``cv2.imdecode`` wants)."""
    if isinstance(source, bytes | bytearray | memoryview):
        raw = bytes(source)
    elif isinstance(source, str | os.PathLike):
        path = Path(source)
        try:
            raw = path.read_bytes()
        except FileNotFoundError:
            raise InvalidImage(f"no such file: {path}", field=field) from None
        except OSError as exc:
            raise InvalidImage(f"cannot read {path}: {exc.strerror or exc}", field=field) from exc
    else:
        raise TypeError(f"{field} must be a path or bytes, got {type(source).__name__}")
    if not raw:
        what = "the file" if isinstance(source, bytes | bytearray | memoryview) else str(source)
        raise InvalidImage(f"{what} is empty (0 bytes)", field=field)
    return np.frombuffer(raw, dtype=np.uint8)


def _describe(source: ImageSource) -> str:
    if isinstance(source, bytes | bytearray | memoryview):
        return f"{len(bytes(source))} bytes"
    return str(source)


def _load_npy(raw: bytes, *, max_pixels: int, field: str) -> NDArray[np.generic]:
    """``np.load`` once the header has been checked against the limit and the file's size."""
    import io

    header = read_npy_header(raw)
    if header is None:
        raise InvalidImage("cannot read the .npy header", field=field)
    shape, dtype = header.shape, header.dtype
    if dtype.kind not in "biuf" or dtype.fields is not None or dtype.subdtype is not None:
        raise InvalidImage(f"a .npy mask must hold numbers, not {dtype}", field=field)
    if len(shape) not in (2, 3) or (len(shape) == 3 and shape[2] not in (1, 3, 4)):
        raise InvalidImage(
            f"a .npy mask must be (H, W) or (H, W, 1|3|4), got shape {shape}", field=field
        )
    if shape[0] * shape[1] > max_pixels:
        raise ImageTooLarge(
            f"{field} is {shape[1]}×{shape[0]} px ({shape[0] * shape[1]:,} pixels), above the "
            f"limit of {max_pixels:,} pixels",
            field=field,
        )
    if header.data_bytes < header.declared_bytes:
        raise InvalidImage(
            f"the .npy header declares {shape} of {dtype} ({header.declared_bytes:,} bytes) but "
            f"the file holds {header.data_bytes:,} bytes of data",
            field=field,
        )
    try:
        values = np.load(io.BytesIO(raw), allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise InvalidImage(f"cannot read the .npy array: {exc}", field=field) from exc
    return np.asarray(values)


def _png_chunks(raw: bytes) -> list[tuple[bytes, bytes]]:
    """The ``(type, data)`` chunks of a PNG up to its first IDAT (no decompression)."""
    chunks: list[tuple[bytes, bytes]] = []
    pos = len(_PNG_MAGIC)
    while pos + 8 <= len(raw):
        (length,) = struct.unpack(">I", raw[pos : pos + 4])
        kind = raw[pos + 4 : pos + 8]
        chunks.append((kind, raw[pos + 8 : pos + 8 + length]))
        if kind in (b"IDAT", b"IEND"):
            break
        pos += 12 + length
    return chunks


def _png_colour_type(raw: bytes) -> int | None:
    """The IHDR colour type of a PNG (3 = palette), or ``None`` for anything else."""
    if not raw.startswith(_PNG_MAGIC) or len(raw) < 26 or raw[12:16] != b"IHDR":
        return None
    return raw[25]


def _palette_foreground(data: NDArray[np.uint8], raw: bytes, *, field: str) -> NDArray[np.bool_]:
    """Foreground = palette index > 0, recovered from the colours OpenCV expands to.

    A pixel belongs to index 0 exactly when its colour equals palette entry 0 (entries that
    repeat entry 0's colour cannot be told apart and count as background).
    """
    palette = next((body for kind, body in _png_chunks(raw) if kind == b"PLTE"), None)
    if palette is None or len(palette) < 3 or len(palette) % 3:
        raise InvalidImage("palette PNG without a valid PLTE chunk", field=field)
    image = cv2.imdecode(data, cv2.IMREAD_COLOR)
    if image is None:
        raise InvalidImage("cannot decode the palette PNG", field=field)
    r, g, b = palette[0], palette[1], palette[2]
    background = np.array([b, g, r], dtype=np.uint8)
    return np.asarray((image != background).any(axis=2))
