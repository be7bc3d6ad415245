"""``lfd profiles``: list, show, import, export, validate, path."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from lfd.errors import ProfileError
from lfd.profiles import (
    ProfileStore,
    dumps_profile,
    list_templates,
    load_profile_file,
    load_template,
    model_from_serial,
    render_parameters,
    resolve_profile,
    save_profile_file,
    templates_dir,
)
from lfd.profiles.model import DisplayProfile, Provenance, profile_from_dict

FORMAT_CHOICE = click.Choice(["lfd", "looking-glass"])


def _summary(profile: DisplayProfile, kind: str) -> dict[str, object]:
    return {
        "kind": kind,
        "name": profile.name,
        "model": profile.identity.model,
        "serial": profile.identity.serial,
        "panel": f"{profile.panel.width}x{profile.panel.height}",
        "dpi": profile.panel.dpi,
        "views": profile.viewing.quilt.views,
        "nominal": profile.provenance.nominal,
        "source": profile.provenance.source,
    }


@click.group()
def profiles() -> None:
    """Display profiles: model templates shipped with lfd and per-unit profiles in the user store."""


@profiles.command("list")
@click.option("--json", "as_json", is_flag=True, help="One JSON object per line.")
def list_command(as_json: bool) -> None:
    """List the units in the user store and the model templates."""
    rows = [_summary(p, "unit") for p in ProfileStore().profiles()]
    rows += [_summary(load_template(m), "template") for m in list_templates()]
    if as_json:
        for row in rows:
            click.echo(json.dumps(row))
        return
    from rich.console import Console
    from rich.table import Table

    table = Table("kind", "name", "model", "panel", "DPI", "views", "values")
    table.columns[1].no_wrap = True
    for row in rows:
        table.add_row(
            str(row["kind"]),
            str(row["name"]),
            "" if row["model"] == row["name"] else str(row["model"]),
            str(row["panel"]),
            f"{row['dpi']:g}",
            str(row["views"]),
            "nominal" if row["nominal"] else str(row["source"]),
        )
    Console().print(table)


@profiles.command("show")
@click.argument("name")
@click.option("--json", "as_json", is_flag=True, help="The profile as lfd JSON.")
def show_command(name: str, as_json: bool) -> None:
    """Show a profile: a file, a serial in the store, or a model id."""
    profile = resolve_profile(name)
    if as_json:
        click.echo(profile.to_json(), nl=False)
        return
    params = render_parameters(profile)
    lens, panel, viewing = profile.lens, profile.panel, profile.viewing
    lines = [
        f"{profile.name}  ({profile.identity.vendor}, model {profile.identity.model})",
        f"  panel    {panel.width}x{panel.height} px, {panel.dpi:g} DPI, {panel.subpixel_order}"
        + (
            f", cell pattern {panel.cell_pattern_mode} ({len(panel.subpixel_cells)} cells)"
            if panel.subpixel_cells
            else ""
        ),
        f"  lens     pitch {lens.pitch!r} lpi, slope {lens.slope!r} ({lens.angle_degrees:.4f} deg), "
        f"center {lens.center!r}, invView {int(lens.inv_view)}",
        f"  derived  pitch' {params.pitch:.6f}, tilt {params.tilt:.6f}, subp {params.subp:.6g}",
        f"  viewing  cone {viewing.view_cone:g} deg, quilt {viewing.quilt.columns}x{viewing.quilt.rows} "
        f"({viewing.quilt.views} views) {viewing.quilt.width}x{viewing.quilt.height} a{viewing.quilt.aspect:g}",
        f"  source   {profile.provenance.source}"
        + (" (nominal values, not this unit's)" if profile.provenance.nominal else "")
        + (f" from {profile.provenance.origin}" if profile.provenance.origin else ""),
    ]
    click.echo("\n".join(lines))


@profiles.command("import")
@click.argument("file", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "--serial", help="Serial to store it under (when the file has none or a redacted one)."
)
@click.option("--json", "as_json", is_flag=True, help="Print the stored path as JSON.")
def import_command(file: Path, serial: str | None, as_json: bool) -> None:
    """Import a profile (visual.json or lfd JSON) into the user store, keyed by serial."""
    profile = load_profile_file(file)
    if serial:
        # Validated like any profile (model_copy would skip validation: a 20 000-character
        # serial would be stored, then be invalid to every reader).
        document = profile.model_dump()
        document["identity"]["serial"] = serial
        profile = profile_from_dict(document, source=f"{file} with --serial")
    unit_serial = profile.identity.serial or ""
    model = model_from_serial(unit_serial)
    if not unit_serial.strip() or (
        model and max(len(p) for p in model.serial_prefixes) >= len(unit_serial.rstrip("-"))
    ):
        raise ProfileError(
            f"serial '{unit_serial}' does not name a unit (redacted or empty); pass --serial",
            field="serial",
            source=str(file),
        )
    if profile.provenance.source == "template":
        profile = profile.model_copy(
            update={
                "provenance": Provenance(
                    source="import", origin=str(file), nominal=True, method="template import"
                )
            }
        )
    path = ProfileStore().save(profile)
    if as_json:
        click.echo(json.dumps({"serial": unit_serial, "path": str(path)}))
    else:
        click.echo(f"stored {unit_serial} in {path}")


@profiles.command("export")
@click.argument("name")
@click.option("--format", "fmt", type=FORMAT_CHOICE, default="lfd", show_default=True)
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    help="File to write (default: stdout).",
)
def export_command(name: str, fmt: str, output: Path | None) -> None:
    """Export a profile, e.g. as a Looking Glass visual.json."""
    profile = resolve_profile(name)
    if output is None:
        click.echo(dumps_profile(profile, fmt), nl=False)  # type: ignore[arg-type]
    else:
        from lfd.files import check_not_input

        store_file = ProfileStore().path_for(name) if name.strip() else None
        check_not_input([output], [name, store_file])
        save_profile_file(profile, output, fmt)  # type: ignore[arg-type]
        click.echo(f"wrote {output}", err=True)


@profiles.command("validate")
@click.argument("file", type=click.Path(path_type=Path))
def validate_command(file: Path) -> None:
    """Check a profile file: exit 0 when valid, 2 (with the reason) when not."""
    profile = load_profile_file(file)
    click.echo(f"{file}: valid ({profile.name}, {profile.panel.width}x{profile.panel.height})")


@profiles.command("path")
@click.option("--json", "as_json", is_flag=True)
def path_command(as_json: bool) -> None:
    """Print where the user store and the template library are."""
    store, library = ProfileStore().root, templates_dir()
    if as_json:
        click.echo(json.dumps({"store": str(store), "templates": str(library)}))
    else:
        click.echo(f"store      {store}\ntemplates  {library}")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(profiles())
