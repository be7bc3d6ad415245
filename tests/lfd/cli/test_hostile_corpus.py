"""The hostile corpus (``hostile_cases.py``) through the real CLI, in subprocesses.

Every case runs ``python -m lfd ...`` in its own folder and must: exit with its status;
print exactly one line on stderr naming the problem (for a failure); print no traceback;
end within its time limit (no hang); leave every file that was there byte for byte as
it was; and, when it fails, leave no output and no temporary file behind
(:func:`tests.lfd.cli.hostile_cases.verdict`).

The cases run concurrently (a few at a time) in one fixture, so the corpus costs a few
seconds of wall time per core rather than one interpreter start after another.
"""

from __future__ import annotations

from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor

import pytest

from tests.lfd.cli.hostile_cases import CASES, Case, Outcome, run_case, verdict

#: Subprocesses at a time: light commands are mostly interpreter start-up (I/O and CPU).
WORKERS = 3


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
        done = pool.map(lambda case: run_case(case, root / case.name), cases)
        yield dict(zip((case.name for case in cases), done, strict=True))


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
    problems = verdict(case, outcome)
    assert not problems, problems


def test_the_verdict_can_fail() -> None:
    # The judge itself: each way of going wrong is caught.
    case = Case("x", ("x",), 2, "bad thing")
    good = Outcome(2, "lfd: error: a bad thing\n", 0.1, {"a": "1"}, {"a": "1"})
    assert verdict(case, good) == []
    wrong = [
        Outcome(None, "", 9.0, {}, {}),
        Outcome(3, "lfd: error: a bad thing\n", 0.1, {}, {}),
        Outcome(2, "Traceback (most recent call last):\nlfd: error: a bad thing\n", 0.1, {}, {}),
        Outcome(2, "lfd: error: a bad thing\nmore\n", 0.1, {}, {}),
        Outcome(2, "lfd: error: something else\n", 0.1, {}, {}),
        Outcome(2, "lfd: error: a bad thing\n", 0.1, {"a": "1"}, {"a": "2"}),
        Outcome(2, "lfd: error: a bad thing\n", 0.1, {}, {".o.tmp.png": "1"}),
    ]
    assert all(verdict(case, outcome) for outcome in wrong)
