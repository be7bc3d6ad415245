"""Render + fill speed and accuracy of the video converter's emission step (issue 11).

::

    python -m bench.render_fill_bench [--quick] [--baseline CHECKOUT] [--chart PNG]
                                      [--json OUT.json]

What it measures (measures and prints; never a test)
----------------------------------------------------
The work of one frame at emission in :class:`conversion.video.converter.VideoConverter`
for the Looking Glass Portrait (48 views of 420×560), on frames of the shared 720p clip
(``../shared/data/video/bigbuckbunny.mp4``) fitted to the tile, with the heuristic depth
(estimated beforehand, outside the timing):

- **clean-up**: the range normalisation, disparity (EYE3 eq. 3) and the still converter's
  clean-up (median, :func:`conversion.depth.cleanup.grow_foreground`): the converter's
  ``_disparity``;
- **layer**: :func:`conversion.inpaint.layered.background_layer` (band + Telea);
- **render**: :func:`conversion.inpaint.layered.render_under` (both layers, 48 views).

Speed is CPU time (``time.process_time``), the minimum per part over interleaved rounds,
with one numba/OpenCV thread, and frames/s with two (wall time, the load beside it). The
floor, measured in the same rounds, is writing 48 views' bytes: a copy of
``48×560×420×3`` uint8 between two pre-faulted buffers.

Accuracy on the same work: the views against the plain two-layer reference
(:func:`conversion.render.reference.render_two_layers_reference`, float64 numpy) on a
few views, and with ``--baseline CHECKOUT`` against another revision's output for every
view (bit-identical count, PSNR). On the synthetic video of
:mod:`conversion.video.synthetic` (exact depth, exact metric geometry) the views are
scored against the ray-cast truth as ``bench/convert_bench.py`` scores them (PSNR/SSIM,
border strips left out; and over the disoccluded pixels).

The chart (``docs/render_fill_speed.png``) plots two-thread frames/s against PSNR against
the truth for the settings measured (the baseline revision, when given, among them).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from bench.video_convert_bench import cpu_model

REPO = Path(__file__).resolve().parents[1]
DEFAULT_CLIP = REPO.parent / "shared" / "data" / "video" / "bigbuckbunny.mp4"

#: Fill settings compared (``background_layer`` options); the first is the converter's.
SETTINGS: dict[str, dict[str, Any]] = {
    "layered, telea (default)": {},
    "layered, ns inside": {"inner": "ns"},
}


def set_threads(count: int) -> None:
    """Threads for numba's parallel kernels and OpenCV."""
    import cv2

    from conversion._numba_loading import numba

    numba.set_num_threads(count)
    cv2.setNumThreads(count)


def clip_work(clip: Path, frames: int) -> tuple[Any, list[tuple[Any, ...]]]:
    """Frames of the clip spread over its length, fitted to the tile, with heuristic depth."""
    import av

    from conversion.depth import estimate_depth
    from conversion.video.converter import VideoConverter
    from conversion.video.temporal_depth import depth_range, to_inverse

    converter = VideoConverter(profile="lkg-portrait", temporal=False)
    pictures = []
    with av.open(str(clip)) as container:
        stream = container.streams.video[0]
        total = stream.frames or 132
        wanted = set(np.linspace(0, total - 1, frames).astype(int).tolist())
        for index, frame in enumerate(container.decode(stream)):
            if index in wanted:
                pictures.append(frame.to_ndarray(format="rgb24"))
            if len(pictures) == frames:
                break
    work = []
    for rgb in pictures:
        picture, _ = converter._fit_picture(rgb)
        estimate = estimate_depth(picture, "heuristic")
        inverse = to_inverse(estimate.values, estimate.kind)
        low, high = depth_range(inverse)
        work.append((picture, inverse, low, high))
    return converter, work


def emit(converter: Any, item: tuple[Any, ...], options: dict[str, Any]) -> tuple[Any, ...]:
    """The emission step for one frame, its parts timed by CPU time (seconds)."""
    from conversion.inpaint.layered import background_layer, render_under

    picture, inverse, low, high = item
    max_position = float(np.max(np.abs(converter.positions)))
    started = time.process_time()
    disparity, _ = converter._disparity(picture, inverse, low, high)
    cleaned = time.process_time()
    layer = background_layer(picture, disparity, max_position, **options)
    layered = time.process_time()
    views = render_under(picture, disparity, converter.positions, layer).views
    done = time.process_time()
    return views, cleaned - started, layered - cleaned, done - layered


def measure(converter: Any, work: list[tuple[Any, ...]], rounds: int) -> dict[str, Any]:
    """Per-part CPU minima (1 thread), the copy floor, and 2-thread frames/s."""
    views_shape = (len(converter.positions), *work[0][0].shape)
    source = np.ones(views_shape, np.uint8)
    target = np.zeros(views_shape, np.uint8)  # both written once: pre-faulted
    options = SETTINGS["layered, telea (default)"]
    set_threads(1)
    for item in work[:1]:
        emit(converter, item, options)  # numba's compilation or cache load
    parts: dict[str, list[float]] = {"clean": [], "layer": [], "render": [], "floor": []}
    wall2: list[float] = []
    cpu2: list[float] = []
    loads = [os.getloadavg()[0]]
    for _ in range(rounds):
        set_threads(1)
        sums = [0.0, 0.0, 0.0, 0.0]
        for item in work:
            _, clean, layer, render = emit(converter, item, options)
            started = time.process_time()
            np.copyto(target, source)
            sums[3] += time.process_time() - started
            for k, value in enumerate((clean, layer, render)):
                sums[k] += value
        for key, value in zip(parts, sums, strict=True):
            parts[key].append(value / len(work))
        set_threads(2)
        started_wall, started_cpu = time.perf_counter(), time.process_time()
        for item in work:
            emit(converter, item, options)
        wall2.append((time.perf_counter() - started_wall) / len(work))
        cpu2.append((time.process_time() - started_cpu) / len(work))
        loads.append(os.getloadavg()[0])
    best = {key: min(values) for key, values in parts.items()}
    return {
        "cpu_s": best,
        "total_cpu_s": best["clean"] + best["layer"] + best["render"],
        "fps_1_thread_cpu": 1.0 / (best["clean"] + best["layer"] + best["render"]),
        "fps_2_threads_wall_best": 1.0 / min(wall2),
        "fps_2_threads_wall_median": 1.0 / float(np.median(wall2)),
        "cpu_s_2_threads": min(cpu2),
        "load": [min(loads), max(loads)],
    }


def reference_agreement(converter: Any, work: list[tuple[Any, ...]], views: list[int]) -> dict:
    """The fast two-layer render against the float64 numpy reference, on a few views."""
    import math as _math

    from conversion.inpaint.layered import background_layer, mirror_pad
    from conversion.render.reference import render_two_layers_reference

    set_threads(2)
    max_position = float(np.max(np.abs(converter.positions)))
    compared = identical = 0
    worst = 0
    for item in work[:2]:
        fast, *_ = emit(converter, item, {})
        picture, inverse, low, high = item
        disparity, _ = converter._disparity(picture, inverse, low, high)
        layer = background_layer(picture, disparity, max_position)
        pad = int(_math.ceil(max_position * float(np.max(np.abs(layer.disparity)))) + 2)
        colour, back_depth = mirror_pad(layer, pad)
        positions = converter.positions[views]
        slow, _ = render_two_layers_reference(
            picture, disparity, colour, back_depth, float(pad), positions, gap=1.0
        )
        difference = np.abs(fast[views].astype(np.int16) - slow.astype(np.int16))
        compared += difference.size
        identical += int(np.count_nonzero(difference == 0))
        worst = max(worst, int(difference.max()))
    return {"values": compared, "identical": identical, "max_abs_difference": worst}


def truth_scores(frames: int, views: int, width: int, height: int) -> dict[str, dict]:
    """Per setting: PSNR/SSIM against ray-cast truth (exact metric geometry), and speed."""
    from bench.convert_bench import _evaluation_masks, _score_views
    from conversion.geometry import camera_rig
    from conversion.inpaint.layered import background_layer, render_under
    from conversion.pipeline import _clean
    from conversion.video.synthetic import synthetic_video, true_views

    set_threads(1)
    rgb, z = synthetic_video(width, height, frames)
    cameras = camera_rig(views, 40.0, width, height)
    positions = np.array([c.x for c in cameras])
    max_position = float(np.max(np.abs(positions)))
    fx = cameras[0].fx
    out: dict[str, dict] = {}
    truths = [true_views(t, cameras, width, height) for t in range(frames)]
    for name, options in SETTINGS.items():
        rows = []
        for t in range(frames):
            raw = (fx * (1.0 / z[t] - 1.0)).astype(np.float32)
            disparity, _ = _clean(raw, rgb[t], max_position, 1.0, smooth=3, grow=2)
            layer = background_layer(rgb[t], disparity, max_position, **options)
            rendered = render_under(rgb[t], disparity, positions, layer).views
            border, disoccluded = _evaluation_masks(raw, positions, height, width)
            rows.append(_score_views(rendered, truths[t], border, disoccluded))
        out[name] = {key: float(np.nanmean([r[key] for r in rows])) for key in rows[0]}
    return out


def setting_speed(converter: Any, work: list[tuple[Any, ...]], rounds: int) -> dict[str, float]:
    """Two-thread frames/s of each setting on the clip (wall, best round)."""
    set_threads(2)
    speeds = {}
    for name, options in SETTINGS.items():
        emit(converter, work[0], options)
        best = math.inf
        for _ in range(rounds):
            started = time.perf_counter()
            for item in work:
                emit(converter, item, options)
            best = min(best, (time.perf_counter() - started) / len(work))
        speeds[name] = 1.0 / best
    return speeds


def child(out: Path, frames: int, rounds: int, clip: Path) -> int:
    """Run the timing and write the views of the work (for ``--baseline``)."""
    converter, work = clip_work(clip, frames)
    result = measure(converter, work, rounds)
    set_threads(2)
    for index, item in enumerate(work):
        np.save(out / f"views_{index}.npy", emit(converter, item, {})[0], allow_pickle=False)
    (out / "timing.json").write_text(json.dumps(result))
    return 0


def baseline_run(checkout: Path, frames: int, rounds: int, clip: Path, folder: Path) -> dict:
    """The same timing in a child process importing ``checkout``'s code."""
    env = {**os.environ, "PYTHONPATH": str(checkout)}
    subprocess.run(
        [sys.executable, str(Path(__file__).resolve()), "--child", str(folder),
         "--frames", str(frames), "--rounds", str(rounds), "--clip", str(clip)],
        check=True, cwd=checkout, env=env,
    )  # fmt: skip
    return json.loads((folder / "timing.json").read_text())


def chart(points: dict[str, tuple[float, float]], path: Path) -> None:
    """Two-thread frames/s against PSNR (vs ray-cast truth) for each setting."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(6.4, 4.2))
    for name, (fps, psnr) in points.items():
        axes.scatter([fps], [psnr])
        axes.annotate(name, (fps, psnr), textcoords="offset points", xytext=(5, 4), fontsize=8)
    axes.axvline(10.0, color="grey", linestyle=":", label="target 10 frames/s")
    axes.set_xlabel("render + fill, frames/s (2 threads, 48 views of 420×560)")
    axes.set_ylabel("PSNR vs ray-cast truth (dB)")
    axes.set_title(f"Render + fill: speed vs accuracy\n{cpu_model()}", fontsize=9)
    axes.legend(fontsize=8)
    figure.tight_layout()
    temporary = path.with_name(f".{path.stem}.tmp{path.suffix}")
    figure.savefig(temporary, dpi=110)
    plt.close(figure)
    os.replace(temporary, path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--clip", type=Path, default=DEFAULT_CLIP)
    parser.add_argument("--frames", type=int, default=None, help="clip frames (default 8)")
    parser.add_argument("--rounds", type=int, default=None, help="timing rounds (default 5)")
    parser.add_argument("--quick", action="store_true", help="4 frames, 3 rounds, small truth")
    parser.add_argument("--baseline", type=Path, default=None, help="another revision's checkout")
    parser.add_argument("--chart", type=Path, default=REPO / "docs" / "render_fill_speed.png")
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--child", type=Path, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    frames = args.frames or (4 if args.quick else 8)
    rounds = args.rounds or (3 if args.quick else 5)
    if args.child is not None:
        return child(args.child, frames, rounds, args.clip)
    print(f"machine: {cpu_model()}, {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f}, "
          f"{time.strftime('%Y-%m-%d %H:%M')}")  # fmt: skip
    converter, work = clip_work(args.clip, frames)
    report: dict[str, Any] = {"cpu": cpu_model(), "frames": frames, "rounds": rounds}
    with tempfile.TemporaryDirectory(prefix="lfd-render-fill-") as folder:
        if args.baseline is not None:
            report["baseline"] = baseline_run(
                args.baseline.resolve(), frames, rounds, args.clip, Path(folder)
            )
        report["now"] = measure(converter, work, rounds)
        if args.baseline is not None:
            set_threads(2)
            identical = compared = 0
            psnrs = []
            for index, item in enumerate(work):
                ours = emit(converter, item, {})[0]
                theirs = np.load(Path(folder) / f"views_{index}.npy", allow_pickle=False)
                compared += ours.size
                identical += int(np.count_nonzero(ours == theirs))
                error = float(np.mean((ours.astype(np.float64) - theirs) ** 2))
                psnrs.append(math.inf if error == 0 else 10 * math.log10(255**2 / error))
            report["against_baseline"] = {
                "values": compared,
                "identical": identical,
                "min_psnr_db": min(psnrs),
            }
    report["reference"] = reference_agreement(converter, work, [0, 23, 47])
    size = (3, 9, 210, 280) if args.quick else (3, 9, 420, 560)
    report["truth"] = truth_scores(*size)
    report["truth_setting"] = dict(zip(("frames", "views", "width", "height"), size, strict=True))
    report["setting_fps"] = setting_speed(converter, work, rounds)
    now = report["now"]
    print(json.dumps(report, indent=1))
    rows = [("now", now)] + ([("baseline", report["baseline"])] if "baseline" in report else [])
    print("| part (1 thread, CPU ms a frame) | " + " | ".join(n for n, _ in rows) + " |")
    for part in ("clean", "layer", "render", "floor"):
        print(f"| {part} | " + " | ".join(f"{1000 * r['cpu_s'][part]:.1f}" for _, r in rows) + " |")
    for key in ("fps_1_thread_cpu", "fps_2_threads_wall_best", "fps_2_threads_wall_median"):
        print(f"| {key} | " + " | ".join(f"{r[key]:.2f}" for _, r in rows) + " |")
    print(f"render+fill / floor (1 thread CPU): {now['total_cpu_s'] / now['cpu_s']['floor']:.1f}x")
    points = {
        name: (report["setting_fps"][name], report["truth"][name]["psnr"]) for name in SETTINGS
    }
    if "baseline" in report:
        points["session start (baseline)"] = (
            report["baseline"]["fps_2_threads_wall_best"],
            report["truth"]["layered, telea (default)"]["psnr"],
        )
    if args.chart:
        chart(points, args.chart)
        print(f"chart: {args.chart}")
    if args.json:
        args.json.write_text(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
