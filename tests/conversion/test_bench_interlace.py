"""The interlacer benchmark's plumbing on tiny cases (a benchmark is never a timed test)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import conversion.bench_interlace as bench_module
import lfd.cli.bench as bench_cli
from conversion.bench_interlace import (
    CASES,
    METHODS,
    BenchCase,
    lens_parameters,
    run_interlace_bench,
)
from conversion.quilt import QuiltLayout
from lfd.cli import main

TINY = BenchCase(
    "tiny",
    QuiltLayout(3, 2, 31, 17),
    lens_parameters(
        pitch=50.0, slope=-7.7, center=0.2, dpi=30.0, width=20, height=14, inv_view=True
    ),
)


def test_cli_names_match_the_module() -> None:
    assert tuple(CASES) == bench_cli.CASE_NAMES
    assert bench_cli.METHOD_NAMES == METHODS
    assert bench_cli.FILTER_NAMES == bench_module.FILTERS


def test_the_published_cases() -> None:
    gen1, portrait = CASES["4k-5x9"], CASES["portrait-8x6"]
    assert (gen1.params.width, gen1.params.height, gen1.layout.width) == (3840, 2160, 4096)
    assert (gen1.layout.columns, gen1.layout.rows, gen1.params.inv_view) == (5, 9, True)
    assert gen1.params.pitch == pytest.approx(50.07143783569336 * 3840 / 283 * 0.99164, rel=1e-4)
    assert (portrait.params.width, portrait.params.height, portrait.layout.width) == (
        1536,
        2048,
        3360,
    )
    assert portrait.params.center == 0.47345216539737284


def test_results_and_errors_on_a_tiny_case() -> None:
    results = run_interlace_bench([TINY], repeat=2)
    assert {(r.method, r.filter) for r in results} == {
        (m, f)
        for m in METHODS
        if m != "numba" or bench_module.numba_available()
        for f in ("nearest", "linear")
    }
    for r in results:
        assert r.ratio == pytest.approx(r.ms_per_frame / r.floor_ms, rel=1e-2, abs=1e-3)
        assert (r.width, r.height, r.case) == (20, 14, "tiny")
        assert r.floor_threads in (1, 2) and r.floor_ms > 0
        if r.method != "numba" or r.filter != "nearest":
            assert r.single_frame_ms == r.ms_per_frame  # one path only
        else:
            assert r.single_frame_ms > 0
        if r.method == "reference" or r.filter == "nearest":
            assert (r.max_abs_error, r.mismatch_fraction) == (0, 0.0)
        else:
            assert r.max_abs_error <= 1


def test_cli_json_lines_and_chart(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys) -> None:
    pytest.importorskip("matplotlib")
    monkeypatch.setattr(bench_module, "CASES", {"tiny": TINY})
    chart = tmp_path / "chart.png"
    assert (
        main(
            [
                "bench",
                "interlace",
                "--json",
                "--repeat",
                "1",
                "--filter",
                "nearest",
                "--chart",
                str(chart),
            ]
        )
        == 0
    )
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert lines, "no JSON lines"
    for line in lines:
        assert {
            "case",
            "width",
            "height",
            "ms_per_frame",
            "floor_ms",
            "floor_threads",
            "ratio",
        } <= set(line)
        assert line["case"] == "tiny" and line["filter"] == "nearest"
    assert chart.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
