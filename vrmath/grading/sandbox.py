"""A bubblewrap-sandboxed kernel for nbgrader's autograde step.

Student code runs in the same kernel as the tests, so the kernel must not be able to
reach anything worth cheating with.  :class:`SandboxKernelManager` starts each grading
kernel under ``bwrap`` with

* a read-only view of the system, the Python installation and the virtual environment;
* no network (its own network namespace; the kernel talks to nbgrader over Unix
  sockets in a private folder, ``transport="ipc"``);
* an empty, writable working folder in memory holding only the data files of the
  release (the release's own copies when ``files_dir`` names it): not the notebook
  (whose hidden tests are on disk), not the student's stray files (``numpy.py``), not
  the gradebook, the solutions or other students;
* a ``vrmath`` whose graded functions are withheld (:func:`withheld_vrmath`), and no
  third-party module that would do the exercise (``GradedSurface.hidden_modules``);
* the runtime audit's guard (:mod:`vrmath.grading.integrity`) installed before any cell;
* resource limits (memory, file size), ``JPY_PARENT_PID`` unset, interrupts sent as
  messages (a signal to ``bwrap`` would not reach the kernel).

:class:`SandboxExecute` is nbgrader's ``Execute`` with that kernel manager and with
recovery from a cell that ignores interrupts: the kernel is restarted, the cells before
it are replayed, and only that cell scores 0 (instead of the whole notebook failing and
an older score surviving in the gradebook).  A kernel is killed as soon as its notebook
is done (it is never used again, so nothing is gained by a polite shutdown).

Speed (a class of 50 on 2 cores): starting a kernel in the sandbox and importing what
the set-up cell imports costs about 0.9 s of CPU, several times more than running the
cells of ps1.  A :class:`KernelPool` starts each notebook's kernel while the previous
notebook is graded, and forks it from a :class:`Zygote` (:mod:`vrmath.grading.zygote`):
one sandboxed process per pool that has imported ipykernel and the release's set-up
modules (``preload``) once, each forked kernel set apart in namespaces of its own (fresh
``/tmp``, ``/dev`` and working folder, no capabilities) before it runs anything.  A
notebook then costs about 0.7 s of CPU instead of 1.3 s.  Where the machine does not let
a sandboxed process make user namespaces, the zygote says so and every kernel gets a
sandbox of its own, as with ``SandboxKernelManager.fork = False``.  Either way every
kernel grades exactly one notebook and is then killed.
"""
from __future__ import annotations

import ast
import asyncio
import atexit
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import uuid
from collections import deque
from pathlib import Path
from queue import Empty
from typing import Any, Sequence

from jupyter_client.kernelspec import KernelSpecManager
from jupyter_client.manager import AsyncKernelManager
from jupyter_client.provisioning import LocalProvisioner
from jupyter_core.utils import run_sync
from nbclient.util import run_hook
from traitlets import Bool, Float, Int, List, Unicode, default

from .assignments import GradedSurface
from .execute import GuardedExecute, defined_names
from .zygote import HOLD, STAGED

__all__ = ["SandboxKernelManager", "SandboxExecute", "KernelPool", "LaunchBudget", "active_pool",
           "Zygote", "ForkedKernel",
           "wait_until_ready", "withheld_vrmath", "bwrap_available", "warm_numba_cache",
           "kept_numba_cache", "warm_view", "cache_root",
           "preload_modules"]

BWRAP = shutil.which("bwrap") or "/usr/bin/bwrap"


def bwrap_available() -> bool:
    """True if bubblewrap can create a sandbox here."""
    if not os.path.exists(BWRAP):
        return False
    r = subprocess.run([BWRAP, "--unshare-all", "--ro-bind", "/", "/", "true"],
                       capture_output=True)
    return r.returncode == 0


def _stub(node: ast.AST, module: str, indent: str) -> list[str]:
    """Lines standing in for a withheld top-level def or class."""
    call = f"from vrmath.grading.integrity import withheld; withheld({module + '.' + node.name!r})"
    if isinstance(node, ast.ClassDef):       # a class that cannot be made, methods and all
        return [f"{indent}class {node.name}:", f"{indent}    def __init__(self, *args, **kwargs):",
                f"{indent}        {call}"]
    return [f"{indent}def {node.name}(*args, **kwargs):", f"{indent}    {call}"]


def _withhold_source(source: str, names: set[str], module: str) -> str:
    """``source`` with the top-level functions and classes in ``names`` (decorators and
    all) replaced by stubs calling :func:`vrmath.grading.integrity.withheld`.

    Every other line keeps its number: numba names a kernel's cache files by the line
    it starts on.
    """
    tree = ast.parse(source)
    lines = source.splitlines(keepends=True)
    defs = [n for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef)) and n.name in names]
    for node in sorted(defs, key=lambda n: n.lineno, reverse=True):
        first = min([node.lineno] + [d.lineno for d in node.decorator_list]) - 1
        end = node.end_lineno
        stub = [ln + "\n" for ln in _stub(node, module, " " * node.col_offset)]
        if len(stub) > end - first:              # no room for the stub's lines: one line
            stub = ["; ".join(ln.strip() for ln in stub).replace(":; ", ": ", 1) + "\n"]
        lines[first:end] = stub + ["\n"] * max(0, end - first - len(stub))
    return "".join(lines)


def withheld_vrmath(dest: Path, graded: GradedSurface) -> Path:
    """A copy of the vrmath package at ``dest`` without what ``graded`` withholds
    (:meth:`GradedSurface.withheld`: the graded functions, the helpers and numba
    kernels only they reach, and the scalar building blocks of kernels they reach).

    The definitions are replaced in the source, so ``importlib.reload`` cannot bring
    them back, and nothing of them is left in the kernel's memory to find (the module
    dicts, the garbage collector, a dispatcher's ``py_func``).  The ungraded kernels
    that inline a withheld building block cannot compile from this copy: they load the
    real one's compiled code from the warm numba cache (:func:`warm_numba_cache`; the
    copy's ``_kernels.stamp`` names the real files' hashes, which the cache checks),
    called in the canonical argument types (``VRMATH_KERNEL_ARGS=canonical``, set in
    the sandbox and in its warm-up).
    """
    import hashlib

    import vrmath
    src = Path(vrmath.__file__).resolve().parent
    if dest.exists():
        shutil.rmtree(dest)
    shutil.copytree(src, dest, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    # the hashes of the real files (as vrmath._kernels._source_stamp takes them), for the
    # cache of the kernels that load the real ones' compiled code
    stamps = {py.name: hashlib.sha256(py.read_bytes()).hexdigest() for py in sorted(dest.glob("*.py"))}
    (dest / "_kernels.stamp").write_text(json.dumps(stamps))
    for module, names in graded.withheld().items():
        rel = Path(*module.split(".")[1:])
        py = dest / rel.with_suffix(".py") if (dest / rel.with_suffix(".py")).is_file() else dest / rel / "__init__.py"
        py.write_text(_withhold_source(py.read_text(), set(names), module))
    (dest / _MANIFEST).write_text(json.dumps(graded.withheld()))      # for warm_view
    return dest


_MANIFEST = "_withheld.json"


def warm_view(warm: Path, vrmath_dir: str | os.PathLike = "") -> str:
    """The warm numba cache ``warm`` as the sandbox with the copy ``vrmath_dir`` of
    :func:`withheld_vrmath` sees it: without the compiled code of the kernels the copy
    withholds (numba's cache files are readable, and a cached kernel can be loaded by
    hand).  Hard links in a folder beside the copy, made once; ``warm`` itself when
    nothing is withheld."""
    import hashlib
    manifest = Path(vrmath_dir, _MANIFEST) if vrmath_dir else None
    if manifest is None or not manifest.is_file():
        return str(warm)
    text = manifest.read_text()
    names = {f"{m.rpartition('.')[2]}.{n}" for m, ns in json.loads(text).items() for n in ns}
    key = hashlib.sha1(f"{warm}\0{text}".encode()).hexdigest()[:12]
    view = Path(vrmath_dir).parent / f"numba-warm-{key}"
    if view.is_dir():
        return str(view)
    tmp = view.with_name(f".{view.name}-{uuid.uuid4().hex[:8]}")
    for src in sorted(warm.rglob("*")):
        # numba's files are MODULE.QUALNAME-LINE.pyXY.nbi / .N.nbc; a parallel variant's
        # qualname ends in .parallel
        kernel = src.name.split("-", 1)[0].removesuffix(".parallel")
        if src.is_dir() or kernel in names:
            continue
        dst = tmp / src.relative_to(warm)
        dst.parent.mkdir(parents=True, exist_ok=True)
        try:
            os.link(src, dst)
        except OSError:
            shutil.copy2(src, dst)
    tmp.mkdir(exist_ok=True)
    try:
        os.rename(tmp, view)
    except OSError:          # another kernel manager made it first: theirs is the same
        shutil.rmtree(tmp, ignore_errors=True)
    return str(view)


#: how kernels run in the sandbox and in its warm-up: compiled (a copy whose building
#: blocks are withheld cannot run them as Python), on one thread (the warm-up compiles
#: the serial variants; grading shares the cores anyway), in the argument types the
#: warm-up compiled (vrmath._kernels._CANONICAL)
_KERNEL_ENV = {"NUMBA_DISABLE_JIT": "0", "VRMATH_PARALLEL": "0", "VRMATH_KERNEL_ARGS": "canonical"}


def warm_numba_cache(cache: Path) -> Path:
    """Fill a numba cache folder by calling each of vrmath's kernels once (in a subprocess).

    The sandbox copies it into its own writable cache, so no grading kernel compiles.
    """
    from .assignments import warm_up_code
    cache.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), **_KERNEL_ENV)
    subprocess.run([sys.executable, "-c", warm_up_code()], env=env, check=True, capture_output=True)
    return cache


def cache_root() -> Path:
    """Where the grading command keeps what it can reuse between runs: vrmath's one cache
    folder, :func:`vrmath.datasets.cache_dir` (``$VRMATH_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/vrmath``, else ``~/.cache/vrmath``)."""
    from ..datasets import cache_dir
    return cache_dir()


def kept_numba_cache(root: Path | None = None) -> Path:
    """A warm numba cache (:func:`warm_numba_cache`) made once for this vrmath, numba,
    numpy and Python and kept under ``root`` (default :func:`cache_root`).

    Compiling vrmath's kernels costs a few seconds per class otherwise.  The folder is
    named by a hash of vrmath's modules (content, path and time stamp, which numba's
    own index checks too), the versions and the warm-up code, so an edited kernel or an
    upgrade gets a fresh one; it is built beside its final name and renamed into place,
    so graders running at the same time never see half of it.
    """
    import hashlib
    from importlib import metadata

    import vrmath

    from .assignments import warm_up_code
    parts = []
    for src in sorted(Path(vrmath.__file__).resolve().parent.glob("*.py")):
        st = src.stat()      # numba's index checks the time stamps too
        parts += [src.read_bytes(), str(src).encode(), str(st.st_mtime_ns).encode()]
    parts += [metadata.version("numba").encode(), metadata.version("numpy").encode(),
              sys.version.encode(), warm_up_code().encode(), repr(_KERNEL_ENV).encode()]
    key = hashlib.sha256(b"\0".join(parts)).hexdigest()[:20]
    base = Path(root) if root else cache_root() / "numba-warm"
    dest = base / key
    if (dest / ".complete").is_file():
        return dest
    base.mkdir(parents=True, exist_ok=True)
    tmp = base / f".{key}-{uuid.uuid4().hex[:8]}"
    try:
        warm_numba_cache(tmp)
        (tmp / ".complete").write_text("")
        try:
            os.rename(tmp, dest)
        except OSError:      # another grader finished first: theirs is as good
            pass
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return dest

def preload_modules(release: Path) -> list[str]:
    """The modules the locked cells of the release's notebooks import at top level (the
    set-up cell's numpy, scipy, vrmath, ...): what a grading kernel may import before
    its notebook runs.  Students' cells are not looked at."""
    names: list[str] = []
    for path in sorted(Path(release).rglob("*.ipynb")):
        try:
            cells = json.loads(path.read_text())["cells"]
        except (OSError, ValueError, KeyError):
            continue
        for cell in cells:
            meta = cell.get("metadata", {}).get("nbgrader", {})
            if cell.get("cell_type") != "code" or not meta.get("locked") or meta.get("solution"):
                continue
            source = "".join(cell.get("source", ""))
            try:
                tree = ast.parse(source)
            except SyntaxError:
                continue
            for node in tree.body:
                if isinstance(node, ast.Import):
                    names += [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
                    names.append(node.module)
    return list(dict.fromkeys(names))


def _descendants(pid: int) -> list[int]:
    """Every process below ``pid`` (from ``/proc``), parents before children."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:
            continue
        ppid = int(text[text.rindex(")") + 2:].split()[1])
        children.setdefault(ppid, []).append(int(stat.parent.name))
    out, todo = [], [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            out.append(child)
            todo.append(child)
    return out

class SandboxKernelManager(AsyncKernelManager):
    """Starts the kernel under bubblewrap (see the module docstring)."""

    run_dir = Unicode("", help="private folder for sockets and connection files").tag(config=True)
    vrmath_dir = Unicode("", help="withheld copy of vrmath bound over the real one").tag(config=True)
    numba_warm = Unicode("", help="read-only warm numba cache").tag(config=True)
    data_dir = Unicode("", help="read-only real data (VRMATH_DATA)").tag(config=True)
    allowed_files = List(Unicode(), help="file names the kernel may see in its folder").tag(config=True)
    files_dir = Unicode("", help="folder the allowed files are bound from (default: the kernel's "
                                 "working folder; the grading command binds the release's)").tag(config=True)
    sandbox_cwd = Unicode("", help="the kernel's working folder inside the sandbox (default: the "
                                   "folder it is started in)").tag(config=True)
    preload = List(Unicode(), help="modules imported before the kernel's first request "
                                   "(those the release's locked cells import)").tag(config=True)
    memory = Int(3 * 2**30, help="address-space limit of the kernel (bytes)").tag(config=True)
    hidden_modules = List(Unicode(), help="modules that cannot be imported while graded "
                                          "(GradedSurface.hidden_modules)").tag(config=True)
    fork = Bool(True, help="fork the kernels of a KernelPool from one pre-imported process "
                           "(vrmath.grading.zygote) where the machine allows it").tag(config=True)
    #: the :class:`Zygote` this manager's kernels are forked from (None: a sandbox each)
    zygote: Any = None

    def data_files(self, cwd: str) -> list[str]:
        """The allowed files that exist (and are not links), bound into the kernel's folder."""
        out = []
        for name in self.allowed_files:
            path = os.path.join(self.files_dir or cwd, name)
            if os.path.isfile(path) and not os.path.islink(path):
                out.append(name)
        return out

    def _kernel_dir(self) -> Path:
        d = self.kernels_dir() / f"k-{uuid.uuid4().hex[:12]}"
        d.mkdir(parents=True, mode=0o700)
        return d

    def kernels_dir(self) -> Path:
        """The folder of the kernels' private folders (nothing else is in it: a zygote's
        sandbox holds all of it, each forked kernel sees only its own)."""
        if not self.run_dir and not getattr(self, "_own_run_dir", None):
            self._own_run_dir = tempfile.mkdtemp(prefix="vrmath-sandbox-")
        return Path(self.run_dir or self._own_run_dir) / "kernels"

    @default("kernel_spec_manager")
    def _sandbox_specs(self) -> KernelSpecManager:
        return SandboxKernelSpecManager()

    def _prepare(self) -> None:
        """A private folder for the kernel's sockets and connection file (kept over restarts)."""
        if not getattr(self, "_sandbox_dir", None):
            self._sandbox_dir = self._kernel_dir()
            self.transport = "ipc"
            self.cache_ports = False
            self.ip = str(self._sandbox_dir / "s")
            self.connection_file = str(self._sandbox_dir / "connection.json")

    def _bwrap(self, kernel_cmd: list[str], cwd: str, zygote: bool = False) -> list[str]:
        """bwrap's command line for ``kernel_cmd`` in the working folder ``cwd``; for a
        :mod:`zygote <vrmath.grading.zygote>`, the folder of every kernel's private
        folder and the data files staged in ``/opt/vrmath-files`` (each forked kernel
        binds them into its own working folder)."""
        import vrmath
        pkg = Path(vrmath.__file__).resolve().parent
        args = [BWRAP, "--unshare-all", "--die-with-parent", "--new-session",
                "--cap-drop", "ALL", "--hostname", "grading"]
        if zygote and os.getuid() == 0:
            # a forked kernel maps its user into a namespace of its own, which the kernel
            # refuses for user 0 without capabilities: the zygote runs as another user of
            # a namespace of its own (the same root outside)
            args += ["--unshare-user", "--uid", "1000", "--gid", "1000"]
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
            args += ["--ro-bind", warm_view(Path(self.numba_warm), self.vrmath_dir), "/opt/numba-warm"]
        own = self.kernels_dir() if zygote else self._sandbox_dir
        args += ["--bind", str(own), str(own), "--tmpfs", cwd]
        for name in self.data_files(cwd):
            args += ["--ro-bind", os.path.join(self.files_dir or cwd, name),
                     os.path.join(STAGED if zygote else cwd, name)]
        env = {
            "HOME": "/tmp/home", "IPYTHONDIR": "/tmp/ipython", "MPLCONFIGDIR": "/tmp/mpl",
            "NUMBA_CACHE_DIR": "/tmp/numba-cache", "VRMATH_NUMBA_WARM": "/opt/numba-warm",
            "VRMATH_SANDBOX_MEMORY": str(self.memory), "PYTHONDONTWRITEBYTECODE": "1",
            "VTK_DEFAULT_OPENGL_WINDOW": "vtkOSOpenGLRenderWindow", **_KERNEL_ENV,
        }
        if self.data_dir:
            env["VRMATH_DATA"] = self.data_dir
        if self.preload:
            env["VRMATH_SANDBOX_PRELOAD"] = ",".join(self.preload)
        if self.hidden_modules:
            env["VRMATH_SANDBOX_HIDDEN"] = ",".join(self.hidden_modules)
        if zygote:
            env["VRMATH_SANDBOX_KERNELS"] = str(own)
            args += ["--dir", HOLD]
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

    def start_zygote(self) -> "Zygote":
        """A :class:`Zygote` started with this manager's sandbox (its settings, not its
        kernel: the manager itself starts nothing)."""
        kernels = self.kernels_dir()
        kernels.mkdir(parents=True, exist_ok=True)
        kw = self._launch_options([sys.executable, "-m", "vrmath.grading.zygote"],
                                  {"cwd": os.getcwd()}, zygote=True)
        proc = subprocess.Popen(kw["cmd"], env=kw["env"], cwd=kw["cwd"], stdin=subprocess.PIPE,
                                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                text=True, start_new_session=True)
        return Zygote(proc, kernels)

    def _launch_options(self, kernel_cmd: list[str], kw: dict[str, Any], zygote: bool = False) -> dict[str, Any]:
        """The launch arguments of :class:`SandboxProvisioner`: the command wrapped in bwrap,
        a cleaned environment, the kernel's chatter discarded."""
        cwd = str(kw.get("cwd") or os.getcwd())
        if self.sandbox_cwd:        # bwrap itself starts in the kernel's private folder
            cwd, kw["cwd"] = self.sandbox_cwd, str(self.kernels_dir() if zygote else self._sandbox_dir)
        env = dict(kw.get("env") or os.environ)
        for key in list(env):
            if key.startswith(("JPY_", "JUPYTER_", "NBGRADER_DB", "VRMATH_GRADING")) or key in ("PWD",):
                env.pop(key)
        env["NBGRADER_EXECUTION"] = "autograde"
        kw["env"] = env
        # the kernel's own chatter ("To connect another client...") is not the student's
        kw.setdefault("stdout", subprocess.DEVNULL)
        kw.setdefault("stderr", subprocess.DEVNULL)
        kw["cmd"] = self._bwrap(kernel_cmd, cwd, zygote)
        return kw


class SandboxKernelSpecManager(KernelSpecManager):
    """Kernel specs as installed, started by :class:`SandboxProvisioner` (jupyter_client's
    public provisioner interface) and interrupted by message (a signal to ``bwrap`` would
    not reach the kernel)."""

    def get_kernel_spec(self, kernel_name: str) -> Any:
        spec = super().get_kernel_spec(kernel_name)
        spec.metadata = {**(spec.metadata or {}),
                         "kernel_provisioner": {"provisioner_name": PROVISIONER}}
        spec.interrupt_mode = "message"
        return spec


#: entry point name of :class:`SandboxProvisioner` (``pyproject.toml``)
PROVISIONER = "vrmath-sandbox"


class SandboxProvisioner(LocalProvisioner):
    """jupyter_client's local provisioner, launching the kernel of a
    :class:`SandboxKernelManager` (its parent) under bubblewrap and killing the
    sandbox's own processes with it."""

    async def pre_launch(self, **kwargs: Any) -> dict[str, Any]:
        km = self.parent
        km._prepare()
        kwargs = await super().pre_launch(**kwargs)
        return km._launch_options(kwargs.pop("cmd"), kwargs)

    async def launch_kernel(self, cmd: list[str], **kwargs: Any) -> Any:
        """Fork the kernel from the manager's zygote when it has one that forks, else
        start it in a sandbox of its own."""
        km = self.parent
        zygote = getattr(km, "zygote", None)
        if zygote is None or not zygote.forks or "vrmath.grading.kernel_main" not in cmd:
            return await super().launch_kernel(cmd, **kwargs)
        argv = cmd[cmd.index("vrmath.grading.kernel_main") + 1:]
        cwd = km.sandbox_cwd or str(kwargs.get("cwd") or os.getcwd())
        self.process = zygote.spawn(argv, cwd, str(km._sandbox_dir), km.data_files(cwd))
        self.pid, self.pgid, self.cwd = self.process.pid, None, cwd
        return self.connection_info

    async def kill(self, restart: bool = False) -> None:
        if isinstance(self.process, ForkedKernel):     # PID 1 of its namespace: all of it
            await super().kill(restart=restart)
            return
        # jupyter_client kills bwrap's process group; the sandbox's own processes are in a
        # session of their own and die with bwrap only once bwrap has armed
        # --die-with-parent, which a kernel killed right after its start may not have
        # done yet.  Freeze bwrap (no new children) and kill what it started first.
        pid = self.pid if self.process is not None else None
        if pid:
            try:
                os.kill(pid, signal.SIGSTOP)
            except ProcessLookupError:
                pid = None
        for child in _descendants(pid) if pid else ():
            try:
                os.kill(child, signal.SIGKILL)
            except ProcessLookupError:
                pass
        await super().kill(restart=restart)

    async def cleanup(self, restart: bool = False) -> None:
        await super().cleanup(restart=restart)
        sandbox = getattr(self.parent, "_sandbox_dir", None)
        if not restart and sandbox:
            shutil.rmtree(sandbox, ignore_errors=True)
            if getattr(self.parent, "zygote", None) is None:
                _remove_if_empty(Path(sandbox).parent)


def _remove_if_empty(folder: Path) -> None:
    try:
        folder.rmdir()
    except OSError:         # not empty (another kernel's folder) or gone
        pass


class Zygote:
    """The grading process's end of a :mod:`zygote <vrmath.grading.zygote>`: a sandbox
    that forks pre-imported, isolated kernels (:meth:`SandboxKernelManager.start_zygote`).

    Requests are answered at once and may come from any thread (one at a time)."""

    def __init__(self, proc: subprocess.Popen, kernels: Path | None = None) -> None:
        import threading
        self.proc = proc
        self.kernels = kernels          #: the folder of its kernels' folders
        self._lock = threading.Lock()
        self._hello: dict[str, Any] | None = None

    #: seconds the zygote gets to import and probe, and to answer a request
    start_timeout = 120.0
    answer_timeout = 60.0

    def _read(self, timeout: float) -> dict[str, Any]:
        import select
        stream = self.proc.stdout
        # one line per answer, read whole: nothing is left buffered between answers
        if stream is None or not select.select([stream], [], [], timeout)[0]:
            self._kill()
            raise OSError(f"the grading zygote did not answer within {timeout:g} s")
        line = stream.readline()
        if not line:
            raise OSError("the grading zygote has stopped")
        return json.loads(line)

    def _kill(self) -> None:
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except OSError:
            pass

    def ready(self) -> dict[str, Any]:
        """The zygote's first line (waits for it): ``fork`` says whether it can fork
        isolated kernels here, ``error`` why not."""
        with self._lock:
            if self._hello is None:
                try:
                    self._hello = self._read(self.start_timeout)
                except (OSError, ValueError) as e:
                    self._kill()
                    self._hello = {"fork": False, "error": str(e)}
        return self._hello

    @property
    def forks(self) -> bool:
        return bool(self.ready().get("fork")) and self.proc.poll() is None

    def request(self, **req: Any) -> dict[str, Any]:
        self.ready()
        with self._lock:
            if self.proc.poll() is not None or self.proc.stdin is None:
                raise OSError("the grading zygote has stopped")
            self.proc.stdin.write(json.dumps(req) + "\n")
            self.proc.stdin.flush()
            answer = self._read(self.answer_timeout)
        if "error" in answer:
            raise OSError(answer["error"])
        return answer

    def spawn(self, argv: list[str], cwd: str, kdir: str, files: Sequence[str]) -> "ForkedKernel":
        """A kernel started with ``argv`` (ipykernel's arguments) in ``cwd``, its sockets in
        ``kdir``, the staged data files ``files`` bound into ``cwd``."""
        staged = {name: os.path.join(STAGED, name) for name in files}
        pid = self.request(op="spawn", argv=list(argv), cwd=cwd, kdir=kdir, files=staged)["pid"]
        return ForkedKernel(self, int(pid))

    def close(self) -> None:
        """Stop the zygote and every kernel it forked."""
        if self.proc.poll() is None:
            try:
                with self._lock:
                    if self.proc.stdin:
                        self.proc.stdin.write('{"op": "exit"}\n')
                        self.proc.stdin.close()
                self.proc.wait(5)
            except (OSError, ValueError, subprocess.TimeoutExpired):
                pass
        if self.proc.poll() is None:
            self._kill()
            self.proc.wait()
        for stream in (self.proc.stdin, self.proc.stdout):
            try:
                if stream:
                    stream.close()
            except OSError:
                pass
        if self.kernels is not None:
            _remove_if_empty(self.kernels)


class ForkedKernel:
    """A kernel forked by a :class:`Zygote`, as much of :class:`subprocess.Popen` as
    jupyter_client's :class:`LocalProvisioner` uses."""

    stdin = stdout = stderr = None

    def __init__(self, zygote: Zygote, pid: int) -> None:
        self.zygote = zygote
        self.pid = pid
        self.returncode: int | None = None

    def poll(self) -> int | None:
        if self.returncode is None:
            try:
                self.returncode = self.zygote.request(op="poll", pid=self.pid)["status"]
            except OSError:                  # the zygote is gone, and its kernels with it
                self.returncode = -signal.SIGKILL
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        import time
        end = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            if end is not None and time.monotonic() > end:
                raise subprocess.TimeoutExpired(f"kernel {self.pid}", timeout)
            time.sleep(0.01)
        return self.returncode

    def send_signal(self, sig: int) -> None:
        if self.poll() is None:
            try:
                self.zygote.request(op="signal", pid=self.pid, sig=int(sig))
            except OSError:
                pass

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)

    def terminate(self) -> None:
        self.send_signal(signal.SIGTERM)


async def wait_until_ready(km: Any, kc: Any, timeout: float = 60.0) -> None:
    """Wait until the kernel answers a ``kernel_info`` request on the shell channel and
    the IOPub messages of that request reach ``kc`` (so no output of the first cell is
    lost).  Only replies to the request sent here count: nothing left in the queues from
    earlier (a kernel that answered once and then died) passes for a live kernel.

    jupyter_client's ``wait_for_ready`` does the same and then listens to IOPub for a
    further 0.2 s of silence; nbclient ignores messages that answer nothing it sent, so
    the queue is only drained here, without waiting.
    """
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout

    async def answer(channel: Any, msg_id: str, wait: float) -> bool:
        until = loop.time() + wait
        while (left := until - loop.time()) > 0:
            try:
                msg = await channel.get_msg(timeout=left)
            except Empty:
                return False
            if msg.get("parent_header", {}).get("msg_id") == msg_id:
                return True
        return False

    while True:
        msg_id = kc.kernel_info()
        if await answer(kc.shell_channel, msg_id, 1.0) and await answer(kc.iopub_channel, msg_id, 0.5):
            break
        if not await km.is_alive():
            raise RuntimeError("Kernel died before replying to kernel_info")
        if loop.time() > deadline:
            raise RuntimeError(f"Kernel didn't respond in {timeout:g} seconds")
    while True:
        try:
            await kc.iopub_channel.get_msg(timeout=0)
        except Empty:
            break


class LaunchBudget:
    """How many more kernels a :class:`KernelPool` may start ahead of need: one per
    notebook still to grade, shared by the grading processes (a ``multiprocessing.Value``
    or, in one process, a plain counter), so that no kernel boots for nobody at the end."""

    def __init__(self, count: int | None = None, shared: Any = None) -> None:
        self._shared = shared
        self._count = count

    def claim(self) -> bool:
        """Take one launch from the budget; False when it is spent."""
        if self._shared is not None:
            with self._shared.get_lock():
                if self._shared.value <= 0:
                    return False
                self._shared.value -= 1
                return True
        if self._count is None:
            return True
        if self._count <= 0:
            return False
        self._count -= 1
        return True


class KernelPool:
    """Sandboxed kernels started ahead of need; each grades exactly one notebook.

    :meth:`take` hands out the oldest kernel that was started (it has booted, imported
    its preloaded modules and connected meanwhile) and at once starts its replacement, so
    the next kernel boots while this notebook is graded.  :meth:`discard` kills a used
    kernel; a kernel is never handed out twice, so nothing one student's code did to its
    kernel (or to its sandbox's ``/tmp`` and working folder) reaches another student.
    Every kernel still waiting is killed by :meth:`close` (also on leaving a ``with``
    block, on errors, and at interpreter exit); bubblewrap's ``--die-with-parent`` kills
    them if this process dies.

    Kernels run in a fixed working folder ``cwd`` (the submission's folder is not known
    when they start); ``SandboxKernelManager.files_dir`` says where the allowed data files
    come from.  While the pool is :meth:`active`, :class:`SandboxExecute` takes its
    kernels from it.

    Parameters
    ----------
    config : traitlets Config
        The configuration (``SandboxKernelManager.*``) the kernels are started with.
    cwd : str
        The kernels' working folder inside the sandbox.
    kernel_name : str
        Kernel spec of the notebooks this pool serves (others get a kernel of their own).
    size : int
        Kernels kept starting ahead of need.
    budget : LaunchBudget, optional
        Limit on the kernels started ahead of need (default: none).
    """

    def __init__(self, config: Any, cwd: str, kernel_name: str = "python3", size: int = 1,
                 budget: LaunchBudget | None = None,
                 extra_arguments: Sequence[str] = ("--HistoryManager.hist_file=:memory:",),
                 fork: bool = True) -> None:
        self.config = config
        self.fork = fork
        self.zygote: Zygote | None = None
        self.cwd = cwd
        self.kernel_name = kernel_name
        self.size = max(0, int(size))
        self.budget = budget or LaunchBudget()
        self.extra_arguments = list(extra_arguments)
        self._waiting: deque[tuple[Any, Any]] = deque()
        self._closed = False
        self.launched = 0            #: kernels started
        self.taken = 0               #: kernels handed out
        self.discarded = 0           #: kernels killed after use (or unused, by close)
        atexit.register(self.close)

    # -- life cycle -------------------------------------------------------------------
    def __enter__(self) -> "KernelPool":
        self.fill()
        return self.activate()

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def activate(self) -> "KernelPool":
        """Make this the pool :class:`SandboxExecute` takes its kernels from."""
        global _ACTIVE_POOL
        _ACTIVE_POOL = self
        return self

    def close(self) -> None:
        """Kill every kernel not handed out; the pool hands out nothing more."""
        global _ACTIVE_POOL
        if _ACTIVE_POOL is self:
            _ACTIVE_POOL = None
        self._closed = True
        while self._waiting:
            self._kill(*self._waiting.popleft())
        zygote, self.zygote = self.zygote, None
        if zygote is not None:
            zygote.close()
        atexit.unregister(self.close)

    @property
    def waiting(self) -> int:
        """Kernels started and not yet handed out."""
        return len(self._waiting)

    def serves(self, kernel_name: str) -> bool:
        return not self._closed and (not kernel_name or kernel_name == self.kernel_name)

    # -- kernels ----------------------------------------------------------------------
    def start_zygote(self) -> Zygote | None:
        """The pool's :class:`Zygote` (started on first call, if the pool forks); it is
        used once it says it can fork isolated kernels here."""
        if self.fork and self.zygote is None and not self._closed:
            km = SandboxKernelManager(kernel_name=self.kernel_name, config=self.config,
                                      sandbox_cwd=self.cwd)
            if not km.fork:
                self.fork = False
                return None
            self.zygote = km.start_zygote()
        return self.zygote

    def _launch(self) -> tuple[Any, Any]:
        km = SandboxKernelManager(kernel_name=self.kernel_name, config=self.config,
                                  sandbox_cwd=self.cwd)
        km.zygote = self.start_zygote()
        run_sync(km.start_kernel)(extra_arguments=list(self.extra_arguments))
        self.launched += 1
        try:
            kc = km.client()
            kc.start_channels()
            kc.kernel_info()      # queued: answered as soon as the kernel is up
        except Exception:
            run_sync(km.shutdown_kernel)(now=True)
            raise
        return km, kc

    def fill(self) -> None:
        """Start kernels until ``size`` are waiting (as far as the budget allows)."""
        while not self._closed and len(self._waiting) < self.size and self.budget.claim():
            self._waiting.append(self._launch())

    def take(self, timeout: float = 60.0) -> tuple[Any, Any]:
        """A started, ready kernel ``(manager, client)`` for one notebook."""
        if self._closed:
            raise RuntimeError("the kernel pool is closed")
        for attempt in range(2):
            km, kc = self._waiting.popleft() if self._waiting else self._launch()
            self.fill()                       # the next one boots while this one grades
            try:
                run_sync(wait_until_ready)(km, kc, timeout)
            except Exception:
                self._kill(km, kc)
                if attempt:
                    raise
                continue
            self.taken += 1
            return km, kc
        raise AssertionError("unreachable")

    def discard(self, km: Any, kc: Any) -> None:
        """Kill a kernel after its notebook: it is never handed out again."""
        self._kill(km, kc)

    def _kill(self, km: Any, kc: Any) -> None:
        try:
            kc.stop_channels()
        finally:
            try:
                if km.has_kernel:
                    run_sync(km.shutdown_kernel)(now=True)
                else:
                    run_sync(km.cleanup_resources)()
            finally:
                self.discarded += 1


_ACTIVE_POOL: KernelPool | None = None


def active_pool() -> KernelPool | None:
    """The :class:`KernelPool` grading kernels come from now, if any."""
    return _ACTIVE_POOL


class SandboxExecute(GuardedExecute):
    """nbgrader's Execute, with the runtime audit (:class:`GuardedExecute`), in a
    :class:`SandboxKernelManager`, surviving stuck cells."""

    interrupt_grace = Float(3.0, help="seconds a kernel gets to honour an interrupt").tag(config=True)

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs["kernel_manager_class"] = SandboxKernelManager
        super().__init__(*args, **kwargs)
        # a restarted kernel never sends the idle message of the cell it abandoned
        self.raise_on_iopub_timeout = False
        # nbclient interrupts a cell that runs out of time (its public way); a kernel that
        # ignores the interrupt is restarted (:meth:`_after_timeout`)
        self.interrupt_on_timeout = True
        # a grading kernel is thrown away after its notebook: kill it instead of waiting
        # about half a second for it to shut down politely
        self.shutdown_kernel = "immediate"
        self._pooled_kc: Any = None

    def preprocess(self, nb: Any, resources: Any = None, km: Any = None) -> Any:
        self._replay: list[tuple[str, list[str] | None]] = []
        pool = active_pool()
        name = self.kernel_name or nb.metadata.get("kernelspec", {}).get("name", "")
        if km is not None or pool is None or not pool.serves(name):
            return super().preprocess(nb, resources, km)
        km, kc = pool.take(self.startup_timeout or 60)
        self._pooled_kc = kc
        try:
            return super().preprocess(nb, resources, km)
        finally:
            self._pooled_kc = None
            self.kc = None
            pool.discard(km, kc)      # never used for a second notebook

    async def async_start_new_kernel_client(self) -> Any:
        """The pooled kernel's client (already connected and ready), or a new client
        made ready without jupyter_client's trailing 0.2 s wait on IOPub."""
        assert self.km is not None
        if self._pooled_kc is not None:
            self.kc = self._pooled_kc
        else:
            try:
                self.kc = self.km.client()
                self.kc.start_channels()
                await wait_until_ready(self.km, self.kc, self.startup_timeout or 60)
            except Exception as e:
                self.log.error("Error occurred while starting new kernel client: %s", e)
                await self.km.shutdown_kernel(now=True)
                raise
        self.kc.allow_stdin = False
        await run_hook(self.on_notebook_start, notebook=self.nb)
        return self.kc

    start_new_kernel_client = run_sync(async_start_new_kernel_client)

    async def async_execute_cell(self, cell: Any, cell_index: int, execution_count: Any = None,
                                 store_history: bool = True) -> Any:
        loop = asyncio.get_running_loop()
        start = loop.time()
        out = await super().async_execute_cell(cell, cell_index, execution_count, store_history)
        limit = self.timeout_func(cell) if self.timeout_func is not None else self.timeout
        # nbclient waited for the reply as long as the timeout allows: it timed out
        if cell.cell_type == "code" and limit and loop.time() - start >= limit:
            await self._after_timeout(cell, cell_index, limit)
        elif cell.cell_type == "code" and cell.source.strip():
            meta = cell.metadata.get("nbgrader", {})
            setup = meta.get("locked") and not meta.get("solution") and not meta.get("grade")
            self._replay.append((cell.source, defined_names(cell.source) if setup else None))
        return out

    execute_cell = run_sync(async_execute_cell)

    async def _after_timeout(self, cell: Any, cell_index: int, limit: float) -> None:
        """nbclient has interrupted the kernel (``interrupt_on_timeout``); a kernel that
        ignores the interrupt is restarted and the cells before this one are replayed, so
        that only this cell scores 0."""
        self._found.append({"level": "review", "cell": cell.metadata.get("nbgrader", {}).get(
            "grade_id") or f"cell {cell_index + 1}", "message":
            f"did not finish within {limit:g} s and was stopped (it scores 0 if it is a test; "
            f"the cells after it ran)"})
        if not await self._responsive(self.interrupt_grace):
            self.log.error("The kernel ignored the interrupt; restarting it and replaying "
                           "the %d cells before this one", len(self._replay))
            await self._restart_and_replay()

    async def _responsive(self, wait: float) -> bool:
        """The kernel runs a new (empty) request within ``wait`` seconds."""
        msg_id = self.kc.execute("", silent=True, store_history=False, allow_stdin=False)
        loop = asyncio.get_running_loop()
        deadline = loop.time() + wait
        while (left := deadline - loop.time()) > 0:
            try:
                msg = await self.kc.shell_channel.get_msg(timeout=left)
            except Empty:
                return False
            if msg.get("parent_header", {}).get("msg_id") == msg_id:
                return True
        return False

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
        for source, setup_names in self._replay:
            if setup_names is not None:           # the guard watches the set-up cell again
                await self._replay_cell(source)
                await self._ask("protect", names=setup_names)
            elif not await self._replay_cell(source):
                return

    async def _replay_cell(self, source: str) -> bool:
        """Run one cell again, silently; False if it timed out."""
        msg_id = self.kc.execute(source, silent=True, store_history=False, allow_stdin=False)
        deadline = asyncio.get_running_loop().time() + (self.timeout or 30)
        while True:
            left = deadline - asyncio.get_running_loop().time()
            if left <= 0:
                self.log.error("Replaying a cell timed out; later cells run without it")
                return False
            try:
                reply = await self.kc.shell_channel.get_msg(timeout=left)
            except Empty:
                continue
            if reply["parent_header"].get("msg_id") == msg_id:
                return True
