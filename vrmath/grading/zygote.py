"""Grading kernels forked from one process that has already imported what they need.

Booting a grading kernel costs about 0.9 s of CPU, most of it imports (ipykernel, numpy,
``scipy.spatial.transform`` alone 0.4 s), and a notebook of ps1 runs in a fifth of that.
So one process per course (the *zygote*, started in the sandbox like any grading kernel:
:class:`vrmath.grading.sandbox.SandboxKernelManager`) imports ipykernel and the release's
set-up modules once and forks a kernel for every notebook.  Each forked kernel is set
apart from the zygote and from every other kernel before it runs anything:

* its own user, mount, PID, IPC and network namespaces (a process of one kernel cannot
  name, signal, trace or read another's: a process in another user namespace holds no
  capability over it); the kernel is the child of that PID namespace's first process
  (:func:`_init`), as it is of bubblewrap's, so its own signals reach it;
* a fresh, empty ``/tmp`` (its ``HOME``, IPython and numba folders), ``/dev`` and
  working folder, with what the sandbox bound there bound again (a virtual environment
  under ``/tmp``, the devices) and the release's data files read-only; of the folder of
  kernel sockets only its own;
* then every capability dropped and ``no_new_privs`` set, so it cannot undo those mounts
  (nor from a user namespace of its own: inherited mounts are locked there); the
  zygote's control pipe closed (standard streams on ``/dev/null``); the resource limits
  of a booted kernel; the random generators re-seeded.

Then it initialises ipykernel, imports the set-up modules the zygote did not (display
libraries, which must see the kernel's environment), installs the runtime audit's guard
and serves its one notebook, exactly as :mod:`vrmath.grading.kernel_main` does.  Nothing
a student's code does reaches the zygote (copy-on-write memory; the zygote never runs
notebook code) or the next kernel.

Where the namespaces cannot be made (unprivileged user namespaces switched off, some
container runtimes), the zygote says so when it starts and the grading process starts one
sandbox per kernel instead (slower, as isolated).

The zygote talks to the grading process over its standard input and output, one JSON
object per line: ``{"op": "spawn", "argv", "cwd", "kdir", "files"}`` answers
``{"pid"}``; ``{"op": "poll", "pid"}`` answers ``{"status"}`` (``None`` while it runs);
``{"op": "signal", "pid", "sig"}``; ``{"op": "exit"}``.  The first line it writes is
``{"ready": true, "fork": bool, "error": str}``.

    python -m vrmath.grading.zygote      (inside bubblewrap; see SandboxKernelManager)
"""
from __future__ import annotations

import ctypes
import json
import os
import re
import signal
import sys
from typing import Any, Callable

# clone(2) and mount(2) flags (linux/sched.h, linux/mount.h)
_NEWNS, _NEWUSER, _NEWPID, _NEWIPC, _NEWNET = 0x20000, 0x10000000, 0x20000000, 0x08000000, 0x40000000
_MS_RDONLY, _MS_NOSUID, _MS_NODEV, _MS_NOEXEC = 1, 2, 4, 8
_MS_REMOUNT, _MS_BIND, _MS_REC, _MS_PRIVATE = 32, 4096, 16384, 1 << 18
_MNT_DETACH = 2
_PR_SET_NO_NEW_PRIVS, _PR_CAPBSET_DROP, _PR_SET_CHILD_SUBREAPER, _PR_SET_DUMPABLE = 38, 24, 36, 4
_PR_CAP_AMBIENT, _PR_CAP_AMBIENT_CLEAR_ALL = 47, 4

#: set-up modules a kernel imports itself, after ipykernel has set up its environment
#: (matplotlib picks its backend from it, pyvista its notebook mode)
DISPLAY_MODULES = ("matplotlib", "pyvista", "vtk", "vtkmodules", "ipywidgets", "IPython")

_libc = ctypes.CDLL(None, use_errno=True)


def _check(result: int, what: str) -> None:
    if result != 0:
        err = ctypes.get_errno()
        raise OSError(err, f"{what}: {os.strerror(err)}")


def _mount(source: str | None, target: str, fstype: str | None, flags: int) -> None:
    _check(_libc.mount(source and source.encode(), target.encode(), fstype and fstype.encode(),
                       ctypes.c_ulong(flags), None), f"mount {target}")


def _write(path: str, text: str) -> None:
    with open(path, "w") as f:
        f.write(text)


def _drop_capabilities() -> None:
    """No capability left in any set (bounding, ambient, effective, permitted,
    inheritable), and none to be gained by executing a program."""
    for cap in range(64):
        if _libc.prctl(_PR_CAPBSET_DROP, cap, 0, 0, 0) != 0 and ctypes.get_errno() == 22:
            break                                  # EINVAL: past the last capability
    _libc.prctl(_PR_CAP_AMBIENT, _PR_CAP_AMBIENT_CLEAR_ALL, 0, 0, 0)

    class Header(ctypes.Structure):
        _fields_ = [("version", ctypes.c_uint32), ("pid", ctypes.c_int)]

    class Data(ctypes.Structure):
        _fields_ = [("effective", ctypes.c_uint32), ("permitted", ctypes.c_uint32),
                    ("inheritable", ctypes.c_uint32)]

    data = (Data * 2)()                            # all zero
    _check(_libc.capset(ctypes.byref(Header(0x20080522, 0)), data), "capset")
    _check(_libc.prctl(_PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0), "no_new_privs")


def _enter_namespaces() -> None:
    """Move this (single-threaded, just forked) process into new namespaces; the next
    child it forks is PID 1 of a PID namespace of its own."""
    uid, gid = os.getuid(), os.getgid()
    _check(_libc.unshare(_NEWUSER | _NEWNS | _NEWPID | _NEWIPC | _NEWNET), "unshare")
    _write("/proc/self/setgroups", "deny")
    _write("/proc/self/uid_map", f"{uid} {uid} 1")
    _write("/proc/self/gid_map", f"{gid} {gid} 1")


#: an empty folder of the zygote's sandbox where a kernel holds mounts while it remakes
#: the folders around them
HOLD = "/opt/vrmath-hold"
#: where the zygote's sandbox holds the release's data files for its kernels
STAGED = "/opt/vrmath-files"


def _mount_points() -> list[str]:
    """Every mount point of this mount namespace, in mount order."""
    out = []
    with open("/proc/self/mountinfo") as f:
        for line in f:
            point = line.split()[4]
            # mountinfo escapes blanks, tabs, newlines and backslashes as octal
            out.append(re.sub(r"\\([0-7]{3})", lambda m: chr(int(m.group(1), 8)), point))
    return out


def _under(path: str, folder: str) -> bool:
    return path.startswith(folder.rstrip("/") + "/")


def _renew(folder: str, keep: dict[str, str], mode: int = 0o755) -> None:
    """A fresh, empty tmpfs on ``folder`` holding only ``keep``: each destination bound
    (with its own mounts) to what its source was before (a source inside ``folder``
    is held in :data:`HOLD` meanwhile)."""
    held = []
    for n, (dest, source) in enumerate(keep.items()):
        hold = os.path.join(HOLD, str(n))
        directory = os.path.isdir(source)
        os.mkdir(hold) if directory else open(hold, "w").close()
        _mount(source, hold, None, _MS_BIND | _MS_REC)
        held.append((hold, dest, directory))
    _mount("tmpfs", folder, "tmpfs", _MS_NOSUID | _MS_NODEV)
    os.chmod(folder, mode)
    for hold, dest, directory in held:
        os.makedirs(dest if directory else os.path.dirname(dest), exist_ok=True)
        if not directory:
            open(dest, "w").close()
        _mount(hold, dest, None, _MS_BIND | _MS_REC)
        _check(_libc.umount2(hold.encode(), _MNT_DETACH), f"umount {hold}")
        os.rmdir(hold) if directory else os.unlink(hold)


def _isolate(cwd: str, kdir: str, files: dict[str, str]) -> None:
    """The mounts of one kernel (run as PID 1 of its namespaces), then no capabilities.

    Fresh ``/tmp``, ``/dev`` and working folder ``cwd``: what the sandbox bound under
    ``/tmp`` (a virtual environment, the data, which may live there) and ``/dev``'s
    devices are bound again; ``files`` maps names in ``cwd`` to the read-only files the
    zygote's sandbox staged; of the folder of kernel folders only ``kdir`` (its sockets
    and connection file) is left."""
    _mount(None, "/", None, _MS_REC | _MS_PRIVATE)
    try:        # a /proc of its own PID namespace, where the kernel allows it (it does not
        # below a /proc with read-only parts mounted over it, as bubblewrap run as root
        # makes; the zygote's /proc then stays, and shows nothing of use: every other
        # process is in another user namespace)
        _mount("proc", "/proc", "proc", _MS_NOSUID | _MS_NODEV | _MS_NOEXEC)
    except OSError:
        pass
    _mount("tmpfs", HOLD, "tmpfs", _MS_NOSUID | _MS_NODEV)     # a hold of its own
    kernels = os.path.dirname(kdir)
    points = list(dict.fromkeys(p for p in _mount_points() if _under(p, "/tmp")))
    top = [p for p in points if not any(_under(p, q) for q in points)]
    keep = {p: p for p in top if p != kernels and not _under(kernels, p)}
    if _under(kernels, "/tmp"):
        keep[kdir] = kdir
    _renew("/tmp", keep, 0o1777)
    if not _under(kernels, "/tmp"):
        _renew(kernels, {kdir: kdir})
    links = {e: os.readlink(f"/dev/{e}") for e in os.listdir("/dev") if os.path.islink(f"/dev/{e}")}
    _renew("/dev", {f"/dev/{e}": f"/dev/{e}" for e in os.listdir("/dev")
                    if e not in links and e not in ("shm", "mqueue")})
    for e, target in links.items():
        os.symlink(target, f"/dev/{e}")
    os.mkdir("/dev/shm", 0o1777)
    _renew(cwd, {os.path.join(cwd, name): source for name, source in files.items()})
    for name in files:          # read-only as staged; said again in case a kernel differs
        _mount(None, os.path.join(cwd, name), None,
               _MS_REMOUNT | _MS_BIND | _MS_RDONLY | _MS_NOSUID | _MS_NODEV)
    for folder in (HOLD, STAGED):       # nothing left to see or write there
        if os.path.isdir(folder):
            _mount("tmpfs", folder, "tmpfs", _MS_RDONLY | _MS_NOSUID | _MS_NODEV)
    _drop_capabilities()


def _silence() -> None:
    """Standard streams on /dev/null, every other descriptor closed (the control pipe)."""
    null = os.open(os.devnull, os.O_RDWR)
    for fd in (0, 1, 2):
        os.dup2(null, fd)
    os.closerange(3, 65536)


def _reseed() -> None:
    """Fresh random state, as a newly started Python would have."""
    import random
    random.seed()
    numpy = sys.modules.get("numpy")
    if numpy is not None:
        numpy.random.seed()


def _init(kernel: int) -> int:
    """PID 1 of a kernel's namespace: reap what ends there until the kernel does, then end
    with its status (and the namespace with it).  The kernel is not PID 1 itself, which
    the kernel would protect from its own signals (``os.kill(os.getpid(), SIGKILL)``).

    Not dumpable: the kernel (same user, same namespace) may not trace it or read it."""
    _libc.prctl(_PR_SET_DUMPABLE, 0, 0, 0, 0)
    while True:
        try:
            pid, status = os.wait()
        except ChildProcessError:
            return 1
        if pid == kernel:
            code = os.waitstatus_to_exitcode(status)
            return code if code >= 0 else 128 - code


def _kernel(req: dict[str, Any], state: dict[str, Any]) -> None:
    """The forked kernel's namespace: its isolation, then PID 1 there and the kernel as
    its child (never returns)."""
    code = 1
    try:
        _isolate(req["cwd"], req["kdir"], req.get("files", {}))
        kernel = os.fork()
        if kernel:
            code = _init(kernel)
        else:
            os.setsid()
            from . import kernel_main
            kernel_main.limits(state["memory"])
            kernel_main.seed_numba_cache(state["warm"])
            os.chdir(req["cwd"])
            _reseed()
            sys.argv = ["ipykernel_launcher", *req["argv"]]
            kernel_main.boot(state["preload"])
            code = 0
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else 0
    except BaseException:  # noqa: BLE001 - nobody to tell but the exit status
        code = 1
    finally:
        os._exit(code)


def _fork_isolated(run: Callable[[], None]) -> int:
    """Fork a process in namespaces of its own (:func:`_enter_namespaces`; PID 1 there)
    that calls ``run`` (which must not return); its PID as the zygote sees it.  The
    zygote is its parent (a subreaper: the process in between exits at once)."""
    read, write = os.pipe()
    first = os.fork()
    if first == 0:                     # in the child: never back in the zygote's loop
        try:
            os.close(read)
            _enter_namespaces()
            pid = os.fork()
            if pid == 0:
                os.close(write)
                run()
            os.write(write, str(pid).encode())
            os._exit(0)
        except BaseException as e:  # noqa: BLE001 - reported through the pipe
            try:
                os.write(write, f"error {e}".encode())
            finally:
                os._exit(1)
    os.close(write)
    with os.fdopen(read, "rb") as f:
        answer = f.read().decode()
    os.waitpid(first, 0)
    if not answer.isdigit():
        raise OSError(answer.removeprefix("error ") or "the kernel could not be forked")
    return int(answer)


def _spawn(req: dict[str, Any], state: dict[str, Any]) -> int:
    """Fork a kernel for ``req``; its namespace's PID 1 as the zygote sees it."""
    def run() -> None:
        _silence()
        _kernel(req, state)
    return _fork_isolated(run)


def _probe(state: dict[str, Any]) -> str:
    """Empty string if a kernel can be isolated here, else why not (a kernel folder like
    a real kernel's is made for the probe and removed)."""
    import shutil
    kdir = os.path.join(state["kernels"], f"probe-{os.getpid()}")
    os.makedirs(kdir, exist_ok=True)
    read, write = os.pipe()

    def run() -> None:
        try:
            _isolate(state["cwd"], kdir, {})
            os._exit(0 if not os.listdir(state["cwd"]) else 3)
        except BaseException as e:  # noqa: BLE001 - the reason is the answer
            os.write(write, str(e).encode())
            os._exit(2)
    try:
        pid = _fork_isolated(run)
        os.close(write)
        with os.fdopen(read, "rb") as f:
            why = f.read().decode()
        code = os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])
    except OSError as e:
        why, code = str(e), 2
    finally:
        shutil.rmtree(kdir, ignore_errors=True)
    if code != 0:
        return why or f"the isolation probe exited with {code}"
    return ""


def _status(pid: int, done: dict[int, int]) -> int | None:
    """Exit code of the kernel ``pid``, None while it runs."""
    if pid in done:
        return done[pid]
    try:
        got, status = os.waitpid(pid, os.WNOHANG)
    except ChildProcessError:          # not ours (any more): gone
        return done.setdefault(pid, -signal.SIGKILL)
    if got == 0:
        return None
    done[pid] = os.waitstatus_to_exitcode(status)
    return done[pid]


def main() -> None:
    from . import kernel_main
    control_in = os.fdopen(os.dup(0), "r")
    control_out = os.fdopen(os.dup(1), "w")
    null = os.open(os.devnull, os.O_RDWR)
    for fd in (0, 1):                  # nothing the imports print reaches the protocol
        os.dup2(null, fd)
    state = {**kernel_main.settings(), "kernels": os.environ.pop("VRMATH_SANDBOX_KERNELS", ""),
             "cwd": os.getcwd()}
    kernel_main.hide(state["hidden"])
    _libc.prctl(_PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0)   # forked kernels stay our children
    import ipykernel.kernelapp  # noqa: F401 - the point of the zygote
    early = ",".join(n for n in state["preload"].split(",")
                     if n and n.split(".")[0] not in DISPLAY_MODULES)
    kernel_main.preload(early)
    why = _probe(state)
    control_out.write(json.dumps({"ready": True, "fork": not why, "error": why}) + "\n")
    control_out.flush()
    done: dict[int, int] = {}
    kernels: set[int] = set()
    for line in control_in:
        req = json.loads(line)
        op = req.get("op")
        answer: dict[str, Any] = {}
        try:
            if op == "spawn":
                pid = _spawn(req, state)
                kernels.add(pid)
                answer = {"pid": pid}
            elif op == "poll":
                answer = {"status": _status(int(req["pid"]), done)}
            elif op == "signal":
                pid = int(req["pid"])
                if pid in kernels and _status(pid, done) is None:
                    os.kill(pid, int(req["sig"]))
                answer = {"ok": True}
            elif op == "exit":
                break
            else:
                answer = {"error": f"unknown request {op!r}"}
        except Exception as e:  # noqa: BLE001 - the grading process decides
            answer = {"error": f"{type(e).__name__}: {e}"}
        control_out.write(json.dumps(answer) + "\n")
        control_out.flush()
    for pid in kernels:
        if _status(pid, done) is None:
            os.kill(pid, signal.SIGKILL)


if __name__ == "__main__":
    main()
