"""``lfd convert``: outputs with standard names, the heuristic's warning, one-line errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import lfd.cli.convert as convert_cli
from conversion.depth import DEPTH_BACKENDS
from conversion.imageio import read_image, write_image
from conversion.inpaint import INPAINT_METHODS
from conversion.samples import sample_picture
from lfd.cli import main


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("convert")
    picture, z = sample_picture(96, 128)
    write_image(folder / "scene.png", picture)
    np.save(folder / "scene_z.npy", z)
    return folder / "scene.png", folder / "scene_z.npy"


def test_convert_writes_panel_quilt_views_and_preview(
    tmp_path: Path, files: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    picture, depth = files
    status = main(
        [
            "convert",
            str(picture),
            "-o",
            str(tmp_path / "panel.png"),
            "--quilt",
            str(tmp_path),
            "--views-dir",
            str(tmp_path / "views"),
            "--depth",
            str(depth),
            "--depth-kind",
            "metric",
            "--views",
            "4",
            "--preview",
            str(tmp_path / "sweep.gif"),
            "--rgbd-out",
            str(tmp_path / "rgbd.png"),
        ]
    )
    out = capsys.readouterr().out
    assert status == 0, out
    assert read_image(tmp_path / "panel.png").shape == (2048, 1536, 3)
    assert (tmp_path / "panel_qs2x2a0.75.png").exists()
    assert len(list((tmp_path / "views").glob("view_*.png"))) == 4
    assert (tmp_path / "sweep.gif").stat().st_size > 0 and (tmp_path / "rgbd.png").exists()
    assert "depth    given; inpaint layered" in out


def test_convert_without_depth_warns_that_it_guesses(
    tmp_path: Path, files: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    picture, _ = files
    status = main(
        [
            "convert",
            str(picture),
            "-o",
            str(tmp_path / "p.png"),
            "--depth-model",
            "heuristic",
            "--views",
            "2",
        ]
    )
    captured = capsys.readouterr()
    assert status == 0 and "rough guess" in captured.err and "(a rough guess)" in captured.out


def test_rgbd_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rgbd = np.zeros((40, 60, 3), np.uint8)
    rgbd[:, :30] = 120
    rgbd[10:30, 40:50] = 255
    write_image(tmp_path / "rgbd.png", rgbd)
    status = main(
        [
            "convert",
            str(tmp_path / "rgbd.png"),
            "--rgbd-input",
            "-o",
            str(tmp_path / "p.png"),
            "--views",
            "2",
        ]
    )
    assert status == 0 and "given" in capsys.readouterr().out


def test_errors_are_one_line(
    tmp_path: Path, files: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    picture, depth = files
    status = main(["convert", str(tmp_path / "missing.png"), "-o", str(tmp_path / "p.png")])
    err = capsys.readouterr().err
    assert status == 2 and "no such file" in err and len(err.strip().splitlines()) == 1
    status = main(["convert", str(picture), "-o", str(tmp_path / "p.png"), "--profile", "nope"])
    assert status == 2 and "no profile named 'nope'" in capsys.readouterr().err
    status = main(
        [
            "convert",
            str(picture),
            "--rgbd-input",
            "--depth",
            str(depth),
            "-o",
            str(tmp_path / "p.png"),
        ]
    )
    assert status == 2 and "not both" in capsys.readouterr().err


def test_spelled_out_names_match_the_registries() -> None:
    assert set(convert_cli.INPAINT_NAMES) == set(INPAINT_METHODS)
    assert set(convert_cli.DEPTH_MODEL_NAMES) == {"auto", *DEPTH_BACKENDS} - {"given"}


def test_demo_converts_the_sample_scene(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    status = main(["demo", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert status == 0, out
    names = {p.name for p in tmp_path.iterdir()}
    assert {
        "sample_scene.png",
        "sample_scene_quilt_qs8x6a0.75.png",
        "sample_scene_preview.gif",
    } <= names
    assert read_image(tmp_path / "sample_scene_panel_lkg-portrait.png").shape == (2048, 1536, 3)


def test_demo_numbered_keeps_the_test_quilt(tmp_path: Path) -> None:
    assert main(["demo", "--numbered", "--out", str(tmp_path), "--filter", "linear"]) == 0
    assert (tmp_path / "numbered_views_qs8x6a0.75.png").exists()
