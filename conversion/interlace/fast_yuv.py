"""The fast interlacer for video frames: YUV planes straight to the panel image (numba).

A decoded video frame is three planes, Y at the quilt's size and U, V at half its size
(4:2:0) or full size (4:4:4). Converting the whole quilt to RGB first (FFmpeg's swscale)
costs more than decoding it: measured 2.8x the decode time for a 3360x3360 quilt
(docs/benchmarks.md, Playback). Each panel subpixel shows one channel of one quilt
texel, so here every subpixel reads that texel's Y, U and V and converts its own channel
only: 9.4 M conversions for the Portrait panel instead of 34 M for the quilt, and no
34 MB RGB quilt written and read back.

No per-subpixel table either (panels of up to 256 views and quilt columns: every real
one): each subpixel's view comes from the per-row fixed-point lens phase of
:func:`conversion.interlace.fast.pattern_tables`, the RGB pattern gather's arithmetic,
8 pixels at a time in vector lanes, and becomes flat offsets into the planes' buffers in
two small row buffers (``_yuv_kernels.gather_pattern_yuv``); where that view could
differ from the reference's, the pattern's patch list holds the reference's texel.
Against the view table it replaces (``(H, W, 3)`` uint8 and offsets: 9.5 MB on a
Portrait, 25 MB at 4K, 28 / 75 ms of CPU to build) that is 0.2 MB built in 7 / 17 ms,
and a frame costs 18 % less CPU than through the view table with the same conversion,
35 % less than session 5's kernel (one thread: 25 against 30 and 39 core ms for a
Portrait frame; docs/benchmarks.md, Playback, Session 6). Other panels, and planes
whose buffers span more than 2**31 bytes, use the plan's view table
(``gather_nearest_yuv``), on the same flat offsets and conversion.

Exactness: the view of every subpixel and its texel are the float64 reference's choice
(the pattern with its patches, or the plan of :func:`conversion.interlace.fast.plan_for`),
and the colour is :func:`conversion.interlace.gpu.yuv_to_rgb_reference`'s formula with
the same float64 operations in the same order, so the result equals
``interlace_reference(yuv_to_rgb_reference(y, u, v), ...)`` bit for bit (nearest; tested
on random planes and lenses, lenses with subpixels on view boundaries and every real
calibration).

Public API
----------
- :func:`interlace_yuv_fast` ``(y, u, v, params, layout, *, matrix="bt709", range="tv",
  out=None) -> (H, W, 3) uint8``
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from conversion.interlace.fast import (
    PLAN_CACHE_SIZE,
    PatternTables,
    _numba_kernels,
    pattern_tables,
    plan_for,
)
from conversion.interlace.gpu import yuv_planes, yuv_to_rgb_matrix
from conversion.quilt import QuiltLayout
from lfd.errors import BackendUnavailableError, InputError
from lfd.profiles.render import RenderParameters

__all__ = ["interlace_yuv_fast"]


@dataclass(frozen=True, slots=True)
class _TexelTables:
    """Where each subpixel's texel is: quilt row ``rows[y] + tops[v]``, column
    ``columns[x] + lefts[v]``, for the view ``views[y, x, o]`` (int64 tables, read-only)."""

    views: NDArray[np.unsignedinteger]
    rows: NDArray[np.int64]
    columns: NDArray[np.int64]
    tops: NDArray[np.int64]
    lefts: NDArray[np.int64]


@functools.lru_cache(maxsize=8)
def _texel_tables(params: RenderParameters, layout: QuiltLayout) -> _TexelTables:
    """Split the RGB plan's flat offsets into quilt rows and columns (exact: they are
    multiples of the row stride and of 3 by construction; checked)."""
    plan = plan_for(params, layout, "nearest", "numba")
    assert plan.views is not None and plan.row_offsets is not None
    assert plan.column_offsets is not None and plan.view_offsets is not None
    stride = layout.width * 3
    rows, row_rest = np.divmod(plan.row_offsets, stride)
    columns, column_rest = np.divmod(plan.column_offsets, 3)
    tops, within = np.divmod(plan.view_offsets, stride)
    lefts, left_rest = np.divmod(within, 3)
    if row_rest.any() or column_rest.any() or left_rest.any():  # pragma: no cover - invariant
        raise AssertionError("the interlace plan's offsets are not whole texels")
    return _TexelTables(plan.views, rows, columns, tops, lefts)


@dataclass(frozen=True, slots=True)
class _PatternTexels:
    """The table-free gather's tables in quilt texels (:func:`_yuv_kernels.gather_pattern_yuv`).

    From :func:`conversion.interlace.fast.pattern_tables` (its phases and patches, here
    as texel rows and columns instead of flat RGB offsets): ``row_tops (H,)`` (view 0's
    texel row), ``texel_columns (W,)`` int32, the tile steps and, per patch, the
    reference's texel ``patch_rows``, ``patch_columns``. A few hundred kB at 4K, where
    the view table is 25 MB.
    """

    pattern: PatternTables
    row_tops: NDArray[np.int64]
    texel_columns: NDArray[np.int32]
    tile_height: int
    tile_width: int
    tile_row_width: int
    patch_rows: NDArray[np.int64]
    patch_columns: NDArray[np.int64]

    @property
    def nbytes(self) -> int:
        """Memory held by the tables (the pattern's included), bytes."""
        arrays = (self.row_tops, self.texel_columns, self.patch_rows, self.patch_columns)
        return self.pattern.nbytes + sum(a.nbytes for a in arrays)

    def kernel_arguments(self) -> tuple[Any, ...]:
        """The arguments of ``gather_pattern_yuv`` between ``chroma_shift`` and ``terms``."""
        pattern = self.pattern
        return (
            self.row_tops,
            pattern.row_phases,
            self.texel_columns,
            pattern.dx,
            pattern.inv,
            pattern.n_views,
            pattern.magic,
            self.tile_height,
            self.tile_width,
            self.tile_row_width,
            pattern.patch_starts,
            pattern.patch_positions,
            self.patch_rows,
            self.patch_columns,
        )


@functools.lru_cache(maxsize=PLAN_CACHE_SIZE)
def _pattern_texels(params: RenderParameters, layout: QuiltLayout) -> _PatternTexels | None:
    """The RGB pattern's flat offsets as quilt rows and columns (exact: a flat RGB offset
    is ``row·3·Wq + 3·column + o``; checked); None where the pattern does not apply."""
    pattern = pattern_tables(params, layout)
    if pattern is None:
        return None
    stride = layout.width * 3
    row_tops, row_rest = np.divmod(pattern.row_bases, stride)
    texel_columns, column_rest = np.divmod(pattern.columns[0], 3)
    patch_rows, within = np.divmod(pattern.patch_addresses, stride)
    patch_columns, patch_channels = np.divmod(within, 3)
    if (
        row_rest.any()
        or column_rest.any()
        or not np.array_equal(patch_channels, pattern.patch_positions % 3)
    ):  # pragma: no cover - invariant
        raise AssertionError("the pattern's offsets are not whole texels")
    tables = _PatternTexels(
        pattern=pattern,
        row_tops=row_tops,
        texel_columns=np.ascontiguousarray(texel_columns, dtype=np.int32),
        tile_height=layout.tile_height,
        tile_width=layout.tile_width,
        tile_row_width=layout.columns * layout.tile_width,
        patch_rows=patch_rows,
        patch_columns=patch_columns,
    )
    for array in (tables.row_tops, tables.texel_columns, tables.patch_rows, patch_columns):
        array.setflags(write=False)
    return tables


#: The table-free kernel's plane offsets are int32: planes whose buffers span less.
OFFSET_LIMIT = 2**31


def _flat_plane(plane: NDArray[np.uint8]) -> tuple[NDArray[np.uint8], int]:
    """A plane's samples as a 1D read-only view of its buffer from its first sample (a
    contiguous copy where its rows are not each contiguous and in order), and the row
    stride in samples."""
    rows, columns = plane.shape
    row_stride, column_stride = plane.strides
    if column_stride != 1 or row_stride < columns:
        plane = np.ascontiguousarray(plane)
        row_stride = columns
    span = (rows - 1) * row_stride + columns if rows and columns else 0
    flat = np.lib.stride_tricks.as_strided(plane, shape=(span,), strides=(1,), writeable=False)
    return flat, row_stride


def _flat_planes(
    y: NDArray[np.uint8], u: NDArray[np.uint8], v: NDArray[np.uint8]
) -> tuple[NDArray[np.uint8], NDArray[np.uint8], NDArray[np.uint8], int, int]:
    """``(luma, blue, red, luma_stride, chroma_stride)``: the kernels' flat planes."""
    if u.strides != v.strides:  # one chroma stride for both: copies (FFmpeg's agree)
        u, v = np.ascontiguousarray(u), np.ascontiguousarray(v)
    luma, luma_stride = _flat_plane(y)
    blue, chroma_stride = _flat_plane(u)
    red, red_stride = _flat_plane(v)
    if red_stride != chroma_stride:  # pragma: no cover - equal strides, equal treatment
        raise AssertionError("U and V rows differ in stride")
    return luma, blue, red, luma_stride, chroma_stride


def _offsets_fit_int32(planes: tuple[Any, ...]) -> bool:
    """Whether every flat offset into these planes is below :data:`OFFSET_LIMIT`."""
    return max(plane.shape[0] for plane in planes[:3]) <= OFFSET_LIMIT


def interlace_yuv_fast(
    y: NDArray[np.uint8],
    u: NDArray[np.uint8],
    v: NDArray[np.uint8],
    params: RenderParameters,
    layout: QuiltLayout,
    *,
    matrix: str = "bt709",
    range: str = "tv",
    out: NDArray[np.uint8] | None = None,
) -> NDArray[np.uint8]:
    """Interlace a YUV quilt frame for a panel (nearest filter), converting only what is shown.

    Parameters
    ----------
    y
        ``(layout.height, layout.width)`` uint8 luma, row 0 at the top.
    u, v
        Chroma: ``(ceil(H/2), ceil(W/2))`` (4:2:0, each sample covering 2x2 texels) or
        ``(H, W)`` (4:4:4), uint8.
    params, layout
        The panel's render parameters and the quilt's layout.
    matrix, range
        ``"bt709"``/``"bt601"`` and ``"tv"``/``"pc"`` (ITU-R BT.709-6 / BT.601-7; see
        :func:`conversion.interlace.gpu.yuv_to_rgb_matrix`).
    out
        Optional preallocated ``(params.height, params.width, 3)`` uint8 output, of any
        strides (``rgbx[:, :, :3]`` of an ``(H, W, 4)`` buffer works).

    Returns
    -------
    NDArray[np.uint8]
        The panel image ``(params.height, params.width, 3)``: equal to
        ``interlace_reference(yuv_to_rgb_reference(y, u, v, ...), params, layout)``.

    Raises
    ------
    InputError
        Planes of the wrong shape or dtype, a quilt size other than the layout's, an
        unknown matrix or range, a bad ``out``.
    BackendUnavailableError
        numba cannot be imported.
    """
    y, u, v, chroma = yuv_planes(y, u, v)
    if y.shape != (layout.height, layout.width):
        raise InputError(
            f"the Y plane is {y.shape[1]}x{y.shape[0]}, the quilt layout {layout.width}x"
            f"{layout.height}"
        )
    colour = _colour_tables(matrix, range)
    result = _checked_output(out, params)
    kernels = _yuv_kernels()
    shift = 1 if chroma == "yuv420p" else 0
    texels = _pattern_texels(params, layout)
    planes = _flat_planes(y, u, v)
    if texels is not None and _offsets_fit_int32(planes):
        kernels.gather_pattern_yuv(*planes, shift, *texels.kernel_arguments(), colour, result)
        return result  # type: ignore[return-value]
    tables = _texel_tables(params, layout)
    kernels.gather_nearest_yuv(
        *planes,
        shift,
        tables.views,
        tables.rows,
        tables.columns,
        tables.tops,
        tables.lefts,
        colour,
        result,
    )
    return result  # type: ignore[return-value]


def _checked_output(out: NDArray[np.uint8] | None, params: RenderParameters) -> NDArray[np.uint8]:
    """``out`` if it is a writeable ``(H, W, 3)`` uint8 array (any strides: the RGB channels
    of an RGBX buffer, which the output window uploads as a plain copy), else a new one."""
    shape = (params.height, params.width, 3)
    if out is None:
        return np.empty(shape, np.uint8)
    if not isinstance(out, np.ndarray) or out.shape != shape or out.dtype != np.uint8:
        got = (getattr(out, "shape", None), getattr(out, "dtype", None))
        raise InputError(f"out must be a {shape} uint8 array, not {got[0]} {got[1]}")
    if not out.flags.writeable:
        raise InputError("out must be writeable")
    return out


@functools.lru_cache(maxsize=4)
def _colour_tables(matrix: str, range: str) -> NDArray[np.float64]:
    """The kernel's ``(7, 256)`` float64 terms (:data:`_yuv_kernels.TERM_ROWS`), read-only.

    Each row is one product of :func:`conversion.interlace.gpu.yuv_to_rgb_reference`,
    ``(code - offset) * coefficient`` for every code 0-255, computed as it computes them
    (float64, the same operands), so the kernel's sums are its sums.
    """
    conversion, offset = yuv_to_rgb_matrix(matrix, range)
    if conversion[0, 1] != 0.0 or conversion[2, 2] != 0.0:  # pragma: no cover - BT.601/709
        raise AssertionError("red must not depend on U, nor blue on V")
    levels = np.arange(256, dtype=np.float64)
    luma, blue, red = levels - offset[0], levels - offset[1], levels - offset[2]
    terms = np.stack(
        [
            luma * conversion[0, 0],
            luma * conversion[1, 0],
            luma * conversion[2, 0],
            red * conversion[0, 2],
            blue * conversion[2, 1],
            blue * conversion[1, 1],
            red * conversion[1, 2],
        ]
    )
    terms.setflags(write=False)
    return terms


@functools.cache
def _yuv_kernels():  # type: ignore[no-untyped-def]
    if _numba_kernels() is None:
        raise BackendUnavailableError("numba", hint="pip install numba", reason="cannot import it")
    from conversion.interlace import _yuv_kernels

    return _yuv_kernels
