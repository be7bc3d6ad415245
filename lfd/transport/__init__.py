"""Transports: how lfd reaches a panel, addressed by a device URL.

One entry point opens any device::

    from lfd.transport import open_transport

    with open_transport("hid://04d8:ef7e") as panel:
        panel.send_feature_report(bytes(68))
        reply = panel.read(68, timeout=1.0)

Backends load lazily from :data:`TRANSPORTS` (scheme -> module, class), so importing this
package imports neither hidapi, pyusb nor pyserial; a backend whose library is missing raises
:class:`~lfd.errors.BackendUnavailableError` (with the ``pip``/``apt-get`` line that fixes it)
when it is used, and the others keep working.

- ``hid``: :class:`~lfd.transport.hid_transport.HidTransport` (hidapi: ``pip install hidapi``)
- ``usb``: :class:`~lfd.transport.usb_transport.UsbTransport` (pyusb and libusb-1.0:
  ``pip install pyusb``, ``apt-get install libusb-1.0-0``)
- ``serial``, ``loop``, ``socket``, ``rfc2217``:
  :class:`~lfd.transport.serial_transport.SerialTransport` (``pip install pyserial``)
- ``virtual``: :class:`~lfd.transport.virtual.VirtualTransport` (in-process, no library)
- ``file``, ``volume``: not byte transports; :func:`read_calibration_file` reads them

Public API
----------
open_transport, get_transport_class, detect_devices, TRANSPORTS, DETECTORS,
parse_device_url and the URL classes, Transport, SupportsFeatureReports, DeviceInfo, Timeout,
VirtualChannel, attach_device, detach_device, attached_device, PtyServer,
read_calibration_file, find_calibration_volumes

References
----------
.. [1] python-can, ``can/interfaces/__init__.py`` (``BACKENDS``) and
   ``can/interface.py`` (``_get_class_for_interface``, ``detect_available_configs``).
"""

from __future__ import annotations

import importlib
from collections.abc import Iterable
from typing import Any

from lfd.errors import BackendUnavailableError, InvalidUrlError
from lfd.transport.base import DeviceInfo, SupportsFeatureReports, Timeout, Transport
from lfd.transport.calibration_source import (
    CALIBRATION_RELATIVE_PATH,
    VolumeSource,
    calibration_file_path,
    find_calibration_volumes,
    read_calibration_file,
)
from lfd.transport.pty_server import PtyServer
from lfd.transport.url import (
    SCHEMES,
    DeviceUrl,
    FileUrl,
    HidUrl,
    SerialUrl,
    UsbUrl,
    VirtualUrl,
    VolumeUrl,
    parse_device_url,
)
from lfd.transport.virtual import (
    VirtualChannel,
    attach_device,
    attached_device,
    detach_device,
)

__all__ = [
    "CALIBRATION_RELATIVE_PATH",
    "DETECTORS",
    "SCHEMES",
    "TRANSPORTS",
    "DeviceInfo",
    "DeviceUrl",
    "FileUrl",
    "HidUrl",
    "PtyServer",
    "SerialUrl",
    "SupportsFeatureReports",
    "Timeout",
    "Transport",
    "UsbUrl",
    "VirtualChannel",
    "VirtualUrl",
    "VolumeSource",
    "VolumeUrl",
    "attach_device",
    "attached_device",
    "calibration_file_path",
    "detach_device",
    "detect_devices",
    "find_calibration_volumes",
    "get_transport_class",
    "open_transport",
    "parse_device_url",
    "read_calibration_file",
]

#: scheme -> (module, class) of the byte transports. Modules are imported on first use.
TRANSPORTS: dict[str, tuple[str, str]] = {
    "hid": ("lfd.transport.hid_transport", "HidTransport"),
    "usb": ("lfd.transport.usb_transport", "UsbTransport"),
    "serial": ("lfd.transport.serial_transport", "SerialTransport"),
    "loop": ("lfd.transport.serial_transport", "SerialTransport"),
    "socket": ("lfd.transport.serial_transport", "SerialTransport"),
    "rfc2217": ("lfd.transport.serial_transport", "SerialTransport"),
    "virtual": ("lfd.transport.virtual", "VirtualTransport"),
}

#: Discovery sources: name -> (module, class with a static ``detect()``), in the order
#: :func:`detect_devices` asks them.
DETECTORS: dict[str, tuple[str, str]] = {
    "hid": TRANSPORTS["hid"],
    "usb": TRANSPORTS["usb"],
    "serial": TRANSPORTS["serial"],
    "virtual": TRANSPORTS["virtual"],
    "volume": ("lfd.transport.calibration_source", "VolumeSource"),
}

_NOT_BYTE_TRANSPORTS = frozenset({"file", "volume"})


def _load(registry: dict[str, tuple[str, str]], scheme: str) -> Any:
    try:
        module_name, class_name = registry[scheme]
    except KeyError:
        raise BackendUnavailableError(
            scheme, reason=f"no backend for '{scheme}' (known: {', '.join(sorted(registry))})"
        ) from None
    try:
        module = importlib.import_module(module_name)
    except ImportError as error:
        raise BackendUnavailableError(
            scheme, reason=f"cannot import {module_name}: {error}"
        ) from error
    try:
        return getattr(module, class_name)
    except AttributeError:
        raise BackendUnavailableError(scheme, reason=f"{module_name} has no {class_name}") from None


def get_transport_class(scheme: str) -> type[Transport]:
    """The transport class registered for ``scheme`` in :data:`TRANSPORTS` (imports it).

    Raises
    ------
    BackendUnavailableError
        No backend is registered for the scheme, or its module does not import.
    """
    return _load(TRANSPORTS, scheme)  # type: ignore[no-any-return]


def open_transport(url: str | DeviceUrl, **options: Any) -> Transport:
    """Open the device at ``url`` and return its transport, ready to use.

    Parameters
    ----------
    url
        A device URL (text or parsed), e.g. ``"serial:///dev/ttyACM0?baud=115200"``.
    **options
        Keyword arguments for the backend's constructor that a URL does not carry: ``backend=``
        (hid, usb), ``baudrate=`` (serial), ``control_timeout=`` (usb).

    Returns
    -------
    Transport
        Open; use it in a ``with`` block or call :meth:`~Transport.close`. Transports with
        feature reports also satisfy :class:`SupportsFeatureReports`.

    Raises
    ------
    InvalidUrlError
        The URL does not parse, or names a calibration file (``file://``, ``volume://``).
    BackendUnavailableError
        The backend's library is missing.
    DeviceNotFoundError, LfdPermissionError, TransportError
        Opening failed (see :meth:`Transport.open`).
    """
    parsed = parse_device_url(url)
    if parsed.scheme in _NOT_BYTE_TRANSPORTS:
        raise InvalidUrlError(
            str(parsed),
            f"{parsed.scheme}:// is a calibration file, not a byte transport; "
            "read it with lfd.transport.read_calibration_file()",
        )
    transport = get_transport_class(parsed.scheme).from_url(parsed, **options)
    transport.open()
    return transport


def detect_devices(
    sources: Iterable[str] | None = None,
    *,
    ids: Iterable[tuple[int, int]] | None = None,
) -> list[DeviceInfo]:
    """Ask each discovery source for devices; sources whose library is missing are skipped.

    Parameters
    ----------
    sources
        Names from :data:`DETECTORS`; default all.
    ids
        (vid, pid) pairs for the hid, usb and serial sources; default their known lists.

    Returns
    -------
    list of DeviceInfo
        In the order of ``sources``; each ``url`` opens its device.

    Raises
    ------
    BackendUnavailableError
        A name is not in :data:`DETECTORS`.
    """
    names = list(DETECTORS) if sources is None else list(sources)
    for name in names:
        if name not in DETECTORS:
            raise BackendUnavailableError(
                name, reason=f"no discovery source '{name}' (known: {', '.join(DETECTORS)})"
            )
    wanted = None if ids is None else list(ids)
    found: list[DeviceInfo] = []
    for name in names:
        try:
            source = _load(DETECTORS, name)
            if name in ("hid", "usb", "serial"):
                found.extend(source.detect(wanted))
            else:
                found.extend(source.detect())
        except (BackendUnavailableError, NotImplementedError):
            continue
    return found
