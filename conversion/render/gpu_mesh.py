"""Views of an RGB-D frame rendered on the GPU (OpenGL 3.3 core) into a quilt texture.

The CPU converter renders every view as a per-row warp: source pixel ``x`` of row ``y``
lands at ``t = x − p·d[y, x]`` (:func:`conversion.geometry.view_shifts`), z-buffered,
sub-pixel, cracks closed, holes where a depth edge opens (:mod:`conversion.render.splat`).
Here the same rule is drawn as a **displaced mesh**, in one instanced draw for all views:

- **Blocks.** One quad per view and block of ``group_size × band_rows`` source pixels
  (16 × 8), spanning everything the block's pixels cover once each is moved by ``−p·d``
  along its row (the block's disparity range, computed on the CPU, bounds that). Quads go
  out block after block, leftmost first, per row band and view. Blocks rather than one
  quad per pixel because llvmpipe shades vertices on one thread: per-pixel quads cost
  about 10× more there (measured, ``docs/benchmarks.md``).
- **Surfaces.** The fragment shader resolves the pixels of its row in the block with the
  CPU splat's rule: pixel ``x`` spans ``[t_x, t_{x+1})`` when joined to its right neighbour
  (``|p·Δd| < gap``), else it ends at ``t_x + 0.5``; its left end is ``t_x`` when joined to
  the left neighbour, else ``t_x − 0.5``. Target pixel ``c`` is covered when
  ``left ≤ c < right`` (the CPU's ``ceil`` rule, decided in the shader, not by the
  rasteriser). Colour (the CPU's 16-bit fixed-point weights, on integer colours) and
  nearness are interpolated at ``c``, the nearest covering pixel wins and ties go to the
  leftmost. Between blocks ``gl_FragDepth`` and the depth test decide, and ties keep the
  first drawn, also the leftmost.
- **Edge growth** first (``grow``, default 2): two passes of ``rgbd_grow.frag`` give
  mixed colour pixels at depth edges the foreground's disparity, as the CPU converter's
  :func:`conversion.depth.cleanup.grow_foreground` does, so they move with the foreground
  instead of leaving a fringe on the background.
- **Disocclusions.** Where no surface covers ``c``, the gap after an unjoined pixel takes
  the colour of the *farther* of the pair (``fill_inset`` pixels further from the edge,
  default 0). The parts of the view outside the source frame repeat the
  row's edge pixel. Fills live in the back half of the depth range, so a fill never covers
  a surface; alpha is 0 there (the hole mask, :meth:`GpuRgbdRenderer.read_holes`). Why
  this fill: the CPU converter's ``layered`` fill shows, in every view, the background
  inpainted once behind the foreground, moving with the background. Stretching the
  background side is the cheap version of that rule (consistent between views, no CPU
  work per frame). On Middlebury it measures 33.25 dB against the photos, the CPU's
  33.11 dB, on the same depth (``bench/rgbd_gpu_bench.py``).

Camera geometry comes from the CPU converter's functions, evaluated on the CPU into
uniforms: positions from :func:`conversion.geometry.camera_rig`, disparity from
:func:`conversion.geometry.disparity_from_normalised` with the range of
:func:`conversion.geometry.depth_budget` (as :func:`conversion.pipeline.convert` does),
tabulated for every depth code on the CPU (a 256- or 65536-entry table, exact for 8- and
16-bit RGB-D depth).

Texture layout: top row first, as a ``glTexImage2D`` upload of the quilt array would be:
texel row ``r`` of :attr:`GpuRgbdRenderer.quilt_texture` is row ``r`` of the quilt image
(row 0 = top; :attr:`GpuRgbdRenderer.bottom_up` is False: hand it to
:meth:`conversion.interlace.gpu.GpuInterlacer.attach_texture` as
``bottom_up=renderer.bottom_up``); view 0 (the leftmost camera) is the bottom-left tile
(:func:`conversion.quilt.tile_origin`).

Public API
----------
- :class:`GpuRgbdRenderer` (``quilt_texture``, ``render``, ``read_quilt``, ``read_views``,
  ``read_holes``, ``release``)
- :class:`RgbdGeometry`, :func:`rgbd_geometry` ``(profile, *, views, depthiness)``
- :func:`nearness_lut` ``(codes, geometry) -> (65536,) or (256,) float32``
- :func:`fit_frame` ``(rgb, codes, geometry)``: a frame of any size to the tile, as
  ``convert`` fits a picture (on the CPU)
- :func:`offscreen_context` ``(width, height)``: a hidden GLFW window with a 3.3 core
  context, for tests and benchmarks

References
----------
EYE3 eq. 1–6 via :mod:`conversion.geometry`; the splat rule of
:mod:`conversion.render.splat` (its references); the OpenGL 3.3 core specification §2.1
(the primitives of one draw take effect in order, so depth-test ties keep the first drawn).
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from importlib import resources
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lfd.errors import BackendUnavailableError, InputError

if TYPE_CHECKING:
    from conversion.geometry import DepthBudget
    from conversion.quilt import QuiltLayout
    from lfd.profiles import DisplayProfile

__all__ = [
    "MAX_GPU_VIEWS",
    "GpuRgbdRenderer",
    "RgbdGeometry",
    "fit_frame",
    "nearness_lut",
    "offscreen_context",
    "rgbd_geometry",
]

#: Views one render may draw (the size of the shader's position array).
MAX_GPU_VIEWS = 256

#: Source columns per quad: larger quads suit llvmpipe (fewer, bigger triangles) while the
#: fragment shader only walks the few columns that can reach its pixel. Measured: 8×4
#: blocks 24 ms, 16×8 blocks 17 ms of CPU per Portrait view (docs/benchmarks.md).
DEFAULT_GROUP_SIZE = 16

#: Source rows per quad (the quad spans the union of the rows' footprints).
DEFAULT_BAND_ROWS = 8

#: How far into the background a disocclusion takes its colour, pixels. With the mixed
#: edge pixels grown into the foreground (:data:`DEFAULT_GROW`) 0 measures best; on raw
#: depth 1 (past the mixed pixel) is worth +0.37 dB on Middlebury, but costs 0.18 dB on
#: grown depth (bench/rgbd_gpu_bench.py).
DEFAULT_FILL_INSET = 0

#: Mixed edge pixels grown into the foreground, pixels: the CPU converter's ``grow=2``
#: (worth 0.9 dB on Middlebury here, as on the CPU).
DEFAULT_GROW = 2

#: Texture units the renderer binds while it draws.
_UNITS = {"colour_texture": 0, "disparity_texture": 1, "block_bounds": 2}


def _gl() -> Any:
    try:
        from OpenGL import GL
    except ImportError as error:  # pragma: no cover - PyOpenGL is a core dependency
        raise BackendUnavailableError("opengl", hint="pip install PyOpenGL") from error
    return GL


@contextmanager
def offscreen_context(width: int = 16, height: int = 16) -> Iterator[None]:
    """A hidden GLFW window whose OpenGL 3.3 core context is current for the block.

    For tests and benchmarks: the renderer draws into its own framebuffer, so the
    window is never shown. GLFW is terminated afterwards only when this started it.

    Raises
    ------
    BackendUnavailableError
        GLFW missing, no display (``DISPLAY`` unset), or no OpenGL 3.3 core context.
    """
    try:
        import glfw
    except ImportError as error:
        raise BackendUnavailableError("opengl", hint="pip install glfw") from error
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        raise BackendUnavailableError(
            "opengl", reason="no display for an OpenGL context (DISPLAY is unset; run Xvfb)"
        )
    from conversion.interlace.gpu import _glfw_initialised

    owns_glfw = not _glfw_initialised(glfw)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", glfw.GLFWError)
        if not glfw.init():
            detail = "; ".join(str(w.message) for w in caught) or "glfw.init failed"
            raise BackendUnavailableError("opengl", reason=f"GLFW cannot start: {detail}")
        glfw.default_window_hints()
        glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
        glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
        glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
        glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
        glfw.window_hint(glfw.VISIBLE, False)
        window = glfw.create_window(int(width), int(height), "lfd offscreen", None, None)
    if not window:
        if owns_glfw:
            glfw.terminate()
        detail = "; ".join(str(w.message) for w in caught) or "window creation failed"
        raise BackendUnavailableError("opengl", reason=f"no OpenGL 3.3 core context: {detail}")
    try:
        glfw.make_context_current(window)
        yield
    finally:
        glfw.make_context_current(None)
        glfw.destroy_window(window)
        if owns_glfw:
            glfw.terminate()


@dataclass(frozen=True, slots=True)
class RgbdGeometry:
    """The camera rig and depth range the CPU converter uses for a display.

    Attributes
    ----------
    positions
        ``(N,)`` camera offsets ``x_i = D·tanθ_i``, scene units, leftmost first.
    fx
        Focal length of the views, pixels.
    budget
        The depth range (:func:`conversion.geometry.depth_budget`).
    tile_width, tile_height
        View size, pixels.
    """

    positions: NDArray[np.float64]
    fx: float
    budget: DepthBudget
    tile_width: int
    tile_height: int


def rgbd_geometry(
    profile: str | DisplayProfile = "lkg-portrait",
    *,
    views: int | None = None,
    depthiness: float = 1.0,
    tile_size: tuple[int, int] | None = None,
) -> RgbdGeometry:
    """The rig of :func:`conversion.pipeline.convert` for a profile, from the same functions.

    Parameters
    ----------
    profile
        A display profile or anything :func:`lfd.profiles.resolve_profile` accepts.
    views
        Number of views (default: the profile's quilt preset).
    depthiness
        Scales the depth range (``K``, as ``convert``).
    tile_size
        ``(width, height)`` of the views when not the preset's tiles (small previews,
        tests): the rig and range ``convert`` would use for views of that size.

    Returns
    -------
    RgbdGeometry

    Raises
    ------
    InputError
        A bad view count or depthiness.
    """
    from conversion.geometry import camera_rig, depth_budget
    from lfd.profiles import resolve_profile

    display = resolve_profile(profile) if isinstance(profile, str) else profile
    preset = display.viewing.quilt
    count = preset.columns * preset.rows if views is None else int(views)
    if not 1 <= count <= MAX_GPU_VIEWS:
        raise InputError(f"view count must be 1..{MAX_GPU_VIEWS}, not {views!r}")
    tile_width, tile_height = preset.width // preset.columns, preset.height // preset.rows
    if tile_size is not None:
        tile_width, tile_height = int(tile_size[0]), int(tile_size[1])
    budget = depth_budget(
        display.viewing.view_cone,
        count,
        display.panel.width / display.panel.dpi,
        tile_width,
        depthiness=depthiness,
    )
    cameras = camera_rig(count, display.viewing.view_cone, tile_width, tile_height)
    return RgbdGeometry(
        positions=np.array([camera.x for camera in cameras], dtype=np.float64),
        fx=float(cameras[0].fx),
        budget=budget,
        tile_width=tile_width,
        tile_height=tile_height,
    )


def _percentile_from_counts(counts: NDArray[np.int64], q: float) -> float:
    """``np.percentile`` (linear) of the values whose histogram over codes is ``counts``."""
    total = int(counts.sum())
    index = q / 100.0 * (total - 1)
    below, above = math.floor(index), math.ceil(index)
    cumulative = np.cumsum(counts)
    low = float(np.searchsorted(cumulative, below, side="right"))
    high = float(np.searchsorted(cumulative, above, side="right"))
    return low + (index - below) * (high - low)


def nearness_lut(codes: NDArray[np.integer], geometry: RgbdGeometry) -> NDArray[np.float32]:
    """Disparity of every depth code, normalised as :func:`conversion.pipeline.convert` does.

    The codes (white = near) are normalised by their 0.5 and 99.5 percentiles, clipped to
    ``[0, 1]``, mapped into the display's depth range (EYE3 eq. 3) and turned into
    disparity per unit of position (:func:`conversion.geometry.disparity_from_normalised`).
    A flat map sits on the focal plane (no motion), as in ``convert``.

    Parameters
    ----------
    codes
        ``(H, W)`` uint8 or uint16 nearness codes.
    geometry
        The rig (:func:`rgbd_geometry`).

    Returns
    -------
    NDArray[np.float32]
        ``(256,)`` for uint8 codes, ``(65536,)`` for uint16: pixels per scene unit.
    """
    from conversion.geometry import disparity_from_normalised

    levels = 256 if codes.dtype == np.uint8 else 65536
    counts = np.bincount(codes.ravel(), minlength=levels).astype(np.int64)
    full_scale = float(levels - 1)
    low = _percentile_from_counts(counts, 0.5) / full_scale
    high = _percentile_from_counts(counts, 99.5) / full_scale
    nearness = np.arange(levels, dtype=np.float64) / full_scale
    budget = geometry.budget
    if high > low:
        normalised = np.clip((nearness - low) / (high - low), 0.0, 1.0)
    else:
        focal = (budget.z_near + budget.z_max - budget.focal_distance) / budget.z_max
        normalised = np.full(levels, focal)
    return disparity_from_normalised(normalised.astype(np.float32), budget, geometry.fx)


def fit_frame(
    rgb: ArrayLike, codes: ArrayLike, geometry: RgbdGeometry
) -> tuple[NDArray[np.uint8], NDArray[np.integer]]:
    """An RGB-D frame of any size brought to the tile size, as :func:`~conversion.pipeline.convert` does.

    Cropped to the tile's aspect (``fit="cover"``), colour resized with OpenCV's area
    filter when shrinking (linear when growing), depth with
    :func:`conversion.depth.cleanup.resize_depth` (the nearest surface of each footprint
    wins: a thin foreground survives). On the CPU: about 25 ms for a 1536×2048 frame.

    Parameters
    ----------
    rgb
        ``(H, W, 3)`` uint8 colour.
    codes
        ``(H', W')`` uint8 or uint16 nearness codes (white = near) of the same aspect.
    geometry
        The rig (its tile size).

    Returns
    -------
    tuple
        ``(tile_height, tile_width, 3)`` uint8 and ``(tile_height, tile_width)`` codes.

    Raises
    ------
    InputError
        Not an ``(H, W, 3)`` uint8 frame, or integer codes missing.
    """
    import cv2

    from conversion.depth.cleanup import resize_depth
    from conversion.pipeline import _fit, _fit_depth

    colour = np.asarray(rgb)
    depth = np.asarray(codes)
    if colour.ndim != 3 or colour.shape[2] != 3 or colour.dtype != np.uint8:
        raise InputError(f"the frame must be (H, W, 3) uint8, not {colour.shape} {colour.dtype}")
    if depth.ndim != 2 or depth.dtype not in (np.uint8, np.uint16):
        raise InputError(
            f"depth codes must be (H, W) uint8 or uint16, not {depth.shape} {depth.dtype}"
        )
    size = (geometry.tile_width, geometry.tile_height)
    if depth.shape != colour.shape[:2]:
        depth = resize_depth(depth.astype(np.float32), colour.shape[:2]).astype(depth.dtype)
    fitted, box = _fit(colour, size[0] / size[1], "cover")
    values = _fit_depth(depth.astype(np.float32), box, fitted.shape[:2], "cover")
    shrink = fitted.shape[1] > size[0]
    small = cv2.resize(fitted, size, interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)
    small_codes = resize_depth(values, size[::-1], nearer="larger")
    return np.ascontiguousarray(small), small_codes.astype(depth.dtype)


def _check_frame(
    rgb: ArrayLike,
    depth: ArrayLike,
    positions: ArrayLike | Sequence[float] | None,
    geometry: RgbdGeometry | None,
    tile: tuple[int, int],
    capacity: int,
) -> tuple[NDArray[np.uint8], NDArray[Any], NDArray[np.float64], NDArray[np.float32] | None]:
    """Validate a frame like the CPU renderer; return colour, depth, positions, code table."""
    from conversion.render import _check_inputs

    if positions is None:
        if geometry is None:
            raise InputError("give the camera positions or an RgbdGeometry")
        positions = geometry.positions
    depth_array = np.asarray(depth)
    codes = depth_array.dtype in (np.uint8, np.uint16)
    colour, disparity, where, grey = _check_inputs(
        rgb, np.zeros(depth_array.shape, np.float32) if codes else depth_array, positions
    )
    if grey or colour.shape[2] != 3 or colour.dtype != np.uint8:
        raise InputError(f"the frame must be (H, W, 3) uint8, not {colour.shape} {colour.dtype}")
    height, width = colour.shape[:2]
    if (width, height) != tile:
        raise InputError(
            f"the frame is {width}x{height} but the quilt's tiles are {tile[0]}x{tile[1]}: "
            "resize it first"
        )
    if where.size > capacity:
        raise InputError(f"{where.size} positions for a quilt of {capacity} views")
    if not codes:
        return colour, disparity, where, None
    if geometry is None:
        raise InputError("integer depth codes need an RgbdGeometry (rgbd_geometry(profile))")
    return colour, np.ascontiguousarray(depth_array), where, nearness_lut(depth_array, geometry)


def _check_context(layout: QuiltLayout) -> None:
    """A current OpenGL ≥ 3.3 context that can hold the quilt, or a one-line error."""
    gl = _gl()
    try:
        version = gl.glGetString(gl.GL_VERSION)
    except gl.GLError:
        version = None
    if not version:
        raise BackendUnavailableError(
            "opengl",
            reason="no current OpenGL context (make one current, e.g. offscreen_context())",
        )
    text = version.decode(errors="replace") if isinstance(version, bytes) else str(version)
    numbers = text.split(" ", 1)[0].split(".")
    if not (len(numbers) >= 2 and numbers[0].isdigit() and numbers[1][:1].isdigit()):
        raise BackendUnavailableError("opengl", reason=f"unreadable OpenGL version {text!r}")
    if (int(numbers[0]), int(numbers[1][:1])) < (3, 3):
        raise BackendUnavailableError("opengl", reason=f"OpenGL {text} is below 3.3")
    largest = min(
        int(gl.glGetIntegerv(gl.GL_MAX_TEXTURE_SIZE)),
        int(gl.glGetIntegerv(gl.GL_MAX_RENDERBUFFER_SIZE)),
    )
    if max(layout.width, layout.height) > largest:
        raise InputError(
            f"a {layout.width}x{layout.height} quilt is larger than this GPU's "
            f"{largest}x{largest} texture limit"
        )


def _info_log(log: bytes | str) -> str:
    """The first line of a shader or program log."""
    text = (log.decode(errors="replace") if isinstance(log, bytes) else str(log)).strip()
    return text.splitlines()[0] if text else "?"


def _block_bounds(
    values: NDArray[Any], group_size: int, band_rows: int, reach: int = 0
) -> tuple[NDArray[Any], NDArray[Any]]:
    """Least and greatest value of each block's pixels and the columns around it.

    Block ``(band, group)`` covers rows ``band·B .. band·B + B − 1`` and columns
    ``group·K − reach .. group·K + K + reach``: one column more on the right (the next
    pixel's landing point bounds the block's right end), and ``reach`` each side for a
    disparity that is grown from its neighbours on the GPU afterwards (growth only takes
    values from within ``reach`` columns). Returns two ``(bands, groups)`` arrays of
    ``values``' dtype.
    """
    height, width = values.shape
    groups, bands = -(-width // group_size), -(-height // band_rows)
    padded = np.pad(
        values,
        ((0, bands * band_rows - height), (reach, groups * group_size + 1 + reach - width)),
        "edge",
    )
    span = groups * group_size
    bounds = []
    for reduce in (np.minimum, np.maximum):
        columns = padded[:, 0:span:group_size].copy()
        for offset in range(1, group_size + 1 + 2 * reach):
            reduce(columns, padded[:, offset : offset + span : group_size], out=columns)
        bounds.append(reduce.reduce(columns.reshape(bands, band_rows, groups), axis=1))
    return bounds[0], bounds[1]


class GpuRgbdRenderer:
    """Renders the views of an RGB-D frame into the tiles of a quilt texture it owns.

    Create it with an OpenGL 3.3 core context current (the player's, or
    :func:`offscreen_context`); every method must be called with that context current.

    Parameters
    ----------
    layout
        The quilt: tile size = the frame size, up to ``layout.view_count`` views.
    gap
        Surface-joining threshold, pixels (as :func:`conversion.render.render_views`).
    group_size, band_rows
        Source columns and rows per quad (:data:`DEFAULT_GROUP_SIZE`,
        :data:`DEFAULT_BAND_ROWS`); the output does not depend on them.
    fill_inset
        Pixels into the background a disocclusion takes its colour from
        (:data:`DEFAULT_FILL_INSET`).
    grow
        Mixed edge pixels grown into the foreground before rendering, as the CPU
        converter's clean-up does (:func:`conversion.depth.cleanup.grow_foreground`, in a
        shader; :data:`DEFAULT_GROW`; 0 = off, for depth that was cleaned already).

    Raises
    ------
    InputError
        A bad gap, group, band or inset, or more than :data:`MAX_GPU_VIEWS` tiles.
    BackendUnavailableError
        No current context, or the shaders do not compile or link (the log's first line).
    """

    def __init__(
        self,
        layout: QuiltLayout,
        *,
        gap: float = 1.0,
        group_size: int = DEFAULT_GROUP_SIZE,
        band_rows: int = DEFAULT_BAND_ROWS,
        fill_inset: int = DEFAULT_FILL_INSET,
        grow: int = DEFAULT_GROW,
    ) -> None:
        if not (math.isfinite(gap) and 0 < gap <= 1):
            raise InputError(f"gap must be in (0, 1] pixels, not {gap!r}")
        if layout.view_count > MAX_GPU_VIEWS:
            raise InputError(f"{layout.view_count} tiles: at most {MAX_GPU_VIEWS} views")
        self.layout = layout
        self.gap = float(gap)
        if not 1 <= int(group_size) <= 64:
            raise InputError(f"group size must be 1..64 columns, not {group_size!r}")
        self.group_size = int(group_size)
        if not 1 <= int(band_rows) <= 64:
            raise InputError(f"band height must be 1..64 rows, not {band_rows!r}")
        self.band_rows = int(band_rows)
        if not 0 <= int(fill_inset) <= 8:
            raise InputError(f"fill inset must be 0..8 pixels, not {fill_inset!r}")
        self.fill_inset = int(fill_inset)
        if not 0 <= int(grow) <= 8:
            raise InputError(f"edge growth must be 0..8 pixels, not {grow!r}")
        self.grow = int(grow)
        self.views_rendered = 0
        self._program = 0
        _check_context(layout)
        #: Texel row 0 of :attr:`quilt_texture` is the quilt's top row (not GL's bottom-up).
        self.bottom_up = False
        gl = _gl()
        try:
            self._program = self._link("rgbd_mesh.vert", "rgbd_mesh.frag")
            self._grow_program = self._link("fullscreen.vert", "rgbd_grow.frag")
        except gl.GLError as error:
            raise BackendUnavailableError(
                "opengl", reason=f"no usable OpenGL 3.3 context ({error.description!r})"
            ) from error
        self._locations = {
            name: gl.glGetUniformLocation(self._program, name)
            for name in (
                *_UNITS,
                "source_size",
                "quilt_size",
                "quilt_columns",
                "group_size",
                "band_rows",
                "positions",
                "gap",
                "depth_scale",
                "fill_inset",
            )
        }
        self._grow_locations = {
            name: gl.glGetUniformLocation(self._grow_program, name)
            for name in ("disparity_texture", "colour_texture", "threshold", "mixing")
        }
        self._grow_framebuffer = int(gl.glGenFramebuffers(1))
        self._vao = gl.glGenVertexArrays(1)
        self._textures: dict[str, int] = {}
        self._shapes: dict[str, tuple[int, ...]] = {}
        for name in (*_UNITS, "grown_disparity"):
            self._textures[name] = int(gl.glGenTextures(1))
        # Placeholders, so every sampler has a complete texture of its type.
        self._upload("disparity_texture", np.zeros((1, 1), np.float32))
        self._upload("block_bounds", np.zeros((1, 1, 2), np.float32))
        self._upload("grown_disparity", np.zeros((1, 1), np.float32))
        self.quilt_texture = int(gl.glGenTextures(1))
        gl.glBindTexture(gl.GL_TEXTURE_2D, self.quilt_texture)
        gl.glTexImage2D(
            gl.GL_TEXTURE_2D, 0, gl.GL_RGBA8, layout.width, layout.height, 0,
            gl.GL_RGBA, gl.GL_UNSIGNED_BYTE, None,
        )  # fmt: skip
        for parameter in (gl.GL_TEXTURE_MIN_FILTER, gl.GL_TEXTURE_MAG_FILTER):
            gl.glTexParameteri(gl.GL_TEXTURE_2D, parameter, gl.GL_NEAREST)
        self._depth_buffer = int(gl.glGenRenderbuffers(1))
        gl.glBindRenderbuffer(gl.GL_RENDERBUFFER, self._depth_buffer)
        gl.glRenderbufferStorage(
            gl.GL_RENDERBUFFER, gl.GL_DEPTH_COMPONENT32F, layout.width, layout.height
        )
        self._framebuffer = int(gl.glGenFramebuffers(1))
        previous = gl.glGetIntegerv(gl.GL_DRAW_FRAMEBUFFER_BINDING)
        gl.glBindFramebuffer(gl.GL_FRAMEBUFFER, self._framebuffer)
        gl.glFramebufferTexture2D(
            gl.GL_FRAMEBUFFER, gl.GL_COLOR_ATTACHMENT0, gl.GL_TEXTURE_2D, self.quilt_texture, 0
        )
        gl.glFramebufferRenderbuffer(
            gl.GL_FRAMEBUFFER, gl.GL_DEPTH_ATTACHMENT, gl.GL_RENDERBUFFER, self._depth_buffer
        )
        status = gl.glCheckFramebufferStatus(gl.GL_FRAMEBUFFER)
        gl.glBindFramebuffer(gl.GL_FRAMEBUFFER, int(previous))
        if status != gl.GL_FRAMEBUFFER_COMPLETE:
            self.release()
            raise BackendUnavailableError(
                "opengl", reason=f"the quilt framebuffer is incomplete (status 0x{status:x})"
            )

    # ------------------------------------------------------------------ set-up
    @staticmethod
    def _link(vertex: str, fragment: str) -> int:
        gl = _gl()
        folder = resources.files("conversion.render") / "shaders"
        program = gl.glCreateProgram()
        shaders = []
        for name, kind in ((vertex, gl.GL_VERTEX_SHADER), (fragment, gl.GL_FRAGMENT_SHADER)):
            shader = gl.glCreateShader(kind)
            gl.glShaderSource(shader, (folder / name).read_text(encoding="utf-8"))
            gl.glCompileShader(shader)
            if not gl.glGetShaderiv(shader, gl.GL_COMPILE_STATUS):
                log = _info_log(gl.glGetShaderInfoLog(shader))
                raise BackendUnavailableError("opengl", reason=f"{name} does not compile: {log}")
            gl.glAttachShader(program, shader)
            shaders.append(shader)
        gl.glLinkProgram(program)
        for shader in shaders:
            gl.glDeleteShader(shader)
        if not gl.glGetProgramiv(program, gl.GL_LINK_STATUS):
            log = _info_log(gl.glGetProgramInfoLog(program))
            raise BackendUnavailableError("opengl", reason=f"the RGB-D shaders do not link: {log}")
        return int(program)

    def _upload(self, name: str, array: NDArray[Any]) -> None:
        """Upload ``array`` to the named texture, (re)allocating it when its shape changes."""
        gl = _gl()
        formats = {
            (np.dtype(np.uint8), 3): (gl.GL_RGB8UI, gl.GL_RGB_INTEGER, gl.GL_UNSIGNED_BYTE),
            (np.dtype(np.uint8), 1): (gl.GL_R8UI, gl.GL_RED_INTEGER, gl.GL_UNSIGNED_BYTE),
            (np.dtype(np.uint16), 1): (gl.GL_R16UI, gl.GL_RED_INTEGER, gl.GL_UNSIGNED_SHORT),
            (np.dtype(np.float32), 1): (gl.GL_R32F, gl.GL_RED, gl.GL_FLOAT),
            (np.dtype(np.float32), 2): (gl.GL_RG32F, gl.GL_RG, gl.GL_FLOAT),
        }
        channels = array.shape[2] if array.ndim == 3 else 1
        internal, layout, kind = formats[(array.dtype, channels)]
        height, width = array.shape[:2]
        texture = self._textures[name]
        gl.glActiveTexture(gl.GL_TEXTURE0 + _UNITS.get(name, _UNITS["disparity_texture"]))
        gl.glBindTexture(gl.GL_TEXTURE_2D, texture)
        gl.glPixelStorei(gl.GL_UNPACK_ALIGNMENT, 1)
        data = np.ascontiguousarray(array)
        key = (*array.shape, array.dtype.num)
        if self._shapes.get(name) != key:
            gl.glTexImage2D(gl.GL_TEXTURE_2D, 0, internal, width, height, 0, layout, kind, data)
            for parameter in (gl.GL_TEXTURE_MIN_FILTER, gl.GL_TEXTURE_MAG_FILTER):
                gl.glTexParameteri(gl.GL_TEXTURE_2D, parameter, gl.GL_NEAREST)
            self._shapes[name] = key
        else:
            gl.glTexSubImage2D(gl.GL_TEXTURE_2D, 0, 0, 0, width, height, layout, kind, data)

    # ------------------------------------------------------------------ rendering
    def render(
        self,
        rgb: ArrayLike,
        depth: ArrayLike,
        positions: ArrayLike | Sequence[float] | None = None,
        *,
        geometry: RgbdGeometry | None = None,
    ) -> None:
        """Render the views of one frame into :attr:`quilt_texture`.

        Parameters
        ----------
        rgb
            ``(H, W, 3)`` uint8 colour, ``(W, H)`` = the layout's tile size.
        depth
            ``(H, W)``: float disparity per unit of position (pixels; a pixel at ``x``
            lands at ``x − p·d``; finite), or uint8/uint16 nearness codes (white = near,
            as in an RGB-D frame), turned into disparity by :func:`nearness_lut`.
        positions
            ``(N,)`` camera positions, view 0 (leftmost camera) first; default
            ``geometry.positions``. ``N`` ≤ the layout's view count; tiles past ``N``
            stay cleared.
        geometry
            The rig (:func:`rgbd_geometry`); needed for integer depth codes.

        Raises
        ------
        InputError
            Shapes that differ from each other or from the tile, non-finite disparity,
            bad positions, integer codes without a geometry (as the CPU renderer).
        BackendUnavailableError
            The renderer was released.

        Notes
        -----
        The caller's draw framebuffer, viewport, program and depth-test switch are
        restored; blending, scissor test, face culling and dithering are left disabled,
        and texture units 0–2 hold this renderer's textures.
        """
        gl = _gl()
        if not self._program:
            raise BackendUnavailableError("opengl", reason="this GpuRgbdRenderer was released")
        tile = (self.layout.tile_width, self.layout.tile_height)
        colour, values, where, lut = _check_frame(
            rgb, depth, positions, geometry, tile, self.layout.view_count
        )
        self._upload("colour_texture", colour)
        disparity = values if lut is None else lut[values]  # a gather: ~1 ms for 420x560
        largest_position = float(np.max(np.abs(where)))
        grow = self.grow if largest_position > 0 else 0
        low, high = _block_bounds(disparity, self.group_size, self.band_rows, reach=grow)
        self._upload("disparity_texture", disparity)
        if self._shapes.get("grown_disparity") != self._shapes["disparity_texture"]:
            self._upload("grown_disparity", disparity)
        self._upload("block_bounds", np.stack([low, high], axis=-1).astype(np.float32))
        largest = float(max(np.max(np.abs(low)), np.max(np.abs(high))))
        previous_framebuffer = int(gl.glGetIntegerv(gl.GL_DRAW_FRAMEBUFFER_BINDING))
        previous_viewport = gl.glGetIntegerv(gl.GL_VIEWPORT)
        previous_program = int(gl.glGetIntegerv(gl.GL_CURRENT_PROGRAM))
        depth_test = gl.glIsEnabled(gl.GL_DEPTH_TEST)
        for capability in (gl.GL_BLEND, gl.GL_SCISSOR_TEST, gl.GL_CULL_FACE, gl.GL_DITHER):
            gl.glDisable(capability)
        gl.glBindVertexArray(self._vao)
        surface = self._textures["disparity_texture"]
        if grow:
            # EDGE_PX: the CPU converter's edge (opens >= 2 px in the extreme view).
            from conversion.pipeline import EDGE_PX

            surface = self._grow_edges(grow, EDGE_PX / largest_position, tile)
        gl.glActiveTexture(gl.GL_TEXTURE0 + _UNITS["disparity_texture"])
        gl.glBindTexture(gl.GL_TEXTURE_2D, surface)
        gl.glBindFramebuffer(gl.GL_DRAW_FRAMEBUFFER, self._framebuffer)
        gl.glViewport(0, 0, self.layout.width, self.layout.height)
        gl.glEnable(gl.GL_DEPTH_TEST)
        gl.glDepthFunc(gl.GL_LESS)
        gl.glDepthMask(gl.GL_TRUE)
        gl.glColorMask(gl.GL_TRUE, gl.GL_TRUE, gl.GL_TRUE, gl.GL_TRUE)
        gl.glClearColor(0.0, 0.0, 0.0, 0.0)
        gl.glClearDepth(1.0)
        gl.glClear(gl.GL_COLOR_BUFFER_BIT | gl.GL_DEPTH_BUFFER_BIT)
        gl.glUseProgram(self._program)
        loc = self._locations
        for name, unit in _UNITS.items():
            gl.glUniform1i(loc[name], unit)
        gl.glUniform2i(loc["source_size"], tile[0], tile[1])
        gl.glUniform2i(loc["quilt_size"], self.layout.width, self.layout.height)
        gl.glUniform1i(loc["quilt_columns"], self.layout.columns)
        gl.glUniform1fv(loc["positions"], where.size, where.astype(np.float32))
        gl.glUniform1f(loc["gap"], self.gap)
        gl.glUniform1f(loc["depth_scale"], 0.24 / (largest + 1e-6))
        gl.glUniform1i(loc["fill_inset"], self.fill_inset)
        gl.glUniform1i(loc["group_size"], self.group_size)
        gl.glUniform1i(loc["band_rows"], self.band_rows)
        # One 4-vertex strip per (view, band, group), in that order: leftmost group first.
        groups = -(-tile[0] // self.group_size)
        bands = -(-tile[1] // self.band_rows)
        gl.glDrawArraysInstanced(gl.GL_TRIANGLE_STRIP, 0, 4, groups * bands * where.size)
        gl.glBindVertexArray(0)
        gl.glUseProgram(previous_program if gl.glIsProgram(previous_program) else 0)
        gl.glBindFramebuffer(gl.GL_DRAW_FRAMEBUFFER, previous_framebuffer)
        gl.glViewport(*(int(v) for v in previous_viewport))
        if not depth_test:
            gl.glDisable(gl.GL_DEPTH_TEST)
        self.views_rendered = int(where.size)

    def _grow_edges(self, steps: int, threshold: float, tile: tuple[int, int]) -> int:
        """Grow mixed edge pixels ``steps`` times between the two disparity textures.

        Returns the texture holding the result. The caller restores the framebuffer.
        """
        gl = _gl()
        textures = (self._textures["disparity_texture"], self._textures["grown_disparity"])
        gl.glDisable(gl.GL_DEPTH_TEST)
        gl.glBindFramebuffer(gl.GL_DRAW_FRAMEBUFFER, self._grow_framebuffer)
        gl.glViewport(0, 0, tile[0], tile[1])
        gl.glUseProgram(self._grow_program)
        loc = self._grow_locations
        gl.glUniform1i(loc["colour_texture"], _UNITS["colour_texture"])
        gl.glUniform1i(loc["disparity_texture"], _UNITS["disparity_texture"])
        gl.glUniform1f(loc["threshold"], threshold)
        gl.glUniform1f(loc["mixing"], 0.25)  # grow_foreground's default
        for step in range(steps):
            source, target = textures[step % 2], textures[(step + 1) % 2]
            gl.glFramebufferTexture2D(
                gl.GL_DRAW_FRAMEBUFFER, gl.GL_COLOR_ATTACHMENT0, gl.GL_TEXTURE_2D, target, 0
            )
            gl.glActiveTexture(gl.GL_TEXTURE0 + _UNITS["disparity_texture"])
            gl.glBindTexture(gl.GL_TEXTURE_2D, source)
            gl.glDrawArrays(gl.GL_TRIANGLES, 0, 3)
        return textures[steps % 2]

    def finish(self) -> None:
        """Wait until the GPU has drawn everything (for timing)."""
        _gl().glFinish()

    # ------------------------------------------------------------------ read-back
    def _read_rgba(self) -> NDArray[np.uint8]:
        gl = _gl()
        previous = int(gl.glGetIntegerv(gl.GL_READ_FRAMEBUFFER_BINDING))
        gl.glBindFramebuffer(gl.GL_READ_FRAMEBUFFER, self._framebuffer)
        gl.glPixelStorei(gl.GL_PACK_ALIGNMENT, 1)
        data = gl.glReadPixels(
            0, 0, self.layout.width, self.layout.height, gl.GL_RGBA, gl.GL_UNSIGNED_BYTE
        )
        gl.glBindFramebuffer(gl.GL_READ_FRAMEBUFFER, previous)
        return np.frombuffer(data, np.uint8).reshape(self.layout.height, self.layout.width, 4)

    def read_quilt(self) -> NDArray[np.uint8]:
        """The quilt as drawn: ``(layout.height, layout.width, 3)`` uint8, row 0 = top."""
        return np.ascontiguousarray(self._read_rgba()[:, :, :3])

    def read_views(self) -> NDArray[np.uint8]:
        """The rendered views: ``(N, tile_height, tile_width, 3)`` uint8, leftmost first."""
        from conversion.quilt import quilt_to_views

        return quilt_to_views(self.read_quilt(), self.layout)[: self.views_rendered]

    def read_holes(self) -> NDArray[np.bool_]:
        """Where no surface reached (filled): ``(N, tile_height, tile_width)`` bool."""
        from conversion.quilt import quilt_to_views

        alpha = self._read_rgba()[:, :, 3]
        return quilt_to_views(alpha, self.layout)[: self.views_rendered] == 0

    def release(self) -> None:
        """Delete the GL objects (idempotent; needs the context current)."""
        gl = _gl()
        if getattr(self, "_program", 0):
            gl.glDeleteProgram(self._program)
            self._program = 0
        if getattr(self, "_grow_program", 0):
            gl.glDeleteProgram(self._grow_program)
            self._grow_program = 0
        if getattr(self, "_grow_framebuffer", 0):
            gl.glDeleteFramebuffers(1, [self._grow_framebuffer])
            self._grow_framebuffer = 0
        if getattr(self, "_framebuffer", 0):
            gl.glDeleteFramebuffers(1, [self._framebuffer])
            self._framebuffer = 0
        if getattr(self, "_depth_buffer", 0):
            gl.glDeleteRenderbuffers(1, [self._depth_buffer])
            self._depth_buffer = 0
        textures = list(getattr(self, "_textures", {}).values())
        if getattr(self, "quilt_texture", 0):
            textures.append(self.quilt_texture)
            self.quilt_texture = 0
        if textures:
            gl.glDeleteTextures(len(textures), textures)
            self._textures = {}
        if getattr(self, "_vao", 0):
            gl.glDeleteVertexArrays(1, [self._vao])
            self._vao = 0
