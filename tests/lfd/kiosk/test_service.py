"""The systemd user unit: its content, where it goes, written atomically."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

import pytest

from lfd.kiosk.service import UNIT_NAME, install_user_unit, unit_text, user_unit_dir


def parse_unit(text: str) -> dict[str, dict[str, str]]:
    sections: dict[str, dict[str, str]] = {}
    current = ""
    for line in text.splitlines():
        if not line or line.startswith("#"):
            continue
        if line.startswith("["):
            current = line.strip("[]")
            sections[current] = {}
            continue
        key, _, value = line.partition("=")
        sections[current][key] = value
    return sections


def test_unit_is_a_notify_service_with_watchdog_and_restart() -> None:
    text = unit_text(["/srv/show dir/playlist.json", "--stats", "/tmp/s.json"], display=":0")
    unit = parse_unit(text)
    service = unit["Service"]
    assert service["Type"] == "notify"
    assert service["WatchdogSec"] == "30"
    assert service["Restart"] == "on-failure"
    assert unit["Unit"]["StartLimitIntervalSec"] == "0"  # never gives up restarting
    assert service["Environment"] == "DISPLAY=:0"
    assert shlex.split(service["ExecStart"]) == [
        sys.executable,
        "-m",
        "lfd",
        "kiosk",
        "/srv/show dir/playlist.json",
        "--stats",
        "/tmp/s.json",
    ]
    assert "graphical-session.target" in unit["Install"]["WantedBy"]


def test_installed_under_xdg_config_home_atomically(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    assert user_unit_dir() == tmp_path / "config" / "systemd" / "user"
    first = install_user_unit(unit_text(["a.json"]))
    assert first == tmp_path / "config" / "systemd" / "user" / UNIT_NAME
    install_user_unit(unit_text(["b.json"]))
    assert "b.json" in first.read_text() and "a.json" not in first.read_text()
    assert sorted(p.name for p in first.parent.iterdir()) == [UNIT_NAME]  # no temporary left
