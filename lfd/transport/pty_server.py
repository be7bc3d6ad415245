"""Serve a device object on a pseudo-terminal, so any serial program can talk to it.

:class:`PtyServer` opens a pty pair in raw mode and forwards bytes between the pty master and
a device object with ``write(data) -> int`` and ``read(size, timeout) -> bytes`` (an emulated
serial panel). Programs open the slave, :attr:`PtyServer.port_path` (``/dev/pts/N``), as a
serial port -- lfd itself through ``serial:///dev/pts/N``, or ``screen``, ``minicom``,
another language's serial library::

    with PtyServer(emulated_panel) as server:
        with open_transport(server.url) as port:
            port.write(b"...")

One thread forwards both directions and is the only caller of the device, so the device
needs no locking of its own. The server keeps its own descriptor of the slave open, so hosts
may close and reopen the port while it runs. POSIX only (``os.openpty``).

Public API
----------
PtyServer

References
----------
.. [1] Python ``pty``, ``tty`` and ``termios`` modules; ``openpty(3)``.
.. [2] pyserial, ``serial/serialposix.py`` (what the host side does with the slave).
"""

from __future__ import annotations

import logging
import os
import select
import threading
from typing import Any, Self

from lfd.errors import BackendUnavailableError
from lfd.transport.url import SerialUrl

__all__ = ["PtyServer"]

_log = logging.getLogger(__name__)
_MIN_IDLE_WAIT = 0.001


class PtyServer:
    """Forward bytes between a pseudo-terminal and a device object.

    Parameters
    ----------
    device
        An object with ``write(data: bytes) -> int`` and ``read(size, timeout) -> bytes``.
        It is called from one thread only, and ``read`` always with ``timeout=0``, so a
        device that never blocks (the emulators) and one that waits both work.
    max_idle_wait
        Longest pause, in seconds, between two looks at the device while nothing moves; the
        pause starts at 1 ms and doubles while idle, so replies come back within a
        millisecond or two when the host is busy.
    chunk_size
        Most bytes moved in one step.

    Raises
    ------
    BackendUnavailableError
        The platform has no pseudo-terminals (Windows).

    Attributes
    ----------
    error : BaseException | None
        What the device (or the pty) raised, if forwarding stopped because of it.
    """

    def __init__(self, device: Any, *, max_idle_wait: float = 0.02, chunk_size: int = 4096) -> None:
        if not hasattr(os, "openpty"):
            raise BackendUnavailableError(
                "pty",
                reason="this platform has no pseudo-terminals",
                hint="use virtual:// or socket://",
            )
        self.device = device
        self.max_idle_wait = max_idle_wait
        self.chunk_size = chunk_size
        self.error: BaseException | None = None
        self._master_fd: int | None = None
        self._slave_fd: int | None = None
        self._port_path: str | None = None
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def port_path(self) -> str:
        """The slave's device path (``/dev/pts/N``); valid once started."""
        if self._port_path is None:
            raise RuntimeError("PtyServer is not started")
        return self._port_path

    @property
    def url(self) -> SerialUrl:
        """``serial:///dev/pts/N``, for :func:`lfd.transport.open_transport`."""
        return SerialUrl(self.port_path)

    @property
    def running(self) -> bool:
        """Whether the forwarding thread is alive."""
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> Self:
        """Open the pty pair and start forwarding; starting a started server does nothing."""
        if self._thread is not None:
            return self
        import termios
        import tty

        master_fd, slave_fd = os.openpty()
        # Raw: no echo, no CR/LF translation, no signals -- bytes pass as they are.
        tty.setraw(slave_fd, termios.TCSANOW)
        os.set_blocking(master_fd, False)
        self._master_fd, self._slave_fd = master_fd, slave_fd
        self._port_path = os.ttyname(slave_fd)
        self._stopping.clear()
        self._thread = threading.Thread(
            target=self._forward, name=f"PtyServer {self._port_path}", daemon=True
        )
        self._thread.start()
        return self

    def stop(self, timeout: float = 2.0) -> None:
        """Stop forwarding and close the pty; an open host port then reads a disconnect.

        Stopping a stopped (or never started) server does nothing.
        """
        self._stopping.set()
        thread, self._thread = self._thread, None
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout)
        for attribute in ("_master_fd", "_slave_fd"):
            fd = getattr(self, attribute)
            if fd is not None:
                setattr(self, attribute, None)
                os.close(fd)

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, exc_type: type[BaseException] | None, *rest: object) -> None:
        self.stop()
        if exc_type is None and self.error is not None:
            raise self.error

    def _forward(self) -> None:
        master_fd = self._master_fd
        assert master_fd is not None
        to_host = b""
        idle_wait = _MIN_IDLE_WAIT
        while not self._stopping.is_set():
            try:
                readable, _, _ = select.select(
                    [master_fd], [master_fd] if to_host else [], [], idle_wait
                )
                moved = False
                if readable:
                    moved = self._host_to_device(master_fd)
                if not to_host:
                    to_host = bytes(self.device.read(self.chunk_size, 0))
                if to_host:
                    try:
                        written = os.write(master_fd, to_host)
                        to_host = to_host[written:]
                        moved = True
                    except BlockingIOError:
                        pass  # the host is not reading and the pty is full: wait for room
            except Exception as error:
                _log.error("PtyServer on %s stopped: %r", self._port_path, error)
                self.error = error
                return
            idle_wait = _MIN_IDLE_WAIT if moved else min(self.max_idle_wait, idle_wait * 2)

    def _host_to_device(self, master_fd: int) -> bool:
        try:
            data = os.read(master_fd, self.chunk_size)
        except BlockingIOError:
            return False
        except OSError:
            # EIO: no process has the slave open right now; wait for the next host.
            self._stopping.wait(self.max_idle_wait)
            return False
        while data:
            taken = self.device.write(data)
            data = data[taken:]
            if not taken:
                self._stopping.wait(self.max_idle_wait)  # device full: let it drain
                if self._stopping.is_set():
                    break
        return True

    def __repr__(self) -> str:
        state = "running" if self.running else "stopped"
        return f"<PtyServer {self._port_path or '(not started)'} {state}>"
