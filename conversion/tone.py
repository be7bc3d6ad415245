"""Pre-compensate an output image for the panel's measured tone response.

Convention
----------
A pixel value ``i`` of the content (encoded for the **target** curve ``T``, sRGB by
default: ordinary pictures are sRGB-encoded) is meant to be shown as the relative light
``T(i)``. The panel turns the code ``o`` it receives into the relative light ``R_c(o)``,
per channel ``c`` (:class:`lfd.profiles.model.ChannelTone`, measured by ``lfd calibrate``:
``R_c(0) = 0`` at the panel's black, ``R_c(1) = 1`` at its white; a gamma ``o**γ`` or a
1D LUT sampled uniformly over ``o``). So the code to send is::

    o = R_c⁻¹(T(i))                                                              (1)

with ``i, o`` normalised to ``[0, 1]`` (``value / 255`` or ``/ 65535``) and ``o`` rounded
to the nearest code. A panel whose response already equals the target gets its image
back unchanged. Light is relative to the panel's own black and white (the black level
is not lifted or crushed; like BT.1886 with ``L_B`` taken as the panel's).

Target curves ``T``: ``"srgb"`` (IEC 61966-2-1 EOTF: ``i/12.92`` for ``i ≤ 0.04045``,
else ``((i + 0.055)/1.055)**2.4``), ``"gamma:G"`` (``i**G``), ``"linear"``. They are
written out in numpy (colour-science's ``colour.models.eotf_sRGB`` is the same formula)
so this module stays light and never imports :mod:`calibration`.

Public API
----------
- :func:`apply_tone_response` ``(image, tone, *, target="srgb") -> same shape and dtype``:
  one table lookup per channel (``2**bits`` entries).
- :func:`apply_tone_response_reference`: the plain per-pixel float64 form of (1).
- :func:`compensation_curve` ``(tone, values, *, target) -> (N, 3)``: (1) on floats.
- :func:`channel_response`, :func:`inverse_channel_response`: ``R_c`` and ``R_c⁻¹``.
- :func:`target_eotf`: ``T``.

References
----------
IEC 61966-2-1:1999 (sRGB); ITU-R BT.1886 (relative black); calibration-notes.md §4.3.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from lfd.errors import InputError
from lfd.profiles.model import ChannelTone, ToneResponse

__all__ = [
    "apply_tone_response",
    "apply_tone_response_reference",
    "channel_response",
    "compensation_curve",
    "inverse_channel_response",
    "target_eotf",
]


def _target_gamma(target: str) -> float | None:
    if target.startswith("gamma:"):
        try:
            value = float(target.split(":", 1)[1])
        except ValueError:
            value = float("nan")
        if not 0.1 < value < 10:
            raise InputError(f"target curve {target!r}: the gamma must be a number in (0.1, 10)")
        return value
    if target in ("srgb", "linear"):
        return None
    raise InputError(f"unknown target curve {target!r} (use 'srgb', 'gamma:2.2' or 'linear')")


def target_eotf(values: NDArray[np.floating], target: str = "srgb") -> NDArray[np.float64]:
    """The target curve ``T``: encoded ``[0, 1]`` to relative light ``[0, 1]`` (module docstring).

    Raises
    ------
    InputError
        An unknown target name.
    """
    gamma = _target_gamma(target)
    v = np.clip(np.asarray(values, dtype=np.float64), 0.0, 1.0)
    if gamma is not None:
        return v**gamma
    if target == "linear":
        return v
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def _lut(channel: ChannelTone) -> NDArray[np.float64]:
    assert channel.lut is not None
    return np.asarray(channel.lut, dtype=np.float64)


def channel_response(channel: ChannelTone, codes: NDArray[np.floating]) -> NDArray[np.float64]:
    """``R_c``: the panel's relative light for normalised codes ``[0, 1]``, any shape.

    Gamma: ``o**γ``; LUT: linear interpolation of the table sampled at ``k/(n−1)``.
    """
    o = np.clip(np.asarray(codes, dtype=np.float64), 0.0, 1.0)
    if channel.gamma is not None:
        return o**channel.gamma
    lut = _lut(channel)
    return np.interp(o, np.linspace(0.0, 1.0, lut.size), lut)


def inverse_channel_response(
    channel: ChannelTone, light: NDArray[np.floating]
) -> NDArray[np.float64]:
    """``R_c⁻¹``: the normalised code that makes the relative light ``light``, any shape.

    Gamma: ``y**(1/γ)``. LUT: the inverse of its piecewise-linear interpolation (the
    table is made non-decreasing first; a flat run maps to its first code). Light
    outside the table's range clamps to its ends.
    """
    y = np.clip(np.asarray(light, dtype=np.float64), 0.0, 1.0)
    if channel.gamma is not None:
        return y ** (1.0 / channel.gamma)
    lut = np.maximum.accumulate(_lut(channel))
    # Strictly increasing for np.interp (a flat run keeps its first code).
    lut = lut + np.arange(lut.size) * 1e-12
    return np.interp(y, lut, np.linspace(0.0, 1.0, lut.size))


def _channels(tone: ToneResponse) -> tuple[ChannelTone, ChannelTone, ChannelTone]:
    return (tone.red, tone.green, tone.blue)


def compensation_curve(
    tone: ToneResponse, values: NDArray[np.floating], *, target: str = "srgb"
) -> NDArray[np.float64]:
    """Equation (1) on normalised values: ``(N,)`` inputs to ``(N, 3)`` codes in ``[0, 1]``.

    Raises
    ------
    InputError
        An unknown target name.
    """
    light = target_eotf(np.asarray(values, dtype=np.float64).ravel(), target)
    return np.stack([inverse_channel_response(c, light) for c in _channels(tone)], axis=-1)


def _check_image(image: Any) -> NDArray[Any]:
    array = np.asarray(image)
    if array.ndim != 3 or array.shape[2] != 3 or array.dtype not in (np.uint8, np.uint16):
        raise InputError(
            f"tone compensation needs an (H, W, 3) uint8 or uint16 RGB image, not "
            f"{array.shape} {array.dtype}"
        )
    return array


def apply_tone_response(
    image: NDArray[Any], tone: ToneResponse | None, *, target: str = "srgb"
) -> NDArray[Any]:
    """Pre-compensate an RGB image so the panel shows the target tone (equation (1)).

    Parameters
    ----------
    image
        ``(H, W, 3)`` uint8 or uint16 RGB, encoded for ``target``.
    tone
        The panel's measured response (``DisplayProfile.colour``); None returns a copy.
    target
        The curve the content is encoded for: ``"srgb"`` (default), ``"gamma:G"``,
        ``"linear"``.

    Returns
    -------
    NDArray
        The codes to send to the panel, same shape and dtype.

    Raises
    ------
    InputError
        Not an ``(H, W, 3)`` uint8/uint16 image, or an unknown target.

    Notes
    -----
    One table of ``2**bits`` entries per channel, then a lookup: the same numbers as
    :func:`apply_tone_response_reference` (equation (1) per pixel), bit for bit.
    """
    array = _check_image(image)
    if tone is None:
        return array.copy()
    top = np.iinfo(array.dtype).max
    codes = compensation_curve(tone, np.arange(top + 1) / top, target=target)
    table = np.rint(codes * top).astype(array.dtype)  # (top + 1, 3)
    out = np.empty_like(array)
    for c in range(3):
        np.take(table[:, c], array[:, :, c], out=out[:, :, c])
    return out


def apply_tone_response_reference(
    image: NDArray[Any], tone: ToneResponse | None, *, target: str = "srgb"
) -> NDArray[Any]:
    """Equation (1) evaluated pixel by pixel in float64 (no tables); for tests and checks."""
    array = _check_image(image)
    if tone is None:
        return array.copy()
    top = np.iinfo(array.dtype).max
    out = np.empty_like(array)
    for c, channel in enumerate(_channels(tone)):
        light = target_eotf(array[:, :, c] / top, target)
        out[:, :, c] = np.rint(inverse_channel_response(channel, light) * top)
    return out
