"""The calibration sweep: accuracy against capture conditions and cost (measures and prints).

::

    python -m bench.calibration_bench [--quick] [--json OUT.json] [--chart-dir docs]
        [--sweep NAME] [--principal-px X Y]

One simulated calibration per point: the moiré patterns built from a template (pitch 1 %
off, slope 2 % off) are photographed by the simulator and solved once
(:func:`calibration.solve.solve_lens`), and the tone ramps (8 codes a channel, a gamma
2.2 panel, an sRGB camera) are photographed and solved (:func:`calibration.tone.solve_tone`).
Each sweep changes one camera setting from the baseline and keeps the rest:

=============  ========================================================================
noise          full-well capacity (shot noise: SNR at white ``√(0.6·full_well)``)
blur           lens blur σ, camera px
exposure       share of the full well white reaches (too dark → saturated)
offset         camera moved sideways, mm, aimed at the panel's centre (told to the solver)
angle          camera roll about its axis, degrees
resolution     camera width (4:3), down to under-resolving the lenticules
jpeg           JPEG quality (0 = PNG)
captures       phase steps per fringe set (3 + 3·N lens frames) and tone codes per ramp
distortion     radial lens distortion ``k1`` over the frame's half-diagonal (``k2 = 0``)
tone_noise     full-well capacity with white at 0.8 of it (the tone's dark codes
               against the noise clipped at the camera's zero code)
start          how far the patterns' lens is from the truth ("truth": confirming a good
               calibration; pitch and slope relative, centre in periods; "template")
pose           a real Portrait at native size, 1600×1200 camera at "distance/offset" mm,
               aimed at the centre, **untold** to the solver (it estimates the position
               from the markers' pose, :mod:`calibration.pose`); no focal length
pose_focal     the same, with the camera's focal length given (as from EXIF)
raytrace       an independent camera model (:mod:`calibration.raytrace`: rays refracted
               by cylindrical lenslets of index ``n`` onto RGB stripes), compared with
               the lens the nominal viewer sees through those lenslets; ``off``: camera
               offset mm (told), ``untold``: position from the markers, ``truth``:
               patterns from the true lens
=============  ========================================================================

The pose and raytrace sweeps solve only the lens (the tone does not depend on them).

The distortion sweep's ``k1`` is normalised by the photo's half-diagonal
(:mod:`calibration.distortion` equation (2): ``k1·R`` camera px is how far the frame's
corner moves; what the solver reports); the simulated camera gets OpenCV's
``k1·(f/R)²`` (×104 for this camera's 5100-px focal length, ×1.6 for a phone's main
camera). Barrel distortion beyond −0.148 folds the frame's corner (not simulated).
``--principal-px X Y`` moves every camera's principal point (the distortion's centre)
off the frame's centre, which the solver's model assumes.

Each point is **ok** (every error within its target: pitch 1e-5 relative, lens angle
0.001°, centre 0.005 period, gamma 0.01; a LUT tone model within ΔE00 1 of the true
curve), **failed** (the method raised :class:`~lfd.errors.CalibrationError`: it said it
cannot answer), **uncertain** (outside a target, but within 3× the uncertainty the
method reported, so it said it could not meet the target), or **WRONG** (outside a
target, beyond 3× its reported uncertainty or while every reported 1σ is within its
target, without an error: that must not happen, and the summary counts it). The
`solve` column says what ``lfd calibrate solve`` does with the result: **exit 0** only
when every 1σ is within its target (:meth:`CalibrationResult.over_targets`), else
**uncertain (exit 1)** with the reason; a failure is **refused (exit 2)**. A camera the simulator refuses (a lens distortion that folds the
frame) is **not simulated**.

Scale: a 640×480 panel with a real Portrait's lens at twice the pitch (about 3 px per
lens period, ~200 lenticules; the tests' panel) and an 800×600 baseline camera (about
one camera px per panel px at ``fill`` 0.8), instead of a 1536×2048 Portrait and 12 MP:
the same equations at a size that keeps the default run within minutes on 2 cores.
The resolution sweep's 200-px camera sees a lens period of about 0.75 camera px.

Speed: each lens solve's time is also given as a ratio to a floor measured on the same
photos in the same run (turning every photo into linear grey light once, which any solver
must do); the CPU is named with its family and model number.

Charts: ``calibration_sweep.png`` (each error relative to its target against each
setting, failures marked) and ``calibration_time.png`` (error against solve time / floor)
in ``--chart-dir`` after a run of every sweep; ``calibration_pose.png`` (the pose sweeps'
errors against 3× their reported σ, exit statuses, and error against solve time / floor)
whenever both pose sweeps ran.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import subprocess
import sys
import time
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]

#: Targets (issue 5).
TARGETS = {"pitch": 1e-5, "angle": 1e-3, "center": 5e-3, "gamma": 1e-2}

#: A real Portrait's lens (LKG-PORT-05935) at twice the pitch, and a template-like start.
TRUE_LENS = {"pitch": 2 * 52.56046553048362, "slope": -7.1423088016812, "center": 0.4734522}
START_LENS = {"pitch": 104.0, "slope": -7.0, "center": 0.5}

#: The pose sweeps' camera positions on a real Portrait (nominal distance 401 mm, 120 mm
#: wide: offsets up to 40 mm are in the trusted range), "distance/offset" in mm, the
#: camera aimed at the panel's centre; the first is the nominal position, "350/60" the
#: issue's case.
POSE_VALUES = ["401/0", "301/0", "350/0", "450/0", "502/0", "401/20", "401/40", "350/30",
               "310/-25", "480/35", "350/60", "250/0", "560/0"]  # fmt: skip
POSE_QUICK = ["401/0", "301/0", "350/30", "350/60"]

#: A real Portrait's lens (LKG-PORT-05935) for the pose sweeps, at native resolution.
PORTRAIT_LENS = {"pitch": 52.56046553048362, "slope": -7.1423088016812, "center": 0.4734522}

#: name -> (setting, values, quick values, label)
SWEEPS: dict[str, tuple[str, list[Any], list[Any], str]] = {
    "noise": ("full_well_e", [48000, 12000, 3000, 1000, 300, 100], [12000, 1000, 100],
              "full-well capacity, e⁻ (less = noisier)"),
    "blur": ("blur_sigma_px", [0.0, 0.7, 1.5, 3.0, 6.0, 10.0], [0.7, 3.0, 10.0],
             "lens blur σ, camera px"),
    "exposure": ("exposure", [0.02, 0.05, 0.1, 0.3, 0.6, 0.9, 1.3, 2.0], [0.02, 0.6, 2.0],
                 "exposure (share of full well at white)"),
    "offset": ("offset_mm", [0.0, 25.0, 50.0, 100.0, 200.0], [0.0, 100.0],
               "sideways offset, mm (aimed at centre)"),
    "angle": ("roll_deg", [0.0, 5.0, 15.0, 30.0, 45.0], [0.0, 30.0], "camera roll, degrees"),
    "resolution": ("width", [200, 300, 400, 600, 800, 1200, 1600], [300, 800, 1600],
                   "camera width, px (4:3)"),
    "jpeg": ("jpeg_quality", [0, 95, 85, 70, 50, 30, 10], [0, 70, 10], "JPEG quality (0 = PNG)"),
    "captures": ("steps", [3, 4, 6, 8], [3, 8], "phase steps N (3 + 3N lens frames)"),
    "distortion": ("k1", [-0.14, -0.1, -0.05, -0.02, -0.01, 0.0, 0.01, 0.02, 0.05, 0.1, 0.2,
                          0.3, 0.4, 0.5],
                   [-0.05, 0.0, 0.05, 0.5], "radial distortion k1 (over the half-diagonal)"),
    "tone_noise": ("full_well_e", [12000, 3000, 1000, 500, 300], [1000, 300],
                   "white at 0.8 of the full well: full-well e⁻ (dark codes vs noise)"),
    "start": ("start", ["truth", 1e-5, 1e-4, 1e-3, "template"], ["truth", 1e-4],
              "start lens error (pitch, slope rel.; centre periods)"),
    "pose": ("pose", POSE_VALUES, POSE_QUICK,
             "Portrait: camera distance/offset mm, untold, no focal length"),
    "pose_focal": ("pose", POSE_VALUES, POSE_QUICK,
                   "Portrait: camera distance/offset mm, untold, focal length given"),
    "raytrace": ("raytrace", ["n=1.4", "n=1.49", "n=1.6", "n=1.8", "n=1.49 off=10",
                              "n=1.49 untold", "n=1.49 truth"], ["n=1.49", "n=1.49 untold"],
                 "ray-traced lenslets (index n), vs the lens the nominal viewer sees"),
}  # fmt: skip

#: Tone codes per ramp for the `captures` sweep's steps.
TONE_LEVELS_FOR_STEPS = {3: 4, 4: 6, 6: 8, 8: 16}


@dataclass
class Point:
    """One simulated calibration."""

    sweep: str
    value: Any
    lens_status: str = "ok"
    lens_note: str = ""
    pitch: float = math.nan
    angle: float = math.nan
    center: float = math.nan
    sigma_pitch: float = math.nan
    sigma_angle: float = math.nan
    sigma_center: float = math.nan
    solve_s: float = math.nan
    floor_s: float = math.nan
    frames: int = 0
    tone_status: str = "ok"
    tone_note: str = ""
    gamma: float = math.nan
    gamma_model: str = ""
    gamma_sigma: float = math.nan
    tone_delta_e: float = math.nan
    tone_s: float = math.nan
    extra: dict[str, Any] = field(default_factory=dict)


def _profiles() -> tuple[Any, Any]:
    from lfd.profiles import DisplayProfile, load_template

    template = load_template("lkg-portrait")

    def make(lens: dict[str, float]) -> DisplayProfile:
        panel = template.panel.model_copy(update={"width": 640, "height": 480})
        return DisplayProfile.model_validate(
            {
                **template.model_dump(),
                "panel": panel.model_dump(),
                "lens": template.lens.model_copy(update=lens).model_dump(),
            }
        )

    return make(TRUE_LENS), make(START_LENS)


#: Principal point offset of every camera, px (``--principal-px``).
PRINCIPAL_PX = (0.0, 0.0)


def _camera(sweep: str, value: Any, true: Any) -> Any:
    from calibration.camera import CameraConfig, camera_focal_px
    from calibration.distortion import half_diagonal

    base = CameraConfig(width=800, height=600, principal_px=PRINCIPAL_PX)
    setting = SWEEPS[sweep][0]
    if setting == "k1":  # over the half-diagonal → OpenCV's, over the focal length
        panel = true.panel
        focal = camera_focal_px(base, panel.width, panel.height, panel.dpi)
        ratio = (focal / half_diagonal(base.width, base.height)) ** 2
        return dataclasses.replace(base, k1=float(value) * ratio)
    if setting == "width":
        return dataclasses.replace(base, width=int(value), height=int(value) * 3 // 4)
    if setting == "offset_mm":
        return dataclasses.replace(base, offset_mm=(float(value), 0.0))
    if setting == "jpeg_quality":
        return dataclasses.replace(base, jpeg_quality=int(value) or None)
    if setting in ("steps", "start"):
        return base
    if sweep == "tone_noise":  # an 8-bit sRGB camera exposing white at 80 % of full scale
        return dataclasses.replace(base, exposure=0.8, full_well_e=float(value))
    return dataclasses.replace(base, **{setting: value})


def _jpeg(frames: dict[str, Any], quality: int | None) -> dict[str, Any]:
    """Round-trip every frame through a JPEG encoder (what a camera file would hold)."""
    if quality is None:
        return frames
    import cv2

    out = {}
    for name, frame in frames.items():
        ok, data = cv2.imencode(".jpg", frame[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, quality])
        assert ok
        out[name] = cv2.imdecode(data, cv2.IMREAD_COLOR)[:, :, ::-1]
    return out


def _start_for(value: Any, true: Any, start: Any) -> Any:
    """The `start` sweep's assumed profile: the truth, the truth off by ``value``, or the template."""
    if value == "template":
        return start
    error = 0.0 if value == "truth" else float(value)
    lens = true.lens
    return true.model_copy(
        update={
            "lens": lens.model_copy(
                update={
                    "pitch": lens.pitch * (1 + error),
                    "slope": lens.slope * (1 - error),
                    "center": lens.center + error,
                }
            )
        }
    )


def _portrait() -> tuple[Any, Any]:
    """The pose sweeps' true Portrait (a real unit's lens) and the template it starts from."""
    from lfd.profiles import load_template

    template = load_template("lkg-portrait")
    true = template.model_copy(update={"lens": template.lens.model_copy(update=PORTRAIT_LENS)})
    return true, template


def run_point(sweep: str, value: Any, true: Any, start: Any) -> Point:
    """Simulate and solve one point (lens, then tone; the pose sweeps only the lens)."""
    from calibration.camera import CameraConfig, PanelOptics, camera_focal_px, camera_viewpoint
    from calibration.patterns import design_patterns
    from calibration.simulate import simulate_frames
    from calibration.solve import solve_lens
    from calibration.tone import solve_tone
    from calibration.tone_patterns import design_tone_patterns, simulate_tone_frames
    from lfd.errors import CalibrationError, InputError

    point = Point(sweep, value)
    pose = SWEEPS[sweep][0] in ("pose", "raytrace")
    solve_options: dict[str, Any] = {}
    traced = None
    if sweep == "raytrace":
        from calibration.raytrace import RayTracedCamera
        from calibration.viewpoint import Viewpoint

        words = dict(w.split("=") if "=" in w else (w, "") for w in str(value).split())
        offset = float(words.get("off", 0.0))
        # A lenticule shows one colour's stripe: a camera channel reads up to 3× the
        # mean, so white is exposed at 0.2 of the full well (0.6 saturates).
        camera = CameraConfig(width=800, height=600, exposure=0.2, offset_mm=(offset, 0.0))
        traced = RayTracedCamera(true, camera, refractive_index=float(words["n"]), samples=3)
        if "untold" not in words:
            solve_options["viewpoint"] = Viewpoint((offset, 0.0))
        effective = traced.effective_lens()
        point.extra["paraxial_minus_effective"] = (
            f"sheet's paraxial pitch {true.lens.pitch / effective[0] - 1:+.1e} rel., centre "
            f"{true.lens.center - effective[2]:+.4f} off what the nominal viewer sees"
        )
        true = true.model_copy(
            update={"lens": true.lens.model_copy(update=dict(
                zip(("pitch", "slope", "center"), effective, strict=True)))}
        )  # fmt: skip
        start = true if "truth" in words else start  # confirming what the viewer sees
    elif pose:  # untold: the solver estimates the position from the markers
        true, start = _portrait()
        distance, offset = (float(v) for v in str(value).split("/"))
        camera = CameraConfig(width=1600, height=1200, distance_mm=distance,
                              offset_mm=(offset, 0.0))  # fmt: skip
        if sweep == "pose_focal":
            panel = true.panel
            solve_options["camera_focal_px"] = camera_focal_px(
                camera, panel.width, panel.height, panel.dpi
            )
    else:
        camera = _camera(sweep, value, true)
        solve_options["viewpoint"] = camera_viewpoint(camera)
        if sweep == "start":
            start = _start_for(value, true, start)
    optics = PanelOptics()
    steps = int(value) if sweep == "captures" else 4
    manifest = design_patterns(start, steps=steps)
    try:
        if traced is not None:
            frames = traced.frames(manifest)
        else:
            frames = _jpeg(simulate_frames(manifest, true, camera, optics), camera.jpeg_quality)
    except InputError as error:  # a camera the simulator refuses (a lens folding the frame)
        point.lens_status = point.tone_status = "not simulated"
        point.lens_note = str(error).split(": no real lens")[0][:110]
        return point
    point.frames = len(frames)
    # Floor: what any solver must do with these photos, turn each into linear grey light
    # once (the solve's speed is given as a ratio to it, issue 12 §6).
    from calibration.solve import _linear

    begin = time.perf_counter()
    for frame in frames.values():
        _linear(frame, "srgb")
    point.floor_s = time.perf_counter() - begin
    begin = time.perf_counter()
    try:
        result = solve_lens(manifest, frames, **solve_options)
    except CalibrationError as error:
        point.lens_status, point.lens_note = "failed", str(error).split(" (")[0][:90]
        point.extra["cli"] = "refused (exit 2)"
    else:
        est = result.estimate
        point.pitch = abs(est.pitch / true.lens.pitch - 1)
        point.angle = abs(est.angle_degrees - true.lens.angle_degrees)
        point.center = abs((est.center - true.lens.center + 0.5) % 1 - 0.5)
        point.sigma_pitch = result.uncertainty["pitch"] / true.lens.pitch
        point.sigma_angle = result.uncertainty["angle_degrees"]
        point.sigma_center = result.uncertainty["center"]
        point.extra["model"] = result.model
        point.extra["marker_rms"] = result.marker_rms
        point.extra["viewpoint"] = (
            f"{result.viewpoint_source}: offset "
            f"{', '.join(f'{v:.1f}' for v in result.viewpoint.offset_mm)} mm, distance "
            f"{'nominal' if result.viewpoint.distance_mm is None else f'{result.viewpoint.distance_mm:.1f} mm'}"
        )
        distortion = getattr(result, "distortion", None)
        if distortion is not None:
            point.extra["distortion_k1"] = distortion.k1
            point.extra["distortion_k2"] = distortion.k2
        # What `lfd calibrate solve` does with it: exit 0 only when every 1σ is within
        # its target (the result claims them), else "uncertain", exit 1.
        claims = not result.over_targets()
        point.extra["cli"] = "exit 0" if claims else "uncertain (exit 1)"
        over = [
            (key, getattr(point, key), getattr(point, f"sigma_{key}"))
            for key in ("pitch", "angle", "center")
            if getattr(point, key) > TARGETS[key]
        ]
        if over:
            # Outside a target: honest when the reported 1σ covers it (3σ) and the result
            # does not claim the targets (so the command exits 1), else wrong.
            honest = not claims and all(err <= 3 * sigma for _, err, sigma in over)
            point.lens_status = "uncertain" if honest else "WRONG"
            point.lens_note = ", ".join(
                f"{key} {err:.1e} (reported σ {sigma:.1e})" for key, err, sigma in over
            )
    point.solve_s = time.perf_counter() - begin
    if pose:  # the tone does not depend on where the camera stands
        point.tone_status = "not run"
        return point
    levels = TONE_LEVELS_FOR_STEPS.get(steps, 8) if sweep == "captures" else 8
    tone_manifest = design_tone_patterns(true, levels=levels, brackets=())
    tone_frames = _jpeg(
        simulate_tone_frames(tone_manifest, true, camera, optics), camera.jpeg_quality
    )
    begin = time.perf_counter()
    try:
        tone = solve_tone(tone_manifest, tone_frames)
    except CalibrationError as error:
        point.tone_status, point.tone_note = "failed", str(error).split(" (")[0][:90]
    else:
        channels = [tone.channels[c] for c in ("red", "green", "blue")]
        point.gamma = max(abs(c.gamma - 2.2) for c in channels)
        point.gamma_sigma = max(c.gamma_sigma for c in channels)
        point.gamma_model = "/".join(sorted({c.model for c in channels}))
        point.tone_delta_e = _tone_delta_e(tone)
        if point.gamma_model == "gamma" and point.gamma > TARGETS["gamma"]:
            honest = point.gamma <= 3 * point.gamma_sigma
            point.tone_status = "uncertain" if honest else "WRONG"
            point.tone_note = f"gamma off by {point.gamma:.3f} (σ {point.gamma_sigma:.3f})"
        elif point.gamma_model != "gamma" and point.tone_delta_e > 1.0:
            point.tone_status = "WRONG"
            point.tone_note = f"LUT misses the true curve by ΔE00 {point.tone_delta_e:.2f}"
    point.tone_s = time.perf_counter() - begin
    return point


def _tone_delta_e(tone: Any) -> float:
    """Worst CIEDE2000 between the chosen models and the true response (x**2.2)."""
    import numpy as np

    from calibration.tone import delta_e_2000
    from conversion.tone import channel_response

    x = np.linspace(0.0, 1.0, 256)
    worst = 0.0
    for index, name in enumerate(("red", "green", "blue")):
        primary = np.zeros(3)
        primary[index] = 1.0
        model = channel_response(tone.channels[name].channel_tone(), x)
        error = delta_e_2000(model[:, None] * primary, (x**2.2)[:, None] * primary)
        worst = max(worst, float(np.max(error)))
    return worst


def _machine() -> dict[str, str]:
    def run(command: list[str]) -> str:
        try:
            return subprocess.run(command, capture_output=True, text=True, timeout=10).stdout
        except (OSError, subprocess.SubprocessError):
            return ""

    lscpu = run(["lscpu"])
    model = next((line.split(":", 1)[1].strip() for line in lscpu.splitlines()
                  if line.startswith("Model name")), platform.processor())  # fmt: skip
    try:  # the CPU model number too: machines with one model name differ (issue 12 §6)
        info = Path("/proc/cpuinfo").read_text(encoding="utf-8", errors="replace")
        fields = dict(
            (k.strip(), v.strip())
            for k, _, v in (line.partition(":") for line in info.splitlines()[:30])
        )
        model += f" (family {fields.get('cpu family', '?')}, model {fields.get('model', '?')})"
    except OSError:
        pass
    import cv2
    import numpy as np

    return {
        "cpu": model,
        "nproc": run(["nproc"]).strip() or str(os.cpu_count()),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "opencv": cv2.__version__,
        "date": datetime.now(UTC).strftime("%Y-%m-%d"),
        "load": f"{os.getloadavg()[0]:.2f}",
    }


def _fmt(value: float, digits: str = ".1e") -> str:
    return "—" if math.isnan(value) else format(value, digits)


def print_table(points: list[Point]) -> None:
    """Markdown tables per sweep (what docs/benchmarks.md holds)."""
    for sweep, (_, _, _, label) in SWEEPS.items():
        rows = [p for p in points if p.sweep == sweep]
        if not rows:
            continue
        print(f"\n#### {sweep}: {label}\n")
        print("| value | lens | `solve` | pitch rel. err (σ) | angle err ° (σ) | centre err (σ) "
              "| solve s (× floor) | frames | tone | gamma err | tone ΔE00 vs truth | note |")  # fmt: skip
        print("|---|---|---|---:|---:|---:|---:|---:|---|---:|---:|---|")
        for p in rows:
            modelled = ""
            if "distortion_k1" in p.extra:
                modelled = (f"distortion modelled: k1 {p.extra['distortion_k1']:.4f}, "
                            f"k2 {p.extra['distortion_k2']:.4f}")  # fmt: skip
            seen = p.extra.get("viewpoint", "") if SWEEPS[sweep][0] == "pose" else ""
            seen = seen or p.extra.get("paraxial_minus_effective", "")
            note = "; ".join(n for n in (p.lens_note, modelled, seen, p.tone_note) if n)
            print(
                f"| {p.value} | {p.lens_status} | {p.extra.get('cli', '')} | "
                f"{_fmt(p.pitch)} ({_fmt(p.sigma_pitch)}) | {_fmt(p.angle)} "
                f"({_fmt(p.sigma_angle)}) | {_fmt(p.center)} ({_fmt(p.sigma_center)}) | "
                f"{p.solve_s:.2f} ({p.solve_s / p.floor_s:.0f}×) | "
                f"{p.frames} | {p.tone_status} | "
                f"{_fmt(p.gamma, '.4f')} ({p.gamma_model or '—'}) | {_fmt(p.tone_delta_e, '.2f')} | "
                f"{note} |"
            )


def chart(points: list[Point], folder: Path) -> list[Path]:
    """The two charts (module docstring)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metrics = (("pitch", "pitch"), ("angle", "angle"), ("center", "centre"), ("gamma", "gamma"))
    colours = {"pitch": "C0", "angle": "C1", "center": "C2", "gamma": "C3"}
    columns = 3
    rows_n = math.ceil(len(SWEEPS) / columns)
    fig, axes = plt.subplots(rows_n, columns, figsize=(16, 4.2 * rows_n), constrained_layout=True)
    for ax in axes.ravel()[len(SWEEPS) :]:
        ax.set_visible(False)
    for ax, (sweep, (_, _, _, label)) in zip(axes.ravel(), SWEEPS.items(), strict=False):
        rows = [p for p in points if p.sweep == sweep]
        xs = list(range(len(rows)))
        for key, name in metrics:
            ys = [
                p.tone_delta_e if key == "gamma" and p.gamma_model not in ("", "gamma")
                else getattr(p, key) / TARGETS[key]
                for p in rows
            ]  # fmt: skip
            ax.plot(xs, [max(y, 1e-4) for y in ys], "o-", color=colours[key], label=name, ms=4)
        for x, p in zip(xs, rows, strict=True):
            if p.lens_status == "failed":
                ax.plot(x, 3e3, "x", color="red", ms=10, mew=2)
            if p.tone_status == "failed":
                ax.plot(x, 1.2e3, "+", color="darkred", ms=10, mew=2)
            if "WRONG" in (p.lens_status, p.tone_status):
                ax.plot(x, 3e3, "s", mfc="none", color="black", ms=12)
            if "uncertain" in (p.lens_status, p.tone_status):
                ax.plot(x, 3e3, "o", mfc="none", color="grey", ms=12)
        ax.axhline(1.0, color="grey", ls="--", lw=1)
        ax.set_yscale("log")
        ax.set_ylim(5e-5, 1e4)
        ax.set_xticks(xs, [str(p.value) for p in rows], rotation=30)
        ax.set_title(f"{sweep}: {label}", fontsize=9)
        ax.set_ylabel("error / target (gamma: or ΔE00 for a LUT)")
    axes[0, 0].legend(fontsize=8, loc="upper left")
    fig.suptitle(
        "Calibration error relative to target (dashed = target; red × lens failed with "
        "CalibrationError, + tone failed; ○ outside target within reported 3σ; □ wrong answer)",
        fontsize=11,
    )
    sweep_path = folder / "calibration_sweep.png"
    fig.savefig(sweep_path, dpi=90)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
    ok = [p for p in points if p.lens_status != "failed"]
    for key, name in metrics[:3]:
        ax.scatter([p.solve_s / p.floor_s for p in ok],
                   [max(getattr(p, key) / TARGETS[key], 1e-4) for p in ok],
                   s=14, color=colours[key], label=name)  # fmt: skip
    ax.axhline(1.0, color="grey", ls="--", lw=1)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("lens solve time / floor (linearising the same photos once), same run")
    ax.set_ylabel("error / target")
    ax.set_title("Lens error against solve time (every successful point of every sweep)")
    ax.legend(fontsize=8)
    time_path = folder / "calibration_time.png"
    fig.savefig(time_path, dpi=90)
    plt.close(fig)
    return [sweep_path, time_path]


def chart_pose(points: list[Point], folder: Path) -> Path:
    """``calibration_pose.png``: the pose sweeps' errors and reported σ, and their cost."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(17, 4.6), constrained_layout=True)
    styles = {"pose": ("C3", "no focal length"), "pose_focal": ("C0", "focal length given")}
    for ax, key in zip(axes[:2], ("pitch", "center"), strict=True):
        for sweep, (colour, label) in styles.items():
            rows = [p for p in points if p.sweep == sweep]
            xs = range(len(rows))
            ax.plot(xs, [max(getattr(p, key) / TARGETS[key], 1e-3) for p in rows], "o",
                    color=colour, label=f"{label}: error")  # fmt: skip
            ax.plot(xs, [max(3 * getattr(p, f"sigma_{key}") / TARGETS[key], 1e-3) for p in rows],
                    "_", color=colour, ms=16, mew=2, label=f"{label}: 3 × reported σ")  # fmt: skip
            for x, p in zip(xs, rows, strict=True):
                if p.lens_status == "failed":
                    ax.plot(x, 2e3, "x", color=colour, ms=10, mew=2)
                elif p.extra.get("cli") == "exit 0":
                    ax.plot(x, 5e3, "v", color=colour, ms=6)
            ax.set_xticks(list(xs), [str(p.value) for p in rows], rotation=40)
        ax.axhline(1.0, color="grey", ls="--", lw=1)
        ax.set_yscale("log")
        ax.set_ylim(1e-3, 1e4)
        ax.set_xlabel("camera distance / offset, mm (Portrait, nominal 401 mm)")
        ax.set_ylabel(f"{'centre' if key == 'center' else key} / target")
        ax.set_title(f"{'centre' if key == 'center' else key}: error and 3σ (× refused, "
                     "▼ exit 0)", fontsize=10)  # fmt: skip
    axes[0].legend(fontsize=8, loc="lower left")
    ax = axes[2]
    for sweep, (colour, label) in styles.items():
        rows = [p for p in points if p.sweep == sweep and p.lens_status != "failed"]
        ax.scatter([p.solve_s / p.floor_s for p in rows],
                   [max(p.pitch / TARGETS["pitch"], 1e-3) for p in rows],
                   color=colour, label=label, s=18)  # fmt: skip
    ax.axhline(1.0, color="grey", ls="--", lw=1)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("lens solve time / floor (linearising the same photos once), same run")
    ax.set_ylabel("pitch error / target")
    ax.set_title("pitch error against solve time", fontsize=10)
    ax.legend(fontsize=8)
    path = folder / "calibration_pose.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    """Run the sweeps, print tables and a summary, write charts (and JSON)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="2-3 points per sweep")
    parser.add_argument("--json", type=Path, default=None, help="write every point as JSON")
    parser.add_argument("--chart-dir", type=Path, default=REPO / "docs")
    parser.add_argument("--sweep", action="append", choices=sorted(SWEEPS), default=None)
    parser.add_argument(
        "--principal-px", nargs=2, type=float, default=(0.0, 0.0), metavar=("X", "Y"),
        help="principal point offset from the frame's centre, camera px",
    )  # fmt: skip
    args = parser.parse_args(argv)
    global PRINCIPAL_PX
    PRINCIPAL_PX = (float(args.principal_px[0]), float(args.principal_px[1]))
    sys.path.insert(0, str(REPO))
    true, start = _profiles()
    machine = _machine()
    print(f"machine: {machine}; principal point offset {PRINCIPAL_PX} px")
    points: list[Point] = []
    started = time.perf_counter()
    for sweep in args.sweep or SWEEPS:
        _, values, quick, _ = SWEEPS[sweep]
        for value in quick if args.quick else values:
            point = run_point(sweep, value, true, start)
            points.append(point)
            print(
                f"{sweep:10s} {value!s:>7s}: lens {point.lens_status:6s} pitch "
                f"{_fmt(point.pitch)} angle {_fmt(point.angle)} centre {_fmt(point.center)} "
                f"({point.solve_s:.2f} s) [{point.extra.get('cli', '')}]  tone "
                f"{point.tone_status:6s} gamma "
                f"{_fmt(point.gamma, '.4f')}  {point.lens_note} {point.tone_note}",
                flush=True,
            )
    total = time.perf_counter() - started
    print_table(points)
    wrong = [p for p in points if "WRONG" in (p.lens_status, p.tone_status)]
    failed = [p for p in points if "failed" in (p.lens_status, p.tone_status)]
    print(f"\n{len(points)} points in {total:.0f} s: {len(failed)} with a reported failure, "
          f"{len(wrong)} WRONG (an answer outside the targets without an error)")  # fmt: skip
    for p in wrong:
        print(f"  WRONG: {p.sweep} = {p.value}: {p.lens_note} {p.tone_note}")
    if len({p.sweep for p in points}) == len(SWEEPS):
        args.chart_dir.mkdir(parents=True, exist_ok=True)
        for path in chart(points, args.chart_dir):
            print(f"wrote {path}")
    if {"pose", "pose_focal"} <= {p.sweep for p in points}:
        args.chart_dir.mkdir(parents=True, exist_ok=True)
        print(f"wrote {chart_pose(points, args.chart_dir)}")
    if args.json is not None:
        args.json.write_text(
            json.dumps({"machine": machine, "total_s": total, "principal_px": PRINCIPAL_PX,
                        "points": [dataclasses.asdict(p) for p in points]}, indent=2, default=str)
        )  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
