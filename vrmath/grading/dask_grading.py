"""Grading a class on Dask: one task per submission; the class gradebook is the client's alone.

``vrmath-grade`` (:func:`vrmath.grading.cli.grade_assignment`) audits every submission and
sends it to :func:`grade_submission`: without a scheduler to the grading process itself
and, once it is up, a Dask ``LocalCluster`` of ``--jobs`` - 1 processes (none with
``--jobs 1``), or to the ``dask worker`` processes of a scheduler named with
``--scheduler`` (other machines, a SLURM allocation through dask-jobqueue).  Everywhere
the same code grades:

* the client makes one :class:`Course` per run: the release of the assignment and the
  source's other files (as bytes: a worker shares no folder with the client), the
  assignment's rows of the class gradebook (:func:`export_assignment`: its notebooks and
  cells, with the locked cells' source that nbgrader puts back, hidden tests included),
  nbgrader's configuration, the grading options and the versions of vrmath, nbgrader and
  Python (a worker running others could withhold other functions: it refuses);
* a worker process grades in a temporary course of its own (:class:`WorkerCourse`, made
  by its first task of that course and kept for the next ones): the release, the
  student's submission, a sqlite gradebook holding only that assignment, its own
  nbgrader and sandbox, and a :class:`vrmath.grading.sandbox.KernelPool` that keeps a
  kernel booting ahead of its next notebook;
* a task returns a :class:`Graded`: the autograded folder's files, the submission's rows of
  the worker's gradebook (timestamp, late penalty, every cell's grade and comment) and the
  runtime audit's findings.  The client writes them, as they arrive, into the class
  gradebook (sqlite on local disk or any SQLAlchemy URL, e.g. PostgreSQL) and the
  ``autograded/`` folder with :func:`store`, which replaces whatever that student had: a
  task that ran twice (its worker died and Dask ran it again elsewhere) leaves one grade.

Dask's workers are daemonic processes, which may not start a process pool; the sandboxed
kernels are plain subprocesses (bubblewrap), which they may.  Start ``dask worker`` with
``--nthreads 1`` (one grading task at a time per process: the kernel pool and nbgrader's
state belong to that process; ``--nworkers N`` for more) and ``--preload
vrmath.grading.dask_preload`` (nbgrader imported as the worker starts, not on its first
task; the local cluster does it itself).
"""
from __future__ import annotations

import json
import logging
import os
import shutil
import sys
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from datetime import timedelta
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterator

from .audit import Finding

if TYPE_CHECKING:
    from traitlets.config import Config

__all__ = ["Course", "Graded", "WorkerCourse", "make_course", "sweep_leftovers",
           "export_assignment", "import_assignment",
           "grade_submission", "store", "forget", "submission_files", "fingerprint", "cleanup_plugin",
           "old_extension", "dask_client", "LocalClusterAhead", "forget_everywhere", "sandbox_config", "guarded_config"]


def fingerprint() -> str:
    """The versions that decide a grade: vrmath's (what is withheld, the checks, the
    guard), nbgrader's and Python's.  Client and workers must agree on them.  (Not a hash
    of the source: a checkout being edited while it grades would fail its own class.)"""
    import nbgrader

    import vrmath
    return (f"vrmath {vrmath.__version__}, nbgrader {nbgrader.__version__}, "
            f"Python {sys.version_info.major}.{sys.version_info.minor}")


def _folder_files(folder: Path, ignore: list[str], notebooks: bool = True) -> dict[str, bytes]:
    """``{relative path: bytes}`` of the files below ``folder`` that nbgrader would copy
    (its ``CourseDirectory.ignore`` patterns; without notebooks if ``notebooks`` is False)."""
    from nbgrader.utils import find_all_files
    if not folder.is_dir():
        return {}
    out = {}
    for name in find_all_files(str(folder), list(ignore) + ([] if notebooks else ["*.ipynb"])):
        path = Path(name)
        if path.is_file() and not path.is_symlink():
            out[path.relative_to(folder).as_posix()] = path.read_bytes()
    return out


def _write_files(folder: Path, files: dict[str, bytes]) -> None:
    for rel, data in files.items():
        path = folder / rel
        if ".." in Path(rel).parts or Path(rel).is_absolute():
            raise ValueError(f"file name outside its folder: {rel!r}")
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)


def submission_files(api: Any, assignment: str, student: str) -> dict[str, bytes]:
    """The submitted files of ``student`` that nbgrader's autograde reads."""
    cd = api.coursedir
    return _folder_files(Path(cd.format_path(cd.submitted_directory, student, assignment)), cd.ignore)


# ---------------------------------------------------------------------------------------
# the assignment's rows of the gradebook, as plain data
# ---------------------------------------------------------------------------------------
def export_assignment(gb: Any, assignment: str) -> dict[str, Any]:
    """What autograde needs of ``assignment`` from the gradebook ``gb``: its due date and
    notebooks, their grade, solution and task cells, and the source cells (the locked
    cells' source and checksums, hidden tests included)."""
    a = gb.find_assignment(assignment)
    notebooks = []
    for nb in a.notebooks:
        notebooks.append({
            "name": nb.name, "kernelspec": nb.kernelspec,
            "grade_cells": [{"name": c.name, "max_score": c.max_score, "cell_type": c.cell_type}
                            for c in nb.grade_cells],
            "solution_cells": [{"name": c.name} for c in nb.solution_cells],
            "task_cells": [{"name": c.name, "max_score": c.max_score, "cell_type": c.cell_type}
                           for c in nb.task_cells],
            "source_cells": [{"name": c.name, "cell_type": c.cell_type, "locked": c.locked,
                              "source": c.source, "checksum": c.checksum} for c in nb.source_cells],
        })
    return {"name": a.name, "duedate": a.duedate, "notebooks": notebooks}


def import_assignment(gb: Any, data: dict[str, Any]) -> None:
    """Add an :func:`export_assignment` to the (empty) gradebook ``gb``, in one commit."""
    from nbgrader.api import Assignment, GradeCell, Notebook, SolutionCell, SourceCell, TaskCell
    a = Assignment(name=data["name"], duedate=data["duedate"], course_id=gb.course_id)
    for nbd in data["notebooks"]:
        nb = Notebook(name=nbd["name"], assignment=a, kernelspec=nbd["kernelspec"])
        for c in nbd["grade_cells"]:
            GradeCell(notebook=nb, **c)
        for c in nbd["solution_cells"]:
            SolutionCell(notebook=nb, **c)
        for c in nbd["task_cells"]:
            TaskCell(notebook=nb, **c)
        for c in nbd["source_cells"]:
            SourceCell(notebook=nb, **c)
    gb.db.add(a)
    gb.db.commit()


def _submission_rows(gb: Any, assignment: str, student: str) -> dict[str, Any] | None:
    """What autograde wrote into ``gb`` for one submission, as plain data (None if nothing)."""
    from nbgrader.api import MissingEntry
    try:
        sub = gb.find_submission(assignment, student)
    except MissingEntry:
        return None
    notebooks = {}
    for nb in sub.notebooks:
        notebooks[nb.name] = {
            "late_submission_penalty": nb.late_submission_penalty, "flagged": nb.flagged,
            "grades": {g.name: {"auto_score": g.auto_score, "manual_score": g.manual_score,
                                "extra_credit": g.extra_credit, "needs_manual_grade": g.needs_manual_grade}
                       for g in nb.grades},
            "comments": {c.name: {"auto_comment": c.auto_comment, "manual_comment": c.manual_comment}
                         for c in nb.comments},
        }
    return {"timestamp": sub.timestamp, "extension": sub.extension, "notebooks": notebooks}


# ---------------------------------------------------------------------------------------
# nbgrader in the sandbox, one submission
# ---------------------------------------------------------------------------------------
def sandbox_config(root: Path, release: Path, run_dir: Path, timeout: int | None = None) -> Config:
    """nbgrader overrides that run autograde's kernels in the sandbox (``release`` is the
    assignment's folder in the release directory)."""
    from nbconvert.preprocessors import ClearMetadataPreprocessor
    from nbgrader.preprocessors import (AssignLatePenalties, CheckCellMetadata, IgnorePattern,
                                        LimitOutput, SaveAutoGrades)

    from traitlets.config import Config

    from ..datasets import data_root
    from .assignments import surface
    from .sandbox import SandboxExecute, kept_numba_cache, preload_modules, warm_numba_cache, withheld_vrmath
    c = Config()
    c.Autograde.autograde_preprocessors = [
        SandboxExecute, IgnorePattern, ClearMetadataPreprocessor, LimitOutput,
        SaveAutoGrades, AssignLatePenalties, CheckCellMetadata]
    assignment = release.name
    graded = surface(assignment)
    c.SandboxKernelManager.run_dir = str(run_dir)
    c.SandboxKernelManager.vrmath_dir = str(withheld_vrmath(run_dir / "vrmath", graded))
    c.SandboxKernelManager.hidden_modules = list(graded.hidden_modules)
    try:        # compiled once and kept between runs
        warm = kept_numba_cache()
    except OSError:     # no writable cache folder: compile for this run only
        warm = warm_numba_cache(run_dir / "numba-warm")
    c.SandboxKernelManager.numba_warm = str(warm)
    data = data_root()
    c.SandboxKernelManager.data_dir = str(data.resolve()) if data is not None else ""
    c.SandboxKernelManager.allowed_files = sorted(
        p.relative_to(release).as_posix() for p in release.rglob("*")
        if p.is_file() and p.suffix != ".ipynb")
    # the release's own copies, not the student's (nor files a student left out)
    c.SandboxKernelManager.files_dir = str(release)
    c.SandboxKernelManager.preload = list(dict.fromkeys(preload_modules(release) + graded.modules()))
    if timeout:
        c.Execute.timeout = timeout
    return c


def guarded_config(run_dir: Path, penalties: bool = True) -> Config:
    """Plain nbgrader kernels (no sandbox) with the runtime audit."""
    from nbconvert.preprocessors import ClearMetadataPreprocessor
    from nbgrader.preprocessors import (AssignLatePenalties, CheckCellMetadata, IgnorePattern,
                                        LimitOutput, SaveAutoGrades)
    from traitlets.config import Config

    from .execute import GuardedExecute
    c = Config()
    c.Autograde.autograde_preprocessors = [
        GuardedExecute, IgnorePattern, ClearMetadataPreprocessor, LimitOutput,
        SaveAutoGrades, AssignLatePenalties, CheckCellMetadata]
    return c


def _runtime_findings(run_dir: Path, student: str) -> list[Finding]:
    """What the runtime audit found in ``student``'s notebooks (see :mod:`.execute`)."""
    out: list[Finding] = []
    for path in sorted((run_dir / "findings" / student).glob("*.json")):
        nb = path.stem
        for f in json.loads(path.read_text()):
            cell = f.get("cell") or nb
            out.append(Finding(f.get("level", "review"), cell, f.get("message", "")))
    return list(dict.fromkeys(out))


def _autograde(api: Any, assignment: str, student: str) -> tuple[str, str]:
    """nbgrader autograde of one submission: ``(status, error report)``."""
    out = api.autograde(assignment, student, force=True, create=True)
    if out["success"]:
        return "graded", ""
    log = [ln for ln in (out.get("log") or "").splitlines() if "rror" in ln]
    return "failed", "\n".join(log[-12:]) + "\n" + (out.get("error") or "")[-1500:]


# ---------------------------------------------------------------------------------------
# what travels
# ---------------------------------------------------------------------------------------
@dataclass
class Course:
    """Everything a worker needs to grade the submissions of one assignment."""

    assignment: str
    course_id: str
    config: Any                 #: the course's nbgrader configuration (nbgrader_config.py)
    overrides: Any              #: the caller's configuration, applied last (as nbgrader does)
    release: dict[str, bytes]   #: the assignment's release folder
    source: dict[str, bytes]    #: the source folder's files other than notebooks (autograde copies them)
    gradebook: dict[str, Any]   #: :func:`export_assignment`
    sandbox: bool = True
    timeout: int | None = None
    penalties: bool = True
    prestart: int = 1
    code: str = ""              #: :func:`fingerprint` of the client
    schema: str = ""            #: the class gradebook's schema version (alembic revision)
    key: str = ""               #: identifies this course on the workers

    @property
    def notebooks(self) -> int:
        return max(1, sum(1 for name in self.release if name.endswith(".ipynb") and "/" not in name))


@dataclass
class Graded:
    """One graded submission, sent back to the client."""

    student: str
    status: str = "failed"               #: "graded" or "failed"
    error: str = ""
    rows: dict[str, Any] | None = None   #: :func:`_submission_rows` of the worker's gradebook
    files: dict[str, tuple[bytes, int]] = field(default_factory=dict)   #: autograded folder: bytes, mode
    findings: list[Finding] = field(default_factory=list)                #: the runtime audit's
    worker: str = ""                     #: where it was graded


def make_course(api: Any, gb: Any, assignment: str, course_config: Any, overrides: Any, *,
                sandbox: bool, timeout: int | None, penalties: bool, prestart: int) -> Course:
    """The :class:`Course` of ``assignment`` from the client's nbgrader ``api`` and class
    gradebook ``gb`` (SystemExit if the gradebook does not know the assignment)."""
    import hashlib      # (OpenSSL: not loaded by `vrmath-grade --help`)

    from nbgrader.api import MissingEntry
    cd = api.coursedir
    try:
        rows = export_assignment(gb, assignment)
    except MissingEntry:
        raise SystemExit(f"{assignment} is not in the gradebook {cd.db_url}: run "
                         f"`nbgrader generate_assignment {assignment} --force` first") from None
    release = _folder_files(Path(cd.format_path(cd.release_directory, ".", assignment)), cd.ignore)
    source = _folder_files(Path(cd.format_path(cd.source_directory, ".", assignment)), cd.ignore,
                           notebooks=False)
    from .pipeline import schema_version
    course = Course(assignment, cd.course_id, course_config, overrides, release, source, rows,
                    sandbox=sandbox, timeout=timeout, penalties=penalties, prestart=prestart,
                    code=fingerprint(), schema=schema_version(gb))
    h = hashlib.sha256()
    for part in (json.dumps([assignment, sandbox, timeout, penalties, prestart, course.code, course.schema]),
                 repr(sorted(release.items())), repr(sorted(source.items())),
                 json.dumps(rows, default=str, sort_keys=True), repr(course_config), repr(overrides)):
        h.update(part.encode() if isinstance(part, str) else part)
    course.key = h.hexdigest()[:16]
    return course


# ---------------------------------------------------------------------------------------
# a worker's course
# ---------------------------------------------------------------------------------------
class WorkerCourse:
    """A worker process's temporary copy of a :class:`Course` and what grades in it.

    Made by the first task of the course in this process and kept for the next ones
    (:func:`grade_submission`); :meth:`close` kills its waiting kernels and removes the
    folder.
    """

    def __init__(self, course: Course) -> None:
        import tempfile
        import warnings

        from .pipeline import defer_iri_grammar
        defer_iri_grammar()             # before nbgrader is imported (a worker without the preload)
        from nbgrader.apps import NbGraderAPI
        from nbgrader.coursedir import CourseDirectory
        from sqlalchemy.exc import SAWarning
        from traitlets.config import Config

        from .pipeline import gradebook, new_gradebook, nbgrader_speedups
        if course.code and course.code != fingerprint():
            raise RuntimeError(f"this worker runs {fingerprint()}, the grading client {course.code}: "
                               "install the same versions on every grading machine")
        warnings.filterwarnings("ignore", category=SAWarning)
        self.course = course
        self.key = course.key
        self.assignment = course.assignment
        self.pool: Any = None
        self.shm: Path | None = None        # the gradebook's folder in memory, if any
        # named by the process, so that what a killed worker left is recognisable
        sweep_leftovers()
        self.dir = Path(tempfile.mkdtemp(prefix=f"vrmath-grade-{os.getpid()}-"))
        try:
            root = self.dir / "course"
            run = self.dir / "run"          # sockets, withheld vrmath, findings
            run.mkdir()
            cfg = Config()
            cfg.merge(course.config)
            paths = Config()
            cd = paths.CourseDirectory
            cd.root = str(root)
            cd.course_id = course.course_id
            for step in ("source", "release", "submitted", "autograded", "feedback", "solution"):
                setattr(cd, f"{step}_directory", str(root / step))
            cd.db_url = "sqlite:///" + str(_memory_folder(self) / "gradebook.db")
            cfg.merge(paths)
            coursedir = CourseDirectory(config=cfg)
            release = Path(coursedir.format_path(coursedir.release_directory, ".", self.assignment))
            _write_files(release, course.release)
            _write_files(Path(coursedir.format_path(coursedir.source_directory, ".", self.assignment)),
                         course.source)
            if course.sandbox:
                cfg.merge(sandbox_config(root, release, run, course.timeout))
            else:
                cfg.merge(guarded_config(run))
                if course.timeout:
                    cfg.Execute.timeout = course.timeout
            cfg.GuardedExecute.findings_dir = str(run / "findings")
            cfg.GuardedExecute.enforce = bool(course.penalties)
            if course.overrides is not None:
                cfg.merge(course.overrides)
            cfg.merge(paths)                # this worker's folders, whatever else says
            # a fresh gradebook may run `alembic`, which lives beside this Python
            bindir = str(Path(sys.executable).parent)
            if bindir not in os.environ.get("PATH", "").split(os.pathsep):
                os.environ["PATH"] = bindir + os.pathsep + os.environ.get("PATH", "")
            self.api = NbGraderAPI(coursedir=CourseDirectory(config=cfg), config=cfg)
            self.api.log.setLevel(logging.WARNING)
            self.run = run
            if course.schema:   # the class gradebook's version: nbgrader need not ask alembic
                new_gradebook(cd.db_url, course.schema)
            with gradebook(self.api) as gb:
                import_assignment(gb, course.gradebook)
            _speedups_for_this_process(nbgrader_speedups)
            if course.sandbox and course.prestart > 0:
                from .sandbox import LaunchBudget
                self.pool = _kernel_pool(self.api.config, release, course.prestart, LaunchBudget(0))
                self.pool.activate()
        except BaseException:
            self.close()
            raise

    def warm(self) -> None:
        """Start the pool's kernels now (the grading process itself does, while it audits)."""
        if self.pool is not None:
            from .sandbox import LaunchBudget
            self.pool.budget = LaunchBudget(self.pool.size)
            self.pool.fill()

    def grade(self, student: str, files: dict[str, bytes], extension: timedelta | None = None,
              more: bool = True) -> Graded:
        """Autograde one submission here; ``more``: this process is likely to grade another
        submission after it (so the pool starts a kernel for it meanwhile)."""
        import traceback

        from nbgrader.api import MissingEntry

        from .pipeline import gradebook
        cd = self.api.coursedir
        submitted = Path(cd.format_path(cd.submitted_directory, student, self.assignment))
        autograded = Path(cd.format_path(cd.autograded_directory, student, self.assignment))
        findings = self.run / "findings" / student
        for d in (submitted, autograded, findings):
            shutil.rmtree(d, ignore_errors=True)
        out = Graded(student, worker=f"pid {os.getpid()}")
        try:
            _write_files(submitted, files)
            with gradebook(self.api) as gb:
                gb.update_or_create_student(student)
                try:
                    gb.remove_submission(self.assignment, student)
                except MissingEntry:
                    pass
                if extension:       # granted in the class gradebook: the late penalty counts it
                    gb.add_submission(self.assignment, student, extension=extension)
            if self.pool is not None:
                from .sandbox import LaunchBudget
                k = self.course.notebooks
                # one kernel ahead of every notebook of this submission, and of the next
                # submission's first if one is likely to come here
                self.pool.budget = LaunchBudget(k if more else max(0, k - self.pool.size))
            out.status, out.error = _autograde(self.api, self.assignment, student)
            with gradebook(self.api) as gb:
                out.rows = _submission_rows(gb, self.assignment, student)
            if autograded.is_dir():
                for path in sorted(autograded.rglob("*")):
                    if path.is_file() and not path.is_symlink():
                        out.files[path.relative_to(autograded).as_posix()] = (
                            path.read_bytes(), path.stat().st_mode & 0o7777)
            out.findings = _runtime_findings(self.run, student)
        except Exception:
            out.status, out.error = "failed", traceback.format_exc()[-3000:]
        finally:
            for d in (submitted, autograded, findings):
                shutil.rmtree(d, ignore_errors=True)
        return out

    def close(self) -> None:
        """Kill the waiting kernels and remove this course's folder."""
        pool, self.pool = self.pool, None
        try:
            if pool is not None:
                pool.close()
        finally:
            shutil.rmtree(self.dir, ignore_errors=True)
            if self.shm is not None:
                shutil.rmtree(self.shm, ignore_errors=True)


def sweep_leftovers(*folders: Path) -> list[Path]:
    """Remove what killed grading processes left in ``folders`` (default: the temporary
    folder and ``/dev/shm``): the ``vrmath-grade-PID-*`` folders of this user whose
    process is gone (a worker killed mid-class cannot clean up after itself).  Returns
    what was removed.  (Workers in containers of their own that share these folders
    would not see each other's processes: give each its own temporary folder.)"""
    import re
    import tempfile
    gone = []
    for base in folders or (Path(tempfile.gettempdir()), Path("/dev/shm")):
        try:
            entries = list(base.iterdir())
        except OSError:
            continue
        for d in entries:
            m = re.fullmatch(r"vrmath-grade-(\d+)-\w+", d.name)
            try:
                if not m or not d.is_dir() or d.is_symlink() or d.stat().st_uid != os.getuid():
                    continue
                os.kill(int(m[1]), 0)      # still running (or a process that took its number)
            except ProcessLookupError:
                shutil.rmtree(d, ignore_errors=True)
                gone.append(d)
            except OSError:
                continue
    return gone


def _memory_folder(course: WorkerCourse) -> Path:
    """A folder for the course's throw-away gradebook in memory (``/dev/shm``) where there
    is one: every submission's rows are committed there and read back, and on disk each
    commit waits for the disk (some 70 ms a notebook here) for rows nobody keeps."""
    import tempfile
    shm = Path("/dev/shm")
    if shm.is_dir() and os.access(shm, os.W_OK):
        course.shm = Path(tempfile.mkdtemp(prefix=f"vrmath-grade-{os.getpid()}-", dir=shm))
        return course.shm
    return course.dir / "course"


def _kernel_pool(config: Any, release: Path, size: int, budget: Any) -> Any:
    """Kernels started ahead of need for the notebooks of ``release`` (sandbox only)."""
    from .sandbox import KernelPool
    nbs = sorted(release.glob("*.ipynb"))
    name = "python3"
    if nbs:
        name = json.loads(nbs[0].read_text()).get("metadata", {}).get("kernelspec", {}).get("name", name)
    # a fixed folder: the submission's is not known when the kernel starts
    return KernelPool(config, cwd=f"/home/student/{release.name}", kernel_name=name, size=size, budget=budget)


_SPEEDUPS: list[Any] = []


def _speedups_for_this_process(speedups: Any) -> None:
    """nbgrader's schema checked once per schema, for the life of this process."""
    if not _SPEEDUPS:
        ctx = speedups()
        ctx.__enter__()
        _SPEEDUPS.append(ctx)


#: the course this process grades now (one at a time)
_CURRENT: dict[str, WorkerCourse] = {}


def _worker_course(course: Course) -> WorkerCourse:
    current = _CURRENT.get("course")
    if current is not None and current.key == course.key:
        return current
    forget()
    _CURRENT["course"] = WorkerCourse(course)
    return _CURRENT["course"]


def forget(key: str | None = None) -> bool:
    """Close this process's course (only if it is ``key``, when given): its kernels are
    killed and its copy of the release, the hidden tests and the submissions removed."""
    current = _CURRENT.get("course")
    if current is None or key is not None and current.key != key:
        return False
    del _CURRENT["course"]
    current.close()
    return True


def _this_worker() -> Any:
    """The Dask worker running this task, or None (the grading process itself)."""
    if "distributed" not in sys.modules:
        return None
    from distributed import get_worker
    try:
        return get_worker()
    except ValueError:
        return None


def grade_submission(course: Course, student: str, files: dict[str, bytes],
                     extension: timedelta | None = None, more: bool = True) -> Graded:
    """The task of one submission: autograde ``files`` (the student's hand-in) in this
    process's copy of ``course`` (made on its first task).  Never raises: a failure is a
    :class:`Graded` with status "failed" and the traceback."""
    import traceback
    worker = _this_worker()
    name = worker.address if worker is not None else f"pid {os.getpid()}"
    try:
        if worker is not None and worker.state.nthreads > 1:
            raise RuntimeError(f"the Dask worker {name} runs {worker.state.nthreads} threads: start "
                               "grading workers with `dask worker --nthreads 1` (--nworkers N for more)")
        graded = _worker_course(course).grade(student, files, extension, more)
    except Exception:
        graded = Graded(student, error=traceback.format_exc()[-3000:])
    graded.worker = name
    return graded


def _identity(x: Any) -> Any:
    """A task whose result is its argument: the course sent once, recomputed by the
    scheduler (not lost) if the worker holding it dies."""
    return x


def _teardown() -> None:
    """A closing worker removes its course; its kernels die with it anyway (bwrap's
    ``--die-with-parent``) if they cannot be killed from here."""
    current = _CURRENT.pop("course", None)
    if current is not None:
        try:
            current.close()
        except Exception:
            shutil.rmtree(current.dir, ignore_errors=True)


def cleanup_plugin() -> Any:
    """A ``distributed.WorkerPlugin`` calling :func:`_teardown` when its worker closes (for
    a class that ends without :func:`forget`: the client died, the cluster was shut)."""
    from distributed import WorkerPlugin

    class VrmathGradingCleanup(WorkerPlugin):
        name = "vrmath-grading-cleanup"

        def teardown(self, worker: Any) -> None:
            _teardown()
    return VrmathGradingCleanup()


# ---------------------------------------------------------------------------------------
# the client's writes
# ---------------------------------------------------------------------------------------
def store(gb: Any, api: Any, assignment: str, graded: Graded) -> None:
    """Write one :class:`Graded` into the class gradebook ``gb`` and the class's
    ``autograded/`` folder, replacing what that student had (so writing it twice leaves one)."""
    from nbgrader.api import MissingEntry
    student = graded.student
    gb.update_or_create_student(student)
    try:
        gb.remove_submission(assignment, student)
    except MissingEntry:
        pass
    rows = graded.rows
    if rows is not None:
        kw: dict[str, Any] = {}
        if rows.get("timestamp") is not None:
            kw["timestamp"] = rows["timestamp"]
        if rows.get("extension") is not None:
            kw["extension"] = rows["extension"]
        sub = gb.add_submission(assignment, student, **kw)
        for nb in sub.notebooks:
            got = rows["notebooks"].get(nb.name)
            if got is None:
                continue
            nb.late_submission_penalty = got["late_submission_penalty"]
            nb.flagged = bool(got["flagged"])
            for g in nb.grades:
                for attr, value in got["grades"].get(g.name, {}).items():
                    setattr(g, attr, value)
            for c in nb.comments:
                for attr, value in got["comments"].get(c.name, {}).items():
                    setattr(c, attr, value)
        gb.db.commit()
    cd = api.coursedir
    dest = Path(cd.format_path(cd.autograded_directory, student, assignment))
    if dest.exists():
        shutil.rmtree(dest)
    if graded.files:
        part = dest.with_name(f".{dest.name}.part")
        shutil.rmtree(part, ignore_errors=True)
        for rel, (data, mode) in graded.files.items():
            _write_files(part, {rel: data})
            os.chmod(part / rel, mode)
        os.rename(part, dest)


def old_extension(gb: Any, assignment: str, student: str) -> timedelta | None:
    """The extension granted to ``student`` for ``assignment`` in the class gradebook."""
    from nbgrader.api import MissingEntry
    try:
        return gb.find_submission(assignment, student).extension
    except MissingEntry:
        return None




# ---------------------------------------------------------------------------------------
# the cluster
# ---------------------------------------------------------------------------------------
@contextmanager
def dask_client(scheduler: str | None, jobs: int, wait: float = 600.0) -> Iterator[tuple[Any, int]]:
    """A Dask client and the number of workers: of the scheduler at ``scheduler``, else of
    a ``LocalCluster`` of ``jobs`` processes with one thread each (closed on leaving).

    The address used is printed on stderr.  Workers with more than one thread are
    refused (see the module docstring)."""
    from distributed import Client, LocalCluster
    with ExitStack() as stack:
        if scheduler:
            client = stack.enter_context(Client(scheduler, set_as_default=False, timeout=60))
            if not client.nthreads():
                print(f"vrmath-grade: waiting for a Dask worker to join {scheduler} "
                      f"(`dask worker {scheduler} --nthreads 1`)", file=sys.stderr, flush=True)
                try:
                    client.wait_for_workers(1, timeout=wait)
                except TimeoutError:
                    raise SystemExit(f"no Dask worker joined the scheduler {scheduler} in {wait:g} s") from None
            where = f"the Dask scheduler {client.scheduler.address}"
        else:
            cluster = stack.enter_context(LocalCluster(
                n_workers=max(1, jobs), threads_per_worker=1, processes=True, dashboard_address=None,
                silence_logs=logging.ERROR, preload=["vrmath.grading.dask_preload"]))
            client = stack.enter_context(Client(cluster, set_as_default=False))
            where = f"a local Dask cluster, scheduler {cluster.scheduler_address}"
        threads = client.nthreads()
        many = {w: n for w, n in threads.items() if n > 1}
        if many:
            raise SystemExit(f"Dask workers with more than one thread ({', '.join(sorted(many))}): start "
                             f"grading workers with `dask worker ADDRESS --nthreads 1` (--nworkers N for more)")
        client.register_plugin(cleanup_plugin(), name="vrmath-grading-cleanup")
        print(f"vrmath-grade: grading on {where} ({len(threads)} worker(s))", file=sys.stderr, flush=True)
        yield client, max(1, len(threads))


class LocalClusterAhead:
    """:func:`dask_client` of a local cluster of ``jobs`` processes, started in a thread
    at once; calling the object waits until it is up and returns ``(client, workers)``.

    The cluster starts, and its workers import nbgrader (:mod:`.dask_preload`), while the
    caller imports nbgrader itself and reads the course: a class's first grades come about
    3 s sooner on 2 cores.  :meth:`close` (or leaving ``with``) shuts it down."""

    def __init__(self, jobs: int) -> None:
        import threading
        self._stack = ExitStack()
        self._up: tuple[Any, int] | None = None
        self._error: BaseException | None = None
        self._told = False
        self._thread = threading.Thread(target=self._start, args=(jobs,), name="vrmath-local-cluster",
                                        daemon=True)
        self._thread.start()

    def _start(self, jobs: int) -> None:
        try:
            self._up = self._stack.enter_context(dask_client(None, jobs))
        except BaseException as e:  # raised in the caller's thread, by __call__
            self._error = e

    def up(self) -> bool:
        """Whether the start is over (the cluster is up, or failed to start)."""
        return not self._thread.is_alive()

    def usable(self) -> bool:
        """Up and working; a cluster that failed to start says why, once, on stderr (the
        grading process then grades alone)."""
        if not self.up():
            return False
        if self._error is not None and not self._told:
            self._told = True
            print(f"vrmath-grade: the local Dask cluster did not start ({self._error!r}); "
                  f"grading in this process alone", file=sys.stderr, flush=True)
        return self._error is None

    def __call__(self) -> tuple[Any, int]:
        self._thread.join()
        if self._error is not None:
            raise self._error
        assert self._up is not None
        return self._up

    def close(self) -> None:
        self._thread.join()
        self._stack.close()

    def __enter__(self) -> LocalClusterAhead:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def forget_everywhere(client: Any, key: str, timeout: float = 60.0) -> None:
    """Every worker closes the course ``key`` (:func:`forget`): its waiting kernels are
    killed and its copy of the release, hidden tests and submissions removed."""
    from distributed import wait
    futures = [client.submit(forget, key, workers=[w], allow_other_workers=False, pure=False,
                             key=f"vrmath-forget-{os.urandom(6).hex()}") for w in client.nthreads()]
    try:
        wait(futures, timeout=timeout)
    except Exception:   # a worker busy or gone: its plugin removes the course when it closes
        pass
