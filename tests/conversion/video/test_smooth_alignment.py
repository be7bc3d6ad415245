"""The smooth correction on top of the scale/shift alignment (conversion.video.smooth_alignment)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from conversion.video.smooth_alignment import MIN_RESIDUAL_GAIN, _penalty, fit_smooth_correction
from conversion.video.temporal_depth import DepthAligner, FlowTracker, to_inverse

HEIGHT, WIDTH = 140, 105


def _surface(seed: int = 0) -> np.ndarray:
    """A smooth inverse-depth surface with one step (an object in front), in [0.2, 1]."""
    yy, xx = np.mgrid[:HEIGHT, :WIDTH]
    surface = 0.35 + 0.2 * np.sin(xx / 23.0 + seed) * np.cos(yy / 31.0)
    surface[40:90, 30:70] += 0.35
    return surface.astype(np.float32)


def _smooth_field(rng: np.random.Generator, amplitude: float) -> np.ndarray:
    field = cv2.GaussianBlur(rng.normal(0, 1, (HEIGHT, WIDTH)), (0, 0), WIDTH / 8)
    return (field * amplitude / field.std()).astype(np.float32)


def test_a_per_frame_gamma_and_error_field_are_removed() -> None:
    rng = np.random.default_rng(1)
    previous = _surface()
    current = (previous**1.3 + _smooth_field(rng, 0.05)).astype(np.float32)
    trusted = np.ones(previous.shape, bool)
    result = fit_smooth_correction(current, previous, trusted)
    assert result.accepted, result.reason
    before = np.abs(current - previous).mean()
    after = np.abs(current + result.field - previous).mean()
    assert after < 0.25 * before
    assert result.gain > 0.7
    assert result.corrected_residual < result.affine_residual


def test_resampling_noise_alone_does_not_earn_the_richer_model() -> None:
    rng = np.random.default_rng(2)
    previous = _surface()
    current = previous + rng.normal(0, 0.004, previous.shape).astype(np.float32)
    result = fit_smooth_correction(current, previous, np.ones(previous.shape, bool))
    assert not result.accepted
    assert "needs" in result.reason and result.gain < MIN_RESIDUAL_GAIN
    assert not result.field.any()


def test_identical_depth_has_nothing_to_correct() -> None:
    previous = _surface()
    result = fit_smooth_correction(previous.copy(), previous, np.ones(previous.shape, bool))
    assert not result.accepted and result.reason == "nothing left to correct"


def test_too_few_tracked_pixels_are_refused_by_name() -> None:
    previous = _surface()
    trusted = np.zeros(previous.shape, bool)
    trusted[:10, :10] = True
    result = fit_smooth_correction(previous**1.3, previous, trusted)
    assert not result.accepted and result.reason == "too few tracked pixels"
    assert np.isnan(result.affine_residual)


def test_a_curve_that_would_reverse_depth_order_is_refused() -> None:
    previous = _surface()
    result = fit_smooth_correction(1.2 - previous, previous, np.ones(previous.shape, bool))
    assert not result.accepted
    assert result.reason == "the corrected curve is not increasing"


def test_untrusted_pixels_do_not_drive_the_fit() -> None:
    rng = np.random.default_rng(3)
    previous = _surface()
    current = (previous**1.3 + _smooth_field(rng, 0.04)).astype(np.float32)
    trusted = np.ones(previous.shape, bool)
    trusted[:, : WIDTH // 3] = False
    # Garbage where the flow is not trusted (an occlusion): must not change the result.
    polluted = current.copy()
    polluted[:, : WIDTH // 3] = rng.uniform(0, 5, (HEIGHT, WIDTH // 3))
    clean = fit_smooth_correction(current, previous, trusted)
    dirty = fit_smooth_correction(polluted, previous, trusted)
    assert clean.accepted and dirty.accepted
    right = np.s_[:, WIDTH // 3 :]
    np.testing.assert_allclose(dirty.field[right], clean.field[right], atol=1e-6)


def _hats(values: np.ndarray, knots: np.ndarray) -> np.ndarray:
    """``(N, K)`` dense piecewise-linear hat functions of ``values`` on ``knots`` (clamped)."""
    count = knots.size
    position = np.interp(values, knots, np.arange(count, dtype=np.float64))
    lower = np.clip(np.floor(position).astype(np.int64), 0, count - 2)
    basis = np.zeros((values.size, count))
    basis[np.arange(values.size), lower] = 1.0 - (position - lower)
    basis[np.arange(values.size), lower + 1] = position - lower
    return basis


def _axis_hats(length: int, nodes: int) -> np.ndarray:
    """``(length, nodes)`` hats of the pixel centres on evenly spaced nodes."""
    return _hats(np.arange(length, dtype=np.float64), np.linspace(0.0, length - 1.0, nodes))


def _dense_reference(aligned, warped, trusted, knots, spacing, iterations):
    """The same fit written plainly: dense hats, dense weighted least squares."""
    keep = trusted & np.isfinite(aligned) & np.isfinite(warped)
    rows, cols = np.nonzero(keep)
    fit_rows, fit_cols = rows[0::2], cols[0::2]
    height, width = aligned.shape
    low, high = np.percentile(aligned[rows, cols], [0.5, 99.5])
    curve_knots = np.linspace(low, high, knots)
    grid_y = max(2, round((height - 1) / spacing) + 1)
    grid_x = max(2, round((width - 1) / spacing) + 1)
    hat_y, hat_x = _axis_hats(height, grid_y), _axis_hats(width, grid_x)
    design = np.hstack(
        [
            _hats(aligned[fit_rows, fit_cols].astype(np.float64), curve_knots),
            (hat_y[fit_rows][:, :, None] * hat_x[fit_cols][:, None, :]).reshape(fit_rows.size, -1),
        ]
    )
    target = (warped[fit_rows, fit_cols] - aligned[fit_rows, fit_cols]).astype(np.float64)
    parameters = design.shape[1]
    penalty = _penalty(knots, grid_y, grid_x) * (target.size / parameters)
    weights = np.ones(target.size)
    for _ in range(iterations):
        solution = np.linalg.solve(design.T @ (design * weights[:, None]) + penalty,
                                   design.T @ (weights * target))  # fmt: skip
        residual = target - design @ solution
        threshold = 1.345 * 1.4826 * np.median(np.abs(residual))
        weights = np.where(np.abs(residual) <= threshold, 1.0, threshold / np.abs(residual))
    curve = solution[:knots]
    grid = solution[knots:].reshape(grid_y, grid_x)
    return hat_y @ grid @ hat_x.T + np.interp(aligned, curve_knots, curve)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_the_sparse_normal_equations_equal_a_dense_least_squares(seed: int) -> None:
    rng = np.random.default_rng(seed)
    height, width = rng.integers(40, 90, 2)
    previous = rng.uniform(0.1, 1.0, (height, width)).astype(np.float32)
    previous = cv2.GaussianBlur(previous, (0, 0), 3)
    current = (previous ** rng.uniform(0.7, 1.4) + rng.normal(0, 0.02, previous.shape)).astype(
        np.float32
    )
    trusted = rng.random(previous.shape) < 0.8
    knots, spacing = int(rng.integers(3, 8)), float(rng.uniform(8, 30))
    result = fit_smooth_correction(
        current, previous, trusted, knots=knots, spacing_px=spacing, min_gain=-10.0,
        max_samples=10**9, iterations=3,
    )  # fmt: skip
    reference = _dense_reference(current, previous, trusted, knots, spacing, 3)
    assert result.accepted, result.reason
    np.testing.assert_allclose(result.field, reference, atol=2e-5)


def test_the_aligner_removes_a_per_frame_error_field_along_a_video(scene_frames) -> None:
    rgb, z = scene_frames
    rng = np.random.default_rng(5)
    tracker = FlowTracker()
    steady, plain = DepthAligner(), DepthAligner(smooth_memory=0.0)
    jumps = {"steady": [], "plain": []}
    last: dict[str, np.ndarray] = {}
    for k in range(len(rgb)):
        truth = to_inverse(z[k], "metric")
        field = cv2.GaussianBlur(rng.normal(0, 1, truth.shape), (0, 0), truth.shape[1] / 8)
        noisy = (truth + 0.08 * np.ptp(truth) * field / field.std()).astype(np.float32)
        tracking = None if k == 0 else tracker.track(rgb[k - 1], rgb[k])
        for name, aligner in (("steady", steady), ("plain", plain)):
            aligned = aligner.align(noisy, tracking)
            if k > 0:
                # Frame-to-frame change of the aligned depth where the scene stands still.
                still = tracking.still if tracking.still is not None else tracking.trusted
                jumps[name].append(float(np.median(np.abs(aligned - last[name])[still])))
            last[name] = aligned
    assert steady.last_correction is not None and steady.last_correction.accepted
    assert plain.last_correction is None
    assert np.mean(jumps["steady"]) < 0.5 * np.mean(jumps["plain"])


def test_a_real_depth_change_is_followed_not_held() -> None:
    """An object that comes nearer: smooth memory < 1 follows it, 1 would hold it (rule 2)."""
    from conversion.video.synthetic import synthetic_video

    count = 24
    rgb, z = synthetic_video(105, 140, count, motion="approach", supersample=1)
    tracker = FlowTracker()
    trackings = [None] + [tracker.track(rgb[k - 1], rgb[k]) for k in range(1, count)]
    rng = np.random.default_rng(6)
    given = []
    for frame in z:
        field = cv2.GaussianBlur(rng.normal(0, 1, frame.shape), (0, 0), frame.shape[1] / 8)
        given.append((1.0 / frame + 0.03 * field / field.std()).astype(np.float32))

    def sphere_error(memory: float | None) -> float:
        aligner = DepthAligner(smooth_memory=memory)
        errors = []
        for k in range(count):
            depth = aligner.align(given[k], trackings[k])
            truth = 1.0 / z[k]
            spheres = (z[k] > 0.7) & (z[k] < 1.3)
            design = np.stack([truth[spheres], np.ones(int(spheres.sum()))], 1)
            coefficients, *_ = np.linalg.lstsq(design, depth[spheres], rcond=None)
            errors.append(float(np.sqrt(np.mean((depth[spheres] - design @ coefficients) ** 2))))
        return float(np.mean(errors[count // 2 :]))

    assert sphere_error(None) < 0.8 * sphere_error(1.0)


def test_smooth_memory_out_of_range_is_refused() -> None:
    from lfd.errors import InputError

    with pytest.raises(InputError, match="smooth memory"):
        DepthAligner(smooth_memory=1.5)


@pytest.mark.parametrize("grid", [(18, 14, 6), (5, 4, 3), (2, 2, 2), (3, 9, 4)])
def test_the_arrow_banded_solve_equals_a_dense_solve(grid: tuple[int, int, int]) -> None:
    from conversion.video.smooth_alignment import _solve_arrow_banded

    grid_y, grid_x, knots = grid
    rng = np.random.default_rng(grid_x)
    size = knots + grid_y * grid_x
    normal = np.zeros((size, size))
    for _ in range(3000):  # the data term's structure: 2 curve hats, 4 neighbouring nodes
        iy, ix, k = (
            rng.integers(0, grid_y - 1),
            rng.integers(0, grid_x - 1),
            rng.integers(0, knots - 1),
        )
        node = knots + iy * grid_x + ix
        index = [k, k + 1, node, node + 1, node + grid_x, node + grid_x + 1]
        values = rng.random(6)
        normal[np.ix_(index, index)] += np.outer(values, values)
    matrix = normal + 10 * _penalty(knots, grid_y, grid_x)
    right = rng.normal(size=size)
    np.testing.assert_allclose(
        _solve_arrow_banded(matrix, right, knots, 2 * grid_x),
        np.linalg.solve(matrix, right),
        rtol=1e-9, atol=1e-12,
    )  # fmt: skip


@pytest.mark.parametrize("shape", [(140, 105, 6, 5), (64, 48, 2, 2), (7, 300, 3, 11)])
def test_the_elementwise_bilinear_field_equals_the_hat_products(shape) -> None:
    from conversion.video.smooth_alignment import _bilinear

    height, width, grid_y, grid_x = shape
    grid = np.random.default_rng(height).normal(size=(grid_y, grid_x))
    reference = _axis_hats(height, grid_y) @ grid @ _axis_hats(width, grid_x).T
    np.testing.assert_allclose(_bilinear(grid, height, width), reference, atol=1e-12)
