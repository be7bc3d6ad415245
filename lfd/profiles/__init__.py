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

from typing import Any

#: Where each public name lives. The package loads a submodule on first use (PEP 562), so
#: ``lfd.profiles.render`` and the template library load without pydantic, which
#: :mod:`lfd.profiles.model` needs (0.14 s of CPU in a cold ``lfd convert``, issue 12 §6).
_SUBMODULE_OF: dict[str, str] = {
    **dict.fromkeys(("MODELS", "ModelInfo", "model_from_panel", "model_from_serial"), "catalog"),
    **dict.fromkeys(
        ("dumps_profile", "load_profile_file", "loads_profile", "save_profile_file"), "io"
    ),
    **dict.fromkeys(("list_templates", "load_template", "templates_dir"), "library"),
    **dict.fromkeys(
        ("dumps_visual_json", "profile_from_visual_json", "profile_to_visual_json"),
        "looking_glass",
    ),
    **dict.fromkeys(
        (
            "SCHEMA_VERSION",
            "ChannelTone",
            "DisplayProfile",
            "Identity",
            "Lens",
            "Panel",
            "Provenance",
            "QuiltPreset",
            "SubpixelCell",
            "ToneResponse",
            "Viewing",
            "profile_from_dict",
        ),
        "model",
    ),
    **dict.fromkeys(
        ("ConversionTarget", "RenderParameters", "conversion_target", "render_parameters"),
        "render",
    ),
    **dict.fromkeys(("resolve_conversion_target", "resolve_profile"), "resolve"),
    **dict.fromkeys(("ProfileStore", "default_store_dir", "serial_to_key"), "store"),
}

__all__ = [
    "MODELS",
    "SCHEMA_VERSION",
    "ChannelTone",
    "ConversionTarget",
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
    "conversion_target",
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
    "resolve_conversion_target",
    "resolve_profile",
    "save_profile_file",
    "serial_to_key",
    "templates_dir",
]


def __getattr__(name: str) -> Any:
    submodule = _SUBMODULE_OF.get(name)
    if submodule is None:
        raise AttributeError(f"module 'lfd.profiles' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(f"lfd.profiles.{submodule}"), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
