"""Diffusion inpainting backend, tested on a tiny random pipeline the test builds and saves.

The pipeline (a 9-channel inpainting UNet, a 2-level VAE, a 2-layer CLIP text encoder,
a CLIP tokenizer over a byte-level vocabulary written here, a DDIM scheduler) goes
through the same loading code as real weights: an explicit folder, ``$LFD_INPAINT_MODEL``
and a fake Hugging Face cache.
"""

from __future__ import annotations

import importlib.util
import json
import re
import shutil
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from conversion.inpaint import diffusion as dif
from lfd.errors import BackendUnavailableError, InputError

HAVE_ML = all(importlib.util.find_spec(n) for n in ("torch", "transformers", "diffusers"))
needs_ml = pytest.mark.skipif(
    not HAVE_ML, reason='torch/transformers/diffusers not installed (pip install "lfd[ml]")'
)
HF_ENV = ("HF_HUB_CACHE", "HUGGINGFACE_HUB_CACHE", "HF_HOME", "XDG_CACHE_HOME", dif.ENV_VAR)
REPO = dif.KNOWN_MODELS[0]


def _byte_level_vocab() -> dict[str, int]:
    """GPT-2/CLIP byte-to-unicode alphabet, each with and without ``</w>``, + specials."""
    printable = [*range(ord("!"), ord("~") + 1), *range(0xA1, 0xAD), *range(0xAE, 0x100)]
    chars = [chr(b) for b in printable]
    chars += [chr(256 + n) for n in range(256 - len(printable))]
    tokens = chars + [c + "</w>" for c in chars] + ["<|startoftext|>", "<|endoftext|>"]
    return {token: index for index, token in enumerate(tokens)}


def save_tiny_pipeline(folder: Path) -> Path:
    """A randomly initialised Stable-Diffusion-style inpainting pipeline (about 1 M parameters)."""
    import torch
    from diffusers import (
        AutoencoderKL,
        DDIMScheduler,
        StableDiffusionInpaintPipeline,
        UNet2DConditionModel,
    )
    from transformers import CLIPTextConfig, CLIPTextModel, CLIPTokenizer

    vocab = _byte_level_vocab()
    words = folder.parent / (folder.name + "-tokenizer-src")
    words.mkdir(parents=True)
    (words / "vocab.json").write_text(json.dumps(vocab))
    (words / "merges.txt").write_text("#version: 0.2\n")
    tokenizer = CLIPTokenizer(
        str(words / "vocab.json"), str(words / "merges.txt"), model_max_length=77
    )
    torch.manual_seed(0)
    unet = UNet2DConditionModel(
        sample_size=32,  # latents 32 x 32: native size 64 px with the 2x VAE below
        in_channels=9,  # noisy latents 4 + mask 1 + masked-image latents 4
        out_channels=4,
        block_out_channels=(32, 64),
        layers_per_block=1,
        down_block_types=("DownBlock2D", "CrossAttnDownBlock2D"),
        up_block_types=("CrossAttnUpBlock2D", "UpBlock2D"),
        cross_attention_dim=32,
        attention_head_dim=8,
    )
    vae = AutoencoderKL(
        in_channels=3,
        out_channels=3,
        block_out_channels=(32, 64),
        down_block_types=("DownEncoderBlock2D", "DownEncoderBlock2D"),
        up_block_types=("UpDecoderBlock2D", "UpDecoderBlock2D"),
        latent_channels=4,
        sample_size=64,
    )
    text_encoder = CLIPTextModel(
        CLIPTextConfig(
            vocab_size=len(vocab),
            hidden_size=32,
            intermediate_size=37,
            num_attention_heads=4,
            num_hidden_layers=2,
            projection_dim=32,
            bos_token_id=vocab["<|startoftext|>"],
            eos_token_id=vocab["<|endoftext|>"],
            pad_token_id=vocab["<|endoftext|>"],
        )
    )
    scheduler = DDIMScheduler(
        beta_start=0.00085,
        beta_end=0.012,
        beta_schedule="scaled_linear",
        clip_sample=False,
        set_alpha_to_one=False,
        steps_offset=1,
    )
    pipe = StableDiffusionInpaintPipeline(
        vae=vae,
        text_encoder=text_encoder,
        tokenizer=tokenizer,
        unet=unet,
        scheduler=scheduler,
        safety_checker=None,
        feature_extractor=None,
        requires_safety_checker=False,
    )
    pipe.save_pretrained(folder)
    return folder


@pytest.fixture(autouse=True)
def clean_env(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Path:
    for name in HF_ENV:
        monkeypatch.delenv(name, raising=False)
    cache = tmp_path / "hf-cache"
    monkeypatch.setenv("HF_HUB_CACHE", str(cache))
    return cache


@pytest.fixture(scope="module")
def tiny_pipeline(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if not HAVE_ML:
        pytest.skip('torch/transformers/diffusers not installed (pip install "lfd[ml]")')
    folder = save_tiny_pipeline(tmp_path_factory.mktemp("tiny-sd-inpaint") / "pipe")
    yield folder
    dif.clear_model_cache()


def scene(height: int, width: int, seed: int = 3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.integers(0, 256, size=(height, width, 3), dtype=np.uint8)


def box_mask(height: int, width: int, *boxes: tuple[int, int, int, int]) -> np.ndarray:
    mask = np.zeros((height, width), bool)
    for y0, y1, x0, x1 in boxes:
        mask[y0:y1, x0:x1] = True
    return mask


def assert_masked_only(before: np.ndarray, after: np.ndarray, mask: np.ndarray) -> None:
    assert after.shape == before.shape and after.dtype == np.uint8
    np.testing.assert_array_equal(after[~mask], before[~mask])
    assert (after[mask] != before[mask]).any()  # something was painted


# ----------------------------------------------------------------- model path


@needs_ml
def test_fills_the_mask_only(tiny_pipeline: Path):
    image, mask = scene(40, 48), box_mask(40, 48, (10, 22, 12, 30))
    before = image.copy()
    out = dif.inpaint_diffusion(image, mask, model=tiny_pipeline, steps=2)
    np.testing.assert_array_equal(image, before)  # the input is not written to
    assert_masked_only(image, out, mask)


@needs_ml
def test_seeded_runs_are_deterministic(tiny_pipeline: Path):
    image, mask = scene(32, 32), box_mask(32, 32, (8, 20, 8, 20))
    first = dif.inpaint_diffusion(image, mask, model=tiny_pipeline, steps=2, seed=5)
    again = dif.inpaint_diffusion(image, mask, model=tiny_pipeline, steps=2, seed=5)
    other = dif.inpaint_diffusion(image, mask, model=tiny_pipeline, steps=2, seed=6)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first[mask], other[mask])


@needs_ml
def test_prompt_runs_with_guidance(tiny_pipeline: Path):
    image, mask = scene(24, 24), box_mask(24, 24, (4, 12, 4, 12))
    plain = dif.inpaint_diffusion(image, mask, model=tiny_pipeline, steps=2)
    prompted = dif.inpaint_diffusion(image, mask, model=tiny_pipeline, steps=2, prompt="a wall")
    assert_masked_only(image, prompted, mask)
    assert not np.array_equal(plain, prompted)


@needs_ml
@pytest.mark.parametrize("shape", [(37, 45), (1, 1), (3, 77), (61, 2)])
def test_sizes_that_are_not_multiples_of_8(tiny_pipeline: Path, shape: tuple[int, int]):
    height, width = shape
    image = scene(height, width)
    mask = np.zeros(shape, bool)
    mask[height // 2, width // 2] = True  # one pixel: upscaled to half the native size
    mask[: max(1, height // 3), : max(1, width // 3)] = True
    out = dif.inpaint_diffusion(image, mask, model=tiny_pipeline, steps=1)
    assert out.shape == image.shape
    np.testing.assert_array_equal(out[~mask], image[~mask])


@needs_ml
def test_large_image_with_separate_regions(tiny_pipeline: Path):
    # The tiny model's native size is 64 px: these boxes are downscaled to it.
    image = scene(300, 520)
    mask = box_mask(300, 520, (20, 140, 30, 200), (200, 260, 400, 500))
    boxes = dif.plan_regions(mask)
    assert len(boxes) == 2
    out = dif.inpaint_diffusion(image, mask, model=tiny_pipeline, steps=1)
    assert_masked_only(image, out, mask)
    for y0, y1, x0, x1 in ((20, 140, 30, 200), (200, 260, 400, 500)):
        assert (out[y0:y1, x0:x1] != image[y0:y1, x0:x1]).any()


@needs_ml
def test_whole_image_masked(tiny_pipeline: Path):
    image = scene(50, 70)
    mask = np.ones((50, 70), bool)
    out = dif.inpaint_diffusion(image, mask, model=tiny_pipeline, steps=1)
    assert out.shape == image.shape and out.dtype == np.uint8


@needs_ml
def test_registry_hook_fills_each_view(tiny_pipeline: Path):
    """conversion.inpaint's registry calls ``inpaint(request, **options)`` by name."""
    views = np.stack([scene(24, 32, seed) for seed in range(3)])
    holes = np.zeros((3, 24, 32), bool)
    holes[:, 8:16, 10 : 10 + 6] = True
    holes[1] = False  # a view without holes
    request = SimpleNamespace(rendered=SimpleNamespace(views=views, holes=holes))
    out = dif.inpaint(request, model=tiny_pipeline, steps=1)
    assert out.shape == views.shape and out.dtype == np.uint8
    np.testing.assert_array_equal(out[~holes], views[~holes])
    assert (out[holes] != views[holes]).any()
    from conversion import inpaint as registry

    via = registry.inpaint(request, "diffusion", model=tiny_pipeline, steps=1)
    np.testing.assert_array_equal(via, out)
    with pytest.raises(InputError, match="uint8 RGB views"):
        dif.inpaint(SimpleNamespace(rendered=SimpleNamespace(views=views[..., 0], holes=holes)))


def test_empty_mask_returns_a_copy_without_a_model():
    image = scene(10, 12)
    out = dif.inpaint_diffusion(image, np.zeros((10, 12), bool), model="/no/such/model")
    np.testing.assert_array_equal(out, image)
    assert out is not image


@needs_ml
def test_env_var_names_the_pipeline(tiny_pipeline: Path, monkeypatch):
    monkeypatch.setenv(dif.ENV_VAR, str(tiny_pipeline))
    assert dif.find_inpaint_model() == tiny_pipeline
    image, mask = scene(20, 20), box_mask(20, 20, (5, 10, 5, 10))
    assert_masked_only(image, dif.inpaint_diffusion(image, mask, steps=1), mask)


@needs_ml
def test_hf_cache_layout_is_found(tiny_pipeline: Path, clean_env: Path):
    repo = clean_env / ("models--" + REPO.replace("/", "--"))
    snapshot = repo / "snapshots" / "5a4b3c2d1e0f"
    shutil.copytree(tiny_pipeline, snapshot)
    (repo / "refs").mkdir()
    (repo / "refs" / "main").write_text("5a4b3c2d1e0f")
    assert dif.find_inpaint_model() == snapshot
    assert dif.find_inpaint_model(REPO) == snapshot
    image, mask = scene(20, 20), box_mask(20, 20, (5, 10, 5, 10))
    assert_masked_only(image, dif.inpaint_diffusion(image, mask, steps=1), mask)


def test_partial_download_is_skipped(clean_env: Path):
    snapshot = clean_env / ("models--" + REPO.replace("/", "--")) / "snapshots" / "abc"
    (snapshot / "unet").mkdir(parents=True)
    (snapshot / "model_index.json").write_text("{}")
    (snapshot / "unet" / "config.json").write_text("{}")  # no weights, no vae
    assert dif.find_inpaint_model() is None


# ----------------------------------------------------------------- failures


@needs_ml
def test_missing_weights_message(clean_env: Path):
    image, mask = scene(8, 8), box_mask(8, 8, (2, 4, 2, 4))
    with pytest.raises(BackendUnavailableError) as info:
        dif.inpaint_diffusion(image, mask)
    message = str(info.value)
    assert "\n" not in message
    assert (
        f"hf download {REPO}" in message
        and "offline" in message
        and "$LFD_INPAINT_MODEL" in message
    )


@pytest.mark.parametrize("blocked", ["diffusers", "transformers", "torch"])
def test_missing_library_message(blocked: str, monkeypatch, tmp_path: Path):
    monkeypatch.setitem(sys.modules, blocked, None)
    image, mask = scene(8, 8), box_mask(8, 8, (2, 4, 2, 4))
    with pytest.raises(BackendUnavailableError) as info:
        dif.inpaint_diffusion(image, mask, model=tmp_path)
    missing = blocked if HAVE_ML else r"\w+"  # without ML, torch is the first one missing
    assert re.fullmatch(
        rf"backend 'diffusion' is unavailable: {missing} is not installed "
        r'\(pip install "lfd\[ml\]"\)',
        str(info.value),
    )


@needs_ml
def test_folders_that_are_not_pipelines(tmp_path: Path):
    image, mask = scene(8, 8), box_mask(8, 8, (2, 4, 2, 4))
    with pytest.raises(InputError, match="incomplete diffusers pipeline"):
        dif.inpaint_diffusion(image, mask, model=tmp_path)
    file = tmp_path / "model.ckpt"
    file.write_bytes(b"x")
    with pytest.raises(InputError, match="not a diffusers pipeline folder"):
        dif.inpaint_diffusion(image, mask, model=file)


@needs_ml
def test_fp16_variant_only_download_loads(tiny_pipeline: Path, tmp_path: Path):
    folder = shutil.copytree(tiny_pipeline, tmp_path / "variant")
    for part in ("unet", "vae", "text_encoder"):
        for file in (folder / part).glob("*.safetensors"):
            stem, ext = file.name.split(".", 1)
            file.rename(file.with_name(f"{stem}.fp16.{ext}"))  # what `--include *fp16*` leaves
    image, mask = scene(16, 16), box_mask(16, 16, (4, 8, 4, 8))
    assert_masked_only(image, dif.inpaint_diffusion(image, mask, model=folder, steps=1), mask)


@needs_ml
def test_corrupt_weights_are_an_input_error(tiny_pipeline: Path, tmp_path: Path):
    folder = shutil.copytree(tiny_pipeline, tmp_path / "corrupt")
    (folder / "unet" / "diffusion_pytorch_model.safetensors").write_bytes(b"\x00" * 64)
    image, mask = scene(16, 16), box_mask(16, 16, (4, 8, 4, 8))
    with pytest.raises(InputError, match="cannot load the inpainting pipeline"):
        dif.inpaint_diffusion(image, mask, model=folder)


@pytest.mark.parametrize(
    ("mask", "match"),
    [
        (np.zeros((8, 8), np.uint8), "bool"),
        (np.zeros((8, 9), bool), "shape"),
        ([[True]], "bool"),
    ],
)
def test_bad_masks(mask, match):
    with pytest.raises(InputError, match=match):
        dif.inpaint_diffusion(scene(8, 8), mask)


@pytest.mark.parametrize(
    "kwargs",
    [{"steps": 0}, {"steps": 2.0}, {"seed": -1}, {"seed": 1.5}, {"prompt": None}],
)
def test_bad_arguments(kwargs):
    with pytest.raises(InputError):
        dif.inpaint_diffusion(scene(8, 8), box_mask(8, 8, (1, 3, 1, 3)), **kwargs)


def test_bad_image():
    with pytest.raises(InputError, match="uint8"):
        dif.inpaint_diffusion(np.zeros((8, 8, 3), np.float32), np.zeros((8, 8), bool))


# ----------------------------------------------------------------- region planning


def test_regions_cover_the_mask_and_are_disjoint():
    rng = np.random.default_rng(0)
    mask = rng.random((200, 300)) > 0.999  # scattered single pixels
    mask[50:60, 10:250] = True
    boxes = dif.plan_regions(mask)
    covered = np.zeros_like(mask, dtype=int)
    for y0, y1, x0, x1 in boxes:
        covered[y0:y1, x0:x1] += 1
    assert (covered[mask] == 1).all()
    assert covered.max() == 1


def test_many_regions_become_one():
    mask = np.zeros((100, 2000), bool)
    mask[50, ::200] = True  # 10 regions, far apart
    assert len(dif.plan_regions(mask, max_regions=20)) == 10
    assert dif.plan_regions(mask) == [(50 - 32, 51 + 32, 0, 1800 + 1 + 32)]  # their union


def test_regions_of_an_empty_mask():
    assert dif.plan_regions(np.zeros((5, 5), bool)) == []
