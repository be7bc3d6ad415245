"""The fast interlacer: cached per-panel tables, then one gather pass per frame.

**Nearest with numba** (the default) reads no per-subpixel table at all
(:func:`pattern_tables`, :mod:`conversion.interlace._pattern_kernels`): in one output
row the lens phase is linear in the column (per column parity with Gen3 cells), so a
32-bit fixed-point phase per row and channel, a texel-column offset per column and a
texel-row offset per row give every address, 8 pixels at a time in vector registers.
Where that fixed-point view can differ from the reference's float64 choice (subpixels
within a proven error margin of a view boundary, checked the reference's way at plan
time) the reference's address is kept as a patch (57 of 24.9 M subpixels at 4K). The
tables are a few hundred kB, built in ~17 ms of CPU at 4K; panels of more than 256 views
(or 256 quilt columns, or quilts of 2**31 samples) use the plan below instead.

Everything else that depends only on ``(params, layout, filter)`` is computed once and
kept in a small LRU cache (:func:`plan_for`), keyed by the frozen
:class:`~lfd.profiles.render.RenderParameters` and :class:`~conversion.quilt.QuiltLayout`:

- ``views``: the view feeding every output subpixel, ``(H, W, 3)`` uint8 (uint16 above
  256 views), computed with the float64 reference formula
  (:func:`conversion.interlace.reference.lens_phase`), so it *is* the reference's
  choice, ties at view boundaries included;
- ``row_offsets`` ``(H,)``, ``column_offsets`` ``(W,)`` and ``view_offsets`` ``(N,)``:
  flat-index offsets into the C-contiguous quilt of the texel row inside a tile, the
  texel column inside a tile and each tile's origin, so that the texel of output
  subpixel ``(y, x, o)`` is
  ``flat[row_offsets[y] + column_offsets[x] + view_offsets[views[y, x, o]] + o]``;
- for ``linear``: a quantised weight per subpixel (below).

Per frame, a numba kernel (``@njit(parallel=True, cache=True)``, rows split over
threads) gathers into a preallocated output. For a nearest plan (the pattern not
applying) used again (video, playlists, batch), its :func:`index_table` serves from
the second frame on: the whole flat quilt index of every subpixel as uint32 (4 bytes
per subpixel: 100 MB at 4K, built once, ~0.1 s), one table load and one gathered load
per subpixel (25–35 % less CPU than the view table). Without numba, a numpy fallback
uses a full flat-index table ``(H, W, 3)`` and :func:`numpy.take` (2–3× slower, and a
table of 8 bytes per subpixel).

Exactness
---------
``nearest``: equal to :func:`~conversion.interlace.reference.interlace_reference`, bit
for bit (the pattern with its patches, or the same view table; the same texel
addresses; tested on random lenses and every real calibration).

``linear``: the reference computes ``floor((1 − w)·A + w·B + 0.5)`` in float64 with
``w = f·N − k``. Here ``w`` is stored as a uint16 ``q = floor(w·S + 0.5)`` with
``S = 65536``; a weight that rounds to ``S`` is stored as weight 0 on the next view
(the same value). The kernel computes ``(A·S + (B − A)·q + S/2) >> 16`` in integers,
i.e. ``floor(A + (q/S)(B − A) + 0.5)`` exactly. Since ``|w − q/S| ≤ 1/(2S)`` and
``|B − A| ≤ S − 1``, the value before rounding moves by less than 0.5, so the result
is **within 1 code value (1 LSB) of the reference** for uint8 and uint16 quilts. For
uint8 the move is at most 255/131072 ≈ 0.002, so a difference needs a reference value
within 0.002 of a rounding boundary: 0.03 % of subpixels on random content (measured
in the benchmark). 8-bit weights (``S = 256``) ran no faster and differed on 8 %.

Public API
----------
- :func:`interlace_fast` ``(quilt, params, layout, *, filter="nearest", out=None,
  backend="auto")``
- :func:`plan_for` ``(params, layout, filter, backend) -> InterlacePlan`` (cached)
- :func:`pattern_tables` ``(params, layout) -> PatternTables | None`` (cached)
- :func:`index_table` ``(plan) -> (H, W·3) uint32 | None`` (cached)
- :func:`numba_available` ``() -> bool``
- :data:`BACKENDS` = ``("auto", "numba", "numpy")``
"""

from __future__ import annotations

import dataclasses
import functools
import weakref
from dataclasses import dataclass
from fractions import Fraction
from types import ModuleType
from typing import Any, Literal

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
from conversion.interlace.reference import (
    ROWS_PER_CHUNK,
    cell_indices,
    lens_phase,
    linear_views,
    nearest_views,
    uses_cells,
)
from conversion.quilt import QuiltLayout
from lfd.errors import BackendUnavailableError, InputError
from lfd.profiles.render import RenderParameters

__all__ = [
    "BACKENDS",
    "InterlacePlan",
    "PatternTables",
    "index_table",
    "interlace_fast",
    "numba_available",
    "pattern_tables",
    "plan_for",
]

Backend = Literal["auto", "numba", "numpy"]

#: ``auto`` = numba when importable, else numpy.
BACKENDS: tuple[str, ...] = ("auto", "numba", "numpy")

#: Plans kept (each is a few bytes per output subpixel: ~25 MB at 4K nearest/numba).
PLAN_CACHE_SIZE = 4

#: Index tables kept (4 bytes per output subpixel: ~100 MB at 4K).
INDEX_CACHE_SIZE = 2

#: An index table holds flat quilt indices as uint32: quilts up to this many samples.
INDEX_LIMIT = 2**32


@dataclass(frozen=True, eq=False)
class InterlacePlan:
    """Precomputed tables for one ``(params, layout, filter, backend)``.

    Attributes
    ----------
    backend
        ``"numba"`` or ``"numpy"``.
    filter
        ``"nearest"`` or ``"linear"``.
    views
        numba: ``(H, W, 3)`` view index per output subpixel (for linear: the lower view).
    weights
        numba and numpy, linear only: ``(H, W, 3)`` quantised weight ``q`` of the upper view.
    row_offsets, column_offsets, view_offsets, next_view_offsets
        numba: flat-index offsets, ``(H,)``, ``(W,)``, ``(N,)``, ``(N,)`` (int64);
        ``next_view_offsets[k] = view_offsets[min(k + 1, N − 1)]``.
    index, next_index
        numpy: full flat-index tables ``(H, W, 3)`` (intp) of the lower/upper texel.
    """

    backend: str
    filter: str
    views: NDArray[np.unsignedinteger[Any]] | None = None
    weights: NDArray[np.unsignedinteger[Any]] | None = None
    row_offsets: NDArray[np.int64] | None = None
    column_offsets: NDArray[np.int64] | None = None
    view_offsets: NDArray[np.int64] | None = None
    next_view_offsets: NDArray[np.int64] | None = None
    index: NDArray[np.intp] | None = None
    next_index: NDArray[np.intp] | None = None

    @property
    def nbytes(self) -> int:
        """Memory held by the tables, bytes."""
        arrays = (
            self.views,
            self.weights,
            self.row_offsets,
            self.column_offsets,
            self.view_offsets,
            self.next_view_offsets,
            self.index,
            self.next_index,
        )
        return sum(a.nbytes for a in arrays if a is not None)


@functools.cache
def _numba_kernels() -> ModuleType | None:
    """The compiled-on-demand numba kernels module, or None when numba cannot be imported."""
    try:
        from conversion.interlace import _kernels
    except ImportError:
        return None
    return _kernels


def numba_available() -> bool:
    """Whether the numba backend can be used (numba imports)."""
    return _numba_kernels() is not None


def _resolve_backend(backend: str) -> str:
    if backend not in BACKENDS:
        raise InputError(f"unknown interlace backend {backend!r} (valid: {', '.join(BACKENDS)})")
    if backend == "numpy":
        return "numpy"
    if numba_available():
        return "numba"
    if backend == "numba":
        raise BackendUnavailableError("numba", hint="pip install numba", reason="cannot import it")
    return "numpy"


#: Linear weights are stored as ``q = floor(w·2**WEIGHT_BITS + 0.5)`` in uint16.
WEIGHT_BITS = 16


def _quantise(
    k: NDArray[np.intp], k_next: NDArray[np.intp], weight: NDArray[np.float64]
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.int64]]:
    """Weights -> integers ``q = floor(w·S + 0.5)`` in ``[0, S)``; ``q = S`` becomes 0 on ``k_next``."""
    scale = 1 << WEIGHT_BITS
    q = np.floor(weight * scale + 0.5).astype(np.int64)
    full = q >= scale
    # Weight S on view k is weight 0 on view k_next (the blend is then exactly B).
    k = np.where(full, k_next, k)
    return k, k_next, np.where(full, 0, q)


def _view_dtype(view_count: int) -> type[np.unsignedinteger[Any]]:
    return np.uint8 if view_count <= 256 else np.uint16


def _nearest_view_table(
    params: RenderParameters, n_views: int, views: NDArray[np.unsignedinteger[Any]]
) -> None:
    """Fill ``views`` with the nearest view of every output subpixel (no Gen3 cells).

    The same float64 operations, in the same order, as
    :func:`~conversion.interlace.reference.lens_phase` then
    :func:`~conversion.interlace.reference.nearest_views` (so the same views, ties
    included; tested), computed in place per output channel: 40 ms for the Portrait against
    207–369 ms through the reference's ``(h, W, 3)`` temporaries (measured).
    """
    u = pixel_u(params)
    tilted_v = pixel_v(params) * params.tilt
    z = np.empty((min(ROWS_PER_CHUNK, params.height), params.width), dtype=np.float64)
    whole = np.empty_like(z)
    for output_channel, c in enumerate(output_sources(params)):
        u_c = u + c * params.subp
        for start in range(0, params.height, ROWS_PER_CHUNK):
            stop = min(start + ROWS_PER_CHUNK, params.height)
            zc, wc = z[: stop - start], whole[: stop - start]
            np.add(u_c[None, :], tilted_v[start:stop, None], out=zc)
            zc *= params.pitch
            zc -= params.center
            np.floor(zc, out=wc)
            zc -= wc  # f = z - floor(z)
            if params.inv_view:
                np.subtract(1.0, zc, out=zc)
            zc *= n_views
            np.floor(zc, out=zc)
            np.minimum(zc, n_views - 1, out=zc)
            views[start:stop, :, output_channel] = zc


def _offsets(
    params: RenderParameters, layout: QuiltLayout
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """Flat-index offsets into the C-contiguous quilt: of the texel row inside a tile per
    output row ``(H,)``, of the texel column per output column ``(W,)``, of each view's
    tile origin ``(N,)``."""
    stride = layout.width * 3  # flat elements per quilt row
    texel_y = layout.tile_height - 1 - texel_rows_from_bottom(params, layout)
    row_offsets = (texel_y * stride).astype(np.int64)
    column_offsets = (texel_columns(params, layout) * 3).astype(np.int64)
    view_offsets = (tile_tops(layout) * stride + tile_lefts(layout) * 3).astype(np.int64)
    return row_offsets, column_offsets, view_offsets


@functools.lru_cache(maxsize=PLAN_CACHE_SIZE)
def plan_for(
    params: RenderParameters,
    layout: QuiltLayout,
    filter: str,
    backend: str,
) -> InterlacePlan:
    """Build (or fetch from the LRU cache) the tables for one panel, layout and filter.

    Parameters
    ----------
    params, layout
        Frozen (hashable) render parameters and quilt layout.
    filter
        ``"nearest"`` or ``"linear"``.
    backend
        ``"numba"`` or ``"numpy"`` (already resolved).

    Returns
    -------
    InterlacePlan
        Read-only tables (shared between callers: do not modify).
    """
    height, width, n_views = params.height, params.width, layout.view_count
    sources = list(output_sources(params))
    views = np.empty((height, width, 3), dtype=_view_dtype(n_views))
    weights = np.empty((height, width, 3), dtype=np.uint16) if filter == "linear" else None
    if filter == "nearest" and not uses_cells(params):
        _nearest_view_table(params, n_views, views)
    else:
        for start in range(0, height, ROWS_PER_CHUNK):
            rows = slice(start, min(start + ROWS_PER_CHUNK, height))
            # Route physical channels to output channels once: R <- ri, G <- 1, B <- bi.
            phase = lens_phase(params, rows)[:, :, sources]
            if filter == "nearest":
                views[rows] = nearest_views(phase, n_views)
            else:
                k, _, q = _quantise(*linear_views(phase, n_views))
                views[rows] = k
                weights[rows] = q  # type: ignore[index]

    row_offsets, column_offsets, view_offsets = _offsets(params, layout)
    next_view_offsets = view_offsets[np.minimum(np.arange(n_views) + 1, n_views - 1)]
    for array in (views, weights, row_offsets, column_offsets, view_offsets, next_view_offsets):
        if array is not None:
            array.setflags(write=False)

    if backend == "numba":
        return InterlacePlan(
            backend="numba",
            filter=filter,
            views=views,
            weights=weights,
            row_offsets=row_offsets,
            column_offsets=column_offsets,
            view_offsets=view_offsets,
            next_view_offsets=next_view_offsets,
        )
    channel = np.arange(3, dtype=np.int64)
    base = row_offsets[:, None, None] + column_offsets[None, :, None] + channel
    index = (base + view_offsets[views]).astype(np.intp)
    next_index = (base + next_view_offsets[views]).astype(np.intp) if filter == "linear" else None
    for array in (index, next_index):
        if array is not None:
            array.setflags(write=False)
    return InterlacePlan(
        backend="numpy", filter=filter, weights=weights, index=index, next_index=next_index
    )


@functools.lru_cache(maxsize=INDEX_CACHE_SIZE)
def index_table(plan: InterlacePlan) -> NDArray[np.uint32] | None:
    """The flat quilt index of every output subpixel of a numba nearest plan (cached).

    ``index[y, 3·x + o] = row_offsets[y] + column_offsets[x] + view_offsets[views[y, x, o]] + o``,
    the address :func:`~conversion.interlace._kernels.gather_nearest` computes, so a
    gather through it gives the same image.

    Parameters
    ----------
    plan
        From :func:`plan_for` with ``filter="nearest"`` and ``backend="numba"``.

    Returns
    -------
    NDArray[np.uint32] or None
        ``(H, W·3)`` read-only; None for other plans, or when an index would not fit
        uint32 (a quilt of more than :data:`INDEX_LIMIT` samples).
    """
    if plan.backend != "numba" or plan.filter != "nearest":
        return None
    assert plan.views is not None and plan.row_offsets is not None
    assert plan.column_offsets is not None and plan.view_offsets is not None
    largest = (int(plan.row_offsets.max()) + int(plan.column_offsets.max()) + 2) + int(
        plan.view_offsets.max()
    )
    if largest >= INDEX_LIMIT:
        return None
    height, width, _ = plan.views.shape
    # Every partial sum is below ``largest``: uint32 throughout, no int64 temporaries.
    view_offsets = plan.view_offsets.astype(np.uint32)
    columns = (plan.column_offsets[:, None] + np.arange(3)).reshape(-1).astype(np.uint32)
    rows = plan.row_offsets.astype(np.uint32)[:, None]
    index = np.empty((height, width * 3), dtype=np.uint32)
    views = plan.views.reshape(height, -1)
    for start in range(0, height, ROWS_PER_CHUNK):  # take's intp copy of the views, bounded
        part = index[start : start + ROWS_PER_CHUNK]
        np.take(view_offsets, views[start : start + ROWS_PER_CHUNK], out=part)
        part += columns
        part += rows[start : start + ROWS_PER_CHUNK]
    index.setflags(write=False)
    return index


#: The pattern gather prefetches the quilt lines of the row this many rows ahead.
PREFETCH_ROWS = 6

#: A pattern plan is kept only while its patches stay within this share of the subpixels
#: (or :data:`PATTERN_PATCH_MINIMUM`, for small panels): each is a scalar store per frame.
PATTERN_PATCH_LIMIT = 0.01

#: Patches always allowed (a 7-px panel with a tie on its diagonal has a few in 147).
PATTERN_PATCH_MINIMUM = 4096


@dataclass(frozen=True, eq=False)
class PatternTables:
    """What the table-free nearest gather needs for one panel and layout (a few MB at 4K).

    ``conversion.interlace._pattern_kernels`` documents the arithmetic. Attributes:
    ``row_bases (H,)`` (texel row and view 0's tile origin, flat samples),
    ``row_phases (H, 3, 2)`` (``Q`` by column parity, 2**-32 lenticule), ``columns (3, W)``
    int32, ``dx``,
    ``inv``, ``n_views``, ``magic``, ``view_step``, ``row_step``, the patches:
    ``patch_starts (H + 1,)``, ``patch_positions``, ``patch_addresses``, and for the
    prefetch ``tile_offsets (N,)``, ``tile_span``, ``prefetch_rows`` (0: none).
    """

    row_bases: NDArray[np.int64]
    row_phases: NDArray[np.int64]
    columns: NDArray[np.int32]
    dx: int
    inv: int
    n_views: int
    magic: int
    view_step: int
    row_step: int
    patch_starts: NDArray[np.int64]
    patch_positions: NDArray[np.int64]
    patch_addresses: NDArray[np.int64]
    tile_offsets: NDArray[np.int64]
    tile_span: int
    prefetch_rows: int = PREFETCH_ROWS

    @property
    def nbytes(self) -> int:
        """Memory held by the tables, bytes."""
        arrays = (
            self.row_bases,
            self.row_phases,
            self.columns,
            self.patch_starts,
            self.patch_positions,
            self.patch_addresses,
            self.tile_offsets,
        )
        return sum(a.nbytes for a in arrays)

    def kernel_arguments(self) -> tuple[Any, ...]:
        """The arguments of ``gather_pattern`` between ``flat`` and ``out``."""
        return (
            self.row_bases,
            self.row_phases,
            self.columns,
            self.dx,
            self.inv,
            self.n_views,
            self.magic,
            self.view_step,
            self.row_step,
            self.patch_starts,
            self.patch_positions,
            self.patch_addresses,
            self.tile_offsets,
            self.tile_span,
            self.prefetch_rows,
        )


@functools.cache
def _pattern_kernels() -> ModuleType | None:
    """The table-free gather's kernels (loaded on first use), or None without numba."""
    if _numba_kernels() is None:
        return None
    from conversion.interlace import _pattern_kernels as kernels

    return kernels


def _fixed_point_fraction(value: Fraction) -> int:
    """``round(frac(value)·2**32) mod 2**32``, exactly."""
    return round((value - (value.numerator // value.denominator)) * 2**32) % 2**32


def _pattern_margin(params: RenderParameters, n_views: int) -> int | None:
    """A bound on how far the pattern's ``h·N`` (2**-24 view units) is from the reference's
    ``f·N``, rounded up: subpixels nearer a view boundary than this are checked.

    The pattern's phase error, in lenticules: the row start and the column step rounded to
    2**-32 (``2**-33·(1 + W)`` after ``W`` columns), 8 bits dropped (2**-24) and ``1 − f``
    taken as the complement (2**-32); plus twice the float64 error of ``z`` (once in the
    row start, once in the reference), taken as 32 roundings of its largest term
    ``(2 + 3|subp| + s + |tilt|·(1 + s))·|pitch'| + |center|`` (``s``: the largest Gen3
    cell offset, px), far more than its ~10 operations make; times ``N``, plus the
    reference's own ``1 − f`` and ``f·N`` roundings.
    """
    # Gen3 cells move a subpixel by up to ``spread`` px: at most that much in u and v.
    spread = max((abs(float(value)) for cell in params.cells for value in cell), default=0.0)
    spread = spread if uses_cells(params) else 0.0
    largest = (2 + 3 * abs(params.subp) + spread + abs(params.tilt) * (1 + spread)) * abs(
        params.pitch
    )
    float_error = 32 * 2.0**-53 * (largest + abs(params.center) + 1)
    phase_error = 2.0**-33 * (1 + params.width) + 2 * float_error + 2.0**-24 + 2.0**-31
    view_error = n_views * phase_error + 2.0**-40
    if not view_error < 2.0**-4:  # a lens this coarse in float64 (or inf): check it all
        return None
    return int(np.ceil(view_error * 2**24)) + 4


def _row_phases(
    params: RenderParameters, sources: NDArray[np.int64], dx: int
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """``Q (H, 3, 2)``, the Gen3 cell of even and odd columns per row ``(H, 2)`` (−1: no
    cells) and the cells ``(n, 6)`` (px offsets; one row of zeros without cells).

    ``Q[y, o, p]``: the reference's float64 ``z`` of pixel ``x = p`` of row ``y`` (the same
    operations in the same order), its fraction in 2**-32 units, less ``p·dx``, so that
    ``P = Q[y, o, x mod 2] + x·dx``. Without cells both parities are the ``x = 0`` value.
    """
    height, width = params.height, params.width
    v = pixel_v(params)
    u = pixel_u(params)
    row_phases = np.empty((height, 3, 2), dtype=np.int64)
    if not uses_cells(params):
        for o, c in enumerate(sources.tolist()):
            z = ((u[0] + c * params.subp) + v * params.tilt) * params.pitch - params.center
            fraction = z - np.floor(z)
            row_phases[:, o, 0] = np.round(fraction * 2.0**32).astype(np.int64) & 0xFFFFFFFF
        row_phases[:, :, 1] = row_phases[:, :, 0]
        return row_phases, np.full((height, 2), -1, dtype=np.int64), np.zeros((1, 6))
    cells = np.asarray(params.cells, dtype=np.float64)
    # Every cell pattern depends on the column through its parity only: two columns tell.
    row_cells = cell_indices(dataclasses.replace(params, width=2)).astype(np.int64)
    for parity in range(2):
        cell = row_cells[:, parity]
        u_p = u[min(parity, width - 1)]
        for o, c in enumerate(sources.tolist()):
            u_c = u_p + cells[cell, 2 * c] / width
            v_c = v + cells[cell, 2 * c + 1] / height
            z = (u_c + v_c * params.tilt) * params.pitch - params.center
            fraction = z - np.floor(z)
            phase = np.round(fraction * 2.0**32).astype(np.int64) - parity * dx
            row_phases[:, o, parity] = phase & 0xFFFFFFFF
    return row_phases, row_cells, cells


@functools.lru_cache(maxsize=PLAN_CACHE_SIZE)
def pattern_tables(params: RenderParameters, layout: QuiltLayout) -> PatternTables | None:
    """The tables of the table-free nearest gather for a panel and layout (cached).

    No per-subpixel table is built: only the subpixels whose pattern phase lies within
    :func:`_pattern_margin` of a view boundary get the reference's float64 view
    (``_pattern_kernels.reference_view``), and each one where it differs gets a patch,
    the reference's address (57 of 24.9 M subpixels at 4K). So the image is the
    reference's (tested against the full view table on random lenses).

    Returns
    -------
    PatternTables or None
        None where the pattern does not apply (numba missing, more than 256 views or
        quilt columns, a quilt of 2**31 samples or more) or needs more patches
        than :data:`PATTERN_PATCH_LIMIT` of the subpixels (and
        :data:`PATTERN_PATCH_MINIMUM`); the caller then gathers through the plan's view
        table.
    """
    kernels = _pattern_kernels()
    n_views, columns_count = layout.view_count, layout.columns
    if kernels is None or n_views > 256 or columns_count > 256:
        return None
    if layout.height * layout.width * 3 >= 2**31:
        return None
    magic = -(-(1 << 16) // columns_count)
    if any((k * magic) >> 16 != k // columns_count for k in range(n_views)):
        return None  # not reached for N, columns <= 256; kept as the proof's check
    row_offsets, column_offsets, view_offsets = _offsets(params, layout)
    height, width = params.height, params.width
    stride = layout.width * 3
    view_step = 3 * layout.tile_width
    row_step = layout.tile_height * stride + columns_count * view_step
    origin = int(view_offsets[0])  # view 0's tile (left edge 0)
    sources = np.asarray(output_sources(params), dtype=np.int64)
    dx = _fixed_point_fraction(Fraction(params.pitch) / width)
    row_phases, row_cells, cells = _row_phases(params, sources, dx)
    inv = 0xFFFFFFFF if params.inv_view else 0
    margin = _pattern_margin(params, n_views)
    if margin is None:
        return None
    lens = np.array([params.subp, params.tilt, params.pitch, params.center], dtype=np.float64)
    check = (row_phases, sources, dx, inv, n_views, margin, lens, row_cells, cells, width)
    counts = np.empty(height, dtype=np.int64)
    none = np.empty(0, dtype=np.int64)
    kernels.pattern_patches(*check, counts, none, none, False)
    total = int(counts.sum())
    if total > max(PATTERN_PATCH_LIMIT * height * width * 3, PATTERN_PATCH_MINIMUM):
        return None
    starts = np.zeros(height + 1, dtype=np.int64)
    np.cumsum(counts, out=starts[1:])
    positions = np.empty(total, dtype=np.int64)
    exact_views = np.empty(total, dtype=np.int64)
    kernels.pattern_patches(*check, starts, positions, exact_views, True)
    rows = np.repeat(np.arange(height), counts)
    addresses = (
        row_offsets[rows] + column_offsets[positions // 3] + view_offsets[exact_views]
    ) + positions % 3
    columns = np.ascontiguousarray(
        (column_offsets[None, :] + np.arange(3)[:, None]).astype(np.int32)
    )
    tables = PatternTables(
        row_bases=(row_offsets + origin).astype(np.int64),
        row_phases=row_phases,
        columns=columns,
        dx=dx,
        inv=inv,
        n_views=n_views,
        magic=magic,
        view_step=view_step,
        row_step=row_step,
        patch_starts=starts,
        patch_positions=positions,
        patch_addresses=addresses.astype(np.int64),
        tile_offsets=(view_offsets - origin).astype(np.int64),
        tile_span=view_step,
    )
    arrays = (row_phases, columns, starts, positions, tables.patch_addresses, tables.row_bases)
    for array in (*arrays, tables.tile_offsets):
        array.setflags(write=False)
    return tables


#: The plan of the last numba nearest frame: a plan used twice in a row (a video's frames)
#: builds and uses its index table.
_last_plan: weakref.ref[InterlacePlan] | None = None


def _index_for_repeat(plan: InterlacePlan) -> NDArray[np.uint32] | None:
    """The plan's index table from its second frame in a row on; None otherwise.

    "In a row", not "ever": plans that take turns (a batch interlacing one quilt for three
    panel units) would evict each other's tables from the :data:`INDEX_CACHE_SIZE` cache
    and rebuild one per frame, 70 ms of CPU each instead of a 17 ms gather for a Portrait
    panel (measured, one thread); they keep the offset tables instead.
    """
    global _last_plan
    if plan.filter != "nearest" or plan.backend != "numba":
        return None
    previous = _last_plan() if _last_plan is not None else None
    _last_plan = weakref.ref(plan)
    if previous is not plan:
        return None
    return index_table(plan)


def _run_numpy(plan: InterlacePlan, flat: NDArray[Any], out: NDArray[Any]) -> None:
    out_flat = out.reshape(-1)
    assert plan.index is not None
    if plan.filter == "nearest":
        # mode="clip": indices are valid by construction, and it avoids take's buffered path.
        np.take(flat, plan.index.reshape(-1), out=out_flat, mode="clip")
        return
    assert plan.next_index is not None and plan.weights is not None
    # int32 holds uint8 · 2**16 exactly; uint16 samples need int64.
    work = np.int32 if flat.dtype == np.uint8 else np.int64
    scale = 1 << WEIGHT_BITS
    lower = np.take(flat, plan.index).astype(work)
    upper = np.take(flat, plan.next_index).astype(work)
    q = plan.weights.astype(work)
    lower *= scale - q
    upper *= q
    lower += upper
    lower += scale // 2
    lower >>= WEIGHT_BITS
    out[...] = lower


def interlace_fast(
    quilt: NDArray[np.uint8] | NDArray[np.uint16],
    params: RenderParameters,
    layout: QuiltLayout,
    *,
    filter: Filter = "nearest",
    out: NDArray[np.uint8] | NDArray[np.uint16] | None = None,
    backend: Backend = "auto",
) -> NDArray[np.uint8] | NDArray[np.uint16]:
    """Interlace a quilt for a panel using a cached plan (exact on nearest, ≤ 1 LSB on linear).

    Parameters
    ----------
    quilt
        ``(layout.height, layout.width, 3)`` RGB, uint8 or uint16, row 0 at the top;
        view 0 in the bottom-left tile.
    params
        The panel's render parameters.
    layout
        The quilt's layout.
    filter
        ``"nearest"`` or ``"linear"``.
    out
        Optional preallocated ``(params.height, params.width, 3)`` C-contiguous output
        of the quilt's dtype (reuse it across frames to avoid an allocation).
    backend
        ``"auto"`` (numba if importable, else numpy), ``"numba"`` or ``"numpy"``.

    Returns
    -------
    NDArray
        The native panel image ``(params.height, params.width, 3)``, quilt's dtype.

    Raises
    ------
    InputError
        Bad quilt array, layout, filter, backend name or ``out``.
    ProfileError
        Non-finite or out-of-range render parameters.
    BackendUnavailableError
        ``backend="numba"`` without numba.

    Notes
    -----
    The first call for a panel/layout/filter builds its tables (nearest with numba: the
    pattern's, ~17 ms of CPU at 4K; otherwise the plan, 80–400 ms); later calls reuse
    them (a nearest plan without the pattern builds its :func:`index_table` on the
    second call). See the module docstring for the pattern and the linear quantisation.
    """
    check_inputs(quilt, params, layout)
    filter = check_filter(filter)
    resolved = _resolve_backend(backend)
    result = check_output(out, params, quilt.dtype)
    flat = np.ascontiguousarray(quilt).reshape(-1)
    if resolved == "numba" and filter == "nearest":
        tables = pattern_tables(params, layout)
        if tables is not None:
            pattern = _pattern_kernels()
            assert pattern is not None
            pattern.gather_pattern(flat, *tables.kernel_arguments(), result)
            return result
    plan = plan_for(params, layout, filter, resolved)
    if resolved == "numpy":
        _run_numpy(plan, flat, result)
        return result
    kernels = _numba_kernels()
    assert kernels is not None
    if filter == "nearest":
        index = _index_for_repeat(plan)
        if index is not None:
            kernels.gather_indexed(flat, index, result.reshape(index.shape))
            return result
        kernels.gather_nearest(
            flat, plan.views, plan.row_offsets, plan.column_offsets, plan.view_offsets, result
        )
    else:
        linear = (
            kernels.gather_linear_8bit if quilt.dtype == np.uint8 else kernels.gather_linear_16bit
        )
        linear(
            flat,
            plan.views,
            plan.weights,
            plan.row_offsets,
            plan.column_offsets,
            plan.view_offsets,
            plan.next_view_offsets,
            result,
        )
    return result
