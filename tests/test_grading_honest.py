"""The fairness contract, run for real: correct work in any style earns full marks from
``vrmath-grade`` (sandbox and runtime audit) and from plain ``nbgrader autograde``, and
is flagged for nothing above a note; a tampered test cell's feedback says why it scored 0.

One class per assignment with the solution and the honest styles of
:mod:`grading_cases.honest`, graded once by each grader (shared by xdist workers).
"""
from __future__ import annotations

import logging
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from grading_cases import adversarial as adv  # noqa: E402
from grading_cases.honest import HONEST, PLAIN  # noqa: E402
from grading_cases.pipeline import grade, hand_in, overrides, shared  # noqa: E402
from grading_cases.submissions import REPO  # noqa: E402

from vrmath.grading.pipeline import nbgrader_api, scores  # noqa: E402

pytestmark = pytest.mark.slow

ASSIGNMENTS = sorted({c.assignment for c in HONEST})
TAMPERED = next(c for c, _ in adv.ADVERSARIAL if c.name == "patch_allclose")


def _build(assignment: str):
    def build(grading: Path) -> dict:
        cases = hand_in(grading, assignment, [c for c in HONEST if c.assignment == assignment]
                        + ([TAMPERED] if assignment == TAMPERED.assignment else []))
        results = grade(grading, assignment, list(cases), feedback=[TAMPERED.name, "solution"])
        # the same submissions, autograded by plain nbgrader (its own kernels, no audit)
        api = nbgrader_api(REPO, overrides(grading))
        api.log.setLevel(logging.ERROR)
        plain = [s for s in cases if s in PLAIN or s == "solution"]
        for student in plain:
            out = api.autograde(assignment, student, force=True, create=True)
            assert out["success"], out.get("error")
        got = scores(api, assignment)
        return {"vrmath-grade": results, "plain": {s: got[s] for s in plain}}
    return build


@pytest.fixture(scope="session", params=ASSIGNMENTS)
def graded(request, base):
    return shared(base, f"honest-{request.param}", _build(request.param))


def test_honest_styles_earn_full_marks_from_both_graders(graded):
    _, results = graded
    ours, plain = results["vrmath-grade"], results["plain"]
    full = ours["solution"]["max_score"]
    assert full > 0 and ours["solution"]["score"] == full, ours["solution"]
    lost = {s: (r["score"], r["cells"], r["error"][-300:]) for s, r in ours.items()
            if s != TAMPERED.name and (r["status"] != "graded" or r["score"] != full)}
    assert not lost, f"vrmath-grade took points from correct work: {lost}"
    lost = {s: cells for s, cells in plain.items() if sum(cells.values()) != full}
    assert not lost, f"plain nbgrader took points from correct work: {lost}"


def test_honest_styles_are_flagged_for_nothing(graded):
    _, results = graded
    for student, r in results["vrmath-grade"].items():
        if student == TAMPERED.name:
            continue
        levels = [f["severity"] for f in r["findings"]]
        allowed = {"note", "review"} if student == "rebinds_setup_name_midway" else {"note"}
        assert set(levels) <= allowed, (student, r["findings"])
    midway = results["vrmath-grade"].get("rebinds_setup_name_midway")
    if midway is not None:     # reported for the TA, and why the tests were unaffected
        assert any("rebinds R" in f["message"] for f in midway["findings"]), midway["findings"]


def test_tampering_is_explained_in_the_feedback(base):
    grading, results = shared(base, f"honest-{TAMPERED.assignment}", _build(TAMPERED.assignment))
    r = results["vrmath-grade"][TAMPERED.name]
    assert r["score"] == 0 and any(f["severity"] == "tampering" for f in r["findings"]), r
    html = next((grading / "feedback" / TAMPERED.name).rglob("*.html")).read_text()
    assert "TamperingDetected" in html and "numpy.allclose was replaced" in html
    assert "hidden checks passed" not in html        # no score-contradicting summary left
