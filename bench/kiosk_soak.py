"""The kiosk soak: a time-compressed run under Xvfb with injected faults (measures and prints).

::

    python -m bench.kiosk_soak --minutes 3 --time-scale 10 [--chart docs/kiosk_soak_rss.png]
                               [--json OUT.json]

``--minutes`` is real time; the kiosk plays ``minutes x time-scale`` minutes of playlist time
(3 real minutes at 10x = 30 minutes of playlist). Everything is real: an Xvfb server with two
RandR monitors (``MAIN`` and the 320x240 ``PANEL``), ``lfd kiosk`` as a subprocess with a
systemd notify socket and a watchdog, an emulated LSP serial panel (``lfd emulate serial``
on a pty behind a stable symbolic link), stills, a quilt interlaced on the GPU path, and a
short H.264 video made with PyAV.

Faults, at fixed fractions of the run, each expected in the log exactly once:

====  ======================================  ==========================================
 at   fault                                   expected log line
====  ======================================  ==========================================
20 %  the long still deleted while on screen  ``skipping long.png: ... no such file``
35 %  a corrupt file dropped in (the playlist ``skipping dropped.png: <decoder's reason>``
      names it; it was missing until then)
50 %  the playlist rewritten (one more item)  ``reloaded, 6 items``
65 %  the panel's monitor removed, restored   ``went away`` then ``is back after``
80 %  the panel unplugged, plugged back       ``unplugged`` then ``plugged in``
====  ======================================  ==========================================

Measured: that the kiosk never stops (alive at the end, watchdog pings never further apart
than ``WatchdogSec``), its RSS over time (``VmRSS`` from ``/proc/PID/status`` every second;
growth = median of the last 10 % of samples against the median of the 20-30 % window, after
warm-up), each fault's log count, the frame statistics of ``--stats``, the time from the
playlist edit to its effect, and the time from the monitor's return to pixels on it. The
floor for the latter is measured in the same run: opening a bare
:class:`~lfd.output.window.PanelWindow` on the same monitor and presenting one frame from
this process (no playlist, no decoding, no Python start-up).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import statistics
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from tests.lfd.kiosk.harness import (  # noqa: E402 - the repository's test harness
    KioskProcess,
    NotifyListener,
    SerialPanel,
    noise,
    noise_png,
    remove_monitor,
    set_monitor,
    small_profile,
    write_json_atomically,
)
from tests.xvfb import VirtualMonitor, XvfbServer, grab_root, start_xvfb  # noqa: E402

PANEL_SIZE = (320, 240)
MAIN = VirtualMonitor("MAIN", 0, 0, 320, 480)
PANEL = VirtualMonitor("PANEL", 320, 0, *PANEL_SIZE)
WATCHDOG_S = 2.0
SERIAL = "LKG-PSOAK0001"

#: Fault name -> (fraction of the run, regex of the line expected exactly once).
FAULTS: dict[str, tuple[float, str]] = {
    "item deleted while playing": (0.20, r"skipping long\.png: .*no such file"),
    "corrupt file dropped in": (0.35, r"skipping dropped\.png: (?!.*no such file)"),
    "playlist rewritten": (0.50, r"reloaded, 6 items"),
    "monitor removed": (0.65, r"monitor PANEL .*went away"),
    "monitor restored": (0.65, r"monitor .*PANEL .* is back after"),
    "panel unplugged": (0.80, rf"panel {SERIAL} unplugged"),
    "panel plugged back": (0.80, rf"panel {SERIAL} plugged in"),
}


@dataclass
class SoakResult:
    """What one soak run measured."""

    cpu: str
    minutes_real: float
    time_scale: float
    playlist_minutes: float
    load_average: float
    alive_at_end: bool = False
    exit_status: int | None = None
    rss_samples: list[tuple[float, float]] = field(default_factory=list)  # (s, MiB)
    rss_growth_percent: float = 0.0
    fault_times: dict[str, float] = field(default_factory=dict)
    fault_log_counts: dict[str, int] = field(default_factory=dict)
    watchdog_pings: int = 0
    watchdog_max_gap_s: float = 0.0
    stats: dict[str, Any] = field(default_factory=dict)
    edit_to_effect_ms: list[float] = field(default_factory=list)
    edit_to_new_item_on_screen_s: float | None = None
    monitor_return_to_pixels_ms: float | None = None
    monitor_return_external_s: float | None = None
    window_floor_ms: float | None = None
    log_lines: int = 0
    log: list[str] = field(default_factory=list)


def cpu_model() -> str:
    """``model name`` and ``model`` from /proc/cpuinfo (the rules ask for both)."""
    name, model = platform.processor() or "unknown", "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name" and name in ("unknown", platform.processor()):
                name = value.strip()
            elif key.strip() == "model" and model == "?":
                model = value.strip()
    except OSError:
        pass
    return f"{name} (model {model})"


def rss_mib(pid: int) -> float | None:
    """``VmRSS`` of a process, MiB (None when it is gone)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def make_video(path: Path, width: int, height: int, seconds: float = 2.0, fps: int = 25) -> None:
    """A native-size H.264 clip made with PyAV: a noise pattern scrolling one pixel a frame."""
    import av

    base = noise(width, height, seed=77)
    temporary = path.with_name(f".{path.name}.tmp.mp4")
    with av.open(str(temporary), "w") as container:
        stream = container.add_stream("libx264", rate=fps)
        stream.width, stream.height, stream.pix_fmt = width, height, "yuv420p"
        for index in range(int(seconds * fps)):
            frame = av.VideoFrame.from_ndarray(np.roll(base, index, axis=1), format="rgb24")
            container.mux(stream.encode(frame))
        container.mux(stream.encode(None))
    os.replace(temporary, path)


def make_show(folder: Path) -> tuple[Path, dict[str, np.ndarray]]:
    """Media and the playlist; the stills' pixels by name (for screenshots)."""
    width, height = PANEL_SIZE
    stills = {
        name: noise_png(folder / name, width, height, seed)
        for seed, name in enumerate(("a.png", "long.png", "c.png", "new.png"))
    }
    quilt = noise(640, 480, seed=90)  # 4x3 tiles of 160x160
    from conversion.imageio import write_image

    write_image(folder / "scene_qs4x3a1.png", quilt)
    make_video(folder / "clip.mp4", width, height)
    playlist = folder / "playlist.json"
    write_json_atomically(playlist, playlist_data(with_new=False))
    return playlist, stills


def playlist_data(*, with_new: bool) -> dict[str, Any]:
    """Five items (a still, a long still, a quilt, a video, a missing file), crossfades."""
    items: list[dict[str, Any]] = [
        {"source": "a.png"},
        {"source": "long.png", "duration": 60},
        {"source": "scene_qs4x3a1.png", "transition": {"kind": "crossfade", "seconds": 1}},
        {"source": "clip.mp4", "plays": 2},
        {"source": "dropped.png"},
    ]
    if with_new:
        items.insert(1, {"source": "new.png", "transition": {"kind": "crossfade", "seconds": 1}})
    return {"version": 1, "loop": True, "items": items}


def panel_crop(server: XvfbServer, monitor: VirtualMonitor = PANEL) -> np.ndarray:
    return monitor.crop(grab_root(server))


def wait_until(condition: Any, timeout: float, step: float = 0.05) -> float | None:
    """Poll ``condition()`` until true; the monotonic time it was, or None on timeout."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return time.monotonic()
        time.sleep(step)
    return None


def window_floor_ms(server: XvfbServer, repeats: int = 5) -> float:
    """Opening a bare PanelWindow on the panel's monitor and presenting one frame, ms (the
    fastest of ``repeats``: a floor)."""
    from lfd.output.screens import list_randr_monitors, select_monitor
    from lfd.output.window import PanelWindow

    saved = dict(os.environ)
    os.environ.update(server.env)
    frame = noise(*PANEL_SIZE, seed=5)
    times = []
    try:
        for _ in range(repeats):
            start = time.perf_counter()
            monitor = select_monitor(list_randr_monitors() or [], "PANEL")
            with PanelWindow(monitor, title="floor") as window:
                window.present(frame)
                times.append((time.perf_counter() - start) * 1000.0)
    finally:
        os.environ.clear()
        os.environ.update(saved)
    return min(times)


def run_soak(minutes: float, time_scale: float, *, quiet: bool = False) -> SoakResult:
    """One soak run (see the module docstring); returns what it measured."""
    total_s = minutes * 60.0
    result = SoakResult(
        cpu=cpu_model(),
        minutes_real=minutes,
        time_scale=time_scale,
        playlist_minutes=minutes * time_scale,
        load_average=float(Path("/proc/loadavg").read_text().split()[0]),
    )

    def say(text: str) -> None:
        if not quiet:
            print(f"[{time.monotonic() - started:7.1f} s] {text}", flush=True)

    started = time.monotonic()
    with (
        tempfile.TemporaryDirectory(prefix="lfd-soak-") as temporary,
        start_xvfb(640, 480, monitors=(MAIN, PANEL)) as server,
    ):
        folder = Path(temporary)
        os.environ.setdefault("LFD_PROFILE_DIR", str(folder / "store"))
        profile = small_profile(folder, *PANEL_SIZE, serial=SERIAL)
        playlist, stills = make_show(folder)
        result.window_floor_ms = window_floor_ms(server)
        panel = SerialPanel(folder / "lkg-panel", profile)
        panel.plug()
        listener = NotifyListener(folder / "notify")
        stats_path = folder / "stats.json"
        env = {
            **server.env,
            "NOTIFY_SOCKET": str(listener.path),
            "WATCHDOG_USEC": str(int(WATCHDOG_S * 1e6)),
            "LFD_PROFILE_DIR": os.environ["LFD_PROFILE_DIR"],
        }
        process = KioskProcess(
            [
                str(playlist),
                "--port",
                panel.url,
                "--panel-check",
                "1",
                "--time-scale",
                str(time_scale),
                "--stats",
                str(stats_path),
            ],
            env,
        )
        pid = process.process.pid
        try:
            process.wait_for(r"showing on monitor")
            started = time.monotonic()
            say(f"kiosk {pid} playing; {result.playlist_minutes:g} min of playlist ahead")
            pending = sorted({fraction for fraction, _ in FAULTS.values()})
            next_sample = 0.0
            # Every fault is injected even when earlier ones took longer than planned.
            while (elapsed := time.monotonic() - started) < total_s or pending:
                if elapsed >= next_sample:
                    rss = rss_mib(pid)
                    if rss is None:
                        break
                    result.rss_samples.append((round(elapsed, 2), round(rss, 2)))
                    next_sample += 1.0
                if pending and elapsed >= pending[0] * total_s:
                    fraction = pending.pop(0)
                    _inject(
                        fraction,
                        server,
                        folder,
                        playlist,
                        stills,
                        panel,
                        process,
                        result,
                        say,
                        total_s,
                    )
                    result.fault_times.update(
                        {
                            name: round(time.monotonic() - started, 1)
                            for name, (f, _) in FAULTS.items()
                            if f == fraction
                        }
                    )
                time.sleep(0.1)
            # Let the last faults show in the log (a no-op in a long run).
            for _, pattern in FAULTS.values():
                try:
                    process.wait_for(pattern, 30)
                except AssertionError:
                    break
            result.alive_at_end = process.process.poll() is None
            say(f"alive at the end: {result.alive_at_end}; SIGTERM")
            result.exit_status = process.terminate()
        finally:
            process.kill()
            panel.unplug()
            listener.close()
        pings = listener.times("WATCHDOG")
        result.watchdog_pings = len(pings)
        result.watchdog_max_gap_s = (
            round(float(np.max(np.diff(pings))), 3) if len(pings) > 1 else 0.0
        )
        if stats_path.exists():
            result.stats = json.loads(stats_path.read_text())
        result.log = list(process.lines)
        result.log_lines = len(process.lines)
    for name, (_, pattern) in FAULTS.items():
        result.fault_log_counts[name] = sum(1 for line in result.log if re.search(pattern, line))
    result.edit_to_effect_ms = [
        float(m[1]) for line in result.log if (m := re.search(r"took effect (\d+) ms", line))
    ]
    returned = [
        float(m[1])
        for line in result.log
        if (m := re.search(r"PANEL (\d+) ms after it returned", line))
    ]
    result.monitor_return_to_pixels_ms = returned[0] if returned else None
    result.rss_growth_percent = rss_growth(result.rss_samples, total_s)
    return result


def _inject(
    fraction: float,
    server: XvfbServer,
    folder: Path,
    playlist: Path,
    stills: dict[str, np.ndarray],
    panel: SerialPanel,
    process: KioskProcess,
    result: SoakResult,
    say: Any,
    total_s: float,
) -> None:
    # How long the monitor and the panel stay away: 3 s and 2 s in the 3-minute run, less
    # in a short one (the test), never under half a second.
    away_s = max(0.5, min(3.0, total_s / 60.0))
    if fraction == 0.20:
        on_screen = wait_until(lambda: np.array_equal(panel_crop(server), stills["long.png"]), 60)
        (folder / "long.png").unlink()
        say(f"deleted long.png {'while on screen' if on_screen else '(never seen on screen)'}")
    elif fraction == 0.35:
        temporary = folder / ".dropped.tmp"
        temporary.write_bytes(b"\x89PNG\r\n\x1a\n" + os.urandom(4096))
        os.replace(temporary, folder / "dropped.png")
        say("dropped a corrupt dropped.png in")
    elif fraction == 0.50:
        edited = time.monotonic()
        write_json_atomically(playlist, playlist_data(with_new=True))
        say("rewrote the playlist (new.png added)")
        shown = wait_until(lambda: np.array_equal(panel_crop(server), stills["new.png"]), 120)
        result.edit_to_new_item_on_screen_s = None if shown is None else round(shown - edited, 2)
    elif fraction == 0.65:
        remove_monitor(server, "PANEL")
        say("removed monitor PANEL")
        process.wait_for(r"went away", 30, after=0)
        time.sleep(away_s)
        set_monitor(server, PANEL)
        returned = time.monotonic()
        shown = wait_until(lambda: panel_crop(server).any(), 60, step=0.01)
        result.monitor_return_external_s = None if shown is None else round(shown - returned, 3)
        say(f"restored monitor PANEL; pixels after {result.monitor_return_external_s} s")
    elif fraction == 0.80:
        panel.unplug()
        say("unplugged the panel")
        process.wait_for(r"unplugged", 30)
        time.sleep(max(0.5, away_s - 1.0))
        panel.plug()
        say("plugged the panel back")
        process.wait_for(r"plugged in", 30)


def rss_growth(samples: list[tuple[float, float]], total_s: float) -> float:
    """Percent growth: median RSS of the last 10 % of the run against the 20-30 % window."""
    early = [rss for t, rss in samples if 0.2 * total_s <= t < 0.3 * total_s]
    late = [rss for t, rss in samples if t >= 0.9 * total_s]
    if not early or not late:
        return float("nan")
    return round((statistics.median(late) / statistics.median(early) - 1.0) * 100.0, 2)


def chart(result: SoakResult, path: Path) -> None:
    """RSS over time with the faults marked, and the latencies against their floor."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, (left, right) = plt.subplots(
        1, 2, figsize=(11, 4), gridspec_kw={"width_ratios": [3, 1.3]}
    )
    times = [t / 60.0 * result.time_scale for t, _ in result.rss_samples]
    left.plot(times, [rss for _, rss in result.rss_samples], color="tab:blue", lw=1.5)
    grouped: dict[float, list[str]] = {}
    for name, when in result.fault_times.items():
        grouped.setdefault(when, []).append(name)
    for when, names in grouped.items():
        x = when / 60.0 * result.time_scale
        left.axvline(x, color="tab:red", lw=0.8, ls="--")
        label = " / ".join(names)
        left.text(x, left.get_ylim()[0], label, rotation=90, va="bottom", ha="right", fontsize=7)
    left.set_xlabel(f"playlist time, minutes ({result.time_scale:g}x compressed)")
    left.set_ylabel("kiosk RSS (VmRSS), MiB")
    left.set_title(f"RSS over the soak: {result.rss_growth_percent:+.2f} % after warm-up")
    left.grid(alpha=0.3)
    bars = {
        "window + frame\n(floor)": result.window_floor_ms,
        "monitor return\n-> pixels": result.monitor_return_to_pixels_ms,
    }
    names = [k for k, v in bars.items() if v is not None]
    right.bar(names, [bars[k] for k in names], color=["tab:gray", "tab:green"][: len(names)])
    right.set_ylabel("ms")
    right.set_title("return to pixels vs floor", fontsize=10)
    figure.suptitle(f"lfd kiosk soak on {result.cpu}", fontsize=9)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.tmp.png")
    figure.savefig(temporary, dpi=110)
    plt.close(figure)
    os.replace(temporary, path)


def report(result: SoakResult) -> str:
    """The figures as text (what docs/benchmarks.md records)."""
    stats = result.stats
    lines = [
        f"CPU: {result.cpu}; load average at start {result.load_average:.2f}",
        f"run: {result.minutes_real:g} real min at {result.time_scale:g}x = "
        f"{result.playlist_minutes:g} min of playlist",
        f"never stopped: alive at end {result.alive_at_end}, exit {result.exit_status} on SIGTERM, "
        f"{result.watchdog_pings} watchdog pings, largest gap {result.watchdog_max_gap_s} s "
        f"(WatchdogSec {WATCHDOG_S:g} s)",
        f"RSS: {result.rss_samples[0][1] if result.rss_samples else '?'} -> "
        f"{result.rss_samples[-1][1] if result.rss_samples else '?'} MiB; growth after warm-up "
        f"{result.rss_growth_percent:+.2f} % (limit 5 %)",
        "faults logged (expected 1 each): "
        + ", ".join(f"{name} {count}" for name, count in result.fault_log_counts.items()),
        f"frames: presented {stats.get('frames_presented')}, dropped {stats.get('frames_dropped')}, "
        f"p50 {stats.get('frame_ms_p50')} ms, p99 {stats.get('frame_ms_p99')} ms, "
        f"decoder {stats.get('decoder')}, interlacer {stats.get('interlacer')}",
        f"edit -> effect (kiosk): {result.edit_to_effect_ms} ms; edit -> new item on screen "
        f"{result.edit_to_new_item_on_screen_s} s",
        f"monitor return -> pixels: {result.monitor_return_to_pixels_ms} ms (kiosk), "
        f"{result.monitor_return_external_s} s (screenshots); floor (bare window + one frame) "
        f"{result.window_floor_ms:.0f} ms"
        + (
            f" -> {result.monitor_return_to_pixels_ms / result.window_floor_ms:.1f}x the floor"
            if result.monitor_return_to_pixels_ms and result.window_floor_ms
            else ""
        ),
        f"log: {result.log_lines} lines in all",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=3.0, help="real minutes (default 3)")
    parser.add_argument("--time-scale", type=float, default=10.0, help="compression (default 10)")
    parser.add_argument("--chart", type=Path, default=REPO / "docs" / "kiosk_soak_rss.png")
    parser.add_argument("--json", type=Path, default=None, help="write every figure here")
    args = parser.parse_args(argv)
    result = run_soak(args.minutes, args.time_scale)
    print(report(result))
    chart(result, args.chart)
    print(f"chart: {args.chart}")
    if args.json is not None:
        args.json.write_text(json.dumps(asdict(result), indent=2) + "\n")
    ok = (
        result.alive_at_end
        and result.rss_growth_percent < 5.0
        and all(count == 1 for count in result.fault_log_counts.values())
    )
    print("verdict:", "PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
