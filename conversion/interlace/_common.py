"""Input checks and the pixel geometry shared by every interlace method.

Coordinates: ``x`` is the output column (0 = left), ``y`` the output row (0 = top);
``u = (x + 0.5)/W`` and ``v = 1 − (y + 0.5)/H`` are the GL texture coordinates of the
pixel centre (origin bottom-left, `looking-glass-notes.md` §4.2).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from conversion.quilt import QuiltLayout
from lfd.errors import InputError, ProfileError
from lfd.profiles.render import RenderParameters

__all__ = [
    "FILTERS",
    "Filter",
    "check_filter",
    "check_inputs",
    "check_output",
    "check_params",
    "output_sources",
    "pixel_u",
    "pixel_v",
    "texel_columns",
    "texel_rows_from_bottom",
    "tile_lefts",
    "tile_tops",
]

Filter = Literal["nearest", "linear"]

#: Filter names every method accepts.
FILTERS: tuple[str, ...] = ("nearest", "linear")

#: Quilt sample types the interlacers accept (the output has the same one).
QUILT_DTYPES: tuple[type[np.generic], ...] = (np.uint8, np.uint16)


def check_filter(filter: str) -> Filter:
    """Return ``filter`` if it is a known name, else raise InputError listing the valid ones."""
    if filter not in FILTERS:
        raise InputError(f"unknown interlace filter {filter!r} (valid: {', '.join(FILTERS)})")
    return filter  # type: ignore[return-value]


def check_params(params: RenderParameters) -> None:
    """Raise ProfileError unless ``params`` are RenderParameters with a positive panel size
    and finite lens values (every interlace method checks them the same way)."""
    if not isinstance(params, RenderParameters):
        raise ProfileError(f"expected RenderParameters, not {type(params).__name__}")
    for name in ("width", "height"):
        value = getattr(params, name)
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
            raise ProfileError(
                f"panel {name} must be a positive integer, not {value!r}", field=name
            )
    for name in ("pitch", "tilt", "subp", "center"):
        value = getattr(params, name)
        if not isinstance(value, int | float | np.floating) or not math.isfinite(value):
            raise ProfileError(f"{name} must be a finite number, not {value!r}", field=name)
    for name in ("red_index", "blue_index"):
        if getattr(params, name) not in (0, 1, 2):
            raise ProfileError(
                f"{name} must be 0, 1 or 2, not {getattr(params, name)!r}", field=name
            )
    if params.cell_pattern_mode not in (0, 1, 2, 3, 4):
        raise ProfileError(
            f"cell_pattern_mode must be 0..4, not {params.cell_pattern_mode!r}",
            field="cell_pattern_mode",
        )
    for index, cell in enumerate(params.cells):
        if len(cell) != 6 or not all(math.isfinite(float(value)) for value in cell):
            raise ProfileError(
                f"subpixel cell {index} must be six finite offsets (px), not {cell!r}",
                field="cells",
            )


def check_inputs(quilt: NDArray[np.generic], params: RenderParameters, layout: QuiltLayout) -> None:
    """Validate a quilt array against its layout, and the render parameters.

    Raises
    ------
    InputError
        ``quilt`` is not an ``(H, W, 3)`` uint8/uint16 array, or does not match ``layout``.
    ProfileError
        ``params`` has a non-finite or out-of-range field.
    """
    if not isinstance(layout, QuiltLayout):
        raise InputError(f"expected a QuiltLayout, not {type(layout).__name__}")
    if not isinstance(quilt, np.ndarray):
        raise InputError(f"a quilt must be a numpy array, not {type(quilt).__name__}")
    if quilt.dtype.type not in QUILT_DTYPES:
        raise InputError(f"quilt samples must be uint8 or uint16, not {quilt.dtype}")
    if quilt.ndim != 3 or quilt.shape[2] != 3:
        raise InputError(f"a quilt must be an (H, W, 3) RGB array, not shape {quilt.shape}")
    if quilt.shape[:2] != (layout.height, layout.width):
        raise InputError(
            f"quilt image is {quilt.shape[1]}x{quilt.shape[0]} px but its layout says "
            f"{layout.width}x{layout.height} (a layout must describe the image it tiles)"
        )
    if layout.view_count > 65536:
        raise InputError(f"{layout.view_count} views is more than the 65536 supported")
    check_params(params)


def check_output(
    out: NDArray[np.generic] | None, params: RenderParameters, dtype: np.dtype[np.generic]
) -> NDArray[np.generic]:
    """Return ``out`` (checked: C-contiguous ``(H, W, 3)`` of ``dtype``) or a new empty array."""
    shape = (params.height, params.width, 3)
    if out is None:
        return np.empty(shape, dtype=dtype)
    if not isinstance(out, np.ndarray) or out.shape != shape or out.dtype != dtype:
        got = (getattr(out, "shape", None), getattr(out, "dtype", None))
        raise InputError(f"out must be a {shape} {dtype} array, not {got[0]} {got[1]}")
    if not out.flags.c_contiguous or not out.flags.writeable:
        raise InputError("out must be a writeable C-contiguous array")
    return out


def output_sources(params: RenderParameters) -> tuple[int, int, int]:
    """For output channel R, G, B: the channel whose *view* it shows, ``(ri, 1, bi)``."""
    return (params.red_index, 1, params.blue_index)


def pixel_u(params: RenderParameters) -> NDArray[np.float64]:
    """``u = (x + 0.5)/W`` for every output column, shape ``(W,)``."""
    return (np.arange(params.width, dtype=np.float64) + 0.5) / params.width


def pixel_v(params: RenderParameters, rows: slice | None = None) -> NDArray[np.float64]:
    """``v = 1 − (y + 0.5)/H`` for output rows ``y`` (all, or ``rows``), shape ``(H,)``."""
    y = np.arange(params.height, dtype=np.float64)
    if rows is not None:
        y = y[rows]
    return 1.0 - (y + 0.5) / params.height


def texel_columns(params: RenderParameters, layout: QuiltLayout) -> NDArray[np.intp]:
    """Texel column inside a tile for every output column: ``min(floor(u·tileW), tileW − 1)``."""
    columns = np.floor(pixel_u(params) * layout.tile_width).astype(np.intp)
    return np.minimum(columns, layout.tile_width - 1)


def texel_rows_from_bottom(
    params: RenderParameters, layout: QuiltLayout, rows: slice | None = None
) -> NDArray[np.intp]:
    """Texel row counted from the tile's bottom: ``min(floor(v·tileH), tileH − 1)``, ``(H,)``."""
    texel = np.floor(pixel_v(params, rows) * layout.tile_height).astype(np.intp)
    return np.minimum(texel, layout.tile_height - 1)


def tile_tops(layout: QuiltLayout) -> NDArray[np.intp]:
    """Array row of each view's tile top, ``height − (view // columns + 1)·tileH``, ``(N,)``."""
    view = np.arange(layout.view_count)
    return layout.height - (view // layout.columns + 1) * layout.tile_height


def tile_lefts(layout: QuiltLayout) -> NDArray[np.intp]:
    """Array column of each view's tile left edge, ``(view % columns)·tileW``, ``(N,)``."""
    return (np.arange(layout.view_count) % layout.columns) * layout.tile_width
