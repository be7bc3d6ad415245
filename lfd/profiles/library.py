"""The shipped library of model templates (the ``profiles/`` data folder).

One lfd profile JSON per model in ``profiles/<vendor>/<model-id>.json``, marked
``provenance.nominal``: typical values for the model, not a unit's calibration.
In a wheel the folder ships as ``lfd/_data/profiles``; in a source checkout it is
the repository's ``profiles/``.

Beside them, ``profiles/conversion-targets.json`` (:data:`TARGETS_FILE`) holds each
template's :class:`~lfd.profiles.render.ConversionTarget` as validation made it, with the
SHA-256 of the template's bytes: :func:`template_conversion_target` serves a template whose
bytes still match without loading pydantic and the profile model (0.14 s of CPU in a
cold ``lfd convert``, issue 12 §6); any other template goes through full validation.
:func:`write_conversion_targets` remakes the file after a template changes (a test fails
while it is stale).
"""

from __future__ import annotations

import functools
import hashlib
import json
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

from lfd.errors import ProfileError, ProfileNotFoundError
from lfd.profiles.render import ConversionTarget, RenderParameters, conversion_target

if TYPE_CHECKING:
    from lfd.profiles.model import DisplayProfile, QuiltPreset

__all__ = [
    "TARGETS_FILE",
    "conversion_targets_record",
    "list_templates",
    "load_template",
    "template_conversion_target",
    "template_quilt",
    "templates_dir",
    "write_conversion_targets",
]

#: The templates' conversion targets, in :func:`templates_dir` (see the module docstring).
TARGETS_FILE = "conversion-targets.json"
#: Version of that file's layout.
TARGETS_FORMAT = 1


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
    from lfd.profiles.model import profile_from_dict  # pydantic: only once a template loads

    path = _template_paths().get(model_id)
    if path is None:
        raise ProfileNotFoundError(model_id, available=list_templates())
    return profile_from_dict(json.loads(path.read_text(encoding="utf-8")), source=str(path))


def template_quilt(model_id: str) -> QuiltPreset | None:
    """The recommended quilt of a model, or None if there is no template for it."""
    if model_id not in _template_paths():
        return None
    return load_template(model_id).viewing.quilt


def _template_sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def conversion_targets_record() -> dict[str, Any]:
    """Every template validated, as :data:`TARGETS_FILE` holds it (templates with a tone
    response are left out: those go through validation).

    Raises
    ------
    ProfileError
        A template is invalid.
    """
    targets: dict[str, Any] = {}
    for model_id, path in _template_paths().items():
        target = conversion_target(load_template(model_id))
        if target.colour is None:
            fields = asdict(target)
            del fields["colour"]
            targets[model_id] = {"template_sha256": _template_sha256(path), **fields}
    return {"format": TARGETS_FORMAT, "targets": targets}


def write_conversion_targets(folder: Path | None = None) -> Path:
    """Remake :data:`TARGETS_FILE` in ``folder`` (default :func:`templates_dir`), atomically."""
    from lfd.files import atomic_write_bytes

    text = json.dumps(conversion_targets_record(), indent=1, sort_keys=True) + "\n"
    path = (folder or templates_dir()) / TARGETS_FILE
    atomic_write_bytes(path, text.encode("utf-8"))
    return path


@functools.cache
def _recorded_targets() -> dict[str, Any]:
    try:
        record = json.loads((templates_dir() / TARGETS_FILE).read_text(encoding="utf-8"))
        if record.get("format") == TARGETS_FORMAT and isinstance(record.get("targets"), dict):
            return record["targets"]
    except (OSError, ValueError, AttributeError, ProfileError):
        pass
    return {}


def template_conversion_target(model_id: str) -> ConversionTarget | None:
    """A template's conversion target from :data:`TARGETS_FILE`, loading no pydantic.

    Returns
    -------
    ConversionTarget or None
        The recorded target when the template's bytes are the ones it was made from;
        None when there is no such record (the caller validates the template instead).
    """
    path = _template_paths().get(model_id)
    entry = _recorded_targets().get(model_id)
    if path is None or not isinstance(entry, dict):
        return None
    try:
        if entry["template_sha256"] != _template_sha256(path):
            return None
        render = dict(entry["render"])
        render["cells"] = tuple(tuple(cell) for cell in render["cells"])
        return ConversionTarget(
            name=entry["name"],
            panel_width_in=entry["panel_width_in"],
            view_cone=entry["view_cone"],
            quilt=tuple(entry["quilt"]),  # type: ignore[arg-type]
            render=RenderParameters(**render),
        )
    except (OSError, KeyError, TypeError, ValueError):
        return None
