"""The diffusers text-to-image backend, on a tiny random pipeline built here, offline.

The pipeline (a 2-level UNet, a 2x VAE, a 2-layer CLIP text encoder with a CLIP tokenizer
over a hand-made byte-level vocabulary, DDIM) is saved in diffusers format and loaded
back with ``local_files_only=True``: the same path as real weights.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from lfd.errors import BackendUnavailableError, InputError

HAVE_ML = all(importlib.util.find_spec(n) for n in ("torch", "transformers", "diffusers"))
needs_ml = pytest.mark.skipif(
    not HAVE_ML, reason='torch/transformers/diffusers not installed (pip install "lfd[ml]")'
)


def save_tiny_text_pipeline(folder: Path) -> Path:
    import json

    import torch
    from diffusers import (
        AutoencoderKL,
        DDIMScheduler,
        StableDiffusionPipeline,
        UNet2DConditionModel,
    )
    from transformers import CLIPTextConfig, CLIPTextModel, CLIPTokenizer

    from tests.conversion.test_inpaint_diffusion import _byte_level_vocab

    vocab = _byte_level_vocab()
    words = folder.parent / (folder.name + "-tokenizer-src")
    words.mkdir(parents=True)
    (words / "vocab.json").write_text(json.dumps(vocab))
    (words / "merges.txt").write_text("#version: 0.2\n")
    tokenizer = CLIPTokenizer(str(words / "vocab.json"), str(words / "merges.txt"),
                              model_max_length=77)  # fmt: skip
    torch.manual_seed(0)
    unet = UNet2DConditionModel(
        sample_size=16, in_channels=4, out_channels=4, block_out_channels=(32, 64),
        layers_per_block=1, down_block_types=("DownBlock2D", "CrossAttnDownBlock2D"),
        up_block_types=("CrossAttnUpBlock2D", "UpBlock2D"), cross_attention_dim=32,
        attention_head_dim=8,
    )  # fmt: skip
    vae = AutoencoderKL(
        in_channels=3, out_channels=3, block_out_channels=(32, 64),
        down_block_types=("DownEncoderBlock2D", "DownEncoderBlock2D"),
        up_block_types=("UpDecoderBlock2D", "UpDecoderBlock2D"), latent_channels=4,
        sample_size=32,
    )  # fmt: skip
    text_encoder = CLIPTextModel(
        CLIPTextConfig(
            vocab_size=len(vocab), hidden_size=32, intermediate_size=37,
            num_attention_heads=4, num_hidden_layers=2, projection_dim=32,
            bos_token_id=vocab["<|startoftext|>"], eos_token_id=vocab["<|endoftext|>"],
            pad_token_id=vocab["<|endoftext|>"],
        )
    )  # fmt: skip
    scheduler = DDIMScheduler(beta_start=0.00085, beta_end=0.012, beta_schedule="scaled_linear",
                              clip_sample=False, set_alpha_to_one=False, steps_offset=1)  # fmt: skip
    pipe = StableDiffusionPipeline(
        vae=vae, text_encoder=text_encoder, tokenizer=tokenizer, unet=unet, scheduler=scheduler,
        safety_checker=None, feature_extractor=None, requires_safety_checker=False,
    )  # fmt: skip
    pipe.save_pretrained(folder, safe_serialization=True)
    return folder


@pytest.fixture(scope="module")
def tiny_text_pipeline(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if not HAVE_ML:
        pytest.skip('torch/transformers/diffusers not installed (pip install "lfd[ml]")')
    from conversion import text_to_image as t2i

    folder = save_tiny_text_pipeline(tmp_path_factory.mktemp("tiny-sd") / "pipe")
    yield folder
    t2i.release_models()


@pytest.fixture(autouse=True)
def offline(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setenv("HF_HUB_CACHE", str(tmp_path / "empty-cache"))
    monkeypatch.delenv("LFD_TEXT_MODEL", raising=False)


@needs_ml
def test_prompt_to_picture_is_seeded_and_sized(tiny_text_pipeline: Path) -> None:
    from conversion.text_to_image import text_to_image

    a = text_to_image("a red barn", model=tiny_text_pipeline, width=40, height=30, steps=2)
    b = text_to_image("a red barn", model=tiny_text_pipeline, width=40, height=30, steps=2)
    c = text_to_image("a red barn", model=tiny_text_pipeline, width=40, height=30, steps=2,
                      seed=1)  # fmt: skip
    assert a.shape == (30, 40, 3) and a.dtype == np.uint8
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert a.std() > 0


@needs_ml
def test_cli_text_model_feeds_the_image_path(
    tiny_text_pipeline: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from lfd.cli import main

    out = tmp_path / "panel.png"
    code = main(["convert", "--text", "a lighthouse", "--text-model", str(tiny_text_pipeline),
                 "--depth-model", "heuristic", "--views", "8", "-o", str(out)])  # fmt: skip
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "text-to-image" in captured.err and "heuristic" in captured.out
    assert out.is_file()


def test_missing_pipeline_and_bad_prompts(tmp_path: Path) -> None:
    from conversion.text_to_image import text_to_image

    if HAVE_ML:
        with pytest.raises(BackendUnavailableError, match="--text-model"):
            text_to_image("x")
    with pytest.raises(InputError, match="empty"):
        text_to_image("  ")
    with pytest.raises(InputError, match="at most"):
        text_to_image("y" * 2000)
