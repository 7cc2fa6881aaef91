"""The package's layers: no module imports one that imports it back, and the data and
cache folders are decided in one place (:func:`vrmath.datasets.data_root`,
:func:`vrmath.datasets.cache_dir`).

Both checks read the source with :mod:`ast`, so a lazy import inside a function counts
as an import, and a string in a docstring does not count as reading the environment.
"""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import vrmath

PACKAGE = Path(vrmath.__file__).resolve().parent

#: Course material that moved to vrmath.course but that notebooks still import from its
#: old module (ps5: ``from vrmath.skinning import two_bone_arm``; lecture 06:
#: ``skinning.candy_wrapper_table``; ps6: ``from vrmath.meshes import procedural_face``).
#: The old module looks them up in a module ``__getattr__``; that is an import of
#: vrmath.course, which is built on the old module: a cycle, kept only until the notebooks
#: import from vrmath.course.  Each entry: (old module, the names it forwards).
TRANSITIONAL = {
    "vrmath.skinning": {"candy_wrapper_table", "two_bone_arm"},
    "vrmath.meshes": {"procedural_face"},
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
    edges = _package_edges(graph)
    for old in TRANSITIONAL:            # the one allowed edge back, checked below
        edges[old].discard("vrmath.course")
    assert _cycles(edges) == []


def test_the_transitional_forwards_are_only_forwards():
    """Each old module reaches vrmath.course once, in a ``__getattr__`` that forwards the
    listed names and nothing else; and each entry is still needed (a notebook or lecture
    imports the name from the old module)."""
    graph, mods = _graph()
    repo = PACKAGE.parent
    notebooks = [p.read_text() for d in ("lectures", "exercises", "solutions")
                 for p in (repo / d).rglob("*.ipynb") if ".ipynb_checkpoints" not in p.parts]
    for old, names in TRANSITIONAL.items():
        nodes = graph[old].get("vrmath.course", [])
        assert len(nodes) == 1, f"{old} imports vrmath.course {len(nodes)} times"
        tree = ast.parse(mods[old].read_text())
        getattr_fn = next(n for n in tree.body
                          if isinstance(n, ast.FunctionDef) and n.name == "__getattr__")
        assert getattr_fn.lineno < nodes[0].lineno <= getattr_fn.end_lineno, \
            f"{old}: imports vrmath.course outside its __getattr__"
        listed = {c.value for n in ast.walk(getattr_fn) if isinstance(n, ast.Tuple | ast.Set)
                  for c in n.elts if isinstance(c, ast.Constant)}
        assert listed == names
        short = old.rsplit(".", 1)[1]
        for name in names:
            assert any(f"{short} import" in nb and name in nb or f"{short}.{name}" in nb
                       for nb in notebooks), f"{old}.{name} is no longer used: drop the forward"


@pytest.mark.parametrize("module", sorted(TRANSITIONAL))
def test_the_forwards_give_the_course_objects_in_any_import_order(module):
    names = sorted(TRANSITIONAL[module])
    code = (f"from {module} import {', '.join(names)}\n"
            "import vrmath.course as c\n"
            f"assert all(o is getattr(c, n) for o, n in zip([{', '.join(names)}], {names!r}))\n"
            f"import {module} as m\n"
            "try:\n    m.no_such_name\nexcept AttributeError:\n    pass\n"
            "else:\n    raise SystemExit('no AttributeError')\n")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=PACKAGE.parent)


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
