"""The emulated Gen1 panel, read by a small host loop: the real calibration comes back intact,
or the host gets a clear error; never garbage."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from firmware_protocols.errors import (
    LengthHeaderError,
    PayloadError,
    ProtocolError,
    RetriesExhaustedError,
)
from firmware_protocols.looking_glass_hid import (
    REPLY_SIZE,
    CalibrationReader,
    ReplyAssembler,
    decode_page_reply,
    encode_calibration_json,
    encode_eeprom_image,
    encode_read_page_request,
)
from lfd.emulation import EmulatedGen1Panel, FaultKind, FaultPlan, FaultRule
from lfd.emulation.faults import GEN1_FAULT_KINDS
from lfd.errors import DeviceDisconnectedError, LfdTimeoutError

FIXTURES = Path(__file__).parent / "fixtures"
CALIBRATION_FILE = (
    "looking_glass_calibration/verbatim/mistergiantmedia__QuiltConverter__visual.json"
)


def read_calibration(
    panel: EmulatedGen1Panel, *, confirm_reads: int = 2, reads_per_request: int = 4
) -> dict[str, Any]:
    """What a host does: drain stale reports before each request, until the reader is done."""
    reader = CalibrationReader(confirm_reads=confirm_reads)
    assembler = ReplyAssembler()
    try:
        while not reader.done:
            for _ in range(64):
                if not panel.read(REPLY_SIZE, timeout=0):
                    break
            panel.send_feature_report(reader.request())
            assembler.reset()
            reply = None
            for _ in range(reads_per_request):
                chunk = panel.read(REPLY_SIZE, timeout=0.05)
                if not chunk:
                    break
                replies = assembler.feed(chunk)
                if replies:
                    reply = replies[-1]
                    break
            if reply is None:
                reader.timed_out()
            else:
                reader.accept(reply)
    except RetriesExhaustedError as error:
        if error.timeouts == error.attempts:
            raise LfdTimeoutError(f"panel did not answer: {error}", timeout=0.05) from error
        raise
    return reader.calibration()


@pytest.fixture(scope="module")
def calibration(shared_data: Path) -> dict[str, Any]:
    return json.loads((shared_data / CALIBRATION_FILE).read_text(encoding="utf-8"))


@pytest.mark.parametrize("chunked", [False, True], ids=["hidraw", "libusb-chunks"])
def test_host_reads_the_real_calibration_back(calibration: dict[str, Any], chunked: bool) -> None:
    panel = EmulatedGen1Panel(calibration, chunked=chunked)
    assert read_calibration(panel) == calibration
    pages = len(panel.eeprom) // 64
    assert panel.requests_received == 2 * pages
    assert panel.faults_fired == {}


def test_from_file_and_hid_identity(shared_data: Path, calibration: dict[str, Any]) -> None:
    panel = EmulatedGen1Panel.from_file(shared_data / CALIBRATION_FILE)
    assert (panel.vendor_id, panel.product_id, panel.product_string) == (
        0x04D8,
        0xEF7E,
        "HoloPlay",
    )
    assert panel.eeprom == encode_eeprom_image(encode_calibration_json(calibration))
    assert read_calibration(panel)["serial"] == "LKG-J00133"


def test_chunked_reply_is_64_then_4_bytes(calibration: dict[str, Any]) -> None:
    panel = EmulatedGen1Panel(calibration, chunked=True, buttons=0x05)
    panel.send_feature_report(encode_read_page_request(1))
    head, tail, after = panel.read(68), panel.read(68), panel.read(68)
    assert (len(head), len(tail), after) == (64, 4, b"")
    reply = decode_page_reply(head + tail, 1)
    assert reply.buttons == 0x05
    assert reply.data == panel.eeprom[64:128]


def test_short_read_cuts_the_report(calibration: dict[str, Any]) -> None:
    panel = EmulatedGen1Panel(calibration)
    panel.send_feature_report(encode_read_page_request(0))
    assert len(panel.read(10)) == 10
    assert panel.read(68) == b""  # the rest of the report is gone, as with hidapi


def test_malformed_requests_are_ignored(calibration: dict[str, Any]) -> None:
    panel = EmulatedGen1Panel(calibration)
    assert panel.send_feature_report(b"\x00\x01\x00\x00") == 4
    assert panel.send_feature_report(b"\x00\x05" + bytes(66)) == 68
    assert panel.read(68) == b""
    assert panel.ignored_requests == 2


def test_erased_eeprom_is_a_clear_error() -> None:
    panel = EmulatedGen1Panel.from_eeprom_image(b"\xff" * 512)
    with pytest.raises(LengthHeaderError, match="erased"):
        read_calibration(panel)


def rule(kind: str, **fields: Any) -> FaultRule:
    return FaultRule(FaultKind(kind), **fields)


RECOVERED = [
    pytest.param(rule("drop_reply", count=3), id="drop-3"),
    pytest.param(rule("drop_reply", count=None, probability=0.25), id="drop-25%"),
    pytest.param(rule("corrupt_byte", position=30, pages=(1,)), id="corrupt-data"),
    pytest.param(rule("corrupt_byte", position=1, count=2), id="corrupt-command-echo"),
    pytest.param(rule("corrupt_byte", position=3, count=2), id="corrupt-page-echo"),
    pytest.param(rule("corrupt_byte", count=None, probability=0.2), id="corrupt-20%"),
    pytest.param(rule("wrong_page_echo", count=3), id="wrong-echo-3"),
    pytest.param(rule("length_header", header="erased"), id="header-erased-once"),
    pytest.param(rule("length_header", header="oversize"), id="header-oversize-once"),
    pytest.param(rule("invalid_json"), id="invalid-json-once"),
    pytest.param(rule("stall", requests=3), id="stall-3"),
]


@pytest.mark.parametrize("chunked", [False, True], ids=["hidraw", "libusb-chunks"])
@pytest.mark.parametrize("fault", RECOVERED)
def test_transient_faults_are_retried_away(
    calibration: dict[str, Any], fault: FaultRule, chunked: bool
) -> None:
    panel = EmulatedGen1Panel(calibration, FaultPlan((fault,), seed=1), chunked=chunked)
    assert read_calibration(panel) == calibration
    assert panel.faults_fired.get(str(fault.kind), 0) >= 1


PERSISTENT = [
    pytest.param(
        rule("length_header", header="erased", count=None), LengthHeaderError, id="erased"
    ),
    pytest.param(rule("length_header", header="zero", count=None), LengthHeaderError, id="zero"),
    pytest.param(
        rule("length_header", header="oversize", count=None), LengthHeaderError, id="oversize"
    ),
    pytest.param(rule("length_header", header="truncated", count=None), PayloadError, id="cut"),
    pytest.param(rule("length_header", header="overlong", count=None), PayloadError, id="long"),
    pytest.param(rule("invalid_json", count=None), PayloadError, id="invalid-json"),
    pytest.param(rule("wrong_page_echo", count=None), RetriesExhaustedError, id="wrong-echo"),
    pytest.param(rule("corrupt_byte", position=1, count=None), RetriesExhaustedError, id="echo"),
    pytest.param(rule("drop_reply", count=None), LfdTimeoutError, id="silent"),
    pytest.param(rule("stall", requests=100), LfdTimeoutError, id="stall-100"),
    pytest.param(rule("unplug", after_bytes=500), DeviceDisconnectedError, id="unplug"),
]


@pytest.mark.parametrize("chunked", [False, True], ids=["hidraw", "libusb-chunks"])
@pytest.mark.parametrize(("fault", "error"), PERSISTENT)
def test_persistent_faults_give_a_clear_error(
    calibration: dict[str, Any], fault: FaultRule, error: type[Exception], chunked: bool
) -> None:
    panel = EmulatedGen1Panel(calibration, FaultPlan((fault,)), chunked=chunked)
    with pytest.raises(error):
        read_calibration(panel)


def test_single_reads_would_let_a_flipped_byte_through(calibration: dict[str, Any]) -> None:
    # Why the reader confirms each page by default: Gen1 replies carry no checksum.
    plan = FaultPlan((rule("corrupt_byte", position=30, pages=(1,), xor_mask=0x01),))
    garbled = read_calibration(EmulatedGen1Panel(calibration, plan), confirm_reads=1)
    assert garbled != calibration
    assert read_calibration(EmulatedGen1Panel(calibration, plan)) == calibration


def test_unplug_mid_transfer_then_reconnect(calibration: dict[str, Any]) -> None:
    panel = EmulatedGen1Panel(calibration, FaultPlan((rule("unplug", after_bytes=700),)))
    with pytest.raises(DeviceDisconnectedError):
        read_calibration(panel)
    assert not panel.connected
    with pytest.raises(DeviceDisconnectedError):
        panel.read(68)
    with pytest.raises(DeviceDisconnectedError):
        panel.send_feature_report(encode_read_page_request(0))
    panel.reconnect()
    assert read_calibration(panel) == calibration


def test_fault_plan_from_fixture_is_survived(calibration: dict[str, Any]) -> None:
    plan = FaultPlan.from_file(FIXTURES / "flaky_gen1.json")
    panel = EmulatedGen1Panel(calibration, plan, chunked=True)
    assert read_calibration(panel) == calibration
    assert set(panel.faults_fired) == {"drop_reply", "corrupt_byte", "wrong_page_echo", "stall"}


def test_serial_only_fault_kinds_are_refused(calibration: dict[str, Any]) -> None:
    with pytest.raises(ValueError, match="busy"):
        EmulatedGen1Panel(calibration, FaultPlan((rule("busy"),)))


gen1_rules = st.builds(
    FaultRule,
    kind=st.sampled_from(sorted(GEN1_FAULT_KINDS)),
    count=st.one_of(st.none(), st.integers(1, 4)),
    # Mostly certain faults: hypothesis's floats in [0, 1] favour tiny values that never fire.
    probability=st.one_of(st.just(1.0), st.just(1.0), st.floats(0.0, 1.0)),
    skip=st.integers(0, 6),
    position=st.one_of(st.none(), st.integers(-68, 67)),
    xor_mask=st.integers(1, 255),
    requests=st.integers(1, 8),
    after_bytes=st.integers(0, 3000),
    header=st.sampled_from(["erased", "zero", "oversize", "truncated", "overlong"]),
)


@settings(max_examples=150, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    rules=st.lists(gen1_rules, max_size=4),
    seed=st.integers(0, 2**16),
    chunked=st.booleans(),
)
def test_any_fault_plan_gives_the_calibration_or_a_clear_error(
    calibration: dict[str, Any], rules: list[FaultRule], seed: int, chunked: bool
) -> None:
    panel = EmulatedGen1Panel(calibration, FaultPlan(tuple(rules), seed=seed), chunked=chunked)
    try:
        result = read_calibration(panel)
    except (ProtocolError, LfdTimeoutError, DeviceDisconnectedError):
        return
    if result != calibration:
        # The one way through, by design of a protocol without checksums: the same byte of a
        # page damaged the same way on two reads (a fixed-position fault firing twice).
        repeated = {hit for hit in panel.corruptions if panel.corruptions.count(hit) >= 2}
        assert any(index >= 4 for _, index, _ in repeated), panel.corruptions
