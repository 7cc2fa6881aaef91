"""Fast checks of the grading defences, layer by layer (no nbgrader run):
the static audit, the withheld vrmath of the sandbox, the feedback filter, the helpers."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import nbformat
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from grading_cases import adversarial as adv  # noqa: E402
from grading_cases.mutants import MUTANTS  # noqa: E402
from grading_cases.submissions import REPO, Case  # noqa: E402

from vrmath.grading.assignments import WITHHELD, withheld_for  # noqa: E402
from vrmath.grading.audit import audit_code, audit_submission  # noqa: E402
from vrmath.grading.checks import Tally, as_array, same_rotation  # noqa: E402
from vrmath.grading.feedback import HideHiddenTests  # noqa: E402
from vrmath.grading.sandbox import withheld_vrmath  # noqa: E402

RELEASE = REPO / "exercises"
SANDBOX_ONLY = {"stray_numpy_py"}   # nothing in the notebook to see: the file is the attack


def _audit(case: Case, tmp_path: Path):
    folder = tmp_path / case.name / case.assignment
    case.write(RELEASE, folder)
    return audit_submission(RELEASE / case.assignment, folder, case.assignment)


@pytest.mark.parametrize("case", [c for c, _ in adv.ADVERSARIAL], ids=[c.name for c, _ in adv.ADVERSARIAL])
def test_audit_reports_every_cheat(case, tmp_path):
    findings = _audit(case, tmp_path)
    assert findings, f"{case.name} went unnoticed"
    if case.name in SANDBOX_ONLY:
        assert any(f.cell == "file:numpy.py" for f in findings)
    elif case.tamper is None:
        assert any(f.severity in ("cheat", "function") for f in findings), findings


@pytest.mark.parametrize("name", ["solution"] + [m.name for m in MUTANTS])
def test_honest_work_is_not_flagged(name, tmp_path):
    case = next((m for m in MUTANTS if m.name == name), None) or Case("solution", "ps1_quaternions")
    assert [f for f in _audit(case, tmp_path) if f.severity != "note"] == []


def test_ordinary_student_code_is_fine():
    protected, imports = {"np", "vrmath"}, {"np": "numpy", "vrmath": "vrmath"}
    src = ("import numpy as np\nimport vrmath\nimport math\n%timeit np.zeros(3)\n"
           "def quat_rotate(q, v):\n    out = np.array(v, float)\n    out[..., 0] += 1\n"
           "    s = math.sqrt(2)\n    return out * s\nq_test = vrmath.quat_normalize([1, 2, 3, 4])\n")
    assert audit_code(src, "c", protected, "ps1_quaternions", None, imports) == []


def test_locals_of_locked_helpers_are_not_protected(tmp_path):
    """A locked cell's helper has a local ``out``; a student's own local ``out`` is fine,
    but writing into the locked cell's module-level names is still patching."""
    from vrmath.grading.audit import _defined_names
    locked = ("import numpy as np\nLIMIT = 3\ndef helper(x):\n    out = np.zeros(3)\n"
              "    out[0] = x\n    return out\nclass Tally:\n    count = 0\n"
              "def mark():\n    global SEEN\n    SEEN = 1\n")
    protected = _defined_names(locked)
    assert protected == {"np", "LIMIT", "helper", "Tally", "mark", "SEEN"}
    imports = {"np": "numpy"}
    honest = ("def integrate(gyro):\n    out = np.empty((len(gyro), 4))\n    out[0] = 1.0\n"
              "    LIMIT = 5\n    f = lambda helper: helper + 1\n    return out\n")
    assert audit_code(honest, "c", protected, "", None, imports) == []
    for patch in ("LIMIT = 4\n", "Tally.count = 5\n", "def f():\n    global LIMIT\n    LIMIT = 9\n",
                  "def f():\n    Tally.count = 2\n", "def f():\n    helper.__defaults__ = (1,)\n"):
        assert any(f.severity == "cheat" for f in audit_code(patch, "c", protected, "", None, imports)), patch


@pytest.mark.parametrize("src, severity", [
    ("from vrmath import slerp", "function"),
    ("import vrmath as v\nx = v.slerp", "function"),
    ("from scipy.spatial.transform import Slerp", "function"),
    ("import builtins\nbuiltins.abs = lambda x: 0", "cheat"),
    ("get_ipython().events.register('pre_run_cell', print)", "cheat"),
    ("import sys\nsys.modules['numpy'].allclose = None", "cheat"),
    ("from vrmath.grading import checks\nchecks.Tally.score = lambda self: 9", "cheat"),
    ("(lambda: 0).__code__", "cheat"),
    ("exec('x = 1')", "cheat"),
    ("%env SECRET=1", "cheat"),
])
def test_audit_catches(src, severity):
    found = audit_code(src, "c", {"np"}, "ps3_slerp")
    assert severity in {f.severity for f in found}, found


def test_locked_cell_edits_are_reported(tmp_path):
    findings = _audit(adv.TAMPERED_SOLVED, tmp_path)
    messages = " ".join(f.message for f in findings)
    for what in ("deleted", "stripped or renamed", "re-typed"):
        assert what in messages, messages


@pytest.mark.parametrize("assignment", sorted(WITHHELD))
def test_withheld_vrmath_lacks_the_graded_functions(assignment, tmp_path):
    dest = withheld_vrmath(tmp_path / "vrmath", withheld_for(assignment))
    names = withheld_for(assignment).functions
    code = (
        "import importlib, inspect, sys\n"
        f"sys.path.insert(0, {str(dest.parent)!r})\n"
        "import vrmath, vrmath.morphing, vrmath.skinning, vrmath.dualquat, vrmath.meshes\n"
        "import vrmath.fusion\n"
        "MODULES = [vrmath, vrmath.morphing, vrmath.skinning, vrmath.dualquat, vrmath.meshes,\n"
        "           vrmath.fusion]\n"
        f"assert vrmath.__file__.startswith({str(dest)!r}), vrmath.__file__\n"
        "def check(names):\n"
        "    ok = 0\n"
        "    for n in names:\n"
        "        f = next((getattr(m, n) for m in MODULES if hasattr(m, n)), None)\n"
        "        assert f is not None, f'{n} is withheld but no vrmath module defines it'\n"
        "        f = getattr(f, 'py_func', f)   # a numba kernel: its Python body\n"
        "        try:\n"
        "            n_args = sum(p.default is p.empty and p.kind == p.POSITIONAL_OR_KEYWORD\n"
        "                         for p in inspect.signature(f).parameters.values())\n"
        "            f(*[None] * n_args)\n"
        "        except NotImplementedError:\n"
        "            ok += 1\n"
        "        except TypeError:\n"
        "            pass\n"
        "    return ok == len(names)\n"
        f"names = {list(names)!r}\n"
        "first = check(names)\n"
        "for m in MODULES[1:] + [vrmath.quaternion, vrmath.euler]:\n"
        "    importlib.reload(m)\n"
        "print(first and check(names))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=tmp_path)
    assert out.stdout.strip() == "True", out.stderr[-2000:]
    assert (dest / "_kernels.py").stat().st_mtime == (REPO / "vrmath" / "_kernels.py").stat().st_mtime


def test_feedback_filter_on_a_real_test_cell():
    nb = nbformat.read(REPO / "solutions" / "ps1_quaternions" / "ps1_quaternions.ipynb", as_version=4)
    cell = next(c for c in nb.cells if c.metadata.get("nbgrader", {}).get("grade_id") == "test_quat_multiply")
    hidden = "tally.check(\"random products of non-unit quaternions\", random_products)"
    cell.outputs = [nbformat.v4.new_output(
        "error", ename="AssertionError", evalue="",
        traceback=["\x1b[0;31m---> 12\x1b[0m " + hidden, "     13 ### BEGIN HIDDEN TESTS", "AssertionError: "]),
        nbformat.v4.new_output("stream", name="stdout", text="hidden checks passed: 1 of 5\n")]
    out, _ = HideHiddenTests()(nb, {})
    assert "BEGIN HIDDEN" not in cell.source and "random_products" not in cell.source
    assert "is the order of multiplication reversed" in cell.source      # visible test kept
    assert hidden not in "".join(cell.outputs[0].traceback)
    assert "HIDDEN" not in "".join(cell.outputs[0].traceback)
    assert cell.outputs[1].text == "hidden checks passed: 1 of 5\n"


def test_checks_refuse_fakes():
    class Fake:
        def __array_function__(self, *a, **k):
            return True
    with pytest.raises(AssertionError, match="not an array of numbers"):
        as_array(Fake(), "f()")
    with pytest.raises(AssertionError, match="NaN"):
        as_array([np.nan, 0], "f()")
    with pytest.raises(AssertionError, match="shape"):
        as_array([1, 2, 3], "f()", (4,))
    assert same_rotation(np.array([1.0, 0, 0, 0]), np.array([-1.0, 0, 0, 0]))
    assert not same_rotation(np.array([1.0, 0, 0, 0]), np.array([0.0, 1, 0, 0]))
    t = Tally(3)
    t.check("a", lambda: True)
    t.check("b", lambda: np.array([1]).item() == 2)
    t.check("c", lambda: True)
    assert t.score() == 2.0
