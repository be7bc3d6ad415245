"""serial://, loop:// and socket:// through pyserial: real ports, a real TCP server."""

from __future__ import annotations

import errno
import socket
import threading
import time
from collections.abc import Iterator

import pytest

from lfd.errors import (
    BackendUnavailableError,
    DeviceDisconnectedError,
    DeviceNotFoundError,
    LfdPermissionError,
    TransportError,
)
from lfd.transport import SupportsFeatureReports, open_transport
from lfd.transport.serial_transport import SerialTransport

serial = pytest.importorskip("serial")


def test_loop_echoes_what_is_written() -> None:
    with open_transport("loop://") as port:
        assert port.write(b"\x02hello\x03") == 7
        assert port.read(7, timeout=1.0) == b"\x02hello\x03"
        assert not isinstance(port, SupportsFeatureReports)


def test_read_returns_empty_bytes_after_the_timeout_and_partial_data_when_short() -> None:
    with open_transport("loop://") as port:
        started = time.monotonic()
        assert port.read(4, timeout=0.1) == b""
        assert 0.08 <= time.monotonic() - started < 1.0
        port.write(b"ab")
        assert port.read(4, timeout=0.1) == b"ab"  # what arrived, when the timeout ran out
        assert port.read(4, timeout=0) == b""


def test_url_line_settings_and_keyword_options_reach_pyserial() -> None:
    with open_transport("loop://?baud=9600&parity=E&stopbits=2&bytesize=7") as port:
        assert (port.port.baudrate, port.port.parity, port.port.stopbits) == (9600, "E", 2)
        assert port.port.bytesize == 7
    with open_transport("loop://?baud=9600", baudrate=57600) as port:
        assert port.port.baudrate == 57600


@pytest.fixture
def tcp_echo_server() -> Iterator[tuple[int, threading.Event]]:
    """A one-connection TCP echo server on 127.0.0.1; set the event to hang up on the client."""
    listener = socket.create_server(("127.0.0.1", 0))
    hang_up = threading.Event()

    def serve() -> None:
        connection, _ = listener.accept()
        connection.settimeout(0.05)
        with connection:
            while not hang_up.is_set():
                try:
                    data = connection.recv(4096)
                except TimeoutError:
                    continue
                if not data:
                    return
                connection.sendall(data)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    yield listener.getsockname()[1], hang_up
    hang_up.set()
    listener.close()
    thread.join(2)


def test_socket_url_talks_to_a_tcp_server_and_sees_it_hang_up(
    tcp_echo_server: tuple[int, threading.Event],
) -> None:
    port_number, hang_up = tcp_echo_server
    with open_transport(f"socket://127.0.0.1:{port_number}") as port:
        port.write(b"ping")
        assert port.read(4, timeout=2.0) == b"ping"
        hang_up.set()
        with pytest.raises(DeviceDisconnectedError, match="socket disconnected"):
            deadline = time.monotonic() + 5
            while time.monotonic() < deadline:
                port.read(1, timeout=0.2)


def test_socket_url_with_nothing_listening_is_device_not_found() -> None:
    with socket.create_server(("127.0.0.1", 0)) as probe:
        free_port = probe.getsockname()[1]
    with pytest.raises(DeviceNotFoundError, match="Connection refused"):
        open_transport(f"socket://127.0.0.1:{free_port}")


def test_missing_device_path_is_device_not_found(tmp_path) -> None:
    with pytest.raises(DeviceNotFoundError) as caught:
        open_transport(f"serial://{tmp_path}/ttyNOPE")
    assert caught.value.address == f"serial://{tmp_path}/ttyNOPE"


def test_a_regular_file_is_not_a_serial_port(tmp_path) -> None:
    not_a_tty = tmp_path / "ttyFAKE"
    not_a_tty.write_bytes(b"")
    with pytest.raises(TransportError):
        open_transport(f"serial://{not_a_tty}")


def test_open_errors_map_by_errno() -> None:
    transport = SerialTransport("serial:///dev/ttyACM9")
    denied = transport._open_error(serial.SerialException(errno.EACCES, "could not open port"))
    assert isinstance(denied, LfdPermissionError) and "dialout" in denied.hint
    missing = transport._open_error(serial.SerialException(errno.ENOENT, "could not open port"))
    assert isinstance(missing, DeviceNotFoundError)
    busy = transport._open_error(serial.SerialException(errno.EBUSY, "could not open port"))
    assert type(busy) is TransportError


def test_detect_lists_only_ports_with_known_ids_and_returns_a_list() -> None:
    assert SerialTransport.detect() == []  # no serial panel has a published id yet
    from serial.tools import list_ports

    ports = [p for p in list_ports.comports() if p.vid is not None]
    wanted = [(p.vid, p.pid) for p in ports[:1]]
    found = SerialTransport.detect(ids=wanted)
    assert [info.url.port for info in found] == [p.device for p in ports[:1]]


def test_missing_pyserial_is_backend_unavailable_and_other_backends_still_work(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setitem(__import__("sys").modules, "serial", None)
    with pytest.raises(BackendUnavailableError, match="pip install pyserial"):
        open_transport("loop://")
    with pytest.raises(BackendUnavailableError, match="pip install pyserial"):
        SerialTransport.detect()
    from lfd.transport import VirtualChannel

    with VirtualChannel.create("still-works") as channel, open_transport(channel.url) as t:
        t.write(b"ok")
        assert channel.read(2, timeout=1) == b"ok"


def test_a_shadowing_serial_module_is_named_in_the_error(monkeypatch: pytest.MonkeyPatch) -> None:
    import types

    monkeypatch.setitem(__import__("sys").modules, "serial", types.ModuleType("serial"))
    with pytest.raises(BackendUnavailableError, match="pip uninstall serial"):
        SerialTransport("loop://")
