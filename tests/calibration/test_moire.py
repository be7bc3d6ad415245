"""Demodulation, spectral peak (and its ambiguity), plane fit on synthetic fringes."""

from __future__ import annotations

import numpy as np
import pytest

from calibration.moire import demodulate, fft_peak, fit_fringe_plane, lowpass, wrap


def _plane(fx: float, fy: float, phi0: float, shape=(120, 160), step=2.0):  # type: ignore[no-untyped-def]
    y, x = np.mgrid[0 : shape[0], 0 : shape[1]].astype(np.float64) * step
    return x, y, fx * x + fy * y + phi0


def test_phase_shifting_recovers_the_phase() -> None:
    _, _, phase = _plane(0.004, -0.011, 0.3)
    shifts = [2 * np.pi * j / 5 for j in range(5)]
    frames = [(0.2 + 0.3 * np.cos(2 * np.pi * phase + s)).astype(np.float32) for s in shifts]
    re, im = demodulate(frames, shifts)
    np.testing.assert_allclose(wrap(np.angle(re + 1j * im) / (2 * np.pi) - phase), 0, atol=1e-5)
    np.testing.assert_allclose(np.hypot(re, im), 5 * 0.3 / 2, rtol=1e-4)


def test_peak_and_plane_fit_on_a_noisy_fringe() -> None:
    rng = np.random.default_rng(1)
    x, y, phase = _plane(0.0031, -0.0127, 0.41)
    field = np.exp(2j * np.pi * phase) + 0.2 * (
        rng.standard_normal(x.shape) + 1j * rng.standard_normal(x.shape)
    )
    valid = np.ones(x.shape, bool)
    fx, fy, ratio = fft_peak(field.astype(np.complex64), valid, 2.0)
    assert (fx, fy) == pytest.approx((0.0031, -0.0127), abs=2e-4)
    assert ratio < 0.2
    fit = fit_fringe_plane(field.ravel(), np.ones(x.size), x.ravel(), y.ravel(), (fx, fy))
    assert fit.converged
    assert (fit.fx, fit.fy) == pytest.approx((0.0031, -0.0127), abs=2e-6)
    assert float(wrap(fit.phase0 - 0.41)) == pytest.approx(0, abs=2e-3)
    sd = np.sqrt(np.diag(fit.covariance))
    assert abs(fit.fx - 0.0031) < 5 * sd[0] and abs(fit.fy + 0.0127) < 5 * sd[1]


def test_a_real_field_is_ambiguous() -> None:
    x, _, phase = _plane(0.01, 0.006, 0.0)
    real = np.cos(2 * np.pi * phase).astype(np.complex64)  # +f and −f equally
    assert fft_peak(real, np.ones(x.shape, bool), 2.0)[2] > 0.9


def test_lowpass_removes_the_lens_carrier_keeps_the_fringe() -> None:
    x, _, phase = _plane(0.002, 0.0, 0.0, step=1.0)
    carrier = np.cos(2 * np.pi * x / 6.2)
    data = (np.cos(2 * np.pi * phase) + carrier).astype(np.float32)
    (smooth,) = lowpass([data], np.ones(x.shape, bool), 0.8 * 6.2, 1.5)
    inner = (slice(20, -20), slice(20, -20))
    np.testing.assert_allclose(smooth[inner], np.cos(2 * np.pi * phase)[inner], atol=2e-3)
