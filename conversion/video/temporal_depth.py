"""Temporally consistent depth for video: flow tracking, scale/shift alignment, range EMA.

Per-frame depth (a monocular model, the heuristic, or a depth video that is itself
per-frame model output) is *affine-invariant inverse depth*: every frame has its own
unknown scale and shift, and the converter's normalisation range jumps whenever an
object enters or leaves. Both make the views breathe. Three steps remove that:

1. **Tracking** (:class:`FlowTracker`): OpenCV DIS optical flow both ways between the
   previous and the current frame at view resolution; the forward–backward test
   (:func:`conversion.metrics.occlusion_mask`, Lai et al. 2018) keeps the pixels that are
   static or tracked.
2. **Alignment** (:class:`DepthAligner`): the previous frame's aligned inverse depth is
   warped into the current frame along the flow, and the current frame's inverse depth is
   mapped onto it by a robust least-squares scale and shift on the tracked pixels
   (Huber IRLS, :func:`fit_scale_shift`), as Video Depth Anything aligns its overlapping
   windows (Chen et al. 2025, §3.3: scale and shift by least squares on the overlap).
   Tracked pixels are then blended with the warped previous value (``blend``), a
   recursive filter along the motion that removes per-pixel noise; pixels that stand
   still and keep their colour are filtered harder (``still_blend``): their depth
   should not change at all, and with zero flow nothing is resampled or smeared. Cuts start afresh;
   ``exact=True`` (``--exact-depth``, measured depth) turns all of this off.
3. **Range** (:class:`RangeSmoother`): the normalisation range (0.5/99.5 percentiles of
   the aligned inverse depth) is smoothed by an exponential moving average with decay
   0.75 and, over a look-ahead buffer of 30 frames, the same EMA run backwards from the
   newest frame (a zero-phase forward–backward filter, so a range change is anticipated
   instead of lagging). The decay and the buffer follow iw3's ``--ema-normalize``
   defaults (nagadomi/nunif, ``iw3``: ``--ema-decay 0.75``, ``--ema-buffer 30``); the
   forward–backward form is ours. It resets at scene cuts.

All maps are ``(H, W)`` float32 at the view (quilt tile) resolution; inverse depth is
unitless, larger = nearer, NaN unknown.

Public API
----------
- :func:`to_inverse` ``(values, kind) -> NDArray``
- :class:`Tracking`, :class:`FlowTracker` (``track(previous_rgb, rgb) -> Tracking``),
  :func:`warp_backward` ``(values, flow) -> NDArray``
- :func:`fit_scale_shift` ``(source, target, mask) -> (scale, shift, inliers)``
- :class:`DepthAligner` (``align(inverse, tracking) -> NDArray``, ``reset()``)
- :func:`depth_range` ``(inverse) -> (low, high)``
- :class:`RangeSmoother` (``push(low, high, cut)``, ``smoothed(index)``)
- :data:`EMA_DECAY`, :data:`LOOKAHEAD`

References
----------
S. Chen et al., "Video Depth Anything: Consistent Depth Estimation for Super-Long
Videos", CVPR 2025 (windowed scale/shift alignment). T. Kroeger et al., "Fast Optical Flow
using Dense Inverse Search", ECCV 2016. W.-S. Lai et al., "Learning Blind Video Temporal
Consistency", ECCV 2018 (forward–backward occlusion test). P. J. Huber, "Robust
Estimation of a Location Parameter", Ann. Math. Statist. 35(1), 1964 (Huber weights,
``k = 1.345``).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from conversion.video.smooth_alignment import SmoothCorrection, fit_smooth_correction
from lfd.errors import InputError

__all__ = [
    "CHANGE_TOLERANCE",
    "EMA_DECAY",
    "FLOW_PRESETS",
    "LOOKAHEAD",
    "SMOOTH_MEMORY",
    "DepthAligner",
    "FlowTracker",
    "RangeSmoother",
    "Tracking",
    "depth_range",
    "disagreement",
    "fit_scale_shift",
    "to_inverse",
    "warp_backward",
]

#: EMA decay of the normalisation range, per frame (iw3's default).
EMA_DECAY = 0.75

#: Look-ahead buffer, frames (iw3's default EMA buffer).
LOOKAHEAD = 30

#: Huber's tuning constant (95 % efficiency under Gaussian noise).
HUBER_K = 1.345

#: Fewest tracked pixels an alignment is fitted on.
MIN_TRACKED = 64


def to_inverse(values: NDArray[np.floating], kind: str) -> NDArray[np.float32]:
    """Depth of any kind as inverse depth (larger = nearer, NaN unknown).

    ``metric`` becomes ``1/Z`` (non-positive Z unknown); ``inverse`` and ``disparity``
    already are (disparity is ``f·b/Z``, inverse depth up to scale).
    """
    array = np.asarray(values, dtype=np.float32)
    if kind == "metric":
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(array > 0, 1.0 / array, np.nan).astype(np.float32)
    if kind in ("inverse", "disparity"):
        return np.where(np.isfinite(array), array, np.nan).astype(np.float32)
    raise InputError(f"unknown depth kind {kind!r} (valid: inverse, metric, disparity)")


@dataclass(frozen=True, slots=True)
class Tracking:
    """Motion between the previous frame and the current one.

    Attributes
    ----------
    backward
        ``(H, W, 2)`` float32 flow from the current frame to the previous one: the
        current pixel ``x`` was at ``x + backward(x)``.
    trusted
        ``(H, W)`` bool: pixels of the current frame that pass the forward–backward test
        (static or tracked).
    static
        True when the two frames are the same picture (no flow was computed).
    still
        ``(H, W)`` bool: trusted pixels that stand still and keep their colour (flow under
        :data:`STILL_FLOW_PX` and grey change under :data:`STILL_GREY` levels); None:
        not computed.
    """

    backward: NDArray[np.float32]
    trusted: NDArray[np.bool_]
    static: bool = False
    still: NDArray[np.bool_] | None = None


#: A frame is the same picture as the previous one when the mean absolute difference is
#: below this (levels of 255) and the 99th percentile below :data:`STATIC_P99`.
STATIC_MEAN = 0.5
STATIC_P99 = 3.0


#: A pixel stands still when its flow is under this (px, each axis) ...
STILL_FLOW_PX = 0.5
#: ... and its grey level (3×3 mean) changed by at most this (levels of 255).
STILL_GREY = 3.0

#: Weight of the current frame's depth on still pixels (:class:`DepthAligner`): a slow
#: filter, since a still pixel's depth changes only when the estimate does (the
#: heuristic's foreground mask moves with the subject and flickers on still background).
STILL_BLEND = 0.1

#: Share of the smooth correction (:mod:`conversion.video.smooth_alignment`) applied per
#: frame: the smooth part of the depth becomes an EMA along the motion with this decay, so a
#: real depth change follows with a lag of about ``m / (1 − m)`` ≈ 6 frames (0.23 s at 25
#: fps). Measured (docs/benchmarks.md, Video conversion, session 6): 1 holds a depth still
#: for the whole shot (steadiest outer views, but an approaching object's depth error grows
#: past per-frame conversion's), 0.75 follows fastest; 0.85 keeps both within the targets.
SMOOTH_MEMORY = 0.85

#: Change between frames, as a fraction of the depth range, that the guided temporal filter
#: (:class:`DepthAligner`) treats as estimation noise; twice this is structure.
CHANGE_TOLERANCE = 0.05

#: DIS presets by name (OpenCV).
FLOW_PRESETS: dict[str, int] = {
    "ultrafast": cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST,
    "fast": cv2.DISOPTICAL_FLOW_PRESET_FAST,
    "medium": cv2.DISOPTICAL_FLOW_PRESET_MEDIUM,
}


class FlowTracker:
    """DIS optical flow (OpenCV, ``preset``) with the forward–backward trust test.

    Parameters
    ----------
    preset
        ``"ultrafast"``, ``"fast"`` (default; ~4 ms for 420×560 on one core) or
        ``"medium"``.
    """

    def __init__(self, preset: str = "fast") -> None:
        if preset not in FLOW_PRESETS:
            raise InputError(f"unknown flow preset {preset!r} (valid: {', '.join(FLOW_PRESETS)})")
        self._dis = cv2.DISOpticalFlow_create(FLOW_PRESETS[preset])

    def track(self, previous: NDArray[np.uint8], current: NDArray[np.uint8]) -> Tracking:
        """Flow from ``current`` back to ``previous`` and the pixels it can be trusted on.

        Parameters
        ----------
        previous, current
            ``(H, W, 3)`` uint8 RGB frames of the same size.

        Returns
        -------
        Tracking
        """
        from conversion.metrics import occlusion_mask

        if previous.shape != current.shape:
            raise InputError(f"frames differ in size: {previous.shape} and {current.shape}")
        difference = cv2.absdiff(previous, current)
        if (
            float(difference.mean()) < STATIC_MEAN
            and float(np.percentile(difference, 99)) <= STATIC_P99
        ):
            height, width = current.shape[:2]
            return Tracking(
                np.zeros((height, width, 2), np.float32), np.ones((height, width), bool), True
            )
        grey_previous = cv2.cvtColor(previous, cv2.COLOR_RGB2GRAY)
        grey_current = cv2.cvtColor(current, cv2.COLOR_RGB2GRAY)
        backward = self._dis.calc(grey_current, grey_previous, None)
        forward = self._dis.calc(grey_previous, grey_current, None)
        trusted = ~occlusion_mask(backward, forward)
        change = cv2.blur(cv2.absdiff(grey_current, grey_previous), (3, 3))
        still = trusted & (np.abs(backward).max(axis=2) < STILL_FLOW_PX) & (change <= STILL_GREY)
        return Tracking(backward, trusted, still=still)


def warp_backward(values: NDArray[np.floating], flow: NDArray[np.float32]) -> NDArray[np.float32]:
    """Sample ``values`` (previous frame) at ``x + flow(x)``: the previous map in the current frame.

    Bilinear, borders replicated; ``values`` may be ``(H, W)`` or ``(H, W, C)``.
    """
    height, width = flow.shape[:2]
    grid_x, grid_y = np.meshgrid(
        np.arange(width, dtype=np.float32), np.arange(height, dtype=np.float32)
    )
    return cv2.remap(
        np.asarray(values, dtype=np.float32),
        grid_x + flow[..., 0],
        grid_y + flow[..., 1],
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    )


def fit_scale_shift(
    source: NDArray[np.floating],
    target: NDArray[np.floating],
    mask: NDArray[np.bool_],
    *,
    iterations: int = 6,
    max_samples: int = 20000,
) -> tuple[float, float, float]:
    """Robust least-squares ``scale, shift`` with ``scale·source + shift ≈ target``.

    Iteratively reweighted least squares with Huber weights (``k = 1.345·σ``, ``σ`` from
    the median absolute residual, Huber 1964) on the masked, finite pixels (a regular
    subsample of at most ``max_samples``).

    Parameters
    ----------
    source, target
        ``(H, W)`` maps.
    mask
        ``(H, W)`` bool: the pixels to fit on.
    iterations
        IRLS rounds.
    max_samples
        Pixels used at most.

    Returns
    -------
    tuple
        ``(scale, shift, inlier_fraction)``; ``(1, 0, 0)`` when there are fewer than
        :data:`MIN_TRACKED` usable pixels or the source is constant there.
    """
    a = np.asarray(source, dtype=np.float64)
    b = np.asarray(target, dtype=np.float64)
    keep = mask & np.isfinite(a) & np.isfinite(b)
    a, b = a[keep], b[keep]
    if a.size > max_samples:
        step = int(np.ceil(a.size / max_samples))
        a, b = a[::step], b[::step]
    if a.size < MIN_TRACKED or float(np.ptp(a)) <= 1e-9 * max(1.0, float(np.abs(a).max())):
        return 1.0, 0.0, 0.0
    weights = np.ones_like(a)
    scale, shift = 1.0, 0.0
    inliers = np.ones(a.shape, bool)
    for _ in range(iterations):
        w_sum = weights.sum()
        mean_a, mean_b = (weights * a).sum() / w_sum, (weights * b).sum() / w_sum
        da = a - mean_a
        variance = (weights * da * da).sum()
        if variance <= 0:
            break
        scale = float((weights * da * (b - mean_b)).sum() / variance)
        shift = float(mean_b - scale * mean_a)
        residual = np.abs(scale * a + shift - b)
        sigma = 1.4826 * float(np.median(residual))
        if sigma <= 0:
            inliers = residual <= 1e-12
            break
        threshold = HUBER_K * sigma
        inliers = residual <= threshold
        weights = np.where(inliers, 1.0, threshold / np.maximum(residual, 1e-300))
    return scale, shift, float(inliers.mean())


class DepthAligner:
    """Aligns each frame's inverse depth to the previous aligned one (streaming).

    Three stages, each only as rich as the data needs:

    1. a robust global scale and shift (:func:`fit_scale_shift`);
    2. a **smooth correction** (:func:`conversion.video.smooth_alignment.fit_smooth_correction`:
       a depth curve plus a coarse field), fitted on the tracked pixels and used only when
       it removes at least 15 % of what the scale and shift leave (per-frame estimators'
       gamma and low-frequency error fields; exact depth never earns it). A share
       ``smooth_memory`` of it is applied, so the smooth part of the depth is an EMA along
       the motion instead of a fresh estimate each frame;
    3. optionally (``blend`` < 1) a **guided per-pixel temporal filter** with the previous
       frame's depth warped by the flow: only on tracked pixels whose depth changed little
       (a change up to ``change_tolerance`` of the range is estimation noise; twice that is
       structure, with a linear ramp between) and away from depth edges (a 3×3 span over
       ``2·change_tolerance`` of the range keeps the current depth), so a depth edge never
       lags behind the picture's edge. Off by default since session 6: with stage 2 it
       cost the outer views more own-flow warp error than it removed (measured,
       docs/benchmarks.md).

    Parameters
    ----------
    exact
        Measured depth: pass it through unchanged (``--exact-depth``).
    blend
        Weight of the current frame on tracked pixels in stage 3 (1 = no per-pixel filter,
        the default; session 5's filter was 0.5).
    still_blend
        The same on still pixels (:attr:`Tracking.still`; None: ``blend``; session 5 used
        :data:`STILL_BLEND`). These are not resampled (their flow is zero), so a strong
        filter there smears nothing.
    smooth_memory
        Share of stage 2's correction applied, in [0, 1] (None: :data:`SMOOTH_MEMORY`;
        0 turns stage 2 off, 1 holds the smooth part for the whole shot).
    min_inliers
        Below this inlier fraction the fit is not trusted and the frame starts afresh.
    change_tolerance
        Fraction of the depth range (its 0.5–99.5 percentiles) below which a change
        between frames is filtered (None: :data:`CHANGE_TOLERANCE`).
    guided
        False: every tracked pixel is filtered, edges and large changes too (the filter
        of session 4; outer views' own-flow warp error +30 % on exact depth, measured).
    """

    def __init__(
        self,
        *,
        exact: bool = False,
        blend: float = 1.0,
        still_blend: float | None = None,
        min_inliers: float = 0.3,
        change_tolerance: float | None = None,
        guided: bool = True,
        smooth_memory: float | None = None,
    ):
        smooth_memory = SMOOTH_MEMORY if smooth_memory is None else float(smooth_memory)
        if not 0 <= smooth_memory <= 1:
            raise InputError(f"smooth memory must be in [0, 1], not {smooth_memory!r}")
        still_blend = blend if still_blend is None else still_blend
        if not 0 < blend <= 1 or not 0 < still_blend <= 1:
            raise InputError(f"blend must be in (0, 1], not {blend!r} / {still_blend!r}")
        tolerance = CHANGE_TOLERANCE if change_tolerance is None else float(change_tolerance)
        if not 0 < tolerance < 1:
            raise InputError(f"change tolerance must be in (0, 1), not {change_tolerance!r}")
        self.exact = bool(exact)
        self.blend = float(blend)
        self.still_blend = float(still_blend)
        self.min_inliers = float(min_inliers)
        self.change_tolerance = tolerance if guided else None
        self.smooth_memory = float(smooth_memory)
        self._previous: NDArray[np.float32] | None = None
        #: The last :class:`~conversion.video.smooth_alignment.SmoothCorrection` (None: none).
        self.last_correction: SmoothCorrection | None = None
        #: ``(scale, shift, inliers)`` of the last fit (``None`` after a reset).
        self.last_fit: tuple[float, float, float] | None = None
        #: :func:`disagreement` of the last fitted frame with the previous one (None: none).
        self.last_disagreement: float | None = None

    @property
    def previous(self) -> NDArray[np.float32] | None:
        """The last aligned inverse depth (None after a reset, and with ``exact``)."""
        return self._previous

    def reset(self) -> None:
        """Forget the previous frame (at a scene cut)."""
        self._previous = None
        self.last_fit = None
        self.last_disagreement = None
        self.last_correction = None

    def blend_weights(
        self, aligned: NDArray[np.float32], warped: NDArray[np.float32], tracking: Tracking
    ) -> NDArray[np.float32]:
        """Weight of the current frame per pixel (1 = the current depth alone).

        Parameters
        ----------
        aligned
            ``(H, W)`` the current depth after the scale and shift.
        warped
            ``(H, W)`` the previous aligned depth warped into the current frame.
        tracking
            The flow's trusted and still pixels.

        Returns
        -------
        NDArray[np.float32]
            ``(H, W)`` in ``[blend or still_blend, 1]``; 1 off the trusted pixels.
        """
        weight = np.full(aligned.shape, self.blend, np.float32)
        if tracking.still is not None:
            weight[tracking.still] = self.still_blend
        if self.change_tolerance is not None:
            finite = aligned[np.isfinite(aligned)]
            low, high = np.percentile(finite, [0.5, 99.5]) if finite.size else (0.0, 0.0)
            step = self.change_tolerance * max(float(high - low), 1e-12)
            with np.errstate(invalid="ignore"):
                ramp = np.clip(np.abs(aligned - warped) / step - 1.0, 0.0, 1.0)
            ramp = np.nan_to_num(ramp, nan=1.0).astype(np.float32)
            weight += (1.0 - weight) * ramp
            kernel = np.ones((3, 3), np.uint8)
            filled = np.nan_to_num(aligned, nan=float(low)).astype(np.float32)
            spread = cv2.dilate(filled, kernel) - cv2.erode(filled, kernel)
            weight[spread > 2.0 * step] = 1.0
        weight[~(tracking.trusted & np.isfinite(warped) & np.isfinite(aligned))] = 1.0
        return weight

    def align(self, inverse: NDArray[np.float32], tracking: Tracking | None) -> NDArray[np.float32]:
        """The current frame's inverse depth in the previous frames' scale.

        Parameters
        ----------
        inverse
            ``(H, W)`` float32 inverse depth of the current frame (NaN unknown).
        tracking
            Motion from the previous frame (None: first frame of a shot).

        Returns
        -------
        NDArray[np.float32]
            ``(H, W)``.
        """
        current = np.asarray(inverse, dtype=np.float32)
        if self.exact:
            return current
        previous = self._previous
        if tracking is None or previous is None or previous.shape != current.shape:
            self.last_fit = None
            self._previous = current
            return current
        if tracking.static:
            # The same picture: its depth is the previous one (estimation noise dropped).
            self.last_fit = (1.0, 0.0, 1.0)
            return previous
        warped = warp_backward(previous, tracking.backward)
        scale, shift, inliers = fit_scale_shift(current, warped, tracking.trusted)
        if inliers < self.min_inliers or not scale > 0:
            self.last_fit = None
            self._previous = current
            return current
        self.last_fit = (scale, shift, inliers)
        aligned = (scale * current + shift).astype(np.float32)
        # The estimate's own consistency (before the smooth correction hides part of it):
        # the converter keeps no fill memory for a shot whose depth contradicts itself.
        self.last_disagreement = disagreement(aligned, warped, tracking.trusted)
        self.last_correction = None
        if self.smooth_memory > 0:
            correction = fit_smooth_correction(aligned, warped, tracking.trusted)
            self.last_correction = correction
            if correction.accepted:
                aligned += np.float32(self.smooth_memory) * correction.field
        weight = self.blend_weights(aligned, warped, tracking)
        both = weight < 1.0
        aligned[both] = weight[both] * aligned[both] + (1.0 - weight[both]) * warped[both]
        self._previous = aligned
        return aligned


def disagreement(
    current: NDArray[np.float32], warped: NDArray[np.float32], trusted: NDArray[np.bool_]
) -> float:
    """How far two frames' depths disagree where the flow tracks: a fraction of the range.

    The median of ``|current − warped|`` over the trusted, finite pixels, divided by the
    current depth's range (0.5–99.5 percentiles). Exact depth of a rigid scene gives about
    the resampling error (< 0.5 %); a per-frame monocular estimate a few per cent.

    Parameters
    ----------
    current, warped
        ``(H, W)`` the current depth (aligned) and the previous one warped by the flow.
    trusted
        ``(H, W)`` bool: the pixels the flow tracks.

    Returns
    -------
    float
        NaN when fewer than :data:`MIN_TRACKED` pixels are usable.
    """
    keep = trusted & np.isfinite(current) & np.isfinite(warped)
    if int(keep.sum()) < MIN_TRACKED:
        return float("nan")
    low, high = np.percentile(current[keep], [0.5, 99.5])
    spread = max(float(high - low), 1e-12)
    return float(np.median(np.abs(current[keep] - warped[keep]))) / spread


def depth_range(inverse: NDArray[np.float32]) -> tuple[float, float]:
    """The 0.5 and 99.5 percentiles of the known values (the still converter's range)."""
    known = inverse[np.isfinite(inverse)]
    if known.size == 0:
        raise InputError("the depth map has no known value")
    low, high = np.percentile(known, [0.5, 99.5])
    return float(low), float(high)


class RangeSmoother:
    """Forward–backward EMA of the normalisation range over a look-ahead buffer.

    Frames are pushed in order with :meth:`push` (their raw range and whether they start
    a shot); :meth:`smoothed` gives the range for a pushed frame, using every later frame
    of the same shot that has been pushed (at most ``lookahead``). Only the last
    ``lookahead + 1`` frames are kept.

    Parameters
    ----------
    decay
        EMA decay per frame.
    lookahead
        Look-ahead buffer, frames.
    """

    def __init__(self, decay: float = EMA_DECAY, lookahead: int = LOOKAHEAD) -> None:
        if not 0 <= decay < 1 or lookahead < 0:
            raise InputError("decay must be in [0, 1) and the look-ahead ≥ 0")
        self.decay = float(decay)
        self.lookahead = int(lookahead)
        self._first = 0
        self._forward: list[tuple[float, float]] = []
        self._starts: list[bool] = []

    def push(self, low: float, high: float, cut: bool) -> int:
        """Add the next frame's raw range; returns its index."""
        if self._forward and not cut:
            previous_low, previous_high = self._forward[-1]
            low = self.decay * previous_low + (1.0 - self.decay) * low
            high = self.decay * previous_high + (1.0 - self.decay) * high
        self._forward.append((low, high))
        self._starts.append(bool(cut) or len(self._starts) + self._first == 0)
        excess = len(self._forward) - (self.lookahead + 1)
        if excess > 0:
            del self._forward[:excess], self._starts[:excess]
            self._first += excess
        return self._first + len(self._forward) - 1

    def smoothed(self, index: int) -> tuple[float, float]:
        """The range for frame ``index`` (pushed, and among the last ``lookahead + 1``)."""
        position = index - self._first
        if not 0 <= position < len(self._forward):
            raise InputError(f"frame {index} is not in the look-ahead buffer")
        end = position
        while end + 1 < len(self._forward) and not self._starts[end + 1]:
            end += 1
        low, high = self._forward[end]
        for k in range(end - 1, position - 1, -1):
            low = self.decay * low + (1.0 - self.decay) * self._forward[k][0]
            high = self.decay * high + (1.0 - self.decay) * self._forward[k][1]
        return low, high
