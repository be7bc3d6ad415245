"""The suite's skip policy (tests/conftest.py), run on a small suite in a subprocess."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

CONFTEST = Path(__file__).with_name("conftest.py")

SUITE = """
import pytest

def test_passes():
    assert True

def test_tool_missing():
    pytest.skip("sometool is not installed")

@pytest.mark.needs_kernel("/dev/uhid")
def test_kernel_feature():
    pytest.skip("no /dev/uhid on this kernel")

@pytest.mark.needs_hardware("a panel on USB")
def test_hardware():
    pytest.skip("no panel attached")

@pytest.mark.xfail(reason="known")
def test_expected_failure():
    assert False

def test_needs_data(shared_data):
    assert shared_data.is_dir()
"""

MODULE_SKIP = """
import pytest
pytest.importorskip("a_module_that_is_not_installed_lfd")

def test_never_runs():
    pass
"""


def _run_suite(tmp_path: Path, *, ci: bool, module_skip: bool = False) -> tuple[int, str]:
    # The suite lives where ../shared/data does not exist: the shared_data fixture must
    # skip (locally) or fail (CI); conftest's SHARED_DATA is derived from its own path.
    root = tmp_path / "repo"
    tests = root / "tests"
    tests.mkdir(parents=True)
    shutil.copy(CONFTEST, tests / "conftest.py")
    (tests / "test_suite.py").write_text(SUITE)
    if module_skip:
        (tests / "test_module_skip.py").write_text(MODULE_SKIP)
    env = {key: value for key, value in os.environ.items() if key != "CI"}
    if ci:
        env["CI"] = "true"
    completed = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-o", "addopts=", "tests"],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    return completed.returncode, completed.stdout + completed.stderr


def test_locally_skips_pass_and_are_counted_by_reason(tmp_path: Path) -> None:
    code, output = _run_suite(tmp_path, ci=False)
    assert code == 0, output
    assert "1 passed, 4 skipped, 1 xfailed" in output
    assert "skips by reason (4)" in output
    for reason in ("sometool is not installed", "no /dev/uhid", "no panel attached"):
        assert reason in output
    assert "real third-party data not found" in output


def test_under_ci_only_marked_skips_are_allowed(tmp_path: Path) -> None:
    code, output = _run_suite(tmp_path, ci=True)
    assert code == 1, output
    failed = {
        line.split("::")[-1].split(" ")[0]
        for line in output.splitlines()
        if line.startswith(("FAILED", "ERROR"))
    }
    assert failed == {"test_tool_missing", "test_needs_data"}, output
    assert "CI=true: real third-party data not found" in output
    assert "skips by reason (2)" in output and "1 xfailed" in output


def test_under_ci_a_module_skipped_at_import_stops_the_run(tmp_path: Path) -> None:
    code, output = _run_suite(tmp_path, ci=True, module_skip=True)
    assert code == 2, output  # pytest's "interrupted by collection errors"
    assert "module skipped under CI=true" in output and "a_module_that_is_not" in output
