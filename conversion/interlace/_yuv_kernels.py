"""numba kernel for :mod:`conversion.interlace.fast_yuv` (imported only when used).

One pass over the panel's subpixels (rows in parallel, ``prange``): each subpixel reads the
Y, U and V codes of the one quilt texel it shows and converts only its own channel, so a
video frame's 4:2:0 planes become the panel image without an RGB quilt in between.
``cache=True`` keeps the compiled code (``NUMBA_CACHE_DIR`` or ``__pycache__``).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from conversion._numba_loading import numba

__all__ = ["TERM_ROWS", "gather_nearest_yuv"]

#: Rows of the ``terms`` table: the float64 products of
#: :func:`conversion.interlace.gpu.yuv_to_rgb_reference`, one per code 0-255.
TERM_ROWS = ("red_luma", "green_luma", "blue_luma", "red_v", "blue_u", "green_u", "green_v")


@numba.njit(parallel=True, cache=True, nogil=True, boundscheck=False)
def gather_nearest_yuv(
    luma: NDArray[np.uint8],
    blue: NDArray[np.uint8],
    red: NDArray[np.uint8],
    chroma_shift: int,
    views: NDArray[np.unsignedinteger],
    texel_rows: NDArray[np.int64],
    texel_columns: NDArray[np.int64],
    tile_tops: NDArray[np.int64],
    tile_lefts: NDArray[np.int64],
    terms: NDArray[np.float64],
    out: NDArray[np.uint8],
) -> None:
    """``out[y, x, o]`` = channel ``o`` of the YUV texel that subpixel shows, as RGB codes.

    The texel is ``(texel_rows[y] + tile_tops[v], texel_columns[x] + tile_lefts[v])`` of
    the quilt with ``v = views[y, x, o]``; chroma is read at that texel shifted right by
    ``chroma_shift`` (1: 4:2:0, 0: 4:4:4). Each channel is
    ``clip(floor(luma_term[Y] + chroma_terms + 0.5), 0, 255)`` with the rows of ``terms``
    (:data:`TERM_ROWS`): red ``red_luma[Y] + red_v[V]``, blue ``blue_luma[Y] + blue_u[U]``,
    green ``green_luma[Y] + (green_u[U] + green_v[V])``. Those are the float64 products of
    :func:`conversion.interlace.gpu.yuv_to_rgb_reference` added in its order (its red has no
    U term, its blue no V term: a zero product adds nothing), without fastmath, so the
    codes are its codes. The seven 256-entry rows (14 KB) stay in the L1 cache, where the
    256x256 tables they replace (64 KB per channel, 512 KB for green) did not: 45 against
    68 core ms for a Portrait frame of random planes; on a real video frame, whose code
    pairs cluster, 47 against 49 (docs/benchmarks.md, Playback, Session 5).

    Shapes: ``luma (Hq, Wq)``, ``blue``/``red`` ``(Hq >> s, Wq >> s)`` rounded up (any
    strides: the decoder's buffers), ``views (H, W, 3)``, ``texel_rows (H,)``,
    ``texel_columns (W,)``, ``tile_tops``/``tile_lefts`` ``(N,)``, ``terms (7, 256)``,
    ``out (H, W, 3)``.
    """
    height, width, _ = out.shape
    shift = np.uint64(chroma_shift)
    red_luma, green_luma, blue_luma = terms[0], terms[1], terms[2]
    red_v, blue_u, green_u, green_v = terms[3], terms[4], terms[5], terms[6]
    for y in numba.prange(height):
        row = texel_rows[y]
        for x in range(width):
            column = texel_columns[x]
            view = views[y, x, 0]
            qy = np.uint64(row + tile_tops[view])
            qx = np.uint64(column + tile_lefts[view])
            value = math.floor(red_luma[luma[qy, qx]] + red_v[red[qy >> shift, qx >> shift]] + 0.5)
            out[y, x, 0] = np.uint8(min(max(value, 0.0), 255.0))
            view = views[y, x, 1]
            qy = np.uint64(row + tile_tops[view])
            qx = np.uint64(column + tile_lefts[view])
            cy, cx = qy >> shift, qx >> shift
            chroma = green_u[blue[cy, cx]] + green_v[red[cy, cx]]
            value = math.floor(green_luma[luma[qy, qx]] + chroma + 0.5)
            out[y, x, 1] = np.uint8(min(max(value, 0.0), 255.0))
            view = views[y, x, 2]
            qy = np.uint64(row + tile_tops[view])
            qx = np.uint64(column + tile_lefts[view])
            value = math.floor(
                blue_luma[luma[qy, qx]] + blue_u[blue[qy >> shift, qx >> shift]] + 0.5
            )
            out[y, x, 2] = np.uint8(min(max(value, 0.0), 255.0))
