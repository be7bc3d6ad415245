"""``lfd play``: a quilt, RGB-D or panel image or video (or a folder of them) on the panel, live.

The profile and the monitor are found as ``lfd show`` finds them (:mod:`lfd.cli.show`):
``--profile`` names one (file, serial, model id, or ``detected``); without it the attached
panel is read. ``--display auto`` takes the detected panel's monitor, else the one monitor of
the panel's size.

Exit status: 0 when everything played (or ``--seconds``/``--frames`` ended it, a key, a
window close, SIGTERM); 130 after SIGINT; 2 for a user-facing error (bad input, no display,
no such monitor, a monitor of another size than the panel), and 2 when a stream broke
mid-way: then one line says which file, how many frames and seconds were shown, and why;
``--capture``/``--stats`` are still written.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from lfd.cli.options import MAX_SECONDS, FiniteFloat

__all__ = ["play"]

#: How long each still of a folder is shown without --seconds, seconds.
FOLDER_STILL_S = 5.0


@click.command()
@click.argument("input_path", metavar="INPUT", type=click.Path(path_type=Path))
@click.option(
    "--profile",
    "profile_name",
    default=None,
    metavar="PROFILE",
    help="Panel profile: a file, a serial, a model id or 'detected' (default: the attached panel).",
)
@click.option(
    "--display",
    default="auto",
    show_default=True,
    metavar="auto|NAME|INDEX",
    help="Monitor: 'auto' (the panel's monitor, else the one of the panel's size), a name or "
    "an index.",
)
@click.option(
    "--seconds",
    type=FiniteFloat(0, MAX_SECONDS),
    default=None,
    help="Stop after this long (per item of a folder; default: a still until a key, a video "
    f"to its end, a folder's stills {FOLDER_STILL_S:g} s each).",
)
@click.option(
    "--frames",
    type=click.IntRange(min=1, max=10**9),
    default=None,
    help="Present this many frames per item.",
)
@click.option("--loop", is_flag=True, help="Start again at the end (until a key or a limit).")
@click.option(
    "--capture",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write the last presented frame, read back from the framebuffer, to this PNG.",
)
@click.option(
    "--stats",
    "stats_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write playback statistics (frames, drops, fps, frame-time percentiles) as JSON.",
)
@click.option("--cpu", is_flag=True, help="Interlace on the CPU (numba) instead of the GPU.")
@click.option(
    "--gpu",
    is_flag=True,
    help="Interlace with the GPU shader even under software OpenGL (where the CPU is faster).",
)
@click.option(
    "--filter",
    "filter_name",
    type=click.Choice(["nearest", "linear"]),
    default="nearest",
    show_default=True,
)
@click.option(
    "--fast-decode",
    is_flag=True,
    help="Decode videos without the deblocking filter: less CPU a frame, blocking artefacts "
    "(measured: 12 % less decoding, 44-45 dB PSNR on the panel image; docs/playback.md).",
)
@click.option(
    "--quilt",
    "quilt_layout",
    default=None,
    metavar="CxR[aASPECT]",
    help="INPUT is a quilt of this layout (e.g. 8x6a0.75).",
)
@click.option(
    "--rgbd-side",
    type=click.Choice(["left", "right"]),
    default=None,
    help="INPUT is RGB-D with the depth on this side (white = near).",
)
@click.option(
    "--transition",
    type=FiniteFloat(0, 60),
    default=0.0,
    show_default=True,
    help="Crossfade between the items of a folder over this many seconds (0 to 60).",
)
@click.option(
    "--emulate",
    multiple=True,
    metavar="SPEC",
    help="Attach an emulated panel first (see lfd detect --help).",
)
def play(
    input_path: Path,
    profile_name: str | None,
    display: str,
    seconds: float | None,
    frames: int | None,
    loop: bool,
    capture: Path | None,
    stats_path: Path | None,
    cpu: bool,
    gpu: bool,
    filter_name: str,
    fast_decode: bool,
    quilt_layout: str | None,
    rgbd_side: str | None,
    transition: float,
    emulate: tuple[str, ...],
) -> int:
    """Play INPUT on the panel: a quilt (name *_qsCxR*, a .json sidecar, or --quilt), an RGB-D
    picture (colour left, depth right), a native panel image, a video of any of these, or a
    folder of them in name order.

    Videos are decoded on their own thread and paced by their timestamps; late frames are
    dropped and counted. Under software OpenGL (llvmpipe) or without OpenGL 3.3 it interlaces
    on the CPU, with a note; --gpu forces the shader, --cpu the CPU.
    """
    # Heavy modules (numpy, OpenCV, PyAV, GLFW, PyOpenGL) load only when the command runs.
    from lfd.errors import InputError
    from lfd.files import check_not_input
    from lfd.output.screens import list_monitors, require_graphical_session, select_monitor
    from lfd.playback.sources import media_items, open_media, parse_quilt_option

    if seconds is not None and frames is not None:
        raise InputError("give either --seconds or --frames, not both")
    if cpu and gpu:
        raise InputError("give either --cpu or --gpu, not both")
    if quilt_layout is not None:
        parse_quilt_option(quilt_layout)  # a bad value fails before anything is read
    items = media_items(input_path)
    sidecars = [item.with_name(item.name + ".json") for item in items]
    check_not_input([capture, stats_path], [input_path, *items, *sidecars])
    profile, panel = _resolve_profile(profile_name, emulate)
    panel_size = (profile.panel.width, profile.panel.height)
    # The first item is read and classified before any window: a bad input says so first.
    first_source = open_media(
        items[0], quilt=quilt_layout, rgbd_side=rgbd_side, panel_size=panel_size
    )
    require_graphical_session()
    monitors = list_monitors()
    chosen = None
    if display == "auto" and panel is not None:
        from lfd.output.screens import panel_monitor_name

        chosen = panel_monitor_name(panel, monitors)
    monitor = select_monitor(monitors, chosen or display, image_size=panel_size)
    if monitor.size != panel_size:
        raise InputError(
            f"monitor {monitor.name} is {monitor.width}x{monitor.height} but the panel "
            f"({profile.identity.model}) is {panel_size[0]}x{panel_size[1]}: choose the panel's "
            "monitor with --display"
        )
    still_seconds = seconds if seconds is not None else (FOLDER_STILL_S if len(items) > 1 else None)
    return _play_items(
        items,
        monitor=monitor,
        profile=profile,
        panel_size=panel_size,
        options={
            "seconds": seconds,
            "still_seconds": still_seconds,
            "frames": frames,
            "loop": loop,
            "transition": transition,
            "interlacer": "cpu" if cpu else "gpu" if gpu else "auto",
            "filter": filter_name,
            "fast_decode": fast_decode,
            "quilt": quilt_layout,
            "rgbd_side": rgbd_side,
            "is_folder": input_path.is_dir(),
        },
        capture=capture,
        stats_path=stats_path,
        first_source=first_source,
    )


def _resolve_profile(profile_name: str | None, emulate: tuple[str, ...]) -> tuple[Any, Any]:
    """The profile to play for and the detected panel (None when --profile names one)."""
    from lfd.cli._panels import detected_panel
    from lfd.profiles import resolve_profile

    if profile_name is not None and profile_name != "detected":
        if emulate:
            from lfd.emulation.spec import attach_emulated_panels

            attach_emulated_panels(emulate)
        return resolve_profile(profile_name), None
    panel = detected_panel(emulate, required=True)
    assert panel is not None
    return panel.reading.profile, panel


def _play_items(
    items: list[Path],
    *,
    monitor: Any,
    profile: Any,
    panel_size: tuple[int, int],
    options: dict[str, Any],
    capture: Path | None,
    stats_path: Path | None,
    first_source: Any,
) -> int:
    from lfd.output.window import PanelWindow
    from lfd.playback.player import Player
    from lfd.playback.sources import open_media

    def note(text: str) -> None:
        click.echo(f"lfd: note: {text}", err=True)

    broken: str | None = None
    stop = "end"
    with PanelWindow(monitor, title="lfd play") as window:
        player = Player(
            window,
            profile,
            interlacer=options["interlacer"],
            filter=options["filter"],
            fast_decode=options["fast_decode"],
        )
        noted = 0

        def new_notes() -> None:
            nonlocal noted
            for line in player.notes[noted:]:
                note(line)
            noted = len(player.notes)

        new_notes()
        info = window.gl_info
        renderer = f"{info.renderer} (OpenGL {info.version})" if info else "unknown renderer"
        try:
            first = True
            while True:
                for path in items:
                    source, first_source = first_source, None
                    if source is None:
                        source = open_media(
                            path,
                            quilt=options["quilt"],
                            rgbd_side=options["rgbd_side"],
                            panel_size=panel_size,
                        )
                    with source:
                        what = "video" if source.is_video else "still"
                        layout = f" {source.layout}" if source.layout is not None else ""
                        click.echo(
                            f"lfd: playing {path.name} ({source.kind} {what}{layout}) on monitor "
                            f"{monitor.describe()}, interlacer {player.interlacer}, "
                            f"renderer {renderer}",
                            err=True,
                        )
                        result = player.play(
                            source,
                            seconds=options["seconds"]
                            if source.is_video
                            else options["still_seconds"],
                            frames=options["frames"],
                            loop=options["loop"] and not options["is_folder"],
                            transition=None if first else options["transition"] or None,
                        )
                    first = False
                    new_notes()
                    stop = result.stop
                    if result.error is not None:
                        broken = (
                            f"{path}: the stream broke after {result.frames_presented} frames "
                            f"({result.shown_s:.2f} s shown): {result.error}"
                        )
                        break
                    if stop not in ("end", "seconds", "frames"):
                        break
                if broken or stop not in ("end", "seconds", "frames") or not options["loop"]:
                    break
                if not options["is_folder"]:
                    break
            if capture is not None:
                from conversion.imageio import write_image

                write_image(capture, player.capture())
        finally:
            player.release()
    if stats_path is not None:
        from lfd.files import atomic_write_bytes

        atomic_write_bytes(stats_path, player.stats.to_json().encode("utf-8"))
    if broken is not None:
        click.echo(f"lfd: error: {broken}", err=True)
        return 2
    return 130 if stop == "SIGINT" else 0
