"""hid:// through hidapi: the parts that run without a panel, on the real library."""

from __future__ import annotations

import os
import pickle
import sys
import tempfile
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from firmware_protocols.looking_glass_hid import REPLY_SIZE, encode_read_page_request
from lfd.device.gen1 import read_gen1_calibration
from lfd.emulation import EmulatedGen1Panel
from lfd.errors import (
    BackendUnavailableError,
    DeviceDisconnectedError,
    DeviceNotFoundError,
    LfdPermissionError,
    LfdTimeoutError,
    ProtocolError,
    TransportError,
)
from lfd.profiles import load_template, profile_to_visual_json
from lfd.transport import HidUrl, hid_transport, open_transport, parse_device_url
from lfd.transport.hid_transport import (
    HidBackend,
    HidTransport,
    classify_hid_open_failure,
    default_hid_backend,
    hid_device_nodes,
)
from lfd.transport.ids import is_known_product
from tests.lfd.transport.fake_hidapi import FakeHidapi, FakeHidNode

pytest.importorskip("hid")

NOBODY = 65534


def test_detect_on_the_real_library_lists_every_device_of_the_ids_asked_for() -> None:
    import hid

    for backend in default_hid_backend():
        found = HidTransport.detect(backend=backend.value)
        assert all(info.transport == "hid" for info in found)
    # Every (vid, pid) on this machine's bus as the filter: one entry per distinct path
    # (less other products on a panel's id), each with a URL that parses back.
    entries = hid.enumerate(0, 0)
    everything = {(entry["vendor_id"], entry["product_id"]) for entry in entries}
    paths = {
        bytes(entry["path"])
        for entry in entries
        if is_known_product(entry["vendor_id"], entry["product_id"], entry["product_string"])
    }
    found = HidTransport.detect(ids=everything)
    assert len(found) == len(paths)
    for info in found:
        assert isinstance(info.url, HidUrl) and parse_device_url(str(info.url)) == info.url


def test_opening_an_absent_device_is_device_not_found() -> None:
    with pytest.raises(DeviceNotFoundError, match="no HID device 04d8:ef7e"):
        open_transport("hid://04d8:ef7e?serial=NOT-HERE")
    with pytest.raises(DeviceNotFoundError, match="no device node /dev/hidraw-lfd-absent"):
        open_transport("hid:///dev/hidraw-lfd-absent")


def test_default_backend_order_per_platform() -> None:
    assert default_hid_backend("linux") == [HidBackend.HIDRAW, HidBackend.LIBUSB]
    assert default_hid_backend("darwin") == [HidBackend.NATIVE]
    assert default_hid_backend("win32") == [HidBackend.NATIVE]
    assert HidBackend.HIDRAW.module_name == "hidraw" and HidBackend.LIBUSB.module_name == "hid"


def test_missing_hidapi_is_backend_unavailable_with_pip_hint(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setitem(sys.modules, "hid", None)
    monkeypatch.setitem(sys.modules, "hidraw", None)
    with pytest.raises(BackendUnavailableError, match="pip install hidapi") as caught:
        open_transport("hid://04d8:ef7e")
    assert isinstance(caught.value, ImportError)
    with pytest.raises(BackendUnavailableError, match="pip install hidapi"):
        HidTransport.detect()


def test_the_unrelated_hid_package_is_recognised(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "hid", types.ModuleType("hid"))
    with pytest.raises(BackendUnavailableError, match="pip uninstall hid"):
        HidTransport("hid://04d8:ef7e", backend="libusb")


def test_libusb_paths_map_to_usbfs_nodes_through_sysfs(tmp_path: Path) -> None:
    entry = tmp_path / "1-2.4"
    entry.mkdir()
    (entry / "busnum").write_text("1\n")
    (entry / "devnum").write_text("17\n")
    assert hid_device_nodes("1-2.4:1.0", sysfs_usb=tmp_path) == [Path("/dev/bus/usb/001/017")]
    assert hid_device_nodes("/dev/hidraw3") == [Path("/dev/hidraw3")]
    assert hid_device_nodes("9-9:1.0", sysfs_usb=tmp_path) == []
    assert hid_device_nodes("IOService:/AppleACPIPlatformExpert/XHC", sysfs_usb=tmp_path) == []
    assert hid_device_nodes("../1-2.4:1.0", sysfs_usb=tmp_path) == []


def _as_unprivileged(call: Callable[[], Any]) -> Any:
    """Run ``call`` as a user without root's access override (fork + setuid when root)."""
    if os.geteuid() != 0:
        return call()
    read_end, write_end = os.pipe()
    child = os.fork()
    if child == 0:  # pragma: no cover - runs in the child
        try:
            os.close(read_end)
            os.setgid(NOBODY)
            os.setuid(NOBODY)
            outcome = ("ok", call())
        except BaseException as error:  # everything goes back to the parent
            outcome = ("raised", error)
        with os.fdopen(write_end, "wb") as pipe:
            pickle.dump(outcome, pipe)
        os._exit(0)
    os.close(write_end)
    with os.fdopen(read_end, "rb") as pipe:
        kind, value = pickle.load(pipe)
    os.waitpid(child, 0)
    if kind == "raised":
        raise value
    return value


def test_an_inaccessible_node_is_a_permission_error_with_the_udev_rule() -> None:
    if not sys.platform.startswith("linux"):
        pytest.skip("device nodes and udev are Linux")
    # A world-traversable directory: the unprivileged check must see the node exist.
    directory = Path(tempfile.mkdtemp(prefix="lfd-hidraw-"))
    try:
        directory.chmod(0o755)
        node = directory / "hidraw7"
        node.write_bytes(b"")
        node.chmod(0o600)
        address = "hid:///dev/hidraw7"
        error = OSError("open failed")
        denied = _as_unprivileged(lambda: classify_hid_open_failure(address, error, [node]))
        assert isinstance(denied, LfdPermissionError)
        assert str(node) in denied.hint and "udevadm" in denied.hint
        node.chmod(0o666)
        busy = _as_unprivileged(lambda: classify_hid_open_failure(address, error, [node]))
        assert type(busy) is TransportError and "another program" in str(busy)
    finally:
        for child in directory.iterdir():
            child.unlink()
        directory.rmdir()


def test_a_missing_node_is_not_found_and_no_known_node_is_a_plain_transport_error(
    tmp_path: Path,
) -> None:
    error = OSError("open failed")
    gone = classify_hid_open_failure("hid:///dev/x", error, [tmp_path / "hidraw9"])
    assert isinstance(gone, DeviceNotFoundError)
    unknown = classify_hid_open_failure("hid://04d8:ef7e", error, [])
    assert type(unknown) is TransportError


# --------------------------------------------- HidTransport on a faithful fake of hidapi 0.15

PANEL_PATH = b"/dev/hidraw-lfd-fake0"


class FeatureEcho:
    """A device that queues each feature report back as an input report and keeps reports."""

    def __init__(self) -> None:
        self.pending: list[bytes] = []
        self.features: dict[int, bytes] = {3: bytes(range(1, 8))}

    def send_feature_report(self, data: bytes) -> int:
        self.pending.append(bytes(data))
        return len(data)

    def read(self, size: int, timeout: float | None = None) -> bytes:
        return self.pending.pop(0)[:size] if self.pending else b""

    def feature_report(self, report_id: int) -> bytes:
        return self.features[report_id]


def _fake(target: object, **node_fields: object) -> tuple[FakeHidapi, FakeHidNode]:
    node = FakeHidNode(PANEL_PATH, target, **node_fields)  # type: ignore[arg-type]
    return FakeHidapi([node]), node


def test_detect_takes_the_gen1_id_only_with_the_holoplay_product_string() -> None:
    panel = FakeHidNode(b"/dev/hidraw1", FeatureEcho(), serial_number="LKG-2K-01")
    other = FakeHidNode(b"/dev/hidraw2", FeatureEcho(), product_string="MCP2221 USB-I2C/UART")
    mouse = FakeHidNode(b"/dev/hidraw3", FeatureEcho(), vendor_id=0x046D, product_id=0xC077)
    hidapi = FakeHidapi([panel, other, mouse])
    found = HidTransport.detect(backend=hidapi)
    assert [(info.serial, info.product) for info in found] == [("LKG-2K-01", "HoloPlay")]
    assert str(found[0].url) == "hid://04d8:ef7e?serial=LKG-2K-01"
    # Another id asked for by the caller: listed, whatever its product.
    asked = HidTransport.detect(ids=[(0x046D, 0xC077)], backend=hidapi)
    assert [str(info.url) for info in asked] == ["hid://046d:c077?serial=C"]
    # Gen1 units all report serial "C": the path tells them apart.
    twins = FakeHidapi([FakeHidNode(b"/dev/hidraw4", None), FakeHidNode(b"/dev/hidraw5", None)])
    assert [str(i.url) for i in HidTransport.detect(backend=twins)] == [
        "hid:///dev/hidraw4",
        "hid:///dev/hidraw5",
    ]


def test_read_write_and_feature_reports_reach_the_device_in_hidapi_form() -> None:
    echo = FeatureEcho()
    hidapi, node = _fake(echo)
    with open_transport("hid://04d8:ef7e", backend=hidapi) as transport:
        assert transport.device_path == PANEL_PATH.decode() and node.open_count == 1
        request = encode_read_page_request(5)
        assert transport.send_feature_report(request) == len(request)
        # A timeout in seconds becomes hidapi's timeout_ms; the report comes back as bytes.
        assert transport.read(REPLY_SIZE, 0.25) == request[:REPLY_SIZE]
        assert node.calls[-1] == ("read", (REPLY_SIZE, 250, False))
        # Zero timeout: a poll in non-blocking mode (timeout_ms=0 would block), then back.
        assert transport.read(REPLY_SIZE, 0) == b""
        assert node.calls[-3:] == [
            ("set_nonblocking", 1),
            ("read", (REPLY_SIZE, 0, True)),
            ("set_nonblocking", 0),
        ]
        assert transport.write(b"\x00\x01\x02") == 3 and node.writes == [b"\x00\x01\x02"]
        assert transport.get_feature_report(3, 64) == bytes([3, 1, 2, 3, 4, 5, 6, 7])
        assert transport.get_feature_report(3, 4) == bytes([3, 1, 2, 3])
    assert node.open_count == 0


@pytest.mark.parametrize(
    ("operation", "hidapi_error", "expected", "words"),
    [
        (
            "read",
            "hid_read_timeout: unexpected poll error (device disconnected)",
            DeviceDisconnectedError,
            "went away",
        ),
        ("read", "Error reading from device: No such device", DeviceDisconnectedError, "away"),
        ("send_feature_report", "ioctl (SFEATURE): Broken pipe", ProtocolError, "refused"),
        ("get_feature_report", "LIBUSB_ERROR_TIMEOUT", LfdTimeoutError, "TIMEOUT"),
        ("write", "Connection timed out", LfdTimeoutError, "timed out"),
        ("write", "Input/output error", TransportError, "Input/output error"),
        (
            "read",
            "hid_read_timeout: Error reading from device: Input/output error",
            TransportError,
            "Input/output error",
        ),
    ],
)
def test_io_failures_are_classified_from_what_hidapi_says(
    operation: str, hidapi_error: str, expected: type, words: str
) -> None:
    hidapi, node = _fake(FeatureEcho())
    node.fail[operation] = hidapi_error
    calls = {
        "read": lambda t: t.read(REPLY_SIZE, 0.1),
        "write": lambda t: t.write(b"\x00\x01"),
        "send_feature_report": lambda t: t.send_feature_report(encode_read_page_request(0)),
        "get_feature_report": lambda t: t.get_feature_report(3, 8),
    }
    with (
        open_transport("hid://04d8:ef7e", backend=hidapi) as transport,
        pytest.raises(expected) as caught,
    ):
        calls[operation](transport)
    assert type(caught.value) is expected, caught.value
    message = str(caught.value)
    assert words in message and operation in message and "hid://04d8:ef7e" in message
    assert "\n" not in message


def test_a_device_node_that_vanished_is_disconnected_whatever_hidapi_says(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    node_file = tmp_path / "hidraw9"
    node_file.write_bytes(b"")
    # The node behind the fake path is a real file here (hidraw nodes live under /dev).
    monkeypatch.setattr(hid_transport, "hid_device_nodes", lambda path: [node_file])
    hidapi, node = _fake(FeatureEcho())
    with open_transport("hid://04d8:ef7e", backend=hidapi) as transport:
        node.fail["read"] = "Input/output error"
        node_file.unlink()
        with pytest.raises(DeviceDisconnectedError, match="went away"):
            transport.read(REPLY_SIZE, 0.1)


def test_a_gen1_calibration_reads_through_hid_transport_on_both_reply_framings() -> None:
    visual = profile_to_visual_json(load_template("lkg-8.9-gen1"))
    visual["serial"] = "LKG-2K-00042"
    for chunked in (False, True):
        panel = EmulatedGen1Panel(visual, chunked=chunked)
        hidapi, node = _fake(panel)
        with open_transport("hid://04d8:ef7e", backend=hidapi) as transport:
            calibration = read_gen1_calibration(transport)
        assert calibration == visual
        # No read ever blocked: every read had a timeout or ran in non-blocking mode.
        reads = [args for name, args in node.calls if name == "read"]
        assert reads and all(timeout_ms > 0 or nonblocking for _, timeout_ms, nonblocking in reads)
