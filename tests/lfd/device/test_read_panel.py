"""Reading panels through the real transports: emulated Gen1 on virtual://, LSP on a pty.

Every injected fault ends in the right profile (a retry) or a clear lfd error, within a
bounded time, never a hang or another exception.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import pytest

from lfd.device import SerialPanelClient, lens_parameters_from_profile, read_panel
from lfd.emulation import (
    EmulatedGen1Panel,
    EmulatedSerialPanel,
    FaultPlan,
    parameters_from_visual_json,
)
from lfd.errors import (
    DeviceDisconnectedError,
    LfdError,
    LfdTimeoutError,
    ProfileError,
    ProtocolError,
)
from lfd.profiles import load_template, profile_to_visual_json
from lfd.transport import PtyServer, attached_device, open_transport

GEN3 = "looking_glass_calibration/verbatim/mistergiantmedia__QuiltConverter__visual.json"


@pytest.fixture
def visual(shared_data: Path) -> dict[str, Any]:
    return json.loads((shared_data / GEN3).read_text())


def plan(*faults: dict[str, Any], seed: int = 3) -> FaultPlan:
    return FaultPlan.from_dict({"spec": "1.0", "seed": seed, "faults": list(faults)})


@pytest.mark.parametrize("chunked", [False, True], ids=["hidraw", "libusb-64+4"])
def test_gen1_over_virtual_gives_the_exact_calibration(
    visual: dict[str, Any], chunked: bool
) -> None:
    with attached_device("gen1-exact", EmulatedGen1Panel(visual, chunked=chunked)) as url:
        reading = read_panel(url)
    assert reading.protocol == "looking-glass-gen1-hid"
    assert profile_to_visual_json(reading.profile) == visual  # every number, bit for bit
    assert reading.profile.provenance.source == "device"
    assert reading.profile.provenance.origin == "virtual://gen1-exact"


TRANSIENT_GEN1 = [
    {"kind": "drop_reply", "count": 3},
    {"kind": "stall", "requests": 2},
    {"kind": "corrupt_byte", "position": 30, "count": 1},
    {"kind": "wrong_page_echo", "count": 3},
    {"kind": "late_reply", "count": 3},
]


@pytest.mark.parametrize("fault", TRANSIENT_GEN1, ids=lambda f: f["kind"])
def test_gen1_transient_faults_are_retried_away(
    visual: dict[str, Any], fault: dict[str, Any]
) -> None:
    panel = EmulatedGen1Panel(visual, plan(fault))
    with attached_device("gen1-flaky", panel) as url:
        reading = read_panel(url, reply_timeout=0.05)
    assert profile_to_visual_json(reading.profile) == visual
    assert sum(panel.faults_fired.values()) >= 1  # the fault really happened


PERSISTENT_GEN1 = [
    ({"kind": "drop_reply", "count": None}, LfdTimeoutError, "did not answer"),
    ({"kind": "wrong_page_echo", "count": None}, ProtocolError, "page"),
    ({"kind": "length_header", "header": "erased", "count": None}, ProtocolError, "erased"),
    ({"kind": "length_header", "header": "oversize", "count": None}, ProtocolError, "length"),
    ({"kind": "length_header", "header": "zero", "count": None}, ProtocolError, "length"),
    ({"kind": "invalid_json", "count": None}, ProtocolError, "JSON"),
    # The same byte damaged the same way on both confirming reads slips past the page
    # check (Gen1 has no checksum) but is still caught by the JSON decoding, not used.
    ({"kind": "corrupt_byte", "position": 30, "count": 2}, ProtocolError, "UTF-8"),
    ({"kind": "unplug", "after_bytes": 200}, DeviceDisconnectedError, ""),
]


@pytest.mark.parametrize(
    ("fault", "error_type", "needle"), PERSISTENT_GEN1, ids=lambda v: str(v)[:30]
)
def test_gen1_persistent_faults_give_a_clear_error(
    visual: dict[str, Any], fault: dict[str, Any], error_type: type[LfdError], needle: str
) -> None:
    panel = EmulatedGen1Panel(visual, plan(fault))
    started = time.monotonic()
    with attached_device("gen1-broken", panel) as url, pytest.raises(error_type) as caught:
        read_panel(url, reply_timeout=0.05)
    assert time.monotonic() - started < 10  # bounded: never a hang
    message = str(caught.value)
    assert "\n" not in message and needle.lower() in message.lower()


def test_gen1_calibration_that_is_not_a_profile_names_the_field(visual: dict[str, Any]) -> None:
    broken = {**visual, "slope": {"value": 0.0}}
    with (
        attached_device("gen1-badslope", EmulatedGen1Panel(broken)) as url,
        pytest.raises(ProfileError) as caught,
    ):
        read_panel(url)
    assert caught.value.field == "slope" and "virtual://gen1-badslope" in str(caught.value)


def test_lsp_over_a_real_pty(visual: dict[str, Any]) -> None:
    panel = EmulatedSerialPanel(
        parameters_from_visual_json(visual),
        {"vendor": "Acme", "model": "L16", "serial": "LKG-J00133"},
    )
    with PtyServer(panel) as server:
        reading = read_panel(f"serial://{server.port_path}?baud=115200")
    assert reading.protocol == "lsp-v1"
    assert reading.device["vendor"] == "Acme"
    out = profile_to_visual_json(reading.profile)
    for key in ("pitch", "slope", "center", "DPI", "screenW", "screenH", "viewCone", "invView"):
        assert out[key]["value"] == visual[key]["value"], key
    assert out["subpixelCells"] == visual["subpixelCells"]
    assert reading.profile.identity.model == "lkg-16-gen3-landscape"


@pytest.mark.parametrize(
    "fault",
    [
        {"kind": "drop_reply", "count": 1},
        {"kind": "busy", "count": 1},
        {"kind": "noise", "count": 2},
        {"kind": "corrupt_byte", "count": 1},
    ],
    ids=lambda f: f["kind"],
)
def test_lsp_transient_faults_are_retried_away(
    visual: dict[str, Any], fault: dict[str, Any]
) -> None:
    panel = EmulatedSerialPanel(parameters_from_visual_json(visual), None, plan(fault))
    with attached_device("lsp-flaky", panel) as url:
        reading = read_panel(url, reply_timeout=0.1)
    assert reading.profile.lens.pitch == visual["pitch"]["value"]


def test_lsp_silent_panel_times_out_quickly(visual: dict[str, Any]) -> None:
    panel = EmulatedSerialPanel(
        parameters_from_visual_json(visual), None, plan({"kind": "drop_reply", "count": None})
    )
    started = time.monotonic()
    with (
        attached_device("lsp-silent", panel) as url,
        pytest.raises(LfdTimeoutError, match="no valid reply"),
    ):
        read_panel(url, reply_timeout=0.05)
    assert time.monotonic() - started < 5


def test_install_parameters_then_unplug_mid_write_keeps_the_old_ones(
    visual: dict[str, Any],
) -> None:
    old = parameters_from_visual_json(visual)
    new_profile = load_template("lkg-16-gen3-landscape")
    new = lens_parameters_from_profile(new_profile)
    # A healthy install switches banks.
    panel = EmulatedSerialPanel(old, None)
    with attached_device("lsp-install", panel) as url, open_transport(url) as transport:
        result = SerialPanelClient(transport).install_parameters(new)
        assert result.active_bank == 1
        assert SerialPanelClient(transport).read_parameters().parameters == new
    # The cable is cut in the middle of WRITE_PARAMETERS: the old parameters survive.
    faulty = EmulatedSerialPanel(old, None, plan({"kind": "unplug", "after_bytes": 60}))
    with (
        attached_device("lsp-cut", faulty) as url,
        open_transport(url) as transport,
        pytest.raises((DeviceDisconnectedError, LfdTimeoutError)),
    ):
        SerialPanelClient(transport, reply_timeout=0.05).install_parameters(new)
    faulty.reconnect()
    with attached_device("lsp-cut2", faulty) as url:
        assert read_panel(url).profile.lens.pitch == old.pitch
