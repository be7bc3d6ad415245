"""``lfd kiosk``: run a playlist on the panel unattended, or install it as a systemd user service.

Exit status: 0 after SIGTERM, the end of a playlist that does not loop or ``--seconds`` with
every item playable; 1 when ``--seconds`` or the end came with some items failing; 2 for a
user-facing error at start (the playlist cannot be read, no profile, no display), one line;
130 after SIGINT.
"""

from __future__ import annotations

import os
from pathlib import Path

import click

from lfd.cli.options import FiniteFloat

__all__ = ["kiosk"]

#: Longest --open-timeout, seconds (an hour: beyond it an open is hung, not slow).
MAX_OPEN_TIMEOUT_S = 3600.0


@click.command()
@click.argument("playlist", type=click.Path(path_type=Path))
@click.option(
    "--profile",
    "profile_name",
    default=None,
    metavar="PROFILE",
    help="The profile when the store has none for the detected panel's serial "
    "(a file, serial or model id).",
)
@click.option(
    "--display",
    default="auto",
    show_default=True,
    metavar="auto|NAME|INDEX",
    help="The panel's monitor: 'auto' (the detected panel's, else the one of the panel's "
    "size), a monitor name or an index.",
)
@click.option(
    "--seconds",
    # Finite: a "nan" would compare false against the clock and never stop.
    type=FiniteFloat(0, 1e7),
    default=None,
    help="Stop after this many seconds (default: run until stopped).",
)
@click.option(
    "--stats",
    "stats_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Rewrite this JSON file (atomically) every few seconds and at exit: each item's "
    "source, times_shown and error, and the frame statistics.",
)
@click.option("--cpu", is_flag=True, help="Interlace on the CPU.")
@click.option(
    "--gpu",
    is_flag=True,
    help="Interlace with the GPU shader even under software OpenGL (where the CPU is faster).",
)
@click.option(
    "--fast-decode",
    is_flag=True,
    help="Decode videos without the deblocking filter, as lfd play --fast-decode (a playlist "
    "item's own fast_decode wins).",
)
@click.option(
    "--open-timeout",
    "open_timeout_s",
    type=FiniteFloat(0.5, MAX_OPEN_TIMEOUT_S),
    default=None,
    metavar="SECONDS",
    help="Skip an item (as broken) that takes longer than this to open (default 60); the "
    "watchdog is fed meanwhile.",
)
@click.option(
    "--time-scale",
    type=FiniteFloat(0, 10_000, min_open=True),
    default=1.0,
    show_default=True,
    help="Testing aid: divide every duration by this (also $LFD_KIOSK_TIME_SCALE).",
)
@click.option(
    "--port", "ports", multiple=True, metavar="URL", help="Also probe this panel port; repeatable."
)
@click.option(
    "--emulate",
    multiple=True,
    metavar="SPEC",
    help="Attach an emulated panel first (see lfd detect --help): kiosk rehearsal without one.",
)
@click.option(
    "--panel-check",
    "panel_check_s",
    # Finite: Event.wait(nan) returns at once, so a "nan" would probe the panel non-stop.
    type=FiniteFloat(0.5, 3600),
    default=5.0,
    show_default=True,
    metavar="SECONDS",
    help="How often to check that the panel is attached (logged when it is unplugged or back).",
)
@click.option(
    "--install-service",
    is_flag=True,
    help="Write a systemd user unit that runs this kiosk (Type=notify, watchdog, restart on "
    "failure) and exit.",
)
def kiosk(
    playlist: Path,
    profile_name: str | None,
    display: str,
    seconds: float | None,
    stats_path: Path | None,
    cpu: bool,
    gpu: bool,
    fast_decode: bool,
    open_timeout_s: float | None,
    time_scale: float,
    ports: tuple[str, ...],
    emulate: tuple[str, ...],
    panel_check_s: float,
    install_service: bool,
) -> int:
    """Play PLAYLIST on the panel until stopped: a folder, a playlist.json, an .m3u or a
    Looking Glass Bridge playlist (docs/kiosk.md).

    Edits to the playlist and its files are picked up at the next item; broken items are
    skipped and logged once; when the panel's monitor goes away the kiosk waits for it.
    """
    from lfd.errors import InputError
    from lfd.kiosk.playlist import load_playlist

    if cpu and gpu:
        raise InputError("give either --cpu or --gpu, not both")
    if install_service:
        return _install_service(
            playlist,
            profile_name,
            display,
            stats_path,
            cpu,
            ports,
            emulate,
            seconds,
            gpu=gpu,
            fast_decode=fast_decode,
            open_timeout_s=open_timeout_s,
        )
    from lfd.files import check_not_input
    from lfd.kiosk.runner import Kiosk, KioskOptions

    # Refuse a bad playlist, or statistics that would overwrite an input, before any window.
    items = load_playlist(playlist).items
    if stats_path is not None:
        if stats_path.exists() and stats_path.resolve() == playlist.resolve():
            raise InputError("--stats would overwrite the playlist", path=str(stats_path))
        check_not_input([stats_path], [playlist, *(item.source for item in items)])
        if not stats_path.parent.is_dir():
            raise InputError("the folder for --stats does not exist", path=str(stats_path))
    runner = Kiosk(
        KioskOptions(
            playlist=playlist,
            profile=profile_name,
            display=display,
            seconds=seconds,
            stats_path=stats_path,
            cpu=cpu,
            gpu=gpu,
            fast_decode=fast_decode,
            time_scale=time_scale,
            ports=ports,
            emulate=emulate,
            panel_poll_s=panel_check_s,
            **({} if open_timeout_s is None else {"open_timeout_s": open_timeout_s}),
        )
    )
    reason = runner.run()
    if reason == "SIGINT":
        return 130
    if reason == "SIGTERM":
        return 0
    failing = [record for record in runner.records.values() if record.error]
    return 1 if failing else 0


def _install_service(
    playlist: Path,
    profile_name: str | None,
    display: str,
    stats_path: Path | None,
    cpu: bool,
    ports: tuple[str, ...],
    emulate: tuple[str, ...],
    seconds: float | None,
    *,
    gpu: bool = False,
    fast_decode: bool = False,
    open_timeout_s: float | None = None,
) -> int:
    from lfd.errors import InputError
    from lfd.kiosk.playlist import load_playlist
    from lfd.kiosk.service import UNIT_NAME, install_user_unit, unit_text

    if seconds is not None:
        raise InputError("--seconds makes no sense for a service (it would stop and restart)")
    load_playlist(playlist)
    arguments = [str(playlist.resolve())]
    if profile_name is not None:
        profile_path = Path(profile_name).expanduser()
        arguments += [
            "--profile",
            str(profile_path.resolve()) if profile_path.is_file() else profile_name,
        ]
    if display != "auto":
        arguments += ["--display", display]
    if stats_path is not None:
        arguments += ["--stats", str(stats_path.resolve())]
    if cpu:
        arguments.append("--cpu")
    if gpu:
        arguments.append("--gpu")
    if fast_decode:
        arguments.append("--fast-decode")
    if open_timeout_s is not None:
        arguments += ["--open-timeout", repr(open_timeout_s)]
    for port in ports:
        arguments += ["--port", port]
    for spec in emulate:
        arguments += ["--emulate", spec]
    unit = install_user_unit(unit_text(arguments, display=os.environ.get("DISPLAY")))
    click.echo(f"lfd: wrote {unit}")
    click.echo(
        f"lfd: start it now and at every login with: systemctl --user enable --now {UNIT_NAME}"
    )
    return 0
