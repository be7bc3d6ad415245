"""``lfd convert --stereo``: views between and beyond the eyes, filled from the other eye."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from conversion.imageio import read_image, write_image
from conversion.metrics import psnr
from conversion.pipeline import convert
from conversion.stereo import OtherEye, stereo_depth
from conversion.stereo.pairs import StereoPair
from lfd.cli import main
from lfd.cli.convert import _stereo_match_side
from tests.conversion.stereo.test_stereo import synthetic_pair


def portrait_tile(photo: np.ndarray, size: tuple[int, int], shift: float) -> np.ndarray:
    """A real photo as the converter frames it (centre crop to 3:4, resized), moved right."""
    height, width = photo.shape[:2]
    crop = round(height * 0.75)
    left = (width - crop) // 2
    tile = cv2.resize(photo[:, left : left + crop], size, interpolation=cv2.INTER_LINEAR)
    move = np.float32([[1, 0, shift], [0, 1, 0]])
    return cv2.warpAffine(tile, move, size, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def test_convert_stereo_middlebury_fills_from_the_other_eye(
    shared_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Views 1 and 5 as the pair: the quilt's middle view is the pair's midpoint, real view 3."""
    scene = shared_data / "middlebury_2005_2006_halfsize" / "Baby1"
    status = main(["convert", str(scene / "view1.png"), "--stereo", str(scene / "view5.png"),
                   "--views", "9", "-o", str(tmp_path / "panel.png"),
                   "--views-dir", str(tmp_path / "views")])  # fmt: skip
    assert status == 0
    err = capsys.readouterr().err
    assert "from the right eye's pixels" in err and "views at 0." in err
    middle = read_image(tmp_path / "views" / "view_04.png")
    # The same conversion with the pair's geometry but the left eye's pixels alone.
    left, right = read_image(scene / "view1.png"), read_image(scene / "view5.png")
    found = stereo_depth(
        StereoPair(left, right, "Baby1"), match_side=_stereo_match_side("lkg-portrait")
    )
    alone = convert(left, depth=found.depth, views=9,
                    other_eye=OtherEye(found.other_eye.image, found.other_eye.disparity, False))  # fmt: skip
    assert alone.stereo is not None and alone.stereo.positions[4] == pytest.approx(0.5)
    assert alone.stereo.positions[0] < 0.5 < alone.stereo.positions[-1]
    size = (middle.shape[1], middle.shape[0])
    shift = 0.5 * alone.stereo.focal_disparity
    truth = portrait_tile(read_image(scene / "view3.png"), size, shift)
    # The columns the shift moved in from beyond the reference's frame are left out.
    inner = np.s_[:, int(np.ceil(abs(shift))) + 4 : -4]
    with_fill, without = (
        psnr(middle[inner], truth[inner]),
        psnr(alone.views[4][inner], truth[inner]),
    )
    # Measured 35.5 dB against 32.4 dB: the right eye's real pixels, not an inpainted guess.
    assert with_fill > without + 1.5
    assert with_fill > 33.0


def test_convert_stereo_sbs_is_the_two_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    left, right, _ = synthetic_pair()
    write_image(tmp_path / "l.png", left)
    write_image(tmp_path / "r.png", right)
    write_image(tmp_path / "sbs.png", np.concatenate([left, right], axis=1))
    common = ["--views", "5", "--inpaint", "none"]
    assert main(["convert", str(tmp_path / "l.png"), "--stereo", str(tmp_path / "r.png"),
                 "-o", str(tmp_path / "a.png"), "--views-dir", str(tmp_path / "a"), *common]) == 0  # fmt: skip
    assert main(["convert", str(tmp_path / "sbs.png"), "--stereo", "sbs",
                 "-o", str(tmp_path / "b.png"), "--views-dir", str(tmp_path / "b"), *common]) == 0  # fmt: skip
    assert np.array_equal(read_image(tmp_path / "a.png"), read_image(tmp_path / "b.png"))
    # The square's disocclusions in the outer views came from the other eye: few holes.
    masks = [read_image(tmp_path / "a" / f"mask_0{i}.png") for i in (0, 4)]
    views = [read_image(tmp_path / "a" / f"view_0{i}.png") for i in (0, 4)]
    assert all(m.mean() / 255 < 0.05 for m in masks)
    assert all((v.sum(axis=2) > 0).mean() > 0.9 for v in views)
    assert "filled from the right eye's pixels" in capsys.readouterr().err


def test_progress_display_skips_rich_without_a_terminal(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from lfd.cli import convert as convert_cli

    for name in convert_cli.RICH_TERMINAL_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    assert not convert_cli._stderr_may_be_a_terminal()  # pytest captures stderr: no tty
    with convert_cli.progress_display() as progress:
        progress("render", 0.5)  # a no-op, and no bar
    assert capsys.readouterr().err == ""
    monkeypatch.setenv("FORCE_COLOR", "1")
    assert convert_cli._stderr_may_be_a_terminal()


def test_convert_stereo_pair_reads_an_mpo_as_its_two_eyes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from conversion.stereo.pairs import load_stereo_pair
    from tests.conversion.stereo.test_stereo import _mpo

    left, right, _ = synthetic_pair()
    (tmp_path / "pair.mpo").write_bytes(_mpo([left, right]))
    eyes = load_stereo_pair(tmp_path / "pair.mpo")
    write_image(tmp_path / "l.png", eyes.left)
    write_image(tmp_path / "r.png", eyes.right)
    common = ["--views", "3", "--inpaint", "telea"]
    assert main(["convert", str(tmp_path / "pair.mpo"), "--stereo", "pair",
                 "-o", str(tmp_path / "a.png"), *common]) == 0  # fmt: skip
    assert "(MPO)" in capsys.readouterr().err
    assert main(["convert", str(tmp_path / "l.png"), "--stereo", str(tmp_path / "r.png"),
                 "-o", str(tmp_path / "b.png"), *common]) == 0  # fmt: skip
    assert np.array_equal(read_image(tmp_path / "a.png"), read_image(tmp_path / "b.png"))
