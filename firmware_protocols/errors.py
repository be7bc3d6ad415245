"""Errors of the pure firmware codecs.

These errors know nothing of lfd: the lfd device layer wraps them into :mod:`lfd.errors` at
its edge. Every class is a :class:`ValueError` (bytes that do not decode are bad values), carries
the offending bytes in ``raw`` and structured, keyword-only fields, renders as one line, and
pickles::

    ProtocolError(ValueError)           .raw .offset
    ├── FrameError                      .sequence (best effort, from a damaged frame)
    │   ├── ChecksumError               .expected .actual
    │   └── FrameLengthError            .declared .actual
    ├── EchoError                       .field .expected .actual
    │   └── PageEchoError               (a Gen1 reply for another page)
    ├── LengthHeaderError               .length .maximum
    ├── PayloadError                    .field
    ├── UnsupportedVersionError         .version .supported
    ├── UnknownCommandError             .command
    ├── RetriesExhaustedError           .page .attempts .timeouts
    └── DeviceStatusError               .code .name .description

Which errors a host may retry after: :class:`FrameError`, :class:`EchoError` (discard the reply,
ask again) and :class:`DeviceStatusError` for transient codes (``BUSY``, ``BAD_CRC``). The others
describe the data itself and repeat on every read.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "ChecksumError",
    "DeviceStatusError",
    "EchoError",
    "FrameError",
    "FrameLengthError",
    "LengthHeaderError",
    "PageEchoError",
    "PayloadError",
    "ProtocolError",
    "RetriesExhaustedError",
    "UnknownCommandError",
    "UnsupportedVersionError",
]


class ProtocolError(ValueError):
    """Bytes do not decode under a firmware protocol.

    Parameters
    ----------
    message
        One line saying what is wrong.
    raw
        The bytes that failed to decode (a reply, a frame body, a page).
    offset
        Index into ``raw`` of the first offending byte, when one can be named.
    **fields
        Further structured fields, stored as attributes of the same name.
    """

    def __init__(
        self, message: str, *, raw: bytes = b"", offset: int | None = None, **fields: Any
    ) -> None:
        # One line always, as lfd's error tree promises its CLI.
        message = " ".join(str(message).split())
        super().__init__(message)
        self.message = message
        self.raw = bytes(raw)
        self.offset = offset
        self._fields = dict(fields)
        for key, value in fields.items():
            setattr(self, key, value)

    def __reduce__(self) -> tuple[Any, ...]:
        # Keyword-only constructors do not survive the default exception pickling.
        return (_rebuild, (type(self), self.message, self.raw, self.offset, self._fields))

    def __str__(self) -> str:
        return self.message


def _rebuild(
    cls: type[ProtocolError], message: str, raw: bytes, offset: int | None, fields: dict[str, Any]
) -> ProtocolError:
    error = cls.__new__(cls)
    ProtocolError.__init__(error, message, raw=raw, offset=offset, **fields)
    return error


class FrameError(ProtocolError):
    """A frame cannot be delimited or unpacked (COBS, size, start byte).

    ``sequence`` is the sequence number read from the damaged frame where its header survived,
    else None; a device echoes it in its negative reply so that the host can match the reply.
    """

    def __init__(
        self,
        message: str,
        *,
        raw: bytes = b"",
        offset: int | None = None,
        sequence: int | None = None,
        **fields: Any,
    ) -> None:
        ProtocolError.__init__(self, message, raw=raw, offset=offset, sequence=sequence, **fields)


class ChecksumError(FrameError):
    """A frame's CRC does not match its contents; ``expected`` is the CRC computed here."""

    def __init__(
        self,
        *,
        expected: int,
        actual: int,
        raw: bytes = b"",
        offset: int | None = None,
        sequence: int | None = None,
    ) -> None:
        FrameError.__init__(
            self,
            f"frame CRC mismatch: computed 0x{expected:04x}, frame carries 0x{actual:04x}",
            raw=raw,
            offset=offset,
            sequence=sequence,
            expected=expected,
            actual=actual,
        )


class FrameLengthError(FrameError):
    """A frame's declared payload length is over the bound or disagrees with its size."""

    def __init__(
        self,
        message: str,
        *,
        declared: int | None,
        actual: int,
        raw: bytes = b"",
        offset: int | None = None,
        sequence: int | None = None,
    ) -> None:
        FrameError.__init__(
            self,
            message,
            raw=raw,
            offset=offset,
            sequence=sequence,
            declared=declared,
            actual=actual,
        )


class EchoError(ProtocolError):
    """A reply answers a different request (command, page or sequence number differ).

    Hosts discard such a reply and ask again: it is usually a stale reply to an earlier request.
    """

    def __init__(
        self, field: str, *, expected: int, actual: int, raw: bytes = b"", offset: int | None = None
    ) -> None:
        ProtocolError.__init__(
            self,
            f"reply echoes {field} {actual}, the request had {expected}",
            raw=raw,
            offset=offset,
            field=field,
            expected=expected,
            actual=actual,
        )


class PageEchoError(EchoError):
    """A Gen1 page reply carries another page's address."""

    def __init__(self, *, expected: int, actual: int, raw: bytes = b"", offset: int | None = None):
        EchoError.__init__(self, "page", expected=expected, actual=actual, raw=raw, offset=offset)


class LengthHeaderError(ProtocolError):
    """The Gen1 EEPROM length header is erased, zero or over the bound."""

    def __init__(self, message: str, *, length: int, maximum: int, raw: bytes = b"") -> None:
        ProtocolError.__init__(self, message, raw=raw, offset=0, length=length, maximum=maximum)


class PayloadError(ProtocolError):
    """A payload has the wrong size or a field holds a value out of its documented range."""

    def __init__(
        self, message: str, *, field: str | None = None, raw: bytes = b"", offset: int | None = None
    ) -> None:
        ProtocolError.__init__(self, message, raw=raw, offset=offset, field=field)


class UnsupportedVersionError(ProtocolError):
    """A frame uses a protocol version this codec does not speak."""

    def __init__(self, *, version: int, supported: int, raw: bytes = b"") -> None:
        ProtocolError.__init__(
            self,
            f"protocol version {version} is not supported (this codec speaks {supported})",
            raw=raw,
            offset=1,
            version=version,
            supported=supported,
        )


class UnknownCommandError(ProtocolError):
    """A request names a command code that the protocol does not define."""

    def __init__(self, *, command: int, raw: bytes = b"") -> None:
        ProtocolError.__init__(
            self, f"unknown command 0x{command:02x}", raw=raw, offset=2, command=command
        )


class RetriesExhaustedError(ProtocolError):
    """A page could not be read consistently within its attempt budget.

    ``timeouts`` counts the attempts that got no reply at all; where it equals ``attempts`` the
    device is silent rather than confused, and a device layer reports a timeout instead.
    """

    def __init__(
        self, message: str, *, page: int, attempts: int, timeouts: int, raw: bytes = b""
    ) -> None:
        ProtocolError.__init__(
            self, message, raw=raw, page=page, attempts=attempts, timeouts=timeouts
        )


class DeviceStatusError(ProtocolError):
    """The device answered with an error status; ``name`` and ``description`` come from its table."""

    def __init__(self, code: int, name: str, description: str, *, raw: bytes = b"") -> None:
        ProtocolError.__init__(
            self,
            f"device reported error 0x{code:02x} {name}: {description}",
            raw=raw,
            code=code,
            name=name,
            description=description,
        )
