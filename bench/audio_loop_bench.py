"""Sound and seamless loops in ``lfd play``: the loop-point stall and the A/V offset, measured.

What it does (one command: ``python -m bench.audio_loop_bench``):

1. Makes a 1.0 s clip, 640x360 at 25 fps, from the first second of the shared Big Buck
   Bunny video (H.264, PyAV), with a stereo AAC track: a 1 kHz tone for the first 0.2 s of
   the clip, silence after.
2. Plays it with :class:`lfd.playback.Player` in a loop (``--seconds`` per case) as a panel
   video (blit 1:1) on a 640x360 Xvfb (Mesa llvmpipe), four cases: the loop by seeking
   the open file back (now) or by reopening it (before; the reader's fallback, forced), each
   silent and with sound. Sound goes to a private PulseAudio daemon with a null sink (as
   ``tests/lfd/playback/test_audio.py`` does); ``parec`` records the sink's monitor.
   First the decoder alone (``ThreadedVideoReader``, pulled as fast as it decodes) on that
   clip and on a 2048x2048 one (a quilt-sized decode): the interval at each loop point
   against the median frame interval (the floor), seek against reopen.
3. Prints per player case: the longest frame interval (the loop-point stall), as a ratio to the
   clip's frame interval (40 ms, the floor: a player cannot present faster than the
   content), p50 and p99 frame times, drops; with sound the player's A/V offset (the sound's
   clock minus the frame's pts at each swap: p50 and max over the frames after the first)
   and, from the recording, each tone onset against the swap of the frame it belongs to
   (the first frame of each pass): the first pass, the later passes' mean, the worst.
4. Writes a chart (``--chart``, default ``docs/audio_loop.png``): loop-point stall (speed)
   against A/V offset (accuracy).

CPU model and load are printed: the figures are only comparable within one run.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import subprocess
import tempfile
import threading
import time
from collections.abc import Iterator
from fractions import Fraction
from pathlib import Path

import numpy as np

from bench.video_io_bench import cpu_model
from bench.xdisplay import x_display

SHARED_CLIP = Path(__file__).resolve().parents[2] / "shared" / "data" / "video" / "bigbuckbunny.mp4"
DEFAULT_CHART = Path(__file__).resolve().parents[1] / "docs" / "audio_loop.png"
SIZE = (640, 360)  # real time for the decoder and llvmpipe on 2 shared cores
FPS = 25
CLIP_S = 1.0
TONE_S = 0.2
TONE_HZ = 1000.0
RATE = 48000
SINK = "lfdbench"


def make_clip(path: Path, source: Path) -> Path:
    """The first :data:`CLIP_S` of ``source`` (scaled to :data:`SIZE`) with the tone track."""
    import av

    with av.open(str(source)) as reader, av.open(str(path), "w") as container:
        video = container.add_stream("libx264", rate=FPS)
        video.width, video.height, video.pix_fmt = *SIZE, "yuv420p"
        sound = container.add_stream("aac", rate=44100)
        sound.layout = "stereo"
        for count, frame in enumerate(reader.decode(video=0)):
            if count >= round(CLIP_S * FPS):
                break
            picture = frame.reformat(width=SIZE[0], height=SIZE[1], format="yuv420p")
            picture.pts, picture.time_base = count, Fraction(1, FPS)
            for packet in video.encode(picture):
                container.mux(packet)
        for packet in video.encode():
            container.mux(packet)
        t = np.arange(round(CLIP_S * 44100)) / 44100
        wave = np.where(t < TONE_S, 0.5 * np.sin(2 * np.pi * TONE_HZ * t), 0).astype(np.float32)
        for start in range(0, len(wave), 1024):
            block = np.ascontiguousarray(np.stack([wave[start : start + 1024]] * 2))
            samples = av.AudioFrame.from_ndarray(block, format="fltp", layout="stereo")
            samples.sample_rate, samples.time_base, samples.pts = 44100, Fraction(1, 44100), start
            for packet in sound.encode(samples):
                container.mux(packet)
        for packet in sound.encode():
            container.mux(packet)
    return path


@contextlib.contextmanager
def pulse_server(folder: Path) -> Iterator[dict[str, str] | None]:
    """A private PulseAudio with a null sink (None when pulseaudio/parec are missing)."""
    if shutil.which("pulseaudio") is None or shutil.which("parec") is None:
        yield None
        return
    runtime = folder / "pulse"
    runtime.mkdir(mode=0o700)
    socket = runtime / "native"
    env = {
        "XDG_RUNTIME_DIR": str(runtime),
        "PULSE_RUNTIME_PATH": str(runtime),
        "PULSE_STATE_PATH": str(runtime),
        "PULSE_SERVER": f"unix:{socket}",
        "PULSE_SINK": SINK,
    }
    process = subprocess.Popen(
        [
            "pulseaudio",
            "--daemonize=no",
            "--exit-idle-time=-1",
            "--use-pid-file=false",
            "-n",
            "-L",
            f"module-null-sink sink_name={SINK} rate={RATE} channels=2",
            "-L",
            f"module-native-protocol-unix socket={socket} auth-anonymous=1",
            "--log-level=error",
        ],
        env={**os.environ, **env, "HOME": str(folder)},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 15
        while not socket.exists() and time.monotonic() < deadline and process.poll() is None:
            time.sleep(0.05)
        if not socket.exists():
            yield None
            return
        saved = {key: os.environ.get(key) for key in env}
        os.environ.update(env)
        try:
            yield env
        finally:
            for key, value in saved.items():
                if value is None:
                    os.environ.pop(key, None)
                else:
                    os.environ[key] = value
    finally:
        process.terminate()
        with contextlib.suppress(subprocess.TimeoutExpired):
            process.wait(5)


class Recorder:
    """``parec`` of the sink's monitor; sample n was played at ``start + n / RATE``."""

    def __init__(self) -> None:
        self.process = subprocess.Popen(
            [
                "parec",
                f"--device={SINK}.monitor",
                "--format=s16le",
                f"--rate={RATE}",
                "--channels=2",
                "--raw",
                "--latency-msec=5",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
        )
        self.chunks: list[bytes] = []
        self.arrivals: list[tuple[int, float]] = []
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()
        while not self.arrivals:
            time.sleep(0.01)

    def _read(self) -> None:
        total = 0
        assert self.process.stdout is not None
        while block := self.process.stdout.read1(4096):  # type: ignore[attr-defined]
            self.chunks.append(block)
            total += len(block)
            self.arrivals.append((total // 4, time.monotonic()))

    def onsets(self) -> list[float]:
        """Monotonic times at which each tone burst started in the recording."""
        time.sleep(0.2)
        self.process.terminate()
        self.process.wait(5)
        self.thread.join(5)
        self.process.stdout.close()  # type: ignore[union-attr]
        start = min(when - frames / RATE for frames, when in self.arrivals)
        left = np.frombuffer(b"".join(self.chunks), np.int16).reshape(-1, 2)[:, 0]
        loud = np.flatnonzero(np.abs(left.astype(np.int32)) > 1600)
        if not len(loud):
            return []
        firsts = np.r_[loud[0], loud[np.flatnonzero(np.diff(loud) > RATE // 20) + 1]]
        return [start + first / RATE for first in firsts.tolist()]


def play_case(monitor, profile, clip: Path, *, rewind: bool, audio: bool, seconds: float) -> dict:  # type: ignore[no-untyped-def]
    import conversion.video_io as video_io
    from lfd.output.window import PanelWindow
    from lfd.playback import Player, open_media

    real_rewind = video_io._rewind
    if not rewind:  # the reader's fallback: reopen the file at each pass (the old behaviour)
        video_io._rewind = lambda container, stream: False  # type: ignore[assignment]
    recorder = Recorder() if audio else None
    try:
        with PanelWindow(monitor, title="lfd audio bench") as window:
            player = Player(window, profile, interlacer="cpu", audio=audio)
            # Instrumentation: when each frame was swapped (monotonic, the recording's clock).
            swapped: list[float] = []
            count_presented = player.stats.presented

            def presented(now: float | None = None) -> None:
                swapped.append(time.monotonic())
                count_presented(now)

            player.stats.presented = presented  # type: ignore[method-assign]
            source = open_media(clip, panel_size=SIZE)
            result = player.play(source, seconds=seconds, loop=True)
            ended = time.monotonic()
            player.release()
    finally:
        video_io._rewind = real_rewind
    first_frame_at = ended - result.shown_s
    stats = player.stats
    row = {
        "loop": "seek" if rewind else "reopen",
        "audio": stats.audio if audio else "off",
        "frames_presented": stats.frames_presented,
        "frames_dropped": stats.frames_dropped,
        "frame_ms_p50": round(stats.frame_ms_p50, 1),
        "frame_ms_p99": round(stats.frame_ms_p99, 1),
        "frame_ms_max": round(stats.frame_ms_max, 1),
        "stall_ratio": round(stats.frame_ms_max / (1000 / FPS), 2),
        "notes": player.notes,
    }
    if recorder is not None:
        offsets = np.asarray(list(stats._av_offsets_ms)[1:])
        onsets = recorder.onsets()
        # Tone onset n belongs to frame n x (frames per pass); with no frame dropped the k-th
        # swap showed the frame of pts k / FPS. Positive: the sound came after its picture.
        per_pass = round(CLIP_S * FPS)
        errors = []
        if stats.frames_dropped == 0:
            for onset in onsets:
                frame = per_pass * round((onset - first_frame_at) / CLIP_S)
                if frame < len(swapped):
                    errors.append((onset - swapped[frame]) * 1000)
        row.update(
            {
                "av_offset_ms_p50": round(float(np.median(offsets)), 1) if len(offsets) else None,
                "av_offset_ms_max": round(float(np.abs(offsets).max()), 1)
                if len(offsets)
                else None,
                "passes_heard": len(onsets),
                "onset_error_ms_first": round(errors[0], 1) if errors else None,
                "onset_error_ms_later_mean": round(float(np.mean(errors[1:])), 1)
                if len(errors) > 1
                else None,
                "onset_error_ms_mean": round(float(np.mean(errors)), 1) if errors else None,
                "onset_error_ms_worst": round(float(np.abs(errors).max()), 1) if errors else None,
            }
        )
    return row


def make_big_clip(path: Path, side: int = 2048) -> Path:
    """A 1.0 s H.264 clip of ``side`` x ``side`` (moving 8 px blocks): a quilt-sized decode."""
    import av

    rng = np.random.default_rng(1)
    blocks = rng.integers(0, 256, (side // 8, side // 8, 3), dtype=np.uint8)
    base = blocks.repeat(8, 0).repeat(8, 1)
    with av.open(str(path), "w") as container:
        video = container.add_stream("libx264", rate=FPS)
        video.width = video.height = side
        video.pix_fmt = "yuv420p"
        for index in range(round(CLIP_S * FPS)):
            frame = av.VideoFrame.from_ndarray(np.roll(base, index * 8, 1), format="rgb24")
            frame.pts, frame.time_base = index, Fraction(1, FPS)
            for packet in video.encode(frame):
                container.mux(packet)
        for packet in video.encode():
            container.mux(packet)
    return path


def decoder_loop_gaps(clip: Path, *, rewind: bool, passes: int) -> dict:
    """The decoder alone, pulled as fast as it goes: the extra time at each loop point.

    Returns the median frame interval (the floor: what any frame costs) and, over the
    loop points, the median and worst interval from a pass's last frame to the next pass's
    first, ms.
    """
    import conversion.video_io as video_io

    real_rewind = video_io._rewind
    if not rewind:
        video_io._rewind = lambda container, stream: False  # type: ignore[assignment]
    try:
        with video_io.ThreadedVideoReader(
            clip, output="planes", drop="none", loop=True, hwaccel="none", queue_frames=1
        ) as reader:
            per_pass = round(CLIP_S * FPS)
            stamps = []
            for _ in range(passes * per_pass + 1):
                frame = reader.get(timeout=30)
                assert frame is not None
                stamps.append(time.perf_counter())
    finally:
        video_io._rewind = real_rewind
    intervals = np.diff(stamps) * 1000
    at_loop = intervals[per_pass - 1 :: per_pass]
    inside = np.delete(intervals, np.arange(per_pass - 1, len(intervals), per_pass))
    return {
        "loop": "seek" if rewind else "reopen",
        "frame_ms_median": round(float(np.median(inside)), 1),
        "loop_gap_ms_median": round(float(np.median(at_loop)), 1),
        "loop_gap_ms_max": round(float(at_loop.max()), 1),
        "loop_gap_ratio": round(float(np.median(at_loop) / np.median(inside)), 2),
    }


def chart(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(6.4, 4.2))
    for row in rows:
        if row.get("onset_error_ms_worst") is None:
            continue
        marker = "o" if row["loop"] == "seek" else "s"
        axes.scatter(row["frame_ms_max"], row["onset_error_ms_worst"], marker=marker, s=60)
        axes.annotate(f"{row['loop']}", (row["frame_ms_max"], row["onset_error_ms_worst"]),
                      textcoords="offset points", xytext=(6, 4))  # fmt: skip
    silent = [row for row in rows if row["audio"] == "off"]
    for row in silent:
        axes.axvline(row["frame_ms_max"], ls=":", color="grey")
        axes.annotate(f"{row['loop']}, silent", (row["frame_ms_max"], 0), rotation=90,
                      textcoords="offset points", xytext=(3, 4), color="grey")  # fmt: skip
    axes.axvline(1000 / FPS, color="black", lw=0.8)
    axes.annotate("frame interval (floor)", (1000 / FPS, 0), rotation=90,
                  textcoords="offset points", xytext=(-10, 4))  # fmt: skip
    axes.set_xlabel("longest frame interval in the loop run, ms (the loop-point stall)")
    axes.set_ylabel("worst tone onset error vs its frame, ms")
    axes.set_title(f"lfd play: loop stall vs A/V offset\n{cpu_model()}", fontsize=9)
    heard = [row["onset_error_ms_worst"] for row in rows if row.get("onset_error_ms_worst")]
    axes.set_ylim(0, 1.3 * max(heard, default=10.0))
    axes.set_xlim(0, 1.2 * max(row["frame_ms_max"] for row in rows))
    figure.tight_layout()
    temporary = path.with_name(f".{path.name}.tmp.png")
    figure.savefig(temporary, dpi=110)
    os.replace(temporary, path)


def load_average() -> str:
    """The 1-minute load average (above 1.5: other jobs shared the machine)."""
    return Path("/proc/loadavg").read_text().split()[0]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=6.0, help="playback per case, s")
    parser.add_argument("--clip", type=Path, default=SHARED_CLIP)
    parser.add_argument("--passes", type=int, default=6, help="loop points for the decoder")
    parser.add_argument("--skip-big", action="store_true", help="no 2048x2048 decoder case")
    parser.add_argument("--chart", type=Path, default=DEFAULT_CHART)
    args = parser.parse_args(argv)
    if not args.clip.is_file():
        raise SystemExit(f"{args.clip}: no such file (the shared Big Buck Bunny clip)")
    from lfd.output.screens import list_monitors
    from lfd.profiles import load_template

    template = load_template("lkg-portrait")
    profile = template.model_copy(
        update={"panel": template.panel.model_copy(update={"width": SIZE[0], "height": SIZE[1]})}
    )
    print(f"CPU: {cpu_model()}; load average {load_average()}")
    rows: list[dict] = []
    with tempfile.TemporaryDirectory() as folder, x_display(*SIZE) as display:
        os.environ["DISPLAY"] = display
        clip = make_clip(Path(folder) / "loop.mp4", args.clip)
        monitor = list_monitors()[0]
        clips = [("640x360", clip)]
        if not args.skip_big:
            clips.append(("2048x2048", make_big_clip(Path(folder) / "big.mp4")))
        for name, decoded in clips:
            for rewind in (True, False, True, False):  # twice each, interleaved: the load drifts
                gaps = decoder_loop_gaps(decoded, rewind=rewind, passes=args.passes)
                print(f"decoder {name} " + " ".join(f"{k}={v}" for k, v in gaps.items()))
        with pulse_server(Path(folder)) as sound:
            if sound is None:
                print("no PulseAudio/parec: the cases with sound are skipped")
            for audio in (False, True) if sound is not None else (False,):
                for rewind in (True, False):
                    row = play_case(
                        monitor, profile, clip, rewind=rewind, audio=audio, seconds=args.seconds
                    )
                    rows.append(row)
                    print(" ".join(f"{key}={value}" for key, value in row.items()))
    print(f"load average after: {load_average()}")
    chart(rows, args.chart)
    print(f"chart: {args.chart}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
