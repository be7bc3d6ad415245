"""Disparity of a rectified pair: semi-global matching, WLS filter, left-right check.

:func:`stereo_disparity` runs OpenCV's SGBM (Hirschmüller 2008) from the left and
from the right eye over the search range the feature matches measured, filters the
left map with the weighted-least-squares filter guided by the left image (Min et al.
2014; ``cv2.ximgproc.createDisparityWLSFilter``), and keeps only pixels that pass the
left-right consistency check (``|d_L(x) − d_R(x − d_L(x))| ≤ 1`` px): occluded and
mismatched pixels become unknown (NaN) and are filled later from the background side.
Large images are matched at a reduced size (:data:`MATCH_SIDE`) and the disparity
scaled back, which costs little accuracy on photos and keeps the pair under a second.

Public API
----------
- :class:`StereoDisparity` (``left``, ``right``, ``scale``)
- :func:`stereo_disparity` ``(left, right, disparity_range) -> StereoDisparity``

References
----------
H. Hirschmüller, "Stereo processing by semiglobal matching and mutual information",
IEEE TPAMI 30(2), 2008; D. Min et al., "Fast global image smoothing based on weighted
least squares", IEEE TIP 23(12), 2014.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from lfd.errors import InputError

__all__ = ["MATCH_SIDE", "StereoDisparity", "stereo_disparity"]

#: Longest side the matcher works at, pixels.
MATCH_SIDE: int = 800
#: Largest search range, pixels at the matching size.
MAX_RANGE: int = 320


@dataclass(frozen=True, slots=True)
class StereoDisparity:
    """Disparities of both eyes, full size, ``x_L − x_R`` in pixels (larger = nearer).

    Attributes
    ----------
    left
        ``(H, W)`` float32: left pixel ``x`` is seen in the right eye at ``x − d``; NaN
        where the left-right check failed.
    right
        ``(H, W)`` float32: right pixel ``x`` is seen in the left eye at ``x + d``; NaN
        likewise.
    """

    left: NDArray[np.float32]
    right: NDArray[np.float32]


def _matcher(low: int, count: int, channels: int):  # type: ignore[no-untyped-def]
    import cv2

    block = 5
    return cv2.StereoSGBM_create(
        minDisparity=low,
        numDisparities=count,
        blockSize=block,
        P1=8 * channels * block * block,
        P2=32 * channels * block * block,
        disp12MaxDiff=-1,
        uniquenessRatio=5,
        speckleWindowSize=100,
        speckleRange=2,
        mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY,
    )


def stereo_disparity(
    left: NDArray[np.uint8],
    right: NDArray[np.uint8],
    disparity_range: tuple[float, float],
    *,
    wls_lambda: float = 500.0,
    wls_sigma: float = 1.5,
    dense: bool = False,
    match_side: int = MATCH_SIDE,
) -> StereoDisparity:
    """Disparity maps of a rectified pair.

    Parameters
    ----------
    left, right
        ``(H, W, 3)`` uint8 RGB, row-aligned (see
        :func:`conversion.stereo.rectify.check_rectification`).
    disparity_range
        ``(low, high)`` expected ``x_L − x_R``, pixels at full size (from the matches).
    wls_lambda, wls_sigma
        WLS filter smoothness and colour sensitivity (lambda 500 measured best of 500, 2000,
        8000 on Middlebury Baby1: 17 % of pixels off by > 1 px against 28 % at OpenCV's 8000).

    dense
        Keep the WLS filter's edge-aware fill where the left-right check fails. Default
        False (those pixels NaN, filled later from the background side): measured on
        Middlebury Baby1/Dolls, pixels off by > 1 px 14 %/32 % against 24 %/35 % dense.
    match_side
        Longest side the matcher works at, pixels (default :data:`MATCH_SIDE`); the
        converter passes its view size, as finer disparity is resampled away there
        (the matcher's cost grows with the cube of the side: pixels times search range).

    Returns
    -------
    StereoDisparity

    Raises
    ------
    InputError
        A search range wider than the matcher allows.
    """
    import cv2

    height, width = left.shape[:2]
    scale = min(1.0, match_side / max(height, width))
    size = (max(1, round(width * scale)), max(1, round(height * scale)))
    small_l = cv2.resize(left, size, interpolation=cv2.INTER_AREA) if scale < 1 else left
    small_r = cv2.resize(right, size, interpolation=cv2.INTER_AREA) if scale < 1 else right
    # Features miss the nearest and farthest untextured parts: search a margin beyond.
    span = disparity_range[1] - disparity_range[0]
    low = math.floor((disparity_range[0] - 0.25 * span) * scale) - 8
    high = math.ceil((disparity_range[1] + 0.5 * span) * scale) + 16
    count = max(16, math.ceil((high - low) / 16.0) * 16)
    if count > MAX_RANGE:
        raise InputError(
            f"the pair's disparity spans {count} px at {size[0]}x{size[1]} (at most {MAX_RANGE}): "
            "the eyes are too far apart for this picture"
        )
    # SGBM leaves the first minDisparity + numDisparities columns unmatched (and the
    # right matcher the last ones): pad both sides so every real column gets a value.
    pad = max(0, low + count, -low)
    padded_l = cv2.copyMakeBorder(small_l, 0, 0, pad, pad, cv2.BORDER_REPLICATE)
    padded_r = cv2.copyMakeBorder(small_r, 0, 0, pad, pad, cv2.BORDER_REPLICATE)
    grey_l = cv2.cvtColor(padded_l, cv2.COLOR_RGB2GRAY)
    grey_r = cv2.cvtColor(padded_r, cv2.COLOR_RGB2GRAY)
    matcher_l = _matcher(low, count, 1)
    fixed_l = matcher_l.compute(grey_l, grey_r)
    try:
        ximgproc = cv2.ximgproc
    except AttributeError:  # no opencv-contrib
        ximgproc = None
    if ximgproc is not None:
        matcher_r = ximgproc.createRightMatcher(matcher_l)
        fixed_r = matcher_r.compute(grey_r, grey_l)
    else:
        matcher_r = _matcher(-(low + count) + 1, count, 1)
        fixed_r = matcher_r.compute(grey_r, grey_l)
    # OpenCV's fixed point: 1/16 px; values below the range's start mean "no match".
    invalid_l = fixed_l < low * 16
    raw_r = fixed_r.astype(np.float32) / 16.0
    invalid_r = (fixed_r <= (-(low + count)) * 16) | (fixed_r > -(low - 1) * 16)
    disparity_l = fixed_l.astype(np.float32) / 16.0
    disparity_r = -raw_r  # the right matcher's values are x_R - x_L
    if ximgproc is not None:
        wls = ximgproc.createDisparityWLSFilter(matcher_l)
        wls.setLambda(wls_lambda)
        wls.setSigmaColor(wls_sigma)
        filtered_l = wls.filter(fixed_l, padded_l, disparity_map_right=fixed_r).astype(np.float32)
        filtered_l /= 16.0
    else:
        filtered_l = disparity_l
    crop = slice(pad, pad + size[0])
    invalid_l, invalid_r, disparity_l, disparity_r, filtered_l = (
        a[:, crop] for a in (invalid_l, invalid_r, disparity_l, disparity_r, filtered_l)
    )
    columns = np.arange(size[0], dtype=np.float32)[None, :]
    # Left-right check: a left pixel whose match in the right eye does not point back at
    # it is occluded (seen by one eye only) or mismatched.
    known_r = np.where(invalid_r, np.nan, disparity_r)
    target = np.clip(np.rint(columns - np.where(invalid_l, 0, disparity_l)), 0, size[0] - 1)
    back = np.take_along_axis(known_r, target.astype(np.intp), 1)
    consistent_l = ~invalid_l & (np.abs(back - disparity_l) <= 1.0)
    known_l = np.where(invalid_l, np.nan, disparity_l)
    target_r = np.clip(np.rint(columns + np.where(invalid_r, 0, disparity_r)), 0, size[0] - 1)
    back_r = np.take_along_axis(known_l, target_r.astype(np.intp), 1)
    consistent_r = ~invalid_r & (np.abs(back_r - disparity_r) <= 1.0)
    # The WLS map is dense and edge-aware; where the check failed it is a colour-guided
    # diffusion of the neighbours (dense=False leaves those pixels to the background fill).
    out_l = np.where(consistent_l | dense, filtered_l, np.nan).astype(np.float32)
    out_r = np.where(consistent_r, disparity_r, np.nan).astype(np.float32)
    if not np.isfinite(out_l).any():
        raise InputError("no pixel of the pair could be matched: not a usable stereo pair")
    if scale < 1:
        # Scaled at the matching size (a tenth of the pixels), then resampled.
        factor = np.float32(1.0 / scale)
        out_l = cv2.resize(out_l * factor, (width, height), interpolation=cv2.INTER_NEAREST)
        out_r = cv2.resize(out_r * factor, (width, height), interpolation=cv2.INTER_NEAREST)
    return StereoDisparity(
        out_l.astype(np.float32, copy=False), out_r.astype(np.float32, copy=False)
    )
