"""Solving the lens from simulated captures: accuracy, model choice, uncertainty, profile out.

Accuracy targets (issue 5): pitch relative error ≤ 1e-5, lens angle within 0.001°,
center within 0.5 % of a lens period, on nominal captures (camera at the nominal
position) with realistic noise. Real panels are simulated at their native resolution;
the camera is reduced from 12 MP (same math, fewer pixels).
"""

from __future__ import annotations

import numpy as np
import pytest

from calibration.camera import CameraConfig, PanelOptics
from calibration.patterns import design_patterns
from calibration.simulate import simulate_frames
from calibration.solve import solve_lens
from calibration.viewpoint import Viewpoint
from lfd.profiles import DisplayProfile, load_template


def _errors(result, truth: DisplayProfile) -> tuple[float, float, float]:  # type: ignore[no-untyped-def]
    est, lens = result.estimate, truth.lens
    center = (est.center - lens.center + 0.5) % 1.0 - 0.5
    return est.pitch / lens.pitch - 1, est.angle_degrees - lens.angle_degrees, center


def _assert_within_targets(result, truth: DisplayProfile) -> None:  # type: ignore[no-untyped-def]
    pitch, angle, center = _errors(result, truth)
    assert abs(pitch) <= 1e-5, f"pitch relative error {pitch:.2e}"
    assert abs(angle) <= 1e-3, f"angle error {angle:.2e}°"
    assert abs(center) <= 5e-3, f"center error {center:.2e} periods"


def _solve_from(assumed: DisplayProfile, truth: DisplayProfile, camera: CameraConfig, **kw):  # type: ignore[no-untyped-def]
    manifest = design_patterns(assumed)
    frames = simulate_frames(manifest, truth, camera, kw.pop("optics", PanelOptics()))
    return manifest, frames, solve_lens(manifest, frames, **kw)


def test_small_panel_within_targets_and_honest(
    small_template: DisplayProfile, small_true: DisplayProfile
) -> None:
    # The camera's position told (nominal): the measurement's own σ, without the spread of
    # a position estimated from the markers (tests/calibration/test_pose.py).
    _, _, result = _solve_from(
        small_template, small_true, CameraConfig(width=800, height=600), viewpoint=Viewpoint()
    )
    _assert_within_targets(result, small_true)
    assert result.converged and result.model == "global"
    assert all(s.used for s in result.sets)
    # The reported 1σ covers the actual error (within 4σ). It is conservative here: 24
    # board corners on this small panel bound the homography's scale only to ~1e-3.
    pitch, angle, center = _errors(result, small_true)
    sd = result.uncertainty
    assert abs(pitch) * small_true.lens.pitch < 4 * sd["pitch"] < 2e-4 * small_true.lens.pitch
    assert abs(angle) < 4 * sd["angle_degrees"] < 1e-2
    assert abs(center) < 4 * sd["center"] < 0.02
    assert result.rms < 0.01


def test_portrait_from_the_template(real_calibrations: dict[str, DisplayProfile]) -> None:
    truth = real_calibrations["LKG-PORT-05935"]
    camera = CameraConfig(width=1600, height=1200)  # 2 MP: lens period ≈ 2.9 camera px
    _, _, result = _solve_from(load_template("lkg-portrait"), truth, camera)
    _assert_within_targets(result, truth)
    assert result.model == "global"


@pytest.mark.slow
def test_16in_gen3_cells_from_the_template(real_calibrations: dict[str, DisplayProfile]) -> None:
    # 3840×2160 with Gen3 subpixel cells and invView 0.
    truth = real_calibrations["LKG-J00133"]
    camera = CameraConfig(width=1600, height=1200)
    _, _, result = _solve_from(load_template("lkg-16-gen3-landscape"), truth, camera)
    _assert_within_targets(result, truth)


@pytest.mark.slow
def test_8in9_coarse_to_fine_from_a_template_with_the_wrong_slant_sign(
    real_calibrations: dict[str, DisplayProfile],
) -> None:
    # The 8.9" template's slope is +5.48, the unit's −5.48 (and the pitch 4.7 % off): the
    # coarse set still measures the slant, and a second pass from that estimate meets
    # the targets.
    truth = real_calibrations["LKG-2K-04409"]
    template = load_template("lkg-8.9-gen1")
    assert template.lens.slope > 0 > truth.lens.slope
    camera = CameraConfig(width=1600, height=1200)
    _, _, first = _solve_from(template, truth, camera)
    assert first.estimate.slope < 0
    assert abs(_errors(first, truth)[0]) < 1e-4
    _, _, second = _solve_from(first.to_profile(template), truth, camera)
    _assert_within_targets(second, truth)


def test_deformed_lens_chooses_the_richer_model(
    small_template: DisplayProfile, small_true: DisplayProfile
) -> None:
    deformation = (0.03, -0.01, -0.02)  # lens periods at the panel's edges
    optics = PanelOptics(deformation=deformation)
    _, _, result = _solve_from(
        small_template, small_true, CameraConfig(width=800, height=600), optics=optics
    )
    assert result.model == "quadratic", result.model_reason
    assert "F-test" in result.model_reason
    assert result.deformation == pytest.approx(deformation, abs=2e-3)
    fits = {m.name: m for m in result.models}
    assert fits["quadratic"].rms < 0.5 * fits["global"].rms
    # The tangent lens at the centre is still the true one.
    _assert_within_targets(result, small_true)


def test_sideways_camera_with_known_position(
    small_template: DisplayProfile, small_true: DisplayProfile
) -> None:
    camera = CameraConfig(width=800, height=600, offset_mm=(25.0, 0.0))
    manifest = design_patterns(small_template)
    frames = simulate_frames(manifest, small_true, camera, PanelOptics())
    told = solve_lens(manifest, frames, viewpoint=Viewpoint(offset_mm=(25.0, 0.0)))
    _assert_within_targets(told, small_true)
    # Telling the nominal position instead misplaces the centre by the view shift (25 mm
    # is under 4σ of what the markers' pose can tell on this 50-mm panel, so it passes).
    naive = solve_lens(manifest, frames, viewpoint=Viewpoint())
    assert abs(_errors(naive, small_true)[2]) > 0.05
    # Untold, the position comes from the markers, and the centre's σ covers its spread.
    estimated = solve_lens(manifest, frames)
    assert estimated.viewpoint_source == "pose (distance assumed nominal)"
    assert estimated.viewpoint.offset_mm[0] == pytest.approx(25.0, abs=3 * 13.0)
    assert abs(_errors(estimated, small_true)[2]) < 3 * estimated.uncertainty["center"]


def test_result_becomes_a_profile_with_provenance(
    small_template: DisplayProfile, small_true: DisplayProfile
) -> None:
    _, _, result = _solve_from(small_template, small_true, CameraConfig(width=800, height=600))
    profile = result.to_profile(small_template, origin="captures/", serial="LKG-TEST-1")
    assert profile.identity.serial == "LKG-TEST-1"
    assert profile.lens.pitch == result.estimate.pitch
    assert profile.lens.slope == result.estimate.slope
    assert profile.provenance.source == "camera-calibration" and not profile.provenance.nominal
    assert set(profile.provenance.uncertainty) >= {"pitch", "slope", "center", "angle_degrees"}
    assert profile.provenance.residuals["rms_lens_periods"] == result.rms
    assert "model global" in (profile.provenance.method or "")
    report = result.to_dict()
    assert report["model"] == "global" and len(report["sets"]) == 3
    assert np.isfinite(report["estimate"]["pitch"])
