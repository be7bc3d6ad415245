"""Benchmark of the YUV interlace's two nearest kernels: the table-free one against the view table.

Run it as ``lfd bench interlace --yuv-kernels [--json] [--rounds N] [--repeat N]
[--case NAME]... [--video PATH] [--chart PATH]``; this module does the measuring.

What is measured, per case of :data:`conversion.bench_interlace.CASES` (the Portrait's
3360² 8×6 quilt to 1536×2048, a 4096² 5×9 quilt to 3840×2160) and per kind of planes
(random 4:2:0 codes, and, with ``video``, a real picture: the first frame of the video
resized into every tile and converted to 4:2:0 by OpenCV, so that its code pairs cluster as
a real frame's do):

- each kernel's frame, **by CPU time** (``time.process_time``: all threads' core ms,
  the figure playback's accounting adds up) and by wall time, on 1 thread and on 2
  (``numba.set_num_threads``), minima over ``rounds`` interleaved rounds of ``frames``
  frames each (every kernel and thread count in each round, so a busy spell of the
  machine hits all of them);
- in the same process and rounds, the **floor**: a copy of the output's bytes between
  two pre-faulted buffers (:func:`numpy.copyto`), on 1 thread and on 2 (each copying
  half); a kernel's ratio is to the floor of the same thread count;
- the CPU time to build each kernel's tables for a new panel (caches cleared, minimum
  over the rounds) and the memory they hold while cached;
- exactness: each kernel's image against ``interlace_reference(yuv_to_rgb_reference(y,
  u, v), ...)`` (subpixels that differ).

Public API
----------
- :data:`YUV_KERNELS`, :class:`YuvKernelTiming`
- :func:`measure_yuv_kernels` ``(cases=None, *, rounds=5, frames=3, video=None, seed=0)``
- :func:`write_yuv_kernel_chart` ``(timings, path) -> Path`` (needs matplotlib)
"""

from __future__ import annotations

import functools
import os
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from conversion.bench_interlace import (
    CASES,
    BenchCase,
    _significant,
    cpu_model,
    pyplot,
    set_threads,
)
from conversion.interlace import fast, fast_yuv
from conversion.interlace.gpu import yuv_to_rgb_reference
from conversion.interlace.reference import interlace_reference
from conversion.quilt import QuiltLayout
from lfd.errors import InputError

__all__ = ["YUV_KERNELS", "YuvKernelTiming", "measure_yuv_kernels", "write_yuv_kernel_chart"]

#: The kernels compared (name -> what it is).
YUV_KERNELS: dict[str, str] = {
    "pattern": "table-free: views from the per-row fixed-point phase, flat plane offsets (shipped)",
    "view-table": "uint8 view per subpixel + int64 texel tables (gather_nearest_yuv, the "
    "fallback; the same conversion)",
}

#: Thread counts each kernel and the floor run on.
THREADS: tuple[int, ...] = (1, 2)

Planes = tuple[NDArray[np.uint8], NDArray[np.uint8], NDArray[np.uint8]]


@dataclass(frozen=True)
class YuvKernelTiming:
    """One kernel (or the floor) on one case, kind of planes and thread count."""

    case: str
    planes: str
    kernel: str
    threads: int
    cpu_ms: float
    wall_ms: float
    floor_cpu_ms: float
    floor_wall_ms: float
    cpu_ratio: float
    wall_ratio: float
    build_cpu_ms: float
    tables_bytes: int
    differing_subpixels: int
    rounds: int
    frames: int
    load_average: float
    cpu: str

    def as_json(self) -> dict[str, Any]:
        """The timing as a JSON-ready dict (keys as the attribute names)."""
        return asdict(self)


def random_planes(layout: QuiltLayout, rng: np.random.Generator) -> Planes:
    """Random 4:2:0 planes of a quilt's size (every code pair equally likely)."""
    luma = rng.integers(0, 256, (layout.height, layout.width), dtype=np.uint8)
    size = ((layout.height + 1) // 2, (layout.width + 1) // 2)
    return luma, rng.integers(0, 256, size, np.uint8), rng.integers(0, 256, size, np.uint8)


def picture_planes(video: str | os.PathLike[str], layout: QuiltLayout) -> Planes:
    """4:2:0 planes of a quilt with the video's first frame resized into every tile.

    Raises
    ------
    InputError
        The video has no frame, or the quilt has an odd size (OpenCV's I420 needs even).
    """
    import cv2

    from conversion.video_io import read_frames

    frames = read_frames(video)
    try:
        frame = next(frames, None)
    finally:
        frames.close()  # closes the file
    if frame is None or frame.rgb is None:
        raise InputError(f"{video}: no frame to make the benchmark's picture from")
    if layout.width % 2 or layout.height % 2:
        raise InputError(f"a picture quilt needs an even size, not {layout.width}x{layout.height}")
    tile = cv2.resize(
        frame.rgb, (layout.tile_width, layout.tile_height), interpolation=cv2.INTER_AREA
    )
    quilt = np.zeros((layout.height, layout.width, 3), np.uint8)
    for row in range(layout.rows):
        for column in range(layout.columns):
            top, left = row * layout.tile_height, column * layout.tile_width
            # Each tile shifted a little, as the views of a scene are.
            view = np.roll(tile, 4 * (row * layout.columns + column), axis=1)
            quilt[top : top + layout.tile_height, left : left + layout.tile_width] = view
    i420 = cv2.cvtColor(quilt, cv2.COLOR_RGB2YUV_I420)
    height, width = layout.height, layout.width
    chroma = (height // 2, width // 2)
    samples = chroma[0] * chroma[1]
    after_luma = i420[height:].reshape(-1)  # U's samples, then V's
    u, v = after_luma[:samples].reshape(chroma), after_luma[samples:].reshape(chroma)
    return np.ascontiguousarray(i420[:height]), u.copy(), v.copy()


def _kernel_runs(planes: Planes, case: BenchCase, out: NDArray[np.uint8]) -> dict[str, Any]:
    """One frame of each kernel, as callables (tables built here, outside the timing)."""
    kernels = fast_yuv._yuv_kernels()
    params, layout = case.params, case.layout
    colour = fast_yuv._colour_tables("bt709", "tv")
    texels = fast_yuv._pattern_texels(params, layout)
    flat = fast_yuv._flat_planes(*planes)
    if texels is None or not fast_yuv._offsets_fit_int32(flat):  # pragma: no cover - real
        raise AssertionError(f"{case.name}: the table-free kernel does not apply")
    tables = fast_yuv._texel_tables(params, layout)
    old_tables = (tables.views, tables.rows, tables.columns, tables.tops, tables.lefts)
    return {
        "pattern": functools.partial(
            kernels.gather_pattern_yuv, *flat, 1, *texels.kernel_arguments(), colour, out
        ),
        "view-table": functools.partial(
            kernels.gather_nearest_yuv, *flat, 1, *old_tables, colour, out
        ),
    }


def _floor_runs(out: NDArray[np.uint8]) -> dict[int, Callable[[], None]]:
    """The output copy on 1 thread and on 2 (halves), between pre-faulted buffers."""
    source, target = np.ones_like(out), np.zeros_like(out)
    halves = np.array_split(source.reshape(-1), 2), np.array_split(target.reshape(-1), 2)

    def copy_two_threads() -> None:
        helper = threading.Thread(target=np.copyto, args=(halves[1][1], halves[0][1]))
        helper.start()
        np.copyto(halves[1][0], halves[0][0])
        helper.join()

    return {1: functools.partial(np.copyto, target, source), 2: copy_two_threads}


def _build_cpu_ms(case: BenchCase) -> dict[str, float]:
    """CPU ms to build each kernel's tables from empty caches (what a new panel costs)."""
    params, layout = case.params, case.layout
    found = {}
    for kernel, build in (
        ("pattern", fast_yuv._pattern_texels),
        ("view-table", fast_yuv._texel_tables),
    ):
        for cache in (fast.plan_for, fast.pattern_tables, fast_yuv._pattern_texels):
            cache.cache_clear()
        fast_yuv._texel_tables.cache_clear()
        start = time.process_time()
        build(params, layout)
        found[kernel] = (time.process_time() - start) * 1e3
    return found


def _tables_bytes(case: BenchCase) -> dict[str, int]:
    """Memory each kernel's cached tables hold: the pattern's (its own and the RGB
    pattern's), or the plan (view table and offsets) plus the texel tables."""
    params, layout = case.params, case.layout
    texels = fast_yuv._pattern_texels(params, layout)
    tables = fast_yuv._texel_tables(params, layout)
    plan = fast.plan_for(params, layout, "nearest", "numba")
    assert texels is not None
    extra = (tables.rows, tables.columns, tables.tops, tables.lefts)
    return {"pattern": texels.nbytes, "view-table": plan.nbytes + sum(a.nbytes for a in extra)}


def measure_yuv_kernels(
    cases: Iterable[str | BenchCase] | None = None,
    *,
    rounds: int = 5,
    frames: int = 3,
    video: str | os.PathLike[str] | None = None,
    seed: int = 0,
) -> list[YuvKernelTiming]:
    """Time both YUV kernels and the floor on 1 and 2 threads (see the module docstring).

    Parameters
    ----------
    cases
        Names from :data:`conversion.bench_interlace.CASES` or cases (all when None).
    rounds, frames
        Interleaved rounds, and frames of each kernel and thread count per round.
    video
        A video whose first frame makes the "picture" planes (None: random planes only).
    seed
        Seed of the random planes.

    Returns
    -------
    list[YuvKernelTiming]
        Per case and kind of planes: the floor, then :data:`YUV_KERNELS`, each on
        :data:`THREADS` (those numba has). Empty without numba.

    Raises
    ------
    KeyError
        An unknown case name.
    ValueError
        ``rounds`` or ``frames`` below 1.
    InputError
        A video without frames.
    """
    if rounds < 1 or frames < 1:
        raise ValueError(f"rounds and frames must be at least 1, not {rounds}, {frames}")
    if not fast.numba_available():
        return []
    import numba

    previous = set_threads(None)
    threads = tuple(t for t in THREADS if t <= numba.config.NUMBA_NUM_THREADS)
    rng = np.random.default_rng(seed)
    found: list[YuvKernelTiming] = []
    try:
        for item in list(cases) if cases is not None else list(CASES):
            case = item if isinstance(item, BenchCase) else CASES[item]
            kinds = {"random": random_planes(case.layout, rng)}
            if video is not None:
                kinds["picture"] = picture_planes(video, case.layout)
            build = {kernel: float("inf") for kernel in YUV_KERNELS}
            for _ in range(rounds):
                for kernel, ms in _build_cpu_ms(case).items():
                    build[kernel] = min(build[kernel], ms)
            for kind, planes in kinds.items():
                found += _measure_planes(case, kind, planes, rounds, frames, build, threads)
            for cache in (fast.plan_for, fast.pattern_tables, fast_yuv._pattern_texels):
                cache.cache_clear()
            fast_yuv._texel_tables.cache_clear()
    finally:
        set_threads(previous)
    return found


def _measure_planes(
    case: BenchCase,
    kind: str,
    planes: Planes,
    rounds: int,
    frames: int,
    build: dict[str, float],
    thread_counts: tuple[int, ...],
) -> list[YuvKernelTiming]:
    params, layout = case.params, case.layout
    out = np.empty((params.height, params.width, 3), np.uint8)
    reference = interlace_reference(yuv_to_rgb_reference(*planes), params, layout)
    runs = _kernel_runs(planes, case, out)
    floors = _floor_runs(out)
    differing = {}
    for kernel, run in runs.items():  # warm-up (numba loads its cache), and exactness
        out.fill(0)
        run()
        differing[kernel] = int(np.count_nonzero(out != reference))
    memory = _tables_bytes(case)
    best: dict[tuple[str, int], list[float]] = {}
    for _ in range(rounds):
        for threads in thread_counts:
            set_threads(threads)
            steps = [("floor", floors[threads]), *runs.items()]
            for name, run in steps:
                for _ in range(frames):
                    cpu, wall = time.process_time(), time.perf_counter()
                    run()
                    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
                    times = best.setdefault((name, threads), [float("inf"), float("inf")])
                    times[0], times[1] = min(times[0], cpu * 1e3), min(times[1], wall * 1e3)
    found = []
    for (name, threads), (cpu_ms, wall_ms) in best.items():
        floor_cpu, floor_wall = best[("floor", threads)]
        found.append(
            YuvKernelTiming(
                case=case.name,
                planes=kind,
                kernel=name,
                threads=threads,
                cpu_ms=_significant(cpu_ms),
                wall_ms=_significant(wall_ms),
                floor_cpu_ms=_significant(floor_cpu),
                floor_wall_ms=_significant(floor_wall),
                cpu_ratio=_significant(cpu_ms / max(floor_cpu, 1e-9)),
                wall_ratio=_significant(wall_ms / floor_wall),
                build_cpu_ms=_significant(build.get(name, 0.0)),
                tables_bytes=memory.get(name, 0),
                differing_subpixels=differing.get(name, 0),
                rounds=rounds,
                frames=frames,
                load_average=round(os.getloadavg()[0], 2),
                cpu=cpu_model(),
            )
        )
    order = ["floor", *YUV_KERNELS]
    return sorted(found, key=lambda t: (order.index(t.kernel), t.threads))


def write_yuv_kernel_chart(
    timings: Sequence[YuvKernelTiming], path: str | os.PathLike[str]
) -> Path:
    """Plot each kernel's core ms per frame against the subpixels it gets wrong.

    One panel per case (rows) and kind of planes (columns): x is the CPU time of a frame (log; 1 thread
    and 2 threads' core ms, with the floors as lines), y the subpixels that differ from
    the reference (0 for both kernels: the comparison is speed and memory at equal
    accuracy, which the legend gives).

    Raises
    ------
    BackendUnavailableError
        matplotlib is not installed.
    """
    plt = pyplot()
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    from conversion.imageio import write_image

    cases = list(dict.fromkeys(t.case for t in timings))
    kinds = list(dict.fromkeys(t.planes for t in timings))
    figure, axes = plt.subplots(
        len(cases), len(kinds), figsize=(7.0 * len(kinds), 4.6 * len(cases)), squeeze=False
    )
    panels = [(case, kind) for case in cases for kind in kinds]
    colours = {"pattern": "tab:blue", "view-table": "tab:orange"}
    markers = {1: "o", 2: "s"}
    for axis, (case, kind) in zip(axes.reshape(-1), panels, strict=True):
        rows = [t for t in timings if (t.case, t.planes) == (case, kind)]
        for t in rows:
            if t.kernel == "floor":
                axis.axvline(
                    t.cpu_ms,
                    color="black",
                    linestyle=":" if t.threads == 1 else "--",
                    label=f"copy floor, {t.threads} thread(s): {t.cpu_ms:.2f} ms",
                )
                continue
            axis.scatter(
                t.cpu_ms,
                t.differing_subpixels,
                color=colours.get(t.kernel, "grey"),
                marker=markers.get(t.threads, "x"),
                s=70,
                label=(
                    f"{t.kernel}, {t.threads} thread(s): {t.cpu_ms:.1f} core ms "
                    f"({t.cpu_ratio:.0f}x floor), tables {t.tables_bytes / 1e6:.2f} MB"
                ),
            )
        axis.set_xscale("log")
        axis.xaxis.set_major_formatter(ScalarFormatter())
        axis.xaxis.set_minor_formatter(NullFormatter())
        axis.set_xlabel("CPU ms per frame (all threads; least of interleaved rounds, log)")
        axis.set_ylabel("subpixels differing from the reference")
        axis.set_ylim(-1, 10)
        axis.set_title(f"{case}, {kind} 4:2:0 planes")
        axis.grid(True, which="both", alpha=0.3)
        axis.legend(fontsize=7, loc="upper left")
    first = timings[0] if timings else None
    cpu = f" ({first.cpu}, load {first.load_average})" if first else ""
    figure.suptitle(f"YUV interlace kernels: core ms against accuracy{cpu}")
    figure.tight_layout()
    figure.canvas.draw()
    image = np.asarray(figure.canvas.buffer_rgba())[:, :, :3].copy()
    plt.close(figure)
    return write_image(path, image)
