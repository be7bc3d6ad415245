"""The GPU interlacer benchmark: speed against accuracy, with llvmpipe's own floors.

::

    python -m bench.interlace_gpu_bench [--repeat N] [--json OUT.json] [--chart PNG]
                                        [--cases portrait,16in-gen3,4k] [--skip-8k]

Starts its own Xvfb (and Mesa's llvmpipe, :mod:`bench.xdisplay`) when ``$DISPLAY`` is unset.

What it measures, per case (the Portrait 1536×2048 with its real calibration LKG-PORT-05935
and an 8×6 3360² quilt; the 16" Gen3 landscape 3840×2160 LKG-J00133 (cell pattern 2) with
a 7×7 quilt; the 15.6" 4K Gen1 3840×2160 with a 5×9 4096² quilt), on the same random quilt:

- ``gpu`` nearest and linear: the best of ``repeat`` frames of upload + draw + glFinish
  (the quilt texture re-uploaded each frame, as a video player does), and of draw +
  glFinish alone (a still quilt);
- ``fast`` (numba) nearest and linear: the best of ``repeat`` calls after a warm-up (plan
  cached);
- floors, in the same process: ``memory`` (``np.copyto`` of the output's bytes between
  two pre-faulted buffers, best of ``repeat``), ``blit`` (llvmpipe's
  ``glBlitFramebuffer`` of an RGBA8 FBO of the panel size into another + glFinish; a
  memory copy inside llvmpipe) and ``copy`` (the plainest shaded pass of the panel size:
  one ``texelFetch`` per pixel + glFinish: what llvmpipe's shading costs at all);
- accuracy against the float64 reference: share of subpixels that differ, max abs error.

And what fp32 costs at the far edge of an 8K panel (7680×4320, the 8K Gen1 template):
the share of subpixels whose view differs from float64 for ``phase="split"`` (default)
and ``phase="direct"`` (the formula in fp32), read back from the GPU with a quilt whose
tiles hold their view number, and the worst phase error of a numpy float32 emulation of
each mode's operations.

Speed figures are ratios to the floors; the CPU model is printed with them.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bench.xdisplay import x_display

REPO = Path(__file__).resolve().parents[1]
DEFAULT_CHART = REPO / "docs" / "interlacer_gpu_speed_accuracy.png"


def cpu_model() -> str:
    """``model name`` and ``model`` of /proc/cpuinfo (the machine's CPU, for every figure)."""
    name, number = platform.processor() or "unknown", "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name" and name in ("unknown", platform.processor()):
                name = value.strip()
            elif key.strip() == "model" and number == "?":
                number = value.strip()
    except OSError:
        pass
    return f"{name} (model {number}), {os.cpu_count()} CPUs"


@dataclass(frozen=True)
class Result:
    """One measured (case, method, filter)."""

    case: str
    width: int
    height: int
    method: str
    filter: str
    ms_per_frame: float
    ms_draw_only: float | None
    memory_floor_ms: float
    blit_floor_ms: float
    shaded_copy_ms: float
    ratio_to_blit: float
    ratio_to_shaded_copy: float
    ratio_to_memory: float
    mismatch_fraction: float
    max_abs_error: int
    load_average: float


def best_ms(function: Callable[[], object], repeat: int) -> float:
    samples = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        samples.append((time.perf_counter() - start) * 1e3)
    return min(samples)


def cases() -> dict[str, tuple[Any, Any]]:
    """name -> (RenderParameters, QuiltLayout), from the shipped templates and real units."""
    from conversion.bench_interlace import CASES
    from conversion.quilt import QuiltLayout
    from lfd.profiles import resolve_profile
    from lfd.profiles.render import render_parameters

    gen3 = render_parameters(resolve_profile("lkg-16-gen3-landscape"))
    return {
        "portrait": (CASES["portrait-8x6"].params, CASES["portrait-8x6"].layout),
        "16in-gen3": (gen3, QuiltLayout(7, 7, 5999, 5999, 16 / 9)),
        "4k": (CASES["4k-5x9"].params, CASES["4k-5x9"].layout),
    }


class GlBench:
    """A hidden GLFW window (3.3 core), FBOs of the panel size, a GpuInterlacer."""

    def __init__(self) -> None:
        import glfw
        from OpenGL import GL

        if not glfw.init():
            raise SystemExit("glfw.init failed")
        glfw.window_hint(glfw.VISIBLE, False)
        glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
        glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
        glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
        glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
        self.glfw, self.gl = glfw, GL
        self.window = glfw.create_window(16, 16, "bench", None, None)
        if not self.window:
            raise SystemExit("no OpenGL 3.3 core context")
        glfw.make_context_current(self.window)
        self.renderer = GL.glGetString(GL.GL_RENDERER).decode()
        self.targets: list[Any] = []

    def framebuffer(self, width: int, height: int) -> int:
        """A new RGBA8 FBO of the given size, cleared (its storage faulted in before timing)."""
        from conversion.interlace.gpu import OffscreenTarget

        gl = self.gl
        target = OffscreenTarget(width, height)
        target.bind()
        gl.glClearColor(0.2, 0.4, 0.6, 1.0)
        gl.glClear(gl.GL_COLOR_BUFFER_BIT)
        self.targets.append(target)
        return target.framebuffer

    def blit_ms(self, width: int, height: int, repeat: int) -> float:
        gl = self.gl
        source, target = self.framebuffer(width, height), self.framebuffer(width, height)

        def blit() -> None:
            gl.glBindFramebuffer(gl.GL_READ_FRAMEBUFFER, source)
            gl.glBindFramebuffer(gl.GL_DRAW_FRAMEBUFFER, target)
            gl.glBlitFramebuffer(
                0, 0, width, height, 0, 0, width, height, gl.GL_COLOR_BUFFER_BIT, gl.GL_NEAREST
            )
            gl.glFinish()

        blit()
        return best_ms(blit, repeat)

    def shaded_copy_ms(self, width: int, height: int, repeat: int) -> float:
        """llvmpipe's cheapest shaded pass of the panel size: one ``texelFetch`` per pixel."""
        from conversion.interlace.gpu import _compile, shader_source

        gl = self.gl
        source = self.targets[-2] if len(self.targets) >= 2 else None
        texture = source.texture if source is not None else 0
        vertex = _compile(gl, gl.GL_VERTEX_SHADER, shader_source("vertex"), "vertex")
        fragment = _compile(gl, gl.GL_FRAGMENT_SHADER, COPY_SHADER, "copy")
        program = gl.glCreateProgram()
        gl.glAttachShader(program, vertex)
        gl.glAttachShader(program, fragment)
        gl.glLinkProgram(program)
        vertex_array = gl.glGenVertexArrays(1)
        target = self.framebuffer(width, height)

        def copy() -> None:
            gl.glBindFramebuffer(gl.GL_FRAMEBUFFER, target)
            gl.glViewport(0, 0, width, height)
            gl.glUseProgram(program)
            gl.glActiveTexture(gl.GL_TEXTURE0)
            gl.glBindTexture(gl.GL_TEXTURE_2D, texture)
            gl.glBindVertexArray(vertex_array)
            gl.glDrawArrays(gl.GL_TRIANGLES, 0, 3)
            gl.glFinish()

        copy()
        elapsed = best_ms(copy, repeat)
        gl.glDeleteProgram(program)
        gl.glDeleteShader(vertex)
        gl.glDeleteShader(fragment)
        gl.glDeleteVertexArrays(1, [vertex_array])
        return elapsed

    def release(self) -> None:
        for target in self.targets:
            target.release()
        self.glfw.destroy_window(self.window)
        self.glfw.terminate()


#: The plainest shaded copy: one texel per pixel (a second floor: what llvmpipe's shading
#: costs at all, since its blit of same-format framebuffers is a memory copy).
COPY_SHADER = """#version 330 core
uniform sampler2D u_source;
layout(location = 0) out vec4 o_color;
void main() {
    o_color = texelFetch(u_source, ivec2(gl_FragCoord.xy), 0);
}
"""


def memory_floor_ms(nbytes: int, repeat: int) -> float:
    source, target = np.ones(nbytes, np.uint8), np.zeros(nbytes, np.uint8)
    np.copyto(target, source)  # pre-fault both
    return best_ms(lambda: np.copyto(target, source), max(repeat, 5))


def errors(image: np.ndarray, reference: np.ndarray) -> tuple[float, int]:
    difference = np.abs(image.astype(np.int16) - reference)
    return float((difference > 0).mean()), int(difference.max())


def result(
    case: str,
    params: Any,
    method: str,
    filter: str,
    ms: float,
    draw_only: float | None,
    floors: dict[str, float],
    image: np.ndarray,
    reference: np.ndarray,
) -> Result:
    """One row: the time, its ratios to the floors, the errors against the reference."""
    mismatch, worst = errors(image, reference)
    return Result(
        case=case,
        width=params.width,
        height=params.height,
        method=method,
        filter=filter,
        ms_per_frame=round(ms, 2),
        ms_draw_only=None if draw_only is None else round(draw_only, 2),
        memory_floor_ms=round(floors["memory"], 3),
        blit_floor_ms=round(floors["blit"], 3),
        shaded_copy_ms=round(floors["shaded"], 3),
        ratio_to_blit=round(ms / floors["blit"], 1),
        ratio_to_shaded_copy=round(ms / floors["shaded"], 1),
        ratio_to_memory=round(ms / floors["memory"], 1),
        mismatch_fraction=mismatch,
        max_abs_error=worst,
        load_average=os.getloadavg()[0],
    )


def run_case(bench: GlBench, name: str, params: Any, layout: Any, repeat: int) -> list[Result]:
    from conversion.interlace.fast import interlace_fast
    from conversion.interlace.gpu import GpuInterlacer, read_framebuffer
    from conversion.interlace.reference import interlace_reference

    gl = bench.gl
    quilt = np.random.default_rng(0).integers(0, 256, (layout.height, layout.width, 3), np.uint8)
    width, height = params.width, params.height
    memory = memory_floor_ms(width * height * 3, repeat)
    blit = bench.blit_ms(width, height, repeat)
    shaded = bench.shaded_copy_ms(width, height, repeat)
    target = bench.framebuffer(width, height)
    results = []
    for filter in ("nearest", "linear"):
        reference = interlace_reference(quilt, params, layout, filter=filter)
        interlacer = GpuInterlacer(params, layout, filter=filter)

        def draw(upload: bool, interlacer: GpuInterlacer = interlacer) -> None:
            if upload:
                interlacer.upload_rgb(quilt)
            gl.glBindFramebuffer(gl.GL_FRAMEBUFFER, target)
            interlacer.draw((width, height))
            gl.glFinish()

        draw(True)  # compiles the variant, allocates textures
        image = read_framebuffer(width, height)
        full = best_ms(lambda: draw(True), repeat)
        draw_only = best_ms(lambda: draw(False), repeat)
        interlacer.release()
        floors = {"memory": memory, "blit": blit, "shaded": shaded}
        results.append(
            result(name, params, "gpu", filter, full, draw_only, floors, image, reference)
        )
        out = np.empty_like(reference)
        interlace_fast(quilt, params, layout, filter=filter, out=out)  # plan + compile
        fast = best_ms(
            lambda f=filter, o=out: interlace_fast(quilt, params, layout, filter=f, out=o), repeat
        )
        results.append(result(name, params, "fast", filter, fast, None, floors, out, reference))
    return results


def far_edge_8k(bench: GlBench) -> list[dict[str, Any]]:
    """What fp32 costs at 7680×4320 (8K Gen1 template): view mismatches and phase error."""
    from conversion.interlace.gpu import GpuInterlacer, read_framebuffer, split_phase_terms
    from conversion.interlace.reference import ROWS_PER_CHUNK, lens_phase, nearest_views
    from conversion.quilt import QuiltLayout, tile_origin
    from lfd.profiles import resolve_profile
    from lfd.profiles.render import render_parameters

    params = render_parameters(resolve_profile("lkg-8k-gen1"))
    layout = QuiltLayout.from_tiles(5, 9, 8, 8)  # 45 views; tiles hold their view number
    quilt = np.zeros((layout.height, layout.width, 3), np.uint8)
    for view in range(layout.view_count):
        top, left = tile_origin(layout, view)
        quilt[top : top + layout.tile_height, left : left + layout.tile_width] = view
    width, height, n = params.width, params.height, layout.view_count
    target = bench.framebuffer(width, height)
    terms = split_phase_terms(params)
    u = (np.arange(width, dtype=np.float32) + np.float32(0.5)) / np.float32(width)
    rows = []
    for mode in ("split", "direct"):
        interlacer = GpuInterlacer(params, layout, phase=mode)  # type: ignore[arg-type]
        interlacer.upload_rgb(quilt)

        def draw(interlacer: GpuInterlacer = interlacer) -> None:
            bench.gl.glBindFramebuffer(bench.gl.GL_FRAMEBUFFER, target)
            interlacer.draw((width, height))
            bench.gl.glFinish()

        draw()
        views = read_framebuffer(width, height)
        draw_ms = best_ms(draw, 2)
        interlacer.release()
        differ, worst_phase = 0, 0.0
        for start in range(0, height, ROWS_PER_CHUNK):
            chunk = slice(start, min(start + ROWS_PER_CHUNK, height))
            phase = lens_phase(params, chunk)  # float64, physical channels; no cells here
            differ += int((views[chunk] != nearest_views(phase, n)).sum())
            y = np.arange(chunk.start, chunk.stop, dtype=np.float32)
            v = np.float32(1) - (y + np.float32(0.5)) / np.float32(height)
            for c in range(3):
                if mode == "split":
                    z = (
                        terms.column.astype(np.float32)[None, :]
                        + terms.row[chunk].astype(np.float32)[:, None]
                        + np.float32(terms.channel[c])
                    )
                else:
                    u_c = u + np.float32(c) * np.float32(params.subp)
                    z = (u_c[None, :] + v[:, None] * np.float32(params.tilt)) * np.float32(
                        params.pitch
                    ) - np.float32(params.center)
                f = z - np.floor(z)
                f = np.float32(1) - f if params.inv_view else f
                error = np.abs(f.astype(np.float64) - phase[:, :, c])
                error = np.minimum(error, 1.0 - error)  # a wrap 0 <-> 1 is no error
                worst_phase = max(worst_phase, float(error.max()))
        rows.append(
            {
                "mode": mode,
                "width": width,
                "height": height,
                "pitch": params.pitch,
                "views": n,
                "mismatch_fraction": differ / views.size,
                "worst_phase_error": worst_phase,
                "worst_error_in_views": worst_phase * n,
                "draw_ms": round(draw_ms, 1),
            }
        )
    return rows


def write_chart(results: list[Result], path: Path, cpu: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(7.5, 4.8))
    markers = {"portrait": "o", "16in-gen3": "s", "4k": "^"}
    colours = {
        ("gpu", "nearest"): "tab:blue",
        ("gpu", "linear"): "tab:cyan",
        ("fast", "nearest"): "tab:red",
        ("fast", "linear"): "tab:orange",
    }
    floor = 1e-7  # exact results on a log axis
    for result in results:
        axis.scatter(
            max(result.mismatch_fraction, floor),
            1e3 / result.ms_per_frame,
            marker=markers.get(result.case, "x"),
            color=colours[(result.method, result.filter)],
            label=f"{result.method} {result.filter}",
        )
        marker = markers.get(result.case, "x")
        axis.scatter(floor, 1e3 / result.blit_floor_ms, marker=marker, color="black")
        axis.scatter(floor, 1e3 / result.shaded_copy_ms, marker=marker, color="grey")
    handles, labels = axis.get_legend_handles_labels()
    unique = dict(zip(labels, handles, strict=True))
    unique["llvmpipe blit (floor)"] = axis.scatter([], [], color="black")
    unique["llvmpipe 1-texel shaded copy"] = axis.scatter([], [], color="grey")
    axis.legend(unique.values(), unique.keys(), fontsize=8, loc="center right")
    axis.set_xscale("log")
    axis.set_yscale("log")
    axis.set_xlabel(f"share of subpixels differing from the float64 reference (exact at {floor:g})")
    axis.set_ylabel("frames per second")
    axis.set_title(
        'Interlacing: llvmpipe shader vs numba; ○ Portrait, □ 16" Gen3, △ 4K\n' + cpu, fontsize=9
    )
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.tmp.png")
    figure.savefig(temporary, dpi=110)
    plt.close(figure)
    temporary.replace(path)
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--json", type=Path, default=None, help="write the results here")
    parser.add_argument("--chart", type=Path, default=DEFAULT_CHART)
    parser.add_argument("--cases", default="portrait,16in-gen3,4k")
    parser.add_argument("--skip-8k", action="store_true")
    args = parser.parse_args(argv)
    cpu = cpu_model()
    with x_display():
        bench = GlBench()
        try:
            print(f"CPU: {cpu}; GL renderer: {bench.renderer}; load {os.getloadavg()[0]:.2f}")
            results: list[Result] = []
            available = cases()
            for name in args.cases.split(","):
                params, layout = available[name]
                results.extend(run_case(bench, name, params, layout, args.repeat))
            edge = [] if args.skip_8k else far_edge_8k(bench)
        finally:
            bench.release()
    header = (
        f"{'case':10} {'method':5} {'filter':8} {'ms/frame':>9} {'draw ms':>8} {'copy ms':>8} "
        f"{'blit ms':>8} {'x blit':>7} {'memory ms':>9} {'x memory':>8} {'differ':>9} {'max':>4}"
    )
    print(header)
    for r in results:
        draw = f"{r.ms_draw_only:8.1f}" if r.ms_draw_only is not None else f"{'-':>8}"
        print(
            f"{r.case:10} {r.method:5} {r.filter:8} {r.ms_per_frame:9.1f} {draw} "
            f"{r.shaded_copy_ms:8.2f} {r.ratio_to_shaded_copy:7.1f} "
            f"{r.blit_floor_ms:8.2f} {r.ratio_to_blit:7.1f} {r.memory_floor_ms:9.3f} "
            f"{r.ratio_to_memory:8.1f} {r.mismatch_fraction:9.2e} {r.max_abs_error:4d}"
        )
    for row in edge:
        print(
            f"8K far edge, phase={row['mode']:6}: {row['mismatch_fraction']:.2e} of subpixels "
            f"on another view than float64; worst phase error {row['worst_phase_error']:.2e} "
            f"({row['worst_error_in_views']:.2e} views); draw {row['draw_ms']:.0f} ms"
        )
    payload = {
        "cpu": cpu,
        "results": [asdict(r) for r in results],
        "far_edge_8k": edge,
        "date": time.strftime("%Y-%m-%d"),
    }
    if args.json is not None:
        temporary = args.json.with_name(f".{args.json.name}.tmp")
        temporary.write_text(json.dumps(payload, indent=2))
        temporary.replace(args.json)
    if results:
        print(f"chart: {write_chart(results, args.chart, cpu)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
