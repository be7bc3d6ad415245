"""Classifying inputs: quilt (name, sidecar, --quilt), RGB-D, panel; folders; bad files."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest

from conversion.imageio import write_image
from lfd.errors import InputError
from lfd.playback.sources import media_items, open_media, parse_quilt_option
from tests.lfd.playback.media import PANEL_SIZE, noise, rgbd_frame, write_sound_only, write_video


def test_parse_quilt_option() -> None:
    assert parse_quilt_option("8x6a0.75") == (8, 6, 0.75)
    assert parse_quilt_option("5X9") == (5, 9, None)
    for bad in ("8x", "0x6", "8x6a", "eight", "8x6a-1"):
        with pytest.raises(InputError, match="COLUMNSxROWS"):
            parse_quilt_option(bad)


def test_a_folder_plays_in_natural_name_order(tmp_path: Path) -> None:
    for name in ("10.png", "2.png", "1.png", ".hidden.png", "2.png.json", "notes.txt"):
        (tmp_path / name).write_bytes(b"")
    write_video(tmp_path / "3.mp4", [noise(16, 16, 0)])
    assert [p.name for p in media_items(tmp_path)] == ["1.png", "2.png", "3.mp4", "10.png"]
    assert media_items(tmp_path / "2.png") == [tmp_path / "2.png"]
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(InputError, match="no image or video"):
        media_items(empty)
    with pytest.raises(InputError, match="no such file"):
        media_items(tmp_path / "missing.png")


def test_quilt_by_name_option_and_sidecars(tmp_path: Path) -> None:
    picture = noise(64, 48, 1)
    named = write_image(tmp_path / "scene_qs4x3a0.75.png", picture)
    source = open_media(named, panel_size=PANEL_SIZE)
    assert (source.kind, source.is_video, source.duration_s) == ("quilt", False, None)
    assert (source.layout.columns, source.layout.rows, source.layout.aspect) == (4, 3, 0.75)

    plain = write_image(tmp_path / "plain.png", noise(40, 30, 2))
    forced = open_media(plain, quilt="2x3", panel_size=PANEL_SIZE)
    assert (forced.kind, forced.layout.columns, forced.layout.rows) == ("quilt", 2, 3)
    assert forced.layout.aspect is None

    # The Looking Glass playlist-item fields, and the EXIF-comment names.
    for fields, expected in (
        ({"cols": 5, "rows": 2, "aspect": 1.5, "view_count": 10}, (5, 2, 1.5)),
        ({"LKGColumns": 2, "LKGRows": 6, "LKGAspect": 0.75}, (2, 6, 0.75)),
    ):
        (tmp_path / "plain.png.json").write_text(json.dumps(fields))
        layout = open_media(plain, panel_size=PANEL_SIZE).layout
        assert (layout.columns, layout.rows, layout.aspect) == expected

    (tmp_path / "plain.png.json").write_text(json.dumps({"isRGBD": 1, "depth_loc": 3}))
    rgbd = open_media(plain, panel_size=PANEL_SIZE)
    assert (rgbd.kind, rgbd.rgbd_side, rgbd.rgbd_near) == ("rgbd", "left", "white")


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("{not json", "sidecar is not readable JSON"),
        ("[1, 2]", "one JSON object"),
        ('{"cols": 4}', "needs whole-number 'cols' and 'rows'"),
        ('{"cols": "4", "rows": 3}', "field 'cols' must be a number"),
        ('{"cols": 4.5, "rows": 3}', "whole-number"),
        ('{"isRGBD": true, "depth_loc": 0}', "depth_loc 0 is not supported"),
        ('{"isRGBD": true, "depth_inversion": 7}', "depth_inversion must be 0 or 1"),
    ],
)
def test_bad_sidecars_are_one_line_errors(tmp_path: Path, content: str, message: str) -> None:
    plain = write_image(tmp_path / "plain.png", noise(40, 30, 2))
    (tmp_path / "plain.png.json").write_text(content)
    with pytest.raises(InputError, match=message) as caught:
        open_media(plain, panel_size=PANEL_SIZE)
    assert "plain.png.json" in str(caught.value) and "\n" not in str(caught.value)


def test_panel_and_rgbd_by_content(tmp_path: Path) -> None:
    panel = write_image(tmp_path / "panel.png", noise(*PANEL_SIZE, 3))
    assert open_media(panel, panel_size=PANEL_SIZE).kind == "panel"
    right = write_image(tmp_path / "right.png", rgbd_frame(32, 24, 4))
    source = open_media(right, panel_size=PANEL_SIZE)
    assert (source.kind, source.rgbd_side) == ("rgbd", "right")
    swapped = np.concatenate(np.split(rgbd_frame(32, 24, 5), 2, axis=1)[::-1], axis=1)
    left = write_image(tmp_path / "left.png", swapped)
    assert open_media(left, panel_size=PANEL_SIZE).rgbd_side == "left"
    # --rgbd-side overrides what the content says.
    assert open_media(left, rgbd_side="right", panel_size=PANEL_SIZE).rgbd_side == "right"

    other = write_image(tmp_path / "other.png", noise(50, 40, 6))
    with pytest.raises(InputError) as caught:
        open_media(other, panel_size=PANEL_SIZE)
    assert str(caught.value).startswith(f"{other}: is 50x40, not the panel's 64x48")


def test_bad_files(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        open_media(tmp_path / "missing_qs4x3.png", panel_size=PANEL_SIZE)
    corrupt = tmp_path / "corrupt_qs4x3.png"
    corrupt.write_bytes(np.random.default_rng(0).integers(0, 256, 4000, np.uint8).tobytes())
    with pytest.raises(InputError, match="not a readable image"):
        open_media(corrupt, panel_size=PANEL_SIZE)
    good = write_image(tmp_path / "good.png", noise(64, 48, 7))
    truncated = tmp_path / "truncated_qs4x3.png"
    truncated.write_bytes(good.read_bytes()[:200])
    with pytest.raises(InputError):
        open_media(truncated, panel_size=PANEL_SIZE)
    with pytest.raises(InputError, match="cannot hold 100x100 quilt tiles"):
        open_media(good, quilt="100x100", panel_size=PANEL_SIZE)
    with pytest.raises(InputError, match="either --quilt or --rgbd-side"):
        open_media(good, quilt="4x3", rgbd_side="left", panel_size=PANEL_SIZE)
    with pytest.raises(InputError, match="is a folder"):
        open_media(tmp_path, panel_size=PANEL_SIZE)


def test_videos_are_probed(tmp_path: Path) -> None:
    frames = [noise(64, 48, seed, block=4) for seed in range(5)]
    clip = write_video(tmp_path / "clip_qs4x3a0.75.mp4", frames, audio=True)
    source = open_media(clip, panel_size=PANEL_SIZE)
    assert (source.kind, source.is_video, source.has_audio) == ("quilt", True, True)
    assert source.frame_rate == 25 and source.duration_s == pytest.approx(0.2, abs=0.05)
    decoded = [frame for frame in source.frames() if frame is not None]
    assert [round(frame.pts_s, 3) for frame in decoded] == [0.0, 0.04, 0.08, 0.12, 0.16]
    assert source.error is None and source.decoder == "software"

    empty = tmp_path / "empty.mp4"
    empty.write_bytes(b"")
    with pytest.raises(InputError, match="empty"):
        open_media(empty, panel_size=PANEL_SIZE)
    garbage = tmp_path / "garbage.mp4"
    garbage.write_bytes(np.random.default_rng(1).integers(0, 256, 5000, np.uint8).tobytes())
    with pytest.raises(InputError, match=r"garbage\.mp4"):
        open_media(garbage, panel_size=PANEL_SIZE)
    # A container whose only stream is sound: a video without frames.
    sound_only = write_sound_only(tmp_path / "sound.mp4")
    with pytest.raises(InputError, match="no video stream"):
        open_media(sound_only, panel_size=PANEL_SIZE)


def test_take_ready_returns_a_queued_frame_without_waiting(tmp_path: Path) -> None:
    frames = [noise(64, 48, seed, block=4) for seed in range(6)]
    clip = write_video(tmp_path / "clip_qs4x3a0.75.mp4", frames, fps=25)
    with open_media(clip, panel_size=PANEL_SIZE) as source:
        assert source.take_ready() is None  # no reader yet
        stream = source.frames(output="planes")
        first = next(stream)
        while first is None:
            first = next(stream)
        taken = []
        deadline = time.monotonic() + 20
        while len(taken) < 5 and time.monotonic() < deadline:
            frame = source.take_ready()
            if frame is not None:
                taken.append(frame)
        assert [f.pts_s for f in taken] == pytest.approx([0.04, 0.08, 0.12, 0.16, 0.2])
        assert taken[0].rgb is None and taken[0].video.planes is not None
        started = time.monotonic()
        assert source.take_ready() is None  # the stream has ended: no frame, no wait
        assert time.monotonic() - started < 0.5
        assert next(stream, "ended") == "ended"
