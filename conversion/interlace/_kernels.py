"""numba gather kernels for :mod:`conversion.interlace.fast` (imported only when used).

The kernels walk output rows in parallel (``prange``) and, for each subpixel, read one
(nearest) or two (linear) quilt samples at flat indices built from the plan's offset
tables (:func:`gather_nearest`, the linear ones), or given whole per subpixel
(:func:`gather_indexed`, for a plan that is used again). ``cache=True`` keeps the compiled code in ``__pycache__`` (or
``NUMBA_CACHE_DIR``), so only the first run on a machine pays the compile (~2 s per
dtype combination).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from conversion._numba_loading import numba

__all__ = ["gather_indexed", "gather_linear_8bit", "gather_linear_16bit", "gather_nearest"]


@numba.njit(parallel=True, cache=True, nogil=True, boundscheck=False)
def gather_nearest(
    flat: NDArray[np.generic],
    views: NDArray[np.unsignedinteger],
    row_offsets: NDArray[np.int64],
    column_offsets: NDArray[np.int64],
    view_offsets: NDArray[np.int64],
    out: NDArray[np.generic],
) -> None:
    """``out[y, x, o] = flat[row_offsets[y] + column_offsets[x] + view_offsets[views[y, x, o]] + o]``.

    Shapes: ``flat (Hq·Wq·3,)``, ``views (H, W, 3)``, ``row_offsets (H,)``,
    ``column_offsets (W,)``, ``view_offsets (N,)``, ``out (H, W, 3)``.
    """
    height, width, _ = out.shape
    for y in numba.prange(height):
        row = row_offsets[y]
        for x in range(width):
            texel = row + column_offsets[x]
            for o in range(3):
                # uint64: numba then skips the negative-index wraparound test (~30 % faster).
                out[y, x, o] = flat[np.uint64(texel + view_offsets[views[y, x, o]] + o)]


@numba.njit(parallel=True, cache=True, nogil=True, boundscheck=False)
def gather_indexed(
    flat: NDArray[np.generic], index: NDArray[np.uint32], out: NDArray[np.generic]
) -> None:
    """``out[y, s] = flat[index[y, s]]``: one table load and one gathered load per subpixel.

    Shapes: ``flat (Hq·Wq·3,)``, ``index (H, W·3)`` uint32, ``out (H, W·3)``. Against
    :func:`gather_nearest` this drops the dependent ``view_offsets`` load, for 4 table
    bytes per subpixel instead of 1: 25–35 % less CPU per frame (measured, 1 thread).
    """
    height, width = out.shape
    for y in numba.prange(height):
        for s in range(width):
            out[y, s] = flat[np.uint64(index[y, s])]


@numba.njit(parallel=True, cache=True, nogil=True, boundscheck=False)
def gather_linear_8bit(
    flat: NDArray[np.uint8],
    views: NDArray[np.unsignedinteger],
    weights: NDArray[np.uint16],
    row_offsets: NDArray[np.int64],
    column_offsets: NDArray[np.int64],
    view_offsets: NDArray[np.int64],
    next_view_offsets: NDArray[np.int64],
    out: NDArray[np.uint8],
) -> None:
    """Blend views ``k`` and ``k + 1`` of a uint8 quilt: ``(A·65536 + (B − A)·q + 32768) >> 16``.

    ``A``/``B`` are the texels of view ``k = views[y, x, o]`` and of the view at
    ``next_view_offsets[k]``; ``q = weights[y, x, o]`` in ``[0, 65535]``. int32 is exact
    here (the sum is at most 255·65536 + 32768 < 2**31) and faster than int64.
    """
    height, width, _ = out.shape
    for y in numba.prange(height):
        row = row_offsets[y]
        for x in range(width):
            texel = row + column_offsets[x]
            for o in range(3):
                k = views[y, x, o]
                q = np.int32(weights[y, x, o])
                lower = np.int32(flat[np.uint64(texel + view_offsets[k] + o)])
                upper = np.int32(flat[np.uint64(texel + next_view_offsets[k] + o)])
                out[y, x, o] = (lower * 65536 + (upper - lower) * q + 32768) >> 16


@numba.njit(parallel=True, cache=True, nogil=True, boundscheck=False)
def gather_linear_16bit(
    flat: NDArray[np.uint16],
    views: NDArray[np.unsignedinteger],
    weights: NDArray[np.uint16],
    row_offsets: NDArray[np.int64],
    column_offsets: NDArray[np.int64],
    view_offsets: NDArray[np.int64],
    next_view_offsets: NDArray[np.int64],
    out: NDArray[np.uint16],
) -> None:
    """Blend views ``k`` and ``k + 1`` of a uint16 quilt: ``(A·65536 + (B − A)·q + 32768) >> 16``.

    As :func:`gather_linear_8bit`, in int64 (exact; int32 would overflow).
    """
    height, width, _ = out.shape
    for y in numba.prange(height):
        row = row_offsets[y]
        for x in range(width):
            texel = row + column_offsets[x]
            for o in range(3):
                k = views[y, x, o]
                q = np.int64(weights[y, x, o])
                lower = np.int64(flat[np.uint64(texel + view_offsets[k] + o)])
                upper = np.int64(flat[np.uint64(texel + next_view_offsets[k] + o)])
                out[y, x, o] = (lower * 65536 + (upper - lower) * q + 32768) >> 16
