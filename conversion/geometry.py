"""Geometry of the EYE3 converter: point cloud, off-axis camera rig, per-view pixel shifts.

The source image is a pinhole view with its principal point at the image centre. Each
pixel becomes a 3D point (EYE3 eq. 1–3); N cameras on one horizontal line, spread
uniformly over the display's view cone, look at it with shifted principal points so that
all optical axes meet at the focal plane (EYE3 eq. 4–6). Because the cameras share one
line and one orientation, projecting the point cloud into camera *i* moves every pixel
only along its row, by an amount linear in the camera offset and in inverse depth:

.. math::

    u_i = u - f_x\\,x_i\\,(1/Z - 1/D) = u - p_i\\,d, \\qquad v_i = v

with :math:`p_i = x_i` the camera offset and :math:`d = f_x (1/Z - 1/D)` the
*disparity per unit of position* (pixels; positive in front of the focal plane at
distance :math:`D`). The renderer (:mod:`conversion.render`) uses exactly this; the
functions here derive :math:`d` from every depth kind and check it against the full
projection (:func:`project_points`).

Coordinates
-----------
Pixel centres sit at ``u = x + 0.5``, ``v = y + 0.5`` for array indices ``(y, x)``, so
the image centre (principal point) is ``(W/2, H/2)``. Scene units are arbitrary
(the focal distance ``D`` is 1 by default); ``Z`` grows away from the camera.

Public API
----------
- :func:`normalised_depth_to_z` (eq. 3), :func:`point_cloud` (eq. 1–2)
- :class:`OffAxisCamera`, :func:`camera_rig` (eq. 4–6), :func:`project_points`
- :func:`disparity_from_metric`, :func:`disparity_from_normalised`,
  :func:`view_shifts`
- :class:`DepthBudget`, :func:`depth_budget` (the default Zmax from a profile)

References
----------
EYE3 (the method behind this toolkit), eq. 1–3 (inverse perspective projection with the
principal point at the image centre and ``z`` normalised to ``[Znear, Znear + Zmax]``)
and eq. 4–6 (off-axis cameras, ``C_x = (1 + tanθ/tan(FOV_x/2))·W/2``, offset ``d·tanθ``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd.errors import InputError

__all__ = [
    "DEFAULT_FOV_X",
    "DEFAULT_VIEW_PIXELS_PER_STEP",
    "DepthBudget",
    "OffAxisCamera",
    "camera_rig",
    "depth_budget",
    "disparity_from_metric",
    "disparity_from_normalised",
    "normalised_depth_to_z",
    "point_cloud",
    "project_points",
    "view_shifts",
]

#: Horizontal field of view assumed for a photo whose camera is unknown, degrees. The
#: range of shifts does not depend on it, only their spacing (see :func:`depth_budget`).
DEFAULT_FOV_X: float = 50.0

#: How far (view pixels) the nearest and farthest points move between adjacent views at
#: ``depthiness = 1``; a lenticular panel keeps a point sharp up to about this much.
DEFAULT_VIEW_PIXELS_PER_STEP: float = 2.0


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0:
        raise InputError(f"{name} must be a positive finite number, not {value!r}")
    return value


def normalised_depth_to_z(
    normalised: ArrayLike, z_near: float, z_max: float
) -> NDArray[np.float64]:
    """Scene depth from a normalised inverse-depth map (EYE3 eq. 3).

    Parameters
    ----------
    normalised
        ``(H, W)`` values in ``[0, 1]``, 1 = nearest (relative inverse depth, as depth
        models and Looking Glass RGB-D images give it, rescaled to ``[0, 1]``).
    z_near
        Depth of the nearest point, scene units (> 0).
    z_max
        Depth range, scene units (> 0): ``Z ∈ [z_near, z_near + z_max]``.

    Returns
    -------
    NDArray[np.float64]
        ``(H, W)`` depth ``Z = z_near + z_max·(1 − n)``, linear in ``n``.

    Raises
    ------
    InputError
        ``z_near`` or ``z_max`` is not positive.
    """
    z_near = _positive("z_near", z_near)
    z_max = _positive("z_max", z_max)
    n = np.clip(np.asarray(normalised, dtype=np.float64), 0.0, 1.0)
    return z_near + z_max * (1.0 - n)


def point_cloud(z: ArrayLike, fx: float, fy: float | None = None) -> NDArray[np.float64]:
    """Back-project every pixel to a 3D point (EYE3 eq. 1–2).

    ``X = (u − W/2)·Z/f_x``, ``Y = (v − H/2)·Z/f_y`` with pixel centres
    ``u = x + 0.5``, ``v = y + 0.5``.

    Parameters
    ----------
    z
        ``(H, W)`` depth along the optical axis, scene units (> 0).
    fx, fy
        Focal lengths, pixels (``fy`` defaults to ``fx``, square pixels).

    Returns
    -------
    NDArray[np.float64]
        ``(H, W, 3)`` points ``(X, Y, Z)`` in the source camera's frame.

    Raises
    ------
    InputError
        ``z`` is not 2-D or not positive and finite, or a focal length is not positive.
    """
    depth = np.asarray(z, dtype=np.float64)
    if depth.ndim != 2:
        raise InputError(f"depth must be an (H, W) array, not shape {depth.shape}")
    if not np.all(np.isfinite(depth)) or np.any(depth <= 0):
        raise InputError("depth Z must be positive and finite everywhere")
    fx = _positive("fx", fx)
    fy = fx if fy is None else _positive("fy", fy)
    height, width = depth.shape
    u = np.arange(width, dtype=np.float64) + 0.5
    v = np.arange(height, dtype=np.float64) + 0.5
    points = np.empty((height, width, 3), dtype=np.float64)
    points[:, :, 0] = (u[None, :] - width / 2.0) * depth / fx
    points[:, :, 1] = (v[:, None] - height / 2.0) * depth / fy
    points[:, :, 2] = depth
    return points


@dataclass(frozen=True, slots=True)
class OffAxisCamera:
    """One camera of the rig (EYE3 eq. 4–6).

    Attributes
    ----------
    theta
        Viewing angle of the camera, radians (negative = left of the centre).
    x
        Camera offset along the baseline, scene units: ``D·tanθ``.
    fx, fy
        Focal lengths, pixels.
    cx, cy
        Principal point, pixels: ``cx = (1 + tanθ/tan(FOV_x/2))·W/2``, ``cy = H/2``.
    focal_distance
        Distance ``D`` of the focal plane (where all optical axes meet), scene units.
    """

    theta: float
    x: float
    fx: float
    fy: float
    cx: float
    cy: float
    focal_distance: float


def camera_rig(
    count: int,
    view_cone: float,
    width: int,
    height: int,
    *,
    fov_x: float = DEFAULT_FOV_X,
    focal_distance: float = 1.0,
) -> list[OffAxisCamera]:
    """The N off-axis cameras of EYE3 eq. 4–6, leftmost first.

    Parameters
    ----------
    count
        Number of views ``N`` (≥ 1).
    view_cone
        Total horizontal view cone, degrees (``profile.viewing.view_cone``); the
        cameras' angles are spread uniformly over ``[−cone/2, +cone/2]`` (one camera:
        angle 0).
    width, height
        View size, pixels.
    fov_x
        Horizontal field of view of the source camera, degrees; ``f_x = W/(2·tan(FOV_x/2))``.
    focal_distance
        ``D``, scene units.

    Returns
    -------
    list[OffAxisCamera]
        ``count`` cameras with ``x_i = D·tanθ_i`` (eq. 5) and
        ``cx_i = (1 + tanθ_i/tan(FOV_x/2))·W/2`` (eq. 6).

    Raises
    ------
    InputError
        A count below 1, a cone outside ``(0, 180)`` degrees, or a bad size or FOV.
    """
    if isinstance(count, bool) or not isinstance(count, int | np.integer) or count < 1:
        raise InputError(f"view count must be a positive integer, not {count!r}")
    if not (0 < float(view_cone) < 180):
        raise InputError(f"view cone must be in (0, 180) degrees, not {view_cone!r}")
    if not (0 < float(fov_x) < 180):
        raise InputError(f"field of view must be in (0, 180) degrees, not {fov_x!r}")
    distance = _positive("focal_distance", focal_distance)
    if width < 1 or height < 1:
        raise InputError(f"view size must be positive, not {width}x{height}")
    half_fov = math.tan(math.radians(fov_x) / 2.0)
    fx = width / (2.0 * half_fov)
    half_cone = math.radians(view_cone) / 2.0
    thetas = [0.0] if count == 1 else np.linspace(-half_cone, half_cone, int(count)).tolist()
    cameras = []
    for theta in thetas:
        tangent = math.tan(theta)
        cameras.append(
            OffAxisCamera(
                theta=float(theta),
                x=distance * tangent,
                fx=fx,
                fy=fx,
                cx=(1.0 + tangent / half_fov) * width / 2.0,
                cy=height / 2.0,
                focal_distance=distance,
            )
        )
    return cameras


def project_points(
    points: NDArray[np.float64], camera: OffAxisCamera
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Project 3D points into an off-axis camera (the full pinhole model, eq. 4).

    ``u = f_x·(X − x_cam)/Z + c_x``, ``v = f_y·Y/Z + c_y``.

    Parameters
    ----------
    points
        ``(..., 3)`` points in the source camera's frame (from :func:`point_cloud`).
    camera
        The camera.

    Returns
    -------
    tuple[NDArray, NDArray]
        ``u, v``, each ``(...)``, pixels (pixel centre of column ``x`` at ``x + 0.5``).
    """
    x, y, z = points[..., 0], points[..., 1], points[..., 2]
    u = camera.fx * (x - camera.x) / z + camera.cx
    v = camera.fy * y / z + camera.cy
    return u, v


def disparity_from_metric(z: ArrayLike, fx: float, focal_distance: float) -> NDArray[np.float32]:
    """Disparity per unit of camera offset from metric depth.

    Parameters
    ----------
    z
        ``(H, W)`` depth, scene units (> 0; NaN passes through as unknown).
    fx
        Focal length, pixels.
    focal_distance
        ``D``: depth of the focal plane (no motion there), scene units.

    Returns
    -------
    NDArray[np.float32]
        ``d = f_x·(1/Z − 1/D)``, pixels per scene unit of camera offset; a pixel at ``x``
        lands at ``x − p·d`` in the camera at offset ``p``.
    """
    fx = _positive("fx", fx)
    distance = _positive("focal_distance", focal_distance)
    depth = np.asarray(z, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        disparity = fx * (1.0 / depth - 1.0 / distance)
    return disparity.astype(np.float32)


@dataclass(frozen=True, slots=True)
class DepthBudget:
    """How deep the rendered scene is.

    Attributes
    ----------
    z_near, z_max
        The scene depth range ``[z_near, z_near + z_max]`` (EYE3 eq. 3), scene units,
        with the focal plane at ``focal_distance``.
    focal_distance
        ``D``, scene units (1).
    extent
        ``a = D/z_near − 1 = 1 − D/(z_near + z_max)``: nearest and farthest points sit
        symmetrically in disparity, ``D/Z − 1 ∈ [−a, a]``.
    height_in
        How far the nearest point floats in front of the panel (and the farthest sinks
        behind it), inches.
    """

    z_near: float
    z_max: float
    focal_distance: float
    extent: float
    height_in: float


def depth_budget(
    view_cone: float,
    views: int,
    panel_width_in: float,
    view_width: int,
    *,
    depthiness: float = 1.0,
    fov_x: float = DEFAULT_FOV_X,
    pixels_per_step: float = DEFAULT_VIEW_PIXELS_PER_STEP,
) -> DepthBudget:
    """The default depth range (Zmax) from a display's view cone and physical size.

    A point a height ``h`` in front of the panel is seen from adjacent views
    ``δ = cone/(N − 1)`` apart at positions ``h·δ`` apart on the panel; it stays sharp
    while that is about ``pixels_per_step`` view pixels (``panel_width/view_width``
    each), so ``h_max = depthiness·pixels_per_step·(panel_width/view_width)/δ``. The
    focal plane (``D = 1``) is the panel; the picture's width at ``D`` is the panel's
    width, so one scene unit is ``s = panel_width/(2·tan(FOV_x/2))`` inches at the
    panel. Nearest and farthest depths then follow from ``(D/Z − 1)·D·s = ±h_max``:
    ``z_near = D/(1 + a)``, ``z_far = D/(1 − a)`` with ``a = h_max/(D·s)`` (capped at
    0.9 so the far plane stays finite). The shifts of the nearest and farthest points
    do not depend on ``fov_x``; it only sets how perspective spaces the depths between.

    Parameters
    ----------
    view_cone
        Total view cone, degrees.
    views
        Number of views ``N``.
    panel_width_in
        Panel width, inches (``panel.width / panel.dpi``).
    view_width
        Width of one rendered view (quilt tile), pixels.
    depthiness
        Scales the depth (``K``; 0 gives a flat picture at the panel plane).
    fov_x
        Assumed field of view of the source, degrees.
    pixels_per_step
        View pixels a point at the range's ends moves between adjacent views at ``K = 1``.

    Returns
    -------
    DepthBudget
        The range; with ``depthiness = 0`` a vanishing range (``extent = 0``).

    Raises
    ------
    InputError
        A negative or non-finite depthiness, or a bad view cone, size or count.
    """
    if not math.isfinite(depthiness) or depthiness < 0:
        raise InputError(f"depthiness must be a finite number ≥ 0, not {depthiness!r}")
    if not (0 < view_cone < 180):
        raise InputError(f"view cone must be in (0, 180) degrees, not {view_cone!r}")
    panel_width_in = _positive("panel width", panel_width_in)
    step = math.radians(view_cone) / max(views - 1, 1)
    height = depthiness * pixels_per_step * (panel_width_in / max(view_width, 1)) / step
    scale = panel_width_in / (2.0 * math.tan(math.radians(fov_x) / 2.0))
    distance = 1.0
    extent = min(height / (distance * scale), 0.9)
    height = extent * distance * scale
    z_near = distance / (1.0 + extent)
    z_far = distance / (1.0 - extent)
    return DepthBudget(
        z_near=z_near,
        z_max=max(z_far - z_near, 1e-12),
        focal_distance=distance,
        extent=extent,
        height_in=height,
    )


def disparity_from_normalised(
    normalised: ArrayLike, budget: DepthBudget, fx: float
) -> NDArray[np.float32]:
    """Disparity per unit of camera offset for a normalised inverse-depth map.

    Eq. 3 (``Z = z_near + z_max·(1 − n)``), then ``d = f_x·(1/Z − 1/D)``.

    Parameters
    ----------
    normalised
        ``(H, W)`` in ``[0, 1]``, 1 = nearest.
    budget
        The depth range (:func:`depth_budget`).
    fx
        Focal length of the views, pixels.

    Returns
    -------
    NDArray[np.float32]
        ``(H, W)`` disparity, pixels per scene unit of camera offset.
    """
    z = normalised_depth_to_z(normalised, budget.z_near, budget.z_max)
    return disparity_from_metric(z, fx, budget.focal_distance)


def view_shifts(disparity: ArrayLike, position: float) -> NDArray[np.float64]:
    """Horizontal shift of every pixel in the camera at ``position``: ``−p·d`` pixels.

    Parameters
    ----------
    disparity
        ``(H, W)`` disparity per unit of position, pixels (positive = in front of the
        focal plane).
    position
        Camera offset ``p`` (scene units; view steps for disparity given per view step).

    Returns
    -------
    NDArray[np.float64]
        ``(H, W)``: a pixel at column ``x`` lands at ``x − p·d``.
    """
    return -float(position) * np.asarray(disparity, dtype=np.float64)
