"""Entry point of the sandboxed grading kernel (run inside bubblewrap).

Sets resource limits before any student code runs (a huge allocation then fails with a
``MemoryError`` in its own cell instead of taking the machine down), seeds numba's cache
from a read-only warm copy so no cell compiles or warns, and starts ipykernel.
"""
from __future__ import annotations

import os
import resource
import shutil
import sys


def _limit(which: int, value: int) -> None:
    soft, hard = resource.getrlimit(which)
    value = value if hard == resource.RLIM_INFINITY else min(value, hard)
    resource.setrlimit(which, (value, value))


def main() -> None:
    mem = int(os.environ.pop("VRMATH_SANDBOX_MEMORY", str(3 * 2**30)))
    _limit(resource.RLIMIT_AS, mem)
    _limit(resource.RLIMIT_FSIZE, 64 * 2**20)
    _limit(resource.RLIMIT_CORE, 0)
    warm = os.environ.pop("VRMATH_NUMBA_WARM", "")
    cache = os.environ.get("NUMBA_CACHE_DIR", "")
    if warm and cache and os.path.isdir(warm):
        shutil.copytree(warm, cache, dirs_exist_ok=True)
    from ipykernel.kernelapp import launch_new_instance
    sys.argv[0] = "ipykernel_launcher"
    launch_new_instance()


if __name__ == "__main__":
    main()
