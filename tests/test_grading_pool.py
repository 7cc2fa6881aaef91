"""The pool of pre-started sandboxed grading kernels (vrmath.grading.sandbox.KernelPool).

* the pool's book-keeping (no kernel handed out twice, budget, close) on stand-in kernels;
* real sandboxed kernels: each notebook gets a kernel of its own, which is killed after
  it (nothing one notebook leaves in its kernel, ``/tmp`` or working folder reaches the
  next); the pool kills its waiting kernels when the block around it fails; a kernel that
  dies while waiting is replaced; preloaded modules are imported but the notebook's
  namespace is empty; the data files come from the release, not the submission;
* the kept numba cache is built once per key, and the preload list reads only the
  release's locked cells.
"""
from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import nbformat
import pytest
from jupyter_core.utils import run_sync
from traitlets.config import Config

from vrmath.grading import sandbox
from vrmath.grading.sandbox import (KernelPool, LaunchBudget, SandboxExecute, SandboxKernelManager,
                                    active_pool, bwrap_available, kept_numba_cache, preload_modules,
                                    wait_until_ready)

REPO = Path(__file__).resolve().parents[1]


# ---------------------------------------------------------------------------------------
# book-keeping, on stand-in kernels (no bubblewrap)
# ---------------------------------------------------------------------------------------
class _FakeKM:
    count = 0

    def __init__(self) -> None:
        _FakeKM.count += 1
        self.n = _FakeKM.count
        self.alive = True


class _FakePool(KernelPool):
    def __init__(self, *a, **kw) -> None:
        super().__init__(Config(), cwd="/home/student/x", *a, **kw)
        self.killed: list[_FakeKM] = []

    def _launch(self):
        self.launched += 1
        km = _FakeKM()
        return km, km

    def _kill(self, km, kc) -> None:
        km.alive = False
        self.killed.append(km)
        self.discarded += 1


def _take(pool: KernelPool):
    # readiness is checked on real kernels only
    km, kc = pool._waiting.popleft() if pool._waiting else pool._launch()
    pool.fill()
    pool.taken += 1
    return km, kc


def test_pool_never_hands_out_a_kernel_twice(monkeypatch):
    monkeypatch.setattr(sandbox, "run_sync", lambda f: (lambda *a, **k: None))
    with _FakePool(size=2) as pool:
        assert active_pool() is pool and pool.waiting == 2
        seen = []
        for _ in range(5):
            km, kc = pool.take()
            assert km.alive and all(km is not s for s in seen)
            seen.append(km)
            pool.discard(km, kc)
            assert not km.alive
        assert pool.waiting == 2                   # the next two are already starting
    assert active_pool() is None
    assert all(not km.alive for km in seen) and pool.waiting == 0
    assert pool.launched == 7 and pool.discarded == 7
    with pytest.raises(RuntimeError, match="closed"):
        pool.take()


def test_pool_closes_on_errors_and_kills_what_waits():
    with pytest.raises(ZeroDivisionError):
        with _FakePool(size=3) as pool:
            km, kc = _take(pool)
            1 / 0
    assert active_pool() is None
    assert len(pool.killed) == 3 and all(not k.alive for k in pool.killed)
    assert km.alive            # handed out: its user (SandboxExecute) discards it


def test_budget_limits_kernels_started_ahead():
    with _FakePool(size=2, budget=LaunchBudget(3)) as pool:
        for _ in range(3):
            pool.discard(*_take(pool))
        assert pool.launched == 3 and pool.waiting == 0
        pool.discard(*_take(pool))                # a fourth notebook still gets a kernel
        assert pool.launched == 4 and pool.waiting == 0


def test_shared_budget_counts_across_processes():
    import multiprocessing as mp
    value = mp.get_context("spawn").Value("i", 2)
    a, b = LaunchBudget(shared=value), LaunchBudget(shared=value)
    assert a.claim() and b.claim() and not a.claim() and not b.claim()
    assert value.value == 0


# ---------------------------------------------------------------------------------------
# what may run before the notebook, and the kept numba cache
# ---------------------------------------------------------------------------------------
def test_preload_reads_only_locked_cells(tmp_path):
    nb = nbformat.v4.new_notebook()
    locked = {"nbgrader": {"locked": True, "solution": False, "grade": False, "grade_id": "setup"}}
    answer = {"nbgrader": {"locked": False, "solution": True, "grade": False, "grade_id": "a"}}
    nb.cells = [nbformat.v4.new_code_cell("import numpy as np\nfrom vrmath.grading import checks\n"
                                          "if False:\n    import matplotlib\n", metadata=locked),
                nbformat.v4.new_code_cell("import os, json\nfrom . import x", metadata=answer),
                nbformat.v4.new_code_cell("import sqlite3")]
    nbformat.write(nb, tmp_path / "a.ipynb")
    assert preload_modules(tmp_path) == ["numpy", "vrmath.grading"]
    assert preload_modules(REPO / "exercises" / "ps1_quaternions")[:1] == ["numpy"]


def test_numba_cache_is_built_once_per_key(tmp_path, monkeypatch):
    calls = []

    def fake_warm(cache: Path) -> Path:
        calls.append(cache)
        cache.mkdir(parents=True)
        (cache / "index").write_text("warm")
        return cache

    monkeypatch.setattr(sandbox, "warm_numba_cache", fake_warm)
    first = kept_numba_cache(tmp_path)
    second = kept_numba_cache(tmp_path)
    assert first == second and (first / "index").read_text() == "warm" and len(calls) == 1
    assert [p.name for p in tmp_path.iterdir()] == [first.name]     # no half-built folder left


def test_files_come_from_files_dir(tmp_path):
    release = tmp_path / "release"
    release.mkdir()
    (release / "data.csv").write_text("1,2\n")
    km = SandboxKernelManager(allowed_files=["data.csv"], files_dir=str(release))
    km._sandbox_dir = tmp_path / "k"
    args = km._bwrap(["python3", "-m", "ipykernel_launcher"], "/home/student/ps")
    i = args.index(str(release / "data.csv"))
    assert args[i - 1] == "--ro-bind" and args[i + 1] == "/home/student/ps/data.csv"


# ---------------------------------------------------------------------------------------
# real sandboxed kernels
# ---------------------------------------------------------------------------------------
@pytest.fixture(params=[True, False], ids=["forked", "own-sandbox"])
def kernel_config(tmp_path, request) -> Config:
    """Kernels forked from a zygote (vrmath.grading.zygote), or one sandbox each."""
    assert bwrap_available(), "bubblewrap cannot create a sandbox here"
    c = Config()
    c.SandboxKernelManager.fork = request.param
    c.SandboxKernelManager.run_dir = str(tmp_path / "run")
    c.SandboxKernelManager.preload = ["numpy", "vrmath", "no_such_module_anywhere"]
    c.SandboxExecute.timeout = 30
    return c


def _notebook(*sources: str) -> nbformat.NotebookNode:
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(s) for s in sources])
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    return nb


def _run(config: Config, nb: nbformat.NotebookNode, path: Path) -> nbformat.NotebookNode:
    path.mkdir(parents=True, exist_ok=True)
    ep = SandboxExecute(config=config)
    out, _ = ep.preprocess(nb, {"metadata": {"path": str(path)}})
    return out


def _text(nb: nbformat.NotebookNode) -> str:
    return "".join(o.get("text", "") + "".join(o.get("traceback", [])) + str(o.get("data", ""))
                   for c in nb.cells for o in c.get("outputs", []))


LEAVE_TRACES = """
import builtins, os, sys, uuid
builtins.LEFT_BEHIND = uuid.uuid4().hex
open('/tmp/left_behind', 'w').write('x'); open('left_behind', 'w').write('x')
print('pid', os.getpid(), 'boot', open('/proc/self/stat').read().split()[21])
"""
LOOK_FOR_TRACES = """
import builtins, os, sys
print('traces:', hasattr(builtins, 'LEFT_BEHIND'), os.path.exists('/tmp/left_behind'),
      os.path.exists('left_behind'))
print('preloaded:', 'numpy' in sys.modules, 'vrmath' in sys.modules, 'np' in dir(), 'numpy' in dir())
print('pid', os.getpid(), 'boot', open('/proc/self/stat').read().split()[21])
"""


def test_each_notebook_gets_a_fresh_kernel_that_is_killed_after(kernel_config, tmp_path):
    with KernelPool(kernel_config, cwd="/home/student/pooltest", size=1) as pool:
        kms, pids = [], []
        real_discard = pool.discard

        def discard(km, kc):
            kms.append(km)
            pids.append(_kernel_process(km))
            real_discard(km, kc)
            time.sleep(0.2)
            assert not _alive(pids[-1:])       # the kernel process itself is gone
            assert not km.has_kernel          # killed at once, not kept for later

        pool.discard = discard
        first = _text(_run(kernel_config, _notebook(LEAVE_TRACES), tmp_path / "a"))
        second = _text(_run(kernel_config, _notebook(LOOK_FOR_TRACES), tmp_path / "b"))
        assert pool.taken == 2 and len(kms) == 2 and kms[0] is not kms[1]
        assert "traces: False False False" in second, second
        assert "preloaded: True True False False" in second, second
        assert first.split("boot")[1] != second.split("boot")[1]       # another process
        assert pool.waiting == 1
    assert active_pool() is None and pool.waiting == 0
    assert not any((tmp_path / "run").iterdir())      # every sandbox folder removed
    time.sleep(0.5)
    assert not _processes_using(tmp_path / "run")     # and every kernel process gone
    assert len(pids) == 2 and not _alive(pids)


def _processes_using(path: Path) -> list[str]:
    """Command lines of live processes that mention ``path`` (the kernels' run folder)."""
    found = []
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            text = cmdline.read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if str(path) in text:
            found.append(text)
    return found


def _ns_pids(pid: int) -> list[int]:
    """The PIDs of process ``pid`` in its PID namespaces, outermost first (``NSpid``)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("NSpid:"):
            return [int(p) for p in line.split()[1:]]
    return [pid]


def _kernel_process(km) -> int:
    """The PID (as this process sees it) of the kernel ``km`` started: inside bwrap, or
    forked by the pool's zygote (the child of PID 1 of its own namespace, which is
    ``provisioner.pid`` in the zygote's)."""
    process = km.provisioner.process
    if isinstance(process, sandbox.ForkedKernel):
        init = [p for p in sandbox._descendants(km.zygote.proc.pid) if _ns_pids(p)[-2:] == [process.pid, 1]]
        assert len(init) == 1, init
        found = [p for p in sandbox._descendants(init[0]) if _ns_pids(p)[-1] == 2]
    else:
        argv = {p: Path(f"/proc/{p}/cmdline").read_bytes().split(b"\0")
                for p in sandbox._descendants(km.provisioner.pid)}
        found = [p for p, a in argv.items()
                 if b"vrmath.grading.kernel_main" in a and not a[0].endswith(b"bwrap")]
    assert len(found) == 1, found
    return found[0]


def _alive(pids: list[int]) -> list[int]:
    """Those of ``pids`` that still run (not gone, not a zombie)."""
    out = []
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            out.append(pid)
    return out


def test_pool_is_torn_down_when_grading_fails(kernel_config, tmp_path):
    # killed a moment after they were started, before bwrap has set everything up: the
    # sandboxes' own processes must not survive either
    with pytest.raises(KeyboardInterrupt):
        with KernelPool(kernel_config, cwd="/home/student/pooltest", size=2) as pool:
            tops = [km.provisioner.pid for km, _ in pool._waiting]
            if pool.zygote is not None:         # forked: the zygote's sandbox and all in it
                tops = [pool.zygote.proc.pid]
            pids = tops + [p for t in tops for p in sandbox._descendants(t)]
            raise KeyboardInterrupt
    assert active_pool() is None and pool.waiting == 0 and len(pool._waiting) == 0
    assert pool.launched == 2 and len(pids) >= 2
    time.sleep(0.5)
    assert not _alive(pids)
    assert not _processes_using(tmp_path / "run")
    assert not any((tmp_path / "run").iterdir())


def test_a_kernel_that_died_waiting_is_replaced(kernel_config, tmp_path):
    with KernelPool(kernel_config, cwd="/home/student/pooltest", size=1) as pool:
        km, kc = pool._waiting[0]
        run_sync(wait_until_ready)(km, kc)
        os.kill(_kernel_process(km), signal.SIGKILL)
        time.sleep(0.5)
        out = _text(_run(kernel_config, _notebook("print(6 * 7)"), tmp_path / "a"))
        assert "42" in out and pool.taken == 1 and pool.launched == 3
    time.sleep(0.5)
    assert not _processes_using(tmp_path / "run")


def test_without_a_pool_each_kernel_starts_and_dies_with_its_notebook(kernel_config, tmp_path):
    assert active_pool() is None
    out = _text(_run(kernel_config, _notebook(LOOK_FOR_TRACES), tmp_path / "a"))
    assert "traces: False False False" in out and "preloaded: True True False False" in out
    assert not any((tmp_path / "run").iterdir())


def test_pooled_kernel_sees_the_release_files_only(kernel_config, tmp_path):
    release = tmp_path / "release"
    release.mkdir()
    (release / "data.json").write_text(json.dumps({"from": "release"}))
    submission = tmp_path / "submission"
    submission.mkdir()
    (submission / "data.json").write_text(json.dumps({"from": "student"}))
    (submission / "notes.txt").write_text("stray")
    kernel_config.SandboxKernelManager.files_dir = str(release)
    kernel_config.SandboxKernelManager.allowed_files = ["data.json"]
    with KernelPool(kernel_config, cwd="/home/student/pooltest", size=1):
        out = _text(_run(kernel_config, _notebook(
            "import os, json\nprint(os.getcwd(), sorted(os.listdir('.')), json.load(open('data.json')))"),
            submission))
    assert "/home/student/pooltest ['data.json'] {'from': 'release'}" in out, out


def test_schema_checked_once_gives_nbgraders_verdicts():
    """nbgrader_speedups: the same verdict and message for good and tampered metadata."""
    import copy

    from nbgrader.nbgraderformat import MetadataValidator, common

    from vrmath.grading.pipeline import nbgrader_speedups
    nb = nbformat.read(REPO / "exercises" / "ps1_quaternions" / "ps1_quaternions.ipynb", 4)
    wrong_type, negative = copy.deepcopy(nb), copy.deepcopy(nb)
    wrong_type.cells[1].metadata.nbgrader["grade"] = "yes"
    negative.cells[2].metadata.nbgrader["points"] = -1

    def verdict(n):
        try:
            MetadataValidator().validate_nb(n)
            return "valid"
        except Exception as e:   # noqa: BLE001 - the verdict is what is compared
            return f"{type(e).__name__}: {e}"

    plain = [verdict(n) for n in (nb, wrong_type, negative)]
    module = common.jsonschema
    with nbgrader_speedups():
        assert common.jsonschema is not module
        fast = [verdict(n) for n in (nb, wrong_type, negative)]
    assert common.jsonschema is module
    assert plain == fast and plain[0] == "valid" and "boolean" in plain[1] and "minimum" in plain[2]


def test_sandbox_config_warms_numba_for_the_run_without_a_writable_cache(tmp_path, monkeypatch):
    from vrmath.grading.cli import sandbox_config
    blocked = tmp_path / "not-a-folder"
    blocked.write_text("")              # a file where the cache folder would go
    monkeypatch.setenv("VRMATH_CACHE_DIR", str(blocked))
    monkeypatch.setattr(sandbox, "warm_numba_cache", lambda cache: cache.mkdir(parents=True) or cache)
    release = REPO / "exercises" / "ps1_quaternions"
    c = sandbox_config(REPO, release, tmp_path / "run")
    assert c.SandboxKernelManager.numba_warm == str(tmp_path / "run" / "numba-warm")
    assert c.SandboxKernelManager.files_dir == str(release)
    assert "numpy" in c.SandboxKernelManager.preload
