"""The kiosk end to end under a real Xvfb: hot reload, broken items, monitor hot-plug, systemd notify.

Each test runs ``lfd kiosk`` as a subprocess on a 400x300 X screen with two RandR monitors:
``MAIN`` (200x300) and ``PANEL`` (160x120, the size of the small test panel). What the
kiosk shows is read back with ``xwd -root`` and compared with the item pixel for pixel.
"""

from __future__ import annotations

import json
import os
import signal
import statistics
import time
from collections.abc import Iterator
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

MAIN = VirtualMonitor("MAIN", 0, 0, 200, 300)
PANEL = VirtualMonitor("PANEL", 200, 0, 160, 120)
SIZE = (PANEL.width, PANEL.height)


@pytest.fixture
def server() -> Iterator[XvfbServer]:
    with start_xvfb(400, 300, monitors=(MAIN, PANEL)) as xvfb:
        yield xvfb


def panel_pixels(server: XvfbServer, monitor: VirtualMonitor = PANEL) -> NDArray[np.uint8]:
    return monitor.crop(grab_root(server))


def wait_for_pixels(
    server: XvfbServer,
    expected: NDArray[np.uint8],
    monitor: VirtualMonitor = PANEL,
    timeout: float = 30,
) -> float:
    """Poll screenshots until ``monitor`` shows ``expected``; the monotonic time it did."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if np.array_equal(panel_pixels(server, monitor), expected):
            return time.monotonic()
        time.sleep(0.02)
    raise AssertionError(f"monitor {monitor.name} never showed the expected frame")


def kiosk(
    playlist: Path, profile: Path, server: XvfbServer, *extra: str, **env: str
) -> KioskProcess:
    return KioskProcess(
        [str(playlist), "--profile", str(profile), "--display", "auto", *extra],
        {**server.env, **env},
    )


def test_hot_reload_without_a_black_frame_watchdog_and_clean_stop(
    server: XvfbServer, tmp_path: Path
) -> None:
    profile = small_profile(tmp_path)
    first = noise_png(tmp_path / "first.png", *SIZE, seed=1)
    playlist = tmp_path / "playlist.json"
    write_json_atomically(
        playlist, {"version": 1, "items": [{"source": "first.png", "duration": 0.6}]}
    )
    stats_path = tmp_path / "stats.json"
    listener = NotifyListener(tmp_path / "notify")
    process = kiosk(
        playlist,
        profile,
        server,
        "--stats",
        str(stats_path),
        NOTIFY_SOCKET=str(listener.path),
        WATCHDOG_USEC="400000",
    )
    try:
        process.wait_for(r"showing on monitor 1 PANEL 160x120\+200\+0")
        wait_for_pixels(server, first)

        # A broken edit is refused once; the previous list plays on.
        playlist.write_text('{"version": 1, "items": [{"source": "first.png", "duration": 1e999}]}')
        process.wait_for(r"playlist edit refused, the previous list plays on: .*items\.0\.duration")
        time.sleep(2.2)  # another fingerprint of the same broken file: no second line
        assert np.array_equal(panel_pixels(server), first)

        second = noise_png(tmp_path / "second.png", *SIZE, seed=2)
        edited = time.monotonic()
        write_json_atomically(
            playlist, {"version": 1, "items": [{"source": "second.png", "duration": 0.6}]}
        )
        # Until the new item shows, every screenshot is the old frame: never black, never torn.
        frames_seen = 0
        while True:
            pixels = panel_pixels(server)
            frames_seen += 1
            if np.array_equal(pixels, second):
                break
            assert np.array_equal(pixels, first), "a frame other than the old item was shown"
            assert time.monotonic() - edited < 15, "the edit never took effect"
        latency = time.monotonic() - edited
        # The fingerprint is taken every 2 s and applied at the next item boundary (0.6 s).
        assert latency < 2.0 + 0.6 + 2.0
        assert frames_seen >= 2
        measured = process.wait_for(r"the edit took effect (\d+) ms after the file changed")
        assert 0 < int(measured[1]) < 5000
        process.wait_for(r"reloaded, 1 items")

        time.sleep(1.0)  # several watchdog periods
        assert process.terminate() == 0
    finally:
        process.kill()
        listener.close()
    assert process.count(r"stopping: SIGTERM") == 1
    assert process.count(r"reloaded") == 1  # one line per change, none per frame
    assert process.count(r"edit refused") == 1
    ready, pings, stopping = (listener.times(key) for key in ("READY", "WATCHDOG", "STOPPING"))
    assert len(ready) == 1 and len(stopping) == 1
    assert ready[0] < pings[0] and pings[-1] <= stopping[0]
    gaps = np.diff(pings)
    assert len(pings) >= 5
    assert 0.15 <= statistics.median(gaps) <= 0.5  # half of WATCHDOG_USEC = 0.2 s
    stats = json.loads(stats_path.read_text())
    assert stats["stopped"] == "SIGTERM"
    assert [item["source"] for item in stats["items"]] == [str(tmp_path / "second.png")]
    assert stats["items"][0]["times_shown"] >= 1 and stats["items"][0]["error"] is None
    assert stats["frames_presented"] >= 2 and stats["reloads"] == 1
    assert len(stats["edit_to_effect_ms"]) == 1


def test_deleted_and_corrupt_items_are_skipped_and_logged_once(
    server: XvfbServer, tmp_path: Path
) -> None:
    profile = small_profile(tmp_path)
    media = tmp_path / "show"
    media.mkdir()
    for name in ("a.png", "b.png", "c.png"):
        noise_png(media / name, *SIZE, seed=ord(name[0]))
    stats_path = tmp_path / "stats.json"
    process = kiosk(media, profile, server, "--stats", str(stats_path), LFD_KIOSK_TIME_SCALE="25")
    try:
        process.wait_for(r"showing on monitor")
        (media / "b.png").unlink()
        (media / "c.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"\x00garbage" * 50)
        process.wait_for(r"skipping c\.png: ")
        # A folder playlist changes when a file goes away: b.png is no longer an item.
        process.wait_for(r"reloaded, 2 items")
        time.sleep(3.0)  # ~150 passes of the 0.4 s (10 s / 25) items
        noise_png(media / "c.png", *SIZE, seed=3)
        process.wait_for(r"c\.png plays again")
        assert process.terminate() == 0
    finally:
        process.kill()
    assert process.count(r"skipping c\.png") == 1
    assert process.count(r"Traceback") == 0
    stats = json.loads(stats_path.read_text())
    rows = {Path(item["source"]).name: item for item in stats["items"]}
    assert set(rows) == {"a.png", "c.png"}
    assert rows["a.png"]["times_shown"] >= 4 and rows["a.png"]["error"] is None
    assert rows["c.png"]["error"] is None and rows["c.png"]["times_shown"] >= 1


def test_a_missing_file_in_a_json_playlist_is_one_line_once(
    server: XvfbServer, tmp_path: Path
) -> None:
    profile = small_profile(tmp_path)
    noise_png(tmp_path / "a.png", *SIZE, seed=1)
    playlist = tmp_path / "p.json"
    write_json_atomically(
        playlist,
        {
            "version": 1,
            "items": [
                {"source": "a.png", "duration": 0.2},
                {"source": "gone.png"},
                {"source": "pipe.png"},
            ],
        },
    )
    os.mkfifo(tmp_path / "pipe.png")  # a decoder would wait on it forever
    stats_path = tmp_path / "stats.json"
    process = kiosk(playlist, profile, server, "--stats", str(stats_path), "--seconds", "2.5")
    try:
        assert process.process.wait(timeout=60) == 1  # some item failed
    finally:
        process.kill()
    process.terminate()
    assert process.count(r"skipping gone\.png: .*no such file") == 1
    assert process.count(r"skipping pipe\.png: .*not a regular file") == 1
    rows = json.loads(stats_path.read_text())["items"]
    assert rows[0]["times_shown"] >= 5
    assert rows[1] == {
        "source": str(tmp_path / "gone.png"),
        "times_shown": 0,
        "error": rows[1]["error"],
    }
    assert "no such file" in rows[1]["error"]


def test_monitor_removed_and_restored_elsewhere(server: XvfbServer, tmp_path: Path) -> None:
    profile = small_profile(tmp_path)
    image = noise_png(tmp_path / "a.png", *SIZE, seed=5)
    playlist = tmp_path / "p.json"
    write_json_atomically(playlist, {"version": 1, "items": [{"source": "a.png", "duration": 1}]})
    process = kiosk(playlist, profile, server)
    try:
        process.wait_for(r"showing on monitor 1 PANEL")
        wait_for_pixels(server, image)
        remove_monitor(server, "PANEL")
        process.wait_for(r"monitor PANEL .* went away.*waiting for it to return")
        time.sleep(1.0)
        assert process.process.poll() is None  # still running, waiting
        moved = VirtualMonitor("PANEL", 220, 150, 160, 120)
        set_monitor(server, moved)
        returned = time.monotonic()
        shown = wait_for_pixels(server, image, moved)
        process.wait_for(r"monitor .*PANEL 160x120\+220\+150 is back after")
        measured = process.wait_for(r"pixels on monitor PANEL (\d+) ms after it returned")
        assert shown - returned < 10.0
        assert int(measured[1]) < 5000
        process.process.send_signal(signal.SIGINT)  # Ctrl-C: a clean stop, status 130
        assert process.process.wait(timeout=30) == 130
    finally:
        process.kill()
    assert process.terminate() == 130
    assert process.count(r"went away") == 1 and process.count(r"stopping: SIGINT") == 1


def test_a_hung_frame_loop_stops_the_watchdog(
    server: XvfbServer, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The pings come from the player's frame loop: while it hangs, systemd hears nothing."""
    from lfd.kiosk.runner import Kiosk, KioskOptions
    from lfd.playback.player import Player

    for key, value in server.env.items():
        monkeypatch.setenv(key, value)
    listener = NotifyListener(tmp_path / "notify")
    monkeypatch.setenv("NOTIFY_SOCKET", str(listener.path))
    monkeypatch.setenv("WATCHDOG_USEC", "200000")  # a ping every 0.1 s
    profile = small_profile(tmp_path)
    noise_png(tmp_path / "a.png", *SIZE, seed=1)
    playlist = tmp_path / "p.json"
    write_json_atomically(playlist, {"version": 1, "items": [{"source": "a.png", "duration": 0.3}]})
    hangs: list[tuple[float, float]] = []
    calls: list[float] = []
    play = Player.play

    def hanging_play(self: Player, source: object, **options: object) -> object:
        calls.append(time.monotonic())
        if len(calls) == 4:  # after three items (0.9 s) of normal play
            begin = time.monotonic()
            time.sleep(1.5)  # a decoder or GL call that does not return: no stop checks
            hangs.append((begin, time.monotonic()))
        return play(self, source, **options)

    monkeypatch.setattr(Player, "play", hanging_play)
    lines: list[str] = []
    kiosk = Kiosk(
        KioskOptions(playlist=playlist, profile=str(profile), seconds=3.5), log=lines.append
    )
    try:
        assert kiosk.run() == "time limit"
    finally:
        listener.close()
    assert len(hangs) == 1, lines
    begin, end = hangs[0]
    pings = listener.times("WATCHDOG")
    assert not [t for t in pings if begin + 0.05 < t < end - 0.05]  # silent while hung
    before = [t for t in pings if t < begin]
    after = [t for t in pings if t > end]
    assert len(before) >= 3 and len(after) >= 3  # and alive on both sides
    assert statistics.median(np.diff(before)) < 0.2


@pytest.mark.parametrize("flag", ["--cpu", "--gpu"])
def test_a_crossfade_between_quilts_blends_on_screen_with_either_interlacer(
    server: XvfbServer, tmp_path: Path, flag: str
) -> None:
    from conversion.interlace.reference import interlace_reference
    from conversion.quilt import QuiltLayout
    from lfd.profiles import render_parameters, resolve_profile

    profile = small_profile(tmp_path)
    params = render_parameters(resolve_profile(str(profile)))
    layout = QuiltLayout(4, 3, 64, 48, 0.75)
    panels = []
    for seed, name in enumerate(["a_qs4x3a0.75.png", "b_qs4x3a0.75.png"]):
        quilt = noise_png(tmp_path / name, 64, 48, seed=10 + seed)
        panels.append(interlace_reference(quilt, params, layout).astype(np.int16))
    first, second = panels
    # The test sees the screen through screenshots (xwd), one every `shot` seconds: on a
    # quiet machine 0.02-0.05 s, on a loaded one up to a second. The fade must last for
    # many of them to be seen blending (a timer's coincidence otherwise), so it scales
    # with the screenshot time measured here, the quiet value as its floor.
    timings = []
    for _ in range(3):
        started = time.monotonic()
        panel_pixels(server)
        timings.append(time.monotonic() - started)
    shot = statistics.median(timings) + 0.05  # + the polling loop's sleep
    hold, fade = 1.0, max(4.0, 16 * shot)
    playlist = tmp_path / "playlist.json"
    items = [
        {"source": "a_qs4x3a0.75.png", "duration": round(hold, 2)},
        {
            "source": "b_qs4x3a0.75.png",
            "duration": 60,
            "transition": {"kind": "crossfade", "seconds": round(fade, 2)},
        },
    ]
    write_json_atomically(playlist, {"version": 1, "items": items})
    low, high = np.minimum(first, second), np.maximum(first, second)
    # The shader differs from the float64 reference on ties at view boundaries (a few per
    # million subpixels; tests/conversion/test_interlace_gpu.py): a share, not every one.
    tolerance = 0.0 if flag == "--cpu" else 0.002
    process = kiosk(playlist, profile, server, flag)
    try:
        process.wait_for(r"showing on monitor 1 PANEL 160x120\+200\+0")
        deadline = time.monotonic() + 30 + 2 * (hold + fade)
        # The first item, or the fade from it already begun (a loaded machine's screenshot
        # may miss the 1 s the first item is up alone): every subpixel between the two.
        while True:
            shown = panel_pixels(server).astype(np.int16)
            outside = float(np.mean((shown < low) | (shown > high)))
            if outside <= tolerance:
                break
            assert time.monotonic() < deadline, (
                "the first item never showed",
                outside,
                process.lines[-4:],
            )
            time.sleep(0.02)
        blends = 0
        while time.monotonic() < deadline:
            shown = panel_pixels(server).astype(np.int16)
            if np.mean(shown != second) <= tolerance:
                break
            if np.mean(shown != first) > tolerance:  # mid-fade: between the two, per subpixel
                outside = (shown < low) | (shown > high)
                assert np.mean(outside) <= tolerance
                blends += 1
            time.sleep(0.05)
        else:
            raise AssertionError("the second item never showed")
        assert blends >= 3, (blends, shot)  # several blended frames were on screen in the fade
        assert process.terminate() == 0
    finally:
        process.kill()
