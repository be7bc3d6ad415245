"""Playlists in all four forms: parsed, validated with the field named, capped, hot-reload fingerprints."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from lfd.errors import InputError
from lfd.kiosk.playlist import (
    DEFAULT_STILL_SECONDS,
    Transition,
    load_playlist,
    playlist_signature,
)


def touch(folder: Path, *names: str) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for name in names:
        (folder / name).write_bytes(b"x")


def write_json(path: Path, data: object) -> Path:
    path.write_text(json.dumps(data), encoding="utf-8")
    return path


def test_folder_lists_playable_files_in_name_order(tmp_path: Path) -> None:
    touch(tmp_path / "show", "b.mp4", "a_qs8x6a0.75.png", "notes.txt", ".hidden.png", "C.JPG")
    playlist = load_playlist(tmp_path / "show")
    assert playlist.form == "folder" and playlist.loop
    assert [item.source.name for item in playlist.items] == ["C.JPG", "a_qs8x6a0.75.png", "b.mp4"]
    assert [item.kind for item in playlist.items] == ["still", "still", "video"]
    assert playlist.items[0].seconds == DEFAULT_STILL_SECONDS
    assert playlist.items[2].seconds is None  # a video plays through


def test_our_json_with_relative_sources_defaults_and_transitions(tmp_path: Path) -> None:
    touch(tmp_path / "media", "a.png", "clip.mkv")
    path = write_json(
        tmp_path / "playlist.json",
        {
            "version": 1,
            "loop": False,
            "transition": {"kind": "crossfade", "seconds": 1.5},
            "items": [
                {"source": "media/a.png", "duration": 3.5, "quilt": "8x6", "aspect": 0.75},
                {"source": "media/clip.mkv", "plays": 3, "transition": {"kind": "cut"}},
                {"source": "media/a.png", "rgbd": True},
                {"source": str(tmp_path / "media" / "a.png")},
            ],
        },
    )
    playlist = load_playlist(path)
    first, video, rgbd, absolute = playlist.items
    assert playlist.form == "lfd" and not playlist.loop
    assert first.source == tmp_path / "media" / "a.png"
    assert (first.seconds, first.quilt, first.aspect) == (3.5, (8, 6), 0.75)
    assert first.transition == Transition("crossfade", 1.5)
    assert (video.kind, video.plays, video.seconds) == ("video", 3, None)
    assert video.transition == Transition("cut", 0.0)
    assert rgbd.rgbd and rgbd.seconds == DEFAULT_STILL_SECONDS
    assert absolute.source == first.source


def test_relative_sources_follow_the_playlist_not_the_working_directory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    touch(tmp_path / "deep" / "media", "a.png")
    path = write_json(
        tmp_path / "deep" / "p.json", {"version": 1, "items": [{"source": "media/a.png"}]}
    )
    monkeypatch.chdir(tmp_path)
    assert load_playlist(path).items[0].source == tmp_path / "deep" / "media" / "a.png"


@pytest.mark.parametrize(
    ("item", "field", "words"),
    [
        ({"source": "a.png", "duration": 1e308}, "items.0.duration", "24 h"),
        ({"source": "a.png", "duration": "forever"}, "items.0.duration", "valid number"),
        ({"source": "a.png", "duration": 0}, "items.0.duration", "greater than 0"),
        ({"source": "a.png", "duration": -5}, "items.0.duration", "greater than 0"),
        ({"source": "a.mp4", "plays": 10**9}, "items.0.plays", "less than or equal"),
        ({"source": "a.png", "transition": {"kind": "wipe"}}, "items.0.transition.kind", "cut"),
        (
            {"source": "a.png", "transition": {"kind": "crossfade", "seconds": 1e9}},
            "items.0.transition.seconds",
            "less than or equal",
        ),
        ({"source": "a.png", "durtion": 5}, "items.0.durtion", "unknown field"),
        ({"source": "a.png", "quilt": "8by6"}, "items.0.quilt", "pattern"),
        ({"source": ""}, "items.0.source", "at least 1"),
        ({"source": "https://example.com/a.png"}, "items.0.source", "only local files"),
    ],
)
def test_bad_items_are_refused_with_the_field_named(
    tmp_path: Path, item: dict[str, object], field: str, words: str
) -> None:
    path = write_json(tmp_path / "p.json", {"version": 1, "items": [item]})
    with pytest.raises(InputError, match=f"field '{field}'") as caught:
        load_playlist(path)
    assert words in str(caught.value)
    assert "\n" not in str(caught.value)


def test_json_nan_and_infinity_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "p.json"
    path.write_text('{"version": 1, "items": [{"source": "a.png", "duration": Infinity}]}')
    with pytest.raises(InputError, match=r"items\.0\.duration"):
        load_playlist(path)


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ('{"version": 1, "items": [', "malformed JSON at line 1"),
        ("[1, 2]", "a playlist is a JSON object"),
        ('{"items": [{"source": "a.png"}]}', "not a playlist"),
        ('{"version": 2, "items": []}', "version 2 is newer"),
        ('{"version": 1, "items": [], "shuffle": true}', "field 'shuffle': unknown field"),
        ("\udcff", "not UTF-8"),
        ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
    ],
)
def test_bad_files_are_one_line_errors(tmp_path: Path, text: str, words: str) -> None:
    path = tmp_path / "p.json"
    path.write_bytes(text.encode("utf-8", errors="surrogateescape"))
    with pytest.raises(InputError) as caught:
        load_playlist(path)
    assert words in str(caught.value) and str(path) in str(caught.value)


def test_a_fifo_or_device_playlist_is_refused_without_blocking(tmp_path: Path) -> None:
    fifo = tmp_path / "playlist.json"
    os.mkfifo(fifo)  # nobody writes to it: reading would wait forever
    with pytest.raises(InputError, match="not a regular file"):
        load_playlist(fifo)
    with pytest.raises(InputError, match="not a regular file"):
        load_playlist(_link_to_dev_zero(tmp_path / "zero.m3u"))


def _link_to_dev_zero(link: Path) -> Path:
    link.symlink_to("/dev/zero")  # endless bytes: a naive read never returns
    return link


def test_missing_and_unknown_paths(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such playlist"):
        load_playlist(tmp_path / "nope.json")
    (tmp_path / "list.txt").write_text("a.png\n")
    with pytest.raises(InputError, match="not a playlist"):
        load_playlist(tmp_path / "list.txt")


def test_m3u_with_extinf_durations_comments_and_unknown_lengths(tmp_path: Path) -> None:
    path = tmp_path / "show.m3u8"
    path.write_text(
        "#EXTM3U\n"
        "#EXTINF:7.5,First still\n"
        "a.png\n"
        "# a comment\n"
        "#EXTINF:-1,Video of unknown length\n"
        "clip.mp4\n"
        "\n"
        "b.jpg\n"
        f"file://{tmp_path}/c%20d.png\n",
        encoding="utf-8",
    )
    items = load_playlist(path).items
    assert [item.source.name for item in items] == ["a.png", "clip.mp4", "b.jpg", "c d.png"]
    assert [item.seconds for item in items] == [
        7.5,
        None,
        DEFAULT_STILL_SECONDS,
        DEFAULT_STILL_SECONDS,
    ]
    assert items[0].source == tmp_path / "a.png"


@pytest.mark.parametrize(
    ("line", "words"),
    [("#EXTINF:1e308,x", "24 h"), ("#EXTINF:soon,x", "not a number"), ("#EXTINF:nan,x", "cap")],
)
def test_m3u_bad_durations_name_the_line(tmp_path: Path, line: str, words: str) -> None:
    path = tmp_path / "show.m3u"
    path.write_text(f"#EXTM3U\n{line}\na.png\n")
    with pytest.raises(InputError, match="line 2") as caught:
        load_playlist(path)
    assert words in str(caught.value)


def test_bridge_playlist_is_imported_as_is(tmp_path: Path) -> None:
    path = write_json(
        tmp_path / "bridge.json",
        {
            "name": "Lobby",
            "loop": False,
            "items": [
                {
                    "uri": str(tmp_path / "hologram_qs8x6a0.75.png"),
                    "rows": 6,
                    "cols": 8,
                    "aspect": 0.75,
                    "view_count": 48,
                    "durationMS": 4000,
                    "isRGBD": 0,
                    "focus": 0.0,
                    "tag": "",
                },
                {"uri": "rgbd.png", "isRGBD": 1, "depthiness": 1.2, "depth_loc": 2},
                {"uri": "movie.mp4", "rows": 1, "cols": 1, "durationMS": 20000},
            ],
        },
    )
    playlist = load_playlist(path)
    quilt, rgbd, movie = playlist.items
    assert (playlist.form, playlist.name, playlist.loop) == ("bridge", "Lobby", False)
    assert (quilt.quilt, quilt.aspect, quilt.seconds, quilt.rgbd) == ((8, 6), 0.75, 4.0, False)
    assert rgbd.rgbd and rgbd.seconds == 20.0  # Bridge's default durationMS
    assert rgbd.source == tmp_path / "rgbd.png"
    assert movie.quilt is None and movie.seconds is None  # 1x1 is no quilt; videos play through


@pytest.mark.parametrize(
    ("item", "field"),
    [
        ({"uri": "a.png", "durationMS": 1e12}, "items.0.durationMS"),
        ({"uri": "a.png", "colour": "red"}, "items.0.colour"),
        ({"uri": "a.png", "rows": 0, "cols": 8}, "items.0.rows"),
    ],
)
def test_bridge_items_are_validated(tmp_path: Path, item: dict[str, object], field: str) -> None:
    path = write_json(tmp_path / "b.json", {"name": "x", "items": [item]})
    with pytest.raises(InputError, match=f"field '{field}'"):
        load_playlist(path)


def test_signature_changes_with_edits_additions_and_removals(tmp_path: Path) -> None:
    touch(tmp_path / "media", "a.png", "b.png")
    path = write_json(tmp_path / "p.json", {"version": 1, "items": [{"source": "media/a.png"}]})
    playlist = load_playlist(path)
    before = playlist_signature(path, playlist)
    assert playlist_signature(path, playlist) == before
    (tmp_path / "media" / "b.png").write_bytes(b"not in the playlist")
    assert playlist_signature(path, playlist) == before
    (tmp_path / "media" / "a.png").write_bytes(b"new content, new size")
    changed = playlist_signature(path, playlist)
    assert changed != before
    os.unlink(tmp_path / "media" / "a.png")
    assert playlist_signature(path, playlist) not in (before, changed)
    folder = tmp_path / "media"
    listing = playlist_signature(folder, None)
    touch(folder, "c.png")
    assert playlist_signature(folder, None) != listing
