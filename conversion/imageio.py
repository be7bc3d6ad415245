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
which is then renamed over the destination (:func:`os.replace`), so a crash never
leaves half a PNG behind.

PNG files are written by :func:`conversion.png.encode_png` (Up filter, fast deflate),
every other format by OpenCV.

References
----------
OpenCV ``imdecode``/``imencode`` (``cv2.IMREAD_UNCHANGED``; 8/16-bit PNG and TIFF,
8-bit JPEG and WebP).
"""

from __future__ import annotations

import os
import secrets
from pathlib import Path
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from conversion.png import encode_png
from lfd.errors import InputError

__all__ = ["READ_EXTENSIONS", "WRITE_EXTENSIONS", "read_image", "write_image"]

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
    if not file.exists():
        raise InputError("no such file", path=str(file))
    if file.is_dir():
        raise InputError("is a folder, not an image file", path=str(file))
    try:
        data = np.frombuffer(file.read_bytes(), dtype=np.uint8)
    except OSError as error:
        raise InputError(f"cannot read: {error.strerror or error}", path=str(file)) from error
    # imdecode (rather than imread) so non-ASCII paths work on every platform.
    decoded = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if decoded is None:
        raise InputError("not a readable image (PNG, JPEG, WebP or TIFF expected)", path=str(file))
    if decoded.dtype not in (np.uint8, np.uint16):
        raise InputError(
            f"unsupported sample type {decoded.dtype} (8- and 16-bit images only)",
            path=str(file),
        )
    return _to_rgb(decoded, alpha=alpha, grey=grey)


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
    if channels == 3:
        return np.ascontiguousarray(decoded[:, :, ::-1])
    # 4 channels: BGRA -> RGB(A).
    if alpha == "keep":
        return np.ascontiguousarray(decoded[:, :, [2, 1, 0, 3]])
    return np.ascontiguousarray(decoded[:, :, 2::-1])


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
        _write_atomically(file, encode_png(array))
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
    _write_atomically(file, encoded.tobytes())
    return file


def _write_atomically(file: Path, data: bytes) -> None:
    """Write ``data`` to a temp file beside ``file``, fsync it, then rename it over ``file``."""
    temporary = file.with_name(f".{file.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    try:
        # os.open with 0o666 lets the umask decide the mode, as a plain open() would
        # (tempfile's 0o600 would leave a private file behind after the rename).
        descriptor = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    except OSError as error:
        raise InputError(f"cannot write: {error.strerror or error}", path=str(file)) from error
    try:
        with os.fdopen(descriptor, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, file)
    except OSError as error:
        temporary.unlink(missing_ok=True)
        raise InputError(f"cannot write: {error.strerror or error}", path=str(file)) from error
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
