"""``--fast-decode`` and ``--open-timeout`` of ``lfd kiosk``: the playlist field, the CLI's
refusals and the systemd unit (what reaches the player on screen: test_open_worker.py)."""

from __future__ import annotations

import json
import os
import shlex
from pathlib import Path

import pytest

from lfd.errors import InputError
from lfd.kiosk.playlist import load_playlist
from tests.lfd.cli.test_kiosk_cli import run_lfd


def test_the_item_field_fast_decode_is_true_false_or_left_to_the_kiosk(tmp_path: Path) -> None:
    playlist = tmp_path / "playlist.json"
    items = [
        {"source": "a.mp4", "fast_decode": True},
        {"source": "b.mp4", "fast_decode": False},
        {"source": "c.mp4"},
    ]
    playlist.write_text(json.dumps({"version": 1, "items": items}))
    assert [item.fast_decode for item in load_playlist(playlist).items] == [True, False, None]
    playlist.write_text(
        json.dumps({"version": 1, "items": [{"source": "a.mp4", "fast_decode": 3}]})
    )
    with pytest.raises(InputError, match=r"field 'items\.0\.fast_decode'"):
        load_playlist(playlist)
    # Folders, .m3u and Bridge playlists have no per-item field: the kiosk's flag decides.
    m3u = tmp_path / "show.m3u"
    m3u.write_text("a.mp4\n")
    assert load_playlist(m3u).items[0].fast_decode is None


def unit_command(tmp_path: Path, *options: str) -> list[str]:
    playlist = tmp_path / "show"
    playlist.mkdir(exist_ok=True)
    env = {**os.environ, "XDG_CONFIG_HOME": str(tmp_path / "config"), "DISPLAY": ":7"}
    result = run_lfd("kiosk", str(playlist), *options, "--install-service", env=env)
    assert result.returncode == 0, result.stderr
    unit = tmp_path / "config" / "systemd" / "user" / "lfd-kiosk.service"
    exec_start = next(line for line in unit.read_text().splitlines() if "ExecStart=" in line)
    return shlex.split(exec_start[len("ExecStart=") :])[4:]


def test_fast_decode_and_open_timeout_go_into_the_service_unit(tmp_path: Path) -> None:
    playlist = str(tmp_path / "show")
    assert unit_command(tmp_path, "--fast-decode", "--open-timeout", "12.5", "--cpu") == [
        playlist,
        "--cpu",
        "--fast-decode",
        "--open-timeout",
        "12.5",
    ]
    assert unit_command(tmp_path) == [playlist]  # neither given: neither written


@pytest.mark.parametrize(
    ("value", "words"),
    [("nan", "not a finite number"), ("inf", "not a finite number"), ("0", "0.5<=x<=3600")],
)
def test_a_bad_open_timeout_is_refused_in_one_line(tmp_path: Path, value: str, words: str) -> None:
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    result = run_lfd(
        "kiosk", str(tmp_path), "--profile", "lkg-go", "--open-timeout", value, env=env
    )
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "--open-timeout" in lines[0] and words in lines[0], lines
    assert "Traceback" not in result.stderr
