"""The transport interface every backend implements, and what discovery returns.

A :class:`Transport` moves bytes to and from one device. It is opened once, used, and
closed once (closing again is harmless); it is a context manager, and a transport that is
garbage-collected while still open closes itself with a :class:`ResourceWarning`.

HID feature reports are a capability, not part of the base class: transports that have them
(``hid://``, ``usb://``, and ``virtual://`` channels whose device has them) satisfy the
:class:`SupportsFeatureReports` protocol, which ``isinstance`` can check.

Public API
----------
Transport, SupportsFeatureReports, DeviceInfo, Timeout

References
----------
.. [1] python-can, ``can/bus.py`` (``BusABC``: shutdown once, warn in ``__del__``).
.. [2] pyserial, ``serial/serialutil.py`` (``SerialBase``, ``Timeout``).
.. [3] cython-hidapi, ``hid.pyx`` (the feature-report calls).
"""

from __future__ import annotations

import contextlib
import time
import warnings
from abc import ABC, abstractmethod
from dataclasses import dataclass
from types import TracebackType
from typing import TYPE_CHECKING, ClassVar, Protocol, Self, runtime_checkable

from lfd.errors import TransportError

if TYPE_CHECKING:
    from lfd.transport.url import DeviceUrl

__all__ = ["DeviceInfo", "SupportsFeatureReports", "Timeout", "Transport"]


class Timeout:
    """A deadline on the monotonic clock.

    Parameters
    ----------
    duration
        Seconds from now; ``None`` never expires, ``0`` has already expired (a poll).

    Examples
    --------
    >>> deadline = Timeout(0.5)
    >>> deadline.expired()
    False
    >>> 0.0 < deadline.time_left() <= 0.5
    True
    >>> Timeout(None).time_left() is None
    True
    """

    __slots__ = ("_deadline", "duration")

    def __init__(self, duration: float | None) -> None:
        if duration is not None and duration < 0:
            raise ValueError(f"a timeout is >= 0 seconds or None, not {duration!r}")
        self.duration = duration
        self._deadline = None if duration is None else time.monotonic() + duration

    @property
    def is_infinite(self) -> bool:
        """True when there is no deadline."""
        return self._deadline is None

    @property
    def is_non_blocking(self) -> bool:
        """True for a zero timeout: look once, never wait."""
        return self.duration == 0

    def expired(self) -> bool:
        """Whether the deadline has passed (never, for an infinite timeout)."""
        return self._deadline is not None and time.monotonic() >= self._deadline

    def time_left(self) -> float | None:
        """Seconds until the deadline (0.0 once passed), or None when infinite."""
        if self._deadline is None:
            return None
        return max(0.0, self._deadline - time.monotonic())

    def __repr__(self) -> str:
        return f"Timeout({self.duration!r}, time_left={self.time_left()!r})"


@dataclass(frozen=True, slots=True)
class DeviceInfo:
    """One device found by a backend's ``detect()``; ``url`` opens exactly this device.

    Attributes
    ----------
    url : DeviceUrl
        Pass it to :func:`lfd.transport.open_transport` (``str(url)`` for a command line).
    vid, pid : int | None
        USB vendor and product id, when the device is a USB device.
    serial, product, manufacturer : str | None
        The USB strings (or, for a calibration volume, the serial from visual.json).
    transport : str
        The scheme of the backend that found it (``"hid"``, ``"usb"``, ``"serial"``, ...).
    """

    url: DeviceUrl
    vid: int | None
    pid: int | None
    serial: str | None
    product: str | None
    manufacturer: str | None
    transport: str


@runtime_checkable
class SupportsFeatureReports(Protocol):
    """A transport that can send and receive HID feature reports.

    Both calls follow hidapi: the first byte is the report id (0 when the device does not
    number its reports) and counts in the lengths.
    """

    def send_feature_report(self, data: bytes) -> int:
        """Send a feature report; ``data[0]`` is the report id. Returns bytes sent."""
        ...

    def get_feature_report(self, report_id: int, size: int) -> bytes:
        """Read a feature report of at most ``size`` bytes, report id first."""
        ...


class Transport(ABC):
    """A byte pipe to one device.

    Subclasses implement :meth:`_open`, :meth:`_close`, :meth:`_read` and :meth:`_write`;
    this class keeps the state (open once, close once), checks arguments, and warns about
    transports that were never closed.

    Parameters
    ----------
    url
        The device's URL.

    Notes
    -----
    :meth:`read` semantics differ by kind of device, as pyserial's and hidapi's do:

    - *stream* transports (``serial://``, ``loop://``, ``socket://``, ``virtual://``
      channels) wait until ``size`` bytes arrived or the timeout ran out, and return what
      arrived;
    - *report* transports (``hid://``, ``usb://``) return one report (at most ``size``
      bytes) as soon as one arrives.

    Both return ``b""`` when nothing arrived within the timeout, and raise
    :class:`~lfd.errors.DeviceDisconnectedError` when the device went away.
    """

    #: Scheme(s) this transport serves, for messages and the registry.
    SCHEMES: ClassVar[tuple[str, ...]] = ()

    def __init__(self, url: DeviceUrl) -> None:
        self.url = url
        self._is_open = False

    @classmethod
    def from_url(cls, url: DeviceUrl, **options: object) -> Transport:
        """Construct (not open) the transport for ``url``; backends may pick a subclass."""
        return cls(url, **options)

    @property
    def address(self) -> str:
        """The device URL as text, as error messages name it."""
        return str(self.url)

    @property
    def is_open(self) -> bool:
        """Whether :meth:`open` succeeded and :meth:`close` has not run since."""
        return self._is_open

    def open(self) -> None:
        """Open the device; opening an open transport does nothing.

        Raises
        ------
        DeviceNotFoundError
            No device answers to the URL.
        LfdPermissionError
            The device exists but the OS refuses access (its ``hint`` says how to fix it).
        BackendUnavailableError
            The library this transport needs is not installed.
        TransportError
            Any other failure to open.
        """
        if self._is_open:
            return
        self._open()
        self._is_open = True

    def close(self) -> None:
        """Close the device; closing a closed (or never opened) transport does nothing."""
        if not self._is_open:
            return
        # Marked closed first: a failing _close must not make the next close try again.
        self._is_open = False
        self._close()

    def read(self, size: int, timeout: float | None) -> bytes:
        """Read at most ``size`` bytes, waiting at most ``timeout`` seconds.

        Parameters
        ----------
        size
            Most bytes to return (>= 0).
        timeout
            Seconds to wait; ``None`` waits forever, ``0`` only takes what is there.

        Returns
        -------
        bytes
            The bytes read; ``b""`` if nothing arrived in time.

        Raises
        ------
        DeviceDisconnectedError
            The device went away.
        TransportError
            The transport is closed, or the read failed otherwise.
        """
        self._check_open()
        if size < 0:
            raise ValueError(f"size must be >= 0, not {size}")
        if timeout is not None and timeout < 0:
            raise ValueError(f"timeout must be >= 0 seconds or None, not {timeout}")
        if size == 0:
            return b""
        return self._read(size, timeout)

    def write(self, data: bytes, timeout: float | None = None) -> int:
        """Write ``data``, waiting at most ``timeout`` seconds for room; returns bytes written.

        Raises
        ------
        LfdTimeoutError
            The device did not take the data in time.
        DeviceDisconnectedError
            The device went away.
        TransportError
            The transport is closed, or the write failed otherwise.
        """
        self._check_open()
        if timeout is not None and timeout < 0:
            raise ValueError(f"timeout must be >= 0 seconds or None, not {timeout}")
        return self._write(bytes(data), timeout)

    def _check_open(self) -> None:
        if not self._is_open:
            raise TransportError(f"{self.address}: transport is not open", address=self.address)

    @abstractmethod
    def _open(self) -> None: ...

    @abstractmethod
    def _close(self) -> None: ...

    @abstractmethod
    def _read(self, size: int, timeout: float | None) -> bytes: ...

    @abstractmethod
    def _write(self, data: bytes, timeout: float | None) -> int: ...

    def __enter__(self) -> Self:
        self.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc_value: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()

    def __del__(self) -> None:
        # getattr: __init__ may have failed before _is_open existed.
        if getattr(self, "_is_open", False):
            warnings.warn(
                f"{type(self).__name__} for {self.address} was not closed",
                ResourceWarning,
                stacklevel=2,
                source=self,
            )
            # Nothing useful can be done with an error during garbage collection.
            with contextlib.suppress(Exception):
                self.close()

    def __repr__(self) -> str:
        state = "open" if self._is_open else "closed"
        return f"<{type(self).__name__} {self.address} {state}>"
