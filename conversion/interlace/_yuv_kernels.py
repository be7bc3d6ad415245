"""numba kernels for :mod:`conversion.interlace.fast_yuv` (imported only when used).

One pass over the panel's subpixels (rows in parallel, ``prange``): each subpixel reads the
Y, U and V codes of the one quilt texel it shows and converts only its own channel, so a
video frame's 4:2:0 planes become the panel image without an RGB quilt in between.

Two kernels find that texel:

- :func:`gather_pattern_yuv` (panels of up to 256 views: every real one) computes each
  subpixel's view from the per-row fixed-point lens phase of
  :func:`conversion.interlace.fast.pattern_tables`, with
  :func:`~conversion.interlace._pattern_kernels.pattern_view` (the RGB pattern gather's
  arithmetic), and takes the reference's texel from the pattern's patch list where that
  view could differ; no per-subpixel table is read.
- :func:`gather_nearest_yuv` reads the plan's per-subpixel view table (panels the pattern
  cannot serve).

Both convert a channel with :func:`yuv_channel`, so their codes are the same.
``cache=True`` keeps the compiled code (``NUMBA_CACHE_DIR`` or ``__pycache__``). numba
checks only this file's timestamp before it loads that code, so an edit to what it
inlines from ``_pattern_kernels`` (``pattern_view``, ``lane_views``) reaches these
kernels once this file is touched too (or the cache cleared).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic
from numpy.typing import NDArray

from conversion._numba_loading import numba
from conversion.interlace._pattern_kernels import (
    ROWS_PER_TASK,
    lane_views,
    pattern_view,
    splat8,
)

__all__ = [
    "TERM_ROWS",
    "gather_nearest_yuv",
    "gather_pattern_yuv",
    "texel_offsets",
    "texel_offsets8",
    "yuv_channel",
]

#: Rows of the ``terms`` table: the float64 products of
#: :func:`conversion.interlace.gpu.yuv_to_rgb_reference`, one per code 0-255.
TERM_ROWS = ("red_luma", "green_luma", "blue_luma", "red_v", "blue_u", "green_u", "green_v")


@numba.njit(cache=True, inline="always")
def yuv_channel(
    channel: int,
    luma_at: np.uint64,
    chroma_at: np.uint64,
    luma: NDArray[np.uint8],
    blue: NDArray[np.uint8],
    red: NDArray[np.uint8],
    terms: NDArray[np.float64],
) -> np.uint8:
    """Output channel ``channel`` (0 red, 1 green, 2 blue) of one quilt texel, from its
    samples at flat offsets into the planes' buffers (``luma[luma_at]``,
    ``blue[chroma_at]``, ``red[chroma_at]``).

    The code is ``clip(floor(luma_term[Y] + chroma_terms + 0.5), 0, 255)`` with the rows
    of ``terms`` (:data:`TERM_ROWS`): red ``red_luma[Y] + red_v[V]``, blue
    ``blue_luma[Y] + blue_u[U]``, green ``green_luma[Y] + (green_u[U] + green_v[V])``.
    Those are the float64 products of
    :func:`conversion.interlace.gpu.yuv_to_rgb_reference` added in its order (its red has
    no U term, its blue no V term: a zero product adds nothing), without fastmath, so the
    codes are its codes. The seven 256-entry rows (14 KB) stay in the L1 cache, where the
    256x256 tables they replace (64 KB per channel, 512 KB for green) did not
    (docs/benchmarks.md, Playback, Session 5). ``np.floor`` keeps the value a float64
    until the clip (``math.floor`` is an int64 in numba, converted back for the clip):
    the same codes, since a sum of these terms is far below 2**53, and 20 % less CPU for
    a Portrait frame (Session 6). ``channel`` is a constant where the kernels call it in
    their main loops: the branches fold away.
    """
    if channel == 0:
        value = np.floor(terms[0, luma[luma_at]] + terms[3, red[chroma_at]] + 0.5)
    elif channel == 1:
        chroma = terms[5, blue[chroma_at]] + terms[6, red[chroma_at]]
        value = np.floor(terms[1, luma[luma_at]] + chroma + 0.5)
    else:
        value = np.floor(terms[2, luma[luma_at]] + terms[4, blue[chroma_at]] + 0.5)
    return np.uint8(min(max(value, 0.0), 255.0))


@numba.njit(parallel=True, cache=True, nogil=True, boundscheck=False)
def gather_nearest_yuv(
    luma: NDArray[np.uint8],
    blue: NDArray[np.uint8],
    red: NDArray[np.uint8],
    luma_stride: int,
    chroma_stride: int,
    chroma_shift: int,
    views: NDArray[np.unsignedinteger],
    texel_rows: NDArray[np.int64],
    texel_columns: NDArray[np.int64],
    tile_tops: NDArray[np.int64],
    tile_lefts: NDArray[np.int64],
    terms: NDArray[np.float64],
    out: NDArray[np.uint8],
) -> None:
    """``out[y, x, o]`` = channel ``o`` of the YUV texel that subpixel shows, as RGB codes,
    through the plan's per-subpixel view table (panels the pattern cannot serve).

    The texel is ``(qy, qx) = (texel_rows[y] + tile_tops[v], texel_columns[x] +
    tile_lefts[v])`` of the quilt with ``v = views[y, x, o]``, read at
    ``luma[qy·luma_stride + qx]`` and chroma ``(qy >> s)·chroma_stride + (qx >> s)``
    (``s = chroma_shift``: 1 for 4:2:0, 0 for 4:4:4), converted by :func:`yuv_channel`.

    Shapes: ``luma``, ``blue``, ``red`` 1D (each plane's buffer from its first sample,
    rows ``luma_stride`` / ``chroma_stride`` apart), ``views (H, W, 3)``,
    ``texel_rows (H,)``, ``texel_columns (W,)``, ``tile_tops``/``tile_lefts`` ``(N,)``,
    ``terms (7, 256)``, ``out (H, W, 3)`` (any strides).
    """
    height, width, _ = out.shape
    for y in numba.prange(height):
        row = texel_rows[y]
        for x in range(width):
            column = texel_columns[x]
            # One call per channel, each with its channel as a constant.
            for_red = _texel_at(
                row + tile_tops[views[y, x, 0]], column + tile_lefts[views[y, x, 0]],
                luma_stride, chroma_stride, chroma_shift,
            )  # fmt: skip
            out[y, x, 0] = yuv_channel(0, for_red[0], for_red[1], luma, blue, red, terms)
            for_green = _texel_at(
                row + tile_tops[views[y, x, 1]], column + tile_lefts[views[y, x, 1]],
                luma_stride, chroma_stride, chroma_shift,
            )  # fmt: skip
            out[y, x, 1] = yuv_channel(1, for_green[0], for_green[1], luma, blue, red, terms)
            for_blue = _texel_at(
                row + tile_tops[views[y, x, 2]], column + tile_lefts[views[y, x, 2]],
                luma_stride, chroma_stride, chroma_shift,
            )  # fmt: skip
            out[y, x, 2] = yuv_channel(2, for_blue[0], for_blue[1], luma, blue, red, terms)


@numba.njit(cache=True, inline="always")
def _texel_at(
    qy: int, qx: int, luma_stride: int, chroma_stride: int, shift: int
) -> tuple[np.uint64, np.uint64]:
    """Flat luma and chroma offsets of quilt texel ``(qy, qx)`` (uint64: numba then skips
    the negative-index wraparound test)."""
    return (
        np.uint64(qy * luma_stride + qx),
        np.uint64((qy >> shift) * chroma_stride + (qx >> shift)),
    )


@intrinsic
def texel_offsets8(  # type: ignore[no-untyped-def]
    typingctx, even, odd, dx, inv, n_views, magic, top, tile_height, tile_width,
    tile_row_width, columns, x, luma_stride, chroma_stride, shift, luma_row, chroma_row, at,
):  # fmt: skip
    """The flat plane offsets of the texels of pixels ``x`` to ``x + 7`` (``x`` even), one
    channel: ``luma_row[at + j]`` and ``chroma_row[at + j]`` for ``j < 8``.

    Views and tile rows from ``_pattern_kernels.lane_views`` (the RGB pattern gather's
    lanes), then in ``<8 x i32>`` lanes with wraparound: texel row
    ``qy = top − r·tile_height``, column ``qx = columns[x + j] + k·tile_width −
    r·tile_row_width``, ``qy·luma_stride + qx`` and ``(qy >> shift)·chroma_stride +
    (qx >> shift)``. Exact where both offsets are below 2**31 (the caller checks the
    planes' spans): arithmetic modulo 2**32 gives the true value of a result in range,
    whatever its intermediate products were. Two vector stores per call.
    """
    signature = types.void(
        even, odd, dx, inv, n_views, magic, top, tile_height, tile_width, tile_row_width,
        columns, x, luma_stride, chroma_stride, shift, luma_row, chroma_row, at,
    )  # fmt: skip

    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        even_v, odd_v, dx_v, inv_v, n_v, magic_v, top_v, height_v, width_v = args[:9]
        row_width_v, columns_v, x_v, luma_stride_v, chroma_stride_v, shift_v = args[9:15]
        luma_row_v, chroma_row_v, at_v = args[15:]
        vector = ir.VectorType(ir.IntType(32), 8)

        def splat(value: Any) -> Any:
            return splat8(builder, value)

        def data(position: int, array: Any) -> Any:
            return context.make_array(sig.args[position])(context, builder, array).data

        view, tile_row = lane_views(builder, even_v, odd_v, dx_v, inv_v, n_v, magic_v)
        qy = builder.sub(splat(top_v), builder.mul(tile_row, splat(height_v)))
        column_pointer = builder.gep(data(10, columns_v), [x_v])
        texel_columns = builder.load(builder.bitcast(column_pointer, vector.as_pointer()), align=4)
        qx = builder.add(texel_columns, builder.mul(view, splat(width_v)))
        qx = builder.sub(qx, builder.mul(tile_row, splat(row_width_v)))
        luma_at = builder.add(builder.mul(qy, splat(luma_stride_v)), qx)
        shift_lanes = splat(shift_v)
        chroma_y, chroma_x = builder.lshr(qy, shift_lanes), builder.lshr(qx, shift_lanes)
        chroma_at = builder.add(builder.mul(chroma_y, splat(chroma_stride_v)), chroma_x)
        for position, row, value in ((15, luma_row_v, luma_at), (16, chroma_row_v, chroma_at)):
            pointer = builder.gep(data(position, row), [at_v])
            builder.store(value, builder.bitcast(pointer, vector.as_pointer()), align=4)
        return context.get_dummy_value()

    return signature, codegen


@numba.njit(cache=True, inline="always")
def texel_offsets(
    phase: int,
    inv: int,
    n_views: int,
    magic: int,
    top: int,
    tile_height: int,
    tile_width: int,
    tile_row_width: int,
    column: int,
    luma_stride: int,
    chroma_stride: int,
    shift: int,
) -> tuple[np.uint64, np.uint64]:
    """One subpixel's flat luma and chroma offsets, as :func:`texel_offsets8` computes
    them (exact in int64)."""
    view = pattern_view(phase, inv, n_views)
    tile_row = (view * magic) >> 16
    qy = top - tile_row * tile_height
    qx = column + view * tile_width - tile_row * tile_row_width
    return _texel_at(qy, qx, luma_stride, chroma_stride, shift)


@numba.njit(parallel=True, cache=True, nogil=True, boundscheck=False)
def gather_pattern_yuv(
    luma: NDArray[np.uint8],
    blue: NDArray[np.uint8],
    red: NDArray[np.uint8],
    luma_stride: int,
    chroma_stride: int,
    chroma_shift: int,
    row_tops: NDArray[np.int64],
    row_phases: NDArray[np.int64],
    texel_columns: NDArray[np.int32],
    dx: int,
    inv: int,
    n_views: int,
    magic: int,
    tile_height: int,
    tile_width: int,
    tile_row_width: int,
    patch_starts: NDArray[np.int64],
    patch_positions: NDArray[np.int64],
    patch_rows: NDArray[np.int64],
    patch_columns: NDArray[np.int64],
    terms: NDArray[np.float64],
    out: NDArray[np.uint8],
) -> None:
    """Nearest YUV interlace without a per-subpixel table: views from the lens phase.

    Subpixel ``(y, x, o)`` has the fixed-point phase ``P = row_phases[y, o, x mod 2] +
    x·dx``, the view ``k`` and tile row ``r = k // columns`` of the RGB pattern gather
    (:mod:`conversion.interlace._pattern_kernels`); its texel is quilt row
    ``row_tops[y] − r·tile_height`` (view 0's tile is the bottom-left one) and column
    ``texel_columns[x] + k·tile_width − r·tile_row_width`` (``tile_row_width`` =
    columns·tile_width). Per row and channel, a first pass writes each subpixel's flat
    offsets into the luma and chroma buffers (``luma[qy·luma_stride + qx]``, chroma at
    ``(qy >> s, qx >> s)`` with ``chroma_stride``; 8 pixels at a time,
    :func:`texel_offsets8`) into two int32 row buffers in L1; the second converts each
    subpixel with :func:`yuv_channel`. The subpixels whose pattern view is not the
    reference's (``patch_starts (H + 1,)``; per patch ``patch_positions``: ``3·x + o``,
    and the reference's texel ``patch_rows``, ``patch_columns``) are converted again
    from the reference's texel after their row, so the image is
    ``interlace_reference(yuv_to_rgb_reference(...))``.

    Flat offsets, not 2D indexing through the view table: 26 against 38 ms of one core
    for the gather of a Portrait frame from offsets already computed (random planes,
    docs/benchmarks.md, Playback, Session 6).

    Shapes: ``luma``, ``blue``, ``red`` 1D (each plane's buffer from its first sample,
    rows ``luma_stride`` / ``chroma_stride`` apart, every offset below 2**31),
    ``row_tops (H,)``, ``row_phases (H, 3, 2)``, ``texel_columns (W,)`` int32,
    ``terms (7, 256)``, ``out (H, W, 3)`` (any strides).
    """
    height, width, _ = out.shape
    body = width - width % 8
    tasks = (height + ROWS_PER_TASK - 1) // ROWS_PER_TASK
    for task in numba.prange(tasks):
        luma_rows = np.empty((3, max(width, 1)), dtype=np.int32)
        chroma_rows = np.empty((3, max(width, 1)), dtype=np.int32)
        for y in range(task * ROWS_PER_TASK, min((task + 1) * ROWS_PER_TASK, height)):
            top = row_tops[y]
            for o in range(3):
                even, odd = row_phases[y, o, 0], row_phases[y, o, 1]
                luma_row, chroma_row = luma_rows[o], chroma_rows[o]
                for x in range(0, body, 8):
                    texel_offsets8(
                        even + x * dx, odd + x * dx, dx, inv, n_views, magic, top, tile_height,
                        tile_width, tile_row_width, texel_columns, x, luma_stride,
                        chroma_stride, chroma_shift, luma_row, chroma_row, x,
                    )  # fmt: skip
                for x in range(body, width):
                    luma_at, chroma_at = texel_offsets(
                        row_phases[y, o, x & 1] + x * dx, inv, n_views, magic, top,
                        tile_height, tile_width, tile_row_width, texel_columns[x],
                        luma_stride, chroma_stride, chroma_shift,
                    )  # fmt: skip
                    luma_row[x], chroma_row[x] = np.int32(luma_at), np.int32(chroma_at)
            for x in range(width):
                # uint64: numba then skips the negative-index wraparound test.
                luma_at, chroma_at = np.uint64(luma_rows[0, x]), np.uint64(chroma_rows[0, x])
                out[y, x, 0] = yuv_channel(0, luma_at, chroma_at, luma, blue, red, terms)
                luma_at, chroma_at = np.uint64(luma_rows[1, x]), np.uint64(chroma_rows[1, x])
                out[y, x, 1] = yuv_channel(1, luma_at, chroma_at, luma, blue, red, terms)
                luma_at, chroma_at = np.uint64(luma_rows[2, x]), np.uint64(chroma_rows[2, x])
                out[y, x, 2] = yuv_channel(2, luma_at, chroma_at, luma, blue, red, terms)
            for patch in range(patch_starts[y], patch_starts[y + 1]):
                position = patch_positions[patch]
                x, o = position // 3, position % 3
                luma_at, chroma_at = _texel_at(
                    patch_rows[patch], patch_columns[patch], luma_stride, chroma_stride,
                    chroma_shift,
                )  # fmt: skip
                out[y, x, o] = yuv_channel(o, luma_at, chroma_at, luma, blue, red, terms)
