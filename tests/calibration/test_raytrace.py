"""The ray-traced camera (calibration/raytrace.py): its optics, and the solver against it.

The project's simulator shares the solver's phase model; this camera traces rays through
cylindrical lenslets with refraction instead, so it is an independent check (issue 12 §4).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from calibration.camera import CameraConfig
from calibration.patterns import design_patterns
from calibration.raytrace import RayTracedCamera
from calibration.solve import solve_lens
from calibration.viewpoint import Viewpoint
from lfd.errors import CalibrationError, InputError
from lfd.profiles import DisplayProfile


@pytest.fixture(scope="module")
def traced(small_true: DisplayProfile) -> RayTracedCamera:
    # White reaches 0.2 of the full well on average; a lenticule shows one colour's
    # stripe, so a camera channel reads up to 3× that.
    camera = CameraConfig(width=800, height=600, exposure=0.2)
    return RayTracedCamera(small_true, camera, samples=2)


def test_rays_obey_snell_and_the_nodal_point(traced: RayTracedCamera) -> None:
    rng = np.random.default_rng(7)
    n = traced.refractive_index
    origin = np.array([300.0, 200.0, -4000.0])
    targets = np.column_stack(
        [rng.uniform(50, 590, 500), rng.uniform(50, 430, 500), np.full(500, -traced.thickness)]
    )
    d = targets - origin
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    land, valid = traced._land(origin, d)
    assert valid.mean() > 0.99
    assert np.allclose(land[valid, 2], 0.0)
    # Snell: the refracted direction (hit → landing) and the incident one make angles with
    # the surface normal whose sines are in the ratio 1/n; recompute the hit independently.
    g = traced.lens_frequency
    g_norm = np.linalg.norm(g)
    z_c = -traced.thickness + traced.radius
    for i in np.flatnonzero(valid)[:50]:
        # Bisection along the ray for the lenslet surface, between the apex plane (in
        # front of it) and the plane of the centres of curvature (inside the glass).
        phase = lambda p: p[:2] @ g + traced.lens_phase0  # noqa: E731
        lo = (-traced.thickness - 1e-9 - origin[2]) / d[i, 2]
        hi = (z_c - origin[2]) / d[i, 2]
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            p = origin + mid * d[i]
            k = np.rint(phase(p))
            across = (phase(p) - k) / g_norm
            inside = across**2 + (p[2] - z_c) ** 2 <= traced.radius**2
            hi, lo = (mid, lo) if inside else (hi, mid)
        hit = origin + hi * d[i]
        k = np.rint(phase(hit))
        normal = np.append(g / g_norm * (phase(hit) - k) / g_norm, hit[2] - z_c) / traced.radius
        out = land[i] - hit
        out /= np.linalg.norm(out)
        sin_i = np.linalg.norm(np.cross(d[i], normal))
        sin_t = np.linalg.norm(np.cross(out, normal))
        assert sin_i == pytest.approx(n * sin_t, rel=1e-6, abs=1e-9)
        # Coplanar: incident, normal and refracted rays lie in one plane.
        assert abs(np.dot(np.cross(d[i], normal), out)) < 1e-6
    # A ray aimed at a lenslet's axis of curvature meets its face at normal incidence in
    # the cross-section, so across the lenticule it goes on undeviated (the nodal line of
    # one cylindrical refracting surface); along the axis it is refracted.
    start = np.array([320.0, 240.0])
    apex_phase = np.round(start @ g + traced.lens_phase0)
    foot = start + (apex_phase - (start @ g + traced.lens_phase0)) * g / g_norm**2
    centre = np.append(foot, z_c)
    ray = centre - origin
    ray /= np.linalg.norm(ray)
    (landed,), _ = traced._land(origin, ray[None])
    expected = centre + ray * (0.0 - z_c) / ray[2]
    assert (landed - expected)[:2] @ (g / g_norm) == pytest.approx(0.0, abs=1e-9)
    along = np.array([-g[1], g[0]]) / g_norm
    assert abs((landed - expected)[:2] @ along) > 1e-3


def test_solver_against_the_ray_traced_camera(
    traced: RayTracedCamera, small_template: DisplayProfile, small_true: DisplayProfile
) -> None:
    manifest = design_patterns(small_template)
    frames = traced.frames(manifest)
    result = solve_lens(manifest, frames, viewpoint=Viewpoint())
    pitch, slope, centre = traced.effective_lens()
    angle = math.degrees(math.atan(1.0 / slope))
    # The lenslets' aberrations move what the nominal viewer sees away from the paraxial
    # sheet built from the profile (by ~5e-5 in pitch here): that is what a calibration
    # must find, and the solver finds it within the targets.
    assert abs(pitch / small_true.lens.pitch - 1) > 1e-5
    est = result.estimate
    assert abs(est.pitch / pitch - 1) <= 1e-5
    assert abs(est.angle_degrees - angle) <= 1e-3
    assert abs((est.center - centre + 0.5) % 1.0 - 0.5) <= 5e-3
    # Against the paraxial profile instead, the pitch would miss its target.
    assert abs(est.pitch / small_true.lens.pitch - 1) > 1e-5


def test_ray_traced_camera_refusals(small_true: DisplayProfile) -> None:
    camera = CameraConfig(width=64, height=48)
    with pytest.raises(InputError, match="refractive index"):
        RayTracedCamera(small_true, camera, refractive_index=1.0)
    # n = 1.2: lenslets of radius 0.2·gap cannot span a lenticule.
    with pytest.raises(InputError, match="cannot span a lenticule"):
        RayTracedCamera(small_true, camera, refractive_index=1.2)
    traced = RayTracedCamera(small_true, camera, samples=1)
    with pytest.raises(InputError, match="pattern is"):
        traced.photograph(np.zeros((10, 10, 3), np.uint8))
    # A saturating exposure is the solver's to refuse, not a wrong answer.
    bright = RayTracedCamera(small_true, CameraConfig(width=800, height=600), samples=1)
    manifest = design_patterns(small_true)
    with pytest.raises(CalibrationError, match="saturated"):
        solve_lens(manifest, bright.frames(manifest), viewpoint=Viewpoint())
