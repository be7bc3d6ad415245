"""A throwaway X server for tests: Xvfb with RandR monitors, and screenshots read with numpy.

``Xvfb`` has one RandR output (named ``screen``) the size of its screen. Several monitors
come from RandR 1.5 monitors (``xrandr --setmonitor``): the first takes the ``screen``
output (so the server's automatic whole-screen monitor goes away), the others take no
output. ``xrandr --listmonitors`` then lists exactly the monitors asked for. The server runs
with ``-noreset``, because Xvfb forgets its monitors when the last client disconnects
(``xrandr`` itself is a client, and exits).

Screenshots come from ``xwd -root`` (Debian ``x11-apps``), parsed here: an independent way
to read what is on the screen, sharing no code with the program under test.

Public API
----------
- :class:`VirtualMonitor`: a name and a rectangle.
- :class:`XvfbServer`: start (on a free display number that Xvfb picks itself through
  ``-displayfd``, so parallel runs never collide), wait until ready, stop.
- :func:`start_xvfb`: context manager; skips the test when ``Xvfb`` or ``xrandr`` is missing.
- :func:`grab_root`, :func:`parse_xwd`: the root window as an ``(H, W, 3)`` uint8 RGB array.
- :func:`press_key`: a synthetic key press and release through the XTEST extension.

Debian packages: ``xvfb`` (Xvfb), ``x11-xserver-utils`` (xrandr), ``x11-apps`` (xwd),
``libxtst6`` (XTEST client library, for :func:`press_key`).
"""

from __future__ import annotations

import ctypes
import os
import select
import shutil
import subprocess
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np
import pytest
from numpy.typing import NDArray

__all__ = [
    "VirtualMonitor",
    "XvfbServer",
    "grab_root",
    "parse_xwd",
    "press_key",
    "start_xvfb",
]

#: How long Xvfb may take to start, seconds.
START_TIMEOUT_S = 20.0
#: Physical size given to virtual monitors (xrandr wants one), mm per pixel.
MM_PER_PIXEL = 0.25


@dataclass(frozen=True, slots=True)
class VirtualMonitor:
    """One RandR monitor: a name and a rectangle of the screen, pixels."""

    name: str
    x: int
    y: int
    width: int
    height: int

    def crop(self, screen: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """This monitor's part of a ``(H, W, 3)`` screenshot of the whole screen."""
        return screen[self.y : self.y + self.height, self.x : self.x + self.width]

    def geometry(self) -> str:
        """``xrandr --setmonitor`` geometry: ``W/mmW x H/mmH + X + Y``."""
        width_mm = max(1, round(self.width * MM_PER_PIXEL))
        height_mm = max(1, round(self.height * MM_PER_PIXEL))
        return f"{self.width}/{width_mm}x{self.height}/{height_mm}+{self.x}+{self.y}"


def _require_tool(name: str, package: str) -> str:
    path = shutil.which(name)
    if path is None:
        pytest.skip(f"{name} is not installed (Debian package {package})")
    return path


@dataclass
class XvfbServer:
    """An Xvfb process and the display it serves.

    Parameters
    ----------
    width, height
        Screen size, pixels.
    depth
        Bits per pixel of the screen's default visual (24: 8 per channel).
    monitors
        RandR monitors to create; empty keeps Xvfb's single ``screen`` monitor.
    """

    width: int
    height: int
    depth: int = 24
    monitors: Sequence[VirtualMonitor] = ()
    display: str = ""
    process: subprocess.Popen[bytes] | None = field(default=None, repr=False)

    @property
    def env(self) -> dict[str, str]:
        """This process's environment pointed at the server, with Mesa's software GL.

        ``LIBGL_ALWAYS_SOFTWARE`` and ``__GLX_VENDOR_LIBRARY_NAME=mesa`` keep the GL
        renderer llvmpipe whatever GPU the machine has, so results are reproducible.
        ``WAYLAND_DISPLAY`` is removed so GLFW cannot pick a desktop's Wayland session.
        """
        env = {key: value for key, value in os.environ.items() if key != "WAYLAND_DISPLAY"}
        env.update(
            DISPLAY=self.display, LIBGL_ALWAYS_SOFTWARE="1", __GLX_VENDOR_LIBRARY_NAME="mesa"
        )
        return env

    def start(self) -> None:
        """Start Xvfb and wait until it accepts clients; then create the monitors.

        Raises
        ------
        RuntimeError
            When Xvfb exits or does not report a display within :data:`START_TIMEOUT_S`.
        """
        xvfb = _require_tool("Xvfb", "xvfb")
        read_end, write_end = os.pipe()
        try:
            # -displayfd: Xvfb chooses a free display number and writes it to the pipe
            # only once it is ready for connections (no polling, no races between runs).
            self.process = subprocess.Popen(
                [
                    xvfb,
                    "-displayfd",
                    str(write_end),
                    "-screen",
                    "0",
                    f"{self.width}x{self.height}x{self.depth}",
                    "-nolisten",
                    "tcp",
                    "-noreset",
                ],
                pass_fds=(write_end,),
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
            )
            os.close(write_end)
            write_end = -1
            number = self._read_display_number(read_end)
        finally:
            os.close(read_end)
            if write_end >= 0:
                os.close(write_end)
        self.display = f":{number}"
        if self.monitors:
            self._set_monitors()

    def _read_display_number(self, read_end: int) -> int:
        deadline = time.monotonic() + START_TIMEOUT_S
        text = b""
        while not text.endswith(b"\n"):
            remaining = deadline - time.monotonic()
            ready, _, _ = select.select([read_end], [], [], max(0.0, remaining))
            chunk = os.read(read_end, 64) if ready else b""
            if not chunk:
                self.stop()
                raise RuntimeError(f"Xvfb did not start: {self._stderr()}")
            text += chunk
        return int(text.strip())

    def _stderr(self) -> str:
        if self.process is None or self.process.stderr is None:
            return ""
        if self.process.poll() is None:
            return "(still running)"
        return self.process.stderr.read().decode(errors="replace").strip()[-2000:]

    def _set_monitors(self) -> None:
        xrandr = _require_tool("xrandr", "x11-xserver-utils")
        for position, monitor in enumerate(self.monitors):
            # The first monitor takes Xvfb's only output, which removes the automatic
            # monitor spanning the whole screen; the rest are outputless virtual monitors.
            output = "screen" if position == 0 else "none"
            subprocess.run(
                [xrandr, "--setmonitor", monitor.name, monitor.geometry(), output],
                env=self.env,
                check=True,
                capture_output=True,
                timeout=30,
            )
        listing = subprocess.run(
            [xrandr, "--listmonitors"], env=self.env, check=True, capture_output=True, text=True
        ).stdout
        first_line = listing.splitlines()[0] if listing else ""
        if first_line != f"Monitors: {len(self.monitors)}":
            raise RuntimeError(f"xrandr did not set up the monitors: {listing!r}")

    def stop(self) -> None:
        """Stop the server (idempotent)."""
        if self.process is None:
            return
        process, self.process = self.process, None
        if process.poll() is None:
            process.terminate()
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait(timeout=10)
        if process.stderr is not None:
            process.stderr.close()


@contextmanager
def start_xvfb(
    width: int, height: int, monitors: Sequence[VirtualMonitor] = (), depth: int = 24
) -> Iterator[XvfbServer]:
    """Run an :class:`XvfbServer` for the ``with`` block (skips when Xvfb is missing)."""
    server = XvfbServer(width=width, height=height, depth=depth, monitors=monitors)
    server.start()
    try:
        yield server
    finally:
        server.stop()


# --------------------------------------------------------------------------- screenshots

#: XWD header fields (all CARD32, big-endian), in file order (X11 <X11/XWDFile.h>).
_XWD_FIELDS = (
    "header_size",
    "file_version",
    "pixmap_format",
    "pixmap_depth",
    "pixmap_width",
    "pixmap_height",
    "xoffset",
    "byte_order",
    "bitmap_unit",
    "bitmap_bit_order",
    "bitmap_pad",
    "bits_per_pixel",
    "bytes_per_line",
    "visual_class",
    "red_mask",
    "green_mask",
    "blue_mask",
    "bits_per_rgb",
    "colormap_entries",
    "ncolors",
    "window_width",
    "window_height",
    "window_x",
    "window_y",
    "window_bdrwidth",
)
_XWD_COLOR_SIZE = 12  # sizeof(XWDColor): pixel CARD32, r g b CARD16, flags, pad
_Z_PIXMAP = 2


def _channel(pixels: NDArray[np.uint32], mask: int) -> NDArray[np.uint8]:
    if mask == 0:
        raise ValueError("XWD colour mask is 0")
    shift = (mask & -mask).bit_length() - 1
    width = (mask >> shift).bit_length()
    values = (pixels & np.uint32(mask)) >> np.uint32(shift)
    if width != 8:
        raise ValueError(f"XWD channel has {width} bits; only 8-bit channels are supported")
    return values.astype(np.uint8)


def parse_xwd(data: bytes) -> NDArray[np.uint8]:
    """Decode an XWD (X Window Dump, version 7) TrueColor ZPixmap into RGB.

    Parameters
    ----------
    data
        The file's bytes, as ``xwd`` writes them.

    Returns
    -------
    NDArray[np.uint8]
        ``(pixmap_height, pixmap_width, 3)`` RGB, row 0 at the top.

    Raises
    ------
    ValueError
        Not version 7, not ZPixmap, not 24 or 32 bits per pixel, or truncated.
    """
    header = np.frombuffer(data, dtype=">u4", count=len(_XWD_FIELDS))
    fields = dict(zip(_XWD_FIELDS, (int(value) for value in header), strict=True))
    if fields["file_version"] != 7:
        raise ValueError(f"XWD version {fields['file_version']}, expected 7")
    if fields["pixmap_format"] != _Z_PIXMAP:
        raise ValueError(f"XWD pixmap format {fields['pixmap_format']}, expected ZPixmap (2)")
    bits_per_pixel = fields["bits_per_pixel"]
    if bits_per_pixel not in (24, 32):
        raise ValueError(f"XWD has {bits_per_pixel} bits per pixel; 24 or 32 supported")
    width, height = fields["pixmap_width"], fields["pixmap_height"]
    stride = fields["bytes_per_line"]
    start = fields["header_size"] + fields["ncolors"] * _XWD_COLOR_SIZE
    end = start + stride * height
    if len(data) < end:
        raise ValueError(f"XWD is truncated: {len(data)} bytes, image needs {end}")
    rows = np.frombuffer(data, dtype=np.uint8, count=stride * height, offset=start)
    rows = rows.reshape(height, stride)
    bytes_per_pixel = bits_per_pixel // 8
    raw = rows[:, : width * bytes_per_pixel].reshape(height, width, bytes_per_pixel)
    # Assemble each pixel's integer value in the dump's byte order, then apply the masks.
    order = (
        range(bytes_per_pixel) if fields["byte_order"] == 1 else range(bytes_per_pixel - 1, -1, -1)
    )
    pixels = np.zeros((height, width), dtype=np.uint32)
    for byte_index in order:
        pixels = (pixels << np.uint32(8)) | raw[:, :, byte_index].astype(np.uint32)
    return np.stack(
        [_channel(pixels, fields[name]) for name in ("red_mask", "green_mask", "blue_mask")],
        axis=-1,
    )


def grab_root(server: XvfbServer) -> NDArray[np.uint8]:
    """Screenshot the whole screen of ``server`` with ``xwd -root``.

    Returns
    -------
    NDArray[np.uint8]
        ``(height, width, 3)`` RGB.
    """
    xwd = _require_tool("xwd", "x11-apps")
    result = subprocess.run(
        [xwd, "-root", "-silent"], env=server.env, check=True, capture_output=True, timeout=60
    )
    return parse_xwd(result.stdout)


# --------------------------------------------------------------------------- input

#: X keysym of the space bar (<X11/keysymdef.h>).
XK_SPACE = 0x0020


def press_key(server: XvfbServer, keysym: int = XK_SPACE) -> None:
    """Press and release a key on ``server`` as a keyboard would (XTEST ``FakeKeyEvent``).

    The event goes to the window with the input focus, as a real key press would.
    """
    try:
        xlib, xtst = ctypes.CDLL("libX11.so.6"), ctypes.CDLL("libXtst.so.6")
    except OSError as error:
        pytest.skip(f"libX11/libXtst cannot load ({error}; Debian package libxtst6)")
    xlib.XOpenDisplay.argtypes = [ctypes.c_char_p]
    xlib.XOpenDisplay.restype = ctypes.c_void_p
    xlib.XKeysymToKeycode.argtypes = [ctypes.c_void_p, ctypes.c_ulong]
    xlib.XKeysymToKeycode.restype = ctypes.c_ubyte
    xlib.XSync.argtypes = [ctypes.c_void_p, ctypes.c_int]
    xlib.XCloseDisplay.argtypes = [ctypes.c_void_p]
    xtst.XTestFakeKeyEvent.argtypes = [ctypes.c_void_p, ctypes.c_uint, ctypes.c_int, ctypes.c_ulong]
    display = xlib.XOpenDisplay(server.display.encode())
    if not display:
        raise RuntimeError(f"cannot open X display {server.display}")
    try:
        keycode = xlib.XKeysymToKeycode(display, keysym)
        if keycode == 0:
            raise RuntimeError(f"keysym 0x{keysym:x} has no keycode on {server.display}")
        for is_press in (1, 0):
            xtst.XTestFakeKeyEvent(display, keycode, is_press, 0)
        xlib.XSync(display, 0)
    finally:
        xlib.XCloseDisplay(display)
