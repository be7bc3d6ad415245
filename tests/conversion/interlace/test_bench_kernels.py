"""The benchmark's kernel comparison and thread option on a tiny case (never timed)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest

import conversion.bench_interlace as bench_module
from conversion.bench_interlace import (
    KERNEL_VARIANTS,
    BenchCase,
    cpu_model,
    lens_parameters,
    measure_kernel_variants,
    run_interlace_bench,
    set_threads,
)
from conversion.interlace import fast
from conversion.quilt import QuiltLayout
from lfd.cli import main

pytestmark = pytest.mark.skipif(not fast.numba_available(), reason="numba is not installed")

TINY = BenchCase(
    "tiny",
    QuiltLayout(3, 2, 31, 17),
    lens_parameters(
        pitch=50.0, slope=-7.7, center=0.2, dpi=30.0, width=21, height=14, inv_view=True
    ),
)


@pytest.fixture(autouse=True)
def keep_threads() -> Iterator[None]:
    """The benchmark sets numba's thread count for the process: put it back."""
    before = set_threads(None)
    yield
    set_threads(before)


def test_every_kernel_variant_is_exact_and_held_to_the_same_floor() -> None:
    variants = measure_kernel_variants([TINY], rounds=2, frames=1, threads=1)
    assert [v.variant for v in variants] == ["floor", *KERNEL_VARIANTS]
    for v in variants:
        assert v.exact, v.variant
        assert (v.case, v.threads, v.rounds, v.cpu) == ("tiny", 1, 2, cpu_model())
        assert v.floor_wall_ms == variants[0].wall_ms > 0
        assert v.wall_ratio == pytest.approx(v.wall_ms / v.floor_wall_ms, rel=1e-3)
        assert v.cpu_ms >= 0 and v.wall_ms > 0
    with pytest.raises(ValueError, match="rounds"):
        measure_kernel_variants([TINY], rounds=0)


def test_one_thread_holds_the_floor_to_one_thread() -> None:
    results = run_interlace_bench([TINY], repeat=1, methods=("numba",), threads=1)
    assert {(r.threads, r.floor_threads) for r in results} == {(1, 1)}
    assert all(r.cpu == cpu_model() for r in results)
    nearest = next(r for r in results if r.filter == "nearest")
    assert nearest.max_abs_error == 0 and nearest.single_frame_ms == nearest.ms_per_frame
    with pytest.raises(ValueError, match="threads"):
        set_threads(10_000)


def test_cpu_model_names_the_model_line() -> None:
    text = Path("/proc/cpuinfo").read_text(encoding="utf-8")
    name = next(line.split(":", 1)[1].strip() for line in text.splitlines() if "model name" in line)
    assert cpu_model().startswith(name + ", model ")


def test_cli_kernels_json(monkeypatch: pytest.MonkeyPatch, capsys) -> None:
    monkeypatch.setattr(bench_module, "CASES", {"tiny": TINY})
    argv = ["bench", "interlace", "--kernels", "--threads", "1", "--repeat", "1", "--json"]
    assert main([*argv, "--rounds", "1"]) == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [line["variant"] for line in lines] == ["floor", *KERNEL_VARIANTS]
    assert all(line["exact"] and line["threads"] == 1 for line in lines)


def test_cli_refuses_more_threads_than_cpus(capsys) -> None:
    assert main(["bench", "interlace", "--threads", "100000", "--kernels"]) == 2
    assert "threads" in capsys.readouterr().err
