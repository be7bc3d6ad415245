"""Depth for the converter: a registry of backends and the depth clean-up.

Backends (:data:`DEPTH_BACKENDS`, one module each, imported only when used):

- ``"given"``: :mod:`conversion.depth.given`, a depth file or array the user supplies.
- ``"heuristic"``: :mod:`conversion.depth.heuristic`, an embedded rough guess that
  needs no weights (centre-weighted foreground over a ground-plane gradient, snapped to
  image edges); its result says plainly that it is a guess (``is_guess``, ``warnings``).
- ``"depth-anything-v2"``: :mod:`conversion.depth.depth_anything` (Depth Anything V2
  through transformers, local weights; torch and transformers load only here).
- ``"video-depth-anything-small"``: :mod:`conversion.depth.video_depth_anything` (Video
  Depth Anything Small in torch, local safetensors converted once from the official
  .pth; windowed: also ``open_stream``).

Every backend module exposes ``estimate(image, **options) -> DepthEstimate`` and may
expose ``is_available() -> bool`` (cheap: no model load). :func:`estimate_depth` is the
one dispatcher: it validates the name (listing the valid ones) and turns a missing
module or library into :class:`~lfd.errors.BackendUnavailableError`.

Public API
----------
- :class:`DepthEstimate`
- :data:`DEPTH_BACKENDS`, :data:`MODEL_BACKENDS`
- :func:`estimate_depth` ``(image, backend="auto", **options) -> DepthEstimate``
- :func:`backend_available` ``(name) -> bool``, :func:`best_backend` ``() -> str``
- clean-up (:mod:`conversion.depth.cleanup`): :func:`fill_unknown_depth`,
  :func:`smooth_depth`, :func:`grow_foreground`, :func:`resize_depth`
"""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from conversion.depth.estimate import DepthEstimate
from lfd.errors import BackendUnavailableError, InputError

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray


__all__ = [
    "DEPTH_BACKENDS",
    "MODEL_BACKENDS",
    "DepthEstimate",
    "backend_available",
    "best_backend",
    "estimate_depth",
    "fill_unknown_depth",
    "grow_foreground",
    "resize_depth",
    "smooth_depth",
]

#: Backend name -> (module, function). Modules load only when the backend runs.
DEPTH_BACKENDS: dict[str, tuple[str, str]] = {
    "given": ("conversion.depth.given", "estimate"),
    "heuristic": ("conversion.depth.heuristic", "estimate"),
    "depth-anything-v2": ("conversion.depth.depth_anything", "estimate"),
    "video-depth-anything-small": ("conversion.depth.video_depth_anything", "estimate"),
}

#: Model backends in order of preference for ``backend="auto"``, with the libraries
#: each needs and the install hint given when they are missing.
MODEL_BACKENDS: dict[str, tuple[tuple[str, ...], str]] = {
    "depth-anything-v2": (("torch", "transformers"), "pip install 'lfd[ml]' transformers"),
    "video-depth-anything-small": (("torch", "safetensors"), "pip install 'lfd[ml]'"),
}


def _load(name: str) -> Callable[..., DepthEstimate]:
    entry = DEPTH_BACKENDS.get(name)
    if entry is None:
        valid = ", ".join(["auto", *DEPTH_BACKENDS])
        raise InputError(f"unknown depth backend {name!r} (valid: {valid})")
    module_name, attribute = entry
    hint = MODEL_BACKENDS.get(name, ((), ""))[1]
    try:
        module = importlib.import_module(module_name)
    except ImportError as error:
        raise BackendUnavailableError(
            name, hint=hint, reason=f"cannot import {module_name}: {error}"
        ) from error
    function = getattr(module, attribute, None)
    if function is None:
        raise BackendUnavailableError(name, reason=f"{module_name} has no {attribute}()")
    return function  # type: ignore[no-any-return]


def backend_available(name: str) -> bool:
    """Whether a backend can run here, without loading any model or model library.

    ``given`` and ``heuristic`` always can; a model backend needs its module and
    libraries installed, and its own ``is_available()`` (weights present locally) to
    say yes when it defines one.
    """
    if name in ("given", "heuristic"):
        return True
    entry = DEPTH_BACKENDS.get(name)
    if entry is None:
        return False
    try:
        if importlib.util.find_spec(entry[0]) is None:
            return False
    except (ImportError, ValueError):
        return False
    for library in MODEL_BACKENDS.get(name, ((), ""))[0]:
        if importlib.util.find_spec(library) is None:
            return False
    try:
        module = importlib.import_module(entry[0])
    except ImportError:
        return False
    check = getattr(module, "is_available", None)
    return bool(check()) if callable(check) else True


def best_backend() -> str:
    """The best depth backend installed here: a model backend, else ``"heuristic"``."""
    for name in MODEL_BACKENDS:
        if backend_available(name):
            return name
    return "heuristic"


def estimate_depth(
    image: NDArray[np.uint8], backend: str = "auto", **options: Any
) -> DepthEstimate:
    """Estimate (or wrap) the depth of a picture.

    Parameters
    ----------
    image
        ``(H, W, 3)`` uint8 RGB.
    backend
        A key of :data:`DEPTH_BACKENDS`, or ``"auto"`` (:func:`best_backend`).
    **options
        Passed to the backend (``given``: ``depth=DepthMap``).

    Returns
    -------
    DepthEstimate
        At the picture's size.

    Raises
    ------
    InputError
        Unknown backend name (the message lists the valid ones) or bad options.
    BackendUnavailableError
        The backend's module or libraries (torch, transformers) are missing.
    """
    name = best_backend() if backend == "auto" else backend
    return _load(name)(image, **options)


def __getattr__(name: str) -> Any:
    # The clean-up functions live in conversion.depth.cleanup (numpy, OpenCV, numba);
    # load it only when one is used, so the registry stays light.
    if name in ("fill_unknown_depth", "grow_foreground", "resize_depth", "smooth_depth"):
        from conversion.depth import cleanup

        return getattr(cleanup, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
