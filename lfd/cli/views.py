"""``lfd views``: render views of an image at given camera positions (the expert path).

::

    lfd views IMAGE --depth FILE --depth-kind disparity|metric|inverse
              [--disparity-scale S] [--fx F --focal-distance D]
              --positions P1,P2,... --out DIR [--inpaint METHOD] [--depth-invalid V]

With ``disparity``, a pixel at ``x`` lands at ``x − p·value·S``; with ``metric``, at
``x − fx·p·(1/Z − 1/D)``. Writes ``DIR/view_00.png …`` in the order given, and
``DIR/mask_00.png …`` (255 = a hole the renderer left: a disocclusion or a part the
source frame does not reach). See :func:`conversion.pipeline.render_views`.
"""

from __future__ import annotations

from pathlib import Path

import click

from lfd.cli.options import DEPTH_KIND_NAMES, INPAINT_NAMES, FiniteFloat
from lfd.errors import InputError

__all__ = ["parse_positions", "views"]

#: Most camera positions in one run (a quilt holds at most 256 views).
MAX_POSITIONS = 256


def parse_positions(text: str) -> list[float]:
    """``"-1,0,0.5"`` -> ``[-1.0, 0.0, 0.5]``: finite numbers, 1 to :data:`MAX_POSITIONS`
    of them; a one-line :class:`InputError` otherwise."""
    import math

    values: list[float] = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        try:
            value = float(part)
        except ValueError:
            raise InputError(f"--positions: {part!r} is not a number") from None
        if not math.isfinite(value):
            raise InputError(f"--positions: {part!r} is not finite")
        values.append(value)
    if not values:
        raise InputError("--positions needs at least one number (e.g. -1,0,1)")
    if len(values) > MAX_POSITIONS:
        raise InputError(
            f"--positions: {len(values)} positions, at most {MAX_POSITIONS} (one view each)"
        )
    return values


@click.command()
@click.argument("image", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "--depth",
    "depth_path",
    default=None,
    type=click.Path(dir_okay=False, path_type=Path),
    help="Depth file: 8/16-bit PNG or TIFF, .npy, or PFM (or --stereo).",
)
@click.option(
    "--depth-kind",
    type=click.Choice(DEPTH_KIND_NAMES),
    default=None,
    help="What the depth values are (needed with --depth).",
)
@click.option(
    "--stereo",
    "stereo",
    default=None,
    metavar="RIGHT|sbs|ou|pair",
    help="IMAGE is the left eye of a stereo pair: the right eye's file, sbs/ou (both in "
    "IMAGE), or pair (IMAGE is an MPO or spatial HEIF); positions in baselines (0 = left, "
    "1 = right).",
)
@click.option(
    "--disparity-scale",
    type=FiniteFloat(-1e6, 1e6),
    default=1.0,
    show_default=True,
    help="disparity: pixels per unit of position per depth value (|S| <= 1e6).",
)
@click.option(
    "--fx",
    type=FiniteFloat(0, 1e7, min_open=True),
    default=None,
    help="metric/inverse: focal length, pixels (0 < fx <= 1e7).",
)
@click.option(
    "--focal-distance",
    type=FiniteFloat(0, 1e12, min_open=True),
    default=None,
    help="metric/inverse: depth of the focal plane (no motion), scene units (> 0).",
)
@click.option(
    "--positions",
    "positions_text",
    required=True,
    metavar="P1,P2,...",
    help="Camera offsets, in output order.",
)
@click.option(
    "--out",
    "out_dir",
    required=True,
    type=click.Path(file_okay=False, path_type=Path),
    help="Folder for view_NN.png and mask_NN.png.",
)
@click.option(
    "--inpaint",
    "inpaint_method",
    type=click.Choice(INPAINT_NAMES),
    default="layered",
    show_default=True,
    help="How holes are filled (as lfd convert; 'none' leaves them black).",
)
@click.option(
    "--depth-invalid",
    type=FiniteFloat(),
    default=None,
    help="Depth value meaning unknown (Middlebury: 0; any finite number).",
)
def views(
    image: Path,
    depth_path: Path,
    depth_kind: str,
    disparity_scale: float,
    fx: float | None,
    focal_distance: float | None,
    positions_text: str,
    out_dir: Path,
    inpaint_method: str,
    depth_invalid: float | None,
    stereo: str | None,
) -> None:
    """Render views of IMAGE from cameras at --positions, with hole masks."""
    import time

    if stereo is not None:
        if depth_path is not None:
            raise InputError("give either --stereo or --depth, not both")
        _stereo_views(image, stereo, parse_positions(positions_text), out_dir, inpaint_method)
        return
    if depth_path is None or depth_kind is None:
        raise InputError("lfd views needs --depth FILE and --depth-kind (or --stereo)")

    from conversion.pipeline import render_views
    from conversion.quilt import write_view_folder
    from lfd.files import check_not_input

    positions = parse_positions(positions_text)
    check_not_input([], [image, depth_path], output_folders=[(out_dir, r"(view|mask)_\d+\.png")])
    started = time.perf_counter()
    result = render_views(
        image,
        depth_path,
        positions,
        depth_kind=depth_kind,
        disparity_scale=disparity_scale,
        fx=fx,
        focal_distance=focal_distance,
        depth_invalid=depth_invalid,
        inpaint=inpaint_method,
    )
    files = write_view_folder(out_dir, result.views)
    write_view_folder(out_dir, result.holes.astype("uint8") * 255, prefix="mask_")
    for note in result.warnings:
        click.echo(f"note     {note}", err=True)
    holes = float(result.holes.mean()) * 100
    click.echo(f"views    {len(files)} in {out_dir} (view_00.png ..., mask_00.png ...)")
    click.echo(f"holes    {holes:.2f} % of pixels, filled with '{inpaint_method}'")
    click.echo(f"took     {time.perf_counter() - started:.2f} s")


def _stereo_views(
    image: Path, stereo: str, positions: list[float], out_dir: Path, inpaint_method: str
) -> None:
    """``lfd views LEFT --stereo RIGHT|sbs|ou|pair``: views from both eyes' real pixels."""
    import time

    from conversion.quilt import write_view_folder
    from conversion.stereo.pairs import load_stereo_pair
    from conversion.stereo.synthesis import stereo_views
    from lfd.files import check_not_input

    layout = None if stereo == "pair" else stereo
    inputs = [image] if layout in (None, "sbs", "ou") else [image, Path(stereo)]
    check_not_input([], inputs, output_folders=[(out_dir, r"(view|mask)_\d+\.png")])
    started = time.perf_counter()
    fill = inpaint_method if inpaint_method in ("none", "telea", "ns") else "telea"
    result = stereo_views(load_stereo_pair(image, layout), positions, inpaint=fill)
    files = write_view_folder(out_dir, result.views)
    write_view_folder(out_dir, result.holes.astype("uint8") * 255, prefix="mask_")
    notes = list(result.warnings)
    if fill != inpaint_method:
        notes.append(f"stereo views fill what neither eye saw with telea, not {inpaint_method}")
    for note in notes:
        click.echo(f"note     {note}", err=True)
    other = float(result.from_other_eye.mean()) * 100
    holes = float(result.holes.mean()) * 100
    click.echo(f"views    {len(files)} in {out_dir} (view_00.png ..., mask_00.png ...)")
    click.echo(f"holes    {other:.2f} % from the other eye, {holes:.2f} % filled with '{fill}'")
    click.echo(f"took     {time.perf_counter() - started:.2f} s")
