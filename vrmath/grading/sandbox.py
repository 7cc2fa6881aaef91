"""A bubblewrap-sandboxed kernel for nbgrader's autograde step.

Student code runs in the same kernel as the tests, so the kernel must not be able to
reach anything worth cheating with.  :class:`SandboxKernelManager` starts each grading
kernel under ``bwrap`` with

* a read-only view of the system, the Python installation and the virtual environment;
* no network (its own network namespace; the kernel talks to nbgrader over Unix
  sockets in a private folder, ``transport="ipc"``);
* an empty, writable working folder in memory holding only the data files of the
  release: not the notebook (whose hidden tests are on disk), not the student's stray
  files (``numpy.py``), not the gradebook, the solutions or other students;
* a ``vrmath`` whose graded functions are withheld (:func:`withheld_vrmath`);
* resource limits (memory, file size), ``JPY_PARENT_PID`` unset, interrupts sent as
  messages (a signal to ``bwrap`` would not reach the kernel).

:class:`SandboxExecute` is nbgrader's ``Execute`` with that kernel manager and with
recovery from a cell that ignores interrupts: the kernel is restarted, the cells before
it are replayed, and only that cell scores 0 (instead of the whole notebook failing and
an older score surviving in the gradebook).
"""
from __future__ import annotations

import ast
import asyncio
import os
import shutil
import subprocess
import sys
import tempfile
import uuid
from pathlib import Path
from queue import Empty
from typing import Any

from jupyter_client.manager import AsyncKernelManager
from jupyter_core.utils import run_sync
from nbgrader.preprocessors import Execute
from traitlets import Float, Int, List, Unicode

from .assignments import Withheld

__all__ = ["SandboxKernelManager", "SandboxExecute", "withheld_vrmath", "bwrap_available",
           "warm_numba_cache"]

BWRAP = shutil.which("bwrap") or "/usr/bin/bwrap"
_NOTICE = "# --- grading sandbox: withheld while this assignment is graded ---"


def bwrap_available() -> bool:
    """True if bubblewrap can create a sandbox here."""
    if not os.path.exists(BWRAP):
        return False
    r = subprocess.run([BWRAP, "--unshare-all", "--ro-bind", "/", "/", "true"],
                       capture_output=True)
    return r.returncode == 0


def _withhold_source(source: str, names: set[str], module: str) -> str:
    """``source`` with the bodies of top-level functions in ``names`` replaced by a raise
    (and those of classes in ``names`` by a constructor that raises)."""
    tree = ast.parse(source)
    lines = source.splitlines(keepends=True)
    defs = [n for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef)) and n.name in names]
    for node in sorted(defs, key=lambda n: n.lineno, reverse=True):
        first = node.body[0]
        indent = " " * first.col_offset
        msg = (f"vrmath.{node.name} is not available while this assignment is graded: "
               f"write your own {node.name}")
        start, end = first.lineno - 1, node.end_lineno
        body = [f"{indent}raise NotImplementedError({msg!r})\n"]
        if isinstance(node, ast.ClassDef):   # a class that cannot be made, methods and all
            body = [f"{indent}def __init__(self, *args, **kwargs):\n", "    " + body[0]]
        lines[start:end] = body
    return "".join(lines)


def withheld_vrmath(dest: Path, withheld: Withheld) -> Path:
    """A copy of the vrmath package at ``dest`` with ``withheld`` functions removed.

    Function bodies are replaced in the source (so ``importlib.reload`` cannot bring
    them back) and the withheld numba kernels are replaced after import.  The kernels'
    own file is copied unchanged, with its time stamp, so numba's cache stays valid.
    """
    import vrmath
    src = Path(vrmath.__file__).resolve().parent
    if dest.exists():
        shutil.rmtree(dest)
    shutil.copytree(src, dest, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    names = set(withheld.functions)
    for py in dest.rglob("*.py"):
        if py.name == "_kernels.py" or "grading" in py.relative_to(dest).parts:
            continue
        text = py.read_text()
        if any(f"def {n}(" in text for n in names):
            py.write_text(_withhold_source(text, names, py.stem))
    if withheld.kernels:
        init = dest / "__init__.py"
        init.write_text(init.read_text() + f"""
{_NOTICE}
from . import _kernels as _grading_k


def _withheld_kernel(*args, **kwargs):
    raise NotImplementedError("vrmath's kernels are not available while this assignment is graded")


for _grading_name in {list(withheld.kernels)!r}:
    setattr(_grading_k, _grading_name, _withheld_kernel)
del _grading_k, _grading_name
""")
    return dest


def warm_numba_cache(cache: Path) -> Path:
    """Fill a numba cache folder by calling each of vrmath's kernels once (in a subprocess).

    The sandbox copies it into its own writable cache, so no grading kernel compiles.
    """
    cache.mkdir(parents=True, exist_ok=True)
    code = (
        "import warnings, numpy as np, vrmath\n"
        "warnings.simplefilter('ignore')\n"
        "q = vrmath.quat_normalize(np.random.default_rng(0).normal(size=(8, 4)))\n"
        "vrmath.quat_multiply(q, q); vrmath.quat_rotate(q, np.ones((8, 3)))\n"
        "m = vrmath.quat_to_matrix(q); vrmath.quat_from_matrix(m)\n"
        "vrmath.slerp(q, q[::-1], np.linspace(0, 1, 8)); vrmath.nlerp(q, q[::-1], 0.5)\n"
        "e = vrmath.quat_to_euler(q, 'YXZ'); vrmath.euler_to_quat(e, 'YXZ')\n"
    )
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True)
    return cache


class SandboxKernelManager(AsyncKernelManager):
    """Starts the kernel under bubblewrap (see the module docstring)."""

    run_dir = Unicode("", help="private folder for sockets and connection files").tag(config=True)
    vrmath_dir = Unicode("", help="withheld copy of vrmath bound over the real one").tag(config=True)
    numba_warm = Unicode("", help="read-only warm numba cache").tag(config=True)
    data_dir = Unicode("", help="read-only real data (VRMATH_DATA)").tag(config=True)
    allowed_files = List(Unicode(), help="file names the kernel may see in its folder").tag(config=True)
    memory = Int(3 * 2**30, help="address-space limit of the kernel (bytes)").tag(config=True)

    def _kernel_dir(self) -> Path:
        base = Path(self.run_dir or tempfile.mkdtemp(prefix="vrmath-sandbox-"))
        d = base / f"k-{uuid.uuid4().hex[:12]}"
        d.mkdir(parents=True, mode=0o700)
        return d

    async def _async_pre_start_kernel(self, **kw: Any) -> Any:
        if not getattr(self, "_sandbox_dir", None):
            self._sandbox_dir = self._kernel_dir()
            self.transport = "ipc"
            self.ip = str(self._sandbox_dir / "s")
            self.connection_file = str(self._sandbox_dir / "connection.json")
        return await super()._async_pre_start_kernel(**kw)

    def _bwrap(self, kernel_cmd: list[str], cwd: str) -> list[str]:
        import vrmath
        pkg = Path(vrmath.__file__).resolve().parent
        args = [BWRAP, "--unshare-all", "--die-with-parent", "--new-session",
                "--cap-drop", "ALL", "--hostname", "grading"]
        # mounts apply in order: the empty /tmp must come before every bind below, or it
        # hides a venv, repository or data folder that happens to live under /tmp
        args += ["--proc", "/proc", "--dev", "/dev", "--tmpfs", "/tmp"]
        for d in ("/usr", "/bin", "/lib", "/lib64", "/sbin"):
            if os.path.exists(d):
                args += ["--ro-bind", d, d]
        for f in ("/etc/ld.so.cache", "/etc/ld.so.conf", "/etc/ld.so.conf.d", "/etc/nsswitch.conf",
                  "/etc/passwd", "/etc/group", "/etc/localtime", "/etc/alternatives"):
            if os.path.exists(f):
                args += ["--ro-bind", f, f]
        for d in {sys.base_prefix, sys.prefix}:
            args += ["--ro-bind", d, d]
        args += ["--ro-bind", self.vrmath_dir or str(pkg), str(pkg)]
        if self.data_dir and os.path.isdir(self.data_dir):
            args += ["--ro-bind", self.data_dir, self.data_dir]
        if self.numba_warm and os.path.isdir(self.numba_warm):
            args += ["--ro-bind", self.numba_warm, "/opt/numba-warm"]
        args += ["--bind", str(self._sandbox_dir), str(self._sandbox_dir),
                 "--tmpfs", cwd]
        for name in self.allowed_files:
            path = os.path.join(cwd, name)
            if os.path.isfile(path) and not os.path.islink(path):
                args += ["--ro-bind", path, path]
        env = {
            "HOME": "/tmp/home", "IPYTHONDIR": "/tmp/ipython", "MPLCONFIGDIR": "/tmp/mpl",
            "NUMBA_CACHE_DIR": "/tmp/numba-cache", "VRMATH_NUMBA_WARM": "/opt/numba-warm",
            "VRMATH_SANDBOX_MEMORY": str(self.memory), "PYTHONDONTWRITEBYTECODE": "1",
            "VTK_DEFAULT_OPENGL_WINDOW": "vtkOSOpenGLRenderWindow",
        }
        if self.data_dir:
            env["VRMATH_DATA"] = self.data_dir
        for k, v in env.items():
            args += ["--setenv", k, v]
        # jupyter_client's launcher adds JPY_PARENT_PID; inside the PID namespace that pid
        # means nothing and ipykernel would take its absence for a dead parent
        args += ["--unsetenv", "JPY_PARENT_PID", "--remount-ro", "/", "--chdir", cwd, "--"]
        # run our entry point (limits, warm cache) instead of ipykernel_launcher
        cmd = list(kernel_cmd)
        if "-m" in cmd and cmd[cmd.index("-m") + 1] == "ipykernel_launcher":
            cmd[cmd.index("-m") + 1] = "vrmath.grading.kernel_main"
        return args + cmd

    async def _async_launch_kernel(self, kernel_cmd: list[str], **kw: Any) -> None:
        if self.kernel_spec is not None:
            self.kernel_spec.interrupt_mode = "message"
        cwd = str(kw.get("cwd") or os.getcwd())
        env = dict(kw.get("env") or os.environ)
        for key in list(env):
            if key.startswith(("JPY_", "JUPYTER_", "NBGRADER_DB", "VRMATH_GRADING")) or key in ("PWD",):
                env.pop(key)
        env["NBGRADER_EXECUTION"] = "autograde"
        kw["env"] = env
        # the kernel's own chatter ("To connect another client...") is not the student's
        kw.setdefault("stdout", subprocess.DEVNULL)
        kw.setdefault("stderr", subprocess.DEVNULL)
        await super()._async_launch_kernel(self._bwrap(kernel_cmd, cwd), **kw)

    async def _async_cleanup_resources(self, restart: bool = False) -> None:
        await super()._async_cleanup_resources(restart=restart)
        if not restart and getattr(self, "_sandbox_dir", None):
            shutil.rmtree(self._sandbox_dir, ignore_errors=True)


class SandboxExecute(Execute):
    """nbgrader's Execute in a :class:`SandboxKernelManager`, surviving stuck cells."""

    interrupt_grace = Float(3.0, help="seconds a kernel gets to honour an interrupt").tag(config=True)

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs["kernel_manager_class"] = SandboxKernelManager
        super().__init__(*args, **kwargs)
        # a restarted kernel never sends the idle message of the cell it abandoned
        self.raise_on_iopub_timeout = False

    def preprocess(self, nb: Any, resources: Any = None, km: Any = None) -> Any:
        self._replay: list[str] = []
        return super().preprocess(nb, resources, km)

    async def async_execute_cell(self, cell: Any, cell_index: int, execution_count: Any = None,
                                 store_history: bool = True) -> Any:
        self._timed_out = False
        out = await super().async_execute_cell(cell, cell_index, execution_count, store_history)
        if cell.cell_type == "code" and not self._timed_out and cell.source.strip():
            self._replay.append(cell.source)
        return out

    execute_cell = run_sync(async_execute_cell)

    async def _async_handle_timeout(self, timeout: int, cell: Any = None) -> Any:
        self._timed_out = True
        self.log.error("Cell timed out after %s s; interrupting the kernel", timeout)
        await self.km.interrupt_kernel()
        try:   # the interrupted cell's reply shows the kernel is free again
            await self.kc.shell_channel.get_msg(timeout=self.interrupt_grace)
        except Empty:
            self.log.error("The kernel ignored the interrupt; restarting it and replaying "
                           "the %d cells before this one", len(self._replay))
            await self._restart_and_replay()
        return {"content": {**self.error_on_timeout, "status": "error"}}

    async def _restart_and_replay(self) -> None:
        await self.km.restart_kernel(now=True)
        # not kc.wait_for_ready: it also waits for IOPub, which nbclient's output task of
        # the abandoned cell is still reading; the shell's kernel_info_reply is enough
        loop = asyncio.get_running_loop()
        deadline = loop.time() + (self.startup_timeout or 60)
        ready = False
        while not ready and loop.time() < deadline:
            self.kc.kernel_info()
            try:
                while True:
                    msg = await self.kc.shell_channel.get_msg(timeout=1)
                    if msg["msg_type"] == "kernel_info_reply":
                        ready = True
                        break
            except Empty:
                continue
        if not ready:
            raise RuntimeError("the restarted grading kernel did not come up")
        for source in self._replay:
            msg_id = self.kc.execute(source, silent=True, store_history=False, allow_stdin=False)
            deadline = asyncio.get_running_loop().time() + (self.timeout or 30)
            while True:
                left = deadline - asyncio.get_running_loop().time()
                if left <= 0:
                    self.log.error("Replaying a cell timed out; later cells run without it")
                    return
                try:
                    reply = await self.kc.shell_channel.get_msg(timeout=left)
                except Empty:
                    continue
                if reply["parent_header"].get("msg_id") == msg_id:
                    break
