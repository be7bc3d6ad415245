"""Fault plans: declared as data, validated, and repeatable from their seed."""

from __future__ import annotations

from pathlib import Path

import pytest

from lfd.emulation.faults import FaultInjector, FaultKind, FaultPlan, FaultRule
from lfd.errors import InputError

FIXTURES = Path(__file__).parent / "fixtures"


def test_plan_from_json_file() -> None:
    plan = FaultPlan.from_file(FIXTURES / "flaky_gen1.json")
    assert plan.seed == 7
    assert plan.faults[0] == FaultRule(FaultKind.DROP_REPLY, count=2)
    assert plan.faults[1].pages == (1,)
    assert plan.faults[1].position == 20
    assert plan.kinds == {
        FaultKind.DROP_REPLY,
        FaultKind.CORRUPT_BYTE,
        FaultKind.WRONG_PAGE_ECHO,
        FaultKind.STALL,
    }


@pytest.mark.parametrize("name", ["flaky_gen1.json", "flaky_serial.json"])
def test_plan_dict_round_trip(name: str) -> None:
    plan = FaultPlan.from_file(FIXTURES / name)
    assert FaultPlan.from_dict(plan.to_dict()) == plan
    assert plan.to_dict()["spec"] == "1.0"


@pytest.mark.parametrize(
    ("data", "problem"),
    [
        ({"spec": "2.0"}, "spec 2.0 is not supported"),
        ({"sead": 1}, "unknown fault plan key"),
        ({"seed": "x"}, "seed must be an integer"),
        ({"faults": {"kind": "stall"}}, "must be a list"),
        ({"faults": ["stall"]}, "fault 0 must be an object"),
        ({"faults": [{"count": 1}]}, "needs a 'kind'"),
        ({"faults": [{"kind": "melt"}]}, "melt"),
        ({"faults": [{"kind": "stall", "requets": 3}]}, "unknown fault field"),
        ({"faults": [{"kind": "stall", "probability": 1.5}]}, "probability"),
        ({"faults": [{"kind": "stall", "requests": 0}]}, "requests"),
        ({"faults": [{"kind": "corrupt_byte", "xor_mask": 0}]}, "xor_mask"),
        ({"faults": [{"kind": "length_header", "header": "huge"}]}, "header"),
        ({"faults": [{"kind": "unplug", "after_bytes": -1}]}, "after_bytes"),
    ],
)
def test_plan_rejects(data: dict[str, object], problem: str) -> None:
    with pytest.raises(InputError, match=problem):
        FaultPlan.from_dict(data, source="plan.json")


def test_plan_rejects_bad_json_and_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not JSON"):
        FaultPlan.from_json("{")
    with pytest.raises(InputError, match="cannot read"):
        FaultPlan.from_file(tmp_path / "missing.json")


def firings(plan: FaultPlan, occasions: int, **where: object) -> list[bool]:
    injector = FaultInjector(plan)
    return [
        injector.fires(plan.faults[0].kind, **where) is not None  # type: ignore[arg-type]
        for _ in range(occasions)
    ]


def test_count_and_skip() -> None:
    plan = FaultPlan((FaultRule(FaultKind.DROP_REPLY, count=2, skip=1),))
    assert firings(plan, 5) == [False, True, True, False, False]
    unlimited = FaultPlan((FaultRule(FaultKind.DROP_REPLY, count=None),))
    assert all(firings(unlimited, 20))


def test_page_and_command_filters() -> None:
    by_page = FaultPlan((FaultRule(FaultKind.DROP_REPLY, count=None, pages=(2,)),))
    injector = FaultInjector(by_page)
    assert [injector.fires(FaultKind.DROP_REPLY, page=page) is not None for page in range(4)] == [
        False,
        False,
        True,
        False,
    ]
    by_command = FaultPlan((FaultRule(FaultKind.BUSY, count=None, commands=("COMMIT",)),))
    injector = FaultInjector(by_command)
    assert injector.fires(FaultKind.BUSY, command="STATUS") is None
    assert injector.fires(FaultKind.BUSY, command="COMMIT") is not None


def test_probability_repeats_with_the_seed_and_changes_without() -> None:
    rule = FaultRule(FaultKind.DROP_REPLY, count=None, probability=0.5)
    first = firings(FaultPlan((rule,), seed=3), 200)
    assert firings(FaultPlan((rule,), seed=3), 200) == first
    assert firings(FaultPlan((rule,), seed=4), 200) != first
    assert 60 < sum(first) < 140


def test_injector_counts_firings_per_kind() -> None:
    plan = FaultPlan((FaultRule(FaultKind.STALL, count=3),))
    injector = FaultInjector(plan)
    for _ in range(5):
        injector.fires(FaultKind.STALL)
    assert injector.fired == {"stall": 3}


def test_check_kinds() -> None:
    plan = FaultPlan((FaultRule(FaultKind.BUSY),))
    plan.check_kinds(frozenset({FaultKind.BUSY}), "a device")
    with pytest.raises(ValueError, match="cannot inject fault kind"):
        plan.check_kinds(frozenset({FaultKind.STALL}), "a device")
