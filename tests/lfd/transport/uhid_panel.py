"""An emulated Gen1 panel on the kernel's real HID stack, through /dev/uhid (Linux).

``UhidGen1Panel`` creates a HID device with the Gen1 controller's ids (04d8:ef7e, product
"HoloPlay", serial "C") whose feature and input reports are served by an
:class:`lfd.emulation.EmulatedGen1Panel`. The kernel then makes a ``/dev/hidraw*`` node for
it, and hidapi, udev and ``lfd detect`` see a panel exactly as they would a real one.

The event layout is the kernel's ``include/uapi/linux/uhid.h`` (``struct uhid_event``,
packed: a u32 type, then the request); each write and read carries one whole event.
"""

from __future__ import annotations

import os
import select
import struct
import threading
from pathlib import Path
from typing import Any

UHID_PATH = Path("/dev/uhid")

# Event types (enum uhid_event_type).
UHID_DESTROY = 1
UHID_START = 2
UHID_STOP = 3
UHID_OPEN = 4
UHID_CLOSE = 5
UHID_OUTPUT = 6
UHID_GET_REPORT = 9
UHID_GET_REPORT_REPLY = 10
UHID_CREATE2 = 11
UHID_INPUT2 = 12
UHID_SET_REPORT = 13
UHID_SET_REPORT_REPLY = 14

UHID_DATA_MAX = 4096
HID_MAX_DESCRIPTOR_SIZE = 4096
BUS_USB = 0x03
EIO = 5

# struct uhid_create2_req: name[128] phys[64] uniq[64] rd_size:u16 bus:u16 vendor:u32
# product:u32 version:u32 country:u32 rd_data[4096]; the event adds the u32 type.
_CREATE2 = struct.Struct(f"<I128s64s64sHHIIII{HID_MAX_DESCRIPTOR_SIZE}s")
EVENT_SIZE = _CREATE2.size  # the largest request: every event is written this long
_INPUT2 = struct.Struct(f"<IH{UHID_DATA_MAX}s")
_SET_REPORT = struct.Struct("<IIBBH")  # type, id, rnum, rtype, size; then data
_SET_REPORT_REPLY = struct.Struct("<IIH")  # type, id, err
_GET_REPORT = struct.Struct("<IIBB")  # type, id, rnum, rtype
_GET_REPORT_REPLY = struct.Struct("<IIHH")  # type, id, err, size; then data

#: Vendor-defined collection: a 68-byte input report (the page reply) and a 67-byte
#: feature report (the page request without its report id), both unnumbered.
REPORT_DESCRIPTOR = bytes(
    [
        0x06, 0x00, 0xFF,  # Usage Page (vendor 0xFF00)
        0x09, 0x01,  # Usage (1)
        0xA1, 0x01,  # Collection (Application)
        0x15, 0x00,  # Logical Minimum (0)
        0x26, 0xFF, 0x00,  # Logical Maximum (255)
        0x75, 0x08,  # Report Size (8)
        0x95, 0x44,  # Report Count (68)
        0x09, 0x01,  # Usage (1)
        0x81, 0x02,  # Input (Data, Var, Abs)
        0x95, 0x43,  # Report Count (67)
        0x09, 0x01,  # Usage (1)
        0xB1, 0x02,  # Feature (Data, Var, Abs)
        0xC0,  # End Collection
    ]
)  # fmt: skip


def create2_event(
    *, name: str, uniq: str, vendor: int, product: int, descriptor: bytes = REPORT_DESCRIPTOR
) -> bytes:
    """The UHID_CREATE2 event for a USB-bus HID device."""
    return _CREATE2.pack(
        UHID_CREATE2,
        name.encode(),
        b"lfd-uhid-test",
        uniq.encode(),
        len(descriptor),
        BUS_USB,
        vendor,
        product,
        0x0100,
        0,
        descriptor,
    )


def input2_event(report: bytes) -> bytes:
    """A UHID_INPUT2 event carrying one input report, padded to a whole event."""
    return _INPUT2.pack(UHID_INPUT2, len(report), report).ljust(EVENT_SIZE, b"\0")


def set_report_reply_event(request_id: int, error: int = 0) -> bytes:
    return _SET_REPORT_REPLY.pack(UHID_SET_REPORT_REPLY, request_id, error).ljust(EVENT_SIZE, b"\0")


def get_report_reply_event(request_id: int, error: int = EIO) -> bytes:
    return _GET_REPORT_REPLY.pack(UHID_GET_REPORT_REPLY, request_id, error, 0).ljust(
        EVENT_SIZE, b"\0"
    )


def parse_set_report(event: bytes) -> tuple[int, int, bytes]:
    """``(request id, report number, data)`` of a UHID_SET_REPORT event."""
    _, request_id, report_number, _, size = _SET_REPORT.unpack_from(event)
    start = _SET_REPORT.size
    return request_id, report_number, bytes(event[start : start + size])


class UhidGen1Panel:
    """A Gen1 panel on /dev/uhid, served by ``panel`` in a thread; a context manager.

    Parameters
    ----------
    panel
        The device side (:class:`lfd.emulation.EmulatedGen1Panel`).
    name, uniq
        HID name (hidapi's product string) and unique id (its serial number).
    """

    def __init__(self, panel: Any, *, name: str = "HoloPlay", uniq: str = "C") -> None:
        self.panel = panel
        self.name, self.uniq = name, uniq
        self.events: list[int] = []
        self._fd = -1
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.error: BaseException | None = None

    def __enter__(self) -> UhidGen1Panel:
        self._fd = os.open(UHID_PATH, os.O_RDWR | os.O_CLOEXEC)
        os.write(
            self._fd,
            create2_event(name=self.name, uniq=self.uniq, vendor=0x04D8, product=0xEF7E),
        )
        self._thread = threading.Thread(target=self._serve, name="uhid-gen1", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        if self._fd >= 0:
            os.write(self._fd, struct.pack("<I", UHID_DESTROY).ljust(EVENT_SIZE, b"\0"))
            os.close(self._fd)
            self._fd = -1

    def _serve(self) -> None:
        try:
            while not self._stop.is_set():
                ready, _, _ = select.select([self._fd], [], [], 0.05)
                if ready:
                    self._handle(os.read(self._fd, EVENT_SIZE))
        except BaseException as error:  # reported by the test, not lost in the thread
            self.error = error

    def _handle(self, event: bytes) -> None:
        kind = struct.unpack_from("<I", event)[0]
        self.events.append(kind)
        if kind == UHID_SET_REPORT:
            request_id, report_number, data = parse_set_report(event)
            # hidraw passes the report id byte (0: unnumbered) in front of the report.
            report = data if len(data) == 68 else bytes([report_number]) + data
            self.panel.send_feature_report(report)
            os.write(self._fd, set_report_reply_event(request_id))
            while True:
                reply = self.panel.read(68)
                if not reply:
                    break
                os.write(self._fd, input2_event(reply))
        elif kind == UHID_GET_REPORT:
            request_id = _GET_REPORT.unpack_from(event)[1]
            os.write(self._fd, get_report_reply_event(request_id))
