"""Plain numpy reference of the row splatting renderer (the oracle for the numba kernel).

Each row is rasterised independently: every source pixel ``x`` covers the target pixel
centres in ``[left_x, right_x)`` (see :mod:`conversion.render.splat` for the rule), all
candidate (target pixel, source pixel) pairs are listed at once, and the z-buffer is
resolved by sorting: per target pixel the nearest candidate wins, ties going to the
leftmost source pixel, which is what the sequential kernel does. Slow (about 100× the
kernel) and simple.

Public API
----------
- :func:`render_views_reference` ``(image, disparity, positions, *, gap, offset,
  out_width) -> (views, holes, depth)``
- :func:`splat_row` ``(t, key, colours, connected, out_width, integer) -> (row, hole, z)``
- :func:`render_two_layers_reference` ``(image, disparity, back_image, back_disparity,
  back_offset, positions, *, gap) -> (views, holes)``: the rule of
  :func:`conversion.render._kernels.splat_two_layers`
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["render_two_layers_reference", "render_views_reference", "splat_row"]


def splat_row(
    t: NDArray[np.float64],
    key: NDArray[np.float64],
    colours: NDArray[np.float64],
    connected: NDArray[np.bool_],
    out_width: int,
    integer: bool,
) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.float64]]:
    """Rasterise one row of warped points.

    Parameters
    ----------
    t
        ``(W,)`` target column of each source pixel's centre (pixel index units).
    key
        ``(W,)`` nearness (larger = nearer), linearly interpolated along segments.
    colours
        ``(W, C)`` source colours.
    connected
        ``(W − 1,)``: source pixels ``x`` and ``x + 1`` belong to one surface.
    out_width
        Target row length, pixels.
    integer
        Interpolate integer colours in 16-bit fixed point, as the kernel does:
        ``q = floor(w·2¹⁶)``, ``(a·2¹⁶ + (b − a)·q + 2¹⁵) >> 16``; else float64.

    Returns
    -------
    tuple
        ``row (out_width, C)`` float64 (integral values for integer input),
        ``hole (out_width,)`` and the winning key per pixel ``(out_width,)`` (−inf at
        holes).
    """
    width = t.shape[0]
    channels = colours.shape[1]
    conn = np.append(connected, False)
    prev = np.insert(connected, 0, False)
    t_next = np.append(t[1:], t[-1])
    left = np.where(prev, t, t - 0.5)
    right = np.where(conn, t_next, t + 0.5)
    first = np.clip(np.ceil(left), 0, out_width).astype(np.int64)
    last = np.clip(np.ceil(right), 0, out_width).astype(np.int64)
    counts = np.maximum(last - first, 0)
    total = int(counts.sum())
    row = np.zeros((out_width, channels), dtype=np.float64)
    z_best = np.full(out_width, -np.inf)
    hole = np.ones(out_width, dtype=bool)
    if total == 0:
        return row, hole, z_best
    src = np.repeat(np.arange(width), counts)
    starts = np.cumsum(counts) - counts
    c = first[src] + (np.arange(total) - starts[src])
    nxt = np.minimum(src + 1, width - 1)
    span = np.where(conn[src], t_next[src] - t[src], 1.0)
    w = np.where(conn[src], np.clip((c - t[src]) / span, 0.0, 1.0), 0.0)
    z = np.where(conn[src], key[src] + w * (key[nxt] - key[src]), key[src])
    if integer:
        a = colours[src].astype(np.int64)
        b = colours[nxt].astype(np.int64)
        q = (w * 65536.0).astype(np.int64)[:, None]
        lerp = ((a * 65536 + (b - a) * q + 32768) >> 16).astype(np.float64)
    else:
        lerp = colours[src] + w[:, None] * (colours[nxt] - colours[src])
    colour = np.where(conn[src][:, None], lerp, colours[src])
    order = np.lexsort((src, -z, c))
    c_sorted = c[order]
    winners = order[np.r_[True, c_sorted[1:] != c_sorted[:-1]]]
    row[c[winners]] = colour[winners]
    z_best[c[winners]] = z[winners]
    hole[c[winners]] = False
    return row, hole, z_best


def render_views_reference(
    image: NDArray[np.generic],
    disparity: NDArray[np.floating],
    positions: NDArray[np.float64],
    *,
    gap: float,
    offset: float = 0.0,
    out_width: int | None = None,
) -> tuple[NDArray[np.generic], NDArray[np.bool_], NDArray[np.float32]]:
    """Render views by per-row splatting, in plain numpy.

    Parameters
    ----------
    image
        ``(H, W, C)`` source colours (any numeric dtype; the output has it too).
    disparity
        ``(H, W)`` disparity per unit of position, pixels (finite).
    positions
        ``(N,)`` camera positions: source pixel ``x`` lands at ``x − offset − p·d``.
    gap
        Neighbours are one surface when ``|p·Δd| < gap`` (pixels).
    offset
        Source columns to the left of the view's column 0 (padding), pixels.
    out_width
        Width of the views (default ``W − 2·offset``).

    Returns
    -------
    tuple
        ``views (N, H, Wo, C)``, ``holes (N, H, Wo)``, ``depth (N, H, Wo)`` float32
        (interpolated disparity of the visible surface, −inf at holes).
    """
    if out_width is None:
        out_width = int(image.shape[1] - 2 * offset)
    rows, holes, depth = _render_rows(image, disparity, positions, gap, offset, out_width)
    rows[holes] = 0
    return rows.astype(image.dtype), holes, depth.astype(np.float32)


def _render_rows(
    image: NDArray[np.generic],
    disparity: NDArray[np.floating],
    positions: NDArray[np.float64],
    gap: float,
    offset: float,
    out_width: int,
) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.float64]]:
    """Every view's rows by :func:`splat_row`: float64 colours, holes, float64 nearness."""
    height, width, channels = image.shape
    integer = bool(np.issubdtype(image.dtype, np.integer))
    count = len(positions)
    views = np.zeros((count, height, out_width, channels), dtype=np.float64)
    holes = np.ones((count, height, out_width), dtype=bool)
    depth = np.full((count, height, out_width), -np.inf, dtype=np.float64)
    columns = np.arange(width, dtype=np.float64)
    for view, p in enumerate(np.asarray(positions, dtype=np.float64)):
        for y in range(height):
            d = disparity[y].astype(np.float64)
            t = columns - offset - p * d
            connected = np.abs(p * (d[1:] - d[:-1])) < gap
            views[view, y], holes[view, y], depth[view, y] = splat_row(
                t, d, image[y].astype(np.float64), connected, out_width, integer
            )
    return views, holes, depth


def _fill_missing_runs(
    row: NDArray[np.float64], missing: NDArray[np.bool_], depth: NDArray[np.float64]
) -> None:
    """Fill each run of ``missing`` from its row neighbour with the smaller ``depth``.

    A run touching one end of the row takes the neighbour on the other side; a row with
    nothing but missing pixels is black.
    """
    width = row.shape[0]
    if missing.all():
        row[:] = 0
        return
    starts = np.flatnonzero(missing & ~np.r_[False, missing[:-1]])
    ends = np.flatnonzero(missing & ~np.r_[missing[1:], False]) + 1
    for start, end in zip(starts, ends, strict=True):
        left, right = start - 1, end
        if left < 0:
            source = right
        elif right >= width:
            source = left
        else:
            source = left if depth[left] <= depth[right] else right
        row[start:end] = row[source]


def render_two_layers_reference(
    image: NDArray[np.generic],
    disparity: NDArray[np.floating],
    back_image: NDArray[np.generic],
    back_disparity: NDArray[np.floating],
    back_offset: float,
    positions: NDArray[np.float64],
    *,
    gap: float,
) -> tuple[NDArray[np.generic], NDArray[np.bool_]]:
    """Render a front layer with a back layer under it, in plain numpy (the oracle).

    Each layer is rendered by :func:`render_views_reference` (the back one with
    ``back_offset`` padding columns on its left). Where the front layer has a hole, the
    back layer shows; pixels neither covers take the row neighbour (left or right of the
    run) whose rendered disparity is smaller, the background side.

    Parameters
    ----------
    image
        ``(H, W, C)`` front colours (integer or float).
    disparity
        ``(H, W)`` front disparity per unit of position, pixels.
    back_image
        ``(H, Wb, C)`` back colours, ``Wb = W + 2·back_offset``.
    back_disparity
        ``(H, Wb)`` back disparity, pixels.
    back_offset
        Padding columns on each side of the back layer, pixels.
    positions
        ``(N,)`` camera positions.
    gap
        Surface-joining threshold, pixels.

    Returns
    -------
    tuple
        ``views (N, H, W, C)`` in the image's dtype and ``holes (N, H, W)``: the front
        layer's holes (what the back layer or the row fill supplied).
    """
    width = image.shape[1]
    front, holes, front_depth = _render_rows(image, disparity, positions, gap, 0.0, width)
    back, back_holes, back_depth = _render_rows(
        back_image, back_disparity, positions, gap, back_offset, width
    )
    views = np.where(holes[..., None], back, front)
    depth = np.where(holes, back_depth, front_depth)
    missing = holes & back_holes
    depth[missing] = np.inf
    for view, y in zip(*np.nonzero(missing.any(axis=2)), strict=True):
        _fill_missing_runs(views[view, y], missing[view, y], depth[view, y])
    return views.astype(image.dtype), holes
