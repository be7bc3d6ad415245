"""sd_notify over a real unix datagram socket the test opens (path and abstract namespace)."""

from __future__ import annotations

import os
import socket
from collections.abc import Iterator
from pathlib import Path

import pytest

from lfd.kiosk.notify import Heartbeat, Notifier, watchdog_interval


@pytest.fixture
def notify_socket(tmp_path: Path) -> Iterator[tuple[socket.socket, str]]:
    server = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    path = tmp_path / "notify"
    server.bind(str(path))
    server.settimeout(5)
    yield server, str(path)
    server.close()


def receive(server: socket.socket) -> dict[str, str]:
    data = server.recv(4096).decode()
    return dict(line.split("=", 1) for line in data.split("\n"))


def test_ready_status_watchdog_stopping_reach_the_socket(
    notify_socket: tuple[socket.socket, str],
) -> None:
    server, path = notify_socket
    notifier = Notifier(path)
    assert notifier.ready("playing Lobby")
    assert receive(server) == {"READY": "1", "STATUS": "playing Lobby"}
    assert notifier.status("monitor PANEL is gone;\nwaiting")
    assert receive(server) == {"STATUS": "monitor PANEL is gone; waiting"}
    assert notifier.watchdog()
    assert receive(server) == {"WATCHDOG": "1"}
    assert notifier.stopping("stopping: SIGTERM")
    assert receive(server) == {"STOPPING": "1", "STATUS": "stopping: SIGTERM"}
    notifier.close()


def test_abstract_namespace_socket() -> None:
    server = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    name = f"lfd-test-{os.getpid()}"
    server.bind(b"\0" + name.encode())
    server.settimeout(5)
    try:
        assert Notifier(f"@{name}").ready()
        assert receive(server) == {"READY": "1"}
    finally:
        server.close()


def test_no_socket_means_no_messages_and_a_dead_socket_never_raises(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("NOTIFY_SOCKET", raising=False)
    quiet = Notifier()
    assert not quiet.enabled and not quiet.ready()
    gone = Notifier(str(tmp_path / "nobody-listens"))
    assert gone.enabled and not gone.watchdog()
    assert isinstance(gone.last_error, OSError)


def test_watchdog_interval_is_half_of_watchdog_usec() -> None:
    pid = str(os.getpid())
    assert watchdog_interval({"WATCHDOG_USEC": "30000000"}) == 15.0
    assert watchdog_interval({"WATCHDOG_USEC": "2000000", "WATCHDOG_PID": pid}) == 1.0
    assert watchdog_interval({"WATCHDOG_USEC": "2000000", "WATCHDOG_PID": "1"}) is None
    assert watchdog_interval({"WATCHDOG_USEC": "soon"}) is None
    assert watchdog_interval({"WATCHDOG_USEC": "0"}) is None
    assert watchdog_interval({}) is None


def test_heartbeat_pings_at_its_cadence_only_when_the_loop_beats(
    notify_socket: tuple[socket.socket, str],
) -> None:
    server, path = notify_socket
    now = [100.0]
    heartbeat = Heartbeat(Notifier(path), 2.0, clock=lambda: now[0])
    sent = []
    # The loop beats every 0.25 s for 10 s: pings at 0, 2, 4, 6, 8, 10 s.
    for step in range(41):
        now[0] = 100.0 + step * 0.25
        if heartbeat.beat():
            sent.append(now[0] - 100.0)
    assert sent == [0.0, 2.0, 4.0, 6.0, 8.0, 10.0]
    assert heartbeat.pings == 6
    server.settimeout(0.5)
    assert [receive(server) for _ in sent] == [{"WATCHDOG": "1"}] * 6
    # A loop that stops beating sends nothing, however much time passes.
    now[0] += 60.0
    with pytest.raises(TimeoutError):
        server.recv(4096)


def test_heartbeat_without_a_watchdog_does_nothing(
    notify_socket: tuple[socket.socket, str], monkeypatch: pytest.MonkeyPatch
) -> None:
    _, path = notify_socket
    monkeypatch.delenv("WATCHDOG_USEC", raising=False)
    heartbeat = Heartbeat(Notifier(path))
    assert heartbeat.interval is None and not heartbeat.beat()
