"""The GPU interlacer under a real X server (Xvfb) and a real OpenGL context (Mesa llvmpipe).

Read-backs are compared with the float64 reference (:mod:`conversion.interlace.reference`)
on the real calibrations in ``../shared/data/looking_glass_calibration``; every differing
subpixel must be a tie: its float64 phase within 1e-5 of a view boundary (nearest and
linear), or, on linear, its float64 blend within what such a phase error moves it of a
rounding boundary (and then one code off).
"""

from __future__ import annotations

import json
import math
import os
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conversion.interlace import interlace
from conversion.interlace.gpu import (
    GpuInterlacer,
    OffscreenTarget,
    ShaderConfig,
    apply_lut3d_reference,
    interlace_gpu,
    release_gpu_context,
    shader_source,
    yuv_to_rgb_reference,
)
from conversion.interlace.reference import interlace_reference, lens_phase, linear_views
from conversion.quilt import QuiltLayout
from conversion.tone import apply_tone_response
from lfd.errors import BackendUnavailableError, InputError, ProfileError
from lfd.profiles.looking_glass import profile_from_visual_json
from lfd.profiles.model import ChannelTone, ToneResponse
from lfd.profiles.render import RenderParameters, render_parameters
from tests.xvfb import start_xvfb

CALIBRATIONS = Path("looking_glass_calibration")
#: At most this share of subpixels may differ from the reference (issue 9).
MAX_MISMATCH = 1e-3
#: A differing subpixel's float64 phase must be this close to a view boundary.
PHASE_TIE = 1e-5
#: ... or, on linear, its float64 blend within what a phase error of PHASE_TIE moves it
#: (``|B − A|·N·PHASE_TIE``) of a rounding boundary x.5, plus this much (fp32 blend).
ROUNDING_TIE = 1e-4


# --- the GL fixture ---------------------------------------------------------------------


class GlWindow:
    """A hidden GLFW window with a 3.3 core context, for GpuInterlacer (as a player has)."""

    def __init__(self, glfw: Any) -> None:
        self.glfw = glfw
        glfw.default_window_hints()
        glfw.window_hint(glfw.VISIBLE, False)
        glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
        glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
        glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
        glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
        self.window = glfw.create_window(16, 16, "test", None, None)
        assert self.window, "no OpenGL 3.3 core context under Xvfb + llvmpipe"

    def current(self) -> Any:
        """Make the context current and return the GL module."""
        from OpenGL import GL

        self.glfw.make_context_current(self.window)
        return GL


@pytest.fixture(scope="module")
def gl_window() -> Iterator[GlWindow]:
    """Xvfb, llvmpipe, GLFW and one hidden window for the whole module."""
    pytest.importorskip("glfw")
    pytest.importorskip("OpenGL")
    with start_xvfb(64, 64) as server, pytest.MonkeyPatch.context() as patch:
        for key, value in server.env.items():
            if os.environ.get(key) != value:
                patch.setenv(key, value)
        import glfw

        assert glfw.init()
        window = GlWindow(glfw)
        try:
            yield window
        finally:
            release_gpu_context()
            glfw.destroy_window(window.window)
            glfw.terminate()


# --- the comparison with ties explained ------------------------------------------------


def assert_matches_reference(
    image: np.ndarray,
    quilt: np.ndarray,
    params: RenderParameters,
    layout: QuiltLayout,
    filter: str,
    expected: np.ndarray | None = None,
    max_fraction: float = MAX_MISMATCH,
) -> float:
    """Assert ``image`` equals the reference but for ties; return the share that differs.

    ``max_fraction``: the share that may differ (1 on tiny random panels, where a single
    tie among a handful of subpixels is a large share).
    """
    if expected is None:
        expected = interlace_reference(quilt, params, layout, filter=filter)
    differ = np.argwhere(image != expected)
    fraction = len(differ) / image.size
    assert fraction <= max_fraction, f"{fraction:.2e} of subpixels differ"
    n_views = layout.view_count
    sources = (params.red_index, 1, params.blue_index)
    rows: dict[int, np.ndarray] = {}
    for y, x, o in differ:
        if y not in rows:
            rows[y] = lens_phase(params, slice(y, y + 1))[0]
        f = rows[y][x, sources[o]]
        phase_gap = abs(f * n_views - round(f * n_views)) / n_views
        if phase_gap <= PHASE_TIE:
            continue
        assert filter == "linear", f"({y}, {x}, {o}): phase {f!r} is not a tie ({phase_gap:.2e})"
        k, k_next, weight = linear_views(np.array([f]), n_views)
        a, b = (_texel(quilt, params, layout, int(view[0]), x, y, o) for view in (k, k_next))
        value = (1.0 - weight[0]) * a + weight[0] * b
        window = abs(b - a) * n_views * PHASE_TIE + ROUNDING_TIE
        assert abs(value - math.floor(value) - 0.5) <= window, (y, x, o, value)
        assert abs(int(image[y, x, o]) - int(expected[y, x, o])) == 1
    return fraction


def _texel(
    quilt: np.ndarray,
    params: RenderParameters,
    layout: QuiltLayout,
    view: int,
    x: int,
    y: int,
    o: int,
) -> float:
    u = (x + 0.5) / params.width
    v = 1.0 - (y + 0.5) / params.height
    column = min(math.floor(u * layout.tile_width), layout.tile_width - 1)
    from_bottom = min(math.floor(v * layout.tile_height), layout.tile_height - 1)
    top = layout.height - (view // layout.columns + 1) * layout.tile_height
    left = (view % layout.columns) * layout.tile_width
    return float(quilt[top + layout.tile_height - 1 - from_bottom, left + column, o])


def random_quilt(layout: QuiltLayout, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.integers(0, 256, (layout.height, layout.width, 3), dtype=np.uint8)


def small_layout(params: RenderParameters, columns: int, rows: int) -> QuiltLayout:
    # Tiles of about a quarter of the panel: every texel address is exercised, and the
    # quilt stays small enough for a quick test.
    tile_width = max(1, params.width // 4)
    tile_height = max(1, params.height // 4)
    return QuiltLayout.from_tiles(columns, rows, tile_width, tile_height)


def _fields(params: RenderParameters) -> dict:
    return {name: getattr(params, name) for name in RenderParameters.__slots__}


def real_calibrations(shared_data: Path) -> dict[str, RenderParameters]:
    """Every real calibration that loads as a profile, plus variants for the fields none has.

    No real file has a flipped subpixel order (BGR) or Gen3 pattern modes 1, 3, 4: those are
    the real Portrait and 16" Gen3 calibrations with that one field changed.
    """
    folder = shared_data / CALIBRATIONS
    entries = json.loads((folder / "collected_calibrations.json").read_text())["entries"]
    found: dict[str, RenderParameters] = {}
    for index, entry in enumerate(entries):
        try:
            profile = profile_from_visual_json(entry, source="collected_calibrations.json")
        except ProfileError:
            continue  # a transcription with only some fields (named in the data's README)
        found[entry.get("serial") or f"entry-{index}"] = render_parameters(profile)
    for path in sorted((folder / "verbatim").glob("*.json")):
        params = render_parameters(profile_from_visual_json(path.read_bytes(), source=str(path)))
        if params not in found.values():
            found[path.stem] = params
    assert len(found) >= 5
    portrait, gen3 = found["LKG-PORT-05935"], found["LKG-J00133"]
    assert gen3.cell_pattern_mode == 2 and len(gen3.cells) == 2
    found["portrait-bgr"] = RenderParameters(
        **{**_fields(portrait), "red_index": 2, "blue_index": 0}
    )
    for mode in (1, 3, 4):
        found[f"gen3-mode{mode}"] = RenderParameters(**{**_fields(gen3), "cell_pattern_mode": mode})
    return found


# --- real calibrations -------------------------------------------------------------------


def test_real_calibrations_match_the_reference(gl_window: GlWindow, shared_data: Path) -> None:
    calibrations = real_calibrations(shared_data)
    worst = 0.0
    for seed, (name, params) in enumerate(calibrations.items()):
        layout = small_layout(params, 8, 6)
        quilt = random_quilt(layout, seed)
        filters = ["nearest", "linear"] if name in ("LKG-PORT-05935", "LKG-J00133") else ["nearest"]
        for filter in filters:
            image = interlace(quilt, params, layout, method="gpu", filter=filter)
            worst = max(worst, assert_matches_reference(image, quilt, params, layout, filter))
    assert worst < MAX_MISMATCH


#: Shipped model templates for models no real calibration in the shared data covers: the Go,
#: the 16" Gen3 portrait (Gen3 cell pattern mode 4, as its template has) and the 65" Gen2
#: (8K, the largest pitch', 2339.5 lenticules: the far edge of fp32). The 4K Gen1/Gen2 lens
#: is covered by the real LKG-APW92011 calibration.
TEMPLATES = ("lkg-go", "lkg-16-gen3-portrait", "lkg-65-gen2")


def test_model_templates_match_the_reference(gl_window: GlWindow) -> None:
    from lfd.profiles import resolve_profile

    for seed, model in enumerate(TEMPLATES):
        params = render_parameters(resolve_profile(model))
        layout = small_layout(params, 5, 9)
        quilt = random_quilt(layout, 100 + seed)
        image = interlace(quilt, params, layout, method="gpu")
        assert_matches_reference(image, quilt, params, layout, "nearest")
    assert params.pitch > 2000 and params.width == 7680


@settings(
    max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    width=st.integers(1, 48),
    height=st.integers(1, 40),
    pitch=st.floats(0.0, 400.0),
    tilt=st.floats(-0.5, 0.5),
    center=st.floats(-2.0, 2.0),
    inv_view=st.booleans(),
    bgr=st.booleans(),
    cell_mode=st.integers(0, 4),
    cells=st.lists(st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6), min_size=1, max_size=4),
    columns=st.integers(1, 7),
    rows=st.integers(1, 7),
    filter=st.sampled_from(["nearest", "linear"]),
    seed=st.integers(0, 2**16),
)
def test_random_parameters_match_the_reference(
    gl_window: GlWindow, width, height, pitch, tilt, center, inv_view, bgr, cell_mode, cells,
    columns, rows, filter, seed,
) -> None:  # fmt: skip
    params = RenderParameters(
        width=width, height=height, pitch=pitch, tilt=tilt, subp=1 / (3 * width), center=center,
        inv_view=inv_view, red_index=2 if bgr else 0, blue_index=0 if bgr else 2,
        cell_pattern_mode=cell_mode, cells=tuple(tuple(c) for c in cells) if cell_mode else (),
    )  # fmt: skip
    rng = np.random.default_rng(seed)
    layout = QuiltLayout(
        columns, rows, columns * int(rng.integers(1, 9)), rows * int(rng.integers(1, 9))
    )
    quilt = random_quilt(layout, seed)
    image = interlace_gpu(quilt, params, layout, filter=filter)
    assert_matches_reference(image, quilt, params, layout, filter, max_fraction=1.0)


# --- sources: YUV planes, attached textures, two slots ------------------------------------


def one_view(width: int, height: int) -> tuple[RenderParameters, QuiltLayout]:
    """A panel showing one view at its own texels: the output is the quilt itself."""
    params = RenderParameters(
        width=width, height=height, pitch=0.0, tilt=0.0, subp=1 / (3 * width), center=0.0,
        inv_view=False, red_index=0, blue_index=2,
    )  # fmt: skip
    return params, QuiltLayout(1, 1, width, height)


@pytest.mark.parametrize("chroma", ["420", "444"])
@pytest.mark.parametrize(("matrix", "range_"), [("bt709", "tv"), ("bt601", "pc")])
def test_yuv_planes_match_the_numpy_conversion(
    gl_window: GlWindow, chroma: str, matrix: str, range_: str
) -> None:
    gl_window.current()
    rng = np.random.default_rng(5)
    width, height = 37, 23  # odd: the 4:2:0 chroma planes are ceil(W/2) x ceil(H/2)
    chroma_shape = ((height + 1) // 2, (width + 1) // 2) if chroma == "420" else (height, width)
    y = rng.integers(0, 256, (height, width), dtype=np.uint8)
    u, v = (rng.integers(0, 256, chroma_shape, dtype=np.uint8) for _ in range(2))
    rgb = yuv_to_rgb_reference(y, u, v, matrix=matrix, range=range_)
    # The formula, spelled out for one pixel (module docstring of conversion.interlace.gpu).
    kr = 0.2126 if matrix == "bt709" else 0.299
    cy, cu, cv = (
        float(y[4, 6]),
        float(u[2, 3] if chroma == "420" else u[4, 6]),
        float(v[2, 3] if chroma == "420" else v[4, 6]),
    )
    luma = (cy - 16) / 219 if range_ == "tv" else cy / 255
    _, pr = (
        ((cu - 128) / 224, (cv - 128) / 224)
        if range_ == "tv"
        else ((cu - 128) / 255, (cv - 128) / 255)
    )
    red = luma + 2 * (1 - kr) * pr
    assert rgb[4, 6, 0] == min(255, max(0, math.floor(255 * red + 0.5)))
    # A real panel (portrait lens) interlacing the converted quilt, and the identity panel.
    params, layout = one_view(width, height)
    target = OffscreenTarget(width, height)
    try:
        interlacer = GpuInterlacer(params, layout)
        interlacer.upload_yuv(y, u, v, matrix=matrix, range=range_)
        image = target.draw(interlacer)
        assert np.abs(image.astype(int) - rgb).max() <= 1
        assert (image != rgb).mean() < 1e-3
        interlacer.release()
    finally:
        target.release()


def test_yuv_conversion_against_pyav_on_a_real_frame(
    gl_window: GlWindow, shared_data: Path
) -> None:
    av = pytest.importorskip("av")
    with av.open(str(shared_data / "video" / "bigbuckbunny.mp4")) as container:
        frame = next(f for i, f in enumerate(container.decode(video=0)) if i == 60)
    assert frame.format.name == "yuv420p"
    planes = [
        np.frombuffer(p, np.uint8).reshape(p.height, p.line_size)[:, : p.width]
        for p in frame.planes
    ]
    swscale = frame.reformat(format="rgb24", src_colorspace="ITU709").to_ndarray()
    ours = yuv_to_rgb_reference(*planes, matrix="bt709", range="tv")
    # swscale's default 8-bit path is fixed point (its own rounding): within 3 codes, and
    # within 2 on all but ~1 % of samples (measured: 0.4-1.2 %); ours is the exact formula.
    difference = np.abs(swscale.astype(int) - ours)
    assert difference.max() <= 3 and (difference > 2).mean() < 0.02
    gl_window.current()
    params, layout = one_view(frame.width, frame.height)
    target = OffscreenTarget(frame.width, frame.height)
    try:
        interlacer = GpuInterlacer(params, layout)
        interlacer.upload_yuv(*planes)
        image = target.draw(interlacer)
        assert np.abs(image.astype(int) - ours).max() <= 1
        interlacer.release()
    finally:
        target.release()


def test_interlacing_yuv_planes_equals_interlacing_their_rgb(
    gl_window: GlWindow, shared_data: Path
) -> None:
    gl_window.current()
    params = real_calibrations(shared_data)["LKG-PORT-05935"]
    layout = QuiltLayout.from_tiles(8, 6, 42, 56)
    rng = np.random.default_rng(9)
    y = rng.integers(0, 256, (layout.height, layout.width), dtype=np.uint8)
    u, v = (
        rng.integers(0, 256, (layout.height // 2, layout.width // 2), dtype=np.uint8) for _ in "uv"
    )
    quilt = yuv_to_rgb_reference(y, u, v)
    target = OffscreenTarget(params.width, params.height)
    try:
        interlacer = GpuInterlacer(params, layout, filter="linear")
        interlacer.upload_yuv(y, u, v)
        image = target.draw(interlacer)
        expected = interlace_reference(quilt, params, layout, filter="linear")
        # YUV->RGB in fp32 may land one code off the float64 formula at exact halves.
        assert np.abs(image.astype(int) - expected).max() <= 1
        assert (image != expected).mean() < 1e-3
        interlacer.release()
    finally:
        target.release()


def test_two_slots_mix_and_an_attached_texture(gl_window: GlWindow, shared_data: Path) -> None:
    gl = gl_window.current()
    params = real_calibrations(shared_data)["LKG-2K-04409"]
    first_layout = QuiltLayout.from_tiles(5, 9, 64, 40)
    second_layout = QuiltLayout.from_tiles(8, 6, 48, 36)  # another layout in the other slot
    first, second = random_quilt(first_layout, 1), random_quilt(second_layout, 2)
    a = interlace_reference(first, params, first_layout)
    b = interlace_reference(second, params, second_layout)
    target = OffscreenTarget(params.width, params.height)
    # A texture owned by the caller, rendered bottom row first as GL draws quilts.
    owned = int(gl.glGenTextures(1))
    gl.glBindTexture(gl.GL_TEXTURE_2D, owned)
    gl.glPixelStorei(gl.GL_UNPACK_ALIGNMENT, 1)
    gl.glTexImage2D(
        gl.GL_TEXTURE_2D, 0, gl.GL_RGBA8, second_layout.width, second_layout.height, 0,
        gl.GL_RGB, gl.GL_UNSIGNED_BYTE, np.ascontiguousarray(second[::-1]),
    )  # fmt: skip
    try:
        interlacer = GpuInterlacer(params, first_layout)
        interlacer.set_layout(second_layout, slot=1)
        interlacer.upload_rgb(first, slot=0)
        interlacer.upload_rgb(second, slot=1)
        for mix, quilt, layout, expected in (
            (0.0, first, first_layout, a),
            (1.0, second, second_layout, b),
        ):
            image = target.draw(interlacer, mix=mix)
            assert_matches_reference(image, quilt, params, layout, "nearest", expected=expected)
        # The blend acts on the interlaced codes: compared with the two read-backs.
        shown = [target.draw(interlacer, mix=mix).astype(float) for mix in (0.0, 1.0)]
        half = np.floor(0.5 * shown[0] + 0.5 * shown[1] + 0.5)
        blended = target.draw(interlacer, mix=0.5)
        np.testing.assert_array_equal(blended, half)
        quarter = np.floor(0.75 * shown[0] + 0.25 * shown[1] + 0.5)
        assert np.abs(target.draw(interlacer, mix=0.25) - quarter).max() <= 1
        interlacer.attach_texture(owned, slot=1, bottom_up=True)
        # The same quilt through the attached texture: the same read-back as uploaded.
        np.testing.assert_array_equal(target.draw(interlacer, mix=1.0), shown[1])
        # A crossfade from the RGB quilt to a video frame's planes (two formats at once).
        rng = np.random.default_rng(13)
        height, width = second_layout.height, second_layout.width
        y = rng.integers(0, 256, (height, width), dtype=np.uint8)
        u, v = (rng.integers(0, 256, (height // 2, width // 2), dtype=np.uint8) for _ in "uv")
        interlacer.upload_yuv(y, u, v, slot=1)
        video = target.draw(interlacer, mix=1.0)
        converted = yuv_to_rgb_reference(y, u, v)
        assert_matches_reference(video, converted, params, second_layout, "nearest")
        expected = np.floor(0.5 * shown[0] + 0.5 * video + 0.5)
        np.testing.assert_array_equal(target.draw(interlacer, mix=0.5), expected)
        interlacer.release()
        assert gl.glIsTexture(owned)  # not ours to delete
    finally:
        gl.glDeleteTextures(1, [owned])
        target.release()


# --- colour: tone response, 3D LUT -------------------------------------------------------


def test_tone_and_3d_lut_match_the_cpu_path(gl_window: GlWindow, shared_data: Path) -> None:
    gl_window.current()
    portrait = real_calibrations(shared_data)["LKG-PORT-05935"]
    # The colour steps act per subpixel: a quarter of the Portrait (its lens) is enough.
    params = RenderParameters(**{**_fields(portrait), "width": 384, "height": 512})
    layout = small_layout(params, 8, 6)
    quilt = random_quilt(layout, 4)
    tone = ToneResponse(
        red=ChannelTone(gamma=2.6),
        green=ChannelTone(lut=tuple(np.linspace(0, 1, 17) ** 2.0)),
        blue=ChannelTone(gamma=1.9),
    )
    grid = np.linspace(0.0, 1.0, 9)
    r, g, b = np.meshgrid(grid, grid, grid, indexing="ij")
    # Curved in every output: a LUT linear in the codes makes exact x.5 ties by design.
    lut3d = np.stack([(0.7 * g + 0.3 * r) ** 1.3, b**1.5, np.sqrt(r * b)], axis=-1)
    target = OffscreenTarget(params.width, params.height)
    try:
        interlacer = GpuInterlacer(params, layout)
        interlacer.upload_rgb(quilt)
        # The colour steps act on the interlaced codes (whose ties are checked here), so
        # they are compared with the CPU colour functions applied to the same codes.
        plain = target.draw(interlacer)
        assert_matches_reference(plain, quilt, params, layout, "nearest")
        interlacer.set_colour(tone=tone)
        np.testing.assert_array_equal(target.draw(interlacer), apply_tone_response(plain, tone))
        interlacer.set_colour(tone=None, lut3d=lut3d)
        expected = apply_lut3d_reference(plain, lut3d)
        image = target.draw(interlacer)
        assert np.abs(image.astype(int) - expected).max() <= 1
        assert (image != expected).mean() < 1e-3
        interlacer.release()
    finally:
        target.release()


# --- geometry: a target larger or smaller than the panel ---------------------------------


def test_a_larger_target_is_centred_on_black_and_read_top_row_first(gl_window: GlWindow) -> None:
    gl_window.current()
    params = RenderParameters(
        width=30, height=20, pitch=17.0, tilt=-0.13, subp=1 / 90, center=0.3, inv_view=True,
        red_index=0, blue_index=2,
    )  # fmt: skip
    layout = QuiltLayout.from_tiles(4, 3, 10, 7)
    quilt = random_quilt(layout, 6)
    expected = interlace_reference(quilt, params, layout)
    interlacer = GpuInterlacer(params, layout)
    interlacer.upload_rgb(quilt)
    big, small = OffscreenTarget(36, 27), OffscreenTarget(20, 10)
    try:
        image = big.draw(interlacer)
        left, top = (36 - 30) // 2, (27 - 20) // 2
        np.testing.assert_array_equal(image[top : top + 20, left : left + 30], expected)
        image[top : top + 20, left : left + 30] = 0
        assert not image.any()
        cropped = small.draw(interlacer)
        np.testing.assert_array_equal(cropped, expected[5:15, 5:25])
    finally:
        interlacer.release()
        big.release()
        small.release()


def test_hot_reload_of_params_layout_and_filter(gl_window: GlWindow) -> None:
    gl_window.current()
    first = RenderParameters(
        width=40, height=24, pitch=23.17, tilt=-0.1213, subp=1 / 120, center=0.1377, inv_view=True,
        red_index=0, blue_index=2,
    )  # fmt: skip
    second = RenderParameters(
        **{**_fields(first), "pitch": 31.53, "center": -0.417, "inv_view": False}
    )
    layout, other_layout = QuiltLayout.from_tiles(4, 3, 9, 7), QuiltLayout.from_tiles(3, 3, 11, 5)
    quilt, other = random_quilt(layout, 11), random_quilt(other_layout, 12)
    target = OffscreenTarget(40, 24)
    interlacer = GpuInterlacer(first, layout)
    try:
        interlacer.upload_rgb(quilt)
        assert_matches_reference(
            target.draw(interlacer), quilt, first, layout, "nearest", max_fraction=0.01
        )
        interlacer.set_params(second)
        interlacer.set_filter("linear")
        assert_matches_reference(
            target.draw(interlacer), quilt, second, layout, "linear", max_fraction=0.01
        )
        interlacer.set_layout(other_layout)
        with pytest.raises(InputError, match="no quilt"):
            interlacer.draw((40, 24))  # the old quilt does not fit the new layout
        interlacer.upload_rgb(other)
        image = target.draw(interlacer)
        assert_matches_reference(image, other, second, other_layout, "linear", max_fraction=0.01)
    finally:
        interlacer.release()
        target.release()


# --- bad input ---------------------------------------------------------------------------


def test_bad_input_raises_what_the_cpu_path_raises(gl_window: GlWindow) -> None:
    params, layout = one_view(8, 6)
    quilt = random_quilt(layout, 0)
    for method in ("fast", "gpu"):
        with pytest.raises(InputError, match=r"\(H, W, 3\)"):
            interlace(quilt[..., 0], params, layout, method=method)
        with pytest.raises(InputError, match="layout says"):
            interlace(quilt, params, QuiltLayout(2, 2, 16, 12), method=method)
        with pytest.raises(InputError, match="uint8 or uint16"):
            interlace(quilt.astype(np.float32), params, layout, method=method)
        with pytest.raises(InputError, match="out must be"):
            interlace(quilt, params, layout, method=method, out=np.zeros((6, 8, 3), np.uint16))
        for change in ({"pitch": math.nan}, {"center": math.inf}, {"red_index": 5}):
            broken = RenderParameters(**{**_fields(params), **change})
            with pytest.raises(ProfileError):
                interlace(quilt, broken, layout, method=method)
    with pytest.raises(InputError, match="uint8 quilts"):
        interlace_gpu(quilt.astype(np.uint16), params, layout)
    # Beyond the GPU's texture size (16384 on llvmpipe): refused, not cropped or garbled.
    wide = QuiltLayout(1, 1, 16385, 1)
    with pytest.raises(InputError, match="texture limit"):
        interlace_gpu(np.zeros((1, 16385, 3), np.uint8), params, wide)
    huge_panel, _ = one_view(16385, 1)
    with pytest.raises(InputError, match="texture limit"):
        interlace_gpu(np.zeros((1, 16385, 3), np.uint8), huge_panel, wide)
    gl_window.current()
    interlacer = GpuInterlacer(params, layout)
    try:
        with pytest.raises(InputError, match="no quilt"):
            interlacer.draw((8, 6))
        with pytest.raises(InputError, match="mix"):
            interlacer.draw((8, 6), mix=math.nan)
        with pytest.raises(InputError, match="slot"):
            interlacer.upload_rgb(quilt, slot=2)
        with pytest.raises(InputError, match="U plane"):
            interlacer.upload_yuv(quilt[..., 0], quilt[:2, :2, 0], quilt[:3, :4, 0])
        with pytest.raises(InputError, match="2D uint8"):
            interlacer.upload_yuv(
                quilt[..., 0].astype(np.int16), quilt[:3, :4, 0], quilt[:3, :4, 0]
            )
        with pytest.raises(InputError, match="YUV matrix"):
            interlacer.upload_yuv(
                quilt[..., 0], quilt[:3, :4, 0], quilt[:3, :4, 0], matrix="bt2020"
            )
        with pytest.raises(InputError, match="3D LUT"):
            interlacer.set_colour(lut3d=np.full((4, 4, 4, 3), np.nan))
        with pytest.raises(InputError, match="not a GL texture"):
            interlacer.attach_texture(987654)
    finally:
        interlacer.release()


def test_offscreen_method_from_two_threads_keeps_the_callers_context(gl_window: GlWindow) -> None:
    import ctypes
    import threading

    params = RenderParameters(
        width=21, height=13, pitch=11.3, tilt=-0.21, subp=1 / 63, center=0.37, inv_view=True,
        red_index=0, blue_index=2,
    )  # fmt: skip
    layout = QuiltLayout.from_tiles(3, 2, 7, 5)
    quilt = random_quilt(layout, 8)
    gl_window.current()
    results: list[np.ndarray] = []
    worker = threading.Thread(target=lambda: results.append(interlace_gpu(quilt, params, layout)))
    worker.start()
    worker.join(timeout=60)
    results.append(interlace_gpu(quilt, params, layout))
    assert len(results) == 2
    np.testing.assert_array_equal(results[0], results[1])
    assert_matches_reference(results[1], quilt, params, layout, "nearest", max_fraction=0.01)
    current = gl_window.glfw.get_current_context()
    assert current and ctypes.addressof(current.contents) == ctypes.addressof(
        gl_window.window.contents
    )


def test_no_display_is_one_line_backend_unavailable(
    gl_window: GlWindow, monkeypatch: pytest.MonkeyPatch
) -> None:
    params, layout = one_view(8, 6)
    quilt = random_quilt(layout, 0)
    release_gpu_context()
    monkeypatch.delenv("DISPLAY")
    with pytest.raises(BackendUnavailableError, match=r"\$DISPLAY is unset") as caught:
        interlace(quilt, params, layout, method="gpu")
    assert "\n" not in str(caught.value)


# --- the shader source: GLSL 3.30 and GLSL ES 3.00 ---------------------------------------

CONFIGS = [
    ShaderConfig(),
    ShaderConfig(
        phase_mode=1, cells=True, linear=True, draw=2, formats=(1, 2), bottom_up=(True, False)
    ),
    ShaderConfig(linear=True, draw=1, formats=(0, 1), lut3d=True, tone=True),
]


def test_the_es_variant_compiles_in_a_gles3_context(gl_window: GlWindow) -> None:
    glfw = gl_window.glfw
    for config in CONFIGS:
        desktop = shader_source("fragment", "glsl330", config).splitlines()
        es = shader_source("fragment", "glsl300es", config).splitlines()
        # Only the header differs: #version and the ES precision lines.
        assert [line for line in es if not line.startswith("precision ")][1:] == desktop[1:]
        assert es[0] == "#version 300 es" and desktop[0] == "#version 330 core"
    glfw.default_window_hints()
    glfw.window_hint(glfw.VISIBLE, False)
    glfw.window_hint(glfw.CLIENT_API, glfw.OPENGL_ES_API)
    glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
    glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        window = glfw.create_window(16, 16, "es", None, None)
    if not window:
        pytest.skip("Mesa offers no OpenGL ES 3 context here (the header check above ran)")
    try:
        glfw.make_context_current(window)
        from OpenGL import GL as gl

        from conversion.interlace.gpu import _link_program

        assert gl.glGetString(gl.GL_VERSION).startswith(b"OpenGL ES 3")
        for config in CONFIGS:
            gl.glDeleteProgram(_link_program(gl, config, "glsl300es"))
    finally:
        glfw.destroy_window(window)
        gl_window.current()


# --- the CLI ------------------------------------------------------------------------------


def test_lfd_interlace_method_gpu(gl_window: GlWindow, tmp_path: Path) -> None:
    from conversion.imageio import read_image, write_image
    from lfd.cli import main
    from lfd.profiles import resolve_profile

    params = render_parameters(resolve_profile("lkg-portrait"))
    layout = QuiltLayout.from_tiles(8, 6, 40, 53)
    quilt = random_quilt(layout, 3)
    source = write_image(tmp_path / "scene_qs8x6a0.75.png", quilt)
    output = tmp_path / "panel.png"
    assert (
        main(["interlace", str(source), "-p", "lkg-portrait", "-o", str(output), "--method", "gpu"])
        == 0
    )
    image = read_image(output)
    assert_matches_reference(image, quilt, params, layout, "nearest")
