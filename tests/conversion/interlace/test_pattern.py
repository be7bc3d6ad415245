"""The table-free nearest gather (``_pattern_kernels``) against the reference and the
view-table kernel: random lenses (Gen3 cells included), lenses built to put subpixels on
view boundaries, every real calibration, the vector addresses against the scalar ones,
and its limits."""

from __future__ import annotations

import dataclasses
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conversion.bench_interlace import lens_parameters
from conversion.interlace import fast
from conversion.interlace.reference import interlace_reference
from conversion.quilt import QuiltLayout
from lfd.profiles.render import RenderParameters
from tests.conversion.interlace.lens_strategies import lenses_and_layouts
from tests.conversion.test_interlace_gpu import real_calibrations  # imports no OpenGL

pytestmark = pytest.mark.skipif(not fast.numba_available(), reason="numba is not installed")

CALIBRATIONS = Path("looking_glass_calibration")


def random_quilt(layout: QuiltLayout, dtype: type[np.generic], seed: int) -> np.ndarray:
    return np.random.default_rng(seed).integers(
        0, np.iinfo(dtype).max + 1, (layout.height, layout.width, 3), dtype=dtype
    )


def view_table_image(quilt: np.ndarray, params: RenderParameters, layout: QuiltLayout):
    """The plain kernel: the reference's view of every subpixel read from the plan's table."""
    plan = fast.plan_for(params, layout, "nearest", "numba")
    out = np.empty((params.height, params.width, 3), dtype=quilt.dtype)
    fast._numba_kernels().gather_nearest(
        quilt.reshape(-1), plan.views, plan.row_offsets, plan.column_offsets, plan.view_offsets, out
    )
    return out


def pattern_image(quilt: np.ndarray, tables: fast.PatternTables, shape: tuple[int, int]):
    out = np.empty((*shape, 3), dtype=quilt.dtype)
    fast._pattern_kernels().gather_pattern(quilt.reshape(-1), *tables.kernel_arguments(), out)
    return out


def patches_from_the_view_table(params: RenderParameters, layout: QuiltLayout, tables):
    """(row, 3·x + o) of every subpixel whose pattern view differs from the plan's table,
    computed plainly in numpy."""
    plan = fast.plan_for(params, layout, "nearest", "numba")
    x = np.arange(params.width, dtype=np.int64)
    found = []
    for o in range(3):
        phase = tables.row_phases[:, o, :][:, x % 2] + x[None, :] * tables.dx
        view = ((((phase ^ tables.inv) & 0xFFFFFFFF) >> 8) * tables.n_views) >> 24
        rows, columns = np.nonzero(view != plan.views[:, :, o])
        found += list(zip(rows.tolist(), (3 * columns + o).tolist(), strict=True))
    return sorted(found)


def patches_of(tables: fast.PatternTables) -> list[tuple[int, int]]:
    rows = np.repeat(np.arange(len(tables.patch_starts) - 1), np.diff(tables.patch_starts))
    return list(zip(rows.tolist(), tables.patch_positions.tolist(), strict=True))


@st.composite
def boundary_lenses(draw: st.DrawFn) -> tuple[RenderParameters, QuiltLayout]:
    """Lenses whose phases are simple fractions, so many subpixels fall exactly on view
    boundaries and float64 rounding picks the side: the patches' case."""
    width, height = draw(st.integers(8, 64)), draw(st.integers(4, 24))
    n_views = draw(st.sampled_from([2, 4, 8, 16, 45, 48]))
    columns = draw(st.sampled_from([c for c in range(1, 9) if n_views % c == 0]))
    layout = QuiltLayout(columns, n_views // columns, columns * 7, n_views // columns * 5)
    params = RenderParameters(
        width=width,
        height=height,
        pitch=float(draw(st.sampled_from([width / 4, width / 2, width, 2 * width, 3.0]))),
        tilt=float(draw(st.sampled_from([0.0, -1.0, 0.5, -0.25]))),
        subp=float(draw(st.sampled_from([0.0, 1 / (3 * width), 1 / 12]))),
        center=float(draw(st.sampled_from([0.0, 0.5, 0.25, -0.125]))),
        inv_view=draw(st.booleans()),
        red_index=draw(st.sampled_from([0, 2])),
        blue_index=2,
    )
    if params.red_index == 2:
        params = dataclasses.replace(params, blue_index=0)
    return params, layout


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    case=lenses_and_layouts(70, 40, 9),
    dtype=st.sampled_from([np.uint8, np.uint16]),
    seed=st.integers(0, 2**16),
)
def test_random_lenses_equal_the_reference_and_the_view_table_kernel(case, dtype, seed) -> None:
    params, layout = case
    tables = fast.pattern_tables(params, layout)
    assert tables is not None  # <= 256 views: the pattern applies
    quilt = random_quilt(layout, dtype, seed)
    image = pattern_image(quilt, tables, (params.height, params.width))
    np.testing.assert_array_equal(image, view_table_image(quilt, params, layout))
    np.testing.assert_array_equal(image, interlace_reference(quilt, params, layout))
    assert patches_of(tables) == patches_from_the_view_table(params, layout, tables)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=boundary_lenses(), seed=st.integers(0, 2**16))
def test_subpixels_on_view_boundaries_are_patched_to_the_reference(case, seed) -> None:
    params, layout = case
    fast.pattern_tables.cache_clear()
    tables = fast.pattern_tables(params, layout)
    if tables is None:  # more patches than allowed: the view table serves it
        assert len(patches_from_the_view_table(params, layout, _unlimited(params, layout))) > (
            max(
                fast.PATTERN_PATCH_LIMIT * params.width * params.height * 3,
                fast.PATTERN_PATCH_MINIMUM,
            )
        )
        return
    # Only subpixels near a boundary are checked at plan time; the full table agrees.
    assert patches_of(tables) == patches_from_the_view_table(params, layout, tables)
    quilt = random_quilt(layout, np.uint8, seed)
    np.testing.assert_array_equal(
        fast.interlace_fast(quilt, params, layout, backend="numba"),
        interlace_reference(quilt, params, layout),
    )


def _unlimited(params: RenderParameters, layout: QuiltLayout) -> fast.PatternTables:
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(fast, "PATTERN_PATCH_LIMIT", 1.0)
        patch.setattr(fast, "PATTERN_PATCH_MINIMUM", 10**9)
        fast.pattern_tables.cache_clear()
        tables = fast.pattern_tables(params, layout)
    fast.pattern_tables.cache_clear()
    assert tables is not None
    return tables


def test_boundary_lenses_do_need_patches() -> None:
    # z = (x + 0.5)/4 + c/12 with 8 views: f·N is an integer for every other pixel of
    # channel 0, so float64 rounding and the fixed-point phase disagree somewhere.
    params = RenderParameters(
        width=32, height=6, pitch=8.0, tilt=0.0, subp=1 / 96, center=0.0, inv_view=True,
        red_index=0, blue_index=2,
    )  # fmt: skip
    layout = QuiltLayout(4, 2, 28, 10)
    tables = _unlimited(params, layout)
    assert len(tables.patch_positions) > 0
    assert patches_of(tables) == patches_from_the_view_table(params, layout, tables)
    fast.pattern_tables.cache_clear()
    quilt = random_quilt(layout, np.uint8, 1)
    np.testing.assert_array_equal(
        fast.interlace_fast(quilt, params, layout, backend="numba"),
        interlace_reference(quilt, params, layout),
    )


def test_too_many_patches_fall_back_to_the_view_table(monkeypatch: pytest.MonkeyPatch) -> None:
    params = RenderParameters(
        width=32, height=6, pitch=8.0, tilt=0.0, subp=1 / 96, center=0.0, inv_view=True,
        red_index=0, blue_index=2,
    )  # fmt: skip
    layout = QuiltLayout(4, 2, 28, 10)
    monkeypatch.setattr(fast, "PATTERN_PATCH_LIMIT", 0.0)
    monkeypatch.setattr(fast, "PATTERN_PATCH_MINIMUM", 0)
    fast.pattern_tables.cache_clear()
    assert fast.pattern_tables(params, layout) is None
    quilt = random_quilt(layout, np.uint8, 2)
    np.testing.assert_array_equal(
        fast.interlace_fast(quilt, params, layout, backend="numba"),
        interlace_reference(quilt, params, layout),
    )
    fast.pattern_tables.cache_clear()


def test_where_the_pattern_does_not_apply() -> None:
    params = lens_parameters(
        pitch=47.6, slope=-5.4, center=0.3, dpi=40.0, width=24, height=16, inv_view=True
    )
    assert fast.pattern_tables(params, QuiltLayout(4, 3, 40, 33)) is not None
    assert fast.pattern_tables(params, QuiltLayout(17, 16, 17, 16)) is None  # 272 views
    # 2**31 samples or more: int32 addresses would overflow (no quilt is allocated here).
    assert fast.pattern_tables(params, QuiltLayout(4, 3, 32768, 21846)) is None
    # A pitch' near float64's limits: the error bound covers whole views; no pattern.
    coarse = dataclasses.replace(params, pitch=1e300)
    assert fast._pattern_margin(coarse, 12) is None
    assert fast.pattern_tables(coarse, QuiltLayout(4, 3, 40, 33)) is None
    assert fast._pattern_margin(dataclasses.replace(params, pitch=1.7e308), 12) is None
    layout = QuiltLayout(17, 16, 34, 32)
    quilt = random_quilt(layout, np.uint8, 3)
    np.testing.assert_array_equal(
        fast.interlace_fast(quilt, params, layout, backend="numba"),
        interlace_reference(quilt, params, layout),
    )


def test_the_column_step_is_pitch_over_width_in_fixed_point() -> None:
    params = lens_parameters(
        pitch=50.07143783569336, slope=-7.7, center=0.0, dpi=283.0, width=3840, height=2160,
        inv_view=True,
    )  # fmt: skip
    tables = fast.pattern_tables(params, QuiltLayout(5, 9, 4096, 4096))
    step = Fraction(params.pitch) / 3840
    assert abs(tables.dx / 2**32 - float(step - int(step))) < 2**-32
    assert tables.n_views == 45 and tables.inv == 0xFFFFFFFF
    assert tables.nbytes < 1_000_000  # no per-subpixel table: 25 MB (views) or 100 MB (index)


def test_every_real_calibration_equals_the_view_table_kernel(shared_data: Path) -> None:
    # Every real unit, plus a BGR Portrait and the 16" Gen3 unit in pattern modes 1, 3, 4.
    pattern_panels = 0
    for seed, (name, params) in enumerate(real_calibrations(shared_data).items()):
        portrait = params.height > params.width
        layout = QuiltLayout(8, 6, 3360, 3360) if portrait else QuiltLayout(5, 9, 4096, 4096)
        tables = fast.pattern_tables(params, layout)
        assert tables is not None, name
        pattern_panels += 1
        quilt = random_quilt(layout, np.uint8, seed)
        image = pattern_image(quilt, tables, (params.height, params.width))
        np.testing.assert_array_equal(image, view_table_image(quilt, params, layout), name)
        fast.plan_for.cache_clear()
        fast.pattern_tables.cache_clear()
    assert pattern_panels >= 9


def test_vector_addresses_equal_the_scalar_ones() -> None:
    kernels = fast._pattern_kernels()
    numba = pytest.importorskip("numba")

    @numba.njit
    def both(even, odd, dx, inv, n_views, magic, view_step, row_step, base, columns, flat, row,
             scalar):  # fmt: skip
        kernels.gather8(
            even, odd, dx, inv, n_views, magic, view_step, row_step, base, columns, 0, flat,
            row, 1,
        )  # fmt: skip
        for lane in range(8):
            start = even if lane % 2 == 0 else odd
            scalar[lane] = kernels.pattern_address(
                start + lane * dx, inv, n_views, magic, view_step, row_step, base, columns[lane]
            )

    rng = np.random.default_rng(11)
    flat = np.arange(400_000, dtype=np.int32)  # each sample is its own address
    row, scalar = np.full(26, -1, np.int32), np.empty(8, np.int64)
    for _ in range(300):
        n_views, tile_columns = int(rng.integers(1, 257)), int(rng.integers(1, 257))
        magic = -(-(1 << 16) // tile_columns)
        arguments = (
            int(rng.integers(-(2**40), 2**40)),  # any phase: only its low 32 bits count
            int(rng.integers(-(2**40), 2**40)),  # odd columns (Gen3 cells)
            int(rng.integers(0, 2**32)),
            int(rng.choice([0, 0xFFFFFFFF])),
            n_views,
            magic,
            int(rng.integers(0, 101)),  # view step
            int(rng.integers(0, 1001)),  # row step
            255 * 1000,  # base: every address lands inside flat
        )
        both(*arguments, rng.integers(0, 1000, 8).astype(np.int32), flat, row, scalar)
        np.testing.assert_array_equal(row[1:25:3], scalar)  # every third sample, from 1
        assert (row[0], row[25]) == (-1, -1) and (row[2:24:3] == -1).all()
