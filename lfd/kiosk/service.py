"""A systemd user unit that runs ``lfd kiosk`` at login and restarts it when it fails.

Public API
----------
- :func:`unit_text`: the ``lfd-kiosk.service`` file's text.
- :func:`install_user_unit`: write it (atomically) into the user's systemd folder.
- :func:`user_unit_dir`: ``$XDG_CONFIG_HOME/systemd/user`` (``~/.config/systemd/user``).

References
----------
- ``systemd.service(5)``: ``Type=notify``, ``WatchdogSec=``, ``Restart=on-failure``,
  ``NotifyAccess=``; ``systemd.unit(5)``: user units and ``graphical-session.target``;
  ``systemd.exec(5)``: ``Environment=``.
"""

from __future__ import annotations

import os
import shlex
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

__all__ = [
    "UNIT_NAME",
    "install_user_unit",
    "unit_text",
    "user_unit_dir",
    "write_text_atomically",
]

UNIT_NAME = "lfd-kiosk.service"
#: Watchdog timeout written into the unit, seconds; the kiosk pings at half of it.
DEFAULT_WATCHDOG_SECONDS = 30


def user_unit_dir() -> Path:
    """Where systemd looks for a user's units: ``$XDG_CONFIG_HOME/systemd/user``."""
    config = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(config) / "systemd" / "user"


def unit_text(
    arguments: Sequence[str],
    *,
    display: str | None = None,
    watchdog_seconds: int = DEFAULT_WATCHDOG_SECONDS,
    executable: str | None = None,
) -> str:
    """The unit file that runs ``lfd kiosk ARGUMENTS``.

    Parameters
    ----------
    arguments
        What follows ``lfd kiosk`` (the playlist made absolute by the caller, options).
    display
        The X display to run on (``$DISPLAY`` at install time), written as ``Environment=``.
    watchdog_seconds
        ``WatchdogSec=``: systemd restarts the kiosk when no ``WATCHDOG=1`` came for this long.
    executable
        The Python interpreter (default: this one), so the unit runs the same installation.

    Returns
    -------
    str
    """
    python = executable or sys.executable
    command = shlex.join([python, "-m", "lfd", "kiosk", *arguments])
    environment = f"Environment=DISPLAY={display}\n" if display else ""
    return (
        "# Written by `lfd kiosk --install-service`; rerun it to update.\n"
        "[Unit]\n"
        "Description=lfd kiosk: a playlist on the light field display\n"
        "After=graphical-session.target\n"
        "PartOf=graphical-session.target\n"
        "# Never stop restarting: a kiosk whose X server restarts must come back with it.\n"
        "StartLimitIntervalSec=0\n"
        "\n"
        "[Service]\n"
        "Type=notify\n"
        "NotifyAccess=main\n"
        f"ExecStart={command}\n"
        f"{environment}"
        f"WatchdogSec={int(watchdog_seconds)}\n"
        "Restart=on-failure\n"
        "RestartSec=5\n"
        "TimeoutStopSec=15\n"
        "\n"
        "[Install]\n"
        "WantedBy=graphical-session.target default.target\n"
    )


def write_text_atomically(path: Path, text: str, *, mode: int = 0o644) -> Path:
    """Write a text file under a temporary name in its folder, then rename it into place.

    A crash or a signal leaves the old file or the new one, never a truncated one (POSIX
    ``rename`` is atomic within a file system).

    Raises
    ------
    OSError
        The folder cannot be written.
    """
    path = Path(path)
    handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(handle, "w", encoding="utf-8") as stream:
            stream.write(text)
            stream.flush()
            os.fsync(stream.fileno())
        os.chmod(temporary, mode)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path


def install_user_unit(text: str, directory: Path | None = None) -> Path:
    """Write the unit into ``directory`` (default :func:`user_unit_dir`), atomically.

    Returns
    -------
    Path
        The unit file.

    Raises
    ------
    OSError
        The folder cannot be created or written.
    """
    directory = directory or user_unit_dir()
    directory.mkdir(parents=True, exist_ok=True)
    return write_text_atomically(directory / UNIT_NAME, text)
