"""The subsampled guided filter and the refinement that uses it, against the full-size filter."""

from __future__ import annotations

import cv2
import numpy as np

from conversion.depth.guided import guided_filter_colour, refine_depth
from tests.conversion.test_embedded_depth import disc_scene


def smooth_colour(height: int, width: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    noise = cv2.GaussianBlur(rng.random((height, width, 3)).astype(np.float32), (0, 0), 4.0)
    noise = (noise - noise.min()) / (noise.max() - noise.min())
    return (noise * 255).astype(np.uint8)


def test_subsampled_filter_is_close_to_the_full_size_one_on_random_inputs() -> None:
    guide = smooth_colour(300, 400, 1)
    rng = np.random.default_rng(2)
    source = cv2.GaussianBlur(rng.random((300, 400)).astype(np.float32), (0, 0), 3.0)
    full = guided_filter_colour(guide, source, 4, 1e-4)
    half = guided_filter_colour(guide, source, 4, 1e-4, subsample=2)
    assert half.shape == full.shape and half.dtype == np.float32
    inner = np.s_[8:-8, 8:-8]
    # Within 10 % of the source's own variation on average, half of it at worst
    # (measured: 6 % and 36 %).
    spread = float(source.std())
    assert float(np.abs(half - full)[inner].mean()) < 0.1 * spread
    assert float(np.abs(half - full)[inner].max()) < 0.5 * spread
    # And it does filter: closer to the full filter than the unfiltered source is.
    assert np.abs(half - full)[inner].mean() < np.abs(source - full)[inner].mean()


def test_refinement_at_default_subsampling_still_puts_edges_on_the_photo() -> None:
    """A 512x640 output (subsampled by default): the disc's depth edge on its colour edge.

    The coarse depth is 8x smaller and bleeds 4 px past the disc, like phone depth.
    """
    height, width = 512, 640
    disc, photo, coarse, plain = disc_scene(height, width, 4)
    fast = refine_depth(coarse, photo, shape=(height, width))
    exact = refine_depth(coarse, photo, shape=(height, width), subsample=1)
    wrong_plain = np.mean((plain > 0.5) != disc)
    assert np.mean((fast > 0.5) != disc) < 0.25 * wrong_plain
    # The subsampled filter moves the edge by a pixel here and there (measured: 0.2 %
    # of the pixels off the disc, against none for the full-size filter and 1.5 % plain).
    assert np.mean((fast > 0.5) != (exact > 0.5)) < 0.005
    assert np.mean((fast > 0.1) & (fast < 0.9)) < 0.01
