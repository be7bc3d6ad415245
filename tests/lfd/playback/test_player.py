"""The Player under a real Xvfb with Mesa's llvmpipe: what reaches the framebuffer, pacing,
crossfades, stop requests, idling, and a monitor that goes away."""

from __future__ import annotations

import math
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from conversion.imageio import write_image
from conversion.interlace import interlace
from conversion.interlace.reference import interlace_reference
from conversion.quilt import QuiltLayout
from lfd.output.screens import list_monitors, select_monitor
from lfd.output.window import PanelWindow, WindowLostError
from lfd.playback import Player, open_media
from lfd.profiles import render_parameters
from tests.lfd.playback.media import (
    LAYOUT,
    NONREF_B_FRAMES,
    PANEL_SIZE,
    noise,
    rgbd_frame,
    small_profile,
    write_video,
)
from tests.xvfb import VirtualMonitor, XvfbServer, grab_root, start_xvfb

#: Two panel-sized monitors side by side; the player uses RIGHT, a test unplugs it.
LEFT = VirtualMonitor("LEFT", 0, 0, *PANEL_SIZE)
RIGHT = VirtualMonitor("RIGHT", PANEL_SIZE[0], 0, *PANEL_SIZE)
#: At most this share of subpixels may differ between the GPU and the float64 reference
#: (ties at view boundaries in fp32; issue 9).
GPU_TOLERANCE = 0.001


@pytest.fixture
def server(monkeypatch: pytest.MonkeyPatch) -> Iterator[XvfbServer]:
    with start_xvfb(2 * PANEL_SIZE[0], PANEL_SIZE[1], monitors=(LEFT, RIGHT)) as running:
        for key, value in running.env.items():
            monkeypatch.setenv(key, value)
        monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
        yield running


def open_window() -> PanelWindow:
    return PanelWindow(select_monitor(list_monitors(), "RIGHT"), title="lfd play test")


def share_differing(a: NDArray[np.uint8], b: NDArray[np.uint8]) -> float:
    assert a.shape == b.shape
    return float(np.count_nonzero(a != b)) / a.size


@pytest.mark.parametrize("filter_name", ["nearest", "linear"])
def test_capture_equals_the_reference_interlacer(
    server: XvfbServer, tmp_path: Path, filter_name: str
) -> None:
    profile = small_profile()
    quilt = noise(64, 48, seed=9)
    path = write_image(tmp_path / "scene_qs4x3a0.75.png", quilt)
    expected = interlace_reference(quilt, render_parameters(profile), LAYOUT, filter=filter_name)
    with open_window() as window:
        for interlacer in ("gpu", "cpu"):
            player = Player(window, profile, interlacer=interlacer, filter=filter_name)
            result = player.play(open_media(path, panel_size=PANEL_SIZE), frames=1)
            captured = player.capture()
            on_screen = RIGHT.crop(grab_root(server))
            player.release()
            assert (result.frames_presented, result.stop, result.error) == (1, "frames", None)
            assert np.array_equal(captured, on_screen)  # the read-back is what is shown
            if interlacer == "cpu" and filter_name == "nearest":
                assert np.array_equal(captured, expected)
            elif interlacer == "cpu":  # the fast path: within 1 LSB of the reference
                assert np.abs(captured.astype(int) - expected).max() <= 1
                assert share_differing(captured, expected) <= GPU_TOLERANCE
            else:
                assert share_differing(captured, expected) <= GPU_TOLERANCE
    assert player.stats.interlacer == "gpu" or interlacer == "cpu"


def test_the_units_tone_response_is_applied_to_quilts_not_to_panel_images(
    server: XvfbServer, tmp_path: Path
) -> None:
    from conversion.tone import apply_tone_response
    from lfd.profiles import ChannelTone, ToneResponse

    tone = ToneResponse(
        red=ChannelTone(gamma=2.4), green=ChannelTone(gamma=2.2), blue=ChannelTone(gamma=2.0)
    )
    profile = small_profile().model_copy(update={"colour": tone})
    quilt, panel = noise(64, 48, 31), noise(*PANEL_SIZE, 32)
    quilt_path = write_image(tmp_path / "scene_qs4x3a0.75.png", quilt)
    panel_path = write_image(tmp_path / "panel.png", panel)
    expected = apply_tone_response(
        interlace_reference(quilt, render_parameters(profile), LAYOUT), tone
    )
    with open_window() as window:
        for interlacer in ("cpu", "gpu"):
            player = Player(window, profile, interlacer=interlacer)
            player.play(open_media(quilt_path, panel_size=PANEL_SIZE), frames=1)
            shown = player.capture()
            player.play(open_media(panel_path, panel_size=PANEL_SIZE), frames=1)
            assert np.array_equal(player.capture(), panel)  # a panel image is shown as is
            player.release()
            if interlacer == "cpu":
                assert np.array_equal(shown, expected)
            else:
                assert share_differing(shown, expected) <= GPU_TOLERANCE


def test_video_is_paced_by_timestamps(server: XvfbServer, tmp_path: Path) -> None:
    frames = [noise(64, 48, seed, block=4) for seed in range(10)]
    clip = write_video(tmp_path / "clip_qs4x3a0.75.mp4", frames, fps=25)
    with open_window() as window:
        player = Player(window, small_profile(), interlacer="cpu")
        started = time.monotonic()
        result = player.play(open_media(clip, panel_size=PANEL_SIZE))
        elapsed = time.monotonic() - started
        player.release()
    # Ten frames at 25 fps: 0.36 s from the first to the last, none dropped on a quiet
    # machine; all of them accounted for either way.
    assert result.stop == "end" and result.error is None
    # (A loaded machine may fall behind: then frames are skipped by the decoder, or dropped.)
    assert result.frames_presented + result.frames_dropped == result.frames_decoded
    assert result.frames_decoded + result.frames_skipped == 10
    assert result.frames_dropped + result.frames_skipped <= 2
    assert 0.3 <= elapsed < 10
    assert result.last_pts_s == pytest.approx(0.36)
    stats = player.stats.as_dict()
    assert stats["frame_ms_p50"] == pytest.approx(40, abs=15)
    assert 15 < stats["fps"] < 40


def test_a_loop_slower_than_the_video_shows_the_newest_frame_never_waiting_on_a_drop(
    server: XvfbServer, tmp_path: Path
) -> None:
    frames = [noise(64, 48, seed, block=4) for seed in range(30)]
    clip = write_video(tmp_path / "clip_qs4x3a0.75.mp4", frames, fps=25)

    def slow_tick() -> None:  # a frame loop that manages ~8 frames a second
        time.sleep(0.12)

    with open_window() as window:
        player = Player(window, small_profile(), interlacer="cpu", skip_nonref=False)
        result = player.play(open_media(clip, panel_size=PANEL_SIZE), on_tick=slow_tick)
        player.release()
    assert result.stop == "end" and result.error is None
    assert result.frames_presented + result.frames_dropped == result.frames_decoded == 30
    assert result.frames_dropped >= 10  # late frames gave way to newer ones ...
    assert result.last_pts_s == pytest.approx(29 / 25)  # ... and the last one was shown
    # A drop never waits for the decoder: the loop goes from frame to frame at its own pace
    # (dropping every late frame for 0.25 s after each shown one made it 0.37 s here).
    assert player.stats.frame_ms_p50 < 250


def play_slowly(
    clip: Path, *, skip_nonref: bool, loop: bool = False, seconds: float | None = None
) -> tuple[Any, list[float]]:
    """Play with a frame loop that manages ~8 frames a second; the pts of each frame shown."""
    shown: list[float] = []
    with open_window() as window:
        player = Player(window, small_profile(), interlacer="cpu", skip_nonref=skip_nonref)
        prepare = player._prepare

        def recording_prepare(source: Any, frame: Any, **options: Any) -> Any:
            shown.append(frame.pts_s)
            return prepare(source, frame, **options)

        player._prepare = recording_prepare  # type: ignore[method-assign]
        result = player.play(
            open_media(clip, panel_size=PANEL_SIZE),
            on_tick=lambda: time.sleep(0.12),
            loop=loop,
            seconds=seconds,
        )
        player.release()
    return result, shown


def test_behind_the_decoder_skips_non_reference_frames_instead_of_decoding_them(
    server: XvfbServer, tmp_path: Path
) -> None:
    frames = [noise(64, 48, seed, block=4) for seed in range(29)]
    clip = write_video(tmp_path / "b_qs4x3a0.75.mp4", frames, fps=25, options=NONREF_B_FRAMES)
    skipping, shown = play_slowly(clip, skip_nonref=True)
    decoding_all, _ = play_slowly(clip, skip_nonref=False)
    for result in (skipping, decoding_all):
        assert result.stop == "end" and result.error is None
        assert result.frames_presented + result.frames_dropped == result.frames_decoded
        assert result.frames_decoded + result.frames_skipped == 29  # every frame accounted
        assert result.last_pts_s == pytest.approx(28 / 25)  # the last one (a P) was shown
    assert decoding_all.frames_decoded == 29 and decoding_all.frames_skipped == 0
    # Behind from the second frame on: most B frames (3 of 4) are never decoded.
    assert skipping.frames_skipped >= 12
    assert skipping.frames_decoded <= 29 - 12
    # What was shown came in presentation order, each frame at its own exact time.
    assert shown == sorted(shown) and len(set(shown)) == len(shown)
    assert all(abs(t * 25 - round(t * 25)) < 1e-6 for t in shown)
    assert shown[-1] == pytest.approx(28 / 25)


def test_a_looping_slow_player_skipping_frames_goes_on_and_stops_in_time(
    server: XvfbServer, tmp_path: Path
) -> None:
    frames = [noise(64, 48, seed, block=4) for seed in range(9)]
    clip = write_video(tmp_path / "b_qs4x3a0.75.mp4", frames, fps=25, options=NONREF_B_FRAMES)
    started = time.monotonic()
    result, shown = play_slowly(clip, skip_nonref=True, loop=True, seconds=2.0)
    assert time.monotonic() - started < 15  # no hang at the loop point
    assert result.stop == "seconds" and result.error is None
    assert result.frames_skipped > 0
    assert shown == sorted(shown) and len(set(shown)) == len(shown)  # across the loops
    assert shown[-1] > 9 / 25  # past the first pass


class FrameClock:
    """The player's clock, driven by its frame loop: each tick (``on_tick``, called once
    per crossfade frame) moves it one frame of :data:`~lfd.playback.player.FADE_FPS`, so a
    fade's blend weights follow the frames shown, not how fast a loaded machine shows
    them. Only ``lfd.playback.player`` reads it (its module global ``time``)."""

    def __init__(self, fps: float) -> None:
        self.now, self.step, self.ticks = time.monotonic(), 1.0 / fps, 0

    def monotonic(self) -> float:
        return self.now

    def tick(self) -> None:
        self.ticks += 1
        self.now += self.step

    def __getattr__(self, name: str) -> Any:
        return getattr(time, name)


@pytest.mark.parametrize("interlacer", ["gpu", "cpu"])
def test_crossfade_blends_into_the_next_item(
    server: XvfbServer, tmp_path: Path, interlacer: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    import lfd.playback.player as player_module

    clock = FrameClock(player_module.FADE_FPS)
    monkeypatch.setattr(player_module, "time", clock)
    profile = small_profile()
    params = render_parameters(profile)
    first, second = noise(64, 48, 21), noise(64, 48, 22)
    paths = [write_image(tmp_path / f"{n}_qs4x3a0.75.png", q) for n, q in ((1, first), (2, second))]
    a = interlace(first, params, LAYOUT).astype(int)
    b = interlace(second, params, LAYOUT).astype(int)
    stop = threading.Event()
    half = round(player_module.FADE_FPS)  # frames in 1 s, half of the 2 s fade

    def halfway_stop() -> None:
        clock.tick()
        if clock.ticks >= half:
            stop.set()

    with open_window() as window:
        player = Player(window, profile, interlacer=interlacer)
        player.play(open_media(paths[0], panel_size=PANEL_SIZE), frames=1)
        # Stopped half-way through a 2 s crossfade (by its own frames): a blend is shown.
        halfway = player.play(
            open_media(paths[1], panel_size=PANEL_SIZE),
            transition=2.0,
            stop=stop,
            on_tick=halfway_stop,
        )
        middle = player.capture().astype(int)
        clock.ticks = 0
        result = player.play(
            open_media(paths[1], panel_size=PANEL_SIZE),
            frames=1,
            transition=0.21,  # 12.6 frames at 60 fps: no weight lands on 1.0 by rounding
            on_tick=clock.tick,
        )
        final = player.capture()
        player.release()
    assert halfway.stop == "stop" and halfway.frames_presented == half
    # The last frame shown was frame half - 1 of the fade: weight (half - 1) / 120 of b,
    # each subpixel within a code of that blend (rounding; the shader's own arithmetic).
    weight = (half - 1) / (2.0 * player_module.FADE_FPS)
    assert np.mean(np.abs(middle - (a + (b - a) * weight)) <= 1.0) > 0.999
    assert np.mean(middle != b) > 0.2 and np.mean(middle != a) > 0.2
    # 0.21 s at FADE_FPS: 13 blended frames (weights 0 .. 12/12.6), then the item itself.
    assert result.frames_presented == math.ceil(0.21 * player_module.FADE_FPS) + 1
    assert share_differing(final, b.astype(np.uint8)) <= GPU_TOLERANCE


def test_a_still_idles_and_stops_on_request(server: XvfbServer, tmp_path: Path) -> None:
    path = write_image(tmp_path / "panel.png", noise(*PANEL_SIZE, 30))
    stop = threading.Event()
    with open_window() as window:
        player = Player(window, small_profile(), interlacer="cpu")
        threading.Timer(1.0, stop.set).start()
        cpu_before, started = time.process_time(), time.monotonic()
        result = player.play(open_media(path, panel_size=PANEL_SIZE), stop=stop)
        cpu_used, elapsed = time.process_time() - cpu_before, time.monotonic() - started
        assert np.array_equal(player.capture(), noise(*PANEL_SIZE, 30))
    assert result.stop == "stop" and result.frames_presented == 1
    assert 0.9 <= elapsed < 5
    assert cpu_used < 0.3 * elapsed, f"a still used {cpu_used:.2f} s of CPU in {elapsed:.2f} s"


def test_rgbd_input_shows_the_converters_views(server: XvfbServer, tmp_path: Path) -> None:
    from conversion.inputs import split_rgbd
    from conversion.pipeline import convert

    profile = small_profile()
    frame = rgbd_frame(32, 24, 40)
    path = write_image(tmp_path / "photo.png", frame)
    colour, depth = split_rgbd(frame)
    conversion = convert(colour, profile=profile, depth=depth, tone=False)
    expected = interlace_reference(conversion.quilt, render_parameters(profile), conversion.layout)
    with open_window() as window:
        player = Player(window, profile, interlacer="cpu")
        source = open_media(path, panel_size=PANEL_SIZE)
        assert source.kind == "rgbd"
        player.play(source, frames=1)
        captured = player.capture()
        player.release()
    assert np.array_equal(captured, expected)


def test_rgbd_on_the_gpu_interlaces_the_gpu_renderers_views(
    server: XvfbServer, tmp_path: Path
) -> None:
    from conversion.render.gpu_mesh import GpuRgbdRenderer, fit_frame, rgbd_geometry

    profile = small_profile()
    frame = rgbd_frame(36, 24, 41)  # colour 36x24: cropped to the 0.75 view aspect, 18x24
    path = write_image(tmp_path / "photo.png", frame)
    with open_window() as window:
        assert Player(window, profile).rgbd_renderer == "cpu"  # llvmpipe: the CPU is faster
        player = Player(window, profile, interlacer="gpu", rgbd_renderer="gpu")
        player.play(open_media(path, panel_size=PANEL_SIZE), frames=1)
        captured = player.capture()
        player.release()
        # The same frame by hand: split, fitted to the 16x16 tiles as the converter does.
        geometry = rgbd_geometry(profile)
        colour, codes = fit_frame(frame[:, :36], frame[:, 36:, 1], geometry)
        assert colour.shape == (16, 16, 3)
        renderer = GpuRgbdRenderer(LAYOUT)
        renderer.render(colour, codes, geometry=geometry)
        quilt = renderer.read_quilt()
        renderer.release()
    expected = interlace_reference(quilt, render_parameters(profile), LAYOUT)
    assert quilt.any()
    assert share_differing(captured, expected) <= GPU_TOLERANCE


def test_an_unplugged_monitor_raises_and_a_new_window_works(
    server: XvfbServer, tmp_path: Path
) -> None:
    path = write_image(tmp_path / "panel.png", noise(*PANEL_SIZE, 50))
    unplug = threading.Timer(
        0.5,
        lambda: subprocess.run(
            ["xrandr", "--delmonitor", "RIGHT"], env=server.env, check=True, timeout=30
        ),
    )
    window = open_window()
    window.open()
    player = Player(window, small_profile(), interlacer="cpu")
    unplug.start()
    started = time.monotonic()
    with pytest.raises(WindowLostError, match=r"monitor RIGHT .* went away") as caught:
        player.play(open_media(path, panel_size=PANEL_SIZE), seconds=30)
    unplug.join()
    assert time.monotonic() - started < 5
    assert isinstance(caught.value, ConnectionError)
    player.release()
    window.close()
    assert not window.is_open
    # The kiosk's recovery: a new window on a monitor that exists, a new player.
    with PanelWindow(select_monitor(list_monitors(), "LEFT")) as again:
        replacement = Player(again, small_profile(), interlacer="cpu")
        replacement.play(open_media(path, panel_size=PANEL_SIZE), frames=1)
        assert np.array_equal(replacement.capture(), noise(*PANEL_SIZE, 50))


def test_quilt_layouts_of_the_gpu_slots_may_differ(server: XvfbServer, tmp_path: Path) -> None:
    # Two quilts of different layouts, crossfaded on the GPU, then each shown alone.
    profile = small_profile()
    params = render_parameters(profile)
    wide = noise(96, 48, 60)
    path_a = write_image(tmp_path / "a_qs4x3a0.75.png", noise(64, 48, 61))
    path_b = write_image(tmp_path / "b_qs6x2a0.75.png", wide)
    with open_window() as window:
        player = Player(window, profile, interlacer="gpu")
        player.play(open_media(path_a, panel_size=PANEL_SIZE), frames=1)
        player.play(open_media(path_b, panel_size=PANEL_SIZE), frames=1, transition=0.1)
        captured = player.capture()
        player.release()
    expected = interlace_reference(wide, params, QuiltLayout(6, 2, 96, 48, 0.75))
    assert share_differing(captured, expected) <= GPU_TOLERANCE
