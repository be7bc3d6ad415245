"""A short soak (about 15 real seconds at 10x): every fault injected, each logged exactly once.

The long run is the benchmark (``python -m bench.kiosk_soak --minutes 3 --time-scale 10``);
this is the same code on a short clock, so the soak itself cannot rot.
"""

from __future__ import annotations

import itertools

import pytest

import bench.kiosk_soak as soak
from bench.kiosk_soak import FAULTS, WATCHDOG_S, run_soak
from tests.lfd.kiosk.harness import KioskProcess, NotifyListener


def test_short_soak_survives_every_fault_and_logs_each_once(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # The soak's own kiosk and notify socket, kept to read the pings' times and the
    # kiosk's run-queue waits afterwards.
    kept: dict[str, object] = {}

    class Listener(NotifyListener):
        def __init__(self, *args: object) -> None:
            super().__init__(*args)  # type: ignore[arg-type]
            kept["listener"] = self

    class Kiosk(KioskProcess):
        def __init__(self, *args: object) -> None:
            super().__init__(*args)  # type: ignore[arg-type]
            kept["kiosk"] = self

    monkeypatch.setattr(soak, "NotifyListener", Listener)
    monkeypatch.setattr(soak, "KioskProcess", Kiosk)
    result = run_soak(minutes=0.25, time_scale=10, quiet=True)
    assert result.alive_at_end, result.log
    assert result.exit_status == 0
    assert result.fault_log_counts == dict.fromkeys(FAULTS, 1), result.log
    assert result.watchdog_pings >= 10
    # WatchdogSec: systemd would never have fired on a quiet machine (1.54 s measured
    # there at most). Where other jobs hold the CPUs the kiosk's loop is kept waiting for
    # one; that time, which its main thread spent ready to run on the run queue, is not
    # the loop's and is left out of each gap. A loop that stalls (sleeps, blocks) waits
    # on no run queue, so it still fails here (and test_kiosk_xvfb.py's hung loop).
    pings = kept["listener"].times("WATCHDOG")  # type: ignore[attr-defined]
    run_queue = kept["kiosk"].run_queue  # type: ignore[attr-defined]
    gaps = [
        (round(b - a, 3), round(b - a - run_queue.waited(a, b), 3))
        for a, b in itertools.pairwise(pings)
    ]
    worst = max(gaps, key=lambda gap: gap[1])
    assert worst[1] < WATCHDOG_S, (worst, sorted(gaps)[-5:])
    assert max(raw for raw, _ in gaps) == pytest.approx(result.watchdog_max_gap_s, abs=1e-3)
    assert result.monitor_return_external_s is not None
    assert result.edit_to_new_item_on_screen_s is not None
    assert result.stats["frames_presented"] > 10
    assert not any("Traceback" in line for line in result.log)
