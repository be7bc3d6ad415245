"""Solve a panel's lens (pitch, slope, center) from photos of the calibration patterns.

Steps (:func:`solve_lens`):

1. **Match** captures to patterns by name; check they exist and have one size.
2. **Locate** the panel: the ChArUco board in ``markers`` gives the homography panel →
   camera (:mod:`calibration.markers`), and the camera lens's radial distortion when
   the corners demand it; every later step maps panel points to the photo through both
   (:meth:`~calibration.markers.PanelLocation.panel_to_camera`).
3. **Check exposure**: saturated pixels in any frame, or a white frame no brighter than
   black, stop the solve with a hint.
4. **Demodulate** every fringe set (:mod:`calibration.moire`, equation (1) there) in
   linear light (the camera's curve undone), resample onto panel pixels, low-pass.
5. **Per set**: FFT peak (rejecting an ambiguous one), Gauss–Newton phase plane, and the
   lens it implies by inverting the moiré relation (:mod:`calibration.patterns` eq. (2))::

       Φ/2π = z_s(x, y) + z_A(x, y) − z_T(x, y)                                   (1)
       ⇒ P = P_a − W·(f_x − s_x),  Q = Q_a + H·(f_y − s_y),
         c = φ₀ − s₀ + c_a − (P_a − P)(½ + o_x)/W − (Q_a − Q)(1 − (½ + o_y)/H)

   with ``z_s = s₀ + s_x·x + s_y·y`` the seen phase (:mod:`calibration.viewpoint`; 0.5
   everywhere when the camera is at the nominal central position, the default: the
   centre is solved so that this position sees phase 0.5) and ``(o_x, o_y)`` the mean
   subpixel offset. Sets must agree (else "inconsistent captures"). A viewpoint whose
   seen phase comes within :func:`~calibration.viewpoint.edge_margin` of a lenticule
   edge anywhere on the panel is refused first (equation (1) does not hold there).
6. **Joint fit** of equation (1) over all usable sets by weighted Gauss–Newton on the
   wrapped residual: first the **global** lens ``(P, Q, c)``; then a **quadratic**
   lens-sheet deformation ``Δz = d20·X² + d11·X·Y + d02·Y²`` (``X, Y = ±1`` at the
   edges). The richer model is chosen only when the residuals demand it: an F-test on
   the effective number of independent points (p < 10⁻³) *and* a deformation that
   moves the phase by more than ``deformation_threshold`` lens periods somewhere on the
   panel (so it matters for the image).
7. **Report** each parameter's 1σ: the fit's covariance scaled by the residual variance,
   inflated for the low-pass's spatial correlation (``4π·σ_x·σ_y / step²`` points per
   independent sample) and combined with the registration term (homography scale
   error times each set's fringe frequency, calibration-notes.md §2.2), then
   propagated to pitch, slope and angle by finite differences.

Public API
----------
- :class:`SolveSettings`
- :func:`solve_lens` ``(manifest, captures, *, camera_curve, viewpoint, ...) -> CalibrationResult``
- :func:`read_captures` ``(folder, names) -> {name: image}``
- :func:`solve_lens_from_folders` ``(patterns_dir, captures_dir, **kw) -> CalibrationResult``

References
----------
calibration-notes.md §2.2–2.6; style anchor 11 (estimate/residuals; CalibrationError).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy import stats

from calibration.markers import PanelLocation, locate_panel
from calibration.moire import (
    demodulate,
    fft_peak,
    fit_fringe_plane,
    lowpass,
    panel_grid,
    rectify,
    wrap,
)
from calibration.patterns import FringeSet, PatternManifest
from calibration.phase import LensPlane, mean_subpixel_offset
from calibration.pose import PoseEstimate, estimate_pose
from calibration.result import CalibrationResult, LensEstimate, ModelFit, SetReport
from calibration.transfer import check_curve, decode
from calibration.viewpoint import (
    Viewpoint,
    edge_distance,
    edge_margin,
    nominal_distance_mm,
    offset_limit_mm,
    seen_phase_coefficients,
)
from conversion.imageio import READ_EXTENSIONS, read_image
from lfd.errors import CalibrationError

__all__ = ["SolveSettings", "read_captures", "solve_lens", "solve_lens_from_folders"]


@dataclass(frozen=True, slots=True)
class SolveSettings:
    """Thresholds of the solver (defaults suit a phone or DSLR photo of a Looking Glass).

    Attributes
    ----------
    min_contrast
        Least median fringe modulation a set needs to be used.
    max_peak_ratio
        Second spectral peak over the first above which a fringe is ambiguous.
    max_saturated
        Largest share of the panel's pixels at the top code in any frame.
    max_rms
        Largest RMS phase residual (lens periods) of the chosen model.
    deformation_threshold
        Least phase change (lens periods) a deformation must make to be worth modelling.
    f_test_p
        Significance level of the F-test for the richer model.
    consistency_sigma
        Sets disagreeing by more than this many σ (and by more than the accuracy
        targets) are inconsistent.
    """

    min_contrast: float = 0.05
    max_peak_ratio: float = 0.5
    max_saturated: float = 0.002
    max_rms: float = 0.1
    deformation_threshold: float = 0.005
    f_test_p: float = 1e-3
    consistency_sigma: float = 6.0


#: Accuracy targets that set how large a disagreement between sets matters
#: (issue 5: pitch 1e-5 relative, angle 0.001°, centre 0.5 % of a period).
TARGET_PITCH_RELATIVE = 1e-5
TARGET_CENTER = 0.005

#: Grid points per fringe set in the fits (more add time, not accuracy).
MAX_FIT_POINTS = 120_000


def read_captures(
    folder: str | os.PathLike[str], names: tuple[str, ...]
) -> dict[str, NDArray[Any]]:
    """Read the capture of every pattern name from a folder, matched by file stem.

    Raises
    ------
    CalibrationError
        A pattern has no capture, or two files share its stem.
    """
    folder = Path(folder)
    found: dict[str, list[Path]] = {}
    if folder.is_dir():
        for path in folder.iterdir():
            if path.suffix.lower() in READ_EXTENSIONS and path.is_file():
                found.setdefault(path.stem, []).append(path)
    missing = [name for name in names if name not in found]
    if missing:
        raise CalibrationError(
            f"missing captures in {folder}: {', '.join(missing)}",
            hint="take one photo per pattern and name it after the pattern "
            "(coarse-0.jpg for coarse-0.png)",
        )
    doubled = [name for name in names if len(found[name]) > 1]
    if doubled:
        raise CalibrationError(
            f"more than one capture for {', '.join(doubled)} in {folder}",
            hint="keep one photo per pattern",
        )
    return {name: read_image(found[name][0]) for name in names}


def _linear(image: NDArray[Any], curve: str) -> NDArray[np.float32]:
    """Grey linear light ``(h, w)`` float32: the camera curve undone (a table), channels averaged."""
    top = 255 if image.dtype == np.uint8 else 65535
    table = decode(np.arange(top + 1, dtype=np.float64) / top, curve).astype(np.float32)
    linear = table[image]
    return linear.mean(axis=2) if linear.ndim == 3 else linear


def _check_captures(
    manifest: PatternManifest, captures: Mapping[str, NDArray[Any]]
) -> tuple[int, int]:
    missing = [name for name in manifest.names() if name not in captures]
    if missing:
        raise CalibrationError(
            f"missing captures: {', '.join(missing)}",
            hint="take one photo per pattern, named after it",
        )
    shapes = {name: captures[name].shape[:2] for name in manifest.names()}
    if len(set(shapes.values())) > 1:
        listing = ", ".join(f"{n} {s[1]}x{s[0]}" for n, s in shapes.items())
        raise CalibrationError(
            f"inconsistent captures: the photos differ in size ({listing})",
            hint="take every photo with the same camera, zoom and resolution, without moving it",
        )
    h, w = shapes["black"]
    return h, w


def _saturation(
    manifest: PatternManifest,
    captures: Mapping[str, NDArray[Any]],
    location: PanelLocation,
    xs: NDArray[np.float64],
    ys: NDArray[np.float64],
    settings: SolveSettings,
) -> None:
    sub_x, sub_y = xs[::3], ys[::3]
    for name in ["white", *(n for s in manifest.sets for n in s.frame_names())]:
        image = captures[name]
        top = 255 if image.dtype == np.uint8 else 65535
        peak = image.max(axis=2) if image.ndim == 3 else image
        (sampled,), valid = rectify(
            [peak.astype(np.float32)], location.panel_to_camera, sub_x, sub_y,
            interpolation=cv2.INTER_NEAREST,
        )  # fmt: skip
        share = float(np.mean(sampled[valid] >= top - 0.5)) if valid.any() else 0.0
        if share > settings.max_saturated:
            raise CalibrationError(
                f"{name} is saturated: {100 * share:.1f}% of the panel's pixels are at the "
                "top code",
                hint="lower the exposure (shorter shutter or lower ISO) until the white "
                "frame's brightest pixels stay below the maximum",
            )


@dataclass(frozen=True, slots=True)
class _Registration:
    """How well the homography registers the panel (panel pixels; 1σ).

    The corners' scatter about the fitted homography (the reprojection RMS, which
    includes the lens's quantisation of the board's edges) sets the per-corner error
    ``e``; ``n`` corners over a board of extent ``L`` then fix a translation to
    ``2e/√n`` and a scale to ``2·√12·e/(L·√n)`` (a line fit's slope; 2× for safety).
    A common shift the corners cannot reveal (where in the pixel the lens samples)
    adds a floor of 0.1 lens period to the translation.
    """

    translation: float
    scale: float

    @classmethod
    def of(cls, location: PanelLocation, board_extent: float, period: float) -> _Registration:
        per_corner = location.reprojection_rms / location.scale
        root_n = math.sqrt(location.corners_found)
        translation = math.hypot(2 * per_corner / root_n, 0.1 * period)
        return cls(translation, 2 * math.sqrt(12) * per_corner / (board_extent * root_n))


@dataclass
class _SetData:
    fringe_set: FringeSet
    field: NDArray[np.complex128]
    weight: NDArray[np.float64]
    x: NDArray[np.float64]
    y: NDArray[np.float64]
    report: SetReport


def _seen(
    plane: LensPlane,
    manifest: PatternManifest,
    viewpoint: Viewpoint,
    nominal_mm: float | None,
) -> tuple[float, float, float]:
    profile = manifest.profile
    if viewpoint.is_nominal:
        return 0.5, 0.0, 0.0
    return seen_phase_coefficients(
        plane,
        profile.panel.width,
        profile.panel.height,
        profile.panel.dpi,
        profile.viewing.view_cone,
        viewpoint,
        nominal_mm=nominal_mm,
    )


def _check_viewpoint(
    plane: LensPlane, manifest: PatternManifest, viewpoint: Viewpoint, nominal_mm: float | None
) -> None:
    """Refuse a viewpoint whose seen phase comes near a lenticule edge somewhere on the panel.

    There each lenticule shows subpixels from both of its ends and equation (1) misplaces
    the centre by up to ~|f|·(a lens period), far beyond its statistical σ
    (:mod:`calibration.viewpoint`, "Where equation (1) holds").
    """
    if viewpoint.is_nominal:
        return
    panel = manifest.profile.panel
    width, height = panel.width, panel.height
    distance = edge_distance(_seen(plane, manifest, viewpoint, nominal_mm), width, height)
    margin = edge_margin(plane, width)
    if distance >= margin:
        return
    limit = offset_limit_mm(
        plane, width, height, panel.dpi, manifest.profile.viewing.view_cone, viewpoint,
        nominal_mm=nominal_mm,
    )  # fmt: skip
    where = (
        f"stand on the panel's normal through its centre, or within {limit:.0f} mm of it "
        "at this distance"
        if limit > 0
        else "stand on the panel's normal through its centre at the nominal distance"
    )
    raise CalibrationError(
        f"the camera's viewpoint (offset {viewpoint.offset_mm[0]:g}, "
        f"{viewpoint.offset_mm[1]:g} mm, distance "
        f"{'nominal' if viewpoint.distance_mm is None else f'{viewpoint.distance_mm:g} mm'}) "
        f"sees the lens {distance:.3f} periods from a lenticule edge (the view cone's edge), "
        f"closer than the {margin:.3f} where the centre can be solved",
        hint=f"{where} (the default position), and pass that position to the solver",
    )


#: The camera positions the markers' pose is trusted for (issue 12 §4): distances within
#: ±25 % of the nominal one, sideways offsets up to a third of the panel's width.
POSE_DISTANCE_RANGE = (0.75, 1.25)
POSE_OFFSET_WIDTHS = 1.0 / 3.0


def _viewpoint_from_markers(
    manifest: PatternManifest,
    location: PanelLocation,
    image_size: tuple[int, int],
    nominal_mm: float | None,
    focal_px: float | None,
    focal_sigma_px: float = 0.0,
    lens_mm: float | None = None,
) -> tuple[Viewpoint, str, PoseEstimate]:
    """Where the camera stood, from the markers' pose (:mod:`calibration.pose`).

    The nominal position is kept when the pose cannot tell the camera from it (offset
    within 2σ, distance within 2σ or not measurable); the pose's spread enters the
    lens's uncertainty either way (:func:`_position_covariance`).

    Raises
    ------
    CalibrationError
        The perspective contradicts the nominal distance that a photo without a focal
        length must assume; or the camera stood outside the range the pose is trusted
        for (:data:`POSE_DISTANCE_RANGE`, :data:`POSE_OFFSET_WIDTHS`).
    """
    panel = manifest.profile.panel
    nominal = nominal_mm or nominal_distance_mm(panel.width, panel.height, panel.dpi)
    pose = estimate_pose(
        location, image_size, manifest.board, panel.width, panel.height, panel.dpi, nominal,
        focal_px=focal_px, focal_sigma_px=focal_sigma_px, lens_focal_mm=lens_mm,
    )  # fmt: skip
    sx, sy, sd = pose.sigma_mm
    if pose.focal_source == "nominal distance":
        # The samples spread over the distances a plausible camera allows, and the offsets
        # with them; the markers measure the direction to the camera, whose spread at the
        # nominal distance decides whether it is off the normal.
        directions = pose.samples[:, :2] / pose.samples[:, 2:3]
        sx, sy = (float(v) * nominal for v in np.std(directions, axis=0, ddof=1))
    ox, oy = pose.viewpoint.offset_mm
    distance = float(pose.viewpoint.distance_mm or nominal)
    fitted, fitted_sigma = pose.fitted_focal_px, pose.fitted_focal_sigma_px
    if (
        pose.focal_source == "nominal distance"
        and fitted is not None
        and math.isfinite(fitted_sigma)
    ):
        implied = nominal * fitted / pose.focal_px
        implied_sigma = nominal * fitted_sigma / pose.focal_px
        if abs(implied - nominal) > 3 * implied_sigma:
            raise CalibrationError(
                f"the markers' perspective puts the camera about {implied:.0f} ± "
                f"{implied_sigma:.0f} mm from the panel, not at the nominal {nominal:.0f} mm, "
                "and a distance from the perspective alone is too uncertain for the pitch",
                hint="give the camera's focal length in pixels (--camera-focal-px: a camera "
                "calibration's, or the 35 mm-equivalent focal length × the photo's diagonal "
                "in px / 43.27) or stand at the nominal distance",
            )
    width_mm = panel.width / panel.dpi * 25.4
    low, high = POSE_DISTANCE_RANGE
    outside = []
    # Beyond the range by more than 2σ of the estimate (the edges themselves are in it).
    if not low * nominal - 2 * sd <= distance <= high * nominal + 2 * sd:
        outside.append(f"{distance:.0f} mm away (nominal {nominal:.0f} mm)")
    if math.hypot(ox, oy) > POSE_OFFSET_WIDTHS * width_mm + 2 * math.hypot(sx, sy):
        outside.append(f"{math.hypot(ox, oy):.0f} mm off the panel's normal")
    if outside:
        raise CalibrationError(
            f"the camera stood {' and '.join(outside)}: outside the range its position "
            f"from the markers is trusted for ({low:.2f}–{high:.2f} × the nominal distance, "
            f"up to {POSE_OFFSET_WIDTHS * width_mm:.0f} mm, a third of the panel's width, "
            "sideways)",
            hint="photograph the panel from near its nominal viewing position, on the normal "
            "through its centre",
        )
    source = {
        "given": "pose (focal length given)",
        "fitted": "pose (focal length fitted)",
        "nominal distance": "pose (distance assumed nominal)",
    }[pose.focal_source]
    near_axis = abs(ox) <= 2 * sx and abs(oy) <= 2 * sy
    near_distance = pose.focal_source == "nominal distance" or abs(distance - nominal) <= 2 * sd
    if near_axis and near_distance:
        return Viewpoint(), f"{source}, nominal", pose
    keep_distance = pose.focal_source != "nominal distance"
    return Viewpoint((ox, oy), distance if keep_distance else None), source, pose


def _check_told_viewpoint(
    manifest: PatternManifest,
    location: PanelLocation,
    image_size: tuple[int, int],
    viewpoint: Viewpoint,
    nominal_mm: float | None,
    focal_px: float | None,
    focal_sigma_px: float = 0.0,
    lens_mm: float | None = None,
) -> None:
    """Refuse a told camera position that the markers' pose clearly contradicts (4σ).

    The told position is trusted (no spread added): this only catches a wrong one, such
    as "nominal" for a photo taken 60 mm to the side.
    """
    panel = manifest.profile.panel
    nominal = nominal_mm or nominal_distance_mm(panel.width, panel.height, panel.dpi)
    told_distance = viewpoint.distance_mm or nominal
    pose = estimate_pose(
        location, image_size, manifest.board, panel.width, panel.height, panel.dpi,
        told_distance, focal_px=focal_px, focal_sigma_px=focal_sigma_px,
        lens_focal_mm=lens_mm, focal_35mm_prior_mm=None,
    )  # fmt: skip
    sx, sy, sd = pose.sigma_mm
    # The offsets the pose measures are directions: scale them to the told distance.
    distance = float(pose.viewpoint.distance_mm or told_distance)
    ox, oy = (v * told_distance / distance for v in pose.viewpoint.offset_mm)
    tx, ty = viewpoint.offset_mm
    off = math.hypot((ox - tx) / max(sx, 1e-9), (oy - ty) / max(sy, 1e-9))
    far = pose.focal_source != "nominal distance" and abs(distance - told_distance) > 4 * sd
    if off > 4 or far:
        if pose.focal_source == "nominal distance":
            where = (
                f"offset {ox:.0f} ± {sx:.0f}, {oy:.0f} ± {sy:.0f} mm if it stood at the told "
                f"{told_distance:.0f} mm (the distance itself needs the focal length)"
            )
        else:
            where = (
                f"offset {ox:.0f} ± {sx:.0f}, {oy:.0f} ± {sy:.0f} mm, distance "
                f"{distance:.0f} ± {sd:.0f} mm"
            )
        raise CalibrationError(
            f"the markers put the camera at {where}, not at the told offset {tx:g}, {ty:g} "
            f"mm, distance {told_distance:.0f} mm",
            hint="pass where the camera really stood (--camera-offset X Y, --camera-distance "
            "MM), or photograph from the nominal position: on the normal through the "
            "panel's centre",
        )


def _position_covariance(
    pose: PoseEstimate,
    plane: LensPlane,
    manifest: PatternManifest,
    nominal_mm: float | None,
    used: Viewpoint,
) -> NDArray[np.float64]:
    """Covariance of ``(P, Q, c)`` from the spread of the camera's position, ``(3, 3)``.

    Each bootstrap position moves the seen phase ``(s0, sx, sy)``; equation (1) of the
    module docstring maps that onto the lens::

        ΔP = W·Δs_x,   ΔQ = −H·Δs_y,   Δc = −Δs₀ + ΔP·(½ + o_x)/W + ΔQ·(1 − (½ + o_y)/H)

    A measured position's samples spread about their mean. A distance the photo cannot
    show (``pose.focal_source == "nominal distance"``) was solved for at ``used``, and
    its samples (the distances a plausible camera implies) are not centred on it: their
    mean square about ``used`` is the honest spread.
    """
    profile = manifest.profile
    panel = profile.panel
    width, height = panel.width, panel.height
    o_x, o_y = mean_subpixel_offset(manifest.params)
    cone = profile.viewing.view_cone

    def seen(moved: Viewpoint) -> tuple[float, float, float]:
        return seen_phase_coefficients(
            plane, width, height, panel.dpi, cone, moved, nominal_mm=nominal_mm
        )

    coefficients = np.array(
        [seen(Viewpoint((float(x), float(y)), float(d))) for x, y, d in pose.samples]
    )
    if pose.focal_source == "nominal distance":
        delta = coefficients - np.array(seen(used))
    else:
        delta = coefficients - coefficients.mean(axis=0)
    dp = width * delta[:, 1]
    dq = -height * delta[:, 2]
    dc = -delta[:, 0] + dp * (0.5 + o_x) / width + dq * (1 - (0.5 + o_y) / height)
    stacked = np.stack([dp, dq, dc])
    return stacked @ stacked.T / max(len(dp) - 1, 1)


def _plane_from_fringe(
    fx: float,
    fy: float,
    phase0: float,
    assumed: LensPlane,
    seen: tuple[float, float, float],
    width: int,
    height: int,
    offset: tuple[float, float],
) -> LensPlane:
    """Equation (1) of the module docstring, solved for ``(P, Q, c)``."""
    s0, sx, sy = seen
    p = assumed.p - width * (fx - sx)
    q = assumed.q + height * (fy - sy)
    c = (
        phase0
        - s0
        + assumed.center
        - (assumed.p - p) * (0.5 + offset[0]) / width
        - (assumed.q - q) * (1 - (0.5 + offset[1]) / height)
    )
    return LensPlane(p, q, assumed.center + float(wrap(c - assumed.center)))


def _fringe_sets(
    manifest: PatternManifest,
    linear: Mapping[str, NDArray[np.float32]],
    location: PanelLocation,
    viewpoint: Viewpoint,
    nominal_mm: float | None,
    settings: SolveSettings,
) -> tuple[list[_SetData], float, _Registration]:
    """Steps 4–5 of the module docstring for every set; also the inflation and registration."""
    params = manifest.params
    width, height = params.width, params.height
    assumed = LensPlane.from_params(params)
    period = assumed.period_x(width)
    # Rectification step: about one camera pixel (never above 3 panel px), and the
    # low-pass σ across (x) and along (y) the lenticules.
    step = float(min(max(round(1.0 / location.scale), 1), 3))
    margin = 0.02 * min(width, height) + 2 * period
    xs, ys = panel_grid(width, height, step, margin)
    # Fit grid: every `decimate` rectified samples, at most ~MAX_FIT_POINTS per set
    # (plenty: the fastest fringe, the coarse set's, has a period of tens of pixels).
    spacing = max(0.5 * period, math.sqrt(width * height / MAX_FIT_POINTS), step)
    decimate = max(1, round(spacing / step))
    sigma_x, sigma_y = 0.8 * period, max(0.25 * period, step, 0.5 * step * decimate)
    to_camera = location.panel_to_camera
    (black, white), valid = rectify([linear["black"], linear["white"]], to_camera, xs, ys)
    amplitude = white - black
    median_amplitude = float(np.median(amplitude[valid])) if valid.any() else 0.0
    if median_amplitude < 0.005:
        raise CalibrationError(
            "inconsistent captures: the white frame is not brighter than the black one "
            f"(median difference {median_amplitude:.4f} of full scale)",
            hint="check the captures' names and that the panel showed each pattern",
        )
    if median_amplitude < 0.03:
        raise CalibrationError(
            f"the captures are too dark (white − black is {100 * median_amplitude:.1f}% of "
            "full scale)",
            hint="raise the exposure until white is well above black, without saturating",
        )
    (amplitude_lp,) = lowpass([amplitude], valid, sigma_x / step, sigma_y / step)
    gx, gy = np.meshgrid(xs, ys)
    offset = mean_subpixel_offset(params)
    board = manifest.board
    extent = min(board.squares) * board.square_px
    registration = _Registration.of(location, extent, period)
    out: list[_SetData] = []
    for fringe_set in manifest.sets:
        frames = [linear[name] for name in fringe_set.frame_names()]
        re, im = demodulate(frames, fringe_set.shifts)
        (re_g, im_g), _ = rectify([re, im], to_camera, xs, ys)
        re_f, im_f = lowpass([re_g, im_g], valid, sigma_x / step, sigma_y / step)
        field = (re_f + 1j * im_f)[::decimate, ::decimate]
        amp = amplitude_lp[::decimate, ::decimate] * (fringe_set.steps / 4.0)
        ok = valid[::decimate, ::decimate] & (amp > 0.1 * median_amplitude)
        modulation = np.abs(field) / np.maximum(amp, 1e-6)
        contrast = float(np.median(modulation[ok])) if ok.any() else 0.0
        fx, fy, ratio = fft_peak((field / np.maximum(amp, 1e-6)).astype(np.complex64), ok,
                                 step * decimate)  # fmt: skip
        x, y = gx[::decimate, ::decimate][ok], gy[::decimate, ::decimate][ok]
        f = field[ok].astype(np.complex128)
        weight = np.abs(f) ** 2
        note = ""
        # The low-pass's gain at the fringe frequency: below ½ the fringe is too fine.
        gain = math.exp(-2 * math.pi**2 * ((sigma_x * fx) ** 2 + (sigma_y * fy) ** 2))
        plane: LensPlane | None = None
        rms = math.nan
        if contrast < settings.min_contrast:
            note = f"fringe contrast {contrast:.3f} below {settings.min_contrast}"
        elif gain < 0.5:
            note = (
                f"fringes too fine to measure (period {1 / math.hypot(fx, fy):.1f} px); "
                "iterate with patterns from a closer profile"
            )
        else:
            if ratio > settings.max_peak_ratio:
                raise CalibrationError(
                    f"ambiguous fringe peak in set {fringe_set.name} (second peak "
                    f"{ratio:.2f} of the first)",
                    hint=f"the frames {', '.join(fringe_set.frame_names())} look alike or "
                    "are out of order: show each pattern until the panel has settled "
                    "before its photo, and keep the names matching",
                )
            fit = fit_fringe_plane(f, weight, x, y, (fx, fy))
            rms = fit.rms
            seen = _seen(fringe_set.assumed, manifest, viewpoint, nominal_mm)
            plane = _plane_from_fringe(
                fit.fx, fit.fy, fit.phase0, fringe_set.assumed, seen, width, height, offset
            )
        if plane is not None:
            # Weight the set by its own phase variance: its plane-fit residual, plus the
            # registration floor |f|·σ_t (a fast fringe turns a small homography error
            # into a phase error, calibration-notes.md §2.2).
            variance = rms**2 + (math.hypot(fx, fy) * registration.translation) ** 2
            weight = weight / weight.mean() / max(variance, 1e-12)
        report = SetReport(
            fringe_set.name, (fx, fy), contrast, rms, ratio, int(ok.sum()), plane,
            plane is not None, note,
        )  # fmt: skip
        out.append(_SetData(fringe_set, f, weight, x, y, report))
    inflation = max(1.0, 4 * math.pi * sigma_x * sigma_y / (step * decimate) ** 2)
    return out, inflation, registration


_MODEL_PARAMETERS = {
    "global": ("p", "q", "center"),
    "quadratic": ("p", "q", "center", "d20", "d11", "d02"),
}


def _predict_factory(
    data: list[_SetData],
    manifest: PatternManifest,
    viewpoint: Viewpoint,
    nominal_mm: float | None,
) -> Callable[[NDArray[np.float64], int], tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """``predict(θ, k) -> (Φ/2π, ∂/∂θ)`` of equation (1) over the concatenated sets."""
    params = manifest.params
    width, height = params.width, params.height
    o_x, o_y = mean_subpixel_offset(params)
    x = np.concatenate([d.x for d in data])
    y = np.concatenate([d.y for d in data])
    u = (x + 0.5 + o_x) / width
    v = 1 - (y + 0.5 + o_y) / height
    za = np.concatenate([d.fringe_set.assumed.z(d.x, d.y, width, height, o_x, o_y) for d in data])
    bx = (x - (width - 1) / 2) / (width / 2)
    by = (y - (height - 1) / 2) / (height / 2)

    def seen_terms(theta: NDArray[np.float64]) -> NDArray[np.float64]:
        s0, sx, sy = _seen(LensPlane(theta[0], theta[1], theta[2]), manifest, viewpoint, nominal_mm)
        return s0 + sx * x + sy * y

    def predict(theta: NDArray[np.float64], k: int):
        zt = theta[0] * u + theta[1] * v - theta[2]
        jac = np.empty((x.size, k))
        jac[:, 0], jac[:, 1], jac[:, 2] = -u, -v, 1.0
        if k == 6:
            zt = zt + theta[3] * bx * bx + theta[4] * bx * by + theta[5] * by * by
            jac[:, 3], jac[:, 4], jac[:, 5] = -bx * bx, -bx * by, -by * by
        zs = seen_terms(theta)
        if not viewpoint.is_nominal:  # z_s depends on the lens through G and the gap
            for i, h in ((0, 1e-4), (1, 1e-4)):
                shifted = theta.copy()
                shifted[i] += h
                jac[:, i] += (seen_terms(shifted) - zs) / h
        return zs + za - zt, jac

    return predict


def _fit_model(
    name: str,
    start: NDArray[np.float64],
    data: list[_SetData],
    predict: Callable[[NDArray[np.float64], int], tuple[NDArray[np.float64], NDArray[np.float64]]],
    inflation: float,
    max_iterations: int = 30,
) -> tuple[ModelFit, NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Weighted Gauss–Newton of equation (1) on the wrapped residual; the fit, θ, cov, residual."""
    k = len(_MODEL_PARAMETERS[name])
    theta = np.zeros(k)
    theta[: min(k, start.size)] = start[: min(k, start.size)]
    observed = np.concatenate([np.angle(d.field) / (2 * np.pi) for d in data])
    weight = np.concatenate([d.weight for d in data])
    converged = False
    iterations = 0
    for iterations in range(1, max_iterations + 1):  # noqa: B007
        model, jac = predict(theta, k)
        residual = wrap(observed - model)
        jw = jac * weight[:, None]
        delta = np.linalg.solve(jac.T @ jw, jw.T @ residual)
        theta = theta + delta
        if np.max(np.abs(jac @ delta)) < 1e-7:
            converged = True
            break
    model, jac = predict(theta, k)
    residual = wrap(observed - model)
    jw = jac * weight[:, None]
    ssr = float(np.sum(weight * residual**2))
    dof = max(residual.size - k, 1)
    covariance = np.linalg.inv(jac.T @ jw) * ssr / dof * inflation
    rms = math.sqrt(ssr / float(weight.sum()))
    names = _MODEL_PARAMETERS[name]
    fit = ModelFit(
        name,
        {n: float(t) for n, t in zip(names, theta, strict=True)},
        {n: float(math.sqrt(max(c, 0))) for n, c in zip(names, np.diag(covariance), strict=True)},
        rms,
        iterations,
        converged,
    )
    return fit, theta, covariance, residual


def _check_consistency(
    data: list[_SetData],
    settings: SolveSettings,
    inflation: float,
    registration: _Registration,
    width: int,
    height: int,
) -> None:
    """Pairs of sets must agree within their statistical and registration spread."""

    def spread(d: _SetData) -> tuple[float, float, float]:
        # Statistical: the plane fit's phase noise over the effective points, as a
        # frequency over the panel (√12/extent) and as a phase; plus registration.
        # A homography error of relative size ε (scale, and equally rotation or shear)
        # moves each fringe frequency component by up to ε·|f|: a fast fringe along y
        # (the coarse set's) shifts f_x too, even when f_x itself is 0 (start = truth).
        n_eff = max(d.report.points / inflation, 1.0)
        phase = d.report.rms / math.sqrt(n_eff)
        f = math.hypot(*d.report.frequency)
        return (
            math.hypot(math.sqrt(12) * phase, width * f * registration.scale),
            math.hypot(math.sqrt(12) * phase, height * f * registration.scale),
            math.hypot(phase, f * registration.translation),
        )

    for i, a in enumerate(data):
        for b in data[i + 1 :]:
            pa, pb = a.report.estimate, b.report.estimate
            assert pa is not None and pb is not None
            sa, sb = spread(a), spread(b)
            k = settings.consistency_sigma
            checks = (
                ("pitch'", pa.p - pb.p, max(k * math.hypot(sa[0], sb[0]),
                                            TARGET_PITCH_RELATIVE * abs(pa.p))),
                ("slant (Q)", pa.q - pb.q, max(k * math.hypot(sa[1], sb[1]),
                                               TARGET_PITCH_RELATIVE * abs(pa.p))),
                ("centre", float(wrap(pa.center - pb.center)),
                 max(k * math.hypot(sa[2], sb[2]), TARGET_CENTER)),
            )  # fmt: skip
            for what, diff, tolerance in checks:
                if abs(diff) > tolerance:
                    raise CalibrationError(
                        f"inconsistent captures: sets {a.fringe_set.name} and "
                        f"{b.fringe_set.name} disagree on the {what} by {abs(diff):.3g} "
                        f"(tolerance {tolerance:.2g})",
                        residual_rms=max(a.report.rms, b.report.rms),
                        hint="keep the camera and panel still for all photos, and check that "
                        "every photo carries its pattern's name",
                    )


def _lens_values(
    theta: NDArray[np.float64], manifest: PatternManifest
) -> tuple[float, float, float, float]:
    panel, lens = manifest.profile.panel, manifest.profile.lens
    pitch, slope, center = LensPlane(theta[0], theta[1], theta[2]).to_lens_values(
        panel.width, panel.height, panel.dpi, lens.flip_image_x
    )
    return pitch, slope, center, math.degrees(math.atan(1.0 / slope))


def _uncertainty(
    theta: NDArray[np.float64], covariance: NDArray[np.float64], manifest: PatternManifest
) -> dict[str, float]:
    """Propagate the plane's covariance to pitch, slope, center and angle (finite differences)."""
    base = np.array(_lens_values(theta, manifest))
    jac = np.zeros((4, 3))
    for i in range(3):
        h = 1e-6 * max(abs(theta[i]), 1.0)
        shifted = theta.copy()
        shifted[i] += h
        jac[:, i] = (np.array(_lens_values(shifted, manifest)) - base) / h
    cov = jac @ covariance[:3, :3] @ jac.T
    sd = np.sqrt(np.maximum(np.diag(cov), 0))
    return {
        "pitch": float(sd[0]),
        "slope": float(sd[1]),
        "center": float(math.sqrt(max(covariance[2, 2], 0))),
        "angle_degrees": float(sd[3]),
        "p": float(math.sqrt(max(covariance[0, 0], 0))),
        "q": float(math.sqrt(max(covariance[1, 1], 0))),
    }


def solve_lens(
    manifest: PatternManifest,
    captures: Mapping[str, NDArray[Any]],
    *,
    camera_curve: str = "srgb",
    viewpoint: Viewpoint | None = None,
    nominal_mm: float | None = None,
    camera_focal_px: float | None = None,
    camera_focal_sigma_px: float = 0.0,
    camera_lens_mm: float | None = None,
    settings: SolveSettings | None = None,
    strict: bool = True,
) -> CalibrationResult:
    """Solve the lens from the captures of a pattern set (the module docstring's steps).

    Parameters
    ----------
    manifest
        The patterns that were shown (:class:`calibration.patterns.PatternManifest`).
    captures
        ``{pattern name: photo}``, each ``(h, w, 3)`` (or ``(h, w)``) uint8/uint16.
    camera_curve
        The camera's tone curve, undone before demodulating (``"srgb"`` for ordinary
        JPEG/PNG output, ``"linear"`` for RAW-derived images, ``"gamma:G"``).
    viewpoint
        Where the camera stood, when known (``Viewpoint()`` is the nominal central
        position, where the centre is solved so that it sees phase 0.5). None (the
        default) estimates it from the markers' pose (:mod:`calibration.pose`) and adds
        the position's spread to the uncertainty; the nominal position is used when the
        pose cannot tell the camera from it.
    nominal_mm
        The panel's nominal viewing distance, mm (default
        :func:`~calibration.viewpoint.nominal_distance_mm`).
    camera_focal_px
        The camera's focal length, camera px (EXIF, a camera calibration), for the pose;
        None fits it from the board's perspective, or, when the photo cannot tell it
        (a face-on panel), takes the distance as nominal and spreads the uncertainty
        over every distance a camera of 13–120 mm-equivalent focal length allows.
    camera_focal_sigma_px
        1σ of ``camera_focal_px`` (EXIF's whole-mm rounding, :mod:`calibration.exif_focal`).
    camera_lens_mm
        The lens's real focal length, mm, when ``camera_focal_px`` is focused at infinity
        (EXIF): the focus on the panel is allowed for (:func:`calibration.pose.estimate_pose`).
    settings
        Thresholds (:class:`SolveSettings`).
    strict
        Raise when the fit did not converge (else return the result with
        ``converged=False``).

    Returns
    -------
    CalibrationResult

    Raises
    ------
    CalibrationError
        With a hint: missing or mismatched captures, a viewpoint whose seen phase comes
        near a lenticule edge (the view cone's edge), an estimated camera position
        outside the trusted range or contradicting the nominal distance it had to
        assume, no panel found or markers missing,
        saturation, too dark, too little fringe contrast, an ambiguous fringe peak,
        inconsistent captures, residuals too large for a lenticular lens, or (strict)
        no convergence.
    """
    settings = settings or SolveSettings()
    check_curve(camera_curve)
    params = manifest.params
    _check_captures(manifest, captures)
    assumed = LensPlane.from_params(params)
    # The seen phase depends on the lens only through its frequency (P, Q), which the
    # assumed profile knows well enough here.
    if viewpoint is not None:
        _check_viewpoint(assumed, manifest, viewpoint, nominal_mm)
    location = locate_panel(
        captures["markers"], manifest.board, width=params.width, height=params.height,
        lens_period_px=assumed.period_x(params.width),
    )  # fmt: skip
    pose: PoseEstimate | None = None
    source = "told"
    focal = (camera_focal_px, camera_focal_sigma_px, camera_lens_mm)
    if viewpoint is not None:
        h, w = captures["markers"].shape[:2]
        _check_told_viewpoint(manifest, location, (w, h), viewpoint, nominal_mm, *focal)
    else:
        h, w = captures["markers"].shape[:2]
        viewpoint, source, pose = _viewpoint_from_markers(
            manifest, location, (w, h), nominal_mm, *focal
        )
        _check_viewpoint(assumed, manifest, viewpoint, nominal_mm)
    xs, ys = panel_grid(params.width, params.height, 4.0, 0.02 * min(params.width, params.height))
    _saturation(manifest, captures, location, xs, ys, settings)
    linear = {
        name: _linear(captures[name], camera_curve)
        for name in manifest.names()
        if name != "markers"
    }
    data, inflation, registration = _fringe_sets(
        manifest, linear, location, viewpoint, nominal_mm, settings
    )
    used = [d for d in data if d.report.used]
    if not used:
        best = max((d.report.contrast for d in data), default=0.0)
        raise CalibrationError(
            f"too little fringe contrast: no fringe set is measurable (best contrast "
            f"{best:.3f}; {'; '.join(f'{d.fringe_set.name}: {d.report.note}' for d in data)})",
            hint="show the patterns 1:1 at native resolution with the panel in its 3D mode, "
            "focus on the panel, stand at the nominal viewing position and move closer",
        )
    _check_consistency(used, settings, inflation, registration, params.width, params.height)
    # Start from the per-set estimates, weighted by their points (circular mean for c).
    weights = np.array([d.weight.sum() for d in used])
    estimates = [d.report.estimate for d in used]
    assert all(e is not None for e in estimates)
    p0 = float(np.average([e.p for e in estimates], weights=weights))  # type: ignore[union-attr]
    q0 = float(np.average([e.q for e in estimates], weights=weights))  # type: ignore[union-attr]
    ref = estimates[0].center  # type: ignore[union-attr]
    c0 = ref + float(
        np.average([wrap(e.center - ref) for e in estimates], weights=weights)  # type: ignore[union-attr]
    )
    predict = _predict_factory(used, manifest, viewpoint, nominal_mm)
    start = np.array([p0, q0, c0])
    fits: dict[
        str, tuple[ModelFit, NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]
    ] = {}
    for name in _MODEL_PARAMETERS:
        fits[name] = _fit_model(name, start, used, predict, inflation)
    model, reason = _select_model(fits, used, inflation, settings, registration)
    fit, theta, covariance, residual = fits[model]
    # Registration (calibration-notes.md §2.2): a scale error ε moves each set's fringe
    # frequency by ε·f, a translation t its phase by |f|·t; combined over the sets.
    covariance = covariance.copy()
    fx = np.average([abs(d.report.frequency[0]) for d in used], weights=weights)
    fy = np.average([abs(d.report.frequency[1]) for d in used], weights=weights)
    covariance[0, 0] += (params.width * fx * registration.scale) ** 2
    covariance[1, 1] += (params.height * fy * registration.scale) ** 2
    covariance[2, 2] += (math.hypot(fx, fy) * registration.translation) ** 2
    position_sd: dict[str, float] = {}
    if pose is not None:  # the camera's position, from the markers, is uncertain too
        position = _position_covariance(
            pose, LensPlane(theta[0], theta[1], theta[2]), manifest, nominal_mm, viewpoint
        )
        covariance[:3, :3] += position
        position_sd = _uncertainty(theta, position, manifest)
    pitch, slope, center, _ = _lens_values(theta, manifest)
    center = assumed.center + float(wrap(center - assumed.center))
    plane = LensPlane(float(theta[0]), float(theta[1]), center)
    result = CalibrationResult(
        model=model,
        model_reason=reason,
        estimate=LensEstimate(pitch, slope, center, plane),
        uncertainty=_uncertainty(theta, covariance, manifest),
        residuals=residual,
        rms=fit.rms,
        iterations=fit.iterations,
        converged=fit.converged,
        models=tuple(f[0] for f in fits.values()),
        sets=tuple(d.report for d in data),
        homography=location.homography,
        marker_rms=location.reprojection_rms,
        scale=location.scale,
        viewpoint=viewpoint,
        distortion=location.distortion,
        distortion_reason=location.distortion_reason,
        viewpoint_source=source,
        viewpoint_sigma_mm=None if pose is None else pose.sigma_mm,
        viewpoint_uncertainty=position_sd,
    )
    if fit.rms > settings.max_rms:
        raise CalibrationError(
            f"the fringes do not fit a lenticular lens: residual {fit.rms:.3f} lens periods "
            f"RMS (limit {settings.max_rms})",
            residual_rms=fit.rms,
            hint="keep the camera still across all photos, block reflections on the panel, "
            "and check that the patterns were shown 1:1",
        )
    if strict and not fit.converged:
        raise CalibrationError(
            f"the lens fit did not converge in {fit.iterations} iterations",
            residual_rms=fit.rms,
            hint="capture again with the camera still; or pass strict=False to inspect",
        )
    return result


def _select_model(
    fits: dict[str, tuple[ModelFit, Any, Any, Any]],
    used: list[_SetData],
    inflation: float,
    settings: SolveSettings,
    registration: _Registration,
) -> tuple[str, str]:
    """Global unless the quadratic deformation is significant, large enough to matter, and
    larger than the homography's errors could fake through fast fringes."""
    simple, rich = fits["global"][0], fits["quadratic"][0]
    n_points = sum(d.x.size for d in used)
    n_eff = max(n_points / inflation, 10.0)
    k1, k2 = 3, 6
    ss1, ss2 = simple.rms**2, max(rich.rms**2, 1e-30)
    f_value = max((ss1 - ss2) / (k2 - k1) / (ss2 / max(n_eff - k2, 1.0)), 0.0)
    p_value = float(stats.f.sf(f_value, k2 - k1, max(n_eff - k2, 1.0)))
    d = rich.parameters
    effect = abs(d["d20"]) + abs(d["d11"]) + abs(d["d02"])  # largest |Δz| on the panel
    # A registration error bends a fringe of frequency |f| by up to |f|·t: the slowest
    # set's is what a real deformation must beat.
    faked = min(math.hypot(*s.report.frequency) for s in used) * registration.translation
    if p_value < settings.f_test_p and effect > settings.deformation_threshold and effect <= faked:
        return "global", (
            f"a deformation of {effect:.4f} periods fits (p = {p_value:.1e}) but the "
            f"homography's error could fake {faked:.4f} through these fringes; iterate with "
            "patterns from this estimate"
        )
    if p_value < settings.f_test_p and effect > settings.deformation_threshold:
        return "quadratic", (
            f"the global lens leaves {simple.rms:.4f} periods RMS, the deformation model "
            f"{rich.rms:.4f} (F-test p = {p_value:.1e}) and bends the phase by up to "
            f"{effect:.4f} periods"
        )
    if p_value < settings.f_test_p:
        return "global", (
            f"a deformation is detectable (p = {p_value:.1e}) but moves the phase by only "
            f"{effect:.4f} periods, under {settings.deformation_threshold}"
        )
    return "global", (
        f"residual {simple.rms:.4f} periods RMS; a deformation model does not fit "
        f"significantly better (p = {p_value:.2f})"
    )


def solve_lens_from_folders(
    patterns_dir: str | os.PathLike[str],
    captures_dir: str | os.PathLike[str],
    **kwargs: Any,
) -> tuple[PatternManifest, CalibrationResult]:
    """Read a pattern folder's manifest and a folder of captures, then :func:`solve_lens`."""
    manifest = PatternManifest.read(patterns_dir)
    captures = read_captures(captures_dir, manifest.names())
    return manifest, solve_lens(manifest, captures, **kwargs)
