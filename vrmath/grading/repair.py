"""Repair tampered nbgrader metadata before nbgrader's own sanitising step.

nbgrader restores locked cells from the gradebook, but a cell whose metadata was edited
(unlocked, grade turned off, grade id renamed or duplicated) makes ``autograde`` fail
outright ("Inconsistent checksums", ``KeyError: 'grade_id'``): the submission is then not
graded at all.  :class:`RepairMetadata` runs just before ``OverwriteCells``: answer cells
keep canonical metadata, every other cell claiming an nbgrader identity loses it, so that
``OverwriteCells.add_missing_cells`` puts the real test cells back and grading goes on.
"""
from __future__ import annotations

from typing import Any

from nbgrader.api import Gradebook
from nbgrader.preprocessors import NbGraderPreprocessor

__all__ = ["RepairMetadata"]


class RepairMetadata(NbGraderPreprocessor):
    """Keep nbgrader metadata only on the release's answer cells (see module docstring)."""

    def preprocess(self, nb: Any, resources: dict) -> tuple[Any, dict]:
        info = resources["nbgrader"]
        with Gradebook(info["db_url"]) as gb:
            source = gb.find_notebook(info["notebook"], info["assignment"])
            answers = {c.name for c in source.solution_cells}
            grades = {c.name: float(c.max_score) for c in source.grade_cells}
            tasks = {c.name for c in source.task_cells}
            locked = {c.name: bool(c.locked) for c in source.source_cells}
        seen: set[str] = set()
        for cell in nb.cells:
            meta = cell.metadata.get("nbgrader")
            if meta is None:
                continue
            gid = meta.get("grade_id") if isinstance(meta, dict) else None
            if gid not in locked or gid in seen:
                # renamed, invented or duplicated: a plain cell now (the real one, if
                # it is a test cell, is put back by add_missing_cells)
                self.log.warning("Cell with grade id %r is not the release's: metadata removed", gid)
                del cell.metadata["nbgrader"]
                cell.metadata.pop("editable", None)
                cell.metadata.pop("deletable", None)
                continue
            seen.add(gid)
            meta.update(solution=gid in answers, grade=gid in grades, task=gid in tasks,
                        locked=locked[gid])
            if gid in grades:
                meta["points"] = grades[gid]
            else:
                meta.pop("points", None)
        return nb, resources
