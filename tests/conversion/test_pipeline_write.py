"""write_conversion writes a conversion's files all or none."""

from __future__ import annotations

import errno
from pathlib import Path

import numpy as np
import pytest

from conversion.pipeline import Conversion, convert, write_conversion
from lfd.errors import InputError


@pytest.fixture(scope="module")
def small_conversion() -> Conversion:
    rng = np.random.default_rng(3)
    picture = rng.integers(0, 256, (96, 72, 3), dtype=np.uint8)
    depth = np.ones((96, 72), np.float32)
    depth[30:70, 20:50] = 3.0
    return convert(picture, depth=depth, views=4, inpaint="none")


def listing(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}  # fmt: skip


def outputs(folder: Path) -> dict[str, Path]:
    return {"quilt_path": folder / "q.png", "views_dir": folder / "views",
            "preview_path": folder / "sweep.gif", "rgbd_path": folder / "rgbd.png"}  # fmt: skip


def test_all_outputs_appear_and_nothing_hidden_stays(
    tmp_path: Path, small_conversion: Conversion
) -> None:
    written = write_conversion(small_conversion, tmp_path / "panel.png", **outputs(tmp_path))
    assert set(written) == {"panel", "quilt", "views", "preview", "rgbd"}
    assert all(path.exists() for path in written.values())
    names = listing(tmp_path)
    assert not [name for name in names if "/." in f"/{name}"]  # no hidden leftovers
    assert len([n for n in names if n.startswith("views/view_")]) == 4


def test_a_last_write_that_fails_leaves_no_output(
    tmp_path: Path, small_conversion: Conversion
) -> None:
    (tmp_path / "blocker").write_text("a file where a folder is needed")
    with pytest.raises(InputError, match="cannot create the folder"):
        write_conversion(small_conversion, tmp_path / "panel.png", **{
            **outputs(tmp_path), "rgbd_path": tmp_path / "blocker" / "rgbd.png"})  # fmt: skip
    assert listing(tmp_path) == {"blocker": b"a file where a folder is needed"}


def test_a_failing_write_keeps_the_earlier_run(
    tmp_path: Path, small_conversion: Conversion, monkeypatch: pytest.MonkeyPatch
) -> None:
    write_conversion(small_conversion, tmp_path / "panel.png", **outputs(tmp_path))
    before = listing(tmp_path)
    other = convert(np.zeros((96, 72, 3), np.uint8), depth=np.ones((96, 72)), views=4)

    import conversion.quilt as quilt

    real = quilt.write_view_folder
    calls = []

    def disk_full_on_the_masks(folder, views, **options):  # type: ignore[no-untyped-def]
        calls.append(folder)
        if options.get("prefix") == "mask_":
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(folder, views, **options)

    monkeypatch.setattr(quilt, "write_view_folder", disk_full_on_the_masks)
    with pytest.raises(OSError, match="No space left"):
        write_conversion(other, tmp_path / "panel.png", **outputs(tmp_path))
    assert len(calls) == 2  # the views were written (hidden) before the masks failed
    # Every file of the earlier run is as it was; nothing of the failed one remains.
    assert listing(tmp_path) == before
