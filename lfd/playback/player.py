"""The frame loop: media items onto a :class:`~lfd.output.window.PanelWindow`, paced, counted.

Per item kind (:mod:`lfd.playback.sources`):

- ``panel``: the frame is the panel image; uploaded and blitted 1:1 (:class:`BlitPass`).
- ``quilt``: interlaced for the panel. ``interlacer="gpu"``: the quilt (RGB, or a video's
  YUV planes, converted in the shader) goes into a texture slot of an
  :class:`~lfd.output.window.InterlacePass` and is interlaced straight into the window.
  ``"cpu"``: :func:`conversion.interlace.fast.interlace_fast` (numba) into a reused buffer,
  then the blit.
- ``rgbd``: each frame is split (colour, depth). On a hardware GPU its views are drawn by
  :class:`conversion.render.gpu_mesh.GpuRgbdRenderer` (the converter's rig and splat rule)
  into a quilt texture attached to a slot; otherwise (``--cpu``, or a software rasteriser
  where the mesh is slower, ``rgbd_renderer="auto"``) the EYE3 converter
  (:func:`conversion.pipeline.convert`, the same views as ``lfd convert``) renders a quilt,
  interlaced as above.

With ``interlacer="auto"`` the GPU is used when the window has OpenGL 3.3 on a hardware
renderer; under a software rasteriser (llvmpipe, softpipe, swrast: the renderer string)
the CPU, which measures faster there for every input kind, with one note saying so
(``"gpu"`` forces the shader). A GPU interlacer that still fails at first use switches the
player to the CPU, with a note.

Timing: a still is presented once and then only redrawn on an expose; the loop sleeps in
the window's event wait (no busy loop). A video is paced by its presentation timestamps
against :func:`time.monotonic`: a frame is shown when its time comes (with vsync, swap
interval 1). A frame already late by more than one frame interval is dropped and counted
only when a newer decoded frame is already waiting (:meth:`MediaSource.take_ready`); else
it is shown at once. So the screen never waits for the decoder because of a drop, and a
source slower than real time plays as fast as it decodes and draws. The decoder thread's
own drops (its queue was full) are counted too. While frames arrive late by more than an
interval, the decoder is told to skip non-reference frames (FFmpeg's ``skip_frame``
``NONREF``: they would be dropped, and now cost no decoding), until a frame arrives before
its time again; the frames that come keep their exact timestamps. A video's YUV planes are
views of the decoder's buffers, so a dropped frame was never copied or converted.

A crossfade (``transition=seconds``) blends the previous item's last panel image into the new
item's first one, ``(1 − m)·A + m·B`` per subpixel (rounded), ``m`` rising linearly over the
transition at :data:`FADE_FPS`: GPU slot to GPU slot in the shader (the interlacer's
``mix``), any other pair on the CPU (a GPU image read back first) and blitted.

Window loss: every loop asks :meth:`PanelWindow.check_monitor` (at most once a second); when
the panel's monitor is unplugged the player raises :class:`~lfd.output.window.WindowLostError`
(an :class:`lfd.errors.DeviceDisconnectedError`). Close that window; a new
:class:`~lfd.output.window.PanelWindow` can be given to a new :class:`Player` later.

Public API
----------
- :class:`Player` ``(window, profile, *, interlacer="auto"|"gpu"|"cpu", filter="nearest",
  tone=True, rgbd_renderer="auto"|"gpu"|"cpu", audio=True, skip_nonref=True,
  fast_decode=False)``: :meth:`Player.play` ``(source, *, seconds=None, frames=None, loop=False,
  stop=None, transition=None) -> ItemResult``; :meth:`Player.capture` ``-> (H, W, 3) uint8``;
  :attr:`Player.stats` (:class:`~lfd.playback.stats.PlaybackStats`); :attr:`Player.notes`;
  :meth:`Player.release`.
- :class:`ItemResult`: ``frames_presented, frames_dropped, stop, error, shown_s, last_pts_s,
  frames_decoded, frames_skipped``.
- :func:`gl_version` ``(version_string) -> (major, minor)``; :data:`STOP_REASONS`.

Example (the kiosk's use)::

    with PanelWindow(monitor, title="lfd play") as window:
        player = Player(window, profile)
        for path in media_items(folder):
            with open_media(path, panel_size=window.monitor.size) as source:
                result = player.play(source, seconds=10, stop=stop_event, transition=0.5)
        player.release()
"""

from __future__ import annotations

import re
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray

from conversion.quilt import QuiltLayout
from lfd.errors import BackendUnavailableError, InputError
from lfd.output.window import BlitPass, InterlacePass, PanelWindow, StopReason
from lfd.playback.sources import MediaFrame, MediaSource
from lfd.playback.stats import PlaybackStats

if TYPE_CHECKING:
    from lfd.profiles.model import DisplayProfile

__all__ = ["STOP_REASONS", "ItemResult", "Player", "gl_version"]

#: Frames per second of a crossfade (a Looking Glass panel refreshes at 60 Hz).
FADE_FPS = 60.0
#: Longest wait for the decoder's next frame before the stream counts as broken, seconds.
STALL_S = 10.0
#: Longest wait for a video's sound to start before its first frame is shown, seconds.
SOUND_START_S = 1.0
#: How long one event wait lasts at most, seconds (bounds the reaction to a stop request).
POLL_S = 0.05
#: Why an item ended.
STOP_REASONS = (
    "end",
    "seconds",
    "frames",
    "stop",
    "key",
    "close",
    "SIGINT",
    "SIGTERM",
    "error",
)
#: Smallest OpenGL version the GPU interlacer runs on.
GPU_GL_VERSION = (3, 3)

Interlacer = Literal["auto", "gpu", "cpu"]


def gl_version(version: str) -> tuple[int, int]:
    """``(major, minor)`` from a ``GL_VERSION`` string (``"4.5 (Core Profile) Mesa 24.2"``).

    ``OpenGL ES 3.0 ...`` reads as ``(3, 3)``: GLES 3.0 has what the interlacer needs.
    Unparsable strings give ``(0, 0)``.
    """
    if version.startswith("OpenGL ES"):
        match = re.search(r"(\d+)\.(\d+)", version)
        return (3, 3) if match and int(match[1]) >= 3 else (0, 0)
    match = re.match(r"\s*(\d+)\.(\d+)", version)
    return (int(match[1]), int(match[2])) if match else (0, 0)


@dataclass(frozen=True, slots=True)
class ItemResult:
    """How one :meth:`Player.play` went.

    Attributes
    ----------
    frames_presented, frames_dropped : int
        This item's counts (the totals are in :attr:`Player.stats`).
    stop : str
        One of :data:`STOP_REASONS`.
    error : str | None
        Why the stream broke mid-way (one line), else None.
    shown_s : float
        Seconds from the first presentation to the end.
    last_pts_s : float | None
        Timestamp of the last frame presented (videos), seconds.
    frames_decoded, frames_skipped : int
        A video's frames the decoder delivered, and those it skipped (non-reference frames
        while behind; :class:`~lfd.playback.stats.PlaybackStats`); 0 for a still.
    """

    frames_presented: int
    frames_dropped: int
    stop: str
    error: str | None = None
    shown_s: float = 0.0
    last_pts_s: float | None = None
    frames_decoded: int = 0
    frames_skipped: int = 0


_WINDOW_STOPS = {
    StopReason.KEY: "key",
    StopReason.CLOSE: "close",
    StopReason.SIGINT: "SIGINT",
    StopReason.SIGTERM: "SIGTERM",
}


class Player:
    """Plays media items on a panel window, one after another.

    Parameters
    ----------
    window
        An open :class:`~lfd.output.window.PanelWindow` on the panel's monitor (the caller
        owns it and closes it).
    profile
        The panel's :class:`~lfd.profiles.model.DisplayProfile` (render parameters, quilt
        preset and view cone for RGB-D, tone response).
    interlacer
        ``"gpu"`` (the shader; :class:`~lfd.errors.BackendUnavailableError` when the
        context is older than OpenGL 3.3 or the GPU interlacer is missing), ``"cpu"`` (numba),
        or ``"auto"``: the GPU on a hardware renderer with OpenGL 3.3, else the CPU with one
        line in :attr:`notes` (under a software rasteriser the CPU path is the faster one).
    filter
        ``"nearest"`` or ``"linear"`` (see :mod:`conversion.interlace`).
    tone
        Pre-compensate the unit's measured tone response (``profile.colour``) when it has one.
    rgbd_renderer
        With the GPU interlacer, RGB-D views come from the GPU mesh renderer (``"gpu"``,
        :mod:`conversion.render.gpu_mesh`: the converter's splat rule and rig, background
        stretched into holes) or the CPU converter (``"cpu"``: inpainted, seconds per
        Portrait frame on 2 cores). ``"auto"``: the mesh on a hardware GPU, the CPU converter
        under a software rasteriser (llvmpipe), where it is faster. The CPU interlacer always
        uses the CPU converter.
    audio
        Play a video's sound when it has one (:mod:`lfd.playback.audio`); its frames are
        then shown by the sound's clock (what the DAC plays now), so pictures follow the
        sound. Without ``sounddevice``, PortAudio or a sound device: one line in
        :attr:`notes` and silent playback paced by :func:`time.monotonic`.
    skip_nonref
        While the player is behind (frames arrive late by more than a frame interval),
        the decoder skips the frames no other frame refers to
        (:meth:`MediaSource.skip_nonref`), which would be dropped; once a frame waits for
        its time again, every frame is decoded. False decodes every frame always.
    fast_decode
        Decode videos without the deblocking filter (FFmpeg ``skip_loop_filter=all``):
        less decoding per frame, blocking artefacts in the picture (docs/playback.md:
        measured gain and PSNR cost).

    Raises
    ------
    BackendUnavailableError
        ``interlacer="gpu"`` where it cannot run.
    InputError
        Unknown interlacer or filter name.
    """

    def __init__(
        self,
        window: PanelWindow,
        profile: DisplayProfile,
        *,
        interlacer: Interlacer = "auto",
        filter: str = "nearest",
        tone: bool = True,
        rgbd_renderer: Literal["auto", "gpu", "cpu"] = "auto",
        audio: bool = True,
        skip_nonref: bool = True,
        fast_decode: bool = False,
    ) -> None:
        from conversion.interlace import FILTERS
        from lfd.profiles import render_parameters

        if interlacer not in ("auto", "gpu", "cpu"):
            raise InputError(f"interlacer must be auto, gpu or cpu, not {interlacer!r}")
        if rgbd_renderer not in ("auto", "gpu", "cpu"):
            raise InputError(f"rgbd_renderer must be auto, gpu or cpu, not {rgbd_renderer!r}")
        info = window.gl_info
        if rgbd_renderer == "auto":
            # Measured (bench/play_bench.py): under llvmpipe the mesh of a Portrait's 48
            # views (135 M vertices) draws ~7x slower than the CPU converter renders.
            rgbd_renderer = "cpu" if info is None or info.is_software else "gpu"
        #: Who renders RGB-D views with the GPU interlacer: the GPU mesh or the CPU converter.
        self.rgbd_renderer = rgbd_renderer
        if filter not in FILTERS:
            raise InputError(f"unknown filter {filter!r} (valid: {', '.join(FILTERS)})")
        self.window = window
        self.profile = profile
        self.params = render_parameters(profile)
        self.filter = filter
        self.tone = profile.colour if tone else None
        #: One-line remarks for the user (the CPU fallback, audio skipped, ...).
        self.notes: list[str] = []
        self._wanted = interlacer
        self.interlacer = self._choose_interlacer(interlacer)
        self._on_tick: Callable[[], None] | None = None
        self.stats = PlaybackStats(
            interlacer=self.interlacer, renderer=info.renderer if info else ""
        )
        self._blit = BlitPass()
        self._gpu_pass = InterlacePass(self.params, filter=self.filter, tone=self.tone)
        self._rgbd_renderers: dict[int, Any] = {}
        self._rgbd_geometry: Any = None
        #: The GPU slot shown now (the other one receives the next item of a crossfade).
        self._slot = 0
        #: What drew the frame on screen: "blit" (a panel image) or "gpu" (a slot).
        self._showing = "blit"
        #: The CPU path's two RGBX panel buffers, and a C-contiguous RGB one for the
        #: registry's interlacers.
        self._panel_buffers: list[NDArray[np.uint8]] = [np.empty((0, 0, 4), np.uint8)] * 2
        self._rgb_scratch: NDArray[np.uint8] = np.empty((0, 0, 3), np.uint8)
        self._last_panel: NDArray[np.uint8] | None = None
        self._shown_anything = False
        #: Play a video's sound (:mod:`lfd.playback.audio`) and pace its frames by it.
        self.audio = audio
        #: Let the decoder skip non-reference frames while the player is behind.
        self.skip_nonref = skip_nonref
        #: Decode videos without the deblocking filter (``--fast-decode``).
        self.fast_decode = fast_decode
        self._audio_noted = False
        #: The sound of the item playing now (None: silent, paced by the monotonic clock).
        self._sound: Any = None

    # -- setup

    def _choose_interlacer(self, wanted: Interlacer) -> str:
        if wanted == "cpu":
            return "cpu"
        info = self.window.gl_info
        version = gl_version(info.version) if info else (0, 0)
        problem = None
        if version < GPU_GL_VERSION:
            got = f"{version[0]}.{version[1]}" if version != (0, 0) else "unknown"
            problem = f"no OpenGL 3.3 context (the window has OpenGL {got})"
        else:
            try:
                import conversion.interlace.gpu  # noqa: F401
            except ImportError as error:
                problem = f"the GPU interlacer cannot be imported ({error})"
        if problem is None and (wanted == "gpu" or not info.is_software):  # type: ignore[union-attr]
            return "gpu"
        if problem is None:
            # Measured under llvmpipe (docs/benchmarks.md, Playback and GPU interlacer): the
            # shader runs on the same CPU cores and loses for every kind of input, a still
            # quilt (2.6x slower draw), a quilt video (its YUV shader draw is slower than
            # decoding and interlacing the planes with numba) and RGB-D (its views come from
            # the CPU converter there anyway, then one interlace like a still's).
            self.notes.append(
                f"software OpenGL ({info.renderer.split(' (')[0]}): interlacing on the CPU "  # type: ignore[union-attr]
                "(numba), faster there than the shader for stills, quilt videos and RGB-D "
                "(--gpu forces the shader)"
            )
            return "cpu"
        if wanted == "gpu":
            raise BackendUnavailableError("gpu-interlacer", reason=problem, hint="use --cpu")
        self.notes.append(f"{problem}: interlacing on the CPU (numba) instead")
        return "cpu"

    # -- frame preparation

    def _rgbd_quilt(self, source: MediaSource, rgb: NDArray[np.uint8]) -> tuple[Any, Any]:
        from conversion.inputs import split_rgbd
        from conversion.pipeline import convert

        colour, depth = split_rgbd(
            rgb,
            depth_side=source.rgbd_side or "right",  # type: ignore[arg-type]
            near=source.rgbd_near,  # type: ignore[arg-type]
        )
        conversion = convert(colour, profile=self.profile, depth=depth, tone=False)
        return conversion.quilt, conversion.layout

    def _gpu_rgbd(self, source: MediaSource, rgb: NDArray[np.uint8], slot: int) -> None:
        """Render an RGB-D frame's views on the GPU into a quilt texture; attach it to ``slot``.

        The frame is split (depth = the grey half's green channel, inverted when black is
        near) and brought to the profile's tile size exactly as the converter does it
        (:func:`conversion.render.gpu_mesh.fit_frame`: the ``cover`` crop, the area filter
        for colour, the nearest surface of each footprint for depth), then
        :class:`conversion.render.gpu_mesh.GpuRgbdRenderer` draws the converter's camera rig
        (:func:`conversion.render.gpu_mesh.rgbd_geometry`).
        """
        from conversion.render.gpu_mesh import GpuRgbdRenderer, fit_frame, rgbd_geometry

        if self._rgbd_geometry is None:
            self._rgbd_geometry = rgbd_geometry(self.profile)
        geometry = self._rgbd_geometry
        preset = self.profile.viewing.quilt
        layout = QuiltLayout.from_tiles(
            preset.columns, preset.rows, geometry.tile_width, geometry.tile_height, preset.aspect
        )
        colour, codes = _split_rgbd_codes(rgb, source.rgbd_side or "right", source.rgbd_near)
        colour, codes = fit_frame(colour, codes, geometry)
        renderer = self._rgbd_renderers.get(slot)
        if renderer is None or renderer.layout != layout:
            if renderer is not None:
                renderer.release()
            renderer = self._rgbd_renderers[slot] = GpuRgbdRenderer(layout)
        renderer.render(
            np.ascontiguousarray(colour), np.ascontiguousarray(codes), geometry=geometry
        )
        self._gpu_pass.attach(renderer.quilt_texture, layout, slot, bottom_up=renderer.bottom_up)

    def _cpu_panel(
        self, quilt: NDArray[np.uint8] | None, layout: Any, video: Any = None
    ) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
        """``(panel, upload)``: the panel image of an RGB quilt, or of a video frame's YUV
        planes (``video``, nearest: :func:`conversion.interlace.fast_yuv.interlace_yuv_fast`,
        which converts only the texels shown), ``(H, W, 3)``; and the ``(H, W, 4)`` RGBX
        buffer it lies in, which the window uploads as a plain copy (an RGB upload is
        converted texel by texel by Mesa: 38-78 ms against 1.9 ms under load).
        """
        from conversion.interlace import interlace

        # Two buffers in turn: the one on screen (the crossfade's start) is never overwritten.
        shape = (self.params.height, self.params.width, 4)
        if self._panel_buffers[0].shape != shape:
            self._panel_buffers = [np.full(shape, 255, np.uint8) for _ in range(2)]
        first, second = self._panel_buffers
        shown = self._last_panel
        buffer = second if shown is not None and np.may_share_memory(shown, first) else first
        panel = buffer[:, :, :3]
        if quilt is None:
            from conversion.interlace.fast_yuv import interlace_yuv_fast

            interlace_yuv_fast(
                *video.planes,
                self.params,
                layout,
                matrix=video.matrix,
                range="pc" if video.full_range else "tv",
                out=panel,
            )
        else:  # the registry's interlacers write C-contiguous (H, W, 3) images
            if self._rgb_scratch.shape != (*shape[:2], 3):
                self._rgb_scratch = np.empty((*shape[:2], 3), np.uint8)
            panel[...] = interlace(
                quilt, self.params, layout, filter=self.filter, out=self._rgb_scratch
            )
        if self.tone is not None:
            from conversion.tone import apply_tone_response

            panel[...] = apply_tone_response(panel, self.tone)
        return panel, buffer

    def _prepare(
        self, source: MediaSource, frame: MediaFrame, *, other_slot: bool = False
    ) -> _Prepared:
        """Everything up to the draw: interlace on the CPU, or upload into a GPU slot.

        ``other_slot``: upload into the slot not shown now (the GPU crossfade's target).
        """
        rgb = frame.rgb
        if source.kind == "panel":
            image = _rgb_of(frame)
            return _Prepared(lambda: self._present_image(image), image)
        slot = 1 - self._slot if other_slot else self._slot
        if self.interlacer == "gpu":
            try:
                return self._prepare_gpu(source, frame, slot)
            except BackendUnavailableError as error:
                if self._wanted != "auto":
                    raise
                # The context claimed 3.3 but the shader cannot run: the CPU from now on.
                self.interlacer = self.stats.interlacer = "cpu"
                self.notes.append(f"the GPU interlacer failed ({error}): interlacing on the CPU")
        planes = getattr(frame.video, "planes", None)
        if source.kind == "rgbd":
            quilt, layout = self._rgbd_quilt(source, _rgb_of(frame))
        elif rgb is None and planes is not None and self.filter == "nearest":
            quilt, layout = None, source.layout
        else:
            quilt, layout = (_rgb_of(frame) if rgb is None else rgb), source.layout
        panel, upload = self._cpu_panel(quilt, layout, frame.video)
        return _Prepared(lambda: self._present_image(panel, upload), panel)

    def _prepare_gpu(self, source: MediaSource, frame: MediaFrame, slot: int) -> _Prepared:
        """Upload (or render, for RGB-D on a hardware GPU) into ``slot`` of the GPU pass."""
        self.window.make_current()
        if source.kind == "rgbd" and self.rgbd_renderer == "gpu":
            self._gpu_rgbd(source, _rgb_of(frame), slot)
            return _Prepared(lambda: self._present_slot(slot), None, slot)
        if source.kind == "rgbd":
            quilt, layout = self._rgbd_quilt(source, _rgb_of(frame))
            planes = None
        else:
            quilt, layout = frame.rgb, source.layout
            planes = frame.video if quilt is None else None
        if planes is not None:
            self._gpu_pass.upload_planes(planes, layout, slot)
        else:
            self._gpu_pass.upload(np.ascontiguousarray(quilt), layout, slot)
        return _Prepared(lambda: self._present_slot(slot), None, slot)

    def _present_image(
        self, image: NDArray[np.uint8], upload: NDArray[np.uint8] | None = None
    ) -> None:
        """Show a panel image (``upload``: the RGBX buffer holding it, the fast upload)."""
        self.window.set_pass(self._blit)
        self.window.present(image if upload is None else upload)
        self._last_panel, self._showing = image, "blit"

    def _present_slot(self, slot: int, mix: float | None = None) -> None:
        self.window.set_pass(self._gpu_pass)
        self._gpu_pass.mix = float(slot) if mix is None else mix
        self.window.present_pass()
        self._slot, self._last_panel, self._showing = slot, None, "gpu"

    def _current_panel(self) -> NDArray[np.uint8] | None:
        """The panel image on screen now, as an array (read back when the GPU drew it)."""
        if not self._shown_anything:
            return None
        if self._last_panel is not None:
            return self._last_panel.copy()
        return self.window.capture()

    def _crossfade(
        self, prepared: _Prepared, seconds: float, stop: threading.Event | None
    ) -> str | None:
        """Blend what is shown into the prepared frame over ``seconds``; a stop reason or None.

        GPU slot to GPU slot: the interlacer's ``mix`` (both interlaced, blended per
        subpixel in the shader). Otherwise both panel images as arrays (the GPU one read
        back), blended here and blitted.
        """
        start = self._last_fade = time.monotonic()
        if prepared.slot is not None and self._showing == "gpu" and prepared.slot != self._slot:
            source_slot = self._slot
            while (mix := min(1.0, (time.monotonic() - start) / seconds)) < 1.0:
                weight = mix if prepared.slot == 1 else 1.0 - mix
                self._present_slot(source_slot, mix=weight)
                self.stats.presented()
                if (reason := self._fade_tick(stop)) is not None:
                    return reason
            return None
        before = self._current_panel()
        after = prepared.panel
        if after is None:  # drawn by the GPU pass: render it off screen and read it
            assert prepared.slot is not None
            self.window.set_pass(self._gpu_pass)
            self._gpu_pass.mix = float(prepared.slot)
            after = self.window.capture(swap=False, from_pass=True)
        if before is None or after.shape != before.shape:
            return None
        a, b = before.astype(np.float32), after.astype(np.float32)
        while (mix := min(1.0, (time.monotonic() - start) / seconds)) < 1.0:
            self._present_image(np.clip(a + (b - a) * mix + 0.5, 0, 255).astype(np.uint8))
            self.stats.presented()
            if (reason := self._fade_tick(stop)) is not None:
                return reason
        return None

    def _fade_tick(self, stop: threading.Event | None) -> str | None:
        """Wait for the next crossfade frame (:data:`FADE_FPS`; vsync may already have
        waited) while handling events; a stop reason or None."""
        due = self._last_fade + 1.0 / FADE_FPS
        self._last_fade = max(due, time.monotonic())
        return self._stop_reason(stop, max(0.0, due - time.monotonic()))

    # -- the loop

    def _stop_reason(self, stop: threading.Event | None, wait_s: float) -> str | None:
        if self._on_tick is not None:
            self._on_tick()
        self.window.check_monitor()
        reason = self.window.poll(wait_s)
        if reason is not None:
            return _WINDOW_STOPS[reason]
        if stop is not None and stop.is_set():
            return "stop"
        return None

    def play(
        self,
        source: MediaSource,
        *,
        seconds: float | None = None,
        frames: int | None = None,
        loop: bool = False,
        stop: threading.Event | None = None,
        transition: float | None = None,
        on_tick: Callable[[], None] | None = None,
    ) -> ItemResult:
        """Show one media item until it ends, a limit is reached or a stop is asked for.

        Parameters
        ----------
        source
            An opened item (:func:`lfd.playback.sources.open_media`).
        seconds
            Stop after this long (from the first presentation). A still with no limit stays
            until a key, a window close, a signal or ``stop``.
        frames
            Stop after presenting this many frames (a still is presented that many times).
        loop
            Restart a video at its end (until ``seconds``, ``frames`` or a stop).
        stop
            Set from another thread to end the item (the kiosk's next/quit).
        transition
            Crossfade from the previous item over this many seconds (None or 0: a cut).
        on_tick
            Called on every iteration of the frame loop (each frame of a video, each event
            wait of a still, at most :data:`POLL_S` apart), in this thread, before the stop
            checks: a kiosk feeds its watchdog here, so a hung loop stops feeding it. An
            exception it raises ends the item and propagates.

        Returns
        -------
        ItemResult

        Raises
        ------
        WindowLostError
            The panel's monitor went away.
        InputError
            A frame cannot be used (an RGB-D frame too small to split, a quilt of another
            size than the first frame).
        """
        if frames is not None and frames < 1:
            raise InputError(f"frames must be at least 1, not {frames}")
        if source.is_video and source.decoder:
            self.stats.decoder = source.decoder
        self.stats.start_item()
        self._on_tick = on_tick
        self._item_error: str | None = None
        presented_before, dropped_before = self.stats.frames_presented, self.stats.frames_dropped
        decoded_before, skipped_before = self.stats.frames_decoded, self.stats.frames_skipped
        with self.window.signals_caught():
            if source.is_video:
                stop_reason, last_pts, shown_from = self._play_video(
                    source, seconds, frames, loop, stop, transition
                )
            else:
                stop_reason, shown_from = self._play_still(
                    source, seconds, frames, stop, transition
                )
                last_pts = None
        self.window.clear_stop()
        error = self._item_error or (source.error if source.is_video else None)
        if source.is_video:
            reader_drops = source.frames_dropped
            self.stats.dropped(reader_drops)
            self.stats.decoder = source.decoder
            self.stats.frames_decoded += source.frames_decoded
            self.stats.frames_skipped += source.frames_skipped
        if error is not None:
            stop_reason = "error"
        self.stats.last_pts_s = last_pts
        return ItemResult(
            frames_presented=self.stats.frames_presented - presented_before,
            frames_dropped=self.stats.frames_dropped - dropped_before,
            stop=stop_reason,
            error=error,
            shown_s=0.0 if shown_from is None else time.monotonic() - shown_from,
            last_pts_s=last_pts,
            frames_decoded=self.stats.frames_decoded - decoded_before,
            frames_skipped=self.stats.frames_skipped - skipped_before,
        )

    def _begin(
        self, prepared: _Prepared, transition: float | None, stop: threading.Event | None
    ) -> str | None:
        """Show an item's first frame, crossfading when asked; a stop reason or None."""
        if transition and self._shown_anything:
            reason = self._crossfade(prepared, transition, stop)
            if reason is not None:
                return reason
        prepared.draw()
        self._shown_anything = True
        self.stats.presented()
        return None

    def _fades_on_gpu(self, transition: float | None) -> bool:
        return bool(transition) and self._shown_anything and self._showing == "gpu"

    def _play_still(
        self,
        source: MediaSource,
        seconds: float | None,
        frames: int | None,
        stop: threading.Event | None,
        transition: float | None,
    ) -> tuple[str, float | None]:
        frame = next(iter(source.frames()))
        assert frame is not None
        prepared = self._prepare(source, frame, other_slot=self._fades_on_gpu(transition))
        reason = self._begin(prepared, transition, stop)
        shown_from = time.monotonic()
        if reason is not None:
            return reason, shown_from
        if frames is not None:
            for _ in range(frames - 1):
                prepared.draw()
                self.stats.presented()
                if (reason := self._stop_reason(stop, 0.0)) is not None:
                    return reason, shown_from
            return "frames", shown_from
        deadline = None if seconds is None else shown_from + seconds
        while True:
            remaining = None if deadline is None else deadline - time.monotonic()
            if remaining is not None and remaining <= 0:
                return "seconds", shown_from
            wait = POLL_S if remaining is None else max(0.0, min(POLL_S, remaining))
            if (reason := self._stop_reason(stop, wait)) is not None:
                return reason, shown_from

    def _play_video(
        self,
        source: MediaSource,
        seconds: float | None,
        frames: int | None,
        loop: bool,
        stop: threading.Event | None,
        transition: float | None,
    ) -> tuple[str, float | None, float | None]:
        interval = 1.0 / source.frame_rate if source.frame_rate else 1.0 / 30.0
        # YUV planes, not RGB, for a quilt: the shader converts them, and so does the CPU
        # path on nearest while interlacing (converting the whole quilt to RGB in the
        # decoder cost 2.8x the decoding itself at Portrait size: docs/benchmarks.md).
        wants_planes = (
            source.kind == "quilt"
            and source.planes_upright
            and (self.interlacer == "gpu" or self.filter == "nearest")
        )
        origin: float | None = None  # monotonic time of pts 0
        shown_from: float | None = None
        # The stall clock starts with the first wait for a frame, not here: opening the
        # reader (probing every hardware decoder, FFmpeg's stream probe) took 20 s under
        # heavy load (py-spy: ThreadedVideoReader._choose_hwaccel) and is not a stall.
        last_shown: float | None = None
        pts_offset, previous_pts = 0.0, -1.0
        last_pts: float | None = None
        count = 0
        frames_iter = source.frames(
            output="planes" if wants_planes else "rgb", loop=loop, fast_decode=self.fast_decode
        )
        behind = False  # whether the decoder is told to skip non-reference frames
        sound = self._start_sound(source, loop)
        try:
            for frame in frames_iter:
                if frame is None:  # the decoder is late: keep the window alive meanwhile
                    last_shown = time.monotonic() if last_shown is None else last_shown
                    if time.monotonic() - last_shown > STALL_S:
                        self._item_error = (
                            f"no frame decoded for {STALL_S:g} s (the decoder stalled)"
                        )
                        return "error", last_pts, shown_from
                    waited = 0.0 if shown_from is None else time.monotonic() - shown_from
                    if seconds is not None and waited >= seconds:
                        return "seconds", last_pts, shown_from
                    if (reason := self._stop_reason(stop, 0.0)) is not None:
                        return reason, last_pts, shown_from
                    continue
                pts, pts_offset, previous_pts = _timeline(frame, pts_offset, previous_pts, interval)
                if sound is not None and origin is not None:
                    origin = self._follow_sound(sound, origin)
                if self.skip_nonref and origin is not None:
                    # Behind (a frame arrives late by more than an interval: it or the next
                    # ones are dropped): the decoder skips the frames no other frame refers
                    # to. Caught up (a frame arrives before its time): it decodes all again.
                    lateness = time.monotonic() - (origin + pts)
                    if lateness > interval and not behind:
                        behind = True
                        source.skip_nonref(True)
                    elif lateness < 0 and behind:
                        behind = False
                        source.skip_nonref(False)
                # A frame late by more than an interval is dropped only for a newer one that
                # is already decoded, never to wait for the decoder: dropping every late frame
                # for up to 0.25 s after each shown one (session 3) held a video that fell
                # behind at 3 fps (measured: docs/benchmarks.md, Playback).
                while origin is not None and time.monotonic() - (origin + pts) > interval:
                    newer = source.take_ready()
                    if newer is None:
                        break
                    self.stats.dropped()
                    frame = newer
                    pts, pts_offset, previous_pts = _timeline(
                        frame, pts_offset, previous_pts, interval
                    )
                first = origin is None
                prepared = self._prepare(
                    source, frame, other_slot=first and self._fades_on_gpu(transition)
                )
                if origin is None:
                    if (reason := self._begin(prepared, transition, stop)) is not None:
                        return reason, pts, time.monotonic()
                    origin = time.monotonic() - pts
                    shown_from = time.monotonic()
                    if sound is not None:  # the sound starts with the first picture
                        self._await_sound(sound, pts, stop)
                        origin = self._follow_sound(sound, origin)
                else:
                    while (wait := origin + pts - time.monotonic()) > 0:
                        if (reason := self._stop_reason(stop, min(POLL_S, wait))) is not None:
                            return reason, last_pts, shown_from
                        if sound is not None:  # re-read the sound's clock while waiting
                            origin = self._follow_sound(sound, origin)
                    prepared.draw()
                    self.stats.presented()
                heard = None if sound is None or sound.finished else sound.position_s()
                if heard is not None:
                    self.stats.av_offset(heard - pts)
                last_shown = time.monotonic()
                last_pts = pts
                count += 1
                if frames is not None and count >= frames:
                    return "frames", last_pts, shown_from
                elapsed = 0.0 if shown_from is None else time.monotonic() - shown_from
                if seconds is not None and elapsed >= seconds:
                    return "seconds", last_pts, shown_from
                if (reason := self._stop_reason(stop, 0.0)) is not None:
                    return reason, last_pts, shown_from
        finally:
            if sound is not None:
                sound.stop()
                if sound.error:
                    self.notes.append(sound.error)
            self._sound = None
            source.close()
        return "end", last_pts, shown_from

    # -- sound

    def _start_sound(self, source: MediaSource, loop: bool) -> Any:
        """Start the item's sound, or None (one note per player when it cannot play)."""
        if not (self.audio and source.is_video and source.has_audio):
            return None
        from lfd.playback.audio import open_audio

        sound, note = open_audio(source.path, loop_s=source.duration_s if loop else None)
        if sound is not None:
            try:
                sound.start()
            except OSError as error:
                sound, note = None, f"audio skipped: {Path(source.path).name}: {error}"
        self.stats.audio = "played" if sound is not None else "skipped"
        if note is not None and not self._audio_noted:
            self.notes.append(note)
            self._audio_noted = True
        self._sound = sound
        return sound

    def _await_sound(self, sound: Any, pts: float, stop: threading.Event | None) -> None:
        """Let the sound go, then wait (at most :data:`SOUND_START_S`) until it reaches ``pts``.

        The sound is held (the device plays silence) until the first picture is on screen:
        the first draw's time (a shader compile, a numba compile, an RGB-D conversion; 0.1 to
        0.3 s under load, measured) is unknown beforehand, the device's output latency is
        not. So the first picture leads its sound by that latency (the
        ``av_offset_ms`` of the first frame, tens of ms); the next frames wait for the
        sound's clock and are in step from then on.
        """
        sound.begin()
        deadline = time.monotonic() + SOUND_START_S
        while time.monotonic() < deadline:
            heard = sound.position_s()
            if (heard is not None and heard >= pts) or sound.finished:
                return
            if self._stop_reason(stop, 0.002) is not None:
                return

    @staticmethod
    def _follow_sound(sound: Any, origin: float) -> float:
        """The monotonic time of pts 0 by the sound's clock (``origin`` while it is silent)."""
        heard = sound.position_s()
        if heard is None or sound.finished or sound.stalled:
            # A sound that stopped advancing (a device gone, a starved decoder) would hold
            # the pictures for ever: they go on by the monotonic clock from here.
            return origin
        return time.monotonic() - heard

    # -- results

    def capture(self) -> NDArray[np.uint8]:
        """The last presented frame read back from the framebuffer: exactly what the panel shows.

        Returns
        -------
        NDArray[np.uint8]
            ``(H, W, 3)`` RGB, the window's size, row 0 at the top.
        """
        return self.window.capture()

    def release(self) -> None:
        """Free the GPU interlacer passes (the window stays open; idempotent)."""
        self.window.set_pass(self._blit)
        self._gpu_pass.release()
        renderers, self._rgbd_renderers = self._rgbd_renderers, {}
        for renderer in renderers.values():
            renderer.release()


@dataclass(frozen=True, slots=True)
class _Prepared:
    """A frame ready to show: ``draw()`` presents it; ``panel`` is its CPU image, if any;
    ``slot`` the GPU slot holding it, if any."""

    draw: Callable[[], None]
    panel: NDArray[np.uint8] | None
    slot: int | None = None


def _timeline(
    frame: MediaFrame, offset: float, previous: float, interval: float
) -> tuple[float, float, float]:
    """``(pts, offset, previous)``: the frame's time on the item's timeline, seconds.

    A pts that does not increase means the video started again (a loop): the offset moves
    it one interval after the previous frame.
    """
    pts = frame.pts_s + offset
    if pts <= previous:
        offset = previous + interval - frame.pts_s
        pts = frame.pts_s + offset
    return pts, offset, pts


def _split_rgbd_codes(
    frame: NDArray[np.uint8], depth_side: str, near: str
) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
    """Colour and 8-bit nearness codes (white = near) of a side-by-side RGB-D frame."""
    half = frame.shape[1] // 2
    if half < 1:
        raise InputError(f"a {frame.shape[1]}x{frame.shape[0]} frame is too small to split")
    first, second = frame[:, :half], frame[:, half : 2 * half]
    colour, depth = (second, first) if depth_side == "left" else (first, second)
    codes = depth[:, :, 1]  # grey: every channel holds the code (green has most bits in YUV)
    return colour, (255 - codes if near == "black" else codes)


def _rgb_of(frame: MediaFrame) -> NDArray[np.uint8]:
    """The frame's RGB; planes (decoded for a GPU that then failed) converted by the formula."""
    if frame.rgb is not None:
        return frame.rgb
    planes = getattr(frame.video, "planes", None)
    if planes is None:
        raise InputError("a frame came without pixels")
    from conversion.interlace.gpu import yuv_to_rgb_reference

    video = frame.video
    return yuv_to_rgb_reference(
        *planes, matrix=video.matrix, range="pc" if video.full_range else "tv"
    )
