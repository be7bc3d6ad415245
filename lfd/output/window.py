"""The presenter: a borderless full-screen OpenGL window that puts a frame on one monitor, 1:1.

Pixel exactness is the point, so every stage that could change a value is turned off:

- the texture is ``GL_RGB8`` (never an sRGB format), uploaded with ``GL_UNPACK_ALIGNMENT 1``
  (rows of ``3·W`` bytes have no padding) and sampled ``GL_NEAREST``;
- ``GL_FRAMEBUFFER_SRGB``, ``GL_DITHER``, blending, scissor and multisampling are disabled,
  and the default framebuffer is requested without sRGB and with 8 bits per channel;
- the frame reaches the window through ``glBlitFramebuffer`` with source and destination
  rectangles of the same size (``GL_NEAREST``): a copy, not a resampling.

The step from the uploaded frame to the window is a :class:`PanelPass`. :class:`BlitPass`
(the default) copies it; real-time interlacing of video will be a shader pass with the
same interface, drawing the panel image from a quilt texture.

Public API
----------
- :func:`show_image`: show one ``(H, W, 3)`` uint8 image on a :class:`~lfd.output.screens.Monitor`
  until a key, a window close, SIGINT/SIGTERM or a time limit.
- :class:`PanelWindow`: the window itself (context manager) for callers that present
  several frames.
- :class:`FrameTexture`, :class:`PanelPass`, :class:`BlitPass`: the GPU side;
  :class:`InterlacePass`: a pass that interlaces a quilt on the GPU
  (:mod:`conversion.interlace.gpu`) and owns its textures, so a redraw re-uploads nothing.
- :meth:`PanelWindow.capture`: the framebuffer read back, exactly what the panel shows.
- :meth:`PanelWindow.poll`, :meth:`PanelWindow.check_monitor`: stop requests, and whether
  the monitor is still there (:class:`WindowLostError` when it is not).
- :class:`GlInfo`, :class:`StopReason`, :func:`centred_copy`.

Notes
-----
Placement: when GLFW lists a monitor with exactly the chosen monitor's rectangle (the usual
case: one monitor per output), the window is a GLFW full-screen window on it at its current
mode (no mode switch), which window managers honour (``_NET_WM_STATE_FULLSCREEN``). A
monitor GLFW does not list (an X11 RandR monitor made with ``xrandr --setmonitor``) gets an
undecorated window of the monitor's size at the monitor's position; that is exact without a
window manager (kiosk, Xvfb) and best effort with one.

References
----------
- OpenGL 4.6 core specification §18.3.1 (BlitFramebuffer), §8.4.4.1 (unpack alignment),
  §17.3.6 (sRGB conversion), §17.3.9 (dithering).
- GLFW 3.4 window guide (full-screen windows, ``GLFW_AUTO_ICONIFY``, ``GLFW_POSITION_X``).
- looking-glass-notes.md §7 item 6 (full-screen behaviour users complain about).
"""

from __future__ import annotations

import contextlib
import enum
import signal
import threading
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from types import FrameType, TracebackType
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from conversion.interlace.gpu import OffscreenTarget
from lfd.errors import (
    BackendUnavailableError,
    DeviceDisconnectedError,
    InputError,
    LfdWarning,
    TransportError,
)
from lfd.output.screens import Monitor, glfw_session, list_randr_monitors

__all__ = [
    "BlitPass",
    "FrameTexture",
    "GlInfo",
    "InterlacePass",
    "PanelPass",
    "PanelWindow",
    "StopReason",
    "WindowLostError",
    "centred_copy",
    "check_native_size",
    "show_image",
]

#: How long the event loop sleeps at most between checks of signals and the time limit, s.
_POLL_INTERVAL_S = 0.05
#: How long a window manager may take to give the window its full size, s.
_SETTLE_TIMEOUT_S = 3.0
#: Context versions to try, newest first: (major, minor, core profile).
_CONTEXT_VERSIONS = ((3, 3, True), (3, 0, False))


class WindowLostError(DeviceDisconnectedError):
    """The panel's window is gone: its monitor was unplugged or the window was destroyed.

    Also a :class:`~lfd.errors.DeviceDisconnectedError` (a ``ConnectionError``). The window
    that raised it is unusable; close it and open a new :class:`PanelWindow` once the
    monitor is back (a kiosk polls :func:`lfd.output.screens.list_monitors`).
    """

    def __init__(self, message: str, *, address: str | None = None):
        DeviceDisconnectedError.__init__(self, message, address=address)


class StopReason(enum.Enum):
    """Why :meth:`PanelWindow.run` returned."""

    KEY = "key"
    CLOSE = "close"
    SIGINT = "SIGINT"
    SIGTERM = "SIGTERM"
    TIMEOUT = "timeout"


@dataclass(frozen=True, slots=True)
class GlInfo:
    """What the OpenGL context is, and what the window's framebuffer stores.

    Attributes
    ----------
    vendor, renderer, version : str
        ``glGetString`` of ``GL_VENDOR``, ``GL_RENDERER``, ``GL_VERSION``.
    red_bits, green_bits, blue_bits : int
        Bits per channel of the window's back buffer (8 for a 1:1 panel image).
    srgb_encoded : bool
        Whether the back buffer is sRGB-encoded (irrelevant while ``GL_FRAMEBUFFER_SRGB``
        is disabled, which it is; recorded for diagnosis).
    """

    vendor: str
    renderer: str
    version: str
    red_bits: int
    green_bits: int
    blue_bits: int
    srgb_encoded: bool

    @property
    def is_software(self) -> bool:
        """True for Mesa's software rasterisers (llvmpipe, softpipe, swrast)."""
        renderer = self.renderer.lower()
        return any(name in renderer for name in ("llvmpipe", "softpipe", "swrast"))


Rect = tuple[int, int, int, int]


def centred_copy(source_size: tuple[int, int], target_size: tuple[int, int]) -> tuple[Rect, Rect]:
    """Rectangles that copy a source centred and unscaled into a target.

    Parameters
    ----------
    source_size, target_size
        ``(width, height)``, pixels.

    Returns
    -------
    tuple[Rect, Rect]
        ``(source_rect, target_rect)``, each ``(x, y, width, height)`` in pixels with the
        origin at the **top-left**, of equal size ``min`` of the two sizes per axis. A
        source larger than the target is cropped evenly; a smaller one is surrounded by a
        border (the odd pixel goes to the right and bottom).

    Examples
    --------
    >>> centred_copy((4, 2), (8, 8))
    ((0, 0, 4, 2), (2, 3, 4, 2))
    >>> centred_copy((10, 10), (4, 6))
    ((3, 2, 4, 6), (0, 0, 4, 6))
    """
    (source_w, source_h), (target_w, target_h) = source_size, target_size
    copy_w, copy_h = min(source_w, target_w), min(source_h, target_h)
    source = ((source_w - copy_w) // 2, (source_h - copy_h) // 2, copy_w, copy_h)
    target = ((target_w - copy_w) // 2, (target_h - copy_h) // 2, copy_w, copy_h)
    return source, target


def check_native_size(
    image_size: tuple[int, int],
    monitor: Monitor,
    *,
    allow_mismatch: bool = False,
    path: str | None = None,
) -> None:
    """Refuse an image that is not the monitor's native size.

    Parameters
    ----------
    image_size
        ``(width, height)`` of the image, pixels.
    monitor
        Where it would be shown.
    allow_mismatch
        Accept any size (it will be centred, unscaled, cropped or bordered in black).
    path
        The image's file, for the message.

    Raises
    ------
    InputError
        When the sizes differ and ``allow_mismatch`` is false.
    """
    if allow_mismatch or tuple(image_size) == monitor.size:
        return
    width, height = image_size
    raise InputError(
        f"image is {width}x{height} but monitor {monitor.name} is "
        f"{monitor.width}x{monitor.height}: a panel image must be the panel's native "
        "resolution (use --allow-mismatch to show it centred and unscaled)",
        path=path,
    )


def _as_frame(image: NDArray[Any]) -> NDArray[np.uint8]:
    """A C-contiguous ``(H, W, 3)`` RGB or ``(H, W, 4)`` RGBX uint8 frame (X is not shown)."""
    array = np.asarray(image)
    if array.dtype != np.uint8 or array.ndim != 3 or array.shape[2] not in (3, 4):
        raise InputError(
            f"a frame must be an (H, W, 3) uint8 RGB array, not {array.shape} {array.dtype}"
        )
    return np.ascontiguousarray(array)


# --------------------------------------------------------------------------- GL objects


def _import_gl() -> Any:
    try:
        from OpenGL import GL
    except ImportError as error:
        raise BackendUnavailableError(
            "opengl", reason="PyOpenGL is not installed", hint="pip install PyOpenGL"
        ) from error
    return GL


class FrameTexture(OffscreenTarget):
    """One RGBA8 texture of a fixed size with a framebuffer attached to it (the blit's source).

    :class:`conversion.interlace.gpu.OffscreenTarget` plus :meth:`upload`. RGBA8, not RGB8:
    Mesa stores RGB8 with a padding byte, so an RGB upload into it is converted texel by
    texel, while RGBX bytes into RGBA8 are a plain copy (a 1536x2048 frame under llvmpipe,
    measured under load: 78 ms RGB into RGB8, 38 ms RGB into RGBA8, 1.9 ms RGBX into
    RGBA8). Rows are uploaded top row first, so framebuffer row 0 is the image's top row
    (GL's bottom); passes flip when they draw. The blit copies colour only: alpha is never
    shown.

    Parameters
    ----------
    width, height
        Frame size, pixels.

    Raises
    ------
    BackendUnavailableError
        When the framebuffer is incomplete.
    """

    def upload(self, image: NDArray[np.uint8]) -> None:
        """Replace the texture's pixels with ``image``, byte for byte.

        Parameters
        ----------
        image
            ``(height, width, 3)`` uint8 RGB, or ``(height, width, 4)`` RGBX (the fast
            upload: a copy), row 0 at the top.

        Raises
        ------
        InputError
            When ``image`` has another shape or dtype.
        """
        gl = _import_gl()
        frame = _as_frame(image)
        if frame.shape[:2] != (self.height, self.width):
            raise InputError(
                f"frame is {frame.shape[1]}x{frame.shape[0]}, texture is {self.width}x{self.height}"
            )
        # Tightly packed rows: the default alignment of 4 would skew any width not a
        # multiple of 4 (3·W bytes per row).
        gl.glPixelStorei(gl.GL_UNPACK_ALIGNMENT, 1)
        for parameter in (
            gl.GL_UNPACK_ROW_LENGTH,
            gl.GL_UNPACK_SKIP_ROWS,
            gl.GL_UNPACK_SKIP_PIXELS,
        ):
            gl.glPixelStorei(parameter, 0)
        gl.glBindTexture(gl.GL_TEXTURE_2D, self.texture)
        gl.glTexSubImage2D(
            gl.GL_TEXTURE_2D,
            0,
            0,
            0,
            self.width,
            self.height,
            gl.GL_RGBA if frame.shape[2] == 4 else gl.GL_RGB,
            gl.GL_UNSIGNED_BYTE,
            frame,
        )


class PanelPass(Protocol):
    """The GPU step from an uploaded frame to the window's back buffer.

    A pass draws into framebuffer 0 (the window), whose size is ``target_size``; it owns
    whatever GL objects it needs and frees them in :meth:`release`.
    """

    def draw(self, frame: FrameTexture, target_size: tuple[int, int]) -> None:
        """Fill the back buffer of ``target_size = (width, height)`` pixels from ``frame``."""
        ...

    def release(self) -> None:
        """Free GL objects (the context is current)."""
        ...


class BlitPass:
    """Copy the frame into the window 1:1 with ``glBlitFramebuffer``, centred, on black.

    Source and destination rectangles have the same size, so the copy never filters;
    the destination's y range is reversed to turn the top-row-first frame upright.
    """

    def draw(self, frame: FrameTexture, target_size: tuple[int, int]) -> None:
        """See :meth:`PanelPass.draw`."""
        gl = _import_gl()
        target_w, target_h = target_size
        (sx, sy, width, height), (dx, dy, _, _) = centred_copy(
            (frame.width, frame.height), target_size
        )
        gl.glBindFramebuffer(gl.GL_DRAW_FRAMEBUFFER, 0)
        gl.glViewport(0, 0, target_w, target_h)
        gl.glClearColor(0.0, 0.0, 0.0, 1.0)
        gl.glClear(gl.GL_COLOR_BUFFER_BIT)
        gl.glBindFramebuffer(gl.GL_READ_FRAMEBUFFER, frame.framebuffer)
        gl.glReadBuffer(gl.GL_COLOR_ATTACHMENT0)
        # Frame row sy (its top) lands on window row dy from the top, i.e. GL row
        # target_h - 1 - dy: destination y runs from target_h - dy down to target_h - dy - h.
        gl.glBlitFramebuffer(
            sx,
            sy,
            sx + width,
            sy + height,
            dx,
            target_h - dy,
            dx + width,
            target_h - dy - height,
            gl.GL_COLOR_BUFFER_BIT,
            gl.GL_NEAREST,
        )
        gl.glBindFramebuffer(gl.GL_READ_FRAMEBUFFER, 0)

    def release(self) -> None:
        """A blit owns no GL objects."""


class InterlacePass:
    """Interlace a quilt held in GPU textures straight into the window (a :class:`PanelPass`).

    The pass owns a :class:`conversion.interlace.gpu.GpuInterlacer` with two quilt slots,
    each with its own layout: :meth:`upload` (RGB), :meth:`upload_planes` (a decoder's YUV
    planes, converted in the shader) or :meth:`attach` (a texture rendered on the GPU) fills
    one, and :meth:`draw` interlaces ``slot 0 · (1 − mix) + slot 1 · mix`` per subpixel into
    framebuffer 0 (``mix`` 0 or 1 shows one slot; in between is a crossfade). The frame
    texture of :class:`PanelWindow` is not used: present with :meth:`PanelWindow.present_pass`,
    and a redraw (an expose) re-uploads nothing.

    Parameters
    ----------
    params
        The panel's :class:`~lfd.profiles.render.RenderParameters`.
    filter
        ``"nearest"`` or ``"linear"``.
    tone
        The unit's :class:`~lfd.profiles.model.ToneResponse` to pre-compensate, or None.

    Raises
    ------
    BackendUnavailableError
        On first upload, when the GPU interlacer is not installed or the context is older
        than OpenGL 3.3.
    """

    def __init__(self, params: Any, *, filter: str = "nearest", tone: Any = None) -> None:
        self.params, self.filter, self.tone = params, filter, tone
        self.mix = 0.0
        self._interlacer: Any = None

    def _for(self, layout: Any, slot: int) -> Any:
        """The interlacer (made in the current context on first use) with ``slot`` set to ``layout``."""
        if self._interlacer is None:
            try:
                from conversion.interlace.gpu import GpuInterlacer
            except ImportError as error:
                raise BackendUnavailableError(
                    "gpu-interlacer", reason=f"cannot import it ({error})"
                ) from error
            self._interlacer = GpuInterlacer(
                self.params, layout, filter=self.filter, tone=self.tone
            )
        self._interlacer.set_layout(layout, slot)
        return self._interlacer

    def upload(self, quilt: NDArray[np.uint8], layout: Any, slot: int = 0) -> None:
        """Put an ``(layout.height, layout.width, 3)`` uint8 RGB quilt into ``slot`` (0 or 1)."""
        self._for(layout, slot).upload_rgb(quilt, slot=slot)

    def upload_planes(self, frame: Any, layout: Any, slot: int = 0) -> None:
        """Put a :class:`~conversion.video_io.VideoFrame`'s Y, U, V planes into ``slot``.

        The shader converts them with the frame's matrix and range.
        """
        y, u, v = frame.planes
        self._for(layout, slot).upload_yuv(
            y, u, v, slot=slot, matrix=frame.matrix, range="pc" if frame.full_range else "tv"
        )

    def attach(self, texture: int, layout: Any, slot: int = 0, *, bottom_up: bool = True) -> None:
        """Sample a quilt texture someone else owns (rendered on the GPU) from ``slot``."""
        self._for(layout, slot).attach_texture(texture, slot=slot, bottom_up=bottom_up)

    def draw(self, frame: FrameTexture | None, target_size: tuple[int, int]) -> None:
        """See :meth:`PanelPass.draw`; ``frame`` is ignored (the quilts are in the slots)."""
        gl = _import_gl()
        gl.glBindFramebuffer(gl.GL_DRAW_FRAMEBUFFER, 0)
        gl.glViewport(0, 0, *target_size)
        if self._interlacer is None:
            gl.glClearColor(0.0, 0.0, 0.0, 1.0)
            gl.glClear(gl.GL_COLOR_BUFFER_BIT)
            return
        self._interlacer.draw(target_size, mix=self.mix)

    def release(self) -> None:
        """Free the interlacer's GL objects (idempotent; the context is current)."""
        interlacer, self._interlacer = self._interlacer, None
        if interlacer is not None:
            interlacer.release()


# --------------------------------------------------------------------------- the window


class PanelWindow:
    """A borderless full-screen window with an OpenGL context on one monitor.

    Parameters
    ----------
    monitor
        Where the window goes; its size is the window's size.
    title
        Window title (task bars show it).
    panel_pass
        How frames reach the window; :class:`BlitPass` by default.

    Raises
    ------
    BackendUnavailableError
        No display, GLFW or PyOpenGL missing, or no OpenGL 3 context.
    TransportError
        The window's framebuffer does not become the monitor's size (display scaling, a
        window manager that will not let it cover the monitor), so 1:1 is impossible.

    Examples
    --------
    Present frames until the user presses a key::

        with PanelWindow(monitor) as window:
            window.present(frame)
            window.run(seconds=None)
    """

    def __init__(
        self, monitor: Monitor, *, title: str = "lfd show", panel_pass: PanelPass | None = None
    ) -> None:
        self.monitor = monitor
        self.title = title
        self.panel_pass: PanelPass = panel_pass or BlitPass()
        self.gl_info: GlInfo | None = None
        self.fullscreen_on_glfw_monitor = False
        self._window: Any = None
        self._session: Any = None
        self._glfw: Any = None
        self._frame: FrameTexture | None = None
        self._stop: StopReason | None = None
        self._needs_redraw = True
        # True once the pass itself holds what is shown (InterlacePass), so redraws need
        # no uploaded frame.
        self._pass_has_content = False
        # Set when the monitor went away: close() then swallows the GL failures that follow.
        self._lost = False
        self._next_monitor_check = 0.0

    # -- lifecycle

    def __enter__(self) -> PanelWindow:
        self.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        if exc is None:
            self.close()
            return
        # The error that ended the block is the one to report; a failing release after it
        # (a context already broken by it) must not replace it.
        with contextlib.suppress(TransportError):
            self.close()

    @property
    def is_open(self) -> bool:
        """Whether the window exists."""
        return self._window is not None

    def open(self) -> None:
        """Create the window, make its context current and set the pixel-exact GL state."""
        if self.is_open:
            return
        self._session = glfw_session()
        self._glfw = self._session.__enter__()
        try:
            self._create_window()
            self._configure_gl()
            self._wait_for_full_size()
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        """Destroy the window and let GLFW go (idempotent).

        Each step runs even when an earlier one fails (a context lost with its monitor
        makes GL calls raise): the window and the GLFW session are always released. The
        first failure is re-raised afterwards unless the window was already lost.
        """
        failures: list[BaseException] = []

        def attempt(step: Callable[[], object]) -> None:
            try:
                step()
            except Exception as error:  # every step must run; the first failure is kept
                failures.append(error)

        if self._window is not None:
            glfw, window = self._glfw, self._window
            attempt(lambda: glfw.make_context_current(window))
            frame, self._frame = self._frame, None
            if frame is not None:
                attempt(frame.release)
            attempt(self.panel_pass.release)
            attempt(lambda: glfw.destroy_window(window))
            self._window = None
            self._pass_has_content = False
        if self._session is not None:
            session, self._session = self._session, None
            attempt(lambda: session.__exit__(None, None, None))
        if failures and not self._lost:
            raise TransportError(
                f"closing the window on monitor {self.monitor.name} failed: "
                f"{type(failures[0]).__name__}: {failures[0]}",
                address=self.monitor.name,
            ) from failures[0]

    # -- setup

    def _matching_glfw_monitor(self) -> Any:
        glfw, monitor = self._glfw, self.monitor
        candidates = []
        for handle in glfw.get_monitors():
            mode = glfw.get_video_mode(handle)
            mode_size = (mode.size.width, mode.size.height)
            if glfw.get_monitor_pos(handle) == (monitor.x, monitor.y) and mode_size == monitor.size:
                candidates.append(handle)
        if not candidates:
            return None
        for handle in candidates:
            name = glfw.get_monitor_name(handle) or b""
            if (name.decode(errors="replace") if isinstance(name, bytes) else name) == monitor.name:
                return handle
        return candidates[0]

    def _window_hints(self, major: int, minor: int, core: bool) -> None:
        glfw = self._glfw
        glfw.default_window_hints()
        glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, major)
        glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, minor)
        if core:
            glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
            glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)  # macOS needs it for 3.2+
        for channel in (glfw.RED_BITS, glfw.GREEN_BITS, glfw.BLUE_BITS):
            glfw.window_hint(channel, 8)
        glfw.window_hint(glfw.DEPTH_BITS, 0)
        glfw.window_hint(glfw.STENCIL_BITS, 0)
        glfw.window_hint(glfw.SAMPLES, 0)
        glfw.window_hint(glfw.SRGB_CAPABLE, False)
        glfw.window_hint(glfw.DOUBLEBUFFER, True)
        glfw.window_hint(glfw.DECORATED, False)
        glfw.window_hint(glfw.RESIZABLE, False)
        # A kiosk panel must stay up when the user clicks on another monitor.
        glfw.window_hint(glfw.AUTO_ICONIFY, False)
        glfw.window_hint(glfw.FOCUS_ON_SHOW, True)
        # Framebuffer pixels are panel pixels: no HiDPI scaling of the window.
        glfw.window_hint(glfw.SCALE_TO_MONITOR, False)
        glfw.window_hint(glfw.COCOA_RETINA_FRAMEBUFFER, True)
        glfw.window_hint(glfw.VISIBLE, False)

    def _create_window(self) -> None:
        glfw, monitor = self._glfw, self.monitor
        glfw_monitor = self._matching_glfw_monitor()
        failures: list[str] = []
        for major, minor, core in _CONTEXT_VERSIONS:
            self._window_hints(major, minor, core)
            if glfw_monitor is not None:
                mode = glfw.get_video_mode(glfw_monitor)
                glfw.window_hint(glfw.REFRESH_RATE, mode.refresh_rate)
            else:
                glfw.window_hint(glfw.FLOATING, True)
                if hasattr(glfw, "POSITION_X"):  # GLFW 3.4: placed before it is mapped
                    glfw.window_hint(glfw.POSITION_X, monitor.x)
                    glfw.window_hint(glfw.POSITION_Y, monitor.y)
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", glfw.GLFWError)
                window = glfw.create_window(
                    monitor.width, monitor.height, self.title, glfw_monitor, None
                )
            if window:
                break
            failures.append(
                f"OpenGL {major}.{minor}: "
                + ("; ".join(str(w.message) for w in caught) or "failed")
            )
        else:
            raise BackendUnavailableError("opengl", reason="no window: " + " / ".join(failures))
        self._window = window
        self.fullscreen_on_glfw_monitor = glfw_monitor is not None
        if glfw_monitor is None:
            glfw.set_window_pos(window, monitor.x, monitor.y)
        glfw.make_context_current(window)
        glfw.swap_interval(1)
        glfw.set_key_callback(window, self._on_key)
        glfw.set_window_refresh_callback(window, self._on_refresh)
        glfw.set_framebuffer_size_callback(window, self._on_resize)
        glfw.show_window(window)

    def _configure_gl(self) -> None:
        gl = _import_gl()
        # Values must reach the panel unchanged: no sRGB encode, no dither, no blending.
        for capability in (
            gl.GL_FRAMEBUFFER_SRGB,
            gl.GL_DITHER,
            gl.GL_BLEND,
            gl.GL_SCISSOR_TEST,
            gl.GL_MULTISAMPLE,
            gl.GL_DEPTH_TEST,
            gl.GL_STENCIL_TEST,
        ):
            gl.glDisable(capability)
        gl.glPixelStorei(gl.GL_UNPACK_ALIGNMENT, 1)
        self.gl_info = self._query_gl_info()
        bits = (self.gl_info.red_bits, self.gl_info.green_bits, self.gl_info.blue_bits)
        if min(bits) < 8:
            raise BackendUnavailableError(
                "opengl",
                reason=f"the window has {'/'.join(map(str, bits))} bits per channel; "
                "a panel image needs 8 (set the display to 24-bit colour)",
            )
        if max(bits) > 8:
            warnings.warn(
                f"the window has {'/'.join(map(str, bits))} bits per channel; 8-bit values "
                "are widened by the driver and may not reach the panel unchanged",
                LfdWarning,
                stacklevel=3,
            )

    def _query_gl_info(self) -> GlInfo:
        gl = _import_gl()

        def text(name: int) -> str:
            value = gl.glGetString(name)
            return value.decode(errors="replace") if isinstance(value, bytes) else str(value)

        def back_buffer(parameter: int) -> int:
            return int(
                gl.glGetFramebufferAttachmentParameteriv(
                    gl.GL_DRAW_FRAMEBUFFER, gl.GL_BACK_LEFT, parameter
                )
            )

        gl.glBindFramebuffer(gl.GL_DRAW_FRAMEBUFFER, 0)
        return GlInfo(
            vendor=text(gl.GL_VENDOR),
            renderer=text(gl.GL_RENDERER),
            version=text(gl.GL_VERSION),
            red_bits=back_buffer(gl.GL_FRAMEBUFFER_ATTACHMENT_RED_SIZE),
            green_bits=back_buffer(gl.GL_FRAMEBUFFER_ATTACHMENT_GREEN_SIZE),
            blue_bits=back_buffer(gl.GL_FRAMEBUFFER_ATTACHMENT_BLUE_SIZE),
            srgb_encoded=back_buffer(gl.GL_FRAMEBUFFER_ATTACHMENT_COLOR_ENCODING) == gl.GL_SRGB,
        )

    def framebuffer_size(self) -> tuple[int, int]:
        """``(width, height)`` of the window's framebuffer, pixels."""
        width, height = self._glfw.get_framebuffer_size(self._window)
        return (int(width), int(height))

    def _wait_for_full_size(self) -> None:
        # A window manager maps and sizes the window asynchronously; give it a moment.
        deadline = time.monotonic() + _SETTLE_TIMEOUT_S
        while self.framebuffer_size() != self.monitor.size and time.monotonic() < deadline:
            self._glfw.wait_events_timeout(_POLL_INTERVAL_S)
        if self.framebuffer_size() != self.monitor.size:
            width, height = self.framebuffer_size()
            raise TransportError(
                f"the window on monitor {self.monitor.name} has a {width}x{height} framebuffer, "
                f"not the monitor's {self.monitor.width}x{self.monitor.height}, so pixels "
                "cannot be 1:1 (display scaling on, or the window manager resized it)",
                address=self.monitor.name,
            )

    # -- callbacks

    def _on_key(self, window: Any, key: int, scancode: int, action: int, mods: int) -> None:
        if action == self._glfw.PRESS:
            self._stop = self._stop or StopReason.KEY

    def _on_refresh(self, window: Any) -> None:
        self._needs_redraw = True

    def _on_resize(self, window: Any, width: int, height: int) -> None:
        self._needs_redraw = True

    # -- presenting

    def present(self, image: NDArray[np.uint8]) -> None:
        """Upload a frame and show it (draw and swap buffers).

        Parameters
        ----------
        image
            ``(H, W, 3)`` uint8 RGB, or ``(H, W, 4)`` RGBX (uploaded as a plain copy, the
            fast path; X is not shown), row 0 at the top. Any size: it is centred unscaled
            (callers check the native size first, see :func:`check_native_size`).

        Raises
        ------
        InputError
            When ``image`` is not an ``(H, W, 3)`` or ``(H, W, 4)`` uint8 array.
        """
        frame = _as_frame(image)
        height, width = frame.shape[:2]
        self._glfw.make_context_current(self._window)
        if self._frame is None or (self._frame.width, self._frame.height) != (width, height):
            if self._frame is not None:
                self._frame.release()
            self._frame = FrameTexture(width, height)
        self._frame.upload(frame)
        self._pass_has_content = False
        self._redraw()

    def present_pass(self) -> None:
        """Show what the pass holds itself (an :class:`InterlacePass` with a quilt uploaded).

        Draws and swaps without uploading anything; redraws on expose do the same.
        """
        self._glfw.make_context_current(self._window)
        self._pass_has_content = True
        self._redraw()

    def set_pass(self, panel_pass: PanelPass) -> None:
        """Replace the pass (the old one is released); the next present draws with it."""
        if panel_pass is self.panel_pass:
            return
        if self._window is not None:
            self._glfw.make_context_current(self._window)
        old, self.panel_pass = self.panel_pass, panel_pass
        self._pass_has_content = False
        old.release()

    def make_current(self) -> None:
        """Make the window's GL context current on this thread (before GL work of a pass)."""
        self._glfw.make_context_current(self._window)

    def redraw(self) -> None:
        """Draw the current content again and swap (an expose; nothing is uploaded)."""
        self._glfw.make_context_current(self._window)
        self._redraw()

    def _draw(self) -> bool:
        if self._pass_has_content:
            self.panel_pass.draw(None, self.framebuffer_size())  # type: ignore[arg-type]
            return True
        if self._frame is None:
            return False
        self.panel_pass.draw(self._frame, self.framebuffer_size())
        return True

    def _redraw(self) -> None:
        if self._draw():
            self._glfw.swap_buffers(self._window)
            self._needs_redraw = False

    def capture(self, *, swap: bool = True, from_pass: bool = False) -> NDArray[np.uint8]:
        """Read back what the panel shows: the current content drawn, read, then swapped.

        The frame is drawn into the back buffer, read with ``glReadPixels`` (pack alignment
        1, rows flipped to top-first) and swapped, so the array is exactly the pixels of the
        next front buffer.

        Parameters
        ----------
        swap
            Swap after reading (False: read off screen, the panel keeps showing what it showed).
        from_pass
            Draw what the pass holds itself (an :class:`InterlacePass` with a new quilt),
            not the uploaded frame; it stays the content from then on.

        Returns
        -------
        NDArray[np.uint8]
            ``(height, width, 3)`` RGB of the window's framebuffer, row 0 at the top (black
            before anything was presented).
        """
        gl = _import_gl()
        self._glfw.make_context_current(self._window)
        width, height = self.framebuffer_size()
        if from_pass:
            self._pass_has_content = True
        if not self._draw():
            gl.glBindFramebuffer(gl.GL_DRAW_FRAMEBUFFER, 0)
            gl.glViewport(0, 0, width, height)
            gl.glClearColor(0.0, 0.0, 0.0, 1.0)
            gl.glClear(gl.GL_COLOR_BUFFER_BIT)
        gl.glBindFramebuffer(gl.GL_READ_FRAMEBUFFER, 0)
        gl.glReadBuffer(gl.GL_BACK)
        gl.glPixelStorei(gl.GL_PACK_ALIGNMENT, 1)
        data = gl.glReadPixels(0, 0, width, height, gl.GL_RGB, gl.GL_UNSIGNED_BYTE)
        pixels = np.frombuffer(data, dtype=np.uint8).reshape(height, width, 3)
        if swap:
            self._glfw.swap_buffers(self._window)
            self._needs_redraw = False
        return np.ascontiguousarray(pixels[::-1])

    def poll(self, timeout_s: float = 0.0) -> StopReason | None:
        """Handle window events for up to ``timeout_s`` seconds; say whether to stop.

        Sleeps in the event wait (no busy loop), redraws on an expose, and returns a
        pending key press, close request or signal (see :meth:`run`), else None. Signals
        are only caught inside :meth:`run` or :meth:`signals_caught`.
        """
        glfw = self._glfw
        if timeout_s > 0:
            glfw.wait_events_timeout(timeout_s)
        else:
            glfw.poll_events()
        if self._stop is None and glfw.window_should_close(self._window):
            self._stop = StopReason.CLOSE
        if self._needs_redraw and self._stop is None:
            self.redraw()
        return self._stop

    def clear_stop(self) -> None:
        """Forget a pending stop request (after the caller acted on it)."""
        self._stop = None
        if self._window is not None:
            self._glfw.set_window_should_close(self._window, False)

    def request_stop(self, reason: StopReason) -> None:
        """Ask the loop to stop (thread-safe: one attribute write)."""
        self._stop = self._stop or reason

    def check_monitor(self, *, every_s: float = 1.0) -> None:
        """Raise :class:`WindowLostError` when the window's monitor is gone or has moved.

        Asks RandR (a separate, short X connection) at most once per ``every_s`` seconds;
        where RandR is unavailable (Wayland, Windows, macOS) only the window itself is checked.

        Raises
        ------
        WindowLostError
            The monitor left the RandR monitor list, changed its rectangle, or the window
            was destroyed.
        """
        if self._window is None:
            raise WindowLostError("the panel window is closed", address=self.monitor.name)
        now = time.monotonic()
        if now < self._next_monitor_check:
            return
        self._next_monitor_check = now + every_s
        if self.monitor.source != "randr":
            return
        monitors = list_randr_monitors()
        if monitors is None:
            return
        wanted = (self.monitor.x, self.monitor.y, self.monitor.width, self.monitor.height)
        for monitor in monitors:
            if (
                monitor.name == self.monitor.name
                and (
                    monitor.x,
                    monitor.y,
                    monitor.width,
                    monitor.height,
                )
                == wanted
            ):
                return
        self._lost = True
        listing = ", ".join(m.describe() for m in monitors) or "none"
        raise WindowLostError(
            f"monitor {self.monitor.name} ({self.monitor.width}x{self.monitor.height}"
            f"{self.monitor.x:+d}{self.monitor.y:+d}) went away (unplugged or reconfigured; "
            f"monitors now: {listing})",
            address=self.monitor.name,
        )

    def signals_caught(self) -> _SignalScope:
        """Context manager: SIGINT/SIGTERM become stop requests (main thread only)."""
        return _SignalScope(self)

    def run(
        self, seconds: float | None = None, on_shown: Callable[[PanelWindow], None] | None = None
    ) -> StopReason:
        """Keep the window up until a key press, a close request, SIGINT/SIGTERM or a time limit.

        Parameters
        ----------
        seconds
            Time limit, seconds; None waits indefinitely.
        on_shown
            Called once, after the current frame has been drawn and swapped.

        Returns
        -------
        StopReason
        """
        glfw = self._glfw
        deadline = None if seconds is None else time.monotonic() + max(0.0, seconds)
        previous_handlers = self._install_signal_handlers()
        try:
            self._redraw()
            # A second swap makes sure the frame is on the front buffer of a
            # double-buffered window before anyone looks at the screen.
            self._redraw()
            glfw.poll_events()
            if on_shown is not None:
                on_shown(self)
            while self._stop is None:
                if glfw.window_should_close(self._window):
                    self._stop = StopReason.CLOSE
                    break
                remaining = None if deadline is None else deadline - time.monotonic()
                if remaining is not None and remaining <= 0:
                    self._stop = StopReason.TIMEOUT
                    break
                wait = _POLL_INTERVAL_S if remaining is None else min(_POLL_INTERVAL_S, remaining)
                glfw.wait_events_timeout(wait)
                if self._needs_redraw:
                    self._redraw()
            return self._stop
        finally:
            self._restore_signal_handlers(previous_handlers)
            self._stop = None

    def _install_signal_handlers(self) -> dict[int, Any]:
        # Signal handlers can only be set from the main thread; elsewhere the caller
        # owns signals and stops the window by other means.
        if threading.current_thread() is not threading.main_thread():
            return {}
        reasons = {signal.SIGINT: StopReason.SIGINT, signal.SIGTERM: StopReason.SIGTERM}

        def handler(signum: int, frame: FrameType | None) -> None:
            self._stop = self._stop or reasons[signal.Signals(signum)]

        return {signum: signal.signal(signum, handler) for signum in reasons}

    @staticmethod
    def _restore_signal_handlers(previous: dict[int, Any]) -> None:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


class _SignalScope:
    """SIGINT/SIGTERM as :class:`StopReason` requests on a window, restored on exit."""

    def __init__(self, window: PanelWindow) -> None:
        self.window = window
        self.previous: dict[int, Any] = {}

    def __enter__(self) -> PanelWindow:
        self.previous = self.window._install_signal_handlers()
        return self.window

    def __exit__(self, *exc_info: object) -> None:
        self.window._restore_signal_handlers(self.previous)


def show_image(
    image: NDArray[np.uint8],
    monitor: Monitor,
    *,
    seconds: float | None = None,
    allow_mismatch: bool = False,
    on_shown: Callable[[PanelWindow], None] | None = None,
    path: str | None = None,
) -> StopReason:
    """Show an image 1:1 on a monitor until a key, a close, SIGINT/SIGTERM or ``seconds``.

    Parameters
    ----------
    image
        ``(H, W, 3)`` uint8 RGB, row 0 at the top.
    monitor
        Where to show it (see :func:`lfd.output.screens.select_monitor`).
    seconds
        Time limit, seconds; None for no limit.
    allow_mismatch
        Show an image of another size centred and unscaled instead of refusing it.
    on_shown
        Called once the image is on screen, with the :class:`PanelWindow` (its
        :attr:`~PanelWindow.gl_info` says which renderer drew it).
    path
        The image's file, for error messages.

    Returns
    -------
    StopReason

    Raises
    ------
    InputError
        The image is not ``(H, W, 3)`` uint8, or not the monitor's size without
        ``allow_mismatch``.
    BackendUnavailableError, TransportError
        See :class:`PanelWindow`.
    """
    frame = _as_frame(image)
    height, width = frame.shape[:2]
    check_native_size((width, height), monitor, allow_mismatch=allow_mismatch, path=path)
    with PanelWindow(monitor) as window:
        window.present(frame)
        return window.run(seconds=seconds, on_shown=on_shown)
