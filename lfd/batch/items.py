"""What a batch converts: inputs (files, folders, globs, manifests, fsspec URLs) to items.

Every source is an fsspec URL or a local path (``photo.jpg``, ``/data/in/``,
``"shots/*.png"``, ``memory://in/a.png``, ``s3://bucket/in/``). A folder is searched
recursively for pictures (:data:`conversion.imageio.READ_EXTENSIONS`) and videos
(:data:`VIDEO_EXTENSIONS`). A manifest lists one item per row: CSV with a header, or
JSON Lines, with ``source``, an optional ``depth`` and optional per-item settings
(:data:`ITEM_SETTINGS`). Relative paths in a manifest are relative to the manifest.

Nothing here imports Ray, NumPy or the converter: listing 10 000 inputs costs a listing.

Public API
----------
- :class:`BatchItem`, :data:`ITEM_SETTINGS`, :data:`VIDEO_EXTENSIONS`
- :func:`collect_items` ``(inputs, *, manifests=()) -> list[BatchItem]``
- :func:`read_manifest` ``(url) -> list[BatchItem]``
- :func:`check_settings` ``(settings) -> dict``
"""

from __future__ import annotations

import csv
import io
import json
import math
import posixpath
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from lfd.errors import InputError

__all__ = [
    "ITEM_SETTINGS",
    "VIDEO_EXTENSIONS",
    "BatchItem",
    "check_settings",
    "collect_items",
    "read_manifest",
]

#: Videos (the same list ``lfd convert`` routes to the video converter).
VIDEO_EXTENSIONS: frozenset[str] = frozenset(
    {".mp4", ".m4v", ".mkv", ".mov", ".avi", ".webm", ".mpg", ".mpeg", ".ts", ".mts", ".y4m"}
)

#: Pictures (as :data:`conversion.imageio.READ_EXTENSIONS`; repeated so listing stays light).
PICTURE_EXTENSIONS: frozenset[str] = frozenset(
    {".png", ".jpg", ".jpeg", ".webp", ".tif", ".tiff", ".bmp"}
)

#: Per-item settings a manifest row may carry -> the values allowed (None: a number).
ITEM_SETTINGS: dict[str, tuple[str, ...] | None] = {
    "depth_kind": ("inverse", "metric", "disparity"),
    "depth_model": ("auto", "heuristic", "depth-anything-v2"),
    "inpaint": ("none", "telea", "ns", "layered", "diffusion"),
    "fit": ("cover", "contain"),
    "views": None,
    "depthiness": None,
}

#: Manifest rows beyond this are refused (a manifest is a list, not a data set).
MAX_MANIFEST_BYTES = 64 << 20


@dataclass(frozen=True, slots=True)
class BatchItem:
    """One thing to convert.

    Attributes
    ----------
    source
        The picture or video, an fsspec URL or a local path.
    depth
        Its depth map (same conventions), or None.
    settings
        Per-item settings (keys of :data:`ITEM_SETTINGS`), already checked.
    is_video
        True for a video (one item on one worker, never split into frames).
    """

    source: str
    depth: str | None = None
    settings: Mapping[str, Any] = field(default_factory=dict)
    is_video: bool = False


def _suffix(url: str) -> str:
    return posixpath.splitext(url.rsplit("?", 1)[0])[1].lower()


def check_settings(settings: Mapping[str, Any]) -> dict[str, Any]:
    """Validate per-item settings; return them with numbers parsed.

    Raises
    ------
    InputError
        An unknown key, a value not allowed, or a number out of range.
    """
    checked: dict[str, Any] = {}
    for key, value in settings.items():
        if value is None or value == "":
            continue
        if key not in ITEM_SETTINGS:
            known = ", ".join(sorted(ITEM_SETTINGS))
            raise InputError(f"unknown setting {key!r} (known: {known})")
        allowed = ITEM_SETTINGS[key]
        if allowed is not None:
            if value not in allowed:
                raise InputError(f"{key} must be one of {', '.join(allowed)}, not {value!r}")
            checked[key] = value
        elif key == "views":
            try:
                views = int(value)
            except (TypeError, ValueError):
                raise InputError(f"views must be a whole number, not {value!r}") from None
            if not 1 <= views <= 256 or str(views) != str(value).strip():
                raise InputError(f"views must be a whole number 1..256, not {value!r}")
            checked[key] = views
        else:
            try:
                number = float(value)
            except (TypeError, ValueError):
                raise InputError(f"{key} must be a number, not {value!r}") from None
            if not (math.isfinite(number) and 0 <= number <= 100):
                raise InputError(f"{key} must be a number 0..100, not {value!r}")
            checked[key] = number
    return checked


def _url_to_fs(url: str) -> tuple[Any, str]:
    import fsspec

    try:
        return fsspec.core.url_to_fs(url)
    except (ValueError, ImportError) as error:
        raise InputError(f"cannot open {url}: {str(error).splitlines()[0]}") from None


def _join(base: str, path: str) -> str:
    """``path`` relative to the folder of ``base`` (a URL or a local path), unless absolute."""
    if "://" in path or path.startswith("/"):
        return path
    folder = base.rsplit("/", 1)[0] if "/" in base else "."
    return f"{folder}/{path}"


def read_manifest(url: str) -> list[BatchItem]:
    """The items a CSV (header row) or JSON Lines manifest lists.

    Raises
    ------
    InputError
        The manifest cannot be read, is neither CSV nor JSON Lines, a row has no
        ``source``, or a row's settings are invalid (the row number says which).
    """
    fs, path = _url_to_fs(url)
    try:
        with fs.open(path, "rb") as handle:
            data = handle.read(MAX_MANIFEST_BYTES + 1)
    except (OSError, ValueError) as error:
        raise InputError(f"cannot read the manifest: {error}", path=url) from None
    if len(data) > MAX_MANIFEST_BYTES:
        raise InputError(f"the manifest is over {MAX_MANIFEST_BYTES >> 20} MiB", path=url)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise InputError("the manifest is not UTF-8 text", path=url) from None
    rows: list[tuple[int, dict[str, Any]]] = []
    if _suffix(url) in (".jsonl", ".ndjson", ".json"):
        for number, line in enumerate(text.splitlines(), 1):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
            except json.JSONDecodeError as error:
                raise InputError(f"line {number}: not JSON ({error.msg})", path=url) from None
            if not isinstance(row, dict):
                raise InputError(f"line {number}: not a JSON object", path=url)
            rows.append((number, row))
    elif _suffix(url) == ".csv":
        reader = csv.DictReader(io.StringIO(text))
        if reader.fieldnames is None or "source" not in reader.fieldnames:
            raise InputError("a CSV manifest needs a header row with a 'source' column", path=url)
        try:
            rows = [(number, dict(row)) for number, row in enumerate(reader, 2)]
        except csv.Error as error:
            raise InputError(f"not CSV: {error}", path=url) from None
    else:
        raise InputError("a manifest is .csv or .jsonl (JSON Lines)", path=url)
    items = []
    for number, row in rows:
        source = row.pop("source", None)
        if not isinstance(source, str) or not source.strip():
            raise InputError(f"row {number}: no 'source'", path=url)
        depth = row.pop("depth", None) or None
        if depth is not None and not isinstance(depth, str):
            raise InputError(f"row {number}: 'depth' must be a path", path=url)
        try:
            settings = check_settings(row)
        except InputError as error:
            raise InputError(f"row {number}: {error.args[0]}", path=url) from None
        source = _join(url, source.strip())
        items.append(
            BatchItem(
                source=source,
                depth=None if depth is None else _join(url, depth.strip()),
                settings=settings,
                is_video=_suffix(source) in VIDEO_EXTENSIONS,
            )
        )
    return items


def _expand(source: str) -> list[str]:
    """A file, a folder (recursive) or a glob, as the URLs of the files it names."""
    fs, path = _url_to_fs(source)
    protocol = fs.protocol if isinstance(fs.protocol, str) else fs.protocol[0]

    def url(found: str) -> str:
        return found if protocol in ("file", "local") else f"{protocol}://{found.lstrip('/')}"

    if protocol == "memory":

        def url(found: str) -> str:
            return f"memory://{found}"

    if any(char in path for char in "*?["):
        found = sorted(fs.glob(path))
        if not found:
            raise InputError("the pattern matches no file", path=source)
        names = [f for f in found if not fs.isdir(f)]
    elif fs.isdir(path):
        names = sorted(fs.find(path))
        names = [n for n in names if _suffix(n) in PICTURE_EXTENSIONS | VIDEO_EXTENSIONS]
        if not names:
            raise InputError("the folder holds no picture or video", path=source)
    elif fs.exists(path):
        names = [path]
    else:
        raise InputError("no such file or folder", path=source)
    return [url(name) for name in names]


def collect_items(inputs: Iterable[str], *, manifests: Sequence[str] = ()) -> list[BatchItem]:
    """Every item the inputs name, in order, each source once.

    Parameters
    ----------
    inputs
        Files, folders, globs (fsspec URLs or local paths); a ``.csv``/``.jsonl`` input
        is read as a manifest.
    manifests
        Manifests given with ``--manifest``.

    Raises
    ------
    InputError
        An input that names nothing, or a bad manifest (usage errors: nothing is run).
    """
    items: list[BatchItem] = []
    for manifest in manifests:
        items += read_manifest(manifest)
    for source in inputs:
        if _suffix(source) in (".csv", ".jsonl", ".ndjson"):
            items += read_manifest(source)
            continue
        for url in _expand(source):
            # A file named outright is tried whatever its name: it fails as that item.
            items.append(BatchItem(source=url, is_video=_suffix(url) in VIDEO_EXTENSIONS))
    seen: set[str] = set()
    unique = []
    for item in items:
        if item.source not in seen:
            seen.add(item.source)
            unique.append(item)
    if not unique:
        raise InputError("no inputs: give files, folders, globs or --manifest")
    return unique
