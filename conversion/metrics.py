"""Quality metrics for rendered views: PSNR, SSIM, and the Lai et al. 2018 warp error.

- :func:`psnr`: peak signal-to-noise ratio, dB, over all pixels or a mask.
- :func:`ssim`: structural similarity (Wang et al. 2004: Gaussian window σ = 1.5,
  ``K1 = 0.01``, ``K2 = 0.03``) on luma, averaged over all pixels or a mask.
- :func:`warp_error`: multi-view consistency. For each pair of adjacent views
  ``(t, t+1)``: optical flow ``F`` (t→t+1) and ``B`` (t+1→t) on the CPU (OpenCV DIS or
  Farneback), the non-occlusion mask ``M`` by the forward–backward test, view ``t+1``
  warped back with ``F`` (bilinear), and ``E = Σ M·(Ŵ(O_{t+1}) − O_t)² / Σ M`` over
  pixels and channels with values in ``[0, 1]``; the score is the mean over pairs.
- :func:`occlusion_mask`: the forward–backward test, exactly as the official code:
  with ``B̃(x) = B(x + F(x))``, occluded where
  ``|F + B̃|² > 0.01·(|F|² + |B̃|²) + 0.5`` or where the motion boundary test
  ``|∇u|² + |∇v|² > 0.01·|F|² + 0.002`` holds (forward differences).

Flow and mask come from ``flow_views`` (the reference or ground-truth views when there
are some), the error from the views being scored.

Public API
----------
- :func:`psnr` ``(a, b, *, mask=None, peak=255.0) -> float``
- :func:`ssim` ``(a, b, *, mask=None, peak=255.0) -> float``
- :func:`optical_flow` ``(a, b, *, method="dis") -> NDArray``
- :func:`occlusion_mask` ``(forward, backward) -> NDArray[bool]``
- :func:`flow_pairs` ``(flow_views, *, method="dis") -> list[FlowPair]``
- :func:`warp_error` ``(views, *, flow_views=None, method="dis") -> WarpError``
- :data:`FLOW_METHODS`

References
----------
W.-S. Lai, J.-B. Huang, O. Wang, E. Shechtman, E. Yumer, M.-H. Yang, "Learning Blind
Video Temporal Consistency", ECCV 2018; official code phoenix104104/
fast_blind_video_consistency (``utils.py: detect_occlusion``, ``evaluate_WarpError.py``);
occlusion test after Ruder, Dosovitskiy & Brox, "Artistic style transfer for videos",
2016. Z. Wang, A. C. Bovik, H. R. Sheikh, E. P. Simoncelli, "Image quality assessment:
from error visibility to structural similarity", IEEE TIP 13(4), 2004.
T. Kroeger et al., "Fast Optical Flow using Dense Inverse Search", ECCV 2016 (DIS).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from lfd.errors import InputError

__all__ = [
    "FLOW_METHODS",
    "FlowPair",
    "WarpError",
    "flow_pairs",
    "occlusion_mask",
    "optical_flow",
    "psnr",
    "ssim",
    "ssim_map",
    "warp_error",
]

#: CPU optical flow methods.
FLOW_METHODS: tuple[str, ...] = ("dis", "farneback")


def _pair(a: NDArray[np.generic], b: NDArray[np.generic]) -> tuple[NDArray, NDArray]:
    x = np.asarray(a, dtype=np.float64)
    y = np.asarray(b, dtype=np.float64)
    if x.shape != y.shape:
        raise InputError(f"images differ in shape: {x.shape} and {y.shape}")
    return x, y


def _mask(mask: NDArray[np.bool_] | None, shape: tuple[int, ...]) -> NDArray[np.bool_] | None:
    if mask is None:
        return None
    m = np.asarray(mask, dtype=bool)
    if m.shape != shape[:2]:
        raise InputError(f"mask is {m.shape}, the images are {shape[:2]}")
    return m


def psnr(
    a: NDArray[np.generic],
    b: NDArray[np.generic],
    *,
    mask: NDArray[np.bool_] | None = None,
    peak: float = 255.0,
) -> float:
    """Peak signal-to-noise ratio, dB: ``10·log10(peak² / MSE)``.

    Parameters
    ----------
    a, b
        ``(H, W[, C])`` images of one shape.
    mask
        ``(H, W)`` bool: only these pixels count (all channels). None: all.
    peak
        Largest value (255 for 8 bit).

    Returns
    -------
    float
        dB; ``inf`` when identical; ``nan`` for an empty mask.
    """
    x, y = _pair(a, b)
    m = _mask(mask, x.shape)
    error = (x - y) ** 2
    if m is not None:
        if not m.any():
            return math.nan
        error = error[m]
    mse = float(error.mean())
    return math.inf if mse == 0 else 10.0 * math.log10(peak**2 / mse)


def _luma(image: NDArray[np.float64]) -> NDArray[np.float64]:
    if image.ndim == 3 and image.shape[2] >= 3:
        return 0.299 * image[..., 0] + 0.587 * image[..., 1] + 0.114 * image[..., 2]
    return image if image.ndim == 2 else image[..., 0]


def ssim_map(
    a: NDArray[np.generic], b: NDArray[np.generic], *, peak: float = 255.0
) -> NDArray[np.float64]:
    """The SSIM index at every pixel (luma, Gaussian window σ = 1.5, 11×11)."""
    x, y = _pair(a, b)
    x, y = _luma(x), _luma(y)
    c1, c2 = (0.01 * peak) ** 2, (0.03 * peak) ** 2

    def blur(image: NDArray[np.float64]) -> NDArray[np.float64]:
        return cv2.GaussianBlur(image, (11, 11), 1.5, borderType=cv2.BORDER_REFLECT)

    mu_x, mu_y = blur(x), blur(y)
    var_x = blur(x * x) - mu_x**2
    var_y = blur(y * y) - mu_y**2
    cov = blur(x * y) - mu_x * mu_y
    return ((2 * mu_x * mu_y + c1) * (2 * cov + c2)) / (
        (mu_x**2 + mu_y**2 + c1) * (var_x + var_y + c2)
    )


def ssim(
    a: NDArray[np.generic],
    b: NDArray[np.generic],
    *,
    mask: NDArray[np.bool_] | None = None,
    peak: float = 255.0,
) -> float:
    """Mean structural similarity (Wang et al. 2004) over all pixels or a mask.

    Returns
    -------
    float
        In ``[-1, 1]``, 1 when identical; ``nan`` for an empty mask.
    """
    index = ssim_map(a, b, peak=peak)
    m = _mask(mask, np.shape(a))
    if m is None:
        return float(index.mean())
    return float(index[m].mean()) if m.any() else math.nan


def optical_flow(
    a: NDArray[np.uint8], b: NDArray[np.uint8], *, method: str = "dis"
) -> NDArray[np.float32]:
    """Dense optical flow from ``a`` to ``b`` on the CPU.

    Parameters
    ----------
    a, b
        ``(H, W, 3)`` or ``(H, W)`` uint8 images.
    method
        ``"dis"`` (DIS, medium preset) or ``"farneback"``.

    Returns
    -------
    NDArray[np.float32]
        ``(H, W, 2)``: ``a(x) ≈ b(x + F(x))``, (dx, dy) in pixels.
    """
    if method not in FLOW_METHODS:
        raise InputError(f"unknown flow method {method!r} (valid: {', '.join(FLOW_METHODS)})")
    grey_a = cv2.cvtColor(a, cv2.COLOR_RGB2GRAY) if a.ndim == 3 else a
    grey_b = cv2.cvtColor(b, cv2.COLOR_RGB2GRAY) if b.ndim == 3 else b
    if method == "dis":
        dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM)
        return dis.calc(grey_a, grey_b, None)
    return cv2.calcOpticalFlowFarneback(grey_a, grey_b, None, 0.5, 4, 15, 3, 5, 1.1, 0)


def _sample(image: NDArray[np.floating], flow: NDArray[np.floating]) -> NDArray[np.float32]:
    """Bilinear sample of ``image`` at ``x + flow(x)`` (border: replicate)."""
    height, width = flow.shape[:2]
    grid_x, grid_y = np.meshgrid(
        np.arange(width, dtype=np.float32), np.arange(height, dtype=np.float32)
    )
    map_x = grid_x + flow[..., 0].astype(np.float32)
    map_y = grid_y + flow[..., 1].astype(np.float32)
    return cv2.remap(
        image.astype(np.float32), map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
    )


def occlusion_mask(
    forward: NDArray[np.floating], backward: NDArray[np.floating]
) -> NDArray[np.bool_]:
    """Occluded pixels of frame ``t`` by the forward–backward test (Lai et al. 2018).

    Parameters
    ----------
    forward
        ``(H, W, 2)`` flow ``F`` from ``t`` to ``t+1``.
    backward
        ``(H, W, 2)`` flow ``B`` from ``t+1`` to ``t``.

    Returns
    -------
    NDArray[np.bool_]
        ``(H, W)``, True where occluded: with ``B̃(x) = B(x + F(x))`` (bilinear),
        ``|F + B̃|² > 0.01·(|F|² + |B̃|²) + 0.5``, or
        ``|∇u|² + |∇v|² > 0.01·|F|² + 0.002`` (forward differences of ``F``, zero at
        the last row/column).
    """
    f = np.asarray(forward, dtype=np.float32)
    b_warped = _sample(np.asarray(backward, dtype=np.float32), f)
    total = f + b_warped
    inconsistent = (total**2).sum(axis=2) > 0.01 * (
        (f**2).sum(axis=2) + (b_warped**2).sum(axis=2)
    ) + 0.5
    du_dx = np.zeros(f.shape[:2], dtype=np.float32)
    du_dy = np.zeros_like(du_dx)
    dv_dx = np.zeros_like(du_dx)
    dv_dy = np.zeros_like(du_dx)
    du_dx[:, :-1] = f[:, 1:, 0] - f[:, :-1, 0]
    du_dy[:-1, :] = f[1:, :, 0] - f[:-1, :, 0]
    dv_dx[:, :-1] = f[:, 1:, 1] - f[:, :-1, 1]
    dv_dy[:-1, :] = f[1:, :, 1] - f[:-1, :, 1]
    boundary = du_dx**2 + du_dy**2 + dv_dx**2 + dv_dy**2 > 0.01 * (f**2).sum(axis=2) + 0.002
    return inconsistent | boundary


@dataclass(frozen=True, slots=True)
class FlowPair:
    """Flow from view ``t`` to ``t+1`` and the pixels of ``t`` it is trusted on."""

    forward: NDArray[np.float32]
    keep: NDArray[np.bool_]


def flow_pairs(flow_views: NDArray[np.uint8], *, method: str = "dis") -> list[FlowPair]:
    """Forward flow and non-occlusion mask for every adjacent pair of ``flow_views``.

    Computed once and reused to score many renders of the same views
    (:func:`warp_error` ``flows=``).
    """
    pairs = []
    for t in range(len(flow_views) - 1):
        forward = optical_flow(flow_views[t], flow_views[t + 1], method=method)
        backward = optical_flow(flow_views[t + 1], flow_views[t], method=method)
        pairs.append(FlowPair(forward, ~occlusion_mask(forward, backward)))
    return pairs


@dataclass(frozen=True, slots=True)
class WarpError:
    """The warp error of a sequence of views.

    Attributes
    ----------
    mean
        Mean over adjacent pairs of the masked MSE (values in [0, 1], squared).
    pairs
        Per pair ``(t, t+1)``.
    valid_fraction
        Mean fraction of pixels the non-occlusion mask keeps.
    """

    mean: float
    pairs: tuple[float, ...]
    valid_fraction: float


def warp_error(
    views: NDArray[np.uint8],
    *,
    flow_views: NDArray[np.uint8] | None = None,
    method: str = "dis",
    exclude: NDArray[np.bool_] | None = None,
    flows: list[FlowPair] | None = None,
) -> WarpError:
    """Lai et al. 2018 warp error between adjacent views.

    Parameters
    ----------
    views
        ``(N, H, W, 3)`` uint8 views being scored, in camera order (N ≥ 2).
    flow_views
        Views the flow and the occlusion mask are computed on (a reference render or
        the ground truth); default: ``views`` themselves.
    method
        Optical flow method (:data:`FLOW_METHODS`).
    exclude
        ``(N, H, W)`` bool: pixels of view ``t`` left out as well (for example a border
        strip); None: none.
    flows
        Precomputed :func:`flow_pairs` (then ``flow_views`` and ``method`` are unused).

    Returns
    -------
    WarpError
    """
    array = np.asarray(views)
    if array.ndim != 4 or array.shape[0] < 2:
        raise InputError(f"warp error needs (N ≥ 2, H, W, 3) views, not {array.shape}")
    if flows is None:
        reference = array if flow_views is None else np.asarray(flow_views)
        if reference.shape != array.shape:
            raise InputError(f"flow views {reference.shape} differ from views {array.shape}")
        flows = flow_pairs(reference, method=method)
    if len(flows) != array.shape[0] - 1:
        raise InputError(f"{len(flows)} flow pairs for {array.shape[0]} views")
    errors: list[float] = []
    kept: list[float] = []
    for t in range(array.shape[0] - 1):
        forward, keep = flows[t].forward, flows[t].keep.copy()
        if exclude is not None:
            keep &= ~exclude[t]
        warped = _sample(array[t + 1].astype(np.float32) / 255.0, forward)
        diff = (warped - array[t].astype(np.float32) / 255.0) ** 2
        weight = np.repeat(keep[:, :, None], diff.shape[2], axis=2)
        total = float(weight.sum())
        errors.append(float((diff * weight).sum() / total) if total else math.nan)
        kept.append(float(keep.mean()))
    return WarpError(
        mean=float(np.nanmean(errors)) if not all(math.isnan(e) for e in errors) else math.nan,
        pairs=tuple(errors),
        valid_fraction=float(np.mean(kept)),
    )
