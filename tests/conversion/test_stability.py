"""Stability where view synthesis usually fails: each case works or fails in one line.

Memory bound: inputs over ``conversion.inputs.MAX_INPUT_PIXELS`` (100 MP) and renders
over ``conversion.render.MAX_RENDER_BYTES`` (4 GiB) are refused with an InputError
before anything large is allocated.
"""

from __future__ import annotations

import numpy as np
import pytest

from conversion.inputs import MAX_INPUT_PIXELS
from conversion.pipeline import convert, render_views
from lfd.errors import InputError, LfdError

POSITIONS = [-2.0, -1.0, 0.0, 1.0, 2.0]


def _views(image: np.ndarray, depth: np.ndarray, inpaint: str = "layered", **kwargs: object):
    return render_views(image, depth, POSITIONS, depth_kind="disparity", inpaint=inpaint, **kwargs)


def _textured(height: int, width: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (height, width, 3), dtype=np.uint8)


def _assert_sane(result, shape: tuple[int, int]) -> None:
    assert result.views.shape == (len(POSITIONS), *shape, 3)
    assert result.holes.shape == (len(POSITIONS), *shape)
    assert np.isfinite(result.disparity).all()


def test_thin_structures() -> None:
    # A 1-pixel pole in front: it stays one surface per row and stays visible.
    image = np.full((20, 40, 3), 60, np.uint8)
    image[:, 19] = 255
    depth = np.zeros((20, 40))
    depth[:, 19] = 3.0
    result = _views(image, depth, grow=0)
    _assert_sane(result, (20, 40))
    for view, p in zip(result.views, POSITIONS, strict=True):
        assert (view[:, int(19 - 3 * p)] == 255).all()


def test_large_depth_jumps() -> None:
    image = _textured(16, 64)
    depth = np.zeros((16, 64))
    depth[:, 20:40] = 40.0  # moves 80 px at the extreme views: beyond the frame
    result = _views(image, depth)
    _assert_sane(result, (16, 64))
    assert result.holes[0].mean() > 0.2 and (result.views[0].sum(axis=2) > 0).all()


def test_depth_with_holes_and_nan() -> None:
    image = _textured(12, 30)
    depth = np.random.default_rng(1).uniform(0, 2, (12, 30))
    depth[np.random.default_rng(2).random(depth.shape) < 0.3] = np.nan
    depth[:, :3] = np.inf
    result = _views(image, depth)
    _assert_sane(result, (12, 30))
    assert "unknown depth" in result.warnings[0]


def test_depth_all_unknown_is_a_one_line_error() -> None:
    with pytest.raises(InputError, match="no known value"):
        _views(_textured(4, 4), np.full((4, 4), np.nan))


def test_flat_depth() -> None:
    image = _textured(10, 20)
    result = _views(image, np.full((10, 20), 1.0))
    _assert_sane(result, (10, 20))
    assert not result.holes[:, :, 3:-3].any()  # only the border strips


def test_textureless_image() -> None:
    image = np.full((10, 20, 3), 128, np.uint8)
    depth = np.zeros((10, 20))
    depth[3:7, 5:15] = 2.0
    result = _views(image, depth, inpaint="telea")
    assert (result.views == 128).all()


@pytest.mark.parametrize("inpaint", ["none", "telea", "ns", "layered"])
def test_one_pixel_image(inpaint: str) -> None:
    result = _views(np.full((1, 1, 3), 77, np.uint8), np.ones((1, 1)), inpaint=inpaint)
    assert result.views.shape == (5, 1, 1, 3)
    converted = convert(
        np.full((1, 1, 3), 77, np.uint8), depth=np.ones((1, 1)), views=3, inpaint=inpaint
    )
    assert converted.views.shape == (3, 560, 420, 3)


def test_very_large_image_is_refused_with_its_limit() -> None:
    side = int(MAX_INPUT_PIXELS**0.5) + 1
    huge = np.broadcast_to(np.zeros(3, np.uint8), (side, side, 3))
    with pytest.raises(InputError, match="100 MP input limit"):
        convert(huge, depth=np.ones((2, 2)))


@pytest.mark.parametrize(
    "shape", [(2, 500), (500, 2), (1, 300), (300, 1)], ids=["2x500", "500x2", "1x300", "300x1"]
)
def test_extreme_aspect_ratios(shape: tuple[int, int]) -> None:
    image = _textured(*shape)
    depth = np.linspace(0, 3, shape[0] * shape[1]).reshape(shape)
    result = _views(image, depth)
    _assert_sane(result, shape)
    converted = convert(image, depth=depth, views=3)
    assert converted.views.shape == (3, 560, 420, 3)


def test_depth_and_image_of_different_sizes() -> None:
    image = _textured(40, 80)
    result = _views(image, np.ones((20, 40)))
    _assert_sane(result, (40, 80))
    assert any("resized" in note for note in result.warnings)
    with pytest.raises(InputError, match="different aspect ratios"):
        _views(image, np.ones((40, 40)))


@pytest.mark.parametrize(
    "bad",
    [np.zeros((4, 4, 7)), np.zeros((0, 4)), np.array(["a"])],
    ids=["seven-channels", "empty", "strings"],
)
def test_malformed_arrays_fail_cleanly(bad: np.ndarray) -> None:
    with pytest.raises(LfdError):
        _views(bad, np.ones((4, 4)))
