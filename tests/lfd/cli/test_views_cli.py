"""``lfd views``: the expert path writes views and masks in the order given."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import lfd.cli.views as views_cli
from conversion.imageio import read_image, write_image
from conversion.inpaint import INPAINT_METHODS
from conversion.inputs import DEPTH_KINDS
from lfd.cli import main


@pytest.fixture
def scene(tmp_path: Path) -> tuple[Path, Path]:
    image = np.zeros((6, 40, 3), np.uint8)
    image[:, 20] = 255
    disparity = np.full((6, 40), 16, np.uint8)  # 16/8 = 2 px per unit of position
    disparity[:, 30:] = 0  # unknown
    write_image(tmp_path / "im.png", image)
    write_image(tmp_path / "disp.png", disparity)
    return tmp_path / "im.png", tmp_path / "disp.png"


def test_views_and_masks_in_the_order_given(
    tmp_path: Path, scene: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    image, depth = scene
    out = tmp_path / "out"
    status = main(
        [
            "views",
            str(image),
            "--depth",
            str(depth),
            "--depth-kind",
            "disparity",
            "--disparity-scale",
            "0.125",
            "--positions",
            "1,-2,0",
            "--out",
            str(out),
            "--depth-invalid",
            "0",
        ]
    )
    assert status == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        "mask_00.png",
        "mask_01.png",
        "mask_02.png",
        "view_00.png",
        "view_01.png",
        "view_02.png",
    ]
    for index, column in enumerate([18, 24, 20]):  # x − p·2
        view = read_image(out / f"view_{index:02d}.png")
        assert (view[:, column] == 255).all()
    mask = read_image(out / "mask_00.png", grey="keep")
    assert set(np.unique(mask)) <= {0, 255} and (mask[:, -2:] == 255).all()  # border strip
    assert "unknown depth" in capsys.readouterr().err


def test_metric_without_fx_is_a_one_line_error(
    tmp_path: Path, scene: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    image, depth = scene
    status = main(
        [
            "views",
            str(image),
            "--depth",
            str(depth),
            "--depth-kind",
            "metric",
            "--positions",
            "1",
            "--out",
            str(tmp_path / "o"),
        ]
    )
    err = capsys.readouterr().err
    assert (
        status == 2
        and err.startswith("lfd: error:")
        and "--fx" in err
        and len(err.strip().splitlines()) == 1
    )


@pytest.mark.parametrize("positions", ["", "a,b", "1,inf"])
def test_bad_positions(
    tmp_path: Path, scene: tuple[Path, Path], positions: str, capsys: pytest.CaptureFixture[str]
) -> None:
    image, depth = scene
    status = main(
        [
            "views",
            str(image),
            "--depth",
            str(depth),
            "--depth-kind",
            "disparity",
            "--positions",
            positions,
            "--out",
            str(tmp_path / "o"),
        ]
    )
    assert status == 2 and "--positions" in capsys.readouterr().err


def test_missing_depth_file(
    tmp_path: Path, scene: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    image, _ = scene
    status = main(
        [
            "views",
            str(image),
            "--depth",
            str(tmp_path / "nope.png"),
            "--depth-kind",
            "disparity",
            "--positions",
            "1",
            "--out",
            str(tmp_path / "o"),
        ]
    )
    assert status == 2 and "no such file" in capsys.readouterr().err


def test_spelled_out_names_match_the_registries() -> None:
    assert set(views_cli.DEPTH_KIND_NAMES) == set(DEPTH_KINDS)
    assert set(views_cli.INPAINT_NAMES) == set(INPAINT_METHODS)


@pytest.mark.parametrize("command", ["views", "convert"])
def test_help_loads_no_numpy(command: str) -> None:
    import subprocess
    import sys

    code = (
        f"from lfd.cli import main\nmain([{command!r}, '--help'])\nimport sys\n"
        "print('LOADED:', ' '.join(m for m in ('numpy', 'cv2', 'numba', 'torch') if m in sys.modules))"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    assert result.stdout.strip().splitlines()[-1] == "LOADED:"
