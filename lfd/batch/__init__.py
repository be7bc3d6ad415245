"""Batch conversion for fleets of panels, on Ray (``lfd batch convert``).

Many pictures and videos, several profiles: each item is converted once per view rig and
interlaced for every profile; outputs are named by a hash of what made them, so a rerun
skips what is done and a killed batch resumes. See ``docs/batch.md``.

Modules:

- :mod:`lfd.batch.items`: inputs (files, folders, globs, CSV/JSON Lines manifests,
  fsspec URLs) to :class:`~lfd.batch.items.BatchItem` values. No Ray.
- :mod:`lfd.batch.work`: one item: :func:`~lfd.batch.work.convert_item`. No Ray.
- :mod:`lfd.batch.runner`: the Ray actor pool and the report:
  :func:`~lfd.batch.runner.batch_convert`.

Public API
----------
- :func:`batch_convert` (lazy), :func:`convert_item` (lazy), :class:`BatchItem` (lazy)
"""

from __future__ import annotations

from typing import Any

__all__ = ["BatchItem", "batch_convert", "convert_item"]


def __getattr__(name: str) -> Any:
    # `import lfd.batch` stays light: Ray, fsspec and the converter load on first use.
    if name == "batch_convert":
        from lfd.batch.runner import batch_convert

        return batch_convert
    if name == "convert_item":
        from lfd.batch.work import convert_item

        return convert_item
    if name == "BatchItem":
        from lfd.batch.items import BatchItem

        return BatchItem
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
