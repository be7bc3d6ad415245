"""PtyServer: a device object served on a pseudo-terminal, opened by pyserial as a real port."""

from __future__ import annotations

import os
import threading
import time

import pytest

from lfd.errors import DeviceDisconnectedError
from lfd.transport import PtyServer, SerialUrl, open_transport

pytest.importorskip("serial")
pytestmark = pytest.mark.skipif(not hasattr(os, "openpty"), reason="no pseudo-terminals")


class EchoDevice:
    """Gives back what it was given, never waiting (as the emulated panels do)."""

    def __init__(self) -> None:
        self.pending = bytearray()
        self.received = 0

    def write(self, data: bytes) -> int:
        self.pending += data
        self.received += len(data)
        return len(data)

    def read(self, size: int, timeout: float | None) -> bytes:
        data = bytes(self.pending[:size])
        del self.pending[:size]
        return data


class BrokenDevice(EchoDevice):
    def write(self, data: bytes) -> int:
        raise RuntimeError("firmware crashed")


def test_echo_round_trip_through_a_real_pty_and_pyserial() -> None:
    with PtyServer(EchoDevice()) as server:
        assert server.port_path.startswith("/dev/")
        assert server.url == SerialUrl(server.port_path)
        with open_transport(f"serial://{server.port_path}?baud=115200") as port:
            assert port.write(b"\x00\x01\r\n\xff") == 5  # raw: no CR/LF translation, no echo
            assert port.read(5, timeout=2.0) == b"\x00\x01\r\n\xff"
            assert port.read(1, timeout=0.05) == b""


def test_a_large_payload_passes_both_ways_without_loss() -> None:
    payload = bytes(range(256)) * 400  # 100 KiB, more than a pty buffer holds
    device = EchoDevice()
    with PtyServer(device) as server, open_transport(server.url) as port:
        received = bytearray()
        writer = threading.Thread(target=port.write, args=(payload,))
        writer.start()
        deadline = time.monotonic() + 20
        while len(received) < len(payload) and time.monotonic() < deadline:
            received += port.read(len(payload) - len(received), timeout=0.5)
        writer.join(5)
    assert bytes(received) == payload
    assert device.received == len(payload)


def test_hosts_can_close_and_reopen_the_port_while_the_server_runs() -> None:
    with PtyServer(EchoDevice()) as server:
        for round_number in range(3):
            with open_transport(server.url) as port:
                message = f"round {round_number}".encode()
                port.write(message)
                assert port.read(len(message), timeout=2.0) == message


def test_stopping_the_server_disconnects_an_open_host() -> None:
    server = PtyServer(EchoDevice()).start()
    port = open_transport(server.url)
    try:
        server.stop()
        assert not server.running
        with pytest.raises(DeviceDisconnectedError):
            port.read(1, timeout=1.0)
    finally:
        port.close()
    server.stop()  # stopping twice is harmless


def test_a_device_error_stops_forwarding_and_is_raised_when_the_block_exits() -> None:
    server = PtyServer(BrokenDevice())
    # Items of one with statement are entered in order: server.url exists once it started.
    with (
        pytest.raises(RuntimeError, match="firmware crashed"),
        server,
        open_transport(server.url) as port,
    ):
        port.write(b"x")
        deadline = time.monotonic() + 5
        while server.running and time.monotonic() < deadline:
            time.sleep(0.01)
    assert isinstance(server.error, RuntimeError)
    assert not server.running


def test_port_path_before_start_is_an_error() -> None:
    with pytest.raises(RuntimeError, match="not started"):
        _ = PtyServer(EchoDevice()).port_path
