"""``file://`` and ``volume://``: calibration that comes as a file, not over a byte transport.

Looking Glass Portrait, Go and later units show up as a USB drive holding
``LKG_calibration/visual.json``; a ``volume:///media/LKG`` URL names such a drive by its mount
point, a ``file:///path/visual.json`` URL any copy of the file. :func:`read_calibration_file`
reads either; :func:`find_calibration_volumes` lists the mounted drives that have the file.

The scan is bounded: it looks only at mount points and at the first two directory levels
below the usual removable-media roots (``/media/<user>/<label>``, ``/run/media/<user>/<label>``,
``/mnt/<label>``, ``/Volumes/<label>``, drive letters on Windows), and checks one fixed
relative path in each. It never walks a disk.

Public API
----------
read_calibration_file, calibration_file_path, find_calibration_volumes, VolumeSource,
CALIBRATION_RELATIVE_PATH

References
----------
.. [1] kainino0x/holoplay-webxr #3 (the Portrait's drive, ``LKG_calibration/visual.json``).
.. [2] VirtualHPS ``Form1.cs`` (scans removable drives for that path).
"""

from __future__ import annotations

import json
import re
import string
import sys
from collections.abc import Iterable
from pathlib import Path, PurePosixPath

from lfd.errors import (
    DeviceNotFoundError,
    InvalidUrlError,
    LfdPermissionError,
    TransportError,
)
from lfd.transport.base import DeviceInfo
from lfd.transport.url import DeviceUrl, FileUrl, VolumeUrl, parse_device_url

__all__ = [
    "CALIBRATION_RELATIVE_PATH",
    "MAX_CALIBRATION_BYTES",
    "VolumeSource",
    "calibration_file_path",
    "find_calibration_volumes",
    "read_calibration_file",
]

#: Where a calibration drive keeps its file, relative to the mount point.
CALIBRATION_RELATIVE_PATH = PurePosixPath("LKG_calibration/visual.json")
#: A visual.json is about a kilobyte; anything past this is not one.
MAX_CALIBRATION_BYTES = 1 << 20

_LINUX_MEDIA_ROOTS = ("/media", "/run/media", "/mnt")
_MACOS_MEDIA_ROOTS = ("/Volumes",)
_PROC_MOUNTS = Path("/proc/mounts")
_OCTAL_ESCAPE = re.compile(r"\\([0-7]{3})")


def calibration_file_path(url: str | DeviceUrl) -> Path:
    """The file a ``file://`` or ``volume://`` URL reads.

    Raises
    ------
    InvalidUrlError
        The URL is of another scheme.
    """
    parsed = parse_device_url(url)
    if isinstance(parsed, FileUrl):
        return Path(parsed.path)
    if isinstance(parsed, VolumeUrl):
        return Path(parsed.path) / CALIBRATION_RELATIVE_PATH
    raise InvalidUrlError(
        str(parsed), f"{parsed.scheme}:// is a byte transport; use open_transport() for it"
    )


def read_calibration_file(url: str | DeviceUrl, *, max_bytes: int = MAX_CALIBRATION_BYTES) -> bytes:
    """Read the calibration file a ``file://`` or ``volume://`` URL names.

    Parameters
    ----------
    url
        ``file:///path/visual.json`` or ``volume:///media/LKG``.
    max_bytes
        Refuse files larger than this (a wrong path that names a disk image, say).

    Returns
    -------
    bytes
        The file's content, undecoded (:mod:`lfd.profiles.looking_glass` parses it).

    Raises
    ------
    DeviceNotFoundError
        The file (or the volume's ``LKG_calibration/visual.json``) does not exist.
    LfdPermissionError
        The file exists but cannot be read.
    TransportError
        It is not a regular file, is larger than ``max_bytes``, or reading failed.
    InvalidUrlError
        The URL is of another scheme.
    """
    path = calibration_file_path(url)
    address = str(parse_device_url(url))
    try:
        with path.open("rb") as stream:
            data = stream.read(max_bytes + 1)
    except FileNotFoundError as error:
        raise DeviceNotFoundError(f"{address}: no file {path}", address=address) from error
    except PermissionError as error:
        raise LfdPermissionError(
            f"{address}: cannot read {path}",
            address=address,
            hint="check the file's permissions or the volume's mount options",
        ) from error
    except IsADirectoryError as error:
        raise TransportError(f"{address}: {path} is a directory", address=address) from error
    except OSError as error:
        raise TransportError(
            f"{address}: reading {path} failed: {error}", address=address
        ) from error
    if len(data) > max_bytes:
        raise TransportError(
            f"{address}: {path} is larger than {max_bytes} bytes; not a calibration file",
            address=address,
        )
    return data


def _default_mount_roots() -> list[Path]:
    if sys.platform == "darwin":
        return [Path(root) for root in _MACOS_MEDIA_ROOTS]
    if sys.platform == "win32":
        return [Path(f"{letter}:\\") for letter in string.ascii_uppercase]
    return [Path(root) for root in _LINUX_MEDIA_ROOTS]


def _mount_points_under(roots: Iterable[Path], proc_mounts: Path) -> list[Path]:
    # Mount points from /proc/mounts that lie under one of the roots (deeper than the two
    # levels the directory scan covers, e.g. /media/user/disk/partition).
    try:
        lines = proc_mounts.read_text(errors="replace").splitlines()
    except OSError:
        return []
    points = []
    for line in lines:
        fields = line.split()
        if len(fields) < 2:
            continue
        # /proc/mounts escapes spaces and tabs in paths as octal (\040, \011).
        point = Path(_OCTAL_ESCAPE.sub(lambda m: chr(int(m.group(1), 8)), fields[1]))
        if any(point == root or root in point.parents for root in roots):
            points.append(point)
    return points


def _candidate_directories(root: Path) -> list[Path]:
    # root, root/*, root/*/* -- directories only, symlinks not followed below the first level.
    candidates = [root]
    try:
        children = [child for child in root.iterdir() if child.is_dir()]
    except OSError:
        return candidates
    for child in sorted(children):
        candidates.append(child)
        if child.is_symlink():
            continue  # /Volumes/"Macintosh HD" -> /: look at it, not into it
        try:
            candidates.extend(sorted(g for g in child.iterdir() if g.is_dir()))
        except OSError:
            continue
    return candidates


def find_calibration_volumes(
    mount_roots: Iterable[str | Path] | None = None, *, proc_mounts: Path = _PROC_MOUNTS
) -> list[Path]:
    """Mounted volumes that hold ``LKG_calibration/visual.json``.

    Parameters
    ----------
    mount_roots
        Directories under which removable media are mounted; default ``/media``,
        ``/run/media`` and ``/mnt`` (Linux), ``/Volumes`` (macOS), ``A:\\`` to ``Z:\\``
        (Windows). Each root and its first two levels of subdirectories are checked.
    proc_mounts
        The mount table consulted for deeper mount points under the roots (Linux).

    Returns
    -------
    list of Path
        Mount points (the directory containing ``LKG_calibration``), sorted, no duplicates.
    """
    roots = _default_mount_roots() if mount_roots is None else [Path(r) for r in mount_roots]
    candidates: list[Path] = []
    for root in roots:
        candidates.extend(_candidate_directories(root))
    candidates.extend(_mount_points_under(roots, proc_mounts))
    found = set()
    for directory in candidates:
        try:
            if (directory / CALIBRATION_RELATIVE_PATH).is_file():
                found.add(directory)
        except OSError:
            continue
    return sorted(found)


def _serial_from_visual_json(path: Path) -> str | None:
    try:
        with path.open("rb") as stream:
            document = json.loads(stream.read(MAX_CALIBRATION_BYTES))
    except (OSError, ValueError):
        return None
    serial = document.get("serial") if isinstance(document, dict) else None
    return serial if isinstance(serial, str) and serial else None


class VolumeSource:
    """Discovery of calibration drives, in the shape of the transport backends."""

    SCHEMES = ("volume",)

    @staticmethod
    def detect(mount_roots: Iterable[str | Path] | None = None) -> list[DeviceInfo]:
        """One :class:`DeviceInfo` per calibration volume; ``serial`` is visual.json's."""
        return [
            DeviceInfo(
                url=VolumeUrl(str(volume)),
                vid=None,
                pid=None,
                serial=_serial_from_visual_json(volume / CALIBRATION_RELATIVE_PATH),
                product=None,
                manufacturer=None,
                transport="volume",
            )
            for volume in find_calibration_volumes(mount_roots)
        ]
