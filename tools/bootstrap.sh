#!/usr/bin/env bash
# Sets up what the course needs on a Debian machine (root or sudo), idempotently:
# the Debian packages for headless rendering, the browser tests and the grading sandbox,
# Node.js/npm (slides, the hub's proxy), a virtual environment in .venv with vrmath
# installed editable with the extras asked for, the JupyterLab settings the live scenes
# need, nbgrader's exchange folder and the students' own work folder.  Safe to run
# again; it only does what is missing.
#
#   bash tools/bootstrap.sh [EXTRAS]     # default "course" (make lab); make test asks
#                                        # for "test", make bench for "course,bench"
#
# Python packages are installed at the versions the course was tested with
# (constraints.txt; `make lock` rewrites it from a working .venv).
set -euo pipefail
cd "$(dirname "$0")/.."

EXTRAS=${1:-course}
PY=${PYTHON:-python3}
VENV=${VENV:-.venv}
SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"

# --- Debian packages -------------------------------------------------------------
# libosmesa6: VTK renders offscreen without X (see README, "Headless rendering").
# chromium: the browser tests drive Debian's Chromium (never a downloaded browser).
# bubblewrap: the grading sandbox.
# libnss-wrapper: tests/test_hub.py gives its students Unix accounts without /etc/passwd.
# nodejs/npm: `make slides` fetches reveal.js and MathJax with npm; the hub test's
#   configurable-http-proxy is an npm package.  A machine that already has a Node.js
#   with npm (for example from another repository) keeps it.
debs=(libosmesa6 libgl1-mesa-dri libegl1 chromium bubblewrap libnss-wrapper)
command -v npm >/dev/null 2>&1 || debs+=(nodejs npm)
# postgresql: tests/test_grading_dask.py starts a private server for the PostgreSQL gradebook.
[[ ",$EXTRAS," == *,test,* ]] && debs+=(postgresql)
missing=()
for p in "${debs[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

# Another apt or dpkg (unattended-upgrades, a second bootstrap) may hold the package
# locks: wait for it, saying so, instead of failing at once (tools/dpkg_wait.sh).
source tools/dpkg_wait.sh
apt_get() {
    wait_for_dpkg
    # The lock can be taken again between the check and apt: let apt wait too.
    $SUDO env DEBIAN_FRONTEND=noninteractive apt-get -o DPkg::Lock::Timeout=600 "$@"
}
if [ ${#missing[@]} -gt 0 ]; then
    echo "bootstrap: installing Debian packages: ${missing[*]}"
    apt_get update -qq
    apt_get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# --- virtual environment -------------------------------------------------------------
# The stamp lists the extras installed; a new extra, or a newer pyproject.toml or
# constraints.txt, installs again.
stamp="$VENV/.vrmath-installed"
if [ ! -x "$VENV/bin/python" ]; then
    echo "bootstrap: creating $VENV"
    "$PY" -m venv "$VENV"
fi
want=$(tr ',' '\n' <<<"$EXTRAS" | sed '/^$/d' | sort -u)
have=$(cat "$stamp" 2>/dev/null || true)
need=$(sort -u <(printf '%s\n' "$want") <(printf '%s\n' "$have") | sed '/^$/d')
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ] || [ constraints.txt -nt "$stamp" ] \
        || [ "$need" != "$have" ]; then
    extras=$(paste -sd, <<<"$need")
    echo "bootstrap: installing vrmath[$extras] into $VENV (a few minutes the first time)"
    "$VENV/bin/python" -m pip install -q --upgrade pip
    "$VENV/bin/python" -m pip install -q -c constraints.txt -e ".[$extras]"
    printf '%s\n' "$need" > "$stamp"
fi

# --- configurable-http-proxy (npm) for the hub (deploy/, tests/test_hub.py) ----------------
if grep -qx -e test -e hub <<<"$need" && [ ! -x "$VENV/bin/configurable-http-proxy" ]; then
    echo "bootstrap: installing configurable-http-proxy (npm) into $VENV"
    npm install --global --prefix "$VENV" --no-fund --no-audit --loglevel=error \
        configurable-http-proxy@5.3.0 >/dev/null
fi

# --- JupyterLab settings for this environment -------------------------------------------
# One file, shared with the student image (deploy/student-image/overrides.json, which
# the release carries as binder/overrides.json):
# - Widget messages on the kernel's main thread: on a subshell thread (JupyterLab 4.6's
#   default; 4.7 keeps them on the main thread) slider callbacks render off the main
#   thread and show black frames.  Pinned either way (the kernels plugin of
#   apputils-extension; tests/test_browser.py reads it back).
# - A lecture starts its (Python 3) kernel without asking: on a busy machine JupyterLab
#   may otherwise show a "Select Kernel" dialog before the first cell can run.
# - No Jupyter news pop-up (it covers the scene controls) and no update check.
settings="$VENV/share/jupyter/lab/settings"
mkdir -p "$settings"
cp deploy/student-image/overrides.json "$settings/overrides.json"

# --- nbgrader's exchange and the students' work folder ------------------------------------
# nbgrader_config.py puts the exchange in the grading folder; without the folder the
# Assignment List says "Error fetching courses!" and the formgrader has no release or
# collect.  Everyone who uses this machine may hand in: world-writable with the sticky
# bit, as nbgrader's documentation sets /srv/nbgrader/exchange up.
exchange=$("$VENV/bin/python" - <<'PYEOF' 2>/dev/null || true
import os
from pathlib import Path
root = Path.cwd()
g = os.environ.get("VRMATH_GRADING_DIR")
print(os.environ.get("VRMATH_EXCHANGE_DIR") or ((root / g) if g else root / "grading") / "exchange")
PYEOF
)
if [ -n "$exchange" ] && [ ! -d "$exchange" ]; then
    mkdir -p "$exchange" && chmod 1777 "$exchange"
fi
# `make lab` opens the course in work/ (ignored by git): copies of the lectures and the
# exercises made once and never overwritten, so saving and Validate leave the tracked
# exercises/ as nbgrader generated them.
VRMATH_COURSE_ROOT="$PWD" bash deploy/student-image/start true
