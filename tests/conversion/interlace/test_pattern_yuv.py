"""The table-free YUV gather (``_yuv_kernels.gather_pattern_yuv``) against the plain
reference (``interlace_reference(yuv_to_rgb_reference(...))``) and the view-table kernel
it replaces: random lenses (Gen3 cells included), odd sizes, 4:2:0 and 4:4:4, both
matrices and ranges, lenses that put subpixels on view boundaries, every real
calibration, the decoder's strided planes, the vector lanes against the scalar ones, and
the view-table fallback."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conversion.bench_interlace import lens_parameters
from conversion.interlace import fast, fast_yuv
from conversion.interlace.gpu import yuv_to_rgb_reference
from conversion.interlace.reference import interlace_reference
from conversion.quilt import QuiltLayout
from lfd.profiles.render import RenderParameters
from tests.conversion.interlace.lens_strategies import lenses_and_layouts
from tests.conversion.interlace.test_pattern import boundary_lenses
from tests.conversion.test_interlace_gpu import real_calibrations  # imports no OpenGL

pytestmark = pytest.mark.skipif(not fast.numba_available(), reason="numba is not installed")

Planes = tuple[np.ndarray, np.ndarray, np.ndarray]


def random_planes(layout: QuiltLayout, chroma: str, seed: int) -> Planes:
    """Random Y, U, V codes for a quilt; 4:2:0 chroma rounds odd sizes up."""
    rng = np.random.default_rng(seed)
    height, width = layout.height, layout.width
    size = ((height + 1) // 2, (width + 1) // 2) if chroma == "420" else (height, width)
    luma = rng.integers(0, 256, (height, width), dtype=np.uint8)
    return luma, *(rng.integers(0, 256, size, dtype=np.uint8) for _ in range(2))


def reference_image(
    planes: Planes, params: RenderParameters, layout: QuiltLayout, matrix: str, colour_range: str
) -> np.ndarray:
    rgb = yuv_to_rgb_reference(*planes, matrix=matrix, range=colour_range)
    return interlace_reference(rgb, params, layout)


def view_table_image(
    planes: Planes, params: RenderParameters, layout: QuiltLayout, matrix: str, colour_range: str
) -> np.ndarray:
    """The kernel this replaces: the reference's view of every subpixel from the plan."""
    y, u, v = planes
    tables = fast_yuv._texel_tables(params, layout)
    out = np.empty((params.height, params.width, 3), dtype=np.uint8)
    fast_yuv._yuv_kernels().gather_nearest_yuv(
        *fast_yuv._flat_planes(y, u, v), int(u.shape != y.shape), tables.views, tables.rows,
        tables.columns, tables.tops, tables.lefts, fast_yuv._colour_tables(matrix, colour_range),
        out,
    )  # fmt: skip
    return out


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    case=lenses_and_layouts(70, 40, 9),
    chroma=st.sampled_from(["420", "444"]),
    matrix=st.sampled_from(["bt601", "bt709"]),
    colour_range=st.sampled_from(["tv", "pc"]),
    seed=st.integers(0, 2**16),
)
def test_random_lenses_equal_the_reference_and_the_view_table_kernel(
    case, chroma, matrix, colour_range, seed
) -> None:
    params, layout = case
    assert fast_yuv._pattern_texels(params, layout) is not None  # <= 256 views
    planes = random_planes(layout, chroma, seed)
    image = fast_yuv.interlace_yuv_fast(*planes, params, layout, matrix=matrix, range=colour_range)
    np.testing.assert_array_equal(
        image, reference_image(planes, params, layout, matrix, colour_range)
    )
    np.testing.assert_array_equal(
        image, view_table_image(planes, params, layout, matrix, colour_range)
    )


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=boundary_lenses(), chroma=st.sampled_from(["420", "444"]), seed=st.integers(0, 2**16))
def test_subpixels_on_view_boundaries_take_the_references_texel(case, chroma, seed) -> None:
    params, layout = case
    planes = random_planes(layout, chroma, seed)
    np.testing.assert_array_equal(
        fast_yuv.interlace_yuv_fast(*planes, params, layout),
        reference_image(planes, params, layout, "bt709", "tv"),
    )


def test_a_lens_that_needs_patches_gets_them_right() -> None:
    # z = (x + 0.5)/4 + c/12 with 8 views: f·N is an integer for every other pixel of
    # channel 0, so float64 rounding and the fixed-point phase disagree somewhere; the
    # patches carry the reference's texel (a wrong one would change the codes: random
    # planes, 4:2:0 chroma on odd tile sizes).
    params = RenderParameters(
        width=32, height=6, pitch=8.0, tilt=0.0, subp=1 / 96, center=0.0, inv_view=True,
        red_index=0, blue_index=2,
    )  # fmt: skip
    layout = QuiltLayout(4, 2, 28, 10)
    fast_yuv._pattern_texels.cache_clear()
    fast.pattern_tables.cache_clear()
    texels = fast_yuv._pattern_texels(params, layout)
    assert texels is not None and len(texels.patch_rows) > 0
    for seed in range(4):
        planes = random_planes(layout, "420", seed)
        np.testing.assert_array_equal(
            fast_yuv.interlace_yuv_fast(*planes, params, layout),
            reference_image(planes, params, layout, "bt709", "tv"),
        )
    # Without its patches the image would differ: they are what makes it exact.
    unpatched = np.empty((params.height, params.width, 3), np.uint8)
    arguments = list(texels.kernel_arguments())
    arguments[10] = np.zeros_like(texels.pattern.patch_starts)  # no patch in any row
    flat = fast_yuv._flat_planes(*planes)
    colour = fast_yuv._colour_tables("bt709", "tv")
    fast_yuv._yuv_kernels().gather_pattern_yuv(*flat, 1, *arguments, colour, unpatched)
    assert not np.array_equal(unpatched, reference_image(planes, params, layout, "bt709", "tv"))


def test_every_real_calibration_equals_the_view_table_kernel(shared_data: Path) -> None:
    # Every real unit, plus a BGR Portrait and the 16" Gen3 unit in pattern modes 1, 3, 4,
    # at full size (the view-table kernel is itself checked against the reference).
    panels = 0
    for seed, (name, params) in enumerate(real_calibrations(shared_data).items()):
        portrait = params.height > params.width
        layout = QuiltLayout(8, 6, 3360, 3360) if portrait else QuiltLayout(5, 9, 4096, 4096)
        assert fast_yuv._pattern_texels(params, layout) is not None, name
        chroma = "444" if seed % 4 == 3 else "420"
        planes = random_planes(layout, chroma, seed)
        image = fast_yuv.interlace_yuv_fast(*planes, params, layout)
        np.testing.assert_array_equal(
            image, view_table_image(planes, params, layout, "bt709", "tv"), name
        )
        panels += 1
        for cache in (fast.plan_for, fast.pattern_tables, fast_yuv._pattern_texels):
            cache.cache_clear()
        fast_yuv._texel_tables.cache_clear()
    assert panels >= 9


def test_no_view_table_is_built_for_a_panel_the_pattern_serves() -> None:
    params = lens_parameters(
        pitch=47.6, slope=-5.4, center=0.3, dpi=300.0, width=61, height=23, inv_view=True
    )
    layout = QuiltLayout(4, 3, 4 * 13, 3 * 11)
    fast_yuv._texel_tables.cache_clear()
    fast.plan_for.cache_clear()
    planes = random_planes(layout, "420", 5)
    image = fast_yuv.interlace_yuv_fast(*planes, params, layout)
    np.testing.assert_array_equal(image, reference_image(planes, params, layout, "bt709", "tv"))
    assert fast.plan_for.cache_info().currsize == 0
    assert fast_yuv._texel_tables.cache_info().currsize == 0
    assert fast_yuv._pattern_texels(params, layout).nbytes < 20_000  # 61·23·3 B as a table


def test_the_decoders_strided_planes_give_the_same_image() -> None:
    # FFmpeg's planes: rows padded to the line size, read-only. Also planes the kernel
    # cannot address flat (every other column of a wider array, rows in reverse order) and
    # U and V of different strides: copied, the same codes.
    params = lens_parameters(
        pitch=47.6, slope=-5.3, center=0.2, dpi=324.0, width=37, height=29, inv_view=True
    )
    layout = QuiltLayout(3, 2, 3 * 21, 2 * 17)
    rng = np.random.default_rng(11)
    planes = random_planes(layout, "420", 12)
    expected = reference_image(planes, params, layout, "bt709", "tv")

    def padded(plane: np.ndarray, extra: int) -> np.ndarray:
        buffer = rng.integers(0, 256, (plane.shape[0], plane.shape[1] + extra), dtype=np.uint8)
        buffer[:, : plane.shape[1]] = plane
        view = buffer[:, : plane.shape[1]]
        view.flags.writeable = False
        return view

    def every_other_column(plane: np.ndarray) -> np.ndarray:
        wide = np.repeat(plane, 2, axis=1)
        return wide[:, ::2]

    def reversed_rows(plane: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(plane[::-1])[::-1]

    y, u, v = planes
    variants = {
        "padded": (padded(y, 13), padded(u, 29), padded(v, 29)),
        "U and V strides differ": (y, padded(u, 3), padded(v, 7)),
        "every other column": (every_other_column(y), u, every_other_column(v)),
        "reversed rows": (reversed_rows(y), reversed_rows(u), v),
    }
    for name, variant in variants.items():
        assert all(np.array_equal(a, b) for a, b in zip(variant, planes, strict=True)), name
        np.testing.assert_array_equal(
            fast_yuv.interlace_yuv_fast(*variant, params, layout), expected, name
        )
    assert not variants["padded"][0].flags.c_contiguous


def test_panels_the_pattern_cannot_serve_use_the_view_table(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    params = lens_parameters(
        pitch=47.6, slope=-5.4, center=0.3, dpi=40.0, width=24, height=16, inv_view=True
    )
    # 272 views: more than the pattern's 256.
    many = QuiltLayout(17, 16, 17 * 3, 16 * 3)
    assert fast_yuv._pattern_texels(params, many) is None
    planes = random_planes(many, "420", 3)
    fast_yuv._texel_tables.cache_clear()
    np.testing.assert_array_equal(
        fast_yuv.interlace_yuv_fast(*planes, params, many),
        reference_image(planes, params, many, "bt709", "tv"),
    )
    assert fast_yuv._texel_tables.cache_info().currsize == 1  # the fallback ran
    # Planes whose buffers span too far for int32 offsets (the limit lowered here).
    layout = QuiltLayout(4, 3, 40, 33)
    planes = random_planes(layout, "444", 4)
    monkeypatch.setattr(fast_yuv, "OFFSET_LIMIT", 40 * 33 - 1)
    assert not fast_yuv._offsets_fit_int32(fast_yuv._flat_planes(*planes))
    np.testing.assert_array_equal(
        fast_yuv.interlace_yuv_fast(*planes, params, layout),
        reference_image(planes, params, layout, "bt709", "tv"),
    )
    assert fast_yuv._texel_tables.cache_info().currsize == 2
    fast_yuv._texel_tables.cache_clear()


def test_vector_offsets_equal_the_scalar_ones() -> None:
    kernels = fast_yuv._yuv_kernels()
    numba = pytest.importorskip("numba")

    @numba.njit
    def both(phases, dx, inv, n_views, magic, steps, columns, strides, shift, luma, chroma, scalar):
        top, tile_height, tile_width, tile_row_width = steps
        kernels.texel_offsets8(
            phases[0], phases[1], dx, inv, n_views, magic, top, tile_height, tile_width,
            tile_row_width, columns, 0, strides[0], strides[1], shift, luma, chroma, 1,
        )  # fmt: skip
        for lane in range(8):
            scalar[0, lane], scalar[1, lane] = kernels.texel_offsets(
                phases[lane % 2] + lane * dx, inv, n_views, magic, top, tile_height,
                tile_width, tile_row_width, columns[lane], strides[0], strides[1], shift,
            )  # fmt: skip

    rng = np.random.default_rng(17)
    scalar = np.empty((2, 8), np.uint64)
    for _ in range(300):
        n_views = int(rng.integers(1, 257))
        tile_columns = int(rng.integers(1, min(n_views, 256) + 1))
        tile_rows = -(-n_views // tile_columns)
        tile_width, tile_height = (int(rng.integers(1, 2000)) for _ in range(2))
        shift = int(rng.integers(0, 2))
        luma_stride = tile_columns * tile_width + int(rng.integers(0, 64))
        chroma_stride = (luma_stride >> shift) + int(rng.integers(1, 64))
        if tile_rows * tile_height * luma_stride >= 2**31:
            continue  # planes the kernel is not used for
        top = (tile_rows - 1) * tile_height + int(rng.integers(0, tile_height))
        columns = rng.integers(0, tile_width, 8).astype(np.int32)
        luma, chroma = np.full(10, -1, np.int32), np.full(10, -1, np.int32)
        both(
            rng.integers(-(2**40), 2**40, 2),  # any phase: only its low 32 bits count
            int(rng.integers(0, 2**32)),
            int(rng.choice([0, 0xFFFFFFFF])),
            n_views,
            -(-(1 << 16) // tile_columns),
            (top, tile_height, tile_width, tile_columns * tile_width),
            columns,
            (luma_stride, chroma_stride),
            shift,
            luma,
            chroma,
            scalar,
        )
        np.testing.assert_array_equal(luma[1:9], scalar[0])
        np.testing.assert_array_equal(chroma[1:9], scalar[1])
        assert (luma[0], luma[9], chroma[0], chroma[9]) == (-1, -1, -1, -1)
