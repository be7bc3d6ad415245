"""The one error tree of lfd.

Every error lfd raises on purpose is an :class:`LfdError` and also the builtin
that matches it, so callers can catch either::

    LfdError
    ├── ProfileError(ValueError)            .field .problem .source
    │   └── ProfileNotFoundError(LookupError)   .name .available
    ├── StoreError(OSError)                 .path
    ├── BackendUnavailableError(ImportError)    .backend .hint
    ├── DeviceNotFoundError(LookupError)    .address
    ├── InvalidUrlError(ValueError)         .url .problem
    ├── TransportError(OSError)             .address
    │   ├── LfdTimeoutError(TimeoutError)   .timeout
    │   ├── DeviceDisconnectedError(ConnectionError)
    │   └── LfdPermissionError(PermissionError) .hint
    ├── ProtocolError(ValueError)           .raw
    │   └── DeviceStatusError               .code .name .description
    ├── InputError(ValueError)              .path .problem
    └── CalibrationError(RuntimeError)      .residual_rms .hint

Each error carries structured fields (keyword-only) and renders as a single line,
which the CLI prints as ``lfd: error: <message>`` with exit status 2.

All errors pickle (for multiprocessing) through ``__reduce__``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

__all__ = [
    "BackendUnavailableError",
    "CalibrationError",
    "DeviceDisconnectedError",
    "DeviceNotFoundError",
    "DeviceStatusError",
    "InputError",
    "InvalidUrlError",
    "LfdError",
    "LfdPermissionError",
    "LfdTimeoutError",
    "LfdWarning",
    "ProfileError",
    "ProfileNotFoundError",
    "ProtocolError",
    "StoreError",
    "TransportError",
]


class LfdWarning(UserWarning):
    """Soft problems: nominal (not per-unit) lens values, guessed depth, and the like."""


class LfdError(Exception):
    """Root of every error lfd raises on purpose.

    Parameters
    ----------
    message
        One line saying what is wrong, naming the thing it is wrong with.
    **fields
        Structured fields, stored as attributes of the same name.
    """

    def __init__(self, message: str, **fields: Any) -> None:
        # One line always: a multi-line message breaks the CLI's contract.
        message = " ".join(str(message).split())
        super().__init__(message)
        self.message = message
        self._fields = dict(fields)
        for key, value in fields.items():
            setattr(self, key, value)

    def __reduce__(self) -> tuple[Any, ...]:
        return (_rebuild, (type(self), self.message, self._fields))

    def __str__(self) -> str:
        return self.message


def _rebuild(cls: type[LfdError], message: str, fields: dict[str, Any]) -> LfdError:
    error = cls.__new__(cls)
    LfdError.__init__(error, message, **fields)
    return error


class ProfileError(LfdError, ValueError):
    """A display profile (or a file meant to be one) is invalid.

    Attributes
    ----------
    field : str | None
        Dotted path of the offending field (``"lens.slope"``), or None for the whole file.
    problem : str
        What is wrong with it.
    source : str | None
        Where the profile came from (a path), when known.
    """

    def __init__(self, problem: str, *, field: str | None = None, source: str | None = None):
        parts = []
        if source:
            parts.append(f"{source}:")
        if field:
            parts.append(f"field '{field}':")
        parts.append(problem)
        LfdError.__init__(self, " ".join(parts), field=field, problem=problem, source=source)


class ProfileNotFoundError(ProfileError, LookupError):
    """No profile answers to a name (path, serial or model)."""

    def __init__(self, name: str, *, available: Sequence[str] = ()):
        listing = ", ".join(available) if available else "none"
        LfdError.__init__(
            self,
            f"no profile named '{name}': not a file, not a serial in the store, "
            f"not a model template (available: {listing})",
            name=name,
            available=tuple(available),
            field=None,
            problem="not found",
            source=None,
        )


class StoreError(LfdError, OSError):
    """The user profile store cannot be read or written."""

    def __init__(self, message: str, *, path: str | None = None):
        LfdError.__init__(self, message, path=path)


class BackendUnavailableError(LfdError, ImportError):
    """A backend (hidapi, pyusb, numba, torch, ...) is not installed or cannot load."""

    def __init__(self, backend: str, *, hint: str = "", reason: str = ""):
        text = f"backend '{backend}' is unavailable"
        if reason:
            text += f": {reason}"
        if hint:
            text += f" ({hint})"
        LfdError.__init__(self, text, backend=backend, hint=hint, reason=reason)


class DeviceNotFoundError(LfdError, LookupError):
    """No device at an address."""

    def __init__(self, message: str, *, address: str | None = None):
        LfdError.__init__(self, message, address=address)


class InvalidUrlError(LfdError, ValueError):
    """A device URL does not parse, names an unknown scheme, or has unknown options."""

    def __init__(self, url: str, problem: str):
        LfdError.__init__(self, f"invalid device URL '{url}': {problem}", url=url, problem=problem)


class TransportError(LfdError, OSError):
    """Reading from or writing to a device failed."""

    def __init__(self, message: str, *, address: str | None = None, **fields: Any):
        LfdError.__init__(self, message, address=address, **fields)


class LfdTimeoutError(TransportError, TimeoutError):
    """A device did not answer in time."""

    def __init__(self, message: str, *, address: str | None = None, timeout: float | None = None):
        TransportError.__init__(self, message, address=address, timeout=timeout)


class DeviceDisconnectedError(TransportError, ConnectionError):
    """The device went away (unplugged, port closed) during a transfer."""


class LfdPermissionError(TransportError, PermissionError):
    """The OS refused access to the device; ``hint`` says how to fix it (a udev rule)."""

    def __init__(self, message: str, *, address: str | None = None, hint: str = ""):
        TransportError.__init__(self, message, address=address, hint=hint)


class ProtocolError(LfdError, ValueError):
    """Bytes from a device do not decode under its protocol."""

    def __init__(self, message: str, *, raw: bytes = b"", **fields: Any):
        LfdError.__init__(self, message, raw=bytes(raw), **fields)


class DeviceStatusError(ProtocolError):
    """The device answered with an error status code."""

    def __init__(self, code: int, name: str, description: str, *, raw: bytes = b""):
        ProtocolError.__init__(
            self,
            f"device reported error 0x{code:02x} {name}: {description}",
            raw=raw,
            code=code,
            name=name,
            description=description,
        )


class InputError(LfdError, ValueError):
    """An input file (image, quilt, depth map) is missing, unreadable or malformed."""

    def __init__(self, problem: str, *, path: str | None = None):
        text = f"{path}: {problem}" if path else problem
        LfdError.__init__(self, text, path=path, problem=problem)


class StreamBrokenError(InputError):
    """A video stream broke or ended early after its first frames decoded.

    What came before the break is good: a converter may keep it and say where it broke
    (the message names the last good frame).
    """


class CalibrationError(LfdError, RuntimeError):
    """A calibration cannot be solved from the captures; ``hint`` says what to fix."""

    def __init__(self, message: str, *, residual_rms: float | None = None, hint: str = ""):
        text = f"{message} ({hint})" if hint else message
        LfdError.__init__(self, text, residual_rms=residual_rms, hint=hint)
