"""The nbgrader JupyterLab extension works in the course environment: the lab extension
is installed and enabled, and a real Jupyter server loads the formgrader and the
Validate-button endpoints with the course's nbgrader_config.py."""
from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
import urllib.parse
import urllib.request
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
TOKEN = "vrmath-test-token"


def _run(*args: str) -> str:
    out = subprocess.run([str(BIN / "jupyter"), *args], capture_output=True, text=True, timeout=120)
    return out.stdout + out.stderr


def test_extensions_enabled():
    labs = _run("labextension", "list")
    assert "@jupyter/nbgrader" in labs and "enabled" in labs.split("@jupyter/nbgrader", 1)[1].split("\n")[0]
    servers = _run("server", "extension", "list")
    for ext in ("formgrader", "validate_assignment", "assignment_list", "course_list"):
        assert f"nbgrader.server_extensions.{ext}  \x1b[32mOK" in servers or \
            f"nbgrader.server_extensions.{ext} OK" in servers, servers


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _request(url: str, data: dict | None = None) -> tuple[int, str]:
    body = urllib.parse.urlencode(data).encode() if data is not None else None
    req = urllib.request.Request(url, data=body, headers={"Authorization": f"token {TOKEN}"})
    with urllib.request.urlopen(req, timeout=60) as r:
        return r.status, r.read().decode()


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    port = _free_port()
    env = dict(os.environ, VRMATH_GRADING_DIR=str(tmp_path_factory.mktemp("grading")),
               PATH=str(BIN) + os.pathsep + os.environ["PATH"])
    proc = subprocess.Popen(
        [str(BIN / "jupyter"), "server", "--no-browser", "--allow-root", f"--port={port}", "--ip=127.0.0.1",
         f"--IdentityProvider.token={TOKEN}", f"--ServerApp.root_dir={REPO}"],
        cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    base = f"http://127.0.0.1:{port}"
    try:
        for _ in range(120):
            try:
                _request(base + "/api/status")
                break
            except OSError:
                if proc.poll() is not None:
                    pytest.fail("jupyter server exited: " + proc.stderr.read()[-2000:])
                time.sleep(0.5)
        else:
            pytest.fail("jupyter server did not start")
        yield base
    finally:
        proc.terminate()
        proc.wait(timeout=30)


@pytest.mark.slow
def test_formgrader_lists_the_course(server):
    status, body = _request(server + "/formgrader/api/assignments")
    assert status == 200
    names = {a["name"] for a in json.loads(body)}
    assert {"ps1_quaternions", "ps2_euler_gimbal", "ps3_slerp"} <= names


@pytest.mark.slow
def test_validate_button_endpoint(server):
    status, body = _request(server + "/assignments/validate",
                            {"path": "solutions/ps3_slerp/ps3_slerp.ipynb"})
    assert status == 200
    result = json.loads(body)
    assert result.get("success") is True, result
    status, body = _request(server + "/assignments/validate",
                            {"path": "exercises/ps3_slerp/ps3_slerp.ipynb"})
    result = json.loads(body)
    # the blank release fails its tests: the Validate button says so
    assert result.get("success") is True and result["value"].get("failed"), result


@pytest.mark.slow
def test_lab_page_loads_nbgrader(server):
    status, body = _request(server + "/lab")
    assert status == 200 and "@jupyter/nbgrader" in body
