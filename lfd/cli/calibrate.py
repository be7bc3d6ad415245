"""``lfd calibrate``: measure a panel's lens with a camera (patterns, simulate, solve).

::

    lfd calibrate patterns --profile P --out DIR [--steps 4] [--encoding gamma:2.2]
    lfd calibrate simulate --profile TRUE --patterns DIR --out DIR
                           [--camera CAMERA.json] [--set KEY=VALUE ...]
                           [--optics OPTICS.json] [--optic KEY=VALUE ...]
    lfd calibrate solve --profile P --patterns DIR --captures DIR --out NEW.json
                        [--format lfd|looking-glass] [--camera-curve srgb]
                        [--camera-offset X Y] [--camera-distance MM] [--serial S]
                        [--report REPORT.json]

``patterns`` writes the images to show 1:1 on the panel and ``manifest.json``;
``simulate`` photographs them with a simulated camera (ground truth in ``truth.json``);
``solve`` matches captures to patterns by file stem, solves pitch, slope and center with
their uncertainties, and writes a new profile (atomically) with camera-calibration
provenance. Heavy modules load only when a subcommand runs.
"""

from __future__ import annotations

import json
from pathlib import Path

import click

__all__ = ["calibrate"]


@click.group("calibrate")
def calibrate() -> None:
    """Measure a panel's lens (and tone) with a camera."""


@calibrate.command("patterns")
@click.option(
    "--profile", "profile_name", required=True, help="Assumed profile (path, serial, model)."
)
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False, path_type=Path))
@click.option("--steps", default=4, show_default=True, help="Phase shifts per fringe set (3-16).")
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
    type=float,
    default=None,
    metavar="X Y",
    help="Camera offset from the panel's normal, mm.",
)
@click.option(
    "--camera-distance",
    type=float,
    default=None,
    metavar="MM",
    help="Camera distance, mm (default nominal).",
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
    camera_distance: float | None,
    serial: str | None,
    report_file: Path | None,
) -> None:
    """Solve pitch, slope and center from CAPTURES of the PATTERNS; write a new profile."""
    from calibration.solve import solve_lens_from_folders
    from calibration.viewpoint import Viewpoint
    from lfd.errors import InputError
    from lfd.profiles import resolve_profile, save_profile_file
    from lfd.profiles.io import atomic_write_text

    profile = resolve_profile(profile_name)
    viewpoint = Viewpoint(
        offset_mm=tuple(camera_offset) if camera_offset else (0.0, 0.0),  # type: ignore[arg-type]
        distance_mm=camera_distance,
    )
    manifest, result = solve_lens_from_folders(
        patterns_dir, captures_dir, camera_curve=camera_curve, viewpoint=viewpoint
    )
    if manifest.profile.panel != profile.panel:
        raise InputError(
            f"the patterns in {patterns_dir} were made for another panel than {profile_name}"
        )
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
    click.echo(
        f"residual {result.rms:.4f} lens periods RMS; sets used: "
        + ", ".join(s.name for s in result.sets if s.used)
    )
    for s in result.sets:
        if not s.used:
            click.echo(f"  set {s.name} not used: {s.note}")
    click.echo(f"wrote {out_file}")
