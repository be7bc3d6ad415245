"""Monitor enumeration (RandR 1.5 and GLFW, under a real Xvfb) and ``--display`` selection."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from lfd.errors import BackendUnavailableError, DeviceNotFoundError
from lfd.output.screens import (
    Monitor,
    glfw_session,
    list_glfw_monitors,
    list_monitors,
    list_randr_monitors,
    require_graphical_session,
    select_monitor,
)
from tests.xvfb import VirtualMonitor, XvfbServer, start_xvfb

LEFT = Monitor(0, "LEFT", 0, 0, 2048, 1536, source="randr")
PORTRAIT = Monitor(1, "PORTRAIT", 2048, 0, 1536, 2048, source="randr")
ALSO_PORTRAIT = Monitor(2, "DP-2", 3584, 0, 1536, 2048, source="randr")


@pytest.fixture
def two_monitor_display(monkeypatch: pytest.MonkeyPatch) -> Iterator[XvfbServer]:
    monitors = (
        VirtualMonitor("LEFT", 0, 0, 2048, 1536),
        VirtualMonitor("PORTRAIT", 2048, 0, 1536, 2048),
    )
    with start_xvfb(3584, 2048, monitors=monitors) as server:
        for key, value in server.env.items():
            monkeypatch.setenv(key, value)
        monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
        yield server


# --------------------------------------------------------------------------- selection


def test_describe_uses_x_geometry_syntax() -> None:
    assert PORTRAIT.describe() == "1 PORTRAIT 1536x2048+2048+0"
    primary = Monitor(0, "eDP-1", -1920, 0, 1920, 1080, primary=True)
    assert primary.describe() == "0 eDP-1 1920x1080-1920+0 (primary)"
    assert PORTRAIT.size == (1536, 2048)


def test_auto_picks_the_only_monitor_of_the_image_size() -> None:
    assert select_monitor([LEFT, PORTRAIT], "auto", image_size=(1536, 2048)) is PORTRAIT
    assert select_monitor([LEFT, PORTRAIT], "auto", image_size=(2048, 1536)) is LEFT


def test_auto_refuses_when_several_monitors_have_the_image_size() -> None:
    with pytest.raises(DeviceNotFoundError) as caught:
        select_monitor([LEFT, PORTRAIT, ALSO_PORTRAIT], "auto", image_size=(1536, 2048))
    message = str(caught.value)
    assert "2 monitors have the image's size 1536x2048" in message
    assert "2 DP-2 1536x2048+3584+0" in message
    assert caught.value.address == "auto"


def test_auto_refuses_when_no_monitor_has_the_image_size() -> None:
    with pytest.raises(DeviceNotFoundError, match="no monitor has the image's size 100x100"):
        select_monitor([LEFT, PORTRAIT], "auto", image_size=(100, 100))
    with pytest.raises(DeviceNotFoundError, match="needs the image size"):
        select_monitor([LEFT, PORTRAIT], "auto")


def test_name_exact_then_case_insensitive_then_index() -> None:
    monitors = [LEFT, PORTRAIT, ALSO_PORTRAIT]
    assert select_monitor(monitors, "PORTRAIT") is PORTRAIT
    assert select_monitor(monitors, "portrait") is PORTRAIT
    assert select_monitor(monitors, "dp-2") is ALSO_PORTRAIT
    assert select_monitor(monitors, "0") is LEFT
    assert select_monitor(monitors, "2") is ALSO_PORTRAIT
    # A monitor literally named "1" wins over index 1.
    named_one = Monitor(0, "1", 0, 0, 10, 10)
    assert select_monitor([named_one, PORTRAIT], "1") is named_one


def test_unknown_name_or_index_lists_the_monitors() -> None:
    for display in ("HDMI-1", "3", "-1"):
        with pytest.raises(DeviceNotFoundError) as caught:
            select_monitor([LEFT, PORTRAIT], display)
        assert f"no monitor matches --display '{display}'" in str(caught.value)
        assert "0 LEFT 2048x1536+0+0; 1 PORTRAIT 1536x2048+2048+0" in str(caught.value)
    with pytest.raises(DeviceNotFoundError, match="no monitors found"):
        select_monitor([], "auto", image_size=(1, 1))


def test_no_display_environment_is_a_one_line_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    with pytest.raises(
        BackendUnavailableError, match="neither DISPLAY nor WAYLAND_DISPLAY"
    ) as caught:
        require_graphical_session()
    assert "\n" not in str(caught.value)
    assert list_randr_monitors() is None
    with pytest.raises(BackendUnavailableError):
        list_monitors()
    monkeypatch.setenv("WAYLAND_DISPLAY", "wayland-0")
    require_graphical_session()  # a Wayland session is enough


# --------------------------------------------------------------------------- under Xvfb


def test_randr_lists_the_virtual_monitors(two_monitor_display: XvfbServer) -> None:
    monitors = list_randr_monitors()
    assert monitors is not None
    assert [(m.index, m.name, m.x, m.y, m.width, m.height, m.source) for m in monitors] == [
        (0, "LEFT", 0, 0, 2048, 1536, "randr"),
        (1, "PORTRAIT", 2048, 0, 1536, 2048, "randr"),
    ]
    assert list_monitors() == monitors
    assert list_randr_monitors(two_monitor_display.display) == monitors


def test_glfw_sees_only_the_output_not_the_virtual_monitors(
    two_monitor_display: XvfbServer,
) -> None:
    # Why lfd asks RandR itself: GLFW lists outputs, and Xvfb has one the size of the screen.
    monitors = list_glfw_monitors()
    assert [(m.name, m.x, m.y, m.width, m.height, m.primary) for m in monitors] == [
        ("screen", 0, 0, 3584, 2048, True)
    ]


def test_glfw_session_nests_and_initialises_once(two_monitor_display: XvfbServer) -> None:
    with glfw_session() as glfw:
        with glfw_session() as same:
            assert same is glfw
        # Still initialised after the inner block ends: monitors are still there.
        assert glfw.get_monitors()
    # Terminated after the outer block: GLFW functions now report "not initialized".
    with pytest.warns(glfw.GLFWError, match="not initialized"):
        glfw.get_monitors()
