"""The screenshot oracle itself: ``parse_xwd`` on hand-built XWD files and on a real dump."""

from __future__ import annotations

import struct
import subprocess

import numpy as np
import pytest

from tests.xvfb import VirtualMonitor, parse_xwd, start_xvfb


def build_xwd(
    pixels: list[list[int]], *, msb_first: bool, bits_per_pixel: int = 32, pad_to: int = 4
) -> bytes:
    """An XWD v7 TrueColor ZPixmap with red 0xff0000, green 0xff00, blue 0xff masks."""
    height, width = len(pixels), len(pixels[0])
    bytes_per_pixel = bits_per_pixel // 8
    stride = -(-width * bytes_per_pixel // pad_to) * pad_to
    name = b"root\x00"
    ncolors = 2
    header_size = 100 + len(name)
    fields = [
        header_size, 7, 2, 24, width, height, 0, int(msb_first), 32, int(msb_first), 32,
        bits_per_pixel, stride, 4, 0xFF0000, 0xFF00, 0xFF, 8, 256, ncolors,
        width, height, 0, 0, 0,
    ]  # fmt: skip
    header = struct.pack(">25I", *fields) + name
    colours = b"\xab" * 12 * ncolors  # must be skipped, whatever it holds
    order = "big" if msb_first else "little"
    rows = b""
    for row in pixels:
        data = b"".join(value.to_bytes(bytes_per_pixel, order) for value in row)
        rows += data + b"\xee" * (stride - len(data))  # padding must be ignored
    return header + colours + rows


@pytest.mark.parametrize("msb_first", [False, True], ids=["LSBFirst", "MSBFirst"])
@pytest.mark.parametrize("bits_per_pixel", [32, 24])
def test_parse_xwd_decodes_masks_byte_order_and_padding(
    msb_first: bool, bits_per_pixel: int
) -> None:
    pixels = [[0x102030, 0xFF0001, 0x00FF00], [0x0000FF, 0xABCDEF, 0x000000]]
    image = parse_xwd(build_xwd(pixels, msb_first=msb_first, bits_per_pixel=bits_per_pixel))
    expected = np.array(
        [
            [[0x10, 0x20, 0x30], [0xFF, 0, 1], [0, 0xFF, 0]],
            [[0, 0, 0xFF], [0xAB, 0xCD, 0xEF], [0, 0, 0]],
        ],
        dtype=np.uint8,
    )
    assert image.dtype == np.uint8
    assert np.array_equal(image, expected)


def test_parse_xwd_rejects_what_it_cannot_read() -> None:
    data = build_xwd([[1, 2]], msb_first=False)
    with pytest.raises(ValueError, match="truncated"):
        parse_xwd(data[:-1])
    bad_version = struct.pack(">I", 6)
    with pytest.raises(ValueError, match="version 6"):
        parse_xwd(data[:4] + bad_version + data[8:])


@pytest.mark.slow
def test_xvfb_monitors_and_a_real_dump() -> None:
    monitors = (VirtualMonitor("A", 0, 0, 64, 48), VirtualMonitor("B", 64, 0, 32, 48))
    with start_xvfb(96, 48, monitors=monitors) as server:
        listing = subprocess.run(
            ["xrandr", "--listmonitors"], env=server.env, capture_output=True, text=True, check=True
        ).stdout
        dump = subprocess.run(
            ["xwd", "-root", "-silent"], env=server.env, capture_output=True, check=True
        ).stdout
        process = server.process
    assert listing.splitlines()[0] == "Monitors: 2"
    assert " A 64/16x48/12+0+0" in listing and " B 32/8x48/12+64+0" in listing
    assert parse_xwd(dump).shape == (48, 96, 3)
    assert process is not None and process.poll() is not None  # stopped on exit
