"""The kiosk opens an item on a worker thread: the watchdog, signals and the screen go on meanwhile.

The kiosk runs as a real subprocess under Xvfb through :mod:`tests.lfd.kiosk.slow_open`,
which only delays the real :func:`lfd.playback.sources.open_media` for one file name and
follows every source it returns. Heartbeats arrive on a real unix datagram socket standing
in for systemd (``NOTIFY_SOCKET``). The same runs check ``--fast-decode`` and the playlist
item's ``fast_decode``: while the slow item opens, the previous item's last frame stays on
screen, and it is compared subpixel for subpixel with that frame decoded with and without
FFmpeg's deblocking filter.
"""

from __future__ import annotations

import json
import re
import signal
import threading
import time
from collections.abc import Iterator
from itertools import pairwise
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from tests.lfd.kiosk.harness import (
    KioskProcess,
    NotifyListener,
    noise_png,
    remove_monitor,
    set_monitor,
    small_profile,
    write_json_atomically,
)
from tests.xvfb import VirtualMonitor, XvfbServer, grab_root, start_xvfb

PANEL = VirtualMonitor("PANEL", 0, 0, 160, 120)
SIZE = (PANEL.width, PANEL.height)
#: The quilt video: 4x3 tiles of 16x16, one frame, coarsely quantised (the deblocking filter
#: has block edges to smooth).
CLIP = "clip_qs4x3a0.75.mp4"


@pytest.fixture
def server() -> Iterator[XvfbServer]:
    with start_xvfb(200, 150, monitors=(PANEL,)) as xvfb:
        yield xvfb


def one_frame_quilt_video(folder: Path) -> Path:
    from tests.lfd.playback.media import noise, write_video

    return write_video(folder / CLIP, [noise(64, 48, 7, block=3)], options={"crf": "40"})


def panel_image_of(clip: Path, profile: Path, **codec_options: str) -> NDArray[np.uint8]:
    """The panel image of the clip's frame decoded with ``codec_options``: YUV planes from
    PyAV, the reference YUV->RGB conversion and the float64 reference interlacer."""
    import av

    from conversion.interlace.gpu import yuv_to_rgb_reference
    from conversion.interlace.reference import interlace_reference
    from conversion.quilt import QuiltLayout
    from conversion.video_io import read_frames
    from lfd.profiles import render_parameters
    from lfd.profiles.io import load_profile_file

    with av.open(str(clip)) as container:
        stream = container.streams.video[0]
        stream.codec_context.options = codec_options
        frame = next(container.decode(stream))
        planes = [
            np.frombuffer(plane, np.uint8).reshape(-1, plane.line_size) for plane in frame.planes
        ]
    y, u, v = planes[0][:48, :64], planes[1][:24, :32], planes[2][:24, :32]
    tagged = next(read_frames(clip, output="planes"))  # the matrix and range the player uses
    rgb = yuv_to_rgb_reference(
        y, u, v, matrix=tagged.matrix, range="pc" if tagged.full_range else "tv"
    )
    params = render_parameters(load_profile_file(profile))
    return interlace_reference(rgb, params, QuiltLayout(4, 3, 64, 48, 0.75))


def fast_and_full(clip: Path, profile: Path) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
    """The panel image decoded without and with the deblocking filter (they must differ)."""
    fast = panel_image_of(clip, profile, skip_loop_filter="all")
    full = panel_image_of(clip, profile)
    assert np.mean(fast != full) > 0.01  # the filter changes the picture, so the check bites
    return fast, full


def prepare_show(folder: Path) -> tuple[Path, NDArray[np.uint8], NDArray[np.uint8]]:
    """The small panel's profile, the clip and ``slow.png`` in ``folder``; the profile and the
    clip's panel image decoded without and with the deblocking filter."""
    profile = small_profile(folder)
    fast, full = fast_and_full(one_frame_quilt_video(folder), profile)
    noise_png(folder / "slow.png", *SIZE, seed=5)
    return profile, fast, full


def shown(server: XvfbServer) -> NDArray[np.uint8]:
    return PANEL.crop(grab_root(server))


def wait_for_pixels(server: XvfbServer, expected: NDArray[np.uint8], timeout: float = 30) -> float:
    """Poll screenshots until the panel shows ``expected``; the monotonic time it did."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if np.array_equal(shown(server), expected):
            return time.monotonic()
        time.sleep(0.02)
    raise AssertionError("the panel never showed the expected frame")


def slow_kiosk(
    playlist: Path,
    profile: Path,
    server: XvfbServer,
    delays: str,
    report: Path,
    *extra: str,
    **env: str,
) -> KioskProcess:
    return KioskProcess(
        [str(playlist), "--profile", str(profile), "--cpu", *extra],
        {
            **server.env,
            "LFD_TEST_SLOW_OPEN": delays,
            "LFD_TEST_OPEN_REPORT": str(report),
            **env,
        },
        module="tests.lfd.kiosk.slow_open",
    )


def delay_edge(process: KioskProcess, edge: str, name: str) -> float:
    """The monotonic time the wrapper's delay of ``name`` started or ended (its first)."""
    return float(process.wait_for(rf"slow-open: {edge} {re.escape(name)} ([\d.]+)")[1])


def every_source_closed(report: Path) -> dict[str, dict[str, int]]:
    counts = json.loads(report.read_text())
    for name, count in counts.items():
        assert count["opened"] == count["closed"], f"{name}: {count}"
    return counts


def test_the_watchdog_keeps_pinging_while_an_item_opens_and_fast_decode_reaches_the_player(
    server: XvfbServer, tmp_path: Path
) -> None:
    profile, fast, _ = prepare_show(tmp_path)
    slow = noise_png(tmp_path / "slow.png", *SIZE, seed=5)
    playlist = tmp_path / "playlist.json"
    items = [{"source": CLIP}, {"source": "slow.png", "duration": 0.5}]
    write_json_atomically(playlist, {"version": 1, "items": items})
    listener = NotifyListener(tmp_path / "notify")
    report = tmp_path / "opens.json"
    process = slow_kiosk(
        playlist,
        profile,
        server,
        "slow.png:2.5",
        report,
        "--fast-decode",
        NOTIFY_SOCKET=str(listener.path),
        WATCHDOG_USEC="400000",
    )
    try:
        start = delay_edge(process, "start", "slow.png")
        # While slow.png opens, the clip's frame stays up, decoded without deblocking.
        assert np.array_equal(shown(server), fast)
        read_at = time.monotonic()
        end = delay_edge(process, "end", "slow.png")
        assert read_at < end, "the screen was read after the open"
        wait_for_pixels(server, slow)
        assert process.terminate() == 0
    finally:
        process.kill()
        listener.close()
    pings = np.array(listener.times("WATCHDOG"))
    during = pings[(pings > start) & (pings < end)]
    # Half of WATCHDOG_USEC is 0.2 s: a loop blocked in the open would send none in 2.5 s.
    assert len(during) >= 5, f"{len(during)} pings in the {end - start:.1f} s open"
    around = np.concatenate([[start], during, [end]])
    gaps = [b - a - process.run_queue.waited(a, b) for a, b in pairwise(around)]
    assert max(gaps) < 1.0, f"largest gap net of run-queue wait {max(gaps):.2f} s"
    assert process.count(r"Traceback") == 0
    counts = every_source_closed(report)
    assert counts["slow.png"]["opened"] >= 1 and counts[CLIP]["opened"] >= 1


def test_an_open_past_the_time_limit_is_skipped_and_its_late_source_closed(
    server: XvfbServer, tmp_path: Path
) -> None:
    profile, fast, _ = prepare_show(tmp_path)
    after = noise_png(tmp_path / "after.png", *SIZE, seed=6)
    playlist = tmp_path / "playlist.json"
    items = [
        {"source": CLIP, "fast_decode": True},  # the item's own choice, no --fast-decode
        {"source": "slow.png"},
        {"source": "after.png", "duration": 6.0},
    ]
    write_json_atomically(playlist, {"version": 1, "loop": False, "items": items})
    stats_path = tmp_path / "stats.json"
    report = tmp_path / "opens.json"
    process = slow_kiosk(
        playlist,
        profile,
        server,
        "slow.png:5",
        report,
        "--open-timeout",
        "1.5",
        "--stats",
        str(stats_path),
    )
    try:
        delay_edge(process, "start", "slow.png")
        assert np.array_equal(shown(server), fast)
        skipped = process.wait_for(r"skipping slow\.png: (.*)")
        assert skipped[1] == "opening took longer than 1.5 s (--open-timeout)"
        moved_on = wait_for_pixels(server, after)
        # The kiosk moved on at the limit, before the open came back (during after.png).
        assert moved_on < delay_edge(process, "end", "slow.png")
        status = process.process.wait(timeout=30)  # loop false: one pass, then it ends
    finally:
        process.kill()
    assert status == 1  # an item failed
    assert process.count(r"skipping slow\.png") == 1
    stats = json.loads(stats_path.read_text())
    rows = {Path(item["source"]).name: item for item in stats["items"]}
    assert rows["slow.png"]["error"] == "opening took longer than 1.5 s (--open-timeout)"
    assert rows["slow.png"]["times_shown"] == 0 and rows["after.png"]["times_shown"] == 1
    counts = every_source_closed(report)
    assert counts["slow.png"] == {"opened": 1, "closed": 1}  # returned late, closed anyway


def test_sigterm_during_an_open_stops_the_kiosk_at_once(server: XvfbServer, tmp_path: Path) -> None:
    profile, _, full = prepare_show(tmp_path)
    playlist = tmp_path / "playlist.json"
    items = [{"source": CLIP, "fast_decode": False}, {"source": "slow.png"}]
    write_json_atomically(playlist, {"version": 1, "items": items})
    report = tmp_path / "opens.json"
    process = slow_kiosk(playlist, profile, server, "slow.png:120", report, "--fast-decode")
    try:
        process.wait_for(r"slow-open: start slow\.png")
        # The item's "fast_decode": false wins over --fast-decode: the deblocked frame.
        assert np.array_equal(shown(server), full)
        signalled = time.monotonic()
        process.process.send_signal(signal.SIGTERM)
        process.wait_for(r"stopping: SIGTERM", timeout=30)
        stopped = time.monotonic()
        status = process.process.wait(timeout=30)
    finally:
        process.kill()
    assert status == 0
    waited = process.run_queue.waited(signalled, stopped)
    # The loop notices a stop within one tick (50 ms); the rest is the CPU others took.
    assert stopped - signalled - waited < 2.0, (stopped - signalled, waited)
    counts = every_source_closed(report)
    assert "slow.png" not in counts  # still sleeping in the worker: nothing was returned


def test_the_monitor_leaving_during_an_open_is_noticed_and_the_item_opens_again_on_return(
    server: XvfbServer, tmp_path: Path
) -> None:
    profile, _, _ = prepare_show(tmp_path)
    slow = noise_png(tmp_path / "slow.png", *SIZE, seed=5)
    playlist = tmp_path / "playlist.json"
    write_json_atomically(playlist, {"version": 1, "items": [{"source": "slow.png"}]})
    report = tmp_path / "opens.json"
    process = slow_kiosk(playlist, profile, server, "slow.png:4", report)
    try:
        delay_edge(process, "start", "slow.png")
        remove_monitor(server, "PANEL")
        process.wait_for(r"monitor PANEL .* went away.*waiting for it to return")
        noticed = time.monotonic()
        # Noticed by the monitor check the loop makes while the item opens, not after it.
        assert noticed < delay_edge(process, "end", "slow.png")
        set_monitor(server, PANEL)
        process.wait_for(r"monitor .*PANEL 160x120\+0\+0 is back after")
        # The interrupted item opens again from its start, and shows.
        process.wait_for(r"slow-open: start slow\.png", after=len(process.lines))
        wait_for_pixels(server, slow)
        assert process.terminate() == 0
    finally:
        process.kill()
    assert process.count(r"went away") == 1 and process.count(r"Traceback") == 0
    counts = every_source_closed(report)
    assert counts["slow.png"]["opened"] >= 2  # the abandoned open came back and was closed


def test_a_source_that_arrives_after_it_was_abandoned_is_closed_by_the_worker(
    tmp_path: Path,
) -> None:
    from lfd.errors import InputError
    from lfd.kiosk.runner import _MediaOpening
    from lfd.playback.sources import open_media

    path = tmp_path / "panel.png"
    noise_png(path, *SIZE, seed=9)
    closed: list[str] = []
    release = threading.Event()

    def opener() -> object:
        release.wait(10)
        source = open_media(path, panel_size=SIZE)  # the real open
        real_close = source.close
        source.close = lambda: (closed.append(source.kind), real_close())  # type: ignore[method-assign]
        return source

    late = _MediaOpening(path, opener)
    assert not late.wait(0.05) and late.running
    late.abandon()
    release.set()
    assert late.wait(10)
    late._thread.join(10)
    assert closed == ["panel"]  # closed by the worker, once

    closed.clear()
    ready = _MediaOpening(path, opener)
    assert ready.wait(10)
    ready.abandon()  # the result was there: abandon closes it
    assert closed == ["panel"]

    taken = _MediaOpening(path, opener)
    assert taken.wait(10)
    source = taken.take()
    assert source.kind == "panel" and closed == ["panel"]  # the caller's now, not closed
    taken.abandon()
    assert closed == ["panel"]

    missing = _MediaOpening(
        tmp_path / "gone.png", lambda: open_media(tmp_path / "gone.png", panel_size=SIZE)
    )
    assert missing.wait(10)
    with pytest.raises(InputError, match="no such file"):
        missing.take()
