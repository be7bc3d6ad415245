"""USB ids of the panels lfd knows how to find.

Discovery (``detect()``) and the udev rules use these lists; a backend's ``detect(ids=...)``
takes another list for devices not listed here.

References
----------
.. [1] lonetech/LookingGlass, ``lgeeprom.py`` and ``20-lookingglass.rules`` (0x04d8:0xef7e,
   product string "HoloPlay").
"""

from __future__ import annotations

__all__ = [
    "KNOWN_HID_IDS",
    "KNOWN_PRODUCT_STRINGS",
    "KNOWN_SERIAL_IDS",
    "KNOWN_USB_IDS",
    "LOOKING_GLASS_GEN1",
    "is_known_product",
]

#: Looking Glass Gen1 (8.9", 15.6", 8K): a Microchip HID bridge, product string "HoloPlay".
LOOKING_GLASS_GEN1: tuple[int, int] = (0x04D8, 0xEF7E)

#: (vid, pid) of panels reachable over HID (hidapi) and raw USB (libusb).
KNOWN_HID_IDS: tuple[tuple[int, int], ...] = (LOOKING_GLASS_GEN1,)
KNOWN_USB_IDS: tuple[tuple[int, int], ...] = KNOWN_HID_IDS

#: (vid, pid) of panels with a serial (CDC-ACM) port. Empty: no public source gives a
#: verified id for a serial-speaking panel, and serial discovery never touches a port whose
#: id is not listed (sending bytes to an unknown modem or microcontroller is not harmless).
KNOWN_SERIAL_IDS: tuple[tuple[int, int], ...] = ()

#: The product string a known (vid, pid) must report. 0x04d8 is Microchip's vendor id, shared
#: by every product built on its USB chips, so the id pair alone does not prove a panel [1].
KNOWN_PRODUCT_STRINGS: dict[tuple[int, int], str] = {LOOKING_GLASS_GEN1: "HoloPlay"}


def is_known_product(vid: int, pid: int, product: str | None) -> bool:
    """Whether a device with this id and product string can be the panel its id names.

    A device whose product string differs from :data:`KNOWN_PRODUCT_STRINGS` is another
    product on the same USB id. When the string could not be read (None: libusb without
    access), the device is kept, since it may well be the panel.
    """
    expected = KNOWN_PRODUCT_STRINGS.get((vid, pid))
    return expected is None or product is None or product.strip() == expected
