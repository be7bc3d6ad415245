"""numba kernel of :func:`conversion.depth.cleanup.grow_foreground` (one growth step).

The arithmetic is numpy's float32 arithmetic of the plain version
(:func:`conversion.depth.cleanup.grow_foreground_numpy`), in the same order: the
difference and the squares in float32, the Euclidean norm as
``sqrt((a² + b²) + c²)`` (``np.linalg.norm`` over an axis of three), the thresholds
as float32, so the two agree bit for bit (tested on random inputs).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from conversion._numba_loading import numba

__all__ = ["grow_step"]


@numba.njit(inline="always", boundscheck=False, nogil=True)
def _distance(colours: NDArray[np.float32], y: int, a: int, b: int) -> np.float32:
    """``‖colours[y, a] − colours[y, b]‖`` in float32, summed as numpy sums three terms."""
    total = np.float32(0.0)
    for k in range(colours.shape[2]):
        step = colours[y, a, k] - colours[y, b, k]
        total = total + step * step
    return np.sqrt(total)


# Serial, like the layered band's kernel: a step is ~1 ms a Portrait tile, less than
# waking numba's threads costs while the other core is busy.
@numba.njit(cache=True, nogil=True, boundscheck=False)
def grow_step(
    values: NDArray[np.float32],
    colours: NDArray[np.float32],
    threshold: np.float32,
    mixing: np.float32,
    grown: NDArray[np.float32],
) -> bool:
    """One step: mixed pixels beside a horizontal depth edge take the foreground's depth.

    Shapes: ``values (H, W)``, ``colours (H, W, C)``, ``grown (H, W)`` (written; equal
    to ``values`` where nothing grew). Returns whether any pixel changed.
    """
    height, width = values.shape
    changed = np.zeros(height, dtype=np.bool_)
    for y in range(height):
        grown[y, 0] = values[y, 0]
        grown[y, width - 1] = values[y, width - 1]
        for x in range(1, width - 1):
            centre = values[y, x]
            best = centre
            for step in (1, -1):
                foreground = values[y, x + step]
                if not (foreground - centre >= threshold):
                    continue
                contrast = _distance(colours, y, x + step, x - step)
                moved = _distance(colours, y, x, x - step)
                if moved >= mixing * contrast and contrast > np.float32(0.0):
                    best = max(best, foreground)
            grown[y, x] = best
            if best != centre:
                changed[y] = True
    return bool(changed.any())
