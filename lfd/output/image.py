"""What ``lfd show`` puts on the panel: a native panel image, read as is, or an interlaced quilt.

Public API
----------
- :func:`load_panel_image`: an image file as the ``(H, W, 3)`` uint8 RGB array the panel
  shows, with no conversion at all (no colour management, no EXIF rotation, no scaling).
- :func:`prepare_panel_image`: a quilt file interlaced for a profile's panel.

References
----------
- :mod:`conversion.imageio` (reading), :mod:`conversion.quilt` (the ``_qs{cols}x{rows}``
  name convention), :mod:`conversion.interlace` (quilt -> panel image),
  :func:`lfd.profiles.resolve_profile` (what ``--profile`` means).
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from lfd.errors import BackendUnavailableError, InputError

if TYPE_CHECKING:
    from lfd.profiles.model import DisplayProfile

__all__ = ["load_panel_image", "prepare_panel_image"]


def _as_8_bit_rgb(image: NDArray[np.generic], path: str) -> NDArray[np.uint8]:
    if image.dtype != np.uint8:
        # Rounding 16-bit samples to 8 would be a conversion this command promises not to do.
        raise InputError(
            f"{image.dtype} samples: a panel shows 8 bits per channel, so convert the image "
            "to 8-bit first",
            path=path,
        )
    if image.ndim == 3 and image.shape[2] == 4:
        if not np.all(image[:, :, 3] == 255):
            raise InputError(
                "the image has transparent pixels; a panel image must be opaque "
                "(flatten it onto a background first)",
                path=path,
            )
        image = image[:, :, :3]
    if image.ndim != 3 or image.shape[2] != 3:
        raise InputError(f"expected an RGB image, got an array of shape {image.shape}", path=path)
    return np.ascontiguousarray(image)


def load_panel_image(path: str | os.PathLike[str]) -> NDArray[np.uint8]:
    """Read a native panel image exactly as stored.

    Parameters
    ----------
    path
        PNG (or any format :func:`conversion.imageio.read_image` reads). Grey images are
        expanded to three equal channels; an alpha channel must be fully opaque.

    Returns
    -------
    NDArray[np.uint8]
        ``(H, W, 3)`` RGB, row 0 at the top, sample values as stored in the file.

    Raises
    ------
    InputError
        Missing or unreadable file, 16-bit samples, or transparent pixels.
    """
    from conversion.imageio import read_image

    image = read_image(path, alpha="keep")
    return _as_8_bit_rgb(image, str(path))


def prepare_panel_image(
    path: str | os.PathLike[str], profile_name: str | DisplayProfile
) -> NDArray[np.uint8]:
    """Interlace a quilt for the panel a profile describes.

    Parameters
    ----------
    path
        The quilt image. Its layout comes from a ``_qs{cols}x{rows}a{aspect}`` tag in the
        file name, or else from the profile's recommended quilt (``viewing.quilt``).
    profile_name
        Anything ``--profile`` accepts (a profile file, a stored serial, a model id), or a
        profile (e.g. the detected panel's).

    Returns
    -------
    NDArray[np.uint8]
        ``(panel.height, panel.width, 3)`` RGB, the native panel image.

    Raises
    ------
    BackendUnavailableError
        When the interlacer or the profile modules are not installed.
    ProfileError
        The profile cannot be found or is invalid.
    InputError
        The quilt cannot be read, or its layout is unknown or does not fit it.
    """
    # Imported here: the interlacer pulls in numba, which `lfd show IMAGE` never needs.
    try:
        from conversion.interlace import interlace
        from conversion.quilt import parse_quilt_name, read_quilt
        from lfd.profiles import render_parameters, resolve_profile
    except ImportError as error:
        raise BackendUnavailableError(
            "interlace",
            reason=f"cannot import the quilt interlacer ({error})",
            hint="reinstall lfd",
        ) from error
    profile = resolve_profile(profile_name) if isinstance(profile_name, str) else profile_name
    if parse_quilt_name(path) is None:
        preset = profile.viewing.quilt
        quilt, layout = read_quilt(
            path, columns=preset.columns, rows=preset.rows, aspect=preset.aspect
        )
    else:
        quilt, layout = read_quilt(path)
    panel_image = interlace(quilt, render_parameters(profile), layout)
    if profile.colour is not None:
        from conversion.tone import apply_tone_response

        panel_image = apply_tone_response(panel_image, profile.colour)
    return _as_8_bit_rgb(np.asarray(panel_image), str(path))
