"""The converter benchmark: quality against time (measures and prints; never a test).

::

    python -m bench.convert_bench [--data ../shared/data] [--scenes N] [--chart PNG]
                                  [--json OUT.json] [--skip-speed]
    python -m bench.convert_bench --cold-only [--cold-repeat N] [--baseline CHECKOUT]
                                  [--cold-stages N]

What it measures
----------------
(a) **Middlebury** 2005/2006 HalfSize (``../shared/data/middlebury_2005_2006_halfsize``):
    views 0, 2–6 rendered from view 1 and its ground-truth disparity (``disp1``: value/8
    pixels per view step, 0 = unknown) and compared with the real photos.
(b) **Synthetic** scenes ray-cast by :mod:`conversion.samples` with exact depth: the
    centre camera's picture and depth in, every camera of a 40° rig as ground truth.

Per method: PSNR and SSIM over each view (leaving out the border strip the source
cannot see: the per-row run of render holes touching the frame edge the content moves
away from) and over the disoccluded pixels only (the other render holes); the Lai et al.
2018 warp error between adjacent views (flow and occlusion mask from the ground-truth
views, border strips left out); render+inpaint time per view.

Methods: ``baseline`` (nearest-pixel forward warp + OpenCV Telea per view: the naive
DIBR), the splatting renderer with ``telea``, ``ns``, ``layered`` (the default) and
``layered`` with Navier–Stokes inside, plus settings (no edge growth; view counts and
resolutions on the synthetic scene). Speed: rendering + masks of 1080p views, and
``lfd convert`` of a 1536×2048 picture with given depth to the Looking Glass Portrait.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEFAULT_DATA = REPO.parent / "shared" / "data"

#: name -> (render method, inpaint method, inpaint options, extra render_views options)
METHODS: dict[str, tuple[str, str, dict[str, Any], dict[str, Any]]] = {
    "baseline (nearest + telea)": ("nearest", "telea", {}, {"grow": 0}),
    "splat + telea": ("splat", "telea", {}, {}),
    "splat + ns": ("splat", "ns", {}, {}),
    "layered (default)": ("splat", "layered", {}, {}),
    "layered, ns inside": ("splat", "layered", {"inner": "ns"}, {}),
    "layered, no edge growth": ("splat", "layered", {}, {"grow": 0}),
}


@dataclass
class Score:
    """Mean scores of one method on one dataset."""

    method: str
    dataset: str
    psnr: float
    ssim: float
    psnr_holes: float
    ssim_holes: float
    warp_error: float
    ms_per_view: float
    views: int
    extra: dict[str, Any] = field(default_factory=dict)


def _evaluation_masks(
    disparity: np.ndarray, positions: np.ndarray, height: int, width: int
) -> tuple[np.ndarray, np.ndarray]:
    """Border strips (the source cannot see) and disocclusions, from a splat render."""
    from conversion.depth.cleanup import fill_unknown_depth
    from conversion.render import render_views

    filled = fill_unknown_depth(disparity)
    holes = render_views(np.zeros((height, width, 1), np.uint8), filled, positions).holes
    border = np.zeros_like(holes)
    for index, p in enumerate(positions):
        if p == 0:
            continue
        row_holes = holes[index]
        if p > 0:  # content moves left: the strip is at the right edge
            run = np.cumprod(row_holes[:, ::-1], axis=1)[:, ::-1].astype(bool)
        else:
            run = np.cumprod(row_holes, axis=1).astype(bool)
        border[index] = run
    return border, holes & ~border


def _score_views(
    rendered: np.ndarray,
    truth: np.ndarray,
    border: np.ndarray,
    disoccluded: np.ndarray,
) -> dict[str, float]:
    """Mean PSNR/SSIM over the views (border left out) and over disoccluded pixels."""
    from conversion.metrics import psnr, ssim

    values: dict[str, list[float]] = {"psnr": [], "ssim": [], "psnr_holes": [], "ssim_holes": []}
    for index in range(len(rendered)):
        keep = ~border[index]
        values["psnr"].append(psnr(rendered[index], truth[index], mask=keep))
        values["ssim"].append(ssim(rendered[index], truth[index], mask=keep))
        if disoccluded[index].sum() >= 20:
            values["psnr_holes"].append(
                psnr(rendered[index], truth[index], mask=disoccluded[index])
            )
            values["ssim_holes"].append(
                ssim(rendered[index], truth[index], mask=disoccluded[index])
            )
    return {
        key: float(np.mean([x for x in v if math.isfinite(x)])) if v else math.nan
        for key, v in values.items()
    }


def _run_method(
    name: str,
    image: np.ndarray,
    depth: np.ndarray,
    positions: np.ndarray,
    kind_options: dict[str, Any],
) -> tuple[np.ndarray, float]:
    from conversion.pipeline import render_views

    render_method, inpaint, inpaint_options, extra = METHODS[name]
    started = time.perf_counter()
    result = render_views(
        image,
        depth,
        positions,
        render_method=render_method,
        inpaint=inpaint,
        inpaint_options=inpaint_options,
        **kind_options,
        **extra,
    )
    return result.views, time.perf_counter() - started


def middlebury(data: Path, scenes: int | None, methods: list[str]) -> list[Score]:
    """Render views 0, 2–6 from view 1 + disp1 and score them against the photos."""
    from conversion.imageio import read_image
    from conversion.inputs import load_depth
    from conversion.metrics import flow_pairs, warp_error

    folder = data / "middlebury_2005_2006_halfsize"
    names = sorted(p.name for p in folder.iterdir() if (p / "disp1.png").exists())[:scenes]
    positions = np.array([-1.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0])  # views 0..6 from view 1
    per_method: dict[str, list[dict[str, float]]] = {m: [] for m in methods}
    for scene in names:
        source = read_image(folder / scene / "view1.png")
        depth = load_depth(folder / scene / "disp1.png", "disparity", invalid=0)
        truth = np.stack([read_image(folder / scene / f"view{j}.png") for j in range(7)])
        height, width = source.shape[:2]
        disparity = depth.values / 8.0
        border, disoccluded = _evaluation_masks(disparity, positions, height, width)
        flows = flow_pairs(truth)
        for method in methods:
            views, seconds = _run_method(
                method,
                source,
                depth,
                positions,
                {"depth_kind": "disparity", "disparity_scale": 0.125},
            )
            # Score views 0, 2..6 (view 1 is the source); the warp error runs over 0..6.
            others = [0, 2, 3, 4, 5, 6]
            scores = _score_views(views[others], truth[others], border[others], disoccluded[others])
            scores["warp_error"] = warp_error(views, flows=flows, exclude=border).mean
            scores["ms_per_view"] = 1000.0 * seconds / len(positions)
            per_method[method].append(scores)
        print(f"  middlebury {scene}: done", file=sys.stderr)
    return [_mean(method, "middlebury", rows, 7) for method, rows in per_method.items()]


def _mean(
    method: str, dataset: str, rows: list[dict[str, float]], views: int, **extra: Any
) -> Score:
    def avg(key: str) -> float:
        values = [r[key] for r in rows if math.isfinite(r[key])]
        return float(np.mean(values)) if values else math.nan

    return Score(
        method=method,
        dataset=dataset,
        psnr=avg("psnr"),
        ssim=avg("ssim"),
        psnr_holes=avg("psnr_holes"),
        ssim_holes=avg("ssim_holes"),
        warp_error=avg("warp_error"),
        ms_per_view=avg("ms_per_view"),
        views=views,
        extra=extra,
    )


def synthetic(methods: list[str], settings: list[tuple[int, int, int]]) -> list[Score]:
    """Ray-cast scenes: centre view + exact depth in, every rig camera as ground truth."""
    from conversion.geometry import camera_rig
    from conversion.metrics import flow_pairs, warp_error
    from conversion.samples import DEFAULT_SCENE, Pole, Scene, Sphere, raycast

    second = Scene(
        wall_z=1.6,
        floor_y=0.32,
        spheres=(
            Sphere((0.15, 0.05, 0.7), 0.09, (0.2, 0.8, 0.3), (0.1, 0.3, 0.1), 12.0),
            Sphere((-0.2, -0.08, 1.0), 0.18, (0.9, 0.9, 0.2), (0.5, 0.2, 0.6), 6.0),
        ),
        poles=(Pole(-0.32, 0.85, 0.004, -0.35), Pole(0.05, 1.3, 0.01, -0.2)),
    )
    scores: list[Score] = []
    for views, width, height in settings:
        per_method: dict[str, list[dict[str, float]]] = {m: [] for m in methods}
        for scene in (DEFAULT_SCENE, second):
            cameras = camera_rig(views, 40.0, width, height)
            truth_and_depth = [raycast(scene, camera, width, height) for camera in cameras]
            truth = np.stack([t for t, _ in truth_and_depth])
            (source_camera,) = camera_rig(1, 40.0, width, height)
            source, z = raycast(scene, source_camera, width, height)
            positions = np.array([c.x for c in cameras])
            fx = cameras[0].fx
            disparity = (fx * (1.0 / z - 1.0)).astype(np.float32)
            border, disoccluded = _evaluation_masks(disparity, positions, height, width)
            flows = flow_pairs(truth)
            for method in methods:
                rendered, seconds = _run_method(
                    method,
                    source,
                    z,
                    positions,
                    {"depth_kind": "metric", "fx": fx, "focal_distance": 1.0},
                )
                row = _score_views(rendered, truth, border, disoccluded)
                row["warp_error"] = warp_error(rendered, flows=flows, exclude=border).mean
                row["ms_per_view"] = 1000.0 * seconds / views
                per_method[method].append(row)
        for method, rows in per_method.items():
            scores.append(_mean(method, f"synthetic {views} views {width}x{height}", rows, views))
        print(f"  synthetic {views} views {width}x{height}: done", file=sys.stderr)
    return scores


def render_speed(repeat: int = 5) -> dict[str, float]:
    """Rendering + hole masks of 1080p views (blocky random disparity, ±2 % shifts)."""
    from conversion.render import render_views

    rng = np.random.default_rng(0)
    height, width = 1080, 1920
    image = rng.integers(0, 256, (height, width, 3), dtype=np.uint8)
    blocks = rng.random((height // 60 + 1, width // 60 + 1)) * 0.02 * width
    disparity = np.kron(blocks, np.ones((60, 60)))[:height, :width].astype(np.float32)
    disparity += np.linspace(0, 3, width, dtype=np.float32)[None, :]
    positions = np.linspace(-1, 1, 40)
    out: dict[str, float] = {}
    # Steady state: the kernel into reused output buffers (as a video loop would run).
    from conversion.render._kernels import nearest_rows, splat_rows

    views = np.empty((8, height, width, 3), np.uint8)
    holes = np.empty((8, height, width), np.bool_)
    no_depth = np.empty((1, 1, 1), np.float32)
    for name, call in (
        (
            "splat",
            lambda p: splat_rows(
                image, disparity, p, 0.0, 1.0, True, views, holes, no_depth, False
            ),
        ),
        ("nearest", lambda p: nearest_rows(image, disparity, p, 0.0, views, holes)),
    ):
        call(positions[:8])
        times = []
        for _ in range(repeat):
            for start in range(0, 40, 8):
                began = time.perf_counter()
                call(np.ascontiguousarray(positions[start : start + 8]))
                times.append((time.perf_counter() - began) / 8)
        out[f"{name} kernel into reused buffers, ms/view (median of {len(times)} × 8 views)"] = (
            1000 * float(np.median(times))
        )
        out[f"{name} kernel into reused buffers, ms/view (best)"] = 1000 * float(np.min(times))
    for method in ("splat", "nearest"):
        render_views(image, disparity, positions[:2], method=method)  # compile / load
        times = []
        for _ in range(repeat):
            started = time.perf_counter()
            render_views(image, disparity, positions, method=method)
            times.append(time.perf_counter() - started)
        out[f"{method} render_views (new output arrays), ms/view (median of {repeat} × 40)"] = (
            1000 * float(np.median(times)) / 40
        )
        out[f"{method} ms/view (best)"] = 1000 * float(np.min(times)) / 40
    return out


#: The I/O floor of a cold ``lfd convert`` (issue 12 §6): a new Python process that imports
#: OpenCV, reads the same picture and depth and writes a panel-sized and a quilt-sized PNG
#: with OpenCV. ``{picture}``, ``{depth}``, ``{folder}``: paths; sizes of the Portrait.
IO_FLOOR_SCRIPT = """
import cv2, numpy as np
picture = cv2.imread({picture!r}, cv2.IMREAD_COLOR)
depth = np.load({depth!r})
cv2.imwrite({folder!r} + "/floor_panel.png", cv2.resize(picture, (1536, 2048)))
cv2.imwrite({folder!r} + "/floor_quilt.png", cv2.resize(picture, (3360, 3360)))
"""


def _child_cpu_seconds() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _timed_run(argv: list[str], cwd: Path = REPO) -> tuple[float, float]:
    """Wall and CPU (user + system) seconds of one new process run in ``cwd``."""
    cpu, started = _child_cpu_seconds(), time.perf_counter()
    subprocess.run(argv, check=True, capture_output=True, cwd=cwd)
    return time.perf_counter() - started, _child_cpu_seconds() - cpu


def _medians(runs: list[tuple[float, float]]) -> tuple[float, float]:
    wall, cpu = (float(np.median(column)) for column in zip(*runs, strict=True))
    return wall, cpu


def sample_inputs(folder: Path) -> tuple[Path, Path]:
    """The 1536×2048 sample picture (PNG) and its metric depth (.npy) written into ``folder``."""
    import cv2

    from conversion.samples import sample_picture

    picture, z = sample_picture(384, 512)
    picture = cv2.resize(picture, (1536, 2048), interpolation=cv2.INTER_LINEAR)
    z = cv2.resize(z.astype(np.float32), (1536, 2048), interpolation=cv2.INTER_NEAREST)
    cv2.imwrite(str(folder / "in.png"), picture[:, :, ::-1])
    np.save(folder / "in_z.npy", z)
    return folder / "in.png", folder / "in_z.npy"


def cold_convert_speed(
    folder: Path, repeat: int = 9, baseline: Path | None = None
) -> dict[str, float]:
    """A cold ``lfd convert`` (new process) against the I/O floor, interleaved in one run.

    Each round runs the floor (:data:`IO_FLOOR_SCRIPT`), then the same command from
    ``baseline`` (a checkout of another revision, run from its own folder) when given,
    then the command from this checkout, so all see the same machine load; ratios are of
    the medians. CPU seconds (user + system of the child) are reported too: on a shared
    machine they move far less than wall time.
    """
    picture, depth = folder / "in.png", folder / "in_z.npy"
    command = [sys.executable, "-m", "lfd", "convert", str(picture), "--depth", str(depth)]
    command += ["--depth-kind", "metric", "-o", str(folder / "cli.png"), "--quilt", str(folder)]
    floor_script = IO_FLOOR_SCRIPT.format(
        picture=str(picture), depth=str(depth), folder=str(folder)
    )
    floor_command = [sys.executable, "-c", floor_script]
    checkouts = [REPO] if baseline is None else [baseline.resolve(), REPO]
    outputs = []
    for index, checkout in enumerate(checkouts):
        # The first run on a machine writes the kernels' cache; its outputs are kept apart
        # so that the two checkouts' files can be compared byte for byte.
        own = folder / f"check{index}"
        own.mkdir(exist_ok=True)
        first = [*command[: command.index("-o")], "-o", str(own / "cli.png"), "--quilt", str(own)]
        _timed_run(first, checkout)
        outputs.append({path.name: path.read_bytes() for path in sorted(own.glob("*.png"))})
    runs: dict[Path, list[tuple[float, float]]] = {checkout: [] for checkout in checkouts}
    floor: list[tuple[float, float]] = []
    for _ in range(repeat):
        floor.append(_timed_run(floor_command))
        for checkout in checkouts:
            runs[checkout].append(_timed_run(command, checkout))
    cli = runs[REPO]
    cli_wall, cli_cpu = _medians(cli)
    floor_wall, floor_cpu = _medians(floor)
    out = {
        "CLI, new process, median s (interpreter start included)": cli_wall,
        "CLI, new process, fastest s": float(min(wall for wall, _ in cli)),
        "CLI, new process, slowest s": float(max(wall for wall, _ in cli)),
        "I/O floor (new process: cv2 import, read both, write 2 PNGs), median s": floor_wall,
        "CLI / I/O floor, wall (medians)": cli_wall / floor_wall,
        "CLI, new process, median CPU s": cli_cpu,
        "I/O floor, median CPU s": floor_cpu,
        "CLI / I/O floor, CPU (medians)": cli_cpu / floor_cpu,
    }
    if baseline is not None:
        out["baseline and this checkout write the same bytes (1 = yes)"] = float(
            outputs[0] == outputs[1] and len(outputs[0]) == 2
        )
        base_wall, base_cpu = _medians(runs[checkouts[0]])
        out["baseline CLI, new process, median s"] = base_wall
        out["baseline CLI / I/O floor, wall (medians)"] = base_wall / floor_wall
        out["baseline CLI, new process, median CPU s"] = base_cpu
        out["baseline CLI / I/O floor, CPU (medians)"] = base_cpu / floor_cpu
    return out


#: One cold conversion in steps, each step's CPU seconds (``time.process_time``, all
#: threads) printed as ``name=seconds;...``: what a cold ``lfd convert`` pays, in order.
#: The profile step takes what the checkout's ``convert`` uses (the conversion target from
#: session 5 on, else the validated profile).
COLD_STAGES_SCRIPT = """
import time
clock = time.process_time
marks = [("start", clock())]
def mark(name): marks.append((name, clock()))
import cv2, numpy; mark("numpy + cv2 (the floor pays them too)")
import click, lfd.cli, lfd.cli.convert; mark("click + lfd.cli")
import conversion.pipeline as pipeline; mark("conversion.pipeline + its imports")
try:
    from lfd.profiles import resolve_conversion_target as resolve
except ImportError:
    from lfd.profiles import resolve_profile as resolve
resolve("lkg-portrait"); mark("profile (lkg-portrait)")
import conversion._numba_loading; mark("numba import")
import conversion.inpaint.layered, conversion.render, conversion.interlace.fast
mark("lfd's kernel modules")
from pathlib import Path
folder = Path({folder!r})
picture, depth = folder / "in.png", folder / "in_z.npy"
result = pipeline.convert(picture, depth=depth, depth_kind="metric")
mark("first convert (kernel loads, interlace plan)")
pipeline.write_conversion(result, folder / "stages.png", quilt_path=folder / "stages")
mark("write panel + quilt")
pipeline.convert(picture, depth=depth, depth_kind="metric"); mark("second convert (warm)")
print(";".join(f"{{n}}={{b - a:.4f}}" for (_, a), (n, b) in zip(marks, marks[1:])))
"""


def cold_stages(folder: Path, repeat: int, baseline: Path | None = None) -> dict[str, float]:
    """Minimum CPU seconds of each step of :data:`COLD_STAGES_SCRIPT`, rounds interleaved."""
    (folder / "stages").mkdir(exist_ok=True)
    script = COLD_STAGES_SCRIPT.format(folder=str(folder))
    checkouts = [REPO] if baseline is None else [baseline.resolve(), REPO]
    found: dict[tuple[Path, str], list[float]] = {}
    for _ in range(repeat):
        for checkout in checkouts:
            done = subprocess.run(
                [sys.executable, "-c", script], check=True, capture_output=True, text=True,
                cwd=checkout,
            )  # fmt: skip
            for pair in done.stdout.strip().splitlines()[-1].split(";"):
                name, seconds = pair.rsplit("=", 1)
                found.setdefault((checkout, name), []).append(float(seconds))
    label = {REPO: "this checkout"} if baseline is None else {
        checkouts[0]: "baseline", REPO: "this checkout"
    }  # fmt: skip
    return {
        f"{label[checkout]}: {name}, min CPU s": min(values)
        for (checkout, name), values in found.items()
    }


def cold_chart(cold: dict[str, float], path: Path, title: str = "") -> None:
    """Where a cold command's CPU goes, per step (bars), against the I/O floor's CPU (line).

    ``cold`` holds :func:`cold_convert_speed`'s and :func:`cold_stages`'s figures.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    suffix = ", min CPU s"
    rows = [label for label in ("baseline", "this checkout") if f"{label}: " in " ".join(cold)]
    steps = list(dict.fromkeys(
        key.split(": ", 1)[1][: -len(suffix)] for key in cold if key.endswith(suffix)
    ))  # fmt: skip
    steps = [step for step in steps if not step.startswith("second convert")]
    figure, axis = plt.subplots(figsize=(11, 1.6 + 0.9 * len(rows)))
    colours = plt.get_cmap("tab20").colors
    for row, label in enumerate(rows):
        left = 0.0
        for index, step in enumerate(steps):
            width = cold.get(f"{label}: {step}{suffix}", 0.0)
            axis.barh(row, width, left=left, color=colours[index % 20],
                      label=step if row == 0 else None)  # fmt: skip
            left += width
        total = "CLI, new process, median CPU s" if label == "this checkout" else (
            "baseline CLI, new process, median CPU s"
        )  # fmt: skip
        if total in cold:
            axis.plot([cold[total]], [row], "k|", markersize=28)
    floor = cold.get("I/O floor, median CPU s")
    if floor:
        for factor, style in ((1, "-"), (2, "--")):
            axis.axvline(factor * floor, color="grey", linestyle=style)
            axis.text(factor * floor, len(rows) - 0.45, f"{factor}x I/O floor", ha="center")
    axis.set_yticks(range(len(rows)), rows)
    axis.set_xlabel("CPU seconds of a cold lfd convert (steps: minima; | = median of the command)")
    axis.set_ylim(-0.6, len(rows) - 0.2)
    axis.set_title(title, fontsize=9)
    axis.legend(loc="upper center", bbox_to_anchor=(0.5, -0.35), ncol=3, fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def convert_speed(repeat: int = 3, cold_repeat: int = 9) -> dict[str, float]:
    """``lfd convert`` of a 1536×2048 picture with given depth → Portrait (48 views)."""
    from conversion.pipeline import convert, write_conversion

    folder = Path(tempfile.mkdtemp(prefix="lfd-bench-"))
    sample_inputs(folder)
    out: dict[str, float] = {}
    warm = []
    for _ in range(repeat + 1):
        started = time.perf_counter()
        result = convert(folder / "in.png", depth=folder / "in_z.npy", depth_kind="metric")
        write_conversion(result, folder / "panel.png", quilt_path=folder)
        warm.append(time.perf_counter() - started)
    out["API, warm process, median s (read, convert, write panel + quilt)"] = float(
        np.median(warm[1:])
    )
    out.update(cold_convert_speed(folder, cold_repeat))
    return out


def machine_line() -> str:
    """CPU model name and number, CPU count, 1-minute load average (issue 12 §6)."""
    fields: dict[str, str] = {}
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            fields.setdefault(key.strip(), value.strip())
    except OSError:
        pass
    name = fields.get("model name", platform.processor() or platform.machine())
    return (
        f"machine: {name} (model {fields.get('model', '?')}), {os.cpu_count()} CPUs, "
        f"load {os.getloadavg()[0]:.1f}, python {platform.python_version()}, "
        f"{time.strftime('%Y-%m-%d')}"
    )


def chart(scores: list[Score], path: Path) -> None:
    """Quality (PSNR, disoccluded PSNR, warp error) against time per view."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    datasets = ["middlebury", *sorted({s.dataset for s in scores if s.dataset != "middlebury"})]
    datasets = [d for d in datasets if any(s.dataset == d for s in scores)][:3]
    figure, axes = plt.subplots(len(datasets), 3, figsize=(15, 4.2 * len(datasets)), squeeze=False)
    markers = dict(zip(METHODS, "osD^vP", strict=True))
    colours = dict(
        zip(
            METHODS,
            ["tab:red", "tab:blue", "tab:orange", "tab:green", "tab:olive", "tab:purple"],
            strict=True,
        )
    )
    for row, dataset in enumerate(datasets):
        for column, (key, label) in enumerate(
            [
                ("psnr", "PSNR, whole view (dB)"),
                ("psnr_holes", "PSNR, disoccluded pixels (dB)"),
                ("warp_error", "warp error (lower is better)"),
            ]
        ):
            axis = axes[row][column]
            for score in scores:
                if score.dataset != dataset:
                    continue
                axis.scatter(
                    score.ms_per_view,
                    getattr(score, key),
                    marker=markers.get(score.method, "o"),
                    s=70,
                    label=score.method,
                    color=colours.get(score.method),
                )
            axis.set_xlabel("render + inpaint time per view (ms)")
            axis.set_ylabel(label)
            axis.set_title(dataset)
            axis.grid(alpha=0.3)
        axes[row][0].legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=90)


def _table(scores: list[Score]) -> str:
    lines = [
        "| dataset | method | PSNR dB | SSIM | PSNR holes dB | SSIM holes | warp error ×10⁻³ | ms/view |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for s in scores:
        lines.append(
            f"| {s.dataset} | {s.method} | {s.psnr:.2f} | {s.ssim:.4f} | {s.psnr_holes:.2f} | "
            f"{s.ssim_holes:.3f} | {1000 * s.warp_error:.3f} | {s.ms_per_view:.1f} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    parser.add_argument("--scenes", type=int, default=None, help="Middlebury scenes (default all)")
    parser.add_argument(
        "--chart", type=Path, default=REPO / "docs" / "converter_quality_vs_time.png"
    )
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--skip-speed", action="store_true")
    parser.add_argument("--speed-only", action="store_true", help="only the speed figures")
    parser.add_argument(
        "--cold-only", action="store_true", help="only a cold lfd convert against its I/O floor"
    )
    parser.add_argument("--cold-repeat", type=int, default=9, help="rounds of CLI + floor")
    parser.add_argument(
        "--baseline",
        type=Path,
        default=None,
        help="with --cold-only: also time this checkout of another revision in each round",
    )
    parser.add_argument(
        "--cold-stages",
        type=int,
        default=0,
        metavar="N",
        help="with --cold-only: also N rounds of a cold conversion's CPU per step",
    )
    parser.add_argument(
        "--cold-chart",
        type=Path,
        default=None,
        metavar="PNG",
        help="with --cold-stages: chart the steps against the floor",
    )
    parser.add_argument("--quick", action="store_true", help="2 scenes, one synthetic setting")
    parser.add_argument("--from-json", type=Path, default=None, help="re-print and re-plot a run")
    args = parser.parse_args(argv)
    if args.from_json is not None:
        saved = json.loads(args.from_json.read_text())
        scores = [Score(**row) for row in saved["scores"]]
        print(_table(scores))
        for key, value in saved.get("speed", {}).items():
            print(f"- {key}: {value:.3f}")
        if args.chart:
            chart(scores, args.chart)
        return 0
    if args.cold_only:
        print(machine_line())
        folder = Path(tempfile.mkdtemp(prefix="lfd-bench-"))
        sample_inputs(folder)
        cold = cold_convert_speed(folder, args.cold_repeat, args.baseline)
        if args.cold_stages:
            cold.update(cold_stages(folder, args.cold_stages, args.baseline))
        for key, value in cold.items():
            print(f"- {key}: {value:.3f}")
        print(machine_line())
        if args.cold_chart and args.cold_stages:
            cold_chart(cold, args.cold_chart, machine_line())
            print(f"chart: {args.cold_chart}")
        return 0
    if args.speed_only:
        print(machine_line())
        for key, value in {**render_speed(), **convert_speed()}.items():
            print(f"- {key}: {value:.3f}")
        return 0
    methods = list(METHODS)
    scores: list[Score] = []
    if (args.data / "middlebury_2005_2006_halfsize").is_dir():
        scores += middlebury(args.data, 2 if args.quick else args.scenes, methods)
    else:
        print(f"Middlebury data not found under {args.data}: skipped", file=sys.stderr)
    settings = [(9, 210, 280)] if args.quick else [(9, 420, 560), (25, 420, 560), (9, 210, 280)]
    scores += synthetic(methods, settings)
    speed = {} if args.skip_speed else {**render_speed(), **convert_speed()}
    print(machine_line())
    print(_table(scores))
    for key, value in speed.items():
        print(f"- {key}: {value:.3f}")
    if args.chart:
        chart(scores, args.chart)
        print(f"chart: {args.chart}")
    if args.json:
        args.json.write_text(
            json.dumps({"scores": [asdict(s) for s in scores], "speed": speed}, indent=1)
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
