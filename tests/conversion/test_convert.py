"""The converter API: render_views (expert path) and convert (profile-driven)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

import conversion
from conversion.pipeline import convert, render_views, write_conversion
from conversion.quilt import parse_quilt_name
from conversion.samples import sample_picture
from lfd.errors import InputError


@pytest.fixture(scope="module")
def sample() -> tuple[np.ndarray, np.ndarray]:
    return sample_picture(120, 160)


def test_package_exposes_the_api_lazily(sample: tuple[np.ndarray, np.ndarray]) -> None:
    assert conversion.render_views is render_views
    picture, z = sample
    result = conversion.convert(picture, depth=z, depth_kind="metric", views=2, inpaint="none")
    assert result.views.shape[0] == 2


def test_disparity_semantics_x_minus_p_value_s() -> None:
    image = np.zeros((3, 40, 3), np.uint8)
    image[:, 20] = 255
    depth = np.full((3, 40), 2.0)
    result = render_views(
        image, depth, [2.0, -1.0], depth_kind="disparity", disparity_scale=1.5, grow=0
    )
    assert (result.views[0][:, 14] == 255).all()  # 20 − 2·2·1.5
    assert (result.views[1][:, 23] == 255).all()  # 20 + 1·2·1.5


def test_metric_semantics_x_minus_fx_p_inverse_z() -> None:
    image = np.zeros((3, 60, 3), np.uint8)
    image[:, 30] = 255
    depth = np.full((3, 60), 0.5)
    result = render_views(
        image, depth, [0.1], depth_kind="metric", fx=100.0, focal_distance=1.0, grow=0
    )
    assert (result.views[0][:, 20] == 255).all()  # 30 − 100·0.1·(2 − 1)
    with pytest.raises(InputError, match="--fx"):
        render_views(image, depth, [0.1], depth_kind="metric")


def test_unknown_depth_is_filled_not_used() -> None:
    image = np.zeros((2, 30, 3), np.uint8)
    image[:, 10:15] = 200
    depth = np.zeros((2, 30))
    depth[:, 10:15] = 16.0
    depth[:, 15:18] = 0.0  # unknown beside the foreground: must become background (8)
    depth[:, 18:] = 8.0
    result = render_views(
        image, depth, [1.0], depth_kind="disparity", depth_invalid=0, disparity_scale=0.125, grow=0
    )
    np.testing.assert_allclose(result.disparity[:, 15:18], 1.0)
    assert "unknown depth" in result.warnings[0]


def test_convert_sample_for_the_portrait(sample: tuple[np.ndarray, np.ndarray]) -> None:
    picture, z = sample
    result = convert(picture, depth=z, depth_kind="metric", views=6)
    assert result.layout.view_count == 6
    assert result.views.shape == (6, 560, 420, 3)
    assert result.quilt.shape == (result.layout.height, result.layout.width, 3)
    assert result.panel.shape == (2048, 1536, 3)
    assert result.depth.backend == "given" and not result.depth.is_guess
    # Views differ (parallax) and the holes were filled.
    assert np.abs(result.views[0].astype(int) - result.views[-1]).mean() > 5
    assert result.holes.any() and (result.views[result.holes].sum(axis=1) > 0).mean() > 0.99
    assert result.positions[0] < 0 < result.positions[-1]


def test_convert_uses_the_profile_preset_by_default(sample: tuple[np.ndarray, np.ndarray]) -> None:
    picture, z = sample
    result = convert(picture, depth=z, depth_kind="metric", inpaint="none")
    assert (result.layout.columns, result.layout.rows) == (8, 6)
    assert (result.layout.width, result.layout.height) == (3360, 3360)


def test_depthiness_zero_and_flat_depth_give_identical_views(
    sample: tuple[np.ndarray, np.ndarray],
) -> None:
    picture, z = sample
    flat = convert(picture, depth=z, depth_kind="metric", views=4, depthiness=0.0)
    assert all(np.array_equal(view, flat.views[0]) for view in flat.views)
    constant = convert(picture, depth=np.ones_like(z), views=4)
    assert all(np.array_equal(view, constant.views[0]) for view in constant.views)
    assert any("flat" in note for note in constant.warnings)


def test_convert_without_depth_uses_a_guess_and_says_so(
    sample: tuple[np.ndarray, np.ndarray],
) -> None:
    picture, _ = sample
    result = convert(picture, depth_model="heuristic", views=3)
    assert result.depth.is_guess and any("rough guess" in note for note in result.warnings)


def test_contain_pads_and_cover_crops() -> None:
    wide = np.full((100, 400, 3), 200, np.uint8)
    covered = convert(wide, depth=np.ones((100, 400)), views=2, fit="cover")
    contained = convert(wide, depth=np.ones((100, 400)), views=2, fit="contain")
    assert (covered.picture > 150).all()
    assert (contained.picture[:5] == 0).all() and (contained.picture[280] > 150).all()


def test_write_conversion_names_the_quilt(
    tmp_path: Path, sample: tuple[np.ndarray, np.ndarray]
) -> None:
    picture, z = sample
    result = convert(picture, depth=z, depth_kind="metric", views=4)
    written = write_conversion(
        result,
        tmp_path / "out.png",
        quilt_path=tmp_path / "q.png",
        views_dir=tmp_path / "views",
        preview_path=tmp_path / "p.gif",
        rgbd_path=tmp_path / "rgbd.png",
    )
    name = parse_quilt_name(written["quilt"])
    assert name is not None and (name.columns, name.rows, name.aspect) == (
        2,
        2,
        0.75,
    )  # the squarest
    assert sorted(p.name for p in (tmp_path / "views").iterdir())[:2] == [
        "mask_00.png",
        "mask_01.png",
    ]
    ok, animation = cv2.imreadanimation(str(written["preview"]))
    assert ok and len(animation.frames) == 6  # 0 1 2 3 2 1
    assert cv2.imread(str(written["rgbd"])).shape == (560, 840, 3)


def test_bad_options_are_one_line_errors(sample: tuple[np.ndarray, np.ndarray]) -> None:
    picture, z = sample
    with pytest.raises(InputError, match="valid: none, telea"):
        convert(picture, depth=z, inpaint="magic", views=2)
    with pytest.raises(InputError, match="view count"):
        convert(picture, depth=z, views=0)
    with pytest.raises(InputError, match="fit"):
        convert(picture, depth=z, fit="stretch")  # type: ignore[arg-type]


def test_a_measured_tone_response_compensates_the_panel_image_only(
    sample: tuple[np.ndarray, np.ndarray],
) -> None:
    from conversion.tone import apply_tone_response
    from lfd.profiles import ChannelTone, ToneResponse, load_template

    picture, z = sample
    template = load_template("lkg-go")
    tone = ToneResponse(
        red=ChannelTone(gamma=2.6), green=ChannelTone(gamma=2.2), blue=ChannelTone(gamma=1.9)
    )
    calibrated = template.model_copy(update={"colour": tone})
    plain = convert(
        picture, profile=template, depth=z, depth_kind="metric", views=4, inpaint="none"
    )
    compensated = convert(
        picture, profile=calibrated, depth=z, depth_kind="metric", views=4, inpaint="none"
    )
    assert np.array_equal(compensated.quilt, plain.quilt)  # content stays as rendered
    assert np.array_equal(compensated.panel, apply_tone_response(plain.panel, tone))
    assert not np.array_equal(compensated.panel, plain.panel)
    assert any("tone" in note for note in compensated.warnings)
    untouched = convert(
        picture,
        profile=calibrated,
        depth=z,
        depth_kind="metric",
        views=4,
        inpaint="none",
        tone=False,
    )
    assert np.array_equal(untouched.panel, plain.panel)
