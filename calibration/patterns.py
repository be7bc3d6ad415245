"""The patterns to show on the panel, and ``manifest.json`` that says what each is.

Fringe (moiré) patterns are built from an *assumed* lens plane ``A = (P_a, Q_a, c_a)``
(:mod:`calibration.phase`): every output subpixel shows::

    I_j = ½ + ½·cos(2π·z_A + ψ_j),   ψ_j = 2πj/N,  j = 0..N−1                     (1)

encoded with the assumed panel tone curve so the emitted *light* is that sinusoid.
Through the true lens ``T`` a viewer sees, at each lenticule, the subpixels of phase
``z_T ≈ z_s`` (the seen phase, 0.5 at the nominal position), hence the moiré::

    Φ/2π = z_s + z_A − z_T = z_s + (P_a − P)·u + (Q_a − Q)·v − (c_a − c)         (2)

(calibration-notes.md §2.2 with ``k = 1``: the fringe frequency vector is the difference
of the assumed and true lens frequency vectors, magnifying lens errors 100–1000×), and
the N phase shifts give Φ per point (§2.3), which fixes the centre. Three sets:

- ``coarse``: ``Q_a = 0`` (no slant), so the fringes measure the slant with its sign
  whatever the assumed slope (a template's slope can have the wrong sign);
- ``fine``: the assumed profile itself (low-frequency fringes, the most magnification);
- ``fine2``: the assumed profile plus ``(ΔP, ΔQ) = (+4, +2)`` periods across the panel,
  a second assumed pitch and slant: its fringes must move by that known amount, which
  resolves the sign and catches mislabelled or reordered captures.

Also ``black`` and ``white`` (flat fields) and ``markers`` (a ChArUco board,
:mod:`calibration.markers`). Files are ``<name>.png`` (8-bit RGB, native resolution,
to be shown 1:1); captures are matched to them by file stem.

Public API
----------
- :class:`FringeSet`, :class:`PatternManifest` (``to_dict``/``from_dict``, ``read``)
- :func:`design_patterns` ``(profile, *, steps=4, encoding="gamma:2.2") -> PatternManifest``
- :func:`render_pattern` ``(manifest, name) -> (H, W, 3) uint8``;
  :func:`iter_patterns` ``(manifest) -> iterator of (name, image)``
- :func:`write_patterns` ``(profile, out_dir, **kw) -> PatternManifest``
- :data:`MANIFEST_NAME`

References
----------
I. Amidror, *The Theory of the Moiré Phenomenon* (vector rule); calibration-notes.md
§2.2–2.3.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from calibration.markers import BoardSpec, render_markers
from calibration.phase import LensPlane, subpixel_z
from calibration.transfer import check_curve, encode
from conversion.imageio import write_image
from lfd.errors import InputError
from lfd.profiles.io import atomic_write_text
from lfd.profiles.model import DisplayProfile, profile_from_dict
from lfd.profiles.render import RenderParameters, render_parameters

__all__ = [
    "MANIFEST_NAME",
    "FringeSet",
    "PatternManifest",
    "design_patterns",
    "iter_patterns",
    "render_pattern",
    "write_patterns",
]

MANIFEST_NAME = "manifest.json"
MANIFEST_FORMAT = "lfd-calibration-patterns"
MANIFEST_VERSION = 1

#: The second fine set's offset from the assumed plane, lens periods across the panel.
FINE2_OFFSET = (4.0, 2.0)

#: Rows rendered at once (bounds the float64 temporaries).
_ROWS = 256


@dataclass(frozen=True, slots=True)
class FringeSet:
    """One phase-shifted fringe sequence: its assumed plane and its frames.

    Attributes
    ----------
    name
        ``coarse``, ``fine`` or ``fine2``.
    assumed
        The plane the frames are built from, equation (1).
    steps
        Number of phase shifts N (frame ``j`` shifts by ``ψ_j = 2πj/N``).
    purpose
        One line for people reading the manifest.
    """

    name: str
    assumed: LensPlane
    steps: int
    purpose: str = ""

    @property
    def shifts(self) -> tuple[float, ...]:
        """``ψ_j = 2πj/N``, radians."""
        return tuple(2 * math.pi * j / self.steps for j in range(self.steps))

    def frame_names(self) -> tuple[str, ...]:
        """``<set>-0`` … ``<set>-(N−1)``: the file stems of its frames."""
        return tuple(f"{self.name}-{j}" for j in range(self.steps))


@dataclass(frozen=True)
class PatternManifest:
    """What was shown: the assumed profile, the fringe sets, the board, the flat fields."""

    profile: DisplayProfile
    sets: tuple[FringeSet, ...]
    board: BoardSpec
    encoding: str = "gamma:2.2"
    created: str = field(default_factory=lambda: datetime.now(UTC).isoformat())

    @property
    def params(self) -> RenderParameters:
        """Render parameters of the assumed profile (panel size, subpixel layout)."""
        return render_parameters(self.profile)

    def names(self) -> tuple[str, ...]:
        """File stems of every pattern, in showing order."""
        fringe = tuple(name for s in self.sets for name in s.frame_names())
        return ("black", "white", "markers", *fringe)

    def fringe_set(self, name: str) -> FringeSet:
        """The set called ``name``."""
        for fringe_set in self.sets:
            if fringe_set.name == name:
                return fringe_set
        raise KeyError(name)

    def to_dict(self) -> dict[str, Any]:
        """The manifest as JSON-ready data (``manifest.json``)."""
        panel = self.profile.panel
        patterns: list[dict[str, Any]] = [
            {"name": "black", "file": "black.png", "kind": "flat", "level": 0.0},
            {"name": "white", "file": "white.png", "kind": "flat", "level": 1.0},
            {"name": "markers", "file": "markers.png", "kind": "charuco"},
        ]
        sets = []
        for s in self.sets:
            pitch, slope, center = (
                s.assumed.to_lens_values(
                    panel.width, panel.height, panel.dpi, self.profile.lens.flip_image_x
                )
                if s.assumed.q != 0
                else (math.nan, math.inf, s.assumed.center)
            )
            sets.append(
                {
                    "name": s.name,
                    "steps": s.steps,
                    "purpose": s.purpose,
                    "plane": {"p": s.assumed.p, "q": s.assumed.q, "center": s.assumed.center},
                    "lens": {
                        "pitch": None if math.isnan(pitch) else pitch,
                        "slope": None if math.isinf(slope) else slope,
                        "center": center,
                    },
                }
            )
            for j, (name, shift) in enumerate(zip(s.frame_names(), s.shifts, strict=True)):
                patterns.append(
                    {
                        "name": name,
                        "file": f"{name}.png",
                        "kind": "fringe",
                        "set": s.name,
                        "step": j,
                        "shift_rad": shift,
                    }
                )
        return {
            "format": MANIFEST_FORMAT,
            "version": MANIFEST_VERSION,
            "created": self.created,
            "encoding": self.encoding,
            "panel": {"width": panel.width, "height": panel.height, "dpi": panel.dpi},
            "profile": json.loads(self.profile.to_json()),
            "markers": self.board.to_dict(),
            "sets": sets,
            "patterns": patterns,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str | None = None) -> PatternManifest:
        """Read a manifest's data.

        Raises
        ------
        InputError
            Not an lfd pattern manifest, a newer version, or missing fields.
        """
        if not isinstance(data, dict) or data.get("format") != MANIFEST_FORMAT:
            raise InputError("not an lfd calibration pattern manifest", path=source)
        if data.get("version") != MANIFEST_VERSION:
            raise InputError(
                f"manifest version {data.get('version')!r} is not supported (this lfd reads "
                f"{MANIFEST_VERSION})",
                path=source,
            )
        try:
            profile = profile_from_dict(data["profile"], source=source)
            sets = tuple(
                FringeSet(
                    s["name"],
                    LensPlane(
                        float(s["plane"]["p"]), float(s["plane"]["q"]), float(s["plane"]["center"])
                    ),
                    int(s["steps"]),
                    s.get("purpose", ""),
                )
                for s in data["sets"]
            )
            board = BoardSpec.from_dict(data["markers"])
            encoding = check_curve(str(data.get("encoding", "gamma:2.2")))
        except (KeyError, TypeError, ValueError, IndexError) as error:
            raise InputError(f"malformed manifest ({error!r})", path=source) from None
        return cls(profile, sets, board, encoding, str(data.get("created", "")))

    @classmethod
    def read(cls, folder: str | os.PathLike[str]) -> PatternManifest:
        """Read ``<folder>/manifest.json``."""
        path = Path(folder) / MANIFEST_NAME
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except OSError as error:
            raise InputError(
                f"cannot read the pattern manifest: {error.strerror or error} (run `lfd "
                "calibrate patterns` first)",
                path=str(path),
            ) from None
        except json.JSONDecodeError as error:
            raise InputError(f"not valid JSON: {error}", path=str(path)) from None
        return cls.from_dict(data, source=str(path))


def design_patterns(
    profile: DisplayProfile, *, steps: int = 4, encoding: str = "gamma:2.2"
) -> PatternManifest:
    """The pattern sets for measuring a panel whose lens is roughly ``profile``'s.

    Parameters
    ----------
    profile
        The assumed profile (a model template, or an earlier calibration for a finer pass).
    steps
        Phase shifts per fringe set, N ≥ 3 (calibration-notes.md §2.3; 4 is typical).
    encoding
        The panel tone curve assumed when encoding the sinusoids (``"gamma:2.2"``).

    Raises
    ------
    InputError
        ``steps`` below 3 or above 16, or an unknown tone curve.
    """
    if not 3 <= steps <= 16:
        raise InputError(f"steps must be 3..16 phase shifts, not {steps}")
    check_curve(encoding)
    params = render_parameters(profile)
    plane = LensPlane.from_params(params)
    sign = math.copysign(1.0, plane.p)
    sets = (
        FringeSet(
            "coarse",
            LensPlane(plane.p, 0.0, plane.center),
            steps,
            "assumed pitch, no slant: measures the slant (and its sign) from any start",
        ),
        FringeSet("fine", plane, steps, "the assumed profile: the most magnified fringes"),
        FringeSet(
            "fine2",
            LensPlane(plane.p + sign * FINE2_OFFSET[0], plane.q + FINE2_OFFSET[1], plane.center),
            steps,
            "second assumed pitch and slant: resolves the sign, checks consistency",
        ),
    )
    board = BoardSpec.for_panel(params.width, params.height, plane.period_x(params.width))
    return PatternManifest(profile, sets, board, encoding)


def _flat_and_markers(manifest: PatternManifest, name: str) -> NDArray[np.uint8] | None:
    params = manifest.params
    shape = (params.height, params.width, 3)
    if name == "black":
        return np.zeros(shape, dtype=np.uint8)
    if name == "white":
        return np.full(shape, 255, dtype=np.uint8)
    if name == "markers":
        grey = render_markers(manifest.board, params.width, params.height)
        return np.repeat(grey[:, :, None], 3, axis=2)
    return None


#: Phase resolution of the fringe tables: 2**16 steps per lens period.
_PHASE_STEPS = 1 << 16


def _set_phase(manifest: PatternManifest, fringe_set: FringeSet) -> NDArray[np.uint16]:
    """``frac(z_A)`` of every output subpixel in units of 2⁻¹⁶ period, ``(H, W, 3)`` uint16."""
    params = manifest.params
    phase = np.empty((params.height, params.width, 3), dtype=np.uint16)
    for start in range(0, params.height, _ROWS):
        rows = slice(start, min(start + _ROWS, params.height))
        z = subpixel_z(params, fringe_set.assumed, rows)
        steps = np.rint((z - np.floor(z)) * _PHASE_STEPS).astype(np.int64)
        phase[rows] = (steps % _PHASE_STEPS).astype(np.uint16)
    return phase


def _fringe(
    manifest: PatternManifest, phase: NDArray[np.uint16], shift: float
) -> NDArray[np.uint8]:
    """Equation (1) for one shift: light ``½ + ½cos(2π·z + ψ)``, encoded, 8-bit.

    Tabulated over the phase (2¹⁶ steps a period, ≤ 0.01 code of error); the shift is
    added in table steps, wrapping in uint16 arithmetic.
    """
    turns = np.arange(_PHASE_STEPS, dtype=np.float64) / _PHASE_STEPS
    light = 0.5 + 0.5 * np.cos(2 * np.pi * turns)
    table = np.rint(encode(light, manifest.encoding) * 255).astype(np.uint8)
    offset = np.uint16(round(shift / (2 * np.pi) * _PHASE_STEPS) % _PHASE_STEPS)
    return table[phase + offset]


def iter_patterns(manifest: PatternManifest) -> Iterator[tuple[str, NDArray[np.uint8]]]:
    """Every pattern of a manifest in showing order, ``(name, (H, W, 3) uint8)``."""
    for name in ("black", "white", "markers"):
        image = _flat_and_markers(manifest, name)
        assert image is not None
        yield name, image
    for fringe_set in manifest.sets:
        phase = _set_phase(manifest, fringe_set)
        for name, shift in zip(fringe_set.frame_names(), fringe_set.shifts, strict=True):
            yield name, _fringe(manifest, phase, shift)


def render_pattern(manifest: PatternManifest, name: str) -> NDArray[np.uint8]:
    """The pattern image called ``name``, ``(H, W, 3)`` uint8 RGB, equation (1) for fringes.

    Raises
    ------
    InputError
        No pattern has that name.
    """
    image = _flat_and_markers(manifest, name)
    if image is not None:
        return image
    set_name, _, step = name.rpartition("-")
    try:
        fringe_set = manifest.fringe_set(set_name)
        shift = fringe_set.shifts[int(step)]
    except (KeyError, ValueError, IndexError):
        raise InputError(
            f"no pattern named {name!r} (known: {', '.join(manifest.names())})"
        ) from None
    return _fringe(manifest, _set_phase(manifest, fringe_set), shift)


def write_patterns(
    profile: DisplayProfile,
    out_dir: str | os.PathLike[str],
    *,
    steps: int = 4,
    encoding: str = "gamma:2.2",
) -> PatternManifest:
    """Design the patterns for ``profile`` and write them with ``manifest.json``.

    Returns
    -------
    PatternManifest
        What was written (``<out_dir>/<name>.png`` for each name, then the manifest).

    Raises
    ------
    InputError
        Bad settings, or a file that cannot be written.
    """
    manifest = design_patterns(profile, steps=steps, encoding=encoding)
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    for name, image in iter_patterns(manifest):
        write_image(folder / f"{name}.png", image)
    atomic_write_text(folder / MANIFEST_NAME, json.dumps(manifest.to_dict(), indent=2) + "\n")
    return manifest
