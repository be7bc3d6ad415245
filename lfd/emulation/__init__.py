"""Emulated display firmware, for testing hosts and kiosks without a panel.

Device-side implementations of the protocols in :mod:`firmware_protocols`, as plain objects
with the call surface a host uses and no transport code; ``virtual://`` transports and
pseudo-terminal bridges wrap them.

- :class:`EmulatedGen1Panel`: a Looking Glass Gen1 unit's HID calibration EEPROM
  (``send_feature_report``, ``read``), loaded from a raw ``visual.json`` dict.
- :class:`EmulatedSerialPanel`: a lenticular panel speaking LSP v1 (``write``, ``read``), with
  two flash parameter banks and commit-after-verify.
- :class:`FaultPlan`, :class:`FaultRule`, :class:`FaultKind`: faults declared as data
  (dict or JSON), seeded so runs repeat.
"""

from lfd.emulation.faults import FaultKind, FaultPlan, FaultRule
from lfd.emulation.gen1 import EmulatedGen1Panel
from lfd.emulation.serial_panel import (
    EmulatedSerialPanel,
    identity_from_dict,
    parameters_from_dict,
    parameters_from_visual_json,
)

__all__ = [
    "EmulatedGen1Panel",
    "EmulatedSerialPanel",
    "FaultKind",
    "FaultPlan",
    "FaultRule",
    "identity_from_dict",
    "parameters_from_dict",
    "parameters_from_visual_json",
]
