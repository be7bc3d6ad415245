"""Patterns follow their equation and manifest; the simulator's physics does what it says."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from calibration.camera import CameraConfig, PanelOptics, camera_homography
from calibration.markers import locate_panel
from calibration.patterns import (
    MANIFEST_NAME,
    PatternManifest,
    design_patterns,
    render_pattern,
    write_patterns,
)
from calibration.phase import LensPlane, subpixel_z
from calibration.simulate import LensResponse, photograph, simulate_captures
from calibration.transfer import decode
from calibration.viewpoint import Viewpoint
from conversion.imageio import read_image
from lfd.errors import InputError
from lfd.profiles import DisplayProfile
from lfd.profiles.render import render_parameters


def test_fringe_pattern_is_equation_1(small_template: DisplayProfile) -> None:
    manifest = design_patterns(small_template, steps=4)
    assert manifest.names()[:3] == ("black", "white", "markers")
    assert [s.name for s in manifest.sets] == ["coarse", "fine", "fine2"]
    fine = manifest.fringe_set("fine")
    assert fine.assumed == LensPlane.from_profile(small_template)
    assert manifest.fringe_set("coarse").assumed.q == 0.0
    image = render_pattern(manifest, "fine-1")
    z = subpixel_z(render_parameters(small_template), fine.assumed)
    light = 0.5 + 0.5 * np.cos(2 * np.pi * z + np.pi / 2)
    expected = np.rint(255 * light ** (1 / 2.2))
    assert np.abs(image.astype(float) - expected).max() <= 1.0
    with pytest.raises(InputError, match="no pattern named 'fine-9'"):
        render_pattern(manifest, "fine-9")


def test_manifest_round_trip_and_files(tmp_path: Path, small_template: DisplayProfile) -> None:
    manifest = write_patterns(small_template, tmp_path, steps=3)
    data = json.loads((tmp_path / MANIFEST_NAME).read_text())
    assert data["format"] == "lfd-calibration-patterns"
    assert [p["name"] for p in data["patterns"]] == list(manifest.names())
    fine = next(s for s in data["sets"] if s["name"] == "fine")
    assert fine["lens"]["pitch"] == pytest.approx(small_template.lens.pitch)
    again = PatternManifest.read(tmp_path)
    assert again.sets == manifest.sets and again.board == manifest.board
    assert again.profile.lens == small_template.lens
    for name in manifest.names():
        assert read_image(tmp_path / f"{name}.png").shape == (480, 640, 3)
    data["version"] = 99
    (tmp_path / MANIFEST_NAME).write_text(json.dumps(data))
    with pytest.raises(InputError, match="version 99 is not supported"):
        PatternManifest.read(tmp_path)


def test_markers_locate_an_undistorted_panel(small_template: DisplayProfile) -> None:
    manifest = design_patterns(small_template)
    image = render_pattern(manifest, "markers")
    location = locate_panel(image, manifest.board, width=640, height=480)
    assert location.corners_found == location.corners_expected
    np.testing.assert_allclose(location.homography, np.eye(3), atol=2e-3)


def _response(profile: DisplayProfile, **optics: object) -> LensResponse:
    return LensResponse.build(profile, PanelOptics(**optics), Viewpoint())  # type: ignore[arg-type]


def test_nominal_viewer_sees_phase_half(make_small_profile) -> None:  # type: ignore[no-untyped-def]
    # A ~6 px lens: a channel's subpixels sample its phase every ~0.16 period.
    profile = make_small_profile({"pitch": 52.56, "slope": -7.14, "center": 0.47})
    # Light only the subpixels near phase 0.5 (the middle view): every lenticule is bright;
    # light only those far from it: the nominal viewer sees (almost) black.
    z = subpixel_z(render_parameters(profile))
    f = z - np.floor(z)
    response = _response(profile, black_level=0.0, crosstalk_sigma=0.05)
    middle = response.radiance(np.where(np.abs(f - 0.5) < 0.2, 255, 0).astype(np.uint8))
    edge = response.radiance(np.where(np.abs(f - 0.5) > 0.3, 255, 0).astype(np.uint8))
    assert middle[:, 20:-20].min() > 0.9
    assert edge[:, 20:-20].max() < 0.05
    # A flat field stays flat, at the panel's tone curve.
    grey = response.radiance(np.full((480, 640, 3), 128, np.uint8))
    assert np.ptp(grey) == 0 and grey[0, 0, 0] == pytest.approx(
        decode(np.array(128 / 255), "gamma:2.2")
    )


def test_sideways_camera_sees_another_view(small_true: DisplayProfile) -> None:
    z = subpixel_z(render_parameters(small_true))
    f = z - np.floor(z)
    pattern = np.rint(255 * f).astype(np.uint8)  # light rises with the phase
    optics = PanelOptics(black_level=0.0, gamma="linear", crosstalk_sigma=0.02)
    centre = LensResponse.build(small_true, optics, Viewpoint()).radiance(pattern)
    right = LensResponse.build(small_true, optics, Viewpoint(offset_mm=(60.0, 0))).radiance(pattern)
    assert np.median(centre) == pytest.approx(0.5, abs=0.03)
    # Rays cross: a camera to the right sees smaller z (a higher view with inv_view).
    assert np.median(right) < np.median(centre) - 0.1


def test_camera_noise_saturation_and_jpeg(small_true: DisplayProfile, tmp_path: Path) -> None:
    radiance = np.full((480, 640, 3), 0.5, np.float32)
    camera = CameraConfig(width=320, height=240, vignetting=0.0, blur_sigma_px=0.0,
                          curve="linear", exposure=0.8, full_well_e=10000.0, read_noise_e=0.0)  # fmt: skip
    homography = camera_homography(camera, 640, 480, 324.0, 400.0)
    photo = photograph(radiance, homography, camera, seed_key="x").astype(float)
    inside = photo[100:140, 140:180]
    # Mean 0.4 of full scale; shot noise σ = √(4000 e⁻) = 63 e⁻ = 1.6 codes.
    assert inside.mean() == pytest.approx(0.4 * 255, abs=0.3)
    assert inside.std() == pytest.approx(np.sqrt(4000) / 10000 * 255, rel=0.15)
    assert photo[0, 0].max() == 0  # outside the panel: dark
    again = photograph(radiance, homography, camera, seed_key="x")
    assert np.array_equal(again, photo.astype(np.uint8))
    bright = photograph(radiance, homography, camera.with_options(["exposure=3.0"]))
    assert bright[100:140, 140:180].min() == 255
    manifest_dir = tmp_path / "patterns"
    write_patterns(small_true, manifest_dir)
    truth = simulate_captures(
        small_true,
        manifest_dir,
        tmp_path / "captures",
        CameraConfig(width=400, height=300, jpeg_quality=80),
    )
    assert all(name.endswith(".jpg") for name in truth.files)
    saved = json.loads((tmp_path / "captures" / "truth.json").read_text())
    assert saved["lens"]["pitch"] == small_true.lens.pitch
    assert read_image(tmp_path / "captures" / "fine-0.jpg").shape == (300, 400, 3)
