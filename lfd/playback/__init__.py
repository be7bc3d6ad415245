"""Playing content on the panel in real time: classify inputs, pace frames, count them.

Modules
-------
- :mod:`lfd.playback.sources`: :func:`~lfd.playback.sources.open_media`,
  :func:`~lfd.playback.sources.media_items`, :class:`~lfd.playback.sources.MediaSource`.
- :mod:`lfd.playback.player`: :class:`~lfd.playback.player.Player` (the frame loop),
  :class:`~lfd.playback.player.ItemResult`.
- :mod:`lfd.playback.stats`: :class:`~lfd.playback.stats.PlaybackStats`.
- :mod:`lfd.playback.audio`: :func:`~lfd.playback.audio.open_audio`,
  :class:`~lfd.playback.audio.AudioPlayback` (a video's sound and the clock its frames follow;
  imported only when a video has sound).

The window and its passes are :mod:`lfd.output.window` (``PanelWindow``, ``InterlacePass``,
``WindowLostError``). This package is part of the device layer: it imports ``conversion``
and ``lfd.output``, never the CLI.
"""

from __future__ import annotations

from lfd.playback.player import ItemResult, Player
from lfd.playback.sources import MediaFrame, MediaSource, media_items, open_media
from lfd.playback.stats import PlaybackStats

__all__ = [
    "ItemResult",
    "MediaFrame",
    "MediaSource",
    "PlaybackStats",
    "Player",
    "media_items",
    "open_media",
]
