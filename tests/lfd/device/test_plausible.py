"""lfd.device.plausible: values a unit's model cannot have are refused, real units pass."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from firmware_protocols.looking_glass_hid import encode_calibration_json, encode_eeprom_image
from lfd.cli import main
from lfd.device import read_panel
from lfd.device.plausible import PlausibleRange, check_plausible_calibration, plausible_ranges
from lfd.emulation import EmulatedGen1Panel
from lfd.errors import ProtocolError
from lfd.profiles import load_template, profile_to_visual_json
from lfd.profiles.catalog import MODELS, model_from_panel, model_from_serial
from lfd.profiles.looking_glass import profile_from_visual_json
from lfd.transport import attached_device

FIELDS = ("pitch", "slope", "center", "viewCone", "DPI", "screenW", "screenH")


def test_every_published_unit_calibration_is_plausible_for_its_model(shared_data: Path) -> None:
    records = json.loads(
        (shared_data / "looking_glass_calibration/collected_calibrations.json").read_text()
    )["entries"]
    checked = 0
    for record in records:
        model = model_from_serial(record.get("serial")) or (
            model_from_panel(record["screenW"], record["screenH"], record["DPI"])
            if record.get("screenW")
            else None
        )
        ranges = {r.field: r for r in plausible_ranges(model.model_id if model else None)}
        for name in FIELDS:
            if record.get(name) is not None:
                assert ranges[name].contains(record[name]), (record["device"], name, ranges[name])
                checked += 1
    assert checked >= 40  # 8 records, most fields each


def test_every_template_is_inside_its_own_ranges_and_the_envelope() -> None:
    envelope = plausible_ranges(None)
    for model in MODELS:
        profile = load_template(model.model_id)
        check_plausible_calibration(profile, source=model.model_id)
        values = profile_to_visual_json(profile)
        for plausible in envelope:
            value = values[plausible.field]
            value = value["value"] if isinstance(value, dict) else value
            assert plausible.contains(value), (model.model_id, plausible)


def test_ranges_are_inclusive_and_slope_is_checked_by_magnitude() -> None:
    slope = PlausibleRange("slope", 6.0, 8.0, magnitude=True)
    assert slope.contains(-7.0) and slope.contains(7.0) and slope.contains(-6.0)
    assert not slope.contains(-5.9) and not slope.contains(8.01)
    assert slope.describe() == "|slope| 6..8"


def _portrait(serial: str = "LKG-P00042") -> dict[str, Any]:
    visual = profile_to_visual_json(load_template("lkg-portrait"))
    visual["serial"] = serial
    return visual


def _flip_in_eeprom(visual: dict[str, Any], text: bytes, index: int, bit: int) -> bytes:
    image = bytearray(encode_eeprom_image(encode_calibration_json(visual)))
    at = bytes(image).index(text) + index
    image[at] ^= 1 << bit
    return bytes(image)


def test_a_bit_that_reads_wrong_every_time_is_refused_naming_field_value_and_range() -> None:
    visual = _portrait()
    assert visual["pitch"] == {"value": 52.0}
    # '5' (0x35) with bit 0 flipped reads '4' (0x34): 52.0 becomes 42.0 on every read.
    image = _flip_in_eeprom(visual, b'"pitch":{"value":52.0', len(b'"pitch":{"value":'), 0)
    assert b'"pitch":{"value":42.0' in image
    panel = EmulatedGen1Panel.from_eeprom_image(image)  # the same bytes on every read
    with attached_device("gen1-flipped", panel) as url, pytest.raises(ProtocolError) as caught:
        read_panel(url, reply_timeout=0.05)
    message = str(caught.value)
    assert "pitch 42," in message and "Looking Glass Portrait" in message
    assert "46.8..57.2" in message and "\n" not in message


def test_a_wrong_panel_size_for_the_serials_model_is_refused() -> None:
    visual = _portrait()
    visual["screenW"] = {"value": 1537}
    with pytest.raises(ProtocolError, match=r"screenW 1537, outside .* \(1536\.\.1536\)"):
        check_plausible_calibration(
            profile_from_visual_json(visual, source="x"), source="hid://04d8:ef7e"
        )


def test_an_unknown_model_is_held_to_the_envelope_of_all_models() -> None:
    visual = _portrait(serial="00297")
    visual["screenW"], visual["screenH"] = {"value": 1000}, {"value": 1000}
    visual["pitch"] = {"value": 120.0}
    pattern = r"pitch 120, outside .* any Looking Glass model \(34\.25\.\.88\.77\)"
    with pytest.raises(ProtocolError, match=pattern):
        check_plausible_calibration(profile_from_visual_json(visual, source="x"), source="u")


def test_lfd_detect_says_so_in_one_line_and_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    visual = _portrait()
    visual["slope"] = {"value": -6.0}  # '7' read as '6': bit 0 of 0x37
    profile_file = tmp_path / "visual.json"
    profile_file.write_text(json.dumps(visual))
    code = main(["detect", "--emulate", f"gen1={profile_file}", "--no-monitors"])
    captured = capsys.readouterr()
    assert code == 2, captured
    lines = [line for line in (captured.out + captured.err).splitlines() if "slope" in line]
    assert len(lines) == 1 and "slope -6," in lines[0] and "|slope| 6.16..7.84" in lines[0]
    assert "Traceback" not in captured.err
