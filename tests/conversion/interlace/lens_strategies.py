"""Hypothesis strategies shared by the fast interlacer's tests: random lenses and layouts."""

from __future__ import annotations

import dataclasses

from hypothesis import strategies as st

from conversion.bench_interlace import lens_parameters
from conversion.quilt import QuiltLayout
from lfd.profiles.render import RenderParameters


@st.composite
def lenses_and_layouts(
    draw: st.DrawFn, max_width: int = 48, max_height: int = 48, max_tiles: int = 8
) -> tuple[RenderParameters, QuiltLayout]:
    """Random lenses (flips, invView, Gen3 cell modes 0–4), panels from 7 px up to the
    given size (most widths not a multiple of 8), any quilt layout (tiles not dividing it)."""
    params = lens_parameters(
        pitch=draw(st.floats(0.0, 120.0)),
        slope=draw(st.floats(0.3, 12.0)) * draw(st.sampled_from([-1, 1])),
        center=draw(st.floats(-3.0, 3.0)),
        dpi=draw(st.floats(5.0, 400.0)),
        width=draw(st.integers(7, max_width)),
        height=draw(st.integers(7, max_height)),
        inv_view=draw(st.booleans()),
        flip_image_x=draw(st.booleans()),
        flip_subp=draw(st.booleans()),
    )
    mode = draw(st.integers(0, 4))
    if mode:
        offset = st.floats(-0.6, 0.6, allow_subnormal=False)
        cells = tuple(tuple(draw(offset) for _ in range(6)) for _ in range(draw(st.integers(1, 4))))
        params = dataclasses.replace(params, cell_pattern_mode=mode, cells=cells)
    columns, rows = draw(st.integers(1, max_tiles)), draw(st.integers(1, max_tiles))
    layout = QuiltLayout(
        columns,
        rows,
        draw(st.integers(columns, columns * 12 + 7)),
        draw(st.integers(rows, rows * 12 + 7)),
    )
    return params, layout
