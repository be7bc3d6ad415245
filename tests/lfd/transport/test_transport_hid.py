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

from lfd.errors import (
    BackendUnavailableError,
    DeviceNotFoundError,
    LfdPermissionError,
    TransportError,
)
from lfd.transport import HidUrl, open_transport
from lfd.transport.hid_transport import (
    HidBackend,
    HidTransport,
    classify_hid_open_failure,
    default_hid_backend,
    hid_device_nodes,
)

pytest.importorskip("hid")

NOBODY = 65534


def test_detect_returns_a_list_with_each_backend() -> None:
    assert isinstance(HidTransport.detect(), list)
    for backend in default_hid_backend():
        found = HidTransport.detect(backend=backend.value)
        assert all(info.transport == "hid" for info in found)
    # With the whole bus as the filter, every entry still has a URL that opens it.
    for info in HidTransport.detect(ids=[]):
        assert isinstance(info.url, HidUrl)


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
