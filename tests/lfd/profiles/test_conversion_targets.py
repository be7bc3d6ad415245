"""Conversion targets: the templates' checked record, the light resolution, the lazy package."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from lfd.errors import LfdWarning, ProfileError, ProfileNotFoundError
from lfd.profiles import (
    ProfileStore,
    conversion_target,
    list_templates,
    load_template,
    resolve_conversion_target,
    resolve_profile,
)
from lfd.profiles import library as library_module
from lfd.profiles.library import (
    TARGETS_FILE,
    conversion_targets_record,
    template_conversion_target,
    templates_dir,
)

REPO = Path(__file__).resolve().parents[3]


def test_the_shipped_record_is_what_validation_makes_now() -> None:
    shipped = json.loads((templates_dir() / TARGETS_FILE).read_text(encoding="utf-8"))
    assert shipped == json.loads(json.dumps(conversion_targets_record())), (
        "profiles/conversion-targets.json is stale: remake it with python -c "
        "'from lfd.profiles.library import write_conversion_targets as w; w()'"
    )


@pytest.mark.parametrize("model_id", list_templates())
def test_a_recorded_target_equals_the_validated_profiles(model_id: str) -> None:
    recorded = template_conversion_target(model_id)
    assert recorded is not None
    assert recorded == conversion_target(load_template(model_id))
    assert recorded == resolve_conversion_target(model_id, store=ProfileStore(REPO / "no-store"))


@pytest.fixture
def library_copy(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A copy of the template library, used in place of the shipped one."""
    folder = tmp_path / "profiles"
    shutil.copytree(templates_dir(), folder)
    monkeypatch.setattr(library_module, "templates_dir", lambda: folder)
    for cached in (library_module._template_paths, library_module._recorded_targets):
        cached.cache_clear()
        monkeypatch.setattr(library_module, cached.__name__, cached)
    yield folder
    library_module._template_paths.cache_clear()
    library_module._recorded_targets.cache_clear()
    library_module.load_template.cache_clear()


def test_a_changed_template_is_validated_not_taken_from_the_record(library_copy: Path) -> None:
    path = next(library_copy.glob("*/lkg-go.json"))
    data = json.loads(path.read_text())
    data["lens"]["center"] = 0.25
    path.write_text(json.dumps(data))
    library_module.load_template.cache_clear()
    assert template_conversion_target("lkg-go") is None
    target = resolve_conversion_target("lkg-go", store=ProfileStore(library_copy / "store"))
    assert target.render.center == 0.25
    data["lens"]["slope"] = 0  # now invalid: validation says so, as resolve_profile does
    path.write_text(json.dumps(data))
    library_module.load_template.cache_clear()
    with pytest.raises(ProfileError, match="slope must be non-zero"):
        resolve_conversion_target("lkg-go", store=ProfileStore(library_copy / "store"))


@pytest.mark.parametrize("text", ["", "{", "[]", '{"format": 2, "targets": {}}', '{"targets": 5}'])
def test_a_missing_or_garbled_record_means_validation(library_copy: Path, text: str) -> None:
    (library_copy / TARGETS_FILE).write_text(text)
    assert template_conversion_target("lkg-portrait") is None
    expected = conversion_target(load_template("lkg-portrait"))
    assert resolve_conversion_target("lkg-portrait") == expected


def test_a_garbled_entry_means_validation(library_copy: Path) -> None:
    record = json.loads((library_copy / TARGETS_FILE).read_text())
    del record["targets"]["lkg-portrait"]["render"]["pitch"]
    record["targets"]["lkg-go"]["quilt"] = None
    (library_copy / TARGETS_FILE).write_text(json.dumps(record))
    for model_id in ("lkg-portrait", "lkg-go"):
        assert template_conversion_target(model_id) is None
        assert resolve_conversion_target(model_id) == conversion_target(load_template(model_id))


def test_resolution_order_is_resolve_profiles(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    store = ProfileStore(tmp_path / "store")
    template = load_template("lkg-portrait")
    unit = template.model_copy(
        update={
            "identity": template.identity.model_copy(update={"serial": "lkg-go"}),
            "lens": template.lens.model_copy(update={"center": 0.123}),
        }
    )
    store.save(unit)  # a stored serial that is also a model id: the store wins
    monkeypatch.chdir(tmp_path)
    local = unit.model_copy(update={"lens": unit.lens.model_copy(update={"center": 0.9})})
    Path("lkg-portrait").write_text(local.to_json())  # a file named like a model id wins
    for name in ("lkg-go", "lkg-portrait", " lkg-16-gen2 ", "lkg-kiosk"):
        expected = conversion_target(resolve_profile(name, store=store))
        assert resolve_conversion_target(name, store=store) == expected
    assert resolve_conversion_target("lkg-go", store=store).render.center == 0.123
    assert resolve_conversion_target("lkg-portrait", store=store).render.center == 0.9
    with pytest.warns(LfdWarning, match="nominal"):
        assert resolve_conversion_target("LKG-P99999", store=store).name == "lkg-portrait"
    with pytest.raises(ProfileNotFoundError) as caught:
        resolve_conversion_target("nothing-like-this", store=store)
    with pytest.raises(ProfileNotFoundError) as reference:
        resolve_profile("nothing-like-this", store=store)
    assert str(caught.value) == str(reference.value)


def _fresh(code: str) -> str:
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=120
    )
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


def test_a_template_target_and_the_renderer_parameters_load_no_pydantic() -> None:
    shown = _fresh(
        "import sys\n"
        "import lfd.profiles.render\n"
        "from lfd.profiles import resolve_conversion_target\n"
        "target = resolve_conversion_target('lkg-portrait')\n"
        "print(target.name, 'pydantic' in sys.modules, 'lfd.profiles.model' in sys.modules)\n"
    )
    assert shown == "lkg-portrait False False"


def test_the_lazy_package_offers_every_public_name() -> None:
    import lfd.profiles

    assert set(lfd.profiles.__all__) <= set(dir(lfd.profiles))
    for name in lfd.profiles.__all__:
        assert getattr(lfd.profiles, name) is not None, name
    with pytest.raises(AttributeError, match="no attribute 'not_a_name'"):
        _ = lfd.profiles.not_a_name
    with pytest.raises(ImportError):
        exec("from lfd.profiles import not_a_name", {})
