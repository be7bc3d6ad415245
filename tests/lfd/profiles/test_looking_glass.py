"""visual.json import/export against the real calibration files, and bad input."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lfd.errors import LfdError, ProfileError
from lfd.profiles import (
    dumps_visual_json,
    load_profile_file,
    profile_from_visual_json,
    profile_to_visual_json,
    render_parameters,
)

VERBATIM = "looking_glass_calibration/verbatim"
PORTRAIT = "ShinghoiXu__Processing2Hologram__LKG_calibration__visual.json"
GEN3 = "mistergiantmedia__QuiltConverter__visual.json"


def _walk_numbers(value, path=""):
    if isinstance(value, dict):
        for key, item in value.items():
            yield from _walk_numbers(item, f"{path}.{key}")
    elif isinstance(value, list):
        for index, item in enumerate(value):
            yield from _walk_numbers(item, f"{path}[{index}]")
    elif isinstance(value, int | float) and not isinstance(value, bool):
        yield path, value


@pytest.mark.parametrize("name", [PORTRAIT, GEN3])
def test_real_file_round_trip_is_bit_exact(shared_data: Path, name: str) -> None:
    path = shared_data / VERBATIM / name
    original = json.loads(path.read_text())
    profile = load_profile_file(path)
    exported = json.loads(dumps_visual_json(profile))
    assert exported == original
    # Same numbers bit for bit, and the same int/float form the file used.
    before, after = dict(_walk_numbers(original)), dict(_walk_numbers(exported))
    assert before.keys() == after.keys()
    for key, value in before.items():
        assert type(after[key]) is type(value), key
        assert math.copysign(1, after[key]) == math.copysign(1, value)
        assert float(after[key]).hex() == float(value).hex(), key


def test_portrait_known_values(shared_data: Path) -> None:
    profile = load_profile_file(shared_data / VERBATIM / PORTRAIT)
    assert profile.identity.serial == "LKG-PORT-05935"
    assert profile.identity.model == "lkg-portrait"
    assert (profile.panel.width, profile.panel.height, profile.panel.dpi) == (1536, 2048, 324.0)
    assert profile.lens.pitch == 52.56046553048362
    assert profile.lens.slope == -7.1423088016812
    assert profile.lens.center == 0.47345216539737284
    assert profile.lens.inv_view is True
    assert profile.panel.subpixel_order == "RGB"
    # Quilt preset comes from the Portrait template: 8x6 views, 3360x3360, aspect 0.75.
    quilt = profile.viewing.quilt
    assert (quilt.columns, quilt.rows, quilt.width, quilt.height, quilt.aspect) == (
        8,
        6,
        3360,
        3360,
        0.75,
    )
    params = render_parameters(profile)
    # pitch' = pitch · W/DPI · cos(atan(1/slope)), computed independently here.
    slope = -7.1423088016812
    expected_pitch = 52.56046553048362 * 1536 / 324 * (1 / math.sqrt(1 + 1 / slope**2))
    assert params.pitch == pytest.approx(expected_pitch, rel=1e-14)
    assert params.tilt == pytest.approx(2048 / (1536 * slope), rel=1e-14)
    assert params.subp == pytest.approx(1 / (3 * 1536), rel=1e-15)
    assert (params.red_index, params.blue_index) == (0, 2)


def test_gen3_cells_and_inv_view(shared_data: Path) -> None:
    profile = load_profile_file(shared_data / VERBATIM / GEN3)
    assert profile.identity.model == "lkg-16-gen3-landscape"
    assert profile.lens.inv_view is False  # this real unit reports invView 0.0
    assert profile.panel.cell_pattern_mode == 2
    assert len(profile.panel.subpixel_cells) == 2
    cell = profile.panel.subpixel_cells[1]
    assert (cell.r_offset_x, cell.r_offset_y, cell.b_offset_y) == (-0.3100000023841858, -0.25, 0.25)
    assert render_parameters(profile).cells[0][:2] == (-0.3100000023841858, 0.25)


def test_bridge_double_encoded_string_and_bare_numbers() -> None:
    inner = {
        "serial": "LKG-2K-04409",
        "pitch": 47.56401443481445,
        "slope": -5.48,
        "center": 0.37,
        "DPI": 338,
        "screenW": 2560,
        "screenH": 1600,
        "invView": 1,
    }
    profile = profile_from_visual_json(json.dumps(json.dumps(inner)))
    assert profile.identity.model == "lkg-8.9-gen1"
    assert profile.lens.pitch == 47.56401443481445
    out = profile_to_visual_json(profile)
    assert out["pitch"] == 47.56401443481445  # bare numbers stay bare
    assert out["invView"] == 1 and isinstance(out["invView"], int)


def test_flip_subp_and_flip_x_reach_render_parameters() -> None:
    base = {"pitch": 50, "slope": -7, "center": 0.1, "DPI": 283, "screenW": 3840, "screenH": 2160}
    plain = render_parameters(profile_from_visual_json(base))
    flipped = render_parameters(profile_from_visual_json({**base, "flipSubp": 1, "flipImageX": 1}))
    assert (flipped.red_index, flipped.blue_index) == (2, 0)
    assert flipped.tilt == -plain.tilt
    assert flipped.subp == plain.subp


def test_unknown_fields_survive_export() -> None:
    data = {
        "pitch": 50,
        "slope": -7,
        "center": 0,
        "DPI": 283,
        "screenW": 3840,
        "screenH": 2160,
        "vendorNote": {"value": 3},
        "configVersion": "3.0",
    }
    out = profile_to_visual_json(profile_from_visual_json(data))
    assert out["vendorNote"] == {"value": 3}
    assert out["configVersion"] == "3.0"
    assert out["CellPatternMode"] == {"value": 0.0} and out["subpixelCells"] == []


GOOD = {
    "pitch": 50.0,
    "slope": -7.0,
    "center": 0.5,
    "DPI": 283.0,
    "screenW": 3840.0,
    "screenH": 2160.0,
}


@pytest.mark.parametrize(
    ("change", "field", "needle"),
    [
        ({"slope": 0.0}, "slope", "non-zero"),
        ({"DPI": 0.0}, "DPI", "greater than 0"),
        ({"DPI": -324.0}, "DPI", "greater than 0"),
        ({"screenW": 10**7}, "screenW", "less than or equal"),
        ({"screenH": 0}, "screenH", "greater than or equal"),
        ({"screenW": 1536.5}, "screenW", "whole number"),
        ({"pitch": "fifty"}, "pitch", "expected a number"),
        ({"pitch": {"val": 3}}, "pitch", "value"),
        ({"invView": 2}, "invView", "0 or 1"),
        ({"CellPatternMode": 7}, "CellPatternMode", "unknown CellPatternMode"),
        ({"CellPatternMode": 2}, "CellPatternMode", "subpixel cell"),
        ({"subpixelCells": [{"ROffsetX": 1}]}, "subpixelCells[0]", "missing"),
        ({"subpixelCells": "cells"}, "subpixelCells", "array"),
        ({"viewCone": 400.0}, "viewCone", "less than 180"),
        ({"serial": 5}, "serial", "string"),
    ],
)
def test_bad_fields_are_named(change: dict, field: str, needle: str) -> None:
    with pytest.raises(ProfileError) as caught:
        profile_from_visual_json({**GOOD, **change}, source="bad.json")
    error = caught.value
    assert error.field == field
    assert needle in str(error)
    assert "\n" not in str(error)
    assert str(error).startswith("bad.json: ")
    assert isinstance(error, ValueError)


@pytest.mark.parametrize("missing", ["pitch", "slope", "center", "DPI", "screenW", "screenH"])
def test_missing_required_field(missing: str) -> None:
    data = {k: v for k, v in GOOD.items() if k != missing}
    with pytest.raises(ProfileError, match="required field is missing") as caught:
        profile_from_visual_json(data)
    assert caught.value.field == missing


@pytest.mark.parametrize(
    "text", ['{"pitch": NaN, "slope": -7}', '{"pitch": Infinity}', "[1, 2]", "{", "", "null"]
)
def test_malformed_or_non_finite_json(text: str) -> None:
    with pytest.raises(ProfileError):
        profile_from_visual_json(text)


@settings(max_examples=300, deadline=None)
@given(
    st.dictionaries(
        st.sampled_from(
            [*GOOD, "invView", "CellPatternMode", "subpixelCells", "serial", "viewCone"]
        ),
        st.one_of(
            st.none(),
            st.booleans(),
            st.integers(),
            st.floats(allow_nan=True),
            st.text(max_size=5),
            st.lists(st.integers(), max_size=2),
            st.fixed_dictionaries({"value": st.floats()}),
        ),
    )
)
def test_any_object_gives_a_profile_or_a_profile_error(data: dict) -> None:
    try:
        profile = profile_from_visual_json({**GOOD, **data})
    except LfdError as error:
        assert isinstance(error, ProfileError)
        assert "\n" not in str(error)
    else:
        assert math.isfinite(profile.lens.pitch) and profile.lens.slope != 0
