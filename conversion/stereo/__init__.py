"""Stereo pairs: loading, rectification check, disparity, views from both eyes.

Modules: :mod:`conversion.stereo.pairs` (two files, sbs/ou, MPO, Apple spatial HEIF),
:mod:`conversion.stereo.rectify` (feature matches, vertical disparity, correction or
refusal, swapped eyes), :mod:`conversion.stereo.disparity` (SGBM + WLS + left-right
check), :mod:`conversion.stereo.synthesis` (views between and beyond the eyes, holes
filled from the other eye first).

Public API
----------
- :func:`stereo_depth` ``(pair) -> (DepthMap, notes)``: the left eye's disparity, for
  :func:`conversion.pipeline.convert`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from conversion.inputs import DepthMap
    from conversion.stereo.pairs import StereoPair

__all__ = ["stereo_depth"]


def stereo_depth(pair: StereoPair) -> tuple[DepthMap, list[str]]:
    """The left eye's disparity (pixels per baseline, larger = nearer) and notes.

    Raises
    ------
    InputError
        An unusable pair (too little overlap, vertical disparity, swapped eyes).
    """
    import numpy as np

    from conversion.inputs import depth_from_array
    from conversion.stereo.disparity import stereo_disparity
    from conversion.stereo.rectify import check_rectification

    report = check_rectification(pair.left, pair.right)
    disparity = stereo_disparity(pair.left, report.right, report.disparity_range)
    unknown = float(np.mean(~np.isfinite(disparity.left))) * 100
    notes = [
        f"depth: stereo disparity of {pair.source}",
        report.describe(),
        f"{unknown:.1f} % of left-eye pixels failed the left-right check (filled)",
    ]
    return depth_from_array(disparity.left, "disparity", source=f"stereo {pair.source}"), notes
