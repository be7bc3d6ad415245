"""Live calibration: show each pattern on the panel, photograph it, solve, refine, store.

The loop (:func:`calibrate_live`) needs two things:

- a **presenter** that puts a frame on the panel and returns once it is on screen:
  :class:`WindowPresenter` (lfd's full-screen 1:1 output window,
  :class:`lfd.output.window.PanelWindow`), or :class:`HeadlessPresenter` (no window:
  only for a simulated camera, which is told what "is on screen");
- a **camera** with OpenCV's ``VideoCapture`` interface (``isOpened``, ``read``,
  ``set``, ``get``, ``release``): a real ``cv2.VideoCapture`` (index or URL), or
  :class:`SimulatedCamera`, backed by the physical simulator, which photographs
  whatever frame the presenter last showed.

The link between them is one small interface, :class:`ScreenObserver`
(``displayed(image)``): a presenter calls every observer it was given after a frame is on
screen. A real camera observes nothing; it photographs the real panel.

Coarse to fine: pass 1 builds the moiré patterns from the given profile
(:func:`calibration.patterns.design_patterns`) and solves (:func:`calibration.solve.solve_lens`);
each further pass builds them from the previous result, whose slower fringes are
magnified more (the solver's docs: the second pass meets the targets when the start was
far off). Passes stop early once a pass moves pitch, angle and center by less than 2σ.
Then tone (:mod:`calibration.tone`): ramps, solve, and verification on re-captured
pre-compensated ramps, located with the last lens pass's homography (the camera has
not moved; the tone's own marker frame is still shown and photographed, unused).

Exposure: bracketing (``camera_curve="debevec"``) sets ``CAP_PROP_EXPOSURE`` to
``base + log2(t)``, OpenCV's V4L2/DirectShow convention of log₂ seconds; the simulated
camera follows it (``2**value`` is its exposure, the share of the full well white
reaches). Auto exposure is asked off (``CAP_PROP_AUTO_EXPOSURE``; best effort: its
values differ by backend), since it would make every ramp look alike.

Public API
----------
- :class:`ScreenObserver`, :class:`Presenter`, :class:`WindowPresenter`, :class:`HeadlessPresenter`
- :class:`SimulatedCamera`; :func:`open_camera` ``(source, ...) -> VideoCapture-like``
- :func:`capture_frame`, :func:`capture_frames`
- :class:`LiveSettings`, :class:`LivePass`, :class:`LiveResult`;
  :func:`calibrate_live` ``(profile, camera, presenter, settings) -> LiveResult``
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from calibration.camera import (
    CameraConfig,
    PanelOptics,
    camera_focal_px,
    camera_homography,
    camera_viewpoint,
)
from calibration.result import CalibrationResult
from calibration.tone import ToneResult, ToneVerification
from calibration.viewpoint import Viewpoint
from lfd.errors import CalibrationError, DeviceNotFoundError, InputError
from lfd.profiles.model import DisplayProfile

__all__ = [
    "SIM_DEFAULT_CAMERA",
    "HeadlessPresenter",
    "LivePass",
    "LiveResult",
    "LiveSettings",
    "Presenter",
    "ScreenObserver",
    "SimulatedCamera",
    "WindowPresenter",
    "calibrate_live",
    "capture_frame",
    "capture_frames",
    "open_camera",
]

#: The simulated camera's default: 1600×1200 (reduced from 12 MP; the same math, a
#: frame in ~0.1 s), at the nominal position.
SIM_DEFAULT_CAMERA = CameraConfig(width=1600, height=1200)

#: OpenCV property ids (the values of cv2.CAP_PROP_*; fixed by OpenCV's ABI).
_CAP_PROP_FPS = 5
_CAP_PROP_FRAME_WIDTH = 3
_CAP_PROP_FRAME_HEIGHT = 4
_CAP_PROP_EXPOSURE = 15
_CAP_PROP_AUTO_EXPOSURE = 21
_CAP_PROP_BUFFERSIZE = 38


@runtime_checkable
class ScreenObserver(Protocol):
    """Told what the panel shows: ``displayed(image)`` after each frame is on screen."""

    def displayed(self, image: NDArray[np.uint8] | None) -> None:
        """``image`` is on the panel now (``(H, W, 3)`` uint8 RGB; None: nothing)."""
        ...


class Presenter(Protocol):
    """Puts a frame on the panel and returns once it is shown."""

    def show(self, name: str, image: NDArray[np.uint8]) -> None:
        """Show ``image`` (the panel's native size) 1:1; ``name`` is for messages."""
        ...

    def add_observer(self, observer: ScreenObserver) -> None:
        """Call ``observer.displayed`` after every frame is on screen."""
        ...

    def close(self) -> None:
        """Take the window down (idempotent)."""
        ...


class _Observed:
    def __init__(self) -> None:
        self._observers: list[ScreenObserver] = []

    def add_observer(self, observer: ScreenObserver) -> None:
        self._observers.append(observer)

    def _notify(self, image: NDArray[np.uint8] | None) -> None:
        for observer in self._observers:
            observer.displayed(image)


class HeadlessPresenter(_Observed):
    """No window: only tells the observers (a :class:`SimulatedCamera`) what is "shown".

    ``lfd calibrate --no-window`` uses it; a real camera always needs the window.
    """

    def __init__(self) -> None:
        super().__init__()
        self.shown: list[str] = []

    def show(self, name: str, image: NDArray[np.uint8]) -> None:
        """Record and notify."""
        self.shown.append(name)
        self._notify(image)

    def close(self) -> None:
        """Tell the observers the panel is dark."""
        self._notify(None)


class WindowPresenter(_Observed):
    """lfd's full-screen window on the panel's monitor (:class:`~lfd.output.window.PanelWindow`).

    Parameters
    ----------
    monitor
        The panel's monitor (:func:`lfd.output.screens.select_monitor`).
    settle_s
        How long each frame stays up before the photo (the panel's response time and
        the camera's frame latency); events are processed meanwhile.

    Raises
    ------
    BackendUnavailableError, TransportError
        As :class:`~lfd.output.window.PanelWindow` (no display, no 1:1 window).

    Notes
    -----
    A key press or closing the window stops the calibration (``KeyboardInterrupt``).
    """

    def __init__(self, monitor: Any, *, settle_s: float = 0.3) -> None:
        from lfd.output.window import PanelWindow

        super().__init__()
        self.monitor = monitor
        self.settle_s = settle_s
        self.window = PanelWindow(monitor, title="lfd calibrate")
        self.window.open()
        self.shown: list[str] = []

    def show(self, name: str, image: NDArray[np.uint8]) -> None:
        """Present the frame, keep it up ``settle_s`` (events pumped), then notify."""
        from lfd.output.window import StopReason, check_native_size

        height, width = image.shape[:2]
        check_native_size((width, height), self.monitor, path=name)
        self.window.present(image)
        reason = self.window.run(seconds=self.settle_s)
        if reason is not StopReason.TIMEOUT:
            raise KeyboardInterrupt(f"calibration stopped ({reason.value})")
        self.shown.append(name)
        self._notify(image)

    def close(self) -> None:
        """Close the window."""
        self.window.close()
        self._notify(None)


# --------------------------------------------------------------------------- cameras


class SimulatedCamera:
    """A ``cv2.VideoCapture``-like camera that photographs the simulated panel.

    Every :meth:`read` photographs the frame the presenter last showed
    (:meth:`displayed`) on a panel whose **true** profile and optics are given, with the
    simulator (:func:`calibration.simulate.photograph`; fresh noise per read). Frames
    are BGR like OpenCV's.

    Parameters
    ----------
    profile
        The true profile of the simulated panel.
    camera, optics
        The simulated camera (default :data:`SIM_DEFAULT_CAMERA`) and panel optics.

    Notes
    -----
    Properties: ``CAP_PROP_FRAME_WIDTH``/``HEIGHT`` (read only), ``CAP_PROP_EXPOSURE``
    (log₂ of the exposure: the share of the full well the panel's white reaches),
    ``CAP_PROP_AUTO_EXPOSURE`` (accepted; the simulation never adjusts itself),
    ``CAP_PROP_FPS``, ``CAP_PROP_BUFFERSIZE``. Unknown properties read 0 and refuse
    to be set, as OpenCV's backends do.
    """

    def __init__(
        self,
        profile: DisplayProfile,
        camera: CameraConfig | None = None,
        optics: PanelOptics | None = None,
    ) -> None:
        from calibration.simulate import LensResponse

        self.profile = profile
        self.camera = camera or SIM_DEFAULT_CAMERA
        self.optics = optics or PanelOptics()
        panel = profile.panel
        self._homography = camera_homography(
            self.camera, panel.width, panel.height, panel.dpi, self.optics.nominal_distance_mm
        )
        self._focal_px = camera_focal_px(
            self.camera, panel.width, panel.height, panel.dpi, self.optics.nominal_distance_mm
        )
        self._response = LensResponse.build(profile, self.optics, camera_viewpoint(self.camera))
        self._exposure = self.camera.exposure
        self._auto_exposure = 0.25
        self._shown: NDArray[np.uint8] | None = None
        self._open = True
        self.frames_read = 0

    @property
    def focal_px(self) -> float:
        """The simulated camera's focal length, camera px (what a camera calibration gives)."""
        return self._focal_px

    # -- ScreenObserver

    def displayed(self, image: NDArray[np.uint8] | None) -> None:
        """The panel now shows ``image`` (None: nothing, a dark panel)."""
        self._shown = None if image is None else np.ascontiguousarray(image)

    # -- VideoCapture interface

    def isOpened(self) -> bool:
        """Whether the camera is open."""
        return self._open

    def read(self) -> tuple[bool, NDArray[np.uint8] | None]:
        """``(True, (h, w, 3) BGR photo)``, or ``(False, None)`` once released."""
        from calibration.simulate import photograph

        if not self._open:
            return False, None
        panel = self.profile.panel
        if self._shown is None:
            radiance = np.zeros((panel.height, panel.width, 3), dtype=np.float32)
        else:
            radiance = self._response.radiance(self._shown)
        shot = dataclasses.replace(self.camera, exposure=self._exposure)
        self.frames_read += 1
        photo = photograph(
            radiance,
            self._homography,
            shot,
            seed_key=f"live-{self.frames_read}",
            focal_px=self._focal_px,
        )
        if photo.dtype != np.uint8:
            photo = (photo // 257).astype(np.uint8)
        return True, np.ascontiguousarray(photo[:, :, ::-1])

    def get(self, prop: int) -> float:
        """A property's value (module notes); 0 for unknown ones."""
        values = {
            _CAP_PROP_FRAME_WIDTH: float(self.camera.width),
            _CAP_PROP_FRAME_HEIGHT: float(self.camera.height),
            _CAP_PROP_EXPOSURE: math.log2(self._exposure),
            _CAP_PROP_AUTO_EXPOSURE: self._auto_exposure,
            _CAP_PROP_FPS: 30.0,
            _CAP_PROP_BUFFERSIZE: 1.0,
        }
        return values.get(int(prop), 0.0)

    def set(self, prop: int, value: float) -> bool:
        """Set ``CAP_PROP_EXPOSURE`` or ``CAP_PROP_AUTO_EXPOSURE``; False for others."""
        if int(prop) == _CAP_PROP_EXPOSURE:
            if not math.isfinite(value) or not -20 < value < 4:
                return False
            self._exposure = 2.0**value
            return True
        if int(prop) == _CAP_PROP_AUTO_EXPOSURE:
            self._auto_exposure = float(value)
            return True
        return False

    def release(self) -> None:
        """Close the camera (idempotent)."""
        self._open = False


def _load_sim_source(
    spec: str, camera_options: tuple[str, ...], optics_options: tuple[str, ...]
) -> SimulatedCamera:
    """``sim:`` source: a ``truth.json`` of ``lfd calibrate simulate`` or a profile."""
    from lfd.profiles import profile_from_dict, resolve_profile

    path = Path(spec)
    camera, optics = SIM_DEFAULT_CAMERA, PanelOptics()
    data: Any = None
    if path.suffix.lower() == ".json" and path.is_file():
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as error:
            raise InputError(
                f"cannot read the simulated camera's truth: {error}", path=spec
            ) from None
    if isinstance(data, dict) and "profile" in data and "camera" in data:
        profile = profile_from_dict(data["profile"], source=spec)
        camera = CameraConfig.from_dict(data["camera"], source=spec)
        optics = PanelOptics.from_dict(data.get("optics", {}), source=spec)
    else:
        profile = resolve_profile(spec)
    return SimulatedCamera(
        profile, camera.with_options(camera_options), optics.with_options(optics_options)
    )


def open_camera(
    source: str,
    *,
    sim_camera: tuple[str, ...] = (),
    sim_optics: tuple[str, ...] = (),
) -> Any:
    """Open a camera: an index (``cv2.VideoCapture(i)``), a URL/path, or ``sim:TRUTH``.

    Parameters
    ----------
    source
        ``"0"``, ``"1"``, ...: a camera by index; ``sim:PATH``: a :class:`SimulatedCamera`
        for a true profile (file, serial or model id) or a ``truth.json`` written by
        ``lfd calibrate simulate`` (its profile, camera and optics); anything else is
        passed to ``cv2.VideoCapture`` (a stream URL, a device path).
    sim_camera, sim_optics
        ``KEY=VALUE`` overrides of the simulated camera and optics.

    Raises
    ------
    DeviceNotFoundError
        No camera opens at that source.
    """
    if source.startswith("sim:"):
        return _load_sim_source(source[4:], sim_camera, sim_optics)
    import cv2

    target: int | str = int(source) if source.isdigit() else source
    previous = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    try:
        capture = cv2.VideoCapture(target)
    finally:
        cv2.utils.logging.setLogLevel(previous)
    if not capture.isOpened():
        capture.release()
        raise DeviceNotFoundError(
            f"no camera at {source!r} (plug it in, close other programs using it, or pick "
            "another index; `v4l2-ctl --list-devices` lists cameras)",
            address=source,
        )
    return capture


def capture_frame(camera: Any, *, flush: int = 0) -> NDArray[np.uint8]:
    """One RGB photo from a ``VideoCapture``-like camera, after discarding ``flush`` frames.

    Real cameras queue frames taken before the pattern changed; ``flush`` drops them.

    Raises
    ------
    DeviceNotFoundError
        The camera returns no frame (unplugged, or in use elsewhere).
    """
    for _ in range(max(flush, 0)):
        camera.read()
    ok, frame = camera.read()
    if not ok or frame is None:
        raise DeviceNotFoundError("the camera returned no frame (unplugged or in use?)")
    frame = np.asarray(frame)
    if frame.ndim == 2:
        return np.repeat(frame[:, :, None], 3, axis=2)
    return np.ascontiguousarray(frame[:, :, 2::-1])


def capture_frames(
    camera: Any,
    presenter: Presenter,
    frames: Iterable[tuple[str, NDArray[np.uint8]]],
    *,
    flush: int = 0,
    exposures: Mapping[str, float] | None = None,
    log: Callable[[str], None] | None = None,
) -> dict[str, NDArray[np.uint8]]:
    """Show each frame and photograph it: ``{name: RGB photo}``.

    ``exposures`` gives relative exposure times for some frames (brackets): the camera's
    ``CAP_PROP_EXPOSURE`` is set to ``base + log2(t)`` for them and restored after.

    Raises
    ------
    CalibrationError
        The camera refuses an exposure change that a bracket needs.
    """
    exposures = exposures or {}
    base = float(camera.get(_CAP_PROP_EXPOSURE))
    out: dict[str, NDArray[np.uint8]] = {}
    changed = False
    try:
        for name, image in frames:
            presenter.show(name, image)
            if name in exposures:
                if not camera.set(_CAP_PROP_EXPOSURE, base + math.log2(exposures[name])):
                    raise CalibrationError(
                        "the camera does not accept exposure changes, needed for bracketing",
                        hint="give the camera's curve instead (--camera-curve srgb)",
                    )
                changed = True
            elif changed:
                camera.set(_CAP_PROP_EXPOSURE, base)
                changed = False
            out[name] = capture_frame(camera, flush=flush)
            if log is not None:
                log(name)
    finally:
        if changed:
            camera.set(_CAP_PROP_EXPOSURE, base)
    return out


# --------------------------------------------------------------------------- the loop


@dataclass(frozen=True)
class LiveSettings:
    """What :func:`calibrate_live` does.

    Attributes
    ----------
    passes
        Most lens passes (coarse to fine), 1..5.
    steps
        Phase shifts per fringe set.
    tone, verify
        Measure the tone response; verify it on re-captured compensated ramps.
    tone_levels
        Codes per tone ramp.
    camera_curve
        The camera's curve (``srgb``, ``linear``, ``gamma:G``), or ``debevec``: recover
        it from brackets for the tone (the lens then assumes sRGB, to which the
        phase-shift demodulation is insensitive).
    target
        The tone target the verification compensates for.
    flush
        Frames discarded before each photo (a real camera's queue).
    viewpoint
        Where the camera stands, when measured (``Viewpoint()``: the nominal position);
        None estimates it from the markers (:func:`calibration.solve.solve_lens`).
    camera_focal_px
        The camera's focal length, camera px, when known (a camera calibration); without
        it a face-on camera's distance is unknown and the lens comes out uncertain.
    """

    passes: int = 2
    steps: int = 4
    tone: bool = True
    verify: bool = True
    tone_levels: int = 16
    camera_curve: str = "srgb"
    target: str = "srgb"
    flush: int = 4
    viewpoint: Viewpoint | None = None
    camera_focal_px: float | None = None

    def __post_init__(self) -> None:
        if not 1 <= self.passes <= 5:
            raise InputError(f"passes must be 1..5, not {self.passes}")


@dataclass(frozen=True)
class LivePass:
    """One lens pass: the profile its patterns came from, and what it measured."""

    assumed: DisplayProfile
    result: CalibrationResult
    profile: DisplayProfile


@dataclass(frozen=True)
class LiveResult:
    """The outcome: the final profile, each lens pass, the tone and its verification."""

    profile: DisplayProfile
    passes: tuple[LivePass, ...]
    tone: ToneResult | None = None
    verification: ToneVerification | None = None
    frames_shown: int = 0
    notes: tuple[str, ...] = field(default=())

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready report."""
        return {
            "passes": [p.result.to_dict() for p in self.passes],
            "tone": None if self.tone is None else self.tone.to_dict(),
            "verification": None if self.verification is None else self.verification.to_dict(),
            "frames_shown": self.frames_shown,
            "notes": list(self.notes),
        }


def _settled(previous: CalibrationResult, current: CalibrationResult) -> bool:
    """The pass moved pitch, angle and centre by less than 2σ of its own uncertainty.

    The camera's position (from the markers) is the same for every pass, so its share of
    the uncertainty (``viewpoint_uncertainty``) cannot hide a pass's move and is left out.
    """
    a, b = previous.estimate, current.estimate
    position = current.viewpoint_uncertainty
    sd = {
        key: math.sqrt(max(value**2 - position.get(key, 0.0) ** 2, 0.0))
        for key, value in current.uncertainty.items()
    }
    dc = abs((b.center - a.center + 0.5) % 1.0 - 0.5)
    return (
        abs(b.pitch - a.pitch) < 2 * sd["pitch"]
        and abs(b.angle_degrees - a.angle_degrees) < 2 * sd["angle_degrees"]
        and dc < 2 * sd["center"]
    )


def calibrate_live(
    profile: DisplayProfile,
    camera: Any,
    presenter: Presenter,
    settings: LiveSettings | None = None,
    *,
    serial: str | None = None,
    origin: str | None = None,
    log: Callable[[str], None] | None = None,
) -> LiveResult:
    """Measure the panel's lens (coarse to fine) and tone live, and return the new profile.

    Parameters
    ----------
    profile
        The starting profile (a model template, or the unit's current profile).
    camera
        ``VideoCapture``-like (:func:`open_camera`).
    presenter
        Puts frames on the panel (:class:`WindowPresenter`, or :class:`HeadlessPresenter`
        with a :class:`SimulatedCamera`).
    settings
        :class:`LiveSettings`.
    serial
        The unit's serial for the new profile (default: the profile's).
    origin
        For the provenance (e.g. ``"camera 0"``).
    log
        Called with one line per step.

    Raises
    ------
    CalibrationError
        Whatever the solvers detect (no panel, markers missing, saturation, ...).
    DeviceNotFoundError
        The camera stops delivering frames.
    """
    from calibration.markers import PanelLocation
    from calibration.patterns import design_patterns, iter_patterns
    from calibration.solve import solve_lens
    from calibration.tone import solve_tone, tone_to_profile, verify_tone
    from calibration.tone_patterns import (
        DEFAULT_BRACKETS,
        design_tone_patterns,
        iter_tone_patterns,
    )

    settings = settings or LiveSettings()
    say = log or (lambda line: None)
    flush = 0 if isinstance(camera, SimulatedCamera) else settings.flush
    lens_curve = "srgb" if settings.camera_curve == "debevec" else settings.camera_curve
    camera.set(_CAP_PROP_AUTO_EXPOSURE, 0.25)  # manual, where the backend understands it
    shown = 0
    current = profile
    passes: list[LivePass] = []
    notes: list[str] = []
    for index in range(settings.passes):
        manifest = design_patterns(current, steps=settings.steps)
        say(f"lens pass {index + 1}: showing {len(manifest.names())} patterns")
        captures = capture_frames(camera, presenter, iter_patterns(manifest), flush=flush)
        shown += len(captures)
        result = solve_lens(
            manifest,
            captures,
            camera_curve=lens_curve,
            viewpoint=settings.viewpoint,
            camera_focal_px=settings.camera_focal_px,
        )
        new = result.to_profile(current, origin=origin, serial=serial)
        est, sd = result.estimate, result.uncertainty
        say(
            f"lens pass {index + 1}: pitch {est.pitch:.9g} ± {sd['pitch']:.2g}, angle "
            f"{est.angle_degrees:.6f}° ± {sd['angle_degrees']:.2g}°, center {est.center:.6f} "
            f"± {sd['center']:.2g}; residual {result.rms:.4f} periods ({result.model})"
        )
        passes.append(LivePass(current, result, new))
        current = new
        if index >= 1 and _settled(passes[-2].result, result):
            notes.append(f"lens settled after pass {index + 1}")
            break
    tone_result = verification = None
    if settings.tone:
        brackets = DEFAULT_BRACKETS if settings.camera_curve == "debevec" else ()
        tone_manifest = design_tone_patterns(
            current, levels=settings.tone_levels, brackets=brackets
        )
        say(f"tone: showing {len(tone_manifest.names())} frames")
        exposures = dict(zip(tone_manifest.bracket_names(), tone_manifest.brackets, strict=True))
        captures = capture_frames(
            camera, presenter, iter_tone_patterns(tone_manifest), flush=flush, exposures=exposures
        )
        shown += len(captures)
        # The camera has not moved since the last lens pass: reuse where the panel is.
        last = passes[-1].result
        location = PanelLocation(
            last.homography,
            0,
            0,
            last.marker_rms,
            last.scale,
            distortion=last.distortion,
            distortion_reason=last.distortion_reason,
        )
        tone_result = solve_tone(
            tone_manifest, captures, camera_curve=settings.camera_curve, location=location
        )
        for name, fit in tone_result.channels.items():
            say(f"tone {name}: {fit.model}, {fit.reason}")
        if settings.verify:
            check = tone_manifest.with_compensation(tone_result.tone_response(), settings.target)
            say(f"tone: verifying on {len(check.names())} compensated frames")
            captures = capture_frames(camera, presenter, iter_tone_patterns(check), flush=flush)
            shown += len(captures)
            verification = verify_tone(check, captures, camera_curve=tone_result.camera_response)
            say(
                f"tone verification: ΔE00 mean {verification.mean:.2f}, max "
                f"{verification.max:.2f} ({'passes' if verification.passed else 'fails'} "
                "DisplayCAL's mean ≤ 1.0, max ≤ 3)"
            )
        current = tone_to_profile(current, tone_result, verification, origin=origin)
    return LiveResult(current, tuple(passes), tone_result, verification, shown, tuple(notes))
