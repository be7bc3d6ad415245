"""Where the camera stood: its position from the marker board's homography (pose).

The seen phase depends on the camera's position (:mod:`calibration.viewpoint`): a
sideways move shifts the moiré's centre by ``g·G·ΔR/D`` and a different distance adds
a pitch-like ramp ``g·G·(1/D − 1/D₀)``. Both are indistinguishable from a lens change in
the fringes themselves, so the position must come from elsewhere: the ChArUco board's
homography, with the panel's size in millimetres known from its DPI.

A pinhole camera with focal length ``f`` (camera px) and principal point ``c`` (the
photo's centre) sees the panel plane through (Zhang 2000, "A flexible new technique for
camera calibration", IEEE TPAMI 22(11), §2.2)::

    H_mm = λ·K·[r₁ r₂ t],      K = [[f, 0, c_x], [0, f, c_y], [0, 0, 1]]          (1)

with ``H_mm`` the homography from panel millimetres (origin at the panel's centre,
x right, y down) to camera px, ``r₁, r₂`` the first two columns of the rotation and
``t`` the translation; the camera's centre is ``C = −Rᵀ·t`` (its distance ``−C_z``).

**The focal length.** When ``f`` is not given, the orthonormality of ``r₁, r₂``
(``r₁·r₂ = 0``, ``|r₁| = |r₂|``) gives two equations in ``ω = 1/f²`` for the columns
``h₁, h₂`` of ``K_c⁻¹·H_mm`` (``K_c`` the principal-point shift; Zhang §3.1 with one
unknown)::

    ω·(h₁ₓh₂ₓ + h₁ᵧh₂ᵧ) = −h₁_z·h₂_z,     ω·(|h₁ₓᵧ|² − |h₂ₓᵧ|²) = h₂_z² − h₁_z²       (2)

solved by least squares. They carry information only through the board's perspective
(``h₁_z, h₂_z``): a panel photographed face-on fixes ``f/D`` but not ``f`` or ``D``
(twice as far with twice the focal length is the same photo). So the fitted ``f`` and
its spread (a parametric bootstrap: the board's corners re-projected with the observed
corner scatter and refitted, :func:`estimate_pose`) decide whether the photo tells the
distance at all. When it does not, the camera is placed at the nominal distance and the
samples spread over every distance a camera in :data:`FOCAL_35MM_PRIOR_MM` would have
stood at to take the same photo, so the lens's σ says what is unknown;
:mod:`calibration.solve` refuses when the perspective contradicts the nominal distance.

Public API
----------
- :func:`fit_focal_px` ``(homography_mm, principal) -> f | None``
- :func:`camera_centre_mm` ``(homography_mm, focal_px, principal) -> (3,) mm``
- :func:`panel_mm_homography` ``(homography, width, height, dpi) -> (3, 3)``
- :class:`PoseEstimate`; :func:`estimate_pose` ``(location, image_size, ...) -> PoseEstimate``

References
----------
Z. Zhang, IEEE TPAMI 22(11), 2000 (homography constraints); Hartley & Zisserman,
*Multiple View Geometry* 2nd ed. §8.1 (planar homography and camera centre).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from calibration.exif_focal import FRAME_35MM_DIAGONAL_MM
from calibration.markers import BoardSpec, PanelLocation
from calibration.viewpoint import MM_PER_INCH, Viewpoint

__all__ = [
    "FOCAL_35MM_PRIOR_MM",
    "PoseEstimate",
    "camera_centre_mm",
    "estimate_pose",
    "fit_focal_px",
    "panel_mm_homography",
]

#: The 35 mm-equivalent focal lengths a photo without one may have been taken with, mm:
#: a phone's ultra-wide (13 mm: Apple, iPhone 15 technical specifications) through its
#: main camera (23–26 mm: Apple's 24 and 26 mm, Samsung Galaxy S23's 23 mm, Google Pixel
#: 8's 25 mm, per the makers' specifications) and webcams (Logitech C920: 78° diagonal
#: field of view, 26.7 mm; C270: 55°, 41.6 mm; ``43.27 / (2·tan(fov/2))``) to a 5×
#: telephoto (120 mm: iPhone 15 Pro Max). A face-on photo fixes ``f/D`` only, so the
#: camera's distance is uncertain by the same factor of 9; its inverse is sampled
#: log-uniformly over this range (:func:`estimate_pose`).
FOCAL_35MM_PRIOR_MM = (13.0, 120.0)


def panel_mm_homography(
    homography: NDArray[np.float64], width: int, height: int, dpi: float
) -> NDArray[np.float64]:
    """``H_mm`` of equation (1): panel millimetres (origin at the centre) → camera px."""
    mm = MM_PER_INCH / dpi
    to_px = np.array(
        [[1 / mm, 0, (width - 1) / 2], [0, 1 / mm, (height - 1) / 2], [0, 0, 1]], dtype=np.float64
    )
    return np.asarray(homography, dtype=np.float64) @ to_px


def _centred(homography_mm: NDArray[np.float64], principal: tuple[float, float]):
    shift = np.array([[1, 0, -principal[0]], [0, 1, -principal[1]], [0, 0, 1]], dtype=np.float64)
    h = shift @ homography_mm
    return h / np.linalg.norm(h[:, :2])


def fit_focal_px(
    homography_mm: NDArray[np.float64], principal: tuple[float, float]
) -> float | None:
    """The focal length (camera px) that makes the board's axes orthonormal, equation (2).

    Returns None when the equations admit no positive ``ω`` (a face-on board, where
    the perspective terms vanish, or noise larger than them).
    """
    h = _centred(homography_mm, principal)
    h1, h2 = h[:, 0], h[:, 1]
    a = np.array([h1[0] * h2[0] + h1[1] * h2[1], h1[0] ** 2 + h1[1] ** 2 - h2[0] ** 2 - h2[1] ** 2])
    b = np.array([-h1[2] * h2[2], h2[2] ** 2 - h1[2] ** 2])
    denominator = float(a @ a)
    if denominator <= 0:
        return None
    omega = float(a @ b) / denominator
    if not omega > 0:
        return None
    return 1.0 / math.sqrt(omega)


def camera_centre_mm(
    homography_mm: NDArray[np.float64], focal_px: float, principal: tuple[float, float]
) -> NDArray[np.float64]:
    """The camera's centre ``C = −Rᵀ·t`` (mm; x right, y down, negative z in front)."""
    k_inv = np.array(
        [[1 / focal_px, 0, -principal[0] / focal_px], [0, 1 / focal_px, -principal[1] / focal_px],
         [0, 0, 1]], dtype=np.float64,
    )  # fmt: skip
    m = k_inv @ homography_mm
    scale = 2.0 / (np.linalg.norm(m[:, 0]) + np.linalg.norm(m[:, 1]))
    m = m * scale
    if m[2, 2] < 0:  # the panel is in front of the camera (t_z > 0)
        m = -m
    r = np.column_stack([m[:, 0], m[:, 1], np.cross(m[:, 0], m[:, 1])])
    u, _, vt = np.linalg.svd(r)  # nearest rotation
    rotation = u @ vt
    return -rotation.T @ m[:, 2]


@dataclass(frozen=True, slots=True)
class PoseEstimate:
    """The camera's position from the markers, with its spread.

    Attributes
    ----------
    viewpoint
        The estimated position (offset mm, distance mm; never None here).
    focal_px
        The focal length used, camera px.
    focal_source
        ``"given"``, ``"fitted"`` (from the board's perspective, equation (2)) or
        ``"nominal distance"`` (the focal length that puts the camera at the nominal
        distance: the photo cannot tell the distance).
    samples
        ``(n, 3)`` bootstrap samples of ``(offset x, offset y, distance)``, mm, under the
        same focal-length rule (their spread is the position's uncertainty).
    fitted_focal_px
        The focal length equation (2) gives (None where it has no solution).
    fitted_focal_sigma_px
        Its bootstrap spread (inf where most samples have no solution).
    """

    viewpoint: Viewpoint
    focal_px: float
    focal_source: str
    samples: NDArray[np.float64]
    fitted_focal_px: float | None
    fitted_focal_sigma_px: float

    @property
    def sigma_mm(self) -> tuple[float, float, float]:
        """1σ of ``(offset x, offset y, distance)``, mm."""
        sd = np.std(self.samples, axis=0, ddof=1)
        return float(sd[0]), float(sd[1]), float(sd[2])


def _focal_at_distance(
    homography_mm: NDArray[np.float64], principal: tuple[float, float], distance_mm: float,
    start_px: float,
) -> float:  # fmt: skip
    """The focal length at which the camera's centre is ``distance_mm`` from the panel.

    The distance grows almost in proportion to ``f`` (exactly for a face-on board), so a
    fixed-point iteration converges in a few steps.
    """
    focal = start_px
    for _ in range(20):
        distance = -float(camera_centre_mm(homography_mm, focal, principal)[2])
        if distance <= 0:
            break
        new = focal * distance_mm / distance
        if abs(new - focal) < 1e-9 * focal:
            return new
        focal = new
    return focal


def _viewpoint(centre: NDArray[np.float64]) -> tuple[float, float, float]:
    return float(centre[0]), float(centre[1]), float(-centre[2])


def estimate_pose(
    location: PanelLocation,
    image_size: tuple[int, int],
    board: BoardSpec,
    width: int,
    height: int,
    dpi: float,
    nominal_mm: float,
    *,
    focal_px: float | None = None,
    focal_sigma_px: float = 0.0,
    lens_focal_mm: float | None = None,
    samples: int = 64,
    max_focal_sigma: float = 0.003,
    focal_35mm_prior_mm: tuple[float, float] | None = FOCAL_35MM_PRIOR_MM,
    seed: int = 0,
) -> PoseEstimate:
    """The camera's centre from the board's homography (module docstring).

    Parameters
    ----------
    location
        The panel found in the photo (its homography is the ideal pinhole one; a modelled
        lens distortion has already been separated out).
    image_size
        ``(w, h)`` of the photo, px; the principal point is taken at its centre.
    board
        The ChArUco board (its corners are re-projected for the bootstrap).
    width, height, dpi
        The panel (px, px, px/inch): its size in mm.
    nominal_mm
        The nominal viewing distance, mm.
    focal_px
        The camera's focal length, camera px, when known (EXIF, a camera calibration);
        None fits it from the perspective, equation (2).
    focal_sigma_px
        1σ of a given ``focal_px`` (added to the bootstrap).
    lens_focal_mm
        The lens's real focal length, mm, when ``focal_px`` is its value focused at
        infinity (EXIF): the pinhole focal length at the panel is then
        ``focal_px·(1 + lens_focal_mm/d₀)``, ``d₀`` the distance ``focal_px`` gives
        (:mod:`calibration.exif_focal`); None takes ``focal_px`` as the pinhole's.
    samples
        Bootstrap samples.
    max_focal_sigma
        Largest relative spread of a fitted focal length worth using: beyond it the
        distance is taken as nominal (``focal_source = "nominal distance"``).
    focal_35mm_prior_mm
        The 35 mm-equivalent focal lengths (mm) a camera of unknown focal length may
        have: a distance taken as nominal is sampled over the distances they imply
        (:data:`FOCAL_35MM_PRIOR_MM`); None takes it as exactly nominal (to check a told
        distance).
    seed
        Bootstrap seed (the estimate is deterministic).

    Returns
    -------
    PoseEstimate
    """
    principal = ((image_size[0] - 1) / 2.0, (image_size[1] - 1) / 2.0)
    h_mm = panel_mm_homography(location.homography, width, height, dpi)
    corners = board.corner_positions()
    ideal = cv2.perspectiveTransform(corners[None], location.homography)[0]
    # The observed scatter of the found corners stands for every corner's error (the
    # same board, fewer corners: inflate so the bootstrap's precision matches).
    sigma = location.reprojection_rms * math.sqrt(len(corners) / max(location.corners_found, 1))
    rng = np.random.default_rng(seed)
    resampled: list[NDArray[np.float64]] = []
    for _ in range(samples):
        noisy = ideal + rng.normal(0.0, sigma, ideal.shape)
        h, _ = cv2.findHomography(corners, noisy, 0)
        resampled.append(panel_mm_homography(h / h[2, 2], width, height, dpi))
    fitted = fit_focal_px(h_mm, principal)
    fitted_samples = [fit_focal_px(h, principal) for h in resampled]
    good = [f for f in fitted_samples if f is not None]
    if fitted is None or len(good) < 0.9 * samples:
        fitted_sigma = math.inf
    else:
        fitted_sigma = float(np.std(good, ddof=1))
    if focal_px is not None:
        source, focal = "given", float(focal_px)
        if lens_focal_mm is not None:  # focused at the panel: the image lies further back
            focus = 1.0 + lens_focal_mm / -float(camera_centre_mm(h_mm, focal, principal)[2])
            focal, focal_sigma_px = focal * focus, focal_sigma_px * focus
        focals = focal + rng.normal(0.0, focal_sigma_px, samples)
        positions = [
            _viewpoint(camera_centre_mm(h, f, principal))
            for h, f in zip(resampled, focals, strict=True)
        ]
    elif fitted is not None and fitted_sigma <= max_focal_sigma * fitted:
        source, focal = "fitted", fitted
        positions = [
            _viewpoint(camera_centre_mm(h, f if f is not None else fitted, principal))
            for h, f in zip(resampled, fitted_samples, strict=True)
        ]
    else:
        source = "nominal distance"
        start = fitted if fitted is not None else location.scale * nominal_mm * dpi / MM_PER_INCH
        focal = _focal_at_distance(h_mm, principal, nominal_mm, start)
        # The photo cannot tell the distance: it is taken as nominal, and the samples
        # spread it over every distance a camera in the focal-length prior would have
        # stood at to take this photo (the distance goes with f: D = D₀·f₃₅/f₃₅(D₀)),
        # log-uniformly and stratified. The directions to the camera (offset / distance)
        # are what the pose measures, so the offsets scale with each sampled distance.
        if focal_35mm_prior_mm is None:
            factors = np.ones(samples)
        else:
            nominal_35 = focal * FRAME_35MM_DIAGONAL_MM / math.hypot(*image_size)
            low, high = (math.log(v) for v in focal_35mm_prior_mm)
            prior = np.exp(low + (high - low) * (np.arange(samples) + 0.5) / samples)
            factors = rng.permutation(prior) / nominal_35
        positions = []
        for h, factor in zip(resampled, factors, strict=True):
            x, y, d = _viewpoint(
                camera_centre_mm(h, _focal_at_distance(h, principal, nominal_mm, focal), principal)
            )
            positions.append((x * factor, y * factor, d * factor))
    x, y, d = _viewpoint(camera_centre_mm(h_mm, focal, principal))
    return PoseEstimate(
        Viewpoint((x, y), d), focal, source, np.array(positions), fitted, fitted_sigma
    )
