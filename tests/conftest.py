"""Shared fixtures: the location of ../shared (the paper author's garments), and a cache
folder of the test session's own (like a fresh clone's CI: no F_max cached yet)."""

import os
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED_GARMENTS = REPO_ROOT.parent / "shared" / "garments"


@pytest.fixture(scope="session")
def shared_garments() -> Path:
    """Directory of the real garment OBJ files, skipped where shared/ is absent."""
    if not SHARED_GARMENTS.is_dir():
        pytest.skip(f"shared garments not found at {SHARED_GARMENTS}")
    return SHARED_GARMENTS


@pytest.fixture(autouse=True, scope="session")
def empty_user_cache(tmp_path_factory):
    """XDG_CACHE_HOME of the session: the F_max cache starts empty, as on a fresh clone,
    and the user's own cache is never read or written by the tests."""
    previous = os.environ.get("XDG_CACHE_HOME")
    os.environ["XDG_CACHE_HOME"] = str(tmp_path_factory.mktemp("cache"))
    yield
    if previous is None:
        del os.environ["XDG_CACHE_HOME"]
    else:
        os.environ["XDG_CACHE_HOME"] = previous
