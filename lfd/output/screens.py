"""Monitors: where they are, how big their current mode is, and which one shows the panel image.

A Looking Glass panel is an ordinary monitor to the operating system (an HDMI or DisplayPort
output), so putting the panel image on it means finding that monitor's rectangle on the
desktop. Two sources are asked, in this order:

1. **X11 RandR 1.5 monitors** (``xrandr --listmonitors``), read through ``libX11`` and
   ``libXrandr`` with :mod:`ctypes`. These are the monitors the desktop itself uses; each
   enabled output is one (named after the output, e.g. ``DP-1``), and ``xrandr --setmonitor``
   can add virtual ones that split an output (a tiled panel, or a test server).
2. **GLFW monitors**, on every other platform (Windows, macOS, Wayland) or where RandR 1.5 is
   missing. GLFW lists outputs too, so the names agree with (1) on ordinary X11 setups.

Public API
----------
- :class:`Monitor`: one monitor's name, position and current mode size (frozen).
- :func:`list_monitors`: every monitor, in the order the platform reports them.
- :func:`list_randr_monitors`, :func:`list_glfw_monitors`: the two sources.
- :func:`select_monitor`: resolve ``--display auto|NAME|INDEX`` against a list.
- :func:`require_graphical_session`: fail early, in one line, where there is no display.
- :func:`glfw_session`: a re-entrant ``glfwInit``/``glfwTerminate`` scope.

References
----------
- RandR protocol 1.5, ``RRGetMonitors`` (the X.Org ``randrproto`` specification).
- GLFW 3.4 monitor guide: ``glfwGetMonitors``, ``glfwGetMonitorPos``, ``glfwGetVideoMode``.
- looking-glass-notes.md §7 item 5: finding the panel among several monitors.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys
import threading
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from lfd.errors import BackendUnavailableError, DeviceNotFoundError

__all__ = [
    "Monitor",
    "glfw_session",
    "list_glfw_monitors",
    "list_monitors",
    "list_randr_monitors",
    "panel_monitor_name",
    "require_graphical_session",
    "select_monitor",
]


@dataclass(frozen=True, slots=True)
class Monitor:
    """One monitor: a rectangle of the desktop, in pixels.

    Attributes
    ----------
    index : int
        Position in :func:`list_monitors` (the number ``--display INDEX`` takes).
    name : str
        The platform's name for it: the RandR monitor name on X11 (the output name, such as
        ``DP-1``, for a real monitor), GLFW's monitor name elsewhere.
    x, y : int
        Top-left corner in desktop coordinates, pixels.
    width, height : int
        Size of its current mode, pixels (the size a native panel image must have).
    primary : bool
        Whether the platform marks it as the primary monitor.
    source : str
        ``"randr"`` or ``"glfw"``: which enumeration produced it.
    """

    index: int
    name: str
    x: int
    y: int
    width: int
    height: int
    primary: bool = False
    source: str = "glfw"

    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)`` of the current mode, pixels."""
        return (self.width, self.height)

    def describe(self) -> str:
        """One-line label in X geometry syntax, e.g. ``"1 PORTRAIT 1536x2048+2048+0"``."""
        primary = " (primary)" if self.primary else ""
        return f"{self.index} {self.name} {self.width}x{self.height}{self.x:+d}{self.y:+d}{primary}"


# --------------------------------------------------------------------------- display check


def require_graphical_session() -> None:
    """Raise unless this process can reach a graphical display.

    Only Linux and the BSDs need a check: Windows and macOS always have a session for a
    logged-in user, and GLFW reports failure there itself.

    Raises
    ------
    BackendUnavailableError
        When neither ``DISPLAY`` nor ``WAYLAND_DISPLAY`` is set (an SSH login, a service
        without a session, CI without Xvfb).
    """
    if sys.platform in ("win32", "darwin"):
        return
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return
    raise BackendUnavailableError(
        "display",
        reason="no graphical display: neither DISPLAY nor WAYLAND_DISPLAY is set",
        hint="run it inside the desktop session that drives the panel, e.g. DISPLAY=:0",
    )


# --------------------------------------------------------------------------- RandR (ctypes)


class _XRRMonitorInfo(ctypes.Structure):
    # Layout of XRRMonitorInfo in <X11/extensions/Xrandr.h> (RandR 1.5).
    _fields_ = [
        ("name", ctypes.c_ulong),  # Atom
        ("primary", ctypes.c_int),  # Bool
        ("automatic", ctypes.c_int),  # Bool
        ("noutput", ctypes.c_int),
        ("x", ctypes.c_int),
        ("y", ctypes.c_int),
        ("width", ctypes.c_int),
        ("height", ctypes.c_int),
        ("mwidth", ctypes.c_int),
        ("mheight", ctypes.c_int),
        ("outputs", ctypes.POINTER(ctypes.c_ulong)),  # RROutput*
    ]


def _load_x11_libraries() -> tuple[ctypes.CDLL, ctypes.CDLL] | None:
    names = []
    for short, soname in (("X11", "libX11.so.6"), ("Xrandr", "libXrandr.so.2")):
        names.append(ctypes.util.find_library(short) or soname)
    try:
        xlib, xrandr = (ctypes.CDLL(name) for name in names)
    except OSError:
        return None
    xlib.XOpenDisplay.argtypes = [ctypes.c_char_p]
    xlib.XOpenDisplay.restype = ctypes.c_void_p
    xlib.XCloseDisplay.argtypes = [ctypes.c_void_p]
    xlib.XDefaultRootWindow.argtypes = [ctypes.c_void_p]
    xlib.XDefaultRootWindow.restype = ctypes.c_ulong
    xlib.XGetAtomName.argtypes = [ctypes.c_void_p, ctypes.c_ulong]
    xlib.XGetAtomName.restype = ctypes.c_void_p  # char*, freed with XFree
    xlib.XFree.argtypes = [ctypes.c_void_p]
    xrandr.XRRQueryExtension.argtypes = [ctypes.c_void_p] + [ctypes.POINTER(ctypes.c_int)] * 2
    xrandr.XRRQueryVersion.argtypes = [ctypes.c_void_p] + [ctypes.POINTER(ctypes.c_int)] * 2
    xrandr.XRRGetMonitors.argtypes = [
        ctypes.c_void_p,
        ctypes.c_ulong,
        ctypes.c_int,
        ctypes.POINTER(ctypes.c_int),
    ]
    xrandr.XRRGetMonitors.restype = ctypes.POINTER(_XRRMonitorInfo)
    xrandr.XRRFreeMonitors.argtypes = [ctypes.POINTER(_XRRMonitorInfo)]
    return xlib, xrandr


def list_randr_monitors(display_name: str | None = None) -> list[Monitor] | None:
    """The active RandR 1.5 monitors of an X display, as ``xrandr --listmonitors`` lists them.

    Parameters
    ----------
    display_name
        X display to ask (``":0"``); None uses ``$DISPLAY``.

    Returns
    -------
    list of Monitor or None
        Monitors in the server's order (``source="randr"``); None when there is no X display
        to open, ``libX11``/``libXrandr`` cannot load, or the server's RandR is older than 1.5.
    """
    if display_name is None and not os.environ.get("DISPLAY"):
        return None
    libraries = _load_x11_libraries()
    if libraries is None:
        return None
    xlib, xrandr = libraries
    display = xlib.XOpenDisplay(display_name.encode() if display_name else None)
    if not display:
        return None
    try:
        event_base, error_base = ctypes.c_int(), ctypes.c_int()
        if not xrandr.XRRQueryExtension(display, event_base, error_base):
            return None
        major, minor = ctypes.c_int(), ctypes.c_int()
        # Xlib's default error handler exits the process, so never send a request the
        # server does not know: RRGetMonitors needs RandR 1.5.
        if not xrandr.XRRQueryVersion(display, major, minor):
            return None
        if (major.value, minor.value) < (1, 5):
            return None
        count = ctypes.c_int()
        infos = xrandr.XRRGetMonitors(display, xlib.XDefaultRootWindow(display), 1, count)
        if not infos:
            return None
        try:
            monitors = []
            for index in range(count.value):
                info = infos[index]
                name_pointer = xlib.XGetAtomName(display, info.name)
                name = ctypes.string_at(name_pointer).decode(errors="replace")
                xlib.XFree(name_pointer)
                monitors.append(
                    Monitor(
                        index=index,
                        name=name,
                        x=info.x,
                        y=info.y,
                        width=info.width,
                        height=info.height,
                        primary=bool(info.primary),
                        source="randr",
                    )
                )
            return monitors
        finally:
            xrandr.XRRFreeMonitors(infos)
    finally:
        xlib.XCloseDisplay(display)


# --------------------------------------------------------------------------- GLFW

_glfw_lock = threading.Lock()
_glfw_users = 0


@contextmanager
def glfw_session() -> Iterator[Any]:
    """Keep GLFW initialised for the ``with`` block; nested blocks share one initialisation.

    Yields
    ------
    module
        The imported :mod:`glfw` module.

    Raises
    ------
    BackendUnavailableError
        When the ``glfw`` package is missing, or ``glfwInit`` fails (no display it can
        open); the message carries GLFW's own description.
    """
    global _glfw_users
    require_graphical_session()
    try:
        import glfw
    except ImportError as error:  # pragma: no cover - glfw is a dependency of lfd show
        raise BackendUnavailableError("glfw", hint="pip install glfw") from error
    with _glfw_lock:
        if _glfw_users == 0:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", glfw.GLFWError)
                initialised = glfw.init()
            if not initialised:
                reason = "; ".join(str(w.message) for w in caught) or "glfwInit failed"
                raise BackendUnavailableError("glfw", reason=reason)
        _glfw_users += 1
    try:
        yield glfw
    finally:
        with _glfw_lock:
            _glfw_users -= 1
            if _glfw_users == 0:
                glfw.terminate()


def _same_handle(first: Any, second: Any) -> bool:
    # GLFW hands out ctypes pointers; two lookups of one monitor are distinct Python objects.
    if not first or not second:
        return False
    return ctypes.cast(first, ctypes.c_void_p).value == ctypes.cast(second, ctypes.c_void_p).value


def list_glfw_monitors() -> list[Monitor]:
    """GLFW's monitors with the size of their current video mode.

    Returns
    -------
    list of Monitor
        In GLFW's order (the primary monitor first), ``source="glfw"``.

    Raises
    ------
    BackendUnavailableError
        When GLFW cannot initialise.
    """
    with glfw_session() as glfw:
        primary = glfw.get_primary_monitor()
        monitors = []
        for index, handle in enumerate(glfw.get_monitors()):
            x, y = glfw.get_monitor_pos(handle)
            mode = glfw.get_video_mode(handle)
            raw_name = glfw.get_monitor_name(handle) or b""
            name = raw_name.decode(errors="replace") if isinstance(raw_name, bytes) else raw_name
            monitors.append(
                Monitor(
                    index=index,
                    name=name,
                    x=x,
                    y=y,
                    width=mode.size.width,
                    height=mode.size.height,
                    primary=_same_handle(primary, handle),
                    source="glfw",
                )
            )
        return monitors


def list_monitors() -> list[Monitor]:
    """Every monitor of this session: RandR 1.5 monitors on X11, GLFW's elsewhere.

    Returns
    -------
    list of Monitor
        Indexed from 0 in the platform's order.

    Raises
    ------
    BackendUnavailableError
        When there is no graphical display, or GLFW (the fallback) cannot initialise.
    """
    require_graphical_session()
    monitors = list_randr_monitors()
    if monitors:
        return monitors
    return list_glfw_monitors()


# --------------------------------------------------------------------------- selection


def panel_monitor_name(panel: Any, monitors: Sequence[Monitor]) -> str | None:
    """The placement monitor that shows a detected panel's output, or None.

    Parameters
    ----------
    panel
        A :class:`lfd.device.discovery.DetectedPanel` (its ``monitor`` match from EDID and
        DRM/xrandr), or anything without one.
    monitors
        Placement rectangles (:func:`list_monitors`).

    Returns
    -------
    str | None
        The name of the monitor whose rectangle equals the panel output's geometry, else
        the one with the output's name, else None (no match, or the panel has no monitor).
    """
    match = getattr(panel, "monitor", None)
    output = getattr(match, "monitor", None)
    if output is None:
        return None
    geometry = getattr(output, "geometry", None)
    if geometry is not None:
        rect = (geometry.x, geometry.y, geometry.width, geometry.height)
        for monitor in monitors:
            if (monitor.x, monitor.y, monitor.width, monitor.height) == rect:
                return monitor.name
    for monitor in monitors:
        if monitor.name == output.name:
            return monitor.name
    return None


def _listing(monitors: Sequence[Monitor]) -> str:
    return "; ".join(monitor.describe() for monitor in monitors) or "none"


def select_monitor(
    monitors: Sequence[Monitor], display: str = "auto", image_size: tuple[int, int] | None = None
) -> Monitor:
    """Pick the monitor that ``--display`` names.

    Parameters
    ----------
    monitors
        Candidates, as :func:`list_monitors` returns them.
    display
        ``"auto"``: the one monitor whose current mode is ``image_size`` (until panel
        detection can say which monitor the panel drives); a monitor name (exact, or
        case-insensitive when that is unique); or an index into ``monitors``.
    image_size
        ``(width, height)`` of the image to show, pixels; needed for ``"auto"``.

    Returns
    -------
    Monitor

    Raises
    ------
    DeviceNotFoundError
        When nothing matches, or ``"auto"`` finds no or several monitors of the image's size;
        the message lists the monitors (index, name, size and position).
    """
    if not monitors:
        raise DeviceNotFoundError("no monitors found on this display", address=display)
    if display == "auto":
        if image_size is None:
            raise DeviceNotFoundError(
                "--display auto needs the image size to choose a monitor", address=display
            )
        width, height = image_size
        fitting = [monitor for monitor in monitors if monitor.size == (width, height)]
        if len(fitting) == 1:
            return fitting[0]
        how_many = "no monitor has" if not fitting else f"{len(fitting)} monitors have"
        raise DeviceNotFoundError(
            f"--display auto: {how_many} the image's size {width}x{height}; "
            f"choose one with --display NAME or INDEX (monitors: {_listing(monitors)})",
            address=display,
        )
    exact = [monitor for monitor in monitors if monitor.name == display]
    if len(exact) == 1:
        return exact[0]
    folded = [monitor for monitor in monitors if monitor.name.casefold() == display.casefold()]
    if len(folded) == 1:
        return folded[0]
    if display.isdigit() and int(display) < len(monitors):
        return monitors[int(display)]
    raise DeviceNotFoundError(
        f"no monitor matches --display '{display}' (monitors: {_listing(monitors)})",
        address=display,
    )
