"""Previews: the sweep's frames, and files that are complete or absent (never truncated)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from conversion.preview import preview_frames, write_preview
from lfd.errors import InputError

REPO_ROOT = Path(__file__).resolve().parents[2]


def _views(count: int = 5, height: int = 24, width: int = 32) -> np.ndarray:
    return np.random.default_rng(count).integers(0, 255, (count, height, width, 3), np.uint8)


def test_the_sweep_goes_there_and_back() -> None:
    views = _views(4)
    frames = preview_frames(views, max_side=None)
    assert len(frames) == 6  # 0 1 2 3 2 1
    np.testing.assert_array_equal(frames[4], views[2])
    assert preview_frames(views, max_side=16)[0].shape == (12, 16, 3)


@pytest.mark.parametrize("extension", [".gif", ".mp4", ".webp"])
def test_a_preview_is_written_whole_and_leaves_no_temporary_file(
    tmp_path: Path, extension: str
) -> None:
    path = write_preview(tmp_path / f"sweep{extension}", _views())
    assert [p.name for p in tmp_path.iterdir()] == [path.name]
    capture = cv2.VideoCapture(str(path))
    frames = 0
    while capture.read()[0]:
        frames += 1
    capture.release()
    assert frames == 8


@pytest.mark.parametrize("fps", [0.0, -1.0, float("nan"), float("inf")])
def test_a_bad_frame_rate_is_refused(tmp_path: Path, fps: float) -> None:
    with pytest.raises(InputError, match="frame rate"):
        write_preview(tmp_path / "sweep.gif", _views(), fps=fps)
    assert list(tmp_path.iterdir()) == []


def test_output_under_a_file_is_one_clear_error(tmp_path: Path) -> None:
    (tmp_path / "afile").write_text("x")
    with pytest.raises(InputError, match="a part of the path is a file"):
        write_preview(tmp_path / "afile" / "sweep.gif", _views())


@pytest.mark.parametrize("extension", [".mp4", ".gif"])
def test_ctrl_c_mid_write_leaves_no_truncated_file(tmp_path: Path, extension: str) -> None:
    # A real SIGINT to a process writing previews one after another: whenever it lands,
    # every file under a final name is complete and no temporary file is left.
    script = textwrap.dedent(
        f"""
        import itertools, sys
        import numpy as np
        from conversion.preview import write_preview
        views = np.random.default_rng(0).integers(0, 255, (40, 240, 240, 3), np.uint8)
        for index in itertools.count():
            write_preview(sys.argv[1] + f"/p{{index}}{extension}", views, max_side=None)
        """
    )
    child = subprocess.Popen(
        [sys.executable, "-c", script, str(tmp_path)],
        cwd=REPO_ROOT,
        env={**os.environ, "PYTHONPATH": str(REPO_ROOT)},
        stderr=subprocess.PIPE,
    )
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            names = [p.name for p in tmp_path.iterdir()]
            if f"p0{extension}" in names and any(".tmp" in name for name in names):
                break  # one preview done, the next one being written
            time.sleep(0.01)
        else:
            pytest.fail("the child never started a second preview")
        child.send_signal(signal.SIGINT)
        _, stderr = child.communicate(timeout=30)
    finally:
        child.kill()
    assert b"KeyboardInterrupt" in stderr
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names and not [name for name in names if ".tmp" in name or name.startswith(".")]
    for name in names:
        capture = cv2.VideoCapture(str(tmp_path / name))
        frames = 0
        while capture.read()[0]:
            frames += 1
        capture.release()
        assert frames == 78, name  # 40 views there and back: complete
