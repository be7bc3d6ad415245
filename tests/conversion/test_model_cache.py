"""conversion.depth.depth_anything.ModelCache: loads once, evicts the oldest, releases all."""

from __future__ import annotations

import threading
import time
import weakref

import pytest

from conversion.depth.depth_anything import ModelCache


class Model:
    """Stands in for a loaded model: anything a weak reference can watch."""


def test_loads_once_per_key_and_evicts_the_least_recently_used() -> None:
    cache: ModelCache[Model] = ModelCache(maxsize=2)
    loads: list[str] = []

    def loader(key: str):
        return lambda: loads.append(key) or Model()

    a = cache.get_or_load("a", loader("a"))
    b = cache.get_or_load("b", loader("b"))
    assert cache.get_or_load("a", loader("a")) is a  # a is now the most recent
    cache.get_or_load("c", loader("c"))  # evicts b
    assert loads == ["a", "b", "c"] and len(cache) == 2
    assert cache.get_or_load("a", loader("a")) is a
    assert cache.get_or_load("b", loader("b")) is not b
    assert loads == ["a", "b", "c", "b"]


def test_release_drops_every_model_and_a_failed_load_is_not_kept() -> None:
    cache: ModelCache[Model] = ModelCache(maxsize=4)
    watched = weakref.ref(cache.get_or_load("x", Model))
    assert watched() is not None
    assert cache.release() == 1 and len(cache) == 0
    assert watched() is None

    def broken() -> Model:
        raise OSError("corrupt weights")

    with pytest.raises(OSError, match="corrupt"):
        cache.get_or_load("y", broken)
    assert len(cache) == 0 and cache.release() == 0
    with pytest.raises(ValueError, match="maxsize"):
        ModelCache(maxsize=0)


def test_two_threads_asking_together_load_once() -> None:
    cache: ModelCache[Model] = ModelCache(maxsize=1)
    loads = []

    def slow() -> Model:
        loads.append(1)
        time.sleep(0.05)
        return Model()

    results: list[Model] = []
    threads = [
        threading.Thread(target=lambda: results.append(cache.get_or_load("k", slow)))
        for _ in range(4)
    ]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=10)
    assert len(loads) == 1 and len(results) == 4 and len({id(r) for r in results}) == 1
