"""A picture from a text prompt with a local diffusers text-to-image pipeline.

``lfd convert --text "..." --text-model FOLDER`` makes the picture here and sends it down
the ordinary image path (depth estimation, views, fill). Without ``--text-model`` the text
becomes a typographic title card instead (:mod:`conversion.text_card`), which needs no
weights.

Weights are local only (``local_files_only=True``; nothing is downloaded): a pipeline
folder in diffusers format (``model_index.json``, ``unet/``, ``vae/``, text encoder and
tokenizer), a Hub repo id already in the Hugging Face cache, or ``$LFD_TEXT_MODEL``.

Public API
----------
- :data:`ENV_VAR`
- :func:`find_text_to_image_model` ``(model=None) -> Path | None``
- :func:`text_to_image` ``(prompt, *, model=None, width=None, height=None, steps=20,
  guidance=5.0, seed=0, device="cpu") -> NDArray[np.uint8]``
- :func:`release_models` ``() -> int``

References
----------
Latent diffusion (Rombach et al., CVPR 2022); diffusers ``AutoPipelineForText2Image``.
"""

from __future__ import annotations

import importlib
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from conversion.depth.depth_anything import (
    ModelCache,
    import_ml,
    lookup_local_model,
    quiet_progress,
    torch_device,
)

# The same folder check as the inpainting backend: a diffusers pipeline with weights.
from conversion.inpaint.diffusion import _is_complete_pipeline
from lfd.errors import BackendUnavailableError, InputError

__all__ = ["ENV_VAR", "find_text_to_image_model", "release_models", "text_to_image"]

BACKEND = "text-to-image"
ENV_VAR = "LFD_TEXT_MODEL"
"""Environment variable naming a pipeline folder or a Hub repo id in the local cache."""

MAX_PROMPT_CHARS = 1000

_PIPELINES: ModelCache[Any] = ModelCache(maxsize=1)


def find_text_to_image_model(model: str | os.PathLike[str] | None = None) -> Path | None:
    """A local text-to-image pipeline folder, or None; never touches the network."""
    return lookup_local_model(
        model, env_var=ENV_VAR, default_repos=(), is_complete=_is_complete_pipeline
    ).path


def release_models() -> int:
    """Drop the loaded pipeline; returns how many were dropped."""
    return _PIPELINES.release()


def _read_pipeline(folder: str, device: str) -> Any:
    torch, _transformers, diffusers = import_ml(BACKEND, "torch", "transformers", "diffusers")
    pipeline_utils = importlib.import_module("diffusers.pipelines.pipeline_utils")
    dtype_key = "dtype" if hasattr(pipeline_utils, "_resolve_dtype") else "torch_dtype"
    try:
        with quiet_progress("diffusers.utils.logging", "transformers.utils.logging"):
            pipe = diffusers.AutoPipelineForText2Image.from_pretrained(
                folder, local_files_only=True, **{dtype_key: torch.float32}
            )
    except Exception as exc:  # corrupt weights, not a text-to-image pipeline, ...
        raise InputError(
            f"cannot load the text-to-image pipeline: {type(exc).__name__}: {exc}", path=folder
        ) from exc
    pipe = pipe.to(torch_device(torch, device, BACKEND))
    pipe.set_progress_bar_config(disable=True)
    return pipe


def text_to_image(
    prompt: str,
    *,
    model: str | os.PathLike[str] | None = None,
    width: int | None = None,
    height: int | None = None,
    steps: int = 20,
    guidance: float = 5.0,
    seed: int = 0,
    device: str = "cpu",
) -> NDArray[np.uint8]:
    """Generate a picture from a prompt.

    Parameters
    ----------
    prompt
        What to show.
    model
        Pipeline folder or cached repo id; None: ``$LFD_TEXT_MODEL``.
    width, height
        Output size, pixels; None: the pipeline's native size (its UNet's sample size
        times the VAE's scale: 512 for Stable Diffusion 1.5). It runs at the next
        multiples of its latent grid and the result is resized to exactly this size.
    steps, guidance, seed
        Denoising steps, classifier-free guidance scale, random seed (same seed, same
        picture on the same machine).
    device
        A torch device string.

    Returns
    -------
    NDArray[np.uint8]
        ``(height, width, 3)`` RGB.

    Raises
    ------
    BackendUnavailableError
        torch/diffusers missing, or no pipeline on this machine (the hint says how to
        name one).
    InputError
        Empty or overlong prompt, bad sizes or steps, a folder that does not load.
    """
    text = " ".join(prompt.split())
    if not text:
        raise InputError("the prompt is empty")
    if len(text) > MAX_PROMPT_CHARS:
        raise InputError(f"the prompt has {len(text)} characters (at most {MAX_PROMPT_CHARS})")
    lookup = lookup_local_model(
        model, env_var=ENV_VAR, default_repos=(), is_complete=_is_complete_pipeline
    )
    if lookup.path is None:
        raise BackendUnavailableError(
            BACKEND,
            hint=f"give --text-model FOLDER (a diffusers pipeline) or set ${ENV_VAR}",
            reason=f"no local text-to-image pipeline ({lookup.looked})",
        )
    folder = str(lookup.path)
    pipe = _PIPELINES.get_or_load((folder, device), lambda: _read_pipeline(folder, device))
    torch = importlib.import_module("torch")
    scale = int(getattr(pipe, "vae_scale_factor", 8) or 8)
    levels = len(getattr(pipe.unet.config, "block_out_channels", (0,)))
    multiple = math.lcm(8, scale * 2 ** max(levels - 1, 0))
    native = int(getattr(pipe.unet.config, "sample_size", 64) or 64) * scale
    width, height = width or native, height or native
    if not (16 <= width <= 2048 and 16 <= height <= 2048) or not 1 <= steps <= 200:
        raise InputError(f"size {width}x{height} (16..2048) or steps {steps} (1..200) out of range")
    run_w, run_h = (multiple * math.ceil(v / multiple) for v in (width, height))
    generator = torch.Generator(device="cpu").manual_seed(int(seed))
    with torch.inference_mode():
        result = pipe(
            prompt=text,
            width=run_w,
            height=run_h,
            num_inference_steps=int(steps),
            guidance_scale=float(guidance),
            generator=generator,
            output_type="np",
        )
    image = np.asarray(result.images[0], dtype=np.float32)
    rgb = np.clip(np.rint(np.nan_to_num(image) * 255.0), 0, 255).astype(np.uint8)
    if rgb.shape[:2] != (height, width):
        import cv2

        rgb = cv2.resize(rgb, (width, height), interpolation=cv2.INTER_AREA)
    return rgb
