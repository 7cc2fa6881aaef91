"""Write the student course: what a student (or the student image) gets, and nothing else.

    python3 tools/release.py DEST [--archive]      # make release

DEST (a new or empty folder) receives

* ``lectures/*.ipynb`` and ``exercises/<assignment>/`` (nbgrader's student release),
* the ``vrmath`` package, ``pyproject.toml`` and ``constraints.txt`` (its install files),
* ``binder/``: the student image in repo2docker's conventions (``deploy/student-image/``),
  with ``binder/jupyter/``, the Jupyter settings of a student's server on the class hub
  (``deploy/etc/jupyter/``, ``deploy/etc/students/`` and the exchange module they name),
  which ``binder/postBuild`` installs,
* ``README.md`` for students (``tools/release_readme.md``; it is also the package's
  README, which ``pyproject.toml`` names).

Never ``solutions/`` (nbgrader's source, with the solutions and the hidden tests), the
grading folder (submissions, the gradebook), ``nbgrader_config.py`` (the instructor's
course set-up), tests, benchmarks or tools.  Files are taken from the working tree as git
sees it (tracked or new, never ignored), so caches, virtual environments and the
instructor's local grading folder cannot slip in.  ``--archive`` also writes
``DEST.tar.gz`` with the folder's name as its top level.  Standard library only: it runs
before any set-up.
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tarfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
IMAGE = REPO / "deploy" / "student-image"
#: binder/jupyter/ <- these (relative to deploy/): a student's Jupyter settings on the hub
HUB_SETTINGS = {"etc/jupyter/nbgrader_config.py": "nbgrader_config.py",
                "vrmath_exchange.py": "vrmath_exchange.py",
                "etc/students/jupyter_server_config.json": "jupyter_server_config.json",
                "etc/students/labconfig/page_config.json": "labconfig/page_config.json"}
README = Path(__file__).with_name("release_readme.md")

#: what the release holds, as (path in the repository, test on a path relative to it)
INCLUDE = {
    "lectures": lambda p: p.suffix == ".ipynb" and p.parent == Path("lectures"),
    "exercises": lambda p: p.parts[1] != "README.md",
    "vrmath": lambda p: p.suffix not in {".pyc", ".so", ".nbi", ".nbc"},
    "pyproject.toml": lambda p: True,
    "constraints.txt": lambda p: True,
}
#: never in a release, whatever the rules above say (checked again after copying)
FORBIDDEN = ("solutions", "grading", "nbgrader_config.py", "tests", ".git")


def source_files(repo: Path = REPO) -> list[Path]:
    """The files of ``repo``'s working tree that git tracks or would track, relative."""
    out = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=repo, capture_output=True, check=True)
    files = [Path(p) for p in out.stdout.decode().split("\0") if p]
    return sorted(p for p in files if (repo / p).is_file())   # deleted but tracked: gone


def release_files(repo: Path = REPO) -> list[Path]:
    """The repository files that go into the release, relative to ``repo``."""
    chosen = []
    for rel in source_files(repo):
        rule = INCLUDE.get(rel.parts[0])
        if rule is None or "__pycache__" in rel.parts or ".ipynb_checkpoints" in rel.parts:
            continue
        if rule(rel):
            chosen.append(rel)
    return chosen


def write_release(dest: Path, repo: Path = REPO) -> list[Path]:
    """Write the student course into ``dest`` (new or empty); the files written, relative."""
    dest = Path(dest)
    if dest.exists() and any(dest.iterdir()):
        raise SystemExit(f"release: {dest} exists and is not empty; remove it or pick another")
    dest.mkdir(parents=True, exist_ok=True)
    written = []
    for rel in release_files(repo):
        (dest / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(repo / rel, dest / rel)
        written.append(rel)
    for f in sorted(IMAGE.iterdir()):
        target = Path("binder") / f.name
        (dest / "binder").mkdir(exist_ok=True)
        shutil.copy2(f, dest / target)    # keeps postBuild and start executable
        written.append(target)
    for src, name in HUB_SETTINGS.items():
        target = Path("binder") / "jupyter" / name
        (dest / target).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(repo / "deploy" / src, dest / target)
        written.append(target)
    shutil.copy2(README, dest / "README.md")
    written.append(Path("README.md"))
    leaked = [p for p in written if p.parts[0] in FORBIDDEN]
    if leaked:
        shutil.rmtree(dest)
        raise SystemExit(f"release: refusing to publish instructor material: {leaked}")
    return sorted(written)


def write_archive(dest: Path) -> Path:
    """``dest`` as ``dest.tar.gz``, with ``dest``'s name as the archive's top folder."""
    archive = dest.with_name(dest.name + ".tar.gz")
    with tarfile.open(archive, "w:gz") as tar:
        tar.add(dest, arcname=dest.name)
    return archive


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("dest", type=Path, help="folder to write (new or empty)")
    parser.add_argument("--archive", action="store_true", help="also write DEST.tar.gz")
    parser.add_argument("--force", action="store_true", help="replace DEST (and its archive)")
    args = parser.parse_args(argv)
    dest = args.dest.resolve()
    if args.force and dest.exists():
        shutil.rmtree(dest)
    written = write_release(dest)
    print(f"release: {len(written)} files in {dest}")
    if args.archive:
        print(f"release: archive {write_archive(dest)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
