"""The skinning benchmark runs (a smoke run, so it cannot rot), and the public functions of
the skinning/morphing modules carry the documentation the lectures teach from.  Timings
are not tests: ``make bench`` prints them."""
from __future__ import annotations

import inspect
import os
import subprocess
import sys

import pytest

from conftest import REPO, data_root

import vrmath.dualquat
import vrmath.io
import vrmath.meshes
import vrmath.morphing
import vrmath.skinning


def test_bench_skinning_quick_runs(shared_data):
    env = dict(os.environ, VRMATH_DATA=str(data_root()))
    out = subprocess.run([sys.executable, str(REPO / "benchmarks" / "bench_skinning.py"), "--quick"],
                         capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr
    for label in ("libigl LBS", "LBS sparse", "LBS dense", "DQS", "igl/best", "blend shapes",
                  "absolute targets", "sparse deltas"):
        assert label in out.stdout


@pytest.mark.parametrize("module", [vrmath.dualquat, vrmath.skinning, vrmath.morphing,
                                    vrmath.meshes, vrmath.io])
def test_public_functions_are_documented_with_examples(module):
    for name in module.__all__:
        obj = getattr(module, name)
        if not inspect.isfunction(obj):
            continue
        doc = inspect.getdoc(obj) or ""
        assert "Examples" in doc and ">>>" in doc, f"{module.__name__}.{name}"
        assert "Returns" in doc or "Yields" in doc, f"{module.__name__}.{name}"
