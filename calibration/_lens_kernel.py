"""Numba kernel of the lenticular lens model (used by :mod:`calibration.simulate`).

For one output channel ``k`` and one pixel row ``y``, a lenticule is the run of
subpixels with the same ``floor(z)``. Seen from a direction it shows, over its whole
width, the crosstalk-weighted mean of its subpixels' light::

    V_n = Σ_j w_j E_j / Σ_j w_j,   w_j = ½[erf((d_j + h/2)/(√2σ)) − erf((d_j − h/2)/(√2σ))]

with ``d_j = frac(z_j − z_s + ½) − ½`` the circular phase distance between the
subpixel and the seen phase ``z_s`` (:mod:`calibration.viewpoint`), ``σ`` the
crosstalk kernel (lens periods) and ``h = |P|/(3W)`` the phase a subpixel spans: a
Gaussian kernel integrated over the subpixel's width. Pixel ``x`` of the row then
shows ``V`` of the lenticule its centre lies under, ``floor(z(x, y))``.
"""

from __future__ import annotations

import math

import numpy as np

from conversion._numba_loading import numba

__all__ = ["lens_response_kernel"]


@numba.njit(cache=True, inline="always")
def _cell(x: int, y: int, height: int, mode: int, n_cells: int) -> int:
    # holoplaycore.js GetCellForPixel with py counted from the bottom (looking-glass-notes §4.3).
    py = height - 1 - y
    if mode == 1:
        c = (x + py) % 2
    elif mode == 2:
        c = x % 2
    elif mode == 3:
        c = (py + 2 * (x % 2)) % 4
    elif mode == 4:
        c = py % 2
    else:
        c = 0
    return c % n_cells


@numba.njit(cache=True, inline="always")
def _z(
    x: float, y: float, p: float, q: float, center: float, w: int, h: int, d: np.ndarray
) -> float:
    u = (x + 0.5) / w
    v = 1.0 - (y + 0.5) / h
    bx = (x - (w - 1) / 2.0) / (w / 2.0)
    by = (y - (h - 1) / 2.0) / (h / 2.0)
    return p * u + q * v - center + d[0] * bx * bx + d[1] * bx * by + d[2] * by * by


@numba.njit(cache=True, parallel=True)
def lens_response_kernel(
    height: int,
    width: int,
    plane: np.ndarray,
    offsets: np.ndarray,
    mode: int,
    deformation: np.ndarray,
    seen: np.ndarray,
    sigma: float,
    bins_per_row: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The lens's response as a sparse linear map from subpixel light to pixel radiance.

    ``plane`` is ``(P, Q, center)``; ``offsets`` ``(n_cells, 3, 2)`` subpixel offsets
    (px, x right, y down); ``seen`` ``(s0, sx, sy)``; ``sigma`` the crosstalk σ (lens
    periods); ``bins_per_row`` bounds the lenticules on one row (``|P|`` plus margin).

    Returns ``(weight, subpixel_bin, pixel_bin)``, each ``(H, W, 3)``: subpixel ``j``
    adds ``weight_j · E_j`` to lenticule bin ``subpixel_bin_j`` (weights of a bin sum
    to 1), and pixel ``(y, x)`` of channel ``k`` shows bin ``pixel_bin``. Bins are
    numbered ``(3·y + k)·bins_per_row + n − n_min(y, k)``.
    """
    p, q, center = plane[0], plane[1], plane[2]
    n_cells = offsets.shape[0]
    half = abs(p) / (3.0 * width) / 2.0
    scale = 1.0 / (math.sqrt(2.0) * sigma)
    weight = np.empty((height, width, 3), dtype=np.float32)
    sub_bin = np.empty((height, width, 3), dtype=np.int32)
    pix_bin = np.empty((height, width, 3), dtype=np.int32)
    for y in numba.prange(height):
        zpix = np.empty(width)
        zsub = np.empty(width)
        wrow = np.empty(width)
        den = np.zeros(bins_per_row)
        for x in range(width):
            zpix[x] = _z(x, y, p, q, center, width, height, deformation)
        for k in range(3):
            lo = 1 << 60
            for x in range(width):
                cell = _cell(x, y, height, mode, n_cells)
                zsub[x] = _z(
                    x + offsets[cell, k, 0], y + offsets[cell, k, 1], p, q, center,
                    width, height, deformation,
                )  # fmt: skip
                lo = min(lo, math.floor(zsub[x]), math.floor(zpix[x]))
            den[:] = 0.0
            base = (3 * y + k) * bins_per_row
            for x in range(width):
                zs = seen[0] + seen[1] * x + seen[2] * y
                t = zsub[x] - zs + 0.5
                d = t - math.floor(t) - 0.5
                wrow[x] = 0.5 * (math.erf((d + half) * scale) - math.erf((d - half) * scale))
                b = min(math.floor(zsub[x]) - lo, bins_per_row - 1)
                den[b] += wrow[x]
                sub_bin[y, x, k] = base + b
            for x in range(width):
                b = sub_bin[y, x, k] - base
                weight[y, x, k] = wrow[x] / den[b] if den[b] > 0 else 0.0
            for x in range(width):
                b = min(math.floor(zpix[x]) - lo, bins_per_row - 1)
                if den[b] <= 1e-12:
                    # No subpixel of this channel under the lenticule here (a row's end):
                    # show the neighbouring lenticule.
                    if b > 0 and den[b - 1] > 1e-12:
                        b -= 1
                    elif b + 1 < bins_per_row and den[b + 1] > 1e-12:
                        b += 1
                pix_bin[y, x, k] = base + b
    return weight, sub_bin, pix_bin


@numba.njit(cache=True, parallel=True)
def apply_response_kernel(
    weight: np.ndarray,
    sub_bin: np.ndarray,
    pix_bin: np.ndarray,
    pattern: np.ndarray,
    lut: np.ndarray,
    bins_per_row: int,
) -> np.ndarray:
    """Radiance ``(H, W, 3)`` float32 of a lens response applied to a uint8 pattern.

    ``lut`` maps the pattern's codes to subpixel light (the panel's tone curve). Each
    row's bins are its own (``(3·y + k)·bins_per_row + …``), so rows run in parallel.
    """
    height, width = weight.shape[0], weight.shape[1]
    out = np.empty((height, width, 3), dtype=np.float32)
    for y in numba.prange(height):
        acc = np.zeros(3 * bins_per_row)
        base = 3 * y * bins_per_row
        for x in range(width):
            for k in range(3):
                acc[sub_bin[y, x, k] - base] += weight[y, x, k] * lut[pattern[y, x, k]]
        for x in range(width):
            for k in range(3):
                out[y, x, k] = acc[pix_bin[y, x, k] - base]
    return out
