"""The catalog of known panel models and how to recognise them from a serial.

Serial prefixes and hardware names are from LKG-Toolkit ``Device/Calibration.cs`` and
``Device/LKGDeviceType.cs`` and looking-glass-webxr ``LookingGlassConfig.ts``
(`looking-glass-notes.md` §1.3). The per-model nominal values (panel, DPI, view
cone, quilt preset, typical lens) live as template profiles in the ``profiles/``
data folder, one file per model id listed here (:mod:`lfd.profiles.library`).

Not in the catalog, because no public source gives their nominal lens values: the Go in
landscape (serial prefix ``LKG-G``, 2560x1440, reserved in LKG-Toolkit), the prototype
(``LKG-Q``), the 27" Gen3 units (Kitware's ``27_gen3_l/p``, no known prefix) and the 65"
portrait (Bridge template list only). Their units still import from their own
``visual.json``; the model id is then ``looking-glass-unknown`` unless the panel size
identifies a model.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["MODELS", "ModelInfo", "model_from_panel", "model_from_serial"]


@dataclass(frozen=True, slots=True)
class ModelInfo:
    """A known panel model.

    Attributes
    ----------
    model_id
        Stable id, also the template file's stem in ``profiles/looking-glass/``.
    name
        Human-readable name.
    serial_prefixes
        Serial prefixes that identify the model (matched longest first).
    hardware_version
        The name HoloPlay Service / Bridge use (``hardwareVersion``).
    width, height, dpi
        Native panel resolution (pixels) and density (pixels per inch) of the template.
    """

    model_id: str
    name: str
    serial_prefixes: tuple[str, ...]
    hardware_version: str
    width: int
    height: int
    dpi: float


MODELS: tuple[ModelInfo, ...] = (
    ModelInfo("lkg-8.9-gen1", 'Looking Glass 8.9" (Gen1 "standard")', ("LKG-2K",), "standard", 2560, 1600, 338),
    ModelInfo("lkg-15.6-gen1", 'Looking Glass 15.6" (Gen1 "large")', ("LKG-4K",), "large", 3840, 2160, 283),
    ModelInfo("lkg-8k-gen1", "Looking Glass 8K (Gen1)", ("LKG-8K",), "8k", 7680, 4320, 280),
    ModelInfo("lkg-portrait", "Looking Glass Portrait", ("LKG-PORT", "LKG-P"), "portrait", 1536, 2048, 324),
    ModelInfo("lkg-16-gen2", 'Looking Glass 16" (Gen2)', ("LKG-A",), "4k_gen2", 3840, 2160, 283),
    ModelInfo("lkg-32-gen2", 'Looking Glass 32" (Gen2)', ("LKG-B",), "8k_gen2", 7680, 4320, 280),
    ModelInfo("lkg-65-gen2", 'Looking Glass 65" (Gen2)', ("LKG-D",), "65", 7680, 4320, 136),
    ModelInfo("lkg-go", "Looking Glass Go (portrait)", ("LKG-E",), "go_p", 1440, 2560, 491),
    ModelInfo("lkg-kiosk", "Looking Glass Kiosk", ("LKG-F",), "portrait", 1536, 2048, 324),
    ModelInfo("lkg-16-gen3-portrait", 'Looking Glass 16" Spatial Display (Gen3, portrait)', ("LKG-H",), "16_gen3_p", 2160, 3840, 283),
    ModelInfo("lkg-16-gen3-landscape", 'Looking Glass 16" Spatial Display (Gen3, landscape)', ("LKG-J",), "16_gen3_l", 3840, 2160, 283),
    ModelInfo("lkg-32-gen3-portrait", 'Looking Glass 32" Spatial Display (Gen3, portrait)', ("LKG-K",), "32_gen3_p", 4320, 7680, 280),
    ModelInfo("lkg-32-gen3-landscape", 'Looking Glass 32" Spatial Display (Gen3, landscape)', ("LKG-L",), "32_gen3_l", 7680, 4320, 280),
)  # fmt: skip

_BY_PREFIX = sorted(
    ((prefix, model) for model in MODELS for prefix in model.serial_prefixes),
    key=lambda item: -len(item[0]),
)


def model_from_serial(serial: str | None) -> ModelInfo | None:
    """The model a serial's prefix names, or None (bare numbers, unknown prefixes).

    Matching is case-insensitive and longest prefix first, so ``LKG-PORT-05935`` and
    ``LKG-P00655`` are both the Portrait.
    """
    if not serial:
        return None
    upper = serial.strip().upper()
    for prefix, model in _BY_PREFIX:
        if upper.startswith(prefix):
            return model
    return None


def model_from_panel(width: int, height: int, dpi: float) -> ModelInfo | None:
    """The model with exactly this panel, when only one has it (else None: ambiguous or unknown).

    Used for serials without a prefix (early Gen1 units report bare numbers like ``00297``).
    """
    matches = [
        m for m in MODELS if (m.width, m.height) == (width, height) and abs(m.dpi - dpi) < 0.5
    ]
    # The Kiosk is a Portrait in a stand: same panel. Prefer the Portrait.
    ids = {m.model_id for m in matches}
    if ids == {"lkg-portrait", "lkg-kiosk"}:
        return next(m for m in matches if m.model_id == "lkg-portrait")
    # Gen1 15.6" and Gen2 16" share 3840x2160 at 283 DPI; 8K Gen1 and 32" Gen2 share too.
    return matches[0] if len(matches) == 1 else None
