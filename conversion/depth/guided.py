"""Colour-guided depth upsampling: depth edges moved onto the photo's edges.

Embedded phone depth is coarse (Apple: 768x576 for a 4032x3024 photo; Google Lens Blur:
a blurred, blocky map), so its edges sit a few photo pixels off the real object edges.
Rendered off-axis, a depth edge that runs outside the object drags background pixels
along with the foreground, and one that runs inside leaves foreground colour behind on
the background: both show as horizontal streaks in the outer views.

:func:`refine_depth` upsamples the depth to a working size of the photo, then applies
the guided filter (He, Sun & Tang 2013) with the colour image as guide: the output is
locally an affine function of the guide's colour, so depth changes where colour changes.
A joint-bilateral-like pull alone leaves a soft edge, and a soft depth edge is a
stretched one in a far view, so a final step snaps each pixel near a depth edge to the
nearer of the two sides' values (the one its colour is closer to, via the guided
estimate), keeping edges sharp.

Public API
----------
- :func:`refine_depth` ``(values, guide, *, shape=None, radius=None, eps=1e-4) -> NDArray``
- :func:`guided_filter_colour` ``(guide, source, radius, eps, *, subsample=1)``: the
  colour-guide filter, at full size or subsampled
- :data:`MAX_REFINE_SIDE`

References
----------
K. He, J. Sun, X. Tang, "Guided Image Filtering", IEEE TPAMI 35(6), 2013 (eq. 5-8,
19-21). OpenCV contrib ``cv2.ximgproc.guidedFilter``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from lfd.errors import InputError

__all__ = ["MAX_REFINE_SIDE", "guided_filter_colour", "guided_filter_reference", "refine_depth"]

#: Longest side of the working resolution, pixels: the Portrait renders 420x560 tiles,
#: so refining a 12 MP photo at full size would cost time for nothing (1024: 0.17 s for
#: the Lens Blur photo against 0.7 s at 1600, measured under load).
MAX_REFINE_SIDE: int = 1024


def working_shape(height: int, width: int, limit: int = MAX_REFINE_SIDE) -> tuple[int, int]:
    """``(H, W)`` scaled down (aspect kept) so the longest side is at most ``limit``."""
    scale = min(1.0, limit / max(height, width))
    return max(1, round(height * scale)), max(1, round(width * scale))


def _box(image: NDArray[np.float32], radius: int) -> NDArray[np.float32]:
    import cv2

    size = 2 * radius + 1
    return cv2.boxFilter(image, -1, (size, size), borderType=cv2.BORDER_REFLECT)


def guided_filter_reference(
    guide: NDArray[np.float32], source: NDArray[np.float32], radius: int, eps: float
) -> NDArray[np.float32]:
    """The grey-guide guided filter, He et al. 2013 eq. 7-8, with plain box means.

    ``guide`` and ``source`` are ``(H, W)`` float32; the window is ``(2r+1)²``.
    """
    mean_i = _box(guide, radius)
    mean_p = _box(source, radius)
    cov_ip = _box(guide * source, radius) - mean_i * mean_p
    var_i = _box(guide * guide, radius) - mean_i * mean_i
    a = cov_ip / (var_i + eps)
    b = mean_p - a * mean_i
    return (_box(a, radius) * guide + _box(b, radius)).astype(np.float32)


def guided_filter_colour(
    guide: NDArray[np.uint8],
    source: NDArray[np.float32],
    radius: int,
    eps: float,
    *,
    subsample: int = 1,
) -> NDArray[np.float32]:
    """The colour-guide guided filter (He et al. 2013 eq. 19-21), optionally subsampled.

    With ``subsample = s > 1`` the filter runs on the guide and source shrunk by ``s``
    (area averaging) with radius ``max(1, round(r/s))`` and its output is upsampled
    bilinearly: about ``1/s²`` of the cost (a 768x1024 guide: 0.06 s to 0.01 s,
    measured under load). The refinement snaps depth edges at the full size afterwards
    (:func:`refine_depth`), so what the coarser filter loses is sub-pixel at the views'
    size (the Portrait's 560 px tiles are about half of the 1024 px working size).

    Parameters
    ----------
    guide
        ``(H, W, 3)`` uint8 colour.
    source
        ``(H, W)`` float32.
    radius
        Window radius, pixels of the full size.
    eps
        Regularisation for a guide in ``[0, 1]``.
    subsample
        Shrink factor (1 = the filter at full size).

    Returns
    -------
    NDArray[np.float32]
        ``(H, W)``.
    """
    import cv2

    height, width = source.shape
    small_guide, small_source, window = guide, source, radius
    if subsample > 1:
        size = (max(1, round(width / subsample)), max(1, round(height / subsample)))
        small_guide = cv2.resize(guide, size, interpolation=cv2.INTER_AREA)
        small_source = cv2.resize(source, size, interpolation=cv2.INTER_AREA)
        window = max(1, round(radius / subsample))
    try:
        # OpenCV takes eps in the guide's units squared (0..255).
        out = cv2.ximgproc.guidedFilter(small_guide, small_source, window, eps * 255.0**2)
    except AttributeError:  # OpenCV without contrib: the grey-guide reference
        grey = cv2.cvtColor(small_guide, cv2.COLOR_RGB2GRAY).astype(np.float32) / 255.0
        out = guided_filter_reference(grey, small_source.astype(np.float32), window, eps)
    if subsample > 1:
        out = cv2.resize(out, (width, height), interpolation=cv2.INTER_LINEAR)
    return np.asarray(out, dtype=np.float32)


def refine_depth(
    values: NDArray[np.floating],
    guide: NDArray[np.uint8],
    *,
    shape: tuple[int, int] | None = None,
    radius: int | None = None,
    eps: float = 1e-4,
    snap: bool = True,
    subsample: int | None = None,
) -> NDArray[np.float32]:
    """Upsample a depth map to a colour guide and move its edges onto the guide's edges.

    Parameters
    ----------
    values
        ``(h, w)`` depth values in any convention (NaN = unknown: filled from the
        neighbours first, kept unknown in the output).
    guide
        ``(H, W, 3)`` uint8 RGB, the photo the depth belongs to (any size of the same
        aspect as ``values``).
    shape
        Output ``(H', W')``; default :func:`working_shape` of the guide.
    radius
        Guided-filter window radius, output pixels; default ``max(2, ceil(2 · H'/h))``:
        twice the upsampling factor, enough to reach across the depth map's own pixels.
    eps
        Guided-filter regularisation on the depth normalised to ``[0, 1]`` (smaller =
        follows colour more closely; 1e-4 is ~1 % colour contrast).
    snap
        Replace each value in a band around depth edges by the nearer of its window's
        minimum and maximum of the *coarse* upsampled depth: edges stay sharp.
    subsample
        Run the guided filter at ``1/subsample`` of the size
        (:func:`guided_filter_colour`); default 2 for outputs whose short side is at
        least 256 px, else 1.

    Returns
    -------
    NDArray[np.float32]
        ``(H', W')`` in the input's units; NaN where the input was unknown.

    Raises
    ------
    InputError
        Wrong shapes or an aspect ratio that differs by more than 2 %.
    """
    import cv2

    depth = np.asarray(values, dtype=np.float32)
    picture = np.asarray(guide)
    if depth.ndim != 2 or picture.ndim != 3 or picture.shape[2] != 3:
        raise InputError(f"refine_depth needs (h, w) depth and (H, W, 3) colour, not "
                         f"{depth.shape} and {picture.shape}")  # fmt: skip
    depth_aspect = depth.shape[1] / depth.shape[0]
    picture_aspect = picture.shape[1] / picture.shape[0]
    if abs(depth_aspect / picture_aspect - 1.0) > 0.02:
        raise InputError(
            f"depth {depth.shape[1]}x{depth.shape[0]} and photo {picture.shape[1]}x"
            f"{picture.shape[0]} differ in aspect ratio: not the same view"
        )
    height, width = shape if shape is not None else working_shape(*picture.shape[:2])
    known = np.isfinite(depth)
    if not known.any():
        raise InputError("the depth map has no known value")
    low, high = float(depth[known].min()), float(depth[known].max())
    span = high - low if high > low else 1.0
    all_known = bool(known.all())
    if all_known:
        # Resampling and the affine normalisation commute: resample first, so the
        # arithmetic runs at the output size (a 1536x2048 GDepth map: a quarter).
        coarse = cv2.resize(depth, (width, height), interpolation=cv2.INTER_LINEAR)
        coarse = ((coarse - np.float32(low)) * np.float32(1.0 / span)).astype(np.float32)
    else:
        unit = np.where(known, (depth - low) / span, 0.0).astype(np.float32)
        # Unknown cells take the mean of known neighbours (normalised convolution).
        weight = cv2.blur(known.astype(np.float32), (5, 5))
        unit = np.where(known, unit, cv2.blur(unit, (5, 5)) / np.maximum(weight, 1e-6))
        coarse = cv2.resize(unit, (width, height), interpolation=cv2.INTER_LINEAR)
    interpolation = cv2.INTER_AREA if picture.shape[1] > width else cv2.INTER_LINEAR
    colour = cv2.resize(picture, (width, height), interpolation=interpolation)
    factor = max(height / depth.shape[0], width / depth.shape[1])
    window = radius if radius is not None else max(2, int(np.ceil(2.0 * factor)))
    shrink = subsample if subsample is not None else (2 if min(height, width) >= 256 else 1)
    refined = guided_filter_colour(colour, coarse, window, eps, subsample=shrink)
    if snap:
        size = 2 * window + 1
        kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (size, size))
        upper = cv2.dilate(coarse, kernel)
        lower = cv2.erode(coarse, kernel)
        edge = (upper - lower) > 0.05
        nearer_upper = np.abs(refined - upper) < np.abs(refined - lower)
        snapped = np.where(nearer_upper, upper, lower)
        refined = np.where(edge, snapped, refined)
        # A pixel snapped alone to the other side (a dark background pixel whose colour
        # matches a dark foreground) is a flying pixel in the outer views: a 5x5 median
        # removes such islands and keeps edges (medians preserve step edges).
        refined = np.where(edge, cv2.medianBlur(refined.astype(np.float32), 5), refined)
    out = (low + np.clip(refined, 0.0, 1.0) * span).astype(np.float32)
    if not all_known:
        unknown = cv2.resize((~known).astype(np.uint8), (width, height),
                             interpolation=cv2.INTER_NEAREST).astype(bool)  # fmt: skip
        out[unknown] = np.nan
    return out
