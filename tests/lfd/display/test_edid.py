"""EDID parser and builder: every real blob against edid-decode, corruptions, fuzzing."""

from __future__ import annotations

import re
import shutil
import subprocess
from collections.abc import Callable
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lfd.display.edid import EDID_HEADER, Edid, build_edid, parse_edid
from lfd.errors import InputError, LfdError, ProtocolError

#: edid-decode's sample collection (``../shared/data/edid`` beside the checkout): 52 EDIDs
#: read from real hardware, and edid-decode's text output for each (``<name>.txt``).
EDID_DATA = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "edid"
EDID_BLOBS = EDID_DATA / "edid-decode-data"
EDID_DECODED = EDID_DATA / "decoded"
# Names are needed at collection time (parametrize); empty where the shared data is absent,
# and then the tests that read the blobs skip through the shared_data fixture.
REAL_BLOBS = sorted(path.name for path in EDID_BLOBS.iterdir()) if EDID_BLOBS.is_dir() else []
EDID_DECODE = shutil.which("edid-decode")
needs_edid_decode = pytest.mark.skipif(
    EDID_DECODE is None, reason="edid-decode is not installed (Debian package edid-decode)"
)

_DTD_LINE = re.compile(
    r"^\s+DTD(?: \d+)?:\s+(?P<w>\d+)x(?P<h>\d+)(?P<i>i?)\s+(?P<hz>[\d.]+|inf) Hz"
    r".*?\s(?P<mhz>[\d.]+) MHz",
    re.MULTILINE,
)


def edid_decode_fields(text: str) -> dict[str, object]:
    """The fields this parser is checked on, read from edid-decode's text output."""
    block0 = text.split("Block 0, Base EDID:\n", 1)[1].split("\n----------------\n", 1)[0]

    def one(pattern: str) -> str | None:
        match = re.search(pattern, block0, re.MULTILINE)
        return match[1] if match else None

    made_in = re.search(r"^\s+Made in: (?:week (\d+) of )?(\d+)$", block0, re.MULTILINE)
    first_dtd = re.search(r"^\s+DTD 1:\s+(\d+)x(\d+)", block0, re.MULTILINE)
    serial = one(r"^\s+Serial Number: (\d+)$")
    model_year = one(r"^\s+Model year: (\d+)$")
    return {
        "manufacturer_id": one(r"^\s+Manufacturer: (\S+)$"),
        "product_code": int(one(r"^\s+Model: (\d+)$") or -1),
        "serial_number": int(serial) if serial else None,
        "manufacture_week": int(made_in[1]) if made_in and made_in[1] else None,
        "manufacture_year": int(made_in[2]) if made_in else None,
        "model_year": int(model_year) if model_year else None,
        "display_name": one(r"^\s+Display Product Name: '(.*)'$"),
        "serial_text": one(r"^\s+Display Product Serial Number: '(.*)'$"),
        "ascii_texts": tuple(
            re.findall(r"^\s+Alphanumeric Data String: '(.*)'$", block0, re.MULTILINE)
        ),
        "first_dtd": (int(first_dtd[1]), int(first_dtd[2])) if first_dtd else None,
        "checksum_valid": "should be" not in block0.rsplit("Checksum:", 1)[-1].split("\n")[0],
    }


def parsed_fields(edid: Edid) -> dict[str, object]:
    """The same fields from our parse."""
    base_timings = [t for t in edid.detailed_timings if t.source == "base"]
    return {
        "manufacturer_id": edid.manufacturer_id,
        "product_code": edid.product_code,
        "serial_number": edid.serial_number,
        "manufacture_week": edid.manufacture_week,
        "manufacture_year": edid.manufacture_year,
        "model_year": edid.model_year,
        "display_name": edid.display_name,
        "serial_text": edid.serial_text,
        "ascii_texts": edid.ascii_texts,
        "first_dtd": base_timings[0].resolution if base_timings else None,
        "checksum_valid": edid.checksum_valid,
    }


def edid_decode_timings(text: str) -> list[tuple[int, int, bool, int, float | None]]:
    """(width, height, interlaced, pixel clock kHz, refresh Hz) of every DTD edid-decode prints."""
    timings = []
    for match in _DTD_LINE.finditer(text):
        refresh = None if match["hz"] == "inf" else float(match["hz"])
        clock_khz = round(float(match["mhz"]) * 1000)
        timings.append((int(match["w"]), int(match["h"]), bool(match["i"]), clock_khz, refresh))
    return timings


# --------------------------------------------------------------------------- real blobs


def test_the_real_sample_set_is_complete(edid_blobs: Path) -> None:
    names = sorted(path.name for path in edid_blobs.iterdir())
    assert len(names) == 52
    assert names == sorted(path.stem for path in EDID_DECODED.iterdir())


@pytest.mark.parametrize("name", REAL_BLOBS)
def test_real_blob_matches_edid_decode_text(
    name: str, read_real_edid: Callable[[str], bytes]
) -> None:
    edid = parse_edid(read_real_edid(name))
    expected = edid_decode_fields((EDID_DECODED / f"{name}.txt").read_text())

    assert parsed_fields(edid) == expected
    # No real blob has a soft fault: every checksum is good, every declared block present.
    assert edid.problems == ()


@pytest.mark.parametrize("name", REAL_BLOBS)
def test_real_blob_timings_match_edid_decode_text(
    name: str, read_real_edid: Callable[[str], bytes]
) -> None:
    edid = parse_edid(read_real_edid(name))
    expected = edid_decode_timings((EDID_DECODED / f"{name}.txt").read_text())

    ours = [
        (t.h_active, t.v_active, t.interlaced, t.pixel_clock_khz) for t in edid.detailed_timings
    ]
    assert ours == [timing[:4] for timing in expected]
    for timing, (*_, refresh) in zip(edid.detailed_timings, expected, strict=True):
        if refresh is None:
            assert timing.refresh_hz is None
        elif not timing.interlaced:
            assert timing.refresh_hz == pytest.approx(refresh, abs=1e-5)


@pytest.mark.parametrize("name", REAL_BLOBS)
def test_real_blob_tile_matches_edid_decode_text(
    name: str, read_real_edid: Callable[[str], bytes]
) -> None:
    text = (EDID_DECODED / f"{name}.txt").read_text()
    tile = parse_edid(read_real_edid(name)).tiled_display
    counts = re.search(r"Num horizontal tiles: (\d+) Num vertical tiles: (\d+)", text)
    if counts is None:
        assert tile is None
        return
    assert tile is not None
    location = re.search(r"Tile location: (\d+), (\d+)", text)
    size = re.search(r"Tile resolution: (\d+)x(\d+)", text)
    vendor = re.search(r"Tiled Display Manufacturer/Vendor ID: (\S+)", text)
    serial = re.search(r"Tiled Display Serial Number: (\d+)", text)
    assert counts and location and size and vendor
    assert (tile.h_tiles, tile.v_tiles) == (int(counts[1]), int(counts[2]))
    assert (tile.h_location, tile.v_location) == (int(location[1]), int(location[2]))
    assert (tile.tile_width, tile.tile_height) == (int(size[1]), int(size[2]))
    assert tile.vendor_id == vendor[1]
    # edid-decode omits a zero serial.
    assert tile.serial_number == (int(serial[1]) if serial else 0)


def test_tiled_display_example(read_real_edid: Callable[[str], bytes]) -> None:
    # The left half of a Dell UP2715K 5K: 2 tiles of 2560x2880, DisplayID timings only.
    edid = parse_edid(read_real_edid("dell-up2715k-dp2-tile0"))
    assert edid.extension_tags == (0x70,)
    assert edid.tiled_display is not None
    assert edid.tiled_display.h_location == 0
    assert edid.tiled_display.single_enclosure
    assert [t.source for t in edid.detailed_timings] == ["base", "displayid", "displayid"]
    assert edid.detailed_timings[1].resolution == (2560, 2880)


def test_lg_ultrafine_tile_has_no_base_timing_but_a_native_size(
    read_real_edid: Callable[[str], bytes],
) -> None:
    edid = parse_edid(read_real_edid("lg-ultrafine-5k-v2-thunderbolt-dp2-tile1"))
    assert [t.source for t in edid.detailed_timings] == ["displayid"]
    assert edid.preferred_resolution == (2560, 2880)  # the only timing
    assert edid.native_resolution == (5120, 2880)  # the whole display, DisplayID params


def test_decoded_fields_of_a_known_blob(read_real_edid: Callable[[str], bytes]) -> None:
    # Spot values read by hand from decoded/dell-p2415q-dp.txt.
    edid = parse_edid(read_real_edid("dell-p2415q-dp"))
    assert edid.version == (1, 4)
    assert edid.digital and edid.bits_per_color == 8 and edid.interface == "DisplayPort"
    assert edid.screen_size_cm == (53, 30)
    assert edid.range_limits is not None
    assert (edid.range_limits.min_v_hz, edid.range_limits.max_v_hz) == (29, 76)
    assert (edid.range_limits.min_h_khz, edid.range_limits.max_h_khz) == (30, 140)
    assert edid.range_limits.max_pixel_clock_mhz == 540
    assert edid.extension_count == 1 and edid.extension_tags == (0x02,)
    first = edid.preferred_timing
    assert first is not None and first.preferred and first.source == "base"
    assert first.pixel_clock_khz == 533_250
    assert first.image_size_mm == (527, 296)
    assert (first.h_front_porch, first.h_sync_width) == (62, 48)
    assert (first.v_front_porch, first.v_sync_width) == (3, 5)
    assert [t.source for t in edid.detailed_timings] == ["base"] + ["cta-861"] * 4


def test_analog_blob(read_real_edid: Callable[[str], bytes]) -> None:
    edid = parse_edid(read_real_edid("dell-e178wfp-vga"))
    assert not edid.digital
    assert edid.bits_per_color is None and edid.interface is None


def test_model_year_and_year_only(read_real_edid: Callable[[str], bytes]) -> None:
    sharp = parse_edid(read_real_edid("sharp-aquos-hdmi"))
    assert (sharp.model_year, sharp.manufacture_year, sharp.manufacture_week) == (2007, None, None)
    denon = parse_edid(read_real_edid("lg-oled55b6v-hdmi-denon-avr-x2300w-hdmi"))
    assert (denon.model_year, denon.manufacture_year, denon.manufacture_week) == (None, 2016, None)


@needs_edid_decode
@pytest.mark.parametrize("name", REAL_BLOBS)
def test_real_blob_matches_live_edid_decode(name: str, edid_blobs: Path) -> None:
    path = edid_blobs / name
    assert EDID_DECODE is not None
    live = subprocess.run(
        [EDID_DECODE, "--skip-sha", str(path)], capture_output=True, text=True, timeout=30
    ).stdout
    edid = parse_edid(path.read_bytes())
    assert parsed_fields(edid) == edid_decode_fields(live)
    expected = edid_decode_timings(live)
    ours = [
        (t.h_active, t.v_active, t.interlaced, t.pixel_clock_khz) for t in edid.detailed_timings
    ]
    assert ours == [timing[:4] for timing in expected]


@needs_edid_decode
@pytest.mark.parametrize("name", REAL_BLOBS)
def test_native_resolution_is_one_edid_decode_names(name: str, edid_blobs: Path) -> None:
    assert EDID_DECODE is not None
    report = subprocess.run(
        [EDID_DECODE, "--skip-hex-dump", "--native-resolution", str(edid_blobs / name)],
        capture_output=True,
        text=True,
        timeout=30,
    ).stdout
    # edid-decode prints one section per source it consulted ("if only Block 0 is
    # parsed", "if the DisplayID Blocks are parsed", ...); ours must be one of those.
    sections = re.findall(r"\nNative Video Resolutions?[^\n]*:\n((?:  \d+x\d+i?\n)+)", report)
    theirs = {
        (int(w), int(h)) for section in sections for w, h in re.findall(r"(\d+)x(\d+)\n", section)
    }
    native = parse_edid((edid_blobs / name).read_bytes()).native_resolution
    if theirs:
        assert native in theirs
    else:
        assert native is None
        assert "No Native Video Resolution was defined" in report


# --------------------------------------------------------------------------- faults


def test_bad_checksum_is_reported_not_rejected(read_real_edid: Callable[[str], bytes]) -> None:
    blob = bytearray(read_real_edid("dell-p2415q-dp"))
    blob[127] ^= 0x01  # 0xe5 -> 0xe4, as edid-decode reports: "0xe4 (should be 0xe5)"
    edid = parse_edid(bytes(blob))
    assert not edid.checksum_valid
    assert edid.problems == ("base block checksum is 0xe4, should be 0xe5",)
    assert edid.display_name == "DELL P2415Q"  # still decoded


def test_bad_extension_checksum_is_reported(read_real_edid: Callable[[str], bytes]) -> None:
    blob = bytearray(read_real_edid("dell-p2415q-dp"))
    blob[255] ^= 0xFF
    edid = parse_edid(bytes(blob))
    assert edid.checksum_valid
    assert len(edid.problems) == 1 and edid.problems[0].startswith("block 1 checksum is 0x14")


def test_missing_extension_block_is_reported(read_real_edid: Callable[[str], bytes]) -> None:
    edid = parse_edid(read_real_edid("dell-p2415q-dp")[:128])
    assert edid.extension_count == 1 and edid.extension_tags == ()
    assert edid.problems == ("declares 1 extension blocks, 0 present",)
    assert [t.source for t in edid.detailed_timings] == ["base"]


def test_trailing_bytes_are_reported(read_real_edid: Callable[[str], bytes]) -> None:
    edid = parse_edid(read_real_edid("dell-2408wfp-dp") + b"\x00" * 5)
    assert edid.problems == ("5 trailing bytes ignored",)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (b"", "EDID is 0 bytes, shorter than one 128-byte block"),
        (EDID_HEADER + bytes(100), "EDID is 108 bytes, shorter than one 128-byte block"),
        (bytes(128), "not an EDID: header is 00 00 00 00 00 00 00 00"),
        (b"\xff" * 256, "not an EDID: header is ff ff ff ff ff ff ff ff"),
    ],
)
def test_malformed_input_raises_protocol_error(data: bytes, message: str) -> None:
    with pytest.raises(ProtocolError) as caught:
        parse_edid(data)
    assert str(caught.value).startswith(message)
    assert caught.value.raw == data
    assert isinstance(caught.value, ValueError) and isinstance(caught.value, LfdError)


def test_accepts_bytearray_and_memoryview(read_real_edid: Callable[[str], bytes]) -> None:
    blob = read_real_edid("hp-lp2275w-dp")
    assert parse_edid(bytearray(blob)) == parse_edid(memoryview(blob)) == parse_edid(blob)


# --------------------------------------------------------------------------- fuzzing


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=1024))
def test_any_bytes_give_an_edid_or_a_protocol_error(data: bytes) -> None:
    try:
        edid = parse_edid(data)
    except ProtocolError as error:
        assert error.raw == data
    else:
        assert edid.raw == data


@settings(max_examples=500, deadline=None)
@given(st.binary(min_size=120, max_size=128 * 5))
def test_any_blob_with_a_header_decodes(tail: bytes) -> None:
    edid = parse_edid(EDID_HEADER + tail)
    assert len(edid.manufacturer_id) == 3
    assert 0 <= edid.product_code <= 0xFFFF
    assert edid.serial_number is None or 0 < edid.serial_number < 2**32
    assert len(edid.extension_tags) <= edid.extension_count
    for timing in edid.detailed_timings:
        assert timing.h_active >= 0 and timing.v_active >= 0
        assert timing.refresh_hz is None or timing.refresh_hz > 0
    if (8 + len(tail)) % 128:
        assert any("trailing bytes" in problem for problem in edid.problems)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.sampled_from(REAL_BLOBS or ["(no shared data)"]),
    st.lists(st.tuples(st.integers(8, 383), st.integers(0, 255)), min_size=1, max_size=40),
)
def test_corrupted_real_blobs_still_decode(name: str, edits: list[tuple[int, int]]) -> None:
    path = EDID_BLOBS / name
    if not path.is_file():
        pytest.skip("real EDID data not found")
    blob = bytearray(path.read_bytes())
    for offset, value in edits:
        if offset < len(blob):
            blob[offset] = value
    edid = parse_edid(bytes(blob))  # must not raise: the header is intact
    assert edid.raw == bytes(blob)


# --------------------------------------------------------------------------- building


def test_built_edid_round_trips() -> None:
    blob = build_edid(
        "LKG",
        0x1234,
        1536,
        2048,
        serial_number=123456,
        manufacture_week=12,
        manufacture_year=2023,
        display_name="LKG Portrait",
        serial_text="LKG-P00123",
        screen_size_cm=(12, 16),
        range_limits=True,
    )
    assert len(blob) == 128 and sum(blob) % 256 == 0
    edid = parse_edid(blob)
    assert edid.problems == () and edid.checksum_valid
    assert (edid.manufacturer_id, edid.product_code, edid.serial_number) == ("LKG", 0x1234, 123456)
    assert (edid.manufacture_week, edid.manufacture_year, edid.model_year) == (12, 2023, None)
    assert (edid.display_name, edid.serial_text) == ("LKG Portrait", "LKG-P00123")
    assert edid.version == (1, 4) and edid.digital and edid.bits_per_color == 8
    assert edid.screen_size_cm == (12, 16)
    assert edid.preferred_resolution == edid.native_resolution == (1536, 2048)
    timing = edid.preferred_timing
    assert timing is not None and timing.image_size_mm == (120, 160)
    assert timing.refresh_hz == pytest.approx(60.0, rel=1e-4)
    assert edid.range_limits is not None
    assert edid.range_limits.min_v_hz <= 60 <= edid.range_limits.max_v_hz


def test_built_edid_model_year_and_ascii_text() -> None:
    edid = parse_edid(
        build_edid(
            "ABC", 7, 800, 480, manufacture_week=0xFF, manufacture_year=2030, ascii_text="x y"
        )
    )
    assert (edid.model_year, edid.manufacture_year) == (2030, None)
    assert edid.ascii_texts == ("x y",) and edid.display_name is None


def test_built_edid_carries_extension_blocks_with_their_checksum() -> None:
    # A CTA-861 block holding one DTD (the native timing of another built EDID).
    donor = build_edid("LKG", 1, 1280, 720)
    cta = bytearray(128)
    cta[0:4] = bytes([0x02, 0x03, 4, 0x00])
    cta[4:22] = donor[54:72]
    blob = build_edid("LKG", 2, 1920, 1080, extensions=[bytes(cta)])
    assert len(blob) == 256 and sum(blob[128:]) % 256 == 0
    edid = parse_edid(blob)
    assert edid.problems == ()
    assert edid.extension_count == 1 and edid.extension_tags == (0x02,)
    assert [(t.source, t.resolution) for t in edid.detailed_timings] == [
        ("base", (1920, 1080)),
        ("cta-861", (1280, 720)),
    ]


@settings(max_examples=200, deadline=None)
@given(
    width=st.integers(1, 4095),
    height=st.integers(1, 4095),
    refresh=st.floats(24.0, 240.0),
    product=st.integers(0, 0xFFFF),
    serial=st.integers(0, 2**32 - 1),
    name=st.text(st.characters(min_codepoint=0x21, max_codepoint=0x7E), max_size=13),
)
def test_build_parse_round_trip_property(
    width: int, height: int, refresh: float, product: int, serial: int, name: str
) -> None:
    try:
        blob = build_edid(
            "LKG",
            product,
            width,
            height,
            refresh_hz=refresh,
            serial_number=serial,
            display_name=name,
        )
    except InputError as error:
        assert "pixel clock" in str(error) or "vertical blanking" in str(error)
        return
    edid = parse_edid(blob)
    assert edid.checksum_valid and edid.problems == ()
    assert edid.preferred_resolution == (width, height)
    assert edid.product_code == product
    assert edid.serial_number == (serial or None)
    assert edid.display_name == name
    timing = edid.preferred_timing
    assert timing is not None and timing.refresh_hz is not None
    # The refresh rate is exact up to the DTD's 10 kHz pixel clock step.
    total = (timing.h_active + timing.h_blank) * (timing.v_active + timing.v_blank)
    assert abs(timing.refresh_hz - refresh) <= 5_000 / total + 1e-9


@pytest.mark.parametrize(
    ("arguments", "problem"),
    [
        ({"manufacturer_id": "lkg"}, "is not three capital letters"),
        ({"manufacturer_id": "LKGF"}, "is not three capital letters"),
        ({"product_code": 70000}, "is not 0-65535"),
        ({"serial_number": -1}, "is not 32-bit"),
        ({"width_px": 7680, "height_px": 4320}, "does not fit a DTD"),
        ({"width_px": 3840, "height_px": 2160, "refresh_hz": 120.0}, "a DTD holds at most"),
        ({"display_name": "Looking Glass 8K"}, "at most 13 characters"),
        ({"display_name": "tab\there"}, "is not printable ASCII"),
        ({"manufacture_week": 60}, "is not 0-54 or 255"),
        ({"screen_size_cm": (300, 10)}, "is not 0-255"),
        ({"refresh_hz": float("nan")}, "is not 1-1000"),
        ({"extensions": [b"\x02" * 100]}, "is 100 bytes, not 128"),
        (
            {"display_name": "a", "serial_text": "b", "ascii_text": "c", "range_limits": True},
            "4 descriptors requested besides the native timing; 3 fit",
        ),
    ],
)
def test_build_edid_rejects_bad_arguments(arguments: dict[str, object], problem: str) -> None:
    base: dict[str, object] = {
        "manufacturer_id": "LKG",
        "product_code": 1,
        "width_px": 1536,
        "height_px": 2048,
    }
    base.update(arguments)
    with pytest.raises(InputError, match=re.escape(problem)):
        build_edid(**base)  # type: ignore[arg-type]


@needs_edid_decode
@pytest.mark.parametrize(
    "arguments",
    [
        {"width_px": 1536, "height_px": 2048, "display_name": "LKG Portrait", "range_limits": True},
        {"width_px": 3840, "height_px": 2160, "display_name": "LKG 16", "screen_size_cm": (35, 20)},
        {"width_px": 1440, "height_px": 2560, "display_name": "LKG Go", "serial_text": "G-1"},
    ],
)
def test_built_edid_passes_edid_decode_conformity_check(
    arguments: dict[str, object], tmp_path: Path
) -> None:
    path = tmp_path / "panel.edid"
    path.write_bytes(build_edid("LKG", 0x0100, **arguments))  # type: ignore[arg-type]
    assert EDID_DECODE is not None
    result = subprocess.run(
        [EDID_DECODE, "--check", "--skip-sha", str(path)], capture_output=True, text=True
    )
    assert result.returncode == 0, result.stdout
    assert "EDID conformity: PASS" in result.stdout
    assert edid_decode_fields(result.stdout) == parsed_fields(parse_edid(path.read_bytes()))
