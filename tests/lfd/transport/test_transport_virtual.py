"""virtual://: attached device objects and VirtualChannel queues, in one process."""

from __future__ import annotations

import gc
import threading
import time
import uuid
import warnings

import pytest

from lfd.errors import (
    DeviceDisconnectedError,
    DeviceNotFoundError,
    InvalidUrlError,
    LfdTimeoutError,
    TransportError,
)
from lfd.transport import (
    SupportsFeatureReports,
    VirtualChannel,
    VirtualUrl,
    attach_device,
    attached_device,
    detach_device,
    open_transport,
)
from lfd.transport.virtual import VirtualTransport


def unique(prefix: str) -> str:
    """A channel name no other test uses (the registry is process-wide)."""
    return f"{prefix}-{uuid.uuid4().hex[:8]}"


class EchoPanel:
    """A serial-style device: gives back what it was given, never waits."""

    def __init__(self) -> None:
        self.pending = bytearray()

    def write(self, data: bytes) -> int:
        self.pending += data
        return len(data)

    def read(self, size: int, timeout: float | None) -> bytes:
        data = bytes(self.pending[:size])
        del self.pending[:size]
        return data


class HidPanel(EchoPanel):
    """A HID-style device: a feature report queues one 68-byte input report."""

    def __init__(self) -> None:
        super().__init__()
        self.reports: list[bytes] = []

    def send_feature_report(self, data: bytes) -> int:
        self.reports.append(data)
        self.pending += b"\x00" + data[1:4] + bytes(64)
        return len(data)

    def read(self, size: int, timeout: float | None) -> bytes:
        # One report per read, as hidapi gives them.
        data = bytes(self.pending[: min(size, 68)])
        del self.pending[:68]
        return data


class ReportOnlyPanel:
    """Like the emulated Gen1: feature reports in, input reports out, no write()."""

    def __init__(self) -> None:
        self.replies: list[bytes] = []

    def send_feature_report(self, data: bytes) -> int:
        self.replies.append(b"\x00" + data[1:4] + bytes(64))
        return len(data)

    def read(self, size: int, timeout: float | None) -> bytes:
        return self.replies.pop(0)[:size] if self.replies else b""


class FeatureReadingPanel(HidPanel):
    def get_feature_report(self, report_id: int, size: int) -> bytes:
        return bytes([report_id]) + b"F" * (size - 1)


class DelayedPanel(EchoPanel):
    """Answers only some time after the request, as a slow firmware does."""

    def __init__(self, delay: float) -> None:
        super().__init__()
        self.delay = delay
        self.ready_at = float("inf")

    def write(self, data: bytes) -> int:
        self.ready_at = time.monotonic() + self.delay
        return super().write(data)

    def read(self, size: int, timeout: float | None) -> bytes:
        assert timeout == 0  # the transport polls; it never asks the device to wait
        return super().read(size, timeout) if time.monotonic() >= self.ready_at else b""


def test_attached_device_gets_writes_and_answers_reads() -> None:
    with attached_device(unique("echo"), EchoPanel()) as url, open_transport(url) as host:
        assert isinstance(host, VirtualTransport)
        assert host.write(b"hello") == 5
        assert host.read(5, timeout=0.5) == b"hello"
        assert not isinstance(host, SupportsFeatureReports)


def test_read_waits_for_a_slow_device_until_the_timeout_and_no_longer() -> None:
    with attached_device(unique("slow"), DelayedPanel(0.05)) as url, open_transport(url) as host:
        host.write(b"x")
        started = time.monotonic()
        assert host.read(1, timeout=2.0) == b"x"
        assert 0.04 <= time.monotonic() - started < 1.0
        started = time.monotonic()
        assert host.read(1, timeout=0.1) == b""
        assert 0.09 <= time.monotonic() - started < 1.0
        assert host.read(1, timeout=0) == b""


def test_feature_reports_are_forwarded_when_the_device_has_them() -> None:
    panel = HidPanel()
    with (
        attached_device(unique("hid"), panel, vid=0x04D8, pid=0xEF7E) as url,
        open_transport(url) as host,
    ):
        assert isinstance(host, SupportsFeatureReports)
        request = bytes([0, 0, 0, 2]) + bytes(64)
        assert host.send_feature_report(request) == 68
        assert panel.reports == [request]
        assert host.read(68, timeout=0.5)[:4] == b"\x00\x00\x00\x02"
        with pytest.raises(TransportError, match="does not answer get_feature_report"):
            host.get_feature_report(0, 68)
    with attached_device(unique("hid"), FeatureReadingPanel()) as url, open_transport(url) as host:
        assert host.get_feature_report(3, 4) == b"\x03FFF"


def test_a_device_with_only_feature_reports_and_read_can_be_attached() -> None:
    with attached_device(unique("gen1"), ReportOnlyPanel()) as url, open_transport(url) as host:
        assert isinstance(host, SupportsFeatureReports)
        host.send_feature_report(bytes([0, 0, 0, 9]) + bytes(64))
        assert host.read(68, timeout=0.5)[:4] == b"\x00\x00\x00\x09"
        with pytest.raises(TransportError, match="not writes"):
            host.write(b"\x00")


def test_channel_carries_bytes_both_ways_with_stream_semantics() -> None:
    with VirtualChannel.create(unique("chan")) as channel, open_transport(channel.url) as host:
        host.write(b"request")
        assert channel.read(7, timeout=1.0) == b"request"
        channel.write(b"rep")
        channel.write(b"ly")
        assert host.read(5, timeout=1.0) == b"reply"  # waits until all 5 bytes arrived
        started = time.monotonic()
        assert host.read(1, timeout=0.05) == b""
        assert time.monotonic() - started >= 0.04
        assert channel.read(1, timeout=0) == b""


def test_channel_read_waits_for_the_other_thread() -> None:
    with VirtualChannel.create(unique("thread")) as channel, open_transport(channel.url) as host:

        def device_loop() -> None:
            request = channel.read(4, timeout=2.0)
            channel.write(request[::-1])

        thread = threading.Thread(target=device_loop)
        thread.start()
        time.sleep(0.02)
        host.write(b"abcd")
        assert host.read(4, timeout=2.0) == b"dcba"
        thread.join(2)


def test_bounded_channel_times_out_a_writer_that_outruns_the_reader() -> None:
    with (
        VirtualChannel.create(unique("bounded"), capacity=8) as channel,
        open_transport(channel.url) as host,
    ):
        with pytest.raises(LfdTimeoutError, match="took 8 of 16 bytes"):
            host.write(bytes(16), timeout=0.05)
        assert channel.read(16, timeout=0) == bytes(8)
        with pytest.raises(LfdTimeoutError):
            channel.write(bytes(9), timeout=0.01)
        assert host.read(9, timeout=0) == bytes(8)


def test_bounded_channel_lets_a_large_write_through_while_the_reader_drains() -> None:
    payload = bytes(range(256)) * 64
    received = bytearray()
    with (
        VirtualChannel.create(unique("drain"), capacity=100) as channel,
        open_transport(channel.url) as host,
    ):

        def drain() -> None:
            while len(received) < len(payload):
                received.extend(channel.read(100, timeout=0.5))

        reader = threading.Thread(target=drain)
        reader.start()
        assert host.write(payload, timeout=5) == len(payload)
        reader.join(5)
    assert bytes(received) == payload


def test_closing_the_channel_lets_the_host_drain_then_disconnects_it() -> None:
    channel = VirtualChannel.create(unique("unplug"))
    host = open_transport(channel.url)
    channel.write(b"last words")
    channel.close()
    channel.close()  # twice is harmless
    assert host.read(10, timeout=0.1) == b"last words"
    with pytest.raises(DeviceDisconnectedError):
        host.read(1, timeout=0.1)
    with pytest.raises(DeviceDisconnectedError):
        host.write(b"x")
    host.close()
    with pytest.raises(TransportError, match="closed"):
        channel.read(1, timeout=0)


def test_detaching_disconnects_an_open_host_and_a_new_attach_is_a_new_device() -> None:
    name = unique("replug")
    attach_device(name, EchoPanel())
    host = open_transport(f"virtual://{name}")
    detach_device(name)
    with pytest.raises(DeviceDisconnectedError):
        host.write(b"x")
    host.close()
    with pytest.raises(DeviceNotFoundError):
        detach_device(name)
    with attached_device(name, EchoPanel()), open_transport(f"virtual://{name}") as again:
        again.write(b"y")
        assert again.read(1, timeout=0.5) == b"y"


def test_replace_rebinds_a_name_and_cuts_the_old_host() -> None:
    name = unique("replace")
    attach_device(name, EchoPanel())
    old_host = open_transport(f"virtual://{name}")
    with pytest.raises(TransportError, match="already attached"):
        attach_device(name, EchoPanel())
    attach_device(name, EchoPanel(), replace=True)
    with pytest.raises(DeviceDisconnectedError):
        old_host.read(1, timeout=0)
    old_host.close()
    detach_device(name)


def test_unknown_name_is_not_found_and_a_name_opens_once_at_a_time() -> None:
    with pytest.raises(DeviceNotFoundError, match="nothing attached"):
        open_transport(f"virtual://{unique('absent')}")
    with attached_device(unique("busy"), EchoPanel()) as url:
        first = open_transport(url)
        with pytest.raises(TransportError, match="already open"):
            open_transport(url)
        first.close()
        first.close()
        open_transport(url).close()  # free again after close


def test_attach_checks_the_name_and_the_device() -> None:
    with pytest.raises(InvalidUrlError):
        attach_device("not a name", EchoPanel())
    with pytest.raises(TypeError, match="needs read"):
        attach_device(unique("bad"), object())  # type: ignore[arg-type]


def test_detect_lists_attached_devices_with_their_ids() -> None:
    name = unique("listed")
    with attached_device(name, HidPanel(), vid=0x04D8, pid=0xEF7E, serial="C", product="HoloPlay"):
        infos = [info for info in VirtualTransport.detect() if info.url == VirtualUrl(name)]
    assert [(i.vid, i.pid, i.serial, i.product, i.transport) for i in infos] == [
        (0x04D8, 0xEF7E, "C", "HoloPlay", "virtual")
    ]
    assert all(info.url != VirtualUrl(name) for info in VirtualTransport.detect())


def test_errors_raised_by_the_device_pass_through_and_os_errors_become_transport_errors() -> None:
    class Unplugged(EchoPanel):
        def read(self, size: int, timeout: float | None) -> bytes:
            raise DeviceDisconnectedError("emulated unplug", address="emulated")

        def write(self, data: bytes) -> int:
            raise OSError("short circuit")

    with attached_device(unique("faulty"), Unplugged()) as url, open_transport(url) as host:
        with pytest.raises(DeviceDisconnectedError, match="emulated unplug"):
            host.read(1, timeout=0.1)
        with pytest.raises(TransportError, match="short circuit"):
            host.write(b"x")


def test_a_transport_left_open_warns_when_collected() -> None:
    with attached_device(unique("leak"), EchoPanel()) as url:
        host = open_transport(url)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            del host
            gc.collect()
        assert any(issubclass(w.category, ResourceWarning) for w in caught)
        open_transport(url).close()  # the collected transport released the name
