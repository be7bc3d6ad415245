"""Converter inputs: the picture, RGB-D side-by-side images, and depth files.

Pictures are PNG/JPEG/WebP/TIFF, 8 or 16 bit, grey, RGB or with alpha
(:func:`load_picture`); the converter works in 8-bit sRGB RGB. Depth comes as a separate
file (8/16-bit PNG or TIFF, ``.npy``, PFM; :func:`load_depth`) or as the right half of
a Looking Glass RGB-D image (:func:`split_rgbd`: colour left, depth right, white = near;
other layouts by flag).

Depth kinds (:data:`DEPTH_KINDS`)
---------------------------------
- ``"inverse"``: relative inverse depth, larger = nearer, any affine scale (depth models,
  RGB-D images). Normalised to ``[0, 1]`` before use.
- ``"metric"``: distance along the optical axis, scene units, larger = farther.
- ``"disparity"``: pixels of horizontal shift per unit of camera position (per view
  step), larger = nearer.

Unknown depth is NaN in a :class:`DepthMap` (``valid`` False): non-finite file values,
values equal to ``invalid`` (Middlebury uses 0), and, for ``metric``, values ≤ 0.

Public API
----------
- :data:`DEPTH_KINDS`, :data:`MAX_INPUT_PIXELS`
- :class:`DepthMap` (``values``, ``kind``, ``valid``, ``source``)
- :func:`load_picture` ``(path) -> NDArray[uint8]``; :func:`to_rgb8` ``(array)``
- :func:`load_depth` ``(path, kind, *, invalid=None) -> DepthMap``
- :func:`depth_from_array` ``(array, kind, *, invalid=None, source=None) -> DepthMap``
- :func:`split_rgbd` ``(image, *, depth_side="right", near="white") -> (rgb, DepthMap)``
- :func:`read_pfm` ``(path) -> NDArray[float32]``
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, get_args

import numpy as np
from numpy.typing import NDArray

from lfd.errors import InputError

__all__ = [
    "DEPTH_KINDS",
    "MAX_INPUT_PIXELS",
    "DepthKind",
    "DepthMap",
    "depth_from_array",
    "load_depth",
    "load_picture",
    "read_pfm",
    "split_rgbd",
    "to_rgb8",
]

DepthKind = Literal["inverse", "metric", "disparity"]

#: The depth kinds a depth map may hold.
DEPTH_KINDS: tuple[str, ...] = get_args(DepthKind)

#: Largest picture or depth map accepted, pixels (100 MP: about 1.2 GB of working
#: memory at the converter's peak). Larger inputs fail with an :class:`InputError`.
MAX_INPUT_PIXELS: int = 100_000_000

DepthSide = Literal["right", "left", "bottom", "top"]


@dataclass(frozen=True, slots=True)
class DepthMap:
    """A depth map and what its numbers mean.

    Attributes
    ----------
    values
        ``(H, W)`` float32; NaN where unknown.
    kind
        One of :data:`DEPTH_KINDS`.
    valid
        ``(H, W)`` bool, False where unknown.
    source
        Where it came from (a path or a backend name), for messages.
    """

    values: NDArray[np.float32]
    kind: DepthKind
    valid: NDArray[np.bool_]
    source: str | None = None

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)``."""
        return (int(self.values.shape[0]), int(self.values.shape[1]))


def check_kind(kind: str) -> DepthKind:
    """Validate a depth kind name; raise :class:`InputError` listing the valid ones."""
    if kind not in DEPTH_KINDS:
        raise InputError(f"unknown depth kind {kind!r} (valid: {', '.join(DEPTH_KINDS)})")
    return kind  # type: ignore[return-value]


def _check_size(height: int, width: int, path: str | None) -> None:
    if height < 1 or width < 1:
        raise InputError(f"image is empty ({width}x{height})", path=path)
    if height * width > MAX_INPUT_PIXELS:
        raise InputError(
            f"{width}x{height} is {height * width / 1e6:.0f} MP, over the "
            f"{MAX_INPUT_PIXELS / 1e6:.0f} MP input limit: downscale it first",
            path=path,
        )


def to_rgb8(array: NDArray[np.generic], *, path: str | None = None) -> NDArray[np.uint8]:
    """Any picture array as ``(H, W, 3)`` uint8 RGB.

    Grey is repeated into three channels; 16-bit values are rounded to 8 bits
    (``(v + 128) // 257``); floats are taken as ``[0, 1]``; alpha (a 4th or 2nd channel)
    is composited over black, so transparent parts become black background.

    Raises
    ------
    InputError
        A shape other than ``(H, W)``, ``(H, W, 1..4)``, an empty or over-limit image.
    """
    image = np.asarray(array)
    if image.ndim == 2:
        image = image[:, :, None]
    if image.ndim != 3 or image.shape[2] not in (1, 2, 3, 4):
        raise InputError(f"a picture must be (H, W) or (H, W, 1-4), not {image.shape}", path=path)
    _check_size(image.shape[0], image.shape[1], path)
    if image.dtype == np.uint8 and image.shape[2] == 3:
        return np.ascontiguousarray(image)
    if image.dtype == np.uint8:
        scaled = image.astype(np.float32) / 255.0
    elif image.dtype == np.uint16:
        scaled = image.astype(np.float32) / 65535.0
    elif np.issubdtype(image.dtype, np.floating):
        scaled = np.nan_to_num(image.astype(np.float32), nan=0.0)
    elif image.dtype == np.bool_:
        scaled = image.astype(np.float32)
    else:
        raise InputError(f"unsupported picture sample type {image.dtype}", path=path)
    channels = image.shape[2]
    if channels in (2, 4):
        colour, alpha = scaled[:, :, : channels - 1], scaled[:, :, channels - 1 :]
        scaled = colour * alpha
        channels -= 1
    if channels == 1:
        scaled = np.repeat(scaled, 3, axis=2)
    return np.ascontiguousarray(np.clip(scaled * 255.0 + 0.5, 0, 255).astype(np.uint8))


def load_picture(path: str | os.PathLike[str]) -> NDArray[np.uint8]:
    """Read a picture as ``(H, W, 3)`` uint8 RGB (see :func:`to_rgb8` for the rules).

    Raises
    ------
    InputError
        Missing or unreadable file, or an image over :data:`MAX_INPUT_PIXELS`.
    """
    from conversion.imageio import read_image

    image = read_image(path, alpha="keep", grey="keep")
    return to_rgb8(image, path=str(path))


# Sizes of at most 9 digits: a longer number is no image size (and int() of thousands of
# digits raises).
_PFM_HEADER = re.compile(rb"^(PF|Pf)\s+(\d{1,9})\s+(\d{1,9})\s+(-?[0-9.eE+-]{1,40})\s")


def read_pfm(path: str | os.PathLike[str]) -> NDArray[np.float32]:
    """Read a PFM (portable float map) file, as Middlebury stores disparities.

    Returns
    -------
    NDArray[np.float32]
        ``(H, W)`` (``Pf``) or ``(H, W, 3)`` (``PF``), row 0 at the top (PFM stores
        rows bottom-up); ``inf`` values are kept (callers treat them as unknown).

    Raises
    ------
    InputError
        Missing file, bad header or truncated data.
    """
    from lfd.files import read_regular_file

    file = Path(path)
    data = read_regular_file(file)
    match = _PFM_HEADER.match(data)
    if match is None:
        raise InputError("not a PFM file (header 'PF'/'Pf' W H scale expected)", path=str(file))
    channels = 3 if match[1] == b"PF" else 1
    width, height = int(match[2]), int(match[3])
    try:
        scale = float(match[4])
    except ValueError:
        raise InputError(f"PFM scale {match[4]!r} is not a number", path=str(file)) from None
    _check_size(height, width, str(file))
    dtype = np.dtype("<f4") if scale < 0 else np.dtype(">f4")
    count = width * height * channels
    body = data[match.end() :]
    if len(body) < count * 4:
        raise InputError(
            f"PFM data is truncated ({len(body)} of {count * 4} bytes)", path=str(file)
        )
    values = np.frombuffer(body[: count * 4], dtype=dtype).astype(np.float32)
    shape = (height, width, channels) if channels == 3 else (height, width)
    return np.ascontiguousarray(values.reshape(shape)[::-1])


def depth_from_array(
    array: NDArray[np.generic],
    kind: str,
    *,
    invalid: float | None = None,
    source: str | None = None,
) -> DepthMap:
    """Wrap an array of depth values as a :class:`DepthMap`.

    Parameters
    ----------
    array
        ``(H, W)`` numbers; ``(H, W, C)`` uses channel 0 (a grey PNG read as RGB).
    kind
        One of :data:`DEPTH_KINDS`.
    invalid
        A value that means "unknown" (Middlebury: 0). NaN and ±inf are always unknown;
        ``metric`` values ≤ 0 too.
    source
        Where it came from, for messages.

    Raises
    ------
    InputError
        Unknown kind, wrong shape, or no known value at all.
    """
    depth_kind = check_kind(kind)
    values = np.asarray(array)
    if values.ndim == 3:
        values = values[:, :, 0]
    if values.ndim != 2:
        raise InputError(f"a depth map must be (H, W), not shape {values.shape}", path=source)
    _check_size(values.shape[0], values.shape[1], source)
    if not (np.issubdtype(values.dtype, np.number) or values.dtype == np.bool_):
        raise InputError(f"depth values must be numbers, not {values.dtype}", path=source)
    floats = values.astype(np.float32)  # a copy: the caller's array stays as it is
    valid = np.isfinite(floats)
    if invalid is not None:
        valid &= floats != np.float32(invalid)
    if depth_kind == "metric":
        valid &= floats > 0
    if not valid.any():
        raise InputError("the depth map has no known value", path=source)
    np.copyto(floats, np.float32(np.nan), where=~valid)  # in place: no third full-size copy
    return DepthMap(values=floats, kind=depth_kind, valid=valid, source=source)


def load_depth(
    path: str | os.PathLike[str], kind: str, *, invalid: float | None = None
) -> DepthMap:
    """Read a depth file.

    Parameters
    ----------
    path
        An 8/16-bit PNG or TIFF (grey; for RGB the first channel), a ``.npy`` array, or
        a ``.pfm`` float map. Integer files are used as stored (no rescaling); the kind
        says what the numbers mean.
    kind
        One of :data:`DEPTH_KINDS`.
    invalid
        A value that marks unknown depth (see :func:`depth_from_array`).

    Raises
    ------
    InputError
        Missing/unreadable file, a format it is not, or a map with no known value.
    """
    import io

    from lfd.files import read_regular_file

    file = Path(path)
    suffix = file.suffix.lower()
    if suffix == ".npy":
        data = read_regular_file(file)
        try:
            # allow_pickle=False: a .npy of Python objects would run code on load.
            array = np.load(io.BytesIO(data), allow_pickle=False)
        except (OSError, ValueError, EOFError) as error:
            reason = " ".join(str(error).split())[:160]
            raise InputError(f"not a readable .npy array: {reason}", path=str(file)) from None
    elif suffix == ".pfm":
        array = read_pfm(file)
    else:
        from conversion.imageio import read_image

        array = read_image(file, alpha="drop", grey="keep")
    return depth_from_array(array, kind, invalid=invalid, source=str(file))


def split_rgbd(
    image: NDArray[np.generic],
    *,
    depth_side: DepthSide = "right",
    near: Literal["white", "black"] = "white",
) -> tuple[NDArray[np.uint8], DepthMap]:
    """Split an RGB-D image into its colour and its depth.

    Parameters
    ----------
    image
        ``(H, W, C)`` holding colour and depth side by side (or stacked).
    depth_side
        Where the depth half is: ``"right"`` (Looking Glass convention), ``"left"``,
        ``"bottom"`` or ``"top"``.
    near
        ``"white"`` (Looking Glass): bright = near, an ``inverse`` map. ``"black"``:
        dark = near (inverted here).

    Returns
    -------
    tuple
        ``(H, W/2, 3)`` uint8 colour and an ``inverse`` :class:`DepthMap` in ``[0, 1]``.

    Raises
    ------
    InputError
        Unknown side or ``near`` value, or an image too small to split.
    """
    array = np.asarray(image)
    if depth_side not in ("right", "left", "bottom", "top"):
        raise InputError(f"depth side must be right, left, bottom or top, not {depth_side!r}")
    if near not in ("white", "black"):
        raise InputError(f"near must be 'white' or 'black', not {near!r}")
    if array.ndim not in (2, 3):
        raise InputError(f"an RGB-D image must be (H, W[, C]), not {array.shape}")
    height, width = array.shape[:2]
    horizontal = depth_side in ("right", "left")
    if (horizontal and width < 2) or (not horizontal and height < 2):
        raise InputError(f"a {width}x{height} image is too small to hold colour and depth")
    if horizontal:
        half = width // 2
        first, second = array[:, :half], array[:, half : 2 * half]
    else:
        half = height // 2
        first, second = array[:half], array[half : 2 * half]
    colour, depth = (second, first) if depth_side in ("left", "top") else (first, second)
    rgb = to_rgb8(colour)
    grey = to_rgb8(depth)[:, :, :3].astype(np.float32).mean(axis=2) / 255.0
    if near == "black":
        grey = 1.0 - grey
    return rgb, depth_from_array(grey, "inverse", source=f"RGB-D ({depth_side} half)")
