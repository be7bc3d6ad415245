"""The device layer: read panels over transports, find them, find their monitors.

- :func:`read_panel`: one URL → :class:`PanelReading` (profile + device facts).
- :func:`detect_panels`: enumerate, read, match monitors.
- :func:`read_gen1_calibration`: Looking Glass Gen1 HID EEPROM read.
- :class:`SerialPanelClient`: LSP v1 (identify, read, safe install of parameters).

Codec errors from :mod:`firmware_protocols` become :mod:`lfd.errors` types here
(:mod:`lfd.device.errors`).
"""

from lfd.device.discovery import MONITOR_NAME_HINTS, DetectedPanel, detect_panels
from lfd.device.gen1 import read_gen1_calibration
from lfd.device.panel import PROTOCOLS, PanelReading, read_panel
from lfd.device.serial_panel import (
    SerialPanelClient,
    lens_parameters_from_profile,
    profile_from_lens_parameters,
)

__all__ = [
    "MONITOR_NAME_HINTS",
    "PROTOCOLS",
    "DetectedPanel",
    "PanelReading",
    "SerialPanelClient",
    "detect_panels",
    "lens_parameters_from_profile",
    "profile_from_lens_parameters",
    "read_gen1_calibration",
    "read_panel",
]
