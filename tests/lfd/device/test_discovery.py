"""detect_panels: enumerate, read, and find each panel's monitor (a fake DRM sysfs here)."""

from __future__ import annotations

from pathlib import Path

from lfd.device import detect_panels
from lfd.display import build_edid, list_monitors
from lfd.emulation.spec import EmulatedPanelSpec, attach_emulated_panel
from lfd.transport import detach_device


def _connector(root: Path, name: str, edid: bytes, modes: tuple[str, ...]) -> None:
    folder = root / name
    folder.mkdir(parents=True)
    (folder / "status").write_text("connected\n")
    (folder / "enabled").write_text("enabled\n")
    (folder / "edid").write_bytes(edid)
    (folder / "modes").write_text("".join(f"{mode}\n" for mode in modes))


def test_each_panel_is_matched_to_the_monitor_it_drives(tmp_path: Path) -> None:
    drm = tmp_path / "drm"
    # An office monitor and the Portrait's output (a panel EDID named like the unit).
    _connector(
        drm,
        "card0-HDMI-A-1",
        build_edid("DEL", 0xA0B1, 2560, 1440, display_name="DELL U2715"),
        ("2560x1440",),
    )
    _connector(
        drm,
        "card0-DP-1",
        build_edid("LKG", 0x0001, 1536, 2048, display_name="LKG Portrait"),
        ("1536x2048",),
    )
    monitors = list_monitors(drm_root=drm, x_display="")
    url = attach_emulated_panel(EmulatedPanelSpec("gen1", "lkg-portrait"), index=91)
    try:
        panels = [p for p in detect_panels(sources=["virtual"], monitors=monitors) if p.url == url]
    finally:
        detach_device("emulated-91")
    assert len(panels) == 1
    panel = panels[0]
    assert panel.error is None and panel.reading is not None
    assert panel.reading.profile.identity.model == "lkg-portrait"
    assert panel.monitor is not None and not panel.monitor.ambiguous
    assert panel.monitor.monitor.name == "DP-1"


def test_two_monitors_of_the_panel_size_are_ambiguous_not_guessed(tmp_path: Path) -> None:
    drm = tmp_path / "drm"
    for name in ("card0-DP-1", "card0-DP-2"):
        _connector(
            drm, name, build_edid("ABC", 7, 1536, 2048, display_name="Generic"), ("1536x2048",)
        )
    monitors = list_monitors(drm_root=drm, x_display="")
    url = attach_emulated_panel(EmulatedPanelSpec("gen1", "lkg-portrait"), index=92)
    try:
        (panel,) = [
            p for p in detect_panels(sources=["virtual"], monitors=monitors) if p.url == url
        ]
    finally:
        detach_device("emulated-92")
    assert panel.monitor is not None and panel.monitor.ambiguous and panel.monitor.monitor is None


def test_one_broken_panel_does_not_hide_the_others() -> None:
    from lfd.emulation import FaultPlan

    silent = FaultPlan.from_dict({"spec": "1.0", "faults": [{"kind": "drop_reply", "count": None}]})
    bad = attach_emulated_panel(EmulatedPanelSpec("gen1", "lkg-portrait", faults=silent), index=93)
    good = attach_emulated_panel(EmulatedPanelSpec("lsp", "lkg-go"), index=94)
    try:
        panels = {
            p.url: p
            for p in detect_panels(sources=["virtual"], find_monitors=False, reply_timeout=0.02)
        }
    finally:
        detach_device("emulated-93")
        detach_device("emulated-94")
    assert panels[bad].reading is None and "did not answer" in str(panels[bad].error)
    assert panels[good].error is None and panels[good].reading.profile.identity.model == "lkg-go"
