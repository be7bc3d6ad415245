"""The writer's rate-control look-ahead reaches the encoder (x264 records it in its SEI)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from conversion.video_io import VideoWriter, read_frames


def _frames(count: int) -> list[np.ndarray]:
    rng = np.random.default_rng(3)
    base = rng.integers(0, 256, (64, 96, 3), dtype=np.uint8)
    return [np.roll(base, 2 * k, axis=1) for k in range(count)]


def _x264_setting(path: Path, name: str) -> str | None:
    """A value from the options string x264 writes into the stream's first SEI."""
    found = re.search(rb"options: [^\x00]*", path.read_bytes())
    assert found is not None, "no x264 options SEI in the file"
    value = re.search(rf"(?:^| ){name}=(\S+)".encode(), found.group(0)[9:])
    return None if value is None else value.group(1).decode()


@pytest.mark.parametrize(("lookahead", "expected"), [(None, "40"), (7, "7"), (0, None)])
def test_lookahead_reaches_x264(
    tmp_path: Path, lookahead: int | None, expected: str | None
) -> None:
    path = tmp_path / "clip.mp4"
    frames = _frames(12)
    with VideoWriter(path, width=96, height=64, fps=25, lookahead=lookahead) as writer:
        for frame in frames:
            writer.write(frame)
    # medium's own is 40; with none, x264 drops the key and its macroblock tree
    assert _x264_setting(path, "rc_lookahead") == expected
    assert _x264_setting(path, "mbtree") == ("0" if lookahead == 0 else "1")
    decoded = [f.rgb for f in read_frames(path)]
    assert len(decoded) == len(frames)


def test_lookahead_out_of_range_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="lookahead must be 0 to 250"):
        VideoWriter(tmp_path / "x.mp4", width=96, height=64, fps=25, lookahead=-1)
    assert not list(tmp_path.iterdir())
