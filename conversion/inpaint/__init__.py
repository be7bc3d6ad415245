"""Fill the disocclusions of rendered views: a registry of mask-guided inpainting methods.

Methods (:data:`INPAINT_METHODS`, one module each, imported only when used):

- ``"none"``: :mod:`conversion.inpaint.none`, holes stay black (see them).
- ``"telea"``, ``"ns"``: :mod:`conversion.inpaint.telea`, :mod:`conversion.inpaint.ns`,
  OpenCV's fast-marching (Telea 2004) and Navier–Stokes (Bertalmio et al. 2001)
  inpainting, each view on its own (so neighbouring views may disagree).
- ``"layered"`` (default): :mod:`conversion.inpaint.layered`, the multi-view-consistent
  fill: the background behind depth edges is inpainted **once**, in the source view, as
  a second layer with its own depth, and rendered under the first layer, so every view
  shows the same filled content.
- ``"exemplar"``: :mod:`conversion.inpaint.exemplar`, ``layered`` with the background
  layer continued by shifted copies of the background (one best-matching offset per
  region) and periodic continuation beyond the frame edge, instead of Telea and a mirror.
- ``"diffusion"``: :mod:`conversion.inpaint.diffusion`, a mask-guided diffusers
  inpainting pipeline with local weights (diffusers and torch load only there).

- ``"continuation"``: :mod:`conversion.inpaint.continuation`, ``layered`` with wide
  background holes filled by the background's own horizontal repeat (real pixels from
  both sides of the object, seam-corrected), and the picture and the layer continued
  beyond the frame edge (a foreground the frame cuts keeps covering the background).

Every method module exposes ``inpaint(request: InpaintRequest, **options) -> views``
(or an :class:`ExtendedFill`). :func:`inpaint` is the one dispatcher: it validates the
name, turns a missing module or library into
:class:`~lfd.errors.BackendUnavailableError`, and **enforces the mask**: pixels outside
a view's hole mask are always the rendered pixels, whatever the method returns, except
the pixels an :class:`ExtendedFill` reports as covered by the picture continued beyond
the frame edge.

Public API
----------
- :class:`InpaintRequest`, :class:`ExtendedFill`
- :data:`INPAINT_METHODS`, :data:`DEFAULT_INPAINT`
- :func:`inpaint` ``(request, method="layered", **options) -> NDArray``
- :func:`method_available` ``(name) -> bool``
"""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from lfd.errors import BackendUnavailableError, InputError

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray

    from conversion.render import RenderedViews

__all__ = [
    "DEFAULT_INPAINT",
    "INPAINT_METHODS",
    "ExtendedFill",
    "InpaintRequest",
    "inpaint",
    "method_available",
]

#: Method name -> (module, function, libraries it needs, install hint).
INPAINT_METHODS: dict[str, tuple[str, str, tuple[str, ...], str]] = {
    "none": ("conversion.inpaint.none", "inpaint", (), ""),
    "telea": ("conversion.inpaint.telea", "inpaint", (), ""),
    "ns": ("conversion.inpaint.ns", "inpaint", (), ""),
    "layered": ("conversion.inpaint.layered", "inpaint", (), ""),
    "diffusion": (
        "conversion.inpaint.diffusion",
        "inpaint",
        ("torch", "diffusers"),
        "pip install 'lfd[ml]' diffusers",
    ),
    "exemplar": ("conversion.inpaint.exemplar", "inpaint", (), ""),
    "continuation": ("conversion.inpaint.continuation", "inpaint", (), ""),
}

#: The default method: consistent across views, CPU-only, no weights.
DEFAULT_INPAINT = "layered"


@dataclass(frozen=True, slots=True)
class InpaintRequest:
    """Everything an inpainting method may use.

    Attributes
    ----------
    image
        ``(H, W, 3)`` uint8 source picture at view resolution.
    disparity
        ``(H, W)`` float32 cleaned disparity per unit of position (finite).
    positions
        ``(N,)`` camera positions of the views.
    rendered
        The first-layer render: ``views (N, H, W, 3)``, ``holes (N, H, W)`` and
        ``depth (N, H, W)`` (rendered disparity, −inf at holes).
    gap
        The renderer's surface-joining threshold, pixels.
    render_method
        The renderer used (``"splat"``), for methods that render again.
    """

    image: NDArray[np.uint8]
    disparity: NDArray[np.float32]
    positions: NDArray[np.float64]
    rendered: RenderedViews
    gap: float
    render_method: str = "splat"


@dataclass(frozen=True, slots=True)
class ExtendedFill:
    """A fill that also continued the picture beyond the frame's left and right edges.

    Attributes
    ----------
    views
        ``(N, H, W, C)`` filled views.
    covered
        ``(N, H, W)`` bool: pixels outside the holes where a foreground cut by the frame
        edge, continued, lies in front of what the plain render showed (the background
        seen past the cut): the dispatcher takes these from ``views`` too.
    """

    views: NDArray[Any]
    covered: NDArray[np.bool_]


def _load(name: str) -> Callable[..., Any]:
    entry = INPAINT_METHODS.get(name)
    if entry is None:
        raise InputError(f"unknown inpaint method {name!r} (valid: {', '.join(INPAINT_METHODS)})")
    module_name, attribute, libraries, hint = entry
    for library in libraries:
        if importlib.util.find_spec(library) is None:
            raise BackendUnavailableError(name, hint=hint, reason=f"{library} is not installed")
    try:
        module = importlib.import_module(module_name)
    except ImportError as error:
        raise BackendUnavailableError(
            name, hint=hint, reason=f"cannot import {module_name}: {error}"
        ) from error
    return getattr(module, attribute)  # type: ignore[no-any-return]


def method_available(name: str) -> bool:
    """Whether an inpainting method can run here (module and libraries installed)."""
    entry = INPAINT_METHODS.get(name)
    if entry is None:
        return False
    try:
        found = importlib.util.find_spec(entry[0]) is not None
    except (ImportError, ValueError):
        return False
    return found and all(importlib.util.find_spec(lib) is not None for lib in entry[2])


def inpaint(request: InpaintRequest, method: str = DEFAULT_INPAINT, **options: Any) -> NDArray[Any]:
    """Fill the holes of rendered views.

    Parameters
    ----------
    request
        The source, its disparity, the positions and the first-layer render.
    method
        A key of :data:`INPAINT_METHODS`.
    **options
        Passed to the method (``telea``/``ns``: ``radius``; ``layered``: ``inner``,
        ``margin``).

    Returns
    -------
    NDArray[np.uint8]
        ``(N, H, W, 3)``: the rendered views, with only their hole pixels changed (and,
        for an :class:`ExtendedFill`, the pixels it reports as covered).

    Raises
    ------
    InputError
        Unknown method (the message lists the valid names) or a result of the wrong shape.
    BackendUnavailableError
        The method's module or libraries are missing (``diffusion``).
    """
    import numpy as np

    function = _load(method)
    views = request.rendered.views
    result = function(request, **options)
    holes = request.rendered.holes
    if isinstance(result, ExtendedFill):
        if np.shape(result.covered) != holes.shape:
            raise InputError(
                f"inpaint method {method!r} returned a covered mask of shape "
                f"{np.shape(result.covered)}, expected {holes.shape}"
            )
        holes = holes | np.asarray(result.covered, dtype=np.bool_)
        result = result.views
    filled = np.asarray(result)
    if filled.shape != views.shape:
        raise InputError(
            f"inpaint method {method!r} returned shape {filled.shape}, expected {views.shape}"
        )
    out = views.copy()
    out[holes] = filled.astype(views.dtype, copy=False)[holes]
    return out
