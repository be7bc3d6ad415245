"""The tone patterns (grey and per-channel ramps, a bracketing wedge) and their simulated photos.

Tone is measured in 2D mode: every frame is a **flat field** (all subpixels of a channel
at one code), so the lens only magnifies and the photo of a lenticular panel is as flat
as any panel's (calibration-notes.md §4.3, item 5). Frames (``<name>.png``, native size,
shown 1:1; captures are matched by file stem):

- ``tone-markers``: the ChArUco board (:mod:`calibration.markers`): where the panel is.
- ``tone-black``: every channel at 0 (the reference the ramps are measured from).
- ``tone-<channel>-<code>``: ``grey`` (R = G = B) and ``red``, ``green``, ``blue`` (the
  other two at 0) at ``levels`` codes ``round(255·k/(levels − 1))``, ``k ≥ 1``; the
  frames at 255 are each channel's white.
- ``tone-bracket-<k>``: the same wedge image (grey patches whose light spans three
  decades), photographed at the relative exposure times ``brackets[k]``: the camera's
  response is recovered from them (:mod:`calibration.camera_response`, Debevec &
  Malik 1997) when it is not known.

``tone_manifest.json`` says what each frame is. A manifest may carry a ``compensation``
(a measured :class:`~lfd.profiles.model.ToneResponse` and a target curve): its ramps are
then drawn pre-compensated with :func:`conversion.tone.apply_tone_response`, the frames
to re-capture for verification (:func:`calibration.tone.verify_tone`).

Public API
----------
- :class:`ToneManifest` (``names``, ``ramp_names``, ``bracket_names``, ``to_dict``,
  ``from_dict``, ``read``, ``with_compensation``)
- :func:`design_tone_patterns` ``(profile, *, levels=16, brackets=DEFAULT_BRACKETS)``
- :func:`render_tone_pattern`, :func:`iter_tone_patterns`, :func:`write_tone_patterns`
- :func:`simulate_tone_frames` ``(manifest, profile, camera, optics, *, panel_light=None)``
- :func:`simulate_tone_captures` ``(profile, patterns_dir, out_dir, camera, optics)``
- :data:`TONE_MANIFEST_NAME`, :data:`CHANNELS`, :data:`DEFAULT_BRACKETS`

References
----------
calibration-notes.md §4.3 (tone with a camera); P. Debevec, J. Malik, "Recovering high
dynamic range radiance maps from photographs", SIGGRAPH 1997 (bracketing).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from calibration.camera import (
    CameraConfig,
    PanelOptics,
    camera_focal_px,
    camera_homography,
    camera_viewpoint,
)
from calibration.markers import BoardSpec, render_markers
from calibration.phase import LensPlane
from conversion.imageio import read_image, write_image
from lfd.errors import InputError
from lfd.profiles.io import atomic_write_text
from lfd.profiles.model import DisplayProfile, ToneResponse, profile_from_dict
from lfd.profiles.render import render_parameters

__all__ = [
    "CHANNELS",
    "DEFAULT_BRACKETS",
    "TONE_MANIFEST_NAME",
    "ToneManifest",
    "design_tone_patterns",
    "iter_tone_patterns",
    "render_tone_pattern",
    "simulate_tone_captures",
    "simulate_tone_frames",
    "write_tone_patterns",
]

TONE_MANIFEST_NAME = "tone_manifest.json"
TONE_MANIFEST_FORMAT = "lfd-tone-patterns"
TONE_MANIFEST_VERSION = 1

#: Ramps: grey (R = G = B) and each primary alone.
CHANNELS = ("grey", "red", "green", "blue")
_CHANNEL_MASK = {
    "grey": (1, 1, 1),
    "red": (1, 0, 0),
    "green": (0, 1, 0),
    "blue": (0, 0, 1),
}

#: Relative exposure times of the bracketing frames: 11 steps of √2 (a range of 32×).
DEFAULT_BRACKETS = tuple(2.0 ** (k / 2) for k in range(-5, 6))

#: Wedge: patches whose light (for a gamma 2.2 panel) is log-spaced over 3 decades.
_WEDGE_GRID = (8, 6)


@dataclass(frozen=True)
class ToneManifest:
    """What the tone frames are: the panel, the ramp codes, the board, the brackets.

    Attributes
    ----------
    profile
        The profile of the panel shown on (its size; its lens only sizes the board).
    levels
        The ramp codes, ascending, from 0 to 255.
    board
        The ChArUco board of ``tone-markers``.
    brackets
        Relative exposure times of ``tone-bracket-<k>`` (empty: no bracketing).
    compensation
        ``(tone, target)`` when the ramps are drawn pre-compensated (verification).
    """

    profile: DisplayProfile
    levels: tuple[int, ...]
    board: BoardSpec
    brackets: tuple[float, ...] = DEFAULT_BRACKETS
    compensation: tuple[ToneResponse, str] | None = None
    created: str = field(default_factory=lambda: datetime.now(UTC).isoformat())

    def ramp_names(self, channel: str) -> tuple[str, ...]:
        """``tone-<channel>-<code>`` for every code above 0."""
        return tuple(f"tone-{channel}-{code:03d}" for code in self.levels[1:])

    def bracket_names(self) -> tuple[str, ...]:
        """``tone-bracket-<k>`` for every exposure time."""
        return tuple(f"tone-bracket-{k}" for k in range(len(self.brackets)))

    def names(self) -> tuple[str, ...]:
        """Every frame's name, in showing order."""
        ramps = tuple(n for channel in CHANNELS for n in self.ramp_names(channel))
        return ("tone-markers", "tone-black", *ramps, *self.bracket_names())

    def with_compensation(self, tone: ToneResponse, target: str = "srgb") -> ToneManifest:
        """The same frames with the ramps pre-compensated for ``tone`` (verification)."""
        from conversion.tone import target_eotf

        target_eotf(np.zeros(1), target)  # validates the name
        return dataclasses.replace(self, compensation=(tone, target), brackets=())

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (``tone_manifest.json``)."""
        frames: list[dict[str, Any]] = [
            {"name": "tone-markers", "file": "tone-markers.png", "kind": "charuco"},
            {"name": "tone-black", "file": "tone-black.png", "kind": "flat", "code": [0, 0, 0]},
        ]
        for channel in CHANNELS:
            mask = _CHANNEL_MASK[channel]
            for code, name in zip(self.levels[1:], self.ramp_names(channel), strict=True):
                frames.append(
                    {
                        "name": name,
                        "file": f"{name}.png",
                        "kind": "ramp",
                        "channel": channel,
                        "code": [code * m for m in mask],
                    }
                )
        for name, time in zip(self.bracket_names(), self.brackets, strict=True):
            frames.append(
                {"name": name, "file": "tone-wedge.png", "kind": "bracket", "exposure": time}
            )
        panel = self.profile.panel
        compensation = None
        if self.compensation is not None:
            tone, target = self.compensation
            compensation = {"target": target, "tone": tone.model_dump(mode="json")}
        return {
            "format": TONE_MANIFEST_FORMAT,
            "version": TONE_MANIFEST_VERSION,
            "created": self.created,
            "panel": {"width": panel.width, "height": panel.height, "dpi": panel.dpi},
            "profile": json.loads(self.profile.to_json()),
            "levels": list(self.levels),
            "brackets": list(self.brackets),
            "markers": self.board.to_dict(),
            "compensation": compensation,
            "frames": frames,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str | None = None) -> ToneManifest:
        """Read a tone manifest's data.

        Raises
        ------
        InputError
            Not an lfd tone manifest, a newer version, or malformed.
        """
        if not isinstance(data, dict) or data.get("format") != TONE_MANIFEST_FORMAT:
            raise InputError(
                "not an lfd tone pattern manifest (run `lfd calibrate tone patterns`)", path=source
            )
        if data.get("version") != TONE_MANIFEST_VERSION:
            raise InputError(
                f"tone manifest version {data.get('version')!r} is not supported", path=source
            )
        try:
            profile = profile_from_dict(data["profile"], source=source)
            levels = tuple(int(v) for v in data["levels"])
            brackets = tuple(float(t) for t in data.get("brackets", ()))
            board = BoardSpec.from_dict(data["markers"])
            compensation = None
            if data.get("compensation"):
                tone = ToneResponse.model_validate(data["compensation"]["tone"])
                compensation = (tone, str(data["compensation"]["target"]))
        except (KeyError, TypeError, ValueError) as error:
            raise InputError(f"malformed tone manifest ({error!r})", path=source) from None
        _check_levels(levels)
        return cls(profile, levels, board, brackets, compensation, str(data.get("created", "")))

    @classmethod
    def read(cls, folder: str | os.PathLike[str]) -> ToneManifest:
        """Read ``<folder>/tone_manifest.json``."""
        path = Path(folder) / TONE_MANIFEST_NAME
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except OSError as error:
            raise InputError(
                f"cannot read the tone manifest: {error.strerror or error} (run `lfd calibrate "
                "tone patterns` first)",
                path=str(path),
            ) from None
        except json.JSONDecodeError as error:
            raise InputError(f"not valid JSON: {error}", path=str(path)) from None
        return cls.from_dict(data, source=str(path))


def _check_levels(levels: tuple[int, ...]) -> None:
    if (
        len(levels) < 3
        or levels[0] != 0
        or levels[-1] != 255
        or any(b <= a for a, b in itertools.pairwise(levels))
    ):
        raise InputError(f"tone levels must rise from 0 to 255 in ≥ 3 steps, not {levels}")


def design_tone_patterns(
    profile: DisplayProfile,
    *,
    levels: int = 16,
    brackets: tuple[float, ...] = DEFAULT_BRACKETS,
) -> ToneManifest:
    """The tone frames for a panel of ``profile``'s size.

    Parameters
    ----------
    profile
        The panel (size; the lens sizes the board's squares).
    levels
        Codes per ramp, 3..256, spaced ``round(255·k/(levels − 1))`` (16: every 17 codes).
    brackets
        Relative exposure times for recovering the camera's response (≥ 3 distinct,
        or empty to skip bracketing when the camera's curve is known).

    Raises
    ------
    InputError
        ``levels`` outside 3..256, or fewer than 3 / non-positive / repeated brackets.
    """
    if not 3 <= levels <= 256:
        raise InputError(f"levels must be 3..256 codes per ramp, not {levels}")
    times = tuple(float(t) for t in brackets)
    if times and (len(times) < 3 or min(times) <= 0 or len(set(times)) != len(times)):
        raise InputError(f"brackets must be ≥ 3 distinct positive exposure times, not {times}")
    codes = tuple(round(255 * k / (levels - 1)) for k in range(levels))
    params = render_parameters(profile)
    period = LensPlane.from_params(params).period_x(params.width)
    board = BoardSpec.for_panel(params.width, params.height, period)
    return ToneManifest(profile, codes, board, times)


def _wedge(width: int, height: int) -> NDArray[np.uint8]:
    """The bracketing wedge: ``8 × 6`` grey patches, light log-spaced 0.001..1 (γ 2.2), and 0."""
    columns, rows = _WEDGE_GRID
    light = np.concatenate([[0.0], np.geomspace(1e-3, 1.0, columns * rows - 1)])
    codes = np.rint(255 * light ** (1 / 2.2)).astype(np.uint8)
    xs = np.arange(width) * columns // width
    ys = np.arange(height) * rows // height
    index = ys[:, None] * columns + xs[None, :]
    return np.repeat(codes[index][:, :, None], 3, axis=2)


def _code_of(manifest: ToneManifest, name: str) -> tuple[int, int, int] | None:
    if name == "tone-black":
        return (0, 0, 0)
    parts = name.split("-")
    if len(parts) == 3 and parts[0] == "tone" and parts[1] in _CHANNEL_MASK:
        try:
            code = int(parts[2])
        except ValueError:
            return None
        if code in manifest.levels[1:]:
            mask = _CHANNEL_MASK[parts[1]]
            return (code * mask[0], code * mask[1], code * mask[2])
    return None


def render_tone_pattern(manifest: ToneManifest, name: str) -> NDArray[np.uint8]:
    """The frame called ``name``, ``(H, W, 3)`` uint8 RGB (pre-compensated when the manifest says).

    Raises
    ------
    InputError
        No frame has that name.
    """
    panel = manifest.profile.panel
    width, height = panel.width, panel.height
    if name == "tone-markers":
        grey = render_markers(manifest.board, width, height)
        return np.repeat(grey[:, :, None], 3, axis=2)
    if name in manifest.bracket_names() or name == "tone-wedge":
        return _wedge(width, height)
    code = _code_of(manifest, name)
    if code is None:
        raise InputError(f"no tone frame named {name!r} (known: {', '.join(manifest.names())})")
    pixel = np.array(code, dtype=np.uint8)[None, None, :]
    if manifest.compensation is not None:
        from conversion.tone import apply_tone_response

        tone, target = manifest.compensation
        pixel = apply_tone_response(pixel, tone, target=target)
    return np.broadcast_to(pixel, (height, width, 3)).copy()


def iter_tone_patterns(manifest: ToneManifest) -> Iterator[tuple[str, NDArray[np.uint8]]]:
    """Every frame in showing order, ``(name, (H, W, 3) uint8)`` (the wedge once per bracket)."""
    wedge: NDArray[np.uint8] | None = None
    for name in manifest.names():
        if name.startswith("tone-bracket-"):
            wedge = render_tone_pattern(manifest, name) if wedge is None else wedge
            yield name, wedge
        else:
            yield name, render_tone_pattern(manifest, name)


def write_tone_patterns(
    profile: DisplayProfile,
    out_dir: str | os.PathLike[str],
    *,
    levels: int = 16,
    brackets: tuple[float, ...] = DEFAULT_BRACKETS,
    compensation: tuple[ToneResponse, str] | None = None,
) -> ToneManifest:
    """Design the tone frames and write them (``<name>.png``, ``tone-wedge.png``) and the manifest.

    ``compensation = (tone, target)`` writes the verification frames instead: the ramps
    pre-compensated for a measured response, no bracketing.
    """
    manifest = design_tone_patterns(profile, levels=levels, brackets=brackets)
    if compensation is not None:
        manifest = manifest.with_compensation(*compensation)
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    for name in manifest.names():
        if not name.startswith("tone-bracket-"):
            write_image(folder / f"{name}.png", render_tone_pattern(manifest, name))
    if manifest.brackets:
        write_image(folder / "tone-wedge.png", _wedge(profile.panel.width, profile.panel.height))
    atomic_write_text(folder / TONE_MANIFEST_NAME, json.dumps(manifest.to_dict(), indent=2) + "\n")
    return manifest


# --------------------------------------------------------------------------- simulation

#: A panel's light per channel: normalised codes ``(..., 3)`` → relative light ``(..., 3)``.
PanelLight = Callable[[NDArray[np.float64]], NDArray[np.float64]]


def _exposures(manifest: ToneManifest) -> dict[str, float]:
    return dict(zip(manifest.bracket_names(), manifest.brackets, strict=True))


def simulate_tone_frames(
    manifest: ToneManifest,
    profile: DisplayProfile,
    camera: CameraConfig,
    optics: PanelOptics,
    *,
    panel_light: PanelLight | None = None,
    patterns: dict[str, NDArray[np.uint8]] | None = None,
) -> dict[str, NDArray[np.uint8] | NDArray[np.uint16]]:
    """Photograph every tone frame in memory with the simulator: ``{name: photo}``.

    Parameters
    ----------
    manifest, profile, camera, optics
        As :func:`calibration.simulate.simulate_frames` (``profile`` is the true one).
    panel_light
        Optional per-channel panel response for the flat frames (a panel whose channels
        differ, for tests and the benchmark): normalised codes ``(..., 3)`` → light
        ``(..., 3)`` relative to white; the light is then ``b + (1 − b)·panel_light``
        with the optics' black level ``b``. Default: the optics' ``gamma`` (the
        simulator's own panel). A flat field is flat through any lens, so this is exact.
    patterns
        Frames by name (default: rendered from the manifest).

    Notes
    -----
    Bracket frames are photographed at ``camera.exposure × brackets[k]``.
    """
    from calibration.simulate import LensResponse, photograph

    panel = profile.panel
    homography = camera_homography(
        camera, panel.width, panel.height, panel.dpi, optics.nominal_distance_mm
    )
    focal = camera_focal_px(
        camera, panel.width, panel.height, panel.dpi, optics.nominal_distance_mm
    )
    response = LensResponse.build(profile, optics, camera_viewpoint(camera))
    exposures = _exposures(manifest)
    source = patterns.items() if patterns is not None else iter_tone_patterns(manifest)
    out: dict[str, NDArray[np.uint8] | NDArray[np.uint16]] = {}
    for name, image in source:
        first = image[0, 0]
        if panel_light is not None and (image == first).all():
            light = panel_light(first.astype(np.float64) / 255.0)
            black = optics.black_level
            value = (black + (1 - black) * np.asarray(light, dtype=np.float64)).astype(np.float32)
            radiance = np.broadcast_to(value, image.shape).copy()
        else:
            radiance = response.radiance(image)
        shot = camera
        if name in exposures:
            shot = dataclasses.replace(camera, exposure=camera.exposure * exposures[name])
        out[name] = photograph(radiance, homography, shot, seed_key=name, focal_px=focal)
    return out


def simulate_tone_captures(
    profile: DisplayProfile,
    patterns_dir: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    camera: CameraConfig | None = None,
    optics: PanelOptics | None = None,
) -> list[str]:
    """Photograph a tone pattern folder as shown on the panel ``profile``; write the photos.

    Writes ``<out_dir>/<name>.png`` (or ``.jpg``) per frame and ``tone_truth.json`` (the
    camera, the optics and the true panel curve). Returns the file names.

    Raises
    ------
    InputError
        No tone manifest, a missing pattern file, or a panel of another size.
    """
    camera = camera or CameraConfig()
    optics = optics or PanelOptics()
    manifest = ToneManifest.read(patterns_dir)
    assumed, panel = manifest.profile.panel, profile.panel
    if (assumed.width, assumed.height) != (panel.width, panel.height):
        raise InputError(
            f"the tone patterns are for a {assumed.width}x{assumed.height} panel, the true "
            f"profile is {panel.width}x{panel.height}"
        )
    patterns: dict[str, NDArray[np.uint8]] = {}
    for name in manifest.names():
        stem = "tone-wedge" if name.startswith("tone-bracket-") else name
        file = Path(patterns_dir) / f"{stem}.png"
        if not file.is_file():
            raise InputError("tone pattern listed in the manifest is missing", path=str(file))
        patterns[name] = read_image(file)
    frames = simulate_tone_frames(manifest, profile, camera, optics, patterns=patterns)
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    files = []
    for name, photo in frames.items():
        path = folder / f"{name}{camera.extension}"
        write_image(path, photo, quality=camera.jpeg_quality)
        files.append(path.name)
    truth = {
        "panel_curve": optics.gamma,
        "black_level": optics.black_level,
        "camera": camera.to_dict(),
        "optics": optics.to_dict(),
        "files": files,
        "brackets": list(manifest.brackets),
    }
    atomic_write_text(folder / "tone_truth.json", json.dumps(truth, indent=2) + "\n")
    return files


def nominal_exposure_note(brackets: tuple[float, ...]) -> str:
    """One line for users: how to take the bracketing photos."""
    if not brackets:
        return "no bracketing frames (the camera's curve must be known)"
    stops = [math.log2(t) for t in brackets]
    return (
        f"photograph tone-wedge.png {len(brackets)} times as tone-bracket-0..{len(brackets) - 1}, "
        f"exposure {min(stops):+.1f} to {max(stops):+.1f} stops from the ramps' exposure"
    )
