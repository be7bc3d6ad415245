"""The CLI's one error boundary: every exception becomes one line and a documented status."""

from __future__ import annotations

import errno
import importlib.machinery
import os
import subprocess
import sys
import types
from collections.abc import Callable, Iterator
from pathlib import Path

import click
import pytest

import lfd.cli as cli_module
from lfd.cli import EXIT_INTERNAL, EXIT_USER, describe_failure, main
from lfd.errors import InputError, LfdPermissionError


@pytest.fixture
def raising_command(monkeypatch: pytest.MonkeyPatch) -> Iterator[Callable[[BaseException], None]]:
    """Register a command ``lfd boom`` that raises the exception the test chooses."""
    module = types.ModuleType("lfd_test_boom")
    module.__spec__ = importlib.machinery.ModuleSpec("lfd_test_boom", loader=None)
    chosen: list[BaseException] = []

    @click.command("boom")
    def boom() -> None:
        raise chosen[0]

    module.boom = boom  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "lfd_test_boom", module)
    monkeypatch.setitem(cli_module.COMMANDS, "boom", ("lfd_test_boom", "boom", "raises"))
    monkeypatch.delenv("LFD_DEBUG", raising=False)
    yield chosen.append


CASES = [
    (InputError("photo.png: not an image", path="photo.png"), EXIT_USER, "photo.png: not an image"),
    (
        NotADirectoryError(errno.ENOTDIR, "Not a directory", "afile/p.png"),
        EXIT_USER,
        "afile/p.png: a part of the path is a file, not a folder",
    ),
    (
        OSError(errno.ENAMETOOLONG, "File name too long", "x" * 300),
        EXIT_USER,
        "file name too long",
    ),
    (
        PermissionError(errno.EACCES, "Permission denied", "/ro/out"),
        EXIT_USER,
        "/ro/out: Permission denied",
    ),
    (RecursionError("maximum recursion depth exceeded"), EXIT_USER, "nested too deeply"),
    (MemoryError(), EXIT_USER, "out of memory"),
    (
        ValueError("could not convert"),
        EXIT_INTERNAL,
        "internal error: ValueError: could not convert",
    ),
    (OverflowError("int too large"), EXIT_INTERNAL, "internal error: OverflowError"),
    (ZeroDivisionError("division by zero"), EXIT_INTERNAL, "--debug"),
]


@pytest.mark.parametrize(
    ("error", "status", "text"), CASES, ids=[type(c[0]).__name__ for c in CASES]
)
def test_every_exception_is_one_line_and_a_status(
    raising_command: Callable[[BaseException], None],
    capsys: pytest.CaptureFixture[str],
    error: BaseException,
    status: int,
    text: str,
) -> None:
    raising_command(error)
    assert main(["boom"]) == status
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("lfd: error: ")
    assert text in lines[0]
    assert "Traceback" not in captured.err and captured.out == ""


def test_debug_flag_adds_the_traceback(
    raising_command: Callable[[BaseException], None], capsys: pytest.CaptureFixture[str]
) -> None:
    raising_command(ValueError("broken"))
    assert main(["--debug", "boom"]) == EXIT_INTERNAL
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err
    assert err.splitlines()[-1].startswith("lfd: error: internal error: ValueError: broken")
    # The flag does not stick to the next call in the same process.
    assert main(["boom"]) == EXIT_INTERNAL
    assert "Traceback" not in capsys.readouterr().err


def test_debug_environment_variable(
    raising_command: Callable[[BaseException], None],
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    raising_command(OSError(errno.EIO, "Input/output error", "/dev/sdz"))
    monkeypatch.setenv("LFD_DEBUG", "1")
    assert main(["boom"]) == EXIT_USER
    assert "Traceback" in capsys.readouterr().err


def test_permission_error_prints_the_fix(
    raising_command: Callable[[BaseException], None], capsys: pytest.CaptureFixture[str]
) -> None:
    raising_command(LfdPermissionError("cannot open hid://04d8:ef7e", hint="install the udev rule"))
    assert main(["boom"]) == EXIT_USER
    assert capsys.readouterr().err.splitlines() == [
        "lfd: error: cannot open hid://04d8:ef7e",
        "lfd: fix: install the udev rule",
    ]


def test_describe_failure_never_spans_lines() -> None:
    message, status = describe_failure(RuntimeError("first line\nsecond line\n" + "x" * 1000))
    assert "\n" not in message and status == EXIT_INTERNAL
    assert len(message) < 400


def test_real_subprocess_output_under_a_regular_file(tmp_path: Path) -> None:
    """A real OSError from a real command: an export path below a regular file."""
    blocker = tmp_path / "afile"
    blocker.write_text("not a folder")
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "lfd",
            "profiles",
            "export",
            "lkg-portrait",
            "-o",
            str(blocker / "p.json"),
        ],
        capture_output=True,
        text=True,
        timeout=60,
        env={**os.environ, "LFD_DEBUG": ""},
    )
    assert result.returncode == EXIT_USER, result.stderr
    assert "Traceback" not in result.stderr
    assert len(result.stderr.splitlines()) == 1
    assert "afile" in result.stderr
