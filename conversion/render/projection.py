"""Render views by projecting the 3D point cloud into each off-axis camera (a reference).

The independent check of the per-row warp: points from EYE3 eq. 1–3
(:func:`conversion.geometry.point_cloud`) are projected with the full pinhole model of
eq. 4–6 (:func:`conversion.geometry.project_points`); nothing here uses disparity or
positions. The projected points of one source row are then rasterised in screen space
by :func:`conversion.render.reference.splat_row` with nearness ``1/Z`` and neighbours
joined when their projected spacing differs from one pixel by less than ``gap``. The
result must equal :func:`conversion.render.render_views` with ``d = f_x(1/Z − 1/D)`` and
``p = x_cam`` (tested on random scenes).

Public API
----------
- :func:`render_projection` ``(points, colours, camera, *, gap) -> (view, hole)``
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from conversion.geometry import OffAxisCamera, project_points
from conversion.render.reference import splat_row
from lfd.errors import InputError

__all__ = ["render_projection"]


def render_projection(
    points: NDArray[np.float64],
    colours: NDArray[np.generic],
    camera: OffAxisCamera,
    *,
    gap: float,
) -> tuple[NDArray[np.generic], NDArray[np.bool_]]:
    """Project a point cloud into one camera and splat it row by row.

    Parameters
    ----------
    points
        ``(H, W, 3)`` points (a pixel grid back-projected by eq. 1–2).
    colours
        ``(H, W, C)`` their colours.
    camera
        The off-axis camera (eq. 4–6).
    gap
        Grid neighbours stay joined while ``|Δu − 1| < gap`` pixels.

    Returns
    -------
    tuple
        ``view (H, W, C)`` (colours' dtype) and ``hole (H, W)`` (no point lands there).

    Raises
    ------
    InputError
        A projected point leaves its row (the rig is not a horizontal line).
    """
    height, width, channels = colours.shape
    u, v = project_points(points, camera)
    rows = np.arange(height, dtype=np.float64)[:, None] + 0.5
    if not np.allclose(v, rows, atol=1e-6):
        raise InputError("a projected point left its row: the cameras are not on one line")
    integer = bool(np.issubdtype(colours.dtype, np.integer))
    view = np.zeros((height, width, channels), dtype=colours.dtype)
    hole = np.ones((height, width), dtype=bool)
    for y in range(height):
        t = u[y] - 0.5
        connected = np.abs(np.diff(t) - 1.0) < gap
        row, row_hole, _ = splat_row(
            t,
            1.0 / points[y, :, 2],
            colours[y].astype(np.float64),
            connected,
            width,
            integer,
        )
        row[row_hole] = 0
        view[y] = row.astype(colours.dtype)
        hole[y] = row_hole
    return view, hole
