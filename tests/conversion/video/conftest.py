"""Fixtures for the video converter: a tiny panel profile and real videos made with PyAV."""

from __future__ import annotations

import json
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from conversion.video.synthetic import synthetic_video

REPO = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="session")
def tiny_profile(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The Portrait's lens on a 96×128 panel with a 4×2 quilt of 48×64 views."""
    data = json.loads((REPO / "profiles/looking-glass/lkg-portrait.json").read_text())
    data["panel"].update(width=96, height=128)
    data["viewing"]["quilt"].update(columns=4, rows=2, width=192, height=256, aspect=0.75)
    path = tmp_path_factory.mktemp("profile") / "tiny.json"
    path.write_text(json.dumps(data))
    return path


@pytest.fixture(scope="session")
def scene_frames() -> tuple[np.ndarray, np.ndarray]:
    """20 ray-cast frames, 96×128, objects and camera moving, with exact depth ``Z``."""
    return synthetic_video(96, 128, 20)


def depth_to_grey(z: np.ndarray) -> np.ndarray:
    """Metric depth as an 8-bit grey RGB frame, white = near (fixed range for the clip)."""
    grey = np.clip((1.0 / z - 0.6) / 0.8 * 255.0, 0, 255).astype(np.uint8)
    return np.repeat(grey[:, :, None], 3, axis=2)


VideoMaker = Callable[..., Path]


@pytest.fixture
def make_video(tmp_path: Path) -> VideoMaker:
    """Encode frames into a real video file with PyAV (:class:`conversion.video_io.VideoWriter`)."""
    from conversion.video_io import VideoWriter

    def make(
        name: str,
        frames: np.ndarray | list[np.ndarray],
        *,
        pts_s: list[float] | None = None,
        fps: float = 25.0,
        **options: object,
    ) -> Path:
        path = tmp_path / name
        height, width = frames[0].shape[:2]
        time_base = Fraction(1, 90000) if pts_s is not None else None
        with VideoWriter(
            path, width=width, height=height, fps=fps, time_base=time_base, **options
        ) as writer:
            for k, frame in enumerate(frames):
                writer.write(frame, pts_s=None if pts_s is None else pts_s[k])
        return path

    return make
