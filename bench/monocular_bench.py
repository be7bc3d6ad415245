"""The monocular path measured: depth from one picture against Middlebury ground truth.

::

    python -m bench.monocular_bench [--data ../shared/data] [--scenes N] [--chart PNG]

For each Middlebury 2005/2006 HalfSize scene, view 1 alone goes to each depth source:
``heuristic`` (no weights) and ``depth-anything-v2`` where weights are installed
(``lfd models fetch depth-anything-v2-small``; the source is skipped, and said so,
without them). Ground truth: ``disp1`` (value/8 px per view step, 0 = unknown).

Depth accuracy, over pixels with known disparity:

- **Spearman ρ** between the estimate (inverse depth, larger = nearer) and the true
  disparity: does the order of near and far match (1 = perfect, 0 = none).
- **affine RMSE**: the estimate fitted to the true disparity by least squares
  (``a·est + b``: monocular depth has no scale), the residual in pixels per view step.

Views against real photos: views 0, 2–6 rendered from view 1 with the *fitted* estimate
(so the scale is the truth's and only the shape is the source's), ``layered`` fill,
PSNR as ``bench/convert_bench.py`` (border strip left out), next to the same with the
true disparity. Time: depth estimation per picture, as a ratio to the given-depth path
(wrapping the true map) measured in the same run.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from bench.convert_bench import DEFAULT_DATA, _evaluation_masks, _score_views
from bench.wide_cone_bench import cpu_model


def _spearman(a: np.ndarray, b: np.ndarray) -> float:
    ra = np.argsort(np.argsort(a)).astype(np.float64)
    rb = np.argsort(np.argsort(b)).astype(np.float64)
    return float(np.corrcoef(ra, rb)[0, 1])


def sources() -> dict[str, str]:
    from conversion.depth.depth_anything import find_depth_anything_model

    found = {"heuristic": "heuristic"}
    if find_depth_anything_model() is not None:
        found["depth-anything-v2"] = "depth-anything-v2"
    else:
        print("depth-anything-v2: no weights here (lfd models fetch depth-anything-v2-small); "
              "skipped", file=sys.stderr)  # fmt: skip
    return found


def run(data: Path, scenes: int) -> list[dict]:
    from conversion.depth import estimate_depth
    from conversion.imageio import read_image
    from conversion.inputs import load_depth
    from conversion.pipeline import render_views

    folder = data / "middlebury_2005_2006_halfsize"
    names = sorted(p.name for p in folder.iterdir() if (p / "disp1.png").exists())[:scenes]
    positions = np.array([-1.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
    others = [0, 2, 3, 4, 5, 6]
    rows = []
    chosen = sources()
    for scene in names:
        source = read_image(folder / scene / "view1.png")
        truth_map = load_depth(folder / scene / "disp1.png", "disparity", invalid=0)
        truth = np.stack([read_image(folder / scene / f"view{j}.png") for j in range(7)])
        height, width = source.shape[:2]
        disparity = truth_map.values / 8.0
        known = truth_map.valid & np.isfinite(disparity)
        border, disoccluded = _evaluation_masks(disparity, positions, height, width)
        started = time.perf_counter()
        estimate_depth(source, "given", depth=truth_map)
        floor = time.perf_counter() - started
        given = render_views(source, truth_map, positions, depth_kind="disparity", inpaint="layered",
                             disparity_scale=0.125)  # fmt: skip
        row = {"scene": scene, "floor_s": floor,
               "ground truth": {"psnr": _score_views(given.views[others], truth[others],
                                                     border[others], disoccluded[others])["psnr"]}}  # fmt: skip
        for name, backend in chosen.items():
            estimate_depth(source[:64, :64], backend)  # warm (model load, numba)
            started = time.perf_counter()
            estimate = estimate_depth(source, backend)
            seconds = time.perf_counter() - started
            values = np.asarray(estimate.values, dtype=np.float64)
            if estimate.kind == "metric":
                values = 1.0 / np.maximum(values, 1e-6)
            x, y = values[known], disparity[known].astype(np.float64)
            a, b = np.polyfit(x, y, 1)
            fitted = (a * values + b).astype(np.float32)
            rmse = float(np.sqrt(np.mean((a * x + b - y) ** 2)))
            views = render_views(
                source, fitted, positions, depth_kind="disparity", inpaint="layered"
            ).views
            scores = _score_views(views[others], truth[others], border[others],
                                  disoccluded[others])  # fmt: skip
            row[name] = {"spearman": _spearman(x, y), "affine_rmse_px": rmse,
                         "psnr": scores["psnr"], "seconds": seconds}  # fmt: skip
        rows.append(row)
        print(f"  {scene}: done", file=sys.stderr)
    return rows


def chart(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    names = [k for k in rows[0] if isinstance(rows[0][k], dict) and "seconds" in rows[0][k]]
    for name, marker in zip(names, "os", strict=False):
        xs = [r[name]["seconds"] / max(r["floor_s"], 1e-9) for r in rows]
        ys = [r[name]["psnr"] for r in rows]
        ax.scatter(xs, ys, marker=marker, label=name)
    ys = [r["ground truth"]["psnr"] for r in rows]
    ax.scatter([1.0] * len(ys), ys, marker="*", s=90, label="ground-truth disparity")
    ax.set_xscale("log")
    ax.set_xlabel("depth time / given-depth path (same run)")
    ax.set_ylabel("PSNR of views 0, 2-6 vs photos, dB")
    ax.set_title("Monocular depth on Middlebury: view quality vs time")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    temporary = path.with_name(f".{path.stem}.tmp.png")
    fig.savefig(temporary, dpi=110)
    temporary.replace(path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    parser.add_argument("--scenes", type=int, default=6)
    parser.add_argument("--chart", type=Path, default=None)
    args = parser.parse_args(argv)
    print(f"CPU: {cpu_model()}; load {Path('/proc/loadavg').read_text().split()[0]}")
    rows = run(args.data, args.scenes)
    names = [k for k in rows[0] if isinstance(rows[0][k], dict) and "seconds" in rows[0][k]]
    print(f"{'source':22} {'Spearman':>8} {'RMSE px':>8} {'PSNR':>6} {'s/pic':>7} {'×floor':>8}")
    for name in names:
        mean = {k: np.mean([r[name][k] for r in rows]) for k in rows[0][name]}
        ratio = np.mean([r[name]["seconds"] / max(r["floor_s"], 1e-9) for r in rows])
        print(f"{name:22} {mean['spearman']:8.3f} {mean['affine_rmse_px']:8.2f} "
              f"{mean['psnr']:6.2f} {mean['seconds']:7.3f} {ratio:8.0f}")  # fmt: skip
    print(f"{'ground-truth disparity':22} {1.0:8.3f} {0.0:8.2f} "
          f"{np.mean([r['ground truth']['psnr'] for r in rows]):6.2f}")  # fmt: skip
    if args.chart:
        chart(rows, args.chart)
        print(f"chart: {args.chart}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
