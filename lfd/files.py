"""Reading user files within bounds, and writing outputs without ever losing an input.

Every command that reads a file a user names, or writes one, goes through here, so the
same rules hold everywhere:

- **Bounded reads** (:func:`read_regular_file`): only regular files are read (a device
  such as ``/dev/zero`` or a FIFO is refused at once, never read until memory runs out
  and never waited on: the file is opened with ``O_NONBLOCK`` and checked with
  ``fstat`` before any byte is read), and at most a cap of bytes.
- **Nothing lost** (:func:`check_not_input`): an output that is the same file as an
  input (the same path, a symbolic link to it, a hard link to it) is refused before
  any work is done; so are two outputs that are the same file.
- **Atomic outputs** (:func:`atomic_write_bytes`, :func:`atomic_output`): every output
  is written under a temporary name in its destination folder and renamed over the
  final name only when complete (POSIX ``rename`` is atomic), so a crash or a Ctrl-C
  leaves the old file or the new one, never a truncated one.

All failures are :class:`lfd.errors.InputError` (also a ``ValueError``) naming the file.

Public API
----------
- :func:`read_regular_file` ``(path, *, max_bytes) -> bytes``
- :func:`check_not_input` ``(outputs, inputs, *, output_folders=()) -> None``
- :func:`atomic_write_bytes` ``(path, data) -> Path``
- :func:`atomic_output` ``(path) -> ContextManager[Path]``
- :func:`make_folder` ``(folder) -> Path``
- :func:`describe_os_error` ``(error) -> str``
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import secrets
import stat
from collections.abc import Iterable, Iterator
from pathlib import Path

from lfd.errors import InputError

__all__ = [
    "MAX_INPUT_FILE_BYTES",
    "atomic_output",
    "atomic_write_bytes",
    "check_not_input",
    "describe_os_error",
    "make_folder",
    "read_regular_file",
]

#: Largest single input file read into memory (1 GiB): a 100 MP 16-bit RGBA PNG
#: compresses to well under this.
MAX_INPUT_FILE_BYTES = 1 << 30

#: Files of an input folder compared against the outputs (a folder of views or captures);
#: beyond this the folder is not a plausible input and is refused by its reader anyway.
_MAX_FOLDER_FILES = 10_000

PathLike = str | os.PathLike[str]


def describe_os_error(error: OSError) -> str:
    """``OSError`` as a short reason without errno jargon (the caller names the file)."""
    if error.errno == errno.ENAMETOOLONG:
        return "file name too long (a path component is over 255 bytes)"
    if error.errno == errno.ENOTDIR:
        return "a part of the path is a file, not a folder"
    if error.errno == errno.ELOOP:
        return "too many levels of symbolic links"
    return error.strerror or str(error) or type(error).__name__


def read_regular_file(path: PathLike, *, max_bytes: int = MAX_INPUT_FILE_BYTES) -> bytes:
    """The bytes of a regular file of at most ``max_bytes``.

    Parameters
    ----------
    path
        The file.
    max_bytes
        Cap on the size, bytes. The file is read to at most ``max_bytes + 1`` bytes,
        so a file that grows while it is read is refused too.

    Returns
    -------
    bytes
        The file's content.

    Raises
    ------
    InputError
        Missing, unreadable, a folder, not a regular file (a device, FIFO or socket:
        refused without reading or blocking), or larger than ``max_bytes``.
    """
    name = os.fspath(path)
    try:
        # O_NONBLOCK: opening a FIFO with no writer returns at once instead of waiting.
        descriptor = os.open(name, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as error:
        if error.errno == errno.ENOENT:
            raise InputError("no such file", path=name) from None
        raise InputError(f"cannot read: {describe_os_error(error)}", path=name) from None
    try:
        info = os.fstat(descriptor)
        if stat.S_ISDIR(info.st_mode):
            raise InputError("is a folder, not a file", path=name)
        if not stat.S_ISREG(info.st_mode):
            raise InputError(
                "not a regular file (a device, pipe or socket): refusing to read it", path=name
            )
        if info.st_size > max_bytes:
            raise InputError(
                f"{info.st_size} bytes is over the {max_bytes}-byte limit for this input",
                path=name,
            )
        chunks = []
        remaining = max_bytes + 1
        while remaining > 0:
            # The whole file in one read where the OS allows (one buffer, no join copy).
            chunk = os.read(descriptor, min(remaining, max(info.st_size + 1, 1 << 16)))
            if not chunk:
                break
            chunks.append(chunk)
            remaining -= len(chunk)
    except OSError as error:
        raise InputError(f"cannot read: {describe_os_error(error)}", path=name) from None
    finally:
        os.close(descriptor)
    data = b"".join(chunks)
    if len(data) > max_bytes:
        raise InputError(f"grew past the {max_bytes}-byte limit while read", path=name)
    return data


def _identity(path: Path) -> tuple[int, int] | None:
    """``(st_dev, st_ino)`` of what a path names (links followed), or None if nothing is there."""
    try:
        info = path.stat()
    except (OSError, ValueError):
        return None
    return info.st_dev, info.st_ino


def _input_files(inputs: Iterable[PathLike | None]) -> Iterator[Path]:
    """Each input file, and the files in input folders (two levels deep)."""
    for item in inputs:
        if item is None:
            continue
        path = Path(item)
        try:
            is_dir = path.is_dir()
        except (OSError, ValueError):
            continue
        if not is_dir:
            yield path
            continue
        count = 0
        for root, folders, files in os.walk(path):
            if Path(root) != path:
                folders.clear()  # the folder and its direct sub-folders only
            for file in files:
                count += 1
                if count > _MAX_FOLDER_FILES:
                    return
                yield Path(root) / file


def _check_folder_path(output: Path) -> None:
    """Refuse an output whose folder path runs through a file, or ends in a folder that
    cannot be written (read-only, immutable, no permission): before any work is done."""
    for part in output.parents:
        try:
            exists, is_dir = part.exists(), part.is_dir()
        except (OSError, ValueError):  # a name too long to look up: the write will say so
            return
        if not exists:
            continue
        if not is_dir:
            raise InputError(
                f"cannot write: a part of the path is a file, not a folder ({part})",
                path=str(output),
            )
        # access() sees read-only mounts and immutable folders even for root.
        if not os.access(part, os.W_OK | os.X_OK):
            raise InputError(
                f"cannot write: the folder {part} is not writable "
                "(read-only, immutable or no permission)",
                path=str(output),
            )
        return


def check_not_input(
    outputs: Iterable[PathLike | None],
    inputs: Iterable[PathLike | None],
    *,
    output_folders: Iterable[tuple[PathLike | None, str]] = (),
) -> None:
    """Refuse outputs that would overwrite an input, or each other.

    Files are compared by identity (device and inode, symbolic links followed), so the
    same file under another path, through a symbolic link or a hard link is caught.

    Parameters
    ----------
    outputs
        Files the command will write (None entries are skipped).
    inputs
        Files (or folders of files) the command reads.
    output_folders
        ``(folder, pattern)``: the command writes files whose names match the regular
        expression ``pattern`` into ``folder``; an input there with such a name is refused.

    Raises
    ------
    InputError
        An output is an input, two outputs are the same file, or an output's folder
        path runs through a file (checked here so a long job fails before it starts).
    """
    folders = [
        (None if folder is None else Path(folder), pattern) for folder, pattern in output_folders
    ]
    # An output folder is checked as the folder of a file in it.
    for item in [*outputs, *(folder / "-" for folder, _ in folders if folder is not None)]:
        if item is not None:
            _check_folder_path(Path(item))
    sources: dict[tuple[int, int], Path] = {}
    for file in _input_files(inputs):
        identity = _identity(file)
        if identity is not None:
            sources.setdefault(identity, file)
    by_path: dict[str, Path] = {}
    by_identity: dict[tuple[int, int], Path] = {}
    for item in outputs:
        if item is None:
            continue
        output = Path(item)
        identity = _identity(output)
        if identity is not None and identity in sources:
            raise InputError(
                f"is the same file as the input {sources[identity]}: refusing to overwrite an "
                "input (choose another output name)",
                path=str(output),
            )
        key = os.path.normpath(os.path.abspath(output))
        twin = by_path.get(key) or (by_identity.get(identity) if identity else None)
        if twin is not None:
            raise InputError(f"is named twice as an output (also as {twin})", path=str(output))
        by_path[key] = output
        if identity is not None:
            by_identity[identity] = output
    for folder, pattern in folders:
        if folder is None:
            continue
        folder_identity = _identity(folder)
        if folder_identity is None:
            continue
        names = re.compile(pattern)
        for file in sources.values():
            if names.fullmatch(file.name) and _identity(file.parent) == folder_identity:
                raise InputError(
                    f"is an input, and {folder} is where outputs of that name are written: "
                    "refusing to overwrite it (choose another output folder)",
                    path=str(file),
                )


def make_folder(folder: PathLike) -> Path:
    """Create a folder and its parents (an existing folder is fine).

    Raises
    ------
    InputError
        A part of the path is a file, or the folder cannot be created (read-only,
        immutable, permission, name too long): one line naming the folder and why.
    """
    path = Path(folder)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        existing = next((part for part in (path, *path.parents) if part.exists()), None)
        if existing is not None and not existing.is_dir():
            problem = f"a part of the path is a file, not a folder ({existing})"
        else:
            problem = describe_os_error(error)
        raise InputError(f"cannot create the folder: {problem}", path=str(path)) from None
    return path


def _temporary_name(final: Path) -> Path:
    # Same folder (the rename must not cross filesystems); the final extension is kept
    # because some writers (OpenCV's VideoWriter) pick the format from it.
    return final.with_name(f".{final.stem}.{os.getpid()}.{secrets.token_hex(4)}.tmp{final.suffix}")


@contextlib.contextmanager
def atomic_output(path: PathLike) -> Iterator[Path]:
    """A temporary path to write ``path`` under, renamed over ``path`` when the block ends.

    For writers that take a file name (OpenCV's ``VideoWriter``, ``imwriteanimation``).
    On any exception (Ctrl-C included) the temporary file is removed and the final name
    is left as it was.

    Raises
    ------
    InputError
        The folder does not exist or cannot be written, or the writer produced no file.
    """
    final = Path(path)
    folder = final.parent
    if not folder.is_dir():
        reason = "is a file, not a folder" if folder.exists() else "does not exist"
        raise InputError(f"cannot write: the folder {folder} {reason}", path=str(final))
    temporary = _temporary_name(final)
    try:
        yield temporary
        if not temporary.is_file() or temporary.stat().st_size == 0:
            raise InputError("cannot write: the writer produced no file", path=str(final))
        os.replace(temporary, final)
    except OSError as error:
        raise InputError(f"cannot write: {describe_os_error(error)}", path=str(final)) from None
    finally:
        with contextlib.suppress(OSError):
            temporary.unlink()


def atomic_write_bytes(path: PathLike, data: bytes, *, sync_folder: bool = True) -> Path:
    """Write bytes so the file is, at every instant, the old content or the new.

    The bytes go to a temporary file in the same folder, are flushed to disk, and the
    file is renamed over ``path``; with ``sync_folder`` the folder entry is flushed too
    (POSIX), so the rename itself survives a power cut. Without it the file is still
    never seen half-written, only possibly the old version after a power cut: what
    writers of many images (a folder of views) choose, one folder flush per file being
    their largest cost on slow disks.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    InputError
        The file cannot be written (the message names it and says why).
    """
    final = Path(path)
    temporary = _temporary_name(final)
    try:
        # 0o666 lets the umask decide the mode, as a plain open() would (tempfile's
        # 0o600 would leave a private file behind after the rename).
        descriptor = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    except OSError as error:
        raise InputError(f"cannot write: {describe_os_error(error)}", path=str(final)) from None
    try:
        with os.fdopen(descriptor, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, final)
        if sync_folder:
            _fsync_folder(final.parent)
    except OSError as error:
        temporary.unlink(missing_ok=True)
        raise InputError(f"cannot write: {describe_os_error(error)}", path=str(final)) from None
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    return final


def _fsync_folder(folder: Path) -> None:
    # The rename is durable only once the directory entry is on disk (POSIX).
    if os.name != "posix":
        return
    descriptor = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)
