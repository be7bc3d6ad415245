"""Video I/O benchmark: decode and encode speed against a copy floor, and encode quality.

::

    python -m bench.video_io_bench [--clip ../shared/data/video/bigbuckbunny.mp4]
                                   [--frames N] [--chart docs/video_io_speed_quality.png]
                                   [--json OUT.json] [--hwaccel auto|none|cuda|...]

Measures (prints a table; never a test):

- **Decode** of the shared 720p clip (H.264 4:2:0, 132 frames) through
  :func:`conversion.video_io.read_frames` with ``output="rgb"`` and ``"planes"`` (software),
  and through :class:`~conversion.video_io.ThreadedVideoReader` with hardware decoding
  where this machine has it. Accuracy: the largest difference, in code values, between
  the RGB output and the planes converted to RGB by the BT.709 formula in float64.
- **Encode** with :class:`~conversion.video_io.VideoWriter` of a Portrait quilt-sized
  video (3360x3360: H.264 yuv420p, HEVC yuv420p) and a Portrait panel-sized video
  (1536x2048: x264 High 4:4:4 yuv444p, lossless FFV1 yuv444p). Frames are the clip's
  frames resized into 8x6 tiles (quilts) or one panel-sized picture (panels), so the
  encoder sees real picture content. Accuracy: PSNR (dB) of the decoded file against the
  frames written, and bits per pixel.

Every speed is also given as a ratio to a **floor** measured in the same run: the
median time of copying the same frame's bytes (RGB for decode-to-RGB and encode input,
the Y, U, V planes for planes output) between two pre-faulted buffers
(:func:`numpy.copyto`), the least any reader or writer of those bytes spends.

:func:`decode_encode_floor` is importable: the video converter is compared against it
("decode + encode floor": decoding the input and encoding a quilt-sized video of the
same length with the same codec settings, no conversion).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

REPO = Path(__file__).resolve().parents[1]
DEFAULT_CLIP = REPO.parent / "shared" / "data" / "video" / "bigbuckbunny.mp4"
PORTRAIT_QUILT = (3360, 3360, 8, 6)  # width, height, columns, rows (Looking Glass Portrait)
PORTRAIT_PANEL = (1536, 2048)  # width, height

# (label, kind, codec, pix_fmt, crf, preset, container suffix)
ENCODE_CASES: tuple[tuple[str, str, str, str, int | None, str | None, str], ...] = (
    ("quilt h264 yuv420p veryfast", "quilt", "h264", "yuv420p", 18, "veryfast", ".mp4"),
    ("quilt h264 yuv420p medium", "quilt", "h264", "yuv420p", 18, "medium", ".mp4"),
    ("quilt hevc yuv420p veryfast", "quilt", "hevc", "yuv420p", 20, "veryfast", ".mp4"),
    ("panel h264 yuv444p veryfast", "panel", "h264", "yuv444p", 18, "veryfast", ".mp4"),
    ("panel h264 yuv444p medium", "panel", "h264", "yuv444p", 18, "medium", ".mp4"),
    ("panel ffv1 yuv444p", "panel", "ffv1", "yuv444p", None, None, ".mkv"),
    ("panel ffv1 rgb24 (lossless)", "panel", "ffv1", "rgb24", None, None, ".mkv"),
)


@dataclass
class Row:
    """One measured case."""

    case: str
    frames: int
    ms_per_frame: float
    fps: float
    floor_ms: float
    ratio: float
    accuracy: str
    psnr_db: float | None = None
    bits_per_pixel: float | None = None
    decoder: str = ""


def cpu_model() -> str:
    """``model name`` and ``model`` number from /proc/cpuinfo (the machines differ ~3x)."""
    name, number = "unknown CPU", "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name" and name == "unknown CPU":
                name = value.strip()
            elif key.strip() == "model" and number == "?":
                number = value.strip()
    except OSError:
        pass
    return f"{name} (model {number})"


def copy_floor_ms(nbytes: int, repeat: int = 15) -> float:
    """Median ms to copy ``nbytes`` between two pre-faulted buffers."""
    source = np.ones(nbytes, np.uint8)
    target = np.zeros(nbytes, np.uint8)
    np.copyto(target, source)
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        np.copyto(target, source)
        times.append(time.perf_counter() - start)
    return float(np.median(times) * 1000)


def _planes_to_rgb_bt709(planes: Sequence[NDArray[np.uint8]], full_range: bool) -> NDArray:
    """Float64 reference: 4:2:0 Y'CbCr (chroma repeated 2x2) to RGB by ITU-R BT.709."""
    y, u, v = (p.astype(np.float64) for p in planes)
    if u.shape != y.shape:
        u = np.repeat(np.repeat(u, 2, 0), 2, 1)[: y.shape[0], : y.shape[1]]
        v = np.repeat(np.repeat(v, 2, 0), 2, 1)[: y.shape[0], : y.shape[1]]
    if full_range:
        yy, cb, cr = y / 255, (u - 128) / 255, (v - 128) / 255
    else:
        yy, cb, cr = (y - 16) / 219, (u - 128) / 224, (v - 128) / 224
    kr, kb = 0.2126, 0.0722
    r = yy + 2 * (1 - kr) * cr
    b = yy + 2 * (1 - kb) * cb
    g = (yy - kr * r - kb * b) / (1 - kr - kb)
    return np.clip(np.stack([r, g, b], -1) * 255, 0, 255)


def bench_decode(clip: Path, hwaccel: str) -> list[Row]:
    """Decode the clip to RGB, to planes, and through the threaded reader."""
    from conversion.video_io import ThreadedVideoReader, read_frames

    rows = []
    first_rgb = next(read_frames(clip, end_s=0.01)).rgb
    first_planes = next(read_frames(clip, output="planes", end_s=0.01))
    assert first_rgb is not None and first_planes.planes is not None
    reference = _planes_to_rgb_bt709(first_planes.planes, first_planes.full_range)
    # swscale's chroma is bilinear, the reference repeats it: compare on flat-ish pixels.
    difference = np.abs(first_rgb.astype(np.float64) - reference)
    accuracy = f"rgb vs BT.709 formula: median {np.median(difference):.1f}, p99 " + (
        f"{np.percentile(difference, 99):.0f} codes"
    )
    rgb_bytes = first_rgb.nbytes
    plane_bytes = sum(p.nbytes for p in first_planes.planes)
    for output, nbytes in (("rgb", rgb_bytes), ("planes", plane_bytes)):
        for _ in range(2):  # warm the file cache and the decoder; keep the second run
            start = time.perf_counter()
            count = sum(1 for _ in read_frames(clip, output=output))  # type: ignore[arg-type]
            elapsed = time.perf_counter() - start
        floor = copy_floor_ms(nbytes)
        ms = elapsed * 1000 / count
        rows.append(
            Row(
                f"decode 720p h264 -> {output}",
                count,
                ms,
                1000 / ms,
                floor,
                ms / floor,
                accuracy if output == "rgb" else "planes: exact decoder output",
                decoder="software",
            )
        )
    for choice in dict.fromkeys([hwaccel, "none"]):
        with ThreadedVideoReader(clip, output="planes", drop="none", hwaccel=choice) as reader:
            start = time.perf_counter()
            count = sum(1 for _ in reader)
            elapsed = time.perf_counter() - start
            decoder, note = reader.decoder, reader.decoder_note
        ms = elapsed * 1000 / max(count, 1)
        floor = copy_floor_ms(plane_bytes)
        rows.append(
            Row(
                f"threaded decode -> planes (hwaccel={choice})",
                count,
                ms,
                1000 / ms,
                floor,
                ms / floor,
                note[:70],
                decoder=decoder,
            )
        )
    return rows


def source_pictures(clip: Path, frames: int) -> list[NDArray[np.uint8]]:
    """The clip's first ``frames`` RGB frames."""
    from conversion.video_io import read_frames

    pictures = []
    for frame in read_frames(clip):
        assert frame.rgb is not None
        pictures.append(frame.rgb)
        if len(pictures) == frames:
            break
    return pictures


def quilt_of(picture: NDArray[np.uint8], width: int, height: int, columns: int, rows: int):
    """A quilt-sized stand-in: the picture resized into every tile (real content)."""
    tile = cv2.resize(picture, (width // columns, height // rows), interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(np.tile(tile, (rows, columns, 1)))


def panel_of(picture: NDArray[np.uint8], width: int, height: int) -> NDArray[np.uint8]:
    """A panel-sized stand-in: the picture resized to the panel, views' stripes mixed in.

    An interlaced panel image changes view every few subpixels; shifting each colour
    channel by a different column offset gives the encoder that kind of fine detail.
    """
    resized = cv2.resize(picture, (width, height), interpolation=cv2.INTER_AREA)
    mixed = resized.copy()
    for channel, shift in enumerate((0, 3, 6)):
        mixed[:, :, channel] = np.roll(resized[:, :, channel], shift, axis=1)
    return mixed


def _psnr(a: NDArray[np.uint8], b: NDArray[np.uint8]) -> float:
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return float("inf") if mse == 0 else 10 * np.log10(255.0**2 / mse)


def encode_case(
    pictures: Sequence[NDArray[np.uint8]],
    path: Path,
    *,
    codec: str,
    pix_fmt: str,
    crf: int | None,
    preset: str | None,
    fps: float = 25.0,
) -> tuple[float, float, float]:
    """Encode ``pictures``; return (seconds, PSNR of the decoded file, bits per pixel)."""
    from conversion.video_io import VideoWriter, read_frames

    height, width = pictures[0].shape[:2]
    start = time.perf_counter()
    with VideoWriter(
        path,
        width=width,
        height=height,
        fps=fps,
        codec=codec,
        pix_fmt=pix_fmt,
        crf=crf,
        preset=preset,
    ) as writer:
        for picture in pictures:
            writer.write(picture)
    elapsed = time.perf_counter() - start
    scores = [
        _psnr(frame.rgb, picture)  # type: ignore[arg-type]
        for frame, picture in zip(read_frames(path), pictures, strict=False)
    ]
    bits = path.stat().st_size * 8 / (width * height * len(pictures))
    return elapsed, float(np.mean(scores)), bits


def bench_encode(clip: Path, frames: int, folder: Path) -> list[Row]:
    """Every case of :data:`ENCODE_CASES` on ``frames`` frames of the clip."""
    sources = source_pictures(clip, frames)
    qw, qh, columns, rows_ = PORTRAIT_QUILT
    pictures = {
        "quilt": [quilt_of(p, qw, qh, columns, rows_) for p in sources],
        "panel": [panel_of(p, *PORTRAIT_PANEL) for p in sources],
    }
    rows = []
    for label, kind, codec, pix_fmt, crf, preset, suffix in ENCODE_CASES:
        work = pictures[kind]
        path = folder / f"{label.replace(' ', '_')}{suffix}"
        elapsed, psnr, bits = encode_case(
            work, path, codec=codec, pix_fmt=pix_fmt, crf=crf, preset=preset
        )
        floor = copy_floor_ms(work[0].nbytes)
        ms = elapsed * 1000 / len(work)
        rows.append(
            Row(
                f"encode {label}",
                len(work),
                ms,
                1000 / ms,
                floor,
                ms / floor,
                f"PSNR {psnr:.2f} dB, {bits:.3f} bit/px",
                psnr_db=psnr,
                bits_per_pixel=bits,
            )
        )
        path.unlink()
    return rows


def decode_encode_floor(
    path: str | os.PathLike[str],
    quilt_size: tuple[int, int, int, int] = PORTRAIT_QUILT,
    codec: str = "h264",
    *,
    pix_fmt: str = "yuv420p",
    crf: int | None = None,
    preset: str | None = None,
    output: str | os.PathLike[str] | None = None,
    start_s: float | None = None,
    end_s: float | None = None,
) -> dict[str, float]:
    """The decode + encode floor of a video conversion, measured.

    Decodes ``path`` to RGB (:func:`~conversion.video_io.read_frames`) and encodes a
    quilt-sized video of the same frames and timestamps with the same codec settings,
    doing no conversion: each frame is resized into one tile and repeated over the quilt
    (about 1 ms per frame, so that the encoder sees real content, not a flat picture).

    Parameters
    ----------
    path
        The input video.
    quilt_size
        ``(width, height, columns, rows)`` of the quilt, pixels and tiles.
    codec, pix_fmt, crf, preset
        The :class:`~conversion.video_io.VideoWriter` settings the converter uses.
    output
        Where to write the video (default: a temporary file, removed afterwards).
    start_s, end_s
        The span to convert, seconds.

    Returns
    -------
    dict
        ``seconds`` (wall time), ``frames``, ``fps``, ``decode_seconds`` (the decoding
        part, measured in the same run), ``encode_seconds`` (the rest).
    """
    from conversion.video_io import VideoWriter, probe_video, read_frames

    width, height, columns, rows = quilt_size
    info = probe_video(path)
    with tempfile.TemporaryDirectory() as scratch:
        target = Path(output) if output is not None else Path(scratch) / "floor.mp4"
        started = time.perf_counter()
        decode_seconds = 0.0
        count = 0
        frames = read_frames(path, start_s=start_s, end_s=end_s)
        with VideoWriter(
            target,
            width=width,
            height=height,
            fps=info.fps or 25,
            codec=codec,
            pix_fmt=pix_fmt,
            crf=crf,
            preset=preset,
        ) as writer:
            first_pts = None
            while True:
                t0 = time.perf_counter()
                frame = next(frames, None)
                decode_seconds += time.perf_counter() - t0
                if frame is None:
                    break
                first_pts = frame.pts_s if first_pts is None else first_pts
                assert frame.rgb is not None
                writer.write(
                    quilt_of(frame.rgb, width, height, columns, rows), pts_s=frame.pts_s - first_pts
                )
                count += 1
        seconds = time.perf_counter() - started
    return {
        "seconds": seconds,
        "frames": float(count),
        "fps": count / seconds if seconds else 0.0,
        "decode_seconds": decode_seconds,
        "encode_seconds": seconds - decode_seconds,
    }


def draw_chart(rows: Sequence[Row], path: Path, title: str) -> None:
    """Encode speed (ratio to the copy floor, log) against PSNR, one point per case."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(7.5, 4.8), dpi=110)
    for row in rows:
        if row.psnr_db is None:
            continue
        psnr = min(row.psnr_db, 70.0)  # lossless (infinite PSNR) drawn at the top
        marker = "s" if "panel" in row.case else "o"
        axis.scatter(row.ratio, psnr, marker=marker, s=50)
        label = row.case.removeprefix("encode ")
        if row.psnr_db > 70 and "lossless" not in label:
            label += " (lossless)"
        axis.annotate(
            label, (row.ratio, psnr), textcoords="offset points", xytext=(6, 4), fontsize=8
        )
    axis.set_xscale("log")
    axis.set_xlabel("time per frame / copy floor (log; lower is faster)")
    axis.set_ylabel("PSNR of the decoded video, dB (lossless drawn at 70)")
    axis.set_title(title, fontsize=9)
    axis.grid(True, alpha=0.3)
    figure.tight_layout()
    temporary = path.with_name(f".{path.stem}.tmp-{os.getpid()}{path.suffix}")
    figure.savefig(temporary)
    plt.close(figure)
    os.replace(temporary, path)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--clip", type=Path, default=DEFAULT_CLIP)
    parser.add_argument("--frames", type=int, default=8, help="frames per encode case")
    parser.add_argument("--hwaccel", default="auto")
    parser.add_argument("--chart", type=Path, default=None)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--skip-encode", action="store_true")
    args = parser.parse_args(argv)
    if not args.clip.is_file():
        print(f"video_io_bench: error: {args.clip}: no such file", file=sys.stderr)
        return 2
    machine = cpu_model()
    load = os.getloadavg()[0]
    print(f"CPU: {machine}, {os.cpu_count()} CPUs, load {load:.2f} at start")
    rows = bench_decode(args.clip, args.hwaccel)
    if not args.skip_encode:
        with tempfile.TemporaryDirectory(dir=REPO / "bench") as folder:
            rows += bench_encode(args.clip, args.frames, Path(folder))
    load_end = os.getloadavg()[0]
    header = f"{'case':48} {'frames':>6} {'ms/frame':>9} {'fps':>7} {'floor ms':>9} {'ratio':>8}"
    print(header + "  accuracy / decoder")
    for row in rows:
        extra = row.accuracy + (f"  [{row.decoder}]" if row.decoder else "")
        print(
            f"{row.case:48} {row.frames:6d} {row.ms_per_frame:9.2f} {row.fps:7.2f} "
            f"{row.floor_ms:9.3f} {row.ratio:8.0f}  {extra}"
        )
    print(f"load {load_end:.2f} at end")
    if args.chart is not None:
        draw_chart(rows, args.chart, f"Video encode, {machine}, load {load:.1f}-{load_end:.1f}")
    if args.json is not None:
        payload = {"cpu": machine, "load": [load, load_end], "rows": [asdict(r) for r in rows]}
        args.json.write_text(json.dumps(payload, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
