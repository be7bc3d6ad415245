"""``lfd interlace``: turn a quilt (or a folder of views) into a panel's native image.

::

    lfd interlace INPUT --profile P -o OUT.png [--filter nearest|linear]
                  [--cols C --rows R] [--method fast|reference|gpu]

INPUT is a quilt image or a folder of views (``view_00.png``, … sorted naturally,
leftmost camera first). The quilt layout comes from, in order:

1. ``--cols/--rows`` when given (they win over the file name, which is then reported);
2. the quilt's file name (``name_qs{cols}x{rows}a{aspect}.png``);
3. the profile's quilt preset (``profile.viewing.quilt``), for a folder only when its
   view count matches.

The tile size always comes from the image itself (``width // cols``), not the preset.
Heavy modules (numpy, OpenCV, numba) load only when the command runs.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import click

from lfd.errors import InputError

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray

    from conversion.quilt import QuiltLayout
    from lfd.profiles.model import ToneResponse
    from lfd.profiles.render import RenderParameters

__all__ = ["FILTER_NAMES", "METHOD_NAMES", "interlace", "load_profile"]

# Spelled out (not read from conversion.interlace) so `lfd interlace --help` imports
# no numpy; tests check they match INTERLACE_METHODS and FILTERS.
METHOD_NAMES: tuple[str, ...] = ("fast", "reference", "gpu")
FILTER_NAMES: tuple[str, ...] = ("nearest", "linear")

#: A progress display appears only for work that has already taken this long (s).
PROGRESS_DELAY_S = 1.0


class QuiltPreset(Protocol):
    """What the CLI reads from ``profile.viewing.quilt``."""

    columns: int
    rows: int
    width: int
    height: int
    aspect: float


def load_profile(name: str) -> tuple[RenderParameters, QuiltPreset | None, ToneResponse | None]:
    """Resolve a profile (path, serial or model name) to render parameters, its quilt preset
    and its measured tone response (None when not calibrated).

    Raises
    ------
    ProfileNotFoundError
        No profile answers to ``name``.
    ProfileError
        The profile is invalid.
    """
    from lfd.profiles import resolve_profile
    from lfd.profiles.render import render_parameters

    profile = resolve_profile(name)
    viewing = getattr(profile, "viewing", None)
    return render_parameters(profile), getattr(viewing, "quilt", None), profile.colour


@contextlib.contextmanager
def delayed_status(message: str, delay_s: float = PROGRESS_DELAY_S) -> Iterator[None]:
    """Show a rich spinner on stderr, but only once the work has taken ``delay_s`` seconds."""
    from rich.console import Console

    console = Console(stderr=True)
    if not console.is_terminal:
        yield
        return
    status = console.status(message)
    lock = threading.Lock()
    finished = False

    def start() -> None:
        with lock:  # never start the spinner after the work has finished
            if not finished:
                status.start()

    timer = threading.Timer(delay_s, start)
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        timer.cancel()
        with lock:
            finished = True
            status.stop()


def _layout_for_file(
    path: Path,
    width: int,
    height: int,
    columns: int | None,
    rows: int | None,
    preset: QuiltPreset | None,
) -> tuple[QuiltLayout, str]:
    """The layout of a quilt image and where it came from (for the summary line)."""
    from conversion.quilt import QuiltLayout, parse_quilt_name

    name = parse_quilt_name(path)
    aspect = name.aspect if name is not None else None
    if columns is not None and rows is not None:
        source = "--cols/--rows"
        if name is not None and (name.columns, name.rows) != (columns, rows):
            source += f" (overriding {name.columns}x{name.rows} from the file name)"
    elif name is not None:
        columns, rows, source = name.columns, name.rows, "file name"
    elif preset is not None:
        columns, rows, source = preset.columns, preset.rows, "profile quilt preset"
        aspect = preset.aspect
    else:
        raise InputError(
            "no quilt layout: the name has no '_qs{cols}x{rows}' tag, no --cols/--rows "
            "were given and the profile has no quilt preset",
            path=str(path),
        )
    if aspect is None and preset is not None:
        aspect = preset.aspect
    if width < columns or height < rows:
        raise InputError(
            f"a {width}x{height} image cannot hold {columns}x{rows} tiles", path=str(path)
        )
    return QuiltLayout(columns, rows, width, height, aspect), source


def _quilt_from_folder(
    path: Path, columns: int | None, rows: int | None, preset: QuiltPreset | None
) -> tuple[NDArray[Any], QuiltLayout, str]:
    from conversion.quilt import QuiltLayout, read_view_folder, views_to_quilt

    views = read_view_folder(path)
    count, tile_height, tile_width = views.shape[:3]
    if columns is not None and rows is not None:
        source = "--cols/--rows"
    elif preset is not None and preset.columns * preset.rows == count:
        columns, rows, source = preset.columns, preset.rows, "profile quilt preset"
    else:
        preset_text = (
            f", the profile's {preset.columns}x{preset.rows} preset does not fit" if preset else ""
        )
        raise InputError(
            f"{count} views: give --cols and --rows with cols·rows = {count}{preset_text}",
            path=str(path),
        )
    if columns * rows != count:
        raise InputError(
            f"--cols {columns} --rows {rows} make {columns * rows} tiles, the folder has "
            f"{count} views",
            path=str(path),
        )
    aspect = preset.aspect if preset is not None else None
    layout = QuiltLayout.from_tiles(columns, rows, tile_width, tile_height, aspect)
    return views_to_quilt(views, layout), layout, f"{count} views, {source}"


def _read_input(
    path: Path, columns: int | None, rows: int | None, preset: QuiltPreset | None
) -> tuple[NDArray[np.uint8] | NDArray[np.uint16], QuiltLayout, str]:
    from conversion.imageio import read_image

    if path.is_dir():
        return _quilt_from_folder(path, columns, rows, preset)
    quilt = read_image(path)
    layout, source = _layout_for_file(path, quilt.shape[1], quilt.shape[0], columns, rows, preset)
    return quilt, layout, source


@click.command("interlace")
@click.argument("input_path", metavar="INPUT", type=click.Path(path_type=Path))
@click.option(
    "-p",
    "--profile",
    "profile_name",
    required=True,
    metavar="P",
    help="Display profile: a profile file, a serial in the store, or a model name.",
)
@click.option(
    "-o",
    "--output",
    required=True,
    type=click.Path(dir_okay=False, path_type=Path),
    help="Output image (.png, .tif; .jpg/.webp for 8-bit), written atomically.",
)
@click.option(
    "--filter",
    "filter_name",
    type=click.Choice(FILTER_NAMES),
    default="nearest",
    show_default=True,
    help="nearest: one view per subpixel; linear: blend the two nearest views.",
)
@click.option("--cols", type=click.IntRange(1, 256), help="Quilt columns, 1-256 (with --rows).")
@click.option("--rows", type=click.IntRange(1, 256), help="Quilt rows, 1-256 (with --cols).")
@click.option(
    "--method",
    type=click.Choice(METHOD_NAMES),
    default="fast",
    show_default=True,
    help="fast: cached plan + numba; reference: the float64 formula (slow, for checking); "
    "gpu: the OpenGL shader (needs a display).",
)
def interlace(
    input_path: Path,
    profile_name: str,
    output: Path,
    filter_name: str,
    cols: int | None,
    rows: int | None,
    method: str,
) -> None:
    """Interlace a quilt or a folder of views for a panel (native resolution, 1:1)."""
    if (cols is None) != (rows is None):
        raise click.UsageError("--cols and --rows go together")
    if not input_path.exists():
        raise InputError("no such file or folder", path=str(input_path))
    from conversion.imageio import WRITE_EXTENSIONS

    if output.suffix.lower() not in WRITE_EXTENSIONS:
        known = ", ".join(sorted(WRITE_EXTENSIONS))
        raise InputError(f"unknown output format (use {known})", path=str(output))
    from lfd.files import check_not_input

    check_not_input([output], [input_path, profile_name])
    started = time.perf_counter()
    with delayed_status(f"interlacing {input_path.name}"):
        params, preset, tone = load_profile(profile_name)
        quilt, layout, source = _read_input(input_path, cols, rows, preset)
        if quilt.dtype.name != "uint8" and output.suffix.lower() in (".jpg", ".jpeg", ".webp"):
            raise InputError(f"a {quilt.dtype} quilt needs a .png or .tif output", path=str(output))
        from conversion.imageio import write_image
        from conversion.interlace import interlace as interlace_quilt

        image = interlace_quilt(quilt, params, layout, method=method, filter=filter_name)  # type: ignore[arg-type]
        if tone is not None:
            # The unit's measured tone response: send the codes that make it show the
            # content's intended tone (conversion.tone, equation (1)).
            from conversion.tone import apply_tone_response

            image = apply_tone_response(image, tone)
        write_image(output, image)
    elapsed = time.perf_counter() - started
    click.echo(
        f"wrote {output} ({params.width}x{params.height}) from {layout} [{source}], "
        f"{filter_name}/{method}{', tone-compensated' if tone is not None else ''}, {elapsed:.2f} s"
    )
