"""What an input to ``lfd play`` is: a quilt, an RGB-D picture or a native panel image, still or video.

Classification of one file (first rule that applies wins):

1. ``quilt=`` (``--quilt CxR[aASPECT]``): a quilt of that layout.
2. ``rgbd_side=`` (``--rgbd-side left|right``): an RGB-D frame with the depth on that side.
3. A ``_qs{cols}x{rows}a{aspect}`` tag in the file name (:func:`conversion.quilt.parse_quilt_name`).
4. A sidecar ``<file>.json`` beside it (``image.png.json``, ``clip.mp4.json``): one JSON
   object with the fields of a Looking Glass playlist item (LKG-Toolkit
   ``Toolkit-API/Bridge/Playlist.cs``, looking-glass-notes.md §5.5): ``cols``, ``rows``,
   ``aspect`` for a quilt, or ``isRGBD`` true with ``depth_loc`` (2 = depth right, 3 =
   depth left, the majority reading of the conflicting sources) and ``depth_inversion`` (0 =
   white is near, 1 = black is near). The EXIF-comment keys ``LKGColumns``, ``LKGRows``,
   ``LKGAspect`` (§5.1) are accepted for a quilt too. Unknown fields are ignored; a field of
   the wrong type, or ``depth_loc`` 0/1 (top/bottom, which the sources disagree on), is refused.
5. A frame exactly the panel's size: a native panel image, shown 1:1.
6. A frame one of whose halves is grey (R = G = B within :data:`GREY_TOLERANCE` on
   :data:`GREY_FRACTION` of its pixels away from the seam) while the other is not: an RGB-D frame, the grey
   half being the depth (white = near, the Looking Glass convention).

Anything else is refused with one line saying what it is and what was expected.

Videos are recognised by extension (:data:`VIDEO_EXTENSIONS`) and read through
:mod:`conversion.video_io` (PyAV, decoded on its own thread); stills through
:func:`conversion.imageio.read_image`. A folder is a playlist of its images and videos in
natural name order (``2.png`` before ``10.png``; hidden files skipped): see :func:`media_items`.

Public API
----------
- :func:`open_media` ``(path, *, quilt=None, rgbd_side=None, panel_size) -> MediaSource``
- :class:`MediaSource`: ``path, kind, layout, is_video, duration_s, frame_size,
  rgbd_side, rgbd_near, frame_rate``; :meth:`MediaSource.frames`,
  :meth:`MediaSource.take_ready`, :meth:`MediaSource.skip_nonref`, :meth:`MediaSource.close`,
  ``frames_dropped``, ``frames_decoded``, ``frames_skipped``, ``packets_read``, ``decoder``, ``error``, ``has_audio``.
- :class:`MediaFrame`: ``pts_s``, ``rgb`` and (for YUV uploads) ``video``.
- :func:`media_items` ``(path) -> list[Path]``; :func:`parse_quilt_option` ``("8x6a0.75")``.
- :data:`MEDIA_KINDS`, :data:`VIDEO_EXTENSIONS`.
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from conversion.quilt import QuiltLayout, parse_quilt_name
from lfd.errors import InputError

__all__ = [
    "GREY_FRACTION",
    "GREY_TOLERANCE",
    "MEDIA_KINDS",
    "VIDEO_EXTENSIONS",
    "MediaFrame",
    "MediaKind",
    "MediaSource",
    "media_items",
    "open_media",
    "parse_quilt_option",
]

MediaKind = Literal["quilt", "rgbd", "panel"]

#: What a media item can be.
MEDIA_KINDS: tuple[str, ...] = ("quilt", "rgbd", "panel")

#: File extensions read as video (lower case).
VIDEO_EXTENSIONS: frozenset[str] = frozenset(
    {".mp4", ".m4v", ".mov", ".mkv", ".webm", ".avi", ".mpg", ".mpeg", ".ts"}
)

#: Largest per-channel difference (8-bit codes) at which a pixel still counts as grey; video
#: compression moves chroma by a few codes (up to 15 measured on H.264 4:2:0 noise).
GREY_TOLERANCE = 16
#: Share of a half's pixels that must be grey for it to be a depth map. Each half is judged
#: without the eighth of its width nearest the seam or the edge, where 4:2:0 chroma bleeds.
GREY_FRACTION = 0.98

#: The decoder that worked for a file, ``(path, size, mtime) -> hwaccel`` (``"none"`` for
#: software), so a kiosk reopening the same video skips the hardware probing.
_HWACCEL_CHOICES: dict[tuple[str, int, int], str] = {}

#: The reader counters a source sums over its readers.
_READER_COUNTS = ("frames_decoded", "frames_dropped", "frames_skipped", "packets_read")

#: ``depth_loc`` of a Looking Glass playlist item -> our depth side (§5.5: 2 right, 3 left).
_DEPTH_LOC_SIDES = {2: "right", 3: "left"}


@dataclass(frozen=True, slots=True)
class MediaFrame:
    """One frame of a media item.

    Attributes
    ----------
    pts_s
        Presentation time from the item's start, seconds (0 for a still).
    rgb
        ``(H, W, 3)`` uint8 RGB, row 0 at the top; None when only YUV planes were decoded.
    video
        The decoder's :class:`conversion.video_io.VideoFrame` (planes for a GPU upload),
        or None for a still.
    """

    pts_s: float
    rgb: NDArray[np.uint8] | None
    video: Any = None


def parse_quilt_option(text: str) -> tuple[int, int, float | None]:
    """Read ``--quilt CxR`` (optionally ``CxRaASPECT``): ``(columns, rows, aspect or None)``.

    Raises
    ------
    InputError
        When the text is not of that form or a count is zero.

    Examples
    --------
    >>> parse_quilt_option("8x6a0.75")
    (8, 6, 0.75)
    >>> parse_quilt_option("5x9")
    (5, 9, None)
    """
    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*(?:a(\d+(?:\.\d+)?|\.\d+))?\s*", text)
    if match is None or int(match[1]) < 1 or int(match[2]) < 1:
        raise InputError(
            f"--quilt must be COLUMNSxROWS with an optional aASPECT (e.g. 8x6a0.75), not {text!r}"
        )
    return int(match[1]), int(match[2]), float(match[3]) if match[3] else None


def _natural_key(name: str) -> list[int | str]:
    return [int(part) if part.isdigit() else part.lower() for part in re.split(r"(\d+)", name)]


def _is_media_file(path: Path) -> bool:
    from conversion.imageio import READ_EXTENSIONS

    suffix = path.suffix.lower()
    return suffix in READ_EXTENSIONS or suffix in VIDEO_EXTENSIONS


def media_items(path: str | os.PathLike[str]) -> list[Path]:
    """The files an input stands for: itself, or a folder's images and videos in name order.

    Parameters
    ----------
    path
        A file or a folder.

    Returns
    -------
    list of Path
        One file, or the folder's image and video files (hidden files and sidecar
        ``.json`` files skipped) in natural name order (``2.png`` before ``10.png``).

    Raises
    ------
    InputError
        The path does not exist, or a folder holds no image or video.
    """
    item = Path(path)
    if item.is_dir():
        files = sorted(
            (
                entry
                for entry in item.iterdir()
                if entry.is_file() and not entry.name.startswith(".") and _is_media_file(entry)
            ),
            key=lambda entry: _natural_key(entry.name),
        )
        if not files:
            raise InputError("the folder holds no image or video to play", path=str(item))
        return files
    if not item.exists():
        raise InputError("no such file", path=str(item))
    return [item]


@dataclass(frozen=True, slots=True)
class _Sidecar:
    layout: tuple[int, int, float | None] | None = None
    rgbd_side: str | None = None
    rgbd_near: str = "white"


def _sidecar_number(data: dict[str, Any], names: tuple[str, ...], where: str) -> float | None:
    for name in names:
        if name in data:
            value = data[name]
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise InputError(f"field {name!r} must be a number, not {value!r}", path=where)
            if not math.isfinite(value) or value <= 0:
                raise InputError(f"field {name!r} must be positive, not {value!r}", path=where)
            return float(value)
    return None


def _read_sidecar(media: Path) -> _Sidecar | None:
    sidecar = media.with_name(media.name + ".json")
    if not sidecar.is_file():
        return None
    where = str(sidecar)
    try:
        data = json.loads(sidecar.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise InputError(f"sidecar is not readable JSON ({error})", path=where) from error
    if not isinstance(data, dict):
        raise InputError("sidecar must hold one JSON object", path=where)
    if data.get("isRGBD") in (True, 1, 1.0):
        location = data.get("depth_loc", 2)
        if location not in _DEPTH_LOC_SIDES:
            raise InputError(
                f"depth_loc {location!r} is not supported: 2 (depth right) or 3 (depth left)",
                path=where,
            )
        inversion = data.get("depth_inversion", 0)
        if inversion not in (0, 1):
            raise InputError(f"depth_inversion must be 0 or 1, not {inversion!r}", path=where)
        return _Sidecar(
            rgbd_side=_DEPTH_LOC_SIDES[int(location)],
            rgbd_near="white" if inversion == 0 else "black",
        )
    columns = _sidecar_number(data, ("cols", "columns", "LKGColumns"), where)
    rows = _sidecar_number(data, ("rows", "LKGRows"), where)
    aspect = _sidecar_number(data, ("aspect", "LKGAspect"), where)
    if columns is None and rows is None:
        return _Sidecar()
    if columns is None or rows is None or columns != int(columns) or rows != int(rows):
        raise InputError("a quilt sidecar needs whole-number 'cols' and 'rows'", path=where)
    return _Sidecar(layout=(int(columns), int(rows), aspect))


def _grey_share(half: NDArray[np.uint8]) -> float:
    margin = half.shape[1] // 8
    inner = half[:, margin : half.shape[1] - margin] if half.shape[1] > 2 * margin else half
    sample = inner[:: max(1, inner.shape[0] // 256), :: max(1, inner.shape[1] // 256)]
    sample = sample.astype(np.int16)
    spread = sample.max(axis=2) - sample.min(axis=2)
    return float(np.mean(spread <= GREY_TOLERANCE))


def _grey_half(frame: NDArray[np.uint8]) -> str | None:
    """``"right"``/``"left"`` when exactly that half of a side-by-side frame is grey."""
    width = frame.shape[1]
    if width < 2:
        return None
    left, right = frame[:, : width // 2], frame[:, width // 2 : 2 * (width // 2)]
    left_grey, right_grey = _grey_share(left) >= GREY_FRACTION, _grey_share(right) >= GREY_FRACTION
    if right_grey and not left_grey:
        return "right"
    if left_grey and not right_grey:
        return "left"
    return None


class MediaSource:
    """One media item, opened and classified: where its frames come from and what they are.

    Build it with :func:`open_media`. A still yields one frame; a video yields its frames
    from a decoder thread (:class:`conversion.video_io.ThreadedVideoReader`) with a bounded
    queue that drops the oldest frame when the consumer falls behind.

    Attributes
    ----------
    path : Path
        The file.
    kind : str
        ``"quilt"``, ``"rgbd"`` or ``"panel"`` (:data:`MEDIA_KINDS`).
    layout : QuiltLayout | None
        The quilt layout (``kind == "quilt"``), else None.
    is_video : bool
        Whether frames come from a video stream.
    duration_s : float | None
        The video's duration, seconds (None for a still or an unknown duration).
    frame_rate : float | None
        Frames per second of the video, when known.
    frame_size : tuple[int, int]
        ``(width, height)`` of a decoded frame, pixels.
    rgbd_side, rgbd_near : str | None, str
        For ``kind == "rgbd"``: the side the depth is on, and which end is near.
    has_audio : bool
        Whether the file has an audio stream.
    """

    def __init__(
        self,
        path: Path,
        kind: MediaKind,
        *,
        frame_size: tuple[int, int],
        layout: QuiltLayout | None = None,
        still: NDArray[np.uint8] | None = None,
        probe: Any = None,
        rgbd_side: str | None = None,
        rgbd_near: str = "white",
    ) -> None:
        self.path = path
        self.kind = kind
        self.layout = layout
        self.frame_size = frame_size
        self.rgbd_side = rgbd_side
        self.rgbd_near = rgbd_near
        self._still = still
        self._probe = probe
        self._reader: Any = None
        #: Counters of the readers already closed (a loop that reopened, an earlier frames()).
        self._closed_counts: dict[str, int] = {}
        self._hwaccel = (
            _HWACCEL_CHOICES.get(self._file_key(), "auto") if probe is not None else "auto"
        )
        self._decoder = "software"
        self._error: str | None = None
        self.is_video = probe is not None
        self.duration_s: float | None = _probe_value(probe, "duration_s")
        fps = _probe_value(probe, "fps")
        self.frame_rate: float | None = float(fps) if fps else None
        self.has_audio = bool(_probe_value(probe, "has_audio"))
        #: Whether YUV planes can go to the GPU as they are (unrotated, uncropped coding).
        self.planes_upright = probe is not None and (
            _probe_value(probe, "rotation") == 0
            and (_probe_value(probe, "coded_width"), _probe_value(probe, "coded_height"))
            == frame_size
        )

    def _file_key(self) -> tuple[str, int, int]:
        try:
            status = self.path.stat()
        except OSError:
            return (str(self.path), -1, -1)
        return (str(self.path.resolve()), status.st_size, status.st_mtime_ns)

    def __repr__(self) -> str:
        what = "video" if self.is_video else "still"
        layout = f", {self.layout}" if self.layout is not None else ""
        return f"MediaSource({str(self.path)!r}, {self.kind} {what}{layout})"

    def frames(
        self,
        *,
        output: Literal["rgb", "planes"] = "rgb",
        loop: bool = False,
        queue_frames: int = 4,
        wait_s: float = 0.05,
        fast_decode: bool = False,
    ) -> Iterator[MediaFrame | None]:
        """The item's frames in presentation order.

        Parameters
        ----------
        output
            ``"rgb"``: every frame carries ``(H, W, 3)`` uint8 RGB. ``"planes"``: video
            frames carry only the decoder's YUV planes (in ``video``) for the GPU to
            convert; stills are RGB either way.
        loop
            Start a video again at its end; timestamps keep increasing across loops.
        queue_frames
            Decoded frames the reader keeps ahead; the oldest is dropped when full.
        wait_s
            How long to wait for the decoder before yielding None (so the consumer can
            handle window events and stop requests while a frame is late), seconds.
        fast_decode
            Decode without the deblocking filter
            (:class:`conversion.video_io.ThreadedVideoReader`'s ``fast_decode``).

        Yields
        ------
        MediaFrame | None
            A frame, or None when none arrived within ``wait_s`` (the stream goes on).
        """
        if not self.is_video:
            assert self._still is not None
            yield MediaFrame(0.0, self._still)
            return
        from conversion.video_io import ThreadedVideoReader
        from lfd.errors import LfdTimeoutError

        self.close()
        # A file decodes faster than real time: the decoder waits for a free slot ("none")
        # and the player drops frames that are late by their timestamps, which it counts.
        self._reader = reader = ThreadedVideoReader(
            self.path,
            output=output,
            queue_frames=queue_frames,
            drop="none",
            loop=loop,
            hwaccel=self._hwaccel,
            fast_decode=fast_decode,
        )
        # Trying every hardware decoder costs an open and a decode each (0.5 s at Portrait
        # quilt size, measured): once per file, remembered while the file is unchanged.
        self._hwaccel = _HWACCEL_CHOICES[self._file_key()] = _hwaccel_of(reader.decoder)
        try:
            while True:
                try:
                    frame = reader.get(timeout=wait_s)
                except LfdTimeoutError:
                    yield None
                    continue
                if frame is None:
                    return
                yield MediaFrame(float(frame.pts_s), frame.rgb, frame)
        finally:
            self.close()

    def take_ready(self) -> MediaFrame | None:
        """The next decoded frame if one is already waiting in the queue, else None (no wait).

        The player asks for it when the frame in hand is late: a frame is dropped only when a
        newer one is there to show instead, so the screen never waits on a drop.
        """
        from lfd.errors import LfdTimeoutError

        reader = self._reader
        if reader is None:
            return None
        try:
            frame = reader.get(timeout=0.0)
        except LfdTimeoutError:
            return None
        return None if frame is None else MediaFrame(float(frame.pts_s), frame.rgb, frame)

    def skip_nonref(self, behind: bool) -> None:
        """Tell the decoder whether the consumer is behind: while it is, FFmpeg skips the
        frames no other frame refers to (they would be dropped anyway), from the next packet
        on (:attr:`conversion.video_io.ThreadedVideoReader.skip_nonref`). No-op for a still."""
        reader = self._reader
        if reader is not None:
            reader.skip_nonref = behind

    def _count(self, name: str) -> int:
        """A reader counter summed over this item's readers (closed ones and the live one)."""
        live = getattr(self._reader, name, 0) or 0
        return self._closed_counts.get(name, 0) + int(live)

    @property
    def frames_decoded(self) -> int:
        """Frames the decoder delivered to the queue so far (this item, every loop)."""
        return self._count("frames_decoded")

    @property
    def packets_read(self) -> int:
        """Video packets sent to the decoder so far (this item, every loop)."""
        return self._count("packets_read")

    @property
    def frames_skipped(self) -> int:
        """Frames the decoder skipped (non-reference frames while the player was behind)."""
        return self._count("frames_skipped")

    @property
    def frames_dropped(self) -> int:
        """Frames the decoder thread dropped from its full queue (0 for files: it waits)."""
        return self._count("frames_dropped")

    @property
    def decoder(self) -> str:
        """What decodes it: the video reader's decoder name, or ``"image"`` for a still."""
        if not self.is_video:
            return "image"
        return str(getattr(self._reader, "decoder", None) or self._decoder)

    @property
    def error(self) -> str | None:
        """Why the stream broke mid-way (one line), or None."""
        error = getattr(self._reader, "error", None) or self._error
        return None if error is None else " ".join(str(error).split())

    def close(self) -> None:
        """Stop the decoder thread (idempotent); its verdict (error, drops) stays readable."""
        reader, self._reader = self._reader, None
        if reader is not None:
            reader.close()
            for name in _READER_COUNTS:
                done = self._closed_counts.get(name, 0)
                self._closed_counts[name] = done + int(getattr(reader, name, 0) or 0)
            self._decoder = str(reader.decoder)
            self._error = reader.error or self._error

    def __enter__(self) -> MediaSource:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


def _hwaccel_of(decoder: str) -> str:
    """The ``hwaccel`` argument that picks a reader's decoder again: ``"hardware (cuda)"`` -> cuda."""
    if decoder.startswith("hardware (") and decoder.endswith(")"):
        return decoder[len("hardware (") : -1]
    return "none"


def _probe_value(probe: Any, name: str) -> Any:
    return None if probe is None else getattr(probe, name, None)


def _first_video_frame(path: Path) -> NDArray[np.uint8]:
    from conversion.video_io import read_frames

    frames = read_frames(path, output="rgb")
    try:
        first = next(frames, None)
    finally:
        frames.close()
    if first is None or first.rgb is None:
        raise InputError("the video has no decodable frames", path=str(path))
    return np.asarray(first.rgb)


def open_media(
    path: str | os.PathLike[str],
    *,
    quilt: str | tuple[int, int, float | None] | None = None,
    rgbd_side: str | None = None,
    panel_size: tuple[int, int],
) -> MediaSource:
    """Open one image or video file and classify it (module docstring: the rules).

    Parameters
    ----------
    path
        The file (for a folder, call this for each of :func:`media_items`).
    quilt
        ``"CxR[aASPECT]"`` or ``(columns, rows, aspect)``: the file is a quilt of that layout.
    rgbd_side
        ``"left"`` or ``"right"``: the file is RGB-D with the depth on that side.
    panel_size
        ``(width, height)`` of the panel, pixels.

    Returns
    -------
    MediaSource

    Raises
    ------
    InputError
        A missing, unreadable or corrupt file, a video without frames, an unknown or
        impossible quilt layout, a bad sidecar, or a frame that is none of the kinds (for
        example a picture of another size than the panel); one line naming the file.
    """
    file = Path(path)
    where = str(file)
    if file.is_dir():
        raise InputError("is a folder: play its files one by one (media_items)", path=where)
    if not file.exists():
        raise InputError("no such file", path=where)
    if rgbd_side is not None and rgbd_side not in ("left", "right"):
        raise InputError(f"--rgbd-side must be left or right, not {rgbd_side!r}")
    if quilt is not None and rgbd_side is not None:
        raise InputError("give either --quilt or --rgbd-side, not both", path=where)

    probe = None
    still: NDArray[np.uint8] | None = None
    if file.suffix.lower() in VIDEO_EXTENSIONS:
        from conversion.video_io import probe_video

        probe = probe_video(file)  # proves a first frame decodes
        width, height = int(probe.width), int(probe.height)
    else:
        from lfd.output.image import load_panel_image

        still = load_panel_image(file)
        height, width = still.shape[:2]
    frame_size = (width, height)

    def source(kind: MediaKind, **fields: Any) -> MediaSource:
        return MediaSource(file, kind, frame_size=frame_size, still=still, probe=probe, **fields)

    def quilt_source(columns: int, rows: int, aspect: float | None) -> MediaSource:
        if width < columns or height < rows:
            raise InputError(
                f"a {width}x{height} frame cannot hold {columns}x{rows} quilt tiles", path=where
            )
        return source("quilt", layout=QuiltLayout(columns, rows, width, height, aspect))

    if quilt is not None:
        columns, rows, aspect = parse_quilt_option(quilt) if isinstance(quilt, str) else quilt
        name = parse_quilt_name(file)
        if aspect is None and name is not None:
            aspect = name.aspect
        return quilt_source(columns, rows, aspect)
    if rgbd_side is not None:
        return source("rgbd", rgbd_side=rgbd_side)
    name = parse_quilt_name(file)
    if name is not None:
        return quilt_source(name.columns, name.rows, name.aspect)
    sidecar = _read_sidecar(file)
    if sidecar is not None and sidecar.layout is not None:
        return quilt_source(*sidecar.layout)
    if sidecar is not None and sidecar.rgbd_side is not None:
        return source("rgbd", rgbd_side=sidecar.rgbd_side, rgbd_near=sidecar.rgbd_near)
    if frame_size == tuple(panel_size):
        return source("panel")
    # Only this rule looks at pixels; a video's first frame is decoded just for it.
    grey_side = _grey_half(still if still is not None else _first_video_frame(file))
    if grey_side is not None:
        return source("rgbd", rgbd_side=grey_side)
    panel_w, panel_h = panel_size
    raise InputError(
        f"is {width}x{height}, not the panel's {panel_w}x{panel_h}, and not a quilt (no "
        "'_qsCxR' in the name, no .json sidecar, no --quilt) or an RGB-D frame (no grey "
        "depth half, no --rgbd-side)",
        path=where,
    )
