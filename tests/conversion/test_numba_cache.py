"""conversion._numba_cache: a read-only install with a read-only HOME still compiles and caches.

The end-to-end test copies the packages into a folder, makes it and HOME read-only (a
read-only bind mount in a private mount namespace when root, since root ignores
permission bits; plain permissions otherwise) and runs a kernel in new processes.
"""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from conversion import _numba_cache

REPO = Path(__file__).resolve().parents[2]
PACKAGES = ("conversion", "calibration", "lfd", "firmware_protocols")

PROBE = textwrap.dedent(
    """
    import os
    import numpy as np
    from conversion.interlace import _kernels
    flat = np.arange(30, dtype=np.uint8)
    out = np.zeros((2, 2, 3), np.uint8)
    _kernels.gather_nearest(
        flat, np.zeros((2, 2, 3), np.uint8), np.array([0, 6]), np.array([0, 3]),
        np.array([0]), out,
    )
    print("cache", os.environ.get("NUMBA_CACHE_DIR"), out.ravel().tolist())
    """
)
# The same import with lfd's helper taken out: what a read-only install did before.
CONTROL = (
    "import sys, types; helper = types.ModuleType('conversion._numba_cache'); "
    "helper.configure_numba_cache = lambda: None; "
    "sys.modules['conversion._numba_cache'] = helper; import conversion.interlace._kernels"
)


def _can_unshare() -> bool:
    probe = (
        subprocess.run(["unshare", "-m", "true"], capture_output=True, timeout=30, check=False)
        if shutil.which("unshare")
        else None
    )
    return probe is not None and probe.returncode == 0


def _read_only_runner(read_only: Path) -> list[str]:
    """A command prefix that runs its argument with ``read_only`` read-only, or skip."""
    if os.geteuid() != 0:
        for path in [*sorted(read_only.rglob("*"), reverse=True), read_only]:
            mode = path.stat().st_mode
            path.chmod(mode & ~(stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH))
        return ["sh", "-c"]
    if not _can_unshare():
        pytest.skip("root here, and no mount namespace (unshare -m) to make a read-only mount")
    remount = f"mount --bind {read_only} {read_only} && mount -o remount,ro,bind {read_only}"
    return ["unshare", "-m", "sh", "-c", f'{remount} && exec sh -c "$0"']


@pytest.mark.needs_kernel("mount namespaces (unshare -m) when the tests run as root")
def test_read_only_install_and_home_compile_into_a_private_temp_cache(tmp_path: Path) -> None:
    read_only = tmp_path / "ro"
    home, packages = read_only / "home", read_only / "site"
    home.mkdir(parents=True)
    for name in PACKAGES:
        shutil.copytree(REPO / name, packages / name, ignore=shutil.ignore_patterns("__pycache__"))
    (read_only / "probe.py").write_text(PROBE)
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("XDG_CACHE_HOME", "NUMBA_CACHE_DIR")}
    env.update(HOME=str(home), TMPDIR=str(scratch), PYTHONPATH=str(packages))
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    prefix = _read_only_runner(read_only)
    python = sys.executable

    def run(code: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [*prefix, code],
            env=env,
            cwd=home,  # not the checkout: python -c puts the working folder first on sys.path
            capture_output=True,
            text=True,
            timeout=300,
            check=False,
        )

    control = run(f'{python} -c "{CONTROL}"')
    assert control.returncode != 0 and "cannot cache function" in control.stderr
    expected_dir = scratch / f"lfd-numba-{os.geteuid()}"
    for attempt in range(2):
        result = run(f"{python} {read_only / 'probe.py'}")
        assert result.returncode == 0, result.stderr[-2000:]
        assert result.stdout.split()[:2] == ["cache", str(expected_dir)], result.stdout
        assert "[0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11]" in result.stdout
        cached = sorted(path.suffix for path in expected_dir.rglob("*") if path.is_file())
        assert ".nbi" in cached and ".nbc" in cached, (attempt, cached)
    assert stat.S_IMODE(expected_dir.stat().st_mode) == 0o700


def test_a_cache_dir_the_user_set_is_left_alone(tmp_path: Path) -> None:
    mine = tmp_path / "mine"
    code = (
        "import os; from conversion import _numba_cache as c; "
        "print(c.configure_numba_cache(), os.environ['NUMBA_CACHE_DIR'])"
    )
    env = {**os.environ, "NUMBA_CACHE_DIR": str(mine)}
    result = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60
    )
    assert result.stdout.split() == ["None", str(mine)], result.stderr


def test_a_scratch_folder_others_can_write_is_refused(tmp_path: Path) -> None:
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)
    assert not _numba_cache._private_dir(shared)
    shared.chmod(0o700)
    assert _numba_cache._private_dir(shared)
    link = tmp_path / "link"
    link.symlink_to(shared)
    assert not _numba_cache._private_dir(link)  # a symlink could point anywhere
    if os.geteuid() == 0:
        theirs = tmp_path / "theirs"
        theirs.mkdir(mode=0o700)
        os.chown(theirs, 65534, 65534)
        assert not _numba_cache._private_dir(theirs)
