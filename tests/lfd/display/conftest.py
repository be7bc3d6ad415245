"""Fixtures for lfd.display: the real EDID sample set and a throwaway Xvfb server."""

from __future__ import annotations

import os
import select
import shutil
import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest


@pytest.fixture
def edid_blobs(shared_data: Path) -> Path:
    """The folder of real EDID blobs; skips where the shared data is absent."""
    return shared_data / "edid" / "edid-decode-data"


@pytest.fixture
def read_real_edid(edid_blobs: Path) -> Callable[[str], bytes]:
    """``read_real_edid("dell-p2415q-dp") -> bytes``."""

    def read(name: str) -> bytes:
        return (edid_blobs / name).read_bytes()

    return read


@pytest.fixture
def xvfb_display() -> Iterator[str]:
    """A fresh Xvfb server with a 1536x2048 screen; yields its display name (":N").

    Skips when Xvfb or xrandr is not installed (Debian: xvfb, x11-xserver-utils).
    """
    xvfb = shutil.which("Xvfb")
    if xvfb is None or shutil.which("xrandr") is None:
        pytest.skip("Xvfb or xrandr is not installed (Debian: xvfb, x11-xserver-utils)")
    read_end, write_end = os.pipe()
    # -displayfd: Xvfb picks a free display number itself and writes it once it accepts
    # clients, so parallel test runs cannot collide and no polling is needed.
    process = subprocess.Popen(
        [xvfb, "-displayfd", str(write_end), "-screen", "0", "1536x2048x24", "-nolisten", "tcp"],
        pass_fds=(write_end,),
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(write_end)
    try:
        number = b""
        deadline = time.monotonic() + 20.0
        while not number.endswith(b"\n"):
            ready, _, _ = select.select([read_end], [], [], max(0.0, deadline - time.monotonic()))
            chunk = os.read(read_end, 16) if ready else b""
            if not chunk:
                pytest.skip("Xvfb did not start within 20 s")
            number += chunk
        yield f":{int(number)}"
    finally:
        os.close(read_end)
        process.terminate()
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=10)
