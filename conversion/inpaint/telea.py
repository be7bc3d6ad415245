"""The ``telea`` inpainting method: OpenCV fast marching, each view on its own.

Public API
----------
- :func:`inpaint` ``(request, *, radius=3.0) -> NDArray``

References
----------
A. Telea, "An image inpainting technique based on the fast marching method", Journal of
Graphics Tools 9(1), 2004 (``cv2.inpaint(..., cv2.INPAINT_TELEA)``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import cv2
import numpy as np
from numpy.typing import NDArray

from conversion.inpaint._opencv import inpaint_each_view

if TYPE_CHECKING:
    from conversion.inpaint import InpaintRequest

__all__ = ["inpaint"]


def inpaint(request: InpaintRequest, *, radius: float = 3.0) -> NDArray[np.uint8]:
    """Fill each view's holes by fast marching from their borders.

    Parameters
    ----------
    request
        The render to fill.
    radius
        Neighbourhood considered for each filled pixel, pixels.

    Returns
    -------
    NDArray[np.uint8]
        ``(N, H, W, 3)``.
    """
    rendered = request.rendered
    return inpaint_each_view(rendered.views, rendered.holes, cv2.INPAINT_TELEA, radius)
