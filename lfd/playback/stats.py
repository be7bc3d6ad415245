"""Playback statistics: frames presented and dropped, achieved rate, frame-time percentiles.

A frame time is the interval between two consecutive presentations (buffer swaps),
milliseconds, measured with :func:`time.perf_counter`; the first presentation of each item
starts a new series, so the pause between items (opening the next file) is not a frame time.

Memory is bounded: the rate and the percentiles are over the latest
:data:`FRAME_TIME_WINDOW` frame times (a kiosk presents frames for months: 60 fps for 30
days is 155 million intervals); the counts are totals.

Public API
----------
- :class:`PlaybackStats`: the running totals (``frames_presented``, ``frames_dropped``,
  ``frames_decoded``, ``frames_skipped``, ``fps``, ``frame_ms_p50``, ``frame_ms_p99``, ``frame_ms_max``, ``decoder``, ``interlacer``,
  ``audio``, ``av_offset_ms_p50``, ``av_offset_ms_max``), with
  :meth:`PlaybackStats.to_json` / :meth:`PlaybackStats.as_dict`.
"""

from __future__ import annotations

import json
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

__all__ = ["FRAME_TIME_WINDOW", "PlaybackStats"]

#: Frame times kept for the rate and the percentiles (the latest ones).
FRAME_TIME_WINDOW = 10_000


@dataclass
class PlaybackStats:
    """What a :class:`~lfd.playback.player.Player` has shown so far.

    Attributes
    ----------
    frames_presented : int
        Frames drawn and swapped onto the panel (a still counts once; redraws on expose
        do not count).
    frames_dropped : int
        Decoded frames not shown: late by more than a frame interval at presentation
        time, plus those the decoder thread dropped from its full queue.
    frames_decoded : int
        Video frames the decoder delivered (shown, dropped, or still queued at a stop).
    frames_skipped : int
        Video frames the decoder skipped: non-reference frames while the player was behind.
        So, played to its end, a video's frames = decoded + skipped, and decoded =
        presented + dropped (at a stop mid-stream, a few more are still queued or inside
        the decoder).
    decoder : str
        ``"software"``, the hardware decoder's name, or ``"image"`` when only stills played.
    interlacer : str
        ``"gpu"`` or ``"cpu"``.
    renderer : str
        The OpenGL renderer (``llvmpipe (LLVM ...)`` under Mesa's software rasteriser).
    items : int
        Media items played.
    last_pts_s : float | None
        Timestamp of the last video frame presented, seconds (None after a still).
    audio : str
        ``"played"`` when a video's sound played (and paced its frames), ``"skipped"``
        when a file had sound that could not play, ``"none"`` otherwise.
    """

    frames_presented: int = 0
    frames_dropped: int = 0
    frames_decoded: int = 0
    frames_skipped: int = 0
    decoder: str = "image"
    interlacer: str = "cpu"
    renderer: str = ""
    items: int = 0
    last_pts_s: float | None = None
    _intervals_ms: deque[float] = field(
        default_factory=lambda: deque(maxlen=FRAME_TIME_WINDOW), repr=False
    )
    audio: str = "none"
    _last_present: float | None = field(default=None, repr=False)
    _av_offsets_ms: deque[float] = field(
        default_factory=lambda: deque(maxlen=FRAME_TIME_WINDOW), repr=False
    )

    def start_item(self) -> None:
        """A new item begins: the next presentation starts a new interval series."""
        self.items += 1
        self._last_present = None

    def presented(self, now: float | None = None) -> None:
        """Count one presentation at ``now`` (``time.perf_counter()`` seconds)."""
        now = time.perf_counter() if now is None else now
        if self._last_present is not None:
            self._intervals_ms.append((now - self._last_present) * 1000.0)
        self._last_present = now
        self.frames_presented += 1

    def av_offset(self, seconds: float) -> None:
        """Record one frame's A/V offset: the sound's clock minus the frame's pts at its swap.

        Positive: the picture came after its sound (seconds in, milliseconds kept).
        """
        self._av_offsets_ms.append(seconds * 1000.0)

    @property
    def av_offset_ms_p50(self) -> float | None:
        """Median A/V offset of the latest frames shown with sound, ms (None without sound)."""
        if not self._av_offsets_ms:
            return None
        return float(np.median(np.asarray(self._av_offsets_ms)))

    @property
    def av_offset_ms_max(self) -> float | None:
        """Largest absolute A/V offset of the latest frames shown with sound, ms."""
        if not self._av_offsets_ms:
            return None
        return float(np.abs(np.asarray(self._av_offsets_ms)).max())

    @property
    def frame_ms_max(self) -> float:
        """Longest frame time, ms (a stall: a loop point, a slow decoder; 0 if none)."""
        return max(self._intervals_ms, default=0.0)

    def dropped(self, count: int = 1) -> None:
        """Count frames that were decoded but not shown."""
        self.frames_dropped += count

    @property
    def fps(self) -> float:
        """Achieved presentation rate over the latest frame times, frames per second (0 if none)."""
        total_ms = sum(self._intervals_ms)
        return len(self._intervals_ms) * 1000.0 / total_ms if total_ms > 0 else 0.0

    def _percentile(self, q: float) -> float:
        if not self._intervals_ms:
            return 0.0
        return float(np.percentile(np.asarray(self._intervals_ms), q))

    @property
    def frame_ms_p50(self) -> float:
        """Median frame time, ms (0 when fewer than two frames were presented)."""
        return self._percentile(50)

    @property
    def frame_ms_p99(self) -> float:
        """99th-percentile frame time, ms (0 when fewer than two frames were presented)."""
        return self._percentile(99)

    def as_dict(self) -> dict[str, object]:
        """The figures as plain JSON values (rounded to 0.01)."""
        return {
            "frames_presented": self.frames_presented,
            "frames_dropped": self.frames_dropped,
            "frames_decoded": self.frames_decoded,
            "frames_skipped": self.frames_skipped,
            "fps": round(self.fps, 2),
            "frame_ms_p50": round(self.frame_ms_p50, 2),
            "frame_ms_p99": round(self.frame_ms_p99, 2),
            "frame_ms_max": round(self.frame_ms_max, 2),
            "decoder": self.decoder,
            "interlacer": self.interlacer,
            "renderer": self.renderer,
            "items": self.items,
            "last_pts_s": None if self.last_pts_s is None else round(self.last_pts_s, 6),
            "audio": self.audio,
            "av_offset_ms_p50": _rounded(self.av_offset_ms_p50),
            "av_offset_ms_max": _rounded(self.av_offset_ms_max),
        }

    def to_json(self) -> str:
        """:meth:`as_dict` as one indented JSON object."""
        return json.dumps(self.as_dict(), indent=2) + "\n"


def _rounded(value: float | None) -> float | None:
    return None if value is None else round(value, 2)
