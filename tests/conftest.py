"""Shared test fixtures: the real-image folder (skipped when absent)."""
from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
REAL_GUV = REPO.parent / "shared" / "data" / "real-guv"


@pytest.fixture
def real_guv_dir() -> Path:
    """``../shared/data/real-guv`` beside the clone; tests using it skip when it is absent."""
    if not REAL_GUV.is_dir():
        pytest.skip(f"real confocal images not found at {REAL_GUV} (they live outside the repository)")
    return REAL_GUV
