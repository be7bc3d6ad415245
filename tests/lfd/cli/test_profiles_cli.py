"""`lfd profiles ...` end to end: in-process through main(argv) and as a real subprocess."""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest

from lfd.cli import main

PORTRAIT = "looking_glass_calibration/verbatim/ShinghoiXu__Processing2Hologram__LKG_calibration__visual.json"


def run_lfd(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "lfd", *args],
        capture_output=True,
        text=True,
        timeout=60,
        env=env or os.environ.copy(),
    )


def test_list_json_has_every_template(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["profiles", "list", "--json"]) == 0
    rows = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    names = {row["name"] for row in rows if row["kind"] == "template"}
    assert {"lkg-portrait", "lkg-go", "lkg-16-gen3-landscape"} <= names


def test_import_show_export_round_trip(
    shared_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    source = shared_data / PORTRAIT
    assert main(["profiles", "import", str(source)]) == 0
    assert "LKG-PORT-05935" in capsys.readouterr().out
    assert main(["profiles", "list", "--json"]) == 0
    units = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert any(row["kind"] == "unit" and row["serial"] == "LKG-PORT-05935" for row in units)
    assert main(["profiles", "show", "LKG-PORT-05935"]) == 0
    shown = capsys.readouterr().out
    assert "52.56046553048362" in shown and "pitch' 246.768" in shown
    out = tmp_path / "visual.json"
    assert (
        main(["profiles", "export", "LKG-PORT-05935", "--format", "looking-glass", "-o", str(out)])
        == 0
    )
    assert json.loads(out.read_text()) == json.loads(source.read_text())


def test_import_refuses_a_redacted_serial(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "visual.json"
    path.write_text(
        json.dumps(
            {
                "serial": "LKG-PORT-",
                "pitch": 52,
                "slope": -7,
                "center": 0.5,
                "DPI": 324,
                "screenW": 1536,
                "screenH": 2048,
            }
        )
    )
    assert main(["profiles", "import", str(path)]) == 2
    assert "--serial" in capsys.readouterr().err
    assert main(["profiles", "import", str(path), "--serial", "LKG-P01234"]) == 0


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        ("{ nope", "malformed JSON"),
        ('{"pitch": 50, "slope": -7}', "field 'center': required field is missing"),
        (
            '{"pitch": 50, "slope": 0, "center": 0, "DPI": 283, "screenW": 3840, "screenH": 2160}',
            "field 'slope'",
        ),
        (
            '{"pitch": 50, "slope": -7, "center": 0, "DPI": -1, "screenW": 3840, "screenH": 2160}',
            "field 'DPI'",
        ),
        (
            '{"pitch": NaN, "slope": -7, "center": 0, "DPI": 1, "screenW": 3840, "screenH": 2160}',
            "field 'pitch'",
        ),
        (
            '{"pitch": 50, "slope": -7, "center": 0, "DPI": 283, "screenW": 99999999, "screenH": 2160}',
            "field 'screenW'",
        ),
        (
            '{"pitch": 50, "slope": -7, "center": 0, "DPI": 283, "screenW": 3840, "screenH": 2160, "CellPatternMode": 9}',
            "CellPatternMode",
        ),
        ("[]", "expected a JSON object"),
    ],
)
def test_validate_bad_files_exit_2_with_one_line(tmp_path: Path, content: str, needle: str) -> None:
    path = tmp_path / "bad.json"
    path.write_text(content)
    result = run_lfd("profiles", "validate", str(path))
    assert result.returncode == 2
    assert needle in result.stderr
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
    assert result.stderr.startswith("lfd: error: ")


def test_validate_good_file_exit_0(shared_data: Path) -> None:
    result = run_lfd("profiles", "validate", str(shared_data / PORTRAIT))
    assert result.returncode == 0, result.stderr
    assert "valid" in result.stdout


def test_missing_file_and_unknown_profile(tmp_path: Path) -> None:
    result = run_lfd("profiles", "validate", str(tmp_path / "absent.json"))
    assert (
        result.returncode == 2
        and "no such file" in result.stderr
        and "Traceback" not in result.stderr
    )
    result = run_lfd("profiles", "show", "no-such-thing")
    assert result.returncode == 2 and "lkg-portrait" in result.stderr


def test_path_json_honours_the_override(
    isolated_profile_store: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["profiles", "path", "--json"]) == 0
    paths = json.loads(capsys.readouterr().out)
    assert Path(paths["store"]) == isolated_profile_store
    assert (Path(paths["templates"]) / "looking-glass" / "lkg-portrait.json").is_file()


def _child_cpu_seconds(*command: str) -> float:
    """CPU seconds (user + system) of one child process run to its end."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    result = subprocess.run(list(command), capture_output=True, text=True, timeout=60)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    assert result.returncode == 0, result.stderr
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def test_cli_starts_fast_and_stays_light() -> None:
    # CPU time against a bare interpreter that imports click, measured in the same test: a
    # ratio, so a loaded machine (which stretches wall time, not CPU time) cannot fail it.
    # The first run may compile bytecode; measure the later ones, least of three.
    run_lfd("profiles", "list", "--json")
    floor = min(_child_cpu_seconds(sys.executable, "-c", "import click") for _ in range(3))
    help_cpu = min(_child_cpu_seconds(sys.executable, "-m", "lfd", "--help") for _ in range(3))
    list_cpu = min(
        _child_cpu_seconds(sys.executable, "-m", "lfd", "profiles", "list", "--json")
        for _ in range(3)
    )
    # AMD EPYC (model 1), load 5, 2026-12-18: click 0.07 s, --help 0.08 s, list 0.25 s of CPU;
    # a process importing numba takes 0.42 s, OpenCV 0.21 s: either would fail the first.
    assert help_cpu < 2 * floor + 0.1, (help_cpu, floor)
    assert list_cpu < 3 * floor + 0.2, (list_cpu, floor)
    probe = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys; from lfd.cli import main; main(['profiles', 'list', '--json']);"
            "heavy = [m for m in ('torch', 'cv2', 'numba', 'transformers', 'colour', 'scipy') if m in sys.modules];"
            "print('HEAVY', heavy)",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert "HEAVY []" in probe.stdout, probe.stdout + probe.stderr


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["no-such-command"], "No such command"),
        (["profiles", "show"], "Missing argument 'NAME'"),
        (["profiles", "export", "lkg-go", "--format", "xml"], "Invalid value for '--format'"),
    ],
)
def test_usage_errors_are_one_line_with_exit_2(args: list[str], needle: str) -> None:
    result = run_lfd(*args)
    assert result.returncode == 2
    assert needle in result.stderr and "--help" in result.stderr
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("lfd: error: ")
