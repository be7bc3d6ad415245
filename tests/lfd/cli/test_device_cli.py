"""`lfd detect`, `lfd info`, `lfd emulate serial`, `lfd udev-rules` as real subprocesses."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

GEN3 = "looking_glass_calibration/verbatim/mistergiantmedia__QuiltConverter__visual.json"


def run_lfd(*args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "DISPLAY": ""}  # no X: monitor matching must still work (DRM only)
    return subprocess.run(
        [sys.executable, "-m", "lfd", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
    )


@pytest.fixture
def serial_emulator() -> Iterator[str]:
    """`lfd emulate serial` in its own process: a real pty that pyserial opens."""
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "lfd",
            "emulate",
            "serial",
            "--profile",
            "lkg-go",
            "--seconds",
            "60",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert process.stdout is not None
        url = process.stdout.readline().strip()
        assert url.startswith("serial:///dev/"), process.stderr.read() if process.stderr else ""
        yield url
    finally:
        process.terminate()
        process.wait(timeout=10)


def test_detect_reports_an_emulated_gen1_and_a_serial_panel(
    shared_data: Path, serial_emulator: str
) -> None:
    result = run_lfd(
        "detect", "--json", "--emulate", f"gen1={shared_data / GEN3}", "--port", serial_emulator
    )
    assert result.returncode == 0, result.stderr
    panels = {row["url"]: row for row in map(json.loads, result.stdout.splitlines())}
    gen1, lsp = panels["virtual://emulated-1"], panels[serial_emulator]
    assert gen1["protocol"] == "looking-glass-gen1-hid" and gen1["serial"] == "LKG-J00133"
    assert gen1["profile"]["lens"]["pitch"] == 44.74761962890625
    assert gen1["profile"]["lens"]["inv_view"] is False
    assert gen1["profile"]["panel"]["cell_pattern_mode"] == 2
    assert (
        lsp["protocol"] == "lsp-v1" and lsp["serial"] == "LKG-EEMU0001" and lsp["model"] == "lkg-go"
    )
    assert lsp["profile"]["lens"]["pitch"] == 80.7
    assert gen1["error"] is None and lsp["error"] is None


def test_detect_human_output_and_save(isolated_profile_store: Path) -> None:
    result = run_lfd("detect", "--emulate", "gen1=lkg-portrait", "--save")
    assert result.returncode == 0, result.stderr
    assert (
        "LKG-PEMU0001" in result.stdout
        and "pitch 52.0" in result.stdout
        and "monitor" in result.stdout
    )
    assert (isolated_profile_store / "LKG-PEMU0001.json").is_file()


def test_a_failed_read_is_an_error_and_nothing_is_stored(
    tmp_path: Path, isolated_profile_store: Path
) -> None:
    spec = tmp_path / "broken.json"
    spec.write_text(
        json.dumps(
            {
                "spec": "1.0",
                "protocol": "gen1",
                "profile": "lkg-portrait",
                "faults": {
                    "spec": "1.0",
                    "seed": 1,
                    "faults": [{"kind": "drop_reply", "count": None}],
                },
            }
        )
    )
    result = run_lfd(
        "detect", "--save", "--timeout", "0.05", "--emulate", str(spec), "--emulate", "lsp=lkg-go"
    )
    assert result.returncode == 2
    assert "virtual://emulated-1" in result.stderr and "did not answer" in result.stderr
    assert "Traceback" not in result.stderr and result.stderr.count("\n") == 1
    stored = sorted(p.name for p in isolated_profile_store.glob("*.json"))
    assert stored == ["LKG-EEMU0002.json"]  # the good panel only


def test_nothing_attached_exits_1() -> None:
    result = run_lfd("detect", "--no-monitors")
    assert result.returncode == 1
    assert "no lenticular panel found" in result.stderr


def test_info_prints_the_profile_in_looking_glass_form(
    shared_data: Path, serial_emulator: str
) -> None:
    result = run_lfd(
        "info",
        "--emulate",
        f"gen1={shared_data / GEN3}",
        "virtual://emulated-1",
        "--json",
        "--format",
        "looking-glass",
    )
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout) == json.loads((shared_data / GEN3).read_text())
    result = run_lfd("info", serial_emulator)
    assert result.returncode == 0 and "LKG-EEMU0001" in result.stdout and "lsp-v1" in result.stdout


@pytest.mark.parametrize(
    ("url", "needle"),
    [
        ("nonsense://x", "unknown scheme"),
        ("hid://zzzz:1", "invalid device URL"),
        ("serial:///dev/lfd-no-such-port", "could not open port"),
        ("hid://04d8:ef7e", "no HID device"),
        ("volume:///nonexistent-volume", "nonexistent-volume"),
    ],
)
def test_info_errors_are_one_line(url: str, needle: str) -> None:
    result = run_lfd("info", url)
    assert result.returncode == 2
    assert needle in result.stderr, result.stderr
    assert "Traceback" not in result.stderr and result.stderr.count("\n") == 1


def test_emulate_spec_errors_are_one_line(tmp_path: Path) -> None:
    spec = tmp_path / "spec.json"
    spec.write_text('{"spec": "9.0", "protocol": "gen1", "profile": "lkg-go"}')
    result = run_lfd("detect", "--emulate", str(spec))
    assert result.returncode == 2 and "newer" in result.stderr and "Traceback" not in result.stderr
    result = run_lfd("detect", "--emulate", "bluetooth=lkg-go")
    assert result.returncode == 2 and "gen1 or lsp" in result.stderr


def test_udev_rules_cover_hidraw_and_usb() -> None:
    result = run_lfd("udev-rules")
    assert result.returncode == 0
    rules = [line for line in result.stdout.splitlines() if line and not line.startswith("#")]
    assert any('SUBSYSTEM=="hidraw"' in r and "04d8" in r and "ef7e" in r for r in rules)
    assert any('SUBSYSTEM=="usb"' in r and "04d8" in r and "ef7e" in r for r in rules)
    assert "udevadm" in result.stderr
