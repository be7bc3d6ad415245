"""Monitors: the kernel's DRM connectors joined with the X11 outputs that place them.

The kernel (``/sys/class/drm/card*-*``) says which connectors are in use and what their
EDIDs say; X11 (``xrandr``) says where each output sits on the desktop. A
:class:`Monitor` joins the two, so ``lfd detect`` can tell which one a lenticular panel
drives (see :mod:`lfd.display.matching`) and where to put a window on it.

Public API
----------
list_monitors(drm_root=Path("/sys/class/drm"), x_display=None, *, run_xrandr=query_xrandr)
read_drm_connectors(drm_root) -> list[DrmConnector]
parse_xrandr(text) -> list[XOutput]
query_xrandr(display, *, timeout_s=5.0) -> str
join_monitors(connectors, x_outputs, *, geometry_note=None) -> list[Monitor]
normalise_output_name(name) -> str
Monitor, DrmConnector, XOutput, XMode, Geometry

Notes
-----
Joining: an X output and a DRM connector are the same monitor when ``xrandr --verbose``
shows the connector's EDID bytes, else when their names agree after
:func:`normalise_output_name` (``card0-HDMI-A-1`` ~ ``HDMI-A-1`` ~ ``HDMI-1`` ~
``HDMI1``). Drivers that number outputs from 0 (amdgpu/radeon ``DisplayPort-0``, NVIDIA
``DP-0``) only join through the EDID.

Limitations: geometry comes from X11 only. In a Wayland session without an X display the
geometry of every monitor is unknown (:attr:`Monitor.geometry` is None and
:attr:`Monitor.geometry_note` says why); under XWayland the outputs are named
``XWAYLAND0``... and carry no EDID, so they stay separate from the DRM connectors.
Pixel units throughout; the physical size from X is in mm.

References
----------
Linux ``Documentation/ABI/testing/sysfs-class-drm`` (connector ``status``, ``enabled``,
``modes``, ``edid``); kernel ``drm_connector_enum_list`` (connector type names);
xrandr(1) and the output format of ``xrandr.c`` (x.org app/xrandr).
"""

from __future__ import annotations

import os
import re
import subprocess
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from lfd.display.edid import Edid, parse_edid
from lfd.errors import ProtocolError

__all__ = [
    "DrmConnector",
    "Geometry",
    "Monitor",
    "XMode",
    "XOutput",
    "join_monitors",
    "list_monitors",
    "normalise_output_name",
    "parse_xrandr",
    "query_xrandr",
    "read_drm_connectors",
]

DEFAULT_DRM_ROOT = Path("/sys/class/drm")

_CONNECTOR_DIR = re.compile(r"^(?P<card>card\d+)-(?P<connector>.+)$")
# Output type spellings of X drivers mapped to the kernel's (drm_connector_enum_list):
# modesetting and intel say HDMI for HDMI-A, amdgpu/radeon say DisplayPort for DP.
_KIND_ALIASES = {"HDMI": "HDMI-A", "DISPLAYPORT": "DP"}
_KERNEL_KINDS = {
    kind.upper(): kind
    for kind in (
        "VGA", "DVI-I", "DVI-D", "DVI-A", "Composite", "SVIDEO", "LVDS", "Component",
        "DIN", "DP", "HDMI-A", "HDMI-B", "TV", "eDP", "Virtual", "DSI", "DPI",
        "Writeback", "SPI", "USB", "Unknown",
    )
}  # fmt: skip
_OUTPUT_NAME = re.compile(r"^(?P<kind>[A-Za-z][A-Za-z-]*?)-?(?P<index>\d+)(?P<rest>(?:-\d+)*)$")


@dataclass(frozen=True, slots=True)
class Geometry:
    """Where an output sits on the X screen, in pixels (after rotation)."""

    x: int
    y: int
    width: int
    height: int


@dataclass(frozen=True, slots=True)
class XMode:
    """One mode an X output offers.

    Attributes
    ----------
    name : str
        Mode name as xrandr prints it (``"1920x1080"``, ``"1920x1080i"``).
    width, height : int
        Active size in pixels (unrotated).
    refresh_hz : float | None
        Refresh rate in Hz (None when X reports 0, as Xvfb does).
    current, preferred : bool
        xrandr's ``*`` (in use) and ``+`` (preferred) marks.
    """

    name: str
    width: int
    height: int
    refresh_hz: float | None
    current: bool
    preferred: bool


@dataclass(frozen=True, slots=True)
class XOutput:
    """An X11 RandR output as ``xrandr`` reports it.

    Attributes
    ----------
    name : str
        Output name (``"HDMI-1"``, ``"DP-2"``, ``"screen"`` under Xvfb).
    connection : str
        ``"connected"``, ``"disconnected"`` or ``"unknown connection"``.
    primary : bool
        True for the primary output.
    geometry : Geometry | None
        Placement on the screen; None when the output is off.
    rotation : str
        ``"normal"``, ``"left"``, ``"inverted"`` or ``"right"``.
    reflection : str | None
        ``"X axis"``, ``"Y axis"``, ``"X and Y axis"`` or None.
    physical_size_mm : tuple[int, int] | None
        (width, height) in mm as X reports it; None when not given or 0 x 0.
    modes : tuple[XMode, ...]
        Offered modes, in xrandr's order.
    edid : Edid | None
        The EDID from ``xrandr --verbose`` (None without ``--verbose`` or when absent).
    screen : int
        X screen number.
    """

    name: str
    connection: str
    primary: bool
    geometry: Geometry | None
    rotation: str
    reflection: str | None
    physical_size_mm: tuple[int, int] | None
    modes: tuple[XMode, ...]
    edid: Edid | None
    screen: int = 0

    @property
    def connected(self) -> bool:
        """True when X says a monitor is attached."""
        return self.connection == "connected"

    @property
    def preferred_mode(self) -> XMode | None:
        """The mode marked preferred (``+``), or None."""
        return next((mode for mode in self.modes if mode.preferred), None)

    @property
    def current_mode(self) -> XMode | None:
        """The mode in use (``*``), or None when the output is off."""
        return next((mode for mode in self.modes if mode.current), None)


@dataclass(frozen=True, slots=True)
class DrmConnector:
    """A kernel DRM connector from ``/sys/class/drm/card<N>-<connector>``.

    Attributes
    ----------
    name : str
        Sysfs name, ``"card0-HDMI-A-1"``.
    card : str
        ``"card0"``.
    connector : str
        ``"HDMI-A-1"``: the kernel's connector name, as the modesetting X driver uses.
    status : str | None
        ``"connected"``, ``"disconnected"``, ``"unknown"``; None when unreadable.
    enabled : bool | None
        True when a CRTC drives it (``enabled`` file); None when unreadable.
    modes : tuple[tuple[int, int], ...]
        (width, height) of each mode in the ``modes`` file, first = preferred.
    edid : Edid | None
        The parsed EDID; None when the file is empty, missing or unparseable.
    edid_problem : str | None
        Why a non-empty EDID did not parse (the ProtocolError message), else None.
    """

    name: str
    card: str
    connector: str
    status: str | None
    enabled: bool | None
    modes: tuple[tuple[int, int], ...]
    edid: Edid | None
    edid_problem: str | None = None

    @property
    def connected(self) -> bool:
        """True when the kernel says a monitor is attached."""
        return self.status == "connected"


@dataclass(frozen=True, slots=True)
class Monitor:
    """One monitor output: a DRM connector, an X output, or both joined.

    Attributes
    ----------
    name : str
        Output name: the kernel connector name (``"HDMI-A-1"``) when there is a DRM
        connector, else the X output name.
    connector : DrmConnector | None
        The kernel's view, when found.
    x_output : XOutput | None
        The X11 view, when an X display answered and an output joined.
    geometry_note : str | None
        Why :attr:`geometry` is None (no X display, Wayland, xrandr missing, no X
        output joined, output off); None when the geometry is known.
    """

    name: str
    connector: DrmConnector | None
    x_output: XOutput | None
    geometry_note: str | None = None

    @property
    def connected(self) -> bool:
        """True when the kernel or X says a monitor is attached."""
        return bool(
            (self.connector and self.connector.connected)
            or (self.x_output and self.x_output.connected)
        )

    @property
    def edid(self) -> Edid | None:
        """The EDID from sysfs, else from ``xrandr --verbose``."""
        if self.connector is not None and self.connector.edid is not None:
            return self.connector.edid
        return self.x_output.edid if self.x_output is not None else None

    @property
    def geometry(self) -> Geometry | None:
        """Placement on the X screen in pixels, or None (see :attr:`geometry_note`)."""
        return self.x_output.geometry if self.x_output is not None else None

    @property
    def primary(self) -> bool:
        """True when X marks this output primary."""
        return self.x_output is not None and self.x_output.primary

    @property
    def preferred_resolutions(self) -> tuple[tuple[int, int], ...]:
        """Distinct (width, height) this monitor names as its own mode, best first.

        The EDID's preferred timing and native resolution, X's preferred mode, and the
        first mode of the DRM ``modes`` file (the kernel lists the preferred mode first).
        """
        found: list[tuple[int, int]] = []
        edid = self.edid
        if edid is not None:
            found += [r for r in (edid.preferred_resolution, edid.native_resolution) if r]
        if self.x_output is not None and self.x_output.preferred_mode is not None:
            mode = self.x_output.preferred_mode
            found.append((mode.width, mode.height))
        if self.connector is not None and self.connector.modes:
            found.append(self.connector.modes[0])
        return tuple(dict.fromkeys(found))

    @property
    def mode_resolutions(self) -> tuple[tuple[int, int], ...]:
        """Distinct (width, height) of every mode the kernel, X or the EDID lists."""
        found: list[tuple[int, int]] = list(self.preferred_resolutions)
        if self.connector is not None:
            found += self.connector.modes
        if self.x_output is not None:
            found += [(mode.width, mode.height) for mode in self.x_output.modes]
        if self.edid is not None:
            found += [timing.resolution for timing in self.edid.detailed_timings]
        return tuple(dict.fromkeys(found))


# ----------------------------------------------------------------------------- names


def normalise_output_name(name: str) -> str:
    """Map a DRM connector or X output name to the kernel's spelling, for joining.

    Parameters
    ----------
    name
        ``"card0-HDMI-A-1"``, ``"HDMI-A-1"``, ``"HDMI-1"``, ``"HDMI1"``, ``"DisplayPort-0"``...

    Returns
    -------
    str
        ``"<KernelType>-<index>[-<more>]"``: ``"HDMI-A-1"`` for all of the first four
        above, ``"DP-0"`` for the last (the index is kept as given: a driver that
        counts from 0 does not join by name). A name that does not end in a number
        comes back without the ``card<N>-`` prefix, otherwise unchanged.

    Examples
    --------
    >>> normalise_output_name("card1-DP-2"), normalise_output_name("HDMI1")
    ('DP-2', 'HDMI-A-1')
    """
    match = _CONNECTOR_DIR.match(name)
    bare = match["connector"] if match else name
    parts = _OUTPUT_NAME.match(bare)
    if parts is None:
        return bare
    kind = parts["kind"].upper()
    kind = _KIND_ALIASES.get(kind, kind)
    kind = _KERNEL_KINDS.get(kind, parts["kind"])
    return f"{kind}-{int(parts['index'])}{parts['rest']}"


# ----------------------------------------------------------------------------- DRM


def read_drm_connectors(drm_root: Path = DEFAULT_DRM_ROOT) -> list[DrmConnector]:
    """Read every ``card<N>-<connector>`` entry under ``drm_root``.

    Parameters
    ----------
    drm_root
        The DRM class directory (``/sys/class/drm``), or a fake tree of the same shape.

    Returns
    -------
    list[DrmConnector]
        Sorted by card then connector name; empty when ``drm_root`` does not exist.
        Unreadable files give None fields rather than errors; an EDID that does not
        parse gives ``edid=None`` and the reason in ``edid_problem``.
    """
    try:
        entries = list(drm_root.iterdir())
    except OSError:
        return []
    connectors = []
    for entry in entries:
        match = _CONNECTOR_DIR.match(entry.name)
        if match is None or not entry.is_dir():
            continue
        status = _read_text(entry / "status")
        enabled_text = _read_text(entry / "enabled")
        enabled = None if enabled_text is None else enabled_text == "enabled"
        modes = _parse_mode_list(_read_text(entry / "modes") or "")
        edid, edid_problem = _read_edid(entry / "edid")
        connectors.append(
            DrmConnector(
                name=entry.name,
                card=match["card"],
                connector=match["connector"],
                status=status,
                enabled=enabled,
                modes=modes,
                edid=edid,
                edid_problem=edid_problem,
            )
        )
    return sorted(connectors, key=lambda c: (_natural_key(c.card), _natural_key(c.connector)))


def _read_text(path: Path) -> str | None:
    try:
        return path.read_text(encoding="ascii", errors="replace").strip()
    except OSError:
        return None


def _read_edid(path: Path) -> tuple[Edid | None, str | None]:
    try:
        data = path.read_bytes()
    except OSError:
        return None, None
    if not data:
        return None, None  # the kernel leaves the file empty while nothing is attached
    try:
        return parse_edid(data), None
    except ProtocolError as error:
        return None, str(error)


def _parse_mode_list(text: str) -> tuple[tuple[int, int], ...]:
    # One mode name per line, "1920x1080" or "1920x1080i"; duplicates (other rates) dropped.
    modes = []
    for line in text.splitlines():
        match = re.match(r"^\s*(\d+)x(\d+)", line)
        if match:
            modes.append((int(match[1]), int(match[2])))
    return tuple(dict.fromkeys(modes))


def _natural_key(text: str) -> tuple[str | int, ...]:
    return tuple(int(part) if part.isdigit() else part for part in re.split(r"(\d+)", text))


# ----------------------------------------------------------------------------- xrandr

_SCREEN_LINE = re.compile(r"^Screen (?P<screen>\d+):")
_OUTPUT_LINE = re.compile(
    r"^(?P<name>\S+) (?P<connection>connected|disconnected|unknown connection)(?P<rest>.*)$"
)
_GEOMETRY = re.compile(r"(?P<w>\d+)x(?P<h>\d+)\+(?P<x>-?\d+)\+(?P<y>-?\d+)")
_PHYSICAL = re.compile(r"(?P<w>\d+)mm x (?P<h>\d+)mm")
_ROTATIONS = ("normal", "left", "inverted", "right")
_REFLECTIONS = ("X and Y axis", "X axis", "Y axis")
_MODE_SIZE = re.compile(r"^(?P<w>\d+)x(?P<h>\d+)")
# Plain mode line: name then " %6.2f" rates, each followed by '*' (current) and '+'
# (preferred) or spaces.
_PLAIN_MODE_LINE = re.compile(r"^\s+(?P<name>\S+)(?P<rates>(?:\s+\d+\.\d+[* ]?\+?)+)\s*$")
_PLAIN_RATE = re.compile(r"(?P<rate>\d+\.\d+)(?P<current>\*?) ?(?P<preferred>\+?)")
# Verbose mode line: "  1920x1080 (0x46) 148.500MHz +HSync +VSync *current +preferred".
_VERBOSE_MODE_LINE = re.compile(r"^\s+(?P<name>\S+) \(0x[0-9a-fA-F]+\)\s+[\d.]+MHz(?P<flags>.*)$")
_VERBOSE_H_LINE = re.compile(r"^\s+h: width\s+(?P<width>\d+)")
_VERBOSE_V_LINE = re.compile(r"^\s+v: height\s+(?P<height>\d+).*clock\s+(?P<rate>[\d.]+)Hz")
_EDID_PROPERTY = re.compile(r"^\s+EDID:\s*$")
_HEX_LINE = re.compile(r"^\s+(?P<hex>[0-9a-fA-F]+)\s*$")


@dataclass(slots=True)
class _VerboseModeDraft:
    """A ``--verbose`` mode whose size lines (``h: width``, ``v: height``) are still to come."""

    name: str
    current: bool
    preferred: bool
    width: int | None


@dataclass(slots=True)
class _OutputDraft:
    """Mutable builder for one output while its lines are read."""

    header: XOutput  # from the output line; modes and EDID are added at the end
    modes: list[XMode]
    edid_hex: list[str]
    reading_edid: bool = False
    verbose_mode: _VerboseModeDraft | None = None


def parse_xrandr(text: str) -> list[XOutput]:
    """Parse the output of ``xrandr --query`` or ``xrandr --verbose``.

    Parameters
    ----------
    text
        What xrandr printed on stdout.

    Returns
    -------
    list[XOutput]
        One per output line, in order. Lines it does not recognise are skipped; an EDID
        property that does not parse leaves ``edid=None``.

    Examples
    --------
    >>> outputs = parse_xrandr(
    ...     "Screen 0: minimum 8 x 8, current 1536 x 2048, maximum 16384 x 16384\\n"
    ...     "DP-1 connected primary 1536x2048+0+0 left (normal left) 0mm x 0mm\\n"
    ...     "   2048x1536     60.00*+\\n"
    ... )
    >>> outputs[0].geometry, outputs[0].rotation, outputs[0].preferred_mode.width
    (Geometry(x=0, y=0, width=1536, height=2048), 'left', 2048)
    """
    outputs: list[XOutput] = []
    screen = 0
    draft: _OutputDraft | None = None

    def finish() -> None:
        if draft is not None:
            outputs.append(_finish_output(draft, screen))

    for line in text.splitlines():
        screen_match = _SCREEN_LINE.match(line)
        if screen_match:
            finish()
            draft = None
            screen = int(screen_match["screen"])
            continue
        output_match = _OUTPUT_LINE.match(line)
        if output_match:
            finish()
            draft = _OutputDraft(_parse_output_header(output_match), [], [])
            continue
        if draft is None:
            continue
        _parse_output_detail(draft, line)
    finish()
    return outputs


def _parse_output_header(match: re.Match[str]) -> XOutput:
    rest = match["rest"]
    primary = rest.startswith(" primary")
    geometry_match = _GEOMETRY.search(rest)
    geometry = None
    if geometry_match:
        geometry = Geometry(
            x=int(geometry_match["x"]),
            y=int(geometry_match["y"]),
            width=int(geometry_match["w"]),
            height=int(geometry_match["h"]),
        )
    physical_match = _PHYSICAL.search(rest)
    physical = None
    if physical_match and (int(physical_match["w"]) or int(physical_match["h"])):
        physical = (int(physical_match["w"]), int(physical_match["h"]))
    # The parenthesised list holds the *supported* rotations; the one in use is outside.
    outside = re.sub(r"\([^)]*\)", " ", rest)
    words = outside.split()
    rotation = next((word for word in words if word in _ROTATIONS), "normal")
    reflection = next((name for name in _REFLECTIONS if name in outside), None)
    return XOutput(
        name=match["name"],
        connection=match["connection"],
        primary=primary,
        geometry=geometry,
        rotation=rotation,
        reflection=reflection,
        physical_size_mm=physical,
        modes=(),
        edid=None,
    )


def _parse_output_detail(draft: _OutputDraft, line: str) -> None:
    if draft.reading_edid:
        hex_match = _HEX_LINE.match(line)
        if hex_match and line.startswith("\t\t"):
            draft.edid_hex.append(hex_match["hex"])
            return
        draft.reading_edid = False
    if _EDID_PROPERTY.match(line):
        draft.reading_edid = True
        return
    verbose_match = _VERBOSE_MODE_LINE.match(line)
    if verbose_match:
        flags = verbose_match["flags"]
        draft.verbose_mode = _VerboseModeDraft(
            name=verbose_match["name"],
            current="*current" in flags,
            preferred="+preferred" in flags,
            width=None,
        )
        return
    if draft.verbose_mode is not None:
        h_match = _VERBOSE_H_LINE.match(line)
        if h_match:
            draft.verbose_mode.width = int(h_match["width"])
            return
        v_match = _VERBOSE_V_LINE.match(line)
        if v_match:
            mode, draft.verbose_mode = draft.verbose_mode, None
            if mode.width is not None:
                rate = float(v_match["rate"])
                draft.modes.append(
                    XMode(
                        name=mode.name,
                        width=mode.width,
                        height=int(v_match["height"]),
                        refresh_hz=rate or None,
                        current=mode.current,
                        preferred=mode.preferred,
                    )
                )
            return
    if line.startswith("\t"):
        return  # a verbose property line (Identifier, CRTC, Transform, ...)
    plain_match = _PLAIN_MODE_LINE.match(line)
    if plain_match:
        size = _MODE_SIZE.match(plain_match["name"])
        if size is None:
            return  # a custom mode name that does not say its size
        for rate_match in _PLAIN_RATE.finditer(plain_match["rates"]):
            rate = float(rate_match["rate"])
            draft.modes.append(
                XMode(
                    name=plain_match["name"],
                    width=int(size["w"]),
                    height=int(size["h"]),
                    refresh_hz=rate or None,
                    current=bool(rate_match["current"]),
                    preferred=bool(rate_match["preferred"]),
                )
            )


def _finish_output(draft: _OutputDraft, screen: int) -> XOutput:
    edid: Edid | None = None
    if draft.edid_hex:
        try:
            edid = parse_edid(bytes.fromhex("".join(draft.edid_hex)))
        except (ValueError, ProtocolError):
            edid = None  # odd-length or non-EDID property: keep the output, drop the EDID
    return replace(draft.header, modes=tuple(draft.modes), edid=edid, screen=screen)


def query_xrandr(display: str, *, timeout_s: float = 5.0) -> str:
    """Run ``xrandr --verbose`` against X display ``display`` and return its stdout.

    Parameters
    ----------
    display
        An X display name, ``":0"``.
    timeout_s
        Seconds to wait for xrandr.

    Returns
    -------
    str
        xrandr's standard output.

    Raises
    ------
    FileNotFoundError
        When ``xrandr`` is not installed.
    subprocess.CalledProcessError
        When xrandr fails (for example, it cannot open the display).
    subprocess.TimeoutExpired
        When xrandr does not finish within ``timeout_s``.
    """
    environment = {**os.environ, "DISPLAY": display}
    completed = subprocess.run(
        ["xrandr", "--verbose"],
        env=environment,
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=True,
    )
    return completed.stdout


# ----------------------------------------------------------------------------- joining


def join_monitors(
    connectors: Sequence[DrmConnector],
    x_outputs: Sequence[XOutput],
    *,
    geometry_note: str | None = None,
) -> list[Monitor]:
    """Join DRM connectors with X outputs into monitors.

    Parameters
    ----------
    connectors
        From :func:`read_drm_connectors`.
    x_outputs
        From :func:`parse_xrandr`; empty when there is no X display.
    geometry_note
        Why there are no X outputs (given to monitors without one), or None.

    Returns
    -------
    list[Monitor]
        One per connector, in order (joined with its X output where one matches by EDID
        bytes, else by :func:`normalise_output_name`), then one per X output left over.
        A match must be unique: two connectors with the same EDID (identical panels
        without serial numbers) fall back to names.
    """
    remaining = list(x_outputs)
    joined: dict[int, XOutput] = {}

    # First by EDID bytes: robust across drivers' naming.
    for index, connector in enumerate(connectors):
        if connector.edid is None:
            continue
        same_edid_connectors = [
            c for c in connectors if c.edid is not None and c.edid.raw == connector.edid.raw
        ]
        if len(same_edid_connectors) != 1:
            continue
        matches = [o for o in remaining if o.edid is not None and o.edid.raw == connector.edid.raw]
        if len(matches) == 1:
            joined[index] = matches[0]
            remaining.remove(matches[0])

    # Then by name.
    for index, connector in enumerate(connectors):
        if index in joined:
            continue
        key = normalise_output_name(connector.name)
        matches = [o for o in remaining if normalise_output_name(o.name) == key]
        if len(matches) == 1:
            joined[index] = matches[0]
            remaining.remove(matches[0])

    monitors = []
    for index, connector in enumerate(connectors):
        x_output = joined.get(index)
        note = _geometry_note(x_output, geometry_note, has_x=bool(x_outputs))
        monitors.append(Monitor(connector.connector, connector, x_output, note))
    for x_output in remaining:
        note = _geometry_note(x_output, geometry_note, has_x=True)
        monitors.append(Monitor(x_output.name, None, x_output, note))
    return monitors


def _geometry_note(x_output: XOutput | None, note: str | None, *, has_x: bool) -> str | None:
    if x_output is not None:
        return None if x_output.geometry is not None else "the X output is off (no mode set)"
    if note is not None:
        return note
    if has_x:
        return "no X output matches this connector (by EDID or name)"
    return "no X outputs were reported"


def list_monitors(
    drm_root: Path = DEFAULT_DRM_ROOT,
    x_display: str | None = None,
    *,
    run_xrandr: Callable[[str], str] = query_xrandr,
) -> list[Monitor]:
    """List the monitor outputs of this machine, with EDIDs and X11 geometry.

    Parameters
    ----------
    drm_root
        The DRM class directory; a fake tree in tests.
    x_display
        X display to ask for geometry. None: ``$DISPLAY`` if set. ``""``: do not ask X.
    run_xrandr
        Returns xrandr's output for a display name (:func:`query_xrandr`); tests and
        other platforms may pass their own.

    Returns
    -------
    list[Monitor]
        Connectors first (see :func:`join_monitors`). Never raises for a missing X
        display, a missing xrandr, a Wayland session or an unreadable sysfs: the
        geometry is then None and :attr:`Monitor.geometry_note` says why.
    """
    connectors = read_drm_connectors(drm_root)
    display = os.environ.get("DISPLAY", "") if x_display is None else x_display
    x_outputs: list[XOutput] = []
    note: str | None = None
    if not display:
        if os.environ.get("WAYLAND_DISPLAY"):
            note = (
                "Wayland session without an X display: output geometry is unknown "
                "(lfd reads geometry from X11 only)"
            )
        else:
            note = "no X display (DISPLAY is not set): output geometry is unknown"
    else:
        try:
            x_outputs = parse_xrandr(run_xrandr(display))
        except FileNotFoundError:
            note = "xrandr is not installed (Debian: x11-xserver-utils): geometry unknown"
        except subprocess.CalledProcessError as error:
            reason = _first_line(error.stderr) or f"exit status {error.returncode}"
            note = f"xrandr failed on display {display!r}: {reason}"
        except subprocess.TimeoutExpired:
            note = f"xrandr did not answer on display {display!r}"
        except OSError as error:
            note = f"xrandr could not run: {error}"
        if not x_outputs and note is None:
            note = f"xrandr reported no outputs on display {display!r}"
    return join_monitors(connectors, x_outputs, geometry_note=note)


def _first_line(text: str | bytes | None) -> str:
    if isinstance(text, bytes):
        text = text.decode(errors="replace")
    return next((line.strip() for line in (text or "").splitlines() if line.strip()), "")
