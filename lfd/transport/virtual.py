"""``virtual://NAME``: in-process devices, so a host and an emulated panel can talk in one process.

A name is bound to a *device object*, and a host opens the name like any other URL::

    attach_device("panel-1", emulated_panel)        # any object with write() and read()
    with open_transport("virtual://panel-1") as t:  # the host side
        t.write(b"...")
        reply = t.read(68, timeout=1.0)

The transport forwards ``write(data)``, ``read(size, timeout)`` and, when the device has
them, ``send_feature_report(data)`` / ``get_feature_report(report_id, size)`` to the device
(it is then a :class:`~lfd.transport.base.SupportsFeatureReports`). Every call into the
device holds one lock, so the device need not be thread-safe. ``read`` asks the device with
``timeout=0`` and polls it until something arrives or the host's timeout runs out: it returns
the first non-empty answer (one report, for an emulated HID panel), or ``b""``.

For a device written as a loop that reads requests and writes replies (a server), create a
:class:`VirtualChannel` instead: a pair of bounded byte queues whose device end you hold::

    channel = VirtualChannel.create("panel-2")
    # host: open_transport("virtual://panel-2").write(b"ping")
    request = channel.read(4, timeout=1.0)
    channel.write(b"pong")

Closing the channel (or :func:`detach_device`) makes the host's next read or write raise
:class:`~lfd.errors.DeviceDisconnectedError`, as unplugging a panel does. A name is opened by
one host transport at a time.

Public API
----------
VirtualDevice, VirtualTransport, VirtualFeatureTransport, VirtualChannel, attach_device,
detach_device, attached_device

References
----------
.. [1] python-can, ``can/interfaces/virtual.py`` (channels as a dict of queues under a lock).
.. [2] pyserial, ``serial/urlhandler/protocol_loop.py`` (a bounded in-process port).
"""

from __future__ import annotations

import threading
import time
import weakref
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol, Self

from lfd.errors import (
    DeviceDisconnectedError,
    DeviceNotFoundError,
    LfdError,
    LfdTimeoutError,
    TransportError,
)
from lfd.transport.base import DeviceInfo, Timeout, Transport
from lfd.transport.url import VirtualUrl, parse_device_url

__all__ = [
    "DEFAULT_CAPACITY",
    "VirtualChannel",
    "VirtualDevice",
    "VirtualFeatureTransport",
    "VirtualTransport",
    "attach_device",
    "attached_device",
    "detach_device",
]

#: Bytes each direction of a :class:`VirtualChannel` buffers before a writer waits.
DEFAULT_CAPACITY = 64 * 1024
# Pauses between polls of an attached device that has nothing yet: short at first, so a
# reply produced right away costs no latency, then longer, so a long wait costs little CPU.
_MIN_POLL_PAUSE = 0.0005
_MAX_POLL_PAUSE = 0.005


class VirtualDevice(Protocol):
    """What :func:`attach_device` accepts: ``read`` plus ``write`` and/or feature reports.

    A serial-style device has ``write(data) -> int`` and ``read(size, timeout) -> bytes``;
    a HID-style one has ``send_feature_report(data) -> int`` and ``read``, and may have
    ``write`` (output reports) and ``get_feature_report(report_id, size) -> bytes``.
    """

    def read(self, size: int, timeout: float | None) -> bytes:
        """Give the host at most ``size`` bytes, waiting at most ``timeout`` seconds."""
        ...


@dataclass(eq=False)
class _Attachment:
    # One binding of a name to a device; a new attach under the same name is a new object,
    # so a transport opened on the old one sees it as gone.
    name: str
    device: Any
    info: DeviceInfo
    # Serialises every call into the device: emulated firmware is not thread-safe.
    lock: threading.Lock = field(default_factory=threading.Lock)
    detached: bool = False
    # A weak reference: the registry must not keep a forgotten transport alive, or it would
    # never be collected (and warned about) and the name would stay busy forever.
    host: weakref.ref[VirtualTransport] | None = None


_attachments: dict[str, _Attachment] = {}
_attachments_lock = threading.Lock()


def attach_device(
    name: str,
    device: VirtualDevice,
    *,
    vid: int | None = None,
    pid: int | None = None,
    serial: str | None = None,
    product: str | None = None,
    manufacturer: str | None = None,
    replace: bool = False,
) -> VirtualUrl:
    """Bind ``virtual://name`` to ``device``.

    Parameters
    ----------
    name
        The channel name (letters, digits, ``.``, ``_``, ``-``).
    device
        An object with ``read(size, timeout) -> bytes`` and ``write(data) -> int`` and/or
        ``send_feature_report(data) -> int`` (optionally ``get_feature_report``).
    vid, pid, serial, product, manufacturer
        What discovery reports for it (:meth:`VirtualTransport.detect`), so an emulated panel
        can pass for a real one.
    replace
        Rebind a name that is already attached (the old device's host sees a disconnect).

    Returns
    -------
    VirtualUrl
        ``virtual://name``.

    Raises
    ------
    InvalidUrlError
        The name is not a valid channel name.
    TransportError
        The name is already attached and ``replace`` is False.
    TypeError
        ``device`` has no ``read``, or neither ``write`` nor ``send_feature_report``.
    """
    url = VirtualUrl(name)
    if not callable(getattr(device, "read", None)) or not (
        callable(getattr(device, "write", None))
        or callable(getattr(device, "send_feature_report", None))
    ):
        raise TypeError(
            "a virtual device needs read() and write() or send_feature_report(); "
            f"{type(device).__name__} lacks them"
        )
    info = DeviceInfo(url, vid, pid, serial, product, manufacturer, "virtual")
    with _attachments_lock:
        previous = _attachments.get(name)
        if previous is not None:
            if not replace:
                raise TransportError(f"{url} is already attached", address=str(url))
            previous.detached = True
        _attachments[name] = _Attachment(name, device, info)
    return url


def detach_device(name: str) -> None:
    """Unbind ``virtual://name``; its open host transport sees a disconnect.

    Raises
    ------
    DeviceNotFoundError
        Nothing is attached under ``name``.
    """
    with _attachments_lock:
        attachment = _attachments.pop(name, None)
    if attachment is None:
        raise DeviceNotFoundError(
            f"virtual://{name}: nothing attached", address=f"virtual://{name}"
        )
    attachment.detached = True


@contextmanager
def attached_device(name: str, device: VirtualDevice, **info: Any) -> Iterator[VirtualUrl]:
    """:func:`attach_device` for the duration of a ``with`` block, then detach.

    Examples
    --------
    >>> class Echo:
    ...     def __init__(self): self.pending = b""
    ...     def write(self, data): self.pending += data; return len(data)
    ...     def read(self, size, timeout):
    ...         data, self.pending = self.pending[:size], self.pending[size:]
    ...         return data
    >>> from lfd.transport import open_transport
    >>> with attached_device("doctest-echo", Echo()) as url, open_transport(url) as t:
    ...     t.write(b"hi"), t.read(2, timeout=0)
    (2, b'hi')
    """
    url = attach_device(name, device, **info)
    try:
        yield url
    finally:
        with _attachments_lock:
            attachment = _attachments.get(name)
            if attachment is not None and attachment.device is device:
                del _attachments[name]
                attachment.detached = True


class VirtualTransport(Transport):
    """The host end of ``virtual://name``; see the module docstring."""

    SCHEMES: ClassVar[tuple[str, ...]] = ("virtual",)

    def __init__(self, url: VirtualUrl | str) -> None:
        parsed = parse_device_url(url)
        if not isinstance(parsed, VirtualUrl):
            raise TypeError(f"VirtualTransport takes a virtual:// URL, not {parsed}")
        super().__init__(parsed)
        self._attachment: _Attachment | None = None

    @classmethod
    def from_url(cls, url: Any, **options: object) -> VirtualTransport:
        """The transport for ``url``: a :class:`VirtualFeatureTransport` when the device
        attached now has ``send_feature_report``."""
        parsed = parse_device_url(url)
        with _attachments_lock:
            attachment = _attachments.get(getattr(parsed, "name", ""))
        if attachment is not None and hasattr(attachment.device, "send_feature_report"):
            return VirtualFeatureTransport(parsed, **options)  # type: ignore[arg-type]
        return VirtualTransport(parsed, **options)  # type: ignore[arg-type]

    @staticmethod
    def detect() -> list[DeviceInfo]:
        """Every attached virtual device, with the ids and strings given to :func:`attach_device`."""
        with _attachments_lock:
            return [attachment.info for attachment in _attachments.values()]

    def _open(self) -> None:
        name = self.url.name  # type: ignore[attr-defined]
        with _attachments_lock:
            attachment = _attachments.get(name)
            if attachment is None:
                raise DeviceNotFoundError(
                    f"{self.address}: nothing attached (attach_device or VirtualChannel.create)",
                    address=self.address,
                )
            if attachment.host is not None and attachment.host() is not None:
                raise TransportError(
                    f"{self.address} is already open by another transport", address=self.address
                )
            attachment.host = weakref.ref(self)
        self._attachment = attachment

    def _close(self) -> None:
        attachment, self._attachment = self._attachment, None
        if attachment is not None:
            with _attachments_lock:
                attachment.host = None

    def _device(self) -> Any:
        attachment = self._attachment
        if attachment is None or attachment.detached:
            raise DeviceDisconnectedError(f"{self.address}: device detached", address=self.address)
        return attachment.device

    def _read(self, size: int, timeout: float | None) -> bytes:
        device = self._device()
        attachment = self._attachment
        assert attachment is not None
        if isinstance(device, _ChannelHostEnd):
            # Thread-safe queues that wait on their own: no lock, no polling.
            return device.read(size, timeout)
        # An attached object may answer at once with b"" (the emulators never wait), so poll
        # it with timeout=0 until the deadline, sleeping outside the lock between polls.
        deadline = Timeout(timeout)
        pause = _MIN_POLL_PAUSE
        while True:
            with self._forwarding("read"), attachment.lock:
                data = bytes(device.read(size, 0))
            if data or deadline.expired():
                return data
            left = deadline.time_left()
            time.sleep(pause if left is None else min(pause, left))
            pause = min(pause * 2, _MAX_POLL_PAUSE)
            device = self._device()

    def _write(self, data: bytes, timeout: float | None) -> int:
        device = self._device()
        assert self._attachment is not None
        if isinstance(device, _ChannelHostEnd):
            return device.write(data, timeout)
        if not hasattr(device, "write"):
            raise TransportError(
                f"{self.address}: the attached device takes feature reports, not writes",
                address=self.address,
            )
        with self._forwarding("write"), self._attachment.lock:
            return int(device.write(data))

    @contextmanager
    def _forwarding(self, operation: str) -> Iterator[None]:
        # lfd errors from the device pass as they are; an OSError becomes a TransportError.
        try:
            yield
        except LfdError:
            raise
        except OSError as error:
            raise TransportError(
                f"{self.address}: {operation} failed: {error}", address=self.address
            ) from error


class VirtualFeatureTransport(VirtualTransport):
    """A :class:`VirtualTransport` whose device takes HID feature reports."""

    def send_feature_report(self, data: bytes) -> int:
        """Forward a feature report (``data[0]`` is the report id) to the device."""
        self._check_open()
        device = self._device()
        assert self._attachment is not None
        with self._forwarding("send_feature_report"), self._attachment.lock:
            return int(device.send_feature_report(bytes(data)))

    def get_feature_report(self, report_id: int, size: int) -> bytes:
        """Ask the device for a feature report (report id first in the result).

        Raises
        ------
        TransportError
            The device has no ``get_feature_report``.
        """
        self._check_open()
        device = self._device()
        if not hasattr(device, "get_feature_report"):
            raise TransportError(
                f"{self.address}: the attached device does not answer get_feature_report",
                address=self.address,
            )
        assert self._attachment is not None
        with self._forwarding("get_feature_report"), self._attachment.lock:
            return bytes(device.get_feature_report(report_id, size))


class _ByteQueue:
    """A bounded FIFO of bytes with blocking, deadline-aware put and get."""

    def __init__(self, capacity: int) -> None:
        if capacity <= 0:
            raise ValueError(f"capacity must be positive, not {capacity}")
        self.capacity = capacity
        self._buffer = bytearray()
        self._closed = False
        self._changed = threading.Condition(threading.Lock())

    def close(self) -> None:
        with self._changed:
            self._closed = True
            self._changed.notify_all()

    @property
    def closed(self) -> bool:
        return self._closed

    def put(self, data: bytes, timeout: float | None) -> int:
        """Append all of ``data``; returns how much went in before the deadline."""
        deadline = Timeout(timeout)
        written = 0
        with self._changed:
            while written < len(data):
                if self._closed:
                    raise ConnectionError("the other end closed the channel")
                room = self.capacity - len(self._buffer)
                if room > 0:
                    chunk = data[written : written + room]
                    self._buffer += chunk
                    written += len(chunk)
                    self._changed.notify_all()
                    continue
                if deadline.expired():
                    break
                self._changed.wait(deadline.time_left())
        return written

    def get(self, size: int, timeout: float | None) -> bytes:
        """Take up to ``size`` bytes, waiting until there are ``size`` or the deadline passes.

        Raises ConnectionError once the queue is closed *and* empty.
        """
        deadline = Timeout(timeout)
        with self._changed:
            while len(self._buffer) < size and not self._closed and not deadline.expired():
                self._changed.wait(deadline.time_left())
            if not self._buffer and self._closed:
                raise ConnectionError("the other end closed the channel")
            data = bytes(self._buffer[:size])
            del self._buffer[:size]
            self._changed.notify_all()
            return data


class _ChannelHostEnd:
    # The object attached under the channel's name: what the host transport reads and writes.
    def __init__(self, to_device: _ByteQueue, to_host: _ByteQueue, address: str) -> None:
        self._to_device = to_device
        self._to_host = to_host
        self._address = address

    def write(self, data: bytes, timeout: float | None = None) -> int:
        try:
            written = self._to_device.put(data, timeout)
        except ConnectionError as error:
            raise DeviceDisconnectedError(
                f"{self._address}: {error}", address=self._address
            ) from None
        if written < len(data):
            raise LfdTimeoutError(
                f"{self._address}: device took {written} of {len(data)} bytes in {timeout} s",
                address=self._address,
                timeout=timeout,
            )
        return written

    def read(self, size: int, timeout: float | None) -> bytes:
        try:
            return self._to_host.get(size, timeout)
        except ConnectionError as error:
            raise DeviceDisconnectedError(
                f"{self._address}: {error}", address=self._address
            ) from None


class VirtualChannel:
    """The device end of ``virtual://name``: bounded byte queues to and from the host.

    Parameters
    ----------
    name
        The channel name; the host opens ``virtual://name``.
    capacity
        Bytes buffered in each direction before a writer waits.
    **info
        ``vid``, ``pid``, ``serial``, ``product``, ``manufacturer`` for discovery.

    Raises
    ------
    TransportError
        The name is already attached.
    """

    def __init__(self, name: str, *, capacity: int = DEFAULT_CAPACITY, **info: Any) -> None:
        self.url = VirtualUrl(name)
        self._to_device = _ByteQueue(capacity)
        self._to_host = _ByteQueue(capacity)
        self._host_end = _ChannelHostEnd(self._to_device, self._to_host, str(self.url))
        attach_device(name, self._host_end, **info)
        self._closed = False

    @classmethod
    def create(cls, name: str, *, capacity: int = DEFAULT_CAPACITY, **info: Any) -> Self:
        """Create the channel ``virtual://name`` and return its device end."""
        return cls(name, capacity=capacity, **info)

    @property
    def name(self) -> str:
        """The channel name."""
        return self.url.name

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` has run."""
        return self._closed

    def read(self, size: int, timeout: float | None) -> bytes:
        """Read what the host wrote: up to ``size`` bytes, waiting at most ``timeout`` seconds.

        Returns ``b""`` when nothing arrived in time.

        Raises
        ------
        TransportError
            The channel is closed.
        """
        if self._closed:
            raise TransportError(f"{self.url}: channel is closed", address=str(self.url))
        try:
            return self._to_device.get(size, timeout)
        except ConnectionError:
            raise TransportError(f"{self.url}: channel is closed", address=str(self.url)) from None

    def write(self, data: bytes, timeout: float | None = None) -> int:
        """Send bytes to the host; waits at most ``timeout`` seconds for room.

        Raises
        ------
        LfdTimeoutError
            The host did not read enough in time to make room for all of ``data``.
        TransportError
            The channel is closed.
        """
        if self._closed:
            raise TransportError(f"{self.url}: channel is closed", address=str(self.url))
        try:
            written = self._to_host.put(bytes(data), timeout)
        except ConnectionError:
            raise TransportError(f"{self.url}: channel is closed", address=str(self.url)) from None
        if written < len(data):
            raise LfdTimeoutError(
                f"{self.url}: host took {written} of {len(data)} bytes in {timeout} s",
                address=str(self.url),
                timeout=timeout,
            )
        return written

    def close(self) -> None:
        """Detach the channel; the host reads what is left, then sees a disconnect."""
        if self._closed:
            return
        self._closed = True
        self._to_host.close()
        self._to_device.close()
        with _attachments_lock:
            attachment = _attachments.get(self.name)
            if attachment is not None and attachment.device is self._host_end:
                del _attachments[self.name]
        # The host still drains buffered bytes: only mark detached via the closed queues.

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"<VirtualChannel {self.url} {'closed' if self._closed else 'open'}>"
