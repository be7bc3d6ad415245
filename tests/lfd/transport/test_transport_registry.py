"""The lazy registry, open_transport, detect_devices, and the Transport base contract."""

from __future__ import annotations

import json
import subprocess
import sys
import time
import uuid

import pytest

from lfd.errors import BackendUnavailableError, InvalidUrlError, TransportError
from lfd.transport import (
    DETECTORS,
    TRANSPORTS,
    DeviceInfo,
    Timeout,
    Transport,
    attached_device,
    detect_devices,
    get_transport_class,
    open_transport,
)
from lfd.transport.url import SCHEMES


def test_importing_lfd_transport_imports_no_hardware_library() -> None:
    probe = (
        "import sys, json, lfd.transport, lfd.udev; "
        "lfd.transport.parse_device_url('hid://04d8:ef7e'); "
        "print(json.dumps([m for m in ('hid', 'hidraw', 'usb', 'serial') if m in sys.modules]))"
    )
    result = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True, timeout=60
    )
    assert json.loads(result.stdout) == []


def test_every_byte_transport_scheme_is_registered_and_loads() -> None:
    assert set(TRANSPORTS) == set(SCHEMES) - {"file", "volume"}
    for scheme in TRANSPORTS:
        transport_class = get_transport_class(scheme)
        assert issubclass(transport_class, Transport)
        assert scheme in transport_class.SCHEMES


def test_unknown_scheme_in_the_registry_is_backend_unavailable() -> None:
    with pytest.raises(BackendUnavailableError, match="no backend for 'bluetooth'"):
        get_transport_class("bluetooth")


def test_a_backend_module_that_fails_to_import_is_backend_unavailable(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setitem(TRANSPORTS, "hid", ("lfd.transport.no_such_module", "HidTransport"))
    with pytest.raises(BackendUnavailableError, match="cannot import") as caught:
        get_transport_class("hid")
    assert isinstance(caught.value.__cause__, ImportError)


def test_calibration_urls_are_not_byte_transports() -> None:
    with pytest.raises(InvalidUrlError, match="read_calibration_file"):
        open_transport("file:///tmp/visual.json")
    with pytest.raises(InvalidUrlError, match="read_calibration_file"):
        open_transport("volume:///media/LKG")


def test_unknown_keyword_options_are_a_type_error() -> None:
    with pytest.raises(TypeError):
        open_transport("loop://", colour="red")


def test_with_block_opens_and_closes_and_a_closed_transport_refuses_io() -> None:
    pytest.importorskip("serial")
    transport = open_transport("loop://")
    with transport as same:
        assert same is transport and transport.is_open
    assert not transport.is_open
    transport.close()  # idempotent
    with pytest.raises(TransportError, match="not open"):
        transport.read(1, timeout=0)
    with pytest.raises(TransportError, match="not open"):
        transport.write(b"x")
    with transport:  # a closed transport reopens in a with block
        assert transport.is_open
    assert "loop://" in repr(transport) and "closed" in repr(transport)


def test_read_and_write_check_their_arguments() -> None:
    pytest.importorskip("serial")
    with open_transport("loop://") as transport:
        with pytest.raises(ValueError, match="size"):
            transport.read(-1, timeout=0)
        with pytest.raises(ValueError, match="timeout"):
            transport.read(1, timeout=-0.5)
        with pytest.raises(ValueError, match="timeout"):
            transport.write(b"x", timeout=-1)
        assert transport.read(0, timeout=None) == b""  # returns at once, never blocks


def test_timeout_helper_counts_down_on_the_monotonic_clock() -> None:
    deadline = Timeout(0.05)
    assert not deadline.expired() and not deadline.is_infinite and not deadline.is_non_blocking
    assert 0 < deadline.time_left() <= 0.05
    time.sleep(0.06)
    assert deadline.expired() and deadline.time_left() == 0.0
    assert Timeout(0).expired() and Timeout(0).is_non_blocking
    forever = Timeout(None)
    assert forever.is_infinite and not forever.expired() and forever.time_left() is None
    with pytest.raises(ValueError):
        Timeout(-1)


class _Echo:
    def __init__(self) -> None:
        self.pending = b""

    def write(self, data: bytes) -> int:
        self.pending += data
        return len(data)

    def read(self, size: int, timeout: float | None) -> bytes:
        data, self.pending = self.pending[:size], self.pending[size:]
        return data


def test_detect_devices_skips_unavailable_backends_and_lists_virtual_ones(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    for name in ("hid", "hidraw", "usb", "usb.core", "usb.util", "serial"):
        monkeypatch.setitem(sys.modules, name, None)
    name = f"panel-{uuid.uuid4().hex[:6]}"
    with attached_device(name, _Echo(), vid=0x04D8, pid=0xEF7E):
        found = detect_devices()
    assert all(isinstance(info, DeviceInfo) for info in found)
    mine = [info for info in found if str(info.url) == f"virtual://{name}"]
    assert [(info.vid, info.pid, info.transport) for info in mine] == [(0x04D8, 0xEF7E, "virtual")]


def test_detect_devices_with_the_real_libraries_returns_a_list() -> None:
    found = detect_devices(["hid", "usb", "serial", "volume"])
    assert isinstance(found, list)
    assert all(isinstance(info, DeviceInfo) for info in found)


def test_detect_devices_refuses_an_unknown_source() -> None:
    assert "volume" in DETECTORS
    with pytest.raises(BackendUnavailableError, match="no discovery source 'bluetooth'"):
        detect_devices(["bluetooth"])
