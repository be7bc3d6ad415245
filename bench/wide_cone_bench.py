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
    "continuation": ("splat", "continuation"),
}
FILLS = [m for m in METHODS if m != "floor (splat, no fill)"]
BASELINE = "baseline (nearest + telea)"


def scenes() -> dict[str, object]:
    """The wide-cone scenes: the demo scene, near objects, objects cut by the frame edges."""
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


def converged_scenes() -> dict[str, object]:
    """Scenes for the toed-in rigs: objects around the point the cameras converge on."""
    from conversion.samples import Pole, Scene, Sphere

    still_life = Scene(
        wall_z=1.6,
        floor_y=0.26,
        spheres=(
            Sphere((-0.16, 0.05, 0.85), 0.11, (0.85, 0.3, 0.3), (0.95, 0.85, 0.6), 8.0),
            Sphere((0.06, -0.02, 1.0), 0.13, (0.3, 0.6, 0.9), (0.1, 0.15, 0.4), 10.0),
            Sphere((0.24, 0.1, 0.7), 0.08, (0.9, 0.8, 0.2), (0.2, 0.5, 0.2), 6.0),
        ),
        poles=(Pole(x=-0.02, z=0.75, radius=0.008, top=-0.2),),
    )
    return {
        "converged: still life": still_life,
        "converged: near objects": scenes()["near objects"],
    }


def _rotation_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def raycast_toed_in(scene: object, x: float, yaw: float, fx: float, width: int, height: int,
                    supersample: int = 2) -> np.ndarray:  # fmt: skip
    """Ray-cast a camera at ``(x, 0, 0)`` turned by ``yaw`` about Y (principal point centred).

    ``(H, W, 3)`` uint8, anti-aliased like :func:`conversion.samples.raycast` (the same
    shading: :func:`conversion.samples._shade`, rays scaled to ``d_z = 1``).
    """
    from conversion.samples import _shade

    rotation = _rotation_y(yaw)
    total = np.zeros((height, width, 3))
    offsets = (np.arange(supersample) + 0.5) / supersample
    for oy in offsets:
        for ox in offsets:
            u, v = np.meshgrid(np.arange(width) + ox, np.arange(height) + oy)
            local = np.stack([(u - width / 2) / fx, (v - height / 2) / fx, np.ones_like(u)], -1)
            rays = local @ rotation.T
            rays /= rays[..., 2:3]
            total += _shade(np.array([x, 0.0, 0.0]), rays, scene)[0]
    return np.clip(total / supersample**2 * 255.0 + 0.5, 0, 255).astype(np.uint8)


def toed_in_homography(camera: object, yaw: float, width: int) -> np.ndarray:
    """``3×3``: toed-in pixel → the same ray's pixel in the off-axis (sheared) camera.

    Both cameras share a centre, so a rotation maps one image onto the other exactly
    whatever the depth (Hartley & Zisserman, *Multiple View Geometry*, 2nd ed., §8.4.2:
    ``H = K' R K⁻¹``).
    """
    # OpenCV puts pixel centres at integers, the ray caster at +0.5: shift both centres.
    cy = camera.cy - 0.5
    toe = np.array([[camera.fx, 0, width / 2 - 0.5], [0, camera.fy, cy], [0, 0, 1]])
    off = np.array([[camera.fx, 0, camera.cx - 0.5], [0, camera.fy, cy], [0, 0, 1]])
    return off @ _rotation_y(yaw) @ np.linalg.inv(toe)


def _psnr_all(rendered: np.ndarray, truth: np.ndarray) -> float:
    from conversion.metrics import psnr

    values = [psnr(r, t) for r, t in zip(rendered, truth, strict=True)]
    return float(np.mean([v for v in values if math.isfinite(v)]))


def _region_scores(views: np.ndarray, truth: np.ndarray, regions: dict[str, np.ndarray]) -> dict:
    """Pooled PSNR (all views' pixels of a region together) and share of squared error."""
    error = ((views.astype(np.float64) - truth.astype(np.float64)) ** 2).sum(axis=-1)
    sums = {name: float(error[mask].sum()) for name, mask in regions.items()}
    total = sum(sums.values()) or 1.0
    out = {}
    for name, mask in regions.items():
        count = int(mask.sum()) * truth.shape[-1]
        mse = sums[name] / count if count else math.nan
        out[f"psnr_{name}"] = 10 * math.log10(255.0**2 / mse) if mse and mse > 0 else math.nan
        out[f"share_{name}"] = sums[name] / total
        out[f"fraction_{name}"] = float(mask.mean())
    return out


def _depth_edges(z: np.ndarray, fx: float, focal_distance: float, reach: int = 3) -> np.ndarray:
    """``(N, H, W)`` bool: within ``reach`` px of a ≥ 0.5 px disparity step (truth depth)."""
    import cv2

    out = np.zeros(z.shape, dtype=np.bool_)
    for index, depth in enumerate(z):
        d = fx * (1.0 / depth - 1.0 / focal_distance)
        step = np.zeros(d.shape, dtype=np.bool_)
        step[:, 1:] = np.abs(np.diff(d, axis=1)) > 0.5
        kernel = np.ones((1, 2 * reach + 1), np.uint8)
        out[index] = cv2.dilate(step.astype(np.uint8), kernel) > 0
    return out


def _timed_render(
    source: np.ndarray,
    z: np.ndarray,
    positions: np.ndarray,
    fx: float,
    render_method: str,
    inpaint: str,
    repeats: int = 3,
) -> tuple[np.ndarray, float]:
    """The views of one method and its best wall time of ``repeats`` runs (after a warm one)."""
    from conversion.pipeline import render_views

    options = {"grow": 0} if render_method == "nearest" else {}
    kwargs = dict(depth_kind="metric", fx=fx, focal_distance=1.0,
                  render_method=render_method, inpaint=inpaint, **options)  # fmt: skip
    render_views(source, z, positions, **kwargs)  # warm (numba, caches)
    best, result = math.inf, None
    for _ in range(repeats):
        started = time.perf_counter()
        result = render_views(source, z, positions, **kwargs)
        best = min(best, time.perf_counter() - started)
    return result.views, best


def run_scene(name: str, scene: object, views: int, width: int, height: int) -> dict:
    """Every method on one scene (off-axis rig): overall and per-region scores, time."""
    from conversion.geometry import camera_rig
    from conversion.samples import raycast

    cameras = camera_rig(views, 40.0, width, height)
    cast = [raycast(scene, camera, width, height) for camera in cameras]
    truth = np.stack([c[0] for c in cast])
    (centre,) = camera_rig(1, 40.0, width, height)
    source, z = raycast(scene, centre, width, height)
    positions = np.array([c.x for c in cameras])
    fx = cameras[0].fx
    disparity = (fx * (1.0 / z - 1.0)).astype(np.float32)
    border, disoccluded = _evaluation_masks(disparity, positions, height, width)
    edges = _depth_edges(np.stack([c[1] for c in cast]), fx, 1.0) & ~(border | disoccluded)
    regions = {"holes": disoccluded, "edges": edges,
               "rest": ~(border | disoccluded | edges), "border": border}  # fmt: skip
    out: dict = {
        "scene": name,
        "rig": "off-axis",
        "hole_fraction": float((border | disoccluded).mean()),
    }
    for method, (render_method, inpaint) in METHODS.items():
        rendered, seconds = _timed_render(source, z, positions, fx, render_method, inpaint)
        row = _score_views(rendered, truth, border, disoccluded)
        row["psnr_with_border"] = _psnr_all(rendered, truth)
        row.update(_region_scores(rendered, truth, regions))
        row["ms_per_view"] = 1000 * seconds / views
        out[method] = row
    return out


def run_converged(name: str, scene: object, views: int, width: int, height: int) -> dict:
    """Every method on one scene seen by a toed-in rig converging on ``(0, 0, 1)``.

    The cameras sit where the off-axis rig's do (``x_i = D·tanθ_i``, ``D = 1``) but each
    is turned by ``−θ_i`` to look at the convergence point, principal point centred (the
    HCI "converged" set-up). The converter renders its off-axis views; each is mapped
    into its toed-in camera by the rotation homography (bilinear) and scored there
    against the toed-in ray-cast, over the pixels the off-axis view covers.
    """
    import cv2

    from conversion.geometry import camera_rig
    from conversion.samples import raycast

    cameras = camera_rig(views, 40.0, width, height)
    yaws = [-c.theta for c in cameras]
    truth = np.stack([raycast_toed_in(scene, c.x, yaw, c.fx, width, height)
                      for c, yaw in zip(cameras, yaws, strict=True)])  # fmt: skip
    (centre,) = camera_rig(1, 40.0, width, height)
    source, z = raycast(scene, centre, width, height)
    positions = np.array([c.x for c in cameras])
    fx = cameras[0].fx
    disparity = (fx * (1.0 / z - 1.0)).astype(np.float32)
    border, disoccluded = _evaluation_masks(disparity, positions, height, width)
    maps = [toed_in_homography(c, yaw, width) for c, yaw in zip(cameras, yaws, strict=True)]

    def to_toed_in(images: np.ndarray, nearest: bool) -> np.ndarray:
        flags = (cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR) | cv2.WARP_INVERSE_MAP
        return np.stack([cv2.warpPerspective(image, m, (width, height), flags=flags,
                                             borderMode=cv2.BORDER_CONSTANT, borderValue=0)
                         for image, m in zip(images, maps, strict=True)])  # fmt: skip

    covered = to_toed_in(np.ones((views, height, width), np.uint8), True).astype(bool)
    # Bilinear needs all four neighbours inside: one pixel of erosion.
    covered = np.stack([cv2.erode(c.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
                        for c in covered])  # fmt: skip
    t_border = to_toed_in(border.astype(np.uint8), True).astype(bool) | ~covered
    t_holes = to_toed_in(disoccluded.astype(np.uint8), True).astype(bool) & covered
    out: dict = {
        "scene": name,
        "rig": "toed-in",
        "hole_fraction": float((t_border | t_holes).mean()),
    }
    # The ceiling: the off-axis truth itself, mapped the same way (the bilinear map's loss).
    exact = np.stack([raycast(scene, c, width, height)[0] for c in cameras])
    out["ceiling_psnr"] = _score_views(to_toed_in(exact, False), truth, t_border, t_holes)["psnr"]
    for method, (render_method, inpaint) in METHODS.items():
        rendered, seconds = _timed_render(source, z, positions, fx, render_method, inpaint)
        mapped = to_toed_in(rendered, False)
        row = _score_views(mapped, truth, t_border, t_holes & ~t_border)
        row["psnr_with_border"] = _score_views(mapped, truth, ~covered, t_holes)["psnr"]
        row.update(_region_scores(mapped, truth, {"holes": t_holes & ~t_border,
                                                 "rest": ~(t_border | t_holes),
                                                 "border": t_border & covered}))  # fmt: skip
        row["ms_per_view"] = 1000 * seconds / views
        out[method] = row
    return out


def middlebury_rows(data: Path, count: int) -> list[dict]:
    """Middlebury views 0, 2–6 from view 1 (``bench/convert_bench.py``), our methods."""
    import bench.convert_bench as cb

    names = FILLS
    saved = dict(cb.METHODS)
    cb.METHODS.update({m: (*METHODS[m], {}, {"grow": 0} if "nearest" in m else {}) for m in names})
    try:
        scores = cb.middlebury(data, count, names)
    finally:
        cb.METHODS.clear()
        cb.METHODS.update(saved)
    return [
        {"method": s.method, "psnr": s.psnr, "psnr_holes": s.psnr_holes,
         "ms_per_view": s.ms_per_view}
        for s in scores
    ]  # fmt: skip


def chart(results: list[dict], path: Path) -> None:
    """PSNR (views; disoccluded pixels) against time per view / floor, every scene."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6))
    for ax, key, label in ((axes[0], "psnr", "PSNR over each view (edge strip out), dB"),
                           (axes[1], "psnr_holes", "PSNR over disoccluded pixels, dB")):  # fmt: skip
        for method, marker in zip(FILLS, "osD^v", strict=False):
            xs = [r[method]["ms_per_view"] / r["floor (splat, no fill)"]["ms_per_view"]
                  for r in results]  # fmt: skip
            ys = [r[method][key] for r in results]
            ax.scatter(xs, ys, marker=marker, s=50, label=method)
            for r, x, y in zip(results, xs, ys, strict=True):
                if method in (BASELINE, "continuation"):
                    ax.annotate(r["scene"], (x, y), fontsize=6, xytext=(3, 2),
                                textcoords="offset points")  # fmt: skip
        ax.set_xscale("log")
        ax.set_xlabel("time per view / plain splat render, same run")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle("Wide cone (40°, near objects; off-axis and toed-in rigs): quality vs time")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.stem}.tmp.png")
    fig.savefig(temporary, dpi=100)
    temporary.replace(path)


def cpu_model() -> str:
    """``model name`` and ``model`` from /proc/cpuinfo."""
    try:
        info = Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.processor() or "unknown CPU"
    name = next((ln.split(":", 1)[1].strip() for ln in info.splitlines()
                 if ln.startswith("model name")), "unknown CPU")  # fmt: skip
    model = next((ln.split(":", 1)[1].strip() for ln in info.splitlines()
                  if ln.startswith("model\t")), "?")  # fmt: skip
    return f"{name} (model {model})"


PHOTO = "phone_depth/google_lens_blur_dahlias.jpg"


def photo_crops(data: Path, out_dir: Path, size: int = 150, zoom: int = 2) -> list[Path]:
    """Before/after crops of the outermost views of a real photo, converted with its depth.

    The Google Lens Blur photo (``../shared/data/phone_depth``, its embedded GDepth read
    by :mod:`conversion.depth.embedded`) to the Looking Glass Portrait's 48 views with
    nearest + Telea, ``layered`` and ``continuation``. For each outermost view, two
    ``size``-px windows, magnified ``zoom``× (nearest): the one with the most hole
    pixels (the flowers' edges) and the one where ``continuation`` changes most
    (the frame edge); columns baseline | layered | continuation. One PNG per view.
    """
    import cv2

    from conversion.depth.embedded import picture_with_embedded_depth
    from conversion.pipeline import convert

    path = data / PHOTO
    picture, depth, _ = picture_with_embedded_depth(path)
    image = path if picture is None else picture
    views = {}
    for label, method, extra in (("nearest + telea", "telea", {}), ("layered", "layered", {}),
                                 ("continuation", "continuation", {})):  # fmt: skip
        result = convert(image, depth=depth, inpaint=method, **extra)
        views[label] = result.views[[0, -1]]
        holes = result.holes[[0, -1]]
    written = []
    for index, name in ((0, "first"), (1, "last")):
        hole_count = cv2.boxFilter(holes[index].astype(np.float32), -1, (size, size),
                                   normalize=False, borderType=cv2.BORDER_CONSTANT)  # fmt: skip
        change = np.abs(views["continuation"][index].astype(int)
                        - views["layered"][index]).sum(axis=-1) > 10  # fmt: skip
        change_count = cv2.boxFilter(change.astype(np.float32), -1, (size, size),
                                     normalize=False, borderType=cv2.BORDER_CONSTANT)  # fmt: skip
        rows = []
        for score in (hole_count, change_count):
            y, x = np.unravel_index(int(np.argmax(score)), score.shape)
            height, width = score.shape
            y0 = int(np.clip(y - size // 2, 0, height - size))
            x0 = int(np.clip(x - size // 2, 0, width - size))
            tiles = [np.pad(v[index, y0 : y0 + size, x0 : x0 + size], ((2, 2), (2, 2), (0, 0)),
                            constant_values=255) for v in views.values()]  # fmt: skip
            rows.append(np.concatenate(tiles, axis=1))
        sheet = np.concatenate(rows, axis=0).repeat(zoom, axis=0).repeat(zoom, axis=1)
        target = out_dir / f"wide_cone_photo_{name}_view.png"
        temporary = target.with_name(f".{target.stem}.tmp.png")
        cv2.imwrite(str(temporary), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR),
                    [cv2.IMWRITE_PNG_COMPRESSION, 9])  # fmt: skip
        temporary.replace(target)
        written.append(target)
    return written


def _print_scene(r: dict) -> None:
    floor = r["floor (splat, no fill)"]["ms_per_view"]
    for method in FILLS:
        row = r[method]
        regions = "  ".join(f"{k[5:]} {row[k]:5.2f} ({100 * row['share_' + k[5:]]:2.0f} %)"
                            for k in row if k.startswith("psnr_") and k[5:] in
                            ("holes", "edges", "rest", "border"))  # fmt: skip
        print(f"{r['scene']:24} {method:27} {row['psnr']:6.2f} {row['psnr_holes']:6.2f} "
              f"{row['psnr_with_border']:7.2f} {row['ms_per_view']:8.2f} "
              f"{row['ms_per_view'] / floor:6.1f}   {regions}")  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    """Run the scenes (and Middlebury), print the table, write the chart and JSON."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--chart", type=Path, default=None)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--views", type=int, default=9)
    parser.add_argument("--size", default="320x240")
    parser.add_argument("--middlebury", type=int, default=0)
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    parser.add_argument("--photo-crops", type=Path, default=None, metavar="DIR",
                        help="also write before/after crops of a real photo's outer views")  # fmt: skip
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.size.split("x"))
    print(f"CPU: {cpu_model()}; load {Path('/proc/loadavg').read_text().split()[0]}")
    results = [run_scene(n, s, args.views, width, height) for n, s in scenes().items()]
    results += [run_converged(n, s, args.views, width, height)
                for n, s in converged_scenes().items()]  # fmt: skip
    print(f"{'scene':24} {'method':27} {'PSNR':>6} {'holes':>6} {'w/ edge':>7} {'ms/view':>8} "
          f"{'×floor':>6}   per region: pooled PSNR (share of the squared error)")  # fmt: skip
    for r in results:
        _print_scene(r)
    for method in FILLS[1:]:
        for rig in ("off-axis", "toed-in"):
            rows = [r for r in results if r["rig"] == rig]
            gains = {key: [r[method][key] - r[BASELINE][key] for r in rows]
                     for key in ("psnr", "psnr_holes", "psnr_with_border")}  # fmt: skip
            print(f"gain of {method} over the baseline, {rig}: "
                  f"views {np.mean(gains['psnr']):+.2f} dB (min {min(gains['psnr']):+.2f}), "
                  f"holes {np.mean(gains['psnr_holes']):+.2f}, "
                  f"with the edge strip {np.mean(gains['psnr_with_border']):+.2f}")  # fmt: skip
    middle: list[dict] = []
    if args.middlebury:
        middle = middlebury_rows(args.data, args.middlebury)
        for row in middle:
            print(f"middlebury ({args.middlebury} scenes) {row['method']:27} "
                  f"{row['psnr']:6.2f} {row['psnr_holes']:6.2f} {row['ms_per_view']:8.2f}")  # fmt: skip
    if args.photo_crops:
        for path in photo_crops(args.data, args.photo_crops):
            print(f"photo crops: {path} ({path.stat().st_size // 1024} KB)")
    if args.chart:
        chart(results, args.chart)
        print(f"chart: {args.chart}")
    if args.json:
        temporary = args.json.with_name(f".{args.json.name}.tmp")
        temporary.write_text(json.dumps({"cpu": cpu_model(), "scenes": results,
                                         "middlebury": middle}, indent=1))  # fmt: skip
        temporary.replace(args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
