"""Find attached panels: enumerate, read each one, and find the monitor it drives.

Discovery never sends bytes to a port it does not know: HID/USB devices are listed by
known (vid, pid), serial ports only when their USB id is known or the user names the
port (``extra_urls``), calibration volumes by their ``LKG_calibration/visual.json``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from lfd.device.panel import PanelReading, read_panel
from lfd.errors import LfdError
from lfd.transport import detect_devices, parse_device_url
from lfd.transport.base import DeviceInfo

__all__ = ["MONITOR_NAME_HINTS", "DetectedPanel", "detect_panels"]

#: EDID name fragments and PNP ids that suggest a Looking Glass monitor output (inferred:
#: HoloPlayCore reads "name retrieved from EDID"; units report LKG-like names).
MONITOR_NAME_HINTS = ("LKG", "Looking Glass", "HoloPlay")


@dataclass(frozen=True, slots=True)
class DetectedPanel:
    """One panel found by :func:`detect_panels`.

    Attributes
    ----------
    url
        The panel's URL.
    info
        What enumeration said (None for a URL the user named).
    reading
        The profile read from it, or None when reading failed.
    error
        Why reading failed (one line), or None.
    monitor
        The monitor-matching outcome (:class:`lfd.display.MonitorMatch`), or None when no
        monitor scored or monitors were not looked up.
    """

    url: str
    info: DeviceInfo | None
    reading: PanelReading | None
    error: LfdError | None
    monitor: object | None = None


def _dedupe(found: Iterable[DeviceInfo]) -> list[DeviceInfo]:
    # The same Gen1 unit shows up through hidapi and through libusb: keep the HID one.
    kept: list[DeviceInfo] = []
    hid_ids = {(d.vid, d.pid) for d in found if d.transport == "hid"}
    for device in found:
        if device.transport == "usb" and (device.vid, device.pid) in hid_ids:
            continue
        kept.append(device)
    return kept


def detect_panels(
    *,
    sources: Sequence[str] | None = None,
    extra_urls: Sequence[str] = (),
    monitors: Sequence[object] | None = None,
    find_monitors: bool = True,
    reply_timeout: float | None = None,
) -> list[DetectedPanel]:
    """Enumerate panels, read each, and match each to a monitor.

    Parameters
    ----------
    sources
        Discovery sources (``hid``, ``usb``, ``serial``, ``virtual``, ``volume``); default all.
    extra_urls
        URLs the user names (e.g. ``serial:///dev/ttyUSB0``); only these unknown ports are probed.
    monitors
        Monitors to match against (default: :func:`lfd.display.list_monitors`).
    find_monitors
        Skip monitor matching when False.

    Returns
    -------
    list of DetectedPanel
        Every panel found, read or with the error that stopped the read. A failure on one
        panel never hides the others.
    """
    found = _dedupe(detect_devices(sources))
    targets: list[tuple[str, DeviceInfo | None]] = [(str(d.url), d) for d in found]
    for url in extra_urls:
        text = str(parse_device_url(url))
        if text not in {t for t, _ in targets}:
            targets.append((text, None))
    panels: list[DetectedPanel] = []
    for url, info in targets:
        try:
            reading = read_panel(url, reply_timeout=reply_timeout)
        except LfdError as error:
            panels.append(DetectedPanel(url, info, None, error))
        else:
            panels.append(DetectedPanel(url, info, reading, None))
    if find_monitors and any(p.reading for p in panels):
        from lfd.display import list_monitors, match_panel_monitor

        screens = list(monitors) if monitors is not None else list_monitors()
        matched = []
        for panel in panels:
            if panel.reading is None:
                matched.append(panel)
                continue
            profile = panel.reading.profile
            match = match_panel_monitor(
                profile.panel.width,
                profile.panel.height,
                name_hints=MONITOR_NAME_HINTS,
                serial=profile.identity.serial,
                monitors=screens,  # type: ignore[arg-type]
            )
            matched.append(DetectedPanel(panel.url, panel.info, panel.reading, None, match))
        panels = matched
    return panels
