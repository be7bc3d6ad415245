"""Z-buffered sub-pixel row splatting: the default renderer (numba).

Every view of the rig is a horizontal per-row warp of the source
(:mod:`conversion.geometry`): source pixel ``x`` of row ``y`` lands at
``t = x − offset − p·d[y, x]``. A row is drawn as a chain of segments:

- **Surfaces.** Neighbours ``x`` and ``x + 1`` are one surface while
  ``|p·(d[x+1] − d[x])| < gap`` (``gap`` = 1 px by default): their landing points are
  then between 0 and 2 pixels apart and in order. The segment between them covers
  every target pixel centre ``c`` in ``[t_x, t_{x+1})``, with colour and depth linearly
  interpolated at ``c`` (an inverse warp within the surface; integer images use exact
  16-bit fixed-point weights, see :mod:`conversion.render._kernels`). A magnified surface
  therefore never cracks, and a sub-pixel shift resamples instead of rounding.
- **Depth edges.** Neighbours farther apart in disparity are not joined: each side ends
  half a pixel beyond its last centre (a pixel's own footprint), so a real edge stays
  sharp, and the pixels between stay empty: **a hole is a disocclusion** (or a part of
  the view the source frame does not reach), never a crack.
- **Visibility.** A per-row z-buffer on the interpolated disparity keeps the nearest
  surface (larger ``d`` = nearer); ties keep the leftmost source pixel.

Cost is ``O(W + covered pixels)`` per row; ``(view, row)`` pairs run in parallel.

Public API
----------
- :func:`render_views_splat` ``(image, disparity, positions, *, gap, offset, out_width,
  return_depth) -> (views, holes, depth | None)``

References
----------
Row-wise polyline rasterisation of a depth image (thygate stereo-image-generation,
``apply_stereo_divergence_polylines``); crack vs. disocclusion handling after Do,
Zinger & de With, "Quality improving techniques for free-viewpoint DIBR" (see
``conversion-notes.md`` §6).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["render_views_splat"]


def render_views_splat(
    image: NDArray[np.generic],
    disparity: NDArray[np.float32],
    positions: NDArray[np.float64],
    *,
    gap: float,
    offset: float = 0.0,
    out_width: int | None = None,
    return_depth: bool = False,
) -> tuple[NDArray[np.generic], NDArray[np.bool_], NDArray[np.float32] | None]:
    """Render views with the numba splatting kernel (inputs already validated).

    Parameters
    ----------
    image
        ``(H, W, C)`` C-contiguous colours, uint8, uint16 or float32.
    disparity
        ``(H, W)`` float32 disparity per unit of position, pixels (finite).
    positions
        ``(N,)`` float64 camera positions.
    gap
        Surface-joining threshold, pixels.
    offset
        Padding columns on the left of the source, pixels.
    out_width
        View width (default ``W − 2·offset``).
    return_depth
        Also return the rendered disparity.

    Returns
    -------
    tuple
        ``views (N, H, Wo, C)`` (image dtype; 0 at holes), ``holes (N, H, Wo)`` bool,
        and ``depth (N, H, Wo)`` float32 (−inf at holes) or None.
    """
    from conversion.render._kernels import splat_rows

    height, width, channels = image.shape
    if out_width is None:
        out_width = int(width - 2 * offset)
    count = len(positions)
    views = np.empty((count, height, out_width, channels), dtype=image.dtype)
    holes = np.empty((count, height, out_width), dtype=np.bool_)
    depth = (
        np.empty((count, height, out_width), dtype=np.float32)
        if return_depth
        else np.empty((1, 1, 1), dtype=np.float32)
    )
    splat_rows(
        image,
        disparity,
        np.ascontiguousarray(positions, dtype=np.float64),
        float(offset),
        float(gap),
        bool(np.issubdtype(image.dtype, np.integer)),
        views,
        holes,
        depth,
        bool(return_depth),
    )
    return views, holes, (depth if return_depth else None)
