"""The GPU RGB-D renderer under a real Xvfb and Mesa's llvmpipe, against the CPU renderer."""

from __future__ import annotations

import os
from collections.abc import Iterator

import numpy as np
import pytest

from conversion.geometry import disparity_from_normalised
from conversion.metrics import psnr
from conversion.quilt import QuiltLayout, extract_view, views_to_quilt
from conversion.render import render_views
from conversion.render.gpu_mesh import (
    GpuRgbdRenderer,
    _block_bounds,
    nearness_lut,
    offscreen_context,
    rgbd_geometry,
)
from lfd.errors import BackendUnavailableError, InputError
from tests.xvfb import start_xvfb

#: Lowest PSNR (dB) of the GPU views against the CPU reference render with its holes
#: filled by the GPU's rule in numpy, on the random scenes below: measured 89 dB, inf,
#: 92 dB (seeds 0-2; one pixel in 4000-8000 differs, an fp32 landing point at an edge).
RANDOM_PSNR_DB = 60.0


@pytest.fixture(scope="module")
def gl_context() -> Iterator[None]:
    """One hidden GL 3.3 core window on a private Xvfb for the whole module."""
    names = ("DISPLAY", "LIBGL_ALWAYS_SOFTWARE", "__GLX_VENDOR_LIBRARY_NAME")
    saved = {key: os.environ.get(key) for key in names}
    with start_xvfb(64, 64) as server:
        os.environ.update(
            DISPLAY=server.display, LIBGL_ALWAYS_SOFTWARE="1", __GLX_VENDOR_LIBRARY_NAME="mesa"
        )
        try:
            with offscreen_context():
                yield
        finally:
            for key, value in saved.items():
                if value is None:
                    os.environ.pop(key, None)
                else:
                    os.environ[key] = value


def _gpu(rgb, depth, positions=None, *, columns=None, geometry=None, **options):
    """Render on the GPU; return views, holes and the quilt."""
    count = len(positions if positions is not None else geometry.positions)
    columns = columns or count
    layout = QuiltLayout.from_tiles(columns, -(-count // columns), rgb.shape[1], rgb.shape[0])
    options.setdefault("grow", 0)  # the splat rule alone unless a test asks for growth
    renderer = GpuRgbdRenderer(layout, **options)
    try:
        renderer.render(rgb, depth, positions, geometry=geometry)
        return renderer.read_views(), renderer.read_holes(), renderer.read_quilt(), layout
    finally:
        renderer.release()


def _random_scene(rng: np.random.Generator, height: int, width: int) -> tuple[np.ndarray, ...]:
    rgb = rng.integers(0, 256, (height, width, 3), dtype=np.uint8)
    blocks = rng.random((height // 6 + 1, width // 7 + 1)) * 6.0 - 2.0
    disparity = np.kron(blocks, np.ones((6, 7)))[:height, :width]
    disparity += np.linspace(-1.0, 1.0, width)[None, :] + rng.normal(0, 0.05, (height, width))
    return rgb, disparity.astype(np.float32)


def _fill_reference(
    rgb: np.ndarray, disparity: np.ndarray, positions: np.ndarray, inset: int, gap: float = 1.0
) -> np.ndarray:
    """The GPU's fill rule in plain numpy: every pixel, as if all were holes.

    Candidates for target pixel c of a row: left of the first pixel's footprint (the
    first pixel), right of the last one's (the last pixel), and each gap
    ``[t_x + 0.5, t_{x+1} − 0.5)`` after an unjoined pixel (the farther of ``x, x+1``,
    ``inset`` pixels further away from the edge);
    the candidate with the largest disparity wins, the first listed on ties.
    """
    height, width = disparity.shape
    out = np.zeros((len(positions), height, width, 3), np.uint8)
    columns = np.arange(width, dtype=np.float64)
    for view, p in enumerate(positions):
        for y in range(height):
            d = disparity[y].astype(np.float64)
            t = columns - p * d
            best = np.full(width, -np.inf)
            for c in range(width):
                candidates = []
                if c < t[0] - 0.5:
                    candidates.append((d[0], 0))
                for x in range(width - 1):
                    joined = abs(p * (d[x + 1] - d[x])) < gap
                    if not joined and t[x] + 0.5 <= c < t[x + 1] - 0.5:
                        if d[x + 1] < d[x]:
                            candidates.append((d[x + 1], min(x + 1 + inset, width - 1)))
                        else:
                            candidates.append((d[x], max(x - inset, 0)))
                if c >= t[-1] + 0.5:
                    candidates.append((d[-1], width - 1))
                for key, source in candidates:
                    if key > best[c]:
                        best[c] = key
                        out[view, y, c] = rgb[y, source]
    return out


def test_flat_depth_gives_shifted_copies(gl_context: None) -> None:
    rng = np.random.default_rng(3)
    rgb = rng.integers(0, 256, (20, 48, 3), dtype=np.uint8)
    disparity = np.full((20, 48), 2.0, np.float32)
    positions = np.array([-2.0, -1.0, -0.25, 0.0, 0.75, 1.5])
    views, holes, _, _ = _gpu(rgb, disparity, positions, columns=3)
    cpu = render_views(rgb, disparity, positions)
    np.testing.assert_array_equal(holes, cpu.holes)
    np.testing.assert_array_equal(views[~holes], cpu.views[~cpu.holes])
    # Whole-pixel shifts are exact copies; the strip the source cannot see repeats its edge.
    for index, shift in ((0, 4), (1, 2), (3, 0)):
        np.testing.assert_array_equal(views[index][:, shift:], rgb[:, : 48 - shift])
        np.testing.assert_array_equal(views[index][:, :shift], np.repeat(rgb[:, :1], shift, axis=1))
        assert holes[index][:, :shift].all() and not holes[index][:, shift:].any()


def test_two_planes_square_position_and_occlusion(gl_context: None) -> None:
    height, width = 32, 64
    rgb = np.zeros((height, width, 3), np.uint8)
    rgb[:, :, 2] = np.arange(width, dtype=np.uint8)[None, :] * 3  # a textured far wall
    disparity = np.full((height, width), -1.0, np.float32)
    rgb[10:22, 26:38] = (250, 40, 10)  # the near square
    disparity[10:22, 26:38] = 3.0
    positions = np.linspace(-2.5, 2.5, 8)
    views, holes, _, _ = _gpu(rgb, disparity, positions, columns=4)
    cpu = render_views(rgb, disparity, positions)
    for index, p in enumerate(positions):
        square = np.all(views[index] == (250, 40, 10), axis=-1)
        cpu_square = np.all(cpu.views[index] == (250, 40, 10), axis=-1)
        columns = np.flatnonzero(square[15])
        expected_left = 26 - p * 3.0  # landing point of the square's first column
        assert abs(columns[0] - expected_left) <= 0.5 + 1e-9
        assert abs(columns[0] - np.flatnonzero(cpu_square[15])[0]) <= 0.5
        assert square.sum() == 12 * 12  # the near square is never covered by the wall
        np.testing.assert_array_equal(square, cpu_square)
        # The disocclusion beside it shows the wall (the farther side), never the square.
        opened = holes[index] & ~cpu.holes[index]
        assert not opened.any()
        assert not np.any(square & holes[index])


def test_view_zero_is_the_leftmost_camera_in_the_bottom_left_tile(gl_context: None) -> None:
    height, width = 40, 30
    geometry = rgbd_geometry("lkg-portrait", views=6, tile_size=(width, height))
    rgb = np.full((height, width, 3), 90, np.uint8)
    codes = np.zeros((height, width), np.uint8)
    rgb[15:25, 10:20] = (255, 255, 0)
    codes[15:25, 10:20] = 255  # white = near
    layout_columns = 3
    views, _, quilt, layout = _gpu(rgb, codes, None, geometry=geometry, columns=layout_columns)
    centres = [np.flatnonzero(np.all(v[20] == (255, 255, 0), axis=-1)).mean() for v in views]
    # The leftmost camera sees the near square furthest to the right (CPU convention).
    assert geometry.positions[0] < 0
    assert np.all(np.diff(centres) < 0) and centres[0] > 14.5
    np.testing.assert_array_equal(extract_view(quilt, layout, 0), views[0])
    np.testing.assert_array_equal(quilt[-height:, :width], views[0])  # bottom-left tile
    cpu = render_views(rgb, nearness_lut(codes, geometry)[codes], geometry.positions)
    np.testing.assert_array_equal(views[~cpu.holes], cpu.views[~cpu.holes])
    assert np.array_equal(views_to_quilt(views, layout), quilt)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_scenes_match_the_cpu_renderer(gl_context: None, seed: int) -> None:
    rng = np.random.default_rng(seed)
    rgb, disparity = _random_scene(rng, 30, 52)
    positions = np.sort(rng.uniform(-1.6, 1.6, 5))
    inset = seed % 3
    views, holes, _, _ = _gpu(
        rgb,
        disparity,
        positions,
        group_size=int(rng.integers(1, 24)),
        band_rows=int(rng.integers(1, 12)),
        fill_inset=inset,
    )
    cpu = render_views(rgb, disparity, positions, method="reference", return_depth=True)
    # Surfaces: the same pixels covered; colours within one level (fp32 weights).
    assert np.mean(holes == cpu.holes) > 0.999
    both = ~holes & ~cpu.holes
    difference = np.abs(views.astype(int) - cpu.views.astype(int))[both]
    assert np.mean(difference == 0) > 0.99 and np.mean(difference <= 1) > 0.995
    fill = _fill_reference(rgb, disparity, positions, inset)
    expected = np.where(cpu.holes[..., None], fill, cpu.views)
    assert np.mean(np.all(views == expected, axis=-1)) > 0.99
    assert psnr(views, expected) > RANDOM_PSNR_DB


@pytest.mark.parametrize("reach", [0, 2])
def test_block_bounds_match_a_plain_loop(reach: int) -> None:
    rng = np.random.default_rng(5)
    values = rng.normal(size=(11, 23)).astype(np.float32)
    low, high = _block_bounds(values, 5, 3, reach=reach)
    for band in range(low.shape[0]):
        for group in range(low.shape[1]):
            columns = slice(max(group * 5 - reach, 0), min(group * 5 + 6 + reach, 23))
            block = values[band * 3 : band * 3 + 3, columns]
            assert low[band, group] == block.min() and high[band, group] == block.max()


@pytest.mark.parametrize("seed", [0, 1])
def test_edge_growth_on_the_gpu_matches_the_cpu_clean_up(gl_context: None, seed: int) -> None:
    from conversion.depth.cleanup import grow_foreground
    from conversion.pipeline import EDGE_PX

    rng = np.random.default_rng(seed)
    rgb, disparity = _random_scene(rng, 24, 40)
    # Mixed pixels at the edges: a blend of the two sides, as a camera records them.
    steps = np.abs(np.diff(disparity, axis=1)) > 1.5
    ys, xs = np.nonzero(steps)
    rgb[ys, xs] = (rgb[ys, xs].astype(int) + rgb[ys, xs + 1]) // 2
    positions = np.linspace(-1.5, 1.5, 4)
    views, holes, _, _ = _gpu(rgb, disparity, positions, grow=2)
    grown = grow_foreground(disparity, rgb, EDGE_PX / 1.5, radius=2)
    assert np.count_nonzero(grown != disparity) > 10  # the growth has work to do
    cpu = render_views(rgb, grown, positions, method="reference")
    fill = _fill_reference(rgb, grown, positions, 0)
    expected = np.where(cpu.holes[..., None], fill, cpu.views)
    assert np.mean(holes == cpu.holes) > 0.999
    assert np.mean(np.all(views == expected, axis=-1)) > 0.995


def test_nearness_lut_normalises_like_the_converter() -> None:
    geometry = rgbd_geometry("lkg-portrait")
    rng = np.random.default_rng(6)
    for codes in (
        rng.integers(20, 200, (37, 41)).astype(np.uint8),
        (rng.random((30, 30)) ** 2 * 65535).astype(np.uint16),
    ):
        full = 255.0 if codes.dtype == np.uint8 else 65535.0
        nearness = codes / full
        low, high = np.percentile(nearness, [0.5, 99.5])
        expected = disparity_from_normalised(
            np.clip((nearness - low) / (high - low), 0, 1).astype(np.float32),
            geometry.budget,
            geometry.fx,
        )
        np.testing.assert_allclose(nearness_lut(codes, geometry)[codes], expected, atol=1e-4)
    flat = nearness_lut(np.full((4, 4), 7, np.uint8), geometry)
    assert np.allclose(flat, 0.0, atol=1e-5)  # a flat map sits on the panel plane


def test_bad_frames_are_input_errors(gl_context: None) -> None:
    rgb = np.zeros((8, 12, 3), np.uint8)
    layout = QuiltLayout.from_tiles(2, 1, 12, 8)
    renderer = GpuRgbdRenderer(layout)
    try:
        with pytest.raises(InputError, match="disparity is"):
            renderer.render(rgb, np.zeros((8, 11), np.float32), [0.0])
        nan = np.zeros((8, 12), np.float32)
        nan[3, 4] = np.nan
        with pytest.raises(InputError, match="unknown"):
            renderer.render(rgb, nan, [0.0])
        with pytest.raises(InputError, match="tiles are 12x8"):
            renderer.render(np.zeros((9, 12, 3), np.uint8), np.zeros((9, 12), np.float32), [0])
        with pytest.raises(InputError, match="3 positions"):
            renderer.render(rgb, np.zeros((8, 12), np.float32), [0.0, 1.0, 2.0])
        with pytest.raises(InputError, match="RgbdGeometry"):
            renderer.render(rgb, np.zeros((8, 12), np.uint8), [0.0])
        with pytest.raises(InputError, match="finite"):
            renderer.render(rgb, np.zeros((8, 12), np.float32), [np.inf])
    finally:
        renderer.release()
    renderer.release()  # idempotent
    with pytest.raises(InputError, match="gap"):
        GpuRgbdRenderer(layout, gap=0.0)


def test_render_restores_the_callers_framebuffer(gl_context: None) -> None:
    from OpenGL import GL

    layout = QuiltLayout.from_tiles(1, 1, 8, 8)
    renderer = GpuRgbdRenderer(layout)
    GL.glViewport(1, 2, 3, 4)
    try:
        renderer.render(np.zeros((8, 8, 3), np.uint8), np.zeros((8, 8), np.float32), [0.0])
        assert GL.glGetIntegerv(GL.GL_DRAW_FRAMEBUFFER_BINDING) == 0
        assert list(GL.glGetIntegerv(GL.GL_VIEWPORT)) == [1, 2, 3, 4]
    finally:
        renderer.release()


def test_no_display_is_backend_unavailable(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(BackendUnavailableError, match="DISPLAY"), offscreen_context():
        pass


def test_fit_frame_fits_like_the_converter() -> None:
    from conversion.pipeline import convert
    from conversion.render.gpu_mesh import fit_frame

    rng = np.random.default_rng(8)
    picture = rng.integers(0, 256, (300, 500, 3), dtype=np.uint8)  # wider than 3:4: cropped
    codes = np.zeros((300, 500), np.uint8)
    codes[:, 251] = 255  # a one-pixel pole in the middle survives the shrink
    geometry = rgbd_geometry("lkg-portrait", views=2)
    colour, small_codes = fit_frame(picture, codes, geometry)
    result = convert(picture, profile="lkg-portrait", depth=codes, depth_kind="inverse", views=2)
    np.testing.assert_array_equal(colour, result.picture)
    assert small_codes.shape == (560, 420) and small_codes.dtype == np.uint8
    assert np.all(small_codes.max(axis=1) == 255)
    with pytest.raises(InputError, match="uint8"):
        fit_frame(picture.astype(np.float32), codes, geometry)
    with pytest.raises(InputError, match="codes"):
        fit_frame(picture, codes.astype(np.float32), geometry)


def test_quilt_texture_feeds_the_gpu_interlacer(gl_context: None) -> None:
    from conversion.interlace.gpu import GpuInterlacer, OffscreenTarget
    from lfd.profiles.render import RenderParameters

    params = RenderParameters(
        width=64,
        height=48,
        pitch=5.3,
        tilt=-0.12,
        subp=1 / 192,
        center=0.1,
        inv_view=0,
        red_index=0,
        blue_index=2,
    )
    rng = np.random.default_rng(9)
    rgb, disparity = _random_scene(rng, 12, 20)
    layout = QuiltLayout.from_tiles(3, 2, 20, 12)
    renderer = GpuRgbdRenderer(layout)
    interlacer = GpuInterlacer(params, layout)
    target = OffscreenTarget(params.width, params.height)
    try:
        renderer.render(rgb, disparity, np.linspace(-1, 1, 6))
        interlacer.upload_rgb(renderer.read_quilt(), slot=0)
        uploaded = target.draw(interlacer)
        interlacer.attach_texture(renderer.quilt_texture, slot=0, bottom_up=renderer.bottom_up)
        # The texture as drawn is the quilt as read back: the same panel image.
        np.testing.assert_array_equal(target.draw(interlacer), uploaded)
        assert len(np.unique(uploaded.reshape(-1, 3), axis=0)) > 100  # not a blank panel
    finally:
        target.release()
        interlacer.release()
        renderer.release()


def test_no_context_too_large_and_released_are_one_line_errors(gl_context: None) -> None:
    import glfw

    layout = QuiltLayout.from_tiles(2, 1, 8, 8)
    current = glfw.get_current_context()
    glfw.make_context_current(None)
    try:
        with pytest.raises(BackendUnavailableError, match="no current OpenGL context"):
            GpuRgbdRenderer(layout)
    finally:
        glfw.make_context_current(current)
    with pytest.raises(InputError, match="texture limit"):
        GpuRgbdRenderer(QuiltLayout.from_tiles(8, 1, 40000, 8))
    renderer = GpuRgbdRenderer(layout)
    renderer.release()
    with pytest.raises(BackendUnavailableError, match="released"):
        renderer.render(np.zeros((8, 8, 3), np.uint8), np.zeros((8, 8), np.float32), [0.0])


@pytest.mark.parametrize("shape", [(1, 1), (1, 9), (7, 1), (3, 17)])
def test_tiny_frames_and_16_bit_codes_match_the_cpu(gl_context: None, shape) -> None:
    rng = np.random.default_rng(sum(shape))
    rgb = rng.integers(0, 256, (*shape, 3), dtype=np.uint8)
    codes = rng.integers(0, 65536, shape, dtype=np.uint16)
    geometry = rgbd_geometry("lkg-portrait", views=3, tile_size=(shape[1], shape[0]))
    views, holes, _, _ = _gpu(rgb, codes, None, geometry=geometry, fill_inset=0)
    disparity = nearness_lut(codes, geometry)[codes]
    cpu = render_views(rgb, disparity, geometry.positions, method="reference")
    expected = np.where(
        cpu.holes[..., None], _fill_reference(rgb, disparity, geometry.positions, 0), cpu.views
    )
    np.testing.assert_array_equal(holes, cpu.holes)
    np.testing.assert_array_equal(views, expected)
