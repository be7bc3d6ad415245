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

Public API
----------
- :class:`Viewpoint` ``(offset_mm=(0, 0), distance_mm=None)``
- :func:`nominal_distance_mm` ``(width, height, dpi) -> mm``
- :func:`gap_px` ``(plane, width, view_cone) -> px``
- :func:`seen_phase_coefficients` ``(plane, panel, view_cone, viewpoint, ...) -> (s0, sx, sy)``

References
----------
calibration-notes.md §2.4 (finite camera distance; the print-lenticular "visual pitch").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from calibration.phase import LensPlane

__all__ = ["Viewpoint", "gap_px", "nominal_distance_mm", "seen_phase_coefficients"]

MM_PER_INCH = 25.4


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
