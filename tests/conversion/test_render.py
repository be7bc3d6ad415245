"""The renderer: numba kernel == numpy reference == 3D projection; cracks, edges, holes."""

from __future__ import annotations

import numpy as np
import pytest

import conversion.render as render_module
from conversion.geometry import camera_rig, disparity_from_metric, point_cloud
from conversion.render import RENDER_METHODS, render_views
from conversion.render.projection import render_projection
from lfd.errors import InputError


def _scene(rng: np.random.Generator, height: int, width: int) -> np.ndarray:
    """Piecewise-smooth disparity: slanted background, a few blocks, a little noise."""
    d = np.linspace(0, rng.uniform(-2, 2), width, dtype=np.float32)[None, :].repeat(height, 0)
    for _ in range(3):
        y0, x0 = rng.integers(0, height), rng.integers(0, width)
        d[y0 : y0 + rng.integers(2, height), x0 : x0 + rng.integers(2, width)] += rng.uniform(-4, 6)
    return (d + rng.normal(0, 0.05, d.shape)).astype(np.float32)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32])
@pytest.mark.parametrize("seed", range(4))
def test_kernel_equals_the_numpy_reference(dtype: type, seed: int) -> None:
    rng = np.random.default_rng(seed)
    height, width = 13, 37
    image = (rng.random((height, width, 3)) * 250).astype(dtype)
    disparity = _scene(rng, height, width)
    positions = rng.uniform(-2.5, 2.5, 5)
    offset = int(rng.integers(0, 4))
    fast = render_views(image, disparity, positions, offset=offset, return_depth=True)
    slow = render_views(
        image, disparity, positions, method="reference", offset=offset, return_depth=True
    )
    np.testing.assert_array_equal(fast.holes, slow.holes)
    np.testing.assert_array_equal(fast.views, slow.views)
    np.testing.assert_array_equal(fast.depth, slow.depth)


@pytest.mark.parametrize("seed", range(3))
def test_render_equals_a_plain_3d_projection_of_the_point_cloud(seed: int) -> None:
    rng = np.random.default_rng(10 + seed)
    height, width = 17, 41
    z = rng.uniform(0.8, 1.3, (height, width))
    z = np.round(z * 4) / 4  # flat patches and real steps
    z[3:12, 10:22] = rng.uniform(0.5, 0.7)
    colours = rng.random((height, width, 3)).astype(np.float32)
    cameras = camera_rig(7, 40.0, width, height, fov_x=50.0, focal_distance=1.0)
    points = point_cloud(z, cameras[0].fx)
    disparity = disparity_from_metric(z, cameras[0].fx, 1.0)
    fast = render_views(colours, disparity, [c.x for c in cameras])
    for index, camera in enumerate(cameras):
        view, hole = render_projection(points, colours, camera, gap=1.0)
        np.testing.assert_array_equal(hole, fast.holes[index])
        np.testing.assert_allclose(view, fast.views[index], atol=2e-5)


def test_centre_view_is_the_source() -> None:
    rng = np.random.default_rng(3)
    image = rng.integers(0, 256, (9, 12, 3), dtype=np.uint8)
    result = render_views(image, _scene(rng, 9, 12), [0.0])
    np.testing.assert_array_equal(result.views[0], image)
    assert not result.holes.any()


def test_integer_shift_moves_pixels_and_leaves_a_border_strip() -> None:
    rng = np.random.default_rng(4)
    image = rng.integers(1, 256, (5, 20, 3), dtype=np.uint8)
    result = render_views(image, np.full((5, 20), 1.5, np.float32), [2.0])  # shift −3 px
    np.testing.assert_array_equal(result.views[0][:, :17], image[:, 3:])
    assert result.holes[0][:, 17:].all() and not result.holes[0][:, :17].any()


def test_half_pixel_shift_interpolates_within_a_surface() -> None:
    ramp = np.arange(0, 200, 10, dtype=np.float32)[None, :, None].repeat(3, 0).repeat(3, 2)
    result = render_views(ramp, np.full((3, 20), 0.5, np.float32), [1.0])  # x → x − 0.5
    np.testing.assert_allclose(result.views[0][0, :18, 0], ramp[0, :18, 0] + 5.0)


def test_magnified_surface_has_no_cracks_but_the_nearest_baseline_does() -> None:
    # A slanted plane: neighbours spread 1.8 px apart in the view, a crack every pixel
    # for a nearest-pixel warp, none for the splatting renderer.
    width = 40
    disparity = np.tile(-0.8 * np.arange(width, dtype=np.float32), (4, 1))
    image = np.full((4, width, 3), 100, np.uint8)
    splat = render_views(image, disparity, [1.0], out_width=80)
    nearest = render_views(image, disparity, [1.0], method="nearest", out_width=80)
    covered = slice(1, 70)
    assert not splat.holes[0][:, covered].any()
    assert nearest.holes[0][:, covered].mean() > 0.3


def test_depth_edges_stay_sharp_and_open_a_hole_of_the_right_width() -> None:
    image = np.zeros((6, 40, 3), np.uint8)
    image[:, :, 2] = 200  # blue background
    image[:, 15:25] = (220, 30, 30)  # red foreground
    disparity = np.zeros((6, 40), np.float32)
    disparity[:, 15:25] = 3.0
    result = render_views(image, disparity, [-2.0])  # foreground moves right by 6 px
    view, hole = result.views[0], result.holes[0]
    colours = {tuple(c) for c in view[~hole].reshape(-1, 3)}
    assert colours == {(0, 0, 200), (220, 30, 30)}  # no mixed edge colours
    assert hole.sum(axis=1).tolist() == [6] * 6  # the disocclusion behind the left edge
    assert hole[:, 15:21].all()
    np.testing.assert_array_equal(view[:, 21:31], image[:, 15:25])


def test_nearer_surface_wins() -> None:
    image = np.zeros((2, 20, 3), np.uint8)
    image[:, 10:12] = 255
    disparity = np.zeros((2, 20), np.float32)
    disparity[:, 10:12] = 2.0  # near, moves 4 px left over the background
    result = render_views(image, disparity, [2.0])
    assert (result.views[0][:, 6:8] == 255).all()


def test_grey_images_render_grey() -> None:
    result = render_views(np.arange(12, dtype=np.uint8).reshape(3, 4), np.zeros((3, 4)), [0.0, 1.0])
    assert result.views.shape == (2, 3, 4)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"method": "bogus"}, "valid: splat, reference, nearest"),
        ({"gap": 0.0}, "gap"),
        ({"offset": 10}, "offset"),
    ],
)
def test_bad_arguments_are_one_line_errors(kwargs: dict, message: str) -> None:
    with pytest.raises(InputError, match=message):
        render_views(np.zeros((4, 8, 3), np.uint8), np.zeros((4, 8)), [1.0], **kwargs)


def test_unknown_depth_must_be_filled_first() -> None:
    disparity = np.zeros((4, 8))
    disparity[1, 1] = np.nan
    with pytest.raises(InputError, match="unknown"):
        render_views(np.zeros((4, 8, 3), np.uint8), disparity, [1.0])
    with pytest.raises(InputError, match="resize"):
        render_views(np.zeros((4, 8, 3), np.uint8), np.zeros((4, 9)), [1.0])


def test_output_memory_is_bounded(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(render_module, "MAX_RENDER_BYTES", 10_000)
    with pytest.raises(InputError, match="GiB limit"):
        render_views(np.zeros((40, 80, 3), np.uint8), np.zeros((40, 80)), np.zeros(5))


def test_registry_lists_the_methods() -> None:
    assert set(RENDER_METHODS) == {"splat", "reference", "nearest"}
