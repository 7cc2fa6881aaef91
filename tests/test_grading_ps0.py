"""ps0a_mvp and ps0b_flatland graded as students would hand them in, beyond the mutants
(which ``test_grading_pipeline.py`` grades): correct work in other styles earns full
marks from ``vrmath-grade`` and from plain ``nbgrader autograde``, and its feedback says so.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from grading_cases.honest_ps0 import HONEST  # noqa: E402
from grading_cases.mutants_ps0 import PS0A, PS0B  # noqa: E402
from grading_cases.pipeline import grade, hand_in, overrides, shared  # noqa: E402
from grading_cases.submissions import REPO  # noqa: E402

pytestmark = pytest.mark.slow


def _build(assignment: str):
    def build(grading: Path) -> dict:
        cases = hand_in(grading, assignment, [c for c in HONEST if c.assignment == assignment])
        return grade(grading, assignment, list(cases), feedback=list(cases))
    return build


@pytest.fixture(scope="session", params=[PS0A, PS0B])
def graded(request, base):
    assignment = request.param
    grading, results = shared(base, f"honest-{assignment}", _build(assignment))
    return assignment, grading, results


def test_other_correct_styles_earn_full_marks(graded):
    assignment, grading, results = graded
    sol = results["solution"]
    assert sol["status"] == "graded" and sol["score"] == sol["max_score"] > 0, sol
    for case in (c for c in HONEST if c.assignment == assignment):
        r = results[case.name]
        assert r["status"] == "graded", r["error"]
        assert r["cells"] == sol["cells"], f"{case.name}: {r['cells']}"
        # nothing that changes a score ("note" and "review" findings are for the TA; a tqdm bar
        # imported inside the filter is listed for review today, as "code built at run time")
        assert not [f for f in r["findings"] if f["severity"] not in ("note", "review")], r["findings"]
        html = next((grading / "feedback" / case.name).rglob("*.html")).read_text()
        assert "not passed" not in html, f"{case.name}'s feedback reports a failure"


def test_plain_nbgrader_gives_the_same_marks(graded):
    assignment, grading, results = graded
    env = dict(os.environ, VRMATH_GRADING_DIR=str(grading),
               PATH=str(Path(sys.executable).parent) + os.pathsep + os.environ["PATH"])
    names = [c.name for c in HONEST if c.assignment == assignment]
    for student in names:
        out = subprocess.run(["nbgrader", "autograde", assignment, "--student", student, "--force",
                              f"--CourseDirectory.release_directory={grading / 'release'}"],
                             cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr[-3000:]
    from vrmath.grading.pipeline import nbgrader_api, scores
    got = scores(nbgrader_api(REPO, overrides(grading)), assignment)
    for student in names:
        assert got[student] == results["solution"]["cells"], (student, got[student])
