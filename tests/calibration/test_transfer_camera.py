"""Tone curves against colour-science; camera settings loading; the camera homography."""

from __future__ import annotations

import json
from pathlib import Path

import colour
import cv2
import numpy as np
import pytest

from calibration.camera import CameraConfig, PanelOptics, camera_homography
from calibration.transfer import decode, encode
from lfd.errors import InputError


def test_curves_match_colour_science_and_invert() -> None:
    v = np.linspace(0, 1, 1001)
    np.testing.assert_allclose(decode(v, "srgb"), colour.models.eotf_sRGB(v), atol=1e-12)
    np.testing.assert_allclose(decode(v, "gamma:2.2"), colour.gamma_function(v, 2.2), atol=1e-12)
    for curve in ("srgb", "gamma:2.4", "linear"):
        np.testing.assert_allclose(encode(decode(v, curve), curve), v, atol=1e-9)
    with pytest.raises(InputError, match="unknown tone curve"):
        decode(v, "log")


def test_camera_config_loads_from_json_and_options(tmp_path: Path) -> None:
    path = tmp_path / "camera.json"
    path.write_text(json.dumps({"width": 1200, "height": 900, "offset_mm": [5, -2]}))
    camera = CameraConfig.from_json(path)
    assert (camera.width, camera.height, camera.offset_mm) == (1200, 900, (5.0, -2.0))
    changed = camera.with_options(["jpeg_quality=85", "distance_mm=600", "curve=gamma:2.2"])
    assert (changed.jpeg_quality, changed.distance_mm, changed.curve) == (85, 600.0, "gamma:2.2")
    assert changed.extension == ".jpg"
    assert CameraConfig.from_dict(changed.to_dict()) == changed
    with pytest.raises(InputError, match=r"unknown CameraConfig setting.*zoom"):
        CameraConfig.from_dict({"zoom": 2})
    with pytest.raises(InputError, match="'width' must be an integer"):
        camera.with_options(["width=12.5"])
    with pytest.raises(InputError, match="bit_depth"):
        camera.with_options(["bit_depth=12"])
    with pytest.raises(InputError, match="KEY=VALUE"):
        camera.with_options(["exposure"])
    assert PanelOptics().with_options(["deformation=[0.01, 0, 0]"]).deformation == (0.01, 0, 0)


def test_homography_is_the_pinhole_projection() -> None:
    camera = CameraConfig(width=1000, height=800, offset_mm=(30.0, -20.0), roll_deg=3.0)
    h = camera_homography(camera, 1536, 2048, 324.0, nominal_mm=400.0)
    # Same projection through OpenCV's projectPoints from the camera's pose.
    mm = 25.4 / 324.0
    panel = np.array([[0, 0], [1535, 0], [0, 2047], [1535, 2047], [700, 900]], np.float64)
    world = np.column_stack([(panel - [767.5, 1023.5]) * mm, np.zeros(len(panel))])
    ours = cv2.perspectiveTransform(panel[None], h)[0]
    # Reconstruct R, t from the homography's definition and project.
    centre = np.array([30.0, -20.0, -400.0])
    forward = -centre / np.linalg.norm(centre)
    right = np.cross([0, 1, 0], forward)
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    a = np.radians(3.0)
    roll = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    rotation = roll @ np.stack([right, down, forward])
    focal = 0.8 * min(1000 / (1536 * mm), 800 / (2048 * mm)) * np.linalg.norm(centre)
    k = np.array([[focal, 0, 499.5], [0, focal, 399.5], [0, 0, 1]])
    theirs, _ = cv2.projectPoints(world, cv2.Rodrigues(rotation)[0], -rotation @ centre, k, None)
    np.testing.assert_allclose(ours, theirs.reshape(-1, 2), atol=1e-9)
    # On axis, the panel's centre lands on the image centre and fills 80 % of the height.
    straight = camera_homography(CameraConfig(width=1000, height=800), 1536, 2048, 324.0, 400.0)
    ends = cv2.perspectiveTransform(np.array([[[767.5, -0.5], [767.5, 2047.5]]]), straight)[0]
    assert ends[:, 0] == pytest.approx([499.5, 499.5])
    assert ends[1, 1] - ends[0, 1] == pytest.approx(0.8 * 800, rel=1e-9)
