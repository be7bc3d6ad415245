"""numba kernel for :func:`conversion.stereo.synthesis.combine_eyes` (one pass per view).

The blend is the float32 arithmetic numpy does for ``w·L + (1 − w)·R + 0.5`` (each
product rounded to float32, then the sums in that order, truncated to uint8), so the
kernel equals the array form bit for bit; ``cache=True`` keeps the compiled code.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from conversion._numba_loading import numba

__all__ = ["combine_views"]


@numba.njit(parallel=True, cache=True, nogil=True, boundscheck=False)
def combine_views(
    left: NDArray[np.uint8],
    left_holes: NDArray[np.bool_],
    right: NDArray[np.uint8],
    right_holes: NDArray[np.bool_],
    positions: NDArray[np.float64],
    blend: bool,
    views: NDArray[np.uint8],
    other: NDArray[np.bool_],
) -> None:
    """Fill ``views`` ``(N, H, W, C)`` and ``other`` ``(N, H, W)`` (see ``combine_eyes``)."""
    count, height, width, channels = left.shape
    for task in numba.prange(count * height):
        n = task // height
        y = task % height
        p = positions[n]
        left_first = p <= 0.5
        mixing = blend and 0.0 < p < 1.0
        weight_left = np.float32(1.0 - p)
        weight_right = np.float32(1.0 - (1.0 - p))
        for x in range(width):
            sees_left = not left_holes[n, y, x]
            sees_right = not right_holes[n, y, x]
            if mixing and sees_left and sees_right:
                for c in range(channels):
                    a = weight_left * np.float32(left[n, y, x, c])
                    b = weight_right * np.float32(right[n, y, x, c])
                    value = a + b + np.float32(0.5)
                    value = min(max(value, np.float32(0.0)), np.float32(255.0))
                    views[n, y, x, c] = np.uint8(value)
                other[n, y, x] = False
            elif sees_right and (not left_first or not sees_left):
                for c in range(channels):
                    views[n, y, x, c] = right[n, y, x, c]
                other[n, y, x] = not sees_left if left_first else False
            else:
                for c in range(channels):
                    views[n, y, x, c] = left[n, y, x, c]
                other[n, y, x] = (not left_first) and sees_left and not sees_right
