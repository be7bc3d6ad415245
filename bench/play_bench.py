"""Playback benchmark: ``lfd play``'s frame loop at Looking Glass Portrait size, speed and accuracy.

::

    python -m bench.play_bench [--seconds 5] [--clip ../shared/data/video/bigbuckbunny.mp4]
                               [--frames 48] [--chart docs/playback_fps.png] [--json OUT.json]
                               [--skip-hevc] [--skip-rgbd]

Starts its own Xvfb (1536x2048, Mesa's llvmpipe) when ``DISPLAY`` is unset; with a display
it uses the monitor of the Portrait's size (``--display``). Measures and prints; never a test.

What it measures, all in one window at 1536x2048 (the Portrait panel):

- **Floor**: llvmpipe's plain blit of a panel-size frame, the least a presentation costs
  here: ``redraw`` (blit of the uploaded frame + swap, nothing uploaded) and ``present``
  (upload + blit + swap of an RGBX frame, as the player's CPU path uploads it; and of RGB,
  which Mesa converts texel by texel). Median ms over 40 frames, and core ms (this process
  and its Xvfb).
- **Still quilt**: a 3360x3360 8x6 quilt (the Portrait preset) presented 40 times by the
  player: the GPU interlacer's draw + swap (nothing uploaded), against the blit floor
  (issue 9's target: within 2x).
- **Playback**: a Portrait quilt video (3360x3360, 8x6 views, the shared Big Buck Bunny
  frames resized into every tile, 30 fps, H.264 and HEVC yuv420p, made here with PyAV
  through :class:`conversion.video_io.VideoWriter`) and an RGB-D video (colour 420x560 from
  the same frames beside a moving depth blob) played for ``--seconds`` each (looping) with
  the GPU interlacer (nearest, linear) and ``--cpu`` (numba): achieved fps, frames dropped,
  frame-time p50 and p99, the decoder. Target (issue 9): >= 30 fps under llvmpipe on the
  faster CPU model.
- **The CPU path's parts** for the H.264 quilt video: decoding alone (``decode``), the
  numba interlace of one frame's planes (:func:`conversion.interlace.fast_yuv.interlace_yuv_fast`)
  and upload + blit + swap; the bound they set on 2 cores (the largest part, or their sum
  over the cores). ``auto`` is what ``lfd play`` picks (the CPU under llvmpipe).
- **Accuracy** of each interlacer setting: the share of subpixels of the presented panel
  image (read back from the framebuffer) that differ from the float64 reference
  interlacer on the still quilt, and the largest difference in code values.

Speeds are also given as ratios to the blit floor measured in the same run, with the CPU
model (``/proc/cpuinfo``) named; machines of this kind differ up to 3x.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from bench.video_io_bench import DEFAULT_CLIP, PORTRAIT_PANEL, cpu_model, quilt_of, source_pictures
from bench.xdisplay import x_display

REPO = Path(__file__).resolve().parents[1]
DEFAULT_CHART = REPO / "docs" / "playback_fps.png"
#: Rate of the videos made here, frames per second (the target is 30 fps).
VIDEO_FPS = 30
#: Frames measured for the floor and the still quilt.
STILL_FRAMES = 40


@dataclass
class Case:
    """One measured configuration."""

    name: str
    interlacer: str
    filter: str
    decoder: str
    fps: float
    frames_presented: int
    frames_dropped: int
    frame_ms_p50: float
    frame_ms_p99: float
    ratio_to_floor: float
    error_share: float | None = None
    error_max: int | None = None
    cpu_ms_per_frame: float | None = None
    cores_busy: float | None = None
    decoding: str = "skip non-ref when behind"
    frames_decoded: int | None = None
    frames_skipped: int | None = None


# --------------------------------------------------------------------------- media


def make_quilt_video(path: Path, pictures: list[NDArray[np.uint8]], codec: str) -> Path:
    """A 3360x3360 8x6 Portrait quilt video of the pictures (every tile the picture)."""
    from conversion.video_io import VideoWriter

    with VideoWriter(
        path, width=3360, height=3360, fps=VIDEO_FPS, codec=codec, crf=20, preset="veryfast"
    ) as writer:
        for picture in pictures:
            writer.write(quilt_of(picture, 3360, 3360, 8, 6))
    return path


def rgbd_picture(picture: NDArray[np.uint8], index: int) -> NDArray[np.uint8]:
    """Colour 420x560 (a Portrait tile) beside a grey depth: a near blob moving on a ramp."""
    import cv2

    colour = cv2.resize(picture, (420, 560), interpolation=cv2.INTER_AREA)
    ys, xs = np.mgrid[0:560, 0:420].astype(np.float32)
    centre_x = 210 + 120 * np.sin(index / 8.0)
    blob = np.exp(-((xs - centre_x) ** 2 + (ys - 280) ** 2) / (2 * 70.0**2))
    depth = np.clip(60 + 60 * ys / 560 + 135 * blob, 0, 255).astype(np.uint8)
    return np.concatenate([colour, np.repeat(depth[:, :, None], 3, axis=2)], axis=1)


def make_rgbd_video(path: Path, pictures: list[NDArray[np.uint8]]) -> Path:
    from conversion.video_io import VideoWriter

    with VideoWriter(
        path, width=840, height=560, fps=VIDEO_FPS, codec="h264", crf=18, preset="veryfast"
    ) as writer:
        for index, picture in enumerate(pictures):
            writer.write(rgbd_picture(picture, index))
    return path


# --------------------------------------------------------------------------- measuring


def cpu_s() -> float:
    """CPU seconds used so far by this process (every thread: the decoder's, FFmpeg's, numba's,
    llvmpipe's) and by the Xvfb this benchmark started (the X server's side of each swap).

    Core time, unlike wall time, hardly changes when other jobs share the machine: it is what
    says whether the 2 cores can do a frame's work within 33 ms.
    """
    import psutil

    times = os.times()
    total = times.user + times.system
    for child in psutil.Process().children():
        with contextlib.suppress(psutil.Error):
            if child.name() == "Xvfb":
                used = child.cpu_times()
                total += used.user + used.system
    return total


def timed_ms(step, count: int) -> tuple[float, float]:  # type: ignore[no-untyped-def]
    """``(wall_ms, cpu_ms)``: the median wall time of a step and its mean core time."""
    times = []
    for index in range(count):
        if index == 2:  # the first draws compile llvmpipe's shaders
            cpu_start = cpu_s()
        start = time.perf_counter()
        step()
        times.append((time.perf_counter() - start) * 1000.0)
    return float(np.median(times[2:])), (cpu_s() - cpu_start) * 1000.0 / (count - 2)


def blit_floor(window, frame: NDArray[np.uint8]) -> dict[str, float]:  # type: ignore[no-untyped-def]
    """Blit + swap (``redraw``) and upload + blit + swap (``present``) of a panel frame:
    wall ms (median) and core ms (mean, this process and Xvfb)."""
    from lfd.output.window import BlitPass

    window.set_pass(BlitPass())
    window.present(frame)
    redraw, redraw_cpu = timed_ms(window.redraw, STILL_FRAMES)
    # The player's CPU path uploads RGBX (a plain copy for Mesa); RGB is converted per texel.
    rgbx = np.full((*frame.shape[:2], 4), 255, np.uint8)
    rgbx[:, :, :3] = frame
    present, present_cpu = timed_ms(lambda: window.present(rgbx), STILL_FRAMES)
    present_rgb, _ = timed_ms(lambda: window.present(frame), STILL_FRAMES)
    return {
        "redraw_ms": round(redraw, 2),
        "present_ms": round(present, 2),
        "present_rgb_ms": round(present_rgb, 2),
        "redraw_cpu_ms": round(redraw_cpu, 2),
        "present_cpu_ms": round(present_cpu, 2),
    }


def decode_ms(path: Path) -> dict[str, float]:
    """Decoding the whole file alone (no display), to planes and to RGB: the median wall ms
    per frame and the mean core ms per frame (FFmpeg's threads included)."""
    from conversion.video_io import read_frames

    result = {}
    for output in ("planes", "rgb"):
        times, last, count = [], time.perf_counter(), 0
        cpu_start = cpu_s()
        for _ in read_frames(path, output=output):  # type: ignore[arg-type]
            now = time.perf_counter()
            times.append((now - last) * 1000.0)
            last = now
            count += 1
        result[output] = round(float(np.median(times[1:])), 2)
        result[f"{output}_cpu"] = round((cpu_s() - cpu_start) * 1000.0 / max(count, 1), 2)
    return result


def yuv_interlace_ms(path: Path, profile) -> tuple[float, float]:  # type: ignore[no-untyped-def]
    """The CPU path's interlace of one decoded frame's planes (numba, nearest): wall, core ms."""
    from conversion.interlace.fast_yuv import interlace_yuv_fast
    from conversion.quilt import QuiltLayout
    from conversion.video_io import read_frames
    from lfd.profiles import render_parameters

    params = render_parameters(profile)
    layout = QuiltLayout(8, 6, 3360, 3360, 0.75)
    frame = next(iter(read_frames(path, output="planes")))
    out = np.empty((params.height, params.width, 3), np.uint8)
    matrix, colour_range = frame.matrix, "pc" if frame.full_range else "tv"

    def step() -> None:
        interlace_yuv_fast(
            *frame.planes, params, layout, matrix=matrix, range=colour_range, out=out
        )

    return timed_ms(step, 12)


#: The decoder settings measured on each quilt video (decoding alone, no display): name ->
#: (thread type, thread count or 0 for FFmpeg's choice, AVOptions, skip_frame).
DECODER_SETTINGS: dict[str, tuple[str, int, dict[str, str], str]] = {
    # FFmpeg's own choice: frame threads, one more than the cores (3 on 2 cores).
    "default (auto threads)": ("AUTO", 0, {}, "DEFAULT"),
    "frame threads 1": ("FRAME", 1, {}, "DEFAULT"),
    "frame threads 2": ("FRAME", 2, {}, "DEFAULT"),
    "slice threads 2": ("SLICE", 2, {}, "DEFAULT"),
    "skip_loop_filter noref": ("AUTO", 0, {"skip_loop_filter": "noref"}, "DEFAULT"),
    "skip_loop_filter all (--fast-decode)": ("AUTO", 0, {"skip_loop_filter": "all"}, "DEFAULT"),
    "skip_frame nonref (behind)": ("AUTO", 0, {}, "NONREF"),
}
#: Rounds of the decoder settings, interleaved; each setting's minimum is kept.
DECODER_ROUNDS = 2
#: Frames of each quilt video the decoder settings decode (from the first; the benchmark's
#: five minutes on a quiet 2-core machine hold no more).
DECODER_FRAMES = 24


def _open_decoder(path: Path, setting: tuple[str, int, dict[str, str], str]):  # type: ignore[no-untyped-def]
    import av

    thread_type, threads, options, skip_frame = setting
    container = av.open(str(path))
    stream = container.streams.video[0]
    stream.thread_type = thread_type
    stream.codec_context.thread_count = threads
    if options:
        stream.codec_context.options = dict(options)
    stream.codec_context.skip_frame = skip_frame
    return container, stream


def _panel_of(frame, params, layout, out: NDArray[np.uint8]) -> NDArray[np.uint8]:  # type: ignore[no-untyped-def]
    """The panel image the CPU path shows for a decoded 4:2:0 quilt frame."""
    from conversion.interlace.fast_yuv import interlace_yuv_fast

    planes = [
        np.frombuffer(plane, np.uint8).reshape(-1, plane.line_size) for plane in frame.planes[:3]
    ]
    height, width = frame.height, frame.width
    y = planes[0][:height, :width]
    u, v = (plane[: (height + 1) // 2, : (width + 1) // 2] for plane in planes[1:])
    return interlace_yuv_fast(y, u, v, params, layout, out=out)


def psnr_db(a: NDArray[np.uint8], b: NDArray[np.uint8]) -> float:
    """Peak signal-to-noise ratio of ``a`` against ``b``, dB (8-bit peak; 99 if equal)."""
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return 99.0 if mse == 0 else 10.0 * float(np.log10(255.0**2 / mse))


def decoder_settings(path: Path, profile) -> dict[str, dict[str, float]]:  # type: ignore[no-untyped-def]
    """Each :data:`DECODER_SETTINGS` entry decoding the whole file alone: core ms per frame of
    the file (this process, FFmpeg's threads included; min over :data:`DECODER_ROUNDS`
    interleaved rounds), wall ms per frame, frames out; and for settings that change the
    pictures, the PSNR of the interlaced panel image (the CPU path's nearest interlace,
    what the panel shows) against the default decoding's, mean and worst frame."""
    from conversion.quilt import QuiltLayout
    from lfd.profiles import render_parameters

    rows: dict[str, dict[str, float]] = {name: {} for name in DECODER_SETTINGS}
    for _ in range(DECODER_ROUNDS):
        for name, setting in DECODER_SETTINGS.items():
            container, stream = _open_decoder(path, setting)
            with container:
                cpu_start, wall_start = time.process_time(), time.perf_counter()
                packets = out = 0
                flushed = False
                for packet in container.demux(stream):
                    if packets == DECODER_FRAMES:
                        break
                    packets += bool(packet.size)
                    out += len(packet.decode())
                    flushed = not packet.size  # the demuxer's last, empty packet flushes
                if not flushed:  # the frames still inside the decoder
                    out += len(stream.decode(None))
                cpu, wall = time.process_time() - cpu_start, time.perf_counter() - wall_start
            row = rows[name]
            if not row or cpu * 1000.0 / packets < row["cpu_ms_per_file_frame"]:
                row.update(
                    cpu_ms_per_file_frame=round(cpu * 1000.0 / packets, 2),
                    cpu_ms_per_decoded_frame=round(cpu * 1000.0 / max(out, 1), 2),
                    wall_ms_per_file_frame=round(wall * 1000.0 / packets, 2),
                    frames_out=out,
                    frames_in_file=packets,
                )
    params = render_parameters(profile)
    layout = QuiltLayout(8, 6, 3360, 3360, 0.75)
    shape = (params.height, params.width, 3)
    for name, setting in DECODER_SETTINGS.items():
        if not setting[2]:
            continue  # threads and skip_frame change no picture
        scores = []
        reference, candidate = _open_decoder(path, DECODER_SETTINGS["default (auto threads)"])
        tested, stream = _open_decoder(path, setting)
        with reference, tested:
            expected_panel, got_panel = np.empty(shape, np.uint8), np.empty(shape, np.uint8)
            pairs = zip(reference.decode(candidate), tested.decode(stream), strict=True)
            for _, (expected, got) in zip(range(DECODER_FRAMES), pairs, strict=False):
                scores.append(
                    psnr_db(
                        _panel_of(got, params, layout, got_panel),
                        _panel_of(expected, params, layout, expected_panel),
                    )
                )
        rows[name]["panel_psnr_db_mean"] = round(float(np.mean(scores)), 2)
        rows[name]["panel_psnr_db_min"] = round(float(np.min(scores)), 2)
    return rows


def yuv_interlace_threads(path: Path, profile) -> dict[str, dict[str, float]]:  # type: ignore[no-untyped-def]
    """The planes' interlace on 1 thread and on every core, interleaved rounds: median wall
    ms and least core ms of a frame each (how well the kernel's row split uses the cores)."""
    import numba

    from conversion.interlace.fast_yuv import interlace_yuv_fast
    from conversion.quilt import QuiltLayout
    from conversion.video_io import read_frames
    from lfd.profiles import render_parameters

    params = render_parameters(profile)
    layout = QuiltLayout(8, 6, 3360, 3360, 0.75)
    frame = next(iter(read_frames(path, output="planes")))
    out = np.empty((params.height, params.width, 3), np.uint8)
    counts = sorted({1, numba.config.NUMBA_NUM_THREADS})
    walls: dict[int, list[float]] = {count: [] for count in counts}
    cores: dict[int, list[float]] = {count: [] for count in counts}
    previous = numba.get_num_threads()
    try:
        for _ in range(6):
            for count in counts:
                numba.set_num_threads(count)
                cpu_start, wall_start = time.process_time(), time.perf_counter()
                interlace_yuv_fast(*frame.planes, params, layout, out=out)  # type: ignore[misc]
                walls[count].append((time.perf_counter() - wall_start) * 1000.0)
                cores[count].append((time.process_time() - cpu_start) * 1000.0)
    finally:
        numba.set_num_threads(previous)
    return {
        f"{count} threads": {
            "wall_ms_p50": round(float(np.median(walls[count][1:])), 2),
            "core_ms_min": round(min(cores[count][1:]), 2),
        }
        for count in counts
    }


def interlace_error(captured: NDArray[np.uint8], expected: NDArray[np.uint8]) -> tuple[float, int]:
    """Share of subpixels that differ, and the largest difference in code values."""
    difference = np.abs(captured.astype(np.int16) - expected.astype(np.int16))
    return float(np.count_nonzero(difference)) / difference.size, int(difference.max())


def play_case(  # type: ignore[no-untyped-def]
    window, profile, source_path: Path, *, interlacer: str, filter: str, seconds: float, **options
):
    from lfd.playback import Player, open_media

    # A short play first: the file's decoder choice, the interlace plan and the kernels are
    # then cached, as they are from the second item or loop of a real show on.
    warm = Player(window, profile, interlacer=interlacer, filter=filter, **options)  # type: ignore[arg-type]
    warm.play(open_media(source_path, panel_size=PORTRAIT_PANEL), frames=2)
    warm.release()
    player = Player(window, profile, interlacer=interlacer, filter=filter, **options)  # type: ignore[arg-type]
    source = open_media(source_path, panel_size=PORTRAIT_PANEL)
    first: list[tuple[float, float, int]] = []

    def tick() -> None:  # core time and frames from the first presentation on
        if not first:
            first.append((cpu_s(), time.perf_counter(), player.stats.frames_presented))

    result = player.play(source, seconds=seconds, loop=True, on_tick=tick)
    cpu_used, wall = cpu_s() - first[0][0], time.perf_counter() - first[0][1]
    frames = max(player.stats.frames_presented - first[0][2], 1)
    player.release()
    usage = {
        "cpu_ms_per_frame": round(cpu_used * 1000.0 / frames, 1),
        "cores_busy": round(cpu_used / wall, 2),
    }
    return player.stats, result, usage


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="playback per case, s")
    parser.add_argument("--clip", type=Path, default=DEFAULT_CLIP)
    parser.add_argument("--frames", type=int, default=48, help="frames per video made")
    parser.add_argument("--chart", type=Path, default=DEFAULT_CHART)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--display", default="auto", help="monitor (with a DISPLAY)")
    parser.add_argument("--skip-hevc", action="store_true")
    parser.add_argument("--skip-rgbd", action="store_true")
    args = parser.parse_args(argv)

    import av

    from conversion.interlace.reference import interlace_reference
    from conversion.quilt import QuiltLayout
    from lfd.profiles import render_parameters, resolve_profile

    profile = resolve_profile("lkg-portrait")
    params = render_parameters(profile)
    with tempfile.TemporaryDirectory(prefix="lfd-play-bench-") as folder_name:
        folder = Path(folder_name)
        started = time.perf_counter()
        pictures = source_pictures(args.clip, args.frames)
        videos = {"quilt h264": make_quilt_video(folder / "h264_qs8x6a0.75.mp4", pictures, "h264")}
        if not args.skip_hevc and "libx265" in av.codecs_available:
            videos["quilt hevc"] = make_quilt_video(
                folder / "hevc_qs8x6a0.75.mp4", pictures, "hevc"
            )
        if not args.skip_rgbd:
            videos["rgbd h264"] = make_rgbd_video(folder / "rgbd.mp4", pictures)
        still = quilt_of(pictures[len(pictures) // 2], 3360, 3360, 8, 6)
        still_path = folder / "still_qs8x6a0.75.png"
        from conversion.imageio import write_image

        write_image(still_path, still)
        print(f"media made in {time.perf_counter() - started:.1f} s", file=sys.stderr)
        decoding = {name: decode_ms(path) for name, path in videos.items()}
        decoders = {
            name: decoder_settings(path, profile)
            for name, path in videos.items()
            if name.startswith("quilt")
        }
        print(
            f"decoder settings measured at {time.perf_counter() - started:.1f} s", file=sys.stderr
        )
        yuv_ms, yuv_cpu_ms = yuv_interlace_ms(videos["quilt h264"], profile)
        yuv_threads = yuv_interlace_threads(videos["quilt h264"], profile)
        reference = interlace_reference(still, params, QuiltLayout(8, 6, 3360, 3360, 0.75))
        reference_linear = interlace_reference(
            still, params, QuiltLayout(8, 6, 3360, 3360, 0.75), filter="linear"
        )
        with x_display(*PORTRAIT_PANEL):
            report = run_cases(args, profile, videos, still_path, reference, reference_linear)
        report["decode_ms_per_frame"] = decoding
        report["decoder_settings"] = decoders
        report["yuv_interlace_threads"] = yuv_threads
        report["cpu_path_bound"] = cpu_path_bound(
            report, decoding["quilt h264"], yuv_ms, yuv_cpu_ms, decoders["quilt h264"]
        )
    print_report(report)
    if args.json is not None:
        args.json.write_text(json.dumps(report, indent=2) + "\n")
    if args.chart is not None:
        draw_chart(report, args.chart)
        print(f"chart: {args.chart}")
    return 0


def run_cases(args, profile, videos, still_path, reference, reference_linear) -> dict:  # type: ignore[no-untyped-def]
    from lfd.output.screens import list_monitors, select_monitor
    from lfd.output.window import PanelWindow
    from lfd.playback import Player, open_media

    monitor = select_monitor(list_monitors(), args.display, image_size=PORTRAIT_PANEL)
    # (interlacer, filter, decoding, Player options): the default, then each decoding choice
    # of this session on the path lfd play picks here (auto: the CPU under llvmpipe).
    settings: list[tuple[str, str, str, dict[str, bool]]] = [
        ("auto", "nearest", "skip non-ref when behind", {}),
        ("auto", "nearest", "every frame", {"skip_nonref": False}),
        ("auto", "nearest", "--fast-decode", {"fast_decode": True}),
        ("gpu", "nearest", "skip non-ref when behind", {}),
        ("gpu", "linear", "skip non-ref when behind", {}),
    ]
    still_settings = [("gpu", "nearest"), ("gpu", "linear"), ("cpu", "nearest"), ("cpu", "linear")]
    cases: list[Case] = []
    with PanelWindow(monitor, title="lfd play bench") as window:
        info = window.gl_info
        renderer = f"{info.renderer} (OpenGL {info.version})" if info else "unknown"
        floor = blit_floor(window, reference)
        redraw_ms = floor["redraw_ms"]
        errors: dict[tuple[str, str], tuple[float, int]] = {}
        still_ms: dict[tuple[str, str], float] = {}
        for interlacer, filter_name in still_settings:
            player = Player(window, profile, interlacer=interlacer, filter=filter_name)  # type: ignore[arg-type]
            player.play(open_media(still_path, panel_size=PORTRAIT_PANEL), frames=STILL_FRAMES)
            still_ms[interlacer, filter_name] = player.stats.frame_ms_p50
            expected = reference if filter_name == "nearest" else reference_linear
            errors[interlacer, filter_name] = interlace_error(player.capture(), expected)
            player.release()
        for name, path in videos.items():
            for interlacer, filter_name, decoding, options in settings:
                if name.startswith("rgbd") and (filter_name == "linear" or options):
                    continue
                stats, result, usage = play_case(
                    window,
                    profile,
                    path,
                    interlacer=interlacer,
                    filter=filter_name,
                    seconds=args.seconds,
                    **options,
                )
                share, largest = errors[stats.interlacer, filter_name]
                cases.append(
                    Case(
                        name=name,
                        interlacer=stats.interlacer + (" (auto)" if interlacer == "auto" else ""),
                        filter=filter_name,
                        decoder=stats.decoder,
                        fps=round(stats.fps, 2),
                        frames_presented=stats.frames_presented,
                        frames_dropped=stats.frames_dropped,
                        frame_ms_p50=round(stats.frame_ms_p50, 2),
                        frame_ms_p99=round(stats.frame_ms_p99, 2),
                        ratio_to_floor=round(stats.frame_ms_p50 / redraw_ms, 2),
                        error_share=share,
                        error_max=largest,
                        **usage,
                        decoding=decoding,
                        frames_decoded=result.frames_decoded,
                        frames_skipped=result.frames_skipped,
                    )
                )
                print(f"  {cases[-1]}", file=sys.stderr)
    with open("/proc/loadavg", encoding="ascii") as load:
        load_average = float(load.read().split()[0])
    return {
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "load_average_1min": load_average,
        "date": time.strftime("%Y-%m-%d"),
        "renderer": renderer,
        "seconds_per_case": args.seconds,
        "floor": floor,
        "still_quilt": {
            f"{interlacer} {filter_name}": {
                "frame_ms_p50": round(still_ms[interlacer, filter_name], 2),
                "ratio_to_blit": round(still_ms[interlacer, filter_name] / redraw_ms, 2),
                "error_share": errors[interlacer, filter_name][0],
                "error_max": errors[interlacer, filter_name][1],
            }
            for interlacer, filter_name in still_settings
        },
        "cases": [asdict(case) for case in cases],
    }


def cpu_path_bound(
    report: dict,  # type: ignore[type-arg]
    decoding: dict[str, float],
    interlace_ms: float,
    interlace_cpu_ms: float,
    settings: dict[str, dict[str, float]] | None = None,
) -> dict[str, float]:
    """What the cores allow the CPU path of the H.264 quilt video, from its measured parts.

    Per frame: decoding (its own thread), the numba interlace of the planes and upload +
    blit + swap (llvmpipe and the X server). They overlap across threads, so a frame takes
    at least the largest part and at least the parts' core time spread over the cores; the
    core-time bound is the one that does not move when other jobs share the machine.
    """
    floor = report["floor"]
    cores = report["cores"] or 1
    wall = decoding["planes"] + interlace_ms + floor["present_ms"]
    core = decoding["planes_cpu"] + interlace_cpu_ms + floor["present_cpu_ms"]
    bound = max(decoding["planes"], interlace_ms + floor["present_ms"], core / cores)
    result = {
        "decode_ms": decoding["planes"],
        "decode_cpu_ms": decoding["planes_cpu"],
        "interlace_ms": round(interlace_ms, 2),
        "interlace_cpu_ms": round(interlace_cpu_ms, 2),
        "present_ms": floor["present_ms"],
        "present_cpu_ms": floor["present_cpu_ms"],
        "sum_ms": round(wall, 2),
        "sum_cpu_ms": round(core, 2),
        "bound_ms": round(bound, 2),
        "bound_fps": round(1000.0 / bound, 1),
        "core_bound_fps": round(1000.0 * cores / core, 1),
        "decode_only_fps": round(1000.0 / decoding["planes"], 1),
        "blit_swap_fps": round(1000.0 / floor["redraw_ms"], 1),
        "upload_blit_swap_fps": round(1000.0 / floor["present_ms"], 1),
    }
    if settings:
        # Core ms a shown frame costs when every decoded frame is shown: the decoding of
        # that frame (a reference frame when the decoder skips the others: those are the
        # costly ones) plus its interlace and presentation. Same-run decoder figures.
        rest = interlace_cpu_ms + floor["present_cpu_ms"]
        for key, name in (
            ("every_frame", "default (auto threads)"),
            ("skipping_nonref", "skip_frame nonref (behind)"),
            ("fast_decode", "skip_loop_filter all (--fast-decode)"),
        ):
            per_frame = settings[name]["cpu_ms_per_decoded_frame"]
            result[f"core_ms_per_shown_frame_{key}"] = round(per_frame + rest, 1)
            result[f"core_bound_fps_{key}"] = round(1000.0 * cores / (per_frame + rest), 1)
    return result


def print_report(report: dict) -> None:  # type: ignore[type-arg]
    print(f"CPU: {report['cpu']}, {report['cores']} cores; renderer {report['renderer']}")
    print(f"date {report['date']}, 1-min load average {report['load_average_1min']:.2f}")
    floor = report["floor"]
    print(
        f"floor (1536x2048 frame): blit + swap {floor['redraw_ms']:.2f} ms "
        f"({floor['redraw_cpu_ms']:.2f} core ms), upload + blit + swap "
        f"{floor['present_ms']:.2f} ms ({floor['present_cpu_ms']:.2f} core ms; RGB instead of "
        f"RGBX: {floor['present_rgb_ms']:.2f} ms)"
    )
    for name, times in report.get("decode_ms_per_frame", {}).items():
        print(
            f"decode floor {name}: {times['planes']:.1f} ms/frame to planes "
            f"({times['planes_cpu']:.1f} core ms), {times['rgb']:.1f} ms/frame to RGB "
            f"({times['rgb_cpu']:.1f} core ms; at most {1000 / times['planes']:.1f} fps)"
        )
    bound = report.get("cpu_path_bound")
    if bound:
        print(
            "CPU path of the H.264 quilt video, its parts (wall ms / core ms): decode "
            f"{bound['decode_ms']:.1f} / {bound['decode_cpu_ms']:.1f}, interlace planes "
            f"{bound['interlace_ms']:.1f} / {bound['interlace_cpu_ms']:.1f}, upload + blit + "
            f"swap {bound['present_ms']:.1f} / {bound['present_cpu_ms']:.1f}; sum "
            f"{bound['sum_ms']:.1f} / {bound['sum_cpu_ms']:.1f} ms"
        )
        print(
            f"  bound on {report['cores']} cores: {bound['bound_ms']:.1f} ms a frame "
            f"({bound['bound_fps']:.1f} fps; by core time alone {bound['core_bound_fps']:.1f} "
            f"fps); decode alone {bound['decode_only_fps']:.1f} fps, blit + swap alone "
            f"{bound['blit_swap_fps']:.1f} fps"
        )
    if bound and "core_ms_per_shown_frame_every_frame" in bound:
        print(
            "  core ms a shown frame when every decoded frame is shown: decoding all "
            f"{bound['core_ms_per_shown_frame_every_frame']:.1f} "
            f"({bound['core_bound_fps_every_frame']:.1f} fps on {report['cores']} cores), "
            f"reference frames only (skipping) {bound['core_ms_per_shown_frame_skipping_nonref']:.1f}"
            f" ({bound['core_bound_fps_skipping_nonref']:.1f} fps), --fast-decode "
            f"{bound['core_ms_per_shown_frame_fast_decode']:.1f} "
            f"({bound['core_bound_fps_fast_decode']:.1f} fps)"
        )
    for threads, row in report.get("yuv_interlace_threads", {}).items():
        print(
            f"interlace of the planes on {threads}: {row['wall_ms_p50']:.1f} ms wall (p50), "
            f"{row['core_ms_min']:.1f} core ms (least)"
        )
    for video, rows in report.get("decoder_settings", {}).items():
        print(
            f"decoder settings, {video} (decoding alone; core ms min of {DECODER_ROUNDS} rounds):"
        )
        for name, row in rows.items():
            quality = (
                f"  panel PSNR {row['panel_psnr_db_mean']:.2f} dB mean, "
                f"{row['panel_psnr_db_min']:.2f} worst"
                if "panel_psnr_db_mean" in row
                else ""
            )
            print(
                f"  {name:38} {row['cpu_ms_per_file_frame']:6.1f} core ms a file frame "
                f"({row['cpu_ms_per_decoded_frame']:6.1f} a decoded one, "
                f"{row['frames_out']}/{row['frames_in_file']} out), "
                f"{row['wall_ms_per_file_frame']:6.1f} wall ms{quality}"
            )
    print("still 3360x3360 8x6 quilt, draw + swap (p50), x blit, subpixels != reference:")
    for name, row in report["still_quilt"].items():
        print(
            f"  {name:12} {row['frame_ms_p50']:8.2f} ms  {row['ratio_to_blit']:5.2f}x  "
            f"{100 * row['error_share']:.4f} % (max {row['error_max']})"
        )
    print(
        f"playback, {report['seconds_per_case']:g} s per case (video {VIDEO_FPS} fps; p50/p99 "
        "frame ms; x = p50 / blit floor):"
    )
    for case in report["cases"]:
        print(
            f"  {case['name']:10} {case['interlacer']} {case['filter']:7} "
            f"[{case.get('decoding', '')}] {case['fps']:6.1f} fps "
            f"dropped {case['frames_dropped']:4d} of "
            f"{case['frames_presented'] + case['frames_dropped']:4d}, "
            f"skipped {case.get('frames_skipped') or 0:4d}  "
            f"{case['frame_ms_p50']:7.1f} / {case['frame_ms_p99']:7.1f} ms  "
            f"{case['ratio_to_floor']:5.1f}x  {case['cpu_ms_per_frame']:6.1f} core ms/frame "
            f"({case['cores_busy']:.2f} cores busy)  {case['decoder']}"
        )


def draw_chart(report: dict, path: Path) -> None:  # type: ignore[type-arg]
    """Achieved fps against interlacing error, one point per playback case."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, (axis, decoders) = plt.subplots(
        1, 2, figsize=(13, 5.2), gridspec_kw={"width_ratios": [1.5, 1]}
    )
    markers = {"quilt h264": "o", "quilt hevc": "s", "rgbd h264": "^"}
    colours = {
        "gpu nearest": "tab:blue",
        "gpu linear": "tab:orange",
        "cpu (auto) nearest": "tab:green",
        "cpu nearest": "tab:green",
    }
    for case in report["cases"]:
        setting = f"{case['interlacer']} {case['filter']}"
        error = 100 * (case["error_share"] or 0.0)
        hollow = case.get("decoding") == "every frame"
        colour = colours.get(setting, "black")
        axis.scatter(
            error + (0.004 if case.get("decoding") == "--fast-decode" else 0.0),
            case["fps"],
            marker=markers.get(case["name"], "x"),
            facecolors="none" if hollow else colour,
            edgecolors=colour,
            hatch="///" if case.get("decoding") == "--fast-decode" else None,
            s=60,
            label=f"{case['name']}, {setting}, {case.get('decoding', '')}",
        )
    axis.axhline(30, color="grey", linestyle="--", linewidth=1)
    axis.text(0.002, 30.5, "target 30 fps", color="grey", fontsize=8)
    floor_fps = 1000.0 / report["floor"]["redraw_ms"]
    axis.axhline(floor_fps, color="tab:red", linestyle=":", linewidth=1)
    axis.text(0.002, floor_fps + 0.5, "llvmpipe blit floor", color="tab:red", fontsize=8)
    bound = report.get("cpu_path_bound")
    if bound:
        axis.axhline(bound["bound_fps"], color="tab:green", linestyle=":", linewidth=1)
        axis.text(
            0.04,
            bound["bound_fps"] + 0.5,
            "CPU path's bound from its parts (decode, interlace, present) on 2 cores",
            color="tab:green",
            fontsize=7,
        )
    axis.axvline(0.1, color="grey", linestyle=":", linewidth=1)
    axis.text(0.101, 1, "issue 9 tolerance 0.1 %", color="grey", fontsize=8, rotation=90)
    axis.set_xlim(-0.005, 0.12)
    axis.set_ylim(0, max(35.0, floor_fps + 3))
    axis.set_xlabel("subpixels differing from the float64 reference (still quilt), %")
    axis.set_ylabel("achieved fps (1536x2048 Portrait, Xvfb)")
    axis.set_title(
        f"lfd play under {report['renderer'].split(' (')[0]}: {report['cpu']}, {report['date']}, "
        f"1-min load {report['load_average_1min']:.1f} on {report['cores']} cores",
        fontsize=8,
    )
    axis.legend(fontsize=6, loc="best")
    # Decoding alone: what each decoder setting costs and what it does to the panel image.
    for (video, rows), marker in zip(
        report.get("decoder_settings", {}).items(), "os", strict=False
    ):
        for index, (name, row) in enumerate(rows.items()):
            quality = row.get("panel_psnr_db_mean", 99.0)  # unchanged pictures: 99, as psnr_db
            decoders.scatter(row["cpu_ms_per_file_frame"], quality, marker=marker, s=40)
            decoders.annotate(
                f"{video.split()[-1]}: {name}",
                (row["cpu_ms_per_file_frame"], quality),
                fontsize=6,
                xytext=(3, 3 - 7 * (index % 4)),
                textcoords="offset points",
            )
    decoders.set_xlabel("decoding alone, core ms per frame of the file (FFmpeg threads included)")
    decoders.set_ylabel("panel image PSNR against full decoding, mean dB (99 = identical)")
    decoders.set_title("decoder settings, 3360x3360 quilt videos", fontsize=8)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.tmp.png")
    figure.savefig(temporary, dpi=90)
    os.replace(temporary, path)


if __name__ == "__main__":
    sys.exit(main())
