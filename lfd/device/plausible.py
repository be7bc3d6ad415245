"""Plausible lens and panel values per panel model: the check a checksum-less read needs.

A Gen1 unit keeps its calibration in an EEPROM with no checksum. Reading every page twice
(:class:`firmware_protocols.looking_glass_hid.CalibrationReader`) catches a byte flipped on
the way, not a byte that reads wrong every time: ``52.0`` with bit 4 of its ``5`` flipped
reads ``42.0`` on every read, parses, and would be used. So a value read from a unit is
compared with what units of its model carry, and refused when it is outside.

The ranges are built from the model's template (:func:`lfd.profiles.load_template`, nominal
values from LKG-Toolkit) and tolerances set by how far real units stray from nominal in the
published calibrations (``../shared/data/looking_glass_calibration/collected_calibrations.json``,
8 records of 4 models):

==========  =====================================  ===========================================
field       plausible                              seen on real units
==========  =====================================  ===========================================
pitch       nominal ± 10 %                         up to 4.5 % off (8.9" Gen1: 47.56 vs 49.80)
slope       abs(slope) within abs(nominal) ± 12 %  up to 7.4 % off (16" Gen2: -7.52 vs -7);
                                                   either sign (8.9" units: -5.48 and +5.22)
center      -1.5 .. 1.5 lens periods               -0.27 .. 1.00
viewCone    nominal ± 10 %                         always the nominal (40, 50)
DPI         nominal ± 1                            always the nominal
screenW/H   the model's panel, exactly             always the model's panel
==========  =====================================  ===========================================

A unit whose model neither its serial nor its panel names is checked against the envelope
of every model. What the check cannot see: a flip that keeps a value inside its range
(``52.56`` read as ``52.57``, or ``53.56``: bit 0 of a digit changes it by one).

Public API
----------
PlausibleRange, plausible_ranges, check_plausible_calibration
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

from lfd.errors import ProtocolError
from lfd.profiles import load_template
from lfd.profiles.catalog import MODELS, ModelInfo, model_from_panel, model_from_serial
from lfd.profiles.model import DisplayProfile

__all__ = ["PlausibleRange", "check_plausible_calibration", "plausible_ranges"]

PITCH_TOLERANCE = 0.10
"""Relative: 2.2x the largest deviation from nominal seen on a real unit (4.5 %)."""
SLOPE_TOLERANCE = 0.12
"""Relative, on abs(slope): 1.6x the largest deviation seen (7.4 %)."""
VIEW_CONE_TOLERANCE = 0.10
"""Relative; real units carry the nominal cone."""
DPI_TOLERANCE = 1.0
"""Pixels per inch; real units carry the nominal DPI."""
CENTER_LIMIT = 1.5
"""Lens periods; published centers lie in (-1, 1]."""


@dataclass(frozen=True, slots=True)
class PlausibleRange:
    """Where one calibration field of one model may lie (inclusive).

    Attributes
    ----------
    field
        The ``visual.json`` name (``pitch``, ``slope``, ``center``, ``viewCone``, ``DPI``,
        ``screenW``, ``screenH``).
    low, high
        Bounds in the field's unit (lenticules per inch, rows per column, lens periods,
        degrees, pixels per inch, pixels).
    magnitude
        Compare ``abs(value)`` (the slope's sign differs between units of one model).
    """

    field: str
    low: float
    high: float
    magnitude: bool = False

    def contains(self, value: float) -> bool:
        """Whether ``value`` (or its magnitude) lies within the bounds."""
        checked = abs(value) if self.magnitude else value
        return self.low <= checked <= self.high

    def describe(self) -> str:
        """``46.8..57.2`` (``|x| 6.16..7.84`` for a magnitude)."""
        text = f"{self.low:.4g}..{self.high:.4g}"
        return f"|{self.field}| {text}" if self.magnitude else text


def _values(profile: DisplayProfile) -> dict[str, float]:
    return {
        "pitch": profile.lens.pitch,
        "slope": profile.lens.slope,
        "center": profile.lens.center,
        "viewCone": profile.viewing.view_cone,
        "DPI": profile.panel.dpi,
        "screenW": profile.panel.width,
        "screenH": profile.panel.height,
    }


@cache
def plausible_ranges(model_id: str | None) -> tuple[PlausibleRange, ...]:
    """The plausible range of each field for a catalog model, or of any model (None).

    Raises
    ------
    ProfileNotFoundError
        ``model_id`` has no template.
    """
    if model_id is None:
        per_model = [plausible_ranges(model.model_id) for model in MODELS]
        return tuple(
            PlausibleRange(
                ranges[0].field,
                min(r.low for r in ranges),
                max(r.high for r in ranges),
                ranges[0].magnitude,
            )
            for ranges in zip(*per_model, strict=True)
        )
    nominal = load_template(model_id)
    pitch = nominal.lens.pitch
    slope = abs(nominal.lens.slope)
    cone = nominal.viewing.view_cone
    dpi = nominal.panel.dpi
    return (
        PlausibleRange("pitch", pitch * (1 - PITCH_TOLERANCE), pitch * (1 + PITCH_TOLERANCE)),
        PlausibleRange("slope", slope * (1 - SLOPE_TOLERANCE), slope * (1 + SLOPE_TOLERANCE), True),
        PlausibleRange("center", -CENTER_LIMIT, CENTER_LIMIT),
        PlausibleRange(
            "viewCone", cone * (1 - VIEW_CONE_TOLERANCE), cone * (1 + VIEW_CONE_TOLERANCE)
        ),
        PlausibleRange("DPI", dpi - DPI_TOLERANCE, dpi + DPI_TOLERANCE),
        PlausibleRange("screenW", nominal.panel.width, nominal.panel.width),
        PlausibleRange("screenH", nominal.panel.height, nominal.panel.height),
    )


def _model_of(profile: DisplayProfile) -> ModelInfo | None:
    model = model_from_serial(profile.identity.serial)
    if model is None:
        model = model_from_panel(profile.panel.width, profile.panel.height, profile.panel.dpi)
    return model


def check_plausible_calibration(profile: DisplayProfile, *, source: str) -> None:
    """Refuse a calibration read from a unit whose values its model cannot have.

    Parameters
    ----------
    profile
        The profile decoded from the unit.
    source
        Where it was read (the device URL), for the message.

    Raises
    ------
    ProtocolError
        Naming the first field outside its range, the value, the model and the range.
    """
    model = _model_of(profile)
    ranges = plausible_ranges(model.model_id if model else None)
    whose = f"a {model.name}" if model else "any Looking Glass model"
    values = _values(profile)
    for plausible in ranges:
        value = values[plausible.field]
        if not plausible.contains(value):
            raise ProtocolError(
                f"{source}: the calibration read from the unit has {plausible.field} "
                f"{value:.6g}, outside the plausible range for {whose} "
                f"({plausible.describe()}); the unit's flash has no checksum, so a bit that "
                "reads wrong every time is likely: check the unit, or import a known-good "
                "visual.json with lfd profiles import"
            )
