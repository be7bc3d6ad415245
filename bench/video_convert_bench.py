"""The video converter benchmark: temporal consistency, quality and speed (measures, prints).

::

    python -m bench.video_convert_bench [--data ../shared/data] [--chart PNG] [--json OUT]
                                        [--quick] [--skip-speed]
    python -m bench.video_convert_bench --ablate | --following | --memory-only

What it measures
----------------
(a) **Consistency**: Lai et al. 2018 warp error between consecutive output frames, flow
    and occlusion mask from the *input* frames (OpenCV DIS), on the centre view and the
    two outermost views, and across neighbouring views within a frame; the input video's
    own warp error is the floor. Per setting of :class:`conversion.video.VideoConverter`
    (``per-frame`` = every frame converted on its own, as a still) on:

    - a synthetic video ray-cast with exact depth (objects and camera moving,
      :mod:`conversion.video.synthetic`), given its exact depth;
    - the same video given a *monocular-like* depth: the true inverse depth with a
      per-frame gamma in [0.7, 1.4] and a smooth per-frame error field (what per-frame
      estimators do);
    - ``../shared/data/video/bigbuckbunny.mp4`` (1280×720) with the heuristic depth.

    All for the Looking Glass Portrait (48 views of 420×560).
(b) **Quality**: PSNR/SSIM of views against ground-truth ray-casts (9 cameras, 210×280,
    exact metric geometry as in ``bench/convert_bench.py``), border strips left out:
    the still ``layered`` fill per frame against the temporal fill.
(c) **Speed**, as ratios to a floor measured in the same run: decoding the 720p clip and
    encoding a quilt-sized (3360×3360) H.264 video of the same length with the same
    settings, no conversion (the tile-sized frame repeated into the quilt); against it,
    ``convert_video`` end to end (720p + given depth video → Portrait quilt video). Also
    frames/s of the conversion alone (render + fill, given depth; and with the heuristic
    depth), and the peak RSS of ``convert_video`` runs of two lengths (flat = bounded).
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

REPO = Path(__file__).resolve().parents[1]
DEFAULT_DATA = REPO.parent / "shared" / "data"

#: Setting name -> VideoConverter options.
SETTINGS: dict[str, dict[str, Any]] = {
    "per-frame": {"temporal": False},
    "temporal": {},
    "temporal, no look-ahead": {"lookahead": 0},
    "temporal, ultrafast flow": {"flow_preset": "ultrafast"},
    "temporal, exact depth": {"exact_depth": True},
    "temporal, smooth memory 1": {"smooth_memory": 1.0},
    "temporal, session 5 (per-pixel filter)": {
        "smooth_memory": 0.0, "blend": 0.5, "still_blend": 0.1
    },
}  # fmt: skip

#: ``--ablate``: one part of the temporal path off at a time (outer views, own flow).
ABLATIONS: dict[str, dict[str, Any]] = {
    "per-frame": {"temporal": False},
    "temporal": {},
    "no smooth correction (scale and shift only)": {"smooth_memory": 0.0},
    "smooth memory 1 (held for the shot)": {"smooth_memory": 1.0},
    "smooth memory 0.75": {"smooth_memory": 0.75},
    "per-pixel filter on top (blend 0.5 / 0.1)": {"blend": 0.5, "still_blend": 0.1},
    "session 5 (per-pixel filter, no smooth correction)": {
        "smooth_memory": 0.0, "blend": 0.5, "still_blend": 0.1
    },
    "no range EMA": {"decay": 0.0},
    "no fill memory": {"fill_memory": False},
    "no alignment (exact depth)": {"exact_depth": True},
}  # fmt: skip

#: ``following``: the aligner's settings compared on a video whose depth really changes.
#: ``None``: per-frame conversion (the depth as given, no aligner).
FOLLOWING: dict[str, dict[str, Any] | None] = {
    "per-frame": None,
    "temporal": {},
    "smooth memory 1": {"smooth_memory": 1.0},
    "smooth memory 0.75": {"smooth_memory": 0.75},
    "session 5 (per-pixel filter)": {"smooth_memory": 0.0, "blend": 0.5, "still_blend": 0.1},
}


def cpu_model() -> str:
    """The CPU model name and number (``/proc/cpuinfo``)."""
    name = model = "?"
    with open("/proc/cpuinfo", encoding="utf-8") as info:
        for line in info:
            if line.startswith("model name") and name == "?":
                name = line.split(":", 1)[1].strip()
            elif line.startswith("model\t") and model == "?":
                model = line.split(":", 1)[1].strip()
    return f"{name} (model {model})"


def monocular_like(z: np.ndarray, seed: int = 0) -> list[np.ndarray]:
    """True inverse depth with per-frame gamma and a smooth per-frame error field."""
    import cv2

    rng = np.random.default_rng(seed)
    out = []
    for frame in z:
        inverse = np.clip((1.0 / frame - 0.6) / 0.9, 0.01, 1.0)
        sigma = frame.shape[1] / 8
        field = cv2.GaussianBlur(rng.normal(0, 1, frame.shape), (0, 0), sigma)
        field *= 0.05 / max(float(field.std()), 1e-9)
        out.append((inverse ** rng.uniform(0.7, 1.4) + field).astype(np.float32))
    return out


def noisy_affine(z: np.ndarray, seed: int = 1) -> list[np.ndarray]:
    """True inverse depth with a per-frame scale, shift and smooth error field (no gamma)."""
    import cv2

    rng = np.random.default_rng(seed)
    out = []
    for frame in z:
        inverse = np.clip((1.0 / frame - 0.6) / 0.9, 0.01, 1.0)
        field = cv2.GaussianBlur(rng.normal(0, 1, frame.shape), (0, 0), frame.shape[1] / 8)
        field *= 0.05 / max(float(field.std()), 1e-9)
        scale, shift = rng.uniform(0.8, 1.2), rng.uniform(-0.1, 0.1)
        out.append((scale * inverse + shift + field).astype(np.float32))
    return out


def following(count: int = 40) -> dict[str, list[float]]:
    """How well each aligner setting follows depth that really changes (rule 2).

    The synthetic spheres come 0.25 units nearer and go back (``motion="approach"``), and
    the depth given is :func:`noisy_affine` (per-frame estimation error that is not the
    motion). Per frame, the aligned inverse depth is fitted to the true one by least
    squares (scale and shift, since the converter's depth is affine-invariant) and the RMS
    residual on the spheres is taken, as a share of the depth's range: a filter that holds
    the depth still shows the approach as growing error; per-frame conversion shows the
    estimator's own error.
    """
    from conversion.video.synthetic import synthetic_video
    from conversion.video.temporal_depth import DepthAligner, FlowTracker

    rgb, z = synthetic_video(420, 560, count, motion="approach")
    given = noisy_affine(z)
    tracker = FlowTracker()
    trackings = [None] + [tracker.track(rgb[k - 1], rgb[k]) for k in range(1, count)]
    out: dict[str, list[float]] = {}
    for name, options in FOLLOWING.items():
        aligner = None if options is None else DepthAligner(**options)
        errors = []
        for k in range(count):
            depth = given[k] if aligner is None else aligner.align(given[k], trackings[k])
            truth = 1.0 / z[k]
            spheres = (z[k] > 0.7) & (z[k] < 1.3)  # the wall is at 1.4; the floor's near rows clip
            design = np.stack([truth[spheres], np.ones(int(spheres.sum()))], 1)
            coefficients, *_ = np.linalg.lstsq(design, depth[spheres], rcond=None)
            residual = depth[spheres] - design @ coefficients
            spread = float(np.ptp(np.percentile(depth[z[k] > 0.7], [0.5, 99.5])))
            errors.append(float(np.sqrt(np.mean(residual**2))) / spread)
        out[name] = errors
    return out


def _print_following(results: dict[str, list[float]]) -> None:
    count = len(next(iter(results.values())))
    print(
        f"\nFollowing real depth change (spheres approaching, {count} frames; noisy per-frame "
        "depth; RMS error on the spheres after an affine fit to the truth, % of the range)\n"
    )
    thirds = [(0, count // 3), (count // 3, 2 * count // 3), (2 * count // 3, count)]
    print(
        "| setting | mean | frames " + " | frames ".join(f"{a}–{b - 1}" for a, b in thirds) + " |"
    )
    print("| --- | ---: |" + " ---: |" * len(thirds))
    for name, errors in results.items():
        parts = " | ".join(f"{100 * np.mean(errors[a:b]):.2f}" for a, b in thirds)
        print(f"| {name} | {100 * np.mean(errors):.2f} | {parts} |")


def _run_setting(
    converter: Any, frames: list[np.ndarray], depths: list[np.ndarray] | None, kind: str
) -> tuple[np.ndarray, list[np.ndarray], list[float], float]:
    """Views 0, N/2 and N−1 of every frame, the pictures, across-view errors, busy seconds."""
    from conversion.metrics import warp_error

    count = converter.layout.view_count
    keep = [0, count // 2, count - 1]
    kept: list[np.ndarray] = []
    pictures: list[np.ndarray] = []
    across: list[float] = []
    busy = 0.0
    for k in range(len(frames) + 1):
        clock = time.perf_counter()
        if k < len(frames):
            depth = None if depths is None else depths[k]
            out = converter.push(frames[k], depth=depth, depth_kind=kind)
        else:
            out = converter.flush()
        busy += time.perf_counter() - clock
        for frame in out:
            kept.append(frame.views[keep])
            pictures.append(frame.picture)
            if frame.index % 10 == 0:
                across.append(warp_error(frame.views).mean)
    return np.stack(kept), pictures, across, busy


def consistency(
    dataset: str,
    frames: list[np.ndarray],
    depths: list[np.ndarray] | None,
    kind: str,
    settings: list[str],
    profile: str = "lkg-portrait",
) -> list[dict[str, Any]]:
    """Warp errors and conversion speed of each setting on one clip."""
    from conversion.metrics import flow_pairs, warp_error
    from conversion.video.converter import VideoConverter

    rows: list[dict[str, Any]] = []
    flows = None
    floor = math.nan
    for name in settings:
        converter = VideoConverter(profile=profile, depth_model="heuristic", **SETTINGS[name])
        views, pictures, across, busy = _run_setting(converter, frames, depths, kind)
        if flows is None:
            stack = np.stack(pictures)
            flows = flow_pairs(stack)
            floor = warp_error(stack, flows=flows).mean
        errors = [warp_error(views[:, j], flows=flows).mean for j in range(3)]
        # The input's flow does not describe an outer view (its pixels are shifted by the
        # parallax, up to ±49 px at a Portrait's extreme views), so the outer views are
        # also scored with flow and occlusions from their own frames.
        own = [warp_error(views[:, j]).mean for j in (0, 2)]
        rows.append(
            {
                "dataset": dataset,
                "setting": name,
                "frames": len(frames),
                "fps": len(frames) / busy,
                "input": floor,
                "centre": errors[1],
                "outer": (errors[0] + errors[2]) / 2,
                "outer_own_flow": (own[0] + own[1]) / 2,
                "across_views": float(np.mean(across)),
                "_views": views,
            }
        )
        print(f"  {dataset}: {name} done ({len(frames) / busy:.1f} fps)", file=sys.stderr)
    return rows


def ablate(frames: list[np.ndarray], depths: list[np.ndarray] | None, kind: str) -> dict:
    """Outer views' own-flow warp error with each part of the temporal path off in turn."""
    from conversion.metrics import warp_error
    from conversion.video.converter import VideoConverter

    out: dict[str, float] = {}
    for name, options in ABLATIONS.items():
        converter = VideoConverter(depth_model="heuristic", **options)
        views, _, _, _ = _run_setting(converter, frames, depths, kind)
        out[name] = float(np.mean([warp_error(views[:, j]).mean for j in (0, 2)]))
        print(f"  {name}: {1000 * out[name]:.3f}", file=sys.stderr)
    return out


def quality(frames: int = 24, views: int = 9, width: int = 210, height: int = 280) -> list[dict]:
    """PSNR/SSIM against ray-cast truth with exact metric geometry: still fill vs temporal."""
    from bench.convert_bench import _evaluation_masks, _score_views
    from conversion.geometry import camera_rig
    from conversion.inpaint.layered import render_layered
    from conversion.metrics import flow_pairs, warp_error
    from conversion.video.synthetic import synthetic_video, true_views
    from conversion.video.temporal_depth import FlowTracker
    from conversion.video.temporal_fill import TemporalFill, background_motion

    rgb, z = synthetic_video(width, height, frames)
    cameras = camera_rig(views, 40.0, width, height)
    positions = np.array([c.x for c in cameras])
    fx = cameras[0].fx
    tracker, fill = FlowTracker(), TemporalFill()
    scores: dict[str, list[dict[str, float]]] = {"per-frame (layered)": [], "temporal fill": []}
    outer: dict[str, list[np.ndarray]] = {key: [] for key in scores}
    for t in range(frames):
        disparity = (fx * (1.0 / z[t] - 1.0)).astype(np.float32)
        truth = true_views(t, cameras, width, height)
        border, disoccluded = _evaluation_masks(disparity, positions, height, width)
        still = render_layered(rgb[t], disparity, positions).views
        motion = None if t == 0 else background_motion(tracker.track(rgb[t - 1], rgb[t]), disparity)
        temporal = fill.fill(rgb[t], disparity, positions, motion)[0].views
        for key, rendered in (("per-frame (layered)", still), ("temporal fill", temporal)):
            scores[key].append(_score_views(rendered, truth, border, disoccluded))
            outer[key].append(rendered[[0, -1]])
    flows = flow_pairs(rgb)
    rows = []
    for key, values in scores.items():
        stacked = np.stack(outer[key])
        rows.append(
            {
                "setting": key,
                **{m: float(np.nanmean([v[m] for v in values])) for m in values[0]},
                "outer_warp": float(
                    np.mean([warp_error(stacked[:, j], flows=flows).mean for j in range(2)])
                ),
            }
        )
    return rows


_MEMORY_CHILD = """
import sys
import numpy as np
stage, clip, out, depth, seconds = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4], float(sys.argv[5])
from conversion.video_io import VideoWriter, read_frames
if stage == "convert_video":
    from conversion.video.pipeline import convert_video
    convert_video(clip, quilt_path=out, depth_path=depth, end_s=seconds)
elif stage == "views_dir":
    from conversion.video.pipeline import convert_video
    convert_video(clip, views_dir=out + ".views", depth_path=depth, end_s=seconds)
elif stage == "decode":
    for frame in read_frames(clip, end_s=seconds):
        pass
elif stage == "converter":
    from conversion.video.converter import VideoConverter
    converter = VideoConverter(depth_model="heuristic")
    pairs = zip(read_frames(clip, end_s=seconds), read_frames(depth, end_s=seconds))
    for frame, grey in pairs:
        for done in converter.push(frame.rgb, depth=grey.rgb[:, :, 0].astype(np.float32) / 255):
            pass
    for done in converter.flush_iter():
        pass
else:
    import cv2
    from conversion.video.pipeline import encoder_lookahead
    lookahead = encoder_lookahead("h264", None, 3360, 3360, "yuv420p") if stage == "encode" else None
    with VideoWriter(out, width=3360, height=3360, fps=25, lookahead=lookahead) as writer:
        for frame in read_frames(clip, end_s=seconds):
            tile = cv2.resize(frame.rgb[:, 160:1120], (420, 560), interpolation=cv2.INTER_AREA)
            writer.write(np.tile(tile, (6, 8, 1)))
# VmHWM, not getrusage: ru_maxrss of a child started by subprocess (vfork + exec)
# includes the parent's peak, which is how an earlier run reported 4.2 GB.
with open("/proc/self/status") as status:
    print(next(line.split()[1] for line in status if line.startswith("VmHWM")))
"""

#: Memory stages: what each child runs (``encode``: x264 with the pipeline's look-ahead cap).
MEMORY_STAGES: dict[str, str] = {
    "decode": "decode the 720p clip",
    "converter": "converter alone (frames + given depth in, 48 views out)",
    "encode": "encode 3360x3360 H.264 (medium, look-ahead capped as convert_video does)",
    "encode-preset": "encode 3360x3360 H.264 (medium, its own 40-frame look-ahead)",
    "convert_video": "convert_video end to end (720p + depth video -> Portrait quilt)",
    "views_dir": "convert_video --views-dir (720p + depth video -> 48 view videos)",
}


def peak_rss_mb(stage: str, clip: Path, work: Path, depth_video: Path, seconds: float) -> float:
    """Peak resident memory (VmHWM) of one stage run in a fresh interpreter, MB."""
    done = subprocess.run(
        [sys.executable, "-c", _MEMORY_CHILD, stage, str(clip), str(work / f"m_{stage}.mp4"),
         str(depth_video), str(seconds)],
        capture_output=True, text=True, cwd=REPO, check=True, timeout=1800,
    )  # fmt: skip
    return int(done.stdout.split()[-1]) / 1024


def speed(clip: Path, seconds: float) -> dict[str, float]:
    """Floor, end-to-end ratio, conversion fps and peak memory on the 720p clip."""
    import cv2

    from conversion.depth import estimate_depth
    from conversion.video.converter import VideoConverter
    from conversion.video.pipeline import convert_video, encoder_lookahead
    from conversion.video_io import VideoWriter, read_frames

    out: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        frames = [f.rgb for f in read_frames(clip)]
        depth_video = work / "depth.mp4"
        with VideoWriter(depth_video, width=1280, height=720, fps=25, pix_fmt="yuv444p") as writer:
            for frame in frames:
                small = cv2.resize(frame, (320, 180), interpolation=cv2.INTER_AREA)
                values = estimate_depth(small, "heuristic").values
                grey = np.clip(values * 255, 0, 255).astype(np.uint8)
                grey = cv2.resize(grey, (1280, 720), interpolation=cv2.INTER_LINEAR)
                writer.write(np.repeat(grey[:, :, None], 3, axis=2))
        count = round(seconds * 25)
        # Floor: decode, and encode a quilt-sized video of the same length, same settings.
        started = time.perf_counter()
        # The same encoder settings as convert_video's quilt, look-ahead cap included.
        lookahead = encoder_lookahead("h264", None, 3360, 3360, "yuv420p")
        floor_path = work / "floor_qs8x6a0.75.mp4"
        with VideoWriter(
            floor_path, width=3360, height=3360, fps=25, lookahead=lookahead
        ) as writer:
            for decoded in read_frames(clip, end_s=seconds):
                tile = cv2.resize(
                    decoded.rgb[:, 160:1120], (420, 560), interpolation=cv2.INTER_AREA
                )
                writer.write(np.tile(tile, (6, 8, 1)))
        floor = time.perf_counter() - started
        started = time.perf_counter()
        convert_video(clip, quilt_path=work / "out.mp4", depth_path=depth_video, end_s=seconds)
        end_to_end = time.perf_counter() - started
        out["floor: decode + encode 3360x3360 H.264, s"] = floor
        out["convert_video 720p + given depth -> Portrait quilt, s"] = end_to_end
        out["end to end / floor"] = end_to_end / floor
        depth_frames = [f.rgb[:, :, 0].astype(np.float32) / 255 for f in read_frames(depth_video)]
        for label, depths in (("given depth", depth_frames), ("heuristic depth", None)):
            converter = VideoConverter(depth_model="heuristic")
            started = time.perf_counter()
            for k in range(count):
                converter.push(frames[k], depth=None if depths is None else depths[k])
            converter.flush()
            out[f"conversion alone ({label}), frames/s"] = count / (time.perf_counter() - started)
        clip_s = len(frames) / 25.0
        for stage in MEMORY_STAGES:
            lengths = (seconds, clip_s) if stage in ("convert_video", "views_dir") else (seconds,)
            for length in lengths:
                frames_done = min(len(frames), round(length * 25))
                out[f"peak RSS, {stage}, {frames_done} frames, MB"] = peak_rss_mb(
                    stage, clip, work, depth_video, length
                )
    return out


def chart(rows: list[dict[str, Any]], path: Path) -> None:
    """Warp error of the outermost views against frames/s, one column per clip.

    Top: with the input's flow, relative to the per-frame conversion (the issue's measure;
    lower = steadier). Bottom: with the views' own flow, relative to the input's own.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    datasets = sorted({r["dataset"] for r in rows})
    figure, axes = plt.subplots(2, len(datasets), figsize=(5.2 * len(datasets), 8), squeeze=False)
    markers = dict(zip(SETTINGS, "osD^vPX", strict=True))
    for column, dataset in enumerate(datasets):
        mine = [r for r in rows if r["dataset"] == dataset]
        base = next((r["outer"] for r in mine if r["setting"] == "per-frame"), math.nan)
        for row_index, (value, label, line, line_label) in enumerate(
            [
                (lambda r, b=base: r["outer"] / b, "outer views, input flow / per-frame's", 0.7,
                 "target: 30 % below per-frame"),
                (lambda r: r["outer_own_flow"] / r["input"], "outer views, own flow / input's",
                 1.3, "target 1.3x the input's"),
            ]
        ):  # fmt: skip
            axis = axes[row_index][column]
            for r in mine:
                axis.scatter(r["fps"], value(r), s=70, label=r["setting"],
                             marker=markers[r["setting"]])  # fmt: skip
            axis.axhline(line, color="tab:green", lw=1, ls=":", label=line_label)
            axis.axhline(1.0, color="grey", lw=1, ls="--")
            axis.set_xlabel("conversion frames/s (48 views, 420x560; shared machine)")
            axis.set_ylabel(label)
            axis.set_title(dataset, fontsize=10)
            axis.grid(alpha=0.3)
            axis.legend(fontsize=7)
    figure.tight_layout()
    figure.savefig(path, dpi=90)


def _print(rows: list[dict[str, Any]], quality_rows: list[dict], speeds: dict[str, float]) -> None:
    if not rows:
        for key, value in speeds.items():
            print(f"- {key}: {value:.2f}")
        return
    print(
        "| clip | setting | fps | input ×10⁻³ | centre | outer, input flow | outer, own flow "
        "| outer own / input | across views |"
    )
    print("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    base: dict[str, float] = {}
    for r in rows:
        if r["setting"] == "per-frame":
            base[r["dataset"]] = (r["outer"], r["outer_own_flow"])
        change = ["", ""]
        if r["setting"] != "per-frame" and r["dataset"] in base:
            for j, key in enumerate(("outer", "outer_own_flow")):
                change[j] = f" ({100 * (r[key] / base[r['dataset']][j] - 1):+.0f} %)"
        print(
            f"| {r['dataset']} | {r['setting']} | {r['fps']:.1f} | {1000 * r['input']:.3f} | "
            f"{1000 * r['centre']:.3f} | {1000 * r['outer']:.3f}{change[0]} | "
            f"{1000 * r['outer_own_flow']:.3f}{change[1]} | "
            f"{r['outer_own_flow'] / r['input']:.2f} | {1000 * r['across_views']:.3f} |"
        )
    if quality_rows:
        print(
            "\n| fill (exact geometry) | PSNR dB | SSIM | PSNR holes dB | SSIM holes | outer warp ×10⁻³ |"
        )
        print("| --- | ---: | ---: | ---: | ---: | ---: |")
        for q in quality_rows:
            print(
                f"| {q['setting']} | {q['psnr']:.2f} | {q['ssim']:.4f} | {q['psnr_holes']:.2f} | "
                f"{q['ssim_holes']:.3f} | {1000 * q['outer_warp']:.3f} |"
            )
    for key, value in speeds.items():
        print(f"- {key}: {value:.2f}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    parser.add_argument("--chart", type=Path, default=REPO / "docs" / "video_warp_error_vs_fps.png")
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--quick", action="store_true", help="fewer frames")
    parser.add_argument("--skip-speed", action="store_true")
    parser.add_argument("--from-json", type=Path, default=None, help="re-print and re-plot a run")
    parser.add_argument(
        "--ablate", action="store_true", help="only the ablation of the temporal path (12 frames)"
    )
    parser.add_argument(
        "--following", action="store_true", help="only the depth-following measure (40 frames)"
    )
    parser.add_argument(
        "--memory-only", action="store_true", help="only the peak-memory stages (the clip)"
    )
    args = parser.parse_args(argv)
    if args.ablate:
        return _ablation_main(args.data)
    if args.following:
        print(f"CPU: {cpu_model()}; load {os.getloadavg()[0]:.2f}; {time.strftime('%Y-%m-%d')}")
        _print_following(following(40))
        return 0
    if args.memory_only:
        return _memory_main(args.data)
    if args.from_json is not None:
        saved = json.loads(args.from_json.read_text())
        _print(saved["rows"], saved["quality"], {})
        _print([], [], saved["speed"])
        if saved.get("following"):
            _print_following(saved["following"])
        if args.chart:
            chart(saved["rows"], args.chart)
        return 0
    from conversion.video.synthetic import synthetic_video
    from conversion.video_io import read_frames

    load = os.getloadavg()[0]
    print(
        f"CPU: {cpu_model()}, {os.cpu_count()} CPUs; load {load:.2f}; {time.strftime('%Y-%m-%d')}"
    )
    count = 16 if args.quick else 40
    rgb, z = synthetic_video(420, 560, count)
    rows = consistency(
        "synthetic, exact depth", list(rgb), list(z), "metric",
        ["per-frame", "temporal", "temporal, exact depth"],
    )  # fmt: skip
    rows += consistency(
        "synthetic, monocular-like depth", list(rgb), monocular_like(z), "inverse",
        ["per-frame", "temporal", "temporal, no look-ahead", "temporal, ultrafast flow",
         "temporal, smooth memory 1", "temporal, session 5 (per-pixel filter)"],
    )  # fmt: skip
    clip = args.data / "video" / "bigbuckbunny.mp4"
    if clip.is_file():
        frames = [f.rgb for f in read_frames(clip, end_s=1.0 if args.quick else 2.4)]
        rows += consistency(
            "bigbuckbunny 720p, heuristic depth", frames, None, "inverse",
            ["per-frame", "temporal", "temporal, ultrafast flow", "temporal, smooth memory 1",
             "temporal, session 5 (per-pixel filter)"],
        )  # fmt: skip
    else:
        print(f"{clip} not found: the real clip is skipped", file=sys.stderr)
    # How far each setting's views are from the same setting on exact depth.
    exact = {r["setting"]: r["_views"] for r in rows if r["dataset"] == "synthetic, exact depth"}
    from conversion.metrics import psnr

    for r in rows:
        if r["dataset"] == "synthetic, monocular-like depth" and r["setting"] in exact:
            truth = exact[r["setting"]]
            r["psnr_vs_exact_depth"] = float(
                np.mean([psnr(a, b) for a, b in zip(r["_views"], truth, strict=True)])
            )
    quality_rows = quality(12 if args.quick else 24)
    _print(rows, quality_rows, {})  # printed before the slow speed part, which may fail alone
    follow = following(30 if args.quick else 40)
    _print_following(follow)
    speeds = (
        {} if args.skip_speed or not clip.is_file() else speed(clip, 1.0 if args.quick else 2.0)
    )
    _print([], [], speeds)
    for r in rows:
        if "psnr_vs_exact_depth" in r:
            print(f"- monocular-like depth, {r['setting']}: views {r['psnr_vs_exact_depth']:.2f} dB "
                  "from the same setting on exact depth")  # fmt: skip
    if args.chart:
        chart(rows, args.chart)
        print(f"chart: {args.chart}")
    if args.json:
        clean = [{k: v for k, v in r.items() if k != "_views"} for r in rows]
        args.json.write_text(
            json.dumps(
                {"rows": clean, "quality": quality_rows, "speed": speeds, "following": follow}
            )
        )
    return 0


def _ablation_main(data: Path, count: int = 12) -> int:
    """``--ablate``: the three cases, outer views by their own flow, one part off at a time."""
    from conversion.video.synthetic import synthetic_video
    from conversion.video_io import read_frames

    print(f"CPU: {cpu_model()}; load {os.getloadavg()[0]:.2f}; {time.strftime('%Y-%m-%d')}")
    rgb, z = synthetic_video(420, 560, count)
    cases: list[tuple[str, list[np.ndarray], list[np.ndarray] | None, str]] = [
        ("synthetic, exact depth", list(rgb), list(z), "metric"),
        ("synthetic, monocular-like depth", list(rgb), monocular_like(z), "inverse"),
    ]
    clip = data / "video" / "bigbuckbunny.mp4"
    if clip.is_file():
        frames = [f.rgb for f in read_frames(clip, end_s=count / 25)]
        cases.append(("bigbuckbunny 720p, heuristic depth", frames, None, "inverse"))
    results = {}
    for name, frames, depths, kind in cases:
        print(name, file=sys.stderr)
        results[name] = ablate(frames, depths, kind)
    print(f"\nOuter views (0, 47), own flow, warp error ×10⁻³, {count} frames\n")
    print("| setting | " + " | ".join(results) + " |")
    print("| --- |" + " ---: |" * len(results))
    for setting in ABLATIONS:
        cells = []
        for values in results.values():
            change = 100 * (values[setting] / values["per-frame"] - 1)
            cells.append(f"{1000 * values[setting]:.3f} ({change:+.0f} %)")
        print(f"| {setting} | " + " | ".join(cells) + " |")
    return 0


def _memory_main(data: Path) -> int:
    """``--memory-only``: peak RSS of ``--views-dir`` and the quilt on the clip, two lengths."""
    import cv2

    from conversion.depth import estimate_depth
    from conversion.video_io import VideoWriter, read_frames

    clip = data / "video" / "bigbuckbunny.mp4"
    print(f"CPU: {cpu_model()}; load {os.getloadavg()[0]:.2f}; {time.strftime('%Y-%m-%d')}")
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        depth_video = work / "depth.mp4"
        frames = [f.rgb for f in read_frames(clip)]
        with VideoWriter(depth_video, width=1280, height=720, fps=25, pix_fmt="yuv444p") as writer:
            for frame in frames:
                small = cv2.resize(frame, (320, 180), interpolation=cv2.INTER_AREA)
                grey = np.clip(estimate_depth(small, "heuristic").values * 255, 0, 255)
                grey = cv2.resize(grey.astype(np.uint8), (1280, 720))
                writer.write(np.repeat(grey[:, :, None], 3, axis=2))
        for stage in ("views_dir", "convert_video"):
            for length in (1.0, len(frames) / 25.0):
                peak = peak_rss_mb(stage, clip, work, depth_video, length)
                done = min(len(frames), round(length * 25))
                print(f"- peak RSS, {stage}, {done} frames: {peak:.0f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
