"""Encode arrays as PNG bytes fast: the "Up" row filter and a fast deflate.

OpenCV's PNG encoder (libpng with zlib level 1 and the RLE strategy) spent 263 ms on a
3360×3360 Portrait quilt and 88 ms on its 1536×2048 panel image, a third of a whole
``lfd convert`` (measured, see ``docs/benchmarks.md``). This encoder writes the same
lossless PNG with every row filtered by "Up" (type 2: each byte minus the byte above)
and compresses it with Intel ISA-L's deflate (``isal``) when installed, else with the
standard library's zlib. With ``isal``: 50–80 ms and 30–46 ms for the same two images,
and files no larger (the Up filter compresses photographs about as well as OpenCV's choice did: 0.46 vs
0.46 MB on ``astronaut.png``, 0.68 vs 0.67 MB on Middlebury *Dolls*).

Public API
----------
- :func:`encode_png` ``(image, *, level=1, idat_size=...) -> bytes``
- :func:`deflate_library` ``() -> str``

Array conventions
-----------------
``(H, W)`` grey, ``(H, W, 3)`` RGB or ``(H, W, 4)`` RGBA, ``uint8`` or ``uint16``
(written big-endian, as PNG requires). Row 0 is the top of the picture.

References
----------
W3C, *Portable Network Graphics (PNG) Specification (Third Edition)*, 2025: §5 (file
signature, chunk layout, CRC-32), §11.2.1 (IHDR), §9 (filter type 2 "Up"), §10 (zlib
stream in IDAT chunks, which may be split anywhere).
"""

from __future__ import annotations

import functools
import struct
import zlib
from types import ModuleType

import numpy as np
from numpy.typing import NDArray

from lfd.errors import InputError

__all__ = ["deflate_library", "encode_png"]

_SIGNATURE = b"\x89PNG\r\n\x1a\n"

#: PNG colour type by channel count: grey, RGB, RGBA (spec §11.2.1, Table 11).
_COLOUR_TYPE = {1: 0, 3: 2, 4: 6}

#: Filter type byte that starts every row: 2 = "Up".
_FILTER_UP = 2

#: Compressed bytes per IDAT chunk (chunks may split the stream anywhere; 8 MiB keeps
#: each chunk's length far below the 2**31 − 1 limit).
DEFAULT_IDAT_SIZE = 8 << 20


@functools.cache
def _deflate() -> ModuleType:
    """``isal.isal_zlib`` when installed (3–5× faster at level 1), else ``zlib``."""
    try:
        from isal import isal_zlib
    except ImportError:
        return zlib
    return isal_zlib


def deflate_library() -> str:
    """Name of the deflate implementation in use: ``"isal"`` or ``"zlib"``."""
    return "isal" if _deflate() is not zlib else "zlib"


def _chunk(kind: bytes, data: bytes | memoryview) -> list[bytes | memoryview]:
    """One chunk's parts: length, type, data, CRC-32 over type and data (spec §5.3).

    Parts, not one ``bytes``: the caller joins the whole file once. Concatenating each
    chunk (and copying the IDAT data out of its memoryview) and zlib's CRC cost 25 ms of
    CPU per Portrait quilt (3360×3360, 20 MB of PNG: 172 → 148 ms, ``time.process_time``).
    """
    crc32 = getattr(_deflate(), "crc32", zlib.crc32)  # ISA-L's is ~3x faster, same value
    crc = crc32(data, crc32(kind))
    return [struct.pack(">I", len(data)), kind, data, struct.pack(">I", crc)]


def _up_filtered(rows: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """Rows ``(H, B)`` of bytes -> ``(H, 1 + B)``: the filter byte, then byte − byte above.

    uint8 subtraction wraps modulo 256, which is what the filter defines; the row above
    the first is zero, so the first row is copied unchanged.
    """
    height, row_bytes = rows.shape
    filtered = np.empty((height, row_bytes + 1), dtype=np.uint8)
    filtered[:, 0] = _FILTER_UP
    filtered[0, 1:] = rows[0]
    np.subtract(rows[1:], rows[:-1], out=filtered[1:, 1:])
    return filtered


def encode_png(
    image: NDArray[np.uint8] | NDArray[np.uint16],
    *,
    level: int = 1,
    idat_size: int = DEFAULT_IDAT_SIZE,
) -> bytes:
    """Encode an image as a complete PNG file (lossless).

    Parameters
    ----------
    image
        ``(H, W)`` grey, ``(H, W, 3)`` RGB or ``(H, W, 4)`` RGBA; ``uint8`` or ``uint16``.
    level
        Deflate level: 0–3 with ``isal`` (its range), 0–9 with zlib; 1 favours speed.
    idat_size
        Largest compressed payload per IDAT chunk, bytes.

    Returns
    -------
    bytes
        The PNG file: signature, IHDR, IDAT chunks, IEND.

    Raises
    ------
    InputError
        An empty image, or a shape or dtype PNG cannot hold here.
    """
    array = np.asarray(image)
    if array.dtype not in (np.uint8, np.uint16):
        raise InputError(f"PNG holds uint8 or uint16 samples, not {array.dtype}")
    if array.ndim == 2:
        array = array[:, :, None]
    if array.ndim != 3 or array.shape[2] not in _COLOUR_TYPE:
        raise InputError(f"image shape {np.shape(image)} is not (H, W), (H, W, 3) or (H, W, 4)")
    height, width, channels = array.shape
    if height == 0 or width == 0:
        raise InputError(f"image shape {np.shape(image)} is empty")
    if height >= 1 << 31 or width >= 1 << 31:
        raise InputError(f"image shape {np.shape(image)} is larger than PNG allows")
    bit_depth = 8 * array.dtype.itemsize
    # PNG stores 16-bit samples most significant byte first.
    samples = array.astype(">u2", copy=False) if bit_depth == 16 else array
    rows = np.ascontiguousarray(samples).view(np.uint8).reshape(height, -1)
    deflate = _deflate()
    compressed = memoryview(deflate.compress(_up_filtered(rows), level))
    header = struct.pack(">IIBBBBB", width, height, bit_depth, _COLOUR_TYPE[channels], 0, 0, 0)
    parts = [_SIGNATURE, *_chunk(b"IHDR", header)]
    step = max(int(idat_size), 1)
    for start in range(0, len(compressed), step):
        parts += _chunk(b"IDAT", compressed[start : start + step])
    parts += _chunk(b"IEND", b"")
    return b"".join(parts)
