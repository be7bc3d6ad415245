"""The ``heuristic`` depth backend: an embedded rough guess that needs no model.

A picture of a scene usually has its subject near the centre in front of a background,
over a ground that comes closer towards the bottom. The guess combines:

1. a **ground-plane gradient**: inverse depth rising linearly from the top (far) to the
   bottom (near) of the picture;
2. a **centre-weighted foreground**: how unlike the picture's border colours each pixel
   is (Mahalanobis distance in CIELAB to the border pixels' colour distribution),
   weighted by a centred Gaussian, thresholded (Otsu) into a soft mask;
3. **edge snapping**: a guided filter with the picture as guide, so depth steps follow
   image edges.

It is a guess, not a measurement, and says so: ``is_guess=True`` and a warning in the
result. Use a given depth map or a depth model for real content.

Public API
----------
- :func:`estimate` ``(image, *, working_size=384) -> DepthEstimate``

References
----------
Guided filter: K. He, J. Sun, X. Tang, "Guided Image Filtering", TPAMI 2013
(``cv2.ximgproc.guidedFilter``).
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from conversion.depth import DepthEstimate

__all__ = ["GUESS_WARNING", "estimate"]

GUESS_WARNING = (
    "heuristic depth: a rough guess (centre-weighted foreground over a ground-plane "
    "gradient), not a measurement; give a depth map (--depth FILE), or fetch a depth "
    "model once for real depth: pip install 'lfd[ml]' && lfd models fetch depth-anything-v2-small"
)


def _guided(guide: NDArray[np.float32], source: NDArray[np.float32], radius: int) -> NDArray:
    eps = 1e-3
    ximgproc = getattr(cv2, "ximgproc", None)
    if ximgproc is not None:
        return ximgproc.guidedFilter(guide, source, radius, eps)
    # Grey guided filter (He et al. 2013, Algorithm 1) when opencv-contrib is absent.
    grey = guide.mean(axis=2) if guide.ndim == 3 else guide
    size = (2 * radius + 1, 2 * radius + 1)
    mean_i = cv2.blur(grey, size)
    mean_p = cv2.blur(source, size)
    cov = cv2.blur(grey * source, size) - mean_i * mean_p
    var = cv2.blur(grey * grey, size) - mean_i * mean_i
    a = cov / (var + eps)
    b = mean_p - a * mean_i
    return cv2.blur(a, size) * grey + cv2.blur(b, size)


def estimate(image: NDArray[np.uint8], *, working_size: int = 384) -> DepthEstimate:
    """Guess a relative inverse depth for a picture.

    Parameters
    ----------
    image
        ``(H, W, 3)`` uint8 RGB.
    working_size
        Longest side the guess is computed at, pixels (then resized to the picture).

    Returns
    -------
    DepthEstimate
        ``kind="inverse"`` in ``[0, 1]`` (1 = near), ``is_guess=True``, with
        :data:`GUESS_WARNING`.
    """
    height, width = image.shape[:2]
    scale = min(1.0, working_size / max(height, width))
    small_w, small_h = max(1, round(width * scale)), max(1, round(height * scale))
    small = cv2.resize(image, (small_w, small_h), interpolation=cv2.INTER_AREA)
    lab = cv2.cvtColor(small, cv2.COLOR_RGB2Lab).astype(np.float32)
    ys = (np.arange(small_h, dtype=np.float32) + 0.5) / small_h
    xs = (np.arange(small_w, dtype=np.float32) + 0.5) / small_w
    ground = np.repeat(ys[:, None], small_w, axis=1)

    border = max(1, round(0.06 * min(small_h, small_w)))
    ring = np.ones((small_h, small_w), dtype=bool)
    ring[border:-border, border:-border] = False
    samples = lab[ring].reshape(-1, 3)
    mean = samples.mean(axis=0)
    covariance = np.cov(samples, rowvar=False) + np.eye(3, dtype=np.float32) * 25.0
    offsets = lab.reshape(-1, 3) - mean
    distance = np.einsum("ij,jk,ik->i", offsets, np.linalg.inv(covariance), offsets)
    unlike = (1.0 - np.exp(-0.5 * distance / 9.0)).reshape(small_h, small_w)
    centre = np.exp(-0.5 * (((xs[None, :] - 0.5) / 0.3) ** 2 + ((ys[:, None] - 0.55) / 0.35) ** 2))
    score = (unlike * centre).astype(np.float32)
    if float(score.max()) > 1e-6:
        score8 = np.clip(score / score.max() * 255.0, 0, 255).astype(np.uint8)
        level, _ = cv2.threshold(score8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
        softness = 24.0
        foreground = 1.0 / (1.0 + np.exp(-(score8.astype(np.float32) - level) / softness))
    else:
        foreground = np.zeros_like(score)
    # Foreground stands in front of the ground behind it: lift it above the gradient.
    inverse = np.maximum(0.7 * ground, foreground * (0.55 + 0.45 * ground)).astype(np.float32)
    guide = small.astype(np.float32) / 255.0
    radius = max(2, round(0.02 * max(small_h, small_w)))
    inverse = _guided(guide, inverse, radius).astype(np.float32)
    inverse = cv2.resize(inverse, (width, height), interpolation=cv2.INTER_LINEAR)
    low, high = float(inverse.min()), float(inverse.max())
    inverse = (inverse - low) / (high - low) if high > low else np.zeros_like(inverse)
    return DepthEstimate(
        values=np.ascontiguousarray(inverse, dtype=np.float32),
        kind="inverse",
        valid=np.ones((height, width), dtype=bool),
        backend="heuristic",
        is_guess=True,
        warnings=(GUESS_WARNING,),
    )
