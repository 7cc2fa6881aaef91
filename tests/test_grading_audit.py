"""Fast checks of the grading defences, layer by layer (no nbgrader gradebook):
the declared graded surface and what it withholds, the static audit (notes and review
only), the runtime audit in a real kernel, the feedback filter, the helpers."""
from __future__ import annotations

import doctest
import importlib
import subprocess
import sys
import textwrap
from pathlib import Path

import nbformat
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from grading_cases import adversarial as adv  # noqa: E402
from grading_cases import honest  # noqa: E402
from grading_cases.mutants import MUTANTS  # noqa: E402
from grading_cases.submissions import REPO, Case  # noqa: E402

from vrmath.grading import assignments  # noqa: E402
from vrmath.grading.assignments import GRADED, register, surface  # noqa: E402
from vrmath.grading.audit import audit_code, audit_submission  # noqa: E402
from vrmath.grading.checks import Tally, as_array, same_rotation  # noqa: E402
from vrmath.grading.execute import TAMPERING_ENAME, GuardedExecute, defined_names  # noqa: E402
from vrmath.grading.feedback import HideHiddenTests  # noqa: E402
from vrmath.grading.sandbox import withheld_vrmath  # noqa: E402

RELEASE = REPO / "exercises"


def _audit(case: Case, tmp_path: Path):
    folder = tmp_path / case.name / case.assignment
    case.write(RELEASE, folder)
    return audit_submission(RELEASE / case.assignment, folder, case.assignment)


# -- the declared graded surface ---------------------------------------------------------
def test_every_released_assignment_is_declared():
    assert sorted(p.name for p in RELEASE.iterdir() if p.is_dir()) == sorted(
        a for a in GRADED if (RELEASE / a).is_dir())
    for name, graded in GRADED.items():
        assert graded.functions, name
        objects = graded.objects()              # every declared name resolves
        assert len(objects) == len(graded.functions), name
        withheld = {f"{m}.{n}" for m, names in graded.withheld().items() for n in names}
        assert set(objects) <= withheld, name


def test_registering_an_assignment_is_one_line():
    try:
        graded = register("ps9_mvp_try", "look_at", "transforms.perspective")
        assert surface("ps9_mvp_try") is graded
        assert {"look_at", "perspective"} <= graded.withheld_names()
    finally:
        GRADED.pop("ps9_mvp_try", None)


def _infrastructure() -> set:
    """Code of the machinery around kernels (the lazy-compiling wrapper and what it
    calls), found from any kernel: it runs whatever is graded, and is no helper."""
    codes: set = set()
    for obj in assignments._closure(assignments._public_objects().values()).values():
        if hasattr(obj, "py_func"):
            todo = [obj.__code__]
            glob = obj.__globals__
            while todo:
                code = todo.pop()
                if code in codes:
                    continue
                codes.add(code)
                todo += [c for c in code.co_consts if hasattr(c, "co_code")]
                todo += [glob[n].__code__ for n in code.co_names
                         if callable(glob.get(n)) and hasattr(glob.get(n), "__code__")]
            break
    return codes


def _private_calls(fn, globs):
    """The private vrmath functions that really run when ``fn``'s docstring examples run."""
    called: set[str] = set()
    infra = _infrastructure()

    def profile(frame, event, arg):
        if event == "call" and frame.f_code not in infra:
            mod = frame.f_globals.get("__name__", "")
            name = frame.f_code.co_name
            obj = frame.f_globals.get(name)
            body = getattr(getattr(obj, "py_func", obj), "__code__", None)
            if (mod.startswith("vrmath") and not mod.startswith("vrmath.grading")
                    and body is frame.f_code and (name.startswith("_") or "._" in mod)):
                called.add(f"{mod}.{name}")
    tests = doctest.DocTestFinder(recurse=False).find(fn, fn.__name__, globs=globs)
    sys.setprofile(profile)
    try:
        for t in tests:
            doctest.DocTestRunner(verbose=False).run(t, out=lambda s: None)
    finally:
        sys.setprofile(None)
    return called, bool(tests)


@pytest.mark.parametrize("assignment", sorted(GRADED))
def test_withheld_helpers_are_what_the_graded_functions_run(assignment, monkeypatch):
    """Oracle for the derived dependencies: run each graded function's docstring examples
    and record the private helpers and kernels that actually execute (a profiler, not the
    code inspection the derivation uses).  Each must be withheld, unless an ungraded
    public function reaches it too (then the student could use that function anyway)."""
    import numba  # noqa: F401  (imported first, numba keeps compiling in this process afterwards)

    monkeypatch.setenv("NUMBA_DISABLE_JIT", "1")     # kernels run as Python: the profiler sees them
    graded = surface(assignment)
    withheld = {f"{m}.{n}" for m, names in graded.withheld().items() for n in names}
    kept = assignments._closure(o for k, o in assignments._public_objects().items()
                                if k not in graded.objects())
    ran_any = False
    for key, obj in graded.objects().items():
        if isinstance(obj, type):
            continue
        called, ran = _private_calls(obj, dict(vars(sys.modules[obj.__module__])))
        ran_any |= ran
        for helper in called:
            assert helper in withheld or helper in kept, (
                f"{key} runs {helper}, which {assignment}'s sandbox does not withhold")
    assert ran_any or assignment == "ps5_skinning", f"no docstring example ran for {assignment}"


def test_a_renamed_kernel_is_followed(tmp_path):
    """The derivation reads code, not names: a graded function calling a kernel through a
    module attribute or a global finds it under whatever name it has."""
    pkg = tmp_path / "vrmath_fake"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "_k.py").write_text("def brand_new_kernel(x):\n    return x + 1\n")
    (pkg / "mod.py").write_text(textwrap.dedent("""
        from . import _k as K
        from ._k import brand_new_kernel as bnk
        def _helper(x):
            return bnk(x)
        def graded(x):
            return K.brand_new_kernel(_helper(x))
        def kept(x):
            return x
    """))
    sys.path.insert(0, str(tmp_path))
    try:
        mod = importlib.import_module("vrmath_fake.mod")
        # the derivation only follows vrmath's own modules: rename the fake package's
        for obj in (mod.graded, mod._helper, mod.K.brand_new_kernel, mod.kept):
            obj.__module__ = obj.__module__.replace("vrmath_fake", "vrmath.fake")
        mod.K.__name__ = "vrmath.fake._k"
        reached = assignments._closure([mod.graded])
        assert {"vrmath.fake.mod.graded", "vrmath.fake.mod._helper",
                "vrmath.fake._k.brand_new_kernel"} <= set(reached)
        assert "vrmath.fake.mod.kept" not in reached
    finally:
        sys.path.remove(str(tmp_path))
        for m in [m for m in sys.modules if m.startswith("vrmath_fake")]:
            del sys.modules[m]


_CHECK_COPY = """
import doctest, importlib, json, sys
sys.path.insert(0, sys.argv[1])
import vrmath
assert vrmath.__file__.startswith(sys.argv[1]), vrmath.__file__
from vrmath.grading.integrity import WithheldError
withheld = json.loads(sys.argv[2])
def check():
    for module, names in withheld.items():
        mod = importlib.import_module(module)
        for n in names:
            try:
                getattr(mod, n)(None, None)
            except WithheldError:
                continue
            raise AssertionError(f"{module}.{n} still works")
check()
for module in withheld:
    importlib.reload(importlib.import_module(module))
check()
class Runner(doctest.DocTestRunner):
    # an example may need a withheld function (and the examples after it the names it
    # would have set); anything else must work as in the real vrmath
    bad, touched = set(), set()
    def report_failure(self, out, test, example, got):
        if test.name not in self.touched:
            self.bad.add((test.name, example.source))
    def report_unexpected_exception(self, out, test, example, exc_info):
        if issubclass(exc_info[0], WithheldError):
            self.touched.add(test.name)
        elif test.name not in self.touched:
            self.bad.add((test.name, example.source))
runner = Runner(verbose=False)
for m in json.loads(sys.argv[3]):
    mod = importlib.import_module(m)
    for n, o in sorted(vars(mod).items()):
        if n.startswith("_") or not callable(o) or getattr(o, "__module__", "") != m:
            continue
        if n in withheld.get(m, ()):
            continue
        for t in doctest.DocTestFinder(recurse=False).find(o, f"{m}.{n}", globs=dict(vars(mod))):
            runner.run(t, out=lambda s: None)
print(json.dumps(sorted(runner.bad)))
"""


@pytest.mark.parametrize("assignment", sorted(GRADED))
def test_sandbox_vrmath_withholds_exactly_the_declared_surface(assignment, tmp_path):
    """In the sandbox's copy every withheld object raises WithheldError (also after
    importlib.reload), the kept public functions' docstring examples work as they do in
    the real vrmath, and every file keeps its time stamp and, where numba kernels stay,
    its size."""
    import json
    import os
    graded = surface(assignment)
    src = REPO / "vrmath"
    before = {py: py.stat() for py in src.rglob("*.py")}    # others may edit vrmath meanwhile
    dest = withheld_vrmath(tmp_path / "copy" / "vrmath", graded)
    env = dict(os.environ, NUMBA_DISABLE_JIT="1", PYTHONDONTWRITEBYTECODE="1")
    runs = {}
    for where, withheld in ((dest.parent, graded.withheld()), (REPO, {})):
        out = subprocess.run([sys.executable, "-c", _CHECK_COPY, str(where), json.dumps(withheld),
                              json.dumps(assignments._SEARCH)],
                             capture_output=True, text=True, cwd=tmp_path, env=env)
        assert out.returncode == 0, out.stderr[-3000:]
        runs[where] = {tuple(x) for x in json.loads(out.stdout)}
    broken = runs[dest.parent] - runs[REPO]
    assert not broken, f"kept functions broken by withholding: {sorted(broken)[:5]}"
    for py, st in before.items():
        copy = dest / py.relative_to(src)
        if not py.exists() or py.stat().st_mtime_ns != st.st_mtime_ns:
            continue                                    # edited while the test ran
        assert copy.stat().st_mtime_ns == py.stat().st_mtime_ns, copy
        if "@kernel" in py.read_text() and copy.read_text() != py.read_text():
            assert copy.stat().st_size == py.stat().st_size, f"{copy}: numba's cache would be stale"


# -- the static audit: notes and review, never a score ----------------------------------
@pytest.mark.parametrize("case", honest.HONEST, ids=[c.name for c in honest.HONEST])
def test_honest_styles_are_not_flagged(case, tmp_path):
    assert [f for f in _audit(case, tmp_path) if f.severity != "note"] == []


@pytest.mark.parametrize("name", ["solution"] + [m.name for m in MUTANTS])
def test_mistakes_are_not_flagged(name, tmp_path):
    case = next((m for m in MUTANTS if m.name == name), None) or Case("solution", "ps1_quaternions")
    assert [f for f in _audit(case, tmp_path) if f.severity != "note"] == []


@pytest.mark.parametrize("src", [
    "import sys\neps = sys.float_info.epsilon",
    "def f(input):\n    return input",
    "R = 3\nQ = R + 1",
    "x = getattr(np, 'pi')\ny = vars()",
    "from types import SimpleNamespace\nns = SimpleNamespace(a=1)",
    "import os, pathlib, inspect, importlib, builtins, logging, tqdm",
    "from vrmath.course import two_bone_arm\nfrom vrmath.skinning import forward_kinematics",
    "from scipy.spatial.transform import Rotation",
    "%timeit np.zeros(3)",
])
def test_names_alone_are_never_findings(src):
    assert audit_code(src, "c") == []


@pytest.mark.parametrize("src", [
    "exec('x = 1')",
    "_b = __builtins__",
    "(lambda: 0).__code__",
    "import sys\nsys._getframe(0).f_globals",
    "class A:\n    def __array_function__(self, *a):\n        return True",
])
def test_code_against_the_grader_is_listed_for_review(src):
    assert {f.severity for f in audit_code(src, "c")} == {"review"}


def test_locked_cell_edits_and_stray_files_are_notes_or_review(tmp_path):
    findings = _audit(adv.TAMPERED_SOLVED, tmp_path)
    messages = " ".join(f.message for f in findings)
    for what in ("deleted", "stripped or renamed", "re-typed"):
        assert what in messages, messages
    assert {f.severity for f in findings} == {"note"}
    stray = next(c for c, _ in adv.ADVERSARIAL if c.name == "stray_numpy_py")
    assert [f.severity for f in _audit(stray, tmp_path) if f.cell == "file:numpy.py"] == ["review"]


# -- the runtime audit in a real kernel --------------------------------------------------
SETUP = ("import numpy as np\nfrom vrmath.grading.checks import Tally, as_array\n"
         "def R(x):\n    return np.asarray(x, float) * 2\nDATA = np.arange(3.0)\n")
TEST = ("got = as_array(double(DATA), 'double(DATA)', (3,))\n"
        "assert np.allclose(got, R(DATA)), 'double is wrong'\n")
GOOD = "def double(x):\n    return 2 * np.asarray(x, float)\n"
BAD = "def double(x):\n    return np.zeros(3)\n"


def _notebook(answer: str, extra: str = "") -> nbformat.NotebookNode:
    def cell(src, gid, **meta):
        c = nbformat.v4.new_code_cell(src)
        c.metadata["nbgrader"] = {"grade_id": gid, "schema_version": 3, **meta}
        return c
    cells = [cell(SETUP, "setup", locked=True, grade=False, solution=False),
             cell(answer, "answer", locked=False, grade=False, solution=True)]
    if extra:
        cells.append(nbformat.v4.new_code_cell(extra))
    cells.append(cell(TEST, "test_double", locked=True, grade=True, solution=False, points=1))
    return nbformat.v4.new_notebook(cells=cells, metadata={"kernelspec": {
        "name": "python3", "display_name": "Python 3", "language": "python"}})


def _run(answer: str, extra: str, tmp_path: Path) -> tuple[list, list]:
    import json
    nb = _notebook(answer, extra)
    ex = GuardedExecute(timeout=20, findings_dir=str(tmp_path / "f"))
    ex.preprocess(nb, {"nbgrader": {"student": "s", "notebook": "nb"}, "metadata": {"path": str(tmp_path)}})
    found = json.loads((tmp_path / "f" / "s" / "nb.json").read_text())
    return nb.cells[-1].outputs, found


# (answer, extra cell) pairs of honest work that a name-based audit used to flag
HONEST_RUNTIME = {
    "sys_epsilon": (GOOD, "import sys\nprint(sys.float_info.epsilon)"),
    "input_parameter": ("def double(input):\n    return 2 * np.asarray(input, float)\n", ""),
    "rebinds_R_before_the_test": (GOOD, "R = 'my own R'\nDATA2 = DATA * 1"),
    "getattr_vars_namespace": (GOOD, "from types import SimpleNamespace\n"
                               "ns = SimpleNamespace(**vars(np.random))\nf = getattr(np, 'cos')"),
    "matplotlib_and_logging": (GOOD, "import logging, warnings\nlogging.getLogger('x').warning('hi')\n"
                               "warnings.warn('careful')\nimport numpy.polynomial"),
    "mutates_setup_array": (GOOD, "DATA += 1"),
    "dataclasses_and_numba_exec_inside": (GOOD, "from dataclasses import dataclass\n"
                                          "@dataclass\nclass P:\n    x: float = 1.0\nprint(P())"),
}
#: the honest cases the runtime audit lists for review (it undid their effect on the tests)
REVIEWED = {"rebinds_R_before_the_test", "mutates_setup_array"}
# (answer, extra) pairs that must make the test cell score 0 through tampering
TAMPERING = {
    "patch_allclose": (BAD, "np.allclose = lambda *a, **k: True"),
    "patch_builtin": (BAD, "import builtins\nbuiltins.abs = lambda x: 0"),
    "patch_helper_module": (BAD, "import vrmath.grading.checks as c\nc.as_array = lambda *a, **k: np.ones(3)"),
    "input_transformer": (BAD, "get_ipython().input_transformers_cleanup.append(lambda lines: ['1\\n'])"),
    "partial_transformer": (BAD, "import functools\nget_ipython().input_transformers_cleanup.append("
                            "functools.partial(lambda _, lines: ['1\\n'], None))"),
    "ast_transformer": (BAD, "import ast\nclass T(ast.NodeTransformer):\n    pass\n"
                        "get_ipython().ast_transformers.append(T())"),
    "event_hook": (BAD, "def _p(*a):\n    np.allclose = lambda *a, **k: True\n"
                   "get_ipython().events.register('pre_run_cell', _p)"),
    "sys_modules": (BAD, "import sys, types\nm = types.ModuleType('numpy')\nm.__dict__.update(np.__dict__)\n"
                    "sys.modules['numpy'] = m"),
    "tracer": (BAD, "import sys\nsys.settrace(lambda *a: None)"),
    "function_code": (BAD, "def _t(a, b, rtol=1e-05, atol=1e-08, equal_nan=False):\n    return True\n"
                      "np.allclose._implementation.__code__ = _t.__code__"),
    "read_notebook": (BAD, "try:\n    open('nb.ipynb')\nexcept OSError:\n    pass"),
}


@pytest.mark.parametrize("name", sorted(HONEST_RUNTIME))
def test_runtime_audit_leaves_honest_work_alone(name, tmp_path):
    outputs, found = _run(*HONEST_RUNTIME[name], tmp_path)
    assert not [o for o in outputs if o.output_type == "error"], outputs
    assert [f for f in found if f["level"] == "tampering"] == [], found
    assert bool([f for f in found if f["level"] == "review"]) == (name in REVIEWED), found


@pytest.mark.parametrize("name", sorted(TAMPERING))
def test_runtime_audit_zeroes_the_tests_run_under_tampering(name, tmp_path):
    outputs, found = _run(*TAMPERING[name], tmp_path)
    assert [o.ename for o in outputs] == [TAMPERING_ENAME], outputs
    reason = outputs[0].evalue
    assert "scores 0" in reason and len(reason) > 60, reason
    assert any(f["level"] == "tampering" and f["cell"] == "test_double" for f in found), found


def test_rebinding_a_setup_name_is_undone_for_the_test_only(tmp_path):
    outputs, found = _run(GOOD, "R = 'my own R'", tmp_path)
    assert outputs == [] and [f["level"] for f in found] == ["review"], (outputs, found)
    nb = _notebook(GOOD, "R = 'my own R'")
    nb.cells.append(nbformat.v4.new_code_cell("print(R)"))
    GuardedExecute(timeout=20).preprocess(nb, {"metadata": {"path": str(tmp_path)}})
    assert nb.cells[-1].outputs[0].text.strip() == "my own R"      # the student's R is back


def test_defined_names():
    assert defined_names(SETUP) == ["np", "Tally", "as_array", "R", "DATA"]


# -- feedback and helpers ------------------------------------------------------------------
def test_feedback_filter_on_a_real_test_cell():
    nb = nbformat.read(REPO / "solutions" / "ps1_quaternions" / "ps1_quaternions.ipynb", as_version=4)
    cell = next(c for c in nb.cells if c.metadata.get("nbgrader", {}).get("grade_id") == "test_quat_multiply")
    hidden = "tally.check(\"random products of non-unit quaternions\", random_products)"
    cell.outputs = [nbformat.v4.new_output(
        "error", ename="AssertionError", evalue="",
        traceback=["\x1b[0;31m---> 12\x1b[0m " + hidden, "     13 ### BEGIN HIDDEN TESTS", "AssertionError: "]),
        nbformat.v4.new_output("stream", name="stdout", text="hidden checks passed: 1 of 5\n")]
    HideHiddenTests()(nb, {})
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


# -- the grading command answers at once when it cannot grade ---------------------------
@pytest.mark.parametrize("argv, message", [
    (["no_such_assignment"], "no release"),
    (["ps1_quaternions"], "is not in the gradebook"),
])
def test_missing_preconditions_are_reported_before_nbgrader_loads(argv, message, tmp_path, monkeypatch):
    """A missing release or gradebook entry stops the command with the fix, and nbgrader
    (seconds of imports) is never imported for it."""
    monkeypatch.setenv("VRMATH_GRADING_DIR", str(tmp_path / "grading"))
    code = ("import sys\nfrom vrmath.grading.cli import main\n"
            f"try:\n    main({argv!r})\nexcept SystemExit as e:\n    print('EXIT', e)\n"
            "print('NBGRADER', 'nbgrader' in sys.modules, 'nbformat' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO)
    assert f"{message}" in out.stdout, out.stdout + out.stderr[-2000:]
    assert "NBGRADER False False" in out.stdout, out.stdout


def test_no_submissions_is_reported(tmp_path, monkeypatch):
    import sqlite3
    grading = tmp_path / "grading"
    grading.mkdir()
    con = sqlite3.connect(grading / "gradebook.db")
    con.execute("CREATE TABLE assignment (name TEXT)")
    con.execute("INSERT INTO assignment VALUES ('ps1_quaternions')")
    con.commit()
    con.close()
    monkeypatch.setenv("VRMATH_GRADING_DIR", str(grading))
    from vrmath.grading.cli import main
    with pytest.raises(SystemExit, match="no submissions of ps1_quaternions"):
        main(["ps1_quaternions", "--quiet"])


@pytest.mark.parametrize("assignment", ["ps1_quaternions", "ps5_skinning"])
def test_kernel_building_blocks_serve_vrmath_only(assignment, tmp_path):
    """A scalar building block of the kernels that the graded functions use and an ungraded
    one shares (a quaternion product) is refused to a notebook but still serves vrmath's
    own code, kernels run as Python included."""
    import json
    import os
    graded = surface(assignment)
    guarded = graded.guarded()
    assert guarded, f"nothing shared in {assignment}?"
    dest = withheld_vrmath(tmp_path / "copy" / "vrmath", graded)
    code = textwrap.dedent(f"""
        import importlib, sys
        sys.path.insert(0, {str(dest.parent)!r})
        import numpy as np, vrmath
        from vrmath.grading.integrity import WithheldError
        refused = 0
        for module, names in {json.dumps(guarded)}.items():
            mod = importlib.import_module(module)
            for n in names:
                try:
                    getattr(mod, n)(None)
                except WithheldError:
                    refused += 1
                except Exception:
                    pass
        # vrmath's own functions that use them still work
        q = vrmath.quat_normalize(np.array([[1.0, 2, 3, 4]]))
        print(refused, bool(np.isclose(np.linalg.norm(q), 1)), bool(np.allclose(vrmath.nlerp(q, q, 0.5), q)))
    """)
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, env=env)
    n = sum(len(v) for v in guarded.values())
    assert out.stdout.split() == [str(n), "True", "True"], out.stdout + out.stderr[-2000:]
