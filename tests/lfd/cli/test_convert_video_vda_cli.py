"""``lfd convert VIDEO --depth-model video-depth-anything-small``: the windowed backend from the
command line, on a tiny random model the test saves, and its one-line failure without weights."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from conversion.depth import video_depth_anything as vda
from conversion.video_io import VideoWriter, probe_video
from lfd.cli import main

REPO = Path(__file__).resolve().parents[3]
needs_torch = pytest.mark.skipif(
    not all(importlib.util.find_spec(name) for name in ("torch", "safetensors")),
    reason='torch/safetensors not installed (pip install "lfd[ml]")',
)


@pytest.fixture
def clip(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[Path, Path]:
    """A 10-frame noise pan (real H.264) and the Portrait's lens with 2x2 views of 48x64."""
    monkeypatch.delenv(vda.ENV_VAR, raising=False)
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "no-models"))
    data = json.loads((REPO / "profiles/looking-glass/lkg-portrait.json").read_text())
    data["panel"].update(width=96, height=128)
    data["viewing"]["quilt"].update(columns=2, rows=2, width=96, height=128, aspect=0.75)
    profile = tmp_path / "tiny.json"
    profile.write_text(json.dumps(data))
    video = tmp_path / "pan.mp4"
    background = np.random.default_rng(1).integers(0, 256, (64, 96, 3), dtype=np.uint8)
    with VideoWriter(video, width=96, height=64, fps=25) as writer:
        for k in range(10):
            writer.write(np.roll(background, 2 * k, axis=1))
    return video, profile


@needs_torch
def test_the_windowed_model_converts_a_video(clip, tmp_path: Path, monkeypatch, capsys):
    import torch

    video, profile = clip
    config = vda.VideoDepthAnythingConfig.tiny()
    monkeypatch.setenv(vda.ENV_VAR, str(vda.save_model(vda.random_model(config), tmp_path / "m")))
    monkeypatch.setattr(vda, "INPUT_SIZE", 28)  # the CLI has no option for it; 518 is slow
    quilt = tmp_path / "out.mp4"
    argv = ["convert", str(video), "--profile", str(profile), "--quilt", str(quilt)]
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # a tiny model on a shared machine: see test_video_depth_anything
    try:
        assert main([*argv, "--depth-model", vda.BACKEND]) == 0
    finally:
        torch.set_num_threads(threads)
        vda.release_models()
    written = tmp_path / "out_qs2x2a0.75.mp4"
    assert probe_video(written).frame_count == 10
    assert "10 frames" in capsys.readouterr().out


def test_without_weights_it_is_one_line_and_exit_2(clip, tmp_path: Path, capsys):
    video, profile = clip
    argv = ["convert", str(video), "--profile", str(profile), "--quilt", str(tmp_path / "q.mp4")]
    assert main([*argv, "--depth-model", vda.BACKEND]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "video-depth-anything-small" in error
    assert "--convert" in error or "not installed" in error
    assert not list(tmp_path.glob("q*.mp4"))


# "broken-model": the message names the folder, and a message with "broken" in it once
# passed for a truncated video (the converter kept going and said "no frame to convert").
@pytest.mark.parametrize("folder_name", ["bad-model", "broken-model"])
def test_corrupt_weights_are_one_line_and_exit_2(
    clip, tmp_path: Path, monkeypatch, capsys, folder_name: str
):
    video, profile = clip
    folder = tmp_path / folder_name
    folder.mkdir()
    (folder / "config.json").write_text(json.dumps(vda.VideoDepthAnythingConfig.tiny().to_json()))
    (folder / "model.safetensors").write_bytes(b"\x08\x00\x00\x00\x00\x00\x00\x00{bad json")
    monkeypatch.setenv(vda.ENV_VAR, str(folder))
    argv = ["convert", str(video), "--profile", str(profile), "--quilt", str(tmp_path / "q.mp4")]
    assert main([*argv, "--depth-model", vda.BACKEND]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "corrupt or truncated" in error and str(folder) in error
    assert not list(tmp_path.glob("q*.mp4"))
