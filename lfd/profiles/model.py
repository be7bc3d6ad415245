"""The display profile: what a lenticular panel is and how its lens maps subpixels to views.

A profile is a validated, immutable value (pydantic v2, frozen, NaN/inf rejected).
Units follow the Looking Glass calibration (`looking-glass-notes.md` §1.2) so a
``visual.json`` converts to and from a profile without changing any number:

============================  ==============================================================
field                         meaning (units)
============================  ==============================================================
``panel.width/height``        native resolution as physically scanned (pixels)
``panel.dpi``                 pixel density (pixels per inch)
``panel.subpixel_order``      "RGB" or "BGR" (BGR is Looking Glass ``flipSubp``)
``panel.cell_pattern_mode``   Looking Glass Gen3 ``CellPatternMode`` 0–4
``panel.subpixel_cells``      per-cell R/G/B subpixel centre offsets (pixels), ≤ 10 cells
``lens.pitch``                lenticules per inch, measured across the lenticule
``lens.slope``                lens slant: pixel rows per pixel column along a lenticule (≠ 0)
``lens.center``               phase offset of the lenticule grid (lens periods)
``lens.inv_view``             views are read in reverse order
``viewing.view_cone``         total horizontal rendering cone (degrees)
``viewing.quilt``             recommended quilt: columns, rows, size (pixels), view aspect
============================  ==============================================================

Render parameters (pitch', tilt, subp, ...) are derived by the pure functions in
:mod:`lfd.profiles.render`, never stored.
"""

from __future__ import annotations

import math
from datetime import UTC, datetime
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from lfd.errors import ProfileError
from lfd.profiles.jsontext import non_finite_path
from lfd.profiles.render import render_parameters

__all__ = [
    "SCHEMA_VERSION",
    "ChannelTone",
    "DisplayProfile",
    "Identity",
    "Lens",
    "Panel",
    "Provenance",
    "QuiltPreset",
    "SubpixelCell",
    "ToneResponse",
    "Viewing",
    "profile_from_dict",
]

#: Version of the lfd profile schema written by this code. Readers refuse newer versions.
SCHEMA_VERSION = 1

#: Largest panel side accepted (pixels). 16K panels exist; anything beyond is a typo.
MAX_PANEL_SIDE = 32768
#: Largest quilt side accepted (pixels).
MAX_QUILT_SIDE = 32768
#: Looking Glass shaders carry at most 10 subpixel cells (``MaxSubpixelPatterns``).
MAX_SUBPIXEL_CELLS = 10


#: Largest derived pitch' accepted: three lenticules per pixel column (one per subpixel).
MAX_PITCH_PER_PIXEL = 3.0


def _refuse_bool_and_text(value: Any) -> Any:
    # pydantic's lax mode reads `true` as 1 and "52" as 52.0; in a profile file either
    # is a typo, not a number (`schema_version: true` must not pass as version 1).
    if isinstance(value, bool | str | bytes):
        raise ValueError(f"expected a number, not {type(value).__name__}")
    return value


#: An int field that refuses booleans and text (numpy integers are fine).
Whole = Annotated[int, BeforeValidator(_refuse_bool_and_text)]
#: A float field that refuses booleans and text.
Number = Annotated[float, BeforeValidator(_refuse_bool_and_text)]


class _Frozen(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Identity(_Frozen):
    """Which unit this is.

    Attributes
    ----------
    vendor
        Manufacturer, e.g. "Looking Glass Factory".
    model
        Model id from the catalog (:mod:`lfd.profiles.catalog`), e.g. "lkg-portrait", or a
        free-form id for other panels.
    serial
        The unit's serial as the device reports it (any string; sanitised before it
        becomes a file name), or None for a model template.
    """

    vendor: str = Field(min_length=1, max_length=200)
    model: str = Field(min_length=1, max_length=200)
    serial: str | None = Field(default=None, max_length=10_000)


class SubpixelCell(_Frozen):
    """Centre offsets of the R, G, B subpixels of one Gen3 cell, in pixels (0.333 ≈ a third)."""

    r_offset_x: Number = Field(ge=-4, le=4)
    r_offset_y: Number = Field(ge=-4, le=4)
    g_offset_x: Number = Field(ge=-4, le=4)
    g_offset_y: Number = Field(ge=-4, le=4)
    b_offset_x: Number = Field(ge=-4, le=4)
    b_offset_y: Number = Field(ge=-4, le=4)


class Panel(_Frozen):
    """The display panel under the lens."""

    width: Whole = Field(ge=1, le=MAX_PANEL_SIDE, description="native width, pixels")
    height: Whole = Field(ge=1, le=MAX_PANEL_SIDE, description="native height, pixels")
    dpi: Number = Field(gt=0, le=10_000, description="pixels per inch")
    subpixel_order: Literal["RGB", "BGR"] = "RGB"
    cell_pattern_mode: Whole = Field(default=0, ge=0, le=4)
    subpixel_cells: tuple[SubpixelCell, ...] = Field(default=(), max_length=MAX_SUBPIXEL_CELLS)

    @model_validator(mode="after")
    def _cells_match_mode(self) -> Panel:
        if self.cell_pattern_mode > 0 and not self.subpixel_cells:
            raise ValueError(
                f"cell_pattern_mode {self.cell_pattern_mode} needs at least one subpixel cell"
            )
        return self

    @property
    def size_inches(self) -> tuple[float, float]:
        """Physical (width, height) of the active area, inches."""
        return self.width / self.dpi, self.height / self.dpi


class Lens(_Frozen):
    """The lenticular sheet's parameters (Looking Glass calibration units)."""

    pitch: Number = Field(gt=0, le=10_000, description="lenticules per inch, across the lens")
    slope: Number = Field(ge=-1e4, le=1e4, description="pixel rows per column along a lenticule")
    center: Number = Field(ge=-1e4, le=1e4, description="phase offset, lens periods")
    fringe: Number = Field(default=0.0, ge=-1e4, le=1e4)
    vertical_angle: Number = Field(default=0.0, ge=-90, le=90)
    inv_view: bool = True
    flip_image_x: bool = False
    flip_image_y: bool = False

    @field_validator("slope")
    @classmethod
    def _slope_nonzero(cls, value: float) -> float:
        # tilt = H/(W·slope) and atan(1/slope): a zero slope is a vertical-lens typo,
        # not a lens (a vertical lens would be slope = ±inf in this parametrisation).
        if value == 0:
            raise ValueError("slope must be non-zero (pixel rows per column along a lenticule)")
        return value

    @property
    def angle_degrees(self) -> float:
        """Lens angle from vertical, degrees: ``atan(1/slope)``."""
        return math.degrees(math.atan(1.0 / self.slope))


class QuiltPreset(_Frozen):
    """A quilt layout: views tiled ``columns × rows`` in a ``width × height`` image.

    ``aspect`` is the aspect (W/H) of one rendered view, not of the quilt image.
    """

    columns: Whole = Field(ge=1, le=256)
    rows: Whole = Field(ge=1, le=256)
    width: Whole = Field(ge=1, le=MAX_QUILT_SIDE)
    height: Whole = Field(ge=1, le=MAX_QUILT_SIDE)
    aspect: Number = Field(gt=0, le=100)

    @model_validator(mode="after")
    def _tiles_fit(self) -> QuiltPreset:
        if self.width // self.columns < 1 or self.height // self.rows < 1:
            raise ValueError(
                f"a {self.width}x{self.height} quilt cannot hold {self.columns}x{self.rows} tiles"
            )
        return self

    @property
    def views(self) -> int:
        """Number of views, ``columns · rows``."""
        return self.columns * self.rows

    @property
    def tile_width(self) -> int:
        """Tile width, ``floor(width / columns)`` pixels."""
        return self.width // self.columns

    @property
    def tile_height(self) -> int:
        """Tile height, ``floor(height / rows)`` pixels."""
        return self.height // self.rows


class Viewing(_Frozen):
    """How content should be rendered for the panel."""

    view_cone: Number = Field(gt=0, lt=180, description="total horizontal view cone, degrees")
    quilt: QuiltPreset


class ChannelTone(_Frozen):
    """One channel's tone response: encoded input [0, 1] -> relative light output [0, 1].

    Either a gamma (``output = input ** gamma``) or a 1D LUT sampled uniformly over the input.
    """

    gamma: float | None = Field(default=None, gt=0.1, lt=10)
    lut: tuple[float, ...] | None = Field(default=None, min_length=2, max_length=65536)

    @model_validator(mode="after")
    def _one_model(self) -> ChannelTone:
        if (self.gamma is None) == (self.lut is None):
            raise ValueError("give exactly one of gamma or lut")
        return self


class ToneResponse(_Frozen):
    """Measured tone response of the panel per channel (filled in by calibration)."""

    red: ChannelTone
    green: ChannelTone
    blue: ChannelTone
    delta_e_mean: float | None = Field(default=None, ge=0)
    delta_e_max: float | None = Field(default=None, ge=0)


class Provenance(_Frozen):
    """Where the numbers came from.

    Attributes
    ----------
    source
        ``device`` (read from the unit), ``camera-calibration`` (measured by lfd calibrate),
        ``template`` (nominal per-model values), ``import`` (from a file), ``manual``.
    nominal
        True when the lens values are typical for the model, not measured on this unit.
    created
        When the profile (this version) was made, timezone-aware.
    method, origin, notes
        Free text: how it was made, from what (a path or URL), remarks.
    residuals, uncertainty
        Named figures from the measurement (e.g. ``{"pitch": 1e-6}``).
    """

    source: Literal["device", "camera-calibration", "template", "import", "manual"]
    nominal: bool = False
    created: datetime = Field(default_factory=lambda: datetime.now(UTC))
    method: str | None = None
    origin: str | None = None
    notes: str | None = None
    residuals: dict[str, float] = Field(default_factory=dict)
    uncertainty: dict[str, float] = Field(default_factory=dict)


class DisplayProfile(_Frozen):
    """A complete, validated display profile (one per unit, or a model template)."""

    schema_version: Whole = SCHEMA_VERSION
    identity: Identity
    panel: Panel
    lens: Lens
    viewing: Viewing
    colour: ToneResponse | None = None
    provenance: Provenance
    #: Fields of an imported file lfd does not model (e.g. ``{"looking_glass": {...}}``),
    #: kept so an export gives them back.
    extensions: dict[str, Any] = Field(default_factory=dict)

    @field_validator("schema_version")
    @classmethod
    def _known_version(cls, value: int) -> int:
        if value < 1 or value > SCHEMA_VERSION:
            raise ValueError(
                f"schema version {value} is not supported (this lfd reads 1..{SCHEMA_VERSION}); "
                "upgrade lfd"
            )
        return value

    @field_validator("extensions")
    @classmethod
    def _finite_extensions(cls, value: dict[str, Any]) -> dict[str, Any]:
        # NaN and infinity are not JSON: kept, they would be exported as bare `NaN`.
        where = non_finite_path(value)
        if where is not None:
            raise ValueError(f"{where} is not a finite number (JSON has no NaN or infinity)")
        return value

    @model_validator(mode="after")
    def _renderable(self) -> DisplayProfile:
        # Every raw field can be in range while the numbers an interlacer uses are not
        # (DPI 1e-308 gives pitch' = inf): check the derived ones too (lfd.profiles.render).
        params = render_parameters(self)
        limit = MAX_PITCH_PER_PIXEL * self.panel.width
        if not (math.isfinite(params.pitch) and 1.0 <= abs(params.pitch) <= limit):
            raise ValueError(
                f"the derived pitch' (lenticules across the screen, pitch·width/DPI·"
                f"cos(atan(1/slope))) is {params.pitch:.6g}, outside 1..{limit:g} for a "
                f"{self.panel.width}-pixel-wide panel: check pitch, DPI and slope"
            )
        if not (math.isfinite(params.tilt) and abs(params.tilt) <= self.panel.height):
            raise ValueError(
                f"the derived tilt (height/(width·slope)) is {params.tilt:.6g}, outside "
                f"±{self.panel.height}: check slope"
            )
        return self

    @property
    def name(self) -> str:
        """The serial for a unit profile, else the model id."""
        return self.identity.serial or self.identity.model

    def to_json(self) -> str:
        """Serialise as the lfd profile JSON (indented, stable key order)."""
        return self.model_dump_json(indent=2) + "\n"


def profile_from_dict(data: Any, *, source: str | None = None) -> DisplayProfile:
    """Validate a decoded lfd profile JSON object.

    Raises
    ------
    ProfileError
        With the first offending field's dotted path and the problem, one line.
    """
    if not isinstance(data, dict):
        raise ProfileError(f"expected a JSON object, got {type(data).__name__}", source=source)
    try:
        return DisplayProfile.model_validate(data)
    except ValidationError as error:
        raise profile_error_from_validation(error, source=source) from None


def profile_error_from_validation(error: ValidationError, *, source: str | None) -> ProfileError:
    """Turn pydantic's multi-line report into one line naming the first bad field."""
    first = error.errors()[0]
    field = ".".join(str(part) for part in first["loc"]) or None
    message = first["msg"]
    if message.startswith("Value error, "):
        message = message[len("Value error, ") :]
    message = message[0].lower() + message[1:] if message else "invalid"
    # A whole-model check (loc empty) has the whole document as its input: not shown.
    if "input" in first and first["loc"] and first["type"] not in ("missing", "extra_forbidden"):
        shown = repr(first["input"])
        if len(shown) > 60:
            shown = shown[:57] + "..."
        message += f" (got {shown})"
    more = error.error_count() - 1
    if more:
        message += f"; {more} more problem{'s' if more > 1 else ''}"
    return ProfileError(message, field=field, source=source)
