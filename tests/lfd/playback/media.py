"""Real media for playback tests: a small panel profile, quilts, videos written with PyAV."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import av
import numpy as np
from numpy.typing import NDArray

from conversion.quilt import QuiltLayout
from lfd.profiles import DisplayProfile, load_template
from lfd.profiles.io import save_profile_file

#: A 64x48 panel with Portrait optics and a 4x3 quilt of 16x16 tiles: small enough that
#: llvmpipe, the reference interlacer and the converter each take milliseconds.
PANEL_SIZE = (64, 48)
LAYOUT = QuiltLayout(4, 3, 64, 48, 0.75)


def small_profile() -> DisplayProfile:
    """The Portrait template shrunk to :data:`PANEL_SIZE` with a :data:`LAYOUT` quilt preset."""
    template = load_template("lkg-portrait")
    preset = template.viewing.quilt.model_copy(
        update={"columns": 4, "rows": 3, "width": 64, "height": 48, "aspect": 0.75}
    )
    return template.model_copy(
        update={
            "panel": template.panel.model_copy(update={"width": 64, "height": 48}),
            "viewing": template.viewing.model_copy(update={"quilt": preset}),
        }
    )


def write_small_profile(folder: Path) -> Path:
    path = folder / "small-panel.json"
    save_profile_file(small_profile(), path)
    return path


#: libx264 options for a fixed I/P B B B P pattern whose B frames no frame refers to (no
#: B pyramid, no adaptive B decision): 3 of every 4 frames after the first are skippable.
NONREF_B_FRAMES = {"x264-params": "bframes=3:b-adapt=0:b-pyramid=none:keyint=1000:scenecut=0"}


def noise(width: int, height: int, seed: int, block: int = 1) -> NDArray[np.uint8]:
    """Uniform RGB noise in ``block``-pixel squares (blocks survive video compression)."""
    rng = np.random.default_rng(seed)
    small = rng.integers(0, 256, (-(-height // block), -(-width // block), 3), dtype=np.uint8)
    return np.ascontiguousarray(np.repeat(np.repeat(small, block, 0), block, 1)[:height, :width])


def rgbd_frame(width: int, height: int, seed: int) -> NDArray[np.uint8]:
    """Colour left, grey depth right (a near square on a far ramp; white = near)."""
    colour = noise(width, height, seed, block=4)
    depth = np.tile(np.linspace(40, 120, width, dtype=np.float32), (height, 1))
    depth[height // 4 : 3 * height // 4, width // 4 : 3 * width // 4] = 230
    grey = np.repeat(depth.astype(np.uint8)[:, :, None], 3, axis=2)
    return np.ascontiguousarray(np.concatenate([colour, grey], axis=1))


def write_video(
    path: Path,
    frames: list[NDArray[np.uint8]],
    *,
    fps: int = 25,
    codec: str = "libx264",
    audio: bool = False,
    options: dict[str, str] | None = None,
) -> Path:
    """Encode RGB frames with PyAV (yuv420p; ``audio``: a second of silence in AAC too;
    ``options``: the encoder's, e.g. :data:`NONREF_B_FRAMES`)."""
    height, width = frames[0].shape[:2]
    with av.open(str(path), "w") as container:
        stream = container.add_stream(codec, rate=fps, options=options)
        stream.width, stream.height, stream.pix_fmt = width, height, "yuv420p"
        sound = container.add_stream("aac", rate=48000) if audio else None
        for frame in frames:
            picture = av.VideoFrame.from_ndarray(np.ascontiguousarray(frame), format="rgb24")
            for packet in stream.encode(picture):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
        if sound is not None:
            _encode_silence(container, sound)
    return path


def _encode_silence(container: av.container.OutputContainer, sound: av.AudioStream) -> None:
    for start in range(0, 48000, 1024):
        samples = av.AudioFrame.from_ndarray(
            np.zeros((1, 1024), np.float32), format="fltp", layout="mono"
        )
        samples.sample_rate = 48000
        samples.time_base = Fraction(1, 48000)
        samples.pts = start
        for packet in sound.encode(samples):
            container.mux(packet)
    for packet in sound.encode():
        container.mux(packet)


def write_sound_only(path: Path) -> Path:
    """A container with one AAC stream and no video: "a video without frames"."""
    with av.open(str(path), "w") as container:
        _encode_silence(container, container.add_stream("aac", rate=48000))
    return path
