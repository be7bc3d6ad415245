"""lfd: a toolkit for lenticular light field displays.

The top-level package stays light (no numpy, no OpenCV) so ``lfd --help`` starts fast.
Subpackages:

- :mod:`lfd.profiles`: the display profile model, Looking Glass ``visual.json`` import
  and export, the shipped model library and the per-unit user store.
- :mod:`lfd.cli`: the ``lfd`` command.
- :mod:`lfd.errors`: the error tree.
"""

__version__ = "0.1.0"
