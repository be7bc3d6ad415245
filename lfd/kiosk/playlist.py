"""Playlists for the kiosk: a folder, our ``playlist.json``, ``.m3u``/``.m3u8``, Bridge JSON.

Every form becomes one :class:`Playlist`: a list of :class:`PlaylistItem` (an absolute source
path, how long a still shows, how many times a video plays, the transition into it) and
whether the list repeats. The schema of our own ``playlist.json`` and the mapping of the
Looking Glass Bridge form are in ``docs/kiosk.md``.

Every number has a finite, capped range, so an operator's "forever" (or ``1e308``) is refused
with the field named instead of overflowing a timer: a still shows at most
:data:`MAX_ITEM_SECONDS` (24 h), a video plays at most :data:`MAX_PLAYS` times, a transition
lasts at most :data:`MAX_TRANSITION_SECONDS`.

Public API
----------
- :func:`load_playlist`: any of the four forms, by what the path is.
- :class:`Playlist`, :class:`PlaylistItem`, :class:`Transition`.
- :func:`playable_kind`: ``"still"``, ``"video"`` or None for a file name.
- :func:`playlist_signature`: a cheap fingerprint (inode, size, mtime) of the playlist and
  of every file it names, for hot reload.

References
----------
- M3U/EXTINF: RFC 8216 §4.3.2.1 (``#EXTINF:<duration>,[<title>]``), the de-facto extended M3U.
- Looking Glass Bridge playlists: ``{name, loop, items}`` (LKG-Toolkit
  ``Toolkit-API/Bridge/Playlist.cs``); item fields ``uri, rows, cols, aspect, view_count,
  durationMS (default 20000), isRGBD, depth_inversion, ...`` (looking-glass-notes.md §5.5,
  §5.6); Bridge's AutoStart accepts ``.m3u`` (notes §5.1).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal
from urllib.parse import unquote, urlparse

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from lfd.errors import InputError

__all__ = [
    "DEFAULT_STILL_SECONDS",
    "MAX_ITEM_SECONDS",
    "MAX_PLAYS",
    "MAX_TRANSITION_SECONDS",
    "PLAYLIST_VERSION",
    "STILL_EXTENSIONS",
    "VIDEO_EXTENSIONS",
    "Playlist",
    "PlaylistItem",
    "Transition",
    "load_playlist",
    "playable_kind",
    "playlist_signature",
]

#: Version of our ``playlist.json`` schema; newer versions are refused.
PLAYLIST_VERSION = 1
#: How long a still shows when the playlist does not say, seconds.
DEFAULT_STILL_SECONDS = 10.0
#: Longest a single item may last, seconds (24 h): beyond this a timer is a typo.
MAX_ITEM_SECONDS = 86_400.0
#: Most times one video item plays in a row.
MAX_PLAYS = 10_000
#: Longest transition, seconds.
MAX_TRANSITION_SECONDS = 10.0
#: Most items in one playlist (a folder of 100 000 files is a mistake, not a playlist).
MAX_ITEMS = 10_000
#: Largest playlist file read, bytes.
MAX_PLAYLIST_BYTES = 4 * 1024 * 1024

STILL_EXTENSIONS = frozenset({".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp"})
VIDEO_EXTENSIONS = frozenset({".mp4", ".m4v", ".mov", ".mkv", ".webm", ".avi"})


def playable_kind(path: str | os.PathLike[str]) -> Literal["still", "video"] | None:
    """``"still"`` or ``"video"`` by the file's extension (case-insensitive), else None."""
    suffix = Path(path).suffix.lower()
    if suffix in STILL_EXTENSIONS:
        return "still"
    if suffix in VIDEO_EXTENSIONS:
        return "video"
    return None


# --------------------------------------------------------------------------- the value


@dataclass(frozen=True, slots=True)
class Transition:
    """How an item replaces the one before it.

    Attributes
    ----------
    kind
        ``"cut"`` (the next frame replaces the last) or ``"crossfade"`` (a linear mix).
    seconds
        Crossfade length, seconds, in ``[0, MAX_TRANSITION_SECONDS]`` (0 for a cut).
    """

    kind: Literal["cut", "crossfade"] = "cut"
    seconds: float = 0.0


@dataclass(frozen=True, slots=True)
class PlaylistItem:
    """One entry of a playlist.

    Attributes
    ----------
    source
        Absolute path of the file (relative names are resolved against the playlist's folder).
    kind
        ``"still"`` or ``"video"`` (by extension); None for an unplayable name, which the
        kiosk reports as that item's error instead of refusing the whole playlist.
    seconds
        How long a still shows, seconds (``0 < seconds <= MAX_ITEM_SECONDS``); for a video,
        a limit on one play (None: the whole video).
    plays
        How many times a video plays in a row (``1..MAX_PLAYS``); 1 for stills.
    transition
        How this item comes in.
    quilt
        ``(columns, rows)`` when the playlist says the file is a quilt; None: the file name's
        ``_qs{c}x{r}`` tag or a native panel image.
    aspect
        The quilt's view aspect, when the playlist says.
    rgbd
        True when the playlist says the file is RGB-D (colour left, depth right).
    fast_decode
        Decode this video without the deblocking filter (True) or with it (False); None:
        as the kiosk's ``--fast-decode`` says.
    """

    source: Path
    kind: Literal["still", "video"] | None
    seconds: float | None = DEFAULT_STILL_SECONDS
    plays: int = 1
    transition: Transition = Transition()
    quilt: tuple[int, int] | None = None
    aspect: float | None = None
    rgbd: bool = False
    fast_decode: bool | None = None


@dataclass(frozen=True, slots=True)
class Playlist:
    """A whole playlist.

    Attributes
    ----------
    items
        In play order.
    loop
        Start again after the last item (the default); False ends the kiosk after one pass.
    path
        The playlist file or folder it was read from.
    form
        ``"folder"``, ``"lfd"``, ``"m3u"`` or ``"bridge"``.
    name
        The playlist's name (Bridge form), else the file or folder name.
    """

    items: tuple[PlaylistItem, ...]
    loop: bool
    path: Path
    form: Literal["folder", "lfd", "m3u", "bridge"]
    name: str


# --------------------------------------------------------------------------- our JSON schema


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class _TransitionModel(_Strict):
    kind: Literal["cut", "crossfade"] = "cut"
    seconds: float = Field(default=0.5, ge=0.0, le=MAX_TRANSITION_SECONDS)


class _ItemModel(_Strict):
    source: str = Field(min_length=1, max_length=4096)
    duration: float | None = Field(default=None, gt=0.0, le=MAX_ITEM_SECONDS)
    plays: int = Field(default=1, ge=1, le=MAX_PLAYS)
    transition: _TransitionModel | None = None
    quilt: str | None = Field(default=None, pattern=r"^[1-9]\d{0,2}x[1-9]\d{0,2}$")
    aspect: float | None = Field(default=None, gt=0.0, le=100.0)
    rgbd: bool = False
    fast_decode: bool | None = None


class _PlaylistModel(_Strict):
    version: int = Field(ge=1)
    loop: bool = True
    transition: _TransitionModel = _TransitionModel(kind="cut", seconds=0.0)
    items: list[_ItemModel] = Field(max_length=MAX_ITEMS)


# Bridge's playlist items (LKG-Toolkit Playlist.cs); every field it defines is accepted, the
# ones a kiosk cannot use (camera and depth tuning for its RGB-D renderer) are ignored.
_BRIDGE_IGNORED_FIELDS = (
    "view_count",
    "depth_inversion",
    "chroma_depth",
    "crop_pos_x",
    "crop_pos_y",
    "quilt_size_x",
    "quilt_size_y",
    "depthiness",
    "depth_cutoff",
    "depth_loc",
    "focus",
    "cam_dist",
    "fov",
    "zoom",
    "tag",
    "index",
    "id",
)


class _BridgeItemModel(_Strict):
    uri: str = Field(min_length=1, max_length=4096)
    rows: int | None = Field(default=None, ge=1, le=999)
    cols: int | None = Field(default=None, ge=1, le=999)
    aspect: float | None = Field(default=None, gt=0.0, le=100.0)
    durationMS: float = Field(default=20_000.0, gt=0.0, le=MAX_ITEM_SECONDS * 1000.0)
    isRGBD: bool | int = False


class _BridgeModel(_Strict):
    name: str = ""
    loop: bool = True
    items: list[dict[str, Any]] = Field(max_length=MAX_ITEMS)


def _validation_error(error: ValidationError, path: Path, prefix: str = "") -> InputError:
    first = error.errors()[0]
    field = prefix + ".".join(str(part) for part in first["loc"])
    message = first["msg"]
    if first["type"] == "extra_forbidden":
        message = "unknown field (see docs/kiosk.md for the schema)"
    elif "input" in first and first["type"] != "missing":
        shown = repr(first["input"])
        message += f" (got {shown[:40] + '...' if len(shown) > 40 else shown})"
    if first["type"] in ("less_than_equal", "greater_than") and "duration" in field.lower():
        message += f"; items are capped at {MAX_ITEM_SECONDS:g} s (24 h)"
    return InputError(f"field '{field}': {message}", path=str(path))


# --------------------------------------------------------------------------- readers


def _read_text(path: Path) -> str:
    from lfd.files import read_regular_file

    # A regular file of bounded size only: a FIFO or a device must not hang the kiosk.
    data = read_regular_file(path, max_bytes=MAX_PLAYLIST_BYTES)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        raise InputError(
            f"not UTF-8 text (byte {error.start}): not a playlist", path=str(path)
        ) from None


def _resolve_source(text: str, base: Path) -> Path:
    parsed = urlparse(text)
    if parsed.scheme == "file":
        return Path(unquote(parsed.path))
    if parsed.scheme and len(parsed.scheme) > 1:  # "C:" is a drive, not a scheme
        raise InputError(f"source {text!r}: only local files are played (no network at run time)")
    source = Path(text).expanduser()
    return source if source.is_absolute() else (base / source)


def _item(
    source: Path,
    *,
    seconds: float | None,
    plays: int = 1,
    transition: Transition,
    quilt: tuple[int, int] | None = None,
    aspect: float | None = None,
    rgbd: bool = False,
    fast_decode: bool | None = None,
) -> PlaylistItem:
    kind = playable_kind(source)
    if kind == "still" and seconds is None:
        seconds = DEFAULT_STILL_SECONDS
    return PlaylistItem(
        source=Path(os.path.abspath(source)),
        kind=kind,
        seconds=seconds,
        plays=plays if kind == "video" else 1,
        transition=transition,
        quilt=quilt,
        aspect=aspect,
        rgbd=rgbd,
        fast_decode=fast_decode,
    )


def _load_folder(folder: Path, transition: Transition) -> Playlist:
    try:
        names = sorted(entry.name for entry in os.scandir(folder) if entry.is_file())
    except OSError as error:
        raise InputError(f"cannot list the folder: {error.strerror}", path=str(folder)) from None
    items = tuple(
        _item(folder / name, seconds=None, transition=transition)
        for name in names
        if playable_kind(name) is not None and not name.startswith(".")
    )
    return Playlist(items[:MAX_ITEMS], True, folder, "folder", folder.name)


def _load_lfd(path: Path, data: dict[str, Any]) -> Playlist:
    try:
        model = _PlaylistModel.model_validate(data)
    except ValidationError as error:
        raise _validation_error(error, path) from None
    if model.version > PLAYLIST_VERSION:
        raise InputError(
            f"playlist version {model.version} is newer than this lfd reads ({PLAYLIST_VERSION})",
            path=str(path),
        )
    default = Transition(model.transition.kind, _transition_seconds(model.transition))
    items = []
    for index, entry in enumerate(model.items):
        quilt = None
        if entry.quilt is not None:
            columns, rows = entry.quilt.split("x")
            quilt = (int(columns), int(rows))
        transition = (
            default
            if entry.transition is None
            else Transition(entry.transition.kind, _transition_seconds(entry.transition))
        )
        try:
            source = _resolve_source(entry.source, path.parent)
        except InputError as error:
            raise InputError(f"field 'items.{index}.source': {error}", path=str(path)) from None
        items.append(
            _item(
                source,
                seconds=entry.duration,
                plays=entry.plays,
                transition=transition,
                quilt=quilt,
                aspect=entry.aspect,
                rgbd=entry.rgbd,
                fast_decode=entry.fast_decode,
            )
        )
    return Playlist(tuple(items), model.loop, path, "lfd", path.stem)


def _transition_seconds(model: _TransitionModel) -> float:
    return 0.0 if model.kind == "cut" else model.seconds


def _load_bridge(path: Path, data: dict[str, Any]) -> Playlist:
    try:
        model = _BridgeModel.model_validate(data)
    except ValidationError as error:
        raise _validation_error(error, path) from None
    items = []
    for index, raw in enumerate(model.items):
        if not isinstance(raw, dict):
            raise InputError(f"field 'items.{index}': an item is a JSON object", path=str(path))
        known = {key: value for key, value in raw.items() if key not in _BRIDGE_IGNORED_FIELDS}
        try:
            entry = _BridgeItemModel.model_validate(known)
        except ValidationError as error:
            raise _validation_error(error, path, prefix=f"items.{index}.") from None
        quilt = None
        if (entry.rows is None) != (entry.cols is None):
            raise InputError(
                f"field 'items.{index}': give both rows and cols, or neither", path=str(path)
            )
        if entry.rows is not None and entry.cols is not None and entry.rows * entry.cols > 1:
            quilt = (entry.cols, entry.rows)
        try:
            source = _resolve_source(entry.uri, path.parent)
        except InputError as error:
            raise InputError(f"field 'items.{index}.uri': {error}", path=str(path)) from None
        # Bridge's durationMS is the still's time on screen; for a video Bridge plays it
        # through, so the kiosk does too.
        kind = playable_kind(source)
        items.append(
            _item(
                source,
                seconds=entry.durationMS / 1000.0 if kind != "video" else None,
                transition=Transition(),
                quilt=quilt,
                aspect=entry.aspect,
                rgbd=bool(entry.isRGBD),
            )
        )
    return Playlist(tuple(items), model.loop, path, "bridge", model.name or path.stem)


def _load_json(path: Path) -> Playlist:
    text = _read_text(path)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise InputError(
            f"malformed JSON at line {error.lineno} column {error.colno}: {error.msg}",
            path=str(path),
        ) from None
    except RecursionError:
        raise InputError("JSON nested too deeply", path=str(path)) from None
    if not isinstance(data, dict):
        raise InputError("a playlist is a JSON object", path=str(path))
    if "version" in data:
        return _load_lfd(path, data)
    if "items" in data and ("name" in data or any("uri" in i for i in _dicts(data["items"]))):
        return _load_bridge(path, data)
    raise InputError(
        "not a playlist: expected our form ({'version': 1, 'items': [...]}) or a Looking "
        "Glass Bridge playlist ({'name', 'loop', 'items': [{'uri', ...}]})",
        path=str(path),
    )


def _dicts(value: object) -> list[dict[str, Any]]:
    return [entry for entry in value if isinstance(entry, dict)] if isinstance(value, list) else []


def _load_m3u(path: Path) -> Playlist:
    items: list[PlaylistItem] = []
    seconds: float | None = None
    for number, raw in enumerate(_read_text(path).splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#EXTINF:"):
            value = line[len("#EXTINF:") :].split(",", 1)[0].split()[0:1]
            try:
                duration = float(value[0]) if value else -1.0
            except ValueError:
                raise InputError(
                    f"line {number}: #EXTINF duration {value[0]!r} is not a number",
                    path=str(path),
                ) from None
            if not math.isfinite(duration) or duration > MAX_ITEM_SECONDS:
                raise InputError(
                    f"line {number}: #EXTINF duration {value[0]} is beyond the "
                    f"{MAX_ITEM_SECONDS:g} s (24 h) cap per item",
                    path=str(path),
                )
            # -1 (and 0) is M3U for "length unknown": the default for a still, whole video.
            seconds = duration if duration > 0 else None
            continue
        if line.startswith("#"):
            continue
        try:
            source = _resolve_source(line, path.parent)
        except InputError as error:
            raise InputError(f"line {number}: {error}", path=str(path)) from None
        items.append(_item(source, seconds=seconds, transition=Transition()))
        seconds = None
        if len(items) > MAX_ITEMS:
            raise InputError(f"more than {MAX_ITEMS} items", path=str(path))
    return Playlist(tuple(items), True, path, "m3u", path.stem)


def load_playlist(
    path: str | os.PathLike[str], *, folder_transition: Transition | None = None
) -> Playlist:
    """Read a playlist in any of the four forms.

    Parameters
    ----------
    path
        A folder (every playable file in it, by name), a ``.json`` file (ours when it has a
        ``version``, else the Looking Glass Bridge form), or an ``.m3u``/``.m3u8`` file.
    folder_transition
        The transition between the files of a folder (default: cut).

    Returns
    -------
    Playlist

    Raises
    ------
    InputError
        Missing or unreadable path, malformed JSON, an unknown field (named), a number out
        of its range (named, with the cap), a newer schema version, a network URL.
    """
    path = Path(path)
    if path.is_dir():
        return _load_folder(path, folder_transition or Transition())
    if not path.exists():
        raise InputError("no such playlist file or folder", path=str(path))
    suffix = path.suffix.lower()
    if suffix == ".json":
        return _load_json(path)
    if suffix in (".m3u", ".m3u8"):
        return _load_m3u(path)
    if not path.exists():
        raise InputError("no such playlist file or folder", path=str(path))
    raise InputError(
        "not a playlist: give a folder, a .json playlist or an .m3u/.m3u8 file", path=str(path)
    )


# --------------------------------------------------------------------------- hot reload


Signature = tuple[tuple[str, int, int, int], ...]


def _stat_key(path: Path) -> tuple[str, int, int, int]:
    try:
        status = path.stat()
    except OSError:
        return (str(path), -1, -1, -1)
    return (str(path), status.st_ino, status.st_size, status.st_mtime_ns)


def playlist_signature(path: str | os.PathLike[str], playlist: Playlist | None) -> Signature:
    """A fingerprint that changes when the playlist or any file it names changes.

    One ``stat`` per file (inode, size, mtime in ns): no reading, no hashing, so it is cheap
    enough to take every few seconds. A folder also contributes its listing, so an added or
    removed file changes it.

    Parameters
    ----------
    path
        The playlist file or folder.
    playlist
        The playlist last read from it (its sources are stat'ed), or None.

    Returns
    -------
    Signature
        Comparable with ``==``; a missing file has ``-1`` fields.
    """
    path = Path(path)
    keys = [_stat_key(path)]
    if path.is_dir():
        try:
            names = sorted(entry.name for entry in os.scandir(path))
        except OSError:
            names = []
        keys.extend(_stat_key(path / name) for name in names if playable_kind(name))
    elif playlist is not None:
        keys.extend(_stat_key(item.source) for item in playlist.items)
    return tuple(keys)
