"""Autograding a class: notebooks per second for 50 submissions of ps1_quaternions.

Measured in the same run: plain nbgrader autograde (no sandbox, one process, one batch)
as the peer, and ``vrmath-grade``'s pipeline (audit, sandboxed autograde, penalties; no
feedback, which the peer does not do either) with 1 and 2 grading processes, each with
its kernels started ahead of need (the default) and, for comparison, without.
Submissions are the solution and the mutants of the test catalogue, so the notebooks run
their real tests.  Prints notebooks/second, the ratio to the peer and the machine's load
(other work on a 2-core machine shows in every row, the ratio is what compares).

It also times how fast the command answers when it has nothing to grade: ``--help``
(target: under 1 s) and a missing precondition, here an assignment that is not in the
gradebook (target: under 2 s), each the best of three runs of the installed command.

    python benchmarks/bench_grading.py [--quick] [--n 50]
"""
from __future__ import annotations

import argparse
import logging
import os
import shutil
import sys
import tempfile
import time
import warnings
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from grading_cases.mutants import MUTANTS, PS1  # noqa: E402
from grading_cases.pipeline import generate, overrides, submit  # noqa: E402
from grading_cases.submissions import Case  # noqa: E402

from vrmath.grading.cli import grade_assignment  # noqa: E402
from vrmath.grading.pipeline import nbgrader_api  # noqa: E402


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
    import subprocess
    exe = str(Path(sys.executable).parent / "vrmath-grade")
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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="3 submissions: a smoke run")
    ap.add_argument("--n", type=int, default=50)
    a = ap.parse_args()
    n = 3 if a.quick else a.n
    warnings.filterwarnings("ignore")
    load = [os.getloadavg()[0]]
    with tempfile.TemporaryDirectory(prefix="bench-grading-") as tmp:
        answers = _answer_times(Path(tmp))
        grading = Path(tmp) / "grading"
        grading.mkdir()
        generate(grading, PS1)
        students = _class(grading, n)
        cfg = overrides(grading)
        rows = []

        api = nbgrader_api(REPO, cfg)
        api.log.setLevel(logging.ERROR)
        t = time.perf_counter()
        out = api.autograde(PS1, "*", force=True, create=True)   # one nbgrader batch
        plain = time.perf_counter() - t
        assert out["success"], out.get("error")
        rows.append(("nbgrader autograde, one batch (peer)", plain))
        load.append(os.getloadavg()[0])

        variants = [(1, 1), (2, 1), (1, 0), (2, 0)] if not a.quick else [(1, 1), (2, 1)]
        for jobs, prestart in variants:
            shutil.rmtree(grading / "autograded", ignore_errors=True)
            t = time.perf_counter()
            res = grade_assignment(PS1, root=REPO, students=students, overrides=cfg, progress=False,
                                   feedback=False, jobs=jobs, prestart=prestart)
            ahead = "kernels started ahead" if prestart else "kernel started per notebook"
            rows.append((f"vrmath-grade, sandbox, {jobs} process(es), {ahead}", time.perf_counter() - t))
            load.append(os.getloadavg()[0])
            bad = [r.student for r in res if r.status != "graded"]
            assert not bad, bad
            sol = [r for r in res if r.student == "student000"][0]
            assert sol.score == sol.max_score, sol.cells
    print(f"{n} submissions of {PS1}")
    print(f"{'pipeline':64s} {'seconds':>8s} {'nb/s':>6s} {'vs peer':>8s}")
    for name, sec in rows:
        print(f"{name:64s} {sec:8.1f} {n / sec:6.2f} {plain / sec:8.2f}")
    for what, sec, target in answers:
        print(f"{what:64s} {sec:8.2f} s (target under {target:g} s)")
    print(f"1-minute load average of the machine (2 cores) during the runs: "
          f"{min(load):.2f} to {max(load):.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
