"""``lfd show`` end to end: a real Xvfb with two monitors, a real subprocess, a real screenshot.

The X server has a 3584x2048 screen split into two RandR monitors of different sizes,
``LEFT`` (2048x1536 at +0+0) and ``PORTRAIT`` (1536x2048 at +2048+0, a Looking Glass
Portrait's native mode). ``lfd show`` runs as a subprocess; once it reports the image on
screen, ``xwd -root`` takes a screenshot that is compared with the image pixel for pixel.
"""

from __future__ import annotations

import os
import queue
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from conversion.imageio import write_image
from lfd.cli import main
from tests.xvfb import VirtualMonitor, XvfbServer, grab_root, start_xvfb

REPO_ROOT = Path(__file__).resolve().parents[3]
LEFT = VirtualMonitor("LEFT", 0, 0, 2048, 1536)
PORTRAIT = VirtualMonitor("PORTRAIT", 2048, 0, 1536, 2048)
SCREEN_SIZE = (3584, 2048)
#: Generous: llvmpipe, Python start-up and OpenCV import on a loaded CI machine.
SHOWN_TIMEOUT_S = 60.0


@pytest.fixture(scope="module")
def two_monitors() -> Iterator[XvfbServer]:
    with start_xvfb(*SCREEN_SIZE, monitors=(LEFT, PORTRAIT)) as server:
        yield server


def noise_image(width: int, height: int, seed: int) -> NDArray[np.uint8]:
    """Uniform 8-bit RGB noise: every value 0..255 in every channel, no two rows alike."""
    return np.random.default_rng(seed).integers(0, 256, (height, width, 3), dtype=np.uint8)


def write_png(folder: Path, name: str, image: NDArray[np.uint8]) -> Path:
    return write_image(folder / name, image)


class ShowProcess:
    """``python -m lfd show ...`` with its stderr read line by line in the background."""

    def __init__(self, arguments: Sequence[str], env: dict[str, str]) -> None:
        env = dict(env, PYTHONPATH=os.pathsep.join([str(REPO_ROOT), env.get("PYTHONPATH", "")]))
        self.process = subprocess.Popen(
            [sys.executable, "-m", "lfd", "show", *arguments],
            cwd=REPO_ROOT,
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.lines: queue.Queue[str | None] = queue.Queue()
        self.stderr: list[str] = []
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self) -> None:
        assert self.process.stderr is not None
        for line in self.process.stderr:
            self.lines.put(line)
        self.lines.put(None)

    def wait_until_shown(self, timeout: float = SHOWN_TIMEOUT_S) -> str:
        """The ``lfd: showing ...`` line; fails with all of stderr if the process ends first."""
        deadline = time.monotonic() + timeout
        while True:
            try:
                line = self.lines.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                self.kill()
                pytest.fail(f"lfd show did not show the image in {timeout} s: {self.stderr}")
            if line is None:
                self.process.wait(timeout=30)
                pytest.fail(f"lfd show exited {self.process.returncode}: {''.join(self.stderr)}")
            self.stderr.append(line)
            if line.startswith("lfd: showing "):
                return line

    def finish(self, timeout: float = 30.0) -> tuple[int, str]:
        """Wait for the exit; return ``(status, all of stderr)``."""
        try:
            self.process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            pytest.fail(f"lfd show did not exit within {timeout} s")
        while (line := self.lines.get(timeout=10)) is not None:
            self.stderr.append(line)
        return self.process.returncode, "".join(self.stderr)

    def kill(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait(timeout=10)


def run_show(
    arguments: Sequence[str], env: dict[str, str], timeout: float = 60.0
) -> tuple[int, str]:
    process = ShowProcess(arguments, env)
    return process.finish(timeout=timeout)


# --------------------------------------------------------------------------- on screen


@pytest.mark.slow
@pytest.mark.parametrize("display", ["auto", "PORTRAIT", "1"])
def test_shows_image_1to1_on_exactly_the_chosen_monitor(
    two_monitors: XvfbServer, tmp_path: Path, display: str
) -> None:
    image = noise_image(PORTRAIT.width, PORTRAIT.height, seed=1536)
    path = write_png(tmp_path, "portrait.png", image)
    show = ShowProcess([str(path), "--display", display, "--seconds", "120"], two_monitors.env)
    try:
        announced = show.wait_until_shown()
        screen = grab_root(two_monitors)
    finally:
        show.process.send_signal(signal.SIGTERM)
    status, stderr = show.finish()

    # Mesa's software rasteriser drew it, so the comparison is about lfd, not a GPU driver.
    assert "llvmpipe" in announced, announced
    assert "PORTRAIT 1536x2048+2048+0" in announced
    assert screen.shape == (SCREEN_SIZE[1], SCREEN_SIZE[0], 3)
    shown = PORTRAIT.crop(screen)
    mismatched = np.count_nonzero(np.any(shown != image, axis=2))
    assert mismatched == 0, f"{mismatched} of {image.shape[0] * image.shape[1]} pixels differ"
    # Nothing leaked onto the other monitor: it shows the bare (black) root window.
    assert not LEFT.crop(screen).any()
    assert status == 0, stderr  # SIGTERM is an orderly stop


@pytest.mark.slow
def test_auto_picks_the_other_monitor_for_an_image_of_its_size(
    two_monitors: XvfbServer, tmp_path: Path
) -> None:
    image = noise_image(LEFT.width, LEFT.height, seed=2048)
    path = write_png(tmp_path, "landscape.png", image)
    show = ShowProcess([str(path), "--seconds", "120"], two_monitors.env)
    try:
        announced = show.wait_until_shown()
        screen = grab_root(two_monitors)
    finally:
        show.process.send_signal(signal.SIGINT)
    status, stderr = show.finish()

    assert "LEFT 2048x1536+0+0" in announced
    assert np.array_equal(LEFT.crop(screen), image)
    assert not PORTRAIT.crop(screen).any()
    assert status == 130, stderr  # Ctrl-C, as everywhere in the CLI


@pytest.mark.slow
@pytest.mark.parametrize(
    ("size", "seed"),
    [((1001, 703), 1), ((2048, 1536), 2)],
    ids=["smaller-odd-width", "larger-cropped"],
)
def test_allow_mismatch_centres_the_image_unscaled(
    two_monitors: XvfbServer, tmp_path: Path, size: tuple[int, int], seed: int
) -> None:
    width, height = size
    image = noise_image(width, height, seed)
    path = write_png(tmp_path, "odd.png", image)
    show = ShowProcess(
        [str(path), "--display", "PORTRAIT", "--allow-mismatch", "--seconds", "120"],
        two_monitors.env,
    )
    try:
        show.wait_until_shown()
        screen = grab_root(two_monitors)
    finally:
        show.process.send_signal(signal.SIGTERM)
    status, stderr = show.finish()
    assert status == 0, stderr

    expected = np.zeros((PORTRAIT.height, PORTRAIT.width, 3), dtype=np.uint8)
    copy_w, copy_h = min(width, PORTRAIT.width), min(height, PORTRAIT.height)
    sx, sy = (width - copy_w) // 2, (height - copy_h) // 2
    dx, dy = (PORTRAIT.width - copy_w) // 2, (PORTRAIT.height - copy_h) // 2
    expected[dy : dy + copy_h, dx : dx + copy_w] = image[sy : sy + copy_h, sx : sx + copy_w]
    assert np.array_equal(PORTRAIT.crop(screen), expected)


@pytest.mark.slow
def test_seconds_closes_the_window_by_itself(two_monitors: XvfbServer, tmp_path: Path) -> None:
    path = write_png(tmp_path, "p.png", noise_image(PORTRAIT.width, PORTRAIT.height, seed=3))
    show = ShowProcess([str(path), "--seconds", "1.5"], two_monitors.env)
    show.wait_until_shown()
    shown_at = time.monotonic()
    status, stderr = show.finish(timeout=30)
    elapsed = time.monotonic() - shown_at
    assert status == 0, stderr
    assert 1.0 <= elapsed < 15.0, elapsed
    # The window is gone: the monitor is back to the bare root window.
    assert not PORTRAIT.crop(grab_root(two_monitors)).any()


@pytest.mark.slow
def test_a_quilt_with_profile_is_interlaced_then_shown(
    two_monitors: XvfbServer, tmp_path: Path
) -> None:
    from conversion.interlace.reference import interlace_reference
    from conversion.quilt import QuiltLayout
    from lfd.profiles import render_parameters, resolve_profile

    quilt = noise_image(320, 360, seed=45)  # 8x6 tiles of 40x60
    path = write_png(tmp_path, "scene_qs8x6a0.75.png", quilt)
    show = ShowProcess(
        [str(path), "--profile", "lkg-portrait", "--seconds", "120"], two_monitors.env
    )
    try:
        announced = show.wait_until_shown()
        screen = grab_root(two_monitors)
    finally:
        show.process.send_signal(signal.SIGTERM)
    status, stderr = show.finish()
    assert status == 0, stderr

    params = render_parameters(resolve_profile("lkg-portrait"))
    expected = interlace_reference(quilt, params, QuiltLayout(8, 6, 320, 360, 0.75))
    assert "PORTRAIT" in announced  # auto found the monitor of the Portrait's native size
    assert np.array_equal(PORTRAIT.crop(screen), expected)


# --------------------------------------------------------------------------- refusals


def test_image_of_another_size_is_refused_in_one_line(
    two_monitors: XvfbServer, tmp_path: Path
) -> None:
    path = write_png(tmp_path, "landscape.png", noise_image(2048, 1536, seed=4))
    status, stderr = run_show(
        [str(path), "--display", "PORTRAIT", "--seconds", "5"], two_monitors.env
    )
    assert status == 2
    assert stderr.count("\n") == 1, stderr
    assert stderr.startswith("lfd: error: ")
    assert "image is 2048x1536 but monitor PORTRAIT is 1536x2048" in stderr
    assert "--allow-mismatch" in stderr


def test_auto_without_a_monitor_of_the_image_size_lists_the_monitors(
    two_monitors: XvfbServer, tmp_path: Path
) -> None:
    path = write_png(tmp_path, "square.png", noise_image(640, 640, seed=5))
    status, stderr = run_show([str(path), "--seconds", "5"], two_monitors.env)
    assert status == 2
    assert stderr.count("\n") == 1, stderr
    assert "no monitor has the image's size 640x640" in stderr
    assert "0 LEFT 2048x1536+0+0" in stderr
    assert "1 PORTRAIT 1536x2048+2048+0" in stderr


def test_unknown_display_name_lists_the_monitors(two_monitors: XvfbServer, tmp_path: Path) -> None:
    path = write_png(tmp_path, "p.png", noise_image(PORTRAIT.width, PORTRAIT.height, seed=6))
    status, stderr = run_show([str(path), "--display", "HDMI-9"], two_monitors.env)
    assert status == 2
    assert "no monitor matches --display 'HDMI-9'" in stderr
    assert "PORTRAIT 1536x2048+2048+0" in stderr


def test_without_a_display_it_fails_in_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write_png(tmp_path, "p.png", noise_image(8, 8, seed=7))
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    if sys.platform in ("win32", "darwin"):
        pytest.skip("Windows and macOS always have a display session")
    assert main(["show", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert "no graphical display: neither DISPLAY nor WAYLAND_DISPLAY is set" in err


def test_missing_image_fails_in_one_line(two_monitors: XvfbServer, tmp_path: Path) -> None:
    status, stderr = run_show([str(tmp_path / "nope.png")], two_monitors.env)
    assert status == 2
    assert stderr.strip() == f"lfd: error: {tmp_path / 'nope.png'}: no such file"


@pytest.mark.slow
def test_a_quilt_is_interlaced_for_the_detected_panel_and_shown_on_its_monitor(
    two_monitors: XvfbServer, tmp_path: Path
) -> None:
    # An emulated Portrait stands in for the attached unit: lfd show detects it, reads its
    # calibration over the Gen1 HID protocol, interlaces the quilt for it, and picks the
    # monitor of its native size.
    from conversion.interlace import interlace
    from conversion.quilt import QuiltLayout, format_quilt_name
    from lfd.profiles import load_template, render_parameters

    layout = QuiltLayout(8, 6, 1680, 1680, 0.75)  # a small quilt: any layout interlaces
    quilt = noise_image(layout.width, layout.height, seed=48)
    path = write_png(tmp_path, format_quilt_name("scene", layout), quilt)
    expected = interlace(quilt, render_parameters(load_template("lkg-portrait")), layout)
    show = ShowProcess(
        [str(path), "--emulate", "gen1=lkg-portrait", "--seconds", "120"], two_monitors.env
    )
    try:
        announced = show.wait_until_shown()
        screen = grab_root(two_monitors)
    finally:
        show.process.send_signal(signal.SIGTERM)
    status, stderr = show.finish()
    assert "PORTRAIT 1536x2048+2048+0" in announced
    assert np.array_equal(PORTRAIT.crop(screen), expected)
    assert status == 0, stderr


def test_a_quilt_without_profile_or_panel_is_a_clear_error(
    two_monitors: XvfbServer, tmp_path: Path
) -> None:
    path = write_png(tmp_path, "scene_qs8x6a0.75.png", noise_image(840, 840, seed=1))
    status, stderr = run_show([str(path), "--seconds", "1"], two_monitors.env)
    assert status == 2
    assert "no panel detected" in stderr and "Traceback" not in stderr
