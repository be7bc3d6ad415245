"""Stereo pairs: loading, rectification check, disparity, views from both eyes.

Modules: :mod:`conversion.stereo.pairs` (two files, sbs/ou, MPO, Apple spatial HEIF),
:mod:`conversion.stereo.rectify` (feature matches, vertical disparity, correction or
refusal, swapped eyes), :mod:`conversion.stereo.disparity` (SGBM + WLS + left-right
check), :mod:`conversion.stereo.synthesis` (views between and beyond the eyes, holes
filled from the other eye first).

Public API
----------
- :func:`stereo_depth` ``(pair) -> StereoDepth``: the left eye's disparity and the right
  eye (rectified, with its own disparity), for :func:`conversion.pipeline.convert`.
- :class:`StereoDepth`, :class:`OtherEye`
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray

    from conversion.inputs import DepthMap
    from conversion.stereo.pairs import StereoPair

__all__ = ["OtherEye", "StereoDepth", "stereo_depth"]


@dataclass(frozen=True, slots=True)
class OtherEye:
    """The right eye of a pair, for :func:`conversion.pipeline.convert` to fill from.

    Attributes
    ----------
    image
        ``(H, W, 3)`` uint8 RGB, row-aligned with the left eye (same size).
    disparity
        ``(H, W)`` float32 ``x_L − x_R`` of the right eye's pixels, pixels at this size
        (right pixel ``x`` is seen in the left eye at ``x + d``); NaN where unknown.
    fill
        False renders the pair's geometry (views between and beyond the eyes) from the
        left eye's pixels alone: the measurement baseline for the fill.
    """

    image: NDArray[np.uint8]
    disparity: NDArray[np.float32]
    fill: bool = True


@dataclass(frozen=True, slots=True)
class StereoDepth:
    """What :func:`stereo_depth` found.

    Attributes
    ----------
    depth
        The left eye's disparity (``kind="disparity"``, pixels, larger = nearer).
    other_eye
        The right eye and its disparity.
    notes
        One-line notes for the user (rectification report, unmatched pixels).
    """

    depth: DepthMap
    other_eye: OtherEye
    notes: tuple[str, ...]


def stereo_depth(pair: StereoPair, *, match_side: int | None = None) -> StereoDepth:
    """Both eyes' disparities (pixels per baseline, larger = nearer) and notes.

    Parameters
    ----------
    pair
        The two eyes.
    match_side
        Longest side the matcher works at, pixels (default
        :data:`conversion.stereo.disparity.MATCH_SIDE`): a conversion passes its view size.

    Raises
    ------
    InputError
        An unusable pair (too little overlap, vertical disparity, swapped eyes).
    """
    import numpy as np

    from conversion.inputs import depth_from_array
    from conversion.stereo.disparity import MATCH_SIDE, stereo_disparity
    from conversion.stereo.rectify import check_rectification

    report = check_rectification(pair.left, pair.right)
    side = MATCH_SIDE if match_side is None else match_side
    disparity = stereo_disparity(pair.left, report.right, report.disparity_range, match_side=side)
    unknown = float(np.mean(~np.isfinite(disparity.left))) * 100
    notes = (
        f"depth: stereo disparity of {pair.source}",
        report.describe(),
        f"{unknown:.1f} % of left-eye pixels failed the left-right check (filled)",
    )
    depth = depth_from_array(disparity.left, "disparity", source=f"stereo {pair.source}")
    return StereoDepth(depth, OtherEye(report.right, disparity.right), notes)
