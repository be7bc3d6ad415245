"""usb:// through pyusb, against a fake Gen1 panel on a pyusb test backend.

pyusb lets a caller pass ``backend=`` to ``usb.core.find`` (its own tests do this with
``_MyBackend``); :class:`FakeGen1UsbBackend` implements the ``IBackend`` calls a HID-class
driver makes, with the descriptor layout of a Looking Glass Gen1 (a composite device whose
interface 2 is HID with interrupt IN endpoint 0x84), and records every control transfer so a
test can check the exact setup packets the transport sends.
"""

from __future__ import annotations

import array
import errno
from collections import deque
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import pytest

from lfd.errors import (
    BackendUnavailableError,
    DeviceDisconnectedError,
    DeviceNotFoundError,
    LfdPermissionError,
    LfdTimeoutError,
    TransportError,
)
from lfd.transport import SupportsFeatureReports, UsbUrl, open_transport
from lfd.transport.usb_transport import UsbTransport, find_usb_backend, usb_error_to_lfd

GEN1_URL = "usb://04d8:ef7e"

usb_core = pytest.importorskip("usb.core")
usb_backend = pytest.importorskip("usb.backend")

GEN1_VID, GEN1_PID = 0x04D8, 0xEF7E
HID_INTERFACE = 2
IN_ENDPOINT = 0x84
PACKET_SIZE = 64  # wMaxPacketSize of every endpoint (USB full speed)
STRINGS = {1: "Microchip Technology Inc.", 2: "HoloPlay", 3: "LKG-TEST-0001"}


def _descriptor(**fields: Any) -> SimpleNamespace:
    return SimpleNamespace(extra_descriptors=b"", **fields)


@dataclass
class ControlTransfer:
    """One control transfer as the device saw it."""

    bmRequestType: int
    bRequest: int
    wValue: int
    wIndex: int
    data: bytes


@dataclass
class FakeDevice:
    """One fake device on the bus and its state."""

    serial: str = STRINGS[3]
    bus: int = 1
    address: int = 7
    kernel_driver_active: bool = True
    claimed: set[int] = field(default_factory=set)
    replies: deque[bytes] = field(default_factory=deque)
    controls: list[ControlTransfer] = field(default_factory=list)
    detaches: int = 0
    attaches: int = 0
    unplugged: bool = False
    deny_access: bool = False
    configuration: int = 1
    product: str = STRINGS[2]
    open_handles: int = 0


class FakeGen1UsbBackend(usb_backend.IBackend):
    """A pyusb backend whose bus holds fake Gen1 panels.

    A SET_REPORT(Feature) makes the device queue a 68-byte input report echoing the request
    header, as the panel's page-read reply does; GET_REPORT(Feature) returns the last one.
    """

    def __init__(self, devices: list[FakeDevice] | None = None) -> None:
        super().__init__()
        self.devices = [FakeDevice()] if devices is None else devices

    # -- descriptors
    def enumerate_devices(self) -> list[FakeDevice]:
        return list(self.devices)

    def get_device_descriptor(self, dev: FakeDevice) -> SimpleNamespace:
        return _descriptor(
            bLength=18, bDescriptorType=1, bcdUSB=0x0200, bDeviceClass=0xEF,
            bDeviceSubClass=2, bDeviceProtocol=1, bMaxPacketSize0=64, idVendor=GEN1_VID,
            idProduct=GEN1_PID, bcdDevice=0x0100, iManufacturer=1, iProduct=2,
            iSerialNumber=3, bNumConfigurations=1, address=dev.address, bus=dev.bus,
            port_number=2, port_numbers=(2,), speed=2,
        )  # fmt: skip

    def get_configuration_descriptor(self, dev: FakeDevice, config: int) -> SimpleNamespace:
        return _descriptor(
            bLength=9, bDescriptorType=2, wTotalLength=100, bNumInterfaces=3,
            bConfigurationValue=1, iConfiguration=0, bmAttributes=0x80, bMaxPower=50,
        )  # fmt: skip

    def get_interface_descriptor(
        self, dev: FakeDevice, intf: int, alt: int, config: int
    ) -> SimpleNamespace:
        if alt > 0:
            raise IndexError("one alternate setting per interface")  # ends pyusb's scan
        # Interfaces 0 and 1: CDC (as the "two additional interfaces"); 2: HID.
        interface_class, endpoints = {0: (0x02, 1), 1: (0x0A, 2), 2: (0x03, 2)}[intf]
        return _descriptor(
            bLength=9, bDescriptorType=4, bInterfaceNumber=intf, bAlternateSetting=0,
            bNumEndpoints=endpoints, bInterfaceClass=interface_class, bInterfaceSubClass=0,
            bInterfaceProtocol=0, iInterface=0,
        )  # fmt: skip

    def get_endpoint_descriptor(
        self, dev: FakeDevice, ep: int, intf: int, alt: int, config: int
    ) -> SimpleNamespace:
        address, attributes = {
            (0, 0): (0x81, 3),  # CDC notification, interrupt IN
            (1, 0): (0x82, 2),  # CDC data, bulk IN
            (1, 1): (0x02, 2),  # CDC data, bulk OUT
            (2, 0): (IN_ENDPOINT, 3),  # HID interrupt IN
            (2, 1): (0x04, 2),  # a bulk OUT: not an interrupt endpoint, must be ignored
        }[(intf, ep)]
        return _descriptor(
            bLength=7, bDescriptorType=5, bEndpointAddress=address, bmAttributes=attributes,
            wMaxPacketSize=PACKET_SIZE, bInterval=1, bRefresh=0, bSynchAddress=0,
        )  # fmt: skip

    # -- handles
    def open_device(self, dev: FakeDevice) -> FakeDevice:
        if dev.deny_access:
            raise usb_core.USBError("Access denied (insufficient permissions)", -3, errno.EACCES)
        self._check(dev)
        dev.open_handles += 1
        return dev

    def close_device(self, dev_handle: FakeDevice) -> None:
        dev_handle.open_handles -= 1

    def set_configuration(self, dev_handle: FakeDevice, config_value: int) -> None:
        dev_handle.configuration = config_value

    def get_configuration(self, dev_handle: FakeDevice) -> int:
        return dev_handle.configuration

    def claim_interface(self, dev_handle: FakeDevice, intf: int) -> None:
        self._check(dev_handle)
        if intf == HID_INTERFACE and dev_handle.kernel_driver_active:
            raise usb_core.USBError("Resource busy", -6, errno.EBUSY)
        dev_handle.claimed.add(intf)

    def release_interface(self, dev_handle: FakeDevice, intf: int) -> None:
        dev_handle.claimed.discard(intf)

    def is_kernel_driver_active(self, dev_handle: FakeDevice, intf: int) -> bool:
        return intf == HID_INTERFACE and dev_handle.kernel_driver_active

    def detach_kernel_driver(self, dev_handle: FakeDevice, intf: int) -> None:
        dev_handle.kernel_driver_active = False
        dev_handle.detaches += 1

    def attach_kernel_driver(self, dev_handle: FakeDevice, intf: int) -> None:
        dev_handle.kernel_driver_active = True
        dev_handle.attaches += 1

    # -- transfers
    def intr_read(
        self, dev_handle: FakeDevice, ep: int, intf: int, buff: array.array, timeout: int
    ) -> int:
        self._check(dev_handle)
        assert ep == IN_ENDPOINT and intf in dev_handle.claimed
        # A transfer collects packets until the buffer is full or a short packet ends it;
        # a packet that does not fit in what is left of the buffer is an overflow (libusb).
        if not dev_handle.replies:
            raise usb_core.USBTimeoutError("Operation timed out", -7, errno.ETIMEDOUT)
        filled = 0
        while dev_handle.replies and filled < len(buff):
            packet = dev_handle.replies[0]
            if len(packet) > len(buff) - filled:
                raise usb_core.USBError("Overflow", -8, errno.EOVERFLOW)
            dev_handle.replies.popleft()
            buff[filled : filled + len(packet)] = array.array("B", packet)
            filled += len(packet)
            if len(packet) < PACKET_SIZE:
                break
        return filled

    def ctrl_transfer(
        self,
        dev_handle: FakeDevice,
        bmRequestType: int,
        bRequest: int,
        wValue: int,
        wIndex: int,
        data: array.array,
        timeout: int,
    ) -> Any:
        self._check(dev_handle)
        if bmRequestType == 0x80 and bRequest == 0x06:  # GET_DESCRIPTOR (strings)
            return self._string_descriptor(dev_handle, wValue & 0xFF, data)
        dev_handle.controls.append(
            ControlTransfer(bmRequestType, bRequest, wValue, wIndex, bytes(data))
        )
        if bmRequestType == 0x21 and bRequest == 0x09:  # SET_REPORT
            payload = bytes(data)
            reply = b"\x00" + payload[:3] + bytes(range(64))  # 68 bytes: 64 + 4 on the wire
            dev_handle.replies.extend((reply[:PACKET_SIZE], reply[PACKET_SIZE:]))
            return len(payload)
        if bmRequestType == 0xA1 and bRequest == 0x01:  # GET_REPORT
            last = dev_handle.controls[-2].data if len(dev_handle.controls) > 1 else b""
            answer = (last + bytes(len(data)))[: len(data)]
            data[: len(answer)] = array.array("B", answer)
            return len(answer)
        raise usb_core.USBError("Pipe error", -9, errno.EPIPE)

    @staticmethod
    def _string_descriptor(dev: FakeDevice, index: int, data: array.array) -> int:
        if index == 0:
            raw = bytes([4, 3, 0x09, 0x04])  # LANGID en-US
        else:
            text = {2: dev.product, 3: dev.serial}.get(index, STRINGS[index])
            encoded = text.encode("utf-16-le")
            raw = bytes([2 + len(encoded), 3]) + encoded
        raw = raw[: len(data)]
        data[: len(raw)] = array.array("B", raw)
        return len(raw)

    @staticmethod
    def _check(dev: FakeDevice) -> None:
        if dev.unplugged:
            raise usb_core.USBError(
                "No such device (it may have been disconnected)", -4, errno.ENODEV
            )


@pytest.fixture
def fake_gen1_usb() -> FakeGen1UsbBackend:
    """A pyusb backend with one fake Gen1 panel (kernel HID driver bound to interface 2)."""
    return FakeGen1UsbBackend()


def page_request(page: int) -> bytes:
    """A Gen1 page read in hidapi form: report id 0, command 0, page (big-endian), 64 zeros."""
    return bytes([0x00, 0x00, page >> 8, page & 0xFF]) + bytes(64)


def test_open_detaches_kernel_driver_claims_hid_interface_and_reattaches_on_close(
    fake_gen1_usb: FakeGen1UsbBackend,
) -> None:
    device = fake_gen1_usb.devices[0]
    transport = open_transport(GEN1_URL, backend=fake_gen1_usb)
    try:
        assert transport.interface_number == HID_INTERFACE  # found by class, not told
        assert transport.kernel_driver_detached
        assert device.detaches == 1 and not device.kernel_driver_active
        assert HID_INTERFACE in device.claimed
    finally:
        transport.close()
    assert device.attaches == 1 and device.kernel_driver_active
    assert HID_INTERFACE not in device.claimed
    transport.close()  # closing twice is harmless and does not re-attach again
    assert device.attaches == 1


def test_feature_report_is_a_hid_set_report_with_report_id_zero_off_the_wire(
    fake_gen1_usb: FakeGen1UsbBackend,
) -> None:
    with open_transport(GEN1_URL, backend=fake_gen1_usb) as transport:
        assert isinstance(transport, SupportsFeatureReports)
        assert transport.send_feature_report(page_request(3)) == 68
        reply = transport.read(68, timeout=0.5)
    control = fake_gen1_usb.devices[0].controls[0]
    # dormon/3DApps: bmRequestType 0x21, bRequest 9, wValue 0x0300, wIndex 2, 67 bytes.
    assert (control.bmRequestType, control.bRequest, control.wValue, control.wIndex) == (
        0x21, 0x09, 0x0300, 2,
    )  # fmt: skip
    assert control.data == page_request(3)[1:] and len(control.data) == 67
    assert reply[:4] == b"\x00\x00\x00\x03" and len(reply) == 68


def test_get_feature_report_is_a_hid_get_report_and_returns_the_report_id_first(
    fake_gen1_usb: FakeGen1UsbBackend,
) -> None:
    with open_transport(GEN1_URL, backend=fake_gen1_usb) as transport:
        transport.send_feature_report(page_request(1))
        answer = transport.get_feature_report(0, 68)
    control = fake_gen1_usb.devices[0].controls[-1]
    assert (control.bmRequestType, control.bRequest, control.wValue, control.wIndex) == (
        0xA1, 0x01, 0x0300, 2,
    )  # fmt: skip
    assert len(control.data) == 67  # wLength: the report id byte is not on the wire
    assert answer[0] == 0 and answer[1:] == page_request(1)[1:]


def test_read_returns_a_whole_68_byte_report_and_times_out_with_empty_bytes(
    fake_gen1_usb: FakeGen1UsbBackend,
) -> None:
    with open_transport(GEN1_URL, backend=fake_gen1_usb) as transport:
        assert transport.read(68, timeout=0.01) == b""
        transport.send_feature_report(page_request(5))
        # 64 + 4 bytes on the bus, one transfer for the caller.
        assert transport.read(68, timeout=0.01) == b"\x00\x00\x00\x05" + bytes(range(64))
        assert transport.read(68, timeout=0.01) == b""


def test_a_short_read_takes_one_packet_and_cuts_it_without_overflowing(
    fake_gen1_usb: FakeGen1UsbBackend,
) -> None:
    with open_transport(GEN1_URL, backend=fake_gen1_usb) as transport:
        transport.send_feature_report(page_request(7))
        assert transport.read(4, timeout=0.01) == b"\x00\x00\x00\x07"  # rest of packet lost
        assert transport.read(68, timeout=0.01) == bytes(range(60, 64))  # the 4-byte packet


def test_unplugged_device_raises_disconnected_on_read_and_close_still_completes(
    fake_gen1_usb: FakeGen1UsbBackend,
) -> None:
    transport = open_transport(GEN1_URL, backend=fake_gen1_usb)
    fake_gen1_usb.devices[0].unplugged = True
    with pytest.raises(DeviceDisconnectedError):
        transport.read(68, timeout=0.1)
    with pytest.raises(DeviceDisconnectedError):
        transport.send_feature_report(page_request(0))
    transport.close()
    assert not transport.is_open


def test_permission_denied_on_open_is_lfd_permission_error_with_udev_hint() -> None:
    backend = FakeGen1UsbBackend([FakeDevice(deny_access=True)])
    with pytest.raises(LfdPermissionError) as caught:
        open_transport(GEN1_URL, backend=backend)
    assert "udevadm" in caught.value.hint and "/dev/bus/usb/001/007" in caught.value.hint


@pytest.fixture
def devices_kept_alive(monkeypatch: pytest.MonkeyPatch) -> list[Any]:
    """Every pyusb Device made during the test, referenced until it ends.

    pyusb closes a device's handle when the Device object is freed, so without this a
    handle lfd forgot to dispose would be closed by reference counting anyway and the
    handle counts below could not fail.
    """
    kept: list[Any] = []
    original = usb_core.Device.__init__

    def init(self: Any, *args: Any, **kwargs: Any) -> None:
        original(self, *args, **kwargs)
        kept.append(self)

    monkeypatch.setattr(usb_core.Device, "__init__", init)
    return kept


def test_url_options_select_the_device_by_serial_bus_address_and_interface(
    devices_kept_alive: list[Any],
) -> None:
    backend = FakeGen1UsbBackend(
        [FakeDevice(serial="A", bus=1, address=5), FakeDevice(serial="B", bus=2, address=9)]
    )
    with open_transport("usb://04d8:ef7e?serial=B", backend=backend):
        assert HID_INTERFACE in backend.devices[1].claimed
        assert not backend.devices[0].claimed
    with open_transport("usb://04d8:ef7e?bus=1&address=5", backend=backend):
        assert HID_INTERFACE in backend.devices[0].claimed
    with pytest.raises(DeviceNotFoundError, match="no USB device 04d8:ef7e"):
        open_transport("usb://04d8:ef7e?serial=C", backend=backend)
    with pytest.raises(DeviceNotFoundError, match="interfaces: 0, 1, 2"):
        open_transport("usb://04d8:ef7e?interface=5", backend=backend)
    # Interface 1 exists but has only bulk endpoints: nothing to read reports from.
    with pytest.raises(TransportError, match="no interrupt IN endpoint"):
        open_transport("usb://04d8:ef7e?interface=1", backend=backend)
    assert all(not device.claimed for device in backend.devices)
    # Every handle opened to read a serial, on the device taken or on the others, is closed.
    assert [device.open_handles for device in backend.devices] == [0, 0]
    assert devices_kept_alive  # the handles were closed by lfd, not by freeing the objects


def test_a_device_on_the_gen1_id_with_another_product_string_is_not_a_panel(
    devices_kept_alive: list[Any],
) -> None:
    other = FakeDevice(serial="X", bus=1, address=3, product="PICkit 3")
    backend = FakeGen1UsbBackend([other, FakeDevice(serial="A", bus=1, address=5)])
    found = UsbTransport.detect(backend=backend)
    assert [info.serial for info in found] == ["A"]
    assert other.open_handles == 0


def test_detect_with_a_backend_reports_constructor_ready_urls() -> None:
    backend = FakeGen1UsbBackend(
        [FakeDevice(serial="A", bus=1, address=5), FakeDevice(serial="A", bus=2, address=9)]
    )
    found = UsbTransport.detect(backend=backend)
    # Same serial twice: the URLs fall back to bus and address, which tell them apart.
    assert [str(info.url) for info in found] == [
        "usb://04d8:ef7e?bus=1&address=5",
        "usb://04d8:ef7e?bus=2&address=9",
    ]
    assert {(info.vid, info.pid, info.serial, info.product) for info in found} == {
        (GEN1_VID, GEN1_PID, "A", "HoloPlay")
    }
    only = UsbTransport.detect(backend=FakeGen1UsbBackend())
    assert only[0].url == UsbUrl(GEN1_VID, GEN1_PID, serial="LKG-TEST-0001")
    assert UsbTransport.detect(ids=[(0x1234, 0x5678)], backend=backend) == []


def test_detect_on_this_machine_returns_a_list_when_libusb_loads() -> None:
    try:
        find_usb_backend()
    except BackendUnavailableError as error:
        assert "libusb" in str(error)
        pytest.skip(f"no libusb here: {error}")
    assert isinstance(UsbTransport.detect(), list)


@pytest.mark.parametrize(
    ("code", "opening", "expected"),
    [
        (errno.EACCES, False, LfdPermissionError),
        (errno.EPERM, True, LfdPermissionError),
        (errno.ENODEV, False, DeviceDisconnectedError),
        (errno.ENODEV, True, DeviceNotFoundError),
        (errno.ETIMEDOUT, False, LfdTimeoutError),
        (errno.EPIPE, False, TransportError),
        (errno.EBUSY, True, TransportError),
        (None, False, TransportError),
    ],
)
def test_usb_error_mapping(code: int | None, opening: bool, expected: type) -> None:
    error = usb_core.USBError("libusb says no", -1, code)
    mapped = usb_error_to_lfd(error, GEN1_URL, device_node="/dev/bus/usb/001/002", opening=opening)
    assert type(mapped) is expected
    assert mapped.address == GEN1_URL and GEN1_URL in str(mapped)
    if expected is DeviceDisconnectedError:
        assert not isinstance(mapped, DeviceNotFoundError)
    if code == errno.EPIPE:
        assert "stalled" in str(mapped)  # a refused request, not an unplugged device


def test_missing_pyusb_is_backend_unavailable_with_pip_hint(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    for name in ("usb", "usb.core", "usb.util"):
        monkeypatch.setitem(__import__("sys").modules, name, None)
    with pytest.raises(BackendUnavailableError, match="pip install pyusb") as caught:
        UsbTransport(GEN1_URL)
    assert isinstance(caught.value, ImportError)
    with pytest.raises(BackendUnavailableError, match="pip install pyusb"):
        UsbTransport.detect()


def test_missing_libusb_lists_what_was_tried_and_names_the_apt_package(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import usb.backend.libusb0
    import usb.backend.libusb1
    import usb.backend.openusb

    for module in (usb.backend.libusb1, usb.backend.libusb0, usb.backend.openusb):
        monkeypatch.setattr(module, "get_backend", lambda find_library=None: None)
    with pytest.raises(BackendUnavailableError) as caught:
        find_usb_backend()
    message = str(caught.value)
    assert "apt-get install libusb-1.0-0" in message
    assert "system libusb-1.0" in message and "libusb-0.1" in message and "OpenUSB" in message
