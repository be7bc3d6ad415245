"""file:// and volume://: reading calibration files and finding calibration drives on disk."""

from __future__ import annotations

from pathlib import Path

import pytest

from lfd.errors import DeviceNotFoundError, InvalidUrlError, TransportError
from lfd.transport import (
    CALIBRATION_RELATIVE_PATH,
    VolumeSource,
    VolumeUrl,
    calibration_file_path,
    find_calibration_volumes,
    read_calibration_file,
)

PORTRAIT_FILE = "verbatim/ShinghoiXu__Processing2Hologram__LKG_calibration__visual.json"


def make_volume(mount_point: Path, content: bytes = b'{"serial": "LKG-TEST"}') -> Path:
    calibration = mount_point / CALIBRATION_RELATIVE_PATH
    calibration.parent.mkdir(parents=True)
    calibration.write_bytes(content)
    return mount_point


@pytest.fixture
def portrait_visual_json(shared_data: Path) -> bytes:
    return (shared_data / "looking_glass_calibration" / PORTRAIT_FILE).read_bytes()


def test_volume_and_file_urls_read_the_same_real_portrait_file(
    tmp_path: Path, portrait_visual_json: bytes
) -> None:
    volume = make_volume(tmp_path / "LKG-P05935", portrait_visual_json)
    assert read_calibration_file(f"volume://{volume}") == portrait_visual_json
    file_url = f"file://{volume / CALIBRATION_RELATIVE_PATH}"
    assert read_calibration_file(file_url) == portrait_visual_json
    assert calibration_file_path(VolumeUrl(str(volume))) == volume / CALIBRATION_RELATIVE_PATH


def test_missing_and_unsuitable_files_raise_lfd_errors(tmp_path: Path) -> None:
    with pytest.raises(DeviceNotFoundError, match="no file") as caught:
        read_calibration_file(f"volume://{tmp_path}")
    assert caught.value.address == f"volume://{tmp_path}"
    with pytest.raises(TransportError, match="is a directory"):
        read_calibration_file(f"file://{tmp_path}")
    big = tmp_path / "disk.img"
    big.write_bytes(bytes(2048))
    with pytest.raises(TransportError, match="larger than 1024 bytes"):
        read_calibration_file(f"file://{big}", max_bytes=1024)
    assert len(read_calibration_file(f"file://{big}", max_bytes=2048)) == 2048
    with pytest.raises(InvalidUrlError, match="byte transport"):
        read_calibration_file("hid://04d8:ef7e")


def test_find_calibration_volumes_looks_two_levels_below_each_root(tmp_path: Path) -> None:
    media = tmp_path / "media"
    run_media = tmp_path / "run-media"
    portrait = make_volume(media / "alice" / "LKG-P00671")  # /media/<user>/<label>
    go = make_volume(media / "LKG-GO")  # /media/<label>
    make_volume(media / "alice" / "backup" / "old-drive")  # too deep, and not a mount point
    (media / "alice" / "USB-STICK").mkdir()  # a drive without calibration
    root_itself = make_volume(run_media)
    found = find_calibration_volumes(
        [media, run_media, tmp_path / "absent"], proc_mounts=Path("/nonexistent")
    )
    assert found == sorted([portrait, go, root_itself])


def test_deeper_mount_points_come_from_the_mount_table(tmp_path: Path) -> None:
    media = tmp_path / "media"
    deep = make_volume(media / "alice" / "disk one" / "partition 2")
    elsewhere = make_volume(tmp_path / "srv" / "LKG")
    mounts = tmp_path / "mounts"
    escaped = str(deep).replace(" ", "\\040")
    mounts.write_text(
        f"/dev/sdb2 {escaped} vfat rw 0 0\n"
        f"/dev/sdc1 {elsewhere} vfat rw 0 0\n"  # not under a root: ignored
        "garbage\n"
    )
    assert find_calibration_volumes([media], proc_mounts=mounts) == [deep]


def test_symlinked_volumes_are_looked_at_but_not_into(tmp_path: Path) -> None:
    volumes = tmp_path / "Volumes"
    volumes.mkdir()
    system = tmp_path / "system-disk"
    make_volume(system / "Users")  # one level into the symlink target: must not be found
    (volumes / "Macintosh HD").symlink_to(system)
    portrait = make_volume(volumes / "LKG-P1")
    assert find_calibration_volumes([volumes], proc_mounts=Path("/nonexistent")) == [portrait]


def test_volume_source_detect_reports_the_serial_from_visual_json(
    tmp_path: Path, portrait_visual_json: bytes
) -> None:
    make_volume(tmp_path / "LKG-P05935", portrait_visual_json)
    make_volume(tmp_path / "BROKEN", b"{not json")
    infos = VolumeSource.detect([tmp_path])
    assert [(Path(i.url.path).name, i.serial, i.transport) for i in infos] == [
        ("BROKEN", None, "volume"),
        ("LKG-P05935", "LKG-PORT-05935", "volume"),
    ]
    assert read_calibration_file(infos[1].url) == portrait_visual_json


def test_default_scan_returns_a_list_without_walking_disks() -> None:
    assert isinstance(find_calibration_volumes(), list)
