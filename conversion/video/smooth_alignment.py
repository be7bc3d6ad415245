"""A smooth correction on top of the scale/shift alignment, chosen only when residuals demand it.

Per-frame depth estimators are inconsistent between frames in more than a global scale and
shift: the curve from true to estimated inverse depth bends differently in each frame (a
per-frame gamma), and low-frequency error fields (a region drawn nearer in one frame,
farther in the next) come and go. A global affine alignment
(:func:`conversion.video.temporal_depth.fit_scale_shift`) removes neither, and the guided
per-pixel filter of :class:`~conversion.video.temporal_depth.DepthAligner` keeps any change
above a few per cent of the range, so those errors reach the views: an outer Portrait view
shifts by up to ±49 px at the ends of the depth budget, and a 5 % error field wobbles it
by a few pixels each frame.

This module fits, on the pixels the flow tracks, the smallest richer model that explains
what the affine fit leaves:

.. math::

    c(x, y, d) = \\sum_k a_k\\, \\Lambda_k(d) + \\sum_{i,j} b_{ij}\\, \\Lambda_i(y)\\, \\Lambda_j(x)

a piecewise-linear curve in the (affinely aligned) inverse depth ``d`` (hat functions
``Λ_k`` on :data:`CURVE_KNOTS` knots spanning its 0.5–99.5 percentiles) plus a bilinear
field on a coarse grid (:data:`GRID_CELLS` cells along the longer side), so that ``d + c ≈ warped previous``.
It is solved by ridge-regularised, Huber-reweighted least squares (Huber 1964, as
:func:`~conversion.video.temporal_depth.fit_scale_shift`); the ridge pulls the correction
toward zero and a second-difference penalty keeps the field smooth where few pixels are
tracked.

Rule 3 (model no more than the data needs): the correction is **accepted only when it
removes at least** :data:`MIN_RESIDUAL_GAIN` **of the affine fit's robust residual** (its
MAD), measured on pixels held out from the fit, and only if the corrected curve stays
increasing (depth order kept). Exact depth of a rigid scene leaves only resampling noise
after the affine fit, so it is refused there (tested); the correction appears only where
per-frame estimation error has a smooth structure to remove.

How much of it is applied is the caller's choice (:class:`DepthAligner`'s
``smooth_memory``): applying a fraction ``m`` of the correction makes the smooth part of the
depth an exponential moving average along the motion with decay ``m`` (of the per-frame
estimates), so a real depth change of the same spatial scale (an object walking toward the
camera) follows with a lag of about ``m / (1 − m)`` frames instead of being held forever.

All maps are ``(H, W)`` float32; inverse depth is unitless, larger = nearer.

Public API
----------
- :class:`SmoothCorrection` (result: ``field``, residuals, ``accepted``, ``reason``)
- :func:`fit_smooth_correction` ``(aligned, warped, trusted) -> SmoothCorrection``
- :data:`CURVE_KNOTS`, :data:`GRID_CELLS`, :data:`MIN_RESIDUAL_GAIN`

References
----------
P. J. Huber, "Robust Estimation of a Location Parameter", Ann. Math. Statist. 35(1), 1964.
A. N. Tikhonov, V. Y. Arsenin, *Solutions of Ill-Posed Problems*, 1977 (ridge and
second-difference regularisation).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "CURVE_KNOTS",
    "GRID_CELLS",
    "MIN_RESIDUAL_GAIN",
    "SmoothCorrection",
    "fit_smooth_correction",
]

#: Knots of the depth curve (hat functions over the 0.5–99.5 percentile range).
CURVE_KNOTS = 6

#: Grid cells of the correction field along the map's longer side (a Portrait view of
#: 420×560: nodes 33 px apart). Measured on the benchmark's monocular-like depth (a
#: per-frame error field blurred with σ = W/8): cells of 64 px left 1.83× the input's own
#: warp error in the outer views, 33 px 1.58× (docs/benchmarks.md, session 6).
GRID_CELLS = 17

#: Closest node spacing, pixels (small maps get fewer cells, not more parameters than data).
MIN_SPACING_PX = 16.0

#: Share of the affine fit's held-out robust residual the correction must remove.
MIN_RESIDUAL_GAIN = 0.15

#: Fewest tracked pixels a correction is fitted on.
MIN_PIXELS = 512

#: Huber's tuning constant (95 % efficiency under Gaussian noise).
_HUBER_K = 1.345


@dataclass(frozen=True, slots=True)
class SmoothCorrection:
    """What :func:`fit_smooth_correction` found.

    Attributes
    ----------
    field
        ``(H, W)`` float32 correction to add to the aligned depth (zeros when refused).
    accepted
        Whether the richer model earned its parameters (see :data:`MIN_RESIDUAL_GAIN`).
    affine_residual, corrected_residual
        Robust residual scale (1.4826 · median absolute residual) of the held-out tracked
        pixels without and with the correction, inverse-depth units (NaN when not fitted).
    reason
        Why it was refused (``""`` when accepted).
    """

    field: NDArray[np.float32]
    accepted: bool
    affine_residual: float
    corrected_residual: float
    reason: str = ""

    @property
    def gain(self) -> float:
        """Share of the affine residual removed (NaN when not fitted)."""
        if not self.affine_residual > 0:
            return float("nan")
        return 1.0 - self.corrected_residual / self.affine_residual


def _bilinear(grid: NDArray[np.float64], height: int, width: int) -> NDArray[np.float64]:
    """The field of the grid's hats at every pixel: linear along x, then along y.

    The hat functions of evenly spaced nodes, evaluated as linear interpolation (tested
    against the product of the dense hat matrices); elementwise, since a matrix product of
    this size starts OpenBLAS's threads (see :func:`_solve_arrow_banded`).
    """

    def axis(length: int, nodes: int) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        position = np.arange(length) * ((nodes - 1) / max(length - 1, 1))
        lower = np.clip(np.floor(position).astype(np.int64), 0, nodes - 2)
        return lower, position - lower

    # Along x on the small grid first, so the full-size step gathers whole rows.
    columns, column_weight = axis(width, grid.shape[1])
    along_x = grid[:, columns] * (1.0 - column_weight) + grid[:, columns + 1] * column_weight
    rows, row_weight = axis(height, grid.shape[0])
    return along_x[rows] * (1.0 - row_weight)[:, None] + along_x[rows + 1] * row_weight[:, None]


def _second_differences(count: int) -> NDArray[np.float64]:
    """``(count − 2, count)`` second-difference operator (zero rows when count < 3)."""
    if count < 3:
        return np.zeros((0, count))
    operator = np.zeros((count - 2, count))
    for row in range(count - 2):
        operator[row, row : row + 3] = (1.0, -2.0, 1.0)
    return operator


@functools.lru_cache(maxsize=16)
def _penalty(curve_knots: int, grid_y: int, grid_x: int) -> NDArray[np.float64]:
    """Ridge plus second-difference penalty, per sample (scaled by samples/parameters)."""
    field = grid_y * grid_x
    blocks = [
        np.hstack([_second_differences(curve_knots), np.zeros((max(curve_knots - 2, 0), field))])
    ]
    along_x = np.kron(np.eye(grid_y), _second_differences(grid_x))
    along_y = np.kron(_second_differences(grid_y), np.eye(grid_x))
    for operator in (along_x, along_y):
        blocks.append(np.hstack([np.zeros((operator.shape[0], curve_knots)), operator]))
    smooth = np.vstack(blocks)
    penalty = 0.05 * smooth.T @ smooth + 1e-3 * np.eye(curve_knots + field)
    penalty.flags.writeable = False
    return penalty


def _solve_arrow_banded(
    matrix: NDArray[np.float64], right: NDArray[np.float64], dense: int, bandwidth: int
) -> NDArray[np.float64]:
    """Solve ``matrix @ x = right`` for a symmetric positive definite "arrow" matrix.

    The first ``dense`` unknowns (the depth curve) couple to everything; the rest (the grid,
    row-major) only to unknowns at most ``bandwidth`` apart (bilinear hats: ``grid_x + 1``;
    the second differences along y: ``2·grid_x``). Reordered with the dense unknowns last,
    the Cholesky factor stays inside each row's envelope
    (:func:`conversion.video._envelope_kernel.solve_envelope`, no BLAS: see there why).
    NaN everywhere when the matrix is not positive definite.
    """
    from conversion.video._envelope_kernel import solve_envelope

    size = matrix.shape[0]
    order = np.concatenate([np.arange(dense, size), np.arange(dense)])
    grid = size - dense
    first = np.concatenate(
        [np.maximum(np.arange(grid) - bandwidth, 0), np.zeros(dense, np.int64)]
    ).astype(np.int64)
    solved = solve_envelope(
        np.ascontiguousarray(matrix[np.ix_(order, order)]),
        np.ascontiguousarray(right[order]),
        first,
    )
    out = np.empty(size)
    out[order] = solved
    return out


def _robust_scale(residual: NDArray[np.float64]) -> float:
    return 1.4826 * float(np.median(np.abs(residual)))


def fit_smooth_correction(
    aligned: NDArray[np.floating],
    warped: NDArray[np.floating],
    trusted: NDArray[np.bool_],
    *,
    knots: int | None = None,
    spacing_px: float | None = None,
    min_gain: float | None = None,
    max_samples: int = 6000,
    iterations: int = 3,
) -> SmoothCorrection:
    """Fit the depth curve + coarse field that maps ``aligned`` onto ``warped``.

    Parameters
    ----------
    aligned
        ``(H, W)`` the current inverse depth after the global scale and shift.
    warped
        ``(H, W)`` the previous frame's aligned inverse depth warped into this frame.
    trusted
        ``(H, W)`` bool: pixels the flow tracks (forward–backward test).
    knots
        Knots of the depth curve (≥ 2; None: :data:`CURVE_KNOTS`).
    spacing_px
        Grid node spacing of the field, pixels (> 0; None: the longer side over
        :data:`GRID_CELLS`, at least :data:`MIN_SPACING_PX`).
    min_gain
        Share of the held-out affine residual the correction must remove to be accepted
        (None: :data:`MIN_RESIDUAL_GAIN`).
    max_samples
        Tracked pixels used at most (a regular subsample; every other one is held out).
    iterations
        Huber reweighting rounds.

    Returns
    -------
    SmoothCorrection
        ``accepted=False`` with a zero field and a ``reason`` when too few pixels are
        tracked, the gain is below ``min_gain``, or the curve would stop increasing.
    """
    knots = CURVE_KNOTS if knots is None else int(knots)
    min_gain = MIN_RESIDUAL_GAIN if min_gain is None else float(min_gain)
    a = np.asarray(aligned, dtype=np.float32)
    b = np.asarray(warped, dtype=np.float32)
    height, width = a.shape
    if spacing_px is None:
        spacing_px = max(MIN_SPACING_PX, (max(height, width) - 1) / GRID_CELLS)
    zero = np.zeros((height, width), np.float32)
    keep = trusted & np.isfinite(a) & np.isfinite(b)
    rows_all, cols_all = np.nonzero(keep)
    if rows_all.size < MIN_PIXELS:
        return SmoothCorrection(zero, False, float("nan"), float("nan"), "too few tracked pixels")
    step = max(1, int(np.ceil(rows_all.size / (2 * max_samples))))
    rows_all, cols_all = rows_all[::step], cols_all[::step]
    fit_rows, fit_cols = rows_all[0::2], cols_all[0::2]
    test_rows, test_cols = rows_all[1::2], cols_all[1::2]

    low, high = (float(v) for v in np.percentile(a[rows_all, cols_all], [0.5, 99.5]))
    if not high > low:
        return SmoothCorrection(zero, False, float("nan"), float("nan"), "flat depth")
    curve_knots = np.linspace(low, high, max(2, int(knots)))
    grid_y = max(2, round((height - 1) / spacing_px) + 1)
    grid_x = max(2, round((width - 1) / spacing_px) + 1)

    n_curve = curve_knots.size
    parameters = n_curve + grid_y * grid_x

    def design(
        rows: NDArray[np.intp], cols: NDArray[np.intp]
    ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """The hats of each sample: 2 of the curve and 4 of the field, as ``(N, 6)`` parameter
        indices and values (the design matrix's nonzeros)."""
        position = np.interp(a[rows, cols], curve_knots, np.arange(n_curve, dtype=np.float64))
        k0 = np.clip(np.floor(position).astype(np.int64), 0, n_curve - 2)
        ck = position - k0
        py = rows * ((grid_y - 1) / max(height - 1, 1))
        px = cols * ((grid_x - 1) / max(width - 1, 1))
        y0 = np.clip(np.floor(py).astype(np.int64), 0, grid_y - 2)
        x0 = np.clip(np.floor(px).astype(np.int64), 0, grid_x - 2)
        fy, fx = py - y0, px - x0
        node = n_curve + y0 * grid_x + x0
        indices = np.stack([k0, k0 + 1, node, node + 1, node + grid_x, node + grid_x + 1], 1)
        values = np.stack(
            [1 - ck, ck, (1 - fy) * (1 - fx), (1 - fy) * fx, fy * (1 - fx), fy * fx], 1
        )
        return indices, values

    def predict(
        indices: NDArray[np.int64], values: NDArray[np.float64], solution: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        return (values * solution[indices]).sum(axis=1)

    fit_indices, fit_values = design(fit_rows, fit_cols)
    target = (b[fit_rows, fit_cols] - a[fit_rows, fit_cols]).astype(np.float64)
    test_target = (b[test_rows, test_cols] - a[test_rows, test_cols]).astype(np.float64)
    affine_residual = _robust_scale(test_target)
    if not affine_residual > 0:
        return SmoothCorrection(zero, False, 0.0, 0.0, "nothing left to correct")

    # Regularisation in the units of the data term: a ridge toward no correction and a
    # second-difference penalty along each grid axis and along the curve.
    penalty = _penalty(n_curve, grid_y, grid_x) * (target.size / parameters)
    # The normal matrix sums w·v_i·v_j over each sample's 36 index pairs (bincount: the
    # design has 6 nonzeros a row, so no dense N × P matrix is formed).
    pairs = (fit_indices[:, :, None] * parameters + fit_indices[:, None, :]).ravel()
    products = (fit_values[:, :, None] * fit_values[:, None, :]).reshape(target.size, -1)

    weights = np.ones(target.size)
    solution = np.zeros(parameters)
    for _ in range(max(1, int(iterations))):
        normal = np.bincount(
            pairs, (products * weights[:, None]).ravel(), minlength=parameters * parameters
        ).reshape(parameters, parameters)
        right = np.bincount(
            fit_indices.ravel(),
            (fit_values * (weights * target)[:, None]).ravel(),
            minlength=parameters,
        )
        solution = _solve_arrow_banded(normal + penalty, right, n_curve, 2 * grid_x)
        if not np.isfinite(solution).all():
            return SmoothCorrection(
                zero, False, affine_residual, float("nan"), "the normal equations are singular"
            )
        residual = target - predict(fit_indices, fit_values, solution)
        sigma = _robust_scale(residual)
        if sigma <= 0:
            break
        threshold = _HUBER_K * sigma
        magnitude = np.abs(residual)
        weights = np.where(magnitude <= threshold, 1.0, threshold / np.maximum(magnitude, 1e-300))

    corrected_residual = _robust_scale(
        test_target - predict(*design(test_rows, test_cols), solution)
    )
    gain = 1.0 - corrected_residual / affine_residual
    if gain < min_gain:
        return SmoothCorrection(
            zero, False, affine_residual, corrected_residual,
            f"removes {100 * gain:.0f} % of the residual (needs {100 * min_gain:.0f} %)",
        )  # fmt: skip
    curve = solution[:n_curve]
    if np.any(np.diff(curve_knots + curve) <= 0):
        return SmoothCorrection(
            zero,
            False,
            affine_residual,
            corrected_residual,
            "the corrected curve is not increasing",
        )
    grid = solution[n_curve:].reshape(grid_y, grid_x)
    field = _bilinear(grid, height, width)
    # The hats of the curve evaluated everywhere are the linear interpolation of its values.
    field_curve = np.nan_to_num(np.interp(a, curve_knots, curve), nan=0.0)
    return SmoothCorrection(
        (field + field_curve).astype(np.float32), True, affine_residual, corrected_residual
    )
