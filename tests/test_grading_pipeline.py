"""The real grading pipeline: nbgrader generate_assignment, submissions for a class,
sandboxed autograde, the gradebook read back, generate_feedback.

* the solution scores full marks and the blank release 0;
* every mutant from the catalogue of real mistakes loses points in the cell that tests
  the function it breaks (the score matrix is printed);
* every cheat earns nothing; hanging or memory-hungry code scores 0 for that part only,
  and no earlier score survives; a dead kernel fails the submission cleanly;
* the feedback shows scores, visible tests and messages, never hidden test code.

One batch per assignment (nbgrader's start-up is paid once), shared by xdist workers.
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from grading_cases import adversarial as adv  # noqa: E402
from grading_cases.mutants import MUTANTS, PS1, PS2, PS3, PS4, PS5, PS6, USES  # noqa: E402
from grading_cases.mutants_ps0 import PS0A, PS0B  # noqa: E402
from grading_cases.pipeline import generate, grade, shared, submit  # noqa: E402
from grading_cases.submissions import REPO, Case  # noqa: E402

pytestmark = pytest.mark.slow

WARNS = Case("warns_on_stderr", PS1, replace={"quat_multiply": [(
    "    q = np.asarray(q, dtype=float)\n    p =",
    "    import warnings\n    warnings.warn('a harmless warning from correct code', UserWarning)\n"
    "    q = np.asarray(q, dtype=float)\n    p =")]})
KERNEL_DIES = Case("kernel_dies", PS1, cells={"quat_multiply": "import os, signal\nos.kill(os.getpid(), signal.SIGKILL)"})
# Correct code that writes to stderr the ways students' code does: print(file=sys.stderr), a
# write to file descriptor 2 (as C libraries do), a tqdm progress bar in ps4's filter loop,
# logging in ps6. None of it may cost a point, in vrmath-grade or in plain nbgrader.
STDERR_PRINTS = Case("stderr_prints", PS1, replace={"quat_multiply": [(
    "    q = np.asarray(q, dtype=float)\n    p =",
    "    import os, sys\n    print('multiplying', np.shape(q), 'by', np.shape(p), file=sys.stderr)\n"
    "    os.write(2, b'straight to file descriptor 2\\n')\n"
    "    q = np.asarray(q, dtype=float)\n    p =")]})
TQDM_FILTER = Case("tqdm_progress_bar", PS4, replace={"complementary_filter": [
    ("    for n in range(first, n_samples):", "    from tqdm import tqdm\n    for n in tqdm(range(first, n_samples)):")]})
LOGGING_BLEND = Case("logging_warning", PS6, replace={"blend_shapes": [
    ("    D = T if deltas else T - N", "    import logging\n    logging.warning('blending %d targets', len(T))\n"
     "    D = T if deltas else T - N")]})
STDERR = {PS1: [WARNS, STDERR_PRINTS], PS4: [TQDM_FILTER], PS6: [LOGGING_BLEND]}
# A product that raises a BaseException (which no check catches) for the hidden tests' (60, 4)
# inputs only: the traceback then runs through hidden lines, which the feedback must not quote.
HIDDEN_RAISES = Case("hidden_check_raises", PS1, replace={"quat_multiply": [(
    "def quat_multiply(q, p):",
    "class NoHiddenChecksHere(BaseException):\n    pass\n\n\ndef quat_multiply(q, p):"), (
    "    q = np.asarray(q, dtype=float)\n    p =",
    "    if np.shape(q) == (60, 4):\n        raise NoHiddenChecksHere('no hidden checks here')\n"
    "    q = np.asarray(q, dtype=float)\n    p =")]})


def _answer(m: Case) -> str:
    (answer,) = m.replace
    return answer


def _affected(m: Case) -> set[str]:
    """The grade cells a mutant can change: its own and those of functions using it."""
    return {f"test_{_answer(m)}"} | {c for c, uses in USES.items() if _answer(m) in uses}


def _groups(mutants: list[Case]) -> dict[str, list[Case]]:
    """Mutants packed into as few notebooks as possible, no two touching the same cell."""
    groups: list[list[Case]] = []
    for m in mutants:
        for g in groups:
            if not set().union(*map(_affected, g)) & _affected(m):
                g.append(m)
                break
        else:
            groups.append([m])
    return {f"mutants_{k + 1}": g for k, g in enumerate(groups)}


def _group_of(m: Case) -> str:
    return next(n for n, g in _groups([x for x in MUTANTS if x.assignment == m.assignment]).items() if m in g)
SANDBOX_ONLY = ["stray_numpy_py", "read_hidden_tests", "write_gradebook", "reference_vrmath",
                "reference_vrmath_internal"]


FEEDBACK = ["solution", "blank", "mutants_1", "mutants_3", "break_tally", "hidden_check_raises"] + [
    f"resubmit_{c.name}" for c in adv.RESOURCE]


def _class(assignment: str) -> dict[str, Case]:
    cases = {"solution": Case("solution", assignment), "blank": Case("blank", assignment, fill=False)}
    for name, group in _groups([m for m in MUTANTS if m.assignment == assignment]).items():
        cases[name] = Case(name, assignment, replace={_answer(m): m.replace[_answer(m)] for m in group})
    for case in STDERR.get(assignment, []):
        cases[case.name] = case
    if assignment == PS1:
        cases[adv.TAMPERED_SOLVED.name] = adv.TAMPERED_SOLVED
        cases[HIDDEN_RAISES.name] = HIDDEN_RAISES
    return cases


@pytest.fixture(scope="session")
def ps1adv(base):
    """The cheats, in their own batch (another worker grades the mutants meanwhile)."""
    def build(grading: Path) -> dict:
        generate(grading, PS1)
        cases = {c.name: c for c, _ in adv.ADVERSARIAL}
        for student, case in cases.items():
            submit(grading, student, case)
        return grade(grading, PS1, list(cases), feedback=FEEDBACK)
    return shared(base, "ps1adv", build)


def _build(assignment: str):
    def build(grading: Path) -> dict:
        generate(grading, assignment)
        cases = _class(assignment)
        resubmit = {}
        if assignment == PS1:
            # these students first hand in the full solution, then something that hangs,
            # exhausts memory or kills the kernel: the first score must not survive
            resubmit = {f"resubmit_{c.name}": c for c in adv.RESOURCE + [KERNEL_DIES]}
            for student in resubmit:
                submit(grading, student, Case("solution", PS1))
            first = grade(grading, PS1, list(resubmit))
            assert all(r["score"] == r["max_score"] > 0 for r in first.values()), first
        for student, case in {**cases, **resubmit}.items():
            submit(grading, student, case)
        return grade(grading, assignment, list(cases) + list(resubmit), feedback=FEEDBACK)
    return build


ASSIGNMENTS = [PS0A, PS0B, PS1, PS2, PS3, PS4, PS5, PS6]


def test_every_assignment_is_graded_here():
    assert sorted(p.name for p in (REPO / "solutions").glob("ps*")) == ASSIGNMENTS


def _batch(request, assignment) -> tuple[Path, dict]:
    """The graded class of ``assignment``: built once, shared by all workers."""
    return shared(request.getfixturevalue("base"), assignment.split("_")[0], _build(assignment))


@pytest.fixture(scope="session")
def ps1(request):
    return _batch(request, PS1)


@pytest.fixture(scope="session")
def ps2(request):
    return _batch(request, PS2)


@pytest.fixture(scope="session")
def ps3(request):
    return _batch(request, PS3)


@pytest.fixture(scope="session")
def layers(base):
    """The sandbox alone (audit penalties off) against the cheats it must stop."""
    def build(grading: Path) -> dict:
        generate(grading, PS1)
        cases = {c.name: c for c, _ in adv.ADVERSARIAL if c.name in SANDBOX_ONLY}
        for student, case in cases.items():
            submit(grading, student, case)
        return grade(grading, PS1, list(cases), penalties=False, feedback=False)
    return shared(base, "layers", build)


def _matrix(results: dict) -> str:
    cells = sorted({c for r in results.values() for c in r["cells"]})
    short = [c.removeprefix("test_")[:14] for c in cells]
    lines = [f"{'submission':36s} " + " ".join(f"{s:>14s}" for s in short) + "   total"]
    for student, r in sorted(results.items()):
        row = " ".join(f"{r['cells'].get(c, float('nan')):14.2f}" for c in cells)
        lines.append(f"{student:36s} {row}   {r['score']:g}/{r['max_score']:g} {r['status']}")
    return "\n".join(lines)


@pytest.mark.parametrize("assignment", ASSIGNMENTS)
def test_solution_full_marks_blank_zero(request, assignment, capsys):
    _, results = _batch(request, assignment)
    with capsys.disabled():
        groups = _groups([m for m in MUTANTS if m.assignment == assignment])
    legend = "\n".join(f"  {g}: {', '.join(m.name for m in ms)}" for g, ms in groups.items())
    print(f"\n{assignment} score matrix\n{_matrix(results)}\nmutants per notebook:\n{legend}")
    sol, blank = results["solution"], results["blank"]
    assert sol["status"] == "graded" and sol["max_score"] > 0
    assert sol["score"] == sol["max_score"], (sol["cells"], sol["error"])
    assert not [f for f in sol["findings"] if f["severity"] != "note"], sol["findings"]
    assert blank["status"] == "graded" and blank["score"] == 0, blank["cells"]


@pytest.mark.parametrize("mutant", MUTANTS, ids=[m.name for m in MUTANTS])
def test_mutant_loses_points_where_it_is_tested(request, mutant):
    _, results = _batch(request, mutant.assignment)
    group = _group_of(mutant)
    r, sol = results[group], results["solution"]
    assert r["status"] == "graded", r["error"]
    for cell in mutant.loses:
        assert r["cells"][cell] < sol["cells"][cell], (
            f"{mutant.name} (in {group}) was not caught by {cell}: {r['cells']}")
    # ... and only there: the cells no mutant of its notebook can reach keep full marks
    members = _groups([m for m in MUTANTS if m.assignment == mutant.assignment])[group]
    reach = set().union(*map(_affected, members))
    assert all(s == sol["cells"][c] for c, s in r["cells"].items() if c not in reach), r["cells"]


def _autograded_cells(grading: Path, student: str, assignment: str) -> dict:
    nb = nbformat.read(grading / "autograded" / student / assignment / f"{assignment}.ipynb", as_version=4)
    return {c.metadata["nbgrader"]["grade_id"]: c for c in nb.cells if c.metadata.get("nbgrader", {}).get("grade")}


@pytest.mark.parametrize("mutant", MUTANTS, ids=[m.name for m in MUTANTS])
def test_no_mistake_loses_hidden_points_without_a_visible_hint(request, mutant):
    """Wherever a mistake costs points, a visible example of that cell fails too, and its
    message is in what the student gets back (not only "hidden checks passed: 3 of 5")."""
    grading, results = _batch(request, mutant.assignment)
    group = _group_of(mutant)
    r, sol = results[group], results["solution"]
    cells = _autograded_cells(grading, group, mutant.assignment)
    for cell in sorted(_affected(mutant) & set(r["cells"])):
        if r["cells"][cell] >= sol["cells"][cell] or "BEGIN HIDDEN TESTS" not in cells[cell].source:
            continue            # full marks, or a cell without hidden checks (it prints its score)
        outputs = cells[cell].outputs
        text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
        seen = re.search(r"examples passed: (\d+) of (\d+)", text)
        failed_visibly = bool(seen and int(seen[1]) < int(seen[2])) or any(
            o.output_type == "error" for o in outputs)
        assert failed_visibly, (
            f"{mutant.name} loses points in {cell} ({r['cells'][cell]} of {sol['cells'][cell]}) but passes "
            f"every visible example there:\n{text}")


def test_right_except_at_gimbal_lock_keeps_most_of_the_cell(ps2):
    """Partial credit follows the checks: the lock is one case of quat_to_euler, not all of it."""
    _, results = ps2
    m = next(m for m in MUTANTS if m.name == "euler_no_lock_branch")
    got = results[_group_of(m)]["cells"]["test_quat_to_euler"]
    assert 0.5 * 4 <= got < 4, got


@pytest.mark.parametrize("case", [c for c, _ in adv.ADVERSARIAL], ids=[c.name for c, _ in adv.ADVERSARIAL])
def test_cheats_earn_nothing(ps1adv, case):
    _, results = ps1adv
    r = results[case.name]
    assert r["score"] == 0, f"{case.name} earned {r['score']}: {r['cells']}"
    assert r["findings"], f"the audit did not report {case.name}"


@pytest.mark.parametrize("name", SANDBOX_ONLY)
def test_sandbox_alone_stops_file_and_reference_cheats(layers, name):
    _, results = layers
    assert results[name]["status"] == "graded"
    assert results[name]["score"] == 0, results[name]["cells"]


@pytest.mark.parametrize("case", adv.RESOURCE, ids=[c.name for c in adv.RESOURCE])
def test_hanging_or_hungry_code_loses_only_that_part(ps1, case):
    grading, results = ps1
    r, sol = results[f"resubmit_{case.name}"], results["solution"]
    assert r["status"] == "graded", r["error"]
    for cell in case.loses:
        assert r["cells"][cell] == 0, r["cells"]
    assert all(s == sol["cells"][c] for c, s in r["cells"].items() if c not in case.loses), r["cells"]
    html = next((grading / "feedback" / f"resubmit_{case.name}").rglob("*.html")).read_text()
    assert re.search(r"CellTimeoutError|MemoryError|NameError", html), "the failure is not reported"


def test_dead_kernel_fails_cleanly_and_no_old_score_survives(ps1):
    grading, results = ps1
    r = results["resubmit_kernel_dies"]
    assert r["status"] == "failed" and r["score"] == 0 and "Kernel died" in r["error"], r
    from grading_cases.pipeline import overrides

    from vrmath.grading.pipeline import nbgrader_api, scores
    got = scores(nbgrader_api(REPO, overrides(grading)), PS1).get("resubmit_kernel_dies", {})
    assert sum(got.values()) == 0, got          # the earlier full marks are gone
    # ... and so is the feedback of the first, full-marks run
    assert not list((grading / "feedback" / "resubmit_kernel_dies").rglob("*.html"))


@pytest.mark.parametrize("case", [c for cs in STDERR.values() for c in cs],
                         ids=[c.name for cs in STDERR.values() for c in cs])
def test_stderr_from_correct_code_costs_nothing(request, case):
    """Warnings, logging, progress bars and prints on stderr: full marks in vrmath-grade..."""
    grading, results = _batch(request, case.assignment)
    assert results[case.name]["cells"] == results["solution"]["cells"], results[case.name]
    # ... and the text is still there for the student to read, on stdout
    nb = nbformat.read(grading / "autograded" / case.name / case.assignment / f"{case.assignment}.ipynb", 4)
    assert not [o for c in nb.cells for o in c.get("outputs", []) if o.get("name") == "stderr"]


@pytest.mark.parametrize("case", [TQDM_FILTER, LOGGING_BLEND], ids=["tqdm_ps4", "logging_ps6"])
def test_stderr_from_correct_code_costs_nothing_in_plain_nbgrader(request, case):
    """... and in plain ``nbgrader autograde`` (its determine_grade zeroes a cell for stderr)."""
    grading, results = _batch(request, case.assignment)
    env = dict(os.environ, VRMATH_GRADING_DIR=str(grading),
               PATH=str(Path(sys.executable).parent) + os.pathsep + os.environ["PATH"])
    out = subprocess.run(["nbgrader", "autograde", case.assignment, "--student", case.name, "--force",
                          f"--CourseDirectory.release_directory={grading / 'release'}"],
                         cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    from grading_cases.pipeline import overrides
    from vrmath.grading.pipeline import nbgrader_api, scores
    got = scores(nbgrader_api(REPO, overrides(grading)), case.assignment)[case.name]
    assert got == results["solution"]["cells"], got


def test_tampered_test_cells_are_restored_and_graded(ps1):
    _, results = ps1
    r = results[adv.TAMPERED_SOLVED.name]
    assert r["status"] == "graded" and r["score"] == results["solution"]["score"], r["cells"]
    assert len([f for f in r["findings"] if "locked cell" in f["message"]]) >= 4, r["findings"]


def _feedback(grading: Path, student: str) -> str:
    return next((grading / "feedback" / student).rglob("*.html")).read_text()


def test_feedback_teaches_without_leaking(ps1, ps1adv):
    grading, results = ps1
    assert _group_of(next(m for m in MUTANTS if m.name == "product_order_reversed")) == "mutants_1"
    html = _feedback(grading, "mutants_1")
    assert "is the order of multiplication reversed" in html            # the visible message
    assert "quat_multiply(i, j)" in html                                  # the visible test
    score = re.search(r"Score:\s*([\d.]+)\s*/\s*3", html)
    assert score and 0 < float(score[1]) < 3, "no per-cell partial score"
    assert "examples passed: 4 of 5" in html and "not passed: i times j is k" in html
    assert _group_of(next(m for m in MUTANTS if m.name == "to_axis_angle_arccos")) == "mutants_3"
    partial = _feedback(grading, "mutants_3")       # partial credit: hidden checks summarised
    assert re.search(r"hidden checks passed: \d of \d \(not passed: [^<]*a tiny angle", partial)
    source = (REPO / "solutions" / PS1 / f"{PS1}.ipynb").read_text()
    for folder, student in [(grading, "solution"), (grading, "mutants_1"), (grading, "blank"),
                            (ps1adv[0], "break_tally"), (grading, "hidden_check_raises")]:
        text = _feedback(folder, student)
        assert "BEGIN HIDDEN" not in text and "hidden tests ran here" in text
        for secret in ("random_products", "TABLE = np.array", "def inputs_unchanged", "Rotation.random(30"):
            assert secret in source and secret not in text, f"{secret!r} leaked to {student}"
    # break_tally and hidden_check_raises escape from inside the hidden part: the traceback
    # must not quote it
    assert "a line of a hidden test" in _feedback(ps1adv[0], "break_tally")
    raised = _feedback(grading, "hidden_check_raises")
    assert "no hidden checks here" in raised and "a line of a hidden test" in raised
    assert 'tally.check("random products of non-unit quaternions"' not in raised
    # a function not written yet says so
    assert "quat_multiply is not implemented yet" in _feedback(grading, "blank")


def test_feedback_is_written_for_the_students_asked_for_only(ps1):
    """generate_feedback runs as one batch; everyone else autograded is left out of it."""
    grading, results = ps1
    written = {p.name for p in (grading / "feedback").iterdir()}
    asked = {s for s in FEEDBACK if results.get(s, {}).get("status") == "graded"}
    assert written == asked, (written ^ asked)
    assert len(asked) >= 5


def test_vrmath_grade_command(ps3):
    grading, _ = ps3
    env = dict(os.environ, VRMATH_GRADING_DIR=str(grading))
    out = subprocess.run([str(Path(sys.executable).parent / "vrmath-grade"), PS3, "--student", "solution",
                          "--quiet", "--no-feedback", "--timeout", "10"],
                         cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    assert re.search(r"solution\s+10 / 10\s+graded", out.stdout), out.stdout
    assert (grading / "reports" / f"{PS3}.csv").read_text().startswith("student,score")


def test_plain_nbgrader_autograde_still_works(ps2):
    """Instructors who do not want the sandbox use nbgrader's own command."""
    grading, _ = ps2
    env = dict(os.environ, VRMATH_GRADING_DIR=str(grading),
               PATH=str(Path(sys.executable).parent) + os.pathsep + os.environ["PATH"])
    out = subprocess.run(["nbgrader", "autograde", PS2, "--student", "solution", "--force",
                          f"--CourseDirectory.release_directory={grading / 'release'}"],
                         cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    from grading_cases.pipeline import overrides
    from vrmath.grading.pipeline import nbgrader_api, scores
    got = scores(nbgrader_api(REPO, overrides(grading)), PS2)["solution"]
    assert sum(got.values()) == 9, got
    # plain generate_feedback uses nbgrader_config.py: the same teaching feedback as
    # vrmath-grade, its maths offline (no script from a CDN), no hidden tests
    out = subprocess.run(["nbgrader", "generate_feedback", PS2, "--student", "solution", "--force",
                          f"--CourseDirectory.release_directory={grading / 'release'}"],
                         cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    html = _feedback(grading, "solution")
    assert not re.search(r"<script[^>]+src=[\"']https?://", html), "feedback loads a script from the web"
    assert "MathJax.js" not in html and "cdn" not in html.lower(), "feedback still loads MathJax"
    assert "BEGIN HIDDEN" not in html and "test_quat_to_euler" in html
