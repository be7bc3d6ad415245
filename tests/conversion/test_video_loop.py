"""ThreadedVideoReader(loop=True) rewinds the open file instead of reopening it: every pass
equals a plain read of the file (B-frames and reordering included), timestamps keep
increasing, and the file is opened once."""

from __future__ import annotations

from pathlib import Path

import av
import numpy as np
import pytest

import conversion.video_io as video_io
from conversion.video_io import ThreadedVideoReader, read_frames


def write_noise_video(path: Path, *, frames: int, codec: str, seed: int = 3) -> Path:
    """Random 64x48 frames at 25 fps (libx264 with B-frames: decode order != display order)."""
    rng = np.random.default_rng(seed)
    with av.open(str(path), "w") as container:
        stream = container.add_stream(codec, rate=25)
        stream.width, stream.height, stream.pix_fmt = 64, 48, "yuv420p"
        if codec == "libx264":
            stream.options = {"bf": "2", "g": "7"}
        for _ in range(frames):
            image = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
            for packet in stream.encode(av.VideoFrame.from_ndarray(image, format="rgb24")):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    return path


@pytest.mark.parametrize(("codec", "suffix"), [("libx264", ".mp4"), ("ffv1", ".mkv")])
def test_every_pass_equals_a_plain_read_and_the_file_opens_once(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, codec: str, suffix: str
) -> None:
    path = write_noise_video(tmp_path / f"clip{suffix}", frames=11, codec=codec)
    reference = list(read_frames(path, output="planes"))
    opened: list[str] = []
    real_open = video_io._open_input

    def counting_open(*args: object, **kwargs: object) -> object:
        opened.append(str(args[0]))
        return real_open(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(video_io, "_open_input", counting_open)
    passes = 3
    with ThreadedVideoReader(
        path, output="planes", drop="none", loop=True, hwaccel="none"
    ) as reader:
        opened.clear()  # the probe and the decoder choice open it too; count the decoder's
        looped = [reader.get(timeout=10) for _ in range(passes * len(reference))]
    assert len(opened) <= 1  # (the decoder thread may have opened it before clear())
    length = reference[-1].pts_s + reference[-1].duration_s
    for position, frame in enumerate(looped):
        assert frame is not None
        expected = reference[position % len(reference)]
        assert frame.index == position
        assert frame.pts_s == pytest.approx(expected.pts_s + position // len(reference) * length)
        for got, want in zip(frame.planes, expected.planes, strict=True):
            assert np.array_equal(got, want), (position, frame.pts_s)
    assert reader.error is None
