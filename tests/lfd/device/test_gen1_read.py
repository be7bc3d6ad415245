"""lfd.device.gen1: the host's Gen1 read loop against the emulated panel, counted in requests."""

from __future__ import annotations

from typing import Any

import pytest

from firmware_protocols.looking_glass_hid import PAGE_SIZE
from lfd.device import gen1
from lfd.device.gen1 import read_gen1_calibration
from lfd.emulation import EmulatedGen1Panel, FaultKind, FaultPlan, FaultRule
from lfd.profiles import load_template, profile_to_visual_json
from lfd.transport import attached_device, open_transport


@pytest.fixture
def visual() -> dict[str, Any]:
    data = profile_to_visual_json(load_template("lkg-portrait"))
    data["serial"] = "LKG-P00042"
    return data


def _read(panel: EmulatedGen1Panel, name: str) -> dict[str, Any]:
    with attached_device(name, panel) as url, open_transport(url) as transport:
        return read_gen1_calibration(transport, reply_timeout=0.02)


@pytest.mark.parametrize("chunked", [False, True], ids=["hidraw", "libusb-64+4"])
def test_one_late_reply_costs_one_request_not_one_per_page(
    visual: dict[str, Any], chunked: bool
) -> None:
    clean = EmulatedGen1Panel(visual, chunked=chunked)
    assert _read(clean, "gen1-clean") == visual
    pages = len(clean.eeprom) // PAGE_SIZE
    assert clean.requests_received == 2 * pages  # two agreeing copies of every page
    late = FaultPlan((FaultRule(FaultKind.LATE_REPLY, pages=(1,)),))
    panel = EmulatedGen1Panel(visual, late, chunked=chunked)
    assert _read(panel, "gen1-late") == visual
    assert panel.faults_fired == {"late_reply": 1}
    # The request whose reply came late timed out and was asked again; the late reply was
    # taken as the first copy, and the answer to the repeat, drained before the next
    # request, as the second: no request more than a clean read. A host that drains only
    # before the first request reads every later reply one request behind instead: one
    # extra request on every later page.
    assert panel.requests_received == 2 * pages


def test_draining_only_before_the_first_request_stays_a_request_behind(
    visual: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    # The old behaviour, kept here to show what the count above guards against.
    drains = []

    def drain_once(transport: Any, reader: Any = None) -> int:
        drains.append(1)
        return real_drain(transport) if len(drains) == 1 else 0

    real_drain = gen1._drain_stale_reports
    monkeypatch.setattr(gen1, "_drain_stale_reports", drain_once)
    late = FaultPlan((FaultRule(FaultKind.LATE_REPLY, pages=(1,)),))
    panel = EmulatedGen1Panel(visual, late)
    assert _read(panel, "gen1-late-old") == visual
    pages = len(panel.eeprom) // PAGE_SIZE
    assert panel.requests_received >= 2 * pages + (pages - 2)


def test_stale_reports_waiting_before_the_read_are_drained(visual: dict[str, Any]) -> None:
    panel = EmulatedGen1Panel(visual)
    for page in (3, 0, 7):  # replies to requests nobody waited for
        panel.send_feature_report(bytes([0, 0, 0, page]) + bytes(64))
    panel.requests_received = 0
    assert _read(panel, "gen1-stale") == visual
    assert panel.requests_received == 2 * (len(panel.eeprom) // PAGE_SIZE)
