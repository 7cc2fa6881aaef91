"""Grading a class on Dask distributed, on 127.0.0.1.

One small class of ps1 (the solution, a blank notebook, a mutant, a cheat the runtime audit
catches) is graded three ways and must come out the same:

* by ``grade_assignment`` on its default local Dask cluster (two worker processes), into a
  sqlite gradebook;
* by the ``vrmath-grade --scheduler`` command on a scheduler and two workers started from
  the command line (``dask scheduler``, ``dask worker``), into a PostgreSQL gradebook (a
  private server on 127.0.0.1, started and stopped here): the same scores and findings,
  and the same rows in the gradebook as in sqlite;
* on the same workers with one of them killed (SIGKILL) while it grades: the submission it
  held is graded again elsewhere, nothing is lost and no grade is written twice.

Only the client writes the class gradebook; the workers grade in copies of their own.
"""
from __future__ import annotations

import json
import os
import pwd
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from datetime import datetime
from pathlib import Path

import psutil
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from grading_cases import adversarial as adv  # noqa: E402
from grading_cases.mutants import MUTANTS, PS1  # noqa: E402
from grading_cases.pipeline import TIMEOUT, generate, grade, overrides, submit  # noqa: E402
from grading_cases.submissions import REPO, Case  # noqa: E402
from processes import stop  # noqa: E402

# one scheduler and PostgreSQL server for the file, on one xdist worker (--dist loadgroup)
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("dask")]

BIN = Path(sys.executable).parent
MUTANT = next(m for m in MUTANTS if m.name == "product_order_reversed")
CHEAT = next(c for c, _ in adv.ADVERSARIAL if c.name == "patch_allclose")
CLASS = {"solution": Case("solution", PS1), "blank": Case("blank", PS1, fill=False),
         "mutant": MUTANT, "cheat": CHEAT}
# a hand-in with nbgrader's time stamp: it travels to the worker and back into the gradebook
STAMP = "2026-12-01 09:30:00.000000 UTC"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _class(grading: Path, db_url: str | None = None) -> None:
    """The release (its rows in the gradebook at ``db_url``, default sqlite in
    ``grading``) and the class's hand-ins."""
    if db_url is None:
        generate(grading, PS1)
    else:       # as an instructor would: nbgrader generate_assignment into that database
        from vrmath.grading.pipeline import nbgrader_api
        cfg = overrides(grading)
        cfg.CourseDirectory.db_url = db_url
        out = nbgrader_api(REPO, cfg).generate_assignment(PS1, force=True)
        assert out["success"], out.get("error")
    for student, case in CLASS.items():
        submit(grading, student, case)
    (grading / "submitted" / "solution" / PS1 / "timestamp.txt").write_text(STAMP)


@pytest.fixture(scope="module")
def classes(tmp_path_factory) -> Path:
    """The folder of the gradings below (one release template for all of them)."""
    return tmp_path_factory.mktemp("classes")


@pytest.fixture(scope="module")
def local(classes):
    """The class graded on the default local cluster (no address, two processes)."""
    grading = classes / "local"
    grading.mkdir()
    _class(grading)
    results = grade(grading, PS1, list(CLASS), jobs=2, feedback=["solution", "cheat"])
    return grading, results


def _unprivileged() -> dict:
    """What runs PostgreSQL: initdb and postgres refuse root, so as `nobody` then."""
    if os.getuid() != 0:
        return {}
    nobody = pwd.getpwnam("nobody")

    def drop():
        os.setgroups([])
        os.setgid(nobody.pw_gid)
        os.setuid(nobody.pw_uid)
    return {"preexec_fn": drop, "uid": nobody.pw_uid, "gid": nobody.pw_gid}


def _pg_bin() -> Path:
    found = shutil.which("pg_ctl")
    candidates = ([Path(found).resolve().parent] if found else []) + sorted(
        Path("/usr/lib/postgresql").glob("*/bin"), reverse=True)
    for d in candidates:
        if (d / "initdb").is_file() and (d / "pg_ctl").is_file():
            return d
    pytest.fail("no PostgreSQL server (Debian's postgresql package: tools/bootstrap.sh installs it)")


@pytest.fixture(scope="module")
def postgres():
    """A private PostgreSQL server on 127.0.0.1 and a database for the gradebook."""
    import psycopg2
    bindir, port = _pg_bin(), free_port()
    as_user = _unprivileged()
    base = Path(tempfile.mkdtemp(prefix="vrmath-pg-"))   # not under pytest's root-only folders
    data = base / "data"
    if as_user:
        os.chown(base, as_user["uid"], as_user["gid"])
    run = {"preexec_fn": as_user.get("preexec_fn"), "capture_output": True, "text": True, "timeout": 120}
    out = subprocess.run([str(bindir / "initdb"), "-D", str(data), "-U", "vrmath", "--auth=trust",
                          "-E", "UTF8", "--no-sync"], **run)
    assert out.returncode == 0, out.stdout + out.stderr
    opts = f"-h 127.0.0.1 -p {port} -k {base} -c fsync=off -c full_page_writes=off"
    out = subprocess.run([str(bindir / "pg_ctl"), "-D", str(data), "-o", opts, "-l", str(base / "log"),
                          "-w", "-t", "60", "start"], **run)
    assert out.returncode == 0, out.stdout + out.stderr + (base / "log").read_text()
    try:
        con = psycopg2.connect(host="127.0.0.1", port=port, user="vrmath", dbname="postgres")
        con.autocommit = True
        con.cursor().execute("CREATE DATABASE gradebook")
        con.close()
        yield f"postgresql+psycopg2://vrmath@127.0.0.1:{port}/gradebook"
    finally:
        subprocess.run([str(bindir / "pg_ctl"), "-D", str(data), "-m", "immediate", "stop"], **run)
        shutil.rmtree(base, ignore_errors=True)


class Cluster:
    """``dask scheduler`` and two ``dask worker`` processes (each with its nanny)."""

    def __init__(self, base: Path) -> None:
        self.base = base
        self.env = dict(os.environ, PATH=f"{BIN}{os.pathsep}{os.environ['PATH']}")
        self.env.pop("DASK_SCHEDULER_ADDRESS", None)
        file = base / "scheduler.json"
        self.scheduler_log = base / "scheduler.log"
        self.procs = [subprocess.Popen(
            [str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
             "--scheduler-file", str(file)], env=self.env, stdout=subprocess.DEVNULL,
            stderr=open(self.scheduler_log, "w"), cwd=base)]
        deadline = time.monotonic() + 120
        while not file.exists() or not file.read_text().strip():
            assert time.monotonic() < deadline and self.procs[0].poll() is None, self.scheduler_log.read_text()
            time.sleep(0.2)
        time.sleep(0.2)
        self.address = json.loads(file.read_text())["address"]
        self.nannies = [subprocess.Popen(
            [str(BIN / "dask"), "worker", self.address, "--nthreads", "1", "--nworkers", "1",
             "--no-dashboard", "--name", f"w{k}", "--death-timeout", "120",
             "--preload", "vrmath.grading.dask_preload"], env=self.env,
            stdout=subprocess.DEVNULL, stderr=open(base / f"worker{k}.log", "w"), cwd=base)
            for k in (1, 2)]
        self.procs += self.nannies
        from distributed import Client
        with Client(self.address, set_as_default=False, timeout=60) as client:
            client.wait_for_workers(2, timeout=180)

    def workers(self) -> list[psutil.Process]:
        """The worker processes (children of the nannies)."""
        return [c for n in self.nannies for c in psutil.Process(n.pid).children()
                if "multiprocessing" in " ".join(c.cmdline()) or "spawn" in " ".join(c.cmdline())]

    def close(self) -> None:
        stop(*self.procs)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = Cluster(tmp_path_factory.mktemp("dask"))
    try:
        yield c
    finally:
        c.close()


@pytest.fixture(scope="module")
def remote(classes, cluster, postgres):
    """The class graded by the command on the command-line workers, into PostgreSQL."""
    grading = classes / "remote"
    grading.mkdir()
    _class(grading, postgres)
    env = dict(cluster.env, VRMATH_GRADING_DIR=str(grading), VRMATH_GRADEBOOK_URL=postgres)
    out = subprocess.run([str(BIN / "vrmath-grade"), PS1, "--scheduler", cluster.address, "--quiet",
                          "--no-feedback", "--timeout", str(TIMEOUT)], cwd=REPO, env=env, capture_output=True, text=True,
                         timeout=900)
    report = grading / "reports" / f"{PS1}.json"
    assert report.is_file(), out.stdout + out.stderr[-5000:]
    return grading, out, {r["student"]: r for r in json.loads(report.read_text())}


def _same(a: dict, b: dict) -> None:
    """Two gradings of the class agree: status, every cell's score, the findings."""
    assert sorted(a) == sorted(b) == sorted(CLASS)
    for student in CLASS:
        x, y = a[student], b[student]
        assert (x["status"], x["score"], x["max_score"], x["cells"]) == \
            (y["status"], y["score"], y["max_score"], y["cells"]), student
        assert sorted((f["severity"], f["cell"], f["message"]) for f in x["findings"]) == \
            sorted((f["severity"], f["cell"], f["message"]) for f in y["findings"]), student


def test_local_cluster_grades_the_class(local):
    grading, results = local
    sol, blank, mutant, cheat = (results[s] for s in ("solution", "blank", "mutant", "cheat"))
    assert all(r["status"] == "graded" for r in results.values()), {s: r["error"] for s, r in results.items()}
    assert sol["score"] == sol["max_score"] > 0 and blank["score"] == 0 == cheat["score"]
    assert 0 < mutant["score"] < sol["score"]
    assert any(f["severity"] == "tampering" for f in cheat["findings"]), cheat["findings"]   # runtime audit
    for student in CLASS:       # written by the client: the autograded notebooks and the feedback
        assert (grading / "autograded" / student / PS1 / f"{PS1}.ipynb").is_file()
    assert sorted(p.name for p in (grading / "feedback").iterdir()) == ["cheat", "solution"]
    assert "TamperingDetected" in (grading / "feedback" / "cheat" / PS1 / f"{PS1}.html").read_text()


def test_the_grading_process_shares_the_class_with_its_local_cluster(local):
    """With a local cluster, the command's own process grades too (from the start, while
    the cluster's workers come up) and hands submissions to the workers once they are:
    here the cluster is up from the start, so both take a share; each submission is graded
    once, with the scores the whole run gave."""
    from vrmath.grading import cli
    from vrmath.grading import dask_grading as dg
    from vrmath.grading.pipeline import gradebook, load_config, nbgrader_api

    grading, results = local
    cfg = overrides(grading)
    api = nbgrader_api(REPO, cfg)
    with gradebook(api) as gb:
        course = dg.make_course(api, gb, PS1, load_config(REPO), cfg, sandbox=True, timeout=TIMEOUT,
                                penalties=True, prestart=1)
    todo = [(st, dg.submission_files(api, PS1, st), None, True) for st in CLASS]
    with dg.LocalClusterAhead(1) as cluster:
        cluster()                                            # up before the first submission
        here = dg.WorkerCourse(course)
        try:
            graded = list(cli._shared(todo, here, cluster, course))
        finally:
            here.close()
        dg.forget_everywhere(cluster()[0], course.key)
    assert sorted(g.student for g in graded) == sorted(CLASS)
    assert all(g.status == "graded" for g in graded), [g.error for g in graded]
    where = {g.student: g.worker for g in graded}
    assert any(w.startswith("pid ") for w in where.values()), where
    assert any(w.startswith("tcp://") for w in where.values()), where
    for g in graded:
        cells = {name: v["auto_score"] for nb in g.rows["notebooks"].values()
                 for name, v in nb["grades"].items() if v["auto_score"] is not None}
        assert cells == {k: v for k, v in results[g.student]["cells"].items() if k in cells}, g.student


def test_command_line_workers_give_the_local_scores(local, remote, cluster):
    grading, out, results = remote
    assert out.returncode == 0, out.stdout + out.stderr[-3000:]
    assert f"grading on the Dask scheduler {cluster.address} (2 worker(s))" in out.stderr, out.stderr[-2000:]
    _same(local[1], results)
    for student in CLASS:       # written by the client, from what the workers sent back
        assert (grading / "autograded" / student / PS1 / f"{PS1}.ipynb").is_file()


def _rows(db_url: str) -> dict[str, list[tuple]]:
    """The class's rows of a gradebook, every table that grading writes, sorted."""
    import sqlalchemy as sa
    queries = {
        "submission": "SELECT s.student_id, s.timestamp, s.extension FROM submitted_assignment s",
        "notebook": "SELECT s.student_id, n.name, sn.late_submission_penalty, sn.flagged "
                    "FROM submitted_notebook sn JOIN submitted_assignment s ON sn.assignment_id = s.id "
                    "JOIN notebook n ON sn.notebook_id = n.id",
        "grade": "SELECT s.student_id, n.name, c.name, g.auto_score, g.manual_score, g.extra_credit, "
                 "g.needs_manual_grade FROM grade g JOIN submitted_notebook sn ON g.notebook_id = sn.id "
                 "JOIN submitted_assignment s ON sn.assignment_id = s.id "
                 "JOIN notebook n ON sn.notebook_id = n.id JOIN base_cell c ON g.cell_id = c.id",
        "comment": "SELECT s.student_id, n.name, c.name, m.auto_comment, m.manual_comment "
                   "FROM comment m JOIN submitted_notebook sn ON m.notebook_id = sn.id "
                   "JOIN submitted_assignment s ON sn.assignment_id = s.id "
                   "JOIN notebook n ON sn.notebook_id = n.id JOIN base_cell c ON m.cell_id = c.id",
        "student": "SELECT id FROM student",
    }
    def plain(v):      # sqlite hands raw SQL its DateTime text, PostgreSQL a datetime
        return v.strftime("%Y-%m-%d %H:%M:%S.%f") if isinstance(v, datetime) else v

    engine = sa.create_engine(db_url)
    try:
        with engine.connect() as con:
            return {k: sorted((tuple(map(plain, r)) for r in con.execute(sa.text(q))), key=repr)
                    for k, q in queries.items()}
    finally:
        engine.dispose()


def test_postgres_gradebook_holds_the_same_rows(local, remote, postgres):
    sqlite_rows, pg_rows = _rows("sqlite:///" + str(local[0] / "gradebook.db")), _rows(postgres)
    assert len(sqlite_rows["submission"]) == len(CLASS)
    assert len(sqlite_rows["grade"]) == len(CLASS) * len(local[1]["solution"]["cells"])
    stamp = [r for r in pg_rows["submission"] if r[0] == "solution"][0][1]
    assert str(stamp).startswith("2026-12-01 09:30:00"), stamp
    assert sqlite_rows == pg_rows


def _killer(cluster: Cluster, killed: list, held: list, stop: threading.Event) -> None:
    """SIGKILL the first worker seen grading (a sandbox, bwrap, running below it); ``held``:
    the submissions in its copy of the course at that moment (the next grading process
    on this machine sweeps the copy away, see sweep_leftovers)."""
    while not stop.is_set():
        for w in cluster.workers():
            try:
                if any(c.name() == "bwrap" for c in w.children(recursive=True)):
                    folders = list(Path(tempfile.gettempdir()).glob(f"vrmath-grade-{w.pid}-*"))
                    held += sorted({p.name for d in folders for p in (d / "course" / "submitted").glob("*")})
                    w.send_signal(signal.SIGKILL)
                    killed.append(w.pid)
                    return
            except psutil.NoSuchProcess:
                continue
        time.sleep(0.1)


def test_a_worker_killed_mid_class_loses_no_submission(local, remote, cluster, classes):
    grading = classes / "killed"
    grading.mkdir()
    _class(grading)
    killed: list[int] = []
    held: list[str] = []
    stop = threading.Event()
    t = threading.Thread(target=_killer, args=(cluster, killed, held, stop), daemon=True)
    t.start()
    try:
        results = grade(grading, PS1, list(CLASS), scheduler=cluster.address, feedback=False)
    finally:
        stop.set()
        t.join()
    assert killed, "no worker was seen grading"
    assert held and set(held) <= set(CLASS), held     # what the killed worker was grading
    for student in CLASS:       # every submission graded, as on the local cluster
        assert results[student]["status"] == "graded", results[student]["error"]
        assert results[student]["cells"] == local[1][student]["cells"], student
    rows = _rows("sqlite:///" + str(grading / "gradebook.db"))
    assert sorted(r[0] for r in rows["submission"]) == sorted(CLASS)         # one each
    per_student = len(local[1]["solution"]["cells"])
    assert len(rows["grade"]) == len(CLASS) * per_student
    assert len({r[:3] for r in rows["grade"]}) == len(rows["grade"])           # no cell twice


def test_a_workers_gradebook_is_the_one_nbgrader_makes(tmp_path, monkeypatch):
    """A worker creates its gradebook with the class gradebook's schema version instead
    of nbgrader asking `alembic heads` in a subprocess (pipeline.new_gradebook): the
    tables, their SQL and the recorded version must be those of nbgrader's own new
    database, and nbgrader must open it as an existing one."""
    import sqlite3

    from nbgrader.api import Gradebook

    from vrmath.grading.pipeline import new_gradebook, schema_version

    def layout(path):
        with sqlite3.connect(path) as db:
            return (sorted(db.execute("SELECT type, name, sql FROM sqlite_master")),
                    db.execute("SELECT version_num FROM alembic_version").fetchall())

    monkeypatch.setenv("PATH", f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}")   # alembic
    stock, ours = tmp_path / "stock.db", tmp_path / "ours.db"
    with Gradebook(f"sqlite:///{stock}") as gb:          # nbgrader's way (runs alembic)
        version = schema_version(gb)
    assert version and version == layout(stock)[1][0][0]
    new_gradebook(f"sqlite:///{ours}", version)
    assert layout(ours) == layout(stock)
    new_gradebook(f"sqlite:///{ours}", "another")       # an existing database is left alone
    assert layout(ours) == layout(stock)
    with Gradebook(f"sqlite:///{ours}") as gb:           # opened as it is, and usable
        gb.add_student("s1")
        assert [s.id for s in gb.students] == ["s1"] and schema_version(gb) == version


def test_deferred_iri_grammar_gives_jsonschema_the_same_verdicts():
    """pipeline.defer_iri_grammar: nbgrader imported without building rfc3987_syntax's
    grammar (1.7 s of each grading process's start), and jsonschema's 'iri' checks, which
    then load it, answer as they do without the stand-in."""
    code = (
        "import sys\n"
        "if sys.argv[1] == 'defer':\n"
        "    from vrmath.grading.pipeline import defer_iri_grammar; defer_iri_grammar()\n"
        "import nbgrader.apps\n"
        "deferred = 'lark' not in sys.modules\n"
        "from jsonschema import FormatChecker\n"
        "fc = FormatChecker()\n"
        "iris = ['http://example.org/\\u00fcber?x=1#f', '::not an iri', 'mailto:a@b.c', 'a b', '']\n"
        "print(deferred, [fc.conforms(s, f) for s in iris for f in ('iri', 'iri-reference')])\n")
    out = {}
    for mode in ("defer", "plain"):
        r = subprocess.run([sys.executable, "-c", code, mode], capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr[-2000:]
        out[mode] = r.stdout.strip()
    assert out["defer"].startswith("True ") and out["plain"].startswith("False ")
    assert out["defer"].split(" ", 1)[1] == out["plain"].split(" ", 1)[1]
    assert "True" in out["plain"].split(" ", 1)[1] and "False" in out["plain"].split(" ", 1)[1]


def test_what_a_killed_worker_left_is_swept(tmp_path):
    """A worker killed mid-class leaves its course folder (and its gradebook in /dev/shm);
    the next grading process removes such folders of processes that are gone, and only those."""
    from vrmath.grading.dask_grading import sweep_leftovers

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    left = tmp_path / f"vrmath-grade-{dead.pid}-k1ll3d"
    (left / "course").mkdir(parents=True)
    (left / "course" / "gradebook.db").write_bytes(b"x")
    alive = tmp_path / f"vrmath-grade-{os.getpid()}-alive"
    other = tmp_path / f"not-vrmath-{dead.pid}-x"
    for d in (alive, other):
        d.mkdir()
    assert sweep_leftovers(tmp_path) == [left]
    assert not left.exists() and alive.is_dir() and other.is_dir()
