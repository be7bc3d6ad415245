"""numba kernels for :mod:`conversion.render` (imported only when a view is rendered).

Both kernels walk ``(view, block of rows)`` pairs in parallel (``prange``), each with a
private row z-buffer. ``cache=True`` keeps the compiled code between runs.

Colour interpolation is exact integer arithmetic for integer images (the weight is
quantised to ``q = floor(w·2¹⁶)``, colour ``(a·2¹⁶ + (b − a)·q + 2¹⁵) >> 16``) and
float64 for float images; :mod:`conversion.render.reference` does the same, so the two
agree bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from conversion._numba_loading import numba

__all__ = ["ROWS_PER_TASK", "nearest_rows", "splat_rows", "splat_two_layers"]

#: Rows one parallel task renders (the z-buffer is allocated once per task).
ROWS_PER_TASK = 16


@numba.njit(inline="always", boundscheck=False, nogil=True)
def _ceil(value: float) -> int:
    # math.ceil lowers to one rounding instruction: 10 % of the whole splat against the
    # truncate-and-compare form (same integers for every finite value; measured).
    return math.ceil(value)


@numba.njit(inline="always", boundscheck=False, nogil=True)
def _put(
    c: int,
    t0: float,
    inverse_span: float,
    d0: float,
    dd: float,
    zbuf: NDArray[np.float64],
    target: NDArray[np.generic],
    row: NDArray[np.generic],
    x: int,
    integer: bool,
) -> None:
    w = (c - t0) * inverse_span
    if w < 0.0:
        w = 0.0
    z = d0 + w * dd
    if z > zbuf[c]:
        zbuf[c] = z
        if integer:
            q = np.int64(w * 65536.0)
            if target.shape[1] == 3:  # unrolled: the common RGB case
                a0, a1, a2 = np.int64(row[x, 0]), np.int64(row[x, 1]), np.int64(row[x, 2])
                target[c, 0] = (a0 * 65536 + (np.int64(row[x + 1, 0]) - a0) * q + 32768) >> 16
                target[c, 1] = (a1 * 65536 + (np.int64(row[x + 1, 1]) - a1) * q + 32768) >> 16
                target[c, 2] = (a2 * 65536 + (np.int64(row[x + 1, 2]) - a2) * q + 32768) >> 16
                return
            for k in range(target.shape[1]):
                a = np.int64(row[x, k])
                target[c, k] = (a * 65536 + (np.int64(row[x + 1, k]) - a) * q + 32768) >> 16
        else:
            for k in range(target.shape[1]):
                a = np.float64(row[x, k])
                target[c, k] = a + w * (np.float64(row[x + 1, k]) - a)


@numba.njit(inline="always", boundscheck=False, nogil=True)
def _splat_row(
    row: NDArray[np.generic],
    row_d: NDArray[np.float32],
    p: float,
    offset: float,
    gap: float,
    integer: bool,
    zbuf: NDArray[np.float64],
    target: NDArray[np.generic],
    start: int,
    stop: int,
) -> None:
    """Splat source pixels ``start ≤ x < stop`` of a row into ``target`` (``(Wo, C)``).

    Each pixel is drawn exactly as in a pass over the whole row (its joins to ``x − 1``
    and ``x + 1`` are read from the row), so a span writes what the whole row would write
    with those pixels, in the same order, under the z-buffer ``zbuf``.
    """
    width = row.shape[0]
    channels = row.shape[1]
    out_width = target.shape[0]
    d1 = np.float64(row_d[start])
    t1 = start - offset - p * d1
    previous_connected = start > 0 and abs(p * (d1 - np.float64(row_d[start - 1]))) < gap
    for x in range(start, stop):
        d0 = d1
        t0 = t1
        connected = False
        if x + 1 < width:
            d1 = np.float64(row_d[x + 1])
            t1 = (x + 1) - offset - p * d1
            connected = abs(p * (d1 - d0)) < gap
        left = t0 if previous_connected else t0 - 0.5
        right = t1 if connected else t0 + 0.5
        previous_connected = connected
        first = max(_ceil(left), 0)
        last = min(_ceil(right), out_width)  # exclusive
        if connected:
            # A joined pair covers < 2.5 px: at most three centres (unrolled).
            inverse_span = 1.0 / (t1 - t0)
            dd = d1 - d0
            if first < last:
                _put(first, t0, inverse_span, d0, dd, zbuf, target, row, x, integer)
                if first + 1 < last:
                    _put(first + 1, t0, inverse_span, d0, dd, zbuf, target, row, x, integer)
                    if first + 2 < last:
                        _put(first + 2, t0, inverse_span, d0, dd, zbuf, target, row, x, integer)
        elif first < last and d0 > zbuf[first]:
            # A segment's end covers < 1 px: at most one centre.
            zbuf[first] = d0
            for k in range(channels):
                target[first, k] = row[x, k]


@numba.njit(parallel=True, cache=True, nogil=True, boundscheck=False)
def splat_rows(
    image: NDArray[np.generic],
    disparity: NDArray[np.float32],
    positions: NDArray[np.float64],
    offset: float,
    gap: float,
    integer: bool,
    out: NDArray[np.generic],
    holes: NDArray[np.bool_],
    depth: NDArray[np.float32],
    write_depth: bool,
) -> None:
    """Z-buffered row splatting (the rule is in :mod:`conversion.render.splat`).

    Shapes: ``image (H, W, C)``, ``disparity (H, W)``, ``positions (N,)``,
    ``out (N, H, Wo, C)``, ``holes (N, H, Wo)``, ``depth (N, H, Wo)`` (or ``(1, 1, 1)``
    when ``write_depth`` is False).
    """
    height, width = image.shape[:2]
    count = positions.shape[0]
    out_width = out.shape[2]
    chunks = (height + ROWS_PER_TASK - 1) // ROWS_PER_TASK
    for task in numba.prange(count * chunks):
        view = task // chunks
        start = (task % chunks) * ROWS_PER_TASK
        p = positions[view]
        zbuf = np.empty(out_width)
        for y in range(start, min(start + ROWS_PER_TASK, height)):
            target = out[view, y]
            hole_row = holes[view, y]
            # Holes stay black: clear the row first (a vectorised fill) rather than
            # testing every pixel afterwards.
            for c in range(out_width):
                zbuf[c] = -np.inf
            target[:] = 0
            _splat_row(image[y], disparity[y], p, offset, gap, integer, zbuf, target, 0, width)
            for c in range(out_width):
                hole_row[c] = zbuf[c] == -np.inf
            if write_depth:
                for c in range(out_width):
                    depth[view, y, c] = zbuf[c]


@numba.njit(parallel=True, cache=True, nogil=True, boundscheck=False)
def splat_two_layers(
    image: NDArray[np.generic],
    disparity: NDArray[np.float32],
    back_image: NDArray[np.generic],
    back_disparity: NDArray[np.float32],
    back_offset: float,
    positions: NDArray[np.float64],
    gap: float,
    integer: bool,
    out: NDArray[np.generic],
    holes: NDArray[np.bool_],
) -> None:
    """Splat a front layer, and a back layer under it, in one pass per row.

    The front layer is rendered exactly as :func:`splat_rows` does (no offset). Where it
    leaves a hole, the back layer (``back_offset`` padding columns on the left) shows;
    pixels neither covers take the nearest covered pixel of the row on the side with
    the smaller rendered disparity (the background). ``holes`` are the front layer's.

    The back layer is drawn only where it can show: for each run of front holes
    ``[c0, c1)``, the source pixels whose footprint can reach it. A pixel ``x`` covers
    centres in ``[t − ½, t + 1 + gap)`` with ``t = x − offset − p·d``, and ``p·d`` lies
    within the row's range ``[lo, hi]`` (computed once per frame), so ``x`` is in
    ``(c0 − 1 − gap + offset + lo, c1 − ½ + offset + hi]`` (one pixel of margin each side).
    Every back pixel that can reach a hole is drawn, in the row's order, so the result is
    the whole row's (most rows of most views have no hole at all).

    Shapes: ``image (H, W, C)``, ``back_image (H, W + 2·back_offset, C)``,
    ``out (N, H, W, C)``, ``holes (N, H, W)``.
    """
    height, width, channels = image.shape
    back_width = back_image.shape[1]
    count = positions.shape[0]
    out_width = out.shape[2]
    back_low = np.empty(height)
    back_high = np.empty(height)
    for y in numba.prange(height):
        low = np.inf
        high = -np.inf
        for x in range(back_width):
            value = np.float64(back_disparity[y, x])
            low = min(low, value)
            high = max(high, value)
        back_low[y] = low
        back_high[y] = high
    chunks = (height + ROWS_PER_TASK - 1) // ROWS_PER_TASK
    for task in numba.prange(count * chunks):
        view = task // chunks
        start = (task % chunks) * ROWS_PER_TASK
        p = positions[view]
        zbuf = np.empty(out_width)
        zback = np.empty(out_width)
        back = np.empty((out_width, channels), dtype=out.dtype)
        missing = np.empty(out_width, dtype=np.bool_)
        for y in range(start, min(start + ROWS_PER_TASK, height)):
            for c in range(out_width):
                zbuf[c] = -np.inf
            target = out[view, y]
            _splat_row(image[y], disparity[y], p, 0.0, gap, integer, zbuf, target, 0, width)
            hole_row = holes[view, y]
            low = min(p * back_low[y], p * back_high[y])
            high = max(p * back_low[y], p * back_high[y])
            window_start = -1
            window_stop = -1
            c = 0
            while c < out_width:
                if zbuf[c] > -np.inf:
                    hole_row[c] = False
                    c += 1
                    continue
                run = c
                while c < out_width and zbuf[c] == -np.inf:
                    hole_row[c] = True
                    zback[c] = -np.inf
                    c += 1
                first = max(math.floor(run - 2.0 - gap + back_offset + low), 0)
                stop = min(_ceil(c + 1.0 + back_offset + high), back_width)
                if window_start < 0:
                    window_start, window_stop = first, stop
                elif first <= window_stop:
                    window_stop = max(window_stop, stop)
                else:
                    if window_start < window_stop:
                        _splat_row(back_image[y], back_disparity[y], p, back_offset, gap,
                                   integer, zback, back, window_start, window_stop)  # fmt: skip
                    window_start, window_stop = first, stop
            if window_start < 0:
                continue  # no hole in this row
            if window_start < window_stop:
                _splat_row(back_image[y], back_disparity[y], p, back_offset, gap,
                           integer, zback, back, window_start, window_stop)  # fmt: skip
            any_missing = False
            for c in range(out_width):
                missing[c] = False
                if hole_row[c]:
                    if zback[c] > -np.inf:
                        zbuf[c] = zback[c]
                        for k in range(channels):
                            target[c, k] = back[c, k]
                    else:
                        missing[c] = True
                        any_missing = True
                        zbuf[c] = np.inf
            if any_missing:
                _fill_runs(target, missing, zbuf)


@numba.njit(inline="always", nogil=True, boundscheck=False)
def _fill_runs(
    target: NDArray[np.generic], missing: NDArray[np.bool_], depth: NDArray[np.float64]
) -> None:
    """Fill runs of ``missing`` pixels from the row neighbour with the smaller depth."""
    width = target.shape[0]
    channels = target.shape[1]
    c = 0
    while c < width:
        if not missing[c]:
            c += 1
            continue
        end = c
        while end < width and missing[end]:
            end += 1
        left = c - 1
        right = end
        if left < 0 and right >= width:
            for q in range(c, end):
                for k in range(channels):
                    target[q, k] = 0
            return
        if left < 0:
            source = right
        elif right >= width:
            source = left
        else:
            source = left if depth[left] <= depth[right] else right
        for q in range(c, end):
            for k in range(channels):
                target[q, k] = target[source, k]
        c = end


@numba.njit(parallel=True, cache=True, nogil=True, boundscheck=False)
def nearest_rows(
    image: NDArray[np.generic],
    disparity: NDArray[np.float32],
    positions: NDArray[np.float64],
    offset: float,
    out: NDArray[np.generic],
    holes: NDArray[np.bool_],
) -> None:
    """Naive forward warp: each source pixel to the nearest target pixel, z-buffered.

    No crack closing: a magnified surface leaves 1-pixel cracks that count as holes.
    """
    height, width, channels = image.shape
    count = positions.shape[0]
    out_width = out.shape[2]
    chunks = (height + ROWS_PER_TASK - 1) // ROWS_PER_TASK
    for task in numba.prange(count * chunks):
        view = task // chunks
        start = (task % chunks) * ROWS_PER_TASK
        p = positions[view]
        zbuf = np.empty(out_width)
        for y in range(start, min(start + ROWS_PER_TASK, height)):
            for c in range(out_width):
                zbuf[c] = -np.inf
            for x in range(width):
                d = np.float64(disparity[y, x])
                c = int(np.floor(x - offset - p * d + 0.5))
                if 0 <= c < out_width and d > zbuf[c]:
                    zbuf[c] = d
                    for k in range(channels):
                        out[view, y, c, k] = image[y, x, k]
            for c in range(out_width):
                hole = zbuf[c] == -np.inf
                holes[view, y, c] = hole
                if hole:
                    for k in range(channels):
                        out[view, y, c, k] = 0
