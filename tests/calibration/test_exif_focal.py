"""Focal length in pixels from a photo's EXIF 35 mm-equivalent focal length."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from PIL import ExifTags, Image

from calibration.exif_focal import FRAME_35MM_DIAGONAL_MM, focal_px_from_exif


def _jpeg(path: Path, size: tuple[int, int], focal_35: int | None) -> Path:
    image = Image.fromarray(np.zeros((size[1], size[0], 3), np.uint8))
    exif = Image.Exif()
    if focal_35 is not None:
        exif.get_ifd(ExifTags.IFD.Exif)[ExifTags.Base.FocalLengthIn35mmFilm] = focal_35
    image.save(path, exif=exif)
    return path


def test_equation_one_on_a_written_tag(tmp_path: Path) -> None:
    path = _jpeg(tmp_path / "markers.jpg", (4032, 3024), 26)
    expected = 26 * math.hypot(4032, 3024) / FRAME_35MM_DIAGONAL_MM
    assert focal_px_from_exif(path) == pytest.approx(expected)
    # An iPhone's 26 mm main camera: 69.4° across the 36 mm side; the diagonal rule is
    # within 5 % of the horizontal one for a 4:3 photo.
    horizontal = 2016 / math.tan(math.atan(18 / 26))
    assert focal_px_from_exif(path) == pytest.approx(horizontal, rel=0.05)


def test_missing_implausible_or_unreadable_gives_none(tmp_path: Path) -> None:
    assert focal_px_from_exif(_jpeg(tmp_path / "a.jpg", (640, 480), None)) is None
    assert focal_px_from_exif(_jpeg(tmp_path / "b.jpg", (640, 480), 3)) is None
    junk = tmp_path / "c.jpg"
    junk.write_bytes(b"not a picture")
    assert focal_px_from_exif(junk) is None
    assert focal_px_from_exif(tmp_path / "missing.jpg") is None


def test_real_phone_photos(shared_data: Path) -> None:
    lens_blur = shared_data / "phone_depth" / "google_lens_blur_dahlias.jpg"  # 34 mm, 1536x2048
    assert focal_px_from_exif(lens_blur) == pytest.approx(
        34 * math.hypot(1536, 2048) / FRAME_35MM_DIAGONAL_MM
    )
    pytest.importorskip("pillow_heif")
    pug = shared_data / "phone_depth" / "pug.heic"  # 26 mm, 4032x3024
    assert focal_px_from_exif(pug) == pytest.approx(3028.66, rel=1e-4)
