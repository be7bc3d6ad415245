"""Reading a Looking Glass Gen1 unit's calibration over HID (hidapi, libusb or virtual).

The byte protocol and the read plan are in :mod:`firmware_protocols.looking_glass_hid`
(spec: ``firmware_protocols/specs/looking_glass_gen1_hid.md``); this module drives them
over a transport with timeouts.
"""

from __future__ import annotations

from typing import Any

from firmware_protocols.looking_glass_hid import (
    COMMAND_READ,
    REPLY_SIZE,
    CalibrationReader,
    ReplyAssembler,
)
from lfd.device.errors import translate_protocol_errors
from lfd.errors import TransportError
from lfd.transport.base import SupportsFeatureReports, Timeout, Transport

__all__ = ["read_gen1_calibration"]

#: Stale input reports drained before each request, at most (a bound, so a device that
#: streams reports cannot keep the host draining forever).
MAX_STALE_REPORTS = 64


def read_gen1_calibration(
    transport: Transport,
    *,
    reply_timeout: float = 0.25,
    confirm_reads: int = 2,
    retries_per_page: int = 4,
) -> dict[str, Any]:
    """Read the calibration JSON object from a Gen1 unit's EEPROM.

    Parameters
    ----------
    transport
        An open transport with HID feature reports (``hid://``, ``usb://`` or an emulated
        panel on ``virtual://``).
    reply_timeout
        Seconds to wait for one reply, s.
    confirm_reads, retries_per_page
        See :class:`firmware_protocols.looking_glass_hid.CalibrationReader`: every page is
        read until ``confirm_reads`` copies agree (the protocol has no checksum), with a
        bounded number of attempts, so the read always ends.

    Returns
    -------
    dict
        The decoded ``visual.json`` object (raw Looking Glass form).

    Raises
    ------
    LfdTimeoutError
        The unit never answered a page.
    ProtocolError
        Replies kept failing (wrong echo, corrupt bytes), or the stored length or JSON is bad.
    DeviceDisconnectedError
        The unit went away during the read.
    TransportError
        The transport has no feature reports.
    """
    if not isinstance(transport, SupportsFeatureReports):
        raise TransportError(
            f"{transport.address} does not carry HID feature reports (needed for a Gen1 read)",
            address=transport.address,
        )
    reader = CalibrationReader(confirm_reads=confirm_reads, retries_per_page=retries_per_page)
    assembler = ReplyAssembler()
    with translate_protocol_errors(transport.address, reply_timeout=reply_timeout):
        while not reader.done:
            # Before EVERY request: a reply that missed its wait arrives later, and read
            # then would answer the next request, keeping the host one request behind.
            # One that answers the page wanted now is a read of it all the same; input
            # waiting before the first request is older than this read and is dropped.
            _drain_stale_reports(transport, reader if reader.requests_sent else None)
            if reader.done:
                break
            transport.send_feature_report(reader.request())
            assembler.reset()
            reply = _await_reply(transport, assembler, reply_timeout)
            if reply is None:
                reader.timed_out()
            else:
                reader.accept(reply)
        return reader.calibration()


def _drain_stale_reports(transport: Transport, reader: CalibrationReader | None = None) -> int:
    """Read every input report already waiting (a poll, no wait); returns how many.

    Replies to the page ``reader`` wants now are given to it (a late reply to an earlier
    request for that page is a read of it like any other); everything else is dropped.
    """
    assembler = ReplyAssembler()
    for count in range(MAX_STALE_REPORTS):
        chunk = transport.read(REPLY_SIZE, 0)
        if not chunk:
            return count
        if reader is None:
            continue
        for reply in assembler.feed(chunk):
            if not reader.done and _answers_page(reply, reader.next_page):
                reader.accept(reply)
    return MAX_STALE_REPORTS


def _answers_page(reply: bytes, page: int | None) -> bool:
    # Reply header: buttons, command echo (0 = read), page (big-endian) [spec section 2].
    return (
        page is not None
        and len(reply) == REPLY_SIZE
        and reply[1] == COMMAND_READ
        and int.from_bytes(reply[2:4], "big") == page
    )


def _await_reply(
    transport: Transport, assembler: ReplyAssembler, reply_timeout: float
) -> bytes | None:
    deadline = Timeout(reply_timeout)
    while not deadline.expired():
        chunk = transport.read(REPLY_SIZE, deadline.time_left())
        if not chunk:
            return None
        replies = assembler.feed(chunk)
        if replies:
            return replies[-1]
    return None
