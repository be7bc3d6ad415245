"""Video Depth Anything backend, tested on a tiny random model the test builds and saves itself.

The tiny model goes through the same code as the real weights: an official-style ``.pth``
(keys named as the official checkpoint's, through the documented mapping) is converted into
``config.json`` + ``model.safetensors`` and loaded from that folder; frames come from a real
video written and read back with PyAV.
"""

from __future__ import annotations

import importlib.util
import json
import pickle
import sys
from pathlib import Path

import numpy as np
import pytest

from conversion.depth import video_depth_anything as vda
from lfd.errors import BackendUnavailableError, InputError

HAVE_TORCH = all(importlib.util.find_spec(name) for name in ("torch", "safetensors"))
needs_torch = pytest.mark.skipif(
    not HAVE_TORCH, reason='torch/safetensors not installed (pip install "lfd[ml]")'
)

#: A model small enough to run 40 frames in well under a second.
TINY = vda.VideoDepthAnythingConfig.tiny()

#: Official key names read in the repository's architecture (video_depth_anything/*.py);
#: each must come out of the mapping, so a wrong table row fails here.
OFFICIAL_KEYS = (
    "pretrained.cls_token",
    "pretrained.pos_embed",
    "pretrained.mask_token",
    "pretrained.patch_embed.proj.weight",
    "pretrained.blocks.3.attn.qkv.weight",
    "pretrained.blocks.0.ls1.gamma",
    "pretrained.blocks.2.mlp.fc2.bias",
    "pretrained.norm.weight",
    "head.projects.0.weight",
    "head.resize_layers.3.weight",
    "head.scratch.layer4_rn.weight",
    "head.scratch.refinenet4.resConfUnit1.conv1.weight",
    "head.scratch.refinenet1.out_conv.bias",
    "head.scratch.output_conv2.2.bias",
    "head.motion_modules.1.temporal_transformer.norm.weight",
    "head.motion_modules.3.temporal_transformer.proj_out.weight",
    "head.motion_modules.0.temporal_transformer.transformer_blocks.0.attention_blocks.1.to_k.weight",
    "head.motion_modules.2.temporal_transformer.transformer_blocks.0.attention_blocks.0.pos_encoder.pe",
    "head.motion_modules.2.temporal_transformer.transformer_blocks.0.ff.net.0.proj.weight",
    "head.motion_modules.2.temporal_transformer.transformer_blocks.0.ff_norm.bias",
)


def tiny_official_state(seed: int = 0) -> dict:
    """A random tiny model's weights under the official checkpoint's key names."""
    model = vda.random_model(TINY, seed=seed)
    return {vda.lfd_to_official_key(key): value for key, value in model.state_dict().items()}


@pytest.fixture(scope="module", autouse=True)
def one_torch_thread():
    """One thread: the tiny model gains nothing from more, and on a shared, loaded machine
    OpenMP's waiting threads make each small operation ~100x slower."""
    if not HAVE_TORCH:
        yield
        return
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(autouse=True)
def clean_env(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """No model variable or user data folder leaks in."""
    monkeypatch.delenv(vda.ENV_VAR, raising=False)
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg-data"))
    vda.release_models()


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny model as the user would have it: an official .pth, converted once."""
    if not HAVE_TORCH:
        pytest.skip('torch/safetensors not installed (pip install "lfd[ml]")')
    import torch

    folder = tmp_path_factory.mktemp("tiny-vda")
    checkpoint = folder / "video_depth_anything_vits.pth"
    torch.save(tiny_official_state(), checkpoint)
    return vda.convert_checkpoint(checkpoint, folder / "model")


@pytest.fixture(scope="module")
def video_frames(tmp_path_factory: pytest.TempPathFactory) -> list[np.ndarray]:
    """40 frames of a real H.264 video made here: a bright square moving over a gradient."""
    from conversion.video_io import VideoWriter, read_frames

    path = tmp_path_factory.mktemp("video") / "clip.mp4"
    rows, columns = np.mgrid[0:48, 0:64]
    with VideoWriter(path, width=64, height=48, fps=25) as writer:
        for t in range(40):
            frame = np.zeros((48, 64, 3), np.uint8)
            frame[..., 0] = (rows * 4).astype(np.uint8)
            frame[..., 2] = (columns * 3).astype(np.uint8)
            frame[10:26, 4 + t : 20 + t] = 230
            writer.write(frame)
    return [decoded.rgb for decoded in read_frames(path)]


# ----------------------------------------------------------------- the model on a video


@needs_torch
def test_windows_over_a_real_video(tiny_model: Path, video_frames: list[np.ndarray]):
    assert len(video_frames) == 40
    estimates = vda.estimate_window(video_frames, model=tiny_model, input_size=28)
    assert len(estimates) == 40  # two 32-frame windows with 10 frames of overlap
    for estimate in estimates:
        assert estimate.values.shape == (48, 64) and estimate.values.dtype == np.float32
        assert estimate.kind == "inverse" and estimate.backend == vda.BACKEND
        assert np.isfinite(estimate.values).all() and estimate.valid.all()
        assert (estimate.values >= 0).all()  # ReLU output, clipped after the alignment
    stack = np.stack([e.values for e in estimates])
    assert stack.std(axis=(1, 2)).min() > 0  # each frame's depth depends on the picture
    assert "32-frame windows" in estimates[0].note


@needs_torch
def test_deterministic_and_dependent_on_the_frames(tiny_model: Path, video_frames):
    short = {"input_size": 28, "window": 6, "overlap": 2}
    first = vda.estimate_window(video_frames[:10], model=tiny_model, **short)
    again = vda.estimate_window(video_frames[:10], model=str(tiny_model), **short)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a.values, b.values)
    flipped = [frame[:, ::-1].copy() for frame in video_frames[:10]]
    other = vda.estimate_window(flipped, model=tiny_model, **short)
    assert not np.array_equal(other[0].values, first[0].values)


@needs_torch
def test_temporal_attention_mixes_frames(tiny_model: Path, video_frames):
    """A frame's depth depends on its neighbours in the window (the temporal head works)."""
    alone = vda.estimate(video_frames[5], model=tiny_model, input_size=28)
    within = vda.estimate_window(
        video_frames[:8], model=tiny_model, input_size=28, window=8, overlap=3
    )[5]
    assert alone.values.shape == (48, 64)
    assert not np.allclose(alone.values, within.values)


@needs_torch
def test_still_path_and_registry(tiny_model: Path, video_frames, monkeypatch):
    from conversion import depth as registry

    assert not vda.is_available() and not registry.backend_available(vda.BACKEND)
    monkeypatch.setenv(vda.ENV_VAR, str(tiny_model))
    assert vda.is_available() and registry.backend_available(vda.BACKEND)
    direct = vda.estimate(video_frames[0], input_size=28)
    via = registry.estimate_depth(video_frames[0], backend=vda.BACKEND, input_size=28)
    np.testing.assert_array_equal(direct.values, via.values)
    assert registry.best_backend() != vda.BACKEND or not registry.backend_available(
        "depth-anything-v2"
    )


# ----------------------------------------------------------------- stitching


def test_windows_are_stitched_continuously():
    """Raw windows that differ by a known scale and shift come out as one continuous signal."""
    frames_total = 61
    truth = 1.0 + 0.5 * np.sin(np.arange(frames_total) / 6.0)  # a smooth depth per frame
    pattern = np.linspace(0.5, 1.5, 12, dtype=np.float32).reshape(3, 4)
    distortions = [(1.0, 0.0), (2.5, -0.7), (0.4, 3.0), (1.7, 1.1)]
    windows: list[list[int]] = []

    def network(frames):
        index = [int(frame[0, 0, 0]) for frame in frames]  # each frame carries its number
        windows.append(index)
        scale, shift = distortions[len(windows) - 1]
        return np.stack([(truth[i] * pattern) * scale + shift for i in index]).astype(np.float32)

    stream = vda.VideoDepthStream(run_window=network, window=32, overlap=10)
    out = []
    for t in range(frames_total):
        out.extend(stream.push(np.full((3, 4, 3), t, np.uint8)))
    out.extend(stream.flush())
    assert len(out) == frames_total
    # Windows start 22 frames apart; the last one is padded with its last frame.
    assert [w[0] for w in windows] == [0, 22, 44]
    assert windows[-1][-1] == 60 and len(windows[-1]) == 32
    stitched = np.stack([e.values for e in out])
    expected = truth[:, None, None] * pattern  # the first window's scale throughout
    np.testing.assert_allclose(stitched, expected, rtol=1e-4, atol=1e-4)
    steps = np.abs(np.diff(stitched.mean(axis=(1, 2))))
    assert steps.max() <= np.abs(np.diff(expected.mean(axis=(1, 2)))).max() + 1e-4
    # The fits undo each window's distortion relative to the first.
    for (scale, shift), (true_scale, true_shift) in zip(stream.fits, distortions[1:], strict=False):
        assert scale == pytest.approx(1.0 / true_scale, rel=1e-4)
        assert shift == pytest.approx(-true_shift / true_scale, abs=1e-4)


def test_a_seam_with_noise_is_cross_faded():
    """Where the windows disagree beyond an affine map, the overlap fades from one to the other."""
    rng = np.random.default_rng(3)
    calls = []

    def network(frames):
        calls.append(1)
        base = np.stack([np.full((2, 2), 1.0 + 0.01 * int(f[0, 0, 0])) for f in frames])
        return (base + (0.2 * rng.standard_normal(base.shape) if len(calls) > 1 else 0)).astype(
            np.float32
        )

    stream = vda.VideoDepthStream(run_window=network, window=8, overlap=4)
    out = []
    for t in range(12):
        out.extend(stream.push(np.full((2, 2, 3), t, np.uint8)))
    out.extend(stream.flush())
    values = np.stack([e.values for e in out])
    assert values.shape == (12, 2, 2)
    # The first overlap frame is still the first window's value exactly.
    np.testing.assert_allclose(values[4], 1.04, rtol=1e-6)


def test_short_streams_and_lone_frames():
    seen = []

    def network(frames):
        seen.append(len(frames))
        return np.stack([np.full((2, 3), float(f[0, 0, 0])) for f in frames]).astype(np.float32)

    stream = vda.VideoDepthStream(run_window=network, window=6, overlap=2)
    assert stream.flush() == []
    out = [*stream.push(np.full((2, 3, 3), 9, np.uint8)), *stream.flush()]
    assert len(out) == 1 and seen == [6]  # padded to the window
    assert out[0].values[0, 0] == 9.0
    # Exactly one window: the tail comes out on flush without another network run.
    for t in range(6):
        out = stream.push(np.full((2, 3, 3), t, np.uint8))
    assert len(out) == 4 and len(stream.flush()) == 2 and seen == [6, 6]


def test_fit_scale_shift_ls_matches_lstsq():
    rng = np.random.default_rng(0)
    for _ in range(20):
        source = rng.normal(size=(3, 5, 7))
        target = 2.0 * source - 1.0 + 0.1 * rng.normal(size=source.shape)
        scale, shift = vda.fit_scale_shift_ls(source, target)
        design = np.stack([source.ravel(), np.ones(source.size)], axis=1)
        (ref_scale, ref_shift), *_ = np.linalg.lstsq(design, target.ravel(), rcond=None)
        assert scale == pytest.approx(ref_scale, rel=1e-9)
        assert shift == pytest.approx(ref_shift, rel=1e-9, abs=1e-12)
    assert vda.fit_scale_shift_ls(np.ones(10), np.arange(10.0)) == (1.0, 0.0)


@pytest.mark.parametrize(
    ("window", "overlap"), [(1, 0), (33, 10), (8, 8), (8, 0), (8.0, 2), (True, 1)]
)
def test_bad_window_options(window, overlap):
    with pytest.raises(InputError, match=r"window|overlap"):
        vda.VideoDepthStream(run_window=lambda f: f, window=window, overlap=overlap)


def test_frames_that_change_size_are_refused():
    stream = vda.VideoDepthStream(
        run_window=lambda f: np.zeros((len(f), 2, 2)), window=4, overlap=1
    )
    stream.push(np.zeros((2, 2, 3), np.uint8))
    with pytest.raises(InputError, match="frame size changed"):
        stream.push(np.zeros((2, 3, 3), np.uint8))
    with pytest.raises(InputError, match="uint8"):
        stream.push(np.zeros((2, 2, 3), np.float32))
    with pytest.raises(InputError, match="non-empty list"):
        vda.estimate_window([])


# ----------------------------------------------------------------- weights and mapping


@needs_torch
def test_official_key_names_load_with_nothing_missing_or_unexpected():
    model = vda.build_model(vda.VideoDepthAnythingConfig())  # the Small architecture
    ours = model.state_dict()
    official = {vda.lfd_to_official_key(key): value for key, value in ours.items()}
    assert None not in official and len(official) == len(ours)
    assert set(OFFICIAL_KEYS) <= set(official)
    mapped = {vda.official_to_lfd_key(key): value for key, value in official.items()}
    result = model.load_state_dict(mapped, strict=False)
    assert result.missing_keys == [] and result.unexpected_keys == []
    assert vda.official_to_lfd_key("head.readout_projects.0.0.weight") is None


@needs_torch
def test_small_architecture_shapes():
    """The Small model's published widths: ViT-S/14 (384, 12 layers) and a 64-wide head."""
    model = vda.build_model(vda.VideoDepthAnythingConfig())
    state = model.state_dict()
    assert tuple(state["encoder.position_embedding"].shape) == (1, 1 + 37 * 37, 384)
    assert tuple(state["encoder.layers.11.attention.qkv.weight"].shape) == (3 * 384, 384)
    assert tuple(state["head.reduce.4.weight"].shape) == (64, 384, 3, 3)
    pe = state["head.temporal.1.blocks.0.attentions.0.frame_positions"]
    assert tuple(pe.shape) == (1, 32, 384)
    encoder = sum(v.numel() for k, v in model.named_parameters() if k.startswith("encoder."))
    assert 21.5e6 < encoder < 22.5e6  # DINOv2 ViT-S/14: 22 M parameters


@needs_torch
def test_converter_writes_safetensors_that_give_the_same_output(tmp_path: Path, video_frames):
    import torch

    state = tiny_official_state(seed=1)
    checkpoint = tmp_path / "video_depth_anything_vits.pth"
    torch.save(state, checkpoint)
    before = checkpoint.read_bytes()
    folder = vda.convert_checkpoint(checkpoint, tmp_path / "converted")
    assert sorted(p.name for p in folder.iterdir()) == ["config.json", "model.safetensors"]
    config = json.loads((folder / "config.json").read_text())
    assert config["model_type"] == "video_depth_anything" and config["hidden_size"] == 32
    assert config["taken_layers"] == [0, 1, 2, 3] and config["head_channels"] == [8, 16, 32, 32]
    # The same weights, run directly, give the same depth as the converted folder.
    reference = vda.build_model(TINY)
    reference.load_state_dict({vda.official_to_lfd_key(k): v for k, v in state.items()})
    pixels = torch.rand(1, 3, 3, 28, 42)
    loaded = vda._loaded_model(folder, "cpu").model
    with torch.no_grad():
        np.testing.assert_array_equal(reference(pixels).numpy(), loaded(pixels).numpy())
    assert checkpoint.read_bytes() == before  # the input is untouched


class _Hostile:
    def __reduce__(self):
        return (print, ("this must never run",))


@needs_torch
def test_converter_refuses_what_is_not_a_checkpoint(tmp_path: Path, capsys):
    import torch

    pickled = tmp_path / "hostile.pth"
    torch.save({"pretrained.cls_token": _Hostile()}, pickled)
    with pytest.raises(InputError, match="not a readable torch checkpoint"):
        vda.convert_checkpoint(pickled, tmp_path / "out")
    assert "this must never run" not in capsys.readouterr().out
    plain = tmp_path / "plain.pkl"
    plain.write_bytes(pickle.dumps({"a": 1}))
    with pytest.raises(InputError, match=r"not a readable torch checkpoint|not a state dict"):
        vda.convert_checkpoint(plain, tmp_path / "out")
    good = tmp_path / "good.pth"
    torch.save(tiny_official_state(), good)
    truncated = tmp_path / "truncated.pth"
    truncated.write_bytes(good.read_bytes()[:5000])
    with pytest.raises(InputError, match="not a readable torch checkpoint"):
        vda.convert_checkpoint(truncated, tmp_path / "out")
    other = tmp_path / "other.pth"
    torch.save({"encoder.layer.0.weight": torch.zeros(2)}, other)
    with pytest.raises(InputError, match="not Video Depth Anything's"):
        vda.convert_checkpoint(other, tmp_path / "out")
    assert not (tmp_path / "out" / "model.safetensors").exists()
    with pytest.raises(InputError, match=r"absent\.pth: no such file"):
        vda.convert_checkpoint(tmp_path / "absent.pth", tmp_path / "out")


@needs_torch
def test_converter_command_line(tmp_path: Path, capsys):
    import torch

    checkpoint = tmp_path / "video_depth_anything_vits.pth"
    torch.save(tiny_official_state(), checkpoint)
    assert vda.main(["--convert", str(checkpoint)]) == 0  # into the default folder
    assert vda.find_model() == vda.default_model_dir() and vda.is_available()
    assert str(vda.default_model_dir()) in capsys.readouterr().out
    broken = tmp_path / "broken.pth"
    broken.write_bytes(b"\x80\x02garbage")
    assert vda.main(["--convert", str(broken), "--out", str(tmp_path / "x")]) == 2
    error = capsys.readouterr().err
    assert error.startswith("error: ") and error.count("\n") == 1 and str(broken) in error


# ----------------------------------------------------------------- failures, one line each


@needs_torch
def test_missing_weights_and_missing_folder(tmp_path: Path, video_frames, monkeypatch):
    with pytest.raises(BackendUnavailableError) as info:
        vda.estimate(video_frames[0])
    message = str(info.value)
    assert "\n" not in message and "--convert" in message and vda.ENV_VAR in message
    with pytest.raises(BackendUnavailableError, match="no such folder"):
        vda.estimate(video_frames[0], model=tmp_path / "nowhere")
    monkeypatch.setenv(vda.ENV_VAR, str(tmp_path / "gone"))
    with pytest.raises(BackendUnavailableError, match=r"\$LFD_VIDEO_DEPTH_MODEL=.*no such folder"):
        vda.estimate(video_frames[0])


@needs_torch
def test_corrupt_safetensors(tiny_model: Path, tmp_path: Path, video_frames):
    import shutil

    folder = Path(shutil.copytree(tiny_model, tmp_path / "corrupt"))
    data = (folder / "model.safetensors").read_bytes()
    (folder / "model.safetensors").write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError) as info:
        vda.estimate(video_frames[0], model=folder)
    assert "corrupt or truncated" in str(info.value) and "\n" not in str(info.value)
    (folder / "model.safetensors").write_bytes(b"\xff" * 64)
    with pytest.raises(InputError, match="corrupt or truncated"):
        vda.estimate(video_frames[0], model=folder)


@needs_torch
def test_wrong_architecture_configs(tiny_model: Path, tmp_path: Path, video_frames):
    import shutil

    folder = Path(shutil.copytree(tiny_model, tmp_path / "wrong"))
    config = json.loads((folder / "config.json").read_text())
    (folder / "config.json").write_text(json.dumps({"model_type": "depth_anything"}))
    with pytest.raises(InputError, match=r"not a Video Depth Anything model.*depth-anything-v2"):
        vda.estimate(video_frames[0], model=folder)
    (folder / "config.json").write_text(json.dumps({**config, "hidden_size": 48}))
    with pytest.raises(InputError, match=r"weights do not fit config.json"):
        vda.estimate(video_frames[0], model=folder)
    (folder / "config.json").write_text(json.dumps({**config, "num_layers": -1}))
    with pytest.raises(InputError, match="num_layers must be a positive integer"):
        vda.estimate(video_frames[0], model=folder)
    (folder / "config.json").write_text(json.dumps({**config, "dropout": 0.1}))
    with pytest.raises(InputError, match="unknown fields dropout"):
        vda.estimate(video_frames[0], model=folder)
    (folder / "config.json").write_text("{not json")
    with pytest.raises(InputError, match=r"cannot read config.json"):
        vda.estimate(video_frames[0], model=folder)
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(InputError, match="incomplete model folder"):
        vda.estimate(video_frames[0], model=empty)
    checkpoint = tmp_path / "video_depth_anything_vits.pth"
    checkpoint.write_bytes(b"a pickle is not a model folder")
    with pytest.raises(InputError, match=r"not a model folder.*--convert"):
        vda.estimate(video_frames[0], model=checkpoint)


@pytest.mark.parametrize("blocked", ["torch", "safetensors"])
def test_missing_library(blocked: str, monkeypatch, tmp_path: Path):
    monkeypatch.setitem(sys.modules, blocked, None)
    monkeypatch.setitem(sys.modules, f"{blocked}.torch", None)
    with pytest.raises(BackendUnavailableError, match="is not installed"):
        vda.convert_checkpoint(tmp_path / "x.pth", tmp_path / "out")


def test_import_is_light():
    import subprocess

    code = (
        "import sys, conversion.depth.video_depth_anything\n"
        "print(sorted(m for m in ('torch', 'safetensors', 'numpy', 'cv2') if m in sys.modules))"
    )
    root = Path(__file__).resolve().parents[3]
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=root
    )
    assert out.stdout.strip() == "[]"
