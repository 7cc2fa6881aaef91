"""The committed student release is exactly what nbgrader generates from solutions/."""
from __future__ import annotations

import filecmp
from pathlib import Path

import nbformat
import pytest
from traitlets.config import Config

from vrmath.grading.pipeline import nbgrader_api

REPO = Path(__file__).resolve().parents[1]
ASSIGNMENTS = sorted(p.name for p in (REPO / "solutions").iterdir() if p.is_dir())


def test_there_are_assignments():
    assert {"ps1_quaternions", "ps2_euler_gimbal", "ps3_slerp"} <= set(ASSIGNMENTS)


@pytest.mark.slow
def test_exercises_are_up_to_date(tmp_path, monkeypatch):
    monkeypatch.setenv("VRMATH_GRADING_DIR", str(tmp_path / "grading"))
    c = Config()
    c.CourseDirectory.release_directory = str(tmp_path / "release")
    api = nbgrader_api(REPO, c)
    for name in ASSIGNMENTS:
        result = api.generate_assignment(name, force=True)
        assert result["success"], result.get("error")
        fresh, committed = tmp_path / "release" / name, REPO / "exercises" / name
        files = sorted(p.relative_to(fresh) for p in fresh.rglob("*") if p.is_file())
        assert files == sorted(p.relative_to(committed) for p in committed.rglob("*") if p.is_file())
        for f in files:
            assert filecmp.cmp(fresh / f, committed / f, shallow=False), (
                f"exercises/{name}/{f} is stale: run `nbgrader generate_assignment {name} --force`")


@pytest.mark.parametrize("name", ASSIGNMENTS)
def test_release_has_no_solutions_or_hidden_tests(name):
    for path in (REPO / "exercises" / name).glob("*.ipynb"):
        text = path.read_text()
        assert "BEGIN SOLUTION" not in text and "HIDDEN TESTS" not in text
        nb = nbformat.read(path, as_version=4)
        graded = [c for c in nb.cells if c.metadata.get("nbgrader", {}).get("grade")]
        assert graded and all(c.metadata["nbgrader"].get("points", 0) > 0 for c in graded)
