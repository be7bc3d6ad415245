"""The emulated cable: counts bytes and drops the connection when an ``unplug`` fault says so."""

from __future__ import annotations

from lfd.emulation.faults import FaultInjector, FaultKind
from lfd.errors import DeviceDisconnectedError

__all__ = ["EmulatedLink"]


class EmulatedLink:
    """Connection state shared by the emulators.

    Parameters
    ----------
    injector
        The device's fault injector; each connection is one ``unplug`` occasion.
    address
        Reported in :class:`~lfd.errors.DeviceDisconnectedError`.
    """

    __slots__ = ("_injector", "_unplug_at", "address", "connected", "connections", "transferred")

    def __init__(self, injector: FaultInjector, address: str) -> None:
        self._injector = injector
        self.address = address
        self.connections = 0
        self.connected = False
        self.transferred = 0
        self._unplug_at: int | None = None
        self.connect()

    def connect(self) -> None:
        """Start a connection (plug the cable in); may arm an ``unplug`` fault for it."""
        self.connections += 1
        self.connected = True
        self.transferred = 0
        firing = self._injector.fires(FaultKind.UNPLUG)
        self._unplug_at = None if firing is None else firing.rule.after_bytes

    def check(self) -> None:
        """Raise if the cable is out.

        Raises
        ------
        lfd.errors.DeviceDisconnectedError
        """
        if not self.connected:
            raise DeviceDisconnectedError(
                f"emulated device {self.address} is disconnected (unplugged); reconnect() first",
                address=self.address,
            )

    def allow(self, size: int) -> int:
        """Bytes out of ``size`` that cross before the cable drops (all of them if it stays).

        Once the armed byte count is reached the link is disconnected; the caller decides what a
        partial transfer means and calls :meth:`check` to raise.
        """
        self.check()
        if self._unplug_at is None:
            self.transferred += size
            return size
        allowed = max(0, min(size, self._unplug_at - self.transferred))
        self.transferred += allowed
        if allowed < size or self.transferred >= self._unplug_at:
            self.connected = False
        return allowed

    def drop(self) -> None:
        """Drop the connection now (power loss)."""
        self.connected = False
