"""``vrmath-grade ASSIGNMENT``: audit, sandboxed autograde and feedback for a class.

For every submission in ``$VRMATH_GRADING_DIR/submitted/*/ASSIGNMENT``:

1. the static audit against the release (:mod:`vrmath.grading.audit`: repaired locked
   cells, stray files, code for review; none of it changes a score);
2. the student's previous grades are removed from the gradebook (a failed run must
   never leave an older score standing), then ``nbgrader autograde`` runs as one Dask
   task per submission (:mod:`vrmath.grading.dask_grading`): in this process and on a
   ``LocalCluster`` of ``--jobs`` - 1 processes (which joins once it is up; ``--jobs 1``:
   this process alone), or on the ``dask worker`` processes of ``--scheduler`` (other
   machines, SLURM).  Each task grades in its
   worker's own copy of the release with a gradebook of its own, in the bubblewrap
   sandbox (:mod:`vrmath.grading.sandbox`), each notebook in a kernel of its own that was
   started while the notebook before it was graded (``--prestart``), with the runtime
   audit (:mod:`vrmath.grading.integrity`): a test cell that runs while what it relies on
   was tampered with scores 0, and its output says why.  The task sends back the
   autograded notebooks, every cell's grade and the findings; this process alone writes
   the class gradebook (sqlite on local disk or any SQLAlchemy URL, PostgreSQL for a
   hub) and ``autograded/``;
3. ``nbgrader generate_feedback`` writes the students' HTML (hidden tests removed; a
   summary of every test cell's score and reason at the top, the grader's findings that
   changed a score with their reason; maths as MathML, no CDN), in one batch for the class.

What each assignment grades is declared once, in :mod:`vrmath.grading.assignments`.

A progress bar runs on stderr; a summary table (one line per student: score, status,
findings counted by level) is printed and written with every finding to
``$VRMATH_GRADING_DIR/reports/ASSIGNMENT.{csv,json}``.  The exit status is 1 if any
submission could not be graded.  Only ``--help`` and argument errors are answered
without importing nbgrader.
"""
from __future__ import annotations

import argparse
import csv
import json
import logging
import os
import shutil
import sys
from contextlib import ExitStack
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

from .audit import Finding
from .dask_grading import sandbox_config  # public here, as before

if TYPE_CHECKING:
    from traitlets.config import Config

__all__ = ["Result", "grade_assignment", "main", "sandbox_config"]


@dataclass
class Result:
    """The outcome for one student."""

    student: str
    status: str = "graded"                      #: "graded" or "failed"
    score: float = 0.0
    max_score: float = 0.0
    cells: dict[str, float] = field(default_factory=dict)
    findings: list[Finding] = field(default_factory=list)
    error: str = ""

    @property
    def flags(self) -> str:
        """One short line: the findings counted by level, the worst one quoted."""
        parts = []
        for level in ("tampering", "review", "note"):
            these = [f for f in self.findings if f.severity == level]
            if these:
                word = {"tampering": "tampering", "review": "for review", "note": "notes"}[level]
                parts.append(f"{len(these)} {word}")
        worst = next((f for level in ("tampering", "review") for f in self.findings
                      if f.severity == level), None)
        line = ", ".join(parts)
        if worst is not None:
            line += f" (first: {worst.cell}: {worst.message})"
        return line[:117] + "..." if len(line) > 120 else line


def _preconditions(root: Path, overrides: Any, assignment: str, students: Sequence[str] | None) -> set[str]:
    """The students who submitted ``assignment``; stop at once (SystemExit saying what to
    do) if there is no release of it, it is not in the gradebook, or nobody submitted it:
    checked with the course's layout (:func:`vrmath.grading.course_paths`) before nbgrader
    is imported."""
    import sqlite3

    from . import course_paths
    paths = course_paths(root, overrides)
    fix = f"run `nbgrader generate_assignment {assignment} --force` first"
    release = Path(paths["release_directory"]) / assignment
    if not release.is_dir():
        raise SystemExit(f"no release {release}: {fix}")
    url = paths["db_url"]
    if url.startswith("sqlite:///"):
        db = Path(url[len("sqlite:///"):])
        found = False
        if db.is_file():
            con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
            try:
                found = bool(con.execute("SELECT 1 FROM assignment WHERE name = ?", (assignment,)).fetchone())
            except sqlite3.Error:
                found = False
            finally:
                con.close()
        if not found:
            raise SystemExit(f"{assignment} is not in the gradebook {db}: {fix}")
    base = Path(paths["submitted_directory"])
    present = {p.parent.name for p in base.glob(f"*/{assignment}") if p.is_dir()}
    if not present or students and not set(students) & present:
        who = "" if not students else f" by {', '.join(students)}"
        raise SystemExit(f"no submissions of {assignment}{who} in {base}: nothing to grade "
                         f"(collect them first, e.g. `nbgrader collect {assignment}`)")
    return present


def _submissions(api: Any, assignment: str) -> list[str]:
    base = Path(api.coursedir.submitted_directory)
    base = base if base.is_absolute() else Path(api.coursedir.root) / base
    return sorted(p.parent.name for p in base.glob(f"*/{assignment}") if p.is_dir())


def _zero(gb: Any, assignment: str, student: str) -> None:
    """A failed submission scores 0: nothing it half-wrote, nor an old grade, may count."""
    from nbgrader.api import MissingEntry
    try:
        sub = gb.find_submission(assignment, student)
    except MissingEntry:
        return
    for nb in sub.notebooks:
        for g in nb.grades:
            g.auto_score = 0.0
            g.manual_score = None
    gb.db.commit()


def _read_back(gb: Any, assignment: str, res: Result) -> None:
    from nbgrader.api import MissingEntry
    try:
        sub = gb.find_submission(assignment, res.student)
    except MissingEntry:
        return
    res.score, res.max_score = float(sub.score), float(sub.max_score)
    res.cells = {g.name: float(g.score) for nb in sub.notebooks for g in nb.grades}


def grade_assignment(assignment: str, *, root: Path | None = None, students: Sequence[str] | None = None,
                     sandbox: bool = True, timeout: int | None = None,
                     feedback: bool | Sequence[str] = True,
                     progress: bool = True, overrides: Config | None = None,
                     penalties: bool = True, jobs: int = 1, prestart: int = 1,
                     scheduler: str | None = None) -> list[Result]:
    """Audit, autograde and return feedback for every (or the given) submission.

    Each submission is one task (:func:`vrmath.grading.dask_grading.grade_submission`),
    graded in a worker's own copy of the course; this process alone writes the class
    gradebook and the ``autograded/`` folder, as the results arrive, then writes the
    feedback.

    Parameters
    ----------
    assignment : str
        Assignment name, e.g. ``"ps1_quaternions"``.
    root : Path, optional
        Course root (default: found from the current folder).
    students : sequence of str, optional
        Only these students.
    sandbox : bool
        Run the grading kernels under bubblewrap (default True).
    timeout : int, optional
        Seconds per cell (default: ``Execute.timeout`` of ``nbgrader_config.py``).
    feedback : bool or sequence of str
        Generate feedback (for everyone, or for these students only).
    progress : bool
        Show a progress bar.
    overrides : traitlets Config, optional
        Extra nbgrader configuration.
    penalties : bool
        Score 0 the test cells the runtime audit found tampered with (default True;
        False only reports, to test the sandbox's defences alone).
    jobs : int
        Without a scheduler: the grading processes, this one and ``jobs - 1`` workers of
        a Dask ``LocalCluster`` (one thread each), which take their share from the moment
        the cluster is up (:func:`_shared`); 2 suits a 2-core machine; 1 grades in this
        process alone, without Dask.
    prestart : int
        Sandboxed kernels each grading process keeps starting ahead of need
        (:class:`vrmath.grading.sandbox.KernelPool`; each grades one notebook and is
        then killed); 0 starts each kernel when its notebook comes up.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://HOST:PORT``) whose ``dask worker``
        processes grade (default ``$DASK_SCHEDULER_ADDRESS``, read now, not when dask was
        imported); ``jobs`` is then ignored.

    Returns
    -------
    list of Result
    """
    from .pipeline import course_root
    root = Path(root) if root else course_root()
    present = _preconditions(root, overrides, assignment, students)
    scheduler = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS") or None
    with ExitStack() as early:
        cluster = None
        n = len(students) if students else len(present)
        if not scheduler and jobs > 1 and n > 1:
            # this process is one of the `jobs` graders; the other ones are the cluster's
            from .dask_grading import LocalClusterAhead
            cluster = early.enter_context(LocalClusterAhead(min(jobs, n) - 1))
        return _grade(assignment, root, students, sandbox, timeout, feedback, progress, overrides,
                      penalties, jobs, prestart, scheduler, cluster)


def _grade(assignment: str, root: Path, students: Sequence[str] | None, sandbox: bool,
           timeout: int | None, feedback: bool | Sequence[str], progress: bool,
           overrides: Config | None, penalties: bool, jobs: int, prestart: int,
           scheduler: str | None, cluster: Any) -> list[Result]:
    """:func:`grade_assignment` once its preconditions hold; ``cluster``: the local
    cluster starting meanwhile (:class:`~vrmath.grading.dask_grading.LocalClusterAhead`), or None."""
    from .pipeline import defer_iri_grammar, load_config
    defer_iri_grammar()                 # before nbgrader is imported: 1.7 s less
    course_config = load_config(root)

    import warnings

    from nbgrader.api import MissingEntry
    from sqlalchemy.exc import SAWarning
    from tqdm import tqdm
    from traitlets.config import Config
    # nbgrader's own session handling after a removed submission; harmless
    warnings.filterwarnings("ignore", category=SAWarning)

    from . import dask_grading as dg
    from .audit import audit_submission
    from .feedback import feedback_config
    from .pipeline import gradebook, nbgrader_api, nbgrader_speedups
    cfg = Config()
    cfg.merge(feedback_config())        # per-cell summary, maths without a CDN
    if overrides is not None:
        cfg.merge(overrides)
    api = nbgrader_api(root, cfg)
    api.log.setLevel(logging.WARNING)
    cd = api.coursedir
    release = Path(cd.format_path(cd.release_directory, ".", assignment))
    names = list(students) if students else _submissions(api, assignment)
    sub_root = Path(cd.format_path(cd.submitted_directory, ".", "."))
    results = {st: Result(st) for st in names}
    bar = tqdm(total=len(names), desc=f"grading {assignment}", unit="nb", disable=not progress,
               file=sys.stderr)
    with ExitStack() as stack:
        stack.enter_context(nbgrader_speedups())
        with gradebook(api) as gb:
            course = dg.make_course(api, gb, assignment, course_config, overrides, sandbox=sandbox,
                                    timeout=timeout, penalties=penalties,
                                    prestart=prestart if sandbox and names else 0)
        here = client = None
        if sandbox and names and not scheduler:
            # this machine's workers find vrmath's kernels compiled (once, not each of them)
            from .sandbox import kept_numba_cache
            try:
                kept_numba_cache()
            except OSError:     # no writable cache folder: each worker compiles for itself
                pass
        if scheduler:
            client, workers = stack.enter_context(dg.dask_client(scheduler, jobs))
            course_key = _send_course(client, course)
        else:
            # in this process too: kernels boot while the submissions are audited, and
            # later each while the notebook before it is graded
            here = dg.WorkerCourse(course)
            stack.callback(here.close)
            here.warm()
            workers = 1
            if cluster is not None:
                stack.callback(cluster.close)       # before the feedback, as a cluster of its own
        todo = []
        with gradebook(api) as gb:
            for i, res in enumerate(results.values()):
                res.findings = audit_submission(release, sub_root / res.student / assignment, assignment)
                extension = dg.old_extension(gb, assignment, res.student)
                try:       # no old grade may outlive a run that fails
                    gb.remove_submission(assignment, res.student)
                except MissingEntry:
                    pass
                # ... nor old feedback (a failed run writes none)
                old = Path(cd.format_path(cd.feedback_directory, res.student, assignment))
                if old.is_dir():
                    shutil.rmtree(old)
                    if not any(old.parent.iterdir()):
                        old.parent.rmdir()
                args = (res.student, dg.submission_files(api, assignment, res.student), extension,
                        i < len(names) - workers)
                if client is not None:    # on the scheduler's workers while the next ones are audited
                    todo.append(client.submit(dg.grade_submission, course_key, *args, pure=False,
                                              key=f"vrmath-grade-{res.student}-{os.urandom(4).hex()}"))
                else:
                    todo.append(args)
        with gradebook(api) as gb:
            for graded in _graded(todo, here, client, cluster, course):
                res = results[graded.student]
                dg.store(gb, api, assignment, graded)
                res.status, res.error = graded.status, graded.error
                res.findings += graded.findings
                bar.update()
        if client is not None:
            dg.forget_everywhere(client, course.key)
        elif cluster is not None and cluster.up() and cluster.usable():
            dg.forget_everywhere(cluster()[0], course.key)
    bar.close()
    with gradebook(api) as gb:
        for res in results.values():
            if res.status != "graded":
                _zero(gb, assignment, res.student)
            _read_back(gb, assignment, res)
    out = list(results.values())
    if feedback:
        wanted = out if feedback is True else [r for r in out if r.student in set(feedback)]
        _feedback(api, assignment, [r for r in wanted if r.status == "graded"], progress)
    return out


def _send_course(client: Any, course: Any) -> Any:
    """The course as a task of its own: sent once, kept by the scheduler for every grading task."""
    from . import dask_grading as dg
    return client.submit(dg._identity, course, key=f"vrmath-course-{course.key}-{os.urandom(4).hex()}",
                         pure=False)


def _graded(todo: list[Any], here: Any, client: Any, cluster: Any = None, course: Any = None) -> Any:
    """The :class:`~vrmath.grading.dask_grading.Graded` of every task, as each is done.

    ``todo``: futures on the scheduler's workers (``client``), or the arguments of
    ``here.grade`` (this process's course), which shares them with the local ``cluster``'s
    workers once it is up (:func:`_shared`)."""
    if client is not None:
        yield from _as_done(todo)
    elif cluster is None:
        for args in todo:
            yield here.grade(*args)
    else:
        yield from _shared(todo, here, cluster, course)


def _as_done(futures: list[Any]) -> Any:
    from distributed import as_completed

    from . import dask_grading as dg
    if not futures:
        return
    for fut in as_completed(futures, loop=futures[0].client.loop):
        try:
            yield fut.result()
        except Exception as e:   # its workers kept dying (Dask gave up on it): that student fails
            yield dg.Graded(_student_of(fut), error=f"the grading task was lost: {e!r}")


def _shared(todo: list[Any], here: Any, cluster: Any, course: Any) -> Any:
    """Grade ``todo`` here, one submission at a time, and on the local cluster's workers
    from the moment it is up: each worker holds at most one task running and one waiting,
    so this process keeps its share.  This process starts at once (its kernel booted while
    it audited); the cluster's workers join a few seconds later."""
    from collections import deque

    from . import dask_grading as dg
    queue = deque(todo)
    running: list[Any] = []
    client = course_key = None
    workers = 0
    while queue:
        if client is None and cluster.up() and cluster.usable():
            client, workers = cluster()
            course_key = _send_course(client, course)
        while client is not None and queue and len(running) < 2 * workers:
            student, files, extension, _ = queue.pop()     # the cluster takes from the end
            running.append(client.submit(dg.grade_submission, course_key, student, files, extension,
                                         bool(queue), pure=False,
                                         key=f"vrmath-grade-{student}-{os.urandom(4).hex()}"))
        if queue:
            student, files, extension, _ = queue.popleft()
            yield here.grade(student, files, extension, bool(queue))
        done = [f for f in running if f.done()]
        running = [f for f in running if all(f is not d for d in done)]
        yield from _as_done(done)
    yield from _as_done(running)


def _student_of(fut: Any) -> str:
    """The student of a grading task (its key is ``vrmath-grade-STUDENT-RANDOM``)."""
    return str(fut.key)[len("vrmath-grade-"):].rsplit("-", 1)[0]


def _feedback(api: Any, assignment: str, graded: list[Result], progress: bool) -> None:
    """generate_feedback for these students: in one nbgrader batch (a third faster than
    one call each), every other autograded student excluded; one call each if the batch
    fails, so that the failure is reported for the student it belongs to."""
    from tqdm import tqdm
    if not graded:
        return
    cd = api.coursedir
    auto = Path(cd.format_path(cd.autograded_directory, ".", "."))
    present = {p.parent.name for p in auto.glob(f"*/{assignment}") if p.is_dir()}
    names = {r.student for r in graded}
    if len(graded) > 1 and not any("," in s for s in present | names):
        before = cd.student_id_exclude
        cd.student_id_exclude = ",".join(sorted(present - names))
        try:
            out = api.generate_feedback(assignment, "*", force=True)
        finally:
            cd.student_id_exclude = before
        if out["success"]:
            return
    for res in tqdm(graded, desc="feedback", unit="nb", disable=not progress, file=sys.stderr):
        out = api.generate_feedback(assignment, res.student, force=True)
        if not out["success"]:
            res.error = "feedback failed: " + (out.get("error") or "")[-500:]


def summary_table(results: Sequence[Result]) -> str:
    """The results as an aligned text table."""
    rows = [("student", "score", "status", "findings")]
    for r in results:
        rows.append((r.student, f"{r.score:g} / {r.max_score:g}", r.status, r.flags or "-"))
    widths = [max(len(row[i]) for row in rows) for i in range(3)]
    lines = []
    for n, row in enumerate(rows):
        lines.append("  ".join(row[i].ljust(widths[i]) for i in range(3)) + "  " + row[3])
        if n == 0:
            lines.append("  ".join("-" * w for w in widths) + "  " + "-" * 11)
    return "\n".join(lines)


def _write_reports(root: Path, assignment: str, results: Sequence[Result]) -> Path:
    from . import grading_dir
    out = grading_dir(root) / "reports"
    out.mkdir(parents=True, exist_ok=True)
    with open(out / f"{assignment}.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["student", "score", "max_score", "status", "flags"])
        for r in results:
            w.writerow([r.student, r.score, r.max_score, r.status, r.flags])
    data = [dict(asdict(r), findings=[asdict(f) for f in r.findings]) for r in results]
    (out / f"{assignment}.json").write_text(json.dumps(data, indent=1))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point (``vrmath-grade``)."""
    p = argparse.ArgumentParser(
        prog="vrmath-grade",
        description="Audit, autograde (in a bubblewrap sandbox) and return feedback for every "
                    "submission of an assignment. Run from the course root.")
    p.add_argument("assignment", help="assignment name, e.g. ps1_quaternions")
    p.add_argument("--student", action="append", dest="students", help="only this student (repeatable)")
    p.add_argument("--no-sandbox", action="store_true", help="plain nbgrader kernels (no bubblewrap)")
    p.add_argument("--timeout", type=int, help="seconds per cell (default from nbgrader_config.py)")
    p.add_argument("--no-feedback", action="store_true", help="skip generate_feedback")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1),
                   help="grading processes: this one and a local Dask cluster of JOBS - 1 "
                        "workers (default: 2, or 1 on a 1-core machine; 1: this process alone, "
                        "without Dask)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="grade on the `dask worker` processes of this Dask scheduler (default: "
                        "$DASK_SCHEDULER_ADDRESS; else this process and a local cluster)")
    p.add_argument("--prestart", type=int, default=1,
                   help="sandboxed kernels each grading process starts ahead of need (default 1; "
                        "0: each kernel starts when its notebook comes up)")
    a = p.parse_args(argv)
    from .pipeline import course_root
    root = course_root()
    results = grade_assignment(a.assignment, root=root, students=a.students, sandbox=not a.no_sandbox,
                               timeout=a.timeout, feedback=not a.no_feedback, progress=not a.quiet,
                               jobs=a.jobs, prestart=a.prestart, scheduler=a.scheduler)
    print(summary_table(results))
    out = _write_reports(root, a.assignment, results)
    failed = [r for r in results if r.status != "graded"]
    for r in failed:
        print(f"\n{r.student}: grading failed (score 0):\n{r.error}", file=sys.stderr)
    print(f"\n{len(results)} submission(s), {len(failed)} failed; reports in {out}")
    return 1 if failed else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
