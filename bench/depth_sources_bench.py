"""Depth sources benchmark: stereo pairs and embedded phone depth, quality and time.

Run: ``python -m bench.depth_sources_bench [--scenes N] [--json out.json]``

1. **Middlebury stereo view synthesis** (2005/2006 half size): views 1 and 5 are the
   pair; views 0, 2, 3, 4, 6 are rendered at positions −0.25, 0.25, 0.5, 0.75, 1.25
   baselines (:func:`conversion.stereo.synthesis.stereo_views`, disparity *estimated*)
   and scored (PSNR, whole image) against the real photos. The naive baseline is given
   the *ground-truth* disparity: nearest-pixel warp from view 1 + OpenCV Telea
   (``bench/convert_bench.py``'s baseline); and the layered default with GT disparity.
2. **Embedded phone depth**: time to read the depth and refine it onto the photo,
   against the floor of decoding the photo alone (needed anyway), per real file.
3. **Stereo pair to a Portrait quilt** at 1536x2048 (the Apple spatial photo cropped and
   scaled): rectification + disparity + ``convert`` with the other eye's fill (what
   ``lfd convert --stereo`` does) against ``convert`` given a depth map.
4. **``lfd convert --stereo`` on Middlebury**: the quilt's middle view (0.5 baselines)
   against real view 3, with and without the other eye's fill.

Prints a table and writes ``docs/depth_sources.png`` (quality against time per source).
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DATA = REPO.parent / "shared" / "data"
INDICES = np.array([0, 2, 3, 4, 6])


def cpu_model() -> str:
    """The CPU model line and number from /proc/cpuinfo."""
    name, model = platform.processor() or "unknown", ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name") and name in ("unknown", "x86_64", ""):
                name = line.split(":", 1)[1].strip()
            elif line.startswith("model\t") and not model:
                model = line.split(":", 1)[1].strip()
    except OSError:
        pass
    return f"{name} (model {model})"


def middlebury(scenes: int | None) -> list[dict[str, float | str]]:
    """PSNR and time per scene: stereo (estimated) vs GT-disparity baselines."""
    from conversion.imageio import read_image
    from conversion.metrics import psnr
    from conversion.pipeline import render_views
    from conversion.stereo.pairs import StereoPair
    from conversion.stereo.synthesis import stereo_views

    folder = DATA / "middlebury_2005_2006_halfsize"
    names = sorted(p.name for p in folder.iterdir() if (p / "disp1.png").exists())[:scenes]
    rows: list[dict[str, float | str]] = []
    for name in names:
        scene = folder / name
        left, right = read_image(scene / "view1.png"), read_image(scene / "view5.png")
        truth = [read_image(scene / f"view{i}.png") for i in INDICES]
        row: dict[str, float | str] = {"scene": name}
        started = time.perf_counter()
        stereo = stereo_views(StereoPair(left, right, name), (INDICES - 1) / 4.0)
        row["stereo_s"] = time.perf_counter() - started
        row["stereo"] = float(
            np.mean([psnr(v, t) for v, t in zip(stereo.views, truth, strict=True)])
        )
        for key, method, inpaint, grow in (("naive_gt", "nearest", "telea", 0),
                                           ("layered_gt", "splat", "layered", 2)):  # fmt: skip
            started = time.perf_counter()
            result = render_views(left, scene / "disp1.png", INDICES - 1.0, depth_kind="disparity",
                                  disparity_scale=0.125, depth_invalid=0, render_method=method,
                                  inpaint=inpaint, grow=grow)  # fmt: skip
            row[f"{key}_s"] = time.perf_counter() - started
            row[key] = float(
                np.mean([psnr(v, t) for v, t in zip(result.views, truth, strict=True)])
            )
        rows.append(row)
        print(f"{name:<11} stereo {row['stereo']:6.2f} dB ({row['stereo_s']:.2f} s)  "
              f"naive+GT {row['naive_gt']:6.2f} dB  layered+GT {row['layered_gt']:6.2f} dB")  # fmt: skip
    return rows


def phone(repeat: int = 5) -> list[dict[str, float | str]]:
    """Seconds embedded depth adds (read + refine) against decoding the photo."""
    from conversion.depth.embedded import is_heif, picture_with_embedded_depth, read_heif_picture
    from conversion.inputs import load_picture

    rows: list[dict[str, float | str]] = []
    for name in ("pug.heic", "google_lens_blur_dahlias.jpg"):
        path = DATA / "phone_depth" / name
        heif = is_heif(path.read_bytes()[:16])
        floor, total = [], []
        for _ in range(repeat):
            started = time.perf_counter()
            picture = read_heif_picture(path) if heif else load_picture(path)
            floor.append(time.perf_counter() - started)
            started = time.perf_counter()
            picture_with_embedded_depth(path)
            total.append(time.perf_counter() - started)
        row = {"file": name, "pixels": float(picture.shape[0] * picture.shape[1]),
               "decode_s": min(floor), "with_depth_s": min(total),
               "added_s": min(total) - min(floor)}  # fmt: skip
        rows.append(row)
        print(f"{name:<30} decode {row['decode_s']:.2f} s, with depth {row['with_depth_s']:.2f} s: "
              f"adds {row['added_s']:.2f} s ({row['pixels'] / 1e6:.1f} MP)")  # fmt: skip
    return rows


def stereo_convert(repeat: int = 3) -> dict[str, float]:
    """A 1536x2048 stereo pair to a Portrait quilt, as ``lfd convert --stereo`` does it.

    Against the floor of ``convert`` given the depth map (one eye, no matching), best of
    ``repeat``; the stages (rectification check, disparity, convert with the other eye's
    fill) from the same runs.
    """
    import cv2

    from conversion.depth.embedded import read_heif_picture
    from conversion.pipeline import convert
    from conversion.stereo import stereo_depth
    from conversion.stereo.disparity import stereo_disparity
    from conversion.stereo.pairs import StereoPair
    from conversion.stereo.rectify import check_rectification
    from lfd.cli.convert import _stereo_match_side

    path = DATA / "phone_depth" / "spatial_photo.heic"
    eyes = [read_heif_picture(path, i) for i in (0, 1)]
    # 2560x2560 -> crop 1920x2560 (3:4) -> 1536x2048.
    eyes = [cv2.resize(e[:, 320:2240], (1536, 2048), interpolation=cv2.INTER_AREA) for e in eyes]
    pair = StereoPair(eyes[0], eyes[1], "spatial 1536x2048")
    side = _stereo_match_side("lkg-portrait")
    found = stereo_depth(pair, match_side=side)
    convert(pair.left, depth=found.depth, other_eye=found.other_eye)  # numba kernels loaded
    runs: dict[str, list[float]] = {k: [] for k in ("given_depth_s", "stereo_s", "rectify_s",
                                                     "disparity_s", "convert_eyes_s")}  # fmt: skip
    for _ in range(repeat):
        started = time.perf_counter()
        convert(pair.left, depth=found.depth)
        runs["given_depth_s"].append(time.perf_counter() - started)
        started = time.perf_counter()
        report = check_rectification(pair.left, pair.right)
        rectified = time.perf_counter()
        stereo_disparity(pair.left, report.right, report.disparity_range, match_side=side)
        matched = time.perf_counter()
        runs["rectify_s"].append(rectified - started)
        runs["disparity_s"].append(matched - rectified)
        started = time.perf_counter()
        again = stereo_depth(pair, match_side=side)
        convert(pair.left, depth=again.depth, other_eye=again.other_eye)
        runs["stereo_s"].append(time.perf_counter() - started)
        started = time.perf_counter()
        convert(pair.left, depth=again.depth, other_eye=again.other_eye)
        runs["convert_eyes_s"].append(time.perf_counter() - started)
    result = {key: min(values) for key, values in runs.items()}
    result["match_side"] = float(side)
    print(
        f"1536x2048 pair -> Portrait quilt: {result['stereo_s']:.2f} s "
        f"(rectify {result['rectify_s']:.2f} + disparity at {side} px {result['disparity_s']:.2f}"
        f" + convert with the other eye {result['convert_eyes_s']:.2f}); "
        f"convert given depth (floor): {result['given_depth_s']:.2f} s, "
        f"{result['stereo_s'] / result['given_depth_s']:.2f}x"
    )
    return result


def convert_stereo_middlebury(scenes: int | None) -> list[dict[str, float | str]]:
    """``lfd convert --stereo`` on Middlebury: the quilt's middle view against real view 3.

    Views 1 and 5 are the pair; with an odd view count the middle view sits at 0.5
    baselines, where real view 3 was taken. Scored (PSNR over the columns the reference
    covers) with and without the other eye's fill, the same geometry otherwise.
    """
    import cv2

    from conversion.imageio import read_image
    from conversion.metrics import psnr
    from conversion.pipeline import convert
    from conversion.stereo import OtherEye, stereo_depth
    from conversion.stereo.pairs import StereoPair
    from lfd.cli.convert import _stereo_match_side

    folder = DATA / "middlebury_2005_2006_halfsize"
    names = sorted(p.name for p in folder.iterdir() if (p / "disp1.png").exists())[:scenes]
    side = _stereo_match_side("lkg-portrait")
    rows: list[dict[str, float | str]] = []
    for name in names:
        scene = folder / name
        left, right = read_image(scene / "view1.png"), read_image(scene / "view5.png")
        started = time.perf_counter()
        found = stereo_depth(StereoPair(left, right, name), match_side=side)
        depth_s = time.perf_counter() - started
        row: dict[str, float | str] = {"scene": name}
        for key, fill in (("fill", True), ("left_only", False)):
            eye = OtherEye(found.other_eye.image, found.other_eye.disparity, fill)
            started = time.perf_counter()
            result = convert(left, depth=found.depth, views=9, other_eye=eye)
            row[f"{key}_s"] = depth_s + time.perf_counter() - started
            assert result.stereo is not None and abs(result.stereo.positions[4] - 0.5) < 1e-9
            shift = 0.5 * result.stereo.focal_disparity
            height, width = left.shape[:2]
            crop = round(height * 0.75)
            start = (width - crop) // 2
            size = (result.views.shape[2], result.views.shape[1])
            truth = cv2.resize(read_image(scene / "view3.png")[:, start : start + crop], size,
                               interpolation=cv2.INTER_LINEAR)  # fmt: skip
            truth = cv2.warpAffine(truth, np.float32([[1, 0, shift], [0, 1, 0]]), size,
                                   flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)  # fmt: skip
            inner = np.s_[:, int(np.ceil(abs(shift))) + 4 : -4]
            row[key] = psnr(result.views[4][inner], truth[inner])
        rows.append(row)
        print(f"{name:<11} convert --stereo middle view {row['fill']:6.2f} dB "
              f"(left eye only {row['left_only']:6.2f} dB), {row['fill_s']:.2f} s")  # fmt: skip
    return rows


def chart(rows: list[dict[str, float | str]], phone_rows: list[dict[str, float | str]],
          path: Path, convert_rows: list[dict[str, float | str]] | None = None) -> None:  # fmt: skip
    """PSNR against seconds per Middlebury scene and source; phone files' added time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = 3 if convert_rows else 2
    figure, axes = plt.subplots(1, panels, figsize=(5.5 * panels, 4.2))
    left, right = axes[0], axes[-1]
    for key, label, marker in (("stereo", "stereo pair (estimated disparity)", "o"),
                               ("naive_gt", "naive warp + Telea, GT disparity", "s"),
                               ("layered_gt", "layered, GT disparity", "^")):  # fmt: skip
        left.scatter([r[f"{key}_s"] for r in rows], [r[key] for r in rows], label=label,
                     marker=marker)  # fmt: skip
    left.set_xlabel("seconds per scene (5 views)")
    left.set_ylabel("mean PSNR vs real views, dB")
    left.set_title("lfd views --stereo, Middlebury 2005/06:\nviews 0,2,3,4,6 from views 1+5",
                   fontsize=10)  # fmt: skip
    left.legend(fontsize=8)
    if convert_rows:
        middle = axes[1]
        for key, label, marker in (("fill", "both eyes (the other eye's fill)", "o"),
                                   ("left_only", "left eye only, same geometry", "x")):  # fmt: skip
            middle.scatter([r[f"{key}_s"] for r in convert_rows], [r[key] for r in convert_rows],
                           label=label, marker=marker)  # fmt: skip
        middle.set_xlabel("seconds per scene (disparity + 9 Portrait views)")
        middle.set_ylabel("middle view PSNR vs real view 3, dB")
        middle.set_title("lfd convert --stereo, Middlebury: the quilt's\nmiddle view (0.5 baselines)",
                         fontsize=10)  # fmt: skip
        middle.legend(fontsize=8)
    names = [str(r["file"]) for r in phone_rows]
    right.barh(names, [float(r["decode_s"]) for r in phone_rows], label="decode photo (floor)")
    right.barh(names, [float(r["added_s"]) for r in phone_rows],
               left=[float(r["decode_s"]) for r in phone_rows], label="embedded depth + refine")  # fmt: skip
    right.set_xlabel("seconds")
    right.set_title("Embedded phone depth: time added", fontsize=10)
    right.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=110)


def streakiness(views: np.ndarray, holes: np.ndarray, index: int) -> float:
    """Vertical over horizontal gradient energy in a view's disoccluded pixels.

    A fill that stretches edge colours sideways is made of rows that are each flat and
    differ from their neighbours: high ratio. 1 = as isotropic as ordinary texture.
    """
    grey = views[index].astype(np.float32).mean(axis=2)
    inside = holes[index][:-1, :-1]
    vertical = np.abs(np.diff(grey, axis=0))[:, :-1][inside].mean()
    horizontal = np.abs(np.diff(grey, axis=1))[:-1][inside].mean()
    return float(vertical / max(horizontal, 1e-6))


def edge_crops(
    path: Path,
    name: str = "google_lens_blur_dahlias.jpg",
    box: tuple[slice, slice] = np.s_[200:380, 40:400],
) -> dict[str, float]:
    """Outer views of a phone photo, its own depth as stored vs refined.

    Writes the crops (to judge by eye) and returns the streakiness of the leftmost and
    rightmost views' fills (:func:`streakiness`) for both. "Stored" is the embedded map
    resized by the converter itself, the photo at the same working size as "refined".
    """
    import cv2

    from conversion.depth.embedded import picture_with_embedded_depth, read_embedded_depth
    from conversion.pipeline import convert

    photo_path = DATA / "phone_depth" / name
    raw = read_embedded_depth(photo_path)
    assert raw is not None
    picture, refined, _ = picture_with_embedded_depth(photo_path)
    assert picture is not None and refined is not None
    before = convert(picture, depth=raw, depth_kind=raw.kind)
    after = convert(picture, depth=refined, depth_kind="inverse")
    rows = []
    for index in (0, len(after.views) - 1):
        rows.append(np.concatenate([before.views[index][box], after.views[index][box]], axis=1))
    grid = np.concatenate([np.concatenate([before.picture[box], before.picture[box]], axis=1),
                           *rows], axis=0)  # fmt: skip
    grid = cv2.resize(grid, None, fx=2, fy=2, interpolation=cv2.INTER_NEAREST)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure = plt.figure(figsize=(grid.shape[1] / 100, grid.shape[0] / 100 + 0.5), dpi=100)
    axes = figure.add_axes((0, 0, 1, grid.shape[0] / (grid.shape[0] + 50)))
    axes.imshow(grid)
    axes.axis("off")
    figure.text(0.01, 0.99, f"{name}   left: embedded depth as stored   right: refined onto the photo's "
                "edges   rows: source tile, leftmost view, rightmost view (Portrait, 48 views)",
                va="top", fontsize=9)  # fmt: skip
    figure.savefig(path)
    last = len(after.views) - 1
    scores = {f"{name}_{side}": streakiness(result.views, result.holes, index)
              for name, result in (("stored", before), ("refined", after))
              for side, index in (("leftmost", 0), ("rightmost", last))}  # fmt: skip
    print(f"edge crops: {path}; fill streakiness (vertical/horizontal gradient in holes, "
          f"1 = isotropic): stored {scores['stored_leftmost']:.2f}/{scores['stored_rightmost']:.2f}"
          f", refined {scores['refined_leftmost']:.2f}/{scores['refined_rightmost']:.2f}")  # fmt: skip
    return scores


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=None)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--chart", type=Path, default=REPO / "docs" / "depth_sources.png")
    args = parser.parse_args(argv)
    print(f"CPU: {cpu_model()}; load {Path('/proc/loadavg').read_text().split()[0]}")
    rows = middlebury(args.scenes)
    mean = {k: float(np.mean([r[k] for r in rows])) for k in ("stereo", "naive_gt", "layered_gt")}
    print(
        f"mean: stereo {mean['stereo']:.2f} dB, naive+GT {mean['naive_gt']:.2f} dB, "
        f"layered+GT {mean['layered_gt']:.2f} dB"
    )
    convert_rows = convert_stereo_middlebury(args.scenes)
    gain = [float(r["fill"]) - float(r["left_only"]) for r in convert_rows]
    print(f"convert --stereo middle view: mean {np.mean([r['fill'] for r in convert_rows]):.2f} dB, "
          f"left eye only {np.mean([r['left_only'] for r in convert_rows]):.2f} dB "
          f"(gain {np.mean(gain):+.2f}, {min(gain):+.2f}..{max(gain):+.2f})")  # fmt: skip
    phone_rows = phone()
    speed = stereo_convert()
    chart(rows, phone_rows, args.chart, convert_rows)
    print(f"chart: {args.chart}")
    edges = edge_crops(args.chart.parent / "lens_blur_edges.png")
    pug = edge_crops(args.chart.parent / "pug_edges.png", "pug.heic", np.s_[220:420, 0:420])
    edges.update({f"pug_{key}": value for key, value in pug.items()})
    if args.json:
        args.json.write_text(json.dumps({"middlebury": rows, "convert_stereo": convert_rows, "phone": phone_rows,
                                         "stereo_convert": speed, "edges": edges}, indent=1))  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
