"""A numbered-view test quilt: each view shows its own index, so a panel shows which view
each eye receives, and whether the order and the lens parameters are right.

Each view has:

- its index, large, in the centre;
- a vertical bar whose x position moves one step per view (parallax cue: the bar seems to
  float in front of the panel plane when the order is right, behind it when reversed);
- a hue that turns from red (view 0, leftmost camera) through green to blue (last view).
"""

from __future__ import annotations

import colorsys

import numpy as np
from numpy.typing import NDArray

__all__ = ["numbered_views"]


def numbered_views(count: int, tile_width: int, tile_height: int) -> NDArray[np.uint8]:
    """Render ``count`` numbered views.

    Parameters
    ----------
    count
        Number of views (≥ 1).
    tile_width, tile_height
        Size of one view, pixels (≥ 8 each).

    Returns
    -------
    NDArray[np.uint8]
        ``(count, tile_height, tile_width, 3)`` RGB.
    """
    import cv2

    if count < 1 or tile_width < 8 or tile_height < 8:
        raise ValueError(
            f"need ≥ 1 view of ≥ 8x8 px, got {count} views of {tile_width}x{tile_height}"
        )
    views = np.empty((count, tile_height, tile_width, 3), dtype=np.uint8)
    scale = min(tile_width, tile_height) / 110.0
    thickness = max(1, round(scale * 3))
    for index in range(count):
        fraction = index / max(count - 1, 1)
        red, green, blue = colorsys.hsv_to_rgb(0.67 * fraction, 0.55, 0.55)
        view = views[index]
        view[:] = (round(red * 255), round(green * 255), round(blue * 255))
        # Grid lines every 1/8 of the view: straight lines show lens misalignment as breaks.
        view[:: max(tile_height // 8, 1), :] = 40
        view[:, :: max(tile_width // 8, 1)] = 40
        # The parallax bar: sweeps a quarter of the width across the views, opposite to the
        # camera motion, as a point in front of the focal plane does.
        bar_x = round(tile_width * (0.625 - 0.25 * fraction))
        half = max(1, tile_width // 60)
        view[:, max(bar_x - half, 0) : bar_x + half] = 255
        text = str(index)
        (text_w, text_h), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, thickness)
        origin = ((tile_width - text_w) // 2, (tile_height + text_h) // 2)
        cv2.putText(
            view,
            text,
            origin,
            cv2.FONT_HERSHEY_SIMPLEX,
            scale,
            (255, 255, 255),
            thickness,
            cv2.LINE_AA,
        )
    return views
