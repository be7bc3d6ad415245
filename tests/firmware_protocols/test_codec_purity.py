"""firmware_protocols stays pure: it imports no lfd, no I/O, no clocks, no threads."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
PACKAGE = REPO_ROOT / "firmware_protocols"
FORBIDDEN = {
    "lfd",
    "calibration",
    "conversion",
    "asyncio",
    "hid",
    "io",
    "os",
    "random",
    "select",
    "serial",
    "socket",
    "threading",
    "time",
    "usb",
    "numpy",
}
# dataclasses and inspect load os and io themselves; the codecs must not use them directly.
LOADED_BY_THE_STDLIB = {"io", "os"}


@pytest.mark.parametrize("module", sorted(PACKAGE.glob("*.py")), ids=lambda path: path.name)
def test_no_forbidden_import_statements(module: Path) -> None:
    tree = ast.parse(module.read_text(encoding="utf-8"))
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imported |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            imported.add(node.module.split(".")[0])
    assert imported.isdisjoint(FORBIDDEN), sorted(imported & FORBIDDEN)


def test_importing_the_codecs_loads_no_forbidden_module() -> None:
    # -S: no site hooks (editable-install .pth files pre-load threading and friends).
    script = (
        "import json, sys\n"
        f"sys.path.insert(0, {str(REPO_ROOT)!r})\n"
        "before = set(sys.modules)\n"
        "import firmware_protocols.looking_glass_hid, firmware_protocols.lenticular_serial\n"
        "print(json.dumps(sorted(set(sys.modules) - before)))\n"
    )
    output = subprocess.run(
        [sys.executable, "-S", "-c", script], capture_output=True, text=True, check=True
    ).stdout
    loaded = {name.split(".")[0] for name in json.loads(output)}
    assert "firmware_protocols" in loaded
    forbidden = FORBIDDEN - LOADED_BY_THE_STDLIB
    assert loaded.isdisjoint(forbidden), sorted(loaded & forbidden)


def test_package_ships_type_information_and_specs() -> None:
    assert (PACKAGE / "py.typed").is_file()
    for spec in ("looking_glass_gen1_hid.md", "lenticular_serial.md"):
        assert (PACKAGE / "specs" / spec).read_text(encoding="utf-8").startswith("# ")
