"""Quilt layout, file names, tile order (view 0 bottom-left), round trips, view folders."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from conversion.quilt import (
    QuiltLayout,
    QuiltName,
    extract_view,
    format_quilt_name,
    parse_quilt_name,
    quilt_to_views,
    read_quilt,
    read_view_folder,
    tile_origin,
    views_to_quilt,
    write_quilt,
    write_view_folder,
)
from lfd.errors import InputError


@pytest.mark.parametrize(
    ("name", "expected"),
    [
        ("hologram_qs8x6a0.75.png", QuiltName("hologram", 8, 6, 0.75)),
        ("filename_qs8x6a0.75.mp4", QuiltName("filename", 8, 6, 0.75)),
        ("scene_qs5x9.png", QuiltName("scene", 5, 9, None)),
        ("scene_qs5x9a1.png", QuiltName("scene", 5, 9, 1.0)),
        ("dir.with_qs1x1/deep_qs11x6a0.5455.jpg", QuiltName("deep", 11, 6, 0.5455)),
        ("CAPS_QS4X8A1.6.PNG", QuiltName("CAPS", 4, 8, 1.6)),
        ("qs7x7a1.webp", QuiltName("", 7, 7, 1.0)),
        ("two_qs2x2_then_qs5x9a1.78.png", QuiltName("two_qs2x2_then", 5, 9, 1.78)),
    ],
)
def test_parse_quilt_name(name: str, expected: QuiltName) -> None:
    assert parse_quilt_name(name) == expected


@pytest.mark.parametrize("name", ["photo.png", "myqs5x9.png", "x_qs5x9abc.png", "x_qs5.png"])
def test_names_without_a_layout(name: str) -> None:
    assert parse_quilt_name(name) is None


@pytest.mark.parametrize(
    ("name", "reason"),
    [
        ("x_qs0x9.png", "0x9 tiles"),
        ("x_qs0x0a0.png", "0x0 tiles"),
        ("x_qs5x9a0.png", "aspect 0"),
        ("x_qs5x9a0.0.png", "aspect 0"),
    ],
)
def test_impossible_tags_are_refused_with_the_reason(name: str, reason: str) -> None:
    with pytest.raises(InputError, match=reason) as caught:
        parse_quilt_name(name)
    assert "impossible" in str(caught.value) and name in str(caught.value)


@given(
    columns=st.integers(1, 99),
    rows=st.integers(1, 99),
    aspect=st.none() | st.floats(0.01, 100.0),
    stem=st.from_regex(r"[a-z][a-z0-9 _-]{0,12}", fullmatch=True),
)
def test_format_then_parse_round_trips(
    columns: int, rows: int, aspect: float | None, stem: str
) -> None:
    layout = QuiltLayout(columns, rows, columns * 3, rows * 2, aspect)
    parsed = parse_quilt_name(format_quilt_name(stem, layout, ".png"))
    assert parsed is not None
    assert (parsed.columns, parsed.rows) == (columns, rows)
    if aspect is None:
        assert parsed.aspect is None
    else:
        assert parsed.aspect == pytest.approx(aspect, rel=1e-5)


def test_layout_derived_fields() -> None:
    layout = QuiltLayout(5, 9, 4096, 4096)
    assert (layout.tile_width, layout.tile_height, layout.view_count) == (819, 455, 45)
    assert layout.view_aspect == pytest.approx(819 / 455)
    assert QuiltLayout(8, 6, 3360, 3360, 0.75).view_aspect == 0.75
    assert QuiltLayout.from_tiles(8, 6, 420, 560) == QuiltLayout(8, 6, 3360, 3360)


@pytest.mark.parametrize(
    "arguments",
    [(0, 6, 100, 100), (5, 9, 4, 100), (5, 9, 100, 8), (5, 9, 100.0, 100), (True, 1, 9, 9)],
)
def test_invalid_layouts(arguments: tuple) -> None:
    with pytest.raises(InputError):
        QuiltLayout(*arguments)


@pytest.mark.parametrize("aspect", [0.0, -1.0, float("nan"), float("inf")])
def test_invalid_aspect(aspect: float) -> None:
    with pytest.raises(InputError, match="aspect"):
        QuiltLayout(2, 2, 4, 4, aspect)


def test_view_zero_is_bottom_left_and_padding_is_top_right() -> None:
    # 3x2 tiles of 2x2 px in a 7x5 image: one spare column on the right, one spare row on top.
    layout = QuiltLayout(3, 2, 7, 5)
    assert tile_origin(layout, 0) == (3, 0)  # bottom-left
    assert tile_origin(layout, 2) == (3, 4)  # bottom-right
    assert tile_origin(layout, 3) == (1, 0)  # one row up, left
    assert tile_origin(layout, 5) == (1, 4)  # top-right = last view
    views = np.arange(1, 7, dtype=np.uint8)[:, None, None, None] * np.ones((6, 2, 2, 3), np.uint8)
    quilt = views_to_quilt(views, layout)
    expected_grey = np.array(
        [
            [0, 0, 0, 0, 0, 0, 0],
            [4, 4, 5, 5, 6, 6, 0],
            [4, 4, 5, 5, 6, 6, 0],
            [1, 1, 2, 2, 3, 3, 0],
            [1, 1, 2, 2, 3, 3, 0],
        ]
    )
    np.testing.assert_array_equal(quilt[..., 0], expected_grey)


def test_extract_view_is_a_view_into_the_quilt() -> None:
    layout = QuiltLayout(2, 2, 4, 4)
    quilt = np.zeros((4, 4, 3), np.uint8)
    extract_view(quilt, layout, 1)[...] = 9
    assert quilt[2:, 2:].min() == 9 and quilt[:2].max() == 0


@given(
    columns=st.integers(1, 5),
    rows=st.integers(1, 5),
    tile_width=st.integers(1, 6),
    tile_height=st.integers(1, 6),
    spare_width=st.integers(0, 4),
    spare_height=st.integers(0, 4),
    channels=st.sampled_from([None, 3]),
    dtype=st.sampled_from([np.uint8, np.uint16]),
    seed=st.integers(0, 2**32 - 1),
)
def test_views_quilt_round_trip(
    columns, rows, tile_width, tile_height, spare_width, spare_height, channels, dtype, seed
) -> None:
    # Spare pixels smaller than a tile keep width // columns equal to tile_width.
    spare_width %= max(columns, 1)
    spare_height %= max(rows, 1)
    layout = QuiltLayout(
        columns, rows, columns * tile_width + spare_width, rows * tile_height + spare_height
    )
    assert (layout.tile_width, layout.tile_height) == (tile_width, tile_height)
    shape = (layout.view_count, tile_height, tile_width) + ((channels,) if channels else ())
    views = np.random.default_rng(seed).integers(0, 200, shape).astype(dtype)
    quilt = views_to_quilt(views, layout)
    assert quilt.shape[:2] == (layout.height, layout.width) and quilt.dtype == dtype
    np.testing.assert_array_equal(quilt_to_views(quilt, layout), views)
    # The unused strip (top rows, right columns) stays zero.
    assert not quilt[: layout.height - rows * tile_height].any()
    assert not quilt[:, columns * tile_width :].any()


def test_views_to_quilt_rejects_mismatches() -> None:
    layout = QuiltLayout(2, 1, 4, 2)
    with pytest.raises(InputError, match=r"1 views given.*holds 2"):
        views_to_quilt([np.zeros((2, 2, 3), np.uint8)], layout)
    with pytest.raises(InputError, match="view 1"):
        views_to_quilt([np.zeros((2, 2, 3), np.uint8), np.zeros((2, 2, 3), np.uint16)], layout)
    with pytest.raises(InputError, match="needs"):
        views_to_quilt([np.zeros((3, 2, 3), np.uint8)] * 2, layout)
    with pytest.raises(InputError, match="outside"):
        tile_origin(layout, 2)
    with pytest.raises(InputError, match="layout says"):
        quilt_to_views(np.zeros((3, 4, 3), np.uint8), layout)


def test_quilt_file_round_trip(tmp_path: Path) -> None:
    layout = QuiltLayout(4, 2, 41, 21, 1.5)
    quilt = np.random.default_rng(1).integers(0, 256, (21, 41, 3), dtype=np.uint8)
    path = write_quilt(tmp_path / format_quilt_name("scene", layout), quilt, layout)
    assert path.name == "scene_qs4x2a1.5.png"
    image, read_layout = read_quilt(path)
    assert read_layout == layout
    np.testing.assert_array_equal(image, quilt)


def test_read_quilt_needs_a_layout(tmp_path: Path) -> None:
    path = write_quilt(
        tmp_path / "plain.png", np.zeros((4, 6, 3), np.uint8), QuiltLayout(3, 2, 6, 4)
    )
    with pytest.raises(InputError, match="no quilt layout"):
        read_quilt(path)
    _, layout = read_quilt(path, columns=3, rows=2, aspect=0.5)
    assert layout == QuiltLayout(3, 2, 6, 4, 0.5)
    with pytest.raises(InputError, match="both"):
        read_quilt(path, columns=3)
    with pytest.raises(InputError, match="cannot hold"):
        read_quilt(path, columns=7, rows=2)


def test_view_folder_round_trip_and_natural_order(tmp_path: Path) -> None:
    views = np.stack([np.full((3, 5, 3), 10 * i, np.uint8) for i in range(12)])
    files = write_view_folder(tmp_path / "views", views)
    assert [f.name for f in files[:3]] == ["view_00.png", "view_01.png", "view_02.png"]
    np.testing.assert_array_equal(read_view_folder(tmp_path / "views"), views)

    # Unpadded names sort naturally: frame_2 before frame_10.
    loose = tmp_path / "loose"
    for index in (10, 2, 1):
        write_view_folder(loose, [np.full((2, 2, 3), index, np.uint8)], prefix=f"frame_{index}_")
    (loose / ".hidden.png").write_bytes(b"junk")
    (loose / "notes.txt").write_text("not an image")
    assert read_view_folder(loose)[:, 0, 0, 0].tolist() == [1, 2, 10]


def test_view_folder_errors(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not a folder"):
        read_view_folder(tmp_path / "missing")
    with pytest.raises(InputError, match="no view images"):
        read_view_folder(tmp_path)
    write_view_folder(tmp_path, [np.zeros((2, 2, 3), np.uint8)], prefix="a_")
    write_view_folder(tmp_path, [np.zeros((3, 2, 3), np.uint8)], prefix="b_")
    with pytest.raises(InputError, match=r"b_00\.png"):
        read_view_folder(tmp_path)
    with pytest.raises(InputError, match="no views"):
        write_view_folder(tmp_path / "none", [])
