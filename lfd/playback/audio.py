"""A video file's sound on the machine's sound device, with a clock the pictures follow.

Public API
----------
- :func:`open_audio` ``(path, *, loop_s=None, device=None) -> (AudioPlayback | None, note)``
- :class:`AudioPlayback`: ``start()``, ``begin()``, ``position_s()``, ``stalled``, ``stop()``, ``rate``, ``channels``,
  ``underruns``, ``error``.

How it works
------------
A decoder thread demuxes the file's first audio stream with PyAV, resamples it to the
device's rate as interleaved float32 (``av.AudioResampler``) and pushes chunks into a
bounded buffer (:data:`BUFFER_S` seconds). PortAudio (through the optional ``sounddevice``
package, ``pip install lfd[audio]``) pulls from that buffer in its own callback thread; a
buffer that runs dry plays silence and counts an underrun (the clock then stands still, so
the pictures wait for the sound instead of running ahead).

The clock: the callback knows when the first sample of the block it fills reaches the
DAC (``outputBufferDacTime``, PortAudio's stream clock); :meth:`AudioPlayback.position_s`
extrapolates from that anchor with :func:`time.monotonic`, so it says which media second is
being *heard* now, output latency included. The player takes its presentation clock from
it (the video follows the audio, never the other way round: a dropped or repeated video
frame is invisible, a gap in the sound is not).

Looping: with ``loop_s`` (the video's length) the decoder seeks back to the start at the end
of the stream and pads or trims every pass to exactly ``loop_s`` seconds of samples, so the
sound's clock and the video's timestamps (which add the video's length per pass) stay equal
pass after pass, and the stream never stops between passes.

A missing ``sounddevice``, a missing PortAudio library, no output device or a device that
refuses to open give no error: :func:`open_audio` returns None and one note.

References
----------
PortAudio V19 ``PaStreamCallbackTimeInfo`` (``outputBufferDacTime``, ``currentTime``);
python-sounddevice 0.5 ``OutputStream``; PyAV 18 ``AudioResampler``, ``Container.seek``.
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading
import time
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["BUFFER_S", "STALL_S", "AudioPlayback", "open_audio"]

#: Seconds of decoded sound kept ahead of the device (the decoder waits beyond this).
BUFFER_S = 0.5
#: Seconds without a sample taken by the device after which the sound counts as stalled.
STALL_S = 0.5
#: PortAudio block size, frames (a few ms; lets the callback keep up on a loaded machine).
_BLOCK_FRAMES = 1024


_ALSA_HANDLER: Any = None


def _quiet_alsa() -> None:
    """Keep libasound's own messages (``ALSA lib pcm.c: ... underrun occurred``) off stderr.

    libasound prints them itself, bypassing PortAudio; lfd's output is one line per
    problem. ``snd_lib_error_set_handler`` (alsa-lib ``error.h``) takes a handler; a no-op
    one is installed once, and kept referenced so it is never freed.
    """
    global _ALSA_HANDLER
    if _ALSA_HANDLER is not None or not sys.platform.startswith("linux"):
        return
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("asound")
    if name is None:
        return
    try:
        library = ctypes.CDLL(name)
    except OSError:
        return
    handler_type = ctypes.CFUNCTYPE(
        None, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p
    )
    _ALSA_HANDLER = handler_type(lambda *_: None)
    library.snd_lib_error_set_handler(_ALSA_HANDLER)


def _sounddevice() -> tuple[Any, str | None]:
    """The ``sounddevice`` module, or None and why it cannot be used."""
    _quiet_alsa()
    try:
        import sounddevice
    except ImportError:
        return None, "the sounddevice package is not installed (pip install lfd[audio])"
    except OSError as error:  # the module loads, but no PortAudio library was found
        return None, f"PortAudio is missing ({' '.join(str(error).split())})"
    return sounddevice, None


def _output_device(sd: Any, device: int | str | None) -> Any:
    """PortAudio's description of the output device; rescans once when there is none.

    PortAudio lists devices once, when it initialises: a sound server started later (a
    kiosk that boots before PulseAudio) is only seen after a rescan (``sd._terminate()``
    and ``sd._initialize()``, the rescan python-sounddevice documents).
    """
    try:
        return sd.query_devices(device, kind="output")
    except (sd.PortAudioError, ValueError):
        sd._terminate()
        sd._initialize()
        return sd.query_devices(device, kind="output")


def open_audio(
    path: str | os.PathLike[str],
    *,
    loop_s: float | None = None,
    device: int | str | None = None,
) -> tuple[AudioPlayback | None, str | None]:
    """Prepare a file's sound for the default (or a named) output device.

    Parameters
    ----------
    path
        A media file with an audio stream.
    loop_s
        Play the sound in a loop, each pass exactly this many seconds (the video's length).
    device
        A PortAudio device index or name; None: the default output.

    Returns
    -------
    tuple[AudioPlayback | None, str | None]
        The playback (not started) and None, or None and a one-line note saying why the
        sound is skipped (no ``sounddevice``, no PortAudio, no device, an unreadable stream).
    """
    name = Path(path).name
    sd, why = _sounddevice()
    if sd is None:
        return None, f"audio skipped: {name} has sound but {why}"
    try:
        info = _output_device(sd, device)
    except (sd.PortAudioError, ValueError) as error:
        return None, f"audio skipped: {name} has sound but there is no sound device ({error})"
    rate = round(float(info["default_samplerate"])) or 48000
    channels = max(1, min(2, int(info["max_output_channels"])))
    try:
        playback = AudioPlayback(path, rate=rate, channels=channels, loop_s=loop_s, device=device)
    except (ValueError, OSError) as error:
        return None, f"audio skipped: {name}: {' '.join(str(error).split())}"
    return playback, None


class AudioPlayback:
    """One file's sound: decoded on a thread, played by PortAudio, timed by the DAC.

    Parameters
    ----------
    path
        A media file with an audio stream.
    rate
        Device sample rate, Hz.
    channels
        Device channels (1 or 2); the stream is down- or up-mixed by the resampler.
    loop_s
        Loop with passes of exactly this many seconds (None: play once).
    device
        PortAudio device index or name (None: default output).

    Attributes
    ----------
    underruns : int
        Callbacks that found the buffer short (silence was played for the rest).
    error : str | None
        Why decoding or the device stopped early (one line), else None.

    Raises
    ------
    ValueError
        The file has no audio stream or cannot be opened.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        rate: int,
        channels: int,
        loop_s: float | None = None,
        device: int | str | None = None,
    ) -> None:
        import av

        self.path = str(path)
        self.rate, self.channels = int(rate), int(channels)
        self.loop_s = loop_s if loop_s and loop_s > 0 else None
        self.device = device
        self.underruns = 0
        self.error: str | None = None
        try:
            probe = av.open(self.path)
        except (av.error.FFmpegError, OSError) as error:
            raise ValueError(f"cannot open the audio ({error})") from error
        with probe:
            if not probe.streams.audio:
                raise ValueError("has no audio stream")
        self._chunks: deque[NDArray[np.float32]] = deque()
        self._buffered = 0  # frames in _chunks
        self._lock = threading.Condition()
        self._stopping = False
        self._decoded_all = False
        self._played = 0  # frames handed to the device (real samples, not padding silence)
        # Clock anchor: (frames played before the block, monotonic time that block's first
        # frame reaches the DAC). None until the first callback.
        self._anchor: tuple[int, float] | None = None
        self._stream: Any = None
        self._thread: threading.Thread | None = None
        self._latency = 0.0
        # Closed: the device plays silence and the clock does not start (see begin()).
        self._gate = threading.Event()
        self._progress_at = 0.0  # monotonic time the device last took real samples

    # -- decoding

    def _decode(self) -> None:
        import av

        layout = "mono" if self.channels == 1 else "stereo"
        loop_frames = None if self.loop_s is None else round(self.loop_s * self.rate)
        try:
            with av.open(self.path) as container:
                stream = container.streams.audio[0]
                while not self._stopping:
                    # A fresh resampler per pass: its tail belongs to the pass it came from.
                    resampler = av.AudioResampler(format="flt", layout=layout, rate=self.rate)
                    pass_frames = 0
                    for packet in container.demux(stream):
                        for frame in packet.decode():
                            frame.pts = None
                            for out in resampler.resample(frame):
                                pass_frames = self._push(out, pass_frames, loop_frames)
                        if self._stopping or (loop_frames and pass_frames >= loop_frames):
                            break
                    for out in resampler.resample(None):
                        pass_frames = self._push(out, pass_frames, loop_frames)
                    if loop_frames is None or self._stopping:
                        break
                    if pass_frames < loop_frames:  # the sound is shorter than the video
                        silence = np.zeros((loop_frames - pass_frames, self.channels), np.float32)
                        self._put(silence)
                    # Seek back, not reopen: the stream continues without a gap.
                    container.seek(0, backward=True, any_frame=False)
        except (av.error.FFmpegError, OSError, ValueError) as error:
            self.error = f"{self.path}: audio stopped ({' '.join(str(error).split())})"
        finally:
            with self._lock:
                self._decoded_all = True
                self._lock.notify_all()

    def _push(self, frame: Any, pass_frames: int, loop_frames: int | None) -> int:
        samples = frame.to_ndarray().reshape(-1, self.channels).astype(np.float32, copy=False)
        if loop_frames is not None:
            samples = samples[: max(0, loop_frames - pass_frames)]
        if len(samples):
            self._put(samples)
        return pass_frames + len(samples)

    def _put(self, samples: NDArray[np.float32]) -> None:
        limit = round(BUFFER_S * self.rate)
        with self._lock:
            while self._buffered >= limit and not self._stopping:
                self._lock.wait(0.05)
            if self._stopping:
                return
            self._chunks.append(samples)
            self._buffered += len(samples)

    # -- the device side (PortAudio's thread)

    def _callback(self, outdata: Any, frames: int, time_info: Any, status: Any) -> None:
        if not self._gate.is_set():
            outdata[:] = 0
            return
        dac = float(getattr(time_info, "outputBufferDacTime", 0.0) or 0.0)
        now_stream = float(getattr(time_info, "currentTime", 0.0) or 0.0)
        # Seconds until this block is heard; some hosts report 0, then use the stream's latency.
        ahead = dac - now_stream if dac and now_stream and dac >= now_stream else self._latency
        filled = 0
        with self._lock:
            self._anchor = (self._played, time.monotonic() + ahead)
            while filled < frames and self._chunks:
                chunk = self._chunks[0]
                take = min(len(chunk), frames - filled)
                outdata[filled : filled + take] = chunk[:take]
                if take == len(chunk):
                    self._chunks.popleft()
                else:
                    self._chunks[0] = chunk[take:]
                filled += take
            self._buffered -= filled
            self._played += filled
            if filled:
                self._progress_at = time.monotonic()
            self._lock.notify_all()
        if filled < frames:
            outdata[filled:] = 0
            if not self._decoded_all:
                self.underruns += 1

    # -- control

    def start(self, wait_s: float = 2.0) -> None:
        """Start decoding, pre-fill the buffer (up to ``wait_s``), then open the device.

        The device plays silence until :meth:`begin`: opening a stream takes time that
        should not be counted against the first picture.

        Raises
        ------
        OSError
            The device refused to open (PortAudio's message; the caller skips the sound).
        """
        sd, why = _sounddevice()
        if sd is None:
            raise OSError(why)
        self._thread = threading.Thread(
            target=self._decode, name=f"lfd-audio-decoder:{Path(self.path).name}", daemon=True
        )
        self._thread.start()
        deadline = time.monotonic() + wait_s
        with self._lock:
            target = round(BUFFER_S * self.rate * 0.5)
            while self._buffered < target and not self._decoded_all:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    break
                self._lock.wait(min(0.05, remaining))
        try:
            self._stream = sd.OutputStream(
                samplerate=self.rate,
                channels=self.channels,
                dtype="float32",
                blocksize=_BLOCK_FRAMES,
                device=self.device,
                callback=self._callback,
            )
            self._latency = float(self._stream.latency)
            self._stream.start()
        except (sd.PortAudioError, ValueError) as error:
            self.stop()
            raise OSError(f"the sound device did not open ({error})") from error

    def begin(self) -> None:
        """Let the sound play from its first sample (the next device block); idempotent."""
        if not self._gate.is_set():
            self._progress_at = time.monotonic()
            self._gate.set()

    @property
    def stalled(self) -> bool:
        """True when the device has taken no sample for :data:`STALL_S` (a device that went
        away, a starved decoder): the player then stops following the sound's clock."""
        if not self._gate.is_set() or self.finished:
            return False
        return time.monotonic() - self._progress_at > STALL_S

    def position_s(self) -> float | None:
        """The media second being heard now (may be negative before the first sample).

        Returns
        -------
        float | None
            Seconds of the sound's timeline (loops included: it keeps increasing), or None
            before the device asked for its first block.
        """
        with self._lock:
            anchor, played = self._anchor, self._played
        if anchor is None:
            return None
        frames_before, heard_at = anchor
        position = frames_before / self.rate + (time.monotonic() - heard_at)
        # Never beyond what the device was given: an underrun stops the clock.
        return min(position, played / self.rate)

    @property
    def finished(self) -> bool:
        """True once everything decoded has been handed to the device."""
        with self._lock:
            return self._decoded_all and not self._chunks

    def stop(self) -> None:
        """Stop the sound at once (no tail), end the decoder thread; idempotent."""
        with self._lock:
            self._stopping = True
            self._chunks.clear()
            self._buffered = 0
            self._lock.notify_all()
        stream, self._stream = self._stream, None
        if stream is not None:
            with contextlib.suppress(Exception):
                stream.abort()
            with contextlib.suppress(Exception):
                stream.close()
        thread = self._thread
        if thread is not None and thread.is_alive() and thread is not threading.current_thread():
            thread.join(1.0)

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            self.stop()
