"""The kiosk: a playlist on the panel for months, through edits, broken files and unplugged cables.

Frames are drawn by :class:`lfd.playback.player.Player` (the GPU or CPU interlacer, RGB-D,
crossfades, the statistics of ``lfd play``). The kiosk hands each :meth:`Player.play` an
``on_tick`` callback (:class:`_LoopTick`) that the player's frame loop calls on every
frame of a video and every 50 ms of a still; that call runs the kiosk's housekeeping: it feeds
the watchdog (:class:`~lfd.kiosk.notify.Heartbeat`), fingerprints the playlist (every
``reload_poll_s``), rewrites the statistics file (every ``stats_every_s``) and honours
SIGTERM/SIGINT and ``--seconds``. So one loop keeps everything moving, and when it hangs the
watchdog pings stop and systemd restarts the kiosk. Two things run on threads of their own:
the panel check (USB/serial probing, which may wait on reply timeouts) and the opening of
each item (the loop ticks meanwhile, below).

Behaviour, item by item:

- an item is opened (:func:`lfd.playback.sources.open_media`) while the previous frame stays
  on screen, so there is no black frame between items, nor on a hot reload. Opening (file
  probing, classification, the first decode of a video) runs on a worker thread
  (:class:`_MediaOpening`) while the loop keeps ticking (watchdog, signals, monitor checks,
  window events; GL stays on this thread), for at most ``open_timeout_s`` real seconds
  (``--open-timeout``, :data:`DEFAULT_OPEN_TIMEOUT_S`): an item that takes longer is skipped
  as broken, and the source its worker returns late is closed by the worker itself;
- a broken item (missing, corrupt, unsupported, a FIFO or device, a stream that breaks) is
  skipped; its one-line reason is logged when it first appears and again only when it changes
  (or clears), never once per loop;
- an edited playlist, or an added, changed or removed file, is picked up at the next item
  boundary (a ``stat`` of each file, no reading, no extra dependency); a playlist edit that
  does not parse is logged once and the previous list keeps playing;
- when the panel's monitor goes away (the window's ``check_monitor`` raises
  :class:`~lfd.output.window.WindowLostError`) the window closes and the kiosk waits, polling
  RandR every :data:`MONITOR_POLL_S`; when the monitor returns (anywhere on the desktop) a
  new window opens there and the interrupted item plays again from its start.

Logs are one line per state change, ``lfd kiosk: <event>`` on stderr (journald keeps them),
never one per frame.

Public API
----------
- :class:`KioskOptions`, :class:`Kiosk` (:meth:`Kiosk.run`), :class:`ItemRecord`.
- :func:`choose_profile`: the profile by the detected panel's serial, else ``--profile``.
"""

from __future__ import annotations

import json
import math
import os
import signal
import stat
import sys
import threading
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

from lfd.errors import DeviceNotFoundError, InputError, LfdError
from lfd.kiosk.notify import Heartbeat, Notifier
from lfd.kiosk.playlist import (
    DEFAULT_STILL_SECONDS,
    Playlist,
    PlaylistItem,
    Signature,
    load_playlist,
    playlist_signature,
)
from lfd.kiosk.service import write_text_atomically
from lfd.playback.stats import PlaybackStats

__all__ = ["DEFAULT_OPEN_TIMEOUT_S", "ItemRecord", "Kiosk", "KioskOptions", "choose_profile"]

#: How often the panel's monitor is looked up, seconds (one RandR round trip, ~1 ms).
MONITOR_POLL_S = 0.25
#: Longest sleep of the loop while it waits with nothing to present, seconds (bounds the
#: reaction time to signals and the watchdog).
WAIT_STEP_S = 0.05
#: The environment variable that compresses item durations (a testing aid, like --time-scale).
TIME_SCALE_ENV = "LFD_KIOSK_TIME_SCALE"
#: Largest accepted time compression.
MAX_TIME_SCALE = 10_000.0
#: Longest one item may take to open (probe, classify, decode a video's first frame), real
#: seconds (not time-scaled); beyond it the item is skipped as broken. Generous: opening a
#: reloaded video took 4.8 s at load 17 on 2 cores (session 5), and the watchdog is fed
#: while an item opens, so only a file that never finishes opening (a hung network mount,
#: a decoder caught in a loop) reaches it.
DEFAULT_OPEN_TIMEOUT_S = 60.0


@dataclass(frozen=True, slots=True)
class KioskOptions:
    """What ``lfd kiosk`` was asked to do.

    Attributes
    ----------
    playlist
        The playlist file or folder.
    profile
        ``--profile`` (file, serial, model id), used when the store has no profile for the
        detected panel; None: the detected panel's.
    display
        ``auto`` (the detected panel's monitor, else the one monitor of the panel's size), a
        monitor name or an index.
    seconds
        Stop after this many real seconds; None: run until stopped.
    stats_path
        Where the statistics JSON is rewritten (atomically) every ``stats_every_s`` and at exit.
    cpu
        Interlace on the CPU (the numba interlacer).
    gpu
        Interlace with the GPU shader even under a software rasteriser (neither: the
        player's ``"auto"``, the CPU under llvmpipe, the shader on a hardware GPU).
    time_scale
        Divide every item duration by this (a testing aid: 10 plays 30 min of playlist in 3).
    ports, emulate
        Extra panel URLs to probe, emulated panels to attach (as ``lfd detect`` takes them).
    reload_poll_s, panel_poll_s, stats_every_s
        Real seconds between playlist fingerprints, panel checks and statistics rewrites.
    fast_decode
        Decode videos without the deblocking filter (``--fast-decode``; the player's
        ``fast_decode``); a playlist item's own ``fast_decode`` wins.
    open_timeout_s
        Longest an item may take to open, real seconds (:data:`DEFAULT_OPEN_TIMEOUT_S`).
    """

    playlist: Path
    profile: str | None = None
    display: str = "auto"
    seconds: float | None = None
    stats_path: Path | None = None
    cpu: bool = False
    gpu: bool = False
    time_scale: float = 1.0
    ports: tuple[str, ...] = ()
    emulate: tuple[str, ...] = ()
    reload_poll_s: float = 2.0
    panel_poll_s: float = 5.0
    stats_every_s: float = 5.0
    fast_decode: bool = False
    open_timeout_s: float = DEFAULT_OPEN_TIMEOUT_S


@dataclass
class ItemRecord:
    """What happened to one playlist entry (a row of the statistics file)."""

    source: str
    times_shown: int = 0
    error: str | None = None

    def as_dict(self) -> dict[str, Any]:
        """The JSON row: ``source``, ``times_shown``, ``error``."""
        return {"source": self.source, "times_shown": self.times_shown, "error": self.error}


class _Stop(Exception):
    """Raised inside the frame loop when the kiosk must stop (signal, --seconds)."""


# --------------------------------------------------------------------------- profile


def choose_profile(
    requested: str | None,
    *,
    ports: tuple[str, ...] = (),
    emulate: tuple[str, ...] = (),
    log: Callable[[str], None],
) -> tuple[Any, Any]:
    """The profile to play for, and the detected panel (or None).

    Order: the user store's profile for the detected panel's serial; else ``requested``
    (``--profile``; a serial without a stored profile gives its model's template, with a
    logged warning); else the calibration read from the detected panel itself.

    Raises
    ------
    DeviceNotFoundError
        No panel detected and no ``--profile``, or several panels and no ``--profile``.
    ProfileError
        ``--profile`` names nothing, or an invalid file.
    """
    from lfd.device import detect_panels
    from lfd.emulation.spec import attach_emulated_panels
    from lfd.profiles import resolve_profile
    from lfd.profiles.store import ProfileStore

    attach_emulated_panels(list(emulate))
    panels = [p for p in detect_panels(extra_urls=ports) if p.reading is not None]
    panel = panels[0] if len(panels) == 1 else None
    if len(panels) > 1 and requested is None:
        serials = ", ".join(str(p.reading.profile.identity.serial) for p in panels)
        raise DeviceNotFoundError(
            f"several panels are attached ({serials}): choose one with --profile and --display"
        )
    if panel is not None:
        serial = panel.reading.profile.identity.serial
        store = ProfileStore()
        if serial and serial in store:
            log(f"profile: {serial} from the store (detected panel {panel.url})")
            return store.load(serial), panel
    if requested is not None:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            profile = resolve_profile(requested)
        for warning in caught:
            log(f"warning: {warning.message}")
        log(f"profile: {requested} (--profile)")
        return profile, panel
    if panel is not None:
        serial = panel.reading.profile.identity.serial
        log(f"profile: the calibration read from panel {serial} ({panel.url}); not in the store")
        return panel.reading.profile, panel
    raise DeviceNotFoundError(
        "no panel detected and no --profile: attach the panel, or name its profile "
        "(a file, serial or model id)"
    )


class _PanelWatch:
    """Which panels are attached, checked on a thread (probing may wait on reply timeouts)."""

    def __init__(self, ports: tuple[str, ...], interval: float, log: Callable[[str], None]):
        self.ports, self.interval, self.log = ports, interval, log
        self.present: set[str] | None = None
        self.changes = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="lfd-kiosk-panels", daemon=True)

    def start(self, initial: set[str]) -> None:
        self.present = set(initial)
        self._thread.start()

    def _check(self) -> set[str]:
        from lfd.device import detect_panels

        found = detect_panels(extra_urls=self.ports, find_monitors=False)
        return {
            str(p.reading.profile.identity.serial or p.url) for p in found if p.reading is not None
        }

    def _run(self) -> None:
        while not self._stop.wait(self.interval):
            try:
                now = self._check()
            except LfdError as error:  # a probe that fails is "not there", said once
                now = set()
                del error
            before = self.present or set()
            for serial in sorted(before - now):
                self.changes += 1
                self.log(f"panel {serial} unplugged; playing on with its profile")
            for serial in sorted(now - before):
                self.changes += 1
                self.log(f"panel {serial} plugged in")
            self.present = now

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=10)


# --------------------------------------------------------------------------- monitor


class _MonitorWatch:
    """Finds the panel's monitor again and again: by name, or by the panel's size for auto."""

    def __init__(self, display: str, panel_size: tuple[int, int], preferred: str | None):
        self.display = display
        self.panel_size = panel_size
        self.preferred = preferred
        self.name: str | None = None

    def find(self) -> Any:
        """The monitor now, or None when it is not on the desktop."""
        from lfd.output.screens import list_monitors, list_randr_monitors, select_monitor

        monitors = list_randr_monitors()
        if monitors is None:  # no RandR 1.5 (not X11): no hot-plug, ask the platform
            monitors = list_monitors()
        if not monitors:
            return None
        names = [self.name, self.preferred] if self.display == "auto" else [self.display]
        for name in names:
            if name is None:
                continue
            try:
                return select_monitor(monitors, name, image_size=self.panel_size)
            except DeviceNotFoundError:
                continue
        if self.display != "auto":
            return None
        try:
            return select_monitor(monitors, "auto", image_size=self.panel_size)
        except DeviceNotFoundError:
            return None


# --------------------------------------------------------------------------- the kiosk


class _LoopTick:
    """The ``on_tick`` callback and ``stop`` event handed to :meth:`Player.play`.

    The player calls it on every iteration of its frame loop (each frame of a video, every
    50 ms of a still), so this is where the kiosk's housekeeping runs: the watchdog is fed
    by the player's own progress, and a hung frame loop stops feeding it. A stop the
    housekeeping asks for (a signal, ``--seconds``) sets :attr:`stop`, which ends the item.
    """

    def __init__(self, kiosk: Kiosk) -> None:
        self.kiosk = kiosk
        self.stop = threading.Event()
        self.reason: str | None = None

    def __call__(self) -> None:
        if self.reason is not None:
            return
        try:
            self.kiosk._tick()
        except _Stop as stop:
            self.reason = str(stop)
            self.stop.set()


class _MediaOpening:
    """One item's :func:`~lfd.playback.sources.open_media` on a worker thread.

    The loop starts it, keeps ticking while :meth:`wait` says it is not done, then either
    :meth:`take` s the result or :meth:`abandon` s it (time limit, stop, monitor loss). Who
    gets the source is decided under one lock, so it is closed exactly once whatever the
    order: a source the worker returns after :meth:`abandon` is closed by the worker.

    Parameters
    ----------
    path
        The item's file (names the thread).
    opener
        Opens it: ``open_media`` with the item's arguments bound.
    """

    def __init__(self, path: Path, opener: Callable[[], Any]) -> None:
        self.started = time.monotonic()
        self._opener = opener
        self._lock = threading.Lock()
        self._done = threading.Event()
        self._source: Any = None
        self._error: BaseException | None = None
        self._abandoned = False
        # A daemon: a worker stuck in a file that never opens must not keep the kiosk alive.
        self._thread = threading.Thread(
            target=self._run, name=f"lfd-kiosk-open:{path.name}", daemon=True
        )
        self._thread.start()

    def _run(self) -> None:
        source: Any = None
        error: BaseException | None = None
        try:
            source = self._opener()
        except BaseException as caught:  # handed to the loop, which decides what it means
            error = caught
        with self._lock:
            late = source if self._abandoned else None
            if not self._abandoned:
                self._source, self._error = source, error
        self._done.set()
        if late is not None:
            late.close()

    @property
    def running(self) -> bool:
        """Whether the worker is still opening."""
        return not self._done.is_set()

    def wait(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` seconds for the open to finish; whether it has."""
        return self._done.wait(timeout_s)

    def take(self) -> Any:
        """The opened source, now the caller's to close; re-raises what opening raised.

        Only after :meth:`wait` returned True.
        """
        with self._lock:
            source, error = self._source, self._error
            self._source, self._error, self._abandoned = None, None, True
        if error is not None:
            raise error
        return source

    def abandon(self) -> None:
        """Give the result up: closed now if it is there, else by the worker when it comes."""
        with self._lock:
            self._abandoned = True
            source, self._source, self._error = self._source, None, None
        if source is not None:
            source.close()


class Kiosk:
    """A playlist on the panel until stopped.

    Parameters
    ----------
    options
        What to play and where.
    log
        Receives each event line without the ``lfd kiosk:`` prefix (default: stderr).
    notifier
        Where systemd messages go (default: ``$NOTIFY_SOCKET``).
    """

    def __init__(
        self,
        options: KioskOptions,
        *,
        log: Callable[[str], None] | None = None,
        notifier: Notifier | None = None,
    ) -> None:
        self.options = options
        self._emit = log
        self.notifier = notifier or Notifier()
        self.heartbeat = Heartbeat(self.notifier)
        self.records: dict[str, ItemRecord] = {}
        self.events: list[str] = []
        self.scale = _time_scale(options.time_scale)
        self.started = time.monotonic()
        # --seconds counts from the moment the window is up (not from start-up).
        self._playing_since = self.started
        self.stop_reason: str | None = None
        self.monitor_returns: list[float] = []
        self.reload_latencies: list[float] = []
        self.playlist: Playlist | None = None
        self.stats: Any = None
        self.profile: Any = None
        self._signature: Signature = ()
        self._refused_signature: Signature | None = None
        self._pending_reload: float | None = None
        # (wall-clock time of the edit, frames presented when the new list took over)
        self._pending_effect: tuple[float, int] | None = None
        # (monotonic time the monitor was seen again, frames presented then)
        self._pending_return: tuple[float, int] | None = None
        self._window: Any = None
        self._player: Any = None
        self._monitor: Any = None
        self._last_poll = {"reload": 0.0, "stats": 0.0}
        self._stop_requested: str | None = None
        self._nothing_playable_logged = False
        self._stats_problem: str | None = None
        # Opens that outlived the time limit and still run, by source: not started again
        # while they run, so a file that never opens costs one thread, not one per pass.
        self._late_opens: dict[str, _MediaOpening] = {}

    # -- logging and stats

    def log(self, event: str) -> None:
        """One state change: ``lfd kiosk: <event>`` on stderr, and STATUS= to systemd."""
        event = " ".join(event.split())
        self.events.append(event)
        if self._emit is not None:
            self._emit(event)
        else:
            sys.stderr.write(f"lfd kiosk: {event}\n")
            sys.stderr.flush()
        self.notifier.status(event[:200])

    def _record(self, item: PlaylistItem) -> ItemRecord:
        key = str(item.source)
        if key not in self.records:
            self.records[key] = ItemRecord(key)
        return self.records[key]

    def _set_error(self, item: PlaylistItem, problem: str | None) -> None:
        record = self._record(item)
        if problem == record.error:
            return
        if problem is None:
            self.log(f"{item.source.name} plays again")
        else:
            self.log(f"skipping {item.source.name}: {problem}")
        record.error = problem

    def stats_dict(self) -> dict[str, Any]:
        """The statistics file's content (see docs/kiosk.md)."""
        current = [str(item.source) for item in self.playlist.items] if self.playlist else []
        frames = self.stats.as_dict() if self.stats is not None else {}
        # The player's "items" (a count) becomes "items_played"; "items" is the list.
        frames["items_played"] = frames.pop("items", 0)
        return {
            "playlist": str(self.options.playlist),
            "uptime_s": round(time.monotonic() - self.started, 2),
            "time_scale": self.scale,
            **frames,
            # Every item of the current list, in order, once (not yet played: times_shown 0).
            "items": [
                self.records.setdefault(key, ItemRecord(key)).as_dict()
                for key in dict.fromkeys(current)
            ],
            "monitor": {
                "name": getattr(self._monitor, "name", None),
                "present": self._window is not None,
                "returns": len(self.monitor_returns),
                "return_to_pixels_ms": [round(v * 1000, 1) for v in self.monitor_returns[-20:]],
            },
            "reloads": len(self.reload_latencies),
            "edit_to_effect_ms": [round(v * 1000, 1) for v in self.reload_latencies[-20:]],
            "stopped": self.stop_reason,
        }

    def write_stats(self) -> None:
        """Rewrite ``--stats`` atomically (never raises: a full disk must not stop the show)."""
        if self.options.stats_path is None:
            return
        try:
            write_text_atomically(
                self.options.stats_path, json.dumps(self.stats_dict(), indent=2) + "\n"
            )
        except OSError as error:
            problem = f"cannot write the statistics file: {error.strerror or error}"
            if problem != self._stats_problem:  # once per change, not every few seconds
                self.log(problem)
            self._stats_problem = problem
        else:
            if self._stats_problem is not None:
                self.log("the statistics file is written again")
            self._stats_problem = None

    # -- the loop's housekeeping

    def _tick(self) -> None:
        """Everything the frame loop does besides frames (called by the player's loop)."""
        if self._stop_requested is not None:
            raise _Stop(self._stop_requested)
        now = time.monotonic()
        if self.options.seconds is not None and now - self._playing_since >= self.options.seconds:
            raise _Stop("time limit")
        self.heartbeat.beat()
        presented = self.stats.frames_presented if self.stats is not None else 0
        if self._pending_effect is not None and presented > self._pending_effect[1]:
            latency = time.time() - self._pending_effect[0]
            self._pending_effect = None
            self.reload_latencies.append(latency)
            self.log(f"the edit took effect {latency * 1000:.0f} ms after the file changed")
        if self._pending_return is not None and presented > self._pending_return[1]:
            latency = now - self._pending_return[0]
            self._pending_return = None
            self.monitor_returns.append(latency)
            self.log(
                f"pixels on monitor {self._monitor.name} {latency * 1000:.0f} ms after it returned"
            )
        if now - self._last_poll["reload"] >= self.options.reload_poll_s:
            self._last_poll["reload"] = now
            self._check_playlist()
        if now - self._last_poll["stats"] >= self.options.stats_every_s:
            self._last_poll["stats"] = now
            self.write_stats()

    def _wait(self, seconds: float) -> None:
        """Keep the loop alive for ``seconds`` without presenting (nothing to show, no monitor)."""
        deadline = time.monotonic() + seconds
        while (remaining := deadline - time.monotonic()) > 0:
            self._tick()
            if self._window is not None:
                self._window.poll(min(WAIT_STEP_S, remaining))
            else:
                time.sleep(min(WAIT_STEP_S, remaining))

    # -- the window and monitor hot-plug

    def _open_window(self, monitor: Any) -> None:
        from lfd.output.window import PanelWindow
        from lfd.playback.player import Player

        window = PanelWindow(monitor, title="lfd kiosk")
        window.open()
        try:
            interlacer = "cpu" if self.options.cpu else "gpu" if self.options.gpu else "auto"
            player = Player(
                window, self.profile, interlacer=interlacer, fast_decode=self.options.fast_decode
            )
        except BaseException:
            window.close()
            raise
        for note in player.notes:
            self.log(note)
        # One set of statistics for the whole run, whichever window and player drew.
        if self.stats is None:
            self.stats = PlaybackStats()
        self.stats.interlacer, self.stats.renderer = player.stats.interlacer, player.stats.renderer
        player.stats = self.stats
        self._window, self._player, self._monitor = window, player, monitor
        self._watch.name = monitor.name

    def _close_window(self) -> None:
        player, self._player = self._player, None
        window, self._window = self._window, None
        try:
            if player is not None:
                player.release()
        finally:
            if window is not None:
                window.close()

    def _wait_for_monitor(self, why: str) -> None:
        self._close_window()
        self.log(why)
        lost = time.monotonic()
        while True:
            monitor = self._watch.find()
            if monitor is not None:
                seen = time.monotonic()
                try:
                    self._open_window(monitor)
                except LfdError as error:
                    self.log(f"monitor {monitor.name} is back but no window opens: {error}")
                    self._wait(2.0)
                    continue
                presented = self.stats.frames_presented
                self._pending_return = (seen, presented)
                self.log(f"monitor {monitor.describe()} is back after {seen - lost:.1f} s")
                return
            self._wait(MONITOR_POLL_S)

    # -- hot reload

    def _check_playlist(self) -> None:
        signature = playlist_signature(self.options.playlist, self.playlist)
        unseen = signature not in (self._signature, self._refused_signature)
        if unseen and self._pending_reload is None:
            self._pending_reload = _change_time(self._signature, signature)

    def _apply_reload(self) -> None:
        if self._pending_reload is None:
            return
        changed_at, self._pending_reload = self._pending_reload, None
        signature = playlist_signature(self.options.playlist, self.playlist)
        try:
            playlist = load_playlist(self.options.playlist)
        except LfdError as error:
            self._refused_signature = signature
            self.log(f"playlist edit refused, the previous list plays on: {error}")
            return
        self.playlist = playlist
        self._signature = playlist_signature(self.options.playlist, playlist)
        self._refused_signature = None
        presented = self.stats.frames_presented if self.stats is not None else 0
        self._pending_effect = (changed_at, presented)
        self.log(f"the playlist or its files changed: reloaded, {len(playlist.items)} items")

    # -- items

    def _play_item(self, item: PlaylistItem) -> bool:
        """Play one entry (again from its start after a monitor loss); False when skipped."""
        from lfd.output.window import WindowLostError

        while True:
            if self._player is None:
                self._wait_for_monitor("the panel's monitor is not on the desktop; waiting for it")
            try:
                return self._play_item_once(item)
            except WindowLostError as error:
                self._wait_for_monitor(f"{error}; waiting for it to return")

    def _play_item_once(self, item: PlaylistItem) -> bool:
        if item.kind is None:
            self._set_error(item, "not a playable file (unknown extension)")
            return False
        problem = _not_a_regular_file(item.source)
        if problem is not None:  # a FIFO or a device would block the decoder, not fail
            self._set_error(item, problem)
            return False
        from lfd.output.window import WindowLostError

        source = self._open_source(item)
        if source is None:
            return False
        self._player.fast_decode = (
            self.options.fast_decode if item.fast_decode is None else item.fast_decode
        )
        shown = False
        tick = _LoopTick(self)
        try:
            with source:
                for play in range(item.plays if source.is_video else 1):
                    transition = item.transition.seconds / self.scale if play == 0 else 0.0
                    result = self._player.play(
                        source,
                        seconds=self._item_seconds(item, source),
                        stop=tick.stop,
                        on_tick=tick,
                        transition=transition if item.transition.kind == "crossfade" else None,
                    )
                    if result.frames_presented and not shown:
                        shown = True
                        self._record(item).times_shown += 1
                    if result.stop in ("SIGINT", "SIGTERM"):
                        raise _Stop(result.stop)
                    if tick.reason is not None:
                        raise _Stop(tick.reason)
                    if result.error is not None:
                        self._set_error(item, f"the stream broke: {result.error}")
                        return shown
        except WindowLostError:
            raise
        except (LfdError, OSError, ValueError) as error:
            self._set_error(item, _one_line(error))
            return shown
        if shown:
            self._set_error(item, None)
        return shown

    def _open_source(self, item: PlaylistItem) -> Any:
        """The item's :class:`~lfd.playback.sources.MediaSource`, opened on a worker thread
        while the loop keeps ticking; None (and the item's error set) when it cannot open
        or takes longer than ``open_timeout_s``.

        Raises
        ------
        _Stop
            A stop request or ``--seconds`` while it opens (the open is abandoned).
        WindowLostError
            The monitor went away while it opened (the open is abandoned; the item opens
            again once the monitor is back).
        """
        from functools import partial

        from lfd.playback.sources import open_media

        key = str(item.source)
        limit = self.options.open_timeout_s
        too_slow = f"opening took longer than {limit:g} s (--open-timeout)"
        self._late_opens = {k: o for k, o in self._late_opens.items() if o.running}
        if key in self._late_opens:
            self._set_error(item, too_slow)
            return None
        opening = _MediaOpening(
            item.source,
            partial(
                open_media,
                item.source,
                quilt=(*item.quilt, item.aspect) if item.quilt else None,
                rgbd_side="right" if item.rgbd else None,
                panel_size=self.panel_size,
            ),
        )
        taken = False
        try:
            # Wait on the worker itself (an open that takes 5 ms costs 5 ms, not a tick), and
            # between waits do what the frame loop does: housekeeping, the monitor, events.
            while not opening.wait(WAIT_STEP_S):
                self._tick()
                if self._window is not None:
                    self._window.check_monitor()
                    self._window.poll(0.0)
                if time.monotonic() - opening.started >= limit:
                    self._late_opens[key] = opening
                    self._set_error(item, too_slow)
                    return None
            taken = True
            try:
                return opening.take()
            except (LfdError, OSError, ValueError) as error:
                self._set_error(item, _one_line(error))
                return None
        finally:
            if not taken:
                opening.abandon()

    def _item_seconds(self, item: PlaylistItem, source: Any) -> float | None:
        if not source.is_video:
            return (item.seconds or DEFAULT_STILL_SECONDS) / self.scale
        if item.seconds is not None:
            return item.seconds / self.scale
        if self.scale != 1.0 and source.duration_s:
            return source.duration_s / self.scale
        return None

    # -- run

    def _install_signals(self) -> dict[int, Any]:
        if threading.current_thread() is not threading.main_thread():
            return {}

        def handler(signum: int, frame: FrameType | None) -> None:
            self._stop_requested = signal.Signals(signum).name

        return {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}

    def request_stop(self, reason: str = "stop requested") -> None:
        """Ask the loop to stop at its next iteration (thread-safe)."""
        self._stop_requested = reason

    def run(self) -> str:
        """Play until stopped.

        Returns
        -------
        str
            Why it stopped: ``"SIGTERM"``, ``"SIGINT"``, ``"time limit"``, ``"end of
            playlist"`` (one that does not loop) or the reason given to :meth:`request_stop`.

        Raises
        ------
        LfdError
            Only for problems at start: an unreadable playlist, no profile, no display.
        """
        from lfd.output.screens import require_graphical_session
        from lfd.profiles import render_parameters

        previous = self._install_signals()
        try:
            require_graphical_session()
            self.playlist = load_playlist(self.options.playlist)
            self._signature = playlist_signature(self.options.playlist, self.playlist)
            self.log(
                f"playlist {self.playlist.path} ({self.playlist.form}, "
                f"{len(self.playlist.items)} items, loop {'on' if self.playlist.loop else 'off'})"
            )
            self.profile, panel = choose_profile(
                self.options.profile,
                ports=self.options.ports,
                emulate=self.options.emulate,
                log=self.log,
            )
            render_parameters(self.profile)  # refuse a profile that cannot render, now
            self.panel_size = (self.profile.panel.width, self.profile.panel.height)
            self._watch = _MonitorWatch(
                self.options.display, self.panel_size, _panel_monitor_name(panel)
            )
            self._panels = _PanelWatch(self.options.ports, self.options.panel_poll_s, self.log)
            initial = set()
            if panel is not None:
                initial.add(str(panel.reading.profile.identity.serial or panel.url))
            self._panels.start(initial)
            return self._run_loop()
        finally:
            self._restore_signals(previous)

    def _run_loop(self) -> str:
        reason = "end of playlist"
        try:
            monitor = self._watch.find()
            if monitor is None:
                self._wait_for_monitor("the panel's monitor is not on the desktop; waiting for it")
            else:
                self._open_window(monitor)
                self.log(
                    f"showing on monitor {monitor.describe()} ({self.stats.interlacer} "
                    f"interlacer, {self.stats.renderer or 'unknown renderer'})"
                )
            assert self.playlist is not None
            self._playing_since = time.monotonic()
            self.notifier.ready(f"playing {self.playlist.name}")
            self._loop()
        except _Stop as stop:
            reason = str(stop)
        finally:
            self.stop_reason = reason
            self.notifier.stopping(f"stopping: {reason}")
            self.log(f"stopping: {reason}")
            self._panels.stop()
            self._close_window()
            self.write_stats()
            self.notifier.close()
        return reason

    def _loop(self) -> None:
        index, shown_in_pass = 0, False
        while True:
            playlist = self.playlist
            assert playlist is not None
            if not playlist.items:
                self._nothing_to_play("the playlist is empty")
                index, shown_in_pass = 0, False
                continue
            if index >= len(playlist.items):
                if not playlist.loop:
                    return
                if not shown_in_pass:
                    self._nothing_to_play("no item of the playlist can be shown")
                index, shown_in_pass = 0, False
                continue
            item = playlist.items[index]
            if self._play_item(item):
                shown_in_pass = True
                self._nothing_playable_logged = False
            self._tick()
            self._apply_reload()
            index = index + 1 if self.playlist is playlist else _next_index(self.playlist, item)

    def _nothing_to_play(self, why: str) -> None:
        if not self._nothing_playable_logged:
            self.log(f"{why}; waiting for the playlist or its files to change")
            self._nothing_playable_logged = True
        # The last frame stays up; the loop keeps ticking (watchdog, signals) until an edit.
        while self._pending_reload is None:
            self._wait(self.options.reload_poll_s)
        self._apply_reload()

    @staticmethod
    def _restore_signals(previous: dict[int, Any]) -> None:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


# --------------------------------------------------------------------------- helpers


def _time_scale(requested: float) -> float:
    text = os.environ.get(TIME_SCALE_ENV)
    scale = requested
    if text and requested == 1.0:
        try:
            scale = float(text)
        except ValueError:
            raise InputError(f"${TIME_SCALE_ENV}={text!r} is not a number") from None
    if not math.isfinite(scale) or not 0 < scale <= MAX_TIME_SCALE:
        raise InputError(f"the time scale must be in (0, {MAX_TIME_SCALE:g}], not {scale!r}")
    return float(scale)


def _change_time(before: Signature, after: Signature) -> float:
    """When the change happened, wall-clock seconds: the newest mtime among the entries that
    changed; now, when what changed was a removal (a deleted file has no mtime left)."""
    old = set(before)
    changed = [key for key in after if key not in old]
    if any(key[3] < 0 for key in changed) or not changed:
        return time.time()
    return max(key[3] for key in changed) / 1e9


def _next_index(playlist: Playlist | None, played: PlaylistItem) -> int:
    if playlist is None:
        return 0
    for position, item in enumerate(playlist.items):
        if item.source == played.source:
            return position + 1
    return 0


def _not_a_regular_file(path: Path) -> str | None:
    """Why ``path`` cannot be an item (missing, a folder, a FIFO or device), or None."""
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        return f"{path}: no such file"
    except OSError as error:
        return f"{path}: {error.strerror or error}"
    if stat.S_ISDIR(mode):
        return f"{path}: is a folder, not a file"
    if not stat.S_ISREG(mode):
        return f"{path}: not a regular file (a device, pipe or socket)"
    return None


def _one_line(error: BaseException) -> str:
    if isinstance(error, OSError) and not isinstance(error, LfdError):
        where = f"{error.filename}: " if error.filename else ""
        return f"{where}{error.strerror or error}"
    return " ".join(str(error).split()) or type(error).__name__


def _panel_monitor_name(panel: Any) -> str | None:
    """The placement monitor (RandR) showing the detected panel's output, else the output's name.

    The output's name is what the kiosk waits for while that monitor is away.
    """
    from lfd.output.screens import list_randr_monitors, panel_monitor_name

    output = getattr(getattr(panel, "monitor", None), "monitor", None)
    if output is None:
        return None
    return panel_monitor_name(panel, list_randr_monitors() or []) or getattr(output, "name", None)
