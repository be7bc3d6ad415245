"""Quilts: many views of a scene tiled into one image, and their file-name convention.

Conventions (`looking-glass-notes.md` §4.4 and §5.1)
----------------------------------------------------
- **Order**: view 0 is the leftmost camera and sits in the **bottom-left** tile; views
  go right along a tile row, then up to the next row; the top-right tile is the last
  (rightmost) camera (docs.lookingglassfactory.com/keyconcepts/quilts; webxr
  ``getViewport``: ``col = i % cols``, ``row = floor(i / cols)`` with row 0 at the bottom).
- **Tile size**: ``tile_width = width // columns``, ``tile_height = height // rows``.
  When the quilt is not divisible, the unused strip is at the **top** and the **right**
  (HoloPlayCore quilt guide; LKG-Toolkit ``QuiltSettings.ViewPortion*``).
- **Array coordinates**: arrays are ``(rows_px, cols_px, channels)`` with row 0 at the
  **top** of the image, so view 0's tile ends at the last array row.
- **File name**: ``name_qs{cols}x{rows}a{aspect}.ext`` (``hologram_qs8x6a0.75.png``);
  the ``a{aspect}`` part is optional (``scene_qs5x9.png``, as Kitware and horinoh
  accept). The aspect is the width/height of one *view* as displayed, not of the quilt
  texture.

Public API
----------
- :class:`QuiltLayout` (frozen): ``columns, rows, width, height, aspect``;
  ``tile_width``, ``tile_height``, ``view_count``, ``view_aspect``;
  :meth:`QuiltLayout.from_tiles`.
- :class:`QuiltName` (frozen): ``stem, columns, rows, aspect``.
- :func:`parse_quilt_name` ``(name) -> QuiltName | None``
- :func:`format_quilt_name` ``(stem, layout, extension=".png") -> str``
- :func:`tile_origin` ``(layout, view) -> (row, col)``
- :func:`extract_view` ``(quilt, layout, view) -> NDArray``
- :func:`views_to_quilt` ``(views, layout) -> NDArray``
- :func:`quilt_to_views` ``(quilt, layout) -> NDArray``
- :func:`read_quilt` ``(path, *, columns=None, rows=None, aspect=None) -> (NDArray, QuiltLayout)``
- :func:`write_quilt` ``(path, quilt, layout) -> Path``
- :func:`read_view_folder` ``(folder) -> NDArray``;
  :func:`write_view_folder` ``(folder, views, *, prefix="view_", extension=".png") -> list[Path]``

References
----------
AliceLG ``lightfield_viewport.py`` (regex ``_qs(\\d+)x(\\d+)a(\\d+.?\\d*)``; note its
``pylightio`` swaps rows and columns, a bug not copied here); Looking Glass quilt docs.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from lfd.errors import InputError

__all__ = [
    "QuiltLayout",
    "QuiltName",
    "extract_view",
    "format_quilt_name",
    "parse_quilt_name",
    "quilt_to_views",
    "read_quilt",
    "read_view_folder",
    "tile_origin",
    "views_to_quilt",
    "write_quilt",
    "write_view_folder",
]


@dataclass(frozen=True, slots=True)
class QuiltLayout:
    """How views are tiled in a quilt image.

    Attributes
    ----------
    columns, rows
        Tiles across and up (``5, 9`` for a 45-view Gen1 quilt).
    width, height
        Quilt image size, pixels (may include an unused strip at the top/right).
    aspect
        Display aspect of one view (width/height), from the file name or the
        profile; None when unknown (then :attr:`view_aspect` uses the tile's own).

    Raises
    ------
    InputError
        On construction, when a count or size is not a positive integer, a tile
        would be smaller than one pixel, or the aspect is not a positive finite number.
    """

    columns: int
    rows: int
    width: int
    height: int
    aspect: float | None = None

    def __post_init__(self) -> None:
        for name in ("columns", "rows", "width", "height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
                raise InputError(f"quilt layout {name} must be a positive integer, not {value!r}")
            object.__setattr__(self, name, int(value))
        if self.width < self.columns or self.height < self.rows:
            raise InputError(
                f"a {self.width}x{self.height} quilt cannot hold {self.columns}x{self.rows} "
                "tiles of at least one pixel"
            )
        if self.aspect is not None:
            if not (isinstance(self.aspect, int | float) and math.isfinite(self.aspect)):
                raise InputError(f"quilt aspect must be a finite number, not {self.aspect!r}")
            if self.aspect <= 0:
                raise InputError(f"quilt aspect must be positive, not {self.aspect!r}")
            object.__setattr__(self, "aspect", float(self.aspect))

    @classmethod
    def from_tiles(
        cls, columns: int, rows: int, tile_width: int, tile_height: int, aspect: float | None = None
    ) -> QuiltLayout:
        """The tight layout (no unused strip) for ``columns × rows`` tiles of a given size (px)."""
        return cls(columns, rows, columns * tile_width, rows * tile_height, aspect)

    @property
    def tile_width(self) -> int:
        """Width of one tile, pixels: ``width // columns``."""
        return self.width // self.columns

    @property
    def tile_height(self) -> int:
        """Height of one tile, pixels: ``height // rows``."""
        return self.height // self.rows

    @property
    def view_count(self) -> int:
        """Number of views, ``columns · rows``."""
        return self.columns * self.rows

    @property
    def view_aspect(self) -> float:
        """Display aspect of a view: :attr:`aspect`, or ``tile_width / tile_height`` when None."""
        return self.aspect if self.aspect is not None else self.tile_width / self.tile_height

    def __str__(self) -> str:
        aspect = f" a{_format_aspect(self.aspect)}" if self.aspect is not None else ""
        tiles = f"{self.columns}x{self.rows} tiles of {self.tile_width}x{self.tile_height} px"
        return f"{tiles} in {self.width}x{self.height}{aspect}"


@dataclass(frozen=True, slots=True)
class QuiltName:
    """What a quilt file name says: the stem before ``_qs`` and the layout fields."""

    stem: str
    columns: int
    rows: int
    aspect: float | None


# `_qs` (or a name starting with `qs`), COLSxROWS, then optionally `a` + a decimal aspect.
# `\d+(?:\.\d+)?` backtracks off a trailing `.png`, so `a1.png` reads as aspect 1.
_QUILT_NAME = re.compile(
    r"(?:^|(?<=[_\-\s.]))qs(?P<columns>\d+)x(?P<rows>\d+)"
    r"(?:a(?P<aspect>\d+(?:\.\d+)?|\.\d+))?"
    r"(?=$|[^0-9A-Za-z])",
    re.IGNORECASE,
)


def parse_quilt_name(name: str | os.PathLike[str]) -> QuiltName | None:
    """Read the layout from a quilt file name.

    Parameters
    ----------
    name
        A file name or path; only the last path component is read. The extension is
        not required.

    Returns
    -------
    QuiltName | None
        ``columns, rows`` and ``aspect`` (None when the name has no ``a…`` part), and
        the stem before the ``qs`` tag (separator stripped); None when the name has no
        ``qs{cols}x{rows}`` tag. The last tag wins when there are several.

    Raises
    ------
    InputError
        The tag is impossible: a zero column or row count, or a zero aspect
        (``_qs0x0a0``).

    Examples
    --------
    >>> parse_quilt_name("hologram_qs8x6a0.75.png")
    QuiltName(stem='hologram', columns=8, rows=6, aspect=0.75)
    >>> parse_quilt_name("scene_qs5x9.png").aspect is None
    True
    """
    base = Path(name).name
    matches = list(_QUILT_NAME.finditer(base))
    if not matches:
        return None
    match = matches[-1]
    columns, rows = int(match["columns"]), int(match["rows"])
    tag = match.group(0)
    # An impossible tag is a broken name, not a missing one: falling back to another
    # layout (a profile's preset) would cut the image into the wrong views silently.
    if columns < 1 or rows < 1:
        raise InputError(
            f"the quilt name tag '{tag}' is impossible: {columns}x{rows} tiles "
            "(columns and rows must be at least 1)",
            path=str(name),
        )
    aspect = float(match["aspect"]) if match["aspect"] else None
    if aspect is not None and aspect <= 0:
        raise InputError(
            f"the quilt name tag '{tag}' is impossible: view aspect {aspect:g} "
            "(it must be positive, e.g. a0.75)",
            path=str(name),
        )
    stem = base[: match.start()].rstrip("_-. ")
    return QuiltName(stem=stem, columns=columns, rows=rows, aspect=aspect)


def _format_aspect(aspect: float) -> str:
    # Six significant digits: 0.75 -> "0.75", 16/9 -> "1.77778"; parse() reads it back.
    return f"{aspect:.6g}"


def format_quilt_name(stem: str, layout: QuiltLayout, extension: str = ".png") -> str:
    """Name a quilt file: ``{stem}_qs{columns}x{rows}a{aspect}{extension}``.

    The ``a{aspect}`` part is left out when ``layout.aspect`` is None. The aspect is
    written with six significant digits.

    Examples
    --------
    >>> format_quilt_name("hologram", QuiltLayout(8, 6, 3360, 3360, 0.75))
    'hologram_qs8x6a0.75.png'
    """
    suffix = extension if not extension or extension.startswith(".") else f".{extension}"
    tag = f"qs{layout.columns}x{layout.rows}"
    if layout.aspect is not None:
        tag += f"a{_format_aspect(layout.aspect)}"
    return f"{stem}_{tag}{suffix}" if stem else f"{tag}{suffix}"


def _check_view(layout: QuiltLayout, view: int) -> int:
    if isinstance(view, bool) or not isinstance(view, int | np.integer):
        raise InputError(f"view index must be an integer, not {view!r}")
    if not 0 <= view < layout.view_count:
        raise InputError(f"view {view} is outside 0..{layout.view_count - 1} for {layout}")
    return int(view)


def tile_origin(layout: QuiltLayout, view: int) -> tuple[int, int]:
    """Array coordinates of the top-left pixel of a view's tile.

    Parameters
    ----------
    layout
        The quilt layout.
    view
        View index, 0 (leftmost camera, bottom-left tile) to ``view_count − 1``.

    Returns
    -------
    tuple[int, int]
        ``(row, col)`` in pixels, row 0 = top of the image:
        ``row = height − (view // columns + 1) · tile_height``,
        ``col = (view % columns) · tile_width``.

    Raises
    ------
    InputError
        The view index is not in range.
    """
    view = _check_view(layout, view)
    row = layout.height - (view // layout.columns + 1) * layout.tile_height
    col = (view % layout.columns) * layout.tile_width
    return row, col


def _check_quilt(quilt: NDArray[np.generic], layout: QuiltLayout) -> None:
    if not isinstance(quilt, np.ndarray) or quilt.ndim not in (2, 3):
        shape = getattr(quilt, "shape", None)
        raise InputError(f"a quilt must be an (H, W) or (H, W, C) array, not shape {shape}")
    if quilt.shape[:2] != (layout.height, layout.width):
        raise InputError(
            f"quilt image is {quilt.shape[1]}x{quilt.shape[0]} px but the layout says "
            f"{layout.width}x{layout.height}"
        )


def extract_view(quilt: NDArray[np.generic], layout: QuiltLayout, view: int) -> NDArray[np.generic]:
    """One view's tile, as a view into ``quilt`` (no copy).

    Parameters
    ----------
    quilt
        ``(height, width)`` or ``(height, width, C)``, matching ``layout``.
    layout
        The quilt layout.
    view
        View index (0 = leftmost camera).

    Returns
    -------
    NDArray
        ``(tile_height, tile_width[, C])``, row 0 = top of the view.

    Raises
    ------
    InputError
        Shape does not match the layout, or the view index is out of range.
    """
    _check_quilt(quilt, layout)
    row, col = tile_origin(layout, view)
    return quilt[row : row + layout.tile_height, col : col + layout.tile_width]


def views_to_quilt(
    views: Sequence[NDArray[np.generic]] | NDArray[np.generic], layout: QuiltLayout
) -> NDArray[np.generic]:
    """Tile views into a quilt.

    Parameters
    ----------
    views
        ``layout.view_count`` views, each ``(tile_height, tile_width[, C])``, all of one
        dtype and shape; or an array ``(N_views, tile_height, tile_width[, C])``.
        View 0 is the leftmost camera.
    layout
        The quilt layout; the unused strip (top and right) is filled with zeros.

    Returns
    -------
    NDArray
        ``(height, width[, C])`` with the views' dtype.

    Raises
    ------
    InputError
        Wrong number of views, or a view whose shape or dtype differs.
    """
    if len(views) != layout.view_count:
        raise InputError(
            f"{len(views)} views given, but the layout {layout} holds {layout.view_count}"
        )
    first = np.asarray(views[0])
    expected = (layout.tile_height, layout.tile_width, *first.shape[2:])
    if first.ndim not in (2, 3) or first.shape != expected:
        raise InputError(f"view 0 has shape {first.shape}, the layout needs {expected}")
    quilt = np.zeros((layout.height, layout.width, *first.shape[2:]), dtype=first.dtype)
    for index in range(layout.view_count):
        view = np.asarray(views[index])
        if view.shape != expected or view.dtype != first.dtype:
            raise InputError(
                f"view {index} is {view.shape} {view.dtype}, view 0 is {expected} {first.dtype}"
            )
        row, col = tile_origin(layout, index)
        quilt[row : row + layout.tile_height, col : col + layout.tile_width] = view
    return quilt


def quilt_to_views(quilt: NDArray[np.generic], layout: QuiltLayout) -> NDArray[np.generic]:
    """Cut a quilt into its views.

    Parameters
    ----------
    quilt
        ``(height, width[, C])`` matching ``layout``.
    layout
        The quilt layout.

    Returns
    -------
    NDArray
        A new array ``(N_views, tile_height, tile_width[, C])``, view 0 first.

    Raises
    ------
    InputError
        Shape does not match the layout.
    """
    _check_quilt(quilt, layout)
    return np.stack([extract_view(quilt, layout, i) for i in range(layout.view_count)])


def read_quilt(
    path: str | os.PathLike[str],
    *,
    columns: int | None = None,
    rows: int | None = None,
    aspect: float | None = None,
) -> tuple[NDArray[np.uint8] | NDArray[np.uint16], QuiltLayout]:
    """Read a quilt image and its layout.

    Parameters
    ----------
    path
        The quilt image (any format :func:`conversion.imageio.read_image` reads).
    columns, rows
        Tile counts; given together, they override the file name. Without them the
        name must carry a ``qs{cols}x{rows}`` tag.
    aspect
        View aspect; overrides the name's ``a…`` part.

    Returns
    -------
    tuple[NDArray, QuiltLayout]
        The ``(H, W, 3)`` RGB image (alpha dropped) and its layout (``width, height`` =
        the image's).

    Raises
    ------
    InputError
        Unreadable file, no layout from the name or the arguments, or a layout that
        does not fit the image.
    """
    from conversion.imageio import read_image

    if (columns is None) != (rows is None):
        raise InputError("give both columns and rows, or neither", path=str(path))
    name = parse_quilt_name(path)
    if columns is None or rows is None:
        if name is None:
            raise InputError(
                "no quilt layout: the name has no '_qs{cols}x{rows}' tag and none was given",
                path=str(path),
            )
        columns, rows = name.columns, name.rows
    if aspect is None and name is not None:
        aspect = name.aspect
    image = read_image(path)
    height, width = image.shape[:2]
    if width < columns or height < rows:
        raise InputError(
            f"a {width}x{height} image cannot hold {columns}x{rows} tiles", path=str(path)
        )
    return image, QuiltLayout(columns, rows, width, height, aspect)


def write_quilt(
    path: str | os.PathLike[str], quilt: NDArray[np.generic], layout: QuiltLayout
) -> Path:
    """Write a quilt image (atomically); name it with :func:`format_quilt_name` to keep the layout.

    Raises
    ------
    InputError
        The array does not match ``layout``, or the file cannot be written.
    """
    from conversion.imageio import write_image

    _check_quilt(quilt, layout)
    return write_image(path, quilt)


def _natural_key(name: str) -> list[int | str]:
    """Sort key that orders ``view_2`` before ``view_10`` (digit runs compare as numbers)."""
    return [int(part) if part.isdigit() else part.lower() for part in re.split(r"(\d+)", name)]


def read_view_folder(folder: str | os.PathLike[str]) -> NDArray[np.uint8] | NDArray[np.uint16]:
    """Read a folder of view images, sorted naturally (``view_2`` before ``view_10``).

    Parameters
    ----------
    folder
        A folder whose image files (PNG, JPEG, WebP, TIFF; hidden files skipped) are
        the views, leftmost camera first in natural name order.

    Returns
    -------
    NDArray
        ``(N_views, H, W, 3)`` RGB.

    Raises
    ------
    InputError
        Not a folder, no images in it, or images of different sizes or bit depths.
    """
    from conversion.imageio import READ_EXTENSIONS, read_image

    directory = Path(folder)
    if not directory.is_dir():
        raise InputError("not a folder of views", path=str(directory))
    files = sorted(
        (
            entry
            for entry in directory.iterdir()
            if entry.is_file()
            and not entry.name.startswith(".")
            and entry.suffix.lower() in READ_EXTENSIONS
        ),
        key=lambda entry: _natural_key(entry.name),
    )
    if not files:
        raise InputError(
            "no view images (PNG, JPEG, WebP, TIFF) in the folder", path=str(directory)
        )
    views = [read_image(file) for file in files]
    for file, view in zip(files, views, strict=True):
        if view.shape != views[0].shape or view.dtype != views[0].dtype:
            raise InputError(
                f"is {view.shape[1]}x{view.shape[0]} {view.dtype}, but {files[0].name} is "
                f"{views[0].shape[1]}x{views[0].shape[0]} {views[0].dtype}",
                path=str(file),
            )
    return np.stack(views)


def write_view_folder(
    folder: str | os.PathLike[str],
    views: Sequence[NDArray[np.generic]] | NDArray[np.generic],
    *,
    prefix: str = "view_",
    extension: str = ".png",
) -> list[Path]:
    """Write views as ``view_00.png``, ``view_01.png``, … (at least two digits).

    Parameters
    ----------
    folder
        Destination folder; created if missing.
    views
        ``(N_views, H, W[, C])`` or a sequence of such images, leftmost camera first.
    prefix, extension
        File name parts; the index is zero-padded to ``max(2, len(str(N − 1)))`` digits
        so that plain and natural sorting agree.

    Returns
    -------
    list[Path]
        The written files, in view order.

    Raises
    ------
    InputError
        No views, or a view the format cannot hold.
    """
    from conversion.imageio import write_image

    if len(views) == 0:
        raise InputError("no views to write", path=str(folder))
    from lfd.files import make_folder

    directory = make_folder(folder)
    digits = max(2, len(str(len(views) - 1)))
    suffix = extension if extension.startswith(".") else f".{extension}"
    return [
        write_image(directory / f"{prefix}{index:0{digits}d}{suffix}", np.asarray(view))
        for index, view in enumerate(views)
    ]
