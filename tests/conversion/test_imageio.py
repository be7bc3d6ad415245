"""Image I/O: RGB order, bit depth, grey/alpha handling, errors, atomic writes."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from conversion.imageio import declared_image_size, read_image, write_image
from lfd.errors import InputError


def _gradient(dtype: type[np.generic], height: int = 5, width: int = 7) -> np.ndarray:
    top = np.iinfo(dtype).max
    values = np.linspace(0, top, height * width * 3).astype(dtype)
    return values.reshape(height, width, 3)


@pytest.mark.parametrize("extension", [".png", ".tif", ".tiff"])
@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
def test_lossless_round_trip_keeps_values_and_depth(tmp_path: Path, extension: str, dtype) -> None:
    image = _gradient(dtype)
    path = write_image(tmp_path / f"picture{extension}", image)
    back = read_image(path)
    assert back.dtype == dtype
    np.testing.assert_array_equal(back, image)


@pytest.mark.parametrize("extension", [".jpg", ".webp"])
def test_lossy_round_trip_is_close(tmp_path: Path, extension: str) -> None:
    image = np.zeros((16, 16, 3), np.uint8)
    image[..., 0] = 200  # a flat colour survives lossy coding almost exactly
    image[..., 1] = 40
    back = read_image(write_image(tmp_path / f"flat{extension}", image, quality=95))
    assert back.shape == (16, 16, 3) and back.dtype == np.uint8
    assert np.abs(back.astype(int) - image).max() <= 4


def test_reads_rgb_not_bgr(tmp_path: Path) -> None:
    bgr_red = np.zeros((2, 3, 3), np.uint8)
    bgr_red[..., 2] = 255  # OpenCV's BGR red
    cv2.imwrite(str(tmp_path / "red.png"), bgr_red)
    image = read_image(tmp_path / "red.png")
    assert image[0, 0].tolist() == [255, 0, 0]


def test_writes_rgb_not_bgr(tmp_path: Path) -> None:
    image = np.zeros((2, 3, 3), np.uint8)
    image[..., 0] = 255  # RGB red
    write_image(tmp_path / "red.png", image)
    assert cv2.imread(str(tmp_path / "red.png"))[0, 0].tolist() == [0, 0, 255]


def test_grey_is_expanded_or_kept(tmp_path: Path) -> None:
    grey = np.arange(12, dtype=np.uint8).reshape(3, 4) * 20
    path = write_image(tmp_path / "grey.png", grey)
    expanded = read_image(path)
    assert expanded.shape == (3, 4, 3)
    for channel in range(3):
        np.testing.assert_array_equal(expanded[..., channel], grey)
    np.testing.assert_array_equal(read_image(path, grey="keep"), grey)


def test_alpha_is_dropped_or_kept(tmp_path: Path) -> None:
    rgba = np.zeros((3, 4, 4), np.uint8)
    rgba[..., 0], rgba[..., 1], rgba[..., 2], rgba[..., 3] = 10, 20, 30, 128
    path = write_image(tmp_path / "alpha.png", rgba)
    dropped = read_image(path)
    assert dropped.shape == (3, 4, 3)
    assert dropped[0, 0].tolist() == [10, 20, 30]  # colour not premultiplied
    np.testing.assert_array_equal(read_image(path, alpha="keep"), rgba)


@pytest.mark.parametrize("channels", [3, 4])
@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
def test_channel_swaps_equal_numpy_reversal_on_random_files(
    tmp_path: Path, channels: int, dtype: type[np.generic]
) -> None:
    # OpenCV's swaps (the fast path) against the plain numpy reversal, odd sizes included.
    rng = np.random.default_rng(channels * 100 + np.dtype(dtype).itemsize)
    for index in range(4):
        height, width = (int(side) for side in rng.integers(1, 97, size=2))
        stored = rng.integers(0, np.iinfo(dtype).max, (height, width, channels), dtype=dtype)
        path = tmp_path / f"random{index}.png"
        assert cv2.imwrite(str(path), stored)  # OpenCV stores BGR(A)
        np.testing.assert_array_equal(read_image(path), stored[:, :, 2::-1])
        if channels == 4:
            np.testing.assert_array_equal(
                read_image(path, alpha="keep"), stored[:, :, [2, 1, 0, 3]]
            )


def test_missing_file_names_the_path_in_one_line(tmp_path: Path) -> None:
    missing = tmp_path / "nope.png"
    with pytest.raises(InputError) as caught:
        read_image(missing)
    assert str(missing) in str(caught.value)
    assert "\n" not in str(caught.value)
    assert caught.value.path == str(missing)


def test_garbage_file_is_an_input_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"this is not a png")
    with pytest.raises(InputError, match="not a readable image"):
        read_image(bad)
    empty = tmp_path / "empty.png"
    empty.write_bytes(b"")
    with pytest.raises(InputError, match="not a readable image"):
        read_image(empty)


def test_folder_is_not_an_image(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="folder"):
        read_image(tmp_path)


def test_float_tiff_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "float.tif"
    cv2.imwrite(str(path), np.ones((2, 2, 3), np.float32))
    with pytest.raises(InputError, match="float32"):
        read_image(path)


def test_sixteen_bit_jpeg_and_unknown_format_are_refused(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="uint8"):
        write_image(tmp_path / "deep.jpg", np.zeros((2, 2, 3), np.uint16))
    with pytest.raises(InputError, match="cannot write"):
        write_image(tmp_path / "picture.xyz", np.zeros((2, 2, 3), np.uint8))
    with pytest.raises(InputError, match="shape"):
        write_image(tmp_path / "picture.png", np.zeros((2, 2, 5), np.uint8))


def test_write_leaves_no_temp_file_and_normal_permissions(tmp_path: Path) -> None:
    write_image(tmp_path / "out.png", _gradient(np.uint8))
    assert [p.name for p in tmp_path.iterdir()] == ["out.png"]
    umask = os.umask(0)
    os.umask(umask)
    assert (tmp_path / "out.png").stat().st_mode & 0o777 == 0o666 & ~umask


def test_failed_write_keeps_the_old_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    target = tmp_path / "out.png"
    old = _gradient(np.uint8)
    write_image(target, old)
    before = target.read_bytes()

    def crash(source: object, destination: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(InputError, match="No space left"):
        write_image(target, np.zeros((9, 9, 3), np.uint8))
    assert target.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["out.png"]  # temp file removed


@pytest.mark.parametrize("extension", [".png", ".jpg", ".webp", ".tif", ".bmp"])
def test_declared_size_equals_the_decoded_size_on_random_images(extension: str) -> None:
    # The header parser (no decoding) against the plain reference: decode and look.
    rng = np.random.default_rng(abs(hash(extension)) % 2**32)
    for _ in range(12):
        height, width = (int(v) for v in rng.integers(1, 300, 2))
        channels = int(rng.choice([1, 3, 4] if extension in (".png", ".tif", ".webp") else [1, 3]))
        image = rng.integers(0, 255, (height, width, channels), dtype=np.uint8)
        params = (
            [cv2.IMWRITE_WEBP_QUALITY, 101] if extension == ".webp" and rng.random() < 0.5 else []
        )
        ok, encoded = cv2.imencode(extension, image, params)
        assert ok
        data = encoded.tobytes()
        decoded = cv2.imdecode(encoded, cv2.IMREAD_UNCHANGED)
        assert declared_image_size(data) == (decoded.shape[1], decoded.shape[0]), (
            extension,
            width,
            height,
        )


def test_garbage_and_cut_headers_declare_nothing() -> None:
    rng = np.random.default_rng(7)
    for size in (0, 1, 7, 30, 200):
        assert declared_image_size(rng.bytes(size).replace(b"\x89P", b"..")) is None
    _, encoded = cv2.imencode(".jpg", np.zeros((4, 4, 3), np.uint8))
    assert declared_image_size(encoded.tobytes()[:40]) is None  # cut before the frame header
    assert declared_image_size(b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR\0\0") is None


def test_a_header_claiming_a_huge_image_is_refused_before_decoding(tmp_path: Path) -> None:
    import struct
    import time
    import zlib

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    header = struct.pack(">IIBBBBB", 100_000, 100_000, 8, 2, 0, 0, 0)
    bomb = tmp_path / "bomb.png"
    bomb.write_bytes(
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(b"\0" * 1_000_000, 9))
        + chunk(b"IEND", b"")
    )
    started = time.perf_counter()
    with pytest.raises(InputError, match=r"100000x100000 \(10000 MP\), over the 100 MP limit"):
        read_image(bomb)
    assert time.perf_counter() - started < 1.0
    # An ordinary file still decodes.
    _, encoded = cv2.imencode(".png", np.zeros((10, 10, 3), np.uint8))
    (tmp_path / "small.png").write_bytes(encoded.tobytes())
    assert read_image(tmp_path / "small.png").shape == (10, 10, 3)
