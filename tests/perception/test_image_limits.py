"""The pixel limit: sizes read from headers and refused before anything is decoded."""

from __future__ import annotations

import contextlib
import io
import math
import struct
import tracemalloc
import zlib
from collections.abc import Callable

import cv2
import numpy as np
import pytest
import tifffile

from perception.image.header import read_header, read_npy_header
from perception.image.io import (
    DEFAULT_MAX_PIXELS,
    ImageTooLarge,
    InvalidImage,
    check_image_size,
    read_image,
    read_mask,
)
from perception.image.masks import given_mask
from perception.stereo.sample import decode_disparity, read_sample_files

#: Well above what a header check needs and far below what decoding a bomb allocates.
HEADER_ONLY_BYTES = 16 * 1024 * 1024


def _chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))


def bomb_png(width: int = 20000, height: int = 20000) -> bytes:
    """A valid 1-bit all-zero PNG: a few hundred KB that decode to width × height pixels."""
    ihdr = struct.pack(">IIBBBBB", width, height, 1, 0, 0, 0, 0)
    row = b"\x00" * (1 + (width + 7) // 8)  # filter byte 0, then the packed bits
    packer = zlib.compressobj(9)
    data = b"".join(packer.compress(row) for _ in range(height)) + packer.flush()
    return (
        b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", data) + _chunk(b"IEND", b"")
    )


def jpeg_header(width: int, height: int) -> bytes:
    """SOI, an APP0 segment and a baseline SOF0 declaring ``width × height`` (no scan)."""
    app0 = b"\xff\xe0" + struct.pack(">H", 16) + b"JFIF\x00\x01\x01\x00\x00\x01\x00\x01\x00\x00"
    sof = b"\xff\xc0" + struct.pack(">HBHHB", 11, 8, height, width, 1) + b"\x01\x11\x00"
    return b"\xff\xd8" + app0 + sof + b"\xff\xd9"


def tiff_header(width: int, height: int, *, order: str = "<") -> bytes:
    """A classic TIFF whose one directory declares ``width × height`` (LONG values)."""
    magic = b"II*\x00" if order == "<" else b"MM\x00*"
    entries = [(256, 4, 1, width), (257, 4, 1, height), (258, 3, 1, 8)]
    ifd = struct.pack(order + "H", len(entries))
    for tag, kind, count, value in entries:
        packed = struct.pack(order + ("I" if kind == 4 else "H"), value).ljust(4, b"\x00")
        ifd += struct.pack(order + "HHI", tag, kind, count) + packed
    return magic + struct.pack(order + "I", 8) + ifd + struct.pack(order + "I", 0)


def lying_npy(shape: tuple[int, ...] = (10**6, 10**6)) -> bytes:
    """A 154-byte .npy file whose header claims ``shape`` of uint8 (10¹² values) and no data."""
    header = repr({"descr": "|u1", "fortran_order": False, "shape": shape}).encode()
    header += b" " * (118 - len(header)) + b"\n"
    raw = b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header
    return raw + b"\x00" * (154 - len(raw))


def _peak_bytes(call: Callable[[], object]) -> int:
    tracemalloc.start()
    with contextlib.suppress(InvalidImage):
        call()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak


@pytest.fixture(scope="module")
def bomb() -> bytes:
    return bomb_png()


def test_the_bomb_is_small_and_would_decode_to_400_megapixels(bomb: bytes) -> None:
    assert len(bomb) < 1_000_000
    header = read_header(bomb)
    assert header is not None and (header.width, header.height) == (20000, 20000)
    assert header.pixels == 400_000_000 > DEFAULT_MAX_PIXELS


@pytest.mark.parametrize(
    "read",
    [
        lambda raw: read_image(raw, field="image"),
        lambda raw: read_mask(raw, field="image"),
        lambda raw: given_mask(raw, field="image"),
    ],
    ids=["read_image", "read_mask", "given_mask"],
)
def test_a_png_bomb_is_refused_by_default_without_decoding(
    bomb: bytes, read: Callable[[bytes], object]
) -> None:
    with pytest.raises(ImageTooLarge, match=r"20000×20000 px .*above the limit") as caught:
        read(bomb)
    assert caught.value.status == 413 and caught.value.field == "image"
    assert _peak_bytes(lambda: read(bomb)) < HEADER_ONLY_BYTES


def test_the_limit_is_a_parameter() -> None:
    _, png = cv2.imencode(".png", np.zeros((30, 40), np.uint8))
    raw = png.tobytes()
    assert read_image(raw, max_pixels=1200).shape == (30, 40, 3)
    with pytest.raises(ImageTooLarge, match="1,200 pixels"):
        read_image(raw, max_pixels=1199, field="background")
    with pytest.raises(ImageTooLarge) as caught:
        read_mask(raw, max_pixels=1199, field="mask")
    assert caught.value.field == "mask"


@pytest.mark.parametrize("order", ["<", ">"])
def test_jpeg_and_tiff_headers_are_sized_without_decoding(order: str) -> None:
    for raw in (jpeg_header(30000, 20000), tiff_header(30000, 20000, order=order)):
        header = read_header(raw)
        assert header is not None and (header.width, header.height) == (30000, 20000)
        with pytest.raises(ImageTooLarge, match="30000×20000"):
            read_image(raw)


@pytest.mark.parametrize("ext", [".png", ".jpg", ".tiff"])
def test_encoded_images_report_their_true_size(ext: str) -> None:
    _, data = cv2.imencode(ext, np.zeros((37, 53, 3), np.uint8))
    header = check_image_size(data.tobytes())
    assert header is not None and (header.width, header.height) == (53, 37)


def test_tiff_pages_are_summed() -> None:
    buffer = io.BytesIO()
    with tifffile.TiffWriter(buffer) as tif:
        for _ in range(3):
            tif.write(np.zeros((20, 30), np.float32), photometric="minisblack")
    header = read_header(buffer.getvalue())
    assert header is not None and header.pixels == 3 * 600
    with pytest.raises(ImageTooLarge, match="over all its pages"):
        check_image_size(buffer.getvalue(), max_pixels=1000)


def test_a_format_whose_size_cannot_be_read_is_refused() -> None:
    _, bmp = cv2.imencode(".bmp", np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(InvalidImage, match="send a PNG, JPEG or TIFF"):
        read_image(bmp.tobytes())
    assert check_image_size(bmp.tobytes(), require_header=False) is None


def test_an_empty_file_names_its_field() -> None:
    with pytest.raises(InvalidImage, match="empty") as caught:
        read_image(b"", field="background")
    assert caught.value.field == "background" and caught.value.status == 422


@pytest.mark.parametrize("shape", [(10**6, 10**6), (10**12,), (4000, 4000)])
def test_a_lying_npy_header_is_refused_before_loading(shape: tuple[int, ...]) -> None:
    raw = lying_npy(shape)
    assert len(raw) == 154
    header = read_npy_header(raw)
    assert header is not None and header.declared_bytes == math.prod(shape)
    with pytest.raises(InvalidImage) as caught:
        read_mask(raw, field="mask")
    assert caught.value.field == "mask" and caught.value.status in (413, 422)
    assert _peak_bytes(lambda: read_mask(raw, field="mask")) < HEADER_ONLY_BYTES


def test_npy_headers_are_checked_against_the_limit_and_the_data() -> None:
    buffer = io.BytesIO()
    np.save(buffer, np.ones((30, 40), np.uint8))
    raw = buffer.getvalue()
    assert read_mask(raw, max_pixels=1200).all()
    with pytest.raises(ImageTooLarge, match="40×30 px"):
        read_mask(raw, max_pixels=1199)
    with pytest.raises(InvalidImage, match="the file holds"):
        read_mask(raw[:-1])
    buffer = io.BytesIO()
    np.save(buffer, np.array([["a"]]))
    with pytest.raises(InvalidImage, match="must hold numbers"):
        read_mask(buffer.getvalue())


def test_a_disparity_bomb_is_refused_before_decoding() -> None:
    with pytest.raises(ImageTooLarge) as caught:
        decode_disparity(tiff_header(20000, 20000))
    assert caught.value.field == "disparity"


def test_a_sample_part_too_large_is_refused_before_the_others_are_decoded(bomb: bytes) -> None:
    _, image = cv2.imencode(".png", np.zeros((8, 8, 3), np.uint8))
    calibration = b'{"width": 8, "height": 8, "fx": 1, "fy": 1, "cx": 4, "cy": 4, "baseline_m": 1}'
    files = {"image": image.tobytes(), "disparity": b"not decoded", "calibration": calibration}
    with pytest.raises(ImageTooLarge) as caught:
        read_sample_files({**files, "background": bomb})
    assert caught.value.field == "background"
