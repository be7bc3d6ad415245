"""Emulated panels declared as data, and started in-process on ``virtual://``.

An emulated panel is a shipped feature: a kiosk can be set up and tested with no panel
attached. Declare one on the command line (``--emulate gen1=lkg-portrait``) or in a JSON
file, in the spirit of pyvisa-sim's device files::

    {
      "spec": "1.0",
      "protocol": "gen1",              // "gen1" (Looking Glass HID) or "lsp" (serial)
      "profile": "lkg-portrait",       // any --profile name: file, stored serial, model id
      "serial": "LKG-PEMU0001",        // optional; default: the model's prefix + EMU0001
      "faults": {"spec": "1.0", "seed": 1, "faults": [{"kind": "drop_reply", "count": 2}]},
      "chunked": false                 // gen1 only: deliver replies as 64 + 4 bytes
    }
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from lfd.emulation.faults import FaultPlan, read_spec_text
from lfd.errors import InputError

__all__ = [
    "EmulatedPanelSpec",
    "attach_emulated_panel",
    "attach_emulated_panels",
    "parse_emulate_option",
]

SPEC_VERSION = "1.0"


@dataclass(frozen=True, slots=True)
class EmulatedPanelSpec:
    """One emulated panel: protocol, profile, serial, faults."""

    protocol: Literal["gen1", "lsp"]
    profile: str
    serial: str | None = None
    faults: FaultPlan | None = None
    chunked: bool = False

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str | None = None) -> EmulatedPanelSpec:
        where = f"{source}: " if source else ""
        spec = str(data.get("spec", SPEC_VERSION))
        if spec.split(".")[0] != SPEC_VERSION.split(".")[0]:
            raise InputError(
                f"{where}emulated panel spec {spec} is newer than this lfd reads ({SPEC_VERSION})"
            )
        unknown = set(data) - {"spec", "protocol", "profile", "serial", "faults", "chunked"}
        if unknown:
            raise InputError(f"{where}unknown emulated panel fields: {', '.join(sorted(unknown))}")
        protocol = data.get("protocol")
        if protocol not in ("gen1", "lsp"):
            raise InputError(f"{where}protocol must be 'gen1' or 'lsp', not {protocol!r}")
        if not isinstance(data.get("profile"), str):
            raise InputError(f"{where}'profile' (a profile name) is required")
        faults = data.get("faults")
        return cls(
            protocol=protocol,
            profile=data["profile"],
            serial=data.get("serial"),
            faults=FaultPlan.from_dict(faults, source=source) if faults else None,
            chunked=bool(data.get("chunked", False)),
        )


def parse_emulate_option(text: str) -> EmulatedPanelSpec:
    """``gen1=PROFILE``, ``lsp=PROFILE`` or the path of a JSON spec file."""
    if "=" in text and not Path(text).is_file():
        protocol, _, profile = text.partition("=")
        if protocol not in ("gen1", "lsp"):
            raise InputError(f"--emulate {text!r}: protocol must be gen1 or lsp")
        return EmulatedPanelSpec(protocol=protocol, profile=profile)  # type: ignore[arg-type]
    path = Path(text)
    try:
        data = json.loads(read_spec_text(path, "emulated panel spec"))
    except json.JSONDecodeError as error:
        raise InputError(
            f"malformed JSON at line {error.lineno}: {error.msg}", path=str(path)
        ) from None
    if not isinstance(data, dict):
        raise InputError("an emulated panel spec is a JSON object", path=str(path))
    return EmulatedPanelSpec.from_dict(data, source=str(path))


def emulated_serial(profile_name: str, serial: str | None, index: int = 1) -> tuple[Any, str]:
    """The profile for an emulated unit and its serial (the model's prefix + ``EMU`` + index)."""
    from lfd.profiles import resolve_profile
    from lfd.profiles.catalog import MODELS

    profile = resolve_profile(profile_name)
    if serial is None:
        serial = profile.identity.serial
    if not serial:
        model = next((m for m in MODELS if m.model_id == profile.identity.model), None)
        prefix = model.serial_prefixes[-1] if model else "EMU-"
        serial = f"{prefix}EMU{index:04d}"
    return profile, serial


def build_emulated_device(spec: EmulatedPanelSpec, index: int = 1) -> tuple[Any, str]:
    """The device object for a spec and the unit's serial."""
    from lfd.profiles import profile_to_visual_json

    profile, serial = emulated_serial(spec.profile, spec.serial, index)
    visual = profile_to_visual_json(profile)
    visual["serial"] = serial
    if spec.protocol == "gen1":
        from lfd.emulation.gen1 import EmulatedGen1Panel

        return EmulatedGen1Panel(visual, spec.faults, chunked=spec.chunked), serial
    from lfd.emulation.serial_panel import EmulatedSerialPanel, parameters_from_visual_json

    identity = {
        "vendor": profile.identity.vendor,
        "model": profile.identity.model,
        "serial": serial,
    }
    return EmulatedSerialPanel(parameters_from_visual_json(visual), identity, spec.faults), serial


def attach_emulated_panel(spec: EmulatedPanelSpec, index: int = 1) -> str:
    """Attach an emulated panel to ``virtual://emulated-<index>``; return its URL."""
    from lfd.transport.virtual import attach_device

    device, serial = build_emulated_device(spec, index)
    if spec.protocol == "gen1":
        from firmware_protocols.looking_glass_hid import PRODUCT_ID, PRODUCT_STRING, VENDOR_ID

        url = attach_device(
            f"emulated-{index}",
            device,
            vid=VENDOR_ID,
            pid=PRODUCT_ID,
            serial="C",
            product=PRODUCT_STRING,
            manufacturer="lfd emulation",
            replace=True,
        )
    else:
        url = attach_device(
            f"emulated-{index}",
            device,
            serial=serial,
            product="LSP panel",
            manufacturer="lfd emulation",
            replace=True,
        )
    return str(url)


def attach_emulated_panels(texts: list[str] | tuple[str, ...]) -> list[str]:
    """Attach one emulated panel per ``--emulate`` value (``virtual://emulated-1`` ...)."""
    return [
        attach_emulated_panel(parse_emulate_option(text), index)
        for index, text in enumerate(texts, start=1)
    ]
