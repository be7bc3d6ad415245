"""Reading and writing profile files, in lfd's format or Looking Glass ``visual.json``.

Files are written atomically (temporary file in the same folder, fsync, rename, fsync
of the folder), so a crash mid-write leaves either the old file or the new one, never
half of one.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Literal

from lfd.errors import InputError, ProfileError, StoreError
from lfd.files import atomic_write_bytes, make_folder, read_regular_file
from lfd.profiles.jsontext import decode_json_object
from lfd.profiles.looking_glass import dumps_visual_json, is_visual_json, profile_from_visual_json
from lfd.profiles.model import DisplayProfile, profile_from_dict

__all__ = [
    "FORMATS",
    "ProfileFormat",
    "atomic_write_text",
    "dumps_profile",
    "load_profile_file",
    "loads_profile",
    "save_profile_file",
]

ProfileFormat = Literal["lfd", "looking-glass"]
FORMATS: tuple[ProfileFormat, ...] = ("lfd", "looking-glass")

#: A profile file larger than this is not a profile (and must not exhaust memory).
MAX_PROFILE_BYTES = 4 * 1024 * 1024


def loads_profile(text: str | bytes, *, source: str | None = None) -> DisplayProfile:
    """Parse profile text in either format (detected from its fields)."""
    data = decode_json_object(text, source=source)
    if is_visual_json(data):
        return profile_from_visual_json(data, source=source)
    if "schema_version" in data:
        return profile_from_dict(data, source=source)
    raise ProfileError(
        "neither an lfd profile (no schema_version) nor a Looking Glass calibration "
        "(no pitch/slope)",
        source=source,
    )


def load_profile_file(path: str | os.PathLike[str]) -> DisplayProfile:
    """Read a profile file (lfd JSON or ``visual.json``).

    Raises
    ------
    ProfileError
        Unreadable, too large, malformed or invalid; one line naming the file and field.
    """
    path = Path(path)
    try:
        # Regular files only, at most the cap: /dev/zero and FIFOs are refused unread.
        data = read_regular_file(path, max_bytes=MAX_PROFILE_BYTES)
    except InputError as error:
        raise ProfileError(error.problem, source=str(path)) from None
    return loads_profile(data, source=str(path))


def dumps_profile(profile: DisplayProfile, fmt: ProfileFormat = "lfd") -> str:
    """Serialise a profile as text in a format."""
    if fmt == "lfd":
        return profile.to_json()
    if fmt == "looking-glass":
        return dumps_visual_json(profile)
    raise ProfileError(f"unknown format '{fmt}' (known: {', '.join(FORMATS)})")


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write text so the file is, at every instant, either the old content or the new.

    The folder is created when missing (:func:`lfd.files.atomic_write_bytes` does the rest).

    Raises
    ------
    StoreError
        The folder or the file cannot be written (one line naming it and why).
    """
    path = Path(path)
    try:
        make_folder(path.parent)
        atomic_write_bytes(path, text.encode("utf-8"))
    except InputError as error:
        raise StoreError(f"cannot write {path}: {error.message}", path=str(path)) from None


def save_profile_file(
    profile: DisplayProfile, path: str | os.PathLike[str], fmt: ProfileFormat = "lfd"
) -> None:
    """Write a profile to a file atomically."""
    atomic_write_text(path, dumps_profile(profile, fmt))
