"""The ``continuation`` fill: the background's own repeat behind objects and beyond the frame."""

from __future__ import annotations

import numpy as np
import pytest

from conversion.inpaint import INPAINT_METHODS, ExtendedFill, InpaintRequest, inpaint
from conversion.inpaint.continuation import (
    _lag_costs,
    continuation_layer,
    render_continued,
    repeat_pad,
    row_block_offsets,
)
from conversion.inpaint.continuation import inpaint as continuation_inpaint
from conversion.inpaint.layered import BackgroundLayer, background_layer, mirror_pad
from conversion.render import render_views
from lfd.errors import InputError


def tiled(period: int, width: int, height: int, seed: int = 0) -> np.ndarray:
    """A random texture that repeats every ``period`` columns (no other structure)."""
    rng = np.random.default_rng(seed)
    tile = rng.integers(20, 236, (height, period, 3))
    return np.tile(tile, (1, width // period + 1, 1))[:, :width].astype(np.uint8)


def object_scene(period: int = 16, width: int = 192, height: int = 40, seed: int = 0):
    """A tiled background at disparity 0 and a flat grey square at disparity 6 in front.

    Returns the picture, its disparity and the background alone (the truth behind it).
    """
    background = tiled(period, width, height, seed)
    image = background.copy()
    disparity = np.zeros((height, width), np.float32)
    image[8:32, 80:104] = (128, 128, 128)
    disparity[8:32, 80:104] = 6.0
    return image, disparity, background


def test_lag_costs_equal_the_plain_sums_on_random_inputs() -> None:
    rng = np.random.default_rng(3)
    for _ in range(5):
        height, width = rng.integers(2, 9), rng.integers(5, 40)
        grey = rng.uniform(0, 255, (height, width)).astype(np.float32)
        valid = rng.random((height, width)) < 0.7
        cost, pairs = _lag_costs(grey, valid)
        for delta in range(width):
            both = valid[:, : width - delta] & valid[:, delta:]
            diff = grey[:, : width - delta].astype(np.float64) - grey[:, delta:]
            np.testing.assert_allclose(
                cost[:, delta], np.where(both, diff * diff, 0).sum(axis=1), rtol=1e-7, atol=1e-4
            )
            np.testing.assert_array_equal(pairs[:, delta], both.sum(axis=1))


@pytest.mark.parametrize("period", [11, 16, 29])
def test_the_repeat_of_a_tiled_background_is_found(period: int) -> None:
    grey = tiled(period, 160, 24, seed=period).mean(axis=2).astype(np.float32)
    offsets = row_block_offsets(grey, np.ones(grey.shape, bool), np.ones(24, bool))
    assert set(offsets.tolist()) == {period}


def test_smooth_or_random_backgrounds_have_no_repeat() -> None:
    rng = np.random.default_rng(1)
    x = np.linspace(0, 1, 160)
    gradient = np.broadcast_to(40 + 150 * x**1.5, (24, 160)).astype(np.float32)
    noise = rng.uniform(0, 255, (24, 160)).astype(np.float32)
    everywhere = np.ones((24, 160), bool)
    for grey in (gradient, noise, gradient + rng.normal(0, 2, (24, 160)).astype(np.float32)):
        assert not row_block_offsets(grey, everywhere, np.ones(24, bool)).any()


def test_hidden_background_is_restored_from_both_sides() -> None:
    image, disparity, background = object_scene()
    # Views up to p = 6: gaps of 36 px, wider than the 24 px object: the band covers it.
    layered = background_layer(image, disparity, 6.0)
    continued = continuation_layer(image, disparity, 6.0)
    band = layered.band
    assert band[8:32, 80:104].all()
    np.testing.assert_array_equal(continued.band, band)
    np.testing.assert_array_equal(continued.disparity, layered.disparity)
    np.testing.assert_array_equal(continued.colour[~band], layered.colour[~band])
    error_layered = np.abs(layered.colour[band].astype(int) - background[band]).mean()
    error_continued = np.abs(continued.colour[band].astype(int) - background[band]).mean()
    # Telea smears the texture; the repeat copies the real pixels (exact, seam correction 0).
    assert error_layered > 20
    assert error_continued < 1.0


def test_backgrounds_that_do_not_repeat_keep_the_layered_fill() -> None:
    rng = np.random.default_rng(5)
    image, disparity, _ = object_scene()
    image[disparity == 0] = rng.integers(0, 256, (int((disparity == 0).sum()), 3))
    layered = background_layer(image, disparity, 6.0)
    # guard=0: no masked fringe, so what is left is exactly the layered fill.
    np.testing.assert_array_equal(
        continuation_layer(image, disparity, 6.0, guard=0).colour, layered.colour
    )


def test_narrow_holes_keep_the_layered_fill() -> None:
    image, disparity, _ = object_scene()
    # p = 0.5: 3 px gaps, below large_px.
    layered = background_layer(image, disparity, 0.5)
    assert layered.band.any()
    np.testing.assert_array_equal(
        continuation_layer(image, disparity, 0.5, guard=0).colour, layered.colour
    )
    guarded = continuation_layer(image, disparity, 0.5)
    np.testing.assert_array_equal(guarded.colour[~layered.band], layered.colour[~layered.band])


def test_repeat_pad_continues_a_tiled_edge_exactly_and_mirrors_otherwise() -> None:
    period, width, pad = 14, 150, 40
    wide = tiled(period, width + 2 * pad, 16, seed=2)
    # Phase so that the picture starts at a multiple of the period (truth = the wider tile).
    picture = wide[:, pad : pad + width]
    layer = BackgroundLayer(picture, np.zeros((16, width), np.float32), np.zeros((16, width), bool))
    colour, depth = repeat_pad(layer, pad)
    np.testing.assert_array_equal(colour, wide)
    assert colour.shape == (16, width + 2 * pad, 3) and depth.shape == (16, width + 2 * pad)
    rng = np.random.default_rng(8)
    noise = rng.integers(0, 256, (16, width, 3)).astype(np.uint8)  # no repeat: mirrored
    plain = BackgroundLayer(noise, layer.disparity, layer.band)
    colour, _ = repeat_pad(plain, pad)
    np.testing.assert_array_equal(colour, mirror_pad(plain, pad)[0])


def test_a_foreground_cut_by_the_frame_edge_keeps_covering_the_background() -> None:
    width, height, pad = 160, 32, 60
    # The truth: a wide picture where a flat orange object spans the right frame edge.
    wide = tiled(16, width + pad, height, seed=4)
    wide_disparity = np.zeros((height, width + pad), np.float32)
    wide[6:26, 130:200] = (240, 120, 10)
    wide_disparity[6:26, 130:200] = 8.0
    image, disparity = wide[:, :width].copy(), wide_disparity[:, :width].copy()
    positions = np.array([0.0, 3.0, 6.0])  # content moves left: the unseen part comes in
    truth = render_views(wide, wide_disparity, positions, out_width=width).views
    rendered = render_views(image, disparity, positions, return_depth=True)
    request = InpaintRequest(image, disparity, positions, rendered, gap=1.0)
    assert "continuation" in INPAINT_METHODS
    result = continuation_inpaint(request)
    assert isinstance(result, ExtendedFill)
    covered = result.covered
    # At p = 6 the object lands at 82..152 (48 px left); the plain render draws it only
    # to 112 and shows the background at 112..130 there (seen past it in the picture),
    # 130..152 is a hole: the continued object covers the first and fills the second.
    assert covered[2][6:26, 113:129].all()
    assert covered[2].sum() <= 20 * 20
    assert not covered[0].any()
    assert (result.views[covered] == (240, 120, 10)).all()
    assert (truth[covered] == (240, 120, 10)).all()
    out = inpaint(request, "continuation")
    changed = rendered.holes | covered
    np.testing.assert_array_equal(out[~changed], rendered.views[~changed])
    layered = inpaint(request, "layered")
    object_truth = (truth == (240, 120, 10)).all(axis=-1)
    hits = {m: ((v == (240, 120, 10)).all(axis=-1) & object_truth).sum() for m, v in
            (("layered", layered), ("continuation", out))}  # fmt: skip
    assert hits["continuation"] > hits["layered"] + 400


def test_render_continued_equals_the_plain_render_outside_holes_and_covered() -> None:
    image, disparity, _ = object_scene()
    positions = np.linspace(-6.0, 6.0, 5)
    layer = continuation_layer(image, disparity, 6.0)
    views, holes, covered = render_continued(image, disparity, positions, layer)
    plain = render_views(image, disparity, positions)
    np.testing.assert_array_equal(holes, plain.holes)
    keep = ~(holes | covered)
    np.testing.assert_array_equal(views[keep], plain.views[keep])
    assert (views[holes].sum(axis=-1) > 0).all()


def test_through_the_pipeline_and_against_the_layered_fill() -> None:
    from conversion.pipeline import render_views as pipeline_views

    image, disparity, background = object_scene()
    positions = np.linspace(-6.0, 6.0, 5)
    views = {m: pipeline_views(image, disparity, positions, inpaint=m, grow=0).views
             for m in ("layered", "continuation")}  # fmt: skip
    truth = render_views(background, np.zeros_like(disparity), positions).views
    holes = render_views(image, disparity, positions).holes
    errors = {m: np.abs(v[holes].astype(int) - truth[holes]).mean() for m, v in views.items()}
    assert errors["continuation"] < 0.25 * errors["layered"], errors


@pytest.mark.parametrize(
    "options",
    [{"repeat": 0.0}, {"repeat": 1.5}, {"large_px": 0}, {"block": 0}, {"min_offset": 0}],
)
def test_bad_options_are_one_line_errors(options: dict) -> None:
    image, disparity, _ = object_scene()
    positions = np.array([-6.0, 6.0])
    request = InpaintRequest(image, disparity, positions, render_views(image, disparity, positions),
                             gap=1.0)  # fmt: skip
    with pytest.raises(InputError):
        inpaint(request, "continuation", **options)


def test_a_covered_mask_of_the_wrong_shape_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    import conversion.inpaint.continuation as continuation

    image, disparity, _ = object_scene()
    positions = np.array([-6.0, 6.0])
    rendered = render_views(image, disparity, positions)
    request = InpaintRequest(image, disparity, positions, rendered, gap=1.0)
    monkeypatch.setattr(continuation, "inpaint",
                        lambda request: ExtendedFill(rendered.views, np.zeros((1, 2), bool)))  # fmt: skip
    with pytest.raises(InputError, match="covered mask"):
        inpaint(request, "continuation")


def test_a_coarse_depth_edge_does_not_smear_the_foreground_colour_into_the_band() -> None:
    # A red object whose depth map stops 2 px short of its edge (a coarse phone depth):
    # those red pixels sit at background depth, right beside the band.
    rng = np.random.default_rng(7)
    height, width = 40, 160
    image = np.zeros((height, width, 3), np.uint8)
    image[..., 1] = rng.integers(100, 140, (height, width))  # green, no repeat
    image[..., 2] = rng.integers(60, 90, (height, width))
    image[8:32, 60:100] = (230, 20, 20)
    disparity = np.zeros((height, width), np.float32)
    disparity[8:32, 62:98] = 6.0
    layered = background_layer(image, disparity, 5.0)
    band = layered.band
    guarded = continuation_layer(image, disparity, 5.0)
    unguarded = continuation_layer(image, disparity, 5.0, guard=0)
    np.testing.assert_array_equal(unguarded.colour, layered.colour)
    red = {name: layer.colour[band][:, 0].astype(float).mean()
           for name, layer in (("layered", layered), ("guarded", guarded))}  # fmt: skip
    assert red["layered"] > 60, red  # the red fringe carried into the band
    assert red["guarded"] < 25, red  # the band continues the green background


@pytest.mark.parametrize(
    ("height", "width", "positions"),
    [(1, 1, [0.0]), (1, 7, [-3.0, 3.0]), (5, 2, [-1.0, 0.0, 1.0]), (3, 40, [0.0, 0.0]),
     (20, 33, [-40.0, 40.0])],
)  # fmt: skip
def test_degenerate_sizes_and_positions_fill_every_hole(
    height: int, width: int, positions: list[float]
) -> None:
    rng = np.random.default_rng(height * 100 + width)
    image = rng.integers(0, 256, (height, width, 3)).astype(np.uint8)
    disparity = rng.choice([0.0, 4.0], (height, width)).astype(np.float32)
    where = np.array(positions)
    rendered = render_views(image, disparity, where, return_depth=True)
    out = inpaint(InpaintRequest(image, disparity, where, rendered, gap=1.0), "continuation")
    assert out.shape == rendered.views.shape and out.dtype == np.uint8
    if rendered.holes.any() and width > 1:
        assert (out[rendered.holes].astype(int).sum(axis=-1) > 0).all()
