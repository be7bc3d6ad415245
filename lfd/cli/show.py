"""``lfd show``: an image full-screen on the panel's monitor, pixel for pixel.

Exit status: 0 after a key press, a window close, SIGTERM or ``--seconds``; 130 after
SIGINT (Ctrl-C); 2 for a user-facing error (no display, no such monitor, an image that is
not the monitor's native size), printed as one line.
"""

from __future__ import annotations

from pathlib import Path

import click

from lfd.cli.options import MAX_SECONDS, FiniteFloat

__all__ = ["show"]


@click.command()
@click.argument("image", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "--display",
    "display",
    default="auto",
    show_default=True,
    metavar="auto|NAME|INDEX",
    help="Monitor to use: 'auto' (the one monitor of the image's size), a monitor name "
    "(the RandR output, e.g. DP-1) or an index; a wrong value lists the monitors.",
)
@click.option(
    "--seconds",
    type=FiniteFloat(0, MAX_SECONDS),
    default=None,
    help=f"Close after this many seconds, 0 to {MAX_SECONDS:g} (kiosks, tests); default: "
    "until a key press.",
)
@click.option(
    "--allow-mismatch",
    is_flag=True,
    help="Show an image that is not the monitor's size centred and unscaled "
    "(cropped or bordered in black) instead of refusing it.",
)
@click.option(
    "--profile",
    "profile_name",
    default=None,
    metavar="PROFILE",
    help="IMAGE is a quilt: interlace it for this profile (file, serial, model id, or "
    "'detected': the attached panel's) first. A quilt named *_qsCxR* with no --profile is "
    "interlaced for the detected panel.",
)
@click.option(
    "--emulate",
    "emulate",
    multiple=True,
    metavar="SPEC",
    help="Attach an emulated panel first (see lfd detect --help): kiosk rehearsal without a panel.",
)
def show(
    image: Path,
    display: str,
    seconds: float | None,
    allow_mismatch: bool,
    profile_name: str | None,
    emulate: tuple[str, ...],
) -> int:
    """Show IMAGE full-screen on one monitor, 1:1: no scaling, filtering or colour management.

    IMAGE must be the panel's native resolution (e.g. 1536x2048 for a Portrait) unless
    --allow-mismatch is given. It stays up until a key press, the window is closed,
    SIGINT/SIGTERM, or --seconds elapse.
    """
    # Heavy modules (numpy, OpenCV, GLFW, PyOpenGL) load only when the command runs.
    from lfd.cli._panels import detected_panel
    from lfd.output.image import load_panel_image, prepare_panel_image
    from lfd.output.screens import (
        list_monitors,
        panel_monitor_name,
        require_graphical_session,
        select_monitor,
    )
    from lfd.output.window import PanelWindow, StopReason, show_image

    require_graphical_session()
    from conversion.quilt import parse_quilt_name

    is_quilt = profile_name is not None or parse_quilt_name(image) is not None
    wants_panel = (
        display == "auto" or profile_name == "detected" or (is_quilt and profile_name is None)
    )
    panel = (
        detected_panel(
            emulate, required=profile_name == "detected" or (is_quilt and profile_name is None)
        )
        if wants_panel
        else None
    )
    if not is_quilt:
        panel_image = load_panel_image(image)
    elif profile_name is None or profile_name == "detected":
        assert panel is not None
        panel_image = prepare_panel_image(image, panel.reading.profile)
    else:
        panel_image = prepare_panel_image(image, profile_name)
    height, width = panel_image.shape[:2]
    monitors = list_monitors()
    chosen = panel_monitor_name(panel, monitors) if display == "auto" else None
    monitor = select_monitor(monitors, chosen or display, image_size=(width, height))

    def announce(window: PanelWindow) -> None:
        info = window.gl_info
        renderer = f"{info.renderer} (OpenGL {info.version})" if info else "unknown renderer"
        placement = "full screen" if window.fullscreen_on_glfw_monitor else "borderless window"
        click.echo(
            f"lfd: showing {image.name} ({width}x{height}) on monitor {monitor.describe()} "
            f"as a {placement}, renderer {renderer}; press a key to stop",
            err=True,
        )

    reason = show_image(
        panel_image,
        monitor,
        seconds=seconds,
        allow_mismatch=allow_mismatch,
        on_shown=announce,
        path=str(image),
    )
    return 130 if reason is StopReason.SIGINT else 0
