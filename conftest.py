"""Notebooks tested the way courses test them: every code cell is a test item (nbval).

``pyproject.toml`` turns on ``--nbval-lax`` (run every cell, compare no outputs: the
notebooks are committed without outputs) and lists ``lectures`` and ``solutions`` among
the test paths; nbval starts one kernel per notebook, in the notebook's own folder, with
this environment's Python (``--nbval-current-env``).  This file adds what a course needs
on top:

* all cells of a notebook share that kernel, so under xdist they must run on one worker
  (``--dist loadgroup`` in the Makefile, one group per notebook);
* a cell that writes to stderr fails (nbgrader scores such a test cell 0, and a lecture
  that warns is a lecture with a bug);
* a lecture cell that shows a scene (``scene.show()``) must produce a live widget;
* in a released exercise (``exercises/``) a cell that stops at the student's
  ``NotImplementedError`` (directly, or as a test cell's report that the part is not
  written yet) is an expected failure; any other error fails.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

# The kernels inherit this: headless VTK needs OSMesa (or EGL) named, or it may segfault.
os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkOSOpenGLRenderWindow")

WIDGET = "application/vnd.jupyter.widget-view+json"
SCENE_CALL = re.compile(r"^(?!plt\.)\w+\.show\(\)\s*$", re.M)


def _notebook_cell(item: pytest.Item) -> bool:
    return type(item).__name__ == "IPyNbCell"


def _folder(item: pytest.Item) -> str:
    """``lectures`` for ``lectures/NN_x.ipynb``, ``exercises`` for ``exercises/psN/psN.ipynb``."""
    path = Path(item.path)
    return path.parent.name if path.parent.name == "lectures" else path.parent.parent.name


# How vrmath.grading.checks.explain words a part the student has not written yet.
UNANSWERED = ("not implemented yet", "is not defined yet")


def _unanswered(error: dict) -> bool:
    """The error of a released exercise's cell is only the student's missing work: the
    stub's own NotImplementedError, or a test cell's AssertionError every line of which
    says so (a Tally lists one line per example: ``- label: message``)."""
    if error.get("ename") == "NotImplementedError":
        return True
    if error.get("ename") != "AssertionError":
        return False
    lines = [ln for ln in error.get("evalue", "").splitlines() if ln.strip()]
    items = [ln for ln in lines if ln.startswith("- ")] or lines
    return bool(items) and all(any(u in ln for u in UNANSWERED) for ln in items)


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(items):
    for item in items:
        if _notebook_cell(item):
            item.add_marker(pytest.mark.xdist_group(f"notebook:{item.path}"))


@pytest.hookimpl(wrapper=True)
def pytest_runtest_call(item):
    if not _notebook_cell(item):
        return (yield)
    try:
        result = yield
    except Exception:
        errors = [o for o in getattr(item, "test_outputs", []) if o.get("output_type") == "error"]
        if _folder(item) == "exercises" and errors and _unanswered(errors[-1]):
            pytest.xfail("stops at the student's part (NotImplementedError), as released")
        raise
    outputs = getattr(item, "test_outputs", [])
    stderr = "".join(o.get("text", "") for o in outputs
                     if o.get("output_type") == "stream" and o.get("name") == "stderr")
    if stderr:
        item.raise_cell_error("Cell wrote to stderr", stderr[:2000])
    live = os.environ.get("VRMATH_VIZ_BACKEND", "widget") == "widget"
    if (live and _folder(item) == "lectures" and SCENE_CALL.search(item.cell.source)
            and not any(WIDGET in o.get("data", {}) for o in outputs)):
        item.raise_cell_error("A scene cell showed no live widget",
                              "outputs: " + ", ".join(sorted({k for o in outputs
                                                              for k in o.get("data", {})})))
    return result
