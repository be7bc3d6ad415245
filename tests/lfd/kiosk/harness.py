"""Running ``lfd kiosk`` as a real subprocess under Xvfb, for the kiosk tests and the soak benchmark.

- :func:`small_profile`: a profile file for a small panel (the Portrait's lens, a tiny
  resolution), so llvmpipe and the tests stay fast.
- :func:`noise_png`: a native panel image of random pixels (every pixel checks 1:1 output).
- :class:`KioskProcess`: ``python -m lfd kiosk ...`` with its stderr lines collected on a
  thread; :meth:`KioskProcess.wait_for` waits for a log line, never forever.
- :func:`set_monitor`, :func:`remove_monitor`: ``xrandr --setmonitor/--delmonitor``.
- :class:`NotifyListener`: a real unix datagram socket standing in for systemd.
- :class:`RunQueueSampler`: how long a process's main thread waited for a CPU while it
  was ready to run (``/proc/PID/task/PID/schedstat``), so a wall-clock gap can leave out
  the time other jobs held the CPUs; :class:`KioskProcess` starts one (``run_queue``).
"""

from __future__ import annotations

import json
import os
import queue
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from tests.xvfb import VirtualMonitor, XvfbServer

REPO_ROOT = Path(__file__).resolve().parents[3]
#: Generous: Python start-up, numba and OpenCV imports on a loaded 2-core machine.
START_TIMEOUT_S = 60.0


def small_profile(
    folder: Path, width: int = 160, height: int = 120, serial: str = "TEST-K01"
) -> Path:
    """Write a profile file for a ``width`` x ``height`` panel with the Portrait's lens."""
    from lfd.profiles import load_template

    data = json.loads(load_template("lkg-portrait").to_json())
    data["panel"]["width"], data["panel"]["height"] = width, height
    data["identity"]["serial"] = serial
    path = folder / f"profile-{width}x{height}.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    return path


def noise(width: int, height: int, seed: int) -> NDArray[np.uint8]:
    """``(height, width, 3)`` uint8 random pixels."""
    return np.random.default_rng(seed).integers(0, 256, (height, width, 3), dtype=np.uint8)


def noise_png(path: Path, width: int, height: int, seed: int) -> NDArray[np.uint8]:
    """Write :func:`noise` as a PNG at ``path`` (atomically) and return the pixels."""
    from conversion.imageio import write_image

    image = noise(width, height, seed)
    temporary = path.with_name(f".{path.name}.tmp.png")
    write_image(temporary, image)
    os.replace(temporary, path)
    return image


def write_json_atomically(path: Path, data: object) -> None:
    """Replace ``path`` with ``data`` as JSON in one rename (as an editor that saves safely)."""
    temporary = path.with_name(f".{path.name}.tmp")
    temporary.write_text(json.dumps(data), encoding="utf-8")
    os.replace(temporary, path)


def xrandr(server: XvfbServer, *arguments: str) -> None:
    """Run ``xrandr ARGUMENTS`` against ``server`` (raises on failure)."""
    subprocess.run(
        ["xrandr", *arguments], env=server.env, check=True, capture_output=True, timeout=30
    )


def set_monitor(server: XvfbServer, monitor: VirtualMonitor) -> None:
    """Add (or move) an outputless RandR monitor."""
    xrandr(server, "--setmonitor", monitor.name, monitor.geometry(), "none")


def remove_monitor(server: XvfbServer, name: str) -> None:
    """Remove a RandR monitor, as unplugging its cable would."""
    xrandr(server, "--delmonitor", name)


class KioskProcess:
    """``python -m lfd kiosk ARGUMENTS`` (or ``python -m MODULE kiosk ...``) under ``env``,
    its stderr read line by line.

    Attributes
    ----------
    lines : list[str]
        Every stderr line so far, in order (``lfd kiosk: ...`` events and any errors).
    """

    def __init__(
        self, arguments: Sequence[str], env: dict[str, str], *, module: str = "lfd"
    ) -> None:
        # ``module``: what ``python -m`` runs; tests.lfd.kiosk.slow_open wraps the real CLI.
        self.process = subprocess.Popen(
            [sys.executable, "-m", module, "kiosk", *arguments],
            cwd=REPO_ROOT,
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.lines: list[str] = []
        self._queue: queue.Queue[str | None] = queue.Queue()
        self._reader = threading.Thread(target=self._pump, daemon=True)
        self._reader.start()
        self.run_queue = RunQueueSampler(self.process.pid)

    def _pump(self) -> None:
        assert self.process.stderr is not None
        for line in self.process.stderr:
            self._queue.put(line.rstrip("\n"))
        self._queue.put(None)

    def _drain(self, timeout: float) -> bool:
        """Move queued lines into :attr:`lines`; False once stderr has closed."""
        try:
            line = self._queue.get(timeout=timeout)
        except queue.Empty:
            return True
        if line is None:
            self._queue.put(None)
            return False
        self.lines.append(line)
        return True

    def wait_for(
        self, pattern: str, timeout: float = START_TIMEOUT_S, *, after: int = 0
    ) -> re.Match[str]:
        """The first line (from index ``after``) matching ``pattern``; AssertionError on timeout."""
        deadline = time.monotonic() + timeout
        seen = after
        while True:
            for line in self.lines[seen:]:
                match = re.search(pattern, line)
                if match:
                    return match
            seen = max(seen, len(self.lines))
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise AssertionError(f"no line matching {pattern!r} in {timeout} s: {self.lines}")
            if not self._drain(min(0.1, remaining)) and self.process.poll() is not None:
                for line in self.lines[seen:]:
                    if re.search(pattern, line):
                        return re.search(pattern, line)  # type: ignore[return-value]
                raise AssertionError(
                    f"kiosk exited ({self.process.returncode}) before {pattern!r}: {self.lines}"
                )

    def count(self, pattern: str) -> int:
        """How many lines so far match ``pattern``."""
        while self._queue.qsize() and self._drain(0):
            pass
        return sum(1 for line in self.lines if re.search(pattern, line))

    def terminate(self, timeout: float = 30.0) -> int:
        """SIGTERM, then wait; the exit status (kills it if it does not stop)."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
        try:
            status = self.process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait(timeout=10)
            raise AssertionError(f"the kiosk did not stop on SIGTERM: {self.lines}") from None
        while self._drain(0.2):
            pass
        return status

    def kill(self) -> None:
        """Kill it if still running (test clean-up)."""
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait(timeout=10)


class SerialPanel:
    """``lfd emulate serial`` in its own process, reached through a stable symbolic link.

    The link stands in for udev's ``/dev/serial/by-id/...`` name: :meth:`unplug` stops the
    emulator (its pty disappears, the link dangles), :meth:`plug` starts a new one and points
    the link at its new pty, as replugging a USB serial panel does.
    """

    def __init__(self, link: Path, profile: Path, serial: str | None = None) -> None:
        self.link, self.profile, self.serial = link, profile, serial
        self.process: subprocess.Popen[str] | None = None

    @property
    def url(self) -> str:
        return f"serial://{self.link}"

    def plug(self) -> None:
        arguments = ["emulate", "serial", "--profile", str(self.profile), "--seconds", "3600"]
        if self.serial:
            arguments += ["--serial", self.serial]
        self.process = subprocess.Popen(
            [sys.executable, "-m", "lfd", *arguments],
            cwd=REPO_ROOT,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        assert self.process.stdout is not None
        url = self.process.stdout.readline().strip()
        if not url.startswith("serial:///dev/"):
            self.unplug()
            raise AssertionError(f"lfd emulate serial printed {url!r}")
        temporary = self.link.with_name(f".{self.link.name}.new")
        temporary.unlink(missing_ok=True)
        temporary.symlink_to(url[len("serial://") :])
        os.replace(temporary, self.link)

    def unplug(self) -> None:
        if self.process is not None and self.process.poll() is None:
            self.process.terminate()
            self.process.wait(timeout=10)
        self.process = None


class NotifyListener:
    """A unix datagram socket standing in for systemd's ``$NOTIFY_SOCKET``."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.socket = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.socket.bind(str(path))
        self.messages: list[tuple[float, dict[str, str]]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        self.socket.settimeout(0.1)
        while not self._stop.is_set():
            try:
                data = self.socket.recv(65536)
            except TimeoutError:
                continue
            except OSError:
                return
            fields = dict(line.split("=", 1) for line in data.decode().split("\n") if "=" in line)
            self.messages.append((time.monotonic(), fields))

    def times(self, key: str) -> list[float]:
        """Arrival times of the messages carrying ``key``."""
        return [when for when, fields in self.messages if key in fields]

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.socket.close()


class RunQueueSampler:
    """Sample a thread's time spent waiting on the run queue (ready, no CPU free), on a
    daemon thread every :attr:`PERIOD_S`, until the thread is gone.

    ``/proc/PID/task/TID/schedstat`` holds three numbers: ns on a CPU, ns waiting on a
    run queue, time slices (Documentation/scheduler/sched-stats.rst, "/proc/<pid>/schedstat").
    Waiting on the run queue is the time other jobs took: a loop that does its work but
    is kept from the CPU, not a loop that stalls (that sleeps or blocks, and waits none).
    """

    PERIOD_S = 0.05

    def __init__(self, pid: int, tid: int | None = None) -> None:
        self.path = Path(f"/proc/{pid}/task/{tid or pid}/schedstat")
        self.samples: list[tuple[float, float]] = []  # (monotonic s, run-queue wait s)
        self._thread = threading.Thread(target=self._run, name="run-queue", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            try:
                fields = self.path.read_text().split()
            except OSError:  # the process ended
                return
            self.samples.append((time.monotonic(), int(fields[1]) / 1e9))
            time.sleep(self.PERIOD_S)

    def waited(self, start: float, end: float) -> float:
        """Seconds the thread waited for a CPU between two monotonic times (interpolated
        between samples; 0 outside them)."""
        if len(self.samples) < 2:
            return 0.0
        times = np.array([t for t, _ in self.samples])
        waits = np.array([w for _, w in self.samples])
        low, high = np.interp([start, end], times, waits)
        return float(max(0.0, high - low))
