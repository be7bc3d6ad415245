"""Batch conversion benchmark: items/s of ``lfd batch`` on Ray against the plain loop.

::

    python -m bench.batch_bench [--data ../shared/data] [--items 20] [--sets middlebury,12mp]
                                [--chart docs/batch_throughput.png] [--json OUT]
    python -m bench.batch_bench --cpu-compare [--items 4] [--rounds 2] [--sets ...]

What it measures (every figure on the same items in the same run)
-----------------------------------------------------------------
- **Floor: the in-process API loop**, ``conversion.pipeline.convert`` +
  ``write_conversion`` (panel + quilt) per item and profile, in one warm process: what a
  script would do. Every other rate is given as a ratio to it.
- **The CLI loop**: one ``lfd convert IN -o PANEL --quilt Q --profile P`` process per
  item and profile (what a shell loop does; pays process start and imports each time).
- **Ray, 1 and 2 workers** (:func:`lfd.batch.batch_convert`): wall time from the call
  (Ray start and the actors' imports included: "cold") and with Ray and the actors
  already warm from a one-item batch ("warm", the steady state of a long batch).
- For **1 profile** (the Looking Glass Portrait) and **3 profiles** (three Portrait
  units, each with its own lens calibration: a fleet; one conversion, three interlaces).
- On **Middlebury-size** pictures (``middlebury_2005_2006_halfsize`` view1/view5,
  about 620×555) and **12 MP** pictures (4000×3000, the shared photos and Middlebury
  views upscaled with bicubic interpolation, written once to a cache folder).
- **The single-thread item loop**: :func:`lfd.batch.work.convert_item` with one numba,
  OpenCV and encode thread, in this process: what one of two workers on two cores does per
  item. With the loop's wall time per item ``T_loop`` and this one's ``T_1``, two such
  workers can at best give ``2 T_loop / T_1`` times the loop (Amdahl: ``2 - p``, where
  ``p = 2 (1 - T_loop / T_1)`` is the part of the loop's work that already runs on both
  cores). Printed with the loop's CPU-seconds per wall-second.
- **Where a worker's time goes**: the mean ``stage_seconds`` of the 1-worker records
  (read + hash + skip check, convert, interlace, waiting for the PNG writes) and what is
  left between the driver's wall time per item and the worker's (Ray's call, the report).
- **CPU seconds per item** of the loop (this process, every thread), the single-thread
  loop, each Ray worker (the records' ``cpu_seconds``) and the driver: unlike wall times,
  these hardly move with other jobs' load, so a run on a shared machine still shows what
  each configuration costs.
- **Ray's per-call overhead**: the round trip of an empty actor call (median of 200).
- **How busy two workers are**: each worker's item seconds over the wall time, the gap
  between its items, and the tail (from the records' ``worker``).
- ``--cpu-compare`` alone: CPU seconds per item and per stage for 1 against 3 profiles,
  in this process (1 and 2 threads) and in warm Ray workers (1 and 2 threads, and 2 with
  ``OMP_WAIT_POLICY=PASSIVE``), interleaved item by item, with the calls to ``convert``
  and the interlace plans and index tables built per item (:func:`cpu_compare`).
- **Quality**: the Ray panel and quilt files are byte-compared with the loop's; the
  benchmark stops if one differs.

Depth is the embedded heuristic (``depth_model="heuristic"``) in every configuration.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from bench.video_io_bench import cpu_model

REPO = Path(__file__).resolve().parents[1]
#: The single-thread item loop's label (not charted: it is the Amdahl bound's input).
SINGLE = "item loop, 1 thread"
DEFAULT_DATA = REPO.parent / "shared" / "data"
CACHE = Path(tempfile.gettempdir()) / "lfd-batch-bench"
#: The same depth everywhere: the heuristic (a model, when installed, would dominate the cost).
SETTINGS = {"depth_model": "heuristic"}


def middlebury_items(data: Path, count: int) -> list[Path]:
    scenes = sorted(p for p in (data / "middlebury_2005_2006_halfsize").iterdir() if p.is_dir())
    pictures = [scene / f"view{v}.png" for v in (1, 5) for scene in scenes]
    return [p for p in pictures if p.is_file()][:count]


def twelve_mp_items(data: Path, count: int) -> list[Path]:
    """4000×3000 PNGs made by upscaling the shared pictures (cached between runs)."""
    import cv2

    sources = sorted((data / "photos").glob("*.png")) + sorted((data / "photos").glob("*.jpg"))
    sources += middlebury_items(data, 20)
    folder = CACHE / "12mp"
    folder.mkdir(parents=True, exist_ok=True)
    made = []
    for index in range(count):
        path = folder / f"p{index:02d}.png"
        if not path.is_file():
            picture = cv2.imread(str(sources[index % len(sources)]), cv2.IMREAD_COLOR)
            if index >= len(sources):
                picture = cv2.flip(picture, 1)  # another picture, not a copy
            big = cv2.resize(picture, (4000, 3000), interpolation=cv2.INTER_CUBIC)
            cv2.imwrite(str(path), big, [cv2.IMWRITE_PNG_COMPRESSION, 1])
        made.append(path)
    return made


def fleet_profiles(count: int) -> list[Path]:
    """Portrait units with their own lens centre and tilt (a fleet of one model)."""
    from lfd.profiles import resolve_profile
    from lfd.profiles.model import profile_from_dict

    folder = CACHE / "profiles"
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for index in range(count):
        data = json.loads(resolve_profile("lkg-portrait").to_json())
        data["identity"]["serial"] = f"LKG-PBENCH{index}"
        data["lens"]["center"] = round(0.1 + 0.27 * index, 4)
        path = folder / f"unit{index}.json"
        path.write_text(profile_from_dict(data).to_json())
        paths.append(path)
    return paths


def cpu_seconds() -> float:
    """User + system CPU seconds of this process so far (all its threads)."""
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def api_loop(items: list[Path], profiles: list[Path], out: Path) -> float:
    from conversion.pipeline import convert, write_conversion

    started = time.perf_counter()
    for item in items:
        for profile in profiles:
            result = convert(item, profile=str(profile), depth_model="heuristic")
            write_conversion(
                result, out / profile.stem / f"{item.parent.name}-{item.stem}.png",
                quilt_path=out / "quilts" / profile.stem,
            )  # fmt: skip
    return time.perf_counter() - started


def single_thread_item_loop(
    items: list[Path], profiles: list[Path], out: Path
) -> tuple[float, float]:
    """Wall and CPU seconds of ``convert_item`` on every item with one thread (one of 2 workers)."""
    import cv2
    import numba

    from lfd.batch.items import collect_items
    from lfd.batch.work import convert_item
    from lfd.profiles import resolve_profile

    resolved = [resolve_profile(str(p)) for p in profiles]
    batch_items = [
        replace(item, settings=SETTINGS) for item in collect_items([str(p) for p in items])
    ]
    numba_threads, cv2_threads = numba.get_num_threads(), cv2.getNumThreads()
    numba.set_num_threads(1)
    cv2.setNumThreads(1)
    try:
        convert_item(batch_items[0], resolved, str(out.parent / f"{out.name}-warmup"), threads=1)
        started, cpu_started = time.perf_counter(), cpu_seconds()
        for item in batch_items:
            record = convert_item(item, resolved, str(out), threads=1)
            if record["status"] != "converted":
                raise SystemExit(f"single-thread loop: {record}")
        return time.perf_counter() - started, cpu_seconds() - cpu_started
    finally:
        numba.set_num_threads(numba_threads)
        cv2.setNumThreads(cv2_threads)


#: Where ``--cpu-compare`` converts an item: (label, in this process or a Ray actor, threads,
#: the actor's extra environment).
#: The workers as lfd runs them, with glibc's default allocator (``GLIBC_TUNABLES`` empty:
#: what they had before ``runner.WORKER_MALLOC_TUNABLES``), and with libgomp's default
#: wait policy (spin, then sleep: before ``runner.WORKER_OMP_WAIT_POLICY``). None: the
#: variable is not set in the worker.
CPU_PLACES: tuple[tuple[str, str, int, dict[str, str | None]], ...] = (
    ("in-process, 1 thread", "here", 1, {}),
    ("in-process, 2 threads", "here", 2, {}),
    ("Ray worker, 1 thread", "ray", 1, {}),
    ("Ray worker, 1 thread, default malloc", "ray", 1, {"GLIBC_TUNABLES": ""}),
    ("Ray worker, 2 threads", "ray", 2, {}),
    ("Ray worker, 2 threads, default malloc", "ray", 2, {"GLIBC_TUNABLES": ""}),
    ("Ray worker, 2 threads, OMP spins", "ray", 2, {"OMP_WAIT_POLICY": None}),
)


def _call_counter(module: Any, name: str, counts: dict[str, int]) -> Any:
    """Wrap ``module.name`` to count its calls in ``counts[name]``; returns the original."""
    original = getattr(module, name)

    def counted(*args: Any, **kwargs: Any) -> Any:
        counts[name] = counts.get(name, 0) + 1
        return original(*args, **kwargs)

    setattr(module, name, counted)
    return original


def cpu_compare(items: list[Path], profiles: list[Path], rounds: int) -> dict[str, Any]:
    """CPU seconds per item and stage, 1 against all ``profiles``, in every :data:`CPU_PLACES`.

    One item at a time everywhere (in this process, or one call to one warm Ray actor while
    the others wait), interleaved: per round, per item, the places and both profile counts
    in turn (the order reversed every other item), so a change of the machine's load falls
    on all of them. CPU time (the process's, every thread) rather than wall time: on a
    shared machine it moves far less with the load. Also counted in this process: calls to
    ``convert``, interlace plans built (``plan_for`` misses) and index tables built
    (``index_table`` misses), i.e. work done more than once.

    Returns
    -------
    dict
        ``places``: label -> profile count -> list of per-item dicts (``cpu``, ``wall``,
        ``stages`` (CPU seconds per stage), ``faults``); ``counts``: profile count -> the
        in-process counters per item.
    """
    import cv2
    import numba
    import ray

    import conversion.pipeline as pipeline
    from conversion.interlace import fast
    from lfd.batch import runner
    from lfd.batch.items import collect_items
    from lfd.batch.work import convert_item
    from lfd.profiles import resolve_profile

    resolved = [resolve_profile(str(p)) for p in profiles]
    batch_items = [
        replace(item, settings=SETTINGS) for item in collect_items([str(p) for p in items])
    ]
    counts = {1: [0, 0, 0, 0], len(resolved): [0, 0, 0, 0]}  # items, convert, plans, tables
    calls: dict[str, int] = {}
    original = _call_counter(pipeline, "convert", calls)
    numba_threads, cv2_threads = numba.get_num_threads(), cv2.getNumThreads()
    work = Path(tempfile.mkdtemp(prefix="lfd-batch-cpu-"))
    ray.init(num_cpus=len(CPU_PLACES), include_dashboard=False, log_to_driver=False,
             logging_level="ERROR")  # fmt: skip
    actors = {}
    for label, where, threads, extra in CPU_PLACES:
        if where == "ray":
            actor_class, env = runner._actor_class(ray, threads)
            env = {k: v for k, v in {**env, **extra}.items() if v is not None}
            options = {"runtime_env": {"env_vars": env}}
            actors[label] = actor_class.options(**options).remote(threads)
    places: dict[str, dict[int, list[dict[str, Any]]]] = {
        label: {1: [], len(resolved): []} for label, *_ in CPU_PLACES
    }
    try:
        for round_index in range(rounds + 1):  # round 0 warms every place up, not kept
            for index, item in enumerate(batch_items if round_index else batch_items[:1]):
                order = [1, len(resolved)] if (index + round_index) % 2 == 0 else [len(resolved), 1]
                for label, where, threads, _ in CPU_PLACES:
                    for count in order:
                        out = str(work / f"{round_index}-{index}-{count}")
                        if where == "here":
                            numba.set_num_threads(threads)
                            cv2.setNumThreads(threads)
                            before = (calls.get("convert", 0), fast.plan_for.cache_info().misses,
                                      fast.index_table.cache_info().misses)  # fmt: skip
                            record = convert_item(item, resolved[:count], out, threads=threads)
                            after = (calls.get("convert", 0), fast.plan_for.cache_info().misses,
                                     fast.index_table.cache_info().misses)  # fmt: skip
                            if round_index:
                                tally = counts[count]
                                tally[0] += 1
                                for slot in range(3):
                                    tally[slot + 1] += after[slot] - before[slot]
                        else:
                            call = actors[label].convert.remote(item, resolved[:count], out)
                            record = ray.get(call)
                        shutil.rmtree(out, ignore_errors=True)
                        if record["status"] != "converted":
                            raise SystemExit(f"cpu-compare: {record}")
                        if round_index:
                            places[label][count].append({
                                "cpu": record["cpu_seconds"], "wall": record["seconds"],
                                "stages": record["stage_cpu_seconds"],
                                "faults": record["page_faults"]})  # fmt: skip
    finally:
        pipeline.convert = original
        numba.set_num_threads(numba_threads)
        cv2.setNumThreads(cv2_threads)
        ray.shutdown()
        shutil.rmtree(work, ignore_errors=True)
    per_item = {
        count: {"convert_calls": c / n, "plans_built": p / n, "index_tables_built": t / n}
        for count, (n, c, p, t) in counts.items()
    }
    return {"places": places, "counts": per_item}


def print_cpu_compare(result: dict[str, Any], set_name: str) -> None:
    """Medians and minima per place, CPU and wall; the ratio of all profiles to one; stages.

    The wall ratio of "Ray worker, 2 threads" is the 1-warm-worker ratio of the target
    (3 profiles <= 1.3x one) without Ray's ~1 ms call, measured item by item in turn,
    so that a drift of the machine between two runs does not enter it.
    """
    counts = sorted(next(iter(result["places"].values())))
    one, many = counts[0], counts[-1]
    print(f"\n{set_name}: CPU seconds per item (median / min over the items and rounds)")
    print(f"  {'where':<36} {f'{one} profile':>15} {f'{many} profiles':>15} {'ratio':>11}")
    for label, by_count in result["places"].items():
        cells = []
        for count in (one, many):
            cpu = [row["cpu"] for row in by_count[count]]
            cells.append((statistics.median(cpu), min(cpu)))
        ratio = cells[1][0] / cells[0][0], cells[1][1] / cells[0][1]
        print(f"  {label:<36} {cells[0][0]:7.3f} {cells[0][1]:7.3f} {cells[1][0]:7.3f}"
              f" {cells[1][1]:7.3f} {ratio[0]:5.2f}x {ratio[1]:4.2f}x")  # fmt: skip
    print(f"  wall seconds per item (the worker's; median / min), {one} and {many} profiles:")
    for label, by_count in result["places"].items():
        cells = [
            (statistics.median(r["wall"] for r in by_count[c]), min(r["wall"] for r in by_count[c]))
            for c in (one, many)
        ]
        print(f"  {label:<36} {cells[0][0]:7.3f} {cells[0][1]:7.3f} {cells[1][0]:7.3f}"
              f" {cells[1][1]:7.3f} {cells[1][0] / cells[0][0]:5.2f}x"
              f" {cells[1][1] / cells[0][1]:4.2f}x")  # fmt: skip
    for label, by_count in result["places"].items():
        rows = by_count[one] + by_count[many]
        names = sorted({name for row in rows for name in row["stages"]})
        stages = {
            name: [
                f"{statistics.median(row['stages'].get(name, 0.0) for row in by_count[c]) * 1e3:.0f}"
                for c in (one, many)
            ]
            for name in names
        }
        stages["page faults"] = [
            f"{statistics.median(row['faults'] for row in by_count[c]):.0f}" for c in (one, many)
        ]
        text = ", ".join(f"{name} {' / '.join(values)}" for name, values in stages.items())
        print(f"  {label}: CPU ms per stage ({one} / {many} profiles; median): {text}")
    for count, tally in result["counts"].items():
        print(f"  in this process, {count} profile(s), per item: "
              + ", ".join(f"{k} {v:.2f}" for k, v in tally.items()))  # fmt: skip


def cli_loop(items: list[Path], profiles: list[Path], out: Path) -> float:
    started = time.perf_counter()
    for item in items:
        for profile in profiles:
            panel = out / profile.stem / f"{item.parent.name}-{item.stem}.png"
            subprocess.run(
                [sys.executable, "-m", "lfd", "convert", str(item), "--profile", str(profile),
                 "--depth-model", "heuristic",
                 "-o", str(panel), "--quilt", str(out / "quilts" / profile.stem)],
                check=True, stdout=subprocess.DEVNULL,
            )  # fmt: skip
    return time.perf_counter() - started


def ray_run(
    items: list[Path], profiles: list[Path], out: Path, workers: int, warm: bool
) -> tuple[float, list[dict[str, Any]], float]:
    """Seconds, records and the driver's CPU seconds of one batch on a fresh local Ray.

    ``warm``: Ray and the actors are started (and have converted one item each) first.
    """
    import ray

    from lfd.batch import batch_convert

    if ray.is_initialized():
        ray.shutdown()
    from lfd.batch import runner

    runner._pool.clear()
    started = time.perf_counter()
    if warm:
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False,
                 logging_level="ERROR")  # fmt: skip
        warm_out = out.parent / f"{out.name}-warmup"
        # One item per actor, so every actor has imported and loaded its kernels.
        batch_convert([str(p) for p in items[:workers]], [str(p) for p in profiles],
                      str(warm_out), workers=workers, settings=SETTINGS)  # fmt: skip
        shutil.rmtree(warm_out, ignore_errors=True)
        started = time.perf_counter()
    driver_cpu = cpu_seconds()
    result = batch_convert([str(p) for p in items], [str(p) for p in profiles], str(out),
                           workers=workers, settings=SETTINGS)  # fmt: skip
    seconds = time.perf_counter() - started
    driver_cpu = cpu_seconds() - driver_cpu
    if result.count("converted") != len(items):
        failed = [r for r in result.records if r["status"] != "converted"]
        raise SystemExit(f"batch did not convert every item: {failed[:2]}")
    if ray.is_initialized():
        runner._pool.clear()
        ray.shutdown()
    return seconds, result.records, driver_cpu


def bytes_per_item(items: list[Path], records: list[dict[str, Any]]) -> dict[str, float]:
    """Mean MB per item read and written (quilts, panels): the scaling model's ``b``."""
    written: dict[str, float] = {"input": sum(p.stat().st_size for p in items) / 1e6}
    for record in records:
        for kind, path in record["outputs"].items():
            name = kind.split(":")[0]
            written[name] = written.get(name, 0.0) + Path(path).stat().st_size / 1e6
    return {kind: value / len(items) for kind, value in written.items()}


def where_time_goes(records: list[dict[str, Any]], wall_s: float) -> dict[str, float]:
    """Mean seconds per item: each stage of the worker, and Ray + driver (wall minus worker)."""
    stages: dict[str, float] = {}
    for record in records:
        for stage, value in record.get("stage_seconds", {}).items():
            stages[stage] = stages.get(stage, 0.0) + value / len(records)
    worker = sum(float(record["seconds"]) for record in records) / len(records)
    stages["Ray call + driver"] = wall_s / len(records) - worker
    return stages


def occupancy(records: list[dict[str, Any]], wall_s: float) -> dict[str, float]:
    """How busy the workers were: each one's item seconds over the batch's wall time.

    ``busy``: the mean share of the wall time a worker spent inside items; ``spread_s``:
    the busiest worker's item seconds minus the least busy one's (the tail a batch of few
    items leaves: one worker still converting while the other has nothing left);
    ``gap_ms``: each worker's wall time outside items per item it converted, the busiest
    worker's (Ray's call, the record's way back, the next call's way in).
    """
    busy: dict[str, float] = {}
    done: dict[str, int] = {}
    for record in records:
        worker = str(record.get("worker", "?"))
        busy[worker] = busy.get(worker, 0.0) + float(record["seconds"])
        done[worker] = done.get(worker, 0) + 1
    busiest = max(busy, key=lambda name: busy[name])
    return {
        "workers": float(len(busy)),
        "busy": statistics.mean(busy.values()) / wall_s,
        "spread_s": max(busy.values()) - min(busy.values()),
        "gap_ms": (wall_s - busy[busiest]) / done[busiest] * 1e3,
    }


def amdahl(loop_s: float, loop_cpu_s: float, single_s: float, ray2_s: float) -> dict[str, float]:
    """The loop's parallel use of the 2 cores and what 2 single-thread workers can give.

    ``p = 2 (1 - T_loop / T_1)`` is the fraction of one thread's work the loop runs on both
    cores (Amdahl's law on 2 cores: ``T_loop = T_1 (1 - p/2)``); two single-thread workers
    sharing the cores perfectly give ``2 T_loop / T_1 = 2 - p`` times the loop.
    """
    bound = 2.0 * loop_s / single_s
    return {
        "loop_cpu_per_wall": loop_cpu_s / loop_s,
        "parallel_fraction": 2.0 * (1.0 - loop_s / single_s),
        "two_worker_bound": bound,
        "two_worker_measured": loop_s / ray2_s,
        "two_worker_share_of_bound": (loop_s / ray2_s) / bound,
    }


def dispatch_rate(count: int = 400, workers: int = 2) -> dict[str, float]:
    """Items/s and driver CPU per item when the workers do almost nothing: the driver's limit.

    ``count`` empty files: each is one actor call that fails at once (stage ``read``), so
    the rate is what the driver and Ray can dispatch and collect (the scaling model's
    ``1 / d``), report rewrites included. Ray and the actors are warm.
    """
    import ray

    from lfd.batch import batch_convert, runner

    folder = Path(tempfile.mkdtemp(prefix="lfd-batch-dispatch-"))
    try:
        (folder / "in").mkdir()
        for index in range(count):
            (folder / "in" / f"e{index:05d}.png").write_bytes(b"")
        profile = str(fleet_profiles(1)[0])
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False,
                 logging_level="ERROR")  # fmt: skip
        runner._pool.clear()
        batch_convert([str(folder / "in" / "e00000.png")], [profile], str(folder / "warm"),
                      workers=workers)  # fmt: skip
        started, cpu_started = time.perf_counter(), cpu_seconds()
        result = batch_convert([str(folder / "in")], [profile], str(folder / "out"),
                               workers=workers)  # fmt: skip
        wall, cpu = time.perf_counter() - started, cpu_seconds() - cpu_started
        if result.count("failed") != count:
            raise SystemExit("dispatch: every empty file should fail at the read")
    finally:
        runner._pool.clear()
        if ray.is_initialized():
            ray.shutdown()
        shutil.rmtree(folder, ignore_errors=True)
    return {"items_per_s": count / wall, "driver_cpu_ms_per_item": cpu / count * 1e3}


def ray_call_overhead() -> float:
    """Median round trip of an empty actor call, seconds (a warm local Ray)."""
    import ray

    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False, logging_level="ERROR")

    @ray.remote(num_cpus=1)
    class Echo:
        def call(self, value: Any) -> Any:
            return value

    actor = Echo.remote()
    ray.get(actor.call.remote(0))
    times = []
    for index in range(200):
        started = time.perf_counter()
        ray.get(actor.call.remote({"source": f"s3://bucket/item{index}.png"}))
        times.append(time.perf_counter() - started)
    ray.shutdown()
    return statistics.median(times)


def same_outputs(loop_out: Path, ray_out: Path, profiles: list[Path]) -> bool:
    """Every Ray panel and quilt equals the loop's, byte for byte."""
    report = [
        json.loads(line) for line in (ray_out / "batch-report.jsonl").read_text().splitlines()
    ]
    from lfd.profiles import resolve_profile

    for record in report:
        source = Path(record["source"])
        name = f"{source.parent.name}-{source.stem}"
        for profile in profiles:
            serial = resolve_profile(str(profile)).name
            if (
                Path(record["outputs"][f"panel:{serial}"]).read_bytes()
                != (loop_out / profile.stem / f"{name}.png").read_bytes()
            ):
                return False
        loop_quilt = next((loop_out / "quilts" / profiles[0].stem).glob(f"{name}_qs*.png"))
        if Path(record["outputs"]["quilt"]).read_bytes() != loop_quilt.read_bytes():
            return False
    return True


def chart(results: list[dict[str, Any]], path: Path, cpu: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = [(r["set"], r["profiles"]) for r in results]
    configs = [c for c in results[0]["rates"] if c != SINGLE]
    fig, ax = plt.subplots(figsize=(10, 4.8))
    width = 0.8 / len(configs)
    for index, config in enumerate(configs):
        rates = [r["rates"][config] for r in results]
        bars = ax.bar([g + index * width for g in range(len(groups))], rates, width, label=config)
        for bar, result in zip(bars, results, strict=True):
            ratio = result["rates"][config] / result["rates"]["API loop (floor)"]
            ax.text(bar.get_x() + bar.get_width() / 2, bar.get_height(), f"{ratio:.2f}x",
                    ha="center", va="bottom", fontsize=7)  # fmt: skip
    for group, result in enumerate(results):
        if "amdahl" in result:  # what 2 single-thread workers can give at most
            bound = result["amdahl"]["two_worker_bound"] * result["rates"]["API loop (floor)"]
            ax.hlines(bound, group - width / 2, group + 0.8 - width / 2, colors="black",
                      linestyles="dashed", linewidth=1,
                      label="2 workers at most (Amdahl, from the loop)" if group == 0 else None)  # fmt: skip
    ax.set_xticks([g + 0.4 - width / 2 for g in range(len(groups))])
    ax.set_xticklabels([f"{s}\n{p} profile(s)" for s, p in groups])
    ax.set_ylabel("items/s (higher is better)")
    ax.set_title(f"lfd batch throughput; labels: ratio to the API loop\n{cpu}", fontsize=9)
    ax.legend(fontsize=8)
    fig.text(0.01, 0.01, "quality: every Ray output byte-identical to the loop's", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def save(
    results: list[dict[str, Any]],
    args: argparse.Namespace,
    cpu: str,
    overhead: float,
    dispatch: dict[str, float],
) -> None:
    """The JSON (when asked for) and the chart of what was measured so far."""
    if args.json is not None:
        payload = {"cpu": cpu, "ray_call_s": overhead, "dispatch": dispatch, "results": results}
        args.json.write_text(json.dumps(payload, indent=2))
    if args.chart and results:
        chart(results, args.chart, cpu)


def parse_log(text: str) -> list[dict[str, Any]]:
    """The results tables a run printed (to chart a run that was stopped early)."""
    results: list[dict[str, Any]] = []
    for block in text.split("\n\n")[1:]:
        lines = block.strip().splitlines()
        head = lines[0].split(",")
        if len(head) < 3 or "items" not in head[1]:
            continue
        rates, seconds = {}, {}
        for line in lines[2:]:
            parts = line.split()
            if len(parts) < 4 or not parts[-1].endswith("x"):
                break
            label = " ".join(parts[:-3])
            seconds[label], rates[label] = float(parts[-3]), float(parts[-2])
        results.append({"set": head[0].strip(), "items": int(head[1].split()[0]),
                        "profiles": int(head[2].split()[0]), "seconds": seconds, "rates": rates})  # fmt: skip
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    parser.add_argument("--items", type=int, default=20)
    parser.add_argument("--sets", default="middlebury,12mp")
    parser.add_argument("--profiles", default="1,3")
    parser.add_argument("--no-cli", action="store_true", help="skip the CLI loop (slow)")
    parser.add_argument("--chart", type=lambda value: Path(value) if value else None,
                        default=REPO / "docs" / "batch_throughput.png",
                        help="the chart's PNG ('' for none)")  # fmt: skip
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--cpu-compare", action="store_true",
                        help="only the CPU comparison: 1 against 3 profiles, in this process "
                        "and in Ray workers, stage by stage (a few minutes)")  # fmt: skip
    parser.add_argument("--rounds", type=int, default=2, help="rounds of --cpu-compare")
    parser.add_argument("--chart-from-log", type=Path, default=None,
                        help="only chart the tables a (stopped) run printed")  # fmt: skip
    args = parser.parse_args(argv)
    if args.chart_from_log is not None:
        results = parse_log(args.chart_from_log.read_text())
        chart(results, args.chart, cpu_model())
        print(f"chart {args.chart} from {len(results)} table(s)")
        return 0

    cpu = cpu_model()
    # Every Ray started here runs its workers at nice 0, as batch_convert's own local Ray does.
    os.environ.setdefault("RAY_worker_niceness", "0")
    if args.cpu_compare:
        print(f"CPU {cpu}; {os.cpu_count()} cores; load {os.getloadavg()[0]:.2f} at start")
        compared = {}
        for set_name in args.sets.split(","):
            maker = middlebury_items if set_name == "middlebury" else twelve_mp_items
            compared[set_name] = cpu_compare(maker(args.data, args.items), fleet_profiles(3),
                                             args.rounds)  # fmt: skip
            print_cpu_compare(compared[set_name], set_name)
            print(f"  load {os.getloadavg()[0]:.2f}")
        if args.json is not None:
            args.json.write_text(json.dumps({"cpu": cpu, "cpu_compare": compared}, indent=1))
        return 0
    print(f"CPU {cpu}; {os.cpu_count()} cores; load {os.getloadavg()[0]:.2f} at start")
    overhead = ray_call_overhead()
    print(f"Ray empty actor call: {overhead * 1e3:.2f} ms (median of 200)")
    dispatch = dispatch_rate()
    print(
        f"dispatch: 400 items that fail at once, 2 warm workers: {dispatch['items_per_s']:.0f}"
        f" items/s, driver {dispatch['driver_cpu_ms_per_item']:.2f} ms CPU per item (the model's d)"
    )
    all_profiles = fleet_profiles(3)
    results = []
    for set_name in args.sets.split(","):
        maker = middlebury_items if set_name == "middlebury" else twelve_mp_items
        items = maker(args.data, args.items)
        for count in (int(c) for c in args.profiles.split(",")):
            profiles = all_profiles[:count]
            work = Path(tempfile.mkdtemp(prefix="lfd-batch-bench-"))
            try:
                api_loop(items[:1], profiles, work / "warmup")  # imports, numba cache
                cpu_before = cpu_seconds()
                seconds: dict[str, float] = {
                    "API loop (floor)": api_loop(items, profiles, work / "api")
                }
                loop_cpu = cpu_seconds() - cpu_before
                seconds[SINGLE], single_cpu = single_thread_item_loop(
                    items, profiles, work / "single"
                )
                single_cpu /= len(items)  # one thread's CPU time: the model's `c`
                if not args.no_cli:
                    seconds["CLI loop"] = cli_loop(items, profiles, work / "cli")
                records: dict[str, list[dict[str, Any]]] = {}
                driver_cpu: dict[str, float] = {}
                for workers in (1, 2):
                    for warm in (False, True):
                        label = f"Ray {workers} worker{'s' if workers > 1 else ''}, {'warm' if warm else 'cold'}"
                        out = work / label.replace(" ", "_").replace(",", "")
                        seconds[label], records[label], driver_cpu[label] = ray_run(
                            items, profiles, out, workers, warm
                        )
                        if not same_outputs(work / "api", out, profiles):
                            raise SystemExit(f"{label}: outputs differ from the loop's")
                sizes = bytes_per_item(items, records["Ray 1 worker, warm"])
            finally:
                shutil.rmtree(work, ignore_errors=True)
            rates = {k: len(items) / v for k, v in seconds.items()}
            floor_s = seconds["API loop (floor)"]
            bound = amdahl(floor_s, loop_cpu, seconds[SINGLE], seconds["Ray 2 workers, warm"])
            stages = where_time_goes(records["Ray 1 worker, warm"], seconds["Ray 1 worker, warm"])
            stage_cpu = where_time_goes(
                [
                    {**r, "stage_seconds": r["stage_cpu_seconds"]}
                    for r in records["Ray 1 worker, warm"]
                ],
                0.0,
            )
            stage_cpu.pop("Ray call + driver")
            busy = occupancy(records["Ray 2 workers, warm"], seconds["Ray 2 workers, warm"])
            bound["single_thread_cpu_s_per_item"] = single_cpu
            # CPU seconds per item hardly depend on the load, unlike wall times.
            cpu_per_item = {"API loop (floor)": loop_cpu / len(items), SINGLE: single_cpu}
            for label in ("Ray 1 worker, warm", "Ray 2 workers, warm"):
                worker = sum(r["cpu_seconds"] for r in records[label]) / len(items)
                cpu_per_item[label] = worker
                cpu_per_item[f"{label}: driver"] = driver_cpu[label] / len(items)
            results.append({"set": set_name, "profiles": count, "items": len(items),
                            "seconds": seconds, "rates": rates, "amdahl": bound,
                            "ray1_stages_s": stages, "ray1_stages_cpu_s": stage_cpu,
                            "ray2_occupancy": busy, "mb_per_item": sizes,
                            "cpu_s_per_item": cpu_per_item,
                            "load": os.getloadavg()[0]})  # fmt: skip
            floor = rates["API loop (floor)"]
            print(
                f"\n{set_name}, {len(items)} items, {count} profile(s); load {os.getloadavg()[0]:.2f}"
            )
            print(f"  {'configuration':<24} {'s':>8} {'items/s':>8} {'vs floor':>9}")
            for label, rate in rates.items():
                print(f"  {label:<24} {seconds[label]:8.2f} {rate:8.3f} {rate / floor:8.2f}x")
            print("  outputs: byte-identical to the loop's (panel and quilt of every item)")
            print(
                f"  loop: {bound['loop_cpu_per_wall']:.2f} CPU-s per wall-s; parallel fraction"
                f" p = {bound['parallel_fraction']:.2f}; 2 single-thread workers can give at most"
                f" {bound['two_worker_bound']:.2f}x the loop; measured"
                f" {bound['two_worker_measured']:.2f}x ({bound['two_worker_share_of_bound']:.0%}"
                " of the bound)"
            )
            print(f"  one thread: {single_cpu:.3f} CPU-s per item (the scaling model's c)")
            print("  CPU-s per item: " + ", ".join(f"{k} {v:.3f}" for k, v in cpu_per_item.items()))
            print("  MB per item: " + ", ".join(f"{k} {v:.2f}" for k, v in sizes.items()))
            overhead = seconds["Ray 1 worker, warm"] / floor_s - 1
            print(f"  Ray 1 worker, warm: {overhead:+.1%} against the loop; per item, ms:")
            print("    " + ", ".join(f"{k} {v * 1e3:.1f}" for k, v in stages.items()))
            print("    CPU ms (every thread): "
                  + ", ".join(f"{k} {v * 1e3:.1f}" for k, v in stage_cpu.items()))  # fmt: skip
            print(
                f"  Ray 2 workers, warm: each worker busy {busy['busy']:.0%} of the wall time;"
                f" {busy['gap_ms']:.1f} ms outside items per item; the workers' item seconds"
                f" differ by {busy['spread_s']:.2f} s (the tail)"
            )
            # Written after every combination, so an interrupted run keeps what it measured.
            save(results, args, cpu, overhead, dispatch)
    by_key = {(r["set"], r["profiles"]): r for r in results}
    for set_name in args.sets.split(","):
        one, three = by_key.get((set_name, 1)), by_key.get((set_name, 3))
        if one and three:
            for label in one["seconds"]:
                ratio = three["seconds"][label] / one["seconds"][label]
                print(f"{set_name}: 3 profiles cost {ratio:.2f}x one profile ({label})")
    # The per-item cost at one worker, warm: the measured input of the scaling model.
    for result in results:
        per_item = result["seconds"]["Ray 1 worker, warm"] / result["items"]
        print(
            f"{result['set']}, {result['profiles']} profile(s): {per_item:.3f} s per item per worker (warm)"
        )
    save(results, args, cpu, overhead, dispatch)
    if args.chart:
        print(f"chart {args.chart}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
