"""Every lecture is committed clean and self-consistent, and runs with and without the shared data.

Running every cell headless is nbval's part (see the repository's ``conftest.py``)."""
from __future__ import annotations

import json
import os
import re
from pathlib import Path

import nbformat
import pytest

REPO = Path(__file__).resolve().parents[1]
LECTURES = REPO / "lectures"
NOTEBOOKS = sorted(LECTURES.glob("[0-9][0-9]_*.ipynb"))
NAMES = [p.name for p in NOTEBOOKS]
SCENE_CALL = re.compile(r"^(?!plt\.)\w+\.show\(\)\s*$", re.M)   # as in conftest.py
SLIDE_TYPES = {"slide", "subslide", "fragment", "skip", "notes", "-"}
EXPECTED = ["00_index", "01_coordinates_and_mvp", "02_euler_angles_and_gimbal_lock",
            "03_quaternions", "04_slerp", "05_imu_sensor_fusion", "06_vertex_blending",
            "07_morphing"]


def test_the_core_lectures_are_there():
    stems = [p.stem for p in NOTEBOOKS]
    assert all(name in stems for name in EXPECTED), stems


def execute(name: str, **env: str | None) -> nbformat.NotebookNode:
    """Run lecture ``name`` headless in a kernel whose environment has ``env`` applied
    (a value of None removes the variable); the executed notebook."""
    from nbclient import NotebookClient

    nb = nbformat.read(LECTURES / name, as_version=4)
    env_backup = dict(os.environ)
    os.environ["VTK_DEFAULT_OPENGL_WINDOW"] = "vtkOSOpenGLRenderWindow"
    for k, v in env.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v
    try:
        NotebookClient(nb, timeout=120, kernel_name="python3",
                       resources={"metadata": {"path": str(LECTURES)}}).execute()
    finally:
        os.environ.clear()
        os.environ.update(env_backup)
    return nb


# Every lecture runs cell by cell through nbval (the repository's conftest.py and
# pyproject.toml): a cell that raises, writes to stderr, or shows a scene without a live
# widget fails as that cell.  Here: that each lecture has a scene for nbval to check.
@pytest.mark.parametrize("name", NAMES)
def test_lecture_shows_a_live_scene(name):
    nb = nbformat.read(LECTURES / name, as_version=4)
    assert any(SCENE_CALL.search(c.source) for c in nb.cells if c.cell_type == "code"), \
        f"{name} has no live scene"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["05_imu_sensor_fusion.ipynb", "07_morphing.ipynb"])
def test_lecture_falls_back_to_generated_data(name, tmp_path):
    """Without the shared data the lectures use the simulated IMU and the procedural face."""
    nb = execute(name, VRMATH_DATA=str(tmp_path / "no-data-here"))
    text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code"
                   for o in c.outputs if o.output_type == "stream")
    expected = "simulated recording" if name.startswith("05") else "procedural face"
    assert expected in text, text[:1000]
    assert "BROAD 16" not in text and "ICT FaceKit" not in text


@pytest.mark.slow
@pytest.mark.parametrize("name", ["05_imu_sensor_fusion.ipynb", "07_morphing.ipynb"])
def test_lecture_uses_the_real_data_when_it_is_there(name, shared_data, monkeypatch):
    from nbclient import NotebookClient

    nb = nbformat.read(LECTURES / name, as_version=4)
    # only the data cells: quick, and enough to see which data was read
    keep = [c for c in nb.cells if c.cell_type == "code" and
            ("load_imu" in c.source or "load_face" in c.source or c.metadata.get(
                "slideshow", {}).get("slide_type") == "skip")]
    nb.cells = keep
    monkeypatch.setenv("VRMATH_DATA", str(shared_data))
    NotebookClient(nb, timeout=120, kernel_name="python3",
                   resources={"metadata": {"path": str(LECTURES)}}).execute()
    text = "".join(o.get("text", "") for c in nb.cells for o in c.outputs
                   if o.output_type == "stream")
    assert ("BROAD 16" in text) if name.startswith("05") else ("ICT FaceKit face: 26,719" in text), text


@pytest.mark.parametrize("name", NAMES)
def test_lecture_is_committed_clean(name):
    raw = (LECTURES / name).read_text()
    nb = nbformat.reads(raw, as_version=4)
    nbformat.validate(nb)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None, f"{name}: outputs committed"
        st = cell.metadata.get("slideshow", {}).get("slide_type")
        assert st in SLIDE_TYPES, f"{name}: cell without reveal.js slide metadata: {cell.source[:60]!r}"
    assert nb.cells[0].metadata["slideshow"]["slide_type"] == "slide"
    assert len(raw) < 100_000
    # no machine paths, and every random number seeded
    assert not re.search(r"/(work|home|tmp|root)/", raw), f"{name} contains a machine path"
    src = "\n".join(c.source for c in nb.cells if c.cell_type == "code")
    assert "np.random." not in src.replace("np.random.default_rng(230)", ""), \
        f"{name}: unseeded randomness"
    assert "$$" in raw, f"{name} has no displayed formula"
    assert "\n    " not in "".join(c.source for c in nb.cells if c.cell_type == "markdown"), \
        f"{name}: indented markdown (renders as code)"
    assert "Try this" in raw, f"{name} has no 'try this' prompt"


@pytest.mark.parametrize("name", NAMES)
def test_links_in_lectures_resolve(name):
    nb = nbformat.read(LECTURES / name, as_version=4)
    text = "\n".join(c.source for c in nb.cells if c.cell_type == "markdown")
    links = re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", text)
    assert links, f"{name} links to nothing"
    for link in links:
        if re.match(r"https?://", link):
            continue
        assert (LECTURES / link).exists(), f"{name}: broken link {link}"


def test_every_lecture_but_the_index_links_to_an_exercise():
    # the exercise is named in every lecture, and linked once it exists (the links are
    # checked to resolve above)
    for p in NOTEBOOKS[1:]:
        names = set(re.findall(r"\bps\d[a-z]?_[a-z_]+[a-z]", p.read_text()))
        assert names, f"{p.name} names no exercise"
        for n in names:
            if (REPO / "exercises" / n).is_dir():
                assert f"../exercises/{n}/" in p.read_text(), f"{p.name} does not link to {n}"
    index = json.loads((LECTURES / "00_index.ipynb").read_text())
    text = "".join("".join(c["source"]) for c in index["cells"])
    for p in NOTEBOOKS[1:]:
        assert f"({p.name})" in text, f"the index does not link to {p.name}"
    for folder in sorted((REPO / "exercises").glob("ps*")):
        assert f"(../exercises/{folder.name}/{folder.name}.ipynb)" in text, \
            f"the index does not link to the exercise {folder.name}"
    assert "coming soon" not in text


def _notebook(path: Path, *cells: str) -> None:
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(c) for c in cells])
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    path.parent.mkdir(parents=True, exist_ok=True)
    nbformat.write(nb, path)


@pytest.mark.slow
def test_nbval_fails_a_notebook_by_its_cell(tmp_path):
    """The repository's nbval rules, on small notebooks: each rule can fail a cell."""
    import subprocess
    import sys

    _notebook(tmp_path / "lectures" / "raises.ipynb", "x = 1", "1 / 0", "y = 2")
    _notebook(tmp_path / "lectures" / "warns.ipynb", "import sys; print('oops', file=sys.stderr)")
    _notebook(tmp_path / "lectures" / "scene.ipynb", "class S:\n    def show(self): return 1\nscene = S()",
              "scene.show()")
    _notebook(tmp_path / "exercises" / "ps0_x" / "ps0_x.ipynb",
              "def f():\n    # YOUR CODE HERE\n    raise NotImplementedError()", "f()", "f(",
              "raise AssertionError('2 of 2 examples not passed:\\n- a: f is not implemented yet"
              " (it still raises NotImplementedError)\\n- b: x is not defined yet: write it')",
              "raise AssertionError('2 of 2 examples not passed:\\n- a: f is not implemented yet"
              " (it still raises NotImplementedError)\\n- b: f(2) should be 4, got 5')")
    env = dict(os.environ, PYTHONPATH=str(REPO))
    env.pop("VRMATH_VIZ_BACKEND", None)
    run = subprocess.run(
        [sys.executable, "-m", "pytest", "-p", "conftest", "--nbval-lax", "--nbval-current-env",
         "-p", "no:cacheprovider", "-rA", "-q", str(tmp_path)],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    out = run.stdout
    assert run.returncode == 1, out[-3000:]

    def outcome(nb: str, cell: int) -> str:
        m = re.search(rf"^(PASSED|FAILED|XFAIL|ERROR) \S*{re.escape(nb)}::Cell {cell}\b", out, re.M)
        return m.group(1) if m else "missing"

    assert [outcome("raises.ipynb", i) for i in range(3)] == ["PASSED", "FAILED", "PASSED"], out[-3000:]
    assert outcome("warns.ipynb", 0) == "FAILED" and "stderr" in out
    assert [outcome("scene.ipynb", i) for i in range(2)] == ["PASSED", "FAILED"], out[-3000:]
    assert "showed no live widget" in out
    # a released exercise may stop at the student's stub, and nowhere else
    assert [outcome("ps0_x.ipynb", i) for i in range(5)] == \
        ["PASSED", "XFAIL", "FAILED", "XFAIL", "FAILED"], out[-3000:]


@pytest.mark.parametrize("name", NAMES)
def test_every_try_this_has_an_answer_to_reveal(name):
    """A "Try this" prompt is followed, in its own cell or the next, by a collapsed answer."""
    nb = nbformat.read(LECTURES / name, as_version=4)
    cells = nb.cells + [nbformat.v4.new_markdown_cell("")]
    prompts = 0
    for cell, after in zip(cells, cells[1:]):
        if cell.cell_type == "markdown" and "Try this" in cell.source:
            prompts += 1
            text = cell.source + (after.source if after.cell_type == "markdown" else "")
            answer = re.search(r"<details><summary>[^<]*</summary>\s*\n\n(.+?)\n\n</details>", text, re.S)
            assert answer and len(answer.group(1)) > 40, \
                f"{name}: a 'Try this' without an answer to reveal: {cell.source[:80]!r}"
    assert prompts >= 1
