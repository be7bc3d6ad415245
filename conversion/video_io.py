"""Read and write videos as RGB frames or YUV planes, with exact timestamps (PyAV).

Shared by real-time playback (``lfd play``: a decoder thread, YUV planes for the GPU) and
video conversion (``lfd convert VIDEO``: deterministic RGB frames, quilt and panel videos
out with the audio copied).

Public API
----------
- :class:`VideoInfo`, :func:`probe_video` ``(path) -> VideoInfo``
- :class:`VideoFrame`
- :func:`read_frames` ``(path, *, output="rgb", start_s=None, end_s=None, fps=None)``
  (a plain generator: every frame, in order, nothing dropped)
- :class:`ThreadedVideoReader` ``(path, *, output="planes", queue_frames=8, drop="oldest",
  hwaccel="auto", loop=False, fast_decode=False, decode_threads=None)`` (decodes on its own
  thread into a bounded queue; planes are read-only views of the decoder's buffers; its
  ``skip_nonref`` skips non-reference frames while the consumer is behind)
- :class:`VideoWriter` ``(path, *, width, height, fps=None, time_base=None, codec="h264",
  pix_fmt="yuv420p", crf=None, preset=None, audio_from=None, ...)`` (atomic)
- :data:`VIDEO_CODECS` (name -> FFmpeg encoder), :data:`PLANE_FORMATS`
- :func:`refuse_overwrite` ``(output, *inputs)``

Conventions
-----------
- RGB frames are ``(H, W, 3)`` ``uint8``, row 0 at the top, rotated for display (the
  container's display matrix applied), like :func:`conversion.imageio.read_image`.
- Planes are ``(Y, U, V)`` ``uint8`` arrays in the *coded* orientation: ``Y`` is
  ``(H_c, W_c)``; ``U`` and ``V`` are ``(ceil(H_c/2), ceil(W_c/2))`` for ``yuv420p`` and
  ``(H_c, W_c)`` for ``yuv444p``. The frame's ``rotation`` says how to turn them for
  display (a GPU rotates texture coordinates for free; rotating planes on the CPU would
  cost a copy per frame). ``matrix`` and ``full_range`` say how to turn them into RGB.
- Timestamps: ``pts_s`` is ``(frame.pts - stream.start_time) * time_base`` in seconds,
  exact to the stream's time base, never assumed from the frame rate. ``duration_s`` is
  the gap to the next frame's pts (the container's frame duration for the last frame).
- 10-bit (and 12-bit) input is reduced to 8 bits by swscale (same matrix and range).
- Rotation is the counter-clockwise angle, in degrees (0, 90, 180, 270), by which the
  coded picture must be turned for display; it is FFmpeg's ``av_display_rotation_get``
  of the display matrix (what ``ffmpeg`` applies with ``-autorotate``), rounded to a
  quarter turn. Flips in the display matrix are not applied.

Failures are :class:`lfd.errors.InputError` naming the file and the problem: not a video,
no video stream, no decodable frame, frames over :data:`conversion.inputs.MAX_INPUT_PIXELS`,
and a stream that breaks mid-way (the message names the last good frame and its time).

References
----------
PyAV 18 (``av.open``, ``VideoFrame.reformat``, ``VideoStream.set_display_rotation``,
``av.codec.hwaccel.HWAccel``); FFmpeg ``libavutil/display.h`` (display matrix rotation);
ITU-R BT.601 / BT.709 (Y'CbCr matrices, "tv" range 16-235 / 16-240).
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import secrets
import threading
import time
import warnings
from collections import deque
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any, Literal

import av
import av.error
import numpy as np
from numpy.typing import NDArray

from conversion.inputs import MAX_INPUT_PIXELS
from lfd.errors import InputError, LfdTimeoutError, LfdWarning, StreamBrokenError

__all__ = [
    "PLANE_FORMATS",
    "VIDEO_CODECS",
    "ThreadedVideoReader",
    "VideoFrame",
    "VideoInfo",
    "VideoWriter",
    "probe_video",
    "read_frames",
    "refuse_overwrite",
]

Output = Literal["rgb", "planes"]
DropPolicy = Literal["oldest", "none"]

#: Plane layouts :class:`VideoFrame` carries with ``output="planes"``.
PLANE_FORMATS: tuple[str, ...] = ("yuv420p", "yuv444p")

#: Codec names :class:`VideoWriter` accepts -> the FFmpeg encoder used.
VIDEO_CODECS: dict[str, str] = {
    "h264": "libx264",
    "hevc": "libx265",
    "h265": "libx265",
    "ffv1": "ffv1",
}

#: The pix_fmt values :class:`VideoWriter` accepts per encoder. ``rgb24`` means "store RGB
#: without a Y'CbCr matrix" and is mapped to the encoder's own RGB layout.
_WRITER_PIX_FMTS: dict[str, tuple[str, ...]] = {
    "libx264": ("yuv420p", "yuv422p", "yuv444p", "yuv420p10le", "yuv444p10le", "rgb24"),
    "libx265": ("yuv420p", "yuv422p", "yuv444p", "yuv420p10le", "yuv444p10le", "rgb24"),
    "ffv1": ("yuv420p", "yuv422p", "yuv444p", "yuv420p10le", "yuv444p10le", "rgb24"),
}
_RGB_ENCODER_FORMAT: dict[str, tuple[str, str]] = {
    # encoder -> (encoder actually used, its RGB pix_fmt)
    "libx264": ("libx264rgb", "rgb24"),
    "libx265": ("libx265", "gbrp"),
    "ffv1": ("ffv1", "bgr0"),
}

# AVColorSpace values (libavutil/pixfmt.h) -> matrix names; 2 is "unspecified".
_MATRIX_NAMES: dict[int, str] = {
    0: "rgb",
    1: "bt709",
    4: "fcc",
    5: "bt601",  # BT.470 BG: the BT.601 625-line matrix
    6: "bt601",  # SMPTE 170M: the BT.601 525-line matrix (same coefficients)
    7: "smpte240m",
    9: "bt2020",
    10: "bt2020",
}
# Matrix name -> swscale colorspace name (av.video.reformatter.Colorspace).
_SWS_COLORSPACE: dict[str, str] = {
    "bt709": "ITU709",
    "bt601": "ITU601",
    "fcc": "FCC",
    "smpte240m": "SMPTE240M",
    "bt2020": "BT2020",
}
# AVColorSpace codes tagged on written streams per matrix name.
_MATRIX_CODES: dict[str, int] = {"bt709": 1, "bt601": 6, "bt2020": 9}
_VFR_PROBE_FRAMES = 30
# FFmpeg's default channel layout per channel count (libavutil/channel_layout.c).
_DEFAULT_LAYOUTS = {1: "mono", 2: "stereo", 3: "2.1", 4: "4.0", 5: "5.0", 6: "5.1", 8: "7.1"}
#: The longest run of frames that skipping non-reference frames can leave out: H.264 and
#: HEVC reorder at most 16 frames (``max_dec_frame_buffering``, ITU-T H.264 Annex A).
_MAX_SKIPPED_RUN = 16
_HWACCEL_ORDER = ("cuda", "vaapi", "qsv", "videotoolbox", "d3d11va", "dxva2", "drm")

#: (device type, codec) -> why that hardware decoder failed, for this process. Probing a
#: device opens and decodes the file once; a kiosk opens a file per item, and on a machine
#: without the devices (FFmpeg builds list cuda, qsv, drm whether or not one exists) that
#: was three extra opens each time (23 s under load 20 against 4.4 s with
#: ``hwaccel="none"``, session 4's playback profile). A failure is remembered; a success
#: is probed again, since it costs nothing extra (the probe's open is the decode's).
_HWACCEL_FAILURES: dict[tuple[str, str], str] = {}
_HWACCEL_FAILURES_LOCK = threading.Lock()


@dataclass(frozen=True, slots=True)
class VideoInfo:
    """What :func:`probe_video` found out about a video file.

    Attributes
    ----------
    path : str
        The file.
    width, height : int
        Display size in pixels, after the rotation.
    coded_width, coded_height : int
        Size of the decoded pictures in pixels, before the rotation.
    fps : Fraction
        Average frame rate, frames per second (the stream's ``avg_frame_rate``, else
        frames / duration).
    time_base : Fraction
        Seconds per pts tick of the video stream.
    duration_s : float | None
        Duration of the video stream in seconds, when the container says.
    frame_count : int | None
        Number of frames when the container records it exactly (MP4/MOV do), else None.
    codec : str
        Decoder name (``"h264"``, ``"hevc"``, ``"ffv1"``, ...).
    pix_fmt : str
        Decoded pixel format (``"yuv420p"``, ``"yuv420p10le"``, ...).
    bit_depth : int
        Bits per sample of the first component.
    matrix : str
        Y'CbCr matrix: ``"bt709"``, ``"bt601"``, ``"bt2020"``, ``"smpte240m"``, ``"fcc"``
        or ``"rgb"``. Untagged streams get BT.709 at 720 rows and above, else BT.601
        (the usual HD/SD convention).
    full_range : bool
        True for "pc" range (0-255), False for "tv" range (16-235 luma).
    rotation : int
        Counter-clockwise quarter turns to apply for display, degrees: 0, 90, 180, 270.
    variable_frame_rate : bool
        True when the first ~30 frame intervals differ by more than a tick and 2 %, or
        the stream's real base rate and average rate disagree.
    has_audio : bool
        Whether the file has an audio stream.
    audio_codec : str | None
        That stream's codec name.
    """

    path: str
    width: int
    height: int
    coded_width: int
    coded_height: int
    fps: Fraction
    time_base: Fraction
    duration_s: float | None
    frame_count: int | None
    codec: str
    pix_fmt: str
    bit_depth: int
    matrix: str
    full_range: bool
    rotation: int
    variable_frame_rate: bool
    has_audio: bool
    audio_codec: str | None

    @property
    def colour_range(self) -> str:
        """``"pc"`` (full) or ``"tv"`` (limited)."""
        return "pc" if self.full_range else "tv"


@dataclass(slots=True)
class VideoFrame:
    """One decoded frame.

    Attributes
    ----------
    index : int
        Position of the frame in this read, from 0 (with ``start_s`` the first frame read
        is 0; with ``fps`` it counts output instants).
    pts_s : float
        Presentation time in seconds from the stream start (exact: ``pts * time_base``;
        with ``fps`` resampling, the output instant).
    duration_s : float
        Seconds until the next frame (with ``fps``: ``1 / fps``).
    rgb : NDArray[np.uint8] | None
        ``(H, W, 3)`` RGB, display orientation, with ``output="rgb"``.
    planes : tuple[NDArray[np.uint8], NDArray[np.uint8], NDArray[np.uint8]] | None
        ``(Y, U, V)``, coded orientation, with ``output="planes"`` (shapes in the module
        docstring).
    pix_fmt : str | None
        ``"yuv420p"`` or ``"yuv444p"`` for planes, None for RGB.
    matrix : str
        The Y'CbCr matrix of the planes (and the one used to make ``rgb``).
    full_range : bool
        Whether the planes use the full 0-255 range.
    rotation : int
        Counter-clockwise degrees to turn the planes for display (already applied to
        ``rgb``).
    """

    index: int
    pts_s: float
    duration_s: float
    rgb: NDArray[np.uint8] | None = None
    planes: tuple[NDArray[np.uint8], NDArray[np.uint8], NDArray[np.uint8]] | None = None
    pix_fmt: str | None = None
    matrix: str = "bt709"
    full_range: bool = False
    rotation: int = 0


# --------------------------------------------------------------------------- opening


def _open_input(path: str | os.PathLike[str], **options: Any) -> tuple[Any, Any]:
    """Open a file and return (container, its first video stream); InputError otherwise."""
    file = Path(path)
    if not file.exists():
        raise InputError("no such file", path=str(file))
    if file.is_dir():
        raise InputError("is a folder, not a video file", path=str(file))
    if not file.is_file():  # FFmpeg would block on a FIFO and read a device for ever
        raise InputError("not a regular file (a device, pipe or socket)", path=str(file))
    if file.stat().st_size == 0:
        raise InputError("is empty (0 bytes), not a video", path=str(file))
    try:
        container = av.open(str(file), mode="r", **options)
    except av.error.EOFError as error:
        raise InputError(
            "ends before any video frame (an empty or cut-short video)", path=str(file)
        ) from error
    except av.error.FFmpegError as error:
        hint = ""
        if file.suffix.lower() in (".mp4", ".mov", ".m4v") and file.stat().st_size > 1024:
            # MP4's index (the moov box) is usually written last: a cut file loses it.
            hint = "; an MP4 cut short before its index cannot be read"
        raise InputError(
            f"not a readable video ({_ffmpeg_reason(error)}{hint})", path=str(file)
        ) from error
    if not container.streams.video:
        container.close()
        raise InputError("has no video stream", path=str(file))
    stream = container.streams.video[0]
    width = stream.codec_context.width
    height = stream.codec_context.height
    if width * height > MAX_INPUT_PIXELS:
        container.close()
        raise InputError(
            f"frames are {width}x{height}, over the {MAX_INPUT_PIXELS / 1e6:.0f} MP input "
            "limit: downscale it first",
            path=str(file),
        )
    # Let FFmpeg decode with threads: frame order and timestamps are unaffected.
    stream.thread_type = "AUTO"
    return container, stream


def _ffmpeg_reason(error: BaseException) -> str:
    """FFmpeg's own words for an error, without the errno and file name decoration."""
    text = getattr(error, "strerror", None) or str(error)
    return " ".join(str(text).split())


def _rotation_of(frame: Any) -> int:
    """The frame's display rotation, counter-clockwise degrees rounded to 0/90/180/270."""
    try:
        angle = float(frame.rotation)
    except (AttributeError, TypeError, ValueError):
        return 0
    if not math.isfinite(angle):
        return 0
    return round(angle / 90.0) % 4 * 90


def _matrix_of(frame: Any) -> str:
    """The frame's Y'CbCr matrix name; untagged: BT.709 from 720 rows up, else BT.601."""
    if frame.format.name.startswith(("gbr", "rgb", "bgr")):
        return "rgb"
    name = _MATRIX_NAMES.get(int(frame.colorspace))
    if name is None or name == "rgb":
        return "bt709" if frame.height >= 720 else "bt601"
    return name


def _full_range_of(frame: Any) -> bool:
    """Whether the frame's samples use the full range (JPEG/"pc"); untagged means "tv"."""
    return int(frame.color_range) == 2 or frame.format.name.startswith("yuvj")


def _bit_depth_of(pix_fmt: str) -> int:
    try:
        return int(av.VideoFormat(pix_fmt).components[0].bits)
    except (ValueError, IndexError, av.error.FFmpegError):
        return 8


# --------------------------------------------------------------------------- probe


def probe_video(path: str | os.PathLike[str]) -> VideoInfo:
    """Describe a video file; decodes its first frame to prove it has one.

    Parameters
    ----------
    path
        Any file FFmpeg (through PyAV) reads: MP4, MKV, MOV, WebM, AVI, MPEG-TS, ...

    Returns
    -------
    VideoInfo
        Sizes, rate, time base, duration, frame count, codec, colour, rotation, VFR flag,
        audio.

    Raises
    ------
    InputError
        Missing, empty or unreadable file; no video stream; no decodable frame; frames
        over the input size limit.
    """
    container, stream = _open_input(path)
    with container:
        pts_ticks: list[int] = []
        first = None
        try:
            for packet in container.demux(stream):
                if first is None:
                    for frame in packet.decode():
                        first = frame
                        break
                if packet.pts is not None:
                    pts_ticks.append(packet.pts)
                if first is not None and len(pts_ticks) > _VFR_PROBE_FRAMES:
                    break
            if first is None:
                for frame in stream.decode(None):
                    first = frame
                    break
        except av.error.FFmpegError as error:
            if first is None:
                raise InputError(
                    f"no decodable video frame ({_ffmpeg_reason(error)})", path=str(path)
                ) from error
        if first is None:
            raise InputError("has no decodable video frame", path=str(path))
        time_base = Fraction(stream.time_base) if stream.time_base else Fraction(1, 90000)
        duration_s = _expected_end_s(container, stream, time_base, int(stream.start_time or 0))
        if duration_s is None and container.duration:
            duration_s = container.duration / 1_000_000
        frame_count = int(stream.frames) if stream.frames else None
        fps = _average_fps(stream, frame_count, duration_s)
        rotation = _rotation_of(first)
        coded_w, coded_h = int(first.width), int(first.height)
        width, height = (coded_h, coded_w) if rotation in (90, 270) else (coded_w, coded_h)
        audio = container.streams.audio[0] if container.streams.audio else None
        return VideoInfo(
            path=str(path),
            width=width,
            height=height,
            coded_width=coded_w,
            coded_height=coded_h,
            fps=fps,
            time_base=time_base,
            duration_s=duration_s,
            frame_count=frame_count,
            codec=stream.codec_context.name,
            pix_fmt=first.format.name,
            bit_depth=_bit_depth_of(first.format.name),
            matrix=_matrix_of(first),
            full_range=_full_range_of(first),
            rotation=rotation,
            variable_frame_rate=_looks_variable(pts_ticks, stream),
            has_audio=audio is not None,
            audio_codec=audio.codec_context.name if audio is not None else None,
        )


def _average_fps(stream: Any, frame_count: int | None, duration_s: float | None) -> Fraction:
    rate = stream.average_rate or stream.guessed_rate or stream.base_rate
    if rate:
        return Fraction(rate)
    if frame_count and duration_s:
        return Fraction(frame_count / duration_s).limit_denominator(1001)
    return Fraction(0)


def _looks_variable(pts_ticks: Sequence[int], stream: Any) -> bool:
    """VFR when the first frame intervals differ by more than one tick and 2 %.

    One tick of slack allows rates that do not divide the time base (30000/1001 fps in a
    1/1000 time base alternates 33 and 34 ms); 2 % allows rounding of coarse bases.
    """
    ticks = sorted(set(pts_ticks))
    deltas = np.diff(np.asarray(ticks, dtype=np.int64))
    if deltas.size >= 2:
        spread = int(deltas.max() - deltas.min())
        return spread > max(1, 0.02 * float(np.median(deltas)))
    base, average = stream.base_rate, stream.average_rate
    if base and average:
        return abs(float(base) - float(average)) > 0.02 * float(base)
    return False


# --------------------------------------------------------------------------- decoding


@dataclass(slots=True)
class _Decoded:
    """A decoded PyAV frame with its exact time."""

    frame: Any
    pts_s: float
    duration_s: float


class _StreamBroken(Exception):
    """Internal: decoding stopped before the end of the stream (carries the reason).

    ``truncated``: frames decoded before the stream broke or ended early, and they are
    good (raised to callers as :class:`~lfd.errors.StreamBrokenError`).
    """

    def __init__(self, reason: str, *, truncated: bool = False):
        super().__init__(reason)
        self.truncated = truncated


@dataclass(slots=True)
class _DecodeControl:
    """What a decoding thread's consumer asks of the decoder, and what it did (per reader).

    ``skip_nonref``: set by the consumer when it is behind; from the next packet on FFmpeg
    skips frames no other frame refers to (``AVDISCARD_NONREF``: the B frames of H.264 and
    HEVC that are not references), so their decoding costs nothing; cleared, it decodes
    every frame again (``AVDISCARD_DEFAULT``). ``packets``: non-empty packets sent to the
    decoder; ``packets_skippable``: those sent while skipping (a skipped frame is one of
    these that gave no picture); ``frames_skipped``: those of them known to have given none
    (a frame of a later time came out, or the pass ended), so frames still inside the
    decoder when a reader stops are not counted.
    """

    skip_nonref: bool = False
    packets: int = 0
    packets_skippable: int = 0
    frames_skipped: int = 0


def _decode_timed(
    container: Any,
    stream: Any,
    path: str,
    start_s: float | None,
    control: _DecodeControl | None = None,
) -> Iterator[_Decoded]:
    """Decode frames in presentation order with exact seconds; one frame of look-ahead.

    ``duration_s`` is the gap to the next frame's pts; for the last frame, its own
    duration, else the average frame interval. Raises :class:`_StreamBroken` with a
    one-line reason naming the last good frame when the stream breaks or ends early.

    ``control`` (a reader's :class:`_DecodeControl`) is read before each packet: while its
    ``skip_nonref`` is set, non-reference frames are skipped by FFmpeg. The frame threads
    take the setting with each packet (FFmpeg ``pthread_frame.c``,
    ``update_context_from_user``), so a change applies from the next packet on. Packets sent
    while skipping are left out of the corrupt-data check (no picture is expected of them),
    and a pass that ends while skipping may end up to :data:`_MAX_SKIPPED_RUN` frames early
    before it counts as cut short.
    """
    time_base = Fraction(stream.time_base) if stream.time_base else Fraction(1, 90000)
    origin = int(stream.start_time or 0)
    average = stream.average_rate or stream.guessed_rate
    nominal = 1.0 / float(average) if average else 0.04
    if start_s is not None and start_s > 0:
        target = origin + math.floor(start_s / time_base)
        try:
            # backward=True lands on the keyframe at or before the target; frames
            # between it and start_s are decoded and skipped by the caller.
            container.seek(target, stream=stream, backward=True, any_frame=False)
        except av.error.FFmpegError as error:
            raise _StreamBroken(
                f"cannot seek to {start_s:.3f} s ({_ffmpeg_reason(error)})"
            ) from error
    pending: _Decoded | None = None
    last_ticks: int | None = None
    decoded = 0
    expected_end = _expected_end_s(container, stream, time_base, origin)

    def timed(frame: Any) -> _Decoded | None:
        nonlocal last_ticks
        ticks = frame.pts if frame.pts is not None else frame.best_effort_timestamp
        if ticks is None:
            # No timestamp at all (raw streams): one nominal interval after the last.
            ticks = (last_ticks or origin) + (round(nominal / time_base) if last_ticks else 0)
        if last_ticks is not None and ticks <= last_ticks:
            return None  # a duplicate or out-of-order timestamp: not a new picture
        last_ticks = ticks
        own = float(frame.duration * time_base) if frame.duration else nominal
        return _Decoded(frame, float((ticks - origin) * time_base), own)

    def describe_last() -> str:
        if pending is None:
            return "before the first frame"
        return f"after frame {decoded - 1} at {pending.pts_s:.3f} s"

    def flush_decoder() -> Iterator[_Decoded]:
        # Frames still inside the decoder (reordering delay) are good: take them.
        with contextlib.suppress(av.error.FFmpegError):
            for frame in stream.decode(None):
                item = timed(frame)
                if item is not None:
                    yield item

    packet_ticks: set[int] = set()
    frame_ticks: set[int] = set()
    corrupt_ticks: set[int] = set()
    skipping = False
    sent_skipping: set[int] = set()  # pts of packets sent while skipping, not yet out
    if control is not None:  # a rewound stream keeps its context: start from decoding all
        stream.codec_context.skip_frame = "DEFAULT"

    def settle_skipped(ticks: int | None) -> None:
        # Frames come out in presentation order: a packet sent while skipping whose time is
        # before a frame that came out (or any, at the end) gave no picture: it was skipped.
        if control is None or not sent_skipping:
            return
        gone = [t for t in sent_skipping if ticks is None or t < ticks]
        sent_skipping.difference_update(gone)
        control.frames_skipped += len(gone)

    try:
        for packet in container.demux(stream):
            if control is not None and control.skip_nonref != skipping:
                skipping = control.skip_nonref
                stream.codec_context.skip_frame = "NONREF" if skipping else "DEFAULT"
            if packet.size and control is not None:
                control.packets += 1
                control.packets_skippable += skipping
                if skipping and packet.pts is not None:
                    sent_skipping.add(packet.pts)
            if packet.size and packet.pts is not None and not packet.is_discard and not skipping:
                packet_ticks.add(packet.pts)
            for frame in packet.decode():
                item = timed(frame)
                if item is None:
                    continue
                if frame.is_corrupt:  # concealed errors: a damaged picture, not a frame
                    corrupt_ticks.add(last_ticks)  # type: ignore[arg-type]
                frame_ticks.add(last_ticks)  # type: ignore[arg-type]
                sent_skipping.discard(last_ticks)  # type: ignore[arg-type]
                settle_skipped(last_ticks)
                if pending is not None:
                    pending.duration_s = item.pts_s - pending.pts_s
                    yield pending
                    decoded += 1
                pending = item
    except av.error.FFmpegError as error:
        for item in flush_decoder():
            if pending is not None:
                pending.duration_s = item.pts_s - pending.pts_s
                yield pending
                decoded += 1
            pending = item
        if pending is not None:
            yield pending
            decoded += 1
        raise _StreamBroken(
            f"stream broken {describe_last()} ({_ffmpeg_reason(error)})", truncated=True
        ) from error
    settle_skipped(None)  # the decoder is drained: what did not come was skipped
    if pending is None:
        if start_s is None:
            raise _StreamBroken("has no decodable video frame")
        return
    yield pending
    decoded += 1
    end = pending.pts_s + pending.duration_s
    slack = max(1.5 * nominal, 0.1)
    if skipping:  # the last frames may have been skipped on purpose: at most a run of B
        slack += _MAX_SKIPPED_RUN * nominal  # frames, never a cut-off tail longer than that
    if expected_end is not None and end < expected_end - slack:
        raise _StreamBroken(
            f"stream ends early: last good frame {decoded - 1} at {pending.pts_s:.3f} s, "
            f"the container says {expected_end:.3f} s (truncated file?)",
            truncated=True,
        )
    # Packets the decoder returned no picture for: corrupt data it dropped. (The
    # decoder's own frames carry their packets' pts, so the sets match on good files.)
    missing = sorted((packet_ticks - frame_ticks) | corrupt_ticks)
    if missing:
        first = float((missing[0] - origin) * time_base)
        raise _StreamBroken(
            f"corrupt video data: {len(missing)} of {len(packet_ticks)} frames could not be "
            f"decoded cleanly, the first at {first:.3f} s"
        )


def _expected_end_s(container: Any, stream: Any, time_base: Fraction, origin: int) -> float | None:
    """Where the container says the video stream ends, seconds from its start."""
    if stream.duration:
        return float(stream.duration * time_base)
    tagged = _tag_duration_s(stream.metadata.get("DURATION") or stream.metadata.get("duration"))
    if tagged is not None:
        return tagged
    if container.duration and len(container.streams) == 1:
        # The container's duration covers every stream; it is the video's only when
        # the video is all there is.
        start = (container.start_time or 0) / 1_000_000
        return container.duration / 1_000_000 - (float(origin * time_base) - start)
    return None


def _tag_duration_s(text: str | None) -> float | None:
    """Matroska's per-track ``DURATION`` tag (``HH:MM:SS.nnnnnnnnn``) in seconds."""
    if not text:
        return None
    try:
        hours, minutes, seconds = str(text).split(":")
        return int(hours) * 3600 + int(minutes) * 60 + float(seconds)
    except ValueError:
        return None


def _to_rgb(frame: Any, matrix: str, full_range: bool, rotation: int) -> NDArray[np.uint8]:
    """``(H, W, 3)`` RGB in display orientation, converted with the frame's own matrix."""
    if matrix == "rgb":
        rgb = frame.to_ndarray(format="rgb24")
    else:
        rgb = frame.to_ndarray(
            format="rgb24",
            src_colorspace=_SWS_COLORSPACE.get(matrix, "ITU709"),
            src_color_range="JPEG" if full_range else "MPEG",
            dst_color_range="JPEG",
        )
    if rotation:
        rgb = np.ascontiguousarray(np.rot90(rgb, k=rotation // 90))
    return rgb


def _plane_array(plane: Any, width: int, height: int, *, copy: bool = True) -> NDArray[np.uint8]:
    """One 8-bit plane as a ``(height, width)`` array: contiguous (a copy, line padding
    removed), or with ``copy=False`` a read-only view of the decoder's buffer (rows
    ``line_size`` apart; the view holds the PyAV plane, and the plane its frame, so the
    buffer is not reused while the view lives)."""
    rows = np.frombuffer(plane, dtype=np.uint8).reshape(-1, plane.line_size)[:height, :width]
    if not copy:
        rows.flags.writeable = False
        return rows
    return np.ascontiguousarray(rows)


def _to_planes(
    frame: Any, matrix: str, full_range: bool, *, copy: bool = True
) -> tuple[tuple[NDArray[np.uint8], NDArray[np.uint8], NDArray[np.uint8]], str, str, bool]:
    """(Y, U, V) uint8 planes, their layout, matrix and range.

    4:2:0 sources (any bit depth, NV12 from hardware decoders) give ``yuv420p``; every
    other layout gives ``yuv444p`` (RGB sources are converted with BT.709, full range).
    ``copy=False``: read-only views of the (decoded or converted) frame's buffers, no copy.
    """
    name = frame.format.name
    chroma_420 = name in ("yuv420p", "yuvj420p", "nv12", "nv21") or name.startswith(
        ("yuv420p1", "p010", "p016")
    )
    target = "yuv420p" if chroma_420 else "yuv444p"
    if matrix == "rgb":
        matrix, full_range = "bt709", True
        converted = frame.reformat(format=target, dst_colorspace="ITU709", dst_color_range="JPEG")
    elif name in (target, "yuvj420p" if chroma_420 else "yuvj444p"):
        converted = frame
    else:
        space = _SWS_COLORSPACE.get(matrix, "ITU709")
        colour_range = "JPEG" if full_range else "MPEG"
        converted = frame.reformat(
            format=target,
            src_colorspace=space,
            dst_colorspace=space,
            src_color_range=colour_range,
            dst_color_range=colour_range,
        )
    w, h = converted.width, converted.height
    cw, ch = ((w + 1) // 2, (h + 1) // 2) if target == "yuv420p" else (w, h)
    y = _plane_array(converted.planes[0], w, h, copy=copy)
    u = _plane_array(converted.planes[1], cw, ch, copy=copy)
    v = _plane_array(converted.planes[2], cw, ch, copy=copy)
    return (y, u, v), target, matrix, full_range


def _make_frame(
    decoded: _Decoded, index: int, output: Output, *, copy_planes: bool = True
) -> VideoFrame:
    """A :class:`VideoFrame` of the requested kind from a decoded PyAV frame (planes as
    read-only views of the decoder's buffers with ``copy_planes=False``)."""
    frame = decoded.frame
    matrix = _matrix_of(frame)
    full_range = _full_range_of(frame)
    rotation = _rotation_of(frame)
    if output == "rgb":
        return VideoFrame(
            index=index,
            pts_s=decoded.pts_s,
            duration_s=decoded.duration_s,
            rgb=_to_rgb(frame, matrix, full_range, rotation),
            matrix=matrix if matrix != "rgb" else "bt709",
            full_range=True if matrix == "rgb" else full_range,
            rotation=rotation,
        )
    planes, layout, matrix, full_range = _to_planes(frame, matrix, full_range, copy=copy_planes)
    return VideoFrame(
        index=index,
        pts_s=decoded.pts_s,
        duration_s=decoded.duration_s,
        planes=planes,
        pix_fmt=layout,
        matrix=matrix,
        full_range=full_range,
        rotation=rotation,
    )


def _check_output(output: str) -> None:
    if output not in ("rgb", "planes"):
        raise ValueError(f"output must be 'rgb' or 'planes', not {output!r}")


def read_frames(
    path: str | os.PathLike[str],
    *,
    output: Output = "rgb",
    start_s: float | None = None,
    end_s: float | None = None,
    fps: float | Fraction | None = None,
) -> Iterator[VideoFrame]:
    """Decode a video frame by frame, in presentation order, nothing dropped.

    Parameters
    ----------
    path
        Any video file FFmpeg reads.
    output
        ``"rgb"``: ``(H, W, 3)`` uint8 in display orientation. ``"planes"``: Y, U, V
        uint8 planes in coded orientation (see the module docstring).
    start_s, end_s
        Keep frames with ``start_s <= pts_s < end_s`` (seconds from the stream start;
        half a time-base tick of slack). Seeking is frame-accurate: to the keyframe at or
        before ``start_s``, then decoding forward and skipping the frames before it.
    fps
        Resample to this rate by timestamps: output frame ``k`` is at the instant
        ``t_k = t_0 + k / fps`` (``t_0`` = ``start_s``, else the first frame's pts) and
        shows the frame on screen then, i.e. the last frame with ``pts_s <= t_k``
        (frames are repeated or skipped; nothing is blended). Instants run while
        ``t_k < end_s`` and before the end of the last frame.

    Yields
    ------
    VideoFrame
        With ``index`` from 0 and exact ``pts_s``/``duration_s``.

    Raises
    ------
    InputError
        Unreadable file, no video stream, no decodable frame, frames over the size limit
        (before any frame); a stream that breaks mid-way (after the readable frames,
        naming the last good frame and its time).
    """
    _check_output(output)
    if fps is not None and not float(fps) > 0:
        raise ValueError(f"fps must be positive, not {fps!r}")
    if start_s is not None and end_s is not None and end_s <= start_s:
        raise ValueError(f"end_s ({end_s}) must be after start_s ({start_s})")
    container, stream = _open_input(path)
    tolerance = 0.5 * float(stream.time_base or Fraction(1, 90000))
    with container:
        source = _decode_timed(container, stream, str(path), start_s)
        try:
            if fps is None:
                index = 0
                for decoded in source:
                    if start_s is not None and decoded.pts_s < start_s - tolerance:
                        continue
                    if end_s is not None and decoded.pts_s >= end_s - tolerance:
                        break
                    yield _make_frame(decoded, index, output)
                    index += 1
            else:
                yield from _resample(source, output, Fraction(fps), start_s, end_s, tolerance)
        except _StreamBroken as broken:
            error_type = StreamBrokenError if broken.truncated else InputError
            raise error_type(str(broken), path=str(path)) from None


def _resample(
    source: Iterator[_Decoded],
    output: Output,
    fps: Fraction,
    start_s: float | None,
    end_s: float | None,
    tolerance: float,
) -> Iterator[VideoFrame]:
    """The frame on screen at each instant ``t_0 + k / fps`` (see :func:`read_frames`)."""
    step = 1 / fps
    t0: float | None = start_s
    k = 0
    shown: _Decoded | None = None
    shown_frame: VideoFrame | None = None

    def instant(k: int) -> float:
        assert t0 is not None
        return float(Fraction(t0).limit_denominator(10**9) + k * step)

    def emit(at: float) -> VideoFrame:
        nonlocal shown_frame
        assert shown is not None
        if shown_frame is None:
            shown_frame = _make_frame(shown, k, output)
            frame = shown_frame
        else:  # the same picture again: a copy, so callers may modify what they get
            frame = VideoFrame(
                index=k,
                pts_s=at,
                duration_s=float(step),
                rgb=None if shown_frame.rgb is None else shown_frame.rgb.copy(),
                planes=None
                if shown_frame.planes is None
                else tuple(p.copy() for p in shown_frame.planes),  # type: ignore[arg-type]
                pix_fmt=shown_frame.pix_fmt,
                matrix=shown_frame.matrix,
                full_range=shown_frame.full_range,
                rotation=shown_frame.rotation,
            )
        frame.index, frame.pts_s, frame.duration_s = k, at, float(step)
        return frame

    for decoded in source:
        if t0 is None:
            t0 = decoded.pts_s
        if decoded.pts_s > instant(k) + tolerance:
            # Every instant before this frame shows the previous one.
            while instant(k) < decoded.pts_s - tolerance:
                if end_s is not None and instant(k) >= end_s - tolerance:
                    return
                if shown is not None:
                    yield emit(instant(k))
                k += 1 if shown is not None else 0
                if shown is None:
                    break
        shown, shown_frame = decoded, None
    if shown is None:
        return
    stop = shown.pts_s + shown.duration_s
    if end_s is not None:
        stop = min(stop, end_s)
    while instant(k) < stop - tolerance:
        yield emit(instant(k))
        k += 1


# --------------------------------------------------------------------------- threaded


def _rewind(container: Any, stream: Any) -> bool:
    """Seek an open container back to its first frame for the next loop; False if it cannot.

    Seeking keeps the demuxer, the decoder and its threads (PyAV's ``seek`` flushes the
    decoder's buffers, so no frame of the previous pass comes out again); reopening the
    file instead stalled playback 0.5-0.7 s per pass of a short clip (docs/benchmarks.md,
    Audio and loops).
    """
    try:
        container.seek(int(stream.start_time or 0), stream=stream, backward=True, any_frame=False)
    except (av.error.FFmpegError, OSError, ValueError):
        return False
    return True


class ThreadedVideoReader:
    """Decode on a background thread into a bounded queue (for real-time playback).

    Parameters
    ----------
    path
        Any video file FFmpeg reads.
    output
        ``"planes"`` (default: Y, U, V for a GPU colour conversion) or ``"rgb"``.
    queue_frames
        Capacity of the queue, frames (at least 1).
    drop
        What happens when the consumer falls behind and the queue is full:
        ``"oldest"``: the oldest queued frame is discarded (counted in
        :attr:`frames_dropped`), so the consumer always gets the freshest frames and the
        decoder never waits; ``"none"``: the decoder waits for a free slot.
    hwaccel
        ``"auto"``: try the hardware decoders FFmpeg was built with (CUDA, VAAPI, QSV,
        ...) and fall back to software silently (:attr:`decoder_note` says why);
        ``"none"``: software; a device type name (``"cuda"``): that one, falling back
        the same way.
    loop
        Start again at the end, by seeking the open file back to its first frame (a file
        that cannot seek is reopened). Timestamps keep increasing across loops (each loop
        adds the end of the pass's last frame: its pts plus its duration), ``index`` too.
    fast_decode
        Decode for sampling, not for 1:1 viewing: FFmpeg skips the deblocking (loop)
        filter of every frame (``skip_loop_filter=all``). Blocking artefacts stay, and
        they accumulate along each group of pictures since the encoder's references were
        deblocked: see docs/playback.md for its measured cost and gain.
    decode_threads
        FFmpeg decoder threads (frame threads where the codec has them); None: FFmpeg's
        choice (one more than the cores).

    Attributes
    ----------
    frames_decoded, frames_dropped : int
        Counters, updated by the decoding thread.
    skip_nonref : bool
        Set by the consumer while it is behind: from the next packet on, FFmpeg skips the
        frames no other frame refers to (their decoding costs nothing); clear it to decode
        every frame again. Timestamps of the frames that come are exact either way.
    packets_read, frames_skipped : int
        Non-empty packets sent to the decoder, and the frames among them FFmpeg skipped
        while ``skip_nonref`` was set.
    error : str | None
        None while healthy and after a clean end; a one-line reason naming the file and
        the last good frame and time when the stream broke.
    info : VideoInfo
        The probe of the file (read at construction).

    Raises
    ------
    InputError
        At construction, for everything :func:`probe_video` refuses.

    Notes
    -----
    :meth:`get` returns the next frame, or None once the stream has ended (cleanly, or
    broken: check :attr:`error`) and the queue is empty.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        output: Output = "planes",
        queue_frames: int = 8,
        drop: DropPolicy = "oldest",
        hwaccel: str = "auto",
        loop: bool = False,
        fast_decode: bool = False,
        decode_threads: int | None = None,
    ) -> None:
        _check_output(output)
        if decode_threads is not None and not 1 <= decode_threads <= 64:
            raise ValueError(f"decode_threads must be 1 to 64, not {decode_threads}")
        if drop not in ("oldest", "none"):
            raise ValueError(f"drop must be 'oldest' or 'none', not {drop!r}")
        if queue_frames < 1:
            raise ValueError(f"queue_frames must be at least 1, not {queue_frames}")
        self.path = str(path)
        self.info = probe_video(path)
        self.output: Output = output
        self.drop: DropPolicy = drop
        self.loop = loop
        self.frames_decoded = 0
        self.frames_dropped = 0
        self.error: str | None = None
        self.fast_decode = fast_decode
        self.decode_threads = decode_threads
        self._control = _DecodeControl()
        self._capacity = queue_frames
        self._queue: deque[VideoFrame] = deque()
        self._lock = threading.Condition()
        self._stopping = False
        self._finished = False
        self._closed = False
        self._decoder = "software"
        self.decoder_note = ""
        self._options = self._choose_hwaccel(hwaccel)
        self._thread = threading.Thread(
            target=self._run, name=f"lfd-video-decoder:{Path(self.path).name}", daemon=True
        )
        self._thread.start()

    # -- decoder choice

    def _choose_hwaccel(self, hwaccel: str) -> dict[str, Any]:
        """Open options for the first hardware device that decodes this file, else {}."""
        if hwaccel == "none":
            self.decoder_note = "software decoding requested"
            return {}
        try:
            from av.codec.hwaccel import HWAccel, hwdevices_available
        except ImportError:
            self.decoder_note = "this PyAV has no hardware decoding API"
            return {}
        available = list(hwdevices_available())
        if hwaccel == "auto":
            candidates = [name for name in _HWACCEL_ORDER if name in available]
        elif hwaccel in available:
            candidates = [hwaccel]
        else:
            self.decoder_note = (
                f"hardware decoder '{hwaccel}' not in this FFmpeg build "
                f"(has: {', '.join(available) or 'none'})"
            )
            return {}
        reasons = []
        for name in candidates:
            key = (name, self.info.codec)
            with _HWACCEL_FAILURES_LOCK:
                known = _HWACCEL_FAILURES.get(key)
            if known is not None:
                reasons.append(f"{name}: {known}")
                continue
            options = {"hwaccel": HWAccel(device_type=name, allow_software_fallback=True)}
            reason = None
            try:
                container, stream = _open_input(self.path, **options)
                with container:
                    frame = next(container.decode(stream), None)
                    used = bool(stream.codec_context.is_hwaccel)
            except InputError as error:
                reason = error.problem
            except (av.error.FFmpegError, OSError) as error:
                reason = _ffmpeg_reason(error)
            else:
                if frame is not None and used:
                    self._decoder = f"hardware ({name})"
                    self.decoder_note = f"decoding on {name}"
                    return options
                reason = f"cannot decode {self.info.codec}"
            with _HWACCEL_FAILURES_LOCK:
                _HWACCEL_FAILURES[key] = reason
            reasons.append(f"{name}: {reason}")
        self.decoder_note = "software: " + (
            "; ".join(reasons) if reasons else "no hardware decoder in this FFmpeg build"
        )
        return {}

    @property
    def decoder(self) -> str:
        """``"hardware (<type>)"`` or ``"software"``."""
        return self._decoder

    @property
    def skip_nonref(self) -> bool:
        """Whether non-reference frames are skipped from the next packet on (see the class)."""
        return self._control.skip_nonref

    @skip_nonref.setter
    def skip_nonref(self, value: bool) -> None:
        self._control.skip_nonref = bool(value)  # one attribute store: read per packet

    @property
    def packets_read(self) -> int:
        """Non-empty packets sent to the decoder so far (every pass of a loop)."""
        return self._control.packets

    @property
    def frames_skipped(self) -> int:
        """Frames FFmpeg skipped while :attr:`skip_nonref` was set (every pass; exact: a
        frame still inside the decoder is not counted)."""
        return self._control.frames_skipped

    def _tune(self, stream: Any) -> None:
        """Apply ``fast_decode`` and ``decode_threads`` before the decoder opens."""
        if self.fast_decode:
            # AVOption of AVCodecContext (libavcodec/options_table.h); h264, hevc, vp9, ...
            # read it per frame; decoders without a loop filter ignore it.
            stream.codec_context.options = {"skip_loop_filter": "all"}
        if self.decode_threads is not None:
            stream.codec_context.thread_count = self.decode_threads

    # -- the decoding thread

    def _run(self) -> None:
        offset = 0.0
        index = 0
        container = None
        try:
            while not self._stopping:
                if container is None:
                    container, stream = _open_input(self.path, **self._options)
                    self._tune(stream)
                count = 0
                end = offset
                for decoded in _decode_timed(container, stream, self.path, None, self._control):
                    if self._stopping:
                        return
                    decoded.pts_s += offset
                    # Planes are views of the decoder's buffers: a frame the consumer drops
                    # was never copied (17 MB a 3360x3360 4:2:0 frame).
                    frame = _make_frame(decoded, index, self.output, copy_planes=False)
                    index += 1
                    count += 1
                    end = decoded.pts_s + decoded.duration_s
                    if not self._put(frame):
                        return
                if not self.loop or count == 0:
                    return
                offset = end
                if not _rewind(container, stream):
                    container.close()
                    container = None
        except _StreamBroken as broken:
            self.error = f"{self.path}: {broken}"
        except InputError as error:
            self.error = str(error)
        except Exception as error:  # the thread must report, never die silently
            self.error = f"{self.path}: decoding failed ({type(error).__name__}: {error})"
        finally:
            if container is not None:
                with contextlib.suppress(Exception):
                    container.close()
            with self._lock:
                self._finished = True
                self._lock.notify_all()

    def _put(self, frame: VideoFrame) -> bool:
        """Queue a frame under the drop policy; False when the reader is closing."""
        with self._lock:
            if self.drop == "none":
                while len(self._queue) >= self._capacity and not self._stopping:
                    self._lock.wait(0.1)
            if self._stopping:
                return False
            if len(self._queue) >= self._capacity:
                self._queue.popleft()
                self.frames_dropped += 1
            self._queue.append(frame)
            self.frames_decoded += 1
            self._lock.notify_all()
            return True

    # -- the consumer's side

    def get(self, timeout: float | None = None) -> VideoFrame | None:
        """The next frame; None once the stream has ended and the queue is empty.

        Parameters
        ----------
        timeout
            Seconds to wait for a frame; None waits as long as the stream lasts.

        Raises
        ------
        LfdTimeoutError
            No frame arrived within ``timeout`` while the stream is still going.
        """
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._lock:
            while not self._queue:
                if self._finished or self._closed:
                    return None
                remaining = None if deadline is None else deadline - time.monotonic()
                if remaining is not None and remaining <= 0:
                    raise LfdTimeoutError(
                        f"{self.path}: no decoded frame within {timeout:.3f} s", timeout=timeout
                    )
                self._lock.wait(remaining)
            frame = self._queue.popleft()
            self._lock.notify_all()
            return frame

    @property
    def ended(self) -> bool:
        """True once decoding has finished and every queued frame was taken."""
        with self._lock:
            return self._finished and not self._queue

    def __iter__(self) -> Iterator[VideoFrame]:
        while (frame := self.get()) is not None:
            yield frame

    def close(self, timeout: float = 1.0) -> None:
        """Stop the decoding thread (joined within ``timeout`` s); idempotent."""
        with self._lock:
            self._stopping = True
            self._closed = True
            self._queue.clear()
            self._lock.notify_all()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout)

    def __enter__(self) -> ThreadedVideoReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            self.close(timeout=0.0)


# --------------------------------------------------------------------------- writing


def refuse_overwrite(output: str | os.PathLike[str], *inputs: str | os.PathLike[str]) -> None:
    """Raise InputError when ``output`` is the same file as any of ``inputs``.

    Compares resolved paths, and :func:`os.path.samefile` where both exist (hard links,
    bind mounts).
    """
    target = Path(output).resolve()
    for source in inputs:
        if source is None:
            continue
        resolved = Path(source).resolve()
        same = resolved == target
        if not same and target.exists() and resolved.exists():
            same = os.path.samefile(target, resolved)
        if same:
            raise InputError(
                "output would overwrite the input: choose another name", path=str(output)
            )


class VideoWriter:
    """Write a video atomically: a temporary file beside it, renamed on :meth:`close`.

    Parameters
    ----------
    path
        Destination; the extension picks the container (``.mp4``, ``.mkv``, ``.mov``,
        ...). Frames go to ``.<name>.tmp-<pid>-<random><ext>`` in the same folder, which
        becomes ``path`` only when :meth:`close` succeeds; an exception (or Ctrl-C)
        inside the ``with`` block removes it and leaves ``path`` untouched.
    width, height
        Frame size, pixels (4:2:0 and 4:2:2 need even sizes).
    fps
        Nominal frame rate; frames written without ``pts_s`` are ``1 / fps`` apart.
    time_base
        Seconds per pts tick (default ``1 / fps``; pass e.g. ``Fraction(1, 90000)`` for
        variable frame rate). One of ``fps`` and ``time_base`` is required.
    codec
        A name in :data:`VIDEO_CODECS` (``"h264"`` = x264, ``"hevc"`` = x265, ``"ffv1"``
        lossless).
    pix_fmt
        ``"yuv420p"``, ``"yuv422p"``, ``"yuv444p"`` (x264: High 4:4:4), the 10-bit forms,
        or ``"rgb24"`` (RGB without a matrix: x264rgb, x265 gbrp, ffv1 bgr0).
    crf, preset
        Encoder quality and speed (x264/x265 ``crf``, ``preset``); None: the encoder's
        defaults.
    audio_from
        A file whose audio stream is copied (remuxed, not re-encoded) when the container
        holds that codec, else re-encoded to AAC, else skipped with an
        :class:`~lfd.errors.LfdWarning`. The span ``audio_start_s .. audio_end_s`` of
        the source is copied, shifted so ``audio_start_s`` lands at output time 0.
    matrix, full_range
        Y'CbCr matrix (``"bt709"``, ``"bt601"``, ``"bt2020"``) and range used for the RGB
        to YUV conversion, and tagged on the stream.
    rotation
        Counter-clockwise display rotation to record in the container, degrees.
    threads
        Encoder threads (0: the encoder's choice; x264 takes 1.5 per core).
    lookahead
        Frames the encoder's rate control looks ahead (x264 ``rc-lookahead``, x265
        ``rc-lookahead``; None: the preset's, 40 for ``medium``). Each costs a frame and
        its quarter-size analysis copies: about 32 MB at 3360×3360 in x264, so the preset
        default alone holds 1.3 GB there.

    Raises
    ------
    InputError
        Unknown codec, a pix_fmt the codec cannot store, a codec the container cannot
        hold, an output that is the audio source, frames over the size limit.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        width: int,
        height: int,
        fps: float | Fraction | None = None,
        time_base: Fraction | None = None,
        codec: str = "h264",
        pix_fmt: str = "yuv420p",
        crf: int | None = None,
        preset: str | None = None,
        audio_from: str | os.PathLike[str] | None = None,
        audio_start_s: float = 0.0,
        audio_end_s: float | None = None,
        matrix: str = "bt709",
        full_range: bool = False,
        rotation: int = 0,
        threads: int = 0,
        lookahead: int | None = None,
    ) -> None:
        self.path = Path(path)
        if codec not in VIDEO_CODECS:
            raise InputError(
                f"unknown video codec '{codec}' (valid: {', '.join(VIDEO_CODECS)})",
                path=str(path),
            )
        encoder = VIDEO_CODECS[codec]
        if pix_fmt not in _WRITER_PIX_FMTS[encoder]:
            raise InputError(
                f"codec '{codec}' cannot store pix_fmt '{pix_fmt}' "
                f"(valid: {', '.join(_WRITER_PIX_FMTS[encoder])})",
                path=str(path),
            )
        if matrix not in _MATRIX_CODES:
            raise ValueError(f"matrix must be one of {', '.join(_MATRIX_CODES)}, not {matrix!r}")
        if width < 1 or height < 1:
            raise ValueError(f"frame size must be positive, not {width}x{height}")
        if width * height > MAX_INPUT_PIXELS:
            raise InputError(
                f"frames of {width}x{height} exceed the {MAX_INPUT_PIXELS / 1e6:.0f} MP limit",
                path=str(path),
            )
        if pix_fmt.startswith(("yuv420", "yuv422")) and (
            width % 2 or (height % 2 and pix_fmt.startswith("yuv420"))
        ):
            raise InputError(
                f"{pix_fmt} needs an even frame size, not {width}x{height} (use yuv444p)",
                path=str(path),
            )
        if fps is None and time_base is None:
            raise ValueError("give fps or time_base")
        if lookahead is not None and not 0 <= lookahead <= 250:
            raise ValueError(f"lookahead must be 0 to 250 frames, not {lookahead!r}")
        self.lookahead = lookahead
        if audio_from is not None:
            refuse_overwrite(path, audio_from)
        self.width, self.height = int(width), int(height)
        self.codec, self.pix_fmt = codec, pix_fmt
        self.fps = Fraction(fps).limit_denominator(1_000_000) if fps is not None else None
        self.time_base = Fraction(time_base) if time_base is not None else 1 / self.fps
        self.matrix, self.full_range = matrix, full_range
        self.frames_written = 0
        self._last_ticks: int | None = None
        self._next_s = 0.0
        self._closed = False
        if not self.path.parent.is_dir():
            raise InputError("folder does not exist", path=str(self.path.parent))
        self.temporary = self.path.with_name(
            f".{self.path.stem}.tmp-{os.getpid()}-{secrets.token_hex(3)}{self.path.suffix}"
        )
        try:
            self._container = av.open(str(self.temporary), mode="w")
        except (av.error.FFmpegError, ValueError) as error:
            raise InputError(
                f"cannot write a video with this extension ({_ffmpeg_reason(error)})",
                path=str(path),
            ) from error
        try:
            self._stream = self._add_video_stream(encoder, pix_fmt, crf, preset, rotation, threads)
            self._audio = (
                _AudioCopier(self._container, audio_from, audio_start_s, audio_end_s, self.path)
                if audio_from is not None
                else None
            )
        except BaseException:
            self._discard()
            raise

    def _add_video_stream(
        self,
        encoder: str,
        pix_fmt: str,
        crf: int | None,
        preset: str | None,
        rotation: int,
        threads: int,
    ) -> Any:
        if pix_fmt == "rgb24":
            encoder, coded_format = _RGB_ENCODER_FORMAT[encoder]
        else:
            coded_format = pix_fmt
        if encoder not in av.codecs_available:
            raise InputError(f"this FFmpeg build has no {encoder} encoder", path=str(self.path))
        supported = self._container.supported_codecs
        if (
            supported
            and encoder.removeprefix("lib")
            .replace("x264rgb", "h264")
            .replace("x264", "h264")
            .replace("x265", "hevc")
            not in supported
        ):
            raise InputError(
                f"the {self.path.suffix or 'extensionless'} container cannot hold {self.codec} "
                "video (use .mkv)",
                path=str(self.path),
            )
        options: dict[str, str] = {}
        if crf is not None:
            options["crf"] = str(int(crf))
        if preset is not None:
            options["preset"] = str(preset)
        if encoder == "libx265":
            options["x265-params"] = "log-level=error" + (
                f":rc-lookahead={self.lookahead}" if self.lookahead is not None else ""
            )
        elif self.lookahead is not None and encoder.startswith("libx264"):
            options["rc-lookahead"] = str(self.lookahead)
        stream = self._container.add_stream(encoder, options=options)
        stream.width, stream.height = self.width, self.height
        stream.pix_fmt = coded_format
        stream.codec_context.time_base = self.time_base
        stream.time_base = self.time_base
        if self.fps is not None:
            stream.codec_context.framerate = self.fps
        stream.thread_type = "AUTO"
        if threads:
            stream.codec_context.thread_count = threads
        if pix_fmt != "rgb24":
            code = _MATRIX_CODES[self.matrix]
            stream.codec_context.colorspace = code
            stream.codec_context.color_primaries = code if code != 6 else 6
            stream.codec_context.color_trc = 1 if code != 9 else 14
            stream.codec_context.color_range = 2 if self.full_range else 1
        if rotation % 360:
            stream.set_display_rotation(int(rotation) % 360)
        self._coded_format = coded_format
        return stream

    def write(self, rgb: NDArray[np.uint8], pts_s: float | None = None) -> None:
        """Encode one ``(height, width, 3)`` uint8 RGB frame shown at ``pts_s`` seconds.

        ``pts_s`` is rounded to the time base; it must increase from frame to frame.
        Without it, the frame follows the previous one by ``1 / fps``.

        Raises
        ------
        ValueError
            Wrong shape or dtype, or a pts not after the previous frame's.
        """
        if self._closed:
            raise ValueError("write() on a closed VideoWriter")
        image = np.asarray(rgb)
        if image.shape != (self.height, self.width, 3) or image.dtype != np.uint8:
            raise ValueError(
                f"frame must be ({self.height}, {self.width}, 3) uint8, "
                f"not {image.shape} {image.dtype}"
            )
        if pts_s is None:
            if self.fps is None:
                raise ValueError("pts_s is required when the writer has no fps")
            pts_s = self._next_s
        ticks = round(Fraction(pts_s).limit_denominator(10**9) / self.time_base)
        if self._last_ticks is not None and ticks <= self._last_ticks:
            raise ValueError(
                f"pts_s {pts_s:.6f} is not after the previous frame's "
                f"{float(self._last_ticks * self.time_base):.6f} (time base {self.time_base})"
            )
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(image), format="rgb24")
        if self._coded_format != "rgb24":
            if self.pix_fmt == "rgb24":
                frame = frame.reformat(format=self._coded_format)
            else:
                frame = frame.reformat(
                    format=self._coded_format,
                    src_colorspace=_SWS_COLORSPACE[self.matrix],
                    dst_colorspace=_SWS_COLORSPACE[self.matrix],
                    src_color_range="JPEG",
                    dst_color_range="JPEG" if self.full_range else "MPEG",
                )
        frame.pts = ticks
        frame.time_base = self.time_base
        interval = (
            1 / self.fps
            if self.fps
            else (ticks - self._last_ticks) * self.time_base
            if self._last_ticks is not None
            else self.time_base
        )
        self._last_ticks = ticks
        self._next_s = float(ticks * self.time_base + interval)
        for packet in self._stream.encode(frame):
            self._container.mux(packet)
        self.frames_written += 1
        if self._audio is not None:
            # Interleave: the audio up to this frame's time (the muxer orders the rest).
            self._audio.copy_until(float(ticks * self.time_base))

    def close(self) -> Path:
        """Flush the encoder, finish the file and rename it to ``path``; idempotent.

        Returns
        -------
        Path
            The finished file.
        """
        if self._closed:
            return self.path
        try:
            for packet in self._stream.encode(None):
                self._container.mux(packet)
            if self._audio is not None:
                # The audio stops where the last frame stops being shown.
                self._audio.copy_until(self._next_s if self.frames_written else 0.0, last=True)
                self._audio.close()
            self._container.close()
        except BaseException:
            self._discard()
            raise
        self._closed = True
        os.replace(self.temporary, self.path)
        return self.path

    def abort(self) -> None:
        """Drop everything written: the temporary file is removed, ``path`` untouched."""
        if not self._closed:
            self._discard()

    def _discard(self) -> None:
        self._closed = True
        if getattr(self, "_audio", None) is not None:
            with contextlib.suppress(Exception):
                self._audio.close()
        with contextlib.suppress(Exception):
            self._container.close()
        with contextlib.suppress(FileNotFoundError):
            self.temporary.unlink()

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, *exc: object) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def _muxer_accepts(format_name: str, source: str | os.PathLike[str]) -> bool:
    """Whether a muxer takes the source's audio packets as they are (header to trailer).

    FFmpeg's codec list for a muxer is lenient (MP4 lists big-endian PCM, then fails at
    the trailer), so a few real packets go through an in-memory file of that format.
    """
    try:
        with av.open(str(source), mode="r") as reader:
            template = reader.streams.audio[0]
            with av.open(io.BytesIO(), mode="w", format=format_name) as trial:
                stream = trial.add_stream_from_template(template)
                for count, packet in enumerate(reader.demux(template)):
                    if packet.size == 0 or packet.pts is None:
                        continue
                    packet.stream = stream
                    trial.mux(packet)
                    if count >= 3:
                        break
    except (av.error.FFmpegError, ValueError, OSError):
        return False
    return True


class _AudioCopier:
    """Copies (or re-encodes to AAC) a source's audio into an output container, in time."""

    def __init__(
        self,
        output: Any,
        source: str | os.PathLike[str],
        start_s: float,
        end_s: float | None,
        target: Path,
    ) -> None:
        self.start_s, self.end_s = float(start_s), end_s
        self._source = None
        self._packets: Iterator[Any] | None = None
        self._resampler = None
        self._encoder = None
        self._done = False
        self.mode = "none"
        self._held: Any = None
        try:
            source_container = av.open(str(source), mode="r")
        except (av.error.FFmpegError, OSError) as error:
            warnings.warn(
                f"{source}: audio not copied: cannot open ({_ffmpeg_reason(error)})",
                LfdWarning,
                stacklevel=3,
            )
            return
        if not source_container.streams.audio:
            source_container.close()
            return
        self._source = source_container
        self._in = source_container.streams.audio[0]
        self._in_base = Fraction(self._in.time_base)
        self._origin = int(self._in.start_time or 0)
        codec = self._in.codec_context.name
        supported = output.supported_codecs
        if codec in supported and _muxer_accepts(output.format.name, source):
            self._out = output.add_stream_from_template(self._in)
            self.mode = "copy"
        elif "aac" in supported:
            rate = self._in.codec_context.sample_rate or 48000
            self._out = output.add_stream("aac", rate=rate)
            # The default layout for the channel count: AAC refuses unordered layouts.
            source_layout = self._in.codec_context.layout
            channels = source_layout.nb_channels if source_layout else 2
            self._out.layout = _DEFAULT_LAYOUTS.get(channels, "stereo")
            channels = self._out.layout.nb_channels
            # 64 kbit/s per channel, within AAC's ceiling of 6144 bits per 1024 samples.
            self._out.bit_rate = min(64_000, 6 * rate) * channels
            self._resampler = av.AudioResampler(format="fltp", layout=self._out.layout, rate=rate)
            self.mode = "aac"
            warnings.warn(
                f"{target}: the container cannot hold {codec} audio; re-encoded to AAC",
                LfdWarning,
                stacklevel=3,
            )
        else:
            warnings.warn(
                f"{target}: audio not copied: the container holds neither {codec} nor AAC",
                LfdWarning,
                stacklevel=3,
            )
            self.close()
            return
        if start_s > 0:
            with contextlib.suppress(av.error.FFmpegError):
                source_container.seek(
                    self._origin + int(start_s / self._in_base), stream=self._in, backward=True
                )
        self._packets = source_container.demux(self._in)

    def copy_until(self, until_s: float, *, last: bool = False) -> None:
        """Mux source audio up to output time ``until_s``; ``last``: then stop for good."""
        if self._packets is None or self._done:
            return
        if last:
            self._copy(until_s)
            self._flush_encoder()
            self._done = True
            return
        self._copy(until_s)

    def _copy(self, until_s: float) -> None:
        try:
            while True:
                packet = self._held if self._held is not None else next(self._packets, None)
                self._held = None
                if packet is None:
                    self._flush_encoder()
                    self._done = True
                    return
                if packet.pts is None or packet.size == 0:
                    continue
                source_s = float((packet.pts - self._origin) * self._in_base)
                if self.start_s > 0 and source_s < self.start_s - 1e-6:
                    continue  # (from the very start, keep the codec's priming packets)
                if self.end_s is not None and source_s >= self.end_s:
                    self._flush_encoder()
                    self._done = True
                    return
                out_s = source_s - self.start_s
                if out_s >= until_s:
                    self._held = packet
                    return
                self._mux(packet, out_s)
        except av.error.FFmpegError as error:
            warnings.warn(
                f"audio copy stopped early ({_ffmpeg_reason(error)})", LfdWarning, stacklevel=3
            )
            self._done = True

    def _mux(self, packet: Any, out_s: float) -> None:
        if self.mode == "copy":
            shift = round(self.start_s / self._in_base) if self.start_s else 0
            packet.pts -= self._origin + shift
            if packet.dts is not None:
                packet.dts -= self._origin + shift
            packet.stream = self._out
            self._out.container.mux(packet)
            return
        for frame in packet.decode():
            frame.pts = None
            for resampled in self._resampler.resample(frame):
                for out in self._out.encode(resampled):
                    self._out.container.mux(out)

    def _flush_encoder(self) -> None:
        if self.mode == "aac" and self._packets is not None:
            for resampled in self._resampler.resample(None):
                for out in self._out.encode(resampled):
                    self._out.container.mux(out)
            for out in self._out.encode(None):
                self._out.container.mux(out)

    def close(self) -> None:
        if self._source is not None:
            with contextlib.suppress(Exception):
                self._source.close()
            self._source = None
