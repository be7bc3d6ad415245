"""Fixtures of the batch tests (helpers in :mod:`tests.lfd.batch.helpers`).

Ray is the ``batch`` extra: without it these tests skip (``importorskip``), and under
``CI=true`` that skip is a failure (tests/conftest.py), since CI installs the extra.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.lfd.batch.helpers import ray_session, tiny_profile

pytest.importorskip("ray", reason="Ray is the batch extra: pip install 'lfd[batch]'")

__all__ = ["profiles", "ray_session"]


@pytest.fixture
def profiles(tmp_path: Path) -> list[Path]:
    """Two units of one tiny model (same view rig) and one of another rig (8x2 views)."""
    folder = tmp_path / "profiles"
    folder.mkdir()
    return [
        tiny_profile(folder, "TINY-0001"),
        tiny_profile(folder, "TINY-0002", center=0.31),
        tiny_profile(folder, "TINY-WIDE", columns=8),
    ]
