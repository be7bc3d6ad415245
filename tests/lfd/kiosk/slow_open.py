"""``python -m tests.lfd.kiosk.slow_open kiosk ARGS``: the real ``lfd`` CLI with a slow open.

For the kiosk's open-while-ticking tests: :func:`lfd.playback.sources.open_media` is
wrapped so that opening a file whose name is in ``$LFD_TEST_SLOW_OPEN`` (``name:seconds``,
comma-separated) first sleeps that long, then calls the real ``open_media`` (nothing else is
replaced). Each delayed open prints ``slow-open: start NAME T`` and ``slow-open: end NAME T``
on stderr (``T``: ``time.monotonic()``, the same clock in every process on Linux).

Every source the real ``open_media`` returns is followed: at exit, ``$LFD_TEST_OPEN_REPORT``
(a JSON file) lists for each file name how many sources were opened and how many closed,
so a test can check that none was left open (a late result the kiosk gave up on included).
"""

from __future__ import annotations

import atexit
import json
import os
import sys
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any

import conversion.video_io  # noqa: F401 - imported up front: its first import is not the open
import lfd.playback.sources as sources

DELAYS = {
    name: float(seconds)
    for name, _, seconds in (
        entry.partition(":") for entry in os.environ.get("LFD_TEST_SLOW_OPEN", "").split(",")
    )
    if name
}
opened: Counter[str] = Counter()
closed: Counter[str] = Counter()
_lock = threading.Lock()
real_open_media = sources.open_media


def _say(line: str) -> None:
    sys.stderr.write(f"slow-open: {line}\n")
    sys.stderr.flush()


def slow_open_media(path: Any, **options: Any) -> Any:
    """The real ``open_media``, after the delay set for this file's name."""
    name = Path(path).name
    delay = DELAYS.get(name)
    if delay is not None:
        _say(f"start {name} {time.monotonic():.6f}")
        time.sleep(delay)
        _say(f"end {name} {time.monotonic():.6f}")
    source = real_open_media(path, **options)
    real_close = source.close

    def close() -> None:
        with _lock:
            if not getattr(source, "_counted_closed", False):
                source._counted_closed = True
                closed[name] += 1
        real_close()

    source.close = close
    with _lock:
        opened[name] += 1
    return source


def _report() -> None:
    target = os.environ.get("LFD_TEST_OPEN_REPORT")
    if not target:
        return
    with _lock:
        data = {name: {"opened": opened[name], "closed": closed[name]} for name in opened}
    Path(target).write_text(json.dumps(data), encoding="utf-8")


if __name__ == "__main__":
    sources.open_media = slow_open_media
    atexit.register(_report)
    from lfd.cli import main

    sys.exit(main(sys.argv[1:]))
