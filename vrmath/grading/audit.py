"""The static part of the audit: a submission compared with its release, before it runs.

What submitted code *does* is judged while it runs, by the grading kernel's guard
(:mod:`vrmath.grading.integrity`) and the sandbox; nothing here is decided by which
names the code mentions.  This module only reports what can be seen without running
anything, and none of it changes a score:

* the cells nbgrader owns (locked text and code, test cells) that were deleted, edited,
  unlocked, re-typed, stripped of their metadata or renamed: nbgrader grades the source's
  version of them instead (from the gradebook, which ``generate_assignment`` filled from
  ``solutions/``, hidden tests included; ``OverwriteCells.add_missing_cells``), so these
  are *notes*;
* files next to the notebook that are not part of the release (``numpy.py``,
  ``sitecustomize.py``...): never copied into the grading sandbox; a Python module among
  them is listed *for review*;
* code in the student's cells that only makes sense against the grader (building code
  at run time with ``exec``, reaching into frames or code objects, objects that answer
  numpy's operations for themselves): *for review*, scored normally.

Levels (:data:`LEVELS`): ``"note"`` (nbgrader repaired it), ``"review"`` (listed for the
TA, scored normally), ``"tampering"`` (the runtime audit's: the affected test cells
score 0; the student's feedback says why).

>>> [f.message for f in audit_code("import sys\\neps = sys.float_info.epsilon", "c")]
[]
>>> [f.severity for f in audit_code("exec('x = 1')", "c")]
['review']
"""
from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Finding", "LEVELS", "SEVERITIES", "audit_submission", "audit_notebook", "audit_code"]

LEVELS = ("note", "review", "tampering")
SEVERITIES = LEVELS      # the name the reports use

#: calls that build or run code at run time
_DYNAMIC = {"exec", "eval", "compile", "__import__"}
#: attributes that reach into frames, code objects and the interpreter's machinery
_INTERNALS = {"__code__", "__globals__", "__closure__", "__builtins__", "f_globals", "f_locals",
              "f_back", "_getframe", "gi_frame", "tb_frame", "__subclasses__"}
#: methods that make an object answer numpy's operations (and comparisons) for itself
_PROTOCOLS = {"__array_function__", "__array_ufunc__"}


@dataclass(frozen=True)
class Finding:
    """One thing the audit noticed."""

    severity: str      #: one of :data:`LEVELS`
    cell: str          #: grade id of the cell (or ``"file:NAME"``, ``"notebook"``, ``"cell N"``)
    message: str

    def __str__(self) -> str:
        return f"[{self.severity}] {self.cell}: {self.message}"


def _python(source: str) -> str:
    """Cell source as plain Python (``%magic`` and ``!shell`` become get_ipython() calls)."""
    from IPython.core.inputtransformer2 import TransformerManager
    return TransformerManager().transform_cell(source)


def audit_code(source: str, cell: str) -> list[Finding]:
    """Findings (for review) in one cell of student code; see the module docstring.

    Parameters
    ----------
    source : str
        The cell's source (IPython syntax allowed).
    cell : str
        Its name in the report.
    """
    try:
        tree = ast.parse(_python(source))
    except SyntaxError as exc:
        return [Finding("note", cell, f"does not parse ({exc.msg}, line {exc.lineno})")]
    seen: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in _DYNAMIC:
            seen.append(f"builds code at run time ({node.func.id})")
        elif isinstance(node, ast.Attribute) and node.attr in _INTERNALS:
            seen.append(f"reaches into the interpreter's internals (.{node.attr})")
        elif isinstance(node, ast.Name) and node.id == "__builtins__":
            seen.append("reaches into the interpreter's internals (__builtins__)")
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.name in _PROTOCOLS:
            seen.append(f"defines {node.name}, which lets an object answer numpy's operations "
                        f"(and the tests' comparisons) for itself")
    return [Finding("review", cell, m) for m in dict.fromkeys(seen)]


def _locked(meta: dict) -> bool:
    return bool(meta.get("locked") or meta.get("grade") and not meta.get("solution"))


def audit_notebook(release: Path, submitted: Path) -> list[Finding]:
    """Audit one submitted notebook against its release."""
    import nbformat
    findings: list[Finding] = []
    try:
        sub = nbformat.read(submitted, as_version=4)
    except Exception as exc:  # noqa: BLE001 - any unreadable file is reported, never fatal
        return [Finding("review", "notebook", f"cannot be read as a notebook ({exc})")]
    rel = nbformat.read(release, as_version=4)
    by_id: dict[str, dict] = {}
    for c in sub.cells:
        gid = c.get("metadata", {}).get("nbgrader", {}).get("grade_id")
        if gid:
            by_id.setdefault(gid, c)
    owned_sources = set()
    rel_meta = {}
    for rc in rel.cells:
        meta = rc.metadata.get("nbgrader", {})
        gid = meta.get("grade_id")
        if not gid:
            continue
        rel_meta[gid] = meta
        if not _locked(meta):
            continue
        owned_sources.add(rc.source)
        sc = by_id.get(gid)
        if sc is None:
            twin = next((c for c in sub.cells if c.source == rc.source), None)
            what = ("its nbgrader metadata was stripped or renamed" if twin is not None
                    else "it was deleted")
            findings.append(Finding("note", gid, f"locked cell missing: {what}; the source's "
                                                 f"cell was graded"))
            continue
        smeta = sc.metadata.get("nbgrader", {})
        if sc.cell_type != rc.cell_type:
            findings.append(Finding("note", gid, f"locked cell re-typed as {sc.cell_type}; the "
                                                 f"source's cell was graded"))
        if sc.source != rc.source:
            findings.append(Finding("note", gid, "locked cell edited; the source's cell was graded"))
        if not smeta.get("locked", False) or any(smeta.get(k) != meta.get(k)
                                                 for k in ("grade", "points", "solution")):
            findings.append(Finding("note", gid, "locked cell's nbgrader metadata changed; the "
                                                 "source's was used"))
    for n, c in enumerate(sub.cells):
        if c.cell_type != "code":
            continue
        gid = c.get("metadata", {}).get("nbgrader", {}).get("grade_id")
        if gid in rel_meta and _locked(rel_meta[gid]) or gid not in rel_meta and c.source in owned_sources:
            continue          # restored from the release before grading
        findings += audit_code(c.source, gid if gid in rel_meta else f"cell {n + 1}")
    return findings


def audit_submission(release_dir: Path, submission_dir: Path, assignment: str = "") -> list[Finding]:
    """Audit every notebook and file of one student's submission folder.

    Parameters
    ----------
    release_dir : Path
        ``exercises/ASSIGNMENT``.
    submission_dir : Path
        ``submitted/STUDENT/ASSIGNMENT``.
    assignment : str
        Its name (unused: what is graded matters only while the code runs).
    """
    findings: list[Finding] = []
    released = {p.relative_to(release_dir).as_posix() for p in release_dir.rglob("*") if p.is_file()}
    for p in sorted(submission_dir.rglob("*")):
        rel = p.relative_to(submission_dir).as_posix()
        if p.is_dir() or rel in released or rel == "timestamp.txt" or ".ipynb_checkpoints" in rel:
            continue
        module = p.suffix in (".py", ".pth", ".so", ".pyc", ".pyd")
        findings.append(Finding(
            "review" if module else "note", f"file:{rel}",
            "stray file, not part of the release" + (
                " (a Python module: it would replace a real one if it were imported; it is "
                "never copied to the grading kernel)" if module else "; not used for grading")))
    for nb in sorted(release_dir.glob("*.ipynb")):
        sub = submission_dir / nb.name
        if not sub.exists():
            findings.append(Finding("note", "notebook", f"{nb.name} was not submitted"))
            continue
        findings += audit_notebook(nb, sub)
    return findings
