"""Video Depth Anything (Small): its speed per frame, and what window stitching and lfd's
temporal alignment do with a windowed model's output.

::

    python -m bench.video_depth_anything_bench [--frames 32] [--chart docs/video_depth_anything.png]

**Speed** (random weights: the time does not depend on the values). The Small
architecture runs one window of ``--frames`` frames at 518x518 px; its time per frame is
given as a ratio to Depth Anything V2 Small's per-frame time (transformers'
``DepthAnythingForDepthEstimation`` with the Small configuration, random weights), measured
in the same run at the same size: the per-frame model it replaces is the floor. The
encoder alone (ViT-S/14 per frame) is shown too, so the temporal head's own cost is
visible.

**Accuracy.** Not measurable here without the official weights (lfd never downloads;
convert them once, see ``docs/conversion.md``). What can be measured is the part of the
pipeline lfd adds: a synthetic, ray-cast video with exact depth (120x160 px by default,
``--size``), and a *proxy* of a windowed model's output: the true inverse depth under one
unknown scale and shift per window, plus a smooth error field fixed within the window
(2 % of the range) and 1 % per-frame noise. Each variant goes through
:class:`~conversion.video.converter.VideoConverter` (2 views, Portrait) and is scored on
its normalised depth:

- **RMSE**: after one affine fit of the whole clip to the true inverse depth (units of
  the normalised range 0..1): both per-frame error and scale drift count;
- **flicker**: mean absolute change of the normalised depth between consecutive frames
  along the flow of the input frames (DIS, forward-backward trusted pixels); the truth's
  own flicker under the same fit is the floor.

Variants: ``windows stitched + align`` (what lfd does), ``windows stitched, no align``
(``exact_depth``: the range EMA only), ``windows unstitched`` with and without the
alignment (each window at its own scale: what the stitching removes), ``per-frame + align``
(a per-frame model such as Depth Anything V2).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from bench.audio_loop_bench import load_average
from bench.video_io_bench import cpu_model

DEFAULT_CHART = Path(__file__).resolve().parents[1] / "docs" / "video_depth_anything.png"


# ----------------------------------------------------------------- speed


def _da_v2_small() -> object:
    """Depth Anything V2 Small's architecture in transformers, random weights."""
    from transformers import DepthAnythingConfig, DepthAnythingForDepthEstimation, Dinov2Config

    backbone = Dinov2Config(
        image_size=518,
        patch_size=14,
        hidden_size=384,
        num_hidden_layers=12,
        num_attention_heads=6,
        out_features=["stage3", "stage6", "stage9", "stage12"],
        reshape_hidden_states=False,
    )
    config = DepthAnythingConfig(
        backbone_config=backbone,
        reassemble_hidden_size=384,
        neck_hidden_sizes=[48, 96, 192, 384],
        reassemble_factors=[4, 2, 1, 0.5],
        fusion_hidden_size=64,
        head_hidden_size=32,
    )
    return DepthAnythingForDepthEstimation(config).eval()


def measure_speed(
    frames: int, size: int = 518, *, repeats: int = 2, threads: int = 1
) -> dict[str, float]:
    """Seconds per frame: DA-V2 Small, the VDA encoder alone, VDA Small on one window.

    The three are timed in turn, ``repeats`` rounds, and each keeps its fastest round, so
    a burst of load from other jobs hits them alike. One torch thread by default: on a
    shared machine OpenMP's spinning threads make small operations erratic.
    """
    import torch

    from conversion.depth import video_depth_anything as vda

    torch.set_num_threads(threads)
    torch.manual_seed(0)
    best = {"da_v2_small": np.inf, "vda_encoder": np.inf, "vda_small": np.inf}
    with torch.no_grad():
        da = _da_v2_small()
        model = vda.random_model()
        image = torch.rand(1, 3, size, size)
        clip = torch.rand(1, frames, 3, size, size)
        da(pixel_values=image)  # warm-up (first-call allocations)
        model(clip[:, :2])
        for _ in range(repeats):
            start = time.perf_counter()
            da(pixel_values=image)
            best["da_v2_small"] = min(best["da_v2_small"], time.perf_counter() - start)
            start = time.perf_counter()
            for k in range(0, frames, 4):
                model.encoder(clip[0, k : k + 4])
            best["vda_encoder"] = min(best["vda_encoder"], (time.perf_counter() - start) / frames)
            start = time.perf_counter()
            model(clip)
            best["vda_small"] = min(best["vda_small"], (time.perf_counter() - start) / frames)
    return {**best, "threads": float(threads), "frames": float(frames)}


# ----------------------------------------------------------------- stitching and alignment


def _smooth_field(rng: np.random.Generator, shape: tuple[int, int]) -> np.ndarray:
    import cv2

    coarse = rng.standard_normal((4, 4)).astype(np.float32)
    field = cv2.resize(coarse, (shape[1], shape[0]), interpolation=cv2.INTER_CUBIC)
    return field / max(float(np.abs(field).max()), 1e-6)


def proxy_depths(inverse: np.ndarray, mode: str, seed: int = 0) -> list[np.ndarray]:
    """A model's output imitated: ``windows`` (stitched), ``unstitched`` or ``per-frame``."""
    from conversion.depth.video_depth_anything import OVERLAP, WINDOW, VideoDepthStream

    rng = np.random.default_rng(seed)
    span = float(np.ptp(inverse))
    frames, height, width = inverse.shape

    def distorted(indices: list[int]) -> np.ndarray:
        scale, shift = rng.uniform(0.5, 2.0), rng.uniform(-0.5, 0.5) * span
        field = 0.02 * span * _smooth_field(rng, (height, width))
        noise = 0.01 * span * rng.standard_normal((len(indices), height, width))
        return (scale * (inverse[indices] + field + noise) + shift).astype(np.float32)

    if mode == "per-frame":
        return [distorted([t])[0] for t in range(frames)]
    if mode == "unstitched":
        out: list[np.ndarray] = []
        for start in range(0, frames, WINDOW - OVERLAP):
            indices = list(range(start, min(start + WINDOW, frames)))
            out.extend(distorted(indices)[: WINDOW - OVERLAP])
        return out[:frames]

    def network(window_frames: list[np.ndarray]) -> np.ndarray:
        return distorted([int(frame[0, 0, 0]) for frame in window_frames])

    stream = VideoDepthStream(run_window=network)
    stitched = []
    for t in range(frames):  # each frame carries its number for the proxy network
        stitched.extend(stream.push(np.full((height, width, 3), t, np.uint8)))
    stitched.extend(stream.flush())
    return [estimate.values for estimate in stitched]


def _affine_rmse_and_flicker(
    normalised: np.ndarray, truth: np.ndarray, pictures: np.ndarray
) -> tuple[float, float]:
    from conversion.depth.video_depth_anything import fit_scale_shift_ls
    from conversion.video.temporal_depth import FlowTracker, warp_backward

    scale, shift = fit_scale_shift_ls(normalised, truth)
    fitted = scale * normalised + shift
    rmse = float(np.sqrt(np.mean((fitted - truth) ** 2)))
    tracker = FlowTracker("fast")
    changes = []
    for t in range(1, len(pictures)):
        tracking = tracker.track(pictures[t - 1], pictures[t])
        warped = warp_backward(fitted[t - 1], tracking.backward)
        changes.append(float(np.abs(fitted[t] - warped)[tracking.trusted].mean()))
    return rmse, float(np.mean(changes))


def measure_alignment(frames: int, width: int, height: int) -> dict[str, dict[str, float]]:
    """RMSE, flicker and converter ms/frame of each variant (see the module docstring)."""
    import cv2

    from conversion.video.converter import VideoConverter
    from conversion.video.synthetic import synthetic_video

    rgb, z = synthetic_video(width, height, frames)
    inverse = (1.0 / z).astype(np.float32)
    variants = {
        "windows stitched + align": ("windows", True),
        "windows stitched, no align": ("windows", False),
        "windows unstitched + align": ("unstitched", True),
        "windows unstitched, no align": ("unstitched", False),
        "per-frame + align": ("per-frame", True),
    }
    results: dict[str, dict[str, float]] = {}
    truth_norm = None
    for name, (mode, align) in variants.items():
        depths = proxy_depths(inverse, mode)
        converter = VideoConverter(profile="lkg-portrait", views=2, exact_depth=not align)
        out = []
        start = time.perf_counter()
        for t in range(frames):
            out.extend(converter.push(rgb[t], pts_s=t / 25, depth=depths[t]))
        out.extend(converter.flush())
        elapsed = (time.perf_counter() - start) / frames
        normalised = np.stack([frame.normalised_depth for frame in out]).astype(np.float64)
        pictures = np.stack([frame.picture for frame in out])
        if truth_norm is None:
            size = (normalised.shape[2], normalised.shape[1])
            truth = np.stack([cv2.resize(d, size, interpolation=cv2.INTER_AREA) for d in inverse])
            truth_norm = (truth - truth.min()) / np.ptp(truth)
            _, floor = _affine_rmse_and_flicker(truth_norm, truth_norm, pictures)
            results["truth (floor)"] = {"rmse": 0.0, "flicker": floor, "ms": 0.0}
        rmse, flicker = _affine_rmse_and_flicker(normalised, truth_norm, pictures)
        results[name] = {"rmse": rmse, "flicker": flicker, "ms": 1000 * elapsed}
    return results


# ----------------------------------------------------------------- report


def chart(speed: dict[str, float], alignment: dict[str, dict[str, float]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2))
    floor = speed["da_v2_small"]
    window = int(speed["frames"])
    names = [
        "DA-V2 Small\n(per frame)",
        "VDA encoder\nalone",
        f"VDA Small\n({window}-frame window)",
    ]
    ratios = [1.0, speed["vda_encoder"] / floor, speed["vda_small"] / floor]
    bars = left.bar(names, ratios, color=["#888", "#6a9fd8", "#2a5fa8"])
    for bar, ratio, key in zip(
        bars, ratios, ["da_v2_small", "vda_encoder", "vda_small"], strict=True
    ):
        left.text(bar.get_x() + bar.get_width() / 2, ratio, f"{ratio:.2f}x\n{speed[key]:.2f} s",
                  ha="center", va="bottom", fontsize=8)  # fmt: skip
    left.set_ylabel("time per frame ÷ DA-V2 Small's")
    left.set_ylim(0, max(ratios) * 1.3)
    left.set_title("speed per frame, 518x518, random weights", fontsize=10)
    for name, row in alignment.items():
        right.scatter(row["rmse"], row["flicker"], s=40)
        right.annotate(name, (row["rmse"], row["flicker"]), fontsize=8,
                       xytext=(4, 4), textcoords="offset points")  # fmt: skip
    right.set_xlabel("depth RMSE after one affine fit (normalised range)")
    right.set_ylabel("flicker along the flow (normalised range)")
    right.set_title("proxy windowed output: stitching and alignment", fontsize=10)
    load = float(load_average())
    shared = "; measured while other jobs shared the machine" if load > 1.5 else ""
    figure.suptitle(
        f"Video Depth Anything Small — {cpu_model()}, load {load:.1f}{shared}", fontsize=9
    )
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.stem}.tmp{path.suffix}")
    figure.savefig(temporary, dpi=110)
    temporary.replace(path)
    plt.close(figure)


def main(argv: list[str] | None = None) -> int:
    """Run both parts, print the tables, write the chart."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=32, help="window length timed (≤ 32)")
    parser.add_argument("--clip-frames", type=int, default=54, help="synthetic clip length")
    parser.add_argument("--size", default="120x160", help="synthetic clip WxH")
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    parser.add_argument("--repeats", type=int, default=2, help="timing rounds (fastest kept)")
    parser.add_argument("--chart", type=Path, default=DEFAULT_CHART)
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.size.split("x"))
    print(f"CPU: {cpu_model()}; load average {load_average()} (start)")
    speed = measure_speed(
        min(max(args.frames, 1), 32), repeats=max(1, args.repeats), threads=max(1, args.threads)
    )
    floor = speed["da_v2_small"]
    print(f"\nspeed per frame at 518x518, torch threads {speed['threads']:.0f}")
    print(f"{'model':34} {'s/frame':>8} {'x DA-V2 S':>10}")
    for key, label in (
        ("da_v2_small", "Depth Anything V2 Small (floor)"),
        ("vda_encoder", "VDA Small encoder alone"),
        ("vda_small", f"VDA Small, {args.frames}-frame window"),
    ):
        print(f"{label:34} {speed[key]:8.3f} {speed[key] / floor:10.2f}")
    alignment = measure_alignment(args.clip_frames, width, height)
    print(
        f"\nproxy windowed output, {args.clip_frames} frames {width}x{height} -> Portrait 2 views"
    )
    print(f"{'variant':30} {'RMSE':>7} {'flicker':>8} {'ms/frame':>9}")
    for name, row in alignment.items():
        print(f"{name:30} {row['rmse']:7.4f} {row['flicker']:8.4f} {row['ms']:9.1f}")
    print(f"\nload average {load_average()} (end)")
    chart(speed, alignment, args.chart)
    print(f"chart: {args.chart}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
