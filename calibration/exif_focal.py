"""The camera's focal length in pixels from a photo's EXIF (for the pose of the markers).

Phones and cameras record ``FocalLengthIn35mmFilm`` (EXIF tag 0xA405, CIPA DC-008-2019
§4.6.5): the focal length a 36 × 24 mm frame would need for the same field of view. The
field of view is the same for the photo's diagonal, so

    f_px = f_35 · d_px / 43.267                                                    (1)

with ``d_px`` the photo's diagonal in pixels and 43.267 mm = √(36² + 24²) the 35 mm
frame's diagonal. (1) holds for a photo scaled down as a whole (the ratio to the diagonal
is kept) and is approximate for a crop to another aspect (the equivalence is defined on the
diagonal). Photos with no such tag give None, and the solver falls back to fitting the focal
length from the board's perspective or to assuming the nominal distance
(:mod:`calibration.pose`).

Two things make (1) inexact for the pose, and each matters: the pitch needs the camera's
distance to ~0.6 % (docs/calibration.md), hence its focal length too.

- The tag is a whole number of millimetres (EXIF type SHORT): ±0.5 mm, uniform, a 1σ of
  ``0.5/√3`` mm (1.1 % at 26 mm).
- ``FocalLengthIn35mmFilm`` is the lens's focal length ``f`` focused at infinity; focused
  on a panel at distance ``u`` its image lies at ``v = f·u/(u − f)`` (the thin-lens
  equation; a phone's lens moves away from the sensor to focus), and the pinhole model
  the pose uses needs ``v``: 1.2 % longer for a 4.6 mm phone lens at 400 mm. With ``f`` in
  mm (EXIF ``FocalLength``, 0x920A) and the distance ``d₀`` that ``f_px`` gives, a face-on
  photo's ``u`` grows with the focal length, so ``v = f_px·(1 + f/d₀)`` exactly
  (:func:`calibration.pose.estimate_pose`'s ``lens_focal_mm``).

:func:`exif_focal` returns both; without ``FocalLength`` the focus cannot be allowed for
(the CLI then treats the focal length as unknown).

Public API
----------
- :class:`ExifFocal`; :func:`exif_focal` ``(path) -> ExifFocal | None``
- :func:`focal_px_from_exif` ``(path) -> float | None``
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

__all__ = ["FRAME_35MM_DIAGONAL_MM", "ExifFocal", "exif_focal", "focal_px_from_exif"]

#: Diagonal of the 36 × 24 mm frame, mm.
FRAME_35MM_DIAGONAL_MM = math.hypot(36.0, 24.0)
#: Equivalent focal lengths believed, mm (outside: a broken tag, ignored).
PLAUSIBLE_35MM_RANGE = (8.0, 2000.0)


@dataclass(frozen=True, slots=True)
class ExifFocal:
    """A photo's focal length from its EXIF (module docstring).

    Attributes
    ----------
    focal_px
        Equation (1), camera px, focused at infinity.
    sigma_px
        1σ of ``focal_px`` from the tag's rounding to whole millimetres, camera px.
    focal_35mm
        The tag, mm.
    lens_mm
        The lens's real focal length (``FocalLength``), mm; None when not recorded.
    """

    focal_px: float
    sigma_px: float
    focal_35mm: float
    lens_mm: float | None


def exif_focal(path: str | os.PathLike[str]) -> ExifFocal | None:
    """A photo's focal length and its uncertainty from EXIF (module docstring).

    Parameters
    ----------
    path
        A JPEG, TIFF, PNG, WebP or HEIF photo (HEIF needs pillow-heif).

    Returns
    -------
    ExifFocal | None
        None when the photo has no EXIF, no ``FocalLengthIn35mmFilm`` or an implausible
        one, or cannot be read by Pillow (the caller reads the pixels itself and reports
        any real problem).
    """
    try:
        from PIL import ExifTags, Image, UnidentifiedImageError
    except ImportError:
        return None
    if str(path).lower().endswith((".heic", ".heif")):
        try:
            import pillow_heif

            pillow_heif.register_heif_opener()
        except ImportError:
            return None
    try:
        with Image.open(path) as image:
            width, height = image.size
            exif = image.getexif().get_ifd(ExifTags.IFD.Exif)
            value = exif.get(ExifTags.Base.FocalLengthIn35mmFilm)
            lens = exif.get(ExifTags.Base.FocalLength)
    except (OSError, UnidentifiedImageError, ValueError, SyntaxError):
        return None
    try:
        focal_35 = float(value)
    except (TypeError, ValueError):
        return None
    low, high = PLAUSIBLE_35MM_RANGE
    if not (low <= focal_35 <= high) or width < 1 or height < 1:
        return None
    try:
        lens_mm: float | None = float(lens)
    except (TypeError, ValueError, ZeroDivisionError):
        lens_mm = None
    if lens_mm is not None and not 0 < lens_mm <= focal_35:  # a sensor is no larger than 35 mm
        lens_mm = None
    per_mm = math.hypot(width, height) / FRAME_35MM_DIAGONAL_MM
    return ExifFocal(focal_35 * per_mm, 0.5 / math.sqrt(3.0) * per_mm, focal_35, lens_mm)


def focal_px_from_exif(path: str | os.PathLike[str]) -> float | None:
    """The focal length in pixels of a photo, from its EXIF 35 mm-equivalent focal length.

    Parameters
    ----------
    path
        A JPEG, TIFF, PNG, WebP or HEIF photo (HEIF needs pillow-heif).

    Returns
    -------
    float | None
        Equation (1) in the module docstring, camera pixels, focused at infinity; None as
        for :func:`exif_focal`.
    """
    found = exif_focal(path)
    return None if found is None else found.focal_px
