"""The camera's response: code → relative linear light, known or recovered from brackets.

A photo's codes ``Z`` are a nonlinear function of the light ``E·Δt`` on the sensor. Tone
is measured in linear light, so the response must be undone: with a **known** curve
(``"srgb"`` for ordinary JPEG/PNG output, ``"linear"`` for RAW-derived images,
``"gamma:G"``; :mod:`calibration.transfer`), or **recovered** from photos of one static
scene at several exposure times (bracketing) by Debevec & Malik's method, which solves
for ``g = ln f⁻¹`` in::

    g(Z_ij) = ln E_i + ln Δt_j                                                   (1)

over sampled pixels ``i`` and exposures ``j`` in least squares with a smoothness term
``λ·Σ g''(z)²`` and a hat weighting of the codes (OpenCV 5
``cv2.createCalibrateDebevec(samples, lambda, random).process(images, times)`` returns
``f⁻¹ = exp g`` as a ``(256, 1, 3)`` table, up to one scale per channel).

The scale does not matter to tone (every measurement is a ratio within a channel).

Public API
----------
- :class:`CameraResponse` ``(table, method)``: ``from_curve``, ``linearise``
- :func:`recover_camera_response` ``(frames, times, *, samples, smoothness) -> CameraResponse``

References
----------
P. Debevec, J. Malik, "Recovering high dynamic range radiance maps from photographs",
SIGGRAPH 1997, eq. (2)–(3); OpenCV 5.1 ``photo`` module (``CalibrateDebevec``);
calibration-notes.md §4.3 item 2.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from calibration.transfer import check_curve, decode
from lfd.errors import CalibrationError

__all__ = ["CameraResponse", "recover_camera_response"]


@dataclass(frozen=True)
class CameraResponse:
    """A camera's inverse response per channel: ``table[code, channel]`` = relative light.

    Attributes
    ----------
    table
        ``(2**bits, 3)`` float64, non-decreasing per channel, any scale per channel.
    method
        How it was obtained (``"srgb"``, ``"debevec (11 exposures, 300 samples)"``, ...).
    """

    table: NDArray[np.float64]
    method: str

    @classmethod
    def from_curve(cls, curve: str, bits: int = 8) -> CameraResponse:
        """A known curve (:func:`calibration.transfer.decode`) as a table of ``2**bits`` codes."""
        check_curve(curve)
        top = (1 << bits) - 1
        column = decode(np.arange(top + 1, dtype=np.float64) / top, curve)
        return cls(np.repeat(column[:, None], 3, axis=1), curve)

    @property
    def bits(self) -> int:
        """8 or 16: the code depth the table covers."""
        return 8 if self.table.shape[0] == 256 else 16

    def linearise(self, image: NDArray[Any]) -> NDArray[np.float32]:
        """Relative linear light of an RGB photo, ``(h, w, 3)`` float32.

        Raises
        ------
        CalibrationError
            The photo's bit depth does not match the table's (a recovered response
            covers 8-bit photos only).
        """
        top = 255 if image.dtype == np.uint8 else 65535
        if top + 1 != self.table.shape[0]:
            raise CalibrationError(
                f"the camera response covers {self.table.shape[0]} codes but the photo is "
                f"{image.dtype}",
                hint="take every photo with the same bit depth (8-bit JPEG/PNG for a "
                "response recovered from brackets)",
            )
        if image.ndim == 2:
            image = np.repeat(image[:, :, None], 3, axis=2)
        table = self.table.astype(np.float32)
        return np.stack([table[:, c][image[:, :, c]] for c in range(3)], axis=-1)


def recover_camera_response(
    frames: Sequence[NDArray[np.uint8]],
    times: Sequence[float],
    *,
    samples: int = 300,
    smoothness: float = 30.0,
) -> CameraResponse:
    """Recover the camera's response from a bracketed static scene (equation (1)).

    Parameters
    ----------
    frames
        ``(h, w, 3)`` uint8 RGB photos of one scene (the wedge), camera fixed.
    times
        Their relative exposure times (any unit; ratios matter), one per frame.
    samples
        Pixels sampled by OpenCV (random; 300 recover an sRGB camera to about 0.5 %).
    smoothness
        Debevec's λ (30: the recovered sRGB curve's RMS error halves against λ = 10).

    Returns
    -------
    CameraResponse
        The table normalised to 1 at code 255, made non-decreasing.

    Raises
    ------
    CalibrationError
        Fewer than 3 frames, mismatched sizes, not 8-bit, times not positive and
        distinct, or a recovered response that is not increasing (the scene moved, or
        the exposures were not applied).
    """
    import cv2

    if len(frames) < 3 or len(frames) != len(times):
        raise CalibrationError(
            f"bracketing needs ≥ 3 photos with one exposure time each ({len(frames)} photos, "
            f"{len(times)} times)",
            hint="photograph the wedge at each bracket's exposure",
        )
    t = np.asarray(times, dtype=np.float32)
    if (t <= 0).any() or len(set(t.tolist())) != t.size:
        raise CalibrationError(
            f"bracket exposure times must be positive and distinct, not {t.tolist()}",
            hint="use the manifest's exposure steps",
        )
    shapes = {f.shape for f in frames}
    if len(shapes) != 1 or any(f.dtype != np.uint8 or f.ndim != 3 for f in frames):
        raise CalibrationError(
            "bracketing photos must be 8-bit RGB of one size",
            hint="take them with the same camera settings except the exposure time",
        )
    order = np.argsort(t)
    images = [np.ascontiguousarray(frames[i]) for i in order]
    calibrate = cv2.createCalibrateDebevec(int(samples), float(smoothness), True)
    cv2.setRNGSeed(1997)  # OpenCV draws the sample positions; make them repeat
    crf = calibrate.process(images, t[order].copy())
    table = np.asarray(crf, dtype=np.float64).reshape(256, 3)
    # A real response rises: compare the mid-tones' (the hat weight's reliable range).
    mid = table[64:224]
    if not (np.isfinite(table).all() and (mid[-1] > 4 * mid[0]).all()):
        raise CalibrationError(
            "the camera response recovered from the brackets does not rise with the code",
            hint="keep the camera and panel still, set the exposure manually for each bracket "
            "and turn off auto exposure and HDR",
        )
    table = np.maximum.accumulate(np.maximum(table, 0.0), axis=0)
    table /= table[-1]
    return CameraResponse(table, f"debevec ({len(frames)} exposures, {samples} samples)")
