"""Stereo pairs: loading, rectification check, disparity, views from both eyes."""

from __future__ import annotations

import io
from pathlib import Path

import cv2
import numpy as np
import pytest
from PIL import Image

from conversion.stereo.disparity import stereo_disparity
from conversion.stereo.pairs import StereoPair, load_stereo_pair, split_pair
from conversion.stereo.rectify import check_rectification
from conversion.stereo.synthesis import stereo_views
from lfd.errors import InputError


def textured(height: int, width: int, seed: int) -> np.ndarray:
    """Blob texture ORB and SGBM can match (random noise blurred, contrast stretched)."""
    rng = np.random.default_rng(seed)
    noise = cv2.GaussianBlur(rng.random((height, width, 3)).astype(np.float32), (0, 0), 1.5)
    noise = (noise - noise.min()) / (noise.max() - noise.min())
    return (noise * 255).astype(np.uint8)


def synthetic_pair(back: int = 8, front: int = 20, middle: bool = False) -> tuple[np.ndarray, ...]:
    """A background plane at disparity ``back`` and a square at ``front`` (x_L - x_R).

    With ``middle``, also the true view halfway between the eyes (shifts halved).
    """
    height, width = 200, 260
    scene_back = textured(height, width + 64, 1)
    scene_front = textured(height, width + 64, 2)
    top, bottom, x0, x1 = 60, 140, 100, 180

    def eye(b: int, f: int) -> np.ndarray:
        image = scene_back[:, 32 + b : 32 + b + width].copy()
        image[top:bottom, x0 - f : x1 - f] = scene_front[top:bottom, x0:x1]
        return image

    truth = np.full((height, width), float(back), np.float32)
    truth[top:bottom, x0:x1] = front
    left, right = eye(0, 0), eye(back, front)
    if middle:
        return left, right, truth, eye(back // 2, front // 2)
    return left, right, truth


def test_disparity_of_a_synthetic_pair() -> None:
    left, right, truth = synthetic_pair()
    report = check_rectification(left, right)
    assert not report.corrected and report.vertical_before < 0.5
    result = stereo_disparity(left, right, report.disparity_range)
    known = np.isfinite(result.left)
    assert known.mean() > 0.7
    front = known & (truth == 20)
    back = known & (truth == 8)
    back[:, :20] = False  # the left strip the right eye does not see
    assert np.median(np.abs(result.left[front] - 20)) < 0.5
    assert np.median(np.abs(result.left[back] - 8)) < 0.5
    assert np.mean(np.abs(result.left[known] - truth[known]) > 1) < 0.1


def test_vertical_offset_is_measured_and_corrected() -> None:
    left, right, _ = synthetic_pair()
    shifted = np.roll(right, 3, axis=0)  # right eye 3 px low
    report = check_rectification(left, shifted)
    assert report.vertical_before == pytest.approx(3.0, abs=0.6)
    assert report.corrected and report.vertical_after < 0.6
    assert "vertical disparity" in report.describe()


def test_swapped_eyes_are_detected() -> None:
    left, right, _ = synthetic_pair()
    with pytest.raises(InputError, match="swapped"):
        check_rectification(right, left)


def test_unrelated_images_are_not_a_pair() -> None:
    with pytest.raises(InputError, match="not a usable stereo pair"):
        check_rectification(textured(200, 260, 7), textured(200, 260, 8))


def test_pair_of_different_sizes_is_refused(tmp_path: Path) -> None:
    cv2.imwrite(str(tmp_path / "l.png"), textured(100, 120, 1))
    cv2.imwrite(str(tmp_path / "r.png"), textured(100, 130, 1))
    with pytest.raises(InputError, match="differ in size"):
        load_stereo_pair(tmp_path / "l.png", tmp_path / "r.png")


def test_sbs_and_ou_split() -> None:
    left, right = textured(40, 50, 1), textured(40, 50, 2)
    a, b = split_pair(np.concatenate([left, right], axis=1), "sbs")
    assert np.array_equal(a, left) and np.array_equal(b, right)
    a, b = split_pair(np.concatenate([left, right], axis=0), "ou")
    assert np.array_equal(a, left) and np.array_equal(b, right)
    with pytest.raises(InputError):
        split_pair(left, "tb")


def _mpo(frames: list[np.ndarray]) -> bytes:
    buffer = io.BytesIO()
    images = [Image.fromarray(frame) for frame in frames]
    images[0].save(buffer, format="MPO", save_all=True, append_images=images[1:])
    return buffer.getvalue()


def test_mpo_pair_and_mpo_with_one_image(tmp_path: Path) -> None:
    left, right, _ = synthetic_pair()
    (tmp_path / "pair.mpo").write_bytes(_mpo([left, right]))
    pair = load_stereo_pair(tmp_path / "pair.mpo")
    assert pair.left.shape == left.shape

    def error(a: np.ndarray, b: np.ndarray) -> float:
        return float(np.abs(a.astype(int) - b).mean())

    # JPEG frames: lossy, but each is far nearer its own eye than the other.
    assert error(pair.left, left) < 0.5 * error(pair.left, right)
    assert error(pair.right, right) < 0.5 * error(pair.right, left)
    (tmp_path / "one.mpo").write_bytes(_mpo([left]))
    with pytest.raises(InputError, match="one image"):
        load_stereo_pair(tmp_path / "one.mpo")


def test_real_apple_spatial_photo_is_a_pair(shared_data: Path) -> None:
    pair = load_stereo_pair(shared_data / "phone_depth" / "spatial_photo.heic")
    assert pair.left.shape == pair.right.shape == (2560, 2560, 3)
    report = check_rectification(pair.left, pair.right)
    assert report.matches >= 100
    assert report.disparity_range[1] > 0  # the right eye sees near things further left


def test_views_fill_from_the_other_eye_first() -> None:
    left, right, _, middle = synthetic_pair(middle=True)
    result = stereo_views(StereoPair(left, right, "synthetic"), [0.0, 0.5, 1.0, 1.25])
    inner = np.s_[:, 30:-30]
    # The eyes themselves come back (up to the renderer's sub-pixel resampling).
    assert np.abs(result.views[0].astype(int) - left)[inner].mean() < 8
    assert np.abs(result.views[2].astype(int) - right)[inner].mean() < 8
    # Halfway, the background the square uncovers (right of it, 6 px wide) is real
    # pixels of the right eye, equal to the true middle view there.
    filled = result.from_other_eye[1]
    assert filled[60:140, 150:200].sum() > 200
    error = np.abs(result.views[1].astype(int) - middle).mean(axis=2)
    assert np.median(error[filled]) < 10
    # Beyond the right eye no eye saw what opens up: inpainted, and said so.
    assert result.holes[3].sum() > 0


def test_middlebury_stereo_beats_naive_baseline_with_gt_disparity(shared_data: Path) -> None:
    from conversion.imageio import read_image
    from conversion.metrics import psnr
    from conversion.pipeline import render_views

    folder = shared_data / "middlebury_2005_2006_halfsize" / "Baby1"
    left, right = read_image(folder / "view1.png"), read_image(folder / "view5.png")
    indices = np.array([0, 2, 3, 4, 6])
    stereo = stereo_views(StereoPair(left, right, "Baby1"), (indices - 1) / 4.0)
    naive = render_views(left, folder / "disp1.png", indices - 1.0, depth_kind="disparity",
                         disparity_scale=0.125, depth_invalid=0, render_method="nearest",
                         inpaint="telea", grow=0)  # fmt: skip
    truth = [read_image(folder / f"view{i}.png") for i in indices]
    ours = np.mean([psnr(v, t) for v, t in zip(stereo.views, truth, strict=True)])
    theirs = np.mean([psnr(v, t) for v, t in zip(naive.views, truth, strict=True)])
    assert ours > theirs + 1.0
