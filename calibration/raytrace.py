"""An independent camera model: rays traced through a sheet of cylindrical lenslets.

The project's simulator (:mod:`calibration.simulate`) shares the solver's phase and
viewpoint model (each lenticule shows the subpixel at the "seen phase" of equation (1) of
:mod:`calibration.viewpoint`, with Gaussian crosstalk), so it cannot show where that
model is wrong. This one knows nothing of phases: it traces light.

Geometry (panel pixels as the unit of length in x, y and z; x right, y down, z away from
the viewer; the subpixels lie in the plane ``z = 0``):

- **Subpixels**: each pixel ``(x, y)`` holds three stripes, the physical slot ``s``
  covering ``[x + s/3 − 1/6, x + s/3 + 1/6] × [y − ½, y + ½]`` and fed by the output
  channel the profile routes to it (:func:`calibration.phase.subpixel_offsets`); light
  ``L = b + (1 − b)·(code/255)^γ``.
- **Lens sheet**: plano-convex cylindrical lenslets of refractive index ``n``, radius
  ``ρ`` and thickness ``T`` from apex to the subpixels, with the subpixels at the
  paraxial focus, ``T = n·ρ/(n − 1)`` (the lensmaker's equation for one curved surface,
  Hecht, *Optics* 5th ed. §5.2.3). Lenticule ``k`` is the strip where the lens phase
  ``φ(r) = G_L·r + φ₀`` is within ½ of ``k``, its apex along ``φ = k``; its surface is
  the circle ``d² + (z − z_c)² = ρ²``, ``z_c = −T + ρ``, ``d = (φ − k)/|G_L|`` the
  distance across the lenticule.
- **Matching a profile**: the apparent (paraxial) gap ``T/n`` is the solver's gap
  (:func:`calibration.viewpoint.gap_px`, from the view cone), and ``G_L`` and ``φ₀``
  are chosen so that a paraxial chief ray from the nominal viewing point through every
  apex lands on lens phase 0.5 of the profile (``G_L = G·(1 + g/D₀)``, the visual
  pitch relation, calibration-notes.md §2.4). Everything away from that paraxial
  statement (oblique rays, the lenslets' spherical aberration, rays through a lenslet's
  edge, stripes of finite width, a camera pixel spanning several lenticules) is traced,
  not modelled.
- **Camera**: a pinhole at ``(X, Y, −D)`` mm from the panel's centre, looking at an aim
  point, rolled; focal length framing the panel to ``fill``; ``samples²`` rays per
  camera pixel. Each ray is refracted at the lenslet surface by Snell's law (vector
  form, Hecht §4.4) and carried to ``z = 0``; ideal colour filters: a camera channel
  collects the light of the stripes of its colour. Then lens blur, exposure, Poisson
  shot noise, read noise, the sRGB curve, 8 bits.

Every pattern of a set is seen through the same rays, so the landing stripe of each ray
is computed once (:class:`RayTracedCamera`) and each photo is a gather.

Public API
----------
- :class:`RayTracedCamera` ``(profile, camera, *, refractive_index, samples, ...)``:
  ``photograph(pattern) -> (h, w, 3) uint8``, ``frames(manifest) -> {name: photo}``

References
----------
E. Hecht, *Optics*, 5th ed. (2017), §4.4 (Snell's law), §5.2.3 (thick lenses);
calibration-notes.md §2.4 (visual pitch).
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from numpy.typing import NDArray

from calibration.camera import CameraConfig, PanelOptics
from calibration.patterns import PatternManifest, iter_patterns
from calibration.phase import LensPlane
from calibration.transfer import decode, encode
from calibration.viewpoint import MM_PER_INCH, gap_px, nominal_distance_mm
from conversion.interlace import output_sources, uses_cells
from lfd.errors import InputError
from lfd.profiles import DisplayProfile
from lfd.profiles.render import render_parameters

__all__ = ["RayTracedCamera"]


def _rotation(centre: NDArray[np.float64], aim: NDArray[np.float64], roll_deg: float):
    """World → camera rotation (rows: the camera's x, y, z axes in world coordinates)."""
    z_axis = aim - centre
    z_axis = z_axis / np.linalg.norm(z_axis)
    x_axis = np.cross(np.array([0.0, 1.0, 0.0]), z_axis)
    x_axis = x_axis / np.linalg.norm(x_axis)
    y_axis = np.cross(z_axis, x_axis)
    a = math.radians(roll_deg)
    c, s = math.cos(a), math.sin(a)
    rx, ry = c * x_axis - s * y_axis, s * x_axis + c * y_axis
    return np.stack([rx, ry, z_axis])


class RayTracedCamera:
    """A camera photographing a panel under a ray-traced lenticular sheet (module docstring).

    Parameters
    ----------
    profile
        The panel's true profile (RGB stripes; Gen3 subpixel cells are not traced).
    camera
        Pose, size, focal length, blur, exposure and noise (``k1``/``k2``, vignetting,
        ambient and JPEG are not used).
    optics
        The panel's tone curve, black level and nominal distance (crosstalk and
        deformation are not used: the lenslets make their own).
    refractive_index
        ``n`` of the lens sheet (acrylic ≈ 1.49).
    samples
        Rays per camera pixel side.
    """

    def __init__(
        self,
        profile: DisplayProfile,
        camera: CameraConfig,
        optics: PanelOptics | None = None,
        *,
        refractive_index: float = 1.49,
        samples: int = 3,
    ) -> None:
        optics = optics or PanelOptics()
        params = render_parameters(profile)
        if uses_cells(params):
            raise InputError("the ray-traced camera models RGB stripes, not Gen3 subpixel cells")
        if not 1.0 < refractive_index < 3.0:
            raise InputError(f"refractive index {refractive_index} is not in (1, 3)")
        self.profile, self.camera, self.optics = profile, camera, optics
        self.refractive_index = refractive_index
        if not 1 <= samples <= 8:
            raise InputError(f"samples {samples} is not in 1..8")
        self._samples = samples
        panel = profile.panel
        self.width, self.height = panel.width, panel.height
        px_per_mm = panel.dpi / MM_PER_INCH
        nominal_mm = optics.nominal_distance_mm or nominal_distance_mm(
            panel.width, panel.height, panel.dpi
        )
        plane = LensPlane.from_profile(profile)
        gap = optics.gap_px or gap_px(plane, panel.width, profile.viewing.view_cone)
        self.thickness = refractive_index * gap
        self.radius = self.thickness * (refractive_index - 1.0) / refractive_index
        # The profile's phase of a point r of the subpixel plane: z(r) = G·r + z0.
        g_vec = np.array(plane.frequency(panel.width, panel.height))
        z0 = plane.p * 0.5 / panel.width + plane.q * (1 - 0.5 / panel.height) - plane.center
        d0 = nominal_mm * px_per_mm
        r0 = np.array([(panel.width - 1) / 2, (panel.height - 1) / 2])
        self.lens_frequency = g_vec * (1 + gap / d0)
        self.lens_phase0 = float(z0 - 0.5 - g_vec @ r0 * gap / d0)
        half_period = 0.5 / float(np.linalg.norm(self.lens_frequency))
        if self.radius < half_period:
            raise InputError(
                f"lenslet radius {self.radius:.2f} px is under half the lens period "
                f"({half_period:.2f} px): the lenslets cannot span a lenticule; raise the "
                "refractive index"
            )
        self._slot_channel = np.empty(3, dtype=np.intp)
        for channel, slot in enumerate(output_sources(params)):
            self._slot_channel[int(slot)] = channel
        self._landing = self._trace(px_per_mm, nominal_mm)

    def _rays(self, px_per_mm: float, nominal_mm: float):
        cam = self.camera
        distance = cam.distance_mm or nominal_mm
        centre_mm = np.array([cam.offset_mm[0], cam.offset_mm[1], -distance])
        aim_mm = np.array([cam.aim_mm[0], cam.aim_mm[1], 0.0])
        rotation = _rotation(centre_mm, aim_mm, cam.roll_deg)
        focal = cam.focal_px
        if focal is None:
            panel_mm = (self.width / px_per_mm, self.height / px_per_mm)
            focal = cam.fill * min(cam.width / panel_mm[0], cam.height / panel_mm[1])
            focal *= float(np.linalg.norm(aim_mm - centre_mm))
        cx = (cam.width - 1) / 2 + cam.principal_px[0]
        cy = (cam.height - 1) / 2 + cam.principal_px[1]
        n = self.samples_per_side
        offsets = (np.arange(n) + 0.5) / n - 0.5
        u = (np.arange(cam.width)[None, :, None, None] + offsets[None, None, None, :]) - cx
        v = (np.arange(cam.height)[:, None, None, None] + offsets[None, None, :, None]) - cy
        u, v = np.broadcast_arrays(u, v)
        directions = np.stack([u / focal, v / focal, np.ones_like(u)], axis=-1) @ rotation
        directions /= np.linalg.norm(directions, axis=-1, keepdims=True)
        # World mm (origin at the panel's centre) → panel px (origin at pixel (0, 0)).
        origin = centre_mm * px_per_mm
        origin[0] += (self.width - 1) / 2
        origin[1] += (self.height - 1) / 2
        return origin, directions

    @property
    def samples_per_side(self) -> int:
        return self._samples

    def _trace(self, px_per_mm: float, nominal_mm: float) -> NDArray[np.int64]:
        """The flat stripe index ``(y·W + x)·3 + channel`` each ray lands on (−1: none)."""
        origin, directions = self._rays(px_per_mm, nominal_mm)
        shape = directions.shape[:-1]
        d = directions.reshape(-1, 3)
        landing = np.full(d.shape[0], -1, dtype=np.int64)
        for start in range(0, d.shape[0], 1 << 20):
            landing[start : start + (1 << 20)] = self._trace_chunk(
                origin, d[start : start + (1 << 20)]
            )
        return landing.reshape(shape)

    def _land(
        self, origin: NDArray[np.float64], d: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Where rays from ``origin`` (px) along unit ``d`` ``(n, 3)`` meet the subpixels.

        Returns the landing points ``(n, 3)`` (``z = 0``) and which rays get there
        (they meet a lenslet's face and are not totally reflected).
        """
        n, rho, t = self.refractive_index, self.radius, self.thickness
        g = self.lens_frequency
        g_norm = float(np.linalg.norm(g))
        across = np.array([g[0], g[1], 0.0]) / g_norm  # unit vector across the lenticules
        z_c = -t + rho
        # Where the ray crosses the apex plane picks the first lenticule to try.
        hit_t = (-t - origin[2]) / d[:, 2]
        point = origin + hit_t[:, None] * d
        k = np.rint(point[:, :2] @ g + self.lens_phase0)
        valid = np.ones(d.shape[0], dtype=bool)
        for _ in range(4):  # a ray near a lenticule's edge may meet its neighbour's surface
            # Distance across lenticule k along the ray: a + b·s; height z: origin_z + s·d_z.
            a = (origin[:2] @ g + self.lens_phase0 - k) / g_norm
            b = (d[:, :2] @ g) / g_norm
            oz = origin[2] - z_c
            qa = b * b + d[:, 2] ** 2
            qb = 2 * (a * b + oz * d[:, 2])
            qc = a * a + oz * oz - rho * rho
            disc = qb * qb - 4 * qa * qc
            valid = disc >= 0
            s = (-qb - np.sqrt(np.where(valid, disc, 0.0))) / (2 * qa)
            point = origin + s[:, None] * d
            k_new = np.rint(point[:, :2] @ g + self.lens_phase0)
            moved = valid & (k_new != k)
            if not moved.any():
                break
            k = np.where(moved, k_new, k)
        across_distance = (point[:, :2] @ g + self.lens_phase0 - k) / g_norm
        normal = across[None, :] * across_distance[:, None]
        normal[:, 2] = point[:, 2] - z_c
        normal /= rho  # outward (towards the camera: z − z_c < 0 on the lens's face)
        cos_i = -np.sum(normal * d, axis=1)
        eta = 1.0 / n
        sin2_t = eta * eta * (1 - cos_i * cos_i)
        refracted = eta * d + (eta * cos_i - np.sqrt(np.maximum(1 - sin2_t, 0.0)))[:, None] * normal
        valid &= (cos_i > 0) & (sin2_t < 1) & (refracted[:, 2] > 0)
        step = (0.0 - point[:, 2]) / np.where(valid, refracted[:, 2], 1.0)
        return point + step[:, None] * refracted, valid

    def _trace_chunk(
        self, origin: NDArray[np.float64], d: NDArray[np.float64]
    ) -> NDArray[np.int64]:
        land, valid = self._land(origin, d)
        stripe = np.floor((land[:, 0] + 1.0 / 6.0) * 3.0).astype(np.int64)
        x, slot = np.divmod(stripe, 3)
        y = np.rint(land[:, 1]).astype(np.int64)
        inside = valid & (x >= 0) & (x < self.width) & (y >= 0) & (y < self.height)
        channel = self._slot_channel[slot]
        return np.where(inside, (y * self.width + x) * 3 + channel, -1)

    def effective_lens(self, step: float = 0.25, block: int = 16) -> tuple[float, float, float]:
        """The lens a viewer at the nominal point actually sees: ``(pitch, slope, center)``.

        The sheet is built from the profile with the paraxial relations (module
        docstring); its lenslets' aberrations move what the nominal viewer sees. Rays
        from the nominal point through a grid (``step`` px) land at profile phases
        ``z``; the mean of ``e^{2πi(z − ½)}`` over ``block``-px squares gives the seen
        phase's error ``δ``, fitted by a plane ``δ₀ + δₓ·ξ + δᵧ·η`` (physical position);
        the lens with ``z' = z − δ`` is the one the nominal viewer sees at 0.5 — the
        answer a perfect calibration from there gives (:mod:`calibration.solve`
        equation (1)).
        """
        panel = self.profile.panel
        px_per_mm = panel.dpi / MM_PER_INCH
        nominal_mm = self.optics.nominal_distance_mm or nominal_distance_mm(
            panel.width, panel.height, panel.dpi
        )
        plane = LensPlane.from_profile(self.profile)
        origin = np.array([(self.width - 1) / 2, (self.height - 1) / 2, -nominal_mm * px_per_mm])
        xs = np.arange(0.0, self.width - 1, step)
        ys = np.arange(0.0, self.height - 1, step)
        per_block = round(block / step)
        shape = (-(-len(ys) // per_block), -(-len(xs) // per_block))
        sums = np.zeros(shape, dtype=np.complex128)
        for row0 in range(0, len(ys), per_block):
            gx, gy = np.meshgrid(xs, ys[row0 : row0 + per_block])
            target = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, -self.thickness)], axis=1)
            d = target - origin
            d /= np.linalg.norm(d, axis=1, keepdims=True)
            land, valid = self._land(origin, d)
            z = (
                plane.p * (land[:, 0] + 0.5) / self.width
                + plane.q * (1 - (land[:, 1] + 0.5) / self.height)
                - plane.center
            )
            phasor = np.where(valid, np.exp(2j * np.pi * (z - 0.5)), 0.0).reshape(gx.shape)
            columns = np.arange(gx.shape[1]) // per_block
            for c in range(columns.max() + 1):
                sums[row0 // per_block, c] = phasor[:, columns == c].sum()
        centres_y = (np.arange(sums.shape[0]) + 0.5) * block
        centres_x = (np.arange(sums.shape[1]) + 0.5) * block
        cy, cx = np.meshgrid(centres_y, centres_x, indexing="ij")
        use = np.abs(sums) > 0
        delta = np.angle(sums[use]) / (2 * np.pi)
        design = np.stack([np.ones(use.sum()), cx[use], cy[use]], axis=1)
        (d0, dx, dy), *_ = np.linalg.lstsq(design, delta, rcond=None)
        p_new = plane.p - self.width * dx
        q_new = plane.q + self.height * dy
        center = (
            plane.center
            + d0
            + (p_new - plane.p) * 0.5 / self.width
            + (q_new - plane.q) * (1 - 0.5 / self.height)
        )
        lens = self.profile.lens
        pitch, slope, centre = LensPlane(p_new, q_new, center).to_lens_values(
            panel.width, panel.height, panel.dpi, lens.flip_image_x
        )
        return pitch, slope, centre

    def photograph(self, pattern: NDArray[np.uint8], *, name: str = "") -> NDArray[np.uint8]:
        """The camera's 8-bit sRGB photo of a panel image ``(H, W, 3)`` uint8."""
        if pattern.shape != (self.height, self.width, 3):
            raise InputError(f"pattern is {pattern.shape}, the panel {self.height}×{self.width}×3")
        optics, cam = self.optics, self.camera
        light = decode(np.arange(256) / 255.0, optics.gamma)
        light = optics.black_level + (1 - optics.black_level) * light
        values = np.append(light[pattern].reshape(-1).astype(np.float32), np.float32(0.0))
        landing = self._landing
        channel = np.where(landing >= 0, landing % 3, -1)
        seen = values[landing]  # −1 picks the appended 0 (no light)
        image = np.empty((cam.height, cam.width, 3), dtype=np.float32)
        for c in range(3):
            # Ideal colour filters: channel c collects the stripes of its colour; the
            # factor 3 makes a white panel read 1 (a third of the rays hit each colour).
            image[:, :, c] = 3.0 * np.where(channel == c, seen, 0.0).mean(axis=(2, 3))
        if cam.blur_sigma_px > 0:
            image = cv2.GaussianBlur(image, (0, 0), cam.blur_sigma_px)
        rng = np.random.default_rng([cam.seed, *name.encode()])
        electrons = rng.poisson(np.clip(image, 0, None) * cam.exposure * cam.full_well_e)
        electrons = electrons + rng.normal(0.0, cam.read_noise_e, electrons.shape)
        signal = np.clip(electrons / cam.full_well_e, 0.0, 1.0)
        return np.clip(np.rint(encode(signal, cam.curve) * 255.0), 0, 255).astype(np.uint8)

    def frames(self, manifest: PatternManifest) -> dict[str, NDArray[np.uint8]]:
        """Photograph every pattern of a manifest: ``{name: photo}``."""
        return {name: self.photograph(image, name=name) for name, image in iter_patterns(manifest)}
