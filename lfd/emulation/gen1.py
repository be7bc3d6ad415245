"""An emulated Looking Glass Gen1 panel: the HID side of its calibration EEPROM.

:class:`EmulatedGen1Panel` answers page read requests exactly as the codec in
:mod:`firmware_protocols.looking_glass_hid` describes, from an EEPROM image built from a
``visual.json`` dict. It has the hidapi device surface a host uses (``send_feature_report``,
``read``) and no transport code: a ``virtual://`` transport or a test calls it directly.
Faults come from a :class:`~lfd.emulation.faults.FaultPlan`.
"""

from __future__ import annotations

import json
import struct
from collections import deque
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from firmware_protocols.errors import ProtocolError
from firmware_protocols.looking_glass_hid import (
    LENGTH_HEADER_SIZE,
    MAX_JSON_LENGTH,
    MAX_PAGE,
    PRODUCT_ID,
    PRODUCT_STRING,
    REPLY_HEADER_SIZE,
    REPLY_SIZE,
    USB_PACKET_SIZE,
    VENDOR_ID,
    decode_read_page_request,
    encode_calibration_json,
    encode_eeprom_image,
    encode_page_reply,
)
from lfd.emulation._link import EmulatedLink
from lfd.emulation.faults import (
    GEN1_FAULT_KINDS,
    FaultInjector,
    FaultKind,
    FaultPlan,
    read_spec_text,
)
from lfd.errors import InputError

__all__ = ["EmulatedGen1Panel"]

_LENGTH_HEADER = struct.Struct(">I")
# The first JSON byte sits right after the reply header and the length header.
_FIRST_JSON_BYTE = REPLY_HEADER_SIZE + LENGTH_HEADER_SIZE


class EmulatedGen1Panel:
    """Device-side emulation of a Gen1 unit's HID calibration interface.

    Parameters
    ----------
    calibration_json
        The ``visual.json`` object to store, as loaded by :func:`json.load` (raw Looking Glass
        form, ``{"value": ...}`` wrappers and all). It is stored as compact JSON.
    faults
        Faults to inject (kinds in :data:`~lfd.emulation.faults.GEN1_FAULT_KINDS`).
    chunked
        Deliver each 68-byte reply as a 64-byte read then a 4-byte read, as libusb-based hidapi
        does; otherwise one 68-byte read, as hidraw does.
    buttons
        Initial button bitmask reported in byte 0 of every reply (settable later).
    address
        Name used in error messages.

    Raises
    ------
    ValueError
        If the calibration cannot be stored (NaN, over 64 KiB) or the plan holds kinds a Gen1
        panel cannot inject.

    Notes
    -----
    ``read`` never blocks: with nothing pending it returns ``b""`` at once, which is what a
    timed-out hidapi read returns. Malformed feature reports (wrong size, report id or command)
    are ignored, as a firmware would; :attr:`ignored_requests` counts them.
    """

    vendor_id = VENDOR_ID
    product_id = PRODUCT_ID
    product_string = PRODUCT_STRING
    serial_number = "C"
    """The HID serial of real units: not unique (the JSON ``serial`` is)."""

    def __init__(
        self,
        calibration_json: Mapping[str, Any],
        faults: FaultPlan | None = None,
        *,
        chunked: bool = False,
        buttons: int = 0,
        address: str = "virtual://gen1",
    ) -> None:
        image = encode_eeprom_image(encode_calibration_json(calibration_json))
        self._setup(image, faults, chunked=chunked, buttons=buttons, address=address)

    @classmethod
    def from_eeprom_image(
        cls,
        image: bytes,
        faults: FaultPlan | None = None,
        *,
        chunked: bool = False,
        buttons: int = 0,
        address: str = "virtual://gen1",
    ) -> EmulatedGen1Panel:
        """A panel whose EEPROM holds ``image`` verbatim (erased or corrupt images included).

        Pages past the image read as erased (0xFF).
        """
        panel = cls.__new__(cls)
        panel._setup(bytes(image), faults, chunked=chunked, buttons=buttons, address=address)
        return panel

    @classmethod
    def from_file(
        cls,
        path: str | Path,
        faults: FaultPlan | None = None,
        *,
        chunked: bool = False,
        buttons: int = 0,
        address: str = "virtual://gen1",
    ) -> EmulatedGen1Panel:
        """A panel storing the ``visual.json`` at ``path``; options as for the constructor.

        Raises
        ------
        lfd.errors.InputError
            If the file cannot be read or is not a JSON object.
        """
        path = Path(path)
        text = read_spec_text(path, "calibration")
        try:
            calibration = json.loads(text)
        except json.JSONDecodeError as error:
            raise InputError(f"cannot load calibration: {error}", path=str(path)) from error
        if not isinstance(calibration, dict):
            raise InputError("calibration file is not a JSON object", path=str(path))
        return cls(calibration, faults, chunked=chunked, buttons=buttons, address=address)

    def _setup(
        self, image: bytes, faults: FaultPlan | None, *, chunked: bool, buttons: int, address: str
    ) -> None:
        plan = faults if faults is not None else FaultPlan()
        plan.check_kinds(GEN1_FAULT_KINDS, "an emulated Gen1 panel")
        if not 0 <= buttons <= 0xFF:
            raise ValueError(f"buttons bitmask {buttons} is outside 0..255")
        self._eeprom = image
        self.chunked = chunked
        self.buttons = buttons
        self.address = address
        self.faults = plan
        self._injector = FaultInjector(plan)
        self._link = EmulatedLink(self._injector, address)
        self._outgoing: deque[bytes] = deque()
        # Replies held back by a late_reply fault, delivered on the next request.
        self._late: list[bytes] = []
        self._stall_remaining = 0
        self.requests_received = 0
        """Page requests decoded (diagnostics)."""
        self.ignored_requests = 0
        """Feature reports that did not decode as a page request."""
        self.corruptions: list[tuple[int, int, int]] = []
        """``(page, reply byte index, xor mask)`` of every ``corrupt_byte`` applied. The same
        entry twice means two identical damaged copies, which no host can tell from data."""

    @property
    def eeprom(self) -> bytes:
        """The stored EEPROM image."""
        return self._eeprom

    @property
    def connected(self) -> bool:
        """False after an ``unplug`` fault, until :meth:`reconnect`."""
        return self._link.connected

    @property
    def faults_fired(self) -> dict[str, int]:
        """Firings per fault kind so far."""
        return dict(self._injector.fired)

    def reconnect(self) -> None:
        """Plug the panel back in: pending replies are gone, the EEPROM is kept."""
        self._outgoing.clear()
        self._late.clear()
        self._stall_remaining = 0
        self._link.connect()

    def send_feature_report(self, data: bytes) -> int:
        """Receive a feature report (hidapi form: report id first).

        Returns
        -------
        int
            Bytes accepted (``len(data)``).

        Raises
        ------
        lfd.errors.DeviceDisconnectedError
            If the panel is (or gets, by an ``unplug`` fault) disconnected.
        """
        data = bytes(data)
        if self._link.allow(len(data)) < len(data):
            self._outgoing.clear()
            self._link.check()
        try:
            page = decode_read_page_request(data)
        except ProtocolError:
            self.ignored_requests += 1
            return len(data)
        self.requests_received += 1
        late, self._late = self._late, []
        for reply in (*late, self._reply_for(page)):
            if reply is None:
                continue
            if self.chunked:
                self._outgoing.extend((reply[:USB_PACKET_SIZE], reply[USB_PACKET_SIZE:]))
            else:
                self._outgoing.append(reply)
        return len(data)

    def read(self, size: int, timeout: float | None = None) -> bytes:
        """Return the next pending report (or the next chunk of one), ``b""`` when none.

        Parameters
        ----------
        size
            Most bytes wanted; a longer report is cut, the rest lost, as hidapi does.
        timeout
            Accepted for signature compatibility; the emulator never waits.

        Raises
        ------
        lfd.errors.DeviceDisconnectedError
            If the panel is (or gets, by an ``unplug`` fault) disconnected.
        """
        self._link.check()
        if not self._outgoing:
            return b""
        chunk = self._outgoing[0][: max(0, size)]
        if self._link.allow(len(chunk)) < len(chunk):
            self._outgoing.clear()
            self._link.check()
        self._outgoing.popleft()
        return chunk

    def _reply_for(self, page: int) -> bytes | None:
        injector = self._injector
        if self._stall_remaining > 0:
            self._stall_remaining -= 1
            return None
        stall = injector.fires(FaultKind.STALL, page=page)
        if stall is not None:
            self._stall_remaining = stall.rule.requests - 1
            return None
        if injector.fires(FaultKind.DROP_REPLY, page=page) is not None:
            return None
        reply_page = page
        if injector.fires(FaultKind.WRONG_PAGE_ECHO, page=page) is not None:
            reply_page = page + 1 if page < MAX_PAGE else page - 1
        reply = bytearray(encode_page_reply(self.buttons, reply_page, self._eeprom))
        if reply_page == 0:
            header = injector.fires(FaultKind.LENGTH_HEADER, page=page)
            if header is not None:
                reply[REPLY_HEADER_SIZE:_FIRST_JSON_BYTE] = _LENGTH_HEADER.pack(
                    self._bad_length(header.rule.header)
                )
            if injector.fires(FaultKind.INVALID_JSON, page=page) is not None:
                reply[_FIRST_JSON_BYTE] = ord("}")
        corrupt = injector.fires(FaultKind.CORRUPT_BYTE, page=page)
        if corrupt is not None:
            position = corrupt.rule.position
            if position is None:
                position = corrupt.rng.randrange(REPLY_SIZE)
            reply[position % REPLY_SIZE] ^= corrupt.rule.xor_mask
            self.corruptions.append((reply_page, position % REPLY_SIZE, corrupt.rule.xor_mask))
        if injector.fires(FaultKind.LATE_REPLY, page=page) is not None:
            self._late.append(bytes(reply))
            return None
        return bytes(reply)

    def _bad_length(self, variant: str) -> int:
        true_length = int(_LENGTH_HEADER.unpack_from(self._eeprom.ljust(4, b"\xff"))[0])
        return {
            "erased": 0xFFFFFFFF,
            "zero": 0,
            "oversize": MAX_JSON_LENGTH + 1,
            "truncated": max(1, true_length // 2),
            "overlong": true_length + 64,
        }[variant]
