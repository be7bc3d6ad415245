"""The ``exemplar`` inpainting method: texture continued behind edges and beyond the frame."""

from __future__ import annotations

import numpy as np
import pytest

from conversion.inpaint import INPAINT_METHODS, InpaintRequest, inpaint
from conversion.inpaint.exemplar import exemplar_layer, periodic_pad
from conversion.inpaint.layered import BackgroundLayer, background_layer, mirror_pad
from conversion.render import render_views


def striped_scene(period: int = 12, width: int = 160, height: int = 48, seed: int = 0):
    """A background with vertical stripes of ``period`` px, a near square in front."""
    rng = np.random.default_rng(seed)
    x = np.arange(width)
    phase = (x % period) < period // 2
    image = np.where(phase[None, :, None], np.array([200, 60, 40]), np.array([30, 90, 200]))
    image = np.broadcast_to(image, (height, width, 3)).astype(np.uint8).copy()
    image = np.clip(image + rng.integers(-3, 4, image.shape), 0, 255).astype(np.uint8)
    disparity = np.zeros((height, width), np.float32)
    disparity[8:40, 60:100] = 6.0
    image[8:40, 60:100] = (240, 240, 240)
    truth = np.where(phase[None, :, None], np.array([200, 60, 40]), np.array([30, 90, 200]))
    return image, disparity, np.broadcast_to(truth, (height, width, 3)).astype(np.uint8)


def test_registered_and_mask_enforced() -> None:
    assert "exemplar" in INPAINT_METHODS
    image, disparity, _ = striped_scene()
    positions = np.array([-3.0, 0.0, 3.0])
    rendered = render_views(image, disparity, positions)
    request = InpaintRequest(image, disparity, positions, rendered, gap=1.0)
    out = inpaint(request, "exemplar")
    assert out.shape == rendered.views.shape
    assert np.array_equal(out[~rendered.holes], rendered.views[~rendered.holes])
    assert (out[rendered.holes] != 0).any()


@pytest.mark.parametrize("period", [10, 14])
def test_stripes_behind_the_foreground_continue(period: int) -> None:
    image, disparity, truth = striped_scene(period)
    layered = background_layer(image, disparity, 3.0)
    plain = exemplar_layer(image, disparity, 3.0, detail_only=False)
    band = layered.band
    assert band.sum() > 100
    error_layered = np.abs(layered.colour[band].astype(int) - truth[band]).mean()
    error_exemplar = np.abs(plain.colour[band].astype(int) - truth[band]).mean()
    # Telea smears the stripes; a copy shifted by a multiple of the period restores them.
    assert error_exemplar < 0.5 * error_layered
    assert error_exemplar < 15
    textured = exemplar_layer(image, disparity, 3.0)  # detail added to the Telea fill
    assert textured.colour[band].astype(float).std() > layered.colour[band].astype(float).std()
    # Depth and band are layered's: only the colour inside the band differs.
    assert np.array_equal(plain.disparity, layered.disparity)
    assert np.array_equal(plain.colour[~band], layered.colour[~band])


def test_periodic_pad_repeats_a_periodic_edge_exactly() -> None:
    period, width = 16, 96
    x = np.arange(width)
    grey = (100 + 80 * np.sin(2 * np.pi * x / period)).astype(np.uint8)
    colour = np.repeat(grey[None, :, None], 10, axis=0).repeat(3, axis=2)
    disparity = np.tile(np.linspace(0, 1, width, dtype=np.float32), (10, 1))
    layer = BackgroundLayer(colour, disparity, np.zeros((10, width), bool))
    pad = 20
    padded, depth = periodic_pad(layer, pad)
    assert padded.shape == (10, width + 2 * pad, 3) and depth.shape == (10, width + 2 * pad)
    assert np.array_equal(padded[:, pad : pad + width], colour)
    extended = (100 + 80 * np.sin(2 * np.pi * np.arange(-pad, width + pad) / period)).astype(
        np.uint8
    )
    assert np.abs(padded[0, :, 0].astype(int) - extended).max() <= 1
    mirrored, _ = mirror_pad(layer, pad)
    assert np.abs(mirrored[0, :, 0].astype(int) - extended).max() > 20  # the mirror is not
    # The disparity travels with the copied colour: each pad column is one source column.
    for j in [*range(pad), *range(pad + width, width + 2 * pad)]:
        source = int(np.argmin(np.abs(disparity[0] - depth[0, j])))
        assert depth[0, j] == disparity[0, source]
        assert np.array_equal(padded[:, j], colour[:, source])


def test_random_inputs_stay_finite_and_in_range() -> None:
    rng = np.random.default_rng(5)
    for _ in range(5):
        height, width = rng.integers(5, 40, 2)
        image = rng.integers(0, 256, (height, width, 3), dtype=np.uint8)
        disparity = rng.uniform(-2, 2, (height, width)).astype(np.float32)
        positions = rng.uniform(-4, 4, 4)
        rendered = render_views(image, disparity, positions)
        request = InpaintRequest(image, disparity, positions, rendered, gap=1.0)
        out = inpaint(request, "exemplar")
        assert out.dtype == np.uint8 and out.shape == rendered.views.shape


@pytest.mark.parametrize("method", [None, "exemplar", "none"])
def test_lfd_views_fills_holes_by_the_convert_default(tmp_path, capsys, method) -> None:
    from conversion.imageio import read_image, write_image
    from lfd.cli import main

    image, disparity, _ = striped_scene()
    write_image(tmp_path / "im.png", image)
    np.save(tmp_path / "d.npy", disparity)
    args = ["views", str(tmp_path / "im.png"), "--depth", str(tmp_path / "d.npy"),
            "--depth-kind", "disparity", "--positions", "-3,3", "--out", str(tmp_path / "v")]  # fmt: skip
    if method is not None:
        args += ["--inpaint", method]
    assert main(args) == 0, capsys.readouterr().err
    assert f"filled with '{method or 'layered'}'" in capsys.readouterr().out
    view = read_image(tmp_path / "v" / "view_00.png")
    mask = read_image(tmp_path / "v" / "mask_00.png")[..., 0] > 0
    assert mask.sum() > 50
    black = (view[mask] == 0).all(axis=1).mean()
    assert black == (1.0 if method == "none" else 0.0)
