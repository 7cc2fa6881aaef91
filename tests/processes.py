"""Stopping the servers a test started (JupyterLab, JupyterHub, Dask, PostgreSQL)."""
from __future__ import annotations

import os
import signal
import subprocess


def stop(*procs: subprocess.Popen, timeout: float = 30.0, group: bool = False) -> None:
    """SIGTERM each process still running, the last started first (so a worker goes
    before its scheduler), then wait up to ``timeout`` s for each and SIGKILL it if it
    has not ended.  ``group``: signal the process group it leads (started with
    ``start_new_session=True``: a hub and the servers it spawned)."""
    def send(p: subprocess.Popen, sig: int) -> None:
        try:
            os.killpg(p.pid, sig) if group else p.send_signal(sig)
        except ProcessLookupError:
            pass
    for p in reversed(procs):
        if p.poll() is None:
            send(p, signal.SIGTERM)
    for p in procs:
        try:
            p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            send(p, signal.SIGKILL)
            p.wait()
