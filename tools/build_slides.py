"""Build an offline reveal.js deck of every lecture: ``make slides``.

Each lecture is executed with the static scene backend (``VRMATH_VIZ_BACKEND=static``:
every 3-D scene becomes a PNG) and converted with ``jupyter nbconvert --to slides``.
reveal.js, MathJax, require.js and jQuery come from local npm copies in
``slides/_vendor`` (installed here on first use, git-ignored), so the decks open over
``file://`` with no network.

Usage: ``python tools/build_slides.py [--out slides] [--jobs 2] [lecture.ipynb ...]``

Needs, besides the project's venv (``make setup``):

* ``npm`` (with ``node``), once per ``slides/_vendor``: it fetches the four packages in
  :data:`NPM_PACKAGES` from the npm registry.  On Debian: ``apt-get install npm``
  (``tools/bootstrap.sh`` installs it).  Later builds reuse the copies and need
  neither npm nor the network.
* OSMesa for the offscreen scenes (``libosmesa6``, installed by ``tools/bootstrap.sh``).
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
#
# Everything must fit the slide (reveal.js lays a slide out at 960x700 and scales it to
# the screen): code wraps instead of running off the right, the In/Out prompts give their
# width to the code, and on a slide taller than 700 the images shrink (to half at most)
# and, if that is not enough, the whole slide is scaled down until it fits.  Laid out in
# slide units, so the same at every screen size.
# tests/test_slides.py checks it in Chromium at 1280x800 and 1920x1080.
TEMPLATE = """{%- extends 'reveal/index.html.j2' -%}
{%- block html_head_js_mermaidjs -%}{%- endblock html_head_js_mermaidjs -%}
{%- block jupyter_widgets -%}{%- endblock jupyter_widgets -%}
{%- block html_head_css -%}
<style type="text/css">
.reveal .jp-InputPrompt, .reveal .jp-OutputPrompt { display: none; }
.reveal .jp-Cell, .reveal .jp-InputArea, .reveal .jp-OutputArea,
.reveal .jp-InputArea-editor, .reveal .jp-OutputArea-output {
  max-width: 100%; min-width: 0; box-sizing: border-box; }
.reveal pre, .reveal div.highlight > pre, .reveal div.jp-OutputArea-output > pre {
  white-space: pre-wrap; overflow-wrap: anywhere; max-width: 100%; box-sizing: border-box; }
.reveal section img { max-width: 100%; height: auto; }
</style>
{%- endblock html_head_css -%}
{% block footer_js %}
{{ super() }}
<script>
require(["{{ resources.reveal.url_prefix }}/dist/reveal.js"], function (Reveal) {
  function fit(slide) {
    if (!slide) return;
    var H = Reveal.getConfig().height;
    var imgs = Array.prototype.slice.call(slide.querySelectorAll("img"));
    imgs.forEach(function (i) { i.style.maxHeight = ""; i.style.width = ""; });
    slide.style.transform = "";
    var over = slide.scrollHeight - H;
    if (over > 0) {
      var shown = imgs.filter(function (i) { return i.offsetHeight > 0; });
      var total = shown.reduce(function (a, i) { return a + i.offsetHeight; }, 0);
      if (total > 0) {
        var keep = Math.max(total - over, 0.5 * total) / total;   // no smaller than half
        shown.forEach(function (i) {
          i.style.maxHeight = Math.floor(keep * i.offsetHeight) + "px";
          i.style.width = "auto";
        });
      }
    }
    Reveal.layout();
    // still too tall (a slide of long text and code): scale the whole slide down from
    // its top (a transform leaves the layout, and so MathJax's measurements, alone)
    if (slide.scrollHeight > H) {
      slide.style.transformOrigin = "50% 0";
      slide.style.transform = "scale(" + (H / slide.scrollHeight) + ")";
    }
    slide.dataset.fitHeight = slide.scrollHeight;
  }
  // Fit again whenever the slide's content changes height after the fit (web fonts
  // arriving, MathJax typesetting, an image decoding): not for the fit's own changes.
  var watch = window.ResizeObserver ? new ResizeObserver(function (entries) {
    entries.forEach(function (e) {
      var s = e.target;
      if (s === Reveal.getCurrentSlide() && Math.abs(s.scrollHeight - s.dataset.fitHeight) > 1)
        fit(s);
    });
  }) : null;
  function current(event) {
    if (event && event.previousSlide) {
      event.previousSlide.style.transform = "";
      if (watch) watch.unobserve(event.previousSlide);
    }
    var s = Reveal.getCurrentSlide();
    fit(s);
    if (watch && s) watch.observe(s);
    if (document.fonts) document.fonts.ready.then(function () { fit(s); });
    // MathJax typesets after the slide is shown, and its formulas change the height
    if (window.MathJax && MathJax.Hub) MathJax.Hub.Queue(function () { fit(s); });
  }
  Reveal.on("ready", current);
  Reveal.on("slidechanged", current);
  if (Reveal.isReady()) current();
  Array.prototype.forEach.call(document.querySelectorAll(".reveal section img"), function (i) {
    i.addEventListener("load", current);
  });
});
</script>
{% endblock footer_js %}
"""


def vendor(out: Path) -> Path:
    """Install the npm packages into ``out/_vendor`` unless they are there already."""
    root = out / "_vendor"
    stamp = root / "vrmath-vendor.json"
    if stamp.is_file() and json.loads(stamp.read_text()) == NPM_PACKAGES:
        return root / "node_modules"
    specs = [f"{k}@{v}" for k, v in NPM_PACKAGES.items()]
    npm = shutil.which("npm")
    if npm is None or shutil.which("node") is None:
        sys.exit(f"build_slides: `make slides` needs npm (and node) once, to fetch "
                 f"{', '.join(specs)} into {root}, and {'npm' if npm is None else 'node'} "
                 f"is not on PATH.  On Debian: apt-get install npm (tools/bootstrap.sh "
                 f"installs it); then run `make slides` again.")
    root.mkdir(parents=True, exist_ok=True)
    (root / "package.json").write_text(json.dumps({"name": "vrmath-slides-vendor",
                                                   "private": True}))
    print("build_slides: npm install", " ".join(specs), flush=True)
    proc = subprocess.run([npm, "install", "--no-audit", "--no-fund", "--silent", "--prefix",
                           str(root), *specs], capture_output=True, text=True)
    if proc.returncode != 0:
        sys.exit(f"build_slides: npm install {' '.join(specs)} failed (exit "
                 f"{proc.returncode}); it needs the npm registry once.\n"
                 f"{(proc.stderr or proc.stdout)[-2000:]}")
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
        "--SlidesExporter.reveal_theme=white", "--SlidesExporter.reveal_scroll=False",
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
