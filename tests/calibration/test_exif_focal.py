"""Focal length in pixels from a photo's EXIF 35 mm-equivalent focal length."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from PIL import ExifTags, Image

from calibration.exif_focal import FRAME_35MM_DIAGONAL_MM, exif_focal, focal_px_from_exif


def _jpeg(
    path: Path, size: tuple[int, int], focal_35: int | None, lens_mm: float | None = None
) -> Path:
    image = Image.fromarray(np.zeros((size[1], size[0], 3), np.uint8))
    exif = Image.Exif()
    if focal_35 is not None:
        exif.get_ifd(ExifTags.IFD.Exif)[ExifTags.Base.FocalLengthIn35mmFilm] = focal_35
    if lens_mm is not None:
        exif.get_ifd(ExifTags.IFD.Exif)[ExifTags.Base.FocalLength] = lens_mm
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


def test_rounding_and_the_lens_focal_length(tmp_path: Path) -> None:
    # The tag is whole millimetres: ±0.5 mm uniform, 1σ 0.5/√3 mm, 1.1 % at 26 mm.
    found = exif_focal(_jpeg(tmp_path / "m.jpg", (4032, 3024), 26, 5.7))
    assert found is not None and found.focal_35mm == 26 and found.lens_mm == pytest.approx(5.7)
    per_mm = math.hypot(4032, 3024) / FRAME_35MM_DIAGONAL_MM
    assert found.focal_px == pytest.approx(26 * per_mm)
    assert found.sigma_px / found.focal_px == pytest.approx(0.5 / math.sqrt(3) / 26)
    # No FocalLength, or one longer than the 35 mm equivalent (no sensor is larger): unknown.
    assert exif_focal(_jpeg(tmp_path / "a.jpg", (640, 480), 26)).lens_mm is None  # type: ignore[union-attr]
    assert exif_focal(_jpeg(tmp_path / "b.jpg", (640, 480), 26, 30.0)).lens_mm is None  # type: ignore[union-attr]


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
    assert exif_focal(lens_blur).lens_mm == pytest.approx(4.6)  # type: ignore[union-attr]
    pytest.importorskip("pillow_heif")
    pug = shared_data / "phone_depth" / "pug.heic"  # 26 mm, 4032x3024
    assert focal_px_from_exif(pug) == pytest.approx(3028.66, rel=1e-4)
    assert exif_focal(pug).lens_mm == pytest.approx(5.7)  # type: ignore[union-attr]
