"""``lfd models``: list the model weights lfd can use, and fetch them explicitly."""

from __future__ import annotations

import json

import click

from lfd.models import DEFAULT_MODEL, MODELS, fetch_model, get_model, installed_model


def _size_text(size: int | None) -> str:
    return "?" if size is None else f"{size / 1e6:.0f} MB"


@click.group()
def models() -> None:
    """Model weights: what is installed, where, under which licence; fetch them explicitly.

    Conversion never downloads; weights come only from 'lfd models fetch'.
    """


@models.command("list")
@click.option("--json", "as_json", is_flag=True, help="One JSON object per line.")
@click.option("--verify", is_flag=True, help="Also check every installed file's sha256.")
def list_command(as_json: bool, verify: bool) -> None:
    """List the known models: installed or not, where, licence, commercial use."""
    for spec in MODELS.values():
        found = installed_model(spec, verify=verify)
        row = {
            "name": spec.name,
            "state": found.state,
            "path": None if found.path is None else str(found.path),
            "repo_id": spec.repo_id,
            "revision": spec.revision,
            "licence": spec.licence,
            "commercial_use": spec.commercial_use,
            "size": spec.total_size,
            "missing": list(found.missing),
            "corrupt": list(found.corrupt),
            "purpose": spec.purpose,
            "default": spec.name == DEFAULT_MODEL,
        }
        if as_json:
            click.echo(json.dumps(row))
            continue
        use = "commercial use ok" if spec.commercial_use else "non-commercial only"
        where = row["path"] or "-"
        click.echo(
            f"{spec.name:26} {found.state:9} {spec.licence:13} {use:20} "
            f"{_size_text(spec.total_size):>7}  {where}"
        )


@models.command("fetch")
@click.argument("name", default=DEFAULT_MODEL)
@click.option(
    "--accept-license",
    is_flag=True,
    help="Accept a licence that forbids commercial use (Depth Anything V2 Base, Large).",
)
def fetch_command(name: str, accept_license: bool) -> None:
    """Download NAME (default: depth-anything-v2-small) into the Hugging Face cache.

    Safetensors only; every file's checksum is verified; an interrupted download resumes.
    $HF_ENDPOINT picks a mirror.
    """
    spec = get_model(name)
    folder = fetch_model(spec, accept_license=accept_license)
    click.echo(f"{spec.name}: {spec.licence}, verified, in {folder}")
