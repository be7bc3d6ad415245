"""Per-view OpenCV inpainting shared by :mod:`~conversion.inpaint.telea` and
:mod:`~conversion.inpaint.ns`."""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from lfd.errors import InputError

__all__ = ["inpaint_each_view"]


def inpaint_each_view(
    views: NDArray[np.uint8], holes: NDArray[np.bool_], flag: int, radius: float
) -> NDArray[np.uint8]:
    """``cv2.inpaint`` every view with its own hole mask.

    Parameters
    ----------
    views
        ``(N, H, W, 3)`` uint8.
    holes
        ``(N, H, W)`` bool.
    flag
        ``cv2.INPAINT_TELEA`` or ``cv2.INPAINT_NS``.
    radius
        Neighbourhood radius, pixels (> 0).

    Returns
    -------
    NDArray[np.uint8]
        ``(N, H, W, 3)``; a view whose pixels are all holes is returned as it is.
    """
    if views.dtype != np.uint8:
        raise InputError(f"OpenCV inpainting needs uint8 views, not {views.dtype}")
    if not radius > 0:
        raise InputError(f"inpaint radius must be positive, not {radius!r}")
    out = views.copy()
    for index in range(views.shape[0]):
        mask = holes[index]
        if not mask.any() or mask.all():
            continue
        out[index] = cv2.inpaint(
            np.ascontiguousarray(views[index]), mask.astype(np.uint8) * 255, float(radius), flag
        )
    return out
