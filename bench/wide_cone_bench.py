"""Wide view cones with near objects: hole filling against ray-cast truth (measures, prints).

::

    python -m bench.wide_cone_bench [--chart docs/wide_cone_chart.png] [--json OUT.json]
                                    [--middlebury N] [--data ../shared/data]

Scenes: :mod:`conversion.samples` scenes ray-cast at 320×240 for a 40° cone with
objects close to the camera (large disocclusions and content entering from beyond the
frame edge): the centre camera's picture and exact depth in, 9 rig cameras as ground
truth. Scores as ``bench/convert_bench.py``: PSNR over each view without the border
strip the source cannot see, PSNR over the disoccluded pixels, and PSNR over the whole
view *including* the border strip (what beyond-the-edge fill is judged on). Methods: the
naive baseline (nearest warp + Telea), ``layered`` (default) and ``exemplar``. With
``--middlebury N``, the first N Middlebury scenes too (the gain there must be kept).

Time per view is render + inpaint; the floor is the plain splat render with no fill
(``inpaint none``) measured in the same run, so speed is reported as a ratio to it.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from pathlib import Path

import numpy as np

from bench.convert_bench import DEFAULT_DATA, _evaluation_masks, _score_views

METHODS: dict[str, tuple[str, str]] = {
    "floor (splat, no fill)": ("splat", "none"),
    "baseline (nearest + telea)": ("nearest", "telea"),
    "layered (default)": ("splat", "layered"),
    "exemplar": ("splat", "exemplar"),
}


def scenes() -> dict[str, object]:
    from conversion.samples import DEFAULT_SCENE, Pole, Scene, Sphere

    near = Scene(
        wall_z=1.5,
        floor_y=0.3,
        spheres=(
            Sphere((-0.1, 0.0, 0.55), 0.12, (0.95, 0.55, 0.1), (0.7, 0.1, 0.1), 9.0),
            Sphere((0.25, -0.06, 0.75), 0.1, (0.2, 0.5, 0.95), (0.9, 0.9, 0.95), 7.0),
        ),
        poles=(Pole(x=0.05, z=0.6, radius=0.01, top=-0.25),),
    )
    edge = Scene(
        wall_z=1.4,
        floor_y=0.28,
        spheres=(
            Sphere((0.33, 0.02, 0.6), 0.14, (0.3, 0.85, 0.3), (0.1, 0.3, 0.1), 12.0),
            Sphere((-0.3, -0.05, 0.7), 0.12, (0.9, 0.9, 0.2), (0.5, 0.2, 0.6), 6.0),
        ),
    )
    return {"default scene": DEFAULT_SCENE, "near objects": near, "objects at the edges": edge}


def _psnr_all(rendered: np.ndarray, truth: np.ndarray) -> float:
    from conversion.metrics import psnr

    values = [psnr(r, t) for r, t in zip(rendered, truth, strict=True)]
    return float(np.mean([v for v in values if math.isfinite(v)]))


def run_scene(name: str, scene: object, views: int, width: int, height: int) -> dict:
    from conversion.geometry import camera_rig
    from conversion.pipeline import render_views
    from conversion.samples import raycast

    cameras = camera_rig(views, 40.0, width, height)
    truth = np.stack([raycast(scene, camera, width, height)[0] for camera in cameras])
    (centre,) = camera_rig(1, 40.0, width, height)
    source, z = raycast(scene, centre, width, height)
    positions = np.array([c.x for c in cameras])
    fx = cameras[0].fx
    disparity = (fx * (1.0 / z - 1.0)).astype(np.float32)
    border, disoccluded = _evaluation_masks(disparity, positions, height, width)
    out: dict = {"scene": name, "hole_fraction": float((border | disoccluded).mean())}
    for method, (render_method, inpaint) in METHODS.items():
        options = {"grow": 0} if render_method == "nearest" else {}
        kwargs = dict(depth_kind="metric", fx=fx, focal_distance=1.0,
                      render_method=render_method, inpaint=inpaint, **options)  # fmt: skip
        render_views(source, z, positions, **kwargs)  # warm (numba, caches)
        best = math.inf
        for _ in range(3):
            started = time.perf_counter()
            result = render_views(source, z, positions, **kwargs)
            best = min(best, time.perf_counter() - started)
        row = _score_views(result.views, truth, border, disoccluded)
        row["psnr_with_border"] = _psnr_all(result.views, truth)
        row["ms_per_view"] = 1000 * best / views
        out[method] = row
    return out


def middlebury_rows(data: Path, count: int) -> list[dict]:
    from bench.convert_bench import middlebury

    names = [m for m in METHODS if m != "floor (splat, no fill)"]
    import bench.convert_bench as cb

    saved = dict(cb.METHODS)
    cb.METHODS.update({m: (*METHODS[m], {}, {"grow": 0} if "nearest" in m else {}) for m in names})
    try:
        scores = middlebury(data, count, names)
    finally:
        cb.METHODS.clear()
        cb.METHODS.update(saved)
    return [
        {"method": s.method, "psnr": s.psnr, "psnr_holes": s.psnr_holes,
         "ms_per_view": s.ms_per_view}
        for s in scores
    ]  # fmt: skip


def chart(results: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    floor = np.mean([r["floor (splat, no fill)"]["ms_per_view"] for r in results])
    for method, marker in zip(list(METHODS)[1:], "osD", strict=True):
        xs = [r[method]["ms_per_view"] / floor for r in results]
        ys = [r[method]["psnr_holes"] for r in results]
        ax.scatter(xs, ys, marker=marker, s=60, label=method)
        for r, x, y in zip(results, xs, ys, strict=True):
            ax.annotate(r["scene"], (x, y), fontsize=7, xytext=(4, 2), textcoords="offset points")
    ax.set_xscale("log")
    ax.set_xlabel("time per view / plain splat render (same run)")
    ax.set_ylabel("PSNR over disoccluded pixels, dB")
    ax.set_title("Wide cone (40°, near objects): hole-fill quality vs time")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.stem}.tmp.png")
    fig.savefig(temporary, dpi=110)
    temporary.replace(path)


def cpu_model() -> str:
    try:
        info = Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.processor() or "unknown CPU"
    name = next((ln.split(":", 1)[1].strip() for ln in info.splitlines()
                 if ln.startswith("model name")), "unknown CPU")  # fmt: skip
    model = next((ln.split(":", 1)[1].strip() for ln in info.splitlines()
                  if ln.startswith("model\t")), "?")  # fmt: skip
    return f"{name} (model {model})"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--chart", type=Path, default=None)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--views", type=int, default=9)
    parser.add_argument("--size", default="320x240")
    parser.add_argument("--middlebury", type=int, default=0)
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.size.split("x"))
    print(f"CPU: {cpu_model()}; load {Path('/proc/loadavg').read_text().split()[0]}")
    results = [run_scene(n, s, args.views, width, height) for n, s in scenes().items()]
    header = f"{'scene':22} {'method':28} {'PSNR':>6} {'holes':>6} {'w/ edge':>7} {'ms/view':>8} {'×floor':>7}"
    print(header)
    for r in results:
        floor = r["floor (splat, no fill)"]["ms_per_view"]
        for method in list(METHODS)[1:]:
            row = r[method]
            print(f"{r['scene']:22} {method:28} {row['psnr']:6.2f} {row['psnr_holes']:6.2f} "
                  f"{row['psnr_with_border']:7.2f} {row['ms_per_view']:8.2f} "
                  f"{row['ms_per_view'] / floor:7.1f}")  # fmt: skip
    base = "baseline (nearest + telea)"
    for method in ("layered (default)", "exemplar"):
        gain = np.mean([r[method]["psnr"] - r[base]["psnr"] for r in results])
        gain_holes = np.mean([r[method]["psnr_holes"] - r[base]["psnr_holes"] for r in results])
        gain_edge = np.mean(
            [r[method]["psnr_with_border"] - r[base]["psnr_with_border"] for r in results]
        )
        print(f"mean gain of {method} over the baseline: {gain:+.2f} dB (views), "
              f"{gain_holes:+.2f} dB (holes), {gain_edge:+.2f} dB (with the edge strip)")  # fmt: skip
    middle: list[dict] = []
    if args.middlebury:
        middle = middlebury_rows(args.data, args.middlebury)
        for row in middle:
            print(f"middlebury ({args.middlebury} scenes) {row['method']:28} "
                  f"{row['psnr']:6.2f} {row['psnr_holes']:6.2f} {row['ms_per_view']:8.2f}")  # fmt: skip
    if args.chart:
        chart(results, args.chart)
        print(f"chart: {args.chart}")
    if args.json:
        args.json.write_text(json.dumps({"cpu": cpu_model(), "scenes": results,
                                         "middlebury": middle}, indent=1))  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
