"""The fusion benchmark runs (a smoke run, so it cannot rot); its numbers are not checked
here, because timings are not tests (``make bench`` prints them)."""
from __future__ import annotations

import os
import subprocess
import sys

from conftest import REPO, data_root


def test_bench_fusion_quick_runs(shared_data):
    env = dict(os.environ, VRMATH_DATA=str(data_root()))
    out = subprocess.run([sys.executable, str(REPO / "benchmarks" / "bench_fusion.py"), "--quick"],
                         capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr
    for label in ("vrmath complementary", "vrmath robust", "vqf VQF 6D", "imufusion",
                  "ahrs Madgwick", "speed / vqf", "incl. RMSE (deg)"):
        assert label in out.stdout
