"""Shared fixtures: where the real third-party test data lives, and hypothesis settings."""
from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from vrmath.datasets import data_root  # the one policy for where the data is

REPO = Path(__file__).resolve().parents[1]

settings.register_profile(
    "vrmath", deadline=None, max_examples=200, derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "vrmath"))


@pytest.fixture(scope="session")
def base(tmp_path_factory, worker_id) -> Path:
    """A folder shared by every xdist worker of this run (their base temp's parent), for
    work done once per run across workers (``grading_cases.pipeline.shared``)."""
    b = tmp_path_factory.getbasetemp()
    return b if worker_id == "master" else b.parent


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The read-only real datasets (BROAD, ICT face, glTF samples).

    Missing data is a failure, not a skip: a skipped check must never count as passing.
    """
    root = data_root()
    if root is None:
        where = os.environ.get("VRMATH_DATA") or "../shared/data beside the repository"
        pytest.fail(f"test data not found at {where}; set VRMATH_DATA to the shared data folder")
    return root


_SESSION_START = __import__("time").time()


def pytest_terminal_summary(terminalreporter):
    """Show what the tests measured in this run (xdist workers' prints are lost)."""
    from measured import since
    lines = since(_SESSION_START)
    if lines:
        terminalreporter.section("measured in this run")
        for line in lines:
            terminalreporter.write_line(line)
