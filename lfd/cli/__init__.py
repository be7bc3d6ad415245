"""The ``lfd`` command line.

Subcommands live one module each in this package and load lazily (only the one you
run is imported), so ``lfd --help`` starts in well under a second. Register a new
command in :data:`COMMANDS` as ``name: ("module", "attribute", "one-line help")``.

Exit status: 0 success, 1 nothing found (``detect``), 2 user-facing error (bad input,
invalid profile, device error: one line on stderr, no traceback), 130 interrupted.
"""

from __future__ import annotations

import gc
import importlib
import importlib.util
import sys
from collections.abc import Sequence
from typing import NoReturn

import click

from lfd import __version__
from lfd.errors import LfdError, LfdPermissionError

__all__ = ["COMMANDS", "main"]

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
    "calibrate": (
        "lfd.cli.calibrate",
        "calibrate",
        "Measure a panel's lens (and tone) with a camera.",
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
def cli() -> None:
    """lfd: detect, calibrate, profile and convert content for lenticular light field displays."""


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; return the exit status instead of raising (testable as ``main([...])``)."""
    try:
        status = cli.main(
            args=list(argv) if argv is not None else None, prog_name="lfd", standalone_mode=False
        )
    except LfdError as error:
        click.echo(f"lfd: error: {error}", err=True)
        hint = getattr(error, "hint", "")
        if isinstance(error, LfdPermissionError) and hint:
            click.echo(f"lfd: fix: {hint}", err=True)
        return 2
    except click.exceptions.Exit as done:
        return int(done.exit_code or 0)
    except click.UsageError as error:
        # One line like every other user-facing error, with where to look.
        where = f" (see '{error.ctx.command_path} --help')" if error.ctx is not None else ""
        click.echo(f"lfd: error: {' '.join(error.format_message().split())}{where}", err=True)
        return 2
    except click.ClickException as error:
        click.echo(f"lfd: error: {' '.join(error.format_message().split())}", err=True)
        return 2
    except click.exceptions.Abort:
        click.echo("lfd: interrupted", err=True)
        return 130
    except KeyboardInterrupt:
        click.echo("lfd: interrupted", err=True)
        return 130
    except BrokenPipeError:
        return 0
    # Commands return None (success) or an exit status such as 1 for "nothing found".
    return status if isinstance(status, int) else 0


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
