"""Turn what a user types after ``--profile`` into a profile.

Resolution order: an existing file path, then a serial in the user store, then a
model template id (``lkg-portrait``), then a serial prefix's model template
(``LKG-P00655`` with no stored profile gives the Portrait template, with a warning that
its values are nominal). Otherwise :class:`ProfileNotFoundError` lists what exists.

:func:`resolve_conversion_target` resolves the same way for a converter, and takes a
shipped template's target from its checked record (no pydantic: issue 12 §6).
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import TYPE_CHECKING

from lfd.errors import LfdWarning, ProfileNotFoundError
from lfd.profiles.catalog import model_from_serial
from lfd.profiles.library import list_templates, load_template, template_conversion_target
from lfd.profiles.render import ConversionTarget, conversion_target
from lfd.profiles.store import ProfileStore

if TYPE_CHECKING:
    from lfd.profiles.model import DisplayProfile

__all__ = ["resolve_conversion_target", "resolve_profile"]


def _is_file(name: str) -> bool:
    # A serial may be longer than a file name can be (ENAMETOOLONG) or hold a NUL:
    # then it is not a path, and resolution goes on to the store.
    try:
        return Path(name).expanduser().is_file()
    except (OSError, ValueError):
        return False


def resolve_profile(name: str, *, store: ProfileStore | None = None) -> DisplayProfile:
    """The profile a name refers to (path, stored serial, model id, serial prefix).

    Raises
    ------
    ProfileNotFoundError
        Nothing answers to the name; the message lists stored serials and model ids.
    ProfileError
        The name is a file, but not a valid profile.
    """
    from lfd.profiles.io import load_profile_file

    name = name.strip()
    if name and _is_file(name):
        return load_profile_file(Path(name).expanduser())
    store = store or ProfileStore()
    if name in store:
        return store.load(name)
    if name in list_templates():
        return load_template(name)
    model = model_from_serial(name)
    if model is not None and len(name) > max(len(p) for p in model.serial_prefixes):
        warnings.warn(
            f"no stored profile for {name}: using the nominal {model.model_id} template "
            "(run `lfd detect --save` or `lfd calibrate` for this unit's own values)",
            LfdWarning,
            stacklevel=2,
        )
        return load_template(model.model_id)
    raise ProfileNotFoundError(name, available=[*store.serials(), *list_templates()])


def resolve_conversion_target(name: str, *, store: ProfileStore | None = None) -> ConversionTarget:
    """``conversion_target(resolve_profile(name))``, without pydantic for a shipped template.

    The same resolution order as :func:`resolve_profile` (a file, then a stored serial,
    then a model id); a model id whose template still has the bytes its record was made
    from (:func:`~lfd.profiles.library.template_conversion_target`) is answered from the
    record, anything else through :func:`resolve_profile` and its validation.

    Raises
    ------
    ProfileNotFoundError, ProfileError
        As :func:`resolve_profile`.
    """
    stripped = name.strip()
    if (
        stripped
        and not _is_file(stripped)
        and stripped in list_templates()
        and stripped not in (store or ProfileStore())
    ):
        target = template_conversion_target(stripped)
        if target is not None:
            return target
    return conversion_target(resolve_profile(name, store=store))
