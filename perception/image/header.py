"""What an encoded image says about its size, read from its header without decoding it.

A PNG of a few hundred kilobytes can decode to 20000×20000 pixels (an all-zero image deflates
about a thousandfold), so the size an image claims must be known before a decoder allocates
it. The readers here look only at the bytes that declare it:

* **PNG**: width and height of the ``IHDR`` chunk, which the format puts first
  (PNG specification §11.2.2); the first frame of an APNG is the same size.
* **JPEG**: the first start-of-frame marker (``SOF0``–``SOF15`` but ``DHT``, ``JPG``, ``DAC``;
  ITU T.81 §B.2.2), found by walking the marker segments by their lengths; a height of 0
  (given later by a ``DNL`` marker) counts as unknown.
* **TIFF** and BigTIFF: ``ImageWidth`` (256) and ``ImageLength`` (257) of every image file
  directory in the chain (TIFF 6.0 §2), summed, because a reader may return all the pages,
  and the most ``SamplesPerPixel`` (277) of any;
  at most :data:`MAX_TIFF_PAGES` directories are walked, and a chain that loops or goes on
  counts as unknown.
* **.npy** arrays: the header parsed by :mod:`numpy.lib.format` (shape, dtype, order) and
  where the data starts.

Each reader returns ``None`` for what it cannot read; the caller decides (see
:func:`perception.image.io.check_image_size`).
"""

from __future__ import annotations

import io
import math
import struct
from dataclasses import dataclass
from typing import Final

import numpy as np

__all__ = ["MAX_TIFF_PAGES", "ImageHeader", "NpyHeader", "read_header", "read_npy_header"]

#: Most TIFF image file directories walked; a longer chain is not sized (and so refused).
MAX_TIFF_PAGES: Final = 1024

_PNG_MAGIC: Final = b"\x89PNG\r\n\x1a\n"
_TIFF_MAGIC: Final = (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+")
_NPY_MAGIC: Final = b"\x93NUMPY"
# Start-of-frame markers: 0xC0–0xCF except DHT (C4), JPG (C8) and DAC (CC).
_JPEG_SOF: Final = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}
# Markers that stand alone (no length field): TEM, RST0–7, SOI.
_JPEG_STANDALONE: Final = frozenset({0x01, *range(0xD0, 0xD8), 0xD8})
_TIFF_WIDTH, _TIFF_LENGTH, _TIFF_SAMPLES = 256, 257, 277
_TIFF_SIZE_TAGS: Final = (_TIFF_WIDTH, _TIFF_LENGTH, _TIFF_SAMPLES)
# TIFF field type → (struct code, size) for the types a width or length may have.
_TIFF_INTEGER_TYPES: Final = {3: ("H", 2), 4: ("I", 4), 16: ("Q", 8)}


@dataclass(frozen=True, slots=True)
class ImageHeader:
    """The size an encoded image declares.

    Attributes
    ----------
    format : {"png", "jpeg", "tiff"}
    width, height : int
        Of the first image, in pixels.
    pixels : int
        Width × height summed over every image the file holds (TIFF pages; 1 image
        otherwise).
    samples : int
        Most samples per pixel of any image (TIFF's ``SamplesPerPixel``; 1 for PNG and
        JPEG, whose decoders give at most 4 channels anyway).
    """

    format: str
    width: int
    height: int
    pixels: int
    samples: int = 1


@dataclass(frozen=True, slots=True)
class NpyHeader:
    """What a ``.npy`` header declares, and how many data bytes follow it."""

    shape: tuple[int, ...]
    dtype: np.dtype[np.generic]
    data_bytes: int

    @property
    def declared_bytes(self) -> int:
        """Bytes the declared shape and dtype need (``math.prod``: no overflow).

        Returns
        -------
        int
        """
        return math.prod(self.shape) * self.dtype.itemsize


def read_header(raw: bytes) -> ImageHeader | None:
    """The size a PNG, JPEG or TIFF declares, or ``None`` (another format, or unreadable).

    Parameters
    ----------
    raw : bytes
        The encoded image; only its header bytes are looked at.

    Returns
    -------
    ImageHeader or None

    Examples
    --------
    >>> ihdr = struct.pack(">II5B", 20000, 20000, 1, 0, 0, 0, 0)
    >>> read_header(_PNG_MAGIC + struct.pack(">I", 13) + b"IHDR" + ihdr + b"\\0" * 4)
    ImageHeader(format='png', width=20000, height=20000, pixels=400000000, samples=1)
    """
    if raw.startswith(_PNG_MAGIC):
        size = _png_size(raw)
        return None if size is None else ImageHeader("png", *size, size[0] * size[1])
    if raw.startswith(b"\xff\xd8"):
        size = _jpeg_size(raw)
        return None if size is None else ImageHeader("jpeg", *size, size[0] * size[1])
    if raw[:4] in _TIFF_MAGIC:
        pages = _tiff_sizes(raw)
        if not pages:
            return None
        pixels = sum(w * h for w, h, _ in pages)
        return ImageHeader("tiff", *pages[0][:2], pixels, max(n for _, _, n in pages))
    return None


def read_npy_header(raw: bytes) -> NpyHeader | None:
    """The shape and dtype a ``.npy`` file declares, or ``None`` where the header is broken.

    Parameters
    ----------
    raw : bytes
        The whole file (starting ``\\x93NUMPY``).

    Returns
    -------
    NpyHeader or None
        ``None`` for a broken or unknown-version header (numpy's own reader refuses it).
    """
    stream = io.BytesIO(raw)
    try:
        version = np.lib.format.read_magic(stream)
        if version == (1, 0):
            shape, _, dtype = np.lib.format.read_array_header_1_0(stream)
        elif version in ((2, 0), (3, 0)):
            shape, _, dtype = np.lib.format.read_array_header_2_0(stream)
        else:
            return None
    except (ValueError, OSError, SyntaxError, TypeError):
        return None
    return NpyHeader(tuple(int(n) for n in shape), dtype, len(raw) - stream.tell())


def _png_size(raw: bytes) -> tuple[int, int] | None:
    if len(raw) < 24 or raw[12:16] != b"IHDR":
        return None
    width, height = struct.unpack(">II", raw[16:24])
    return (width, height) if width and height else None


def _jpeg_size(raw: bytes) -> tuple[int, int] | None:
    pos, end = 2, len(raw)
    while pos + 4 <= end:
        if raw[pos] != 0xFF:
            return None
        marker = raw[pos + 1]
        if marker == 0xFF:  # fill byte before a marker
            pos += 1
            continue
        if marker in _JPEG_STANDALONE:
            pos += 2
            continue
        if marker in (0xD9, 0xDA):  # end of image, start of scan: no frame header before
            return None
        (length,) = struct.unpack(">H", raw[pos + 2 : pos + 4])
        if length < 2:
            return None
        if marker in _JPEG_SOF:
            if pos + 9 > end:
                return None
            height, width = struct.unpack(">HH", raw[pos + 5 : pos + 9])
            return (width, height) if width and height else None
        pos += 2 + length
    return None


def _tiff_sizes(raw: bytes) -> list[tuple[int, int, int]] | None:
    """``(width, height, samples)`` of every directory in the chain; ``None`` if any is
    unreadable."""
    order = "<" if raw[:2] == b"II" else ">"
    big = raw[2:4] in (b"+\x00", b"\x00+")
    count_code, offset_code, entry_size = ("Q", "Q", 20) if big else ("H", "I", 12)
    count_size, offset_size = struct.calcsize(count_code), struct.calcsize(offset_code)
    first = 8 if big else 4
    (offset,) = _unpack(order + offset_code, raw, first)
    sizes: list[tuple[int, int, int]] = []
    seen: set[int] = set()
    while offset:
        if offset in seen or len(sizes) >= MAX_TIFF_PAGES:
            return None
        seen.add(offset)
        (count,) = _unpack(order + count_code, raw, offset)
        entries = offset + count_size
        if count is None or entries + count * entry_size + offset_size > len(raw):
            return None
        found: dict[int, int] = {}
        for k in range(count):
            at = entries + k * entry_size
            tag, kind = struct.unpack(order + "HH", raw[at : at + 4])
            if tag in _TIFF_SIZE_TAGS and kind in _TIFF_INTEGER_TYPES:
                code, _ = _TIFF_INTEGER_TYPES[kind]
                value_at = at + 4 + (8 if big else 4)  # after tag, type and value count
                (found[tag],) = struct.unpack(
                    order + code, raw[value_at : value_at + struct.calcsize(code)]
                )
        width, height = found.get(_TIFF_WIDTH, 0), found.get(_TIFF_LENGTH, 0)
        if not width or not height:
            return None
        sizes.append((width, height, found.get(_TIFF_SAMPLES, 1)))
        (offset,) = _unpack(order + offset_code, raw, entries + count * entry_size)
    return sizes


def _unpack(code: str, raw: bytes, at: int) -> tuple[int | None]:
    size = struct.calcsize(code)
    if at < 0 or at + size > len(raw):
        return (None,)
    return struct.unpack(code, raw[at : at + size])  # type: ignore[return-value]
