"""Interlace a quilt into the native image of a lenticular panel, subpixel exact.

Each output subpixel shows the view its lenticule sends towards the viewer, chosen from
the panel's :class:`~lfd.profiles.render.RenderParameters` (`looking-glass-notes.md`
§4.2–4.4; the formula is spelled out in :mod:`conversion.interlace.reference`).

Methods (:data:`INTERLACE_METHODS`, one module each):

- ``"fast"`` (default): :func:`conversion.interlace.fast.interlace_fast`, a cached
  per-panel plan and a numba gather (numpy fallback). Equal to the reference on
  ``nearest``; within 1 LSB on ``linear``.
- ``"reference"``: :func:`conversion.interlace.reference.interlace_reference`, float64
  numpy that reads like the formula. The oracle; about 100× slower.
- ``"gpu"``: :func:`conversion.interlace.gpu.interlace_gpu`, an OpenGL 3.3 fragment
  shader in a hidden offscreen context (needs ``$DISPLAY``; uint8 quilts). Equal to the
  reference but for ties at view boundaries (phase within ~3e-7 of one) and, on
  ``linear``, blends within ~1e-5 of a rounding boundary. Imported only when called, so
  importing this package loads no OpenGL. Real-time callers with their own GL context use
  :class:`conversion.interlace.gpu.GpuInterlacer`.

Filters: ``"nearest"`` (one view per subpixel, as the Unity SDK and holoplaycore.js
mode 0) and ``"linear"`` (blend of the two nearest views in encoded space, as
HoloPlayCore and holoplaycore.js mode 1).

Public API
----------
- :func:`interlace` ``(quilt, params, layout, *, method="fast", filter="nearest",
  out=None) -> NDArray``
- :data:`INTERLACE_METHODS`, :data:`FILTERS`

Examples
--------
>>> import numpy as np
>>> from conversion.quilt import QuiltLayout
>>> from lfd.profiles.render import RenderParameters
>>> params = RenderParameters(width=8, height=4, pitch=3.0, tilt=-0.1, subp=1 / 24,
...                           center=0.0, inv_view=True, red_index=0, blue_index=2)
>>> layout = QuiltLayout(2, 1, 4, 2)
>>> quilt = np.zeros((2, 4, 3), np.uint8); quilt[:, 2:] = 255  # view 1 white
>>> interlace(quilt, params, layout, method="reference").shape
(4, 8, 3)
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from conversion.interlace._common import FILTERS, Filter, check_filter, output_sources
from conversion.interlace.fast import interlace_fast
from conversion.interlace.reference import cell_indices, interlace_reference, uses_cells
from conversion.quilt import QuiltLayout
from lfd.errors import InputError
from lfd.profiles.render import RenderParameters

# output_sources, cell_indices and uses_cells are public so that calibration computes the
# lens phase of every subpixel exactly as the interlacer assigns views.
__all__ = [
    "FILTERS",
    "INTERLACE_METHODS",
    "cell_indices",
    "interlace",
    "output_sources",
    "uses_cells",
]

InterlaceFunction = Callable[..., NDArray[Any]]


def _interlace_gpu(*args: Any, **kwargs: Any) -> NDArray[Any]:
    """:func:`conversion.interlace.gpu.interlace_gpu`, imported on the first call."""
    from conversion.interlace.gpu import interlace_gpu

    return interlace_gpu(*args, **kwargs)


#: Method name -> function ``(quilt, params, layout, *, filter, out) -> image``.
INTERLACE_METHODS: dict[str, InterlaceFunction] = {
    "fast": interlace_fast,
    "reference": interlace_reference,
    "gpu": _interlace_gpu,
}


def interlace(
    quilt: NDArray[np.uint8] | NDArray[np.uint16],
    params: RenderParameters,
    layout: QuiltLayout,
    *,
    method: str = "fast",
    filter: Filter = "nearest",
    out: NDArray[np.uint8] | NDArray[np.uint16] | None = None,
) -> NDArray[np.uint8] | NDArray[np.uint16]:
    """Interlace a quilt for a panel.

    Parameters
    ----------
    quilt
        ``(layout.height, layout.width, 3)`` RGB array, uint8 or uint16, row 0 at the
        top; view 0 (leftmost camera) in the bottom-left tile.
    params
        The panel's render parameters (``lfd.profiles.render.render_parameters(profile)``).
    layout
        How views are tiled in ``quilt``.
    method
        A key of :data:`INTERLACE_METHODS`: ``"fast"``, ``"reference"`` or ``"gpu"``.
    filter
        ``"nearest"`` or ``"linear"``.
    out
        Optional preallocated ``(params.height, params.width, 3)`` output of the quilt's dtype.

    Returns
    -------
    NDArray
        The native panel image ``(params.height, params.width, 3)``, quilt's dtype,
        to be shown 1:1 on the panel.

    Raises
    ------
    InputError
        Unknown method or filter (the message lists the valid names), or a quilt
        that is not ``(H, W, 3)`` uint8/uint16 matching ``layout``.
    ProfileError
        Non-finite or out-of-range render parameters.
    BackendUnavailableError
        ``"gpu"`` without an OpenGL 3.3 context (no display, no driver).
    """
    function = INTERLACE_METHODS.get(method)
    if function is None:
        valid = ", ".join(INTERLACE_METHODS)
        raise InputError(f"unknown interlace method {method!r} (valid: {valid})")
    return function(quilt, params, layout, filter=check_filter(filter), out=out)
