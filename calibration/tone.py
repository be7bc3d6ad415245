"""Solve a panel's tone response per channel from photos of the tone ramps, and verify it.

Steps (:func:`solve_tone`):

1. **Locate** the panel (``tone-markers``, :func:`calibration.markers.locate_panel`) and
   sample a grid of ``grid × grid`` points over its central part (``inset`` from each
   edge), each the mean of a camera-pixel box about one grid spacing wide.
2. **Check exposure**: saturation (top codes) in the brightest frames, white too dark,
   black clipped at the camera's zero code (noise clipped at 0 biases the dark tones).
3. **Linearise** with the camera's response (:mod:`calibration.camera_response`: a
   known curve, or recovered from the bracketing frames with ``cv2.createCalibrateDebevec``).
4. **Measure** each ramp's relative light, flat-fielded point by point against the
   channel's white ``W`` and the black frame ``B`` and projected on the channel's
   camera-colour direction ``d = mean(W − B)`` (a real camera's red pixels also see the
   panel's green)::

       Y(v) = mean_k [ (S_k(v) − B_k)·d / (W_k − B_k)·d ],   σ_Y = std_k / √K          (1)

   so vignetting, the camera's white balance and the panel's black level cancel;
   ``Y(0) = 0``, ``Y(255) = 1``. A response that falls by more than its noise between
   two codes is an error (non-monotonic: dynamic contrast, auto exposure).
5. **Fit** ``Y = x**γ`` (``x = v/255``) by weighted least squares (σ floored at
   ``0.1 %·Y``); its 1σ from the covariance, scaled by √χ²/dof when above 1. The gamma
   is **kept** when its worst error at the measured codes is invisible: CIEDE2000
   between the modelled and measured colour (the channel's sRGB primary at that light,
   grey for the grey ramp; CIE Lab, D65, white Y = 1) at most ``gamma_max_delta_e``
   (0.5, a sixth of DisplayCAL's maximum) beyond the ΔE that the point's own 2σ noise
   makes. Otherwise a **1D LUT**: the measured points (made non-decreasing), joined by a
   monotone cubic (PCHIP, Fritsch & Carlson 1980) and sampled at ``lut_size`` codes.
   Argyll's 50 % gamma ``log Y(½)/log ½`` is reported for both.
6. **Check additivity**: light adds, so the grey ramp must equal red + green + blue at
   every code (in camera linear colour) within ``max_additivity`` of white; it does not
   after heavy JPEG compression (chroma subsampling, DC quantisation of flat blocks, which
   the noise cannot reveal), with dynamic contrast, or with auto white balance. Below
   that limit the difference is a floor on each gamma's uncertainty:
   ``σ_γ² = σ_fit² + (a / (Y(½)·ln 2))²`` with ``a`` the worst difference.
7. **Judge the uncertainty** (:meth:`ToneResult.uncertain_reason`): the chosen model's 1σ
   as a colour error, the CIEDE2000 between the curve and the curve moved by 1σ (the
   gamma by ``±σ_γ``; a LUT's measured light by ``±hypot(σ_Y, a)`` at each code) at the
   worst measured code of red, green and blue, against :data:`TONE_TARGET_DELTA_E`
   (0.5: the budget the gamma model is allowed beyond noise, so that model error plus
   1σ stays within DisplayCAL's mean criterion of 1.0). Over it, the result is
   *uncertain*: ``lfd calibrate tone solve`` writes it and exits 1 with the reason.

:func:`verify_tone` then measures re-captured ramps drawn **pre-compensated** for the
solved response (:func:`conversion.tone.apply_tone_response`, target sRGB): the light
of each frame decomposed onto the three primaries' camera colours
(``S − B = M·rgb``, ``M = [W_r − B, W_g − B, W_b − B]``), compared with the intended
light in CIEDE2000 (``colour.delta_E(..., method="CIE 2000")``), against DisplayCAL's
criteria: mean ≤ 1.0, maximum ≤ 3.

Colour is measured in the panel's own primaries (a camera is no colorimeter): the
primaries are taken to be sRGB's for the ΔE, and tone is relative to the panel's black.

Public API
----------
- :class:`ToneSettings`, :class:`ChannelFit`, :class:`ToneResult`, :class:`ToneVerification`
- :data:`TONE_TARGET_DELTA_E`; :meth:`ToneResult.sigma_delta_e`,
  :meth:`ToneResult.uncertain_reason` (why a result does not claim the target)
- :func:`solve_tone` ``(manifest, captures, *, camera_curve="srgb") -> ToneResult``
- :func:`verify_tone` ``(manifest, captures, *, camera_curve="srgb") -> ToneVerification``
- :func:`solve_tone_from_folders`, :func:`verify_tone_from_folders`
- :func:`write_tone_cube` ``(tone, path, *, target="srgb", size=1024)``: the
  compensation as an Iridas ``.cube`` (``colour.LUT3x1D`` + ``colour.io.write_LUT``)
- :func:`tone_to_profile` ``(profile, result, verification=None) -> DisplayProfile``

References
----------
calibration-notes.md §4.3, §5 (colour-science calls); G. Sharma, W. Wu, E. Dalal, "The
CIEDE2000 color-difference formula", Color Res. Appl. 30 (2005); DisplayCAL's
verification criteria (nominal: ΔE*00 average ≤ 1.0, maximum ≤ 3); F. Fritsch,
R. Carlson, SIAM J. Numer. Anal. 17 (1980) (PCHIP).
"""

from __future__ import annotations

import dataclasses
import math
import os
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from calibration.camera_response import CameraResponse, recover_camera_response
from calibration.distortion import RadialDistortion
from calibration.markers import PanelLocation, locate_panel
from calibration.tone_patterns import CHANNELS, ToneManifest
from lfd.errors import CalibrationError, InputError
from lfd.profiles.model import ChannelTone, DisplayProfile, Provenance, ToneResponse

__all__ = [
    "TONE_TARGET_DELTA_E",
    "ChannelFit",
    "ToneResult",
    "ToneSettings",
    "ToneVerification",
    "solve_tone",
    "solve_tone_from_folders",
    "tone_to_profile",
    "verify_tone",
    "verify_tone_from_folders",
    "write_tone_cube",
]

#: DisplayCAL's verification criteria (nominal): ΔE*00 average and maximum.
DELTA_E_MEAN_LIMIT = 1.0
DELTA_E_MAX_LIMIT = 3.0

#: The tone target a result's 1σ must meet for it to claim it: the CIEDE2000 that the
#: fitted curve's 1σ makes at its worst measured code (red, green, blue). 0.5 is the
#: budget :attr:`ToneSettings.gamma_max_delta_e` allows the gamma model beyond noise,
#: so model error plus 1σ stays within DisplayCAL's mean criterion (1.0).
TONE_TARGET_DELTA_E = 0.5

#: The channels a profile stores (grey is measured for the additivity check only).
_STORED_CHANNELS = ("red", "green", "blue")

#: Linear sRGB (D65) to CIE XYZ, IEC 61966-2-1 (rows X, Y, Z).
_SRGB_TO_XYZ = np.array(
    [
        [0.4124564, 0.3575761, 0.1804375],
        [0.2126729, 0.7151522, 0.0721750],
        [0.0193339, 0.1191920, 0.9503041],
    ]
)
_D65_XY = np.array([0.3127, 0.3290])
_CHANNEL_RGB = {
    "grey": np.array([1.0, 1.0, 1.0]),
    "red": np.array([1.0, 0.0, 0.0]),
    "green": np.array([0.0, 1.0, 0.0]),
    "blue": np.array([0.0, 0.0, 1.0]),
}


@dataclass(frozen=True, slots=True)
class ToneSettings:
    """Thresholds of the tone solver.

    Attributes
    ----------
    grid
        Sample points per side of the measured region.
    inset
        Share of the panel's width/height left out at each edge.
    max_saturated
        Largest share of the region's pixels at the top code in a channel's white.
    min_signal
        Least white − black (linear, share of full scale) in the camera's brightest channel.
    monotonic_sigma
        A fall between two codes of more than this many σ (plus 0.1 % of white) is an error.
    gamma_max_delta_e
        Largest CIEDE2000 error of the gamma model (beyond noise) for it to be kept.
    lut_size
        Entries of a LUT model.
    max_black_clipped
        Largest share of the black frame's pixels at code 0 in a channel. Noise clipped
        at the camera's zero raises a box's mean; boxes with clipped pixels are measured
        by their median instead, which holds while under half of a box is clipped
        (:func:`_samples`), so beyond 0.45 over the region too many boxes are lost.
    max_additivity
        Largest difference, as a share of white, between the grey ramp and the sum of
        the three channel ramps (JPEG damage, dynamic contrast, auto white balance).
    """

    grid: int = 40
    inset: float = 0.2
    max_saturated: float = 0.002
    min_signal: float = 0.03
    monotonic_sigma: float = 4.0
    gamma_max_delta_e: float = 0.5
    lut_size: int = 256
    max_black_clipped: float = 0.45
    max_additivity: float = 0.01


def _lab(rgb: NDArray[np.float64]) -> NDArray[np.float64]:
    """CIE Lab (D65, white Y = 1) of linear sRGB ``(..., 3)`` (colour-science)."""
    import colour

    xyz = np.clip(rgb, 0.0, None) @ _SRGB_TO_XYZ.T
    return np.asarray(colour.XYZ_to_Lab(xyz, illuminant=_D65_XY), dtype=np.float64)


def delta_e_2000(rgb_a: NDArray[np.float64], rgb_b: NDArray[np.float64]) -> NDArray[np.float64]:
    """CIEDE2000 between linear sRGB colours ``(..., 3)`` (``colour.delta_E``, 'CIE 2000')."""
    import colour

    return np.asarray(colour.delta_E(_lab(rgb_a), _lab(rgb_b), method="CIE 2000"), dtype=np.float64)


@dataclass(frozen=True)
class ChannelFit:
    """One channel's measured response and the model chosen for it.

    Attributes
    ----------
    channel
        ``grey``, ``red``, ``green`` or ``blue``.
    codes
        The measured codes (0..255), ``(n,)``.
    measured, sigma
        Relative light at each code (equation (1)) and its 1σ, ``(n,)``.
    gamma, gamma_sigma
        The fitted power and its 1σ.
    gamma_rms, gamma_delta_e
        The gamma model's RMS error in relative light and its worst CIEDE2000 error
        beyond the noise.
    model
        ``"gamma"`` or ``"lut"``; ``reason`` says why.
    lut
        The LUT model (``lut_size`` entries over codes ``[0, 1]``) when chosen.
    gamma50
        Argyll's 50 % gamma of the chosen model, ``log Y(½) / log ½``.
    """

    channel: str
    codes: NDArray[np.int64]
    measured: NDArray[np.float64]
    sigma: NDArray[np.float64]
    gamma: float
    gamma_sigma: float
    gamma_rms: float
    gamma_delta_e: float
    model: str
    reason: str
    lut: tuple[float, ...] | None
    gamma50: float

    def channel_tone(self) -> ChannelTone:
        """The chosen model as a profile :class:`~lfd.profiles.model.ChannelTone`."""
        if self.model == "lut":
            return ChannelTone(lut=self.lut)
        return ChannelTone(gamma=round(self.gamma, 6))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "channel": self.channel,
            "model": self.model,
            "reason": self.reason,
            "gamma": self.gamma,
            "gamma_sigma": self.gamma_sigma,
            "gamma_rms": self.gamma_rms,
            "gamma_delta_e": self.gamma_delta_e,
            "gamma50": self.gamma50,
            "codes": self.codes.tolist(),
            "measured": self.measured.tolist(),
            "sigma": self.sigma.tolist(),
        }


@dataclass(frozen=True)
class ToneVerification:
    """CIEDE2000 of re-captured, pre-compensated ramps against the intended light.

    Attributes
    ----------
    delta_e
        ``{frame name: ΔE00}`` (the channels' whites and black, which define the
        measurement, are left out).
    target
        The target curve the ramps were compensated for.
    """

    delta_e: dict[str, float]
    target: str

    @property
    def mean(self) -> float:
        """Average ΔE00."""
        return float(np.mean(list(self.delta_e.values())))

    @property
    def max(self) -> float:
        """Largest ΔE00."""
        return float(np.max(list(self.delta_e.values())))

    @property
    def passed(self) -> bool:
        """DisplayCAL's criteria: average ≤ 1.0 and maximum ≤ 3."""
        return self.mean <= DELTA_E_MEAN_LIMIT and self.max <= DELTA_E_MAX_LIMIT

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "target": self.target,
            "mean": self.mean,
            "max": self.max,
            "passed": self.passed,
            "criteria": {"mean": DELTA_E_MEAN_LIMIT, "max": DELTA_E_MAX_LIMIT},
            "delta_e": self.delta_e,
        }


@dataclass(frozen=True)
class ToneResult:
    """The outcome of a tone calibration.

    Attributes
    ----------
    channels
        :class:`ChannelFit` by channel (``grey``, ``red``, ``green``, ``blue``).
    camera
        How the camera was linearised.
    primaries
        ``(3, 3)`` camera linear colour of each primary's white minus black (columns
        R, G, B), the matrix ``M`` of the module docstring.
    homography, marker_rms
        Panel → ideal camera pixels and the markers' reprojection RMS (camera px).
    camera_response
        The response used (recovered or known).
    additivity
        Worst difference between grey and red + green + blue, share of white.
    distortion
        The camera lens's radial distortion applied after the homography, when the
        markers demanded it (:mod:`calibration.distortion`), else None.
    """

    channels: dict[str, ChannelFit]
    camera: str
    primaries: NDArray[np.float64]
    homography: NDArray[np.float64]
    marker_rms: float
    camera_response: CameraResponse = field(repr=False)
    additivity: float = 0.0
    distortion: RadialDistortion | None = None

    def tone_response(self, verification: ToneVerification | None = None) -> ToneResponse:
        """The profile's :class:`~lfd.profiles.model.ToneResponse` (with ΔE when verified)."""
        return ToneResponse(
            red=self.channels["red"].channel_tone(),
            green=self.channels["green"].channel_tone(),
            blue=self.channels["blue"].channel_tone(),
            delta_e_mean=None if verification is None else round(verification.mean, 4),
            delta_e_max=None if verification is None else round(verification.max, 4),
        )

    def sigma_delta_e(self) -> dict[str, tuple[float, int]]:
        """``{channel: (ΔE00, code)}``: the colour error of each stored channel's 1σ.

        The CIEDE2000 between the chosen model and the model moved by 1σ, at its worst
        measured code between black and white (module docstring, step 7): a gamma moved
        by ``±σ_γ``; a LUT's measured light by ``±hypot(σ_Y, additivity)`` (the
        additivity is a systematic floor on the light, as it floors ``σ_γ``).
        """
        worst: dict[str, tuple[float, int]] = {}
        for name in _STORED_CHANNELS:
            fit = self.channels[name]
            inner = (fit.codes > 0) & (fit.codes < 255)
            if not inner.any():
                worst[name] = (0.0, 0)
                continue
            codes = fit.codes[inner]
            colour_of = _CHANNEL_RGB[name]
            if fit.model == "gamma":
                x = codes / 255.0
                centre = x**fit.gamma
                moved = [x ** (fit.gamma + s) for s in (-fit.gamma_sigma, fit.gamma_sigma)]
            else:
                centre = fit.measured[inner]
                sigma = np.hypot(fit.sigma[inner], self.additivity)
                moved = [np.clip(centre - sigma, 0.0, None), centre + sigma]
            error = np.max(
                [delta_e_2000(m[:, None] * colour_of, centre[:, None] * colour_of) for m in moved],
                axis=0,
            )
            error = np.where(np.isfinite(error), error, np.inf)  # NaN: no claim either
            k = int(np.argmax(error))
            worst[name] = (float(error[k]), int(codes[k]))
        return worst

    def uncertain_reason(self) -> str | None:
        """One line: which channels' 1σ exceed :data:`TONE_TARGET_DELTA_E` and why; or None.

        The cause named is the larger share of the σ: the channels' additivity (a
        systematic floor: JPEG damage, white balance, dynamic contrast; named only where
        it exceeds 3σ of the ramps' own noise) or the photos' noise (white − black as a
        share of the camera's full scale is said).
        """
        worst = self.sigma_delta_e()
        over = {k: v for k, v in worst.items() if not v[0] <= TONE_TARGET_DELTA_E}
        if not over:
            return None
        values = ", ".join(
            f"{name} ± ΔE00 {error:.2g} at code {code}" for name, (error, code) in over.items()
        )
        # The additivity's share of σ_γ (it floors σ_γ as a / (Y(½)·ln 2), solve_tone); it
        # is a systematic cause only when it exceeds what the ramps' own noise makes of
        # grey − (red + green + blue): beyond 3σ of that difference.
        share = max(
            (self.additivity / (0.5 ** self.channels[n].gamma * math.log(2)))
            / max(self.channels[n].gamma_sigma, 1e-300)
            for n in over
        )
        noise = math.sqrt(sum(float(np.max(fit.sigma)) ** 2 for fit in self.channels.values()))
        if share >= 0.7 and self.additivity > 3 * noise:
            cause = (
                f"the channels add up to within {100 * self.additivity:.2g}% of white only "
                "(JPEG compression, white balance, dynamic contrast)"
            )
        else:
            signal = float(np.max(self.primaries.sum(axis=1)))
            cause = (
                f"the photos' noise (white − black is {100 * signal:.2g}% of the camera's "
                "full scale)"
            )
        return f"tone {values} (target {TONE_TARGET_DELTA_E:g}): {cause}"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready report."""
        return {
            "camera": self.camera,
            "channels": {name: fit.to_dict() for name, fit in self.channels.items()},
            "primaries": self.primaries.tolist(),
            "homography": self.homography.tolist(),
            "marker_rms": self.marker_rms,
            "additivity": self.additivity,
            "distortion": None if self.distortion is None else self.distortion.to_dict(),
            # Added keys (older readers ignore them): each stored channel's 1σ in ΔE00, the
            # target, and why the result is uncertain (None: it claims the target).
            "sigma_delta_e": {n: e for n, (e, _) in self.sigma_delta_e().items()},
            "target_delta_e": TONE_TARGET_DELTA_E,
            "uncertain": self.uncertain_reason(),
        }


# --------------------------------------------------------------------------- measuring


@dataclass(frozen=True)
class _Region:
    """Sample points in the camera image and the region's mask."""

    map_x: NDArray[np.float32]
    map_y: NDArray[np.float32]
    box: int
    mask: NDArray[np.bool_]
    location: PanelLocation


def _region(
    manifest: ToneManifest,
    markers: NDArray[Any],
    settings: ToneSettings,
    location: PanelLocation | None = None,
) -> _Region:
    import cv2

    panel = manifest.profile.panel
    width, height = panel.width, panel.height
    if location is None:
        location = locate_panel(
            markers, manifest.board, width=width, height=height, name="tone-markers"
        )
    inset = settings.inset
    xs = np.linspace(inset * (width - 1), (1 - inset) * (width - 1), settings.grid)
    ys = np.linspace(inset * (height - 1), (1 - inset) * (height - 1), settings.grid)
    gx, gy = np.meshgrid(xs, ys)
    points = np.stack([gx.ravel(), gy.ravel()], axis=1)[None].astype(np.float64)
    camera_points = location.panel_to_camera(points[0])
    spacing = min(xs[1] - xs[0], ys[1] - ys[0]) * location.scale
    box = max(1, int(0.8 * spacing)) | 1
    h, w = markers.shape[:2]
    mask = np.zeros((h, w), dtype=np.uint8)
    x0, x1, y0, y1 = xs[0], xs[-1], ys[0], ys[-1]
    if location.distortion is None:
        corners = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64)
        quad = location.panel_to_camera(corners)
        cv2.fillConvexPoly(mask, np.rint(quad).astype(np.int32), 1)
    else:  # a modelled lens distortion bends the region's edges: 16 points a side
        t = np.linspace(0.0, 1.0, 16, endpoint=False)
        outline = np.concatenate([
            np.stack([x0 + (x1 - x0) * t, np.full_like(t, y0)], axis=1),
            np.stack([np.full_like(t, x1), y0 + (y1 - y0) * t], axis=1),
            np.stack([x1 - (x1 - x0) * t, np.full_like(t, y1)], axis=1),
            np.stack([np.full_like(t, x0), y1 - (y1 - y0) * t], axis=1),
        ])  # fmt: skip
        cv2.fillPoly(mask, [np.rint(location.panel_to_camera(outline)).astype(np.int32)], 1)
    inside = (
        (camera_points[:, 0] >= 0)
        & (camera_points[:, 0] <= w - 1)
        & (camera_points[:, 1] >= 0)
        & (camera_points[:, 1] <= h - 1)
    )
    if inside.mean() < 0.9:
        raise CalibrationError(
            "the panel's centre is not in the frame of the tone captures",
            hint="get the whole panel in the frame",
        )
    camera_points = camera_points[inside]
    return _Region(
        camera_points[:, 0].astype(np.float32)[None],
        camera_points[:, 1].astype(np.float32)[None],
        box,
        mask.astype(bool),
        location,
    )


def _samples(linear: NDArray[np.float32], region: _Region) -> NDArray[np.float64]:
    """Box estimates of the light at the sample points, ``(K, 3)`` (NaN: none possible).

    A box's mean, unless noise clipped at the camera's zero code reaches it: clipping
    raises the mean, while the median of symmetric noise (read noise, shot noise at more
    than a few electrons) stays where it was as long as fewer than half the box's pixels
    are clipped. So a box with clipped pixels gives its median (the lower efficiency
    shows as a larger spread, and so a larger σ of that code), and one that is half
    clipped or more gives nothing: the data do not support a value there.
    """
    import cv2

    size = (region.box, region.box)
    smoothed = cv2.boxFilter(linear, -1, size, normalize=True)
    values = cv2.remap(smoothed, region.map_x, region.map_y, cv2.INTER_LINEAR)
    values = values.reshape(-1, 3).astype(np.float64)
    zero = cv2.boxFilter((linear <= 0).astype(np.float32), -1, size, normalize=True)
    clipped = cv2.remap(zero, region.map_x, region.map_y, cv2.INTER_NEAREST).reshape(-1, 3)
    touched = np.flatnonzero((clipped > 0).any(axis=1))
    if touched.size:
        half = region.box // 2
        h, w = linear.shape[:2]
        cx = np.rint(region.map_x.ravel()[touched]).astype(np.intp)
        cy = np.rint(region.map_y.ravel()[touched]).astype(np.intp)
        offsets = np.arange(-half, half + 1)
        xs = np.clip(cx[:, None, None] + offsets[None, None, :], 0, w - 1)
        ys = np.clip(cy[:, None, None] + offsets[None, :, None], 0, h - 1)
        patches = linear[ys, xs].reshape(touched.size, -1, 3)
        medians = np.median(patches, axis=1).astype(np.float64)
        values[touched] = np.where(clipped[touched] > 0, medians, values[touched])
        values[clipped >= 0.5] = np.nan
    return values


def _check_saturation(
    name: str, image: NDArray[Any], region: _Region, settings: ToneSettings
) -> None:
    top = 255 if image.dtype == np.uint8 else 65535
    pixels = image[region.mask]
    share = float(np.mean((pixels >= top).any(axis=-1))) if pixels.size else 0.0
    if share > settings.max_saturated:
        raise CalibrationError(
            f"the tone ramp {name} is saturated: {100 * share:.1f}% of the panel's pixels are "
            "at the top code",
            hint="lower the exposure (shorter shutter or lower ISO) until the white frame's "
            "brightest pixels stay below the maximum; turn off auto exposure",
        )


def _check_captures(names: tuple[str, ...], captures: Mapping[str, NDArray[Any]]) -> None:
    missing = [name for name in names if name not in captures]
    if missing:
        raise CalibrationError(
            f"missing tone captures: {', '.join(missing)}",
            hint="take one photo per tone frame, named after it (tone-grey-017.jpg)",
        )
    shapes = {captures[n].shape[:2] for n in names if not n.startswith("tone-bracket-")}
    if len(shapes) > 1:
        raise CalibrationError(
            "inconsistent tone captures: the photos differ in size",
            hint="take every photo with the same camera, zoom and resolution, without moving it",
        )


def _camera_response(
    manifest: ToneManifest,
    captures: Mapping[str, NDArray[Any]],
    camera_curve: str | CameraResponse,
) -> CameraResponse:
    if isinstance(camera_curve, CameraResponse):
        return camera_curve
    if camera_curve == "debevec":
        names = manifest.bracket_names()
        if not names:
            raise CalibrationError(
                "the camera curve is to be recovered from brackets, but the tone manifest has none",
                hint="make the tone patterns with brackets, or give the camera's curve "
                "(--camera-curve srgb)",
            )
        _check_captures(names, captures)
        return recover_camera_response([captures[n] for n in names], manifest.brackets)
    try:
        bits = 8 if captures["tone-black"].dtype == np.uint8 else 16
        return CameraResponse.from_curve(camera_curve, bits)
    except InputError as error:
        raise CalibrationError(
            str(error), hint="use srgb, linear, gamma:G or debevec for the camera curve"
        ) from None


@dataclass(frozen=True)
class _Measured:
    black: NDArray[np.float64]
    whites: dict[str, NDArray[np.float64]]
    frames: dict[str, NDArray[np.float64]]
    region: _Region
    response: CameraResponse


def _measure(
    manifest: ToneManifest,
    captures: Mapping[str, NDArray[Any]],
    camera_curve: str | CameraResponse,
    settings: ToneSettings,
    location: PanelLocation | None = None,
) -> _Measured:
    ramp_names = tuple(n for n in manifest.names() if not n.startswith("tone-bracket-"))
    if location is not None:
        ramp_names = tuple(n for n in ramp_names if n != "tone-markers")
    _check_captures(ramp_names, captures)
    markers = captures["tone-markers"] if location is None else captures["tone-black"]
    region = _region(manifest, markers, settings, location)
    white_names = {channel: f"tone-{channel}-255" for channel in CHANNELS}
    for name in white_names.values():
        _check_saturation(name, captures[name], region, settings)
    black_pixels = captures["tone-black"][region.mask]
    clipped = float(np.max(np.mean(black_pixels == 0, axis=0))) if black_pixels.size else 0.0
    if clipped > settings.max_black_clipped:
        raise CalibrationError(
            f"the black frame is clipped at the camera's zero code in {100 * clipped:.0f}% of "
            "the panel's pixels: the dark tones would read too dark",
            hint="raise the exposure (keeping white below saturation) or lower the camera's "
            "noise (lower ISO, longer shutter), or use RAW-derived linear images",
        )
    response = _camera_response(manifest, captures, camera_curve)
    frames = {
        name: _samples(response.linearise(captures[name]), region)
        for name in ramp_names
        if name != "tone-markers"
    }
    black = frames["tone-black"]
    # A black box half clipped at zero holds no value; the black is far below the noise
    # there, so the region's median black (vignetting scales it by a few % only) stands in
    # rather than losing the box for every code.
    missing = ~np.isfinite(black)
    if missing.any():
        fill = np.nanmedian(np.where(missing.all(axis=0), 0.0, black), axis=0)
        black = np.where(missing, fill[None, :], black)
        frames["tone-black"] = black
    signal = float(np.max(np.nanmean(frames[white_names["grey"]] - black, axis=0)))
    if signal < settings.min_signal:
        raise CalibrationError(
            f"the tone captures are too dark (white − black is {100 * signal:.1f}% of full scale)",
            hint="raise the exposure until white is well above black, without saturating",
        )
    whites = {channel: frames[name] for channel, name in white_names.items()}
    return _Measured(black, whites, frames, region, response)


#: Least share of the sample boxes that must hold a value (not half clipped at the
#: camera's zero) for a code to be measured; darker codes are left out of the fit.
MIN_VALID_BOXES = 0.25


def _relative_light(
    measured: _Measured, channel: str, frame: NDArray[np.float64]
) -> tuple[float, float]:
    """Equation (1): ``(Y, σ_Y)`` of one frame in one channel's direction."""
    black, white = measured.black, measured.whites[channel]
    direction = np.nanmean(white - black, axis=0)
    numerator = (frame - black) @ direction
    denominator = (white - black) @ direction
    ratio = numerator / np.where(np.abs(denominator) > 1e-9, denominator, np.nan)
    total = ratio.size
    ratio = ratio[np.isfinite(ratio)]
    if ratio.size < MIN_VALID_BOXES * total:  # clipped in most boxes: no value (dropped)
        return math.nan, math.nan
    return float(np.mean(ratio)), float(np.std(ratio) / math.sqrt(max(ratio.size, 1)))


# --------------------------------------------------------------------------- fitting


def _fit_gamma(
    x: NDArray[np.float64], y: NDArray[np.float64], sigma: NDArray[np.float64]
) -> tuple[float, float]:
    """Weighted least squares of ``y = x**γ``; ``(γ, σ_γ)``."""
    from scipy.optimize import least_squares

    s = np.hypot(sigma, 1e-3 * np.abs(y) + 1e-6)
    start = float(np.median(np.log(np.clip(y, 1e-6, None)) / np.log(x)))
    start = min(max(start, 0.2), 9.0)

    def residual(g: NDArray[np.float64]) -> NDArray[np.float64]:
        return (x ** g[0] - y) / s

    def jacobian(g: NDArray[np.float64]) -> NDArray[np.float64]:
        return (x ** g[0] * np.log(x) / s)[:, None]

    fit = least_squares(residual, [start], jac=jacobian, bounds=(0.11, 9.99), method="trf")
    gamma = float(fit.x[0])
    dof = max(x.size - 1, 1)
    chi2 = float(np.sum(fit.fun**2)) / dof
    information = float(np.sum(jacobian(fit.x)[:, 0] ** 2))
    sd = math.sqrt(max(chi2, 1.0) / information) if information > 0 else math.inf
    return gamma, sd


def _fit_channel(
    channel: str,
    codes: NDArray[np.int64],
    y: NDArray[np.float64],
    sigma: NDArray[np.float64],
    settings: ToneSettings,
) -> ChannelFit:
    from scipy.interpolate import PchipInterpolator

    # Codes the noise hides (clipped at the camera's zero in most boxes) are left out:
    # fit what the data support, and say which.
    measured = np.isfinite(y)
    dropped = [int(c) for c in codes[~measured]]
    codes, y, sigma = codes[measured], y[measured], sigma[measured]
    if (codes > 0).sum() - (codes == 255).sum() < 2:
        kept = int(((codes > 0) & (codes < 255)).sum())
        raise CalibrationError(
            f"the {channel} ramp is below the camera's noise at "
            + ("every code" if kept == 0 else f"all but {kept} code{'s' if kept > 1 else ''}")
            + " between black and white",
            hint="raise the exposure (keeping white below saturation) or lower the camera's "
            "noise (lower ISO, longer shutter), or use RAW-derived linear images",
        )
    # Monotonic: a fall beyond the noise is not a panel's tone response.
    for i in range(1, y.size):
        fall = y[i - 1] - y[i]
        allowed = settings.monotonic_sigma * math.hypot(sigma[i - 1], sigma[i]) + 1e-3
        if fall > allowed:
            raise CalibrationError(
                f"the {channel} response is not monotonic: code {codes[i]} is darker than code "
                f"{codes[i - 1]} by {fall:.4f} of white",
                residual_rms=fall,
                hint="turn off the panel's dynamic contrast, local dimming and ambient-light "
                "sensor, and the camera's auto exposure; keep the room light constant",
            )
    x = codes / 255.0
    inner = (codes > 0) & (codes < 255)
    gamma, gamma_sd = _fit_gamma(x[inner], y[inner], sigma[inner])
    model_y = x**gamma
    rms = float(np.sqrt(np.mean((model_y[inner] - y[inner]) ** 2)))
    colour_of = _CHANNEL_RGB[channel]
    model_error = delta_e_2000(model_y[:, None] * colour_of, y[:, None] * colour_of)
    noise = delta_e_2000(
        np.clip(y + 2 * sigma, 0, None)[:, None] * colour_of, y[:, None] * colour_of
    )
    excess = float(np.max(model_error - noise))
    if excess <= settings.gamma_max_delta_e:
        model, lut = "gamma", None
        reason = (
            f"gamma {gamma:.4f} fits within ΔE00 {max(excess, 0):.2f} beyond noise "
            f"(≤ {settings.gamma_max_delta_e}); RMS {rms:.2e} of white"
        )
        gamma50 = gamma
    else:
        model = "lut"
        monotone = np.maximum.accumulate(np.clip(y, 0.0, 1.0))
        monotone[0], monotone[-1] = 0.0, 1.0
        curve = PchipInterpolator(x, monotone)
        grid = np.linspace(0.0, 1.0, settings.lut_size)
        lut = tuple(float(round(v, 7)) for v in np.clip(curve(grid), 0.0, 1.0))
        worst = int(np.argmax(model_error - noise))
        reason = (
            f"the best gamma ({gamma:.4f}) misses code {codes[worst]} by ΔE00 {excess:.2f} "
            f"beyond noise (> {settings.gamma_max_delta_e}): {settings.lut_size}-entry LUT "
            f"through the {codes.size} measured codes"
        )
        half = float(curve(0.5))
        gamma50 = math.log(half) / math.log(0.5) if half > 0 else math.nan
    if dropped:
        reason += (
            f"; code{'s' if len(dropped) > 1 else ''} {', '.join(map(str, dropped))} left "
            "out (clipped at the camera's zero code in most of the panel)"
        )
    return ChannelFit(
        channel, codes, y, sigma, gamma, gamma_sd, rms, max(excess, 0.0), model, reason, lut,
        gamma50,
    )  # fmt: skip


def solve_tone(
    manifest: ToneManifest,
    captures: Mapping[str, NDArray[Any]],
    *,
    camera_curve: str | CameraResponse = "srgb",
    settings: ToneSettings | None = None,
    location: PanelLocation | None = None,
) -> ToneResult:
    """Solve each channel's tone response from the captures of the tone frames.

    Parameters
    ----------
    manifest
        The tone frames shown (:class:`~calibration.tone_patterns.ToneManifest`).
    captures
        ``{frame name: photo}``, ``(h, w, 3)`` uint8/uint16 RGB.
    camera_curve
        ``"srgb"`` (ordinary camera output), ``"linear"``, ``"gamma:G"``, ``"debevec"``
        (recover it from the ``tone-bracket-<k>`` captures) or a :class:`CameraResponse`.
    settings
        Thresholds (:class:`ToneSettings`).
    location
        Where the panel is in the photos, when already known (the live path reuses the
        last lens pass's: the camera has not moved); ``tone-markers`` is then not needed.

    Returns
    -------
    ToneResult

    Raises
    ------
    CalibrationError
        With a hint: missing or mismatched captures, no panel or markers missing,
        saturation, too dark, a non-monotonic response, or a camera response that cannot
        be recovered.
    """
    settings = settings or ToneSettings()
    if manifest.compensation is not None:
        raise CalibrationError(
            "these tone frames are pre-compensated (verification frames), not ramps to solve",
            hint="solve from the plain tone patterns; verify with `lfd calibrate tone verify`",
        )
    measured = _measure(manifest, captures, camera_curve, settings, location)
    codes = np.asarray(manifest.levels, dtype=np.int64)
    fits: dict[str, ChannelFit] = {}
    for channel in CHANNELS:
        values, sigmas = [0.0], [0.0]
        for name in manifest.ramp_names(channel):
            y, s = _relative_light(measured, channel, measured.frames[name])
            values.append(y)
            sigmas.append(s)
        # Code 0 is the black frame itself: exact by construction; give it the noise floor.
        sigmas[0] = float(np.min(sigmas[1:]))
        fits[channel] = _fit_channel(
            channel, codes, np.asarray(values), np.asarray(sigmas), settings
        )
    primaries = np.stack(
        [np.nanmean(measured.whites[c] - measured.black, axis=0) for c in ("red", "green", "blue")],
        axis=1,
    )
    additivity = _check_additivity(manifest, measured, settings)
    # Systematic floor: a light error of `additivity` (share of white) at mid-grey moves γ
    # by additivity / (Y(½)·ln 2), since ∂Y/∂γ = Y·ln x at x = ½.
    fits = {
        name: dataclasses.replace(
            fit,
            gamma_sigma=math.hypot(fit.gamma_sigma, additivity / (0.5**fit.gamma * math.log(2))),
        )
        for name, fit in fits.items()
    }
    location = measured.region.location
    return ToneResult(
        fits,
        measured.response.method,
        primaries,
        location.homography,
        location.reprojection_rms,
        measured.response,
        additivity,
        location.distortion,
    )


def _check_additivity(manifest: ToneManifest, measured: _Measured, settings: ToneSettings) -> float:
    """Grey must be red + green + blue at every code (light adds); the worst share of white."""
    with warnings.catch_warnings():
        # A camera pixel clipped in every frame of one patch is NaN there; it takes no part.
        warnings.simplefilter("ignore", RuntimeWarning)
        return _worst_additivity(manifest, measured, settings)


def _worst_additivity(manifest: ToneManifest, measured: _Measured, settings: ToneSettings) -> float:
    black = np.nanmean(measured.black, axis=0)
    white = float(np.max(np.abs(np.nanmean(measured.whites["grey"], axis=0) - black)))
    worst, worst_code = 0.0, 0
    for code in manifest.levels[1:]:
        grey = np.nanmean(measured.frames[f"tone-grey-{code:03d}"], axis=0) - black
        total = sum(
            np.nanmean(measured.frames[f"tone-{c}-{code:03d}"], axis=0) - black
            for c in ("red", "green", "blue")
        )
        error = float(np.max(np.abs(grey - total))) / max(white, 1e-9)
        if error > worst:
            worst, worst_code = error, code
    if worst > settings.max_additivity:
        raise CalibrationError(
            f"the channels do not add up: grey at code {worst_code} differs from red + green "
            f"+ blue by {100 * worst:.1f}% of white",
            residual_rms=worst,
            hint="photograph PNG/RAW or at the camera's highest JPEG quality, fix the white "
            "balance, and turn off the panel's dynamic contrast",
        )
    return worst


def verify_tone(
    manifest: ToneManifest,
    captures: Mapping[str, NDArray[Any]],
    *,
    camera_curve: str | CameraResponse = "srgb",
    settings: ToneSettings | None = None,
    location: PanelLocation | None = None,
) -> ToneVerification:
    """CIEDE2000 of re-captured pre-compensated ramps (module docstring).

    Parameters
    ----------
    manifest
        Verification frames: a manifest with a ``compensation`` (``(tone, target)``).
    captures
        ``{frame name: photo}``.
    camera_curve
        As :func:`solve_tone` (a :class:`CameraResponse` from the solve for ``debevec``).
    location
        As :func:`solve_tone`.

    Raises
    ------
    CalibrationError
        The manifest is not pre-compensated, or any failure of :func:`solve_tone`'s
        measurement.
    """
    settings = settings or ToneSettings()
    if manifest.compensation is None:
        raise CalibrationError(
            "these tone frames are not pre-compensated, so there is nothing to verify",
            hint="make verification frames with `lfd calibrate tone patterns --compensate`",
        )
    from conversion.tone import target_eotf

    _, target = manifest.compensation
    measured = _measure(manifest, captures, camera_curve, settings, location)
    black = np.nanmean(measured.black, axis=0)
    primaries = np.stack(
        [np.nanmean(measured.whites[c], axis=0) - black for c in ("red", "green", "blue")], axis=1
    )
    if abs(np.linalg.det(primaries)) < 1e-12:
        raise CalibrationError(
            "the panel's primaries cannot be told apart in the captures",
            hint="use a colour camera with auto white balance off",
        )
    inverse = np.linalg.inv(primaries)
    references = {f"tone-{c}-255" for c in ("red", "green", "blue")}
    delta: dict[str, float] = {}
    for channel in CHANNELS:
        for code, name in zip(manifest.levels[1:], manifest.ramp_names(channel), strict=True):
            if name in references:
                continue
            rgb = inverse @ (np.nanmean(measured.frames[name], axis=0) - black)
            intended = float(target_eotf(np.array([code / 255.0]), target)[0])
            goal = intended * _CHANNEL_RGB[channel]
            delta[name] = float(delta_e_2000(rgb, goal))
    return ToneVerification(delta, target)


def _read(folder: str | os.PathLike[str], names: tuple[str, ...]) -> dict[str, NDArray[Any]]:
    from calibration.solve import read_captures

    return read_captures(folder, names)


def solve_tone_from_folders(
    patterns_dir: str | os.PathLike[str], captures_dir: str | os.PathLike[str], **kwargs: Any
) -> tuple[ToneManifest, ToneResult]:
    """Read a tone pattern folder's manifest and the captures, then :func:`solve_tone`."""
    manifest = ToneManifest.read(patterns_dir)
    names = manifest.names()
    if kwargs.get("camera_curve", "srgb") != "debevec":
        names = tuple(n for n in names if not n.startswith("tone-bracket-"))
    return manifest, solve_tone(manifest, _read(captures_dir, names), **kwargs)


def verify_tone_from_folders(
    patterns_dir: str | os.PathLike[str], captures_dir: str | os.PathLike[str], **kwargs: Any
) -> tuple[ToneManifest, ToneVerification]:
    """Read verification frames' manifest and their captures, then :func:`verify_tone`."""
    manifest = ToneManifest.read(patterns_dir)
    return manifest, verify_tone(manifest, _read(captures_dir, manifest.names()), **kwargs)


# --------------------------------------------------------------------------- outputs


def write_tone_cube(
    tone: ToneResponse,
    path: str | os.PathLike[str],
    *,
    target: str = "srgb",
    size: int = 1024,
    title: str = "lfd tone compensation",
) -> Path:
    """Write the compensation of :func:`conversion.tone.compensation_curve` as a ``.cube``.

    The LUT maps a pixel value encoded for ``target`` to the code to send to the panel
    (load it in a video player or OBS to pre-compensate there). Written as a
    ``colour.LUT3x1D`` with ``colour.io.write_LUT`` (Iridas ``.cube``; a 1D LUT reads
    back as ``LUT3x1D``, calibration-notes.md §5).

    Raises
    ------
    InputError
        ``size`` outside 2..65536, or an unknown target.
    """
    import colour

    from conversion.tone import compensation_curve

    if not 2 <= size <= 65536:
        raise InputError(f"cube size must be 2..65536, not {size}")
    grid = np.linspace(0.0, 1.0, size)
    table = compensation_curve(tone, grid, target=target)
    models = ", ".join(
        f"{name} " + (f"gamma {c.gamma}" if c.gamma is not None else f"LUT {len(c.lut or ())}")
        for name, c in (("R", tone.red), ("G", tone.green), ("B", tone.blue))
    )
    lut = colour.LUT3x1D(
        table,
        name=title,
        comments=[f"panel response: {models}", f"input encoded for {target}; output panel code"],
    )
    file = Path(path)
    colour.io.write_LUT(lut, str(file), decimals=7, method="Iridas Cube")
    return file


def tone_to_profile(
    profile: DisplayProfile,
    result: ToneResult,
    verification: ToneVerification | None = None,
    *,
    origin: str | None = None,
    created: datetime | None = None,
) -> DisplayProfile:
    """``profile`` with the measured tone in ``colour`` and the tone's provenance added.

    The lens's provenance is kept (source, nominal flag); the method, residuals
    (``tone_rms_<channel>``, ``tone_delta_e_*``) and uncertainties
    (``tone_gamma_<channel>``) gain the tone's, and ``created`` becomes now. A template
    (``source == "template"``) becomes a ``camera-calibration`` profile whose lens stays
    marked nominal.
    """
    tone = result.tone_response(verification)
    old = profile.provenance
    residuals = dict(old.residuals)
    uncertainty = dict(old.uncertainty)
    for name in ("red", "green", "blue"):
        fit = result.channels[name]
        residuals[f"tone_rms_{name}"] = fit.gamma_rms
        residuals[f"tone_gamma_delta_e_{name}"] = fit.gamma_delta_e
        uncertainty[f"tone_gamma_{name}"] = fit.gamma_sigma
    if verification is not None:
        residuals["tone_delta_e_mean"] = verification.mean
        residuals["tone_delta_e_max"] = verification.max
    models = "; ".join(
        f"{name} {fit.model}"
        + (f" {fit.gamma:.4f}±{fit.gamma_sigma:.1g}" if fit.model == "gamma" else "")
        for name, fit in result.channels.items()
        if name != "grey"
    )
    check = (
        f", verified ΔE00 mean {verification.mean:.2f} max {verification.max:.2f} "
        f"({'passes' if verification.passed else 'fails'} DisplayCAL's 1.0/3)"
        if verification is not None
        else ", not verified"
    )
    method = f"tone: camera ramps, {result.camera} camera curve; {models}{check}"
    provenance = Provenance(
        source="camera-calibration" if old.source == "template" else old.source,
        nominal=old.nominal or old.source == "template",
        created=created or datetime.now(UTC),
        method=f"{old.method}; {method}" if old.method else method,
        origin=old.origin if origin is None else origin,
        notes=_joined_notes(old.notes, result.uncertain_reason()),
        residuals=residuals,
        uncertainty=uncertainty,
    )
    updated = profile.model_copy(update={"colour": tone, "provenance": provenance})
    return DisplayProfile.model_validate(updated.model_dump())


def _joined_notes(notes: str | None, uncertain: str | None) -> str | None:
    """The provenance notes with the tone's uncertain verdict added (a stale one replaced)."""
    kept = [p for p in (notes or "").split("; ") if p and not p.startswith("uncertain: tone ")]
    if uncertain is not None:
        kept.append(f"uncertain: {uncertain}")
    return "; ".join(kept) or None
