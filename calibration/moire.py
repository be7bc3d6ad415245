"""Fringe demodulation and fringe-frequency estimation (phase-shifted moiré).

For N frames ``I_j = A + B·cos(Φ + ψ_j)`` with ``ψ_j = 2πj/N`` (N ≥ 3), the complex sum
(calibration-notes.md §2.3)::

    C = Σ_j I_j·e^{−iψ_j} = (N·B/2)·e^{iΦ}                                       (1)

gives the fringe phase ``Φ = arg C`` and its amplitude; the constant ``A`` and anything
common to all frames (the lenticules' own structure) cancels, since ``Σ e^{−iψ_j} = 0``.
The fringe *modulation* ``m = |C| / (N/4·(W − K))`` (``W``, ``K`` the white and black
frames) is the fringe contrast, 1 for a perfect lens.

``C`` is computed per camera pixel, resampled onto a regular grid of panel pixels through
the panel → camera map (:func:`rectify`: the homography, and the camera lens's distortion
when one was modelled, :meth:`calibration.markers.PanelLocation.panel_to_camera`), and
low-passed in panel space with a Gaussian wider across the lenticules (``σ_x ≈ 0.8`` lens
periods, killing the lens-rate carrier by ``exp(−2π²σ²/p²) ≈ 3·10⁻⁶``) than along them
(:func:`lowpass`).

The fringe is then a plane in phase, ``Φ/2π = f_x·x + f_y·y + φ₀`` (cycles; calibration-
notes.md §2.2). :func:`fft_peak` finds ``(f_x, f_y)`` as the peak of the windowed, zero-
padded 2D spectrum (with Gaussian interpolation between bins), and reports the next
highest peak's ratio, which flags an *ambiguous* fringe (a real-valued ``C``, e.g. from
frames that did not change, has two equal peaks at ``±f``). :func:`fit_fringe_plane`
refines by weighted Gauss–Newton on the wrapped phase residual
``r = arg(C·e^{−2πi(f·x + φ₀)})/2π`` (weights ``|C|²``: the phase variance of a point is
∝ 1/|C|² for additive noise).

Public API
----------
- :func:`demodulate` ``(frames, shifts) -> (re, im)``
- :func:`panel_grid` ``(width, height, step, margin) -> (xs, ys)``
- :func:`rectify` ``(images, to_camera, xs, ys) -> (arrays, valid)``
- :func:`lowpass` ``(arrays, valid, sigma_x, sigma_y) -> arrays``
- :func:`fft_peak` ``(field, valid, step) -> (f_x, f_y, peak_ratio)``
- :class:`FringePlane`; :func:`fit_fringe_plane` ``(field, weight, x, y, f0) -> FringePlane``
- :func:`wrap` ``(cycles) -> (-0.5, 0.5]``

References
----------
calibration-notes.md §2.2–2.3, §2.5 (statistical floor of the plane fit); D. Malacara,
*Optical Shop Testing* ch. 14 (phase-shifting interferometry).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = [
    "FringePlane",
    "demodulate",
    "fft_peak",
    "fit_fringe_plane",
    "lowpass",
    "panel_grid",
    "rectify",
    "wrap",
]

FloatArray = NDArray[np.float32] | NDArray[np.float64]


def wrap(cycles: FloatArray | float) -> FloatArray:
    """Wrap phases in cycles to ``[−0.5, 0.5)``."""
    return np.asarray(cycles) - np.floor(np.asarray(cycles) + 0.5)


def demodulate(
    frames: Sequence[NDArray[np.float32]], shifts: Sequence[float]
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Real and imaginary parts of equation (1), ``Σ I_j cos ψ_j`` and ``−Σ I_j sin ψ_j``.

    Parameters
    ----------
    frames
        The N linearised frames of one set, each ``(h, w)`` float32.
    shifts
        Their phase shifts ψ_j, radians.
    """
    re = np.zeros_like(frames[0], dtype=np.float32)
    im = np.zeros_like(frames[0], dtype=np.float32)
    for frame, shift in zip(frames, shifts, strict=True):
        re += np.float32(math.cos(shift)) * frame
        im -= np.float32(math.sin(shift)) * frame
    return re, im


def panel_grid(
    width: int, height: int, step: float, margin: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Grid of panel pixel coordinates ``(xs, ys)`` every ``step`` px, ``margin`` px inside."""
    xs = np.arange(margin, width - 1 - margin + 1e-9, step, dtype=np.float64)
    ys = np.arange(margin, height - 1 - margin + 1e-9, step, dtype=np.float64)
    return xs, ys


def rectify(
    images: Sequence[NDArray[np.float32]],
    to_camera: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    xs: NDArray[np.float64],
    ys: NDArray[np.float64],
    *,
    interpolation: int = cv2.INTER_LINEAR,
) -> tuple[list[NDArray[np.float32]], NDArray[np.bool_]]:
    """Sample camera images at the panel grid points (bilinear), ``(len(ys), len(xs))`` each.

    Parameters
    ----------
    images
        Camera images, ``(h, w)`` float32 each.
    to_camera
        Panel → camera: a map of ``(n, 2)`` panel points to ``(n, 2)`` camera points
        (:meth:`~calibration.markers.PanelLocation.panel_to_camera`: the homography, then
        a modelled lens distortion).
    xs, ys
        The grid's panel coordinates, px.
    interpolation
        OpenCV interpolation flag.

    Returns
    -------
    tuple
        The sampled arrays and the mask of grid points that land inside the frame.
    """
    gx, gy = np.meshgrid(xs, ys)
    points = np.stack([gx.ravel(), gy.ravel()], axis=1).astype(np.float64)
    mapped = to_camera(points).astype(np.float32)
    map_x = mapped[:, 0].reshape(gx.shape)
    map_y = mapped[:, 1].reshape(gx.shape)
    h, w = images[0].shape[:2]
    valid = (map_x >= 0) & (map_x <= w - 1) & (map_y >= 0) & (map_y <= h - 1)
    out = [
        cv2.remap(image, map_x, map_y, interpolation, borderMode=cv2.BORDER_REPLICATE)
        for image in images
    ]
    return out, valid


def lowpass(
    arrays: Sequence[NDArray[np.float32]],
    valid: NDArray[np.bool_],
    sigma_x: float,
    sigma_y: float,
) -> list[NDArray[np.float32]]:
    """Gaussian low-pass ``(σ_x, σ_y)`` grid samples, normalised over the valid points."""
    mask = valid.astype(np.float32)
    norm = cv2.GaussianBlur(mask, (0, 0), sigmaX=sigma_x, sigmaY=sigma_y)
    norm = np.where(norm > 1e-6, norm, np.float32(1.0))
    return [
        cv2.GaussianBlur(np.where(valid, a, 0).astype(np.float32), (0, 0), sigma_x, sigmaY=sigma_y)
        / norm
        for a in arrays
    ]


def fft_peak(
    field: NDArray[np.complex64], valid: NDArray[np.bool_], step: float
) -> tuple[float, float, float]:
    """Dominant fringe frequency of a complex field on a grid, and the ambiguity ratio.

    Parameters
    ----------
    field
        ``(ny, nx)`` complex fringe field (best normalised to unit modulation).
    valid
        ``(ny, nx)`` mask of points to use.
    step
        Grid spacing, panel pixels.

    Returns
    -------
    tuple[float, float, float]
        ``(f_x, f_y)`` in cycles per panel pixel (Gaussian-interpolated between bins of
        a 4× zero-padded Hann-windowed FFT), and the magnitude ratio of the highest
        other peak (outside the main lobe) to the main one: near 1 means ambiguous.
    """
    ny, nx = field.shape
    window = np.outer(np.hanning(ny), np.hanning(nx)) * valid
    data = np.where(valid, field, 0) * window
    py = 1 << math.ceil(math.log2(4 * ny))
    px = 1 << math.ceil(math.log2(4 * nx))
    spectrum = np.abs(np.fft.fft2(data.astype(np.complex64), s=(py, px)))
    iy, ix = np.unravel_index(int(np.argmax(spectrum)), spectrum.shape)
    peak = float(spectrum[iy, ix])

    def interpolate(m: float, c: float, p: float) -> float:
        lm, lc, lp = (math.log(max(v, 1e-30)) for v in (m, c, p))
        den = lm - 2 * lc + lp
        return 0.5 * (lm - lp) / den if den < 0 else 0.0

    dy = interpolate(spectrum[(iy - 1) % py, ix], peak, spectrum[(iy + 1) % py, ix])
    dx = interpolate(spectrum[iy, (ix - 1) % px], peak, spectrum[iy, (ix + 1) % px])
    fy = np.fft.fftfreq(py, d=step)[iy] + dy / (py * step)
    fx = np.fft.fftfreq(px, d=step)[ix] + dx / (px * step)
    # Exclude the main lobe (±2 bins of the unpadded grid, plus a bin of slack) and
    # take the highest remaining value: a second fringe, or the conjugate of a real field.
    ry, rx = 3 * py // ny + 1, 3 * px // nx + 1
    yy = np.minimum(np.abs(np.arange(py) - iy), py - np.abs(np.arange(py) - iy))
    xx = np.minimum(np.abs(np.arange(px) - ix), px - np.abs(np.arange(px) - ix))
    lobe = (yy[:, None] <= ry) & (xx[None, :] <= rx)
    second = float(np.max(np.where(lobe, 0, spectrum)))
    return float(fx), float(fy), second / peak if peak > 0 else 1.0


@dataclass(frozen=True, slots=True)
class FringePlane:
    """A fitted fringe plane ``Φ/2π = f_x·x + f_y·y + φ₀`` (panel px, cycles).

    Attributes
    ----------
    fx, fy
        Fringe frequency, cycles per panel pixel.
    phase0
        Phase at panel pixel ``(0, 0)``, cycles.
    rms
        Weighted RMS of the wrapped residual, cycles.
    covariance
        ``(3, 3)`` covariance of ``(fx, fy, phase0)`` (before any correlation inflation).
    iterations
        Gauss–Newton iterations run.
    converged
        The last step moved the phase by less than 1e-7 cycles across the grid.
    """

    fx: float
    fy: float
    phase0: float
    rms: float
    covariance: NDArray[np.float64]
    iterations: int
    converged: bool


def fit_fringe_plane(
    field: NDArray[np.complex64],
    weight: NDArray[np.float64],
    x: NDArray[np.float64],
    y: NDArray[np.float64],
    f0: tuple[float, float],
    *,
    max_iterations: int = 20,
) -> FringePlane:
    """Fit a phase plane to a complex fringe field by weighted Gauss–Newton.

    Parameters
    ----------
    field, weight, x, y
        Flat arrays of the same length: complex samples, their weights (``|C|²``) and
        panel coordinates (px).
    f0
        Starting frequency ``(f_x, f_y)``, cycles/px (from :func:`fft_peak`).
    max_iterations
        Gauss–Newton iteration limit.
    """
    xm, ym = float(np.average(x, weights=weight)), float(np.average(y, weights=weight))
    xc, yc = x - xm, y - ym
    extent = float(max(np.ptp(x), np.ptp(y), 1.0))
    fx, fy = f0
    phasor = field * np.exp(-2j * np.pi * (fx * xc + fy * yc))
    pc = float(np.angle(np.sum(weight * phasor))) / (2 * np.pi)
    jac = np.stack([xc, yc, np.ones_like(xc)], axis=1)
    jw = jac * weight[:, None]
    normal = jac.T @ jw
    converged = False
    iterations = 0
    residual = np.zeros_like(xc)
    for iterations in range(1, max_iterations + 1):  # noqa: B007
        model = fx * xc + fy * yc + pc
        residual = wrap(np.angle(field * np.exp(-2j * np.pi * model)) / (2 * np.pi))
        delta = np.linalg.solve(normal, jw.T @ residual)
        fx, fy, pc = fx + delta[0], fy + delta[1], pc + delta[2]
        if abs(delta[0]) * extent + abs(delta[1]) * extent + abs(delta[2]) < 1e-7:
            converged = True
            break
    model = fx * xc + fy * yc + pc
    residual = wrap(np.angle(field * np.exp(-2j * np.pi * model)) / (2 * np.pi))
    wsum = float(weight.sum())
    rms = math.sqrt(float(np.sum(weight * residual**2)) / wsum)
    dof = max(len(x) - 3, 1)
    cov_c = np.linalg.inv(normal) * float(np.sum(weight * residual**2)) / dof
    # Back to phase0 at (0, 0): phase0 = pc − fx·xm − fy·ym.
    t = np.array([[1, 0, 0], [0, 1, 0], [-xm, -ym, 1]], dtype=np.float64)
    covariance = t @ cov_c @ t.T
    return FringePlane(
        float(fx), float(fy), float(pc - fx * xm - fy * ym), rms, covariance, iterations, converged
    )
