"""Monitors: name normalising, the xrandr parser, the DRM reader on a fake sysfs, joining."""

from __future__ import annotations

import shutil
import subprocess
from collections.abc import Callable
from pathlib import Path

import pytest

from lfd.display.edid import build_edid, parse_edid
from lfd.display.matching import match_panel_monitor
from lfd.display.monitors import (
    DrmConnector,
    Geometry,
    XMode,
    XOutput,
    join_monitors,
    list_monitors,
    normalise_output_name,
    parse_xrandr,
    query_xrandr,
    read_drm_connectors,
)

# A portrait lenticular panel that scans out landscape: its EDID's native mode is
# 2048x1536 and the desktop rotates it to 1536x2048.
LKG_EDID = build_edid(
    "LKG", 0x0101, 2048, 1536, serial_number=7, display_name="LKG Portrait", serial_text="LKG-P0007"
)


def verbose_edid_lines(blob: bytes) -> str:
    """An EDID as ``xrandr --verbose`` prints it: two tabs, 16 bytes of hex per line."""
    return "".join(f"\t\t{blob[i : i + 16].hex()}\n" for i in range(0, len(blob), 16))


# What xrandr --query prints on a kiosk (modesetting driver): a 4K monitor run at 1080p,
# the panel rotated left, a disconnected port, a connected output that is off, and an
# output left of the origin, mirrored.
XRANDR_KIOSK = """\
Screen 0: minimum 320 x 200, current 3456 x 2048, maximum 16384 x 16384
HDMI-1 connected primary 1920x1080+0+0 (normal left inverted right x axis y axis) 527mm x 296mm
   3840x2160     60.00 +  30.00    29.97  
   1920x1080     60.00*   59.94    50.00  
   1280x720      60.00    50.00  
DP-1 connected 1536x2048+1920+0 left (normal left inverted right x axis y axis) 0mm x 0mm
   2048x1536     60.00*+
   1024x768      60.00  
DP-2 disconnected (normal left inverted right x axis y axis)
HDMI-2 connected (normal left inverted right x axis y axis)
   1920x1080     60.00 +
DP-3 connected 1280x1024+-1280+0 X axis (normal left inverted right x axis y axis) 338mm x 270mm
   1280x1024     60.02*+  75.02  
   1920x1080i    60.00    50.00  
   lkg-custom    59.95  
"""  # noqa: W291 - xrandr pads its mode lines with trailing spaces

# xrandr --verbose from amdgpu, which names outputs from 0 ("DisplayPort-0" is the
# kernel's DP-1), with the EDID property the join relies on.
XRANDR_VERBOSE_AMDGPU = (
    """\
Screen 0: minimum 320 x 200, current 1536 x 2048, maximum 16384 x 16384
DisplayPort-0 connected primary 1536x2048+0+0 (0x4b) left (normal left inverted right x axis y axis) 0mm x 0mm
\tIdentifier: 0x44
\tTimestamp:  32210
\tSubpixel:   unknown
\tGamma:      1.0:1.0:1.0
\tBrightness: 1.0
\tClones:    
\tCRTC:       0
\tCRTCs:      0 1 2 3
\tTransform:  1.000000 0.000000 0.000000
\t            0.000000 1.000000 0.000000
\t            0.000000 0.000000 1.000000
\t           filter: 
\tEDID: 
"""  # noqa: W291
    + verbose_edid_lines(LKG_EDID)
    + """\
\tnon-desktop: 0 
\t\tsupported: 0, 1
  2048x1536 (0x4b) 214.410MHz +HSync -VSync *current +preferred
        h: width  2048 start 2096 end 2128 total 2208 skew    0 clock  97.11KHz
        v: height 1536 start 1539 end 1544 total 1595           clock  60.88Hz
  1024x768 (0x4c) 65.000MHz -HSync -VSync
        h: width  1024 start 1048 end 1184 total 1344 skew    0 clock  48.36KHz
        v: height  768 start  771 end  777 total  806           clock  60.00Hz
HDMI-A-0 disconnected (normal left inverted right x axis y axis)
\tIdentifier: 0x45
\tTimestamp:  32210
\tSubpixel:   unknown
\tClones:    
\tCRTCs:      0 1 2 3
"""  # noqa: W291
)

# Real output of xrandr 1.5.1 against Xvfb (-screen 0 1920x1080x24).
XRANDR_XVFB = """\
Screen 0: minimum 1 x 1, current 1920 x 1080, maximum 1920 x 1080
screen connected 1920x1080+0+0 0mm x 0mm
   1920x1080      0.00* 
"""  # noqa: W291
XRANDR_XVFB_VERBOSE = """\
Screen 0: minimum 1 x 1, current 1920 x 1080, maximum 1920 x 1080
screen connected 1920x1080+0+0 (0x3a) normal (normal) 0mm x 0mm
\tIdentifier: 0x3c
\tTimestamp:  507364
\tSubpixel:   unknown
\tGamma:      1.0:1.0:1.0
\tBrightness: 0.0
\tClones:    
\tCRTC:       0
\tCRTCs:      0
\tTransform:  1.000000 0.000000 0.000000
\t            0.000000 1.000000 0.000000
\t            0.000000 0.000000 1.000000
\t           filter: 
\tnon-desktop: 0 
\t\tsupported: 0, 1
  1920x1080 (0x3a)  0.000MHz *current
        h: width  1920 start    0 end    0 total    0 skew    0 clock   0.00KHz
        v: height 1080 start    0 end    0 total    0           clock   0.00Hz
"""  # noqa: W291


# --------------------------------------------------------------------------- names


@pytest.mark.parametrize(
    ("name", "normalised"),
    [
        ("card0-HDMI-A-1", "HDMI-A-1"),
        ("HDMI-A-1", "HDMI-A-1"),
        ("HDMI-1", "HDMI-A-1"),  # modesetting
        ("HDMI1", "HDMI-A-1"),  # intel
        ("card1-DP-2", "DP-2"),
        ("DP2", "DP-2"),
        ("DisplayPort-0", "DP-0"),  # amdgpu: counts from 0, kept as given
        ("card0-eDP-1", "eDP-1"),
        ("eDP1", "eDP-1"),
        ("edp-1", "eDP-1"),
        ("card0-DVI-D-1", "DVI-D-1"),
        ("DVI-D-1", "DVI-D-1"),
        ("VGA1", "VGA-1"),
        ("LVDS-1", "LVDS-1"),
        ("HDMI-1-2", "HDMI-A-1-2"),  # modesetting, second GPU
        ("DP-1-8", "DP-1-8"),
        ("HDMI-B-1", "HDMI-B-1"),
        ("Virtual1", "Virtual-1"),
        ("card0-Writeback-1", "Writeback-1"),
        ("XWAYLAND0", "XWAYLAND-0"),
        ("screen", "screen"),  # Xvfb
        ("card2-weird", "weird"),
    ],
)
def test_normalise_output_name(name: str, normalised: str) -> None:
    assert normalise_output_name(name) == normalised


def test_x_and_drm_spellings_of_one_port_agree() -> None:
    drm = normalise_output_name("card0-HDMI-A-2")
    assert {normalise_output_name(n) for n in ("HDMI-2", "HDMI2", "HDMI-A-2")} == {drm}
    assert normalise_output_name("HDMI-2") != normalise_output_name("card0-HDMI-A-1")


# --------------------------------------------------------------------------- xrandr


def test_parse_xrandr_kiosk() -> None:
    outputs = {output.name: output for output in parse_xrandr(XRANDR_KIOSK)}
    assert list(outputs) == ["HDMI-1", "DP-1", "DP-2", "HDMI-2", "DP-3"]

    hdmi = outputs["HDMI-1"]
    assert hdmi.connected and hdmi.primary
    assert hdmi.geometry == Geometry(0, 0, 1920, 1080)
    assert hdmi.rotation == "normal" and hdmi.reflection is None
    assert hdmi.physical_size_mm == (527, 296)
    assert hdmi.preferred_mode == XMode("3840x2160", 3840, 2160, 60.0, False, True)
    assert hdmi.current_mode == XMode("1920x1080", 1920, 1080, 60.0, True, False)
    assert [(m.width, m.height, m.refresh_hz) for m in hdmi.modes] == [
        (3840, 2160, 60.0),
        (3840, 2160, 30.0),
        (3840, 2160, 29.97),
        (1920, 1080, 60.0),
        (1920, 1080, 59.94),
        (1920, 1080, 50.0),
        (1280, 720, 60.0),
        (1280, 720, 50.0),
    ]
    assert hdmi.edid is None  # not --verbose

    panel = outputs["DP-1"]
    assert not panel.primary
    assert panel.geometry == Geometry(1920, 0, 1536, 2048)
    assert panel.rotation == "left"
    assert panel.physical_size_mm is None
    assert (
        panel.current_mode
        == panel.preferred_mode
        == XMode("2048x1536", 2048, 1536, 60.0, True, True)
    )

    unplugged = outputs["DP-2"]
    assert unplugged.connection == "disconnected" and not unplugged.connected
    assert unplugged.geometry is None and unplugged.modes == ()

    off = outputs["HDMI-2"]
    assert off.connected and off.geometry is None and off.current_mode is None
    assert off.preferred_mode is not None and off.preferred_mode.width == 1920

    left = outputs["DP-3"]
    assert left.geometry == Geometry(-1280, 0, 1280, 1024)
    assert left.reflection == "X axis" and left.rotation == "normal"
    # The interlaced mode keeps its name; the custom-named mode says no size and is skipped.
    assert [m.name for m in left.modes] == ["1280x1024", "1280x1024", "1920x1080i", "1920x1080i"]


def test_parse_xrandr_verbose_reads_modes_and_edid() -> None:
    outputs = parse_xrandr(XRANDR_VERBOSE_AMDGPU)
    assert [o.name for o in outputs] == ["DisplayPort-0", "HDMI-A-0"]
    panel, hdmi = outputs
    assert panel.primary and panel.rotation == "left"
    assert panel.geometry == Geometry(0, 0, 1536, 2048)
    assert panel.modes == (
        XMode("2048x1536", 2048, 1536, 60.88, True, True),
        XMode("1024x768", 1024, 768, 60.0, False, False),
    )
    assert panel.edid is not None and panel.edid.raw == LKG_EDID
    assert panel.edid.display_name == "LKG Portrait"
    assert hdmi.connection == "disconnected" and hdmi.edid is None and hdmi.modes == ()


@pytest.mark.parametrize("text", [XRANDR_XVFB, XRANDR_XVFB_VERBOSE])
def test_parse_xrandr_xvfb(text: str) -> None:
    (output,) = parse_xrandr(text)
    assert output.name == "screen" and output.connected
    assert output.geometry == Geometry(0, 0, 1920, 1080)
    assert output.physical_size_mm is None
    # Xvfb reports a 0 Hz refresh: unknown, not zero.
    assert output.modes == (XMode("1920x1080", 1920, 1080, None, True, False),)


def test_parse_xrandr_screens_and_noise() -> None:
    text = (
        "garbage before any screen\n"
        "Screen 0: minimum 8 x 8, current 800 x 600, maximum 800 x 600\n"
        "VGA-0 connected 800x600+0+0 0mm x 0mm\n"
        "   800x600       60.32*+\n"
        "   this is not a mode line\n"
        "Screen 1: minimum 8 x 8, current 640 x 480, maximum 640 x 480\n"
        "VGA-1 unknown connection 640x480+0+0 0mm x 0mm\n"
        "   640x480       59.94*\n"
    )
    first, second = parse_xrandr(text)
    assert (first.name, first.screen, len(first.modes)) == ("VGA-0", 0, 1)
    assert (second.name, second.screen, second.connection) == ("VGA-1", 1, "unknown connection")
    assert not second.connected


def test_parse_xrandr_drops_a_broken_edid_property() -> None:
    text = XRANDR_VERBOSE_AMDGPU.replace(LKG_EDID[:16].hex(), "00" * 16)
    (panel, _) = parse_xrandr(text)
    assert panel.edid is None and panel.geometry == Geometry(0, 0, 1536, 2048)


def test_parse_xrandr_of_nothing() -> None:
    assert parse_xrandr("") == []


# --------------------------------------------------------------------------- DRM sysfs


def add_connector(
    root: Path,
    name: str,
    *,
    status: str | None = "connected",
    enabled: str | None = "enabled",
    edid: bytes | None = b"",
    modes: tuple[str, ...] = (),
) -> Path:
    """One ``card<N>-<connector>`` directory as the kernel lays it out."""
    folder = root / name
    folder.mkdir(parents=True)
    if status is not None:
        (folder / "status").write_text(status + "\n")
    if enabled is not None:
        (folder / "enabled").write_text(enabled + "\n")
    if edid is not None:
        (folder / "edid").write_bytes(edid)
    (folder / "modes").write_text("".join(f"{mode}\n" for mode in modes))
    return folder


@pytest.fixture
def kiosk_sysfs(tmp_path: Path, read_real_edid: Callable[[str], bytes]) -> Path:
    """A fake /sys/class/drm: a real Dell 4K on HDMI, the panel on DP-1, and noise."""
    root = tmp_path / "drm"
    add_connector(
        root,
        "card0-HDMI-A-1",
        edid=read_real_edid("dell-p2415q-hdmi2.0"),
        modes=("3840x2160", "3840x2160", "1920x1080", "1920x1080i"),
    )
    # In sysfs the connector entries are symlinks into /sys/devices.
    device = add_connector(
        tmp_path / "devices", "card0-DP-1", edid=LKG_EDID, modes=("2048x1536", "1024x768")
    )
    (root / "card0-DP-1").symlink_to(device)
    add_connector(root, "card0-DP-2", status="disconnected", enabled="disabled")
    add_connector(root, "card1-eDP-1", edid=b"\x00\xff\xff\xff\x00garbage" * 20)
    add_connector(root, "card1-Writeback-1", status="unknown", enabled=None, edid=None)
    # Entries that are not connectors.
    (root / "card0").mkdir()
    (root / "renderD128").mkdir()
    (root / "version").write_text("drm 1.1.0 20060810\n")
    (root / "card9-Stray-1").write_text("a file, not a connector folder")
    return root


def test_read_drm_connectors(kiosk_sysfs: Path, read_real_edid: Callable[[str], bytes]) -> None:
    connectors = read_drm_connectors(kiosk_sysfs)
    assert [c.name for c in connectors] == [
        "card0-DP-1",
        "card0-DP-2",
        "card0-HDMI-A-1",
        "card1-Writeback-1",
        "card1-eDP-1",
    ]
    by_name = {c.name: c for c in connectors}

    dell = by_name["card0-HDMI-A-1"]
    assert (dell.card, dell.connector, dell.status, dell.enabled) == (
        "card0",
        "HDMI-A-1",
        "connected",
        True,
    )
    assert dell.connected
    assert dell.modes == ((3840, 2160), (1920, 1080))
    assert dell.edid == parse_edid(read_real_edid("dell-p2415q-hdmi2.0"))
    assert dell.edid_problem is None

    panel = by_name["card0-DP-1"]
    assert panel.edid is not None and panel.edid.display_name == "LKG Portrait"
    assert panel.modes == ((2048, 1536), (1024, 768))

    unplugged = by_name["card0-DP-2"]
    assert not unplugged.connected and unplugged.enabled is False
    assert unplugged.edid is None and unplugged.edid_problem is None and unplugged.modes == ()

    broken = by_name["card1-eDP-1"]
    assert broken.edid is None
    assert broken.edid_problem is not None and broken.edid_problem.startswith("not an EDID")

    writeback = by_name["card1-Writeback-1"]
    assert writeback.status == "unknown" and writeback.enabled is None and writeback.edid is None


def test_read_drm_connectors_of_a_missing_tree(tmp_path: Path) -> None:
    assert read_drm_connectors(tmp_path / "nothing") == []


def test_read_drm_connectors_with_unreadable_files(tmp_path: Path) -> None:
    (tmp_path / "card0-DP-1").mkdir()  # no files at all
    (connector,) = read_drm_connectors(tmp_path)
    assert (connector.status, connector.enabled, connector.modes, connector.edid) == (
        None,
        None,
        (),
        None,
    )
    assert not connector.connected


def test_connectors_sort_naturally(tmp_path: Path) -> None:
    for name in ("card10-DP-1", "card2-DP-10", "card2-DP-2"):
        add_connector(tmp_path, name)
    assert [c.name for c in read_drm_connectors(tmp_path)] == [
        "card2-DP-2",
        "card2-DP-10",
        "card10-DP-1",
    ]


# --------------------------------------------------------------------------- joining


def test_join_by_name(kiosk_sysfs: Path) -> None:
    monitors = join_monitors(read_drm_connectors(kiosk_sysfs), parse_xrandr(XRANDR_KIOSK))
    by_name = {m.name: m for m in monitors}
    # Connectors first, then the X outputs nothing joined (HDMI-2 and DP-3 have no connector
    # in this tree).
    assert [m.name for m in monitors] == [
        "DP-1",
        "DP-2",
        "HDMI-A-1",
        "Writeback-1",
        "eDP-1",
        "HDMI-2",
        "DP-3",
    ]
    panel = by_name["DP-1"]
    assert panel.x_output is not None and panel.x_output.name == "DP-1"
    assert panel.geometry == Geometry(1920, 0, 1536, 2048) and panel.geometry_note is None
    assert panel.edid is not None and panel.edid.display_name == "LKG Portrait"
    dell = by_name["HDMI-A-1"]
    assert dell.x_output is not None and dell.x_output.name == "HDMI-1" and dell.primary
    assert by_name["DP-2"].x_output is not None  # disconnected, but the names agree
    assert by_name["DP-2"].geometry_note == "the X output is off (no mode set)"
    assert by_name["eDP-1"].geometry_note == "no X output matches this connector (by EDID or name)"
    assert by_name["HDMI-2"].connector is None and by_name["HDMI-2"].connected


def test_join_by_edid_when_names_differ(kiosk_sysfs: Path) -> None:
    monitors = join_monitors(read_drm_connectors(kiosk_sysfs), parse_xrandr(XRANDR_VERBOSE_AMDGPU))
    by_name = {m.name: m for m in monitors}
    panel = by_name["DP-1"]
    assert panel.x_output is not None and panel.x_output.name == "DisplayPort-0"
    assert panel.geometry == Geometry(0, 0, 1536, 2048)
    # amdgpu's HDMI-A-0 is not the kernel's HDMI-A-1: no EDID to prove it, names differ.
    assert by_name["HDMI-A-1"].x_output is None
    assert "HDMI-A-0" in by_name


def test_join_falls_back_to_names_for_identical_edids() -> None:
    # Two identical panels with no serial: the EDID cannot tell them apart, names can.
    twin = parse_edid(build_edid("LKG", 1, 2048, 1536, display_name="LKG Portrait"))
    connectors = [
        DrmConnector(f"card0-DP-{n}", "card0", f"DP-{n}", "connected", True, (), twin)
        for n in (1, 2)
    ]
    outputs = [
        XOutput(
            f"DP-{n}",
            "connected",
            False,
            Geometry(1536 * n, 0, 1536, 2048),
            "left",
            None,
            None,
            (),
            twin,
        )
        for n in (2, 1)
    ]
    monitors = join_monitors(connectors, outputs)
    assert [(m.name, m.x_output.name if m.x_output else None) for m in monitors] == [
        ("DP-1", "DP-1"),
        ("DP-2", "DP-2"),
    ]


def test_join_without_x(kiosk_sysfs: Path) -> None:
    monitors = join_monitors(read_drm_connectors(kiosk_sysfs), [], geometry_note="no X here")
    assert all(m.x_output is None and m.geometry_note == "no X here" for m in monitors)
    monitors = join_monitors(read_drm_connectors(kiosk_sysfs), [])
    assert monitors[0].geometry_note == "no X outputs were reported"


def test_monitor_resolutions(kiosk_sysfs: Path) -> None:
    monitors = join_monitors(read_drm_connectors(kiosk_sysfs), parse_xrandr(XRANDR_KIOSK))
    dell = next(m for m in monitors if m.name == "HDMI-A-1")
    assert dell.preferred_resolutions == ((3840, 2160),)
    assert set(dell.mode_resolutions) >= {(3840, 2160), (1920, 1080), (1280, 720), (2560, 1440)}


# --------------------------------------------------------------------------- list_monitors


def test_list_monitors_with_x(kiosk_sysfs: Path) -> None:
    asked: list[str] = []

    def fake_xrandr(display: str) -> str:
        asked.append(display)
        return XRANDR_KIOSK

    monitors = list_monitors(kiosk_sysfs, ":3", run_xrandr=fake_xrandr)
    assert asked == [":3"]
    panel = next(m for m in monitors if m.name == "DP-1")
    assert panel.geometry == Geometry(1920, 0, 1536, 2048)


def test_list_monitors_reads_display_from_the_environment(
    kiosk_sysfs: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("DISPLAY", ":7")
    asked: list[str] = []
    list_monitors(kiosk_sysfs, run_xrandr=lambda display: asked.append(display) or "")
    assert asked == [":7"]


@pytest.mark.parametrize(
    ("environment", "note"),
    [
        (
            {"WAYLAND_DISPLAY": "wayland-0"},
            "Wayland session without an X display: output geometry is unknown "
            "(lfd reads geometry from X11 only)",
        ),
        ({}, "no X display (DISPLAY is not set): output geometry is unknown"),
    ],
)
def test_list_monitors_without_x(
    kiosk_sysfs: Path,
    monkeypatch: pytest.MonkeyPatch,
    environment: dict[str, str],
    note: str,
) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    for key, value in environment.items():
        monkeypatch.setenv(key, value)

    def must_not_run(display: str) -> str:
        raise AssertionError("xrandr must not run without an X display")

    monitors = list_monitors(kiosk_sysfs, run_xrandr=must_not_run)
    assert len(monitors) == 5
    assert all(m.geometry is None and m.geometry_note == note for m in monitors)
    # The EDIDs still come through: matching works on them alone.
    panel = next(m for m in monitors if m.name == "DP-1")
    assert panel.edid is not None and panel.edid.display_name == "LKG Portrait"


def test_list_monitors_empty_display_skips_x(kiosk_sysfs: Path) -> None:
    def must_not_run(display: str) -> str:
        raise AssertionError("xrandr must not run for x_display=''")

    monitors = list_monitors(kiosk_sysfs, "", run_xrandr=must_not_run)
    assert len(monitors) == 5 and all(m.geometry is None for m in monitors)


def _raise(error: BaseException) -> Callable[[str], str]:
    def run(display: str) -> str:
        raise error

    return run


@pytest.mark.parametrize(
    ("error", "note"),
    [
        (FileNotFoundError("xrandr"), "xrandr is not installed (Debian: x11-xserver-utils)"),
        (
            subprocess.CalledProcessError(1, ["xrandr"], stderr="Can't open display :9\n"),
            "xrandr failed on display ':9': Can't open display :9",
        ),
        (
            subprocess.CalledProcessError(3, ["xrandr"]),
            "xrandr failed on display ':9': exit status 3",
        ),
        (subprocess.TimeoutExpired(["xrandr"], 5.0), "xrandr did not answer on display ':9'"),
        (PermissionError("denied"), "xrandr could not run: denied"),
    ],
)
def test_list_monitors_survives_xrandr_failures(
    kiosk_sysfs: Path, error: BaseException, note: str
) -> None:
    monitors = list_monitors(kiosk_sysfs, ":9", run_xrandr=_raise(error))
    assert len(monitors) == 5
    assert all(m.geometry is None for m in monitors)
    assert all(m.geometry_note is not None and m.geometry_note.startswith(note) for m in monitors)


def test_list_monitors_with_nothing(tmp_path: Path) -> None:
    assert list_monitors(tmp_path, ":9", run_xrandr=lambda display: "") == []


# --------------------------------------------------------------------------- live X


def test_query_xrandr_live_under_xvfb(xvfb_display: str) -> None:
    outputs = parse_xrandr(query_xrandr(xvfb_display))
    assert [o.name for o in outputs] == ["screen"]
    assert outputs[0].geometry == Geometry(0, 0, 1536, 2048)
    assert outputs[0].current_mode is not None
    assert (outputs[0].current_mode.width, outputs[0].current_mode.height) == (1536, 2048)


def test_list_monitors_live_under_xvfb(xvfb_display: str, tmp_path: Path) -> None:
    monitors = list_monitors(tmp_path, xvfb_display)
    assert [m.name for m in monitors] == ["screen"]
    (screen,) = monitors
    assert screen.connector is None and screen.connected
    assert screen.geometry == Geometry(0, 0, 1536, 2048) and screen.geometry_note is None
    # Xvfb has no EDID; the only evidence for a 1536x2048 panel is the mode X has set.
    match = match_panel_monitor(1536, 2048, monitors=monitors)
    assert match is not None and match.monitor is screen
    assert match.reasons == ("X has set mode 1536x2048, the panel's size",)


def test_list_monitors_live_with_no_server(tmp_path: Path) -> None:
    if shutil.which("xrandr") is None:
        pytest.skip("xrandr is not installed (Debian: x11-xserver-utils)")
    add_connector(tmp_path, "card0-DP-1", edid=LKG_EDID)
    (monitor,) = list_monitors(tmp_path, ":65000")
    assert monitor.geometry is None
    assert monitor.geometry_note == "xrandr failed on display ':65000': Can't open display :65000"
