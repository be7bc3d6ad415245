"""Depth Anything V2 through transformers, with local weights only.

Depth Anything V2 (Yang et al., "Depth Anything V2", NeurIPS 2024, arXiv:2406.09414;
code https://github.com/DepthAnything/Depth-Anything-V2) predicts *relative inverse
depth* (affine-invariant disparity: larger = nearer) from one RGB image. We load the
transformers port (model cards ``depth-anything/Depth-Anything-V2-{Small,Base,Large}-hf``)
with :class:`transformers.AutoModelForDepthEstimation`.

Licences (DA-V2 README "LICENSE" and the model cards): **Small is Apache-2.0**; Base,
Large (and Giant) are **CC-BY-NC-4.0**, non-commercial only. The search below prefers
Small, and warns (:class:`~lfd.errors.LfdWarning`) whenever a non-commercial model is
used.

Where the weights come from (never the network; see :func:`find_depth_anything_model`):

1. ``model=``: a folder in transformers format, or a Hub repo id looked up in the
   local Hugging Face cache;
2. ``$LFD_DEPTH_MODEL``: the same, from the environment;
3. the Hugging Face cache (``$HF_HUB_CACHE``, else ``$HF_HOME/hub``, else
   ``~/.cache/huggingface/hub``): Small first, then Base, then Large.

Loading passes ``local_files_only=True``, so nothing is downloaded at run time; the
process environment is left as it is. Download once with
``hf download depth-anything/Depth-Anything-V2-Small-hf``.

Loaded models stay in an explicit :class:`ModelCache` until :func:`release_models` (a
long-lived process such as a kiosk gives their memory back that way).

Preprocessing follows the authors' ``infer_image`` (``depth_anything_v2/dpt.py``,
``image2tensor``) rather than the transformers image processor, as the DA-V2 README
recommends (Pillow and OpenCV resizing differ slightly): RGB / 255, OpenCV bicubic
resize so that *both* sides are at least ``input_size`` ("lower bound", aspect kept),
each a multiple of the patch size 14, ImageNet normalisation (read from the model's
``preprocessor_config.json`` when it has one), then the prediction is resized back to
``(H, W)`` bilinearly with ``align_corners=True``. One deviation: the long side is
capped at ``4 * input_size`` so an extreme aspect ratio (say 1 x 4000 px) cannot ask for
a multi-gigapixel network input; the short side then drops below ``input_size``.

torch, transformers and OpenCV are imported only inside the functions that need them;
a missing library or missing weights raise :class:`~lfd.errors.BackendUnavailableError`
with a one-line hint. Loaded models are cached per (folder, device) for the process
(:func:`clear_model_cache` frees them).
"""

from __future__ import annotations

import gc
import importlib
import json
import math
import os
import re
import sys
import threading
import warnings
from collections import OrderedDict
from collections.abc import Callable, Hashable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any, Generic, TypeVar

from conversion.depth.estimate import DepthEstimate
from lfd.errors import BackendUnavailableError, InputError, LfdWarning

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray

__all__ = [
    "BACKEND",
    "ENV_VAR",
    "KNOWN_MODELS",
    "ModelCache",
    "clear_model_cache",
    "estimate",
    "estimate_depth_anything_v2",
    "find_depth_anything_model",
    "is_available",
    "release_models",
]

_Value = TypeVar("_Value")

BACKEND = "depth-anything-v2"
"""Registry name of this backend (``DepthEstimate.backend``)."""

ENV_VAR = "LFD_DEPTH_MODEL"
"""Environment variable naming a model folder or a Hub repo id in the local cache."""

INSTALL_HINT = 'pip install "lfd[ml]"'
"""The one-line hint when torch / transformers / diffusers are missing."""

_PATCH = 14  # ViT patch size of the DINOv2 encoder (DA-V2 needs multiples of it)
_MAX_LONG_FACTOR = 4  # the long side of the network input is at most 4 * input_size


@dataclass(frozen=True)
class KnownModel:
    """An official Depth Anything V2 checkpoint in transformers format.

    Attributes
    ----------
    repo_id : str
        Hugging Face Hub id.
    size : str
        Encoder size: ``"Small"`` (ViT-S, 24.8 M parameters), ``"Base"`` (97.5 M) or
        ``"Large"`` (335.3 M) (DA-V2 README table).
    licence : str
        SPDX id of the weights' licence.
    """

    repo_id: str
    size: str
    licence: str

    @property
    def non_commercial(self) -> bool:
        """True where the licence forbids commercial use."""
        return "NC" in self.licence


KNOWN_MODELS: tuple[KnownModel, ...] = (
    KnownModel("depth-anything/Depth-Anything-V2-Small-hf", "Small", "Apache-2.0"),
    KnownModel("depth-anything/Depth-Anything-V2-Base-hf", "Base", "CC-BY-NC-4.0"),
    KnownModel("depth-anything/Depth-Anything-V2-Large-hf", "Large", "CC-BY-NC-4.0"),
)
"""Searched in the Hugging Face cache in this order: the permissive Small model first."""

# DINOv2 width -> encoder size, to name (and licence-check) a model in a plain folder.
_SIZE_BY_WIDTH = {384: "Small", 768: "Base", 1024: "Large", 1536: "Giant"}
_LICENCE_BY_SIZE = {
    "Small": "Apache-2.0",
    "Base": "CC-BY-NC-4.0",
    "Large": "CC-BY-NC-4.0",
    "Giant": "CC-BY-NC-4.0",
}

_WEIGHT_FILES = (
    "model.safetensors",
    "model.safetensors.index.json",
    "pytorch_model.bin",
    "pytorch_model.bin.index.json",
)
_REPO_ID = re.compile(r"^[A-Za-z0-9][\w.-]*/[\w.-]+$")


# --------------------------------------------------------------------------- lookup
# These helpers are shared with conversion.inpaint.diffusion.


def hf_hub_cache_dir() -> Path:
    """The Hugging Face Hub cache folder, resolved as huggingface_hub does.

    Returns
    -------
    Path
        ``$HF_HUB_CACHE``, else ``$HUGGINGFACE_HUB_CACHE`` (legacy), else
        ``$HF_HOME/hub``, else ``$XDG_CACHE_HOME/huggingface/hub``, else
        ``~/.cache/huggingface/hub``. It need not exist.
    """
    env = os.environ
    for name in ("HF_HUB_CACHE", "HUGGINGFACE_HUB_CACHE"):
        if env.get(name):
            return Path(env[name]).expanduser()
    if env.get("HF_HOME"):
        return Path(env["HF_HOME"]).expanduser() / "hub"
    if env.get("XDG_CACHE_HOME"):
        return Path(env["XDG_CACHE_HOME"]).expanduser() / "huggingface" / "hub"
    return Path.home() / ".cache" / "huggingface" / "hub"


def find_hf_snapshot(
    repo_id: str, is_complete: Callable[[Path], bool], *, cache_dir: Path | None = None
) -> Path | None:
    """A complete local snapshot of a Hub model repository, without any network.

    The cache layout is ``models--{org}--{name}/snapshots/{commit}/`` with
    ``refs/main`` naming the current commit (huggingface_hub "Manage the cache").

    Parameters
    ----------
    repo_id
        ``"org/name"``.
    is_complete
        Says whether a snapshot folder holds everything needed to load the model
        (an interrupted download leaves partial snapshots).
    cache_dir
        The cache to search; :func:`hf_hub_cache_dir` when None.

    Returns
    -------
    Path | None
        The snapshot ``refs/main`` points at if it is complete, else the newest
        complete snapshot, else None.
    """
    cache = hf_hub_cache_dir() if cache_dir is None else cache_dir
    repo_dir = cache / ("models--" + repo_id.replace("/", "--"))
    snapshots = repo_dir / "snapshots"
    if not snapshots.is_dir():
        return None
    candidates: list[Path] = []
    try:
        commit = (repo_dir / "refs" / "main").read_text(encoding="utf-8").strip()
        if commit:
            candidates.append(snapshots / commit)
    except OSError:
        pass
    try:
        others = [p for p in snapshots.iterdir() if p.is_dir()]
    except OSError:
        others = []
    others.sort(key=lambda p: p.stat().st_mtime, reverse=True)
    for candidate in candidates + others:
        if candidate.is_dir() and is_complete(candidate):
            return candidate
    return None


@dataclass(frozen=True)
class ModelLookup:
    """Where a local model search ended.

    Attributes
    ----------
    path : Path | None
        The model folder, or None when none was found.
    repo_id : str | None
        The Hub repo id it belongs to, where known.
    looked : str
        One line saying where the search looked (for error messages).
    """

    path: Path | None
    repo_id: str | None
    looked: str


def lookup_local_model(
    model: str | os.PathLike[str] | None,
    *,
    env_var: str,
    default_repos: tuple[str, ...],
    is_complete: Callable[[Path], bool],
) -> ModelLookup:
    """Resolve ``model`` to a local folder: explicit value, then ``$env_var``, then the cache.

    Parameters
    ----------
    model
        A folder, or an ``"org/name"`` repo id looked up in the Hugging Face cache;
        None to fall back to the environment variable, then to ``default_repos``.
    env_var
        Environment variable read when ``model`` is None (same forms as ``model``).
    default_repos
        Repo ids searched in the cache, in order, when neither is given.
    is_complete
        See :func:`find_hf_snapshot`.

    Returns
    -------
    ModelLookup
        An existing folder given explicitly is returned as it is, complete or not
        (loading then says what is missing). An explicit value that is neither an
        existing folder nor a cached repo gives ``path=None``: the search does not
        fall back to the defaults, so a typo is reported, not papered over.
    """
    cache = hf_hub_cache_dir()
    if model is not None or os.environ.get(env_var):
        source = "model" if model is not None else f"${env_var}"
        text = os.fspath(model) if model is not None else os.environ[env_var]
        path = Path(text).expanduser()
        if path.exists():
            return ModelLookup(path, _repo_id_of(path), f"{source}={text}")
        if _REPO_ID.match(text):
            snapshot = find_hf_snapshot(text, is_complete, cache_dir=cache)
            looked = f"{source}={text}: not a folder, and not in the Hugging Face cache {cache}"
            return ModelLookup(snapshot, text, looked)
        return ModelLookup(None, None, f"{source}={text}: no such folder")
    for repo_id in default_repos:
        snapshot = find_hf_snapshot(repo_id, is_complete, cache_dir=cache)
        if snapshot is not None:
            return ModelLookup(snapshot, repo_id, f"Hugging Face cache {cache}")
    names = ", ".join(default_repos)
    return ModelLookup(None, None, f"${env_var} unset; none of {names} in the cache {cache}")


def _repo_id_of(path: Path) -> str | None:
    """The repo id of a folder in a Hugging Face cache (``models--org--name``), or of a
    folder named like a known model."""
    resolved = path.resolve()
    for part in reversed(resolved.parts):
        if part.startswith("models--"):
            return part[len("models--") :].replace("--", "/", 1)
    for known in KNOWN_MODELS:  # `hf download ... --local-dir Depth-Anything-V2-Small-hf`
        if resolved.name == known.repo_id.split("/")[1]:
            return known.repo_id
    return None


def _is_complete_depth_model(folder: Path) -> bool:
    return (folder / "config.json").is_file() and any(
        (folder / name).is_file() for name in _WEIGHT_FILES
    )


def find_depth_anything_model(model: str | os.PathLike[str] | None = None) -> Path | None:
    """Find Depth Anything V2 weights on this machine; never touches the network.

    Parameters
    ----------
    model
        A folder in transformers format (``config.json`` + ``model.safetensors``), or a
        Hub repo id (``"depth-anything/Depth-Anything-V2-Small-hf"``) looked up in the
        local Hugging Face cache. None: ``$LFD_DEPTH_MODEL`` (same forms), else the
        cache, searching :data:`KNOWN_MODELS` in order (Small first: Apache-2.0).

    Returns
    -------
    Path | None
        The model folder, or None when there is none. Cheap (a few ``stat`` calls,
        no heavy import), so a registry may call it to pick the best installed backend.
    """
    return _lookup(model).path


def _lookup(model: str | os.PathLike[str] | None) -> ModelLookup:
    return lookup_local_model(
        model,
        env_var=ENV_VAR,
        default_repos=tuple(known.repo_id for known in KNOWN_MODELS),
        is_complete=_is_complete_depth_model,
    )


# --------------------------------------------------------------------------- imports


def import_ml(backend: str, *names: str) -> list[ModuleType]:
    """Import the model libraries, offline, or raise a one-line error.

    Parameters
    ----------
    backend
        The backend name for the error.
    *names
        Top-level modules (``"torch"``, ``"transformers"``, ``"diffusers"``).

    Returns
    -------
    list[ModuleType]
        The modules, in the order asked.

    Raises
    ------
    BackendUnavailableError
        If one is not installed (or is blocked: ``sys.modules[name] = None``) or fails
        to import; the hint says ``pip install "lfd[ml]"``.
    """
    # No network: every from_pretrained passes local_files_only=True. The environment is
    # the host program's and is left alone (no HF_HUB_OFFLINE set here).
    modules = []
    for name in names:
        try:
            modules.append(importlib.import_module(name))
        except ImportError:
            raise BackendUnavailableError(
                backend, reason=f"{name} is not installed", hint=INSTALL_HINT
            ) from None
        except Exception as exc:  # a broken install: DLL, ABI or version clash
            reason = f"{name} failed to import: {type(exc).__name__}: {exc}"
            raise BackendUnavailableError(backend, reason=reason, hint=INSTALL_HINT) from exc
    return modules


@contextmanager
def quiet_progress(*names: str) -> Iterator[None]:
    """Hide the libraries' own tqdm bars while loading (the CLI shows its own progress).

    Parameters
    ----------
    *names
        Logging modules with ``is_progress_bar_enabled`` / ``disable_progress_bar`` /
        ``enable_progress_bar`` (``"transformers.utils.logging"``,
        ``"diffusers.utils.logging"``); the previous state is restored on exit.
    """
    restore: list[ModuleType] = []
    for name in names:
        try:
            module = importlib.import_module(name)
            if module.is_progress_bar_enabled():
                module.disable_progress_bar()
                restore.append(module)
        except (ImportError, AttributeError):
            continue
    try:
        yield
    finally:
        for module in restore:
            module.enable_progress_bar()


def torch_device(torch: ModuleType, device: str, backend: str) -> Any:
    """Parse and check a torch device string.

    Parameters
    ----------
    torch
        The imported torch module.
    device
        ``"cpu"``, ``"cuda"``, ``"cuda:1"``, ``"mps"``, ...
    backend
        The backend name for the error.

    Returns
    -------
    torch.device

    Raises
    ------
    InputError
        If torch does not know the device string.
    BackendUnavailableError
        If the device type is valid but not usable in this torch build / machine.
    """
    try:
        parsed = torch.device(device)
    except (RuntimeError, TypeError, ValueError) as exc:
        raise InputError(f"unknown torch device {device!r}: {exc}") from None
    usable = {
        "cuda": lambda: torch.cuda.is_available(),
        "mps": lambda: torch.backends.mps.is_available(),
    }
    check = usable.get(parsed.type)
    if check is not None and not check():
        raise BackendUnavailableError(
            backend,
            reason=f"device '{device}' is not available to this torch build",
            hint="use device='cpu'",
        )
    return parsed


def check_rgb_image(image: Any, name: str = "image") -> NDArray[np.uint8]:
    """Check an ``(H, W, 3)`` uint8 RGB image; return it C-contiguous.

    Raises
    ------
    InputError
        If it is not a non-empty uint8 array of shape (H, W, 3).
    """
    import numpy as np

    if not isinstance(image, np.ndarray):
        raise InputError(f"{name} must be a numpy array, got {type(image).__name__}")
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise InputError(
            f"{name} must be an (H, W, 3) uint8 RGB array, got {image.dtype} {image.shape}"
        )
    if image.shape[0] == 0 or image.shape[1] == 0:
        raise InputError(f"{name} is empty: shape {image.shape}")
    return np.ascontiguousarray(image)


# --------------------------------------------------------------------------- model


@dataclass(frozen=True)
class _Loaded:
    model: Any  # transformers DepthAnythingForDepthEstimation, eval mode, float32
    mean: tuple[float, float, float]
    std: tuple[float, float, float]
    patch: int
    metric: bool  # a metric head (metres) instead of relative inverse depth
    label: str
    licence: str


class ModelCache(Generic[_Value]):
    """Loaded models by key, kept until released; the least recently used goes past ``maxsize``.

    An explicit owner instead of ``functools.lru_cache`` on the loader: the memory a model
    holds (hundreds of MB to GB) can be given back with :meth:`release`, and a model is
    loaded once even when two threads ask for it together.

    Parameters
    ----------
    maxsize
        Most models kept, >= 1.
    """

    def __init__(self, maxsize: int) -> None:
        if maxsize < 1:
            raise ValueError(f"maxsize must be >= 1, got {maxsize}")
        self.maxsize = maxsize
        self._items: OrderedDict[Hashable, _Value] = OrderedDict()
        self._lock = threading.Lock()

    def __len__(self) -> int:
        return len(self._items)

    def get_or_load(self, key: Hashable, load: Callable[[], _Value]) -> _Value:
        """The model under ``key``, loaded by ``load()`` the first time (errors not kept)."""
        with self._lock:
            if key in self._items:
                self._items.move_to_end(key)
                return self._items[key]
            value = load()
            self._items[key] = value
            while len(self._items) > self.maxsize:
                self._items.popitem(last=False)
            return value

    def release(self) -> int:
        """Drop every model; returns how many. Memory is freed once no caller holds one."""
        with self._lock:
            count = len(self._items)
            self._items.clear()
        if count:
            gc.collect()  # torch modules hold reference cycles
            torch = sys.modules.get("torch")
            if torch is not None and torch.cuda.is_available() and torch.cuda.is_initialized():
                torch.cuda.empty_cache()
        return count


_MODELS: ModelCache[_Loaded] = ModelCache(maxsize=4)


def release_models() -> int:
    """Drop the loaded depth models; returns how many (see :meth:`ModelCache.release`)."""
    return _MODELS.release()


clear_model_cache = release_models
"""Former name of :func:`release_models`."""


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read {path.name}: {exc}", path=str(path.parent)) from None
    if not isinstance(data, dict):
        raise InputError(f"{path.name} is not a JSON object", path=str(path.parent))
    return data


def _check_model_folder(folder: Path) -> dict[str, Any]:
    """The folder's config, after checking it is a DA model in transformers format."""
    if not folder.is_dir():
        raise InputError(
            "not a model folder (a Depth Anything V2 model in transformers format is a "
            "folder with config.json and model.safetensors, e.g. "
            "depth-anything/Depth-Anything-V2-Small-hf)",
            path=str(folder),
        )
    if not _is_complete_depth_model(folder):
        raise InputError(
            "incomplete model folder: needs config.json and model.safetensors "
            "(or pytorch_model.bin)",
            path=str(folder),
        )
    config = _read_json(folder / "config.json")
    if config.get("model_type") != "depth_anything":
        raise InputError(
            f"not a Depth Anything model (config.json model_type is "
            f"{config.get('model_type')!r}, expected 'depth_anything')",
            path=str(folder),
        )
    return config


def _identify(repo_id: str | None, config: dict[str, Any]) -> tuple[str, str]:
    """A label and the licence of a model, from its repo id or else its encoder width."""
    for known in KNOWN_MODELS:
        if repo_id == known.repo_id:
            return f"Depth Anything V2 {known.size} ({known.repo_id})", known.licence
    backbone = config.get("backbone_config") or {}
    size = _SIZE_BY_WIDTH.get(backbone.get("hidden_size", 0))
    where = repo_id or "local folder"
    if size is None:
        return f"Depth Anything model ({where})", "licence unknown: check the model card"
    licence = _LICENCE_BY_SIZE[size]
    return f"Depth Anything V2 {size}-sized ({where})", f"{licence} if official weights"


def _load_model(folder: str, device: str, repo_id: str | None) -> _Loaded:
    return _MODELS.get_or_load(
        (folder, device, repo_id), lambda: _read_model(folder, device, repo_id)
    )


def _read_model(folder: str, device: str, repo_id: str | None) -> _Loaded:
    torch, transformers = import_ml(BACKEND, "torch", "transformers")
    path = Path(folder)
    config = _check_model_folder(path)
    try:
        with quiet_progress("transformers.utils.logging"):
            model = transformers.AutoModelForDepthEstimation.from_pretrained(
                folder, local_files_only=True
            )
    except Exception as exc:  # corrupt weights, unknown architecture, version clash
        raise InputError(
            f"cannot load the depth model: {type(exc).__name__}: {exc}", path=folder
        ) from exc
    model = model.to(device=torch.device(device), dtype=torch.float32).eval()

    mean, std = (0.485, 0.456, 0.406), (0.229, 0.224, 0.225)  # ImageNet (DA-V2 dpt.py)
    processor_file = path / "preprocessor_config.json"
    if processor_file.is_file():
        processor = _read_json(processor_file)
        mean = tuple(float(v) for v in processor.get("image_mean", mean))  # type: ignore[assignment]
        std = tuple(float(v) for v in processor.get("image_std", std))  # type: ignore[assignment]
    patch = int(getattr(model.config, "patch_size", _PATCH) or _PATCH)
    metric = getattr(model.config, "depth_estimation_type", "relative") == "metric"

    label, licence = _identify(repo_id, config)
    if "NC" in licence:
        warnings.warn(
            f"{label} weights are {licence.split()[0]}: non-commercial use only; "
            "depth-anything/Depth-Anything-V2-Small-hf is Apache-2.0",
            LfdWarning,
            stacklevel=3,
        )
    return _Loaded(model, mean, std, patch, metric, label, licence)  # type: ignore[arg-type]


def _snap(x: float, multiple: int, minimum: int) -> int:
    """DA-V2 ``Resize.constrain_to_multiple_of``: nearest multiple, at least ``minimum``."""
    y = round(x / multiple) * multiple
    if y < minimum:
        y = math.ceil(x / multiple) * multiple
    return max(int(y), multiple)


def network_size(height: int, width: int, input_size: int, patch: int = _PATCH) -> tuple[int, int]:
    """The network input size for an image, as DA-V2's lower-bound resize picks it.

    Parameters
    ----------
    height, width
        Image size in pixels.
    input_size
        The short side's target in pixels (518 in DA-V2).
    patch
        The ViT patch size; both outputs are multiples of it.

    Returns
    -------
    tuple[int, int]
        ``(h, w)`` in pixels: both at least ``input_size`` with the aspect kept,
        unless the long side would exceed ``4 * input_size``, where it is capped there.
    """
    scale = max(input_size / height, input_size / width)
    minimum = input_size
    long_cap = _MAX_LONG_FACTOR * input_size
    if max(height, width) * scale > long_cap:
        scale = long_cap / max(height, width)
        minimum = patch
    return _snap(height * scale, patch, minimum), _snap(width * scale, patch, minimum)


def estimate_depth_anything_v2(
    image: NDArray[np.uint8],
    *,
    model: str | os.PathLike[str] | None = None,
    device: str = "cpu",
    input_size: int = 518,
) -> DepthEstimate:
    """Estimate relative inverse depth with Depth Anything V2, offline.

    Parameters
    ----------
    image : NDArray[np.uint8], shape (H, W, 3)
        RGB, 8 bit.
    model
        Model folder or cached Hub repo id; None searches ``$LFD_DEPTH_MODEL`` and
        then the Hugging Face cache (see :func:`find_depth_anything_model`).
    device
        torch device: ``"cpu"``, ``"cuda"``, ``"cuda:1"``, ``"mps"``.
    input_size
        Short side of the network input in pixels (rounded to a multiple of 14; the
        DA-V2 default 518). Larger: finer detail, quadratically slower.

    Returns
    -------
    DepthEstimate
        ``values`` (H, W) float32 relative inverse depth (larger = nearer,
        affine-invariant) at the image's own resolution; ``valid`` marks finite
        values (a metric checkpoint's depth d in metres is returned as 1/d, valid
        where d > 0); ``note`` names the model and its licence.

    Raises
    ------
    InputError
        Bad image, ``input_size`` or device string; a model folder that is not a
        Depth Anything model in transformers format or does not load.
    BackendUnavailableError
        torch / transformers missing (hint: ``pip install "lfd[ml]"``), no weights on
        this machine (hint: download once, then it runs offline), or a device that
        this torch cannot use.

    Warns
    -----
    LfdWarning
        When the model is Base/Large/Giant: CC-BY-NC-4.0, non-commercial only (once
        per model and device per process, when it is loaded).
    """
    import numpy as np

    rgb = check_rgb_image(image)
    if isinstance(input_size, bool) or not isinstance(input_size, int) or input_size < _PATCH:
        raise InputError(f"input_size must be an integer >= {_PATCH} pixels, got {input_size!r}")
    torch, _transformers = import_ml(BACKEND, "torch", "transformers")
    import cv2

    found = _lookup(model)
    if found.path is None:
        raise BackendUnavailableError(
            BACKEND,
            reason=f"no Depth Anything V2 weights found ({found.looked})",
            hint=(
                f"download the model once with `hf download {KNOWN_MODELS[0].repo_id}` "
                f"or set ${ENV_VAR} to a local model folder, then it runs offline"
            ),
        )
    dev = torch_device(torch, device, BACKEND)
    loaded = _load_model(str(found.path.resolve()), str(dev), found.repo_id)

    height, width = rgb.shape[:2]
    net_h, net_w = network_size(height, width, input_size, loaded.patch)
    # Resized in uint8 (the repo resizes float RGB / 255): the same but for clipping
    # the bicubic overshoot, and a large image never gets a float32 copy.
    small = cv2.resize(rgb, (net_w, net_h), interpolation=cv2.INTER_CUBIC)
    x = small.reshape(net_h, net_w, 3).astype(np.float32) / np.float32(255.0)
    x = (x - np.asarray(loaded.mean, np.float32)) / np.asarray(loaded.std, np.float32)
    pixels = torch.from_numpy(np.ascontiguousarray(x.transpose(2, 0, 1))[None]).to(dev)

    with torch.no_grad():
        predicted = loaded.model(pixel_values=pixels).predicted_depth  # (1, net_h, net_w)
        predicted = torch.nn.functional.interpolate(
            predicted[:, None].float(), (height, width), mode="bilinear", align_corners=True
        )[0, 0]
    raw = predicted.cpu().numpy().astype(np.float32, copy=False)

    if loaded.metric:
        valid = np.isfinite(raw) & (raw > 0)
        values = np.full_like(raw, np.nan)
        np.divide(1.0, raw, out=values, where=valid)
        kind_note = "metric depth (m) from the model, returned as 1/depth"
    else:
        valid = np.isfinite(raw)
        values = np.where(valid, raw, np.float32(np.nan)).astype(np.float32, copy=False)
        kind_note = "relative inverse depth (affine-invariant)"
    note = f"{loaded.label}; {loaded.licence}; network input {net_w}x{net_h} px; {kind_note}"
    warnings_ = (note,) if "NC" in loaded.licence else ()
    return DepthEstimate(
        values=values, kind="inverse", valid=valid, backend=BACKEND, warnings=warnings_, note=note
    )


# --------------------------------------------------------------------------- registry hooks


def is_available() -> bool:
    """Registry hook: whether weights are on this machine (no library is imported).

    Returns
    -------
    bool
        ``find_depth_anything_model() is not None``.
    """
    return find_depth_anything_model() is not None


def estimate(
    image: NDArray[np.uint8],
    *,
    model: str | os.PathLike[str] | None = None,
    device: str = "cpu",
    input_size: int = 518,
) -> DepthEstimate:
    """Registry hook for :data:`conversion.depth.DEPTH_BACKENDS`: :func:`estimate_depth_anything_v2`."""
    return estimate_depth_anything_v2(image, model=model, device=device, input_size=input_size)
