"""Autograding a class on Dask: notebooks per second, scaling over workers, a class of 100.

Measured in the same run, on the same submissions of ps1_quaternions (the solution and
the mutants of the test catalogue, so the notebooks run their real tests):

* plain nbgrader autograde (no sandbox, one process, one batch): the peer;
* ``vrmath-grade``'s pipeline (audit, sandboxed autograde, penalties; no feedback, which the
  peer does not do either) with its default ``--jobs 2`` (the grading process and a local
  Dask cluster of one worker, which joins once it is up), with ``--jobs 1`` (the grading
  process alone), and with ``--jobs 2`` and ``SandboxKernelManager.fork = False`` (every
  kernel started in a bwrap of its own instead of forked from a zygote, as on a machine
  without nested user namespaces);
* scaling: a Dask scheduler with 1, then 2 ``dask worker`` processes, each worker and its
  sandboxed kernels held to a core of its own (``sched_setaffinity`` before the worker
  starts; bubblewrap's children inherit it), so one worker cannot use the second core as an
  unpinned one does.  Efficiency = (rate with 2 workers) / (2 x rate with 1); target at
  least 0.9 on a quiet machine;
* a class of ``--class-size`` submissions (default 100) from release to feedback:
  ``generate_assignment`` into a fresh gradebook, then ``vrmath-grade`` with feedback on
  the default ``--jobs 2``.

Prints notebooks/second, the ratio to the peer and the machine's 1-minute load average
around each row (other work on the 2 cores shows in every row; ratios in one run compare).
It also times how fast the command answers when it has nothing to grade: ``--help``
(target: under 1 s) and a missing precondition (target: under 2 s), best of three.

    python benchmarks/bench_grading.py [--n 50] [--class-size 100] [--quick]
"""
from __future__ import annotations

import argparse
import logging
import os
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
sys.path.insert(0, str(REPO / "tests"))

from grading_cases.mutants import MUTANTS, PS1  # noqa: E402
from grading_cases.pipeline import generate, overrides, submit  # noqa: E402
from grading_cases.submissions import Case  # noqa: E402

from vrmath.grading.cli import grade_assignment  # noqa: E402
from vrmath.grading.pipeline import nbgrader_api  # noqa: E402

TIMEOUT = 20          # seconds per cell, as nbgrader_config.py says


def _class(grading: Path, n: int) -> list[str]:
    pool = [Case("solution", PS1)] + [m for m in MUTANTS if m.assignment == PS1]
    students = []
    for k in range(n):
        name = f"student{k:03d}"
        submit(grading, name, pool[k % len(pool)])
        students.append(name)
    return students


def _answer_times(tmp: Path) -> list[tuple[str, float, float]]:
    """Best-of-three wall times of ``vrmath-grade`` answering without grading."""
    exe = str(BIN / "vrmath-grade")
    env = dict(os.environ, VRMATH_GRADING_DIR=str(tmp / "empty-grading"))
    out = []
    for what, argv, target in (("vrmath-grade --help", ["--help"], 1.0),
                               ("vrmath-grade ps1_quaternions, not in the gradebook",
                                ["ps1_quaternions", "--quiet"], 2.0)):
        best = float("inf")
        for _ in range(3):
            t = time.perf_counter()
            subprocess.run([exe, *argv], cwd=REPO, env=env, capture_output=True)
            best = min(best, time.perf_counter() - t)
        out.append((what, best, target))
    return out


class PinnedWorkers:
    """``dask worker`` processes of ``address``, worker ``k`` (its nanny, the worker and
    the sandboxes it starts) held to core ``cores[k]``."""

    def __init__(self, address: str, cores: list[int], log: Path) -> None:
        self.procs = []
        for k, core in enumerate(cores):
            self.procs.append(subprocess.Popen(
                [str(BIN / "dask"), "worker", address, "--nthreads", "1", "--nworkers", "1",
                 "--no-dashboard", "--name", f"core{core}", "--preload", "vrmath.grading.dask_preload"],
                preexec_fn=lambda core=core: os.sched_setaffinity(0, {core}),
                stdout=subprocess.DEVNULL, stderr=open(log / f"worker-core{core}.log", "w")))

    def close(self) -> None:
        for p in self.procs:
            p.terminate()
        for p in self.procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()


def _scaling(students: list[str], cfg, tmp: Path, grading: Path) -> list[tuple[int, float, float]]:
    """(workers, seconds, load) with 1 and 2 pinned workers on one scheduler."""
    from distributed import Client, LocalCluster
    cores = sorted(os.sched_getaffinity(0))[:2]
    out = []
    with LocalCluster(n_workers=0, dashboard_address=None, silence_logs=logging.ERROR) as cluster, \
            Client(cluster, set_as_default=False) as client:
        for k in (1, 2):
            workers = PinnedWorkers(cluster.scheduler_address, cores[:k], tmp)
            try:
                client.wait_for_workers(k, timeout=300)
                shutil.rmtree(grading / "autograded", ignore_errors=True)
                t = time.perf_counter()
                res = grade_assignment(PS1, root=REPO, students=students, overrides=cfg, progress=False,
                                       feedback=False, timeout=TIMEOUT, scheduler=cluster.scheduler_address)
                out.append((k, time.perf_counter() - t, os.getloadavg()[0]))
                _check(res)
            finally:
                workers.close()
                deadline = time.monotonic() + 60
                while client.nthreads() and time.monotonic() < deadline:
                    time.sleep(0.2)
    return out


def _check(res) -> None:
    bad = [(r.student, r.error[-300:]) for r in res if r.status != "graded"]
    assert not bad, bad
    sol = [r for r in res if r.student == "student000"][0]
    assert sol.score == sol.max_score > 0, sol.cells


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=50, help="submissions for the rates and the scaling (default 50)")
    ap.add_argument("--class-size", type=int, default=100,
                    help="submissions of the release-to-feedback class (default 100)")
    ap.add_argument("--quick", action="store_true", help="a smoke run: --n 4 --class-size 6")
    a = ap.parse_args()
    n, size = (4, 6) if a.quick else (a.n, a.class_size)
    warnings.filterwarnings("ignore")
    loads = []
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-grading-") as tmp:
        tmp = Path(tmp)
        answers = _answer_times(tmp)
        grading = tmp / "grading"
        grading.mkdir()
        generate(grading, PS1)
        students = _class(grading, n)
        cfg = overrides(grading)

        api = nbgrader_api(REPO, cfg)
        api.log.setLevel(logging.ERROR)
        loads.append(os.getloadavg()[0])
        t = time.perf_counter()
        out = api.autograde(PS1, "*", force=True, create=True)   # one nbgrader batch
        plain = time.perf_counter() - t
        assert out["success"], out.get("error")
        rows.append(("nbgrader autograde, one batch (peer)", plain, os.getloadavg()[0]))

        from traitlets.config import Config
        unforked = Config()
        unforked.merge(cfg)
        unforked.SandboxKernelManager.fork = False
        for jobs, c, name in ((2, cfg, "vrmath-grade, sandbox, --jobs 2: + local Dask worker (default)"),
                              (1, cfg, "vrmath-grade, sandbox, --jobs 1 (in the grading process)"),
                              (2, unforked, "vrmath-grade, sandbox, --jobs 2, a bwrap per kernel (fork off)")):
            shutil.rmtree(grading / "autograded", ignore_errors=True)
            t = time.perf_counter()
            res = grade_assignment(PS1, root=REPO, students=students, overrides=c, progress=False,
                                   feedback=False, timeout=TIMEOUT, jobs=jobs)
            rows.append((name, time.perf_counter() - t, os.getloadavg()[0]))
            _check(res)

        scaling = _scaling(students, cfg, tmp, grading) if len(os.sched_getaffinity(0)) >= 2 else []
        for k, sec, load in scaling:
            rows.append((f"vrmath-grade, sandbox, {k} pinned dask worker(s), one core each", sec, load))

        # a class from release to feedback
        big = tmp / "class"
        big.mkdir()
        ccfg = overrides(big)
        t = time.perf_counter()
        out = nbgrader_api(REPO, ccfg).generate_assignment(PS1, force=True)
        release = time.perf_counter() - t
        assert out["success"], out.get("error")
        names = _class(big, size)
        t = time.perf_counter()
        res = grade_assignment(PS1, root=REPO, students=names, overrides=ccfg, progress=False,
                               feedback=True, timeout=TIMEOUT, jobs=2)
        graded = time.perf_counter() - t
        class_load = os.getloadavg()[0]
        _check(res)
        feedback = len(list((big / "feedback").rglob("*.html")))
        assert feedback == size, feedback

    print(f"{n} submissions of {PS1}")
    print(f"{'pipeline':70s} {'seconds':>8s} {'nb/s':>6s} {'vs peer':>8s} {'load':>5s}")
    for name, sec, load in rows:
        print(f"{name:70s} {sec:8.1f} {n / sec:6.2f} {plain / sec:8.2f} {load:5.1f}")
    if len(scaling) == 2:
        (_, one, _), (_, two, _) = scaling
        print(f"scaling efficiency, 2 pinned workers vs 1: {one / (2 * two):.2f} of linear "
              f"(target at least 0.9 on a quiet machine)")
    else:
        print("scaling not measured: fewer than 2 cores available to this process")
    print(f"a class of {size}, release to feedback: {release + graded:.0f} s "
          f"(release {release:.0f} s, grading and feedback {graded:.0f} s, {size / graded:.2f} nb/s; "
          f"--jobs 2; load {class_load:.1f})")
    for what, sec, target in answers:
        print(f"{what:70s} {sec:8.2f} s (target under {target:g} s)")
    allload = loads + [r[2] for r in rows] + [class_load]
    print(f"1-minute load average of the machine ({os.cpu_count()} cores) during the runs: "
          f"{min(allload):.2f} to {max(allload):.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
