"""The camera's position from the markers (calibration/pose.py) and what the solver does with it.

Regressions of issue 12 §4: photographed from 350 mm instead of 400 mm and 60 mm to the
side, the solve returned a pitch 24x the target off, exit 0; and a unit whose stored
lens is right could not be re-checked (patterns from the true lens: "sets coarse and
fine disagree").
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from calibration.camera import (
    CameraConfig,
    PanelOptics,
    camera_focal_px,
    camera_homography,
    principal_point,
)
from calibration.exif_focal import FRAME_35MM_DIAGONAL_MM
from calibration.markers import locate_panel
from calibration.patterns import design_patterns, render_pattern
from calibration.phase import LensPlane
from calibration.pose import (
    FOCAL_35MM_PRIOR_MM,
    camera_centre_mm,
    estimate_pose,
    fit_focal_px,
    panel_mm_homography,
)
from calibration.simulate import simulate_capture, simulate_frames
from calibration.solve import _viewpoint_from_markers, solve_lens
from calibration.viewpoint import Viewpoint, nominal_distance_mm
from lfd.errors import CalibrationError
from lfd.profiles import DisplayProfile, load_template


def _errors(result, truth: DisplayProfile) -> tuple[float, float, float]:  # type: ignore[no-untyped-def]
    est, lens = result.estimate, truth.lens
    return (
        est.pitch / lens.pitch - 1,
        est.angle_degrees - lens.angle_degrees,
        (est.center - lens.center + 0.5) % 1.0 - 0.5,
    )


@pytest.mark.parametrize("seed", range(6))
def test_focal_length_and_centre_from_an_exact_homography(seed: int) -> None:
    # Random poses (distance, offset, aim, roll, principal point) of the Portrait: the
    # homography of the simulator's pinhole camera gives back its focal length and centre.
    rng = np.random.default_rng(seed)
    portrait = load_template("lkg-portrait").panel
    camera = CameraConfig(
        width=1600,
        height=1200,
        distance_mm=float(rng.uniform(250, 600)),
        offset_mm=(float(rng.uniform(-80, 80)), float(rng.uniform(-80, 80))),
        aim_mm=(float(rng.uniform(-20, 20)), float(rng.uniform(-20, 20))),
        roll_deg=float(rng.uniform(-30, 30)),
        principal_px=(float(rng.uniform(-20, 20)), float(rng.uniform(-20, 20))),
    )
    args = (portrait.width, portrait.height, portrait.dpi)
    h_mm = panel_mm_homography(camera_homography(camera, *args), *args)
    principal = principal_point(camera)
    truth_focal = camera_focal_px(camera, *args)
    assert fit_focal_px(h_mm, principal) == pytest.approx(truth_focal, rel=1e-6)
    centre = camera_centre_mm(h_mm, truth_focal, principal)
    expected = [camera.offset_mm[0], camera.offset_mm[1], -camera.distance_mm]
    assert centre == pytest.approx(expected, abs=1e-6)


def test_a_face_on_board_does_not_tell_the_focal_length() -> None:
    portrait = load_template("lkg-portrait").panel
    args = (portrait.width, portrait.height, portrait.dpi)
    camera = CameraConfig(width=1600, height=1200)
    h_mm = panel_mm_homography(camera_homography(camera, *args), *args)
    assert fit_focal_px(h_mm, principal_point(camera)) is None


def test_pose_from_a_simulated_photo_is_within_its_spread(
    small_template: DisplayProfile, small_true: DisplayProfile
) -> None:
    camera = CameraConfig(width=800, height=600, distance_mm=360.0, offset_mm=(10.0, -5.0))
    manifest = design_patterns(small_template)
    image = simulate_capture(
        render_pattern(manifest, "markers"), small_true, camera, PanelOptics(), name="markers"
    )
    panel = small_true.panel
    period = LensPlane.from_profile(small_template).period_x(panel.width)
    location = locate_panel(image, manifest.board, width=640, height=480, lens_period_px=period)
    focal = camera_focal_px(camera, panel.width, panel.height, panel.dpi)
    pose = estimate_pose(
        location, (800, 600), manifest.board, 640, 480, panel.dpi, 400.0, focal_px=focal
    )
    assert pose.focal_source == "given"
    sx, sy, sd = pose.sigma_mm
    assert 0 < sd < 10 and 0 < sx < 30 and 0 < sy < 30
    assert pose.viewpoint.distance_mm == pytest.approx(360.0, abs=4 * sd)
    assert pose.viewpoint.offset_mm[0] == pytest.approx(10.0, abs=4 * sx)
    assert pose.viewpoint.offset_mm[1] == pytest.approx(-5.0, abs=4 * sy)
    # Focused on the panel, a lens of 20 mm (EXIF's FocalLength) has its image further
    # back than at infinity, where EXIF's 35 mm equivalent is given (the thin lens:
    # v = f·u/(u − f)): allowed for, the distance comes out as with the pinhole's focal
    # length; ignored, 5.6 % short, far beyond its spread.
    at_infinity = focal * (1 - 20.0 / pose.viewpoint.distance_mm)
    focused = estimate_pose(
        location, (800, 600), manifest.board, 640, 480, panel.dpi, 400.0,
        focal_px=at_infinity, lens_focal_mm=20.0,
    )  # fmt: skip
    assert focused.viewpoint.distance_mm == pytest.approx(pose.viewpoint.distance_mm, rel=1e-4)
    unfocused = estimate_pose(
        location, (800, 600), manifest.board, 640, 480, panel.dpi, 400.0, focal_px=at_infinity
    )
    assert abs(unfocused.viewpoint.distance_mm - 360.0) > 4 * unfocused.sigma_mm[2] + 10
    # Without the focal length a face-on photo cannot show the distance: nominal, and the
    # samples span every distance a 13–120 mm-equivalent camera would have stood at to
    # take this photo (D = 400 mm · f₃₅ / the f₃₅ that puts it at 400 mm).
    untold = estimate_pose(location, (800, 600), manifest.board, 640, 480, panel.dpi, 400.0)
    assert untold.focal_source == "nominal distance"
    assert untold.viewpoint.distance_mm == pytest.approx(400.0)
    nominal_35 = untold.focal_px * FRAME_35MM_DIAGONAL_MM / math.hypot(800, 600)
    low, high = FOCAL_35MM_PRIOR_MM
    distances = untold.samples[:, 2]
    assert distances.min() == pytest.approx(400.0 * low / nominal_35, rel=0.05)
    assert distances.max() == pytest.approx(400.0 * high / nominal_35, rel=0.05)


def test_confirming_a_good_calibration(small_true: DisplayProfile) -> None:
    # Patterns built from the true lens: the fine set's moiré has zero frequency. The
    # coarse set's fast fringe along y turns the homography's rotation error into an
    # f_x error; the consistency check now allows for it.
    manifest = design_patterns(small_true)
    frames = simulate_frames(
        manifest, small_true, CameraConfig(width=800, height=600), PanelOptics()
    )
    result = solve_lens(manifest, frames)
    fine = next(s for s in result.sets if s.name == "fine")
    assert math.hypot(*fine.frequency) < 1e-4
    pitch, angle, center = _errors(result, small_true)
    assert abs(pitch) <= 1e-5 and abs(angle) <= 1e-3 and abs(center) <= 5e-3
    assert result.viewpoint_source == "pose (distance assumed nominal), nominal"
    assert result.viewpoint.is_nominal


@pytest.mark.parametrize("distance", [250.0, 400.0])
def test_face_on_without_a_focal_length_is_uncertain_never_wrong(
    distance: float, small_template: DisplayProfile, small_true: DisplayProfile
) -> None:
    # Issue 12 §4: face-on, 250 mm for a nominal 400, no focal length: the photos are
    # those of 400 mm with a longer lens, and the solve assumed 400 mm with a σ (12 % in
    # 1/D) that did not cover it: pitch 5e-4 off at σ 1e-4, centre 0.047 at σ 0.055,
    # claimed with exit 0. Now the σ spans every distance a plausible camera allows.
    camera = CameraConfig(width=800, height=600, distance_mm=distance)
    manifest = design_patterns(small_template)
    frames = simulate_frames(manifest, small_true, camera, PanelOptics())
    result = solve_lens(manifest, frames)
    assert result.viewpoint_source.startswith("pose (distance assumed nominal)")
    pitch, angle, center = _errors(result, small_true)
    sd = result.uncertainty
    assert abs(pitch) * small_true.lens.pitch <= 3 * sd["pitch"]
    assert abs(center) <= 3 * sd["center"] and abs(angle) <= 3 * sd["angle_degrees"]
    # It does not claim the targets, and says why (the CLI exits 1 on this).
    over = result.over_targets()
    assert {"pitch", "center"} <= set(over)
    assert over["pitch"][0] > 1e-4  # relative σ, 10× the target or more
    assert "distance is unknown" in (result.uncertain_reason() or "")
    assert "uncertain: " in (result.to_profile(small_template).provenance.notes or "")
    if distance == 250.0:
        assert abs(pitch) > 1e-4 and abs(center) > 0.02  # the effect is real
        # With the focal length the distance is measured, and outside the trusted range.
        focal = camera_focal_px(camera, 640, 480, small_true.panel.dpi)
        with pytest.raises(CalibrationError, match="stood 250 mm away"):
            solve_lens(manifest, frames, camera_focal_px=focal)
    else:  # the nominal camera is right, and still cannot tell it is
        assert abs(pitch) <= 1e-5 and abs(center) <= 5e-3


@pytest.fixture(scope="module")
def aside(small_template: DisplayProfile, small_true: DisplayProfile):  # type: ignore[no-untyped-def]
    """The issue's camera: 350 mm away and 60 mm to the side (aimed at the centre)."""
    camera = CameraConfig(width=800, height=600, distance_mm=350.0, offset_mm=(60.0, 0.0))
    manifest = design_patterns(small_template)
    return camera, manifest, simulate_frames(manifest, small_true, camera, PanelOptics())


def test_camera_far_aside_untold_is_refused(aside, small_true: DisplayProfile) -> None:  # type: ignore[no-untyped-def]
    camera, manifest, frames = aside
    with pytest.raises(CalibrationError, match="outside the range") as caught:
        solve_lens(manifest, frames)
    assert "off the panel's normal" in str(caught.value)
    focal = camera_focal_px(camera, 640, 480, small_true.panel.dpi)
    with pytest.raises(CalibrationError, match="outside the range"):
        solve_lens(manifest, frames, camera_focal_px=focal)


def test_told_nominal_position_that_the_markers_contradict_is_refused(aside) -> None:  # type: ignore[no-untyped-def]
    _, manifest, frames = aside
    with pytest.raises(CalibrationError, match="markers put the camera at offset") as caught:
        solve_lens(manifest, frames, viewpoint=Viewpoint())
    assert "--camera-offset" in caught.value.hint


def _portrait_markers(truth: DisplayProfile, camera: CameraConfig):  # type: ignore[no-untyped-def]
    panel = truth.panel
    manifest = design_patterns(load_template("lkg-portrait"))
    image = simulate_capture(
        render_pattern(manifest, "markers"), truth, camera, PanelOptics(), name="markers"
    )
    period = LensPlane.from_params(manifest.params).period_x(panel.width)
    location = locate_panel(
        image, manifest.board, width=panel.width, height=panel.height, lens_period_px=period
    )
    return manifest, location, camera_focal_px(camera, panel.width, panel.height, panel.dpi)


def test_portrait_camera_aside_and_near_is_refused_or_located(
    real_calibrations: dict[str, DisplayProfile],
) -> None:
    # The camera on a real Portrait (120 mm wide): without a focal length the
    # distance is taken as nominal (401 mm), which the board's perspective contradicts
    # (350 ± 8 mm); with it, 60 mm aside is beyond a third of the width.
    truth = real_calibrations["LKG-PORT-05935"]
    panel = truth.panel
    assert nominal_distance_mm(panel.width, panel.height, panel.dpi) == pytest.approx(
        401.4, abs=0.1
    )
    camera = CameraConfig(width=1600, height=1200, distance_mm=350.0, offset_mm=(60.0, 0.0))
    manifest, location, focal = _portrait_markers(truth, camera)
    with pytest.raises(CalibrationError, match=r"perspective puts the camera about 3[45]\d"):
        _viewpoint_from_markers(manifest, location, (1600, 1200), None, None)
    with pytest.raises(CalibrationError, match="60 mm off the panel's normal"):
        _viewpoint_from_markers(manifest, location, (1600, 1200), None, focal)
    # Within the range, with the focal length: the position to about a millimetre.
    camera = CameraConfig(width=1600, height=1200, distance_mm=310.0, offset_mm=(-25.0, 15.0))
    manifest, location, focal = _portrait_markers(truth, camera)
    viewpoint, source, pose = _viewpoint_from_markers(manifest, location, (1600, 1200), None, focal)
    assert source == "pose (focal length given)"
    sx, sy, sd = pose.sigma_mm
    assert sd < 1.0 and sx < 2.0 and sy < 2.0
    assert viewpoint.distance_mm == pytest.approx(310.0, abs=4 * sd)
    assert viewpoint.offset_mm == pytest.approx((-25.0, 15.0), abs=4 * max(sx, sy))


def test_camera_within_range_with_its_focal_length_is_honest(
    small_template: DisplayProfile, small_true: DisplayProfile
) -> None:
    camera = CameraConfig(width=800, height=600, distance_mm=340.0, offset_mm=(12.0, 0.0))
    manifest = design_patterns(small_template)
    frames = simulate_frames(manifest, small_true, camera, PanelOptics())
    focal = camera_focal_px(camera, 640, 480, small_true.panel.dpi)
    result = solve_lens(manifest, frames, camera_focal_px=focal)
    assert result.viewpoint_source.startswith("pose (focal length given)")
    assert result.viewpoint.distance_mm == pytest.approx(340.0, abs=5.0)
    pitch, angle, center = _errors(result, small_true)
    sd = result.uncertainty
    # The distance is measured to ~1 mm: the pitch meets its target.
    assert abs(pitch) <= 1e-5
    assert abs(pitch) * small_true.lens.pitch <= 3 * sd["pitch"]
    assert abs(angle) <= 3 * sd["angle_degrees"]
    # The offset is known only to ~13 mm on this 50-mm panel: the centre's σ says so.
    assert abs(center) <= 3 * sd["center"]
    assert result.viewpoint_uncertainty["center"] > 0.01
    report = result.to_dict()["viewpoint"]
    assert report["source"] == result.viewpoint_source and len(report["sigma_mm"]) == 3
