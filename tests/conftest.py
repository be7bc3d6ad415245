"""Shared fixtures and the suite's skip policy.

Fixtures: the real third-party data in ``../shared/data`` and an isolated profile store.

Skip policy. A test may skip only when it needs hardware or a kernel feature the machine
lacks, and it says so with a marker::

    @pytest.mark.needs_hardware("a Looking Glass panel on USB")
    @pytest.mark.needs_kernel("/dev/uhid (CONFIG_UHID)")

Under ``CI=true`` any other skip (a missing tool, library or data folder that CI installs)
becomes a failure, so an install step that silently did nothing cannot turn the run green.
Every run ends with the skips counted by reason.
"""

from __future__ import annotations

import os
from collections import Counter
from collections.abc import Generator
from pathlib import Path
from typing import Any

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO_ROOT.parent / "shared" / "data"

#: Markers that allow a test to skip under CI=true, with what each stands for.
ALLOWED_SKIP_MARKERS = {
    "needs_hardware": "needs_hardware(reason): needs a device this machine may lack; may skip",
    "needs_kernel": "needs_kernel(reason): needs a kernel feature this machine may lack; may skip",
}


def in_ci() -> bool:
    """True when the ``CI`` environment variable says so (``true``/``1``, any case)."""
    return os.environ.get("CI", "").strip().lower() in ("true", "1", "yes")


def pytest_configure(config: pytest.Config) -> None:
    for description in ALLOWED_SKIP_MARKERS.values():
        config.addinivalue_line("markers", description)


def _skip_reason(report: pytest.TestReport | pytest.CollectReport) -> str:
    longrepr = report.longrepr
    if isinstance(longrepr, tuple) and len(longrepr) == 3:
        return str(longrepr[2]).removeprefix("Skipped: ")
    return str(longrepr)


def _allowed_marker(item: pytest.Item) -> str | None:
    for name in ALLOWED_SKIP_MARKERS:
        if item.get_closest_marker(name) is not None:
            return name
    return None


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(
    item: pytest.Item, call: pytest.CallInfo[None]
) -> Generator[None, Any, None]:
    """Under CI=true, turn a skip without a needs_hardware/needs_kernel marker into a failure."""
    outcome = yield
    report: pytest.TestReport = outcome.get_result()
    if not report.skipped or hasattr(report, "wasxfail") or not in_ci():
        return
    if _allowed_marker(item) is not None:
        return
    reason = _skip_reason(report)
    report.outcome = "failed"
    report.longrepr = (
        f"skipped under CI=true: {reason!r}. Only tests marked needs_hardware or needs_kernel "
        "may skip in CI; install what the test needs (make install-dev) or mark it."
    )


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector: pytest.Collector) -> Generator[None, Any, None]:
    """Under CI=true, a whole module skipped at import (``importorskip``) is a failure too."""
    outcome = yield
    report: pytest.CollectReport = outcome.get_result()
    if report.skipped and in_ci():
        reason = _skip_reason(report)
        report.outcome = "failed"
        report.longrepr = f"module skipped under CI=true: {reason!r}; install what it needs"


def pytest_terminal_summary(terminalreporter: Any) -> None:
    """End every run with the skips counted by reason."""
    skipped = terminalreporter.stats.get("skipped", [])
    if not skipped:
        return
    counts = Counter(_skip_reason(report) for report in skipped)
    terminalreporter.section(f"skips by reason ({len(skipped)})")
    for reason, count in counts.most_common():
        terminalreporter.write_line(f"{count:5d}  {reason}")


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """``../shared/data`` beside the checkout.

    Tests that need it skip where it is absent (a user checkout has none); under CI=true its
    absence is a failure, not a skip.
    """
    if not SHARED_DATA.is_dir():
        message = f"real third-party data not found at {SHARED_DATA} (a user checkout has none)"
        if in_ci():
            pytest.fail(f"CI=true: {message}", pytrace=False)
        pytest.skip(message)
    return SHARED_DATA


@pytest.fixture(autouse=True)
def isolated_profile_store(
    tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch
) -> Path:
    """Every test gets its own empty user profile store (never the developer's real one)."""
    store = tmp_path_factory.mktemp("profile-store")
    monkeypatch.setenv("LFD_PROFILE_DIR", str(store))
    return store
