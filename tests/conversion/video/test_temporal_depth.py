"""Temporal depth: robust scale/shift, range EMA against plain references, alignment."""

from __future__ import annotations

import numpy as np
import pytest

from conversion.video.temporal_depth import (
    DepthAligner,
    FlowTracker,
    RangeSmoother,
    Tracking,
    depth_range,
    disagreement,
    fit_scale_shift,
    to_inverse,
    warp_backward,
)
from lfd.errors import InputError


@pytest.mark.parametrize("seed", range(5))
def test_scale_shift_survives_outliers_like_a_fit_on_the_inliers(seed: int) -> None:
    rng = np.random.default_rng(seed)
    source = rng.uniform(0.0, 1.0, (40, 50))
    scale, shift = rng.uniform(0.3, 3.0), rng.uniform(-1.0, 1.0)
    target = scale * source + shift + rng.normal(0, 0.002, source.shape)
    outliers = rng.random(source.shape) < 0.2
    target[outliers] += rng.uniform(-3, 3, int(outliers.sum()))
    mask = rng.random(source.shape) < 0.9
    fitted_scale, fitted_shift, inliers = fit_scale_shift(source, target, mask)
    # Plain reference: ordinary least squares on the true inliers only.
    keep = mask & ~outliers
    reference_scale, reference_shift = np.polyfit(source[keep], target[keep], 1)
    assert fitted_scale == pytest.approx(reference_scale, abs=5e-3)
    assert fitted_shift == pytest.approx(reference_shift, abs=5e-3)
    assert 0.6 < inliers < 0.95


def test_scale_shift_without_enough_pixels_is_the_identity() -> None:
    source = np.ones((10, 10))
    assert fit_scale_shift(source, 2 * source, np.ones((10, 10), bool)) == (1.0, 0.0, 0.0)
    assert fit_scale_shift(np.arange(100.0).reshape(10, 10), source, np.zeros((10, 10), bool))[
        2
    ] == pytest.approx(0.0)


def _reference_smoothing(raw: np.ndarray, cuts: np.ndarray, decay: float, ahead: int) -> np.ndarray:
    """Forward EMA reset at cuts, then for each frame the EMA run back from ``ahead`` later."""
    forward = raw.copy()
    for k in range(1, len(raw)):
        if not cuts[k]:
            forward[k] = decay * forward[k - 1] + (1 - decay) * raw[k]
    out = np.empty_like(raw)
    for t in range(len(raw)):
        end = t
        while end + 1 < len(raw) and end + 1 <= t + ahead and not cuts[end + 1]:
            end += 1
        value = forward[end]
        for k in range(end - 1, t - 1, -1):
            value = decay * value + (1 - decay) * forward[k]
        out[t] = value
    return out


@pytest.mark.parametrize("seed", range(4))
def test_range_smoother_equals_the_plain_reference(seed: int) -> None:
    rng = np.random.default_rng(seed)
    count, ahead = 60, 7
    raw = np.sort(rng.uniform(0, 10, (count, 2)), axis=1)
    cuts = rng.random(count) < 0.1
    cuts[0] = True
    expected = _reference_smoothing(raw, cuts, 0.75, ahead)
    smoother = RangeSmoother(0.75, ahead)
    got = np.empty_like(raw)
    for k in range(count):
        smoother.push(raw[k, 0], raw[k, 1], bool(cuts[k]))
        if k >= ahead:
            got[k - ahead] = smoother.smoothed(k - ahead)
    for t in range(count - ahead, count):
        got[t] = smoother.smoothed(t)
    np.testing.assert_allclose(got, expected, rtol=1e-12)
    with pytest.raises(InputError, match="look-ahead"):
        smoother.smoothed(0)  # long gone: only a window is kept


def test_smoothed_range_reacts_before_a_jump_and_stops_at_a_cut() -> None:
    smoother = RangeSmoother(0.75, 10)
    for k in range(20):
        smoother.push(0.0, 1.0 if k < 10 else 2.0, cut=k == 15)
    before = smoother.smoothed(9)[1]
    assert 1.0 < before < 2.0  # the look-ahead anticipates the change
    assert smoother.smoothed(15)[1] == pytest.approx(2.0)  # a new shot starts clean


def test_warp_backward_equals_a_plain_bilinear_lookup() -> None:
    rng = np.random.default_rng(1)
    values = rng.random((12, 15)).astype(np.float32)
    flow = rng.uniform(-3, 3, (12, 15, 2)).astype(np.float32)
    got = warp_backward(values, flow)
    for y, x in [(0, 0), (5, 7), (11, 14), (3, 12)]:
        sx = min(max(x + flow[y, x, 0], 0), 14)
        sy = min(max(y + flow[y, x, 1], 0), 11)
        x0, y0 = int(np.floor(sx)), int(np.floor(sy))
        x1, y1 = min(x0 + 1, 14), min(y0 + 1, 11)
        fx, fy = sx - x0, sy - y0
        expected = (
            values[y0, x0] * (1 - fx) * (1 - fy)
            + values[y0, x1] * fx * (1 - fy)
            + values[y1, x0] * (1 - fx) * fy
            + values[y1, x1] * fx * fy
        )
        assert got[y, x] == pytest.approx(expected, abs=2e-3)


def test_to_inverse_and_range() -> None:
    inverse = to_inverse(np.array([[2.0, 0.0], [4.0, np.inf]]), "metric")
    assert inverse[0, 0] == pytest.approx(0.5) and np.isnan(inverse[0, 1])
    assert np.isnan(inverse[1, 1]) or inverse[1, 1] == 0.0
    with pytest.raises(InputError, match="kind"):
        to_inverse(np.ones((2, 2)), "sideways")
    with pytest.raises(InputError, match="no known"):
        depth_range(np.full((3, 3), np.nan, np.float32))


def test_a_held_frame_is_static_and_keeps_its_depth(
    scene_frames: tuple[np.ndarray, np.ndarray],
) -> None:
    rgb = scene_frames[0]
    tracker = FlowTracker()
    tracking = tracker.track(rgb[3], rgb[3].copy())
    assert tracking.static and tracking.trusted.all()
    aligner = DepthAligner()
    first = to_inverse(scene_frames[1][3], "metric")
    aligner.align(first, None)
    noisy = first * 1.3 + 0.2
    np.testing.assert_array_equal(aligner.align(noisy, tracking), first)


def test_alignment_removes_per_frame_scale_and_shift(
    scene_frames: tuple[np.ndarray, np.ndarray],
) -> None:
    rgb, z = scene_frames
    rng = np.random.default_rng(7)
    tracker = FlowTracker()
    aligner = DepthAligner(blend=1.0)
    scales = rng.uniform(0.5, 2.0, len(rgb))
    shifts = rng.uniform(-1.0, 1.0, len(rgb))
    raw_errors, aligned_errors = [], []
    for k in range(len(rgb)):
        truth = to_inverse(z[k], "metric")
        tracking = None if k == 0 else tracker.track(rgb[k - 1], rgb[k])
        aligned = aligner.align(truth * scales[k] + shifts[k], tracking)
        # Every frame lands in the first frame's scale: aligned = s0·truth + t0.
        slope = np.polyfit(truth.ravel(), aligned.ravel(), 1)[0]
        aligned_errors.append(abs(slope / scales[0] - 1.0))
        raw_errors.append(abs(scales[k] / scales[0] - 1.0))
    assert np.mean(aligned_errors) < 0.1 * np.mean(raw_errors)
    assert max(aligned_errors) < 0.05


def test_exact_depth_is_passed_through() -> None:
    aligner = DepthAligner(exact=True)
    values = np.random.default_rng(0).random((8, 8)).astype(np.float32)
    tracking = Tracking(np.zeros((8, 8, 2), np.float32), np.ones((8, 8), bool))
    aligner.align(values, None)
    np.testing.assert_array_equal(aligner.align(values * 3, tracking), values * 3)
    with pytest.raises(InputError):
        DepthAligner(blend=0.0)
    with pytest.raises(InputError, match="preset"):
        FlowTracker("warp")


@pytest.mark.parametrize("seed", [0, 1])
def test_still_pixels_are_filtered_harder_than_moving_ones(seed: int) -> None:
    rng = np.random.default_rng(seed)
    shape = (24, 32)
    previous = rng.uniform(0.2, 1.0, shape).astype(np.float32)
    current = rng.uniform(0.2, 1.0, shape).astype(np.float32)
    trusted = rng.random(shape) < 0.8
    still = trusted & (rng.random(shape) < 0.5)
    tracking = Tracking(np.zeros((*shape, 2), np.float32), trusted, still=still)
    aligner = DepthAligner(blend=0.5, still_blend=0.1, guided=False)
    aligner.align(previous, None)
    aligned = aligner.align(current, tracking)
    scale, shift, _ = aligner.last_fit
    # The plain reference, pixel by pixel.
    for y in range(shape[0]):
        for x in range(shape[1]):
            fitted = scale * current[y, x] + shift
            weight = 0.1 if still[y, x] else 0.5
            expected = weight * fitted + (1 - weight) * previous[y, x] if trusted[y, x] else fitted
            assert aligned[y, x] == pytest.approx(expected, rel=1e-5, abs=1e-6)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_guided_filter_matches_a_plain_reference(seed: int) -> None:
    """Small changes filtered, large ones and depth edges kept, a ramp in between."""
    rng = np.random.default_rng(seed)
    shape = (20, 28)
    previous = np.where(np.arange(shape[1]) < 14, 0.2, 1.0) * np.ones(shape, np.float32)
    previous = (previous + rng.normal(0, 0.01, shape)).astype(np.float32)
    # Noise of up to 12 % of the range: filtered, partly filtered or kept per pixel.
    current = (previous + rng.uniform(-0.1, 0.1, shape)).astype(np.float32)
    trusted = rng.random(shape) < 0.9
    tracking = Tracking(np.zeros((*shape, 2), np.float32), trusted)
    aligner = DepthAligner(blend=0.5, change_tolerance=0.05)
    aligner.align(previous, None)
    aligned = aligner.align(current, tracking)
    scale, shift, _ = aligner.last_fit
    fitted = scale * current.astype(np.float64) + shift
    low, high = np.percentile(fitted, [0.5, 99.5])
    step = 0.05 * (high - low)
    padded = np.pad(fitted, 1, mode="edge")
    for y in range(shape[0]):
        for x in range(shape[1]):
            window = padded[y : y + 3, x : x + 3]
            ramp = min(max(abs(fitted[y, x] - previous[y, x]) / step - 1.0, 0.0), 1.0)
            weight = 0.5 + 0.5 * ramp
            if window.max() - window.min() > 2 * step or not trusted[y, x]:
                weight = 1.0
            expected = weight * fitted[y, x] + (1 - weight) * previous[y, x]
            assert aligned[y, x] == pytest.approx(expected, rel=1e-4, abs=1e-5)
    # The depth edge (columns 13, 14) is the current frame's alone.
    np.testing.assert_allclose(aligned[:, 13:15], fitted[:, 13:15], rtol=1e-5)
    assert 0 < aligner.last_disagreement < 0.1


def test_disagreement_is_the_median_change_over_the_range() -> None:
    rng = np.random.default_rng(3)
    current = rng.uniform(0.0, 1.0, (40, 50)).astype(np.float32)
    trusted = np.ones(current.shape, bool)
    assert disagreement(current, current.copy(), trusted) == 0.0
    moved = current + 0.02
    low, high = np.percentile(current, [0.5, 99.5])
    assert disagreement(current, moved, trusted) == pytest.approx(0.02 / (high - low), rel=1e-4)
    assert np.isnan(disagreement(current, moved, np.zeros(current.shape, bool)))


def test_still_pixels_are_the_background_a_moving_square_leaves_alone() -> None:
    import cv2

    noise = np.random.default_rng(5).integers(0, 256, (64, 96, 3), dtype=np.uint8)
    background = cv2.GaussianBlur(noise, (0, 0), 1.5)
    frames = []
    for left in (20, 24):
        frame = background.copy()
        frame[20:44, left : left + 20] = (220, 40, 40)
        frames.append(frame)
    tracking = FlowTracker().track(frames[0], frames[1])
    assert tracking.still is not None and not tracking.static
    assert tracking.still[:, 60:].mean() > 0.9  # background away from the square
    assert tracking.still[22:42, 26:42].mean() < 0.2  # the square moved 4 px
    assert not (tracking.still & ~tracking.trusted).any()
