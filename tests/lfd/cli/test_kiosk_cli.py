"""``lfd kiosk`` through the real CLI in subprocesses: errors, the service unit, a panel on a pty.

The panel test runs ``lfd emulate serial`` (a real pty, LSP v1) behind a stable symbolic link,
unplugs it (the emulator stops, the pty disappears) and plugs it back (a new pty, the link
moved), as a USB serial panel behaves under udev's ``/dev/serial/by-id`` names.
"""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from tests.lfd.kiosk.harness import (
    REPO_ROOT,
    KioskProcess,
    SerialPanel,
    noise_png,
    small_profile,
    write_json_atomically,
)
from tests.xvfb import VirtualMonitor, XvfbServer, grab_root, start_xvfb

PANEL = VirtualMonitor("PANEL", 0, 0, 160, 120)


def run_lfd(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "lfd", *args],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        cwd=REPO_ROOT,
    )


@pytest.fixture
def server() -> Iterator[XvfbServer]:
    with start_xvfb(200, 150, monitors=(PANEL,)) as xvfb:
        yield xvfb


def assert_one_line_error(result: subprocess.CompletedProcess[str], *words: str) -> None:
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lfd: error: "), result.stderr
    assert "Traceback" not in result.stderr
    for word in words:
        assert word in lines[0]


@pytest.mark.parametrize(
    ("content", "words"),
    [
        ('{"version": 1, "items": [{"source": "a.png", "duration": 1e308}]}', ("24 h",)),
        ('{"version": 1, "items": [', ("malformed JSON",)),
        ('{"version": 1, "items": [{"source": "a.png", "loops": 2}]}', ("items.0.loops",)),
    ],
)
def test_a_bad_playlist_is_one_line_exit_2(tmp_path: Path, content: str, words: tuple[str]) -> None:
    path = tmp_path / "playlist.json"
    path.write_text(content)
    assert_one_line_error(run_lfd("kiosk", str(path)), str(path), *words)


def test_missing_playlist_and_no_display(tmp_path: Path) -> None:
    assert_one_line_error(run_lfd("kiosk", str(tmp_path / "none.json")), "no such playlist")
    (tmp_path / "a.png").write_bytes(b"")
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    assert_one_line_error(
        run_lfd("kiosk", str(tmp_path), "--profile", "lkg-go", env=env), "DISPLAY"
    )


def test_stats_may_not_overwrite_the_playlist(tmp_path: Path) -> None:
    path = tmp_path / "p.json"
    path.write_text('{"version": 1, "items": []}')
    assert_one_line_error(run_lfd("kiosk", str(path), "--stats", str(path)), "overwrite")
    assert path.read_text() == '{"version": 1, "items": []}'


def test_stats_in_a_missing_folder_is_refused_at_start(tmp_path: Path) -> None:
    path = tmp_path / "p.json"
    path.write_text('{"version": 1, "items": []}')
    result = run_lfd("kiosk", str(path), "--stats", str(tmp_path / "no" / "stats.json"))
    assert_one_line_error(result, "--stats", "does not exist")


def test_install_service_writes_the_unit_and_says_how_to_start_it(tmp_path: Path) -> None:
    playlist = tmp_path / "show"
    playlist.mkdir()
    env = {**os.environ, "XDG_CONFIG_HOME": str(tmp_path / "config"), "DISPLAY": ":7"}
    result = run_lfd(
        "kiosk",
        str(playlist),
        "--profile",
        "lkg-go",
        "--stats",
        "s.json",
        "--install-service",
        env=env,
    )
    assert result.returncode == 0, result.stderr
    unit = tmp_path / "config" / "systemd" / "user" / "lfd-kiosk.service"
    assert f"wrote {unit}" in result.stdout
    assert "systemctl --user enable --now lfd-kiosk.service" in result.stdout
    text = unit.read_text()
    for line in ("Type=notify", "WatchdogSec=30", "Restart=on-failure", "Environment=DISPLAY=:7"):
        assert line in text.splitlines()
    exec_start = next(line for line in text.splitlines() if line.startswith("ExecStart="))
    command = shlex.split(exec_start[len("ExecStart=") :])
    assert command[:4] == [sys.executable, "-m", "lfd", "kiosk"]
    assert command[4:] == [
        str(playlist),
        "--profile",
        "lkg-go",
        "--stats",
        str(REPO_ROOT / "s.json"),
    ]
    assert not (REPO_ROOT / "s.json").exists()
    assert_one_line_error(
        run_lfd("kiosk", str(playlist), "--install-service", "--seconds", "5", env=env), "service"
    )


def test_gpu_goes_into_the_service_unit_and_cpu_with_gpu_is_refused(tmp_path: Path) -> None:
    playlist = tmp_path / "show"
    playlist.mkdir()
    env = {**os.environ, "XDG_CONFIG_HOME": str(tmp_path / "config"), "DISPLAY": ":7"}
    result = run_lfd("kiosk", str(playlist), "--gpu", "--install-service", env=env)
    assert result.returncode == 0, result.stderr
    unit = tmp_path / "config" / "systemd" / "user" / "lfd-kiosk.service"
    exec_start = next(line for line in unit.read_text().splitlines() if "ExecStart=" in line)
    assert shlex.split(exec_start[len("ExecStart=") :])[4:] == [str(playlist), "--gpu"]
    assert_one_line_error(
        run_lfd("kiosk", str(playlist), "--gpu", "--cpu", env=env), "either --cpu or --gpu"
    )


def test_a_folder_runs_through_the_cli_and_exits_0_after_seconds(
    server: XvfbServer, tmp_path: Path
) -> None:
    profile = small_profile(tmp_path)
    media = tmp_path / "show"
    media.mkdir()
    for index in range(2):
        noise_png(media / f"{index}.png", 160, 120, seed=index)
    stats = tmp_path / "stats.json"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "lfd",
            "kiosk",
            str(media),
            "--profile",
            str(profile),
            "--seconds",
            "4",
            "--time-scale",
            "20",
            "--stats",
            str(stats),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        env=server.env,
        cwd=REPO_ROOT,
    )
    assert result.returncode == 0, result.stderr
    events = [line for line in result.stderr.splitlines() if line.startswith("lfd kiosk: ")]
    assert events == result.stderr.strip().splitlines()  # nothing but event lines
    assert len(events) < 10  # state changes only, never one per frame or per item
    rows = json.loads(stats.read_text())["items"]
    assert [Path(row["source"]).name for row in rows] == ["0.png", "1.png"]
    # Each item lasts 0.5 s at this time scale, so 4 s would show each about 4 times on an idle
    # machine; a loaded one spends part of it starting up. Twice each is the behaviour: the
    # playlist went round and came back.
    assert all(row["times_shown"] >= 2 and row["error"] is None for row in rows), rows


def test_profile_from_the_store_by_the_serial_and_panel_unplugged_and_back(
    server: XvfbServer, tmp_path: Path
) -> None:
    profile = small_profile(tmp_path, serial="LKG-PTEST0042")
    stored = run_lfd("profiles", "import", str(profile))
    assert stored.returncode == 0, stored.stderr
    image = noise_png(tmp_path / "a.png", 160, 120, seed=9)
    playlist = tmp_path / "p.json"
    write_json_atomically(playlist, {"version": 1, "items": [{"source": "a.png", "duration": 5}]})
    panel = SerialPanel(tmp_path / "lkg-panel", profile)
    panel.plug()
    process = KioskProcess([str(playlist), "--port", panel.url, "--panel-check", "0.5"], server.env)
    try:
        process.wait_for(r"profile: LKG-PTEST0042 from the store")
        process.wait_for(r"showing on monitor 0 PANEL 160x120\+0\+0")
        deadline = time.monotonic() + 30
        while not np.array_equal(PANEL.crop(grab_root(server)), image):
            assert time.monotonic() < deadline
            time.sleep(0.05)
        panel.unplug()
        process.wait_for(r"panel LKG-PTEST0042 unplugged; playing on")
        panel.plug()
        process.wait_for(r"panel LKG-PTEST0042 plugged in")
        assert np.array_equal(PANEL.crop(grab_root(server)), image)  # it never stopped showing
        assert process.terminate() == 0
    finally:
        process.kill()
        panel.unplug()
    assert process.count("unplugged") == 1 and process.count("plugged in") == 1
