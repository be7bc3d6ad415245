"""The ``continuation`` inpainting method: the background continued by its own repeat.

Like ``layered`` (:mod:`conversion.inpaint.layered`) the background behind every depth
edge is built once, in the source view, as a second layer rendered under the picture.
What fills that layer differs, and only where the holes are large:

1. **Offsets per row block.** For each block of ``block`` rows that holds band pixels
   of a wide region (a run of at least ``large_px`` pixels), the horizontal offset ``δ``
   (``min_offset … W/2`` px) at which the block's *background* (pixels not nearer than
   the band's background, plus a tolerance; not the band) best matches itself shifted
   by ``δ`` is found: the least mean squared grey difference, with the rows of the
   neighbouring blocks counted too. ``δ`` is kept only when that difference is a real
   dip: below ``repeat`` times the highest difference at a smaller lag (a smooth
   background's difference only rises with the lag). That is a background that
   repeats (a tiled wall, a checkered floor, a fence, a row of windows). Otherwise the
   block keeps ``layered``'s Telea fill, which has the lower squared error on
   backgrounds that do not repeat (measured, ``bench/wide_cone_bench.py``). One offset
   per row block, not per region, because a row of a receding floor repeats at its
   own period.
2. **Copies from both sides.** A band pixel ``x`` takes the nearest real background
   pixel ``x + kδ`` (``k = +1, −1, +2, −2, …``): behind an object
   narrower than the band that is often the background seen on the object's *other*
   side, real pixels of the picture rather than a smear of its edge.
3. **Seam correction.** The copy's difference from the picture, measured on the
   background just outside the band, is spread into the band (Telea on the difference,
   a membrane fill in the sense of Pérez et al., "Poisson image editing", 2003) and
   added, so the copy joins its surroundings without a seam and a slow colour drift
   across the background is followed.
4. **Beyond the frame edge.** The layer is extended past the left and right edges by
   the same per-row-block repeat, measured on the ``EDGE_STRIP`` columns along that
   edge; a block with no repeat is mirrored at the edge. The picture itself is
   continued too (edge column, colour and disparity, where it is nearer than both the
   plain render and the layer): a foreground the frame cuts then
   goes on beyond it and, in the outer views, covers the background that the plain
   render shows through the gap the frame edge leaves (so this method also changes
   those non-hole pixels, reported to the dispatcher as
   :class:`~conversion.inpaint.ExtendedFill` ``covered``). Measured against
   ``layered``'s mirror: a mirror brings objects near the edge back into view as new
   occluders (−1.1 dB on the near-objects scene, ``bench/wide_cone_bench.py``).

Narrow holes (Middlebury's, most real photos' at small view cones) keep ``layered``'s
fill unchanged: the richer fill runs only where a band region is wide.

Public API
----------
- :func:`continuation_layer` ``(image, disparity, max_position, **options)
  -> BackgroundLayer``
- :func:`repeat_pad` ``(layer, pad, *, block=8, repeat=0.5) -> (colour, disparity)``
- :func:`render_continued` ``(image, disparity, positions, layer, *, gap, edge_px)
  -> (views, holes, covered)``
- :func:`row_block_offsets` ``(grey, valid, rows, *, block, min_offset, max_offset,
  repeat) -> NDArray`` (the offset search, exposed for tests)
- :func:`inpaint` ``(request, **options) -> ExtendedFill``

References
----------
He & Sun, "Statistics of patch offsets for image completion", ECCV 2012 (dominant
offsets); Pérez, Gangnet & Blake, "Poisson image editing", SIGGRAPH 2003 (seam-free
copies); Criminisi, Pérez & Toyama, "Region filling and object removal by
exemplar-based image inpainting", IEEE TIP 13(9), 2004 (copies from the known region).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
from numpy.typing import NDArray

from conversion.inpaint.layered import (
    DEFAULT_EDGE_PX,
    BackgroundLayer,
    background_layer,
    mirror_pad,
)
from lfd.errors import InputError

if TYPE_CHECKING:
    from conversion.inpaint import ExtendedFill, InpaintRequest
    from conversion.render import RenderedViews

__all__ = [
    "continuation_layer",
    "inpaint",
    "render_continued",
    "repeat_pad",
    "row_block_offsets",
]

#: Band regions whose widest row run is narrower than this (pixels) keep the Telea fill.
DEFAULT_LARGE_PX = 8

#: Rows that share one offset.
DEFAULT_BLOCK = 8

#: Smallest offset tried, pixels (smaller ones match any smooth background and would
#: repeat the few pixels next to the hole: the streaks this method is meant to avoid).
DEFAULT_MIN_OFFSET = 8

#: A repeat is accepted when its squared difference is below this fraction of the
#: highest one at a smaller lag (a dip in the self-difference).
DEFAULT_REPEAT = 0.5

#: Background pixels beside the band left out of its Telea fill (a coarse depth edge's
#: foreground colour), pixels.
DEFAULT_GUARD = 3

#: Columns along the frame edge whose repeat extends the layer beyond it.
EDGE_STRIP = 128


def _grey(image: NDArray[np.uint8]) -> NDArray[np.float32]:
    if image.shape[2] == 3:
        return cv2.cvtColor(image, cv2.COLOR_RGB2GRAY).astype(np.float32)
    return image[:, :, 0].astype(np.float32)


def _lag_costs(
    grey: NDArray[np.float32], valid: NDArray[np.bool_]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per row and lag ``δ``: the summed ``(g(x) − g(x+δ))²`` and the count of valid pairs.

    Correlations along each row through the FFT (``Σ a(x)·b(x+δ)``, zero-padded to
    ``2W`` so lags do not wrap), expanded from ``(a − b)² = a² + b² − 2ab``.

    Returns
    -------
    tuple
        ``(H, W)`` float64 each: squared differences and pair counts, lag ``δ`` in column
        ``δ``.
    """
    width = grey.shape[1]
    v = valid.astype(np.float64)
    g = np.where(valid, grey, 0.0).astype(np.float64)
    n = 2 * width
    spectra = [np.fft.rfft(a, n=n, axis=1) for a in (v, g, g * g)]
    f_valid, f_grey, f_squares = spectra
    # Σ s(x)v(x+δ) + Σ v(x)s(x+δ) − 2 Σ g(x)g(x+δ), summed in the frequency domain.
    cross = np.conj(f_squares) * f_valid
    cost = np.fft.irfft(cross + np.conj(cross) - 2.0 * (f_grey * np.conj(f_grey)), n=n, axis=1)
    # (the first two are one correlation and its mirror: conj(Fs)·Fv and conj(Fv)·Fs)
    pairs = np.fft.irfft(np.conj(f_valid) * f_valid, n=n, axis=1)
    return np.maximum(cost[:, :width], 0.0), np.rint(pairs[:, :width])


def row_block_offsets(
    grey: NDArray[np.float32],
    valid: NDArray[np.bool_],
    rows: NDArray[np.bool_],
    *,
    block: int = DEFAULT_BLOCK,
    min_offset: int = DEFAULT_MIN_OFFSET,
    max_offset: int | None = None,
    repeat: float = DEFAULT_REPEAT,
) -> NDArray[np.int64]:
    """The horizontal repeat of each block of rows, or 0 where the rows do not repeat.

    Parameters
    ----------
    grey
        ``(H, W)`` float32 intensities.
    valid
        ``(H, W)`` bool: pixels the repeat is measured on (the background).
    rows
        ``(H,)`` bool: rows that need an offset; blocks without one get 0.
    block
        Rows per block; the window is the block and one block above and below.
    min_offset, max_offset
        Offsets tried, pixels (``max_offset`` default ``W // 2``).
    repeat
        The best ``δ`` (least mean ``(g(x) − g(x+δ))²`` over the window's valid pairs, at
        least 32 pairs and a quarter of its valid pixels) is a repeat when its cost is
        below ``repeat`` times the highest cost at a smaller lag (from ``min_offset``):
        a real dip, as a period makes, not the slow rise of a smooth background, whose
        best lag is always the smallest.

    Returns
    -------
    NDArray[np.int64]
        ``(H,)``: each row's offset, pixels (0 = no repeat).
    """
    height, width = grey.shape
    limit = width // 2 if max_offset is None else min(int(max_offset), width - 1)
    out = np.zeros(height, dtype=np.int64)
    if limit <= min_offset or block < 1 or not rows.any():
        return out
    # Only the rows of the windows that need an offset are correlated.
    blocks = [(b, min(b + block, height)) for b in range(0, height, block)
              if rows[b : min(b + block, height)].any()]  # fmt: skip
    needed = np.zeros(height, dtype=np.bool_)
    for start, stop in blocks:
        needed[max(0, start - block) : min(height, stop + block)] = True
    cost_rows = np.zeros((height, width))
    pair_rows = np.zeros((height, width))
    cost_rows[needed], pair_rows[needed] = _lag_costs(grey[needed], valid[needed])
    zero = np.zeros((1, width))
    cost_sum = np.concatenate([zero, np.cumsum(cost_rows, axis=0)])
    pair_sum = np.concatenate([zero, np.cumsum(pair_rows, axis=0)])
    valid_sum = np.concatenate([[0], np.cumsum(valid.sum(axis=1))])
    lags = slice(int(min_offset), limit + 1)
    for start, stop in blocks:
        low, high = max(0, start - block), min(height, stop + block)
        count = int(valid_sum[high] - valid_sum[low])
        if count < 64:
            continue
        pairs = (pair_sum[high] - pair_sum[low])[lags]
        cost = (cost_sum[high] - cost_sum[low])[lags]
        usable = pairs >= max(32, count // 4)
        if not usable.any():
            continue
        mean = np.where(usable, cost / np.maximum(pairs, 1.0), np.inf)
        # The smallest of the lags that tie (the multiples of a period, up to the FFT's
        # rounding): copies then come from as near as possible.
        lowest = float(np.min(mean))
        best = int(np.argmax(mean <= lowest + 1e-6 * (1.0 + lowest)))
        if best == 0 or not math.isfinite(mean[best]):
            continue  # no dip: the smallest lag matches best (a smooth background)
        peak = float(np.max(np.where(usable[:best], mean[:best], -np.inf)))
        if mean[best] < repeat * peak:
            out[start:stop] = best + int(min_offset)
    return out


def _copy_from_repeats(
    image: NDArray[np.uint8],
    targets: tuple[NDArray[np.int64], NDArray[np.int64]],
    offsets: NDArray[np.int64],
    source: NDArray[np.bool_],
) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
    """Each target pixel's nearest ``source`` pixel ``x + kδ_y`` (``k = ±1, ±2, …``).

    Returns the copied colours ``(M, C)`` float32 and which targets found one ``(M,)``.
    """
    ys, xs = targets
    width = image.shape[1]
    colour = np.zeros((ys.size, image.shape[2]), dtype=np.float32)
    found = np.zeros(ys.size, dtype=np.bool_)
    delta = offsets[ys]
    has = delta > 0
    if not has.any():
        return colour, found
    steps = math.ceil(width / max(int(delta[has].min()), 1))
    for k in range(1, steps + 1):
        for sign in (1, -1):
            todo = has & ~found
            if not todo.any():
                return colour, found
            src = xs + sign * k * delta
            ok = todo & (src >= 0) & (src < width)
            ok[ok] = source[ys[ok], src[ok]]
            colour[ok] = image[ys[ok], src[ok]]
            found |= ok
    return colour, found


def _guarded_fill(
    image: NDArray[np.uint8],
    disparity: NDArray[np.float32],
    layer: BackgroundLayer,
    wide: NDArray[np.bool_],
    guard: int,
    radius: float,
    tolerance: float,
    known: NDArray[np.bool_] | None = None,
) -> BackgroundLayer:
    """The Telea fill of the ``wide`` band again, ``guard`` background pixels beside it masked.

    A depth map coarser than the picture (a phone's, a model's) leaves foreground colour
    on the background side of its edges; Telea would carry it into the band as a smear
    of the edge colour. Masking those pixels (within ``guard`` px of the band, coloured
    more like the foreground beside them than the background beyond) makes the fill
    start beyond them; with an accurate depth map there are none. Only wide band
    regions: narrow ones (accurate depth, small cones) keep ``layered``'s fill.
    """
    band = layer.band
    distance, labels = cv2.distanceTransformWithLabels(
        (~wide).astype(np.uint8), cv2.DIST_L2, 3, labelType=cv2.DIST_LABEL_PIXEL
    )
    nearest = np.flatnonzero(wide)[np.clip(labels.ravel() - 1, 0, None)].reshape(band.shape)
    # Nearer than the background of the nearest band pixel: the foreground over the band.
    near = disparity > layer.disparity.ravel()[nearest] + tolerance
    reach = float(np.max(np.sum(wide, axis=1)))
    ring = (distance <= guard) & ~near & ~band
    outer = (distance > guard) & (distance <= 3 * guard) & ~near & ~band
    # A ring pixel is fringe when its colour is nearer the foreground's beside it than
    # the background's beyond it (local means over a (4·guard + 1)² window).
    size = (4 * guard + 1, 4 * guard + 1)
    colour = image.astype(np.float32)

    def local_mean(where: NDArray[np.bool_]) -> NDArray[np.float32]:
        weight = cv2.blur(where.astype(np.float32), size)
        total = cv2.blur(colour * where[:, :, None], size).reshape(colour.shape)
        return total / np.maximum(weight, 1e-6)[:, :, None]

    to_front = np.sum((colour - local_mean(near & ~band)) ** 2, axis=-1)
    to_back = np.sum((colour - local_mean(outer)) ** 2, axis=-1)
    fringe = ring & (to_front < to_back)
    mask = wide | fringe | (near & (distance <= reach + radius + 1))
    if known is not None:
        mask &= ~known  # pixels already filled (copies): sources, not holes
    filled = cv2.inpaint(np.ascontiguousarray(image), mask.astype(np.uint8) * 255, float(radius),
                         cv2.INPAINT_TELEA)  # fmt: skip
    colour = np.where(wide[:, :, None], filled.reshape(image.shape), layer.colour)
    return BackgroundLayer(colour=colour.astype(np.uint8), disparity=layer.disparity, band=band)


def continuation_layer(
    image: NDArray[np.uint8],
    disparity: NDArray[np.float32],
    max_position: float,
    *,
    edge_px: float = DEFAULT_EDGE_PX,
    margin: int = 2,
    radius: float = 3.0,
    large_px: int = DEFAULT_LARGE_PX,
    block: int = DEFAULT_BLOCK,
    min_offset: int = DEFAULT_MIN_OFFSET,
    repeat: float = DEFAULT_REPEAT,
    guard: int = DEFAULT_GUARD,
) -> BackgroundLayer:
    """The ``layered`` background layer, wide band regions refilled by the background's repeat.

    Parameters
    ----------
    image
        ``(H, W, C)`` uint8.
    disparity
        ``(H, W)`` finite disparity per unit of position, pixels (larger = nearer).
    max_position
        Largest ``|p|`` of the views to render.
    edge_px, margin, radius
        See :func:`conversion.inpaint.layered.background_layer`.
    large_px
        Band regions whose widest row run is below this (pixels) keep the Telea fill.
    block, min_offset, repeat
        See :func:`row_block_offsets`.

    Returns
    -------
    BackgroundLayer
        Same band and disparity as ``layered``'s; only band colours differ.

    Raises
    ------
    InputError
        Mismatched shapes, a non-positive ``large_px``/``block``/``min_offset``, or a
        ``repeat`` outside ``(0, 1]``.
    """
    if large_px < 1 or block < 1 or min_offset < 1:
        raise InputError(
            f"large_px, block and min_offset must be positive, not {large_px}, {block}, "
            f"{min_offset}"
        )
    if not (0.0 < repeat <= 1.0):
        raise InputError(f"repeat must be in (0, 1], not {repeat!r}")
    layer = background_layer(
        image, disparity, max_position, edge_px=edge_px, margin=margin, radius=radius
    )
    band = layer.band
    if not band.any():
        return layer
    d = np.ascontiguousarray(disparity, dtype=np.float32)
    tolerance = 0.5 * edge_px / max(max_position, 1e-9)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(band.astype(np.uint8), 8)
    runs = np.zeros(count, dtype=np.int64)
    for label in range(1, count):
        x0, y0, w, h, _ = stats[label]
        runs[label] = int((labels[y0 : y0 + h, x0 : x0 + w] == label).sum(axis=1).max())
    wide = runs[labels] >= large_px
    wide &= band
    if not wide.any():
        return layer
    # "Background" for the copies: not nearer than the row's nearest band background
    # plus a tolerance (half an edge at the extreme view), and not the band itself.
    level = np.where(wide, layer.disparity, -np.inf).max(axis=1)
    source = ~band & (d <= level[:, None] + tolerance)
    offsets = row_block_offsets(
        _grey(image), source, wide.any(axis=1), block=block, min_offset=min_offset, repeat=repeat
    )
    colour = layer.colour.copy()
    filled = np.zeros(band.shape, dtype=np.bool_)
    targets = np.nonzero(wide & (offsets[:, None] > 0))
    if targets[0].size:
        copied, found = _copy_from_repeats(image, targets, offsets, source)
        ys, xs = targets[0][found], targets[1][found]
        filled[ys, xs] = True
        if found.any():
            colour[ys, xs] = _seam_corrected(image, copied[found], filled, offsets, source, radius)
    remaining = wide & ~filled
    if guard > 0 and remaining.any():
        # The rest of the wide band: Telea again, the copies now among its sources.
        known = np.where(filled[:, :, None], colour, image)
        colour = _guarded_fill(known, d, BackgroundLayer(colour, layer.disparity, band),
                               remaining, guard, radius, tolerance, filled).colour  # fmt: skip
    return BackgroundLayer(colour=colour, disparity=layer.disparity, band=band)


def _seam_corrected(
    image: NDArray[np.uint8],
    copied: NDArray[np.float32],
    filled: NDArray[np.bool_],
    offsets: NDArray[np.int64],
    source: NDArray[np.bool_],
    radius: float,
) -> NDArray[np.uint8]:
    """The copies ``(M, C)`` (at ``filled``, row-major) plus the spread seam difference.

    The copy rule applied to the background ring just outside ``filled`` gives
    (picture − copy) there; Telea spreads it over ``filled`` (one 8-bit call for all
    channels: the difference offset by 128, so corrections beyond ±127 saturate), and
    it is added. Where the ring has no copy the difference is 0: no correction.
    """
    ring = (cv2.dilate(filled.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0) & source
    ring &= offsets[:, None] > 0
    ring_targets = np.nonzero(ring)
    ring_copy, ring_found = _copy_from_repeats(image, ring_targets, offsets, source & ~ring)
    ring_y, ring_x = ring_targets[0][ring_found], ring_targets[1][ring_found]
    difference = np.full(image.shape, 128, dtype=np.uint8)
    difference[ring_y, ring_x] = np.clip(
        image[ring_y, ring_x].astype(np.float32) - ring_copy[ring_found] + 128.0, 0, 255
    ).astype(np.uint8)
    if image.shape[2] not in (1, 3):
        return np.clip(copied + 0.5, 0, 255).astype(np.uint8)
    spread = cv2.inpaint(difference, filled.astype(np.uint8) * 255, float(radius),
                         cv2.INPAINT_TELEA).reshape(image.shape)  # fmt: skip
    correction = spread[filled].astype(np.float32) - 128.0
    return np.clip(copied + correction + 0.5, 0, 255).astype(np.uint8)


def repeat_pad(
    layer: BackgroundLayer,
    pad: int,
    *,
    block: int = DEFAULT_BLOCK,
    min_offset: int = DEFAULT_MIN_OFFSET,
    repeat: float = DEFAULT_REPEAT,
) -> tuple[NDArray[np.uint8], NDArray[np.float32]]:
    """Extend the layer ``pad`` columns beyond each side by each row block's repeat.

    Column ``W − 1 + k`` repeats column ``W − δ + ((k − 1) mod δ)`` (and mirrored at the
    left), with ``δ`` the repeat of the ``EDGE_STRIP`` columns along that edge; blocks
    without a repeat keep the mirrored layer (:func:`mirror_pad`). Disparity is copied
    with the colour.

    Returns
    -------
    tuple
        ``(H, W + 2·pad, C)`` uint8 colour and ``(H, W + 2·pad)`` float32 disparity.
    """
    colour, back_depth = mirror_pad(layer, pad)
    height, width = layer.disparity.shape
    if pad <= 0 or width < 2 * min_offset:
        return colour, back_depth
    grey = _grey(layer.colour if layer.colour.ndim == 3 else layer.colour[:, :, None])
    strip = min(max(EDGE_STRIP, 2 * min_offset), width)
    everywhere = np.ones((height, strip), dtype=np.bool_)
    for side in (-1, 1):
        window = grey[:, :strip] if side < 0 else grey[:, width - strip :]
        offsets = row_block_offsets(window, everywhere, np.ones(height, dtype=np.bool_),
                                    block=block, min_offset=min_offset,
                                    max_offset=strip // 2, repeat=repeat)  # fmt: skip
        for y in np.flatnonzero(offsets):
            delta = int(offsets[y])
            k = np.arange(1, pad + 1)
            if side > 0:
                src = width - delta + (k - 1) % delta
                dst = pad + width - 1 + k
            else:
                src = delta - 1 - (k - 1) % delta
                dst = pad - k
            colour[y, dst] = layer.colour[y, src]
            back_depth[y, dst] = layer.disparity[y, src]
    return colour, back_depth


def _extended_front(
    image: NDArray[np.uint8],
    disparity: NDArray[np.float32],
    positions: NDArray[np.float64],
    pad: int,
    gap: float,
) -> tuple[NDArray[np.uint8], NDArray[np.float32], NDArray[np.bool_]]:
    """Render the picture with its edge columns continued ``pad`` columns outwards.

    Returns the views ``(N, H, W, C)``, their rendered disparity ``(N, H, W)`` (−inf at
    holes) and ``(N, H, W)`` bool: the pixel shows the continuation, not the picture.
    """
    from conversion.render import render_views

    height, width, channels = image.shape
    flagged = np.concatenate([image, np.zeros((height, width, 1), np.uint8)], axis=2)
    flagged = cv2.copyMakeBorder(flagged, 0, 0, pad, pad, cv2.BORDER_REPLICATE)
    flagged[:, :pad, channels] = 255
    flagged[:, pad + width :, channels] = 255
    depth = cv2.copyMakeBorder(disparity, 0, 0, pad, pad, cv2.BORDER_REPLICATE)
    front = render_views(flagged, depth, positions, gap=gap, offset=pad, out_width=width,
                         return_depth=True)  # fmt: skip
    assert front.depth is not None
    continued = (front.views[..., channels] >= 128) & ~front.holes
    return np.ascontiguousarray(front.views[..., :channels]), front.depth, continued


def render_continued(
    image: NDArray[np.uint8],
    disparity: NDArray[np.float32],
    positions: NDArray[np.float64],
    layer: BackgroundLayer,
    *,
    gap: float = 1.0,
    edge_px: float = DEFAULT_EDGE_PX,
    pad_options: dict[str, int | float] | None = None,
    first: RenderedViews | None = None,
) -> tuple[NDArray[np.uint8], NDArray[np.bool_], NDArray[np.bool_]]:
    """Render the picture over ``layer``, both continued beyond the frame's left and right.

    The picture's edge columns continue outwards (colour and disparity replicated): a
    foreground object the frame cuts goes on beyond it, and in the outer views it covers
    what the first layer showed there (the background it hides, seen through the gap
    the frame edge left). The layer continues by :func:`repeat_pad`. Holes take the
    layer, or the continued picture where that is nearer; pixels neither reaches (rare)
    are inpainted along the row (Telea).

    ``first`` is the plain splat render of ``image`` at ``positions`` with its depth, if
    already made (rendered again otherwise).

    Returns
    -------
    tuple
        ``views (N, H, W, C)`` uint8; ``holes (N, H, W)``: the plain render's holes;
        ``covered (N, H, W)``: pixels outside the holes that the continued foreground
        now covers.
    """
    from conversion.render import render_views

    where = np.ascontiguousarray(np.atleast_1d(positions), dtype=np.float64)
    d = np.ascontiguousarray(disparity, dtype=np.float32)
    width = d.shape[1]
    max_position = float(np.max(np.abs(where))) if where.size else 0.0
    reach = max(float(np.max(np.abs(layer.disparity))), float(np.max(np.abs(d))))
    pad = int(min(math.ceil(max_position * reach) + 2, 4 * width))
    if first is None or first.depth is None:
        first = render_views(image, d, where, gap=gap, return_depth=True)
    assert first.depth is not None
    views = first.views.copy()
    if pad <= 0:
        return views, first.holes, np.zeros_like(first.holes)
    colour, back_depth = repeat_pad(layer, pad, **(pad_options or {}))
    back = render_views(colour, back_depth, where, gap=gap, offset=pad, out_width=width,
                        return_depth=True)  # fmt: skip
    assert back.depth is not None
    front, front_depth, continued = _extended_front(image, d, where, pad, gap)
    tolerance = 0.5 * edge_px / max(max_position, 1e-9)
    nearer = continued & (front_depth > np.maximum(first.depth, back.depth) + tolerance)
    covered = nearer & ~first.holes
    use_back = first.holes & ~back.holes & ~nearer
    use_front = first.holes & nearer
    views[use_back] = back.views[use_back]
    views[use_front | covered] = front[use_front | covered]
    left = first.holes & ~use_back & ~use_front
    for index in np.flatnonzero(left.reshape(left.shape[0], -1).any(axis=1)):
        mask = left[index].astype(np.uint8) * 255
        views[index] = cv2.inpaint(views[index], mask, 3.0, cv2.INPAINT_TELEA)
    return views, first.holes, covered


def inpaint(request: InpaintRequest, **options: Any) -> ExtendedFill:
    """Fill every view from one continued background layer, the frame continued too.

    Parameters
    ----------
    request
        Source, disparity and positions.
    **options
        ``edge_px``, ``margin``, ``radius``, ``large_px``, ``block``, ``min_offset``,
        ``repeat``, ``guard``: see :func:`continuation_layer`.

    Returns
    -------
    ExtendedFill
        ``views (N, H, W, C)`` and the pixels outside the holes that a foreground cut
        by the frame edge, continued, now covers (:func:`render_continued`).

    Raises
    ------
    InputError
        Bad option values (see :func:`continuation_layer`).
    """
    from conversion.inpaint import ExtendedFill

    where = np.ascontiguousarray(np.atleast_1d(request.positions), dtype=np.float64)
    max_position = float(np.max(np.abs(where))) if where.size else 0.0
    d = np.ascontiguousarray(request.disparity, dtype=np.float32)
    layer = continuation_layer(request.image, d, max_position, **options)
    pad_options = {k: options[k] for k in ("block", "min_offset", "repeat") if k in options}
    # The request's render is reused when it is the splat render with depth.
    first = request.rendered if request.render_method == "splat" else None
    views, _, covered = render_continued(
        request.image,
        d,
        where,
        layer,
        gap=request.gap,
        edge_px=float(options.get("edge_px", DEFAULT_EDGE_PX)),
        pad_options=pad_options,
        first=first,
    )
    return ExtendedFill(views=views, covered=covered)
