"""The Makefile installs into the active virtual environment, else into .venv (PEP 668)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
BASE_PYTHON = str(Path(sys.base_prefix) / "bin" / "python3")


def _dry_run(target: str, **variables: str) -> list[str]:
    make = shutil.which("make")
    assert make is not None, "make is not installed"
    command = [
        make,
        "-n",
        "--no-print-directory",
        "-C",
        str(REPO),
        target,
        *(f"{k}={v}" for k, v in variables.items()),
    ]
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHON", "VIRTUAL_ENV", "MAKEFLAGS")}
    result = subprocess.run(command, capture_output=True, text=True, timeout=60, env=env)
    assert result.returncode == 0, result.stderr
    return result.stdout.splitlines()


@pytest.fixture(scope="module")
def virtual_env(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("venv") / "env"
    subprocess.run(
        [BASE_PYTHON, "-m", "venv", "--without-pip", str(folder)], check=True, timeout=120
    )
    return folder


def test_outside_a_virtual_environment_make_creates_and_uses_dot_venv() -> None:
    # A venv name that does not exist (a checkout that ran make test has a .venv already,
    # and make then has nothing to create); -n creates nothing.
    venv = ".venv-dry-run-test"
    assert not (REPO / venv).exists()
    lines = _dry_run("test", SYSTEM_PYTHON=BASE_PYTHON, VENV=venv)
    assert any(f"{BASE_PYTHON} -m venv --system-site-packages {venv}" in line for line in lines)
    commands = [line for line in lines if " -m pip " in line or " -m pytest" in line]
    assert commands and all(line.startswith(f"{venv}/bin/python -m ") for line in commands)
    assert f'{venv}/bin/python -m pip install -q -e ".[ml,dev,audio,batch-test]"' in lines
    assert "./scripts/install-system-packages.sh" in lines


def test_inside_a_virtual_environment_make_uses_it(virtual_env: Path) -> None:
    python = str(virtual_env / "bin" / "python")
    lines = _dry_run("demo", SYSTEM_PYTHON=python)
    assert not any("-m venv" in line for line in lines)
    assert f"{python} -m pip install -q -e ." in lines
    assert any(line.startswith(f"{python} -m lfd demo") for line in lines)


def test_a_named_python_is_used_as_it_is() -> None:
    lines = _dry_run("install", SYSTEM_PYTHON=BASE_PYTHON, PYTHON="/opt/py/bin/python")
    assert lines == ["/opt/py/bin/python -m pip install -q -e ."]
