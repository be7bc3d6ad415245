"""Benchmark of the interlacer: speed of each method against its accuracy and a memory floor.

Run it as ``lfd bench interlace [--json] [--repeat N] [--chart PATH]``; this module does
the measuring and has no output of its own.

Cases (:data:`CASES`)
---------------------
- ``4k-5x9``: a 4096×4096 5×9 quilt to a 3840×2160 panel, the 15.6" Gen1 nominal lens
  (pitch 50.07143783569336, slope −7.7, center 0, DPI 283, invView 1;
  LKG-Toolkit template, `looking-glass-notes.md` §5.4).
- ``portrait-8x6``: a 3360×3360 8×6 quilt to 1536×2048, the Looking Glass Portrait
  calibration LKG-PORT-05935 (pitch 52.56046553048362, slope −7.1423088016812,
  center 0.47345216539737284, DPI 324, invView 1).

What is measured
----------------
For each case, method (``reference``, ``numpy`` gather fallback, ``numba`` kernel) and
filter (``nearest``, ``linear``): the median time per frame over ``repeat`` frames
after one warm-up frame, with the one-time plan build (``precompute_ms``) and the first
call (``first_call_ms``: numba compile or cache load) reported separately (numba
nearest runs the table-free pattern gather on every frame, its tables in
``precompute_ms``; where a plan's index table serves from the second frame on, it is in
``precompute_ms`` and ``single_frame_ms`` is the kernel of a plan's first frame); the error
against the reference (max and mean absolute difference in code values, and the share
of subpixels that differ); and, in the same process, the **floor**: the median time to
copy the output's bytes between two pre-faulted buffers (:func:`numpy.copyto`), the
least any interlacer that writes the image must spend (issue 12 §6: an earlier floor
also copied the quilt, which no interlacer does); the faster of a one-thread and a
two-thread copy (``floor_threads`` says which), since the numba kernel uses every core. ``ratio = ms_per_frame / floor_ms``. Each result also records the
1-minute load average when it was taken: other processes on the machine slow the
parallel kernel first (it waits for its slowest thread).

The reference is timed over ``min(repeat, reference_repeat)`` frames (it is ~100×
slower and has no precompute). ``threads`` sets numba's threads (1: the floor is the
one-thread copy), and every result names the CPU (``cpu``: ``model name`` and
``model``; ratios differ between CPU models).

:func:`measure_kernel_variants` (``lfd bench interlace --kernels``) times the nearest
kernels themselves in one process: the pattern gather with and without its prefetch,
the view-table kernel and the index-table kernel, against the same floor, by CPU and
wall time, as minima over interleaved rounds (with ``--threads 1``: the one-core
comparison that other jobs on a shared machine disturb least).

Public API
----------
- :class:`BenchCase`, :data:`CASES`
- :class:`BenchResult` (``as_json() -> dict``)
- :func:`run_interlace_bench` ``(cases=None, *, repeat=10, threads=None, ...) -> list[BenchResult]``
- :class:`KernelVariant`, :data:`KERNEL_VARIANTS`, :func:`measure_kernel_variants`
  ``(cases=None, *, rounds=5, frames=3, threads=None) -> list[KernelVariant]``
- :func:`cpu_model` ``() -> str``, :func:`set_threads` ``(threads) -> int``
- :func:`write_chart` ``(results, path) -> Path`` (needs matplotlib)
"""

from __future__ import annotations

import functools
import os
import statistics
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from conversion.interlace.fast import (
    InterlacePlan,
    index_table,
    interlace_fast,
    numba_available,
    pattern_tables,
    plan_for,
)
from conversion.interlace.reference import interlace_reference
from conversion.quilt import QuiltLayout
from lfd.errors import BackendUnavailableError
from lfd.profiles.render import (
    RenderParameters,
    channel_source_indices,
    effective_pitch,
    subpixel_width,
    tilt,
)

__all__ = [
    "CASES",
    "METHODS",
    "BenchCase",
    "BenchResult",
    "KernelVariant",
    "cpu_model",
    "lens_parameters",
    "measure_kernel_variants",
    "run_interlace_bench",
    "set_threads",
    "write_chart",
]

#: Methods measured: the float64 reference, the numpy gather fallback, the numba kernel.
METHODS: tuple[str, ...] = ("reference", "numpy", "numba")
FILTERS: tuple[str, ...] = ("nearest", "linear")


def lens_parameters(
    *,
    pitch: float,
    slope: float,
    center: float,
    dpi: float,
    width: int,
    height: int,
    inv_view: bool,
    flip_image_x: bool = False,
    flip_subp: bool = False,
) -> RenderParameters:
    """RenderParameters from raw Looking Glass calibration fields (no profile needed)."""
    red_index, blue_index = channel_source_indices(flip_subp)
    return RenderParameters(
        width=width,
        height=height,
        pitch=effective_pitch(pitch, width, dpi, slope),
        tilt=tilt(width, height, slope, flip_image_x),
        subp=subpixel_width(width),
        center=center,
        inv_view=inv_view,
        red_index=red_index,
        blue_index=blue_index,
    )


@dataclass(frozen=True)
class BenchCase:
    """One benchmark case: a quilt layout and a panel."""

    name: str
    layout: QuiltLayout
    params: RenderParameters


CASES: dict[str, BenchCase] = {
    "4k-5x9": BenchCase(
        "4k-5x9",
        QuiltLayout(5, 9, 4096, 4096),
        lens_parameters(
            pitch=50.07143783569336,
            slope=-7.7,
            center=0.0,
            dpi=283.0,
            width=3840,
            height=2160,
            inv_view=True,
        ),
    ),
    "portrait-8x6": BenchCase(
        "portrait-8x6",
        QuiltLayout(8, 6, 3360, 3360, 0.75),
        lens_parameters(
            pitch=52.56046553048362,
            slope=-7.1423088016812,
            center=0.47345216539737284,
            dpi=324.0,
            width=1536,
            height=2048,
            inv_view=True,
        ),
    ),
}


@dataclass(frozen=True)
class BenchResult:
    """One measured (case, method, filter)."""

    case: str
    width: int
    height: int
    method: str
    filter: str
    ms_per_frame: float
    single_frame_ms: float
    floor_ms: float
    floor_threads: int
    ratio: float
    precompute_ms: float
    first_call_ms: float
    repeat: int
    max_abs_error: int
    mean_abs_error: float
    mismatch_fraction: float
    quilt: str
    threads: int
    load_average: float
    cpu: str

    def as_json(self) -> dict[str, Any]:
        """The result as a JSON-ready dict (keys as the attribute names)."""
        return asdict(self)


@functools.cache
def cpu_model() -> str:
    """``model name`` and ``model`` of the first CPU in ``/proc/cpuinfo`` (speed ratios
    differ between CPU models, issue 12 §6), e.g. ``"AMD EPYC, model 1"``; ``"unknown"``
    where there is no such file."""
    fields: dict[str, str] = {}
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as cpuinfo:
            for line in cpuinfo:
                key, _, value = line.partition(":")
                key = key.strip()
                if key in ("model name", "model") and key not in fields:
                    fields[key] = value.strip()
                if not line.strip() and fields:
                    break
    except OSError:
        return "unknown"
    if not fields:
        return "unknown"
    return f"{fields.get('model name', '?')}, model {fields.get('model', '?')}"


def set_threads(threads: int | None) -> int:
    """Use ``threads`` numba threads from now on (None: leave as is); returns the count.

    Raises
    ------
    ValueError
        ``threads`` is below 1 or above numba's maximum (the CPU count).
    """
    if not numba_available():
        return 1
    import numba

    if threads is not None:
        if not 1 <= threads <= numba.config.NUMBA_NUM_THREADS:
            raise ValueError(f"threads must be 1..{numba.config.NUMBA_NUM_THREADS}, not {threads}")
        numba.set_num_threads(threads)
    return int(numba.get_num_threads())


def _median_ms(function: Callable[[], object], repeat: int) -> float:
    samples = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        samples.append((time.perf_counter() - start) * 1e3)
    return statistics.median(samples)


def _significant(value: float, digits: int = 5) -> float:
    """``value`` rounded to ``digits`` significant digits (a fixed number of decimals would
    flatten the sub-microsecond floors of tiny cases)."""
    return float(f"{value:.{digits}g}")


def _floor_ms(out: NDArray[Any], repeat: int, max_threads: int = 2) -> tuple[float, int]:
    """Median time to copy the output's bytes between two pre-faulted buffers, and threads.

    The least any interlacer must spend: it writes every byte of the image once, and a
    copy also reads as many (the quilt's reads are served mostly from cache, since one
    output row touches one texel row per tile). Both buffers are written before timing
    so that no page fault is counted. The copy runs on one thread and on two (each
    copying half; :func:`numpy.copyto` releases the GIL), and the faster is the floor,
    since the numba kernel may use both cores too (issue 12 §6).

    Returns
    -------
    tuple[float, int]
        The floor in ms and the thread count (1 or 2) that gave it.
    """
    source, target = np.empty_like(out), np.empty_like(out)
    source.fill(1)
    target.fill(0)
    halves = np.array_split(source.reshape(-1), 2), np.array_split(target.reshape(-1), 2)

    def copy() -> None:
        np.copyto(target, source)

    def copy_two_threads() -> None:
        helper = threading.Thread(target=np.copyto, args=(halves[1][1], halves[0][1]))
        helper.start()
        np.copyto(halves[1][0], halves[0][0])
        helper.join()

    copy()
    samples = max(repeat, 5)
    one = _median_ms(copy, samples)
    if max_threads < 2:  # a one-thread run is held to a one-thread copy
        return one, 1
    copy_two_threads()
    two = _median_ms(copy_two_threads, samples)
    return (one, 1) if one <= two else (two, 2)


def _single_frame_ms(
    plan: InterlacePlan, quilt: NDArray[np.uint8], out: NDArray[np.uint8], repeat: int
) -> float | None:
    """Median ms of the kernel a plan's *first* frame runs (numba nearest: the offset tables).

    From the second frame on, :func:`~conversion.interlace.fast.interlace_fast` gathers
    through the plan's index table (``ms_per_frame``); a single picture only ever runs
    this path. None for other methods and filters (both paths are the same).
    """
    if plan.backend != "numba" or plan.filter != "nearest" or plan.views is None:
        return None
    from conversion.interlace import _kernels

    flat = quilt.reshape(-1)
    tables = (plan.views, plan.row_offsets, plan.column_offsets, plan.view_offsets)
    return _median_ms(lambda: _kernels.gather_nearest(flat, *tables, out), repeat)


def _threads() -> int:
    if numba_available():
        import numba

        return int(numba.get_num_threads())
    return 1


def run_interlace_bench(
    cases: Iterable[str | BenchCase] | None = None,
    *,
    repeat: int = 10,
    methods: Sequence[str] = METHODS,
    filters: Sequence[str] = FILTERS,
    reference_repeat: int = 1,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
    threads: int | None = None,
) -> list[BenchResult]:
    """Measure the interlacer.

    Parameters
    ----------
    cases
        Names from :data:`CASES` or :class:`BenchCase` objects (all of :data:`CASES`
        when None).
    repeat
        Timed frames per fast method (the median is reported), after one warm-up frame.
    methods
        Subset of :data:`METHODS`. ``numba`` is skipped (not an error) when numba is
        missing. The reference output is always computed (it is what errors are
        measured against).
    filters
        Subset of ``("nearest", "linear")``.
    reference_repeat
        Timed frames for the reference (capped by ``repeat``).
    seed
        Seed of the random uint8 quilt content.
    progress
        Called with a short label before each measurement (for a progress display).
    threads
        numba threads (:func:`set_threads`; None: numba's default, one per CPU). With 1
        the floor is the one-thread copy.

    Returns
    -------
    list[BenchResult]
        One per (case, method, filter), in that order.

    Raises
    ------
    KeyError
        An unknown case name.
    """
    if repeat < 1:
        raise ValueError(f"repeat must be at least 1, not {repeat}")
    set_threads(threads)
    rng = np.random.default_rng(seed)
    results = []
    for item in list(cases) if cases is not None else list(CASES):
        case = item if isinstance(item, BenchCase) else CASES[item]
        layout = case.layout
        quilt = rng.integers(0, 256, (layout.height, layout.width, 3), dtype=np.uint8)
        results += _measure_case(
            case, quilt, repeat, methods, filters, reference_repeat, progress or (lambda _: None)
        )
        plan_for.cache_clear()  # free this case's tables before the next case
    return results


def _measure_case(
    case: BenchCase,
    quilt: NDArray[np.uint8],
    repeat: int,
    methods: Sequence[str],
    filters: Sequence[str],
    reference_repeat: int,
    progress: Callable[[str], None],
) -> list[BenchResult]:
    params, layout = case.params, case.layout
    out = np.empty((params.height, params.width, 3), dtype=np.uint8)
    floor, floor_threads = _floor_ms(out, repeat, _threads())
    results = []
    for filter in filters:
        progress(f"{case.name} reference {filter}")
        reference_frame = functools.partial(
            interlace_reference, quilt, params, layout, filter=filter, out=out
        )
        start = time.perf_counter()
        reference_frame()
        reference_first_ms = (time.perf_counter() - start) * 1e3
        reference = out.copy()
        for method in methods:
            if method == "numba" and not numba_available():
                continue
            if method == "reference":
                count = max(1, min(repeat, reference_repeat))
                precompute_ms, first_call_ms = 0.0, reference_first_ms
                ms = first_call_ms if count == 1 else _median_ms(reference_frame, count)
                single_ms = ms
                np.copyto(out, reference)
            else:
                progress(f"{case.name} {method} {filter}")
                plan_for.cache_clear()
                index_table.cache_clear()
                pattern_tables.cache_clear()
                start = time.perf_counter()
                pattern = None
                if method == "numba" and filter == "nearest":
                    pattern = pattern_tables(params, layout)
                if pattern is None:
                    plan = plan_for(params, layout, filter, method)
                    index_table(plan)  # built by a plan's second frame (numba nearest only)
                else:  # every frame through the pattern: no plan tables at all
                    plan = InterlacePlan(backend=method, filter=filter)
                precompute_ms = (time.perf_counter() - start) * 1e3
                frame = functools.partial(
                    interlace_fast, quilt, params, layout, filter=filter, out=out, backend=method
                )
                start = time.perf_counter()
                frame()  # warm-up: numba compiles or loads its cache here
                first_call_ms = (time.perf_counter() - start) * 1e3
                single = _single_frame_ms(plan, quilt, out, repeat)
                frame()  # a second warm-up: the index-table kernel loads here
                count = repeat
                ms = _median_ms(frame, repeat)
                single_ms = ms if single is None else single
            difference = np.abs(out.astype(np.int32) - reference.astype(np.int32))
            results.append(
                BenchResult(
                    case=case.name,
                    width=params.width,
                    height=params.height,
                    method=method,
                    filter=filter,
                    ms_per_frame=_significant(ms),
                    single_frame_ms=_significant(single_ms),
                    floor_ms=_significant(floor),
                    floor_threads=floor_threads,
                    ratio=_significant(ms / floor),
                    precompute_ms=round(precompute_ms, 1),
                    first_call_ms=round(first_call_ms, 1),
                    repeat=count,
                    max_abs_error=int(difference.max()),
                    mean_abs_error=float(difference.mean()),
                    mismatch_fraction=float(np.count_nonzero(difference) / difference.size),
                    quilt=f"{layout.width}x{layout.height} {layout.columns}x{layout.rows}",
                    threads=_threads() if method == "numba" else 1,
                    load_average=round(os.getloadavg()[0], 2),
                    cpu=cpu_model(),
                )
            )
    return results


@dataclass(frozen=True)
class KernelVariant:
    """One nearest gather kernel (or the floor) of :func:`measure_kernel_variants`."""

    case: str
    variant: str
    cpu_ms: float
    wall_ms: float
    floor_cpu_ms: float
    floor_wall_ms: float
    cpu_ratio: float
    wall_ratio: float
    exact: bool
    threads: int
    rounds: int
    load_average: float
    cpu: str

    def as_json(self) -> dict[str, Any]:
        """The result as a JSON-ready dict (keys as the attribute names)."""
        return asdict(self)


#: The nearest kernels :func:`measure_kernel_variants` compares (name -> what it is).
KERNEL_VARIANTS: dict[str, str] = {
    "pattern": "table-free: per-row fixed-point phase, vector addresses, prefetch (shipped)",
    "pattern-no-prefetch": "the same without the quilt prefetch",
    "view-table": "uint8 view per subpixel + offset tables (gather_nearest; Gen3 cells)",
    "index-table": "uint32 flat index per subpixel (gather_indexed; Gen3 cells, frame 2 on)",
}


def _variant_runs(
    flat: NDArray[np.uint8],
    out: NDArray[np.uint8],
    plan: InterlacePlan,
    index: NDArray[np.uint32] | None,
    tables: Any,
) -> dict[str, Callable[[], object]]:
    """One frame of the floor and of each kernel variant that applies, as callables."""
    from conversion.interlace import _kernels
    from conversion.interlace.fast import _pattern_kernels

    source, target = np.ones_like(out), np.zeros_like(out)
    runs: dict[str, Callable[[], object]] = {"floor": functools.partial(np.copyto, target, source)}
    pattern = _pattern_kernels()
    if tables is not None and pattern is not None:
        arguments = tables.kernel_arguments()
        without = (*arguments[:-1], 0)  # prefetch_rows = 0
        runs["pattern"] = functools.partial(pattern.gather_pattern, flat, *arguments, out)
        runs["pattern-no-prefetch"] = functools.partial(pattern.gather_pattern, flat, *without, out)
    offsets = (plan.views, plan.row_offsets, plan.column_offsets, plan.view_offsets)
    runs["view-table"] = functools.partial(_kernels.gather_nearest, flat, *offsets, out)
    if index is not None:
        runs["index-table"] = functools.partial(
            _kernels.gather_indexed, flat, index, out.reshape(index.shape)
        )
    return runs


def measure_kernel_variants(
    cases: Iterable[str | BenchCase] | None = None,
    *,
    rounds: int = 5,
    frames: int = 3,
    threads: int | None = None,
    seed: int = 0,
) -> list[KernelVariant]:
    """CPU time of each nearest numba kernel against the output-copy floor, same process.

    Each round runs ``frames`` frames of every variant in turn (interleaved, so a busy
    spell of the machine hits all of them) and keeps each variant's fastest frame, by
    CPU time (``time.process_time``, all threads summed) and by wall time; the minima
    over ``rounds`` are reported. With ``threads=1`` (``numba.set_num_threads(1)``) the
    CPU figures compare the kernels' work on one core, which other jobs on the machine
    disturb least (docs/benchmarks.md).

    Returns
    -------
    list[KernelVariant]
        Per case: the floor, then :data:`KERNEL_VARIANTS` in order. Empty without numba.

    Raises
    ------
    KeyError
        An unknown case name.
    ValueError
        ``rounds`` or ``frames`` below 1, or a bad thread count.
    """
    if rounds < 1 or frames < 1:
        raise ValueError(f"rounds and frames must be at least 1, not {rounds}, {frames}")
    if not numba_available():
        return []
    count = set_threads(threads)
    rng = np.random.default_rng(seed)
    found: list[KernelVariant] = []
    for item in list(cases) if cases is not None else list(CASES):
        case = item if isinstance(item, BenchCase) else CASES[item]
        params, layout = case.params, case.layout
        quilt = rng.integers(0, 256, (layout.height, layout.width, 3), dtype=np.uint8)
        flat = quilt.reshape(-1)
        out = np.empty((params.height, params.width, 3), dtype=np.uint8)
        reference = interlace_reference(quilt, params, layout)
        plan = plan_for(params, layout, "nearest", "numba")
        index = index_table(plan)
        tables = pattern_tables(params, layout)
        runs = _variant_runs(flat, out, plan, index, tables)
        exact: dict[str, bool] = {}
        for name, run in runs.items():  # warm-up (numba loads its cache), and exactness
            out.fill(0)
            run()
            exact[name] = name == "floor" or bool(np.array_equal(out, reference))
        best = {name: [float("inf"), float("inf")] for name in runs}
        for _ in range(rounds):
            for name, run in runs.items():
                for _ in range(frames):
                    cpu, wall = time.process_time(), time.perf_counter()
                    run()
                    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
                    best[name][0] = min(best[name][0], cpu * 1e3)
                    best[name][1] = min(best[name][1], wall * 1e3)
        floor_cpu, floor_wall = best["floor"]
        for name, (cpu_ms, wall_ms) in best.items():
            found.append(
                KernelVariant(
                    case=case.name,
                    variant=name,
                    cpu_ms=_significant(cpu_ms),
                    wall_ms=_significant(wall_ms),
                    floor_cpu_ms=_significant(floor_cpu),
                    floor_wall_ms=_significant(floor_wall),
                    cpu_ratio=_significant(cpu_ms / max(floor_cpu, 1e-9)),
                    wall_ratio=_significant(wall_ms / floor_wall),
                    exact=exact[name],
                    threads=count,
                    rounds=rounds,
                    load_average=round(os.getloadavg()[0], 2),
                    cpu=cpu_model(),
                )
            )
        plan_for.cache_clear()
        index_table.cache_clear()
        pattern_tables.cache_clear()
    return found


def pyplot() -> Any:
    """``matplotlib.pyplot`` with the Agg backend; BackendUnavailableError without matplotlib."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as error:
        raise BackendUnavailableError(
            "matplotlib", hint="pip install matplotlib", reason=str(error)
        ) from error
    return plt


def write_chart(results: Sequence[BenchResult], path: str | os.PathLike[str]) -> Path:
    """Plot speed (ms per frame, log) against error vs the reference, one panel per case.

    Parameters
    ----------
    results
        From :func:`run_interlace_bench`.
    path
        PNG to write (atomically).

    Returns
    -------
    Path
        The written chart.

    Raises
    ------
    BackendUnavailableError
        matplotlib is not installed (``pip install matplotlib``; a dev/bench dependency).
    """
    plt = pyplot()
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    from conversion.imageio import write_image

    cases = list(dict.fromkeys(r.case for r in results))
    figure, axes = plt.subplots(1, len(cases), figsize=(7.0 * len(cases), 5.2), squeeze=False)
    markers = {"reference": "s", "numpy": "^", "numba": "o"}
    colours = {"nearest": "tab:blue", "linear": "tab:orange"}
    for axis, case in zip(axes[0], cases, strict=True):
        rows = [r for r in results if r.case == case]
        floor = rows[0].floor_ms
        for r in rows:
            axis.scatter(
                r.ms_per_frame,
                r.mismatch_fraction * 100.0,
                marker=markers.get(r.method, "x"),
                color=colours.get(r.filter, "grey"),
                s=80,
                label=f"{r.method} {r.filter}: {r.ms_per_frame:.1f} ms, max err {r.max_abs_error}",
            )
            if r.single_frame_ms != r.ms_per_frame:
                axis.scatter(
                    r.single_frame_ms,
                    r.mismatch_fraction * 100.0,
                    marker=markers.get(r.method, "x"),
                    facecolors="none",
                    edgecolors=colours.get(r.filter, "grey"),
                    s=80,
                    label=f"{r.method} {r.filter}, a plan's first frame: {r.single_frame_ms:.1f} ms",
                )
        axis.axvline(floor, color="black", linestyle=":", label=f"copy floor {floor:.1f} ms")
        axis.axvline(2.5 * floor, color="grey", linestyle="--", label="2.5 × floor (target)")
        axis.set_xscale("log")
        axis.xaxis.set_major_formatter(ScalarFormatter())
        axis.xaxis.set_minor_formatter(NullFormatter())
        axis.set_xlabel("ms per frame (median, log scale)")
        axis.set_ylabel("subpixels differing from the reference (%)")
        axis.set_title(f"{case}: {rows[0].width}x{rows[0].height} from {rows[0].quilt}")
        axis.grid(True, which="both", alpha=0.3)
        axis.legend(fontsize=7, loc="center right")
    figure.suptitle("Interlacer: speed against accuracy (lower left is better)")
    figure.tight_layout()
    figure.canvas.draw()
    image = np.asarray(figure.canvas.buffer_rgba())[:, :, :3].copy()
    plt.close(figure)
    return write_image(path, image)
