"""Depth Anything V2 backend, tested on a tiny random model the test builds and saves itself.

The model goes through the same loading code as the real weights: an explicit folder,
``$LFD_DEPTH_MODEL``, and a fake Hugging Face cache (``models--org--name/snapshots/<hash>/``
with blobs and ``refs/main``, as huggingface_hub lays it out).
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from conversion.depth import depth_anything as da
from conversion.depth.estimate import DepthEstimate
from lfd.errors import BackendUnavailableError, InputError, LfdWarning

HAVE_ML = all(importlib.util.find_spec(name) for name in ("torch", "transformers"))
needs_ml = pytest.mark.skipif(
    not HAVE_ML, reason='torch/transformers not installed (pip install "lfd[ml]")'
)

SMALL = "depth-anything/Depth-Anything-V2-Small-hf"
BASE = "depth-anything/Depth-Anything-V2-Base-hf"
HF_ENV = ("HF_HUB_CACHE", "HUGGINGFACE_HUB_CACHE", "HF_HOME", "XDG_CACHE_HOME", da.ENV_VAR)


def save_tiny_model(folder: Path, *, metric: bool = False, seed: int = 0) -> Path:
    """A randomly initialised DA-V2 model (about 24 k parameters) + its image processor."""
    import torch
    import transformers
    from transformers import DepthAnythingConfig, DepthAnythingForDepthEstimation, Dinov2Config

    backbone = Dinov2Config(
        image_size=28,
        patch_size=14,
        hidden_size=16,
        num_hidden_layers=2,
        num_attention_heads=2,
        intermediate_size=32,
        out_features=["stage1", "stage2"],
        reshape_hidden_states=False,
        initializer_range=0.2,  # wide enough that the output varies with the input
    )
    config = DepthAnythingConfig(
        backbone_config=backbone,
        reassemble_hidden_size=16,
        neck_hidden_sizes=[8, 16],
        reassemble_factors=[2, 1],
        fusion_hidden_size=8,
        head_hidden_size=4,
        depth_estimation_type="metric" if metric else "relative",
        max_depth=20 if metric else 1,
        initializer_range=0.2,
    )
    torch.manual_seed(seed)
    model = DepthAnythingForDepthEstimation(config)
    with torch.no_grad():  # lift the final ReLU off zero
        model.head.conv3.bias.fill_(1.0)
    model.save_pretrained(folder)
    processor_cls = (
        getattr(transformers, "DPTImageProcessorPil", None) or transformers.DPTImageProcessor
    )
    processor_cls(
        size={"height": 518, "width": 518},
        keep_aspect_ratio=True,
        ensure_multiple_of=14,
        resample=3,
        do_pad=False,
        image_mean=[0.485, 0.456, 0.406],
        image_std=[0.229, 0.224, 0.225],
    ).save_pretrained(folder)
    return folder


def fake_hf_cache(cache: Path, repo_id: str, source: Path, commit: str = "0f1e2d3c4b5a") -> Path:
    """Lay ``source`` out as huggingface_hub does: blobs, snapshot symlinks, refs/main."""
    repo = cache / ("models--" + repo_id.replace("/", "--"))
    snapshot = repo / "snapshots" / commit
    snapshot.mkdir(parents=True)
    (repo / "blobs").mkdir()
    for file in source.iterdir():
        digest = hashlib.sha256(file.read_bytes()).hexdigest()
        shutil.copyfile(file, repo / "blobs" / digest)
        (snapshot / file.name).symlink_to(Path("..", "..", "blobs", digest))
    (repo / "refs").mkdir()
    (repo / "refs" / "main").write_text(commit)
    return snapshot


@pytest.fixture(autouse=True)
def clean_env(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Path:
    """No real cache or model variable leaks in; an empty cache by default."""
    for name in HF_ENV:
        monkeypatch.delenv(name, raising=False)
    cache = tmp_path / "hf-cache"
    monkeypatch.setenv("HF_HUB_CACHE", str(cache))
    da.clear_model_cache()
    return cache


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if not HAVE_ML:
        pytest.skip('torch/transformers not installed (pip install "lfd[ml]")')
    return save_tiny_model(tmp_path_factory.mktemp("tiny-da-v2"))


@pytest.fixture(scope="module")
def rgb() -> np.ndarray:
    rng = np.random.default_rng(7)
    image = rng.integers(0, 256, size=(37, 53, 3), dtype=np.uint8)
    image[:, :20] //= 3  # some structure: a darker left part
    return image


# ----------------------------------------------------------------- model path


@needs_ml
def test_explicit_folder_gives_inverse_depth_at_image_size(tiny_model: Path, rgb: np.ndarray):
    estimate = da.estimate_depth_anything_v2(rgb, model=tiny_model, input_size=56)
    assert isinstance(estimate, DepthEstimate)
    assert estimate.values.shape == (37, 53) and estimate.values.dtype == np.float32
    assert estimate.valid.shape == (37, 53) and estimate.valid.dtype == np.bool_
    assert estimate.kind == "inverse" and estimate.backend == "depth-anything-v2"
    assert np.isfinite(estimate.values).all() and estimate.valid.all()
    assert estimate.values.std() > 0  # it depends on the image
    assert "relative inverse depth" in estimate.note
    assert "network input 84x56 px" in estimate.note  # lower bound: short side 56, x14


@needs_ml
def test_deterministic_and_model_cached(tiny_model: Path, rgb: np.ndarray, monkeypatch):
    reads = []
    read_model = da._read_model
    monkeypatch.setattr(da, "_read_model", lambda *key: reads.append(key) or read_model(*key))
    first = da.estimate_depth_anything_v2(rgb, model=tiny_model, input_size=28)
    second = da.estimate_depth_anything_v2(rgb, model=str(tiny_model), input_size=28)
    assert len(reads) == 1  # the second estimate used the loaded model
    np.testing.assert_array_equal(first.values, second.values)
    other = da.estimate_depth_anything_v2(rgb[::-1].copy(), model=tiny_model, input_size=28)
    assert not np.array_equal(other.values, first.values)


@needs_ml
def test_default_input_size_518(tiny_model: Path, rgb: np.ndarray):
    estimate = da.estimate_depth_anything_v2(rgb, model=tiny_model)
    assert estimate.values.shape == rgb.shape[:2]
    assert "network input 742x518 px" in estimate.note


@needs_ml
@pytest.mark.parametrize("shape", [(1, 1), (2, 3), (5, 400), (400, 5), (15, 14)])
def test_odd_sizes_and_extreme_aspect(tiny_model: Path, shape: tuple[int, int]):
    image = np.full((*shape, 3), 128, np.uint8)
    estimate = da.estimate_depth_anything_v2(image, model=tiny_model, input_size=28)
    assert estimate.values.shape == shape
    assert np.isfinite(estimate.values).all()


@needs_ml
def test_env_var_names_the_model(tiny_model: Path, rgb: np.ndarray, monkeypatch):
    monkeypatch.setenv(da.ENV_VAR, str(tiny_model))
    monkeypatch.delenv("HF_HUB_OFFLINE", raising=False)
    before = dict(os.environ)
    assert da.find_depth_anything_model() == tiny_model
    estimate = da.estimate_depth_anything_v2(rgb, input_size=28)
    assert estimate.values.shape == rgb.shape[:2]
    # Offline by local_files_only=True, not by changing the host program's environment.
    assert dict(os.environ) == before and "HF_HUB_OFFLINE" not in os.environ


@needs_ml
def test_loaded_models_stay_until_released(tiny_model: Path, rgb: np.ndarray):
    import weakref

    import conversion

    da.estimate_depth_anything_v2(rgb, model=tiny_model, input_size=28)
    loaded = da._load_model(str(tiny_model.resolve()), "cpu", None)
    da.estimate_depth_anything_v2(rgb, model=tiny_model, input_size=28)
    assert da._load_model(str(tiny_model.resolve()), "cpu", None) is loaded  # kept, not reloaded
    model = weakref.ref(loaded.model)
    del loaded
    assert conversion.release_models() == 1 and conversion.release_models() == 0
    assert model() is None  # the memory is really given back


@needs_ml
def test_hf_cache_layout_small_is_found(tiny_model: Path, rgb: np.ndarray, clean_env: Path):
    snapshot = fake_hf_cache(clean_env, SMALL, tiny_model)
    assert da.find_depth_anything_model() == snapshot
    assert da.find_depth_anything_model(SMALL) == snapshot  # a repo id, explicitly
    with warnings.catch_warnings():
        warnings.simplefilter("error", LfdWarning)  # Small is Apache-2.0: no warning
        estimate = da.estimate_depth_anything_v2(rgb, input_size=28)
    assert SMALL in estimate.note and "Apache-2.0" in estimate.note


@needs_ml
def test_hf_home_is_searched(tiny_model: Path, rgb: np.ndarray, monkeypatch, tmp_path: Path):
    monkeypatch.delenv("HF_HUB_CACHE")
    monkeypatch.setenv("HF_HOME", str(tmp_path / "hf-home"))
    snapshot = fake_hf_cache(tmp_path / "hf-home" / "hub", SMALL, tiny_model)
    assert da.find_depth_anything_model() == snapshot


@needs_ml
def test_base_model_warns_non_commercial(tiny_model: Path, rgb: np.ndarray, clean_env: Path):
    fake_hf_cache(clean_env, BASE, tiny_model)
    with pytest.warns(LfdWarning, match="CC-BY-NC-4.0"):
        estimate = da.estimate_depth_anything_v2(rgb, input_size=28)
    assert "CC-BY-NC-4.0" in estimate.note


@needs_ml
def test_local_dir_named_like_large_warns(tiny_model: Path, rgb: np.ndarray, tmp_path: Path):
    folder = shutil.copytree(tiny_model, tmp_path / "Depth-Anything-V2-Large-hf")
    with pytest.warns(LfdWarning, match="Large.*non-commercial"):
        da.estimate_depth_anything_v2(rgb, model=folder, input_size=28)


@needs_ml
def test_small_is_preferred_over_base(tiny_model: Path, clean_env: Path):
    fake_hf_cache(clean_env, BASE, tiny_model)
    small = fake_hf_cache(clean_env, SMALL, tiny_model)
    assert da.find_depth_anything_model() == small


def test_incomplete_snapshot_is_skipped(clean_env: Path, tmp_path: Path):
    partial = tmp_path / "partial"
    partial.mkdir()
    (partial / "config.json").write_text("{}")  # weights never arrived
    fake_hf_cache(clean_env, SMALL, partial)
    assert da.find_depth_anything_model() is None


@needs_ml
def test_metric_checkpoint_is_returned_as_inverse(tmp_path: Path, rgb: np.ndarray):
    folder = save_tiny_model(tmp_path / "metric", metric=True)
    estimate = da.estimate_depth_anything_v2(rgb, model=folder, input_size=28)
    assert estimate.kind == "inverse" and "1/depth" in estimate.note
    assert estimate.valid.all() and (estimate.values >= 1 / 20).all()  # depth < max_depth 20 m


@needs_ml
def test_registry_hooks(tiny_model: Path, rgb: np.ndarray, monkeypatch):
    """conversion.depth's registry calls ``estimate`` / ``is_available`` by name."""
    assert not da.is_available()  # the empty cache
    monkeypatch.setenv(da.ENV_VAR, str(tiny_model))
    assert da.is_available()
    result = da.estimate(rgb, input_size=28)
    assert result.values.shape == rgb.shape[:2] and result.values.dtype == np.float32
    assert result.kind == "inverse" and result.backend == "depth-anything-v2"
    assert result.valid.all()
    from conversion import depth as registry

    via = registry.estimate_depth(rgb, backend="depth-anything-v2", input_size=28)
    np.testing.assert_array_equal(via.values, result.values)


# ----------------------------------------------------------------- failures


def test_missing_weights_message(rgb: np.ndarray, clean_env: Path):
    assert da.find_depth_anything_model() is None
    if not HAVE_ML:
        pytest.skip("the weights check runs after the library check")
    with pytest.raises(BackendUnavailableError) as info:
        da.estimate_depth_anything_v2(rgb)
    message = str(info.value)
    assert "\n" not in message
    assert f"hf download {SMALL}" in message and "offline" in message
    assert str(clean_env) in message


@needs_ml
def test_missing_weights_names_the_variable(rgb: np.ndarray, monkeypatch, tmp_path: Path):
    monkeypatch.setenv(da.ENV_VAR, str(tmp_path / "nowhere"))
    with pytest.raises(BackendUnavailableError, match=r"\$LFD_DEPTH_MODEL=.*no such folder"):
        da.estimate_depth_anything_v2(rgb)
    with pytest.raises(BackendUnavailableError, match="not in the Hugging Face cache"):
        da.estimate_depth_anything_v2(rgb, model="someone/not-downloaded")


@pytest.mark.parametrize("blocked", ["transformers", "torch"])
def test_missing_library_message(blocked: str, rgb: np.ndarray, monkeypatch, tmp_path: Path):
    monkeypatch.setitem(sys.modules, blocked, None)  # what `import` sees when it is absent
    with pytest.raises(BackendUnavailableError) as info:
        da.estimate_depth_anything_v2(rgb, model=tmp_path)
    missing = blocked if HAVE_ML else r"\w+"  # without ML, torch is the first one missing
    assert re.fullmatch(
        rf"backend 'depth-anything-v2' is unavailable: {missing} is not installed "
        r'\(pip install "lfd\[ml\]"\)',
        str(info.value),
    )
    assert info.value.__cause__ is None and info.value.__suppress_context__


@pytest.mark.parametrize(
    "image",
    [
        np.zeros((8, 8), np.uint8),
        np.zeros((8, 8, 4), np.uint8),
        np.zeros((8, 8, 3), np.float32),
        np.zeros((0, 8, 3), np.uint8),
        [[0, 0, 0]],
    ],
    ids=["grey", "rgba", "float", "empty", "list"],
)
def test_bad_images(image):
    with pytest.raises(InputError):
        da.estimate_depth_anything_v2(image)


@pytest.mark.parametrize("size", [0, 13, 28.0, True])
def test_bad_input_size(size, rgb: np.ndarray):
    with pytest.raises(InputError, match="input_size"):
        da.estimate_depth_anything_v2(rgb, input_size=size)


@needs_ml
def test_bad_device(tiny_model: Path, rgb: np.ndarray):
    with pytest.raises(InputError, match="unknown torch device"):
        da.estimate_depth_anything_v2(rgb, model=tiny_model, device="warp-drive")
    import torch

    if not torch.cuda.is_available():
        with pytest.raises(BackendUnavailableError, match="device='cpu'"):
            da.estimate_depth_anything_v2(rgb, model=tiny_model, device="cuda")


@needs_ml
def test_folders_that_are_not_models(tmp_path: Path, rgb: np.ndarray):
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(InputError, match="incomplete model folder"):
        da.estimate_depth_anything_v2(rgb, model=empty)
    checkpoint = tmp_path / "depth_anything_v2_vits.pth"
    checkpoint.write_bytes(b"not a folder")
    with pytest.raises(InputError, match="not a model folder"):
        da.estimate_depth_anything_v2(rgb, model=checkpoint)
    other = tmp_path / "bert"
    other.mkdir()
    (other / "config.json").write_text(json.dumps({"model_type": "bert"}))
    (other / "model.safetensors").write_bytes(b"")
    with pytest.raises(InputError, match="not a Depth Anything model"):
        da.estimate_depth_anything_v2(rgb, model=other)
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "config.json").write_text(json.dumps({"model_type": "depth_anything"}))
    (broken / "model.safetensors").write_bytes(b"\x00" * 16)
    with pytest.raises(InputError, match="cannot load the depth model"):
        da.estimate_depth_anything_v2(rgb, model=broken)


# ----------------------------------------------------------------- pure parts


@pytest.mark.parametrize(
    ("size", "expected"),
    [((1080, 1920), (518, 924)), ((1920, 1080), (924, 518)), ((518, 518), (518, 518))],
)
def test_network_size_is_lower_bound_multiple_of_14(size, expected):
    assert da.network_size(*size, 518) == expected


def test_network_size_caps_the_long_side():
    assert da.network_size(1, 4000, 518) == (14, 4 * 518)  # not (518, 2072000)
    assert da.network_size(3000, 2, 518) == (2072, 14)


def test_depth_estimate_checks_its_arrays():
    values = np.zeros((4, 5), np.float32)
    DepthEstimate(values, "inverse", np.ones((4, 5), bool), "given")
    DepthEstimate(values, "metric", np.ones((4, 5), bool), "given")
    with pytest.raises(InputError, match="float32"):
        DepthEstimate(values.astype(np.float64), "inverse", np.ones((4, 5), bool), "x")
    with pytest.raises(InputError, match="shape"):
        DepthEstimate(values, "inverse", np.ones((5, 4), bool), "x")
    with pytest.raises(InputError, match="kind"):
        DepthEstimate(values, "depth", np.ones((4, 5), bool), "x")  # type: ignore[arg-type]


def test_import_is_light():
    code = (
        "import sys, conversion.depth.depth_anything, conversion.depth.estimate\n"
        "print(sorted(m for m in ('torch', 'transformers', 'numpy', 'cv2') if m in sys.modules))"
    )
    root = Path(__file__).resolve().parents[2]
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=root
    )
    assert out.stdout.strip() == "[]"
