"""Display profiles: the model, Looking Glass compatibility, the model library, the user store.

Public API:

- :class:`DisplayProfile` and its parts (:mod:`lfd.profiles.model`).
- :func:`render_parameters`: pitch', tilt, subp, ... for an interlacer (:mod:`lfd.profiles.render`).
- :func:`profile_from_visual_json`, :func:`profile_to_visual_json` (:mod:`lfd.profiles.looking_glass`).
- :func:`load_profile_file`, :func:`save_profile_file` (:mod:`lfd.profiles.io`).
- :func:`list_templates`, :func:`load_template` (:mod:`lfd.profiles.library`).
- :class:`ProfileStore` (:mod:`lfd.profiles.store`).
- :func:`resolve_profile`: what ``--profile X`` means (:mod:`lfd.profiles.resolve`).
"""

from lfd.profiles.catalog import MODELS, ModelInfo, model_from_panel, model_from_serial
from lfd.profiles.io import dumps_profile, load_profile_file, loads_profile, save_profile_file
from lfd.profiles.library import list_templates, load_template, templates_dir
from lfd.profiles.looking_glass import (
    dumps_visual_json,
    profile_from_visual_json,
    profile_to_visual_json,
)
from lfd.profiles.model import (
    SCHEMA_VERSION,
    ChannelTone,
    DisplayProfile,
    Identity,
    Lens,
    Panel,
    Provenance,
    QuiltPreset,
    SubpixelCell,
    ToneResponse,
    Viewing,
    profile_from_dict,
)
from lfd.profiles.render import RenderParameters, render_parameters
from lfd.profiles.resolve import resolve_profile
from lfd.profiles.store import ProfileStore, default_store_dir, serial_to_key

__all__ = [
    "MODELS",
    "SCHEMA_VERSION",
    "ChannelTone",
    "DisplayProfile",
    "Identity",
    "Lens",
    "ModelInfo",
    "Panel",
    "ProfileStore",
    "Provenance",
    "QuiltPreset",
    "RenderParameters",
    "SubpixelCell",
    "ToneResponse",
    "Viewing",
    "default_store_dir",
    "dumps_profile",
    "dumps_visual_json",
    "list_templates",
    "load_profile_file",
    "load_template",
    "loads_profile",
    "model_from_panel",
    "model_from_serial",
    "profile_from_dict",
    "profile_from_visual_json",
    "profile_to_visual_json",
    "render_parameters",
    "resolve_profile",
    "save_profile_file",
    "serial_to_key",
    "templates_dir",
]
