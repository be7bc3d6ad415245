"""Depth clean-up: unknown values, speckle, resizing, and mixed pixels at depth edges.

All functions take **disparity-like** maps: larger = nearer (the converter turns every
depth kind into disparity before cleaning it).

- :func:`fill_unknown_depth`: unknown (NaN) pixels take the depth of the *background*
  side of their row, the smaller of the nearest known values to the left and right.
  Unknown depth is mostly occluded background next to a foreground edge (Middlebury's
  0 values); filling it from the background never invents a foreground.
- :func:`smooth_depth`: an edge-preserving median (removes speckle, keeps steps).
- :func:`resize_depth`: nearest-neighbour resampling that keeps steps sharp; when
  shrinking, the nearest surface of each footprint wins (thin foreground survives).
- :func:`grow_foreground`: at a depth edge, pixels on the background side whose colour
  is a mix of the two sides get the foreground's depth, so they move with the
  foreground instead of leaving a ghost fringe on the background.

Public API
----------
- :func:`fill_unknown_depth` ``(disparity) -> NDArray``
- :func:`smooth_depth` ``(disparity, *, size=3) -> NDArray``
- :func:`resize_depth` ``(values, shape, *, nearer="larger") -> NDArray``
- :func:`grow_foreground` ``(disparity, image, threshold, *, radius=2, mixing=0.25)``
  (numba, :mod:`conversion.depth._grow_kernel`); :func:`grow_foreground_numpy`, the same
  in plain numpy (its reference)

References
----------
Background-side filling and foreground-edge dilation: iw3 ``shift_fill`` and
``dilate_edge``; Do, Zinger & de With, "Quality improving techniques for free-viewpoint
DIBR" (``conversion-notes.md`` §6, items 3–4).
"""

from __future__ import annotations

from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from lfd.errors import InputError

__all__ = [
    "fill_unknown_depth",
    "grow_foreground",
    "grow_foreground_numpy",
    "resize_depth",
    "smooth_depth",
]


def _fill_rows(values: NDArray[np.float32]) -> NDArray[np.float32]:
    """Fill NaN along rows with the smaller of the nearest known left/right values."""
    width = values.shape[1]
    known = np.isfinite(values)
    columns = np.arange(width)
    left = np.maximum.accumulate(np.where(known, columns, -1), axis=1)
    right = np.minimum.accumulate(np.where(known, columns, width)[:, ::-1], axis=1)[:, ::-1]
    left_values = np.take_along_axis(values, np.clip(left, 0, width - 1), axis=1)
    right_values = np.take_along_axis(values, np.clip(right, 0, width - 1), axis=1)
    left_values = np.where(left >= 0, left_values, np.inf)
    right_values = np.where(right < width, right_values, np.inf)
    filled = np.minimum(left_values, right_values)
    filled = np.where(np.isfinite(filled), filled, np.nan)
    return np.where(known, values, filled).astype(np.float32)


def fill_unknown_depth(disparity: NDArray[np.floating]) -> NDArray[np.float32]:
    """Fill unknown (non-finite) disparity from the background side.

    Parameters
    ----------
    disparity
        ``(H, W)`` disparity-like values (larger = nearer); NaN/inf = unknown.

    Returns
    -------
    NDArray[np.float32]
        ``(H, W)``, all finite: each unknown pixel takes the smaller (farther) of the
        nearest known values left and right in its row; rows with no known value take
        the same rule down their column.

    Raises
    ------
    InputError
        No known value at all.
    """
    values = np.asarray(disparity, dtype=np.float32)
    if values.ndim != 2:
        raise InputError(f"a depth map must be (H, W), not shape {values.shape}")
    known = np.isfinite(values)
    if known.all():
        return values.copy()
    if not known.any():
        raise InputError("the depth map has no known value to fill the unknown ones from")
    values = np.where(known, values, np.nan).astype(np.float32)
    filled = _fill_rows(values)
    if not np.isfinite(filled).all():
        filled = _fill_rows(np.ascontiguousarray(filled.T)).T
    return np.ascontiguousarray(filled, dtype=np.float32)


def smooth_depth(disparity: NDArray[np.floating], *, size: int = 3) -> NDArray[np.float32]:
    """Edge-preserving median filter of a (finite) disparity map.

    Parameters
    ----------
    disparity
        ``(H, W)`` finite values.
    size
        Window side, pixels: 1 (no change), 3 or 5 (OpenCV's float median).

    Returns
    -------
    NDArray[np.float32]
        ``(H, W)``: speckle removed; a step edge stays a step (a median never averages
        across it).

    Raises
    ------
    InputError
        A size other than 1, 3 or 5, or non-finite values.
    """
    values = np.ascontiguousarray(disparity, dtype=np.float32)
    if size not in (1, 3, 5):
        raise InputError(f"median size must be 1, 3 or 5, not {size!r}")
    if not np.isfinite(values).all():
        raise InputError("fill unknown depth before smoothing it")
    if size == 1 or min(values.shape) < size:
        return values.copy()
    return cv2.medianBlur(values, size)


def resize_depth(
    values: NDArray[np.floating],
    shape: tuple[int, int],
    *,
    nearer: Literal["larger", "smaller"] = "larger",
) -> NDArray[np.float32]:
    """Resample a depth map without inventing in-between depths at its steps.

    Parameters
    ----------
    values
        ``(H, W)``; NaN = unknown (stays unknown).
    shape
        ``(height, width)`` wanted.
    nearer
        Which values are nearer: ``"larger"`` (disparity, inverse depth) or
        ``"smaller"`` (metric depth). When shrinking, each output pixel takes the
        nearest known value over its footprint (max- or min-pooling), so thin
        foreground structures survive.

    Returns
    -------
    NDArray[np.float32]
        ``shape``; nearest-neighbour when growing.
    """
    source = np.asarray(values, dtype=np.float32)
    height, width = int(shape[0]), int(shape[1])
    if height < 1 or width < 1:
        raise InputError(f"cannot resize depth to {width}x{height}")
    if source.shape == (height, width):
        return source.copy()
    factor_y = source.shape[0] / height
    factor_x = source.shape[1] / width
    if factor_y > 1.0 or factor_x > 1.0:
        sign = 1.0 if nearer == "larger" else -1.0
        work = np.where(np.isfinite(source), sign * source, -np.inf).astype(np.float32)
        kernel = np.ones((max(1, round(factor_y)), max(1, round(factor_x))), dtype=np.uint8)
        work = cv2.dilate(work, kernel, borderType=cv2.BORDER_REPLICATE)
        small = cv2.resize(work, (width, height), interpolation=cv2.INTER_NEAREST)
        return np.where(np.isfinite(small), sign * small, np.nan).astype(np.float32)
    return cv2.resize(source, (width, height), interpolation=cv2.INTER_NEAREST)


def grow_foreground(
    disparity: NDArray[np.floating],
    image: NDArray[np.uint8],
    threshold: float,
    *,
    radius: int = 2,
    mixing: float = 0.25,
) -> NDArray[np.float32]:
    """Give mixed colour pixels at horizontal depth edges the foreground's depth.

    At an edge between ``x`` (background) and ``x ± 1`` (foreground, disparity larger by
    at least ``threshold``), pixel ``x`` is *mixed* when its colour has moved at least
    ``mixing`` of the way from the background colour beside it (``x ∓ 1``) towards the
    foreground colour: ``|c_x − c_bg| ≥ mixing·|c_fg − c_bg|`` (Euclidean RGB). Mixed
    pixels take the foreground disparity; this repeats ``radius`` times, one pixel
    further each time. Only horizontal edges matter: the views move along rows.

    Parameters
    ----------
    disparity
        ``(H, W)`` finite, larger = nearer.
    image
        ``(H, W, 3)`` the matching colours.
    threshold
        Smallest disparity step that is an edge (> 0), the same units as ``disparity``.
    radius
        Most pixels grown per edge.
    mixing
        Fraction in ``(0, 1]``.

    Returns
    -------
    NDArray[np.float32]
        ``(H, W)``; unchanged away from edges.

    Raises
    ------
    InputError
        Shapes differ, or a non-positive threshold or out-of-range mixing.
    """
    values, colours = _grow_inputs(disparity, image, threshold, mixing)
    if values.shape[1] < 3:
        return values
    from conversion.depth._grow_kernel import grow_step

    colours = np.ascontiguousarray(colours)
    grown = np.empty_like(values)
    for _ in range(max(0, int(radius))):
        if not grow_step(values, colours, np.float32(threshold), np.float32(mixing), grown):
            break
        values, grown = grown, values
    return values


def _grow_inputs(
    disparity: NDArray[np.floating], image: NDArray[np.generic], threshold: float, mixing: float
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Checked float32 copies of the depth and the colours (``(H, W, C)``)."""
    values = np.array(disparity, dtype=np.float32)
    colours = np.asarray(image, dtype=np.float32)
    if colours.shape[:2] != values.shape:
        raise InputError(f"image {colours.shape[:2]} and depth {values.shape} differ in size")
    if not (threshold > 0 and np.isfinite(threshold)):
        raise InputError(f"edge threshold must be positive, not {threshold!r}")
    if not (0 < mixing <= 1):
        raise InputError(f"mixing must be in (0, 1], not {mixing!r}")
    if colours.ndim == 2:
        colours = colours[:, :, None]
    return values, colours


def grow_foreground_numpy(
    disparity: NDArray[np.floating],
    image: NDArray[np.uint8],
    threshold: float,
    *,
    radius: int = 2,
    mixing: float = 0.25,
) -> NDArray[np.float32]:
    """:func:`grow_foreground` in plain numpy (the reference its numba kernel must equal)."""
    values, colours = _grow_inputs(disparity, image, threshold, mixing)
    width = values.shape[1]
    if width < 3:
        return values
    for _ in range(max(0, int(radius))):
        grown = values.copy()
        for step in (1, -1):
            # x in [1, W-2]; foreground neighbour at x + step, background beside at x - step.
            centre = values[:, 1:-1]
            fg = values[:, 1 + step : width - 1 + step]
            edge = fg - centre >= threshold
            if not edge.any():
                continue
            c = colours[:, 1:-1]
            c_fg = colours[:, 1 + step : width - 1 + step]
            c_bg = colours[:, 1 - step : width - 1 - step]
            moved = np.linalg.norm(c - c_bg, axis=2)
            contrast = np.linalg.norm(c_fg - c_bg, axis=2)
            mixed = edge & (moved >= mixing * contrast) & (contrast > 0)
            target = grown[:, 1:-1]
            target[mixed] = np.maximum(target[mixed], fg[mixed])
        if np.array_equal(grown, values):
            break
        values = grown
    return values
