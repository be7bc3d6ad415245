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

Public API
----------
- :func:`focal_px_from_exif` ``(path) -> float | None``
"""

from __future__ import annotations

import math
import os

__all__ = ["FRAME_35MM_DIAGONAL_MM", "focal_px_from_exif"]

#: Diagonal of the 36 × 24 mm frame, mm.
FRAME_35MM_DIAGONAL_MM = math.hypot(36.0, 24.0)
#: Equivalent focal lengths believed, mm (outside: a broken tag, ignored).
PLAUSIBLE_35MM_RANGE = (8.0, 2000.0)


def focal_px_from_exif(path: str | os.PathLike[str]) -> float | None:
    """The focal length in pixels of a photo, from its EXIF 35 mm-equivalent focal length.

    Parameters
    ----------
    path
        A JPEG, TIFF, PNG, WebP or HEIF photo (HEIF needs pillow-heif).

    Returns
    -------
    float | None
        Equation (1) in the module docstring, camera pixels; None when the photo has no
        EXIF, no ``FocalLengthIn35mmFilm`` or an implausible one, or cannot be read by
        Pillow (the caller reads the pixels itself and reports any real problem).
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
    except (OSError, UnidentifiedImageError, ValueError, SyntaxError):
        return None
    try:
        focal_35 = float(value)
    except (TypeError, ValueError):
        return None
    low, high = PLAUSIBLE_35MM_RANGE
    if not (low <= focal_35 <= high) or width < 1 or height < 1:
        return None
    return focal_35 * math.hypot(width, height) / FRAME_35MM_DIAGONAL_MM
