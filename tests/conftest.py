"""Shared fixtures: the location of ../shared (the paper author's garments)."""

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
