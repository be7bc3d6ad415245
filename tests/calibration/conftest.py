"""Fixtures of the calibration tests: small synthetic panels and the real calibrations."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from lfd.profiles import DisplayProfile, load_template, profile_from_visual_json

#: A real Portrait's lens (LKG-PORT-05935), at twice the pitch so a 640×480 panel holds
#: ~200 lenticules of ~3 px: small enough for fast tests, the same physics.
SMALL_TRUE_LENS = {"pitch": 2 * 52.56046553048362, "slope": -7.1423088016812, "center": 0.4734522}
SMALL_TEMPLATE_LENS = {"pitch": 104.0, "slope": -7.0, "center": 0.5}


@pytest.fixture(scope="session")
def make_small_profile() -> Callable[..., DisplayProfile]:
    """``make(lens=..., width=640, height=480, **panel)``: a Portrait-like small panel."""

    def make(
        lens: dict[str, Any] | None = None, width: int = 640, height: int = 480, **panel: Any
    ) -> DisplayProfile:
        template = load_template("lkg-portrait")
        new_panel = template.panel.model_copy(update={"width": width, "height": height, **panel})
        new_lens = template.lens.model_copy(update=lens or SMALL_TEMPLATE_LENS)
        return DisplayProfile.model_validate(
            {
                **template.model_dump(),
                "panel": new_panel.model_dump(),
                "lens": new_lens.model_dump(),
            }
        )

    return make


@pytest.fixture(scope="session")
def small_true(make_small_profile: Callable[..., DisplayProfile]) -> DisplayProfile:
    """The small panel's true profile."""
    return make_small_profile(SMALL_TRUE_LENS)


@pytest.fixture(scope="session")
def small_template(make_small_profile: Callable[..., DisplayProfile]) -> DisplayProfile:
    """The small panel's nominal (template-like) profile the patterns are built from."""
    return make_small_profile(SMALL_TEMPLATE_LENS)


@pytest.fixture(scope="session")
def real_calibrations(shared_data: Path) -> dict[str, DisplayProfile]:
    """Real units' calibrations by serial (collected_calibrations.json)."""
    path = shared_data / "looking_glass_calibration" / "collected_calibrations.json"
    entries = json.loads(path.read_text(encoding="utf-8"))["entries"]
    return {
        e["serial"]: profile_from_visual_json(e, source=str(path))
        for e in entries
        if e.get("serial") in ("LKG-PORT-05935", "LKG-J00133", "LKG-2K-04409")
    }
