"""Video Depth Anything (Small) in torch, with local safetensors weights and 32-frame windows.

Video Depth Anything (S. Chen et al., "Video Depth Anything: Consistent Depth Estimation
for Super-Long Videos", CVPR 2025, arXiv:2501.12375; code and checkpoints
https://github.com/DepthAnything/Video-Depth-Anything) is Depth Anything V2 with a
*spatiotemporal head*: the DINOv2 ViT encoder runs on every frame, and the DPT head's
feature fusion gets four temporal attention modules (self-attention along the frame axis
at every spatial position: on the two coarsest reassembled feature maps and after the two
coarsest fusion stages). The network sees 32 frames at once; longer videos are cut into
windows that overlap, and each window's relative depth is mapped onto the previous one by
a least-squares scale and shift on the overlap (the paper's §3.3).

This module is written from the paper and from reading the repository's architecture
(no code copied). Its module names are our own; :func:`official_to_lfd_key` and
:func:`lfd_to_official_key` map them to the official checkpoint's key names (the table
:data:`KEY_MAPPING`), so the official state dict loads with no missing or unexpected key.

Licence: **only the Small model is Apache-2.0**; Base and Large are CC-BY-NC-4.0 (the
repository README, "LICENSE"). A model with a wider encoder loads with an
:class:`~lfd.errors.LfdWarning`.

Getting the weights (once; lfd never downloads at run time and never unpickles user data
at run time): the official checkpoint is a pickle (``video_depth_anything_vits.pth``,
from ``huggingface.co/depth-anything/Video-Depth-Anything-Small``); convert it once::

    python -m conversion.depth.video_depth_anything --convert video_depth_anything_vits.pth

which reads it with ``torch.load(weights_only=True)`` (torch's restricted unpickler:
tensors and plain containers only) and writes ``config.json`` + ``model.safetensors``
into :func:`default_model_dir` (or ``--out FOLDER``). The backend then looks, in order,
at ``model=``, ``$LFD_VIDEO_DEPTH_MODEL``, and :func:`default_model_dir`.

Windows (:class:`VideoDepthStream`, :func:`estimate_window`): 32 frames, the last 10 of
each window are the first 10 of the next (a plain overlap of real frames; the official
inference instead refills the overlap with 10 *key frames* of the previous window, a
longer context we do not model). The new window's raw output is fitted to the already
stitched depth of the overlap frames by least squares (``scale·new + shift``), then the
overlap is cross-faded linearly from the old to the new values, so the seam is
continuous. A shorter last window is padded by repeating its last frame, as the official
inference pads. Output is relative inverse depth (larger = nearer, white = near), like
the Depth Anything V2 backend.

Preprocessing is Depth Anything V2's (see :mod:`conversion.depth.depth_anything`): RGB/255,
OpenCV bicubic resize so that both sides are at least ``input_size`` (518) and multiples
of 14, ImageNet mean/std; where the aspect ratio exceeds 16:9 the input size is lowered
by the ratio, as the official inference does; the prediction is resized back bilinearly
(``align_corners=True``).

Public API
----------
- :data:`BACKEND`, :data:`ENV_VAR`, :data:`WINDOW`, :data:`OVERLAP`, :data:`INPUT_SIZE`,
  :data:`KEY_MAPPING`
- :class:`VideoDepthAnythingConfig`, :func:`build_model` ``(config) -> torch.nn.Module``
- :func:`official_to_lfd_key`, :func:`lfd_to_official_key`
- :func:`convert_checkpoint` ``(pth, out_dir=None) -> Path``
- :func:`random_model` ``(config=None, seed=0)``, :func:`save_model` ``(model, folder) -> Path``
  (random weights for tests and the benchmark)
- :func:`find_model` ``(model=None) -> Path | None``, :func:`default_model_dir`
- :class:`VideoDepthStream` (``push(frame) -> list[DepthEstimate]``, ``flush()``)
- :func:`estimate_window` ``(frames, **options) -> list[DepthEstimate]``
- registry hooks: :func:`estimate` ``(image, **options)``, :func:`is_available`,
  :func:`open_stream` ``(**options) -> VideoDepthStream``
- :func:`fit_scale_shift_ls` ``(source, target) -> (scale, shift)``

References
----------
S. Chen, H. Guo, S. Zhu, F. Zhang, Z. Huang, J. Feng, B. Kang, "Video Depth Anything:
Consistent Depth Estimation for Super-Long Videos", CVPR 2025, arXiv:2501.12375.
L. Yang et al., "Depth Anything V2", NeurIPS 2024, arXiv:2406.09414. M. Oquab et al.,
"DINOv2: Learning Robust Visual Features without Supervision", TMLR 2024 (the encoder,
LayerScale, position-embedding interpolation with a 0.1 offset). R. Ranftl et al.,
"Vision Transformers for Dense Prediction", ICCV 2021 (the DPT head). N. Shazeer, "GLU
Variants Improve Transformer", arXiv:2002.05202 (the GEGLU feed-forward).
"""

from __future__ import annotations

import io
import json
import math
import os
import re
import sys
import warnings
from collections import deque
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from conversion.depth.depth_anything import (
    ModelCache,
    check_rgb_image,
    import_ml,
    network_size,
    torch_device,
)
from conversion.depth.estimate import DepthEstimate
from lfd.errors import BackendUnavailableError, InputError, LfdError, LfdWarning

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray

__all__ = [
    "BACKEND",
    "ENV_VAR",
    "INPUT_SIZE",
    "KEY_MAPPING",
    "OVERLAP",
    "WINDOW",
    "VideoDepthAnythingConfig",
    "VideoDepthStream",
    "build_model",
    "convert_checkpoint",
    "default_model_dir",
    "estimate",
    "estimate_window",
    "find_model",
    "fit_scale_shift_ls",
    "is_available",
    "lfd_to_official_key",
    "official_to_lfd_key",
    "open_stream",
    "random_model",
    "release_models",
    "save_model",
]

BACKEND = "video-depth-anything-small"
"""Registry name of this backend (``DepthEstimate.backend``)."""

ENV_VAR = "LFD_VIDEO_DEPTH_MODEL"
"""Environment variable naming the converted model folder."""

MODEL_TYPE = "video_depth_anything"
"""``config.json`` ``model_type`` of a converted model."""

WINDOW = 32
"""Frames the network sees at once (the official ``INFER_LEN``; its temporal position
embedding has 32 entries)."""

OVERLAP = 10
"""Frames shared by consecutive windows (the official ``OVERLAP``)."""

INPUT_SIZE = 518
"""Default short side of the network input, pixels (the official default)."""

_PATCH = 14
_MAX_CHECKPOINT_BYTES = 4 << 30  # the Large checkpoint is ~1.5 GB; Small ~110 MB
_INSTALL_HINT = 'pip install "lfd[ml]"'
_IMAGENET_MEAN = (0.485, 0.456, 0.406)
_IMAGENET_STD = (0.229, 0.224, 0.225)
# DINOv2 width -> licence of the official Video Depth Anything weights of that size.
_LICENCE_BY_WIDTH = {384: "Apache-2.0", 768: "CC-BY-NC-4.0", 1024: "CC-BY-NC-4.0"}


# --------------------------------------------------------------------------- config


@dataclass(frozen=True)
class VideoDepthAnythingConfig:
    """Architecture of a Video Depth Anything model (``config.json``).

    The defaults are the Small model (ViT-S/14 encoder, 24.8 M + 3.6 M head parameters:
    28.4 M in all, repository README).

    Attributes
    ----------
    hidden_size, num_layers, num_heads, mlp_size
        Encoder width, depth, attention heads and MLP width (ViT-S: 384, 12, 6, 1536).
    patch_size
        Pixels per patch side (14).
    position_grid
        Side of the square grid the position embedding was trained on (518 / 14 = 37).
    taken_layers
        Encoder layers (0-based) whose outputs feed the head (ViT-S: 2, 5, 8, 11).
    features
        Width of the head's fusion path (Small: 64).
    head_channels
        Widths of the four reassembled feature maps (Small: 48, 96, 192, 384).
    temporal_heads, temporal_norm_groups, temporal_length
        Attention heads, GroupNorm groups and position-embedding length of the temporal
        modules (8, 32, 32).
    licence
        Licence of the weights, as the converter recorded it.
    """

    hidden_size: int = 384
    num_layers: int = 12
    num_heads: int = 6
    mlp_size: int = 1536
    patch_size: int = _PATCH
    position_grid: int = 37
    taken_layers: tuple[int, ...] = (2, 5, 8, 11)
    features: int = 64
    head_channels: tuple[int, ...] = (48, 96, 192, 384)
    temporal_heads: int = 8
    temporal_norm_groups: int = 32
    temporal_length: int = WINDOW
    licence: str = "Apache-2.0"
    model_type: str = field(default=MODEL_TYPE)

    def __post_init__(self) -> None:
        positive = (
            "hidden_size",
            "num_layers",
            "num_heads",
            "mlp_size",
            "patch_size",
            "position_grid",
            "features",
            "temporal_heads",
            "temporal_norm_groups",
            "temporal_length",
        )
        for name in positive:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not 0 < value <= 1 << 16:
                raise InputError(f"config.json: {name} must be a positive integer, not {value!r}")
        if self.model_type != MODEL_TYPE:
            raise InputError(f"config.json: model_type must be {MODEL_TYPE!r}")
        if len(self.taken_layers) != 4 or len(self.head_channels) != 4:
            raise InputError("config.json: taken_layers and head_channels need 4 entries each")
        if not all(0 <= layer < self.num_layers for layer in self.taken_layers) or list(
            self.taken_layers
        ) != sorted(set(self.taken_layers)):
            raise InputError(
                f"config.json: taken_layers must be 4 increasing layers in 0..{self.num_layers - 1}"
            )
        if self.hidden_size % self.num_heads:
            raise InputError("config.json: hidden_size must be a multiple of num_heads")
        for channels in (self.head_channels[2], self.head_channels[3], self.features):
            if channels % self.temporal_heads or channels % self.temporal_norm_groups:
                raise InputError(
                    "config.json: the temporal modules' widths must be multiples of "
                    "temporal_heads and temporal_norm_groups"
                )

    @classmethod
    def from_json(
        cls, data: dict[str, Any], *, path: str | None = None
    ) -> VideoDepthAnythingConfig:
        """A config from a parsed ``config.json``; InputError naming what is wrong."""
        kind = data.get("model_type")
        if kind != MODEL_TYPE:
            hint = (
                " (a Depth Anything V2 model: use the depth-anything-v2 backend)"
                if kind == "depth_anything"
                else ""
            )
            raise InputError(
                f"not a Video Depth Anything model (config.json model_type is {kind!r}, "
                f"expected {MODEL_TYPE!r}){hint}",
                path=path,
            )
        known = {name for name in cls.__dataclass_fields__}
        unknown = sorted(set(data) - known)
        if unknown:
            raise InputError(f"config.json: unknown fields {', '.join(unknown)}", path=path)
        values = dict(data)
        for name in ("taken_layers", "head_channels"):
            if name in values:
                if not isinstance(values[name], list):
                    raise InputError(f"config.json: {name} must be a list", path=path)
                values[name] = tuple(values[name])
        try:
            return cls(**values)
        except InputError as error:
            raise InputError(str(error), path=path) from None
        except TypeError as error:
            raise InputError(f"config.json: {error}", path=path) from None

    @classmethod
    def tiny(cls) -> VideoDepthAnythingConfig:
        """A few-hundred-thousand-parameter architecture for tests and smoke runs.

        Every part of the Small model is there (4 encoder layers of width 32, a 32-wide
        head with its four temporal modules), so random weights of it exercise the whole
        code path in milliseconds. Not a trained model.
        """
        return cls(
            hidden_size=32,
            num_layers=4,
            num_heads=1,
            mlp_size=64,
            position_grid=4,
            taken_layers=(0, 1, 2, 3),
            features=32,
            head_channels=(8, 16, 32, 32),
        )

    def to_json(self) -> dict[str, Any]:
        """The ``config.json`` content."""
        data = asdict(self)
        data["taken_layers"] = list(self.taken_layers)
        data["head_channels"] = list(self.head_channels)
        return data


# --------------------------------------------------------------------------- key mapping

#: Official checkpoint key -> our key, one row per module. ``<n>``, ``<m>``, ``<k>`` stand
#: for numbers and ``<qkv>`` for ``q``, ``k`` or ``v``; a row ending in ``.`` is a prefix
#: (the parameter name, ``weight`` or ``bias``, follows unchanged), any other row a whole
#: key. ``pretrained.*`` is the DINOv2 encoder, ``head.*`` the temporal DPT head (the
#: official ``refinenet1..4`` / ``layer1_rn..4`` keep their numbers in our 1-based lists).
KEY_MAPPING: tuple[tuple[str, str], ...] = (
    ("pretrained.patch_embed.proj.", "encoder.patch_embedding."),
    ("pretrained.cls_token", "encoder.class_token"),
    ("pretrained.pos_embed", "encoder.position_embedding"),
    ("pretrained.mask_token", "encoder.mask_token"),
    ("pretrained.norm.", "encoder.final_norm."),
    ("pretrained.blocks.<n>.norm1.", "encoder.layers.<n>.attention_norm."),
    ("pretrained.blocks.<n>.attn.qkv.", "encoder.layers.<n>.attention.qkv."),
    ("pretrained.blocks.<n>.attn.proj.", "encoder.layers.<n>.attention.output."),
    ("pretrained.blocks.<n>.ls1.gamma", "encoder.layers.<n>.attention_scale"),
    ("pretrained.blocks.<n>.norm2.", "encoder.layers.<n>.mlp_norm."),
    ("pretrained.blocks.<n>.mlp.fc1.", "encoder.layers.<n>.mlp.hidden."),
    ("pretrained.blocks.<n>.mlp.fc2.", "encoder.layers.<n>.mlp.output."),
    ("pretrained.blocks.<n>.ls2.gamma", "encoder.layers.<n>.mlp_scale"),
    ("head.projects.<n>.", "head.project.<n>."),
    ("head.resize_layers.<n>.", "head.resample.<n>."),
    ("head.scratch.layer<n>_rn.", "head.reduce.<n>."),
    ("head.scratch.refinenet<n>.resConfUnit1.", "head.fusion.<n>.skip_unit."),
    ("head.scratch.refinenet<n>.resConfUnit2.", "head.fusion.<n>.unit."),
    ("head.scratch.refinenet<n>.out_conv.", "head.fusion.<n>.output."),
    ("head.scratch.output_conv1.", "head.output_reduce."),
    ("head.scratch.output_conv2.0.", "head.output_hidden."),
    ("head.scratch.output_conv2.2.", "head.output_depth."),
    ("head.motion_modules.<n>.temporal_transformer.norm.", "head.temporal.<n>.group_norm."),
    ("head.motion_modules.<n>.temporal_transformer.proj_in.", "head.temporal.<n>.input."),
    ("head.motion_modules.<n>.temporal_transformer.proj_out.", "head.temporal.<n>.output."),
    (
        "head.motion_modules.<n>.temporal_transformer.transformer_blocks.<m>."
        "attention_blocks.<k>.to_<qkv>.",
        "head.temporal.<n>.blocks.<m>.attentions.<k>.<qkv>.",
    ),
    (
        "head.motion_modules.<n>.temporal_transformer.transformer_blocks.<m>."
        "attention_blocks.<k>.to_out.0.",
        "head.temporal.<n>.blocks.<m>.attentions.<k>.output.",
    ),
    (
        "head.motion_modules.<n>.temporal_transformer.transformer_blocks.<m>."
        "attention_blocks.<k>.pos_encoder.pe",
        "head.temporal.<n>.blocks.<m>.attentions.<k>.frame_positions",
    ),
    (
        "head.motion_modules.<n>.temporal_transformer.transformer_blocks.<m>.norms.<k>.",
        "head.temporal.<n>.blocks.<m>.attention_norms.<k>.",
    ),
    (
        "head.motion_modules.<n>.temporal_transformer.transformer_blocks.<m>.ff.net.0.proj.",
        "head.temporal.<n>.blocks.<m>.feed_forward.gated_input.",
    ),
    (
        "head.motion_modules.<n>.temporal_transformer.transformer_blocks.<m>.ff.net.2.",
        "head.temporal.<n>.blocks.<m>.feed_forward.output.",
    ),
    (
        "head.motion_modules.<n>.temporal_transformer.transformer_blocks.<m>.ff_norm.",
        "head.temporal.<n>.blocks.<m>.feed_forward_norm.",
    ),
)

_PLACEHOLDERS = {"<n>": r"(?P<n>\d+)", "<m>": r"(?P<m>\d+)", "<k>": r"(?P<k>\d+)"}
_PLACEHOLDERS["<qkv>"] = "(?P<qkv>[qkv])"


def _compile(source: str, target: str) -> tuple[re.Pattern[str], str]:
    """A row of the table as a regex on ``source`` names and a replacement template."""
    pattern = re.escape(source)
    replacement = target
    for placeholder, group in _PLACEHOLDERS.items():
        pattern = pattern.replace(re.escape(placeholder), group)
        replacement = replacement.replace(placeholder, rf"\g<{placeholder[1:-1]}>")
    return re.compile("^" + pattern + ("" if source.endswith(".") else "$")), replacement


_FORWARD_RULES = tuple(_compile(official, ours) for official, ours in KEY_MAPPING)
_REVERSE_RULES = tuple(_compile(ours, official) for official, ours in KEY_MAPPING)


def _map_key(key: str, rules: tuple[tuple[re.Pattern[str], str], ...]) -> str | None:
    for pattern, target in rules:
        if pattern.search(key):
            return pattern.sub(target, key, count=1)
    return None


def official_to_lfd_key(key: str) -> str | None:
    """Our name for an official checkpoint key, or None when the table has no rule for it."""
    return _map_key(key, _FORWARD_RULES)


def lfd_to_official_key(key: str) -> str | None:
    """The official checkpoint's name for one of our keys (the inverse of the table)."""
    return _map_key(key, _REVERSE_RULES)


# --------------------------------------------------------------------------- the model


def build_model(config: VideoDepthAnythingConfig) -> Any:
    """The network for ``config``, randomly initialised, in eval mode (float32, CPU).

    Input ``(B, T, 3, H, W)`` float32 normalised RGB with ``H, W`` multiples of the
    patch size and ``T <= config.temporal_length``; output ``(B, T, H, W)`` float32
    relative inverse depth (non-negative).

    Raises
    ------
    BackendUnavailableError
        torch is not installed.
    """
    (torch,) = import_ml(BACKEND, "torch")
    return _network_classes(torch)(config).eval()


_CLASSES: dict[str, Any] = {}


def _network_classes(torch: Any) -> Any:
    """Define the torch modules on first use (so importing this module stays light)."""
    if "model" in _CLASSES:
        return _CLASSES["model"]
    nn = torch.nn
    functional = torch.nn.functional

    class EncoderAttention(nn.Module):
        def __init__(self, width: int, heads: int) -> None:
            super().__init__()
            self.heads = heads
            self.qkv = nn.Linear(width, 3 * width)
            self.output = nn.Linear(width, width)

        def forward(self, x: Any) -> Any:
            batch, tokens, width = x.shape
            qkv = self.qkv(x).reshape(batch, tokens, 3, self.heads, width // self.heads)
            query, key, value = qkv.permute(2, 0, 3, 1, 4)
            attended = functional.scaled_dot_product_attention(query, key, value)
            return self.output(attended.transpose(1, 2).reshape(batch, tokens, width))

    class EncoderMlp(nn.Module):
        def __init__(self, width: int, hidden: int) -> None:
            super().__init__()
            self.hidden = nn.Linear(width, hidden)
            self.output = nn.Linear(hidden, width)

        def forward(self, x: Any) -> Any:
            return self.output(functional.gelu(self.hidden(x)))

    class EncoderLayer(nn.Module):
        # Pre-norm transformer layer with LayerScale (DINOv2: x + γ·f(norm(x))).
        def __init__(self, config: VideoDepthAnythingConfig) -> None:
            super().__init__()
            width = config.hidden_size
            self.attention_norm = nn.LayerNorm(width, eps=1e-6)
            self.attention = EncoderAttention(width, config.num_heads)
            self.attention_scale = nn.Parameter(torch.ones(width))
            self.mlp_norm = nn.LayerNorm(width, eps=1e-6)
            self.mlp = EncoderMlp(width, config.mlp_size)
            self.mlp_scale = nn.Parameter(torch.ones(width))

        def forward(self, x: Any) -> Any:
            x = x + self.attention_scale * self.attention(self.attention_norm(x))
            return x + self.mlp_scale * self.mlp(self.mlp_norm(x))

    class Encoder(nn.Module):
        def __init__(self, config: VideoDepthAnythingConfig) -> None:
            super().__init__()
            width, patch = config.hidden_size, config.patch_size
            self.patch = patch
            self.grid = config.position_grid
            self.patch_embedding = nn.Conv2d(3, width, kernel_size=patch, stride=patch)
            self.class_token = nn.Parameter(torch.zeros(1, 1, width))
            self.position_embedding = nn.Parameter(torch.zeros(1, 1 + self.grid**2, width))
            # Used only when DINOv2 was trained (masked patches); kept so the official
            # state dict loads strictly.
            self.mask_token = nn.Parameter(torch.zeros(1, width))
            self.layers = nn.ModuleList(EncoderLayer(config) for _ in range(config.num_layers))
            self.final_norm = nn.LayerNorm(width, eps=1e-6)
            self.taken = tuple(config.taken_layers)

        def positions(self, rows: int, columns: int) -> Any:
            embedding = self.position_embedding.float()
            if rows == columns == self.grid:
                return embedding
            width = embedding.shape[-1]
            grid = embedding[:, 1:].reshape(1, self.grid, self.grid, width).permute(0, 3, 1, 2)
            # DINOv2 interpolates with a scale factor whose target is offset by 0.1 patch
            # (facebookresearch/dino issue 8: avoids a floor() landing one short).
            scale = ((rows + 0.1) / self.grid, (columns + 0.1) / self.grid)
            grid = functional.interpolate(grid, scale_factor=scale, mode="bicubic")
            grid = grid.permute(0, 2, 3, 1).reshape(1, rows * columns, width)
            return torch.cat([embedding[:, :1], grid], dim=1)

        def forward(self, pixels: Any) -> list[Any]:
            rows, columns = pixels.shape[-2] // self.patch, pixels.shape[-1] // self.patch
            x = self.patch_embedding(pixels).flatten(2).transpose(1, 2)
            x = torch.cat([self.class_token.expand(x.shape[0], -1, -1), x], dim=1)
            x = x + self.positions(rows, columns).to(x.dtype)
            taken = []
            for index, layer in enumerate(self.layers):
                x = layer(x)
                if index in self.taken:
                    taken.append(self.final_norm(x)[:, 1:])  # patch tokens, class token off
            return taken

    class ResidualUnit(nn.Module):
        def __init__(self, width: int) -> None:
            super().__init__()
            self.conv1 = nn.Conv2d(width, width, 3, padding=1)
            self.conv2 = nn.Conv2d(width, width, 3, padding=1)

        def forward(self, x: Any) -> Any:
            return x + self.conv2(functional.relu(self.conv1(functional.relu(x))))

    class Fusion(nn.Module):
        # RefineNet-style fusion (DPT): add the skip, refine, upsample, 1x1 conv.
        def __init__(self, width: int) -> None:
            super().__init__()
            self.skip_unit = ResidualUnit(width)
            self.unit = ResidualUnit(width)
            self.output = nn.Conv2d(width, width, 1)

        def forward(self, x: Any, skip: Any = None, size: Any = None) -> Any:
            if skip is not None:
                x = x + self.skip_unit(skip)
            x = self.unit(x)
            if size is None:
                x = functional.interpolate(x, scale_factor=2, mode="bilinear", align_corners=True)
            else:
                x = functional.interpolate(x, size=size, mode="bilinear", align_corners=True)
            return self.output(x)

    class FrameAttention(nn.Module):
        # Self-attention along the frame axis; a fixed sinusoidal frame position is added
        # to the queries' and keys' input (the official "ape" position embedding).
        def __init__(self, width: int, heads: int, length: int) -> None:
            super().__init__()
            self.heads = heads
            self.q = nn.Linear(width, width, bias=False)
            self.k = nn.Linear(width, width, bias=False)
            self.v = nn.Linear(width, width, bias=False)
            self.output = nn.Linear(width, width)
            position = torch.arange(length, dtype=torch.float32)[:, None]
            rate = torch.exp(torch.arange(0, width, 2).float() * (-math.log(10000.0) / width))
            table = torch.zeros(1, length, width)
            table[0, :, 0::2] = torch.sin(position * rate)
            table[0, :, 1::2] = torch.cos(position * rate)
            self.register_buffer("frame_positions", table)

        def forward(self, x: Any) -> Any:  # (sequences, frames, width)
            sequences, frames, width = x.shape
            x = x + self.frame_positions[:, :frames].to(x.dtype)

            def split(t: Any) -> Any:
                return t.reshape(sequences, frames, self.heads, -1).transpose(1, 2)

            attended = functional.scaled_dot_product_attention(
                split(self.q(x)), split(self.k(x)), split(self.v(x))
            )
            return self.output(attended.transpose(1, 2).reshape(sequences, frames, width))

    class GatedFeedForward(nn.Module):
        def __init__(self, width: int) -> None:
            super().__init__()
            self.gated_input = nn.Linear(width, 8 * width)  # value and gate, 4x wide each
            self.output = nn.Linear(4 * width, width)

        def forward(self, x: Any) -> Any:
            value, gate = self.gated_input(x).chunk(2, dim=-1)
            return self.output(value * functional.gelu(gate))

    class TemporalBlock(nn.Module):
        def __init__(self, width: int, heads: int, length: int) -> None:
            super().__init__()
            self.attention_norms = nn.ModuleList(nn.LayerNorm(width) for _ in range(2))
            self.attentions = nn.ModuleList(FrameAttention(width, heads, length) for _ in range(2))
            self.feed_forward_norm = nn.LayerNorm(width)
            self.feed_forward = GatedFeedForward(width)

        def forward(self, x: Any, frames: int) -> Any:  # (B·T, N, C)
            batch_frames, tokens, width = x.shape
            batch = batch_frames // frames
            for norm, attention in zip(self.attention_norms, self.attentions, strict=True):
                along_time = (
                    norm(x)
                    .reshape(batch, frames, tokens, width)
                    .transpose(1, 2)
                    .reshape(batch * tokens, frames, width)
                )
                attended = attention(along_time).reshape(batch, tokens, frames, width)
                x = x + attended.transpose(1, 2).reshape(batch_frames, tokens, width)
            return x + self.feed_forward(self.feed_forward_norm(x))

    class TemporalModule(nn.Module):
        # GroupNorm, per-position linear in, temporal block, linear out, residual.
        def __init__(self, width: int, config: VideoDepthAnythingConfig) -> None:
            super().__init__()
            self.group_norm = nn.GroupNorm(config.temporal_norm_groups, width, eps=1e-6)
            self.input = nn.Linear(width, width)
            self.blocks = nn.ModuleList(
                [TemporalBlock(width, config.temporal_heads, config.temporal_length)]
            )
            self.output = nn.Linear(width, width)

        def forward(self, x: Any, frames: int) -> Any:  # (B·T, C, h, w)
            batch_frames, width, rows, columns = x.shape
            hidden = self.group_norm(x).permute(0, 2, 3, 1).reshape(batch_frames, -1, width)
            hidden = self.input(hidden)
            for block in self.blocks:
                hidden = block(hidden, frames)
            hidden = self.output(hidden).reshape(batch_frames, rows, columns, width)
            return x + hidden.permute(0, 3, 1, 2)

    class TemporalHead(nn.Module):
        def __init__(self, config: VideoDepthAnythingConfig) -> None:
            super().__init__()
            width, channels, features = config.hidden_size, config.head_channels, config.features
            self.patch = config.patch_size
            self.project = nn.ModuleList(nn.Conv2d(width, c, 1) for c in channels)
            self.resample = nn.ModuleList(
                [
                    nn.ConvTranspose2d(channels[0], channels[0], 4, stride=4),
                    nn.ConvTranspose2d(channels[1], channels[1], 2, stride=2),
                    nn.Identity(),
                    nn.Conv2d(channels[3], channels[3], 3, stride=2, padding=1),
                ]
            )
            # Indexed 1..4 like the four DPT stages (index 0 unused) so the table reads 1:1.
            self.reduce = nn.ModuleList(
                [nn.Identity()]
                + [nn.Conv2d(c, features, 3, padding=1, bias=False) for c in channels]
            )
            self.fusion = nn.ModuleList([nn.Identity()] + [Fusion(features) for _ in range(4)])
            self.temporal = nn.ModuleList(
                TemporalModule(c, config) for c in (channels[2], channels[3], features, features)
            )
            self.output_reduce = nn.Conv2d(features, features // 2, 3, padding=1)
            self.output_hidden = nn.Conv2d(features // 2, 32, 3, padding=1)
            self.output_depth = nn.Conv2d(32, 1, 1)

        def forward(self, tokens: list[Any], rows: int, columns: int, frames: int) -> Any:
            maps = []
            for index, x in enumerate(tokens):
                x = x.transpose(1, 2).reshape(x.shape[0], x.shape[-1], rows, columns)
                maps.append(self.resample[index](self.project[index](x)))
            layer1, layer2, layer3, layer4 = maps
            layer3 = self.temporal[0](layer3, frames)
            layer4 = self.temporal[1](layer4, frames)
            reduced1, reduced2 = self.reduce[1](layer1), self.reduce[2](layer2)
            reduced3, reduced4 = self.reduce[3](layer3), self.reduce[4](layer4)
            path4 = self.fusion[4](reduced4, size=reduced3.shape[2:])
            path4 = self.temporal[2](path4, frames)
            path3 = self.fusion[3](path4, reduced3, size=reduced2.shape[2:])
            path3 = self.temporal[3](path3, frames)
            # The two finest stages are per frame: run them a few frames at a time, which
            # bounds their memory (they are the largest maps) without changing the result.
            outputs = []
            for start in range(0, path3.shape[0], 4):
                part = slice(start, start + 4)
                path2 = self.fusion[2](path3[part], reduced2[part], size=reduced1.shape[2:])
                path1 = self.fusion[1](path2, reduced1[part])
                out = self.output_reduce(path1)
                out = functional.interpolate(
                    out,
                    (rows * self.patch, columns * self.patch),
                    mode="bilinear",
                    align_corners=True,
                )
                out = functional.relu(self.output_hidden(out))
                outputs.append(functional.relu(self.output_depth(out)))
            return torch.cat(outputs, dim=0)

    class VideoDepthAnything(nn.Module):
        def __init__(self, config: VideoDepthAnythingConfig) -> None:
            super().__init__()
            self.config = config
            self.encoder = Encoder(config)
            self.head = TemporalHead(config)

        def forward(self, video: Any) -> Any:  # (B, T, 3, H, W) -> (B, T, H, W)
            batch, frames, _, height, width = video.shape
            patch = self.config.patch_size
            flat = video.flatten(0, 1)
            # The encoder is per frame: a few frames at a time bounds its attention memory.
            parts = [self.encoder(flat[s : s + 4]) for s in range(0, flat.shape[0], 4)]
            tokens = [torch.cat([part[k] for part in parts], dim=0) for k in range(4)]
            depth = self.head(tokens, height // patch, width // patch, frames)
            return depth[:, 0].reshape(batch, frames, height, width)

    _CLASSES["model"] = VideoDepthAnything
    return VideoDepthAnything


# --------------------------------------------------------------------------- weights


def default_model_dir() -> Path:
    """Where the converter puts the model and the backend looks last.

    Returns
    -------
    Path
        ``$XDG_DATA_HOME/lfd/models/video-depth-anything-small``, else
        ``~/.local/share/lfd/models/video-depth-anything-small``.
    """
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base).expanduser() / "lfd" / "models" / BACKEND


def _is_model_folder(folder: Path) -> bool:
    return (folder / "config.json").is_file() and (folder / "model.safetensors").is_file()


def _lookup(model: str | os.PathLike[str] | None) -> tuple[Path | None, str]:
    if model is not None:
        path = Path(model).expanduser()
        return (path if path.exists() else None), f"model={os.fspath(model)}: no such folder"
    if os.environ.get(ENV_VAR):
        path = Path(os.environ[ENV_VAR]).expanduser()
        return (path if path.exists() else None), f"${ENV_VAR}={path}: no such folder"
    folder = default_model_dir()
    found = folder if _is_model_folder(folder) else None
    return found, f"${ENV_VAR} unset and no converted model in {folder}"


def find_model(model: str | os.PathLike[str] | None = None) -> Path | None:
    """The converted model folder: ``model``, else ``$LFD_VIDEO_DEPTH_MODEL``, else the default.

    Cheap (a few ``stat`` calls, no library import); never touches the network.
    """
    return _lookup(model)[0]


@dataclass(frozen=True)
class _Loaded:
    model: Any
    config: VideoDepthAnythingConfig
    label: str


_MODELS: ModelCache[_Loaded] = ModelCache(maxsize=2)


def release_models() -> int:
    """Drop the loaded models; returns how many."""
    return _MODELS.release()


def _read_model(folder: str, device: str) -> _Loaded:
    (torch,) = import_ml(BACKEND, "torch")
    path = Path(folder)
    if not path.is_dir():
        raise InputError(
            "not a model folder (a converted Video Depth Anything model is a folder with "
            "config.json and model.safetensors: python -m conversion.depth.video_depth_anything "
            "--convert video_depth_anything_vits.pth)",
            path=folder,
        )
    if not _is_model_folder(path):
        raise InputError(
            "incomplete model folder: needs config.json and model.safetensors", path=folder
        )
    try:
        data = json.loads((path / "config.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as error:
        raise InputError(f"cannot read config.json: {error}", path=folder) from None
    if not isinstance(data, dict):
        raise InputError("config.json is not a JSON object", path=folder)
    config = VideoDepthAnythingConfig.from_json(data, path=folder)
    try:
        from safetensors.torch import load_file
    except ImportError:
        raise BackendUnavailableError(
            BACKEND, reason="safetensors is not installed", hint=_INSTALL_HINT
        ) from None
    try:
        state = load_file(str(path / "model.safetensors"))
    except Exception as error:  # safetensors raises its own error type for bad bytes
        raise InputError(
            f"cannot read model.safetensors (corrupt or truncated): {error}", path=folder
        ) from None
    model = build_model(config)
    _load_state(model, state, folder)
    model = model.to(device=torch.device(device), dtype=torch.float32)
    label = f"Video Depth Anything (ViT width {config.hidden_size}; {config.licence})"
    if "NC" in config.licence:
        warnings.warn(
            f"{label}: non-commercial use only; only the Small model is Apache-2.0",
            LfdWarning,
            stacklevel=4,
        )
    return _Loaded(model, config, label)


def _load_state(model: Any, state: dict[str, Any], where: str) -> None:
    expected = model.state_dict()
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    if missing or unexpected:
        parts = []
        if missing:
            parts.append(f"{len(missing)} missing (first {missing[0]})")
        if unexpected:
            parts.append(f"{len(unexpected)} unexpected (first {unexpected[0]})")
        raise InputError(f"weights do not fit config.json: {'; '.join(parts)} keys", path=where)
    for key, tensor in state.items():
        if tuple(tensor.shape) != tuple(expected[key].shape):
            raise InputError(
                f"weights do not fit config.json: {key} is {tuple(tensor.shape)}, "
                f"expected {tuple(expected[key].shape)}",
                path=where,
            )
    model.load_state_dict(state, strict=True)


def _loaded_model(model: str | os.PathLike[str] | None, device: str) -> _Loaded:
    (torch,) = import_ml(BACKEND, "torch")
    found, looked = _lookup(model)
    if found is None:
        raise BackendUnavailableError(
            BACKEND,
            reason=f"no Video Depth Anything weights found ({looked})",
            hint=(
                "download video_depth_anything_vits.pth from "
                "huggingface.co/depth-anything/Video-Depth-Anything-Small once and run "
                "`python -m conversion.depth.video_depth_anything --convert FILE.pth`"
            ),
        )
    parsed = str(torch_device(torch, device, BACKEND))
    folder = str(found.resolve())
    return _MODELS.get_or_load((folder, parsed), lambda: _read_model(folder, parsed))


# --------------------------------------------------------------------------- converter


def _infer_config(state: dict[str, Any], licence: str | None) -> VideoDepthAnythingConfig:
    """The architecture from an official state dict's shapes (our key names)."""
    try:
        width = int(state["encoder.class_token"].shape[-1])
        layers = 1 + max(
            int(key.split(".")[2]) for key in state if key.startswith("encoder.layers.")
        )
        patch = int(state["encoder.patch_embedding.weight"].shape[-1])
        grid = math.isqrt(int(state["encoder.position_embedding"].shape[1]) - 1)
        mlp = int(state["encoder.layers.0.mlp.hidden.weight"].shape[0])
        channels = tuple(int(state[f"head.project.{i}.weight"].shape[0]) for i in range(4))
        features = int(state["head.reduce.1.weight"].shape[0])
        length = int(state["head.temporal.0.blocks.0.attentions.0.frame_positions"].shape[1])
    except (KeyError, ValueError, IndexError, AttributeError) as error:
        raise InputError(f"not a Video Depth Anything checkpoint (no {error})") from None
    # Not in the shapes: DINOv2 heads are 64 wide; the taken layers are the official
    # table (ViT-S/B: 2, 5, 8, 11; ViT-L: 4, 11, 17, 23), else evenly spaced.
    taken = {12: (2, 5, 8, 11), 24: (4, 11, 17, 23)}.get(
        layers, tuple(round((k + 1) * layers / 4) - 1 for k in range(4))
    )
    groups = 32 if min(channels[2], channels[3], features) % 32 == 0 else 1
    heads = 8 if min(channels[2], channels[3], features) % 8 == 0 else 1
    return VideoDepthAnythingConfig(
        hidden_size=width,
        num_layers=layers,
        num_heads=max(1, width // 64),
        mlp_size=mlp,
        patch_size=patch,
        position_grid=grid,
        taken_layers=taken,
        features=features,
        head_channels=channels,
        temporal_heads=heads,
        temporal_norm_groups=groups,
        temporal_length=length,
        licence=licence or _LICENCE_BY_WIDTH.get(width, "unknown: check the model card"),
    )


def convert_checkpoint(
    checkpoint: str | os.PathLike[str],
    out_dir: str | os.PathLike[str] | None = None,
    *,
    config: VideoDepthAnythingConfig | None = None,
) -> Path:
    """Convert an official ``.pth`` checkpoint into ``config.json`` + ``model.safetensors``.

    The file is read with ``torch.load(weights_only=True)``: torch's restricted unpickler,
    which builds tensors and plain containers only and refuses any other object (so a
    hostile pickle cannot run code). Keys are renamed by :data:`KEY_MAPPING`, the
    architecture is read from the tensors' shapes (unless ``config`` is given), the
    weights are loaded into that architecture strictly (every key used, none missing),
    and both files are written under temporary names and renamed when complete.

    Parameters
    ----------
    checkpoint
        The official ``video_depth_anything_vits.pth``.
    out_dir
        The model folder to write (created); :func:`default_model_dir` when None.
    config
        The architecture, when the shapes cannot tell it (tests).

    Returns
    -------
    Path
        The model folder.

    Raises
    ------
    InputError
        Not a readable file, not a checkpoint (a pickle with other objects, truncated
        bytes, unknown or missing keys, shapes that do not fit), or the output folder
        is the checkpoint's own path.
    BackendUnavailableError
        torch or safetensors is not installed.
    """
    torch, _safetensors = import_ml(BACKEND, "torch", "safetensors.torch")
    from lfd.files import check_not_input, read_regular_file

    source = Path(checkpoint)
    raw = read_regular_file(source, max_bytes=_MAX_CHECKPOINT_BYTES)
    try:
        with warnings.catch_warnings():
            # torch notes pickle protocols other than 2; the restricted unpickler decides.
            warnings.filterwarnings("ignore", message="Detected pickle protocol")
            loaded = torch.load(io.BytesIO(raw), map_location="cpu", weights_only=True)
    except Exception as error:  # UnpicklingError, RuntimeError (zip), EOFError
        text = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise InputError(f"not a readable torch checkpoint: {text}", path=str(source)) from None
    if isinstance(loaded, dict) and isinstance(loaded.get("model"), dict):
        loaded = loaded["model"]  # training checkpoints nest the weights
    if not isinstance(loaded, dict) or not all(
        isinstance(key, str) and isinstance(value, torch.Tensor) for key, value in loaded.items()
    ):
        raise InputError("not a state dict of named tensors", path=str(source))
    state: dict[str, Any] = {}
    unknown = []
    for key, tensor in loaded.items():
        ours = official_to_lfd_key(key)
        if ours is None:
            unknown.append(key)
        else:
            state[ours] = tensor.detach().to(torch.float32).contiguous()
    if unknown:
        raise InputError(
            f"{len(unknown)} keys are not Video Depth Anything's (first {unknown[0]!r}); "
            "only the relative-depth Video Depth Anything checkpoints are supported",
            path=str(source),
        )
    try:
        architecture = config or _infer_config(state, None)
    except InputError as error:
        raise InputError(str(error), path=str(source)) from None
    _load_state(build_model(architecture), state, str(source))
    folder = default_model_dir() if out_dir is None else Path(out_dir)
    check_not_input([folder / "model.safetensors", folder / "config.json"], [source])
    return _write_model_folder(folder, architecture, state)


def _write_model_folder(
    folder: Path, config: VideoDepthAnythingConfig, state: dict[str, Any]
) -> Path:
    """``model.safetensors`` then ``config.json``, each under a temporary name, renamed."""
    (safetensors_torch,) = import_ml(BACKEND, "safetensors.torch")
    from lfd.files import atomic_write_bytes, make_folder

    make_folder(folder)
    atomic_write_bytes(folder / "model.safetensors", safetensors_torch.save(state))
    text = json.dumps(config.to_json(), indent=2) + "\n"
    atomic_write_bytes(folder / "config.json", text.encode("utf-8"))
    return folder


def random_model(config: VideoDepthAnythingConfig | None = None, *, seed: int = 0) -> Any:
    """A randomly initialised network whose output varies with its input (tests, benchmark).

    Weights are normal with σ = 0.3 (LayerScale stays 1) and the last convolution's bias
    is 1, lifting the final ReLU off zero; speed does not depend on the values.

    Parameters
    ----------
    config
        The architecture (default: the Small model's).
    seed
        torch's random seed.
    """
    (torch,) = import_ml(BACKEND, "torch")
    generator = torch.Generator().manual_seed(seed)
    model = build_model(config or VideoDepthAnythingConfig())
    with torch.no_grad():
        for name, parameter in model.named_parameters():
            if not name.endswith("_scale"):
                parameter.copy_(torch.randn(parameter.shape, generator=generator) * 0.3)
        model.head.output_depth.bias.fill_(1.0)
    return model


def save_model(model: Any, folder: str | os.PathLike[str]) -> Path:
    """Write a network (:func:`build_model`) as a model folder the backend loads."""
    state = {key: value.detach().contiguous() for key, value in model.state_dict().items()}
    return _write_model_folder(Path(folder), model.config, state)


# --------------------------------------------------------------------------- inference


def fit_scale_shift_ls(
    source: NDArray[np.floating], target: NDArray[np.floating]
) -> tuple[float, float]:
    """Least-squares ``scale, shift`` with ``scale·source + shift ≈ target`` (finite pixels).

    The closed-form normal equations of a 2-parameter linear fit (the paper's window
    alignment, §3.3). ``(1, 0)`` when the source is constant or nothing is finite.
    """
    import numpy as np

    a = np.asarray(source, dtype=np.float64).ravel()
    b = np.asarray(target, dtype=np.float64).ravel()
    keep = np.isfinite(a) & np.isfinite(b)
    a, b = a[keep], b[keep]
    if a.size < 2:
        return 1.0, 0.0
    mean_a, mean_b = float(a.mean()), float(b.mean())
    variance = float(((a - mean_a) ** 2).sum())
    if variance <= 1e-12 * max(1.0, float((a * a).sum())):
        return 1.0, 0.0
    scale = float(((a - mean_a) * (b - mean_b)).sum() / variance)
    return scale, mean_b - scale * mean_a


def _checked_window_options(window: int, overlap: int) -> None:
    for name, value in (("window", window), ("overlap", overlap)):
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(f"{name} must be an integer number of frames, not {value!r}")
    if not 2 <= window <= WINDOW:
        raise InputError(f"window must be 2..{WINDOW} frames, not {window}")
    if not 1 <= overlap < window:
        raise InputError(f"overlap must be 1..{window - 1} frames, not {overlap}")


class VideoDepthStream:
    """Depth for a stream of frames, a window at a time, stitched continuously.

    :meth:`push` takes frames in order and returns the depth of the frames whose value
    is final (the first ``window - overlap`` of a window; the overlap waits for the
    next window to be cross-faded); :meth:`flush` runs the last, padded window and
    returns the rest. Memory: one window of frames and the overlap's depth.

    Parameters
    ----------
    model
        Model folder (see :func:`find_model`).
    device
        torch device string.
    input_size
        Short side of the network input, pixels (None: :data:`INPUT_SIZE`, 518; a multiple
        of 14 after rounding).
    window, overlap
        Frames per window (at most 32) and shared by consecutive windows.
    pad
        Pad a last window that is short to ``window`` frames by repeating its last frame
        (as the official inference does, keeping the network in the regime it was trained
        in); False runs it as it is (a still picture is a one-frame window).
    run_window
        For tests: a function ``(frames) -> (T, H, W) float32`` replacing the network.

    Raises
    ------
    InputError
        Bad options, or frames whose size changes within the stream.
    BackendUnavailableError
        torch missing or no weights (see :func:`estimate_window`).
    """

    def __init__(
        self,
        *,
        model: str | os.PathLike[str] | None = None,
        device: str = "cpu",
        input_size: int | None = None,
        window: int = WINDOW,
        overlap: int = OVERLAP,
        pad: bool = True,
        run_window: Any = None,
    ) -> None:
        _checked_window_options(window, overlap)
        input_size = INPUT_SIZE if input_size is None else input_size
        if isinstance(input_size, bool) or not isinstance(input_size, int) or input_size < _PATCH:
            raise InputError(
                f"input_size must be an integer >= {_PATCH} pixels, not {input_size!r}"
            )
        self.window = window
        self.overlap = overlap
        self.input_size = input_size
        self.pad = bool(pad)
        self.note = "test network"
        if run_window is None:
            loaded = _loaded_model(model, device)
            self.note = loaded.label
            self._run = lambda frames: self._network(loaded, frames)
        else:
            self._run = run_window
        self._frames: deque[Any] = deque()  # frames not yet final (at most one window)
        self._tail: Any = None  # (overlap, H, W) stitched depth of the last window's tail
        self._shape: tuple[int, ...] | None = None
        #: ``(scale, shift)`` of each window after the first (for tests and diagnostics).
        self.fits: list[tuple[float, float]] = []

    def _network(self, loaded: _Loaded, frames: list[Any]) -> Any:
        import cv2
        import numpy as np
        import torch

        height, width = frames[0].shape[:2]
        size = self.input_size
        ratio = max(height, width) / min(height, width)
        if ratio > 1.78:  # the official inference narrows inputs wider than 16:9 (memory)
            size = max(_PATCH, round(size * 1.777 / ratio / _PATCH) * _PATCH)
        net_h, net_w = network_size(height, width, size, loaded.config.patch_size)
        mean = np.asarray(_IMAGENET_MEAN, np.float32)
        std = np.asarray(_IMAGENET_STD, np.float32)
        batch = np.empty((len(frames), 3, net_h, net_w), np.float32)
        for k, frame in enumerate(frames):
            small = cv2.resize(frame, (net_w, net_h), interpolation=cv2.INTER_CUBIC)
            batch[k] = ((small.astype(np.float32) / np.float32(255.0) - mean) / std).transpose(
                2, 0, 1
            )
        device = next(loaded.model.parameters()).device
        with torch.no_grad():
            depth = loaded.model(torch.from_numpy(batch)[None].to(device))[0]  # (T, h, w)
            depth = torch.nn.functional.interpolate(
                depth[:, None], (height, width), mode="bilinear", align_corners=True
            )[:, 0]
        return depth.cpu().numpy().astype(np.float32, copy=False)

    def _estimate(self, values: Any) -> DepthEstimate:
        import numpy as np

        valid = np.isfinite(values)
        note = (
            f"{self.note}; relative inverse depth (affine-invariant), {self.window}-frame windows"
        )
        return DepthEstimate(
            values=np.where(valid, values, np.float32(np.nan)).astype(np.float32),
            kind="inverse",
            valid=valid,
            backend=BACKEND,
            note=note,
        )

    def push(self, frame: NDArray[np.uint8]) -> list[DepthEstimate]:
        """Add the next ``(H, W, 3)`` uint8 frame; returns the depths now final, in order."""
        rgb = check_rgb_image(frame, "frame")
        if self._shape is None:
            self._shape = rgb.shape
        elif rgb.shape != self._shape:
            raise InputError(
                f"frame size changed within the video: {rgb.shape} after {self._shape}"
            )
        self._frames.append(rgb)
        if len(self._frames) < self.window:
            return []
        return self._run_window(len(self._frames), final=False)

    def flush(self) -> list[DepthEstimate]:
        """Depth of every frame still waiting (the last window is padded to full length)."""
        if not self._frames:
            return []
        waiting = len(self._frames)
        if self._tail is not None and waiting <= len(self._tail):
            # Nothing new since the last window: its tail is final as it is.
            out = [self._estimate(values) for values in self._tail[:waiting]]
            self._frames.clear()
            self._tail = None
            return out
        return self._run_window(waiting, final=True)

    def _run_window(self, count: int, *, final: bool) -> list[DepthEstimate]:
        import numpy as np

        frames = list(self._frames)
        padded = frames + [frames[-1]] * (self.window - len(frames)) if self.pad else frames
        raw = np.asarray(self._run(padded), dtype=np.float32)[:count]
        if raw.shape[0] != count:
            raise InputError(f"the depth network returned {raw.shape[0]} frames for {count}")
        if self._tail is None:
            stitched = raw
        else:
            shared = len(self._tail)
            scale, shift = fit_scale_shift_ls(raw[:shared], self._tail)
            self.fits.append((scale, shift))
            aligned = np.maximum(raw * np.float32(scale) + np.float32(shift), 0.0)
            # Cross-fade the overlap from the old window's values to the new one's:
            # weight 0 on its first frame, 1 on its last (linear).
            weights = np.linspace(0.0, 1.0, shared, dtype=np.float32)[:, None, None]
            aligned[:shared] = (1.0 - weights) * self._tail + weights * aligned[:shared]
            stitched = aligned
        if final:
            self._frames.clear()
            self._tail = None
            return [self._estimate(values) for values in stitched]
        keep = self.overlap
        done = stitched[: count - keep]
        self._tail = stitched[count - keep :].copy()
        for _ in range(count - keep):
            self._frames.popleft()
        return [self._estimate(values) for values in done]


def estimate_window(
    frames: list[NDArray[np.uint8]] | tuple[NDArray[np.uint8], ...],
    *,
    model: str | os.PathLike[str] | None = None,
    device: str = "cpu",
    input_size: int | None = None,
    window: int = WINDOW,
    overlap: int = OVERLAP,
) -> list[DepthEstimate]:
    """Relative inverse depth of consecutive video frames, consistent over time.

    Parameters
    ----------
    frames
        ``(H, W, 3)`` uint8 RGB frames of one shot, in order, all the same size.
    model, device, input_size, window, overlap
        See :class:`VideoDepthStream`.

    Returns
    -------
    list[DepthEstimate]
        One per frame: ``values`` ``(H, W)`` float32 relative inverse depth (larger =
        nearer, one scale and shift for the whole list), ``valid`` where finite.

    Raises
    ------
    InputError
        No frames, a bad frame, frames of different sizes, bad options, or a model
        folder that is not a converted Video Depth Anything model (wrong
        ``model_type``, corrupt ``model.safetensors``, weights that do not fit).
    BackendUnavailableError
        torch missing, no weights here (the hint says how to convert them), or a
        device torch cannot use.
    """
    if not isinstance(frames, (list, tuple)) or not frames:
        raise InputError("frames must be a non-empty list of (H, W, 3) uint8 arrays")
    stream = VideoDepthStream(
        model=model, device=device, input_size=input_size, window=window, overlap=overlap
    )
    out = []
    for frame in frames:
        out.extend(stream.push(frame))
    out.extend(stream.flush())
    return out


# --------------------------------------------------------------------------- registry hooks


def is_available() -> bool:
    """Registry hook: whether converted weights are on this machine (no library imported)."""
    found = find_model()
    return found is not None and _is_model_folder(found)


def estimate(
    image: NDArray[np.uint8],
    *,
    model: str | os.PathLike[str] | None = None,
    device: str = "cpu",
    input_size: int | None = None,
) -> DepthEstimate:
    """Registry hook for a still picture: a one-frame window (not padded).

    Raises
    ------
    InputError, BackendUnavailableError
        As :func:`estimate_window`.
    """
    stream = VideoDepthStream(model=model, device=device, input_size=input_size, pad=False)
    return [*stream.push(image), *stream.flush()][0]


def open_stream(**options: Any) -> VideoDepthStream:
    """Registry hook of a *windowed* backend: the video converter feeds frames to it.

    ``options`` as :class:`VideoDepthStream`.
    """
    return VideoDepthStream(**options)


# --------------------------------------------------------------------------- command line


def main(argv: list[str] | None = None) -> int:
    """``python -m conversion.depth.video_depth_anything --convert FILE.pth [--out FOLDER]``.

    Returns
    -------
    int
        0 when converted; 2 with one line on stderr for any user problem.
    """
    import argparse

    parser = argparse.ArgumentParser(
        prog="python -m conversion.depth.video_depth_anything",
        description="Convert the official Video Depth Anything Small checkpoint (.pth) "
        "into config.json + model.safetensors, once.",
    )
    parser.add_argument("--convert", metavar="FILE.pth", required=True)
    parser.add_argument("--out", metavar="FOLDER", default=None, help="default: %(default)s")
    args = parser.parse_args(argv)
    try:
        folder = convert_checkpoint(args.convert, args.out)
    except LfdError as error:
        sys.stderr.write(f"error: {error}\n")
        return 2
    except OSError as error:
        where = error.filename or args.convert
        sys.stderr.write(f"error: {where}: {error.strerror or error}\n")
        return 2
    sys.stdout.write(f"{BACKEND}: converted into {folder} (${ENV_VAR} names another place)\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
