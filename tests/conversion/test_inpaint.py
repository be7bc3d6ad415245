"""Inpainting: mask-guided (outside the mask nothing changes), layered = consistent."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import conversion.inpaint as inpaint_module
from conversion.inpaint import INPAINT_METHODS, InpaintRequest, inpaint, method_available
from conversion.inpaint.layered import background_layer, render_layered
from conversion.render import render_views
from lfd.errors import BackendUnavailableError, InputError


def _scene(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A red foreground block over a textured green/blue background at the focal plane."""
    rng = np.random.default_rng(seed)
    height, width = 24, 48
    image = np.zeros((height, width, 3), np.uint8)
    image[..., 1] = 90 + 60 * ((np.arange(width) // 3) % 2)[None, :]
    image[..., 2] = rng.integers(120, 200, (height, width))
    image[6:18, 18:30] = (230, 20, 20)
    disparity = np.zeros((height, width), np.float32)
    disparity[6:18, 18:30] = 2.5
    return image, disparity


def _request(positions: np.ndarray, seed: int = 0) -> InpaintRequest:
    image, disparity = _scene(seed)
    rendered = render_views(image, disparity, positions, return_depth=True)
    return InpaintRequest(image, disparity, positions, rendered, gap=1.0)


POSITIONS = np.linspace(-2.0, 2.0, 5)


@pytest.mark.parametrize("method", ["none", "telea", "ns", "layered"])
def test_pixels_outside_the_mask_never_change(method: str) -> None:
    request = _request(POSITIONS)
    out = inpaint(request, method)
    holes = request.rendered.holes
    assert holes.any()
    np.testing.assert_array_equal(out[~holes], request.rendered.views[~holes])


@pytest.mark.parametrize("method", ["telea", "ns", "layered"])
def test_holes_are_filled(method: str) -> None:
    request = _request(POSITIONS)
    filled = inpaint(request, method)[request.rendered.holes].astype(int)
    assert (filled.sum(axis=1) > 0).all()  # nothing left black


def test_layered_fills_from_the_background_where_per_view_inpainting_bleeds() -> None:
    # The background has no red: red in a fill is foreground bleeding into it.
    request = _request(POSITIONS)
    holes = request.rendered.holes
    red = {m: inpaint(request, m)[holes][:, 0].astype(float).mean() for m in ("telea", "layered")}
    assert red["layered"] < 5, red
    assert red["telea"] > 4 * red["layered"] + 20, red


def test_none_leaves_holes_black() -> None:
    request = _request(POSITIONS)
    assert (inpaint(request, "none")[request.rendered.holes] == 0).all()


def test_layered_fill_is_the_same_in_every_view() -> None:
    # The background sits at the focal plane (it does not move), so a consistent fill
    # shows the same pixel wherever two views both had a hole.
    request = _request(POSITIONS)
    out = inpaint(request, "layered")
    telea = inpaint(request, "telea")
    holes = request.rendered.holes
    worst_layered = worst_telea = 0
    for i in range(len(POSITIONS)):
        for j in range(len(POSITIONS)):
            both = holes[i] & holes[j]
            if both.any():
                worst_layered = max(
                    worst_layered, np.abs(out[i][both].astype(int) - out[j][both]).max()
                )
                worst_telea = max(
                    worst_telea, np.abs(telea[i][both].astype(int) - telea[j][both]).max()
                )
    assert worst_layered == 0
    assert worst_telea > 0  # per-view inpainting is not consistent


def test_layered_render_equals_the_plain_render_outside_its_holes() -> None:
    image, disparity = _scene(3)
    plain = render_views(image, disparity, POSITIONS)
    layered = render_layered(image, disparity, POSITIONS)
    np.testing.assert_array_equal(layered.holes, plain.holes)
    np.testing.assert_array_equal(layered.views[~plain.holes], plain.views[~plain.holes])


def test_background_band_covers_the_widest_gap() -> None:
    image, disparity = _scene()
    layer = background_layer(image, disparity, 2.0, margin=0)
    # Δd = 2.5, max |p| = 2: gaps of 5 px open beside both vertical edges of the block.
    row = layer.band[10]
    assert row[18:23].all() and row[25:30].all() and not row[:18].any() and not row[30:].any()
    assert (layer.disparity[layer.band] == 0).all()
    assert not layer.band[:6].any()  # no horizontal edge above the block opens a gap


def test_unknown_method_lists_the_valid_ones() -> None:
    with pytest.raises(InputError, match="valid: none, telea, ns, layered, diffusion"):
        inpaint(_request(POSITIONS), "bogus")


def test_layered_rejects_an_unknown_inner_method() -> None:
    with pytest.raises(InputError, match="inner"):
        inpaint(_request(POSITIONS), "layered", inner="bogus")


def test_missing_diffusion_backend_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(
        INPAINT_METHODS,
        "diffusion",
        ("conversion.inpaint._absent_for_test", "inpaint", (), "pip install x"),
    )
    with pytest.raises(BackendUnavailableError, match="diffusion"):
        inpaint(_request(POSITIONS), "diffusion")
    assert not method_available("diffusion")


def test_diffusion_needs_its_libraries(monkeypatch: pytest.MonkeyPatch) -> None:
    # Installed or not here, the libraries are made absent (a None entry blocks an import).
    for library in ("diffusers", "torch"):
        monkeypatch.setitem(sys.modules, library, None)
    with pytest.raises(BackendUnavailableError, match="not installed"):
        inpaint_module._load("diffusion")
