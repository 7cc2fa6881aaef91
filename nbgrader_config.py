"""nbgrader configuration of the vrmath course (read by every ``nbgrader`` command and by
the JupyterLab extension when started from the repository root).

Layout: ``solutions/<assignment>/`` is the instructor's source (with solutions and hidden
tests), ``exercises/<assignment>/`` the student release.  Everything students hand in, the
autograded notebooks, the feedback and the gradebook live in the grading folder
``$VRMATH_GRADING_DIR`` (default ``grading/`` here, ignored by git), created when missing.
"""
import os
from pathlib import Path

from vrmath.grading import GRADEBOOK, RELEASE_DIR, SOURCE_DIR, grading_dir
from vrmath.grading.feedback import feedback_config
from nbgrader.preprocessors import (CheckCellMetadata, ClearOutput, DeduplicateIds,
                                    OverwriteCells, OverwriteKernelspec)
from vrmath.grading.repair import RepairMetadata

c = get_config()  # noqa: F821 (injected by traitlets)

ROOT = Path(__file__).resolve().parent
GRADING = grading_dir(ROOT)   # creates it (nbgrader does not create the db's folder)

c.CourseDirectory.course_id = "vrmath"
c.CourseDirectory.root = str(ROOT)
c.CourseDirectory.source_directory = SOURCE_DIR
c.CourseDirectory.release_directory = RELEASE_DIR
c.CourseDirectory.submitted_directory = str(GRADING / "submitted")
c.CourseDirectory.autograded_directory = str(GRADING / "autograded")
c.CourseDirectory.feedback_directory = str(GRADING / "feedback")
# sqlite on local disk; a class hub on Kubernetes names a PostgreSQL database instead
# (deploy/README.md): sqlite must never sit on NFS.
c.CourseDirectory.db_url = os.environ.get("VRMATH_GRADEBOOK_URL") or "sqlite:///" + str(GRADING / GRADEBOOK)
# Stray modules next to a submitted notebook (numpy.py, sitecustomize.py, *.pth, ...) would
# be imported by the grading kernel instead of the real ones: never copy them.
c.CourseDirectory.ignore = [
    ".ipynb_checkpoints", "*.pyc", "__pycache__", "feedback",
    "*.py", "*.pth", "*.so", "*.pyd", "*.db", "*.sqlite",
]
# The course list of the JupyterLab extension needs an exchange folder (tools/bootstrap.sh
# creates it); on a hub, deploy/jupyterhub_config.py points VRMATH_EXCHANGE_DIR at the
# class's shared exchange.
c.Exchange.root = os.environ.get("VRMATH_EXCHANGE_DIR") or str(GRADING / "exchange")
c.Exchange.path_includes_course = True

# An infinite loop must not hold a class's grading hostage.
c.Execute.timeout = 20
# nbgrader scores a test cell 0 if anything at all reached stderr, but correct code may
# write there (warnings, logging, a tqdm progress bar). The set-up cells send Python's
# sys.stderr to stdout (vrmath.grading.checks.stderr_to_stdout), so the text stays in the
# feedback; whatever still reaches stderr (a C library writing to file descriptor 2, a
# student's own sys.stderr = sys.__stderr__) is dropped here before the cell is scored.
# Failures are exceptions (error outputs), never stderr, so nothing that fails is hidden.
c.IgnorePattern.enabled = True
c.IgnorePattern.pattern = r"(?s).*"      # matches every text, the empty one too
# Deleted or metadata-stripped test cells are put back and graded, not silently skipped;
# tampered metadata (unlocked, renamed, re-pointed test cells) is repaired first, so that
# such a submission is graded instead of failing.
c.OverwriteCells.add_missing_cells = True
c.Autograde.sanitize_preprocessors = [
    ClearOutput, DeduplicateIds, OverwriteKernelspec, RepairMetadata, OverwriteCells, CheckCellMetadata]
# Students see every test cell by name with its score and why, the visible tests and the
# failure messages, never the hidden tests (nor their lines quoted in tracebacks); maths is
# rendered offline (MathML, no CDN).  The same settings as vrmath-grade's feedback.
c.merge(feedback_config())
