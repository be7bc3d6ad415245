"""The user profile store: sanitised keys, atomic writes, history, concurrent writers."""

from __future__ import annotations

import json
import multiprocessing
import os
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lfd.errors import ProfileError, ProfileNotFoundError
from lfd.profiles import ProfileStore, load_template, serial_to_key
from lfd.profiles.io import atomic_write_text


def _unit(serial: str, center: float = 0.5):
    template = load_template("lkg-portrait")
    return template.model_copy(
        update={
            "identity": template.identity.model_copy(update={"serial": serial}),
            "lens": template.lens.model_copy(update={"center": center}),
        }
    )


@pytest.mark.parametrize(
    "serial",
    [
        "../../x",
        "a/b",
        "..",
        ".",
        "x\x00y",
        "LKG-P\n",
        "C:\\x",
        "CON",
        "nul",
        "é",
        "A" * 10_000,
        " x ",
    ],
)
def test_hostile_serials_stay_inside_the_store(tmp_path: Path, serial: str) -> None:
    store = ProfileStore(tmp_path / "store")
    path = store.save(_unit(serial))
    assert path.parent == store.root
    assert path.resolve().parent == store.root.resolve()
    assert len(path.name) <= 120
    assert store.load(serial).identity.serial == serial
    assert serial in store.serials()


@settings(max_examples=500, deadline=None)
@given(
    st.text(min_size=1, max_size=300).filter(lambda s: s.strip()),
    st.text(min_size=1, max_size=300).filter(lambda s: s.strip()),
)
def test_keys_are_safe_and_injective(first: str, second: str) -> None:
    key = serial_to_key(first)
    assert key and "/" not in key and "\\" not in key and "\x00" not in key and "." not in key
    assert len(key) <= 96
    if first != second:
        assert serial_to_key(second) != key


def test_empty_serial_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ProfileError, match="serial"):
        ProfileStore(tmp_path).save(load_template("lkg-portrait"))


def test_save_keeps_previous_versions(tmp_path: Path) -> None:
    store = ProfileStore(tmp_path)
    store.save(_unit("LKG-P00655", 0.1))
    store.save(_unit("LKG-P00655", 0.2))
    store.save(_unit("LKG-P00655", 0.3))
    assert store.load("LKG-P00655").lens.center == 0.3
    history = store.history("LKG-P00655")
    assert [json.loads(p.read_text())["lens"]["center"] for p in history] == [0.1, 0.2]


def test_missing_serial_lists_what_exists(tmp_path: Path) -> None:
    store = ProfileStore(tmp_path)
    store.save(_unit("LKG-P00001"))
    with pytest.raises(ProfileNotFoundError, match="LKG-P00001"):
        store.load("LKG-P99999")


def test_hand_broken_file_is_reported_not_listed(tmp_path: Path) -> None:
    store = ProfileStore(tmp_path)
    store.save(_unit("LKG-P00001"))
    (tmp_path / "junk.json").write_text("{ not json")
    assert store.serials() == ["LKG-P00001"]
    assert [path.name for path, _ in store.check()] == ["junk.json"]


def test_crash_mid_write_leaves_the_old_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    store = ProfileStore(tmp_path)
    path = store.save(_unit("LKG-P00655", 0.1))

    def crash(*args, **kwargs):
        raise KeyboardInterrupt  # the process dies between writing the temp file and renaming

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(KeyboardInterrupt):
        atomic_write_text(path, _unit("LKG-P00655", 0.9).to_json())
    monkeypatch.undo()
    assert store.load("LKG-P00655").lens.center == 0.1
    assert not list(tmp_path.glob(".*.tmp"))  # no temp file left behind


def _writer(root: str, serial: str, worker: int, rounds: int) -> None:
    store = ProfileStore(root)
    for index in range(rounds):
        store.save(_unit(serial, center=worker + index / 1000))


def _reader(root: str, serial: str, rounds: int, failures) -> None:  # type: ignore[no-untyped-def]
    store = ProfileStore(root)
    for _ in range(rounds):
        try:
            if serial in store:
                store.load(serial)
        except Exception as error:  # any failure to read a complete profile is a bug
            failures.append(repr(error))


def test_concurrent_writers_and_readers(tmp_path: Path) -> None:
    root, serial, rounds = str(tmp_path), "LKG-P00655", 15
    context = multiprocessing.get_context("spawn")
    manager = context.Manager()
    failures = manager.list()
    writers = [context.Process(target=_writer, args=(root, serial, w, rounds)) for w in range(4)]
    readers = [
        context.Process(target=_reader, args=(root, serial, 200, failures)) for _ in range(2)
    ]
    for process in writers + readers:
        process.start()
    for process in writers + readers:
        process.join(timeout=120)
        assert process.exitcode == 0
    assert list(failures) == []
    store = ProfileStore(root)
    final = store.load(serial).lens.center
    # The last write of some writer wins, and every write is in the history or current.
    assert any(abs(final - (w + (rounds - 1) / 1000)) < 1e-12 for w in range(4))
    assert len(store.history(serial)) == min(4 * rounds - 1, 20)
    for path in store.history(serial):
        json.loads(path.read_text())  # every kept version is complete


def test_a_file_copied_under_another_serial_is_refused_and_not_listed(tmp_path: Path) -> None:
    store = ProfileStore(tmp_path)
    store.save(_unit("LKG-PAAAAA"))
    # A hand copy: B's file name, A's profile inside.
    (tmp_path / "LKG-PBBBBB.json").write_bytes((tmp_path / "LKG-PAAAAA.json").read_bytes())
    assert "LKG-PBBBBB" in store  # the file is there ...
    with pytest.raises(ProfileError, match="holds the profile of serial 'LKG-PAAAAA'"):
        store.load("LKG-PBBBBB")  # ... but it is not B's profile
    assert store.serials() == ["LKG-PAAAAA"]
    assert [path.name for path, _ in store.check()] == ["LKG-PBBBBB.json"]
    assert store.load("LKG-PAAAAA").identity.serial == "LKG-PAAAAA"


def test_a_10000_character_serial_is_stored_and_found_by_name(tmp_path: Path) -> None:
    from lfd.profiles import resolve_profile

    serial = "LKG-P" + "7" * 9_995
    store = ProfileStore(tmp_path)
    path = store.save(_unit(serial, center=0.25))
    assert len(path.name) < 255
    found = resolve_profile(serial, store=store)  # not a path: ENAMETOOLONG is not an error
    assert found.identity.serial == serial and found.lens.center == 0.25
    assert store.serials() == [serial]
