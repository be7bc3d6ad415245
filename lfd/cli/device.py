"""``lfd detect``, ``lfd info URL`` and ``lfd udev-rules``.

Exit status of ``detect``: 0 panels found and read, 1 none found, 2 a panel was found but
could not be read (the error is printed, one line per panel).
"""

from __future__ import annotations

import json
import sys
from typing import Any

import click

from lfd.cli.options import MAX_TIMEOUT_S, FiniteFloat
from lfd.errors import LfdError, LfdPermissionError

#: ``--timeout``: seconds to wait for each reply, more than 0 and at most MAX_TIMEOUT_S.
TIMEOUT_TYPE = FiniteFloat(0, MAX_TIMEOUT_S, min_open=True)


def _monitor_json(match: Any) -> dict[str, Any] | None:
    if match is None:
        return None
    monitor = match.monitor
    geometry = monitor.geometry if monitor is not None else None
    return {
        "name": monitor.name if monitor is not None else None,
        "ambiguous": match.ambiguous,
        "tied": [m.name for m in match.tied] if match.ambiguous else [],
        "confidence": round(match.confidence, 3),
        "reasons": list(match.reasons),
        "geometry": None
        if geometry is None
        else {"x": geometry.x, "y": geometry.y, "width": geometry.width, "height": geometry.height},
    }


def _panel_json(panel: Any) -> dict[str, Any]:
    reading = panel.reading
    record: dict[str, Any] = {"url": panel.url, "error": str(panel.error) if panel.error else None}
    if reading is not None:
        profile = reading.profile
        record.update(
            {
                "protocol": reading.protocol,
                "model": profile.identity.model,
                "serial": profile.identity.serial,
                "device": reading.device,
                "profile": json.loads(profile.to_json()),
                "monitor": _monitor_json(panel.monitor),
            }
        )
    return record


def _describe(panel: Any, *, with_monitor: bool = True) -> str:
    from lfd.profiles import render_parameters

    profile = panel.reading.profile
    lens, screen = profile.lens, profile.panel
    params = render_parameters(profile)
    lines = [
        f"{profile.identity.serial or '(no serial)'}  {profile.identity.model}  ({profile.identity.vendor})",
        f"  url       {panel.url}  [{panel.reading.protocol}]",
        f"  panel     {screen.width}x{screen.height} px, {screen.dpi:g} DPI",
        f"  lens      pitch {lens.pitch!r}, slope {lens.slope!r}, center {lens.center!r}, "
        f"invView {int(lens.inv_view)} (pitch' {params.pitch:.4f}, tilt {params.tilt:.5f})",
    ]
    if with_monitor:
        lines.append(f"  monitor   {_monitor_line(panel.monitor)}")
    return "\n".join(lines)


def _monitor_line(match: Any) -> str:
    if match is None:
        return "not found (no connected monitor has the panel's resolution)"
    if match.ambiguous:
        return f"ambiguous: {', '.join(m.name for m in match.tied)} ({'; '.join(match.reasons)})"
    geometry = match.monitor.geometry
    where = f" at +{geometry.x}+{geometry.y}" if geometry is not None else ""
    return f"{match.monitor.name}{where} (confidence {match.confidence:.2f}: {'; '.join(match.reasons)})"


def _report_error(url: str, error: LfdError) -> None:
    click.echo(
        f"lfd: error: {url}: {error}" if url not in str(error) else f"lfd: error: {error}", err=True
    )
    if isinstance(error, LfdPermissionError) and getattr(error, "hint", ""):
        click.echo(f"lfd: fix: {error.hint}", err=True)


@click.command()
@click.option("--json", "as_json", is_flag=True, help="One JSON object per panel per line.")
@click.option(
    "--save", is_flag=True, help="Store each panel's profile in the user store by serial."
)
@click.option(
    "--port",
    "ports",
    multiple=True,
    metavar="URL",
    help="Also probe this port (e.g. serial:///dev/ttyUSB0); repeatable.",
)
@click.option(
    "--emulate",
    "emulate",
    multiple=True,
    metavar="SPEC",
    help="Attach an emulated panel first: gen1=PROFILE, lsp=PROFILE or a spec JSON file; repeatable.",
)
@click.option("--no-monitors", is_flag=True, help="Skip finding the monitor each panel drives.")
@click.option(
    "--timeout",
    "reply_timeout",
    type=TIMEOUT_TYPE,
    default=None,
    help=f"Seconds to wait for each reply (0 < s <= {MAX_TIMEOUT_S:g}).",
)
def detect(
    as_json: bool,
    save: bool,
    ports: tuple[str, ...],
    emulate: tuple[str, ...],
    no_monitors: bool,
    reply_timeout: float | None,
) -> int:
    """Find attached lenticular panels, read their lens parameters, and find their monitors."""
    from lfd.device import detect_panels
    from lfd.emulation.spec import attach_emulated_panels

    attach_emulated_panels(emulate)
    panels = detect_panels(
        extra_urls=ports, find_monitors=not no_monitors, reply_timeout=reply_timeout
    )
    failed = [p for p in panels if p.error is not None]
    good = [p for p in panels if p.reading is not None]
    for panel in panels:
        if as_json:
            click.echo(json.dumps(_panel_json(panel)))
        elif panel.reading is not None:
            click.echo(_describe(panel))
    for panel in failed:
        _report_error(panel.url, panel.error)  # type: ignore[arg-type]
    if save and good:
        from lfd.profiles import ProfileStore

        store = ProfileStore()
        for panel in good:
            path = store.save(panel.reading.profile)  # type: ignore[union-attr]
            if not as_json:
                click.echo(f"saved {panel.reading.profile.identity.serial} to {path}")  # type: ignore[union-attr]
    if not panels:
        if not as_json:
            click.echo(
                "no lenticular panel found (try --port URL for a serial panel, or lfd udev-rules)",
                err=True,
            )
        return 1
    return 2 if failed else 0


@click.command()
@click.argument("url")
@click.option("--json", "as_json", is_flag=True, help="The profile as lfd JSON.")
@click.option(
    "--format",
    "fmt",
    type=click.Choice(["lfd", "looking-glass"]),
    default="lfd",
    show_default=True,
    help="With --json: the profile format.",
)
@click.option(
    "--emulate",
    "emulate",
    multiple=True,
    metavar="SPEC",
    help="Attach an emulated panel first (see lfd detect --help).",
)
@click.option(
    "--timeout",
    "reply_timeout",
    type=TIMEOUT_TYPE,
    default=None,
    help=f"Seconds to wait for each reply (0 < s <= {MAX_TIMEOUT_S:g}).",
)
def info(
    url: str, as_json: bool, fmt: str, emulate: tuple[str, ...], reply_timeout: float | None
) -> None:
    """Read one panel by URL (hid://, usb://, serial://, virtual://, volume://, file://) and print its profile."""
    from lfd.device import read_panel
    from lfd.emulation.spec import attach_emulated_panels
    from lfd.profiles import dumps_profile

    attach_emulated_panels(emulate)
    reading = read_panel(url, reply_timeout=reply_timeout)
    if as_json:
        click.echo(dumps_profile(reading.profile, fmt), nl=False)  # type: ignore[arg-type]
        return
    from lfd.device.discovery import DetectedPanel

    click.echo(
        _describe(DetectedPanel(reading.url, None, reading, None, None))
        .replace("  monitor   not found (no connected monitor has the panel's resolution)", "")
        .rstrip()
    )


@click.command("udev-rules")
@click.option(
    "--group",
    default="plugdev",
    show_default=True,
    help="Group given access besides the seat user.",
)
def udev_rules(group: str) -> None:
    """Print the udev rules that let non-root users open panels (HID and USB)."""
    from lfd.udev import UDEV_RULES_PATH
    from lfd.udev import udev_rules as rules

    click.echo(rules(group=group), nl=False)
    click.echo(
        f"# install: lfd udev-rules | sudo tee {UDEV_RULES_PATH} && sudo udevadm control --reload-rules && sudo udevadm trigger",
        err=True,
    )


if __name__ == "__main__":  # pragma: no cover
    sys.exit(detect())
