"""The ``layered`` inpainting method: one background layer for every view.

The holes of every view open at the same places: beside depth edges, where the
foreground moves away from the background it hid. What each view should show there is
the background *behind the foreground near the edge*, the same content in every view.
So it is inpainted once, in the source view, as a second layer:

1. **Band.** At each horizontal depth edge that opens a gap of at least ``edge_px``
   pixels in the extreme view (``max|p|·|Δd| ≥ edge_px``), the foreground pixels next to the edge, as many as the
   widest gap (``⌈max|p|·|Δd|⌉ + margin``), form a band that the background continues
   under; the band's depth is the background's (the disparity beside the edge).
2. **Fill.** The band's colour is inpainted from the background only: foreground pixels
   near the band are masked too, so OpenCV's fill (``inner``: Telea or Navier–Stokes)
   propagates background colour into the band; the band is closer to the background
   than that masked foreground, so fast marching reaches it from the background first.
3. **Render.** The second layer (the picture with its band replaced, the band at
   background depth, padded at the left and right so that the parts of a view outside
   the source frame have content too) is rendered with the same splatting renderer and
   shows through wherever the first layer has a hole. Leftovers (rare) take the
   background-side row neighbour.

Every view thus shows the same filled background, moving with the background's depth:
the fill is consistent across views by construction (lower warp error than per-view
inpainting), and the inpainting runs once instead of N times.

Public API
----------
- :class:`BackgroundLayer`, :func:`background_layer` ``(image, disparity, max_position,
  *, gap, inner="telea", margin=2, radius=3.0) -> BackgroundLayer``
- :func:`render_layered` ``(image, disparity, positions, *, gap, inner, margin, radius)
  -> RenderedViews`` (both layers in one numba pass)
- :func:`inpaint` ``(request, *, inner="telea", margin=2, radius=3.0) -> NDArray``

References
----------
Layered depth images (Shade et al., SIGGRAPH 1998); background sprites for consistent
DIBR (Muddala, Olsson & Sjöström, EURASIP JIVP 2016:9); "inpaint an LDI background layer
once" (``conversion-notes.md`` §6, items 5–6).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np
from numpy.typing import NDArray

from conversion._numba_loading import numba
from lfd.errors import InputError

if TYPE_CHECKING:
    from conversion.inpaint import InpaintRequest
    from conversion.render import RenderedViews

__all__ = ["INNER_METHODS", "BackgroundLayer", "background_layer", "inpaint", "render_layered"]

#: Inpainters for the background band (OpenCV flags).
INNER_METHODS: dict[str, int] = {"telea": cv2.INPAINT_TELEA, "ns": cv2.INPAINT_NS}

#: Widest band, pixels (bounds the work for extreme depth steps).
MAX_BAND = 256

#: Gaps narrower than this (pixels, at the extreme view) get no band (see ``edge_px``).
DEFAULT_EDGE_PX = 2.0


# Serial: 0.3 ms a Portrait tile on one core; numba's threads cost more than that to
# wake whenever the other core is busy (7.6 ms wall with 2 threads at load 16, measured).
@numba.njit(cache=True, nogil=True)
def _band_kernel(
    disparity: NDArray[np.float32],
    max_position: float,
    edge_px: float,
    margin: int,
    band: NDArray[np.bool_],
    background: NDArray[np.float32],
    extent: NDArray[np.int32],
) -> None:
    """Mark the background band behind every edge that opens ``≥ edge_px`` in some view."""
    height, width = disparity.shape
    threshold = edge_px / max_position
    for y in range(height):
        row = disparity[y]
        for x in range(width - 1):
            jump = np.float64(row[x + 1]) - np.float64(row[x])
            if abs(jump) < threshold:
                continue
            if jump > 0:
                start, step, level = x + 1, 1, row[x]
            else:
                start, step, level = x, -1, row[x + 1]
            reach = min(math.ceil(max_position * abs(jump)) + margin, MAX_BAND)
            for k in range(reach):
                q = start + step * k
                if q < 0 or q >= width:
                    break
                if row[q] - level < 0.5 * threshold:
                    break  # the foreground ended: background again
                band[y, q] = True
                if level < background[y, q]:
                    background[y, q] = level
                if reach > extent[y, q]:
                    extent[y, q] = reach


@dataclass(frozen=True, slots=True)
class BackgroundLayer:
    """The second layer: the background continued under the foreground's edges.

    Attributes
    ----------
    colour
        ``(H, W, 3)`` uint8: the picture, with the band inpainted from the background.
    disparity
        ``(H, W)`` float32: the picture's disparity, the band at background disparity.
    band
        ``(H, W)`` bool: the pixels that belong to the background here.
    """

    colour: NDArray[np.uint8]
    disparity: NDArray[np.float32]
    band: NDArray[np.bool_]


def background_layer(
    image: NDArray[np.uint8],
    disparity: NDArray[np.float32],
    max_position: float,
    *,
    edge_px: float = DEFAULT_EDGE_PX,
    inner: str = "telea",
    margin: int = 2,
    radius: float = 3.0,
) -> BackgroundLayer:
    """Build the background layer of a picture for views up to ``max_position``.

    Parameters
    ----------
    image
        ``(H, W, 3)`` uint8.
    disparity
        ``(H, W)`` finite disparity per unit of position (larger = nearer).
    max_position
        Largest ``|p|`` of the views to render.
    edge_px
        Edges that open a gap of at least this many pixels in the extreme view get a
        band; smaller gaps (quantised or noisy depth on slanted surfaces) are left to
        the row fill, which copies the background-side neighbour.
    inner
        ``"telea"`` or ``"ns"``: the inpainter for the band.
    margin
        Extra band pixels beyond the widest gap (mixed edge pixels, rounding).
    radius
        Inpainting radius, pixels.

    Returns
    -------
    BackgroundLayer

    Raises
    ------
    InputError
        Unknown inner method, mismatched shapes.
    """
    flag = INNER_METHODS.get(inner)
    if flag is None:
        raise InputError(
            f"unknown inner inpaint method {inner!r} (valid: {', '.join(INNER_METHODS)})"
        )
    d = np.ascontiguousarray(disparity, dtype=np.float32)
    if d.shape != image.shape[:2]:
        raise InputError(f"disparity {d.shape} and image {image.shape[:2]} differ in size")
    band = np.zeros(d.shape, dtype=np.bool_)
    background = np.full(d.shape, np.inf, dtype=np.float32)
    extent = np.zeros(d.shape, dtype=np.int32)
    if max_position > 0:
        _band_kernel(d, float(max_position), float(edge_px), int(margin), band, background, extent)
    if not band.any():
        return BackgroundLayer(colour=image.copy(), disparity=d.copy(), band=band)
    layer_disparity = np.where(band, background, d).astype(np.float32)
    mask = _context_mask(band, background, extent, d, edge_px / max_position, radius)
    colour = image.copy()
    colour[band] = _inpaint_cropped(image, mask, radius, flag)[band]
    return BackgroundLayer(colour=colour, disparity=layer_disparity, band=band)


#: OpenCV's 3×3 chamfer step for DIST_L2 (its smallest weight per pixel of Chebyshev
#: distance; the 5×5 mask's are larger): a chamfer distance of ``k`` px lies within
#: ``k / 0.955`` px of its source in x and in y (OpenCV ``distransform.cpp``).
_CHAMFER_STEP = 0.955


def _box(mask: NDArray[np.bool_], margin: int) -> tuple[slice, slice] | None:
    """The bounding box of ``mask``, ``margin`` pixels bigger on each side (in the image)."""
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return None
    columns = np.flatnonzero(mask.any(axis=0))
    height, width = mask.shape
    return (
        slice(max(int(rows[0]) - margin, 0), min(int(rows[-1]) + margin + 1, height)),
        slice(max(int(columns[0]) - margin, 0), min(int(columns[-1]) + margin + 1, width)),
    )


def _context_mask(
    band: NDArray[np.bool_],
    background: NDArray[np.float32],
    extent: NDArray[np.int32],
    disparity: NDArray[np.float32],
    threshold: float,
    radius: float,
    *,
    crop: bool = True,
) -> NDArray[np.bool_]:
    """The band and its foreground context: what the inpainting must fill.

    Foreground context: pixels nearer than the background of the nearest band pixel, within
    that band's width of it. Masked too, so the fill comes from the background.

    With ``crop`` the distance transform runs on the band's bounding box grown by the
    widest reach (in chamfer steps, :data:`_CHAMFER_STEP`, plus 2 px): no pixel outside it
    is within reach of a band pixel, and within it every distance up to the reach comes
    by the same paths as over the whole image, so the mask is the same (tested).
    """
    floor_reach = math.ceil(radius) + 1
    window: tuple[slice, slice] | None = (slice(None), slice(None))
    if crop:
        widest = max(int(extent.max()), floor_reach)
        window = _box(band, math.ceil((widest + 1) / _CHAMFER_STEP) + 2)
    assert window is not None  # the caller has band pixels
    band_part = band[window]
    distance, labels = cv2.distanceTransformWithLabels(
        (~band_part).astype(np.uint8), cv2.DIST_L2, 3, labelType=cv2.DIST_LABEL_PIXEL
    )
    nearest = np.flatnonzero(band_part)[np.clip(labels.ravel() - 1, 0, None)]
    nearest = nearest.reshape(band_part.shape)
    reach = np.maximum(extent[window].ravel()[nearest], floor_reach)
    level = background[window].ravel()[nearest]
    foreground = ~band_part & (distance <= reach) & (disparity[window] - level >= 0.5 * threshold)
    mask = band.copy()
    mask[window] |= foreground
    return mask


def _inpaint_cropped(
    image: NDArray[np.uint8], mask: NDArray[np.bool_], radius: float, flag: int
) -> NDArray[np.uint8]:
    """``cv2.inpaint`` of ``image`` where ``mask``, run on the mask's bounding box only.

    The box is grown by the inpainting radius plus 3 px: the fast marching and each
    filled pixel's weighted neighbourhood (``radius`` around it, and the distance
    gradient one pixel further) stay inside it, so the filled pixels are the whole
    image's (tested); the rest of the result is the image.
    """
    window = _box(mask, math.ceil(radius) + 3)
    out = image.copy()
    if window is None:
        return out
    out[window] = cv2.inpaint(
        np.ascontiguousarray(image[window]),
        mask[window].astype(np.uint8) * 255,
        float(radius),
        flag,
    )
    return out


def render_layered(
    image: NDArray[np.uint8],
    disparity: NDArray[np.float32],
    positions: NDArray[np.float64],
    *,
    gap: float = 1.0,
    edge_px: float = DEFAULT_EDGE_PX,
    inner: str = "telea",
    margin: int = 2,
    radius: float = 3.0,
) -> RenderedViews:
    """Render views with the background layer under the picture, in one pass.

    Parameters
    ----------
    image
        ``(H, W, 3)`` uint8 picture.
    disparity
        ``(H, W)`` finite disparity per unit of position.
    positions
        ``(N,)`` camera positions.
    gap
        The renderer's joining threshold, pixels.
    edge_px, inner, margin, radius
        See :func:`background_layer`.

    Returns
    -------
    RenderedViews
        ``views`` filled; ``holes`` are the first layer's (what was filled), and equal
        :func:`conversion.render.render_views`'s; outside them the views equal it too.
    """
    from conversion.render import RenderedViews, render_views

    where = np.ascontiguousarray(np.atleast_1d(positions), dtype=np.float64)
    max_position = float(np.max(np.abs(where))) if where.size else 0.0
    d = np.ascontiguousarray(disparity, dtype=np.float32)
    if max_position == 0.0:
        first = render_views(image, d, where, gap=gap)
        return RenderedViews(first.views, first.holes, None, first.positions)
    layer = background_layer(
        image, d, max_position, edge_px=edge_px, inner=inner, margin=margin, radius=radius
    )
    return render_under(image, d, where, layer, gap=gap)


def mirror_pad(layer: BackgroundLayer, pad: int) -> tuple[NDArray[np.uint8], NDArray[np.float32]]:
    """Extend the layer ``pad`` columns beyond each side: mirrored colour, replicated depth."""
    width = layer.colour.shape[1]
    border = cv2.BORDER_REFLECT_101 if width > 1 else cv2.BORDER_REPLICATE
    colour = cv2.copyMakeBorder(layer.colour, 0, 0, pad, pad, border)
    back_depth = cv2.copyMakeBorder(layer.disparity, 0, 0, pad, pad, cv2.BORDER_REPLICATE)
    return colour, back_depth


def render_under(
    image: NDArray[np.uint8],
    disparity: NDArray[np.float32],
    positions: NDArray[np.float64],
    layer: BackgroundLayer,
    *,
    gap: float = 1.0,
    pad_layer: Callable[[BackgroundLayer, int], tuple[NDArray, NDArray]] = mirror_pad,
) -> RenderedViews:
    """Render views of ``image`` with ``layer`` under it (both in one numba pass).

    ``pad_layer(layer, pad)`` extends the layer beyond the frame's left and right edges
    (content the extreme views see beyond the source frame); :func:`mirror_pad` by default.
    """
    from conversion.render import RenderedViews
    from conversion.render._kernels import splat_two_layers

    where = np.ascontiguousarray(np.atleast_1d(positions), dtype=np.float64)
    d = np.ascontiguousarray(disparity, dtype=np.float32)
    max_position = float(np.max(np.abs(where))) if where.size else 0.0
    height, width = d.shape
    pad = int(min(math.ceil(max_position * float(np.max(np.abs(layer.disparity)))) + 2, 4 * width))
    colour, back_depth = pad_layer(layer, pad)
    if colour.ndim == 2:
        colour = colour[:, :, None]
    views = np.empty((where.size, height, width, image.shape[2]), dtype=np.uint8)
    holes = np.empty((where.size, height, width), dtype=np.bool_)
    splat_two_layers(
        np.ascontiguousarray(image),
        d,
        np.ascontiguousarray(colour),
        np.ascontiguousarray(back_depth, dtype=np.float32),
        float(pad),
        where,
        float(gap),
        True,
        views,
        holes,
    )
    return RenderedViews(views=views, holes=holes, depth=None, positions=where)


def inpaint(
    request: InpaintRequest,
    *,
    edge_px: float = DEFAULT_EDGE_PX,
    inner: str = "telea",
    margin: int = 2,
    radius: float = 3.0,
) -> NDArray[np.uint8]:
    """Fill every view from one background layer rendered under the first.

    Parameters
    ----------
    request
        Source, disparity and positions (the first-layer render is redone in the same
        pass as the background layer; outside its holes the result is identical).
    edge_px, inner, margin, radius
        See :func:`background_layer`.

    Returns
    -------
    NDArray[np.uint8]
        ``(N, H, W, 3)``.
    """
    if not request.rendered.holes.any():
        return request.rendered.views.copy()
    return render_layered(
        request.image,
        request.disparity,
        request.positions,
        gap=request.gap,
        edge_px=edge_px,
        inner=inner,
        margin=margin,
        radius=radius,
    ).views
