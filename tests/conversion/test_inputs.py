"""Inputs: pictures (8/16 bit, grey, alpha), depth files (PNG, .npy, PFM), RGB-D splits."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from conversion.imageio import write_image
from conversion.inputs import (
    MAX_INPUT_PIXELS,
    depth_from_array,
    load_depth,
    load_picture,
    read_pfm,
    split_rgbd,
    to_rgb8,
)
from lfd.errors import InputError


def _write_pfm(path: Path, values: np.ndarray, little: bool = True) -> None:
    header = f"{'PF' if values.ndim == 3 else 'Pf'}\n{values.shape[1]} {values.shape[0]}\n{-1.0 if little else 1.0}\n"
    data = values[::-1].astype("<f4" if little else ">f4").tobytes()
    path.write_bytes(header.encode() + data)


def test_pictures_of_every_kind_become_rgb8(tmp_path: Path) -> None:
    rgb = np.random.default_rng(0).integers(0, 256, (4, 5, 3), dtype=np.uint8)
    write_image(tmp_path / "rgb.png", rgb)
    np.testing.assert_array_equal(load_picture(tmp_path / "rgb.png"), rgb)
    grey16 = np.full((4, 5), 65535, np.uint16)
    write_image(tmp_path / "grey16.png", grey16)
    assert (load_picture(tmp_path / "grey16.png") == 255).all()
    rgba = np.zeros((4, 5, 4), np.uint8)
    rgba[..., 0] = 200
    rgba[:, :2, 3] = 255  # opaque left, transparent right
    write_image(tmp_path / "rgba.png", rgba)
    picture = load_picture(tmp_path / "rgba.png")
    assert (picture[:, :2, 0] == 200).all() and (picture[:, 2:] == 0).all()


def test_grey_alpha_and_float_arrays() -> None:
    grey_alpha = np.stack([np.full((2, 2), 100, np.uint8), np.full((2, 2), 255, np.uint8)], axis=2)
    assert (to_rgb8(grey_alpha) == 100).all()
    assert (to_rgb8(np.full((2, 2), 0.5, np.float32)) == 128).all()


def test_depth_files(tmp_path: Path) -> None:
    values = np.arange(12, dtype=np.uint16).reshape(3, 4) * 1000
    write_image(tmp_path / "d16.png", values)
    depth = load_depth(tmp_path / "d16.png", "inverse")
    np.testing.assert_array_equal(depth.values, values.astype(np.float32))
    np.save(tmp_path / "d.npy", values.astype(np.float64) / 7)
    assert load_depth(tmp_path / "d.npy", "metric", invalid=0.0).valid.sum() == 11
    grey8 = np.array([[0, 8, 16], [24, 0, 40]], np.uint8)
    write_image(tmp_path / "disp.png", grey8)
    middlebury = load_depth(tmp_path / "disp.png", "disparity", invalid=0)
    assert middlebury.valid.tolist() == [[False, True, True], [True, False, True]]
    assert np.isnan(middlebury.values[0, 0])


@pytest.mark.parametrize("little", [True, False])
def test_pfm_rows_are_top_first_and_inf_is_unknown(tmp_path: Path, little: bool) -> None:
    values = np.arange(6, dtype=np.float32).reshape(2, 3)
    values[1, 2] = np.inf
    _write_pfm(tmp_path / "d.pfm", values, little)
    np.testing.assert_array_equal(read_pfm(tmp_path / "d.pfm"), values)
    depth = load_depth(tmp_path / "d.pfm", "disparity")
    assert depth.valid.sum() == 5


def test_broken_depth_files_are_one_line_errors(tmp_path: Path) -> None:
    (tmp_path / "bad.pfm").write_bytes(b"Pf\n4 4\n-1\n" + b"\0" * 10)
    with pytest.raises(InputError, match="truncated"):
        read_pfm(tmp_path / "bad.pfm")
    (tmp_path / "junk.pfm").write_bytes(b"hello")
    with pytest.raises(InputError, match="not a PFM"):
        read_pfm(tmp_path / "junk.pfm")
    with pytest.raises(InputError, match="no such file"):
        load_depth(tmp_path / "missing.png", "inverse")
    with pytest.raises(InputError, match="valid: inverse, metric, disparity"):
        depth_from_array(np.ones((2, 2)), "depthy")
    with pytest.raises(InputError, match="no known value"):
        depth_from_array(np.zeros((2, 2)), "disparity", invalid=0)


@pytest.mark.parametrize(
    ("side", "near", "colour_slice", "depth_value"),
    [
        ("right", "white", np.s_[:, :4], 1.0),
        ("left", "white", np.s_[:, 4:], 1.0),
        ("bottom", "black", np.s_[:3], 0.0),
        ("top", "white", np.s_[3:], 1.0),
    ],
)
def test_rgbd_conventions(side: str, near: str, colour_slice: object, depth_value: float) -> None:
    image = np.full((6, 8, 3), 255, np.uint8)  # the depth half is white
    image[colour_slice] = (10, 20, 30)
    colour, depth = split_rgbd(image, depth_side=side, near=near)  # type: ignore[arg-type]
    assert (colour == (10, 20, 30)).all()
    assert depth.kind == "inverse" and np.allclose(depth.values, depth_value)


def test_inputs_over_the_memory_limit_fail_before_allocating() -> None:
    side = int(MAX_INPUT_PIXELS**0.5) + 10
    huge = np.broadcast_to(np.zeros(3, np.uint8), (side, side, 3))
    with pytest.raises(InputError, match="MP input limit"):
        to_rgb8(huge)
    with pytest.raises(InputError, match="MP input limit"):
        depth_from_array(np.broadcast_to(np.float32(1), (side, side)), "inverse")


def test_rgbd_from_an_image_file(tmp_path: Path) -> None:
    image = np.zeros((4, 8, 3), np.uint8)
    image[:, 4:] = 128
    cv2.imwrite(str(tmp_path / "rgbd.png"), image)
    colour, depth = split_rgbd(load_picture(tmp_path / "rgbd.png"))
    assert colour.shape == (4, 4, 3) and np.allclose(depth.values, 128 / 255)
