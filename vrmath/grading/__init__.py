"""Grading the course's nbgrader assignments fairly and safely.

* :mod:`vrmath.grading.checks` - the helpers the test cells of the exercises use;
* :mod:`vrmath.grading.feedback` - a feedback preprocessor that hides hidden tests;
* :mod:`vrmath.grading.audit` - a static audit of submissions against the release;
* :mod:`vrmath.grading.sandbox` - a bubblewrap-sandboxed grading kernel;
* :mod:`vrmath.grading.cli` - the ``vrmath-grade ASSIGNMENT`` command.

>>> from vrmath.grading import grading_dir
>>> import tempfile, pathlib
>>> root = pathlib.Path(tempfile.mkdtemp())
>>> grading_dir(root).relative_to(root).as_posix()
'grading'
"""
from __future__ import annotations

import os
from pathlib import Path

__all__ = ["grading_dir", "GRADING_ENV"]

#: Environment variable naming the folder for submissions, autograded notebooks, feedback
#: and the gradebook (default: ``grading/`` in the repository).
GRADING_ENV = "VRMATH_GRADING_DIR"


def grading_dir(root: str | os.PathLike[str]) -> Path:
    """The grading folder of the course at ``root``, created with its parents if missing.

    Parameters
    ----------
    root : path
        The course repository (where ``nbgrader_config.py`` lives).

    Returns
    -------
    Path
        ``$VRMATH_GRADING_DIR`` if set (relative paths are taken from ``root``), else
        ``root / "grading"``; absolute.
    """
    env = os.environ.get(GRADING_ENV)
    path = Path(root, env) if env else Path(root, "grading")
    path = path.resolve()
    path.mkdir(parents=True, exist_ok=True)
    return path
