"""``lfd convert VIDEO``: routing from ``lfd convert``, outputs, and one-line failures."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conversion.video.synthetic import synthetic_video
from conversion.video_io import VideoWriter, probe_video
from lfd.cli import main
from lfd.cli.convert_video import is_video_invocation

REPO = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A tiny panel profile, a 12-frame scene video, its depth video and a truncated copy."""
    folder = tmp_path_factory.mktemp("video-cli")
    data = json.loads((REPO / "profiles/looking-glass/lkg-portrait.json").read_text())
    data["panel"].update(width=96, height=128)
    data["viewing"]["quilt"].update(columns=4, rows=2, width=192, height=256, aspect=0.75)
    profile = folder / "tiny.json"
    profile.write_text(json.dumps(data))
    rgb, z = synthetic_video(96, 128, 12)
    video, depth, whole = folder / "scene.mp4", folder / "depth.mp4", folder / "whole.mkv"
    for path, frames in ((video, rgb), (whole, rgb)):
        with VideoWriter(path, width=96, height=128, fps=25) as writer:
            for frame in frames:
                writer.write(frame)
    with VideoWriter(depth, width=96, height=128, fps=25, pix_fmt="yuv444p") as writer:
        for frame in z:
            grey = np.clip((1.0 / frame - 0.6) / 0.8 * 255, 0, 255).astype(np.uint8)
            writer.write(np.repeat(grey[:, :, None], 3, axis=2))
    truncated = folder / "cut.mkv"
    truncated.write_bytes(whole.read_bytes()[: int(whole.stat().st_size * 0.6)])
    return {"profile": profile, "video": video, "depth": depth, "truncated": truncated}


@pytest.mark.parametrize(
    ("argv", "video"),
    [
        (["in.mp4", "-o", "panel.mkv"], True),
        (["--profile", "p.json", "clip.MOV", "--quilt", "q.mp4"], True),
        (["photo.png", "-o", "panel.mkv"], False),
        (["--out", "x.mp4", "photo.jpg"], False),
        (["--rgbd-input", "rgbd.mkv", "-o", "p.mkv"], True),
        ([], False),
    ],
)
def test_a_video_input_is_routed_by_its_extension(argv: list[str], video: bool) -> None:
    assert is_video_invocation(argv) is video


def test_convert_video_writes_quilt_and_panel(files, tmp_path: Path, capsys) -> None:
    quilt, panel = tmp_path / "clip.mp4", tmp_path / "clip_panel.mkv"
    argv = ["convert", str(files["video"]), "--profile", str(files["profile"]), "--quilt"]
    argv += [str(quilt), "-o", str(panel), "--depth", str(files["depth"]), "--chunk-frames", "5"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    written = tmp_path / "clip_qs4x2a0.75.mp4"
    assert f"quilt    {written}" in out and f"panel    {panel}" in out and "12 frames" in out
    assert probe_video(written).frame_count == 12
    assert probe_video(panel).pix_fmt == "yuv444p"


def test_four_two_zero_panel_video_is_refused_with_the_reason(files, tmp_path, capsys) -> None:
    argv = ["convert", str(files["video"]), "--profile", str(files["profile"]), "-o"]
    argv += [str(tmp_path / "p.mp4"), "--pix-fmt", "yuv420p"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "crosstalk" in err[0]
    assert not list(tmp_path.iterdir())


def test_a_truncated_video_is_converted_up_to_the_break(files, tmp_path, capsys) -> None:
    quilt = tmp_path / "q_qs4x2a0.75.mp4"
    argv = ["convert", str(files["truncated"]), "--profile", str(files["profile"]), "--quilt"]
    assert main([*argv, str(quilt)]) == 2
    captured = capsys.readouterr()
    error = captured.err.strip().splitlines()[-1]
    assert "ends early" in error and "frames before it were converted" in error
    frames = probe_video(quilt)
    assert 0 < (frames.frame_count or 0) < 12 and f"quilt    {quilt}" in captured.out


def test_an_image_input_still_goes_to_the_image_converter(capsys) -> None:
    assert main(["convert", "photo.png", "-o", "p.png", "--start", "1"]) == 2
    assert "--start" in capsys.readouterr().err  # the image command has no such option


def test_failures_are_one_line_in_a_real_process(files, tmp_path: Path) -> None:
    missing = tmp_path / "missing.mp4"
    done = subprocess.run(
        [sys.executable, "-m", "lfd", "convert", str(missing), "--quilt", str(tmp_path / "q.mp4")],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=REPO,
    )
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "missing.mp4" in lines[0] and "Traceback" not in done.stderr


def test_ctrl_c_leaves_no_final_file_and_resume_finishes(files, tmp_path: Path) -> None:
    import signal
    import time

    quilt = tmp_path / "q_qs4x2a0.75.mp4"
    argv = [sys.executable, "-m", "lfd", "convert", str(files["video"]), "--profile"]
    # One frame per chunk: after the second chunk, ten more and the join are still to come.
    argv += [str(files["profile"]), "--quilt", str(quilt), "--chunk-frames", "1"]
    process = subprocess.Popen(argv, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    chunks = tmp_path / f".{quilt.name}.lfd-chunks"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not list(chunks.glob("00001_quilt.mp4")):
        time.sleep(0.005)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130 and b"Traceback" not in err
    assert not quilt.exists() and (chunks / "manifest.json").is_file()
    assert main([*argv[3:], "--resume"]) == 0
    assert probe_video(quilt).frame_count == 12 and not chunks.exists()
