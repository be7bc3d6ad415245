"""``lfd calibrate patterns/simulate/solve`` end to end on a small simulated panel."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import ExifTags, Image

from calibration.camera import CameraConfig, camera_focal_px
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


def _simulate(tmp_path: Path, true: Path, patterns: Path, name: str, *settings: str) -> Path:
    captures = tmp_path / name
    camera = tmp_path / "camera.json"
    camera.write_text(json.dumps({"width": 800, "height": 600}))
    status = main([
        "calibrate", "simulate", "--profile", str(true), "--patterns", str(patterns),
        "--out", str(captures), "--camera", str(camera),
        *(part for setting in settings for part in ("--set", setting)),
    ])  # fmt: skip
    assert status == 0
    return captures


def test_patterns_simulate_solve(tmp_path: Path, panel_files: tuple[Path, Path], capsys) -> None:  # type: ignore[no-untyped-def]
    assumed, true = panel_files
    patterns = tmp_path / "patterns"
    assert main(["calibrate", "patterns", "--profile", str(assumed), "--out", str(patterns)]) == 0
    assert (patterns / "manifest.json").is_file() and (patterns / "fine-3.png").is_file()
    captures = _simulate(tmp_path, true, patterns, "captures", "jpeg_quality=92")
    assert (captures / "coarse-0.jpg").is_file() and (captures / "truth.json").is_file()
    out = tmp_path / "measured.json"
    report = tmp_path / "report.json"
    # First pass, from the template 1 % off: the fast fringes magnify the registration's
    # error, the pitch's σ misses its target, and the command says so (exit 1), writing
    # the profile for a second pass. The camera was at the nominal position: told.
    capsys.readouterr()
    status = main([
        "calibrate", "solve", "--profile", str(assumed), "--patterns", str(patterns),
        "--captures", str(captures), "--out", str(out), "--serial", "LKG-SIM-1",
        "--report", str(report), "--camera-offset", "0", "0",
    ])  # fmt: skip
    printed = capsys.readouterr()
    assert status == 1
    err = printed.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("lfd: uncertain: pitch ± "), err
    assert "(target 1e-05)" in err[0] and "make patterns from this result" in err[0]
    assert f"{out} is written for a next pass" in err[0]
    assert "pitch" in printed.out and "model  global" in printed.out
    measured = load_profile_file(out)
    assert measured.identity.serial == "LKG-SIM-1"
    assert measured.provenance.source == "camera-calibration"
    assert "uncertain: pitch" in (measured.provenance.notes or "")
    assert measured.lens.pitch == pytest.approx(105.12, rel=1e-5)
    assert json.loads(report.read_text())["model"] == "global"
    # Second pass, patterns from the first result, PNG photos (JPEG's damage alone puts
    # the pitch's σ at 1.1e-5 here): every σ within its target, exit 0.
    patterns2 = tmp_path / "patterns2"
    assert main(["calibrate", "patterns", "--profile", str(out), "--out", str(patterns2)]) == 0
    captures2 = _simulate(tmp_path, true, patterns2, "captures2")
    final = tmp_path / "final.json"
    status = main([
        "calibrate", "solve", "--profile", str(out), "--patterns", str(patterns2),
        "--captures", str(captures2), "--out", str(final), "--camera-offset", "0", "0",
    ])  # fmt: skip
    printed = capsys.readouterr()
    assert status == 0 and printed.err == "", printed.err
    measured = load_profile_file(final)
    assert measured.lens.pitch == pytest.approx(105.12, rel=1e-5)
    assert measured.lens.angle_degrees == pytest.approx(
        load_profile_file(true).lens.angle_degrees, abs=1e-3
    )
    assert abs((measured.lens.center - 0.4735 + 0.5) % 1 - 0.5) < 0.005
    assert "uncertain:" not in (measured.provenance.notes or "")
    # The Looking Glass format too.
    visual = tmp_path / "visual.json"
    status = main([
        "calibrate", "solve", "--profile", str(out), "--patterns", str(patterns2),
        "--captures", str(captures2), "--out", str(visual), "--format", "looking-glass",
        "--camera-offset", "0", "0",
    ])  # fmt: skip
    assert status == 0
    assert load_profile_file(visual).lens.pitch == pytest.approx(measured.lens.pitch)


def test_face_on_without_a_focal_length_is_uncertain(  # type: ignore[no-untyped-def]
    tmp_path: Path, panel_files: tuple[Path, Path], capsys
) -> None:
    # Issue 12 §4: face-on from 250 mm (nominal 400), no focal length. It was exit 0 with
    # the pitch 5e-4 off at a reported σ of 1e-4. The markers photo's EXIF gives only a
    # 35 mm equivalent, without the lens's own focal length: not used either.
    assumed, true = panel_files
    patterns = tmp_path / "patterns"
    assert main(["calibrate", "patterns", "--profile", str(assumed), "--out", str(patterns)]) == 0
    captures = _simulate(tmp_path, true, patterns, "captures", "jpeg_quality=92", "distance_mm=250")
    markers = captures / "markers.jpg"
    with Image.open(markers) as image:
        pixels = image.copy()
    exif = Image.Exif()
    exif.get_ifd(ExifTags.IFD.Exif)[ExifTags.Base.FocalLengthIn35mmFilm] = 138
    pixels.save(markers, exif=exif, quality=95)
    out, report = tmp_path / "m.json", tmp_path / "r.json"
    capsys.readouterr()
    status = main([
        "calibrate", "solve", "--profile", str(assumed), "--patterns", str(patterns),
        "--captures", str(captures), "--out", str(out), "--report", str(report),
    ])  # fmt: skip
    printed = capsys.readouterr()
    assert status == 1
    err = printed.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("lfd: uncertain: pitch ± "), err
    assert "the camera's distance is unknown" in err[0] and "13–120 mm-equivalent" in err[0]
    assert "--camera-focal-px" in err[0] and "--camera-distance MM" in err[0]
    assert "EXIF's 138 mm equivalent not used" in printed.out
    # The reported σ covers the real error (it did not: 5σ).
    sigma = json.loads(report.read_text())["uncertainty"]
    measured = load_profile_file(out).lens
    assert abs(measured.pitch - 105.12) > 1e-4 * 105.12  # the effect is real
    assert abs(measured.pitch - 105.12) <= 3 * sigma["pitch"]
    assert abs((measured.center - 0.4735 + 0.5) % 1 - 0.5) <= 3 * sigma["center"]
    # With the focal length the distance is measured, and refused: outside ±25 %.
    camera = CameraConfig(width=800, height=600, distance_mm=250.0)
    panel = load_profile_file(true).panel
    focal = camera_focal_px(camera, panel.width, panel.height, panel.dpi)
    refused = tmp_path / "refused.json"
    status = main([
        "calibrate", "solve", "--profile", str(assumed), "--patterns", str(patterns),
        "--captures", str(captures), "--out", str(refused), "--camera-focal-px", str(focal),
    ])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and "the camera stood 250 mm away" in err[0], err
    assert not refused.exists()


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
