"""Reading a native panel image as stored, and interlacing a quilt for ``--profile``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conversion.imageio import write_image
from lfd.errors import InputError, ProfileNotFoundError
from lfd.output.image import load_panel_image, prepare_panel_image


def test_rgb_png_is_read_byte_for_byte(tmp_path: Path) -> None:
    image = np.random.default_rng(0).integers(0, 256, (7, 5, 3), dtype=np.uint8)
    loaded = load_panel_image(write_image(tmp_path / "panel.png", image))
    assert loaded.dtype == np.uint8 and loaded.flags.c_contiguous
    assert np.array_equal(loaded, image)


def test_grey_is_expanded_and_opaque_alpha_dropped(tmp_path: Path) -> None:
    grey = np.arange(12, dtype=np.uint8).reshape(3, 4)
    assert np.array_equal(
        load_panel_image(write_image(tmp_path / "grey.png", grey)),
        np.repeat(grey[:, :, None], 3, 2),
    )
    rgba = np.random.default_rng(1).integers(0, 256, (3, 4, 4), dtype=np.uint8)
    rgba[:, :, 3] = 255
    assert np.array_equal(
        load_panel_image(write_image(tmp_path / "opaque.png", rgba)), rgba[:, :, :3]
    )


def test_transparent_and_16_bit_images_are_refused(tmp_path: Path) -> None:
    rgba = np.full((2, 2, 4), 255, dtype=np.uint8)
    rgba[1, 1, 3] = 254
    with pytest.raises(InputError, match="transparent pixels"):
        load_panel_image(write_image(tmp_path / "alpha.png", rgba))
    deep = np.full((2, 2, 3), 40000, dtype=np.uint16)
    with pytest.raises(InputError, match="uint16 samples: a panel shows 8 bits per channel"):
        load_panel_image(write_image(tmp_path / "deep.png", deep))
    with pytest.raises(InputError, match="no such file"):
        load_panel_image(tmp_path / "missing.png")


def quilt_for_portrait(seed: int) -> np.ndarray:
    # 8x6 tiles of 40x60: a small quilt with the Portrait's layout (and 0.75 view aspect).
    return np.random.default_rng(seed).integers(0, 256, (360, 320, 3), dtype=np.uint8)


def test_quilt_is_interlaced_for_the_profiles_panel(tmp_path: Path) -> None:
    from conversion.interlace.reference import interlace_reference
    from conversion.quilt import QuiltLayout
    from lfd.profiles import render_parameters, resolve_profile

    quilt = quilt_for_portrait(seed=2)
    path = write_image(tmp_path / "scene_qs8x6a0.75.png", quilt)
    panel_image = prepare_panel_image(path, "lkg-portrait")

    params = render_parameters(resolve_profile("lkg-portrait"))
    expected = interlace_reference(quilt, params, QuiltLayout(8, 6, 320, 360, 0.75))
    assert panel_image.shape == (2048, 1536, 3) and panel_image.dtype == np.uint8
    assert np.array_equal(panel_image, expected)


def test_quilt_without_a_layout_tag_uses_the_profiles_quilt(tmp_path: Path) -> None:
    quilt = quilt_for_portrait(seed=3)
    tagged = prepare_panel_image(write_image(tmp_path / "a_qs8x6a0.75.png", quilt), "lkg-portrait")
    untagged = prepare_panel_image(write_image(tmp_path / "a.png", quilt), "lkg-portrait")
    assert np.array_equal(untagged, tagged)


def test_unknown_profile_is_a_profile_error(tmp_path: Path) -> None:
    path = write_image(tmp_path / "q_qs8x6.png", quilt_for_portrait(seed=4))
    with pytest.raises(ProfileNotFoundError, match="no profile named 'lkg-nonesuch'"):
        prepare_panel_image(path, "lkg-nonesuch")
