"""The package as installed: version, typing marker, public names, cheap import, CI wiring."""
from __future__ import annotations

import inspect
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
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


# --- the light install: `pip install vrmath` is the mathematics, extras bring the rest ----

#: which extra a module needs (by package prefix); every other module is core
EXTRA_OF = {"vrmath.viz": "viz", "vrmath.grading": "grading", "vrmath.datasets": "data"}


def modules() -> list[str]:
    pkg = REPO / "vrmath"
    return sorted(".".join(("vrmath",) + p.relative_to(pkg).with_suffix("").parts).removesuffix(".__init__")
                  for p in pkg.rglob("*.py") if "__pycache__" not in p.parts)


def extra_of(module: str) -> str:
    return next((e for prefix, e in EXTRA_OF.items()
                 if module == prefix or module.startswith(prefix + ".")), "core")


def allowed_distributions(extra: str) -> set[str]:
    """The installed distributions that ``pip install vrmath[extra]`` pulls in (``core``:
    plain ``pip install vrmath``), from the installed metadata, transitively."""
    from importlib import metadata

    from packaging.requirements import Requirement
    from packaging.utils import canonicalize_name

    seen, todo = set(), [("vrmath", {"" if extra == "core" else extra})]
    while todo:
        name, extras = todo.pop()
        try:
            reqs = metadata.requires(name) or []
        except metadata.PackageNotFoundError:
            continue
        for r in map(Requirement, reqs):
            if r.marker and not any(r.marker.evaluate({"extra": e}) for e in extras | {""}):
                continue
            key = canonicalize_name(r.name)
            if key == "vrmath":
                todo.append(("vrmath", set(r.extras)))
            elif key not in seen:
                seen.add(key)
                todo.append((r.name, set(r.extras)))
    return seen


def only_extra_site(extra: str, dest: Path) -> Path:
    """A folder of links to exactly the installed distributions of ``allowed_distributions(
    extra)`` (their packages, modules and metadata): on ``sys.path`` alone, an interpreter
    sees what ``pip install vrmath[extra]`` would have installed, and nothing else."""
    from importlib import metadata

    from packaging.utils import canonicalize_name

    allowed = allowed_distributions(extra)
    dest.mkdir(parents=True)
    for dist in metadata.distributions():
        if canonicalize_name(dist.metadata["Name"]) not in allowed:
            continue
        for top in {f.parts[0] for f in dist.files or [] if f.parts[0] != ".."}:
            src = Path(dist.locate_file(top))
            if src.exists() and not src.suffix == ".pth" and not (dest / top).exists():
                (dest / top).symlink_to(src)
    return dest


def import_in(site: Path, mods: list[str]) -> subprocess.CompletedProcess:
    """Import ``mods`` in an isolated interpreter (no site-packages) whose path is the
    standard library, ``site`` and this repository's vrmath."""
    code = ("import sys; sys.path[:0] = [sys.argv[1], sys.argv[2]]\n"
            "for m in sys.argv[3:]: __import__(m)\n"
            "print('imported', len(sys.argv) - 3)")
    return subprocess.run([sys.executable, "-I", "-S", "-c", code, str(site), str(REPO), *mods],
                          capture_output=True, text=True, cwd="/", timeout=300)


def test_every_module_imports_with_only_its_extra(tmp_path):
    """Each module imports where only the core and that module's extra (pyproject.toml)
    are installed: a module importing something its extra does not declare fails here."""
    by_extra: dict[str, list[str]] = {}
    for m in modules():
        by_extra.setdefault(extra_of(m), []).append(m)
    assert set(by_extra) == {"core", "viz", "grading", "data"}, by_extra
    for extra, mods in by_extra.items():
        allowed = allowed_distributions(extra)
        assert "numpy" in allowed and ("vtk" in allowed) == (extra == "viz"), (extra, allowed)
        out = import_in(only_extra_site(extra, tmp_path / extra), mods)
        assert out.returncode == 0, f"[{extra}] {out.stderr[-1500:]}"
        assert out.stdout.split() == ["imported", str(len(mods))]


def test_a_scene_renders_with_only_the_viz_extra(tmp_path):
    """The scenes import pyvista and ipywidgets on first use (import vrmath stays cheap):
    drawing one shows that those lazy imports are declared by `viz` too."""
    site = only_extra_site("viz", tmp_path / "viz")
    code = ("import sys; sys.path[:0] = [sys.argv[1], sys.argv[2]]\n"
            "from vrmath import viz\n"
            "img = viz.EulerScene(seq='YXZ').show('static')\n"
            "print(type(img).__name__, len(img.data))")
    out = subprocess.run([sys.executable, "-I", "-S", "-c", code, str(site), str(REPO)],
                         capture_output=True, text=True, cwd="/", timeout=300,
                         env=dict(os.environ, VTK_DEFAULT_OPENGL_WINDOW="vtkOSOpenGLRenderWindow"))
    assert out.returncode == 0, out.stderr[-2000:]
    kind, size = out.stdout.split()
    assert kind == "Image" and int(size) > 1000, out.stdout


def test_an_undeclared_import_fails_there(tmp_path):
    """The check above can fail: where only the core is installed, pyvista, h5py and
    nbgrader cannot be imported."""
    site = only_extra_site("core", tmp_path / "core")
    for module in ("pyvista", "vtk", "ipywidgets", "h5py", "pooch", "nbgrader", "nbformat"):
        out = import_in(site, [module])
        assert out.returncode != 0 and "ModuleNotFoundError" in out.stderr, (module, out.stderr[-500:])


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_plain_install_is_the_mathematics(tmp_path):
    """`pip install vrmath` into a fresh virtual environment (at the tested versions):
    numpy, scipy and numba, no scene, notebook or grading stack; every core module imports."""
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    py = str(venv / "bin" / "python")
    src = tmp_path / "src"       # a copy, so the build leaves no build/ in the repository
    shutil.copytree(REPO, src, ignore=shutil.ignore_patterns(
        ".git", ".venv", "work", "grading", "dist", "build", "*.egg-info", "__pycache__",
        ".hypothesis", "solutions", "lectures", "exercises", "tests", "benchmarks", "slides"))
    out = subprocess.run([py, "-m", "pip", "install", "-q", "-c", str(REPO / "constraints.txt"),
                          str(src)], capture_output=True, text=True, timeout=540)
    assert out.returncode == 0, out.stderr[-3000:]
    listed = subprocess.run([py, "-m", "pip", "list", "--format=json"], capture_output=True,
                            text=True, check=True)
    names = {d["name"].lower() for d in json.loads(listed.stdout)}
    assert {"numpy", "scipy", "numba", "vrmath"} <= names, names
    assert not names & {"vtk", "pyvista", "ipywidgets", "jupyterlab", "nbgrader", "h5py",
                        "pooch", "matplotlib", "ipykernel"}, names
    core = [m for m in modules() if extra_of(m) == "core"]
    out = subprocess.run([py, "-c", "import sys\nfor m in sys.argv[1:]: __import__(m)\n"
                          "import vrmath; print(vrmath.slerp([1, 0, 0, 0], [0, 0, 1, 0], 0.5))", *core],
                         capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split()[0].strip("[") == "0.70710678"


def test_bootstrap_waits_for_the_dpkg_lock(tmp_path):
    """While another process holds a dpkg lock (here a lock file of the test's own, held as
    apt holds it, with fcntl), bootstrap's wait says so and returns once it is released."""
    import fcntl
    import threading
    import time

    lock = tmp_path / "lock-frontend"
    held = open(lock, "a")
    fcntl.lockf(held, fcntl.LOCK_EX)
    release_after = 3.0
    threading.Timer(release_after, held.close).start()     # closing releases the lock
    t0 = time.monotonic()
    out = subprocess.run(["bash", "-c", "source tools/dpkg_wait.sh && wait_for_dpkg && echo free"],
                         cwd=REPO, capture_output=True, text=True, timeout=60,
                         env=dict(os.environ, DPKG_LOCKS=f"{lock} {tmp_path / 'absent'}",
                                  DPKG_WAIT_STEP="1"))
    waited = time.monotonic() - t0
    assert out.returncode == 0, out.stderr
    assert "holds the dpkg lock; waiting" in out.stdout and out.stdout.strip().endswith("free")
    assert waited >= release_after - 0.5, waited
