"""lfd.files: bounded reads, the same-file check, atomic outputs."""

from __future__ import annotations

import os
import threading
from pathlib import Path

import pytest

from lfd.errors import InputError
from lfd.files import (
    atomic_output,
    atomic_write_bytes,
    check_not_input,
    make_folder,
    read_regular_file,
)


def _finishes(function, seconds: float = 5.0):  # type: ignore[no-untyped-def]
    """Run ``function`` in a thread; return what it raised (it must end within ``seconds``)."""
    outcome: list[BaseException | None] = []

    def run() -> None:
        try:
            function()
            outcome.append(None)
        except BaseException as error:
            outcome.append(error)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(seconds)
    assert not thread.is_alive(), "blocked"
    return outcome[0]


def test_reads_a_regular_file_and_refuses_one_over_the_cap(tmp_path: Path) -> None:
    path = tmp_path / "f.bin"
    path.write_bytes(b"x" * 100)
    assert read_regular_file(path, max_bytes=100) == b"x" * 100
    with pytest.raises(InputError, match="over the 99-byte limit"):
        read_regular_file(path, max_bytes=99)


@pytest.mark.parametrize("kind", ["device", "fifo", "folder", "missing"])
def test_non_regular_files_are_refused_at_once(tmp_path: Path, kind: str) -> None:
    if kind == "device":
        path = Path("/dev/zero")
    elif kind == "fifo":
        path = tmp_path / "pipe"
        os.mkfifo(path)
    elif kind == "folder":
        path = tmp_path
    else:
        path = tmp_path / "absent"
    error = _finishes(lambda: read_regular_file(path, max_bytes=1 << 20))
    assert isinstance(error, InputError)
    expected = {"device": "not a regular file", "fifo": "not a regular file",
                "folder": "is a folder", "missing": "no such file"}[kind]  # fmt: skip
    assert expected in str(error) and str(path) in str(error)


def test_an_output_that_is_an_input_is_refused_by_path_symlink_and_hard_link(
    tmp_path: Path,
) -> None:
    source = tmp_path / "in.png"
    source.write_bytes(b"input")
    (tmp_path / "hard.png").hardlink_to(source)
    (tmp_path / "soft.png").symlink_to(source)
    for name in ("in.png", "hard.png", "soft.png", "./in.png"):
        with pytest.raises(InputError, match="same file as the input"):
            check_not_input([tmp_path / name], [source])
    # Another file, a file yet to be written, and no outputs at all are fine.
    (tmp_path / "other.png").write_bytes(b"input")
    check_not_input([tmp_path / "other.png", tmp_path / "new.png", None], [source, None])
    check_not_input([], [source])


def test_inputs_in_folders_and_outputs_named_twice(tmp_path: Path) -> None:
    views = tmp_path / "views"
    (views / "sub").mkdir(parents=True)
    (views / "sub" / "view_00.png").write_bytes(b"v")
    with pytest.raises(InputError, match="same file as the input"):
        check_not_input([views / "sub" / "view_00.png"], [views])
    with pytest.raises(InputError, match="named twice"):
        check_not_input([tmp_path / "a.png", tmp_path / "x" / ".." / "a.png"], [])
    (tmp_path / "b.png").write_bytes(b"b")
    (tmp_path / "c.png").symlink_to(tmp_path / "b.png")
    with pytest.raises(InputError, match="named twice"):
        check_not_input([tmp_path / "b.png", tmp_path / "c.png"], [])


def test_an_output_folder_refuses_inputs_named_like_its_outputs(tmp_path: Path) -> None:
    picture = tmp_path / "view_03.png"
    picture.write_bytes(b"p")
    pattern = r"(view|mask)_\d+\.png"
    with pytest.raises(InputError, match="where outputs of that name are written"):
        check_not_input([], [picture], output_folders=[(tmp_path, pattern)])
    check_not_input([], [picture], output_folders=[(tmp_path / "elsewhere", pattern)])
    check_not_input([], [picture], output_folders=[(tmp_path, r"mask_\d+\.png"), (None, "x")])


def test_atomic_output_renames_only_a_complete_file(tmp_path: Path) -> None:
    final = tmp_path / "movie.mp4"
    final.write_bytes(b"old")
    with pytest.raises(RuntimeError), atomic_output(final) as temporary:
        assert temporary.parent == tmp_path and temporary.suffix == ".mp4"
        temporary.write_bytes(b"half")
        raise RuntimeError("interrupted")
    assert final.read_bytes() == b"old" and sorted(tmp_path.iterdir()) == [final]
    with atomic_output(final) as temporary:
        temporary.write_bytes(b"new")
    assert final.read_bytes() == b"new" and sorted(tmp_path.iterdir()) == [final]
    with pytest.raises(InputError, match="produced no file"), atomic_output(final):
        pass
    assert final.read_bytes() == b"new"
    with (
        pytest.raises(InputError, match="does not exist"),
        atomic_output(tmp_path / "no" / "x.gif"),
    ):
        pass


def test_atomic_write_bytes_and_make_folder(tmp_path: Path) -> None:
    target = tmp_path / "out.bin"
    assert atomic_write_bytes(target, b"1") == target and target.read_bytes() == b"1"
    atomic_write_bytes(target, b"22")
    assert target.read_bytes() == b"22" and sorted(tmp_path.iterdir()) == [target]
    with pytest.raises(InputError, match="cannot write"):
        atomic_write_bytes(tmp_path / "missing" / "x.bin", b"")
    (tmp_path / "afile").write_text("x")
    with pytest.raises(InputError, match=r"a part of the path is a file, not a folder \(.*afile\)"):
        make_folder(tmp_path / "afile" / "sub" / "deeper")
    assert make_folder(tmp_path / "a" / "b").is_dir()


def test_an_output_path_through_a_file_is_refused_before_any_work(tmp_path: Path) -> None:
    (tmp_path / "afile").write_text("x")
    for output in (tmp_path / "afile" / "p.png", tmp_path / "afile" / "deep" / "p.png"):
        with pytest.raises(InputError, match=r"a part of the path is a file, not a folder"):
            check_not_input([output], [])
    with pytest.raises(InputError, match="a part of the path is a file"):
        check_not_input([], [], output_folders=[(tmp_path / "afile" / "views", "x")])
    check_not_input([tmp_path / "new" / "deep" / "p.png", tmp_path / ("y" * 300)], [])
