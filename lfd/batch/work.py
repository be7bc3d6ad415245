"""Converting one batch item: hash, skip, convert once per view rig, interlace per profile.

This is the part a worker runs; it does not import Ray (the same function runs in the
plain loop, in a Ray actor, and in the tests).

Sharing. Views depend on a profile only through its *view rig*: the quilt preset (tile
size, view count), the view cone and the panel's width in inches (the depth budget,
:func:`conversion.geometry.depth_budget`). Profiles with the same rig (units of one model:
a fleet) share one conversion; each further profile costs one interlace
(:func:`conversion.interlace.interlace`) and one PNG. One quilt is written per rig.

Names. Every output is named by a hash of the input bytes (and the depth's), the item's
settings, the lfd version and, for a panel image, the profile's render parameters and
tone; for a quilt, the rig. Same inputs → same names, so an output that exists is done
and is skipped; a changed input or setting gets new names. Outputs are written under a
temporary name in their folder and renamed when complete (on an object store the upload
appears whole), so a killed batch leaves no half-written output.

Encoding. A rig's quilt and panel images are PNG-encoded on up to ``threads`` threads at
once (the deflate releases the GIL), as :func:`conversion.pipeline.write_conversion` does:
on 2 cores that is 40-50 ms of a Portrait item's ~400 ms, the largest part of what a
1-worker batch lost to the plain loop (measured, ``docs/benchmarks.md``). With one thread
(one worker per core) the encodes run one after another: the other core has its own worker.

Layout under the output folder ``OUT``::

    OUT/<profile>/<stem>-<hash16>.png              panel image, one per profile
    OUT/quilts/<stem>-<hash16>_qs{c}x{r}a{aspect}.png  quilt, one per view rig
    OUT/<profile>/<stem>-<hash16>.mp4              panel video (video items)
    OUT/quilts/<stem>-<hash16>_qs...mp4            quilt video

Public API
----------
- :func:`convert_item` ``(item, profiles, out, *, threads=None) -> dict`` (a report record)
- :func:`item_key` ``(data, depth_data, settings) -> str``
- :func:`view_rig` ``(profile, views) -> tuple``
- :func:`usable_cores` ``() -> int``
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import posixpath
import tempfile
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any, NamedTuple

from lfd import __version__
from lfd.batch.items import BatchItem
from lfd.errors import InputError, LfdError

__all__ = [
    "MAX_ITEM_BYTES",
    "convert_item",
    "item_key",
    "profile_key",
    "usable_cores",
    "view_rig",
]

#: Largest input read (as :data:`lfd.files.MAX_INPUT_FILE_BYTES` for pictures; videos 16 GiB).
MAX_ITEM_BYTES = 1 << 30
MAX_VIDEO_BYTES = 16 << 30

#: Length of the hash in output names (hex digits: 64 bits, collisions ~2^-32 at 2^16 items).
HASH_DIGITS = 16


def usable_cores() -> int:
    """Cores this process may run on (its CPU affinity: ``taskset``, cgroups), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _page_faults() -> int:
    """Minor page faults of this process so far (``getrusage``; 0 where it is missing)."""
    try:
        import resource
    except ImportError:  # not on a POSIX system
        return 0
    return int(resource.getrusage(resource.RUSAGE_SELF).ru_minflt)


def _worker_name() -> str:
    """``host:pid`` of this process: which worker converted an item (per-worker occupancy)."""
    import socket

    return f"{socket.gethostname()}:{os.getpid()}"


def _digest(*parts: bytes | str) -> str:
    hasher = hashlib.sha256()
    for part in parts:
        data = part.encode() if isinstance(part, str) else part
        hasher.update(len(data).to_bytes(8, "little"))
        hasher.update(data)
    return hasher.hexdigest()


def item_key(data: bytes, depth_data: bytes | None, settings: Mapping[str, Any]) -> str:
    """The hash of what decides an item's pixels: input bytes, depth bytes, settings, version."""
    return _digest(
        "lfd-batch-1",
        __version__,
        hashlib.sha256(data).hexdigest(),
        "" if depth_data is None else hashlib.sha256(depth_data).hexdigest(),
        json.dumps(dict(settings), sort_keys=True),
    )


def view_rig(profile: Any, views: int | None) -> tuple[Any, ...]:
    """What views depend on in a profile (see the module docstring): equal rigs share views."""
    preset = profile.viewing.quilt
    return (
        preset.columns,
        preset.rows,
        preset.width,
        preset.height,
        float(preset.aspect),
        float(profile.viewing.view_cone),
        profile.panel.width / profile.panel.dpi,
        views,
    )


def profile_key(profile: Any) -> str:
    """The hash of what decides a panel image in a profile: render parameters and tone."""
    from lfd.profiles import render_parameters

    colour = getattr(profile, "colour", None)
    return _digest(repr(render_parameters(profile)), repr(view_rig(profile, None)), repr(colour))


def _slug(name: str) -> str:
    kept = "".join(c if c.isalnum() or c in "-_." else "_" for c in name)
    return kept.strip("._") or "profile"


def _stem(source: str) -> str:
    base = posixpath.basename(source.rsplit("?", 1)[0])
    return _slug(posixpath.splitext(base)[0])[:60]


class _Output:
    """The output folder, local or an fsspec URL, written atomically."""

    def __init__(self, out: str) -> None:
        import fsspec
        from fsspec.implementations.local import LocalFileSystem

        self.fs, self.root = fsspec.core.url_to_fs(out)
        self.local = isinstance(self.fs, LocalFileSystem)
        self.root = self.root.rstrip("/")

    def path(self, *parts: str) -> str:
        return "/".join([self.root, *parts])

    def exists(self, path: str) -> bool:
        return bool(self.fs.exists(path))

    def glob(self, pattern: str) -> list[str]:
        return list(self.fs.glob(pattern))

    def put(self, scratch: Path, final: str) -> None:
        """Move a finished scratch file to ``final``: temp name in its folder, then rename."""
        folder, name = posixpath.split(final)
        temporary = f"{folder}/.{name}.{os.getpid()}.{os.urandom(4).hex()}.tmp"
        if self.local:
            Path(folder).mkdir(parents=True, exist_ok=True)
            # The scratch file is already in the output folder (same filesystem).
            os.replace(scratch, final)
            return
        self.fs.makedirs(folder, exist_ok=True)
        try:
            self.fs.put_file(str(scratch), temporary)
            self.fs.mv(temporary, final)
        finally:
            with contextlib.suppress(OSError, FileNotFoundError):
                if self.fs.exists(temporary):
                    self.fs.rm(temporary)

    @contextlib.contextmanager
    def scratch(self, final: str) -> Any:
        """A local file to write ``final``'s bytes to (its extension kept), removed after."""
        suffix = posixpath.splitext(final)[1]
        if self.local:
            folder = Path(final).parent
            folder.mkdir(parents=True, exist_ok=True)
        else:
            folder = Path(tempfile.gettempdir())
        name = f".{posixpath.basename(final)}.{os.getpid()}.{os.urandom(4).hex()}.tmp{suffix}"
        path = folder / name
        try:
            yield path
        finally:
            path.unlink(missing_ok=True)


def _read(url: str, limit: int) -> bytes:
    """An input's bytes, at most ``limit`` (larger is refused, not truncated)."""
    import fsspec

    try:
        fs, path = fsspec.core.url_to_fs(url)
        if fs.isdir(path):
            raise InputError("is a folder, not a file", path=url)
        with fs.open(path, "rb") as handle:
            data = handle.read(limit + 1)
    except FileNotFoundError:
        raise InputError("no such file", path=url) from None
    except (OSError, ValueError) as error:
        raise InputError(f"cannot read: {str(error).splitlines()[0]}", path=url) from None
    if len(data) > limit:
        raise InputError(f"larger than {limit >> 20} MiB", path=url)
    if not data:
        raise InputError("the file is empty", path=url)
    return data


def _one_line(error: BaseException) -> str:
    text = str(error).strip().splitlines()
    message = text[0] if text else type(error).__name__
    if isinstance(error, LfdError):
        return message
    return f"{type(error).__name__}: {message}"


def _groups(profiles: Sequence[Any], views: int | None) -> list[list[Any]]:
    groups: dict[tuple[Any, ...], list[Any]] = {}
    for profile in profiles:
        groups.setdefault(view_rig(profile, views), []).append(profile)
    return list(groups.values())


def _planned(
    item: BatchItem, key: str, profiles: Sequence[Any], views: int | None, output: _Output
) -> list[tuple[list[Any], str, dict[str, str]]]:
    """Per view rig: its profiles, the quilt's name prefix, and profile name -> panel path."""
    extension = ".mp4" if item.is_video else ".png"
    stem = _stem(item.source)
    plan = []
    for group in _groups(profiles, views):
        rig_hash = _digest(key, repr(view_rig(group[0], views)))[:HASH_DIGITS]
        panels = {
            profile.name: output.path(
                _slug(profile.name),
                f"{stem}-{_digest(key, profile_key(profile))[:HASH_DIGITS]}{extension}",
            )
            for profile in group
        }
        plan.append((group, output.path("quilts", f"{stem}-{rig_hash}"), panels))
    return plan


def _done(output: _Output, quilt_prefix: str, panels: Mapping[str, str], extension: str) -> bool:
    quilts = [q for q in output.glob(f"{quilt_prefix}_qs*") if q.endswith(extension)]
    return bool(quilts) and all(output.exists(path) for path in panels.values())


def _local_input(url: str, data: bytes, stack: contextlib.ExitStack) -> str:
    """A local path holding ``data``: the file itself when local, else a scratch copy."""
    if "://" not in url or url.startswith("file://"):
        return url.removeprefix("file://")
    suffix = posixpath.splitext(url)[1]
    # The ExitStack closes (and so deletes) the copy when the item is done.
    handle = stack.enter_context(tempfile.NamedTemporaryFile(suffix=suffix, prefix="lfd-batch-"))  # noqa: SIM115
    handle.write(data)
    handle.flush()
    return handle.name


class _Stages:
    """The stage an item is in (for a failure's record), and the wall and CPU seconds of each.

    CPU seconds are the process's (every thread's), so with encodes on other threads a
    stage's CPU may exceed its wall time; they hardly move with other jobs' load, which is
    what makes them comparable between runs on a shared machine.
    """

    def __init__(self) -> None:
        self.now = "read"
        self.seconds: dict[str, float] = {}
        self.cpu: dict[str, float] = {}
        self._since = time.perf_counter()
        self._cpu_since = time.process_time()

    def enter(self, stage: str) -> None:
        """Close the current stage's interval and start ``stage``."""
        now, cpu_now = time.perf_counter(), time.process_time()
        self.seconds[self.now] = self.seconds.get(self.now, 0.0) + now - self._since
        self.cpu[self.now] = self.cpu.get(self.now, 0.0) + cpu_now - self._cpu_since
        self.now, self._since, self._cpu_since = stage, now, cpu_now

    def rounded(self) -> tuple[dict[str, float], dict[str, float]]:
        """Wall and CPU seconds per stage so far (the current one included), to 0.1 ms."""
        self.enter(self.now)
        return (
            {name: round(value, 4) for name, value in self.seconds.items()},
            {name: round(value, 4) for name, value in self.cpu.items()},
        )


class _Writer:
    """Encodes and writes a rig's images, up to ``threads`` at once (see the module docstring).

    Used as a context manager: leaving it waits for every write, so no encode outlives the
    item (and its scratch file is removed) even when a later stage fails.
    """

    def __init__(self, output: _Output, threads: int, stages: _Stages) -> None:
        self.output, self.stages = output, stages
        self.pool = ThreadPoolExecutor(max_workers=threads) if threads > 1 else None
        self.pending: list[tuple[str, str, Future[None]]] = []
        self.written: dict[str, str] = {}

    def __enter__(self) -> _Writer:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=True)

    def _write(self, final: str, array: Any) -> None:
        from conversion.imageio import write_image

        with self.output.scratch(final) as scratch:
            write_image(scratch, array)
            self.output.put(scratch, final)

    def submit(self, kind: str, final: str, array: Any) -> None:
        """Write ``array`` to ``final`` (now with one thread, else on the pool)."""
        if self.pool is None:
            resumed = self.stages.now
            self.stages.enter("write")
            self._write(final, array)
            self.written[kind] = final
            self.stages.enter(resumed)
            return
        self.pending.append((kind, final, self.pool.submit(self._write, final, array)))

    def finish(self) -> dict[str, str]:
        """Wait for every write; kind -> path. Re-raises the first write's failure."""
        self.stages.enter("write")
        for kind, final, job in self.pending:
            job.result()
            self.written[kind] = final
        self.pending.clear()
        return self.written


class _Job(NamedTuple):
    """One item's conversion: local input files, settings, the plan, where and how far."""

    local: str
    depth_local: str | None
    settings: Mapping[str, Any]
    plan: list[tuple[list[Any], str, dict[str, str]]]
    output: _Output
    stages: _Stages  # the stage now (for the report of a failure) and the time in each
    threads: int  # PNG encodes at once


def _convert_picture(job: _Job) -> tuple[dict[str, str], list[str]]:
    local, depth_local, settings, plan, output, stages, threads = job
    from conversion.interlace import interlace
    from conversion.pipeline import convert
    from conversion.quilt import format_quilt_name
    from lfd.profiles import render_parameters

    notes: list[str] = []
    with _Writer(output, threads, stages) as writer:
        for rig, (group, quilt_prefix, panels) in enumerate(plan):
            stages.enter("convert")
            result = convert(
                local,
                profile=group[0],
                depth=depth_local,
                depth_kind=settings.get("depth_kind", "inverse"),
                depth_model=settings.get("depth_model", "auto"),
                inpaint=settings.get("inpaint", "layered"),
                views=settings.get("views"),
                depthiness=settings.get("depthiness", 1.0),
                fit=settings.get("fit", "cover"),
            )
            notes += [n for n in result.warnings if n not in notes]
            folder, prefix = posixpath.split(quilt_prefix)
            quilt_path = f"{folder}/{format_quilt_name(prefix, result.layout)}"
            # Each image is encoded as soon as it exists, while the next is interlaced.
            writer.submit("quilt" if rig == 0 else f"quilt:{rig}", quilt_path, result.quilt)
            for index, profile in enumerate(group):
                if index == 0:
                    panel = result.panel
                else:
                    # Same rig, so the same quilt: what convert() would interlace for it.
                    stages.enter("interlace")
                    panel = interlace(result.quilt, render_parameters(profile), result.layout)
                    colour = getattr(profile, "colour", None)
                    if colour is not None:
                        from conversion.tone import apply_tone_response

                        panel = apply_tone_response(panel, colour)
                writer.submit(f"panel:{profile.name}", panels[profile.name], panel)
            del result, panel  # one rig's images at a time
            written = writer.finish()
    return written, notes


def _convert_video(job: _Job) -> tuple[dict[str, str], list[str]]:
    local, depth_local, settings, plan, output, stages, _ = job
    from conversion.video import convert_video

    written: dict[str, str] = {}
    notes: list[str] = []
    model = settings.get("depth_model", "heuristic")
    for rig, (group, quilt_prefix, panels) in enumerate(plan):
        for index, profile in enumerate(group):
            stages.enter("convert")
            final_panel = panels[profile.name]
            with (
                output.scratch(final_panel) as scratch_panel,
                tempfile.TemporaryDirectory(prefix="lfd-batch-quilt-") as quilt_dir,
            ):
                quilt_target = Path(quilt_dir) / f"{posixpath.basename(quilt_prefix)}.mp4"
                result = convert_video(
                    local,
                    panel_path=scratch_panel,
                    quilt_path=quilt_target if index == 0 else None,
                    profile=profile,
                    views=settings.get("views"),
                    depth_path=depth_local,
                    depth_kind=settings.get("depth_kind", "inverse"),
                    depth_model="heuristic" if model == "auto" else model,
                    depthiness=settings.get("depthiness", 1.0),
                    fit=settings.get("fit", "cover"),
                )
                notes += [n for n in result.warnings if n not in notes]
                if result.broken is not None:
                    notes.append(f"the video breaks at {result.broken}; frames before it kept")
                stages.enter("write")
                output.put(Path(result.written["panel"]), final_panel)
                written[f"panel:{profile.name}"] = final_panel
                if index == 0:
                    produced = Path(result.written["quilt"])
                    final_quilt = f"{posixpath.dirname(quilt_prefix)}/{produced.name}"
                    with output.scratch(final_quilt) as scratch_quilt:
                        os.replace(produced, scratch_quilt)
                        output.put(scratch_quilt, final_quilt)
                    written["quilt" if rig == 0 else f"quilt:{rig}"] = final_quilt
    return written, notes


def convert_item(
    item: BatchItem, profiles: Sequence[Any], out: str, *, threads: int | None = None
) -> dict[str, Any]:
    """Convert one item for every profile; never raises for a problem with the item.

    Parameters
    ----------
    item
        What to convert.
    profiles
        Resolved :class:`lfd.profiles.DisplayProfile` values (at least one).
    out
        The output folder (a local path or an fsspec URL).
    threads
        PNG encodes at once (the worker's share of the cores); None: :func:`usable_cores`.

    Returns
    -------
    dict
        A report record: ``source``, ``status`` (``"converted"``, ``"skipped"`` or
        ``"failed"``), ``seconds``; when done, ``outputs`` (kind -> path or URL) and
        ``notes``; when converted, ``cpu_seconds`` (the process's CPU time over the item,
        every thread: in a worker, which converts one item at a time, the item's cost in
        core-seconds), ``stage_seconds`` (stage -> wall seconds of the
        worker's main thread: ``read`` covers the read, hash and skip check, ``write``
        the wait for encodes still running), ``stage_cpu_seconds`` (stage -> the
        process's CPU seconds while the main thread was in it), ``page_faults`` (minor
        faults over the item: memory the process had to map afresh) and ``worker``
        (``host:pid``); when failed, ``stage`` (``read``, ``convert``, ``interlace``,
        ``write``) and ``reason`` (one line).
    """
    started, cpu_started = time.perf_counter(), time.process_time()
    faults_started = _page_faults()
    stages = _Stages()
    threads = max(1, threads if threads is not None else usable_cores())
    record: dict[str, Any] = {"source": item.source}
    try:
        output = _Output(out)
        limit = MAX_VIDEO_BYTES if item.is_video else MAX_ITEM_BYTES
        data = _read(item.source, limit)
        depth_data = None if item.depth is None else _read(item.depth, MAX_ITEM_BYTES)
        key = item_key(data, depth_data, item.settings)
        plan = _planned(item, key, profiles, item.settings.get("views"), output)
        extension = ".mp4" if item.is_video else ".png"
        record["key"] = key[:HASH_DIGITS]
        if all(_done(output, prefix, panels, extension) for _, prefix, panels in plan):
            outputs = {f"panel:{n}": p for _, _, panels in plan for n, p in panels.items()}
            for index, (_, prefix, _) in enumerate(plan):
                quilts = [q for q in output.glob(f"{prefix}_qs*") if q.endswith(extension)]
                outputs["quilt" if index == 0 else f"quilt:{index}"] = quilts[0]
            record.update(status="skipped", outputs=outputs)
            return record
        with contextlib.ExitStack() as stack:
            local = _local_input(item.source, data, stack)
            depth_local = (
                None if item.depth is None else _local_input(item.depth, depth_data or b"", stack)
            )
            del data, depth_data  # one item at a time: the decoded picture is what stays
            run = _convert_video if item.is_video else _convert_picture
            job = _Job(local, depth_local, item.settings, plan, output, stages, threads)
            written, notes = run(job)
        stage_wall, stage_cpu = stages.rounded()
        record.update(
            status="converted",
            outputs=written,
            notes=notes,
            cpu_seconds=round(time.process_time() - cpu_started, 4),
            stage_seconds=stage_wall,
            stage_cpu_seconds=stage_cpu,
            page_faults=_page_faults() - faults_started,
            worker=_worker_name(),
        )
    except (Exception, MemoryError) as error:  # one item's failure never aborts the batch
        record.update(status="failed", stage=stages.now, reason=_one_line(error))
    finally:
        record["seconds"] = round(time.perf_counter() - started, 4)
    return record
