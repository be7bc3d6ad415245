"""The naive baseline renderer: nearest-pixel forward warp with a z-buffer.

Each source pixel goes to the target pixel nearest to ``x − offset − p·d`` and the
nearest surface wins; nothing is interpolated and nothing closes cracks, so a magnified
surface leaves 1-pixel holes that an inpainter must fill. This is the "naive baseline"
of the converter benchmark (with OpenCV Telea), not a method to use.

Public API
----------
- :func:`render_views_nearest` ``(image, disparity, positions, *, offset, out_width)
  -> (views, holes, None)``
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["render_views_nearest"]


def render_views_nearest(
    image: NDArray[np.generic],
    disparity: NDArray[np.float32],
    positions: NDArray[np.float64],
    *,
    gap: float = 1.0,
    offset: float = 0.0,
    out_width: int | None = None,
    return_depth: bool = False,
) -> tuple[NDArray[np.generic], NDArray[np.bool_], None]:
    """Forward-warp each pixel to the nearest target pixel (inputs already validated).

    Parameters
    ----------
    image, disparity, positions, offset, out_width
        As :func:`conversion.render.splat.render_views_splat`.
    gap, return_depth
        Accepted for a uniform signature; ignored (no segments, no depth output).

    Returns
    -------
    tuple
        ``views (N, H, Wo, C)``, ``holes (N, H, Wo)`` (cracks included) and None.
    """
    from conversion.render._kernels import nearest_rows

    height, width, channels = image.shape
    if out_width is None:
        out_width = int(width - 2 * offset)
    views = np.empty((len(positions), height, out_width, channels), dtype=image.dtype)
    holes = np.empty((len(positions), height, out_width), dtype=np.bool_)
    nearest_rows(
        image,
        disparity,
        np.ascontiguousarray(positions, dtype=np.float64),
        float(offset),
        views,
        holes,
    )
    return views, holes, None
