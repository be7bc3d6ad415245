"""combine_eyes (the rule joining both eyes' renders) against a per-pixel reference."""

from __future__ import annotations

import numpy as np

from conversion.stereo.synthesis import combine_eyes


def combine_reference(
    left: np.ndarray, left_holes: np.ndarray, right: np.ndarray, right_holes: np.ndarray,
    positions: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """The rule pixel by pixel: nearer eye first, the other eye in its holes, blend between."""
    views = left.copy()
    other = np.zeros(left_holes.shape, bool)
    for n, p in enumerate(positions):
        for y in range(left.shape[1]):
            for x in range(left.shape[2]):
                sees_left, sees_right = not left_holes[n, y, x], not right_holes[n, y, x]
                if sees_left and sees_right and 0 < p < 1:
                    a = np.float32(1 - p) * left[n, y, x].astype(np.float32)
                    b = np.float32(p) * right[n, y, x].astype(np.float32)
                    views[n, y, x] = np.clip(a + b + np.float32(0.5), 0, 255).astype(np.uint8)
                elif p <= 0.5 and not sees_left and sees_right:
                    views[n, y, x], other[n, y, x] = right[n, y, x], True
                elif p > 0.5 and sees_right:
                    views[n, y, x] = right[n, y, x]
                elif p > 0.5 and sees_left:
                    views[n, y, x], other[n, y, x] = left[n, y, x], True
    return views, other, left_holes & right_holes


def test_combine_eyes_matches_the_per_pixel_rule_on_random_inputs() -> None:
    rng = np.random.default_rng(7)
    positions = np.array([-0.3, 0.0, 0.25, 0.5, 0.5001, 0.8, 1.0, 1.4])
    shape = (len(positions), 9, 11)
    left = rng.integers(0, 256, (*shape, 3), dtype=np.uint8)
    right = rng.integers(0, 256, (*shape, 3), dtype=np.uint8)
    left_holes, right_holes = rng.random(shape) < 0.3, rng.random(shape) < 0.3
    views, other, neither = combine_eyes(left, left_holes, right, right_holes, positions)
    expected = combine_reference(left, left_holes, right, right_holes, positions)
    # Float32 blends may round the other way on an exact .5: at most 1 code apart.
    assert np.abs(views.astype(int) - expected[0]).max() <= 1
    assert np.array_equal(other, expected[1]) and np.array_equal(neither, expected[2])
    # Where only one eye sees, that eye's pixel is copied exactly.
    only_right = left_holes & ~right_holes
    assert np.array_equal(views[only_right], right[only_right])
    only_left = ~left_holes & right_holes
    assert np.array_equal(views[only_left], left[only_left])
    assert not np.shares_memory(views, left)


def test_without_blend_each_view_takes_the_nearer_eye() -> None:
    rng = np.random.default_rng(8)
    positions = np.array([0.2, 0.7])
    left = rng.integers(0, 256, (2, 5, 6, 3), dtype=np.uint8)
    right = rng.integers(0, 256, (2, 5, 6, 3), dtype=np.uint8)
    none = np.zeros((2, 5, 6), bool)
    views, other, neither = combine_eyes(left, none, right, none, positions, blend=False)
    assert np.array_equal(views[0], left[0]) and np.array_equal(views[1], right[1])
    assert not other.any() and not neither.any()
