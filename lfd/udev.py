"""Linux udev rules that let a normal user open lfd's panels, and the hint that names them.

Without a rule, ``/dev/hidraw*`` and ``/dev/bus/usb/*/*`` nodes belong to root and opening a
panel fails with :class:`~lfd.errors.LfdPermissionError`; its ``hint`` comes from
:func:`permission_hint`. ``lfd udev-rules`` prints :func:`udev_rules`.

Two rules per device are needed: ``hidraw`` for hidapi's hidraw backend and ``usb`` for
libusb (pyusb, hidapi's libusb backend). ``TAG+="uaccess"`` gives the logged-in desktop user
access (systemd-logind; the file must sort before ``73-seat-late.rules``, hence ``70-``);
``GROUP="plugdev"`` covers headless machines.

Public API
----------
udev_rules, permission_hint, UDEV_RULES_PATH

References
----------
.. [1] lonetech/LookingGlass, ``20-lookingglass.rules`` and PRs #1, #2 (why both subsystems).
"""

from __future__ import annotations

from collections.abc import Iterable

from lfd.transport.ids import KNOWN_USB_IDS

__all__ = ["UDEV_RULES_PATH", "permission_hint", "udev_rules"]

#: Where :func:`udev_rules` output belongs.
UDEV_RULES_PATH = "/etc/udev/rules.d/70-lfd.rules"

_INSTALL_COMMAND = (
    f"lfd udev-rules | sudo tee {UDEV_RULES_PATH} && sudo udevadm control --reload-rules "
    "&& sudo udevadm trigger"
)


def udev_rules(ids: Iterable[tuple[int, int]] = KNOWN_USB_IDS, *, group: str = "plugdev") -> str:
    """Return the udev rules file granting access to the devices ``ids``.

    Parameters
    ----------
    ids
        (vendor id, product id) pairs; by default the panels lfd knows.
    group
        Unix group given read/write access (besides the seat user, through ``uaccess``).

    Returns
    -------
    str
        The text of :data:`UDEV_RULES_PATH`, newline-terminated.

    Examples
    --------
    >>> print(udev_rules([(0x04D8, 0xEF7E)]).splitlines()[-1])  # doctest: +NORMALIZE_WHITESPACE
    SUBSYSTEM=="usb", ATTRS{idVendor}=="04d8", ATTRS{idProduct}=="ef7e", MODE="0660",
    GROUP="plugdev", TAG+="uaccess"
    """
    lines = [
        "# lfd: access to lenticular light field panels for logged-in users and the "
        f"'{group}' group.",
        f"# Install: {_INSTALL_COMMAND}",
    ]
    for vid, pid in ids:
        match = f'ATTRS{{idVendor}}=="{vid:04x}", ATTRS{{idProduct}}=="{pid:04x}"'
        access = f'MODE="0660", GROUP="{group}", TAG+="uaccess"'
        # hidraw for hidapi's hidraw backend; usb for libusb (pyusb, hidapi-libusb).
        lines.append(f'SUBSYSTEM=="hidraw", {match}, {access}')
        lines.append(f'SUBSYSTEM=="usb", {match}, {access}')
    return "\n".join(lines) + "\n"


def permission_hint(device_node: str | None = None, *, subsystem: str = "hidraw") -> str:
    """One line telling the user how to get access to a device node.

    Parameters
    ----------
    device_node
        The node that could not be opened (``/dev/hidraw3``), named in the hint when given.
    subsystem
        ``"hidraw"`` or ``"usb"`` (a udev rule fixes it) or ``"tty"`` (the ``dialout``
        group does).

    Returns
    -------
    str
        The hint, for :class:`~lfd.errors.LfdPermissionError`'s ``hint`` field.
    """
    target = f" for {device_node}" if device_node else ""
    if subsystem == "tty":
        return f"join the serial-port group{target} (sudo usermod -aG dialout $USER), then log in again"
    return f"install the udev rule{target}: {_INSTALL_COMMAND}; then replug the panel"
