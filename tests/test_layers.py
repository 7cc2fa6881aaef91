"""The package's layers: no module imports one that imports it back, and the data and
cache folders are decided in one place (:func:`vrmath.datasets.data_root`,
:func:`vrmath.datasets.cache_dir`).

Both checks read the source with :mod:`ast`, so a lazy import inside a function counts
as an import, and a string in a docstring does not count as reading the environment.
"""
from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

import vrmath

PACKAGE = Path(vrmath.__file__).resolve().parent

#: Course material that lives in vrmath.course alone (the old modules kept no forwards:
#: a forward would import vrmath.course, which is built on them, back into them).
MOVED = {
    "vrmath.skinning": {"candy_wrapper_table", "two_bone_arm", "TwoBoneArm"},
    "vrmath.meshes": {"procedural_face", "two_bone_arm", "TwoBoneArm"},
    "vrmath.io": {"load_face"},
}


def _modules() -> dict[str, Path]:
    mods = {}
    for p in sorted(PACKAGE.rglob("*.py")):
        if "__pycache__" in p.parts:
            continue
        parts = ("vrmath",) + p.relative_to(PACKAGE).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        mods[".".join(parts)] = p
    return mods


def _imports(module: str, path: Path, mods: dict[str, Path]) -> dict[str, list[ast.AST]]:
    """The package modules ``module`` imports (anywhere in its source), with the nodes."""
    pkg = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    out: dict[str, list[ast.AST]] = {}
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = ".".join(pkg.split(".")[: len(pkg.split(".")) - node.level + 1])
                base += "." + node.module if node.module else ""
            else:
                base = node.module or ""
            targets = [base + "." + a.name for a in node.names] + [base]
        else:
            continue
        for t in targets:
            parts = t.split(".")
            for k in range(len(parts), 0, -1):
                cand = ".".join(parts[:k])
                if cand in mods:
                    if cand != module and not cand.startswith(module + "."):
                        out.setdefault(cand, []).append(node)
                    break
    return out


def _graph() -> tuple[dict[str, dict[str, list[ast.AST]]], dict[str, Path]]:
    mods = _modules()
    return {m: _imports(m, p, mods) for m, p in mods.items()}, mods


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Every strongly connected set of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


def _package_edges(graph) -> dict[str, set[str]]:
    # a package's __init__ re-exporting its submodules is not a layer upside down
    return {a: {b for b in bs if not a.startswith(b + ".")} for a, bs in graph.items()}


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_module_imports_one_that_imports_it_back():
    graph, _ = _graph()
    assert _cycles(_package_edges(graph)) == []


@pytest.mark.parametrize("module", sorted(MOVED))
def test_course_material_is_in_vrmath_course_only(module):
    """Neither the old module nor a notebook, lecture or test reaches it there."""
    import importlib

    import vrmath.course

    mod = importlib.import_module(module)
    for name in MOVED[module]:
        assert not hasattr(mod, name), f"{module}.{name} still exists beside vrmath.course"
        assert hasattr(vrmath.course, name) or name == "TwoBoneArm" and hasattr(
            vrmath.course, "two_bone_arm")
    repo = PACKAGE.parent
    short = module.rsplit(".", 1)[1]
    for d in ("lectures", "exercises", "solutions", "tests", "benchmarks"):
        for p in (repo / d).rglob("*"):
            if p.suffix not in (".ipynb", ".py") or ".ipynb_checkpoints" in p.parts \
                    or p.name == "test_layers.py":
                continue
            text = p.read_text()
            for name in MOVED[module]:
                assert f"{short}.{name}" not in text and not re.search(
                    rf"from {re.escape(module)} import [^\n]*\b{name}\b", text), \
                    f"{p.relative_to(repo)} takes {name} from {module}"


def _reads_env(tree: ast.AST, var: str) -> list[int]:
    """Lines that read ``os.environ[var]``, ``os.environ.get(var)``, ``os.getenv(var)`` or
    test ``var in os.environ`` (setting it for a child process is not reading it)."""
    lines = []
    for n in ast.walk(tree):
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute) and n.func.attr in (
                "get", "getenv") and n.args and isinstance(n.args[0], ast.Constant) \
                and n.args[0].value == var:
            lines.append(n.lineno)
        elif isinstance(n, ast.Subscript) and isinstance(n.ctx, ast.Load) and isinstance(
                n.slice, ast.Constant) and n.slice.value == var:
            lines.append(n.lineno)
        elif isinstance(n, ast.Compare) and isinstance(n.left, ast.Constant) and \
                n.left.value == var and any(isinstance(o, ast.In | ast.NotIn) for o in n.ops):
            lines.append(n.lineno)
    return lines


def test_reads_env_sees_every_form_of_reading():
    src = ('import os\na = os.environ.get("X")\nb = os.getenv("X")\nc = os.environ["X"]\n'
           'd = "X" in os.environ\nos.environ["X"] = "set, not read"\ne = os.environ.get("Y")\n')
    assert _reads_env(ast.parse(src), "X") == [2, 3, 4, 5]


@pytest.mark.parametrize("var", ["VRMATH_DATA", "VRMATH_CACHE_DIR", "VRMATH_CACHE"])
def test_only_datasets_reads_the_data_and_cache_variables(var):
    readers = {m: _reads_env(ast.parse(p.read_text()), var) for m, p in _modules().items()}
    readers = {m: ln for m, ln in readers.items() if ln}
    want = {} if var == "VRMATH_CACHE" else {"vrmath.datasets": readers.get("vrmath.datasets")}
    assert readers == want and (var == "VRMATH_CACHE" or len(readers["vrmath.datasets"]) == 1)


def test_only_datasets_builds_the_shared_data_fallback():
    """The fallback ``shared/data`` beside the checkout is spelt in one module."""
    spelt = []
    for m, p in _modules().items():
        tree = ast.parse(p.read_text())
        docs = {id(n.body[0].value) for n in ast.walk(tree)
                if isinstance(n, ast.Module | ast.FunctionDef | ast.ClassDef | ast.AsyncFunctionDef)
                and n.body and isinstance(n.body[0], ast.Expr)
                and isinstance(n.body[0].value, ast.Constant)}
        for n in ast.walk(tree):
            if isinstance(n, ast.Constant) and isinstance(n.value, str) and id(n) not in docs \
                    and (n.value == "shared" or "shared/data" in n.value):
                spelt.append(m)
    assert spelt == ["vrmath.datasets"]


# --------------------------------------------------------------------------------------
# argument checking lives in vrmath._validate (issue 12 §2)
# --------------------------------------------------------------------------------------
#: Modules that compare *files* with each other (an ICT target's OBJ against the neutral's:
#: vertices and triangles in one message), not the arguments of a function.
FILE_CHECKERS = {"vrmath.io"}

#: Words of the weights rules' messages (check_weights, check_index_range).
WEIGHT_RULE_WORDS = ("sum to 1", "must be non-negative", "index out of range", "all weights zero")


def _raises_value_or_type_error(body: list[ast.stmt]) -> bool:
    for st in body:
        for n in ast.walk(st):
            if isinstance(n, ast.Raise) and n.exc is not None:
                f = n.exc.func if isinstance(n.exc, ast.Call) else n.exc
                if isinstance(f, ast.Name) and f.id in ("ValueError", "TypeError"):
                    return True
    return False


def _calls_validate(body: list[ast.stmt], helpers: set[str]) -> bool:
    """The branch hands the explanation to a _validate helper (a failed kernel status or
    result check, paid for only when something is wrong): the rule is not written here."""
    return any(isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id in helpers
               for st in body for n in ast.walk(st))


def _rule_kinds(test: ast.expr) -> set[str]:
    """Which hand-written rules an ``if`` condition spells: an exact rank (``x.ndim``
    compared), an exact shape or size (``x.shape`` / ``x.shape[i]`` tested for equality
    or membership; ``n <= x.shape[0]`` bounds another argument), finiteness."""
    kinds = set()
    for n in ast.walk(test):
        if isinstance(n, ast.Compare):
            sides = [n.left, *n.comparators]
            for s in sides:
                base = s.value if isinstance(s, ast.Subscript) else s
                if isinstance(base, ast.Attribute) and base.attr == "ndim" or (
                        isinstance(s, ast.Call) and getattr(s.func, "attr", None) == "ndim"):
                    kinds.add("exact rank")
                if isinstance(base, ast.Attribute) and base.attr == "shape" and any(
                        isinstance(o, ast.Eq | ast.NotEq | ast.In | ast.NotIn) for o in n.ops):
                    kinds.add("exact shape")
        if isinstance(n, ast.Call) and getattr(n.func, "attr", getattr(n.func, "id", None)) \
                == "isfinite":
            kinds.add("finiteness")
    return kinds


def hand_written_checks(source: str) -> list[tuple[int, str]]:
    """(line, rule) of every argument rule that ``source`` writes itself instead of calling
    vrmath._validate: an ``if`` on rank, shape or finiteness that raises ValueError or
    TypeError, and any raise worded like a weights rule."""
    tree = ast.parse(source)
    import vrmath._validate as V

    helpers = {k for k, v in vars(V).items() if callable(v) and not k.startswith("_")}
    found = []
    for n in ast.walk(tree):
        if isinstance(n, ast.If) and _raises_value_or_type_error(n.body) \
                and not _calls_validate(n.body, helpers):
            found += [(n.lineno, k) for k in sorted(_rule_kinds(n.test))]
        if isinstance(n, ast.Raise):
            words = [c.value for c in ast.walk(n) if isinstance(c, ast.Constant)
                     and isinstance(c.value, str)]
            if any(w in text for text in words for w in WEIGHT_RULE_WORDS):
                found.append((n.lineno, "weights rule"))
    return sorted(set(found))


def test_hand_written_checks_are_found():
    """The finder sees each kind of copy that _validate replaced (from the old code)."""
    old = '''
def _rest(P):
    if P.ndim != 2:
        raise ValueError(f"vertices must have shape (V, 3), got shape {P.shape}")
def _q0(q):
    if q.shape != (4,):
        raise ValueError("q0 must have shape (4,)")
def _imu(g, a):
    if g.shape[0] != a.shape[0]:
        raise ValueError("gyro and accel must have the same number of samples")
def _weights(w, tol):
    if np.any(np.abs(w.sum(axis=1) - 1) > tol):
        raise ValueError(f"the weights of each vertex must sum to 1 (within {tol:g})")
def _time(t):
    if not np.isfinite(t):
        raise ValueError(f"time must be finite, got {t!r}")
def fine(n, g, status, out):
    if not 1 <= n <= g.shape[0]:
        raise ValueError("n is out of range")     # bounds n, no rule on g's shape
    if g.ndim == 2:
        g = g[0]                                   # no raise: not a check
    if status:
        check_finite(out, "out")                   # explained by _validate
        raise ValueError("result is not finite")
'''
    assert [k for _, k in hand_written_checks(old)] == [
        "exact rank", "exact shape", "exact shape", "weights rule", "finiteness"]


def test_argument_rules_live_in_validate():
    """No module but vrmath._validate writes its own rank, shape, finiteness or weights
    rule: it calls the helper (one message format, one place to fix)."""
    found = {}
    for m, p in _modules().items():
        if m == "vrmath._validate" or m in FILE_CHECKERS:
            continue
        hits = hand_written_checks(p.read_text())
        if hits:
            found[m] = hits
    assert found == {}, f"checks written outside vrmath._validate: {found}"
