"""The shipped model templates, the catalog, and `--profile` resolution."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from lfd.errors import LfdWarning, ProfileError, ProfileNotFoundError
from lfd.profiles import (
    MODELS,
    ProfileStore,
    list_templates,
    load_template,
    model_from_panel,
    model_from_serial,
    render_parameters,
    resolve_profile,
)


def test_every_catalog_model_has_a_template_and_back() -> None:
    assert {m.model_id for m in MODELS} == set(list_templates())


@pytest.mark.parametrize("model_id", [m.model_id for m in MODELS])
def test_templates_are_valid_nominal_and_consistent(model_id: str) -> None:
    profile = load_template(model_id)
    model = next(m for m in MODELS if m.model_id == model_id)
    assert profile.identity.model == model_id and profile.identity.serial is None
    assert profile.provenance.source == "template" and profile.provenance.nominal
    assert (profile.panel.width, profile.panel.height, profile.panel.dpi) == (
        model.width,
        model.height,
        model.dpi,
    )
    quilt = profile.viewing.quilt
    # The view aspect matches the panel's within rounding (tiles are rendered at panel aspect).
    assert quilt.aspect == pytest.approx(profile.panel.width / profile.panel.height, rel=2e-3)
    params = render_parameters(profile)
    # Lenticules across the width: tens to thousands, so several pixels per lens.
    assert 100 < params.pitch < 3000
    assert 2 < profile.panel.width / params.pitch < 20


def test_template_values_against_the_collected_reference(shared_data: Path) -> None:
    reference = json.loads(
        (shared_data / "looking_glass_calibration/collected_calibrations.json").read_text()
    )
    templates = reference["lkg_toolkit_device_templates"]
    portrait, gen3 = templates["Portrait_gen2"], templates["16in_landscape_gen3"]
    assert load_template("lkg-portrait").lens.pitch == portrait["pitch"]
    assert load_template("lkg-portrait").lens.slope == portrait["slope"]
    cells = load_template("lkg-16-gen3-landscape").panel.subpixel_cells
    assert [c.r_offset_x for c in cells] == [c["ROffsetX"] for c in gen3["subpixelCells"]]
    assert load_template("lkg-16-gen3-landscape").panel.cell_pattern_mode == gen3["CellPatternMode"]


@pytest.mark.parametrize(
    ("serial", "model_id"),
    [
        ("LKG-2K-04409", "lkg-8.9-gen1"),
        ("LKG-4K-00001", "lkg-15.6-gen1"),
        ("LKG-8K-00001", "lkg-8k-gen1"),
        ("LKG-PORT-05935", "lkg-portrait"),
        ("LKG-P00655", "lkg-portrait"),
        ("lkg-p00655", "lkg-portrait"),
        ("LKG-A01234", "lkg-16-gen2"),
        ("LKG-B01234", "lkg-32-gen2"),
        ("LKG-D01234", "lkg-65-gen2"),
        ("LKG-E01234", "lkg-go"),
        ("LKG-F01234", "lkg-kiosk"),
        ("LKG-H01234", "lkg-16-gen3-portrait"),
        ("LKG-J00133", "lkg-16-gen3-landscape"),
        ("LKG-K01234", "lkg-32-gen3-portrait"),
        ("LKG-L01234", "lkg-32-gen3-landscape"),
    ],
)
def test_serial_prefixes(serial: str, model_id: str) -> None:
    model = model_from_serial(serial)
    assert model is not None and model.model_id == model_id


@pytest.mark.parametrize("serial", ["00297", "", None, "XYZ-1", "LKG-Z0001"])
def test_unknown_serials(serial: str | None) -> None:
    assert model_from_serial(serial) is None


def test_model_from_panel() -> None:
    assert model_from_panel(2560, 1600, 338).model_id == "lkg-8.9-gen1"  # bare-number Gen1 serials
    assert model_from_panel(1536, 2048, 324).model_id == "lkg-portrait"
    assert model_from_panel(3840, 2160, 283) is None  # 15.6" Gen1, 16" Gen2, 16" Gen3: ambiguous
    assert model_from_panel(1000, 1000, 100) is None


def test_resolution_order(tmp_path: Path) -> None:
    store = ProfileStore(tmp_path / "store")
    template = load_template("lkg-portrait")
    unit = template.model_copy(
        update={
            "identity": template.identity.model_copy(update={"serial": "LKG-P00655"}),
            "lens": template.lens.model_copy(update={"center": 0.123}),
        }
    )
    store.save(unit)
    file = tmp_path / "lkg-portrait"  # a file whose name is also a model id: the path wins
    file.write_text(
        unit.model_copy(update={"lens": unit.lens.model_copy(update={"center": 0.9})}).to_json()
    )
    assert resolve_profile(str(file), store=store).lens.center == 0.9
    assert resolve_profile("LKG-P00655", store=store).lens.center == 0.123
    assert resolve_profile("lkg-portrait", store=store).lens.center == 0.5
    with pytest.warns(LfdWarning, match="nominal"):
        assert resolve_profile("LKG-P99999", store=store).identity.model == "lkg-portrait"
    with pytest.raises(ProfileNotFoundError) as caught:
        resolve_profile("nothing-like-this", store=store)
    assert "LKG-P00655" in str(caught.value) and "lkg-go" in str(caught.value)
    assert isinstance(caught.value, LookupError)


def test_newer_schema_is_refused(tmp_path: Path) -> None:
    data = json.loads(load_template("lkg-go").to_json())
    data["schema_version"] = 99
    path = tmp_path / "future.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ProfileError, match="schema version 99"):
        resolve_profile(str(path))
