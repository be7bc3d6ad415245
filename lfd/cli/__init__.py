"""The ``lfd`` command line.

Subcommands live one module each in this package and load lazily (only the one you
run is imported), so ``lfd --help`` starts in well under a second. Register a new
command in :data:`COMMANDS` as ``name: ("module", "attribute", "one-line help")``.

Exit status: 0 success, 1 nothing found (``detect``) or some items failed (``kiosk``,
``batch``), 2 user-facing error (bad input, invalid profile, device error, a file that
cannot be read or written: one line on stderr, no traceback), 3 internal error (a bug:
one line that says so; ``lfd --debug ...`` or ``LFD_DEBUG=1`` prints the traceback),
130 interrupted.

:func:`main` is the one error boundary every command goes through: see
:func:`describe_failure` for how each kind of exception becomes a line and a status.
"""

from __future__ import annotations

import errno
import gc
import importlib
import importlib.util
import os
import sys
import traceback
from collections.abc import Sequence
from typing import NoReturn

import click

from lfd import __version__
from lfd.errors import LfdError, LfdPermissionError

__all__ = ["COMMANDS", "EXIT_INTERNAL", "EXIT_USER", "describe_failure", "main"]

#: Exit status of a user-facing failure (bad input, unreadable file, device error).
EXIT_USER = 2
#: Exit status of an unexpected internal error (a bug in lfd).
EXIT_INTERNAL = 3

#: name -> (module, attribute, short help). Modules load only when the command runs.
COMMANDS: dict[str, tuple[str, str, str]] = {
    "profiles": (
        "lfd.cli.profiles",
        "profiles",
        "List, show, import, export and validate display profiles.",
    ),
    "interlace": (
        "lfd.cli.interlace",
        "interlace",
        "Interlace a quilt or a folder of views for a panel.",
    ),
    "bench": ("lfd.cli.bench", "bench", "Benchmarks that measure speed and accuracy."),
    "demo": (
        "lfd.cli.demo",
        "demo",
        "Write a test quilt and interlace it (the README's main job).",
    ),
    "detect": (
        "lfd.cli.device",
        "detect",
        "Find attached lenticular panels and the monitors they drive.",
    ),
    "info": ("lfd.cli.device", "info", "Read one panel by URL and print its profile."),
    "emulate": ("lfd.cli.emulate", "emulate", "Run an emulated panel (no hardware needed)."),
    "udev-rules": (
        "lfd.cli.device",
        "udev_rules",
        "Print the udev rules that grant access to panels.",
    ),
    "show": ("lfd.cli.show", "show", "Show an image full-screen, 1:1, on the panel's monitor."),
    "convert": (
        "lfd.cli.convert",
        "convert",
        "Convert a 2D picture (and its depth) into a quilt and a panel image.",
    ),
    "views": (
        "lfd.cli.views",
        "views",
        "Render views of an image and its depth at given camera positions.",
    ),
    "play": (
        "lfd.cli.play",
        "play",
        "Play a quilt, RGB-D or panel image or video on the panel in real time.",
    ),
    "kiosk": (
        "lfd.cli.kiosk",
        "kiosk",
        "Run a playlist on the panel unattended (hot reload, watchdog, hot-plug).",
    ),
    "calibrate": (
        "lfd.cli.calibrate",
        "calibrate",
        "Measure a panel's lens (and tone) with a camera.",
    ),
    "batch": (
        "lfd.cli.batch",
        "batch",
        "Convert many pictures and videos for several panels, on Ray.",
    ),
    "models": (
        "lfd.cli.models",
        "models",
        "List and fetch the model weights lfd can use (never at conversion time).",
    ),
}


class LazyGroup(click.Group):
    """A click group whose subcommands are imported on first use."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(name for name, (module, _, _) in COMMANDS.items() if _module_exists(module))

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        entry = COMMANDS.get(cmd_name)
        if entry is None or not _module_exists(entry[0]):
            return None
        module_name, attribute, _ = entry
        return getattr(importlib.import_module(module_name), attribute)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        # `lfd --help` lists the one-line help from COMMANDS without importing any module.
        rows = [(name, COMMANDS[name][2]) for name in self.list_commands(ctx)]
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)


def _module_exists(module: str) -> bool:
    return importlib.util.find_spec(module) is not None


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="lfd")
@click.option(
    "--debug",
    is_flag=True,
    expose_value=False,
    is_eager=True,
    callback=lambda ctx, param, value: _set_debug(value),
    help="Print the full traceback of an error (also LFD_DEBUG=1).",
)
def cli() -> None:
    """lfd: detect, calibrate, profile and convert content for lenticular light field displays."""


#: Set by ``lfd --debug``; read by :func:`main` when an error reaches the boundary.
_debug = False


def _set_debug(value: bool) -> None:
    global _debug
    _debug = _debug or bool(value)


def _debug_requested() -> bool:
    return _debug or os.environ.get("LFD_DEBUG", "") not in ("", "0")


def _os_error_line(error: OSError) -> str:
    """``OSError`` as one line naming the file and the problem (no errno jargon)."""
    reason = error.strerror or str(error) or type(error).__name__
    if error.errno == errno.ENAMETOOLONG:
        reason = "file name too long (a path component is over 255 bytes)"
    elif error.errno == errno.ENOTDIR:
        reason = "a part of the path is a file, not a folder"
    names = [name for name in (error.filename, error.filename2) if name is not None]
    where = " -> ".join(
        os.fsdecode(name) if isinstance(name, bytes | str) else str(name) for name in names
    )
    return f"{where}: {reason}" if where else reason


def describe_failure(error: BaseException) -> tuple[str, int]:
    """The one line and the exit status for an exception that reached the CLI boundary.

    Parameters
    ----------
    error
        Anything a command raised.

    Returns
    -------
    tuple[str, int]
        ``(message, status)``: lfd's own errors and the conditions of the user's machine
        (a file that cannot be read or written, memory, input nested too deeply) are user
        errors, status :data:`EXIT_USER`; anything else is a bug, status :data:`EXIT_INTERNAL`,
        with a line that says so and how to see the traceback.
    """
    if isinstance(error, LfdError):
        return str(error), EXIT_USER
    if isinstance(error, OSError):
        return _os_error_line(error), EXIT_USER
    if isinstance(error, MemoryError):
        return "out of memory (the input is too large for this machine)", EXIT_USER
    if isinstance(error, RecursionError):
        return "input is nested too deeply to read", EXIT_USER
    detail = " ".join(str(error).split())[:300] or "no message"
    return (
        f"internal error: {type(error).__name__}: {detail} "
        "(a bug in lfd; rerun with 'lfd --debug ...' for the traceback)",
        EXIT_INTERNAL,
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; return the exit status instead of raising (testable as ``main([...])``).

    This is the error boundary of every command: whatever a command raises becomes one
    line on stderr and an exit status (see the module docstring and
    :func:`describe_failure`); ``--debug`` or ``LFD_DEBUG=1`` adds the traceback.
    """
    global _debug
    _debug = False
    try:
        status = cli.main(
            args=list(argv) if argv is not None else None, prog_name="lfd", standalone_mode=False
        )
    except click.exceptions.Exit as done:
        return int(done.exit_code or 0)
    except click.UsageError as error:
        # One line like every other user-facing error, with where to look.
        where = f" (see '{error.ctx.command_path} --help')" if error.ctx is not None else ""
        click.echo(f"lfd: error: {' '.join(error.format_message().split())}{where}", err=True)
        return EXIT_USER
    except click.ClickException as error:
        click.echo(f"lfd: error: {' '.join(error.format_message().split())}", err=True)
        return EXIT_USER
    except (click.exceptions.Abort, KeyboardInterrupt):
        click.echo("lfd: interrupted", err=True)
        return 130
    except BrokenPipeError:
        return 0
    except Exception as error:  # the boundary: every failure is one line and a status
        return _report_failure(error)
    # Commands return None (success) or an exit status such as 1 for "nothing found".
    return status if isinstance(status, int) else 0


def _report_failure(error: BaseException) -> int:
    message, status = describe_failure(error)
    if _debug_requested():
        traceback.print_exception(error, file=sys.stderr)
    try:
        click.echo(f"lfd: error: {message}", err=True)
        hint = getattr(error, "hint", "")
        if isinstance(error, LfdPermissionError) and hint:
            click.echo(f"lfd: fix: {hint}", err=True)
    except (OSError, ValueError):  # stderr itself is gone; the status still says it
        pass
    return status


def run() -> NoReturn:
    """The ``lfd`` program: :func:`main`, then exit with its status.

    Before exiting, every object is moved to the garbage collector's permanent
    generation (:func:`gc.freeze`), so the interpreter's final collection passes skip
    the large object graphs numba and OpenCV leave behind: 0.15 s of a 1.7 s
    ``lfd convert`` (measured). Objects are still released by reference counting and
    atexit handlers still run; every file lfd writes is closed (and fsynced) before
    this point. :func:`main` itself leaves the collector alone, so calling it in a
    long-lived process (tests, a kiosk) collects as usual.
    """
    status = main()
    sys.stdout.flush()
    sys.stderr.flush()
    gc.freeze()
    sys.exit(status)


if __name__ == "__main__":  # pragma: no cover
    run()
