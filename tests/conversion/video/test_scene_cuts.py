"""Scene-cut detection: cuts every few frames found, fades and held frames are not cuts."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from conversion.video.scene_cuts import SceneCutDetector, detect_cuts
from lfd.errors import InputError


@pytest.fixture(scope="module")
def shots(scene_frames: tuple[np.ndarray, np.ndarray]) -> list[np.ndarray]:
    """Four different pictures: the scene, mirrored, shifted, and a blurred noise field."""
    first = scene_frames[0][0]
    noise = np.random.default_rng(3).integers(0, 256, first.shape, dtype=np.uint8)
    return [
        first,
        np.ascontiguousarray(first[:, ::-1]),
        np.ascontiguousarray(np.roll(first, 40, axis=0)),
        cv2.GaussianBlur(noise, (0, 0), 2),
    ]


def _faded(picture: np.ndarray, gains: np.ndarray) -> list[np.ndarray]:
    return [(picture.astype(np.float64) * g + 0.5).astype(np.uint8) for g in gains]


def test_a_cut_every_three_frames_is_found_every_time(shots: list[np.ndarray]) -> None:
    frames = [shots[(k // 3) % 4] for k in range(24)]
    assert detect_cuts(frames) == list(range(0, 24, 3))


def test_moving_scene_and_held_frames_are_one_shot(
    scene_frames: tuple[np.ndarray, np.ndarray],
) -> None:
    moving = list(scene_frames[0])
    held = [moving[-1]] * 50  # the last frame held for two seconds
    assert detect_cuts(moving + held) == [0]


def test_fade_to_black_and_back_is_no_cut(shots: list[np.ndarray]) -> None:
    gains = np.r_[np.linspace(1, 0, 12), np.linspace(0, 1, 12)]
    assert detect_cuts(_faded(shots[0], gains)) == [0]


def test_fade_out_into_another_scene_is_exactly_one_cut(shots: list[np.ndarray]) -> None:
    frames = _faded(shots[0], np.linspace(1, 0, 12)) + _faded(shots[3], np.linspace(0, 1, 12))
    cuts = detect_cuts(frames)
    assert len(cuts) == 2 and cuts[0] == 0
    detector = SceneCutDetector()
    decisions = [detector.update(frame) for frame in frames]
    # The cut is the first frame with content after the black ones.
    first_lit = next(k for k in range(12, 24) if not decisions[k].blank)
    assert cuts[1] == first_lit and decisions[11].blank


def test_black_frames_are_blank_and_bad_frames_refused() -> None:
    detector = SceneCutDetector()
    decision = detector.update(np.zeros((32, 32, 3), np.uint8))
    assert decision.blank and not decision.cut
    with pytest.raises(InputError, match="uint8"):
        detector.update(np.zeros((32, 32), np.float32))
    with pytest.raises(InputError):
        SceneCutDetector(ratio=0.5)
