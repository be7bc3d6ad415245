"""The streaming converter: per-frame baseline = the still converter, held frames reused,
cuts and fades, bounded state, and steadier views than per-frame conversion."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from conversion.metrics import flow_pairs, warp_error
from conversion.pipeline import convert
from conversion.video.converter import VideoConverter
from lfd.errors import InputError


def _run(converter: VideoConverter, frames, depths=None, kind: str = "inverse"):
    out = []
    for k, frame in enumerate(frames):
        depth = None if depths is None else depths[k]
        out += converter.push(frame, depth=depth, depth_kind=kind)
        assert len(converter._pending) <= converter.lookahead + 1  # a window, never more
    return out + converter.flush()


def test_per_frame_baseline_is_the_still_converter(tiny_profile: Path, scene_frames) -> None:
    rgb, z = scene_frames
    picture = cv2.resize(rgb[4], (48, 64), interpolation=cv2.INTER_AREA)
    depth = cv2.resize(1.0 / z[4], (48, 64), interpolation=cv2.INTER_NEAREST).astype(np.float32)
    converter = VideoConverter(profile=str(tiny_profile), temporal=False)
    (frame,) = converter.push(picture, depth=depth)
    still = convert(picture, profile=str(tiny_profile), depth=depth, depth_kind="inverse")
    np.testing.assert_array_equal(frame.views, still.views)


def test_a_held_frame_reuses_its_views(tiny_profile: Path, scene_frames, monkeypatch) -> None:
    import conversion.depth

    estimated = []
    real_estimate = conversion.depth.estimate_depth

    def counting(image, backend="auto", **options):
        estimated.append(backend)
        return real_estimate(image, backend, **options)

    monkeypatch.setattr(conversion.depth, "estimate_depth", counting)
    rgb, _ = scene_frames
    frames = [*rgb[:6], *[rgb[5]] * 40]
    converter = VideoConverter(profile=str(tiny_profile), lookahead=4)
    out = _run(converter, frames)
    assert len(estimated) == 6  # a held frame needs no new depth
    assert [f.index for f in out] == list(range(len(frames)))
    held = out[6:]
    assert sum(f.reused for f in held) >= len(held) - 12  # once the range has settled
    for a, b in zip(held[-20:], held[-19:], strict=False):
        np.testing.assert_array_equal(a.views, b.views)


def test_cuts_every_few_frames_and_a_fade_to_black(tiny_profile: Path, scene_frames) -> None:
    rgb, _ = scene_frames
    noise = np.random.default_rng(1).integers(0, 256, (128, 160, 3), dtype=np.uint8)
    other = [cv2.GaussianBlur(noise[:, k : k + 96], (0, 0), 2) for k in range(18)]  # a pan
    frames = [rgb[k] if (k // 3) % 2 == 0 else other[k] for k in range(18)]
    gains = np.r_[np.linspace(1, 0, 8), np.zeros(4), np.linspace(0, 1, 8)]
    frames += [(rgb[10] * g).astype(np.uint8) for g in gains]
    converter = VideoConverter(profile=str(tiny_profile), lookahead=5)
    out = _run(converter, frames)
    assert len(out) == len(frames)
    assert [f.index for f in out if f.cut] == [0, 3, 6, 9, 12, 15, 18]  # no storm in the fade
    assert all(np.isfinite(f.normalised_depth).all() for f in out)
    black = out[18 + 9]
    assert black.views.max() <= 2  # black in, black out


def test_temporal_views_are_steadier_than_per_frame(tiny_profile: Path, scene_frames) -> None:
    rgb, z = scene_frames
    rng = np.random.default_rng(0)
    # A monocular estimate's flicker: a per-frame gamma and a smooth per-frame error field.
    noisy = []
    for frame in z:
        inverse = (1.0 / frame - 0.6) / 0.9
        field = cv2.GaussianBlur(rng.normal(0, 0.08, frame.shape), (0, 0), 12) * 12
        noisy.append(
            (np.clip(inverse, 0.01, 1) ** rng.uniform(0.7, 1.4) + field).astype(np.float32)
        )
    pictures = None
    errors = {}
    for temporal in (False, True):
        converter = VideoConverter(profile=str(tiny_profile), temporal=temporal, lookahead=8)
        out = _run(converter, list(rgb), noisy)
        views = np.stack([f.views for f in out])
        if pictures is None:
            pictures = flow_pairs(np.stack([f.picture for f in out]))
        errors[temporal] = np.mean(
            [warp_error(views[:, v], flows=pictures).mean for v in (0, views.shape[1] - 1)]
        )
    assert errors[True] < 0.8 * errors[False]


def test_bad_frames_and_options_are_refused(tiny_profile: Path) -> None:
    converter = VideoConverter(profile=str(tiny_profile))
    with pytest.raises(InputError, match="uint8"):
        converter.push(np.zeros((8, 8), np.float32))
    with pytest.raises(InputError, match="aspect"):
        converter.push(np.zeros((64, 48, 3), np.uint8), depth=np.zeros((10, 40)))
    with pytest.raises(InputError, match="view count"):
        VideoConverter(profile=str(tiny_profile), views=1)
    with pytest.raises(InputError, match="look-ahead"):
        VideoConverter(profile=str(tiny_profile), lookahead=-1)


def test_memory_does_not_grow_with_the_length(tiny_profile: Path, scene_frames) -> None:
    import tracemalloc

    rgb, z = scene_frames
    warm = VideoConverter(profile=str(tiny_profile), lookahead=0)
    for k in range(2):  # load the kernels and libraries before measuring
        warm.push(rgb[k], depth=z[k], depth_kind="metric")
    peaks = []
    for count in (8, 24):
        converter = VideoConverter(profile=str(tiny_profile), lookahead=3)
        tracemalloc.start()
        for k in range(count):
            # Outputs dropped, as the pipeline does once they are encoded.
            converter.push(rgb[k % len(rgb)], depth=z[k % len(z)], depth_kind="metric")
        converter.flush()
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    assert peaks[1] < 1.2 * peaks[0]


def test_a_model_runs_every_few_frames_and_the_flow_carries_depth(
    tiny_profile: Path, scene_frames, monkeypatch
) -> None:
    import conversion.depth

    estimated = []
    real_estimate = conversion.depth.estimate_depth

    def counting(image, backend="auto", **options):
        estimated.append(backend)
        return real_estimate(image, "heuristic", **options)

    monkeypatch.setattr(conversion.depth, "estimate_depth", counting)
    rgb, _ = scene_frames
    converter = VideoConverter(profile=str(tiny_profile), lookahead=3, estimate_every=4)
    out = _run(converter, list(rgb))
    assert len(out) == 20 and 5 <= len(estimated) <= 8  # every 4th frame, more if lost
    assert all(np.isfinite(f.normalised_depth).all() for f in out)
    with pytest.raises(InputError, match="estimate_every"):
        VideoConverter(profile=str(tiny_profile), estimate_every=0)


def test_guessed_depth_gets_no_fill_memory_and_given_depth_does(
    tiny_profile: Path, scene_frames
) -> None:
    rgb, z = scene_frames
    frames = [cv2.resize(f, (48, 64), interpolation=cv2.INTER_AREA) for f in rgb[:10]]
    depths = [
        cv2.resize(1.0 / d, (48, 64), interpolation=cv2.INTER_NEAREST).astype(np.float32)
        for d in z[:10]
    ]
    given = _run(VideoConverter(profile=str(tiny_profile), lookahead=2), frames, depths)
    guessed = _run(VideoConverter(profile=str(tiny_profile), lookahead=2), frames)
    assert sum(f.fill.from_memory_real for f in given if f.fill) > 0
    assert all(f.fill.from_memory_real == f.fill.from_memory_inpainted == 0 for f in guessed)
    assert all(f.fill.inpainted == f.fill.band for f in guessed)


def test_depth_that_disagrees_between_frames_gets_no_fill_memory_in_its_shot(
    tiny_profile: Path, scene_frames
) -> None:
    from conversion.video.converter import MEMORY_MAX_DISAGREEMENT

    rgb, z = scene_frames
    rng = np.random.default_rng(4)
    frames = [cv2.resize(f, (48, 64), interpolation=cv2.INTER_AREA) for f in rgb[:8]]
    exact = [
        cv2.resize(1.0 / d, (48, 64), interpolation=cv2.INTER_NEAREST).astype(np.float32)
        for d in z[:8]
    ]
    # Shot 1: per-frame estimation error (a smooth field, 8 % of the range); shot 2, after
    # a cut (the picture mirrored and inverted): the exact depth, mirrored.
    noisy = [
        d
        + (cv2.GaussianBlur(rng.normal(0, 1, d.shape), (0, 0), 6) * 0.08 * np.ptp(d) * 6).astype(
            np.float32
        )
        for d in exact
    ]
    pictures = frames + [np.ascontiguousarray(255 - f[:, ::-1]) for f in frames]
    depths = noisy + [np.ascontiguousarray(d[:, ::-1]) for d in exact]
    converter = VideoConverter(profile=str(tiny_profile), lookahead=3)
    out = _run(converter, pictures, depths)
    assert [f.index for f in out if f.cut] == [0, 8]
    first, second = out[:8], out[8:]
    assert all(f.fill.from_memory_real == f.fill.from_memory_inpainted == 0 for f in first)
    assert sum(f.fill.from_memory_real for f in second) > 0
    assert 0 < MEMORY_MAX_DISAGREEMENT < 0.05
