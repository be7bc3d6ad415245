"""Shared fixtures: the real third-party data in ../shared/data, and an isolated profile store."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO_ROOT.parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """``../shared/data`` beside the checkout; tests that need it skip where it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real third-party data not found at {SHARED_DATA} (a user checkout has none)")
    return SHARED_DATA


@pytest.fixture(autouse=True)
def isolated_profile_store(
    tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch
) -> Path:
    """Every test gets its own empty user profile store (never the developer's real one)."""
    store = tmp_path_factory.mktemp("profile-store")
    monkeypatch.setenv("LFD_PROFILE_DIR", str(store))
    return store
