"""The tone's uncertain verdict (`ToneResult.uncertain_reason`), on hand-made fits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from calibration.camera_response import CameraResponse
from calibration.tone import TONE_TARGET_DELTA_E, ChannelFit, ToneResult, delta_e_2000

CODES = np.array([0, 85, 170, 255])


def fit(channel: str, gamma_sigma: float, sigma: float = 1e-4, model: str = "gamma") -> ChannelFit:
    x = CODES / 255.0
    measured = x**2.2
    lut = tuple(np.linspace(0, 1, 256) ** 2.2) if model == "lut" else None
    return ChannelFit(channel, CODES, measured, np.full(4, sigma), 2.2, gamma_sigma, 0.0, 0.0,
                      model, "", lut, 2.2)  # fmt: skip


def result(gamma_sigma: float, additivity: float = 0.0, **kwargs: float) -> ToneResult:
    channels = {c: fit(c, gamma_sigma, **kwargs) for c in ("grey", "red", "green", "blue")}
    return ToneResult(channels, "srgb", np.eye(3) * 0.5, np.eye(3), 0.1,
                      CameraResponse.from_curve("srgb", 8), additivity)  # fmt: skip


def test_the_verdict_follows_the_sigma_against_the_target() -> None:
    assert result(0.001).uncertain_reason() is None
    # The colour error of ±σ_γ at the worst code, against a plain recomputation.
    worst = result(0.05).sigma_delta_e()
    x = np.array([85, 170]) / 255.0
    for name, colour in (("red", [1, 0, 0]), ("green", [0, 1, 0]), ("blue", [0, 0, 1])):
        rgb = np.array(colour, float)
        plain = max(
            float(np.max(delta_e_2000((x ** (2.2 + s))[:, None] * rgb, (x**2.2)[:, None] * rgb)))
            for s in (-0.05, 0.05)
        )
        assert worst[name][0] == pytest.approx(plain, rel=1e-9)
    # The verdict flips where the worst channel's σ crosses the target (bisection on σ_γ).
    low, high = 0.001, 0.2
    for _ in range(30):
        middle = (low + high) / 2
        low, high = (middle, high) if result(middle).uncertain_reason() is None else (low, middle)
    edge = max(e for e, _ in result(high).sigma_delta_e().values())
    assert edge == pytest.approx(TONE_TARGET_DELTA_E, rel=1e-3)


def test_the_cause_is_the_additivity_only_beyond_the_ramps_noise() -> None:
    # σ_γ mostly the additivity floor (a / (Y(½)·ln 2) of 0.06), far beyond the noise.
    floor = 0.008 / (0.5**2.2 * math.log(2))
    systematic = result(1.05 * floor, additivity=0.008, sigma=1e-4).uncertain_reason()
    assert systematic is not None and "add up to within 0.8% of white" in systematic
    # The same additivity within 3σ of what the ramps' noise makes of grey − (R + G + B).
    noisy = result(1.05 * floor, additivity=0.008, sigma=0.002).uncertain_reason()
    assert noisy is not None and "the photos' noise" in noisy
    assert noisy.startswith("tone red ± ΔE00 ") and "(target 0.5)" in noisy


def test_a_lut_is_judged_by_its_codes_sigma_and_nan_is_no_claim() -> None:
    assert result(0.0, model="lut", sigma=1e-4).uncertain_reason() is None
    reason = result(0.0, model="lut", sigma=0.02).uncertain_reason()
    assert reason is not None and "at code 85" in reason
    # The additivity floors a LUT's light too.
    assert result(0.0, model="lut", sigma=1e-4, additivity=0.02).uncertain_reason() is not None
    assert result(math.nan).uncertain_reason() is not None
