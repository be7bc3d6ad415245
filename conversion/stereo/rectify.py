"""Is a stereo pair rectified? Feature matches, vertical disparity, and a correction.

A pair is rectified when a scene point lies on the same row in both eyes; then all
disparity is horizontal and a per-row matcher (SGBM) works. :func:`check_rectification`
matches ORB features (Rublee et al. 2011) with Lowe's ratio test, fits an affine model of
the right eye's rows onto the left's (``y_L ≈ a·x_R + b·y_R + c``, RANSAC; x is left alone,
so the horizontal disparity, the depth cue, is kept) and reports the systematic vertical
disparity (the median row shift that model makes at the matches). Above
:data:`RECTIFIED_PX` the right image is warped by the model. A pair whose matches scatter
around the best row model by more than :data:`MAX_VERTICAL_PX` (per 1000 px of height),
that has too few matches (too little overlap), or whose matches put the right eye's points
*right* of the left's (eyes swapped) is refused.

Public API
----------
- :class:`RectificationReport`
- :func:`check_rectification` ``(left, right) -> RectificationReport``
- :data:`RECTIFIED_PX`, :data:`MAX_VERTICAL_PX`, :data:`MIN_MATCHES`

References
----------
E. Rublee et al., "ORB: an efficient alternative to SIFT or SURF", ICCV 2011;
D. Lowe, "Distinctive image features from scale-invariant keypoints", IJCV 2004 (§7.1,
the ratio test); M. Fischler, R. Bolles, "Random sample consensus", CACM 1981.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from lfd.errors import InputError

__all__ = ["MAX_VERTICAL_PX", "MIN_MATCHES", "RECTIFIED_PX", "RectificationReport",
           "check_rectification"]  # fmt: skip

#: Vertical disparity (pixels, median |dy| of the matches) a matcher tolerates as is.
RECTIFIED_PX: float = 1.0
#: Scatter of the matches around the best row model above which the pair is refused,
#: pixels (per 1000 px of image height): no row alignment makes them agree.
MAX_VERTICAL_PX: float = 3.0
#: Fewest good matches for a usable pair (fewer: too little overlap or texture).
MIN_MATCHES: int = 20
#: Matching runs on images at most this long side, pixels (speed; scaled back after).
MATCH_SIDE: int = 1024


@dataclass(frozen=True, slots=True)
class RectificationReport:
    """What :func:`check_rectification` measured.

    Attributes
    ----------
    right
        ``(H, W, 3)`` the right eye, row-aligned with the left (the input when no
        correction was needed).
    matches
        Good feature matches used.
    vertical_before, vertical_after
        Systematic vertical disparity, pixels: the median row shift the fitted affine
        row model makes at the matches, before and after correction (0 when corrected).
    corrected
        Whether the right eye was warped.
    disparity_range
        ``(low, high)`` horizontal disparity ``x_L − x_R`` of the matches (1st and 99th
        percentile, pixels): the search range for the matcher.
    """

    right: NDArray[np.uint8]
    matches: int
    vertical_before: float
    vertical_after: float
    corrected: bool
    disparity_range: tuple[float, float]

    def describe(self) -> str:
        """One line for the user."""
        fix = (f"corrected to {self.vertical_after:.2f} px" if self.corrected
               else "no correction needed")  # fmt: skip
        low, high = self.disparity_range
        return (f"stereo: {self.matches} matches, vertical disparity {self.vertical_before:.2f} px "
                f"({fix}), horizontal {low:.0f}..{high:.0f} px")  # fmt: skip


def _matches(
    left: NDArray[np.uint8], right: NDArray[np.uint8]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    import cv2

    height, width = left.shape[:2]
    scale = min(1.0, MATCH_SIDE / max(height, width))
    size = (max(1, round(width * scale)), max(1, round(height * scale)))
    grey = [cv2.cvtColor(cv2.resize(x, size, interpolation=cv2.INTER_AREA), cv2.COLOR_RGB2GRAY)
            for x in (left, right)]  # fmt: skip
    orb = cv2.ORB_create(nfeatures=3000, fastThreshold=10)
    found = [orb.detectAndCompute(g, None) for g in grey]
    (keys_l, desc_l), (keys_r, desc_r) = found
    if desc_l is None or desc_r is None or len(keys_l) < 2 or len(keys_r) < 2:
        return np.zeros((0, 2)), np.zeros((0, 2))
    pairs = cv2.BFMatcher(cv2.NORM_HAMMING).knnMatch(desc_l, desc_r, k=2)
    good = [p[0] for p in pairs if len(p) == 2 and p[0].distance < 0.75 * p[1].distance]
    points_l = np.array([keys_l[m.queryIdx].pt for m in good], np.float64).reshape(-1, 2)
    points_r = np.array([keys_r[m.trainIdx].pt for m in good], np.float64).reshape(-1, 2)
    return points_l / scale, points_r / scale


def check_rectification(left: NDArray[np.uint8], right: NDArray[np.uint8]) -> RectificationReport:
    """Measure (and if needed correct) the vertical disparity of a pair.

    Parameters
    ----------
    left, right
        ``(H, W, 3)`` uint8 RGB of the same size.

    Returns
    -------
    RectificationReport

    Raises
    ------
    InputError
        Too few matches (no overlap, no texture), vertical disparity that stays above
        :data:`MAX_VERTICAL_PX` (scaled to the height) after correction, or eyes swapped.
    """
    import cv2

    points_l, points_r = _matches(left, right)
    if len(points_l) < MIN_MATCHES:
        raise InputError(
            f"the two images share too little ({len(points_l)} feature matches, "
            f"{MIN_MATCHES} needed): not a usable stereo pair"
        )
    height, width = left.shape[:2]
    dy = points_r[:, 1] - points_l[:, 1]
    # Matches far off the median row offset are mismatches (repeated texture).
    spread = max(4.0, 0.02 * height)
    inliers = np.abs(dy - np.median(dy)) < spread
    points_l, points_r, dy = points_l[inliers], points_r[inliers], dy[inliers]
    if len(points_l) < MIN_MATCHES:
        raise InputError("too few consistent feature matches: not a usable stereo pair")
    # Keypoints are located to about a pixel at the matching scale, so single offsets are
    # noisy (2.5 px steps on a 2560 px photo matched at 1024): the *systematic* vertical
    # disparity is that of an affine row model y_L ≈ a·x_R + b·y_R + c fitted with RANSAC.
    tolerance = 1.5 * max(1.0, max(height, width) / MATCH_SIDE)
    design = np.column_stack([points_r[:, 0], points_r[:, 1], np.ones(len(points_r))])
    rng = np.random.default_rng(0)
    best, best_count = None, -1
    for _ in range(200):
        pick = rng.choice(len(points_r), 3, replace=False)
        try:
            coeffs = np.linalg.solve(design[pick], points_l[pick, 1])
        except np.linalg.LinAlgError:
            continue
        count = int(np.count_nonzero(np.abs(design @ coeffs - points_l[:, 1]) < tolerance))
        if count > best_count:
            best, best_count = coeffs, count
    if best is None:
        raise InputError("cannot fit a row alignment to the matches: not a usable stereo pair")
    keep = np.abs(design @ best - points_l[:, 1]) < tolerance
    best = np.linalg.lstsq(design[keep], points_l[keep, 1], rcond=None)[0]
    noise = float(np.median(np.abs(design[keep] @ best - points_l[keep, 1])))
    limit = MAX_VERTICAL_PX * max(1.0, height / 1000.0)
    if keep.sum() < MIN_MATCHES or noise > limit:
        raise InputError(
            f"the matches fit no row alignment (spread {noise:.1f} px, at most {limit:.1f}): "
            "the two images are not a usable stereo pair"
        )
    # How far the model moves each matched point's row: the systematic offset.
    before = float(np.median(np.abs(design @ best - points_r[:, 1])))
    corrected_right, after, corrected = right, before, False
    if before > RECTIFIED_PX:
        matrix = np.array([[1.0, 0.0, 0.0], best], np.float64)
        corrected_right = cv2.warpAffine(right, matrix, (width, height), flags=cv2.INTER_LINEAR,
                                         borderMode=cv2.BORDER_REPLICATE)  # fmt: skip
        after, corrected = 0.0, True
    dx = points_l[:, 0] - points_r[:, 0]
    # Repeated texture matches a whole period away (Middlebury Bowling1: −360 px among
    # 6..81 px): drop horizontal outliers by the median absolute deviation.
    centre = float(np.median(dx))
    deviation = 1.4826 * float(np.median(np.abs(dx - centre)))
    dx = dx[np.abs(dx - centre) <= max(5.0 * deviation, 0.05 * width)]
    low, high = (float(v) for v in np.percentile(dx, [1, 99]))
    if np.mean(dx < 0) > 0.95 and high < 0:
        raise InputError(
            "the eyes look swapped (the matched points lie further right in the right image "
            f"than in the left, disparity {low:.0f}..{high:.0f} px): give the files the other way round"
        )
    return RectificationReport(
        corrected_right, len(points_l), before, after, corrected, (low, high)
    )
