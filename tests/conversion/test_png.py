"""The PNG encoder: files that OpenCV (libpng) and a plain chunk parser read back exactly."""

from __future__ import annotations

import re
import struct
import zlib

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conversion import png
from conversion.png import deflate_library, encode_png
from lfd.errors import InputError


def _decode_with_opencv(data: bytes) -> np.ndarray:
    decoded = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    assert decoded is not None, "OpenCV could not decode the PNG"
    if decoded.ndim == 3 and decoded.shape[2] == 3:
        return decoded[:, :, ::-1]
    if decoded.ndim == 3 and decoded.shape[2] == 4:
        return decoded[:, :, [2, 1, 0, 3]]
    return decoded


def _parse_chunks(data: bytes) -> list[tuple[bytes, bytes]]:
    """Split a PNG into (type, payload) chunks, checking the signature and every CRC."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    chunks, at = [], 8
    while at < len(data):
        (length,) = struct.unpack(">I", data[at : at + 4])
        kind, payload = data[at + 4 : at + 8], data[at + 8 : at + 8 + length]
        (crc,) = struct.unpack(">I", data[at + 8 + length : at + 12 + length])
        assert crc == zlib.crc32(kind + payload), f"bad CRC on {kind!r}"
        chunks.append((kind, payload))
        at += 12 + length
    return chunks


def _unfilter_reference(data: bytes) -> np.ndarray:
    """A plain decoder for what this encoder writes: IHDR, inflate, undo row filters."""
    chunks = _parse_chunks(data)
    assert chunks[0][0] == b"IHDR" and chunks[-1] == (b"IEND", b"")
    width, height, depth, colour, *_ = struct.unpack(">IIBBBBB", chunks[0][1])
    channels = {0: 1, 2: 3, 6: 4}[colour]
    raw = zlib.decompress(b"".join(p for k, p in chunks if k == b"IDAT"))
    row_bytes = width * channels * depth // 8
    rows = np.frombuffer(raw, np.uint8).reshape(height, row_bytes + 1)
    assert set(rows[:, 0].tolist()) <= {2}, "every row uses the Up filter"
    out = np.cumsum(rows[:, 1:].astype(np.int64), axis=0) % 256  # undo Up: running sum
    samples = out.astype(np.uint8)
    if depth == 16:
        samples = samples.view(">u2").astype(np.uint16)
    shape = (height, width) if channels == 1 else (height, width, channels)
    return samples.reshape(shape)


arrays = st.tuples(
    st.integers(1, 17),
    st.integers(1, 23),
    st.sampled_from([None, 3, 4]),
    st.sampled_from([np.uint8, np.uint16]),
    st.integers(0, 2**32 - 1),
).map(
    lambda t: np.random.default_rng(t[4]).integers(
        0,
        np.iinfo(t[3]).max + 1,
        (t[0], t[1]) if t[2] is None else (t[0], t[1], t[2]),
        dtype=t[3],
    )
)


@settings(max_examples=60, deadline=None)
@given(arrays, st.integers(1, 64))
def test_opencv_and_a_plain_decoder_read_back_the_exact_samples(image, idat_size):
    data = encode_png(image, idat_size=idat_size)
    np.testing.assert_array_equal(_decode_with_opencv(data), image)
    np.testing.assert_array_equal(_unfilter_reference(data), image)


def test_the_stream_is_split_into_idat_chunks_of_the_given_size():
    image = np.random.default_rng(0).integers(0, 256, (40, 50, 3), dtype=np.uint8)
    chunks = _parse_chunks(encode_png(image, idat_size=1000))
    sizes = [len(p) for k, p in chunks if k == b"IDAT"]
    assert len(sizes) > 1 and all(s == 1000 for s in sizes[:-1]) and 0 < sizes[-1] <= 1000


def test_the_zlib_fallback_writes_the_same_pixels(monkeypatch):
    image = np.random.default_rng(1).integers(0, 65536, (31, 17, 4), dtype=np.uint16)
    monkeypatch.setattr(png, "_deflate", lambda: zlib)
    assert deflate_library() == "zlib"
    np.testing.assert_array_equal(_decode_with_opencv(encode_png(image)), image)


def test_a_photograph_compresses_no_worse_than_opencv(shared_data):
    photo = cv2.imread(str(shared_data / "photos" / "astronaut.png"))[:, :, ::-1]
    ours = len(encode_png(np.ascontiguousarray(photo)))
    theirs = len(cv2.imencode(".png", photo[:, :, ::-1])[1])
    assert ours <= 1.1 * theirs


@pytest.mark.parametrize(
    ("image", "message"),
    [
        (np.zeros((2, 2), np.float32), "not float32"),
        (np.zeros((2, 2, 2), np.uint8), "is not (H, W)"),
        (np.zeros((0, 3, 3), np.uint8), "is empty"),
        (np.zeros((2, 2, 3, 1), np.uint8), "is not (H, W)"),
    ],
)
def test_arrays_png_cannot_hold_are_refused_in_one_line(image, message):
    with pytest.raises(InputError, match=re.escape(message)):
        encode_png(image)
