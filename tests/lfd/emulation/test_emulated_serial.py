"""The emulated LSP panel, driven by a small host: identify, read, write + verify + commit, and
faults that never cost the panel its stored parameters."""

from __future__ import annotations

import contextlib
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from firmware_protocols.errors import DeviceStatusError, EchoError, ProtocolError
from firmware_protocols.lenticular_serial import (
    TRANSIENT_STATUSES,
    BankSelector,
    CommitResult,
    DeviceIdentity,
    DeviceState,
    Frame,
    FrameDecoder,
    LensParameters,
    ParametersReadback,
    Status,
    crc32,
    decode_commit_reply,
    decode_identify_reply,
    decode_read_parameters_reply,
    decode_status_reply,
    decode_write_parameters_reply,
    encode_commit_request,
    encode_frame,
    encode_identify_request,
    encode_parameters,
    encode_read_parameters_request,
    encode_status_request,
    encode_write_parameters_request,
)
from lfd.emulation import (
    EmulatedSerialPanel,
    FaultKind,
    FaultPlan,
    FaultRule,
    identity_from_dict,
    parameters_from_dict,
    parameters_from_visual_json,
)
from lfd.emulation.faults import SERIAL_FAULT_KINDS
from lfd.errors import DeviceDisconnectedError, InputError, LfdTimeoutError

FIXTURES = Path(__file__).parent / "fixtures"
CALIBRATION_FILE = (
    "looking_glass_calibration/verbatim/mistergiantmedia__QuiltConverter__visual.json"
)

OLD = {
    "pitch": 52.58,
    "slope": -7.2,
    "center": 0.5,
    "dpi": 324.0,
    "screen_width": 1536,
    "screen_height": 2048,
    "view_cone": 40.0,
}
NEW = LensParameters(
    pitch=52.61,
    slope=-7.19,
    center=0.4375,
    dpi=324.0,
    screen_width=1536,
    screen_height=2048,
    view_cone=40.0,
    flip_subpixels=True,
)
IDENTITY = {"vendor": "Acme", "model": "AL-8", "serial": "AL8-0007", "firmware_version": "1.4.2"}

Reply = TypeVar("Reply")


class Host:
    """A host as the lead's serial device layer would be: sequence numbers, matching, retries."""

    def __init__(self, panel: EmulatedSerialPanel, *, attempts: int = 6) -> None:
        self.panel = panel
        self.attempts = attempts
        self.decoder = FrameDecoder()
        self.sequence = 0

    def transact(self, encode: Callable[[int], bytes], decode: Callable[..., Reply]) -> Reply:
        last: Exception | None = None
        for _ in range(self.attempts):
            self.sequence = (self.sequence + 1) & 0xFF
            self.panel.write(encode(self.sequence))
            try:
                return self._await(self.sequence, decode)
            except DeviceStatusError as error:
                if error.code not in TRANSIENT_STATUSES:
                    raise
                last = error
            except TimeoutError as error:
                last = error
        raise LfdTimeoutError(f"no good reply in {self.attempts} attempts: {last}", timeout=0.1)

    def _await(self, sequence: int, decode: Callable[..., Reply]) -> Reply:
        for _ in range(100):  # bounded: the emulator answers at once or not at all
            chunk = self.panel.read(512, timeout=0.1)
            if not chunk:
                break
            for item in self.decoder.feed(chunk):
                if not isinstance(item, Frame):
                    continue  # line noise, a damaged reply: wait for the next frame
                try:
                    return decode(item, sequence=sequence)
                except EchoError:
                    continue  # a stale reply to an earlier request
        raise TimeoutError("no reply")

    def identify(self) -> DeviceIdentity:
        return self.transact(encode_identify_request, decode_identify_reply)

    def status(self) -> DeviceState:
        return self.transact(encode_status_request, decode_status_reply)

    def read(self, bank: BankSelector = BankSelector.ACTIVE) -> ParametersReadback:
        return self.transact(
            lambda seq: encode_read_parameters_request(seq, bank), decode_read_parameters_reply
        )

    def install(self, parameters: LensParameters) -> CommitResult:
        """Write to the inactive bank, read it back, compare, commit by CRC."""
        block = encode_parameters(parameters)
        written = self.transact(
            lambda seq: encode_write_parameters_request(seq, parameters),
            decode_write_parameters_reply,
        )
        assert written.crc32 == crc32(block)
        readback = self.read(BankSelector.INACTIVE)
        if readback.block != block:
            raise ProtocolError("read-back of the inactive bank differs from what was written")
        commits_before = self.status().commit_count
        try:
            return self.transact(
                lambda seq: encode_commit_request(seq, crc32(readback.block)), decode_commit_reply
            )
        except DeviceStatusError as error:
            # COMMIT is not idempotent: when its reply was lost, a resent COMMIT finds nothing
            # staged. STATUS tells whether the first one took effect.
            state = self.status()
            if error.code == Status.NOT_STAGED and state.commit_count == commits_before + 1:
                return CommitResult(state.active_bank, state.commit_count)
            raise


def make_panel(*rules: FaultRule, seed: int = 0) -> EmulatedSerialPanel:
    return EmulatedSerialPanel(OLD, IDENTITY, FaultPlan(rules, seed=seed))


def rule(kind: str, **fields: Any) -> FaultRule:
    return FaultRule(FaultKind(kind), **fields)


def test_identify() -> None:
    identity = Host(make_panel()).identify()
    assert identity == DeviceIdentity("Acme", "AL-8", "AL8-0007", (1, 4, 2), 1, 1024)


def test_read_active_parameters() -> None:
    readback = Host(make_panel()).read()
    assert readback.bank == 0
    assert readback.parameters == parameters_from_dict(OLD)


def test_write_verify_commit_switches_banks_and_keeps_the_old_copy() -> None:
    panel = make_panel()
    host = Host(panel)
    result = host.install(NEW)
    assert result == CommitResult(active_bank=1, commit_count=1)
    assert host.read().parameters == NEW
    assert host.read(BankSelector.INACTIVE).parameters == parameters_from_dict(OLD)
    state = host.status()
    assert (state.active_bank, state.staged, state.active_valid, state.inactive_valid) == (
        1,
        False,
        True,
        True,
    )
    # A second install goes to bank 0 and back again.
    assert host.install(parameters_from_dict(OLD)).active_bank == 0


def test_unplug_mid_write_keeps_the_old_parameters() -> None:
    identify_bytes = len(encode_identify_request(1))
    # The cable drops 100 bytes into the WRITE_PARAMETERS frame (after an IDENTIFY exchange).
    panel = make_panel(rule("unplug", after_bytes=identify_bytes + 27 + 100))
    host = Host(panel)
    host.identify()
    with pytest.raises(DeviceDisconnectedError):
        host.install(NEW)
    with pytest.raises(DeviceDisconnectedError):
        panel.read(64)
    panel.reconnect()
    host = Host(panel)
    assert host.read().parameters == parameters_from_dict(OLD)
    assert host.status().staged is False
    host.install(NEW)
    assert host.read().parameters == NEW


def test_unplug_between_write_and_commit_keeps_the_old_parameters() -> None:
    write = len(encode_write_parameters_request(1, NEW))
    panel = make_panel(rule("unplug", after_bytes=write + 5))  # inside the WRITE reply
    with pytest.raises(DeviceDisconnectedError):
        Host(panel).install(NEW)
    panel.reconnect()
    host = Host(panel)
    assert host.read().parameters == parameters_from_dict(OLD)
    # Staging does not survive a power cycle: a stale inactive bank cannot be committed.
    with pytest.raises(DeviceStatusError, match="NOT_STAGED"):
        host.transact(
            lambda seq: encode_commit_request(seq, crc32(encode_parameters(NEW))),
            decode_commit_reply,
        )


def test_power_loss_during_the_flash_write_keeps_the_old_parameters() -> None:
    panel = make_panel(rule("interrupt_flash_write"))
    with pytest.raises(DeviceDisconnectedError):
        Host(panel).install(NEW)
    panel.reconnect()
    host = Host(panel)
    state = host.status()
    assert (state.active_bank, state.active_valid, state.inactive_valid) == (0, True, False)
    assert host.read().parameters == parameters_from_dict(OLD)
    with pytest.raises(DeviceStatusError, match="BANK_EMPTY"):
        host.read(BankSelector.INACTIVE)


def test_flash_error_is_reported_and_harmless() -> None:
    panel = make_panel(rule("flash_error"))
    host = Host(panel)
    with pytest.raises(DeviceStatusError, match="FLASH_ERROR") as caught:
        host.install(NEW)
    assert caught.value.code == Status.FLASH_ERROR
    assert host.read().parameters == parameters_from_dict(OLD)
    assert host.status().last_error == Status.FLASH_ERROR
    host.install(NEW)
    assert host.read().parameters == NEW


def test_commit_refuses_a_wrong_crc_and_an_unstaged_bank() -> None:
    panel = make_panel()
    host = Host(panel)
    with pytest.raises(DeviceStatusError, match="NOT_STAGED"):
        host.transact(lambda seq: encode_commit_request(seq, 0), decode_commit_reply)
    host.transact(
        lambda seq: encode_write_parameters_request(seq, NEW), decode_write_parameters_reply
    )
    with pytest.raises(DeviceStatusError, match="VERIFY_FAILED"):
        host.transact(lambda seq: encode_commit_request(seq, 0x12345678), decode_commit_reply)
    assert host.read().parameters == parameters_from_dict(OLD)
    assert panel.active_bank == 0


def test_a_later_write_voids_the_crc_of_an_earlier_one() -> None:
    host = Host(make_panel())
    for parameters in (NEW, parameters_from_dict({**OLD, "center": 0.125})):
        host.transact(
            lambda seq, p=parameters: encode_write_parameters_request(seq, p),
            decode_write_parameters_reply,
        )
    with pytest.raises(DeviceStatusError, match="VERIFY_FAILED"):
        host.transact(
            lambda seq: encode_commit_request(seq, crc32(encode_parameters(NEW))),
            decode_commit_reply,
        )


def test_unprogrammed_panel_reports_an_empty_bank() -> None:
    host = Host(EmulatedSerialPanel(None))
    with pytest.raises(DeviceStatusError, match="BANK_EMPTY"):
        host.read()
    assert host.status().active_valid is False
    host.install(NEW)
    assert host.read().parameters == NEW


RECOVERED = [
    pytest.param(rule("busy", count=3), id="busy-3"),
    pytest.param(rule("drop_reply", count=2), id="drop-2"),
    pytest.param(rule("drop_reply", commands=("COMMIT",)), id="drop-commit-reply"),
    pytest.param(rule("stall", requests=3), id="stall-3"),
    pytest.param(rule("corrupt_byte", count=3), id="corrupt-3"),
    pytest.param(rule("corrupt_byte", position=0, count=2), id="corrupt-delimiter"),
    pytest.param(rule("noise", noise_bytes=40, count=None), id="noise-always"),
    pytest.param(rule("corrupt_byte", count=None, probability=0.3), id="corrupt-30%"),
]


@pytest.mark.parametrize("fault", RECOVERED)
def test_transient_faults_are_retried_away(fault: FaultRule) -> None:
    panel = make_panel(fault, seed=2)
    host = Host(panel)
    assert host.identify().serial == "AL8-0007"
    host.install(NEW)
    assert host.read().parameters == NEW
    assert panel.faults_fired.get(str(fault.kind), 0) >= 1


def test_fault_plan_from_fixture_is_survived() -> None:
    panel = EmulatedSerialPanel(OLD, IDENTITY, FaultPlan.from_file(FIXTURES / "flaky_serial.json"))
    host = Host(panel)
    host.install(NEW)
    assert host.read().parameters == NEW
    assert set(panel.faults_fired) == {"busy", "noise", "corrupt_byte", "drop_reply"}


def test_device_answers_garbage_with_error_replies() -> None:
    panel = make_panel()
    panel.write(b"\x00hello\x00")  # 'h' as a COBS code byte points past the end
    (reply,) = FrameDecoder().feed(panel.read(512))
    assert isinstance(reply, Frame)
    assert (reply.command, reply.payload) == (0xFF, bytes([Status.BAD_FRAME]))
    panel.write(b"\x00\x03ab\x00")  # unstuffs to 2 bytes, shorter than any frame
    (short,) = FrameDecoder().feed(panel.read(512))
    assert isinstance(short, Frame)
    assert (short.command, short.payload) == (0xFF, bytes([Status.BAD_LENGTH]))
    damaged = bytearray(encode_status_request(77))
    damaged[-2] ^= 0x01  # a CRC byte: the header, sequence included, survives
    panel.write(bytes(damaged))
    (nack,) = FrameDecoder().feed(panel.read(512))
    assert isinstance(nack, Frame)
    assert (nack.command, nack.sequence, nack.payload) == (0xFF, 77, bytes([Status.BAD_CRC]))
    panel.write(encode_frame(Frame(0x42, 9)))
    (unknown,) = FrameDecoder().feed(panel.read(512))
    assert isinstance(unknown, Frame)
    assert (unknown.command, unknown.sequence, unknown.payload) == (0xC2, 9, b"\x03")
    panel.write(encode_frame(Frame(0x01, 10, version=2)))
    (version,) = FrameDecoder().feed(panel.read(512))
    assert isinstance(version, Frame)
    assert version.payload == bytes([Status.BAD_VERSION, 1])


@settings(max_examples=200)
@given(st.lists(st.binary(max_size=300), max_size=6))
def test_any_bytes_get_well_formed_replies(chunks: list[bytes]) -> None:
    panel = make_panel()
    for chunk in chunks:
        assert panel.write(chunk) == len(chunk)
    replies = FrameDecoder().feed(panel.read(1 << 20))
    assert all(isinstance(item, Frame) and item.is_reply for item in replies)
    assert Host(panel).read().parameters == parameters_from_dict(OLD)


serial_rules = st.builds(
    FaultRule,
    kind=st.sampled_from(sorted(SERIAL_FAULT_KINDS)),
    count=st.one_of(st.none(), st.integers(1, 3)),
    # Mostly certain faults: hypothesis's floats in [0, 1] favour tiny values that never fire.
    probability=st.one_of(st.just(1.0), st.just(1.0), st.floats(0.0, 1.0)),
    skip=st.integers(0, 3),
    commands=st.sampled_from(
        [(), ("WRITE_PARAMETERS",), ("COMMIT",), ("READ_PARAMETERS",), ("STATUS",)]
    ),
    position=st.one_of(st.none(), st.integers(-50, 50)),
    requests=st.integers(1, 8),
    after_bytes=st.integers(0, 1500),
    noise_bytes=st.integers(1, 64),
)


@settings(max_examples=150, suppress_health_check=[HealthCheck.too_slow])
@given(rules=st.lists(serial_rules, max_size=4), seed=st.integers(0, 2**16))
def test_install_under_any_faults_is_atomic(rules: list[FaultRule], seed: int) -> None:
    panel = EmulatedSerialPanel(OLD, IDENTITY, FaultPlan(tuple(rules), seed=seed))
    with contextlib.suppress(ProtocolError, LfdTimeoutError, DeviceDisconnectedError):
        Host(panel).install(NEW)
    panel.reconnect()
    active = panel.bank_block(panel.active_bank)
    assert active in (encode_parameters(parameters_from_dict(OLD)), encode_parameters(NEW))


# ---------------------------------------------------------------------------------- loading


def test_from_visual_json(shared_data: Path) -> None:
    visual = json.loads((shared_data / CALIBRATION_FILE).read_text(encoding="utf-8"))
    panel = EmulatedSerialPanel.from_visual_json(visual)
    host = Host(panel)
    assert host.identify().serial == "LKG-J00133"
    parameters = host.read().parameters
    assert parameters == parameters_from_visual_json(visual)
    assert parameters.pitch == visual["pitch"]["value"]
    assert (parameters.screen_width, parameters.cell_pattern_mode) == (3840, 2)
    assert parameters.inv_view is False
    assert parameters.subpixel_cells[1].r_y == -0.25


def test_parameters_from_visual_json_accepts_bare_ints_and_lowercase_mode() -> None:
    parameters = parameters_from_visual_json(
        {
            "pitch": 47,
            "slope": {"value": -5},
            "center": 0,
            "DPI": 338,
            "screenW": 2560,
            "screenH": {"value": 1600.0},
            "viewCone": 40,
            "cellPatternMode": 0,
        }
    )
    assert (parameters.pitch, parameters.inv_view, parameters.screen_height) == (47.0, True, 1600)


@pytest.mark.parametrize(
    ("visual", "problem"),
    [
        ({"slope": 1}, "pitch"),
        (
            {
                **{k: 1 for k in ("pitch", "slope", "center", "DPI", "viewCone")},
                "screenW": 1.5,
                "screenH": 1,
            },
            "whole number",
        ),
        (
            {
                **{k: 1 for k in ("pitch", "slope", "center", "DPI", "screenW", "screenH")},
                "viewCone": 0,
            },
            "view_cone",
        ),
    ],
)
def test_parameters_from_visual_json_rejects(visual: dict[str, Any], problem: str) -> None:
    with pytest.raises(InputError, match=problem):
        parameters_from_visual_json(visual)


def test_dict_loaders_reject_unknown_and_bad_fields() -> None:
    with pytest.raises(InputError, match="unknown lens parameter"):
        parameters_from_dict({**OLD, "pitch_mm": 1.0})
    with pytest.raises(InputError, match="dpi"):
        parameters_from_dict({**OLD, "dpi": 0.0})
    with pytest.raises(InputError, match="missing"):
        parameters_from_dict({"pitch": 1.0})
    with pytest.raises(InputError, match="unknown identity"):
        identity_from_dict({**IDENTITY, "colour": "red"})
    with pytest.raises(InputError, match="three integers"):
        identity_from_dict({**IDENTITY, "firmware_version": "1.x.2"})
    with pytest.raises(InputError, match="64 UTF-8 bytes"):
        identity_from_dict({**IDENTITY, "serial": "s" * 65})
    assert identity_from_dict(IDENTITY).firmware_version == (1, 4, 2)


def test_gen1_only_fault_kinds_are_refused() -> None:
    with pytest.raises(ValueError, match="wrong_page_echo"):
        make_panel(rule("wrong_page_echo"))
