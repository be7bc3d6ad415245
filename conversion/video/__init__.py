"""Video to light field: temporally consistent depth, views and fill; quilt and panel video.

Modules (imported only when used):

- :mod:`conversion.video.scene_cuts`: classical cut detection (histogram and structure
  jumps; fades to black are not cuts).
- :mod:`conversion.video.temporal_depth`: DIS flow tracking, robust scale/shift alignment
  of each frame's depth to the previous ones, forward–backward EMA of the depth range.
- :mod:`conversion.video.temporal_fill`: disocclusions filled with background seen in
  earlier frames (a background memory carried by the background's motion).
- :mod:`conversion.video.converter`: :class:`~conversion.video.converter.VideoConverter`,
  the streaming converter (bounded window of frames; a windowed depth backend such as
  Video Depth Anything gets the frames a window at a time, a cut closing the window).
- :mod:`conversion.video.pipeline`: :func:`~conversion.video.pipeline.convert_video`, files
  in and out (chunked, resumable, atomic, audio copied).
- :mod:`conversion.video.synthetic`: ray-cast videos with exact depth (tests, benchmark).

Public API
----------
- :func:`convert_video` (lazy), :class:`VideoConverter` (lazy)
"""

from __future__ import annotations

from typing import Any

__all__ = ["VideoConverter", "convert_video"]


def __getattr__(name: str) -> Any:
    # Keep `import conversion.video` light: numpy, OpenCV and PyAV load on first use.
    if name == "convert_video":
        from conversion.video.pipeline import convert_video

        return convert_video
    if name == "VideoConverter":
        from conversion.video.converter import VideoConverter

        return VideoConverter
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
