#!/usr/bin/env bash
# Sets up everything the course needs on a Debian machine (root or sudo), idempotently:
# the Debian packages for headless rendering, the browser tests and the grading sandbox,
# a virtual environment in .venv with vrmath installed editable, and the JupyterLab
# settings the live scenes need.  Safe to run again; it only does what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."

PY=${PYTHON:-python3}
VENV=${VENV:-.venv}

# --- Debian packages -------------------------------------------------------------
# libosmesa6: VTK renders offscreen without X (see README, "Headless rendering").
# chromium: the browser tests drive Debian's Chromium (never a downloaded browser).
# bubblewrap: the grading sandbox.
debs=(libosmesa6 libgl1-mesa-dri libegl1 chromium bubblewrap)
missing=()
for p in "${debs[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
    echo "bootstrap: installing Debian packages: ${missing[*]}"
    SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
    export DEBIAN_FRONTEND=noninteractive
    $SUDO apt-get update -qq
    $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# --- virtual environment -------------------------------------------------------------
stamp="$VENV/.vrmath-installed"
if [ ! -x "$VENV/bin/python" ]; then
    echo "bootstrap: creating $VENV"
    "$PY" -m venv "$VENV"
fi
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
    echo "bootstrap: installing vrmath and its extras into $VENV (about a minute)"
    "$VENV/bin/python" -m pip install -q --upgrade pip
    "$VENV/bin/python" -m pip install -q -e ".[course,test,bench]"
    touch "$stamp"
fi

# --- JupyterLab settings for this environment -------------------------------------------
# JupyterLab 4.6 delivers widget messages on a kernel subshell thread by default; slider
# callbacks then render off the main thread and show black frames.  Turn that off for
# everyone who uses this environment.  The setting belongs to the kernels plugin of
# apputils-extension (the notebook tracker's schema rejects unknown keys);
# tests/test_browser.py reads it back from the running server.  A lecture also starts
# its (Python 3) kernel without asking: on a busy machine JupyterLab may otherwise show
# a "Select Kernel" dialog before the first cell can run.
settings="$VENV/share/jupyter/lab/settings"
mkdir -p "$settings"
cat > "$settings/overrides.json" <<'JSON'
{
  "@jupyterlab/apputils-extension:kernels-settings": {
    "commsOverSubshells": "disabled"
  },
  "@jupyterlab/notebook-extension:tracker": {
    "autoStartDefaultKernel": true
  }
}
JSON
