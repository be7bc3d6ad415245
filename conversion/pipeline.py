"""The EYE3 converter: a 2D picture (and its depth) to views, a quilt and a panel image.

Two entry points:

- :func:`render_views`, the **expert path** (``lfd views``): exact depth semantics,
  camera positions given by the caller, views at the source's resolution.
- :func:`convert`, the **main job** (``lfd convert``): a picture for a display profile;
  depth from a file, a model or the embedded heuristic; views at the profile's quilt
  tile resolution over its view cone; the quilt and the interlaced panel image.

Pipeline (EYE3 with the changes described in ``docs/conversion.md``)
--------------------------------------------------------------------
1. Inputs (:mod:`conversion.inputs`) and depth (:mod:`conversion.depth`).
2. Depth to disparity per unit of camera offset: for ``convert`` the depth is normalised
   to ``[0, 1]`` and mapped to ``Z ∈ [z_near, z_near + z_max]`` (EYE3 eq. 3) with the
   range from the profile (:func:`conversion.geometry.depth_budget`); then
   ``d = f_x(1/Z − 1/D)`` (eq. 1–6 reduced to a per-row warp, :mod:`conversion.geometry`).
3. Clean-up: unknown depth filled from the background side; median; mixed edge pixels
   grown into the foreground (:mod:`conversion.depth.cleanup`).
4. Rendering: z-buffered sub-pixel splatting with hole masks (:mod:`conversion.render`).
5. Inpainting: mask-guided, ``layered`` by default (:mod:`conversion.inpaint`).
6. Output: quilt (:mod:`conversion.quilt`) and panel image (:mod:`conversion.interlace`).

Public API
----------
- :func:`render_views` ``(image, depth, positions, *, depth_kind, ...) -> ViewSet``
- :func:`convert` ``(image, *, profile, depth, ...) -> Conversion``
- :func:`disparity_from_depth` ``(depth, *, kind, ...) -> NDArray``
- :func:`write_conversion` ``(conversion, panel_path, *, quilt_path, views_dir,
  preview_path, rgbd_path) -> dict[str, Path]``
- :class:`ViewSet`, :class:`Conversion`, :class:`StereoRig`, :data:`MAX_VIEWS`
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray

from lfd.errors import InputError

if TYPE_CHECKING:
    from conversion.depth import DepthEstimate
    from conversion.geometry import DepthBudget
    from conversion.inputs import DepthMap
    from conversion.quilt import QuiltLayout
    from conversion.stereo import OtherEye
    from lfd.profiles import ConversionTarget, DisplayProfile

__all__ = [
    "MAX_VIEWS",
    "Conversion",
    "ProgressCallback",
    "StereoRig",
    "ViewSet",
    "checked_settings",
    "convert",
    "disparity_from_depth",
    "render_views",
    "write_conversion",
]

#: Most views one conversion renders.
MAX_VIEWS = 256

#: A depth step is an edge when it opens at least this many pixels in the extreme view.
EDGE_PX = 2.0

#: ``progress(stage, fraction)``: called as the work goes (fraction in [0, 1]).
ProgressCallback = Callable[[str, float], None]

PathOrArray = str | os.PathLike[str] | NDArray[Any]


@dataclass(frozen=True, slots=True)
class ViewSet:
    """Views of a camera rig, with their hole masks.

    Attributes
    ----------
    views
        ``(N, H, W, 3)`` uint8, filled by the inpainting method.
    holes
        ``(N, H, W)`` bool: the disocclusions (and parts outside the source frame) that
        the method filled; what :func:`conversion.render.render_views` left empty.
    positions
        ``(N,)`` camera positions, in the order given.
    disparity
        ``(H, W)`` float32: the cleaned disparity per unit of position that was rendered.
    inpaint
        The inpainting method used.
    warnings
        One-line notes (filled unknown depth, resized depth, guessed depth).
    """

    views: NDArray[np.uint8]
    holes: NDArray[np.bool_]
    positions: NDArray[np.float64]
    disparity: NDArray[np.float32]
    inpaint: str
    warnings: tuple[str, ...] = ()


def _as_picture(image: PathOrArray) -> NDArray[np.uint8]:
    from conversion.inputs import load_picture, to_rgb8

    if isinstance(image, str | os.PathLike):
        return load_picture(image)
    return to_rgb8(np.asarray(image))


def _as_depth(depth: PathOrArray | DepthMap, kind: str, invalid: float | None) -> DepthMap:
    from conversion.inputs import DepthMap, depth_from_array, load_depth

    if isinstance(depth, DepthMap):
        return depth
    if isinstance(depth, str | os.PathLike):
        return load_depth(depth, kind, invalid=invalid)
    return depth_from_array(np.asarray(depth), kind, invalid=invalid)


def disparity_from_depth(
    depth: DepthMap,
    *,
    disparity_scale: float = 1.0,
    fx: float | None = None,
    focal_distance: float | None = None,
    z_near: float = 1.0,
    z_max: float = 1.0,
) -> NDArray[np.float32]:
    """Disparity per unit of camera position (larger = nearer; NaN where unknown).

    Parameters
    ----------
    depth
        The depth map; its ``kind`` says how to read it:

        - ``disparity``: ``d = value · disparity_scale`` (pixels per unit of position);
        - ``metric``: ``d = f_x·(1/Z − 1/D)`` with ``fx`` and ``focal_distance`` (``D``)
          required;
        - ``inverse``: normalised to ``[0, 1]`` (min–max of the known values), mapped to
          ``Z = z_near + z_max·(1 − n)`` (EYE3 eq. 3), then as ``metric`` with ``fx``
          defaulting to the map's width and ``D`` to the middle of the range.
    disparity_scale, fx, focal_distance, z_near, z_max
        As above.

    Returns
    -------
    NDArray[np.float32]
        ``(H, W)``.

    Raises
    ------
    InputError
        ``metric`` without ``fx``/``focal_distance``, or non-positive parameters.
    """
    from conversion.geometry import disparity_from_metric, normalised_depth_to_z

    values = depth.values.astype(np.float64)
    if depth.kind == "disparity":
        if not (math.isfinite(disparity_scale) and disparity_scale > 0):
            raise InputError(f"disparity scale must be positive, not {disparity_scale!r}")
        return (values * disparity_scale).astype(np.float32)
    if depth.kind == "metric":
        if fx is None or focal_distance is None:
            raise InputError("metric depth needs --fx (pixels) and --focal-distance (scene units)")
        return disparity_from_metric(values, fx, focal_distance)
    known = values[depth.valid]
    low, high = float(known.min()), float(known.max())
    normalised = (values - low) / (high - low) if high > low else np.full_like(values, 0.5)
    z = normalised_depth_to_z(np.nan_to_num(normalised, nan=0.0), z_near, z_max)
    z[~depth.valid] = np.nan
    width = depth.values.shape[1]
    return disparity_from_metric(
        z,
        float(width) if fx is None else fx,
        z_near + z_max / 2.0 if focal_distance is None else focal_distance,
    )


def _clean(
    disparity: NDArray[np.float32],
    image: NDArray[np.uint8],
    max_position: float,
    gap: float,
    *,
    smooth: int,
    grow: int,
) -> tuple[NDArray[np.float32], list[str]]:
    from conversion.depth.cleanup import fill_unknown_depth, grow_foreground, smooth_depth

    notes: list[str] = []
    unknown = int(np.count_nonzero(~np.isfinite(disparity)))
    if unknown:
        disparity = fill_unknown_depth(disparity)
        notes.append(
            f"{unknown} unknown depth values ({100 * unknown / disparity.size:.1f} %) "
            "filled from the background side"
        )
    if smooth > 1:
        disparity = smooth_depth(disparity, size=smooth)
    if grow > 0 and max_position > 0:
        # Edges that open at least EDGE_PX pixels in the extreme view (the layered
        # method's bands) carry mixed pixels worth moving with the foreground.
        disparity = grow_foreground(disparity, image, EDGE_PX / max_position, radius=grow)
    return np.ascontiguousarray(disparity, dtype=np.float32), notes


def _render_and_fill(
    image: NDArray[np.uint8],
    disparity: NDArray[np.float32],
    positions: NDArray[np.float64],
    *,
    inpaint: str,
    gap: float,
    render_method: str,
    inpaint_options: dict[str, Any] | None,
) -> tuple[NDArray[np.uint8], NDArray[np.bool_]]:
    from conversion.inpaint import INPAINT_METHODS, InpaintRequest
    from conversion.inpaint import inpaint as run_inpaint
    from conversion.render import render_views as render

    if inpaint not in INPAINT_METHODS:
        raise InputError(
            f"unknown inpaint method {inpaint!r} (valid: {', '.join(INPAINT_METHODS)})"
        )
    if inpaint == "layered" and render_method == "splat":
        # Both layers in one pass (same first layer, same holes as a plain render).
        from conversion.inpaint.layered import render_layered

        layered = render_layered(image, disparity, positions, gap=gap, **(inpaint_options or {}))
        return layered.views, layered.holes
    rendered = render(
        image,
        disparity,
        positions,
        method=render_method,
        gap=gap,
        return_depth=render_method != "nearest",
    )
    request = InpaintRequest(
        image=image,
        disparity=disparity,
        positions=positions,
        rendered=rendered,
        gap=gap,
        render_method=render_method,
    )
    views = run_inpaint(request, inpaint, **(inpaint_options or {}))
    return views, rendered.holes


def render_views(
    image: PathOrArray,
    depth: PathOrArray | DepthMap,
    positions: Sequence[float] | NDArray[np.floating],
    *,
    depth_kind: str = "disparity",
    disparity_scale: float = 1.0,
    fx: float | None = None,
    focal_distance: float | None = None,
    depth_invalid: float | None = None,
    z_near: float = 1.0,
    z_max: float = 1.0,
    inpaint: str = "none",
    inpaint_options: dict[str, Any] | None = None,
    render_method: str = "splat",
    gap: float = 1.0,
    smooth: int = 1,
    grow: int = 2,
) -> ViewSet:
    """Render the views of cameras at given positions (the expert path, ``lfd views``).

    Parameters
    ----------
    image
        A picture file or an ``(H, W[, C])`` array.
    depth
        A depth file (PNG/TIFF/``.npy``/PFM), an ``(H', W')`` array or a
        :class:`~conversion.inputs.DepthMap`; resized to the picture when the aspect
        ratios agree.
    positions
        Camera offsets, in output order. ``disparity``: a pixel at ``x`` lands at
        ``x − p·value·S``; ``metric``: scene units, ``x − f_x·p·(1/Z − 1/D)``.
    depth_kind
        ``"disparity"``, ``"metric"`` or ``"inverse"`` (see :func:`disparity_from_depth`).
    disparity_scale, fx, focal_distance, z_near, z_max
        See :func:`disparity_from_depth`.
    depth_invalid
        A depth value meaning "unknown" (Middlebury: 0); unknown depth is filled from
        the background side, never used as a depth.
    inpaint
        A key of :data:`conversion.inpaint.INPAINT_METHODS` (default ``"none"``: holes
        black, to see them).
    inpaint_options
        Options for the method (``{"radius": 5}``).
    render_method
        A key of :data:`conversion.render.RENDER_METHODS`.
    gap
        Surface-joining threshold, pixels.
    smooth
        Median size for the depth (1 = off, 3 or 5).
    grow
        Mixed edge pixels grown into the foreground (0 = off).

    Returns
    -------
    ViewSet

    Raises
    ------
    InputError
        Bad inputs, mismatched aspect ratios, unknown names, too many views.
    BackendUnavailableError
        An inpainting method whose libraries are missing.
    """
    from conversion.depth.given import estimate as given_depth

    picture = _as_picture(image)
    where = np.atleast_1d(np.asarray(positions, dtype=np.float64))
    if where.ndim != 1 or where.size == 0 or not np.all(np.isfinite(where)):
        raise InputError("positions must be a non-empty list of finite numbers")
    if where.size > MAX_VIEWS:
        raise InputError(f"{where.size} positions: at most {MAX_VIEWS} views")
    depth_map = _as_depth(depth, depth_kind, depth_invalid)
    estimate = given_depth(picture, depth=depth_map)
    notes = list(estimate.warnings)
    from conversion.inputs import DepthMap

    disparity = disparity_from_depth(
        DepthMap(estimate.values, estimate.kind, estimate.valid, depth_map.source),
        disparity_scale=disparity_scale,
        fx=fx,
        focal_distance=focal_distance,
        z_near=z_near,
        z_max=z_max,
    )
    max_position = float(np.max(np.abs(where)))
    disparity, cleaned = _clean(disparity, picture, max_position, gap, smooth=smooth, grow=grow)
    notes += cleaned
    views, holes = _render_and_fill(
        picture,
        disparity,
        where,
        inpaint=inpaint,
        gap=gap,
        render_method=render_method,
        inpaint_options=inpaint_options,
    )
    return ViewSet(
        views=views,
        holes=holes,
        positions=where,
        disparity=disparity,
        inpaint=inpaint,
        warnings=tuple(notes),
    )


@dataclass(frozen=True, slots=True)
class StereoRig:
    """Where the views of a stereo conversion sit along the pair's baseline.

    Attributes
    ----------
    positions
        ``(N,)`` baselines (0 = left eye, 1 = right eye), centred on 0.5: view ``i`` is
        the real view from ``positions[i]``, moved right by ``positions[i] ·
        focal_disparity`` pixels (the panel plane stays put).
    focal_disparity
        Disparity (pixels at the view size, a whole number) of the surface that lands on
        the panel plane.
    from_other_eye
        Fraction of the left eye's disocclusions filled with the right eye's pixels.
    """

    positions: NDArray[np.float64]
    focal_disparity: int
    from_other_eye: float


@dataclass(frozen=True, slots=True)
class Conversion:
    """Everything :func:`convert` made.

    Attributes
    ----------
    quilt
        ``(layout.height, layout.width, 3)`` uint8, view 0 bottom-left.
    layout
        The quilt layout (standard name: :func:`conversion.quilt.format_quilt_name`).
    panel
        ``(panel.height, panel.width, 3)`` uint8: the interlaced native panel image.
    views
        ``(N, tile_height, tile_width, 3)`` uint8, leftmost camera first.
    holes
        ``(N, tile_height, tile_width)`` bool: the filled disocclusions (with
        ``other_eye``: only what neither eye saw, the pixels the inpainting invented).
    picture
        ``(tile_height, tile_width, 3)`` the source as fitted to a view.
    normalised_depth
        ``(tile_height, tile_width)`` float32 in ``[0, 1]``, 1 = near (for RGB-D export).
    disparity
        ``(tile_height, tile_width)`` float32 disparity per unit of camera offset.
    positions
        ``(N,)`` camera offsets ``x_i = D·tanθ_i``, scene units.
    budget
        The depth range used.
    depth
        The depth backend's result (``backend``, ``is_guess``, ``warnings``).
    profile_name
        The profile converted for.
    timings
        Seconds per stage.
    warnings
        One-line notes for the user.
    stereo
        For a stereo pair (``other_eye``): the views' places along the baseline; else None.
    """

    quilt: NDArray[np.uint8]
    layout: QuiltLayout
    panel: NDArray[np.uint8]
    views: NDArray[np.uint8]
    holes: NDArray[np.bool_]
    picture: NDArray[np.uint8]
    normalised_depth: NDArray[np.float32]
    disparity: NDArray[np.float32]
    positions: NDArray[np.float64]
    budget: DepthBudget
    depth: DepthEstimate
    profile_name: str
    timings: dict[str, float] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    stereo: StereoRig | None = None

    def rgbd(self) -> NDArray[np.uint8]:
        """The Looking Glass RGB-D image: colour left, depth right (white = near)."""
        grey = np.clip(self.normalised_depth * 255.0 + 0.5, 0, 255).astype(np.uint8)
        return np.concatenate([self.picture, np.repeat(grey[:, :, None], 3, axis=2)], axis=1)


def checked_settings(
    profile: str | DisplayProfile,
    views: int | None,
    fit: str,
    depthiness: float,
    *,
    min_views: int = 1,
) -> tuple[DisplayProfile, int]:
    """Check a conversion's settings; return the profile and the number of views.

    Parameters
    ----------
    profile
        A profile or a name (:func:`lfd.profiles.resolve_profile`).
    views
        Views to render; None takes the profile's quilt preset (columns × rows).
    fit
        ``"cover"`` or ``"contain"``.
    depthiness
        Depth scale, finite and ≥ 0.
    min_views
        Fewest views accepted (a video needs 2: its temporal checks compare views).

    Raises
    ------
    InputError
        A setting out of range, named with the valid values.
    """
    from lfd.profiles import resolve_profile

    _check_fit_and_depthiness(fit, depthiness)
    display = resolve_profile(profile) if isinstance(profile, str) else profile
    preset = display.viewing.quilt
    return display, _view_count(preset.columns * preset.rows, views, min_views)


def _check_fit_and_depthiness(fit: str, depthiness: float) -> None:
    if fit not in ("cover", "contain"):
        raise InputError(f"fit must be 'cover' or 'contain', not {fit!r}")
    if not (math.isfinite(depthiness) and depthiness >= 0):
        raise InputError(f"depthiness must be a finite number ≥ 0, not {depthiness!r}")


def _view_count(preset_views: int, views: int | None, min_views: int) -> int:
    count = preset_views if views is None else int(views)
    if not min_views <= count <= MAX_VIEWS:
        raise InputError(f"view count must be {min_views}..{MAX_VIEWS}, not {views!r}")
    return count


def _checked_target(
    profile: str | DisplayProfile, views: int | None, fit: str, depthiness: float
) -> tuple[ConversionTarget, int]:
    """:func:`checked_settings` for :func:`convert`: the profile's conversion target.

    A shipped template's target comes from its checked record, without pydantic
    (:func:`lfd.profiles.resolve_conversion_target`; 0.14 s of CPU in a cold
    ``lfd convert``, issue 12 §6); same checks, same errors, in the same order.
    """
    from lfd.profiles import conversion_target, resolve_conversion_target

    _check_fit_and_depthiness(fit, depthiness)
    if isinstance(profile, str):
        target = resolve_conversion_target(profile)
    else:
        target = conversion_target(profile)
    columns, rows = target.quilt[:2]
    return target, _view_count(columns * rows, views, 1)


def _quilt_layout(count: int, tile_width: int, tile_height: int, preset: Any) -> QuiltLayout:
    """The preset's layout when ``count`` matches it, else the squarest ``cols × rows = count``."""
    from conversion.quilt import QuiltLayout

    if count == preset.columns * preset.rows:
        return QuiltLayout(preset.columns, preset.rows, preset.width, preset.height, preset.aspect)
    best: tuple[float, int, int] | None = None
    for columns in range(1, count + 1):
        if count % columns:
            continue
        rows = count // columns
        badness = abs(math.log((columns * tile_width) / (rows * tile_height)))
        if best is None or badness < best[0]:
            best = (badness, columns, rows)
    assert best is not None
    _, columns, rows = best
    return QuiltLayout.from_tiles(columns, rows, tile_width, tile_height, preset.aspect)


def _fit(
    picture: NDArray[np.uint8], aspect: float, fit: Literal["cover", "contain"]
) -> tuple[NDArray[np.uint8], tuple[int, int, int, int]]:
    """Crop (cover) or pad (contain) a picture to a display aspect; return the box used."""
    height, width = picture.shape[:2]
    current = width / height
    if abs(current / aspect - 1.0) < 1e-3:
        return picture, (0, 0, 0, 0)
    if fit == "cover":
        if current > aspect:
            new_width = max(1, round(height * aspect))
            left = (width - new_width) // 2
            return picture[:, left : left + new_width], (0, left, 0, 0)
        new_height = max(1, round(width / aspect))
        top = (height - new_height) // 2
        return picture[top : top + new_height], (top, 0, 0, 0)
    if current > aspect:
        new_height = round(width / aspect)
        top = (new_height - height) // 2
        pad = (top, 0, new_height - height - top, 0)
    else:
        new_width = round(height * aspect)
        left = (new_width - width) // 2
        pad = (0, left, 0, new_width - width - left)
    return picture, pad


def _fit_depth(
    values: NDArray[np.float32],
    box: tuple[int, int, int, int],
    picture_shape: tuple[int, int],
    fit: str,
) -> NDArray[np.float32]:
    if box == (0, 0, 0, 0):
        return values
    top, left, bottom, right = box
    height, width = picture_shape
    if fit == "cover":
        return values[top : top + height, left : left + width]
    return np.pad(values, ((top, bottom), (left, right)), constant_values=np.nan)


def _normalise(estimate: DepthEstimate) -> tuple[NDArray[np.float32], bool]:
    """Depth as nearness in [0, 1] (NaN unknown) and whether it was flat."""
    values = estimate.values.astype(np.float32)
    nearness = -values if estimate.kind == "metric" else values
    known = nearness[np.isfinite(nearness)]
    if known.size == 0:
        raise InputError("the depth map has no known value")
    low, high = np.percentile(known, [0.5, 99.5])
    if not high > low:
        return np.where(np.isfinite(nearness), np.float32(0.5), np.nan).astype(np.float32), True
    normalised = np.clip((nearness - low) / (high - low), 0.0, 1.0)
    return np.where(np.isfinite(nearness), normalised, np.nan).astype(np.float32), False


@dataclass(frozen=True, slots=True)
class _PairGeometry:
    """The affine map from a pair's disparity to the converter's (per unit position).

    ``D = scale · (d − focal)`` with ``d`` in pixels at the view size: a view at rig
    position ``p`` is the real view at ``centre + p·scale`` baselines (shifted by that
    times ``focal`` pixels), so the right eye is the rig's view at ``(1 − centre)/scale``.
    """

    scale: float
    focal: int
    low: float
    high: float
    centre: float = 0.5

    def linear(self, pixels: NDArray[np.float32]) -> NDArray[np.float32]:
        """Converter disparity of real disparities (pixels; NaN stays NaN)."""
        clipped = np.clip(pixels, self.low, self.high)
        return (self.scale * (clipped - self.focal)).astype(np.float32)


def _pair_geometry(
    pixels: NDArray[np.float32], budget: DepthBudget, fx: float, flat: bool
) -> _PairGeometry | None:
    """Fit the pair's disparity range onto the budget's (the mono path's extremes).

    The mono path maps the 0.5-99.5th percentiles of nearness to the budget's nearest and
    farthest disparities through EYE3 eq. 3 (``Z`` linear in nearness); a pair's
    disparity is already ``∝ 1/Z``, so here it maps *linearly* between the same two
    extremes, which keeps the views on the pair's real baseline.
    """
    from conversion.geometry import disparity_from_normalised

    known = pixels[np.isfinite(pixels)]
    if flat or known.size == 0:
        return None
    low, high = (float(v) for v in np.percentile(known, [0.5, 99.5]))
    far, near = (float(v) for v in disparity_from_normalised(
        np.array([[0.0, 1.0]], np.float32), budget, fx)[0])  # fmt: skip
    if not (high > low and near > far):
        return None
    scale = (near - far) / (high - low)
    return _PairGeometry(scale, round(low - far / scale), low, high)


def _render_other_eye(
    other_eye: OtherEye,
    pair: _PairGeometry,
    positions: NDArray[np.float64],
    aspect: float,
    fit: str,
    tile: tuple[int, int],
    interpolation: int,
) -> tuple[NDArray[np.uint8], NDArray[np.bool_]]:
    """The right eye rendered to the rig's views: ``(N, h, w, 3)`` views and their holes.

    The right eye is fitted and resized like the left, shifted right by the focal
    disparity (a whole number of pixels, so no resampling), and rendered at
    ``p − (1 − centre)/scale``; the columns the shift left empty are holes.
    """
    import cv2

    from conversion.depth.cleanup import resize_depth

    tile_height, tile_width = tile
    fitted, box = _fit(other_eye.image, aspect, fit)  # type: ignore[arg-type]
    values = _fit_depth(other_eye.disparity, box, fitted.shape[:2], fit)
    if fit == "contain" and box != (0, 0, 0, 0):
        top, left, bottom, right = box
        fitted = np.pad(fitted, ((top, bottom), (left, right), (0, 0)))
    scale_px = tile_width / fitted.shape[1]
    small = cv2.resize(fitted, (tile_width, tile_height), interpolation=interpolation)
    pixels = resize_depth(values, (tile_height, tile_width), nearer="larger") * scale_px
    where = positions - (1.0 - pair.centre) / pair.scale
    right_d, _ = _clean(pair.linear(pixels), small, float(np.max(np.abs(where))), 1.0,
                        smooth=3, grow=2)  # fmt: skip
    shift = pair.focal
    # Columns the shift leaves empty get a disparity far behind everything: they lose
    # every z-test, and where they alone are seen the rendered depth says so (a hole).
    far = float(right_d.min()) - 1e4
    canvas = np.zeros((tile_height, tile_width, 3), np.uint8)
    shifted_d = np.full((tile_height, tile_width), far, np.float32)
    if abs(shift) < tile_width:
        source, target = (slice(0, tile_width - shift), slice(shift, None)) if shift >= 0 else (
            slice(-shift, None), slice(0, tile_width + shift))  # fmt: skip
        canvas[:, target] = small[:, source]
        shifted_d[:, target] = right_d[:, source]
    from conversion.render import render_views

    rendered = render_views(canvas, shifted_d, where, return_depth=True)
    assert rendered.depth is not None
    holes = rendered.holes | (rendered.depth < far + 5e3)
    return rendered.views, holes


def convert(
    image: PathOrArray,
    *,
    profile: str | DisplayProfile = "lkg-portrait",
    depth: PathOrArray | DepthMap | None = None,
    depth_kind: str = "inverse",
    depth_invalid: float | None = None,
    depth_model: str = "auto",
    inpaint: str = "layered",
    inpaint_options: dict[str, Any] | None = None,
    views: int | None = None,
    depthiness: float = 1.0,
    fit: Literal["cover", "contain"] = "cover",
    progress: ProgressCallback | None = None,
    tone: bool = True,
    other_eye: OtherEye | None = None,
) -> Conversion:
    """Convert a 2D picture into a quilt and a panel image for a display.

    Parameters
    ----------
    image
        A picture file or an ``(H, W[, C])`` array (8/16-bit, grey, alpha composited
        over black).
    profile
        A display profile or anything :func:`lfd.profiles.resolve_profile` accepts.
    depth
        A depth file or array (``backend="given"``); None: ``depth_model``.
    depth_kind
        What ``depth`` holds: ``"inverse"`` (default; white = near), ``"metric"`` or
        ``"disparity"``. The converter normalises it to the display's depth range
        (EYE3 eq. 3), so only the order and relative spacing matter.
    depth_invalid
        A depth value meaning unknown.
    depth_model
        A key of :data:`conversion.depth.DEPTH_BACKENDS`, or ``"auto"``: the best
        installed model, else the heuristic (whose guess is reported in ``warnings``).
    inpaint
        A key of :data:`conversion.inpaint.INPAINT_METHODS` (default ``"layered"``).
    inpaint_options
        Options for the method.
    views
        Number of views (default: the profile's quilt preset).
    depthiness
        Scales the depth range (``K``; 0 = flat, 1 = the display's comfortable range).
    fit
        ``"cover"`` (crop to the view aspect) or ``"contain"`` (pad with black).
    progress
        Called as ``progress(stage, fraction)``.
    tone
        When the profile carries a measured tone response (``profile.colour``, from
        ``lfd calibrate``), pre-compensate the panel image for it
        (:func:`conversion.tone.apply_tone_response`); the quilt stays as rendered.
    other_eye
        The right eye of a stereo pair whose left eye is ``image`` and whose left
        disparity is ``depth`` (``depth_kind="disparity"``; see
        :func:`conversion.stereo.stereo_depth`). The views are then placed along the
        pair's baseline, centred between the eyes, with depth linear in the disparity
        (so the right eye is one of the rig's views) and the extreme views' parallax of
        the mono path; each view is rendered from both eyes and joined by
        :func:`conversion.stereo.synthesis.combine_eyes` (disocclusions from the other
        eye's real pixels), and only what neither eye saw keeps ``inpaint``'s fill.

    Returns
    -------
    Conversion

    Raises
    ------
    InputError
        Bad inputs or options (one line naming the problem).
    ProfileError, ProfileNotFoundError
        The profile cannot be resolved.
    BackendUnavailableError
        A named depth model or inpainting method that is not installed.
    """
    from conversion.depth import estimate_depth
    from conversion.depth.cleanup import resize_depth
    from conversion.geometry import camera_rig, depth_budget, disparity_from_normalised
    from conversion.interlace import interlace
    from conversion.quilt import views_to_quilt

    timings: dict[str, float] = {}
    clock = time.perf_counter()

    def stage(name: str, fraction: float) -> None:
        nonlocal clock
        now = time.perf_counter()
        timings[name] = now - clock
        clock = now
        if progress is not None:
            progress(name, fraction)

    from conversion.quilt import QuiltLayout

    target, count = _checked_target(profile, views, fit, depthiness)
    preset = QuiltLayout(*target.quilt)
    tile_width, tile_height = preset.width // preset.columns, preset.height // preset.rows
    layout = _quilt_layout(count, tile_width, tile_height, preset)

    picture = _as_picture(image)
    stage("read", 0.1)
    notes: list[str] = []
    if depth is not None:
        depth_map = _as_depth(depth, depth_kind, depth_invalid)
        estimate = estimate_depth(picture, "given", depth=depth_map)
    else:
        estimate = estimate_depth(picture, depth_model)
    notes += estimate.warnings
    stage("depth", 0.3)

    fitted, box = _fit(picture, float(preset.aspect), fit)
    values = _fit_depth(estimate.values, box, fitted.shape[:2], fit)
    if fit == "contain" and box != (0, 0, 0, 0):
        top, left, bottom, right = box
        fitted = np.pad(fitted, ((top, bottom), (left, right), (0, 0)))
    import cv2

    interpolation = cv2.INTER_AREA if fitted.shape[1] > tile_width else cv2.INTER_LINEAR
    small = cv2.resize(fitted, (tile_width, tile_height), interpolation=interpolation)
    if small.ndim == 2:
        small = small[:, :, None]
    small_values = resize_depth(
        values,
        (tile_height, tile_width),
        nearer="smaller" if estimate.kind == "metric" else "larger",
    )
    from conversion.depth import DepthEstimate

    normalised, flat = _normalise(
        DepthEstimate(small_values, estimate.kind, np.isfinite(small_values), estimate.backend)
    )
    panel_width_in = target.panel_width_in
    budget = depth_budget(
        target.view_cone, count, panel_width_in, tile_width, depthiness=depthiness
    )
    cameras = camera_rig(count, target.view_cone, tile_width, tile_height)
    positions = np.array([camera.x for camera in cameras], dtype=np.float64)
    if flat:
        # Constant depth: put it on the focal plane (the panel), where nothing moves.
        focal_n = (budget.z_near + budget.z_max - budget.focal_distance) / budget.z_max
        normalised = np.where(np.isfinite(normalised), np.float32(focal_n), np.nan)
        notes.append("the depth map is flat: the picture sits on the panel plane")
    disparity = disparity_from_normalised(normalised, budget, cameras[0].fx)
    disparity[~np.isfinite(normalised)] = np.nan
    left_positions = positions
    pair: _PairGeometry | None = None
    if other_eye is not None:
        if estimate.kind != "disparity" or other_eye.image.shape != picture.shape:
            raise InputError("other_eye needs the left eye's disparity and a same-size right eye")
        pair = _pair_geometry(
            small_values * (tile_width / fitted.shape[1]), budget, cameras[0].fx, flat
        )
        if pair is None:
            notes.append("the pair's disparity is flat: views from the left eye alone")
        else:
            disparity = pair.linear(small_values * (tile_width / fitted.shape[1]))
            left_positions = positions + pair.centre / pair.scale
    max_position = float(np.max(np.abs(left_positions)))
    disparity, cleaned = _clean(disparity, small, max_position, 1.0, smooth=3, grow=2)
    notes += cleaned
    filled_normalised = np.nan_to_num(normalised, nan=0.0).astype(np.float32)
    stage("prepare", 0.4)

    rendered_views, holes = _render_and_fill(
        np.ascontiguousarray(small),
        disparity,
        left_positions,
        inpaint=inpaint,
        gap=1.0,
        render_method="splat",
        inpaint_options=inpaint_options,
    )
    rig: StereoRig | None = None
    if pair is not None and other_eye is not None:
        baselines = pair.centre + positions * pair.scale
        right_views, right_holes = _render_other_eye(
            other_eye,
            pair,
            positions,
            float(preset.aspect),
            fit,
            (tile_height, tile_width),
            interpolation,
        )
        seen_by_right = holes & ~right_holes
        share = float(seen_by_right.sum() / max(1, holes.sum()))
        if other_eye.fill:
            from conversion.stereo.synthesis import combine_eyes

            rendered_views, _, holes = combine_eyes(
                rendered_views, holes, right_views, right_holes, baselines
            )
            notes.append(
                f"views at {baselines[0]:.2f}..{baselines[-1]:.2f} baselines (0 = left eye, "
                f"1 = right); {100 * share:.0f} % of the left eye's disocclusions filled "
                "from the right eye's pixels, the rest inpainted"
            )
        rig = StereoRig(baselines, pair.focal, share if other_eye.fill else 0.0)
    stage("render", 0.8)
    quilt = views_to_quilt(rendered_views, layout)
    panel = interlace(quilt, target.render, layout)
    colour = target.colour
    if tone and colour is not None:
        from conversion.tone import apply_tone_response

        panel = apply_tone_response(panel, colour)
        notes.append("panel image compensated for the unit's measured tone response")
    stage("interlace", 1.0)
    return Conversion(
        quilt=quilt,
        layout=layout,
        panel=panel,
        views=rendered_views,
        holes=holes,
        picture=small,
        normalised_depth=filled_normalised,
        disparity=disparity,
        positions=positions,
        budget=budget,
        depth=estimate,
        profile_name=target.name,
        timings=timings,
        warnings=tuple(notes),
        stereo=rig,
    )


def _staged(final: Path, token: str) -> Path:
    """A hidden name beside ``final`` (same folder: the rename stays on one filesystem;
    the extension kept: writers pick the format from it)."""
    return final.with_name(f".{final.stem}.lfd-{token}{final.suffix}")


def write_conversion(
    conversion: Conversion,
    panel_path: str | os.PathLike[str],
    *,
    quilt_path: str | os.PathLike[str] | None = None,
    views_dir: str | os.PathLike[str] | None = None,
    preview_path: str | os.PathLike[str] | None = None,
    rgbd_path: str | os.PathLike[str] | None = None,
) -> dict[str, Path]:
    """Write a conversion's files, all or none.

    Every file is first written under a hidden name in its own folder; only when all are
    complete are they renamed to their names. If any write fails, the hidden files are
    removed and the error raised: no output of this conversion appears, and files of an
    earlier run under the same names stay as they were.

    Parameters
    ----------
    conversion
        The result of :func:`convert`.
    panel_path
        The interlaced panel image.
    quilt_path
        The quilt; a folder or a path without the ``_qs`` tag gets the standard name
        (``{stem}_qs{cols}x{rows}a{aspect}.png``).
    views_dir
        Folder for ``view_00.png …`` and ``mask_00.png …`` (255 = filled hole).
    preview_path
        A GIF or MP4 sweep of the views.
    rgbd_path
        An RGB-D image (colour left, depth right, white = near).

    Returns
    -------
    dict[str, Path]
        What was written, by kind.

    Raises
    ------
    InputError
        A file or folder that cannot be written (nothing of this conversion is left).
    """
    import secrets
    import shutil

    from conversion.imageio import write_image
    from conversion.quilt import format_quilt_name, parse_quilt_name, write_view_folder
    from lfd.files import make_folder

    token = f"{os.getpid()}-{secrets.token_hex(4)}"
    panel_file = Path(panel_path)
    images = {"panel": (panel_file, conversion.panel)}
    if quilt_path is not None:
        quilt_file = Path(quilt_path)
        if quilt_file.is_dir() or not quilt_file.suffix:
            quilt_file = quilt_file / format_quilt_name(panel_file.stem, conversion.layout)
        elif parse_quilt_name(quilt_file) is None:
            quilt_file = quilt_file.with_name(
                format_quilt_name(quilt_file.stem, conversion.layout, quilt_file.suffix)
            )
        images["quilt"] = (quilt_file, conversion.quilt)
    if rgbd_path is not None:
        images["rgbd"] = (Path(rgbd_path), conversion.rgbd())
    finals = [final for final, _ in images.values()]
    finals += [] if preview_path is None else [Path(preview_path)]
    staged: list[tuple[Path, Path]] = [(_staged(final, token), final) for final in finals]
    staging_folder: Path | None = None
    try:
        for final in finals:
            make_folder(final.parent)
        # The panel and the quilt are encoded at once: the deflate releases the GIL, which
        # saves 40-50 ms of a Portrait's 120 ms on 2 cores (measured). result() re-raises.
        with ThreadPoolExecutor(max_workers=len(images)) as pool:
            pending = [pool.submit(write_image, _staged(final, token), array)
                       for final, array in images.values()]  # fmt: skip
            for job in pending:
                job.result()
        if preview_path is not None:
            from conversion.preview import write_preview

            write_preview(_staged(Path(preview_path), token), conversion.views)
        if views_dir is not None:
            folder = make_folder(views_dir)
            staging_folder = folder / f".lfd-{token}"
            files = write_view_folder(staging_folder, conversion.views)
            files += write_view_folder(
                staging_folder, conversion.holes.astype(np.uint8) * 255, prefix="mask_"
            )
            staged += [(file, folder / file.name) for file in files]
        for hidden, final in staged:
            os.replace(hidden, final)
    except BaseException:
        # Every hidden name is known up front: a writer that failed or was interrupted
        # in a thread leaves nothing behind either.
        for hidden, _ in staged:
            with contextlib.suppress(OSError):
                hidden.unlink()
        raise
    finally:
        if staging_folder is not None:
            shutil.rmtree(staging_folder, ignore_errors=True)
    written = {kind: final for kind, (final, _) in images.items() if kind != "rgbd"}
    if views_dir is not None:
        written["views"] = Path(views_dir)
    if preview_path is not None:
        written["preview"] = Path(preview_path)
    if rgbd_path is not None:
        written["rgbd"] = Path(rgbd_path)
    return written
