"""Imported by a grading worker as it starts, before its first task.

nbgrader (with jupyter_server and nbconvert) takes 1-3 s to import; a worker that
imports it here does so while the grading client reads the course and audits the first
submissions, not on its first submission.  ``vrmath-grade``'s local cluster preloads this
module itself; for workers of your own, ``dask worker ADDRESS --nthreads 1 --preload
vrmath.grading.dask_preload``.
"""
from __future__ import annotations

from .pipeline import defer_iri_grammar

defer_iri_grammar()

import nbgrader.api  # noqa: E402,F401
import nbgrader.apps  # noqa: E402,F401
import nbgrader.preprocessors  # noqa: E402,F401

from . import dask_grading, execute, pipeline, sandbox  # noqa: E402,F401
