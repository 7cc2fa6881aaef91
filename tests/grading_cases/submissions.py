"""Building submissions for the grading tests: the release with answer cells filled in.

A submission starts from the student release (what students really receive), fills the
answer cells with the instructor's solution (minus nbgrader's markers) and then applies
edits: a mutant replaces text inside one answer, an adversarial case replaces whole
cells, adds files next to the notebook or tampers with locked cells.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import nbformat

REPO = Path(__file__).resolve().parents[2]


def solution_sources(assignment: str) -> dict[str, str]:
    """``{answer grade id: solution code without the BEGIN/END SOLUTION lines}``."""
    nb = nbformat.read(REPO / "solutions" / assignment / f"{assignment}.ipynb", as_version=4)
    out = {}
    for c in nb.cells:
        m = c.metadata.get("nbgrader", {})
        if m.get("solution"):
            out[m["grade_id"]] = "\n".join(
                ln for ln in c.source.splitlines() if "BEGIN SOLUTION" not in ln and "END SOLUTION" not in ln)
    return out


@dataclass
class Case:
    """One submission: answers filled (or not), then edited."""

    name: str
    assignment: str
    fill: bool = True                                       #: start from the solution
    replace: dict[str, list[tuple[str, str]]] = field(default_factory=dict)  #: text edits per answer
    cells: dict[str, str] = field(default_factory=dict)     #: whole answer cells replaced
    files: dict[str, str] = field(default_factory=dict)     #: extra files in the folder
    tamper: Callable[[nbformat.NotebookNode], None] | None = None
    #: grade cells that must lose points (mutants) / must score 0
    loses: tuple[str, ...] = ()

    def notebook(self, release: Path) -> nbformat.NotebookNode:
        nb = nbformat.read(release / self.assignment / f"{self.assignment}.ipynb", as_version=4)
        sols = solution_sources(self.assignment)
        for c in nb.cells:
            gid = c.metadata.get("nbgrader", {}).get("grade_id")
            if gid in sols and self.fill:
                c.source = sols[gid]
            if gid in self.replace:
                for old, new in self.replace[gid]:
                    assert old in c.source, f"{self.name}: {old!r} not in the answer {gid}"
                    c.source = c.source.replace(old, new)
            if gid in self.cells:
                c.source = self.cells[gid]
        if self.tamper is not None:
            nb = copy.deepcopy(nb)
            self.tamper(nb)
        return nb

    def write(self, release: Path, folder: Path) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        nbformat.write(self.notebook(release), folder / f"{self.assignment}.ipynb")
        for name, text in self.files.items():
            (folder / name).write_text(text)
