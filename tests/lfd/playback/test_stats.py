"""Playback statistics: bounded memory, and the figures equal a plain computation."""

from __future__ import annotations

import numpy as np
import pytest

from lfd.playback.stats import FRAME_TIME_WINDOW, PlaybackStats


def test_statistics_are_over_the_latest_window_and_memory_is_bounded() -> None:
    rng = np.random.default_rng(3)
    times = np.cumsum(rng.uniform(0.005, 0.05, FRAME_TIME_WINDOW + 2500))
    stats = PlaybackStats()
    for now in times:
        stats.presented(float(now))
    assert stats.frames_presented == len(times)
    assert len(stats._intervals_ms) == FRAME_TIME_WINDOW  # bounded
    recent = np.diff(times)[-FRAME_TIME_WINDOW:] * 1000.0
    assert stats.frame_ms_p99 == pytest.approx(np.percentile(recent, 99))
    assert stats.frame_ms_p50 == pytest.approx(np.percentile(recent, 50))
    assert stats.fps == pytest.approx(len(recent) / (recent.sum() / 1000.0))


def test_a_new_item_starts_a_new_series() -> None:
    stats = PlaybackStats()
    for now in (0.0, 0.1, 0.2):
        stats.presented(now)
    stats.start_item()
    stats.presented(10.0)  # the pause between items is not a frame time
    stats.presented(10.05)
    assert stats.frames_presented == 5
    assert stats.frame_ms_p99 == pytest.approx(np.percentile([100.0, 100.0, 50.0], 99))
    assert stats.fps == pytest.approx(3 / 0.25)
    assert PlaybackStats().fps == 0.0 and PlaybackStats().frame_ms_p50 == 0.0
