"""One batch item without Ray (:func:`lfd.batch.work.convert_item`) and the actor's threads."""

from __future__ import annotations

import os
import socket
from pathlib import Path

import numpy as np
import pytest

from tests.lfd.batch.helpers import write_picture


def _items(paths: list[Path]) -> list:
    from lfd.batch.items import collect_items

    return collect_items([str(p) for p in paths])


def _resolved(profiles: list[Path]) -> list:
    from lfd.profiles import resolve_profile

    return [resolve_profile(str(p)) for p in profiles]


def test_encoding_on_several_threads_writes_what_one_thread_writes(
    tmp_path: Path, profiles: list[Path]
) -> None:
    from lfd.batch.work import convert_item

    rng = np.random.default_rng(14)
    pictures = [
        write_picture(tmp_path / f"r{i}.png", int(rng.integers(1 << 30)),
                      (int(rng.integers(4, 9)) * 10, int(rng.integers(4, 9)) * 10))
        for i in range(3)
    ]  # fmt: skip
    resolved = _resolved(profiles)  # two rigs: two quilts, three panels per item
    for item in _items(pictures):
        one = convert_item(item, resolved, str(tmp_path / "one"), threads=1)
        many = convert_item(item, resolved, str(tmp_path / "many"), threads=3)
        assert one["status"] == many["status"] == "converted", (one, many)
        assert sorted(one["outputs"]) == sorted(many["outputs"])
        assert len(one["outputs"]) == 5
        for kind, path in one["outputs"].items():
            assert Path(path).read_bytes() == Path(many["outputs"][kind]).read_bytes(), kind
        # Where the time went: the stages of the main thread, within the item's seconds.
        stages = many["stage_seconds"]
        assert {"read", "convert", "interlace", "write"} <= set(stages)
        assert all(value >= 0 for value in stages.values())
        assert sum(stages.values()) <= many["seconds"] + 1e-3
        assert one["cpu_seconds"] > 0 and many["cpu_seconds"] > 0
        # The same stages in CPU seconds (every thread's), within the item's CPU seconds.
        for record in (one, many):
            cpu = record["stage_cpu_seconds"]
            assert set(cpu) == set(record["stage_seconds"])
            assert all(value >= 0 for value in cpu.values())
            assert sum(cpu.values()) <= record["cpu_seconds"] + 1e-3
            assert record["page_faults"] >= 0
            assert record["worker"] == f"{socket.gethostname()}:{os.getpid()}"
    assert not [p for p in tmp_path.rglob("*") if ".tmp" in p.name]


@pytest.mark.parametrize("threads", [1, 2])
def test_a_write_that_fails_is_stage_write_and_leaves_no_temporary(
    tmp_path: Path, profiles: list[Path], threads: int
) -> None:
    from lfd.batch.work import convert_item

    (item,) = _items([write_picture(tmp_path / "a.png", 7)])
    out = tmp_path / "out"
    out.mkdir()
    (out / "TINY-0002").write_bytes(b"a file where the profile's folder goes")
    record = convert_item(item, _resolved(profiles[:2]), str(out), threads=threads)
    assert record["status"] == "failed" and record["stage"] == "write", record
    assert "\n" not in record["reason"]
    assert not [p for p in out.rglob("*") if ".tmp" in p.name]
    # The rerun, once the obstacle is gone, converts the item (its panel was never written).
    (out / "TINY-0002").unlink()
    again = convert_item(item, _resolved(profiles[:2]), str(out), threads=threads)
    assert again["status"] == "converted", again


def test_each_actor_runs_its_share_of_the_cores(ray_session) -> None:
    from lfd.batch import runner
    from lfd.batch.runner import THREAD_ENV, _actor_class

    # The warm actors an earlier batch left hold the session's CPUs: free them first.
    for actor in runner._pool.get("actors", []):
        ray_session.kill(actor)
    runner._pool.clear()
    # Both actors start at once (a worker process with its own environment each).
    actors = {threads: _actor_class(ray_session, threads)[0].remote(threads) for threads in (1, 2)}
    try:
        replies = ray_session.get(
            [actor.thread_counts.remote() for actor in actors.values()], timeout=120
        )
        counts = dict(zip(actors, replies, strict=True))
    finally:
        for actor in actors.values():
            ray_session.kill(actor)
    for threads, seen in counts.items():
        assert seen["numba"] == seen["numba_pool"] == threads
        assert seen["opencv"] == threads
        assert seen["env"] == dict.fromkeys(THREAD_ENV, str(threads))


def test_a_worker_reuses_the_memory_an_item_freed(ray_session) -> None:
    """glibc's tunables reach the worker: a freed 64 MB array comes back without page faults.

    The worker given glibc's defaults instead (an empty ``GLIBC_TUNABLES``) maps the second
    array afresh and faults it in, so the check fails if the tunables were not applied.
    """
    from lfd.batch import runner
    from lfd.batch.runner import WORKER_MALLOC_TUNABLES, _actor_class

    for actor in runner._pool.get("actors", []):
        ray_session.kill(actor)
    runner._pool.clear()
    actor_class, env = _actor_class(ray_session, 1)
    assert env["GLIBC_TUNABLES"] == os.environ.get("GLIBC_TUNABLES", WORKER_MALLOC_TUNABLES)
    tuned = actor_class.remote(1)
    plain = actor_class.options(runtime_env={"env_vars": {**env, "GLIBC_TUNABLES": ""}}).remote(1)
    try:
        faults = ray_session.get(
            [tuned.refault_count.remote(64), plain.refault_count.remote(64)], timeout=120
        )
        seen = ray_session.get(tuned.thread_counts.remote(), timeout=60)
    finally:
        for actor in (tuned, plain):
            ray_session.kill(actor)
    assert seen["glibc_tunables"] == env["GLIBC_TUNABLES"]
    assert seen["omp_wait_policy"] == os.environ.get("OMP_WAIT_POLICY", "PASSIVE")
    if "GLIBC_TUNABLES" not in os.environ:
        # 64 MB is 16384 pages of 4 kB, or 32 huge pages where numpy's madvise gets them.
        assert faults[0] < 8 <= faults[1], faults


def test_a_users_allocator_and_openmp_settings_reach_the_workers_unchanged(
    ray_session, monkeypatch: pytest.MonkeyPatch
) -> None:
    from lfd.batch.runner import WORKER_MALLOC_TUNABLES, WORKER_OMP_WAIT_POLICY, _actor_class

    monkeypatch.delenv("GLIBC_TUNABLES", raising=False)
    monkeypatch.delenv("OMP_WAIT_POLICY", raising=False)
    env = _actor_class(ray_session, 2)[1]
    assert env["GLIBC_TUNABLES"] == WORKER_MALLOC_TUNABLES
    assert env["OMP_WAIT_POLICY"] == WORKER_OMP_WAIT_POLICY == "PASSIVE"
    monkeypatch.setenv("GLIBC_TUNABLES", "glibc.malloc.arena_max=2")
    monkeypatch.setenv("OMP_WAIT_POLICY", "ACTIVE")
    env = _actor_class(ray_session, 2)[1]
    assert env["GLIBC_TUNABLES"] == "glibc.malloc.arena_max=2"
    assert env["OMP_WAIT_POLICY"] == "ACTIVE"


def test_a_slow_report_rewrite_is_spaced_out(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A report that takes 0.5 s to rewrite is rewritten at most every 10 s, not every second."""
    import json

    from lfd.batch import runner

    now = [100.0]
    offsets: list[float] = []  # added to the clock's next readings, one each

    def monotonic() -> float:
        return now[0] + (offsets.pop(0) if offsets else 0.0)

    monkeypatch.setattr(runner.time, "monotonic", monotonic)
    report = runner._Report(str(tmp_path), resume=False)
    path = tmp_path / runner.REPORT_NAME
    offsets[:] = [0.0, 0.0, 0.5]  # add()'s check, write()'s start, its end 0.5 s later
    report.add({"source": "a"})
    assert report.interval == pytest.approx(runner.REPORT_EVERY_WRITES * 0.5)
    assert [json.loads(line)["source"] for line in path.read_text().splitlines()] == ["a"]
    now[0] += 5.0  # past REPORT_EVERY_S, within 20 x 0.5 s of the last rewrite: not yet
    report.add({"source": "b"})
    assert len(path.read_text().splitlines()) == 1
    now[0] += 6.0
    report.add({"source": "c"})
    assert len(path.read_text().splitlines()) == 3
    assert report.interval == runner.REPORT_EVERY_S  # a quick rewrite: once a second again
