"""Sound in the player through a real sound server: PulseAudio with a null sink, started here
as a user daemon, reached by PortAudio (sounddevice) through ALSA's pulse plugin; what the
sink played is recorded from its monitor with ``parec`` and checked (tone frequency by FFT,
duration, onset against the first video frame, loop passes, silence after the item)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
import pytest
from numpy.typing import NDArray

from lfd.output.screens import list_monitors, select_monitor
from lfd.output.window import PanelWindow
from lfd.playback import Player, open_media
from lfd.playback.audio import open_audio
from tests.lfd.playback.media import PANEL_SIZE, small_profile
from tests.xvfb import VirtualMonitor, XvfbServer, start_xvfb

PANEL = VirtualMonitor("PANEL", 0, 0, *PANEL_SIZE)
SINK = "lfdtest"
RATE = 48000  # the null sink's rate and the recording's
TONE_HZ = 1000.0


def _sounddevice_works() -> bool:
    try:
        import sounddevice  # noqa: F401
    except (ImportError, OSError):
        return False
    return True


# Under CI=true nothing skips: a missing part fails the tests that need it.
pytestmark = pytest.mark.skipif(
    os.environ.get("CI") != "true"
    and (
        shutil.which("pulseaudio") is None
        or shutil.which("parec") is None
        or not _sounddevice_works()
    ),
    reason="needs PulseAudio and PortAudio (Debian pulseaudio, pulseaudio-utils, "
    "libasound2-plugins, libportaudio2) and sounddevice (pip install lfd[audio])",
)


@dataclass
class SoundServer:
    env: dict[str, str]
    process: subprocess.Popen[bytes]


@pytest.fixture
def pulse(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[SoundServer]:
    """A private PulseAudio daemon with one null sink; the environment points at it."""
    runtime = tmp_path / "pulse"
    runtime.mkdir(mode=0o700)
    socket = runtime / "native"
    env = {
        "XDG_RUNTIME_DIR": str(runtime),
        "PULSE_RUNTIME_PATH": str(runtime),
        "PULSE_STATE_PATH": str(runtime),
        "PULSE_SERVER": f"unix:{socket}",
        "PULSE_SINK": SINK,
        "HOME": str(tmp_path),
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
            "--log-target=stderr",
            "--log-level=error",
        ],
        env={**os.environ, **env},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 15
        while not socket.exists():
            assert process.poll() is None, "pulseaudio exited at start"
            assert time.monotonic() < deadline, "pulseaudio did not open its socket"
            time.sleep(0.05)
        for key, value in env.items():
            monkeypatch.setenv(key, value)
        yield SoundServer(env, process)
    finally:
        process.terminate()
        try:
            process.wait(5)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


@dataclass
class Recording:
    """``parec`` of the sink's monitor; sample ``n`` was played at ``start + n / RATE``."""

    process: subprocess.Popen[bytes]
    chunks: list[bytes] = field(default_factory=list)
    arrivals: list[tuple[int, float]] = field(default_factory=list)  # (frames so far, time)

    def stop(self) -> NDArray[np.float64]:
        time.sleep(0.2)
        self.process.terminate()
        self.process.wait(5)
        self.thread.join(5)
        self.process.stdout.close()  # type: ignore[union-attr]
        data = np.frombuffer(b"".join(self.chunks), np.int16).reshape(-1, 2)
        return data[:, 0].astype(np.float64) / 32768.0

    @property
    def start(self) -> float:
        # Bytes arrive late, never early: the lower envelope of (arrival - position) is the
        # monotonic time of sample 0.
        return min(when - frames / RATE for frames, when in self.arrivals)

    def read(self) -> None:
        total = 0
        assert self.process.stdout is not None
        while block := self.process.stdout.read1(4096):  # type: ignore[attr-defined]
            now = time.monotonic()
            self.chunks.append(block)
            total += len(block)
            self.arrivals.append((total // 4, now))


def record(server: SoundServer) -> Recording:
    process = subprocess.Popen(
        [
            "parec",
            f"--device={SINK}.monitor",
            "--format=s16le",
            f"--rate={RATE}",
            "--channels=2",
            "--raw",
            "--latency-msec=5",
        ],
        env={**os.environ, **server.env},
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
    )
    recording = Recording(process)
    recording.thread = threading.Thread(target=recording.read, daemon=True)  # type: ignore[attr-defined]
    recording.thread.start()  # type: ignore[attr-defined]
    deadline = time.monotonic() + 5
    while not recording.arrivals:  # the monitor streams (silence) once recording runs
        assert time.monotonic() < deadline, "parec recorded nothing"
        time.sleep(0.01)
    return recording


def bursts(samples: NDArray[np.float64], threshold: float = 0.05) -> list[tuple[int, int]]:
    """(first, last) sample of each stretch of sound, gaps under 10 ms bridged."""
    loud = np.flatnonzero(np.abs(samples) > threshold)
    if not len(loud):
        return []
    breaks = np.flatnonzero(np.diff(loud) > RATE // 100)
    starts = np.r_[loud[0], loud[breaks + 1]]
    ends = np.r_[loud[breaks], loud[-1]]
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def dominant_hz(samples: NDArray[np.float64]) -> float:
    spectrum = np.abs(np.fft.rfft(samples * np.hanning(len(samples))))
    return float(np.fft.rfftfreq(len(samples), 1 / RATE)[np.argmax(spectrum)])


def write_tone_video(
    path: Path,
    *,
    seconds: float,
    tone: tuple[float, float],
    fps: int = 25,
    audio_rate: int = 44100,
) -> Path:
    """A panel-sized video (grey frames) with stereo AAC: a tone from tone[0] to tone[1] s."""
    with av.open(str(path), "w") as container:
        video = container.add_stream("libx264", rate=fps)
        video.width, video.height, video.pix_fmt = *PANEL_SIZE, "yuv420p"
        sound = container.add_stream("aac", rate=audio_rate)
        sound.layout = "stereo"
        for index in range(round(seconds * fps)):
            picture = np.full((PANEL_SIZE[1], PANEL_SIZE[0], 3), (index * 5) % 256, np.uint8)
            for packet in video.encode(av.VideoFrame.from_ndarray(picture, format="rgb24")):
                container.mux(packet)
        for packet in video.encode():
            container.mux(packet)
        t = np.arange(round(seconds * audio_rate)) / audio_rate
        wave = np.where(
            (t >= tone[0]) & (t < tone[1]), 0.5 * np.sin(2 * np.pi * TONE_HZ * t), 0.0
        ).astype(np.float32)
        for start in range(0, len(wave), 1024):
            block = wave[start : start + 1024]
            frame = av.AudioFrame.from_ndarray(
                np.ascontiguousarray(np.stack([block, block])), format="fltp", layout="stereo"
            )
            frame.sample_rate, frame.time_base, frame.pts = (
                audio_rate,
                Fraction(1, audio_rate),
                start,
            )
            for packet in sound.encode(frame):
                container.mux(packet)
        for packet in sound.encode():
            container.mux(packet)
    return path


@pytest.fixture
def server(monkeypatch: pytest.MonkeyPatch) -> Iterator[XvfbServer]:
    with start_xvfb(*PANEL_SIZE, monitors=(PANEL,)) as running:
        for key, value in running.env.items():
            monkeypatch.setenv(key, value)
        monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
        yield running


def play(path: Path, **options: object) -> tuple[Player, object, float]:
    """Play a file on the one monitor; (player, result, monotonic time of the first frame)."""
    with PanelWindow(select_monitor(list_monitors(), "PANEL"), title="lfd audio test") as window:
        player = Player(window, small_profile(), interlacer="cpu")
        result = player.play(open_media(path, panel_size=PANEL_SIZE), **options)  # type: ignore[arg-type]
        ended = time.monotonic()
        player.release()
    return player, result, ended - result.shown_s  # type: ignore[attr-defined]


def test_the_tone_is_played_in_time_with_the_first_frame(
    pulse: SoundServer, server: XvfbServer, tmp_path: Path
) -> None:
    video = write_tone_video(tmp_path / "tone.mp4", seconds=1.6, tone=(0.2, 1.2))
    recording = record(pulse)
    player, result, first_frame_at = play(video)
    samples = recording.stop()
    assert result.stop == "end" and result.error is None  # type: ignore[attr-defined]
    assert player.stats.audio == "played" and player.notes == []
    found = bursts(samples)
    assert len(found) == 1, found
    first, last = found[0]
    assert abs(dominant_hz(samples[first:last]) - TONE_HZ) < 3
    assert abs((last - first) / RATE - 1.0) < 0.03  # 1.0 s of tone, no gap, no stretch
    # The tone starts 0.2 s after the first frame's sample; the sound is released when the
    # first frame is on screen, so it is heard that long after it plus the output latency.
    onset = recording.start + first / RATE
    assert -0.02 <= onset - (first_frame_at + 0.2) < 0.1, (
        onset - first_frame_at,
        list(player.stats._av_offsets_ms)[:5],
    )
    # The player's own account: from the second frame on, frames follow the sound's clock.
    offsets = list(player.stats._av_offsets_ms)
    assert len(offsets) >= 30 and np.median(np.abs(offsets[1:])) < 15, offsets


def test_a_loop_replays_the_sound_each_pass_and_stops_with_the_item(
    pulse: SoundServer, server: XvfbServer, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import lfd.playback.audio as audio

    opened: list[audio.AudioPlayback] = []

    def keep(*args: object, **kwargs: object) -> tuple[object, object]:
        sound, note = open_audio(*args, **kwargs)  # type: ignore[arg-type]
        opened.append(sound)  # type: ignore[arg-type]
        return sound, note

    monkeypatch.setattr(audio, "open_audio", keep)
    video = write_tone_video(tmp_path / "beep.mp4", seconds=0.8, tone=(0.0, 0.2))
    recording = record(pulse)
    player, result, first_frame_at = play(video, loop=True, seconds=2.9)
    stopped_at = time.monotonic()
    time.sleep(0.3)
    samples = recording.stop()
    assert result.stop == "seconds"  # type: ignore[attr-defined]
    assert player.stats.audio == "played" and player.notes == []
    # Each pass's 0.2 s tone is one burst; on a loaded machine the sink may insert silence
    # inside it (a late callback), which splits it: bursts closer than the pass's 0.6 s
    # of silence allows are one pass, whose tone is their summed length.
    passes: list[list[tuple[int, int]]] = []
    for burst in bursts(samples):
        if passes and burst[0] - passes[-1][-1][1] < 0.3 * RATE:
            passes[-1].append(burst)
        else:
            passes.append([burst])
    onsets = [recording.start + group[0][0] / RATE for group in passes]
    tones = [sum(last - first for first, last in group) / RATE for group in passes]
    # Each pass is 0.8 s of samples with the tone in its first 0.2 s. How many passes the
    # sink heard is what the sound handed the device before the stop (its own count, so a
    # loaded machine's late callbacks, which the sink fills with silence, cannot make it a
    # timer's coincidence); a pass begun within the output latency of the stop may be cut.
    (sound,) = opened
    handed_s = sound._played / sound.rate
    begun = [k * 0.8 for k in range(8) if k * 0.8 < handed_s]
    heard = [start for start in begun if start + 0.1 < handed_s]
    assert len(heard) >= 2 and len(heard) <= len(onsets) <= len(begun), (onsets, handed_s)
    assert all(abs(tone - 0.2) < 0.03 for tone in tones[:-1]), tones
    # Passes follow each other every 0.8 s: never early (each pass is padded or trimmed to
    # exactly the video's length), and late only where the sink inserted silence, which
    # on a loaded machine hits one gap, not every one: the shortest gap is the pass.
    gaps = np.diff(onsets)
    assert np.all(gaps > 0.77) and abs(float(np.min(gaps)) - 0.8) < 0.03, gaps
    assert -0.02 <= onsets[0] - first_frame_at < 0.1
    # Nothing is heard after the item ended (the stream is aborted, not drained).
    ends = [recording.start + last / RATE for _, last in bursts(samples)]
    assert max(ends) < stopped_at + 0.1


def test_without_sounddevice_one_note_and_silent_playback(
    server: XvfbServer, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "sounddevice", None)  # import fails as if not installed
    first = write_tone_video(tmp_path / "a.mp4", seconds=0.4, tone=(0.0, 0.4))
    with PanelWindow(select_monitor(list_monitors(), "PANEL"), title="lfd audio test") as window:
        player = Player(window, small_profile(), interlacer="cpu")
        for _ in range(2):
            result = player.play(open_media(first, panel_size=PANEL_SIZE))
            assert result.stop == "end" and result.frames_presented >= 8
        player.release()
    assert player.notes == [
        "audio skipped: a.mp4 has sound but the sounddevice package is not installed "
        "(pip install lfd[audio])"
    ]
    assert player.stats.audio == "skipped"


def test_a_sound_server_that_is_not_there_gives_one_note(
    server: XvfbServer, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("PULSE_SERVER", f"unix:{tmp_path / 'nobody-listens'}")
    video = write_tone_video(tmp_path / "b.mp4", seconds=0.4, tone=(0.0, 0.4))
    sound, note = open_audio(video)
    if sound is not None:  # a device is listed (ALSA's pulse plugin) but cannot open
        with pytest.raises(OSError, match="sound device"):
            sound.start()
    else:
        assert note is not None and note.startswith("audio skipped: b.mp4 has sound but")
    with PanelWindow(select_monitor(list_monitors(), "PANEL"), title="lfd audio test") as window:
        player = Player(window, small_profile(), interlacer="cpu")
        result = player.play(open_media(video, panel_size=PANEL_SIZE))
        player.release()
    assert result.stop == "end" and result.error is None
    assert len(player.notes) == 1 and player.notes[0].startswith("audio skipped: b.mp4")


def test_a_sound_server_that_dies_mid_item_does_not_freeze_the_pictures(
    pulse: SoundServer, server: XvfbServer, tmp_path: Path
) -> None:
    video = write_tone_video(tmp_path / "c.mp4", seconds=2.0, tone=(0.0, 2.0))
    killer = threading.Timer(0.6, pulse.process.kill)
    killer.start()
    started = time.monotonic()
    try:
        _, result, _ = play(video, seconds=6.0)  # a frozen clock would end at "seconds"
    finally:
        killer.cancel()
    assert result.stop == "end" and result.error is None  # type: ignore[attr-defined]
    # Every frame shown, dropped or (behind) skipped by the decoder: the item went to its end.
    counted = result.frames_presented + result.frames_dropped + result.frames_skipped  # type: ignore[attr-defined]
    assert counted >= 45
    assert time.monotonic() - started < 8  # went on by the monotonic clock, no hang


def test_lfd_play_plays_the_sound_with_a_clean_stderr(
    pulse: SoundServer, server: XvfbServer, tmp_path: Path
) -> None:
    from lfd.profiles.io import save_profile_file

    profile = tmp_path / "panel.json"
    save_profile_file(small_profile(), profile)
    video = write_tone_video(tmp_path / "clip.mp4", seconds=1.0, tone=(0.0, 0.5))
    stats = tmp_path / "stats.json"
    recording = record(pulse)
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "lfd",
            "play",
            str(video),
            "--profile",
            str(profile),
            "--cpu",
            "--stats",
            str(stats),
        ],
        cwd=Path(__file__).resolve().parents[3],
        env={**os.environ, **server.env, **pulse.env},
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=60,
    )
    samples = recording.stop()
    assert done.returncode == 0, done.stderr
    # One line saying what plays, nothing else: no note, no ALSA chatter, no traceback.
    assert [line.split(" ")[1] for line in done.stderr.splitlines()] == ["playing"], done.stderr
    assert json.loads(stats.read_text())["audio"] == "played"
    found = bursts(samples)
    assert len(found) == 1 and abs((found[0][1] - found[0][0]) / RATE - 0.5) < 0.03
