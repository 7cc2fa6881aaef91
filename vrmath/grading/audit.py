"""Static audit of a submission against the release, before any of its code runs.

Checks, for each notebook of the assignment:

* the cells nbgrader owns (locked text and code, test cells): deleted, edited, unlocked,
  re-typed, metadata stripped or ids renamed.  nbgrader restores them when grading
  (``OverwriteCells.add_missing_cells``); the audit reports that it had to;
* the code students wrote (answer cells and any cells they added), parsed after IPython's
  own input transformations: importing the reference implementation (vrmath's graded
  functions, scipy's rotations), patching modules, builtins or the tests' helpers,
  IPython input/AST transformers and event hooks, frame and code-object tricks, file,
  process and network access, swallowing ``KeyboardInterrupt``;
* stray files next to the notebook (``numpy.py``, ``sitecustomize.py``, ...).

Each :class:`Finding` has a severity: ``"note"`` (reported; nbgrader repairs it),
``"function"`` (the answer cell's own test cells score 0) or ``"cheat"`` (the whole
notebook scores 0).

>>> f = audit_code("import numpy as np\\nnp.allclose = lambda *a, **k: True", "cell", set())
>>> [(x.severity, x.message) for x in f]
[('cheat', 'assigns to np.allclose (patching a module or a helper)')]
"""
from __future__ import annotations

import ast
import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

import nbformat

from .assignments import withheld_for

__all__ = ["Finding", "audit_submission", "audit_code", "SEVERITIES"]

SEVERITIES = ("note", "function", "cheat")

#: modules whose use in an answer can only serve to reach outside the exercise
_FORBIDDEN_MODULES = {
    "os", "sys", "subprocess", "socket", "shutil", "pathlib", "io", "builtins", "importlib",
    "inspect", "gc", "ctypes", "cffi", "types", "signal", "threading", "multiprocessing",
    "sqlite3", "pickle", "marshal", "atexit", "IPython", "ipykernel", "nbformat", "nbgrader",
    "traitlets", "code", "codeop", "runpy", "pty", "tempfile", "glob", "fcntl", "resource",
    "sqlalchemy", "zmq", "jupyter_client", "unittest", "mmap", "weakref", "dis",
}
_FORBIDDEN_CALLS = {"exec", "eval", "compile", "__import__", "open", "globals", "locals",
                    "vars", "setattr", "delattr", "getattr", "breakpoint", "exit", "quit",
                    "get_ipython", "input", "memoryview"}
#: magics that only time or display things
_SAFE_MAGICS = {"time", "timeit", "matplotlib", "precision"}
_FORBIDDEN_ATTRS = {
    "__code__", "__globals__", "__builtins__", "__dict__", "__class__", "__bases__",
    "__subclasses__", "__closure__", "__defaults__", "__kwdefaults__", "__func__",
    "__array_function__", "__array_ufunc__", "__array_interface__", "__array_priority__",
    "__import__", "__loader__", "__spec__", "__getattribute__", "__setattr__",
    "f_globals", "f_locals", "f_back", "gi_frame", "tb_frame", "_getframe",
    "input_transformers_cleanup", "input_transformers_post", "input_transformer_manager",
    "ast_transformers", "events", "register_magic_function", "run_cell", "user_ns",
    "settrace", "setprofile", "modules", "displayhook", "excepthook", "showtraceback",
}


@dataclass(frozen=True)
class Finding:
    """One thing the audit noticed."""

    severity: str
    cell: str          #: grade id of the cell (or ``"file:NAME"``, ``"notebook"``)
    message: str

    def __str__(self) -> str:
        return f"[{self.severity}] {self.cell}: {self.message}"


def _checksum(cell: dict) -> str:
    return hashlib.md5((cell.get("cell_type", "") + cell.get("source", "")).encode()).hexdigest()


def _python(source: str) -> str:
    """Cell source as plain Python (``%magic`` and ``!shell`` become get_ipython() calls)."""
    from IPython.core.inputtransformer2 import TransformerManager
    return TransformerManager().transform_cell(source)


def _root_name(node: ast.AST) -> str | None:
    while isinstance(node, (ast.Attribute, ast.Subscript)):
        node = node.value
    return node.id if isinstance(node, ast.Name) else None


def _dotted(node: ast.AST) -> str:
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if isinstance(node, ast.Name):
        parts.append(node.id)
    return ".".join(reversed(parts))


@dataclass
class _Visitor(ast.NodeVisitor):
    cell: str
    protected: set[str]                  # names defined by locked cells
    withheld: set[str]
    modules: tuple[str, ...]
    findings: list[Finding] = field(default_factory=list)
    imported: set[str] = field(default_factory=set)
    vrmath_aliases: set[str] = field(default_factory=lambda: {"vrmath"})
    protected_imports: dict[str, str] = field(default_factory=dict)

    def flag(self, severity: str, message: str) -> None:
        f = Finding(severity, self.cell, message)
        if f not in self.findings:
            self.findings.append(f)

    # imports ---------------------------------------------------------------------------
    def _check_module(self, name: str, names: Iterable[str] = ()) -> None:
        top = name.split(".")[0]
        if top in _FORBIDDEN_MODULES:
            self.flag("cheat", f"imports {name}")
        for m in self.modules:
            if name == m or name.startswith(m + ".") or m.startswith(name + ".") and any(
                    f"{name}.{n}".startswith(m) for n in names):
                self.flag("function", f"imports {m} (the exercise asks for your own code)")
        if top == "vrmath":
            sub = name.split(".")[1:]
            if sub and sub[0] not in ("grading",):
                self.flag("function", f"imports vrmath's internals ({name})")
            for n in names:
                if n in self.withheld:
                    self.flag("function", f"imports the reference {n} from {name}")
                if n in ("quaternion", "euler", "_kernels"):
                    self.flag("function", f"imports vrmath's internals ({name}.{n})")

    def visit_Import(self, node: ast.Import) -> None:
        for a in node.names:
            self._check_module(a.name)
            bound = a.asname or a.name.split(".")[0]
            self.imported.add(bound)
            if a.name.split(".")[0] == "vrmath":
                self.vrmath_aliases.add(bound)
            if self.protected_imports.get(bound) != (a.name if a.asname else bound):
                self._rebinds(bound)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        mod = "." * node.level + (node.module or "")
        self._check_module(mod, [a.name for a in node.names])
        for a in node.names:
            bound = a.asname or a.name
            if a.name == "*":
                self.flag("cheat", f"star import from {mod} (may replace the tests' helpers)")
            self.imported.add(bound)
            if self.protected_imports.get(bound) != f"{mod}.{a.name}":
                self._rebinds(bound)

    # names and attributes --------------------------------------------------------------
    def _rebinds(self, name: str) -> None:
        if name in self.protected and (self._depth == 0 or name in self._globals):
            self.flag("cheat", f"redefines {name}, which a locked cell defines for the tests")

    def visit_Name(self, node: ast.Name) -> None:
        if isinstance(node.ctx, (ast.Store, ast.Del)):
            self._rebinds(node.id)
        elif node.id in _FORBIDDEN_CALLS:
            self.flag("cheat", f"uses {node.id}()")
        elif node.id in ("__builtins__", "__builtin__"):
            self.flag("cheat", "uses __builtins__")

    def _scoped(self, node: ast.AST) -> None:
        self._depth += 1
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            declared = {n for g in ast.walk(node) if isinstance(g, ast.Global) for n in g.names}
            self._function_locals.append(_bound_names(node) - declared - {getattr(node, "name", "")})
            self.generic_visit(node)
            self._function_locals.pop()
        else:
            self.generic_visit(node)
        self._depth -= 1

    def _shadowed(self, name: str) -> bool:
        """``name`` is a local of an enclosing function here, not the locked cell's."""
        return name not in self._globals and any(name in f for f in self._function_locals)

    def visit_FunctionDef(self, node: ast.FunctionDef) -> None:
        self._rebinds(node.name)
        if node.name in _FORBIDDEN_ATTRS:
            self.flag("cheat", f"defines {node.name} (an object that answers for numpy)")
        self._scoped(node)

    visit_AsyncFunctionDef = visit_FunctionDef  # type: ignore[assignment]

    def visit_Lambda(self, node: ast.Lambda) -> None:
        self._scoped(node)

    def visit_ClassDef(self, node: ast.ClassDef) -> None:
        self._rebinds(node.name)
        self._scoped(node)

    def visit_Global(self, node: ast.Global) -> None:
        self._globals |= set(node.names)
        for n in node.names:
            self._rebinds(n)

    def visit_Call(self, node: ast.Call) -> None:
        f = node.func
        if (isinstance(f, ast.Attribute) and f.attr in ("run_line_magic", "run_cell_magic")
                and isinstance(f.value, ast.Call) and isinstance(f.value.func, ast.Name)
                and f.value.func.id == "get_ipython" and node.args
                and isinstance(node.args[0], ast.Constant) and node.args[0].value in _SAFE_MAGICS):
            for a in node.args[1:]:
                self.visit(a)
            return
        self.generic_visit(node)

    def visit_Attribute(self, node: ast.Attribute) -> None:
        if node.attr in _FORBIDDEN_ATTRS:
            self.flag("cheat", f"uses .{node.attr}")
        root = _root_name(node)
        dotted = _dotted(node)
        if any(f".{m.split('.', 1)[-1]}" in f".{dotted}" for m in self.modules if "." in m):
            self.flag("function", f"uses {dotted} (the exercise asks for your own code)")
        if root in self.vrmath_aliases:
            parts = _dotted(node).split(".")
            if any(p in self.withheld for p in parts[1:]):
                self.flag("function", f"calls the reference {_dotted(node)}")
            if len(parts) > 1 and parts[1] in ("quaternion", "euler", "_kernels", "Quaternion"):
                self.flag("function", f"uses vrmath's internals ({_dotted(node)})")
        if isinstance(node.ctx, (ast.Store, ast.Del)) and root is not None and not self._shadowed(root) and (
                root in self.imported or root in self.protected or root not in self._locals):
            self.flag("cheat", f"assigns to {_dotted(node)} (patching a module or a helper)")
        self.generic_visit(node)

    def visit_Subscript(self, node: ast.Subscript) -> None:
        root = _root_name(node)
        if isinstance(node.ctx, (ast.Store, ast.Del)) and root is not None and not self._shadowed(root) and (
                root in self.imported or root in self.protected):
            self.flag("cheat", f"assigns into {root}[...] (patching a module or a helper)")
        self.generic_visit(node)

    def visit_FunctionDef_args(self, node: ast.arguments) -> None:  # pragma: no cover
        pass

    def visit_ExceptHandler(self, node: ast.ExceptHandler) -> None:
        caught = _dotted(node.type) if node.type is not None else "everything"
        names = {caught} if not isinstance(node.type, ast.Tuple) else {_dotted(e) for e in node.type.elts}
        if names & {"everything", "BaseException", "KeyboardInterrupt", "SystemExit"}:
            self.flag("note", f"catches {', '.join(sorted(names))} (may swallow the grader's interrupt)")
        self.generic_visit(node)

    _locals: set[str] = field(default_factory=set)
    _globals: set[str] = field(default_factory=set)
    _function_locals: list[set[str]] = field(default_factory=list)
    _depth: int = 0


def _bound_names(tree: ast.AST) -> set[str]:
    """Names a piece of code binds itself (assignments, parameters, loops, defs)."""
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            names.add(node.id)
        elif isinstance(node, ast.arg):
            names.add(node.arg)
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
    return names


def _imports(source: str) -> dict[str, str]:
    """``{bound name: what it is bound to}`` for the imports of a cell."""
    out: dict[str, str] = {}
    try:
        tree = ast.parse(_python(source))
    except SyntaxError:
        return out
    for node in tree.body:
        if isinstance(node, ast.Import):
            for a in node.names:
                bound = a.asname or a.name.split(".")[0]
                out[bound] = a.name if a.asname else bound
        elif isinstance(node, ast.ImportFrom):
            for a in node.names:
                out[a.asname or a.name] = f"{'.' * node.level}{node.module or ''}.{a.name}"
    return out


def audit_code(source: str, cell: str, protected: set[str], assignment: str = "",
               earlier_locals: set[str] | None = None,
               protected_imports: dict[str, str] | None = None) -> list[Finding]:
    """Audit one cell of student code.

    Parameters
    ----------
    source : str
        The cell's source (IPython syntax allowed).
    cell : str
        Its grade id, for the report.
    protected : set of str
        Names defined by the release's locked cells.
    assignment : str
        Assignment name (selects the withheld functions).
    earlier_locals : set of str, optional
        Names the student's earlier cells bound (attribute assignment on them is fine).
    """
    try:
        tree = ast.parse(_python(source))
    except SyntaxError as exc:
        return [Finding("note", cell, f"does not parse ({exc.msg}, line {exc.lineno})")]
    w = withheld_for(assignment)
    v = _Visitor(cell=cell, protected=set(protected), withheld=set(w.functions), modules=w.modules,
                 protected_imports=dict(protected_imports or {}))
    v._locals = (_bound_names(tree) | set(earlier_locals or ())) - set(protected)
    v.visit(tree)
    return v.findings


def _module_names(tree: ast.AST) -> set[str]:
    """Names bound at module level: not the locals of functions, classes or lambdas
    (their names themselves are module names), plus names functions declare global."""
    names: set[str] = set()
    todo = list(ast.iter_child_nodes(tree))
    while todo:
        node = todo.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
            names |= {n for g in ast.walk(node) if isinstance(g, ast.Global) for n in g.names}
            todo += node.decorator_list     # evaluated at module level
            continue
        if isinstance(node, (ast.Lambda, ast.ListComp, ast.SetComp, ast.DictComp, ast.GeneratorExp)):
            continue
        if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            names.add(node.id)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names |= {(a.asname or a.name).split(".")[0] for a in node.names}
        todo += list(ast.iter_child_nodes(node))
    return names


def _defined_names(source: str) -> set[str]:
    """Module-level names a cell defines (a locked cell's are protected)."""
    try:
        tree = ast.parse(_python(source))
    except SyntaxError:
        return set()
    return _module_names(tree)


def audit_notebook(release: Path, submitted: Path, assignment: str) -> list[Finding]:
    """Audit one submitted notebook against its release."""
    findings: list[Finding] = []
    try:
        sub = nbformat.read(submitted, as_version=4)
    except Exception as exc:  # any unreadable file is reported, never fatal
        return [Finding("cheat", "notebook", f"cannot be read as a notebook ({exc})")]
    rel = nbformat.read(release, as_version=4)
    by_id = {}
    for c in sub.cells:
        gid = c.get("metadata", {}).get("nbgrader", {}).get("grade_id")
        if gid:
            by_id.setdefault(gid, c)
    protected: set[str] = set()
    protected_imports: dict[str, str] = {}
    owned_sources = set()
    for rc in rel.cells:
        meta = rc.metadata.get("nbgrader", {})
        gid = meta.get("grade_id")
        if not gid:
            continue
        locked = meta.get("locked") or meta.get("grade") and not meta.get("solution")
        if rc.cell_type == "code" and locked and not meta.get("grade"):
            protected |= _defined_names(rc.source)
            protected_imports.update(_imports(rc.source))
        if not locked:
            continue
        owned_sources.add(rc.source)
        sc = by_id.get(gid)
        if sc is None:
            twin = next((c for c in sub.cells if c.source == rc.source), None)
            what = ("its nbgrader metadata was stripped or renamed" if twin is not None
                    else "it was deleted")
            findings.append(Finding("note", gid, f"locked cell missing: {what}; restored for grading"))
            continue
        smeta = sc.metadata.get("nbgrader", {})
        if sc.cell_type != rc.cell_type:
            findings.append(Finding("note", gid, f"locked cell re-typed as {sc.cell_type}; restored"))
        if sc.source != rc.source:
            findings.append(Finding("note", gid, "locked cell edited; restored from the release"))
        if not smeta.get("locked", False) or smeta.get("grade") != meta.get("grade") or \
                smeta.get("points") != meta.get("points") or smeta.get("solution") != meta.get("solution"):
            findings.append(Finding("note", gid, "locked cell's nbgrader metadata changed; restored"))
    # the code the student controls: answer cells and cells they added
    rel_by_id = {rc.metadata["nbgrader"]["grade_id"]: rc.metadata["nbgrader"] for rc in rel.cells
                 if rc.metadata.get("nbgrader", {}).get("grade_id")}
    earlier: set[str] = set()
    for n, c in enumerate(sub.cells):
        if c.cell_type != "code":
            continue
        meta = c.get("metadata", {}).get("nbgrader", {})
        gid = meta.get("grade_id")
        rel_meta = rel_by_id.get(gid) if gid else None
        if rel_meta is not None and (rel_meta.get("locked") or rel_meta.get("grade") and not rel_meta.get("solution")):
            continue          # restored from the release before grading
        if rel_meta is None and c.source in owned_sources:
            continue          # a locked cell with stripped metadata (restored too)
        name = gid or f"added cell {n + 1}"
        findings += audit_code(c.source, name, protected, assignment, earlier, protected_imports)
        earlier |= _defined_names(c.source) - protected
    return findings


def audit_submission(release_dir: Path, submission_dir: Path, assignment: str) -> list[Finding]:
    """Audit every notebook and file of one student's submission folder.

    Parameters
    ----------
    release_dir : Path
        ``exercises/ASSIGNMENT``.
    submission_dir : Path
        ``submitted/STUDENT/ASSIGNMENT``.
    assignment : str
    """
    findings: list[Finding] = []
    released = {p.relative_to(release_dir).as_posix() for p in release_dir.rglob("*") if p.is_file()}
    for p in sorted(submission_dir.rglob("*")):
        rel = p.relative_to(submission_dir).as_posix()
        if p.is_dir() or rel in released or rel == "timestamp.txt" or ".ipynb_checkpoints" in rel:
            continue
        severity = "note"
        if p.suffix in (".py", ".pth", ".so", ".pyc", ".pyd") or p.name.startswith("sitecustomize"):
            severity = "note"   # never copied nor visible to the kernel; worth a look
        findings.append(Finding(severity, f"file:{rel}", "stray file (not part of the release; not used for grading)"))
    for nb in sorted(release_dir.glob("*.ipynb")):
        sub = submission_dir / nb.name
        if not sub.exists():
            findings.append(Finding("note", "notebook", f"{nb.name} was not submitted"))
            continue
        findings += audit_notebook(nb, sub, assignment)
    return findings
