"""Putting pixels on the panel: monitors, and a full-screen window that shows frames 1:1.

- :mod:`lfd.output.screens`: :class:`Monitor`, :func:`list_monitors`, :func:`select_monitor`
  (``--display auto|NAME|INDEX``), :func:`require_graphical_session`.
- :mod:`lfd.output.window`: :func:`show_image`, :class:`PanelWindow` and its GPU passes
  (:class:`BlitPass` now; an interlacing shader pass later), :class:`StopReason`.
- :mod:`lfd.output.image`: :func:`load_panel_image`, :func:`prepare_panel_image` (quilt ->
  interlaced panel image).

Importing this package loads neither GLFW nor PyOpenGL; they load when a window opens.
"""

from lfd.output.screens import (
    Monitor,
    list_monitors,
    require_graphical_session,
    select_monitor,
)

__all__ = ["Monitor", "list_monitors", "require_graphical_session", "select_monitor"]
