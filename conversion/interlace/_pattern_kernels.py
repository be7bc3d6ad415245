"""numba kernels of the table-free nearest gather (imported only when used).

Why no per-subpixel table: in one output row the lens phase of output channel ``o`` is
linear in the column, ``z = z0[y, o] + x·pitch'/W`` (`looking-glass-notes.md` §4.2, the
reference's step 2), with Gen3 cells separately for even and odd columns (every cell
pattern depends on the column only through its parity), the texel column depends only
on ``x`` and the texel row only on ``y``. So a row's addresses are computed from a 32-bit
fixed-point phase (``2**-32`` of a lenticule per unit, wrapping at one lenticule):

- ``P(y, x, o) = (Q[y, o, x mod 2] + x·dx) mod 2**32``;
- ``h = ((P xor inv) >> 8)``, 24 bits of ``f`` (of ``1 − f`` when ``inv`` is all ones);
- view ``k = (h·N) >> 24`` (``N ≤ 256`` views: the product fits 32 bits);
- tile row ``q = (k·magic) >> 16 = k // columns`` (checked exact for every ``k < N``);
- address ``base[y] + k·view_step − q·row_step + columns[o, x]`` into the flat quilt.

That is an approximation of the reference's float64 choice; :func:`pattern_patches`
lists where it differs (views within ~1e-5 of a boundary: tens per 4K frame), and the
gather patches those subpixels after each row, so the image is the reference's.

Per row and output channel the addresses of 8 pixels at a time are computed in
``<8 x i32>`` LLVM vectors and each lane then loads its sample (:func:`gather8`: numba
types ``uint32 · uint32`` as uint64, which LLVM then will not narrow to 32-bit lanes, so
the vector code is written as LLVM IR; generic vector IR, no x86 intrinsics: any
target). Tried and measured slower or no faster on Zen 3 (docs/benchmarks.md, Session
5): AVX2's ``vpgatherdd`` (12.0 against 11.0 ms for 24.6 M gathers from L1, one thread),
the addresses stored to a row buffer and gathered in a second pass, a row processed in
column blocks, 8 bytes packed per store, the output streamed with non-temporal stores.

Public API
----------
- :func:`gather_pattern` (the kernel), :func:`pattern_address` (one subpixel, scalar)
- :func:`pattern_patches`, :func:`reference_view` (plan time)
"""

from __future__ import annotations

from typing import Any

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic
from numpy.typing import NDArray

from conversion._numba_loading import numba

__all__ = [
    "gather8",
    "gather_pattern",
    "lane_views",
    "lanes8",
    "pattern_address",
    "pattern_patches",
    "pattern_view",
    "prefetch",
    "reference_view",
    "splat8",
]

_I32 = ir.IntType(32)
_I64 = ir.IntType(64)
_V8 = ir.VectorType(_I32, 8)

#: Output rows per parallel work item (balanced: every row costs the same).
ROWS_PER_TASK = 16


def splat8(builder: Any, value: Any) -> Any:
    """An integer (any width; only its low 32 bits count) in all 8 lanes of an ``<8 x i32>``."""
    if value.type.width > 32:
        value = builder.trunc(value, _I32)
    elif value.type.width < 32:
        value = builder.zext(value, _I32)
    lane0 = builder.insert_element(ir.Constant(_V8, None), value, ir.Constant(_I32, 0))
    return builder.shuffle_vector(lane0, ir.Constant(_V8, None), ir.Constant(_V8, [0] * 8))


def lanes8(value: int) -> Any:
    """The constant ``<8 x i32>`` with ``value`` in every lane (a shift count)."""
    return ir.Constant(_V8, [value] * 8)


def lane_views(
    builder: Any, even: Any, odd: Any, dx: Any, inv: Any, n_views: Any, magic: Any
) -> tuple[Any, Any]:
    """IR for the views and tile rows of 8 pixels from ``x`` (even) on, as ``<8 x i32>``.

    Lane ``j`` has the phase ``(even or odd by j's parity) + j·dx`` (wrapping at 2**32),
    the view ``(((P xor inv) >> 8)·N) >> 24`` and the tile row ``(k·magic) >> 16``: what
    :func:`pattern_view` and :func:`pattern_address` compute per subpixel. Shared by
    :func:`gather8` and the YUV gather's lanes (``conversion.interlace._yuv_kernels``).
    """
    lanes = ir.Constant(_V8, list(range(8)))
    alternate = ir.Constant(_V8, [lane + 8 * (lane % 2) for lane in range(8)])
    starts = builder.shuffle_vector(splat8(builder, even), splat8(builder, odd), alternate)
    phases = builder.add(starts, builder.mul(splat8(builder, dx), lanes))
    high = builder.lshr(builder.xor(phases, splat8(builder, inv)), lanes8(8))
    view = builder.lshr(builder.mul(high, splat8(builder, n_views)), lanes8(24))
    tile_row = builder.lshr(builder.mul(view, splat8(builder, magic)), lanes8(16))
    return view, tile_row


@intrinsic
def gather8(  # type: ignore[no-untyped-def]
    typingctx, even, odd, dx, inv, n_views, magic, view_step, row_step, base, columns, x,
    flat, out_row, at,
):  # fmt: skip
    """``out_row[at + 3·j] = flat[address of pixel x + j]`` for ``j < 8``, one channel.

    The addresses as :func:`pattern_address` computes them, on 32-bit lanes with
    wraparound: lane ``j`` starts from ``even`` or ``odd`` (the row's phase for even or
    odd columns, ``Q + x·dx``; they differ only with Gen3 cells; ``x`` is even; only the
    low 32 bits count) plus ``j·dx``; each lane then
    moves to a general register for its load (``vmovd``/``vpextrd``: vector-unit work,
    which leaves the load ports to the quilt reads; a store to a buffer and a reload
    measured 25 % slower on the Portrait).
    """
    signature = types.void(
        even, odd, dx, inv, n_views, magic, view_step, row_step, base, columns, x, flat,
        out_row, at,
    )  # fmt: skip

    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        (even_v, odd_v, dx_v, inv_v, n_v, magic_v, view_v, row_v, base_v) = args[:9]
        col_v, x_v, flat_v, out_v, at_v = args[9:]

        def splat(value: Any) -> Any:
            return splat8(builder, value)

        view, tile_row = lane_views(builder, even_v, odd_v, dx_v, inv_v, n_v, magic_v)
        offset = builder.sub(builder.mul(view, splat(view_v)), builder.mul(tile_row, splat(row_v)))
        offset = builder.add(offset, splat(base_v))
        column_array = context.make_array(sig.args[9])(context, builder, col_v)
        column_pointer = builder.bitcast(builder.gep(column_array.data, [x_v]), _V8.as_pointer())
        offset = builder.add(offset, builder.load(column_pointer, align=4))
        source = context.make_array(sig.args[11])(context, builder, flat_v).data
        target = context.make_array(sig.args[12])(context, builder, out_v).data
        for lane in range(8):
            # Addresses are never negative (inside the quilt): zero-extended for free.
            address = builder.zext(builder.extract_element(offset, ir.Constant(_I32, lane)), _I64)
            value = builder.load(builder.gep(source, [address]))
            builder.store(
                value, builder.gep(target, [builder.add(at_v, ir.Constant(at_v.type, 3 * lane))])
            )
        return context.get_dummy_value()

    return signature, codegen


@intrinsic
def prefetch(typingctx, array, index):  # type: ignore[no-untyped-def]
    """Ask for the cache line of ``array[index]`` (``llvm.prefetch``: read, keep in all
    levels; a hint that never faults)."""
    signature = types.void(array, index)

    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        data = context.make_array(sig.args[0])(context, builder, args[0]).data
        byte_pointer = ir.IntType(8).as_pointer()
        pointer = builder.bitcast(builder.gep(data, [args[1]]), byte_pointer)
        function_type = ir.FunctionType(ir.VoidType(), [byte_pointer, _I32, _I32, _I32])
        function = builder.module.globals.get("llvm.prefetch.p0")
        if function is None:
            function = ir.Function(builder.module, function_type, "llvm.prefetch.p0")
        read, all_levels, data_cache = (ir.Constant(_I32, n) for n in (0, 3, 1))
        builder.call(function, [pointer, read, all_levels, data_cache])
        return context.get_dummy_value()

    return signature, codegen


@numba.njit(cache=True, inline="always")
def pattern_view(phase: int, inv: int, n_views: int) -> int:
    """The pattern's view for fixed-point phase ``phase``: ``((P xor inv) >> 8)·N >> 24``."""
    high = ((phase ^ inv) & 0xFFFFFFFF) >> 8
    return (high * n_views) >> 24


@numba.njit(cache=True, inline="always")
def pattern_address(
    phase: int,
    inv: int,
    n_views: int,
    magic: int,
    view_step: int,
    row_step: int,
    base: int,
    column: int,
) -> int:
    """One subpixel's address, as :func:`gather8` computes it (exact in int64)."""
    view = pattern_view(phase, inv, n_views)
    tile_row = (view * magic) >> 16
    return base + view * view_step - tile_row * row_step + column


@numba.njit(parallel=True, cache=True, nogil=True, boundscheck=False)
def gather_pattern(
    flat: NDArray[np.generic],
    row_bases: NDArray[np.int64],
    row_phases: NDArray[np.int64],
    columns: NDArray[np.int32],
    dx: int,
    inv: int,
    n_views: int,
    magic: int,
    view_step: int,
    row_step: int,
    patch_starts: NDArray[np.int64],
    patch_positions: NDArray[np.int64],
    patch_addresses: NDArray[np.int64],
    tile_offsets: NDArray[np.int64],
    tile_span: int,
    prefetch_rows: int,
    out: NDArray[np.generic],
) -> None:
    """Nearest interlace without a per-subpixel table (see the module docstring).

    Shapes: ``flat (Hq·Wq·3,)``, ``row_bases (H,)``, ``row_phases (H, 3, 2)`` (``Q`` by
    output channel and column parity: ``P = Q + x·dx``),
    ``columns (3, W)`` int32 (texel column offset plus ``o``), ``patch_starts (H + 1,)``
    and, per patched subpixel, ``patch_positions`` (``3·x + o`` in its row) and
    ``patch_addresses`` (the reference's address), ``tile_offsets (N,)`` (each view's
    texel row from ``row_bases``' view 0), ``out (H, W, 3)``.

    Each row also prefetches a quarter of the quilt lines that row ``y + prefetch_rows``
    reads (``tile_span`` samples of each view's texel row; 0: none): one output row
    reads 45 texel rows at 4K, too many streams for the hardware prefetcher (1 thread,
    CPU: 22.3–23.3 against 24.4–27.2 ms without, docs/benchmarks.md).
    """
    height, width, _ = out.shape
    body = width - width % 8
    tasks = (height + ROWS_PER_TASK - 1) // ROWS_PER_TASK
    rows = out.reshape(height, width * 3)
    for task in numba.prange(tasks):
        for y in range(task * ROWS_PER_TASK, min((task + 1) * ROWS_PER_TASK, height)):
            base = row_bases[y]
            if prefetch_rows > 0 and y + prefetch_rows < height:
                ahead = row_bases[y + prefetch_rows]
                for tile in range(tile_offsets.shape[0]):
                    line = ahead + tile_offsets[tile]
                    for offset in range((y % 4) * 64, tile_span, 256):
                        prefetch(flat, line + offset)
            row = rows[y]
            for o in range(3):
                even, odd = row_phases[y, o, 0], row_phases[y, o, 1]
                row_columns = columns[o]
                for x in range(0, body, 8):
                    gather8(
                        even + x * dx, odd + x * dx, dx, inv, n_views, magic, view_step,
                        row_step, base, row_columns, x, flat, row, 3 * x + o,
                    )  # fmt: skip
                for x in range(body, width):
                    address = pattern_address(
                        row_phases[y, o, x & 1] + x * dx, inv, n_views, magic, view_step,
                        row_step, base, row_columns[x],
                    )  # fmt: skip
                    # uint64: numba then skips the negative-index wraparound test.
                    row[3 * x + o] = flat[np.uint64(address)]
            for patch in range(patch_starts[y], patch_starts[y + 1]):
                row[patch_positions[patch]] = flat[np.uint64(patch_addresses[patch])]


@numba.njit(cache=True, inline="always")
def reference_view(
    x: int,
    y: int,
    channel: int,
    cell: int,
    cells: NDArray[np.float64],
    width: int,
    height: int,
    subp: float,
    tilt: float,
    pitch: float,
    center: float,
    inv_view: bool,
    n_views: int,
) -> int:
    """The reference's nearest view of one subpixel: the float64 operations of
    :func:`~conversion.interlace.reference.lens_phase` and
    :func:`~conversion.interlace.reference.nearest_views`, in their order (so the same
    value, ties included). ``cell`` < 0: no Gen3 cells, else the pixel's cell, a row of
    ``cells (n, 6)`` (px offsets)."""
    u = (x + 0.5) / width
    v = 1.0 - (y + 0.5) / height
    if cell < 0:
        z = ((u + channel * subp) + v * tilt) * pitch - center
    else:
        u_c = u + cells[cell, 2 * channel] / width
        v_c = v + cells[cell, 2 * channel + 1] / height
        z = (u_c + v_c * tilt) * pitch - center
    f = z - np.floor(z)
    if inv_view:
        f = 1.0 - f
    return int(min(np.floor(f * n_views), n_views - 1))


#: Columns screened at once for subpixels near a view boundary (a branch-free loop).
SCREEN_BLOCK = 64


@numba.njit(cache=True, inline="always")
def _row_patches(
    y: int,
    row_phases: NDArray[np.int64],
    sources: NDArray[np.int64],
    dx: int,
    inv: int,
    n_views: int,
    margin: int,
    lens: NDArray[np.float64],
    row_cells: NDArray[np.int64],
    cells: NDArray[np.float64],
    width: int,
    height: int,
    positions: NDArray[np.int64],
    exact_views: NDArray[np.int64],
    at: int,
    store: bool,
) -> int:
    """Check row ``y``: every subpixel whose pattern value ``(h·N) mod 2**24`` is within
    ``margin`` of a view boundary gets the reference's view; where it differs, a patch
    (stored from ``at`` when ``store``, ascending ``3·x + o``). Returns ``at`` plus the
    patches found."""
    subp, tilt, pitch, center = lens[0], lens[1], lens[2], lens[3]
    # n_views <= 256: masked so that LLVM multiplies in 32-bit halves (vpmuludq).
    views = n_views & 0x1FF
    for block in range(0, width, SCREEN_BLOCK):
        stop = min(block + SCREEN_BLOCK, width)
        near = False
        for o in range(3):
            for parity in range(2):
                start = row_phases[y, o, parity]
                for x in range(block + parity, stop, 2):  # branch-free: vectorised
                    phase = ((start + x * dx) ^ inv) & 0xFFFFFFFF
                    scaled = ((phase >> 8) * views) & 0xFFFFFF
                    near |= (scaled <= margin) | (scaled >= 0x1000000 - margin)
        if not near:
            continue
        for x in range(block, stop):
            for o in range(3):
                phase = row_phases[y, o, x & 1] + x * dx
                scaled = ((((phase ^ inv) & 0xFFFFFFFF) >> 8) * views) & 0xFFFFFF
                if margin < scaled < 0x1000000 - margin:
                    continue
                view = reference_view(
                    x, y, sources[o], row_cells[y, x & 1], cells, width, height, subp, tilt,
                    pitch, center, inv != 0, n_views,
                )  # fmt: skip
                if view != pattern_view(phase, inv, n_views):
                    if store:
                        positions[at] = 3 * x + o
                        exact_views[at] = view
                    at += 1
    return at


@numba.njit(cache=True, nogil=True, boundscheck=False)
def pattern_patches(
    row_phases: NDArray[np.int64],
    sources: NDArray[np.int64],
    dx: int,
    inv: int,
    n_views: int,
    margin: int,
    lens: NDArray[np.float64],
    row_cells: NDArray[np.int64],
    cells: NDArray[np.float64],
    width: int,
    rows: NDArray[np.int64],
    positions: NDArray[np.int64],
    exact_views: NDArray[np.int64],
    store: bool,
) -> None:
    """Find the subpixels where the pattern's view is not the reference's (plan time).

    Only subpixels within ``margin`` (2**-24 view units) of a view boundary are computed
    the reference's way; ``margin`` bounds the pattern's error (``fast._pattern_margin``).
    ``lens`` is ``(subp, tilt, pitch', center)``; ``sources[o]`` the physical channel of
    output channel ``o``; ``row_cells (H, 2)`` the Gen3 cell of even and odd columns of
    each row (−1: no cells), ``cells (n, 6)`` their offsets. With ``store`` False,
    ``rows[y]`` gets the count of row ``y`` (``rows (H,)``); with ``store`` True, ``rows``
    are the starts ``(H + 1,)`` and the patches are written: ``positions`` (``3·x + o``,
    ascending in each row) and the reference's views. One kernel for both passes: one
    cached load fewer; serial: 7 ms of CPU on the Portrait against 20 ms for a
    ``prange`` over two threads (their spin-waits counted), and a quicker load.
    """
    height = rows.shape[0] - 1 if store else rows.shape[0]
    for y in range(height):
        if not store:
            rows[y] = _row_patches(
                y, row_phases, sources, dx, inv, n_views, margin, lens, row_cells, cells,
                width, height, positions, exact_views, 0, False,
            )  # fmt: skip
        elif rows[y + 1] > rows[y]:  # most rows have none
            _row_patches(
                y, row_phases, sources, dx, inv, n_views, margin, lens, row_cells, cells,
                width, height, positions, exact_views, rows[y], True,
            )  # fmt: skip
