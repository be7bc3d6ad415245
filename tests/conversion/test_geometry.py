"""Geometry: point cloud (EYE3 eq. 1–3), off-axis rig (eq. 4–6), depth budget."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conversion.geometry import (
    OffAxisCamera,
    camera_rig,
    depth_budget,
    disparity_from_metric,
    disparity_from_normalised,
    normalised_depth_to_z,
    point_cloud,
    project_points,
    view_shifts,
)
from lfd.errors import InputError


def test_point_cloud_projects_back_to_the_pixel_centres() -> None:
    rng = np.random.default_rng(0)
    z = rng.uniform(0.5, 2.0, (7, 9))
    (camera,) = camera_rig(1, 40.0, 9, 7)
    u, v = project_points(point_cloud(z, camera.fx), camera)
    np.testing.assert_allclose(u, np.arange(9)[None, :] + 0.5 + 0 * z, atol=1e-12)
    np.testing.assert_allclose(v, np.arange(7)[:, None] + 0.5 + 0 * z, atol=1e-12)


def test_rig_angles_offsets_and_principal_points() -> None:
    cameras = camera_rig(5, 40.0, 200, 100, fov_x=50.0, focal_distance=2.0)
    thetas = [c.theta for c in cameras]
    np.testing.assert_allclose(thetas, np.radians(np.linspace(-20, 20, 5)))
    half_fov = math.tan(math.radians(25))
    for camera in cameras:
        assert camera.x == pytest.approx(2.0 * math.tan(camera.theta))  # eq. 5
        assert camera.cx == pytest.approx((1 + math.tan(camera.theta) / half_fov) * 100)  # eq. 6
        assert camera.fx == pytest.approx(200 / (2 * half_fov))
    assert camera_rig(1, 40.0, 10, 10)[0].theta == 0.0


def test_all_views_meet_at_the_focal_plane() -> None:
    # The focal-plane centre is at every view's centre, and focal-plane points never move.
    cameras = camera_rig(7, 50.0, 64, 48, focal_distance=1.5)
    rng = np.random.default_rng(1)
    points = np.column_stack(
        [rng.uniform(-0.5, 0.5, 20), rng.uniform(-0.4, 0.4, 20), np.full(20, 1.5)]
    )
    reference = project_points(points, cameras[3])
    for camera in cameras:
        u, v = project_points(np.array([[0.0, 0.0, 1.5]]), camera)
        assert u[0] == pytest.approx(32.0) and v[0] == pytest.approx(24.0)
        np.testing.assert_allclose(project_points(points, camera)[0], reference[0], atol=1e-9)


def test_full_projection_is_the_per_row_warp() -> None:
    # u_i = u − p·d with d = fx(1/Z − 1/D), p = x_cam; v unchanged (eq. 1–6).
    rng = np.random.default_rng(2)
    z = rng.uniform(0.4, 3.0, (6, 11))
    for camera in camera_rig(6, 45.0, 11, 6, fov_x=60.0, focal_distance=1.2):
        points = point_cloud(z, camera.fx)
        u, v = project_points(points, camera)
        d = disparity_from_metric(z, camera.fx, 1.2).astype(np.float64)
        expected = np.arange(11)[None, :] + 0.5 + view_shifts(d, camera.x)
        np.testing.assert_allclose(u, expected, atol=1e-4)
        np.testing.assert_allclose(v, np.arange(6)[:, None] + 0.5 + 0 * z, atol=1e-12)


def test_normalised_depth_maps_to_the_range_eq3() -> None:
    z = normalised_depth_to_z(np.array([0.0, 0.5, 1.0]), 0.8, 0.4)
    np.testing.assert_allclose(z, [1.2, 1.0, 0.8])
    with pytest.raises(InputError, match="z_max"):
        normalised_depth_to_z([0.5], 1.0, 0.0)


def test_depth_budget_is_symmetric_and_sized_by_the_display() -> None:
    budget = depth_budget(40.0, 48, 1536 / 324, 420)
    z_far = budget.z_near + budget.z_max
    assert 1 / budget.z_near - 1 == pytest.approx(budget.extent)
    assert 1 - 1 / z_far == pytest.approx(budget.extent)
    # The nearest point moves about 2 view pixels between adjacent views (the default).
    cameras = camera_rig(48, 40.0, 420, 560)
    d_near = disparity_from_metric(np.array([budget.z_near]), cameras[0].fx, 1.0)[0]
    steps = np.diff([c.x for c in cameras]) * d_near
    assert steps.min() == pytest.approx(2.0, rel=0.1)
    assert steps.mean() == pytest.approx(2.0, rel=0.1)
    # Depthiness scales it; zero is flat; more views or a wider cone change the range.
    assert depth_budget(40.0, 48, 4.74, 420, depthiness=0.5).extent == pytest.approx(
        budget.extent / 2
    )
    assert depth_budget(40.0, 48, 4.74, 420, depthiness=0.0).extent == 0.0
    with pytest.raises(InputError, match="depthiness"):
        depth_budget(40.0, 48, 4.74, 420, depthiness=-1.0)


def test_shift_range_does_not_depend_on_the_assumed_fov() -> None:
    shifts = []
    for fov in (30.0, 50.0, 70.0):
        budget = depth_budget(40.0, 9, 4.74, 420, fov_x=fov)
        cameras = camera_rig(9, 40.0, 420, 560, fov_x=fov)
        d = disparity_from_normalised(np.array([[0.0, 0.3, 1.0]]), budget, cameras[0].fx)
        shifts.append(view_shifts(d, cameras[-1].x))
    for other in shifts[1:]:
        np.testing.assert_allclose(other[:, [0, 2]], shifts[0][:, [0, 2]], rtol=1e-5)
    assert shifts[0][0, 1] != pytest.approx(shifts[2][0, 1])  # perspective spacing differs


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ((0, 40.0, 10, 10), "view count"),
        ((3, 180.0, 10, 10), "view cone"),
        ((3, 40.0, 0, 10), "size"),
    ],
)
def test_rig_rejects_bad_arguments(args: tuple, message: str) -> None:
    with pytest.raises(InputError, match=message):
        camera_rig(*args)


def test_point_cloud_rejects_bad_depth() -> None:
    with pytest.raises(InputError, match="positive"):
        point_cloud(np.array([[1.0, -1.0]]), 10.0)
    assert isinstance(camera_rig(2, 10.0, 4, 4)[0], OffAxisCamera)
