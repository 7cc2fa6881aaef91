"""Run the real grading pipeline once per batch, shared by all pytest-xdist workers.

generate_assignment into a private release and gradebook, write the submissions, run
``vrmath.grading.cli.grade_assignment`` (audit, sandboxed nbgrader autograde, penalties,
generate_feedback) and keep the results as JSON; workers wait on a file lock and reuse.
"""
from __future__ import annotations

import fcntl
import json
import shutil
from dataclasses import asdict
from pathlib import Path
from typing import Sequence

from traitlets.config import Config

from vrmath.grading.cli import grade_assignment
from vrmath.grading.pipeline import nbgrader_api

from .submissions import REPO, Case

TIMEOUT = 10  # seconds per cell: a first numba call loading its cache took 5 s at load 14 on 2 cores


def overrides(grading: Path) -> Config:
    c = Config()
    c.CourseDirectory.release_directory = str(grading / "release")
    c.CourseDirectory.submitted_directory = str(grading / "submitted")
    c.CourseDirectory.autograded_directory = str(grading / "autograded")
    c.CourseDirectory.feedback_directory = str(grading / "feedback")
    c.CourseDirectory.db_url = "sqlite:///" + str(grading / "gradebook.db")
    c.Exchange.root = str(grading / "exchange")
    return c


def generate(grading: Path, assignment: str) -> None:
    """Release and gradebook entry of ``assignment`` in ``grading`` (generated once per
    assignment beside it, then copied: generate_assignment costs several seconds)."""
    template = grading.parent / f"template-{assignment}"
    with open(grading.parent / f"template-{assignment}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            if not (template / "done").exists():
                if template.exists():
                    shutil.rmtree(template)
                template.mkdir(parents=True)
                out = nbgrader_api(REPO, overrides(template)).generate_assignment(assignment, force=True)
                assert out["success"], out.get("error")
                (template / "done").write_text("")
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
    shutil.copytree(template / "release", grading / "release", dirs_exist_ok=True)
    if not (grading / "gradebook.db").exists():
        shutil.copy(template / "gradebook.db", grading / "gradebook.db")


def submit(grading: Path, student: str, case: Case) -> None:
    folder = grading / "submitted" / student / case.assignment
    if folder.exists():
        shutil.rmtree(folder)
    case.write(grading / "release", folder)


def hand_in(grading: Path, assignment: str, cases: Sequence[Case]) -> dict[str, Case]:
    """Release ``assignment`` into ``grading`` and submit the solution and ``cases`` (each
    under its name): the class that a test then grades."""
    generate(grading, assignment)
    handed = {"solution": Case("solution", assignment), **{c.name: c for c in cases}}
    for student, case in handed.items():
        submit(grading, student, case)
    return handed


def grade(grading: Path, assignment: str, students: Sequence[str], **kw) -> dict:
    results = grade_assignment(assignment, root=REPO, students=students, timeout=TIMEOUT,
                               progress=False, overrides=overrides(grading), **kw)
    return {r.student: dict(asdict(r), findings=[asdict(f) for f in r.findings]) for r in results}


def shared(base: Path, tag: str, build) -> tuple[Path, dict]:
    """Run ``build(grading_dir) -> results`` once for ``tag`` across workers."""
    grading = base / f"grading-{tag}"
    done = base / f"grading-{tag}.json"
    with open(base / f"grading-{tag}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            if not done.exists():
                if grading.exists():
                    shutil.rmtree(grading)
                grading.mkdir(parents=True)
                done.write_text(json.dumps(build(grading)))
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
    return grading, json.loads(done.read_text())
