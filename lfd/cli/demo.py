"""``lfd demo``: the README's main job on an embedded default.

Generates the sample scene (:mod:`conversion.samples`, ray-cast with exact depth, so the
result looks right without any depth model), converts it for a profile (default: the
Looking Glass Portrait template) through the default pipeline (layered inpainting), and
writes the interlaced panel image, the quilt (standard name) and a preview GIF sweeping
the views, printing where they are. ``--numbered`` writes the numbered-view test quilt
instead (which view each eye receives: a check of the lens parameters).
"""

from __future__ import annotations

import time
from pathlib import Path

import click


def _numbered(out_dir: Path, profile_name: str, filter_name: str) -> None:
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
    help="Interlacing filter (--numbered only; the conversion uses nearest).",
)
@click.option("--numbered", is_flag=True, help="Write the numbered-view test quilt instead.")
def demo(out_dir: Path, profile_name: str, filter_name: str, numbered: bool) -> None:
    """Convert a generated sample scene (exact depth) for a panel: panel image, quilt, preview."""
    from lfd.files import make_folder

    make_folder(out_dir)  # first: a folder that cannot be made must not cost the whole job
    if numbered:
        _numbered(out_dir, profile_name, filter_name)
        return
    from conversion.imageio import write_image
    from conversion.pipeline import convert, write_conversion
    from conversion.samples import sample_picture
    from lfd.profiles import resolve_profile

    started = time.perf_counter()
    profile = resolve_profile(profile_name)
    preset = profile.viewing.quilt
    tile_width, tile_height = preset.width // preset.columns, preset.height // preset.rows
    picture, depth = sample_picture(tile_width, tile_height)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_image(out_dir / "sample_scene.png", picture)
    result = convert(picture, profile=profile, depth=depth, depth_kind="metric")
    written = write_conversion(
        result,
        out_dir / f"sample_scene_panel_{profile.name}.png",
        quilt_path=out_dir / "sample_scene_quilt.png",
        preview_path=out_dir / "sample_scene_preview.gif",
    )
    layout = result.layout
    click.echo(
        f"profile  {profile.name} ({profile.panel.width}x{profile.panel.height}, "
        f"{layout.view_count} views of {layout.tile_width}x{layout.tile_height})"
    )
    click.echo(f"source   {out_dir / 'sample_scene.png'} (generated, exact depth)")
    click.echo(f"quilt    {written['quilt']}")
    click.echo(f"panel    {written['panel']}")
    click.echo(f"preview  {written['preview']}")
    click.echo(
        f"took     {time.perf_counter() - started:.2f} s; show it with: lfd show {written['panel']}"
    )
