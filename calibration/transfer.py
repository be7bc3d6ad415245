"""Tone curves of the panel and the camera: encoded value <-> relative linear light.

A curve is named by a string: ``"srgb"`` (IEC 61966-2-1), ``"linear"``, or
``"gamma:G"`` (a pure power law ``L = V**G``, e.g. ``"gamma:2.2"``). The formulas are
the ones colour-science implements (``colour.models.eotf_sRGB``, ``gamma_function``;
calibration-notes.md §5); they are written out here in numpy so the simulator and the
solver run on float32 images without converting them.

Public API
----------
- :func:`decode` ``(values, curve) -> linear``: encoded ``[0, 1]`` to linear light ``[0, 1]``
- :func:`encode` ``(linear, curve) -> values``: the inverse
- :func:`check_curve` ``(curve) -> str``

References
----------
IEC 61966-2-1:1999 (sRGB); colour-science 0.4 ``colour.models.eotf_sRGB``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from lfd.errors import InputError

__all__ = ["check_curve", "decode", "encode"]


def _gamma(curve: str) -> float | None:
    if curve.startswith("gamma:"):
        try:
            value = float(curve.split(":", 1)[1])
        except ValueError:
            value = float("nan")
        if not 0.1 < value < 10:
            raise InputError(f"tone curve {curve!r}: the gamma must be a number in (0.1, 10)")
        return value
    return None


def check_curve(curve: str) -> str:
    """Return ``curve`` if it names a known curve, else raise InputError listing the forms."""
    if curve in ("srgb", "linear") or _gamma(curve) is not None:
        return curve
    raise InputError(f"unknown tone curve {curve!r} (use 'srgb', 'linear' or 'gamma:2.2')")


def decode(values: NDArray[np.floating], curve: str) -> NDArray[np.floating]:
    """Encoded values in ``[0, 1]`` to relative linear light (the EOTF).

    sRGB: ``V/12.92`` for ``V ≤ 0.04045``, else ``((V + 0.055)/1.055)**2.4``;
    gamma G: ``V**G``; linear: ``V``. Values are clipped to ``[0, 1]`` first.
    """
    check_curve(curve)
    v = np.clip(values, 0.0, 1.0)
    if curve == "linear":
        return v
    gamma = _gamma(curve)
    if gamma is not None:
        return v**gamma
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4).astype(v.dtype)


def encode(linear: NDArray[np.floating], curve: str) -> NDArray[np.floating]:
    """Relative linear light in ``[0, 1]`` to encoded values (the inverse of :func:`decode`).

    sRGB: ``12.92·L`` for ``L ≤ 0.0031308``, else ``1.055·L**(1/2.4) − 0.055``.
    """
    check_curve(curve)
    v = np.clip(linear, 0.0, 1.0)
    if curve == "linear":
        return v
    gamma = _gamma(curve)
    if gamma is not None:
        return v ** (1.0 / gamma)
    return np.where(v <= 0.0031308, 12.92 * v, 1.055 * v ** (1 / 2.4) - 0.055).astype(v.dtype)
