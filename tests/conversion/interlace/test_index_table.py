"""The index-table path of the fast interlacer (a plan's second frame on) against the reference.

Panels of up to 256 views take the table-free pattern path on every frame
(tests/conversion/interlace/test_pattern.py); the index table serves the others, so the
tests here that count its uses turn the pattern off.
"""

from __future__ import annotations

from typing import Any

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

pytestmark = pytest.mark.skipif(not fast.numba_available(), reason="numba is not installed")


@st.composite
def cases(draw: st.DrawFn) -> tuple[RenderParameters, QuiltLayout, np.ndarray]:
    """Random lenses (Gen3 cells included), panels 7–48 px, any quilt layout, uint8/uint16."""
    params, layout = draw(lenses_and_layouts())
    dtype = draw(st.sampled_from([np.uint8, np.uint16]))
    quilt = np.random.default_rng(draw(st.integers(0, 2**32 - 1))).integers(
        0, np.iinfo(dtype).max + 1, (layout.height, layout.width, 3), dtype=dtype
    )
    return params, layout, quilt


class _Counting:
    """Counts the calls of a kernel and forwards them."""

    def __init__(self, kernel: Any) -> None:
        self.kernel, self.calls = kernel, 0

    def __call__(self, *args: Any) -> None:
        self.calls += 1
        self.kernel(*args)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=cases())
def test_every_frame_of_a_plan_equals_the_reference(case) -> None:
    params, layout, quilt = case
    fast.plan_for.cache_clear()
    reference = interlace_reference(quilt, params, layout)
    kernels = fast._numba_kernels()
    indexed = _Counting(kernels.gather_indexed)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(kernels, "gather_indexed", indexed)
        patch.setattr(fast, "pattern_tables", lambda params, layout: None)  # as > 256 views
        frames = [interlace_fast_numba(quilt, params, layout) for _ in range(3)]
    # Frame 1 through the offset tables, frames 2 and 3 through the plan's index table.
    assert indexed.calls == 2
    for frame in frames:
        np.testing.assert_array_equal(frame, reference)


def test_plans_that_take_turns_build_no_index_table(no_pattern: None) -> None:
    """Three panel units of one model interlacing one quilt in turn (a batch): no table.

    With an "ever used" rule their tables evicted each other from the 2-entry cache, so
    every frame built one (70 ms against a 17 ms gather for a Portrait).
    """
    layout = QuiltLayout(4, 3, 40, 33)
    quilt = np.random.default_rng(7).integers(0, 256, (33, 40, 3), dtype=np.uint8)
    units = [
        lens_parameters(
            pitch=47.0 + unit,
            slope=-6.5,
            center=0.1 * unit,
            dpi=300.0,
            width=24,
            height=18,
            inv_view=True,
            flip_image_x=False,
            flip_subp=False,
        )
        for unit in range(3)
    ]
    fast.plan_for.cache_clear()
    kernels = fast._numba_kernels()
    indexed = _Counting(kernels.gather_indexed)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(kernels, "gather_indexed", indexed)
        for _ in range(3):
            for params in units:
                np.testing.assert_array_equal(
                    interlace_fast_numba(quilt, params, layout),
                    interlace_reference(quilt, params, layout),
                )
        assert indexed.calls == 0
        for _ in range(3):  # one unit's frames in a row (a video): the table from frame 2
            interlace_fast_numba(quilt, units[0], layout)
        assert indexed.calls == 2


@pytest.fixture
def no_pattern(monkeypatch: pytest.MonkeyPatch) -> None:
    """Panels the pattern path does not serve (as more than 256 views): the plan's tables."""
    monkeypatch.setattr(fast, "pattern_tables", lambda params, layout: None)


def interlace_fast_numba(quilt: np.ndarray, params: RenderParameters, layout: QuiltLayout):
    return fast.interlace_fast(quilt, params, layout, filter="nearest", backend="numba")


@settings(max_examples=25, deadline=None)
@given(case=cases())
def test_the_index_table_is_the_plans_address_of_every_subpixel(case) -> None:
    params, layout, _ = case
    plan = fast.plan_for(params, layout, "nearest", "numba")
    index = fast.index_table(plan)
    assert index is not None and index.dtype == np.uint32 and not index.flags.writeable
    # Written out plainly: the texel of subpixel (y, x, o) in the C-contiguous quilt.
    y, x, o = np.indices(plan.views.shape)
    expected = (
        plan.row_offsets[y] + plan.column_offsets[x] + plan.view_offsets[plan.views] + o
    ).reshape(index.shape)
    np.testing.assert_array_equal(index, expected)
    assert int(index.max()) < layout.height * layout.width * 3


def test_an_index_past_uint32_keeps_the_offset_tables(
    monkeypatch: pytest.MonkeyPatch, no_pattern: None
) -> None:
    # A quilt with more samples than uint32 indexes (here: a limit made small) never gets
    # an index table; every frame is still the reference's.
    params = lens_parameters(
        pitch=47.6, slope=-5.4, center=0.3, dpi=40.0, width=24, height=16, inv_view=True
    )
    layout = QuiltLayout(4, 3, 40, 33)
    quilt = np.random.default_rng(3).integers(0, 256, (33, 40, 3), dtype=np.uint8)
    fast.plan_for.cache_clear()
    fast.index_table.cache_clear()
    monkeypatch.setattr(fast, "INDEX_LIMIT", 33 * 40 * 3 - 1)
    kernels = fast._numba_kernels()
    indexed = _Counting(kernels.gather_indexed)
    monkeypatch.setattr(kernels, "gather_indexed", indexed)
    reference = interlace_reference(quilt, params, layout)
    for _ in range(3):
        np.testing.assert_array_equal(interlace_fast_numba(quilt, params, layout), reference)
    assert indexed.calls == 0
    assert fast.index_table(fast.plan_for(params, layout, "nearest", "numba")) is None


@pytest.mark.parametrize(("filter", "backend"), [("linear", "numba"), ("nearest", "numpy")])
def test_only_numba_nearest_plans_have_an_index_table(filter: str, backend: str) -> None:
    params = lens_parameters(
        pitch=47.6, slope=-5.4, center=0.3, dpi=40.0, width=24, height=16, inv_view=True
    )
    assert (
        fast.index_table(fast.plan_for(params, QuiltLayout(4, 3, 40, 33), filter, backend)) is None
    )
