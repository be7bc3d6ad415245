"""Helpers of the batch tests: tiny profiles and pictures, one small local Ray per session.

Importable without Ray (the CLI test that checks the no-Ray message uses them); the
``ray_session`` fixture skips without Ray, and under ``CI=true`` that skip is a failure
(tests/conftest.py), since CI installs the batch extra.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest


def tiny_profile(folder: Path, serial: str, *, center: float = 0.0, columns: int = 4) -> Path:
    """A Portrait template shrunk to a 96x128 panel (4x2 views of 48x64): a unit profile file."""
    from lfd.profiles import resolve_profile
    from lfd.profiles.model import profile_from_dict

    data = json.loads(resolve_profile("lkg-portrait").to_json())
    data["panel"].update(width=96, height=128, dpi=20.25)
    data["viewing"]["quilt"].update(
        columns=columns, rows=2, width=48 * columns, height=128, aspect=0.75
    )
    data["identity"]["serial"] = serial
    if center:
        data["lens"]["center"] = center
    path = folder / f"{serial}.json"
    path.write_text(profile_from_dict(data).to_json())
    return path


def write_picture(path: Path, seed: int, shape: tuple[int, int] = (60, 80)) -> Path:
    """A random-blocks RGB PNG (structure at several scales, so the views differ)."""
    from conversion.imageio import write_image

    rng = np.random.default_rng(seed)
    blocks = rng.integers(0, 256, (shape[0] // 10, shape[1] // 10, 3), dtype=np.uint8)
    picture = np.kron(blocks, np.ones((10, 10, 1), dtype=np.uint8))
    picture = np.clip(picture.astype(np.int16) + rng.integers(-8, 9, picture.shape), 0, 255)
    write_image(path, picture.astype(np.uint8))
    return path


@pytest.fixture(scope="session")
def ray_session() -> Iterator[Any]:
    """One local Ray for the whole session (2 CPUs, no dashboard, quiet)."""
    ray = pytest.importorskip("ray", reason="Ray is the batch extra: pip install 'lfd[batch]'")
    if not ray.is_initialized():
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level="ERROR")
    yield ray
    ray.shutdown()
