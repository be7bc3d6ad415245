"""The lens phase a viewpoint (eye or camera) sees across the panel.

A lenticule shows, over its whole width, the subpixels under it whose phase is the
phase "seen" from the viewer's direction. With the optical gap ``g`` between lens and
pixels, the chief ray from a viewer's foot point ``R`` at distance ``D`` through the
lens at ``r`` lands ``(r − R)·g/D`` further out (calibration-notes.md §2.4). The
profile's ``z`` is defined so that the **nominal viewer** (on the panel's normal
through its centre ``R₀``, at the nominal distance ``D₀``) sees ``frac(z) = 0.5``
everywhere (the middle view). Any viewer then sees, in the profile's phase::

    z_s(r) = 0.5 + g·[ G·(r − R)/D − G·(r − R₀)/D₀ ]                            (1)

with ``G = (P/W, −Q/H)`` the lens frequency vector (cycles/px) and all lengths in panel
pixels. ``z_s`` is affine in ``r``: a constant shift for a sideways move, and a ramp
(a "visual pitch" change, §2.4's ``m = 1 + g/D``) for a nearer or farther viewer.
The gap follows from the view cone: ``frac(z)`` sweeps one period while the viewer's
direction sweeps the cone, so ``g·|G_x|·2·tan(cone/2) = 1``::

    g = W / (2·tan(cone/2)·|P|)                                                 (2)

A viewer to the right (``R_x > r_x``) sees smaller ``z``, that is a larger
``f = 1 − frac(z)``: a higher view with ``inv_view``, as rays cross in a lens.

**Where equation (1) holds.** A lenticule shows the subpixels *under it* around
``frac(z_s)``; each primary has one subpixel per pixel, ``|P|/W`` lens periods apart in
phase. When ``frac(z_s)`` comes within about half that spacing of a lenticule edge (the
edge of the view cone, where the image flips to the next cone), the subpixels a
lenticule shows straddle the edge: part of its light comes from the lenticule's other
end, a lens period away, which equation (1) does not describe. The moiré centre is then
biased by up to ``|f_m|`` × a lens period (about 0.01 period on the sweep benchmark's
panel) while its statistical σ stays ~0.0015. :func:`edge_margin` is that zone's width
(``½·|P|/W + 0.02``), :func:`edge_distance` how far the seen phase stays from an edge
over the whole panel; the solver refuses viewpoints closer than the margin
(``bench/calibration_bench.py --sweep offset``; docs/calibration.md).

Public API
----------
- :class:`Viewpoint` ``(offset_mm=(0, 0), distance_mm=None)``
- :func:`nominal_distance_mm` ``(width, height, dpi) -> mm``
- :func:`gap_px` ``(plane, width, view_cone) -> px``
- :func:`seen_phase_coefficients` ``(plane, panel, view_cone, viewpoint, ...) -> (s0, sx, sy)``
- :func:`edge_distance` ``(coefficients, width, height) -> lens periods``
- :func:`edge_margin` ``(plane, width) -> lens periods``
- :func:`offset_limit_mm` ``(plane, panel, view_cone, viewpoint, ...) -> mm``
- :func:`distance_tolerance_mm` ``(plane, profile, pitch_target) -> mm``

References
----------
calibration-notes.md §2.4 (finite camera distance; the print-lenticular "visual pitch").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from calibration.phase import LensPlane

__all__ = [
    "Viewpoint",
    "distance_tolerance_mm",
    "edge_distance",
    "edge_margin",
    "gap_px",
    "nominal_distance_mm",
    "offset_limit_mm",
    "seen_phase_coefficients",
]

MM_PER_INCH = 25.4

#: Beyond half a pixel of phase, the reach of the subpixel's width and the crosstalk
#: (lens periods) that a seen phase must keep from a lenticule edge (module docstring).
EDGE_MARGIN_EXTRA = 0.02


@dataclass(frozen=True, slots=True)
class Viewpoint:
    """Where a viewer (or the camera's centre of projection) is.

    Attributes
    ----------
    offset_mm
        Sideways ``(x right, y down)`` offset from the normal through the panel's centre, mm.
    distance_mm
        Distance from the panel plane, mm; None means the nominal viewing distance.
    """

    offset_mm: tuple[float, float] = (0.0, 0.0)
    distance_mm: float | None = None

    @property
    def is_nominal(self) -> bool:
        """True for the nominal central position (no offset, nominal distance)."""
        return self.offset_mm == (0.0, 0.0) and self.distance_mm is None


def nominal_distance_mm(width: int, height: int, dpi: float) -> float:
    """The nominal viewing distance assumed for a panel: ``max(400 mm, 2 × diagonal)``.

    Profiles do not carry one; this is lfd's convention (a Portrait gets 400 mm, a 16"
    panel 813 mm). Pass an explicit distance wherever the panel's own is known.
    """
    diagonal = math.hypot(width, height) / dpi * MM_PER_INCH
    return max(400.0, 2.0 * diagonal)


def gap_px(plane: LensPlane, width: int, view_cone: float) -> float:
    """Optical gap ``g`` between lens and pixels from the view cone, equation (2), pixels."""
    return width / (2.0 * math.tan(math.radians(view_cone) / 2.0) * abs(plane.p))


def seen_phase_coefficients(
    plane: LensPlane,
    width: int,
    height: int,
    dpi: float,
    view_cone: float,
    viewpoint: Viewpoint,
    *,
    nominal_mm: float | None = None,
    gap: float | None = None,
) -> tuple[float, float, float]:
    """Coefficients of the seen phase ``z_s(x, y) = s0 + sx·x + sy·y``, equation (1).

    Parameters
    ----------
    plane
        The lens (its frequency vector ``G`` enters equation (1)).
    width, height, dpi
        Panel size (px) and density (px/inch).
    view_cone
        The panel's view cone, degrees (sets the gap through equation (2)).
    viewpoint
        The viewer's position.
    nominal_mm
        Nominal viewing distance, mm (default :func:`nominal_distance_mm`).
    gap
        Optical gap in pixels, overriding equation (2).

    Returns
    -------
    tuple[float, float, float]
        ``(s0, sx, sy)``: lens periods, and lens periods per pixel in x and y.
    """
    px_per_mm = dpi / MM_PER_INCH
    nominal = (nominal_mm or nominal_distance_mm(width, height, dpi)) * px_per_mm
    distance = (viewpoint.distance_mm * px_per_mm) if viewpoint.distance_mm else nominal
    g = gap if gap is not None else gap_px(plane, width, view_cone)
    gx, gy = plane.frequency(width, height)
    c0x, c0y = (width - 1) / 2.0, (height - 1) / 2.0
    rx = c0x + viewpoint.offset_mm[0] * px_per_mm
    ry = c0y + viewpoint.offset_mm[1] * px_per_mm
    ramp = 1.0 / distance - 1.0 / nominal
    s0 = 0.5 + g * (-(gx * rx + gy * ry) / distance + (gx * c0x + gy * c0y) / nominal)
    return s0, g * gx * ramp, g * gy * ramp


def edge_distance(coefficients: tuple[float, float, float], width: int, height: int) -> float:
    """Least distance (lens periods) of ``frac(z_s)`` from a lenticule edge over the panel.

    ``z_s`` is affine, so its extremes are at the panel's corners; 0 when the seen phase
    crosses an edge somewhere on the panel (the view flips to the next cone there).
    The nominal central viewer (``z_s = 0.5``) gets 0.5.
    """
    s0, sx, sy = coefficients
    values = [s0 + sx * x + sy * y for x in (0.0, width - 1.0) for y in (0.0, height - 1.0)]
    low, high = min(values), max(values)
    base = math.floor(low)
    if high >= base + 1:
        return 0.0
    return min(low - base, base + 1 - high)


def edge_margin(plane: LensPlane, width: int) -> float:
    """Least edge distance (lens periods) at which equation (1) holds (module docstring)."""
    return 0.5 * abs(plane.p) / width + EDGE_MARGIN_EXTRA


def offset_limit_mm(
    plane: LensPlane,
    width: int,
    height: int,
    dpi: float,
    view_cone: float,
    viewpoint: Viewpoint,
    *,
    nominal_mm: float | None = None,
    gap: float | None = None,
) -> float:
    """The largest sideways move (mm, along ``viewpoint``'s offset, or x) from the panel's
    normal that keeps the seen phase :func:`edge_margin` from an edge, at
    ``viewpoint``'s distance; 0 when even the normal does not (a distance whose ramp
    crosses an edge)."""
    margin = edge_margin(plane, width)
    norm = math.hypot(*viewpoint.offset_mm)
    direction = (
        (viewpoint.offset_mm[0] / norm, viewpoint.offset_mm[1] / norm) if norm else (1.0, 0.0)
    )

    def distance_at(mm: float) -> float:
        moved = Viewpoint((direction[0] * mm, direction[1] * mm), viewpoint.distance_mm)
        coefficients = seen_phase_coefficients(
            plane, width, height, dpi, view_cone, moved, nominal_mm=nominal_mm, gap=gap
        )
        return edge_distance(coefficients, width, height)

    if distance_at(0.0) < margin:
        return 0.0
    step, mm = 1.0, 0.0
    while mm < 10_000.0 and distance_at(mm + step) >= margin:
        mm += step
    return mm


def distance_tolerance_mm(plane: LensPlane, profile: Any, pitch_target: float = 1e-5) -> float:
    """How well (mm) the camera's distance must be known for the pitch's target.

    A distance ``D`` taken for the nominal ``D₀`` moves the solved pitch by
    ``ΔP/P = g·(1/D − 1/D₀) ≈ (g/D₀)·ΔD/D₀`` (equation (1)'s ramp), so
    ``ΔD = pitch_target·D₀²/g`` (``g`` and ``D₀`` in the same unit). About 2 mm for a
    Portrait at 401 mm.

    Parameters
    ----------
    plane
        The lens (its frequency sets the gap, equation (2)).
    profile
        The panel's :class:`~lfd.profiles.DisplayProfile` (size, DPI, view cone).
    pitch_target
        Relative pitch error allowed.
    """
    panel = profile.panel
    nominal = nominal_distance_mm(panel.width, panel.height, panel.dpi)
    gap_mm = gap_px(plane, panel.width, profile.viewing.view_cone) * MM_PER_INCH / panel.dpi
    return pitch_target * nominal**2 / gap_mm
