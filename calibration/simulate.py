"""The physical simulator: what a camera photographs when a pattern is shown on a panel.

The chain, for a pattern (``(H, W, 3)`` uint8, one value per output subpixel):

1. **Panel tone**: encoded value → relative light ``E = b + (1 − b)·EOTF(V)``
   (:class:`~calibration.camera.PanelOptics` ``gamma``, black level ``b``).
2. **Lens**: every lenticule (a run of constant ``floor(z)`` along a row, ``z`` from the
   *true* profile, plus any lens-sheet deformation) shows over its whole width the
   crosstalk-weighted mean of its subpixels around the seen phase ``z_s``
   (:mod:`calibration._lens_kernel`, :mod:`calibration.viewpoint`): a viewer at the
   nominal central position sees ``z_s = 0.5`` everywhere, a sideways move shifts it,
   a nearer or farther one adds a ramp. The result is the radiance of the lens plane,
   in panel pixel coordinates.
3. **Camera** (:class:`~calibration.camera.CameraConfig`): the homography of its pose
   (:func:`~calibration.camera.camera_homography`) onto an ``oversample``× grid
   (``oversample = 1`` point-samples and may alias the lenticules), through the lens's
   radial distortion when it has one (each grid point of the photo is traced back
   through equation (1) of :mod:`calibration.distortion`, inverted, to the ideal
   pinhole image and the panel), Gaussian lens blur, area integration over each pixel,
   vignetting ``1 − v·r²``, ambient light, exposure to electrons, Poisson shot noise (Gaussian approximation, variance = mean)
   and read noise, clipping at the full well (saturation), the camera's tone curve,
   8/16-bit quantisation, optionally JPEG.

Public API
----------
- :func:`panel_radiance` ``(pattern, profile, optics, viewpoint) -> (H, W, 3) float32``
- :func:`photograph` ``(radiance, homography, camera, *, seed_key="", focal_px=None)
  -> uint8|uint16``
- :func:`simulate_capture` ``(pattern, profile, camera, optics, *, name="") -> image``
- :func:`simulate_captures` ``(profile, patterns_dir, out_dir, camera, optics) -> Truth``
- :class:`Truth` (written as ``truth.json`` beside the captures)

References
----------
calibration-notes.md §2.1 (model), §2.4 (finite distance), §2.5 (camera simulation);
D. C. Brown (1966) and OpenCV's camera model for the lens distortion.
"""

from __future__ import annotations

import functools
import json
import os
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from calibration.camera import (
    CameraConfig,
    PanelOptics,
    camera_focal_px,
    camera_homography,
    camera_viewpoint,
    principal_point,
)
from calibration.distortion import RadialDistortion
from calibration.patterns import PatternManifest
from calibration.phase import LensPlane, subpixel_offsets
from calibration.transfer import decode, encode
from calibration.viewpoint import Viewpoint, nominal_distance_mm, seen_phase_coefficients
from conversion.imageio import read_image, write_image
from lfd.errors import InputError
from lfd.profiles.io import atomic_write_text
from lfd.profiles.model import DisplayProfile
from lfd.profiles.render import render_parameters

__all__ = [
    "LensResponse",
    "Truth",
    "panel_radiance",
    "photograph",
    "simulate_capture",
    "simulate_captures",
    "simulate_frames",
]

TRUTH_NAME = "truth.json"

#: Linear levels of the table that applies the camera curve and quantises.
_CURVE_LEVELS = 1 << 18


def _nominal_mm(profile: DisplayProfile, optics: PanelOptics) -> float:
    panel = profile.panel
    return optics.nominal_distance_mm or nominal_distance_mm(panel.width, panel.height, panel.dpi)


def seen_phase(
    profile: DisplayProfile, optics: PanelOptics, viewpoint: Viewpoint
) -> tuple[float, float, float]:
    """``(s0, sx, sy)`` of the phase the viewpoint sees through the true lens."""
    panel = profile.panel
    return seen_phase_coefficients(
        LensPlane.from_profile(profile),
        panel.width,
        panel.height,
        panel.dpi,
        profile.viewing.view_cone,
        viewpoint,
        nominal_mm=_nominal_mm(profile, optics),
        gap=optics.gap_px,
    )


@dataclass(frozen=True)
class LensResponse:
    """The lens seen from one viewpoint, as a sparse linear map (step 2 of the module docstring).

    Built once per (profile, optics, viewpoint) by :meth:`build`; :meth:`radiance` then
    applies it to any number of patterns cheaply (the weights do not depend on the
    pattern). Arrays are ``(H, W, 3)``; see
    :func:`calibration._lens_kernel.lens_response_kernel`.
    """

    weight: NDArray[np.float32]
    subpixel_bin: NDArray[np.int32]
    pixel_bin: NDArray[np.int32]
    bins_per_row: int
    emission_lut: NDArray[np.float32]

    @classmethod
    def build(
        cls, profile: DisplayProfile, optics: PanelOptics, viewpoint: Viewpoint
    ) -> LensResponse:
        """Compute the response of the **true** ``profile``'s lens seen from ``viewpoint``."""
        from calibration._lens_kernel import lens_response_kernel

        params = render_parameters(profile)
        plane = LensPlane.from_params(params)
        d20, d11, d02 = optics.deformation
        bins_per_row = int(np.ceil(abs(plane.p) + abs(d20) + 2 * abs(d11) + abs(d02))) + 8
        weight, sub_bin, pix_bin = lens_response_kernel(
            params.height,
            params.width,
            np.array([plane.p, plane.q, plane.center]),
            np.ascontiguousarray(subpixel_offsets(params)),
            params.cell_pattern_mode if len(params.cells) > 0 else 0,
            np.asarray(optics.deformation, dtype=np.float64),
            np.asarray(seen_phase(profile, optics, viewpoint), dtype=np.float64),
            float(optics.crosstalk_sigma),
            bins_per_row,
        )
        black = optics.black_level
        lut = black + (1 - black) * decode(np.arange(256) / 255.0, optics.gamma)
        return cls(weight, sub_bin, pix_bin, bins_per_row, lut.astype(np.float32))

    def radiance(self, pattern: NDArray[np.uint8]) -> NDArray[np.float32]:
        """Radiance of the lens plane for a pattern, relative to white, ``(H, W, 3)`` float32.

        Raises
        ------
        InputError
            The pattern is not ``(H, W, 3)`` uint8 of the panel's size.
        """
        if pattern.shape != self.weight.shape or pattern.dtype != np.uint8:
            height, width = self.weight.shape[:2]
            raise InputError(
                f"a pattern for this {width}x{height} panel must be ({height}, {width}, 3) "
                f"uint8, not {pattern.shape} {pattern.dtype}"
            )
        first = pattern[0, 0]
        if (pattern == first).all():
            # A flat field looks flat through any lens.
            return np.broadcast_to(self.emission_lut[first], pattern.shape).copy()
        from calibration._lens_kernel import apply_response_kernel

        return apply_response_kernel(
            self.weight,
            self.subpixel_bin,
            self.pixel_bin,
            np.ascontiguousarray(pattern),
            self.emission_lut,
            self.bins_per_row,
        )


def panel_radiance(
    pattern: NDArray[np.uint8],
    profile: DisplayProfile,
    optics: PanelOptics,
    viewpoint: Viewpoint,
) -> NDArray[np.float32]:
    """Radiance of the lens plane seen from ``viewpoint``, relative to white, ``(H, W, 3)``.

    One-off form of :class:`LensResponse` (build it once for many patterns).

    Parameters
    ----------
    pattern
        ``(H, W, 3)`` uint8 RGB shown 1:1 on the panel (``H, W`` = the panel's size).
    profile
        The **true** profile (lens and subpixel layout).
    optics
        Crosstalk, tone, black level, deformation.
    viewpoint
        Where the viewer is (the camera's centre of projection).

    Raises
    ------
    InputError
        The pattern is not the panel's size or not uint8 RGB.
    """
    return LensResponse.build(profile, optics, viewpoint).radiance(pattern)


@functools.lru_cache(maxsize=4)
def _vignetting(width: int, height: int, strength: float) -> NDArray[np.float32]:
    """Relative illumination ``1 − v·r²`` (r = 1 at the frame's corner), ``(h, w)``."""
    x = (np.arange(width, dtype=np.float32) - (width - 1) / 2) / ((width - 1) / 2)
    y = (np.arange(height, dtype=np.float32) - (height - 1) / 2) / ((height - 1) / 2)
    r2 = (x[None, :] ** 2 + y[:, None] ** 2) / 2
    return (1.0 - np.float32(strength) * r2).astype(np.float32)


def _seed(camera: CameraConfig, key: str) -> int:
    return (camera.seed * 1_000_003 + zlib.crc32(key.encode())) % (2**63)


@functools.lru_cache(maxsize=1)
def _distorted_maps(
    homography: tuple[float, ...],
    width: int,
    height: int,
    oversample: int,
    k1: float,
    k2: float,
    centre: tuple[float, float],
    focal_px: float,
) -> tuple[NDArray[np.int16], NDArray[np.uint16]]:
    """``cv2.remap`` maps of :func:`_warp_distorted` (``cv2.convertMaps`` fixed point).

    Cached (the last camera): a set of frames shares one geometry, and the maps cost
    several times the remap itself.
    """
    s = oversample
    distortion = RadialDistortion.from_opencv(k1, k2, focal_px, width, height, centre)
    inverse = np.linalg.inv(np.asarray(homography, dtype=np.float64).reshape(3, 3))
    gx = (np.arange(width * s, dtype=np.float64) - (s - 1) / 2) / s
    map_x = np.empty((height * s, width * s), dtype=np.float32)
    map_y = np.empty((height * s, width * s), dtype=np.float32)
    rows = max(1, (1 << 20) // (width * s))  # ~1 M points a strip bounds the temporaries
    for r0 in range(0, height * s, rows):
        gy = (np.arange(r0, min(r0 + rows, height * s), dtype=np.float64) - (s - 1) / 2) / s
        grid = np.stack(np.broadcast_arrays(gx[None, :], gy[:, None]), axis=-1)
        ideal = distortion.undistort(grid)
        x = inverse[0, 0] * ideal[..., 0] + inverse[0, 1] * ideal[..., 1] + inverse[0, 2]
        y = inverse[1, 0] * ideal[..., 0] + inverse[1, 1] * ideal[..., 1] + inverse[1, 2]
        z = inverse[2, 0] * ideal[..., 0] + inverse[2, 1] * ideal[..., 1] + inverse[2, 2]
        map_x[r0 : r0 + gy.size] = x / z
        map_y[r0 : r0 + gy.size] = y / z
    # Fixed point, 1/32 px: the precision of warpPerspective's own bilinear sampling (the
    # pinhole path), in 6 bytes a sample instead of 8.
    fixed, fraction = cv2.convertMaps(map_x, map_y, cv2.CV_16SC2, nninterpolation=False)
    return fixed, fraction


def _warp_distorted(
    radiance: NDArray[np.float32],
    homography: NDArray[np.float64],
    camera: CameraConfig,
    focal_px: float,
) -> NDArray[np.float32]:
    """The ``oversample``× grid of a camera with radial distortion, ``(h·s, w·s, 3)``.

    Grid point ``g`` is at camera pixel ``u_d = (g − (s − 1)/2)/s`` (the centres of the
    ``s × s`` sub-samples of each pixel); it sees the ideal point ``u`` with
    ``distort(u) = u_d`` (:mod:`calibration.distortion` equation (1)), that is the panel
    at ``H⁻¹·u`` (bilinear, as ``warpPerspective``).
    """
    fixed, fraction = _distorted_maps(
        tuple(float(v) for v in np.asarray(homography, dtype=np.float64).ravel()),
        camera.width,
        camera.height,
        camera.oversample,
        camera.k1,
        camera.k2,
        principal_point(camera),
        float(focal_px),
    )
    return cv2.remap(
        np.ascontiguousarray(radiance),
        fixed,
        fraction,
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=(0.0, 0.0, 0.0),
    )


def photograph(
    radiance: NDArray[np.float32],
    homography: NDArray[np.float64],
    camera: CameraConfig,
    *,
    seed_key: str = "",
    focal_px: float | None = None,
) -> NDArray[np.uint8] | NDArray[np.uint16]:
    """Photograph a lens-plane radiance image (step 3 of the module docstring).

    Parameters
    ----------
    radiance
        ``(H, W, 3)`` float32 linear radiance relative to the panel's white.
    homography
        Panel pixels → ideal (pinhole) camera pixels, ``(3, 3)``.
    camera
        The camera.
    seed_key
        Mixed into the noise seed (the frame's name), so frames differ but repeat.
    focal_px
        The camera's focal length, px (:func:`~calibration.camera.camera_focal_px`);
        needed only for a lens with distortion (``camera.k1`` or ``k2`` not 0), whose
        coefficients are on coordinates normalised by it. Default ``camera.focal_px``.

    Returns
    -------
    NDArray
        ``(camera.height, camera.width, 3)`` RGB, uint8 (or uint16 for ``bit_depth`` 16).

    Raises
    ------
    InputError
        A distorted camera without a focal length, or a distortion that folds the image
        inside the frame.
    """
    s = camera.oversample
    w, h = camera.width, camera.height
    if camera.k1 == 0 and camera.k2 == 0:
        to_grid = np.array([[s, 0, (s - 1) / 2], [0, s, (s - 1) / 2], [0, 0, 1]], dtype=np.float64)
        image = cv2.warpPerspective(
            np.ascontiguousarray(radiance),
            to_grid @ homography,
            (w * s, h * s),
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=(0.0, 0.0, 0.0),
        )
    else:
        focal = focal_px if focal_px is not None else camera.focal_px
        if focal is None:
            raise InputError(
                "a camera with lens distortion (k1, k2) needs its focal length to photograph: "
                "pass focal_px (calibration.camera.camera_focal_px) or set the camera's focal_px"
            )
        image = _warp_distorted(radiance, homography, camera, focal)
    if s > 1:  # area integration over each pixel (an exact box mean for integer factors)
        image = cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA)
    if camera.blur_sigma_px > 0:  # lens blur; convolutions commute with the box mean
        image = cv2.GaussianBlur(image, (0, 0), camera.blur_sigma_px)
    gain = _vignetting(w, h, camera.vignetting)[:, :, None]
    rng = np.random.default_rng(_seed(camera, seed_key))
    full_well = camera.full_well_e
    electrons = (image * gain + camera.ambient) * np.float32(camera.exposure * full_well)
    # Shot noise (Poisson, variance = mean electrons) and read noise in one Gaussian draw.
    sigma = np.sqrt(np.maximum(electrons, 0) + np.float32(camera.read_noise_e**2))
    electrons += sigma * rng.standard_normal(electrons.shape, np.float32)
    # Tone curve and quantisation through a table over 2**18 linear levels (≤ 0.02 code).
    dtype = np.uint8 if camera.bit_depth == 8 else np.uint16
    max_code = np.iinfo(dtype).max
    levels = np.linspace(0.0, 1.0, _CURVE_LEVELS)
    table = np.rint(encode(levels, camera.curve) * max_code).astype(dtype)
    index = np.clip(electrons * np.float32((_CURVE_LEVELS - 1) / full_well), 0, _CURVE_LEVELS - 1)
    out = table[np.rint(index).astype(np.int32)]
    return out


def simulate_capture(
    pattern: NDArray[np.uint8],
    profile: DisplayProfile,
    camera: CameraConfig,
    optics: PanelOptics,
    *,
    name: str = "",
) -> NDArray[np.uint8] | NDArray[np.uint16]:
    """The photo ``camera`` takes of ``pattern`` shown on a panel whose true profile is ``profile``."""
    panel = profile.panel
    nominal = _nominal_mm(profile, optics)
    homography = camera_homography(camera, panel.width, panel.height, panel.dpi, nominal)
    focal = camera_focal_px(camera, panel.width, panel.height, panel.dpi, nominal)
    radiance = panel_radiance(pattern, profile, optics, camera_viewpoint(camera))
    return photograph(radiance, homography, camera, seed_key=name, focal_px=focal)


def simulate_frames(
    manifest: PatternManifest,
    profile: DisplayProfile,
    camera: CameraConfig,
    optics: PanelOptics,
    patterns: dict[str, NDArray[np.uint8]] | None = None,
) -> dict[str, NDArray[np.uint8] | NDArray[np.uint16]]:
    """Photograph every pattern of a manifest in memory: ``{name: photo}``.

    ``patterns`` gives the pattern images by name (default: rendered from the manifest).
    """
    from calibration.patterns import iter_patterns

    panel = profile.panel
    nominal = _nominal_mm(profile, optics)
    homography = camera_homography(camera, panel.width, panel.height, panel.dpi, nominal)
    focal = camera_focal_px(camera, panel.width, panel.height, panel.dpi, nominal)
    response = LensResponse.build(profile, optics, camera_viewpoint(camera))
    source = patterns.items() if patterns is not None else iter_patterns(manifest)
    return {
        name: photograph(
            response.radiance(pattern), homography, camera, seed_key=name, focal_px=focal
        )
        for name, pattern in source
    }


@dataclass(frozen=True)
class Truth:
    """Ground truth of a simulated capture set (``truth.json``)."""

    profile: DisplayProfile
    camera: CameraConfig
    optics: PanelOptics
    homography: NDArray[np.float64]
    seen_phase: tuple[float, float, float]
    files: tuple[str, ...]

    @property
    def plane(self) -> LensPlane:
        """The true lens plane."""
        return LensPlane.from_profile(self.profile)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        lens, plane = self.profile.lens, self.plane
        return {
            "lens": {"pitch": lens.pitch, "slope": lens.slope, "center": lens.center},
            "plane": {"p": plane.p, "q": plane.q, "center": plane.center},
            "seen_phase": list(self.seen_phase),
            "homography": self.homography.tolist(),
            "camera": self.camera.to_dict(),
            "optics": self.optics.to_dict(),
            "files": list(self.files),
            "profile": json.loads(self.profile.to_json()),
        }


def simulate_captures(
    profile: DisplayProfile,
    patterns_dir: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    camera: CameraConfig | None = None,
    optics: PanelOptics | None = None,
) -> Truth:
    """Photograph every pattern of a pattern folder, as shown on the panel ``profile``.

    Parameters
    ----------
    profile
        The **true** profile of the simulated panel (same size as the patterns').
    patterns_dir
        A folder written by :func:`calibration.patterns.write_patterns`.
    out_dir
        Where the captures go, one per pattern with the pattern's stem
        (``.png``, or ``.jpg`` when ``camera.jpeg_quality`` is set), and ``truth.json``.
    camera, optics
        Simulation settings (defaults: a 12 MP camera at the nominal position).

    Returns
    -------
    Truth
        The ground truth, also written to ``<out_dir>/truth.json``.

    Raises
    ------
    InputError
        The pattern folder has no manifest, a pattern is missing, or the panel sizes differ.
    """
    camera = camera or CameraConfig()
    optics = optics or PanelOptics()
    manifest = PatternManifest.read(patterns_dir)
    panel = profile.panel
    assumed = manifest.profile.panel
    if (assumed.width, assumed.height) != (panel.width, panel.height):
        raise InputError(
            f"the patterns are for a {assumed.width}x{assumed.height} panel, the true profile "
            f"is {panel.width}x{panel.height}"
        )
    nominal = _nominal_mm(profile, optics)
    homography = camera_homography(camera, panel.width, panel.height, panel.dpi, nominal)
    focal = camera_focal_px(camera, panel.width, panel.height, panel.dpi, nominal)
    viewpoint = camera_viewpoint(camera)
    response = LensResponse.build(profile, optics, viewpoint)
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    files = []
    for name in manifest.names():
        file = Path(patterns_dir) / f"{name}.png"
        if not file.is_file():
            raise InputError("pattern listed in the manifest is missing", path=str(file))
        radiance = response.radiance(read_image(file))
        photo = photograph(radiance, homography, camera, seed_key=name, focal_px=focal)
        path = folder / f"{name}{camera.extension}"
        write_image(path, photo, quality=camera.jpeg_quality)
        files.append(path.name)
    truth = Truth(
        profile, camera, optics, homography, seen_phase(profile, optics, viewpoint), tuple(files)
    )
    atomic_write_text(folder / TRUTH_NAME, json.dumps(truth.to_dict(), indent=2) + "\n")
    return truth
