"""Matching: which monitor output drives the lenticular panel.

:func:`match_panel_monitor` scores each connected :class:`~lfd.display.monitors.Monitor`
against what is known of the panel (native resolution, name hints, serial) and returns
the best one with its reasons and a confidence, or says the answer is ambiguous.

Public API
----------
match_panel_monitor(panel_width, panel_height, *, name_hints=(), serial=None, monitors)
MonitorMatch, MonitorCandidate
SERIAL_WEIGHT, NAME_WEIGHT, NATIVE_RESOLUTION_WEIGHT, CURRENT_MODE_WEIGHT, LISTED_MODE_WEIGHT

Notes
-----
Scores add up over three kinds of evidence; within a kind only the strongest counts:

- serial (:data:`SERIAL_WEIGHT`): ``serial`` equals the EDID's serial string or its
  32-bit serial number (case and surrounding spaces ignored);
- name (:data:`NAME_WEIGHT`): a hint occurs in the EDID's product name or an
  alphanumeric text, or equals its three-letter manufacturer id (case ignored);
- resolution: the panel's native size, or its transpose for a portrait panel driven
  rotated (1536x2048 seen as 2048x1536), is the monitor's own mode
  (:data:`NATIVE_RESOLUTION_WEIGHT`: EDID preferred/native, X preferred, kernel's first
  mode), else the mode X has set (:data:`CURRENT_MODE_WEIGHT`), else one it lists
  (:data:`LISTED_MODE_WEIGHT`).

``confidence = (best / attainable) * (1 - 0.5 * runner_up / best)``, where
``attainable`` is the most the given evidence could score: 1.0 means every kind of
evidence asked for agrees and no other monitor scored at all. Two monitors with the
best score make the match ambiguous: no monitor is chosen, none is guessed.

The hints are data: lfd does not hard-code what a Looking Glass EDID says (units seen
so far report names containing ``LKG`` or ``Looking Glass``; the caller passes them).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from lfd.display.monitors import Monitor
from lfd.errors import InputError

__all__ = [
    "CURRENT_MODE_WEIGHT",
    "LISTED_MODE_WEIGHT",
    "NAME_WEIGHT",
    "NATIVE_RESOLUTION_WEIGHT",
    "SERIAL_WEIGHT",
    "MonitorCandidate",
    "MonitorMatch",
    "match_panel_monitor",
]

SERIAL_WEIGHT = 4.0
NAME_WEIGHT = 2.0
NATIVE_RESOLUTION_WEIGHT = 2.0
CURRENT_MODE_WEIGHT = 1.0
LISTED_MODE_WEIGHT = 0.5


@dataclass(frozen=True, slots=True)
class MonitorCandidate:
    """A monitor with a score above zero, and why.

    Attributes
    ----------
    monitor : Monitor
        The monitor.
    score : float
        Sum of the evidence weights.
    reasons : tuple[str, ...]
        One line per piece of evidence, e.g. ``"EDID name 'LKG Portrait' contains 'LKG'"``.
    """

    monitor: Monitor
    score: float
    reasons: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class MonitorMatch:
    """The outcome of :func:`match_panel_monitor` when at least one monitor scored.

    Attributes
    ----------
    monitor : Monitor | None
        The chosen monitor; None when :attr:`ambiguous`.
    confidence : float
        0-1 (see the module notes); 0.0 when ambiguous.
    reasons : tuple[str, ...]
        The chosen monitor's evidence; for an ambiguous match, one line naming the tie.
    candidates : tuple[MonitorCandidate, ...]
        Every monitor that scored, best first (ties in input order).
    ambiguous : bool
        True when two or more monitors share the best score.
    """

    monitor: Monitor | None
    confidence: float
    reasons: tuple[str, ...]
    candidates: tuple[MonitorCandidate, ...]
    ambiguous: bool

    @property
    def tied(self) -> tuple[Monitor, ...]:
        """The monitors sharing the best score (one when not ambiguous)."""
        if not self.candidates:
            return ()
        best = self.candidates[0].score
        return tuple(c.monitor for c in self.candidates if math.isclose(c.score, best))


def match_panel_monitor(
    panel_width: int,
    panel_height: int,
    *,
    name_hints: Sequence[str] = (),
    serial: str | None = None,
    monitors: Sequence[Monitor],
) -> MonitorMatch | None:
    """Pick the monitor output that drives a panel of native size ``panel_width x panel_height``.

    Parameters
    ----------
    panel_width, panel_height
        The panel's native resolution in pixels, as its profile states it (unrotated).
    name_hints
        Substrings to look for in the EDID's name texts, or a three-letter manufacturer
        id (``("LKG", "Looking Glass")``). A single string counts as one hint.
    serial
        The panel's serial, compared with the EDID's serial string and serial number.
    monitors
        From :func:`lfd.display.monitors.list_monitors`. Disconnected ones are skipped.

    Returns
    -------
    MonitorMatch | None
        None when no connected monitor shows any of the evidence.

    Raises
    ------
    InputError
        When the panel size is not two positive integers.

    Examples
    --------
    >>> from lfd.display.edid import build_edid, parse_edid
    >>> from lfd.display.monitors import DrmConnector, Monitor
    >>> edid = parse_edid(build_edid("LKG", 1, 1536, 2048, display_name="LKG Portrait"))
    >>> connector = DrmConnector("card0-DP-1", "card0", "DP-1", "connected", True, (), edid)
    >>> monitors = [Monitor("DP-1", connector, None)]
    >>> match = match_panel_monitor(1536, 2048, name_hints=["LKG"], monitors=monitors)
    >>> match.monitor.name, match.confidence
    ('DP-1', 1.0)
    """
    for value in (panel_width, panel_height):
        if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
            raise InputError(
                f"panel size {panel_width}x{panel_height} is not two positive integers"
            )
    hints = (name_hints,) if isinstance(name_hints, str) else tuple(name_hints)
    hints = tuple(hint.strip() for hint in hints if hint.strip())
    wanted_serial = serial.strip() if serial is not None and serial.strip() else None

    candidates = []
    for monitor in monitors:
        if not monitor.connected:
            continue
        score, reasons = _score(monitor, (panel_width, panel_height), hints, wanted_serial)
        if score > 0:
            candidates.append(MonitorCandidate(monitor, score, tuple(reasons)))
    if not candidates:
        return None
    # sorted() is stable: equal scores keep the order the monitors came in.
    candidates.sort(key=lambda candidate: -candidate.score)
    best = candidates[0]
    runner_up = candidates[1].score if len(candidates) > 1 else 0.0
    if math.isclose(best.score, runner_up):
        tied = [c.monitor.name for c in candidates if math.isclose(c.score, best.score)]
        return MonitorMatch(
            monitor=None,
            confidence=0.0,
            reasons=(f"ambiguous: {', '.join(tied)} score the same ({best.score:g})",),
            candidates=tuple(candidates),
            ambiguous=True,
        )
    attainable = NATIVE_RESOLUTION_WEIGHT
    attainable += NAME_WEIGHT if hints else 0.0
    attainable += SERIAL_WEIGHT if wanted_serial else 0.0
    confidence = (best.score / attainable) * (1.0 - 0.5 * runner_up / best.score)
    return MonitorMatch(
        monitor=best.monitor,
        confidence=min(1.0, confidence),
        reasons=best.reasons,
        candidates=tuple(candidates),
        ambiguous=False,
    )


def _score(
    monitor: Monitor,
    panel_size: tuple[int, int],
    hints: tuple[str, ...],
    serial: str | None,
) -> tuple[float, list[str]]:
    score = 0.0
    reasons: list[str] = []

    resolution = _resolution_evidence(monitor, panel_size)
    if resolution is not None:
        score += resolution[0]
        reasons.append(resolution[1])

    edid = monitor.edid
    if edid is not None and hints:
        name_reason = _name_evidence(
            edid.display_name, edid.ascii_texts, edid.manufacturer_id, hints
        )
        if name_reason is not None:
            score += NAME_WEIGHT
            reasons.append(name_reason)

    if edid is not None and serial is not None:
        folded = serial.casefold()
        if edid.serial_text is not None and edid.serial_text.strip().casefold() == folded:
            score += SERIAL_WEIGHT
            reasons.append(f"EDID serial string {edid.serial_text!r} equals the panel serial")
        elif edid.serial_number is not None and str(edid.serial_number) == serial:
            score += SERIAL_WEIGHT
            reasons.append(f"EDID serial number {edid.serial_number} equals the panel serial")
    return score, reasons


def _resolution_evidence(monitor: Monitor, panel_size: tuple[int, int]) -> tuple[float, str] | None:
    width, height = panel_size
    accepted = {(width, height): "", (height, width): " (rotated)"}

    for size in monitor.preferred_resolutions:
        if size in accepted:
            return (
                NATIVE_RESOLUTION_WEIGHT,
                f"native mode {size[0]}x{size[1]}{accepted[size]} is the panel's",
            )
    current = monitor.x_output.current_mode if monitor.x_output is not None else None
    if current is not None and (current.width, current.height) in accepted:
        size = (current.width, current.height)
        return (
            CURRENT_MODE_WEIGHT,
            f"X has set mode {size[0]}x{size[1]}{accepted[size]}, the panel's size",
        )
    geometry = monitor.geometry
    if geometry is not None and (geometry.width, geometry.height) in accepted:
        size = (geometry.width, geometry.height)
        return (
            CURRENT_MODE_WEIGHT,
            f"X output is {size[0]}x{size[1]}{accepted[size]}, the panel's size",
        )
    for size in monitor.mode_resolutions:
        if size in accepted:
            return (
                LISTED_MODE_WEIGHT,
                f"lists mode {size[0]}x{size[1]}{accepted[size]}, but not as its native mode",
            )
    return None


def _name_evidence(
    display_name: str | None,
    ascii_texts: tuple[str, ...],
    manufacturer_id: str,
    hints: tuple[str, ...],
) -> str | None:
    texts = [("EDID name", display_name)] if display_name else []
    texts += [("EDID text", text) for text in ascii_texts if text]
    for hint in hints:
        folded = hint.casefold()
        for label, text in texts:
            if folded in text.casefold():
                return f"{label} {text!r} contains {hint!r}"
        if folded == manufacturer_id.casefold():
            return f"EDID manufacturer id {manufacturer_id!r} is {hint!r}"
    return None
