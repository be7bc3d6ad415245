"""The kiosk's pure parts: change times, the time scale, the next item."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from lfd.errors import InputError
from lfd.kiosk.playlist import Playlist, PlaylistItem
from lfd.kiosk.runner import (
    TIME_SCALE_ENV,
    _change_time,
    _next_index,
    _time_scale,
)


def test_change_time_is_the_changed_files_mtime_or_now_for_a_removal() -> None:
    before = (("p.json", 1, 10, 5_000_000_000), ("a.png", 2, 10, 1_000_000_000))
    edited = (("p.json", 3, 12, 9_000_000_000), ("a.png", 2, 10, 1_000_000_000))
    assert _change_time(before, edited) == 9.0
    removed = (("p.json", 1, 10, 5_000_000_000), ("a.png", -1, -1, -1))
    now = time.time()
    assert now - 1 <= _change_time(before, removed) <= time.time() + 1


def test_time_scale_from_option_or_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(TIME_SCALE_ENV, raising=False)
    assert _time_scale(1.0) == 1.0 and _time_scale(12.5) == 12.5
    monkeypatch.setenv(TIME_SCALE_ENV, "30")
    assert _time_scale(1.0) == 30.0
    assert _time_scale(4.0) == 4.0  # the option wins
    for bad in ("fast", "0", "-2", "inf", "1e9"):
        monkeypatch.setenv(TIME_SCALE_ENV, bad)
        with pytest.raises(InputError, match=r"time scale|LFD_KIOSK_TIME_SCALE"):
            _time_scale(1.0)


def test_after_a_reload_play_continues_after_the_item_that_played(tmp_path: Path) -> None:
    def item(name: str) -> PlaylistItem:
        return PlaylistItem(tmp_path / name, "still")

    new = Playlist((item("a.png"), item("n.png"), item("b.png")), True, tmp_path, "lfd", "p")
    assert _next_index(new, item("a.png")) == 1
    assert _next_index(new, item("b.png")) == 3  # past the end: the loop wraps
    assert _next_index(new, item("gone.png")) == 0


def test_profile_order_store_then_option_then_template_with_a_logged_warning(
    tmp_path: Path,
) -> None:
    from lfd.errors import DeviceNotFoundError
    from lfd.kiosk.runner import choose_profile
    from lfd.profiles.store import ProfileStore
    from tests.lfd.kiosk.harness import small_profile

    lines: list[str] = []
    profile, panel = choose_profile("LKG-P99999", log=lines.append)  # no unit stored
    assert panel is None and profile.identity.model == "lkg-portrait"
    assert any(line.startswith("warning: no stored profile for LKG-P99999") for line in lines)
    with pytest.raises(DeviceNotFoundError, match="no panel detected and no --profile"):
        choose_profile(None, log=lines.append)
    # An emulated unit whose serial is in the store: the stored profile wins over --profile.
    from lfd.profiles.io import load_profile_file

    stored = load_profile_file(small_profile(tmp_path, serial="LKG-PSTORE01"))
    ProfileStore().save(stored)
    lines.clear()
    spec = tmp_path / "unit.json"
    spec.write_text('{"protocol": "gen1", "profile": "lkg-portrait", "serial": "LKG-PSTORE01"}')
    profile, panel = choose_profile("lkg-go", emulate=(str(spec),), log=lines.append)
    assert panel is not None and profile.panel.width == 160
    assert lines == [f"profile: LKG-PSTORE01 from the store (detected panel {panel.url})"]
