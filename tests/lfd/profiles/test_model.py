"""Profile validation beyond the raw fields: derived render parameters, types, finite JSON."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from lfd.errors import ProfileError
from lfd.profiles import (
    dumps_visual_json,
    list_templates,
    load_profile_file,
    load_template,
    loads_profile,
    profile_from_dict,
    profile_to_visual_json,
    render_parameters,
)
from lfd.profiles.jsontext import MAX_INTEGER_DIGITS, decode_json_object, non_finite_path


def _visual(**changes: object) -> str:
    document = profile_to_visual_json(load_template("lkg-portrait"))
    document["serial"] = "LKG-P12345"
    document.update(changes)
    return json.dumps(document)


def _lfd(**changes: object) -> str:
    document = json.loads(load_template("lkg-portrait").to_json())
    document.update(changes)
    return json.dumps(document)


def test_every_template_and_real_calibration_has_plausible_derived_parameters(
    shared_data: Path,
) -> None:
    profiles = [load_template(name) for name in list_templates()]
    verbatim = sorted((shared_data / "looking_glass_calibration" / "verbatim").glob("*visual.json"))
    profiles += [load_profile_file(path) for path in verbatim]
    assert len(profiles) >= len(list_templates()) + 2
    for profile in profiles:
        params = render_parameters(profile)
        assert 1 <= abs(params.pitch) <= 3 * profile.panel.width
        assert math.isfinite(params.tilt) and abs(params.tilt) <= profile.panel.height


@pytest.mark.parametrize(
    ("changes", "needle"),
    [
        ({"DPI": {"value": 1e-308}}, "derived pitch' (lenticules across the screen"),
        ({"pitch": {"value": 9000.0}}, "outside 1..4608"),
        ({"slope": {"value": 1e-4}, "DPI": {"value": 1.0}}, "derived tilt"),
    ],
)
def test_raw_fields_in_range_but_derived_parameters_not_are_refused(
    changes: dict[str, object], needle: str
) -> None:
    with pytest.raises(ProfileError, match=None) as caught:
        loads_profile(_visual(**changes))
    assert needle in str(caught.value)
    assert "{'identity'" not in str(caught.value)  # the document itself is not echoed


@pytest.mark.parametrize("value", [True, False, "1"])
def test_booleans_and_text_are_not_integers(value: object) -> None:
    with pytest.raises(ProfileError, match=r"schema_version.*expected a number"):
        loads_profile(_lfd(schema_version=value))


def test_text_and_booleans_are_refused_in_number_fields_of_lfd_profiles() -> None:
    panel = json.loads(_lfd())["panel"]
    for key, value in (("width", "1536"), ("dpi", True), ("height", 2048.5)):
        with pytest.raises(ProfileError, match=f"panel.{key}"):
            loads_profile(_lfd(panel={**panel, key: value}))


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ('{"a": NaN}', "a"),
        ('{"a": {"b": [1, Infinity]}}', "a.b[1]"),
        ('{"a": -Infinity}', "a"),
        ('{"x": [[1e400]]}', "x[0][0]"),
    ],
)
def test_non_finite_numbers_are_refused_with_their_field(text: str, field: str) -> None:
    with pytest.raises(ProfileError, match="not a finite number") as caught:
        decode_json_object(text, source="f.json")
    assert caught.value.field == field and caught.value.source == "f.json"


def test_long_integers_and_deep_nesting_are_profile_errors() -> None:
    assert decode_json_object('{"a": ' + "9" * MAX_INTEGER_DIGITS + "}")["a"] == int(
        "9" * MAX_INTEGER_DIGITS
    )
    with pytest.raises(ProfileError, match="21 digits"):
        decode_json_object('{"a": -' + "9" * (MAX_INTEGER_DIGITS + 1) + "}")
    with pytest.raises(ProfileError, match="nested too deeply"):
        decode_json_object('{"a": ' + "[" * 100_000 + "]" * 100_000 + "}")


def test_non_finite_path_walks_without_recursion() -> None:
    deep: object = float("nan")
    for _ in range(50_000):
        deep = [deep]
    assert non_finite_path({"k": deep}) == "k" + "[0]" * 50_000
    assert non_finite_path({"k": [1.0, {"x": "nan"}]}) is None


def test_no_export_carries_a_bare_nan() -> None:
    good = load_template("lkg-portrait")
    with pytest.raises(ProfileError, match="field 'extensions': x is not a finite number"):
        profile_from_dict({**good.model_dump(), "extensions": {"x": float("nan")}})
    # Even a profile built without validation cannot be written with a bare NaN.
    forged = good.model_construct(**{**dict(good), "extensions": {"looking_glass": {
        "extra_fields": {"mystery": float("nan")}}}})  # fmt: skip
    with pytest.raises(ProfileError, match="not finite"):
        dumps_visual_json(forged)
    json.loads(dumps_visual_json(good))  # strict JSON for the real thing
