"""grow_foreground's numba kernel against its plain numpy version on random inputs."""

from __future__ import annotations

import numpy as np
import pytest

from conversion.depth.cleanup import grow_foreground, grow_foreground_numpy


def _inputs(rng: np.random.Generator, height: int, width: int, channels: int):
    """Blocky disparity (many edges) and colours mixed across them."""
    disparity = np.repeat(rng.integers(0, 4, (height, width // 3 + 1)), 3, axis=1)[:, :width]
    disparity = disparity * rng.uniform(0.5, 3) + rng.normal(0, 0.2, (height, width))
    shape = (height, width, channels) if channels > 1 else (height, width)
    image = rng.integers(0, 256, shape).astype(np.uint8)
    return disparity.astype(np.float32), image


@pytest.mark.parametrize("seed", range(8))
def test_kernel_equals_the_numpy_version(seed: int) -> None:
    rng = np.random.default_rng(seed)
    channels = (3, 3, 1, 4)[seed % 4]
    disparity, image = _inputs(rng, int(rng.integers(3, 40)), int(rng.integers(3, 70)), channels)
    threshold = float(rng.uniform(0.2, 2.0))
    radius = int(rng.integers(1, 4))
    mixing = float(rng.uniform(0.05, 1.0))
    fast = grow_foreground(disparity, image, threshold, radius=radius, mixing=mixing)
    slow = grow_foreground_numpy(disparity, image, threshold, radius=radius, mixing=mixing)
    assert not np.array_equal(slow, disparity), "the inputs must grow something"
    np.testing.assert_array_equal(fast, slow)


def test_the_input_is_not_changed_and_narrow_maps_pass_through() -> None:
    rng = np.random.default_rng(5)
    disparity, image = _inputs(rng, 12, 30, 3)
    before = disparity.copy()
    grow_foreground(disparity, image, 0.5)
    np.testing.assert_array_equal(disparity, before)
    narrow = disparity[:, :2].copy()
    np.testing.assert_array_equal(grow_foreground(narrow, image[:, :2], 0.5), narrow)
