"""Classical scene-cut detection for a stream of frames (no model).

A cut is where the temporal state of the converter (aligned depth, normalisation range,
background memory) must start again. Each frame is reduced to a small grey thumbnail
and compared with the last frame that had content by two measures:

- **histogram distance**: the Bhattacharyya distance (OpenCV ``HISTCMP_BHATTACHARYYA``)
  between 32-bin luma histograms *after dividing the luma by its mean*, so a change of
  brightness (a fade) moves the histogram little while a new scene moves it a lot;
- **structure**: one minus the zero-mean normalised cross-correlation of the
  thumbnails (invariant to gain and offset, so again blind to fades).

A frame is a cut when either measure passes its threshold *and* the score is
``ratio`` times above the median of the recent scores (fast motion raises the baseline;
PySceneDetect's adaptive detector uses the same idea).

**Fades.** A frame whose thumbnail is nearly flat or nearly black (mean luma < 10 or
standard deviation < 3 levels of 255) is *blank*: it is neither compared nor
remembered. The first frame with content after blank ones is compared with the last
frame with content before them, so a fade to black and back in the same scene is no
cut, and a fade out of one scene into another is exactly one cut, never a storm.

Public API
----------
- :class:`CutDecision`, :class:`SceneCutDetector` (``update(rgb) -> CutDecision``)
- :func:`detect_cuts` ``(frames) -> list[int]``

References
----------
A. Hanjalic, "Shot-boundary detection: unraveled and resolved?", IEEE TCSVT 12(2), 2002
(histogram differences with adaptive thresholds); PySceneDetect ``AdaptiveDetector``
(a rolling-average ratio; idea only).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from lfd.errors import InputError

__all__ = ["CutDecision", "SceneCutDetector", "detect_cuts"]

#: Thumbnail width, pixels (height follows the aspect ratio).
THUMBNAIL_WIDTH = 64

#: Below this mean luma (of 255) a frame is blank.
BLANK_MEAN = 10.0

#: Below this luma standard deviation (of 255) a frame is blank (flat).
BLANK_STD = 3.0


@dataclass(frozen=True, slots=True)
class CutDecision:
    """What the detector says about one frame.

    Attributes
    ----------
    cut
        True when this frame starts a new shot (the first frame with content is one).
    blank
        True for a nearly black or flat frame (kept in the current shot).
    histogram
        Bhattacharyya distance in [0, 1] to the last frame with content (0 if none).
    structure
        ``1 − NCC`` in [0, 2] to the last frame with content (0 if none).
    """

    cut: bool
    blank: bool
    histogram: float
    structure: float


class SceneCutDetector:
    """Streaming cut detector: feed frames in order with :meth:`update`.

    Parameters
    ----------
    histogram_threshold
        Bhattacharyya distance above which a frame may be a cut.
    structure_threshold
        ``1 − NCC`` above which a frame may be a cut.
    ratio
        The score (the larger of the two, each divided by its threshold) must also be this
        many times the median of the last ``history`` scores.
    history
        Scores remembered for the adaptive test.
    """

    def __init__(
        self,
        *,
        histogram_threshold: float = 0.35,
        structure_threshold: float = 0.7,
        ratio: float = 3.0,
        history: int = 8,
    ) -> None:
        if not (0 < histogram_threshold <= 1 and 0 < structure_threshold <= 2 and ratio >= 1):
            raise InputError("cut thresholds must be in (0, 1] and (0, 2], ratio ≥ 1")
        self.histogram_threshold = float(histogram_threshold)
        self.structure_threshold = float(structure_threshold)
        self.ratio = float(ratio)
        self._scores: deque[float] = deque(maxlen=int(history))
        self._last: tuple[NDArray[np.float32], NDArray[np.float32]] | None = None

    def reset(self) -> None:
        """Forget everything (the next frame with content is a cut)."""
        self._scores.clear()
        self._last = None

    @staticmethod
    def _signature(rgb: NDArray[np.uint8]) -> tuple[NDArray[np.float32], float, float]:
        array = np.asarray(rgb)
        if array.ndim != 3 or array.shape[2] != 3 or array.dtype != np.uint8:
            raise InputError(f"frames must be (H, W, 3) uint8, not {array.dtype} {array.shape}")
        height, width = array.shape[:2]
        size = (THUMBNAIL_WIDTH, max(1, round(THUMBNAIL_WIDTH * height / width)))
        grey = cv2.cvtColor(
            cv2.resize(array, size, interpolation=cv2.INTER_AREA), cv2.COLOR_RGB2GRAY
        )
        thumb = grey.astype(np.float32)
        return thumb, float(thumb.mean()), float(thumb.std())

    def update(self, rgb: NDArray[np.uint8]) -> CutDecision:
        """Classify the next frame.

        Parameters
        ----------
        rgb
            ``(H, W, 3)`` uint8.

        Returns
        -------
        CutDecision
        """
        thumb, mean, std = self._signature(rgb)
        if mean < BLANK_MEAN or std < BLANK_STD:
            return CutDecision(cut=False, blank=True, histogram=0.0, structure=0.0)
        # Gain-invariant histogram: luma divided by its mean, 0..4 × mean in 32 bins.
        scaled = np.clip(thumb * (64.0 / mean), 0, 255).astype(np.float32)
        histogram = cv2.calcHist([scaled], [0], None, [32], [0, 256])
        histogram /= max(float(histogram.sum()), 1.0)
        centred = (thumb - mean) / std
        previous, self._last = self._last, (histogram, centred)
        if previous is None:
            return CutDecision(cut=True, blank=False, histogram=0.0, structure=0.0)
        distance = float(cv2.compareHist(previous[0], histogram, cv2.HISTCMP_BHATTACHARYYA))
        structure = 1.0 - float((previous[1] * centred).mean())
        score = max(distance / self.histogram_threshold, structure / self.structure_threshold)
        baseline = float(np.median(self._scores)) if self._scores else 0.0
        cut = score > 1.0 and score > self.ratio * baseline
        if not cut:
            # Cut scores stay out of the baseline, so cuts every few frames are all found.
            self._scores.append(score)
        return CutDecision(
            cut=cut,
            blank=False,
            histogram=distance if math.isfinite(distance) else 1.0,
            structure=structure,
        )


def detect_cuts(frames: Iterable[NDArray[np.uint8]], **options: float) -> list[int]:
    """Indices of the frames that start a new shot (frame 0 included when it has content).

    Parameters
    ----------
    frames
        ``(H, W, 3)`` uint8 frames in order.
    **options
        :class:`SceneCutDetector` options.

    Returns
    -------
    list[int]
    """
    detector = SceneCutDetector(**options)  # type: ignore[arg-type]
    return [index for index, frame in enumerate(frames) if detector.update(frame).cut]
