"""``usb://``: a HID-class interface driven directly through libusb (pyusb).

For when hidapi is not an option, or to reproduce exactly what other Gen1 tools do
(``dormon/3DApps: holoCalibration.cpp``): find the device, detach the kernel driver from
the HID interface (and re-attach it on close), claim the interface, send feature reports as
HID-class SET_REPORT control transfers and read input reports from the interrupt IN endpoint.

=====================  ============  ========  ======================  ===========
Request                bmRequestType bRequest  wValue                  wIndex
=====================  ============  ========  ======================  ===========
SET_REPORT (feature)   0x21          0x09      ``(3 << 8) | report_id``  interface
GET_REPORT (feature)   0xA1          0x01      ``(3 << 8) | report_id``  interface
SET_REPORT (output)    0x21          0x09      ``(2 << 8) | report_id``  interface
=====================  ============  ========  ======================  ===========

Report ids follow hidapi: the first byte of the data is the report id; report id 0 means
"unnumbered" and is not sent on the wire (so a Gen1 page request is 68 bytes from the caller,
67 on the bus, as the panel expects).

libusb is found in this order (:func:`find_usb_backend`): the system libusb-1.0, the copy
bundled in the ``hidapi`` wheel, libusb-0.1, OpenUSB. Every opener takes ``backend=`` (a pyusb
``IBackend``) for other builds and for tests.

Public API
----------
UsbTransport, find_usb_backend, usb_error_to_lfd

References
----------
.. [1] USB Device Class Definition for HID 1.11, §7.2 (class-specific requests).
.. [2] pyusb, ``usb/core.py`` (``find``, ``USBError.errno``), ``usb/backend/libusb1.py``.
.. [3] dormon/3DApps, ``src/holoCalibration.cpp`` (interface 2, endpoint 0x84).
"""

from __future__ import annotations

import contextlib
import errno
import glob
import importlib
import os
from collections.abc import Callable, Iterable
from types import ModuleType
from typing import Any, ClassVar

from lfd.errors import (
    BackendUnavailableError,
    DeviceDisconnectedError,
    DeviceNotFoundError,
    LfdError,
    LfdPermissionError,
    LfdTimeoutError,
    TransportError,
)
from lfd.transport.base import DeviceInfo, Transport
from lfd.transport.ids import KNOWN_USB_IDS, is_known_product
from lfd.transport.url import UsbUrl, parse_device_url
from lfd.udev import permission_hint

__all__ = [
    "HID_GET_REPORT",
    "HID_REPORT_TYPE_FEATURE",
    "HID_REPORT_TYPE_OUTPUT",
    "HID_SET_REPORT",
    "UsbTransport",
    "find_usb_backend",
    "usb_error_to_lfd",
]

#: bmRequestType for class requests to an interface, host to device / device to host.
REQUEST_TYPE_CLASS_INTERFACE_OUT = 0x21
REQUEST_TYPE_CLASS_INTERFACE_IN = 0xA1
HID_GET_REPORT = 0x01
HID_SET_REPORT = 0x09
HID_REPORT_TYPE_OUTPUT = 2
HID_REPORT_TYPE_FEATURE = 3
_HID_INTERFACE_CLASS = 3
_ENDPOINT_TYPE_INTERRUPT = 3

_PYUSB_HINT = "pip install pyusb"
_LIBUSB_HINT = "apt-get install libusb-1.0-0 (macOS: brew install libusb; Windows: libusb-package)"


def _load_pyusb() -> ModuleType:
    try:
        import usb.core
        import usb.util
    except ImportError as error:
        raise BackendUnavailableError(
            "usb", hint=_PYUSB_HINT, reason=f"pyusb is not installed ({error})"
        ) from error
    return usb


def _bundled_libusb_paths() -> list[str]:
    # The Linux hidapi wheel vendors libusb-1.0 under site-packages/hidapi.libs (auditwheel).
    # That copy needs the vendored libudev beside it, which only loads through the hid
    # module's RPATH: importing hid first puts it in the process, then libusb loads.
    try:
        hid = importlib.import_module("hid")
    except ImportError:
        return []
    origin = getattr(hid, "__file__", None)
    if not origin:
        return []
    libs = os.path.join(os.path.dirname(origin), "hidapi.libs")
    return sorted(glob.glob(os.path.join(libs, "libusb-1*.so*")))


def find_usb_backend() -> Any:
    """Find a libusb for pyusb, trying libusb-1.0, hidapi's bundled copy, libusb-0.1, OpenUSB.

    Returns
    -------
    usb.backend.IBackend
        The first backend that loads.

    Raises
    ------
    BackendUnavailableError
        pyusb is missing, or none of the libraries loads (the message lists what was tried).
    """
    _load_pyusb()
    import usb.backend.libusb0
    import usb.backend.libusb1
    import usb.backend.openusb

    tried = []
    backend = usb.backend.libusb1.get_backend()
    if backend is not None:
        return backend
    tried.append("system libusb-1.0")
    for path in _bundled_libusb_paths():
        backend = usb.backend.libusb1.get_backend(find_library=lambda _name, path=path: path)
        if backend is not None:
            return backend
        tried.append(path)
    for name, module in (("libusb-0.1", usb.backend.libusb0), ("OpenUSB", usb.backend.openusb)):
        backend = module.get_backend()
        if backend is not None:
            return backend
        tried.append(name)
    raise BackendUnavailableError(
        "usb", hint=_LIBUSB_HINT, reason=f"pyusb found no libusb (tried {', '.join(tried)})"
    )


def usb_error_to_lfd(
    error: BaseException, address: str, *, device_node: str | None = None, opening: bool = False
) -> LfdError:
    """Map a pyusb error to the lfd error that says what happened.

    Parameters
    ----------
    error
        A ``usb.core.USBError`` (its ``errno`` is set by the libusb backends), or any
        exception with ``errno``.
    address
        The device URL, for the message.
    device_node
        ``/dev/bus/usb/BBB/DDD``, named in a permission hint.
    opening
        True while opening: a missing device is then "not found" rather than "disconnected".

    Returns
    -------
    LfdError
        ``LfdTimeoutError`` (ETIMEDOUT), ``LfdPermissionError`` (EACCES, EPERM) with the udev
        hint, ``DeviceNotFoundError`` (ENODEV while opening), ``DeviceDisconnectedError``
        (ENODEV, ENOENT, ESHUTDOWN later), else ``TransportError``. EPIPE is a stall: the
        device refused the request, which is a ``TransportError``, not a disconnect.
    """
    code = getattr(error, "errno", None)
    text = getattr(error, "strerror", None) or str(error)
    if code == errno.ETIMEDOUT:
        return LfdTimeoutError(f"{address}: {text}", address=address)
    if code in (errno.EACCES, errno.EPERM):
        return LfdPermissionError(
            f"{address}: {text}",
            address=address,
            hint=permission_hint(device_node, subsystem="usb"),
        )
    if code in (errno.ENODEV, errno.ENOENT, errno.ESHUTDOWN):
        if opening:
            return DeviceNotFoundError(f"{address}: {text}", address=address)
        return DeviceDisconnectedError(f"{address}: {text}", address=address)
    if code == errno.EBUSY:
        return TransportError(
            f"{address}: {text} (another program or kernel driver holds the interface)",
            address=address,
        )
    if code == errno.EPIPE:
        return TransportError(
            f"{address}: the device stalled the request ({text})", address=address
        )
    return TransportError(f"{address}: {text}", address=address)


def _device_node(device: Any) -> str | None:
    bus, address = getattr(device, "bus", None), getattr(device, "address", None)
    if bus is None or address is None:
        return None
    return f"/dev/bus/usb/{bus:03d}/{address:03d}"


def _read_string(usb: ModuleType, device: Any, index: int) -> str | None:
    # Reading a string needs the device open; without permission that fails, and discovery
    # still reports the device (without its strings) so the user gets the udev hint later.
    if not index:
        return None
    try:
        return usb.util.get_string(device, index) or None
    except (usb.core.USBError, ValueError, NotImplementedError):
        return None


class UsbTransport(Transport):
    """A HID-class USB interface through pyusb; a report transport with feature reports.

    Parameters
    ----------
    url
        A :class:`~lfd.transport.url.UsbUrl` (or its text).
    backend
        A pyusb backend (``usb.backend.IBackend``); default :func:`find_usb_backend`.
    control_timeout
        Seconds allowed for each control transfer (feature reports).

    Raises
    ------
    BackendUnavailableError
        pyusb or libusb is missing (at construction).
    """

    SCHEMES: ClassVar[tuple[str, ...]] = ("usb",)

    def __init__(
        self, url: UsbUrl | str, *, backend: Any = None, control_timeout: float = 1.0
    ) -> None:
        parsed = parse_device_url(url)
        if not isinstance(parsed, UsbUrl):
            raise TypeError(f"UsbTransport takes a usb:// URL, not {parsed}")
        super().__init__(parsed)
        self._usb = _load_pyusb()
        self._backend = backend if backend is not None else find_usb_backend()
        self._control_timeout_ms = max(1, round(control_timeout * 1000))
        self._device: Any = None
        self._interface_number: int | None = None
        self._in_endpoint: Any = None
        self._out_endpoint: Any = None
        self._reattach_kernel_driver = False

    @property
    def interface_number(self) -> int | None:
        """The claimed bInterfaceNumber, or None when closed."""
        return self._interface_number

    @property
    def kernel_driver_detached(self) -> bool:
        """Whether opening detached a kernel driver (re-attached by :meth:`close`)."""
        return self._reattach_kernel_driver

    @staticmethod
    def detect(
        ids: Iterable[tuple[int, int]] | None = None, *, backend: Any = None
    ) -> list[DeviceInfo]:
        """List USB devices whose (vid, pid) is in ``ids``.

        Strings (serial, product) are read where permissions allow and are None otherwise.

        Raises
        ------
        BackendUnavailableError
            pyusb or libusb is missing.
        """
        usb = _load_pyusb()
        backend = backend if backend is not None else find_usb_backend()
        wanted = set(KNOWN_USB_IDS if ids is None else ids)
        devices = list(
            usb.core.find(
                find_all=True,
                backend=backend,
                custom_match=lambda d: (d.idVendor, d.idProduct) in wanted,
            )
        )
        described = []
        for device in devices:
            serial = _read_string(usb, device, device.iSerialNumber)
            described.append((device, serial))
        triples = [(d.idVendor, d.idProduct, serial) for d, serial in described]
        found = []
        for device, serial in described:
            vid, pid = device.idVendor, device.idProduct
            product = _read_string(usb, device, device.iProduct)
            if not is_known_product(vid, pid, product):
                usb.util.dispose_resources(device)
                continue
            if serial is not None and triples.count((vid, pid, serial)) == 1:
                url = UsbUrl(vid, pid, serial=serial)
            else:
                url = UsbUrl(vid, pid, bus=device.bus, address=device.address)
            found.append(
                DeviceInfo(
                    url=url,
                    vid=vid,
                    pid=pid,
                    serial=serial,
                    product=product,
                    manufacturer=_read_string(usb, device, device.iManufacturer),
                    transport="usb",
                )
            )
            usb.util.dispose_resources(device)
        return found

    def _find_device(self) -> Any:
        usb = self._usb
        url: UsbUrl = self.url  # type: ignore[assignment]

        def matches(device: Any) -> bool:
            if url.bus is not None and device.bus != url.bus:
                return False
            if url.address is not None and device.address != url.address:
                return False
            if url.serial is None:
                return True
            try:
                if usb.util.get_string(device, device.iSerialNumber) == url.serial:
                    return True
                # Reading the serial opened a libusb handle on a device we do not take.
                usb.util.dispose_resources(device)
                return False
            except usb.core.USBError as error:
                usb.util.dispose_resources(device)
                raise usb_error_to_lfd(
                    error, self.address, device_node=_device_node(device), opening=True
                ) from error
            except ValueError as error:
                # pyusb's "The device has no langid": usually the string request was refused.
                usb.util.dispose_resources(device)
                node = _device_node(device)
                if node is not None and os.path.exists(node) and not os.access(node, os.W_OK):
                    raise LfdPermissionError(
                        f"{self.address}: cannot read the serial number of {node}",
                        address=self.address,
                        hint=permission_hint(node, subsystem="usb"),
                    ) from error
                raise TransportError(
                    f"{self.address}: cannot read the serial number: {error}", address=self.address
                ) from error

        device = usb.core.find(
            idVendor=url.vid, idProduct=url.pid, backend=self._backend, custom_match=matches
        )
        if device is None:
            raise DeviceNotFoundError(
                f"{self.address}: no USB device {url.vid:04x}:{url.pid:04x} matches",
                address=self.address,
            )
        return device

    def _select_interface(self, configuration: Any) -> Any:
        url: UsbUrl = self.url  # type: ignore[assignment]
        interfaces = [i for i in configuration if i.bAlternateSetting == 0]
        for interface in interfaces:
            if url.interface is None and interface.bInterfaceClass == _HID_INTERFACE_CLASS:
                return interface
            if url.interface is not None and interface.bInterfaceNumber == url.interface:
                return interface
        wanted = "a HID-class interface" if url.interface is None else f"interface {url.interface}"
        numbers = ", ".join(str(i.bInterfaceNumber) for i in interfaces) or "none"
        raise DeviceNotFoundError(
            f"{self.address}: the device has no {wanted} (interfaces: {numbers})",
            address=self.address,
        )

    def _open(self) -> None:
        usb = self._usb
        device = self._find_device()
        node = _device_node(device)
        number: int | None = None
        try:
            try:
                configuration = device.get_active_configuration()
            except usb.core.USBError as error:
                if error.errno is not None:
                    raise
                # pyusb says "Configuration not set" (no errno) for an unconfigured device.
                device.set_configuration()
                configuration = device.get_active_configuration()
            interface = self._select_interface(configuration)
            number = interface.bInterfaceNumber
            try:
                driver_active = device.is_kernel_driver_active(number)
            except NotImplementedError:
                driver_active = False  # macOS, Windows: nothing to detach
            if driver_active:
                device.detach_kernel_driver(number)
                self._reattach_kernel_driver = True
            usb.util.claim_interface(device, number)
        except usb.core.USBError as error:
            self._release(device, number)
            raise usb_error_to_lfd(error, self.address, device_node=node, opening=True) from error
        except BaseException:
            self._release(device, number)
            raise
        self._device, self._interface_number = device, number
        self._in_endpoint = self._endpoint(interface, usb.util.ENDPOINT_IN)
        self._out_endpoint = self._endpoint(interface, usb.util.ENDPOINT_OUT)
        if self._in_endpoint is None:
            self._close()
            raise TransportError(
                f"{self.address}: interface {number} has no interrupt IN endpoint",
                address=self.address,
            )

    def _endpoint(self, interface: Any, direction: int) -> Any:
        usb = self._usb
        for endpoint in interface:
            if (
                usb.util.endpoint_direction(endpoint.bEndpointAddress) == direction
                and usb.util.endpoint_type(endpoint.bmAttributes) == _ENDPOINT_TYPE_INTERRUPT
            ):
                return endpoint
        return None

    def _release(self, device: Any, number: int | None) -> None:
        # Best effort, in order: release the interface, give the kernel its driver back,
        # free pyusb's handle. A device that is already gone makes each step fail; the
        # transport is closed all the same.
        usb = self._usb
        if number is not None:
            with contextlib.suppress(usb.core.USBError, NotImplementedError):
                usb.util.release_interface(device, number)
        if self._reattach_kernel_driver and number is not None:
            with contextlib.suppress(usb.core.USBError, NotImplementedError):
                device.attach_kernel_driver(number)
        self._reattach_kernel_driver = False
        with contextlib.suppress(usb.core.USBError):
            usb.util.dispose_resources(device)

    def _close(self) -> None:
        device, number = self._device, self._interface_number
        self._device = self._interface_number = None
        self._in_endpoint = self._out_endpoint = None
        if device is not None:
            self._release(device, number)

    def _call(self, operation: Callable[[], Any]) -> Any:
        usb = self._usb
        try:
            return operation()
        except usb.core.USBError as error:
            raise usb_error_to_lfd(
                error, self.address, device_node=_device_node(self._device)
            ) from error

    @staticmethod
    def _timeout_ms(timeout: float | None) -> int:
        # libusb: 0 means "no timeout"; it has no poll, so a zero timeout waits 1 ms.
        if timeout is None:
            return 0
        return max(1, round(timeout * 1000))

    def _read(self, size: int, timeout: float | None) -> bytes:
        usb = self._usb
        endpoint = self._in_endpoint
        # Ask for at least one full packet: a shorter buffer makes libusb fail with an
        # overflow when the report is longer than size (hidapi truncates the same way).
        length = max(size, int(endpoint.wMaxPacketSize))
        try:
            data = self._device.read(endpoint.bEndpointAddress, length, self._timeout_ms(timeout))
        except usb.core.USBTimeoutError:
            return b""
        except usb.core.USBError as error:
            raise usb_error_to_lfd(
                error, self.address, device_node=_device_node(self._device)
            ) from error
        return bytes(data[:size])

    @staticmethod
    def _split_report(data: bytes) -> tuple[int, bytes, int]:
        # (report id, bytes on the wire, bytes not sent): report id 0 stays off the wire.
        if not data:
            raise ValueError("a report needs at least its report-id byte")
        report_id = data[0]
        return (0, data[1:], 1) if report_id == 0 else (report_id, data, 0)

    def _write(self, data: bytes, timeout: float | None) -> int:
        report_id, payload, skipped = self._split_report(data)
        if self._out_endpoint is not None:
            address = self._out_endpoint.bEndpointAddress
            sent = self._call(
                lambda: self._device.write(address, payload, self._timeout_ms(timeout))
            )
        else:
            sent = self._set_report(HID_REPORT_TYPE_OUTPUT, report_id, payload)
        return int(sent) + skipped

    def _set_report(self, report_type: int, report_id: int, payload: bytes) -> int:
        return self._call(
            lambda: self._device.ctrl_transfer(
                REQUEST_TYPE_CLASS_INTERFACE_OUT,
                HID_SET_REPORT,
                (report_type << 8) | report_id,
                self._interface_number,
                payload,
                self._control_timeout_ms,
            )
        )

    def send_feature_report(self, data: bytes) -> int:
        """SET_REPORT(Feature); ``data[0]`` is the report id. Returns bytes sent, id included.

        Raises
        ------
        TransportError
            The device stalled the request.
        DeviceDisconnectedError
            The device went away.
        """
        self._check_open()
        report_id, payload, skipped = self._split_report(bytes(data))
        return int(self._set_report(HID_REPORT_TYPE_FEATURE, report_id, payload)) + skipped

    def get_feature_report(self, report_id: int, size: int) -> bytes:
        """GET_REPORT(Feature) of at most ``size`` bytes; the result starts with the report id."""
        self._check_open()
        if not 0 <= report_id <= 255:
            raise ValueError(f"report id {report_id} is not a byte")
        length = size - 1 if report_id == 0 else size
        data = self._call(
            lambda: self._device.ctrl_transfer(
                REQUEST_TYPE_CLASS_INTERFACE_IN,
                HID_GET_REPORT,
                (HID_REPORT_TYPE_FEATURE << 8) | report_id,
                self._interface_number,
                max(0, length),
                self._control_timeout_ms,
            )
        )
        return (b"\x00" + bytes(data)) if report_id == 0 else bytes(data)
