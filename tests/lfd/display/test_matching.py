"""Matching the panel to a monitor: real EDIDs of ordinary monitors plus made-up LKG ones."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from lfd.display.edid import build_edid, parse_edid
from lfd.display.matching import (
    CURRENT_MODE_WEIGHT,
    LISTED_MODE_WEIGHT,
    NAME_WEIGHT,
    NATIVE_RESOLUTION_WEIGHT,
    SERIAL_WEIGHT,
    match_panel_monitor,
)
from lfd.display.monitors import DrmConnector, Geometry, Monitor, XMode, XOutput
from lfd.errors import InputError

LKG_HINTS = ("LKG", "Looking Glass")


def drm_monitor(
    connector: str, edid_blob: bytes | None, *, status: str = "connected", card: str = "card0"
) -> Monitor:
    """A monitor seen only through the kernel (no X), with an EDID."""
    edid = parse_edid(edid_blob) if edid_blob is not None else None
    drm = DrmConnector(f"{card}-{connector}", card, connector, status, True, (), edid)
    return Monitor(connector, drm, None)


def x_monitor(
    name: str, *, modes: tuple[XMode, ...], geometry: Geometry | None, rotation: str = "normal"
) -> Monitor:
    """A monitor seen only through X (no EDID), as under Xvfb or a driver without sysfs."""
    output = XOutput(name, "connected", False, geometry, rotation, None, None, modes, None)
    return Monitor(name, None, output)


@pytest.fixture
def office_monitors(read_real_edid: Callable[[str], bytes]) -> list[Monitor]:
    """Ordinary monitors from real EDIDs: two 4K (Dell, LG), a 1080p TV, a 5K tile."""
    return [
        drm_monitor("HDMI-A-1", read_real_edid("dell-p2415q-hdmi2.0")),
        drm_monitor("DP-2", read_real_edid("lg-32ud99-w-dp")),
        drm_monitor("HDMI-A-2", read_real_edid("samsung-ue40d8000yu-hmdi")),
        drm_monitor("DP-3", read_real_edid("lg-ultrafine-5k-v2-thunderbolt-dp2-tile1")),
    ]


def test_portrait_panel_among_real_monitors(office_monitors: list[Monitor]) -> None:
    panel = drm_monitor("DP-1", build_edid("LKG", 0x0101, 1536, 2048, display_name="LKG Portrait"))
    match = match_panel_monitor(
        1536, 2048, name_hints=LKG_HINTS, monitors=[*office_monitors, panel]
    )
    assert match is not None and not match.ambiguous
    assert match.monitor is panel
    assert match.reasons == (
        "native mode 1536x2048 is the panel's",
        "EDID name 'LKG Portrait' contains 'LKG'",
    )
    assert match.confidence == 1.0  # all evidence asked for, and no other monitor scored
    assert [c.monitor for c in match.candidates] == [panel]
    assert match.tied == (panel,)


def test_rotated_portrait_panel_is_recognised(office_monitors: list[Monitor]) -> None:
    # The panel scans out landscape (EDID native 2048x1536); the profile says 1536x2048.
    panel = drm_monitor("DP-1", build_edid("LKG", 0x0101, 2048, 1536))
    match = match_panel_monitor(1536, 2048, monitors=[*office_monitors, panel])
    assert match is not None and match.monitor is panel
    assert match.reasons == ("native mode 2048x1536 (rotated) is the panel's",)


def test_4k_panel_among_4k_monitors_needs_the_name(office_monitors: list[Monitor]) -> None:
    # A 16" Looking Glass is 3840x2160, like the real Dell P2415Q and LG 32UD99 here.
    panel = drm_monitor("DP-1", build_edid("LKG", 0x0202, 3840, 2160, display_name="LKG 16"))
    monitors = [*office_monitors, panel]

    by_resolution = match_panel_monitor(3840, 2160, monitors=monitors)
    assert by_resolution is not None and by_resolution.ambiguous
    assert by_resolution.monitor is None and by_resolution.confidence == 0.0
    assert [m.name for m in by_resolution.tied] == ["HDMI-A-1", "DP-2", "DP-1"]
    assert by_resolution.reasons == ("ambiguous: HDMI-A-1, DP-2, DP-1 score the same (2)",)

    by_name = match_panel_monitor(3840, 2160, name_hints=LKG_HINTS, monitors=monitors)
    assert by_name is not None and not by_name.ambiguous and by_name.monitor is panel
    # best 4 of 4 attainable; runner-up (a real 4K monitor) scores 2: 1 * (1 - 0.5 * 2/4).
    assert by_name.confidence == pytest.approx(0.75)
    assert [c.score for c in by_name.candidates] == [4.0, 2.0, 2.0]


def test_identical_panels_are_ambiguous_until_the_serial_decides() -> None:
    def unit(serial_text: str) -> bytes:
        return build_edid(
            "LKG", 0x0101, 1536, 2048, display_name="LKG Portrait", serial_text=serial_text
        )

    first = drm_monitor("DP-1", unit("LKG-P0001"))
    second = drm_monitor("DP-2", unit("LKG-P0002"))

    without_serial = match_panel_monitor(1536, 2048, name_hints=LKG_HINTS, monitors=[first, second])
    assert without_serial is not None and without_serial.ambiguous
    assert without_serial.monitor is None and without_serial.tied == (first, second)

    with_serial = match_panel_monitor(
        1536, 2048, name_hints=LKG_HINTS, serial=" lkg-p0002 ", monitors=[first, second]
    )
    assert with_serial is not None and with_serial.monitor is second
    assert with_serial.reasons[-1] == "EDID serial string 'LKG-P0002' equals the panel serial"
    best = NATIVE_RESOLUTION_WEIGHT + NAME_WEIGHT + SERIAL_WEIGHT
    runner_up = NATIVE_RESOLUTION_WEIGHT + NAME_WEIGHT
    assert with_serial.confidence == pytest.approx(1.0 - 0.5 * runner_up / best)


def test_serial_number_matches_the_32_bit_field(office_monitors: list[Monitor]) -> None:
    panel = drm_monitor("DP-1", build_edid("LKG", 1, 1536, 2048, serial_number=90210))
    match = match_panel_monitor(1536, 2048, serial="90210", monitors=[*office_monitors, panel])
    assert match is not None and match.monitor is panel
    assert match.reasons[-1] == "EDID serial number 90210 equals the panel serial"


def test_name_alone_picks_a_panel_whose_mode_differs(office_monitors: list[Monitor]) -> None:
    # A profile that says 1440x2560 against an EDID of another size: the name still finds
    # it, with less confidence than a full match.
    panel = drm_monitor("DP-1", build_edid("LKG", 3, 1080, 1920, display_name="Looking Glass"))
    match = match_panel_monitor(
        1440, 2560, name_hints=["looking glass"], monitors=[*office_monitors, panel]
    )
    assert match is not None and match.monitor is panel
    assert match.reasons == ("EDID name 'Looking Glass' contains 'looking glass'",)
    # The real Dell P2415Q lists 2560x1440 (a CTA-861 DTD): 1440x2560 rotated, weak evidence.
    runner_up = match.candidates[1]
    assert runner_up.monitor.name == "HDMI-A-1"
    assert runner_up.reasons == ("lists mode 2560x1440 (rotated), but not as its native mode",)
    attainable = NAME_WEIGHT + NATIVE_RESOLUTION_WEIGHT
    expected = (NAME_WEIGHT / attainable) * (1 - 0.5 * LISTED_MODE_WEIGHT / NAME_WEIGHT)
    assert match.confidence == pytest.approx(expected)


def test_manufacturer_id_hint_and_ascii_text() -> None:
    by_id = drm_monitor("DP-1", build_edid("LKG", 3, 800, 600))
    by_text = drm_monitor("DP-2", build_edid("ABC", 3, 800, 600, ascii_text="lkg inside"))
    match = match_panel_monitor(1536, 2048, name_hints="LKG", monitors=[by_id])
    assert match is not None and match.reasons == ("EDID manufacturer id 'LKG' is 'LKG'",)
    match = match_panel_monitor(1536, 2048, name_hints="LKG", monitors=[by_text])
    assert match is not None and match.reasons == ("EDID text 'lkg inside' contains 'LKG'",)


def test_a_single_string_hint_is_one_hint_not_letters() -> None:
    # "LKG" as a string must not become the hints "L", "K", "G" (which 'DELL' would match).
    dell = drm_monitor("DP-1", build_edid("DEL", 1, 800, 600, display_name="DELL K"))
    assert match_panel_monitor(1536, 2048, name_hints="LKG", monitors=[dell]) is None


def test_x_only_monitors_by_current_and_listed_modes() -> None:
    # No EDIDs: X's current mode beats a mode merely listed.
    panel = x_monitor(
        "DP-1",
        modes=(XMode("2048x1536", 2048, 1536, 60.0, True, False),),
        geometry=Geometry(1920, 0, 1536, 2048),
        rotation="left",
    )
    other = x_monitor(
        "HDMI-1",
        modes=(
            XMode("1920x1080", 1920, 1080, 60.0, True, True),
            XMode("1536x2048", 1536, 2048, 60.0, False, False),
        ),
        geometry=Geometry(0, 0, 1920, 1080),
    )
    match = match_panel_monitor(1536, 2048, monitors=[other, panel])
    assert match is not None and match.monitor is panel
    assert match.reasons == ("X has set mode 2048x1536 (rotated), the panel's size",)
    assert [c.score for c in match.candidates] == [CURRENT_MODE_WEIGHT, LISTED_MODE_WEIGHT]
    assert match.candidates[1].reasons == ("lists mode 1536x2048, but not as its native mode",)


def test_x_preferred_mode_counts_as_native() -> None:
    panel = x_monitor(
        "DP-1", modes=(XMode("1536x2048", 1536, 2048, 60.0, False, True),), geometry=None
    )
    match = match_panel_monitor(1536, 2048, monitors=[panel])
    assert match is not None and match.reasons == ("native mode 1536x2048 is the panel's",)


def test_disconnected_monitors_are_skipped() -> None:
    blob = build_edid("LKG", 1, 1536, 2048, display_name="LKG Portrait")
    unplugged = drm_monitor("DP-1", blob, status="disconnected")
    assert match_panel_monitor(1536, 2048, name_hints=LKG_HINTS, monitors=[unplugged]) is None


def test_no_evidence_gives_none(office_monitors: list[Monitor]) -> None:
    assert match_panel_monitor(1536, 2048, name_hints=LKG_HINTS, monitors=office_monitors) is None
    assert match_panel_monitor(1536, 2048, monitors=[]) is None


def test_monitor_without_edid_or_x_scores_nothing() -> None:
    bare = drm_monitor("DP-1", None)
    assert (
        match_panel_monitor(1536, 2048, name_hints=LKG_HINTS, serial="1", monitors=[bare]) is None
    )


def test_more_evidence_gives_more_confidence(office_monitors: list[Monitor]) -> None:
    panel_blob = build_edid("LKG", 1, 3840, 2160, display_name="LKG 16", serial_text="LKG-16-0042")
    monitors = [*office_monitors, drm_monitor("DP-1", panel_blob)]
    name_only = match_panel_monitor(3840, 2160, name_hints=LKG_HINTS, monitors=monitors)
    with_serial = match_panel_monitor(
        3840, 2160, name_hints=LKG_HINTS, serial="LKG-16-0042", monitors=monitors
    )
    assert name_only is not None and with_serial is not None
    assert name_only.monitor is with_serial.monitor
    assert with_serial.confidence > name_only.confidence


@pytest.mark.parametrize("size", [(0, 2048), (1536, -1), (1536.0, 2048), (True, 2048)])
def test_bad_panel_size_is_an_input_error(size: tuple[object, object]) -> None:
    with pytest.raises(InputError, match="is not two positive integers"):
        match_panel_monitor(*size, monitors=[])  # type: ignore[arg-type]
