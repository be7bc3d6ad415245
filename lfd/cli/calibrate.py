"""``lfd calibrate``: measure a panel's lens and tone with a camera.

::

    lfd calibrate --camera SOURCE --profile P [--out NEW.json] [--store] [--serial S]
                  [--display auto|NAME|INDEX] [--no-window] [--passes 2] [--no-tone]
                  [--tone-levels 16] [--camera-curve srgb|linear|gamma:G|debevec]
                  [--cube OUT.cube] [--report REPORT.json]
                  [--camera-focal-px PX] [--camera-offset X Y] [--camera-distance MM[±SD]]
                  [--sim-set KEY=VALUE ...] [--sim-optic KEY=VALUE ...]
    lfd calibrate patterns --profile P --out DIR [--steps 4] [--encoding gamma:2.2]
    lfd calibrate simulate --profile TRUE --patterns DIR --out DIR
                           [--camera CAMERA.json] [--set KEY=VALUE ...]
                           [--optics OPTICS.json] [--optic KEY=VALUE ...]
    lfd calibrate solve --profile P --patterns DIR --captures DIR --out NEW.json
                        [--format lfd|looking-glass] [--camera-curve srgb]
                        [--camera-offset X Y] [--camera-distance MM[±SD]] [--camera-focal-px PX]
                        [--serial S] [--report REPORT.json]
    lfd calibrate tone patterns --profile P --out DIR [--levels 16] [--no-brackets]
                                [--compensate]  (verification frames for P's colour)
    lfd calibrate tone simulate --profile TRUE --patterns DIR --out DIR [--set ...] [--optic ...]
    lfd calibrate tone solve --profile P --patterns DIR --captures DIR --out NEW.json
                             [--camera-curve srgb|...|debevec] [--cube OUT.cube] [--report R.json]
    lfd calibrate tone verify --profile P --patterns DIR --captures DIR [--out NEW.json]

``--camera`` runs the live path (:mod:`calibration.live`): each pattern is shown through
lfd's full-screen output window on the panel's monitor and photographed with an OpenCV
``VideoCapture`` (SOURCE: a camera index, a stream URL, or ``sim:TRUE`` for a simulated
camera backed by the simulator, TRUE a profile or a ``truth.json``); lens passes coarse
to fine, then the tone ramps, a verification on re-captured compensated ramps, and the
result written to ``--out`` and/or the user store (``--store``, by serial).
``--no-window`` (simulated cameras only) skips the window.

``patterns`` writes the images to show 1:1 on the panel and ``manifest.json``;
``simulate`` photographs them with a simulated camera (ground truth in ``truth.json``);
``solve`` matches captures to patterns by file stem, solves pitch, slope and center with
their uncertainties, and writes a new profile (atomically) with camera-calibration
provenance. A lens whose 1σ misses a target (pitch 1e-5 relative, angle 0.001°, centre
0.005 period) is written all the same, for a next pass, and the command ends with one
``uncertain:`` line naming the cause and the remedy and exit status 1 (the live path then
does not ``--store`` it). ``tone ...`` does the same for the tone response
(:mod:`calibration.tone`).
Heavy modules load only when a subcommand runs.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from lfd.cli.options import FiniteFloat

if TYPE_CHECKING:
    from calibration.exif_focal import ExifFocal
    from calibration.tone import ToneResult
    from calibration.viewpoint import Viewpoint

__all__ = ["calibrate"]

_DISTANCE = FiniteFloat(0, 1e5, min_open=True)
_DISTANCE_SD = FiniteFloat(0, 1e4)


class MeasuredDistance(click.ParamType):
    """``MM`` or ``MM±SD`` (also ``MM+-SD``): a measured distance and its 1σ, mm.

    ``0 < MM <= 1e5`` and ``0 <= SD < MM``, each finite; the value is ``(MM, SD or None)``.
    """

    name = "MM[±SD]"

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> Any:
        if isinstance(value, tuple):
            return value
        text = str(value).strip().replace("+-", "±")
        mm_text, _, sd_text = text.partition("±")
        mm = _DISTANCE.convert(mm_text.strip(), param, ctx)
        if not sd_text.strip():
            if "±" in text:
                self.fail(f"{value!r}: give the 1σ after ± (400±5)", param, ctx)
            return (mm, None)
        sd = _DISTANCE_SD.convert(sd_text.strip(), param, ctx)
        if not sd < mm:
            self.fail(f"{value!r}: a 1σ of {sd:g} mm is no measurement of {mm:g} mm", param, ctx)
        return (mm, sd)


def _distance_sd(
    distance: tuple[float, float | None] | None, sd_option: float | None
) -> float | None:
    """The told distance's 1σ from ``MM±SD`` or ``--camera-distance-sd`` (not both)."""
    if sd_option is not None and distance is None:
        raise click.UsageError("--camera-distance-sd needs --camera-distance MM")
    if distance is None:
        return None
    if sd_option is not None and distance[1] is not None:
        raise click.UsageError("give the distance's 1σ once: MM±SD or --camera-distance-sd")
    sd = distance[1] if distance[1] is not None else sd_option
    if sd is not None and not sd < distance[0]:
        raise click.UsageError(
            f"--camera-distance-sd {sd:g} mm is no measurement of {distance[0]:g} mm"
        )
    return sd


@click.group("calibrate", invoke_without_command=True)
@click.option(
    "--camera",
    "camera_source",
    default=None,
    metavar="INDEX|URL|sim:TRUE",
    help="Live: the camera (index, URL, or sim:PROFILE_OR_TRUTH for a simulated one).",
)
@click.option("--profile", "profile_name", default=None, help="Live: the starting profile.")
@click.option(
    "--out", "out_file", type=click.Path(dir_okay=False, path_type=Path), help="Live: write here."
)
@click.option("--store", is_flag=True, help="Live: save in the user profile store by serial.")
@click.option("--serial", default=None, help="Live: the unit's serial (default: the profile's).")
@click.option("--display", default="auto", show_default=True, help="Live: the panel's monitor.")
@click.option(
    "--no-window",
    is_flag=True,
    help="Live, simulated camera only: no window (the simulated camera is told the frames).",
)
@click.option(
    "--passes",
    type=click.IntRange(1, 5),
    default=2,
    show_default=True,
    help="Live: most lens passes (1-5).",
)
@click.option("--tone/--no-tone", default=True, show_default=True, help="Live: measure tone.")
@click.option(
    "--tone-levels",
    type=click.IntRange(3, 256),
    default=16,
    show_default=True,
    help="Live: codes per tone ramp (3-256).",
)
@click.option(
    "--camera-curve",
    "live_curve",
    default="srgb",
    show_default=True,
    help="Live: srgb, linear, gamma:G, or debevec (recover from brackets).",
)
@click.option(
    "--cube", "cube_file", type=click.Path(dir_okay=False, path_type=Path), help="Live: .cube LUT."
)
@click.option(
    "--report", "live_report", type=click.Path(dir_okay=False, path_type=Path), help="Live: JSON."
)
@click.option(
    "--settle",
    type=FiniteFloat(0, 60),
    default=0.3,
    show_default=True,
    help="Live: seconds per frame on screen (0-60).",
)
@click.option(
    "--camera-offset",
    "live_offset",
    nargs=2,
    type=FiniteFloat(-1e4, 1e4),
    default=None,
    metavar="X Y",
    help="Live: the camera's measured offset from the panel's normal, mm (within ±1e4).",
)
@click.option(
    "--camera-distance",
    "live_distance",
    type=MeasuredDistance(),
    default=None,
    metavar="MM[±SD]",
    help="Live: the camera's measured distance and its 1σ, mm (default: from the markers' "
    "pose; without ±SD taken as exact).",
)
@click.option(
    "--camera-distance-sd",
    "live_distance_sd",
    type=_DISTANCE_SD,
    default=None,
    metavar="SD",
    help="Live: 1σ of --camera-distance, mm (a tape measure: a few mm).",
)
@click.option(
    "--camera-focal-px",
    "live_focal_px",
    type=FiniteFloat(1, 1e6),
    default=None,
    metavar="PX",
    help="Live: the camera's focal length, camera px (a simulated camera knows its own).",
)
@click.option("--sim-set", "sim_camera", multiple=True, metavar="KEY=VALUE")
@click.option("--sim-optic", "sim_optics", multiple=True, metavar="KEY=VALUE")
@click.pass_context
def calibrate(
    ctx: click.Context,
    camera_source: str | None,
    profile_name: str | None,
    out_file: Path | None,
    store: bool,
    serial: str | None,
    display: str,
    no_window: bool,
    passes: int,
    tone: bool,
    tone_levels: int,
    live_curve: str,
    cube_file: Path | None,
    live_report: Path | None,
    settle: float,
    live_offset: tuple[float, float] | None,
    live_distance: tuple[float, float | None] | None,
    live_distance_sd: float | None,
    live_focal_px: float | None,
    sim_camera: tuple[str, ...],
    sim_optics: tuple[str, ...],
) -> None:
    """Measure a panel's lens (and tone) with a camera.

    With --camera: the live calibration (show, photograph, solve, store). Otherwise run
    one of the commands below on pattern and capture folders.
    """
    live_given = (
        camera_source is not None
        or profile_name is not None
        or out_file
        or store
        or live_offset is not None
        or live_distance is not None
        or live_distance_sd is not None
        or live_focal_px is not None
    )
    if ctx.invoked_subcommand is not None:
        if live_given:
            raise click.UsageError(
                "--camera/--profile/--out/--store before a command are for the live path; "
                "put the command's options after it"
            )
        return
    if camera_source is None or profile_name is None:
        if not live_given:
            click.echo(ctx.get_help())
            return
        raise click.UsageError("the live path needs --camera SOURCE and --profile P")
    if out_file is None and not store:
        raise click.UsageError("give --out NEW.json and/or --store for the result")
    distance_sd = _distance_sd(live_distance, live_distance_sd)
    _live(
        camera_source, profile_name, out_file, store, serial, display, no_window, passes, tone,
        tone_levels, live_curve, cube_file, live_report, settle, sim_camera, sim_optics,
        _told_viewpoint(live_offset, live_distance), live_focal_px, distance_sd,
    )  # fmt: skip


def _check_outputs(outputs: list[Path | None], inputs: list[str | Path | None]) -> None:
    """Refuse, before any work, an output that is an input (a profile, a pattern, a photo)."""
    from lfd.files import check_not_input

    check_not_input(outputs, inputs)


def _live(
    camera_source: str,
    profile_name: str,
    out_file: Path | None,
    store: bool,
    serial: str | None,
    display: str,
    no_window: bool,
    passes: int,
    tone: bool,
    tone_levels: int,
    curve: str,
    cube_file: Path | None,
    report_file: Path | None,
    settle: float,
    sim_camera: tuple[str, ...],
    sim_optics: tuple[str, ...],
    viewpoint: Viewpoint | None,
    focal_px: float | None,
    distance_sd: float | None = None,
) -> None:
    """The live path (:func:`calibration.live.calibrate_live`)."""
    from calibration.live import (
        HeadlessPresenter,
        LiveSettings,
        SimulatedCamera,
        WindowPresenter,
        calibrate_live,
        open_camera,
    )
    from lfd.errors import DeviceNotFoundError, InputError
    from lfd.profiles import ProfileStore, resolve_profile, save_profile_file
    from lfd.profiles.io import atomic_write_text

    _check_outputs([out_file, cube_file, report_file], [profile_name])
    profile = resolve_profile(profile_name)
    serial = serial or profile.identity.serial
    if store and not serial:
        raise InputError(
            f"--store needs the unit's serial: {profile_name} has none (pass --serial)"
        )
    if curve != "debevec":
        from calibration.transfer import check_curve

        check_curve(curve)
    camera = open_camera(camera_source, sim_camera=sim_camera, sim_optics=sim_optics)
    simulated = isinstance(camera, SimulatedCamera)
    if focal_px is None and simulated:  # a simulated camera knows its own lens
        focal_px = camera.focal_px
    settings = LiveSettings(
        passes=passes,
        tone=tone,
        tone_levels=tone_levels,
        camera_curve=curve,
        viewpoint=viewpoint,
        camera_focal_px=focal_px,
    )
    if no_window and not simulated:
        camera.release()
        raise InputError("--no-window works with a simulated camera only: a real camera "
                         "photographs the real panel, which needs the window")  # fmt: skip
    if simulated and (camera.profile.panel.width, camera.profile.panel.height) != (
        profile.panel.width,
        profile.panel.height,
    ):
        camera.release()
        raise InputError(
            f"the simulated panel is {camera.profile.panel.width}x{camera.profile.panel.height}"
            f" but {profile_name} is {profile.panel.width}x{profile.panel.height}"
        )
    try:
        if no_window:
            presenter = HeadlessPresenter()
        else:
            from lfd.output.screens import list_monitors, require_graphical_session, select_monitor

            require_graphical_session()
            size = (profile.panel.width, profile.panel.height)
            try:
                monitor = select_monitor(list_monitors(), display, image_size=size)
            except DeviceNotFoundError as error:
                raise DeviceNotFoundError(
                    f"no panel to show the patterns on: {error} (connect the panel and set it "
                    "to its native resolution)",
                    address=display,
                ) from None
            presenter = WindowPresenter(monitor, settle_s=settle)
            click.echo(f"lfd: showing the patterns on monitor {monitor.describe()}", err=True)
        if simulated:
            presenter.add_observer(camera)
        try:
            result = calibrate_live(
                profile,
                camera,
                presenter,
                settings,
                serial=serial,
                origin=f"live camera {camera_source}",
                log=lambda line: click.echo(f"lfd: {line}", err=True),
            )
        finally:
            presenter.close()
    finally:
        camera.release()
    new = result.profile
    lens_result = result.passes[-1].result
    if distance_sd:
        lens_result = lens_result.with_told_distance_sigma(distance_sd, profile)
        new = _with_lens_uncertainty(new, lens_result)
    elif distance_sd is None and viewpoint is not None and viewpoint.distance_mm is not None:
        _note_exact_distance()
    uncertain = [
        part
        for part, reason in (
            ("lens", lens_result.uncertain_reason()),
            ("tone", None if result.tone is None else result.tone.uncertain_reason()),
        )
        if reason is not None
    ]
    if out_file is not None:
        save_profile_file(new, out_file)
        click.echo(f"wrote {out_file}")
    if store and uncertain:
        click.echo(
            f"not stored: the {' and '.join(uncertain)} {'is' if len(uncertain) == 1 else 'are'}"
            f" uncertain (below); {serial} keeps its profile"
        )
    elif store:
        path = ProfileStore().save(new)
        click.echo(f"stored {new.identity.serial} in {path}")
    if cube_file is not None and new.colour is not None:
        from calibration.tone import write_tone_cube

        write_tone_cube(new.colour, cube_file)
        click.echo(f"wrote {cube_file}")
    if report_file is not None:
        atomic_write_text(report_file, json.dumps(result.to_dict(), indent=2) + "\n")
    lens = new.lens
    click.echo(
        f"pitch {lens.pitch:.9g}, slope {lens.slope:.9g}, center {lens.center:.9g} "
        f"after {len(result.passes)} pass(es); {result.frames_shown} frames shown"
    )
    if result.verification is not None:
        v = result.verification
        click.echo(
            f"tone ΔE00 mean {v.mean:.2f}, max {v.max:.2f}: "
            + ("passes" if v.passed else "FAILS")
            + " DisplayCAL's criteria (mean ≤ 1.0, max ≤ 3)"
        )
    written = "nothing stored" if out_file is None else f"{out_file} is written for a next pass"
    if "lens" in uncertain:
        _exit_if_uncertain(lens_result, profile, written)
    if result.tone is not None:
        click.echo(_tone_sigma_line(result.tone))
        _exit_if_tone_uncertain(result.tone, written)


@calibrate.command("patterns")
@click.option(
    "--profile", "profile_name", required=True, help="Assumed profile (path, serial, model)."
)
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False, path_type=Path))
@click.option(
    "--steps",
    type=click.IntRange(3, 16),
    default=4,
    show_default=True,
    help="Phase shifts per fringe set (3-16).",
)
@click.option(
    "--encoding", default="gamma:2.2", show_default=True, help="Assumed panel tone curve."
)
def patterns_command(profile_name: str, out_dir: Path, steps: int, encoding: str) -> None:
    """Write the calibration patterns for PROFILE and their manifest.json."""
    from calibration.patterns import write_patterns
    from lfd.profiles import resolve_profile

    manifest = write_patterns(
        resolve_profile(profile_name), out_dir, steps=steps, encoding=encoding
    )
    click.echo(f"wrote {len(manifest.names())} patterns and manifest.json to {out_dir}")
    click.echo("show each 1:1 full-screen on the panel and photograph it; name each photo")
    click.echo("after its pattern (coarse-0.png -> coarse-0.jpg), camera fixed, nominal position")


@calibrate.command("simulate")
@click.option("--profile", "profile_name", required=True, help="The TRUE profile of the panel.")
@click.option(
    "--patterns",
    "patterns_dir",
    required=True,
    type=click.Path(exists=True, file_okay=False, path_type=Path),
)
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False, path_type=Path))
@click.option(
    "--camera",
    "camera_file",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="CameraConfig JSON.",
)
@click.option(
    "--set",
    "camera_options",
    multiple=True,
    metavar="KEY=VALUE",
    help="Camera setting, e.g. distance_mm=500.",
)
@click.option(
    "--optics",
    "optics_file",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="PanelOptics JSON.",
)
@click.option(
    "--optic",
    "optics_options",
    multiple=True,
    metavar="KEY=VALUE",
    help="Optics setting, e.g. crosstalk_sigma=0.15.",
)
def simulate_command(
    profile_name: str,
    patterns_dir: Path,
    out_dir: Path,
    camera_file: Path | None,
    camera_options: tuple[str, ...],
    optics_file: Path | None,
    optics_options: tuple[str, ...],
) -> None:
    """Photograph the patterns as a camera would, on a panel whose true profile is PROFILE."""
    from calibration.camera import CameraConfig, PanelOptics
    from calibration.simulate import simulate_captures
    from lfd.profiles import resolve_profile

    camera = CameraConfig.from_json(camera_file) if camera_file else CameraConfig()
    optics = PanelOptics.from_json(optics_file) if optics_file else PanelOptics()
    truth = simulate_captures(
        resolve_profile(profile_name),
        patterns_dir,
        out_dir,
        camera.with_options(camera_options),
        optics.with_options(optics_options),
    )
    lens = truth.profile.lens
    click.echo(f"wrote {len(truth.files)} captures and truth.json to {out_dir}")
    click.echo(
        f"true lens: pitch {lens.pitch:.9g}, slope {lens.slope:.9g}, center {lens.center:.9g}"
    )


@calibrate.command("solve")
@click.option(
    "--profile", "profile_name", required=True, help="The profile the patterns were made from."
)
@click.option(
    "--patterns",
    "patterns_dir",
    required=True,
    type=click.Path(exists=True, file_okay=False, path_type=Path),
)
@click.option(
    "--captures",
    "captures_dir",
    required=True,
    type=click.Path(exists=True, file_okay=False, path_type=Path),
)
@click.option("--out", "out_file", required=True, type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "--format", "fmt", type=click.Choice(["lfd", "looking-glass"]), default="lfd", show_default=True
)
@click.option("--camera-curve", default="srgb", show_default=True, help="srgb, linear or gamma:G.")
@click.option(
    "--camera-offset",
    nargs=2,
    type=FiniteFloat(-1e4, 1e4),
    default=None,
    metavar="X Y",
    help="Camera offset from the panel's normal, mm (each within ±1e4).",
)
@click.option(
    "--camera-distance",
    type=MeasuredDistance(),
    default=None,
    metavar="MM[±SD]",
    help="Camera distance and its 1σ, mm, 0 < MM <= 1e5, 0 <= SD < MM (default: measured "
    "from the markers' pose; without ±SD taken as exact).",
)
@click.option(
    "--camera-distance-sd",
    type=_DISTANCE_SD,
    default=None,
    metavar="SD",
    help="1σ of --camera-distance, mm (a tape measure: a few mm), 0 <= SD < MM.",
)
@click.option(
    "--camera-focal-px",
    type=FiniteFloat(1, 1e6),
    default=None,
    metavar="PX",
    help="Camera focal length, camera px (default: from the markers photo's EXIF, else "
    "fitted; a face-on photo without it cannot show the distance: uncertain, exit 1).",
)
@click.option("--serial", default=None, help="Serial of the unit (a template has none).")
@click.option(
    "--report",
    "report_file",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Write the full result as JSON.",
)
def solve_command(
    profile_name: str,
    patterns_dir: Path,
    captures_dir: Path,
    out_file: Path,
    fmt: str,
    camera_curve: str,
    camera_offset: tuple[float, float] | None,
    camera_distance: tuple[float, float | None] | None,
    camera_distance_sd: float | None,
    camera_focal_px: float | None,
    serial: str | None,
    report_file: Path | None,
) -> None:
    """Solve pitch, slope and center from CAPTURES of the PATTERNS; write a new profile.

    Where the camera stood is measured from the markers' pose unless --camera-offset or
    --camera-distance tell it (then the pose only checks it; a told distance's 1σ,
    MM±SD or --camera-distance-sd, enters the lens's uncertainty). The pose needs the
    camera's focal length for the distance: --camera-focal-px, else the markers photo's EXIF.
    """
    distance_sd = _distance_sd(camera_distance, camera_distance_sd)
    _check_outputs([out_file, report_file], [profile_name, patterns_dir, captures_dir])
    from calibration.solve import solve_lens_from_folders
    from lfd.errors import InputError
    from lfd.profiles import resolve_profile, save_profile_file
    from lfd.profiles.io import atomic_write_text

    profile = resolve_profile(profile_name)
    viewpoint = _told_viewpoint(camera_offset, camera_distance)
    focal_source, focal_sigma_px, lens_mm = "given", 0.0, None
    if camera_focal_px is None:
        exif = _exif_focal(captures_dir)
        if exif is not None and exif.lens_mm is None:
            focal_source = (
                f"EXIF's {exif.focal_35mm:g} mm equivalent not used: without the lens's "
                "FocalLength its focus on the panel cannot be allowed for"
            )
        elif exif is not None:
            camera_focal_px, focal_sigma_px, lens_mm = exif.focal_px, exif.sigma_px, exif.lens_mm
            focal_source = (
                f"EXIF: {exif.focal_35mm:g} mm equivalent ± 0.5, lens {lens_mm:g} mm, focused "
                "on the panel"
            )
    manifest, result = solve_lens_from_folders(
        patterns_dir,
        captures_dir,
        camera_curve=camera_curve,
        viewpoint=viewpoint,
        camera_focal_px=camera_focal_px,
        camera_focal_sigma_px=focal_sigma_px,
        camera_lens_mm=lens_mm,
    )
    if manifest.profile.panel != profile.panel:
        raise InputError(
            f"the patterns in {patterns_dir} were made for another panel than {profile_name}"
        )
    if distance_sd:
        result = result.with_told_distance_sigma(distance_sd, manifest.profile)
    elif camera_distance is not None and distance_sd is None:
        _note_exact_distance()
    new = result.to_profile(profile, origin=str(captures_dir), serial=serial)
    save_profile_file(new, out_file, fmt)  # type: ignore[arg-type]
    if report_file is not None:
        atomic_write_text(report_file, json.dumps(result.to_dict(), indent=2) + "\n")
    est, sd = result.estimate, result.uncertainty
    click.echo(f"pitch  {est.pitch:.9g} ± {sd['pitch']:.2g} lenticules/inch")
    click.echo(
        f"slope  {est.slope:.9g} ± {sd['slope']:.2g} (angle {est.angle_degrees:.6f}° ± {sd['angle_degrees']:.2g}°)"
    )
    click.echo(f"center {est.center:.9g} ± {sd['center']:.2g} lens periods")
    click.echo(f"model  {result.model}: {result.model_reason}")
    seen = result.viewpoint
    where = f"offset {seen.offset_mm[0]:.1f}, {seen.offset_mm[1]:.1f} mm"
    if seen.distance_mm is not None:
        where += f", distance {seen.distance_mm:.0f} mm"
    if result.viewpoint_sigma_mm is not None:
        where += " (1σ " + ", ".join(f"{v:.2g}" for v in result.viewpoint_sigma_mm) + " mm)"
    focal_note = (
        f"; focal length {camera_focal_px:.0f} px at infinity ({focal_source})"
        if camera_focal_px is not None
        else f"; no focal length ({focal_source})"
        if focal_source != "given"
        else "; no focal length (give --camera-focal-px for the distance)"
    )
    click.echo(f"camera {where}, {result.viewpoint_source}{focal_note}")
    if result.distortion is not None:
        d = result.distortion
        click.echo(
            f"camera lens distortion modelled: k1 {d.k1:.4f}, k2 {d.k2:.4f} over the photo's "
            f"half-diagonal ({result.distortion_reason})"
        )
    click.echo(
        f"residual {result.rms:.4f} lens periods RMS; sets used: "
        + ", ".join(s.name for s in result.sets if s.used)
    )
    for s in result.sets:
        if not s.used:
            click.echo(f"  set {s.name} not used: {s.note}")
    click.echo(f"wrote {out_file}")
    _exit_if_uncertain(result, manifest.profile, f"{out_file} is written for a next pass")


# --------------------------------------------------------------------------- tone


@calibrate.group("tone")
def tone_group() -> None:
    """Measure the panel's tone response per channel (ramps, gamma or LUT, CIEDE2000)."""


@tone_group.command("patterns")
@click.option("--profile", "profile_name", required=True, help="The panel's profile.")
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False, path_type=Path))
@click.option(
    "--levels",
    type=click.IntRange(3, 256),
    default=16,
    show_default=True,
    help="Codes per ramp (3-256).",
)
@click.option("--no-brackets", is_flag=True, help="No bracketing frames (camera curve known).")
@click.option(
    "--compensate",
    is_flag=True,
    help="Verification frames: the ramps pre-compensated for PROFILE's measured colour.",
)
@click.option("--target", default="srgb", show_default=True, help="Target curve (--compensate).")
def tone_patterns_command(
    profile_name: str, out_dir: Path, levels: int, no_brackets: bool, compensate: bool, target: str
) -> None:
    """Write the tone frames (flat ramps, markers, wedge) and tone_manifest.json."""
    from calibration.tone_patterns import (
        DEFAULT_BRACKETS,
        nominal_exposure_note,
        write_tone_patterns,
    )
    from lfd.errors import InputError
    from lfd.profiles import resolve_profile

    profile = resolve_profile(profile_name)
    compensation = None
    if compensate:
        if profile.colour is None:
            raise InputError(
                f"{profile_name} has no measured tone to compensate for (run `lfd calibrate "
                "tone solve` first)"
            )
        compensation = (profile.colour, target)
    brackets = () if no_brackets or compensate else DEFAULT_BRACKETS
    manifest = write_tone_patterns(
        profile, out_dir, levels=levels, brackets=brackets, compensation=compensation
    )
    click.echo(f"wrote {len(manifest.names())} tone frames and tone_manifest.json to {out_dir}")
    click.echo("show each 1:1 full-screen, camera fixed, exposure manual; name each photo after")
    click.echo("its frame (tone-grey-017.png -> tone-grey-017.jpg)")
    if manifest.brackets:
        click.echo(nominal_exposure_note(manifest.brackets))


@tone_group.command("simulate")
@click.option("--profile", "profile_name", required=True, help="The TRUE profile of the panel.")
@click.option(
    "--patterns",
    "patterns_dir",
    required=True,
    type=click.Path(exists=True, file_okay=False, path_type=Path),
)
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False, path_type=Path))
@click.option("--set", "camera_options", multiple=True, metavar="KEY=VALUE")
@click.option("--optic", "optics_options", multiple=True, metavar="KEY=VALUE")
def tone_simulate_command(
    profile_name: str,
    patterns_dir: Path,
    out_dir: Path,
    camera_options: tuple[str, ...],
    optics_options: tuple[str, ...],
) -> None:
    """Photograph the tone frames with a simulated camera (panel curve: --optic gamma=...)."""
    from calibration.camera import CameraConfig, PanelOptics
    from calibration.tone_patterns import simulate_tone_captures
    from lfd.profiles import resolve_profile

    optics = PanelOptics().with_options(optics_options)
    files = simulate_tone_captures(
        resolve_profile(profile_name),
        patterns_dir,
        out_dir,
        CameraConfig().with_options(camera_options),
        optics,
    )
    click.echo(f"wrote {len(files)} tone captures and tone_truth.json to {out_dir}")
    click.echo(f"true panel curve: {optics.gamma}, black level {optics.black_level}")


def _tone_paths(fn):  # type: ignore[no-untyped-def]
    fn = click.option(
        "--captures",
        "captures_dir",
        required=True,
        type=click.Path(exists=True, file_okay=False, path_type=Path),
    )(fn)
    fn = click.option(
        "--patterns",
        "patterns_dir",
        required=True,
        type=click.Path(exists=True, file_okay=False, path_type=Path),
    )(fn)
    return click.option("--profile", "profile_name", required=True, help="The panel's profile.")(fn)


@tone_group.command("solve")
@_tone_paths
@click.option("--out", "out_file", required=True, type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "--camera-curve",
    default="srgb",
    show_default=True,
    help="srgb, linear, gamma:G, or debevec (recover it from the bracketing frames).",
)
@click.option("--cube", "cube_file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--target", default="srgb", show_default=True, help="Target curve of the .cube.")
@click.option("--report", "report_file", type=click.Path(dir_okay=False, path_type=Path))
def tone_solve_command(
    profile_name: str,
    patterns_dir: Path,
    captures_dir: Path,
    out_file: Path,
    camera_curve: str,
    cube_file: Path | None,
    target: str,
    report_file: Path | None,
) -> None:
    """Solve each channel's tone response; write PROFILE with it (and a .cube LUT)."""
    _check_outputs([out_file, cube_file, report_file], [profile_name, patterns_dir, captures_dir])
    from calibration.tone import solve_tone_from_folders, tone_to_profile, write_tone_cube
    from lfd.errors import InputError
    from lfd.profiles import resolve_profile, save_profile_file
    from lfd.profiles.io import atomic_write_text

    profile = resolve_profile(profile_name)
    manifest, result = solve_tone_from_folders(
        patterns_dir, captures_dir, camera_curve=camera_curve
    )
    if (manifest.profile.panel.width, manifest.profile.panel.height) != (
        profile.panel.width,
        profile.panel.height,
    ):
        raise InputError(f"the tone patterns in {patterns_dir} are for another panel size")
    new = tone_to_profile(profile, result, origin=str(captures_dir))
    save_profile_file(new, out_file)
    for name, fit in result.channels.items():
        click.echo(f"{name:5s} {fit.model:5s} gamma {fit.gamma:.4f} ± {fit.gamma_sigma:.1g} "
                   f"(50% gamma {fit.gamma50:.3f}): {fit.reason}")  # fmt: skip
    click.echo(f"camera curve: {result.camera}")
    if cube_file is not None:
        assert new.colour is not None
        write_tone_cube(new.colour, cube_file, target=target)
        click.echo(f"wrote {cube_file}")
    if report_file is not None:
        atomic_write_text(report_file, json.dumps(result.to_dict(), indent=2) + "\n")
    click.echo(_tone_sigma_line(result))
    click.echo(f"wrote {out_file} (verify it: lfd calibrate tone patterns --compensate ...)")
    _exit_if_tone_uncertain(result, f"{out_file} is written for a next pass")


@tone_group.command("verify")
@_tone_paths
@click.option("--out", "out_file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--camera-curve", default="srgb", show_default=True, help="srgb, linear, gamma:G.")
def tone_verify_command(
    profile_name: str,
    patterns_dir: Path,
    captures_dir: Path,
    out_file: Path | None,
    camera_curve: str,
) -> None:
    """CIEDE2000 of re-captured compensated ramps; exit 1 if DisplayCAL's criteria fail."""
    from calibration.tone import verify_tone_from_folders
    from lfd.errors import InputError
    from lfd.profiles import resolve_profile, save_profile_file

    _check_outputs([out_file], [profile_name, patterns_dir, captures_dir])
    profile = resolve_profile(profile_name)
    if profile.colour is None:
        raise InputError(f"{profile_name} has no measured tone to verify")
    manifest, verification = verify_tone_from_folders(
        patterns_dir, captures_dir, camera_curve=camera_curve
    )
    assert manifest.compensation is not None
    if (
        manifest.compensation[0]
        != profile.colour.model_copy(update={"delta_e_mean": None, "delta_e_max": None})
        and manifest.compensation[0] != profile.colour
    ):
        raise InputError(
            f"the frames in {patterns_dir} were compensated for another tone than {profile_name}'s"
        )
    worst = max(verification.delta_e, key=verification.delta_e.__getitem__)
    click.echo(
        f"ΔE00 mean {verification.mean:.2f}, max {verification.max:.2f} ({worst}): "
        + ("passes" if verification.passed else "FAILS")
        + " DisplayCAL's criteria (mean ≤ 1.0, max ≤ 3)"
    )
    if out_file is not None:
        colour = profile.colour.model_copy(
            update={
                "delta_e_mean": round(verification.mean, 4),
                "delta_e_max": round(verification.max, 4),
            }
        )
        save_profile_file(profile.model_copy(update={"colour": colour}), out_file)
        click.echo(f"wrote {out_file}")
    if not verification.passed:
        raise click.exceptions.Exit(1)


def _told_viewpoint(
    offset: tuple[float, float] | None, distance: tuple[float, float | None] | None
) -> Viewpoint | None:
    """The camera position given on the command line, or None (measured from the markers)."""
    if offset is None and distance is None:
        return None
    from calibration.viewpoint import Viewpoint

    return Viewpoint(
        offset_mm=(float(offset[0]), float(offset[1])) if offset else (0.0, 0.0),
        distance_mm=None if distance is None else float(distance[0]),
    )


def _note_exact_distance() -> None:
    click.echo(
        "lfd: note: the told --camera-distance is taken as exact; give its 1σ (MM±SD, a tape "
        "measure's few mm) to have it in the lens's uncertainty",
        err=True,
    )


def _with_lens_uncertainty(profile, result):  # type: ignore[no-untyped-def]
    """``profile`` with the lens's uncertainty in its provenance replaced by ``result``'s."""
    from lfd.profiles import DisplayProfile

    uncertainty = {**profile.provenance.uncertainty, **result.uncertainty}
    provenance = profile.provenance.model_copy(update={"uncertainty": uncertainty})
    updated = profile.model_copy(update={"provenance": provenance})
    return DisplayProfile.model_validate(updated.model_dump())


def _exit_if_uncertain(result, profile, written: str) -> None:  # type: ignore[no-untyped-def]
    """One line on stderr and exit 1 when the lens misses a target at 1σ (it says why).

    A result the solver cannot vouch for is never reported with exit 0 (issue 12 §4).
    """
    reason = result.uncertain_reason()
    if reason is None:
        return
    if "distance is unknown" in reason:
        from calibration.viewpoint import distance_tolerance_mm

        tolerance = distance_tolerance_mm(result.estimate.plane, profile)
        remedy = (
            "give the camera's focal length (--camera-focal-px PX from a camera "
            "calibration, or photos whose EXIF records the 35 mm-equivalent focal length) "
            f"or the distance measured to ±{tolerance:.1g} mm (--camera-distance MM±SD)"
        )
    elif "told camera distance" in reason:
        from calibration.viewpoint import distance_tolerance_mm

        tolerance = distance_tolerance_mm(result.estimate.plane, profile)
        remedy = (
            f"measure the distance to ±{tolerance:.1g} mm (--camera-distance MM±SD), or give "
            "the camera's focal length (--camera-focal-px PX) and leave the distance to the "
            "markers' pose"
        )
    elif "position from the markers" in reason:
        remedy = (
            "tell where the camera stood (--camera-offset X Y, --camera-distance MM) or "
            "photograph with the panel larger in the frame"
        )
    else:
        remedy = (
            "photograph again with more light and a still camera, or make patterns from "
            "this result and solve again"
        )
    click.echo(f"lfd: uncertain: {reason}; {remedy} ({written})", err=True)
    raise click.exceptions.Exit(1)


def _tone_sigma_line(result: ToneResult) -> str:
    """Each stored channel's 1σ as a colour error, against the tone target."""
    from calibration.tone import TONE_TARGET_DELTA_E

    worst = result.sigma_delta_e()
    return (
        "1σ as colour: "
        + ", ".join(f"{name} ΔE00 {error:.2g}" for name, (error, _) in worst.items())
        + f" at the worst code (target {TONE_TARGET_DELTA_E:g})"
    )


def _exit_if_tone_uncertain(result: ToneResult, written: str) -> None:
    """One line on stderr and exit 1 when a channel's 1σ misses the tone target (it says why).

    The tone's counterpart of :func:`_exit_if_uncertain`: a result the solver cannot vouch
    for is never reported with exit 0 (issue 12 §4).
    """
    reason = result.uncertain_reason()
    if reason is None:
        return
    if "add up" in reason:
        remedy = (
            "photograph PNG/RAW or at the camera's highest JPEG quality, fix the white "
            "balance, and turn off the panel's dynamic contrast"
        )
    else:
        remedy = (
            "raise the exposure (keeping white below saturation), lower the ISO, or use "
            "RAW-derived linear images (--camera-curve linear)"
        )
    click.echo(f"lfd: uncertain: {reason}; {remedy} ({written})", err=True)
    raise click.exceptions.Exit(1)


def _exif_focal(captures_dir: Path) -> ExifFocal | None:
    """The focal length recorded in the markers photo's EXIF, or None."""
    from calibration.exif_focal import exif_focal

    for path in sorted(captures_dir.glob("markers.*")):
        if path.is_file():
            return exif_focal(path)
    return None
