"""The presenter under a real Xvfb: pixel-exact frames, GL state, stop conditions, passes."""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np
import pytest
from numpy.typing import NDArray

from lfd.errors import InputError
from lfd.output.screens import Monitor, list_monitors, select_monitor
from lfd.output.window import (
    FrameTexture,
    PanelWindow,
    StopReason,
    centred_copy,
    check_native_size,
    show_image,
)
from tests.xvfb import XvfbServer, grab_root, press_key, start_xvfb

#: Odd width on purpose: rows of 3·1001 bytes are not 4-byte aligned, so a texture upload
#: with OpenGL's default GL_UNPACK_ALIGNMENT of 4 would shear the image.
ODD_SIZE = (1001, 703)


@pytest.fixture
def odd_display(monkeypatch: pytest.MonkeyPatch) -> Iterator[XvfbServer]:
    with start_xvfb(*ODD_SIZE) as server:
        for key, value in server.env.items():
            monkeypatch.setenv(key, value)
        monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
        yield server


def noise(width: int, height: int, seed: int = 0) -> NDArray[np.uint8]:
    return np.random.default_rng(seed).integers(0, 256, (height, width, 3), dtype=np.uint8)


def only_monitor() -> Monitor:
    return select_monitor(list_monitors(), "0")


# --------------------------------------------------------------------------- geometry


@pytest.mark.parametrize(
    ("source", "target", "expected"),
    [
        ((1536, 2048), (1536, 2048), ((0, 0, 1536, 2048), (0, 0, 1536, 2048))),
        ((4, 2), (8, 8), ((0, 0, 4, 2), (2, 3, 4, 2))),
        ((10, 10), (4, 6), ((3, 2, 4, 6), (0, 0, 4, 6))),
        ((5, 3), (8, 2), ((0, 0, 5, 2), (1, 0, 5, 2))),  # wider target, shorter: mixed
        ((3, 3), (4, 4), ((0, 0, 3, 3), (0, 0, 3, 3))),  # odd border goes right/bottom
    ],
)
def test_centred_copy(
    source: tuple[int, int], target: tuple[int, int], expected: tuple[tuple[int, ...], ...]
) -> None:
    assert centred_copy(source, target) == expected


def test_check_native_size() -> None:
    monitor = Monitor(1, "PORTRAIT", 2048, 0, 1536, 2048)
    check_native_size((1536, 2048), monitor)
    check_native_size((640, 480), monitor, allow_mismatch=True)
    with pytest.raises(InputError) as caught:
        check_native_size((2048, 1536), monitor, path="q.png")
    assert str(caught.value) == (
        "q.png: image is 2048x1536 but monitor PORTRAIT is 1536x2048: a panel image must be "
        "the panel's native resolution (use --allow-mismatch to show it centred and unscaled)"
    )


# --------------------------------------------------------------------------- on screen


@pytest.mark.slow
def test_full_screen_window_shows_frame_byte_exact(odd_display: XvfbServer) -> None:
    from OpenGL import GL

    image = noise(*ODD_SIZE, seed=11)
    seen: dict[str, object] = {}

    def inspect(window: PanelWindow) -> None:
        seen["screen"] = grab_root(odd_display)
        seen["info"] = window.gl_info
        seen["fullscreen"] = window.fullscreen_on_glfw_monitor
        seen["framebuffer"] = window.framebuffer_size()
        seen["dither"] = GL.glIsEnabled(GL.GL_DITHER)
        seen["srgb"] = GL.glIsEnabled(GL.GL_FRAMEBUFFER_SRGB)
        seen["alignment"] = GL.glGetIntegerv(GL.GL_UNPACK_ALIGNMENT)

    reason = show_image(image, only_monitor(), seconds=0, on_shown=inspect)

    assert reason is StopReason.TIMEOUT
    info = seen["info"]
    assert info is not None and info.is_software, info
    assert "llvmpipe" in info.renderer
    assert (info.red_bits, info.green_bits, info.blue_bits) == (8, 8, 8)
    assert not seen["dither"] and not seen["srgb"]
    assert int(seen["alignment"]) == 1
    # GLFW lists Xvfb's single output, so this is GLFW's own full-screen path.
    assert seen["fullscreen"] is True
    assert seen["framebuffer"] == ODD_SIZE
    assert np.array_equal(seen["screen"], image)


@pytest.mark.slow
def test_a_key_press_stops_it(odd_display: XvfbServer) -> None:
    started = time.monotonic()
    reason = show_image(
        noise(*ODD_SIZE, seed=12),
        only_monitor(),
        seconds=60,
        on_shown=lambda window: press_key(odd_display),
    )
    assert reason is StopReason.KEY
    assert time.monotonic() - started < 30


@pytest.mark.slow
def test_frames_can_be_replaced_and_windows_reopened(odd_display: XvfbServer) -> None:
    monitor = only_monitor()
    first, second = noise(*ODD_SIZE, seed=13), noise(*ODD_SIZE, seed=14)
    with PanelWindow(monitor) as window:
        window.present(first)
        assert np.array_equal(grab_root(odd_display), first)
        window.present(second)
        assert np.array_equal(grab_root(odd_display), second)
        # A smaller frame gets a new texture and is centred on black.
        window.present(noise(3, 2, seed=15))
        screen = grab_root(odd_display)
        assert np.array_equal(screen[350:352, 499:502], noise(3, 2, seed=15))
        assert np.count_nonzero(screen) == np.count_nonzero(noise(3, 2, seed=15))
        with pytest.raises(InputError, match=r"\(H, W, 3\) uint8"):
            window.present(first.astype(np.uint16))
    assert not window.is_open
    window.close()  # idempotent
    with PanelWindow(monitor) as again:
        again.present(first)
        assert np.array_equal(grab_root(odd_display), first)


class SolidColourPass:
    """A stand-in for the future interlacing shader pass: ignores the frame, fills a colour."""

    def __init__(self, rgb: tuple[int, int, int]) -> None:
        self.rgb = rgb
        self.released = False

    def draw(self, frame: FrameTexture, target_size: tuple[int, int]) -> None:
        from OpenGL import GL

        GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, 0)
        GL.glViewport(0, 0, *target_size)
        GL.glClearColor(*(channel / 255 for channel in self.rgb), 1.0)
        GL.glClear(GL.GL_COLOR_BUFFER_BIT)

    def release(self) -> None:
        self.released = True


@pytest.mark.slow
def test_a_panel_pass_replaces_the_blit(odd_display: XvfbServer) -> None:
    colour_pass = SolidColourPass((12, 200, 77))
    with PanelWindow(only_monitor(), panel_pass=colour_pass) as window:
        window.present(noise(*ODD_SIZE))
        screen = grab_root(odd_display)
    assert colour_pass.released
    assert np.all(screen == np.array([12, 200, 77], dtype=np.uint8))
