"""What several commands share about the attached panel (show, play): the one detected panel."""

from __future__ import annotations

from typing import Any

__all__ = ["detected_panel"]


def detected_panel(emulate: tuple[str, ...], *, required: bool) -> Any:
    """The one attached panel (read, with its monitor match), or None when there is none.

    Parameters
    ----------
    emulate
        ``--emulate`` declarations to attach first (emulated panels are real choices).
    required
        Raise when no panel is attached (instead of returning None).

    Returns
    -------
    lfd.device.discovery.DetectedPanel | None

    Raises
    ------
    DeviceNotFoundError
        Several panels are attached (the message lists them), or none and ``required``.
    """
    from lfd.device import detect_panels
    from lfd.emulation.spec import attach_emulated_panels
    from lfd.errors import DeviceNotFoundError

    attach_emulated_panels(emulate)
    panels = [p for p in detect_panels() if p.reading is not None]
    if len(panels) > 1:
        names = ", ".join(f"{p.reading.profile.identity.serial} ({p.url})" for p in panels)
        raise DeviceNotFoundError(
            f"several panels are attached ({names}): choose one with --profile SERIAL and --display NAME"
        )
    if not panels and required:
        raise DeviceNotFoundError(
            "no panel detected to interlace the quilt for: pass --profile (a file, serial or model id)"
        )
    return panels[0] if panels else None
