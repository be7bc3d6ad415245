"""``lfd bench``: benchmarks (speed and accuracy); never run as timed tests.

::

    lfd bench interlace [--json] [--repeat N] [--case NAME]... [--method M]...
                        [--filter F]... [--chart PATH]

See :mod:`conversion.bench_interlace` for what is measured.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import click

if TYPE_CHECKING:
    from conversion.bench_interlace import BenchResult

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
def bench_interlace(
    as_json: bool,
    repeat: int,
    reference_repeat: int,
    cases: tuple[str, ...],
    methods: tuple[str, ...],
    filters: tuple[str, ...],
    chart: Path | None,
) -> None:
    """Interlacer speed (ms per frame) against a memory-copy floor and the reference."""
    from rich.console import Console

    from conversion.bench_interlace import run_interlace_bench, write_chart

    errors = Console(stderr=True)
    with errors.status("benchmarking the interlacer") as status:
        results = run_interlace_bench(
            cases or None,
            repeat=repeat,
            methods=methods or METHOD_NAMES,
            filters=filters or FILTER_NAMES,
            reference_repeat=reference_repeat,
            progress=lambda label: status.update(f"benchmarking: {label}"),
        )
    if as_json:
        for result in results:
            click.echo(json.dumps(result.as_json()))
    else:
        _print_table(results)
    if chart is not None:
        written = write_chart(results, chart)
        click.echo(f"chart: {written}", err=as_json)


def _print_table(results: Sequence[BenchResult]) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"Interlacer benchmark ({os.cpu_count()} CPUs)")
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
