"""numba kernel: Cholesky solve of a symmetric positive definite matrix by its envelope.

Used by :mod:`conversion.video.smooth_alignment` for its normal equations: a grid of
bilinear hats (banded: each unknown couples only to unknowns at most ``2·grid_x`` away)
bordered by a few dense unknowns (the depth curve), ordered last so that the Cholesky
factor fills in nothing outside each row's envelope (Golub & Van Loan, *Matrix
Computations*, 4th ed., §4.3, band and profile Cholesky). It calls no BLAS or LAPACK: a
LAPACK solve starts OpenBLAS's threads, whose busy-waiting after every call took the video
converter's numba and OpenCV threads about 90 ms of CPU a frame on 2 cores (measured).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from conversion._numba_loading import numba

__all__ = ["solve_envelope"]


@numba.njit(cache=True, nogil=True, boundscheck=False)
def solve_envelope(
    matrix: NDArray[np.float64], right: NDArray[np.float64], first: NDArray[np.int64]
) -> NDArray[np.float64]:
    """Solve ``matrix @ x = right``; ``first[i]``: the first column of row ``i``'s envelope.

    Parameters
    ----------
    matrix
        ``(n, n)`` float64, symmetric positive definite, zero left of ``first[i]`` in row
        ``i`` (only the lower triangle is read).
    right
        ``(n,)`` float64.
    first
        ``(n,)`` int64, non-decreasing along the rows that are not bordered, ``≤ i``.

    Returns
    -------
    NDArray[np.float64]
        ``(n,)``; all NaN when a pivot is not positive (not positive definite).
    """
    size = matrix.shape[0]
    factor = np.zeros((size, size))
    for i in range(size):
        for j in range(first[i], i + 1):
            total = matrix[i, j]
            for k in range(max(first[i], first[j]), j):
                total -= factor[i, k] * factor[j, k]
            if i == j:
                if not total > 0.0:
                    return np.full(size, np.nan)
                factor[i, i] = np.sqrt(total)
            else:
                factor[i, j] = total / factor[j, j]
    middle = np.empty(size)
    for i in range(size):
        total = right[i]
        for k in range(first[i], i):
            total -= factor[i, k] * middle[k]
        middle[i] = total / factor[i, i]
    out = np.empty(size)
    for i in range(size - 1, -1, -1):
        total = middle[i]
        for k in range(i + 1, size):
            if first[k] <= i:
                total -= factor[k, i] * out[k]
        out[i] = total / factor[i, i]
    return out
