"""The systemd notification protocol (``sd_notify``), spoken directly over a datagram socket.

A service of ``Type=notify`` tells systemd when it is ready (``READY=1``), what it is doing
(``STATUS=...``), that it is alive (``WATCHDOG=1``, at least once per ``WatchdogSec``) and that
it is stopping (``STOPPING=1``). Each message is one datagram of newline-separated
``KEY=VALUE`` lines sent to the unix socket named by ``$NOTIFY_SOCKET``; a name starting with
``@`` is in the abstract namespace (the ``@`` becomes a NUL byte). No library is needed.

The watchdog is fed by :class:`Heartbeat`, which the kiosk's frame loop calls on every
iteration: it sends ``WATCHDOG=1`` at most every half of ``$WATCHDOG_USEC``. Because nothing
else sends it, a frame loop that hangs stops the pings and systemd restarts the service.

Public API
----------
- :class:`Notifier`: send messages (does nothing when ``$NOTIFY_SOCKET`` is unset).
- :class:`Heartbeat`: rate-limited ``WATCHDOG=1`` from loop progress.
- :func:`watchdog_interval`: half the watchdog timeout from the environment, seconds.

References
----------
- ``sd_notify(3)`` and ``sd_watchdog_enabled(3)`` (systemd 255 manual pages): the message
  keys, ``NOTIFY_SOCKET``, ``WATCHDOG_USEC``/``WATCHDOG_PID`` and the advice to ping at half
  the timeout.
- ``unix(7)``: abstract socket addresses (a leading NUL byte).
"""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Mapping

__all__ = ["Heartbeat", "Notifier", "watchdog_interval"]


def _socket_address(name: str) -> str | bytes:
    # unix(7): an abstract address starts with a NUL byte, which systemd writes as '@'.
    if name.startswith("@"):
        return b"\0" + name[1:].encode()
    return name


def watchdog_interval(environ: Mapping[str, str] | None = None) -> float | None:
    """How often to send ``WATCHDOG=1``: half of ``$WATCHDOG_USEC``, seconds.

    Parameters
    ----------
    environ
        The environment (default: ``os.environ``).

    Returns
    -------
    float or None
        None when no watchdog is asked for: ``WATCHDOG_USEC`` unset, not a positive integer,
        or ``WATCHDOG_PID`` set to another process (sd_watchdog_enabled(3)).
    """
    environ = os.environ if environ is None else environ
    text = environ.get("WATCHDOG_USEC", "")
    pid = environ.get("WATCHDOG_PID", "")
    if pid and pid != str(os.getpid()):
        return None
    try:
        microseconds = int(text)
    except ValueError:
        return None
    if microseconds <= 0:
        return None
    return microseconds / 2e6


class Notifier:
    """Messages to the service manager over ``$NOTIFY_SOCKET``.

    Parameters
    ----------
    socket_name
        The socket's path, or ``@name`` for an abstract one; default ``$NOTIFY_SOCKET``.
        Without one every method does nothing (the kiosk runs outside systemd).

    Notes
    -----
    Sending never raises: a service manager that went away must not stop the kiosk. The
    first failure is kept in :attr:`last_error` for diagnosis.
    """

    def __init__(self, socket_name: str | None = None) -> None:
        name = os.environ.get("NOTIFY_SOCKET", "") if socket_name is None else socket_name
        self.address: str | bytes | None = _socket_address(name) if name else None
        self.last_error: OSError | None = None
        self.sent = 0
        self._socket: socket.socket | None = None

    @property
    def enabled(self) -> bool:
        """Whether there is a socket to send to."""
        return self.address is not None

    def send(self, **fields: str | int) -> bool:
        """Send one datagram of ``KEY=VALUE`` lines (keys upper-cased).

        Returns
        -------
        bool
            True when the datagram was sent.
        """
        if self.address is None:
            return False
        message = "\n".join(f"{key.upper()}={value}" for key, value in fields.items())
        # A status line must stay one line: newlines would start new keys.
        message = message.replace("\r", " ")
        try:
            if self._socket is None:
                self._socket = socket.socket(
                    socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC
                )
            self._socket.sendto(message.encode(), self.address)
        except OSError as error:
            self.last_error = self.last_error or error
            return False
        self.sent += 1
        return True

    def ready(self, status: str | None = None) -> bool:
        """``READY=1`` (and a status)."""
        return self.send(READY=1, **({"STATUS": status} if status else {}))

    def status(self, text: str) -> bool:
        """``STATUS=text`` (one line)."""
        return self.send(STATUS=" ".join(text.split()))

    def watchdog(self) -> bool:
        """``WATCHDOG=1``."""
        return self.send(WATCHDOG=1)

    def stopping(self, status: str | None = None) -> bool:
        """``STOPPING=1`` (and a status)."""
        return self.send(STOPPING=1, **({"STATUS": status} if status else {}))

    def close(self) -> None:
        """Close the socket (idempotent)."""
        if self._socket is not None:
            self._socket.close()
            self._socket = None


class Heartbeat:
    """``WATCHDOG=1`` driven by the frame loop: call :meth:`beat` each time the loop advances.

    Parameters
    ----------
    notifier
        Where pings go.
    interval
        Seconds between pings; default :func:`watchdog_interval` (None: no watchdog, and
        :meth:`beat` does nothing).
    clock
        Monotonic clock, seconds (replaceable in tests).
    """

    def __init__(
        self,
        notifier: Notifier,
        interval: float | None = None,
        *,
        clock: object = time.monotonic,
    ) -> None:
        self.notifier = notifier
        self.interval = watchdog_interval() if interval is None else interval
        self._clock = clock
        self._last: float | None = None
        self.pings = 0

    def beat(self) -> bool:
        """Ping when at least :attr:`interval` has passed since the last ping.

        Returns
        -------
        bool
            Whether a ping was sent now.
        """
        if self.interval is None or not self.notifier.enabled:
            return False
        now = self._clock()  # type: ignore[operator]
        if self._last is not None and now - self._last < self.interval:
            return False
        self._last = now
        if self.notifier.watchdog():
            self.pings += 1
            return True
        return False
