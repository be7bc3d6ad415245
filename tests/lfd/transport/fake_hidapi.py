"""A stand-in for cython-hidapi 0.15's ``hid``/``hidraw`` module, backed by emulated devices.

It keeps the library's surface and its quirks, as read from cython-hidapi's ``hid.pyx``
(0.15) and checked against the installed wheel (``help(hid.device)``):

- ``enumerate(vendor_id=0, product_id=0)`` returns dicts with ``path`` as bytes and the
  strings as ``str``; 0 matches any id.
- ``device()`` is closed until ``open_path(path)``; ``open_path`` of an unknown path raises
  ``IOError("open failed")``; every call on a closed device raises ``ValueError("not open")``.
- ``read(max_length, timeout_ms=0)`` returns a list of ints; ``timeout_ms=0`` calls
  ``hid_read``, which blocks unless ``set_nonblocking(1)``; a timed-out read returns ``[]``;
  a failed read raises ``IOError("read error")``.
- ``write`` and ``send_feature_report`` return the byte count or -1 (they never raise on an
  I/O failure); ``get_feature_report`` raises ``IOError("read error")``.
- ``error()`` returns hidapi's last error text (``hid_error``).

A blocking read with nothing pending would hang a real program; here it fails the test.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import ModuleType
from typing import Any, Protocol


class EmulatedHidDevice(Protocol):
    """What the fake forwards to (an :class:`lfd.emulation.EmulatedGen1Panel` fits)."""

    def send_feature_report(self, data: bytes) -> int: ...

    def read(self, size: int, timeout: float | None = None) -> bytes: ...


@dataclass
class FakeHidNode:
    """One device on the fake bus."""

    path: bytes
    target: Any
    vendor_id: int = 0x04D8
    product_id: int = 0xEF7E
    serial_number: str = "C"
    product_string: str = "HoloPlay"
    manufacturer_string: str = "Microchip Technology Inc."
    #: When set, the next call of that name fails: reads/feature gets raise, writes return -1,
    #: and ``error()`` then reports this text (hidapi's ``hid_error``).
    fail: dict[str, str] = field(default_factory=dict)
    writes: list[bytes] = field(default_factory=list)
    calls: list[tuple[str, Any]] = field(default_factory=list)
    open_count: int = 0


class FakeHidapi(ModuleType):
    """A module object that :class:`lfd.transport.hid_transport.HidTransport` accepts."""

    def __init__(self, nodes: list[FakeHidNode], name: str = "hidraw") -> None:
        super().__init__(name)
        self.nodes = nodes
        self.version_str = "0.15.0"
        fake = self

        class device:  # the library's own (lower-case) name
            def __init__(self) -> None:
                self._node: FakeHidNode | None = None
                self._nonblocking = False
                self._error = "Success"

            def _open_node(self) -> FakeHidNode:
                if self._node is None:
                    raise ValueError("not open")
                return self._node

            def _failure(self, name: str) -> str | None:
                text = self._open_node().fail.pop(name, None)
                if text is not None:
                    self._error = text
                return text

            def open_path(self, path: bytes) -> None:
                for node in fake.nodes:
                    if node.path == bytes(path):
                        self._node = node
                        node.open_count += 1
                        return
                raise OSError("open failed")

            def close(self) -> None:
                if self._node is not None:
                    self._node.open_count -= 1
                self._node = None

            def set_nonblocking(self, v: int) -> int:
                node = self._open_node()
                node.calls.append(("set_nonblocking", int(v)))
                self._nonblocking = bool(v)
                return 0

            def read(self, max_length: int, timeout_ms: int = 0) -> list[int]:
                node = self._open_node()
                node.calls.append(("read", (max_length, timeout_ms, self._nonblocking)))
                if self._failure("read") is not None:
                    raise OSError("read error")
                data = node.target.read(max_length)
                if not data and timeout_ms == 0 and not self._nonblocking:
                    raise AssertionError("a blocking hid_read with nothing pending would hang")
                return list(data[:max_length])

            def write(self, buff: Any) -> int:
                node = self._open_node()
                data = bytes(buff)
                if self._failure("write") is not None:
                    return -1
                node.writes.append(data)
                return len(data)

            def send_feature_report(self, buff: Any) -> int:
                node = self._open_node()
                data = bytes(buff)
                node.calls.append(("send_feature_report", data))
                if self._failure("send_feature_report") is not None:
                    return -1
                return int(node.target.send_feature_report(data))

            def get_feature_report(self, report_num: int, max_length: int) -> list[int]:
                node = self._open_node()
                node.calls.append(("get_feature_report", (report_num, max_length)))
                if self._failure("get_feature_report") is not None:
                    raise OSError("read error")
                report = bytes([report_num]) + bytes(node.target.feature_report(report_num))
                return list(report[:max_length])

            def error(self) -> str:
                self._open_node()
                return self._error

        self.device = device

    def enumerate(self, vendor_id: int = 0, product_id: int = 0) -> list[dict[str, Any]]:
        return [
            {
                "path": node.path,
                "vendor_id": node.vendor_id,
                "product_id": node.product_id,
                "serial_number": node.serial_number,
                "release_number": 0x0100,
                "manufacturer_string": node.manufacturer_string,
                "product_string": node.product_string,
                "usage_page": 0xFF00,
                "usage": 1,
                "interface_number": 2,
                "bus_type": 1,
            }
            for node in self.nodes
            if vendor_id in (0, node.vendor_id) and product_id in (0, node.product_id)
        ]
