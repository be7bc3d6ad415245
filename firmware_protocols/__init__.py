"""Pure byte codecs for display firmware protocols: bytes in, typed values out, and back.

No I/O, no clocks, no threads, and no imports from lfd: the lfd device layer composes these
codecs with its transports and wraps :mod:`firmware_protocols.errors` into :mod:`lfd.errors`.

Modules
-------
- :mod:`firmware_protocols.looking_glass_hid`: Looking Glass Gen1 calibration EEPROM over USB HID
  (spec: ``specs/looking_glass_gen1_hid.md``).
- :mod:`firmware_protocols.lenticular_serial`: the lenticular serial protocol (LSP) v1 for
  panels driven by a plain microcontroller (spec: ``specs/lenticular_serial.md``).
- :mod:`firmware_protocols.errors`: the codec error tree, rooted at :class:`ProtocolError`
  (a :class:`ValueError`).
"""

from firmware_protocols.errors import ProtocolError

__all__ = ["ProtocolError"]
