"""Off-axis viewpoints (the seen phase near a lenticule edge) and marker tolerance.

Regressions of the sweep benchmark (docs/benchmarks.md, "Calibration"): with the camera
100 mm sideways (told to the solver) the centre came back 5.5e-3 periods off, 3.7σ of
its own σ, without an error; and the marker fit failed at 2 camera px per panel px.
"""

from __future__ import annotations

import numpy as np
import pytest

from calibration.camera import CameraConfig, PanelOptics, camera_homography, camera_viewpoint
from calibration.markers import corner_tolerance_px, locate_panel
from calibration.patterns import design_patterns, render_pattern
from calibration.phase import LensPlane
from calibration.simulate import simulate_capture, simulate_frames
from calibration.solve import solve_lens
from calibration.viewpoint import (
    Viewpoint,
    edge_distance,
    edge_margin,
    offset_limit_mm,
    seen_phase_coefficients,
)
from lfd.errors import CalibrationError
from lfd.profiles import DisplayProfile


def _coefficients(profile: DisplayProfile, viewpoint: Viewpoint) -> tuple[float, float, float]:
    panel = profile.panel
    return seen_phase_coefficients(
        LensPlane.from_profile(profile), panel.width, panel.height, panel.dpi,
        profile.viewing.view_cone, viewpoint,
    )  # fmt: skip


def test_edge_distance_and_limit(small_true: DisplayProfile) -> None:
    panel = small_true.panel
    plane = LensPlane.from_profile(small_true)
    assert edge_distance(_coefficients(small_true, Viewpoint()), 640, 480) == pytest.approx(0.5)
    # 100 mm sideways: the seen phase is 0.157 periods from an edge, inside the margin
    # (half a pixel of phase, 0.16, plus 0.02).
    near = edge_distance(_coefficients(small_true, Viewpoint((100.0, 0.0))), 640, 480)
    assert near == pytest.approx(0.157, abs=2e-3)
    assert near < edge_margin(plane, 640) == pytest.approx(0.5 * plane.p / 640 + 0.02)
    limit = offset_limit_mm(
        plane, 640, 480, panel.dpi, small_true.viewing.view_cone, Viewpoint((100.0, 0.0))
    )
    assert 80 <= limit < 100
    # A distance whose ramp crosses an edge on the panel has no safe offset at all.
    assert edge_distance((0.9, 1e-3, 0.0), 640, 480) == 0.0


def test_camera_near_the_view_cone_edge_raises_with_a_hint(
    small_template: DisplayProfile, small_true: DisplayProfile
) -> None:
    # The case the sweep benchmark found (offset 100 mm, told to the solver).
    camera = CameraConfig(width=800, height=600, offset_mm=(100.0, 0.0))
    manifest = design_patterns(small_template)
    frames = simulate_frames(manifest, small_true, camera, PanelOptics())
    with pytest.raises(CalibrationError, match="lenticule edge") as caught:
        solve_lens(manifest, frames, viewpoint=camera_viewpoint(camera))
    assert "normal through its centre" in caught.value.hint
    assert "within 9" in caught.value.hint  # "... or within 93 mm of it at this distance"


def test_camera_one_view_cone_over_is_within_targets(
    small_template: DisplayProfile, small_true: DisplayProfile
) -> None:
    # 200 mm sideways lands in the next view cone, 0.187 periods from an edge: outside
    # the margin, and the centre is right within its reported uncertainty.
    camera = CameraConfig(width=800, height=600, offset_mm=(200.0, 0.0))
    manifest = design_patterns(small_template)
    frames = simulate_frames(manifest, small_true, camera, PanelOptics())
    result = solve_lens(manifest, frames, viewpoint=camera_viewpoint(camera))
    error = (result.estimate.center - small_true.lens.center + 0.5) % 1.0 - 0.5
    assert abs(error) <= 5e-3
    assert abs(error) <= 3 * result.uncertainty["center"]


def test_corner_tolerance_scales_with_magnification() -> None:
    assert corner_tolerance_px(0.5, 3.1) == 1.0
    assert corner_tolerance_px(2.0, 3.1) == pytest.approx(3.1)
    assert corner_tolerance_px(4.0, 3.1) == pytest.approx(2 * corner_tolerance_px(2.0, 3.1))


def test_markers_found_at_two_camera_px_per_panel_px(
    small_template: DisplayProfile, small_true: DisplayProfile
) -> None:
    # A 1600-px camera on the 640×480 panel: 2 camera px per panel px. The lens moves
    # corners by ~0.7 panel px RMS (1.45 camera px), beyond the old fixed 1/2-px limits.
    camera = CameraConfig(width=1600, height=1200)
    manifest = design_patterns(small_template)
    image = simulate_capture(
        render_pattern(manifest, "markers"), small_true, camera, PanelOptics(), name="markers"
    )
    period = LensPlane.from_profile(small_template).period_x(640)
    location = locate_panel(image, manifest.board, width=640, height=480, lens_period_px=period)
    assert location.scale == pytest.approx(2.0, rel=0.02)
    assert location.corners_found >= 20
    assert location.reprojection_rms < 2 * corner_tolerance_px(location.scale, period)
    truth = camera_homography(camera, 640, 480, small_true.panel.dpi)
    points = np.array([[[100.0, 100.0], [540.0, 380.0], [320.0, 240.0]]])
    import cv2

    moved = cv2.perspectiveTransform(points, location.homography) - cv2.perspectiveTransform(
        points, truth
    )
    # Within ~1.5 panel px (the lens's shift of the board plus quantisation), in camera px.
    assert np.abs(moved).max() < 1.5 * location.scale
