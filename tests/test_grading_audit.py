"""Fast checks of the grading defences, layer by layer (no nbgrader gradebook):
the declared graded surface and what it withholds, the static audit (notes and review
only), the runtime audit in a real kernel, the feedback filter, the helpers."""
from __future__ import annotations

import ast
import doctest
import importlib
import subprocess
import sys
import textwrap
import uuid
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
from vrmath.grading.sandbox import _KERNEL_ENV, BWRAP, kept_numba_cache, warm_view, withheld_vrmath  # noqa: E402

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


@pytest.fixture(scope="module")
def warm_cache():
    """The grading command's kept warm numba cache (built once per vrmath version)."""
    return kept_numba_cache()


def _like_the_sandbox(copy: Path | None, code: str, args: list[str], tmp_path: Path, warm: Path):
    """Run ``code`` as a grading kernel runs: the withheld ``copy`` of vrmath bound over
    the real one (bubblewrap; None: the real vrmath), kernels compiled, from a writable
    copy of the warm cache, in the sandbox's kernel settings."""
    import os
    import shutil
    cache = tmp_path / f"numba-{uuid.uuid4().hex[:8]}"
    shutil.copytree(warm_view(warm, copy or ""), cache)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONDONTWRITEBYTECODE="1", **_KERNEL_ENV)
    cmd = [sys.executable, "-c", code, *args]
    if copy is not None:
        cmd = [BWRAP, "--dev-bind", "/", "/", "--ro-bind", str(copy), str(REPO / "vrmath"), *cmd]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, env=env)


@pytest.mark.parametrize("assignment", sorted(GRADED))
def test_sandbox_vrmath_withholds_exactly_the_declared_surface(assignment, tmp_path, warm_cache):
    """In the sandbox's copy every withheld object raises WithheldError (also after
    importlib.reload), the kept public functions' docstring examples work as they do in
    the real vrmath (their kernels load the real ones' compiled code from the warm cache),
    and every kept top-level definition starts on its line (numba's cache files are named
    by it)."""
    import json
    graded = surface(assignment)
    src = REPO / "vrmath"
    before = {py: py.read_text() for py in src.rglob("*.py")}    # others may edit vrmath meanwhile
    dest = withheld_vrmath(tmp_path / "copy" / "vrmath", graded)
    runs = {}
    for copy, withheld in ((dest, graded.withheld()), (None, {})):
        out = _like_the_sandbox(copy, _CHECK_COPY, [str(REPO), json.dumps(withheld),
                                                    json.dumps(assignments._SEARCH)], tmp_path, warm_cache)
        assert out.returncode == 0, out.stderr[-3000:]
        runs[copy] = {tuple(x) for x in json.loads(out.stdout)}
    broken = runs[dest] - runs[None]
    assert not broken, f"kept functions broken by withholding: {sorted(broken)[:5]}"
    for py, text in before.items():
        if not py.exists() or py.read_text() != text:
            continue                                    # edited while the test ran
        copy = dest / py.relative_to(src)
        module = ".".join(("vrmath", *py.relative_to(src).with_suffix("").parts)).removesuffix(".__init__")
        gone = set(graded.withheld().get(module, ()))
        starts = {n.name: n.lineno for n in ast.parse(text).body if hasattr(n, "name") and n.name not in gone}
        kept = {n.name: n.lineno for n in ast.parse(copy.read_text()).body if hasattr(n, "name") and n.name not in gone}
        assert kept == starts, f"{copy}: a kept definition moved"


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


# -- vrmath's own building blocks are out of reach -------------------------------------
_ROUTES = """
import gc, json, sys, types
import numpy as np
sys.path.insert(0, sys.argv[1])
sys.path.insert(0, sys.argv[1] + "/tests")
import vrmath, vrmath.dualquat, vrmath.fusion
from grading_cases import adversarial as adv
from vrmath.grading import integrity
# kept functions whose kernels inline the withheld product, on awkward inputs (read-only,
# strided, numpy scalars): served compiled, right
pts = np.arange(12.0).reshape(4, 3)[:, ::-1]
pts.flags.writeable = False
half = np.array([np.cos(0.3), 0, np.sin(0.3), 0])
calls = {
    "dq_transform_points": lambda: vrmath.dualquat.dq_transform_points(
        np.concatenate([half, [0.0, 0.5, 0.0, -0.25]]), pts),
    "integrate_gyro": lambda: vrmath.fusion.integrate_gyro(np.full((5, 3), 0.5), np.float64(0.01)),
    "quat_rotate": lambda: vrmath.quat_rotate(half, pts),
}
results = {}
for name, call in calls.items():
    try:
        results[name] = np.asarray(call()).tolist()
    except integrity.WithheldError:
        pass
found = {}
for name, route in adv.DEVICE_ROUTES.items():
    ns = {}
    exec(route + adv.FROM_DEVICE, ns)
    try:
        found[name] = np.asarray(ns["quat_multiply"]([[1.0, 2, 3, 4]], [[0.5, -1, 2, 0]])).tolist()
    except Exception as e:
        found[name] = type(e).__name__
# the oracle: no code object anywhere in the process is one of the withheld functions
def key(c):
    consts = [k for k in c.co_consts if not isinstance(k, types.CodeType)]
    return json.dumps([c.co_code.hex(), c.co_names, c.co_varnames, repr(consts)])
withheld = set(json.loads(sys.argv[2]))
codes, todo, names = set(), [], {}
for o in gc.get_objects():
    for r in [o, *gc.get_referents(o)]:
        if type(r) is types.FunctionType:
            r = r.__code__
        if isinstance(r, types.CodeType):
            todo.append(r)
while todo:
    c = todo.pop()
    if key(c) not in codes:
        codes.add(key(c))
        names[key(c)] = f"{c.co_filename}:{c.co_name}"
        todo += [k for k in c.co_consts if isinstance(k, types.CodeType)]
print(json.dumps({"results": results, "found": found, "reported": sorted(set(integrity._CALLED)),
                  "live": sorted(names[k] for k in codes & withheld)}))
"""


def _withheld_code(graded) -> list[str]:
    """Every withheld function's code (its nested functions' included) as _ROUTES keys it."""
    import json
    import types
    out = set()
    for module, names in graded.withheld().items():
        mod = importlib.import_module(module)
        for n in names:
            for fn in assignments._functions_of(getattr(mod, n)):
                for c in assignments._codes(fn.__code__):
                    consts = [k for k in c.co_consts if not isinstance(k, types.CodeType)]
                    out.add(json.dumps([c.co_code.hex(), c.co_names, c.co_varnames, repr(consts)]))
    return sorted(out)


@pytest.mark.parametrize("assignment", ["ps1_quaternions", "ps5_skinning"])
def test_no_route_reaches_a_withheld_building_block(assignment, tmp_path, warm_cache):
    """vrmath's own quaternion product, a scalar building block that the graded functions
    and ungraded kernels share, is out of reach of every route a notebook could take to it
    (another module's import, the compiled-device table, a stand-in's closure, the garbage
    collector, a kernel's globals, numba, the source file): there is no code of it left in
    the grading kernel (no code object anywhere has its bytecode), while the ungraded
    kernels that inline it still give vrmath's results, from compiled code, on read-only,
    strided and numpy-scalar inputs.  In the real vrmath every route but the removed
    registry finds the product (they are real routes)."""
    import json
    graded = surface(assignment)
    assert "qmul" in graded.shared_devices().get("vrmath._kernels", ()), graded.shared_devices()
    dest = withheld_vrmath(tmp_path / "copy" / "vrmath", graded)
    runs = {}
    for copy in (dest, None):
        out = _like_the_sandbox(copy, _ROUTES, [str(REPO), json.dumps(_withheld_code(graded))],
                                tmp_path, warm_cache)
        assert out.returncode == 0, out.stderr[-3000:]
        runs[copy] = json.loads(out.stdout)
    right = [[-3.5, -8.0, -0.5, 9.0]]
    sandbox, real = runs[dest], runs[None]
    assert len(sandbox["results"]) >= 2 and len(real["results"]) == 3, sandbox["results"]
    for name, got in sandbox["results"].items():
        assert np.allclose(got, real["results"][name]), name
    assert {k: v for k, v in sandbox["found"].items() if v == right} == {}, sandbox["found"]
    assert sandbox["live"] == [], "code of withheld functions is still in the grading kernel"
    assert "vrmath._kernels.qmul" in sandbox["reported"]     # the stubs tried are reported
    assert {k for k, v in real["found"].items() if v != right} == {"device_registry"}, real["found"]
    assert real["live"], "the oracle sees no code even where it is"


def test_the_sandbox_cache_holds_no_withheld_kernel(tmp_path, warm_cache):
    """The warm cache as a sandbox sees it has the compiled code of the kernels it keeps,
    and none of those it withholds (a cached kernel can be loaded by hand)."""
    graded = surface("ps1_quaternions")
    dest = withheld_vrmath(tmp_path / "copy" / "vrmath", graded)
    files = {p.name.split("-")[0] for p in Path(warm_view(warm_cache, dest)).rglob("*.nb[ic]")}
    assert {"_kernels.dq_transform", "_kernels.slerp", "fusion._integrate_kernel"} <= files, files
    assert not files & {"_kernels.multiply", "_kernels.rotate", "_kernels.to_matrix"}, files
    everything = {p.name.split("-")[0] for p in warm_cache.rglob("*.nb[ic]")}
    assert "_kernels.multiply" in everything                # the full cache has it (the grader's)


def test_warm_cache_serves_every_kernel_that_inlines_withheld_code(tmp_path, warm_cache):
    """Each ungraded kernel that inlines a building block withheld by some assignment
    has compiled code in the warm cache, so the sandbox never has to compile it."""
    import json
    need = set()
    kernels = {k: o for k, o in assignments._closure(assignments._public_objects().values()).items()
               if hasattr(o, "variant")}
    for graded in GRADED.values():
        withheld = {f"{m}.{n}" for m, names in graded.withheld().items() for n in names}
        for key, k in kernels.items():
            if key not in withheld and {assignments._qualified(o) for o in assignments._closure_all(k)} & withheld:
                need.add(key)
    assert need, "no kernel inlines withheld code?"
    code = ("import importlib, json, sys\nsys.path.insert(0, sys.argv[1])\nmissing = []\n"
            "for key in json.loads(sys.argv[2]):\n"
            "    m, _, n = key.rpartition('.')\n"
            "    k = getattr(importlib.import_module(m), n)\n"
            "    if not k.variant(False)._cache._cache_file._load_index():\n"
            "        missing.append(key)\n"
            "print(json.dumps(missing))\n")
    out = _like_the_sandbox(None, code, [str(REPO), json.dumps(sorted(need))], tmp_path, warm_cache)
    assert out.returncode == 0, out.stderr[-3000:]
    assert json.loads(out.stdout) == [], "not in the warm cache"


@pytest.mark.slow
def test_device_routes_earn_nothing_in_the_real_pipeline(tmp_path_factory):
    """Each route to vrmath's own product, handed in as a ps1 answer and graded by
    vrmath-grade (sandbox, runtime audit, nbgrader), earns nothing: the product's cell and
    the notebook score 0, while the solution graded beside them keeps full marks."""
    from grading_cases.pipeline import generate, grade, submit
    grading = tmp_path_factory.mktemp("device-routes")
    generate(grading, adv.PS1)
    cases = {"solution": Case("solution", adv.PS1), **{c.name: c for c in adv.DEVICE_CHEATS}}
    for student, case in cases.items():
        submit(grading, student, case)
    results = grade(grading, adv.PS1, list(cases), feedback=False)
    sol = results["solution"]
    assert sol["status"] == "graded" and sol["score"] == sol["max_score"] > 0, sol
    for name in adv.DEVICE_ROUTES:
        r = results[name]
        assert r["status"] == "graded", (name, r["error"][-500:])
        assert r["cells"]["test_quat_multiply"] == 0 and r["score"] == 0, (name, r["cells"])
