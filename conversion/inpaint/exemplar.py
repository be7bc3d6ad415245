"""The ``exemplar`` inpainting method: the background layer continued by copying background.

Like ``layered`` (:mod:`conversion.inpaint.layered`), the background behind every depth
edge is built once, in the source view, as a second layer rendered under the picture.
What differs is what fills that layer where the foreground hid it, and beyond the frame:

1. **Band (behind the foreground).** Each connected band region takes the texture of
   the background beside it (its high frequencies, added to the Telea fill), shifted along the row by one offset ``δ`` for the whole
   region, so texture and vertical structure continue instead of being smeared. ``δ``
   is chosen among candidates ``w … 3w`` (``w`` = the region's widest run) as the one
   under which the background strip next to the band best matches itself shifted by
   ``δ`` (least mean squared difference): the offset at which the background repeats.
   This is the dominant-offset idea of He & Sun, "Statistics of patch offsets for image
   completion" (ECCV 2012), with one offset per region and no graph cut. Copies must come
   from background (disparity at most the band's, not the band itself); pixels without
   one keep the ``layered`` (Telea) fill.
2. **Beyond the frame edge.** The layer is extended by periodic continuation: column
   ``W + k`` repeats column ``W + k − δ`` (and mirrored at the left), ``δ`` chosen the
   same way on the strip along the edge, the disparity copied with the colour, instead
   of ``layered``'s mirror image.

Everything else (band detection, depths, the two-layer render) is ``layered``'s.

Public API
----------
- :func:`exemplar_layer` ``(image, disparity, max_position, **options) -> BackgroundLayer``
- :func:`periodic_pad` ``(layer, pad) -> (colour, disparity)``
- :func:`inpaint` ``(request, *, margin=2, radius=3.0) -> NDArray``
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import cv2
import numpy as np
from numpy.typing import NDArray

from conversion.inpaint.layered import (
    DEFAULT_EDGE_PX,
    BackgroundLayer,
    background_layer,
    render_under,
)

if TYPE_CHECKING:
    from conversion.inpaint import InpaintRequest

__all__ = ["exemplar_layer", "inpaint", "periodic_pad"]

#: Width of the background strip whose self-match picks an offset, pixels.
STRIP = 8


def _candidates(width: int, limit: int) -> NDArray[np.int64]:
    low = max(1, width)
    high = max(low, min(3 * low, limit))
    return np.unique(np.linspace(low, high, num=min(96, high - low + 1)).round().astype(np.int64))


def _best_offset(
    grey: NDArray[np.float32],
    valid: NDArray[np.bool_],
    rows: NDArray[np.int64],
    cols: NDArray[np.int64],
    direction: int,
    candidates: NDArray[np.int64],
) -> int | None:
    """The offset ``δ`` minimising the mean squared self-difference of the strip pixels."""
    width = grey.shape[1]
    best, best_cost = None, np.inf
    for delta in candidates:
        src = cols + direction * int(delta)
        inside = (src >= 0) & (src < width)
        if inside.sum() < max(4, cols.size // 2):
            continue
        ok = inside.copy()
        ok[inside] = valid[rows[inside], src[inside]]
        if ok.sum() < max(4, cols.size // 2):
            continue
        diff = grey[rows[ok], cols[ok]] - grey[rows[ok], src[ok]]
        cost = float(np.mean(diff * diff))
        if cost < best_cost:
            best, best_cost = int(delta), cost
    return best


def exemplar_layer(
    image: NDArray[np.uint8],
    disparity: NDArray[np.float32],
    max_position: float,
    *,
    edge_px: float = DEFAULT_EDGE_PX,
    margin: int = 2,
    radius: float = 3.0,
    detail_only: bool = True,
    detail_sigma: float = 2.0,
) -> BackgroundLayer:
    """The ``layered`` background layer with each band region refilled by a shifted copy.

    Parameters
    ----------
    image
        ``(H, W, 3)`` uint8.
    disparity
        ``(H, W)`` finite disparity per unit of position (larger = nearer).
    max_position
        Largest ``|p|`` of the views to render.
    edge_px, margin, radius
        See :func:`conversion.inpaint.layered.background_layer`.
    detail_only
        Add only the copy's texture (its difference from a Gaussian blur of
        ``detail_sigma`` px) to the Telea fill, so a copy from a slightly wrong place
        cannot shift the background's colour (measured better on every wide-cone scene
        than the plain copy, ``bench/wide_cone_bench.py``); False: the plain copy.
    detail_sigma
        Pixels.

    Returns
    -------
    BackgroundLayer
    """
    layer = background_layer(
        image, disparity, max_position, edge_px=edge_px, margin=margin, radius=radius
    )
    if not layer.band.any():
        return layer
    d = layer.disparity
    width = d.shape[1]
    grey = (
        cv2.cvtColor(image, cv2.COLOR_RGB2GRAY).astype(np.float32)
        if image.shape[2] == 3
        else (image[:, :, 0].astype(np.float32))
    )
    colour = layer.colour.copy()
    smooth = cv2.GaussianBlur(image.astype(np.float32), (0, 0), detail_sigma)
    detail = image.astype(np.float32) - smooth.reshape(image.shape)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(layer.band.astype(np.uint8), 8)
    source_d = np.ascontiguousarray(disparity, dtype=np.float32)
    tolerance = 0.5 * edge_px / max(max_position, 1e-9)
    for label in range(1, count):
        x0, y0, w, h, _ = stats[label]
        window = labels[y0 : y0 + h, x0 : x0 + w] == label
        rows, cols = np.nonzero(window)
        rows, cols = rows + y0, cols + x0
        level = float(np.max(d[rows, cols]))
        # The background side: where the row's run of band pixels meets farther depth.
        present = window.any(axis=1)
        first = window.argmax(axis=1)[present] + x0 - 1
        last = w - window[:, ::-1].argmax(axis=1)[present] + x0
        band_rows = np.arange(y0, y0 + h)[present]
        left_d = np.where(first >= 0, source_d[band_rows, np.clip(first, 0, width - 1)], np.inf)
        right_d = np.where(last < width, source_d[band_rows, np.clip(last, 0, width - 1)], np.inf)
        direction = (
            -1 if np.mean(np.minimum(left_d, 1e9)) <= np.mean(np.minimum(right_d, 1e9)) else 1
        )
        valid = (source_d <= level + tolerance) & ~layer.band
        run = int(window.sum(axis=1).max())
        # Strip: background pixels next to the region on the background side.
        strip_rows = np.repeat(np.arange(y0, y0 + h), STRIP)
        edge = np.where(window.any(axis=1), np.where(direction < 0, window.argmax(axis=1) + x0,
                        w - 1 - window[:, ::-1].argmax(axis=1) + x0), -1)  # fmt: skip
        steps = np.tile(np.arange(1, STRIP + 1), h)
        strip_cols = np.repeat(edge, STRIP) + direction * steps
        keep = (np.repeat(edge, STRIP) >= 0) & (strip_cols >= 0) & (strip_cols < width)
        keep[keep] = valid[strip_rows[keep], strip_cols[keep]]
        if keep.sum() < 4:
            continue
        delta = _best_offset(grey, valid, strip_rows[keep], strip_cols[keep], direction,
                             _candidates(run, width - 1))  # fmt: skip
        if delta is None:
            continue
        src = cols + direction * delta
        inside = (src >= 0) & (src < width)
        ok = inside.copy()
        ok[inside] = valid[rows[inside], src[inside]]
        if detail_only:
            # Telea's smooth fill carries the low frequencies; the copy adds the texture.
            base = colour[rows[ok], cols[ok]].astype(np.float32)
            colour[rows[ok], cols[ok]] = np.clip(base + detail[rows[ok], src[ok]], 0, 255).astype(
                np.uint8
            )
        else:
            colour[rows[ok], cols[ok]] = image[rows[ok], src[ok]]
    return BackgroundLayer(colour=colour, disparity=layer.disparity, band=layer.band)


def periodic_pad(layer: BackgroundLayer, pad: int) -> tuple[NDArray[np.uint8], NDArray[np.float32]]:
    """Extend the layer ``pad`` columns on each side by repeating it with its best period.

    Returns
    -------
    tuple
        ``(H, W + 2·pad, C)`` colour and ``(H, W + 2·pad)`` disparity.
    """
    colour, disparity = layer.colour, layer.disparity
    height, width = disparity.shape
    if pad <= 0 or width < 4:
        from conversion.inpaint.layered import mirror_pad

        return mirror_pad(layer, pad)
    grey = colour.astype(np.float32).mean(axis=2)
    out_colour = np.empty((height, width + 2 * pad, colour.shape[2]), dtype=colour.dtype)
    out_depth = np.empty((height, width + 2 * pad), dtype=np.float32)
    out_colour[:, pad : pad + width] = colour
    out_depth[:, pad : pad + width] = disparity
    strip = min(STRIP, width // 2)
    everywhere = np.ones_like(disparity, dtype=np.bool_)
    rows = np.repeat(np.arange(height), strip)
    for side in (-1, 1):
        edge_cols = np.arange(strip) if side < 0 else width - 1 - np.arange(strip)
        cols = np.tile(edge_cols, height)
        # A pixel beyond the edge at distance k repeats the one at distance k - delta:
        # pick delta so the strip along the edge matches itself shifted inwards by delta.
        delta = _best_offset(grey, everywhere, rows, cols, -side,
                             _candidates(min(pad, width // 3), width - strip))  # fmt: skip
        delta = max(1, delta or min(pad, width - 1))
        for k in range(1, pad + 1):
            source = (-k) % delta if side < 0 else width - 1 - ((-k) % delta)
            source = int(np.clip(source, 0, width - 1))
            target = pad - k if side < 0 else pad + width - 1 + k
            out_colour[:, target] = colour[:, source]
            out_depth[:, target] = disparity[:, source]
    return out_colour, out_depth


def inpaint(
    request: InpaintRequest,
    *,
    edge_px: float = DEFAULT_EDGE_PX,
    margin: int = 2,
    radius: float = 3.0,
) -> NDArray[np.uint8]:
    """Fill every view from one exemplar-filled background layer rendered under the first.

    Parameters
    ----------
    request
        Source, disparity and positions.
    edge_px, margin, radius
        See :func:`conversion.inpaint.layered.background_layer`.

    Returns
    -------
    NDArray[np.uint8]
        ``(N, H, W, 3)``.
    """
    if not request.rendered.holes.any():
        return request.rendered.views.copy()
    where = np.ascontiguousarray(np.atleast_1d(request.positions), dtype=np.float64)
    max_position = float(np.max(np.abs(where))) if where.size else 0.0
    d = np.ascontiguousarray(request.disparity, dtype=np.float32)
    layer = exemplar_layer(request.image, d, max_position, edge_px=edge_px, margin=margin,
                           radius=radius)  # fmt: skip
    return render_under(request.image, d, where, layer, gap=request.gap,
                        pad_layer=periodic_pad).views  # fmt: skip
