"""Hardening benchmark: how fast bad input is refused, and how often it is refused right.

::

    python -m bench.hardening_bench [--workers 1] [--chart docs/hardening_speed_accuracy.png]
                                    [--json OUT.json]

Measures (prints tables; never a test):

- **The hostile corpus** (``tests/lfd/cli/hostile_cases.py``): every case through the
  real CLI (``python -m lfd ...`` in a subprocess). Accuracy: the share of cases handled
  as they must be (exit status, one line naming the problem, no traceback, no hang,
  inputs unchanged, nothing left behind; the corpus's ``verdict``), per command family.
  Speed: the median **CPU time** (user + system) of a case's process from start to
  refusal, as a ratio to a **floor** measured in the same run: the least CPU time of
  ``python -m lfd --version`` over 7 runs (the interpreter and the CLI's entry point, the
  least any refusal through the CLI costs). CPU time, from ``getrusage(RUSAGE_CHILDREN)``
  around each case, so other jobs on the machine do not count; it needs the cases one at
  a time (``--workers 1``, the default; with more, only wall times are reported). Wall
  medians are printed as context.
- **Image header check** (:func:`conversion.imageio.declared_image_size`, which
  :func:`~conversion.imageio.read_image` runs before decoding): its time against a plain
  ``cv2.imdecode`` of the same bytes (the floor: the decode it guards), on random PNG
  and JPEG pictures of 0.1-4 MP; reported as (check + decode) / decode. Accuracy: the
  header's size equals the decoded size, for every picture.
- **A decompression bomb** (a 1 MB PNG declaring 100000x100000): time to refuse it
  against reading its bytes (the floor). Decoding it instead cost 75 s and 5.4 GB in
  issue 12 (not repeated here).

Speed figures are ratios to floors measured in the same run, in CPU time; the CPU model is
printed.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import statistics
import struct
import subprocess
import sys
import tempfile
import time
import zlib
from collections import defaultdict
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import numpy as np

from bench.interlace_gpu_bench import cpu_model

REPO = Path(__file__).resolve().parents[1]


def _children_cpu_s() -> float:
    """User + system seconds of every child waited for so far."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def cli_floor(repeats: int = 7) -> tuple[float, float]:
    """``python -m lfd --version`` (start-up of the CLI): (least CPU s, median wall s)."""
    cpu, wall = [], []
    for _ in range(repeats):
        before, started = _children_cpu_s(), time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "lfd", "--version"], cwd=REPO, capture_output=True, check=True
        )
        wall.append(time.perf_counter() - started)
        cpu.append(_children_cpu_s() - before)
    return min(cpu), statistics.median(wall)


def corpus(workers: int) -> dict[str, dict[str, float]]:
    """Run the hostile corpus; per family: cases, handled right, median CPU and wall s.

    One case at a time (``workers == 1``) each case's CPU time is the change of the
    children's rusage around it; with more workers the CPU medians are NaN.
    """
    sys.path.insert(0, str(REPO))
    from tests.lfd.cli.hostile_cases import CASES, run_case, verdict

    def timed(case):  # type: ignore[no-untyped-def]
        before = _children_cpu_s()
        outcome = run_case(case, Path(root) / case.name)
        return outcome, (_children_cpu_s() - before) if workers == 1 else math.nan

    families: dict[str, list[tuple[bool, float, float]]] = defaultdict(list)
    with tempfile.TemporaryDirectory() as root, ThreadPoolExecutor(workers) as pool:
        for case, (outcome, cpu) in zip(CASES, pool.map(timed, CASES), strict=True):
            if outcome.skipped:
                continue
            right = not verdict(case, outcome)
            # Cases marked xfail are known failures owned elsewhere: counted as wrong.
            families[case.name.split("-")[0]].append((right, cpu, outcome.seconds))
    return {
        family: {
            "cases": len(rows),
            "right": sum(right for right, _, _ in rows),
            "median_cpu_s": statistics.median(cpu for _, cpu, _ in rows),
            "median_s": statistics.median(seconds for _, _, seconds in rows),
        }
        for family, rows in sorted(families.items())
    }


def _png_claiming(width: int, height: int) -> bytes:
    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    body = zlib.compress(b"\0" * 1_000_000, 9)
    return (
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", body) + chunk(b"IEND", b"")
    )


def header_check(count: int = 16, repeats: int = 5) -> dict[str, float]:
    """The header parse against the decode it guards (same bytes); sizes checked.

    CPU time of this thread (OpenCV on one thread), so other jobs do not count.
    """
    from conversion.imageio import declared_image_size

    cv2.setNumThreads(1)

    rng = np.random.default_rng(12)
    parse, decode, matched = [], [], 0
    for index in range(count):
        height, width = (int(v) for v in rng.integers(300, 2000, 2))
        # Smooth content (a gradient plus noise) so files are picture-like, not noise.
        ramp = np.linspace(0, 200, width, dtype=np.float32)[None, :, None]
        image = np.clip(ramp + rng.normal(0, 8, (height, width, 3)), 0, 255).astype(np.uint8)
        _, encoded = cv2.imencode((".png", ".jpg")[index % 2], image)
        data = encoded.tobytes()
        buffer = np.frombuffer(data, np.uint8)
        decoded = cv2.imdecode(buffer, cv2.IMREAD_UNCHANGED)
        matched += declared_image_size(data) == (decoded.shape[1], decoded.shape[0])
        for _ in range(repeats):
            started = time.thread_time()
            declared_image_size(data)
            parse.append(time.thread_time() - started)
            started = time.thread_time()
            cv2.imdecode(buffer, cv2.IMREAD_UNCHANGED)
            decode.append(time.thread_time() - started)
    return {
        "pictures": count,
        "sizes_matched": matched,
        "parse_ms": statistics.median(parse) * 1e3,
        "imdecode_ms": statistics.median(decode) * 1e3,
    }


def bomb(repeats: int = 20) -> dict[str, float]:
    """Refusing a PNG that declares 100000x100000, against reading its bytes (CPU time)."""
    from conversion.imageio import read_image
    from lfd.errors import InputError
    from lfd.files import read_regular_file

    refuse, floor = [], []
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "bomb.png"
        path.write_bytes(_png_claiming(100_000, 100_000))
        for _ in range(repeats):
            started = time.thread_time()
            try:
                read_image(path)
            except InputError:
                pass
            else:
                raise AssertionError("the bomb was decoded")
            refuse.append(time.thread_time() - started)
            started = time.thread_time()
            read_regular_file(path)
            floor.append(time.thread_time() - started)
        size = path.stat().st_size
    return {
        "bytes": size,
        "refuse_ms": statistics.median(refuse) * 1e3,
        "read_ms": statistics.median(floor) * 1e3,
    }


def chart(
    path: Path, families: dict[str, dict[str, float]], floor_s: float, cpu: str, key: str
) -> None:
    """Refusal time (``key``: CPU or wall, ratio to the CLI floor's) against the share
    handled right, per family."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(7, 4.5))
    for index, (family, row) in enumerate(families.items()):
        ratio = row[key] / floor_s
        share = 100 * row["right"] / row["cases"]
        axes.scatter(ratio, share, s=20 + 6 * row["cases"], alpha=0.6)
        # Staggered labels: the families sit on one line at 100 %.
        axes.annotate(f"{family} ({row['cases']:.0f})", (ratio, share), fontsize=8,
                      xytext=(4, 6 - 14 * (index % 3)), textcoords="offset points")  # fmt: skip
    axes.set_xscale("log")
    plain = matplotlib.ticker.FormatStrFormatter("%g")
    axes.xaxis.set_major_formatter(plain)
    axes.xaxis.set_minor_formatter(plain)
    what = "CPU time" if key == "median_cpu_s" else "wall time"
    axes.set_xlabel(f"median {what} to refuse / `lfd --version` start-up's (same run)")
    axes.set_ylabel("cases handled right, %")
    axes.set_ylim(min(80.0, axes.get_ylim()[0]), 101)
    axes.set_title(f"Hostile corpus by command family\n{cpu}", fontsize=9)
    axes.grid(alpha=0.3)
    figure.tight_layout()
    temporary = path.with_name(f".{path.stem}.tmp{path.suffix}")
    figure.savefig(temporary, dpi=110)
    os.replace(temporary, path)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--workers", type=int, default=1, help="corpus cases at a time (1: CPU times too)"
    )
    parser.add_argument("--chart", type=Path, default=None, help="write the chart here")
    parser.add_argument("--json", type=Path, default=None, help="write the figures here")
    args = parser.parse_args(argv)

    cpu = cpu_model()
    load = os.getloadavg()[0]
    print(f"CPU: {cpu}; load average {load:.2f}" + (" (other jobs running)" if load > 1.5 else ""))
    floor_cpu, floor_wall = cli_floor()
    print(f"floor: `python -m lfd --version` {floor_cpu * 1e3:.0f} ms CPU (least of 7), "
          f"{floor_wall * 1e3:.0f} ms wall (median)")  # fmt: skip
    cpu_started = _children_cpu_s()
    families = corpus(args.workers)
    corpus_cpu = _children_cpu_s() - cpu_started
    total = sum(row["cases"] for row in families.values())
    right = sum(row["right"] for row in families.values())
    print(f"\nhostile corpus: {right:.0f}/{total:.0f} handled right (xfail cases count as wrong); "
          f"{corpus_cpu:.0f} s CPU in all")  # fmt: skip
    print(f"{'family':<10} {'cases':>5} {'right':>5} {'CPU ms':>8} {'/ floor':>8} "
          f"{'wall ms':>8} {'/ floor':>8}")  # fmt: skip
    for family, row in families.items():
        print(f"{family:<10} {row['cases']:5.0f} {row['right']:5.0f} "
              f"{row['median_cpu_s'] * 1e3:8.0f} {row['median_cpu_s'] / floor_cpu:8.2f} "
              f"{row['median_s'] * 1e3:8.0f} {row['median_s'] / floor_wall:8.2f}")  # fmt: skip
    header = header_check()
    overhead = (header["parse_ms"] + header["imdecode_ms"]) / header["imdecode_ms"]
    print(
        f"\nheader check: sizes matched {header['sizes_matched']}/{header['pictures']}; "
        f"parse {header['parse_ms'] * 1e3:.1f} us vs imdecode {header['imdecode_ms']:.2f} ms: "
        f"check + decode = {overhead:.5f}x the decode (medians per picture)"
    )
    refused = bomb()
    print(
        f"bomb ({refused['bytes'] / 1e3:.0f} kB declaring 100000x100000): refused in "
        f"{refused['refuse_ms']:.3f} ms vs reading its bytes {refused['read_ms']:.3f} ms "
        f"= {refused['refuse_ms'] / refused['read_ms']:.2f}x"
    )
    if args.chart is not None:
        if args.workers == 1:
            chart(args.chart, families, floor_cpu, cpu, "median_cpu_s")
        else:
            chart(args.chart, families, floor_wall, cpu, "median_s")
        print(f"chart: {args.chart}")
    if args.json is not None:
        figures = {"cpu": cpu, "load": load, "floor_cpu_s": floor_cpu,
                   "floor_wall_s": floor_wall, "corpus_cpu_s": corpus_cpu,
                   "families": families, "header": header, "bomb": refused}  # fmt: skip
        args.json.write_text(json.dumps(figures, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
