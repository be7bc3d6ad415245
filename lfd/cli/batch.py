"""``lfd batch convert``: many pictures and videos for several panels, on Ray.

::

    lfd batch convert INPUTS... --profile P [--profile P2 ...] --out DIR
                      [--address ADDR] [--workers N] [--resume] [--manifest FILE]

INPUTS are files, folders, globs or manifests (CSV / JSON Lines), as local paths or
fsspec URLs (``s3://bucket/in/``); so is ``--out``. Exit status: 0 every item converted
or already done, 1 some items failed (each is in ``DIR/batch-report.jsonl`` with its
stage and reason), 2 a usage error (nothing run). See :func:`lfd.batch.runner.batch_convert`
and ``docs/batch.md``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import click

from lfd.batch.items import ITEM_SETTINGS
from lfd.cli.options import FiniteFloat

__all__ = ["batch", "batch_progress", "summary_lines"]

#: Failed items listed one per line in the summary (the report has all of them).
SUMMARY_FAILURES = 20


@contextmanager
def batch_progress() -> Iterator[Callable[[int, int, float], None]]:
    """A progress bar on stderr with items/s and ETA; on a non-terminal, a line every 10 s."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    console = Console(stderr=True)
    if not console.is_terminal:
        last = [time.monotonic()]

        def line(done: int, total: int, elapsed: float) -> None:
            if time.monotonic() - last[0] >= 10.0 or done == total:
                last[0] = time.monotonic()
                rate = done / elapsed if elapsed > 0 else 0.0
                eta = (total - done) / rate if rate > 0 else float("nan")
                click.echo(
                    f"progress {done}/{total} items, {rate:.2f} items/s, ETA {eta:.0f} s", err=True
                )

        yield line
        return
    bar = Progress(
        TextColumn("batch"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[rate]} items/s, ETA {task.fields[eta]}"),
        console=console,
    )
    task = bar.add_task("batch", total=None, rate="-", eta="-")
    bar.start()

    def update(done: int, total: int, elapsed: float) -> None:
        rate = done / elapsed if elapsed > 0 else 0.0
        eta = f"{(total - done) / rate:.0f} s" if rate > 0 else "-"
        bar.update(task, completed=done, total=total, rate=f"{rate:.2f}", eta=eta)

    try:
        yield update
    finally:
        bar.stop()


def summary_lines(result: Any) -> list[str]:
    """The summary table: counts by status, seconds, rate; then the failed items."""
    total = len(result.records)
    seconds = max(result.seconds, 1e-9)
    converted = [r for r in result.records if r.get("status") == "converted"]
    work = sum(float(r.get("seconds", 0.0)) for r in converted)
    lines = [
        f"{'status':<10} {'items':>6}",
        f"{'converted':<10} {result.count('converted'):>6}",
        f"{'skipped':<10} {result.count('skipped'):>6}",
        f"{'failed':<10} {result.count('failed'):>6}",
        f"{'total':<10} {total:>6}   {seconds:.1f} s, {total / seconds:.2f} items/s "
        f"on {result.workers} worker(s); {work:.1f} s converting",
    ]
    failed = [r for r in result.records if r.get("status") == "failed"]
    for record in failed[:SUMMARY_FAILURES]:
        lines.append(f"failed   {record['source']} [{record.get('stage')}]: {record.get('reason')}")
    if len(failed) > SUMMARY_FAILURES:
        lines.append(f"failed   ... and {len(failed) - SUMMARY_FAILURES} more")
    lines.append(f"report   {result.report}")
    return lines


@click.group()
def batch() -> None:
    """Convert many pictures and videos for several panels, on Ray."""


@batch.command("convert")
@click.argument("inputs", nargs=-1, metavar="INPUTS...")
@click.option(
    "--profile",
    "profiles",
    multiple=True,
    required=True,
    help="A profile (file, stored serial or model id); repeat for more panels.",
)
@click.option("--out", "out", required=True, help="Output folder (a path or an fsspec URL).")
@click.option("--address", default=None, help="Join this Ray cluster (default: a local Ray).")
@click.option("--workers", type=click.IntRange(1, 4096), default=None, help="Ray actors.")
@click.option(
    "--resume", is_flag=True, help="Keep the earlier report; clear a killed run's temp files."
)
@click.option("--manifest", "manifests", multiple=True, help="A CSV or JSON Lines manifest.")
@click.option("--depth-model", type=click.Choice(ITEM_SETTINGS["depth_model"]), default=None)
@click.option("--inpaint", type=click.Choice(ITEM_SETTINGS["inpaint"]), default=None)
@click.option("--fit", type=click.Choice(ITEM_SETTINGS["fit"]), default=None)
@click.option("--views", type=click.IntRange(1, 256), default=None)
@click.option("--depthiness", type=FiniteFloat(0, 100), default=None)
def convert(
    inputs: tuple[str, ...],
    profiles: tuple[str, ...],
    out: str,
    address: str | None,
    workers: int | None,
    resume: bool,
    manifests: tuple[str, ...],
    depth_model: str | None,
    inpaint: str | None,
    fit: str | None,
    views: int | None,
    depthiness: float | None,
) -> int:
    """Convert INPUTS for every --profile into --out (skips what is already done).

    --depth-model, --inpaint, --fit, --views, --depthiness are defaults for every item
    (as in lfd convert); a manifest row's own settings win.
    """
    from lfd.batch.runner import batch_convert, require_ray

    require_ray()  # before anything else: without Ray, say how to install it
    with batch_progress() as progress:
        result = batch_convert(
            list(inputs),
            list(profiles),
            out,
            manifests=list(manifests),
            address=address,
            workers=workers,
            resume=resume,
            settings={
                "depth_model": depth_model,
                "inpaint": inpaint,
                "fit": fit,
                "views": views,
                "depthiness": depthiness,
            },
            progress=progress,
        )
    for line in summary_lines(result):
        click.echo(line)
    return result.exit_status
