"""The YUV fast path (conversion.interlace.fast_yuv) against the plain reference.

The reference is the float64 YUV -> RGB formula of the GPU module, then the float64
reference interlacer; the numba kernel must equal it bit for bit on random planes, odd
sizes (4:2:0 chroma rounding up), both matrices and ranges, flipped subpixels and Gen3
cells.
"""

from __future__ import annotations

import numpy as np
import pytest

from conversion.interlace.fast_yuv import interlace_yuv_fast
from conversion.interlace.gpu import yuv_to_rgb_reference
from conversion.interlace.reference import interlace_reference
from conversion.quilt import QuiltLayout
from lfd.errors import InputError
from tests.conversion.test_interlace import make_params

CELLS = (
    (0.0, 0.0, 0.34, 0.0, 0.67, 0.0),
    (0.0, 0.5, 0.34, 0.5, 0.67, 0.5),
)


def random_planes(
    rng: np.random.Generator, width: int, height: int, chroma: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    size = ((height + 1) // 2, (width + 1) // 2) if chroma == "420" else (height, width)
    y = rng.integers(0, 256, (height, width), dtype=np.uint8)
    return y, *(rng.integers(0, 256, size, dtype=np.uint8) for _ in range(2))


@pytest.mark.parametrize(
    ("chroma", "matrix", "colour_range", "flip_subp", "cells"),
    [
        ("420", "bt709", "tv", False, ()),
        ("420", "bt601", "pc", True, ()),
        ("444", "bt709", "pc", False, CELLS),
        ("444", "bt601", "tv", True, ()),
    ],
)
def test_equals_the_reference_on_random_planes(
    chroma: str, matrix: str, colour_range: str, flip_subp: bool, cells: tuple
) -> None:
    rng = np.random.default_rng(len(cells) + 7 * flip_subp + (chroma == "420"))
    params = make_params(
        73,
        41,
        pitch=47.6,
        slope=-5.3,
        center=0.37,
        dpi=324.0,
        inv_view=True,
        flip_subp=flip_subp,
        cell_pattern_mode=1 if cells else 0,
        cells=cells,
    )
    layout = QuiltLayout(5, 3, 5 * 19, 3 * 23, 0.75)  # odd quilt size: chroma rounds up
    y, u, v = random_planes(rng, layout.width, layout.height, chroma)
    rgb = yuv_to_rgb_reference(y, u, v, matrix=matrix, range=colour_range)
    expected = interlace_reference(rgb, params, layout)
    out = np.full_like(expected, 7)
    result = interlace_yuv_fast(y, u, v, params, layout, matrix=matrix, range=colour_range, out=out)
    assert result is out
    assert np.array_equal(result, expected)
    # Into the RGB channels of an RGBX buffer (the player's upload layout): X untouched.
    rgbx = np.full((*expected.shape[:2], 4), 9, np.uint8)
    interlace_yuv_fast(
        y, u, v, params, layout, matrix=matrix, range=colour_range, out=rgbx[:, :, :3]
    )
    assert np.array_equal(rgbx[:, :, :3], expected) and np.all(rgbx[:, :, 3] == 9)


def test_planes_of_another_size_than_the_layout_are_refused() -> None:
    params = make_params(16, 8, pitch=40.0, slope=-5.0, center=0.1, dpi=300.0, inv_view=False)
    layout = QuiltLayout(2, 2, 40, 20, 1.0)
    y, u, v = random_planes(np.random.default_rng(0), 42, 20, "420")
    with pytest.raises(InputError, match="the Y plane is 42x20, the quilt layout 40x20"):
        interlace_yuv_fast(y, u, v, params, layout)
    y, u, v = random_planes(np.random.default_rng(0), 40, 20, "420")
    with pytest.raises(InputError, match="the U plane"):
        interlace_yuv_fast(y, u[:-1], v, params, layout)
    with pytest.raises(InputError, match="unknown YUV matrix"):
        interlace_yuv_fast(y, u, v, params, layout, matrix="bt2020")


def test_read_only_strided_planes_as_the_decoder_hands_them_give_the_same_image() -> None:
    # The playback reader passes views of FFmpeg's buffers: rows padded to the line size,
    # not writeable. Same codes as from contiguous copies of them.
    rng = np.random.default_rng(11)
    params = make_params(37, 29, pitch=47.6, slope=-5.3, center=0.2, dpi=324.0, inv_view=True)
    layout = QuiltLayout(3, 2, 3 * 21, 2 * 17, 0.75)
    padded = [
        rng.integers(0, 256, (rows, columns + 13), dtype=np.uint8)
        for rows, columns in ((34, 63), (17, 32), (17, 32))
    ]
    views = [plane[:, : plane.shape[1] - 13] for plane in padded]
    for view in views:
        view.flags.writeable = False
    expected = interlace_reference(yuv_to_rgb_reference(*views), params, layout)
    assert not views[0].flags.c_contiguous
    assert np.array_equal(interlace_yuv_fast(*views, params, layout), expected)
