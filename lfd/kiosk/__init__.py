"""The unattended kiosk behind ``lfd kiosk``: a playlist on the panel, kept running for months.

Modules
-------
- :mod:`lfd.kiosk.playlist`: the four playlist forms (a folder, our ``playlist.json``,
  ``.m3u``/``.m3u8``, the Looking Glass Bridge JSON), validated with capped numbers; the
  cheap fingerprint that drives hot reload.
- :mod:`lfd.kiosk.runner`: the frame loop (items, transitions, hot reload, monitor
  hot-plug, panel checks, statistics, one log line per state change).
- :mod:`lfd.kiosk.notify`: systemd's ``sd_notify`` protocol (READY, STATUS, WATCHDOG,
  STOPPING) over ``$NOTIFY_SOCKET``, with no dependency.
- :mod:`lfd.kiosk.service`: the systemd user unit (``Type=notify``, ``WatchdogSec=``).

Documentation: ``docs/kiosk.md``.
"""
