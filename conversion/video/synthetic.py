"""Synthetic videos with exact depth: the sample scene with moving objects and camera.

The scene of :mod:`conversion.samples` (textured wall, checkered floor, striped spheres,
a thin pole) animated: the spheres move sideways and up and down, and the camera pans
(translates along x, parallel principal point). Every frame is ray-cast, so its depth
is exact, and every camera of an off-axis rig shifted by the pan gives the true views
(the benchmark's ground truth, and the tests' real video content).

Public API
----------
- :func:`scene_at` ``(t, *, motion) -> (Scene, pan)``
- :func:`synthetic_video` ``(width, height, frames, *, motion) -> (rgb, z)``
- :func:`true_views` ``(t, positions_cameras, width, height, *, motion) -> NDArray``
- :data:`MOTIONS`
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from conversion.geometry import OffAxisCamera, camera_rig
from conversion.samples import DEFAULT_SCENE, Scene, Sphere, raycast
from lfd.errors import InputError

__all__ = ["MOTIONS", "scene_at", "synthetic_video", "true_views"]

#: What moves: the objects (sideways), the camera (a pan), both, or the objects coming
#: toward the camera and going back (``"approach"``: their depth changes, for the cost of
#: temporal depth filters that would hold a depth still).
MOTIONS = ("objects", "pan", "both", "approach")


def scene_at(t: float, *, motion: str = "both") -> tuple[Scene, float]:
    """The scene at frame ``t`` and the camera's pan offset (scene units)."""
    if motion not in MOTIONS:
        raise InputError(f"unknown motion {motion!r} (valid: {', '.join(MOTIONS)})")
    spheres = list(DEFAULT_SCENE.spheres)
    if motion in ("objects", "both"):
        moved: list[Sphere] = []
        for index, sphere in enumerate(spheres):
            x, y, z = sphere.centre
            phase = 0.09 * t + 1.7 * index
            centre = (x + 0.1 * math.sin(phase), y + 0.03 * math.sin(2 * phase), z)
            moved.append(dataclasses.replace(sphere, centre=centre))
        spheres = moved
    if motion == "approach":
        # Each sphere comes 0.25 scene units nearer and goes back over about 60 frames.
        spheres = [
            dataclasses.replace(
                sphere,
                centre=(
                    sphere.centre[0],
                    sphere.centre[1],
                    sphere.centre[2] - 0.25 * math.sin(math.pi * t / 60.0 + 0.5 * index) ** 2,
                ),
            )
            for index, sphere in enumerate(spheres)
        ]
    pan = 0.004 * t if motion in ("pan", "both") else 0.0
    return dataclasses.replace(DEFAULT_SCENE, spheres=tuple(spheres)), pan


def _panned(camera: OffAxisCamera, pan: float) -> OffAxisCamera:
    return dataclasses.replace(camera, x=camera.x + pan)


def synthetic_video(
    width: int, height: int, frames: int, *, motion: str = "both", supersample: int = 2
) -> tuple[NDArray[np.uint8], NDArray[np.float64]]:
    """Ray-cast ``frames`` frames of the animated scene from the (panning) centre camera.

    Returns
    -------
    tuple
        ``(T, H, W, 3)`` uint8 RGB and ``(T, H, W)`` metric depth ``Z`` (scene units).
    """
    if frames < 1:
        raise InputError(f"frame count must be ≥ 1, not {frames}")
    (centre,) = camera_rig(1, 40.0, width, height)
    rgb = np.empty((frames, height, width, 3), np.uint8)
    depth = np.empty((frames, height, width))
    for t in range(frames):
        scene, pan = scene_at(t, motion=motion)
        rgb[t], depth[t] = raycast(
            scene, _panned(centre, pan), width, height, supersample=supersample
        )
    return rgb, depth


def true_views(
    t: float,
    cameras: Sequence[OffAxisCamera],
    width: int,
    height: int,
    *,
    motion: str = "both",
) -> NDArray[np.uint8]:
    """The true views of frame ``t`` from every camera of a rig, shifted by the pan.

    Returns
    -------
    NDArray[np.uint8]
        ``(N, H, W, 3)``.
    """
    scene, pan = scene_at(t, motion=motion)
    return np.stack([raycast(scene, _panned(c, pan), width, height)[0] for c in cameras])
