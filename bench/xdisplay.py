"""An X display for benchmarks: ``$DISPLAY`` when set, else a private Xvfb (Mesa's llvmpipe).

Public API
----------
- :func:`x_display` ``(width=64, height=64) -> ContextManager[str]``
"""

from __future__ import annotations

import os
import select
import shutil
import subprocess
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["x_display"]

#: How long Xvfb may take to report its display number, seconds.
START_TIMEOUT_S = 20.0


@contextmanager
def x_display(width: int = 64, height: int = 64) -> Iterator[str]:
    """``$DISPLAY`` if set, else an Xvfb of ``width x height`` for the block.

    The private server gets ``LIBGL_ALWAYS_SOFTWARE=1`` and ``__GLX_VENDOR_LIBRARY_NAME=mesa``
    (as the tests do), so the renderer is llvmpipe whatever GPU the machine has; its screen
    is one monitor of that size. Xvfb picks a free display number itself (``-displayfd``).

    Raises
    ------
    SystemExit
        No ``$DISPLAY`` and no ``Xvfb`` (Debian package ``xvfb``), or it did not start.
    """
    if os.environ.get("DISPLAY"):
        yield os.environ["DISPLAY"]
        return
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        raise SystemExit("no $DISPLAY and no Xvfb (Debian package xvfb)")
    read_end, write_end = os.pipe()
    screen = f"{width}x{height}x24"
    process = subprocess.Popen(
        [
            xvfb,
            "-displayfd",
            str(write_end),
            "-screen",
            "0",
            screen,
            "-noreset",
            "-nolisten",
            "tcp",
        ],
        pass_fds=(write_end,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(write_end)
    try:
        ready, _, _ = select.select([read_end], [], [], START_TIMEOUT_S)
        number = os.read(read_end, 64).strip() if ready else b""
        if not number:
            raise SystemExit(f"Xvfb did not start within {START_TIMEOUT_S:g} s")
        os.environ.update(
            DISPLAY=f":{number.decode()}",
            LIBGL_ALWAYS_SOFTWARE="1",
            __GLX_VENDOR_LIBRARY_NAME="mesa",
        )
        os.environ.pop("WAYLAND_DISPLAY", None)
        yield os.environ["DISPLAY"]
    finally:
        os.close(read_end)
        process.terminate()
        process.wait(timeout=10)
