"""`make slides` builds an offline reveal.js deck per lecture: nothing loads from the web."""
from __future__ import annotations

import re
import subprocess
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest

REPO = Path(__file__).resolve().parents[1]
SLIDES = REPO / "slides"
LECTURES = sorted((REPO / "lectures").glob("[0-9][0-9]_*.ipynb"))


class Refs(HTMLParser):
    """Collects the URLs of scripts, style sheets and images of a page."""

    def __init__(self) -> None:
        super().__init__()
        self.scripts: list[str] = []
        self.styles: list[str] = []
        self.images: list[str] = []
        self.sections = 0

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "script" and a.get("src"):
            self.scripts.append(a["src"])
        if tag == "link" and a.get("href"):
            self.styles.append(a["href"])
        if tag == "img" and a.get("src"):
            self.images.append(a["src"])
        if tag == "section":
            self.sections += 1


def _remote(url: str) -> bool:
    return bool(re.match(r"(?i)^(https?:)?//", url.strip()))


@pytest.fixture(scope="module")
def decks():
    proc = subprocess.run(["make", "-s", "slides"], cwd=REPO, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    return {nb.stem: SLIDES / f"{nb.stem}.slides.html" for nb in LECTURES}


@pytest.mark.slow
def test_every_lecture_has_an_offline_deck(decks):
    for stem, deck in decks.items():
        assert deck.is_file(), f"no deck for {stem}"
        html = deck.read_text()
        refs = Refs()
        refs.feed(html)
        assert refs.sections > 5, f"{stem}: only {refs.sections} slides"
        assert refs.scripts and refs.styles, f"{stem}: no scripts or styles at all?"
        for url in refs.scripts + refs.styles:
            assert not _remote(url), f"{stem} loads {url} from the web"
            local = deck.parent / unquote(urlsplit(url).path)
            assert local.is_file(), f"{stem} refers to {url}, which is not there"
            if local.suffix == ".css":
                css = local.read_text(errors="replace")
                imports = re.findall(r"@import\s+(?:url\()?['\"]?([^'\")\s;]+)", css)
                assert not [u for u in imports if _remote(u)], f"{local.name} imports from the web"
        # no script that builds a remote script or style URL at run time
        assert not re.search(r"['\"]https?://[^'\"]+\.(?:m?js|css)(?:\?[^'\"]*)?['\"]", html), \
            f"{stem} injects a remote script or style"
        assert not [u for u in refs.images if _remote(u)], f"{stem} shows remote images"


@pytest.mark.slow
def test_scenes_are_static_images_in_the_decks(decks):
    import nbformat

    for nb in LECTURES:
        cells = nbformat.read(nb, as_version=4).cells
        n_scenes = sum(bool(re.search(r"^(?!plt\.)\w+\.show\(\)\s*$", c.source, re.M))
                       for c in cells if c.cell_type == "code")
        html = decks[nb.stem].read_text()
        n_png = html.count("data:image/png;base64,")
        assert n_scenes >= 1 and n_png >= n_scenes, f"{nb.stem}: {n_png} images, {n_scenes} scenes"
        assert "application/vnd.jupyter.widget-view+json" not in html
        assert "MathJax.js" in html and "reveal.js" in html


@pytest.mark.slow
@pytest.mark.browser
def test_a_deck_opens_over_file_urls_with_no_network(decks, tmp_path):
    """Headless Chromium opens a deck from disk: reveal.js starts, MathJax typesets,
    and not one request leaves the machine."""
    from playwright.sync_api import sync_playwright

    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--disable-component-update", "--disable-sync", "--no-first-run"]
    deck = decks["02_euler_angles_and_gimbal_lock"]
    requests, failed = [], []
    with sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(str(tmp_path / "profile"),
                                                   executable_path="/usr/bin/chromium",
                                                   args=flags, headless=True)
        try:
            page = ctx.new_page()
            page.on("request", lambda r: requests.append(r.url))
            page.on("requestfailed", lambda r: failed.append(r.url))
            page.goto(deck.as_uri())
            page.wait_for_selector(".reveal.ready", timeout=30_000)
            page.wait_for_function("document.querySelectorAll('.MathJax_CHTML').length > 5",
                                   timeout=30_000)
            n_slides = page.evaluate("document.querySelectorAll('.reveal .slides section').length")
        finally:
            ctx.close()
    assert n_slides > 5
    assert not failed, f"requests failed: {failed}"
    remote = [u for u in requests if not u.startswith(("file:", "data:", "blob:"))]
    assert not remote, f"the deck asked the network for {remote}"


# What each slide shows, in the page: the images and code blocks of the current slide
# that leave the slide's area (reveal.js's 960x700, scaled to the window) or the window,
# or that scroll sideways (a long code line cut off at the right).
_OUTSIDE = """() => {
  const slide = document.querySelector('.reveal .slides section.present section.present') ||
                document.querySelector('.reveal .slides > section.present');
  const area = document.querySelector('.reveal .slides').getBoundingClientRect();
  const left = Math.max(area.left, 0), right = Math.min(area.right, window.innerWidth);
  const top = Math.max(area.top, 0), bottom = Math.min(area.bottom, window.innerHeight);
  const out = [];
  for (const el of slide.querySelectorAll('img, pre')) {
    const r = el.getBoundingClientRect();
    if (r.width === 0 || r.height === 0) continue;
    if (r.left < left - 1 || r.right > right + 1 || r.top < top - 1 || r.bottom > bottom + 1 ||
        el.scrollWidth > el.clientWidth + 1)
      out.push(`${el.tagName} at [${[r.left, r.top, r.right, r.bottom].map(Math.round)}] in ` +
               `[${[left, top, right, bottom].map(Math.round)}], scroll width ${el.scrollWidth} ` +
               `of ${el.clientWidth}: ${(el.textContent || '').slice(0, 40)}`);
  }
  return out;
}"""
_SLIDES = """() => [...document.querySelectorAll('.reveal .slides > section')].map(
    s => Math.max(s.querySelectorAll(':scope > section').length, 1))"""


@pytest.mark.slow
@pytest.mark.browser
@pytest.mark.parametrize("width, height", [(1280, 800), (1920, 1080)])
def test_every_figure_and_code_line_fits_its_slide(decks, tmp_path, width, height):
    """Headless Chromium shows every slide of every deck; the bounding box of each image
    and code block lies inside the slide, and no code block scrolls sideways."""
    from playwright.sync_api import sync_playwright

    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--disable-component-update", "--disable-sync", "--no-first-run"]
    problems, seen = [], 0
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=flags,
                                    headless=True)
        try:
            page = browser.new_page(viewport={"width": width, "height": height})
            for stem, deck in decks.items():
                page.goto(deck.as_uri())
                page.wait_for_selector(".reveal.ready", timeout=30_000)
                for h, n_v in enumerate(page.evaluate(_SLIDES)):
                    for v in range(n_v):
                        page.evaluate(f"location.hash = '#/{h}/{v}'")
                        # the slide is fitted after MathJax typesets it: give it time,
                        # and look again before calling it a problem (a busy machine)
                        page.wait_for_timeout(200)
                        bad = page.evaluate(_OUTSIDE)
                        for _ in range(5):
                            if not bad:
                                break
                            page.wait_for_timeout(500)
                            bad = page.evaluate(_OUTSIDE)
                        seen += 1
                        if bad:
                            shot = tmp_path / f"{stem}-{h}-{v}.png"
                            page.screenshot(path=str(shot))
                            problems.append(f"{stem} slide {h}/{v} ({shot}): " + "; ".join(bad))
        finally:
            browser.close()
    assert seen > 40, f"only {seen} slides looked at"
    assert not problems, f"at {width}x{height}:\n" + "\n".join(problems)
