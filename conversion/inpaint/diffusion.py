"""Mask-guided inpainting with a diffusers pipeline, from local weights only.

A latent-diffusion inpainting model (Rombach et al., "High-Resolution Image Synthesis
with Latent Diffusion Models", CVPR 2022, arXiv:2112.10752; the inpainting checkpoints'
UNet takes 9 input channels: 4 noisy latents, 1 mask, 4 latents of the masked image)
fills the masked pixels; every pixel outside the mask is copied back from the input,
bit for bit, so the guarantee "pixels outside the mask are never changed" holds
whatever the model does.

Loaded with :class:`diffusers.AutoPipelineForInpainting` (Stable Diffusion 1.x/2.x
inpainting, SDXL inpainting, ...), from (never the network):

1. ``model=``: a pipeline folder (``model_index.json`` + ``unet/`` + ``vae/`` ...), or a
   Hub repo id looked up in the local Hugging Face cache;
2. ``$LFD_INPAINT_MODEL``: the same, from the environment;
3. the Hugging Face cache, searching :data:`KNOWN_MODELS` in order.

Licences (model cards): ``stable-diffusion-v1-5/stable-diffusion-inpainting`` (the
former ``runwayml/...``) is CreativeML OpenRAIL-M; ``stabilityai/stable-diffusion-2-inpainting``
and ``diffusers/stable-diffusion-xl-1.0-inpainting-0.1`` are CreativeML Open RAIL++-M.
Both allow commercial use with use-based restrictions. The pipeline is loaded as saved:
a checkpoint that ships a safety checker keeps it (a flagged fill comes back black, with
an :class:`~lfd.errors.LfdWarning`).

Arbitrary and large images
--------------------------
The model runs on crops, never on the whole image unless the mask spans it:

* the mask's connected components are boxed, each box grown by a context margin of
  ``max(32 px, half its long side)`` (clipped to the image); overlapping boxes are merged,
  and more than :data:`MAX_REGIONS` boxes are merged into one;
* each box is scaled so its long side lies between half and all of the model's native
  size (``unet.config.sample_size * vae_scale_factor``: 512 px for SD 1.5/2, 1024 px for
  SDXL): small holes are upscaled (the model is poor far below its training size), big
  ones downscaled (so memory and time are bounded by the native size, whatever the
  image: a 1 x 1 px and a 10 000 x 10 000 px image cost the same per box). A box bigger
  than native is therefore filled at reduced detail;
* the scaled crop is padded (edge replication, unmasked) up to a multiple of
  ``vae_scale_factor * 2**(UNet levels - 1)`` (64 px for SD) and at least 8, run, the
  padding cropped off, the fill resized back and composited into the masked pixels only.

torch, transformers, diffusers and OpenCV are imported only inside the functions; a
missing library or missing weights raise :class:`~lfd.errors.BackendUnavailableError`
with a one-line hint. Pipelines are cached per (folder, device) for the process
(:func:`clear_model_cache` frees them). The model runs in float32 (SDXL's VAE overflows
in float16).
"""

from __future__ import annotations

import importlib
import math
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from conversion.depth.depth_anything import (
    ModelCache,
    check_rgb_image,
    import_ml,
    lookup_local_model,
    quiet_progress,
    torch_device,
)
from lfd.errors import BackendUnavailableError, InputError, LfdWarning

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray

__all__ = [
    "BACKEND",
    "ENV_VAR",
    "KNOWN_MODELS",
    "MAX_REGIONS",
    "clear_model_cache",
    "find_inpaint_model",
    "inpaint",
    "inpaint_diffusion",
    "plan_regions",
    "release_models",
]

BACKEND = "diffusion"
"""Registry name of this inpainting method."""

ENV_VAR = "LFD_INPAINT_MODEL"
"""Environment variable naming a pipeline folder or a Hub repo id in the local cache."""

KNOWN_MODELS: tuple[str, ...] = (
    "stable-diffusion-v1-5/stable-diffusion-inpainting",
    "runwayml/stable-diffusion-inpainting",
    "stabilityai/stable-diffusion-2-inpainting",
    "diffusers/stable-diffusion-xl-1.0-inpainting-0.1",
)
"""Inpainting checkpoints searched in the Hugging Face cache, smallest first."""

MAX_REGIONS = 8
"""More separate mask regions than this are filled as one box (one model run)."""

_MIN_MARGIN = 32  # px of context around each mask region, at least
_MAX_COMPONENTS = 256  # above this many mask components, skip the box merging: one box


def _weights_in(folder: Path) -> list[str]:
    if not folder.is_dir():
        return []
    return [p.name for p in folder.iterdir() if p.name.startswith("diffusion_pytorch_model")]


def _is_complete_pipeline(folder: Path) -> bool:
    return (
        (folder / "model_index.json").is_file()
        and (folder / "unet" / "config.json").is_file()
        and bool(_weights_in(folder / "unet"))
        and bool(_weights_in(folder / "vae"))
    )


def _variant(folder: Path) -> str | None:
    """``"fp16"`` where only ``diffusion_pytorch_model.fp16.*`` weights were downloaded."""
    names = _weights_in(folder / "unet")
    plain = {
        "diffusion_pytorch_model.safetensors",
        "diffusion_pytorch_model.bin",
        "diffusion_pytorch_model.safetensors.index.json",
        "diffusion_pytorch_model.bin.index.json",
    }
    if not names or plain & set(names):
        return None
    parts = names[0].split(".")
    return parts[1] if len(parts) >= 3 else None


def find_inpaint_model(model: str | os.PathLike[str] | None = None) -> Path | None:
    """Find a diffusers inpainting pipeline on this machine; never touches the network.

    Parameters
    ----------
    model
        A pipeline folder, or a Hub repo id looked up in the local Hugging Face cache.
        None: ``$LFD_INPAINT_MODEL`` (same forms), else the cache, searching
        :data:`KNOWN_MODELS` in order.

    Returns
    -------
    Path | None
        The pipeline folder, or None. Cheap: no heavy import.
    """
    return _lookup(model).path


def _lookup(model: str | os.PathLike[str] | None) -> Any:
    return lookup_local_model(
        model, env_var=ENV_VAR, default_repos=KNOWN_MODELS, is_complete=_is_complete_pipeline
    )


@dataclass(frozen=True)
class _Pipeline:
    pipe: Any  # a diffusers inpainting pipeline, float32, on its device
    native: int  # the model's training resolution, px (long side of a run)
    multiple: int  # run sizes are multiples of this, px


_PIPELINES: ModelCache[_Pipeline] = ModelCache(maxsize=2)


def release_models() -> int:
    """Drop the loaded inpainting pipelines; returns how many (frees their memory)."""
    return _PIPELINES.release()


clear_model_cache = release_models
"""Former name of :func:`release_models`."""


def _load_pipeline(folder: str, device: str) -> _Pipeline:
    return _PIPELINES.get_or_load((folder, device), lambda: _read_pipeline(folder, device))


def _read_pipeline(folder: str, device: str) -> _Pipeline:
    torch, _transformers, diffusers = import_ml(BACKEND, "torch", "transformers", "diffusers")
    path = Path(folder)
    if not path.is_dir():
        raise InputError("not a diffusers pipeline folder", path=folder)
    if not _is_complete_pipeline(path):
        raise InputError(
            "incomplete diffusers pipeline folder: needs model_index.json, unet/ and vae/ "
            "with their weights",
            path=folder,
        )
    # diffusers renamed torch_dtype to dtype (its _resolve_dtype takes either).
    pipeline_utils = importlib.import_module("diffusers.pipelines.pipeline_utils")
    dtype_key = "dtype" if hasattr(pipeline_utils, "_resolve_dtype") else "torch_dtype"
    kwargs: dict[str, Any] = {"local_files_only": True, dtype_key: torch.float32}
    variant = _variant(path)
    if variant:
        kwargs["variant"] = variant
    try:
        with quiet_progress("diffusers.utils.logging", "transformers.utils.logging"):
            pipe = diffusers.AutoPipelineForInpainting.from_pretrained(folder, **kwargs)
    except Exception as exc:  # corrupt weights, not an inpainting-capable pipeline, ...
        raise InputError(
            f"cannot load the inpainting pipeline: {type(exc).__name__}: {exc}", path=folder
        ) from exc
    pipe = pipe.to(torch.device(device))
    pipe.set_progress_bar_config(disable=True)
    scale = int(getattr(pipe, "vae_scale_factor", 8) or 8)
    unet = pipe.unet.config
    levels = len(getattr(unet, "block_out_channels", (0,)))
    multiple = math.lcm(8, scale * 2 ** max(levels - 1, 0))
    native = int(getattr(unet, "sample_size", 64) or 64) * scale
    return _Pipeline(pipe, max(native, multiple), multiple)


def plan_regions(
    mask: NDArray[np.bool_], *, max_regions: int = MAX_REGIONS
) -> list[tuple[int, int, int, int]]:
    """The boxes the model runs on: mask regions with context, disjoint.

    Parameters
    ----------
    mask : NDArray[np.bool_], shape (H, W)
        True = fill.
    max_regions
        More boxes than this are merged into one.

    Returns
    -------
    list[tuple[int, int, int, int]]
        ``(y0, y1, x0, x1)`` half-open pixel boxes, pairwise disjoint, together
        covering every True pixel of ``mask``; empty when the mask is.
    """
    import cv2
    import numpy as np

    height, width = mask.shape
    _count, _labels, stats, _centroids = cv2.connectedComponentsWithStats(
        mask.astype(np.uint8), connectivity=8
    )
    boxes: list[list[int]] = []
    for x, y, w, h, _area in stats[1:].tolist():
        margin = max(_MIN_MARGIN, max(w, h) // 2)
        boxes.append(
            [
                max(0, y - margin),
                min(height, y + h + margin),
                max(0, x - margin),
                min(width, x + w + margin),
            ]
        )
    if len(boxes) > _MAX_COMPONENTS:
        boxes = [_union(boxes)]
    merged = True
    while merged:
        merged = False
        for i in range(len(boxes)):
            for j in range(i + 1, len(boxes)):
                a, b = boxes[i], boxes[j]
                if a[0] < b[1] and b[0] < a[1] and a[2] < b[3] and b[2] < a[3]:
                    boxes[i] = _union([a, b])
                    del boxes[j]
                    merged = True
                    break
            if merged:
                break
    if len(boxes) > max_regions:
        boxes = [_union(boxes)]
    return [(b[0], b[1], b[2], b[3]) for b in sorted(boxes)]


def _union(boxes: list[list[int]]) -> list[int]:
    return [
        min(b[0] for b in boxes),
        max(b[1] for b in boxes),
        min(b[2] for b in boxes),
        max(b[3] for b in boxes),
    ]


def _check_mask(mask: Any, shape: tuple[int, int]) -> NDArray[np.bool_]:
    import numpy as np

    if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_:
        got = f"{mask.dtype} {mask.shape}" if isinstance(mask, np.ndarray) else type(mask).__name__
        raise InputError(f"mask must be a bool array of shape (H, W) (True = fill), got {got}")
    if mask.shape != shape:
        raise InputError(f"mask has shape {mask.shape}, the image is {shape}")
    return mask


def inpaint_diffusion(
    image: NDArray[np.uint8],
    mask: NDArray[np.bool_],
    *,
    model: str | os.PathLike[str] | None = None,
    steps: int = 20,
    seed: int = 0,
    prompt: str = "",
    device: str = "cpu",
) -> NDArray[np.uint8]:
    """Fill the masked pixels with a diffusion inpainting model; leave all others as they are.

    Parameters
    ----------
    image : NDArray[np.uint8], shape (H, W, 3)
        RGB, 8 bit. Any size (see the module notes on crops and scaling).
    mask : NDArray[np.bool_], shape (H, W)
        True = fill (a disocclusion).
    model
        Pipeline folder or cached Hub repo id; None searches ``$LFD_INPAINT_MODEL`` and
        then the Hugging Face cache (see :func:`find_inpaint_model`).
    steps
        Denoising steps per run (>= 1); time grows linearly with it.
    seed
        Seed of the initial noise (>= 0): the same inputs and seed give the same
        output on the same device.
    prompt
        Text guidance. Empty (the default) runs without classifier-free guidance
        (``guidance_scale=1``, half the cost); otherwise ``guidance_scale=7.5``.
    device
        torch device: ``"cpu"``, ``"cuda"``, ``"cuda:1"``, ``"mps"``.

    Returns
    -------
    NDArray[np.uint8], shape (H, W, 3)
        A new image: equal to ``image`` wherever ``mask`` is False, bit for bit. An
        all-False mask returns a copy without loading any model.

    Raises
    ------
    InputError
        Bad image, mask, steps, seed or device string; a folder that is not a
        diffusers inpainting pipeline or does not load.
    BackendUnavailableError
        torch / transformers / diffusers missing (hint: ``pip install "lfd[ml]"``),
        no weights on this machine (hint: download once, then it runs offline), or
        a device this torch cannot use.
    """
    rgb = check_rgb_image(image)
    fill = _check_mask(mask, rgb.shape[:2])
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
        raise InputError(f"steps must be an integer >= 1, got {steps!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
        raise InputError(f"seed must be an integer in [0, 2**63), got {seed!r}")
    if not isinstance(prompt, str):
        raise InputError(f"prompt must be a string, got {type(prompt).__name__}")
    out = rgb.copy()
    if not fill.any():
        return out

    torch, _transformers, _diffusers = import_ml(BACKEND, "torch", "transformers", "diffusers")
    found = _lookup(model)
    if found.path is None:
        raise BackendUnavailableError(
            BACKEND,
            reason=f"no diffusers inpainting pipeline found ({found.looked})",
            hint=(
                f"download one once with `hf download {KNOWN_MODELS[0]}` or set ${ENV_VAR} "
                "to a local pipeline folder, then it runs offline"
            ),
        )
    dev = torch_device(torch, device, BACKEND)
    loaded = _load_pipeline(str(found.path.resolve()), str(dev))

    for y0, y1, x0, x1 in plan_regions(fill):
        crop_mask = fill[y0:y1, x0:x1]
        filled = _fill_box(loaded, torch, out[y0:y1, x0:x1], crop_mask, steps, seed, prompt)
        region = out[y0:y1, x0:x1]  # a view: writes go into out
        region[crop_mask] = filled[crop_mask]
    # The guarantee, whatever happened above.
    out[~fill] = rgb[~fill]
    return out


def _fill_box(
    loaded: _Pipeline,
    torch: Any,
    crop: NDArray[np.uint8],
    crop_mask: NDArray[np.bool_],
    steps: int,
    seed: int,
    prompt: str,
) -> NDArray[np.uint8]:
    """Run the pipeline on one box; the result has the crop's size (only its mask is used)."""
    import cv2
    import numpy as np
    from PIL import Image

    height, width = crop_mask.shape
    long_side = max(height, width)
    target = min(max(long_side, loaded.native // 2), loaded.native)
    scale = target / long_side
    run_h, run_w = max(1, round(height * scale)), max(1, round(width * scale))
    if (run_h, run_w) == (height, width):
        small, small_mask = crop, crop_mask
    else:
        shrink = scale < 1
        small = cv2.resize(
            crop, (run_w, run_h), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_CUBIC
        )
        # Conservative: a run pixel is masked if any masked source pixel touches it.
        coverage = cv2.resize(
            crop_mask.astype(np.float32),
            (run_w, run_h),
            interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR,
        )
        small_mask = coverage.reshape(run_h, run_w) > 0
    small = small.reshape(run_h, run_w, 3)

    pad_h = -run_h % loaded.multiple
    pad_w = -run_w % loaded.multiple
    padded = cv2.copyMakeBorder(small, 0, pad_h, 0, pad_w, cv2.BORDER_REPLICATE)
    padded_mask = np.zeros((run_h + pad_h, run_w + pad_w), np.uint8)
    padded_mask[:run_h, :run_w][small_mask] = 255

    generator = torch.Generator(device="cpu").manual_seed(seed)
    with torch.no_grad():
        result = loaded.pipe(
            prompt=prompt,
            image=Image.fromarray(padded, "RGB"),
            mask_image=Image.fromarray(padded_mask, "L"),
            height=run_h + pad_h,
            width=run_w + pad_w,
            num_inference_steps=steps,
            guidance_scale=7.5 if prompt else 1.0,
            generator=generator,
            output_type="np",
        )
    if any(getattr(result, "nsfw_content_detected", None) or ()):
        warnings.warn(
            "the pipeline's safety checker blanked this fill (it comes back black)",
            LfdWarning,
            stacklevel=3,
        )
    images = np.asarray(result.images[0], np.float32)
    generated = np.clip(np.rint(images * 255.0), 0, 255).astype(np.uint8)[:run_h, :run_w]
    if (run_h, run_w) != (height, width):
        grow = scale < 1
        generated = cv2.resize(
            generated, (width, height), interpolation=cv2.INTER_CUBIC if grow else cv2.INTER_AREA
        ).reshape(height, width, 3)
    return np.ascontiguousarray(generated)


def inpaint(
    request: Any,
    *,
    model: str | os.PathLike[str] | None = None,
    steps: int = 20,
    seed: int = 0,
    prompt: str = "",
    device: str = "cpu",
) -> NDArray[np.uint8]:
    """Registry hook for :data:`conversion.inpaint.INPAINT_METHODS`: each view on its own.

    Every view's holes are filled by :func:`inpaint_diffusion` with the same seed, so
    neighbouring views may disagree where their holes overlap (unlike ``layered``);
    one model run per view and mask region, which on a CPU means minutes per view for
    a real Stable Diffusion model.

    Parameters
    ----------
    request : conversion.inpaint.InpaintRequest
        Uses ``request.rendered.views`` ``(N, H, W, 3)`` uint8 and
        ``request.rendered.holes`` ``(N, H, W)`` bool.
    model, steps, seed, prompt, device
        As for :func:`inpaint_diffusion`.

    Returns
    -------
    NDArray[np.uint8], shape (N, H, W, 3)
        The views with only their hole pixels changed.

    Raises
    ------
    InputError, BackendUnavailableError
        As for :func:`inpaint_diffusion`; also views that are not uint8 RGB.
    """
    import numpy as np

    views = np.asarray(request.rendered.views)
    holes = np.asarray(request.rendered.holes)
    if views.ndim != 4 or views.shape[-1] != 3 or views.dtype != np.uint8:
        raise InputError(
            f"the diffusion method fills (N, H, W, 3) uint8 RGB views, got {views.dtype} "
            f"{views.shape}"
        )
    out = views.copy()
    for index in range(views.shape[0]):
        out[index] = inpaint_diffusion(
            views[index],
            holes[index],
            model=model,
            steps=steps,
            seed=seed,
            prompt=prompt,
            device=device,
        )
    return out
