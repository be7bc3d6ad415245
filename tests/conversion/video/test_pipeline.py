"""Video files in and out: real videos made with PyAV, chunks, resume, audio, VFR, rotation,
10-bit, truncated files and the refusals."""

from __future__ import annotations

from pathlib import Path

import av
import numpy as np
import pytest

from conversion.metrics import psnr
from conversion.video.pipeline import VideoProgress, convert_video, quilt_codec
from conversion.video_io import probe_video, read_frames
from lfd.errors import InputError

from .conftest import depth_to_grey


def _decode(path: Path) -> list:
    return list(read_frames(path))


@pytest.fixture
def clip(make_video, scene_frames, tmp_path: Path) -> tuple[Path, Path]:
    """The scene as a 20-frame H.264 video with AAC audio, and its depth video."""
    rgb, z = scene_frames
    tone = tmp_path / "tone.m4a"
    with av.open(str(tone), "w") as container:
        stream = container.add_stream("aac", rate=48000)
        stream.layout = "mono"
        t = np.arange(48000, dtype=np.float32) / 48000
        samples = (0.2 * np.sin(2 * np.pi * 440 * t)).astype(np.float32)[None, :]
        for start in range(0, 48000, 1024):
            frame = av.AudioFrame.from_ndarray(
                np.ascontiguousarray(samples[:, start : start + 1024]), format="fltp", layout="mono"
            )
            frame.sample_rate = 48000
            for packet in stream.encode(frame):
                container.mux(packet)
        for packet in stream.encode(None):
            container.mux(packet)
    video = make_video("scene.mp4", rgb, audio_from=tone)
    depth = make_video("scene_depth.mp4", [depth_to_grey(d) for d in z], pix_fmt="yuv444p")
    return video, depth


def test_quilt_panel_views_and_preview_with_audio(clip, tiny_profile: Path, tmp_path: Path) -> None:
    video, depth = clip
    seen: list[VideoProgress] = []
    result = convert_video(
        video,
        quilt_path=tmp_path / "out" / "scene.mp4",
        panel_path=tmp_path / "out" / "panel.mkv",
        views_dir=tmp_path / "out" / "views",
        preview_path=tmp_path / "out" / "sweep.gif",
        profile=str(tiny_profile),
        depth_path=depth,
        chunk_frames=6,
        progress=seen.append,
    )
    assert result.frames == 20 and result.broken is None
    quilt = probe_video(result.written["quilt"])
    assert result.written["quilt"].name == "scene_qs4x2a0.75.mp4"
    assert (quilt.width, quilt.height, quilt.codec, quilt.pix_fmt) == (192, 256, "h264", "yuv420p")
    assert quilt.frame_count == 20 and quilt.has_audio and quilt.audio_codec == "aac"
    panel = probe_video(result.written["panel"])
    assert (panel.width, panel.height, panel.pix_fmt) == (96, 128, "yuv444p") and panel.has_audio
    assert sorted(p.name for p in (tmp_path / "out" / "views").iterdir()) == [
        f"view_{k:02d}.mp4" for k in range(8)
    ]
    assert result.written["preview"].stat().st_size > 0
    # Progress for every frame, ending at 20 of 20; no chunk folder left behind.
    assert [p.done for p in seen] == list(range(1, 21)) and seen[-1].total == 20
    assert not any(p.name.endswith(".lfd-chunks") for p in (tmp_path / "out").iterdir())
    # Timestamps kept, and the quilt tiles are the views (view 0 bottom-left).
    frames = _decode(result.written["quilt"])
    assert [round(f.pts_s, 3) for f in frames] == [round(k / 25, 3) for k in range(20)]
    view0 = _decode(tmp_path / "out" / "views" / "view_00.mp4")[7].rgb
    assert psnr(frames[7].rgb[128:, :48], view0) > 30


def test_interrupted_run_leaves_no_output_and_resumes(
    clip, tiny_profile: Path, tmp_path: Path
) -> None:
    video, depth = clip
    out = tmp_path / "resume" / "q.mp4"
    options = {"profile": str(tiny_profile), "depth_path": depth, "chunk_frames": 4}

    def stop_at_ten(progress: VideoProgress) -> None:
        if progress.done == 10:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        convert_video(video, quilt_path=out, progress=stop_at_ten, **options)
    folder = out.parent
    assert not any(p.suffix == ".mp4" for p in folder.iterdir())  # no final file
    (chunks,) = [p for p in folder.iterdir() if p.name.endswith(".lfd-chunks")]
    assert len(list(chunks.glob("0000*_quilt.mp4"))) == 2  # frames 0-7 complete
    with pytest.raises(InputError, match="other settings"):
        convert_video(video, quilt_path=out, resume=True, **{**options, "depthiness": 0.5})
    with pytest.raises(InputError, match="other settings"):  # --depth-memory changes the depth
        convert_video(video, quilt_path=out, resume=True, **{**options, "smooth_memory": 0.5})
    resumed = convert_video(video, quilt_path=out, resume=True, **options)
    assert resumed.resumed_from == 8 and resumed.frames == 20
    straight = convert_video(video, quilt_path=tmp_path / "straight" / "q.mp4", **options)
    a, b = _decode(resumed.written["quilt"]), _decode(straight.written["quilt"])
    assert len(a) == len(b) == 20
    assert min(psnr(x.rgb, y.rgb) for x, y in zip(a, b, strict=True)) > 40


def test_variable_frame_rate_is_kept_unless_fps(make_video, scene_frames, tiny_profile, tmp_path):
    rgb, _ = scene_frames
    times = np.cumsum([0.0, *np.random.default_rng(0).uniform(0.02, 0.09, 11)]).tolist()
    video = make_video("vfr.mkv", rgb[:12], pts_s=times)
    assert probe_video(video).variable_frame_rate
    result = convert_video(video, quilt_path=tmp_path / "q.mkv", profile=str(tiny_profile))
    got = [f.pts_s for f in _decode(result.written["quilt"])]
    np.testing.assert_allclose(got, times, atol=1.5e-3)  # Matroska keeps milliseconds
    assert any("variable frame rate" in note for note in result.warnings)
    fixed = convert_video(video, quilt_path=tmp_path / "f.mp4", profile=str(tiny_profile), fps=10)
    steps = np.diff([f.pts_s for f in _decode(fixed.written["quilt"])])
    np.testing.assert_allclose(steps, 0.1, atol=1e-3)


def test_rotated_and_ten_bit_input(make_video, scene_frames, tiny_profile, tmp_path) -> None:
    rgb, _ = scene_frames
    upright = make_video("upright.mp4", rgb[:8])
    # Stored lying on its side with a display matrix that turns it upright.
    lying = [np.ascontiguousarray(np.rot90(frame, k=-1)) for frame in rgb[:8]]
    rotated = make_video("rotated.mp4", lying, rotation=90)
    assert probe_video(rotated).rotation == 90 and probe_video(rotated).width == 96
    ten_bit = make_video("ten.mkv", rgb[:8], pix_fmt="yuv420p10le")
    assert probe_video(ten_bit).bit_depth == 10
    outputs = {}
    for name, path in (("upright", upright), ("rotated", rotated), ("ten", ten_bit)):
        result = convert_video(path, quilt_path=tmp_path / f"{name}.mp4", profile=str(tiny_profile))
        outputs[name] = _decode(result.written["quilt"])
        assert len(outputs[name]) == 8

    def worst(a: list, b: list) -> float:
        return min(psnr(x.rgb, y.rgb) for x, y in zip(a, b, strict=True))

    # Same picture after two lossy encodes and a depth guess on slightly different pixels;
    # the wrong way up would be far off.
    upside_down = [
        type(f)(f.index, f.pts_s, f.duration_s, f.rgb[::-1, ::-1]) for f in outputs["upright"]
    ]
    assert worst(outputs["upright"], outputs["rotated"]) > 25
    assert worst(upside_down, outputs["rotated"]) < 18
    assert worst(outputs["upright"], outputs["ten"]) > 25


@pytest.mark.parametrize("damage", ["truncated", "corrupted"])
def test_a_damaged_file_converts_what_is_readable(
    damage: str, make_video, scene_frames, tiny_profile, tmp_path
) -> None:
    rgb, _ = scene_frames
    whole = make_video("whole.mkv", rgb)
    data = bytearray(whole.read_bytes())
    if damage == "truncated":
        data = data[: int(len(data) * 0.6)]
    else:  # random bytes over the middle third
        rng = np.random.default_rng(0)
        for at in rng.integers(len(data) // 3, 2 * len(data) // 3, 200):
            data[at] = int(rng.integers(0, 256))
    cut = tmp_path / "cut.mkv"
    cut.write_bytes(bytes(data))
    result = convert_video(cut, quilt_path=tmp_path / "q.mp4", profile=str(tiny_profile))
    assert result.broken is not None and "frame" in result.broken and "cut.mkv" in result.broken
    assert 0 < result.frames < 20
    assert len(_decode(result.written["quilt"])) == result.frames


def test_refusals_are_one_line_input_errors(clip, tiny_profile: Path, tmp_path: Path) -> None:
    video, depth = clip
    profile = str(tiny_profile)
    with pytest.raises(InputError, match="crosstalk"):
        convert_video(
            video, panel_path=tmp_path / "p.mp4", panel_pix_fmt="yuv420p", profile=profile
        )
    with pytest.raises(InputError, match="overwrite the input"):
        convert_video(video, panel_path=video, profile=profile)
    with pytest.raises(InputError, match="at least one output"):
        convert_video(video, profile=profile)
    with pytest.raises(InputError, match="either"):
        convert_video(video, quilt_path=tmp_path / "q.mp4", depth_path=depth, rgbd_input=True)
    short = tmp_path / "short.mp4"
    frames = [f.rgb for f in read_frames(depth)][:5]
    from conversion.video_io import VideoWriter

    with VideoWriter(short, width=96, height=128, fps=25) as writer:
        for frame in frames:
            writer.write(frame)
    with pytest.raises(InputError, match="depth video ends"):
        convert_video(video, quilt_path=tmp_path / "q.mp4", depth_path=short, profile=profile)
    assert not (tmp_path / "q_qs4x2a0.75.mp4").exists()
    with pytest.raises(InputError):
        convert_video(tmp_path / "missing.mp4", quilt_path=tmp_path / "q.mp4", profile=profile)


def test_rgbd_video_input(make_video, scene_frames, tiny_profile: Path, tmp_path: Path) -> None:
    rgb, z = scene_frames
    side_by_side = [
        np.concatenate([c, depth_to_grey(d)], axis=1) for c, d in zip(rgb[:6], z[:6], strict=True)
    ]
    video = make_video("rgbd.mp4", side_by_side, pix_fmt="yuv444p")
    result = convert_video(
        video, quilt_path=tmp_path / "q.mp4", profile=str(tiny_profile), rgbd_input=True
    )
    assert result.frames == 6
    folder = tmp_path / "quilts"
    into_folder = convert_video(
        video, quilt_path=folder, profile=str(tiny_profile), rgbd_input=True, end_s=0.1
    )
    assert into_folder.written["quilt"] == folder / "rgbd_qs4x2a0.75.mp4"


def test_quilt_codec_follows_the_vendor_rule() -> None:
    assert quilt_codec(3360, 3360) == "h264"
    assert quilt_codec(4096, 4096) == "h264"
    assert quilt_codec(5120, 5120) == "hevc" and quilt_codec(8192, 4096) == "hevc"


def test_the_shared_clip_with_heuristic_depth(shared_data: Path, tiny_profile: Path, tmp_path):
    clip = shared_data / "video" / "bigbuckbunny.mp4"
    result = convert_video(
        clip,
        quilt_path=tmp_path / "bunny.mp4",
        panel_path=tmp_path / "bunny_panel.mkv",
        profile=str(tiny_profile),
        start_s=1.0,
        end_s=1.6,
    )
    assert result.frames == 15 and result.broken is None
    quilt = probe_video(result.written["quilt"])
    assert quilt.frame_count == 15 and quilt.has_audio and quilt.audio_codec == "aac"
    assert quilt.duration_s == pytest.approx(0.6, abs=0.05)
    assert any("guess" in note for note in result.warnings)  # the heuristic says so
    frames = _decode(result.written["quilt"])
    assert frames[0].pts_s == pytest.approx(0.0) and frames[-1].rgb.std() > 10


def test_encoder_lookahead_is_capped_for_big_frames_only() -> None:
    from conversion.video.pipeline import LOOKAHEAD_BYTES, encoder_lookahead

    # A Portrait quilt (3360², 4:2:0: 17 MB a frame): medium's 40 frames -> 10.
    assert encoder_lookahead("h264", None, 3360, 3360, "yuv420p") == 10
    assert encoder_lookahead("h264", "medium", 3360, 3360, "yuv420p") == 10
    # A preset that looks ahead less than the cap keeps its own (None: the encoder's).
    assert encoder_lookahead("h264", "veryfast", 3360, 3360, "yuv420p") is None
    assert encoder_lookahead("h264", "ultrafast", 3360, 3360, "yuv420p") is None
    # 4:4:4 frames are twice the bytes; x265's medium looks 20 ahead.
    assert encoder_lookahead("h264", None, 1536, 2048, "yuv444p") == 19
    assert encoder_lookahead("hevc", None, 3360, 3360, "yuv420p") == 10
    assert encoder_lookahead("hevc", "slow", 1000, 1000, "yuv444p") is None
    # Small frames and intra-only codecs: the encoder decides.
    assert encoder_lookahead("h264", None, 420, 560, "yuv420p") is None
    assert encoder_lookahead("ffv1", None, 3360, 3360, "yuv444p") is None
    for size in (1000, 2000, 3000, 4000, 6000):
        frames = encoder_lookahead("h264", None, size, size, "yuv420p") or 40
        assert frames * size * size * 1.5 <= max(LOOKAHEAD_BYTES, size * size * 1.5)
