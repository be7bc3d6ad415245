"""The user profile store: one profile per unit, keyed by serial, read by kiosks at start.

Location: ``$LFD_PROFILE_DIR`` if set, else ``<XDG data dir>/lfd/profiles``
(``~/.local/share/lfd/profiles`` on Linux).

Layout::

    <store>/
        .lock                      writers serialise on this file lock
        <key>.json                 the unit's current profile (lfd format)
        history/<key>.<stamp>.json previous versions, newest last

Guarantees:

- Writes are atomic (temporary file, fsync, rename, fsync of the folder): a reader sees
  the old profile or the new one, never a broken one, even after a crash mid-write.
- Concurrent writers (several processes) are serialised by a file lock.
- Saving keeps the previous version in ``history/`` (the last :data:`HISTORY_LIMIT`).
- A serial becomes a file name only through :func:`serial_to_key`, which maps any
  string (``../../x``, NUL, 10 kB) to a safe, unique name.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING

from lfd.errors import ProfileError, ProfileNotFoundError, StoreError

if TYPE_CHECKING:
    from lfd.profiles.model import DisplayProfile

# lfd.profiles.io (and with it pydantic) loads on the first read or write, so that asking
# whether a serial is stored (``in``) costs no pydantic import (issue 12 §6).

__all__ = ["HISTORY_LIMIT", "ProfileStore", "default_store_dir", "serial_to_key"]

#: Versions kept per unit in ``history/``.
HISTORY_LIMIT = 20
#: Seconds a writer waits for the lock before giving up.
LOCK_TIMEOUT_S = 30.0
#: Longest key kept verbatim; longer ones are cut and suffixed with a hash.
MAX_KEY_LENGTH = 96

_SAFE = re.compile(r"[A-Za-z0-9_\-]")
_WINDOWS_RESERVED = {
    "CON",
    "PRN",
    "AUX",
    "NUL",
    *(f"COM{i}" for i in range(10)),
    *(f"LPT{i}" for i in range(10)),
}


def default_store_dir() -> Path:
    """``$LFD_PROFILE_DIR``, else the XDG user data dir's ``lfd/profiles``."""
    override = os.environ.get("LFD_PROFILE_DIR")
    if override:
        return Path(override).expanduser()
    import platformdirs

    return Path(platformdirs.user_data_dir("lfd", appauthor=False)) / "profiles"


def serial_to_key(serial: str) -> str:
    """A file-name-safe, injective key for a device serial.

    Letters, digits, ``-`` and ``_`` are kept; every other character (``.``, ``/``, NUL,
    non-ASCII, ...) becomes ``~XX`` per UTF-8 byte, so distinct serials give distinct
    keys and no key can leave the store folder. Keys over :data:`MAX_KEY_LENGTH` are
    cut and suffixed with a SHA-256 prefix of the serial.

    Raises
    ------
    ProfileError
        The serial is empty or only whitespace.

    Examples
    --------
    >>> serial_to_key("LKG-P00655")
    'LKG-P00655'
    >>> serial_to_key("../../x")
    '~2E~2E~2F~2E~2E~2Fx'
    """
    if not serial or not serial.strip():
        raise ProfileError("an empty serial cannot key a profile", field="identity.serial")
    parts = []
    for char in serial:
        if _SAFE.fullmatch(char):
            parts.append(char)
        else:
            parts.extend(f"~{byte:02X}" for byte in char.encode("utf-8", "surrogatepass"))
    key = "".join(parts)
    if key.upper() in _WINDOWS_RESERVED:
        key = "~" + key
    if len(key) > MAX_KEY_LENGTH:
        digest = hashlib.sha256(serial.encode("utf-8", "surrogatepass")).hexdigest()[:16]
        key = f"{key[: MAX_KEY_LENGTH - 18]}~~{digest}"
    return key


def _load_keyed(path: Path) -> DisplayProfile:
    """A store file's profile, checked to be the unit its file name says.

    Raises
    ------
    ProfileError
        Invalid, or its serial's key is not the file name (a file copied or renamed by
        hand under another unit's serial would otherwise be served as that unit).
    """
    from lfd.profiles.io import load_profile_file

    profile = load_profile_file(path)
    serial = profile.identity.serial or ""
    if not serial.strip() or serial_to_key(serial) != path.stem:
        shown = serial if len(serial) <= 60 else serial[:57] + "..."
        raise ProfileError(
            f"holds the profile of serial '{shown}', not of the unit its name says "
            f"({path.stem}): copied or renamed by hand? Re-import it with lfd profiles import",
            field="identity.serial",
            source=str(path),
        )
    return profile


class ProfileStore:
    """The per-unit profile store at ``root`` (default :func:`default_store_dir`)."""

    def __init__(self, root: str | os.PathLike[str] | None = None) -> None:
        self.root = Path(root) if root is not None else default_store_dir()

    def __repr__(self) -> str:
        return f"ProfileStore({str(self.root)!r})"

    # -- reading (lock-free: renames are atomic) -------------------------------------

    def path_for(self, serial: str) -> Path:
        """Where the profile of a serial lives (whether or not it exists)."""
        return self.root / f"{serial_to_key(serial)}.json"

    def __contains__(self, serial: object) -> bool:
        return isinstance(serial, str) and bool(serial.strip()) and self.path_for(serial).is_file()

    def load(self, serial: str) -> DisplayProfile:
        """The stored profile of a unit.

        Raises
        ------
        ProfileNotFoundError
            No profile is stored for that serial.
        ProfileError
            The stored file is invalid (it was edited by hand).
        """
        path = self.path_for(serial)
        if not path.is_file():
            raise ProfileNotFoundError(serial, available=self.serials())
        return _load_keyed(path)

    def serials(self) -> list[str]:
        """Serials of every stored unit (read from the files, not the keys), sorted."""
        return sorted(profile.identity.serial or "" for profile in self.profiles())

    def profiles(self) -> list[DisplayProfile]:
        """Every valid stored profile; invalid files are skipped (see :meth:`check`)."""
        found = []
        for path in sorted(self.root.glob("*.json")) if self.root.is_dir() else []:
            try:
                found.append(_load_keyed(path))
            except ProfileError:
                continue
        return found

    def check(self) -> list[tuple[Path, str]]:
        """Files in the store that do not load, with the reason."""
        bad = []
        for path in sorted(self.root.glob("*.json")) if self.root.is_dir() else []:
            try:
                _load_keyed(path)
            except ProfileError as error:
                bad.append((path, str(error)))
        return bad

    def history(self, serial: str) -> list[Path]:
        """Previous versions of a unit's profile, oldest first."""
        key = serial_to_key(serial)
        folder = self.root / "history"
        return sorted(folder.glob(f"{key}.*.json")) if folder.is_dir() else []

    # -- writing (serialised by a file lock) -------------------------------------------

    def save(self, profile: DisplayProfile) -> Path:
        """Store a unit's profile, keeping the previous version in ``history/``.

        Raises
        ------
        ProfileError
            The profile has no serial (templates are not units).
        StoreError
            The store cannot be written or locked within :data:`LOCK_TIMEOUT_S`.
        """
        serial = profile.identity.serial
        if not serial or not serial.strip():
            raise ProfileError(
                "a profile needs a serial to be stored (templates are not units)",
                field="identity.serial",
            )
        from lfd.profiles.io import atomic_write_text

        path = self.path_for(serial)
        text = profile.to_json()
        with self._lock():
            if path.is_file():
                self._archive(path)
            atomic_write_text(path, text)
        return path

    def delete(self, serial: str) -> None:
        """Remove a unit's profile (its history stays)."""
        path = self.path_for(serial)
        with self._lock():
            if not path.is_file():
                raise ProfileNotFoundError(serial, available=self.serials())
            self._archive(path)
            path.unlink()

    def _archive(self, path: Path) -> None:
        folder = self.root / "history"
        stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%S%fZ")
        target = folder / f"{path.stem}.{stamp}.json"
        # Copy, never move: the current file must exist at every instant for readers.
        try:
            folder.mkdir(parents=True, exist_ok=True)
            temporary = folder / f".{target.name}.tmp"
            shutil.copyfile(path, temporary)
            os.replace(temporary, target)
        except OSError as error:
            raise StoreError(
                f"cannot keep the previous version of {path}: {error}", path=str(path)
            ) from None
        for old in sorted(folder.glob(f"{path.stem}.*.json"))[:-HISTORY_LIMIT]:
            old.unlink(missing_ok=True)

    @contextmanager
    def _lock(self) -> Iterator[None]:
        """Hold the store's writer lock (filelock is imported here: kiosks that only read skip it)."""
        import filelock

        try:
            self.root.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise StoreError(
                f"cannot create the profile store {self.root}: {error.strerror}",
                path=str(self.root),
            ) from None
        lock = filelock.FileLock(str(self.root / ".lock"), timeout=LOCK_TIMEOUT_S)
        try:
            lock.acquire()
        except filelock.Timeout:
            raise StoreError(
                f"the profile store {self.root} is locked by another writer for over {LOCK_TIMEOUT_S:.0f} s",
                path=str(self.root),
            ) from None
        except OSError as error:
            raise StoreError(
                f"cannot lock the profile store {self.root}: {error.strerror}", path=str(self.root)
            ) from None
        try:
            yield
        finally:
            lock.release()
