"""Each failure is detected and reported as a CalibrationError that says what to fix."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from calibration.camera import CameraConfig, PanelOptics
from calibration.patterns import PatternManifest, design_patterns, render_pattern
from calibration.simulate import simulate_frames
from calibration.solve import read_captures, solve_lens
from conversion.imageio import write_image
from lfd.errors import CalibrationError
from lfd.profiles import DisplayProfile


@pytest.fixture(scope="module")
def manifest(small_template: DisplayProfile) -> PatternManifest:
    return design_patterns(small_template)


@pytest.fixture(scope="module")
def good(manifest: PatternManifest, small_true: DisplayProfile) -> dict[str, Any]:
    return simulate_frames(manifest, small_true, CameraConfig(width=800, height=600), PanelOptics())


def _fails(manifest: PatternManifest, captures: dict[str, Any], match: str, hint: str) -> None:
    with pytest.raises(CalibrationError, match=match) as caught:
        solve_lens(manifest, captures)
    assert hint in caught.value.hint, caught.value.hint


def test_no_panel_found(manifest: PatternManifest, good: dict[str, Any]) -> None:
    _fails(manifest, {**good, "markers": good["black"]}, "no panel found", "whole panel")


def test_markers_missing(
    manifest: PatternManifest, good: dict[str, Any], small_true: DisplayProfile
) -> None:
    # Zoomed in: the camera sees only the middle of the board.
    markers = {"markers": render_pattern(manifest, "markers")}
    camera = CameraConfig(width=800, height=600, fill=2.2)
    zoomed = simulate_frames(manifest, small_true, camera, PanelOptics(), patterns=markers)
    _fails(manifest, {**good, **zoomed}, "markers missing", "whole panel is in the frame")


def test_saturation(manifest: PatternManifest, small_true: DisplayProfile) -> None:
    bright = simulate_frames(
        manifest, small_true, CameraConfig(width=800, height=600, exposure=2.0), PanelOptics()
    )
    _fails(manifest, bright, "white is saturated", "lower the exposure")


def test_too_little_fringe_contrast(manifest: PatternManifest, small_true: DisplayProfile) -> None:
    # A lens that mixes the views almost completely (crosstalk σ = 1.5 periods).
    blurry = simulate_frames(
        manifest, small_true, CameraConfig(width=800, height=600), PanelOptics(crosstalk_sigma=1.5)
    )
    _fails(manifest, blurry, "too little fringe contrast", "3D mode")


def test_ambiguous_peak(manifest: PatternManifest, good: dict[str, Any]) -> None:
    # The display did not change between two steps: the fine fringes' phase is lost.
    stuck = {**good, "fine-1": good["fine-0"], "fine-3": good["fine-2"]}
    _fails(manifest, stuck, "ambiguous fringe peak in set fine", "out of order")


def test_inconsistent_captures(manifest: PatternManifest, good: dict[str, Any]) -> None:
    swapped = dict(good)
    for j in range(4):
        swapped[f"fine-{j}"], swapped[f"fine2-{j}"] = good[f"fine2-{j}"], good[f"fine-{j}"]
    _fails(manifest, swapped, "inconsistent captures: sets", "carries its pattern's name")
    reversed_flat = {**good, "white": good["black"], "black": good["white"]}
    _fails(manifest, reversed_flat, "not brighter than the black", "names")
    smaller = {**good, "coarse-2": good["coarse-2"][:-10]}
    _fails(manifest, smaller, "differ in size", "same camera")


def test_too_dark(manifest: PatternManifest, small_true: DisplayProfile) -> None:
    dark = simulate_frames(
        manifest, small_true, CameraConfig(width=800, height=600, exposure=0.02), PanelOptics()
    )
    _fails(manifest, dark, "too dark", "raise the exposure")


def test_missing_and_doubled_captures(
    tmp_path: Path, manifest: PatternManifest, good: dict[str, Any]
) -> None:
    for name, image in good.items():
        if name != "fine2-3":
            write_image(tmp_path / f"{name}.png", image)
    with pytest.raises(CalibrationError, match=r"missing captures.*fine2-3") as caught:
        read_captures(tmp_path, manifest.names())
    assert "name it after the pattern" in caught.value.hint
    write_image(tmp_path / "fine2-3.png", good["fine2-3"])
    write_image(tmp_path / "fine2-3.jpg", good["fine2-3"])
    with pytest.raises(CalibrationError, match="more than one capture for fine2-3"):
        read_captures(tmp_path, manifest.names())
