"""Looking Glass Gen1 calibration over USB HID: a pure codec for the EEPROM page protocol.

Gen1 displays (8.9", 15.6", 8K) keep their ``visual.json`` in an EEPROM behind a Microchip HID
controller (VID 0x04D8, PID 0xEF7E, product "HoloPlay"). The host sends a feature report asking
for one 64-byte page and the device answers with an input report carrying that page. The full
wire description is ``specs/looking_glass_gen1_hid.md``.

Nothing here does I/O: functions take bytes and give typed values, and back.

Public API
----------
Host side:
    :func:`encode_read_page_request`, :class:`ReplyAssembler`, :func:`decode_page_reply`,
    :func:`decode_length_header`, :func:`pages_needed`, :func:`decode_calibration_json`,
    :class:`CalibrationReader` (which page to ask for next, retries, when done).
Device side (emulators, tests):
    :func:`decode_read_page_request`, :func:`encode_calibration_json`,
    :func:`encode_eeprom_image`, :func:`encode_page_reply`.
Values:
    :class:`PageReply`, :class:`Gen1Button`, :class:`ReadStep`.

References
----------
- ``lonetech/LookingGlass:lgeeprom.py`` (request packing, erased-EEPROM check, button byte).
- ``surf-visualization/looking-glass:get_calibration_from_eeprom.py`` (68-byte hidapi request,
  echo check ``res[:4] == buffer[:4]``, big-endian length in page 0).
- ``ianrrees/pluton:src/lib.rs`` (68-byte request, replies split into 64-byte reads).
- ``newhouseb/linuxholoplayjs:main.go`` (re-request until the right page comes back).
"""

from __future__ import annotations

import enum
import json
import math
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from firmware_protocols.errors import (
    EchoError,
    FrameError,
    LengthHeaderError,
    PageEchoError,
    PayloadError,
    ProtocolError,
    RetriesExhaustedError,
)

__all__ = [
    "COMMAND_READ",
    "ERASED_LENGTH",
    "LENGTH_HEADER_SIZE",
    "MAX_JSON_LENGTH",
    "MAX_PAGE",
    "PAGE_SIZE",
    "PRODUCT_ID",
    "PRODUCT_STRING",
    "REPLY_HEADER_SIZE",
    "REPLY_SIZE",
    "REPORT_ID",
    "REQUEST_SIZE",
    "USB_PACKET_SIZE",
    "VENDOR_ID",
    "CalibrationReader",
    "Gen1Button",
    "PageReply",
    "ReadStep",
    "ReplyAssembler",
    "decode_calibration_json",
    "decode_length_header",
    "decode_page_reply",
    "decode_read_page_request",
    "encode_calibration_json",
    "encode_eeprom_image",
    "encode_page_reply",
    "encode_read_page_request",
    "pages_needed",
]

VENDOR_ID = 0x04D8
"""USB vendor id (Microchip)."""
PRODUCT_ID = 0xEF7E
"""USB product id of the Gen1 HoloPlay controller."""
PRODUCT_STRING = "HoloPlay"
"""HID product string; the HID serial ("C") is not unique, the JSON ``serial`` is."""

REPORT_ID = 0x00
"""Feature report id of the request; hidapi wants it as the first byte."""
COMMAND_READ = 0x00
"""EEPROM command "read page", echoed in byte 1 of the reply."""
PAGE_SIZE = 64
"""Bytes per EEPROM page."""
REPLY_HEADER_SIZE = 4
"""Reply header: buttons, command echo, page high byte, page low byte."""
REQUEST_SIZE = 1 + 3 + PAGE_SIZE
"""hidapi feature report: report id, command, page (2), 64 zero bytes = 68."""
REPLY_SIZE = REPLY_HEADER_SIZE + PAGE_SIZE
"""Input report: 4-byte header and one page = 68."""
USB_PACKET_SIZE = 64
"""Interrupt endpoint packet size; libusb-based hidapi hands a reply over as 64 + 4 bytes."""
MAX_PAGE = 0xFFFF
"""Largest page address the 16-bit field can carry."""

LENGTH_HEADER_SIZE = 4
"""Page 0 starts with a big-endian uint32: the JSON length in bytes."""
ERASED_LENGTH = 0xFFFFFFFF
"""Length header of an erased (never written) EEPROM."""
MAX_JSON_LENGTH = 64 * 1024
"""Largest JSON length accepted (bytes). Real files are under 1 KiB; the bound stops a corrupt
header from making a host read 2**32 bytes (about 67 million page requests)."""

_LENGTH_HEADER = struct.Struct(">I")
_PAGE_ADDRESS = struct.Struct(">H")
_ERASED_BYTE = 0xFF


class Gen1Button(enum.IntFlag):
    """The four buttons of a Gen1 unit, as bits of byte 0 of every reply.

    Notes
    -----
    The names come from old HoloPlay.js; the bit order (square = bit 0 ... circle = bit 3) is
    inferred from the order those names are listed in, not confirmed on hardware.
    """

    SQUARE = 0x01
    LEFT = 0x02
    RIGHT = 0x04
    CIRCLE = 0x08


@dataclass(frozen=True, slots=True)
class PageReply:
    """One decoded page reply.

    Attributes
    ----------
    buttons
        Button bitmask at the time of the reply (see :class:`Gen1Button`), 0..255.
    page
        EEPROM page address echoed by the device, 0..65535.
    data
        The 64 bytes of that page.
    """

    buttons: int
    page: int
    data: bytes


def _check_page(page: int) -> None:
    if not 0 <= page <= MAX_PAGE:
        raise ValueError(f"page {page} is outside 0..{MAX_PAGE}")


def encode_read_page_request(page: int) -> bytes:
    """Encode the hidapi feature report that asks for one EEPROM page.

    Parameters
    ----------
    page
        Page address, 0..65535.

    Returns
    -------
    bytes
        68 bytes: ``[0x00 report id, 0x00 read, page_hi, page_lo, 64 × 0x00]``.

    Raises
    ------
    ValueError
        If ``page`` is out of range.

    Examples
    --------
    >>> encode_read_page_request(0x0102)[:5].hex()
    '0000010200'
    """
    _check_page(page)
    return bytes((REPORT_ID, COMMAND_READ)) + _PAGE_ADDRESS.pack(page) + bytes(PAGE_SIZE)


def decode_read_page_request(data: bytes) -> int:
    """Decode a read request as the device receives it (hidapi form, report id first).

    Parameters
    ----------
    data
        The feature report bytes, report id first.

    Returns
    -------
    int
        The requested page address.

    Raises
    ------
    FrameError
        If ``data`` is not 68 bytes or the report id is not 0.
    EchoError
        If the command byte is not "read" (field ``"command"``).

    Notes
    -----
    The 64 trailing bytes are padding and are not checked: WebHID hosts fill them differently.
    """
    data = bytes(data)
    if len(data) != REQUEST_SIZE:
        raise FrameError(
            f"read request is {len(data)} bytes, expected {REQUEST_SIZE}", raw=data[:REQUEST_SIZE]
        )
    if data[0] != REPORT_ID:
        raise FrameError(f"feature report id {data[0]}, expected {REPORT_ID}", raw=data, offset=0)
    if data[1] != COMMAND_READ:
        raise EchoError("command", expected=COMMAND_READ, actual=data[1], raw=data, offset=1)
    return int(_PAGE_ADDRESS.unpack_from(data, 2)[0])


def encode_page_reply(buttons: int, page: int, eeprom: bytes) -> bytes:
    """Encode the input report a device sends for one page (device side).

    Parameters
    ----------
    buttons
        Button bitmask, 0..255.
    page
        Page address, 0..65535.
    eeprom
        The whole EEPROM image; bytes past its end read as erased (0xFF).

    Returns
    -------
    bytes
        68 bytes: ``[buttons, 0x00, page_hi, page_lo, 64 data bytes]``.

    Raises
    ------
    ValueError
        If ``buttons`` or ``page`` is out of range.
    """
    if not 0 <= buttons <= 0xFF:
        raise ValueError(f"buttons bitmask {buttons} is outside 0..255")
    _check_page(page)
    start = page * PAGE_SIZE
    data = bytes(eeprom[start : start + PAGE_SIZE])
    data += bytes([_ERASED_BYTE]) * (PAGE_SIZE - len(data))
    return bytes((buttons, COMMAND_READ)) + _PAGE_ADDRESS.pack(page) + data


def decode_page_reply(data: bytes, expected_page: int) -> PageReply:
    """Decode one 68-byte page reply and check that it answers the request.

    Parameters
    ----------
    data
        The complete reply (see :class:`ReplyAssembler` for split deliveries).
    expected_page
        The page that was requested.

    Returns
    -------
    PageReply

    Raises
    ------
    FrameError
        If ``data`` is not 68 bytes.
    EchoError
        If the command echo is not 0x00 (field ``"command"``).
    PageEchoError
        If the reply is for another page. Hosts discard it and ask again.
    """
    data = bytes(data)
    if len(data) != REPLY_SIZE:
        raise FrameError(
            f"page reply is {len(data)} bytes, expected {REPLY_SIZE}", raw=data[:REPLY_SIZE]
        )
    if data[1] != COMMAND_READ:
        raise EchoError("command", expected=COMMAND_READ, actual=data[1], raw=data, offset=1)
    page = int(_PAGE_ADDRESS.unpack_from(data, 2)[0])
    if page != expected_page:
        raise PageEchoError(expected=expected_page, actual=page, raw=data, offset=2)
    return PageReply(buttons=data[0], page=page, data=data[REPLY_HEADER_SIZE:])


class ReplyAssembler:
    """Joins the chunks of page replies that some hidapi backends hand over split.

    hidraw delivers each 68-byte reply in one read; libusb-based hidapi delivers it as a 64-byte
    read then a 4-byte read (the endpoint's packet size). This class is pure: feed it whatever
    each read returned and it gives back complete replies.

    Rules (a read never returns bytes of two reports, which holds for hidapi):

    - a chunk of 68 bytes or more is a reply on its own (longer ones are kept whole so that
      :func:`decode_page_reply` rejects them); a partial reply pending before it is discarded;
    - a shorter chunk continues the pending partial reply only if it fits in what is missing;
      otherwise the partial is an orphan (its tail was lost) and is discarded, and the chunk
      starts a new reply;
    - a reply starts with 68 bytes or with one full USB packet (64): a shorter chunk with
      nothing pending is an orphan tail (its head went to an earlier read) and is discarded;
    - an empty chunk (a read that timed out) changes nothing.

    Call :meth:`reset` before each new request so that an orphan from an earlier, timed-out
    request cannot be joined with the new reply.

    Attributes
    ----------
    discarded_bytes
        Bytes dropped as orphans since construction (diagnostics).
    """

    __slots__ = ("_pending", "discarded_bytes")

    def __init__(self) -> None:
        self._pending = bytearray()
        self.discarded_bytes = 0

    @property
    def pending(self) -> int:
        """Bytes of a partial reply waiting for their remainder."""
        return len(self._pending)

    def reset(self) -> None:
        """Drop any partial reply."""
        self.discarded_bytes += len(self._pending)
        self._pending.clear()

    def feed(self, chunk: bytes) -> list[bytes]:
        """Add one read's bytes; return the replies it completes (zero or one).

        Parameters
        ----------
        chunk
            What one read returned (may be empty).

        Returns
        -------
        list of bytes
            Complete replies, each to be passed to :func:`decode_page_reply`.
        """
        chunk = bytes(chunk)
        if not chunk:
            return []
        missing = REPLY_SIZE - len(self._pending)
        if self._pending and len(chunk) > missing:
            self.reset()
        if not self._pending:
            if len(chunk) >= REPLY_SIZE:
                return [chunk]
            if len(chunk) < USB_PACKET_SIZE:
                self.discarded_bytes += len(chunk)
                return []
        self._pending += chunk
        if len(self._pending) == REPLY_SIZE:
            reply = bytes(self._pending)
            self._pending.clear()
            return [reply]
        return []


def decode_length_header(page0: bytes, *, max_length: int = MAX_JSON_LENGTH) -> int:
    """Read and bound the JSON length at the start of page 0.

    Parameters
    ----------
    page0
        At least the first 4 bytes of page 0 (the data part of its reply).
    max_length
        Largest length accepted, bytes (default :data:`MAX_JSON_LENGTH`, 64 KiB).

    Returns
    -------
    int
        The JSON length L in bytes, ``1 <= L <= max_length``.

    Raises
    ------
    PayloadError
        If fewer than 4 bytes are given.
    LengthHeaderError
        If the header reads 0xFFFFFFFF (erased EEPROM), 0, or more than ``max_length``.
    """
    page0 = bytes(page0)
    if len(page0) < LENGTH_HEADER_SIZE:
        raise PayloadError(
            f"page 0 has {len(page0)} bytes, the length header needs {LENGTH_HEADER_SIZE}",
            field="length",
            raw=page0,
        )
    raw = page0[:LENGTH_HEADER_SIZE]
    length = int(_LENGTH_HEADER.unpack(raw)[0])
    if length == ERASED_LENGTH:
        raise LengthHeaderError(
            "EEPROM length header reads 0xffffffff: the EEPROM is erased (no calibration stored)",
            length=length,
            maximum=max_length,
            raw=raw,
        )
    if length == 0:
        raise LengthHeaderError(
            "EEPROM length header is 0: no calibration stored",
            length=length,
            maximum=max_length,
            raw=raw,
        )
    if length > max_length:
        raise LengthHeaderError(
            f"EEPROM length header says {length} bytes, over the {max_length}-byte bound "
            "(corrupt header)",
            length=length,
            maximum=max_length,
            raw=raw,
        )
    return length


def pages_needed(json_length: int) -> int:
    """Pages that hold the length header and a JSON of ``json_length`` bytes.

    Parameters
    ----------
    json_length
        JSON length in bytes, >= 0.

    Returns
    -------
    int
        ``ceil((json_length + 4) / 64)``.

    Raises
    ------
    ValueError
        If ``json_length`` is negative.

    Examples
    --------
    >>> pages_needed(60), pages_needed(61)
    (1, 2)
    """
    if json_length < 0:
        raise ValueError(f"JSON length {json_length} is negative")
    return math.ceil((json_length + LENGTH_HEADER_SIZE) / PAGE_SIZE)


def _reject_constant(name: str) -> Any:
    # NaN and Infinity are not JSON; a calibration holding them is corrupt.
    raise ValueError(f"non-standard JSON constant {name}")


def _object_without_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    result: dict[str, Any] = {}
    for key, value in pairs:
        if key in result:
            # Two values for one key means the text was damaged or hand-merged: refuse to guess.
            raise ValueError(f"duplicate key {key!r}")
        result[key] = value
    return result


def decode_calibration_json(
    pages: Sequence[bytes], *, max_length: int = MAX_JSON_LENGTH
) -> dict[str, Any]:
    """Decode the calibration JSON object from the EEPROM pages read so far.

    Parameters
    ----------
    pages
        Pages 0, 1, ... in order, 64 bytes each; at least :func:`pages_needed` of the length in
        page 0. Pages past those are ignored.
    max_length
        Bound on the length header (see :func:`decode_length_header`).

    Returns
    -------
    dict
        The ``visual.json`` object, exactly as stored.

    Raises
    ------
    PayloadError
        If no pages are given, a page is not 64 bytes, too few pages are given, the text is not
        UTF-8 or not strict JSON (NaN, duplicate keys and nesting too deep are refused), or the
        JSON is not an object.
    LengthHeaderError
        If the length header is erased, zero or over ``max_length``.
    """
    if not pages:
        raise PayloadError("no EEPROM pages given", field="pages")
    for index, page in enumerate(pages):
        if len(page) != PAGE_SIZE:
            raise PayloadError(
                f"page {index} is {len(page)} bytes, expected {PAGE_SIZE}",
                field="pages",
                raw=bytes(page[:PAGE_SIZE]),
            )
    length = decode_length_header(pages[0], max_length=max_length)
    needed = pages_needed(length)
    if len(pages) < needed:
        raise PayloadError(
            f"JSON of {length} bytes spans {needed} pages, only {len(pages)} given", field="pages"
        )
    image = b"".join(bytes(page) for page in pages[:needed])
    text_bytes = image[LENGTH_HEADER_SIZE : LENGTH_HEADER_SIZE + length]
    try:
        text = text_bytes.decode("utf-8")
    except UnicodeDecodeError as error:
        raise PayloadError(
            f"calibration JSON is not UTF-8 at byte {error.start}",
            field="json",
            raw=text_bytes,
            offset=LENGTH_HEADER_SIZE + error.start,
        ) from error
    try:
        value = json.loads(
            text, parse_constant=_reject_constant, object_pairs_hook=_object_without_duplicates
        )
    except json.JSONDecodeError as error:
        raise PayloadError(
            f"calibration JSON does not parse: {error.msg} at character {error.pos}",
            field="json",
            raw=text_bytes,
        ) from error
    except (ValueError, RecursionError) as error:
        raise PayloadError(
            f"calibration JSON is not strict JSON: {error}", field="json", raw=text_bytes
        ) from error
    if not isinstance(value, dict):
        raise PayloadError(
            f"calibration JSON is a {type(value).__name__}, expected an object",
            field="json",
            raw=text_bytes,
        )
    return value


def encode_calibration_json(calibration: Mapping[str, Any]) -> bytes:
    """Serialise a calibration object compactly, as a device would store it.

    Parameters
    ----------
    calibration
        The ``visual.json`` object.

    Returns
    -------
    bytes
        Compact UTF-8 JSON. Floats keep every bit (``repr`` round-trips).

    Raises
    ------
    ValueError
        If the object holds NaN or infinity, or is longer than :data:`MAX_JSON_LENGTH`.
    TypeError
        If it holds a value JSON cannot represent.
    """
    text = json.dumps(dict(calibration), separators=(",", ":"), ensure_ascii=False, allow_nan=False)
    encoded = text.encode("utf-8")
    if len(encoded) > MAX_JSON_LENGTH:
        raise ValueError(f"calibration JSON is {len(encoded)} bytes, over {MAX_JSON_LENGTH}")
    return encoded


def encode_eeprom_image(json_bytes: bytes) -> bytes:
    """Lay out an EEPROM image: length header, JSON, erased padding to a whole page.

    Parameters
    ----------
    json_bytes
        The UTF-8 JSON text, 1..:data:`MAX_JSON_LENGTH` bytes.

    Returns
    -------
    bytes
        ``pages_needed(len(json_bytes)) * 64`` bytes; the padding is 0xFF (erased cells).

    Raises
    ------
    ValueError
        If ``json_bytes`` is empty or over :data:`MAX_JSON_LENGTH`.
    """
    json_bytes = bytes(json_bytes)
    if not 1 <= len(json_bytes) <= MAX_JSON_LENGTH:
        raise ValueError(f"JSON length {len(json_bytes)} is outside 1..{MAX_JSON_LENGTH}")
    image = _LENGTH_HEADER.pack(len(json_bytes)) + json_bytes
    padding = pages_needed(len(json_bytes)) * PAGE_SIZE - len(image)
    return image + bytes([_ERASED_BYTE]) * padding


class ReadStep(enum.Enum):
    """What :meth:`CalibrationReader.accept` made of a reply."""

    PAGE_DONE = "page done"
    """One copy of the page has now been read ``confirm_reads`` times; the reader moved on."""
    CONFIRMING = "confirming"
    """No copy of the page has been read ``confirm_reads`` times yet; it is asked for again."""
    DISCARDED = "discarded"
    """The reply was malformed or for another page; the same page is asked for again."""


class CalibrationReader:
    """Host read plan for a Gen1 calibration: which page to ask for next, and when done.

    Pure state machine, no I/O. A host loop drives it::

        reader = CalibrationReader()
        while not reader.done:
            # before EACH request drain stale input reports: read(68, timeout=0) until b""
            transport.send_feature_report(reader.request())
            assembler.reset()
            reply = ...read chunks through a ReplyAssembler until one reply or a timeout...
            if reply is None:
                reader.timed_out()
            else:
                reader.accept(reply)
        calibration = reader.calibration()

    Parameters
    ----------
    confirm_reads
        Identical copies required before a page is trusted, >= 1 (the copies need not be
        consecutive: a good read, a damaged one and a good one confirm the page). The Gen1
        protocol has no checksum, so a byte flipped on the way would otherwise end up in the
        calibration; with 2 (default) a transient flip shows as a differing copy and the page
        is read again. The same flip twice, or a permanently damaged EEPROM cell, cannot be
        detected this way.
    retries_per_page
        Extra attempts per page beyond the ``confirm_reads`` needed, >= 0 (default 4).
        Every request uses one attempt, whatever its answer (timeout, malformed reply, reply
        for another page, new copy). A page therefore costs at most ``confirm_reads + retries_per_page``
        requests, and the whole read at most that times :func:`pages_needed` of
        ``max_length`` (1025 pages for 64 KiB): the loop always ends.
    max_length
        Bound on the JSON length header, bytes.

    Raises
    ------
    ValueError
        If ``confirm_reads < 1`` or ``retries_per_page < 0``.
    """

    __slots__ = (
        "_attempts",
        "_copies",
        "_last_error",
        "_max_length",
        "_page",
        "_pages",
        "_pages_total",
        "_timeouts",
        "buttons",
        "confirm_reads",
        "requests_sent",
        "retries_per_page",
    )

    def __init__(
        self,
        *,
        confirm_reads: int = 2,
        retries_per_page: int = 4,
        max_length: int = MAX_JSON_LENGTH,
    ) -> None:
        if confirm_reads < 1:
            raise ValueError(f"confirm_reads must be >= 1, got {confirm_reads}")
        if retries_per_page < 0:
            raise ValueError(f"retries_per_page must be >= 0, got {retries_per_page}")
        self.confirm_reads = confirm_reads
        self.retries_per_page = retries_per_page
        self._max_length = max_length
        self._pages: list[bytes] = []
        self._pages_total: int | None = None
        self._page = 0
        # Distinct copies of the current page and how often each was read.
        self._copies: dict[bytes, int] = {}
        self._attempts = 0
        self._timeouts = 0
        self._last_error: ProtocolError | None = None
        self.buttons = 0
        """Button bitmask of the last accepted reply."""
        self.requests_sent = 0
        """Requests handed out by :meth:`request` (diagnostics)."""

    @property
    def done(self) -> bool:
        """True once every page the length header calls for has been confirmed."""
        return self._pages_total is not None and len(self._pages) >= self._pages_total

    @property
    def next_page(self) -> int | None:
        """The page to request now, or None when done."""
        return None if self.done else self._page

    @property
    def pages_total(self) -> int | None:
        """Pages the calibration spans, known once page 0 is confirmed."""
        return self._pages_total

    def request(self) -> bytes:
        """The feature report for :attr:`next_page`; counts as one attempt for that page.

        Raises
        ------
        RuntimeError
            If the read is already done.
        """
        if self.done:
            raise RuntimeError("calibration read is done; nothing more to request")
        self.requests_sent += 1
        return encode_read_page_request(self._page)

    def _use_attempt(self, problem: ProtocolError | None) -> None:
        self._attempts += 1
        if problem is not None:
            self._last_error = problem
        budget = self.confirm_reads + self.retries_per_page
        if self._attempts >= budget:
            if self._timeouts == self._attempts:
                reason = "the device never replied"
            elif self._last_error is not None:
                reason = f"last problem: {self._last_error}"
            else:
                reason = "its copies kept differing"
            error = RetriesExhaustedError(
                f"page {self._page} not read consistently in {self._attempts} attempts "
                f"({self._timeouts} without reply; {reason})",
                page=self._page,
                attempts=self._attempts,
                timeouts=self._timeouts,
                raw=self._last_error.raw if self._last_error is not None else b"",
            )
            raise error from self._last_error

    def timed_out(self) -> None:
        """Record that the last request got no reply.

        Raises
        ------
        RetriesExhaustedError
            If the page's attempt budget is spent.
        """
        self._timeouts += 1
        self._use_attempt(None)

    def accept(self, reply: bytes) -> ReadStep:
        """Take one complete reply to the last request.

        Parameters
        ----------
        reply
            68 bytes, as a :class:`ReplyAssembler` gave them.

        Returns
        -------
        ReadStep
            What happened; the caller only needs :attr:`done` and :attr:`next_page`.

        Raises
        ------
        RetriesExhaustedError
            If the page's attempt budget is spent.
        LengthHeaderError
            When page 0 is confirmed and its length header is erased, zero or over the bound:
            the stored data is bad, asking again would not help.
        """
        try:
            decoded = decode_page_reply(reply, self._page)
        except (FrameError, EchoError) as error:
            self._use_attempt(error)
            return ReadStep.DISCARDED
        self.buttons = decoded.buttons
        copies = self._copies.get(decoded.data, 0) + 1
        self._copies[decoded.data] = copies
        if copies < self.confirm_reads:
            self._use_attempt(None)
            return ReadStep.CONFIRMING
        self._finish_page(decoded.data)
        return ReadStep.PAGE_DONE

    def _finish_page(self, data: bytes) -> None:
        if self._page == 0:
            length = decode_length_header(data, max_length=self._max_length)
            self._pages_total = pages_needed(length)
        self._pages.append(data)
        self._page += 1
        self._copies.clear()
        self._attempts = 0
        self._timeouts = 0
        self._last_error = None

    def calibration(self) -> dict[str, Any]:
        """Decode the confirmed pages.

        Returns
        -------
        dict
            The calibration object.

        Raises
        ------
        RuntimeError
            If the read is not done.
        PayloadError
            If the stored text is not UTF-8 JSON holding an object.
        """
        if not self.done:
            raise RuntimeError("calibration read is not done")
        return decode_calibration_json(self._pages, max_length=self._max_length)
