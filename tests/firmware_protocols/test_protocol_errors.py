"""The codec error tree: builtin bases, structured fields, one-line messages, pickling."""

from __future__ import annotations

import pickle

import pytest

from firmware_protocols.errors import (
    ChecksumError,
    DeviceStatusError,
    EchoError,
    FrameError,
    FrameLengthError,
    LengthHeaderError,
    PageEchoError,
    PayloadError,
    ProtocolError,
    RetriesExhaustedError,
    UnknownCommandError,
    UnsupportedVersionError,
)

ERRORS = [
    ProtocolError("bad\nbytes", raw=b"\x01\x02", offset=1),
    FrameError("no delimiter", raw=b"\x05", sequence=3),
    ChecksumError(expected=0x1234, actual=0x4321, raw=b"ab", offset=4, sequence=9),
    FrameLengthError("too long", declared=10, actual=3, raw=b"x"),
    EchoError("sequence", expected=1, actual=2, raw=b"y"),
    PageEchoError(expected=0, actual=1, raw=b"z", offset=2),
    LengthHeaderError("erased", length=0xFFFFFFFF, maximum=65536, raw=b"\xff" * 4),
    PayloadError("short", field="bank", raw=b"", offset=0),
    UnsupportedVersionError(version=2, supported=1),
    UnknownCommandError(command=0x42),
    RetriesExhaustedError("gave up", page=3, attempts=6, timeouts=6),
    DeviceStatusError(0x09, "BUSY", "the device is busy", raw=b"\x09"),
]


@pytest.mark.parametrize("error", ERRORS, ids=lambda error: type(error).__name__)
def test_errors_pickle_with_their_fields(error: ProtocolError) -> None:
    copy = pickle.loads(pickle.dumps(error))
    assert type(copy) is type(error)
    assert str(copy) == str(error)
    assert copy.raw == error.raw
    assert copy.offset == error.offset
    assert vars(copy) == vars(error)


@pytest.mark.parametrize("error", ERRORS, ids=lambda error: type(error).__name__)
def test_errors_are_value_errors_on_one_line(error: ProtocolError) -> None:
    assert isinstance(error, ValueError)
    assert "\n" not in str(error)


def test_structured_fields() -> None:
    checksum = ERRORS[2]
    assert isinstance(checksum, FrameError)
    assert (checksum.expected, checksum.actual, checksum.sequence) == (0x1234, 0x4321, 9)
    assert "0x1234" in str(checksum)
    status = ERRORS[-1]
    assert (status.code, status.name, status.description) == (9, "BUSY", "the device is busy")
    assert str(status) == "device reported error 0x09 BUSY: the device is busy"
    page = ERRORS[5]
    assert isinstance(page, EchoError)
    assert page.field == "page"
