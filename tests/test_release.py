"""The student release (`make release`): what a student gets runs, and hides nothing it must.

One release is written by the Makefile's target and unpacked in a fresh folder; the slow
test sets it up with the command its own README gives (a new virtual environment, the
student image's ``binder/postBuild``), runs a lecture and validates an exercise there.
The same files are read by repo2docker, which prints the image's Dockerfile.
"""
from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import socket
import subprocess
import sys
import tarfile
import time
import urllib.request
from pathlib import Path

import nbformat
import pytest

REPO = Path(__file__).resolve().parents[1]
SOLUTIONS = REPO / "solutions"
WINDOW = 3          # consecutive significant lines make a fingerprint ...
MIN_CHARS = 30      # ... if one of them is this long (short ones are idioms: "else:")


def significant_lines(text: str) -> list[str]:
    """Stripped lines that carry code: no blank lines, no comment-only lines."""
    return [ln.strip() for ln in text.splitlines()
            if ln.strip() and not ln.strip().startswith("#")]


def fingerprints(kind: str) -> dict[str, str]:
    """Every window of ``WINDOW`` significant lines inside nbgrader's ``### BEGIN kind``
    blocks of the instructor's notebooks, mapped to the notebook it comes from."""
    out = {}
    block = re.compile(rf"### BEGIN {kind}\n(.*?)### END {kind}", re.S)
    for path in sorted(SOLUTIONS.glob("*/*.ipynb")):
        nb = nbformat.read(path, as_version=4)
        for cell in nb.cells:
            for m in block.finditer(cell.source):
                lines = significant_lines(m.group(1))
                for i in range(max(1, len(lines) - WINDOW + 1)):
                    win = "\n".join(lines[i:i + WINDOW])
                    if max(map(len, lines[i:i + WINDOW])) >= MIN_CHARS:
                        out[win] = path.parent.name
    return out


def release_text(root: Path) -> dict[str, str]:
    """Every file of a release as significant lines (a notebook: its cells' sources)."""
    out = {}
    for p in sorted(root.rglob("*")):
        if not p.is_file() or ".venv" in p.relative_to(root).parts:
            continue
        text = p.read_bytes().decode("utf-8", "replace")
        if p.suffix == ".ipynb":
            text = "\n".join(c.source for c in nbformat.reads(text, as_version=4).cells)
        out[p.relative_to(root).as_posix()] = "\n".join(significant_lines(text))
    return out


def leaks(root: Path) -> list[str]:
    """Instructor material found in the release at ``root``."""
    found = []
    for rel in sorted(p.relative_to(root).as_posix() for p in root.rglob("*")):
        top = rel.split("/")[0]
        if top in {"solutions", "grading", "tests", "nbgrader_config.py"} or \
                rel.endswith((".db", ".sqlite")):
            found.append(f"{rel}: instructor file")
    texts = release_text(root)
    for kind in ("HIDDEN TESTS", "SOLUTION"):
        for win, assignment in fingerprints(kind).items():
            for rel, text in texts.items():
                if win in text:
                    found.append(f"{rel}: {kind.lower()} of {assignment}: {win.splitlines()[0]!r}")
    for rel, text in texts.items():
        if rel.endswith(".ipynb") and re.search(r"### (BEGIN|END) (SOLUTION|HIDDEN TESTS)", text):
            found.append(f"{rel}: nbgrader marker")
    return found


@pytest.fixture(scope="module")
def release(tmp_path_factory) -> Path:
    """`make release` into a temporary folder, unpacked from its archive in a fresh one."""
    out = tmp_path_factory.mktemp("made") / "vrmath-course"
    subprocess.run(["make", "-s", "release", f"RELEASE={out}"], cwd=REPO, check=True,
                   capture_output=True, text=True)
    fresh = tmp_path_factory.mktemp("fresh")
    with tarfile.open(out.with_name("vrmath-course.tar.gz")) as tar:
        tar.extractall(fresh, filter="data")
    return fresh / "vrmath-course"


def test_release_holds_the_student_course_and_no_instructor_material(release):
    top = sorted(p.name for p in release.iterdir())
    assert top == ["README.md", "binder", "constraints.txt", "exercises", "lectures",
                   "pyproject.toml", "vrmath"], top
    names = {p.parent.name for p in SOLUTIONS.glob("*/*.ipynb")
             if (REPO / "exercises" / p.parent.name).is_dir()}
    assert {p.name for p in (release / "exercises").iterdir()} == names
    assert sorted(p.name for p in (release / "lectures").iterdir()) == \
        sorted(p.name for p in (REPO / "lectures").glob("*.ipynb"))
    assert (release / "vrmath" / "__init__.py").is_file()
    assert not list(release.rglob("__pycache__"))
    assert leaks(release) == []
    # the README students read is theirs: no make targets of this repository
    readme = (release / "README.md").read_text()
    assert "make " not in readme and "binder/postBuild" in readme


def test_the_leak_search_finds_planted_instructor_material(release, tmp_path):
    """The search above is not vacuous: a hidden test or a solution pasted anywhere
    (a notebook, a module, a text file) is found."""
    planted = tmp_path / "planted"
    shutil.copytree(release, planted)
    hidden = next(iter(fingerprints("HIDDEN TESTS")))
    solution = next(iter(fingerprints("SOLUTION")))
    (planted / "vrmath" / "extra.py").write_text("def f():\n    " + hidden.replace("\n", "\n    "))
    nb = nbformat.read(planted / "lectures" / "00_index.ipynb", as_version=4)
    nb.cells.append(nbformat.v4.new_code_cell(solution))
    nbformat.write(nb, planted / "lectures" / "00_index.ipynb")
    (planted / "solutions").mkdir()
    found = leaks(planted)
    assert any(f.startswith("vrmath/extra.py: hidden tests") for f in found), found
    assert any(f.startswith("lectures/00_index.ipynb: solution") for f in found), found
    assert "solutions: instructor file" in found


def test_repo2docker_builds_the_student_image_from_the_release(release):
    """repo2docker reads binder/: Python 3.11, the OSMesa libraries, postBuild, start; the
    build context is the release folder, which holds no instructor material (above)."""
    r2d = Path(sys.executable).with_name("jupyter-repo2docker")
    out = subprocess.run([str(r2d), "--no-build", "--debug", str(release)],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    dockerfile = out.stdout
    assert "python=3.11" in out.stderr + dockerfile, (out.stderr + dockerfile)[:3000]
    apt = (release / "binder" / "apt.txt").read_text().split()
    line = next(ln for ln in dockerfile.splitlines() if "libosmesa6" in ln)
    assert all(p in line for p in apt), line
    assert "./binder/postBuild" in dockerfile
    assert 'R2D_ENTRYPOINT="${REPO_DIR}/binder/start"' in dockerfile
    assert "solutions" not in dockerfile and "hidden" not in dockerfile.lower()
    # with binder/ present repo2docker installs nothing itself: postBuild does, with the pins
    post = (release / "binder" / "postBuild").read_text()
    assert '-c constraints.txt ".[course]"' in post


def readme_commands(readme: Path) -> list[str]:
    """The set-up commands of the student README (its first bash block)."""
    block = re.search(r"```bash\n(.*?)```", readme.read_text(), re.S).group(1)
    return [ln for ln in block.splitlines() if ln.strip()]


def tree_digest(root: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        if p.is_file():
            h.update(p.relative_to(root).as_posix().encode() + p.read_bytes())
    return h.hexdigest()


def type_answers(nb: nbformat.NotebookNode, assignment: str,
                 grade_ids: set[str] | None = None) -> nbformat.NotebookNode:
    """``nb`` (a student's copy of ``assignment``) with the instructor's answers typed into
    its answer cells ``grade_ids`` (matched by nbgrader's grade_id; all if None), as a
    student who got them right would have typed them.  Also used by tests/test_hub.py."""
    source = nbformat.read(SOLUTIONS / assignment / f"{assignment}.ipynb", as_version=4)
    answers = {c.metadata["nbgrader"]["grade_id"]: c.source for c in source.cells
               if c.metadata.get("nbgrader", {}).get("solution")}
    for cell in nb.cells:
        gid = cell.metadata.get("nbgrader", {}).get("grade_id")
        if gid in answers and (grade_ids is None or gid in grade_ids):
            cell.source = re.sub(r"^\s*### (BEGIN|END) SOLUTION\n", "", answers[gid], flags=re.M)
    return nb


def with_solutions(student_nb: Path, assignment: str) -> None:
    """Type every answer into the student's notebook file ``student_nb``."""
    nbformat.write(type_answers(nbformat.read(student_nb, as_version=4), assignment), student_nb)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
@pytest.mark.timeout(1500)     # about 4 min on a quiet machine: most of it is the install
def test_release_sets_up_from_its_readme_and_runs_a_lecture_and_an_exercise(release):
    """A fresh folder, the README's own commands: a new virtual environment built from the
    student image's files (binder/postBuild, as repo2docker would), then a lecture runs
    headless with a live scene, an exercise validates, JupyterLab starts without the news
    pop-up, and the released lectures/ and exercises/ are unchanged (work/ has the edits)."""
    cmds = readme_commands(release / "README.md")
    apt, setup, lab = cmds[0], cmds[1:-1], cmds[-1]
    # The system libraries: apt.txt lists them and they are here (bootstrap installed the
    # same packages; installing again would only wait for the dpkg lock).
    assert apt == "sudo apt-get install -y $(cat binder/apt.txt)"
    for pkg in (release / "binder" / "apt.txt").read_text().split():
        q = subprocess.run(["dpkg-query", "-W", "-f=${Status}", pkg], capture_output=True, text=True)
        assert "install ok installed" in q.stdout, pkg
    released = {d: tree_digest(release / d) for d in ("lectures", "exercises")}
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("VIRTUAL_ENV", "PYTHONPATH", "JUPYTER", "VTK_"))}
    env["PATH"] = os.pathsep.join(p for p in env["PATH"].split(os.pathsep)
                                  if not p.startswith(str(REPO)))
    t0 = time.perf_counter()
    script = "set -euo pipefail\n" + "\n".join(setup)
    out = subprocess.run(["bash", "-c", script], cwd=release, env=env,
                         capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    setup_s = time.perf_counter() - t0
    venv = release / ".venv"
    py = venv / "bin" / "python"
    env = dict(env, VIRTUAL_ENV=str(venv), PATH=f"{venv / 'bin'}{os.pathsep}{env['PATH']}")
    # vrmath comes from the release, not from the repository's editable install
    where = subprocess.run([str(py), "-c", "import vrmath; print(vrmath.__file__)"],
                           cwd="/", env=env, capture_output=True, text=True, check=True)
    assert where.stdout.startswith(str(venv)), where.stdout
    assert (release / "work" / "lectures" / "00_index.ipynb").is_file()
    assert (venv / "etc" / "jupyter" / "nbgrader_config.py").is_file()     # binder/jupyter/

    # a lecture with a live scene, in the release's environment, through binder/start;
    # a last cell reports what the kernel holds (what one student's lecture costs)
    lecture = release / "work" / "lectures" / "04_slerp.ipynb"
    nb = nbformat.read(lecture, as_version=4)
    nb.cells.append(nbformat.v4.new_code_cell(
        "import re\nrss = int(re.search(r'VmRSS:\\s+(\\d+)', open('/proc/self/status').read())[1])\n"
        "print('KERNEL_RSS_MB', rss // 1024)"))
    run = release / "work" / "run-04.ipynb"
    nbformat.write(nb, run)
    t1 = time.perf_counter()
    out = subprocess.run(
        ["bash", "binder/start", str(venv / "bin" / "jupyter"), "nbconvert", "--to", "notebook",
         "--execute", "--ExecutePreprocessor.timeout=300", "--ExecutePreprocessor.kernel_name=python3",
         "--output", run.name, str(run)],
        cwd=release, env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    lecture_s = time.perf_counter() - t1
    done = nbformat.read(run, as_version=4)
    outputs = [o for c in done.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    assert any("application/vnd.jupyter.widget-view+json" in o.get("data", {}) for o in outputs), \
        "the lecture showed no live scene"
    kernel_mb = int(re.search(r"KERNEL_RSS_MB (\d+)", "".join(
        o.get("text", "") for o in outputs if o.output_type == "stream"))[1])
    run.unlink()

    # an exercise validates: the blank copy fails its tests, the solved copy passes them
    nbgrader = str(venv / "bin" / "nbgrader")
    ex = release / "work" / "exercises" / "ps1_quaternions" / "ps1_quaternions.ipynb"
    blank = subprocess.run([nbgrader, "validate", str(ex)], cwd=release / "work", env=env,
                           capture_output=True, text=True, timeout=300)
    assert "VALIDATION FAILED" in blank.stdout, blank.stdout[-2000:] + blank.stderr[-2000:]
    with_solutions(ex, "ps1_quaternions")
    solved = subprocess.run([nbgrader, "validate", str(ex)], cwd=release / "work", env=env,
                            capture_output=True, text=True, timeout=300)
    assert "Success! Your notebook passes all the tests." in solved.stdout, \
        solved.stdout[-3000:] + solved.stderr[-2000:]

    # the README's last line starts JupyterLab in work/, with the course's settings
    port = free_port()
    lab_cmd = lab.split() + [f"--port={port}", "--no-browser", "--IdentityProvider.token=t0k"]
    if os.geteuid() == 0:
        lab_cmd.append("--allow-root")
    lab_log = open(release / "work" / ".lab.log", "w+")
    proc = subprocess.Popen(lab_cmd, cwd=release, env=env, stdout=lab_log,
                            stderr=subprocess.STDOUT, start_new_session=True)
    try:
        url = f"http://127.0.0.1:{port}"
        settings = None
        for _ in range(120):
            try:
                req = urllib.request.Request(
                    f"{url}/lab/api/settings/@jupyterlab/apputils-extension:notification",
                    headers={"Authorization": "token t0k"})
                settings = json.load(urllib.request.urlopen(req, timeout=5))
                break
            except OSError:
                if proc.poll() is not None:
                    break
                time.sleep(0.5)
        assert settings is not None, "JupyterLab did not start: " + (
            release / "work" / ".lab.log").read_text()[-3000:]
        # binder/overrides.json becomes the schema's defaults, which the user has not changed
        props = settings["schema"]["properties"]
        assert props["fetchNews"]["default"] == "false" and not props["checkForUpdates"]["default"]
        assert "fetchNews" not in settings["settings"]
        req = urllib.request.Request(f"{url}/api/contents/lectures",
                                     headers={"Authorization": "token t0k"})
        names = {c["name"] for c in json.load(urllib.request.urlopen(req, timeout=10))["content"]}
        assert "00_index.ipynb" in names      # the server's root is work/
        # binder/jupyter/: a student's JupyterLab has no formgrader tools
        req = urllib.request.Request(f"{url}/lab", headers={"Authorization": "token t0k"})
        page = urllib.request.urlopen(req, timeout=30).read().decode()
        config = json.loads(re.search(r'id="jupyter-config-data"[^>]*>(.*?)</script>', page, re.S)[1])
        assert "@jupyter/nbgrader:formgrader" in config["disabledExtensions"], config["disabledExtensions"]
    finally:
        os.killpg(proc.pid, 15)
        proc.wait(30)
        lab_log.close()
    assert {d: tree_digest(release / d) for d in ("lectures", "exercises")} == released
    print(f"\nrelease: set-up from its README {setup_s:.0f} s, lecture 04 {lecture_s:.0f} s, "
          f"its kernel holds {kernel_mb} MB")
