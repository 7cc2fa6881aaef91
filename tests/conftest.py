"""Shared fixtures: where the real third-party test data lives, and hypothesis settings."""
from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

REPO = Path(__file__).resolve().parents[1]

settings.register_profile(
    "vrmath", deadline=None, max_examples=200, derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "vrmath"))


def data_root() -> Path:
    """``$VRMATH_DATA`` or ``../shared/data`` beside the repository."""
    return Path(os.environ.get("VRMATH_DATA") or REPO.parent / "shared" / "data")


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The read-only real datasets (BROAD, ICT face, glTF samples).

    Missing data is a failure, not a skip: a skipped check must never count as passing.
    """
    root = data_root()
    if not root.is_dir():
        pytest.fail(f"test data not found at {root}; set VRMATH_DATA to the shared data folder")
    return root
