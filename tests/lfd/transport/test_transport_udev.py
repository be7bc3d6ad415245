"""The udev rules text and the permission hint."""

from __future__ import annotations

from lfd.transport.ids import KNOWN_USB_IDS
from lfd.udev import UDEV_RULES_PATH, permission_hint, udev_rules


def test_rules_grant_both_hidraw_and_usb_for_each_id() -> None:
    text = udev_rules([(0x04D8, 0xEF7E), (0x1209, 0x0001)], group="lfd")
    rules = [line for line in text.splitlines() if line and not line.startswith("#")]
    assert rules == [
        'SUBSYSTEM=="hidraw", ATTRS{idVendor}=="04d8", ATTRS{idProduct}=="ef7e", '
        'MODE="0660", GROUP="lfd", TAG+="uaccess"',
        'SUBSYSTEM=="usb", ATTRS{idVendor}=="04d8", ATTRS{idProduct}=="ef7e", '
        'MODE="0660", GROUP="lfd", TAG+="uaccess"',
        'SUBSYSTEM=="hidraw", ATTRS{idVendor}=="1209", ATTRS{idProduct}=="0001", '
        'MODE="0660", GROUP="lfd", TAG+="uaccess"',
        'SUBSYSTEM=="usb", ATTRS{idVendor}=="1209", ATTRS{idProduct}=="0001", '
        'MODE="0660", GROUP="lfd", TAG+="uaccess"',
    ]
    assert text.endswith("\n") and UDEV_RULES_PATH in text


def test_default_rules_cover_the_known_panels() -> None:
    text = udev_rules()
    for vid, pid in KNOWN_USB_IDS:
        assert f'ATTRS{{idVendor}}=="{vid:04x}", ATTRS{{idProduct}}=="{pid:04x}"' in text


def test_hints_are_one_line_and_say_what_to_run() -> None:
    hidraw = permission_hint("/dev/hidraw3")
    assert "/dev/hidraw3" in hidraw and "udevadm trigger" in hidraw and UDEV_RULES_PATH in hidraw
    assert "\n" not in hidraw
    assert "udevadm" in permission_hint(None, subsystem="usb")
    tty = permission_hint("/dev/ttyACM0", subsystem="tty")
    assert "dialout" in tty and "/dev/ttyACM0" in tty and "\n" not in tty
