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

__all__ = ["gather_nearest_yuv"]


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
    red_codes: NDArray[np.uint8],
    blue_codes: NDArray[np.uint8],
    green_luma: NDArray[np.float64],
    green_chroma: NDArray[np.float64],
    out: NDArray[np.uint8],
) -> None:
    """``out[y, x, o]`` = channel ``o`` of the YUV texel that subpixel shows, as RGB codes.

    The texel is ``(texel_rows[y] + tile_tops[v], texel_columns[x] + tile_lefts[v])`` of
    the quilt with ``v = views[y, x, o]``; chroma is read at that texel shifted right by
    ``chroma_shift`` (1: 4:2:0, 0: 4:4:4). Red is ``red_codes[Y, V]``, blue
    ``blue_codes[Y, U]`` (256x256 tables: red has no U term, blue no V term), green
    ``clip(floor(green_luma[Y] + green_chroma[U, V] + 0.5), 0, 255)``: the tables hold the
    float64 terms of :func:`conversion.interlace.gpu.yuv_to_rgb_reference`, added in its
    order, so the codes are its codes.

    Shapes: ``luma (Hq, Wq)``, ``blue``/``red`` ``(Hq >> s, Wq >> s)`` rounded up,
    ``views (H, W, 3)``, ``texel_rows (H,)``, ``texel_columns (W,)``,
    ``tile_tops``/``tile_lefts`` ``(N,)``, ``red_codes``/``blue_codes`` ``(256, 256)``,
    ``green_luma (256,)``, ``green_chroma (256, 256)``, ``out (H, W, 3)``.
    """
    height, width, _ = out.shape
    shift = np.uint64(chroma_shift)
    for y in numba.prange(height):
        row = texel_rows[y]
        for x in range(width):
            column = texel_columns[x]
            view = views[y, x, 0]
            qy = np.uint64(row + tile_tops[view])
            qx = np.uint64(column + tile_lefts[view])
            out[y, x, 0] = red_codes[luma[qy, qx], red[qy >> shift, qx >> shift]]
            view = views[y, x, 1]
            qy = np.uint64(row + tile_tops[view])
            qx = np.uint64(column + tile_lefts[view])
            chroma = green_chroma[blue[qy >> shift, qx >> shift], red[qy >> shift, qx >> shift]]
            value = math.floor(green_luma[luma[qy, qx]] + chroma + 0.5)
            out[y, x, 1] = np.uint8(min(max(value, 0.0), 255.0))
            view = views[y, x, 2]
            qy = np.uint64(row + tile_tops[view])
            qx = np.uint64(column + tile_lefts[view])
            out[y, x, 2] = blue_codes[luma[qy, qx], blue[qy >> shift, qx >> shift]]
