"""Metrics: PSNR, SSIM, and the Lai et al. 2018 warp error with its occlusion mask."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conversion.metrics import occlusion_mask, optical_flow, psnr, ssim, warp_error
from lfd.errors import InputError


def test_psnr_known_values() -> None:
    a = np.zeros((4, 4, 3), np.uint8)
    b = a.copy()
    assert psnr(a, b) == math.inf
    b[0, 0, 0] = 255  # MSE = 255²/48
    assert psnr(a, b) == pytest.approx(10 * math.log10(48))
    mask = np.zeros((4, 4), bool)
    mask[0, 0] = True  # MSE = 255²/3
    assert psnr(a, b, mask=mask) == pytest.approx(10 * math.log10(3))
    assert math.isnan(psnr(a, b, mask=np.zeros((4, 4), bool)))


def test_ssim_is_one_for_identical_and_lower_for_noise() -> None:
    rng = np.random.default_rng(0)
    image = rng.integers(0, 256, (32, 32, 3), dtype=np.uint8)
    assert ssim(image, image) == pytest.approx(1.0)
    noisy = np.clip(image + rng.normal(0, 40, image.shape), 0, 255).astype(np.uint8)
    assert ssim(image, noisy) < 0.9
    with pytest.raises(InputError, match="differ"):
        ssim(image, image[:10])


def test_occlusion_mask_follows_the_forward_backward_rule() -> None:
    forward = np.zeros((8, 8, 2), np.float32)
    forward[..., 0] = 2.0
    backward = -forward.copy()
    assert not occlusion_mask(forward, backward).any()  # consistent, smooth
    broken = backward.copy()
    broken[3, 5, 0] = 0.0  # B̃ at x=(3,3) samples B(3,5): |F + B̃|² = 4 > 0.01·4 + 0.5
    mask = occlusion_mask(forward, broken)
    assert mask[3, 3] and mask.sum() == 1
    edge = forward.copy()
    edge[:, 4:, 0] = 0.0  # a motion boundary between columns 3 and 4
    boundary = occlusion_mask(edge, -edge)
    assert boundary[:, 3].all()


def test_flow_recovers_a_horizontal_shift() -> None:
    rng = np.random.default_rng(1)
    base = (rng.random((64, 96)) * 255).astype(np.uint8)
    import cv2

    base = cv2.GaussianBlur(base, (7, 7), 2)
    a, b = base[:, 4:84], base[:, :80]  # b(x + 4) = a(x)? b(x) = base(x), a(x) = base(x + 4)
    flow = optical_flow(np.dstack([a] * 3), np.dstack([b] * 3))
    assert np.median(flow[8:-8, 8:-8, 0]) == pytest.approx(4.0, abs=0.3)


def test_warp_error_is_small_for_consistent_views_and_large_for_flicker() -> None:
    import cv2

    rng = np.random.default_rng(2)
    scene = cv2.GaussianBlur((rng.random((80, 200, 3)) * 255).astype(np.uint8), (5, 5), 1.5)
    views = np.stack([scene[:, 40 - 3 * i : 160 - 3 * i] for i in range(4)])
    consistent = warp_error(views)
    flicker = views.copy()
    flicker[1, 20:60, 30:90] = 255 - flicker[1, 20:60, 30:90]
    inconsistent = warp_error(flicker, flow_views=views)
    assert consistent.mean < 0.005
    assert inconsistent.mean > 10 * consistent.mean
    assert len(consistent.pairs) == 3 and 0.5 < consistent.valid_fraction <= 1.0
