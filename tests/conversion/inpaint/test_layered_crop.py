"""The layered fill's cropped steps equal the same steps over the whole picture."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from conversion.inpaint.layered import (
    _band_kernel,
    _box,
    _context_mask,
    _inpaint_cropped,
    background_layer,
)


def _scene(rng: np.random.Generator, height: int, width: int):
    """A textured picture and blocky disparity with steps of several sizes, off its edges."""
    image = cv2.GaussianBlur(rng.integers(0, 256, (height, width, 3)).astype(np.uint8), (5, 5), 1)
    disparity = np.zeros((height, width), np.float32)
    for _ in range(int(rng.integers(1, 5))):
        y0, x0 = (
            int(rng.integers(height // 4, height // 2)),
            int(rng.integers(width // 4, width // 2)),
        )
        y1, x1 = y0 + int(rng.integers(3, height // 3)), x0 + int(rng.integers(3, width // 4))
        disparity[y0:y1, x0:x1] += rng.uniform(5, 30)
    return image, disparity + rng.normal(0, 0.3, disparity.shape).astype(np.float32)


@pytest.mark.parametrize("seed", range(6))
def test_cropped_context_mask_equals_the_whole_picture_one(seed: int) -> None:
    rng = np.random.default_rng(seed)
    _, disparity = _scene(rng, int(rng.integers(90, 140)), int(rng.integers(120, 200)))
    max_position, edge_px = float(rng.uniform(0.1, 0.4)), 2.0
    band = np.zeros(disparity.shape, np.bool_)
    background = np.full(disparity.shape, np.inf, np.float32)
    extent = np.zeros(disparity.shape, np.int32)
    _band_kernel(disparity, max_position, edge_px, 2, band, background, extent)
    assert band.any()
    assert _box(band, 2 + math.ceil((int(extent.max()) + 1) / 0.955) + 2) != (
        slice(0, band.shape[0]),
        slice(0, band.shape[1]),
    ), "the crop must leave part of the picture out for the test to mean anything"
    threshold = edge_px / max_position
    cropped = _context_mask(band, background, extent, disparity, threshold, 3.0)
    whole = _context_mask(band, background, extent, disparity, threshold, 3.0, crop=False)
    np.testing.assert_array_equal(cropped, whole)


@pytest.mark.parametrize("flag", [cv2.INPAINT_TELEA, cv2.INPAINT_NS])
@pytest.mark.parametrize("seed", range(5))
def test_cropped_inpainting_equals_the_whole_picture_one(flag: int, seed: int) -> None:
    rng = np.random.default_rng(50 + seed)
    height, width = int(rng.integers(20, 80)), int(rng.integers(20, 80))
    image = rng.integers(0, 256, (height, width, 3)).astype(np.uint8)
    mask = np.zeros((height, width), np.bool_)
    for _ in range(int(rng.integers(1, 9))):  # blobs, near each other or apart, at edges
        y, x = int(rng.integers(0, height)), int(rng.integers(0, width))
        mask[max(y - 3, 0) : y + int(rng.integers(1, 9)), max(x - 2, 0) : x + 3] = True
    radius = float(rng.choice([1.0, 3.0, 5.0]))
    whole = cv2.inpaint(image, mask.astype(np.uint8) * 255, radius, flag)
    np.testing.assert_array_equal(_inpaint_cropped(image, mask, radius, flag), whole)


def test_a_picture_without_edges_has_no_band() -> None:
    image = np.full((20, 30, 3), 90, np.uint8)
    layer = background_layer(image, np.ones((20, 30), np.float32), 0.4)
    assert not layer.band.any()
    np.testing.assert_array_equal(layer.colour, image)
