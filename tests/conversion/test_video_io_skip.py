"""ThreadedVideoReader.skip_nonref: FFmpeg skips the frames no other frame refers to while the
consumer is behind; the frames that come keep their exact timestamps, in order, and a
stream (or a loop) still ends. Real H.264 files with a fixed I/P B B B P pattern (PyAV)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from conversion.video_io import ThreadedVideoReader, read_frames
from tests.lfd.playback.media import NONREF_B_FRAMES, noise, write_video

#: 21 frames at 25 fps: I, then five groups of B B B P (display order).
FRAMES = 21
FPS = 25


@pytest.fixture
def clip(tmp_path: Path) -> Path:
    frames = [noise(64, 48, seed, block=4) for seed in range(FRAMES)]
    return write_video(tmp_path / "b_frames.mp4", frames, fps=FPS, options=NONREF_B_FRAMES)


def drain(reader: ThreadedVideoReader) -> list[float]:
    times = []
    while (frame := reader.get(timeout=20)) is not None:
        times.append(frame.pts_s)
    return times


def test_skipping_decodes_only_the_reference_frames_with_exact_times(clip: Path) -> None:
    every = [frame.pts_s for frame in read_frames(clip)]
    assert every == pytest.approx([k / FPS for k in range(FRAMES)], abs=1e-6)
    with ThreadedVideoReader(
        clip, output="planes", queue_frames=1, drop="none", decode_threads=1
    ) as reader:
        reader.skip_nonref = True  # the decoder holds at most a frame or two by now
        times = drain(reader)
        assert reader.error is None  # skipped frames are not "corrupt data", nor an early end
        packets, decoded = reader.packets_read, reader.frames_decoded
        skipped = reader.frames_skipped
    assert packets == FRAMES and skipped == FRAMES - decoded
    # What came is in presentation order, each at its own exact time ...
    assert times == sorted(times) and len(set(times)) == len(times)
    assert all(any(abs(t - k / FPS) < 1e-6 for k in range(FRAMES)) for t in times)
    # ... and only the I and P frames (every 4th) after the few decoded before the switch.
    assert decoded == len(times) <= 6 + 3
    assert {round(t * FPS) for t in times} >= {0, 4, 8, 12, 16, 20}


def test_skipping_off_again_decodes_every_frame_from_there(clip: Path) -> None:
    # One decoder thread: few packets in flight, whatever the machine's core count.
    with ThreadedVideoReader(
        clip, output="planes", queue_frames=1, drop="none", decode_threads=1
    ) as reader:
        reader.skip_nonref = True
        first = [reader.get(timeout=20) for _ in range(2)]
        reader.skip_nonref = False
        rest = drain(reader)
        assert reader.error is None
        skipped = reader.frames_skipped
        assert skipped == reader.packets_read - reader.frames_decoded
    times = [frame.pts_s for frame in first if frame is not None] + rest
    assert times == sorted(times)
    indices = [round(t * FPS) for t in times]
    # Only frames sent while skipping are missing (B frames of the first groups); from a
    # little after the switch (the packets already sent stay skipped) every frame comes.
    assert 1 <= skipped == FRAMES - len(times) <= 9
    assert set(range(FRAMES)) - set(indices) <= {1, 2, 3, 5, 6, 7, 9, 10, 11}
    assert indices[-9:] == list(range(12, 21))


def test_a_loop_while_skipping_continues_the_timeline_and_stops(clip: Path) -> None:
    with ThreadedVideoReader(
        clip, output="planes", queue_frames=1, drop="none", loop=True
    ) as reader:
        reader.skip_nonref = True
        times = [reader.get(timeout=20).pts_s for _ in range(20)]  # type: ignore[union-attr]
        assert reader.error is None
    # Three passes and more: the timeline keeps increasing by the clip's length a pass.
    assert times == sorted(times) and len(set(times)) == len(times)
    assert times[-1] > 2 * FRAMES / FPS
    offsets = np.round(np.asarray(times) * FPS) % FRAMES
    assert set(offsets.astype(int)) <= set(range(FRAMES))


def test_planes_are_read_only_views_that_outlive_the_decoders_next_frames(clip: Path) -> None:
    copies = [frame.planes for frame in read_frames(clip, output="planes")]
    with ThreadedVideoReader(clip, output="planes", queue_frames=2, drop="none") as reader:
        held = [reader.get(timeout=20) for _ in range(FRAMES)]
        assert reader.get(timeout=20) is None
    for frame, expected in zip(held, copies, strict=True):
        assert frame is not None and frame.planes is not None
        for plane, reference in zip(frame.planes, expected, strict=True):
            assert not plane.flags.writeable  # the decoder's buffer: nobody writes into it
            assert np.array_equal(plane, reference)  # still this frame's, after 20 more


def test_a_cut_file_read_while_skipping_still_says_where_it_broke(tmp_path: Path) -> None:
    frames = [noise(64, 48, seed, block=4) for seed in range(60)]
    full = write_video(tmp_path / "full.mkv", frames, fps=FPS, options=NONREF_B_FRAMES)
    cut = tmp_path / "cut.mkv"
    data = full.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    started = time.monotonic()
    with ThreadedVideoReader(cut, output="planes", queue_frames=1, drop="none") as reader:
        reader.skip_nonref = True
        times = drain(reader)
        error = reader.error
    assert time.monotonic() - started < 20  # no hang
    assert error is not None and str(cut) in error and "\n" not in error
    assert 0 < len(times) < 30 and times == sorted(times)


def test_frames_inside_the_decoder_at_a_stop_are_not_counted_as_skipped(clip: Path) -> None:
    with ThreadedVideoReader(clip, output="planes", queue_frames=1, drop="none") as reader:
        assert reader.get(timeout=20) is not None
        time.sleep(0.2)  # the decoder has packets in flight and a frame waiting for a slot
        assert reader.packets_read > reader.frames_decoded
        assert reader.frames_skipped == 0  # nothing was skipped: skip_nonref never set
