"""Grading the course's nbgrader assignments fairly and safely.

* :mod:`vrmath.grading.assignments` - what each assignment grades, declared once;
* :mod:`vrmath.grading.checks` - the helpers the test cells of the exercises use;
* :mod:`vrmath.grading.feedback` - feedback that hides hidden tests and explains scores;
* :mod:`vrmath.grading.audit` - the static audit (notes and review, never a score);
* :mod:`vrmath.grading.integrity` - the runtime audit inside the grading kernel;
* :mod:`vrmath.grading.execute` - nbgrader's Execute asking that audit around each test;
* :mod:`vrmath.grading.sandbox` - a bubblewrap-sandboxed grading kernel (a provisioner);
* :mod:`vrmath.grading.zygote` - sandboxed kernels forked, each isolated, from one pre-imported process;
* :mod:`vrmath.grading.dask_grading` - one Dask task per submission, the gradebook the client's;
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

__all__ = ["grading_dir", "GRADING_ENV", "RELEASE_DIR", "SOURCE_DIR", "GRADEBOOK", "course_paths"]

#: The course's nbgrader layout below the repository (``nbgrader_config.py``) and the
#: gradebook's file name in the grading folder; ``vrmath-grade`` checks its preconditions
#: with them before loading nbgrader (seconds of imports).
SOURCE_DIR = "solutions"
RELEASE_DIR = "exercises"
GRADEBOOK = "gradebook.db"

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


def course_paths(root: str | os.PathLike[str], overrides: object = None) -> dict[str, str]:
    """Where the course at ``root`` keeps its release, submissions and gradebook: the
    layout above, with the ``CourseDirectory`` values of a traitlets ``overrides`` Config.

    Returns
    -------
    dict
        ``release_directory``, ``submitted_directory`` (paths) and ``db_url``.
    """
    grading = grading_dir(root)
    out = {"release_directory": str(Path(root, RELEASE_DIR)),
           "submitted_directory": str(grading / "submitted"),
           # as nbgrader_config.py says: $VRMATH_GRADEBOOK_URL (PostgreSQL on a hub), else sqlite
           "db_url": os.environ.get("VRMATH_GRADEBOOK_URL") or "sqlite:///" + str(grading / GRADEBOOK)}
    section = getattr(overrides, "CourseDirectory", None) if overrides is not None else None
    for key in out:
        if section is not None and key in section:
            value = str(section[key])
            out[key] = value if key == "db_url" or Path(value).is_absolute() else str(Path(root, value))
    return out
