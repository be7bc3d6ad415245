"""RGB-D views on the GPU against the CPU converter: quality and time (measures, prints).

::

    python -m bench.rgbd_gpu_bench [--data ../shared/data] [--scenes N] [--repeat R]
                                   [--chart PNG] [--json OUT.json]

Starts a private Xvfb when ``DISPLAY`` is unset (Mesa's llvmpipe then renders; the
figures say which renderer ran).

What it measures
----------------
(a) **Middlebury** 2005/2006 HalfSize (views 0, 2–6 from view 1 + ``disp1``, value/8 px
    per view step) and 2003 Teddy (im0, im1, im3–im8 from im2 + ``disp2``, value/16 px per
    view step, the README's best-fit offsets): PSNR against the real photos, masked as
    :mod:`bench.convert_bench` masks (the border strip the source cannot see left out), of

    - ``gpu mesh``: :class:`conversion.render.gpu_mesh.GpuRgbdRenderer` (defaults: mixed
      edge pixels grown into the foreground in a shader) on the disparity with unknown
      values filled from the background side (what a frame's depth gives);
    - ``gpu mesh, CPU-cleaned depth``: with its growth off, on the disparity the CPU
      converter renders (unknown filled, mixed edge pixels grown on the CPU);
    - ``cpu layered (default)``: the CPU converter (splat + layered fill);
    - ``baseline (nearest + telea)``: the naive forward warp + OpenCV Telea;

    and PSNR of the GPU views against the CPU converter's views (border left out), over
    all pixels and over the pixels both render as surfaces (the renderer agreement).
(b) **Speed**, ms per view, at Middlebury size and for a Looking Glass Portrait quilt
    (48 views of 420×560 from a 1536×2048 RGB-D frame): the GPU renderer (upload + draw
    + ``glFinish``), the CPU splat renderer alone, the CPU converter's render + fill; each
    as a ratio to its floor measured in the same run: for the GPU, llvmpipe drawing the
    same quilt from a texture (one textured triangle over the quilt: the least a GPU
    path that writes every quilt pixel costs); for the CPU, copying the views' bytes
    between pre-faulted buffers.

Floors and methods use the same output size; the median of ``--repeat`` runs is taken.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from bench.convert_bench import DEFAULT_DATA, REPO, _evaluation_masks, _run_method

#: Teddy: best-fit offsets of im0..im8 against disp2 in view steps (the data README).
TEDDY_OFFSETS = (-2.04, -1.00, 0.0, 1.00, 1.96, 3.00, 4.00, 5.00, 6.00)

GPU_METHODS = ("gpu mesh", "gpu mesh, CPU-cleaned depth")
CPU_METHODS = ("layered (default)", "baseline (nearest + telea)")


@contextlib.contextmanager
def _display() -> Iterator[str]:
    """``DISPLAY`` as found, or a private Xvfb for the run (llvmpipe renders there)."""
    if os.environ.get("DISPLAY"):
        yield os.environ["DISPLAY"]
        return
    sys.path.insert(0, str(REPO))
    from tests.xvfb import XvfbServer

    server = XvfbServer(width=64, height=64)
    server.start()
    saved = dict(os.environ)
    os.environ.update(server.env)
    try:
        yield server.display
    finally:
        os.environ.clear()
        os.environ.update(saved)
        server.stop()


def _median_ms(call: Callable[[], Any], repeat: int) -> float:
    call()  # warm: shader compile, texture allocation, numba compile
    times = []
    for _ in range(repeat):
        started = time.perf_counter()
        call()
        times.append(time.perf_counter() - started)
    return 1000.0 * float(np.median(times))


class GpuRun:
    """One renderer per quilt size, reused across scenes (as a player reuses it)."""

    def __init__(self) -> None:
        self._renderers: dict[tuple[int, int, int], Any] = {}

    def renderer(self, count: int, width: int, height: int, grow: int | None = None) -> Any:
        """A renderer for ``count`` views of ``width × height``; ``grow`` None: the default."""
        from conversion.quilt import QuiltLayout
        from conversion.render.gpu_mesh import DEFAULT_GROW, GpuRgbdRenderer

        grow = DEFAULT_GROW if grow is None else grow
        key = (count, width, height, grow)
        if key not in self._renderers:
            columns = math.ceil(math.sqrt(count))
            layout = QuiltLayout.from_tiles(columns, -(-count // columns), width, height)
            self._renderers[key] = GpuRgbdRenderer(layout, grow=grow)
        return self._renderers[key]

    def views(
        self, rgb: np.ndarray, depth: np.ndarray, positions: Any, grow: int | None = None, **kw
    ) -> Any:
        count = len(positions if positions is not None else kw["geometry"].positions)
        renderer = self.renderer(count, rgb.shape[1], rgb.shape[0], grow)
        renderer.render(rgb, depth, positions, **kw)
        return renderer.read_views()

    def ms_per_view(
        self,
        rgb: np.ndarray,
        depth: np.ndarray,
        positions: Any,
        repeat: int,
        grow: int | None = None,
        **kw: Any,
    ) -> float:
        count = len(positions if positions is not None else kw["geometry"].positions)
        renderer = self.renderer(count, rgb.shape[1], rgb.shape[0], grow)

        def draw() -> None:
            renderer.render(rgb, depth, positions, **kw)
            renderer.finish()

        return _median_ms(draw, repeat) / count

    def release(self) -> None:
        for renderer in self._renderers.values():
            renderer.release()
        self._renderers.clear()


def gpu_floor_ms(width: int, height: int, repeat: int) -> float:
    """llvmpipe drawing a ``width × height`` RGBA8 quilt from a texture into an FBO, ms."""
    from importlib import resources

    from OpenGL import GL as gl

    vertex = (resources.files("conversion.render") / "shaders" / "fullscreen.vert").read_text()
    fragment = """#version 330 core
    uniform sampler2D quilt;
    out vec4 colour;
    void main() { colour = texelFetch(quilt, ivec2(gl_FragCoord.xy), 0); }"""
    program = gl.glCreateProgram()
    for source, kind in ((vertex, gl.GL_VERTEX_SHADER), (fragment, gl.GL_FRAGMENT_SHADER)):
        shader = gl.glCreateShader(kind)
        gl.glShaderSource(shader, source)
        gl.glCompileShader(shader)
        gl.glAttachShader(program, shader)
    gl.glLinkProgram(program)
    textures = gl.glGenTextures(2)
    data = np.random.default_rng(0).integers(0, 256, (height, width, 4), dtype=np.uint8)
    for texture in textures:
        gl.glBindTexture(gl.GL_TEXTURE_2D, texture)
        gl.glTexImage2D(
            gl.GL_TEXTURE_2D, 0, gl.GL_RGBA8, width, height, 0, gl.GL_RGBA,
            gl.GL_UNSIGNED_BYTE, data,
        )  # fmt: skip
        for parameter in (gl.GL_TEXTURE_MIN_FILTER, gl.GL_TEXTURE_MAG_FILTER):
            gl.glTexParameteri(gl.GL_TEXTURE_2D, parameter, gl.GL_NEAREST)
    framebuffer = gl.glGenFramebuffers(1)
    gl.glBindFramebuffer(gl.GL_FRAMEBUFFER, framebuffer)
    gl.glFramebufferTexture2D(
        gl.GL_FRAMEBUFFER, gl.GL_COLOR_ATTACHMENT0, gl.GL_TEXTURE_2D, textures[1], 0
    )
    vao = gl.glGenVertexArrays(1)
    gl.glBindVertexArray(vao)
    gl.glViewport(0, 0, width, height)
    gl.glUseProgram(program)
    gl.glActiveTexture(gl.GL_TEXTURE0)
    gl.glBindTexture(gl.GL_TEXTURE_2D, textures[0])

    def blit() -> None:
        gl.glDrawArrays(gl.GL_TRIANGLES, 0, 3)
        gl.glFinish()

    try:
        return _median_ms(blit, repeat)
    finally:
        gl.glBindFramebuffer(gl.GL_FRAMEBUFFER, 0)
        gl.glUseProgram(0)
        gl.glDeleteFramebuffers(1, [framebuffer])
        gl.glDeleteTextures(2, textures)
        gl.glDeleteVertexArrays(1, [vao])
        gl.glDeleteProgram(program)


def copy_floor_ms(shape: tuple[int, ...], repeat: int) -> float:
    """Copying ``shape`` uint8 between pre-faulted buffers, ms (the CPU floor)."""
    source = np.ones(shape, np.uint8)
    target = np.zeros(shape, np.uint8)
    return _median_ms(lambda: np.copyto(target, source), repeat)


def _scenes(data: Path, limit: int | None) -> list[dict[str, Any]]:
    """Source view, disparity per view step (NaN unknown), positions and true views."""
    from conversion.imageio import read_image
    from conversion.inputs import load_depth

    scenes = []
    folder = data / "middlebury_2005_2006_halfsize"
    if folder.is_dir():
        names = sorted(p.name for p in folder.iterdir() if (p / "disp1.png").exists())
        for name in names[:limit]:
            depth = load_depth(folder / name / "disp1.png", "disparity", invalid=0)
            scenes.append(
                {
                    "name": name,
                    "source": read_image(folder / name / "view1.png"),
                    "depth": depth,
                    "scale": 1 / 8,
                    "positions": np.arange(-1.0, 6.0),
                    "truth": np.stack(
                        [read_image(folder / name / f"view{j}.png") for j in range(7)]
                    ),
                    "source_index": 1,
                }
            )
    teddy = data / "middlebury_2003_quarter" / "teddy"
    if teddy.is_dir():
        scenes.append(
            {
                "name": "teddy (2003)",
                "source": read_image(teddy / "im2.png"),
                "depth": load_depth(teddy / "disp2.png", "disparity", invalid=0),
                "scale": 1 / 16,
                "positions": np.array(TEDDY_OFFSETS),
                "truth": np.stack([read_image(teddy / f"im{j}.png") for j in range(9)]),
                "source_index": 2,
            }
        )
    return scenes


def quality(data: Path, limit: int | None, gpu: GpuRun, repeat: int) -> dict[str, Any]:
    """Per-scene PSNR of every method against the photos and GPU against CPU; ms/view."""
    from conversion.depth.cleanup import fill_unknown_depth
    from conversion.metrics import psnr
    from conversion.render import render_views as render

    rows = []
    for scene in _scenes(data, limit):
        source, positions = scene["source"], scene["positions"]
        height, width = source.shape[:2]
        disparity = (scene["depth"].values * scene["scale"]).astype(np.float32)
        border, _ = _evaluation_masks(disparity, positions, height, width)
        options = {"depth_kind": "disparity", "disparity_scale": scene["scale"]}
        views: dict[str, np.ndarray] = {}
        seconds: dict[str, float] = {}
        for method in CPU_METHODS:
            views[method], seconds[method] = _run_method(
                method, source, scene["depth"], positions, options
            )
        from conversion.pipeline import render_views

        cleaned = render_views(source, scene["depth"], positions, **options).disparity
        filled = fill_unknown_depth(disparity)
        # Raw depth: edges grown on the GPU (the default); depth the CPU cleaned: no growth.
        for method, depth, grow in zip(GPU_METHODS, (filled, cleaned), (None, 0), strict=True):
            views[method] = gpu.views(source, depth, positions, grow)
            seconds[method] = gpu.ms_per_view(source, depth, positions, repeat, grow)
            seconds[method] *= len(positions)
            seconds[method] /= 1000.0
        others = [i for i in range(len(positions)) if i != scene["source_index"]]
        splat = render(source, cleaned, positions)
        row: dict[str, Any] = {"scene": scene["name"], "views": len(positions)}
        for method, rendered in views.items():
            row[f"psnr {method}"] = float(
                np.mean([psnr(rendered[i], scene["truth"][i], mask=~border[i]) for i in others])
            )
            row[f"ms/view {method}"] = 1000.0 * seconds[method] / len(positions)
        cpu = views["layered (default)"]
        for method in GPU_METHODS:
            gpu_views = views[method]
            row[f"psnr {method} vs cpu"] = float(
                np.mean([psnr(gpu_views[i], cpu[i], mask=~border[i]) for i in others])
            )
        # Renderer agreement: the GPU's surfaces against the CPU splat's, same depth.
        gpu_holes = gpu.renderer(len(positions), width, height, 0).read_holes()
        surfaces = ~splat.holes & ~gpu_holes
        row["psnr gpu vs cpu, surfaces"] = float(
            np.mean(
                [psnr(views[GPU_METHODS[1]][i], splat.views[i], mask=surfaces[i]) for i in others]
            )
        )
        row["same holes %"] = 100.0 * float(np.mean(gpu_holes == splat.holes))
        row["ms/view cpu splat alone"] = _median_ms(
            functools.partial(render, source, cleaned, positions), repeat
        ) / len(positions)
        row["ms/view gpu floor"] = gpu_floor_ms(width, height * len(positions), repeat) / len(
            positions
        )
        row["ms/view cpu floor"] = copy_floor_ms((len(positions), height, width, 3), repeat) / len(
            positions
        )
        rows.append(row)
        print(f"  {scene['name']}: done", file=sys.stderr)
    return {"scenes": rows}


def portrait(gpu: GpuRun, repeat: int) -> dict[str, float]:
    """48 views of 420×560 from a 1536×2048 RGB-D frame (the Looking Glass Portrait)."""
    import cv2

    from conversion.metrics import psnr
    from conversion.pipeline import convert
    from conversion.render.gpu_mesh import fit_frame, rgbd_geometry
    from conversion.samples import sample_picture

    picture, z = sample_picture(384, 512)
    picture = cv2.resize(picture, (1536, 2048), interpolation=cv2.INTER_LINEAR)
    z = cv2.resize(z.astype(np.float32), (1536, 2048), interpolation=cv2.INTER_NEAREST)
    nearness = 1.0 / z  # an RGB-D frame's depth half: inverse depth, white = near
    codes = np.round(255 * (nearness - nearness.min()) / np.ptp(nearness)).astype(np.uint8)
    geometry = rgbd_geometry("lkg-portrait")
    size = (geometry.tile_width, geometry.tile_height)
    out: dict[str, float] = {}

    def prepare() -> tuple[np.ndarray, np.ndarray]:
        return fit_frame(picture, codes, geometry)

    small, small_codes = prepare()
    out["gpu: fit the frame to the tile on the CPU (fit_frame), ms"] = _median_ms(prepare, repeat)
    out["gpu mesh, ms/view"] = gpu.ms_per_view(small, small_codes, None, repeat, geometry=geometry)
    gpu_views = gpu.views(small, small_codes, None, geometry=geometry)
    count = len(geometry.positions)
    layout = gpu.renderer(count, *size).layout
    out["gpu floor (llvmpipe textured draw of the quilt), ms/view"] = (
        gpu_floor_ms(layout.width, layout.height, repeat) / count
    )
    renders = []
    for _ in range(repeat + 1):
        result = convert(picture, depth=codes, depth_kind="inverse")
        renders.append(result.timings["render"])
    out["cpu converter render + layered fill, ms/view"] = (
        1000.0 * float(np.median(renders[1:])) / count
    )
    from conversion.render import render_views as render

    out["cpu splat alone, ms/view"] = (
        _median_ms(lambda: render(result.picture, result.disparity, result.positions), repeat)
        / count
    )
    out["cpu floor (copy of the views' bytes), ms/view"] = (
        copy_floor_ms((count, size[1], size[0], 3), repeat) / count
    )
    cleaned = gpu.views(result.picture, result.disparity, result.positions, 0)
    height, width = result.picture.shape[:2]
    border, _ = _evaluation_masks(result.disparity, result.positions, height, width)

    def mean_psnr(views: np.ndarray, mask: np.ndarray | None) -> float:
        return float(
            np.mean(
                [
                    psnr(views[i], result.views[i], mask=None if mask is None else mask[i])
                    for i in range(count)
                ]
            )
        )

    for label, views in (("gpu", gpu_views), ("gpu (CPU-cleaned depth)", cleaned)):
        out[f"psnr {label} vs cpu converter views, dB"] = mean_psnr(views, None)
        out[f"psnr {label} vs cpu converter views, border strips left out, dB"] = mean_psnr(
            views, ~border
        )
    splat = render(result.picture, result.disparity, result.positions)
    gpu_holes = gpu.renderer(count, *size, 0).read_holes()
    out["psnr gpu (CPU-cleaned depth) vs cpu, surfaces only, dB"] = mean_psnr(
        cleaned, ~splat.holes & ~gpu_holes
    )
    out["same holes as the cpu splat, %"] = 100.0 * float(np.mean(gpu_holes == splat.holes))
    return out


def chart(result: dict[str, Any], path: Path) -> None:
    """PSNR against ms/view: Middlebury (vs photos) and the Portrait (GPU vs CPU views)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, (left, right) = plt.subplots(1, 2, figsize=(12, 4.6))
    rows = result["quality"]["scenes"]
    styles = {
        "gpu mesh": ("tab:green", "o"),
        "gpu mesh, CPU-cleaned depth": ("tab:olive", "s"),
        "layered (default)": ("tab:blue", "D"),
        "baseline (nearest + telea)": ("tab:red", "^"),
    }
    for method, (colour, marker) in styles.items():
        x = np.mean([r[f"ms/view {method}"] for r in rows])
        y = np.mean([r[f"psnr {method}"] for r in rows])
        left.scatter(x, y, color=colour, marker=marker, s=80, label=method)
    floor = np.mean([r["ms/view gpu floor"] for r in rows])
    left.axvline(floor, color="tab:green", ls=":", label="gpu floor (textured draw)")
    left.axvline(
        np.mean([r["ms/view cpu floor"] for r in rows]), color="tab:blue", ls=":", label="cpu floor"
    )
    left.set_xscale("log")
    left.set_xlabel("time per view, ms (log)")
    left.set_ylabel("PSNR against the real photos, dB")
    left.set_title(f"Middlebury, {len(rows)} scenes (mean)")
    left.legend(fontsize=8)
    left.grid(alpha=0.3)
    speed = result["portrait"]
    bars = [
        (
            "gpu mesh (llvmpipe), "
            f"{speed['psnr gpu vs cpu converter views, border strips left out, dB']:.1f} dB "
            "vs the CPU's views",
            speed["gpu mesh, ms/view"],
            "tab:green",
        ),
        (
            "gpu floor: textured draw of the quilt",
            speed["gpu floor (llvmpipe textured draw of the quilt), ms/view"],
            "lightgreen",
        ),
        (
            "cpu converter: splat + layered fill",
            speed["cpu converter render + layered fill, ms/view"],
            "tab:blue",
        ),
        ("cpu splat alone (holes unfilled)", speed["cpu splat alone, ms/view"], "tab:cyan"),
        (
            "cpu floor: copy of the views",
            speed["cpu floor (copy of the views' bytes), ms/view"],
            "lightblue",
        ),
    ]
    right.barh(range(len(bars)), [b[1] for b in bars], color=[b[2] for b in bars])
    right.set_yticks(range(len(bars)), [b[0] for b in bars], fontsize=8)
    right.invert_yaxis()
    right.set_xscale("log")
    right.set_xlabel("time per view, ms (log)")
    right.set_title("Portrait: 48 views of 420x560 from a 1536x2048 frame", fontsize=10)
    right.grid(alpha=0.3, axis="x")
    figure.tight_layout()
    temporary = path.with_name(f".{path.stem}.tmp{path.suffix}")
    figure.savefig(temporary, dpi=90)
    os.replace(temporary, path)


def _machine() -> str:
    info = Path("/proc/cpuinfo").read_text() if Path("/proc/cpuinfo").exists() else ""
    model = next(
        (ln.split(":", 1)[1].strip() for ln in info.splitlines() if ln.startswith("model name")),
        "?",
    )
    number = next(
        (ln.split(":", 1)[1].strip() for ln in info.splitlines() if ln.startswith("model\t")), "?"
    )
    load = Path("/proc/loadavg").read_text().split()[0] if Path("/proc/loadavg").exists() else "?"
    return f"{model} (model {number}), {os.cpu_count()} CPUs, load average {load}"


def _report(result: dict[str, Any]) -> None:
    """Print the tables of a run."""
    print(f"machine: {result['machine']}; GL renderer: {result['gl_renderer']}; {result['date']}")
    rows = result["quality"]["scenes"]
    methods = (*GPU_METHODS, *CPU_METHODS)
    print(
        "| scene | "
        + " | ".join(f"PSNR {m}" for m in methods)
        + " | GPU vs CPU views | GPU vs CPU surfaces | same holes % |"
    )
    print("| --- " * (len(methods) + 4) + "|")
    for r in [
        *rows,
        {
            "scene": "mean",
            **{k: float(np.mean([x[k] for x in rows])) for k in rows[0] if k != "scene"},
        },
    ]:
        cells = [f"{r[f'psnr {m}']:.2f}" for m in methods]
        print(
            f"| {r['scene']} | "
            + " | ".join(cells)
            + f" | {r['psnr gpu mesh, CPU-cleaned depth vs cpu']:.2f} | {r['psnr gpu vs cpu, surfaces']:.2f} | {r['same holes %']:.2f} |"
        )
    mean = {k: float(np.mean([x[k] for x in rows])) for k in rows[0] if k.startswith("ms/view")}
    print("\nMiddlebury size, ms/view (mean over scenes; ratio to the floor of the same kind):")
    for key, value in mean.items():
        floor = mean["ms/view gpu floor"] if "gpu" in key else mean["ms/view cpu floor"]
        print(f"- {key[8:]}: {value:.2f} ms ({value / floor:.1f}x floor)")
    print("\nPortrait (48 views of 420x560 from a 1536x2048 RGB-D frame):")
    speed = result["portrait"]
    floors = {
        "gpu": speed["gpu floor (llvmpipe textured draw of the quilt), ms/view"],
        "cpu": speed["cpu floor (copy of the views' bytes), ms/view"],
    }
    for key, value in speed.items():
        kind = "gpu" if key.startswith("gpu") else "cpu"
        ratio = f" ({value / floors[kind]:.1f}x floor)" if "ms/view" in key else ""
        print(f"- {key}: {value:.2f}{ratio}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    parser.add_argument("--scenes", type=int, default=None, help="2005/2006 scenes (default all)")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument(
        "--chart", type=Path, default=REPO / "docs" / "rgbd_gpu_quality_vs_time.png"
    )
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--from-json", type=Path, default=None, help="re-print and re-plot a run")
    args = parser.parse_args(argv)
    if args.from_json is not None:
        result = json.loads(args.from_json.read_text())
        _report(result)
        if args.chart:
            chart(result, args.chart)
        return 0
    from conversion.render.gpu_mesh import offscreen_context

    with _display(), offscreen_context():
        from OpenGL import GL

        renderer_name = GL.glGetString(GL.GL_RENDERER).decode()
        gpu = GpuRun()
        try:
            result = {
                "machine": _machine(),
                "gl_renderer": renderer_name,
                "date": time.strftime("%Y-%m-%d"),
                "quality": quality(args.data, args.scenes, gpu, args.repeat),
                "portrait": portrait(gpu, args.repeat),
            }
        finally:
            gpu.release()
    _report(result)
    if args.chart:
        chart(result, args.chart)
        print(f"chart: {args.chart}")
    if args.json:
        temporary = args.json.with_name(f".{args.json.name}.tmp")
        temporary.write_text(json.dumps(result, indent=1))
        os.replace(temporary, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
