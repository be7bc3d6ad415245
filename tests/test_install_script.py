"""scripts/install-system-packages.sh: under CI=true a package it cannot install fails the run."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "install-system-packages.sh"


def _fake_bin(folder: Path, *, apt_get: str | None, installed_after_apt: bool = False) -> Path:
    """A PATH with the tools the script needs; dpkg-query and apt-get are scripted fakes."""
    folder.mkdir()
    for tool in ("grep", "id", "touch", "rm"):
        (folder / tool).symlink_to(shutil.which(tool))  # type: ignore[arg-type]
    marker = folder / "installed"
    # dpkg-query: nothing is installed until the fake apt-get "installs" (touches a marker).
    query = f'#!/bin/sh\n[ -e {marker} ] && printf "install ok installed" && exit 0\nexit 1\n'
    (folder / "dpkg-query").write_text(query)
    if apt_get is not None:
        install = f"touch {marker}\n" if installed_after_apt else ""
        (folder / "apt-get").write_text(f"#!/bin/sh\n{install}{apt_get}\n")
    (folder / "sudo").write_text('#!/bin/sh\nexec "$@"\n')  # as a user: the same path as root
    for fake in ("dpkg-query", "apt-get", "sudo"):
        if (folder / fake).exists():
            (folder / fake).chmod(0o755)
    return folder


def _run(path: Path, *, ci: bool) -> subprocess.CompletedProcess[str]:
    env = {"PATH": str(path), "HOME": os.environ.get("HOME", "/")}
    if ci:
        env["CI"] = "true"
    bash = shutil.which("bash")
    assert bash is not None
    return subprocess.run(
        [bash, str(SCRIPT)], env=env, capture_output=True, text=True, timeout=60, check=False
    )


@pytest.mark.parametrize(
    ("apt_get", "installed_after_apt", "needle"),
    [
        (None, False, "no apt-get"),  # not a Debian system
        ("exit 100", False, "failed"),  # no network, unknown package, ...
        ("exit 0", False, "still not installed"),  # apt-get said yes, dpkg disagrees
    ],
    ids=["no-apt-get", "apt-get-fails", "still-missing"],
)
def test_a_package_that_cannot_be_installed_fails_under_ci_and_warns_elsewhere(
    tmp_path: Path, apt_get: str | None, installed_after_apt: bool, needle: str
) -> None:
    path = _fake_bin(tmp_path / "bin", apt_get=apt_get, installed_after_apt=installed_after_apt)
    in_ci = _run(path, ci=True)
    assert in_ci.returncode == 1, in_ci
    assert "CI=true: failing" in in_ci.stderr and "xvfb" in in_ci.stderr
    assert needle in in_ci.stderr, in_ci.stderr
    local = _run(path, ci=False)
    assert local.returncode == 0 and "warning" in local.stderr, local


def test_a_successful_install_exits_0_under_ci(tmp_path: Path) -> None:
    path = _fake_bin(tmp_path / "bin", apt_get="exit 0", installed_after_apt=True)
    result = _run(path, ci=True)
    assert result.returncode == 0, result
    assert "installing Debian packages: xvfb" in result.stdout
