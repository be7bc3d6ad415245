"""``lfd demo``: the README's main job on an embedded default.

Writes a numbered-view test quilt for a profile (default: the Looking Glass Portrait
template) and interlaces it into the native panel image, printing where both are.
"""

from __future__ import annotations

import time
from pathlib import Path

import click


@click.command()
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("lfd-demo"),
    show_default=True,
    help="Folder for the outputs.",
)
@click.option(
    "--profile",
    "profile_name",
    default="lkg-portrait",
    show_default=True,
    help="Profile: a file, a stored serial or a model id.",
)
@click.option(
    "--filter",
    "filter_name",
    type=click.Choice(["nearest", "linear"]),
    default="nearest",
    show_default=True,
)
def demo(out_dir: Path, profile_name: str, filter_name: str) -> None:
    """Write a numbered-view test quilt and interlace it for a panel."""
    from conversion.imageio import write_image
    from conversion.interlace import interlace
    from conversion.numbered_views import numbered_views
    from conversion.quilt import QuiltLayout, format_quilt_name, views_to_quilt
    from lfd.profiles import render_parameters, resolve_profile

    profile = resolve_profile(profile_name)
    preset = profile.viewing.quilt
    layout = QuiltLayout(preset.columns, preset.rows, preset.width, preset.height, preset.aspect)
    started = time.perf_counter()
    views = numbered_views(layout.view_count, layout.tile_width, layout.tile_height)
    quilt = views_to_quilt(views, layout)
    panel = interlace(quilt, render_parameters(profile), layout, filter=filter_name)
    out_dir.mkdir(parents=True, exist_ok=True)
    quilt_path = write_image(out_dir / format_quilt_name("numbered_views", layout), quilt)
    panel_path = write_image(out_dir / f"numbered_views_panel_{profile.name}.png", panel)
    elapsed = time.perf_counter() - started
    click.echo(
        f"profile  {profile.name} ({profile.panel.width}x{profile.panel.height}, {layout.view_count} views)"
    )
    click.echo(f"quilt    {quilt_path}")
    click.echo(f"panel    {panel_path}")
    click.echo(f"took     {elapsed:.2f} s; show it with: lfd show {panel_path}")
