"""``lfd play`` end to end: a real subprocess on a real Xvfb (llvmpipe), real PyAV videos.

The X server's one monitor is the size of a small test panel (64x48, Portrait optics); each
test writes that profile and plays through ``python -m lfd play ... --profile FILE``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np
import pytest

from conversion.imageio import read_image, write_image
from conversion.interlace.reference import interlace_reference
from conversion.quilt import QuiltLayout
from conversion.video_io import read_frames
from lfd.profiles import render_parameters
from tests.lfd.playback.media import (
    LAYOUT,
    PANEL_SIZE,
    noise,
    rgbd_frame,
    small_profile,
    write_small_profile,
    write_sound_only,
    write_video,
)
from tests.xvfb import XvfbServer, start_xvfb

REPO_ROOT = Path(__file__).resolve().parents[3]
#: Share of subpixels the GPU may change against the float64 reference (ties; issue 9).
GPU_TOLERANCE = 0.001
PARAMS = render_parameters(small_profile())


@pytest.fixture(scope="module")
def panel_display() -> Iterator[XvfbServer]:
    with start_xvfb(*PANEL_SIZE) as server:
        yield server


def run_play(
    arguments: Sequence[str], server: XvfbServer, timeout: float = 60.0, **env: str
) -> tuple[int, str]:
    """``python -m lfd play ...``: ``(status, stderr)``; fails the test if it hangs."""
    environment = dict(server.env, PYTHONPATH=str(REPO_ROOT), **env)
    try:
        done = subprocess.run(
            [sys.executable, "-m", "lfd", "play", *arguments],
            cwd=REPO_ROOT,
            env=environment,
            stdin=subprocess.DEVNULL,
            capture_output=True,
            text=True,
            timeout=timeout,
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"lfd play {' '.join(arguments)} did not finish within {timeout} s")
    assert "Traceback" not in done.stderr, done.stderr
    return done.returncode, done.stderr


def differing(a: np.ndarray, b: np.ndarray) -> float:
    assert a.shape == b.shape
    return float(np.count_nonzero(a != b)) / a.size


@pytest.fixture
def profile_file(tmp_path: Path) -> Path:
    return write_small_profile(tmp_path)


@pytest.mark.parametrize("interlacer", ["gpu", "cpu"])
def test_frames_n_presents_exactly_n_and_the_capture_is_the_reference(
    panel_display: XvfbServer, tmp_path: Path, profile_file: Path, interlacer: str
) -> None:
    from conversion.interlace.gpu import yuv_to_rgb_reference

    frames = [noise(64, 48, seed, block=4) for seed in range(20)]
    clip = write_video(tmp_path / "clip_qs4x3a0.75.mp4", frames)
    capture, stats_file = tmp_path / "shown.png", tmp_path / "stats.json"
    arguments = [str(clip), "--profile", str(profile_file), "--frames", "7"]
    arguments += ["--capture", str(capture), "--stats", str(stats_file)]
    status, stderr = run_play([*arguments, f"--{interlacer}"], panel_display)
    assert status == 0, stderr
    stats = json.loads(stats_file.read_text())
    assert stats["frames_presented"] == 7
    assert stats["interlacer"] == interlacer and stats["decoder"] == "software"
    assert "llvmpipe" in stats["renderer"]
    assert stats["frames_dropped"] >= 0 and stats["items"] == 1
    assert 0 < stats["frame_ms_p50"] <= stats["frame_ms_p99"] < 2000
    assert 0 < stats["fps"] < 100
    # The capture is the last presented frame, identified by its timestamp.
    decoded = [f for f in read_frames(clip, output="planes") if f.pts_s == stats["last_pts_s"]]
    assert len(decoded) == 1
    frame = decoded[0]
    # YUV -> RGB in the shader or in the numba kernel: the float64 formula is the reference.
    rgb = yuv_to_rgb_reference(
        *frame.planes, matrix=frame.matrix, range="pc" if frame.full_range else "tv"
    )
    expected = interlace_reference(rgb, PARAMS, LAYOUT)
    if interlacer == "cpu":
        assert np.array_equal(read_image(capture), expected)
    else:
        assert differing(read_image(capture), expected) <= GPU_TOLERANCE
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []


def test_a_folder_plays_in_name_order(
    panel_display: XvfbServer, tmp_path: Path, profile_file: Path
) -> None:
    folder = tmp_path / "show"
    folder.mkdir()
    images = {name: noise(*PANEL_SIZE, seed) for seed, name in enumerate(["b10", "a2", "b9"])}
    for name, image in images.items():
        write_image(folder / f"{name}.png", image)
    capture = tmp_path / "last.png"
    status, stderr = run_play(
        [
            str(folder),
            "--profile",
            str(profile_file),
            "--seconds",
            "0.1",
            "--capture",
            str(capture),
        ],
        panel_display,
    )
    assert status == 0, stderr
    played = [line.split()[2] for line in stderr.splitlines() if line.startswith("lfd: playing")]
    assert played == ["a2.png", "b9.png", "b10.png"]
    assert np.array_equal(read_image(capture), images["b10"])


@pytest.mark.parametrize("how", ["option", "sidecar"])
def test_an_untagged_quilt_by_option_or_sidecar(
    panel_display: XvfbServer, tmp_path: Path, profile_file: Path, how: str
) -> None:
    quilt = noise(96, 48, 70)  # 6x2 tiles of 16x24
    path = write_image(tmp_path / "untagged.png", quilt)
    extra = ["--quilt", "6x2a0.75"] if how == "option" else []
    if how == "sidecar":
        (tmp_path / "untagged.png.json").write_text('{"cols": 6, "rows": 2, "aspect": 0.75}')
    capture = tmp_path / "shown.png"
    extra += ["--capture", str(capture)]
    status, stderr = run_play(
        [str(path), "--profile", str(profile_file), "--frames", "1", "--cpu", *extra],
        panel_display,
    )
    assert status == 0, stderr
    assert "quilt still 6x2 tiles" in stderr
    expected = interlace_reference(quilt, PARAMS, QuiltLayout(6, 2, 96, 48, 0.75))
    assert np.array_equal(read_image(capture), expected)


def test_an_rgbd_video_shows_the_converters_views(
    panel_display: XvfbServer, tmp_path: Path, profile_file: Path
) -> None:
    from conversion.inputs import split_rgbd
    from conversion.pipeline import convert

    clip = write_video(tmp_path / "rgbd.mp4", [rgbd_frame(32, 24, s) for s in range(3)])
    capture, stats_file = tmp_path / "shown.png", tmp_path / "stats.json"
    outputs = ["--capture", str(capture), "--stats", str(stats_file)]
    status, stderr = run_play(
        [str(clip), "--profile", str(profile_file), "--frames", "1", "--cpu", *outputs],
        panel_display,
    )
    assert status == 0, stderr
    assert "(rgbd video)" in stderr
    first = next(read_frames(clip))
    colour, depth = split_rgbd(first.rgb)
    conversion = convert(colour, profile=small_profile(), depth=depth, tone=False)
    expected = interlace_reference(conversion.quilt, PARAMS, conversion.layout)
    assert np.array_equal(read_image(capture), expected)


def test_without_opengl_3_3_it_interlaces_on_the_cpu_with_one_note(
    panel_display: XvfbServer, tmp_path: Path, profile_file: Path
) -> None:
    # Mesa caps the context at OpenGL 3.0 for real (MESA_GL_VERSION_OVERRIDE): no mocks.
    quilt = noise(64, 48, 80)
    path = write_image(tmp_path / "scene_qs4x3a0.75.png", quilt)
    capture, stats_file = tmp_path / "shown.png", tmp_path / "stats.json"
    outputs = ["--capture", str(capture), "--stats", str(stats_file)]
    status, stderr = run_play(
        [str(path), "--profile", str(profile_file), "--frames", "1", *outputs],
        panel_display,
        MESA_GL_VERSION_OVERRIDE="3.0",
    )
    assert status == 0, stderr
    notes = [line for line in stderr.splitlines() if line.startswith("lfd: note:")]
    assert notes == [
        "lfd: note: no OpenGL 3.3 context (the window has OpenGL 3.0): interlacing on the "
        "CPU (numba) instead"
    ]
    assert json.loads(stats_file.read_text())["interlacer"] == "cpu"
    assert np.array_equal(read_image(capture), interlace_reference(quilt, PARAMS, LAYOUT))


def test_under_software_opengl_it_picks_the_cpu_with_one_note_and_gpu_forces_the_shader(
    panel_display: XvfbServer, tmp_path: Path, profile_file: Path
) -> None:
    quilt = noise(64, 48, 81)
    path = write_image(tmp_path / "scene_qs4x3a0.75.png", quilt)
    stats_file = tmp_path / "stats.json"
    arguments = [str(path), "--profile", str(profile_file), "--frames", "1"]
    status, stderr = run_play([*arguments, "--stats", str(stats_file)], panel_display)
    assert status == 0, stderr
    notes = [line for line in stderr.splitlines() if line.startswith("lfd: note:")]
    assert notes == [
        "lfd: note: software OpenGL (llvmpipe): interlacing on the CPU (numba), faster there "
        "than the shader for stills, quilt videos and RGB-D (--gpu forces the shader)"
    ]
    assert json.loads(stats_file.read_text())["interlacer"] == "cpu"
    status, stderr = run_play([*arguments, "--gpu", "--stats", str(stats_file)], panel_display)
    assert status == 0, stderr
    assert [line for line in stderr.splitlines() if line.startswith("lfd: note:")] == []
    assert json.loads(stats_file.read_text())["interlacer"] == "gpu"
    status, stderr = run_play([*arguments, "--gpu", "--cpu"], panel_display)
    assert status == 2
    assert stderr.strip() == "lfd: error: give either --cpu or --gpu, not both"


def test_sound_is_skipped_with_one_note(
    panel_display: XvfbServer, tmp_path: Path, profile_file: Path
) -> None:
    clip = write_video(
        tmp_path / "clip_qs4x3a0.75.mp4", [noise(64, 48, s, 4) for s in range(3)], audio=True
    )
    status, stderr = run_play([str(clip), "--profile", str(profile_file)], panel_display)
    assert status == 0, stderr
    notes = [line for line in stderr.splitlines() if "audio skipped" in line]
    assert len(notes) == 1 and notes[0].startswith("lfd: note: audio skipped: clip_qs4x3a0.75")


def test_a_truncated_video_stops_with_a_note_saying_what_was_shown(
    panel_display: XvfbServer, tmp_path: Path, profile_file: Path
) -> None:
    whole = write_video(tmp_path / "whole.mkv", [noise(64, 48, s, 4) for s in range(50)])
    cut = tmp_path / "cut_qs4x3a0.75.mkv"
    data = whole.read_bytes()
    cut.write_bytes(data[: len(data) * 6 // 10])
    stats_file = tmp_path / "stats.json"
    started = time.monotonic()
    status, stderr = run_play(
        [str(cut), "--profile", str(profile_file), "--stats", str(stats_file)],
        panel_display,
        timeout=30,
    )
    assert time.monotonic() - started < 30
    assert status == 2
    last = stderr.strip().splitlines()[-1]
    assert last.startswith(f"lfd: error: {cut}: the stream broke after ")
    assert "frames (" in last and "s shown)" in last and "stream ends early" in last
    shown = json.loads(stats_file.read_text())["frames_presented"]
    assert f"broke after {shown} frames" in last and 0 < shown < 50


def bad_input(kind: str, folder: Path) -> Path:
    """A file of one kind of bad input (``missing`` is not created)."""
    if kind == "missing":
        return folder / "missing.png"
    if kind == "corrupt":
        path = folder / "corrupt_qs4x3.png"
        path.write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 64)  # a PNG signature, then nothing
        return path
    if kind == "no-frames":
        return write_sound_only(folder / "sound.mp4")
    if kind.startswith("fifo"):
        path = folder / ("pipe.png" if kind == "fifo-image" else "pipe.mp4")
        os.mkfifo(path)  # never opened for writing: reading it would wait forever
        return path
    if kind == "wrong-size":
        return write_image(folder / "wrong.png", noise(50, 40, 2))
    return write_image(folder / "q_qs4x3.png", noise(64, 48, 3))


@pytest.mark.parametrize(
    ("kind", "arguments", "message"),
    [
        ("missing", [], "missing.png: no such file"),
        ("corrupt", [], "not a readable image"),
        ("quilt", ["--quilt", "8x"], "--quilt must be COLUMNSxROWS"),
        ("no-frames", [], "has no video stream"),
        ("fifo-image", [], "not a regular file"),
        ("fifo-video", [], "pipe.mp4: not a regular file (a device, pipe or socket)"),
        ("wrong-size", [], "is 50x40, not the panel's 64x48"),
        ("quilt", ["--capture", "{input}"], "refusing to overwrite an input"),
        ("quilt", ["--seconds", "1", "--frames", "2"], "either --seconds or --frames"),
        ("quilt", ["--seconds", "nan"], "'nan' is not a finite number"),
        (
            "quilt",
            ["--profile", "lkg-portrait", "--display", "0"],
            "monitor screen is 64x48 but the panel",
        ),
    ],
    ids=[
        "missing",
        "corrupt",
        "bad-layout",
        "no-frames",
        "fifo-image",
        "fifo-video",
        "wrong-size",
        "overwrite",
        "limits",
        "nan",
        "monitor-size",
    ],
)
def test_bad_input_is_one_line_and_exit_2(
    panel_display: XvfbServer,
    tmp_path: Path,
    profile_file: Path,
    kind: str,
    arguments: list[str],
    message: str,
) -> None:
    path = bad_input(kind, tmp_path)
    before = path.read_bytes() if path.is_file() else None
    extra = [argument.replace("{input}", str(path)) for argument in arguments]
    limit = [] if "--seconds" in extra else ["--frames", "1"]
    status, stderr = run_play(
        [str(path), "--profile", str(profile_file), *limit, *extra], panel_display
    )
    assert status == 2
    assert stderr.count("\n") == 1 and stderr.startswith("lfd: error: "), stderr
    assert message in stderr
    if before is not None:
        assert path.read_bytes() == before  # the input is never touched


def test_without_a_display_it_fails_in_one_line(tmp_path: Path, profile_file: Path) -> None:
    path = write_image(tmp_path / "q_qs4x3.png", noise(64, 48, 4))
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    done = subprocess.run(
        [sys.executable, "-m", "lfd", "play", str(path), "--profile", str(profile_file)],
        cwd=REPO_ROOT,
        env=dict(env, PYTHONPATH=str(REPO_ROOT)),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "no graphical display" in done.stderr


@pytest.mark.slow
def test_without_profile_it_plays_for_the_detected_panel_on_its_monitor(tmp_path: Path) -> None:
    # As lfd show: an emulated Portrait stands in for the attached unit; its calibration is
    # read over the Gen1 HID protocol and the monitor of its native size is chosen.
    from conversion.interlace import interlace
    from lfd.profiles import load_template
    from tests.xvfb import VirtualMonitor

    left = VirtualMonitor("LEFT", 0, 0, 640, 480)
    portrait = VirtualMonitor("PORTRAIT", 640, 0, 1536, 2048)
    quilt = noise(840, 840, 90)
    path = write_image(tmp_path / "scene_qs8x6a0.75.png", quilt)
    capture = tmp_path / "shown.png"
    expected = interlace(
        quilt, render_parameters(load_template("lkg-portrait")), QuiltLayout(8, 6, 840, 840, 0.75)
    )
    arguments = [str(path), "--emulate", "gen1=lkg-portrait", "--frames", "1", "--cpu"]
    with start_xvfb(2176, 2048, monitors=(left, portrait)) as server:
        status, stderr = run_play([*arguments, "--capture", str(capture)], server)
    assert status == 0, stderr
    assert "on monitor 1 PORTRAIT 1536x2048+640+0" in stderr
    assert np.array_equal(read_image(capture), expected)


def test_fast_decode_shows_the_frame_decoded_without_the_deblocking_filter(
    panel_display: XvfbServer, tmp_path: Path, profile_file: Path
) -> None:
    import av

    from conversion.interlace.gpu import yuv_to_rgb_reference

    # Coarse quantisation: the deblocking filter has edges to smooth.
    frames = [noise(64, 48, seed, block=3) for seed in range(4)]
    clip = write_video(tmp_path / "clip_qs4x3a0.75.mp4", frames, options={"crf": "40"})

    def first_frame_panel(**codec_options: str) -> np.ndarray:
        with av.open(str(clip)) as container:
            stream = container.streams.video[0]
            stream.codec_context.options = codec_options
            frame = next(container.decode(stream))
            planes = [
                np.frombuffer(plane, np.uint8).reshape(-1, plane.line_size)
                for plane in frame.planes
            ]
        y, u, v = planes[0][:48, :64], planes[1][:24, :32], planes[2][:24, :32]
        tagged = next(read_frames(clip, output="planes"))  # the matrix the player uses
        rgb = yuv_to_rgb_reference(
            y, u, v, matrix=tagged.matrix, range="pc" if tagged.full_range else "tv"
        )
        return interlace_reference(rgb, PARAMS, LAYOUT)

    shown = {}
    for fast in (False, True):
        capture = tmp_path / f"shown_{fast}.png"
        arguments = [str(clip), "--profile", str(profile_file), "--frames", "1", "--cpu"]
        arguments += ["--capture", str(capture)] + (["--fast-decode"] if fast else [])
        status, stderr = run_play(arguments, panel_display)
        assert status == 0, stderr
        shown[fast] = read_image(capture)
    assert np.array_equal(shown[False], first_frame_panel())
    assert np.array_equal(shown[True], first_frame_panel(skip_loop_filter="all"))
    assert differing(shown[True], shown[False]) > 0.01  # the filter did change the picture
