"""Looking Glass ``visual.json`` import and export (configVersion 1.0 and 3.0).

The container (`looking-glass-notes.md` §1.1–1.2): a JSON object whose numeric fields
are wrapped as ``{"value": x}`` (real files also write bare numbers, and ints for
booleans), with ``configVersion`` and ``serial`` as plain strings and
``subpixelCells`` as a plain array. HoloPlay Bridge hands the same object over as a
JSON *string*, which is accepted too.

Every number survives a round trip bit for bit: Python floats carry the file's
doubles exactly, booleans are written back as ``1.0``/``0.0`` (or the integer form
the file used), and fields lfd does not model are kept in
``profile.extensions["looking_glass"]`` and written back.
"""

from __future__ import annotations

import json
import math
from typing import Any

from pydantic import ValidationError

from lfd.errors import ProfileError
from lfd.profiles.catalog import model_from_panel, model_from_serial
from lfd.profiles.jsontext import decode_json_object
from lfd.profiles.model import (
    DisplayProfile,
    Provenance,
    QuiltPreset,
    SubpixelCell,
    profile_error_from_validation,
)

__all__ = [
    "LOOKING_GLASS_VENDOR",
    "dumps_visual_json",
    "is_visual_json",
    "profile_from_visual_json",
    "profile_to_visual_json",
]

LOOKING_GLASS_VENDOR = "Looking Glass Factory"

#: Fields lfd models, in the order Looking Glass software writes them.
_NUMERIC_FIELDS = (
    "pitch",
    "slope",
    "center",
    "fringe",
    "viewCone",
    "invView",
    "verticalAngle",
    "DPI",
    "screenW",
    "screenH",
    "flipImageX",
    "flipImageY",
    "flipSubp",
)
_REQUIRED = ("pitch", "slope", "center", "DPI", "screenW", "screenH")
_FLAGS = ("invView", "flipImageX", "flipImageY", "flipSubp")
_CELL_KEYS = ("ROffsetX", "ROffsetY", "GOffsetX", "GOffsetY", "BOffsetX", "BOffsetY")
_KNOWN = {
    "configVersion",
    "serial",
    "CellPatternMode",
    "cellPatternMode",
    "subpixelCells",
    *_NUMERIC_FIELDS,
}


def is_visual_json(data: Any) -> bool:
    """Whether a decoded JSON object looks like a Looking Glass calibration."""
    return (
        isinstance(data, dict)
        and "pitch" in data
        and "slope" in data
        and "schema_version" not in data
    )


def _number(raw: dict[str, Any], key: str, source: str | None) -> float | int | None:
    if key not in raw:
        return None
    value = raw[key]
    if isinstance(value, dict):
        if "value" not in value:
            raise ProfileError('expected {"value": <number>}', field=key, source=source)
        value = value["value"]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ProfileError(
            f"expected a number, got {json.dumps(value)[:40]}", field=key, source=source
        )
    if isinstance(value, float) and not math.isfinite(value):
        raise ProfileError(f"must be finite (got {value})", field=key, source=source)
    return value


def _flag(value: float | int | None, key: str, default: bool, source: str | None) -> bool:
    if value is None:
        return default
    if value not in (0, 1):
        raise ProfileError(f"must be 0 or 1 (got {value})", field=key, source=source)
    return bool(value)


def _integer(value: float | int, key: str, source: str | None) -> int:
    if float(value) != int(value):
        raise ProfileError(
            f"must be a whole number of pixels (got {value})", field=key, source=source
        )
    return int(value)


def profile_from_visual_json(
    data: Any,
    *,
    source: str | None = None,
    provenance: Provenance | None = None,
    quilt: QuiltPreset | None = None,
) -> DisplayProfile:
    """Build a profile from a Looking Glass calibration.

    Parameters
    ----------
    data
        The decoded object, or its JSON text (str/bytes; a Bridge double-encoded string works).
    source
        Where it came from (a path), named in errors and kept as provenance origin.
    provenance
        Defaults to ``source="import"``.
    quilt
        The quilt preset; defaults to the model template's (found from the serial prefix,
        else from the panel size), else a generic 5x9 preset for the panel's aspect.

    Raises
    ------
    ProfileError
        Malformed JSON, a missing required field (pitch, slope, center, DPI, screenW,
        screenH), a non-number, NaN/inf, a flag not 0/1, slope 0, DPI ≤ 0, absurd sizes,
        an unknown CellPatternMode, malformed subpixelCells. One line, naming the field.
    """
    raw = decode_json_object(data, source=source)
    numbers = {key: _number(raw, key, source) for key in _NUMERIC_FIELDS}
    for key in _REQUIRED:
        if numbers[key] is None:
            raise ProfileError("required field is missing", field=key, source=source)
    serial = raw.get("serial")
    if serial is not None and not isinstance(serial, str):
        raise ProfileError("expected a string", field="serial", source=source)
    mode_key = (
        "cellPatternMode"
        if "cellPatternMode" in raw and "CellPatternMode" not in raw
        else "CellPatternMode"
    )
    mode_value = _number(raw, mode_key, source)
    mode = 0 if mode_value is None else mode_value
    if mode not in (0, 1, 2, 3, 4):
        raise ProfileError(
            f"unknown CellPatternMode {mode} (known: 0-4)", field=mode_key, source=source
        )
    cells = _cells(raw.get("subpixelCells"), source)

    width = _integer(numbers["screenW"], "screenW", source)  # type: ignore[arg-type]
    height = _integer(numbers["screenH"], "screenH", source)  # type: ignore[arg-type]
    dpi = float(numbers["DPI"])  # type: ignore[arg-type]
    model = model_from_serial(serial) or model_from_panel(width, height, dpi)
    model_id = model.model_id if model else "looking-glass-unknown"
    if quilt is None:
        quilt = _default_quilt(model_id, width, height)

    extras = {key: value for key, value in raw.items() if key not in _KNOWN}
    # int vs float as the file wrote it (``1`` vs ``1.0``), so an export writes it back alike.
    forms = {
        key: type(numbers[key]).__name__ for key in _NUMERIC_FIELDS if numbers[key] is not None
    }
    if mode_value is not None:
        forms["CellPatternMode"] = type(mode_value).__name__
    wrapped = {key: isinstance(raw.get(key), dict) for key in _NUMERIC_FIELDS if key in raw}
    looking_glass: dict[str, Any] = {
        "configVersion": raw.get("configVersion"),
        "number_forms": forms,
        "wrapped": wrapped,
        "mode_key": mode_key,
    }
    if extras:
        looking_glass["extra_fields"] = extras

    document = {
        "identity": {"vendor": LOOKING_GLASS_VENDOR, "model": model_id, "serial": serial},
        "panel": {
            "width": width,
            "height": height,
            "dpi": dpi,
            "subpixel_order": "BGR"
            if _flag(numbers["flipSubp"], "flipSubp", False, source)
            else "RGB",
            "cell_pattern_mode": int(mode),
            "subpixel_cells": cells,
        },
        "lens": {
            "pitch": float(numbers["pitch"]),  # type: ignore[arg-type]
            "slope": float(numbers["slope"]),  # type: ignore[arg-type]
            "center": float(numbers["center"]),  # type: ignore[arg-type]
            "fringe": float(numbers["fringe"] or 0.0),
            "vertical_angle": float(numbers["verticalAngle"] or 0.0),
            "inv_view": _flag(numbers["invView"], "invView", True, source),
            "flip_image_x": _flag(numbers["flipImageX"], "flipImageX", False, source),
            "flip_image_y": _flag(numbers["flipImageY"], "flipImageY", False, source),
        },
        "viewing": {
            "view_cone": float(numbers["viewCone"]) if numbers["viewCone"] is not None else 40.0,
            "quilt": quilt,
        },
        "provenance": provenance
        or Provenance(source="import", origin=source, method="Looking Glass visual.json"),
        "extensions": {"looking_glass": looking_glass},
    }
    try:
        return DisplayProfile.model_validate(document)
    except ValidationError as error:
        # Name the field as the file does (DPI, not panel.dpi).
        translated = profile_error_from_validation(error, source=None)
        field = _LFD_TO_LG.get(translated.field or "", translated.field)
        raise ProfileError(translated.problem, field=field, source=source) from None


_LFD_TO_LG = {
    "panel.width": "screenW",
    "panel.height": "screenH",
    "panel.dpi": "DPI",
    "panel.cell_pattern_mode": "CellPatternMode",
    "lens.pitch": "pitch",
    "lens.slope": "slope",
    "lens.center": "center",
    "lens.fringe": "fringe",
    "lens.vertical_angle": "verticalAngle",
    "viewing.view_cone": "viewCone",
    # The panel's only whole-object check: CellPatternMode > 0 needs subpixelCells.
    "panel": "CellPatternMode",
}


def _cells(value: Any, source: str | None) -> tuple[SubpixelCell, ...]:
    if value is None:
        return ()
    if not isinstance(value, list):
        raise ProfileError("expected an array of cells", field="subpixelCells", source=source)
    if len(value) > 10:
        raise ProfileError(
            f"at most 10 cells (got {len(value)})", field="subpixelCells", source=source
        )
    cells = []
    for index, cell in enumerate(value):
        field = f"subpixelCells[{index}]"
        if not isinstance(cell, dict):
            raise ProfileError("expected an object", field=field, source=source)
        numbers = {}
        for key in _CELL_KEYS:
            number = _number(cell, key, source) if key in cell else None
            if number is None:
                raise ProfileError(f"missing {key}", field=field, source=source)
            numbers[key] = float(number)
        if abs(max(numbers.values(), key=abs)) > 4:
            raise ProfileError("offsets must be within ±4 pixels", field=field, source=source)
        cells.append(
            SubpixelCell(
                r_offset_x=numbers["ROffsetX"],
                r_offset_y=numbers["ROffsetY"],
                g_offset_x=numbers["GOffsetX"],
                g_offset_y=numbers["GOffsetY"],
                b_offset_x=numbers["BOffsetX"],
                b_offset_y=numbers["BOffsetY"],
            )
        )
    return tuple(cells)


def _default_quilt(model_id: str, width: int, height: int) -> QuiltPreset:
    # Local import: the library reads files; keep this module importable on its own.
    from lfd.profiles.library import template_quilt

    preset = template_quilt(model_id)
    if preset is not None:
        return preset
    # Unknown model: a 5x9 (45-view) quilt whose tiles have the panel's aspect (clamped, so an
    # absurd panel size is reported as such by the panel's validation, not here).
    aspect = min(max(width / height, 0.01), 100.0) if width > 0 and height > 0 else 1.0
    return QuiltPreset(columns=5, rows=9, width=4096, height=4096, aspect=round(aspect, 5))


def profile_to_visual_json(
    profile: DisplayProfile, *, config_version: str | None = None
) -> dict[str, Any]:
    """The Looking Glass calibration object for a profile.

    Parameters
    ----------
    config_version
        "1.0" or "3.0"; defaults to the imported file's version, else "3.0" when the panel
        has subpixel cells and "1.0" otherwise. 3.0 writes CellPatternMode and subpixelCells.
    """
    lg = profile.extensions.get("looking_glass", {})
    version = (
        config_version
        or lg.get("configVersion")
        or ("3.0" if profile.panel.subpixel_cells else "1.0")
    )
    if version not in ("1.0", "3.0"):
        raise ProfileError(
            f"unsupported configVersion '{version}' (1.0 or 3.0)", field="configVersion"
        )
    forms: dict[str, str] = lg.get("number_forms", {})
    wrapped: dict[str, bool] = lg.get("wrapped", {})
    panel, lens = profile.panel, profile.lens

    def form(key: str, value: float) -> float | int:
        return int(value) if forms.get(key) == "int" and float(value).is_integer() else float(value)

    values: dict[str, Any] = {
        "pitch": form("pitch", lens.pitch),
        "slope": form("slope", lens.slope),
        "center": form("center", lens.center),
        "fringe": form("fringe", lens.fringe),
        "viewCone": form("viewCone", profile.viewing.view_cone),
        "invView": form("invView", lens.inv_view),
        "verticalAngle": form("verticalAngle", lens.vertical_angle),
        "DPI": form("DPI", panel.dpi),
        "screenW": form("screenW", panel.width),
        "screenH": form("screenH", panel.height),
        "flipImageX": form("flipImageX", lens.flip_image_x),
        "flipImageY": form("flipImageY", lens.flip_image_y),
        "flipSubp": form("flipSubp", panel.subpixel_order == "BGR"),
    }
    out: dict[str, Any] = {"configVersion": version, "serial": profile.identity.serial or ""}
    for key, value in values.items():
        # Keep the file's choice of wrapped vs bare numbers; default to wrapped.
        out[key] = {"value": value} if wrapped.get(key, True) else value
    if version == "3.0" or panel.cell_pattern_mode or panel.subpixel_cells:
        mode_key = lg.get("mode_key", "CellPatternMode")
        mode = panel.cell_pattern_mode
        out[mode_key] = {"value": mode if forms.get("CellPatternMode") == "int" else float(mode)}
        out["subpixelCells"] = [
            {
                "ROffsetX": c.r_offset_x,
                "ROffsetY": c.r_offset_y,
                "GOffsetX": c.g_offset_x,
                "GOffsetY": c.g_offset_y,
                "BOffsetX": c.b_offset_x,
                "BOffsetY": c.b_offset_y,
            }
            for c in panel.subpixel_cells
        ]
    out.update(lg.get("extra_fields", {}))
    return out


def dumps_visual_json(profile: DisplayProfile, *, config_version: str | None = None) -> str:
    """``profile_to_visual_json`` as indented JSON text (floats written with ``repr``: exact)."""
    document = profile_to_visual_json(profile, config_version=config_version)
    try:
        # allow_nan=False: a bare NaN is not JSON, and Looking Glass software cannot read it.
        return json.dumps(document, indent=4, allow_nan=False) + "\n"
    except ValueError:
        raise ProfileError(
            "holds a number that is not finite (NaN or infinity); JSON cannot carry it",
            source=profile.name,
        ) from None
