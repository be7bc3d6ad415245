"""Read and write images as RGB arrays (PNG, JPEG, WebP, TIFF).

OpenCV stores colour as BGR; everything here is **RGB** (channel 0 is red), the order
the interlacer and the quilt functions use.

Public API
----------
- :func:`read_image` ``(path, *, alpha="drop", grey="expand") -> NDArray``
- :func:`write_image` ``(path, image, *, quality=None) -> Path``
- :data:`READ_EXTENSIONS`, :data:`WRITE_EXTENSIONS`

Array conventions
-----------------
Images are ``(H, W, 3)`` RGB, ``(H, W, 4)`` RGBA (alpha kept), or ``(H, W)`` grey
(grey kept), with dtype ``uint8`` or ``uint16`` (16-bit PNG and TIFF). Row 0 is the
top of the picture. Sample values are the file's encoded values (sRGB for ordinary
pictures); nothing is linearised (`looking-glass-notes.md` §4.7).

Writes are atomic: the encoded bytes go to a temporary file in the destination folder
which is then renamed over the destination (:func:`lfd.files.atomic_write_bytes`), so
a crash never leaves half a PNG behind (the folder is not flushed after each rename:
a folder of 96 views would pay 96 folder flushes).

PNG files are written by :func:`conversion.png.encode_png` (Up filter, fast deflate),
every other format by OpenCV.

References
----------
OpenCV ``imdecode``/``imencode`` (``cv2.IMREAD_UNCHANGED``; 8/16-bit PNG and TIFF,
8-bit JPEG and WebP).
"""

from __future__ import annotations

import os
import struct
from pathlib import Path
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from conversion.inputs import MAX_INPUT_PIXELS
from conversion.png import encode_png
from lfd.errors import InputError
from lfd.files import atomic_write_bytes, read_regular_file

__all__ = [
    "MAX_DECODE_PIXELS",
    "READ_EXTENSIONS",
    "WRITE_EXTENSIONS",
    "declared_image_size",
    "read_image",
    "write_image",
]

#: Largest image decoded, pixels (the converter's input limit): checked from the file's
#: header before any pixel is decoded, so a small file that claims a huge image costs nothing.
MAX_DECODE_PIXELS: int = MAX_INPUT_PIXELS

#: File extensions :func:`read_image` is meant for (lower case, with the dot).
READ_EXTENSIONS: frozenset[str] = frozenset(
    {".png", ".jpg", ".jpeg", ".webp", ".tif", ".tiff", ".bmp"}
)

#: Extension -> the sample dtypes that format can hold.
WRITE_EXTENSIONS: dict[str, tuple[type[np.generic], ...]] = {
    ".png": (np.uint8, np.uint16),
    ".tif": (np.uint8, np.uint16),
    ".tiff": (np.uint8, np.uint16),
    ".jpg": (np.uint8,),
    ".jpeg": (np.uint8,),
    ".webp": (np.uint8,),
}

ImageArray = NDArray[np.uint8] | NDArray[np.uint16]


def read_image(
    path: str | os.PathLike[str],
    *,
    alpha: Literal["drop", "keep"] = "drop",
    grey: Literal["expand", "keep"] = "expand",
) -> ImageArray:
    """Read an image file as an RGB(A) array.

    Parameters
    ----------
    path
        The image file (PNG, JPEG, WebP, TIFF; BMP also works). The format is sniffed
        from the bytes, not the extension. Multi-page TIFF: the first page.
    alpha
        ``"drop"`` (default): discard an alpha channel, returning ``(H, W, 3)``.
        ``"keep"``: return ``(H, W, 4)`` RGBA when the file has alpha (files without
        alpha still give ``(H, W, 3)``). Colour is never premultiplied.
    grey
        ``"expand"`` (default): a grey file is repeated into three equal channels,
        ``(H, W, 3)``. ``"keep"``: return it as ``(H, W)`` (grey with alpha kept:
        ``(H, W, 2)``, grey then alpha).

    Returns
    -------
    NDArray[np.uint8] | NDArray[np.uint16]
        ``(H, W, 3)`` RGB by default (see above for the other shapes), the file's own
        bit depth, row 0 at the top.

    Raises
    ------
    InputError
        The file is missing, cannot be read, is not a decodable image, or holds
        samples other than 8- or 16-bit unsigned integers (the message names the path).
    """
    if alpha not in ("drop", "keep"):
        raise ValueError(f"alpha must be 'drop' or 'keep', not {alpha!r}")
    if grey not in ("expand", "keep"):
        raise ValueError(f"grey must be 'expand' or 'keep', not {grey!r}")
    file = Path(path)
    data = read_regular_file(file)
    size = declared_image_size(data)
    if size is None:
        raise InputError(
            "not a readable image (PNG, JPEG, WebP, TIFF or BMP expected)", path=str(file)
        )
    width, height = size
    if width < 1 or height < 1:
        raise InputError(f"the header declares an empty {width}x{height} image", path=str(file))
    if width * height > MAX_DECODE_PIXELS:
        raise InputError(
            f"the header declares {width}x{height} ({width * height / 1e6:.0f} MP), over the "
            f"{MAX_DECODE_PIXELS / 1e6:.0f} MP limit: not decoded (downscale it first)",
            path=str(file),
        )
    # imdecode (rather than imread) so non-ASCII paths work on every platform.
    try:
        decoded = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
    except cv2.error as error:
        reason = " ".join(str(error).split())[-120:]
        raise InputError(f"not a readable image: {reason}", path=str(file)) from None
    if decoded is None:
        raise InputError(
            "not a readable image (corrupt or truncated; PNG, JPEG, WebP, TIFF or BMP expected)",
            path=str(file),
        )
    if decoded.dtype not in (np.uint8, np.uint16):
        raise InputError(
            f"unsupported sample type {decoded.dtype} (8- and 16-bit images only)",
            path=str(file),
        )
    return _to_rgb(decoded, alpha=alpha, grey=grey)


def declared_image_size(data: bytes) -> tuple[int, int] | None:
    """The ``(width, height)`` an image file's header declares, without decoding pixels.

    Parameters
    ----------
    data
        The file's bytes (only the header part is looked at).

    Returns
    -------
    tuple[int, int] | None
        Pixels, for PNG, JPEG, WebP, TIFF, BMP and HEIF/AVIF; None when the bytes are
        none of these (or the header is cut short).

    References
    ----------
    PNG: ISO/IEC 15948 §11.2.2 (IHDR). JPEG: ITU-T T.81 §B.2.2 (SOFn frame header).
    WebP: Google's RIFF container spec (VP8, VP8L, VP8X). TIFF 6.0 §2 (IFD; tags 256,
    257). BMP: BITMAPINFOHEADER. HEIF: ISO/IEC 23008-12 §6.5.3 (``ispe``).
    """
    try:
        if data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR":
            return struct.unpack(">II", data[16:24])
        if data[:2] == b"\xff\xd8":
            return _jpeg_size(data)
        if data[:4] == b"RIFF" and data[8:12] == b"WEBP":
            return _webp_size(data)
        if data[:4] in (b"II*\x00", b"MM\x00*"):
            return _tiff_size(data)
        if data[:2] == b"BM" and len(data) >= 26:
            width, height = struct.unpack("<ii", data[18:26])
            return width, abs(height)  # negative height: rows stored top-down
        if data[4:8] == b"ftyp":
            return _heif_size(data)
    except struct.error:
        return None
    return None


def _jpeg_size(data: bytes) -> tuple[int, int] | None:
    position = 2
    while position + 4 <= len(data):
        if data[position] != 0xFF:
            return None
        marker = data[position + 1]
        if marker == 0xFF:  # fill byte
            position += 1
            continue
        if marker in (0x01, *range(0xD0, 0xD8)):  # markers without a length
            position += 2
            continue
        (length,) = struct.unpack(">H", data[position + 2 : position + 4])
        # SOF0..SOF15 except DHT (C4), JPG (C8), DAC (CC): frame header with the size.
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
            height, width = struct.unpack(">HH", data[position + 5 : position + 9])
            return width, height
        position += 2 + length
    return None


def _webp_size(data: bytes) -> tuple[int, int] | None:
    chunk = data[12:16]
    if chunk == b"VP8X":
        width = int.from_bytes(data[24:27], "little") + 1
        height = int.from_bytes(data[27:30], "little") + 1
        return width, height
    if chunk == b"VP8L" and data[20] == 0x2F:
        bits = int.from_bytes(data[21:25], "little")
        return (bits & 0x3FFF) + 1, ((bits >> 14) & 0x3FFF) + 1
    if chunk == b"VP8 " and data[23:26] == b"\x9d\x01\x2a":
        width, height = struct.unpack("<HH", data[26:30])
        return width & 0x3FFF, height & 0x3FFF
    return None


def _tiff_size(data: bytes) -> tuple[int, int] | None:
    order = "<" if data[:2] == b"II" else ">"
    (offset,) = struct.unpack(order + "I", data[4:8])
    (count,) = struct.unpack(order + "H", data[offset : offset + 2])
    found: dict[int, int] = {}
    for index in range(min(count, 4096)):
        entry = data[offset + 2 + 12 * index : offset + 14 + 12 * index]
        tag, kind = struct.unpack(order + "HH", entry[:4])
        if tag in (256, 257):
            # SHORT (3) or LONG (4), stored in the value field.
            value = struct.unpack(
                order + ("H" if kind == 3 else "I"), entry[8 : 10 if kind == 3 else 12]
            )
            found[tag] = value[0]
    if 256 in found and 257 in found:
        return found[256], found[257]
    return None


def _heif_size(data: bytes) -> tuple[int, int] | None:
    # The image spatial extents box: size(4) 'ispe' version/flags(4) width(4) height(4).
    position = data.find(b"ispe", 0, 1 << 20)
    if position < 0:
        return None
    return struct.unpack(">II", data[position + 8 : position + 16])


def _to_rgb(
    decoded: ImageArray, *, alpha: Literal["drop", "keep"], grey: Literal["expand", "keep"]
) -> ImageArray:
    """OpenCV's (H, W), (H, W, 1|2|3|4) BGR(A) -> the shapes :func:`read_image` documents."""
    if decoded.ndim == 3 and decoded.shape[2] == 1:
        decoded = decoded[:, :, 0]
    if decoded.ndim == 2:
        image = decoded if grey == "keep" else np.repeat(decoded[:, :, None], 3, axis=2)
        return np.ascontiguousarray(image)
    channels = decoded.shape[2]
    if channels == 2:  # grey + alpha
        if grey == "keep":
            image = decoded if alpha == "keep" else decoded[:, :, 0]
        else:
            rgb = np.repeat(decoded[:, :, :1], 3, axis=2)
            image = np.concatenate([rgb, decoded[:, :, 1:]], axis=2) if alpha == "keep" else rgb
        return np.ascontiguousarray(image)
    # OpenCV's channel swaps give the same samples as numpy's reversed-stride copies in a
    # tenth of the CPU (4 against 40 ms for a 1536x2048 picture, issue 12 §6).
    if channels == 3:
        return cv2.cvtColor(np.ascontiguousarray(decoded), cv2.COLOR_BGR2RGB)
    # 4 channels: BGRA -> RGB(A).
    if alpha == "keep":
        return cv2.cvtColor(np.ascontiguousarray(decoded), cv2.COLOR_BGRA2RGBA)
    return cv2.cvtColor(np.ascontiguousarray(decoded), cv2.COLOR_BGRA2RGB)


def write_image(
    path: str | os.PathLike[str],
    image: NDArray[np.generic],
    *,
    quality: int | None = None,
) -> Path:
    """Write an RGB(A) or grey array to an image file, atomically.

    Parameters
    ----------
    path
        Destination; the extension picks the format (``.png``, ``.jpg``/``.jpeg``,
        ``.webp``, ``.tif``/``.tiff``). The folder must exist.
    image
        ``(H, W)`` grey, ``(H, W, 3)`` RGB or ``(H, W, 4)`` RGBA; ``uint8``, or
        ``uint16`` for PNG and TIFF.
    quality
        JPEG/WebP quality 1–100 (OpenCV's default, 95, when None); ignored for PNG
        and TIFF, which are lossless.

    Returns
    -------
    Path
        The written file.

    Raises
    ------
    InputError
        Unknown extension, a shape or dtype the format cannot hold, an encoder
        failure, or the file cannot be written (the message names the path).
    """
    file = Path(path)
    extension = file.suffix.lower()
    if extension not in WRITE_EXTENSIONS:
        known = ", ".join(sorted(WRITE_EXTENSIONS))
        what = extension or "a file without an extension"
        raise InputError(f"cannot write '{what}' (use {known})", path=str(file))
    array = np.asarray(image)
    if array.dtype.type not in WRITE_EXTENSIONS[extension]:
        allowed = " or ".join(np.dtype(t).name for t in WRITE_EXTENSIONS[extension])
        raise InputError(f"{extension} holds {allowed} samples, not {array.dtype}", path=str(file))
    if not (array.ndim == 2 or (array.ndim == 3 and array.shape[2] in (3, 4))):
        raise InputError(
            f"image shape {array.shape} is not (H, W), (H, W, 3) or (H, W, 4)", path=str(file)
        )
    if array.shape[0] == 0 or array.shape[1] == 0:
        raise InputError(f"image shape {array.shape} is empty", path=str(file))
    if extension == ".png":
        # Our own encoder takes RGB as it is (no BGR copy) and is 2-5x faster than
        # OpenCV's (conversion.png).
        atomic_write_bytes(file, encode_png(array), sync_folder=False)
        return file
    if array.ndim == 2:
        bgr = array
    elif array.shape[2] == 3:
        bgr = array[:, :, ::-1]
    else:
        bgr = array[:, :, [2, 1, 0, 3]]
    params: list[int] = []
    if quality is not None and extension in (".jpg", ".jpeg"):
        params = [cv2.IMWRITE_JPEG_QUALITY, int(quality)]
    elif quality is not None and extension == ".webp":
        params = [cv2.IMWRITE_WEBP_QUALITY, int(quality)]
    ok, encoded = cv2.imencode(extension, np.ascontiguousarray(bgr), params)
    if not ok:
        raise InputError(f"OpenCV could not encode a {extension} image", path=str(file))
    atomic_write_bytes(file, encoded.tobytes(), sync_folder=False)
    return file
