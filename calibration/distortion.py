"""Radial lens distortion of a camera (Brown–Conrady, the radial terms OpenCV uses).

A camera's lens bends straight lines: an ideal (pinhole) image point at normalised
coordinates ``x`` moves radially to (Brown 1966; OpenCV ``calib3d``, "Camera
Calibration and 3D Reconstruction", the ``k1, k2`` of ``distCoeffs``)::

    x_d = x·(1 + k₁·r² + k₂·r⁴),    r = |x|,    x = (u − c)/f                    (1)

with ``u`` the ideal camera pixel, ``c`` the principal point and ``f`` the focal length
in pixels (OpenCV's normalisation; :class:`~calibration.camera.CameraConfig` takes its
``k1, k2`` in it). ``k₁ < 0`` is barrel distortion, ``k₁ > 0`` pincushion.

A single photo of a flat board cannot tell the focal length from the distortion (a
near-frontal plane fixes only their combination), so what the solver fits and reports is
normalised by the photo itself instead: the radius over the frame's **half-diagonal**
``R = ½·√(w² + h²)``, about the frame's centre ``c = ((w − 1)/2, (h − 1)/2)``::

    u_d = c + (u − c)·(1 + κ₁·ρ² + κ₂·ρ⁴),    ρ = |u − c|/R                      (2)

so ``κ₁·R`` is how far (camera px) the frame's corner would move. The two are the same
model: ``κ₁ = k₁·(R/f)²``, ``κ₂ = k₂·(R/f)⁴`` (:meth:`RadialDistortion.from_opencv`,
:meth:`RadialDistortion.opencv`). A phone's main camera (``f ≈ 0.8·w``) has
``(R/f)² ≈ 0.6``.

Public API
----------
- :class:`RadialDistortion` ``(k1, k2, centre, radius)``: ``from_opencv``, ``opencv``,
  ``distort`` (ideal → photo px), ``undistort`` (photo → ideal px), ``to_dict``/``from_dict``
- :func:`half_diagonal` ``(width, height) -> px``

References
----------
D. C. Brown, "Decentering distortion of lenses", *Photogrammetric Engineering* 32(3),
444–462 (1966); OpenCV 5.1 ``calib3d`` camera model (``projectPoints``, ``undistortPoints``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd.errors import InputError

__all__ = ["RadialDistortion", "half_diagonal"]

#: Samples of the table that inverts equation (2) (error ~1e-9 of the radius).
_TABLE_SIZE = 1 << 16


def half_diagonal(width: int, height: int) -> float:
    """The normalising radius ``R = ½·√(w² + h²)`` of a ``width × height`` frame, px."""
    return 0.5 * math.hypot(width, height)


@dataclass(frozen=True, slots=True)
class RadialDistortion:
    """Radial distortion of equation (2) of the module docstring.

    Attributes
    ----------
    k1, k2
        ``κ₁, κ₂``: coefficients of ``ρ²`` and ``ρ⁴``, ``ρ`` the radius over ``radius``
        (dimensionless).
    centre
        Distortion centre ``(c_x, c_y)``, camera px (the frame's centre).
    radius
        Normalising radius ``R``, camera px (the frame's half-diagonal).
    """

    k1: float
    k2: float
    centre: tuple[float, float]
    radius: float

    @classmethod
    def for_frame(cls, k1: float, k2: float, width: int, height: int) -> RadialDistortion:
        """``κ₁, κ₂`` about the centre of a ``width × height`` frame, over its half-diagonal."""
        return cls(
            float(k1), float(k2), ((width - 1) / 2, (height - 1) / 2), half_diagonal(width, height)
        )

    @classmethod
    def from_opencv(
        cls,
        k1: float,
        k2: float,
        focal_px: float,
        width: int,
        height: int,
        centre: tuple[float, float] | None = None,
    ) -> RadialDistortion:
        """OpenCV's ``k1, k2`` (equation (1)) as equation (2).

        Parameters
        ----------
        k1, k2
            Coefficients on coordinates normalised by the focal length.
        focal_px
            The focal length, camera px.
        width, height
            The frame, camera px.
        centre
            The principal point, camera px (default the frame's centre).
        """
        radius = half_diagonal(width, height)
        ratio = (radius / focal_px) ** 2
        frame = cls.for_frame(k1 * ratio, k2 * ratio * ratio, width, height)
        if centre is None:
            return frame
        return cls(frame.k1, frame.k2, (float(centre[0]), float(centre[1])), radius)

    def opencv(self, focal_px: float) -> tuple[float, float]:
        """The same distortion as OpenCV's ``(k1, k2)``, for a focal length ``focal_px`` (px)."""
        ratio = (focal_px / self.radius) ** 2
        return self.k1 * ratio, self.k2 * ratio * ratio

    @property
    def is_zero(self) -> bool:
        """Whether it is no distortion at all."""
        return self.k1 == 0 and self.k2 == 0

    def corner_shift_px(self) -> float:
        """How far equation (2) moves the frame's corner (``ρ = 1``), camera px (signed)."""
        return (self.k1 + self.k2) * self.radius

    def distort(self, points: ArrayLike) -> NDArray[np.float64]:
        """Ideal (pinhole) camera points to where the lens puts them, equation (2).

        Parameters
        ----------
        points
            ``(..., 2)`` camera px.

        Returns
        -------
        NDArray[np.float64]
            ``(..., 2)`` camera px.
        """
        p = np.asarray(points, dtype=np.float64)
        centre = np.asarray(self.centre, dtype=np.float64)
        d = (p - centre) / self.radius
        rho2 = np.sum(d * d, axis=-1, keepdims=True)
        return centre + (p - centre) * (1.0 + rho2 * (self.k1 + self.k2 * rho2))

    def undistort(self, points: ArrayLike) -> NDArray[np.float64]:
        """Photo points back to the ideal (pinhole) camera points: equation (2) inverted.

        The radial map ``ρ ↦ ρ·(1 + κ₁ρ² + κ₂ρ⁴)`` is inverted through a dense table
        (linear interpolation; error under 1e-9 of ``R``).

        Parameters
        ----------
        points
            ``(..., 2)`` camera px.

        Returns
        -------
        NDArray[np.float64]
            ``(..., 2)`` camera px.

        Raises
        ------
        InputError
            The radial map is not monotonic out to these points (the lens would fold
            the image there: equation (2) does not describe a real lens that far out).
        """
        p = np.asarray(points, dtype=np.float64)
        if self.is_zero:
            return p.copy()
        centre = np.asarray(self.centre, dtype=np.float64)
        d = (p - centre) / self.radius
        rho_d = np.sqrt(np.sum(d * d, axis=-1))
        top = float(rho_d.max(initial=0.0))
        rho_u, rho_table = self._table(top)
        ratio = np.ones_like(rho_d)
        nonzero = rho_d > 0
        ratio[nonzero] = np.interp(rho_d[nonzero], rho_table, rho_u) / rho_d[nonzero]
        return centre + (p - centre) * ratio[..., None]

    def _table(self, top: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(ρ_u, ρ_d)`` samples of the radial map, monotonic, with ``ρ_d`` reaching ``top``."""
        limit = max(top, 1e-9) * 1.001
        span = limit
        for _ in range(12):
            rho_u = np.linspace(0.0, span, _TABLE_SIZE)
            rho2 = rho_u * rho_u
            rho_d = rho_u * (1.0 + rho2 * (self.k1 + self.k2 * rho2))
            slope = 1.0 + rho2 * (3 * self.k1 + 5 * self.k2 * rho2)
            folded = np.flatnonzero(slope <= 0)
            if folded.size:
                end = int(folded[0])
                rho_u, rho_d = rho_u[:end], rho_d[:end]
                if rho_d[-1] < limit:
                    raise InputError(
                        f"the lens distortion (k1 {self.k1:g}, k2 {self.k2:g} over the frame's "
                        f"half-diagonal) folds the image {rho_d[-1]:.3f} half-diagonals from "
                        f"the centre, inside the {top:.3f} asked for: no real lens does that"
                    )
            if rho_d[-1] >= limit:
                return rho_u, rho_d
            span *= 2.0
        raise InputError(  # pragma: no cover - the loop reaches any finite radius
            f"cannot invert the lens distortion (k1 {self.k1:g}, k2 {self.k2:g})"
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (``k1``, ``k2``, ``centre``, ``radius``, ``normalisation``)."""
        return {
            "k1": self.k1,
            "k2": self.k2,
            "centre": list(self.centre),
            "radius": self.radius,
            "normalisation": "radius over the frame's half-diagonal, about the frame's centre",
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RadialDistortion:
        """Inverse of :meth:`to_dict`."""
        return cls(
            float(data["k1"]),
            float(data["k2"]),
            (float(data["centre"][0]), float(data["centre"][1])),
            float(data["radius"]),
        )
