"""``--views-dir``: per-view videos with a peak memory that does not grow with the length."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conversion.video.synthetic import synthetic_video

from .conftest import REPO

#: One conversion in a fresh interpreter; prints its peak resident set (VmHWM), kB. A fresh
#: one per length: in one process, the allocator's pools left by an earlier conversion
#: add to the next one's peak (three conversions in a row: 519 then 715 MB), which a
#: two-length comparison would read as growth.
_CHILD = """
import sys
from conversion.video.pipeline import convert_video
video, profile, out, frames = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
convert_video(video, views_dir=out, profile=profile, end_s=frames / 25, lookahead=2)
with open("/proc/self/status") as status:
    print(next(line.split()[1] for line in status if line.startswith("VmHWM")))
"""


def _peak_mb(video: Path, profile: Path, out: Path, frames: int) -> float:
    done = subprocess.run(
        [sys.executable, "-c", _CHILD, str(video), str(profile), str(out), str(frames)],
        capture_output=True, text=True, cwd=REPO, timeout=600, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    return int(done.stdout.split()[-1]) / 1024


@pytest.fixture(scope="module")
def mid_profile(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The Portrait's lens with 48 views of 160×216 (frames big enough for x264's buffers)."""
    data = json.loads((REPO / "profiles/looking-glass/lkg-portrait.json").read_text())
    data["panel"].update(width=320, height=432)
    data["viewing"]["quilt"].update(columns=8, rows=6, width=1280, height=1296, aspect=0.75)
    path = tmp_path_factory.mktemp("profile") / "mid.json"
    path.write_text(json.dumps(data))
    return path


def test_views_dir_peak_memory_does_not_grow_with_length(
    make_video, mid_profile: Path, tmp_path: Path
) -> None:
    from conversion.video_io import probe_video

    rgb, _ = synthetic_video(160, 216, 14)
    # 56 frames: the synthetic motion back and forth, so every frame has new content.
    video = make_video("clip.mp4", [rgb[k % 14 if (k // 14) % 2 == 0 else 13 - k % 14]
                                    for k in range(56)])  # fmt: skip
    _peak_mb(video, mid_profile, tmp_path / "warm", 2)  # numba's cache filled, if it was not
    short = _peak_mb(video, mid_profile, tmp_path / "run1", 24)
    long = _peak_mb(video, mid_profile, tmp_path / "run2", 56)
    # 48 x264 encoders of this size fill their buffers within ~18 frames when capped
    # (10 frames of look-ahead, 1 thread: 357 MB at 24 frames, 360 at 56, measured apart);
    # with their own look-ahead (40) and threads they grew to 54 frames (422 -> 855 MB,
    # +100 %). What is left is the second 50-frame chunk's allocator pools, a step that
    # shrinks with every chunk (55, 21, 9 MB measured): 524 -> 559 MB (+7 %) in one CI run.
    assert long - short < 0.15 * short, f"peak {short:.0f} MB at 24 frames, {long:.0f} MB at 56"
    for k in (1, 2):
        views = sorted((tmp_path / f"run{k}").glob("view_*.mp4"))
        assert probe_video(views[0]).frame_count == (24, 56)[k - 1]
        assert [v.name for v in views] == [f"view_{j:02d}.mp4" for j in range(48)]


def test_views_dir_videos_are_the_quilts_tiles(make_video, tiny_profile: Path, tmp_path) -> None:
    from conversion.quilt import QuiltLayout, quilt_to_views
    from conversion.video.pipeline import convert_video
    from conversion.video_io import probe_video, read_frames

    rgb, _ = synthetic_video(96, 128, 9)
    video = make_video("clip.mp4", list(rgb))
    result = convert_video(
        video,
        quilt_path=tmp_path / "out" / "q.mp4",
        views_dir=tmp_path / "out" / "views",
        profile=str(tiny_profile),
        crf=12,
    )
    quilt = [f.rgb for f in read_frames(result.written["quilt"])]
    assert len(quilt) == 9
    layout = QuiltLayout(columns=4, rows=2, width=192, height=256)
    tiles = np.stack([quilt_to_views(frame, layout) for frame in quilt])
    for k in range(8):
        path = tmp_path / "out" / "views" / f"view_{k:02d}.mp4"
        info = probe_video(path)
        assert (info.width, info.height) == (48, 128)
        frames = np.stack([f.rgb for f in read_frames(path)])
        assert frames.shape == (9, 128, 48, 3)
        # Both are 4:2:0 encodes of the same views: equal within coding noise, and each
        # view is closer to its own tile than to the neighbour two views away.
        own = np.abs(frames.astype(np.int16) - tiles[:, k]).mean()
        other = np.abs(frames.astype(np.int16) - tiles[:, (k + 2) % 8]).mean()
        assert own < 3.0, f"view {k}: mean difference {own:.2f} from its tile"
        assert own < other


def test_per_view_encoders_share_the_look_ahead_budget() -> None:
    from conversion.video.pipeline import LOOKAHEAD_BYTES, VIEW_LOOKAHEAD, encoder_lookahead

    # One 420×560 output keeps medium's 40 frames; 48 of them side by side are capped.
    assert encoder_lookahead("h264", None, 420, 560, "yuv420p") is None
    assert encoder_lookahead("h264", None, 420, 560, "yuv420p", encoders=48) == VIEW_LOOKAHEAD
    # Big views: the shared budget caps below VIEW_LOOKAHEAD.
    frames = encoder_lookahead("h264", None, 840, 1120, "yuv420p", encoders=48)
    assert frames == int(LOOKAHEAD_BYTES // (840 * 1120 * 1.5 * 48)) == 2
    assert encoder_lookahead("h264", None, 2000, 2000, "yuv420p", encoders=48) == 1
    # A preset that looks ahead less keeps its own.
    assert encoder_lookahead("h264", "superfast", 420, 560, "yuv420p", encoders=48) is None
