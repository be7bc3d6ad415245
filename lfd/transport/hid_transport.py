"""``hid://``: HID devices through hidapi (the cython ``hidapi`` package).

On Linux the ``hidapi`` wheel ships two modules: ``hidraw`` (the kernel's ``/dev/hidraw*``
nodes; the kernel driver stays bound, so a panel's buttons keep working as a joystick) and
``hid`` (libusb; it detaches the kernel driver). lfd prefers ``hidraw`` and falls back to
``hid``; elsewhere ``hid`` is the native backend (IOKit, hid.dll). A URL may choose:
``hid://04d8:ef7e?backend=libusb``.

When opening fails, lfd looks at the device nodes behind the device: a node that exists but
that this user may not read and write is an :class:`~lfd.errors.LfdPermissionError` whose
hint is the udev rule; no matching device at all is a :class:`~lfd.errors.DeviceNotFoundError`.

Public API
----------
HidTransport, HidBackend, default_hid_backend, hid_device_nodes, classify_hid_open_failure,
classify_hid_io_failure

References
----------
.. [1] cython-hidapi, ``hid.pyx`` (``device.open_path``, ``read(max_length, timeout_ms)``,
   feature reports with the report id first).
.. [2] lonetech/LookingGlass PRs #1, #2 (hidraw vs libusb, udev rules for both).
"""

from __future__ import annotations

import errno
import importlib
import os
import sys
from collections.abc import Iterable, Sequence
from enum import StrEnum
from pathlib import Path
from types import ModuleType
from typing import Any, ClassVar

from lfd.errors import (
    BackendUnavailableError,
    DeviceDisconnectedError,
    DeviceNotFoundError,
    LfdError,
    LfdPermissionError,
    LfdTimeoutError,
    ProtocolError,
    TransportError,
)
from lfd.transport.base import DeviceInfo, Transport
from lfd.transport.ids import KNOWN_HID_IDS, is_known_product
from lfd.transport.url import HidUrl, parse_device_url
from lfd.udev import permission_hint

__all__ = [
    "HidBackend",
    "HidTransport",
    "classify_hid_io_failure",
    "classify_hid_open_failure",
    "default_hid_backend",
    "hid_device_nodes",
]

_HIDAPI_HINT = "pip install hidapi"
_SYSFS_USB_DEVICES = Path("/sys/bus/usb/devices")


class HidBackend(StrEnum):
    """Which hidapi implementation opens the device (the ``backend=`` URL option)."""

    HIDRAW = "hidraw"
    LIBUSB = "libusb"
    NATIVE = "native"

    @property
    def module_name(self) -> str:
        """The Python module of the ``hidapi`` package that implements this backend."""
        return "hidraw" if self is HidBackend.HIDRAW else "hid"


def default_hid_backend(platform: str | None = None) -> list[HidBackend]:
    """The backends to try, in order, on ``platform`` (default ``sys.platform``).

    Linux: hidraw (keeps the kernel driver), then libusb. Elsewhere: native.
    """
    platform = sys.platform if platform is None else platform
    if platform.startswith("linux"):
        return [HidBackend.HIDRAW, HidBackend.LIBUSB]
    return [HidBackend.NATIVE]


def _load_hidapi(backend: str | HidBackend | ModuleType | None) -> tuple[ModuleType, str]:
    """Import the hidapi module for ``backend``; returns (module, backend name)."""
    if isinstance(backend, ModuleType) or (
        backend is not None and not isinstance(backend, str) and hasattr(backend, "device")
    ):
        # An injected module-like object (tests, custom builds): used as it is.
        return backend, getattr(backend, "__name__", "custom")  # type: ignore[return-value]
    candidates = default_hid_backend() if backend is None else [HidBackend(backend)]
    failures = []
    for candidate in candidates:
        try:
            module = importlib.import_module(candidate.module_name)
        except ImportError as error:
            failures.append(f"{candidate.value}: {error}")
            continue
        if not hasattr(module, "device") or not hasattr(module, "enumerate"):
            # The unrelated PyPI package "hid" also installs a module named hid.
            raise BackendUnavailableError(
                "hid",
                hint=f"pip uninstall hid; {_HIDAPI_HINT}",
                reason=f"the '{candidate.module_name}' module at "
                f"{getattr(module, '__file__', '?')} is not hidapi",
            )
        return module, candidate.value
    raise BackendUnavailableError(
        "hid",
        hint=_HIDAPI_HINT,
        reason="hidapi is not installed (tried " + "; ".join(failures) + ")",
    )


def hid_device_nodes(hidapi_path: str, *, sysfs_usb: Path = _SYSFS_USB_DEVICES) -> list[Path]:
    """The device nodes whose permissions decide whether ``hidapi_path`` can be opened.

    Parameters
    ----------
    hidapi_path
        A path as hidapi reports it: ``/dev/hidraw3`` (hidraw) or ``1-2.4:1.0`` (libusb:
        bus-ports:config.interface).
    sysfs_usb
        Where the kernel lists USB devices (a test may pass a fake tree).

    Returns
    -------
    list of Path
        ``[/dev/hidraw3]``, or ``[/dev/bus/usb/001/007]`` for a libusb path whose sysfs entry
        gives its bus and device number; ``[]`` when the path names no node (macOS, Windows).
    """
    if hidapi_path.startswith("/dev/"):
        return [Path(hidapi_path)]
    port_path = hidapi_path.split(":", 1)[0]
    if not port_path or "/" in port_path or port_path.startswith("."):
        return []
    entry = sysfs_usb / port_path
    try:
        bus = int((entry / "busnum").read_text().strip())
        device = int((entry / "devnum").read_text().strip())
    except (OSError, ValueError):
        return []
    return [Path(f"/dev/bus/usb/{bus:03d}/{device:03d}")]


def classify_hid_open_failure(
    address: str, error: BaseException, nodes: Sequence[Path]
) -> TransportError | DeviceNotFoundError:
    """Turn hidapi's bare ``OSError("open failed")`` into the error that says why.

    Parameters
    ----------
    address
        The device URL, for the message.
    error
        What hidapi raised.
    nodes
        The device nodes behind the device (:func:`hid_device_nodes`).

    Returns
    -------
    LfdPermissionError
        A node exists but this process may not read and write it (hint: the udev rule).
    DeviceNotFoundError
        Nodes were expected but none exists (the device went away, or a wrong path).
    TransportError
        Anything else (the device is held exclusively by another program, ...).
    """
    existing = [node for node in nodes if node.exists()]
    if nodes and not existing:
        missing = ", ".join(map(str, nodes))
        return DeviceNotFoundError(f"{address}: no device node {missing}", address=address)
    for node in existing:
        if not os.access(node, os.R_OK | os.W_OK):
            return LfdPermissionError(
                f"{address}: permission denied on {node}",
                address=address,
                hint=permission_hint(
                    str(node), subsystem="usb" if "bus/usb" in str(node) else "hidraw"
                ),
            )
    return TransportError(
        f"{address}: could not open the device ({error}); is another program using it?",
        address=address,
    )


#: Fragments of hidapi's error text (``hid_error()``) and of the OSError it raises, by what
#: they mean. hidraw: a poll error on an unplugged device reads "device disconnected", ioctls on
#: it fail with ENODEV; libusb: LIBUSB_ERROR_NO_DEVICE / _TIMEOUT / _PIPE (a stalled control
#: request: the device refused the report) and their strerror texts.
_DISCONNECTED_TEXTS = ("disconnect", "no such device", "enodev", "no_device", "not connected")
# Not a bare "timeout": hidraw prefixes every read error with "hid_read_timeout:".
_TIMEOUT_TEXTS = ("timed out", "error_timeout", "etimedout")
_REFUSED_TEXTS = ("broken pipe", "epipe", "error_pipe", "invalid argument", "einval", "overflow")


def classify_hid_io_failure(
    address: str,
    operation: str,
    error: BaseException,
    device_error: str = "",
    nodes: Sequence[Path] = (),
) -> LfdError:
    """Say why a read, write or feature report on an open HID device failed.

    hidapi reports every failure the same way (``IOError("read error")`` or a return of -1);
    the reason is in its error text and in whether the device node is still there.

    Parameters
    ----------
    address
        The device URL, for the message.
    operation
        ``read``, ``write``, ``send_feature_report`` or ``get_feature_report``.
    error
        What hidapi raised (or an OSError made from a -1 return).
    device_error
        hidapi's ``device.error()`` text at the time ("" when unavailable).
    nodes
        The device nodes that existed when the device was opened (:func:`hid_device_nodes`);
        all of them gone means unplugged.

    Returns
    -------
    DeviceDisconnectedError
        The node is gone or hidapi says the device is: unplugged.
    LfdTimeoutError
        The transfer timed out (libusb control transfers have a timeout).
    ProtocolError
        The device refused or could not take the report (a stalled request, a wrong size).
    TransportError
        Any other failure, with hidapi's words.
    """
    detail = "; ".join(text for text in (str(error), device_error) if text and text != "Success")
    message = f"{address}: {operation} failed: {detail or 'hidapi gave no reason'}"
    lowered = detail.lower()
    errno_value = getattr(error, "errno", None)
    gone = bool(nodes) and not any(node.exists() for node in nodes)
    if (
        gone
        or errno_value in (errno.ENODEV, errno.ENXIO, errno.ESHUTDOWN)
        or any(text in lowered for text in _DISCONNECTED_TEXTS)
    ):
        return DeviceDisconnectedError(message + " (the device went away)", address=address)
    if errno_value == errno.ETIMEDOUT or any(text in lowered for text in _TIMEOUT_TEXTS):
        return LfdTimeoutError(message, address=address)
    if errno_value in (errno.EPIPE, errno.EINVAL, errno.EOVERFLOW) or any(
        text in lowered for text in _REFUSED_TEXTS
    ):
        return ProtocolError(message + " (the device refused the report)", address=address)
    return TransportError(message, address=address)


def _text(value: object) -> str | None:
    return value if isinstance(value, str) and value else None


def _path_text(path: object) -> str:
    return path.decode("utf-8", "surrogateescape") if isinstance(path, bytes) else str(path)


class HidTransport(Transport):
    """A HID device through hidapi; a report transport with feature reports.

    Parameters
    ----------
    url
        A :class:`~lfd.transport.url.HidUrl` (or its text).
    backend
        ``"hidraw"``, ``"libusb"``, ``"native"``, or a hidapi-like module; overrides the
        URL's ``backend``; default :func:`default_hid_backend`.

    Raises
    ------
    BackendUnavailableError
        hidapi is not installed (at construction, before any device is touched).

    Notes
    -----
    :meth:`read` returns one input report. hidapi has no write timeout; ``write`` ignores
    ``timeout``. Writes and feature reports take the report id as their first byte.
    """

    SCHEMES: ClassVar[tuple[str, ...]] = ("hid",)

    def __init__(
        self, url: HidUrl | str, *, backend: str | HidBackend | ModuleType | None = None
    ) -> None:
        parsed = parse_device_url(url)
        if not isinstance(parsed, HidUrl):
            raise TypeError(f"HidTransport takes a hid:// URL, not {parsed}")
        super().__init__(parsed)
        self._hid, self.backend_name = _load_hidapi(
            backend if backend is not None else parsed.backend
        )
        self._device: Any = None
        self._path: bytes | None = None
        self._nodes: list[Path] = []

    @property
    def device_path(self) -> str | None:
        """The hidapi path of the open device (``/dev/hidraw3``), or None when closed."""
        return None if self._path is None else _path_text(self._path)

    @staticmethod
    def detect(
        ids: Iterable[tuple[int, int]] | None = None,
        *,
        backend: str | HidBackend | ModuleType | None = None,
    ) -> list[DeviceInfo]:
        """List HID devices whose (vid, pid) is in ``ids``; opens nothing.

        Parameters
        ----------
        ids
            (vendor id, product id) pairs; default :data:`lfd.transport.ids.KNOWN_HID_IDS`.
        backend
            As for :class:`HidTransport`; an explicit one is written into the URLs.

        Returns
        -------
        list of DeviceInfo
            One per device path. The URL names the serial when it tells devices apart
            (Gen1 panels all report "C"), else the device path. A device on a known id whose
            product string is not the panel's (:data:`lfd.transport.ids.KNOWN_PRODUCT_STRINGS`)
            is left out.

        Raises
        ------
        BackendUnavailableError
            hidapi is not installed.
        """
        hid, backend_name = _load_hidapi(backend)
        url_backend = backend_name if isinstance(backend, str) else None
        wanted = set(KNOWN_HID_IDS if ids is None else ids)
        entries = []
        seen_paths = set()
        for entry in hid.enumerate(0, 0):
            key = (entry.get("vendor_id"), entry.get("product_id"))
            path = _path_text(entry.get("path", b""))
            product = _text(entry.get("product_string"))
            if key in wanted and path not in seen_paths and is_known_product(*key, product):
                seen_paths.add(path)
                entries.append((entry, path))
        serial_counts: dict[tuple[Any, Any, str | None], int] = {}
        for entry, _ in entries:
            triple = (entry["vendor_id"], entry["product_id"], _text(entry.get("serial_number")))
            serial_counts[triple] = serial_counts.get(triple, 0) + 1
        found = []
        for entry, path in entries:
            vid, pid = entry["vendor_id"], entry["product_id"]
            serial = _text(entry.get("serial_number"))
            if serial is not None and serial_counts[(vid, pid, serial)] == 1:
                url = HidUrl(vid, pid, serial=serial, backend=url_backend)
            elif path.startswith("/"):
                url = HidUrl(path=path, backend=url_backend)
            else:
                url = HidUrl(vid, pid, path=path, backend=url_backend)
            found.append(
                DeviceInfo(
                    url=url,
                    vid=vid,
                    pid=pid,
                    serial=serial,
                    product=_text(entry.get("product_string")),
                    manufacturer=_text(entry.get("manufacturer_string")),
                    transport="hid",
                )
            )
        return found

    def _resolve_path(self) -> bytes:
        url: HidUrl = self.url  # type: ignore[assignment]
        if url.path is not None:
            return url.path.encode("utf-8", "surrogateescape")
        for entry in self._hid.enumerate(url.vid, url.pid):
            if url.serial is None or entry.get("serial_number") == url.serial:
                return bytes(entry["path"])
        serial = f" with serial {url.serial!r}" if url.serial else ""
        raise DeviceNotFoundError(
            f"{self.address}: no HID device {url.vid:04x}:{url.pid:04x}{serial} is attached",
            address=self.address,
        )

    def _open(self) -> None:
        path = self._resolve_path()
        device = self._hid.device()
        try:
            device.open_path(path)
        except OSError as error:
            nodes = hid_device_nodes(_path_text(path))
            raise classify_hid_open_failure(self.address, error, nodes) from error
        # The nodes are looked up now (once the device has left, sysfs no longer says which);
        # only those that exist can later be seen to vanish.
        self._device, self._path = device, path
        self._nodes = [node for node in hid_device_nodes(_path_text(path)) if node.exists()]

    def _close(self) -> None:
        device, self._device, self._path = self._device, None, None
        if device is not None:
            device.close()

    def _io_error(self, operation: str, error: BaseException) -> LfdError:
        return classify_hid_io_failure(
            self.address, operation, error, self._device_error_text(), self._nodes
        )

    def _device_error_text(self) -> str:
        # hidapi raises a bare IOError("read error") or returns -1; the reason is in
        # hid_error(), which cython-hidapi exposes as device.error() [1].
        device = self._device
        if device is None:
            return ""
        try:
            text = device.error()
        except (OSError, ValueError):
            return ""
        return text if isinstance(text, str) else ""

    def _read(self, size: int, timeout: float | None) -> bytes:
        device = self._device
        try:
            if timeout is None:
                data = device.read(size)  # blocking read
            elif timeout == 0:
                # hidapi's read only polls in non-blocking mode; timeout_ms=0 would block.
                device.set_nonblocking(1)
                try:
                    data = device.read(size)
                finally:
                    device.set_nonblocking(0)
            else:
                data = device.read(size, max(1, round(timeout * 1000)))
        except (OSError, ValueError) as error:
            raise self._io_error("read", error) from error
        return bytes(data)

    def _write(self, data: bytes, timeout: float | None) -> int:
        try:
            written = self._device.write(data)
        except (OSError, ValueError) as error:
            raise self._io_error("write", error) from error
        if written < 0:
            raise self._io_error("write", OSError(f"hid_write returned {written}"))
        return int(written)

    def send_feature_report(self, data: bytes) -> int:
        """Send a feature report; ``data[0]`` is the report id (0 if unnumbered).

        Raises
        ------
        DeviceDisconnectedError, LfdTimeoutError, ProtocolError, TransportError
            The device went away, timed out, refused the report, or failed otherwise
            (:func:`classify_hid_io_failure`).
        """
        self._check_open()
        try:
            sent = self._device.send_feature_report(bytes(data))
        except (OSError, ValueError) as error:
            raise self._io_error("send_feature_report", error) from error
        if sent < 0:
            raise self._io_error("send_feature_report", OSError(f"returned {sent}"))
        return int(sent)

    def get_feature_report(self, report_id: int, size: int) -> bytes:
        """Read a feature report of at most ``size`` bytes; the report id comes first.

        Raises
        ------
        DeviceDisconnectedError, LfdTimeoutError, ProtocolError, TransportError
            As for :meth:`send_feature_report`.
        """
        self._check_open()
        try:
            data = self._device.get_feature_report(report_id, size)
        except (OSError, ValueError) as error:
            raise self._io_error("get_feature_report", error) from error
        return bytes(data)
