"""The hostile corpus (``hostile_cases.py``) through the real CLI, in subprocesses.

Every case runs ``python -m lfd ...`` in its own folder and must: exit with its status;
print exactly one line on stderr naming the problem (for a failure); print no traceback;
end within its time limit (no hang); leave every file that was there byte for byte as
it was; and, when it fails, leave no output and no temporary file behind.

The cases run concurrently (a few at a time) in one fixture, so the corpus costs a few
seconds of wall time per core rather than one interpreter start after another.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import stat
import subprocess
import sys
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.lfd.cli.hostile_cases import CASES, Case

REPO_ROOT = Path(__file__).resolve().parents[3]
#: Subprocesses at a time: light commands are mostly interpreter start-up (I/O and CPU).
WORKERS = 3


@dataclass(frozen=True)
class Outcome:
    """What one case did."""

    status: int | None  # None: killed at its time limit
    stderr: str
    seconds: float
    before: dict[str, str]
    after: dict[str, str]
    skipped: str | None = None


def _snapshot(folder: Path) -> dict[str, str]:
    """SHA-256 of every regular file under ``folder`` (FIFOs and the store's lock skipped)."""
    hashes = {}
    for root, _, files in os.walk(folder):
        for name in files:
            path = Path(root) / name
            if name == ".lock" or not stat.S_ISREG(path.lstat().st_mode):
                continue
            hashes[str(path.relative_to(folder))] = hashlib.sha256(path.read_bytes()).hexdigest()
    return hashes


def _chattr(flag: str, paths: list[Path]) -> bool:
    if not paths:
        return True
    if os.geteuid() != 0:
        for path in paths:
            path.chmod(0o555 if flag == "+i" else 0o755)
        return True
    chattr = shutil.which("chattr")
    if chattr is None:
        return False
    done = subprocess.run([chattr, flag, *map(str, paths)], capture_output=True, check=False)
    return done.returncode == 0


def _run(case: Case, folder: Path) -> Outcome:
    folder.mkdir(parents=True)
    if case.setup is not None:
        case.setup(folder)
    argv = [arg.replace("{d}", str(folder)) for arg in case.argv]
    env = {key: value for key, value in os.environ.items() if not key.startswith("LFD_")}
    env["LFD_PROFILE_DIR"] = str(folder / "store")
    for key, value in case.env.items():
        if value is None:
            env.pop(key, None)
        else:
            env[key] = value.replace("{d}", str(folder))
    env["PYTHONPATH"] = str(REPO_ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    locked = [folder / name for name in case.immutable]
    if not _chattr("+i", locked):
        return Outcome(None, "", 0.0, {}, {}, skipped="needs chattr +i as root (or non-root)")
    before = _snapshot(folder)
    started = time.monotonic()
    try:
        done = subprocess.run(
            [sys.executable, "-m", "lfd", *argv],
            cwd=folder,
            env=env,
            stdin=subprocess.DEVNULL,
            capture_output=True,
            text=True,
            errors="replace",
            timeout=case.timeout,
            check=False,
        )
        status, stderr = done.returncode, done.stderr
    except subprocess.TimeoutExpired as expired:
        status = None
        stderr = (
            (expired.stderr or b"").decode("utf-8", "replace")
            if isinstance(expired.stderr, bytes)
            else (expired.stderr or "")
        )
    finally:
        _chattr("-i", locked)
    seconds = time.monotonic() - started
    return Outcome(status, stderr, seconds, before, _snapshot(folder))


@pytest.fixture(scope="module")
def outcomes(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[dict[str, Outcome]]:
    """Run every selected case once, concurrently; name -> outcome."""
    selected = {
        item.callspec.params["case"].name
        for item in request.session.items
        if getattr(item, "originalname", None) == "test_hostile_case"
    }
    root = tmp_path_factory.mktemp("hostile")
    cases = [case for case in CASES if case.name in selected]
    with ThreadPoolExecutor(max_workers=WORKERS) as pool:
        results = dict(
            zip(
                (case.name for case in cases),
                pool.map(lambda case: _run(case, root / case.name), cases),
                strict=True,
            )
        )
    yield results


def test_the_corpus_is_large_and_names_are_unique() -> None:
    names = [case.name for case in CASES]
    assert len(names) == len(set(names))
    assert len(CASES) >= 80


@pytest.mark.parametrize(
    "case",
    [
        pytest.param(case, id=case.name, marks=[pytest.mark.xfail(reason=case.xfail, strict=True)])
        if case.xfail
        else pytest.param(case, id=case.name)
        for case in CASES
    ],
)
def test_hostile_case(case: Case, outcomes: dict[str, Outcome]) -> None:
    outcome = outcomes[case.name]
    if outcome.skipped:
        pytest.skip(outcome.skipped)
    assert outcome.status is not None, f"still running after {case.timeout} s (a hang)"
    assert "Traceback" not in outcome.stderr, outcome.stderr
    assert outcome.status == case.status, outcome.stderr
    lines = outcome.stderr.strip().splitlines()
    if case.status != 0:
        assert len(lines) == 1, lines
        assert lines[0].startswith("lfd: error: "), lines
        assert case.message.lower() in lines[0].lower(), lines[0]
        assert "internal error" not in lines[0]
    changed = {name for name in outcome.before if outcome.after.get(name) != outcome.before[name]}
    assert not changed, f"inputs changed or removed: {sorted(changed)}"
    if case.status != 0:
        left = sorted(set(outcome.after) - set(outcome.before))
        assert not left, f"a failed command left files behind: {left}"
