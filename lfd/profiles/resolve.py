"""Turn what a user types after ``--profile`` into a profile.

Resolution order: an existing file path, then a serial in the user store, then a
model template id (``lkg-portrait``), then a serial prefix's model template
(``LKG-P00655`` with no stored profile gives the Portrait template, with a warning that
its values are nominal). Otherwise :class:`ProfileNotFoundError` lists what exists.
"""

from __future__ import annotations

import warnings
from pathlib import Path

from lfd.errors import LfdWarning, ProfileNotFoundError
from lfd.profiles.catalog import model_from_serial
from lfd.profiles.io import load_profile_file
from lfd.profiles.library import list_templates, load_template
from lfd.profiles.model import DisplayProfile
from lfd.profiles.store import ProfileStore

__all__ = ["resolve_profile"]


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
