"""What a lens calibration found: the estimate, its uncertainty, residuals, and how.

Shape per style anchor 11: a :class:`CalibrationResult` carries the chosen model, the
residuals and their RMS, the iterations and whether the fit converged; public ``solve_*``
functions raise :class:`~lfd.errors.CalibrationError` when it did not (unless
``strict=False``). :meth:`CalibrationResult.to_profile` writes the estimate into a new
profile with provenance; the raw lens values stay separate from the derived render
uniforms (:mod:`lfd.profiles.render`).

Public API
----------
- :class:`LensEstimate`, :class:`SetReport`, :class:`ModelFit`, :class:`CalibrationResult`
- :data:`LENS_TARGETS`; :meth:`CalibrationResult.over_targets`,
  :meth:`CalibrationResult.uncertain_reason` (why a result does not claim the targets)
- :meth:`CalibrationResult.with_told_distance_sigma` (a told camera distance's 1σ, e.g. a
  tape measure's, propagated into the lens's uncertainty)
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

import numpy as np
from numpy.typing import NDArray

from calibration.distortion import RadialDistortion
from calibration.phase import LensPlane, mean_subpixel_offset
from calibration.pose import FOCAL_35MM_PRIOR_MM
from calibration.viewpoint import Viewpoint, seen_phase_coefficients
from lfd.profiles.model import DisplayProfile, Lens, Provenance

__all__ = ["LENS_TARGETS", "CalibrationResult", "LensEstimate", "ModelFit", "SetReport"]

#: The lens targets (issue 5) a result's 1σ must meet for it to claim them: pitch
#: relative, the lens angle in degrees, the centre in lens periods.
LENS_TARGETS = {"pitch": 1e-5, "angle_degrees": 1e-3, "center": 5e-3}

#: How each target's value is shown.
_TARGET_NAMES = {"pitch": "pitch", "angle_degrees": "angle", "center": "centre"}
_TARGET_UNITS = {"pitch": " relative", "angle_degrees": "°", "center": " periods"}


@dataclass(frozen=True, slots=True)
class LensEstimate:
    """A lens in both forms: the profile's raw values and the phase plane.

    Attributes
    ----------
    pitch
        Lenticules per inch across the lens.
    slope
        Pixel rows per pixel column along a lenticule.
    center
        Phase offset, lens periods (the nominal viewer sees ``frac(z) = 0.5``).
    plane
        ``(P, Q, center)`` of :mod:`calibration.phase`.
    """

    pitch: float
    slope: float
    center: float
    plane: LensPlane

    @property
    def angle_degrees(self) -> float:
        """Lens angle from vertical, ``atan(1/slope)`` in degrees."""
        return math.degrees(math.atan(1.0 / self.slope))

    def to_dict(self) -> dict[str, float]:
        """JSON-ready form."""
        return {
            "pitch": self.pitch,
            "slope": self.slope,
            "center": self.center,
            "angle_degrees": self.angle_degrees,
            "pitch_prime": self.plane.p,
            "q": self.plane.q,
        }


@dataclass(frozen=True, slots=True)
class SetReport:
    """How one fringe set measured.

    Attributes
    ----------
    name
        The set (``coarse``, ``fine``, ``fine2``).
    frequency
        Fringe frequency ``(f_x, f_y)``, cycles per panel pixel.
    contrast
        Median fringe modulation (1 = perfect lens and camera).
    rms
        RMS phase residual of its own plane fit, lens periods.
    peak_ratio
        Second spectral peak over the first (near 1: ambiguous).
    points
        Grid points used.
    estimate
        The lens this set alone gives (``None`` when unusable).
    used
        Whether the joint fit used it.
    note
        Why not, or remarks.
    """

    name: str
    frequency: tuple[float, float]
    contrast: float
    rms: float
    peak_ratio: float
    points: int
    estimate: LensPlane | None
    used: bool
    note: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        plane = self.estimate
        return {
            "name": self.name,
            "frequency": list(self.frequency),
            "contrast": self.contrast,
            "rms": self.rms,
            "peak_ratio": self.peak_ratio,
            "points": self.points,
            "estimate": None if plane is None else [plane.p, plane.q, plane.center],
            "used": self.used,
            "note": self.note,
        }


@dataclass(frozen=True)
class ModelFit:
    """One lens model fitted to all fringes.

    Attributes
    ----------
    name
        ``"global"`` (one plane: pitch, slope, center) or ``"quadratic"`` (plus a
        lens-sheet deformation ``d20·X² + d11·X·Y + d02·Y²``, lens periods, ``X, Y = ±1``
        at the panel's edges: a pitch varying across the panel).
    parameters
        Fitted values by name (``p``, ``q``, ``center``, ``d20``, ``d11``, ``d02``).
    uncertainty
        1σ of each parameter (statistical, correlation-corrected).
    rms
        Weighted RMS phase residual, lens periods.
    iterations, converged
        Gauss–Newton bookkeeping.
    """

    name: str
    parameters: dict[str, float]
    uncertainty: dict[str, float]
    rms: float
    iterations: int
    converged: bool

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "name": self.name,
            "parameters": self.parameters,
            "uncertainty": self.uncertainty,
            "rms": self.rms,
            "iterations": self.iterations,
            "converged": self.converged,
        }


@dataclass(frozen=True)
class CalibrationResult:
    """The outcome of a lens calibration.

    Attributes
    ----------
    model
        Name of the chosen model (``"global"`` or ``"quadratic"``).
    model_reason
        Why it was chosen, one line.
    estimate
        The lens (for ``quadratic``: the tangent plane at the panel's centre).
    uncertainty
        1σ of ``pitch`` (lenticules/inch), ``slope``, ``center`` (lens periods),
        ``angle_degrees``, ``p`` and ``q``.
    residuals
        Wrapped phase residual of every grid point of the used sets (lens periods).
    rms
        Their weighted RMS, lens periods.
    iterations, converged
        Of the chosen model's fit.
    models
        Every model fitted (for the report).
    sets
        Every fringe set's own measurement.
    homography
        Panel → ideal camera pixels, ``(3, 3)`` (then :attr:`distortion`, if any).
    marker_rms
        ChArUco reprojection RMS of the chosen registration model, camera px.
    scale
        Camera pixels per panel pixel at the panel's centre.
    viewpoint
        The camera position the centre was solved for.
    distortion
        The camera lens's radial distortion when it was modelled (coefficients over the
        photo's half-diagonal, :mod:`calibration.distortion`), else None.
    distortion_reason
        Why it was or was not modelled, one line.
    viewpoint_source
        How :attr:`viewpoint` was found: ``"told"`` (passed to the solver), or from the
        markers' pose (:mod:`calibration.pose`): ``"pose (focal length given)"``,
        ``"pose (focal length fitted)"``, ``"pose (distance assumed nominal)"``, each
        ``"…, nominal"`` when the pose could not tell the camera from the nominal
        position and that was used.
    viewpoint_sigma_mm
        1σ of the estimated position ``(offset x, offset y, distance)``, mm (None when told;
        distance 0 when assumed).
    viewpoint_uncertainty
        The part of :attr:`uncertainty` that the position's spread causes (same keys;
        already included in :attr:`uncertainty`; empty when told).
    """

    model: str
    model_reason: str
    estimate: LensEstimate
    uncertainty: dict[str, float]
    residuals: NDArray[np.float64]
    rms: float
    iterations: int
    converged: bool
    models: tuple[ModelFit, ...]
    sets: tuple[SetReport, ...]
    homography: NDArray[np.float64]
    marker_rms: float
    scale: float
    viewpoint: Viewpoint = field(default_factory=Viewpoint)
    distortion: RadialDistortion | None = None
    distortion_reason: str = ""
    viewpoint_source: str = "told"
    viewpoint_sigma_mm: tuple[float, float, float] | None = None
    viewpoint_uncertainty: dict[str, float] = field(default_factory=dict)

    @property
    def registration(self) -> str:
        """The panel → photo model: ``"homography"`` or ``"homography + radial distortion"``."""
        return "homography" if self.distortion is None else "homography + radial distortion"

    @property
    def deformation(self) -> tuple[float, float, float] | None:
        """``(d20, d11, d02)`` of the quadratic model when chosen, else None."""
        if self.model != "quadratic":
            return None
        fit = next(m for m in self.models if m.name == "quadratic")
        return (fit.parameters["d20"], fit.parameters["d11"], fit.parameters["d02"])

    def over_targets(self) -> dict[str, tuple[float, float]]:
        """``{key: (1σ, target)}`` for each lens value whose 1σ exceeds :data:`LENS_TARGETS`.

        The pitch's σ is relative here. Empty: the result claims every target (its error
        is then within them at 1σ); otherwise it is *uncertain* and says so.
        """
        sigma = dict(self.uncertainty)
        sigma["pitch"] = sigma["pitch"] / abs(self.estimate.pitch)
        return {
            key: (sigma[key], target)
            for key, target in LENS_TARGETS.items()
            if not sigma[key] <= target  # NaN is over too
        }

    def uncertain_reason(self) -> str | None:
        """One line: which values miss their target at 1σ and why; None when none does.

        The cause named is the largest share of the over-target σ: a camera distance the
        photo cannot show (no focal length, a face-on photo: :mod:`calibration.pose`), the
        camera's position from the markers, or the photos themselves.
        """
        over = self.over_targets()
        if not over:
            return None
        values = ", ".join(
            f"{_TARGET_NAMES[k]} ± {s:.2g}{_TARGET_UNITS[k]} (target {t:g})"
            for k, (s, t) in over.items()
        )
        position = self.viewpoint_uncertainty
        share = max(
            position.get(k, 0.0) / max(self.uncertainty[k], 1e-300) for k in over
        )  # the position's share of the σ, worst value
        if share < 0.5:
            cause = "the photos' noise and registration"
        elif self.viewpoint_source.startswith("told"):
            told = (self.viewpoint_sigma_mm or (0.0, 0.0, 0.0))[2]
            cause = f"the told camera distance is known to ±{told:.2g} mm only (1σ)"
        elif self.viewpoint_source.startswith("pose (distance assumed nominal)"):
            low, high = FOCAL_35MM_PRIOR_MM
            cause = (
                "the camera's distance is unknown: no focal length was given and a face-on "
                "photo cannot show it (the same photo from nearer with a wider lens), so the "
                f"σ spans every distance a {low:g}–{high:g} mm-equivalent camera allows"
            )
        else:
            sx, sy, sd = self.viewpoint_sigma_mm or (0.0, 0.0, 0.0)
            cause = (
                f"the camera's position from the markers is uncertain by {sx:.2g}, {sy:.2g} mm "
                f"sideways and {sd:.2g} mm in distance (1σ)"
            )
        return f"{values}: {cause}"

    def with_told_distance_sigma(
        self, sigma_mm: float, profile: DisplayProfile, *, nominal_mm: float | None = None
    ) -> CalibrationResult:
        """This result with a told camera distance's 1σ in the lens's uncertainty.

        A distance told to the solver (``--camera-distance``) was solved for as exact; a
        tape measure knows it to a few mm. The seen phase ``(s0, s_x, s_y)`` of equation (1)
        (:func:`calibration.viewpoint.seen_phase_coefficients`) moves with the distance,
        and the solved plane moves the opposite way, as for a position from the markers
        (``calibration.solve._position_covariance``)::

            ΔP = W·Δs_x,   ΔQ = −H·Δs_y,   Δc = −Δs₀ + ΔP·(½ + o_x)/W + ΔQ·(1 − (½ + o_y)/H)

        with ``Δs`` the central difference of the seen phase over ``D ± σ``. Its spread is
        added in quadrature to :attr:`uncertainty` (independent of the photos' noise) and
        kept in :attr:`viewpoint_uncertainty`; :attr:`viewpoint_sigma_mm` becomes
        ``(0, 0, σ)``.

        Parameters
        ----------
        sigma_mm
            1σ of the told distance, mm (≥ 0; 0 returns the result unchanged).
        profile
            The profile the patterns were made from (panel size, DPI, view cone, lens flip).
        nominal_mm
            The panel's nominal viewing distance, mm, as given to the solve (default
            :func:`~calibration.viewpoint.nominal_distance_mm`).

        Raises
        ------
        ValueError
            ``sigma_mm`` negative or not finite, or the result's position was not told.
        """
        if not (math.isfinite(sigma_mm) and sigma_mm >= 0):
            raise ValueError(f"a distance's 1σ must be finite and ≥ 0, not {sigma_mm}")
        if not self.viewpoint_source.startswith("told"):
            raise ValueError("only a told camera position carries a told distance's σ")
        if sigma_mm == 0:
            return self
        from calibration.viewpoint import nominal_distance_mm
        from lfd.profiles.render import render_parameters

        panel, lens = profile.panel, profile.lens
        width, height = panel.width, panel.height
        distance = (
            self.viewpoint.distance_mm
            or nominal_mm
            or nominal_distance_mm(width, height, panel.dpi)
        )
        sigma = min(sigma_mm, 0.5 * distance)  # the central difference stays in front
        plane = self.estimate.plane

        def seen(d: float) -> NDArray[np.float64]:
            moved = Viewpoint(self.viewpoint.offset_mm, d)
            return np.array(
                seen_phase_coefficients(
                    plane, width, height, panel.dpi, profile.viewing.view_cone, moved,
                    nominal_mm=nominal_mm,
                )
            )  # fmt: skip

        ds0, dsx, dsy = (seen(distance + sigma) - seen(distance - sigma)) / 2 * (sigma_mm / sigma)
        o_x, o_y = mean_subpixel_offset(render_parameters(profile))
        dp, dq = width * dsx, -height * dsy
        dc = -ds0 + dp * (0.5 + o_x) / width + dq * (1 - (0.5 + o_y) / height)

        def values(sign: float) -> tuple[float, float, float]:
            moved = LensPlane(plane.p + sign * dp, plane.q + sign * dq, plane.center)
            pitch, slope, _ = moved.to_lens_values(width, height, panel.dpi, lens.flip_image_x)
            return pitch, slope, math.degrees(math.atan(1.0 / slope))

        high, low = values(1.0), values(-1.0)
        spread = {
            "pitch": abs(high[0] - low[0]) / 2,
            "slope": abs(high[1] - low[1]) / 2,
            "center": abs(float(dc)),
            "angle_degrees": abs(high[2] - low[2]) / 2,
            "p": abs(float(dp)),
            "q": abs(float(dq)),
        }
        uncertainty = dict(self.uncertainty)
        for key, value in spread.items():
            uncertainty[key] = math.hypot(uncertainty.get(key, 0.0), value)
        return dataclasses.replace(
            self,
            uncertainty=uncertainty,
            viewpoint_source=f"told (distance ± {sigma_mm:g} mm)",
            viewpoint_sigma_mm=(0.0, 0.0, float(sigma_mm)),
            viewpoint_uncertainty=spread,
        )

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready report (no per-point residuals)."""
        return {
            "model": self.model,
            "model_reason": self.model_reason,
            "estimate": self.estimate.to_dict(),
            "uncertainty": self.uncertainty,
            "rms": self.rms,
            "iterations": self.iterations,
            "converged": self.converged,
            "models": [m.to_dict() for m in self.models],
            "sets": [s.to_dict() for s in self.sets],
            "homography": self.homography.tolist(),
            "marker_rms": self.marker_rms,
            "scale": self.scale,
            "viewpoint": {
                "offset_mm": list(self.viewpoint.offset_mm),
                "distance_mm": self.viewpoint.distance_mm,
                "source": self.viewpoint_source,
                "sigma_mm": (
                    None if self.viewpoint_sigma_mm is None else list(self.viewpoint_sigma_mm)
                ),
                "lens_uncertainty": self.viewpoint_uncertainty,
            },
            # Added keys (older readers ignore them): the registration model and the lens
            # distortion (None for the plain homography).
            "registration": self.registration,
            "registration_reason": self.distortion_reason,
            "distortion": None if self.distortion is None else self.distortion.to_dict(),
        }

    def to_profile(
        self,
        assumed: DisplayProfile,
        *,
        origin: str | None = None,
        serial: str | None = None,
        created: datetime | None = None,
    ) -> DisplayProfile:
        """A new profile: ``assumed`` with the measured lens and camera-calibration provenance.

        Parameters
        ----------
        assumed
            The profile the patterns were built from (panel, viewing, identity).
        origin
            Where the captures came from (a folder), for the provenance.
        serial
            The unit's serial, replacing the assumed profile's (a template has none).
        created
            Timestamp (default: now, UTC).
        """
        lens: Lens = assumed.lens.model_copy(
            update={
                "pitch": self.estimate.pitch,
                "slope": self.estimate.slope,
                "center": self.estimate.center,
            }
        )
        fits = {m.name: m for m in self.models}
        residuals = {"rms_lens_periods": self.rms}
        residuals.update({f"rms_{name}": fit.rms for name, fit in fits.items()})
        if self.model == "quadratic":
            residuals.update({k: fits["quadratic"].parameters[k] for k in ("d20", "d11", "d02")})
        camera = ""
        if self.distortion is not None:
            residuals["camera_distortion_k1"] = self.distortion.k1
            residuals["camera_distortion_k2"] = self.distortion.k2
            camera = (
                f"; camera lens distortion modelled: k1 {self.distortion.k1:.4f}, k2 "
                f"{self.distortion.k2:.4f} over the photo's half-diagonal"
            )
        used = ", ".join(s.name for s in self.sets if s.used)
        seen = self.viewpoint.distance_mm
        distance = "the nominal distance" if seen is None else f"{seen:g} mm"
        uncertain = self.uncertain_reason()
        provenance = Provenance(
            source="camera-calibration",
            nominal=False,
            created=created or datetime.now(UTC),
            method=(
                f"lfd calibrate: phase-shifted moiré, sets {used}; model {self.model} "
                f"({self.model_reason}){camera}"
            ),
            origin=origin,
            notes=(
                f"measured from {distance}, offset "
                f"{self.viewpoint.offset_mm} mm ({self.viewpoint_source}); uncertainties "
                "are 1σ statistical, including the camera position's"
                + ("" if uncertain is None else f"; uncertain: {uncertain}")
            ),
            residuals=residuals,
            uncertainty=dict(self.uncertainty),
        )
        identity = assumed.identity
        if serial is not None:
            identity = identity.model_copy(update={"serial": serial})
        updated = assumed.model_copy(
            update={"lens": lens, "provenance": provenance, "identity": identity}
        )
        # model_copy does not validate: check the new values as a loaded profile would be.
        return DisplayProfile.model_validate(updated.model_dump())
