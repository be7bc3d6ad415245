"""Render parameters derived from a profile's raw lens values (pure functions).

The raw fields of a Looking Glass calibration (pitch in lenticules per inch, slope,
center, DPI, screen size, flips) are turned into the numbers an interlacer uses.
The formulas are the ones every public Looking Glass implementation agrees on
(`looking-glass-notes.md` §4.1: webxr ``LookingGlassConfig.ts``, LKG-Toolkit
``Calibration.ProcessPitch``/``ProcessSlope``, lonetech ``shadergen.py``):

- ``pitch' = pitch · W/DPI · cos(atan(1/slope))``: lenticules across the full screen
  width, measured along x (the raw pitch is measured across the slanted lenticule).
- ``tilt = H / (W · slope)``, negated when ``flipImageX``: how far (in units of the
  screen width) the lens phase moves per screen height.
- ``subp = 1 / (3W)``: the width of one subpixel in uv units (not pre-multiplied by
  pitch', unlike the older mpv shader).
- ``red_index, blue_index = (0, 2)``, swapped to ``(2, 0)`` when ``flipSubp`` (BGR panel):
  which channel's view feeds the red and blue output.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from lfd.profiles.model import DisplayProfile

__all__ = [
    "ConversionTarget",
    "RenderParameters",
    "channel_source_indices",
    "conversion_target",
    "effective_pitch",
    "render_parameters",
    "subpixel_width",
    "tilt",
]


def effective_pitch(pitch: float, width: int, dpi: float, slope: float) -> float:
    """Lenticules across the screen width, measured along x.

    Parameters
    ----------
    pitch
        Raw lens pitch, lenticules per inch measured across the lenticules.
    width
        Native panel width, pixels.
    dpi
        Panel pixel density, pixels per inch.
    slope
        Lens slant, pixel rows per pixel column along a lenticule (non-zero).

    Returns
    -------
    float
        ``pitch · width/dpi · cos(atan(1/slope))`` (dimensionless, lenticules).
    """
    return pitch * (width / dpi) * math.cos(math.atan(1.0 / slope))


def tilt(width: int, height: int, slope: float, flip_image_x: bool = False) -> float:
    """Phase shift per unit of v (screen height), in units of u: ``H/(W·slope)``, negated on flipImageX."""
    value = height / (width * slope)
    return -value if flip_image_x else value


def subpixel_width(width: int) -> float:
    """Width of one subpixel in uv units: ``1/(3W)``."""
    return 1.0 / (3.0 * width)


def channel_source_indices(flip_subp: bool) -> tuple[int, int]:
    """``(red_index, blue_index)``: the channels whose views feed red and blue (BGR swaps them)."""
    return (2, 0) if flip_subp else (0, 2)


@dataclass(frozen=True, slots=True)
class RenderParameters:
    """Everything an interlacer needs, derived from a profile.

    Attributes
    ----------
    width, height
        Native panel size, pixels.
    pitch
        Effective pitch pitch' (lenticules across the screen width, along x).
    tilt
        ``H/(W·slope)``, negated when flipImageX.
    subp
        Subpixel width in uv units, ``1/(3W)``.
    center
        Lens phase offset, in lens periods.
    inv_view
        Views are read in reverse order (``f = 1 − f``).
    red_index, blue_index
        Channel whose view feeds the red / blue output (0 and 2, swapped for BGR).
    cell_pattern_mode
        Looking Glass Gen3 subpixel-cell pattern (0 = plain RGB stripe).
    cells
        Per-cell subpixel centre offsets in pixels,
        ``((r_dx, r_dy, g_dx, g_dy, b_dx, b_dy), ...)``; empty when mode is 0.
    """

    width: int
    height: int
    pitch: float
    tilt: float
    subp: float
    center: float
    inv_view: bool
    red_index: int
    blue_index: int
    cell_pattern_mode: int = 0
    cells: tuple[tuple[float, float, float, float, float, float], ...] = ()


def render_parameters(profile: DisplayProfile) -> RenderParameters:
    """Derive the interlacer's :class:`RenderParameters` from a profile."""
    panel, lens = profile.panel, profile.lens
    red_index, blue_index = channel_source_indices(panel.subpixel_order == "BGR")
    cells = tuple(
        (c.r_offset_x, c.r_offset_y, c.g_offset_x, c.g_offset_y, c.b_offset_x, c.b_offset_y)
        for c in panel.subpixel_cells
    )
    return RenderParameters(
        width=panel.width,
        height=panel.height,
        pitch=effective_pitch(lens.pitch, panel.width, panel.dpi, lens.slope),
        tilt=tilt(panel.width, panel.height, lens.slope, lens.flip_image_x),
        subp=subpixel_width(panel.width),
        center=lens.center,
        inv_view=lens.inv_view,
        red_index=red_index,
        blue_index=blue_index,
        cell_pattern_mode=panel.cell_pattern_mode if cells else 0,
        cells=cells,
    )


@dataclass(frozen=True, slots=True)
class ConversionTarget:
    """What a converter takes from a profile: derived numbers only (plain values, no pydantic).

    Attributes
    ----------
    name
        The profile's name (:attr:`~lfd.profiles.model.DisplayProfile.name`: serial or model id).
    panel_width_in
        Active width of the panel, inches (``panel.width / panel.dpi``).
    view_cone
        Total horizontal view cone, degrees.
    quilt
        The recommended quilt: ``(columns, rows, width, height, aspect)``; pixels, and
        the aspect (W/H) of one view.
    render
        The interlacer's parameters (:func:`render_parameters`).
    colour
        The unit's measured tone response (``DisplayProfile.colour``,
        :class:`~lfd.profiles.model.ToneResponse`) or None.
    """

    name: str
    panel_width_in: float
    view_cone: float
    quilt: tuple[int, int, int, int, float]
    render: RenderParameters
    colour: Any = None


def conversion_target(profile: DisplayProfile) -> ConversionTarget:
    """Derive a converter's :class:`ConversionTarget` from a profile."""
    quilt = profile.viewing.quilt
    return ConversionTarget(
        name=profile.name,
        panel_width_in=profile.panel.width / profile.panel.dpi,
        view_cone=profile.viewing.view_cone,
        quilt=(quilt.columns, quilt.rows, quilt.width, quilt.height, quilt.aspect),
        render=render_parameters(profile),
        colour=profile.colour,
    )
