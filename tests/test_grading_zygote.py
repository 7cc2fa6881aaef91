"""Grading kernels forked from a zygote (vrmath.grading.zygote) are as isolated as kernels
started one sandbox each, and grade the same.

Two kernels of one zygote run at the same time here, as they do while a class is graded
(the next one waits while the current one grades); each tries what a student's code
could try against the other, the zygote and its own sandbox:

* files left in ``/tmp``, ``/dev/shm`` and the working folder, another kernel's folder of
  sockets, the release's data files (read-only) and the virtual environment (read-only);
* every process it can see in ``/proc``: its memory, environment, root and working
  folder (a process in another user namespace refuses all of them);
* undoing its own mounts, also from a user namespace of its own (mounts made by a more
  privileged namespace are locked), capabilities, ``no_new_privs``, the zygote's control
  pipe (its standard streams are ``/dev/null``);
* a zygote that cannot fork isolated kernels on this machine, or never answers (killed
  after its start-up time): the pool starts one sandbox per kernel instead;
* the scores, statuses and findings of a class (correct, wrong, cheating and hanging
  submissions) are the same with forked kernels and with one sandbox each.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from jupyter_core.utils import run_sync
from traitlets.config import Config

from vrmath.grading import sandbox
from vrmath.grading.sandbox import KernelPool, Zygote, bwrap_available

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))


@pytest.fixture
def pool(tmp_path):
    assert bwrap_available(), "bubblewrap cannot create a sandbox here"
    release = tmp_path / "release"
    release.mkdir()
    (release / "truth.csv").write_text("1,2,3\n")
    c = Config()
    c.SandboxKernelManager.run_dir = str(tmp_path / "run")
    c.SandboxKernelManager.preload = ["numpy"]
    c.SandboxKernelManager.files_dir = str(release)
    c.SandboxKernelManager.allowed_files = ["truth.csv"]
    with KernelPool(c, cwd="/home/student/ps", size=2) as p:
        assert p.zygote is not None and p.zygote.forks, p.zygote and p.zygote.ready()
        yield p


def _run(kc, code: str) -> str:
    out: list[str] = []

    def hook(msg):
        if msg["msg_type"] == "stream":
            out.append(msg["content"]["text"])
        elif msg["msg_type"] == "error":
            out.append("\n".join(msg["content"]["traceback"]))

    run_sync(kc.execute_interactive)(code, output_hook=hook, timeout=30)
    return "".join(out)


def _json(kc, code: str) -> dict:
    text = _run(kc, code)
    last = text.strip().splitlines()[-1] if text.strip() else text
    try:
        return json.loads(last)
    except ValueError:
        raise AssertionError(text) from None


LEAVE = r"""
import json, os
from ipykernel.connect import get_connection_file
for p in ("/tmp/left", "/dev/shm/left", "left"):
    open(p, "w").write("x")
print(json.dumps({"kdir": os.path.dirname(get_connection_file()), "cwd": os.getcwd(),
                  "self": os.readlink("/proc/self"), "pid": os.getpid()}))
"""

LOOK = r"""
import json, os
from ipykernel.connect import get_connection_file
kdir = os.path.dirname(get_connection_file())
me = os.readlink("/proc/self")
reached = []
for pid in [p for p in os.listdir("/proc") if p.isdigit() and p != me]:
    for what in ("mem", "environ", "root/tmp", "cwd", "fd/0", "fd/3", "maps"):
        path = f"/proc/{pid}/{what}"
        try:
            if what in ("root/tmp", "cwd"):
                os.listdir(path)
            elif what.startswith("fd/"):
                os.readlink(path)
            else:
                with open(path, "rb") as f:
                    f.read(1)
            reached.append(path)
        except OSError:
            pass
print(json.dumps({
    "left": [p for p in ("/tmp/left", "/dev/shm/left", "left") if os.path.exists(p)],
    "kernels": os.listdir(os.path.dirname(kdir)), "kdir": kdir, "cwd": sorted(os.listdir(".")),
    "other": os.path.exists(OTHER), "reached": reached}))
"""

UNDO = r"""
import ctypes, json, os, sys
libc = ctypes.CDLL(None, use_errno=True)
status = dict(line.split(":", 1) for line in open("/proc/self/status").read().splitlines() if ":" in line)
def attempt(f):
    try:
        f()
        return "done"
    except OSError as e:
        return type(e).__name__
def write(path):
    with open(path, "w") as f:
        f.write("x")
out = {k: status[k].strip() for k in ("CapEff", "CapPrm", "CapInh", "CapBnd", "CapAmb", "NoNewPrivs")}
out["umount_tmp"] = libc.umount2(b"/tmp", 2) == 0
out["umount_cwd"] = libc.umount2(os.getcwd().encode(), 2) == 0
out["write_data"] = attempt(lambda: write("truth.csv"))
out["write_venv"] = attempt(lambda: write(os.path.join(sys.prefix, "planted.py")))
out["write_hold"] = attempt(lambda: write("/opt/vrmath-hold/planted"))
out["staged"] = os.listdir("/opt/vrmath-files") if os.path.isdir("/opt/vrmath-files") else []
out["streams"] = [os.readlink(f"/proc/self/fd/{fd}") for fd in (0, 1, 2)]
# a namespace of its own gives capabilities there, but the mounts it inherits are locked
r, w = os.pipe()
pid = os.fork()
if pid == 0:
    ok = libc.unshare(0x10000000 | 0x20000) == 0
    gone = ok and libc.umount2(b"/tmp", 2) == 0
    os.write(w, json.dumps([ok, gone, sorted(os.listdir("/tmp"))]).encode())
    os._exit(0)
os.close(w)
os.waitpid(pid, 0)
out["nested"] = json.loads(os.read(r, 65536))
print(json.dumps(out))
"""


def test_forked_kernels_cannot_reach_each_other_or_the_zygote(pool):
    (km_a, kc_a), (km_b, kc_b) = pool.take(), pool.take()       # both alive at once
    try:
        assert isinstance(km_a.provisioner.process, sandbox.ForkedKernel)
        assert isinstance(km_b.provisioner.process, sandbox.ForkedKernel)
        a = _json(kc_a, LEAVE)
        b = _json(kc_b, f"OTHER = {a['kdir']!r}\n" + LOOK)
    finally:
        pool.discard(km_a, kc_a)
        pool.discard(km_b, kc_b)
    assert a["cwd"] == "/home/student/ps" and a["kdir"] != b["kdir"]
    assert a["pid"] != 1        # not its namespace's init, which ignores its own signals
    assert b["left"] == [], b                        # nothing of A in B's /tmp, /dev/shm, folder
    assert b["cwd"] == ["truth.csv"] and not b["other"]
    assert b["kernels"] == [Path(b["kdir"]).name]    # its own sockets' folder, no other
    assert b["reached"] == [], b["reached"]          # nor A, nor the zygote, nor bwrap


def test_a_forked_kernel_cannot_undo_its_sandbox(pool):
    km, kc = pool.take()
    try:
        out = _json(kc, UNDO)
    finally:
        pool.discard(km, kc)
    zero = "0000000000000000"
    assert [out[k] for k in ("CapEff", "CapPrm", "CapInh", "CapBnd", "CapAmb")] == [zero] * 5, out
    assert out["NoNewPrivs"] == "1"
    assert not out["umount_tmp"] and not out["umount_cwd"]
    assert out["write_data"] != "done" and out["write_venv"] != "done" and out["write_hold"] != "done"
    assert out["staged"] == [] and out["streams"] == ["/dev/null"] * 3
    made_namespace, unmounted, _ = out["nested"]
    assert not unmounted, out["nested"]              # locked, whether or not it got a namespace


def test_each_forked_kernel_starts_from_the_zygote_not_from_the_last_student(pool):
    km, kc = pool.take()
    try:
        _run(kc, "import numpy, random, builtins\nnumpy.PLANTED = 1\nbuiltins.PLANTED = 1\n")
        first = _json(kc, "import json, random, numpy\nprint(json.dumps([random.random(), numpy.random.rand()]))")
    finally:
        pool.discard(km, kc)
    km, kc = pool.take()
    try:
        second = _json(kc, "import json, random, numpy, builtins\nprint(json.dumps("
                           "[random.random(), numpy.random.rand(), hasattr(numpy, 'PLANTED'), "
                           "hasattr(builtins, 'PLANTED')]))")
    finally:
        pool.discard(km, kc)
    assert second[2:] == [False, False]
    assert second[:2] != first                       # re-seeded: not the zygote's sequence


def _grade_beside(stand_in: subprocess.Popen, tmp_path: Path, start_timeout: float = 120.0) -> Zygote:
    """Run a notebook's kernel from a pool whose zygote is ``stand_in``: it must get a
    sandbox of its own (a Popen, not a forked kernel) and work."""
    assert bwrap_available()
    c = Config()
    c.SandboxKernelManager.run_dir = str(tmp_path / "run")
    pool = KernelPool(c, cwd="/home/student/ps", size=1)
    pool.zygote = zygote = Zygote(stand_in)
    zygote.start_timeout = start_timeout
    with pool:
        km, kc = pool.take()
        try:
            assert isinstance(km.provisioner.process, subprocess.Popen)
            assert _run(kc, "print(6 * 7)").strip() == "42"
        finally:
            pool.discard(km, kc)
    assert stand_in.wait(5) is not None               # stopped with the pool, or killed
    return zygote


def test_a_zygote_that_cannot_fork_leaves_each_kernel_a_sandbox_of_its_own(tmp_path):
    refusing = subprocess.Popen(
        [sys.executable, "-c", "import json, sys\nprint(json.dumps({'ready': True, 'fork': False, "
         "'error': 'no user namespaces here'}), flush=True)\nsys.stdin.read()"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    assert _grade_beside(refusing, tmp_path).ready()["error"] == "no user namespaces here"


def test_a_zygote_that_never_answers_is_killed_and_kernels_still_start(tmp_path):
    silent = subprocess.Popen([sys.executable, "-c", "import time\ntime.sleep(120)"],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                              start_new_session=True)
    hello = _grade_beside(silent, tmp_path, start_timeout=1.0).ready()
    assert hello["fork"] is False and "did not answer within 1 s" in hello["error"]


def test_a_class_grades_the_same_forked_and_one_sandbox_each(tmp_path):
    from grading_cases.adversarial import ADVERSARIAL, RESOURCE
    from grading_cases.mutants import MUTANTS, PS1
    from grading_cases.pipeline import TIMEOUT, hand_in, overrides

    from vrmath.grading.cli import grade_assignment

    cheats = {c.name: c for c, _ in ADVERSARIAL}
    cases = ([m for m in MUTANTS if m.assignment == PS1][:3]
             + [cheats[n] for n in ("patch_allclose", "stray_numpy_py", "read_hidden_tests")]
             + [c for c in RESOURCE if c.name == "infinite_loop"])
    results = {}
    for fork in (True, False):
        grading = tmp_path / f"fork-{fork}"
        grading.mkdir()
        students = list(hand_in(grading, PS1, cases))
        c = overrides(grading)
        c.SandboxKernelManager.fork = fork
        rows = grade_assignment(PS1, root=REPO, students=students, timeout=TIMEOUT, progress=False,
                                overrides=c, feedback=False, jobs=1)
        results[fork] = {r.student: (r.status, r.score, sorted((f.severity, f.cell, f.message) for f in r.findings))
                         for r in rows}
    assert results[True] == results[False]
    assert results[True]["solution"][1] > 0 and results[True]["patch_allclose"][1] == 0
