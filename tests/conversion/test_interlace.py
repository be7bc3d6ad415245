"""The interlacer: the formula (scalar oracle), real calibrations, fast == reference, bad input.

The scalar oracle :func:`scalar_phase` is written here from the formula in
``looking-glass-notes.md`` §4.2–4.3 with :mod:`math`, independently of the numpy code;
its operations are in the same order, so it agrees with the reference bit for bit.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conversion.interlace import FILTERS, INTERLACE_METHODS, interlace
from conversion.interlace import fast as fast_module
from conversion.interlace.fast import interlace_fast, numba_available, plan_for
from conversion.interlace.reference import interlace_reference
from conversion.quilt import QuiltLayout, tile_origin
from lfd.errors import BackendUnavailableError, InputError, ProfileError
from lfd.profiles.render import (
    RenderParameters,
    channel_source_indices,
    effective_pitch,
    subpixel_width,
    tilt,
)

CALIBRATIONS = Path("looking_glass_calibration") / "verbatim"
PORTRAIT = CALIBRATIONS / "ShinghoiXu__Processing2Hologram__LKG_calibration__visual.json"
GEN3_16 = CALIBRATIONS / "mistergiantmedia__QuiltConverter__visual.json"

BACKENDS = ["numpy", "numba"] if numba_available() else ["numpy"]
# The CPU methods; "gpu" needs an X display and a GL context: tests/conversion/test_interlace_gpu.py.
CPU_METHODS = [method for method in INTERLACE_METHODS if method != "gpu"]


# --- the scalar oracle ------------------------------------------------------------------


def scalar_phase(params: RenderParameters, x: int, y: int, c: int) -> float:
    """Lens phase f of physical subpixel c of pixel (x, y), after inv_view (y = 0 is the top)."""
    width, height = params.width, params.height
    u = (x + 0.5) / width
    v = 1.0 - (y + 0.5) / height
    if params.cell_pattern_mode > 0 and params.cells:
        px, py = x, int(v * height)
        mode = params.cell_pattern_mode
        cell = {
            1: 0 if px % 2 == py % 2 else 1,
            2: px % 2,
            3: (py + 2 * (px % 2)) % 4,
            4: py % 2,
        }[mode] % len(params.cells)
        dx, dy = params.cells[cell][2 * c], params.cells[cell][2 * c + 1]
        u_c, v_c = u + dx / width, v + dy / height
    else:
        u_c, v_c = u + c * params.subp, v
    z = (u_c + v_c * params.tilt) * params.pitch - params.center
    f = z - math.floor(z)
    return 1.0 - f if params.inv_view else f


def scalar_view(params: RenderParameters, n_views: int, x: int, y: int, c: int) -> int:
    """Nearest view of physical subpixel c: min(floor(f·N), N − 1)."""
    return min(math.floor(scalar_phase(params, x, y, c) * n_views), n_views - 1)


def scalar_output(
    params: RenderParameters, layout: QuiltLayout, quilt: np.ndarray, x: int, y: int, filter: str
) -> list[int]:
    """The output RGB of pixel (x, y), from the formula, one subpixel at a time."""
    n_views = layout.view_count
    u = (x + 0.5) / params.width
    v = 1.0 - (y + 0.5) / params.height
    column = min(math.floor(u * layout.tile_width), layout.tile_width - 1)
    row_from_bottom = min(math.floor(v * layout.tile_height), layout.tile_height - 1)

    def texel(view: int, channel: int) -> int:
        top, left = tile_origin(layout, view)
        return int(quilt[top + layout.tile_height - 1 - row_from_bottom, left + column, channel])

    rgb = []
    for channel, source in enumerate((params.red_index, 1, params.blue_index)):
        scaled = scalar_phase(params, x, y, source) * n_views
        k = min(math.floor(scaled), n_views - 1)
        if filter == "nearest":
            rgb.append(texel(k, channel))
        else:
            weight = scaled - k
            k_next = min(k + 1, n_views - 1)
            value = (1.0 - weight) * texel(k, channel) + weight * texel(k_next, channel)
            rgb.append(math.floor(value + 0.5))
    return rgb


# --- helpers --------------------------------------------------------------------------


def make_params(
    width: int,
    height: int,
    *,
    pitch: float,
    slope: float,
    center: float,
    dpi: float,
    inv_view: bool,
    flip_subp: bool = False,
    flip_image_x: bool = False,
    cell_pattern_mode: int = 0,
    cells: tuple = (),
) -> RenderParameters:
    """RenderParameters from raw calibration fields (the derivations of lfd.profiles.render)."""
    red_index, blue_index = channel_source_indices(flip_subp)
    return RenderParameters(
        width=width,
        height=height,
        pitch=effective_pitch(pitch, width, dpi, slope),
        tilt=tilt(width, height, slope, flip_image_x),
        subp=subpixel_width(width),
        center=center,
        inv_view=inv_view,
        red_index=red_index,
        blue_index=blue_index,
        cell_pattern_mode=cell_pattern_mode if cells else 0,
        cells=tuple(cells),
    )


def view_number_quilt(layout: QuiltLayout, dtype: type[np.generic] = np.uint8) -> np.ndarray:
    """A quilt whose every tile is filled with its own view number (unused strip: 255)."""
    quilt = np.full((layout.height, layout.width, 3), 255, dtype=dtype)
    for view in range(layout.view_count):
        top, left = tile_origin(layout, view)
        quilt[top : top + layout.tile_height, left : left + layout.tile_width] = view
    return quilt


def load_calibration(shared_data: Path, relative: Path) -> dict:
    return json.loads((shared_data / relative).read_text())


def portrait_params(shared_data: Path) -> RenderParameters:
    cal = load_calibration(shared_data, PORTRAIT)
    return make_params(
        int(cal["screenW"]["value"]),
        int(cal["screenH"]["value"]),
        pitch=cal["pitch"]["value"],
        slope=cal["slope"]["value"],
        center=cal["center"]["value"],
        dpi=cal["DPI"]["value"],
        inv_view=bool(cal["invView"]["value"]),
        flip_subp=bool(cal["flipSubp"]["value"]),
        flip_image_x=bool(cal["flipImageX"]["value"]),
    )


def gen3_params(shared_data: Path) -> RenderParameters:
    cal = load_calibration(shared_data, GEN3_16)
    cells = tuple(
        tuple(
            float(cell[key])
            for key in ("ROffsetX", "ROffsetY", "GOffsetX", "GOffsetY", "BOffsetX", "BOffsetY")
        )
        for cell in cal["subpixelCells"]
    )
    return make_params(
        int(cal["screenW"]["value"]),
        int(cal["screenH"]["value"]),
        pitch=cal["pitch"]["value"],
        slope=cal["slope"]["value"],
        center=cal["center"]["value"],
        dpi=cal["DPI"]["value"],
        inv_view=bool(cal["invView"]["value"]),
        cell_pattern_mode=int(cal["CellPatternMode"]["value"]),
        cells=cells,
    )


# --- derived values -------------------------------------------------------------------


def test_derived_values_match_horinohs_stored_go_values() -> None:
    # horinoh stores pitch' 234.218, tilt -0.26678, subp 2.31481e-4 for a Go (1440x2560,
    # DPI 491). subp is 1/(3W) exactly.
    assert subpixel_width(1440) == pytest.approx(2.31481e-4, rel=1e-5)
    # The Go *template* lens (pitch 80.7, slope -6.3) gives pitch' 233.75 and tilt -0.2822,
    # so the stored values come from a calibrated unit. Solving tilt = H/(W·slope) for the
    # slope and pitch' = pitch·W/DPI·cos(atan(1/slope)) for the pitch gives one consistent
    # lens within 0.1 % of the template pitch: the cos(atan(1/slope)) factor is needed (without
    # it the pitch would be 79.86, 1 % off).
    slope = 2560 / (1440 * -0.26678)
    pitch = 234.218 / (1440 / 491 * math.cos(math.atan(1 / slope)))
    assert tilt(1440, 2560, slope) == pytest.approx(-0.26678, rel=1e-9)
    assert effective_pitch(pitch, 1440, 491, slope) == pytest.approx(234.218, rel=1e-9)
    assert pitch == pytest.approx(80.7, rel=1e-3)
    pitch_without_cos = 234.218 / (1440 / 491)
    assert abs(pitch_without_cos / 80.7 - 1) > 0.01
    # The template itself, for the record.
    assert effective_pitch(80.7, 1440, 491, -6.3) == pytest.approx(233.7498, rel=1e-6)
    assert tilt(1440, 2560, -6.3) == pytest.approx(-0.282187, rel=1e-5)


def test_portrait_derived_values(shared_data: Path) -> None:
    params = portrait_params(shared_data)
    assert params.pitch == pytest.approx(246.768575598, rel=1e-10)
    assert params.tilt == pytest.approx(-0.186680997750, rel=1e-10)
    assert params.subp == pytest.approx(1 / 4608)
    assert (params.red_index, params.blue_index, params.inv_view) == (0, 2, True)


# --- known answers on real calibrations -------------------------------------------------


# Hand-computed from the formula (z = (u + c·subp + v·tilt)·pitch' − center, f = 1 − frac(z),
# view = floor(48·f)) for the Portrait LKG-PORT-05935; values of 48·f in the comments.
PORTRAIT_VIEWS = {
    (0, 0): (21, 18, 16),  # 21.546, 18.976, 16.405
    (1535, 0): (40, 37, 35),  # 40.366, 37.796, 35.225
    (0, 2047): (19, 16, 14),  # 19.410, 16.839, 14.269
    (1535, 2047): (38, 35, 33),  # 38.230, 35.659, 33.089
    (768, 1024): (1, 46, 44),  # 1.492, 46.922, 44.351
    (100, 1500): (30, 28, 25),  # 30.851, 28.281, 25.710
}


@pytest.mark.parametrize("method", CPU_METHODS)
def test_portrait_known_answers(shared_data: Path, method: str) -> None:
    params = portrait_params(shared_data)
    layout = QuiltLayout(8, 6, 3360, 3360, 0.75)
    quilt = view_number_quilt(layout)
    image = interlace(quilt, params, layout, method=method)
    assert image.shape == (2048, 1536, 3) and image.dtype == np.uint8
    for (x, y), views in PORTRAIT_VIEWS.items():
        assert tuple(image[y, x]) == views, (x, y)
        assert tuple(scalar_view(params, 48, x, y, c) for c in range(3)) == views
    rng = np.random.default_rng(7)
    for x, y in zip(rng.integers(0, 1536, 200), rng.integers(0, 2048, 200), strict=True):
        assert image[y, x].tolist() == [scalar_view(params, 48, x, y, c) for c in range(3)]


def test_portrait_linear_known_answers(shared_data: Path) -> None:
    # With tile value = view number, the blend of views k and k+1 is k + weight, rounded.
    params = portrait_params(shared_data)
    layout = QuiltLayout(8, 6, 3360, 3360, 0.75)
    quilt = view_number_quilt(layout)
    reference = interlace(quilt, params, layout, method="reference", filter="linear")
    fast = interlace(quilt, params, layout, method="fast", filter="linear")
    assert tuple(reference[0, 0]) == (22, 19, 16)  # 21.546 -> 22, 18.976 -> 19, 16.405 -> 16
    assert tuple(reference[1024, 768]) == (1, 47, 44)  # 1.492, 46.922, 44.351
    for x, y in [(0, 0), (1535, 2047), (333, 777), (1200, 5)]:
        assert reference[y, x].tolist() == scalar_output(params, layout, quilt, x, y, "linear")
    assert np.abs(fast.astype(int) - reference).max() <= 1


def test_gen3_16_inch_cells_known_answers(shared_data: Path) -> None:
    params = gen3_params(shared_data)
    assert params.cell_pattern_mode == 2 and len(params.cells) == 2
    assert params.inv_view is False
    layout = QuiltLayout(7, 7, 5999, 5999, 16 / 9)
    quilt = view_number_quilt(layout)
    image = interlace(quilt, params, layout, method="fast")
    np.testing.assert_array_equal(image, interlace(quilt, params, layout, method="reference"))
    # Hand-computed (49 views, no inversion, view = floor(49·frac(z))): pixel (0, 0) is in
    # cell 0 (x even), (1, 0) in cell 1 (x odd). For (0, 0) red: u + dx/W = 4.9479e-5,
    # v + dy/H = 0.999884, z = (4.9479e-5 − 0.999884·0.0820558)·600.817 + 0.26517 = −48.9999,
    # frac 0.0001: view 0, just past the boundary. 49·frac per channel in the comments.
    expected = {
        (0, 0): (0, 4, 2),  # 0.005, 4.528, 2.941
        (1, 0): (8, 12, 10),  # 8.231, 12.754, 10.048
        (1920, 1080): (2, 7, 5),  # 2.887, 7.410, 5.823
    }
    for (x, y), views in expected.items():
        assert tuple(image[y, x]) == views, (x, y)
        assert tuple(scalar_view(params, 49, x, y, c) for c in range(3)) == views
    # The cells matter: without them (plain RGB stripe) many subpixels pick other views.
    plain = RenderParameters(**{**_fields(params), "cell_pattern_mode": 0, "cells": ()})
    assert (interlace(quilt, plain, layout) != image).mean() > 0.3


def _fields(params: RenderParameters) -> dict:
    return {name: getattr(params, name) for name in RenderParameters.__slots__}


# --- geometry: texel addressing and orientation ----------------------------------------


@pytest.mark.parametrize("filter", FILTERS)
@pytest.mark.parametrize("method", CPU_METHODS)
def test_one_view_of_panel_size_comes_out_unchanged(method: str, filter: str) -> None:
    # One view: every subpixel shows view 0 at its own texel, whatever the lens does.
    params = make_params(13, 9, pitch=47.0, slope=-7.3, center=0.3, dpi=20, inv_view=True)
    quilt = np.random.default_rng(3).integers(0, 65536, (9, 13, 3), dtype=np.uint16)
    out = interlace(quilt, params, QuiltLayout(1, 1, 13, 9), method=method, filter=filter)
    np.testing.assert_array_equal(out, quilt)


def test_tile_is_scaled_by_nearest_texel_with_view_zero_bottom_left() -> None:
    # Two views side by side, each 3x2 texels, on a 6x4 panel: each texel covers 2x2 pixels.
    params = make_params(6, 4, pitch=0.0, slope=-7.0, center=0.0, dpi=100, inv_view=False)
    layout = QuiltLayout(2, 1, 6, 2)
    quilt = np.zeros((2, 6, 3), np.uint8)
    quilt[:, :3, 0] = [[1, 2, 3], [4, 5, 6]]  # view 0 (left tile), row 0 = top of the view
    quilt[:, 3:, 0] = 99  # view 1
    # pitch 0 and center 0: z = 0, f = 0, every subpixel shows view 0.
    out = interlace(quilt, params, layout)
    expected = np.repeat(np.repeat(quilt[:, :3, 0], 2, axis=0), 2, axis=1)
    np.testing.assert_array_equal(out[:, :, 0], expected)


@pytest.mark.parametrize("filter", FILTERS)
@pytest.mark.parametrize("method", CPU_METHODS)
def test_phase_one_is_clamped_to_the_last_view(method: str, filter: str) -> None:
    # z = 0 everywhere; with inv_view f = 1 − 0 = 1 and floor(1·N) = N is clamped to N − 1.
    layout = QuiltLayout(3, 2, 6, 4)
    quilt = view_number_quilt(layout)
    inverted = make_params(5, 4, pitch=0.0, slope=-7.0, center=0.0, dpi=100, inv_view=True)
    assert np.all(interlace(quilt, inverted, layout, method=method, filter=filter) == 5)
    upright = make_params(5, 4, pitch=0.0, slope=-7.0, center=0.0, dpi=100, inv_view=False)
    assert np.all(interlace(quilt, upright, layout, method=method, filter=filter) == 0)


def test_flip_subp_swaps_the_views_feeding_red_and_blue() -> None:
    layout = QuiltLayout(8, 6, 48, 36)
    quilt = view_number_quilt(layout)
    rgb = make_params(40, 30, pitch=52.0, slope=-7.0, center=0.5, dpi=40, inv_view=True)
    bgr = make_params(
        40, 30, pitch=52.0, slope=-7.0, center=0.5, dpi=40, inv_view=True, flip_subp=True
    )
    a, b = interlace(quilt, rgb, layout), interlace(quilt, bgr, layout)
    np.testing.assert_array_equal(a[..., 0], b[..., 2])
    np.testing.assert_array_equal(a[..., 2], b[..., 0])
    np.testing.assert_array_equal(a[..., 1], b[..., 1])
    assert (a[..., 0] != a[..., 2]).any()


# --- property tests: fast == reference -------------------------------------------------


@st.composite
def render_cases(draw: st.DrawFn) -> tuple[RenderParameters, QuiltLayout, np.ndarray]:
    width, height = draw(st.integers(7, 64)), draw(st.integers(7, 64))
    slope = draw(st.floats(0.3, 12.0)) * draw(st.sampled_from([-1, 1]))
    mode = draw(st.integers(0, 4))
    offsets = st.floats(-0.6, 0.6, allow_subnormal=False)
    cells = tuple(
        tuple(draw(offsets) for _ in range(6))
        for _ in range(draw(st.integers(0, 4)) if mode else 0)
    )
    params = make_params(
        width,
        height,
        pitch=draw(st.floats(0.0, 120.0)),
        slope=slope,
        center=draw(st.floats(-3.0, 3.0)),
        dpi=draw(st.floats(5.0, 400.0)),
        inv_view=draw(st.booleans()),
        flip_subp=draw(st.booleans()),
        flip_image_x=draw(st.booleans()),
        cell_pattern_mode=mode,
        cells=cells,
    )
    columns, rows = draw(st.integers(1, 8)), draw(st.integers(1, 8))
    layout = QuiltLayout(
        columns,
        rows,
        draw(st.integers(columns, columns * 12 + 7)),  # any width: often not divisible
        draw(st.integers(rows, rows * 12 + 7)),
    )
    dtype = draw(st.sampled_from([np.uint8, np.uint16]))
    seed = draw(st.integers(0, 2**32 - 1))
    top = np.iinfo(dtype).max
    quilt = np.random.default_rng(seed).integers(
        0, top + 1, (layout.height, layout.width, 3), dtype=dtype
    )
    return params, layout, quilt


PROPERTY_SETTINGS = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)


@PROPERTY_SETTINGS
@given(case=render_cases())
def test_fast_equals_reference_on_nearest(case) -> None:
    params, layout, quilt = case
    reference = interlace_reference(quilt, params, layout, filter="nearest")
    for backend in BACKENDS:
        fast = interlace_fast(quilt, params, layout, filter="nearest", backend=backend)
        assert fast.dtype == quilt.dtype and fast.shape == (params.height, params.width, 3)
        np.testing.assert_array_equal(fast, reference, err_msg=backend)


@PROPERTY_SETTINGS
@given(case=render_cases())
def test_fast_is_within_one_code_value_of_reference_on_linear(case) -> None:
    params, layout, quilt = case
    reference = interlace_reference(quilt, params, layout, filter="linear")
    for backend in BACKENDS:
        fast = interlace_fast(quilt, params, layout, filter="linear", backend=backend)
        assert fast.dtype == quilt.dtype
        assert np.abs(fast.astype(np.int64) - reference.astype(np.int64)).max() <= 1, backend


@settings(max_examples=25, deadline=None)
@given(case=render_cases(), data=st.data())
def test_reference_follows_the_scalar_formula(case, data) -> None:
    params, layout, quilt = case
    filter = data.draw(st.sampled_from(FILTERS))
    image = interlace_reference(quilt, params, layout, filter=filter)
    for _ in range(20):
        x = data.draw(st.integers(0, params.width - 1))
        y = data.draw(st.integers(0, params.height - 1))
        assert image[y, x].tolist() == scalar_output(params, layout, quilt, x, y, filter)


def test_linear_rarely_differs_on_eight_bit() -> None:
    # The documented quantisation (16-bit weights) moves a blend by ≤ 255/131072, so on
    # random 8-bit content far fewer than 1 % of subpixels differ, and by 1 at most.
    params = make_params(64, 48, pitch=50.0, slope=-7.7, center=0.1, dpi=60, inv_view=True)
    layout = QuiltLayout(5, 9, 320, 432)
    quilt = np.random.default_rng(11).integers(0, 256, (432, 320, 3), dtype=np.uint8)
    reference = interlace_reference(quilt, params, layout, filter="linear")
    fast = interlace_fast(quilt, params, layout, filter="linear")
    difference = np.abs(fast.astype(int) - reference)
    assert difference.max() <= 1
    assert np.count_nonzero(difference) / difference.size < 0.005


# --- the fast path's plan cache, out= and backends -------------------------------------


def test_plan_is_built_once_per_panel_and_layout() -> None:
    params = make_params(16, 12, pitch=30.0, slope=-7.0, center=0.2, dpi=50, inv_view=True)
    layout = QuiltLayout(4, 3, 16, 12)
    quilt = view_number_quilt(layout)
    plan_for.cache_clear()
    # linear: numba nearest needs no plan (the pattern tables, tests/conversion/interlace).
    interlace_fast(quilt, params, layout, filter="linear")
    interlace_fast(quilt, params, layout, filter="linear")
    info = plan_for.cache_info()
    assert (info.misses, info.hits) == (1, 1)
    plan = plan_for(params, layout, "nearest", BACKENDS[-1])
    with pytest.raises(ValueError, match="read-only"):
        plan.views[0, 0, 0] = 1  # type: ignore[index]


def test_out_is_filled_in_place_and_checked() -> None:
    params = make_params(16, 12, pitch=30.0, slope=-7.0, center=0.2, dpi=50, inv_view=True)
    layout = QuiltLayout(4, 3, 16, 12)
    quilt = view_number_quilt(layout)
    for method in CPU_METHODS:
        out = np.zeros((12, 16, 3), np.uint8)
        assert interlace(quilt, params, layout, method=method, out=out) is out
        np.testing.assert_array_equal(out, interlace(quilt, params, layout, method=method))
    with pytest.raises(InputError, match="out must be"):
        interlace(quilt, params, layout, out=np.zeros((12, 16, 3), np.uint16))
    with pytest.raises(InputError, match="out must be"):
        interlace(quilt, params, layout, out=np.zeros((16, 12, 3), np.uint8))


def test_numba_backend_without_numba(monkeypatch: pytest.MonkeyPatch) -> None:
    params = make_params(8, 8, pitch=30.0, slope=-7.0, center=0.2, dpi=50, inv_view=True)
    layout = QuiltLayout(2, 2, 8, 8)
    quilt = view_number_quilt(layout)
    monkeypatch.setattr(fast_module, "_numba_kernels", lambda: None)
    assert not fast_module.numba_available()
    with pytest.raises(BackendUnavailableError, match="numba"):
        interlace_fast(quilt, params, layout, backend="numba")
    # "auto" falls back to the numpy gather, with the same answer.
    np.testing.assert_array_equal(
        interlace_fast(quilt, params, layout), interlace_reference(quilt, params, layout)
    )


# --- bad input ---------------------------------------------------------------------------


@pytest.fixture
def small() -> tuple[RenderParameters, QuiltLayout, np.ndarray]:
    params = make_params(8, 6, pitch=30.0, slope=-7.0, center=0.2, dpi=50, inv_view=True)
    layout = QuiltLayout(2, 2, 8, 6)
    return params, layout, view_number_quilt(layout)


def test_unknown_method_and_filter_list_the_valid_names(small) -> None:
    params, layout, quilt = small
    with pytest.raises(InputError, match=r"'cuda' \(valid: fast, reference, gpu\)"):
        interlace(quilt, params, layout, method="cuda")
    with pytest.raises(InputError, match=r"'cubic' \(valid: nearest, linear\)"):
        interlace(quilt, params, layout, filter="cubic")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="valid: auto, numba, numpy"):
        interlace_fast(quilt, params, layout, backend="cuda")  # type: ignore[arg-type]


@pytest.mark.parametrize("method", CPU_METHODS)
def test_bad_quilts(small, method: str) -> None:
    params, layout, quilt = small
    with pytest.raises(InputError, match="uint8 or uint16"):
        interlace(quilt.astype(np.float32), params, layout, method=method)
    with pytest.raises(InputError, match=r"\(H, W, 3\)"):
        interlace(quilt[..., 0], params, layout, method=method)
    with pytest.raises(InputError, match=r"\(H, W, 3\)"):
        interlace(np.dstack([quilt, quilt[..., :1]]), params, layout, method=method)
    with pytest.raises(InputError, match="layout says"):
        interlace(quilt, params, QuiltLayout(2, 2, 16, 12), method=method)  # bigger than the image
    with pytest.raises(InputError, match="numpy array"):
        interlace(quilt.tolist(), params, layout, method=method)  # type: ignore[arg-type]


def test_zero_views_and_oversized_layouts_are_refused() -> None:
    with pytest.raises(InputError):
        QuiltLayout(0, 1, 8, 8)
    with pytest.raises(InputError, match="cannot hold"):
        QuiltLayout(9, 1, 8, 8)


@pytest.mark.parametrize(
    "change",
    [
        {"pitch": float("nan")},
        {"tilt": float("inf")},
        {"width": 0},
        {"red_index": 3},
        {"cell_pattern_mode": 5},
        {"cell_pattern_mode": 2, "cells": ((0.0, 0.0, 0.0),)},
    ],
)
def test_bad_render_parameters(small, change: dict) -> None:
    params, layout, quilt = small
    broken = RenderParameters(**{**_fields(params), **change})
    for method in INTERLACE_METHODS:
        with pytest.raises(ProfileError):
            interlace(quilt, broken, layout, method=method)
