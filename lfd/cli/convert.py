"""``lfd convert``: a 2D picture to a quilt and an interlaced panel image.

::

    lfd convert INPUT [--profile P] -o OUT.png [--quilt Q.png] [--views-dir D]
                [--depth FILE [--depth-kind K] [--depth-invalid V] | --depth-model NAME]
                [--rgbd-input [--rgbd-side S] [--rgbd-near N]]
                [--inpaint METHOD] [--views N] [--depthiness K] [--fit cover|contain]
                [--preview P.gif] [--rgbd-out R.png]

Depth: ``--depth FILE`` (given), else ``--depth-model NAME``, else the best installed
model, else the embedded heuristic (which says it is a guess). ``--rgbd-input``: INPUT
is a Looking Glass RGB-D image (colour left, depth right, white = near).
See :func:`conversion.pipeline.convert`.
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import click

from lfd.cli.convert_video import RoutesVideo
from lfd.cli.options import DEPTH_KIND_NAMES, INPAINT_NAMES, FiniteFloat

__all__ = ["convert", "progress_display"]

DEPTH_MODEL_NAMES: tuple[str, ...] = (
    "auto",
    "heuristic",
    "depth-anything-v2",
    "video-depth-anything-small",
)

#: The progress display appears only for work that has already taken this long (s).
PROGRESS_DELAY_S = 1.0

#: Variables with which rich may treat a non-tty as a terminal (rich 13 ``Console.is_terminal``).
RICH_TERMINAL_VARIABLES: tuple[str, ...] = ("FORCE_COLOR", "TTY_COMPATIBLE")


def _stderr_may_be_a_terminal() -> bool:
    """Whether rich could show a bar on stderr, decided without importing rich.

    Importing rich costs 0.04 s of CPU in a cold ``lfd convert`` (issue 12 §6); when
    stderr is no tty and none of :data:`RICH_TERMINAL_VARIABLES` is set, rich would
    find no terminal either.
    """
    if any(name in os.environ for name in RICH_TERMINAL_VARIABLES):
        return True
    try:
        return sys.stderr is not None and sys.stderr.isatty()
    except ValueError:  # a closed stderr
        return False


@contextlib.contextmanager
def progress_display(delay_s: float = PROGRESS_DELAY_S) -> Iterator[Any]:
    """A rich progress bar on stderr that appears only once the work takes ``delay_s``.

    Yields a ``progress(stage, fraction)`` callback; on a non-terminal it does nothing.
    """
    if not _stderr_may_be_a_terminal():
        yield lambda stage, fraction: None
        return
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    console = Console(stderr=True)
    if not console.is_terminal:
        yield lambda stage, fraction: None
        return
    bar = Progress(
        TextColumn("{task.description:<10}"), BarColumn(), TimeElapsedColumn(), console=console
    )
    task = bar.add_task("convert", total=1.0)
    timer = threading.Timer(delay_s, bar.start)
    timer.daemon = True
    timer.start()

    def update(stage: str, fraction: float) -> None:
        bar.update(task, completed=fraction, description=stage)

    try:
        yield update
    finally:
        timer.cancel()
        bar.stop()


def _title_card(
    text: str, background: Path | None, profile_name: str
) -> tuple[Any, Any, list[str]]:
    """The title card's picture and depth, at the display's view aspect (nothing cropped)."""
    from conversion.imageio import read_image
    from conversion.text_card import text_card
    from lfd.profiles import resolve_profile

    aspect = resolve_profile(profile_name).viewing.quilt.aspect
    height = 2048
    picture = None if background is None else read_image(background, alpha="drop")
    card = text_card(text, width=max(16, round(height * aspect)), height=height,
                     background=picture)  # fmt: skip
    lines = " / ".join(card.lines)
    return card.image, card.depth, [f"title card: {len(card.lines)} line(s) ({lines})"]


def _stereo_match_side(profile_name: str) -> int:
    """The matcher's working size for a conversion: the views' longest side, at least 640.

    Finer disparity is resampled away at the view size, and the matcher's cost grows
    with the cube of the side (pixels times search range): for a 1536x2048 pair to a
    Portrait, 640 instead of 800 halves the matcher's time (measured), at 0.5 dB of the
    middle view on Middlebury (``docs/benchmarks.md``).
    """
    from lfd.profiles import resolve_profile

    preset = resolve_profile(profile_name).viewing.quilt
    return max(640, preset.width // preset.columns, preset.height // preset.rows)


def _check_outputs(
    input_path: Path | None,
    depth_path: Path | None,
    profile_name: str,
    out_path: Path,
    quilt_path: Path | None,
    views_dir: Path | None,
    preview_path: Path | None,
    rgbd_path: Path | None,
) -> None:
    """Refuse, before any work, outputs that would overwrite an input or each other."""
    import re

    from conversion.imageio import WRITE_EXTENSIONS
    from conversion.preview import PREVIEW_EXTENSIONS
    from conversion.quilt import parse_quilt_name
    from lfd.errors import InputError
    from lfd.files import check_not_input

    # Formats first: a typo must not cost a whole conversion (and leave half the outputs).
    for path in (out_path, rgbd_path):
        if path is not None and path.suffix.lower() not in WRITE_EXTENSIONS:
            known = ", ".join(sorted(WRITE_EXTENSIONS))
            raise InputError(f"unknown output format (use {known})", path=str(path))
    if preview_path is not None and preview_path.suffix.lower() not in PREVIEW_EXTENSIONS:
        raise InputError(
            f"a preview is {', '.join(PREVIEW_EXTENSIONS)}, not {preview_path.suffix or 'no extension'}",
            path=str(preview_path),
        )

    folders: list[tuple[Path | None, str]] = [(views_dir, r"(view|mask)_\d+\.png")]
    quilt_file = quilt_path
    if quilt_path is not None and (quilt_path.is_dir() or not quilt_path.suffix):
        # The quilt gets its standard name in that folder: {panel stem}_qs...
        folders.append((quilt_path, re.escape(out_path.stem) + r"_qs\d+x\d+.*"))
        quilt_file = None
    elif quilt_path is not None and parse_quilt_name(quilt_path) is None:
        folders.append((quilt_path.parent, re.escape(quilt_path.stem) + r"_qs\d+x\d+.*"))
        quilt_file = None
    check_not_input(
        [out_path, quilt_file, preview_path, rgbd_path],
        [input_path, depth_path, profile_name],
        output_folders=folders,
    )


@click.command(cls=RoutesVideo)  # a video INPUT goes to lfd/cli/convert_video.py
@click.argument(
    "input_path",
    metavar="[INPUT]",
    required=False,
    type=click.Path(dir_okay=False, path_type=Path),
)
@click.option(
    "--text",
    "card_text",
    default=None,
    help="Make a 3D title card of this text (INPUT, if given, is its background picture).",
)
@click.option(
    "--text-model",
    default=None,
    help="With --text: a local diffusers text-to-image pipeline (folder or cached repo id) "
    "that paints the prompt instead of a title card.",
)
@click.option(
    "--profile",
    "profile_name",
    default="lkg-portrait",
    show_default=True,
    help="Profile: a file, a stored serial or a model id.",
)
@click.option(
    "-o",
    "--out",
    "out_path",
    required=True,
    type=click.Path(dir_okay=False, path_type=Path),
    help="The interlaced panel image (PNG).",
)
@click.option(
    "--quilt",
    "quilt_path",
    type=click.Path(path_type=Path),
    default=None,
    help="Also write the quilt (standard name added when missing).",
)
@click.option(
    "--views-dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Also write view_NN.png and mask_NN.png here.",
)
@click.option(
    "--depth",
    "depth_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Depth file (PNG/TIFF/.npy/PFM).",
)
@click.option(
    "--depth-kind", type=click.Choice(DEPTH_KIND_NAMES), default="inverse", show_default=True
)
@click.option(
    "--depth-invalid",
    type=FiniteFloat(),
    default=None,
    help="Depth value meaning unknown (any finite number).",
)
@click.option(
    "--depth-model",
    type=click.Choice(DEPTH_MODEL_NAMES),
    default="auto",
    show_default=True,
    help="Depth without --depth.",
)
@click.option(
    "--rgbd-input", is_flag=True, help="INPUT is an RGB-D image (colour and depth side by side)."
)
@click.option(
    "--rgbd-side",
    type=click.Choice(["right", "left", "bottom", "top"]),
    default="right",
    show_default=True,
)
@click.option(
    "--rgbd-near", type=click.Choice(["white", "black"]), default="white", show_default=True
)
@click.option(
    "--no-embedded-depth",
    is_flag=True,
    help="Ignore depth the photo carries (HEIC depth image, GDepth, Dynamic Depth).",
)
@click.option(
    "--stereo",
    default=None,
    metavar="RIGHT|sbs|ou|pair",
    help="INPUT is the left eye: the right eye's file, sbs/ou (both in INPUT), or pair "
    "(INPUT is an MPO or spatial HEIF); depth from the pair's disparity, views between and "
    "beyond the eyes, disocclusions filled from the other eye before --inpaint.",
)
@click.option(
    "--inpaint",
    "inpaint_method",
    type=click.Choice(INPAINT_NAMES),
    default="layered",
    show_default=True,
)
@click.option(
    "--views",
    "view_count",
    type=click.IntRange(1, 256),
    default=None,
    help="Number of views (default: the profile's quilt).",
)
@click.option(
    "--depthiness",
    type=FiniteFloat(0, 100),
    default=1.0,
    show_default=True,
    help="Scales the depth range (0-100).",
)
@click.option("--fit", type=click.Choice(["cover", "contain"]), default="cover", show_default=True)
@click.option(
    "--preview",
    "preview_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="A GIF/WebP/MP4 sweep of the views.",
)
@click.option(
    "--rgbd-out",
    "rgbd_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Also write an RGB-D image.",
)
def convert(
    input_path: Path | None,
    card_text: str | None,
    text_model: str | None,
    profile_name: str,
    out_path: Path,
    quilt_path: Path | None,
    views_dir: Path | None,
    depth_path: Path | None,
    depth_kind: str,
    depth_invalid: float | None,
    depth_model: str,
    rgbd_input: bool,
    rgbd_side: str,
    rgbd_near: str,
    no_embedded_depth: bool,
    stereo: str | None,
    inpaint_method: str,
    view_count: int | None,
    depthiness: float,
    fit: str,
    preview_path: Path | None,
    rgbd_path: Path | None,
) -> None:
    """Convert a 2D picture (and its depth) into a panel image and a quilt."""
    from lfd.errors import InputError

    if rgbd_input and depth_path is not None:
        raise InputError("give either --rgbd-input or --depth, not both")
    if card_text is not None:
        if rgbd_input or depth_path is not None or stereo is not None:
            raise InputError("--text makes its own depth: drop --depth, --rgbd-input, --stereo")
        depth_kind, depth_invalid = "inverse", None
    elif text_model is not None:
        raise InputError('--text-model needs --text "prompt"')
    elif input_path is None:
        raise InputError('give a picture (INPUT) or a title card text (--text "...")')
    _check_outputs(input_path, depth_path, profile_name, out_path, quilt_path, views_dir,
                   preview_path, rgbd_path)  # fmt: skip
    # The pipeline (numba kernels) loads only once the arguments are known to be good.
    from conversion.pipeline import convert as run_convert
    from conversion.pipeline import write_conversion

    started = time.perf_counter()
    image: Any = input_path
    depth: Any = depth_path
    source_notes: list[str] = []
    other_eye: Any = None
    if card_text is not None and text_model is not None:
        if input_path is not None:
            raise InputError("--text-model paints the whole picture: give no INPUT")
        from conversion.text_to_image import text_to_image

        image, depth = text_to_image(card_text, model=text_model), None
        source_notes = [f"text-to-image: {text_model}"]
    elif card_text is not None:
        image, depth, source_notes = _title_card(card_text, input_path, profile_name)
    elif stereo is not None:
        if rgbd_input or depth_path is not None:
            raise InputError("give one of --stereo, --rgbd-input or --depth")
        from conversion.stereo import stereo_depth
        from conversion.stereo.pairs import PAIR_LAYOUTS, load_stereo_pair
        from lfd.files import check_not_input

        if stereo not in (*PAIR_LAYOUTS, "pair"):
            check_not_input([out_path, preview_path, rgbd_path], [Path(stereo)])

        pair = load_stereo_pair(input_path, None if stereo == "pair" else stereo)
        found = stereo_depth(pair, match_side=_stereo_match_side(profile_name))
        depth, source_notes, other_eye = found.depth, list(found.notes), found.other_eye
        image = pair.left
    elif depth_path is None and not rgbd_input:
        from conversion.depth.embedded import picture_with_embedded_depth

        picture, embedded, source_notes = picture_with_embedded_depth(
            input_path, use_depth=not no_embedded_depth
        )
        image = input_path if picture is None else picture
        depth = embedded
    if rgbd_input:
        from conversion.imageio import read_image
        from conversion.inputs import split_rgbd

        image, depth = split_rgbd(
            read_image(input_path, alpha="drop"),
            depth_side=rgbd_side,
            near=rgbd_near,  # type: ignore[arg-type]
        )
    with progress_display() as progress:
        result = run_convert(
            image,
            profile=profile_name,
            depth=depth,
            depth_kind=depth_kind,
            depth_invalid=depth_invalid,
            depth_model=depth_model,
            inpaint=inpaint_method,
            views=view_count,
            depthiness=depthiness,
            fit=fit,  # type: ignore[arg-type]
            progress=progress,
            other_eye=other_eye,
        )
        progress("write", 1.0)
        written = write_conversion(
            result,
            out_path,
            quilt_path=quilt_path,
            views_dir=views_dir,
            preview_path=preview_path,
            rgbd_path=rgbd_path,
        )
    for note in [*source_notes, *result.warnings]:
        click.echo(f"note     {note}", err=True)
    layout = result.layout
    click.echo(
        f"profile  {result.profile_name} ({result.panel.shape[1]}x{result.panel.shape[0]}, "
        f"{layout.view_count} views of {layout.tile_width}x{layout.tile_height})"
    )
    guess = " (a rough guess)" if result.depth.is_guess else ""
    click.echo(f"depth    {result.depth.backend}{guess}; inpaint {inpaint_method}")
    for kind, path in written.items():
        click.echo(f"{kind:<8} {path}")
    click.echo(
        f"took     {time.perf_counter() - started:.2f} s; show it with: lfd show {written['panel']}"
    )
