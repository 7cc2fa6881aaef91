"""Entry point of the sandboxed grading kernel (run inside bubblewrap).

Sets resource limits before any student code runs (a huge allocation then fails with a
``MemoryError`` in its own cell instead of taking the machine down), seeds numba's cache
from a read-only warm copy so no cell compiles or warns, and starts ipykernel.

Modules named in ``VRMATH_SANDBOX_PRELOAD`` (comma separated: those the release's locked
set-up cell imports, such as numpy, scipy and the withheld vrmath) are imported after the
kernel is initialised and before it answers its first request.  A kernel started ahead of
need (:class:`vrmath.grading.sandbox.KernelPool`) thus pays for them while the previous
notebook is graded.  Only ``sys.modules`` changes: the notebook's namespace stays empty
and its own import statements still run.

Then the runtime audit's guard (:mod:`vrmath.grading.integrity`) takes its snapshot,
and an import hook refuses the modules named in ``VRMATH_SANDBOX_HIDDEN``.

A kernel forked by a zygote (:mod:`vrmath.grading.zygote`) runs the same steps
(:func:`limits`, :func:`seed_numba_cache`, :func:`hide`, :func:`boot`), the imports
already done in the zygote.
"""
from __future__ import annotations

import importlib
import os
import resource
import shutil
import sys
from typing import Any


def _limit(which: int, value: int) -> None:
    soft, hard = resource.getrlimit(which)
    value = value if hard == resource.RLIM_INFINITY else min(value, hard)
    resource.setrlimit(which, (value, value))


def preload(names: str) -> list[str]:
    """Import the comma-separated modules ``names``; return those that failed (a module
    that cannot be imported here fails again, visibly, in the notebook's own cell)."""
    failed = []
    for name in filter(None, (n.strip() for n in names.split(","))):
        try:
            importlib.import_module(name)
        except Exception:  # noqa: BLE001 - any failure is the notebook's to report
            failed.append(name)
    return failed


class _Hidden:
    """An import hook refusing the modules an assignment's text rules out."""

    def __init__(self, names: list[str]) -> None:
        self.names = names

    def find_spec(self, name: str, path: object = None, target: object = None) -> None:
        if any(name == n or name.startswith(n + ".") for n in self.names):
            raise ModuleNotFoundError(f"{name} is not available while this assignment is graded",
                                      name=name)
        return None


def limits(memory: int) -> None:
    """The resource limits of a grading kernel: address space ``memory`` bytes, files of
    64 MiB, no core dumps."""
    _limit(resource.RLIMIT_AS, memory)
    _limit(resource.RLIMIT_FSIZE, 64 * 2**20)
    _limit(resource.RLIMIT_CORE, 0)


def seed_numba_cache(warm: str) -> None:
    """Copy the read-only warm numba cache ``warm`` into the kernel's own cache folder."""
    cache = os.environ.get("NUMBA_CACHE_DIR", "")
    if warm and cache and os.path.isdir(warm):
        shutil.copytree(warm, cache, dirs_exist_ok=True)


def hide(names: str) -> None:
    """Refuse to import the comma-separated modules ``names`` from now on."""
    hidden = [n for n in names.split(",") if n]
    if hidden:
        sys.meta_path.insert(0, _Hidden(hidden))


def boot(modules: str) -> None:
    """Initialise ipykernel (arguments in ``sys.argv``), import the comma-separated
    ``modules``, install the runtime audit's guard and serve until shut down."""
    from ipykernel.kernelapp import IPKernelApp
    sys.argv[0] = "ipykernel_launcher"
    app = IPKernelApp.instance()
    app.initialize()
    # after initialize, so that imports see the kernel's environment (matplotlib's
    # inline backend, for one) exactly as the notebook's own imports would
    preload(modules)
    # the runtime audit's snapshot: after the preloads, before any cell of the notebook
    from vrmath.grading.integrity import install
    install(app.shell)
    app.start()


def settings() -> dict[str, Any]:
    """What the sandbox tells its kernel in the environment, taken out of it (the
    notebook does not see it): ``memory`` limit, ``warm`` numba cache, ``preload`` and
    ``hidden`` modules (comma separated)."""
    return {"memory": int(os.environ.pop("VRMATH_SANDBOX_MEMORY", str(3 * 2**30))),
            "warm": os.environ.pop("VRMATH_NUMBA_WARM", ""),
            "preload": os.environ.pop("VRMATH_SANDBOX_PRELOAD", ""),
            "hidden": os.environ.pop("VRMATH_SANDBOX_HIDDEN", "")}


def main() -> None:
    given = settings()
    limits(given["memory"])
    seed_numba_cache(given["warm"])
    hide(given["hidden"])
    boot(given["preload"])


if __name__ == "__main__":
    main()
