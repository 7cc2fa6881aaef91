"""Figures that tests measure in a run (latencies, login times), shown at its end.

pytest-xdist drops what its workers print, so a test that measures something writes one
line with :func:`record`, and ``conftest.pytest_terminal_summary`` prints every line
written during this run (older files, from earlier runs, are left out).
"""
from __future__ import annotations

import os
from pathlib import Path

FOLDER = Path(__file__).resolve().parents[1] / "build" / "measured"


def record(name: str, line: str) -> None:
    """Keep ``line`` (one line, with its units and the load average) under ``name``."""
    FOLDER.mkdir(parents=True, exist_ok=True)
    load = os.getloadavg()[0]
    (FOLDER / f"{name}.txt").write_text(f"{line} (load average {load:.1f} on {os.cpu_count()} cores)\n")


def since(start: float) -> list[str]:
    """The lines recorded since ``start`` (a ``time.time()``), sorted by name."""
    if not FOLDER.is_dir():
        return []
    return [p.read_text().strip() for p in sorted(FOLDER.glob("*.txt")) if p.stat().st_mtime >= start]
