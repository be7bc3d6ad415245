"""The two-layer kernel (front over back, row fill) against the float64 numpy reference."""

from __future__ import annotations

import numpy as np
import pytest

from conversion.render._kernels import splat_two_layers
from conversion.render.reference import render_two_layers_reference


def _scene(rng: np.random.Generator, height: int, width: int, steps: int) -> np.ndarray:
    """Slanted disparity with blocks (depth edges) and a little noise."""
    d = np.linspace(0, rng.uniform(-3, 3), width, dtype=np.float32)[None, :].repeat(height, 0)
    for _ in range(steps):
        y0, x0 = rng.integers(0, height), rng.integers(0, width)
        d[y0 : y0 + rng.integers(2, height), x0 : x0 + rng.integers(2, width)] += rng.uniform(-6, 8)
    return (d + rng.normal(0, 0.05, d.shape)).astype(np.float32)


def _fast(image, disparity, back, back_disparity, pad, positions, gap=1.0):
    count, (height, width, channels) = len(positions), image.shape
    views = np.full((count, height, width, channels), 7, dtype=image.dtype)
    holes = np.zeros((count, height, width), dtype=bool)
    splat_two_layers(
        image, disparity, back, back_disparity, float(pad), positions, gap,
        bool(np.issubdtype(image.dtype, np.integer)), views, holes,
    )  # fmt: skip
    return views, holes


@pytest.mark.parametrize("dtype", [np.uint8, np.float32])
@pytest.mark.parametrize("seed", range(6))
def test_two_layer_kernel_equals_the_numpy_reference(dtype: type, seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    height, width = 11, int(rng.integers(20, 60))
    pad = int(rng.integers(0, 6))
    image = (rng.random((height, width, 3)) * 250).astype(dtype)
    disparity = _scene(rng, height, width, 3)
    back = (rng.random((height, width + 2 * pad, 3)) * 250).astype(dtype)
    back_disparity = _scene(rng, height, width + 2 * pad, int(rng.integers(0, 3)))
    if seed % 3 == 0:
        # A back layer far behind the front one: it shows through every front hole.
        back_disparity = back_disparity - 10.0
    positions = rng.uniform(-2.5, 2.5, 7)
    positions[0] = 0.0
    fast_views, fast_holes = _fast(image, disparity, back, back_disparity, pad, positions)
    slow_views, slow_holes = render_two_layers_reference(
        image, disparity, back, back_disparity, float(pad), positions, gap=1.0
    )
    assert fast_holes.any(), "the scene must open holes for the test to mean anything"
    np.testing.assert_array_equal(fast_holes, slow_holes)
    np.testing.assert_array_equal(fast_views, slow_views)


def test_rows_neither_layer_covers_take_the_background_neighbour() -> None:
    height, width = 3, 30
    image = np.zeros((height, width, 3), np.uint8)
    image[:, :15] = 40  # far, left
    image[:, 15:] = 200  # near, right
    disparity = np.zeros((height, width), np.float32)
    disparity[:, 15:] = 6.0
    # A back layer that never reaches the views (all of it far off to the left).
    back = np.full((height, width, 3), 99, np.uint8)
    back_disparity = np.full((height, width), -1000.0, np.float32)
    views, holes = _fast(image, disparity, back, back_disparity, 0, np.array([1.0]))
    # The near part moves 6 px left of its place: columns 15..20 were behind it and open.
    assert holes[0, :, 24:].all() and not holes[0, :, :24].any()
    np.testing.assert_array_equal(views[0, :, 24:], 200)  # the frame edge: right neighbour
