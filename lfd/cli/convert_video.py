"""``lfd convert VIDEO``: a video to a quilt video, a panel video and per-view videos.

::

    lfd convert VIDEO [--profile P] [--quilt OUT_qs{c}x{r}a{aspect}.mp4] [-o PANEL.mkv]
                [--views-dir D] [--preview P.gif]
                [--depth DEPTH_VIDEO [--depth-kind K] | --rgbd-input | --depth-model NAME]
                [--exact-depth] [--estimate-every N] [--depth-memory M] [--per-frame]
                [--start T] [--end T] [--fps F]
                [--crf N] [--preset P] [--codec h264|hevc]
                [--panel-codec h264|hevc|ffv1] [--pix-fmt yuv444p|rgb24] [--resume]

``lfd convert`` routes a video INPUT here (:class:`RoutesVideo`, by the file's
extension); see :func:`conversion.video.pipeline.convert_video`.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import click

from lfd.cli.options import MAX_SECONDS, FiniteFloat

__all__ = ["VIDEO_EXTENSIONS", "RoutesVideo", "convert_video", "is_video_invocation"]

#: Inputs with these extensions are videos.
VIDEO_EXTENSIONS: frozenset[str] = frozenset(
    {".mp4", ".m4v", ".mkv", ".mov", ".avi", ".webm", ".mpg", ".mpeg", ".ts", ".mts", ".y4m"}
)

#: Options of either convert command that take no value.
_FLAGS: frozenset[str] = frozenset(
    {"--rgbd-input", "--resume", "--exact-depth", "--per-frame", "-h", "--help"}
)

#: Seconds between progress lines.
PROGRESS_EVERY_S = 2.0


def is_video_invocation(args: Sequence[str]) -> bool:
    """Whether the positional INPUT among ``args`` is a video file (by its extension)."""
    expects_value = False
    for token in args:
        if expects_value:
            expects_value = False
            continue
        if token.startswith("-"):
            expects_value = "=" not in token and token not in _FLAGS
            continue
        return Path(token).suffix.lower() in VIDEO_EXTENSIONS
    return False


class RoutesVideo(click.Command):
    """``lfd convert``'s command class: a video INPUT runs :data:`convert_video` instead."""

    def make_context(
        self,
        info_name: str | None,
        args: list[str],
        parent: click.Context | None = None,
        **extra: Any,
    ) -> click.Context:
        if is_video_invocation(args):
            return convert_video.make_context(info_name, args, parent=parent, **extra)
        return super().make_context(info_name, args, parent=parent, **extra)


def _progress_printer() -> Any:
    last = [0.0]

    def report(progress: Any) -> None:
        now = time.monotonic()
        if now - last[0] < PROGRESS_EVERY_S:
            return
        last[0] = now
        total = f"/{progress.total}" if progress.total else ""
        eta = f", {progress.eta_s:.0f} s left" if progress.eta_s is not None else ""
        click.echo(f"frame    {progress.done}{total} at {progress.fps:.1f} frames/s{eta}", err=True)

    return report


@click.command(name="convert")
@click.argument("input_path", metavar="VIDEO", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--profile", "profile_name", default="lkg-portrait", show_default=True)
@click.option(
    "-o",
    "--out",
    "panel_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Interlaced panel video (4:4:4 or RGB only; .mkv or .mp4).",
)
@click.option(
    "--quilt",
    "quilt_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Quilt video (the _qs{c}x{r}a{aspect} tag is added when missing).",
)
@click.option("--views-dir", type=click.Path(file_okay=False, path_type=Path), default=None)
@click.option("--preview", "preview_path", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "--depth",
    "depth_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="A depth video of the same frames (grey).",
)
@click.option(
    "--depth-kind", type=click.Choice(["inverse", "disparity"]), default="inverse",
    show_default=True, help="inverse: white = near.",
)  # fmt: skip
@click.option("--rgbd-input", is_flag=True, help="VIDEO is RGB-D (colour and depth side by side).")
@click.option(
    "--rgbd-side", type=click.Choice(["right", "left", "bottom", "top"]), default="right",
    show_default=True,
)  # fmt: skip
@click.option(
    "--rgbd-near", type=click.Choice(["white", "black"]), default="white", show_default=True
)
@click.option(
    "--depth-model",
    type=click.Choice(["auto", "heuristic", "depth-anything-v2", "video-depth-anything-small"]),
    default="heuristic",
    show_default=True,
)
@click.option("--exact-depth", is_flag=True, help="The depth is measured: no temporal alignment.")
@click.option(
    "--estimate-every", type=click.IntRange(1, 1000), default=None,
    help="Run the depth model on every N-th frame; the flow carries depth in between "
    "(default: 1 for the heuristic, 4 for a model).",
)  # fmt: skip
@click.option(
    "--depth-memory", "depth_memory", type=FiniteFloat(0, 1), default=None,
    help="Share of the smooth depth correction kept per frame, 0-1 (default 0.85; 0: scale "
    "and shift only; 1: hold the smooth depth for the whole shot).",
)  # fmt: skip
@click.option("--per-frame", is_flag=True, help="Convert every frame on its own (no temporal).")
@click.option("--views", "view_count", type=click.IntRange(2, 256), default=None)
@click.option("--depthiness", type=FiniteFloat(0, 100), default=1.0, show_default=True)
@click.option("--fit", type=click.Choice(["cover", "contain"]), default="cover", show_default=True)
@click.option("--start", "start_s", type=FiniteFloat(0, MAX_SECONDS), default=None, help="Seconds.")
@click.option("--end", "end_s", type=FiniteFloat(0, MAX_SECONDS), default=None, help="Seconds.")
@click.option(
    "--fps", type=FiniteFloat(0, 1000, min_open=True), default=None,
    help="Resample to this rate (default: keep the input's timestamps).",
)  # fmt: skip
@click.option("--crf", type=click.IntRange(0, 51), default=None)
@click.option("--preset", default=None, help="x264/x265 preset (ultrafast ... veryslow).")
@click.option(
    "--codec", type=click.Choice(["h264", "hevc"]), default=None,
    help="Quilt codec (default: hevc over 4096² pixels, else h264).",
)  # fmt: skip
@click.option(
    "--panel-codec", type=click.Choice(["h264", "hevc", "ffv1"]), default="h264",
    show_default=True,
)  # fmt: skip
@click.option(
    "--pix-fmt", "panel_pix_fmt", type=click.Choice(["yuv444p", "rgb24", "yuv422p", "yuv420p"]),
    default="yuv444p", show_default=True, help="Panel video pixel format (no subsampling).",
)  # fmt: skip
@click.option("--chunk-frames", type=click.IntRange(1, 100000), default=50, show_default=True)
@click.option("--resume", is_flag=True, help="Continue an interrupted run after its last chunk.")
def convert_video(
    input_path: Path,
    profile_name: str,
    panel_path: Path | None,
    quilt_path: Path | None,
    views_dir: Path | None,
    preview_path: Path | None,
    depth_path: Path | None,
    depth_kind: str,
    rgbd_input: bool,
    rgbd_side: str,
    rgbd_near: str,
    depth_model: str,
    exact_depth: bool,
    estimate_every: int | None,
    depth_memory: float | None,
    per_frame: bool,
    view_count: int | None,
    depthiness: float,
    fit: str,
    start_s: float | None,
    end_s: float | None,
    fps: float | None,
    crf: int | None,
    preset: str | None,
    codec: str | None,
    panel_codec: str,
    panel_pix_fmt: str,
    chunk_frames: int,
    resume: bool,
) -> None:
    """Convert a video (and its depth) into quilt, panel and per-view videos."""
    from conversion.video.pipeline import convert_video as run
    from lfd.errors import InputError

    if start_s is not None and end_s is not None and end_s <= start_s:
        raise InputError(f"--end ({end_s}) must be after --start ({start_s})")
    result = run(
        input_path,
        quilt_path=quilt_path,
        panel_path=panel_path,
        views_dir=views_dir,
        preview_path=preview_path,
        profile=profile_name,
        views=view_count,
        depth_path=depth_path,
        depth_kind=depth_kind,
        rgbd_input=rgbd_input,
        rgbd_side=rgbd_side,
        rgbd_near=rgbd_near,
        depth_model=depth_model,
        exact_depth=exact_depth,
        estimate_every=estimate_every,
        smooth_memory=depth_memory,
        temporal=not per_frame,
        depthiness=depthiness,
        fit=fit,
        start_s=start_s,
        end_s=end_s,
        fps=fps,
        codec=codec,
        crf=crf,
        preset=preset,
        panel_codec=panel_codec,
        panel_pix_fmt=panel_pix_fmt,
        chunk_frames=chunk_frames,
        resume=resume,
        progress=_progress_printer(),
    )
    for note in result.warnings:
        click.echo(f"note     {note}", err=True)
    for kind, path in result.written.items():
        click.echo(f"{kind:<8} {path}")
    resumed = f" ({result.resumed_from} from the earlier run)" if result.resumed_from else ""
    click.echo(f"took     {result.seconds:.1f} s for {result.frames} frames{resumed}")
    if result.broken is not None:
        raise InputError(
            f"{result.broken}; the {result.frames} frames before it were converted and written"
        )
