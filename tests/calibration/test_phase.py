"""The per-subpixel lens phase agrees with the interlacer; lens values <-> plane; viewpoints."""

from __future__ import annotations

import math

import numpy as np
import pytest

from calibration.phase import LensPlane, mean_subpixel_offset, subpixel_z
from calibration.viewpoint import Viewpoint, gap_px, seen_phase_coefficients
from conversion.interlace._common import output_sources
from conversion.interlace.reference import lens_phase
from lfd.profiles.render import RenderParameters

PLAIN = RenderParameters(
    width=40, height=30, pitch=7.3, tilt=-0.21, subp=1 / 120, center=0.37,
    inv_view=True, red_index=0, blue_index=2,
)  # fmt: skip
CELLS = RenderParameters(
    width=40, height=30, pitch=9.1, tilt=-0.17, subp=1 / 120, center=-0.26, inv_view=False,
    red_index=2, blue_index=0, cell_pattern_mode=2,
    cells=((-0.31, 0.25, 0.28, 0.25, 0.0, -0.25), (-0.31, -0.25, 0.28, -0.25, 0.0, 0.25)),
)  # fmt: skip


@pytest.mark.parametrize("params", [PLAIN, CELLS], ids=["rgb-stripe", "gen3-cells-bgr"])
def test_subpixel_z_is_the_interlacers_phase(params: RenderParameters) -> None:
    z = subpixel_z(params)
    reference = lens_phase(params)  # after inv_view, by physical channel
    for k, source in enumerate(output_sources(params)):
        f = z[:, :, k] - np.floor(z[:, :, k])
        if params.inv_view:
            f = 1.0 - f
        np.testing.assert_allclose(f, reference[:, :, source], atol=1e-12)


def test_lens_values_round_trip_through_the_plane() -> None:
    plane = LensPlane.from_lens_values(52.56, -7.14, 0.47, 1536, 2048, 324.0)
    pitch, slope, center = plane.to_lens_values(1536, 2048, 324.0)
    assert (pitch, slope, center) == pytest.approx((52.56, -7.14, 0.47), rel=1e-13)
    # Equation (2) by hand: P = pitch·W/DPI·cos(atan(1/slope)), Q = P·H/(W·slope).
    p = 52.56 * 1536 / 324 * math.cos(math.atan(1 / -7.14))
    assert plane.p == pytest.approx(p, rel=1e-14)
    assert plane.q == pytest.approx(p * 2048 / (1536 * -7.14), rel=1e-14)
    flipped = LensPlane.from_lens_values(52.56, -7.14, 0.47, 1536, 2048, 324.0, flip_image_x=True)
    assert flipped.q == pytest.approx(-plane.q)
    assert flipped.to_lens_values(1536, 2048, 324.0, True)[1] == pytest.approx(-7.14)


def test_mean_subpixel_offset() -> None:
    assert mean_subpixel_offset(PLAIN) == pytest.approx((1 / 3, 0.0))
    # Cells: mean of the (dx, −dy) offsets over channels and cells.
    assert mean_subpixel_offset(CELLS) == pytest.approx(((-0.31 + 0.28) / 3, 0.0))


def test_nominal_viewer_sees_half_everywhere_and_moves_are_physical() -> None:
    plane = LensPlane.from_lens_values(52.56, -7.14, 0.47, 1536, 2048, 324.0)
    args = (plane, 1536, 2048, 324.0, 40.0)
    assert seen_phase_coefficients(*args, Viewpoint()) == pytest.approx((0.5, 0.0, 0.0))
    # 10 mm to the right: z_s drops by g·G_x·Δx/D (rays cross in the lens), no ramp.
    s0, sx, sy = seen_phase_coefficients(*args, Viewpoint(offset_mm=(10.0, 0.0)), nominal_mm=400)
    g = gap_px(plane, 1536, 40.0)
    expected = 0.5 - g * (plane.p / 1536) * (10 / 400)
    assert (s0, sx, sy) == pytest.approx((expected, 0.0, 0.0))
    # The whole view cone in angle sweeps one lens period.
    half_width = 400 * math.tan(math.radians(20))
    right = seen_phase_coefficients(*args, Viewpoint(offset_mm=(half_width, 0)), nominal_mm=400)
    left = seen_phase_coefficients(*args, Viewpoint(offset_mm=(-half_width, 0)), nominal_mm=400)
    assert left[0] - right[0] == pytest.approx(1.0)
    # Farther than nominal: a ramp (a visual pitch change), sign of 1/D − 1/D₀ < 0.
    far = seen_phase_coefficients(*args, Viewpoint(distance_mm=800.0), nominal_mm=400)
    assert far[1] == pytest.approx(g * plane.p / 1536 * (1 / 800 - 1 / 400) * 25.4 / 324)
    assert far[1] < 0
