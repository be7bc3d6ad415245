"""Embedded depth: the photo decoded at a reduced scale beside the depth reader."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from conversion.depth.embedded import _decode_for_refinement, picture_with_embedded_depth
from conversion.depth.guided import working_shape
from conversion.inputs import load_picture
from tests.conversion.test_embedded_depth import gdepth_jpeg


def photo(height: int, width: int) -> np.ndarray:
    rng = np.random.default_rng(4)
    noise = cv2.GaussianBlur(rng.random((height, width, 3)).astype(np.float32), (0, 0), 3.0)
    return (255 * (noise - noise.min()) / (noise.max() - noise.min())).astype(np.uint8)


def test_reduced_decode_matches_full_decode_then_resize(tmp_path: Path) -> None:
    picture = photo(2400, 1800)  # reduced by 2 to 1200x900, then area-resized to 1024x768
    ok, data = cv2.imencode(".jpg", picture[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, 95])
    assert ok
    (tmp_path / "p.jpg").write_bytes(data.tobytes())
    reduced = _decode_for_refinement(tmp_path / "p.jpg")
    height, width = working_shape(2400, 1800)
    full = cv2.resize(
        load_picture(tmp_path / "p.jpg"), (width, height), interpolation=cv2.INTER_AREA
    )
    assert reduced.shape == full.shape == (1024, 768, 3)
    difference = np.abs(reduced.astype(int) - full.astype(int))
    assert difference.mean() < 1.5 and np.percentile(difference, 99) < 8


def test_small_photos_are_decoded_in_full(tmp_path: Path) -> None:
    picture = photo(300, 200)
    ok, data = cv2.imencode(".png", picture[:, :, ::-1])
    assert ok
    (tmp_path / "p.png").write_bytes(data.tobytes())
    assert np.array_equal(_decode_for_refinement(tmp_path / "p.png"), picture)


def test_gdepth_photo_with_depth_comes_back_at_the_working_size(tmp_path: Path) -> None:
    picture = photo(1600, 1200)
    codes = np.full((400, 300), 200, np.uint8)
    codes[100:300, 80:220] = 10  # dark = near
    (tmp_path / "g.jpg").write_bytes(gdepth_jpeg(picture, codes))
    decoded, depth, notes = picture_with_embedded_depth(tmp_path / "g.jpg")
    assert decoded is not None and depth is not None
    assert decoded.shape[:2] == depth.values.shape == working_shape(1600, 1200)
    assert "GDepth" in notes[0]
    near = depth.values[400:800, 300:600].mean()
    far = depth.values[:150, :150].mean()
    assert near > far  # 1/d: the dark box is near
