"""Per-subpixel lens phase of a panel, and the lens as a plane in phase.

The foundation's interlacer gives every subpixel the phase ``f = frac(z)`` (then
``1 − f`` when ``inv_view``) with (`looking-glass-notes.md` §4.2, §4.3)::

    z = (u + c·subp + v·tilt)·pitch' − center,   u = (x + 0.5)/W,  v = 1 − (y + 0.5)/H

Calibration works with the *continuous* (unwrapped) ``z``, which is a plane in the
panel's pixel coordinates. Writing ``P = pitch'`` and ``Q = pitch'·tilt``::

    z(x, y) = P·(x + 0.5 + o_x)/W + Q·(1 − (y + 0.5 + o_y)/H) − center          (1)

where ``(o_x, o_y)`` is the subpixel's offset from its pixel centre in pixels (x right,
y down): ``(s/3, 0)`` for physical RGB-stripe position ``s``, or a Gen3 cell's
``(dx, −dy)``. :class:`LensPlane` is ``(P, Q, center)``; it converts to and from the
profile's Looking Glass values (raw pitch in lenticules per inch across the lens,
slope, center) with the foundation's formulas (`looking-glass-notes.md` §4.1)::

    P = pitch·(W/DPI)·cos(atan(1/slope)),   tilt = ±H/(W·slope),   Q = P·tilt      (2)

Coordinates: pixel ``(x, y)`` has its centre at integer ``(x, y)``, ``y`` down (OpenCV's
convention). The lens frequency vector in cycles per pixel is ``(P/W, −Q/H)``
(calibration-notes.md §2.1's ``f_L``).

Public API
----------
- :class:`LensPlane` ``(p, q, center)``: ``from_profile``, ``to_lens_values``,
  ``with_lens_values``, ``z(x, y, o_x=0, o_y=0)``, ``frequency(width, height)``
- :func:`subpixel_offsets` ``(params) -> (n_cells, 3, 2)`` pixel offsets per output channel
- :func:`mean_subpixel_offset` ``(params) -> (o_x, o_y)``
- :func:`subpixel_z` ``(params, plane=None, rows=None) -> (h, W, 3)`` continuous ``z``
- :func:`cell_index_map` ``(params, rows=None) -> (h, W)``

References
----------
`looking-glass-notes.md` §4.1–4.3 (HoloPlayCore ``hpc_LightfieldFragShaderGLSL``,
holoplaycore.js ``GetCellForPixel``); calibration-notes.md §2.1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from conversion.interlace import cell_indices, output_sources, uses_cells
from lfd.errors import CalibrationError
from lfd.profiles.model import DisplayProfile
from lfd.profiles.render import RenderParameters, effective_pitch, render_parameters

__all__ = [
    "LensPlane",
    "cell_index_map",
    "mean_subpixel_offset",
    "subpixel_offsets",
    "subpixel_z",
]


@dataclass(frozen=True, slots=True)
class LensPlane:
    """The lens as a plane in phase, equation (1) of the module docstring.

    Attributes
    ----------
    p
        ``P = pitch'``: lenticules across the panel width along x (dimensionless).
    q
        ``Q = pitch'·tilt``: lens periods the phase moves over the panel height.
    center
        The profile's ``center`` (lens periods); only ``center mod 1`` matters.
    """

    p: float
    q: float
    center: float

    @classmethod
    def from_params(cls, params: RenderParameters) -> LensPlane:
        """The plane of a panel's render parameters: ``(pitch', pitch'·tilt, center)``."""
        return cls(float(params.pitch), float(params.pitch * params.tilt), float(params.center))

    @classmethod
    def from_profile(cls, profile: DisplayProfile) -> LensPlane:
        """The plane of a profile, equation (2)."""
        return cls.from_params(render_parameters(profile))

    def z(
        self,
        x: NDArray[np.float64] | float,
        y: NDArray[np.float64] | float,
        width: int,
        height: int,
        o_x: NDArray[np.float64] | float = 0.0,
        o_y: NDArray[np.float64] | float = 0.0,
    ) -> NDArray[np.float64]:
        """Continuous phase ``z`` at pixel coordinates, equation (1) (lens periods)."""
        u = (np.asarray(x, dtype=np.float64) + 0.5 + o_x) / width
        v = 1.0 - (np.asarray(y, dtype=np.float64) + 0.5 + o_y) / height
        return self.p * u + self.q * v - self.center

    def frequency(self, width: int, height: int) -> tuple[float, float]:
        """Lens frequency vector ``(∂z/∂x, ∂z/∂y) = (P/W, −Q/H)``, cycles per pixel."""
        return self.p / width, -self.q / height

    def period_x(self, width: int) -> float:
        """Horizontal lens period ``W/|P|``, pixels."""
        return width / abs(self.p)

    def to_lens_values(
        self, width: int, height: int, dpi: float, flip_image_x: bool = False
    ) -> tuple[float, float, float]:
        """The profile's ``(pitch, slope, center)`` for this plane, inverting equation (2).

        ``tilt = Q/P``; ``slope = ±H/(W·tilt)`` (minus when ``flip_image_x``);
        ``pitch = P / ((W/DPI)·cos(atan(1/slope)))`` in lenticules per inch.

        Raises
        ------
        CalibrationError
            ``P`` or ``Q`` is zero or not finite (no lens slant can be derived).
        """
        if not (math.isfinite(self.p) and math.isfinite(self.q)) or self.p == 0 or self.q == 0:
            raise CalibrationError(
                f"the lens plane P={self.p}, Q={self.q} has no finite, non-zero slant",
                hint="the fringe fit failed; check the captures",
            )
        tilt = self.q / self.p
        slope = height / (width * tilt)
        if flip_image_x:
            slope = -slope
        pitch = self.p / ((width / dpi) * math.cos(math.atan(1.0 / slope)))
        return pitch, slope, self.center

    @classmethod
    def from_lens_values(
        cls,
        pitch: float,
        slope: float,
        center: float,
        width: int,
        height: int,
        dpi: float,
        flip_image_x: bool = False,
    ) -> LensPlane:
        """Equation (2): the plane of raw ``(pitch, slope, center)`` on a panel."""
        p = effective_pitch(pitch, width, dpi, slope)
        tilt = height / (width * slope)
        if flip_image_x:
            tilt = -tilt
        return cls(p, p * tilt, center)


def subpixel_offsets(params: RenderParameters) -> NDArray[np.float64]:
    """Offset of each output channel's subpixel from its pixel centre, pixels.

    Returns
    -------
    NDArray[np.float64]
        ``(n_cells, 3, 2)``: for cell ``i`` and output channel ``k`` (R, G, B after the
        ``red_index``/``blue_index`` routing) the offset ``(o_x, o_y)`` (x right, y down).
        One cell ``(s/3, 0)`` for the RGB stripe (``s`` the physical position feeding
        ``k``); Gen3 cells give ``(dx, −dy)`` (their ``dy`` points up, as ``v`` does).
    """
    sources = output_sources(params)
    if uses_cells(params):
        cells = np.asarray(params.cells, dtype=np.float64).reshape(-1, 3, 2)
        out = cells[:, list(sources), :].copy()
        out[:, :, 1] *= -1.0
        return out
    out = np.zeros((1, 3, 2), dtype=np.float64)
    out[0, :, 0] = np.asarray(sources, dtype=np.float64) / 3.0
    return out


def cell_index_map(params: RenderParameters, rows: slice | None = None) -> NDArray[np.intp]:
    """Gen3 cell of every pixel (zeros for the RGB stripe), ``(h, W)``; as the interlacer."""
    return cell_indices(params, rows)


def mean_subpixel_offset(params: RenderParameters) -> tuple[float, float]:
    """Mean subpixel offset over channels and cells, ``(o_x, o_y)`` pixels.

    A grey (R+G+B) measurement sees the phase at this mean position; for the RGB stripe
    it is ``(1/3, 0)`` (the green subpixel's position).
    """
    offsets = subpixel_offsets(params)
    return float(offsets[:, :, 0].mean()), float(offsets[:, :, 1].mean())


def subpixel_z(
    params: RenderParameters, plane: LensPlane | None = None, rows: slice | None = None
) -> NDArray[np.float64]:
    """Continuous lens phase ``z`` of every output subpixel, equation (1).

    Parameters
    ----------
    params
        The panel's render parameters (size, subpixel layout, routing).
    plane
        The lens to evaluate (default: the one in ``params``). Patterns use an assumed
        plane; the simulator the true one.
    rows
        Output rows to compute (all when None).

    Returns
    -------
    NDArray[np.float64]
        ``(h, W, 3)`` indexed by output channel; ``frac(z)`` is the interlacer's phase
        before ``inv_view`` (:func:`conversion.interlace.reference.lens_phase`).
    """
    plane = plane or LensPlane.from_params(params)
    offsets = subpixel_offsets(params)
    y = np.arange(params.height, dtype=np.float64)
    if rows is not None:
        y = y[rows]
    x = np.arange(params.width, dtype=np.float64)
    cell = cell_index_map(params, rows) if offsets.shape[0] > 1 else None
    out = np.empty((y.size, params.width, 3), dtype=np.float64)
    for k in range(3):
        if cell is None:
            o_x, o_y = offsets[0, k, 0], offsets[0, k, 1]
        else:
            o_x, o_y = offsets[cell, k, 0], offsets[cell, k, 1]
        out[:, :, k] = plane.z(x[None, :], y[:, None], params.width, params.height, o_x, o_y)
    return out
