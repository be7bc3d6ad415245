"""Camera lens distortion: the simulator's model, and the solver's choice and fit of it.

The distortion sweep's geometry (the 640×480 test panel, an 800×600 camera, fill 0.8):
the coefficients are over the photo's half-diagonal (``calibration.distortion`` eq. (2),
what the solver reports); the simulated camera takes OpenCV's, over its focal length.
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import cv2
import numpy as np
import pytest

import calibration.simulate as simulate_module
from calibration.camera import (
    CameraConfig,
    PanelOptics,
    camera_focal_px,
    camera_homography,
    principal_point,
)
from calibration.distortion import RadialDistortion, half_diagonal
from calibration.markers import MAX_DISTORTION_SHIFT, PanelLocation, locate_panel
from calibration.moire import rectify
from calibration.patterns import PatternManifest, design_patterns, render_pattern
from calibration.simulate import photograph, simulate_capture, simulate_frames
from calibration.solve import solve_lens
from lfd.errors import CalibrationError, InputError
from lfd.profiles import DisplayProfile


def _camera(k1: float, k2: float = 0.0, **settings: object) -> CameraConfig:
    """The sweep's 800×600 camera with distortion ``k1, k2`` over the half-diagonal."""
    base = CameraConfig(width=800, height=600, **settings)  # type: ignore[arg-type]
    focal = camera_focal_px(base, 640, 480, 324.0)
    ratio = (focal / half_diagonal(800, 600)) ** 2
    return dataclasses.replace(base, k1=k1 * ratio, k2=k2 * ratio**2)


def _errors(result, truth: DisplayProfile) -> tuple[float, float, float]:  # type: ignore[no-untyped-def]
    est, lens = result.estimate, truth.lens
    center = (est.center - lens.center + 0.5) % 1.0 - 0.5
    return est.pitch / lens.pitch - 1, est.angle_degrees - lens.angle_degrees, center


@pytest.fixture(scope="module")
def manifest(small_template: DisplayProfile) -> PatternManifest:
    return design_patterns(small_template)


# --------------------------------------------------------------------------- the model


def test_distortion_is_opencvs_radial_model() -> None:
    # Equation (1) is cv2.projectPoints with distCoeffs (k1, k2, 0, 0); a principal point
    # off the frame's centre is the distortion's centre.
    k1, k2, focal, width, height = -0.21, 0.07, 900.0, 1000, 700
    centre = (510.0, 340.0)
    rng = np.random.default_rng(1)
    normalised = rng.uniform(-0.6, 0.6, (50, 2))
    matrix = np.array([[focal, 0, centre[0]], [0, focal, centre[1]], [0, 0, 1]])
    expected, _ = cv2.projectPoints(
        np.column_stack([normalised, np.ones(50)]), np.zeros(3), np.zeros(3), matrix,
        np.array([k1, k2, 0.0, 0.0]),
    )  # fmt: skip
    model = RadialDistortion.from_opencv(k1, k2, focal, width, height, centre)
    ideal = normalised * focal + np.asarray(centre)
    np.testing.assert_allclose(model.distort(ideal), expected[:, 0], atol=1e-9)
    np.testing.assert_allclose(model.undistort(model.distort(ideal)), ideal, atol=1e-6)
    assert model.opencv(focal) == pytest.approx((k1, k2))
    assert model.radius == half_diagonal(width, height) == 0.5 * math.hypot(1000, 700)
    assert RadialDistortion.from_dict(model.to_dict()) == model


def test_distortion_that_folds_the_frame_is_refused() -> None:
    # ρ(1 + κ₁ρ²) peaks at (2/3)/√(−3κ₁): 0.861 of the half-diagonal for κ₁ = −0.2.
    barrel = RadialDistortion.for_frame(-0.2, 0.0, 800, 600)
    barrel.undistort([[400.0, 300.0], [600.0, 450.0]])  # inside the fold: fine
    with pytest.raises(InputError, match=r"folds the image 0\.861"):
        barrel.undistort([[0.0, 0.0]])
    radiance = np.full((48, 64, 3), 0.5, np.float32)
    camera = CameraConfig(width=80, height=60, focal_px=100.0, k1=-0.2 * (100.0 / 50.0) ** 2)
    with pytest.raises(InputError, match=r"folds the image 0\.861"):
        photograph(radiance, np.eye(3), camera)
    with pytest.raises(InputError, match="focal length"):
        photograph(radiance, np.eye(3), CameraConfig(width=80, height=60, k1=-0.01))


def test_camera_settings_take_distortion() -> None:
    camera = CameraConfig.from_dict({"k1": -0.12, "k2": 0.03, "principal_px": [4, -2]})
    assert (camera.k1, camera.k2, camera.principal_px) == (-0.12, 0.03, (4.0, -2.0))
    assert camera.with_options(["k1=0.05"]).k1 == 0.05
    assert CameraConfig().to_dict()["k1"] == 0.0 and CameraConfig().k2 == 0.0
    assert principal_point(camera) == ((4000 - 1) / 2 + 4, (3000 - 1) / 2 - 2)
    with pytest.raises(InputError, match="k1"):
        CameraConfig.from_dict({"k1": "strong"})
    with pytest.raises(InputError, match="finite"):
        CameraConfig.from_dict({"k2": math.inf})


# --------------------------------------------------------------------------- the simulator

#: Two photos simulated before distortion existed (commit 649a9f9, numpy 2.4.6, OpenCV
#: 5.1.0; SHA-256 b295c9e0... and 3e1e219f...): with k1 = k2 = 0 the simulator must still
#: give them. Compared with tolerances, not hashes, so other numpy/OpenCV builds (a rounding
#: of 1 code here and there) pass while a real change (a fraction of a pixel) fails.
_BEFORE = Path(__file__).parent / "fixtures" / "undistorted_photos.npz"
_MEAN_ABS_TOLERANCE = 0.25  # codes
_P999_TOLERANCE = 1  # codes, 99.9th percentile of |difference|


def _differs(photo: np.ndarray, reference: np.ndarray) -> tuple[float, float]:
    difference = np.abs(photo.astype(np.int16) - reference.astype(np.int16))
    return float(difference.mean()), float(np.percentile(difference, 99.9))


def test_no_distortion_keeps_the_photographs(
    manifest: PatternManifest, small_true: DisplayProfile, monkeypatch: pytest.MonkeyPatch
) -> None:
    def never(*args: object, **kwargs: object) -> None:
        raise AssertionError("k1 = k2 = 0 must take the pinhole path")

    monkeypatch.setattr(simulate_module, "_warp_distorted", never)
    cameras = {
        "default": CameraConfig(width=320, height=240),
        "point_sampled": CameraConfig(
            width=320, height=240, oversample=1, roll_deg=7.0, focal_px=2000.0
        ),
    }
    pattern = render_pattern(manifest, "fine-1")
    with np.load(_BEFORE, allow_pickle=False) as stored:
        references = {key: stored[key] for key in cameras}
    for key, camera in cameras.items():
        photo = simulate_capture(pattern, small_true, camera, PanelOptics(), name="fine-1")
        assert photo.shape == references[key].shape and photo.dtype == np.uint8, key
        mean, p999 = _differs(photo, references[key])
        assert mean <= _MEAN_ABS_TOLERANCE and p999 <= _P999_TOLERANCE, (key, mean, p999)
    # The tolerance is tight enough to see a camera rolled by 0.05 degrees more.
    rolled = dataclasses.replace(cameras["point_sampled"], roll_deg=7.05)
    photo = simulate_capture(pattern, small_true, rolled, PanelOptics(), name="fine-1")
    mean, p999 = _differs(photo, references["point_sampled"])
    assert mean > _MEAN_ABS_TOLERANCE or p999 > _P999_TOLERANCE, (mean, p999)


def test_distorted_photo_puts_points_where_opencv_projects_them(
    small_true: DisplayProfile,
) -> None:
    # Bright dots on the panel land where homography + cv2.projectPoints's distortion put
    # them, and a vanishing distortion gives the pinhole photo (the two code paths agree).
    camera = _camera(
        0.15, 0.05, blur_sigma_px=0.0, vignetting=0.0, read_noise_e=0.0, full_well_e=1e9,
        curve="linear", oversample=4, principal_px=(6.0, -4.0),
    )  # fmt: skip
    focal = camera_focal_px(camera, 640, 480, 324.0)
    homography = camera_homography(camera, 640, 480, 324.0)
    radiance = np.zeros((480, 640, 3), np.float32)
    dots = np.array([[40.0, 40.0], [600.0, 60.0], [320.0, 240.0], [80.0, 430.0], [590.0, 420.0]])
    for x, y in dots.astype(int):
        radiance[y - 2 : y + 3, x - 2 : x + 3] = 1.0
    photo = photograph(radiance, homography, camera, focal_px=focal).astype(np.float64)
    ideal = cv2.perspectiveTransform(dots[None], homography)[0]
    c = np.asarray(principal_point(camera))
    expected, _ = cv2.projectPoints(
        np.column_stack([(ideal - c) / focal, np.ones(len(dots))]), np.zeros(3), np.zeros(3),
        np.array([[focal, 0, c[0]], [0, focal, c[1]], [0, 0, 1]]),
        np.array([camera.k1, camera.k2, 0.0, 0.0]),
    )  # fmt: skip
    grey = photo.mean(axis=2)
    for want in expected[:, 0]:
        x0, y0 = np.rint(want).astype(int)
        window = grey[y0 - 6 : y0 + 7, x0 - 6 : x0 + 7]
        ys, xs = np.mgrid[y0 - 6 : y0 + 7, x0 - 6 : x0 + 7]
        got = np.array([np.sum(xs * window), np.sum(ys * window)]) / window.sum()
        assert np.abs(got - want).max() < 0.1, (got, want)
    plain = dataclasses.replace(camera, k1=0.0, k2=0.0)
    tiny = dataclasses.replace(camera, k1=1e-12, k2=0.0)
    a = photograph(radiance, homography, plain).astype(int)
    b = photograph(radiance, homography, tiny, focal_px=focal).astype(int)
    assert np.mean(a != b) < 1e-3 and np.abs(a - b).max() <= 1


def test_panel_location_maps_through_homography_then_distortion() -> None:
    homography = np.array([[1.1, 0.02, 30.0], [-0.01, 1.05, 20.0], [1e-5, 2e-5, 1.0]])
    distortion = RadialDistortion.for_frame(0.08, -0.01, 800, 600)
    points = np.array([[[0.0, 0.0], [320.0, 240.0]], [[639.0, 479.0], [10.0, 400.0]]])
    plain = PanelLocation(homography, 24, 24, 0.5, 1.0)
    bent = PanelLocation(homography, 24, 24, 0.5, 1.0, distortion)
    ideal = cv2.perspectiveTransform(points.reshape(1, -1, 2), homography)[0].reshape(2, 2, 2)
    np.testing.assert_array_equal(plain.panel_to_camera(points), ideal)
    np.testing.assert_allclose(bent.panel_to_camera(points), distortion.distort(ideal))
    # rectify through the plain location samples exactly where the homography alone does.
    image = np.random.default_rng(0).random((600, 800)).astype(np.float32)
    xs, ys = np.arange(0.0, 640.0, 7.0), np.arange(0.0, 480.0, 9.0)
    by_homography = lambda p: cv2.perspectiveTransform(p[None], homography)[0]  # noqa: E731
    (by_matrix,), valid_m = rectify([image], by_homography, xs, ys)
    (by_map,), valid_f = rectify([image], plain.panel_to_camera, xs, ys)
    np.testing.assert_array_equal(by_matrix, by_map)
    np.testing.assert_array_equal(valid_m, valid_f)


# --------------------------------------------------------------------------- the solver


def test_no_distortion_keeps_the_plain_homography(
    manifest: PatternManifest, small_true: DisplayProfile
) -> None:
    camera = CameraConfig(width=800, height=600)
    image = simulate_capture(
        render_pattern(manifest, "markers"), small_true, camera, PanelOptics(), name="markers"
    )
    location = locate_panel(image, manifest.board, width=640, height=480)
    assert location.distortion is None
    assert location.distortion_reason.startswith("plain homography")
    assert "not significant" in location.distortion_reason


@pytest.mark.parametrize("k1", [-0.05, 0.05])
def test_moderate_distortion_is_modelled_and_solves_within_targets(
    k1: float, manifest: PatternManifest, small_true: DisplayProfile
) -> None:
    # Unmodelled, κ₁ = ±0.05 made the fringe sets disagree (−0.05: "inconsistent
    # captures") or missed the pitch and angle targets (+0.05: 2.1e-5, 1.5e-3°).
    camera = _camera(k1)
    frames = simulate_frames(manifest, small_true, camera, PanelOptics())
    result = solve_lens(manifest, frames)
    pitch, angle, center = _errors(result, small_true)
    assert abs(pitch) <= 1e-5 and abs(angle) <= 1e-3 and abs(center) <= 5e-3
    assert result.distortion is not None, result.distortion_reason
    # 24 corners scattered ~0.6 px by the lens fix κ₁ to about ±0.012.
    assert result.distortion.k1 == pytest.approx(k1, abs=0.02)
    assert result.distortion.k2 == 0.0
    assert "F-test" in result.distortion_reason
    focal = camera_focal_px(camera, 640, 480, small_true.panel.dpi)
    assert result.distortion.opencv(focal)[0] == pytest.approx(camera.k1, rel=0.4)
    report = result.to_dict()
    assert report["registration"] == "homography + radial distortion"
    assert report["distortion"]["k1"] == result.distortion.k1
    profile = result.to_profile(small_true)
    assert profile.provenance.residuals["camera_distortion_k1"] == result.distortion.k1
    assert "camera lens distortion modelled" in (profile.provenance.method or "")


def test_plain_solve_reports_no_distortion(
    manifest: PatternManifest, small_true: DisplayProfile
) -> None:
    frames = simulate_frames(manifest, small_true, CameraConfig(width=800, height=600),
                             PanelOptics())  # fmt: skip
    result = solve_lens(manifest, frames)
    assert result.distortion is None
    report = result.to_dict()
    assert report["distortion"] is None and report["registration"] == "homography"
    assert "camera_distortion_k1" not in result.to_profile(small_true).provenance.residuals


def test_severe_distortion_fails_with_an_error_naming_it(
    manifest: PatternManifest, small_true: DisplayProfile
) -> None:
    # κ₁ = 0.5 moves the frame's corner by half the half-diagonal: beyond what the model
    # is trusted for (a principal point 2.5 % off centre put the solve outside the targets).
    assert MAX_DISTORTION_SHIFT < 0.5
    markers = {"markers": render_pattern(manifest, "markers")}
    image = simulate_frames(manifest, small_true, _camera(0.5), PanelOptics(), patterns=markers)
    with pytest.raises(CalibrationError, match="camera lens distortion too strong") as caught:
        locate_panel(image["markers"], manifest.board, width=640, height=480)
    assert re.search(r"k1 0\.[45]\d\d", str(caught.value)), str(caught.value)
    assert "less distortion" in caught.value.hint


def test_distortion_reaches_the_tone_path(
    small_true: DisplayProfile,
) -> None:
    from calibration.tone import solve_tone
    from calibration.tone_patterns import design_tone_patterns, simulate_tone_frames

    tone_manifest = design_tone_patterns(small_true, levels=4, brackets=())
    frames = simulate_tone_frames(tone_manifest, small_true, _camera(0.1), PanelOptics())
    tone = solve_tone(tone_manifest, frames)
    assert tone.distortion is not None and tone.distortion.k1 == pytest.approx(0.1, abs=0.03)
    assert tone.to_dict()["distortion"]["k1"] == tone.distortion.k1
    for channel in ("red", "green", "blue"):
        assert tone.channels[channel].gamma == pytest.approx(2.2, abs=0.01)


@pytest.mark.slow
def test_live_path_hands_the_distortion_to_the_tone_ramps(
    small_true: DisplayProfile, small_template: DisplayProfile
) -> None:
    # The live path solves the tone ramps with the last lens pass's location: the
    # modelled distortion must travel with it.
    from calibration.live import HeadlessPresenter, LiveSettings, SimulatedCamera, calibrate_live

    camera = SimulatedCamera(small_true, _camera(0.1))
    presenter = HeadlessPresenter()
    presenter.add_observer(camera)
    settings = LiveSettings(passes=1, tone_levels=4, verify=False)
    result = calibrate_live(small_template, camera, presenter, settings, log=lambda _: None)
    lens = result.passes[-1].result
    assert lens.distortion is not None and lens.distortion.k1 == pytest.approx(0.1, abs=0.02)
    assert result.tone is not None and result.tone.distortion == lens.distortion
    assert result.tone.channels["green"].gamma == pytest.approx(2.2, abs=0.01)
