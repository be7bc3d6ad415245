"""``lfd bench``: benchmarks (speed and accuracy); never run as timed tests.

::

    lfd bench interlace [--json] [--repeat N] [--case NAME]... [--method M]...
                        [--filter F]... [--chart PATH] [--threads N] [--kernels]
    lfd bench interlace --yuv-kernels [--json] [--rounds N] [--repeat N] [--case NAME]...
                        [--video PATH] [--chart PATH]

See :mod:`conversion.bench_interlace` and :mod:`conversion.bench_yuv_kernels` for what
is measured.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import click

if TYPE_CHECKING:
    from rich.console import Console

    from conversion.bench_interlace import BenchResult, KernelVariant
    from conversion.bench_yuv_kernels import YuvKernelTiming

__all__ = ["bench", "bench_interlace"]

# Spelled out so `lfd bench --help` imports no numpy; a test checks them against the module.
CASE_NAMES: tuple[str, ...] = ("4k-5x9", "portrait-8x6")
METHOD_NAMES: tuple[str, ...] = ("reference", "numpy", "numba")
FILTER_NAMES: tuple[str, ...] = ("nearest", "linear")


@click.group("bench")
def bench() -> None:
    """Benchmarks that measure speed and accuracy."""


@bench.command("interlace")
@click.option("--json", "as_json", is_flag=True, help="One JSON object per line and result.")
@click.option(
    "--repeat",
    type=click.IntRange(min=1),
    default=10,
    show_default=True,
    help="Timed frames per fast method (median reported), after one warm-up.",
)
@click.option(
    "--reference-repeat",
    type=click.IntRange(min=1),
    default=1,
    show_default=True,
    help="Timed frames for the (slow) reference.",
)
@click.option("--case", "cases", multiple=True, type=click.Choice(CASE_NAMES), help="Default: all.")
@click.option(
    "--method", "methods", multiple=True, type=click.Choice(METHOD_NAMES), help="Default: all."
)
@click.option(
    "--filter", "filters", multiple=True, type=click.Choice(FILTER_NAMES), help="Default: both."
)
@click.option(
    "--chart",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Also write a speed-vs-accuracy chart PNG here (needs matplotlib).",
)
@click.option(
    "--threads",
    type=click.IntRange(min=1, max=os.cpu_count() or 1),
    help="numba threads (default: one per CPU); 1 also holds the floor to one thread.",
)
@click.option(
    "--kernels",
    is_flag=True,
    help="Instead: CPU and wall time of each nearest kernel variant against the floor "
    "(minima over interleaved rounds; with --threads 1 the one-core comparison).",
)
@click.option(
    "--yuv-kernels",
    is_flag=True,
    help="Instead: the YUV interlace's table-free and view-table kernels, CPU and wall "
    "time on 1 and 2 threads against the floor, table memory and build time.",
)
@click.option(
    "--video",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="With --yuv-kernels: also time planes of this video's first frame in every tile.",
)
@click.option(
    "--rounds",
    type=click.IntRange(min=1, max=1000),
    default=5,
    show_default=True,
    help="With --kernels or --yuv-kernels: interleaved rounds (each runs every variant "
    "--repeat times).",
)
def bench_interlace(
    as_json: bool,
    repeat: int,
    reference_repeat: int,
    cases: tuple[str, ...],
    methods: tuple[str, ...],
    filters: tuple[str, ...],
    chart: Path | None,
    threads: int | None,
    kernels: bool,
    yuv_kernels: bool,
    video: Path | None,
    rounds: int,
) -> None:
    """Interlacer speed (ms per frame) against a memory-copy floor and the reference."""
    from rich.console import Console

    from conversion.bench_interlace import (
        measure_kernel_variants,
        run_interlace_bench,
        write_chart,
    )

    errors = Console(stderr=True)
    if yuv_kernels:
        _bench_yuv_kernels(errors, as_json, cases, rounds, min(repeat, 20), video, chart)
        return
    if kernels:
        with errors.status("timing the nearest kernels"):
            variants = measure_kernel_variants(
                cases or None, rounds=rounds, frames=min(repeat, 20), threads=threads
            )
        if as_json:
            for variant in variants:
                click.echo(json.dumps(variant.as_json()))
        else:
            _print_variants(variants)
        return
    with errors.status("benchmarking the interlacer") as status:
        results = run_interlace_bench(
            cases or None,
            repeat=repeat,
            methods=methods or METHOD_NAMES,
            filters=filters or FILTER_NAMES,
            reference_repeat=reference_repeat,
            progress=lambda label: status.update(f"benchmarking: {label}"),
            threads=threads,
        )
    if as_json:
        for result in results:
            click.echo(json.dumps(result.as_json()))
    else:
        _print_table(results)
    if chart is not None:
        written = write_chart(results, chart)
        click.echo(f"chart: {written}", err=as_json)


def _bench_yuv_kernels(
    errors: Console,
    as_json: bool,
    cases: tuple[str, ...],
    rounds: int,
    frames: int,
    video: Path | None,
    chart: Path | None,
) -> None:
    from conversion.bench_yuv_kernels import measure_yuv_kernels, write_yuv_kernel_chart

    with errors.status("timing the YUV interlace kernels"):
        timings = measure_yuv_kernels(cases or None, rounds=rounds, frames=frames, video=video)
    if as_json:
        for timing in timings:
            click.echo(json.dumps(timing.as_json()))
    else:
        _print_yuv_kernels(timings)
    if chart is not None:
        written = write_yuv_kernel_chart(timings, chart)
        click.echo(f"chart: {written}", err=as_json)


def _print_yuv_kernels(timings: Sequence[YuvKernelTiming]) -> None:
    from rich.console import Console
    from rich.table import Table

    first = timings[0] if timings else None
    title = "YUV interlace kernels" + (f" ({first.cpu})" if first else "")
    table = Table(title=title)
    headers = (
        "case", "planes", "kernel", "threads", "CPU ms", "× floor", "wall ms", "× floor",
        "tables MB", "build CPU ms", "differing", "load",
    )  # fmt: skip
    for header in headers:
        left = header in ("case", "planes", "kernel")
        table.add_column(header, justify="left" if left else "right")
    for t in timings:
        floor = t.kernel == "floor"
        table.add_row(
            t.case,
            t.planes,
            t.kernel,
            str(t.threads),
            f"{t.cpu_ms:.2f}",
            f"{t.cpu_ratio:.2f}",
            f"{t.wall_ms:.2f}",
            f"{t.wall_ratio:.2f}",
            "" if floor else f"{t.tables_bytes / 1e6:.2f}",
            "" if floor else f"{t.build_cpu_ms:.1f}",
            "" if floor else str(t.differing_subpixels),
            f"{t.load_average:.1f}",
        )
    console = Console()
    if not console.is_terminal:
        console = Console(width=180)
    console.print(table)


def _print_variants(variants: Sequence[KernelVariant]) -> None:
    from rich.console import Console
    from rich.table import Table

    first = variants[0] if variants else None
    title = "Nearest kernels" + (f" ({first.cpu}, {first.threads} threads)" if first else "")
    table = Table(title=title)
    for header in ("case", "variant", "CPU ms", "× floor", "wall ms", "× floor", "exact", "load"):
        table.add_column(header, justify="left" if header in ("case", "variant") else "right")
    for v in variants:
        table.add_row(
            v.case,
            v.variant,
            f"{v.cpu_ms:.2f}",
            f"{v.cpu_ratio:.2f}",
            f"{v.wall_ms:.2f}",
            f"{v.wall_ratio:.2f}",
            "yes" if v.exact else "NO",
            f"{v.load_average:.1f}",
        )
    console = Console()
    if not console.is_terminal:
        console = Console(width=160)
    console.print(table)


def _print_table(results: Sequence[BenchResult]) -> None:
    from rich.console import Console
    from rich.table import Table

    cpu = results[0].cpu if results else "?"
    table = Table(title=f"Interlacer benchmark ({cpu}, {os.cpu_count()} CPUs)")
    for header in (
        "case", "size", "method", "filter", "ms/frame", "floor ms", "ratio",
        "precompute ms", "first call ms", "max err", "differing",
    ):  # fmt: skip
        table.add_column(
            header, justify="left" if header in ("case", "method", "filter") else "right"
        )
    for r in results:
        table.add_row(
            r.case,
            f"{r.width}x{r.height}",
            r.method,
            r.filter,
            f"{r.ms_per_frame:.2f}",
            f"{r.floor_ms:.2f}",
            f"{r.ratio:.2f}",
            f"{r.precompute_ms:.0f}",
            f"{r.first_call_ms:.0f}",
            str(r.max_abs_error),
            f"{r.mismatch_fraction:.4%}",
        )
    console = Console()
    if not console.is_terminal:
        console = Console(width=160)  # a pipe or file: no 80-column squeeze
    console.print(table)
