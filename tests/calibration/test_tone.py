"""Tone response: ramps photographed by the simulator, solved per channel, verified in ΔE00."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from calibration.camera import CameraConfig, PanelOptics
from calibration.camera_response import CameraResponse, recover_camera_response
from calibration.tone import (
    solve_tone,
    solve_tone_from_folders,
    tone_to_profile,
    verify_tone,
    write_tone_cube,
)
from calibration.tone_patterns import (
    ToneManifest,
    design_tone_patterns,
    simulate_tone_captures,
    simulate_tone_frames,
    write_tone_patterns,
)
from lfd.errors import CalibrationError, InputError
from lfd.profiles import DisplayProfile
from lfd.profiles.model import ChannelTone, ToneResponse

#: Reduced from 12 MP: the flat frames are averaged over ~1600 boxes either way.
CAMERA = CameraConfig(width=800, height=600)


@pytest.fixture(scope="module")
def manifest(small_true: DisplayProfile) -> ToneManifest:
    return design_tone_patterns(small_true, levels=10, brackets=())


@pytest.fixture(scope="module")
def nominal(manifest: ToneManifest, small_true: DisplayProfile) -> dict[str, Any]:
    """A gamma 2.2 panel (the simulator's default) photographed by an sRGB camera."""
    return simulate_tone_frames(manifest, small_true, CAMERA, PanelOptics())


def test_gamma_within_0_01_on_a_nominal_capture_and_verified(
    manifest: ToneManifest, nominal: dict[str, Any], small_true: DisplayProfile, tmp_path: Path
) -> None:
    result = solve_tone(manifest, nominal)
    for name, fit in result.channels.items():
        assert fit.model == "gamma", fit.reason
        assert fit.gamma == pytest.approx(2.2, abs=0.01), name
        assert 0 < fit.gamma_sigma < 0.01
        assert fit.gamma50 == pytest.approx(2.2, abs=0.01)
    tone = result.tone_response()
    check = manifest.with_compensation(tone, "srgb")
    frames = simulate_tone_frames(check, small_true, CAMERA, PanelOptics())
    verification = verify_tone(check, frames)
    assert verification.passed
    assert verification.mean <= 1.0 and verification.max <= 3.0
    assert "tone-grey-255" in verification.delta_e and "tone-red-255" not in verification.delta_e
    profile = tone_to_profile(small_true, result, verification, origin="sim")
    assert profile.colour is not None and profile.colour.red.gamma == pytest.approx(2.2, abs=0.01)
    assert profile.colour.delta_e_max == pytest.approx(verification.max, abs=1e-4)
    assert "tone: camera ramps" in (profile.provenance.method or "")
    assert "tone_gamma_red" in profile.provenance.uncertainty
    assert profile.lens == small_true.lens
    # The .cube holds the compensation (sRGB-encoded input -> panel code) as a LUT3x1D.
    import colour

    cube = write_tone_cube(profile.colour, tmp_path / "panel.cube", size=64)
    lut = colour.io.read_LUT(str(cube))
    assert isinstance(lut, colour.LUT3x1D) and lut.table.shape == (64, 3)
    x = np.linspace(0, 1, 64)
    srgb = np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4)
    assert np.allclose(lut.table[:, 0], srgb ** (1 / profile.colour.red.gamma), atol=1e-6)


def test_a_panel_that_is_not_a_gamma_gets_a_lut(
    manifest: ToneManifest, small_true: DisplayProfile
) -> None:
    optics = PanelOptics(gamma="srgb")  # the sRGB curve's linear toe is not a power law
    frames = simulate_tone_frames(manifest, small_true, CAMERA, optics)
    result = solve_tone(manifest, frames)
    for fit in result.channels.values():
        assert fit.model == "lut" and "LUT" in fit.reason
        assert fit.lut is not None and len(fit.lut) == 256
        assert fit.gamma_delta_e > 0.5
    tone = result.tone_response()
    assert tone.red.lut is not None
    check = manifest.with_compensation(tone, "srgb")
    verified = verify_tone(check, simulate_tone_frames(check, small_true, CAMERA, optics))
    assert verified.passed, verified.to_dict()
    # The best gamma alone would not do: its verification misses by more.
    only_gamma = ToneResponse(
        **{c: ChannelTone(gamma=result.channels[c].gamma) for c in ("red", "green", "blue")}
    )
    check = manifest.with_compensation(only_gamma, "srgb")
    worse = verify_tone(check, simulate_tone_frames(check, small_true, CAMERA, optics))
    assert worse.max > 2 * verified.max and worse.max > 1.0


def test_channels_with_different_curves(small_true: DisplayProfile) -> None:
    manifest = design_tone_patterns(small_true, levels=8, brackets=())
    truth = np.array([2.0, 2.2, 2.6])
    frames = simulate_tone_frames(
        manifest, small_true, CAMERA, PanelOptics(), panel_light=lambda v: v**truth
    )
    result = solve_tone(manifest, frames)
    for name, gamma in zip(("red", "green", "blue"), truth, strict=True):
        assert result.channels[name].gamma == pytest.approx(gamma, abs=0.01)
        assert result.channels[name].model == "gamma"


@pytest.mark.slow
def test_unknown_camera_curve_recovered_from_brackets(small_true: DisplayProfile) -> None:
    manifest = design_tone_patterns(small_true, levels=8)
    camera = dataclasses.replace(CAMERA, curve="gamma:1.8")
    frames = simulate_tone_frames(manifest, small_true, camera, PanelOptics())
    recovered = solve_tone(manifest, frames, camera_curve="debevec")
    assert recovered.camera.startswith("debevec")
    assumed = solve_tone(manifest, frames, camera_curve="srgb")  # the wrong curve
    for name in ("red", "green", "blue"):
        assert recovered.channels[name].gamma == pytest.approx(2.2, abs=0.02)
        assert abs(assumed.channels[name].gamma - 2.2) > 0.1


def test_camera_response_from_a_known_curve_and_bad_brackets() -> None:
    srgb = CameraResponse.from_curve("srgb")
    assert srgb.table.shape == (256, 3) and srgb.table[128, 0] == pytest.approx(0.2158605)
    frame = np.full((8, 8, 3), 100, np.uint8)
    with pytest.raises(CalibrationError, match="≥ 3 photos"):
        recover_camera_response([frame, frame], [1.0, 2.0])
    with pytest.raises(CalibrationError, match="positive and distinct"):
        recover_camera_response([frame] * 3, [1.0, 1.0, 2.0])
    rng = np.random.default_rng(0)
    unchanged = [rng.integers(0, 256, (64, 64, 3), dtype=np.uint8)] * 4
    with pytest.raises(CalibrationError, match="does not rise") as caught:
        recover_camera_response(unchanged, [0.5, 1.0, 2.0, 4.0])
    assert "auto exposure" in caught.value.hint


# --------------------------------------------------------------------------- failures


@pytest.fixture(scope="module")
def small_manifest(small_true: DisplayProfile) -> ToneManifest:
    return design_tone_patterns(small_true, levels=6, brackets=())


def _fails(manifest: ToneManifest, frames: dict[str, Any], match: str, hint: str) -> None:
    with pytest.raises(CalibrationError, match=match) as caught:
        solve_tone(manifest, frames)
    assert hint in caught.value.hint, caught.value.hint


def test_saturated_ramps(small_manifest: ToneManifest, small_true: DisplayProfile) -> None:
    bright = simulate_tone_frames(
        small_manifest, small_true, dataclasses.replace(CAMERA, exposure=1.6), PanelOptics()
    )
    _fails(small_manifest, bright, "saturated", "lower the exposure")


def test_too_dark(small_manifest: ToneManifest, small_true: DisplayProfile) -> None:
    dark = simulate_tone_frames(
        small_manifest, small_true, dataclasses.replace(CAMERA, exposure=0.01), PanelOptics()
    )
    _fails(small_manifest, dark, "too dark", "raise the exposure")


def test_non_monotonic_response(small_manifest: ToneManifest, small_true: DisplayProfile) -> None:
    # Dynamic contrast: the panel dims its mid-tones below the code before.
    def dip(v: np.ndarray) -> np.ndarray:
        light = v**2.2
        return np.where((v > 0.55) & (v < 0.65), 0.3 * light, light)

    frames = simulate_tone_frames(
        small_manifest, small_true, CAMERA, PanelOptics(), panel_light=dip
    )
    _fails(small_manifest, frames, "not monotonic: code 153", "dynamic contrast")


def test_markers_missing_and_captures_missing(
    small_manifest: ToneManifest, small_true: DisplayProfile
) -> None:
    frames = simulate_tone_frames(small_manifest, small_true, CAMERA, PanelOptics())
    _fails(small_manifest, {**frames, "tone-markers": frames["tone-black"]}, "no panel found",
           "whole panel")  # fmt: skip
    partial = {k: v for k, v in frames.items() if k != "tone-green-102"}
    _fails(small_manifest, partial, "missing tone captures: tone-green-102", "named after it")
    with pytest.raises(CalibrationError, match="not pre-compensated"):
        verify_tone(small_manifest, frames)
    check = small_manifest.with_compensation(ToneResponse(
        red=ChannelTone(gamma=2.2), green=ChannelTone(gamma=2.2), blue=ChannelTone(gamma=2.2)
    ))  # fmt: skip
    with pytest.raises(CalibrationError, match="pre-compensated"):
        solve_tone(check, frames)


def test_manifest_and_folders_round_trip(small_true: DisplayProfile, tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"levels must be 3\.\.256"):
        design_tone_patterns(small_true, levels=2)
    written = write_tone_patterns(small_true, tmp_path / "p", levels=4, brackets=(0.5, 1, 2))
    read = ToneManifest.read(tmp_path / "p")
    assert read.levels == (0, 85, 170, 255) and read.brackets == (0.5, 1.0, 2.0)
    assert read.names() == written.names()
    assert (tmp_path / "p" / "tone-wedge.png").is_file()
    assert not (tmp_path / "p" / "tone-bracket-0.png").exists()
    files = simulate_tone_captures(small_true, tmp_path / "p", tmp_path / "c", CAMERA)
    assert "tone-bracket-2.png" in files and (tmp_path / "c" / "tone_truth.json").is_file()
    _, result = solve_tone_from_folders(tmp_path / "p", tmp_path / "c")
    assert result.channels["grey"].gamma == pytest.approx(2.2, abs=0.01)


def test_black_clipped_at_the_cameras_zero(
    small_manifest: ToneManifest, small_true: DisplayProfile
) -> None:
    # A very noisy sensor (300 e⁻ full well): nearly half the black frame's pixels are at
    # code 0, so most boxes are half clipped and even their median is lost.
    noisy = dataclasses.replace(CAMERA, full_well_e=300.0, exposure=0.8)
    frames = simulate_tone_frames(small_manifest, small_true, noisy, PanelOptics())
    _fails(small_manifest, frames, "clipped at the camera's zero code", "lower the camera's noise")


def test_dark_codes_below_the_noise_are_fitted_by_their_median(
    manifest: ToneManifest, nominal: dict[str, Any], small_true: DisplayProfile
) -> None:
    # Issue 12 §4: an 8-bit sRGB camera, white at 80 % of the full well, 1000 e⁻: noise
    # clipped at code 0 in a third of the black frame. Box means would read the dark codes
    # too bright (the solve refused); the boxes' medians do not, at a larger σ.
    noisy = dataclasses.replace(CAMERA, full_well_e=1000.0, exposure=0.8)
    frames = simulate_tone_frames(manifest, small_true, noisy, PanelOptics())
    assert 0.2 < float(np.mean(frames["tone-black"] == 0)) < 0.45
    result = solve_tone(manifest, frames)
    for name in ("red", "green", "blue", "grey"):
        fit = result.channels[name]
        assert fit.model == "gamma", fit.reason
        assert abs(fit.gamma - 2.2) <= 0.01
        assert abs(fit.gamma - 2.2) <= 3 * fit.gamma_sigma
    # The noise-free capture's σ is smaller: the medians' lower efficiency shows.
    quiet = solve_tone(manifest, nominal)
    assert result.channels["grey"].gamma_sigma > 1.5 * quiet.channels["grey"].gamma_sigma


def test_samples_take_the_median_where_noise_is_clipped() -> None:
    # A plain reference on random inputs: a box with clipped pixels gives its median, an
    # unclipped one its mean, a half-clipped one nothing.
    from calibration.tone import _Region, _samples

    rng = np.random.default_rng(3)
    image = rng.uniform(0.1, 1.0, (60, 90, 3)).astype(np.float32)
    image[5:16, 5:16, 1] = np.where(rng.random((11, 11)) < 0.3, 0.0, image[5:16, 5:16, 1])
    image[5:16, 40:51, 2] = np.where(rng.random((11, 11)) < 0.7, 0.0, image[5:16, 40:51, 2])
    centres = np.array([[10.0, 10.0], [45.0, 10.0], [70.0, 40.0]], dtype=np.float32)
    region = _Region(centres[None, :, 0], centres[None, :, 1], 11, np.ones((60, 90), bool), None)
    values = _samples(image, region)
    for k, (x, y) in enumerate(centres.astype(int)):
        patch = image[y - 5 : y + 6, x - 5 : x + 6].reshape(-1, 3).astype(np.float64)
        for c in range(3):
            zeros = np.mean(patch[:, c] <= 0)
            if zeros >= 0.5:
                assert np.isnan(values[k, c])
            elif zeros > 0:
                assert values[k, c] == pytest.approx(np.median(patch[:, c]), rel=1e-6)
            else:
                assert values[k, c] == pytest.approx(patch[:, c].mean(), rel=1e-5)
    assert np.isnan(values[1, 2]) and not np.isnan(values[0, 1])


def test_channels_that_do_not_add_up(
    small_manifest: ToneManifest, small_true: DisplayProfile
) -> None:
    import cv2

    def jpeg(frame: np.ndarray) -> np.ndarray:
        ok, data = cv2.imencode(".jpg", frame[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, 20])
        assert ok
        return cv2.imdecode(data, cv2.IMREAD_COLOR)[:, :, ::-1]

    frames = simulate_tone_frames(small_manifest, small_true, CAMERA, PanelOptics())
    _fails(small_manifest, {k: jpeg(v) for k, v in frames.items()}, "do not add up",
           "highest JPEG quality")  # fmt: skip


def test_tone_cli_solve_then_verify(small_true: DisplayProfile, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    from lfd.cli import main
    from lfd.profiles import load_profile_file, save_profile_file

    true = tmp_path / "true.json"
    save_profile_file(small_true, true)
    cam = ["--set", "width=800", "--set", "height=600"]

    def run(*args: str) -> int:
        return main(["calibrate", "tone", *args])

    assert run("patterns", "--profile", str(true), "--out", str(tmp_path / "p"), "--levels", "4",
               "--no-brackets") == 0  # fmt: skip
    assert run("simulate", "--profile", str(true), "--patterns", str(tmp_path / "p"),
               "--out", str(tmp_path / "c"), *cam) == 0  # fmt: skip
    assert run("solve", "--profile", str(true), "--patterns", str(tmp_path / "p"), "--captures",
               str(tmp_path / "c"), "--out", str(tmp_path / "t.json"), "--cube",
               str(tmp_path / "t.cube")) == 0  # fmt: skip
    measured = load_profile_file(tmp_path / "t.json")
    assert measured.colour is not None and measured.colour.blue.gamma == pytest.approx(
        2.2, abs=0.01
    )
    assert run("patterns", "--profile", str(tmp_path / "t.json"), "--compensate", "--out",
               str(tmp_path / "v"), "--levels", "4") == 0  # fmt: skip
    assert run("simulate", "--profile", str(true), "--patterns", str(tmp_path / "v"),
               "--out", str(tmp_path / "vc"), *cam) == 0  # fmt: skip
    capsys.readouterr()
    assert run("verify", "--profile", str(tmp_path / "t.json"), "--patterns", str(tmp_path / "v"),
               "--captures", str(tmp_path / "vc"), "--out", str(tmp_path / "t2.json")) == 0  # fmt: skip
    assert "passes DisplayCAL's criteria" in capsys.readouterr().out
    verified = load_profile_file(tmp_path / "t2.json")
    assert verified.colour is not None and verified.colour.delta_e_max is not None
    # A profile without a measured tone has nothing to verify.
    assert run("verify", "--profile", str(true), "--patterns", str(tmp_path / "v"),
               "--captures", str(tmp_path / "vc")) == 2  # fmt: skip
