"""Typed settings of the simulated camera and panel optics, and the camera's homography.

:class:`CameraConfig` is the camera (pose, optics, sensor, output file);
:class:`PanelOptics` is what the lens sheet does beyond the profile (crosstalk, the
panel's tone curve, black level, a lens-sheet deformation). Both are frozen
dataclasses that load from JSON objects (``from_dict``/``from_json``) and from
``KEY=VALUE`` strings (``with_options``, what ``lfd calibrate simulate --set`` takes);
unknown keys and bad values raise :class:`~lfd.errors.InputError` naming the key.

Camera geometry (pinhole, OpenCV axes: x right, y down, z forward). World coordinates
are millimetres on the panel plane, origin at the panel's centre, ``X`` right, ``Y``
down, ``Z`` into the panel; the camera stands at ``(X_c, Y_c, −D)`` and looks at the
aim point ``(X_a, Y_a, 0)``, then rolls about its axis. The homography that takes
panel pixels to camera pixels is (Hartley & Zisserman, *Multiple View Geometry* §8.1)::

    H = K · [r₁ r₂ −R·C] · S,    K = [[f, 0, c_x], [0, f, c_y], [0, 0, 1]]

with ``c = ((w − 1)/2, (h − 1)/2) + principal_px`` the principal point, ``R`` the
world-to-camera rotation, ``C`` the camera centre and ``S`` the map
from panel pixel ``(x, y)`` to millimetres ``((x − (W−1)/2)·25.4/DPI, …)``. A lens with
radial distortion (``k1``, ``k2``) then moves each ideal image point radially about the
principal point ``c`` (:mod:`calibration.distortion`, Brown 1966 / OpenCV's model).

Public API
----------
- :class:`CameraConfig`, :class:`PanelOptics` (``from_dict``, ``from_json``,
  ``with_options``, ``to_dict``)
- :func:`camera_homography` ``(camera, width, height, dpi, nominal_mm) -> (3, 3)``
- :func:`camera_focal_px` ``(camera, width, height, dpi, nominal_mm) -> px``
- :func:`principal_point` ``(camera) -> (c_x, c_y)``
- :func:`camera_viewpoint` ``(camera) -> Viewpoint``
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Self

import numpy as np
from numpy.typing import NDArray

from calibration.transfer import check_curve
from calibration.viewpoint import MM_PER_INCH, Viewpoint, nominal_distance_mm
from lfd.errors import InputError

__all__ = [
    "CameraConfig",
    "PanelOptics",
    "camera_focal_px",
    "camera_homography",
    "camera_viewpoint",
    "principal_point",
]


class _Settings:
    """Loading and validation shared by the settings dataclasses."""

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str | None = None) -> Self:
        """Build from a JSON object; unknown keys and wrong types raise InputError."""
        if not isinstance(data, dict):
            raise InputError(f"{cls.__name__} settings must be a JSON object", path=source)
        names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        unknown = sorted(set(data) - names)
        if unknown:
            raise InputError(
                f"unknown {cls.__name__} setting(s) {', '.join(unknown)} "
                f"(known: {', '.join(sorted(names))})",
                path=source,
            )
        hints = typing.get_type_hints(cls)
        values = {key: _coerce(key, value, hints[key], source) for key, value in data.items()}
        try:
            return cls(**values)
        except (TypeError, ValueError) as error:
            raise InputError(str(error), path=source) from None

    @classmethod
    def from_json(cls, path: str | os.PathLike[str]) -> Self:
        """Read settings from a JSON file (an object of ``field: value``)."""
        file = Path(path)
        try:
            data = json.loads(file.read_text(encoding="utf-8"))
        except OSError as error:
            raise InputError(f"cannot read: {error.strerror or error}", path=str(file)) from None
        except json.JSONDecodeError as error:
            raise InputError(f"not valid JSON: {error}", path=str(file)) from None
        return cls.from_dict(data, source=str(file))

    def with_options(self, options: list[str] | tuple[str, ...]) -> Self:
        """A copy with ``KEY=VALUE`` overrides (values parsed as JSON, else as strings)."""
        data = self.to_dict()
        for option in options:
            key, sep, text = option.partition("=")
            if not sep:
                raise InputError(f"setting {option!r} is not KEY=VALUE")
            try:
                data[key.strip()] = json.loads(text)
            except json.JSONDecodeError:
                data[key.strip()] = text
        return type(self).from_dict(data)

    def to_dict(self) -> dict[str, Any]:
        """The settings as a JSON-ready dict."""
        return {
            k: list(v) if isinstance(v, tuple) else v
            for k, v in dataclasses.asdict(self).items()  # type: ignore[call-overload]
        }


def _coerce(key: str, value: Any, hint: Any, source: str | None) -> Any:
    """Check one JSON value against its field's type hint (int/float/str/bool/tuple/Optional)."""
    args = typing.get_args(hint)
    origin = typing.get_origin(hint)
    if origin in (types.UnionType, typing.Union):
        if value is None and type(None) in args:
            return None
        hint = next(a for a in args if a is not type(None))
        origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is tuple:
        if not isinstance(value, list | tuple) or len(value) != len(args):
            raise InputError(f"setting {key!r} must be a list of {len(args)} numbers", path=source)
        return tuple(_coerce(key, v, a, source) for v, a in zip(value, args, strict=True))
    if hint is bool:
        if not isinstance(value, bool):
            raise InputError(f"setting {key!r} must be true or false", path=source)
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(f"setting {key!r} must be an integer, not {value!r}", path=source)
        return value
    if hint is float:
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not math.isfinite(value)
        ):
            raise InputError(f"setting {key!r} must be a finite number, not {value!r}", path=source)
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise InputError(f"setting {key!r} must be a string, not {value!r}", path=source)
        return value
    return value  # pragma: no cover - every field has one of the types above


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise ValueError(message)


@dataclass(frozen=True)
class CameraConfig(_Settings):
    """A simulated camera: where it is, its optics, its sensor and its output.

    Attributes
    ----------
    width, height
        Sensor size, pixels (12 MP: 4000 × 3000).
    focal_px
        Focal length in pixels; None frames the panel to fill ``fill`` of the frame.
    fill
        Fraction of the frame's width or height (whichever binds) the panel fills.
    distance_mm
        Distance from the panel plane, mm; None is the nominal viewing distance.
    offset_mm
        Sideways offset of the camera from the panel's normal through its centre, mm.
    aim_mm
        Point on the panel the camera looks at (mm from the centre).
    roll_deg
        Roll about the optical axis, degrees.
    k1, k2
        Radial lens distortion (Brown–Conrady, OpenCV's ``k1, k2``): an ideal image point
        at ``x = (u − c)/f`` (``f`` the focal length, ``c`` the frame's centre) is
        photographed at ``x·(1 + k1·r² + k2·r⁴)``, ``r = |x|`` (:mod:`calibration.distortion`).
        0, 0 is a pinhole (the default). The photo fails (:class:`~lfd.errors.InputError`)
        where the two would fold the image inside the frame.
    principal_px
        Offset of the principal point (the optical axis, the distortion's centre) from
        the frame's centre, camera px; real cameras are off by up to ~1 % of the width.
    blur_sigma_px
        Gaussian lens blur (defocus), camera pixels (σ).
    oversample
        Sensor integration: samples per pixel side (1 = point sampling, aliases).
    exposure
        Fraction of the full well the panel's white reaches at the image centre.
    full_well_e, read_noise_e
        Sensor full-well capacity and read noise, electrons (shot noise is Poisson).
    vignetting
        Relative fall-off at the frame corner (``1 − vignetting·r²``, r = 1 at a corner).
    ambient
        Stray light added everywhere, relative to the panel's white.
    curve
        The camera's output tone curve (``"srgb"``, ``"linear"``, ``"gamma:G"``).
    bit_depth
        8 or 16 (16-bit PNG).
    jpeg_quality
        Write JPEG at this quality (1–100) instead of PNG; 8-bit only.
    seed
        Noise seed; each frame draws from ``seed`` and its name.
    """

    width: int = 4000
    height: int = 3000
    focal_px: float | None = None
    fill: float = 0.8
    distance_mm: float | None = None
    offset_mm: tuple[float, float] = (0.0, 0.0)
    aim_mm: tuple[float, float] = (0.0, 0.0)
    roll_deg: float = 0.0
    k1: float = 0.0
    k2: float = 0.0
    principal_px: tuple[float, float] = (0.0, 0.0)
    blur_sigma_px: float = 0.7
    oversample: int = 2
    exposure: float = 0.6
    full_well_e: float = 12000.0
    read_noise_e: float = 4.0
    vignetting: float = 0.15
    ambient: float = 0.0
    curve: str = "srgb"
    bit_depth: int = 8
    jpeg_quality: int | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        _require(16 <= self.width <= 20000 and 16 <= self.height <= 20000, "sensor 16..20000 px")
        _require(self.focal_px is None or self.focal_px > 0, "focal_px must be positive")
        _require(0 < self.fill <= 4, "fill must be in (0, 4]")
        _require(self.distance_mm is None or self.distance_mm > 0, "distance_mm must be positive")
        _require(
            math.isfinite(self.k1) and math.isfinite(self.k2), "k1 and k2 must be finite numbers"
        )
        _require(self.blur_sigma_px >= 0, "blur_sigma_px must be ≥ 0")
        _require(1 <= self.oversample <= 4, "oversample must be 1..4")
        _require(self.exposure > 0, "exposure must be positive")
        _require(self.full_well_e > 0 and self.read_noise_e >= 0, "noise settings must be ≥ 0")
        _require(0 <= self.vignetting < 1, "vignetting must be in [0, 1)")
        _require(self.ambient >= 0, "ambient must be ≥ 0")
        _require(self.bit_depth in (8, 16), "bit_depth must be 8 or 16")
        _require(
            self.jpeg_quality is None or (1 <= self.jpeg_quality <= 100 and self.bit_depth == 8),
            "jpeg_quality must be 1..100 with bit_depth 8",
        )
        try:
            check_curve(self.curve)
        except InputError as error:
            raise ValueError(str(error)) from None

    @property
    def extension(self) -> str:
        """File extension of the frames it writes: ``.jpg`` or ``.png``."""
        return ".jpg" if self.jpeg_quality is not None else ".png"


@dataclass(frozen=True)
class PanelOptics(_Settings):
    """What the lens sheet and panel do beyond the profile's numbers.

    Attributes
    ----------
    crosstalk_sigma
        Gaussian crosstalk kernel over phase (lens periods, σ): how much of the
        neighbouring views a direction sees.
    gamma
        The panel's tone curve (``"gamma:2.2"``, ``"srgb"``, ``"linear"``).
    black_level
        Light of a black subpixel relative to white.
    nominal_distance_mm
        The distance at which the profile's pitch is the visual pitch; None uses
        :func:`calibration.viewpoint.nominal_distance_mm`.
    gap_px
        Optical gap lens–pixels in pixels; None derives it from the view cone.
    deformation
        Lens-sheet deformation ``(d20, d11, d02)``: extra phase ``d20·X² + d11·X·Y +
        d02·Y²`` in lens periods, ``X, Y`` = ±1 at the panel's edges (a pitch varying
        across the panel).
    """

    crosstalk_sigma: float = 0.1
    gamma: str = "gamma:2.2"
    black_level: float = 0.002
    nominal_distance_mm: float | None = None
    gap_px: float | None = None
    deformation: tuple[float, float, float] = field(default=(0.0, 0.0, 0.0))

    def __post_init__(self) -> None:
        _require(0.005 <= self.crosstalk_sigma <= 2.0, "crosstalk_sigma must be in [0.005, 2]")
        _require(0 <= self.black_level < 1, "black_level must be in [0, 1)")
        _require(
            self.nominal_distance_mm is None or self.nominal_distance_mm > 0,
            "nominal_distance_mm must be positive",
        )
        _require(self.gap_px is None or self.gap_px > 0, "gap_px must be positive")
        try:
            check_curve(self.gamma)
        except InputError as error:
            raise ValueError(str(error)) from None


def camera_viewpoint(camera: CameraConfig) -> Viewpoint:
    """The camera's centre of projection as a :class:`~calibration.viewpoint.Viewpoint`."""
    return Viewpoint(offset_mm=camera.offset_mm, distance_mm=camera.distance_mm)


def _look_at(centre: NDArray[np.float64], aim: NDArray[np.float64], roll_deg: float):
    forward = aim - centre
    forward /= np.linalg.norm(forward)
    down = np.array([0.0, 1.0, 0.0])
    right = np.cross(down, forward)
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    rotation = np.stack([right, down, forward])  # rows: camera axes in world coordinates
    a = math.radians(roll_deg)
    roll = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    return roll @ rotation


def _pose(
    camera: CameraConfig, width: int, height: int, dpi: float, nominal_mm: float | None
) -> tuple[NDArray[np.float64], NDArray[np.float64], float, float]:
    """``(centre, rotation, focal, mm per panel px)`` of the camera looking at the panel."""
    mm = MM_PER_INCH / dpi
    distance = camera.distance_mm or nominal_mm or nominal_distance_mm(width, height, dpi)
    centre = np.array([camera.offset_mm[0], camera.offset_mm[1], -distance])
    aim = np.array([camera.aim_mm[0], camera.aim_mm[1], 0.0])
    rotation = _look_at(centre, aim, camera.roll_deg)
    focal = camera.focal_px
    if focal is None:
        # Fill the frame as asked, measured for the camera standing on the panel's normal.
        focal = camera.fill * min(camera.width / (width * mm), camera.height / (height * mm))
        focal *= float(np.linalg.norm(aim - centre))
    return centre, rotation, focal, mm


def principal_point(camera: CameraConfig) -> tuple[float, float]:
    """The camera's principal point ``(c_x, c_y)``, camera px: the frame's centre + offset."""
    return (
        (camera.width - 1) / 2 + camera.principal_px[0],
        (camera.height - 1) / 2 + camera.principal_px[1],
    )


def camera_focal_px(
    camera: CameraConfig, width: int, height: int, dpi: float, nominal_mm: float | None = None
) -> float:
    """The camera's focal length, camera px: ``focal_px``, or what frames the panel to ``fill``.

    Parameters are those of :func:`camera_homography`.
    """
    return float(_pose(camera, width, height, dpi, nominal_mm)[2])


def camera_homography(
    camera: CameraConfig, width: int, height: int, dpi: float, nominal_mm: float | None = None
) -> NDArray[np.float64]:
    """Homography from panel pixels to ideal camera pixels (module docstring), ``(3, 3)``.

    Ideal: through a pinhole; the lens's distortion (``camera.k1``, ``k2``) is applied
    after it (:func:`calibration.simulate.photograph`).

    Parameters
    ----------
    camera
        The camera.
    width, height, dpi
        The panel (px, px, px/inch).
    nominal_mm
        Nominal viewing distance (used when ``camera.distance_mm`` is None).
    """
    centre, rotation, focal, mm = _pose(camera, width, height, dpi, nominal_mm)
    cx, cy = principal_point(camera)
    k = np.array([[focal, 0, cx], [0, focal, cy], [0, 0, 1]])
    extrinsic = np.column_stack([rotation[:, 0], rotation[:, 1], -rotation @ centre])
    to_mm = np.array([[mm, 0, -(width - 1) / 2 * mm], [0, mm, -(height - 1) / 2 * mm], [0, 0, 1]])
    homography = k @ extrinsic @ to_mm
    return homography / homography[2, 2]
