"""Find the monitor output a lenticular panel drives.

- :mod:`lfd.display.edid`: parse EDID blobs (:func:`parse_edid`) and build one for an
  emulated panel (:func:`build_edid`). Pure, no I/O.
- :mod:`lfd.display.monitors`: read the kernel's DRM connectors and the X11 output
  geometry, joined into :class:`Monitor` objects (:func:`list_monitors`).
- :mod:`lfd.display.matching`: pick the panel's monitor (:func:`match_panel_monitor`).

Everything here is standard library only, so ``lfd detect`` starts fast.
"""

from lfd.display.edid import (
    DetailedTiming,
    Edid,
    RangeLimits,
    TiledDisplay,
    build_edid,
    parse_edid,
)
from lfd.display.matching import MonitorCandidate, MonitorMatch, match_panel_monitor
from lfd.display.monitors import (
    DrmConnector,
    Geometry,
    Monitor,
    XMode,
    XOutput,
    join_monitors,
    list_monitors,
    normalise_output_name,
    parse_xrandr,
    query_xrandr,
    read_drm_connectors,
)

__all__ = [
    "DetailedTiming",
    "DrmConnector",
    "Edid",
    "Geometry",
    "Monitor",
    "MonitorCandidate",
    "MonitorMatch",
    "RangeLimits",
    "TiledDisplay",
    "XMode",
    "XOutput",
    "build_edid",
    "join_monitors",
    "list_monitors",
    "match_panel_monitor",
    "normalise_output_name",
    "parse_edid",
    "parse_xrandr",
    "query_xrandr",
    "read_drm_connectors",
]
