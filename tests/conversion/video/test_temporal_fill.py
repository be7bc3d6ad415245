"""Temporal fill: disocclusions show background really seen before; the rest stays put."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from conversion.inpaint.layered import render_layered
from conversion.metrics import psnr
from conversion.video.temporal_depth import FlowTracker
from conversion.video.temporal_fill import TemporalFill, background_motion
from lfd.errors import InputError

HEIGHT, WIDTH = 48, 96
POSITIONS = np.array([-1.0, -0.5, 0.5, 1.0])
FOREGROUND_DISPARITY = 4.0  # px per unit position; the background is on the focal plane


def _texture(seed: int, shape: tuple[int, int] = (HEIGHT, WIDTH)) -> np.ndarray:
    noise = np.random.default_rng(seed).integers(0, 256, (*shape, 3), dtype=np.uint8)
    return cv2.GaussianBlur(noise, (0, 0), 1.5)


def _frame(background: np.ndarray, left: int) -> tuple[np.ndarray, np.ndarray]:
    """A flat red-and-white square (columns ``left .. left+20``) over a static background."""
    image = background.copy()
    disparity = np.zeros((HEIGHT, WIDTH), np.float32)
    rows = slice(12, 36)
    image[rows, left : left + 20] = (200, 40, 40)
    image[rows, left + 8 : left + 12] = (250, 250, 250)
    disparity[rows, left : left + 20] = FOREGROUND_DISPARITY
    return image, disparity


def _moving_shot(background: np.ndarray, count: int) -> list[tuple]:
    """``(image, disparity, motion)`` of the square moving right 2 px per frame."""
    tracker = FlowTracker()
    shot: list[tuple] = []
    for k in range(count):
        image, disparity = _frame(background, 10 + 2 * k)
        motion = None
        if shot:
            motion = background_motion(tracker.track(shot[-1][0], image), disparity)
        shot.append((image, disparity, motion))
    return shot


def test_moving_object_reveals_background_that_the_fill_uses() -> None:
    background = _texture(0)
    fill = TemporalFill()
    for image, disparity, motion in _moving_shot(background, 11):
        rendered, stats = fill.fill(image, disparity, POSITIONS, motion)
    assert motion is not None and np.allclose(motion, np.eye(2, 3))
    assert stats.band > 0 and stats.from_memory_real >= 0.9 * stats.band
    still = render_layered(image, disparity, POSITIONS)
    holes = rendered.holes
    truth = np.broadcast_to(background, rendered.views.shape)  # background does not move
    stacked = holes.reshape(-1, WIDTH)  # the views one above the other: one image

    def hole_psnr(views: np.ndarray) -> float:
        return psnr(views.reshape(-1, WIDTH, 3), truth.reshape(-1, WIDTH, 3), mask=stacked)

    temporal_db, still_db = hole_psnr(rendered.views), hole_psnr(still.views)
    assert temporal_db > still_db + 8.0 and temporal_db > 35.0
    # Outside the holes the render is the still converter's, pixel for pixel.
    np.testing.assert_array_equal(rendered.views[~holes], still.views[~holes])


def test_never_seen_fill_is_kept_while_the_region_is_static() -> None:
    background = _texture(1)
    image, disparity = _frame(background, 30)
    rng = np.random.default_rng(2)
    fill = TemporalFill()
    identity = np.eye(2, 3)
    temporal_bands, still_bands = [], []
    for k in range(4):
        # Sensor noise everywhere: the still method re-inpaints from noisy neighbours.
        noisy = np.clip(image + rng.normal(0, 4, image.shape), 0, 255).astype(np.uint8)
        rendered, stats = fill.fill(noisy, disparity, POSITIONS, None if k == 0 else identity)
        still = render_layered(noisy, disparity, POSITIONS)
        temporal_bands.append(rendered.views[rendered.holes])
        still_bands.append(still.views[still.holes])
        if k:
            assert stats.from_memory_inpainted == stats.band and stats.inpainted == 0
    for k in range(1, 4):
        np.testing.assert_array_equal(temporal_bands[k], temporal_bands[1])
        assert not np.array_equal(still_bands[k], still_bands[k - 1])


@pytest.mark.parametrize("shift", [3, -2])
def test_background_motion_of_a_pan(shift: int) -> None:
    wide = _texture(4, (HEIGHT, WIDTH + 20))
    previous = np.ascontiguousarray(wide[:, 10 : 10 + WIDTH])
    current = np.ascontiguousarray(wide[:, 10 + shift : 10 + shift + WIDTH])
    tracking = FlowTracker("medium").track(previous, current)
    motion = background_motion(tracking, np.zeros((HEIGHT, WIDTH), np.float32))
    assert motion is not None
    # current(x) = previous(x + shift)
    np.testing.assert_allclose(motion, [[1, 0, shift], [0, 1, 0]], atol=0.15)


def test_a_cut_forgets_the_memory_and_bad_input_is_refused() -> None:
    background = _texture(5)
    fill = TemporalFill()
    image, disparity = _frame(background, 30)
    fill.fill(image, disparity, POSITIONS, None)
    other, _ = _frame(_texture(6), 30)
    _, stats = fill.fill(other, disparity, POSITIONS, None)  # None = a cut
    assert stats.from_memory_real == 0 and stats.from_memory_inpainted == 0
    with pytest.raises(InputError, match="finite"):
        fill.fill(image, np.full_like(disparity, np.nan), POSITIONS, None)
    with pytest.raises(InputError, match="off the centre"):
        fill.fill(image, disparity, np.zeros(2), None)
    with pytest.raises(InputError):
        TemporalFill(window=0)


def test_a_shot_start_is_primed_with_background_revealed_later() -> None:
    background = _texture(7)
    upcoming = _moving_shot(background, 12)
    first_image, first_disparity, _ = upcoming[0]
    plain, plain_stats = TemporalFill().fill(first_image, first_disparity, POSITIONS, None)
    primed_fill = TemporalFill()
    primed_fill.prime(upcoming, POSITIONS)
    primed, stats = primed_fill.fill(first_image, first_disparity, POSITIONS, None)
    assert plain_stats.from_memory_real == 0
    # The square's leading half of its band stays unseen; the trailing half is revealed.
    assert stats.from_memory_real >= 0.4 * stats.band
    truth = np.broadcast_to(background, primed.views.shape).reshape(-1, WIDTH, 3)
    holes = primed.holes.reshape(-1, WIDTH)
    gain = psnr(primed.views.reshape(-1, WIDTH, 3), truth, mask=holes) - psnr(
        plain.views.reshape(-1, WIDTH, 3), truth, mask=holes
    )
    assert gain > 3.0


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_without_memory_every_frame_is_the_still_layered_fill(seed: int) -> None:
    rng = np.random.default_rng(seed)
    fill = TemporalFill(memory=False)
    for k in range(3):
        image, disparity = _frame(_texture(10 * seed + k), int(rng.integers(5, 70)))
        disparity += rng.uniform(-0.3, 0.3, disparity.shape).astype(np.float32)
        motion = None if k == 0 else np.eye(2, 3)
        rendered, stats = fill.fill(image, disparity, POSITIONS, motion)
        reference = render_layered(image, disparity, POSITIONS, gap=1.0)
        assert np.array_equal(rendered.views, reference.views)
        assert stats.from_memory_real == stats.from_memory_inpainted == 0
        assert stats.inpainted == stats.band > 0
