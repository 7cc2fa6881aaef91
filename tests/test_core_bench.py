"""The rotation-core benchmark runs (a smoke run, so it cannot rot); its timings are not
checked here, because timings are not tests (``make bench`` prints them)."""
from __future__ import annotations

import subprocess
import sys

from conftest import REPO


def test_bench_core_quick_runs():
    out = subprocess.run([sys.executable, str(REPO / "benchmarks" / "bench_core.py"), "--quick"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    for label in ("multiply", "rotate vectors", "slerp", "Euler ZXY -> quat", "quat -> matrix",
                  "scipy/vm", "npq/vm", "import vrmath"):
        assert label in out.stdout
