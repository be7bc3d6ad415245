"""Video input and output on real files made with PyAV inside the tests."""

from __future__ import annotations

import os
import threading
import time
import warnings
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
import pytest

import conversion.video_io as video_io
from conversion.video_io import (
    ThreadedVideoReader,
    VideoWriter,
    probe_video,
    read_frames,
    refuse_overwrite,
)
from lfd.errors import InputError, LfdTimeoutError, LfdWarning

WIDTH, HEIGHT = 64, 48


def _frame_colour(index: int) -> tuple[int, int, int]:
    """A flat colour that tells frames apart (and stays inside the tv range)."""
    return (40 + (index * 37) % 170, 200 - (index * 23) % 150, 60 + (index * 11) % 120)


def make_video(
    path: Path,
    *,
    codec: str = "libx264",
    pix_fmt: str = "yuv420p",
    pts: list[int] | None = None,
    time_base: Fraction = Fraction(1, 25),
    rotation: int = 0,
    audio_seconds: float = 0.0,
    gop: int | None = None,
    image: np.ndarray | None = None,
    frames: int = 10,
) -> Path:
    """Encode flat-colour frames (frame i gets _frame_colour(i)) with PyAV, at given pts ticks."""
    ticks = list(range(frames)) if pts is None else pts
    container = av.open(str(path), mode="w")
    options = {"x265-params": "log-level=error"} if codec == "libx265" else {}
    stream = container.add_stream(codec, rate=25, options=options)
    stream.width, stream.height, stream.pix_fmt = WIDTH, HEIGHT, pix_fmt
    stream.codec_context.time_base = time_base
    stream.time_base = time_base
    if gop is not None:
        stream.codec_context.gop_size = gop
    if rotation:
        stream.set_display_rotation(rotation)
    audio = None
    if audio_seconds:
        audio = container.add_stream("aac", rate=48000)
        audio.layout = "mono"
    for index, tick in enumerate(ticks):
        picture = image if image is not None else np.empty((HEIGHT, WIDTH, 3), np.uint8)
        if image is None:
            picture[:] = _frame_colour(index)
        frame = av.VideoFrame.from_ndarray(picture, format="rgb24")
        frame.pts, frame.time_base = tick, time_base
        for packet in stream.encode(frame.reformat(format=pix_fmt)):
            container.mux(packet)
    for packet in stream.encode(None):
        container.mux(packet)
    if audio is not None:
        samples = int(48000 * audio_seconds)
        t = np.arange(samples) / 48000
        wave = (0.3 * np.sin(2 * np.pi * 440 * t)).astype(np.float32)
        for start in range(0, samples, 1024):
            chunk = wave[start : start + 1024][None, :]
            frame = av.AudioFrame.from_ndarray(chunk, format="flt", layout="mono")
            frame.sample_rate, frame.pts = 48000, start
            for packet in audio.encode(frame):
                container.mux(packet)
        for packet in audio.encode(None):
            container.mux(packet)
    container.close()
    return path


# --------------------------------------------------------------------------- probe


@pytest.mark.parametrize(
    ("codec", "pix_fmt", "suffix"),
    [
        ("libx264", "yuv420p", ".mp4"),
        ("libx264", "yuv444p", ".mp4"),
        ("libx265", "yuv420p", ".mp4"),
        ("libx265", "yuv420p10le", ".mkv"),
        ("ffv1", "yuv420p10le", ".mkv"),
    ],
)
def test_probe_and_read_codecs(tmp_path: Path, codec: str, pix_fmt: str, suffix: str) -> None:
    if codec not in av.codecs_available:
        pytest.skip(f"this PyAV's FFmpeg has no {codec} encoder")
    path = make_video(tmp_path / f"clip{suffix}", codec=codec, pix_fmt=pix_fmt, frames=8)
    info = probe_video(path)
    assert (info.width, info.height) == (WIDTH, HEIGHT)
    assert info.pix_fmt == pix_fmt
    assert info.bit_depth == (10 if "10" in pix_fmt else 8)
    assert info.fps == 25 and info.rotation == 0 and not info.variable_frame_rate
    assert info.codec == {"libx264": "h264", "libx265": "hevc", "ffv1": "ffv1"}[codec]
    assert not info.has_audio and info.audio_codec is None
    frames = list(read_frames(path))
    assert [f.index for f in frames] == list(range(8))
    assert [f.pts_s for f in frames] == pytest.approx([i / 25 for i in range(8)], abs=1e-9)
    for frame in frames:
        assert frame.rgb is not None and frame.rgb.dtype == np.uint8
        assert frame.rgb.shape == (HEIGHT, WIDTH, 3)
        # A flat colour survives YUV and back within a few codes (8-bit out of 10-bit too).
        error = np.abs(frame.rgb.astype(int) - _frame_colour(frame.index)).max()
        assert error <= 4, (frame.index, error)


def test_planes_match_rgb_through_the_reported_matrix(tmp_path: Path) -> None:
    """Planes converted with the BT.601/709 formula they report give the RGB output."""
    rng = np.random.default_rng(3)
    image = rng.integers(0, 256, (HEIGHT, WIDTH, 3), dtype=np.uint8)
    image = np.repeat(np.repeat(image[::4, ::4], 4, axis=0), 4, axis=1)  # 4x4 blocks
    path = make_video(tmp_path / "c.mkv", codec="ffv1", pix_fmt="yuv444p", image=image, frames=2)
    (rgb_frame,) = list(read_frames(path, end_s=0.04))
    (plane_frame,) = list(read_frames(path, output="planes", end_s=0.04))
    assert plane_frame.pix_fmt == "yuv444p" and plane_frame.rgb is None
    y, u, v = (p.astype(np.float64) for p in plane_frame.planes)
    assert plane_frame.matrix == "bt601" and not plane_frame.full_range  # untagged, < 720 rows
    kr, kb = 0.299, 0.114  # ITU-R BT.601
    yy = (y - 16) / 219
    cb, cr = (u - 128) / 224, (v - 128) / 224
    r = yy + 2 * (1 - kr) * cr
    b = yy + 2 * (1 - kb) * cb
    g = (yy - kr * r - kb * b) / (1 - kr - kb)
    reference = np.clip(np.rint(np.stack([r, g, b], axis=-1) * 255), 0, 255)
    assert np.abs(reference - rgb_frame.rgb).max() <= 2


def test_planes_420_shapes_and_10bit_reduced(tmp_path: Path) -> None:
    path = make_video(tmp_path / "p.mkv", codec="ffv1", pix_fmt="yuv420p10le", frames=3)
    frames = list(read_frames(path, output="planes"))
    assert len(frames) == 3
    y, u, v = frames[0].planes
    assert frames[0].pix_fmt == "yuv420p"
    assert y.shape == (HEIGHT, WIDTH) and u.shape == v.shape == (HEIGHT // 2, WIDTH // 2)
    assert y.dtype == u.dtype == np.uint8
    assert y.flags.c_contiguous


# --------------------------------------------------------------------------- timestamps


def test_variable_frame_rate_pts_exact(tmp_path: Path) -> None:
    ticks = [0, 40, 80, 200, 240, 500, 517, 600]
    path = make_video(tmp_path / "vfr.mkv", pts=ticks, time_base=Fraction(1, 1000), frames=8)
    info = probe_video(path)
    assert info.variable_frame_rate
    frames = list(read_frames(path))
    assert [f.pts_s for f in frames] == pytest.approx([t / 1000 for t in ticks], abs=1e-9)
    gaps = np.diff(ticks) / 1000
    assert [f.duration_s for f in frames[:-1]] == pytest.approx(list(gaps), abs=1e-9)


def test_constant_rate_in_coarse_time_base_is_not_vfr(tmp_path: Path) -> None:
    # 30000/1001 fps in milliseconds alternates 33 and 34 ms: still constant rate.
    ticks = [round(i * 1001 / 30) for i in range(20)]
    path = make_video(tmp_path / "ntsc.mkv", pts=ticks, time_base=Fraction(1, 1000), frames=20)
    assert not probe_video(path).variable_frame_rate


def test_start_is_frame_accurate_across_keyframes(tmp_path: Path) -> None:
    path = make_video(tmp_path / "gop.mp4", gop=10, frames=40)
    frames = list(read_frames(path, start_s=0.52, end_s=1.0))
    assert frames[0].pts_s == pytest.approx(0.52) and frames[-1].pts_s == pytest.approx(0.96)
    assert len(frames) == 12 and frames[0].index == 0
    # The picture is frame 13's (0.52 s * 25), not the keyframe's before it.
    assert np.abs(frames[0].rgb.astype(int) - _frame_colour(13)).max() <= 4


def test_fps_resampling_shows_the_frame_on_screen_at_each_instant(tmp_path: Path) -> None:
    ticks = [0, 40, 80, 200, 240, 500, 517, 600]
    path = make_video(tmp_path / "vfr.mkv", pts=ticks, time_base=Fraction(1, 1000), frames=8)
    full = list(read_frames(path))
    end = full[-1].pts_s + full[-1].duration_s
    resampled = list(read_frames(path, fps=10))
    instants = [k / 10 for k in range(int(np.ceil(end * 10 - 1e-9)))]
    assert [f.pts_s for f in resampled] == pytest.approx(instants)
    for frame in resampled:
        # Plain reference: the last source frame whose pts is at or before the instant.
        shown = max(i for i, f in enumerate(full) if f.pts_s <= frame.pts_s + 1e-9)
        assert np.array_equal(frame.rgb, full[shown].rgb), frame.pts_s
        assert frame.duration_s == pytest.approx(0.1)
    resampled[0].rgb[:] = 0  # repeated pictures are separate arrays
    assert resampled[1].rgb.any()


# --------------------------------------------------------------------------- rotation, audio


def test_rotation_flag_is_applied_to_rgb_and_reported_for_planes(tmp_path: Path) -> None:
    image = np.zeros((HEIGHT, WIDTH, 3), np.uint8)
    image[:, : WIDTH // 2] = (220, 30, 30)  # left half red
    path = make_video(tmp_path / "rot.mp4", rotation=90, image=image, frames=3)
    info = probe_video(path)
    assert info.rotation == 90
    assert (info.width, info.height) == (HEIGHT, WIDTH)
    assert (info.coded_width, info.coded_height) == (WIDTH, HEIGHT)
    frame = next(read_frames(path))
    assert frame.rgb.shape == (WIDTH, HEIGHT, 3)
    # 90 degrees counter-clockwise: the left half of the coded picture becomes the bottom.
    assert frame.rgb[-4:, :, 0].min() > 180 and frame.rgb[:4, :, 0].max() < 60
    planes = next(read_frames(path, output="planes"))
    assert planes.rotation == 90 and planes.planes[0].shape == (HEIGHT, WIDTH)


def test_audio_is_probed_and_copied_with_its_codec(tmp_path: Path) -> None:
    source = make_video(tmp_path / "a.mp4", frames=25, audio_seconds=1.0)
    info = probe_video(source)
    assert info.has_audio and info.audio_codec == "aac"
    out = tmp_path / "out.mkv"
    with VideoWriter(out, width=WIDTH, height=HEIGHT, fps=25, audio_from=source) as writer:
        for frame in read_frames(source):
            writer.write(frame.rgb, pts_s=frame.pts_s)
    copied = probe_video(out)
    assert copied.has_audio and copied.audio_codec == "aac"
    with av.open(str(source)) as a, av.open(str(out)) as b:
        packets_in = [p for p in a.demux(a.streams.audio[0]) if p.size]
        packets_out = [p for p in b.demux(b.streams.audio[0]) if p.size]
    # Remuxed, not re-encoded: the same packet bytes, up to the end of the video (1 s).
    assert [bytes(p) for p in packets_out] == [bytes(p) for p in packets_in[: len(packets_out)]]
    duration = sum(p.duration for p in packets_out) * float(packets_out[0].time_base)
    assert duration == pytest.approx(1.0, abs=0.05)


def test_audio_reencoded_to_aac_where_the_container_lacks_the_codec(tmp_path: Path) -> None:
    source = tmp_path / "pcm.mkv"
    container = av.open(str(source), mode="w")
    video = container.add_stream("ffv1", rate=25)
    video.width, video.height, video.pix_fmt = WIDTH, HEIGHT, "yuv420p"
    audio = container.add_stream("pcm_s16be", rate=8000)  # mp4 cannot hold big-endian PCM
    for i in range(10):
        frame = av.VideoFrame.from_ndarray(np.zeros((HEIGHT, WIDTH, 3), np.uint8), "rgb24")
        frame.pts = i
        for packet in video.encode(frame.reformat(format="yuv420p")):
            container.mux(packet)
    for packet in video.encode(None):
        container.mux(packet)
    samples = (1000 * np.sin(np.arange(3200) / 5)).astype(np.int16)[None, :]
    frame = av.AudioFrame.from_ndarray(samples, format="s16", layout="mono")
    frame.sample_rate, frame.pts = 8000, 0
    for packet in [*audio.encode(frame), *audio.encode(None)]:
        container.mux(packet)
    container.close()
    out = tmp_path / "out.mp4"
    with (
        pytest.warns(LfdWarning, match="re-encoded to AAC"),
        VideoWriter(out, width=WIDTH, height=HEIGHT, fps=25, audio_from=source) as writer,
    ):
        for frame in read_frames(source):
            writer.write(frame.rgb, pts_s=frame.pts_s)
    assert probe_video(out).audio_codec == "aac"


# --------------------------------------------------------------------------- broken inputs


@pytest.mark.parametrize(
    ("name", "content", "problem"),
    [
        ("empty.mp4", b"", "empty"),
        ("random.mp4", bytes(np.random.default_rng(1).integers(0, 256, 4096, np.uint8)), "not"),
        ("notes.mp4", b"this is a text file, renamed\n" * 20, "not a readable video"),
    ],
)
def test_not_a_video_is_one_line_input_error(
    tmp_path: Path, name: str, content: bytes, problem: str
) -> None:
    path = tmp_path / name
    path.write_bytes(content)
    for attempt in (lambda: probe_video(path), lambda: list(read_frames(path))):
        with pytest.raises(InputError, match=problem) as caught:
            attempt()
        assert str(path) in str(caught.value) and "\n" not in str(caught.value)
    with pytest.raises(InputError):
        ThreadedVideoReader(path)


def test_missing_file_and_folder_and_audio_only(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        probe_video(tmp_path / "nope.mp4")
    with pytest.raises(InputError, match="folder"):
        probe_video(tmp_path)
    sound = tmp_path / "sound.mka"
    container = av.open(str(sound), mode="w")
    audio = container.add_stream("aac", rate=8000)
    frame = av.AudioFrame.from_ndarray(np.zeros((1, 2048), np.float32), format="flt", layout="mono")
    frame.sample_rate, frame.pts = 8000, 0
    for packet in [*audio.encode(frame), *audio.encode(None)]:
        container.mux(packet)
    container.close()
    with pytest.raises(InputError, match="no video stream"):
        probe_video(sound)


def test_video_with_zero_frames(tmp_path: Path) -> None:
    path = tmp_path / "zero.mkv"
    container = av.open(str(path), mode="w")
    stream = container.add_stream("ffv1", rate=25)
    stream.width, stream.height, stream.pix_fmt = WIDTH, HEIGHT, "yuv420p"
    container.start_encoding()
    container.close()
    for attempt in (lambda: probe_video(path), lambda: list(read_frames(path))):
        with pytest.raises(InputError, match=r"no decodable video frame|before any video frame"):
            attempt()


def test_truncated_file_reads_what_is_there_then_says_where_it_broke(tmp_path: Path) -> None:
    path = make_video(tmp_path / "full.mkv", frames=50)
    cut = tmp_path / "cut.mkv"
    data = path.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    frames = []
    with pytest.raises(InputError, match=r"after frame \d+ at [\d.]+ s|last good frame") as caught:
        for frame in read_frames(cut):
            frames.append(frame)
    assert 0 < len(frames) < 50
    assert str(cut) in str(caught.value)
    assert f"{frames[-1].pts_s:.3f} s" in str(caught.value)
    # The readable frames are the real ones, in order.
    assert [f.pts_s for f in frames] == pytest.approx([i / 25 for i in range(len(frames))])
    with ThreadedVideoReader(cut, output="rgb", drop="none") as reader:
        received = list(reader)
        assert len(received) == len(frames)
        assert reader.error is not None and str(cut) in reader.error
        assert f"{frames[-1].pts_s:.3f} s" in reader.error


def test_corrupt_bytes_mid_file_stop_with_the_last_good_frame(tmp_path: Path) -> None:
    path = make_video(tmp_path / "good.mkv", codec="ffv1", frames=50)
    data = bytearray(path.read_bytes())
    middle = len(data) // 2
    data[middle : middle + 200] = np.random.default_rng(0).integers(0, 256, 200, np.uint8).tobytes()
    broken = tmp_path / "broken.mkv"
    broken.write_bytes(bytes(data))
    frames = []
    with pytest.raises(InputError, match=r"broken after frame|could not be decoded") as caught:
        for frame in read_frames(broken):
            frames.append(frame)
    assert 0 < len(frames) < 50 and "\n" not in str(caught.value)
    for frame in frames:
        # What was returned is the real picture of its timestamp, not garbage (the
        # demuxer may skip damaged packets, so the picture is found by pts, not index).
        number = round(frame.pts_s * 25)
        assert np.abs(frame.rgb.astype(int) - _frame_colour(number)).max() <= 4
    started = time.monotonic()
    with ThreadedVideoReader(broken, drop="none", hwaccel="none") as reader:
        assert len(list(reader)) == len(frames) and reader.error is not None
    assert time.monotonic() - started < 5


def test_truncated_mp4_without_its_index_says_so(tmp_path: Path) -> None:
    path = make_video(tmp_path / "full.mp4", frames=30)
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(InputError, match="cut short before its index"):
        probe_video(cut)


def test_intact_file_ends_without_error(tmp_path: Path) -> None:
    path = make_video(tmp_path / "ok.mkv", frames=12)
    with ThreadedVideoReader(path, drop="none", hwaccel="none") as reader:
        frames = list(reader)
        assert len(frames) == 12 and reader.error is None and reader.ended
        assert reader.decoder == "software"


def test_frames_over_the_size_limit_are_refused_before_decoding(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = make_video(tmp_path / "big.mp4", frames=2)
    monkeypatch.setattr(video_io, "MAX_INPUT_PIXELS", WIDTH * HEIGHT - 1)
    with pytest.raises(InputError, match="input limit"):
        probe_video(path)
    with pytest.raises(InputError, match="limit"):
        VideoWriter(tmp_path / "o.mp4", width=WIDTH, height=HEIGHT, fps=25)


# --------------------------------------------------------------------------- threaded reader


def test_slow_consumer_drops_oldest_and_keeps_order(tmp_path: Path) -> None:
    path = make_video(tmp_path / "long.mkv", codec="ffv1", frames=60)
    with ThreadedVideoReader(path, queue_frames=2, drop="oldest", hwaccel="none") as reader:
        received = []
        while (frame := reader.get(timeout=5)) is not None:
            received.append(frame)
            time.sleep(0.02)  # slower than the decoder
        assert reader.frames_dropped > 0
        assert reader.frames_decoded == 60
        assert len(received) + reader.frames_dropped == 60
    indices = [f.index for f in received]
    assert indices == sorted(indices) and len(set(indices)) == len(indices)
    assert indices[-1] == 59  # the newest frame is always kept
    assert received[-1].pts_s == pytest.approx(59 / 25)


def test_drop_none_delivers_every_frame(tmp_path: Path) -> None:
    path = make_video(tmp_path / "all.mkv", codec="ffv1", frames=30)
    with ThreadedVideoReader(path, queue_frames=2, drop="none", hwaccel="none") as reader:
        received = []
        for frame in reader:
            received.append(frame.index)
            time.sleep(0.005)
        assert reader.frames_dropped == 0
    assert received == list(range(30))


def test_loop_keeps_timestamps_increasing(tmp_path: Path) -> None:
    path = make_video(tmp_path / "loop.mkv", codec="ffv1", frames=5)
    with ThreadedVideoReader(path, drop="none", loop=True, hwaccel="none") as reader:
        frames = [reader.get(timeout=5) for _ in range(12)]
    assert [f.index for f in frames] == list(range(12))
    assert [f.pts_s for f in frames] == pytest.approx([i / 25 for i in range(12)])


def test_close_while_decoding_is_prompt_and_idempotent(tmp_path: Path) -> None:
    path = make_video(tmp_path / "c.mkv", codec="ffv1", frames=200)
    reader = ThreadedVideoReader(path, queue_frames=1, drop="none", hwaccel="none")
    assert reader.get(timeout=5) is not None  # the decoder is running and blocked on us
    started = time.monotonic()
    reader.close()
    assert time.monotonic() - started < 1.0
    assert not reader._thread.is_alive()
    reader.close()
    assert reader.get(timeout=0.1) is None


def test_get_timeout_is_distinct_from_the_end(tmp_path: Path) -> None:
    path = make_video(tmp_path / "t.mkv", codec="ffv1", frames=3)
    with ThreadedVideoReader(path, drop="none", hwaccel="none") as reader:
        gate = threading.Event()
        original = reader._put

        def slow_put(frame):  # hold the decoder back so get() has to wait
            gate.wait(5)
            return original(frame)

        reader._put = slow_put  # type: ignore[method-assign]
        with pytest.raises(LfdTimeoutError):
            reader.get(timeout=0.05)
        gate.set()


def test_hwaccel_auto_falls_back_to_software_with_a_reason(tmp_path: Path) -> None:
    path = make_video(tmp_path / "h.mp4", frames=3)
    with ThreadedVideoReader(path, hwaccel="auto") as reader:
        frames = list(reader)
        assert len(frames) == 3
        if reader.decoder == "software":
            assert reader.decoder_note.startswith("software")
        else:
            assert reader.decoder.startswith("hardware (")
    with ThreadedVideoReader(path, hwaccel="no-such-device") as reader:
        assert reader.decoder == "software" and "no-such-device" in reader.decoder_note


def test_a_failed_hardware_decoder_is_probed_once_per_codec(tmp_path: Path, monkeypatch) -> None:
    import av.codec.hwaccel

    monkeypatch.setattr(av.codec.hwaccel, "hwdevices_available", lambda: ["drm", "cuda"])
    monkeypatch.setattr(av.codec.hwaccel, "HWAccel", lambda device_type, **_: device_type)
    monkeypatch.setattr(video_io, "_HWACCEL_FAILURES", {})
    real_open = video_io._open_input
    probes: list[str] = []

    def counting_open(path, **options):
        if "hwaccel" in options:
            probes.append(options["hwaccel"])
            raise av.error.FFmpegError(22, "no such device")  # as FFmpeg says without one
        return real_open(path, **options)

    monkeypatch.setattr(video_io, "_open_input", counting_open)
    first, second = (make_video(tmp_path / f"{n}.mp4", frames=3) for n in "ab")
    for path in (first, second):
        with ThreadedVideoReader(path, hwaccel="auto") as reader:
            assert len(list(reader)) == 3 and reader.decoder == "software"
            assert "cuda:" in reader.decoder_note and "drm:" in reader.decoder_note
    assert sorted(probes) == ["cuda", "drm"]  # the second file asked neither device again


# --------------------------------------------------------------------------- writer


def test_writer_round_trip_lossless_rgb_and_vfr_pts(tmp_path: Path) -> None:
    rng = np.random.default_rng(7)
    images = rng.integers(0, 256, (5, HEIGHT, WIDTH, 3), dtype=np.uint8)
    times = [0.0, 0.04, 0.1, 0.3, 0.31]
    out = tmp_path / "lossless.mkv"
    with VideoWriter(
        out,
        width=WIDTH,
        height=HEIGHT,
        time_base=Fraction(1, 1000),
        codec="ffv1",
        pix_fmt="rgb24",
    ) as writer:
        for image, t in zip(images, times, strict=True):
            writer.write(image, pts_s=t)
    frames = list(read_frames(out))
    assert [f.pts_s for f in frames] == pytest.approx(times, abs=1e-9)
    for frame, image in zip(frames, images, strict=True):
        assert np.array_equal(frame.rgb, image)


@pytest.mark.parametrize(
    ("codec", "pix_fmt", "suffix"),
    [
        ("h264", "yuv444p", ".mp4"),
        ("h264", "yuv420p", ".mp4"),
        ("hevc", "yuv420p", ".mp4"),
        ("ffv1", "yuv444p", ".mkv"),
        ("h264", "rgb24", ".mkv"),
    ],
)
def test_writer_codecs_keep_colour(tmp_path: Path, codec: str, pix_fmt: str, suffix: str) -> None:
    out = tmp_path / f"w{suffix}"
    with VideoWriter(
        out, width=WIDTH, height=HEIGHT, fps=25, codec=codec, pix_fmt=pix_fmt, crf=18
    ) as writer:
        for i in range(6):
            writer.write(np.full((HEIGHT, WIDTH, 3), _frame_colour(i), np.uint8))
    info = probe_video(out)
    expected = {"yuv444p": "yuv444p", "yuv420p": "yuv420p", "rgb24": "gbrp"}[pix_fmt]
    assert (
        info.pix_fmt == expected
        and info.codec == {"h264": "h264", "hevc": "hevc", "ffv1": "ffv1"}[codec]
    )
    frames = list(read_frames(out))
    assert len(frames) == 6
    for frame in frames:
        assert np.abs(frame.rgb.astype(int) - _frame_colour(frame.index)).max() <= 3
        assert frame.pts_s == pytest.approx(frame.index / 25)


def test_writer_refuses_bad_combinations_in_one_line(tmp_path: Path) -> None:
    cases = [
        ({"codec": "mpeg9"}, "unknown video codec"),
        ({"codec": "h264", "pix_fmt": "yuv411p"}, "cannot store pix_fmt"),
        ({"codec": "ffv1", "pix_fmt": "nv12"}, "cannot store pix_fmt"),
    ]
    for options, problem in cases:
        with pytest.raises(InputError, match=problem) as caught:
            VideoWriter(tmp_path / "x.mp4", width=WIDTH, height=HEIGHT, fps=25, **options)
        assert "\n" not in str(caught.value)
    with pytest.raises(InputError, match="cannot hold"):
        VideoWriter(tmp_path / "x.webm", width=WIDTH, height=HEIGHT, fps=25, codec="h264")
    with pytest.raises(InputError, match="even"):
        VideoWriter(tmp_path / "x.mp4", width=WIDTH + 1, height=HEIGHT, fps=25)
    assert list(tmp_path.iterdir()) == []  # nothing left behind


def test_writer_refuses_to_overwrite_its_input(tmp_path: Path) -> None:
    source = make_video(tmp_path / "in.mp4", frames=3, audio_seconds=0.2)
    before = source.read_bytes()
    with pytest.raises(InputError, match="overwrite the input"):
        VideoWriter(
            tmp_path / "." / "in.mp4", width=WIDTH, height=HEIGHT, fps=25, audio_from=source
        )
    link = tmp_path / "link.mp4"
    os.link(source, link)
    with pytest.raises(InputError, match="overwrite the input"):
        refuse_overwrite(link, source)
    assert source.read_bytes() == before


@pytest.mark.parametrize("interrupt", [RuntimeError, KeyboardInterrupt])
def test_writer_is_atomic(tmp_path: Path, interrupt: type[BaseException]) -> None:
    final = tmp_path / "quilt.mp4"
    final.write_bytes(b"previous version")
    with (
        pytest.raises(interrupt),
        VideoWriter(final, width=WIDTH, height=HEIGHT, fps=25) as writer,
    ):
        for _ in range(50):  # past x264's look-ahead, so packets reach the file
            writer.write(np.zeros((HEIGHT, WIDTH, 3), np.uint8))
        temporary = writer.temporary
        assert temporary.parent == tmp_path and temporary.suffix == ".mp4"
        assert temporary.name.startswith(".quilt.tmp-") and temporary.exists()
        raise interrupt()
    assert final.read_bytes() == b"previous version"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["quilt.mp4"]
    with VideoWriter(final, width=WIDTH, height=HEIGHT, fps=25) as writer:
        writer.write(np.zeros((HEIGHT, WIDTH, 3), np.uint8))
        assert final.read_bytes() == b"previous version"  # untouched until close
    assert probe_video(final).frame_count == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["quilt.mp4"]


def test_writer_rejects_non_increasing_pts_and_wrong_shapes(tmp_path: Path) -> None:
    with VideoWriter(tmp_path / "o.mkv", width=WIDTH, height=HEIGHT, fps=25) as writer:
        writer.write(np.zeros((HEIGHT, WIDTH, 3), np.uint8), pts_s=0.0)
        with pytest.raises(ValueError, match="not after"):
            writer.write(np.zeros((HEIGHT, WIDTH, 3), np.uint8), pts_s=0.0)
        with pytest.raises(ValueError, match="uint8"):
            writer.write(np.zeros((HEIGHT, WIDTH, 3), np.float32))
        writer.write(np.zeros((HEIGHT, WIDTH, 3), np.uint8))
    assert [f.pts_s for f in read_frames(tmp_path / "o.mkv")] == pytest.approx([0.0, 0.04])


def test_writer_records_rotation(tmp_path: Path) -> None:
    out = tmp_path / "r.mp4"
    with VideoWriter(out, width=WIDTH, height=HEIGHT, fps=25, rotation=270) as writer:
        writer.write(np.zeros((HEIGHT, WIDTH, 3), np.uint8))
    assert probe_video(out).rotation == 270


# --------------------------------------------------------------------------- shared clip


def test_shared_clip_probe_and_read(shared_data: Path) -> None:
    clip = shared_data / "video" / "bigbuckbunny.mp4"
    info = probe_video(clip)
    assert (info.width, info.height, info.frame_count) == (1280, 720, 132)
    assert info.fps == 25 and info.codec == "h264" and info.pix_fmt == "yuv420p"
    assert info.matrix == "bt709" and not info.full_range and not info.variable_frame_rate
    assert info.duration_s == pytest.approx(5.28)
    assert info.has_audio
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        frames = list(read_frames(clip, output="planes"))
    assert len(frames) == 132
    assert [f.pts_s for f in frames] == pytest.approx([i / 25 for i in range(132)], abs=1e-9)
    first = next(read_frames(clip, start_s=5.0))
    assert first.pts_s == pytest.approx(5.0) and first.rgb.shape == (720, 1280, 3)
