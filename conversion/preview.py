"""A preview animation: the views swept left to right and back (GIF, WebP or MP4).

For a person without a panel: the sweep shows the parallax, the depth order and any
fill artefacts the way a viewer walking past the display would see them.

Public API
----------
- :func:`preview_frames` ``(views, *, bounce=True, max_side=480) -> list[NDArray]``
- :func:`write_preview` ``(path, views, *, fps=24, bounce=True, max_side=480) -> Path``
- :data:`PREVIEW_EXTENSIONS`
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from lfd.errors import InputError
from lfd.files import atomic_output, make_folder

__all__ = ["PREVIEW_EXTENSIONS", "preview_frames", "write_preview"]

#: File extensions a preview can be written as.
PREVIEW_EXTENSIONS: tuple[str, ...] = (".gif", ".webp", ".mp4")


def preview_frames(
    views: NDArray[np.uint8], *, bounce: bool = True, max_side: int | None = 480
) -> list[NDArray[np.uint8]]:
    """The frames of a sweep: views ``0 … N−1`` then, with ``bounce``, back to 1.

    Parameters
    ----------
    views
        ``(N, H, W, 3)`` uint8 RGB, leftmost camera first.
    bounce
        Sweep back as well, so the animation loops without a jump.
    max_side
        Downscale frames so their longer side is at most this (None: full size).

    Returns
    -------
    list[NDArray[np.uint8]]
        ``(H', W', 3)`` RGB frames.
    """
    array = np.asarray(views)
    if array.ndim != 4 or array.shape[3] != 3 or array.shape[0] < 1:
        raise InputError(f"views must be (N, H, W, 3), not {array.shape}")
    order = list(range(array.shape[0]))
    if bounce and len(order) > 2:
        order += order[-2:0:-1]
    height, width = array.shape[1:3]
    scale = 1.0 if max_side is None else min(1.0, max_side / max(height, width))
    size = (max(1, round(width * scale)), max(1, round(height * scale)))
    frames = []
    for index in order:
        frame = array[index]
        if scale < 1.0:
            frame = cv2.resize(frame, size, interpolation=cv2.INTER_AREA)
        frames.append(np.ascontiguousarray(frame))
    return frames


def write_preview(
    path: str | os.PathLike[str],
    views: NDArray[np.uint8],
    *,
    fps: float = 24.0,
    bounce: bool = True,
    max_side: int | None = 480,
) -> Path:
    """Write a sweep of the views as an animation.

    Parameters
    ----------
    path
        ``.gif`` or ``.webp`` (OpenCV's animation encoder) or ``.mp4`` (OpenCV's
        video writer, ``mp4v``).
    views
        ``(N, H, W, 3)`` uint8 RGB.
    fps
        Frames per second (> 0).
    bounce, max_side
        See :func:`preview_frames`.

    Returns
    -------
    Path
        The written file.

    Raises
    ------
    InputError
        Unknown extension, bad frame rate, or the encoder failed.
    """
    file = Path(path)
    extension = file.suffix.lower()
    if extension not in PREVIEW_EXTENSIONS:
        raise InputError(
            f"a preview is {', '.join(PREVIEW_EXTENSIONS)}, not {extension or 'no extension'}",
            path=str(file),
        )
    if not (math.isfinite(fps) and fps > 0):
        raise InputError(f"frame rate must be a positive finite number, not {fps!r}")
    frames = preview_frames(views, bounce=bounce, max_side=max_side)
    make_folder(file.parent)
    bgr = [np.ascontiguousarray(frame[:, :, ::-1]) for frame in frames]
    # OpenCV's writers write in place: they get a temporary name (same extension, so the
    # same encoder) that is renamed over the final name only once complete, so Ctrl-C or
    # a crash never leaves a truncated preview under the final name.
    with atomic_output(file) as temporary:
        if extension == ".mp4":
            _write_mp4(temporary, bgr, fps, shown=file)
        else:
            animation = cv2.Animation()
            animation.frames = bgr
            animation.durations = [max(1, round(1000.0 / fps))] * len(bgr)
            if not cv2.imwriteanimation(str(temporary), animation):
                raise InputError(f"OpenCV could not encode a {extension} animation", path=str(file))
    return file


def _write_mp4(path: Path, bgr: list[NDArray[np.uint8]], fps: float, *, shown: Path) -> None:
    height, width = bgr[0].shape[:2]
    # mp4v wants even sizes.
    even = (width - width % 2 or 2, height - height % 2 or 2)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), float(fps), even)
    if not writer.isOpened():
        raise InputError("OpenCV cannot write MP4 here (no encoder)", path=str(shown))
    try:
        for frame in bgr:
            writer.write(cv2.resize(frame, even) if frame.shape[1::-1] != even else frame)
    finally:
        writer.release()
