"""Importing the package, the interlacer registry or the CLI help loads no heavy module."""

from __future__ import annotations

import subprocess
import sys

import pytest


def _loaded_after(code: str) -> set[str]:
    loaded = "' '.join(m for m in ('numpy', 'cv2', 'numba') if m in sys.modules)"
    probe = f"{code}\nimport sys\nprint('LOADED:', {loaded})"
    result = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True
    )
    last = result.stdout.strip().splitlines()[-1]  # after any help text
    assert last.startswith("LOADED:")
    return set(last.split()[1:])


def test_package_import_is_light() -> None:
    assert _loaded_after("import conversion") == set()


def test_interlacer_loads_numba_only_when_it_runs() -> None:
    assert "numba" not in _loaded_after("import conversion.interlace")


@pytest.mark.parametrize("argv", [["interlace", "--help"], ["bench", "interlace", "--help"]])
def test_cli_help_is_light(argv: list[str]) -> None:
    code = f"from lfd.cli import main\nmain({argv!r})"
    assert _loaded_after(code) == set()
