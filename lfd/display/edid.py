"""EDID: parse the identity block a monitor sends, and build one for an emulated panel.

Pure byte codecs, no I/O: :func:`parse_edid` turns the bytes a monitor reports (for example
``/sys/class/drm/card0-HDMI-A-1/edid``) into an :class:`Edid`; :func:`build_edid` writes a
valid EDID 1.4 base block (correct checksum) so an emulated lenticular panel can present one.

Public API
----------
parse_edid(data) -> Edid
build_edid(manufacturer_id, product_code, width_px, height_px, ...) -> bytes
Edid, DetailedTiming, RangeLimits, TiledDisplay
EDID_HEADER, EDID_BLOCK_SIZE

Notes
-----
Units: pixel clock in kHz, screen size in cm (base block bytes 21-22), image size of a
detailed timing in mm, refresh rate in Hz, line rates in kHz.

What is decoded: the base block (VESA E-EDID 1.3/1.4), the detailed timing descriptors
of CTA-861 extension blocks (tag 0x02), and from DisplayID extension blocks (tag 0x70,
DisplayID 1.x and 2.x) the Type I/VII detailed timings and the tiled display topology.
Everything else (standard and established timings, CTA data blocks, colour data) is
left in :attr:`Edid.raw`.

A bad checksum is reported (:attr:`Edid.checksum_valid`, :attr:`Edid.problems`), not
rejected: ``edid-decode`` does the same (it prints ``Checksum: 0xe4 (should be 0xe5)``
and decodes the block anyway), and the kernel exposes EDIDs with a bad checksum in
sysfs. None of the 52 real blobs in the edid-decode sample set has a bad checksum.

Text descriptors are decoded as code page 437 (the E-EDID encoding), up to the first
line feed or NUL; trailing spaces are dropped (edid-decode keeps them; no real blob in
the sample set has any before its line feed).

References
----------
VESA Enhanced Extended Display Identification Data Standard (E-EDID), release A rev. 2
(EDID 1.4), sections 3.4-3.10. CTA-861-G section 7.5. VESA DisplayID 1.3 sections 4.4
(Type I timing) and 4.14 (tiled display topology); DisplayID 2.0 sections 4.1, 4.4.
edid-decode (git.linuxtv.org/edid-decode.git), whose output the tests compare against.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from lfd.errors import InputError, ProtocolError

__all__ = [
    "EDID_BLOCK_SIZE",
    "EDID_HEADER",
    "DetailedTiming",
    "Edid",
    "RangeLimits",
    "TiledDisplay",
    "build_edid",
    "parse_edid",
]

EDID_HEADER = bytes.fromhex("00ffffffffffff00")
EDID_BLOCK_SIZE = 128

# Base block byte offsets (E-EDID 1.4 table 3.1).
_DESCRIPTOR_OFFSETS = (54, 72, 90, 108)
_DESCRIPTOR_SIZE = 18
_EXTENSION_COUNT_OFFSET = 126

_TAG_SERIAL_TEXT = 0xFF
_TAG_ASCII_TEXT = 0xFE
_TAG_RANGE_LIMITS = 0xFD
_TAG_NAME = 0xFC
_TAG_DUMMY = 0x10

_EXTENSION_CTA = 0x02
_EXTENSION_DISPLAYID = 0x70

# DisplayID data block tags (1.x and 2.x).
_DISPLAYID_PARAMETERS_V1 = 0x01
_DISPLAYID_PARAMETERS_V2 = 0x21
_DISPLAYID_TYPE_I_TIMING = 0x03
_DISPLAYID_TYPE_VII_TIMING = 0x22
_DISPLAYID_TILED_V1 = 0x12
_DISPLAYID_TILED_V2 = 0x28

# Digital interface codes of EDID 1.4 byte 20 bits 3:0.
_INTERFACES = {1: "DVI", 2: "HDMI-a", 3: "HDMI-b", 4: "MDDI", 5: "DisplayPort"}
# Bit depths of EDID 1.4 byte 20 bits 6:4 (0 = undefined, 7 = reserved).
_BIT_DEPTHS = {1: 6, 2: 8, 3: 10, 4: 12, 5: 14, 6: 16}

_TEXT_CAPACITY = 13  # bytes 5-17 of a display descriptor


@dataclass(frozen=True, slots=True)
class DetailedTiming:
    """One detailed video timing (an 18-byte DTD, or a DisplayID Type I/VII timing).

    Attributes
    ----------
    pixel_clock_khz : int
        Pixel clock in kHz.
    h_active, v_active : int
        Active pixels per line and active lines per frame. For an interlaced EDID DTD,
        ``v_active`` is the frame height (twice the coded field height), as edid-decode
        prints it (``1920x1080i``).
    h_blank, v_blank : int
        Blanking pixels per line and blanking lines (per field when interlaced).
    h_front_porch, h_sync_width, v_front_porch, v_sync_width : int
        Sync placement in pixels and lines.
    image_size_mm : tuple[int, int] | None
        Addressable image size (width, height) in mm, None when not given (0 x 0).
    interlaced : bool
        True for an interlaced timing.
    source : str
        Where it came from: ``"base"``, ``"cta-861"`` or ``"displayid"``.
    preferred : bool
        True for the preferred timing: the first base-block DTD where it holds the native
        mode, or a DisplayID timing flagged preferred.
    """

    pixel_clock_khz: int
    h_active: int
    v_active: int
    h_blank: int
    v_blank: int
    h_front_porch: int
    h_sync_width: int
    v_front_porch: int
    v_sync_width: int
    image_size_mm: tuple[int, int] | None
    interlaced: bool
    source: str
    preferred: bool = False

    @property
    def resolution(self) -> tuple[int, int]:
        """Active (width, height) in pixels."""
        return (self.h_active, self.v_active)

    @property
    def refresh_hz(self) -> float | None:
        """Vertical refresh (field rate when interlaced) in Hz; None if the totals are zero."""
        lines = (self.v_active // 2 if self.interlaced else self.v_active) + self.v_blank
        total = (self.h_active + self.h_blank) * lines
        if total <= 0 or self.pixel_clock_khz <= 0:
            return None
        return self.pixel_clock_khz * 1000.0 / total


@dataclass(frozen=True, slots=True)
class RangeLimits:
    """Display range limits descriptor (tag 0xFD).

    Attributes
    ----------
    min_v_hz, max_v_hz : int
        Vertical rate range in Hz.
    min_h_khz, max_h_khz : int
        Horizontal line rate range in kHz.
    max_pixel_clock_mhz : int | None
        Maximum pixel clock in MHz (multiple of 10), None when not given.
    """

    min_v_hz: int
    max_v_hz: int
    min_h_khz: int
    max_h_khz: int
    max_pixel_clock_mhz: int | None


@dataclass(frozen=True, slots=True)
class TiledDisplay:
    """DisplayID tiled display topology: this EDID is one tile of a larger display.

    Attributes
    ----------
    h_tiles, v_tiles : int
        Number of tiles across and down.
    h_location, v_location : int
        This tile's column and row, from 0.
    tile_width, tile_height : int
        Tile resolution in pixels.
    single_enclosure : bool
        True when all tiles sit in one physical enclosure.
    vendor_id : str
        Three-letter PNP id (DisplayID 1.x) or hex IEEE OUI ``"00-0C-03"`` (2.x).
    product_code : int
        Tiled display product code.
    serial_number : int
        Tiled display serial number (shared by all tiles of one display).
    """

    h_tiles: int
    v_tiles: int
    h_location: int
    v_location: int
    tile_width: int
    tile_height: int
    single_enclosure: bool
    vendor_id: str
    product_code: int
    serial_number: int


@dataclass(frozen=True, slots=True)
class Edid:
    """A decoded EDID.

    Attributes
    ----------
    raw : bytes
        The whole blob as given (all blocks, and any trailing bytes).
    version : tuple[int, int]
        EDID structure (version, revision), e.g. ``(1, 4)``.
    manufacturer_id : str
        Three-letter PNP id (``"DEL"``); a letter code outside A-Z shows as ``"?"``.
    product_code : int
        Manufacturer's product code (edid-decode's "Model"), 0-65535.
    serial_number : int | None
        32-bit serial number, None when 0 (not given).
    manufacture_week : int | None
        Week of manufacture 1-54, None when not given or when the year is a model year.
    manufacture_year : int | None
        Year of manufacture, None when the EDID gives a model year instead.
    model_year : int | None
        Model year (week byte 0xFF), else None.
    digital : bool
        True for a digital video input.
    bits_per_color : int | None
        Bits per primary colour (EDID 1.4 digital inputs only).
    interface : str | None
        Digital interface (``"HDMI-a"``, ``"DisplayPort"``, ...) where EDID 1.4 names one.
    screen_size_cm : tuple[int, int] | None
        Maximum image size (width, height) in cm; None when unknown or only an aspect
        ratio is given (one of the two bytes 0).
    display_name : str | None
        Display product name (descriptor 0xFC).
    serial_text : str | None
        Display product serial string (descriptor 0xFF).
    ascii_texts : tuple[str, ...]
        Alphanumeric data strings (descriptors 0xFE).
    range_limits : RangeLimits | None
        Display range limits (descriptor 0xFD).
    detailed_timings : tuple[DetailedTiming, ...]
        All detailed timings: base block first, then extension blocks in order.
    native_resolution : tuple[int, int] | None
        The panel's native (width, height) in pixels where the EDID states it: the
        DisplayID display parameters' native pixel format (for a tiled display, the whole
        display), else the first base-block DTD when the feature byte's bit 1 is set
        (EDID 1.4: "includes the native pixel format"; EDID 1.3: "is the preferred
        timing", which 1.3 recommends be native and edid-decode takes as native).
        None when neither applies.
    extension_count : int
        Number of extension blocks the base block declares (byte 126).
    extension_tags : tuple[int, ...]
        Tag byte of each extension block present (0x02 CTA-861, 0x70 DisplayID, ...).
    tiled_display : TiledDisplay | None
        DisplayID tiled display topology, when this EDID is one tile.
    checksum_valid : bool
        True when the base block sums to 0 mod 256.
    problems : tuple[str, ...]
        Everything wrong that did not stop decoding (bad checksums, missing blocks, ...).
    """

    raw: bytes
    version: tuple[int, int]
    manufacturer_id: str
    product_code: int
    serial_number: int | None
    manufacture_week: int | None
    manufacture_year: int | None
    model_year: int | None
    digital: bool
    bits_per_color: int | None
    interface: str | None
    screen_size_cm: tuple[int, int] | None
    display_name: str | None
    serial_text: str | None
    ascii_texts: tuple[str, ...]
    range_limits: RangeLimits | None
    detailed_timings: tuple[DetailedTiming, ...]
    native_resolution: tuple[int, int] | None
    extension_count: int
    extension_tags: tuple[int, ...]
    tiled_display: TiledDisplay | None
    checksum_valid: bool
    problems: tuple[str, ...]

    @property
    def preferred_timing(self) -> DetailedTiming | None:
        """The preferred (native) mode, or None when the EDID has no detailed timing.

        The first base-block DTD when it is flagged as the native mode (always in 1.4);
        else the first DisplayID timing flagged preferred; else the first detailed timing.
        """
        for timing in self.detailed_timings:
            if timing.preferred:
                return timing
        return self.detailed_timings[0] if self.detailed_timings else None

    @property
    def preferred_resolution(self) -> tuple[int, int] | None:
        """(width, height) in pixels of :attr:`preferred_timing`, or None."""
        timing = self.preferred_timing
        return timing.resolution if timing is not None else None


def parse_edid(data: bytes | bytearray | memoryview) -> Edid:
    """Decode an EDID blob.

    Parameters
    ----------
    data
        One base block of 128 bytes, optionally followed by extension blocks of 128 bytes.

    Returns
    -------
    Edid
        The decoded fields. Soft faults (bad checksums, fewer extension blocks than
        declared, trailing bytes) are listed in :attr:`Edid.problems`.

    Raises
    ------
    ProtocolError
        When ``data`` is shorter than one block or does not start with the EDID header
        ``00 FF FF FF FF FF FF 00``; ``raw`` holds the bytes. No other exception is raised
        for any byte string.

    Examples
    --------
    >>> blob = build_edid("LKG", 0x1234, 1536, 2048, display_name="Panel")
    >>> edid = parse_edid(blob)
    >>> edid.manufacturer_id, edid.display_name, edid.preferred_resolution
    ('LKG', 'Panel', (1536, 2048))
    """
    raw = bytes(data)
    if len(raw) < EDID_BLOCK_SIZE:
        raise ProtocolError(
            f"EDID is {len(raw)} bytes, shorter than one {EDID_BLOCK_SIZE}-byte block",
            raw=raw,
        )
    if raw[:8] != EDID_HEADER:
        raise ProtocolError(
            f"not an EDID: header is {raw[:8].hex(' ')}, expected {EDID_HEADER.hex(' ')}",
            raw=raw,
        )
    problems: list[str] = []
    base = raw[:EDID_BLOCK_SIZE]
    checksum_valid = sum(base) % 256 == 0
    if not checksum_valid:
        problems.append(
            f"base block checksum is 0x{base[127]:02x}, should be 0x{_checksum_byte(base):02x}"
        )

    manufacturer_id = _decode_pnp_id(base[8], base[9])
    if "?" in manufacturer_id:
        problems.append(f"manufacturer id bytes {base[8]:02x} {base[9]:02x} are not three letters")
    product_code = base[10] | (base[11] << 8)
    serial_number = int.from_bytes(base[12:16], "little") or None
    week, year_byte = base[16], base[17]
    manufacture_week: int | None = None
    manufacture_year: int | None = None
    model_year: int | None = None
    if week == 0xFF:
        model_year = 1990 + year_byte
    else:
        manufacture_year = 1990 + year_byte
        if 1 <= week <= 54:
            manufacture_week = week
        elif week != 0:
            problems.append(f"manufacture week {week} is out of range")
    version = (base[18], base[19])

    video_input = base[20]
    digital = bool(video_input & 0x80)
    bits_per_color: int | None = None
    interface: str | None = None
    if digital and version >= (1, 4):
        bits_per_color = _BIT_DEPTHS.get((video_input >> 4) & 0x07)
        interface = _INTERFACES.get(video_input & 0x0F)
    screen_size_cm = (base[21], base[22]) if base[21] and base[22] else None
    # EDID 1.3 requires bit 1 (first DTD is the preferred mode) set; 1.4 redefines it as
    # "includes the native format", and the first DTD is the preferred mode regardless.
    first_dtd_preferred = version >= (1, 4) or bool(base[24] & 0x02)
    # 1.3 only recommends that the preferred mode be the native one; like edid-decode,
    # take it as native when bit 1 is set.
    first_dtd_native = bool(base[24] & 0x02)

    display_name: str | None = None
    serial_text: str | None = None
    ascii_texts: list[str] = []
    range_limits: RangeLimits | None = None
    timings: list[DetailedTiming] = []
    for offset in _DESCRIPTOR_OFFSETS:
        descriptor = base[offset : offset + _DESCRIPTOR_SIZE]
        if descriptor[0] or descriptor[1]:
            preferred = not timings and first_dtd_preferred
            timings.append(_decode_dtd(descriptor, source="base", preferred=preferred))
            continue
        tag = descriptor[3]
        if tag == _TAG_NAME and display_name is None:
            display_name = _decode_text(descriptor[5:])
        elif tag == _TAG_SERIAL_TEXT and serial_text is None:
            serial_text = _decode_text(descriptor[5:])
        elif tag == _TAG_ASCII_TEXT:
            ascii_texts.append(_decode_text(descriptor[5:]))
        elif tag == _TAG_RANGE_LIMITS and range_limits is None:
            range_limits = _decode_range_limits(descriptor)

    extension_count = base[_EXTENSION_COUNT_OFFSET]
    blocks_present = len(raw) // EDID_BLOCK_SIZE - 1
    if blocks_present < extension_count:
        problems.append(f"declares {extension_count} extension blocks, {blocks_present} present")
    elif blocks_present > extension_count:
        problems.append(
            f"declares {extension_count} extension blocks, {blocks_present} present; "
            "extra blocks ignored"
        )
    if len(raw) % EDID_BLOCK_SIZE:
        problems.append(f"{len(raw) % EDID_BLOCK_SIZE} trailing bytes ignored")

    native_resolution: tuple[int, int] | None = None
    if first_dtd_native and timings:
        native_resolution = timings[0].resolution

    extension_tags: list[int] = []
    tiled_display: TiledDisplay | None = None
    displayid_native: tuple[int, int] | None = None
    for index in range(1, 1 + min(extension_count, blocks_present)):
        block = raw[index * EDID_BLOCK_SIZE : (index + 1) * EDID_BLOCK_SIZE]
        extension_tags.append(block[0])
        if sum(block) % 256:
            problems.append(
                f"block {index} checksum is 0x{block[127]:02x}, "
                f"should be 0x{_checksum_byte(block):02x}"
            )
        if block[0] == _EXTENSION_CTA:
            timings.extend(_decode_cta_timings(block, index, problems))
        elif block[0] == _EXTENSION_DISPLAYID:
            found = _decode_displayid(block, index, problems)
            timings.extend(found.timings)
            tiled_display = tiled_display or found.tiled_display
            displayid_native = displayid_native or found.native_resolution
    native_resolution = displayid_native or native_resolution

    return Edid(
        raw=raw,
        version=version,
        manufacturer_id=manufacturer_id,
        product_code=product_code,
        serial_number=serial_number,
        manufacture_week=manufacture_week,
        manufacture_year=manufacture_year,
        model_year=model_year,
        digital=digital,
        bits_per_color=bits_per_color,
        interface=interface,
        screen_size_cm=screen_size_cm,
        display_name=display_name,
        serial_text=serial_text,
        ascii_texts=tuple(ascii_texts),
        range_limits=range_limits,
        detailed_timings=tuple(timings),
        native_resolution=native_resolution,
        extension_count=extension_count,
        extension_tags=tuple(extension_tags),
        tiled_display=tiled_display,
        checksum_valid=checksum_valid,
        problems=tuple(problems),
    )


def _checksum_byte(block: bytes) -> int:
    """The last byte that would make ``block`` (128 bytes) sum to 0 mod 256."""
    return (-sum(block[:127])) % 256


def _decode_pnp_id(high: int, low: int) -> str:
    # Three 5-bit letters, 1 = 'A', big-endian, bit 15 reserved.
    value = (high << 8) | low
    codes = ((value >> 10) & 0x1F, (value >> 5) & 0x1F, value & 0x1F)
    return "".join(chr(ord("A") - 1 + code) if 1 <= code <= 26 else "?" for code in codes)


def _decode_text(payload: bytes) -> str:
    """Descriptor text: code page 437 up to the first line feed or NUL, trailing spaces off."""
    end = len(payload)
    for stop in (b"\n", b"\x00"):
        position = payload.find(stop)
        if position != -1:
            end = min(end, position)
    return payload[:end].decode("cp437").rstrip(" ")


def _decode_range_limits(descriptor: bytes) -> RangeLimits:
    # EDID 1.4 byte 4 adds 255 to a rate whose offset flag is set.
    flags = descriptor[4]
    min_v = descriptor[5] + (255 if flags & 0x01 else 0)
    max_v = descriptor[6] + (255 if flags & 0x02 else 0)
    min_h = descriptor[7] + (255 if flags & 0x04 else 0)
    max_h = descriptor[8] + (255 if flags & 0x08 else 0)
    max_clock = descriptor[9] * 10 or None
    return RangeLimits(min_v, max_v, min_h, max_h, max_clock)


def _decode_dtd(descriptor: bytes, *, source: str, preferred: bool) -> DetailedTiming:
    """Decode an 18-byte detailed timing descriptor (E-EDID 1.4 section 3.10.2)."""
    d = descriptor
    h_active = d[2] | ((d[4] & 0xF0) << 4)
    h_blank = d[3] | ((d[4] & 0x0F) << 8)
    v_active = d[5] | ((d[7] & 0xF0) << 4)
    v_blank = d[6] | ((d[7] & 0x0F) << 8)
    h_front_porch = d[8] | ((d[11] & 0xC0) << 2)
    h_sync_width = d[9] | ((d[11] & 0x30) << 4)
    v_front_porch = (d[10] >> 4) | ((d[11] & 0x0C) << 2)
    v_sync_width = (d[10] & 0x0F) | ((d[11] & 0x03) << 4)
    width_mm = d[12] | ((d[14] & 0xF0) << 4)
    height_mm = d[13] | ((d[14] & 0x0F) << 8)
    interlaced = bool(d[17] & 0x80)
    return DetailedTiming(
        pixel_clock_khz=(d[0] | (d[1] << 8)) * 10,
        h_active=h_active,
        v_active=v_active * 2 if interlaced else v_active,
        h_blank=h_blank,
        v_blank=v_blank,
        h_front_porch=h_front_porch,
        h_sync_width=h_sync_width,
        v_front_porch=v_front_porch,
        v_sync_width=v_sync_width,
        image_size_mm=(width_mm, height_mm) if width_mm or height_mm else None,
        interlaced=interlaced,
        source=source,
        preferred=preferred,
    )


def _decode_cta_timings(block: bytes, index: int, problems: list[str]) -> list[DetailedTiming]:
    """The DTDs of a CTA-861 extension: from byte ``d`` (block[2]) to the checksum."""
    dtd_start = block[2]
    if dtd_start == 0:
        return []  # no DTDs and no data blocks
    if dtd_start < 4 or dtd_start > 127:
        problems.append(f"block {index} (CTA-861): DTD offset {dtd_start} is out of range")
        return []
    timings: list[DetailedTiming] = []
    for offset in range(dtd_start, 127 - _DESCRIPTOR_SIZE + 1, _DESCRIPTOR_SIZE):
        descriptor = block[offset : offset + _DESCRIPTOR_SIZE]
        if not any(descriptor):
            break  # zero padding ends the list
        # Like edid-decode, step over display descriptors (pixel clock 0) and keep going:
        # a misplaced DTD offset (one real Elo EDID) shifts every slot.
        if descriptor[0] or descriptor[1]:
            timings.append(_decode_dtd(descriptor, source="cta-861", preferred=False))
    return timings


@dataclass(frozen=True, slots=True)
class _DisplayIdFindings:
    timings: list[DetailedTiming]
    tiled_display: TiledDisplay | None
    native_resolution: tuple[int, int] | None


def _decode_displayid(block: bytes, index: int, problems: list[str]) -> _DisplayIdFindings:
    """Type I/VII timings, tiled topology and native format of a DisplayID section."""
    version = block[1] >> 4
    section_length = block[2]
    # Section: 0x70, version, length, product type, extension count, data blocks, checksum.
    end = 5 + section_length
    if end > 127:
        problems.append(
            f"block {index} (DisplayID): section length {section_length} overruns the block"
        )
        end = 127
    timings: list[DetailedTiming] = []
    tiled: TiledDisplay | None = None
    native: tuple[int, int] | None = None
    offset = 5
    while offset + 3 <= end:
        tag, revision, length = block[offset], block[offset + 1], block[offset + 2]
        payload_end = offset + 3 + length
        if payload_end > end:
            problems.append(
                f"block {index} (DisplayID): data block 0x{tag:02x} at byte {offset} "
                "overruns the section"
            )
            break
        payload = block[offset + 3 : payload_end]
        if tag in (_DISPLAYID_TYPE_I_TIMING, _DISPLAYID_TYPE_VII_TIMING):
            # Type VII counts the clock in kHz, Type I in 10 kHz; "preferred" is bit 7
            # of the options byte, except in Type VII revision 2+ where it means 4:2:0.
            clock_unit_khz = 1 if tag == _DISPLAYID_TYPE_VII_TIMING else 10
            preferred_flag = tag == _DISPLAYID_TYPE_I_TIMING or (revision & 0x07) < 2
            for start in range(0, len(payload) - 19, 20):
                timings.append(
                    _decode_displayid_timing(
                        payload[start : start + 20], clock_unit_khz, preferred_flag
                    )
                )
        elif tag in (_DISPLAYID_TILED_V1, _DISPLAYID_TILED_V2) and length >= 22 and tiled is None:
            tiled = _decode_tiled(payload, oui_vendor=tag == _DISPLAYID_TILED_V2 or version >= 2)
        elif tag in (_DISPLAYID_PARAMETERS_V1, _DISPLAYID_PARAMETERS_V2) and length >= 8:
            # Payload: image size (2 x 16 bits), then native pixel format width, height.
            width = payload[4] | (payload[5] << 8)
            height = payload[6] | (payload[7] << 8)
            if width and height and native is None:
                native = (width, height)
        offset = payload_end
    return _DisplayIdFindings(timings, tiled, native)


def _decode_displayid_timing(x: bytes, clock_unit_khz: int, preferred_flag: bool) -> DetailedTiming:
    """A 20-byte DisplayID Type I/VII detailed timing (every field stored minus one)."""
    h_blank = 1 + (x[6] | (x[7] << 8))
    v_blank = 1 + (x[14] | (x[15] << 8))
    return DetailedTiming(
        pixel_clock_khz=clock_unit_khz * (1 + (x[0] | (x[1] << 8) | (x[2] << 16))),
        h_active=1 + (x[4] | (x[5] << 8)),
        v_active=1 + (x[12] | (x[13] << 8)),
        h_blank=h_blank,
        v_blank=v_blank,
        h_front_porch=1 + (x[8] | ((x[9] & 0x7F) << 8)),
        h_sync_width=1 + (x[10] | (x[11] << 8)),
        v_front_porch=1 + (x[16] | ((x[17] & 0x7F) << 8)),
        v_sync_width=1 + (x[18] | (x[19] << 8)),
        image_size_mm=None,
        interlaced=bool(x[3] & 0x10),
        source="displayid",
        preferred=preferred_flag and bool(x[3] & 0x80),
    )


def _decode_tiled(payload: bytes, *, oui_vendor: bool) -> TiledDisplay:
    """A DisplayID tiled display topology payload (22 bytes)."""
    p = payload
    h_tiles = 1 + ((p[1] >> 4) | ((p[3] >> 2) & 0x30))
    v_tiles = 1 + ((p[1] & 0x0F) | (p[3] & 0x30))
    h_location = (p[2] >> 4) | (((p[3] >> 2) & 0x03) << 4)
    v_location = (p[2] & 0x0F) | ((p[3] & 0x03) << 4)
    vendor_bytes = p[13:16]
    if oui_vendor:
        vendor_id = "-".join(f"{byte:02X}" for byte in vendor_bytes)
    else:
        vendor_id = vendor_bytes.decode("cp437")
    return TiledDisplay(
        h_tiles=h_tiles,
        v_tiles=v_tiles,
        h_location=h_location,
        v_location=v_location,
        tile_width=1 + (p[4] | (p[5] << 8)),
        tile_height=1 + (p[6] | (p[7] << 8)),
        single_enclosure=bool(p[0] & 0x80),
        vendor_id=vendor_id,
        product_code=p[16] | (p[17] << 8),
        serial_number=int.from_bytes(p[18:22], "little"),
    )


# --------------------------------------------------------------------------- building

# sRGB primaries and D65 white (x, y): what a panel that says "sRGB is default" must carry.
_SRGB_CHROMATICITY = ((0.640, 0.330), (0.300, 0.600), (0.150, 0.060), (0.3127, 0.3290))
# CVT reduced blanking (v1): fixed horizontal blanking, minimum vertical blanking time.
_RB_H_BLANK, _RB_H_FRONT, _RB_H_SYNC = 160, 48, 32
_RB_V_FRONT, _RB_V_SYNC, _RB_MIN_V_BACK = 3, 5, 6
_RB_MIN_V_BLANK_S = 460e-6


def build_edid(
    manufacturer_id: str,
    product_code: int,
    width_px: int,
    height_px: int,
    *,
    refresh_hz: float = 60.0,
    serial_number: int = 0,
    manufacture_week: int = 0,
    manufacture_year: int = 2024,
    display_name: str | None = None,
    serial_text: str | None = None,
    ascii_text: str | None = None,
    screen_size_cm: tuple[int, int] = (0, 0),
    range_limits: bool = False,
    extensions: Sequence[bytes] = (),
) -> bytes:
    """Build an EDID 1.4 for a digital panel whose native mode is ``width_px x height_px``.

    The native mode is the first detailed timing, with CVT reduced-blanking-style timing
    (160 px horizontal blanking, at least 460 µs vertical blanking). Unused descriptor
    slots are dummy descriptors. The checksum of every block is set.

    Parameters
    ----------
    manufacturer_id
        Three capital letters (PNP id).
    product_code
        0-65535.
    width_px, height_px
        Native resolution in pixels, 1-4095 each (the 18-byte DTD limit).
    refresh_hz
        Refresh rate in Hz; the pixel clock it implies must be at most 655.35 MHz. The
        clock is rounded to the DTD's 10 kHz step, so the refresh rate comes out within
        ``5 kHz / (h_total * v_total)`` of this (far below 0.01 Hz for real panels).
    serial_number
        32-bit serial number; 0 means not given.
    manufacture_week, manufacture_year
        Week 1-54 (0 = not given, 255 = the year is a model year) and year 1990-2245.
    display_name, serial_text, ascii_text
        Optional text descriptors (0xFC, 0xFF, 0xFE), printable ASCII, 13 characters at most.
    screen_size_cm
        (width, height) in cm, 0-255 each; ``(0, 0)`` = unknown.
    range_limits
        Add a range limits descriptor (0xFD) around the native mode.
    extensions
        Extension blocks of 128 bytes each, appended in order; their last byte is
        overwritten with their checksum.

    Returns
    -------
    bytes
        ``128 * (1 + len(extensions))`` bytes.

    Raises
    ------
    InputError
        When an argument is out of range or the descriptors do not fit the three
        descriptor slots left after the native timing.
    """
    _require(
        len(manufacturer_id) == 3 and all("A" <= c <= "Z" for c in manufacturer_id),
        f"manufacturer id {manufacturer_id!r} is not three capital letters",
    )
    _require(0 <= product_code <= 0xFFFF, f"product code {product_code} is not 0-65535")
    _require(0 <= serial_number <= 0xFFFFFFFF, f"serial number {serial_number} is not 32-bit")
    _require(
        0 <= manufacture_week <= 54 or manufacture_week == 0xFF,
        f"manufacture week {manufacture_week} is not 0-54 or 255",
    )
    _require(
        1990 <= manufacture_year <= 1990 + 255,
        f"manufacture year {manufacture_year} is not 1990-2245",
    )
    for low, high in (screen_size_cm,):
        _require(
            0 <= low <= 255 and 0 <= high <= 255, f"screen size {screen_size_cm} cm is not 0-255"
        )
    if len(extensions) > 255:
        raise InputError(f"{len(extensions)} extension blocks; at most 255 fit")
    for number, extension in enumerate(extensions, start=1):
        _require(
            len(extension) == EDID_BLOCK_SIZE,
            f"extension block {number} is {len(extension)} bytes, not {EDID_BLOCK_SIZE}",
        )

    timing = _reduced_blanking_timing(width_px, height_px, refresh_hz, screen_size_cm)
    descriptors = [_encode_dtd(timing)]
    if display_name is not None:
        descriptors.append(_text_descriptor(_TAG_NAME, display_name))
    if serial_text is not None:
        descriptors.append(_text_descriptor(_TAG_SERIAL_TEXT, serial_text))
    if ascii_text is not None:
        descriptors.append(_text_descriptor(_TAG_ASCII_TEXT, ascii_text))
    if range_limits:
        descriptors.append(_range_limits_descriptor(timing))
    if len(descriptors) > len(_DESCRIPTOR_OFFSETS):
        raise InputError(
            f"{len(descriptors) - 1} descriptors requested besides the native timing; "
            f"{len(_DESCRIPTOR_OFFSETS) - 1} fit"
        )
    while len(descriptors) < len(_DESCRIPTOR_OFFSETS):
        descriptors.append(bytes([0, 0, 0, _TAG_DUMMY]) + bytes(14))

    letters = [ord(c) - ord("A") + 1 for c in manufacturer_id]
    pnp = (letters[0] << 10) | (letters[1] << 5) | letters[2]
    base = bytearray(EDID_BLOCK_SIZE)
    base[0:8] = EDID_HEADER
    base[8:10] = pnp.to_bytes(2, "big")
    base[10:12] = product_code.to_bytes(2, "little")
    base[12:16] = serial_number.to_bytes(4, "little")
    base[16] = manufacture_week
    base[17] = manufacture_year - 1990
    base[18:20] = bytes([1, 4])
    base[20] = 0x80 | (2 << 4)  # digital, 8 bits per colour, interface not named
    base[21], base[22] = screen_size_cm
    base[23] = 120  # gamma 2.20, stored as (gamma * 100) - 100
    # sRGB default colour space (bit 2), first DTD holds the native mode (bit 1),
    # continuous frequency (bit 0) only when a range limits descriptor says which.
    base[24] = 0x06 | (0x01 if range_limits else 0x00)
    base[25:35] = _encode_chromaticity(_SRGB_CHROMATICITY)
    base[38:54] = b"\x01\x01" * 8  # standard timings: all unused
    for offset, descriptor in zip(_DESCRIPTOR_OFFSETS, descriptors, strict=True):
        base[offset : offset + _DESCRIPTOR_SIZE] = descriptor
    base[_EXTENSION_COUNT_OFFSET] = len(extensions)
    base[127] = _checksum_byte(bytes(base))

    blocks = [bytes(base)]
    for extension in extensions:
        block = bytearray(extension)
        block[127] = _checksum_byte(bytes(block))
        blocks.append(bytes(block))
    return b"".join(blocks)


def _require(condition: bool, problem: str) -> None:
    if not condition:
        raise InputError(problem)


def _reduced_blanking_timing(
    width_px: int, height_px: int, refresh_hz: float, screen_size_cm: tuple[int, int]
) -> DetailedTiming:
    _require(1 <= width_px <= 4095, f"width {width_px} px does not fit a DTD (1-4095)")
    _require(1 <= height_px <= 4095, f"height {height_px} px does not fit a DTD (1-4095)")
    _require(
        math.isfinite(refresh_hz) and 1.0 <= refresh_hz <= 1000.0,
        f"refresh rate {refresh_hz} Hz is not 1-1000",
    )
    # CVT-RB: estimate the line period from the frame time left after vertical blanking,
    # then take enough blanking lines to cover the minimum blanking time.
    line_period_s = (1.0 / refresh_hz - _RB_MIN_V_BLANK_S) / height_px
    v_blank = max(
        math.ceil(_RB_MIN_V_BLANK_S / line_period_s) if line_period_s > 0 else 0,
        _RB_V_FRONT + _RB_V_SYNC + _RB_MIN_V_BACK,
    )
    _require(v_blank <= 4095, f"refresh rate {refresh_hz} Hz needs too much vertical blanking")
    h_total = width_px + _RB_H_BLANK
    v_total = height_px + v_blank
    clock_10khz = round(refresh_hz * h_total * v_total / 10_000)
    _require(
        1 <= clock_10khz <= 0xFFFF,
        f"{width_px}x{height_px} at {refresh_hz} Hz needs a pixel clock of "
        f"{clock_10khz / 100:.2f} MHz; a DTD holds at most 655.35 MHz",
    )
    width_cm, height_cm = screen_size_cm
    image_size_mm = (width_cm * 10, height_cm * 10) if width_cm and height_cm else None
    return DetailedTiming(
        pixel_clock_khz=clock_10khz * 10,
        h_active=width_px,
        v_active=height_px,
        h_blank=_RB_H_BLANK,
        v_blank=v_blank,
        h_front_porch=_RB_H_FRONT,
        h_sync_width=_RB_H_SYNC,
        v_front_porch=_RB_V_FRONT,
        v_sync_width=_RB_V_SYNC,
        image_size_mm=image_size_mm,
        interlaced=False,
        source="base",
        preferred=True,
    )


def _encode_dtd(timing: DetailedTiming) -> bytes:
    width_mm, height_mm = timing.image_size_mm or (0, 0)
    clock = timing.pixel_clock_khz // 10
    t = timing
    return bytes(
        [
            clock & 0xFF,
            clock >> 8,
            t.h_active & 0xFF,
            t.h_blank & 0xFF,
            ((t.h_active >> 8) << 4) | (t.h_blank >> 8),
            t.v_active & 0xFF,
            t.v_blank & 0xFF,
            ((t.v_active >> 8) << 4) | (t.v_blank >> 8),
            t.h_front_porch & 0xFF,
            t.h_sync_width & 0xFF,
            ((t.v_front_porch & 0x0F) << 4) | (t.v_sync_width & 0x0F),
            ((t.h_front_porch >> 8) << 6)
            | ((t.h_sync_width >> 8) << 4)
            | ((t.v_front_porch >> 4) << 2)
            | (t.v_sync_width >> 4),
            width_mm & 0xFF,
            height_mm & 0xFF,
            ((width_mm >> 8) << 4) | (height_mm >> 8),
            0,
            0,
            0x1A,  # progressive, digital separate sync, +hsync, -vsync (as CVT-RB)
        ]
    )


def _text_descriptor(tag: int, text: str) -> bytes:
    _require(
        len(text) <= _TEXT_CAPACITY and all(" " <= c <= "~" for c in text),
        f"descriptor text {text!r} is not printable ASCII of at most {_TEXT_CAPACITY} characters",
    )
    payload = text.encode("ascii")
    if len(payload) < _TEXT_CAPACITY:
        # Terminated by a line feed and padded with spaces (E-EDID 1.4 section 3.10.3).
        payload += b"\n" + b" " * (_TEXT_CAPACITY - len(payload) - 1)
    return bytes([0, 0, 0, tag, 0]) + payload


def _range_limits_descriptor(timing: DetailedTiming) -> bytes:
    refresh = timing.refresh_hz or 60.0
    line_rate_khz = timing.pixel_clock_khz / (timing.h_active + timing.h_blank)
    min_v = max(1, math.floor(refresh) - 1)
    max_v = min(255, math.ceil(refresh) + 1)
    min_h = max(1, math.floor(line_rate_khz) - 1)
    max_h = min(255, math.ceil(line_rate_khz) + 1)
    max_clock_10mhz = min(255, math.ceil(timing.pixel_clock_khz / 10_000))
    # Timing support 0x01: range limits only, no GTF/CVT secondary formula; then LF + pad.
    return (
        bytes([0, 0, 0, _TAG_RANGE_LIMITS, 0, min_v, max_v, min_h, max_h, max_clock_10mhz, 0x01])
        + b"\n"
        + b" " * 6
    )


def _encode_chromaticity(points: tuple[tuple[float, float], ...]) -> bytes:
    # Ten bits per coordinate: the two low bits of each packed into bytes 25-26.
    values = [round(coordinate * 1024) for point in points for coordinate in point]
    values = [min(value, 1023) for value in values]
    low_red_green = 0
    low_blue_white = 0
    for position, value in enumerate(values[:4]):
        low_red_green |= (value & 0x03) << (6 - 2 * position)
    for position, value in enumerate(values[4:]):
        low_blue_white |= (value & 0x03) << (6 - 2 * position)
    return bytes([low_red_green, low_blue_white, *(value >> 2 for value in values)])
