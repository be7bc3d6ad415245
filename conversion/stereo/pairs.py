"""Stereo pairs in: two files, side-by-side / over-under images, MPO, Apple spatial HEIF.

Public API
----------
- :class:`StereoPair` (``left``, ``right``, ``source``)
- :func:`load_stereo_pair` ``(path, stereo=None) -> StereoPair``
- :func:`split_pair` ``(image, layout) -> (left, right)``
- :func:`mpo_carries_second_eye` ``(data) -> bool``: a JPEG whose MPF holds a second
  image of the primary's size (a stereo MPO), for the plain converter's note
- :data:`PAIR_LAYOUTS`

References
----------
CIPA DC-007 (Multi-Picture Format: MPO frames in order left, right for "multi-view
disparity" images); Apple HEIF spatial photos: two top-level images in a ``ster``
entity group, the first the left eye (pillow-heif ``open_heif(f)[0]``, ``[1]``).
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from lfd.errors import InputError

__all__ = ["PAIR_LAYOUTS", "StereoPair", "load_stereo_pair", "split_pair"]

#: Layouts of a pair inside one image: side by side (left eye left), over-under (left on top).
PAIR_LAYOUTS: tuple[str, ...] = ("sbs", "ou")


@dataclass(frozen=True, slots=True)
class StereoPair:
    """A left and a right eye image of the same size.

    Attributes
    ----------
    left, right
        ``(H, W, 3)`` uint8 RGB.
    source
        How the pair was read, for the user's note.
    """

    left: NDArray[np.uint8]
    right: NDArray[np.uint8]
    source: str

    def __post_init__(self) -> None:
        if self.left.shape != self.right.shape:
            lh, lw = self.left.shape[:2]
            rh, rw = self.right.shape[:2]
            raise InputError(
                f"the stereo pair's images differ in size (left {lw}x{lh}, right {rw}x{rh}): "
                "both eyes must be the same size"
            )


def split_pair(
    image: NDArray[np.uint8], layout: str
) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
    """Split one image holding both eyes: ``"sbs"`` (left | right) or ``"ou"`` (left over right).

    Raises
    ------
    InputError
        Unknown layout, or an image too small (or of odd size) to split.
    """
    if layout not in PAIR_LAYOUTS:
        raise InputError(f"unknown stereo layout {layout!r} (valid: {', '.join(PAIR_LAYOUTS)})")
    height, width = image.shape[:2]
    if layout == "sbs":
        if width < 16:
            raise InputError(
                f"a {width}x{height} image is too narrow to hold two eyes side by side"
            )
        half = width // 2
        return np.ascontiguousarray(image[:, :half]), np.ascontiguousarray(
            image[:, half : 2 * half]
        )
    if height < 16:
        raise InputError(f"a {width}x{height} image is too short to hold two eyes over-under")
    half = height // 2
    return np.ascontiguousarray(image[:half]), np.ascontiguousarray(image[half : 2 * half])


def _mpo_frames(data: bytes, path: str) -> list[NDArray[np.uint8]] | None:
    """The frames of an MPO (None when the file is no multi-picture JPEG)."""
    if data[:2] != b"\xff\xd8" or b"MPF\x00" not in data[: 1 << 20]:
        return None
    from PIL import Image, UnidentifiedImageError

    from conversion.inputs import to_rgb8

    frames: list[NDArray[np.uint8]] = []
    try:
        with Image.open(io.BytesIO(data)) as picture:
            for index in range(int(getattr(picture, "n_frames", 1))):
                picture.seek(index)
                frames.append(to_rgb8(np.asarray(picture.convert("RGB")), path=path))
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError, EOFError) as error:
        reason = " ".join(str(error).split())[:120]
        raise InputError(f"a corrupt MPO frame: {reason}", path=path) from None
    return frames


#: MPF image types (CIPA DC-007 §5.2.3.3.1, Pillow's names) that are a second eye.
_STEREO_MP_TYPES = ("Multi-Frame Image: (Disparity)", "Multi-Frame Image: (Multi-Angle)")


def mpo_carries_second_eye(data: bytes) -> bool:
    """Whether a JPEG's MPF holds a second eye: :func:`load_stereo_pair` would use it.

    A second image counts when its MP type says disparity or multi-angle, or, untyped
    (Pillow writes "Undefined"; 3D cameras write disparity), when it has the primary
    image's size and names no depth, matte or gain map: MPF also carries smaller
    thumbnails and an iPhone's auxiliary images, which are no eye. Only the headers
    are read (no decode).
    """
    if data[:2] != b"\xff\xd8" or b"MPF\x00" not in data[: 1 << 20]:
        return False
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(io.BytesIO(data)) as picture:
            if int(getattr(picture, "n_frames", 1)) < 2:
                return False
            entries = (getattr(picture, "mpinfo", None) or {}).get(0xB002) or []
            size = picture.size
            types = [e.get("Attribute", {}).get("MPType", "") for e in entries]
            if len(types) > 1 and types[1] in _STEREO_MP_TYPES:
                return True
            picture.seek(1)
            second = picture.size
            offsets = getattr(picture, "_MpoImageFile__mpoffsets", None) or []
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError, EOFError):
        return False  # the converter's own reader says what is wrong with the file
    if second != size or len(offsets) < 2:
        return False
    declared = entries[1].get("Size", 0) if len(entries) > 1 else 0
    if offsets[1] + declared > len(data):  # cut short: --stereo pair would refuse it
        return False
    head = data[offsets[1] : offsets[1] + (1 << 16)].lower()
    return not any(word in head for word in (b"depth", b"matte", b"gainmap", b"disparity"))


def load_stereo_pair(
    path: str | os.PathLike[str], stereo: str | os.PathLike[str] | None = None
) -> StereoPair:
    """Read a stereo pair.

    Parameters
    ----------
    path
        The left eye (with ``stereo`` a file), the image holding both (``"sbs"``/``"ou"``),
        or, with ``stereo=None``, a file that is a pair by itself: an Apple spatial HEIF
        (two images) or an MPO (two frames).
    stereo
        ``"sbs"``, ``"ou"``, the right eye's file, or None.

    Raises
    ------
    InputError
        A file that holds one image where two are needed (an MPO with one frame, a HEIF
        with one image), images of different sizes, unreadable files.
    """
    from conversion.depth.embedded import is_heif, read_heif_picture
    from lfd.files import read_regular_file

    file = Path(path)
    name = str(file)
    if stereo is not None and str(stereo) in PAIR_LAYOUTS:
        image = _read_any_picture(file)
        left, right = split_pair(image, str(stereo))
        return StereoPair(left, right, f"{file.name} ({stereo})")
    if stereo is not None:
        left, right = _read_any_picture(file), _read_any_picture(Path(stereo))
        return StereoPair(left, right, f"{file.name} + {Path(stereo).name}")
    data = read_regular_file(file)
    if is_heif(data):
        from conversion.depth.embedded import open_heif

        count = len(open_heif(data, name))
        if count < 2:
            raise InputError(
                "this HEIF holds one image, not a stereo pair (use --stereo RIGHT or sbs/ou)",
                path=name,
            )
        return StereoPair(
            read_heif_picture(file, 0), read_heif_picture(file, 1), f"{file.name} (spatial HEIF)"
        )
    frames = _mpo_frames(data, name)
    if frames is None and data[:2] == b"\xff\xd8":
        raise InputError(
            "this JPEG holds one image, not a stereo pair (an MPO holds two); give "
            "--stereo sbs, ou or the right eye",
            path=name,
        )
    if frames is None:
        raise InputError(
            "not a stereo file (an MPO or a spatial HEIF); give --stereo sbs, ou or the right eye",
            path=name,
        )
    if len(frames) < 2:
        raise InputError("this MPO holds one image, not a stereo pair", path=name)
    return StereoPair(frames[0], frames[1], f"{file.name} (MPO)")


def _read_any_picture(file: Path) -> NDArray[np.uint8]:
    """A picture file, HEIF included, as ``(H, W, 3)`` uint8."""
    from conversion.depth.embedded import is_heif, read_heif_picture
    from conversion.inputs import load_picture

    try:
        with open(file, "rb") as handle:
            head = handle.read(16)
    except OSError:
        head = b""  # load_picture reports a missing or unreadable file in one line
    if is_heif(head):
        return read_heif_picture(file)
    return load_picture(file)
