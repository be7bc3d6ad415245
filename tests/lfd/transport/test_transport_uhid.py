"""An emulated Gen1 panel on the real kernel HID stack (uhid), read by ``lfd detect``.

Opt-in by the machine: it needs ``/dev/uhid`` (``CONFIG_UHID``), which this project's
build machines do not have, and skips there with that reason. The event codec it uses is
checked everywhere.
"""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
import time

import pytest

from lfd.emulation import EmulatedGen1Panel
from lfd.profiles import load_template, profile_to_visual_json
from tests.lfd.transport.uhid_panel import (
    EVENT_SIZE,
    REPORT_DESCRIPTOR,
    UHID_CREATE2,
    UHID_INPUT2,
    UHID_PATH,
    UHID_SET_REPORT,
    UhidGen1Panel,
    create2_event,
    input2_event,
    parse_set_report,
)


def test_uhid_events_follow_the_kernel_layout() -> None:
    # include/uapi/linux/uhid.h: u32 type, then the packed request. create2 is the largest.
    assert EVENT_SIZE == 4 + 128 + 64 + 64 + 2 + 2 + 4 * 4 + 4096
    event = create2_event(name="HoloPlay", uniq="C", vendor=0x04D8, product=0xEF7E)
    assert len(event) == EVENT_SIZE and struct.unpack_from("<I", event)[0] == UHID_CREATE2
    assert event[4:12] == b"HoloPlay" and event[4 + 128 + 64 : 4 + 128 + 64 + 1] == b"C"
    rd_size, bus, vendor, product = struct.unpack_from("<HHII", event, 260)
    assert (rd_size, bus, vendor, product) == (len(REPORT_DESCRIPTOR), 3, 0x04D8, 0xEF7E)
    assert event[280 : 280 + rd_size] == REPORT_DESCRIPTOR
    report = bytes(range(68))
    input2 = input2_event(report)
    assert struct.unpack_from("<IH", input2) == (UHID_INPUT2, 68) and input2[6:74] == report
    set_report = struct.pack("<IIBBH", UHID_SET_REPORT, 7, 0, 0, 3) + b"abc"
    assert parse_set_report(set_report.ljust(EVENT_SIZE, b"\0")) == (7, 0, b"abc")


@pytest.mark.needs_kernel("/dev/uhid (CONFIG_UHID) to create a HID device from user space")
def test_lfd_detect_reads_an_emulated_gen1_panel_through_the_kernel_hid_stack() -> None:
    if not UHID_PATH.exists():
        pytest.skip("no /dev/uhid: this kernel has no uhid (CONFIG_UHID off)")
    if not os.access(UHID_PATH, os.R_OK | os.W_OK):
        pytest.skip("/dev/uhid is not readable and writable by this user")
    pytest.importorskip("hidraw")
    visual = profile_to_visual_json(load_template("lkg-portrait"))
    visual["serial"] = "LKG-P0UHID1"
    with UhidGen1Panel(EmulatedGen1Panel(visual)) as device:
        time.sleep(0.5)  # udev makes the hidraw node
        result = subprocess.run(
            [sys.executable, "-m", "lfd", "detect", "--json", "--no-monitors"],
            capture_output=True,
            text=True,
            timeout=120,
        )
    assert device.error is None, device.error
    assert result.returncode == 0, result.stderr
    panels = [json.loads(line) for line in result.stdout.splitlines() if line.strip()]
    ours = [p for p in panels if "LKG-P0UHID1" in json.dumps(p)]
    assert len(ours) == 1, panels
    assert str(ours[0].get("url", "")).startswith("hid://")
    assert UHID_SET_REPORT in device.events  # the feature reports went through the kernel
