"""``serial://``, ``loop://``, ``socket://``, ``rfc2217://``: serial ports through pyserial.

The port is opened with ``serial.serial_for_url``, so pyserial's URL handlers work as they
are: ``loop://`` echoes what is written (tests), ``socket://host:port`` is a raw TCP
connection (an emulator in another process, a ser2net bridge), ``rfc2217://`` a Telnet
COM-port server. Line settings come from the URL (``?baud=115200&parity=E``).

pyserial is imported when a port is opened or listed, never on ``import lfd.transport``.

Public API
----------
SerialTransport

References
----------
.. [1] pyserial, ``serial/__init__.py`` (``serial_for_url``), ``serial/serialposix.py``
   (read raises SerialException when the device vanished).
.. [2] python-can, ``can/interfaces/serial/serial_can.py`` (guarded import, error at use).
"""

from __future__ import annotations

import contextlib
import errno
from collections.abc import Iterable
from types import ModuleType
from typing import Any, ClassVar

from lfd.errors import (
    BackendUnavailableError,
    DeviceDisconnectedError,
    DeviceNotFoundError,
    LfdPermissionError,
    LfdTimeoutError,
    TransportError,
)
from lfd.transport.base import DeviceInfo, Transport
from lfd.transport.ids import KNOWN_SERIAL_IDS
from lfd.transport.url import SerialUrl, parse_device_url
from lfd.udev import permission_hint

__all__ = ["SerialTransport"]

_PYSERIAL_HINT = "pip install pyserial"


def _load_pyserial() -> ModuleType:
    # Imported here, not at module level, so a missing (or shadowed) pyserial only breaks
    # serial URLs, and tests can simulate its absence through sys.modules.
    try:
        import serial
    except ImportError as error:
        raise BackendUnavailableError(
            "serial", hint=_PYSERIAL_HINT, reason=f"pyserial is not installed ({error})"
        ) from error
    if not hasattr(serial, "serial_for_url"):
        # The unrelated PyPI package "serial" also installs a module named serial.
        raise BackendUnavailableError(
            "serial",
            hint=f"pip uninstall serial; {_PYSERIAL_HINT}",
            reason=f"the 'serial' module at {getattr(serial, '__file__', '?')} is not pyserial",
        )
    return serial


class SerialTransport(Transport):
    """A serial port (or pyserial URL) as a stream transport.

    Parameters
    ----------
    url
        A :class:`~lfd.transport.url.SerialUrl` (or its text).
    baudrate
        Overrides the URL's ``baud``.

    Notes
    -----
    :meth:`read` waits until ``size`` bytes arrived or ``timeout`` ran out (pyserial's
    semantics). ``write`` with a timeout raises :class:`~lfd.errors.LfdTimeoutError` when the
    port does not take the data in time.
    """

    SCHEMES: ClassVar[tuple[str, ...]] = SerialUrl.SCHEMES

    def __init__(self, url: SerialUrl | str, *, baudrate: int | None = None) -> None:
        parsed = parse_device_url(url)
        if not isinstance(parsed, SerialUrl):
            raise TypeError(f"SerialTransport takes a serial URL, not {parsed}")
        super().__init__(parsed)
        self._serial = _load_pyserial()
        self._baudrate = baudrate if baudrate is not None else parsed.baudrate
        self._port: Any = None

    @property
    def port(self) -> Any:
        """The underlying ``serial.Serial`` (or URL handler) object, once open."""
        return self._port

    @staticmethod
    def detect(ids: Iterable[tuple[int, int]] | None = None) -> list[DeviceInfo]:
        """List serial ports whose USB (vid, pid) is in ``ids``; never opens a port.

        Parameters
        ----------
        ids
            (vendor id, product id) pairs; default :data:`lfd.transport.ids.KNOWN_SERIAL_IDS`.

        Raises
        ------
        BackendUnavailableError
            pyserial is not installed.
        """
        _load_pyserial()
        from serial.tools import list_ports

        wanted = set(KNOWN_SERIAL_IDS if ids is None else ids)
        found = []
        for port in list_ports.comports():
            if port.vid is None or (port.vid, port.pid) not in wanted:
                continue
            found.append(
                DeviceInfo(
                    url=SerialUrl(port.device),
                    vid=port.vid,
                    pid=port.pid,
                    serial=port.serial_number,
                    product=port.product,
                    manufacturer=port.manufacturer,
                    transport="serial",
                )
            )
        return found

    def _settings(self) -> dict[str, Any]:
        url: SerialUrl = self.url  # type: ignore[assignment]
        settings: dict[str, Any] = {
            "baudrate": self._baudrate,
            "bytesize": url.bytesize,
            "parity": url.parity,
            "stopbits": (int(url.stopbits) if url.stopbits in (1.0, 2.0) else url.stopbits),
            "rtscts": url.rtscts,
            "xonxoff": url.xonxoff,
        }
        return {key: value for key, value in settings.items() if value is not None}

    def _open(self) -> None:
        serial = self._serial
        url: SerialUrl = self.url  # type: ignore[assignment]
        try:
            port = serial.serial_for_url(url.port, do_not_open=True, **self._settings())
            port.timeout = 0
            port.write_timeout = None
            port.open()
        except ValueError as error:
            # pyserial rejects settings (e.g. a baud rate the driver refuses) with ValueError.
            raise TransportError(f"{self.address}: {error}", address=self.address) from error
        except serial.SerialException as error:
            raise self._open_error(error) from error
        self._port = port

    def _open_error(self, error: Exception) -> Exception:
        url: SerialUrl = self.url  # type: ignore[assignment]
        code = getattr(error, "errno", None)
        if code == errno.EACCES:
            return LfdPermissionError(
                f"{self.address}: permission denied",
                address=self.address,
                hint=permission_hint(url.port, subsystem="tty"),
            )
        if code in (errno.ENOENT, errno.ENODEV, errno.ENXIO) or url.is_pyserial_url:
            # For socket:// and rfc2217:// a refused connection means nothing is there.
            return DeviceNotFoundError(f"{self.address}: {error}", address=self.address)
        return TransportError(f"{self.address}: {error}", address=self.address)

    def _close(self) -> None:
        port, self._port = self._port, None
        if port is not None:
            # The port may already be gone (unplugged); closing is still complete.
            with contextlib.suppress(self._serial.SerialException, OSError):
                port.close()

    def _read(self, size: int, timeout: float | None) -> bytes:
        port = self._port
        try:
            if port.timeout != timeout:
                port.timeout = timeout
            return bytes(port.read(size))
        except (self._serial.SerialException, OSError) as error:
            raise DeviceDisconnectedError(
                f"{self.address}: read failed: {error}", address=self.address
            ) from error

    def _write(self, data: bytes, timeout: float | None) -> int:
        port = self._port
        try:
            if port.write_timeout != timeout:
                port.write_timeout = timeout
            written = port.write(data)
        except self._serial.SerialTimeoutException as error:
            raise LfdTimeoutError(
                f"{self.address}: write timed out after {timeout} s",
                address=self.address,
                timeout=timeout,
            ) from error
        except (self._serial.SerialException, OSError) as error:
            raise DeviceDisconnectedError(
                f"{self.address}: write failed: {error}", address=self.address
            ) from error
        return len(data) if written is None else int(written)
