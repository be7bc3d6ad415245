"""The YUV kernels' benchmark (conversion.bench_yuv_kernels) measures what it says: both
kernels exact, the floor in the same rounds, the tables' memory and build time, the CLI's
``--yuv-kernels`` output and chart."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from conversion.bench_interlace import BenchCase, lens_parameters
from conversion.bench_yuv_kernels import (
    YUV_KERNELS,
    measure_yuv_kernels,
    picture_planes,
    write_yuv_kernel_chart,
)
from conversion.interlace import fast
from conversion.quilt import QuiltLayout
from lfd.errors import InputError

pytestmark = pytest.mark.skipif(not fast.numba_available(), reason="numba is not installed")

SMALL = BenchCase(
    "small",
    QuiltLayout(4, 3, 4 * 61, 3 * 46),
    lens_parameters(
        pitch=47.6, slope=-5.4, center=0.3, dpi=300.0, width=203, height=151, inv_view=True
    ),
)


def test_both_kernels_are_timed_exact_against_the_floor_with_their_tables(
    shared_data: Path, tmp_path: Path
) -> None:
    video = shared_data / "video" / "bigbuckbunny.mp4"
    timings = measure_yuv_kernels([SMALL], rounds=2, frames=1, video=video)
    kinds = {t.planes for t in timings}
    assert kinds == {"random", "picture"}
    for kind in kinds:
        rows = [t for t in timings if t.planes == kind]
        assert list(dict.fromkeys(t.kernel for t in rows)) == ["floor", *YUV_KERNELS]
        by = {(t.kernel, t.threads): t for t in rows}
        for t in rows:
            floor = by[("floor", t.threads)]
            assert t.floor_cpu_ms == floor.cpu_ms and t.cpu_ms > 0
            assert t.cpu_ratio == pytest.approx(t.cpu_ms / t.floor_cpu_ms, rel=1e-3)
            assert t.differing_subpixels == 0
        pattern, table = by[("pattern", 1)], by[("view-table", 1)]
        # The view table alone is a byte per subpixel; the pattern's tables hold no such.
        assert table.tables_bytes > 203 * 151 * 3 > pattern.tables_bytes
        assert pattern.build_cpu_ms > 0 and table.build_cpu_ms > 0
    chart = write_yuv_kernel_chart(timings, tmp_path / "yuv.png")
    assert chart.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_picture_planes_are_the_videos_frame_in_every_tile(shared_data: Path) -> None:
    layout = QuiltLayout(3, 2, 3 * 40, 2 * 30)
    y, u, v = picture_planes(shared_data / "video" / "bigbuckbunny.mp4", layout)
    assert y.shape == (60, 120) and u.shape == v.shape == (30, 60)
    assert y.std() > 5  # a picture, not a flat field
    # Neighbouring tiles hold the same picture shifted by 4 columns.
    np.testing.assert_array_equal(np.roll(y[:30, :40], 4, axis=1), y[:30, 40:80])
    with pytest.raises(InputError, match="even size"):
        picture_planes(shared_data / "video" / "bigbuckbunny.mp4", QuiltLayout(3, 2, 121, 60))


def test_the_cli_prints_one_json_object_per_timing() -> None:
    from lfd.cli.bench import bench

    result = CliRunner().invoke(
        bench,
        ["interlace", "--yuv-kernels", "--case", "portrait-8x6", "--rounds", "1", "--repeat", "1",
         "--json"],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    rows = [json.loads(line) for line in result.output.splitlines() if line.startswith("{")]
    assert {(r["kernel"], r["planes"]) for r in rows} == {
        ("floor", "random"), ("pattern", "random"), ("view-table", "random"),
    }  # fmt: skip
    pattern = next(r for r in rows if r["kernel"] == "pattern")
    table = next(r for r in rows if r["kernel"] == "view-table")
    assert pattern["differing_subpixels"] == table["differing_subpixels"] == 0
    assert table["tables_bytes"] >= 1536 * 2048 * 3 > 10 * pattern["tables_bytes"]
