"""The kiosk opening an item: how long its loop goes without a tick, and what the worker costs.

::

    python -m bench.kiosk_open_bench [--rounds 5] [--chart docs/kiosk_open_gap.png] [--json OUT]

Work, the same for both ways: :func:`lfd.playback.sources.open_media` of real files for a
Looking Glass Portrait (1536x2048): the shared Big Buck Bunny clip (1280x720 H.264: probed,
its first frame decoded for the grey-half rule, then refused as none of the kinds, as a
broken item is), a Portrait quilt video (3360x3360 H.264, 8x6 tiles, made here with PyAV)
and a Portrait quilt PNG (3360x3360).

- **direct** (the kiosk before this change): ``open_media`` on the loop's thread. The loop
  cannot tick meanwhile, so its largest gap between ticks is the whole open.
- **worker** (now): :meth:`lfd.kiosk.runner.Kiosk._open_source`, the kiosk's own code, with
  its ``_tick`` replaced by a recorder of tick times (no window, no socket).

Measured per file: the largest gap between loop ticks while the item opens (the accuracy of
the watchdog's view of the loop: ``WatchdogSec`` must exceed it), the wall time until the
source is in hand, the process's CPU time (every thread) and its minor page faults (first
touches of fresh memory: a new thread allocates from its own malloc arena). The floor is the direct open,
measured in the same process in interleaved rounds; figures are minima over the rounds
(gaps: maxima within a round, then the median over rounds). Also measured: what still runs
on the loop's thread when a video starts playing, the video reader the player builds
(:class:`conversion.video_io.ThreadedVideoReader`: a second probe; the hardware-decoder
tries only on a file's first play), with ``hwaccel="none"`` as after the first play.

Last, ``--sigterm-runs`` times (3), end to end: ``lfd kiosk`` under Xvfb (through
:mod:`tests.lfd.kiosk.slow_open`, which holds one item's real open for 60 s) gets SIGTERM
during that open; measured: the time to its ``stopping: SIGTERM`` line and to its exit,
against the run-queue wait of its main thread meanwhile (the CPU other jobs took).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from bench.video_convert_bench import cpu_model  # noqa: E402

PANEL_SIZE = (1536, 2048)
SHARED_CLIP = REPO.parent / "shared" / "data" / "video" / "bigbuckbunny.mp4"


def make_media(folder: Path) -> dict[str, Path]:
    """The files opened: the shared clip (when present), a quilt video and a quilt PNG."""
    import av

    from conversion.imageio import write_image

    rng = np.random.default_rng(3)
    # Blocks of 8 px: structure that survives compression, so decoding does real work.
    small = rng.integers(0, 256, (420, 420, 3), dtype=np.uint8)
    quilt = np.ascontiguousarray(np.repeat(np.repeat(small, 8, 0), 8, 1))
    media: dict[str, Path] = {}
    if SHARED_CLIP.is_file():
        media["Big Buck Bunny 1280x720 (refused)"] = SHARED_CLIP
    video = folder / "portrait_qs8x6a0.75.mp4"
    with av.open(str(video), "w") as container:
        stream = container.add_stream("libx264", rate=30, options={"crf": "28"})
        stream.width, stream.height, stream.pix_fmt = 3360, 3360, "yuv420p"
        for shift in range(3):
            frame = av.VideoFrame.from_ndarray(np.roll(quilt, shift * 8, axis=1), format="rgb24")
            for packet in stream.encode(frame):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    media["Portrait quilt video 3360x3360"] = video
    still = folder / "portrait_qs8x6a0.75.png"
    write_image(still, quilt)
    media["Portrait quilt PNG 3360x3360"] = still
    return media


class TickRecorder:
    """Stands in for ``Kiosk._tick``: records when the loop ticked (monotonic seconds)."""

    def __init__(self) -> None:
        self.times: list[float] = []

    def __call__(self) -> None:
        self.times.append(time.monotonic())


def largest_gap(ticks: list[float], start: float, end: float) -> float:
    edges = np.array([start, *[t for t in ticks if start < t < end], end])
    return float(np.max(np.diff(edges)))


def minor_faults() -> int:
    """Minor page faults of the process so far (every thread): first touches of new memory."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt


def open_direct(path: Path) -> tuple[float, float, float, int]:
    """(largest tick gap, wall, CPU seconds; minor page faults) of ``open_media`` here."""
    from lfd.errors import InputError
    from lfd.playback.sources import open_media

    faults, cpu, start = minor_faults(), time.process_time(), time.monotonic()
    try:
        source = open_media(path, panel_size=PANEL_SIZE)
    except InputError:  # refused after probing and decoding: the work of a broken item
        source = None
    end = time.monotonic()
    cpu, faults = time.process_time() - cpu, minor_faults() - faults
    if source is not None:
        source.close()
    return end - start, end - start, cpu, faults


def open_in_worker(kiosk: Any, path: Path) -> tuple[float, float, float, int]:
    """(largest tick gap, wall, CPU seconds; minor page faults) of the kiosk's worker open."""
    from lfd.kiosk.playlist import PlaylistItem

    ticks = TickRecorder()
    kiosk._tick = ticks  # the real _open_source, ticking into the recorder
    item = PlaylistItem(path, "video" if path.suffix == ".mp4" else "still")
    faults, cpu, start = minor_faults(), time.process_time(), time.monotonic()
    source = kiosk._open_source(item)
    end = time.monotonic()
    cpu, faults = time.process_time() - cpu, minor_faults() - faults
    if source is not None:
        source.close()
    return largest_gap(ticks.times, start, end), end - start, cpu, faults


def reader_start(path: Path) -> float:
    """Wall seconds to build the player's video reader (``hwaccel="none"``) on this thread."""
    from conversion.video_io import ThreadedVideoReader

    start = time.monotonic()
    reader = ThreadedVideoReader(path, output="planes", drop="none", hwaccel="none")
    elapsed = time.monotonic() - start
    reader.close()
    return elapsed


def measure(media: dict[str, Path], rounds: int) -> dict[str, Any]:
    import cv2

    from lfd.kiosk.runner import Kiosk, KioskOptions

    cv2.setNumThreads(1)
    os.environ.pop("NOTIFY_SOCKET", None)
    kiosk = Kiosk(KioskOptions(playlist=next(iter(media.values()))), log=lambda line: None)
    kiosk.panel_size = PANEL_SIZE
    for path in media.values():  # warm-up: imports, the first decoder setup
        open_direct(path)
        open_in_worker(kiosk, path)
    runs: dict[str, dict[str, list[tuple[float, float, float, int]]]] = {
        name: {"direct": [], "worker": []} for name in media
    }
    readers: dict[str, list[float]] = {name: [] for name in media if media[name].suffix == ".mp4"}
    for _ in range(rounds):
        for name, path in media.items():
            runs[name]["direct"].append(open_direct(path))
            runs[name]["worker"].append(open_in_worker(kiosk, path))
            if name in readers:
                readers[name].append(reader_start(path))
    results: dict[str, Any] = {}
    for name, ways in runs.items():
        row: dict[str, Any] = {}
        for way, samples in ways.items():
            gaps, walls, cpus, faults = zip(*samples, strict=True)
            row[way] = {
                "gap_ms_median": round(statistics.median(gaps) * 1000, 1),
                "gap_ms_max": round(max(gaps) * 1000, 1),
                "wall_ms_min": round(min(walls) * 1000, 1),
                "wall_ms_median": round(statistics.median(walls) * 1000, 1),
                "cpu_ms_min": round(min(cpus) * 1000, 1),
                "minor_faults_median": int(statistics.median(faults)),
            }
        row["wall_ratio"] = round(row["worker"]["wall_ms_min"] / row["direct"]["wall_ms_min"], 3)
        row["cpu_ratio"] = round(row["worker"]["cpu_ms_min"] / row["direct"]["cpu_ms_min"], 3)
        if name in readers:
            row["reader_start_ms_min"] = round(min(readers[name]) * 1000, 1)
        results[name] = row
    return results


def sigterm_during_open(runs: int) -> list[dict[str, float]]:
    """SIGTERM to a kiosk subprocess whose item is opening (held 60 s): ms to the stopping
    line, to exit, and the main thread's run-queue wait meanwhile."""
    import signal

    from tests.lfd.kiosk.harness import (
        KioskProcess,
        noise_png,
        small_profile,
        write_json_atomically,
    )
    from tests.xvfb import VirtualMonitor, start_xvfb

    panel = VirtualMonitor("PANEL", 0, 0, 160, 120)
    results = []
    with tempfile.TemporaryDirectory() as name, start_xvfb(200, 150, monitors=(panel,)) as xvfb:
        folder = Path(name)
        profile = small_profile(folder)
        noise_png(folder / "a.png", 160, 120, seed=1)
        noise_png(folder / "slow.png", 160, 120, seed=2)
        playlist = folder / "playlist.json"
        items = [{"source": "a.png", "duration": 0.3}, {"source": "slow.png"}]
        write_json_atomically(playlist, {"version": 1, "items": items})
        for _ in range(runs):
            process = KioskProcess(
                [str(playlist), "--profile", str(profile)],
                {**xvfb.env, "LFD_TEST_SLOW_OPEN": "slow.png:60"},
                module="tests.lfd.kiosk.slow_open",
            )
            try:
                process.wait_for(r"slow-open: start slow\.png")
                time.sleep(0.3)  # well inside the open
                signalled = time.monotonic()
                process.process.send_signal(signal.SIGTERM)
                process.wait_for(r"stopping: SIGTERM")
                logged = time.monotonic()
                status = process.process.wait(timeout=60)
                ended = time.monotonic()
            finally:
                process.kill()
            assert status == 0, process.lines
            results.append(
                {
                    "to_stopping_line_ms": round((logged - signalled) * 1000, 1),
                    "to_exit_ms": round((ended - signalled) * 1000, 1),
                    "run_queue_wait_ms": round(
                        process.run_queue.waited(signalled, ended) * 1000, 1
                    ),
                }
            )
    return results


def chart(results: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(7.5, 4.6))
    markers = iter("osD^v")
    for name, row in results.items():
        marker = next(markers)
        for way, colour in (("direct", "tab:red"), ("worker", "tab:green")):
            axes.scatter(
                row[way]["wall_ms_median"],
                row[way]["gap_ms_median"],
                color=colour,
                marker=marker,
                s=60,
                label=f"{way}: {name}",
            )
    axes.axhline(50, color="grey", linestyle=":", linewidth=1)
    axes.text(axes.get_xlim()[0], 52, " the loop's tick period (50 ms)", color="grey", fontsize=8)
    axes.set_xscale("log")
    axes.set_yscale("log")
    axes.set_xlabel("time until the source is in hand, ms (median over rounds)")
    axes.set_ylabel("largest gap between loop ticks, ms (median)")
    axes.set_title("Kiosk: opening an item on the loop (direct) or on a worker")
    axes.legend(fontsize=7, loc="upper left")
    figure.tight_layout()
    temporary = path.with_name(f".{path.name}.tmp.png")
    figure.savefig(temporary, dpi=110)
    os.replace(temporary, path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--chart", type=Path, default=REPO / "docs" / "kiosk_open_gap.png")
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--sigterm-runs", type=int, default=3, help="0: skip (no Xvfb needed)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as folder:
        media = make_media(Path(folder))
        load = Path("/proc/loadavg").read_text().split()[0]
        results = measure(media, max(1, args.rounds))
        load_after = Path("/proc/loadavg").read_text().split()[0]
    print(f"CPU: {cpu_model()}; load average {load} before, {load_after} after")
    print(
        f"{'file':40} {'way':7} {'gap ms':>8} {'max':>8} {'wall ms':>8} {'CPU ms':>8} {'faults':>7}"
    )
    for name, row in results.items():
        for way in ("direct", "worker"):
            figures = row[way]
            print(
                f"{name:40} {way:7} {figures['gap_ms_median']:8.1f} {figures['gap_ms_max']:8.1f}"
                f" {figures['wall_ms_min']:8.1f} {figures['cpu_ms_min']:8.1f}"
                f" {figures['minor_faults_median']:7d}"
            )
        extra = (
            f"; the player's reader start on the loop thread {row['reader_start_ms_min']:.1f} ms"
            if "reader_start_ms_min" in row
            else ""
        )
        print(
            f"{'':40} worker/direct: wall {row['wall_ratio']:.3f}x, CPU {row['cpu_ratio']:.3f}x{extra}"
        )
    stops = sigterm_during_open(args.sigterm_runs) if args.sigterm_runs > 0 else []
    for stop in stops:
        print(
            f"SIGTERM during a 60 s open: 'stopping' after {stop['to_stopping_line_ms']:.1f} ms,"
            f" exit after {stop['to_exit_ms']:.1f} ms (run-queue wait {stop['run_queue_wait_ms']:.1f} ms)"
        )
    chart(results, args.chart)
    print(f"chart: {args.chart}")
    if args.json is not None:
        figures = {"cpu": cpu_model(), "load": load, **results, "sigterm_during_open": stops}
        args.json.write_text(json.dumps(figures, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
