"""Mistakes students make in ps5 (see ``mutants.py`` for the format)."""
from __future__ import annotations

from .submissions import Case

MUTANTS: list[Case] = []
#: test cells of ps5 that call other graded functions than their own
USES: dict[str, set[str]] = {}
