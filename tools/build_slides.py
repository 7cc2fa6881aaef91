"""Build an offline reveal.js deck of every lecture: ``make slides``.

Each lecture is executed with the static scene backend (``VRMATH_VIZ_BACKEND=static``:
every 3-D scene becomes a PNG) and converted with ``jupyter nbconvert --to slides``.
reveal.js, MathJax, require.js and jQuery come from local npm copies in
``slides/_vendor`` (installed here on first use, git-ignored), so the decks open over
``file://`` with no network.

Usage: ``python tools/build_slides.py [--out slides] [--jobs 2] [lecture.ipynb ...]``
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# Versions the nbconvert reveal template is written for (reveal.js 4 layout, MathJax 2).
NPM_PACKAGES = {"reveal.js": "4.6.0", "mathjax": "2.7.9", "requirejs": "2.3.7",
                "jquery": "3.7.1"}

# The stock template also imports mermaid as an ES module from a CDN (the lectures have
# no diagrams, and module scripts do not load over file:// anyway) and, because the
# scenes create ipywidgets controls, would add a loader for the widget renderer from a
# CDN; a static deck shows no live widgets, so both go.
TEMPLATE = """{%- extends 'reveal/index.html.j2' -%}
{%- block html_head_js_mermaidjs -%}{%- endblock html_head_js_mermaidjs -%}
{%- block jupyter_widgets -%}{%- endblock jupyter_widgets -%}
"""


def vendor(out: Path) -> Path:
    """Install the npm packages into ``out/_vendor`` unless they are there already."""
    root = out / "_vendor"
    stamp = root / "vrmath-vendor.json"
    if stamp.is_file() and json.loads(stamp.read_text()) == NPM_PACKAGES:
        return root / "node_modules"
    npm = shutil.which("npm")
    if npm is None:
        sys.exit("build_slides: npm is needed once to fetch reveal.js, MathJax and require.js "
                 "(Debian: apt-get install npm)")
    root.mkdir(parents=True, exist_ok=True)
    (root / "package.json").write_text(json.dumps({"name": "vrmath-slides-vendor",
                                                   "private": True}))
    specs = [f"{k}@{v}" for k, v in NPM_PACKAGES.items()]
    print("build_slides: npm install", " ".join(specs), flush=True)
    subprocess.run([npm, "install", "--no-audit", "--no-fund", "--silent", "--prefix",
                    str(root), *specs], check=True)
    stamp.write_text(json.dumps(NPM_PACKAGES))
    return root / "node_modules"


def template_dir(out: Path) -> Path:
    d = out / "_template"
    (d / "vrmath_reveal").mkdir(parents=True, exist_ok=True)
    (d / "vrmath_reveal" / "index.html.j2").write_text(TEMPLATE)
    (d / "vrmath_reveal" / "conf.json").write_text(json.dumps({"base_template": "reveal",
                                                               "mimetypes": {"text/html": True}}))
    return d


def build(nb: Path, out: Path, modules: Path, templates: Path) -> Path:
    """Execute one lecture with static scenes and write ``out/<name>.slides.html``."""
    rel = os.path.relpath(modules, out)
    env = dict(os.environ, VRMATH_VIZ_BACKEND="static")
    env.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkOSOpenGLRenderWindow")
    cmd = [
        sys.executable, "-m", "jupyter", "nbconvert", "--to", "slides", "--execute",
        f"--output-dir={out}", "--ExecutePreprocessor.timeout=180",
        f"--TemplateExporter.extra_template_basedirs={templates}",
        "--template=vrmath_reveal",
        f"--SlidesExporter.reveal_url_prefix={rel}/reveal.js",
        f"--SlidesExporter.require_js_url={rel}/requirejs/require.js",
        f"--SlidesExporter.jquery_url={rel}/jquery/dist/jquery.min.js",
        f"--SlidesExporter.mathjax_url={rel}/mathjax/MathJax.js?config=TeX-AMS_CHTML-full,Safe",
        "--SlidesExporter.reveal_theme=white", "--SlidesExporter.reveal_scroll=True",
        "--SlidesExporter.reveal_transition=none",
        str(nb),
    ]
    proc = subprocess.run(cmd, env=env, cwd=nb.parent, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"nbconvert failed for {nb.name}:\n{proc.stderr[-3000:]}")
    return out / f"{nb.stem}.slides.html"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("notebooks", nargs="*", type=Path)
    ap.add_argument("--out", type=Path, default=REPO / "slides")
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args(argv)
    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    notebooks = [p.resolve() for p in args.notebooks] or sorted(
        (REPO / "lectures").glob("[0-9][0-9]_*.ipynb"))
    modules = vendor(out)
    templates = template_dir(out)
    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        decks = list(pool.map(lambda nb: build(nb, out, modules, templates), notebooks))
    for d in decks:
        print(f"build_slides: {d.relative_to(out.parent) if out.parent in d.parents else d}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
