"""The streaming video converter: frames (and their depth) in, views out, with bounded state.

:class:`VideoConverter` takes frames in order (:meth:`~VideoConverter.push`) and returns
converted frames ``lookahead`` frames later (the range EMA looks ahead); :meth:`flush`
returns the rest. Its state is a window of ``lookahead + 1`` frames at view resolution
and one background memory, so memory does not grow with the video's length.

Per frame, on arrival: fit to the view aspect and resize to the tile (as
:func:`conversion.pipeline.convert`), depth (given, or a backend run on the tile-sized
frame), inverse depth, scene-cut test (:mod:`~conversion.video.scene_cuts`), DIS flow
from the previous frame, scale/shift alignment and the raw normalisation range
(:mod:`~conversion.video.temporal_depth`), and the background's motion. On emission:
the smoothed range, the display's depth range (EYE3 eq. 3), the clean-up of the still
converter, and the temporal fill (:mod:`~conversion.video.temporal_fill`; the first frame
of a shot is primed with the background its look-ahead frames reveal).

**Model no more than the scene needs.** A frame that is the same picture as the one
before (a held frame) reuses the previous depth, and when its smoothed range has not
moved either, the previous views themselves (bit for bit). A pan or moving objects use
the flow (alignment, carried memory); only the first frame after a cut starts afresh.

``temporal=False`` is the per-frame baseline: every frame converted on its own exactly
as a still (percentile range, ``layered`` fill).

**Windowed depth backends.** A backend whose module defines ``open_stream(**options)``
(:mod:`conversion.depth.video_depth_anything`) estimates depth over windows of frames
rather than one frame at a time. Frames then wait, after their cut test and flow, until
the backend has seen their window; each shot is a stream of its own (a cut closes the
window so that the network never attends across a cut). Every frame gets its window's
depth (no carrying along the flow, ``estimate_every`` is 1); the alignment and the range
EMA still run on it: they are the identity where consecutive depths already agree, and
they absorb what the window stitching leaves.

Public API
----------
- :class:`VideoConverter`, :class:`ConvertedFrame`
"""

from __future__ import annotations

import importlib
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from lfd.errors import InputError

if TYPE_CHECKING:
    from conversion.geometry import DepthBudget
    from conversion.quilt import QuiltLayout
    from conversion.video.temporal_fill import FillStats
    from lfd.profiles import DisplayProfile

__all__ = ["MEMORY_MAX_DISAGREEMENT", "ConvertedFrame", "VideoConverter"]

#: A shot whose consecutive depths disagree by more than this (median, a fraction of the
#: depth range, :func:`conversion.video.temporal_depth.disagreement`) gets no fill memory.
#: Measured: exact depth 0.00 %, the heuristic on the clip 0.04–0.99 %, a per-frame
#: monocular-like estimate (the benchmark's) 3.0–5.0 %.
MEMORY_MAX_DISAGREEMENT = 0.015


@dataclass(frozen=True, slots=True)
class ConvertedFrame:
    """One converted frame.

    Attributes
    ----------
    index
        Position in the stream pushed, from 0.
    pts_s
        Presentation time, seconds (as pushed).
    views
        ``(N, tile_height, tile_width, 3)`` uint8, leftmost camera first.
    picture
        ``(tile_height, tile_width, 3)`` uint8: the frame as fitted to a view.
    normalised_depth
        ``(tile_height, tile_width)`` float32 in ``[0, 1]`` (1 = near).
    cut
        True for the first frame of a shot.
    reused
        True when the views are the previous frame's (a held frame).
    fill
        What the temporal fill drew on (None for the per-frame baseline or a reuse).
    """

    index: int
    pts_s: float
    views: NDArray[np.uint8]
    picture: NDArray[np.uint8]
    normalised_depth: NDArray[np.float32]
    cut: bool
    reused: bool = False
    fill: FillStats | None = None


@dataclass(frozen=True, slots=True)
class _Arrival:
    """A frame after its fit, cut test and flow, before its depth is known."""

    index: int
    pts_s: float
    picture: NDArray[np.uint8]
    cut: bool
    tracking: Any  # temporal_depth.Tracking | None


def _windowed_backend(name: str) -> Callable[..., Any] | None:
    """The ``open_stream`` hook of a windowed depth backend, or None for a per-frame one."""
    from conversion.depth import DEPTH_BACKENDS, best_backend

    resolved = best_backend() if name == "auto" else name
    entry = DEPTH_BACKENDS.get(resolved)
    if entry is None:
        return None
    try:
        module = importlib.import_module(entry[0])
    except ImportError:
        return None  # the per-frame path reports the missing module when it runs
    hook = getattr(module, "open_stream", None)
    return hook if callable(hook) else None


@dataclass(slots=True)
class _Pending:
    index: int
    pts_s: float
    picture: NDArray[np.uint8]
    inverse: NDArray[np.float32]
    cut: bool
    static: bool
    motion: NDArray[np.float64] | None
    raw_range: tuple[float, float]
    shot: int = 0
    notes: list[str] = field(default_factory=list)


class VideoConverter:
    """Streaming, temporally consistent conversion of frames into views.

    Parameters
    ----------
    profile
        A display profile or anything :func:`lfd.profiles.resolve_profile` accepts.
    views
        Number of views (default: the profile's quilt preset).
    depthiness
        Scales the depth range (``K``).
    fit
        ``"cover"`` or ``"contain"`` (as :func:`conversion.pipeline.convert`).
    depth_model
        Depth backend for frames pushed without depth (a key of
        :data:`conversion.depth.DEPTH_BACKENDS`, or ``"auto"``).
    temporal
        False: the per-frame baseline (no alignment, per-frame range, per-frame fill).
    exact_depth
        Depth is measured: no alignment or blending (the range is still smoothed).
    lookahead, decay
        The range EMA's look-ahead buffer (frames) and decay per frame.
    blend, still_blend
        Weight of the current frame's depth on tracked and on still pixels in the guided
        per-pixel filter (1 = no filtering, the default;
        :class:`~conversion.video.temporal_depth.DepthAligner`).
    smooth_memory
        Share of the smooth depth correction applied per frame (None:
        :data:`~conversion.video.temporal_depth.SMOOTH_MEMORY`; 0: scale and shift only).
    guided
        False: the depth filter blends every tracked pixel, depth edges too (the unguided
        filter, kept for the benchmark's ablation).
    fill_memory
        False: no background memory (every frame's band inpainted on its own). The memory
        is also off for guessed depth and for a shot whose depth disagrees between frames
        (:data:`MEMORY_MAX_DISAGREEMENT`).
    flow_preset
        DIS preset (:class:`~conversion.video.temporal_depth.FlowTracker`).
    fill_window
        Frames the background memory keeps a pixel unseen.
    estimate_every
        For frames without given depth: run the depth backend on every ``n``-th frame of a
        shot and carry the aligned depth along the flow in between, while the flow tracks
        at least 80 % of the pixels (default: 1 for the heuristic, which is cheap; 4 for a
        model backend; always 1 for a windowed backend).
    depth_options
        Passed to the depth backend (``model=``, ``device=``, ``input_size=``, and for a
        windowed backend ``window=``, ``overlap=``).
    """

    def __init__(
        self,
        *,
        profile: str | DisplayProfile = "lkg-portrait",
        views: int | None = None,
        depthiness: float = 1.0,
        fit: Literal["cover", "contain"] = "cover",
        depth_model: str = "heuristic",
        temporal: bool = True,
        exact_depth: bool = False,
        lookahead: int | None = None,
        decay: float | None = None,
        blend: float = 1.0,
        still_blend: float | None = None,
        guided: bool = True,
        smooth_memory: float | None = None,
        fill_memory: bool = True,
        flow_preset: str = "fast",
        fill_window: int = 30,
        estimate_every: int | None = None,
        depth_options: dict[str, Any] | None = None,
    ) -> None:
        from conversion.geometry import camera_rig, depth_budget
        from conversion.pipeline import _quilt_layout, checked_settings
        from conversion.video.scene_cuts import SceneCutDetector
        from conversion.video.temporal_depth import (
            EMA_DECAY,
            LOOKAHEAD,
            DepthAligner,
            FlowTracker,
            RangeSmoother,
        )
        from conversion.video.temporal_fill import TemporalFill

        display, count = checked_settings(profile, views, fit, depthiness, min_views=2)
        preset = display.viewing.quilt
        self.display = display
        self.tile_width = preset.width // preset.columns
        self.tile_height = preset.height // preset.rows
        self.layout: QuiltLayout = _quilt_layout(count, self.tile_width, self.tile_height, preset)
        self.aspect = float(preset.aspect)
        self.fit = fit
        self.depth_model = depth_model
        self.depth_options = dict(depth_options or {})
        #: One-line notes collected on the way (each once).
        self.warnings: list[str] = []
        self._open_stream = _windowed_backend(depth_model)
        self._depth_stream: Any = None
        self._awaiting: deque[_Arrival] = deque()
        self._depths: deque[Any] = deque()  # depths back from the backend, not yet settled
        if self._open_stream is not None:
            if estimate_every not in (None, 1):
                self.warnings.append(
                    f"a windowed depth backend estimates every frame; estimate_every="
                    f"{estimate_every} is not used"
                )
            estimate_every = 1
        if estimate_every is None:
            from conversion.depth import best_backend

            resolved = best_backend() if depth_model == "auto" else depth_model
            estimate_every = 1 if resolved == "heuristic" else 4
        if estimate_every < 1:
            raise InputError(f"estimate_every must be ≥ 1 frame, not {estimate_every!r}")
        self.estimate_every = int(estimate_every)
        self._since_estimate = 0
        self.temporal = bool(temporal)
        self.exact_depth = bool(exact_depth)
        panel_width_in = display.panel.width / display.panel.dpi
        self.budget: DepthBudget = depth_budget(
            display.viewing.view_cone, count, panel_width_in, self.tile_width, depthiness=depthiness
        )
        cameras = camera_rig(count, display.viewing.view_cone, self.tile_width, self.tile_height)
        self.cameras = cameras
        self.positions = np.array([camera.x for camera in cameras], dtype=np.float64)
        self.fx = cameras[0].fx
        self.lookahead = LOOKAHEAD if lookahead is None else int(lookahead)
        if self.lookahead < 0:
            raise InputError(f"look-ahead must be ≥ 0 frames, not {lookahead!r}")
        self._detector = SceneCutDetector()
        self._tracker = FlowTracker(flow_preset)
        self._aligner = DepthAligner(
            exact=exact_depth,
            blend=blend,
            still_blend=still_blend,
            guided=guided,
            smooth_memory=smooth_memory,
        )
        #: Share of the smooth depth correction applied per frame (``--depth-memory``).
        self.smooth_memory = self._aligner.smooth_memory
        self._smoother = RangeSmoother(EMA_DECAY if decay is None else decay, self.lookahead)
        self._fill = TemporalFill(window=fill_window)
        #: False once the depth is a guess (the heuristic): no fill memory for the video.
        self._memory_allowed = bool(fill_memory)
        #: Shots whose depth disagreed with itself between frames (no fill memory there).
        self._inconsistent_shots: set[int] = set()
        self._shot = -1
        self._pending: deque[_Pending] = deque()
        self._previous_picture: NDArray[np.uint8] | None = None
        self._last: tuple[ConvertedFrame, tuple[float, float]] | None = None
        self._count = 0

    # ------------------------------------------------------------------ arrival
    def _fit_picture(self, rgb: NDArray[np.uint8]) -> tuple[NDArray[np.uint8], Any]:
        from conversion.pipeline import _fit

        fitted, box = _fit(rgb, self.aspect, self.fit)
        if self.fit == "contain" and box != (0, 0, 0, 0):
            top, left, bottom, right = box
            fitted = np.pad(fitted, ((top, bottom), (left, right), (0, 0)))
        size = (self.tile_width, self.tile_height)
        interpolation = cv2.INTER_AREA if fitted.shape[1] > self.tile_width else cv2.INTER_LINEAR
        return np.ascontiguousarray(cv2.resize(fitted, size, interpolation=interpolation)), box

    def _fit_depth(
        self, values: NDArray[np.float32], kind: str, box: Any, picture_shape: tuple[int, int]
    ) -> NDArray[np.float32]:
        from conversion.depth.cleanup import resize_depth
        from conversion.pipeline import _fit_depth

        height, width = picture_shape
        if values.shape != (height, width):
            aspect, depth_aspect = width / height, values.shape[1] / values.shape[0]
            if abs(depth_aspect / aspect - 1.0) > 0.02:
                raise InputError(
                    f"depth frames are {values.shape[1]}x{values.shape[0]} but the video is "
                    f"{width}x{height}: different aspect ratios, so not the same view"
                )
            values = resize_depth(
                values, (height, width), nearer="smaller" if kind == "metric" else "larger"
            )
        fitted = _fit_depth(values, box, picture_shape, self.fit)
        return resize_depth(
            fitted,
            (self.tile_height, self.tile_width),
            nearer="smaller" if kind == "metric" else "larger",
        )

    def push(
        self,
        rgb: NDArray[np.uint8],
        *,
        pts_s: float | None = None,
        depth: NDArray[np.floating] | None = None,
        depth_kind: str = "inverse",
    ) -> list[ConvertedFrame]:
        """Add the next frame; returns the frames that are now converted (oldest first).

        Parameters
        ----------
        rgb
            ``(H, W, 3)`` uint8 frame.
        pts_s
            Its presentation time, seconds (default: its index / 25).
        depth
            ``(H', W')`` depth of the frame (same aspect); None: :attr:`depth_model`.
        depth_kind
            What ``depth`` holds: ``"inverse"``, ``"metric"`` or ``"disparity"``.

        Returns
        -------
        list[ConvertedFrame]
        """
        from conversion.video.temporal_depth import to_inverse

        frame = np.asarray(rgb)
        if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
            raise InputError(f"frames must be (H, W, 3) uint8, not {frame.dtype} {frame.shape}")
        index = self._count
        self._count += 1
        picture, box = self._fit_picture(frame)
        cut = self._detector.update(picture).cut or index == 0
        tracking = None
        if self.temporal and not cut and self._previous_picture is not None:
            tracking = self._tracker.track(self._previous_picture, picture)
        self._previous_picture = picture
        arrival = _Arrival(
            index, index / 25.0 if pts_s is None else float(pts_s), picture, cut, tracking
        )
        if depth is not None:
            values = self._fit_depth(
                np.asarray(depth, dtype=np.float32), depth_kind, box, frame.shape[:2]
            )
            self._settle(arrival, to_inverse(values, depth_kind))
        elif self._open_stream is not None:
            if cut:
                self._finish_window()  # the network must not attend across a cut
            if self._depth_stream is None:  # opened first: a failure leaves no frame queued
                self._depth_stream = self._open_stream(**self.depth_options)
            self._awaiting.append(arrival)
            self._depths.extend(self._depth_stream.push(picture))
            # One frame settles per push, as on the per-frame path, so at most one is
            # emitted per push: its views are the only ones alive, and the range
            # smoother's look-ahead buffer holds every frame still to be emitted.
            if self._depths:
                self._settle_next()
        else:
            self._settle(arrival, self._frame_depth(arrival))
        return self._drain()

    def _note(self, notes: tuple[str, ...]) -> None:
        for note in notes:
            if note not in self.warnings:
                self.warnings.append(note)

    def _frame_depth(self, arrival: _Arrival) -> NDArray[np.float32]:
        """Depth of a frame from a per-frame backend (or reused, or carried by the flow)."""
        from conversion.depth import estimate_depth
        from conversion.video.temporal_depth import to_inverse, warp_backward

        tracking = arrival.tracking
        held = self._aligner.previous
        if tracking is not None and tracking.static and held is not None:
            return held  # the same picture: no estimation (the aligner keeps its depth)
        if (
            tracking is not None
            and held is not None
            and self._since_estimate + 1 < self.estimate_every
            and float(tracking.trusted.mean()) >= 0.8
        ):
            # A pan or moving objects, well tracked: carry the depth along the flow.
            self._since_estimate += 1
            return warp_backward(held, tracking.backward)
        self._since_estimate = 0
        estimate = estimate_depth(arrival.picture, self.depth_model, **self.depth_options)
        self._note(estimate.warnings)
        if estimate.is_guess:
            # Guessed far/near labels flip between frames: a background memory would keep
            # stale content (conversion.video.temporal_fill.TemporalFill, memory=False).
            self._memory_allowed = False
        return to_inverse(estimate.values, estimate.kind)

    def _settle_next(self) -> None:
        """Give the oldest frame waiting for its window the depth that came back for it."""
        from conversion.video.temporal_depth import to_inverse

        estimate = self._depths.popleft()
        self._note(estimate.warnings)
        self._settle(self._awaiting.popleft(), to_inverse(estimate.values, estimate.kind))

    def _finish_window(self) -> None:
        """Run the windowed backend on the frames still waiting (end of a shot or stream)."""
        if self._depth_stream is not None and len(self._awaiting) > len(self._depths):
            self._depths.extend(self._depth_stream.flush())
        if len(self._awaiting) != len(self._depths):
            missing = len(self._awaiting) - len(self._depths)
            raise InputError(f"the depth backend left {missing} frame(s) without depth")

    def _settle(self, arrival: _Arrival, inverse: NDArray[np.float32]) -> None:
        """Align a frame's depth and queue it for emission."""
        from conversion.video.temporal_depth import depth_range
        from conversion.video.temporal_fill import background_motion

        tracking = arrival.tracking
        static = tracking is not None and tracking.static
        motion = None
        if arrival.cut:
            self._shot += 1
        if self.temporal:
            if arrival.cut:
                self._aligner.reset()
            inverse = self._aligner.align(inverse, tracking)
            disagreement = self._aligner.last_disagreement
            if disagreement is not None and disagreement > MEMORY_MAX_DISAGREEMENT:
                # Per-frame estimation error: the memory would hold background from depth
                # that the next frames contradict, and it would pop in and out of the band.
                self._inconsistent_shots.add(self._shot)
            if tracking is not None:
                motion = background_motion(tracking, inverse)
        raw = depth_range(inverse)
        self._smoother.push(*raw, arrival.cut)
        self._pending.append(
            _Pending(
                arrival.index,
                arrival.pts_s,
                arrival.picture,
                inverse,
                arrival.cut,
                static,
                motion,
                raw,
                self._shot,
            )
        )

    def _drain(self) -> list[ConvertedFrame]:
        out = []
        while len(self._pending) > (self.lookahead if self.temporal else 0):
            out.append(self._emit(self._pending.popleft()))
        return out

    def flush(self) -> list[ConvertedFrame]:
        """Convert and return every frame still waiting for its look-ahead (or its window)."""
        return list(self.flush_iter())

    def flush_iter(self) -> Iterator[ConvertedFrame]:
        """As :meth:`flush`, one frame at a time: each is converted when the next is asked for.

        So at most one frame's views are alive (a Portrait's 48 views: 34 MB) instead of
        the whole look-ahead window's (31 frames: 1 GB), which :meth:`flush` returns at once.
        """
        self._finish_window()
        while self._depths:
            self._settle_next()
            yield from self._drain()
        while self._pending:
            yield self._emit(self._pending.popleft())

    # ------------------------------------------------------------------ emission
    def _disparity(
        self, picture: NDArray[np.uint8], inverse: NDArray[np.float32], low: float, high: float
    ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        from conversion.geometry import disparity_from_normalised
        from conversion.pipeline import _clean

        known = np.isfinite(inverse)
        if high > low:
            normalised = np.clip((inverse - low) / (high - low), 0.0, 1.0)
        else:
            budget = self.budget
            focal_n = (budget.z_near + budget.z_max - budget.focal_distance) / budget.z_max
            normalised = np.full(inverse.shape, focal_n, np.float32)
        normalised = np.where(known, normalised, np.nan).astype(np.float32)
        disparity = disparity_from_normalised(normalised, self.budget, self.fx)
        disparity[~known] = np.nan
        max_position = float(np.max(np.abs(self.positions)))
        disparity, notes = _clean(disparity, picture, max_position, 1.0, smooth=3, grow=2)
        if notes and "unknown depth filled from the background side" not in self.warnings:
            # Per frame the count differs; one note for the video says the same.
            self.warnings.append("unknown depth filled from the background side")
        return disparity, np.nan_to_num(normalised, nan=0.0).astype(np.float32)

    def _prime(self, item: _Pending, disparity: NDArray[np.float32]) -> None:
        """Give a shot's first frame the background its look-ahead frames reveal."""
        upcoming = [(item.picture, disparity, None)]
        for later in self._pending:
            if later.cut or later.motion is None:
                break
            low, high = self._smoother.smoothed(later.index)
            later_disparity, _ = self._disparity(later.picture, later.inverse, low, high)
            upcoming.append((later.picture, later_disparity, later.motion))
        if len(upcoming) > 1:
            self._fill.prime(upcoming, self.positions)

    def _emit(self, item: _Pending) -> ConvertedFrame:
        from conversion.inpaint.layered import render_layered

        if self.temporal:
            low, high = self._smoother.smoothed(item.index)
        else:
            low, high = item.raw_range
        last = self._last
        if (
            self.temporal
            and item.static
            and last is not None
            and abs(low - last[1][0]) + abs(high - last[1][1]) <= 1e-4 * max(abs(high - low), 1e-9)
        ):
            previous = last[0]
            result = ConvertedFrame(
                item.index,
                item.pts_s,
                previous.views,
                item.picture,
                previous.normalised_depth,
                item.cut,
                reused=True,
            )
            self._last = (result, last[1])
            return result
        disparity, normalised = self._disparity(item.picture, item.inverse, low, high)
        stats = None
        if self.temporal:
            # Decided per shot (known for the look-ahead's frames before they are emitted),
            # so the fill never switches between memory and none in the middle of a shot.
            self._fill.memory = self._memory_allowed and item.shot not in self._inconsistent_shots
            self._inconsistent_shots = {s for s in self._inconsistent_shots if s >= item.shot}
            motion = None if item.cut else item.motion
            if motion is None and self._pending:
                self._prime(item, disparity)
            rendered, stats = self._fill.fill(item.picture, disparity, self.positions, motion)
        else:
            rendered = render_layered(item.picture, disparity, self.positions, gap=1.0)
        result = ConvertedFrame(
            item.index, item.pts_s, rendered.views, item.picture, normalised, item.cut, fill=stats
        )
        self._last = (result, (low, high))
        return result
