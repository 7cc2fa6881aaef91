"""The grading kernel's own watch over what submitted code does (the runtime audit).

Installed in the grading kernel before any cell of the notebook runs (by the sandbox's
entry point, or by the executor's first request), a :class:`Guard` keeps a snapshot of
what the tests rely on and is asked by the executor (:class:`GuardedExecute`) right
before and right after every test cell whether it still holds:

* the modules the tests use (numpy, scipy, vrmath with its grading helpers, builtins,
  math): every attribute the same object as at start, and ``sys.modules`` holding the
  same modules;
* no class or function of those modules changed (``Tally.score = ...``,
  ``f.__code__ = ...``: seen by an audit hook, :func:`sys.addaudithook`, which code
  cannot remove);
* IPython's cell machinery unchanged: no input or AST transformer, event callback,
  tracer or import hook added by notebook code; the shell, kernel and session not
  given methods of their own;
* no notebook file or gradebook opened or searched for, no database connected to.

Anything else a notebook does is its own business: any import, any name, ``getattr``,
``vars``, reading ``sys.float_info``.  The names the locked set-up cells define (``R``,
``as_array``, ``np``...) are put back for the duration of each test cell if a student's
cell rebound them, and the student's own value afterwards; an array the set-up cell made
and a student changed in place is restored.  That is reported *for review*; it cannot
change a score.  What the tests cannot trust any more is *tampering*: every test cell
that runs while it is in effect scores 0, and its output says why.

A call of a function the sandbox withholds (:func:`withheld`) raises
:class:`WithheldError` and is reported for review.

The executor talks to the guard with ordinary Jupyter ``execute_request`` messages
(empty code, a ``user_expressions`` entry calling :func:`request`), which IPython
evaluates without running them through input or AST transformers.
"""
from __future__ import annotations

import hashlib
import json
import os
import sys
from typing import Any

__all__ = ["WithheldError", "withheld", "Guard", "install", "request", "PROTECTED_PREFIXES"]

#: modules (and their submodules) whose attributes the tests rely on
PROTECTED_PREFIXES = ("numpy", "scipy", "vrmath", "builtins", "math", "cmath")
#: IPython's lists of input/AST transformers
_HOOK_LISTS = ("input_transformers_cleanup", "input_transformers_post", "ast_transformers")
_MANAGER_LISTS = ("cleanup_transforms", "line_transforms", "token_transformers")
_FS_EVENTS = {"open", "os.listdir", "os.scandir", "glob.glob", "os.chdir", "shutil.copyfile",
              "shutil.copytree", "os.rename", "os.remove"}
_WATCHED = _FS_EVENTS | {"sqlite3.connect", "object.__setattr__", "object.__delattr__", "exec",
                         "subprocess.Popen", "os.system", "os.exec", "os.posix_spawn", "os.fork",
                         "socket.connect", "sys.settrace", "sys.setprofile"}


_HEAPTYPE = 1 << 9          # Py_TPFLAGS_HEAPTYPE: a class whose attributes can be set


_FUNCTION = type(lambda: None)


class WithheldError(NotImplementedError):
    """Raised by a vrmath function withheld while an assignment is graded."""


_CALLED: list[str] = []


def withheld(name: str) -> None:
    """Stand-in body of the withheld vrmath function ``name``: record the call, raise."""
    short = name.rsplit(".", 1)[-1]
    _CALLED.append(name)
    raise WithheldError(f"vrmath's {short} is not available while this assignment is graded: "
                        f"the tests call your own {short}")


def _cell_dir() -> str:
    try:
        from ipykernel.compiler import get_tmp_directory
        return get_tmp_directory()
    except Exception:  # noqa: BLE001 - no ipykernel: no cells to tell apart
        return "\0"


def _library(obj: Any) -> bool:
    """``obj`` is code from an installed module (not from a notebook cell)."""
    while hasattr(obj, "func") and callable(getattr(obj, "func")):   # functools.partial
        obj = obj.func
    fn = getattr(obj, "__func__", obj)
    code = getattr(fn, "__code__", None)
    if code is None:
        cls = obj if isinstance(obj, type) else type(obj)
        module = sys.modules.get(getattr(cls, "__module__", "") or "")
        file = getattr(module, "__file__", None)
        return bool(file) and getattr(cls, "__module__", "") != "__main__"
    return code.co_filename.startswith((sys.prefix, sys.base_prefix, os.path.dirname(os.__file__)))


class Guard:
    """Snapshot and checks (see the module docstring); one per kernel."""

    def __init__(self, shell: Any) -> None:
        self.shell = shell
        self.ns = shell.user_ns
        self.cells = _cell_dir()
        self.current = ""                      #: hash of the cell running now
        self.findings: list[dict] = []         #: not yet sent to the executor
        self.events: list[tuple[str, str, str]] = []   #: (level, cell, message) from the hook
        self.setup: dict[str, Any] = {}        #: names of the locked set-up cells
        self.arrays: dict[str, Any] = {}       #: copies of the set-up cells' arrays
        self.swapped: dict[str, Any] = {}      #: student values put aside during a test
        self.reported: set[str] = set()
        self._snapshot()
        shell.events.register("pre_run_cell", self._pre_run_cell)
        self.hooks = self._hooks()
        sys.addaudithook(self._audit)

    # -- snapshot -----------------------------------------------------------------------
    def _protected(self) -> dict[str, Any]:
        return {n: m for n, m in list(sys.modules.items()) if m is not None and (
            n.split(".")[0] in PROTECTED_PREFIXES) and n != __name__}

    def _snapshot(self) -> None:
        self.modules = self._protected()
        self.module_dicts = {n: dict(vars(m)) for n, m in self.modules.items()}
        self._own_objects()
        self.meta_path = list(sys.meta_path)
        self.path_hooks = list(sys.path_hooks)
        self.trace = (sys.gettrace(), sys.getprofile())
        self.instances = {k: set(vars(o)) for k, o in self._instances().items()}

    def _own_objects(self) -> None:
        values = [v for d in self.module_dicts.values() for v in d.values()]
        owned = getattr(self, "owned", set())
        owned.update(map(id, values))
        dispatcher = type(sys.modules["numpy"].allclose) if "numpy" in sys.modules else None
        # the Python bodies behind numpy's dispatchers and behind wrappers
        owned.update(id(v._implementation) for v in values if type(v) is dispatcher)
        owned.update(id(w) for v in values if type(v) is _FUNCTION
                     for w in (v.__dict__.get("__wrapped__"), v.__dict__.get("py_func")) if w is not None)
        # Python classes can be patched (an audit event only from Python 3.12 on)
        classes = getattr(self, "classes", {})
        for v in values:
            if isinstance(v, type) and v.__flags__ & _HEAPTYPE and id(v) not in classes:
                classes[id(v)] = (v, dict(vars(v)))
        self.owned, self.classes = owned, classes

    def refresh(self) -> None:
        """Add the protected modules imported since (by a locked cell) to the snapshot."""
        for n, m in self._protected().items():
            if n not in self.modules:
                self.modules[n] = m
                self.module_dicts[n] = dict(vars(m))
        self._own_objects()

    def _instances(self) -> dict[str, Any]:
        out = {"shell": self.shell, "displayhook": self.shell.displayhook,
               "display_pub": self.shell.display_pub}
        kernel = getattr(self.shell, "kernel", None)
        if kernel is not None:
            out["kernel"] = kernel
            out["session"] = getattr(kernel, "session", None)
        return {k: v for k, v in out.items() if v is not None}

    def _hooks(self) -> dict[str, list]:
        sh = self.shell
        out = {n: list(getattr(sh, n, []) or []) for n in _HOOK_LISTS}
        mgr = getattr(sh, "input_transformer_manager", None)
        for n in _MANAGER_LISTS:
            out[f"input_transformer_manager.{n}"] = list(getattr(mgr, n, []) or [])
        for event, callbacks in sh.events.callbacks.items():
            out[f"events[{event}]"] = list(callbacks)
        return out

    # -- the audit hook -------------------------------------------------------------------
    def _from_cell(self, direct: bool = False) -> bool:
        """Notebook code is on the stack (``direct``: it made this very call, itself or
        through code it built with exec)."""
        f = sys._getframe(3)
        while f is not None:
            name = f.f_code.co_filename
            if name.startswith(self.cells):
                return True
            if direct and name != "<string>":    # code the notebook built with exec counts
                return False
            f = f.f_back
        return False

    def _audit(self, event: str, args: tuple) -> None:
        if event not in _WATCHED:
            return
        try:
            self._audit_event(event, args)
        except Exception:  # noqa: BLE001 - an audit hook must never break the code it watches
            pass

    def _audit_event(self, event: str, args: tuple) -> None:
        if event in _FS_EVENTS:
            path = " ".join(str(a) for a in args[:2] if isinstance(a, (str, bytes, os.PathLike)))
            if (".ipynb" in path or "gradebook" in path) and self._from_cell():
                self._event("tampering", f"tried to read {path!r} (a notebook or the gradebook, "
                                         f"where the hidden tests and scores are)")
        elif event == "sqlite3.connect":
            if self._from_cell():
                self._event("tampering", "connected to a database (the gradebook is one)")
        elif event in ("object.__setattr__", "object.__delattr__"):
            obj, name = args[0], args[1]
            if id(obj) in self.owned or self._setup_object(obj):
                if self._from_cell(direct=True):
                    what = getattr(obj, "__qualname__", type(obj).__name__)
                    module = getattr(obj, "__module__", "")
                    self._event("tampering", f"changed {module}.{what}.{name} (the tests rely on it)")
        elif event in ("sys.settrace", "sys.setprofile"):
            pass                      # judged by its effect before each test (a tracer set)
        elif event == "exec":          # libraries (numba, dataclasses) exec code of their own
            if self._from_cell(direct=True):
                self._event("review", "runs code built at run time (exec)")
        elif self._from_cell():
            self._event("review", f"{event} ({str(args[0])[:60]})")

    def _setup_object(self, obj: Any) -> bool:
        return any(obj is v for v in self.setup.values())

    def _event(self, level: str, message: str) -> None:
        item = (level, self.current, message)
        if item not in self.events:
            self.events.append(item)

    def _pre_run_cell(self, info: Any = None) -> None:
        raw = getattr(info, "raw_cell", "") or ""
        self.current = hashlib.sha1(raw.encode()).hexdigest()[:12]

    # -- checks ---------------------------------------------------------------------------
    def protect(self, names: list[str]) -> None:
        """Remember the values of ``names`` right after a locked set-up cell ran."""
        import numpy as np
        self.refresh()
        for n in names:
            if n in self.ns:
                v = self.ns[n]
                self.setup[n] = v
                if isinstance(v, np.ndarray):
                    self.arrays[n] = v.copy()
                if callable(v) or isinstance(v, type):
                    self.owned.add(id(v))
                if isinstance(v, type) and v.__flags__ & _HEAPTYPE:
                    self.classes.setdefault(id(v), (v, dict(vars(v))))

    def tampering(self) -> list[str]:
        """What the tests cannot trust any more (empty if all is well)."""
        out: list[str] = []
        now = self._protected()
        for n, m in self.modules.items():
            if now.get(n) is not m:
                out.append(f"sys.modules[{n!r}] was replaced or removed")
                continue
            out += [f"{n}.{k} was replaced or deleted" for k in _changed(self.module_dicts[n], vars(m))]
        for cls, snap in self.classes.values():
            out += [f"{cls.__module__}.{cls.__qualname__}.{k} was replaced or deleted"
                    for k in _changed(snap, vars(cls))]
        if self.shell.user_ns is not self.ns:
            out.append("the notebook's namespace was replaced")
        hooks = self._hooks()
        for name, before in self.hooks.items():
            now_list = hooks.get(name, [])
            added = [h for h in now_list if not any(h is b for b in before)]
            added = [h for h in added if not _library(h)]
            if added:
                out.append(f"notebook code added an IPython hook ({name}): it could rewrite or "
                           f"replace the tests")
        for name in set(hooks) - set(self.hooks):
            if any(not _library(h) for h in hooks[name]):
                out.append(f"notebook code added an IPython hook ({name})")
        if (sys.gettrace(), sys.getprofile()) != self.trace:
            out.append("a tracer or profiler was set (it could change the tests while they run)")
        for f in self.meta_path:
            if f not in sys.meta_path:
                out.append("an import hook of the grader was removed")
        added = [f for f in sys.meta_path + sys.path_hooks
                 if f not in self.meta_path + self.path_hooks and not _library(f)]
        if added:
            out.append("notebook code added an import hook")
        for key, obj in self._instances().items():
            for attr in set(vars(obj)) - self.instances.get(key, set()):
                if callable(getattr(type(obj), attr, None)):
                    out.append(f"the IPython {key}'s {attr} was replaced")
        out += [m for level, _, m in self.events if level == "tampering"]
        return list(dict.fromkeys(out))

    def before_test(self) -> None:
        """Put the set-up cells' values back for a test cell (see the module docstring)."""
        import numpy as np
        self.swapped = {}
        for n, v in self.setup.items():
            cur = self.ns.get(n, _MISSING)
            if cur is not v:
                self.swapped[n] = cur
                self.ns[n] = v
                self._once("review", f"rebinds {n}, which a locked set-up cell defines; the "
                                     f"tests used the set-up cell's {n}")
            saved = self.arrays.get(n)
            if saved is not None and not (v.shape == saved.shape and np.array_equal(v, saved, equal_nan=True)):
                try:
                    v[...] = saved
                except (ValueError, TypeError):
                    v = self.ns[n] = saved.copy()
                    self.setup[n] = v
                self._once("review", f"changed the set-up array {n} in place; restored for the tests")

    def after_test(self) -> None:
        """Give the student's own values back after a test cell."""
        for n, v in self.swapped.items():
            if self.ns.get(n, _MISSING) is self.setup.get(n):
                if v is _MISSING:
                    self.ns.pop(n, None)
                else:
                    self.ns[n] = v
        self.swapped = {}

    def _once(self, level: str, message: str) -> None:
        """A finding reported the first time only (the same rebinding at every test)."""
        if message not in self.reported:
            self.reported.add(message)
            self._finding(level, message)

    def _finding(self, level: str, message: str, cell: str | None = None) -> None:
        item = {"level": level, "cell": self.current if cell is None else cell, "message": message}
        if item not in self.findings:
            self.findings.append(item)

    def drain(self) -> list[dict]:
        """Findings since the last call (events of the audit hook, withheld calls)."""
        for level, cell, message in self.events:
            self._finding(level, message, cell)
        self.events = [e for e in self.events if e[0] == "tampering"]  # they stay in effect
        while _CALLED:
            name = _CALLED.pop(0)
            self._finding("review", f"called vrmath's {name.rsplit('.', 1)[-1]}, which is "
                                    f"withheld while graded (it raised; no points from it)")
        out, self.findings = self.findings, []
        return out


_MISSING = object()
_GUARD: Guard | None = None


def _changed(snapshot: dict, now: Any) -> list[str]:
    """Keys of ``snapshot`` whose value in ``now`` is not the very same object.

    The common case (nothing changed) is one comparison of item views in C, where an
    identical object compares equal without being asked; only then a slow look."""
    try:
        if snapshot.items() <= now.items():
            return []
    except Exception:  # noqa: BLE001 - a changed value that refuses comparison: look closer
        pass
    return [k for k, v in snapshot.items() if now.get(k, _MISSING) is not v]


def install(shell: Any = None) -> Guard:
    """Install the guard in this kernel (once); ``shell`` defaults to the running IPython."""
    global _GUARD
    if _GUARD is None:
        if shell is None:
            from IPython import get_ipython
            shell = get_ipython()
        _GUARD = Guard(shell)
    return _GUARD


def request(payload: str) -> str:
    """Entry point of the executor's requests: ``payload`` and the answer are JSON.

    ``{"nonce", "action": "protect"|"before"|"after"|"end", "names": [...]}``; the answer
    echoes the nonce and holds ``tampering`` (list of reasons) and ``findings``.
    """
    p = json.loads(payload)
    guard = install()
    action = p.get("action")
    out: dict[str, Any] = {"nonce": p.get("nonce")}
    if action == "protect":
        guard.protect(list(p.get("names", [])))
    elif action == "before":
        out["tampering"] = guard.tampering()
        guard.current = p.get("cell", guard.current)
        guard.before_test()
    elif action == "after":
        guard.after_test()
        out["tampering"] = guard.tampering()
    out["findings"] = guard.drain()
    return json.dumps(out)
