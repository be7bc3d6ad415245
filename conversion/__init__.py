"""Content conversion for lenticular light field displays: images, quilts, interlacing.

The package import is light (no numpy, no OpenCV, no numba); each submodule loads
its own dependencies when imported:

- :mod:`conversion.imageio`: read and write PNG/JPEG/WebP/TIFF as RGB arrays (OpenCV).
- :mod:`conversion.quilt`: the quilt layout (``name_qs{cols}x{rows}a{aspect}``), view
  extraction and assembly, folders of views.
- :mod:`conversion.interlace`: quilt -> native panel image, subpixel exact
  (``interlace(quilt, params, layout, method="fast", filter="nearest")``).
- :mod:`conversion.bench_interlace`: the interlacer benchmark (``lfd bench interlace``).
"""
