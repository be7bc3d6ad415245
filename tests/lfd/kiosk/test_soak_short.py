"""A short soak (about 15 real seconds at 10x): every fault injected, each logged exactly once.

The long run is the benchmark (``python -m bench.kiosk_soak --minutes 3 --time-scale 10``);
this is the same code on a short clock, so the soak itself cannot rot.
"""

from __future__ import annotations

from bench.kiosk_soak import FAULTS, WATCHDOG_S, run_soak
from tests.lfd.kiosk.harness import CpuShareProbe


def test_short_soak_survives_every_fault_and_logs_each_once() -> None:
    with CpuShareProbe() as probe:
        result = run_soak(minutes=0.25, time_scale=10, quiet=True)
    assert result.alive_at_end, result.log
    assert result.exit_status == 0
    assert result.fault_log_counts == dict.fromkeys(FAULTS, 1), result.log
    assert result.watchdog_pings >= 10
    # WatchdogSec: systemd would never have fired. Its 2 s assume a quiet machine (1.54 s
    # measured there at most); where other jobs take the CPU, the kiosk's loop does the
    # same work more slowly, so the limit scales by how much slower a fixed chunk of work
    # ran during this soak (a hung loop stops pinging altogether: test_kiosk_xvfb.py).
    limit = WATCHDOG_S * probe.slowdown()
    assert result.watchdog_max_gap_s < limit, (result.watchdog_max_gap_s, limit, probe.ratios)
    assert result.monitor_return_external_s is not None
    assert result.edit_to_new_item_on_screen_s is not None
    assert result.stats["frames_presented"] > 10
    assert not any("Traceback" in line for line in result.log)
