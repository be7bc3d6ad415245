"""``lfd convert --no-embedded-depth / --stereo`` and ``lfd views --stereo``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conversion.imageio import read_image, write_image
from lfd.cli import main
from tests.conversion.stereo.test_stereo import synthetic_pair
from tests.conversion.test_embedded_depth import gdepth_jpeg


def test_convert_uses_embedded_depth_unless_told_not_to(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    photo = np.random.default_rng(0).integers(0, 255, (160, 120, 3), dtype=np.uint8)
    codes = np.full((160, 120), 255, np.uint8)
    codes[40:120, 30:90] = 0  # a near box
    (tmp_path / "g.jpg").write_bytes(gdepth_jpeg(photo, codes))
    args = ["convert", str(tmp_path / "g.jpg"), "--views", "4", "--inpaint", "none"]
    assert main([*args, "-o", str(tmp_path / "a.png")]) == 0
    assert "embedded GDepth RangeInverse" in capsys.readouterr().err
    assert main([*args, "-o", str(tmp_path / "b.png"), "--no-embedded-depth",
                 "--depth-model", "heuristic"]) == 0  # fmt: skip
    assert "GDepth" not in capsys.readouterr().err


def test_convert_with_truncated_embedded_depth_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    photo = np.zeros((80, 60, 3), np.uint8)
    codes = np.random.default_rng(1).integers(0, 255, (80, 60), dtype=np.uint8)
    (tmp_path / "g.jpg").write_bytes(gdepth_jpeg(photo, codes, chunk=3000, drop_chunk=1))
    assert main(["convert", str(tmp_path / "g.jpg"), "-o", str(tmp_path / "a.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert "extended XMP" in err and len(err.splitlines()) == 1
    assert "--no-embedded-depth ignores it" in err
    assert not (tmp_path / "a.png").exists()


def test_views_stereo_two_files_and_sbs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    left, right, _ = synthetic_pair()
    write_image(tmp_path / "l.png", left)
    write_image(tmp_path / "r.png", right)
    out = tmp_path / "out"
    status = main(["views", str(tmp_path / "l.png"), "--stereo", str(tmp_path / "r.png"),
                   "--positions", "0,0.5,1", "--out", str(out)])  # fmt: skip
    assert status == 0
    assert "from the other eye" in capsys.readouterr().out
    middle = read_image(out / "view_01.png")
    assert middle.shape == left.shape and (out / "mask_02.png").exists()
    write_image(tmp_path / "sbs.png", np.concatenate([left, right], axis=1))
    assert main(["views", str(tmp_path / "sbs.png"), "--stereo", "sbs", "--positions", "0.5",
                 "--out", str(tmp_path / "o2")]) == 0  # fmt: skip
    # The same pair gives the same middle view either way.
    assert np.array_equal(read_image(tmp_path / "o2" / "view_00.png"), middle)


@pytest.mark.parametrize("case", ["sizes", "swapped"])
def test_stereo_bad_pairs_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], case: str
) -> None:
    left, right, _ = synthetic_pair()
    if case == "sizes":
        right = right[:, :200]
    else:
        left, right = right, left
    write_image(tmp_path / "l.png", left)
    write_image(tmp_path / "r.png", right)
    for command in (
        ["views", str(tmp_path / "l.png"), "--positions", "0.5", "--out", str(tmp_path / "o")],
        ["convert", str(tmp_path / "l.png"), "-o", str(tmp_path / "p.png")],
    ):
        assert main([*command, "--stereo", str(tmp_path / "r.png")]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1
        assert ("differ in size" if case == "sizes" else "swapped") in err


def test_views_needs_depth_or_stereo(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    left, _, _ = synthetic_pair()
    write_image(tmp_path / "l.png", left)
    base = ["views", str(tmp_path / "l.png"), "--positions", "0.5", "--out", str(tmp_path / "o")]
    assert main(base) == 2
    assert "--depth FILE and --depth-kind (or --stereo)" in capsys.readouterr().err
    assert main([*base, "--stereo", str(tmp_path / "missing.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert "missing.png" in err and "no such file" in err and len(err.splitlines()) == 1
    # A single JPEG is no pair by itself.
    write_image(tmp_path / "one.jpg", left)
    assert main(["views", str(tmp_path / "one.jpg"), "--stereo", "pair", "--positions", "0.5",
                 "--out", str(tmp_path / "o")]) == 2  # fmt: skip
    assert "holds one image" in capsys.readouterr().err


def test_truncated_heic_exits_2(
    tmp_path: Path, shared_data: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = (shared_data / "phone_depth" / "pug.heic").read_bytes()
    (tmp_path / "cut.heic").write_bytes(data[:2000])
    for command in (
        ["convert", str(tmp_path / "cut.heic"), "-o", str(tmp_path / "p.png")],
        ["views", str(tmp_path / "cut.heic"), "--stereo", "pair", "--positions", "0.5",
         "--out", str(tmp_path / "o")],
    ):  # fmt: skip
        assert main(command) == 2
        err = capsys.readouterr().err.strip()
        assert "not a readable HEIF file" in err and len(err.splitlines()) == 1
