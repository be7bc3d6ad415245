"""The window's playback additions under a real Xvfb: read-back, redraw without upload,
a pass that holds its own content, and a close that always releases the window."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from lfd.errors import TransportError
from lfd.output.screens import list_monitors, select_monitor
from lfd.output.window import FrameTexture, PanelWindow, StopReason
from tests.xvfb import XvfbServer, grab_root, start_xvfb

SIZE = (99, 61)  # odd: rows of 297 bytes test the pack alignment of the read-back


@pytest.fixture
def display(monkeypatch: pytest.MonkeyPatch) -> Iterator[XvfbServer]:
    with start_xvfb(*SIZE) as server:
        for key, value in server.env.items():
            monkeypatch.setenv(key, value)
        monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
        yield server


def noise(seed: int) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (SIZE[1], SIZE[0], 3), dtype=np.uint8)


class FillPass:
    """A pass that owns its content (a colour), as the GPU interlacer pass does."""

    def __init__(self, rgb: tuple[int, int, int], *, fail_release: bool = False) -> None:
        self.rgb, self.fail_release, self.draws = rgb, fail_release, 0

    def draw(self, frame: FrameTexture | None, target_size: tuple[int, int]) -> None:
        from OpenGL import GL

        self.draws += 1
        GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, 0)
        GL.glViewport(0, 0, *target_size)
        GL.glClearColor(*(channel / 255 for channel in self.rgb), 1.0)
        GL.glClear(GL.GL_COLOR_BUFFER_BIT)

    def release(self) -> None:
        if self.fail_release:
            raise RuntimeError("the context is gone")


def test_capture_reads_back_exactly_what_is_shown(display: XvfbServer) -> None:
    image = noise(1)
    with PanelWindow(select_monitor(list_monitors(), "0")) as window:
        blank = window.capture()
        window.present(image)
        captured = window.capture()
        off_screen = window.capture(swap=False)
        window.redraw()
        screen = grab_root(display)
    assert not blank.any()
    assert np.array_equal(captured, image) and np.array_equal(off_screen, image)
    assert np.array_equal(screen, image)


def test_a_pass_with_its_own_content_needs_no_frame(display: XvfbServer) -> None:
    fill = FillPass((10, 20, 30))
    with PanelWindow(select_monitor(list_monitors(), "0")) as window:
        window.present(noise(2))
        window.set_pass(fill)
        window.present_pass()
        draws = fill.draws
        window.redraw()
        assert fill.draws == draws + 1
        assert np.all(window.capture() == (10, 20, 30))
        assert np.all(grab_root(display) == (10, 20, 30))
        window.request_stop(StopReason.KEY)
        assert window.poll() is StopReason.KEY
        window.clear_stop()
        assert window.poll(0.01) is None
        window.check_monitor()  # the monitor is there: no error


def test_close_releases_the_window_even_when_a_release_step_fails(display: XvfbServer) -> None:
    monitor = select_monitor(list_monitors(), "0")
    window = PanelWindow(monitor, panel_pass=FillPass((1, 2, 3), fail_release=True))
    window.open()
    window.present_pass()
    with pytest.raises(TransportError, match=r"closing the window on monitor .* failed"):
        window.close()
    assert not window.is_open
    window.close()  # idempotent, nothing left to fail
    # GLFW was let go: a new window opens and shows frames.
    with PanelWindow(monitor) as again:
        again.present(noise(3))
        assert np.array_equal(grab_root(display), noise(3))


def test_a_failing_close_does_not_hide_the_error_that_ended_the_block(
    display: XvfbServer,
) -> None:
    window = PanelWindow(
        select_monitor(list_monitors(), "0"), panel_pass=FillPass((0, 0, 0), fail_release=True)
    )
    with pytest.raises(KeyError, match="the real problem"), window:
        raise KeyError("the real problem")
    assert not window.is_open
