"""Render the views of an off-axis camera rig from an image and its disparity.

Because the rig's cameras share one line and one orientation, every view is a
horizontal per-row warp of the source: pixel ``x`` lands at ``x − p·d`` (see
:mod:`conversion.geometry`). The renderers differ in how they rasterise a row.

Methods (:data:`RENDER_METHODS`, one module each):

- ``"splat"`` (default): :func:`conversion.render.splat.render_views_splat`, numba,
  z-buffered sub-pixel segments: no cracks, sharp depth edges, holes = disocclusions.
- ``"reference"``: :func:`conversion.render.reference.render_views_reference`, the same
  rule in plain numpy (the oracle; ~100× slower).
- ``"nearest"``: :func:`conversion.render.nearest.render_views_nearest`, the naive
  nearest-pixel forward warp (the benchmark's baseline; cracks become holes).

:mod:`conversion.render.projection` renders one view by projecting the 3D point cloud
(eq. 1–6) instead, as an independent check.

Public API
----------
- :func:`render_views` ``(image, disparity, positions, *, method="splat", gap=1.0,
  offset=0, out_width=None, return_depth=False) -> RenderedViews``
- :class:`RenderedViews`, :data:`RENDER_METHODS`, :data:`DEFAULT_GAP`,
  :data:`MAX_RENDER_BYTES`
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from conversion.render.nearest import render_views_nearest
from conversion.render.reference import render_views_reference
from conversion.render.splat import render_views_splat
from lfd.errors import InputError

__all__ = ["DEFAULT_GAP", "MAX_RENDER_BYTES", "RENDER_METHODS", "RenderedViews", "render_views"]

#: Neighbours whose landing points differ from one pixel apart by less than this
#: (pixels) are one surface.
DEFAULT_GAP: float = 1.0

#: Largest output (views + holes + depth) one call may allocate, bytes (4 GiB).
MAX_RENDER_BYTES: int = 4 * 1024**3

RenderFunction = Callable[..., tuple[Any, Any, Any]]

#: Method name -> renderer ``(image, disparity, positions, *, gap, offset, out_width,
#: return_depth) -> (views, holes, depth)``.
RENDER_METHODS: dict[str, RenderFunction] = {
    "splat": render_views_splat,
    "reference": lambda image, disparity, positions, *, gap, offset, out_width, return_depth: (
        render_views_reference(
            image, disparity, positions, gap=gap, offset=offset, out_width=out_width
        )
    ),
    "nearest": render_views_nearest,
}


@dataclass(frozen=True, slots=True)
class RenderedViews:
    """Rendered views and where they have no data.

    Attributes
    ----------
    views
        ``(N, H, W, C)`` in the source's dtype; 0 at holes.
    holes
        ``(N, H, W)`` bool: no source surface reaches the pixel (a disocclusion, or
        outside the source frame). Cracks are never holes (``splat``).
    depth
        ``(N, H, W)`` float32 disparity of the visible surface (−inf at holes), or None.
    positions
        ``(N,)`` the camera positions, in the order rendered.
    """

    views: NDArray[Any]
    holes: NDArray[np.bool_]
    depth: NDArray[np.float32] | None
    positions: NDArray[np.float64]


def _check_inputs(
    image: ArrayLike, disparity: ArrayLike, positions: ArrayLike | Sequence[float]
) -> tuple[NDArray[Any], NDArray[np.float32], NDArray[np.float64], bool]:
    array = np.asarray(image)
    grey = array.ndim == 2
    if grey:
        array = array[:, :, None]
    if array.ndim != 3 or array.shape[0] < 1 or array.shape[1] < 1:
        raise InputError(f"image must be (H, W) or (H, W, C), not shape {np.shape(image)}")
    if array.dtype not in (np.uint8, np.uint16, np.float32):
        if np.issubdtype(array.dtype, np.floating):
            array = array.astype(np.float32)
        else:
            raise InputError(f"image samples must be uint8, uint16 or float, not {array.dtype}")
    depth = np.asarray(disparity)
    if depth.shape != array.shape[:2]:
        raise InputError(
            f"disparity is {depth.shape[1] if depth.ndim == 2 else '?'}x"
            f"{depth.shape[0] if depth.ndim else '?'} but the image is "
            f"{array.shape[1]}x{array.shape[0]}: resize it first"
        )
    depth = np.ascontiguousarray(depth, dtype=np.float32)
    bad = int(np.count_nonzero(~np.isfinite(depth)))
    if bad:
        raise InputError(
            f"disparity has {bad} unknown (NaN/inf) values: fill them first "
            "(conversion.depth.fill_unknown_depth)"
        )
    where = np.atleast_1d(np.asarray(positions, dtype=np.float64))
    if where.ndim != 1 or where.size == 0 or not np.all(np.isfinite(where)):
        raise InputError("positions must be a non-empty list of finite numbers")
    return np.ascontiguousarray(array), depth, where, grey


def render_views(
    image: ArrayLike,
    disparity: ArrayLike,
    positions: ArrayLike | Sequence[float],
    *,
    method: str = "splat",
    gap: float = DEFAULT_GAP,
    offset: int = 0,
    out_width: int | None = None,
    return_depth: bool = False,
) -> RenderedViews:
    """Render the views seen from cameras at ``positions`` on the baseline.

    Parameters
    ----------
    image
        ``(H, W, C)`` or ``(H, W)`` source, uint8, uint16 or float.
    disparity
        ``(H, W)`` disparity per unit of position, pixels; larger = nearer. A pixel at
        column ``x`` lands at ``x − offset − p·d`` in the view at position ``p``.
    positions
        ``(N,)`` camera positions (scene units, or view steps), in output order.
    method
        A key of :data:`RENDER_METHODS`.
    gap
        Neighbours with ``|p·Δd| < gap`` pixels are joined into one surface (> 0, ≤ 1
        keeps segments in order).
    offset
        Columns of padding on each side of the source (the views start at source
        column ``offset``).
    out_width
        View width, pixels (default ``W − 2·offset``).
    return_depth
        Also return the rendered disparity (``splat`` and ``reference`` only).

    Returns
    -------
    RenderedViews
        ``views (N, H, Wo[, C])`` (grey in, grey out), ``holes``, ``depth``, ``positions``.

    Raises
    ------
    InputError
        Unknown method (the message lists the valid names), mismatched shapes, unknown
        (non-finite) disparity, bad positions or gap, or an output larger than
        :data:`MAX_RENDER_BYTES`.
    """
    function = RENDER_METHODS.get(method)
    if function is None:
        raise InputError(f"unknown render method {method!r} (valid: {', '.join(RENDER_METHODS)})")
    if not (math.isfinite(gap) and 0 < gap <= 1):
        raise InputError(f"gap must be in (0, 1] pixels, not {gap!r}")
    array, depth, where, grey = _check_inputs(image, disparity, positions)
    height, width, channels = array.shape
    if offset < 0 or 2 * offset >= width:
        raise InputError(f"offset {offset} leaves no columns of a {width}-px-wide source")
    width_out = int(width - 2 * offset) if out_width is None else int(out_width)
    if width_out < 1:
        raise InputError(f"view width must be positive, not {width_out}")
    per_pixel = channels * array.itemsize + 1 + (4 if return_depth else 0)
    needed = where.size * height * width_out * per_pixel
    if needed > MAX_RENDER_BYTES:
        raise InputError(
            f"{where.size} views of {width_out}x{height} px need {needed / 1024**3:.1f} GiB, "
            f"over the {MAX_RENDER_BYTES / 1024**3:.0f} GiB limit: render fewer or smaller views"
        )
    views, holes, rendered_depth = function(
        array, depth, where, gap=gap, offset=offset, out_width=width_out, return_depth=return_depth
    )
    if grey:
        views = views[..., 0]
    return RenderedViews(
        views=views,
        holes=holes,
        depth=rendered_depth if return_depth else None,
        positions=where,
    )
