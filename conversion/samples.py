"""A generated sample scene with exact depth, ray-cast for any camera of the rig.

The demo converts it (its depth is exact, so the result looks right with no model), and
the benchmark uses it as ground truth: the same scene ray-cast from every off-axis
camera gives the true views that a converter, seeing only the centre view and its
depth, should produce.

The scene (scene units; focal plane at ``Z = 1``; ``Y`` points down): a textured back
wall at ``Z = 1.4``, a checkered floor, two striped spheres (one in front of the focal
plane, one behind), and a thin pole (a 1–2 pixel structure at view resolution).
Textures are functions of the 3D surface point, so every camera sees the same surface.

Public API
----------
- :class:`Sphere`, :class:`Pole`, :class:`Scene`, :data:`DEFAULT_SCENE`
- :func:`raycast` ``(scene, camera, width, height, *, supersample=2) -> (rgb, z)``
- :func:`sample_picture` ``(width=420, height=560, *, scene=DEFAULT_SCENE,
  fov_x=50.0) -> (rgb, z)``
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from conversion.geometry import DEFAULT_FOV_X, OffAxisCamera, camera_rig
from lfd.errors import InputError

__all__ = ["DEFAULT_SCENE", "Pole", "Scene", "Sphere", "raycast", "sample_picture"]


@dataclass(frozen=True, slots=True)
class Sphere:
    """A sphere: centre ``(x, y, z)``, radius, two stripe colours (RGB in [0, 1])."""

    centre: tuple[float, float, float]
    radius: float
    colour_a: tuple[float, float, float]
    colour_b: tuple[float, float, float]
    stripes: float = 10.0


@dataclass(frozen=True, slots=True)
class Pole:
    """A vertical cylinder: axis at ``(x, z)``, radius, from ``top`` down to the floor."""

    x: float
    z: float
    radius: float
    top: float


@dataclass(frozen=True, slots=True)
class Scene:
    """Back wall depth, floor height, and the objects in front."""

    wall_z: float = 1.4
    floor_y: float = 0.28
    spheres: tuple[Sphere, ...] = field(default_factory=tuple)
    poles: tuple[Pole, ...] = field(default_factory=tuple)


#: The demo and benchmark scene.
DEFAULT_SCENE = Scene(
    spheres=(
        Sphere((-0.08, 0.08, 0.82), 0.13, (0.95, 0.55, 0.1), (0.7, 0.1, 0.1), 9.0),
        Sphere((0.2, -0.05, 1.12), 0.16, (0.2, 0.5, 0.95), (0.9, 0.9, 0.95), 7.0),
    ),
    poles=(Pole(x=0.3, z=0.93, radius=0.006, top=-0.3),),
)


def _wall_colour(x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
    checker = (np.floor(x / 0.08) + np.floor(y / 0.08)) % 2
    hue = 0.5 + 0.5 * np.sin(3.0 * x + 1.0)
    colour = np.stack([0.35 + 0.3 * hue, 0.45 + 0.1 * checker, 0.55 - 0.25 * hue], axis=-1)
    ring = 0.5 + 0.5 * np.cos(40.0 * np.hypot(x + 0.2, y + 0.1))
    return colour * (0.8 + 0.2 * checker[..., None]) * (0.85 + 0.15 * ring[..., None])


def _floor_colour(x: NDArray[np.float64], z: NDArray[np.float64]) -> NDArray[np.float64]:
    checker = (np.floor(x / 0.06) + np.floor(z / 0.06)) % 2
    light = np.stack([0.85, 0.8, 0.7])
    dark = np.stack([0.25, 0.22, 0.2])
    return np.where(checker[..., None] > 0, light, dark)


def _shade(
    origin: NDArray[np.float64], direction: NDArray[np.float64], scene: Scene
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Colour (…, 3) and depth Z (…) of the first surface each ray hits."""
    shape = direction.shape[:-1]
    best = np.full(shape, np.inf)
    colour = np.zeros((*shape, 3))
    dx, dy, dz = direction[..., 0], direction[..., 1], direction[..., 2]
    ox = origin[0]
    # Back wall Z = wall_z (rays have d_z = 1, so t = Z).
    t = np.full(shape, scene.wall_z)
    hit = t < best
    px, py = ox + t * dx, t * dy
    colour[hit] = _wall_colour(px, py)[hit]
    best = np.where(hit, t, best)
    # Floor Y = floor_y.
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(dy > 1e-9, scene.floor_y / dy, np.inf)
    hit = t < best
    with np.errstate(invalid="ignore"):
        colour[hit] = _floor_colour(ox + t * dx, t)[hit]
    best = np.where(hit, t, best)
    for pole in scene.poles:
        # (X − x)² + (Z − z)² = r²: a t² + b t + c = 0 in the X–Z plane.
        a = dx * dx + 1.0
        b = 2.0 * (dx * (ox - pole.x) - pole.z)
        c = (ox - pole.x) ** 2 + pole.z**2 - pole.radius**2
        disc = b * b - 4 * a * c
        with np.errstate(invalid="ignore"):
            t = (-b - np.sqrt(disc)) / (2 * a)
        y = t * dy
        hit = (disc >= 0) & (t > 0) & (t < best) & (y >= pole.top) & (y <= scene.floor_y)
        band = (np.floor(y / 0.04) % 2)[..., None]
        pole_colour = np.where(band > 0, np.array([0.95, 0.95, 0.9]), np.array([0.8, 0.1, 0.15]))
        colour[hit] = pole_colour[hit]
        best = np.where(hit, t, best)
    for sphere in scene.spheres:
        sx, sy, sz = sphere.centre
        oc = np.array([ox - sx, -sy, -sz])
        a = dx * dx + dy * dy + dz * dz
        b = 2.0 * (dx * oc[0] + dy * oc[1] + dz * oc[2])
        c = float(oc @ oc) - sphere.radius**2
        disc = b * b - 4 * a * c
        with np.errstate(invalid="ignore"):
            t = (-b - np.sqrt(disc)) / (2 * a)
        hit = (disc >= 0) & (t > 0) & (t < best)
        px, py, pz = ox + t * dx - sx, t * dy - sy, t * dz - sz
        latitude = np.arcsin(np.clip(py / sphere.radius, -1, 1))
        longitude = np.arctan2(px, -pz)
        stripe = (
            np.floor(latitude * sphere.stripes / math.pi * 2) + np.floor(longitude * 4 / math.pi)
        ) % 2
        shade = 0.55 + 0.45 * np.clip((-px * 0.4 - py * 0.6 - pz * 0.7) / sphere.radius, 0, 1)
        surface = np.where(
            stripe[..., None] > 0, np.array(sphere.colour_a), np.array(sphere.colour_b)
        )
        colour[hit] = (surface * shade[..., None])[hit]
        best = np.where(hit, t, best)
    return colour, best


def raycast(
    scene: Scene,
    camera: OffAxisCamera,
    width: int,
    height: int,
    *,
    supersample: int = 2,
) -> tuple[NDArray[np.uint8], NDArray[np.float64]]:
    """Ray-cast the scene from one off-axis camera (the pinhole model of eq. 4).

    A pixel ``(u, v)`` (centre ``x + 0.5, y + 0.5``) looks along
    ``((u − c_x)/f_x, (v − c_y)/f_y, 1)`` from the camera at ``(x_cam, 0, 0)``.

    Parameters
    ----------
    scene
        The scene.
    camera
        The camera (:func:`conversion.geometry.camera_rig`).
    width, height
        Image size, pixels.
    supersample
        ``s × s`` colour samples per pixel (anti-aliasing); depth is the pixel centre's.

    Returns
    -------
    tuple
        ``(H, W, 3)`` uint8 RGB and ``(H, W)`` float64 depth ``Z`` (scene units, exact
        at pixel centres).
    """
    if width < 1 or height < 1 or supersample < 1:
        raise InputError(f"bad raycast size {width}x{height} (supersample {supersample})")
    origin = np.array([camera.x, 0.0, 0.0])
    total = np.zeros((height, width, 3))
    offsets = (np.arange(supersample) + 0.5) / supersample
    for oy in offsets:
        for ox in offsets:
            u = np.arange(width) + ox
            v = np.arange(height) + oy
            direction = np.empty((height, width, 3))
            direction[..., 0] = ((u[None, :] - camera.cx) / camera.fx).repeat(height, 0)
            direction[..., 1] = ((v[:, None] - camera.cy) / camera.fy).repeat(width, 1)
            direction[..., 2] = 1.0
            colour, _ = _shade(origin, direction, scene)
            total += colour
    u = np.arange(width) + 0.5
    v = np.arange(height) + 0.5
    direction = np.empty((height, width, 3))
    direction[..., 0] = ((u[None, :] - camera.cx) / camera.fx).repeat(height, 0)
    direction[..., 1] = ((v[:, None] - camera.cy) / camera.fy).repeat(width, 1)
    direction[..., 2] = 1.0
    _, depth = _shade(origin, direction, scene)
    rgb = np.clip(total / supersample**2 * 255.0 + 0.5, 0, 255).astype(np.uint8)
    return rgb, depth


def sample_picture(
    width: int = 420,
    height: int = 560,
    *,
    scene: Scene = DEFAULT_SCENE,
    fov_x: float = DEFAULT_FOV_X,
) -> tuple[NDArray[np.uint8], NDArray[np.float64]]:
    """The sample scene seen from the centre camera, with its exact depth.

    Returns
    -------
    tuple
        ``(H, W, 3)`` uint8 RGB and ``(H, W)`` metric depth ``Z`` (use
        ``depth_kind="metric"``).
    """
    (camera,) = camera_rig(1, 40.0, width, height, fov_x=fov_x)
    return raycast(scene, camera, width, height)
