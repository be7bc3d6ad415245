"""The live path: show, photograph with a VideoCapture-like camera, solve coarse to fine, store.

The simulated camera (``sim:``) photographs, with the physical simulator, whatever the
presenter says is on screen. End to end, ``lfd calibrate --camera sim:...`` runs as a
subprocess under Xvfb (one monitor of the panel's native size, Mesa's software GL), so
the frames go through lfd's real output window; a second check screenshots the window
to prove each frame reaches the screen 1:1.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest

from calibration.camera import CameraConfig
from calibration.live import (
    HeadlessPresenter,
    LiveSettings,
    SimulatedCamera,
    calibrate_live,
    capture_frame,
    open_camera,
)
from calibration.patterns import design_patterns, render_pattern
from lfd.cli import main
from lfd.errors import DeviceNotFoundError
from lfd.profiles import DisplayProfile, ProfileStore, load_profile_file, save_profile_file
from tests.xvfb import VirtualMonitor, XvfbServer, grab_root, start_xvfb

REPO_ROOT = Path(__file__).resolve().parents[2]
CAMERA = CameraConfig(width=800, height=600)
SIM = ["--sim-set", "width=800", "--sim-set", "height=600", "--tone-levels", "6"]


def _lens_errors(measured: DisplayProfile, true: DisplayProfile) -> tuple[float, float, float]:
    pitch = abs(measured.lens.pitch / true.lens.pitch - 1)
    angle = abs(measured.lens.angle_degrees - true.lens.angle_degrees)
    center = abs((measured.lens.center - true.lens.center + 0.5) % 1 - 0.5)
    return pitch, angle, center


@pytest.fixture
def files(tmp_path: Path, small_true: DisplayProfile, small_template: DisplayProfile):  # type: ignore[no-untyped-def]
    true = small_true.model_copy(
        update={"identity": small_true.identity.model_copy(update={"serial": "LKG-SIM-7"})}
    )
    paths = tmp_path / "true.json", tmp_path / "assumed.json"
    save_profile_file(true, paths[0])
    save_profile_file(small_template, paths[1])
    return paths


def test_simulated_camera_has_the_videocapture_interface(small_true: DisplayProfile) -> None:
    camera = SimulatedCamera(small_true, CAMERA)
    assert camera.isOpened()
    assert (
        camera.get(cv2.CAP_PROP_FRAME_WIDTH) == 800 and camera.get(cv2.CAP_PROP_FRAME_HEIGHT) == 600
    )
    ok, dark = camera.read()  # nothing shown: a dark panel
    assert ok and dark is not None and dark.shape == (600, 800, 3) and dark.dtype == np.uint8
    red = np.zeros((480, 640, 3), np.uint8)
    red[:, :, 0] = 255
    camera.displayed(red)
    ok, frame = camera.read()
    assert frame is not None
    centre = frame[250:350, 350:450].reshape(-1, 3).mean(axis=0)
    assert centre[2] > 100 and centre[0] < 20 and centre[1] < 20  # BGR, as OpenCV gives
    assert capture_frame(camera)[250:350, 350:450, 0].mean() > 100  # RGB again
    # Exposure is log2 (OpenCV's V4L/DirectShow convention): one stop down halves the light.
    base = camera.get(cv2.CAP_PROP_EXPOSURE)
    assert camera.set(cv2.CAP_PROP_EXPOSURE, base - 1)
    _, darker = camera.read()
    assert darker is not None and darker[250:350, 350:450, 2].mean() < centre[2] - 30
    assert not camera.set(cv2.CAP_PROP_ZOOM, 2.0) and camera.get(cv2.CAP_PROP_ZOOM) == 0.0
    camera.release()
    assert not camera.isOpened() and camera.read() == (False, None)


def test_live_headless_meets_the_targets_and_measures_tone(
    small_true: DisplayProfile, small_template: DisplayProfile
) -> None:
    camera = SimulatedCamera(small_true, CAMERA)
    presenter = HeadlessPresenter()
    presenter.add_observer(camera)
    lines: list[str] = []
    result = calibrate_live(
        small_template,
        camera,
        presenter,
        LiveSettings(tone_levels=6),
        serial="S-1",
        log=lines.append,
    )
    assert len(result.passes) == 2
    first, second = (_lens_errors(p.profile, small_true) for p in result.passes)
    pitch, angle, center = second
    assert pitch <= 1e-5 and angle <= 1e-3 and center <= 0.005
    assert second[0] <= first[0]  # finer
    profile = result.profile
    assert profile.identity.serial == "S-1"
    assert profile.colour is not None and profile.colour.green.gamma == pytest.approx(2.2, abs=0.01)
    assert result.verification is not None and result.verification.passed
    assert profile.colour.delta_e_mean is not None and profile.colour.delta_e_mean <= 1.0
    provenance = profile.provenance
    assert provenance.source == "camera-calibration" and "moiré" in (provenance.method or "")
    assert "tone" in (provenance.method or "") and "pitch" in provenance.uncertainty
    assert presenter.shown[:3] == ["black", "white", "markers"]
    assert result.frames_shown == len(presenter.shown) == camera.frames_read
    assert any(line.startswith("lens pass 2") for line in lines)


def test_cli_failures_are_one_line(files, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    true, assumed = files
    # No camera at that index.
    status = main(["calibrate", "--camera", "97", "--profile", str(assumed), "--out", "x.json"])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and "no camera at '97'" in err[0], err
    with pytest.raises(DeviceNotFoundError):
        open_camera("97")
    # Markers missing: the simulated camera zoomed in on the middle of the panel.
    status = main([
        "calibrate", "--camera", f"sim:{true}", "--profile", str(assumed), "--no-window",
        "--out", str(tmp_path / "x.json"), "--sim-set", "fill=2.2", *SIM,
    ])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and err[-1].startswith("lfd: error: markers missing"), err
    assert "whole panel is in the frame" in err[-1] and not (tmp_path / "x.json").exists()
    # --store needs a serial.
    status = main(["calibrate", "--camera", f"sim:{true}", "--profile", str(assumed), "--store"])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and "--store needs the unit's serial" in err[0]
    # No display for the window (a real run always has the window).
    env_display = os.environ.pop("DISPLAY", None), os.environ.pop("WAYLAND_DISPLAY", None)
    try:
        status = main(["calibrate", "--camera", f"sim:{true}", "--profile", str(assumed),
                       "--out", str(tmp_path / "x.json")])  # fmt: skip
    finally:
        for key, value in zip(("DISPLAY", "WAYLAND_DISPLAY"), env_display, strict=True):
            if value is not None:
                os.environ[key] = value
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and "no graphical display" in err[0], err
    # Subcommand options stay with the subcommands.
    status = main(["calibrate", "--camera", "0", "patterns", "--profile", str(assumed),
                   "--out", str(tmp_path / "p")])  # fmt: skip
    assert status == 2 and "for the live path" in capsys.readouterr().err


def test_live_uncertain_lens_exits_1_and_is_not_stored(  # type: ignore[no-untyped-def]
    files, tmp_path: Path, capsys, monkeypatch
) -> None:
    # Untold, the markers place the simulated camera (which knows its focal length) only
    # to ±13 mm sideways on this 50-mm panel: the centre's σ misses its target (one pass
    # from the template: the pitch's too). The
    # profile is written to --out for a next pass, not stored as the unit's profile.
    true, assumed = files
    store, out = tmp_path / "store", tmp_path / "new.json"
    monkeypatch.setenv("LFD_PROFILE_DIR", str(store))
    status = main([
        "calibrate", "--camera", f"sim:{true}", "--profile", str(assumed), "--no-window",
        "--passes", "1", "--no-tone", "--out", str(out), "--store", "--serial", "LKG-SIM-7",
        *SIM,
    ])  # fmt: skip
    printed = capsys.readouterr()
    assert status == 1
    last = printed.err.strip().splitlines()[-1]
    assert last.startswith("lfd: uncertain: ") and "centre ± " in last, last
    assert "(target 0.005)" in last
    assert "position from the markers is uncertain" in last and "--camera-offset X Y" in last
    assert "not stored: the lens is uncertain" in printed.out
    notes = load_profile_file(out).provenance.notes or ""
    assert "; uncertain: " in notes and "centre ± " in notes
    assert ProfileStore(store).serials() == []


# --------------------------------------------------------------------------- under Xvfb

PANEL = VirtualMonitor("PANEL", 0, 0, 640, 480)


@pytest.fixture(scope="module")
def panel_screen() -> Iterator[XvfbServer]:
    with start_xvfb(640, 480, monitors=(PANEL,)) as server:
        yield server


def _env(server: XvfbServer, store: Path) -> dict[str, str]:
    return dict(
        server.env,
        LFD_PROFILE_DIR=str(store),
        PYTHONPATH=os.pathsep.join([str(REPO_ROOT), os.environ.get("PYTHONPATH", "")]),
    )


def test_live_end_to_end_through_the_window(
    panel_screen: XvfbServer, files, tmp_path: Path, small_true: DisplayProfile
) -> None:  # type: ignore[no-untyped-def]
    true, assumed = files
    store, out, report = tmp_path / "store", tmp_path / "new.json", tmp_path / "report.json"
    run = subprocess.run(
        [sys.executable, "-m", "lfd", "calibrate", "--camera", f"sim:{true}", "--profile",
         str(assumed), "--out", str(out), "--store", "--serial", "LKG-SIM-7", "--settle", "0.05",
         "--report", str(report), "--cube", str(tmp_path / "panel.cube"),
         "--camera-offset", "0", "0", *SIM],
        cwd=REPO_ROOT, env=_env(panel_screen, store), capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert "showing the patterns on monitor 0 PANEL 640x480+0+0" in run.stderr
    assert "passes DisplayCAL's criteria" in run.stdout
    measured = load_profile_file(out)
    pitch, angle, center = _lens_errors(measured, small_true)
    assert pitch <= 1e-5 and angle <= 1e-3 and center <= 0.005
    stored = ProfileStore(store).load("LKG-SIM-7")
    assert stored == measured and stored.colour is not None
    assert stored.provenance.origin == f"live camera sim:{true}"
    assert json.loads(report.read_text())["verification"]["passed"] is True
    assert (tmp_path / "panel.cube").read_text().startswith('TITLE "lfd tone compensation"')


_PRESENT = """
import sys
import numpy as np
from calibration.live import WindowPresenter
from lfd.output.screens import list_monitors, select_monitor
image = np.load(sys.argv[1])
presenter = WindowPresenter(select_monitor(list_monitors(), "auto", (640, 480)), settle_s=0.05)
presenter.show("markers", image)
print("shown", flush=True)
sys.stdin.readline()
presenter.close()
"""


def test_the_window_presenter_puts_each_frame_on_screen_1to1(
    panel_screen: XvfbServer, small_template: DisplayProfile, tmp_path: Path
) -> None:
    image = render_pattern(design_patterns(small_template), "fine-1")
    np.save(tmp_path / "frame.npy", image)
    process = subprocess.Popen(
        [sys.executable, "-c", _PRESENT, str(tmp_path / "frame.npy")],
        cwd=REPO_ROOT, env=_env(panel_screen, tmp_path / "store"), stdin=subprocess.PIPE,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert process.stdout is not None and process.stdin is not None
        line = process.stdout.readline()  # "" if it died: then its stderr says why
        assert line.strip() == "shown", process.stderr.read() if process.stderr else ""
        screen = grab_root(panel_screen)
        process.stdin.write("\n")
        process.stdin.flush()
        assert process.wait(timeout=30) == 0
    finally:
        if process.poll() is None:
            process.kill()
            process.wait(timeout=10)
    assert np.array_equal(PANEL.crop(screen), image)
