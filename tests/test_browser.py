"""A real browser: JupyterLab from this environment, headless Debian Chromium, live scenes.

Starts ``jupyter lab`` from the project's venv on loopback (random free port, a token),
opens lectures in Chromium driven by playwright (Debian's ``/usr/bin/chromium``; no
browser is ever downloaded), runs all cells, moves scene sliders with the keyboard and
judges the scene's element screenshots by pixel statistics before and after.  It prints
the slider-to-pixels latency (key press to the new frame decoded in the page), which the
run's terminal summary shows (:mod:`measured`).

It also proves that the environment's ``overrides.json`` is in effect: the server
reports ``commsOverSubshells = "disabled"``, and slider callbacks run on the kernel's
main thread.
"""
from __future__ import annotations

import io
import json
import os
import secrets
import shutil
import socket
import statistics
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from measured import record
from processes import stop

from vrmath.viz import frame_stats

pytestmark = [pytest.mark.browser, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent
CHROMIUM = "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run"]
PRESSES = 6


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def get_json(url: str) -> dict:
    with urllib.request.urlopen(url, timeout=10) as r:
        return json.loads(r.read())


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    assert Path(CHROMIUM).is_file(), "Debian chromium is missing: run tools/bootstrap.sh"
    jupyter = VENV_BIN / "jupyter"
    assert jupyter.is_file(), f"no jupyter in {VENV_BIN}"
    tmp = tmp_path_factory.mktemp("lab")
    port, token = free_port(), secrets.token_hex(16)
    env = dict(os.environ,
               VTK_DEFAULT_OPENGL_WINDOW="vtkOSOpenGLRenderWindow",
               # fresh user settings and workspaces: only the environment's overrides count
               JUPYTERLAB_SETTINGS_DIR=str(tmp / "user-settings"),
               JUPYTERLAB_WORKSPACES_DIR=str(tmp / "workspaces"),
               JUPYTER_RUNTIME_DIR=str(tmp / "runtime"))
    env.pop("VRMATH_VIZ_BACKEND", None)
    # Render every cell (no virtual scrolling), so that scenes far down a lecture exist
    # as ordinary visible elements.  This is a user setting; overrides.json stays as
    # bootstrap.sh wrote it.
    tracker = tmp / "user-settings" / "@jupyterlab" / "notebook-extension"
    tracker.mkdir(parents=True)
    (tracker / "tracker.jupyterlab-settings").write_text('{"windowingMode": "none"}')
    # JupyterLab saves what it runs: work on a copy, never on the committed lectures.
    root = tmp / "course"
    shutil.copytree(REPO / "lectures", root / "lectures",
                    ignore=shutil.ignore_patterns(".ipynb_checkpoints"))
    cmd = [str(jupyter), "lab", "--no-browser", "--ip=127.0.0.1", f"--port={port}",
           "--ServerApp.port_retries=0", f"--IdentityProvider.token={token}",
           f"--ServerApp.root_dir={root}", "--LabApp.news_url=None"]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        cmd.append("--allow-root")
    log = open(tmp / "lab.log", "w")
    proc = subprocess.Popen(cmd, cwd=root, env=env, stdout=log, stderr=subprocess.STDOUT)
    base = f"http://127.0.0.1:{port}"
    try:
        for _ in range(120):
            try:
                get_json(f"{base}/api/status?token={token}")
                break
            except OSError:
                assert proc.poll() is None, (tmp / "lab.log").read_text()[-3000:]
                time.sleep(0.5)
        else:
            pytest.fail("JupyterLab did not start:\n" + (tmp / "lab.log").read_text()[-3000:])
        yield {"base": base, "token": token, "tmp": tmp}
    finally:
        stop(proc, timeout=15)
        log.close()


@pytest.fixture(scope="module")
def browser(lab):
    from playwright.sync_api import sync_playwright

    profile = lab["tmp"] / "chromium-profile"
    with sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(
            str(profile), executable_path=CHROMIUM, args=FLAGS, headless=True,
            viewport={"width": 1400, "height": 1000})
        try:
            yield ctx
        finally:
            ctx.close()
    shutil.rmtree(profile, ignore_errors=True)


def test_subshell_setting_is_in_effect(lab):
    """The environment's overrides.json reaches the running JupyterLab."""
    overrides = VENV_BIN.parent / "share" / "jupyter" / "lab" / "settings" / "overrides.json"
    assert overrides.is_file(), "tools/bootstrap.sh did not write overrides.json"
    plugin = "@jupyterlab/apputils-extension:kernels-settings"
    info = get_json(f"{lab['base']}/lab/api/settings/{plugin}?token={lab['token']}")
    prop = info["schema"]["properties"]["commsOverSubshells"]
    assert prop["default"] == "disabled", f"server default is {prop['default']!r}"
    assert json.loads(info["raw"] or "{}").get("commsOverSubshells", "disabled") == "disabled"
    tracker = get_json(f"{lab['base']}/lab/api/settings/@jupyterlab/notebook-extension:tracker"
                       f"?token={lab['token']}")
    assert tracker["schema"]["properties"]["autoStartDefaultKernel"]["default"] is True


def png_to_array(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))


def check_frame(img: np.ndarray, what: str) -> None:
    s = frame_stats(img)
    assert s["black"] < 0.05, f"{what}: {s['black']:.0%} black pixels (broken frame)"
    assert s["roughness"] < 25, f"{what}: noise (roughness {s['roughness']:.1f})"
    assert s["std"] > 10 and s["background"] < 0.97, f"{what}: blank frame {s}"


def shutdown_kernels(lab) -> None:
    """Stop every kernel of the server, so that lectures do not share the two cores."""
    base, token = lab["base"], lab["token"]
    for session in get_json(f"{base}/api/sessions?token={token}"):
        req = urllib.request.Request(f"{base}/api/sessions/{session['id']}?token={token}",
                                     method="DELETE")
        urllib.request.urlopen(req, timeout=10).close()


def wait_for_kernel(lab, notebook: str, timeout: float = 180.0) -> None:
    """Until the server has an idle kernel for the notebook's session."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for s in get_json(f"{lab['base']}/api/sessions?token={lab['token']}"):
            if s["path"].endswith(notebook) and s["kernel"]["execution_state"] == "idle":
                return
        time.sleep(0.5)
    pytest.fail(f"no idle kernel for {notebook} after {timeout:.0f} s")


def open_and_run(ctx, lab, notebook: str, n_scenes: int):
    page = ctx.new_page()
    # a fresh workspace per lecture: JupyterLab would otherwise reopen earlier notebooks
    ws = notebook.split(".")[0]
    page.goto(f"{lab['base']}/lab/workspaces/{ws}/tree/lectures/{notebook}"
              f"?reset&token={lab['token']}")
    page.wait_for_selector(".jp-Notebook .jp-Cell", timeout=60_000)
    wait_for_kernel(lab, notebook)
    # On a busy machine the page may still be connecting to the kernel when the server
    # says it is idle, and "Run All" then does nothing: run again until a cell starts.
    started = "[...document.querySelectorAll('.jp-InputPrompt')].some(e => /\\[(\\*|\\d+)\\]/.test(e.textContent))"
    for attempt in range(4):
        page.get_by_role("menuitem", name="Run", exact=True).click()
        page.get_by_text("Run All Cells", exact=True).click()
        try:
            page.wait_for_function(started, timeout=15_000)
            break
        except Exception:
            if attempt == 3:
                raise
    try:
        page.wait_for_function(
            f"document.querySelectorAll('img.vrmath-scene').length >= {n_scenes} && "
            "[...document.querySelectorAll('img.vrmath-scene')].every(i => i.naturalWidth > 0)",
            timeout=180_000)
    except Exception:
        shot = REPO / "build" / f"browser-failure-{notebook}.png"
        shot.parent.mkdir(exist_ok=True)
        page.screenshot(path=str(shot), full_page=True)
        prompts = page.evaluate("[...document.querySelectorAll('.jp-InputPrompt')]"
                                ".map(e => e.textContent).join(' ')")
        raise AssertionError(f"{notebook}: the scenes did not appear after Run All; "
                             f"prompts: {prompts}; screenshot {shot}") from None
    page.wait_for_selector(".jp-Notebook-ExecutionIndicator[data-status='idle'] >> visible=true",
                           timeout=120_000)
    return page


def watch_next_frame(page, scene: int, var: str, from_key: bool = False) -> None:
    """Arm ``window[var] = {t0, t1}``: t1 is when scene ``scene``'s next frame is decoded;
    t0 is now, or with ``from_key`` the next key press."""
    page.evaluate("""([i, v, fromKey]) => {
        const img = document.querySelectorAll('img.vrmath-scene')[i];
        window[v] = {t0: fromKey ? 0 : performance.now(), t1: 0, src: img.src};
        if (fromKey)
            document.addEventListener('keydown', () => { window[v].t0 = performance.now(); },
                                      {capture: true, once: true});
        const obs = new MutationObserver(() => {
            if (img.src === window[v].src) return;
            obs.disconnect();
            img.decode().then(() => { window[v].t1 = performance.now(); });
        });
        obs.observe(img, {attributes: true, attributeFilter: ['src']});
    }""", [scene, var, from_key])


def move_slider(page, scene: int, label: str, presses: int = PRESSES) -> tuple[list, list]:
    """Press ArrowRight on a slider ``presses`` times; frames and latencies (ms)."""
    img = page.locator("img.vrmath-scene").nth(scene)
    img.evaluate("e => e.scrollIntoView({block: 'center'})")
    img.wait_for(state="visible", timeout=30_000)
    box = img.locator("xpath=ancestor::div[contains(@class, 'widget-vbox')][1]")
    slider = box.locator(".widget-slider", has_text=label).first
    handle = slider.locator(".noUi-handle").first
    handle.focus()
    frames = [png_to_array(img.screenshot())]
    latencies = []
    for _ in range(presses):
        watch_next_frame(page, scene, "__vr", from_key=True)
        page.keyboard.press("ArrowRight")
        page.wait_for_function("window.__vr.t1 > 0", timeout=10_000)
        latencies.append(page.evaluate("window.__vr.t1 - window.__vr.t0"))
    frames.append(png_to_array(img.screenshot()))
    return frames, latencies


def report(name: str, latencies: list[float], kernel_ms: list[float] | None = None) -> None:
    med, worst = statistics.median(latencies), max(latencies)
    line = (f"slider-to-pixels latency in headless Chromium, {name}: median {med:.0f} ms, "
            f"max {worst:.0f} ms over {len(latencies)} key presses")
    if kernel_ms:
        line += (f"; in the kernel (apply, render, encode) median {statistics.median(kernel_ms):.0f} ms, "
                 f"max {max(kernel_ms):.0f} ms")
    print(line)
    record(f"browser-{name}", line)


def ask_kernel(page, code: str) -> str:
    """Append a cell at the end of the notebook, run it, return its text output."""
    page.locator(".jp-Notebook .jp-Cell").last.click()
    page.keyboard.press("Escape")
    page.keyboard.press("b")
    page.keyboard.press("Enter")
    page.keyboard.type(code)
    page.keyboard.press("Shift+Enter")
    out = page.locator(".jp-Notebook .jp-Cell").nth(-2).locator(".jp-OutputArea-output")
    out.first.wait_for(timeout=30_000)
    return out.first.inner_text()


def test_euler_scene_slider_in_the_browser(browser, lab, capsys):
    page = open_and_run(browser, lab, "02_euler_angles_and_gimbal_lock.ipynb", 1)
    try:
        start = float(ask_kernel(page, "print(scene.widgets['e0'].value)"))
        frames, lat = move_slider(page, 0, "yaw about Y")
        # one arrow key, one degree: the slider snaps to its 1 deg grid, then steps
        moved = float(ask_kernel(page, "print(scene.widgets['e0'].value)"))
        assert abs(moved - (round(start) + PRESSES)) <= 1.0, (start, moved)
        type_into_slider(page, 0, "pitch about X", "37")
        wait_for_kernel_value(page, "scene.widgets['e1'].value", 37.0)
        check_frame(frames[0], "Euler scene before")
        check_frame(frames[1], "Euler scene after the yaw slider")
        diff = np.abs(frames[0].astype(int) - frames[1].astype(int)).max(axis=2) > 24
        assert diff.mean() > 0.005, "the slider did not change the picture"
        kernel_ms = json.loads(ask_kernel(page, "print(scene.frame_ms[-%d:])" % len(lat)))
        with capsys.disabled():
            report("Euler scene (lecture 02)", lat, kernel_ms)
        drag_turns_the_view(page, 0, "Euler scene", capsys)
        # the callbacks ran on the kernel's main thread: no comms over subshells
        assert ask_kernel(page, "print(scene.last_refresh_thread)").strip() == "MainThread"
    finally:
        page.close()
        shutdown_kernels(lab)


@pytest.mark.parametrize("notebook, label, name", [
    ("06_vertex_blending.ipynb", "elbow bend", "skinning arm (lecture 06)"),
    ("07_morphing.ipynb", "jawOpen", "blend-shape face (lecture 07)"),
])
def test_deformation_scene_slider_in_the_browser(browser, lab, capsys, notebook, label, name):
    page = open_and_run(browser, lab, notebook, 1)
    try:
        frames, lat = move_slider(page, 0, label, presses=PRESSES)
        # the first presses move little on a big mesh: push on until the picture moves
        more, lat2 = move_slider(page, 0, label, presses=PRESSES)
        frames.append(more[-1])
        lat += lat2
        for i, f in enumerate(frames):
            check_frame(f, f"{name}, frame {i}")
        diff = np.abs(frames[0].astype(int) - frames[-1].astype(int)).max(axis=2) > 24
        assert diff.mean() > 0.002, f"{name}: the slider did not change the picture"
        kernel_ms = json.loads(ask_kernel(page, "print(scene.frame_ms[-%d:])" % len(lat)))
        with capsys.disabled():
            report(name, lat, kernel_ms)
        burst_renders_the_final_value(page, label)
        drag_turns_the_view(page, 0, name, capsys)
    finally:
        page.close()
        shutdown_kernels(lab)


def type_into_slider(page, scene: int, label: str, text: str) -> None:
    """Type a value into a slider's readout (it is editable) and press Enter."""
    box = page.locator("img.vrmath-scene").nth(scene).locator(
        "xpath=ancestor::div[contains(@class, 'widget-vbox')][1]")
    readout = box.locator(".widget-slider", has_text=label).first.locator(".widget-readout").first
    readout.click()
    page.keyboard.press("Control+A")
    page.keyboard.type(text)
    page.keyboard.press("Enter")


def wait_for_kernel_value(page, expr: str, want: float, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while True:
        got = float(ask_kernel(page, f"print({expr})"))
        if abs(got - want) < 1e-9:
            return
        if time.monotonic() > deadline:
            pytest.fail(f"after typing {want} the kernel has {expr} = {got}")
        time.sleep(0.5)


def burst_renders_the_final_value(page, label: str, presses: int = 10) -> None:
    """Key presses faster than frames: fewer frames than presses, the last one final."""
    probe = ("import json; k = [k for k, w in scene.widgets.items() if %r in "
             "getattr(w, 'description', '')][0]; print(json.dumps([k, scene.widgets[k].value, "
             "scene.rendered_values[k], scene._frames]))" % label)
    key, start, _, frames = json.loads(ask_kernel(page, probe))
    box = page.locator("img.vrmath-scene").first.locator(
        "xpath=ancestor::div[contains(@class, 'widget-vbox')][1]")
    slider = box.locator(".widget-slider", has_text=label).first
    slider.locator(".noUi-handle").first.focus()
    for _ in range(presses):
        page.keyboard.press("ArrowRight")
    readout = slider.locator(".widget-readout").first
    deadline = time.monotonic() + 60
    while True:
        shown = float(readout.inner_text())
        _, value, rendered, frames_now = json.loads(ask_kernel(page, probe))
        if value != start and value == rendered and abs(value - shown) < 1e-9:
            break
        if time.monotonic() > deadline:
            pytest.fail(f"after a burst of {presses} presses the kernel rendered {key}={rendered}, "
                        f"its slider holds {value}, the page shows {shown}")
        time.sleep(0.5)
    n = frames_now - frames
    assert 1 <= n <= presses, f"{n} frames for {presses} presses"
    print(f"burst of {presses} key presses on {key!r} ({start} -> {value}): {n} frames rendered, "
          f"the last at the final value")


def drag_turns_the_view(page, scene: int, name: str, capsys) -> None:
    """A mouse drag across the live image turns the camera (ipyevents): a new, good frame."""
    img = page.locator("img.vrmath-scene").nth(scene)
    img.evaluate("e => e.scrollIntoView({block: 'center'})")
    before = png_to_array(img.screenshot())
    box = img.bounding_box()
    x, y = box["x"] + 0.25 * box["width"], box["y"] + 0.5 * box["height"]
    # The first drag of a fresh page can come before ipyevents has attached its
    # listeners (its extension loads on first use): drag again then, and say so.
    for attempt in range(1, 4):
        watch_next_frame(page, scene, "__drag")
        page.mouse.move(x, y)
        page.mouse.down()
        page.mouse.move(x + 60, y + 10, steps=6)
        try:
            page.wait_for_function("window.__drag.t1 > 0", timeout=5_000)
            break
        except Exception:
            page.mouse.up()
            if attempt == 3:
                raise AssertionError(f"{name}: three mouse drags, no new frame") from None
    first = page.evaluate("window.__drag.t1 - window.__drag.t0")
    page.mouse.move(x + 120, y + 20, steps=6)
    page.mouse.up()
    page.wait_for_timeout(1500)              # the last throttled move and its frame
    after = png_to_array(img.screenshot())
    check_frame(after, f"{name} after a mouse drag")
    diff = np.abs(before.astype(int) - after.astype(int)).max(axis=2) > 24
    assert diff.mean() > 0.005, f"{name}: a mouse drag did not turn the view"
    with capsys.disabled():
        print(f"mouse drag, {name}: first new frame {first:.0f} ms after the drag began"
              + (f" (drag {attempt}; the earlier ones came before ipyevents listened)"
                 if attempt > 1 else ""))
