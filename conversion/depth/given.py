"""The ``given`` depth backend: depth the user supplies (a file or an array).

Public API
----------
- :func:`estimate` ``(image, *, depth) -> DepthEstimate``
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from conversion.depth import DepthEstimate
from conversion.depth.cleanup import resize_depth
from conversion.inputs import DepthMap
from lfd.errors import InputError

__all__ = ["ASPECT_TOLERANCE", "estimate"]

#: Depth and picture may differ in size, but not in aspect ratio by more than this
#: (relative): a different aspect means they are not the same view.
ASPECT_TOLERANCE: float = 0.02


def estimate(image: NDArray[np.uint8], *, depth: DepthMap | None = None) -> DepthEstimate:
    """Use a given depth map for a picture, resized to the picture when needed.

    Parameters
    ----------
    image
        ``(H, W, 3)`` the picture.
    depth
        The depth map (:func:`conversion.inputs.load_depth`).

    Returns
    -------
    DepthEstimate
        ``backend="given"``; a resize is reported in ``warnings``.

    Raises
    ------
    InputError
        No depth given, or a depth map whose aspect ratio differs from the picture's
        by more than :data:`ASPECT_TOLERANCE`.
    """
    if depth is None:
        raise InputError("the 'given' depth backend needs a depth map (--depth FILE)")
    height, width = image.shape[:2]
    depth_height, depth_width = depth.shape
    notes: list[str] = []
    values, valid = depth.values, depth.valid
    if (depth_height, depth_width) != (height, width):
        aspect, depth_aspect = width / height, depth_width / depth_height
        if abs(depth_aspect / aspect - 1.0) > ASPECT_TOLERANCE:
            raise InputError(
                f"depth map is {depth_width}x{depth_height} but the picture is "
                f"{width}x{height}: different aspect ratios, so not the same view",
                path=depth.source,
            )
        values = resize_depth(values, (height, width))
        valid = np.isfinite(values)
        notes.append(
            f"depth map resized from {depth_width}x{depth_height} to the picture's {width}x{height}"
        )
    return DepthEstimate(
        values=values.astype(np.float32),
        kind=depth.kind,
        valid=valid,
        backend="given",
        warnings=tuple(notes),
    )
