"""``lfd emulate serial``: an emulated panel on a real pseudo-terminal, until stopped.

Other programs (and ``lfd detect --port``/``lfd info``) reach it through pyserial like a
real USB serial panel. Gen1 HID panels cannot be exposed across processes (that would
need a kernel HID device); use ``--emulate gen1=PROFILE`` on ``lfd detect``/``lfd info``.
"""

from __future__ import annotations

import signal
import threading
import time
from pathlib import Path

import click

from lfd.cli.options import MAX_SECONDS, FiniteFloat


@click.group()
def emulate() -> None:
    """Run an emulated panel (no hardware needed)."""


@emulate.command("serial")
@click.option(
    "--profile",
    "profile_name",
    default="lkg-portrait",
    show_default=True,
    help="The profile the panel stores.",
)
@click.option(
    "--serial", "serial", default=None, help="The unit's serial (default: model prefix + EMU0001)."
)
@click.option(
    "--faults",
    "faults_file",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="A fault plan JSON file to inject.",
)
@click.option(
    "--seconds",
    type=FiniteFloat(0, MAX_SECONDS),
    default=None,
    help=f"Stop after this many seconds, 0 to {MAX_SECONDS:g} (default: until Ctrl-C or SIGTERM).",
)
def serial_command(
    profile_name: str, serial: str | None, faults_file: Path | None, seconds: float | None
) -> None:
    """Serve an LSP v1 serial panel on a pseudo-terminal and print its URL."""
    from lfd.emulation.faults import FaultPlan
    from lfd.emulation.spec import EmulatedPanelSpec, build_emulated_device
    from lfd.transport import PtyServer

    faults = FaultPlan.from_file(faults_file) if faults_file else None
    device, unit_serial = build_emulated_device(
        EmulatedPanelSpec("lsp", profile_name, serial, faults)
    )
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    with PtyServer(device) as server:
        click.echo(f"serial:///{server.port_path.lstrip('/')}", nl=True)
        click.echo(
            f"emulating {unit_serial} ({profile_name}) on {server.port_path}; stop with Ctrl-C",
            err=True,
        )
        deadline = None if seconds is None else time.monotonic() + seconds
        while not stop.is_set():
            if deadline is not None and time.monotonic() >= deadline:
                break
            if server.error is not None:
                raise server.error
            stop.wait(0.1)
