"""The package as installed: version, typing marker, public names, cheap import, CI wiring."""
from __future__ import annotations

import inspect
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
from numpy.testing import assert_allclose

import vrmath

REPO = Path(__file__).resolve().parents[1]

CONTRACT = """quat_multiply quat_conjugate quat_inverse quat_norm quat_normalize quat_identity
quat_from_axis_angle quat_to_axis_angle quat_rotate quat_to_matrix quat_from_matrix quat_exp
quat_log euler_to_quat quat_to_euler euler_to_matrix matrix_to_euler GimbalLockWarning
gimbal_lock_margin slerp nlerp quat_angle_between to_scipy from_scipy translation scaling
rotation_matrix_4x4 view_matrix look_at perspective orthographic""".split()


def test_version_and_typing_marker():
    assert re.fullmatch(r"\d+\.\d+\.\d+([.-]?\w+)?", vrmath.__version__)
    assert (Path(vrmath.__file__).parent / "py.typed").is_file()


def test_public_contract_is_importable_from_the_top_level():
    missing = [n for n in CONTRACT if not hasattr(vrmath, n)]
    assert not missing, missing
    assert set(CONTRACT) <= set(vrmath.__all__)


def test_public_functions_have_type_hints_and_numpydoc():
    for name in CONTRACT:
        obj = getattr(vrmath, name)
        if inspect.isclass(obj):
            continue
        sig = inspect.signature(obj)
        assert sig.return_annotation is not inspect.Signature.empty, name
        assert all(p.annotation is not inspect.Parameter.empty for p in sig.parameters.values()), name
        doc = inspect.getdoc(obj) or ""
        assert "Returns" in doc and "Examples" in doc and ">>>" in doc, name


def test_import_is_cheap():
    # numba, scipy and pyvista are loaded on first use, not at import: import stays fast.
    code = ("import sys, vrmath; heavy = [m for m in ('numba', 'scipy', 'pyvista', 'vtk') "
            "if m in sys.modules]; print(','.join(heavy))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_done_when_example():
    out = subprocess.run(
        [sys.executable, "-c",
         "import vrmath; print(vrmath.slerp([1,0,0,0],[0,0,1,0],0.5))"],
        capture_output=True, text=True, check=True)
    q = np.array(out.stdout.strip().strip("[]").split(), float)
    # the 90-degree rotation about Y: it takes x to -z
    assert_allclose(vrmath.quat_rotate(q, [1, 0, 0]), [0, 0, -1], atol=1e-8)
    assert_allclose(vrmath.quat_to_axis_angle(q)[1], np.pi / 2, atol=1e-8)


def test_ci_runs_the_readme_test_command():
    readme = (REPO / "README.md").read_text()
    blocks = re.findall(r"```bash\n(.*?)```", readme, re.S)
    commands = [ln.split("#")[0].strip() for b in blocks for ln in b.splitlines()]
    assert "make test" in commands and "make lab" in commands
    ci = (REPO / ".ci" / "run").read_text()
    assert re.search(r"^make test$", ci, re.M)


def test_layout():
    for d in ["vrmath", "lectures", "exercises", "solutions", "tests", "benchmarks", ".ci"]:
        assert (REPO / d).is_dir(), d
    for f in ["pyproject.toml", "README.md", "DEVELOPERS.md", "Makefile"]:
        assert (REPO / f).is_file(), f
