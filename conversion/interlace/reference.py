"""The reference interlacer: float64 numpy that reads like the formula (the oracle).

For output pixel ``(x, y)`` of a ``W × H`` panel (``y = 0`` is the top row) and
physical subpixel channel ``c ∈ {0, 1, 2}`` (`looking-glass-notes.md` §4.2, §4.3):

1. ``u = (x + 0.5)/W``, ``v = 1 − (y + 0.5)/H`` (GL texture coordinates, origin
   bottom-left).
2. Lens phase ``z = (u + c·subp + v·tilt)·pitch' − center``. With Gen3 subpixel cells
   (``cell_pattern_mode > 0`` and cells given) ``(u + c·subp, v)`` becomes
   ``(u + dx_c/W, v + dy_c/H)``, the centre of subpixel ``c`` of the pixel's cell.
3. ``f = z − floor(z)``; ``f = 1 − f`` when ``inv_view``.
4. Nearest: view ``k = min(floor(f·N), N − 1)`` for ``N`` views.
   Linear: views ``k`` and ``min(k + 1, N − 1)`` blended with weight ``f·N − k``, in
   encoded (sRGB) space as HoloPlayCore does (`looking-glass-notes.md` §4.7), then
   rounded half up: ``floor(value + 0.5)``.
5. Output channel R shows channel ``red_index``'s view (its red sample), G channel 1's,
   B channel ``blue_index``'s (so flipSubp/BGR swaps the views feeding red and blue).
6. The texel read is the pixel's own ``(u, v)`` (not shifted by the subpixel) inside
   that view's tile: column ``min(floor(u·tileW), tileW − 1)``, row from the tile's
   bottom ``min(floor(v·tileH), tileH − 1)``.

The Gen3 cell of a pixel uses ``px = x`` and ``py = int(v·H) = H − 1 − y`` (bottom-up):
mode 0 → 0, 1 → checkerboard ``(px + py) % 2``, 2 → ``px % 2``,
3 → ``(py + 2·(px % 2)) % 4``, 4 → ``py % 2``; then modulo the number of cells
(holoplaycore.js ``GetCellForPixel``).

The letterbox/overscan step of HoloPlayCore (quilt aspect ≠ panel aspect) is not
applied: every view fills the panel.

Public API
----------
- :func:`interlace_reference` ``(quilt, params, layout, *, filter="nearest", out=None)``
- :func:`lens_phase` ``(params, rows=None) -> (h, W, 3) float64``
- :func:`cell_indices` ``(params, rows=None) -> (h, W) intp``
- :func:`nearest_views` ``(phase, view_count) -> intp``
- :func:`linear_views` ``(phase, view_count) -> (k, k_next, weight)``

References
----------
LookingGlassCoreSDK ``HoloPlayShaders.h`` (``hpc_LightfieldFragShaderGLSL``);
holoplaycore.js ``Shader()``; looking-glass-webxr ``LookingGlassConfig.ts``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from conversion.interlace._common import (
    Filter,
    check_filter,
    check_inputs,
    check_output,
    output_sources,
    pixel_u,
    pixel_v,
    texel_columns,
    texel_rows_from_bottom,
    tile_lefts,
    tile_tops,
)
from conversion.quilt import QuiltLayout
from lfd.profiles.render import RenderParameters

__all__ = [
    "cell_indices",
    "interlace_reference",
    "lens_phase",
    "linear_views",
    "nearest_views",
]

#: Output rows computed at once; bounds the float64 temporaries to a few tens of MB.
ROWS_PER_CHUNK = 256


def uses_cells(params: RenderParameters) -> bool:
    """Whether the Gen3 subpixel-cell form applies (a pattern mode and at least one cell)."""
    return params.cell_pattern_mode > 0 and len(params.cells) > 0


def cell_indices(params: RenderParameters, rows: slice | None = None) -> NDArray[np.intp]:
    """Gen3 subpixel cell of every pixel, ``(h, W)`` for the output rows ``rows``.

    ``px = x``, ``py = int(v·H) = H − 1 − y`` (counted from the bottom); the pattern by
    ``params.cell_pattern_mode`` as in the module docstring, modulo the cell count.
    All zeros when cells do not apply.
    """
    y = np.arange(params.height)
    if rows is not None:
        y = y[rows]
    px = np.arange(params.width)[None, :]
    # int(v·H) with v = 1 − (y + 0.5)/H is H − 1 − y exactly (it is half a pixel off an integer).
    py = (params.height - 1 - y)[:, None]
    mode = params.cell_pattern_mode if uses_cells(params) else 0
    if mode == 1:
        cell = (px + py) % 2  # 0 when px and py have the same parity
    elif mode == 2:
        cell = px % 2 + 0 * py
    elif mode == 3:
        cell = (py + 2 * (px % 2)) % 4
    elif mode == 4:
        cell = py % 2 + 0 * px
    else:
        cell = np.zeros((len(y), params.width), dtype=np.intp)
    return (cell % max(len(params.cells), 1)).astype(np.intp)


def lens_phase(params: RenderParameters, rows: slice | None = None) -> NDArray[np.float64]:
    """Fractional lens phase ``f`` of every subpixel, after ``inv_view``.

    Parameters
    ----------
    params
        Render parameters.
    rows
        Output rows to compute (all when None).

    Returns
    -------
    NDArray[np.float64]
        ``(h, W, 3)`` in ``[0, 1]``, indexed by *physical* channel ``c`` (R, G, B
        subpixel of the panel), before the ``red_index``/``blue_index`` routing.
    """
    u = pixel_u(params)[None, :]
    v = pixel_v(params, rows)[:, None]
    phase = np.empty((v.shape[0], params.width, 3), dtype=np.float64)
    if uses_cells(params):
        cells = np.asarray(params.cells, dtype=np.float64)  # (n_cells, 6) px offsets
        cell = cell_indices(params, rows)
    for c in range(3):
        if uses_cells(params):
            # The subpixel's centre: the pixel centre moved by the cell's offsets (px -> uv).
            u_c = u + cells[cell, 2 * c] / params.width
            v_c = v + cells[cell, 2 * c + 1] / params.height
        else:
            u_c = u + c * params.subp
            v_c = v
        z = (u_c + v_c * params.tilt) * params.pitch - params.center
        f = z - np.floor(z)
        phase[:, :, c] = 1.0 - f if params.inv_view else f
    return phase


def nearest_views(phase: NDArray[np.float64], view_count: int) -> NDArray[np.intp]:
    """Nearest view ``min(floor(f·N), N − 1)`` for lens phases ``f`` (any shape)."""
    return np.minimum(np.floor(phase * view_count), view_count - 1).astype(np.intp)


def linear_views(
    phase: NDArray[np.float64], view_count: int
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.float64]]:
    """Views and weight for the linear filter: ``k``, ``min(k + 1, N − 1)``, ``f·N − k``.

    ``k = min(floor(f·N), N − 1)``; the weight is in ``[0, 1]`` (1 only at ``f = 1``,
    where both views are ``N − 1``).
    """
    scaled = phase * view_count
    k = np.minimum(np.floor(scaled), view_count - 1)
    weight = scaled - k
    k = k.astype(np.intp)
    return k, np.minimum(k + 1, view_count - 1), weight


def _texels(
    quilt: NDArray[np.generic],
    channel: int,
    view: NDArray[np.intp],
    origins: tuple[NDArray[np.intp], NDArray[np.intp]],
    texel_yx: tuple[NDArray[np.intp], NDArray[np.intp]],
) -> NDArray[np.float64]:
    """Sample ``channel`` of each pixel's texel inside its tile ``view``, ``(h, W)`` float64."""
    (tops, lefts), (texel_y, texel_x) = origins, texel_yx
    return quilt[tops[view] + texel_y, lefts[view] + texel_x, channel].astype(np.float64)


def interlace_reference(
    quilt: NDArray[np.uint8] | NDArray[np.uint16],
    params: RenderParameters,
    layout: QuiltLayout,
    *,
    filter: Filter = "nearest",
    out: NDArray[np.uint8] | NDArray[np.uint16] | None = None,
) -> NDArray[np.uint8] | NDArray[np.uint16]:
    """Interlace a quilt for a panel, straight from the formula (float64, slow, exact).

    Parameters
    ----------
    quilt
        ``(layout.height, layout.width, 3)`` RGB, uint8 or uint16, row 0 at the top;
        view 0 in the bottom-left tile.
    params
        The panel's render parameters (:func:`lfd.profiles.render.render_parameters`).
    layout
        The quilt's layout.
    filter
        ``"nearest"`` (one view per subpixel) or ``"linear"`` (blend of the two nearest).
    out
        Optional ``(params.height, params.width, 3)`` C-contiguous array of the quilt's
        dtype to write into.

    Returns
    -------
    NDArray
        The native panel image ``(params.height, params.width, 3)``, quilt's dtype.

    Raises
    ------
    InputError
        Bad quilt array, layout, filter name or ``out``.
    ProfileError
        Non-finite or out-of-range render parameters.
    """
    check_inputs(quilt, params, layout)
    filter = check_filter(filter)
    result = check_output(out, params, quilt.dtype)
    n_views = layout.view_count
    sources = output_sources(params)
    # (N,) array row of each tile's top edge, array column of its left edge.
    origins = (tile_tops(layout), tile_lefts(layout))
    texel_x = texel_columns(params, layout)[None, :]  # (1, W)
    channel_max = float(np.iinfo(quilt.dtype).max)
    for start in range(0, params.height, ROWS_PER_CHUNK):
        rows = slice(start, min(start + ROWS_PER_CHUNK, params.height))
        # Texel row counted from the top of the tile (array rows grow downwards).
        texel_y = (layout.tile_height - 1 - texel_rows_from_bottom(params, layout, rows))[:, None]
        texel_yx = (texel_y, texel_x)
        phase = lens_phase(params, rows)
        for channel, source in enumerate(sources):
            f = phase[:, :, source]
            if filter == "nearest":
                value = _texels(quilt, channel, nearest_views(f, n_views), origins, texel_yx)
            else:
                k, k_next, weight = linear_views(f, n_views)
                value = (1.0 - weight) * _texels(quilt, channel, k, origins, texel_yx)
                value += weight * _texels(quilt, channel, k_next, origins, texel_yx)
                value = np.clip(np.floor(value + 0.5), 0.0, channel_max)
            result[rows, :, channel] = value
    return result
