"""The wheel: built from this checkout, installed into a clean virtual environment, it works.

This is the check a user's `pip install lfd` depends on: the ``profiles/`` data folder
must ship inside the wheel, and the console script must run without the checkout.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import venv
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.wheel
@pytest.mark.slow
def test_wheel_installs_into_a_clean_venv_and_lists_profiles(tmp_path: Path) -> None:
    dist = tmp_path / "dist"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(dist),
            str(REPO_ROOT),
        ],
        check=True,
        timeout=300,
    )
    wheels = list(dist.glob("lfd-*.whl"))
    assert len(wheels) == 1
    import zipfile

    names = zipfile.ZipFile(wheels[0]).namelist()
    assert "lfd/_data/profiles/looking-glass/lkg-portrait.json" in names
    assert any(name.startswith("conversion/") for name in names)
    assert "calibration/py.typed" in names and "firmware_protocols/py.typed" in names
    assert not any(name.startswith("tests/") for name in names)

    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=True, clear=True).create(env_dir)
    bindir = env_dir / ("Scripts" if os.name == "nt" else "bin")
    environment = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    environment["LFD_PROFILE_DIR"] = str(tmp_path / "store")
    subprocess.run(
        [
            str(bindir / "python"),
            "-m",
            "pip",
            "install",
            "-q",
            "--disable-pip-version-check",
            str(wheels[0]),
        ],
        check=True,
        timeout=900,
        env=environment,
    )
    # Run from a folder outside the checkout so nothing can come from the source tree.
    result = subprocess.run(
        [str(bindir / "lfd"), "profiles", "list", "--json"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
        env=environment,
    )
    assert result.returncode == 0, result.stderr
    rows = [json.loads(line) for line in result.stdout.splitlines()]
    assert {"lkg-portrait", "lkg-go"} <= {row["name"] for row in rows}
    where = subprocess.run(
        [str(bindir / "python"), "-c", "import lfd.profiles as p; print(p.templates_dir())"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
        env=environment,
    )
    assert str(env_dir) in where.stdout, where.stdout + where.stderr
