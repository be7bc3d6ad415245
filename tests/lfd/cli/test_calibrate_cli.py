"""``lfd calibrate patterns/simulate/solve`` end to end on a small simulated panel."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from lfd.cli import COMMANDS, main
from lfd.profiles import load_profile_file, load_template, save_profile_file


@pytest.fixture
def panel_files(tmp_path: Path) -> tuple[Path, Path]:
    """A small Portrait-like panel: the assumed (template) and the true profile files."""
    template = load_template("lkg-portrait")
    small = {**template.model_dump(mode="json")}
    small["panel"].update(width=640, height=480)
    small["lens"].update(pitch=104.0)
    assumed = template.model_validate(small)
    true = assumed.model_copy(
        update={
            "lens": assumed.lens.model_copy(
                update={"pitch": 105.12, "slope": -7.1423, "center": 0.4735}
            )
        }
    )
    paths = tmp_path / "assumed.json", tmp_path / "true.json"
    save_profile_file(assumed, paths[0])
    save_profile_file(true, paths[1])
    return paths


def test_patterns_simulate_solve(tmp_path: Path, panel_files: tuple[Path, Path], capsys) -> None:  # type: ignore[no-untyped-def]
    assumed, true = panel_files
    patterns, captures = tmp_path / "patterns", tmp_path / "captures"
    assert main(["calibrate", "patterns", "--profile", str(assumed), "--out", str(patterns)]) == 0
    assert (patterns / "manifest.json").is_file() and (patterns / "fine-3.png").is_file()
    camera = tmp_path / "camera.json"
    camera.write_text(json.dumps({"width": 800, "height": 600}))
    status = main([
        "calibrate", "simulate", "--profile", str(true), "--patterns", str(patterns),
        "--out", str(captures), "--camera", str(camera), "--set", "jpeg_quality=92",
    ])  # fmt: skip
    assert status == 0
    assert (captures / "coarse-0.jpg").is_file() and (captures / "truth.json").is_file()
    out = tmp_path / "measured.json"
    report = tmp_path / "report.json"
    status = main([
        "calibrate", "solve", "--profile", str(assumed), "--patterns", str(patterns),
        "--captures", str(captures), "--out", str(out), "--serial", "LKG-SIM-1",
        "--report", str(report),
    ])  # fmt: skip
    assert status == 0
    printed = capsys.readouterr().out
    assert "pitch" in printed and "model  global" in printed
    measured = load_profile_file(out)
    assert measured.identity.serial == "LKG-SIM-1"
    assert measured.provenance.source == "camera-calibration"
    assert measured.lens.pitch == pytest.approx(105.12, rel=1e-5)
    assert measured.lens.angle_degrees == pytest.approx(
        load_profile_file(true).lens.angle_degrees, abs=1e-3
    )
    assert abs((measured.lens.center - 0.4735 + 0.5) % 1 - 0.5) < 0.005
    assert json.loads(report.read_text())["model"] == "global"
    # The Looking Glass format too.
    visual = tmp_path / "visual.json"
    status = main([
        "calibrate", "solve", "--profile", str(assumed), "--patterns", str(patterns),
        "--captures", str(captures), "--out", str(visual), "--format", "looking-glass",
    ])  # fmt: skip
    assert status == 0
    assert load_profile_file(visual).lens.pitch == pytest.approx(measured.lens.pitch)


def test_solve_errors_are_one_line_with_a_hint(
    tmp_path: Path, panel_files: tuple[Path, Path], capsys
) -> None:  # type: ignore[no-untyped-def]
    assumed, _ = panel_files
    patterns, captures = tmp_path / "patterns", tmp_path / "captures"
    captures.mkdir()
    assert main(["calibrate", "patterns", "--profile", str(assumed), "--out", str(patterns)]) == 0
    status = main([
        "calibrate", "solve", "--profile", str(assumed), "--patterns", str(patterns),
        "--captures", str(captures), "--out", str(tmp_path / "x.json"),
    ])  # fmt: skip
    assert status == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("lfd: error: missing captures")
    assert "name it after the pattern" in err[0]
    assert not (tmp_path / "x.json").exists()
    status = main([
        "calibrate", "simulate", "--profile", str(assumed), "--patterns", str(patterns),
        "--out", str(tmp_path / "c"), "--set", "zoom=3",
    ])  # fmt: skip
    assert status == 2 and "unknown CameraConfig setting(s) zoom" in capsys.readouterr().err


def test_registered_and_help_is_light() -> None:
    assert COMMANDS["calibrate"][:2] == ("lfd.cli.calibrate", "calibrate")
    probe = (
        "from lfd.cli import main\nmain(['calibrate', '--help'])\nimport sys\n"
        "print('LOADED:', ' '.join(m for m in ('numpy', 'cv2', 'numba') if m in sys.modules))"
    )
    result = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True
    )
    assert "patterns" in result.stdout and "solve" in result.stdout
    assert result.stdout.strip().splitlines()[-1] == "LOADED:"
