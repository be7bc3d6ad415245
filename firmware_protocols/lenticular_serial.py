"""Lenticular serial protocol (LSP) v1: a pure codec for panels with a microcontroller.

For lenticular panels that have no Looking Glass firmware, only a small microcontroller on a
serial line (USB CDC or UART), this protocol lets a host identify the panel, read its lens and
panel parameters, and replace them safely: writes go to an inactive flash bank and the device
switches banks only when the host proves, by CRC, that its read-back matched. The full wire
description is ``specs/lenticular_serial.md``.

Nothing here does I/O: functions take bytes and give typed values, and back.

Framing: ``0x00 | COBS(body) | 0x00`` with
``body = magic 0xA5 | version | command | sequence | length (u16 LE) | payload | CRC-16 (LE)``.
Every multi-byte integer and float is little-endian.

Public API
----------
Framing:
    :func:`crc16_ccitt_false`, :func:`crc32`, :func:`cobs_encode`, :func:`cobs_decode`,
    :class:`Frame`, :func:`encode_frame`, :func:`decode_frame_body`, :class:`FrameDecoder`.
Values:
    :class:`Command`, :class:`Status`, :data:`STATUS_DESCRIPTIONS`, :class:`BankSelector`,
    :class:`LensParameters`, :class:`SubpixelCell`, :class:`DeviceIdentity`,
    :class:`DeviceState`, :class:`ParametersReadback`, :class:`WriteResult`,
    :class:`CommitResult`.
Host side (requests out, replies in):
    :func:`encode_identify_request`, :func:`encode_read_parameters_request`,
    :func:`encode_write_parameters_request`, :func:`encode_commit_request`,
    :func:`encode_status_request`; :func:`decode_identify_reply`,
    :func:`decode_read_parameters_reply`, :func:`decode_write_parameters_reply`,
    :func:`decode_commit_reply`, :func:`decode_status_reply`.
Device side (requests in, replies out):
    :func:`decode_request` (→ :class:`IdentifyRequest`, :class:`ReadParametersRequest`,
    :class:`WriteParametersRequest`, :class:`CommitRequest`, :class:`StatusRequest`),
    :func:`status_for_error`, :func:`encode_identify_reply`,
    :func:`encode_read_parameters_reply`, :func:`encode_write_parameters_reply`,
    :func:`encode_commit_reply`, :func:`encode_status_reply`, :func:`encode_error_reply`.
Payloads:
    :func:`encode_parameters`, :func:`decode_parameters`, :func:`status_error`.

References
----------
- S. Cheshire, M. Baker, "Consistent Overhead Byte Stuffing", IEEE/ACM Trans. Networking, 1999.
- CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, check 0x29B1) and CRC-32 (ISO-HDLC, check
  0xCBF43926), "Catalogue of parametrised CRC algorithms" (reveng.sourceforge.io).
- Field meanings follow the Looking Glass ``visual.json`` schema (looking-glass-notes §1.2).
"""

from __future__ import annotations

import enum
import math
import struct
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Final

from firmware_protocols.errors import (
    ChecksumError,
    DeviceStatusError,
    EchoError,
    FrameError,
    FrameLengthError,
    PayloadError,
    ProtocolError,
    UnknownCommandError,
    UnsupportedVersionError,
)

__all__ = [
    "DELIMITER",
    "FRAME_OVERHEAD",
    "MAGIC",
    "MAX_BODY",
    "MAX_CELLS",
    "MAX_ENCODED_BODY",
    "MAX_PAYLOAD",
    "MAX_STRING_BYTES",
    "PARAMETERS_FIXED_SIZE",
    "PROTOCOL_VERSION",
    "REPLY_FLAG",
    "STATUS_DESCRIPTIONS",
    "TRANSIENT_STATUSES",
    "BankSelector",
    "Command",
    "CommitRequest",
    "CommitResult",
    "DeviceIdentity",
    "DeviceState",
    "Frame",
    "FrameDecoder",
    "IdentifyRequest",
    "LensParameters",
    "ParametersReadback",
    "ReadParametersRequest",
    "Request",
    "Status",
    "StatusRequest",
    "SubpixelCell",
    "WriteParametersRequest",
    "WriteResult",
    "cobs_decode",
    "cobs_encode",
    "crc16_ccitt_false",
    "crc32",
    "decode_commit_reply",
    "decode_frame_body",
    "decode_identify_reply",
    "decode_parameters",
    "decode_read_parameters_reply",
    "decode_request",
    "decode_status_reply",
    "decode_write_parameters_reply",
    "encode_commit_reply",
    "encode_commit_request",
    "encode_error_reply",
    "encode_frame",
    "encode_identify_reply",
    "encode_identify_request",
    "encode_parameters",
    "encode_read_parameters_reply",
    "encode_read_parameters_request",
    "encode_status_reply",
    "encode_status_request",
    "encode_write_parameters_reply",
    "encode_write_parameters_request",
    "status_error",
    "status_for_error",
]

PROTOCOL_VERSION: Final = 1
"""The protocol version this codec speaks (frame byte 1)."""
MAGIC: Final = 0xA5
"""Start byte of every frame body: tells a frame from other bytes on the line (debug text)."""
DELIMITER: Final = 0x00
"""Frame delimiter; COBS guarantees it never occurs inside an encoded frame."""
REPLY_FLAG: Final = 0x80
"""Set in the command byte of every reply."""
MAX_PAYLOAD: Final = 1024
"""Largest payload, bytes. The largest real payload (parameters with 10 cells) is 550."""
_HEADER = struct.Struct("<BBBBH")
FRAME_OVERHEAD: Final = _HEADER.size + 2
"""Header (6) plus CRC (2): a body is ``FRAME_OVERHEAD + len(payload)`` bytes."""
MAX_BODY: Final = FRAME_OVERHEAD + MAX_PAYLOAD
"""Largest frame body (header, payload, CRC) before stuffing."""
MAX_ENCODED_BODY: Final = MAX_BODY + MAX_BODY // 254 + 1
"""Largest COBS-encoded body; a receiver drops anything longer without a delimiter."""
MAX_STRING_BYTES: Final = 64
"""Bound on each IDENTIFY string (UTF-8 bytes)."""
MAX_CELLS: Final = 10
"""Most subpixel cells a parameter block holds (LKG-Toolkit ``MaxSubpixelPatterns``)."""
MAX_CELL_PATTERN_MODE: Final = 4

_CRC_STRUCT = struct.Struct("<H")
_U32 = struct.Struct("<I")
_PARAMETERS_FIXED = struct.Struct("<7d2I4B")
PARAMETERS_FIXED_SIZE: Final = _PARAMETERS_FIXED.size
"""Bytes of a parameter block before its subpixel cells (68)."""
_CELL = struct.Struct("<6d")
_IDENTIFY_FIXED = struct.Struct("<BHBBB")
_STATUS_FIXED = struct.Struct("<BBIB")
_COMMIT_FIXED = struct.Struct("<BI")
_WRITE_FIXED = struct.Struct("<BI")

_FLAG_INV_VIEW = 0x01
_FLAG_FLIP_X = 0x02
_FLAG_FLIP_Y = 0x04
_FLAG_FLIP_SUBPIXELS = 0x08
_FLAGS_DEFINED = _FLAG_INV_VIEW | _FLAG_FLIP_X | _FLAG_FLIP_Y | _FLAG_FLIP_SUBPIXELS

_STATE_ACTIVE_VALID = 0x01
_STATE_INACTIVE_VALID = 0x02
_STATE_STAGED = 0x04
_STATE_DEFINED = _STATE_ACTIVE_VALID | _STATE_INACTIVE_VALID | _STATE_STAGED


# --------------------------------------------------------------------------------------------
# Checksums and byte stuffing


def _crc16_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


_CRC16_TABLE: Final = _crc16_table()


def crc16_ccitt_false(data: bytes) -> int:
    """CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, no final XOR.

    Examples
    --------
    >>> hex(crc16_ccitt_false(b"123456789"))
    '0x29b1'
    """
    crc = 0xFFFF
    for byte in data:
        crc = ((crc << 8) & 0xFFFF) ^ _CRC16_TABLE[((crc >> 8) ^ byte) & 0xFF]
    return crc


def crc32(data: bytes) -> int:
    """CRC-32 (ISO-HDLC, as zlib): the digest that proves a parameter bank's contents.

    Examples
    --------
    >>> hex(crc32(b"123456789"))
    '0xcbf43926'
    """
    return zlib.crc32(data) & 0xFFFFFFFF


def cobs_encode(data: bytes) -> bytes:
    """Consistent Overhead Byte Stuffing: the result holds no 0x00 byte.

    Parameters
    ----------
    data
        Any bytes.

    Returns
    -------
    bytes
        ``len(data) + len(data) // 254 + 1`` bytes at most.
    """
    out = bytearray()
    block = bytearray()
    closed_full_block = False
    for byte in bytes(data):
        closed_full_block = False
        if byte == 0:
            out.append(len(block) + 1)
            out += block
            block.clear()
        else:
            block.append(byte)
            if len(block) == 254:
                out.append(255)
                out += block
                block.clear()
                closed_full_block = True
    # A full block that ends the data needs no empty block after it (canonical COBS).
    if not closed_full_block:
        out.append(len(block) + 1)
        out += block
    return bytes(out)


def cobs_decode(data: bytes) -> bytes:
    """Undo :func:`cobs_encode`.

    Parameters
    ----------
    data
        One encoded frame, without delimiters.

    Returns
    -------
    bytes

    Raises
    ------
    FrameError
        If ``data`` is empty, holds a 0x00 byte, or a code byte points past its end.
    """
    data = bytes(data)
    if not data:
        raise FrameError("empty COBS block", raw=data)
    out = bytearray()
    index = 0
    while index < len(data):
        code = data[index]
        if code == 0:
            raise FrameError("0x00 inside a COBS block", raw=data, offset=index)
        end = index + code
        if end > len(data):
            raise FrameError("COBS code byte points past the end", raw=data, offset=index)
        block = data[index + 1 : end]
        if DELIMITER in block:
            raise FrameError("0x00 inside a COBS block", raw=data, offset=index + 1)
        out += block
        index = end
        if code != 0xFF and index < len(data):
            out.append(0)
    return bytes(out)


# --------------------------------------------------------------------------------------------
# Frames


class Command(enum.IntEnum):
    """Request command codes; a reply sets :data:`REPLY_FLAG` in the same byte."""

    IDENTIFY = 0x01
    READ_PARAMETERS = 0x02
    WRITE_PARAMETERS = 0x03
    COMMIT = 0x04
    STATUS = 0x05
    ERROR = 0x7F
    """Reply only: a negative reply to a frame whose command could not be trusted (bad CRC,
    bad length, bad start byte)."""


class Status(enum.IntEnum):
    """Status byte that starts every reply payload. See :data:`STATUS_DESCRIPTIONS`."""

    OK = 0x00
    BAD_CRC = 0x01
    BAD_LENGTH = 0x02
    UNKNOWN_COMMAND = 0x03
    BAD_VERSION = 0x04
    BAD_PAYLOAD = 0x05
    VERIFY_FAILED = 0x06
    NOT_STAGED = 0x07
    BANK_EMPTY = 0x08
    BUSY = 0x09
    FLASH_ERROR = 0x0A
    BAD_FRAME = 0x0B


STATUS_DESCRIPTIONS: Final[Mapping[Status, str]] = {
    Status.OK: "request carried out",
    Status.BAD_CRC: "the request frame's CRC did not match; resend it",
    Status.BAD_LENGTH: "the request frame's length field disagreed with its size or bound",
    Status.UNKNOWN_COMMAND: "the device does not implement this command",
    Status.BAD_VERSION: "the device speaks another protocol version (payload byte 1 says which)",
    Status.BAD_PAYLOAD: "the request payload has the wrong size or a field out of range",
    Status.VERIFY_FAILED: "the CRC given with COMMIT does not match the inactive bank",
    Status.NOT_STAGED: "COMMIT without a WRITE_PARAMETERS to the inactive bank since power-up",
    Status.BANK_EMPTY: "the selected bank holds no valid parameters",
    Status.BUSY: "the device is busy (writing flash); retry later",
    Status.FLASH_ERROR: "writing flash failed; the inactive bank is now empty, the active intact",
    Status.BAD_FRAME: "the request frame could not be unpacked (start byte, stuffing, size)",
}
"""One-line description of every status code."""

TRANSIENT_STATUSES: Final = frozenset(
    {Status.BAD_CRC, Status.BAD_LENGTH, Status.BAD_FRAME, Status.BUSY}
)
"""Statuses after which resending the same request may succeed."""


def status_error(code: int, *, raw: bytes = b"") -> DeviceStatusError:
    """The :class:`DeviceStatusError` for a status code, named from :data:`STATUS_DESCRIPTIONS`.

    Unknown codes (a newer firmware) get the name ``UNKNOWN_STATUS``.
    """
    try:
        status = Status(code)
    except ValueError:
        return DeviceStatusError(code, "UNKNOWN_STATUS", "status code not in the v1 table", raw=raw)
    return DeviceStatusError(code, status.name, STATUS_DESCRIPTIONS[status], raw=raw)


@dataclass(frozen=True, slots=True)
class Frame:
    """One frame, unpacked.

    Attributes
    ----------
    command
        Command byte, 0..255 (replies have :data:`REPLY_FLAG` set).
    sequence
        Sequence number, 0..255: chosen by the host, echoed by the reply.
    payload
        0..:data:`MAX_PAYLOAD` bytes.
    version
        Protocol version byte.
    """

    command: int
    sequence: int
    payload: bytes = b""
    version: int = PROTOCOL_VERSION

    @property
    def is_reply(self) -> bool:
        """True when :data:`REPLY_FLAG` is set in the command byte."""
        return bool(self.command & REPLY_FLAG)


def _check_byte(name: str, value: int) -> None:
    if not 0 <= value <= 0xFF:
        raise ValueError(f"{name} {value} is outside 0..255")


def encode_frame(frame: Frame) -> bytes:
    """Pack, checksum and stuff a frame for the wire.

    Returns
    -------
    bytes
        ``0x00 | COBS(body) | 0x00``. The leading delimiter makes the receiver drop any partial
        garbage it holds, so each frame is found even after line noise.

    Raises
    ------
    ValueError
        If a byte field is out of 0..255 or the payload is over :data:`MAX_PAYLOAD`.
    """
    for name in ("command", "sequence", "version"):
        _check_byte(name, getattr(frame, name))
    if len(frame.payload) > MAX_PAYLOAD:
        raise ValueError(f"payload of {len(frame.payload)} bytes is over {MAX_PAYLOAD}")
    body = _HEADER.pack(MAGIC, frame.version, frame.command, frame.sequence, len(frame.payload))
    body += bytes(frame.payload)
    body += _CRC_STRUCT.pack(crc16_ccitt_false(body))
    return bytes((DELIMITER,)) + cobs_encode(body) + bytes((DELIMITER,))


def decode_frame_body(body: bytes) -> Frame:
    """Check and unpack one frame body (after COBS decoding).

    The version byte is returned, not checked: a device answers a foreign version with
    ``BAD_VERSION`` (see :func:`decode_request`) and a host rejects it in the reply decoders.

    Raises
    ------
    FrameLengthError
        If the body is shorter than a header and CRC, longer than the bound, or its length field
        disagrees with its size.
    ChecksumError
        If the CRC does not match.
    FrameError
        If the start byte is not :data:`MAGIC`.
    """
    body = bytes(body)
    sequence = body[3] if len(body) > 3 else None
    if len(body) < FRAME_OVERHEAD:
        raise FrameLengthError(
            f"frame body of {len(body)} bytes is shorter than the {FRAME_OVERHEAD}-byte minimum",
            declared=None,
            actual=len(body),
            raw=body,
            sequence=sequence,
        )
    if len(body) > MAX_BODY:
        raise FrameLengthError(
            f"frame body of {len(body)} bytes is over the {MAX_BODY}-byte bound",
            declared=None,
            actual=len(body),
            raw=body[:MAX_BODY],
            sequence=sequence,
        )
    expected = crc16_ccitt_false(body[:-2])
    (actual,) = _CRC_STRUCT.unpack_from(body, len(body) - 2)
    if expected != actual:
        raise ChecksumError(
            expected=expected, actual=actual, raw=body, offset=len(body) - 2, sequence=sequence
        )
    magic, version, command, sequence, length = _HEADER.unpack_from(body)
    if magic != MAGIC:
        raise FrameError(
            f"frame starts with 0x{magic:02x}, expected 0x{MAGIC:02x}",
            raw=body,
            offset=0,
            sequence=sequence,
        )
    if length != len(body) - FRAME_OVERHEAD:
        raise FrameLengthError(
            f"length field says {length} payload bytes, the frame holds "
            f"{len(body) - FRAME_OVERHEAD}",
            declared=length,
            actual=len(body) - FRAME_OVERHEAD,
            raw=body,
            offset=4,
            sequence=sequence,
        )
    return Frame(
        command=command,
        sequence=sequence,
        payload=body[_HEADER.size : -2],
        version=version,
    )


class FrameDecoder:
    """Streaming receiver: feed any chunks, get frames and framing errors, in order.

    Bytes accumulate until a 0x00 delimiter; the block before it is COBS-decoded and checked.
    Consecutive delimiters (idle line) produce nothing. A block that grows past
    :data:`MAX_ENCODED_BODY` without a delimiter is reported once as a
    :class:`FrameLengthError` and skipped up to the next delimiter, so memory stays bounded and
    the decoder finds the next frame after any garbage. Work is linear in the bytes fed.

    The decoder never raises for received bytes: errors are returned as values so that one bad
    frame does not lose the frames after it in the same chunk.
    """

    __slots__ = ("_buffer", "_discarding")

    def __init__(self) -> None:
        self._buffer = bytearray()
        self._discarding = False

    @property
    def buffered(self) -> int:
        """Bytes held waiting for a delimiter."""
        return len(self._buffer)

    def reset(self) -> None:
        """Drop any partial frame (for instance after a reconnect)."""
        self._buffer.clear()
        self._discarding = False

    def feed(self, data: bytes) -> list[Frame | FrameError]:
        """Take received bytes; return the frames and framing errors they complete.

        Parameters
        ----------
        data
            Any bytes, any chunking.

        Returns
        -------
        list of Frame or FrameError
        """
        results: list[Frame | FrameError] = []
        view = bytes(data)
        start = 0
        while start < len(view):
            end = view.find(DELIMITER, start)
            piece = view[start:] if end < 0 else view[start:end]
            if not self._discarding:
                room = MAX_ENCODED_BODY - len(self._buffer)
                if len(piece) > room:
                    results.append(
                        FrameLengthError(
                            f"no frame delimiter within {MAX_ENCODED_BODY} bytes; "
                            "skipping to the next one",
                            declared=None,
                            actual=len(self._buffer) + len(piece),
                            raw=bytes(self._buffer[:16]),
                        )
                    )
                    self._buffer.clear()
                    self._discarding = True
                else:
                    self._buffer += piece
            if end < 0:
                break
            if self._discarding:
                self._discarding = False
            elif self._buffer:
                results.append(self._decode_block(bytes(self._buffer)))
                self._buffer.clear()
            start = end + 1
        return results

    @staticmethod
    def _decode_block(block: bytes) -> Frame | FrameError:
        try:
            return decode_frame_body(cobs_decode(block))
        except FrameError as error:
            return error


# --------------------------------------------------------------------------------------------
# Payload values


@dataclass(frozen=True, slots=True)
class SubpixelCell:
    """Centre offsets of the R, G and B subpixels in one Gen3-style cell, in pixels.

    Field order on the wire: ``r_x, r_y, g_x, g_y, b_x, b_y`` (float64 each), the order of the
    ``visual.json`` keys ``ROffsetX`` ... ``BOffsetY``.
    """

    r_x: float
    r_y: float
    g_x: float
    g_y: float
    b_x: float
    b_y: float


@dataclass(frozen=True, slots=True)
class LensParameters:
    """Lens and panel parameters, as stored in a bank (one ``visual.json`` without its serial).

    Attributes
    ----------
    pitch
        Raw lens pitch, lenticules per inch (> 0).
    slope
        Lens slant, pixel rows per pixel column along a lenticule (finite, non-zero).
    center
        Lenticule phase offset, fraction of a lens period (finite).
    dpi
        Panel density, pixels per inch (> 0).
    screen_width, screen_height
        Native panel resolution, pixels (1..2**32-1).
    view_cone
        Total horizontal view angle, degrees (0 < value < 180).
    inv_view
        Views are read in reverse order.
    flip_x, flip_y
        Image flips (``flipImageX``, ``flipImageY``).
    flip_subpixels
        BGR subpixel order (``flipSubp``).
    cell_pattern_mode
        Gen3 subpixel cell pattern, 0..4 (0 for panels without cells).
    fringe
        Fringe correction (finite; 0.0 on every unit seen).
    vertical_angle
        Vertical angle (finite; 0.0 on every unit seen).
    subpixel_cells
        0..10 cells.
    """

    pitch: float
    slope: float
    center: float
    dpi: float
    screen_width: int
    screen_height: int
    view_cone: float
    inv_view: bool = True
    flip_x: bool = False
    flip_y: bool = False
    flip_subpixels: bool = False
    cell_pattern_mode: int = 0
    fringe: float = 0.0
    vertical_angle: float = 0.0
    subpixel_cells: tuple[SubpixelCell, ...] = field(default=())

    def problems(self) -> list[str]:
        """What is out of range, one line per field (empty when valid)."""
        found = []
        floats = {
            "pitch": self.pitch,
            "slope": self.slope,
            "center": self.center,
            "dpi": self.dpi,
            "view_cone": self.view_cone,
            "fringe": self.fringe,
            "vertical_angle": self.vertical_angle,
        }
        for name, value in floats.items():
            if not isinstance(value, int | float) or not math.isfinite(value):
                found.append(f"{name} must be a finite number, got {value!r}")
        if not found:
            if self.pitch <= 0:
                found.append(f"pitch must be > 0, got {self.pitch}")
            if self.slope == 0:
                found.append("slope must be non-zero")
            if self.dpi <= 0:
                found.append(f"dpi must be > 0, got {self.dpi}")
            if not 0 < self.view_cone < 180:
                found.append(f"view_cone must be in (0, 180) degrees, got {self.view_cone}")
        for name in ("screen_width", "screen_height"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or not 0 < value <= 0xFFFFFFFF:
                found.append(f"{name} must be an integer in 1..{0xFFFFFFFF}, got {value!r}")
        if not isinstance(self.cell_pattern_mode, int) or not (
            0 <= self.cell_pattern_mode <= MAX_CELL_PATTERN_MODE
        ):
            found.append(
                f"cell_pattern_mode must be 0..{MAX_CELL_PATTERN_MODE}, "
                f"got {self.cell_pattern_mode!r}"
            )
        if len(self.subpixel_cells) > MAX_CELLS:
            found.append(f"at most {MAX_CELLS} subpixel cells, got {len(self.subpixel_cells)}")
        for index, cell in enumerate(self.subpixel_cells):
            values = (cell.r_x, cell.r_y, cell.g_x, cell.g_y, cell.b_x, cell.b_y)
            if not all(isinstance(v, int | float) and math.isfinite(v) for v in values):
                found.append(f"subpixel cell {index} holds a non-finite offset")
        return found


@dataclass(frozen=True, slots=True)
class DeviceIdentity:
    """What IDENTIFY reports.

    Attributes
    ----------
    vendor, model, serial
        UTF-8 strings of at most :data:`MAX_STRING_BYTES` bytes each.
    firmware_version
        ``(major, minor, patch)``, each 0..255.
    protocol_version
        Protocol version the firmware speaks.
    max_payload
        Largest payload the firmware accepts, bytes (<= :data:`MAX_PAYLOAD`).
    """

    vendor: str
    model: str
    serial: str
    firmware_version: tuple[int, int, int] = (1, 0, 0)
    protocol_version: int = PROTOCOL_VERSION
    max_payload: int = MAX_PAYLOAD


class BankSelector(enum.IntEnum):
    """Which parameter bank READ_PARAMETERS reads."""

    ACTIVE = 0
    INACTIVE = 1


@dataclass(frozen=True, slots=True)
class ParametersReadback:
    """A READ_PARAMETERS reply: the physical bank (0 or 1) and its raw and decoded block.

    ``block`` is the stored bytes, which the host compares with what it wrote and hashes with
    :func:`crc32` for COMMIT.
    """

    bank: int
    block: bytes
    parameters: LensParameters


@dataclass(frozen=True, slots=True)
class WriteResult:
    """A WRITE_PARAMETERS reply: the bank written and the CRC-32 of the stored block."""

    bank: int
    crc32: int


@dataclass(frozen=True, slots=True)
class CommitResult:
    """A COMMIT reply: the bank now active and the device's commit counter."""

    active_bank: int
    commit_count: int


@dataclass(frozen=True, slots=True)
class DeviceState:
    """A STATUS reply.

    Attributes
    ----------
    active_bank
        0 or 1.
    active_valid, inactive_valid
        The bank holds a block whose stored CRC matches.
    staged
        The inactive bank was written since power-up and not yet committed.
    commit_count
        Commits since manufacture (wraps at 2**32).
    last_error
        Status code of the last failed request since power-up (0 when none).
    """

    active_bank: int
    active_valid: bool
    inactive_valid: bool
    staged: bool
    commit_count: int
    last_error: int


def encode_parameters(parameters: LensParameters) -> bytes:
    """Pack a parameter block: 68 fixed bytes and 48 per subpixel cell.

    Layout (little-endian): pitch, slope, center, fringe, dpi, view_cone, vertical_angle as
    float64; screen_width, screen_height as uint32; flags (bit 0 inv_view, 1 flip_x, 2 flip_y,
    3 flip_subpixels); cell_pattern_mode; cell count; one reserved 0 byte; then the cells.

    Raises
    ------
    ValueError
        If a field is out of range (see :meth:`LensParameters.problems`).
    """
    problems = parameters.problems()
    if problems:
        raise ValueError("invalid lens parameters: " + "; ".join(problems))
    flags = (
        (_FLAG_INV_VIEW if parameters.inv_view else 0)
        | (_FLAG_FLIP_X if parameters.flip_x else 0)
        | (_FLAG_FLIP_Y if parameters.flip_y else 0)
        | (_FLAG_FLIP_SUBPIXELS if parameters.flip_subpixels else 0)
    )
    block = _PARAMETERS_FIXED.pack(
        float(parameters.pitch),
        float(parameters.slope),
        float(parameters.center),
        float(parameters.fringe),
        float(parameters.dpi),
        float(parameters.view_cone),
        float(parameters.vertical_angle),
        parameters.screen_width,
        parameters.screen_height,
        flags,
        parameters.cell_pattern_mode,
        len(parameters.subpixel_cells),
        0,
    )
    for cell in parameters.subpixel_cells:
        block += _CELL.pack(cell.r_x, cell.r_y, cell.g_x, cell.g_y, cell.b_x, cell.b_y)
    return block


def decode_parameters(block: bytes) -> LensParameters:
    """Unpack and validate a parameter block (see :func:`encode_parameters`).

    Raises
    ------
    PayloadError
        If the size does not match its cell count, a reserved bit or byte is set, or a field is
        out of range (NaN included).
    """
    block = bytes(block)
    if len(block) < PARAMETERS_FIXED_SIZE:
        raise PayloadError(
            f"parameter block of {len(block)} bytes is shorter than {PARAMETERS_FIXED_SIZE}",
            field="parameters",
            raw=block,
        )
    (
        pitch,
        slope,
        center,
        fringe,
        dpi,
        view_cone,
        vertical_angle,
        screen_width,
        screen_height,
        flags,
        cell_pattern_mode,
        cell_count,
        reserved,
    ) = _PARAMETERS_FIXED.unpack_from(block)
    if flags & ~_FLAGS_DEFINED:
        raise PayloadError(
            f"reserved flag bits set: 0x{flags:02x}", field="flags", raw=block, offset=64
        )
    if reserved != 0:
        raise PayloadError("reserved byte is not 0", field="reserved", raw=block, offset=67)
    if cell_count > MAX_CELLS:
        raise PayloadError(
            f"{cell_count} subpixel cells, at most {MAX_CELLS}",
            field="subpixel_cells",
            raw=block,
            offset=66,
        )
    expected_size = PARAMETERS_FIXED_SIZE + cell_count * _CELL.size
    if len(block) != expected_size:
        raise PayloadError(
            f"parameter block of {len(block)} bytes, {cell_count} cells need {expected_size}",
            field="parameters",
            raw=block,
        )
    cells = tuple(
        SubpixelCell(*_CELL.unpack_from(block, PARAMETERS_FIXED_SIZE + index * _CELL.size))
        for index in range(cell_count)
    )
    parameters = LensParameters(
        pitch=pitch,
        slope=slope,
        center=center,
        dpi=dpi,
        screen_width=screen_width,
        screen_height=screen_height,
        view_cone=view_cone,
        inv_view=bool(flags & _FLAG_INV_VIEW),
        flip_x=bool(flags & _FLAG_FLIP_X),
        flip_y=bool(flags & _FLAG_FLIP_Y),
        flip_subpixels=bool(flags & _FLAG_FLIP_SUBPIXELS),
        cell_pattern_mode=cell_pattern_mode,
        fringe=fringe,
        vertical_angle=vertical_angle,
        subpixel_cells=cells,
    )
    problems = parameters.problems()
    if problems:
        raise PayloadError("; ".join(problems), field="parameters", raw=block)
    return parameters


def _encode_string(name: str, text: str) -> bytes:
    encoded = text.encode("utf-8")
    if len(encoded) > MAX_STRING_BYTES:
        raise ValueError(f"{name} is {len(encoded)} UTF-8 bytes, over {MAX_STRING_BYTES}")
    return bytes((len(encoded),)) + encoded


def _decode_string(name: str, payload: bytes, offset: int) -> tuple[str, int]:
    if offset >= len(payload):
        raise PayloadError(f"identify reply ends before {name}", field=name, raw=payload)
    size = payload[offset]
    if size > MAX_STRING_BYTES:
        raise PayloadError(
            f"{name} of {size} bytes is over {MAX_STRING_BYTES}",
            field=name,
            raw=payload,
            offset=offset,
        )
    end = offset + 1 + size
    if end > len(payload):
        raise PayloadError(
            f"identify reply ends inside {name}", field=name, raw=payload, offset=offset
        )
    try:
        return payload[offset + 1 : end].decode("utf-8"), end
    except UnicodeDecodeError as error:
        raise PayloadError(
            f"{name} is not UTF-8", field=name, raw=payload, offset=offset + 1 + error.start
        ) from error


# --------------------------------------------------------------------------------------------
# Requests: host encodes, device decodes


@dataclass(frozen=True, slots=True)
class IdentifyRequest:
    """IDENTIFY: empty payload."""

    sequence: int


@dataclass(frozen=True, slots=True)
class ReadParametersRequest:
    """READ_PARAMETERS: payload ``[selector u8]`` (0 active, 1 inactive bank)."""

    sequence: int
    bank: BankSelector


@dataclass(frozen=True, slots=True)
class WriteParametersRequest:
    """WRITE_PARAMETERS: payload = a parameter block; always written to the inactive bank.

    ``block`` keeps the bytes as received: the device stores them verbatim, so its CRC-32 is
    the one the host computes over what it sent.
    """

    sequence: int
    block: bytes
    parameters: LensParameters


@dataclass(frozen=True, slots=True)
class CommitRequest:
    """COMMIT: payload ``[crc32 u32]`` of the block the host read back from the inactive bank."""

    sequence: int
    crc32: int


@dataclass(frozen=True, slots=True)
class StatusRequest:
    """STATUS: empty payload."""

    sequence: int


Request = (
    IdentifyRequest | ReadParametersRequest | WriteParametersRequest | CommitRequest | StatusRequest
)


def encode_identify_request(sequence: int) -> bytes:
    """Wire bytes of an IDENTIFY request."""
    return encode_frame(Frame(Command.IDENTIFY, sequence))


def encode_read_parameters_request(
    sequence: int, bank: BankSelector = BankSelector.ACTIVE
) -> bytes:
    """Wire bytes of a READ_PARAMETERS request for the active or inactive bank."""
    return encode_frame(Frame(Command.READ_PARAMETERS, sequence, bytes((BankSelector(bank),))))


def encode_write_parameters_request(sequence: int, parameters: LensParameters) -> bytes:
    """Wire bytes of a WRITE_PARAMETERS request.

    Raises
    ------
    ValueError
        If the parameters are out of range.
    """
    return encode_frame(Frame(Command.WRITE_PARAMETERS, sequence, encode_parameters(parameters)))


def encode_commit_request(sequence: int, block_crc32: int) -> bytes:
    """Wire bytes of a COMMIT request carrying the CRC-32 of the verified block."""
    if not 0 <= block_crc32 <= 0xFFFFFFFF:
        raise ValueError(f"CRC-32 {block_crc32} is outside 0..2**32-1")
    return encode_frame(Frame(Command.COMMIT, sequence, _U32.pack(block_crc32)))


def encode_status_request(sequence: int) -> bytes:
    """Wire bytes of a STATUS request."""
    return encode_frame(Frame(Command.STATUS, sequence))


def _expect_payload_size(frame: Frame, size: int, name: str) -> None:
    if len(frame.payload) != size:
        raise PayloadError(
            f"{name} request payload is {len(frame.payload)} bytes, expected {size}",
            field="payload",
            raw=frame.payload,
        )


def decode_request(frame: Frame) -> Request:
    """Decode a request frame (device side).

    Raises
    ------
    UnsupportedVersionError
        If the frame's version is not :data:`PROTOCOL_VERSION`.
    UnknownCommandError
        If the command byte is not a request command (replies and ERROR included).
    PayloadError
        If the payload has the wrong size or a field out of range.

    See :func:`status_for_error` for the status each error is answered with.
    """
    if frame.version != PROTOCOL_VERSION:
        raise UnsupportedVersionError(
            version=frame.version, supported=PROTOCOL_VERSION, raw=frame.payload
        )
    try:
        command = Command(frame.command)
    except ValueError:
        command = None
    if command is None or command is Command.ERROR:
        raise UnknownCommandError(command=frame.command, raw=frame.payload)
    if command is Command.IDENTIFY:
        _expect_payload_size(frame, 0, command.name)
        return IdentifyRequest(frame.sequence)
    if command is Command.STATUS:
        _expect_payload_size(frame, 0, command.name)
        return StatusRequest(frame.sequence)
    if command is Command.READ_PARAMETERS:
        _expect_payload_size(frame, 1, command.name)
        try:
            bank = BankSelector(frame.payload[0])
        except ValueError:
            raise PayloadError(
                f"bank selector {frame.payload[0]} is not 0 (active) or 1 (inactive)",
                field="bank",
                raw=frame.payload,
                offset=0,
            ) from None
        return ReadParametersRequest(frame.sequence, bank)
    if command is Command.COMMIT:
        _expect_payload_size(frame, _U32.size, command.name)
        return CommitRequest(frame.sequence, _U32.unpack(frame.payload)[0])
    block = bytes(frame.payload)
    return WriteParametersRequest(frame.sequence, block, decode_parameters(block))


def status_for_error(error: ProtocolError) -> Status:
    """The status a device answers a request-decoding error with."""
    if isinstance(error, ChecksumError):
        return Status.BAD_CRC
    if isinstance(error, FrameLengthError):
        return Status.BAD_LENGTH
    if isinstance(error, FrameError):
        return Status.BAD_FRAME
    if isinstance(error, UnsupportedVersionError):
        return Status.BAD_VERSION
    if isinstance(error, UnknownCommandError):
        return Status.UNKNOWN_COMMAND
    return Status.BAD_PAYLOAD


# --------------------------------------------------------------------------------------------
# Replies: device encodes, host decodes


def _reply(command: Command, sequence: int, body: bytes = b"") -> bytes:
    return encode_frame(Frame(command | REPLY_FLAG, sequence, bytes((Status.OK,)) + body))


def encode_error_reply(
    sequence: int, command: int, status: Status, *, supported_version: int = PROTOCOL_VERSION
) -> bytes:
    """Wire bytes of a negative reply.

    Parameters
    ----------
    sequence
        The request's sequence number (best effort for damaged frames: :attr:`FrameError.sequence`
        or 0).
    command
        The request's command, or :attr:`Command.ERROR` where it could not be trusted.
    status
        Any status but OK. ``BAD_VERSION`` replies carry the supported version in payload byte 1.
    """
    if status is Status.OK:
        raise ValueError("an error reply needs a status other than OK")
    payload = bytes((status,))
    if status is Status.BAD_VERSION:
        payload += bytes((supported_version,))
    return encode_frame(Frame((command | REPLY_FLAG) & 0xFF, sequence, payload))


def encode_identify_reply(sequence: int, identity: DeviceIdentity) -> bytes:
    """Wire bytes of an IDENTIFY reply.

    Payload: status, protocol_version u8, max_payload u16, firmware major/minor/patch u8, then
    vendor, model, serial as ``[length u8, UTF-8 bytes]``.
    """
    major, minor, patch = identity.firmware_version
    body = _IDENTIFY_FIXED.pack(
        identity.protocol_version, identity.max_payload, major, minor, patch
    )
    body += _encode_string("vendor", identity.vendor)
    body += _encode_string("model", identity.model)
    body += _encode_string("serial", identity.serial)
    return _reply(Command.IDENTIFY, sequence, body)


def encode_read_parameters_reply(sequence: int, bank: int, block: bytes) -> bytes:
    """Wire bytes of a READ_PARAMETERS reply: status, bank u8, the stored block verbatim."""
    _check_byte("bank", bank)
    return _reply(Command.READ_PARAMETERS, sequence, bytes((bank,)) + bytes(block))


def encode_write_parameters_reply(sequence: int, bank: int, block_crc32: int) -> bytes:
    """Wire bytes of a WRITE_PARAMETERS reply: status, bank u8, CRC-32 u32 of the stored block."""
    return _reply(Command.WRITE_PARAMETERS, sequence, _WRITE_FIXED.pack(bank, block_crc32))


def encode_commit_reply(sequence: int, active_bank: int, commit_count: int) -> bytes:
    """Wire bytes of a COMMIT reply: status, active bank u8, commit count u32."""
    return _reply(Command.COMMIT, sequence, _COMMIT_FIXED.pack(active_bank, commit_count))


def encode_status_reply(sequence: int, state: DeviceState) -> bytes:
    """Wire bytes of a STATUS reply: status, active bank u8, state flags u8, commit count u32,
    last error u8 (flags: bit 0 active valid, bit 1 inactive valid, bit 2 staged)."""
    flags = (
        (_STATE_ACTIVE_VALID if state.active_valid else 0)
        | (_STATE_INACTIVE_VALID if state.inactive_valid else 0)
        | (_STATE_STAGED if state.staged else 0)
    )
    body = _STATUS_FIXED.pack(state.active_bank, flags, state.commit_count, state.last_error)
    return _reply(Command.STATUS, sequence, body)


def _open_reply(frame: Frame, command: Command, sequence: int | None) -> bytes:
    """Check a reply's version, sequence, command and status; return the data after the status."""
    if frame.version != PROTOCOL_VERSION:
        raise UnsupportedVersionError(
            version=frame.version, supported=PROTOCOL_VERSION, raw=frame.payload
        )
    if sequence is not None and frame.sequence != sequence:
        raise EchoError("sequence", expected=sequence, actual=frame.sequence, raw=frame.payload)
    nack = Command.ERROR | REPLY_FLAG
    if frame.command not in (command | REPLY_FLAG, nack):
        raise EchoError(
            "command", expected=command | REPLY_FLAG, actual=frame.command, raw=frame.payload
        )
    if not frame.payload:
        raise PayloadError("reply has no status byte", field="status", raw=frame.payload)
    status = frame.payload[0]
    if status != Status.OK:
        raise status_error(status, raw=frame.payload)
    if frame.command == nack:
        raise PayloadError("ERROR reply with status OK", field="status", raw=frame.payload)
    return frame.payload[1:]


def _expect_reply_size(data: bytes, size: int, command: Command) -> None:
    if len(data) != size:
        raise PayloadError(
            f"{command.name} reply has {len(data)} bytes after the status, expected {size}",
            field="payload",
            raw=data,
        )


def decode_identify_reply(frame: Frame, *, sequence: int | None = None) -> DeviceIdentity:
    """Decode an IDENTIFY reply.

    Parameters
    ----------
    frame
        A frame from :class:`FrameDecoder`.
    sequence
        The request's sequence number; a reply with another is refused (stale).

    Raises
    ------
    UnsupportedVersionError, EchoError, DeviceStatusError, PayloadError
        Wrong version; another sequence or command; an error status; a malformed payload.
    """
    data = _open_reply(frame, Command.IDENTIFY, sequence)
    if len(data) < _IDENTIFY_FIXED.size:
        raise PayloadError(
            f"IDENTIFY reply has {len(data)} bytes after the status, at least "
            f"{_IDENTIFY_FIXED.size} needed",
            field="payload",
            raw=data,
        )
    protocol_version, max_payload, major, minor, patch = _IDENTIFY_FIXED.unpack_from(data)
    offset = _IDENTIFY_FIXED.size
    vendor, offset = _decode_string("vendor", data, offset)
    model, offset = _decode_string("model", data, offset)
    serial, offset = _decode_string("serial", data, offset)
    if offset != len(data):
        raise PayloadError(
            f"IDENTIFY reply has {len(data) - offset} trailing bytes",
            field="payload",
            raw=data,
            offset=offset,
        )
    return DeviceIdentity(
        vendor=vendor,
        model=model,
        serial=serial,
        firmware_version=(major, minor, patch),
        protocol_version=protocol_version,
        max_payload=max_payload,
    )


def decode_read_parameters_reply(
    frame: Frame, *, sequence: int | None = None
) -> ParametersReadback:
    """Decode a READ_PARAMETERS reply (raises as :func:`decode_identify_reply`)."""
    data = _open_reply(frame, Command.READ_PARAMETERS, sequence)
    if not data:
        raise PayloadError("READ_PARAMETERS reply has no bank byte", field="bank", raw=data)
    bank = data[0]
    if bank > 1:
        raise PayloadError(f"bank {bank} is not 0 or 1", field="bank", raw=data, offset=0)
    block = data[1:]
    return ParametersReadback(bank=bank, block=block, parameters=decode_parameters(block))


def decode_write_parameters_reply(frame: Frame, *, sequence: int | None = None) -> WriteResult:
    """Decode a WRITE_PARAMETERS reply (raises as :func:`decode_identify_reply`)."""
    data = _open_reply(frame, Command.WRITE_PARAMETERS, sequence)
    _expect_reply_size(data, _WRITE_FIXED.size, Command.WRITE_PARAMETERS)
    bank, block_crc32 = _WRITE_FIXED.unpack(data)
    if bank > 1:
        raise PayloadError(f"bank {bank} is not 0 or 1", field="bank", raw=data, offset=0)
    return WriteResult(bank=bank, crc32=block_crc32)


def decode_commit_reply(frame: Frame, *, sequence: int | None = None) -> CommitResult:
    """Decode a COMMIT reply (raises as :func:`decode_identify_reply`)."""
    data = _open_reply(frame, Command.COMMIT, sequence)
    _expect_reply_size(data, _COMMIT_FIXED.size, Command.COMMIT)
    active_bank, commit_count = _COMMIT_FIXED.unpack(data)
    if active_bank > 1:
        raise PayloadError(f"bank {active_bank} is not 0 or 1", field="bank", raw=data, offset=0)
    return CommitResult(active_bank=active_bank, commit_count=commit_count)


def decode_status_reply(frame: Frame, *, sequence: int | None = None) -> DeviceState:
    """Decode a STATUS reply (raises as :func:`decode_identify_reply`)."""
    data = _open_reply(frame, Command.STATUS, sequence)
    _expect_reply_size(data, _STATUS_FIXED.size, Command.STATUS)
    active_bank, flags, commit_count, last_error = _STATUS_FIXED.unpack(data)
    if active_bank > 1:
        raise PayloadError(f"bank {active_bank} is not 0 or 1", field="bank", raw=data, offset=0)
    if flags & ~_STATE_DEFINED:
        raise PayloadError(
            f"reserved state bits set: 0x{flags:02x}", field="flags", raw=data, offset=1
        )
    return DeviceState(
        active_bank=active_bank,
        active_valid=bool(flags & _STATE_ACTIVE_VALID),
        inactive_valid=bool(flags & _STATE_INACTIVE_VALID),
        staged=bool(flags & _STATE_STAGED),
        commit_count=commit_count,
        last_error=last_error,
    )
