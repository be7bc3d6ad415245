"""The video converter with a windowed depth backend (Video Depth Anything): windows of frames
go to the backend, a cut closes the window, and every frame comes out once, in order."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from conversion.depth import video_depth_anything as vda
from conversion.video.converter import VideoConverter
from lfd.errors import InputError

HAVE_TORCH = all(importlib.util.find_spec(name) for name in ("torch", "safetensors"))


def _shots(scene_frames) -> list[np.ndarray]:
    """12 frames of the ray-cast scene, then a cut to 8 frames of a different picture."""
    frames, _ = scene_frames
    other = [np.ascontiguousarray(255 - frame[::-1]) for frame in frames[:8]]
    return [*frames[:12], *other]


def _convert(converter: VideoConverter, frames) -> list:
    out = []
    for k, frame in enumerate(frames):
        converted = converter.push(frame, pts_s=k / 25)
        # A window's depths arrive together, but frames still come out one per push:
        # only one frame's views are alive at a time.
        assert len(converted) <= 1
        out.extend(converted)
    for converted in converter.flush_iter():
        out.append(converted)
    return out


def test_windows_go_to_the_backend_and_a_cut_closes_one(
    tiny_profile: Path, scene_frames, monkeypatch
):
    import conversion.depth as registry

    def per_frame(*args, **kwargs):
        raise AssertionError("a windowed backend must not be asked frame by frame")

    monkeypatch.setattr(registry, "estimate_depth", per_frame)
    windows: list[list[float]] = []

    def network(frames):
        windows.append([float(frame.mean()) for frame in frames])
        ramp = np.linspace(0.2, 1.0, frames[0].shape[1], dtype=np.float32)
        return np.stack([np.broadcast_to(ramp, f.shape[:2]) * (1 + f.mean() / 255) for f in frames])

    frames = _shots(scene_frames)
    converter = VideoConverter(
        profile=str(tiny_profile),
        depth_model=vda.BACKEND,
        lookahead=3,
        estimate_every=4,
        depth_options={"run_window": network, "window": 6, "overlap": 2},
    )
    assert converter.estimate_every == 1 and "estimate_every=4 is not used" in converter.warnings[0]
    out = _convert(converter, frames)
    assert [frame.index for frame in out] == list(range(20))
    cuts = [frame.index for frame in out if frame.cut]
    assert cuts == [0, 12]
    means = [float(frame.picture.mean()) for frame in out]
    first_shot, second_shot = set(means[:12]), set(means[12:])
    for window in windows:  # no window mixes the two shots (padding repeats a frame)
        assert set(window) <= first_shot or set(window) <= second_shot
    # Shot 1: windows at 0, 4, 8 (the last padded); shot 2: windows at 12, 16.
    assert [window[0] for window in windows] == [means[k] for k in (0, 4, 8, 12, 16)]
    for frame in out:
        assert frame.views.shape[1:] == (converter.tile_height, converter.tile_width, 3)
        assert np.isfinite(frame.normalised_depth).all()


def test_the_backend_must_return_every_frame(tiny_profile: Path, scene_frames):
    frames, _ = scene_frames
    converter = VideoConverter(
        profile=str(tiny_profile),
        depth_model=vda.BACKEND,
        depth_options={
            "run_window": lambda f: np.ones((1, *f[0].shape[:2])),
            "window": 4,
            "overlap": 1,
        },
    )
    with pytest.raises(InputError, match="returned 1 frames for 4"):
        _convert(converter, frames[:6])


@pytest.mark.skipif(
    not HAVE_TORCH, reason='torch/safetensors not installed (pip install "lfd[ml]")'
)
def test_a_tiny_random_model_end_to_end(tiny_profile: Path, tmp_path: Path, make_video):
    import torch

    from conversion.video_io import read_frames

    config = vda.VideoDepthAnythingConfig.tiny()
    folder = vda.save_model(vda.random_model(config, seed=2), tmp_path / "vda")
    rng = np.random.default_rng(5)
    background = rng.integers(0, 256, (96, 128, 3), dtype=np.uint8)
    clip = [np.roll(background, 3 * k, axis=1) for k in range(9)]
    frames = [decoded.rgb for decoded in read_frames(make_video("pan.mp4", clip))]
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # a tiny model on a shared machine: see test_video_depth_anything
    try:
        converter = VideoConverter(
            profile=str(tiny_profile),
            depth_model=vda.BACKEND,
            lookahead=2,
            depth_options={"model": folder, "input_size": 28, "window": 6, "overlap": 2},
        )
        out = _convert(converter, frames)
    finally:
        torch.set_num_threads(threads)
        vda.release_models()
    assert [frame.index for frame in out] == list(range(9))
    depth = np.stack([frame.normalised_depth for frame in out])
    assert np.isfinite(depth).all() and depth.std() > 0
    assert out[0].views.shape == (8, converter.tile_height, converter.tile_width, 3)
