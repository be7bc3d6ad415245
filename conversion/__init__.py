"""Content conversion for lenticular light field displays: images, quilts, interlacing.

The package import is light (no numpy, no OpenCV, no numba); each submodule loads
its own dependencies when imported:

- :mod:`conversion.imageio`: read and write PNG/JPEG/WebP/TIFF as RGB arrays (OpenCV).
- :mod:`conversion.quilt`: the quilt layout (``name_qs{cols}x{rows}a{aspect}``), view
  extraction and assembly, folders of views.
- :mod:`conversion.interlace`: quilt -> native panel image, subpixel exact
  (``interlace(quilt, params, layout, method="fast", filter="nearest")``).
- :mod:`conversion.bench_interlace`: the interlacer benchmark (``lfd bench interlace``).
- :func:`conversion.convert` (:mod:`conversion.pipeline`): a 2D picture and its depth to a
  quilt and a panel image (the EYE3 converter); :func:`conversion.render_views`: views
  at given camera positions. Loaded on first use.
"""

from __future__ import annotations

from typing import Any

from conversion._numba_cache import configure_numba_cache

# Before any kernel module imports numba: a read-only install needs a writable cache folder.
configure_numba_cache()

__all__ = ["convert", "release_models", "render_views"]


def release_models() -> int:
    """Drop every loaded model (depth, inpainting) and return how many; loads nothing.

    For long-lived processes (a kiosk): the models stay loaded between conversions until
    this is called.
    """
    import sys

    released = 0
    for name in ("conversion.depth.depth_anything", "conversion.inpaint.diffusion"):
        module = sys.modules.get(name)
        if module is not None:
            released += module.release_models()
    return released


def __getattr__(name: str) -> Any:
    # Lazy: `import conversion` stays free of numpy, OpenCV and numba.
    if name in ("convert", "render_views"):
        import importlib

        module = importlib.import_module("conversion.pipeline")
        return getattr(module, name)
    raise AttributeError(f"module 'conversion' has no attribute {name!r}")
