"""The GPU interlacer: an OpenGL 3.3 (and GLSL ES 3.00) fragment shader, one pass per frame.

Every output pixel is one fragment; it computes the lens phase of its three subpixels and
fetches, per subpixel, the texel of the view that subpixel shows, with exactly the
semantics of :mod:`conversion.interlace.reference` (its module docstring has the formula):
``u, v`` at pixel centres, pitch′/tilt/subp/center, invView, the red/blue routing
(flipSubp), Gen3 subpixel cells (pattern modes 1–4 from ``gl_FragCoord``), nearest and
linear (a blend in encoded space, rounded half up). Then, optionally, a 3D LUT and the
unit's tone response (a per-channel 1D table, the same numbers as
:func:`conversion.tone.apply_tone_response`).

Exactness
---------
- Texels are read with ``texelFetch`` at integer coordinates; the texel column and row of
  every output column and row come from :func:`~conversion.interlace._common.texel_columns`
  and :func:`~conversion.interlace._common.texel_rows_from_bottom` (float64, uploaded as
  integer tables), so they are the reference's. No hardware filtering anywhere.
- The lens phase is computed in fp32 from **split terms** (``phase="split"``, default):
  ``z = frac(pitch′·u_x) + frac(pitch′·tilt·v_y − center) + frac(pitch′·c·subp)``, each
  term evaluated in float64 on the CPU and reduced modulo 1 (``W`` + ``H`` floats in two
  small tables; Gen3 cells add ``frac(pitch′·(dx/W + tilt·dy/H))`` per cell and channel
  instead of the channel term). Every term is below 1, so the fp32 sum is within ~3e-7
  of the float64 phase anywhere on the panel, and a subpixel's view differs from the
  reference only when its phase lies that close to a view boundary (a tie).
  ``phase="direct"`` evaluates the formula itself in fp32 (as shader ports usually do);
  its error grows with ``|z|`` (about ``pitch′`` at the far edge): kept to measure what
  fp32 costs (``docs/benchmarks.md``, GPU interlacer).
- Linear: ``floor((1 − w)·A + w·B + 0.5)`` in fp32 with ``A, B`` integer codes; it differs
  from the float64 reference only where that value is within ~1e-5 of a rounding boundary.

Sources
-------
Two slots, each an ``(H, W, 3)`` uint8 quilt (:meth:`GpuInterlacer.upload_rgb`: its
bytes as an R8 texture ``3W`` wide, a plain copy for the driver; RGB8 when ``3W`` exceeds
the texture limit), three 8-bit planes Y, U, V (4:2:0 with U, V at
``ceil(W/2) × ceil(H/2)``, or 4:4:4; :meth:`GpuInterlacer.upload_yuv`), converted to RGB in
the shader, or a texture someone else owns (:meth:`GpuInterlacer.attach_texture`, e.g. a
quilt rendered on the GPU). ``draw(..., mix=m)`` interlaces both and blends the two
*interlaced* codes per subpixel: ``floor((1 − m)·c0 + m·c1 + 0.5)`` (``m = 0``: slot 0
only, ``m = 1``: slot 1 only; a kiosk's crossfade). Each slot has its own layout.

YUV to RGB (codes ``Y, U, V`` in 0..255; ITU-R BT.709-6 Table 3 / BT.601-7 §2.5)::

    Kr, Kb = 0.2126, 0.0722 (bt709) or 0.299, 0.114 (bt601);   Kg = 1 − Kr − Kb
    tv (limited):  y = (Y − 16)/219,  pb = (U − 128)/224,  pr = (V − 128)/224
    pc (full):     y = Y/255,         pb = (U − 128)/255,  pr = (V − 128)/255
    R = y + 2(1 − Kr)·pr
    G = y − (2Kb(1 − Kb)/Kg)·pb − (2Kr(1 − Kr)/Kg)·pr
    B = y + 2(1 − Kb)·pb
    code = clamp(floor(255·X + 0.5), 0, 255)

4:2:0 chroma is replicated (the sample of texel ``(x, y)`` is ``(x // 2, y // 2)``, no
interpolation). :func:`yuv_to_rgb_reference` is the same formula in float64 numpy.

Colour, in order: the 3D LUT (``lut3d``, an ``(S, S, S, 3)`` float array in ``[0, 1]``
indexed ``[r, g, b]``, as colour-science's ``LUT3D.table`` and a ``.cube`` file read by it;
trilinear, :func:`apply_lut3d_reference`), then the tone response (``tone``, a
:class:`~lfd.profiles.model.ToneResponse`; profiles carry no 3D LUT today).

Geometry: :meth:`GpuInterlacer.draw` fills the currently bound draw framebuffer of size
``target_size``; the panel image sits centred and unscaled (as the window's blit), the
rest is black, and GL's bottom-up rows are flipped so that the framebuffer's top row is
panel row 0 (:func:`read_framebuffer` returns it top row first).

Public API
----------
- :class:`GpuInterlacer` ``(params, layout, *, filter="nearest", tone=None, lut3d=None,
  phase="split")``: for a caller whose GL 3.3 context is current (the player's window).
- :func:`interlace_gpu` ``(quilt, params, layout, *, filter="nearest", out=None)``: the
  ``"gpu"`` method of :data:`conversion.interlace.INTERLACE_METHODS`, in a hidden
  offscreen context cached per process; :func:`release_gpu_context` frees it.
- :class:`OffscreenTarget`: an RGBA8 framebuffer object to draw into and read back.
- :func:`glfw_initialised`: whether someone initialised GLFW (then never terminate it).
- :func:`read_framebuffer`, :func:`shader_source`, :func:`yuv_to_rgb_reference`,
  :func:`apply_lut3d_reference`, :func:`tone_table`, :func:`split_phase_terms`.
- :data:`PHASE_MODES`, :data:`YUV_MATRICES`, :data:`YUV_RANGES`, :data:`DIALECTS`.

References
----------
OpenGL 3.3 core §3.8 (texelFetch, integer textures), §4.3.2 (ReadPixels); GLSL 3.30 and
GLSL ES 3.00 specifications; ITU-R BT.709-6, BT.601-7; LookingGlassCoreSDK
``HoloPlayShaders.h`` and holoplaycore.js ``Shader()`` (the formula, via reference.py).
"""

from __future__ import annotations

import math
import os
import threading
import warnings
from dataclasses import dataclass
from importlib import resources
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from conversion.interlace._common import (
    Filter,
    check_filter,
    check_inputs,
    check_output,
    check_params,
    output_sources,
    pixel_u,
    pixel_v,
    texel_columns,
    texel_rows_from_bottom,
)
from conversion.interlace.reference import uses_cells
from conversion.quilt import QuiltLayout
from conversion.tone import compensation_curve
from lfd.errors import BackendUnavailableError, InputError
from lfd.profiles.model import ToneResponse
from lfd.profiles.render import RenderParameters

__all__ = [
    "DIALECTS",
    "PHASE_MODES",
    "YUV_MATRICES",
    "YUV_RANGES",
    "GpuInterlacer",
    "OffscreenTarget",
    "ShaderConfig",
    "apply_lut3d_reference",
    "glfw_initialised",
    "interlace_gpu",
    "read_framebuffer",
    "release_gpu_context",
    "shader_source",
    "split_phase_terms",
    "tone_table",
    "yuv_planes",
    "yuv_to_rgb_matrix",
    "yuv_to_rgb_reference",
]

PhaseMode = Literal["split", "direct"]
#: How the shader computes the lens phase (module docstring, Exactness).
PHASE_MODES: tuple[str, ...] = ("split", "direct")

#: ``(Kr, Kb)`` of each YUV matrix (ITU-R BT.709-6 Table 3 item 3.2; BT.601-7 §2.5.1).
YUV_MATRICES: dict[str, tuple[float, float]] = {"bt709": (0.2126, 0.0722), "bt601": (0.299, 0.114)}
#: ``tv``: limited range (Y 16..235, C 16..240); ``pc``: full range (0..255).
YUV_RANGES: tuple[str, ...] = ("tv", "pc")

#: Shader dialects: desktop GLSL 3.30 core, and GLSL ES 3.00 (Raspberry Pi, WebGL 2).
DIALECTS: tuple[str, ...] = ("glsl330", "glsl300es")
_HEADERS = {
    "glsl330": "#version 330 core\n",
    # ES has no default float precision in fragment shaders; samplers other than
    # sampler2D need one too. highp everywhere: the phase needs all 24 bits.
    "glsl300es": (
        "#version 300 es\n"
        "precision highp float;\n"
        "precision highp int;\n"
        "precision highp sampler2D;\n"
        "precision highp isampler2D;\n"
        "precision highp sampler3D;\n"
    ),
}

#: Gen3 cells the shader holds (the real panels have 2; mode 3 addresses 4).
MAX_CELLS = 8
#: Largest 3D LUT edge accepted (a .cube is usually 17, 33 or 65).
MAX_LUT3D_SIZE = 256

# Texture units, fixed per sampler (one unit per sampler: a unit never serves two types).
_UNITS = {
    "u_columns_table": 0,
    "u_rows_table": 1,
    "u_slot0_plane0": 2,
    "u_slot0_plane1": 3,
    "u_slot0_plane2": 4,
    "u_slot1_plane0": 5,
    "u_slot1_plane1": 6,
    "u_slot1_plane2": 7,
    "u_lut3d": 8,
    "u_tone": 9,
}
_FORMAT_RGB, _FORMAT_YUV420, _FORMAT_YUV444, _FORMAT_RGB_BYTES = 0, 1, 2, 3
#: Formats whose plane 0 holds RGB (so an RGB upload can reuse it).
_RGB_FORMATS = (_FORMAT_RGB, _FORMAT_RGB_BYTES)


# --------------------------------------------------------------------------- shader text


@dataclass(frozen=True, slots=True)
class ShaderConfig:
    """One program variant: the fragment shader's ``#define`` values (its header comment).

    Attributes
    ----------
    phase_mode
        0 split terms (default), 1 the direct fp32 formula.
    cells
        Gen3 subpixel cells apply.
    linear
        The linear filter (else nearest).
    draw
        0 slot 0 only, 1 slot 1 only, 2 both blended by ``mix``.
    formats
        Per slot: 0 RGB, 1 YUV 4:2:0, 2 YUV 4:4:4.
    bottom_up
        Per slot: texture row 0 is the quilt's bottom row.
    lut3d, tone
        Apply the 3D LUT, the tone table.
    """

    phase_mode: int = 0
    cells: bool = False
    linear: bool = False
    draw: int = 0
    formats: tuple[int, int] = (0, 0)
    bottom_up: tuple[bool, bool] = (False, False)
    lut3d: bool = False
    tone: bool = False

    def defines(self) -> str:
        """The ``#define`` lines for this variant."""
        values = {
            "PHASE_MODE": self.phase_mode,
            "CELLS": int(self.cells),
            "FILTER_LINEAR": int(self.linear),
            "DRAW": self.draw,
            "SLOT0_FORMAT": self.formats[0],
            "SLOT1_FORMAT": self.formats[1],
            "SLOT0_BOTTOM_UP": int(self.bottom_up[0]),
            "SLOT1_BOTTOM_UP": int(self.bottom_up[1]),
            "LUT3D": int(self.lut3d),
            "TONE": int(self.tone),
        }
        return "".join(f"#define {name} {value}\n" for name, value in values.items())


def shader_source(
    stage: Literal["vertex", "fragment"],
    dialect: str = "glsl330",
    config: ShaderConfig | None = None,
) -> str:
    """The shader's source: a ``#version`` header, the variant's ``#define`` lines, the body.

    The bodies (``shaders/interlace.vert``, ``shaders/interlace.frag``) are shared by both
    dialects; only the header (and, for ES, its precision lines) differs.

    Parameters
    ----------
    stage
        ``"vertex"`` or ``"fragment"``.
    dialect
        ``"glsl330"`` or ``"glsl300es"``.
    config
        The fragment shader's variant (default: :class:`ShaderConfig` ``()``).

    Raises
    ------
    InputError
        An unknown stage or dialect.
    """
    names = {"vertex": "interlace.vert", "fragment": "interlace.frag"}
    if stage not in names:
        raise InputError(f"unknown shader stage {stage!r} (valid: vertex, fragment)")
    if dialect not in _HEADERS:
        raise InputError(f"unknown shader dialect {dialect!r} (valid: {', '.join(DIALECTS)})")
    body = resources.files("conversion.interlace").joinpath("shaders", names[stage]).read_text()
    defines = (config or ShaderConfig()).defines() if stage == "fragment" else ""
    return _HEADERS[dialect] + defines + body


# --------------------------------------------------------------------------- numpy references


def yuv_to_rgb_matrix(matrix: str, range: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(M, offset)`` with ``rgb_codes = M · (yuv_codes − offset)`` (module docstring).

    Parameters
    ----------
    matrix
        ``"bt709"`` or ``"bt601"``.
    range
        ``"tv"`` (limited) or ``"pc"`` (full).

    Returns
    -------
    tuple
        ``M`` ``(3, 3)`` (rows R, G, B; columns Y, U, V; code units) and ``offset`` ``(3,)``.

    Raises
    ------
    InputError
        An unknown matrix or range name.
    """
    if matrix not in YUV_MATRICES:
        raise InputError(f"unknown YUV matrix {matrix!r} (valid: {', '.join(YUV_MATRICES)})")
    if range not in YUV_RANGES:
        raise InputError(f"unknown YUV range {range!r} (valid: {', '.join(YUV_RANGES)})")
    kr, kb = YUV_MATRICES[matrix]
    kg = 1.0 - kr - kb
    normalised = np.array(
        [
            [1.0, 0.0, 2.0 * (1.0 - kr)],
            [1.0, -2.0 * kb * (1.0 - kb) / kg, -2.0 * kr * (1.0 - kr) / kg],
            [1.0, 2.0 * (1.0 - kb), 0.0],
        ]
    )
    luma_scale, chroma_scale, luma_offset = (
        (219.0, 224.0, 16.0) if range == "tv" else (255.0,) * 2 + (0.0,)
    )
    scale = np.diag([255.0 / luma_scale, 255.0 / chroma_scale, 255.0 / chroma_scale])
    return normalised @ scale, np.array([luma_offset, 128.0, 128.0])


def _check_plane(plane: Any, name: str, shape: tuple[int, int] | None = None) -> NDArray[np.uint8]:
    array = np.asarray(plane) if isinstance(plane, np.ndarray) else None
    if array is None or array.dtype != np.uint8 or array.ndim != 2:
        got = (getattr(plane, "shape", None), getattr(plane, "dtype", type(plane).__name__))
        raise InputError(f"the {name} plane must be a 2D uint8 array, not {got[0]} {got[1]}")
    if shape is not None and array.shape != shape:
        raise InputError(f"the {name} plane is {array.shape}, expected {shape}")
    return array


def _chroma_format(y: NDArray[np.uint8], u: NDArray[np.uint8], v: NDArray[np.uint8]) -> int:
    """``_FORMAT_YUV420`` or ``_FORMAT_YUV444`` from the plane shapes, else InputError."""
    height, width = y.shape
    half = ((height + 1) // 2, (width + 1) // 2)
    for plane, name in ((u, "U"), (v, "V")):
        if plane.shape not in (half, y.shape):
            raise InputError(
                f"the {name} plane is {plane.shape}: for a {y.shape} Y plane it must be "
                f"{half} (4:2:0) or {y.shape} (4:4:4)"
            )
    if u.shape != v.shape:
        raise InputError(f"the U and V planes differ in size: {u.shape} and {v.shape}")
    return _FORMAT_YUV420 if u.shape == half and half != y.shape else _FORMAT_YUV444


def yuv_to_rgb_reference(
    y: NDArray[np.uint8],
    u: NDArray[np.uint8],
    v: NDArray[np.uint8],
    *,
    matrix: str = "bt709",
    range: str = "tv",
) -> NDArray[np.uint8]:
    """The shader's YUV to RGB conversion in float64 numpy (module docstring formula).

    Parameters
    ----------
    y
        ``(H, W)`` uint8 luma.
    u, v
        ``(ceil(H/2), ceil(W/2))`` (4:2:0, replicated) or ``(H, W)`` (4:4:4) uint8 chroma.
    matrix, range
        See :func:`yuv_to_rgb_matrix`.

    Returns
    -------
    NDArray[np.uint8]
        ``(H, W, 3)`` RGB codes.

    Raises
    ------
    InputError
        Bad plane shapes or dtypes, unknown matrix or range.
    """
    y, u, v, chroma = yuv_planes(y, u, v)
    if chroma == "yuv420p":
        height, width = y.shape
        u = np.repeat(np.repeat(u, 2, axis=0), 2, axis=1)[:height, :width]
        v = np.repeat(np.repeat(v, 2, axis=0), 2, axis=1)[:height, :width]
    m, offset = yuv_to_rgb_matrix(matrix, range)
    luma, blue, red = (
        plane.astype(np.float64) - o for plane, o in zip((y, u, v), offset, strict=True)
    )
    rgb = np.empty((*y.shape, 3), np.uint8)
    for channel, row in enumerate(m):
        # Summed in this order, luma + (chroma terms), not as a matmul (whose order BLAS
        # picks): conversion.interlace.fast_yuv tabulates the two parts and gets these codes.
        value = luma * row[0] + (blue * row[1] + red * row[2])
        rgb[:, :, channel] = np.clip(np.floor(value + 0.5), 0, 255)
    return rgb


def yuv_planes(
    y: Any, u: Any, v: Any
) -> tuple[NDArray[np.uint8], NDArray[np.uint8], NDArray[np.uint8], str]:
    """Check three planes; ``(y, u, v, "yuv420p" | "yuv444p")`` from their shapes.

    Raises
    ------
    InputError
        A plane that is not 2D uint8, or chroma neither ``(ceil(H/2), ceil(W/2))`` nor
        ``(H, W)``, or U and V of different sizes.
    """
    y, u, v = (_check_plane(p, n) for p, n in ((y, "Y"), (u, "U"), (v, "V")))
    chroma = _chroma_format(y, u, v)
    return y, u, v, "yuv420p" if chroma == _FORMAT_YUV420 else "yuv444p"


def _check_lut3d(lut3d: Any) -> NDArray[np.float32] | None:
    if lut3d is None:
        return None
    array = np.asarray(lut3d, dtype=np.float64) if isinstance(lut3d, np.ndarray) else None
    size = array.shape[0] if array is not None and array.ndim == 4 else 0
    if array is None or array.shape != (size, size, size, 3) or not 2 <= size <= MAX_LUT3D_SIZE:
        raise InputError(
            f"a 3D LUT must be an (S, S, S, 3) array with 2 <= S <= {MAX_LUT3D_SIZE}, not "
            f"{getattr(lut3d, 'shape', type(lut3d).__name__)}"
        )
    if not np.all(np.isfinite(array)) or array.min() < 0.0 or array.max() > 1.0:
        raise InputError("a 3D LUT's values must be finite and in [0, 1]")
    return array.astype(np.float32)


def apply_lut3d_reference(
    image: NDArray[np.uint8], lut3d: NDArray[np.floating]
) -> NDArray[np.uint8]:
    """Trilinear lookup of an ``(S, S, S, 3)`` LUT (indexed ``[r, g, b]``) for codes, float64.

    ``p = code/255·(S − 1)``; the lower corner ``min(floor(p), S − 2)``; the 8 corners
    weighted by ``t`` and ``1 − t`` per axis; ``floor(255·value + 0.5)``. The shader does
    the same in fp32 (within one code).

    Raises
    ------
    InputError
        ``image`` not ``(H, W, 3)`` uint8, or a malformed LUT.
    """
    lut = _check_lut3d(lut3d)
    assert lut is not None
    array = np.asarray(image)
    if array.dtype != np.uint8 or array.ndim != 3 or array.shape[2] != 3:
        raise InputError(f"expected an (H, W, 3) uint8 image, not {array.shape} {array.dtype}")
    table = lut.astype(np.float64)
    top = table.shape[0] - 1
    position = array.astype(np.float64) / 255.0 * top
    lower = np.minimum(np.floor(position), top - 1)
    t = position - lower
    index = lower.astype(np.intp)
    result = np.zeros(array.shape, dtype=np.float64)
    for corner in range(8):
        step = np.array([corner & 1, (corner >> 1) & 1, (corner >> 2) & 1])
        weight = np.prod(np.where(step == 1, t, 1.0 - t), axis=-1)
        corner_index = index + step
        values = table[corner_index[..., 0], corner_index[..., 1], corner_index[..., 2]]
        result += weight[..., None] * values
    return np.clip(np.floor(result * 255.0 + 0.5), 0, 255).astype(np.uint8)


def tone_table(tone: ToneResponse) -> NDArray[np.uint8]:
    """The ``(256, 3)`` uint8 compensation table of :func:`conversion.tone.apply_tone_response`.

    Entry ``[i, c]`` is the code sent for content code ``i`` on channel ``c`` (sRGB target).
    """
    codes = compensation_curve(tone, np.arange(256) / 255.0)
    return np.rint(codes * 255.0).astype(np.uint8)


@dataclass(frozen=True, slots=True)
class SplitPhaseTerms:
    """The lens phase's terms, each reduced modulo 1 in float64 (module docstring).

    Attributes
    ----------
    column
        ``(W,)`` ``frac(pitch′·u_x)``.
    row
        ``(H,)`` ``frac(pitch′·tilt·v_y − center)``, panel row ``y`` top first.
    channel
        ``(3,)`` ``frac(pitch′·c·subp)``.
    cells
        ``(n_cells, 3)`` ``frac(pitch′·(dx_c/W + tilt·dy_c/H))``; empty without cells.
    """

    column: NDArray[np.float64]
    row: NDArray[np.float64]
    channel: NDArray[np.float64]
    cells: NDArray[np.float64]


def _fraction(values: NDArray[np.float64]) -> NDArray[np.float64]:
    return values - np.floor(values)


def split_phase_terms(params: RenderParameters) -> SplitPhaseTerms:
    """The float64 terms the shader sums in fp32 (``phase="split"``)."""
    column = _fraction(params.pitch * pixel_u(params))
    row = _fraction(params.pitch * params.tilt * pixel_v(params) - params.center)
    channel = _fraction(params.pitch * params.subp * np.arange(3.0))
    if uses_cells(params):
        cells = np.asarray(params.cells, dtype=np.float64).reshape(-1, 3, 2)
        shift = cells[:, :, 0] / params.width + params.tilt * cells[:, :, 1] / params.height
        cell_terms = _fraction(params.pitch * shift)
    else:
        cell_terms = np.zeros((0, 3))
    return SplitPhaseTerms(column, row, channel, cell_terms)


# --------------------------------------------------------------------------- GL plumbing


def _import_gl() -> Any:
    try:
        from OpenGL import GL
    except ImportError as error:
        raise BackendUnavailableError(
            "opengl", reason="PyOpenGL is not installed", hint="pip install PyOpenGL"
        ) from error
    return GL


def _gl_version(gl: Any) -> tuple[int, int]:
    """``(major, minor)`` of the current context; BackendUnavailableError without one."""
    try:
        text = gl.glGetString(gl.GL_VERSION)
    except Exception as error:  # PyOpenGL raises its own GLError/NullFunctionError types
        raise BackendUnavailableError(
            "gpu", reason=f"no current OpenGL context ({error})"
        ) from error
    if not text:
        raise BackendUnavailableError("gpu", reason="no current OpenGL context")
    words = text.decode(errors="replace").split()
    number = next((w for w in words if w[:1].isdigit()), "0.0")
    major, _, rest = number.partition(".")
    return int(major), int(rest.split(".")[0] or 0)


def _compile(gl: Any, stage: int, source: str, name: str) -> int:
    shader = gl.glCreateShader(stage)
    gl.glShaderSource(shader, source)
    gl.glCompileShader(shader)
    if not gl.glGetShaderiv(shader, gl.GL_COMPILE_STATUS):
        log = gl.glGetShaderInfoLog(shader)
        gl.glDeleteShader(shader)
        text = log.decode(errors="replace") if isinstance(log, bytes) else str(log)
        raise BackendUnavailableError("gpu", reason=f"the {name} shader does not compile: {text}")
    return int(shader)


def _link_program(gl: Any, config: ShaderConfig, dialect: str = "glsl330") -> int:
    vertex = _compile(gl, gl.GL_VERTEX_SHADER, shader_source("vertex", dialect), "vertex")
    try:
        fragment = _compile(
            gl, gl.GL_FRAGMENT_SHADER, shader_source("fragment", dialect, config), "fragment"
        )
    except BackendUnavailableError:
        gl.glDeleteShader(vertex)
        raise
    program = gl.glCreateProgram()
    gl.glAttachShader(program, vertex)
    gl.glAttachShader(program, fragment)
    gl.glLinkProgram(program)
    gl.glDeleteShader(vertex)
    gl.glDeleteShader(fragment)
    if not gl.glGetProgramiv(program, gl.GL_LINK_STATUS):
        log = gl.glGetProgramInfoLog(program)
        gl.glDeleteProgram(program)
        text = log.decode(errors="replace") if isinstance(log, bytes) else str(log)
        raise BackendUnavailableError("gpu", reason=f"the interlace program does not link: {text}")
    return int(program)


@dataclass
class _Texture:
    """A texture this module owns: its id and what it was allocated as."""

    id: int
    target: int
    shape: tuple[int, ...]
    internal_format: int


def _unpack_tightly(gl: Any) -> None:
    # Rows of 1- or 3-byte texels have no padding: the default alignment of 4 would skew
    # every row whose byte length is not a multiple of 4.
    gl.glPixelStorei(gl.GL_UNPACK_ALIGNMENT, 1)
    for parameter in (gl.GL_UNPACK_ROW_LENGTH, gl.GL_UNPACK_SKIP_ROWS, gl.GL_UNPACK_SKIP_PIXELS):
        gl.glPixelStorei(parameter, 0)


def _upload_2d(
    gl: Any,
    texture: _Texture | None,
    data: NDArray[Any],
    internal_format: int,
    pixel_format: int,
    pixel_type: int,
) -> _Texture:
    """Upload ``data`` (rows first, ``(h, w[, channels])``) into ``texture``, re-creating it
    only when its size or format changes. Returns the texture."""
    height, width = data.shape[:2]
    shape = (height, width)
    _unpack_tightly(gl)
    data = np.ascontiguousarray(data)
    if texture is None or texture.shape != shape or texture.internal_format != internal_format:
        if texture is not None:
            gl.glDeleteTextures(1, [texture.id])
        texture = _Texture(int(gl.glGenTextures(1)), gl.GL_TEXTURE_2D, shape, internal_format)
        gl.glBindTexture(gl.GL_TEXTURE_2D, texture.id)
        _nearest_no_mipmaps(gl, gl.GL_TEXTURE_2D)
        gl.glTexImage2D(
            gl.GL_TEXTURE_2D, 0, internal_format, width, height, 0, pixel_format, pixel_type, data
        )
        return texture
    gl.glBindTexture(gl.GL_TEXTURE_2D, texture.id)
    gl.glTexSubImage2D(gl.GL_TEXTURE_2D, 0, 0, 0, width, height, pixel_format, pixel_type, data)
    return texture


def _nearest_no_mipmaps(gl: Any, target: int) -> None:
    # Integer textures are incomplete with linear filtering, and any texture is incomplete
    # with the default mipmap filter and one level: nearest, level 0 only.
    gl.glTexParameteri(target, gl.GL_TEXTURE_MIN_FILTER, gl.GL_NEAREST)
    gl.glTexParameteri(target, gl.GL_TEXTURE_MAG_FILTER, gl.GL_NEAREST)
    gl.glTexParameteri(target, gl.GL_TEXTURE_MAX_LEVEL, 0)
    for wrap in (gl.GL_TEXTURE_WRAP_S, gl.GL_TEXTURE_WRAP_T):
        gl.glTexParameteri(target, wrap, gl.GL_CLAMP_TO_EDGE)


def _delete(gl: Any, texture: _Texture | None) -> None:
    if texture is not None:
        gl.glDeleteTextures(1, [texture.id])


def read_framebuffer(
    width: int, height: int, *, out: NDArray[np.uint8] | None = None
) -> NDArray[np.uint8]:
    """Read the bound read framebuffer's ``width × height`` pixels at the origin as RGB.

    Parameters
    ----------
    width, height
        Pixels to read (from GL's bottom-left corner).
    out
        Optional ``(height, width, 3)`` C-contiguous uint8 array to fill.

    Returns
    -------
    NDArray[np.uint8]
        ``(height, width, 3)``, **top row first** (GL's rows are bottom-up; flipped here).

    Raises
    ------
    InputError
        ``out`` of the wrong shape or dtype.
    """
    gl = _import_gl()
    if out is None:
        out = np.empty((height, width, 3), dtype=np.uint8)
    elif out.shape != (height, width, 3) or out.dtype != np.uint8 or not out.flags.c_contiguous:
        raise InputError(f"out must be a C-contiguous ({height}, {width}, 3) uint8 array")
    gl.glPixelStorei(gl.GL_PACK_ALIGNMENT, 1)
    for parameter in (gl.GL_PACK_ROW_LENGTH, gl.GL_PACK_SKIP_ROWS, gl.GL_PACK_SKIP_PIXELS):
        gl.glPixelStorei(parameter, 0)
    bottom_up = np.empty_like(out)
    gl.glReadPixels(0, 0, width, height, gl.GL_RGB, gl.GL_UNSIGNED_BYTE, bottom_up)
    out[...] = bottom_up[::-1]
    return out


class OffscreenTarget:
    """An RGBA8 framebuffer object of a fixed size to draw into and read back (also the output
    window's frame texture, :class:`lfd.output.window.FrameTexture`).

    Parameters
    ----------
    width, height
        Pixels.

    Raises
    ------
    BackendUnavailableError
        When the driver reports the framebuffer incomplete.
    """

    def __init__(self, width: int, height: int) -> None:
        gl = self._gl = _import_gl()
        self.width, self.height = int(width), int(height)
        self.texture = int(gl.glGenTextures(1))
        gl.glBindTexture(gl.GL_TEXTURE_2D, self.texture)
        _nearest_no_mipmaps(gl, gl.GL_TEXTURE_2D)
        gl.glTexImage2D(
            gl.GL_TEXTURE_2D, 0, gl.GL_RGBA8, self.width, self.height, 0, gl.GL_RGBA,
            gl.GL_UNSIGNED_BYTE, None,
        )  # fmt: skip
        self.framebuffer = int(gl.glGenFramebuffers(1))
        gl.glBindFramebuffer(gl.GL_FRAMEBUFFER, self.framebuffer)
        gl.glFramebufferTexture2D(
            gl.GL_FRAMEBUFFER, gl.GL_COLOR_ATTACHMENT0, gl.GL_TEXTURE_2D, self.texture, 0
        )
        status = gl.glCheckFramebufferStatus(gl.GL_FRAMEBUFFER)
        gl.glBindFramebuffer(gl.GL_FRAMEBUFFER, 0)
        if status != gl.GL_FRAMEBUFFER_COMPLETE:
            self.release()
            raise BackendUnavailableError(
                "gpu", reason=f"an RGBA8 framebuffer is incomplete (0x{status:x})"
            )

    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)``, pixels."""
        return self.width, self.height

    def bind(self) -> None:
        """Bind it for drawing and reading (``GL_FRAMEBUFFER``, colour attachment 0)."""
        gl = self._gl
        gl.glBindFramebuffer(gl.GL_FRAMEBUFFER, self.framebuffer)
        gl.glReadBuffer(gl.GL_COLOR_ATTACHMENT0)

    def draw(self, interlacer: GpuInterlacer, *, mix: float = 0.0) -> NDArray[np.uint8]:
        """Draw ``interlacer`` into it and read it back, ``(height, width, 3)``, top row first."""
        self.bind()
        interlacer.draw(self.size, mix=mix)
        return read_framebuffer(self.width, self.height)

    def release(self) -> None:
        """Delete the framebuffer and its texture (idempotent; the context is current)."""
        gl = self._gl
        if self.framebuffer:
            gl.glBindFramebuffer(gl.GL_FRAMEBUFFER, 0)
            gl.glDeleteFramebuffers(1, [self.framebuffer])
            self.framebuffer = 0
        if self.texture:
            gl.glDeleteTextures(1, [self.texture])
            self.texture = 0


# --------------------------------------------------------------------------- the interlacer


@dataclass
class _Slot:
    """One source slot: its layout, format and textures (owned) or an attached texture."""

    layout: QuiltLayout
    format: int = _FORMAT_RGB
    planes: tuple[_Texture | None, _Texture | None, _Texture | None] = (None, None, None)
    external: int = 0
    bottom_up: bool = False
    matrix: NDArray[np.float64] | None = None
    offset: NDArray[np.float64] | None = None
    filled: bool = False


def _check_layout(layout: Any) -> QuiltLayout:
    if not isinstance(layout, QuiltLayout):
        raise InputError(f"expected a QuiltLayout, not {type(layout).__name__}")
    if layout.view_count > 65536:
        raise InputError(f"{layout.view_count} views is more than the 65536 supported")
    return layout


def _check_slot(slot: Any) -> int:
    if slot not in (0, 1) or isinstance(slot, bool):
        raise InputError(f"slot must be 0 or 1, not {slot!r}")
    return int(slot)


class GpuInterlacer:
    """Interlace quilts on the GPU into the bound framebuffer, in a caller's GL 3.3 context.

    Parameters
    ----------
    params
        The panel's render parameters (:func:`lfd.profiles.render.render_parameters`).
    layout
        The quilts' layout (both slots; :meth:`set_layout` changes one).
    filter
        ``"nearest"`` or ``"linear"``.
    tone
        The unit's tone response (``DisplayProfile.colour``), applied last; None: none.
    lut3d
        Optional ``(S, S, S, 3)`` 3D LUT in ``[0, 1]`` indexed ``[r, g, b]``, applied
        before the tone response.
    phase
        ``"split"`` (default, well-conditioned) or ``"direct"`` (the formula in fp32; for
        measuring what fp32 costs).

    Raises
    ------
    BackendUnavailableError
        No current OpenGL context, one older than 3.3, or the shader does not compile.
    ProfileError
        Non-finite or out-of-range render parameters, or more Gen3 cells than 8.
    InputError
        Bad layout, filter, phase mode or LUT.

    Notes
    -----
    The GL context must be current on the calling thread for every method. Uniforms and
    tables are uploaded lazily at the next :meth:`draw` after a change; quilt textures are
    re-created only when a slot's size or format changes.

    Examples
    --------
    In a player's loop (its window's context current)::

        interlacer = GpuInterlacer(params, layout, tone=profile.colour)
        interlacer.upload_yuv(y, u, v, matrix="bt709", range="tv")
        interlacer.draw(window_size)
    """

    def __init__(
        self,
        params: RenderParameters,
        layout: QuiltLayout,
        *,
        filter: Filter = "nearest",
        tone: ToneResponse | None = None,
        lut3d: NDArray[np.floating] | None = None,
        phase: PhaseMode = "split",
    ) -> None:
        self._gl = _import_gl()
        self._params = self._checked_params(params)
        layout = _check_layout(layout)
        self._filter = check_filter(filter)
        self._phase = self._checked_phase(phase)
        self._tone = self._checked_tone(tone)
        self._lut3d = _check_lut3d(lut3d)
        version = _gl_version(self._gl)
        if version < (3, 3):
            raise BackendUnavailableError(
                "gpu", reason=f"OpenGL {version[0]}.{version[1]} context; 3.3 is needed"
            )
        self._slots = [_Slot(layout), _Slot(layout)]
        self._programs: dict[ShaderConfig, int] = {}
        self._locations: dict[tuple[int, str], int] = {}
        self._tables: dict[str, _Texture | None] = dict.fromkeys(
            ("columns", "rows", "tone", "lut3d")
        )
        self._dirty_tables = self._dirty_colour = True
        gl = self._gl
        # Checked before any GL object exists, so a refusal leaks nothing.
        self._max_texture = int(gl.glGetIntegerv(gl.GL_MAX_TEXTURE_SIZE))
        self._check_panel_size(self._params)
        self._vertex_array = int(gl.glGenVertexArrays(1))
        # One sampler object on every unit: nearest, no mipmaps. It overrides each texture's
        # own filter state, so an attached texture with the default mipmap filter and one
        # level (incomplete by itself: texelFetch would read zeros) samples correctly.
        self._sampler = int(gl.glGenSamplers(1))
        for parameter in (gl.GL_TEXTURE_MIN_FILTER, gl.GL_TEXTURE_MAG_FILTER):
            gl.glSamplerParameteri(self._sampler, parameter, gl.GL_NEAREST)
        # Compile the first variant now, so that a driver without GLSL 3.30 fails here.
        try:
            self._program_for(self._config(0.0))
        except BaseException:
            self.release()
            raise

    # -- validation

    @staticmethod
    def _checked_params(params: RenderParameters) -> RenderParameters:
        check_params(params)
        if len(params.cells) > MAX_CELLS and uses_cells(params):
            from lfd.errors import ProfileError

            raise ProfileError(
                f"{len(params.cells)} subpixel cells; the GPU interlacer holds {MAX_CELLS}",
                field="cells",
            )
        return params

    @staticmethod
    def _checked_phase(phase: str) -> PhaseMode:
        if phase not in PHASE_MODES:
            raise InputError(f"unknown phase mode {phase!r} (valid: {', '.join(PHASE_MODES)})")
        return phase  # type: ignore[return-value]

    @staticmethod
    def _checked_tone(tone: Any) -> ToneResponse | None:
        if tone is not None and not isinstance(tone, ToneResponse):
            raise InputError(f"tone must be a ToneResponse or None, not {type(tone).__name__}")
        return tone

    def _check_panel_size(self, params: RenderParameters) -> None:
        if max(params.width, params.height) > self._max_texture:
            raise InputError(
                f"a {params.width}x{params.height} panel is larger than this GPU's "
                f"{self._max_texture} px texture limit"
            )

    def _check_quilt_size(self, width: int, height: int) -> None:
        if max(width, height) > self._max_texture:
            raise InputError(
                f"a {width}x{height} quilt is larger than this GPU's {self._max_texture} px "
                "texture limit"
            )

    # -- properties and hot reload

    @property
    def params(self) -> RenderParameters:
        """The panel's render parameters."""
        return self._params

    @property
    def filter(self) -> Filter:
        """``"nearest"`` or ``"linear"``."""
        return self._filter

    def layout(self, slot: int = 0) -> QuiltLayout:
        """The layout of ``slot``'s quilt."""
        return self._slots[_check_slot(slot)].layout

    def set_params(self, params: RenderParameters) -> None:
        """Use new render parameters from the next draw on (a re-calibrated unit, hot reload)."""
        params = self._checked_params(params)
        self._check_panel_size(params)
        if params != self._params:
            self._params = params
            self._dirty_tables = True

    def set_layout(self, layout: QuiltLayout, slot: int | None = None) -> None:
        """Use a new quilt layout for ``slot`` (both when None) from the next upload on.

        The slot's content is dropped when its layout changes (a quilt must match it).
        """
        layout = _check_layout(layout)
        for index in (0, 1) if slot is None else (_check_slot(slot),):
            if self._slots[index].layout != layout:
                self._slots[index].layout = layout
                self._slots[index].filled = False
                self._dirty_tables = True

    def set_filter(self, filter: Filter) -> None:
        """``"nearest"`` or ``"linear"`` from the next draw on."""
        filter = check_filter(filter)
        self._filter = filter

    def set_colour(
        self, tone: ToneResponse | None = None, lut3d: NDArray[np.floating] | None = None
    ) -> None:
        """Replace the tone response and the 3D LUT (None: none) from the next draw on."""
        self._tone = self._checked_tone(tone)
        self._lut3d = _check_lut3d(lut3d)
        self._dirty_colour = True

    # -- sources

    def upload_rgb(self, quilt: NDArray[np.uint8], slot: int = 0) -> None:
        """Upload an ``(H, W, 3)`` uint8 RGB quilt (row 0 at the top) into ``slot``.

        Raises
        ------
        InputError
            Not an ``(H, W, 3)`` uint8 array matching the slot's layout, or larger than the
            GPU's texture limit.
        """
        index = _check_slot(slot)
        target = self._slots[index]
        check_inputs(quilt, self._params, target.layout)
        if quilt.dtype != np.uint8:
            raise InputError(
                f"the gpu interlacer takes uint8 quilts, not {quilt.dtype} (use method 'fast')"
            )
        self._check_quilt_size(quilt.shape[1], quilt.shape[0])
        gl = self._gl
        # The bytes as an R8 texture 3W wide: a plain copy for the driver (Mesa converts an
        # RGB8 upload texel by texel: ~50 ms for a 3360² quilt against 8 ms), same texels.
        # Quilts wider than a third of the texture limit go in as RGB8.
        as_bytes = 3 * quilt.shape[1] <= self._max_texture
        layout_format = _FORMAT_RGB_BYTES if as_bytes else _FORMAT_RGB
        previous = target.planes[0] if target.format == layout_format else None
        if previous is None:
            for old_plane in target.planes:
                _delete(gl, old_plane)
        if as_bytes:
            rows = quilt.reshape(quilt.shape[0], quilt.shape[1] * 3)
            plane = _upload_2d(gl, previous, rows, gl.GL_R8, gl.GL_RED, gl.GL_UNSIGNED_BYTE)
        else:
            plane = _upload_2d(gl, previous, quilt, gl.GL_RGB8, gl.GL_RGB, gl.GL_UNSIGNED_BYTE)
        target.planes = (plane, None, None)
        target.format, target.external, target.bottom_up = layout_format, 0, False
        target.filled = True

    def upload_yuv(
        self,
        y: NDArray[np.uint8],
        u: NDArray[np.uint8],
        v: NDArray[np.uint8],
        *,
        slot: int = 0,
        matrix: str = "bt709",
        range: str = "tv",
    ) -> None:
        """Upload a quilt as 8-bit Y, U, V planes (converted to RGB in the shader).

        Parameters
        ----------
        y
            ``(H, W)`` uint8, the slot layout's size, row 0 at the top.
        u, v
            ``(ceil(H/2), ceil(W/2))`` (yuv420p) or ``(H, W)`` (yuv444p) uint8.
        slot
            0 or 1.
        matrix, range
            ``"bt709"``/``"bt601"`` and ``"tv"``/``"pc"`` (module docstring formula).

        Raises
        ------
        InputError
            Planes of the wrong shape or dtype, unknown matrix or range.
        """
        index = _check_slot(slot)
        target = self._slots[index]
        y, u, v = (_check_plane(p, n) for p, n in ((y, "Y"), (u, "U"), (v, "V")))
        layout = target.layout
        if y.shape != (layout.height, layout.width):
            raise InputError(
                f"the Y plane is {y.shape[1]}x{y.shape[0]} but the layout says "
                f"{layout.width}x{layout.height}"
            )
        chroma = _chroma_format(y, u, v)
        m, offset = yuv_to_rgb_matrix(matrix, range)
        self._check_quilt_size(y.shape[1], y.shape[0])
        gl = self._gl
        old = target.planes
        if target.format in _RGB_FORMATS and old[0] is not None:
            _delete(gl, old[0])
            old = (None, None, None)
        planes = tuple(
            _upload_2d(gl, previous, plane, gl.GL_R8, gl.GL_RED, gl.GL_UNSIGNED_BYTE)
            for previous, plane in zip(old, (y, u, v), strict=True)
        )
        target.planes = planes  # type: ignore[assignment]
        target.format, target.external, target.bottom_up = chroma, 0, False
        target.matrix, target.offset = m, offset
        target.filled = True

    def attach_texture(self, texture: int, *, slot: int = 0, bottom_up: bool = True) -> None:
        """Sample an RGB(A) texture owned by someone else (a quilt rendered on the GPU).

        Parameters
        ----------
        texture
            A GL texture name of the slot layout's size, any normalised colour format; it
            must stay alive while drawn, and this interlacer never deletes it.
        slot
            0 or 1.
        bottom_up
            Whether texture row 0 is the quilt's **bottom** row, as for a quilt rendered
            into an FBO (GL's convention; default). False for textures uploaded from
            top-row-first arrays.

        Raises
        ------
        InputError
            Not a texture name.
        """
        index = _check_slot(slot)
        if isinstance(texture, bool) or not isinstance(texture, int | np.integer) or texture <= 0:
            raise InputError(f"a texture must be a positive GL texture name, not {texture!r}")
        if not self._gl.glIsTexture(int(texture)):
            raise InputError(f"{texture} is not a GL texture in the current context")
        target = self._slots[index]
        for plane in target.planes:
            _delete(self._gl, plane)
        target.planes = (None, None, None)
        target.format, target.external, target.bottom_up = (
            _FORMAT_RGB,
            int(texture),
            bool(bottom_up),
        )
        target.filled = True

    # -- drawing

    def _config(self, mix: float) -> ShaderConfig:
        draw = 0 if mix == 0.0 else 1 if mix == 1.0 else 2
        # A slot that is not drawn does not choose the variant (no needless compiles).
        used = (draw != 1, draw != 0)
        slots = self._slots
        return ShaderConfig(
            phase_mode=PHASE_MODES.index(self._phase),
            cells=uses_cells(self._params),
            linear=self._filter == "linear",
            draw=draw,
            formats=(slots[0].format * used[0], slots[1].format * used[1]),
            bottom_up=(slots[0].bottom_up and used[0], slots[1].bottom_up and used[1]),
            lut3d=self._lut3d is not None,
            tone=self._tone is not None,
        )

    def _program_for(self, config: ShaderConfig) -> int:
        """The linked program of ``config``, compiled on first use and kept."""
        program = self._programs.get(config)
        if program is None:
            program = self._programs[config] = _link_program(self._gl, config)
        return program

    def _location(self, program: int, name: str) -> int:
        key = (program, name)
        if key not in self._locations:
            self._locations[key] = int(self._gl.glGetUniformLocation(program, name))
        return self._locations[key]

    def _upload_tables(self) -> None:
        """Per-column and per-row tables: phase term, texel column/row of slot 0 and 1."""
        gl, params = self._gl, self._params
        terms = split_phase_terms(params)
        columns = np.zeros((1, params.width, 4), dtype=np.float32)
        rows = np.zeros((1, params.height, 4), dtype=np.float32)
        columns[0, :, 0], rows[0, :, 0] = terms.column, terms.row
        for index, slot in enumerate(self._slots):
            # Integers below 2**24: exact in float32.
            columns[0, :, 1 + index] = texel_columns(params, slot.layout)
            from_bottom = texel_rows_from_bottom(params, slot.layout)
            rows[0, :, 1 + index] = slot.layout.tile_height - 1 - from_bottom
        for name, table in (("columns", columns), ("rows", rows)):
            self._tables[name] = _upload_2d(
                gl, self._tables[name], table, gl.GL_RGBA32F, gl.GL_RGBA, gl.GL_FLOAT
            )

    def _upload_colour(self) -> None:
        gl = self._gl
        if self._tone is not None:
            table = tone_table(self._tone)[None, :, :]
            self._tables["tone"] = _upload_2d(
                gl, self._tables["tone"], table, gl.GL_RGB8, gl.GL_RGB, gl.GL_UNSIGNED_BYTE
            )
        if self._lut3d is not None:
            size = self._lut3d.shape[0]
            # Texel (x, y, z) = (r, g, b): x varies fastest in GL, so the array goes [b, g, r].
            data = np.ascontiguousarray(self._lut3d.transpose(2, 1, 0, 3))
            _delete(gl, self._tables["lut3d"])
            texture = _Texture(
                int(gl.glGenTextures(1)), gl.GL_TEXTURE_3D, (size,) * 3, gl.GL_RGB32F
            )
            gl.glBindTexture(gl.GL_TEXTURE_3D, texture.id)
            _nearest_no_mipmaps(gl, gl.GL_TEXTURE_3D)
            gl.glTexParameteri(gl.GL_TEXTURE_3D, gl.GL_TEXTURE_WRAP_R, gl.GL_CLAMP_TO_EDGE)
            _unpack_tightly(gl)
            gl.glTexImage3D(
                gl.GL_TEXTURE_3D, 0, gl.GL_RGB32F, size, size, size, 0, gl.GL_RGB, gl.GL_FLOAT, data
            )
            self._tables["lut3d"] = texture

    def _set_uniforms(self, program: int, mix: float, origin: tuple[int, int]) -> None:
        """Every uniform of ``program`` (a few dozen calls: cheaper than tracking them)."""
        gl, params = self._gl, self._params

        def where(name: str) -> int:
            return self._location(program, name)

        gl.glUniform2i(where("u_panel_size"), params.width, params.height)
        gl.glUniform2i(where("u_origin"), *origin)
        for name in ("pitch", "tilt", "subp", "center"):
            gl.glUniform1f(where(f"u_{name}"), float(getattr(params, name)))
        gl.glUniform1i(where("u_inv_view"), int(bool(params.inv_view)))
        gl.glUniform3i(where("u_sources"), *output_sources(params))
        terms = split_phase_terms(params) if uses_cells(params) else None
        gl.glUniform1i(where("u_cell_mode"), params.cell_pattern_mode)
        gl.glUniform1i(where("u_cell_count"), len(params.cells))
        if terms is not None:
            cell_phase = np.zeros((MAX_CELLS, 3), dtype=np.float32)
            cell_offset = np.zeros((MAX_CELLS, 3, 2), dtype=np.float32)
            cell_phase[: len(terms.cells)] = terms.cells
            cell_offset[: len(params.cells)] = np.asarray(params.cells).reshape(-1, 3, 2)
            gl.glUniform3fv(where("u_cell_phase"), MAX_CELLS, cell_phase.ravel())
            gl.glUniform3fv(where("u_cell_offset_x"), MAX_CELLS, cell_offset[:, :, 0].ravel())
            gl.glUniform3fv(where("u_cell_offset_y"), MAX_CELLS, cell_offset[:, :, 1].ravel())
        channel = (params.pitch * params.subp * np.arange(3.0)) % 1.0
        gl.glUniform3f(where("u_channel_phase"), *(float(t) for t in channel))
        layouts = [slot.layout for slot in self._slots]
        int32 = np.int32
        gl.glUniform1iv(where("u_view_count"), 2, np.array([g.view_count for g in layouts], int32))
        gl.glUniform1iv(where("u_columns"), 2, np.array([g.columns for g in layouts], int32))
        inverse = np.array([1.0 / g.columns for g in layouts], np.float32)
        gl.glUniform1fv(where("u_inv_columns"), 2, inverse)
        tiles = np.array([(g.tile_width, g.tile_height) for g in layouts], int32)
        gl.glUniform2iv(where("u_tile_size"), 2, tiles.ravel())
        gl.glUniform1iv(where("u_quilt_height"), 2, np.array([g.height for g in layouts], int32))
        luma = np.zeros(2, dtype=np.float32)
        chroma = np.zeros((2, 4), dtype=np.float32)
        offsets = np.zeros((2, 3), dtype=np.float32)
        for index, slot in enumerate(self._slots):
            if slot.matrix is not None and slot.offset is not None:
                m = slot.matrix  # rows R, G, B; columns Y, U, V (R has no U, B no V term)
                luma[index] = m[0, 0]
                chroma[index] = (m[0, 2], m[1, 1], m[1, 2], m[2, 1])
                offsets[index] = slot.offset
        gl.glUniform1fv(where("u_yuv_luma"), 2, luma)
        gl.glUniform4fv(where("u_yuv_chroma"), 2, chroma.ravel())
        gl.glUniform3fv(where("u_yuv_offset"), 2, offsets.ravel())
        gl.glUniform1f(where("u_mix"), mix)
        if self._lut3d is not None:
            gl.glUniform1i(where("u_lut3d_size"), self._lut3d.shape[0])
        for name, unit in _UNITS.items():
            gl.glUniform1i(where(name), unit)

    def _bind_textures(self) -> None:
        gl = self._gl
        bindings: dict[str, tuple[int, _Texture | int | None]] = {
            "u_columns_table": (gl.GL_TEXTURE_2D, self._tables["columns"]),
            "u_rows_table": (gl.GL_TEXTURE_2D, self._tables["rows"]),
            "u_tone": (gl.GL_TEXTURE_2D, self._tables["tone"] if self._tone else None),
            "u_lut3d": (
                gl.GL_TEXTURE_3D,
                self._tables["lut3d"] if self._lut3d is not None else None,
            ),
        }
        for index, slot in enumerate(self._slots):
            for plane_index, plane in enumerate(slot.planes):
                texture: _Texture | int | None = plane
                if plane_index == 0 and slot.external:
                    texture = slot.external
                bindings[f"u_slot{index}_plane{plane_index}"] = (gl.GL_TEXTURE_2D, texture)
        for name, (target, texture) in bindings.items():
            gl.glActiveTexture(gl.GL_TEXTURE0 + _UNITS[name])
            name_id = texture.id if isinstance(texture, _Texture) else int(texture or 0)
            gl.glBindTexture(target, name_id)
            gl.glBindSampler(_UNITS[name], self._sampler)
        gl.glActiveTexture(gl.GL_TEXTURE0)

    def draw(self, target_size: tuple[int, int], *, mix: float = 0.0) -> None:
        """Draw the panel image into the bound draw framebuffer of ``target_size`` pixels.

        Parameters
        ----------
        target_size
            ``(width, height)`` of the bound draw framebuffer, pixels. The panel image is
            centred and unscaled in it (cropped or bordered in black when sizes differ).
        mix
            Crossfade in ``[0, 1]``: 0 shows slot 0, 1 slot 1; in between, the two
            interlaced codes blended per subpixel (module docstring).

        Raises
        ------
        InputError
            ``mix`` outside ``[0, 1]`` or not finite, a bad ``target_size``, or a slot
            that is drawn but has nothing uploaded.
        """
        mix = float(mix)
        if not (math.isfinite(mix) and 0.0 <= mix <= 1.0):
            raise InputError(f"mix must be a number in [0, 1], not {mix!r}")
        target_w, target_h = (int(v) for v in target_size)
        if target_w < 1 or target_h < 1:
            raise InputError(f"target size must be positive, not {target_size!r}")
        for index, needed in ((0, mix < 1.0), (1, mix > 0.0)):
            if needed and not self._slots[index].filled:
                raise InputError(f"slot {index} has no quilt: upload one before drawing")
        gl = self._gl
        program = self._program_for(self._config(mix))
        gl.glUseProgram(program)
        if self._dirty_tables:
            self._upload_tables()
            self._dirty_tables = False
        if self._dirty_colour:
            self._upload_colour()
            self._dirty_colour = False
        self._bind_textures()
        params = self._params
        # Centred and unscaled, as lfd.output.window.centred_copy: the panel's top-left
        # lands at (left, top) of the target (top-left origin), possibly negative (cropped).
        left = (target_w - params.width) // 2
        top = (target_h - params.height) // 2
        bottom = target_h - top - params.height  # GL row of the panel's bottom row
        self._set_uniforms(program, mix, (left, bottom))
        for capability in _STATE_OFF:
            gl.glDisable(getattr(gl, capability))
        if (target_w, target_h) != (params.width, params.height):
            gl.glViewport(0, 0, target_w, target_h)
            gl.glClearColor(0.0, 0.0, 0.0, 1.0)
            gl.glClear(gl.GL_COLOR_BUFFER_BIT)
        gl.glViewport(left, bottom, params.width, params.height)
        gl.glBindVertexArray(self._vertex_array)
        gl.glDrawArrays(gl.GL_TRIANGLES, 0, 3)
        gl.glBindVertexArray(0)
        gl.glUseProgram(0)
        for unit in _UNITS.values():
            gl.glBindSampler(unit, 0)  # the caller's texture units as they were

    def release(self) -> None:
        """Delete the GL objects this interlacer owns (idempotent; the context is current).

        Attached textures belong to their owner and are left alone.
        """
        gl = self._gl
        for slot in getattr(self, "_slots", []):
            for plane in slot.planes:
                _delete(gl, plane)
            slot.planes, slot.filled, slot.external = (None, None, None), False, 0
        for name, table in getattr(self, "_tables", {}).items():
            _delete(gl, table)
            self._tables[name] = None
        if getattr(self, "_sampler", 0):
            gl.glDeleteSamplers(1, [self._sampler])
            self._sampler = 0
        if getattr(self, "_vertex_array", 0):
            gl.glDeleteVertexArrays(1, [self._vertex_array])
            self._vertex_array = 0
        for program in getattr(self, "_programs", {}).values():
            gl.glDeleteProgram(program)
        self._programs = {}
        self._locations = {}


#: Fixed-function stages that could change a value on its way to the framebuffer.
_STATE_OFF = (
    "GL_BLEND",
    "GL_DEPTH_TEST",
    "GL_SCISSOR_TEST",
    "GL_STENCIL_TEST",
    "GL_DITHER",
    "GL_FRAMEBUFFER_SRGB",
    "GL_CULL_FACE",
    "GL_MULTISAMPLE",
)


# --------------------------------------------------------------------------- offscreen method


class _OffscreenContext:
    """A hidden GLFW window with a 3.3 core context, an FBO of the panel size, an interlacer."""

    def __init__(self) -> None:
        if not os.environ.get("DISPLAY"):
            raise BackendUnavailableError(
                "gpu",
                reason="no X display ($DISPLAY is unset) for an OpenGL 3.3 context",
                hint="run under X or Xvfb, or use method 'fast'",
            )
        try:
            import glfw
        except ImportError as error:
            raise BackendUnavailableError(
                "gpu", reason="glfw is not installed", hint="pip install glfw"
            ) from error
        self.glfw = glfw
        self.owns_glfw = not glfw_initialised(glfw)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            initialised = glfw.init()
        if not initialised:
            reason = "; ".join(str(w.message) for w in caught) or "glfwInit failed"
            raise BackendUnavailableError("gpu", reason=f"GLFW cannot start: {reason}")
        glfw.default_window_hints()
        glfw.window_hint(glfw.VISIBLE, False)
        glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
        glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
        glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
        glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            self.window = glfw.create_window(16, 16, "lfd gpu interlacer", None, None)
        if not self.window:
            reason = "; ".join(str(w.message) for w in caught) or "window creation failed"
            self._terminate()
            raise BackendUnavailableError("gpu", reason=f"no OpenGL 3.3 core context: {reason}")
        self.gl = _import_gl()  # made current by each call, not here
        self.interlacer: GpuInterlacer | None = None
        self.offscreen: OffscreenTarget | None = None

    def _terminate(self) -> None:
        if self.owns_glfw:
            self.glfw.terminate()

    def target(self, width: int, height: int) -> OffscreenTarget:
        """The bound offscreen target of ``width × height`` (re-created on a new size)."""
        if self.offscreen is None or self.offscreen.size != (width, height):
            if self.offscreen is not None:
                self.offscreen.release()
                self.offscreen = None
            self.offscreen = OffscreenTarget(width, height)
        self.offscreen.bind()
        return self.offscreen

    def release(self) -> None:
        glfw = self.glfw
        previous = glfw.get_current_context()
        glfw.make_context_current(self.window)
        if self.interlacer is not None:
            self.interlacer.release()
        if self.offscreen is not None:
            self.offscreen.release()
        glfw.make_context_current(None if _same_window(previous, self.window) else previous)
        glfw.destroy_window(self.window)
        self._terminate()


def _same_window(first: Any, second: Any) -> bool:
    # GLFW hands out ctypes pointers; two lookups of one window are distinct Python objects.
    import ctypes

    if not first or not second:
        return False
    return ctypes.addressof(first.contents) == ctypes.addressof(second.contents)


def glfw_initialised(glfw: Any) -> bool:
    """Whether GLFW is initialised already (by a window of lfd.output, say): its timer
    query fails with GLFW_NOT_INITIALIZED otherwise. Whoever did not initialise it must
    not terminate it (that would destroy the other's windows)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            glfw.get_time()
        except Exception:  # glfw raises GLFWError when its error reporting is "raise"
            return False
    return not caught


#: The former private name (conversion.render.gpu_mesh imports it).
_glfw_initialised = glfw_initialised

_context: _OffscreenContext | None = None
_context_lock = threading.Lock()


def release_gpu_context() -> None:
    """Free the offscreen context of :func:`interlace_gpu` (idempotent).

    Call it before the X display it was made on goes away (a test's Xvfb) and before
    terminating GLFW elsewhere. GLFW itself is terminated only when this module started it.
    """
    global _context
    with _context_lock:
        if _context is not None:
            context, _context = _context, None
            context.release()


def interlace_gpu(
    quilt: NDArray[np.uint8],
    params: RenderParameters,
    layout: QuiltLayout,
    *,
    filter: Filter = "nearest",
    out: NDArray[np.uint8] | None = None,
) -> NDArray[np.uint8]:
    """Interlace a quilt on the GPU in a hidden offscreen context and read the image back.

    Parameters
    ----------
    quilt
        ``(layout.height, layout.width, 3)`` uint8 RGB, row 0 at the top; view 0 in the
        bottom-left tile.
    params
        The panel's render parameters.
    layout
        The quilt's layout.
    filter
        ``"nearest"`` or ``"linear"``.
    out
        Optional ``(params.height, params.width, 3)`` C-contiguous uint8 output.

    Returns
    -------
    NDArray[np.uint8]
        The native panel image ``(params.height, params.width, 3)``.

    Raises
    ------
    InputError
        Bad quilt, layout, filter or ``out``; a uint16 quilt (use ``fast``); a quilt or
        panel beyond the GPU's texture size.
    ProfileError
        Non-finite or out-of-range render parameters.
    BackendUnavailableError
        No X display, no GLFW, or no OpenGL 3.3 context (the reason in one line).

    Notes
    -----
    The context (a hidden 16×16 GLFW window; needs ``$DISPLAY``) is made on the first call
    and kept for the process; :func:`release_gpu_context` frees it. Calls are serialised
    by a lock; the context is current on the calling thread only during the call (the
    caller's own current context, if any, is restored), so any thread may call.
    """
    global _context
    check_inputs(quilt, params, layout)
    filter = check_filter(filter)
    if quilt.dtype != np.uint8:
        raise InputError(
            f"the gpu interlacer takes uint8 quilts, not {quilt.dtype} (use method 'fast')"
        )
    result = check_output(out, params, quilt.dtype)
    with _context_lock:
        if _context is not None and not glfw_initialised(_context.glfw):
            _context = None  # someone terminated GLFW: the window went with it
        if _context is None:
            _context = _OffscreenContext()
        context = _context
        # The caller's current context (none, or its own window's) comes back afterwards,
        # so the next call may come from another thread and a player's context is kept.
        previous = context.glfw.get_current_context()
        context.glfw.make_context_current(context.window)
        try:
            if context.interlacer is None:
                context.interlacer = GpuInterlacer(params, layout, filter=filter)
            interlacer = context.interlacer
            interlacer.set_params(params)
            interlacer.set_layout(layout)
            interlacer.set_filter(filter)
            interlacer.upload_rgb(quilt)
            context.target(params.width, params.height)
            interlacer.draw((params.width, params.height))
            read_framebuffer(params.width, params.height, out=result)
            context.gl.glBindFramebuffer(context.gl.GL_FRAMEBUFFER, 0)
        finally:
            context.glfw.make_context_current(previous)
    return result
