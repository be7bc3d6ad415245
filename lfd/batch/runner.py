"""Running a batch on Ray: a pool of actors, one item at a time each, and the report.

Ray Core actors, not Ray Data: an item is one call with a small argument (its URL and
settings) and a small result (the report record), so no picture crosses the object store
and no worker holds more than the item it converts (plus its loaded modules and depth
model, kept warm between items). A video is one call on one actor, never split, so its
temporal state stays together. Local by default (``ray.init`` with ``workers`` CPUs, no
dashboard, quiet logs); ``address`` joins a running cluster.

The report ``OUT/batch-report.jsonl`` has one JSON object per item (the record of
:func:`lfd.batch.work.convert_item`) and is rewritten atomically at most once a second
(and at most once per 20 times a rewrite takes, for a long batch) and at the end, so it
is always whole; a killed batch loses at most the records since the last rewrite, and
the rerun finds those items' outputs and skips them.

Public API
----------
- :func:`batch_convert` ``(inputs, profiles, out, ...) -> BatchResult``
- :class:`BatchResult`
- :data:`REPORT_NAME`
- :func:`require_ray` ``() -> module``
"""

from __future__ import annotations

import contextlib
import json
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from lfd.batch.items import BatchItem, check_settings, collect_items
from lfd.batch.work import usable_cores
from lfd.errors import BackendUnavailableError, InputError

__all__ = ["INSTALL_HINT", "REPORT_NAME", "BatchResult", "batch_convert", "require_ray"]

#: The report's name in the output folder.
REPORT_NAME = "batch-report.jsonl"

#: What to install for ``lfd batch``.
INSTALL_HINT = "pip install 'lfd[batch]'"

#: Seconds between report rewrites while the batch runs (at least).
REPORT_EVERY_S = 1.0

#: ...and at least this many times the last rewrite took, so that rewriting a long batch's
#: whole report (1 kB a record) takes at most 1/20 of the driver's time.
REPORT_EVERY_WRITES = 20.0

#: Environment variables passed on to the workers (fsspec and S3 endpoint/credentials).
FORWARDED_ENV_PREFIXES = ("AWS_", "FSSPEC_")

#: ``progress(done, total, elapsed_s)``, called after every item.
BatchProgress = Callable[[int, int, float], None]


def require_ray() -> Any:
    """Ray and fsspec, or a one-line :class:`BackendUnavailableError` saying how to install.

    Raises
    ------
    BackendUnavailableError
        Ray or fsspec is not importable.
    """
    try:
        import fsspec  # noqa: F401
        import ray
    except ImportError as error:
        raise BackendUnavailableError(
            f"lfd batch needs Ray and fsspec ({error.name or 'ray'} is not installed): "
            f"{INSTALL_HINT}"
        ) from None
    return ray


@dataclass(slots=True)
class BatchResult:
    """What a batch did.

    Attributes
    ----------
    records
        One report record per item, in input order.
    seconds
        Wall time, Ray start included.
    workers
        Actors used.
    report
        Where the report is (path or URL).
    """

    records: list[dict[str, Any]] = field(default_factory=list)
    seconds: float = 0.0
    workers: int = 0
    report: str = ""

    def count(self, status: str) -> int:
        """Items with this status (``converted``, ``skipped``, ``failed``)."""
        return sum(1 for record in self.records if record.get("status") == status)

    @property
    def exit_status(self) -> int:
        """0 when every item was converted or skipped, 1 when some failed."""
        return 1 if self.count("failed") else 0


#: Thread-count variables of the numeric libraries, set to the worker's share of the cores
#: in its environment (before numba or OpenMP start their pools), so that ``N`` workers on
#: ``C`` cores run ``C`` threads in all, not ``N * C`` fighting for the cores.
THREAD_ENV = ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")

#: glibc's allocator settings for a worker (``GLIBC_TUNABLES``, read at process start): no
#: ``mmap`` for large blocks and the heap trimmed only above 1 GiB free, so the arrays one
#: item frees (a 12 MP picture is 36 MB, its depth 48 MB, a Portrait quilt 34 MB) are
#: reused by the next item instead of being unmapped and faulted in again page by page.
#: Measured (docs/benchmarks.md, ``bench/batch_bench.py --cpu-compare``): a 12 MP item for
#: three units took 28 000-31 000 minor faults and 0.16 s of system CPU in one process,
#: with this 0 faults and 0.03 s; in a worker 31 000 faults became 10 700 and the item's CPU
#: fell 14 %. On a VM that hands freed guest pages back to its host (free page reporting)
#: faulting in memory that stayed free a few seconds cost 2-3x more than right after the
#: free. The worker's resident size stays near its largest item's peak (443 against 426
#: MB for that item). A ``GLIBC_TUNABLES`` in the driver's environment is passed on
#: instead (the user's wins).
WORKER_MALLOC_TUNABLES = "glibc.malloc.mmap_max=0:glibc.malloc.trim_threshold=1073741824"

#: OpenMP's idle threads sleep at once (``OMP_WAIT_POLICY=PASSIVE``) instead of spinning
#: first (libgomp spins up to 300 000 rounds at the end of a parallel region). A worker of
#: two threads spent 7-12 % more CPU per item spinning on a shared machine (measured with
#: ``--cpu-compare``), CPU its PNG encodes and the other workers could use; an item runs
#: only about 7 parallel kernels (counted), so waking the threads again costs under 1 ms.
#: numba's ``omp`` threading layer is libgomp. The driver's own ``OMP_WAIT_POLICY`` wins.
WORKER_OMP_WAIT_POLICY = "PASSIVE"


class _Worker:
    """A Ray actor: converts items one at a time, for the profiles and folder of each call."""

    def __init__(self, threads: int) -> None:
        # The environment (THREAD_ENV) caps the pools; these set what the kernels use.
        import cv2
        import numba

        self.threads = threads
        numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
        cv2.setNumThreads(threads)

    def convert(self, item: BatchItem, profiles: Sequence[Any], out: str) -> dict[str, Any]:
        from lfd.batch.work import convert_item

        return convert_item(item, profiles, out, threads=self.threads)

    def refault_count(self, megabytes: int) -> int:
        """Minor page faults of a second ``megabytes`` array after a first one was freed."""
        import resource

        import numpy as np

        size = megabytes << 20
        first = np.ones(size, dtype=np.uint8)
        del first
        before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        second = np.ones(size, dtype=np.uint8)
        faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before
        del second
        return int(faults)

    def thread_counts(self) -> dict[str, Any]:
        """The threads this worker runs with: numba (used, pool), OpenCV, and THREAD_ENV."""
        import cv2
        import numba

        return {
            "numba": numba.get_num_threads(),
            "numba_pool": numba.config.NUMBA_NUM_THREADS,
            "opencv": cv2.getNumThreads(),
            "env": {name: os.environ.get(name) for name in THREAD_ENV},
            "glibc_tunables": os.environ.get("GLIBC_TUNABLES"),
            "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY"),
        }


#: Warm actors kept between batches of one process while its Ray runs: key and actors.
_pool: dict[str, Any] = {}


def _actor_class(ray: Any, threads: int) -> tuple[Any, dict[str, str]]:
    """The actor class for workers of ``threads`` threads, and the environment it gets."""
    # Object-store settings (endpoint, credentials) reach the workers as the driver has them.
    env = {k: v for k, v in os.environ.items() if k.startswith(FORWARDED_ENV_PREFIXES)}
    env.update(dict.fromkeys(THREAD_ENV, str(threads)))
    env["GLIBC_TUNABLES"] = os.environ.get("GLIBC_TUNABLES", WORKER_MALLOC_TUNABLES)
    env["OMP_WAIT_POLICY"] = os.environ.get("OMP_WAIT_POLICY", WORKER_OMP_WAIT_POLICY)
    options: dict[str, Any] = {"num_cpus": 1, "max_restarts": 0, "runtime_env": {"env_vars": env}}
    return ray.remote(**options)(_Worker), env


def _actors(ray: Any, count: int, threads: int) -> list[Any]:
    """``count`` actors, reusing the warm ones an earlier batch of this process left."""
    actor_class, env = _actor_class(ray, threads)
    key = json.dumps([ray.get_runtime_context().get_job_id(), threads, env])
    if _pool.get("key") != key:
        for actor in _pool.get("actors", []):
            with contextlib.suppress(Exception):
                ray.kill(actor)
        _pool.update(key=key, actors=[])
    actors: list[Any] = _pool["actors"]
    while len(actors) < count:
        actors.append(actor_class.remote(threads))
    return actors[:count]


def _replace_actor(ray: Any, dead: Any, threads: int) -> Any:
    """A fresh actor in the place of one that died."""
    actors: list[Any] = _pool.get("actors", [])
    with contextlib.suppress(Exception):
        ray.kill(dead)
    if dead in actors:
        actors.remove(dead)
    fresh = _actor_class(ray, threads)[0].remote(threads)
    actors.append(fresh)
    return fresh


class _Report:
    """The report file: the latest record per source, rewritten whole and atomically."""

    def __init__(self, out: str, resume: bool) -> None:
        import fsspec
        from fsspec.implementations.local import LocalFileSystem

        self.fs, root = fsspec.core.url_to_fs(out)
        self.local = isinstance(self.fs, LocalFileSystem)
        self.path = f"{root.rstrip('/')}/{REPORT_NAME}"
        self.url = out.rstrip("/") + "/" + REPORT_NAME
        self.records: dict[str, dict[str, Any]] = {}
        self.written_at = 0.0
        self.interval = REPORT_EVERY_S
        if resume and self.fs.exists(self.path):
            with self.fs.open(self.path, "rb") as handle:
                for line in handle.read().decode("utf-8", "replace").splitlines():
                    with contextlib.suppress(json.JSONDecodeError, TypeError, KeyError):
                        record = json.loads(line)
                        self.records[str(record["source"])] = record

    def add(self, record: dict[str, Any]) -> None:
        self.records[record["source"]] = record
        if time.monotonic() - self.written_at >= self.interval:
            self.write()

    def write(self) -> None:
        began = time.monotonic()
        data = "".join(json.dumps(r, sort_keys=True) + "\n" for r in self.records.values())
        if self.local:
            from lfd.files import atomic_write_bytes, make_folder

            make_folder(os.path.dirname(self.path))
            atomic_write_bytes(self.path, data.encode())
        else:
            temporary = f"{self.path}.{os.getpid()}.tmp"
            self.fs.pipe_file(temporary, data.encode())
            self.fs.mv(temporary, self.path)
        self.written_at = time.monotonic()
        self.interval = max(REPORT_EVERY_S, REPORT_EVERY_WRITES * (self.written_at - began))


def _remove_stale_temporaries(out: str) -> int:
    """Temporary files a killed run left in a local output folder (ours: ``.NAME.PID.HEX.tmp``)."""
    import re

    if "://" in out and not out.startswith("file://"):
        return 0
    root = out.removeprefix("file://")
    pattern = re.compile(r"^\..+\.\d+\.[0-9a-f]{8}\.tmp(\.\w+)?$")
    removed = 0
    for folder, _, names in os.walk(root):
        for name in names:
            if pattern.match(name):
                with contextlib.suppress(OSError):
                    os.unlink(os.path.join(folder, name))
                    removed += 1
    return removed


def _outside_output(items: list[BatchItem], out: str) -> list[BatchItem]:
    """Drop sources inside the output folder: they are an earlier run's outputs."""
    if "://" in out and not out.startswith("file://"):
        root = out.rstrip("/") + "/"
        return [item for item in items if not item.source.startswith(root)]
    root_path = os.path.realpath(out.removeprefix("file://"))
    kept = []
    for item in items:
        source = item.source.removeprefix("file://")
        if (
            "://" in source
            or os.path.commonpath([root_path, os.path.realpath(source)]) != root_path
        ):
            kept.append(item)
    return kept


def _make_output_folder(out: str) -> None:
    """Create the output folder, or raise :class:`InputError` saying why it cannot be."""
    import fsspec
    from fsspec.implementations.local import LocalFileSystem

    fs, root = fsspec.core.url_to_fs(out)
    if isinstance(fs, LocalFileSystem):
        from lfd.files import make_folder

        make_folder(root)
        if not os.access(root, os.W_OK):
            raise InputError("cannot write to the output folder", path=out)
        return
    try:
        fs.makedirs(root, exist_ok=True)
    except (OSError, ValueError) as error:
        first = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise InputError(f"cannot create the output folder: {first}", path=out) from None


#: Seconds to wait for a cluster's port to answer before giving up on ``--address``.
CONNECT_TIMEOUT_S = 5.0


def _probe_address(address: str) -> None:
    """Refuse at once a cluster address where nothing listens (ray.init would wait minutes)."""
    import socket

    if address == "auto":
        return
    hostport = address.split("://", 1)[-1].split("/", 1)[0]
    host, _, port = hostport.rpartition(":")
    if not host or not port.isdigit():
        raise InputError(f"a Ray address is HOST:PORT or ray://HOST:PORT, not {address!r}")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_TIMEOUT_S):
            pass
    except OSError as error:
        reason = error.strerror or type(error).__name__
        raise BackendUnavailableError(
            f"cannot reach the Ray cluster at {address}: {reason}"
        ) from None


def _start_ray(ray: Any, address: str | None, workers: int | None) -> tuple[int, int, bool]:
    """Start or join Ray; return (workers, threads per worker, whether we started it)."""
    started = False
    if address is not None:
        _probe_address(address)
    if not ray.is_initialized():
        options: dict[str, Any] = {
            "include_dashboard": False,
            "log_to_driver": False,
            "logging_level": "ERROR",
        }
        if address is None:
            options["num_cpus"] = workers or usable_cores()
            # Ray starts its workers at nice 15; on a machine shared with anything else that
            # slows every item (a numba parallel region waits for its slowest thread). The
            # raylet reads this at start; a cluster keeps its own setting.
            os.environ.setdefault("RAY_worker_niceness", "0")
        else:
            options["address"] = address
        try:
            ray.init(**options)
        except (ConnectionError, RuntimeError, ValueError, TimeoutError) as error:
            where = f"the Ray cluster at {address}" if address else "a local Ray"
            first = str(error).strip().splitlines()[0] if str(error).strip() else ""
            raise BackendUnavailableError(f"cannot start {where}: {first}") from None
        started = True
    cpus = int(ray.cluster_resources().get("CPU", 1))
    count = max(1, min(workers or cpus, cpus))
    threads = max(1, usable_cores() // count) if address is None else 1
    return count, threads, started


def batch_convert(
    inputs: Sequence[str],
    profiles: Sequence[Any],
    out: str,
    *,
    manifests: Sequence[str] = (),
    address: str | None = None,
    workers: int | None = None,
    resume: bool = False,
    settings: Mapping[str, Any] | None = None,
    progress: BatchProgress | None = None,
) -> BatchResult:
    """Convert many pictures and videos for several profiles, on Ray.

    Parameters
    ----------
    inputs
        Files, folders, globs or manifests (fsspec URLs or local paths):
        :func:`lfd.batch.items.collect_items`.
    profiles
        Profile names (anything :func:`lfd.profiles.resolve_profile` takes) or
        :class:`lfd.profiles.DisplayProfile` values.
    out
        The output folder (a local path or an fsspec URL such as ``s3://bucket/out``).
    manifests
        Further manifests (CSV or JSON Lines).
    address
        A Ray cluster to join (``ray://host:10001`` or ``host:6379``); None: a local Ray.
    workers
        Actors (default: every CPU of the Ray cluster; locally the machine's cores).
    settings
        Defaults for every item (keys of :data:`lfd.batch.items.ITEM_SETTINGS`); a
        manifest row's own settings win.
    resume
        Keep the earlier report's records and remove the temporary files a killed run
        left; items whose outputs exist are skipped either way.
    progress
        Called as ``progress(done, total, elapsed_s)`` after every item.

    Returns
    -------
    BatchResult
        Per-item records (failures included: a bad item never aborts the batch).

    Raises
    ------
    BackendUnavailableError
        Ray is not installed, or the cluster cannot be reached.
    InputError
        No inputs, an input that names nothing, a bad manifest, or no profile.
    ProfileError, ProfileNotFoundError
        A profile cannot be resolved.
    """
    ray = require_ray()
    from lfd.profiles import resolve_profile

    started = time.perf_counter()
    if not profiles:
        raise InputError("give at least one --profile")
    if workers is not None and workers < 1:
        raise InputError(f"workers must be at least 1, not {workers}")
    resolved = [resolve_profile(p) if isinstance(p, str) else p for p in profiles]
    names = [p.name for p in resolved]
    if len(set(names)) != len(names):
        raise InputError(f"a profile is given twice: {', '.join(names)}")
    defaults = check_settings(settings or {})
    items = [
        replace(item, settings={**defaults, **item.settings})
        for item in _outside_output(collect_items(inputs, manifests=manifests), out)
    ]
    if not items:
        raise InputError("every input is inside the output folder")
    _make_output_folder(out)  # a folder that cannot be made is a usage error, before any work
    report = _Report(out, resume)
    if resume:
        _remove_stale_temporaries(out)
    count, threads, we_started = _start_ray(ray, address, workers)
    count = min(count, len(items))
    actors = _actors(ray, count, threads)
    # The profiles go to the object store once per batch (a few kB), never an image.
    profiles_ref = ray.put(resolved)
    result = BatchResult(workers=count, report=report.url)
    records: dict[int, dict[str, Any]] = {}
    pending: dict[Any, tuple[Any, int]] = {}
    queue = list(enumerate(items))
    queue.reverse()
    try:
        idle = list(actors)
        while queue or pending:
            while queue and idle:
                index, item = queue.pop()
                actor = idle.pop()
                pending[actor.convert.remote(item, profiles_ref, out)] = (actor, index)
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                actor, index = pending.pop(ref)
                try:
                    record = ray.get(ref)
                    idle.append(actor)
                except ray.exceptions.RayError as error:
                    # The worker died (killed, out of memory): the item fails, a new actor
                    # takes the dead one's place.
                    first = str(error).strip().splitlines()[0][:200]
                    record = {
                        "source": items[index].source,
                        "status": "failed",
                        "stage": "worker",
                        "reason": f"the worker died: {first}",
                    }
                    idle.append(_replace_actor(ray, actor, threads))
                records[index] = record
                report.add(record)
                if progress is not None:
                    progress(len(records), len(items), time.perf_counter() - started)
    finally:
        report.write()
        if we_started:
            _pool.clear()
            ray.shutdown()
    result.records = [records[index] for index in sorted(records)]
    result.seconds = time.perf_counter() - started
    return result
