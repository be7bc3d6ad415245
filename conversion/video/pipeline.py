"""Video files to quilt, panel and per-view videos: streaming, chunked, resumable.

:func:`convert_video` decodes the input (:func:`conversion.video_io.read_frames`), runs
the frames through a :class:`~conversion.video.converter.VideoConverter` and encodes the
outputs (:class:`conversion.video_io.VideoWriter`) **in chunks** of ``chunk_frames``
frames, each a complete file in a hidden folder beside the first output
(``.{name}.lfd-chunks/``, with a JSON manifest of the finished chunks). When every frame
is done the chunks are joined by remuxing (no re-encoding) into each output under a
temporary name, the source's audio is copied in, and the file is renamed: an output
appears under its name only when complete. An interrupted run (Ctrl-C, a crash, a full
disk) leaves the finished chunks; ``resume=True`` continues after the last of them,
re-running the ``lookahead + 8`` frames before it without writing them so the temporal
state is warm again.

Outputs
-------
- **quilt** video at the profile's quilt size, named with the Looking Glass tag
  (``{stem}_qs{cols}x{rows}a{aspect}.mp4``); 4:2:0 (views are smooth inside a tile);
  H.265 for quilts over 4096² pixels, H.264 otherwise (the vendor's recommendation).
- **panel** video, interlaced for the profile: 4:4:4 or RGB only (x264 High 4:4:4, x265
  RExt, ffv1). 4:2:0 or 4:2:2 is refused: chroma subsampling shares one chroma sample
  between neighbouring subpixels, which belong to different views, so colour would leak
  between views (crosstalk).
- **views**: one video per view (``view_NN.mp4``).
- **preview**: a sweep of the first frame's views (GIF/WebP/MP4).

Timestamps are the input's (variable frame rate kept) unless ``fps`` resamples; memory
is bounded by the converter's window and one chunk of encoder state, not the length.

Public API
----------
- :func:`convert_video` ``(input_path, *, quilt_path, panel_path, ...) -> VideoConversion``
- :class:`VideoConversion`, :class:`VideoProgress`
- :func:`quilt_codec` ``(width, height) -> str``, :data:`PANEL_PIX_FMTS`
- :func:`encoder_lookahead` ``(codec, preset, width, height, pix_fmt) -> int | None``
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import queue
import secrets
import shutil
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lfd.errors import InputError, StreamBrokenError

__all__ = [
    "PANEL_PIX_FMTS",
    "VideoConversion",
    "VideoProgress",
    "convert_video",
    "encoder_lookahead",
    "quilt_codec",
]

#: Pixel formats a panel video may use (no chroma subsampling).
PANEL_PIX_FMTS: tuple[str, ...] = ("yuv444p", "rgb24")

#: Quilts with more pixels than this are encoded with H.265 (Looking Glass: "over 4K").
H264_MAX_PIXELS = 4096 * 4096

#: Frames per chunk by default (2 s at 25 fps).
DEFAULT_CHUNK_FRAMES = 50

MANIFEST = "manifest.json"

#: Bytes of raw frames one encoder's rate-control look-ahead may hold. x264 keeps each
#: look-ahead frame with its quarter-size analysis planes (about 2.8 bytes per pixel:
#: 32 MB per 3360×3360 frame, measured), so the ``medium`` preset's 40 frames alone held
#: 1.3 GB for a Portrait quilt; capped here at 10 frames for it (2.4 → 1.4 GB peak for
#: x264, −0.25 dB PSNR at −10 % bits), while small frames keep the preset's look-ahead.
LOOKAHEAD_BYTES = 180_000_000

#: Look-ahead cap of each per-view encoder (``--views-dir``: one x264 per view, 48 for a
#: Portrait). Measured at 420×560: an x264 ``medium`` with its own threads (3 on 2 cores)
#: and 40 frames of look-ahead holds about 40 MB, with one thread and 4 frames 18 MB; 48 of
#: the former gave a 3.6 GB peak for 60 frames of the clip.
VIEW_LOOKAHEAD = 10

#: Encoder threads of each per-view encoder: x264's frame threads each hold frames of their
#: own, and 48 encoders side by side need no threads of their own to keep 2 cores busy.
VIEW_THREADS = 1

#: Rate-control look-ahead of each preset, frames (x264 ``common/base.c``
#: ``x264_param_default_preset``; x265 ``docs/reST/presets.rst``).
PRESET_LOOKAHEAD: dict[str, dict[str, int]] = {
    "h264": {"ultrafast": 0, "superfast": 0, "veryfast": 10, "faster": 20, "fast": 30,
             "medium": 40, "slow": 50, "slower": 60, "veryslow": 60, "placebo": 60},
    "hevc": {"ultrafast": 5, "superfast": 10, "veryfast": 15, "faster": 15, "fast": 15,
             "medium": 20, "slow": 25, "slower": 40, "veryslow": 40, "placebo": 60},
}  # fmt: skip


@dataclass(frozen=True, slots=True)
class VideoProgress:
    """Progress of a conversion: frames done, of how many, frames per second, seconds left."""

    done: int
    total: int | None
    fps: float
    eta_s: float | None


@dataclass(frozen=True, slots=True)
class VideoConversion:
    """What :func:`convert_video` wrote.

    Attributes
    ----------
    written
        Output kind (``quilt``, ``panel``, ``views``, ``preview``) -> path.
    frames
        Frames in the outputs.
    resumed_from
        Frames taken from an earlier run's chunks (0 without ``resume``).
    seconds
        Wall time of this run.
    broken
        Where the input broke (a truncated file), else None: the frames before it were
        converted and written.
    warnings
        One-line notes.
    """

    written: dict[str, Path]
    frames: int
    resumed_from: int
    seconds: float
    broken: str | None = None
    warnings: tuple[str, ...] = ()


def quilt_codec(width: int, height: int) -> str:
    """``"hevc"`` for quilts over 4096² pixels, else ``"h264"``."""
    return "hevc" if width * height > H264_MAX_PIXELS else "h264"


def encoder_lookahead(
    codec: str, preset: str | None, width: int, height: int, pix_fmt: str, *, encoders: int = 1
) -> int | None:
    """The rate-control look-ahead for one output: the preset's, capped by :data:`LOOKAHEAD_BYTES`.

    ``encoders`` outputs of this size running side by side (the per-view videos) share
    the one budget, and each is capped at :data:`VIEW_LOOKAHEAD` frames too.

    Parameters
    ----------
    codec
        ``"h264"``, ``"hevc"`` or ``"ffv1"`` (intra only: no look-ahead).
    preset
        The encoder preset (None: ``medium``).
    width, height
        Frame size, pixels.
    pix_fmt
        The coded format (``yuv420p``: 1.5 bytes per pixel; ``yuv444p``/``rgb24``: 3).
    encoders
        How many encoders of this size share the budget (1: one output of its own).

    Returns
    -------
    int or None
        Frames; None where the preset's own is within the cap (the encoder decides).
    """
    table = PRESET_LOOKAHEAD.get(codec)
    if table is None:
        return None
    own = table.get(preset or "medium", max(table.values()))
    frame_bytes = width * height * (1.5 if pix_fmt.startswith("yuv420") else 3.0)
    cap = max(1, int(LOOKAHEAD_BYTES // (frame_bytes * max(1, encoders))))
    if encoders > 1:
        cap = min(cap, VIEW_LOOKAHEAD)
    return cap if cap < own else None


@dataclass(slots=True)
class _Output:
    kind: str
    path: Path
    width: int
    height: int
    codec: str
    pix_fmt: str


@dataclass(slots=True)
class _Chunks:
    """The hidden chunk folder and its manifest."""

    folder: Path
    signature: str
    chunks: list[dict[str, Any]] = field(default_factory=list)

    @property
    def frames(self) -> int:
        return sum(int(chunk["frames"]) for chunk in self.chunks)

    def save(self) -> None:
        text = json.dumps({"version": 1, "signature": self.signature, "chunks": self.chunks})
        temporary = self.folder / f".{MANIFEST}.tmp-{secrets.token_hex(3)}"
        temporary.write_text(text, encoding="utf-8")
        os.replace(temporary, self.folder / MANIFEST)

    @classmethod
    def open(cls, folder: Path, signature: str, resume: bool) -> _Chunks:
        manifest = folder / MANIFEST
        if resume and manifest.is_file():
            try:
                data = json.loads(manifest.read_text(encoding="utf-8"))
            except (OSError, ValueError) as error:
                raise InputError(
                    f"cannot resume: unreadable manifest ({error})", path=str(manifest)
                ) from error
            if data.get("signature") != signature:
                raise InputError(
                    "cannot resume: the earlier run converted another input or used other "
                    "settings (run without --resume to start again)",
                    path=str(folder),
                )
            chunks = [
                chunk
                for chunk in data.get("chunks", [])
                if all((folder / name).is_file() for name in chunk.get("files", {}).values())
            ]
            return cls(folder, signature, chunks)
        if folder.exists():
            shutil.rmtree(folder)
        folder.mkdir(parents=True)
        return cls(folder, signature)


class _EncodeThread:
    """Runs the encoding of finished frames beside the conversion of the next ones.

    x264/x265 and the interlacer release the GIL, so encoding frame ``t`` overlaps
    converting frame ``t + 1``. The queue holds two frames (bounded memory); an error in
    the thread is raised by the next :meth:`submit` or :meth:`drain`.
    """

    def __init__(self) -> None:
        self._jobs: queue.Queue[Callable[[], None] | None] = queue.Queue(maxsize=2)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="lfd-encode", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            job = self._jobs.get()
            try:
                if job is None:
                    return
                if self._error is None:
                    job()
            except BaseException as error:  # handed to the main thread
                self._error = error
            finally:
                self._jobs.task_done()

    def _check(self) -> None:
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    def submit(self, job: Callable[[], None]) -> None:
        self._check()
        self._jobs.put(job)

    def drain(self) -> None:
        self._jobs.join()
        self._check()

    def stop(self) -> None:
        """Finish what is queued (errors dropped: the run is failing already) and end."""
        self._jobs.put(None)
        self._thread.join()


def _signature(input_path: Path, settings: dict[str, Any]) -> str:
    stat = input_path.stat()
    text = json.dumps(
        {
            "input": str(input_path.resolve()),
            "size": stat.st_size,
            "mtime": stat.st_mtime_ns,
            **settings,
        },
        sort_keys=True,
        default=str,
    )
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _quilt_file(path: Path, layout: Any, input_stem: str) -> Path:
    """The quilt video's name: a folder gets ``{input}_qs….mp4``, a name lacking the tag gets it."""
    from conversion.quilt import format_quilt_name, parse_quilt_name

    if path.is_dir() or not path.suffix:
        return path / format_quilt_name(input_stem, layout, ".mp4")
    if parse_quilt_name(path) is not None:
        return path
    return path.with_name(format_quilt_name(path.stem, layout, path.suffix))


def _depth_frames(
    depth_path: Path | None, start_s: float | None, end_s: float | None, fps: float | None
) -> Iterator[Any] | None:
    if depth_path is None:
        return None
    from conversion.video_io import read_frames

    return iter(read_frames(depth_path, start_s=start_s, end_s=end_s, fps=fps))


def _grey_depth(rgb: NDArray[np.uint8]) -> NDArray[np.float32]:
    """A depth video frame (grey in RGB) as values in [0, 1]."""
    return (rgb.astype(np.float32).mean(axis=2) / 255.0).astype(np.float32)


def _concat(
    files: list[Path],
    target: Path,
    audio_from: Path | None,
    audio_start_s: float,
    audio_end_s: float,
    notes: list[str],
) -> Path:
    """Join chunk files by remuxing into ``target`` (temp name + rename), audio copied."""
    import av
    import av.error

    temporary = target.with_name(
        f".{target.stem}.tmp-{os.getpid()}-{secrets.token_hex(3)}{target.suffix}"
    )
    output = av.open(str(temporary), mode="w")
    try:
        with av.open(str(files[0])) as first:
            template = first.streams.video[0]
            video_out = output.add_stream_from_template(template)
            if template.average_rate:
                # Matroska records no rate of its own: without this it reports its ticks.
                video_out.codec_context.framerate = template.average_rate
        audio_in = audio_stream = None
        source = None
        if audio_from is not None:
            source = av.open(str(audio_from))
            if source.streams.audio:
                audio_in = source.streams.audio[0]
                if audio_in.codec_context.name in output.supported_codecs:
                    audio_stream = output.add_stream_from_template(audio_in)
                else:
                    notes.append(
                        f"{target.name}: audio not copied ({audio_in.codec_context.name} "
                        "does not fit this container)"
                    )
        audio_packets = None
        pending_audio: Any = None
        if audio_stream is not None and audio_in is not None and source is not None:
            base = Fraction(audio_in.time_base)
            origin = int(audio_in.start_time or 0)
            if audio_start_s > 0:
                with contextlib.suppress(av.error.FFmpegError):
                    source.seek(origin + int(audio_start_s / base), stream=audio_in, backward=True)
            audio_packets = source.demux(audio_in)

        def audio_until(until_s: float) -> None:
            nonlocal pending_audio, audio_packets
            while audio_packets is not None:
                packet = pending_audio
                pending_audio = None
                if packet is None:
                    packet = next(audio_packets, None)
                    if packet is None:
                        audio_packets = None
                        return
                if packet.pts is None or packet.size == 0:
                    continue
                at = float((packet.pts - origin) * base)
                if at >= audio_end_s:
                    audio_packets = None
                    return
                if at < audio_start_s - 1e-6:
                    continue
                if at - audio_start_s > until_s:
                    pending_audio = packet
                    return
                shift = round(audio_start_s / base) + origin
                packet.pts -= shift
                if packet.dts is not None:
                    packet.dts -= shift
                packet.stream = audio_stream
                output.mux(packet)

        last_dts: int | None = None
        for path in files:
            with av.open(str(path)) as chunk:
                stream = chunk.streams.video[0]
                for packet in chunk.demux(stream):
                    if packet.pts is None:
                        continue
                    if packet.dts is None:
                        packet.dts = packet.pts  # intra-only (ffv1 in Matroska)
                    if last_dts is not None and packet.dts is not None and packet.dts <= last_dts:
                        packet.dts = last_dts + 1
                    last_dts = packet.dts
                    if packet.pts is not None:
                        audio_until(float(packet.pts * Fraction(stream.time_base)))
                    packet.stream = video_out
                    output.mux(packet)
        audio_until(float("inf"))
        output.close()
        if source is not None:
            source.close()
    except BaseException:
        with contextlib.suppress(Exception):
            output.close()
        with contextlib.suppress(FileNotFoundError):
            temporary.unlink()
        raise
    os.replace(temporary, target)
    return target


def convert_video(
    input_path: str | os.PathLike[str],
    *,
    quilt_path: str | os.PathLike[str] | None = None,
    panel_path: str | os.PathLike[str] | None = None,
    views_dir: str | os.PathLike[str] | None = None,
    preview_path: str | os.PathLike[str] | None = None,
    profile: Any = "lkg-portrait",
    views: int | None = None,
    depth_path: str | os.PathLike[str] | None = None,
    depth_kind: str = "inverse",
    rgbd_input: bool = False,
    rgbd_side: str = "right",
    rgbd_near: str = "white",
    depth_model: str = "heuristic",
    exact_depth: bool = False,
    temporal: bool = True,
    depthiness: float = 1.0,
    fit: str = "cover",
    start_s: float | None = None,
    end_s: float | None = None,
    fps: float | None = None,
    codec: str | None = None,
    crf: int | None = None,
    preset: str | None = None,
    panel_codec: str = "h264",
    panel_pix_fmt: str = "yuv444p",
    chunk_frames: int = DEFAULT_CHUNK_FRAMES,
    resume: bool = False,
    lookahead: int | None = None,
    estimate_every: int | None = None,
    smooth_memory: float | None = None,
    progress: Callable[[VideoProgress], None] | None = None,
) -> VideoConversion:
    """Convert a video into a quilt video, a panel video and/or per-view videos.

    Parameters
    ----------
    input_path
        Any video FFmpeg reads (with ``rgbd_input``: colour and depth side by side).
    quilt_path, panel_path, views_dir, preview_path
        The outputs (at least one of the first three). A quilt path without the
        ``_qs{c}x{r}a{aspect}`` tag gets it.
    profile, views, depthiness, fit
        As :func:`conversion.pipeline.convert`.
    depth_path
        A depth video of the same frames (grey; ``depth_kind``, default white = near).
    depth_kind
        What the depth video holds: ``"inverse"`` (white = near) or ``"disparity"``.
    rgbd_input, rgbd_side, rgbd_near
        The input is an RGB-D video (:func:`conversion.inputs.split_rgbd` per frame).
    depth_model
        Backend for frames without given depth (``heuristic``, ``depth-anything-v2``, ``auto``).
    exact_depth
        The given depth is measured: no temporal alignment.
    temporal
        False: convert every frame on its own (the per-frame baseline).
    start_s, end_s
        The span converted, seconds.
    fps
        Resample to this frame rate (default: keep the input's timestamps).
    codec
        Quilt codec ``"h264"`` or ``"hevc"`` (default :func:`quilt_codec`).
    crf, preset
        Encoder quality and speed for every output.
    panel_codec, panel_pix_fmt
        Panel video: ``h264``/``hevc``/``ffv1`` and ``yuv444p``/``rgb24``.
    chunk_frames
        Frames per chunk (the unit ``resume`` continues from).
    resume
        Continue an interrupted run of the same input and settings.
    lookahead
        The range EMA's look-ahead, frames (default 30).
    estimate_every
        Run the depth backend on every n-th frame, the flow carrying depth in between
        (:class:`~conversion.video.converter.VideoConverter`).
    smooth_memory
        Share of the smooth depth correction applied per frame, in [0, 1] (None:
        :data:`~conversion.video.temporal_depth.SMOOTH_MEMORY`; ``--depth-memory``).
    progress
        Called after every output frame with a :class:`VideoProgress`.

    Returns
    -------
    VideoConversion

    Raises
    ------
    InputError
        Bad options (a 4:2:0 panel video, no output, an output that is the input), an
        unreadable input, a depth video shorter than the input or of another aspect.
    """
    from conversion.interlace import interlace
    from conversion.quilt import views_to_quilt
    from conversion.video.converter import VideoConverter
    from conversion.video_io import VIDEO_CODECS, probe_video, read_frames, refuse_overwrite
    from lfd.profiles import render_parameters

    started = time.perf_counter()
    source = Path(input_path)
    if quilt_path is None and panel_path is None and views_dir is None:
        raise InputError("give at least one output: --quilt, -o (panel) or --views-dir")
    if panel_pix_fmt in ("yuv420p", "yuv422p", "yuv420p10le"):
        raise InputError(
            f"a panel video cannot be {panel_pix_fmt}: chroma subsampling shares one colour "
            "sample between neighbouring subpixels, which belong to different views, so colour "
            "leaks between views (crosstalk); use yuv444p, rgb24 or --panel-codec ffv1"
        )
    if panel_pix_fmt not in PANEL_PIX_FMTS:
        raise InputError(f"panel pixel format must be one of {', '.join(PANEL_PIX_FMTS)}")
    if codec is not None and codec not in ("h264", "hevc"):
        raise InputError(f"quilt codec must be h264 or hevc, not {codec!r}")
    if panel_codec not in VIDEO_CODECS:
        raise InputError(f"panel codec must be one of h264, hevc, ffv1, not {panel_codec!r}")
    if rgbd_input and depth_path is not None:
        raise InputError("give either --rgbd-input or --depth, not both")
    if chunk_frames < 1:
        raise InputError(f"chunk size must be ≥ 1 frame, not {chunk_frames}")
    info = probe_video(source)
    if depth_path is not None:
        probe_video(depth_path)
    converter = VideoConverter(
        profile=profile,
        views=views,
        depthiness=depthiness,
        fit=fit,  # type: ignore[arg-type]
        depth_model=depth_model,
        temporal=temporal,
        exact_depth=exact_depth,
        lookahead=lookahead,
        estimate_every=estimate_every,
        smooth_memory=smooth_memory,
    )
    layout = converter.layout
    parameters = render_parameters(converter.display)
    panel = converter.display.panel
    outputs: list[_Output] = []
    if quilt_path is not None:
        quilt_codec_name = codec or quilt_codec(layout.width, layout.height)
        outputs.append(
            _Output(
                "quilt",
                _quilt_file(Path(quilt_path), layout, source.stem),
                layout.width,
                layout.height,
                quilt_codec_name,
                "yuv420p",
            )
        )
    if panel_path is not None:
        outputs.append(
            _Output(
                "panel", Path(panel_path), panel.width, panel.height, panel_codec, panel_pix_fmt
            )
        )
    if views_dir is not None:
        folder = Path(views_dir)
        folder.mkdir(parents=True, exist_ok=True)
        for k in range(layout.view_count):
            outputs.append(
                _Output(
                    f"view_{k:02d}",
                    folder / f"view_{k:02d}.mp4",
                    layout.tile_width,
                    layout.tile_height,
                    codec or "h264",
                    "yuv420p",
                )
            )
    for output in outputs:
        refuse_overwrite(output.path, source, *([depth_path] if depth_path else []))
        output.path.parent.mkdir(parents=True, exist_ok=True)
    settings = {
        "outputs": [(o.kind, str(o.path), o.codec, o.pix_fmt) for o in outputs],
        "profile": str(getattr(converter.display, "name", profile)),
        "views": layout.view_count,
        "depth": str(depth_path),
        "depth_kind": depth_kind,
        "rgbd": (rgbd_input, rgbd_side, rgbd_near),
        "model": depth_model,
        "exact": exact_depth,
        "temporal": temporal,
        "depthiness": depthiness,
        "fit": fit,
        "span": (start_s, end_s, fps),
        "crf": crf,
        "preset": preset,
        "chunk": chunk_frames,
        "lookahead": converter.lookahead,
        "estimate_every": converter.estimate_every,
        "smooth_memory": converter.smooth_memory,
    }
    first_output = outputs[0].path
    chunks = _Chunks.open(
        first_output.with_name(f".{first_output.name}.lfd-chunks"),
        _signature(source, settings),
        resume,
    )
    skip_to = chunks.frames
    warm_from = max(0, skip_to - converter.lookahead - 8) if converter.temporal else skip_to
    time_base = None if fps is not None else info.time_base
    rate = Fraction(fps).limit_denominator(1001000) if fps is not None else info.fps
    total = info.frame_count
    if total is None and info.duration_s is not None:
        total = round(info.duration_s * float(info.fps))
    if total is not None and (start_s is not None or end_s is not None or fps is not None):
        span_end = end_s if end_s is not None else info.duration_s
        if span_end is not None:
            total = max(0, round((span_end - (start_s or 0.0)) * float(rate)))
    notes: list[str] = []
    writers: dict[str, Any] = {}
    chunk_first = skip_to
    chunk_count = 0
    done = skip_to
    preview_views: NDArray[np.uint8] | None = None
    origin_s: float | None = None
    last_end_s = 0.0
    broken: str | None = None
    clock = time.perf_counter()
    made = 0

    def open_chunk() -> None:
        from conversion.video_io import VideoWriter

        number = len(chunks.chunks)
        for output in outputs:
            # MP4 chunks keep every packet's dts (Matroska drops them), so the join can
            # check their order; ffv1 (intra only) goes into Matroska.
            suffix = ".mkv" if output.codec == "ffv1" else ".mp4"
            name = f"{number:05d}_{output.kind}{suffix}"
            per_view = output.kind.startswith("view_")
            writers[output.kind] = VideoWriter(
                chunks.folder / name,
                width=output.width,
                height=output.height,
                fps=rate,
                time_base=time_base,
                codec=output.codec,
                pix_fmt=output.pix_fmt,
                crf=crf,
                preset=preset,
                threads=VIEW_THREADS if per_view else 0,
                lookahead=encoder_lookahead(
                    output.codec,
                    preset,
                    output.width,
                    output.height,
                    output.pix_fmt,
                    encoders=layout.view_count if per_view else 1,
                ),
            )

    def close_chunk() -> None:
        nonlocal chunk_first, chunk_count
        encoder.drain()
        files = {kind: writer.close().name for kind, writer in writers.items()}
        writers.clear()
        chunks.chunks.append({"first": chunk_first, "frames": chunk_count, "files": files})
        chunks.save()
        chunk_first += chunk_count
        chunk_count = 0

    def write(frame: Any) -> None:
        nonlocal chunk_count, done, preview_views, made
        if frame.index < skip_to:
            return
        if preview_views is None and preview_path is not None:
            preview_views = frame.views  # 34 MB for a Portrait: kept only when asked for
        if not writers:
            open_chunk()
        chunk_writers = dict(writers)

        def encode() -> None:
            pts = frame.pts_s
            quilt = views_to_quilt(frame.views, layout) if needs_quilt else None
            if "quilt" in chunk_writers:
                chunk_writers["quilt"].write(quilt, pts_s=pts)
            if "panel" in chunk_writers:
                chunk_writers["panel"].write(interlace(quilt, parameters, layout), pts_s=pts)
            for k in range(layout.view_count):
                writer = chunk_writers.get(f"view_{k:02d}")
                if writer is not None:
                    writer.write(np.ascontiguousarray(frame.views[k]), pts_s=pts)

        encoder.submit(encode)
        chunk_count += 1
        done += 1
        made += 1
        if chunk_count >= chunk_frames:
            close_chunk()
        if progress is not None:
            elapsed = time.perf_counter() - clock
            speed = made / elapsed if elapsed > 0 else 0.0
            eta = (total - done) / speed if total is not None and speed > 0 else None
            progress(VideoProgress(done, total, speed, eta))

    needs_quilt = any(o.kind in ("quilt", "panel") for o in outputs)
    encoder = _EncodeThread()
    frames = read_frames(source, start_s=start_s, end_s=end_s, fps=fps)
    depth_frames = _depth_frames(Path(depth_path) if depth_path else None, start_s, end_s, fps)
    index = -1
    try:
        try:
            for decoded in frames:
                index += 1
                if origin_s is None:
                    origin_s = decoded.pts_s if start_s is not None else 0.0
                last_end_s = decoded.pts_s + decoded.duration_s - origin_s
                depth_frame = next(depth_frames, None) if depth_frames is not None else None
                if depth_frames is not None and depth_frame is None:
                    raise InputError(
                        f"the depth video ends before frame {index} of the video",
                        path=str(depth_path),
                    )
                if index < warm_from:
                    continue
                rgb = decoded.rgb
                depth = None
                if rgbd_input:
                    from conversion.inputs import split_rgbd

                    rgb, depth_map = split_rgbd(rgb, depth_side=rgbd_side, near=rgbd_near)  # type: ignore[arg-type]
                    depth = depth_map.values
                elif depth_frame is not None:
                    depth = _grey_depth(depth_frame.rgb)
                for converted in converter.push(
                    rgb,
                    pts_s=decoded.pts_s - origin_s,
                    depth=depth,
                    depth_kind="inverse" if rgbd_input else depth_kind,
                ):
                    write(converted)
        except StreamBrokenError as error:
            # What decoded before the break is kept; the result says where it broke.
            if index < 0:
                raise
            broken = str(error)
        # One frame at a time: the look-ahead window's views (31 frames of 48 views: 1 GB
        # for a Portrait) are never alive at once, as they are in flush()'s list.
        for converted in converter.flush_iter():
            write(converted)
        if writers:
            close_chunk()
    except BaseException:
        encoder.stop()
        for writer in writers.values():
            writer.abort()
        raise
    encoder.stop()
    if not chunks.chunks:
        raise InputError("no frame to convert in the span asked for", path=str(source))
    written: dict[str, Path] = {}
    audio = source if info.has_audio else None
    audio_start = origin_s or 0.0
    for output in outputs:
        files = [chunks.folder / chunk["files"][output.kind] for chunk in chunks.chunks]
        path = _concat(
            files,
            output.path,
            audio if output.kind in ("quilt", "panel") else None,
            audio_start,
            audio_start + last_end_s,
            notes,
        )
        if not output.kind.startswith("view_"):
            written[output.kind] = path
    if views_dir is not None:
        written["views"] = Path(views_dir)
    if preview_path is not None and preview_views is not None:
        from conversion.preview import write_preview

        written["preview"] = write_preview(preview_path, preview_views)
    frame_total = chunks.frames
    shutil.rmtree(chunks.folder, ignore_errors=True)
    for note in converter.warnings:
        notes.append(note)
    if info.variable_frame_rate and fps is None:
        notes.append("variable frame rate kept (the input's timestamps)")
    return VideoConversion(
        written=written,
        frames=frame_total,
        resumed_from=skip_to,
        seconds=time.perf_counter() - started,
        broken=broken,
        warnings=tuple(notes),
    )
