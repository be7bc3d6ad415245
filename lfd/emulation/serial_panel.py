"""An emulated lenticular panel speaking the lenticular serial protocol (LSP) v1.

:class:`EmulatedSerialPanel` is the firmware side of :mod:`firmware_protocols.lenticular_serial`:
a byte-stream device (``write``/``read``, like a serial port) with two flash parameter banks.
WRITE_PARAMETERS always goes to the inactive bank; COMMIT switches banks only when the host's
CRC-32 matches that bank. A write that is cut off (unplug, power loss, flash error) therefore
never touches the parameters in use. No transport code: a pseudo-terminal bridge or a test calls
it directly. Faults come from a :class:`~lfd.emulation.faults.FaultPlan`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import fields
from typing import Any

from firmware_protocols.errors import FrameError, ProtocolError
from firmware_protocols.lenticular_serial import (
    BankSelector,
    Command,
    CommitRequest,
    DeviceIdentity,
    DeviceState,
    FrameDecoder,
    IdentifyRequest,
    LensParameters,
    ReadParametersRequest,
    Request,
    Status,
    StatusRequest,
    SubpixelCell,
    WriteParametersRequest,
    crc32,
    decode_request,
    encode_commit_reply,
    encode_error_reply,
    encode_identify_reply,
    encode_parameters,
    encode_read_parameters_reply,
    encode_status_reply,
    encode_write_parameters_reply,
    status_for_error,
)
from lfd.emulation._link import EmulatedLink
from lfd.emulation.faults import SERIAL_FAULT_KINDS, FaultInjector, FaultKind, FaultPlan
from lfd.errors import InputError

__all__ = [
    "DEFAULT_IDENTITY",
    "EmulatedSerialPanel",
    "identity_from_dict",
    "parameters_from_dict",
    "parameters_from_visual_json",
]

DEFAULT_IDENTITY = DeviceIdentity(
    vendor="lfd", model="emulated lenticular panel", serial="EMU-0001", firmware_version=(1, 0, 0)
)
"""Identity reported when none is given."""

_CELL_KEYS = ("ROffsetX", "ROffsetY", "GOffsetX", "GOffsetY", "BOffsetX", "BOffsetY")


def parameters_from_dict(data: Mapping[str, Any]) -> LensParameters:
    """Lens parameters from a mapping of :class:`LensParameters` field names.

    ``subpixel_cells`` may be a list of mappings with the :class:`SubpixelCell` field names
    (``r_x`` ...). Unknown keys are refused.

    Raises
    ------
    lfd.errors.InputError
        If a key is unknown or missing, or a value is out of range.
    """
    known = {item.name for item in fields(LensParameters)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise InputError(f"unknown lens parameter(s) {', '.join(unknown)}")
    values = dict(data)
    try:
        values["subpixel_cells"] = tuple(
            cell if isinstance(cell, SubpixelCell) else SubpixelCell(**cell)
            for cell in values.get("subpixel_cells", ())
        )
        parameters = LensParameters(**values)
    except TypeError as error:
        raise InputError(f"lens parameters: {error}") from error
    problems = parameters.problems()
    if problems:
        raise InputError("lens parameters: " + "; ".join(problems))
    return parameters


def _unwrap(visual: Mapping[str, Any], key: str, default: float | None = None) -> float:
    value = visual.get(key, default)
    if isinstance(value, Mapping):
        value = value.get("value")
    if value is None or isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"visual.json field '{key}' is missing or not a number")
    return float(value)


def _integral(visual: Mapping[str, Any], key: str, default: float | None = None) -> int:
    value = _unwrap(visual, key, default)
    if not math.isfinite(value) or value != int(value):
        raise InputError(f"visual.json field '{key}' must be a whole number, got {value}")
    return int(value)


def parameters_from_visual_json(visual: Mapping[str, Any]) -> LensParameters:
    """Lens parameters from a raw Looking Glass ``visual.json`` object.

    Accepts ``{"value": x}`` wrappers and bare numbers, ints for floats, and both spellings of
    ``CellPatternMode``; ``fringe``, ``verticalAngle``, the flips and the cell fields default
    to 0 / none, ``invView`` to 1.

    Raises
    ------
    lfd.errors.InputError
        If a required field is missing or a value is out of range.
    """
    mode_key = "CellPatternMode" if "CellPatternMode" in visual else "cellPatternMode"
    cells = []
    for index, cell in enumerate(visual.get("subpixelCells", ()) or ()):
        if not isinstance(cell, Mapping):
            raise InputError(f"visual.json subpixelCells[{index}] is not an object")
        cells.append(SubpixelCell(*(_unwrap(cell, key) for key in _CELL_KEYS)))
    data = {
        "pitch": _unwrap(visual, "pitch"),
        "slope": _unwrap(visual, "slope"),
        "center": _unwrap(visual, "center"),
        "dpi": _unwrap(visual, "DPI"),
        "screen_width": _integral(visual, "screenW"),
        "screen_height": _integral(visual, "screenH"),
        "view_cone": _unwrap(visual, "viewCone"),
        "inv_view": bool(_unwrap(visual, "invView", 1.0)),
        "flip_x": bool(_unwrap(visual, "flipImageX", 0.0)),
        "flip_y": bool(_unwrap(visual, "flipImageY", 0.0)),
        "flip_subpixels": bool(_unwrap(visual, "flipSubp", 0.0)),
        "cell_pattern_mode": _integral(visual, mode_key, 0.0),
        "fringe": _unwrap(visual, "fringe", 0.0),
        "vertical_angle": _unwrap(visual, "verticalAngle", 0.0),
        "subpixel_cells": tuple(cells),
    }
    return parameters_from_dict(data)


def identity_from_dict(data: Mapping[str, Any]) -> DeviceIdentity:
    """A device identity from ``{"vendor", "model", "serial", "firmware_version"}``.

    ``firmware_version`` may be ``[major, minor, patch]`` or ``"major.minor.patch"``.

    Raises
    ------
    lfd.errors.InputError
        If a key is unknown or missing, or a value is malformed.
    """
    known = {item.name for item in fields(DeviceIdentity)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise InputError(f"unknown identity field(s) {', '.join(unknown)}")
    values = dict(data)
    version: Any = values.get("firmware_version", (1, 0, 0))
    if isinstance(version, str):
        version = version.split(".")
    try:
        parts = tuple(int(part) for part in version)
    except (TypeError, ValueError) as error:
        raise InputError(f"firmware_version {version!r} is not three integers") from error
    if len(parts) != 3 or not all(0 <= part <= 255 for part in parts):
        raise InputError(f"firmware_version {version!r} must be three integers 0..255")
    values["firmware_version"] = parts
    try:
        identity = DeviceIdentity(**values)
    except TypeError as error:
        raise InputError(f"device identity: {error}") from error
    for name in ("vendor", "model", "serial"):
        text = getattr(identity, name)
        if not isinstance(text, str) or len(text.encode("utf-8")) > 64:
            raise InputError(f"identity {name} must be a string of at most 64 UTF-8 bytes")
    return identity


class EmulatedSerialPanel:
    """Device-side emulation of an LSP v1 panel: a byte stream with two flash banks.

    Parameters
    ----------
    parameters
        Parameters stored in bank 0, which starts active: a :class:`LensParameters`, a mapping
        of its fields (:func:`parameters_from_dict`), or None for an unprogrammed panel (both
        banks empty).
    identity
        What IDENTIFY reports: a :class:`DeviceIdentity`, a mapping
        (:func:`identity_from_dict`), or None for :data:`DEFAULT_IDENTITY`.
    faults
        Faults to inject (kinds in :data:`~lfd.emulation.faults.SERIAL_FAULT_KINDS`).
    address
        Name used in error messages.

    Notes
    -----
    Flash persists across :meth:`reconnect`; RAM state (a partial frame, pending replies, the
    *staged* mark that allows a COMMIT) does not. Each bank stores its block, then its CRC-32:
    a bank is valid only when the two agree, so an interrupted write leaves it invalid.
    ``read`` never blocks: with nothing pending it returns ``b""`` at once, as a serial read
    that timed out does.
    """

    def __init__(
        self,
        parameters: LensParameters | Mapping[str, Any] | None,
        identity: DeviceIdentity | Mapping[str, Any] | None = None,
        faults: FaultPlan | None = None,
        *,
        address: str = "virtual://lsp",
    ) -> None:
        plan = faults if faults is not None else FaultPlan()
        plan.check_kinds(SERIAL_FAULT_KINDS, "an emulated serial panel")
        if isinstance(parameters, Mapping):
            parameters = parameters_from_dict(parameters)
        if isinstance(identity, Mapping):
            identity = identity_from_dict(identity)
        self.identity = identity if identity is not None else DEFAULT_IDENTITY
        self.address = address
        self.faults = plan
        self._injector = FaultInjector(plan)
        self._blocks: list[bytes | None] = [None, None]
        self._stored_crcs: list[int | None] = [None, None]
        if parameters is not None:
            self._flash_write(0, encode_parameters(parameters))
        self._active = 0
        self._commit_count = 0
        self._staged = False
        self._last_error = 0
        self._decoder = FrameDecoder()
        self._outgoing = bytearray()
        self._stall_remaining = 0
        self._power_lost = False
        self._link = EmulatedLink(self._injector, address)
        self.requests_received = 0
        """Request frames decoded (diagnostics)."""

    @classmethod
    def from_visual_json(
        cls,
        visual: Mapping[str, Any],
        identity: DeviceIdentity | Mapping[str, Any] | None = None,
        faults: FaultPlan | None = None,
        *,
        address: str = "virtual://lsp",
    ) -> EmulatedSerialPanel:
        """A panel whose bank 0 holds the lens values of a Looking Glass ``visual.json``.

        Without an identity, the JSON ``serial`` is reported as the serial.
        """
        if identity is None:
            serial = visual.get("serial", DEFAULT_IDENTITY.serial)
            identity = DeviceIdentity(
                vendor=DEFAULT_IDENTITY.vendor,
                model=DEFAULT_IDENTITY.model,
                serial=str(serial)[:64],
            )
        return cls(parameters_from_visual_json(visual), identity, faults, address=address)

    # ---------------------------------------------------------------- state for tests and tools

    @property
    def connected(self) -> bool:
        """False after an ``unplug`` fault, until :meth:`reconnect`."""
        return self._link.connected

    @property
    def active_bank(self) -> int:
        """The bank in use, 0 or 1."""
        return self._active

    @property
    def faults_fired(self) -> dict[str, int]:
        """Firings per fault kind so far."""
        return dict(self._injector.fired)

    def bank_valid(self, bank: int) -> bool:
        """True when ``bank`` holds a block whose stored CRC matches."""
        block, stored = self._blocks[bank], self._stored_crcs[bank]
        return block is not None and stored is not None and crc32(block) == stored

    def bank_block(self, bank: int) -> bytes | None:
        """The block stored in ``bank`` (None when empty or invalid)."""
        return self._blocks[bank] if self.bank_valid(bank) else None

    def reconnect(self) -> None:
        """Power-cycle and plug back in: flash is kept, RAM state is lost."""
        self._decoder.reset()
        self._outgoing.clear()
        self._staged = False
        self._stall_remaining = 0
        self._last_error = 0
        self._link.connect()

    # ---------------------------------------------------------------- the byte stream

    def write(self, data: bytes, timeout: float | None = None) -> int:
        """Receive bytes from the host; complete frames are handled at once.

        Returns
        -------
        int
            ``len(data)``.

        Raises
        ------
        lfd.errors.DeviceDisconnectedError
            If the panel is, or gets, disconnected; the bytes before the cut were received.
        """
        data = bytes(data)
        allowed = self._link.allow(len(data))
        self._power_lost = False
        for item in self._decoder.feed(data[:allowed]):
            if self._power_lost:
                break
            self._handle(item)
        self._link.check()
        return len(data)

    def read(self, size: int, timeout: float | None = None) -> bytes:
        """Return up to ``size`` pending reply bytes, ``b""`` when none.

        Parameters
        ----------
        size
            Most bytes wanted.
        timeout
            Accepted for signature compatibility; the emulator never waits.

        Raises
        ------
        lfd.errors.DeviceDisconnectedError
            If the panel is disconnected.
        """
        self._link.check()
        wanted = min(max(0, size), len(self._outgoing))
        allowed = self._link.allow(wanted)
        chunk = bytes(self._outgoing[:allowed])
        del self._outgoing[:allowed]
        if not self._link.connected:
            self._outgoing.clear()
        return chunk

    # ---------------------------------------------------------------- firmware

    def _handle(self, item: Any) -> None:
        if isinstance(item, FrameError):
            status = status_for_error(item)
            self._last_error = status
            sequence = item.sequence if item.sequence is not None else 0
            self._send(encode_error_reply(sequence, Command.ERROR, status), command=None)
            return
        try:
            request = decode_request(item)
        except ProtocolError as error:
            status = status_for_error(error)
            self._last_error = status
            self._send(encode_error_reply(item.sequence, item.command, status), command=None)
            return
        self.requests_received += 1
        name = Command(item.command).name
        injector = self._injector
        if self._stall_remaining > 0:
            self._stall_remaining -= 1
            return
        stall = injector.fires(FaultKind.STALL, command=name)
        if stall is not None:
            self._stall_remaining = stall.rule.requests - 1
            return
        if injector.fires(FaultKind.BUSY, command=name) is not None:
            self._last_error = Status.BUSY
            self._send(encode_error_reply(request.sequence, item.command, Status.BUSY), name)
            return
        reply = self._carry_out(request)
        if reply is None:
            return
        if injector.fires(FaultKind.DROP_REPLY, command=name) is not None:
            return
        self._send(reply, name)

    def _send(self, reply: bytes, command: str | None) -> None:
        wire = bytearray(reply)
        noise = self._injector.fires(FaultKind.NOISE, command=command)
        if noise is not None:
            wire[:0] = bytes(noise.rng.randrange(256) for _ in range(noise.rule.noise_bytes))
        corrupt = self._injector.fires(FaultKind.CORRUPT_BYTE, command=command)
        if corrupt is not None:
            position = corrupt.rule.position
            if position is None:
                position = corrupt.rng.randrange(len(wire))
            wire[position % len(wire)] ^= corrupt.rule.xor_mask
        self._outgoing += wire

    def _fail(self, request: Request, command: Command, status: Status) -> bytes:
        self._last_error = status
        return encode_error_reply(request.sequence, command, status)

    def _carry_out(self, request: Request) -> bytes | None:
        if isinstance(request, IdentifyRequest):
            return encode_identify_reply(request.sequence, self.identity)
        if isinstance(request, StatusRequest):
            return encode_status_reply(request.sequence, self._state())
        if isinstance(request, ReadParametersRequest):
            bank = self._active if request.bank is BankSelector.ACTIVE else 1 - self._active
            block = self.bank_block(bank)
            if block is None:
                return self._fail(request, Command.READ_PARAMETERS, Status.BANK_EMPTY)
            return encode_read_parameters_reply(request.sequence, bank, block)
        if isinstance(request, WriteParametersRequest):
            return self._write_inactive(request)
        if isinstance(request, CommitRequest):
            return self._commit(request)
        raise AssertionError(f"unhandled request {request!r}")  # decode_request is exhaustive

    def _write_inactive(self, request: WriteParametersRequest) -> bytes | None:
        bank = 1 - self._active
        # Anything written to the inactive bank voids an earlier verification.
        self._staged = False
        name = Command.WRITE_PARAMETERS.name
        if self._injector.fires(FaultKind.FLASH_ERROR, command=name) is not None:
            self._blocks[bank] = None
            self._stored_crcs[bank] = None
            return self._fail(request, Command.WRITE_PARAMETERS, Status.FLASH_ERROR)
        if self._injector.fires(FaultKind.INTERRUPT_FLASH_WRITE, command=name) is not None:
            # Power fails after half the block: the old CRC no longer matches the bank.
            self._blocks[bank] = request.block[: len(request.block) // 2]
            self._power_lost = True
            self._link.drop()
            return None
        self._flash_write(bank, request.block)
        self._staged = True
        return encode_write_parameters_reply(request.sequence, bank, crc32(request.block))

    def _commit(self, request: CommitRequest) -> bytes:
        inactive = 1 - self._active
        if not self._staged:
            return self._fail(request, Command.COMMIT, Status.NOT_STAGED)
        block = self.bank_block(inactive)
        if block is None or crc32(block) != request.crc32:
            return self._fail(request, Command.COMMIT, Status.VERIFY_FAILED)
        self._active = inactive
        self._staged = False
        self._commit_count = (self._commit_count + 1) & 0xFFFFFFFF
        return encode_commit_reply(request.sequence, self._active, self._commit_count)

    def _flash_write(self, bank: int, block: bytes) -> None:
        # Data first, CRC last: a cut between the two leaves the bank invalid, never half-valid.
        self._blocks[bank] = bytes(block)
        self._stored_crcs[bank] = crc32(block)

    def _state(self) -> DeviceState:
        return DeviceState(
            active_bank=self._active,
            active_valid=self.bank_valid(self._active),
            inactive_valid=self.bank_valid(1 - self._active),
            staged=self._staged,
            commit_count=self._commit_count,
            last_error=self._last_error,
        )
