"""The shipped library of model templates (the ``profiles/`` data folder).

One lfd profile JSON per model in ``profiles/<vendor>/<model-id>.json``, marked
``provenance.nominal``: typical values for the model, not a unit's calibration.
In a wheel the folder ships as ``lfd/_data/profiles``; in a source checkout it is
the repository's ``profiles/``.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

from lfd.errors import ProfileError, ProfileNotFoundError
from lfd.profiles.model import DisplayProfile, QuiltPreset, profile_from_dict

__all__ = ["list_templates", "load_template", "template_quilt", "templates_dir"]


def templates_dir() -> Path:
    """The folder holding the shipped templates."""
    package = Path(__file__).resolve().parents[1]
    installed = package / "_data" / "profiles"
    if installed.is_dir():
        return installed
    checkout = package.parent / "profiles"
    if checkout.is_dir():
        return checkout
    raise ProfileError(f"the profile library is missing (looked in {installed} and {checkout})")


@functools.cache
def _template_paths() -> dict[str, Path]:
    return {path.stem: path for path in sorted(templates_dir().glob("*/*.json"))}


def list_templates() -> list[str]:
    """Model ids of every shipped template, sorted."""
    return sorted(_template_paths())


@functools.cache
def load_template(model_id: str) -> DisplayProfile:
    """The template profile for a model id.

    Raises
    ------
    ProfileNotFoundError
        No template has that id (the error lists the ones that exist).
    """
    path = _template_paths().get(model_id)
    if path is None:
        raise ProfileNotFoundError(model_id, available=list_templates())
    return profile_from_dict(json.loads(path.read_text(encoding="utf-8")), source=str(path))


def template_quilt(model_id: str) -> QuiltPreset | None:
    """The recommended quilt of a model, or None if there is no template for it."""
    if model_id not in _template_paths():
        return None
    return load_template(model_id).viewing.quilt
