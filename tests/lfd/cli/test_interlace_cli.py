"""``lfd interlace``: layout resolution, outputs, one-line errors (exit 2).

``lfd.profiles.resolve_profile`` is replaced by a stand-in that returns RenderParameters
and a quilt preset, so these tests do not depend on the profile library.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import lfd.cli.interlace as interlace_cli
from conversion.imageio import read_image, write_image
from conversion.interlace import FILTERS, INTERLACE_METHODS, interlace
from conversion.quilt import QuiltLayout, format_quilt_name, views_to_quilt, write_view_folder
from lfd.cli import main
from lfd.errors import ProfileNotFoundError
from lfd.profiles.render import RenderParameters

PARAMS = RenderParameters(
    width=24,
    height=32,
    pitch=19.5,
    tilt=-0.19,
    subp=1 / 72,
    center=0.47,
    inv_view=True,
    red_index=0,
    blue_index=2,
)
PRESET = SimpleNamespace(columns=4, rows=3, width=40, height=36, aspect=0.75)


@pytest.fixture
def profile(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """Stand-in profile resolution; records the names asked for."""
    asked: list[str] = []

    def load(name: str):
        asked.append(name)
        if name == "missing":
            raise ProfileNotFoundError(name, available=["portrait"])
        return PARAMS, (None if name == "no-preset" else PRESET), None

    monkeypatch.setattr(interlace_cli, "load_profile", load)
    return asked


def _quilt(layout: QuiltLayout, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.integers(0, 256, (layout.height, layout.width, 3), dtype=np.uint8)


def test_choices_match_the_registries() -> None:
    assert tuple(INTERLACE_METHODS) == interlace_cli.METHOD_NAMES
    assert interlace_cli.FILTER_NAMES == FILTERS


def test_quilt_file_with_layout_in_its_name(tmp_path: Path, profile, capsys) -> None:
    layout = QuiltLayout(5, 2, 43, 21, 0.75)  # not divisible: 8x10 tiles, spare strip
    quilt = _quilt(layout)
    source = write_image(tmp_path / format_quilt_name("scene", layout), quilt)
    out = tmp_path / "native.png"
    assert main(["interlace", str(source), "--profile", "portrait", "-o", str(out)]) == 0
    assert profile == ["portrait"]
    np.testing.assert_array_equal(read_image(out), interlace(quilt, PARAMS, layout))
    printed = capsys.readouterr().out
    assert "24x32" in printed and "file name" in printed


@pytest.mark.parametrize("method", ["fast", "reference"])
def test_linear_filter_and_method(tmp_path: Path, profile, method: str) -> None:
    layout = QuiltLayout(4, 3, 40, 36)
    quilt = _quilt(layout, 1)
    source = write_image(tmp_path / "q_qs4x3.png", quilt)
    out = tmp_path / "native.tif"
    argv = ["interlace", str(source), "-p", "x", "-o", str(out), "--filter", "linear"]
    assert main([*argv, "--method", method]) == 0
    expected = interlace(quilt, PARAMS, layout, method="reference", filter="linear")
    assert np.abs(read_image(out).astype(int) - expected).max() <= (
        0 if method == "reference" else 1
    )


def test_cols_rows_override_the_name_and_the_preset_fills_in(
    tmp_path: Path, profile, capsys
) -> None:
    quilt = _quilt(QuiltLayout(2, 2, 40, 36))
    named = write_image(tmp_path / "q_qs5x9.png", quilt)
    out = tmp_path / "a.png"
    assert (
        main(["interlace", str(named), "-p", "x", "-o", str(out), "--cols", "2", "--rows", "2"])
        == 0
    )
    np.testing.assert_array_equal(
        read_image(out), interlace(quilt, PARAMS, QuiltLayout(2, 2, 40, 36))
    )
    assert "overriding 5x9" in capsys.readouterr().out

    plain = write_image(tmp_path / "plain.png", quilt)  # no tag: the preset's 4x3
    assert main(["interlace", str(plain), "-p", "x", "-o", str(out)]) == 0
    np.testing.assert_array_equal(
        read_image(out), interlace(quilt, PARAMS, QuiltLayout(4, 3, 40, 36))
    )
    assert "profile quilt preset" in capsys.readouterr().out


def test_folder_of_views(tmp_path: Path, profile) -> None:
    views = np.random.default_rng(2).integers(0, 256, (12, 9, 7, 3), dtype=np.uint8)
    write_view_folder(tmp_path / "views", views)
    out = tmp_path / "native.png"
    # 12 views = the preset's 4x3: no flags needed.
    assert main(["interlace", str(tmp_path / "views"), "-p", "x", "-o", str(out)]) == 0
    layout = QuiltLayout.from_tiles(4, 3, 7, 9)
    np.testing.assert_array_equal(
        read_image(out), interlace(views_to_quilt(views, layout), PARAMS, layout)
    )
    # Another arrangement by flags.
    assert (
        main(
            [
                "interlace",
                str(tmp_path / "views"),
                "-p",
                "x",
                "-o",
                str(out),
                "--cols",
                "6",
                "--rows",
                "2",
            ]
        )
        == 0
    )
    layout = QuiltLayout.from_tiles(6, 2, 7, 9)
    np.testing.assert_array_equal(
        read_image(out), interlace(views_to_quilt(views, layout), PARAMS, layout)
    )


def _error(capsys) -> str:
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


def test_folder_whose_count_fits_no_layout(tmp_path: Path, profile, capsys) -> None:
    write_view_folder(tmp_path / "views", np.zeros((5, 4, 4, 3), np.uint8))
    out = tmp_path / "o.png"
    assert main(["interlace", str(tmp_path / "views"), "-p", "x", "-o", str(out)]) == 2
    assert "5 views" in _error(capsys)
    argv = [
        "interlace",
        str(tmp_path / "views"),
        "-p",
        "x",
        "-o",
        str(out),
        "--cols",
        "2",
        "--rows",
        "2",
    ]
    assert main(argv) == 2
    assert "make 4 tiles" in _error(capsys)
    assert not out.exists()


def test_errors_are_one_line_with_exit_2(tmp_path: Path, profile, capsys) -> None:
    plain = write_image(tmp_path / "plain.png", np.zeros((8, 8, 3), np.uint8))
    out = str(tmp_path / "o.png")
    assert main(["interlace", str(plain), "-p", "no-preset", "-o", out]) == 2
    assert _error(capsys).startswith("lfd: error:") and not Path(out).exists()

    assert main(["interlace", str(tmp_path / "nope.png"), "-p", "x", "-o", out]) == 2
    assert "nope.png" in _error(capsys)

    assert main(["interlace", str(plain), "-p", "x", "-o", str(tmp_path / "o.gif")]) == 2
    assert "o.gif" in _error(capsys)

    assert main(["interlace", str(plain), "-p", "missing", "-o", out]) == 2
    assert "no profile named 'missing'" in _error(capsys)

    assert main(["interlace", str(plain), "-p", "x", "-o", out, "--cols", "2"]) == 2
    assert "--cols and --rows" in capsys.readouterr().err

    assert main(["interlace", str(plain), "-p", "x", "-o", out, "--method", "warp"]) == 2
    assert "warp" in capsys.readouterr().err

    big = write_image(tmp_path / "small_qs9x9.png", np.zeros((8, 8, 3), np.uint8))
    assert main(["interlace", str(big), "-p", "x", "-o", out]) == 2
    assert "cannot hold 9x9" in _error(capsys)


def test_with_a_real_model_profile(tmp_path: Path) -> None:
    from lfd import profiles
    from lfd.profiles.render import render_parameters

    profile = profiles.resolve_profile("lkg-portrait")
    preset = profile.viewing.quilt
    assert (preset.columns, preset.rows) == (8, 6)
    layout = QuiltLayout(8, 6, 8 * 12, 6 * 16)  # a small quilt: the panel size is what costs
    quilt = _quilt(layout, 5)
    source = write_image(tmp_path / "small.png", quilt)  # no tag: the preset's 8x6
    out = tmp_path / "portrait.png"
    assert main(["interlace", str(source), "--profile", "lkg-portrait", "-o", str(out)]) == 0
    image = read_image(out)
    assert image.shape == (2048, 1536, 3)
    expected_layout = QuiltLayout(8, 6, layout.width, layout.height, preset.aspect)
    np.testing.assert_array_equal(
        image, interlace(quilt, render_parameters(profile), expected_layout)
    )


def test_progress_shows_only_for_slow_work(monkeypatch: pytest.MonkeyPatch, capsys) -> None:
    import time

    monkeypatch.setenv("FORCE_COLOR", "1")  # rich treats stderr as a terminal
    monkeypatch.delenv("NO_COLOR", raising=False)
    monkeypatch.setenv("TERM", "xterm-256color")
    with interlace_cli.delayed_status("quick job", delay_s=0.5):
        pass
    time.sleep(0.6)  # the timer would have fired by now
    assert "quick job" not in capsys.readouterr().err
    with interlace_cli.delayed_status("slow job", delay_s=0.05):
        time.sleep(0.4)
    assert "slow job" in capsys.readouterr().err


def test_a_calibrated_tone_response_is_applied_to_the_panel_image(tmp_path: Path) -> None:
    from conversion.imageio import read_image, write_image
    from conversion.interlace import interlace
    from conversion.tone import apply_tone_response
    from lfd.cli import main
    from lfd.profiles import ChannelTone, ToneResponse, load_template, render_parameters

    tone = ToneResponse(
        red=ChannelTone(gamma=2.4), green=ChannelTone(gamma=2.2), blue=ChannelTone(gamma=2.0)
    )
    profile = load_template("lkg-portrait").model_copy(update={"colour": tone})
    profile_file = tmp_path / "unit.json"
    profile_file.write_text(profile.to_json())
    layout = QuiltLayout(8, 6, 840, 840, 0.75)
    quilt = _quilt(layout)
    source = write_image(tmp_path / "q_qs8x6a0.75.png", quilt)
    out = tmp_path / "panel.png"
    assert main(["interlace", str(source), "--profile", str(profile_file), "-o", str(out)]) == 0
    expected = apply_tone_response(interlace(quilt, render_parameters(profile), layout), tone)
    assert np.array_equal(read_image(out), expected)
