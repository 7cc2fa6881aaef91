"""The test cells of every problem set follow the grading contract (solutions/README.md):

* a test cell is one ``Tally``: visible ``tally.example`` blocks, hidden ``tally.check``s,
  and ``tally.score()`` as its last line, after the hidden part, so no visible assert gates
  the cell and partial credit follows the checks;
* every kind of hidden check (maths, robustness, validation) has a visible example in the
  same cell, and the mathematics earns at least 70% of every cell;
* a hidden check that demands a ``ValueError`` is asked for by the text of its section.

Read from the source notebooks (no kernel); the pipeline tests run them.
"""
from __future__ import annotations

import ast
from pathlib import Path

import nbformat
import numpy as np
import pytest

from vrmath.grading.checks import KINDS, MATHS_SHARE, Tally

REPO = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((REPO / "solutions").glob("*/*.ipynb"))
BEGIN, END = "### BEGIN HIDDEN TESTS", "### END HIDDEN TESTS"


def _grade_cells(path: Path):
    nb = nbformat.read(path, as_version=4)
    section: list[str] = []          # the markdown since the previous test cell, or before it
    fresh = False
    for cell in nb.cells:
        meta = cell.metadata.get("nbgrader", {})
        if cell.cell_type == "markdown":
            section = (section if fresh else []) + [cell.source]
            fresh = True
        elif meta.get("grade"):
            yield meta["grade_id"], cell.source, "\n".join(section)
            fresh = False


CELLS = [(p.parent.name, gid, src, text) for p in NOTEBOOKS for gid, src, text in _grade_cells(p)]
IDS = [f"{a}:{gid}" for a, gid, _, _ in CELLS]


def _calls(source: str) -> list[tuple[str, str, bool]]:
    """``(method, kind, hidden)`` of every ``tally.example``/``tally.check`` call."""
    lines = source.splitlines()
    begin = next((n for n, ln in enumerate(lines, 1) if BEGIN in ln), None)
    end = next((n for n, ln in enumerate(lines, 1) if END in ln), None)
    out = []
    for node in ast.walk(ast.parse(source)):
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                and isinstance(node.func.value, ast.Name) and node.func.value.id == "tally"
                and node.func.attr in ("example", "check")):
            kind = next((k.value.value for k in node.keywords if k.arg == "kind"), "maths")
            hidden = begin is not None and begin < node.lineno < end
            out.append((node.func.attr, kind, hidden))
    return out


def test_there_are_test_cells():
    assert len(NOTEBOOKS) >= 6 and len(CELLS) >= 25


@pytest.mark.parametrize("assignment, gid, source, text", CELLS, ids=IDS)
def test_cell_is_one_tally_scored_last(assignment, gid, source, text):
    if BEGIN not in source:          # nothing hidden: the cell prints its own score (ps4's BROAD)
        return
    code = [ln for ln in source.splitlines() if ln.strip()]
    assert code[-1] == "tally.score()" and code[-2].strip() == END, (
        f"{gid}: end with the hidden part and then tally.score(), so failed examples cost only their share")
    calls = _calls(source)
    assert any(m == "example" and not h for m, _, h in calls), f"{gid} has no visible example"
    assert not [c for c in calls if c[0] == "example" and c[2]], f"{gid}: hidden code uses tally.example"
    assert not [c for c in calls if c[0] == "check" and not c[2]], (
        f"{gid}: a visible tally.check shows no message; write it as a `with tally.example(...)` block")


@pytest.mark.parametrize("assignment, gid, source, text", CELLS, ids=IDS)
def test_every_hidden_kind_has_a_visible_example(assignment, gid, source, text):
    calls = _calls(source)
    assert all(k in KINDS for _, k, _ in calls), calls
    hidden = {k for m, k, h in calls if h}
    visible = {k for m, k, h in calls if not h}
    assert hidden <= visible, f"{gid}: hidden checks of kind {sorted(hidden - visible)} without a visible example"
    if calls:
        assert "maths" in visible | hidden, f"{gid} checks no mathematics"


@pytest.mark.parametrize("assignment, gid, source, text", CELLS, ids=IDS)
def test_a_demanded_valueerror_is_asked_for_by_the_text(assignment, gid, source, text):
    if any(k == "validation" for _, k, _ in _calls(source)) or "except ValueError" in source:
        assert "ValueError" in text, f"{gid} demands a ValueError that the text of its section never asks for"


def test_mathematics_earns_at_least_70_percent():
    assert MATHS_SHARE >= 0.7
    for kinds in (["robustness"], ["validation"], ["robustness", "validation"], []):
        t = Tally(4)
        for k in ["maths"] + kinds:
            t.check(k, lambda: True, kind=k)
        shares = t.shares()
        assert np.isclose(sum(shares.values()), 1) and shares["maths"] >= 0.7, shares


def test_partial_credit_follows_the_checks(monkeypatch, capsys):
    """Failing one kind costs that kind's share; a failed example raises only outside autograde."""
    monkeypatch.setenv("NBGRADER_EXECUTION", "autograde")
    t = Tally(4)
    for n in range(4):
        with t.example(f"maths {n}"):
            assert n != 3, "the third example is wrong"
    t.check("hidden maths", lambda: True)
    with t.example("lists", kind="robustness"):
        pass
    t.check("raises ValueError", lambda: False, kind="validation")
    # maths 4 of 5 -> 0.8 * 0.8, robustness 1 of 1 -> 0.1, validation 0 of 1
    assert t.score() == pytest.approx(4 * (0.64 + 0.1))
    out = capsys.readouterr().out
    assert "examples passed: 4 of 5" in out and "not passed: maths 3: the third example is wrong" in out
    assert "hidden checks passed: 1 of 2 (not passed: raises ValueError)" in out
    monkeypatch.setenv("NBGRADER_EXECUTION", "validate")
    with pytest.raises(AssertionError, match="the third example is wrong"):
        t.score()
    monkeypatch.delenv("NBGRADER_EXECUTION")
    with pytest.raises(AssertionError, match="1 of 5 examples not passed"):
        t.score()


def test_missing_function_says_not_implemented_yet(capsys):
    def quat_multiply(q, p):
        raise NotImplementedError()
    t = Tally(2)
    with t.example("i times i"):
        quat_multiply(1, 2)
    t.check("random products", lambda: quat_multiply(1, 2))
    with pytest.raises(AssertionError, match="quat_multiply is not implemented yet"):
        t.score()
    assert "quat_multiply is not implemented yet" in capsys.readouterr().out


def test_no_mathematics_right_earns_nothing(monkeypatch, capsys):
    """Zeros of the right shape pass robustness checks; they must not earn their share."""
    monkeypatch.setenv("NBGRADER_EXECUTION", "autograde")
    t = Tally(3)
    t.check("random products", lambda: False)
    t.check("lists as input", lambda: True, kind="robustness")
    t.check("arguments not modified", lambda: True, kind="robustness")
    assert t.score() == 0


def test_a_withheld_library_function_keeps_its_own_message():
    class WithheldError(NotImplementedError):
        pass

    t = Tally(1)
    with t.example("uses vrmath's"):
        raise WithheldError("vrmath's quat_multiply is not available while this assignment is graded")
    assert t.results[0].message.startswith("vrmath's quat_multiply is not available")


def test_an_interrupt_inside_a_hidden_check_does_not_name_its_functions():
    """KeyboardInterrupt (the grader's timeout) stops the cell, and its traceback shows no
    frame of the hidden check (the feedback would name the hidden helper)."""
    import traceback

    def secret_helper_name():
        raise KeyboardInterrupt("stop")

    t = Tally(1)
    with pytest.raises(KeyboardInterrupt) as info:
        t.check("a case", secret_helper_name)
    frames = [f.name for f in traceback.extract_tb(info.value.__traceback__)]
    assert "secret_helper_name" not in frames and "check" in frames and str(info.value) == "stop"
